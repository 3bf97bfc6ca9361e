"""``robot_driver``: the stand-in for a robot's base driver (``lib/swarm_robots/robot_driver``).

Subscribes ``/robot_<i>/cmd_vel`` (geometry_msgs/TwistStamped, frame ``world``, m/s: what the
agent sends, stamped with the pose sample it was computed from) and, every ``period`` s of its own
clock, moves the robot body (:class:`swarm_core.robot_body.RobotBody`: each command is a stamped
set-point applied from its stamp + ``cmd_delay``, so every robot switches at the same instant
whatever the delivery took; speed saturated at ``v_max``; safety stop after ``cmd_timeout`` s
without a new command) and publishes
``/robot_<i>/odom`` (nav_msgs/Odometry, pose in ``world``, twist in ``robot_<i>/base_link``) for
the latest instant k ``period`` of its clock, stamped with it (a grid the pose source shares). It starts at the scenario's start position of robot i.

It also subscribes ``/robot_<i>/cmd_trajectory`` (swarm_msgs/CommandTrajectory, the agent's command
as a short trajectory, issue 7 part 3): each sample is a stamped set-point (``RobotBody.command_trajectory``),
so while the next command is late the robot runs on the agent's prediction instead of the previous
velocity; once trajectories arrive, cmd_vel (their sample 0) is ignored.

A real robot replaces this node by its own driver: it takes the same cmd_vel (rotated into its body
frame if it wants body velocities) and publishes its wheel/visual odometry on the same topic.

Parameters: the mission ones (``scenario``, ``n_agents``, ``seed``, ``overrides``), ``agent_id``,
``period`` (s, default dt / 2: the agent takes its own position from the latest odometry, whose
age adds to the control loop's delay), ``cmd_timeout`` (s, default 1), ``cmd_delay`` (s,
default 2 dt: the margin for a busy robot computer, e.g. the master while it plans; 0 = on arrival). Commands that arrive after their moment are counted and logged.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from swarm_core.errors import ConfigError
from swarm_core.robot_body import RobotBody
from swarm_msgs.msg import CommandTrajectory
from swarm_ros import convert, topics
from swarm_ros.node_common import declare_mission, run_node_main
from swarm_ros.qos import COMMAND_QOS, STATE_QOS

from swarm_robots.common import declare_period, declare_robot_id, now_s


class RobotDriverNode(Node):
    """One robot's driver: cmd_vel in, odometry out (module docstring)."""

    def __init__(self) -> None:
        super().__init__("driver")
        scenario = declare_mission(self)
        p = scenario.params
        self.agent_id = declare_robot_id(self, scenario)
        period = declare_period(self, "period", 0.5 * p.dt, f"pass period:={0.5 * p.dt} (s)")
        timeout = declare_period(self, "cmd_timeout", 1.0, "pass cmd_timeout:=1.0 (s)")
        delay = float(self.declare_parameter("cmd_delay", 2.0 * p.dt).value)
        self.body = RobotBody(scenario.starts[self.agent_id], p.v_max, timeout, delay)
        self._late_logged = 0
        self._cos, self._sin = math.cos(p.beta), math.sin(p.beta)
        self._odom = Odometry()
        self._odom.header.frame_id = topics.WORLD_FRAME
        self._odom.child_frame_id = topics.base_link_frame(self.agent_id)
        self._odom.pose.pose.orientation.z = math.sin(0.5 * p.beta)
        self._odom.pose.pose.orientation.w = math.cos(0.5 * p.beta)
        self._pub = self.create_publisher(Odometry, topics.odom_topic(self.agent_id), STATE_QOS)
        self.create_subscription(TwistStamped, topics.cmd_vel_topic(self.agent_id), self._on_cmd, COMMAND_QOS)
        self.create_subscription(CommandTrajectory, topics.cmd_trajectory_topic(self.agent_id), self._on_trajectory,
                                 COMMAND_QOS)
        self._trajectories = False  # True once the agent sends trajectories (then its cmd_vel is ignored)
        self._was_stopped = False
        self._grid_ns = int(round(period * 1e9))
        self._last_ns = -1
        self.body.advance(now_s(self))
        self.create_timer(period, self._tick)
        self.get_logger().info(f"driver of robot {self.agent_id} up at ({self.body.position[0]:.3f}, "
                               f"{self.body.position[1]:.3f}), odometry every {period:g} s, stop after "
                               f"{timeout:g} s without cmd_vel, commands applied {delay:g} s after their stamp")

    def _on_trajectory(self, msg: CommandTrajectory) -> None:
        try:
            traj = convert.msg_to_trajectory(msg)
        except ConfigError as exc:
            self.get_logger().error(f"{exc}; ignored", throttle_duration_sec=5.0)
            return
        self._trajectories = True
        self.body.command_trajectory(traj)
        self._log_late()

    def _on_cmd(self, msg: TwistStamped) -> None:
        if self._trajectories:
            return  # sample 0 of the trajectory sent with it
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if not self.body.command(np.array([msg.twist.linear.x, msg.twist.linear.y]), stamp):
            self.get_logger().error(f"non-finite cmd_vel ({msg.twist.linear.x}, {msg.twist.linear.y}) ignored",
                                    throttle_duration_sec=5.0)
        else:
            self._log_late()

    def _log_late(self) -> None:
        if self.body.late > self._late_logged:
            self._late_logged = self.body.late
            self.get_logger().warning(f"{self.body.late} command(s) so far arrived after stamp + cmd_delay "
                                      f"({self.body.cmd_delay:g} s) and were applied late", throttle_duration_sec=5.0)

    def _tick(self) -> None:
        # odometry on the grid of instants k * period of the clock (the pose source samples on it too)
        grid = self._grid_ns
        stamp_ns = (self.get_clock().now().nanoseconds // grid) * grid
        if stamp_ns <= self._last_ns:
            return
        self._last_ns = stamp_ns
        pos = self.body.advance(stamp_ns * 1e-9)
        if self.body.stopped_for_timeout != self._was_stopped:
            self._was_stopped = self.body.stopped_for_timeout
            if self._was_stopped:  # (one call site per severity: rclpy's rule)
                self.get_logger().warning(f"no new cmd_vel for {self.body.cmd_timeout:g} s: safety stop")
            else:
                self.get_logger().info("cmd_vel back: moving again")
        v = self.body.velocity
        o = self._odom
        o.header.stamp = convert.ns_to_stamp(stamp_ns)
        o.pose.pose.position.x, o.pose.pose.position.y = float(pos[0]), float(pos[1])
        o.twist.twist.linear.x = float(self._cos * v[0] + self._sin * v[1])  # body frame (heading beta)
        o.twist.twist.linear.y = float(-self._sin * v[0] + self._cos * v[1])
        self._pub.publish(o)


def main(args: list[str] | None = None) -> None:
    """Entry point ``lib/swarm_robots/robot_driver``."""
    sys.exit(run_node_main("robot_driver", lambda: [RobotDriverNode()], args))


if __name__ == "__main__":
    main()
