"""Commands as short trajectories (swarm_core.command_trajectory, swarm_core.realtime_margins; issue 7 part 3).

The closed-loop test flies a loaded formation through Phase 2 re-plans in a real-time model (every
agent computes from the pose sample of its period; a command reaches the robot side when it is
delivered) with one agent's commands delivered late over a stall, and checks the object's support
offsets (swarm_core.object_model, the rigid-fit criterion): the robots following trajectories keep
the object intact; robots that hold the last velocity they were sent (world_sim before) break it.
"""

import numpy as np
import pytest

from swarm_core.command_trajectory import CommandTrajectory, TrajectoryFollower, extrapolate_regions, predict_commands
from swarm_core.dynamics import integrate
from swarm_core.errors import ConfigError
from swarm_core.object_model import ObjectModel
from swarm_core.packing import triangle_centroids
from swarm_core.params import Params
from swarm_core.realtime_margins import MIN_CMD_HORIZON, SampleGrid, realtime_margins
from swarm_core.roles import AgentBrain
from swarm_core.scenario import load_scenario
from swarm_core.vocabulary import RegionResult


# --- CommandTrajectory and TrajectoryFollower --------------------------------------------------------
def test_trajectory_sample_in_force_is_zero_order_hold_from_its_stamp():
    v = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    traj = CommandTrajectory(10.0, 0.05, v)
    assert traj.horizon == 3 and traj.end == pytest.approx(10.15)
    assert traj.at(10.0)[0] == 1.0 and traj.at(10.05)[0] == 2.0 and traj.at(10.099)[0] == 2.0
    assert traj.at(10.10)[0] == 3.0 and traj.at(11.0)[0] == 3.0  # the last sample is held past the end
    for bad in (np.zeros((0, 2)), np.zeros((2, 3)), np.array([[np.nan, 0.0]])):
        with pytest.raises(ConfigError):
            CommandTrajectory(0.0, 0.05, bad)
    with pytest.raises(ConfigError):
        CommandTrajectory(0.0, 0.0, v)


def test_a_robot_whose_trajectory_ran_out_is_named_so_the_sim_lets_it_free_wheel():
    f = TrajectoryFollower(2)
    assert f.ended(0.0) == []  # no trajectory yet: not "ended" (the fallback drives it)
    f.offer(0, CommandTrajectory(1.0, 0.05, np.ones((4, 2))))  # samples over [1.00, 1.20)
    f.offer(1, CommandTrajectory(1.0, 0.05, np.ones((40, 2))))
    assert f.ended(1.15) == [] and f.ended(1.20) == [0] and f.ended(3.00) == [0, 1]
    f.offer(0, CommandTrajectory(1.25, 0.05, np.ones((4, 2))))  # a newer command: it drives again
    assert f.ended(1.30) == []


def test_follower_runs_the_newest_trajectory_and_ignores_old_or_repeated_stamps():
    f = TrajectoryFollower(2)
    fallback = np.array([[9.0, 9.0], [7.0, 7.0]])
    out = f.velocities(0.0, fallback)
    assert out.tolist() == fallback.tolist() and f.counts.none.tolist() == [1, 1]
    assert f.offer(0, CommandTrajectory(0.10, 0.05, np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])))
    assert not f.offer(0, CommandTrajectory(0.05, 0.05, np.array([[5.0, 0.0]])))  # reordered: older stamp
    assert not f.offer(0, CommandTrajectory(0.10, 0.05, np.array([[5.0, 0.0]])))  # duplicate stamp
    assert f.velocities(0.10, fallback)[0].tolist() == [1.0, 0.0]
    assert f.velocities(0.15, fallback)[0].tolist() == [2.0, 0.0]  # the command stamped 0.15 is late
    assert f.velocities(0.30, fallback)[0].tolist() == [3.0, 0.0]  # past the end: last sample held
    assert (f.counts.fresh[0], f.counts.predicted[0], f.counts.held[0]) == (1, 1, 1)
    assert f.counts.max_lag[0] == 4 and f.velocities(0.35, fallback)[1].tolist() == [7.0, 7.0]
    # a trajectory stamped ahead of the follower's time waits; the one before it stays in force
    assert f.offer(0, CommandTrajectory(0.50, 0.05, np.array([[4.0, 0.0]])))
    assert f.velocities(0.45, fallback)[0].tolist() == [3.0, 0.0]
    assert f.velocities(0.50, fallback)[0].tolist() == [4.0, 0.0]
    assert f.counts.as_dict()["max_lag_periods"] == [7, 0]


def test_margins_cover_wall_time_at_every_rate():
    m1 = realtime_margins(1.0, 0.05)
    assert m1.plan_latency == pytest.approx(1.0) and m1.cmd_horizon == 20
    m2 = realtime_margins(2.0, 0.05)
    assert m2.plan_latency == pytest.approx(1.0) and m2.cmd_horizon == 40
    m8 = realtime_margins(8.0, 0.05)  # the formation must not trail the circle by more than 1 s; <= 80 samples
    assert m8.plan_latency == pytest.approx(1.0) and m8.cmd_horizon == 80
    slow = realtime_margins(0.01, 0.05)
    assert slow.plan_latency == pytest.approx(0.1) and slow.cmd_horizon == MIN_CMD_HORIZON  # never under 2 dt / 8
    # real-time failover timeout: the longest regular gap between the master's stamps (2 plan latencies from a
    # designation to its first plan) plus 1 s of wall time at the rate
    assert m1.master_timeout == pytest.approx(3.0) and m2.master_timeout == pytest.approx(4.0)
    assert slow.master_timeout == pytest.approx(0.5 + 0.01)  # replan_period 0.5 s dominates 2 x 0.1 s
    for rate, dt in ((0.0, 0.05), (-1.0, 0.05), (float("nan"), 0.05), (1.0, 0.0)):
        with pytest.raises(ConfigError):
            realtime_margins(rate, dt)
    # control ticks: at most 30 per wall second (every sample up to rate 1.5 at dt 0.05, every 3rd at rate 4),
    # never past the command horizon; Params.control_period (s) overrides, rounded to whole dt
    assert [realtime_margins(r, 0.05).control_every for r in (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 8.0)] == [1, 1, 1, 2, 2, 3, 6]
    assert realtime_margins(4.0, 0.05, control_period=0.05).control_every == 1
    assert realtime_margins(1.0, 0.05, control_period=0.1).control_every == 2
    assert realtime_margins(0.01, 0.05, control_period=5.0).control_every == MIN_CMD_HORIZON


def test_sample_grid_takes_the_same_samples_on_every_agent_and_catches_up_after_a_skip():
    dt, ns = 0.05, 50_000_000
    on_time, late = SampleGrid(3), SampleGrid(3)
    assert [k for k in range(10) if on_time.due(k * ns, dt)] == [0, 3, 6, 9]
    # a late agent sees samples 0, 1, 2, 4, 5, 7, 8 (3 and 6 were overtaken): it acts on the first past each
    assert [k for k in (0, 1, 2, 4, 5, 7, 8, 9) if late.due(k * ns, dt)] == [0, 4, 7, 9]
    every1 = SampleGrid(1)
    assert all(every1.due(k * ns, dt) for k in range(5)) and not every1.due(4 * ns, dt)  # never the same twice
    with pytest.raises(ConfigError):
        SampleGrid(0)


def test_scan_and_control_periods_in_params():
    p = Params()
    assert p.realtime_scan_every == 2  # 0.1 s: a 10 Hz lidar
    assert p.replace(scan_period=0.05).realtime_scan_every == 1
    assert p.replace(scan_period=5.0).realtime_scan_every == p.replan_every  # never staler than one plan
    for bad in ({"scan_period": 0.0}, {"control_period": 0.01}, {"control_period": float("nan")}):
        with pytest.raises(ConfigError):
            p.replace(**bad).validate()
    p.replace(control_period=0.1).validate()


# --- predict_commands ---------------------------------------------------------------------------------
def _params():
    return load_scenario("narrow_corners", n_agents=10, seed=1).params


def test_prediction_equals_the_closed_loop_when_the_formation_moves_as_one():
    p = _params()
    goals = triangle_centroids(np.zeros(2), p.r_c, p.n)[:6]
    start = goals - np.array([0.3, 0.1])  # every robot the same offset from its goal
    brains = [AgentBrain(i, p) for i in range(6)]
    for i, b in enumerate(brains):
        b.set_goal(goals[i])
    pos = start.copy()
    first = brains[2].command(pos)
    pred = predict_commands(brains[2], pos, first, p.dt, 10)
    assert pred.shape == (10, 2) and pred[0].tolist() == first.tolist()
    truth = []
    for _ in range(10):
        v = np.array([b.command(pos) for b in brains])
        truth.append(v[2])
        pos = integrate(pos, v, p.dt)
    truth = np.array(truth)
    # the others' repulsion sums differ a little, so the formation does not move exactly as one
    assert np.abs(pred - truth).max() < 1e-3
    assert np.abs(pred - truth).max() < 0.01 * np.abs(first - truth).max()  # holding sample 0 is far worse
    assert np.linalg.norm(pred[0]) > np.linalg.norm(pred[-1])  # it decays towards the goal


def test_prediction_switches_a_held_plan_in_at_its_effect_time_and_leaves_the_brain_alone():
    p = _params()
    b = AgentBrain(0, p)
    b.set_goal(np.zeros(2), center=np.zeros(2))
    b.on_region(RegionResult(np.zeros(2), p.r_c, 1, "initial"))
    b.command(np.zeros((1, 2)))  # settles the Phase 1 limit
    region = RegionResult(np.array([0.6, 0.0]), p.r_c, 2, "direct")
    pred = predict_commands(b, np.zeros((1, 2)), np.zeros(2), p.dt, 6, t0=1.0,
                            pending=[(1.0 + 3 * p.dt, lambda brain: brain.on_region(region))])
    assert np.abs(pred[:3]).max() == 0.0  # at the goal until the plan takes effect
    assert pred[3][0] == pytest.approx(p.v_max) and pred[4][0] < pred[3][0] + 1e-12
    assert b.goal.tolist() == [0.0, 0.0] and b.region_seq == 1  # the caller's brain did not move
    with pytest.raises(ConfigError):
        predict_commands(b, np.zeros((1, 2)), np.zeros(2), p.dt, 0)


# --- closed loop: one agent's commands late over a stall -----------------------------------------------
def test_extrapolated_regions_go_on_along_a_straight_run_only():
    r = lambda seq, x, mode="direct": RegionResult(np.array([x, 1.0]), 8.5, seq, mode)  # noqa: E731
    got = extrapolate_regions([(10.0, r(4, 2.0)), (10.5, r(5, 2.6))], until=11.6, max_period=1.0)
    assert [(t, q.seq, q.center.tolist(), q.mode) for t, q in got] == [
        (11.0, 6, [pytest.approx(3.2), 1.0], "direct"), (11.5, 7, [pytest.approx(3.8), 1.0], "direct")]
    assert extrapolate_regions([(10.5, r(5, 2.6))], 12.0, 1.0) == []  # one plan: no velocity
    assert extrapolate_regions([(10.0, r(4, 2.0)), (10.5, r(5, 2.6, "boundary"))], 12.0, 1.0) == []  # a corner
    assert extrapolate_regions([(10.0, r(3, 2.0)), (10.5, r(5, 2.6))], 12.0, 1.0) == []  # a gap
    assert extrapolate_regions([(9.0, r(4, 2.0)), (10.5, r(5, 2.6))], 12.0, 1.0) == []  # the master paused
    assert extrapolate_regions([(10.0, r(1, 2.0, "initial")), (10.5, r(2, 2.6))], 12.0, 1.0) == []  # Phase 1 circle
    # the next plan's effect time (11.0 s) has passed without the plan: the master is off its period (a
    # failover's silence), so no guessed move: every robot keeps to the plans actually held
    on_time = extrapolate_regions([(10.0, r(4, 2.0)), (10.5, r(5, 2.6))], 11.6, 1.0, now=10.95)
    assert [t for t, _ in on_time] == [11.0, 11.5]
    assert extrapolate_regions([(10.0, r(4, 2.0)), (10.5, r(5, 2.6))], 11.6, 1.0, now=11.0) != []
    assert extrapolate_regions([(10.0, r(4, 2.0)), (10.5, r(5, 2.6))], 12.6, 1.0, now=11.05) == []
    # with half a 1-s plan latency to hold it by: the next plan (stamped 10.0 s, effect 11.0 s) is overdue at 10.5 s
    assert extrapolate_regions([(10.0, r(4, 2.0)), (10.5, r(5, 2.6))], 11.6, 1.0, now=10.5, hold_before=0.5) != []
    assert extrapolate_regions([(10.0, r(4, 2.0)), (10.5, r(5, 2.6))], 11.6, 1.0, now=10.55, hold_before=0.5) == []


def _fly(follow: bool, stall: tuple[int, int, int], n: int = 8, steps: int = 120, extrapolate: bool = False,
         horizon: int = 12):
    """A loaded formation, re-planned every ``replan_every`` steps by 0.6 m in +x (the region takes effect
    ``plan_latency`` of a rate-1 run after its stamp, every agent holds it at once); agent ``stall[0]``'s
    commands computed in steps ``[stall[1], stall[2])`` are delivered at ``stall[2]``. Returns the object
    model after ``steps``."""
    p = _params()
    latency = realtime_margins(1.0, p.dt).plan_latency
    goals = triangle_centroids(np.zeros(2), p.r_c, p.n)
    goals = goals[np.argsort(np.hypot(goals[:, 0], goals[:, 1]))[:n]]
    center = goals.mean(axis=0)
    brains = [AgentBrain(i, p) for i in range(n)]
    for i, b in enumerate(brains):
        b.set_goal(goals[i], center=center)
        b.on_region(RegionResult(center, p.r_c, 1, "initial"))
    pos = goals.copy()
    model = ObjectModel(np.array([[-0.4, -0.3], [0.4, -0.3], [0.4, 0.3], [-0.4, 0.3]]), p.strain_tol,
                        p.speed_spread_tol, [], None, criterion="rigid_fit", pad_tol=p.pad_tol, dt=p.dt)
    model.load(pos, center)
    assert model.status().supporting.size == n
    follower = TrajectoryFollower(n)
    last_cmd = np.zeros((n, 2))
    queue: list[tuple[int, int, np.ndarray, CommandTrajectory]] = []  # (deliver at step, agent, cmd, traj)
    regions: list[tuple[float, RegionResult]] = []
    who, s0, s1 = stall
    for k in range(steps):
        t = k * p.dt
        if k >= 10 and (k - 10) % p.replan_every == 0:
            c = center + np.array([0.6 * (len(regions) + 1), 0.0])
            regions.append((t + latency, RegionResult(c, p.r_c, len(regions) + 2, "direct")))
        for i, b in enumerate(brains):
            for due, r in regions:
                if due <= t + 1e-9:
                    b.on_region(r)  # ignored once applied (seq)
            v0 = b.command(pos)
            pending = [(due, (lambda brain, r=r: brain.on_region(r))) for due, r in regions if due > t + 1e-9]
            if extrapolate:  # what the agent expects beyond the newest plan it holds (the node does the same)
                guess = extrapolate_regions(regions[-2:], t + horizon * p.dt, 2 * p.replan_period)
                pending += [(due, (lambda brain, r=r: brain.on_region(r))) for due, r in guess]
            traj = CommandTrajectory(t, p.dt, predict_commands(b, pos, v0, p.dt, horizon, t0=t, pending=pending))
            queue.append((s1 if (i == who and s0 <= k < s1) else k, i, v0, traj))
        for item in [q for q in queue if q[0] <= k]:
            queue.remove(item)
            last_cmd[item[1]] = item[2]
            follower.offer(item[1], item[3])
        v = follower.velocities(t, last_cmd) if follow else last_cmd.copy()
        pos = integrate(pos, v, p.dt)
        model.update(pos, v)
    return model


@pytest.mark.parametrize("stall", [(3, 27, 33), (5, 37, 44), (0, 48, 53)])
def test_a_late_agent_no_longer_breaks_the_object(stall):
    held = _fly(follow=False, stall=stall)
    followed = _fly(follow=True, stall=stall)
    # the old robot side (hold the last velocity) puts the late support a period behind: broken
    assert held.status().broken and held.max_support_offset > _params().pad_tol, held.status().reason
    # following the trajectories, the late support stays with the others (the plans were held in time)
    assert not followed.status().broken, followed.status().reason
    assert followed.max_support_offset < 0.1 * _params().pad_tol


def test_without_a_stall_both_robot_sides_fly_alike():
    a, b = _fly(follow=False, stall=(0, 0, 0)), _fly(follow=True, stall=(0, 0, 0))
    assert not a.status().broken and not b.status().broken
    assert a.max_support_offset == pytest.approx(b.max_support_offset, abs=1e-12)


def test_a_stall_longer_than_the_plan_latency_survives_on_a_straight_run_with_extrapolated_plans():
    """Agent 2 is silent for steps 39-64 (27 steps, longer than the 20-step plan latency): the plan made
    at step 40 takes effect at 60, inside the stall, and the trajectory the robot runs (computed at 38)
    does not hold it. Without the extrapolated circle that support keeps going to the old goal while the
    others switch; with it, the trajectory has the switch at the right time and place (a straight run)."""
    stall = (2, 39, 65)
    assert _fly(follow=True, stall=stall, horizon=30).status().broken
    fine = _fly(follow=True, stall=stall, horizon=30, extrapolate=True)
    assert not fine.status().broken and fine.max_support_offset < 0.1 * _params().pad_tol
