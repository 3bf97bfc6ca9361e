"""``bag_recorder``: the mission's rosbag2/MCAP recording in a run without world_sim.

``lib/swarm_sim/bag_recorder``. The same recording world_sim makes (:class:`swarm_sim.recorder.TopicRecorder`
on :class:`swarm_core.results.bagio.BagWriter`: one ``bag_0.mcap``, ``metadata.yaml``, the exact CDR
bytes, offered QoS), of every topic of the mission (:func:`mission_topics`), with log time = the
node's clock (ROS time: the system clock of the operator's computer). The report, the summary
and the bag checks read it like a simulated run's.

It closes the bag ``end_grace`` s after it has recorded a final ``/swarm/status`` (ARRIVED or
FAILED) and exits 0; SIGINT/SIGTERM close it too (exit 130), so a recording is never lost.

Parameters: ``n_agents`` (the mission ones: ``scenario``, ``n_agents``, ``seed``, ``overrides``),
``out_dir`` (the bag goes to ``<out_dir>/bag``, which must not exist), ``end_grace`` (s, default 0.5).
"""

from __future__ import annotations

import os
import sys
import time

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from swarm_core.errors import ConfigError
from swarm_msgs.msg import MissionStatus
from swarm_ros import topics
from swarm_ros.node_common import check_positive, declare_mission, run_node_main
from swarm_ros.qos import RECORD_LATCHED_QOS, RECORD_RELIABLE_QOS, RECORD_SENSOR_QOS

from swarm_sim.recorder import TopicRecorder

EXIT_OK, EXIT_INTERRUPTED = 0, 130


def mission_topics(n: int) -> list[tuple[str, str, QoSProfile]]:
    """(topic, type, recorder QoS) of every topic a mission of ``n`` robots uses without world_sim."""
    out: list[tuple[str, str, QoSProfile]] = []
    for i in range(n):
        out += [(topics.cmd_vel_topic(i), "geometry_msgs/msg/TwistStamped", RECORD_RELIABLE_QOS),
                (topics.cmd_trajectory_topic(i), "swarm_msgs/msg/CommandTrajectory", RECORD_RELIABLE_QOS),
                (topics.odom_topic(i), "nav_msgs/msg/Odometry", RECORD_RELIABLE_QOS),
                (topics.scan_topic(i), "sensor_msgs/msg/LaserScan", RECORD_SENSOR_QOS)]
    out += [(topics.OBSTACLES, "swarm_msgs/msg/ObstacleMap", RECORD_LATCHED_QOS),
            (topics.POSES, "geometry_msgs/msg/PoseArray", RECORD_RELIABLE_QOS),
            (topics.STATUS, "swarm_msgs/msg/MissionStatus", RECORD_RELIABLE_QOS),
            (topics.OBJECT, "swarm_msgs/msg/ObjectState", RECORD_RELIABLE_QOS),
            (topics.GOALS, "swarm_msgs/msg/GoalAssignment", RECORD_LATCHED_QOS),
            (topics.REGION, "swarm_msgs/msg/VirtualRegion", RECORD_LATCHED_QOS),
            (topics.LOAD, "swarm_msgs/msg/ObjectLoad", RECORD_LATCHED_QOS),
            (topics.MASTER, "swarm_msgs/msg/MasterDesignation", RECORD_LATCHED_QOS),
            (topics.MAP_POINTS, "sensor_msgs/msg/PointCloud2", RECORD_LATCHED_QOS),
            (topics.MAP_DELTA, "sensor_msgs/msg/PointCloud2", RECORD_LATCHED_QOS),
            (topics.STEP_ACK, "swarm_msgs/msg/StepAck", RECORD_RELIABLE_QOS)]
    return out


class BagRecorderNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__("bag_recorder")
        scenario = declare_mission(self)
        out_dir = self.declare_parameter("out_dir", "").value
        self.end_grace = check_positive("end_grace", self.declare_parameter("end_grace", 0.5).value,
                                        "pass end_grace:=0.5 (s)")
        if not out_dir:
            raise ConfigError("out_dir", "is empty", "pass out_dir:=runs/my_run")
        self.bag_dir = os.path.join(out_dir, "bag")
        if os.path.exists(self.bag_dir):
            raise ConfigError("out_dir", f"'{self.bag_dir}' already exists", "choose a new out_dir")
        os.makedirs(out_dir, exist_ok=True)
        self.ended_at: float | None = None
        self.recorder = TopicRecorder(self, self.bag_dir)
        for topic, typ, qos in mission_topics(scenario.n_agents):
            self.recorder.add(topic, typ, qos, on_message=self._on_status if topic == topics.STATUS else None)
        self.get_logger().info(f"recording {len(self.recorder.topics())} topics of N = {scenario.n_agents} "
                               f"to {self.bag_dir}")

    def _on_status(self, _topic: str, data: bytes, _t: int) -> None:
        if self.ended_at is None and deserialize_message(data, MissionStatus).phase >= MissionStatus.ARRIVED:
            self.ended_at = time.monotonic()

    @property
    def finished(self) -> bool:
        """True ``end_grace`` s after the final status was recorded."""
        return self.ended_at is not None and time.monotonic() - self.ended_at >= self.end_grace

    @property
    def exit_code(self) -> int:
        """0 once the mission's end is recorded (:attr:`finished`), 130 when stopped before that."""
        return EXIT_OK if self.finished else EXIT_INTERRUPTED

    def close_outputs(self) -> None:
        """Close the bag (``run_node_main`` calls this on every way out of ``main``, before the ROS teardown)."""
        if self.recorder.closed:
            return
        self.recorder.close()
        print(f"bag_recorder: {self.recorder.total_count()} messages in {self.bag_dir}", file=sys.stderr)

    def destroy_node(self) -> None:
        """Close the bag if that has not happened yet, then the node."""
        self.close_outputs()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point ``lib/swarm_sim/bag_recorder``: record until the mission ends or SIGINT; the bag is closed."""
    sys.exit(run_node_main("bag_recorder", lambda: [BagRecorderNode()], args,
                           done=lambda n: bool(getattr(n, "finished", False))))


if __name__ == "__main__":
    main()
