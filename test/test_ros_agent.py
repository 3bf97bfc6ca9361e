"""swarm_agent.AgentNode against a fake lockstep sim (in-process, own domain), plus the executables'
parameter errors as processes."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_harness import Harness, domain_id  # noqa: E402  (first: names the fix when the workspace is not built)
from workspace_check import executable  # noqa: E402
from lockstep_world import FakePeers, FakeWorld  # noqa: E402

from geometry_msgs.msg import TwistStamped  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from swarm_ros import convert, topics  # noqa: E402
from swarm_agent.agent_group import AgentGroupNode  # noqa: E402
from swarm_agent.agent_node import AgentNode  # noqa: E402
from swarm_ros.qos import COMMAND_QOS, SENSOR_QOS  # noqa: E402
from swarm_core.dynamics import eq1_velocity  # noqa: E402
from swarm_core.roles import AgentBrain, CentralPlanner, MasterPlanner  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402
from swarm_core.sensing import scan_points  # noqa: E402
from swarm_core.vocabulary import RegionResult  # noqa: E402
from swarm_msgs.msg import MasterDesignation, StepAck, VirtualRegion  # noqa: E402

AGENT = 3


class Rig:
    """The shared fake world (lockstep_world.FakeWorld, recording robot_<AGENT>'s outputs) and the fake
    central node and other agents (lockstep_world.FakePeers) around the agent under test."""

    def __init__(self, h: Harness, scenario) -> None:
        self.world = FakeWorld(h, scenario, agents=[AGENT], scans_of=[AGENT])
        self.peers = FakePeers(h, scenario, scanners=[j for j in range(scenario.n_agents) if j != AGENT])

    def cmds_at(self, k: int) -> list[TwistStamped]:
        return self.world.cmds_at(k, AGENT)

    def acks_at(self, k: int) -> list[StepAck]:
        return self.world.acks_at(k)

    def regions_by_agent(self) -> list[VirtualRegion]:
        return [r for r in self.world.region_log if r.planner_id == AGENT]


@pytest.fixture()
def rig():
    h = Harness(offset=11)
    scenario = load_scenario("narrow_corners", check_path=False)
    sim = Rig(h, scenario)
    agent = h.add(AgentNode(AGENT, context=h.ctx))
    yield h, scenario, sim, agent
    h.close()


def _vel(msg: TwistStamped) -> np.ndarray:
    return np.array([msg.twist.linear.x, msg.twist.linear.y])


def test_agent_lockstep_scan_cmd_plans_and_master(rig):
    h, s, sim, agent = rig
    p = s.params
    h.spin_until(lambda: sim.world.status.get_subscription_count() >= 1
                 and sim.world.poses.get_subscription_count() >= 1 and sim.peers.goals.get_subscription_count() >= 1
                 and len(h.fake.get_publishers_info_by_topic(topics.cmd_vel_topic(AGENT))) >= 1, what="agent matched")
    sim.world.publish_map()
    pos = np.asarray(s.starts, dtype=np.float64).copy()

    # step 0: no goal yet -> zero command; scan has m beams and equals the core's sensor
    sim.world.publish_step(0, pos)
    h.spin_until(lambda: len(sim.cmds_at(0)) == 1 and len(sim.world.scans[AGENT]) >= 1, what="step-0 scan and cmd_vel")
    scan = sim.world.scans[AGENT][0]
    assert len(scan.ranges) == p.m and scan.header.frame_id == f"robot_{AGENT}/base_link"
    assert convert.stamp_to_ns(scan.header.stamp) == 0
    expected = sim.peers.sensor.scan(pos[AGENT:AGENT + 1], p.beta)[0]
    np.testing.assert_array_equal(convert.scan_ranges(scan), expected.astype(np.float32).astype(np.float64))
    np.testing.assert_array_equal(_vel(sim.cmds_at(0)[0]), [0.0, 0.0])
    assert sim.cmds_at(0)[0].header.frame_id == "world"

    # the central's plan (seq 1) and Phase 1 region (seq 1)
    pts = scan_points(pos, sim.peers.sensor.scan(pos, p.beta), p.beta, p.sensor_range)
    central = CentralPlanner(s, s.seed)
    plan = central.plan(pos, pts)
    sim.peers.goals.publish(convert.plan_to_goal_msg(plan, 1, convert.ns_to_stamp(0)))
    sim.peers.region.publish(convert.region_to_msg(central.first_region(), convert.ns_to_stamp(0), -1))

    # step 1: goal in force -> Eq. 1 for its own row (AgentBrain: Phase 1 synchronised speed
    # limit, see roles.AgentBrain), stamped t_1, exactly once
    ref = AgentBrain(AGENT, p)
    ref.set_goal(plan.goals[AGENT], center=plan.center)
    ref.on_region(central.first_region())
    pos = pos + 0.01
    sim.world.publish_step(1, pos, goals_seq=1, region_seq=1)
    h.spin_until(lambda: len(sim.cmds_at(1)) == 1, what="step-1 cmd_vel")
    want = ref.command(pos)
    np.testing.assert_array_equal(_vel(sim.cmds_at(1)[0]), want)
    raw = eq1_velocity(pos, plan.goals, p.replace(v_max=1e9), rows=[AGENT])[0]  # same direction as Eq. 1
    assert np.linalg.norm(want) > 0 and np.linalg.norm(want) <= p.v_max + 1e-12
    np.testing.assert_allclose(want / np.linalg.norm(want), raw / np.linalg.norm(raw), atol=1e-12)
    # sim time from the pose stamps (swarm_ros.pose_clock): t_1 on the node clock, no /clock reader
    assert agent.get_clock().now().nanoseconds == sim.world.stamp_ns(1) > 0
    assert h.fake.count_subscribers(topics.CLOCK) == 0

    # step 2: status names goals seq 2 which has not arrived: the agent must wait for it
    goals2 = plan.goals + np.array([0.5, -0.25])
    plan2 = dataclasses.replace(plan, goals=goals2)
    sim.world.publish_step(2, pos, goals_seq=2, region_seq=1)
    h.spin_for(0.4)
    assert sim.cmds_at(2) == []
    sim.peers.goals.publish(convert.plan_to_goal_msg(plan2, 2, convert.ns_to_stamp(0)))
    h.spin_until(lambda: len(sim.cmds_at(2)) == 1, what="step-2 cmd_vel after goals seq 2")
    ref.set_goal(goals2[AGENT], center=plan.center)
    np.testing.assert_array_equal(_vel(sim.cmds_at(2)[0]), ref.command(pos))
    sim.world.publish_step(2, pos, goals_seq=2, region_seq=1)  # a duplicate status must not give a second command
    h.spin_for(0.3)
    assert len(sim.cmds_at(2)) == 1

    # step 3: Phase 2 region seq 2 (from robot_2, the master of term 1) shifts the goal by the change
    # of centre (Eqs. 15-16); Phase 2 runs at the full top speed, i.e. plain Eq. 1 saturated at v_max
    shift = np.array([0.6, 0.2])
    region2 = RegionResult(center=plan.center + shift, radius=p.r_c, seq=2, mode="direct")
    sim.peers.master.publish(MasterDesignation(header=convert.header(convert.ns_to_stamp(0)), master_id=AGENT - 1,
                                               term=1))
    h.spin_until(lambda: agent.admission.held is not None, what="term 1 (robot_2) accepted")
    sim.peers.master_region(AGENT - 1).publish(convert.region_to_msg(region2, convert.ns_to_stamp(0), AGENT - 1))
    sim.world.publish_step(3, pos, goals_seq=2, region_seq=2)
    h.spin_until(lambda: len(sim.cmds_at(3)) == 1, what="step-3 cmd_vel")
    np.testing.assert_allclose(_vel(sim.cmds_at(3)[0]), eq1_velocity(pos, goals2 + shift, p, rows=[AGENT])[0],
                               rtol=0, atol=1e-12)

    # step 4: designated master (term 2: robot_2 fell silent, robot_3 is its successor): fuses all N
    # scans, plans (first master step), acks
    map_pts = central.fitter.points
    sim.peers.points.publish(convert.points_to_cloud(map_pts, convert.ns_to_stamp(0)))
    # term 2 decided at t = 1 s: robot_2 (term 1, decided at t = 0, no status under its term since) has
    # missed 19 steps of acks, more than CLAIM_SILENCE_FRACTION * master_timeout (lockstep sim time)
    sim.peers.master.publish(MasterDesignation(header=convert.header(convert.ns_to_stamp(1_000_000_000)),
                                               master_id=AGENT, term=2))
    h.spin_until(lambda: all(pub.get_subscription_count() >= 1 for pub in sim.peers.scan_pubs.values()),
                 what="master's scan subscriptions")
    sim.world.publish_step(4, pos, goals_seq=2, region_seq=2, master_term=2, master_id=AGENT)
    h.spin_until(lambda: len(sim.cmds_at(4)) == 1, what="step-4 cmd_vel")
    h.spin_for(0.2)
    assert not sim.acks_at(4), "the master acked before it had every scan"
    ranges = sim.peers.sensor.scan(pos, p.beta)
    stamp4 = convert.ns_to_stamp(sim.world.stamp_ns(4))
    for j, pub in sim.peers.scan_pubs.items():
        pub.publish(convert.ranges_to_scan(ranges[j], stamp4, j, p.beta, p.sensor_range))
    h.spin_until(lambda: sim.acks_at(4), what="master's step-4 ack")
    ack = sim.acks_at(4)[0]
    assert ack.node == f"robot_{AGENT}" and ack.region_seq == 3
    h.spin_until(lambda: sim.regions_by_agent(), what="the region the ack names (latched)")
    assert len(sim.regions_by_agent()) == 1 and sim.regions_by_agent()[0].seq == 3
    ref = MasterPlanner(p, region2, bounds=s.bounds, agent_id=AGENT)
    ref.fitter.add_points(map_pts)
    want_region = ref.plan(scan_points(pos, ranges.astype(np.float32).astype(np.float64), p.beta, p.sensor_range))
    np.testing.assert_array_equal(convert.msg_to_region(sim.regions_by_agent()[0]).center, want_region.center)

    # step 5 is not on the schedule (replan_every steps): ack without a new region
    assert p.replan_every > 1
    sim.world.publish_step(5, pos, goals_seq=2, region_seq=3, master_term=2, master_id=AGENT)
    stamp5 = convert.ns_to_stamp(sim.world.stamp_ns(5))
    h.spin_until(lambda: len(sim.cmds_at(5)) == 1, what="step-5 cmd_vel")
    for j, pub in sim.peers.scan_pubs.items():
        pub.publish(convert.ranges_to_scan(ranges[j], stamp5, j, p.beta, p.sensor_range))
    h.spin_until(lambda: sim.acks_at(5), what="master's step-5 ack")
    assert sim.acks_at(5)[0].region_seq == 3 and len(sim.regions_by_agent()) == 1

    # steps 6 .. the next plan step: the status names this agent silent (it was frozen then and takes the steps
    # from its backlog): it commands (its brain stays in step) but neither plans nor acks, as the headless
    # frozen master misses its plan step
    plan_step = 4 + p.replan_every
    for k in range(6, plan_step + 1):
        sim.world.publish_step(k, pos, goals_seq=2, region_seq=3, master_term=2, master_id=AGENT,
                               silent_agents=[AGENT])
        stamp = convert.ns_to_stamp(sim.world.stamp_ns(k))
        for j, pub in sim.peers.scan_pubs.items():
            pub.publish(convert.ranges_to_scan(ranges[j], stamp, j, p.beta, p.sensor_range))
        h.spin_until(lambda k=k: len(sim.cmds_at(k)) == 1, what=f"step-{k} cmd_vel")
    h.spin_for(0.3)
    assert [k for k in range(6, plan_step + 1) if sim.acks_at(k)] == [] and len(sim.regions_by_agent()) == 1
    assert agent.master is not None and agent.master.waits() == []

    # every step got exactly one command
    for k in range(plan_step + 1):
        assert len(sim.cmds_at(k)) == 1, k
    assert agent.steps_done == plan_step + 1


def test_master_role_moves_with_a_higher_term(rig):
    h, s, sim, agent = rig
    sim.peers.master.publish(MasterDesignation(master_id=AGENT, term=1))
    h.spin_until(lambda: agent.master is not None, what="master role created")
    h.spin_until(lambda: all(pub.get_subscription_count() >= 1 for pub in sim.peers.scan_pubs.values()),
                 what="master's scan subscriptions")
    # term 2 decided at t = 1 s: the term-1 master (decided at t = 0) has acked nothing since, long
    # enough for a successor's claim in sim time (swarm_core.admission, protocol.silent)
    sim.peers.master.publish(MasterDesignation(header=convert.header(convert.ns_to_stamp(1_000_000_000)),
                                               master_id=AGENT + 1, term=2, reason="failover test"))
    h.spin_until(lambda: agent.master is None, what="master role destroyed")
    h.spin_until(lambda: all(pub.get_subscription_count() == 0 for pub in sim.peers.scan_pubs.values()),
                 what="master's scan subscriptions gone")


def test_agent_group_builds_members():
    h = Harness(offset=13)
    try:
        from rclpy.parameter import Parameter
        group = h.add(AgentGroupNode(context=h.ctx, parameter_overrides=[
            Parameter("first_id", Parameter.Type.INTEGER, 2), Parameter("count", Parameter.Type.INTEGER, 3)]))
        for m in group.members:
            h.add(m)
        assert [m.agent_id for m in group.members] == [2, 3, 4]
        assert sorted(m.get_namespace() for m in group.members) == ["/robot_2", "/robot_3", "/robot_4"]
        h.spin_until(lambda: len(h.fake.get_publishers_info_by_topic("/robot_4/cmd_vel")) == 1,
                     what="member topics")
        assert group.get_name() == "agent_group_2to4" and topics.group_members(group.get_name()) == [2, 3, 4]
        # the shared per-step topics: one reader for the whole group (its own node), none per member
        s = load_scenario("narrow_corners", check_path=False)
        world = FakeWorld(h, s, agents=[2, 3, 4])
        h.spin_until(lambda: world.status.get_subscription_count() == 1 and world.poses.get_subscription_count() == 1
                     and all(world.h.fake.count_publishers(topics.cmd_vel_topic(i)) == 1 for i in (2, 3, 4)),
                     what="group matched")
        for topic in (topics.POSES, topics.STATUS):
            readers = h.fake.get_subscriptions_info_by_topic(topic)
            assert [(e.node_namespace, e.node_name) for e in readers] == [("/", "agent_group_2to4")], topic
        # no /clock reader in the process: every member's sim time follows the pose stamps it is fed
        assert h.fake.count_subscribers(topics.CLOCK) == 0
        # services on the group node only (a member's would be 14 more endpoints to discover)
        h.spin_until(lambda: "/agent_group_2to4/get_parameters" in dict(h.fake.get_service_names_and_types()),
                     what="the group's parameter services")
        services = dict(h.fake.get_service_names_and_types())
        assert not [name for name in services if name.startswith("/robot_")], sorted(services)
        assert all(m.sim_clock.active and m.get_clock().now().nanoseconds == 0 for m in group.members)
        # ... fanned out: every member acts on each step, once, from the one delivery
        world.publish_map()
        pos = np.asarray(s.starts, dtype=np.float64).copy()
        for k in range(3):
            world.publish_step(k, pos + 0.01 * k)
            h.spin_until(lambda k=k: all(len(world.cmds_at(k, i)) == 1 for i in (2, 3, 4)), what=f"step-{k} cmd_vel")
            assert [m.get_clock().now().nanoseconds for m in group.members] == [world.stamp_ns(k)] * 3
        assert [m.steps_done for m in group.members] == [3, 3, 3]
        assert group.samples == {topics.POSES: 3, topics.STATUS: 3}
    finally:
        h.close()


def test_batched_agent_group_writes_one_sample_per_kind_and_step():
    """``agent_batch`` 3: the group 3..5 writes its members' step cmd_vel and scans as one AgentBatch per kind and
    step on /agent_group_3to5/{cmd_vel,scan}, each entry the bytes the member would have written on its own topic
    (which then has no writer)."""
    from rclpy.parameter import Parameter
    from swarm_msgs.msg import AgentBatch
    from swarm_ros.batch import batch_topic, decode_batch
    from swarm_ros.cdr import read_twist_stamped
    from swarm_ros.qos import BATCH_CMD_QOS, BATCH_SCAN_QOS
    from rclpy.serialization import deserialize_message

    h = Harness(offset=14)
    try:
        group = h.add(AgentGroupNode(context=h.ctx, parameter_overrides=[
            Parameter("first_id", Parameter.Type.INTEGER, 3), Parameter("count", Parameter.Type.INTEGER, 3),
            Parameter("agent_batch", Parameter.Type.INTEGER, 3)]))
        for m in group.members:
            h.add(m)
        got: dict[str, list] = {"cmd_vel": [], "scan": []}
        for kind, qos in (("cmd_vel", BATCH_CMD_QOS), ("scan", BATCH_SCAN_QOS)):
            h.fake.create_subscription(AgentBatch, batch_topic([3, 4, 5], kind),
                                       lambda data, k=kind: got[k].append(decode_batch(data, 10)), qos, raw=True)
        s = load_scenario("narrow_corners", check_path=False)
        world = FakeWorld(h, s, agents=[])
        h.spin_until(lambda: world.poses.get_subscription_count() == 1 and all(
            h.fake.count_publishers(batch_topic([3, 4, 5], k)) == 1 for k in got), what="group matched")
        for i in (3, 4, 5):  # the members' own step topics are not created
            assert h.fake.count_publishers(topics.cmd_vel_topic(i)) == 0 and h.fake.count_publishers(topics.scan_topic(i)) == 0
        world.publish_map()
        # the map comes on each member's own reader, the step's poses and status on the group's: a member whose
        # map is late steps alone when it arrives (CI run of 29f2ae6: joint_steps 2), so the steps start after it
        h.spin_until(lambda: all(m.sensor is not None for m in group.members), what="every member's map")
        pos = np.asarray(s.starts, dtype=np.float64).copy()
        for k in range(3):
            world.publish_step(k, pos + 0.01 * k)
            h.spin_until(lambda k=k: len(got["cmd_vel"]) == k + 1 and len(got["scan"]) == k + 1, what=f"step-{k} batches")
            for kind in got:
                b = got[kind][k]
                assert b.kind == kind and b.stamp_ns == world.stamp_ns(k) and [i for i, _ in b.entries] == [3, 4, 5]
            for _i, entry in got["cmd_vel"][k].entries:  # each entry is the member's TwistStamped
                stamp_ns, vx, vy = read_twist_stamped(entry)
                assert stamp_ns == world.stamp_ns(k) and np.isfinite([vx, vy]).all()
            for i, entry in got["scan"][k].entries:  # ... and its LaserScan, sensed at this step's poses
                scan = deserialize_message(entry, LaserScan)
                assert convert.stamp_to_ns(scan.header.stamp) == world.stamp_ns(k)
                assert scan.header.frame_id == topics.base_link_frame(i)
        assert group.batcher is not None and group.batcher.written == {"cmd_vel": 3, "scan": 3}
        assert group.joint_steps == 3  # one scan simulation and one Eq. 1 for the three members, each step
    finally:
        h.close()


def test_batched_group_must_be_one_of_the_runs_every_node_derives():
    from rclpy.parameter import Parameter
    from swarm_core.errors import ConfigError

    h = Harness(offset=15)
    try:
        with pytest.raises(ConfigError, match="not one of the batched groups"):
            AgentGroupNode(context=h.ctx, parameter_overrides=[
                Parameter("first_id", Parameter.Type.INTEGER, 2), Parameter("count", Parameter.Type.INTEGER, 3),
                Parameter("agent_batch", Parameter.Type.INTEGER, 3)])
        with pytest.raises(ConfigError, match="agent_batch"):  # a single agent process does not batch
            AgentNode(2, context=h.ctx, parameter_overrides=[Parameter("agent_batch", Parameter.Type.INTEGER, 3)])
    finally:
        h.close()


def test_group_node_name_round_trip():
    assert topics.group_node_name([0, 1, 2, 3]) == "agent_group_0to3"
    assert topics.group_node_name([7, 2, 3, 9, 8]) == "agent_group_2to3_7to9"
    assert topics.group_members("agent_group_2to3_7to9") == [2, 3, 7, 8, 9]
    assert topics.group_members("agent") == [] and topics.group_members("agent_group_x") == []
    with pytest.raises(ValueError, match="255"):
        topics.group_node_name(list(range(0, 400, 2)))


def _run(exe: str, *ros_args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    path = executable("swarm_central" if exe == "central_node" else "swarm_agent", exe)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id(17)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen([str(path), "--ros-args", *ros_args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        raise AssertionError(f"{exe} did not exit: {err[-500:]}") from None
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.mark.parametrize("exe,args,needle", [
    ("agent_node", ["-p", "agent_id:=10"], "agent_id: must be in 0..9"),
    ("agent_node", ["-p", "agent_id:=x"], "agent_id"),
    ("agent_node", ["-p", "agent_id:=1", "-p", "sensing_source:=radar"], "sensing_source: unknown source"),
    ("agent_node", ["-p", "agent_id:=1", "-p", "sensing_source:=topic"], "scan_input_topic"),
    ("agent_node", ["-p", "agent_id:=1", "-p", "scenario:=no_such_world"], "unknown scenario"),
    ("agent_node", ["-p", "agent_id:=1", "-p", "overrides:=\"{v_max: -1}\""], "v_max"),
    ("agent_group", ["-p", "count:=0"], "agent_ids"),
    ("central_node", ["-p", "seed:=-7"], "seed"),
    ("central_node", ["-p", "overrides:=\"[1, 2]\""], "overrides"),
])
def test_bad_parameters_exit_2_with_one_line(exe, args, needle):
    res = _run(exe, *args)
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert lines[0].startswith(f"{exe}: ") and needle in lines[0] and "Fix:" in lines[0], lines[0]


def test_topic_sensing_waits_for_the_lidar_and_republishes_it():
    """sensing_source:=topic (a real robot's lidar): the step waits for the lidar scan stamped t_k and
    the agent republishes it as /robot_<i>/scan for the planners."""
    from rclpy.parameter import Parameter

    h = Harness(offset=43)
    try:
        s = load_scenario("narrow_corners", check_path=False)
        sim = Rig(h, s)
        lidar = h.fake.create_publisher(LaserScan, "/lidar_front", SENSOR_QOS)
        agent = h.add(AgentNode(AGENT, context=h.ctx, parameter_overrides=[
            Parameter("sensing_source", Parameter.Type.STRING, "topic"),
            Parameter("scan_input_topic", Parameter.Type.STRING, "/lidar_front")]))
        h.spin_until(lambda: sim.world.status.get_subscription_count() >= 1 and lidar.get_subscription_count() >= 1
                     and h.fake.count_publishers(f"/robot_{AGENT}/scan") == 1, what="agent matched")
        pos = np.asarray(s.starts, dtype=np.float64)
        sim.world.publish_step(0, pos)
        h.spin_for(0.4)
        assert sim.cmds_at(0) == [] and agent.steps_done == 0  # no lidar scan for t_0 yet
        scan = LaserScan(header=convert.header(convert.ns_to_stamp(0), "robot_3/lidar"), angle_min=-1.0,
                         angle_increment=0.5, range_min=0.1, range_max=12.0)
        scan.ranges = [1.0, 2.0, float("inf"), 3.0, 4.0]
        lidar.publish(scan)
        h.spin_until(lambda: len(sim.cmds_at(0)) == 1 and sim.world.scans[AGENT],
                     what="step-0 cmd_vel and republished scan")
        got = sim.world.scans[AGENT][-1]
        assert got.header.frame_id == "robot_3/lidar" and len(got.ranges) == 5
        np.testing.assert_allclose(convert.scan_to_world_points(got, pos[AGENT]),
                                   convert.scan_to_world_points(scan, pos[AGENT]), atol=1e-6)
    finally:
        h.close()


def test_agent_real_time_sends_its_command_as_a_trajectory_with_held_plans_at_their_effect_time():
    """lockstep:=false: beside each cmd_vel the agent sends /robot_<i>/cmd_trajectory (issue 7.3) stamped
    with the pose sample: sample 0 is the cmd_vel, the rest swarm_core.command_trajectory.predict_commands,
    with a plan it holds but that is not in force yet switched in at its stamp + plan_latency."""
    from rclpy.parameter import Parameter  # noqa: PLC0415
    from swarm_core.command_trajectory import predict_commands  # noqa: PLC0415
    from swarm_msgs.msg import CommandTrajectory  # noqa: PLC0415

    h = Harness(offset=12)
    try:
        s = load_scenario("narrow_corners", check_path=False)
        p = s.params
        sim = Rig(h, s)
        trajs: dict[int, CommandTrajectory] = {}
        h.fake.create_subscription(CommandTrajectory, topics.cmd_trajectory_topic(AGENT),
                                   lambda m: trajs.__setitem__(convert.stamp_to_ns(m.header.stamp), m), COMMAND_QOS)
        agent = h.add(AgentNode(AGENT, context=h.ctx, parameter_overrides=[
            Parameter("lockstep", value=False), Parameter("use_sim_time", value=False),
            Parameter("plan_latency", value=0.2), Parameter("cmd_horizon", value=6)]))
        h.spin_until(lambda: sim.world.poses.get_subscription_count() >= 1 and sim.peers.goals.get_subscription_count()
                     >= 1 and len(h.fake.get_publishers_info_by_topic(topics.cmd_trajectory_topic(AGENT))) >= 1,
                     what="agent matched")
        sim.world.publish_map()
        pos = np.asarray(s.starts, dtype=np.float64).copy()
        pts = scan_points(pos, sim.peers.sensor.scan(pos, p.beta), p.beta, p.sensor_range)
        central = CentralPlanner(s, s.seed)
        plan = central.plan(pos, pts)
        sim.peers.goals.publish(convert.plan_to_goal_msg(plan, 1, convert.ns_to_stamp(0)))
        sim.peers.region.publish(convert.region_to_msg(central.first_region(), convert.ns_to_stamp(0), -1))
        h.spin_until(lambda: 1 in agent._goal_plans and 1 in agent._regions and agent._sensor is not None,
                     what="the plans and the map")
        ref = AgentBrain(AGENT, p)
        ref.set_goal(plan.goals[AGENT], center=plan.center)
        ref.on_region(central.first_region())

        t1 = 20 * 50_000_000  # 1.0 s: goals (stamp 0) are in force since 0.2 s
        sim.world.poses.publish(convert.array_to_pose_array(pos, convert.ns_to_stamp(t1)))
        h.spin_until(lambda: t1 in trajs and len(sim.world.cmds.get(t1, {}).get(AGENT, [])) == 1, what="tick 1")
        v0 = ref.command(pos)
        msg = trajs[t1]
        assert msg.header.frame_id == "world" and msg.dt == p.dt and len(msg.vx) == 6
        got = np.column_stack([msg.vx, msg.vy])
        np.testing.assert_array_equal(got[0], _vel(sim.world.cmds[t1][AGENT][0]))
        np.testing.assert_allclose(got, predict_commands(ref, pos, v0, p.dt, 6, t0=1.0), atol=1e-12)

        # goals seq 2 stamped 1.0 s takes effect at 1.2 s: the trajectory from 1.05 s switches at sample 3
        goals2 = plan.goals + np.array([0.5, -0.25])
        sim.peers.goals.publish(convert.plan_to_goal_msg(dataclasses.replace(plan, goals=goals2), 2,
                                                         convert.ns_to_stamp(t1)))
        h.spin_until(lambda: 2 in agent._goal_plans, what="goals seq 2")
        t2 = 21 * 50_000_000
        pos2 = pos + 0.01
        sim.world.poses.publish(convert.array_to_pose_array(pos2, convert.ns_to_stamp(t2)))
        h.spin_until(lambda: t2 in trajs, what="tick 2")
        v1 = ref.command(pos2)
        want = predict_commands(ref, pos2, v1, p.dt, 6, t0=1.05,
                                pending=[(1.2, lambda b: b.set_goal(goals2[AGENT], center=plan.center))])
        got = np.column_stack([trajs[t2].vx, trajs[t2].vy])
        np.testing.assert_allclose(got, want, atol=1e-12)
        without = predict_commands(ref, pos2, v1, p.dt, 6, t0=1.05)
        np.testing.assert_array_equal(got[:3], without[:3])  # the new goal switches in at 1.2 s, not before
        assert np.abs(got[3:] - without[3:]).min() > 1e-3
        assert agent._applied_goals_seq == 1  # not in force yet
    finally:
        h.close()
