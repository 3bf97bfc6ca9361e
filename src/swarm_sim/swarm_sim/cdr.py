"""Fast CDR paths for the messages world_sim handles every step (no Python message objects).

The lockstep loop publishes N odometries and a PoseArray and reads N commands every step; building
and converting rclpy message objects dominates its cost. Here:

* :class:`OdometryTemplate` / :class:`PoseArrayTemplate`: a message serialised once (rclpy's own
  serializer, so the bytes are exactly what rclpy would publish), whose stamp and numbers are then
  patched in place. Field offsets are found by serialising sentinel values, not hard-coded.
* :func:`read_twist_stamped` / :func:`read_stamp`: the stamp and the planar velocity straight from
  the CDR bytes of a ``geometry_msgs/TwistStamped`` / any message that starts with a Header.

Little-endian CDR (what every ROS 2 RMW writes on x86/ARM) is parsed directly; anything else falls
back to ``rclpy.serialization.deserialize_message``.
"""

from __future__ import annotations

import struct

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseArray, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

_STAMP = struct.Struct("<iI")
_XY = struct.Struct("<dd")
_U32 = struct.Struct("<I")
_SENTINEL = 1.2345678901234567e-301  # never a real coordinate


def _is_le_cdr(data: bytes) -> bool:
    return len(data) >= 12 and data[0] == 0 and data[1] == 1


def _offset_of(data: bytes, value: float) -> int:
    pattern = struct.pack("<d", value)
    first = data.find(pattern)
    if first < 0 or data.find(pattern, first + 1) >= 0:
        raise RuntimeError("cannot locate a field in the CDR template")
    return first


def read_stamp(data: bytes, cls: type) -> int:
    """Header stamp (ns) of a serialised message whose first field is a std_msgs/Header."""
    if _is_le_cdr(data):
        sec, nsec = _STAMP.unpack_from(data, 4)
        return sec * 1_000_000_000 + nsec
    msg = deserialize_message(data, cls)
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def read_twist_stamped(data: bytes) -> tuple[int, float, float]:
    """``(stamp ns, linear.x, linear.y)`` of a serialised geometry_msgs/TwistStamped."""
    if _is_le_cdr(data):
        sec, nsec = _STAMP.unpack_from(data, 4)
        (length,) = _U32.unpack_from(data, 12)
        pos = 16 + length  # after header.frame_id (length includes the terminating NUL)
        pos = 4 + ((pos - 4 + 7) & ~7)  # float64 alignment, relative to the CDR origin after the 4-byte header
        if pos + 16 <= len(data):
            x, y = _XY.unpack_from(data, pos)
            return sec * 1_000_000_000 + nsec, x, y
    msg = deserialize_message(data, TwistStamped)
    return (int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec),
            float(msg.twist.linear.x), float(msg.twist.linear.y))


class OdometryTemplate:
    """nav_msgs/Odometry of one robot: frames fixed, stamp, position and planar velocity patched."""

    def __init__(self, msg: Odometry) -> None:
        probe = Odometry()
        probe.header.frame_id = msg.header.frame_id
        probe.child_frame_id = msg.child_frame_id
        probe.pose.pose.orientation = msg.pose.pose.orientation
        probe.pose.pose.position.x, probe.pose.pose.position.y = _SENTINEL, 2 * _SENTINEL
        probe.twist.twist.linear.x, probe.twist.twist.linear.y = 3 * _SENTINEL, 4 * _SENTINEL
        data = serialize_message(probe)
        self._pos = _offset_of(data, _SENTINEL)
        self._vel = _offset_of(data, 3 * _SENTINEL)
        if _offset_of(data, 2 * _SENTINEL) != self._pos + 8 or _offset_of(data, 4 * _SENTINEL) != self._vel + 8:
            raise RuntimeError("unexpected Odometry layout")
        self._buf = bytearray(data)

    def serialize(self, stamp_ns: int, x: float, y: float, vx: float, vy: float) -> bytes:
        b = self._buf
        _STAMP.pack_into(b, 4, stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        _XY.pack_into(b, self._pos, x, y)
        _XY.pack_into(b, self._vel, vx, vy)
        return bytes(b)


class PoseArrayTemplate:
    """geometry_msgs/PoseArray of N poses (orientations fixed): stamp and positions patched (numpy view)."""

    def __init__(self, msg: PoseArray) -> None:
        n = len(msg.poses)
        probe = PoseArray()
        probe.header.frame_id = msg.header.frame_id
        probe.poses = [Pose(orientation=p.orientation,
                            position=Point(x=_SENTINEL * (2 * i + 1), y=_SENTINEL * (2 * i + 2), z=p.position.z))
                       for i, p in enumerate(msg.poses)]
        data = serialize_message(probe)
        self._buf = bytearray(data)
        self.n = n
        if n:
            offs = [_offset_of(data, _SENTINEL * (2 * i + 1)) for i in range(n)]
            stride = offs[1] - offs[0] if n > 1 else 56
            if any(offs[i] != offs[0] + i * stride for i in range(n)) or \
                    _offset_of(data, 2 * _SENTINEL) != offs[0] + 8:
                raise RuntimeError("unexpected PoseArray layout")
            self._xy = np.ndarray((n, 2), dtype="<f8", buffer=self._buf, offset=offs[0], strides=(stride, 8))

    def serialize(self, stamp_ns: int, positions: np.ndarray) -> bytes:
        _STAMP.pack_into(self._buf, 4, stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        if self.n:
            self._xy[:] = positions
        return bytes(self._buf)
