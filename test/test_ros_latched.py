"""Agent start-up under rclpy's events executor: the step-0 stall of launch_swarm (about 1 run in 3-5).

Two ways an agent could stall the lockstep barrier at step 0, both seen in launcher runs (N = 10):

* its step-0 ``cmd_vel`` (reliable, volatile) was published before its writer had matched the sim's
  reader: the sim's reader had matched the agent's writer (so the sim started the clock), the
  other direction of discovery had not completed, and the command went to nobody (the recording
  held the agent's step-0 scans, no command);
* a latched (transient-local) sample sat in the reader's queue without the executor taking it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_harness import Harness  # noqa: E402  (first: names the fix when the workspace is not built)

from geometry_msgs.msg import PoseArray, TwistStamped  # noqa: E402
from swarm_ros import convert, topics  # noqa: E402
from swarm_agent.agent_node import AgentNode  # noqa: E402
from swarm_ros.qos import COMMAND_QOS, LATCHED_QOS, STATE_QOS  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402
from swarm_msgs.msg import MissionStatus, ObstacleMap  # noqa: E402

AGENT = 2


def _obstacle_map(s) -> ObstacleMap:
    return ObstacleMap(header=convert.header(convert.ns_to_stamp(0)), scenario=s.name,
                       bounds=convert.array_to_polygon(s.bounds),
                       obstacles=[convert.array_to_polygon(o) for o in s.obstacles])


def test_first_command_waits_for_a_matched_subscriber():
    """The sim's cmd_vel reader joins after the step-0 state arrived: the agent must still deliver its
    step-0 command (without the match check it is published to nobody and lost for good)."""
    h = Harness(offset=71)
    try:
        s = load_scenario("narrow_corners", check_path=False)
        node = h.fake
        obstacles = node.create_publisher(ObstacleMap, "/world/obstacles", LATCHED_QOS)
        poses = node.create_publisher(PoseArray, "/swarm/poses", STATE_QOS)
        status = node.create_publisher(MissionStatus, "/swarm/status", STATE_QOS)
        agent = h.add(AgentNode(AGENT, context=h.ctx))
        h.spin_until(lambda: status.get_subscription_count() >= 1 and poses.get_subscription_count() >= 1
                     and obstacles.get_subscription_count() >= 1, what="agent's inputs matched")
        obstacles.publish(_obstacle_map(s))
        pos = np.asarray(s.starts, dtype=np.float64)
        stamp = convert.ns_to_stamp(0)
        poses.publish(convert.array_to_pose_array(pos, stamp))
        status.publish(MissionStatus(header=convert.header(stamp), step=0, phase=0, distance_to_target=50.0))
        h.spin_until(lambda: agent._sensor is not None, what="obstacle map")  # noqa: SLF001
        h.spin_for(0.5)  # time to act, if the agent did not wait for a cmd_vel subscriber
        cmds: list[TwistStamped] = []
        node.create_subscription(TwistStamped, f"/robot_{AGENT}/cmd_vel", cmds.append, COMMAND_QOS)
        h.spin_until(lambda: len(cmds) >= 1, timeout=5.0, what="the step-0 cmd_vel at a late subscriber")
        h.spin_for(0.3)
        assert [convert.stamp_to_ns(c.header.stamp) for c in cmds] == [0]  # exactly once
        assert agent.steps_done == 1 and agent.last_step == 0
    finally:
        h.close()


def test_queued_latched_samples_are_taken_without_an_event():
    """A transient-local sample queued in the reader with no executor event is taken by the agent's
    start-up drain (here the agent is never attached to an executor, so no event can deliver it)."""
    h = Harness(offset=72)
    agent = None
    try:
        s = load_scenario("narrow_corners", check_path=False)
        obstacles = h.fake.create_publisher(ObstacleMap, "/world/obstacles", LATCHED_QOS)
        obstacles.publish(_obstacle_map(s))
        agent = AgentNode(AGENT, context=h.ctx)  # not added to the executor
        taken = 0
        h.spin_until(lambda: agent._latched_subs[-1].get_publisher_count() >= 1, what="map publisher matched")  # noqa: SLF001
        deadline = 50
        while taken == 0 and deadline:
            h.spin_for(0.1)
            taken = agent.take_queued_latched()
            deadline -= 1
        assert taken == 1 and agent._sensor is not None  # noqa: SLF001
        assert agent.take_queued_latched() == 0  # nothing left, nothing handled twice
    finally:
        if agent is not None:
            agent.destroy_node()
        h.close()


def test_central_holds_its_first_ack_until_a_subscriber_matched():
    """Same loss for the central node's step-0 ack (volatile): the sim's ack reader joins after the
    central node has planned step 0; the ack must still arrive, exactly once."""
    from sensor_msgs.msg import LaserScan
    from swarm_ros.qos import ACK_QOS, SENSOR_QOS
    from swarm_central.central_node import CentralNode
    from swarm_core.roles import WorldModel
    from swarm_msgs.msg import StepAck

    h = Harness(offset=73)
    try:
        s = load_scenario("narrow_corners", check_path=False)
        p, n = s.params, s.n_agents
        fake = h.fake
        scan_pubs = [fake.create_publisher(LaserScan, topics.scan_topic(i), SENSOR_QOS) for i in range(n)]
        poses = fake.create_publisher(PoseArray, "/swarm/poses", STATE_QOS)
        status = fake.create_publisher(MissionStatus, "/swarm/status", STATE_QOS)
        central = h.add(CentralNode(context=h.ctx))
        h.spin_until(lambda: status.get_subscription_count() >= 1 and poses.get_subscription_count() >= 1,
                     what="central subscribed to the step")
        world = WorldModel(s, s.seed)
        ranges, _ = world.sense()
        stamp = convert.ns_to_stamp(0)
        poses.publish(convert.array_to_pose_array(world.positions, stamp))
        status.publish(MissionStatus(header=convert.header(stamp), step=0))
        for i in range(n):
            scan_pubs[i].publish(convert.ranges_to_scan(ranges[i], stamp, i, p.beta, p.sensor_range))
        h.spin_until(lambda: central.plan is not None, what="the step-0 plan")
        h.spin_for(0.5)  # time to ack, if the node did not wait for an ack subscriber
        acks: list[StepAck] = []
        fake.create_subscription(StepAck, "/swarm/step_ack", acks.append, ACK_QOS)
        h.spin_until(lambda: len(acks) >= 1, timeout=5.0, what="the step-0 ack at a late subscriber")
        h.spin_for(0.3)
        assert [(a.step, a.goals_seq, a.region_seq) for a in acks] == [(0, 1, 1)]
        assert central.last_step == 0
    finally:
        h.close()
