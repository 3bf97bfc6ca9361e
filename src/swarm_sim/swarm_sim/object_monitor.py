"""``object_monitor``: the object, its fragility and the mission's end in a run without world_sim.

``lib/swarm_sim/object_monitor``. When the robots move themselves (real robots, or the
``swarm_robots`` stand-ins) nothing simulates the world, but the carried object must still be
watched and the mission ended. This node wraps :class:`swarm_core.monitor.MissionMonitor` (the
simulator's rules: :func:`~swarm_core.protocol.phase_in_force`, :class:`~swarm_core.object_model.ObjectModel`,
:meth:`~swarm_core.protocol.Schedule.arrived`):

* takes ``/swarm/poses`` (the pose source's samples) and the plans (``/swarm/goals``, ``/swarm/region``,
  ``/swarm/load``, ``/swarm/master``, latched);
* publishes, per pose sample and with its stamp, ``/swarm/object`` (ObjectState) and
  ``/swarm/status`` (MissionStatus: phase, the seqs in force, master, distance to T, failure), and
  once ``/world/obstacles`` (latched: the map, for the record, the report and viewers);
* ends the mission ARRIVED (exit 0) or FAILED (exit 1: object broken, collision, blocked region,
  ``max_time``, no pose sample for ``pose_timeout`` s or none ``start_timeout`` s after its start, or an
  agent's ``cmd_vel`` publisher gone),
  after its final status has been acknowledged by every reader (the recorder among them).

It starts watching (subscribes to the poses) only when ``expect_subscribers`` readers of
``/swarm/status`` are matched, so the first status is everybody's. On a real swarm the same node
runs on the operator's computer; the object's state is then what it infers from the robots' poses
(a load cell or a camera on the object would replace that inference, publishing the same ObjectState).

Parameters: the mission ones (``scenario``, ``n_agents``, ``seed``, ``overrides``),
``expect_subscribers`` (int, default 0), ``pose_timeout`` (wall s, default 5), ``start_timeout``
(wall s from its start to the first pose sample, default 90). ``use_sim_time``
stays false. Exit code: 0 arrived, 1 failed, 2 bad parameters, 130 interrupted.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from geometry_msgs.msg import Point, PoseArray
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.subscription import Subscription
from std_msgs.msg import Header
from swarm_core.errors import ConfigError
from swarm_core.monitor import MissionMonitor, Observation
from swarm_core.vocabulary import REGION_MODES, MissionPhase, agent_name
from swarm_msgs.msg import GoalAssignment, MasterDesignation, MissionStatus, ObjectLoad, ObjectState, ObstacleMap, \
    VirtualRegion
from swarm_ros import convert, topics
from swarm_ros.node_common import check_positive, declare_mission, run_node_main
from swarm_ros.qos import LATCHED_QOS, LATCHED_SUB_QOS, STATE_QOS

EXIT_ARRIVED, EXIT_FAILED, EXIT_CONFIG, EXIT_INTERRUPTED = 0, 1, 2, 130


class ObjectMonitorNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__("object_monitor")
        if self.get_parameter("use_sim_time").value:
            raise ConfigError("use_sim_time", "the monitor runs on the robots' clock", "do not set use_sim_time")
        self.scenario = declare_mission(self)
        self.n = self.scenario.n_agents
        self.expect = int(self.declare_parameter("expect_subscribers", 0).value)
        self.pose_timeout = check_positive("pose_timeout", self.declare_parameter("pose_timeout", 5.0).value,
                                           "pass pose_timeout:=5.0 (wall s)")
        self.start_timeout = check_positive("start_timeout", self.declare_parameter("start_timeout", 90.0).value,
                                            "pass start_timeout:=90.0 (wall s)")
        self.monitor = MissionMonitor(self.scenario)
        self.done = False
        self.exit_code = EXIT_INTERRUPTED
        self.samples = 0
        self.last_sample_wall: float | None = None
        self._stamp = convert.ns_to_stamp(0)
        self._status_pub = self.create_publisher(MissionStatus, topics.STATUS, STATE_QOS)
        self._object_pub = self.create_publisher(ObjectState, topics.OBJECT, STATE_QOS)
        self._map_pub = self.create_publisher(ObstacleMap, topics.OBSTACLES, LATCHED_QOS)
        self._publish_map()
        for typ, topic, cb in ((GoalAssignment, topics.GOALS, self._on_goals), (VirtualRegion, topics.REGION,
                               self._on_region), (ObjectLoad, topics.LOAD, self._on_load),
                               (MasterDesignation, topics.MASTER, self._on_master)):
            self.create_subscription(typ, topic, cb, LATCHED_SUB_QOS)
        self._poses_sub: Subscription | None = None
        self._created = time.monotonic()
        self.create_timer(0.25, self._watch)
        self.get_logger().info(f"object monitor up: scenario '{self.scenario.name}', N = {self.n}"
                               f"{f'; waiting for {self.expect} {topics.STATUS} subscribers' if self.expect else ''}")

    # --- inputs ---------------------------------------------------------------------------------
    def _on_goals(self, msg: GoalAssignment) -> None:
        try:
            plan = convert.goal_msg_to_plan(msg, self.n)
        except ConfigError as exc:
            self.get_logger().error(f"ignoring {topics.GOALS} seq {msg.seq}: {exc}")
            return
        self.monitor.on_goals(int(msg.seq), plan.center, plan.goals)

    def _on_region(self, msg: VirtualRegion) -> None:
        if not 0 <= int(msg.mode) < len(REGION_MODES):
            self.get_logger().error(f"ignoring {topics.REGION} seq {msg.seq}: unknown mode {msg.mode}")
            return
        self.monitor.on_region(int(msg.seq), np.array([msg.center.x, msg.center.y]), REGION_MODES[int(msg.mode)])

    def _on_load(self, msg: ObjectLoad) -> None:
        self.monitor.on_load(int(msg.seq), np.array([msg.center.x, msg.center.y]))

    def _on_master(self, msg: MasterDesignation) -> None:
        self.monitor.on_master(int(msg.term), int(msg.master_id))

    def _on_poses(self, data: bytes) -> None:
        if self.done:
            return
        try:
            stamp_ns, pos = convert.pose_array_cdr_to_array(data, self.n)
        except ConfigError as exc:
            self.get_logger().error(f"ignoring {topics.POSES}: {exc}", throttle_duration_sec=5.0)
            return
        self.samples += 1
        self.last_sample_wall = time.monotonic()
        self._stamp = convert.ns_to_stamp(stamp_ns)
        obs = self.monitor.observe(stamp_ns * 1e-9, pos)
        self._publish(obs)
        if obs.phase.ended:
            self._end(obs)

    # --- watchdog -----------------------------------------------------------------------------------
    def _watch(self) -> None:
        if self.done:
            return
        now = time.monotonic()
        if self.last_sample_wall is None and now - self._created > self.start_timeout:
            self._fail(f"start-up timeout: no {topics.POSES} sample {self.start_timeout:g} s after the monitor "
                       "started (a node did not come up or match: see the logs of the drivers, lidars, agents "
                       "and the pose source)")
            return
        if self._poses_sub is None:
            if self._status_pub.get_subscription_count() >= self.expect:
                self._poses_sub = self.create_subscription(PoseArray, topics.POSES, self._on_poses, STATE_QOS,
                                                           raw=True)
                self.get_logger().info(f"{self._status_pub.get_subscription_count()} status subscribers matched "
                                       f"after {now - self._created:.1f} s: watching {topics.POSES}")
            return
        if self.last_sample_wall is None:
            return
        if now - self.last_sample_wall > self.pose_timeout:
            self._fail(f"pose source silent: no {topics.POSES} sample for {self.pose_timeout:g} s "
                       f"(after {self.samples} samples)")
            return
        gone = [i for i in range(self.n) if self.count_publishers(topics.cmd_vel_topic(i)) == 0]
        if gone:
            self._fail(f"node died: {', '.join(agent_name(i) for i in gone[:8])} left the graph "
                       f"(no publisher on {topics.cmd_vel_topic(gone[0])})")

    # --- outputs -------------------------------------------------------------------------------------
    def _publish_map(self) -> None:
        s = self.scenario
        self._map_pub.publish(ObstacleMap(
            header=Header(stamp=convert.ns_to_stamp(0), frame_id=topics.WORLD_FRAME), scenario=s.name,
            bounds=convert.array_to_polygon(s.bounds), obstacles=[convert.array_to_polygon(o) for o in s.obstacles],
            target=Point(x=float(s.target[0]), y=float(s.target[1]), z=0.0)))

    def _publish(self, obs: Observation) -> None:
        st, p, m = obs.object, self.scenario.params, self.monitor
        head = Header(stamp=self._stamp, frame_id=topics.WORLD_FRAME)
        self._object_pub.publish(convert.object_state_msg(st, p, self._stamp))
        s = m.seqs()
        eta = m.schedule.eta_s(obs.phase, obs.distance_to_target)
        start = float(np.hypot(*(self.scenario.starts.mean(axis=0) - m.target)))
        self._status_pub.publish(MissionStatus(
            header=head, phase=int(obs.phase), phase_name=obs.phase.label, step=int(obs.step),
            progress=float(min(1.0, max(0.0, 1.0 - obs.distance_to_target / start))) if start > 0 else 1.0,
            distance_to_target=float(obs.distance_to_target), eta_s=float(-1.0 if eta is None else eta),
            goals_seq=s["goals"], region_seq=s["region"], load_seq=s["load"], master_term=s["master"],
            master_id=int(m.master_id), collisions=int(m.collisions), min_clearance=float(m.min_clearance()),
            failure_reason=obs.failure))

    def _fail(self, reason: str) -> None:
        """A failure the monitor detects itself (not from a sample): FAILED now, from the last sample's state."""
        self.monitor.fail(reason)
        obs = self.monitor.observation()
        self._publish(obs)
        self._end(obs)

    def _end(self, obs: Observation) -> None:
        self._status_pub.wait_for_all_acked(Duration(seconds=2.0))
        self._object_pub.wait_for_all_acked(Duration(seconds=1.0))
        arrived = obs.phase == MissionPhase.ARRIVED
        self.exit_code = EXIT_ARRIVED if arrived else EXIT_FAILED
        text = (f"mission {obs.phase.label} at t = {obs.t:.2f} s ({self.samples} pose samples), max strain "
                f"{self.monitor.object.max_strain:.4g}{': ' + obs.failure if obs.failure else ''}")
        if arrived:
            self.get_logger().info(text)
        else:
            self.get_logger().error(text)
        self.done = True


def main(args: list[str] | None = None) -> None:
    """Entry point ``lib/swarm_sim/object_monitor``: spin until the mission ends; exit 0 arrived, 1 failed."""
    sys.exit(run_node_main("object_monitor", lambda: [ObjectMonitorNode()], args,
                           done=lambda n: bool(getattr(n, "done", False))))


if __name__ == "__main__":
    main()
