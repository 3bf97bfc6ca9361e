"""QoS profiles of the swarm's topics, chosen on purpose (docs/ARCHITECTURE.md "ROS names").

* ``SENSOR_QOS`` scans: best effort, volatile, depth 5 (``qos_profile_sensor_data``): a lost scan
  is replaced by the next one; in lockstep agents re-send the current step's scan while the step is
  stalled, so a dropped datagram cannot dead-lock the barrier.
* ``COMMAND_QOS`` cmd_vel: reliable, volatile, depth 10: every command must arrive.
* ``STATE_QOS`` poses, odometry, status, object: reliable, volatile, depth 10.
* ``LATCHED_QOS`` goals, regions, master designation, load, obstacles: reliable, transient local,
  depth 1, so a late joiner still receives the plan in force. ``LATCHED_SUB_QOS`` is the matching
  subscriber side with a deeper queue, so two plans published back to back are both delivered.
* ``ACK_QOS`` step acks: reliable, volatile, depth 100.
"""

from __future__ import annotations

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

SENSOR_QOS: QoSProfile = qos_profile_sensor_data
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED_SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
ACK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
