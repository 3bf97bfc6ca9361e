"""world_sim (swarm_sim.world_sim.WorldSimNode) in-process, with fake agents and a fake central node.

Checks the parameters, the discovery gate (no /clock before every node is matched, missing nodes
named), the lockstep barrier (every cmd_vel of step k, the ack of the planner in charge and every
plan it names), the integration, phase tracking, failures (blocked region, a node that exits,
discovery timeout) and that the bag is readable afterwards. Own rclpy context and ROS domain.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_harness import Harness  # noqa: E402  (first: names the fix when the workspace is not built)

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point, PoseArray, TwistStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from swarm_core.results.bagio import read_bag  # noqa: E402
from swarm_core.dynamics import integrate, saturate  # noqa: E402
from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.reasons import blocked_reason  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402
from swarm_msgs.msg import GoalAssignment, MissionStatus, StepAck, VirtualRegion  # noqa: E402
from swarm_ros.qos import AGENT_COMMAND_QOS, command_watch_lease_s  # noqa: E402
from swarm_sim.world_sim import WorldSimNode  # noqa: E402

N = 4
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _params(tmp: Path | None, **extra) -> list[Parameter]:
    values = {"scenario": "narrow_corners", "n_agents": N, "seed": 3, "discovery_timeout": 20.0,
              "step_timeout": 20.0, "scan_grace": 0.0, "markers_period": 0.0}
    if tmp is not None:
        values["out_dir"] = str(tmp)
    else:
        values["record"] = False
    values.update(extra)
    return [Parameter(k, value=v) for k, v in values.items()]


class FakeSwarm:
    """N fake agent nodes (namespace robot_<i>) and a fake central node, as the sim expects them."""

    def __init__(self, h: Harness) -> None:
        self.h = h
        self.status: dict[int, MissionStatus] = {}
        self.poses: dict[int, PoseArray] = {}
        self.clock: list[Clock] = []
        self.agents = []
        self.cmd_pubs = []
        self.scan_pubs = []
        for i in range(N):
            node = h.add(Node("agent", namespace=f"/robot_{i}", context=h.ctx))
            self.cmd_pubs.append(node.create_publisher(TwistStamped, f"/robot_{i}/cmd_vel", AGENT_COMMAND_QOS))
            self.scan_pubs.append(node.create_publisher(LaserScan, f"/robot_{i}/scan", qos_profile_sensor_data))
            node.create_subscription(MissionStatus, "/swarm/status", lambda m: None, RELIABLE)
            node.create_subscription(PoseArray, "/swarm/poses", lambda m: None, RELIABLE)
            self.agents.append(node)
        c = self.central = h.add(Node("central", context=h.ctx))
        self.goals_pub = c.create_publisher(GoalAssignment, "/swarm/goals", LATCHED)
        self.region_pub = c.create_publisher(VirtualRegion, "/swarm/region", LATCHED)
        self.ack_pub = c.create_publisher(StepAck, "/swarm/step_ack", RELIABLE)
        c.create_subscription(MissionStatus, "/swarm/status", lambda m: None, RELIABLE)
        c.create_subscription(PoseArray, "/swarm/poses", lambda m: None, RELIABLE)
        # the test's own view of the sim's output
        h.fake.create_subscription(MissionStatus, "/swarm/status", lambda m: self.status.__setitem__(m.step, m),
                                   RELIABLE)
        h.fake.create_subscription(PoseArray, "/swarm/poses", self._on_poses, RELIABLE)
        h.fake.create_subscription(Clock, "/clock", self.clock.append, RELIABLE)

    def _on_poses(self, m: PoseArray) -> None:
        self.poses[round((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec) / 0.05)] = m

    def act(self, step: int, velocities: np.ndarray, agents=range(N)) -> None:
        stamp = self.status[step].header.stamp
        for i in agents:
            msg = TwistStamped(header=Header(stamp=stamp, frame_id="world"))
            msg.twist.linear.x, msg.twist.linear.y = float(velocities[i, 0]), float(velocities[i, 1])
            self.scan_pubs[i].publish(LaserScan(header=Header(stamp=stamp, frame_id=f"robot_{i}/base_link")))
            self.cmd_pubs[i].publish(msg)

    def ack(self, step: int, **seqs) -> None:
        self.ack_pub.publish(StepAck(header=Header(stamp=self.status[step].header.stamp), node="central",
                                     step=step, **seqs))


def _positions(m: PoseArray) -> np.ndarray:
    return np.array([[p.position.x, p.position.y] for p in m.poses])


def test_cdr_templates_equal_rclpy_serialisation_and_commands_parse():
    from geometry_msgs.msg import Pose, Quaternion
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from swarm_msgs.msg import CommandTrajectory
    from rosgraph_msgs.msg import Clock
    from swarm_ros.cdr import (ClockTemplate, CommandTrajectoryTemplate, OdometryTemplate, PoseArrayTemplate,
                               TwistStampedTemplate, read_odometry, read_stamp, read_twist_stamped)

    rng = np.random.default_rng(0)
    clock = ClockTemplate()
    for ns in (0, 1, 999_999_999, 1_000_000_000, 3_123_456_789, 2**31 * 10**9 - 1):
        want = Clock(clock=Time(sec=ns // 10**9, nanosec=ns % 10**9))
        assert clock.serialize(ns) == serialize_message(want) and deserialize_message(clock.serialize(ns), Clock) == want
    q = Quaternion(z=0.2, w=0.98)
    for child in ("robot_0/base_link", "robot_12/base_link", "r"):
        o = Odometry()
        o.header.frame_id, o.child_frame_id, o.pose.pose.orientation = "world", child, q
        tpl = OdometryTemplate(o)
        for _ in range(3):
            x, y, vx, vy = rng.normal(size=4) * 50
            ns = int(rng.integers(0, 10**12))
            o.header.stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
            o.pose.pose.position.x, o.pose.pose.position.y = x, y
            o.twist.twist.linear.x, o.twist.twist.linear.y = vx, vy
            # equal as messages (CDR padding bytes are unspecified, so bytes may differ there)
            data = tpl.serialize(ns, x, y, vx, vy)
            assert len(data) == len(serialize_message(o)) and deserialize_message(data, Odometry) == o
            assert read_odometry(serialize_message(o)) == (ns, x, y, vx, vy)
    for n in (1, 2, 7):
        pa = PoseArray(header=Header(frame_id="world"), poses=[Pose(orientation=q) for _ in range(n)])
        tpl = PoseArrayTemplate(pa)
        pos = rng.normal(size=(n, 2)) * 30
        for i, p in enumerate(pa.poses):
            p.position.x, p.position.y = pos[i]
        pa.header.stamp = Time(sec=12, nanosec=50_000_000)
        data = tpl.serialize(12_050_000_000, pos)
        assert len(data) == len(serialize_message(pa)) and deserialize_message(data, PoseArray) == pa
    for frame in ("", "w", "world", "robot_3/base_link", "abcdefg"):
        m = TwistStamped(header=Header(stamp=Time(sec=3, nanosec=7), frame_id=frame))
        m.twist.linear.x, m.twist.linear.y = 0.125, -2.5
        data = serialize_message(m)
        assert read_twist_stamped(data) == (3_000_000_007, 0.125, -2.5)
        assert read_stamp(data, TwistStamped) == 3_000_000_007
        assert deserialize_message(TwistStampedTemplate(frame).serialize(3_000_000_007, 0.125, -2.5), TwistStamped) == m
        for h in (1, 2, 80):
            v = rng.normal(size=(h, 2))
            traj = deserialize_message(CommandTrajectoryTemplate(frame, h).serialize(3_000_000_007, 0.05, v),
                                       CommandTrajectory)
            assert traj.header == m.header and traj.dt == 0.05
            assert list(traj.vx) == v[:, 0].tolist() and list(traj.vy) == v[:, 1].tolist()


def test_parameters_are_validated():
    h = Harness(offset=61)
    try:
        cases = [([Parameter("mode", value="fast")], "mode"),
                 ([Parameter("rate", value=-2.0)], "rate"),
                 ([Parameter("use_sim_time", value=True)], "use_sim_time"),
                 ([Parameter("record", value=True)], "out_dir"),
                 ([Parameter("scenario", value="no_such_world")], "no_such_world"),
                 ([Parameter("executor", value="fancy")], "executor")]
        for extra, word in cases:
            with pytest.raises(ConfigError) as err:
                WorldSimNode(context=h.ctx, parameter_overrides=_params(None) + extra)
            assert word in str(err.value) and "Fix:" in str(err.value), str(err.value)
    finally:
        h.close()


def test_discovery_check_is_incremental_and_a_stale_liveliness_loss_counts_as_alive():
    """world_sim's start gate: an agent found once is not asked again until a full pass; a cmd_vel writer still
    matched 30 s (LIVELINESS_STALE_S) after its liveliness loss counts as alive, a fresh loss keeps it missing."""
    import time

    from swarm_sim.world_sim import LIVELINESS_STALE_S

    h = Harness(offset=63)
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(None)))  # no recording
        cmd = h.fake.create_publisher(TwistStamped, "/robot_0/cmd_vel", AGENT_COMMAND_QOS)
        scan = h.fake.create_publisher(LaserScan, "/robot_0/scan", qos_profile_sensor_data)
        h.spin_until(lambda: cmd.get_subscription_count() >= 1 and scan.get_subscription_count() >= 1,
                     what="robot_0's publishers matched")
        h.spin_until(lambda: not any(m.startswith("robot_0 ") for m in sim.missing_peers()), what="robot_0 found")
        assert any(m.startswith("robot_1 ") for m in sim.missing_peers())  # the others still missing: no clock
        sim._not_alive_since[0] = time.monotonic() - 1.0  # a fresh loss (e.g. a restart): missing again
        assert any(m.startswith("robot_0 (its /robot_0/cmd_vel writer lost its liveliness") for m in sim.missing_peers())
        assert any(m.startswith("robot_0 ") for m in sim.missing_peers(full=False))  # a lost one is asked again
        sim._not_alive_since[0] = time.monotonic() - LIVELINESS_STALE_S - 1.0  # still matched past the lease
        assert not any(m.startswith("robot_0 ") for m in sim.missing_peers())
        del sim._not_alive_since[0]
        h.fake.destroy_publisher(cmd)  # gone: an incremental pass keeps it as found, the full pass does not
        h.spin_until(lambda: any(m.startswith("robot_0 (no publisher") for m in sim.missing_peers()),
                     what="robot_0 missing after its publisher left")
    finally:
        h.close()


def test_one_cmd_vel_reader_per_agent_and_a_writer_without_lease_is_named():
    """world_sim holds one reader per agent's cmd_vel (it requests the 1 s liveliness lease): with a second one
    Fast DDS would address every command to all of the sim's readers (qos docstring). A writer offering no
    lease (``ros2 topic pub``, a default-QoS node) does not match: the sim names it, and the start gate says
    why robot_0 is missing."""
    from rclpy.event_handler import PublisherEventCallbacks

    h = Harness(offset=76)
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(None)))
        told = []
        plain = h.fake.create_publisher(TwistStamped, "/robot_0/cmd_vel", 10,
                                        event_callbacks=PublisherEventCallbacks(incompatible_qos=told.append))
        good = h.fake.create_publisher(TwistStamped, "/robot_1/cmd_vel", AGENT_COMMAND_QOS)
        h.spin_until(lambda: good.get_subscription_count() >= 1 and 0 in sim.incompatible_cmd_vel and told,
                     what="robot_1's writer matched and robot_0's told incompatible")
        assert plain.get_subscription_count() == 0
        assert any(m.startswith("robot_0 (no publisher on /robot_0/cmd_vel; one offers incompatible QoS")
                   for m in sim.missing_peers())
        assert 1 not in sim.incompatible_cmd_vel
        def sim_readers(i: int) -> list:
            return [e for e in h.fake.get_subscriptions_info_by_topic(f"/robot_{i}/cmd_vel") if e.node_name == "world_sim"]

        h.spin_until(lambda: all(sim_readers(i) for i in range(N)), what="the sim's cmd_vel readers in the graph")
        assert [len(sim_readers(i)) for i in range(N)] == [1] * N
        # the lease the readers request: 1 s in a small run, N / 100 s from N = 100 on (the agents offer 1 s)
        lease = sim._subs["/robot_0/cmd_vel"].qos_profile.liveliness_lease_duration
        assert sim.watch_lease_s == 1.0 and lease.nanoseconds == 1_000_000_000
        assert command_watch_lease_s(100) == 1.0 and command_watch_lease_s(1000) == 10.0
    finally:
        h.close()


def test_a_command_after_a_liveliness_loss_is_proof_of_life():
    """Fast DDS may miss reporting a writer's recovery (N = 1000, loaded start-up): world_sim then believes the
    agent's own commands, but only one stamped later than the sim time at which the loss was reported (an
    older one may predate a death); once believed, the in-run rule no longer takes the agent as killed.
    Before the clock starts the liveliness changes are only counted. In lockstep the grace grows with the
    longest recent step, below half the step timeout."""
    import time
    from types import SimpleNamespace

    from swarm_sim.world_sim import LIVELINESS_GRACE_S

    h = Harness(offset=68)
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(None)))
        cmd = h.fake.create_publisher(TwistStamped, "/robot_0/cmd_vel", AGENT_COMMAND_QOS)
        h.spin_until(lambda: cmd.get_subscription_count() >= 1, what="robot_0's cmd_vel matched")
        # before the clock: a loss and a recovery are counted (no log line each), the loss's sim time kept
        sim._on_liveliness(0, SimpleNamespace(alive_count=0))
        assert sim._start_flaps == [1, 0] and 0 in sim._not_alive_since and sim._not_alive_sim_ns[0] == 0
        sim._on_liveliness(0, SimpleNamespace(alive_count=1))
        assert sim._start_flaps == [1, 1] and 0 not in sim._not_alive_since and 0 not in sim._not_alive_sim_ns
        sim._on_liveliness(0, SimpleNamespace(alive_count=0))  # lost at step 0 (t = 0)
        now = time.monotonic()
        since = sim._not_alive_since[0] = now - LIVELINESS_GRACE_S - 5.0
        assert "stopped asserting its /robot_0/cmd_vel liveliness" in sim._gone_why(0, now)
        sim._step_walls.extend([0.02, 4.0])  # a slow step lately (a large swarm): the grace is twice the longest
        assert sim._liveliness_grace() == 8.0 and sim._gone_why(0, now) == ""
        sim._step_walls.append(30.0)  # capped at half the step timeout (20 s here)
        assert sim._liveliness_grace() == 10.0
        sim._step_walls.clear()
        assert sim._liveliness_grace() == LIVELINESS_GRACE_S and sim._gone_why(0, now) != ""
        sim._cmd_while_not_alive(0, 0)  # computed from the state of the loss's own step: may predate a death
        assert sim._not_alive_since.get(0) == since
        sim.faults.health.frozen[0] = 10  # frozen by a fault: its own rules apply
        sim._cmd_while_not_alive(0, sim.dt_ns)
        assert 0 in sim._not_alive_since
        del sim.faults.health.frozen[0]
        sim._cmd_while_not_alive(0, sim.dt_ns)  # a later step's command: the agent acted after the loss
        assert 0 not in sim._not_alive_since and 0 not in sim._not_alive_sim_ns
        assert sim._gone_why(0, time.monotonic()) == ""
        h.fake.destroy_publisher(cmd)  # its death is then seen when it leaves the graph
        h.spin_until(lambda: sim._gone_why(0, time.monotonic()).startswith("left the graph"),
                     what="robot_0 gone once its publisher left")
    finally:
        h.close()


def test_discovery_gate_barrier_integration_phases_and_blocked_region(tmp_path):
    h = Harness(offset=62)
    sim = None
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(tmp_path)))
        swarm_view = []
        h.fake.create_subscription(Clock, "/clock", swarm_view.append, RELIABLE)
        h.spin_for(0.5)
        assert not swarm_view, "the clock must not start before every node is matched"
        missing = " ".join(sim.missing_peers())
        assert "robot_0" in missing and "central" in missing
        fake = FakeSwarm(h)
        h.spin_until(lambda: 0 in fake.status, 20.0, "the step-0 status once every fake node is matched")
        assert fake.status[0].phase == MissionStatus.PLANNING and fake.clock[0].clock == Time(sec=0, nanosec=0)
        s = load_scenario("narrow_corners", n_agents=N, seed=3, check_path=False)
        p0 = _positions(fake.poses[0])
        np.testing.assert_array_equal(p0, s.starts)

        # step 0: three commands and the ack are not enough; the fourth command releases the step
        v = np.array([[0.5, 0.0], [0.0, -0.5], [3.0, 4.0], [0.1, 0.2]])  # agent 2 is over v_max
        fake.act(0, v, agents=[0, 1, 2])
        fake.ack(0)
        h.spin_for(0.5)
        assert 1 not in fake.status, "the sim advanced without robot_3's cmd_vel"
        fake.act(0, v, agents=[3])
        h.spin_until(lambda: 1 in fake.status and 1 in fake.poses, 10.0, "step 1")
        expected = integrate(s.starts, saturate(v, s.params.v_max), s.params.dt)
        np.testing.assert_allclose(_positions(fake.poses[1]), expected, rtol=0, atol=1e-12)

        # step 1: the ack names goals seq 1, which has not arrived: the barrier waits for it
        fake.act(1, np.zeros((N, 2)))
        fake.ack(1, goals_seq=1)
        h.spin_for(0.5)
        assert 2 not in fake.status, "the sim advanced before the plan named in the ack arrived"
        goals = s.starts + 1.0
        fake.goals_pub.publish(GoalAssignment(seq=1, center=Point(x=1.0, y=1.0), agent_ids=list(range(N)),
                                              goals=[Point(x=float(x), y=float(y)) for x, y in goals]))
        h.spin_until(lambda: 2 in fake.status, 10.0, "step 2 after the goals arrived")
        st2 = fake.status[2]
        assert st2.phase == MissionStatus.FORMING and st2.goals_seq == 1
        np.testing.assert_array_equal(sim.world.goals, goals)

        # step 2: a blocked region named in the ack fails the mission without integrating
        fake.region_pub.publish(VirtualRegion(seq=1, center=Point(x=1.0, y=1.0), radius=8.5,
                                              mode=VirtualRegion.MODE_BLOCKED, planner_id=-1))  # the central's
        fake.act(2, np.zeros((N, 2)))
        fake.ack(2, goals_seq=1, region_seq=1)
        h.spin_until(lambda: sim.done, 10.0, "the mission to fail on the blocked region")
        assert sim.exit_code == 1 and sim.failure == blocked_reason(1)  # the headless runner's text
        h.spin_until(lambda: fake.status.get(2) is not None and fake.status[2].phase == MissionStatus.FAILED,
                     5.0, "the final FAILED status")
        assert fake.status[2].failure_reason == blocked_reason(1)
    finally:
        if sim is not None:
            sim.close_recording()
        h.close()
    counts: dict[str, int] = {}
    statuses = []
    for m in read_bag(tmp_path / "bag"):
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if m.topic == "/swarm/status":
            statuses.append(m.log_time_ns)
    assert counts["/robot_3/cmd_vel"] == 3 and counts["/robot_0/cmd_vel"] == 3
    assert counts["/swarm/goals"] == 1 and counts["/swarm/region"] == 1 and counts["/swarm/step_ack"] == 3
    assert counts["/swarm/status"] == 4 and counts["/swarm/poses"] == 3 and counts["/world/obstacles"] == 1
    assert statuses == sorted(statuses) and statuses[-1] == 2 * 50_000_000, "log_time is sim time"


def test_central_exit_fails_the_mission_naming_it():
    h = Harness(offset=63)
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(None)))
        fake = FakeSwarm(h)
        h.spin_until(lambda: 0 in fake.status, 20.0, "step 0")
        h.executor.remove_node(fake.central)
        h.nodes.remove(fake.central)
        fake.central.destroy_node()
        h.spin_until(lambda: sim.done, 10.0, "the sim to notice that the central node left")
        assert sim.exit_code == 1 and "central node exited" in sim.failure
    finally:
        h.close()


def test_a_failure_in_the_central_nodes_ack_ends_the_mission_with_its_words():
    """The central node that cannot plan sends the step's ack with the mission's failure reason (the headless
    runner's words, swarm_core.reasons) before it exits: the sim fails with that text, not only "exited"."""
    h = Harness(offset=77)
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(None)))
        fake = FakeSwarm(h)
        h.spin_until(lambda: 0 in fake.status, 20.0, "step 0")
        reason = "no clear re-plan: agent rows [3] have no goal whose straight path keeps clear of the standing robots"
        fake.ack(0, failure=reason)
        h.spin_until(lambda: sim.done, 10.0, "the sim to end the mission")
        assert sim.exit_code == 1 and sim.failure == reason
        h.spin_until(lambda: any(m.phase == MissionStatus.FAILED and m.failure_reason == reason
                                 for m in fake.status.values()), 10.0, "the final status")
    finally:
        h.close()


def test_an_agent_that_exits_unasked_is_taken_as_killed_not_a_dead_mission():
    """Issue 11: an agent node that leaves the graph with no fault injected is a kill at the step under way
    (SwarmHealth.died), so the protocol's loss rules decide; the mission does not end "node died"."""
    h = Harness(offset=64)
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(None)))
        fake = FakeSwarm(h)
        h.spin_until(lambda: 0 in fake.status, 20.0, "step 0")
        node = fake.agents[2]
        h.executor.remove_node(node)
        h.nodes.remove(node)
        node.destroy_node()
        h.spin_until(lambda: 2 in sim.faults.health.dead, 10.0, "the sim to notice that robot_2 left")
        (ev,) = [e for e in sim.faults.health.events if e["kind"] == "fault"]
        assert ev["agent"] == 2 and ev["fault"]["observed"] and "left the graph" in ev["detail"], ev
        assert not sim.done and not sim.faults.acts(2)
    finally:
        h.close()


def test_discovery_timeout_names_who_is_missing_and_leaves_a_readable_bag(tmp_path):
    h = Harness(offset=65)
    sim = None
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(tmp_path, discovery_timeout=1.0)))
        h.spin_until(lambda: sim.done, 10.0, "the discovery timeout")
        assert sim.exit_code == 1
        assert "discovery timeout" in sim.failure and "robot_0" in sim.failure and "central" in sim.failure
    finally:
        if sim is not None:
            sim.close_recording()
        h.close()
    topics = [m.topic for m in read_bag(tmp_path / "bag")]
    assert "/swarm/status" in topics and "/world/obstacles" in topics
    from swarm_core.results.run_summary import summary_from_bag
    summary = summary_from_bag(tmp_path / "bag", 0.05)
    assert summary["reached_target"] is False and "discovery timeout" in summary["failure_reason"]


def test_realtime_mode_steps_on_the_wall_clock_with_the_latest_commands():
    h = Harness(offset=66)
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(None, mode="realtime", rate=20.0)))
        fake = FakeSwarm(h)
        h.spin_until(lambda: 0 in fake.status, 20.0, "step 0")
        # no command and no ack: the world still advances on the wall clock (20 x real time: 1 step / 2.5 ms)
        h.spin_until(lambda: len(fake.status) >= 5, 10.0, "steps without any ack")
        s = load_scenario("narrow_corners", n_agents=N, seed=3, check_path=False)
        v = np.tile([0.4, -0.2], (N, 1))
        fake.act(max(fake.status), v)
        h.spin_until(lambda: sim.latest_cmds[N - 1, 0] == 0.4, 10.0, "the commands to reach the sim")
        k0 = sim.world.step_index
        p0 = sim.world.positions.copy()
        h.spin_until(lambda: sim.world.step_index >= k0 + 10, 10.0, "ten more steps")
        steps = sim.world.step_index - k0
        np.testing.assert_allclose(sim.world.positions - p0, np.tile(v * s.params.dt * steps, (1, 1)), atol=1e-9)
        assert fake.clock[-1].clock.sec * 10**9 + fake.clock[-1].clock.nanosec >= (k0 + 5) * 50_000_000
    finally:
        h.close()


def test_realtime_robots_follow_command_trajectories_between_messages():
    """Real time: a robot runs its agent's newest /robot_<i>/cmd_trajectory sample by sample (issue 7.3);
    an older stamp is ignored; a robot whose agent sends none keeps its latest cmd_vel."""
    from swarm_msgs.msg import CommandTrajectory  # noqa: PLC0415

    h = Harness(offset=67)
    try:
        sim = h.add(WorldSimNode(context=h.ctx, parameter_overrides=_params(None, mode="realtime", rate=20.0)))
        fake = FakeSwarm(h)
        traj_pub = fake.agents[0].create_publisher(CommandTrajectory, "/robot_0/cmd_trajectory", RELIABLE)
        h.spin_until(lambda: 0 in fake.status and traj_pub.get_subscription_count() >= 1, 20.0, "step 0")
        dt = load_scenario("narrow_corners", n_agents=N, seed=3, check_path=False).params.dt
        k1 = sim.world.step_index + 200  # 0.5 wall s ahead: the trajectory is held until its stamp
        samples = np.array([[0.1 * j, -0.05 * j] for j in range(1, 11)] + [[0.0, 0.0]])
        stamp = Time(sec=(k1 * 50_000_000) // 10**9, nanosec=(k1 * 50_000_000) % 10**9)
        traj_pub.publish(CommandTrajectory(header=Header(stamp=stamp, frame_id="world"), dt=dt,
                                           vx=samples[:, 0].tolist(), vy=samples[:, 1].tolist()))
        h.spin_until(lambda: sim.follower.newest(0) is not None, 10.0, "the trajectory to reach the sim")
        old = Time(sec=stamp.sec - 1, nanosec=stamp.nanosec)  # reordered: older than the one held
        traj_pub.publish(CommandTrajectory(header=Header(stamp=old, frame_id="world"), dt=dt, vx=[5.0], vy=[5.0]))
        p0 = sim.world.positions.copy()
        assert sim.world.step_index < k1, "the sim passed the trajectory's stamp before it arrived"
        h.spin_until(lambda: sim.world.step_index >= k1 + 20, 20.0, "the trajectory's end")
        moved = sim.world.positions - p0
        np.testing.assert_allclose(moved[0], samples.sum(axis=0) * dt, atol=1e-9)  # every sample once, then 0
        np.testing.assert_allclose(moved[1:], 0.0, atol=1e-12)
        c = sim.follower.counts
        assert c.fresh[0] >= 1 and c.predicted[0] == 10 and c.none[1] > 0
    finally:
        h.close()
