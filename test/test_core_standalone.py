"""ROS-free pieces of a run without world_sim: the robot body, the pose table, the mission monitor."""

import numpy as np
import pytest

from swarm_core.errors import ConfigError
from swarm_core.monitor import MissionMonitor
from swarm_core.pose_fusion import PoseTable
from swarm_core.robot_body import RobotBody
from swarm_core.scenario import load_scenario
from swarm_core.vocabulary import MissionPhase


# --- RobotBody ------------------------------------------------------------------------------------
def test_body_integrates_the_command_over_the_time_that_passed_and_saturates():
    body = RobotBody(np.array([1.0, 2.0]), v_max=1.0, cmd_timeout=0.5)
    body.advance(10.0)
    assert body.command(np.array([3.0, 4.0]), 10.0)  # 5 m/s -> saturated to 1 m/s, direction kept
    pos = body.advance(10.2)
    assert pos == pytest.approx([1.0 + 0.6 * 0.2, 2.0 + 0.8 * 0.2], abs=1e-9)
    assert np.linalg.norm(body.velocity) <= 1.0


def test_body_stops_after_cmd_timeout_and_ignores_non_finite_commands():
    body = RobotBody(np.zeros(2), v_max=2.0, cmd_timeout=0.5)
    body.advance(0.0)
    body.command(np.array([1.0, 0.0]), 0.0)
    body.advance(0.4)
    assert body.position[0] == pytest.approx(0.4) and not body.stopped_for_timeout
    body.advance(1.0)  # no new command 0.5 s after the last took effect: safety stop at t = 0.5
    assert body.position[0] == pytest.approx(0.5) and body.stopped_for_timeout
    assert not body.command(np.array([np.nan, 0.0]), 1.0)
    body.advance(1.2)
    assert body.position[0] == pytest.approx(0.5) and body.stopped_for_timeout
    body.command(np.array([0.0, 1.0]), 1.2)
    body.advance(1.3)
    assert body.position == pytest.approx([0.5, 0.1]) and not body.stopped_for_timeout
    with pytest.raises(ConfigError):
        RobotBody(np.zeros(2), v_max=0.0, cmd_timeout=0.5)


def test_stamped_commands_switch_at_stamp_plus_delay_whatever_their_arrival():
    """Two robots get the same two commands, one promptly and one late: they move identically."""
    a, b = (RobotBody(np.zeros(2), v_max=2.0, cmd_timeout=0.5, cmd_delay=0.1) for _ in range(2))
    for body in (a, b):
        body.advance(0.0)
    a.command(np.array([1.0, 0.0]), 0.0)  # stamped 0: in force from 0.1
    a.command(np.array([0.0, 1.0]), 0.05)  # stamped 0.05: from 0.15
    b.advance(0.03)
    b.command(np.array([1.0, 0.0]), 0.0)  # delivered later, still before its moment
    b.advance(0.12)
    b.command(np.array([0.0, 1.0]), 0.05)
    for body in (a, b):
        body.advance(0.3)
    assert a.position == pytest.approx([0.05, 0.15]) and b.position == pytest.approx(a.position)
    assert a.late == b.late == 0
    b.command(np.array([1.0, 1.0]), 0.1)  # due at 0.2, but the body is at 0.3 already: from 0.3, counted
    b.advance(0.4)
    assert b.late == 1 and b.position == pytest.approx([0.15, 0.25])


# --- PoseTable ------------------------------------------------------------------------------------
def test_pose_table_extrapolates_each_robot_from_its_own_stamp_capped():
    table = PoseTable(2, max_extrapolation=0.1, max_age=0.5)
    assert table.missing() == [0, 1]
    assert table.update(0, [0.0, 0.0], [1.0, 0.0], 10.0)
    assert table.update(1, [5.0, 0.0], [0.0, 2.0], 10.05)
    assert not table.update(1, [9.0, 9.0], [0.0, 0.0], 10.0)  # older: ignored
    at = table.at(10.08)
    assert at[0] == pytest.approx([0.08, 0.0]) and at[1] == pytest.approx([5.0, 0.06])
    assert table.at(11.0)[0] == pytest.approx([0.1, 0.0])  # at most max_extrapolation ahead
    assert table.at(10.0)[1] == pytest.approx([5.0, -0.1])  # an odometry newer than the instant: back to it
    assert table.missing() == [] and table.stale(10.4) == [] and table.stale(10.52) == [0]


# --- MissionMonitor -------------------------------------------------------------------------------
def _mission(overrides=None):
    scenario = load_scenario("open_field", n_agents=4, overrides=overrides)
    mon = MissionMonitor(scenario)
    center = np.array([0.0, 0.0])
    formation = center + np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    mon.on_goals(1, center, formation)
    mon.on_region(1, center, "initial")
    return scenario, mon, formation


def _drive(mon, formation, t0=1000.0, start=0, steps=10, dt=0.05, offset=None):
    obs = None
    for k in range(start, start + steps):
        shift = np.array([0.5 * k * dt, 0.0])
        pos = formation + shift + (0 if offset is None else offset(k))
        obs = mon.observe(t0 + k * dt, pos)
    return obs


def test_monitor_follows_the_phases_and_decides_arrival_with_the_protocol_rule():
    scenario, mon, formation = _mission()
    obs = _drive(mon, formation, steps=1)
    assert obs.phase == MissionPhase.FORMING and obs.t == 0.0
    mon.on_load(1, np.zeros(2))
    assert _drive(mon, formation, start=1, steps=1).phase == MissionPhase.LOADING
    mon.on_master(1, 2)
    obs = _drive(mon, formation, start=2, steps=5)
    assert obs.phase == MissionPhase.TRANSPORTING and obs.object.loaded and not obs.object.broken
    assert obs.object.strain == pytest.approx(0.0, abs=1e-9)  # rigid translation at 0.5 m/s
    assert obs.t == pytest.approx(6 * 0.05) and obs.step == 6
    # the arrival rule needs a region of mode "arrived" AND the object within arrival_tol of T
    far = scenario.target - 10.0
    mon.on_region(2, far, "arrived")
    assert _drive(mon, formation, start=7, steps=1).phase == MissionPhase.TRANSPORTING
    pos = formation + (scenario.target - formation.mean(axis=0))  # the object's centre at T (a jump of all four)
    obs = mon.observe(1000.0 + 8 * 0.05, pos)
    assert obs.phase == MissionPhase.TRANSPORTING and obs.distance_to_target < 0.1  # decided: ARRIVED next
    obs = mon.observe(1000.0 + 9 * 0.05, pos)
    assert obs.phase == MissionPhase.ARRIVED and obs.failure == ""
    assert mon.observe(1000.0 + 10 * 0.05, pos + 5.0).phase == MissionPhase.ARRIVED  # final


@pytest.mark.parametrize("criterion, reason", [("rigid_fit", "object broken: support robot_0 moved"),
                                               ("strain", "object broken: strain")])
def test_monitor_breaks_the_object_by_the_missions_criterion_and_ignores_old_samples(criterion, reason):
    _scenario, mon, formation = _mission({"break_criterion": criterion})
    assert mon.object.criterion == criterion  # the monitor judges as world_sim does (ObjectModel.of_scenario)
    mon.on_load(1, np.zeros(2))
    mon.on_master(1, 0)
    _drive(mon, formation, steps=3)
    before = mon.observe(1000.0 + 0.05, formation + 3.0)  # older than the last sample: ignored
    assert before.phase == MissionPhase.TRANSPORTING and not before.object.broken

    def pull(k):  # robot 0 drifts 0.1 m away from the others: 5 % strain over a 2 m side, 64 mm off the rigid fit
        out = np.zeros((4, 2))
        out[0] = [-0.1, 0.0]
        return out

    obs = _drive(mon, formation, start=3, steps=1, offset=pull)
    assert obs.phase == MissionPhase.FAILED and obs.failure.startswith(reason), obs.failure


def test_monitor_fails_on_timeout_and_on_a_reason_given_by_the_caller():
    scenario, mon, formation = _mission()
    mon.observe(0.0, formation)
    obs = mon.observe(scenario.params.max_time + 1.0, formation)
    assert obs.phase == MissionPhase.FAILED and obs.failure.startswith("timeout:")
    _scenario, mon, formation = _mission()
    mon.observe(5.0, formation)
    mon.fail("pose source silent: no /swarm/poses sample for 5 s")
    assert mon.observation().failure.startswith("pose source silent")


def test_body_follows_a_command_trajectory_and_a_newer_one_replaces_the_queue():
    from swarm_core.command_trajectory import CommandTrajectory  # noqa: PLC0415

    body = RobotBody(np.zeros(2), v_max=2.0, cmd_timeout=0.5, cmd_delay=0.1)
    body.advance(0.0)
    traj = CommandTrajectory(0.0, 0.05, np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [0.0, 0.0]]))
    assert body.command_trajectory(traj)
    assert not body.command_trajectory(CommandTrajectory(0.0, 0.05, np.array([[9.0, 0.0]])))  # same stamp
    body.advance(0.2)  # samples 0 and 1 from 0.1 and 0.15
    assert body.position[0] == pytest.approx(0.05 * 1.0 + 0.05 * 2.0)
    # a newer trajectory (stamp 0.1, from 0.2) replaces samples 2 and 3 of the first
    assert body.command_trajectory(CommandTrajectory(0.1, 0.05, np.array([[-1.0, 0.0]])))
    body.advance(0.3)
    assert body.position[0] == pytest.approx(0.15 - 0.1) and body.late == 0
    # late: stamped 0.1 s + delay before now; the sample in force now applies from now, counted late
    assert body.command_trajectory(CommandTrajectory(0.15, 0.05, np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 1.0]])))
    assert body.late == 1
    body.advance(0.35)
    assert body.position == pytest.approx([0.05 + 0.05 * 0.5, 0.0])  # sample 1 was in force at 0.3
    assert body.velocity.tolist() == [0.0, 1.0]
