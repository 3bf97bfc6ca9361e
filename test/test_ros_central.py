"""swarm_central.CentralNode with fake scans/poses (in-process, own domain), and the central node plus
N agent nodes driven by the test lockstep world (lockstep_world.LockstepWorld: WorldModel under the
sim's barrier, decisions from swarm_core.protocol) reproducing HeadlessMission step by step."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_harness import Harness, domain_id  # noqa: E402  (first: names the fix when the workspace is not built)
from workspace_check import executable  # noqa: E402
from lockstep_world import LockstepWorld  # noqa: E402

from geometry_msgs.msg import PoseArray, TwistStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import LaserScan, PointCloud2  # noqa: E402
from swarm_ros import convert, topics  # noqa: E402
from swarm_agent.agent_node import AgentNode  # noqa: E402
from swarm_ros.qos import ACK_QOS, COMMAND_QOS, LATCHED_QOS, SENSOR_QOS, STATE_QOS  # noqa: E402
from swarm_central.central_node import CentralNode  # noqa: E402
from swarm_core.mission import HeadlessMission  # noqa: E402
from swarm_core.roles import CentralPlanner, WorldModel  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402
from swarm_core.sensing import RangeSensor, scan_points  # noqa: E402
from swarm_core.vocabulary import MissionPhase  # noqa: E402
from swarm_msgs.msg import (GoalAssignment, MasterDesignation, MissionStatus, ObjectLoad, StepAck,  # noqa: E402
                            VirtualRegion)


def _stamp(k: int, dt: float):
    return convert.ns_to_stamp(int(round(k * dt * 1e9)))


class Latched:
    """Late subscriber to the central node's latched topics."""

    def __init__(self, node) -> None:
        self.goals: list[GoalAssignment] = []
        self.regions: list[VirtualRegion] = []
        self.loads: list[ObjectLoad] = []
        self.masters: list[MasterDesignation] = []
        self.points: list[PointCloud2] = []
        node.create_subscription(GoalAssignment, "/swarm/goals", self.goals.append, LATCHED_QOS)
        node.create_subscription(VirtualRegion, "/swarm/region", self.regions.append, LATCHED_QOS)
        node.create_subscription(ObjectLoad, "/swarm/load", self.loads.append, LATCHED_QOS)
        node.create_subscription(MasterDesignation, "/swarm/master", self.masters.append, LATCHED_QOS)
        node.create_subscription(PointCloud2, "/swarm/map_points", self.points.append, LATCHED_QOS)


class CentralRig:
    """A CentralNode in ``h`` with the fake world around it: narrow_corners, one scan writer per agent, the
    ``/swarm/poses`` and ``/swarm/status`` writers, and the step acks it sends (``acks``)."""

    def __init__(self, h: Harness) -> None:
        self.s = load_scenario("narrow_corners", check_path=False)
        self.p, self.n = self.s.params, self.s.n_agents
        fake = h.fake
        self.scan_pubs = [fake.create_publisher(LaserScan, topics.scan_topic(i), SENSOR_QOS) for i in range(self.n)]
        self.poses_pub = fake.create_publisher(PoseArray, "/swarm/poses", STATE_QOS)
        self.status_pub = fake.create_publisher(MissionStatus, "/swarm/status", STATE_QOS)
        self.acks: list[StepAck] = []
        fake.create_subscription(StepAck, "/swarm/step_ack", self.acks.append, ACK_QOS)
        self.central = h.add(CentralNode(context=h.ctx))
        # the central node subscribes to the step only once every scan publisher is matched
        h.spin_until(lambda: self.status_pub.get_subscription_count() >= 1, what="central's status subscription")


def test_central_plans_latches_loads_designates_and_steps_back():
    h = Harness(offset=21)
    try:
        rig = CentralRig(h)
        s, p, n, fake = rig.s, rig.p, rig.n, h.fake
        scan_pubs, poses_pub, status_pub, acks, central = rig.scan_pubs, rig.poses_pub, rig.status_pub, rig.acks, rig.central
        assert all(pub.get_subscription_count() >= 1 for pub in scan_pubs)

        def step(k: int, pos: np.ndarray, **seqs) -> None:
            poses_pub.publish(convert.array_to_pose_array(pos, _stamp(k, p.dt)))
            status_pub.publish(MissionStatus(header=convert.header(_stamp(k, p.dt)), step=k, **seqs))

        def ack(k: int) -> StepAck | None:
            got = [a for a in acks if a.step == k]
            return got[0] if got else None

        pos = np.asarray(s.starts, dtype=np.float64)
        sensor = RangeSensor(s.obstacles, s.bounds, p.sensor_range, p.m)
        ranges = sensor.scan(pos, p.beta)
        step(0, pos)
        h.spin_for(0.3)
        assert ack(0) is None, "acked step 0 without the scans"
        for i in range(n - 1):
            scan_pubs[i].publish(convert.ranges_to_scan(ranges[i], _stamp(0, p.dt), i, p.beta, p.sensor_range))
        h.spin_for(0.3)
        assert ack(0) is None, "acked step 0 with N - 1 scans"
        scan_pubs[n - 1].publish(convert.ranges_to_scan(ranges[n - 1], _stamp(0, p.dt), n - 1, p.beta,
                                                        p.sensor_range))
        h.spin_until(lambda: ack(0) is not None, what="step-0 ack")
        a0 = ack(0)
        assert (a0.node, a0.goals_seq, a0.region_seq, a0.load_seq, a0.master_term) == ("central", 1, 1, 0, 0)

        # a late subscriber still gets the plan, equal to CentralPlanner.plan on the same (float32) scans
        late = Latched(fake)
        h.spin_until(lambda: late.goals and late.regions and late.points, what="latched goals/region/points")
        ref = CentralPlanner(s, s.seed)
        plan = ref.plan(pos, scan_points(pos, ranges.astype(np.float32).astype(np.float64), p.beta, p.sensor_range))
        got = convert.goal_msg_to_plan(late.goals[-1], n)
        np.testing.assert_array_equal(got.goals, plan.goals)
        np.testing.assert_array_equal(got.center, plan.center)
        assert late.goals[-1].seq == 1
        region = late.regions[-1]
        assert (region.seq, region.phase, region.mode, region.planner_id) == (1, VirtualRegion.PHASE_1,
                                                                              VirtualRegion.MODE_INITIAL, -1)
        np.testing.assert_array_equal(convert.cloud_to_points(late.points[-1]), ref.fitter.points)

        # not converged at step 1: ack, no load; converged at step 2 (k_c = 2): load seq 1
        step(1, pos, goals_seq=1, region_seq=1)
        h.spin_until(lambda: ack(1) is not None, what="step-1 ack")
        assert ack(1).load_seq == 0 and not late.loads
        step(2, plan.goals, goals_seq=1, region_seq=1, phase=1)
        h.spin_until(lambda: ack(2) is not None, what="step-2 ack")
        assert ack(2).load_seq == 1
        h.spin_until(lambda: late.loads, what="latched load")
        np.testing.assert_array_equal([late.loads[-1].center.x, late.loads[-1].center.y], plan.center)

        # designation in the first step k with (k - k_c) dt >= load_duration, term 1, seeded choice
        k_d = 2 + int(round(p.load_duration / p.dt))
        for k in range(3, k_d + 1):
            step(k, plan.goals, goals_seq=1, region_seq=1, load_seq=1)
            h.spin_until(lambda: ack(k) is not None, what=f"step-{k} ack")
            assert ack(k).master_term == (1 if k == k_d else 0), k
        h.spin_until(lambda: late.masters, what="latched designation")
        assert late.masters[-1].term == 1 and late.masters[-1].master_id == ref.choose_master()
        assert late.masters[-1].seed == s.seed

        # designation in force: the central node steps back and acks no more
        step(k_d + 1, plan.goals, goals_seq=1, region_seq=1, load_seq=1, master_term=1)
        h.spin_until(lambda: central.stepped_back, what="central steps back")
        h.spin_for(0.3)
        assert ack(k_d + 1) is None
        assert sorted(a.step for a in acks) == list(range(k_d + 1))
    finally:
        h.close()


def test_plan_step_status_sent_again_naming_a_dead_agent_plans_from_the_others_scans():
    """A death taken at the Phase 1 plan step itself (world_sim's ``_node_died``): the step's status comes again
    naming the agent silent. The central node stops waiting for its scan and plans from the scans of the agents
    that act, as the headless runner's central does (``HeadlessMission``: rows ``health.acting()``); before, it
    waited for the dead agent's scan until the step timeout."""
    h = Harness(offset=27)
    try:
        rig = CentralRig(h)
        s, p, n, fake = rig.s, rig.p, rig.n, h.fake
        scan_pubs, poses_pub, status_pub, acks = rig.scan_pubs, rig.poses_pub, rig.status_pub, rig.acks
        pos = np.asarray(s.starts, dtype=np.float64)
        ranges = RangeSensor(s.obstacles, s.bounds, p.sensor_range, p.m).scan(pos, p.beta)
        dead = 3
        poses_pub.publish(convert.array_to_pose_array(pos, _stamp(0, p.dt)))
        status_pub.publish(MissionStatus(header=convert.header(_stamp(0, p.dt)), step=0))
        for i in range(n):
            if i != dead:
                scan_pubs[i].publish(convert.ranges_to_scan(ranges[i], _stamp(0, p.dt), i, p.beta, p.sensor_range))
        h.spin_for(0.5)
        assert not acks, "acked the plan step without the scan of an agent it did not know was dead"
        status_pub.publish(MissionStatus(header=convert.header(_stamp(0, p.dt)), step=0, silent_agents=[dead]))
        h.spin_until(lambda: any(a.step == 0 for a in acks), what="step-0 ack after the status named the dead")
        assert [(a.step, a.goals_seq) for a in acks] == [(0, 1)]
        late = Latched(fake)
        h.spin_until(lambda: late.goals, what="latched goals")
        rows = [i for i in range(n) if i != dead]
        ref = CentralPlanner(s, s.seed)
        plan = ref.plan(pos, scan_points(pos[rows], ranges[rows].astype(np.float32).astype(np.float64), p.beta,
                                         p.sensor_range))
        np.testing.assert_array_equal(convert.goal_msg_to_plan(late.goals[-1], n).goals, plan.goals)
    finally:
        h.close()


def test_central_and_agents_reproduce_the_headless_mission():
    """N = 10 agents + central in one process, lockstep: same trajectory as HeadlessMission.

    Runs through Phase 1, loading, the designation and ``SWARM_ROS_REPRO_PLANS`` (default 3) master
    plans; ``SWARM_ROS_REPRO_FULL=1`` flies the whole mission.
    """
    s = load_scenario("narrow_corners", check_path=False)
    p = s.params
    ref = HeadlessMission(s).run()
    ref_pos = ref.trajectories["positions"]
    ref_phase = ref.trajectories["phase"]
    k_d = int(np.flatnonzero(ref_phase == int(MissionPhase.TRANSPORTING))[0]) - 1
    full = os.environ.get("SWARM_ROS_REPRO_FULL") == "1"
    plans = int(os.environ.get("SWARM_ROS_REPRO_PLANS", "3"))
    max_steps = len(ref_pos) + 5 if full else k_d + 1 + plans * p.replan_every + 1

    h = Harness(offset=23)
    try:
        world = LockstepWorld(h, s)
        central = h.add(CentralNode(context=h.ctx))
        agents = [h.add(AgentNode(i, context=h.ctx)) for i in range(s.n_agents)]
        world.wait_matched(timeout=30.0)
        t0 = time.perf_counter()
        steps = world.run(max_steps)
        wall = time.perf_counter() - t0
        print(f"\nROS in-process lockstep: {steps} steps in {wall:.2f} s ({steps / wall:.0f} steps/s, "
              f"real-time factor {steps * p.dt / wall:.1f})")
        got = np.array(world.positions)
        m = min(len(got), len(ref_pos))
        np.testing.assert_array_equal(np.array(world.phase_log[:m]), ref_phase[:m])
        err = np.max(np.abs(got[:m] - ref_pos[:m]))
        print(f"max |p_ros - p_headless| over {m} steps: {err:.3e} m")
        assert err < 1e-9
        assert central.planner.choose_master() == ref.summary["master_id"]
        master = [a for a in agents if a.master is not None]
        assert [a.agent_id for a in master] == [ref.summary["master_id"]]
        ref_regions = ref.trajectories["regions"]
        got_regions = sorted(world.regions)
        assert len(got_regions) >= 1 + plans
        for seq in got_regions:
            row = ref_regions[ref_regions[:, 0] == seq][0]
            c = world.regions[seq].center
            np.testing.assert_allclose([c.x, c.y], row[1:3], atol=1e-9)
        if full:
            assert world.phase == MissionPhase.ARRIVED and ref.summary["reached_target"]
            assert steps == ref.summary["steps"]
            np.testing.assert_allclose(world.world.positions, ref_pos[-1], atol=1e-9)
    finally:
        h.close()


def _exe(pkg: str, exe: str) -> str:
    return str(executable(pkg, exe))  # present: the workspace check at import found every executable


def test_node_processes_reproduce_headless_and_stop_cleanly_on_sigint():
    """central_node + 10 agent_node processes against the mini world in this process; SIGINT ends each
    with exit code 0 and no traceback."""
    s = load_scenario("narrow_corners", check_path=False)
    p = s.params
    ref = HeadlessMission(s).run()
    ref_pos = ref.trajectories["positions"]
    k_d = int(np.flatnonzero(ref.trajectories["phase"] == int(MissionPhase.TRANSPORTING))[0]) - 1
    max_steps = k_d + 1 + 2 * p.replan_every + 1
    domain = domain_id(29)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cmds = [[_exe("swarm_central", "central_node"), "--ros-args", "-p", "scenario:=narrow_corners"]]
    cmds += [[_exe("swarm_agent", "agent_node"), "--ros-args", "-p", f"agent_id:={i}"] for i in range(s.n_agents)]
    procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                              start_new_session=True) for c in cmds]
    h = Harness(domain=domain)
    try:
        world = LockstepWorld(h, s)
        world.wait_matched(timeout=60.0)
        t0 = time.perf_counter()
        steps = world.run(max_steps)
        wall = time.perf_counter() - t0
        print(f"\n{len(procs)} node processes, lockstep: {steps} steps in {wall:.2f} s "
              f"({steps / wall:.0f} steps/s, real-time factor {steps * p.dt / wall:.1f})")
        got = np.array(world.positions)
        np.testing.assert_allclose(got, ref_pos[:len(got)], rtol=0, atol=1e-9)
        assert len(world.regions) >= 3  # Phase 1 circle + two master plans
    finally:
        h.close()
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        outs = []
        for proc in procs:
            try:
                outs.append(proc.communicate(timeout=20))
            except subprocess.TimeoutExpired:
                # still running 20 s after SIGINT, past its teardown's bound (15 s, node_common.TeardownWatchdog; before
                # that bound: CI of 5e29aea, robot_2): its thread stacks first (faulthandler on SIGUSR1), then SIGKILL
                proc.send_signal(signal.SIGUSR1)
                try:
                    proc.communicate(timeout=2)
                except subprocess.TimeoutExpired:
                    pass
                os.killpg(proc.pid, signal.SIGKILL)
                outs.append(proc.communicate())
    bounded = []
    for proc, (_out, err) in zip(procs, outs):
        if proc.returncode != 0 or "Traceback" in err or TEARDOWN_LINE in err:
            # whole, to the captured output (pytest cuts a long assertion message): the stacks are at its end
            print(f"--- {proc.args[0]} {proc.args[-1]} exited {proc.returncode}; its stderr:\n{err}")
        if _teardown_hang_bounded(proc.returncode, err):
            bounded.append(proc.args[-1])
            continue
        assert proc.returncode == 0 and "Traceback" not in err, (proc.args, proc.returncode, err[-600:])
    # a node whose DDS teardown hung (a Fast DDS destruction hang, node_common.TeardownWatchdog: 1 to 4 in 60 runs
    # of this test on 2026-12-22) must have ended itself, after its teardown's bound and with its stacks; said here
    print(f"node processes that ended by the teardown bound: {bounded or 'none'}")


#: node_common.TeardownWatchdog's line when the teardown ran out of time with the GIL free (exit code kept)
TEARDOWN_LINE = "the ROS teardown (executor, nodes, DDS participant) did not end within"
#: the frames a teardown hang was seen in (rclpy's destruction of nodes, services, event handlers, the executor)
_TEARDOWN_FRAMES = ("in destroy_node", "in destroy_service", "in destroy\n", "in __exit__", "in shutdown",
                    "in teardown_ros")


def _teardown_hang_bounded(code: int | None, err: str) -> bool:
    """True when a node ended itself after its ROS teardown hung: the watchdog's own line and its exit code 0, or
    faulthandler's hard bound (exit 1, "Timeout (0:00:15)!" and a main-thread stack inside the teardown)."""
    if code == 0 and TEARDOWN_LINE in err:
        return "Traceback" not in err
    if code != 1 or "Timeout (0:00:15)!" not in err:
        return False
    dump = err.split("Timeout (0:00:15)!", 1)[1]
    return "Traceback" not in err and "run_node_main" in dump and any(f in dump for f in _TEARDOWN_FRAMES)


TINY_WORLD = """\
name: tiny_box
description: a world too small for the virtual circle, so Phase 1 planning must fail
seed: 3
bounds: {min: [-6.0, -6.0], max: [6.0, 6.0]}
obstacles: []
starts: [[-1, -1], [1, -1], [-1, 1], [1, 1]]
target: [4.0, 4.0]
footprint: {rectangle: {width: 4.0, height: 3.0}}
params: {n_agents: 4}
"""


def test_central_exits_1_with_one_clear_line_when_no_free_circle(tmp_path):
    path = tmp_path / "tiny_box.yaml"
    path.write_text(TINY_WORLD)
    s = load_scenario(str(path), check_path=False)
    p, n = s.params, s.n_agents
    domain = domain_id(31)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    # N and seed of the file (the nodes' defaults are the launcher's: N = 10, seed 1)
    proc = subprocess.Popen([_exe("swarm_central", "central_node"), "--ros-args", "-p", f"scenario:={path}",
                             "-p", "n_agents:=0", "-p", "seed:=-1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    h = Harness(domain=domain)
    try:
        fake = h.fake
        scan_pubs = [fake.create_publisher(LaserScan, topics.scan_topic(i), SENSOR_QOS) for i in range(n)]
        poses_pub = fake.create_publisher(PoseArray, "/swarm/poses", STATE_QOS)
        status_pub = fake.create_publisher(MissionStatus, "/swarm/status", STATE_QOS)
        acks: list[StepAck] = []
        fake.create_subscription(StepAck, "/swarm/step_ack", acks.append, ACK_QOS)
        h.spin_until(lambda: status_pub.get_subscription_count() >= 1 and poses_pub.get_subscription_count() >= 1
                     and all(pub.get_subscription_count() >= 1 for pub in scan_pubs)
                     and fake.count_publishers("/swarm/goals") == 1
                     and fake.count_publishers("/swarm/step_ack") == 1, 30.0, "central node up")
        world = WorldModel(s, s.seed)
        ranges, _ = world.sense()
        stamp = _stamp(0, p.dt)
        poses_pub.publish(convert.array_to_pose_array(world.positions, stamp))
        status_pub.publish(MissionStatus(header=convert.header(stamp), step=0))
        for i in range(n):
            scan_pubs[i].publish(convert.ranges_to_scan(ranges[i], stamp, i, p.beta, p.sensor_range))
        # the sim's rule: the only /swarm/goals publisher leaves the graph -> mission failed
        h.spin_until(lambda: proc.poll() is not None and fake.count_publishers("/swarm/goals") == 0, 30.0,
                     "central node to exit and leave the graph")
    finally:
        h.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("central_node: ")]
    assert len(lines) == 1 and "Phase 1 planning failed at step 0: no free circle: " in lines[0], err
    # the step's last ack carries the mission's failure reason, the headless runner's words (the sim ends with it)
    assert [(a.step, a.failure.split(":")[0]) for a in acks] == [(0, "no free circle")], acks
    assert lines[0].endswith(acks[0].failure)


def test_real_time_mode_forms_loads_designates_and_moves_on():
    """lockstep:=false: nodes act on the latest data at 1/dt of sim time from /clock (a wall-timer world
    at 2x real time); Phase 1 completes, the master is designated and its regions move the goals."""
    from rclpy.clock import Clock, ClockType
    from rosgraph_msgs.msg import Clock as ClockMsg

    s = load_scenario("narrow_corners", check_path=False)
    p, n = s.params, s.n_agents
    rate = 2.0
    h = Harness(offset=37)
    try:
        fake = h.fake
        w = WorldModel(s, s.seed)
        clock_pub = fake.create_publisher(ClockMsg, "/clock", 10)
        world = LockstepWorld(h, s)  # reuse its publishers/recorders; stepping is done here instead
        latest_cmd = np.zeros((n, 2))

        def on_cmd(i, msg):
            latest_cmd[i] = [msg.twist.linear.x, msg.twist.linear.y]

        for i in range(n):
            fake.create_subscription(TwistStamped, f"/robot_{i}/cmd_vel", lambda m, i=i: on_cmd(i, m), COMMAND_QOS)
        rt = [Parameter("lockstep", Parameter.Type.BOOL, False)]
        h.add(CentralNode(context=h.ctx, parameter_overrides=list(rt)))
        agents = [h.add(AgentNode(i, context=h.ctx, parameter_overrides=list(rt))) for i in range(n)]
        world.wait_matched(timeout=30.0)
        state = {"k": 0, "loaded": False}

        def tick() -> None:
            k = state["k"]
            stamp = _stamp(k, p.dt)
            clock_pub.publish(ClockMsg(clock=stamp))
            world.poses.publish(convert.array_to_pose_array(w.positions, stamp))
            world.status.publish(MissionStatus(header=convert.header(stamp), step=k))
            if world.masters and not state["loaded"]:
                c = list(world.loads.values())[-1].center
                w.load_object(np.array([c.x, c.y]))
                state["loaded"] = True
            w.step(latest_cmd.copy())
            state["k"] = k + 1

        fake.create_timer(p.dt / rate, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        h.spin_until(lambda: len([r for r in world.regions.values() if r.planner_id >= 0]) >= 3,
                     timeout=90.0, what="formation, load, designation and three master regions")
        assert world.goals and world.loads and world.masters
        master_id = world.masters[1].master_id
        assert [a.agent_id for a in agents if a.master is not None] == [master_id]
        assert master_id == CentralPlanner(s, s.seed).choose_master()
        first = convert.msg_to_region(world.regions[1])
        last_seq = max(world.regions)
        # every agent has shifted its goal by the same offset (Eqs. 15-16) once it applied a region
        h.spin_until(lambda: all(a.brain.region_seq >= 2 for a in agents), 10.0, "agents applying regions")
        plan = convert.goal_msg_to_plan(world.goals[1], n)
        shifts = np.array([a.brain.goal - plan.goals[a.agent_id] for a in agents])
        refs = np.array([a.brain.ref_center - first.center for a in agents])
        np.testing.assert_allclose(shifts, refs, atol=1e-9)
        assert np.linalg.norm(convert.msg_to_region(world.regions[last_seq]).center - first.center) > 0.5
        # every agent switched regions on the same pose sample: the object moved whole
        assert w.object_status().loaded and not w.object_status().broken
        assert w.object.max_strain <= p.strain_tol, w.object.max_strain
    finally:
        h.close()
