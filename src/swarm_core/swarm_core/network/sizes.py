"""What one message costs on a link: its nominal size on the wire (bytes), per topic class (ROS-free).

The bandwidth cap (``bandwidth`` bit/s of a class, :mod:`swarm_core.network.spec`) charges each copy
``8 size / bandwidth`` s of transmission. For the headless runner and the ROS nodes to charge the
same, the size is computed from the message's *content counts* by these formulas, never measured on
the wire. Each formula is the CDR payload of the message the nodes send (encapsulation, a ``world``
or ``robot_<i>/base_link`` header, fixed fields, sequences) with strings and signatures at their
usual length; ``test/test_ros_net.py`` checks each against ``serialize_message`` of a real message
(within :data:`TOLERANCE`). RTPS, UDP and IP headers (about 80 bytes a message) are not included.

Units: bytes; ``agents`` N, ``beams`` m, ``knots`` K, ``points`` P are counts.
"""

from __future__ import annotations

#: Largest relative difference between a formula and a serialized message that the test accepts.
TOLERANCE = 0.15


def pose_bytes(agents: int) -> int:
    """``/swarm/poses`` (geometry_msgs/PoseArray of N poses, 7 float64 each, frame ``world``)."""
    return 28 + 56 * int(agents)


def scan_bytes(beams: int) -> int:
    """``/robot_<j>/scan`` (sensor_msgs/LaserScan, m float32 ranges, no intensities)."""
    return 72 + 4 * int(beams)


def region_bytes(knots: int) -> int:
    """``/swarm/region`` (swarm_msgs/VirtualRegion with K path knots of 3 float64, unsigned)."""
    return 84 + 24 * int(knots)


def goals_bytes(agents: int) -> int:
    """``/swarm/goals`` (swarm_msgs/GoalAssignment: N goals, ids and segments, unsigned)."""
    n = int(agents)
    return 130 + 29 * n + n // 3


def designation_bytes() -> int:
    """``/swarm/master`` (swarm_msgs/MasterDesignation, a short reason, unsigned)."""
    return 80


def map_points_bytes(points: int) -> int:
    """``/swarm/map_points`` (sensor_msgs/PointCloud2, P points of x, y float64)."""
    return 93 + 16 * int(points)
