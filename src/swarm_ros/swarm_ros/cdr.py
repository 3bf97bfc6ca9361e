"""Fast CDR paths for the messages the nodes handle every step (no Python message objects).

world_sim's lockstep loop publishes N odometries and a PoseArray and reads N commands every step; building
and converting rclpy message objects dominates its cost. Here:

* :class:`ClockTemplate` / :class:`OdometryTemplate` / :class:`PoseArrayTemplate` (world_sim),
  :class:`LaserScanTemplate` (an agent's simulated scan, every step) and :class:`TwistStampedTemplate` /
  :class:`CommandTrajectoryTemplate` (an agent's real-time commands): a message serialised once (rclpy's own
  serializer, so the bytes are exactly what rclpy would publish), whose stamp and numbers are then
  patched in place. Field offsets are found by serialising sentinel values, not hard-coded.
* :func:`read_header` (from the ROS-free :mod:`swarm_core.cdr_header`): the one parser of a leading
  ``std_msgs/Header`` (stamp, frame_id, where the next field starts), used by :func:`read_stamp`,
  :func:`read_twist_stamped` and the PoseArray / LaserScan readers of :mod:`swarm_ros.convert`;
* :func:`read_twist_stamped` / :func:`read_stamp`: the stamp and the planar velocity straight from
  the CDR bytes of a ``geometry_msgs/TwistStamped`` / any message that starts with a Header;
* :func:`read_odometry`: stamp, planar position and planar body twist of a ``nav_msgs/Odometry`` (an
  agent reads its own at 1/dt of sim time; a Python Odometry object with its two 36-double covariances
  cost more than the rest of the real-time tick's input handling).

Little-endian CDR (what every ROS 2 RMW writes on x86/ARM; encapsulation ``00 01``) is parsed
directly; anything else falls back to ``rclpy.serialization.deserialize_message``. Offsets called
*body* offsets count from :data:`CDR_ORIGIN` (after the 4-byte encapsulation header), which is
where CDR alignment is measured from.
"""

from __future__ import annotations

import struct

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseArray, TwistStamped
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Header
from swarm_msgs.msg import CommandTrajectory
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from rclpy.serialization import deserialize_message, serialize_message
from swarm_core.cdr_header import CDR_ORIGIN, CdrHeader, align, read_header

__all__ = ["CDR_ORIGIN", "CdrHeader", "align", "read_header", "read_odometry", "read_stamp", "read_twist_stamped",
           "ClockTemplate", "LaserScanTemplate", "OdometryTemplate", "PoseArrayTemplate", "TwistStampedTemplate", "CommandTrajectoryTemplate"]

_STAMP = struct.Struct("<iI")
_XY = struct.Struct("<dd")
_U32 = struct.Struct("<I")
#: bytes from pose.pose.position.x to twist.twist.linear.x: position (3), orientation (4), covariance (36) doubles
_ODOM_POSE_TO_TWIST = (3 + 4 + 36) * 8
_SENTINEL = 1.2345678901234567e-301  # never a real coordinate
_NS_PER_S = 1_000_000_000


def _offset_of(data: bytes, value: float) -> int:
    pattern = struct.pack("<d", value)
    first = data.find(pattern)
    if first < 0 or data.find(pattern, first + 1) >= 0:
        raise RuntimeError("cannot locate a field in the CDR template")
    return first


def read_stamp(data: bytes, cls: type) -> int:
    """Header stamp (ns) of a serialised message of type ``cls`` whose first field is a std_msgs/Header."""
    head = read_header(data, frame=False)
    if head is not None:
        return head.stamp_ns
    msg = deserialize_message(data, cls)
    return int(msg.header.stamp.sec) * _NS_PER_S + int(msg.header.stamp.nanosec)


def read_odometry(data: bytes) -> tuple[int, float, float, float, float]:
    """``(stamp ns, pose.position.x, .y, twist.linear.x, .y)`` of a serialised nav_msgs/Odometry (position in
    the header's frame, m; twist in child_frame_id, m/s)."""
    head = read_header(data, frame=False)
    if head is not None:
        child = align(head.end, 4)  # child_frame_id: uint32 length (with its NUL), then the bytes
        if CDR_ORIGIN + child + 4 <= len(data):
            pos = CDR_ORIGIN + align(child + 4 + _U32.unpack_from(data, CDR_ORIGIN + child)[0], 8)
            twist = pos + _ODOM_POSE_TO_TWIST
            if twist + 16 <= len(data):
                x, y = _XY.unpack_from(data, pos)
                vx, vy = _XY.unpack_from(data, twist)
                return head.stamp_ns, x, y, vx, vy
    msg = deserialize_message(data, Odometry)
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    return (int(msg.header.stamp.sec) * _NS_PER_S + int(msg.header.stamp.nanosec),
            float(p.x), float(p.y), float(v.x), float(v.y))


def read_twist_stamped(data: bytes) -> tuple[int, float, float]:
    """``(stamp ns, linear.x, linear.y)`` of a serialised geometry_msgs/TwistStamped."""
    head = read_header(data, frame=False)
    if head is not None:
        pos = CDR_ORIGIN + align(head.end, 8)  # twist.linear.x: the first float64 after the header
        if pos + 16 <= len(data):
            x, y = _XY.unpack_from(data, pos)
            return head.stamp_ns, x, y
    msg = deserialize_message(data, TwistStamped)
    return (int(msg.header.stamp.sec) * _NS_PER_S + int(msg.header.stamp.nanosec),
            float(msg.twist.linear.x), float(msg.twist.linear.y))


class ClockTemplate:
    """rosgraph_msgs/Clock: the stamp patched (world_sim writes one per step)."""

    def __init__(self) -> None:
        data = serialize_message(Clock())
        if len(data) != CDR_ORIGIN + _STAMP.size:
            raise RuntimeError("unexpected Clock layout")
        self._buf = bytearray(data)

    def serialize(self, stamp_ns: int) -> bytes:
        _STAMP.pack_into(self._buf, CDR_ORIGIN, stamp_ns // _NS_PER_S, stamp_ns % _NS_PER_S)
        return bytes(self._buf)


class LaserScanTemplate:
    """sensor_msgs/LaserScan of one fixed beam layout (frame, angles, times, range limits, m beams, no
    intensities): stamp and the m float32 ranges patched."""

    def __init__(self, msg: LaserScan) -> None:
        m = len(msg.ranges)
        probe = LaserScan(header=Header(frame_id=msg.header.frame_id), angle_min=msg.angle_min,
                          angle_max=msg.angle_max, angle_increment=msg.angle_increment,
                          time_increment=msg.time_increment, scan_time=msg.scan_time, range_min=msg.range_min,
                          range_max=msg.range_max)
        marks = (np.arange(1, m + 1, dtype=np.float32) * np.float32(1.25e-30)).astype("<f4")
        probe.ranges = marks.tolist()
        data = serialize_message(probe)
        self._ranges = data.find(marks.tobytes())
        if m == 0 or self._ranges < 0 or data.find(marks.tobytes(), self._ranges + 1) >= 0:
            raise RuntimeError("unexpected LaserScan layout")
        self.m = m
        self._buf = bytearray(data)
        self._view = np.ndarray((m,), dtype="<f4", buffer=self._buf, offset=self._ranges)

    def serialize(self, stamp_ns: int, ranges: np.ndarray) -> bytes:
        """The message stamped ``stamp_ns`` with ``ranges`` ``(m,)`` (m; stored as float32, as LaserScan holds them)."""
        _STAMP.pack_into(self._buf, CDR_ORIGIN, stamp_ns // _NS_PER_S, stamp_ns % _NS_PER_S)
        self._view[:] = ranges
        return bytes(self._buf)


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
        _STAMP.pack_into(b, CDR_ORIGIN, stamp_ns // _NS_PER_S, stamp_ns % _NS_PER_S)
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
        _STAMP.pack_into(self._buf, CDR_ORIGIN, stamp_ns // _NS_PER_S, stamp_ns % _NS_PER_S)
        if self.n:
            self._xy[:] = positions
        return bytes(self._buf)


class TwistStampedTemplate:
    """geometry_msgs/TwistStamped with a fixed frame_id: stamp and planar linear velocity patched."""

    def __init__(self, frame_id: str) -> None:
        probe = TwistStamped(header=Header(frame_id=frame_id))
        probe.twist.linear.x, probe.twist.linear.y = _SENTINEL, 2 * _SENTINEL
        data = serialize_message(probe)
        self._vel = _offset_of(data, _SENTINEL)
        if _offset_of(data, 2 * _SENTINEL) != self._vel + 8:
            raise RuntimeError("unexpected TwistStamped layout")
        self._buf = bytearray(data)
        _XY.pack_into(self._buf, self._vel, 0.0, 0.0)

    def serialize(self, stamp_ns: int, vx: float, vy: float) -> bytes:
        _STAMP.pack_into(self._buf, CDR_ORIGIN, stamp_ns // _NS_PER_S, stamp_ns % _NS_PER_S)
        _XY.pack_into(self._buf, self._vel, vx, vy)
        return bytes(self._buf)


class CommandTrajectoryTemplate:
    """swarm_msgs/CommandTrajectory of ``horizon`` samples with a fixed frame_id: stamp, dt and samples patched."""

    def __init__(self, frame_id: str, horizon: int) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.horizon = int(horizon)
        vx = [_SENTINEL * (2 * j + 1) for j in range(self.horizon)]
        vy = [_SENTINEL * (2 * j + 2) for j in range(self.horizon)]
        probe = CommandTrajectory(header=Header(frame_id=frame_id), dt=3.0 * _SENTINEL * (2 * self.horizon + 1),
                                  vx=vx, vy=vy)
        data = serialize_message(probe)
        self._dt = _offset_of(data, probe.dt)
        ox, oy = _offset_of(data, vx[0]), _offset_of(data, vy[0])
        if self.horizon > 1 and (_offset_of(data, vx[-1]) != ox + 8 * (self.horizon - 1)
                                 or _offset_of(data, vy[-1]) != oy + 8 * (self.horizon - 1)):
            raise RuntimeError("unexpected CommandTrajectory layout")
        self._buf = bytearray(data)
        self._vx = np.ndarray((self.horizon,), dtype="<f8", buffer=self._buf, offset=ox)
        self._vy = np.ndarray((self.horizon,), dtype="<f8", buffer=self._buf, offset=oy)

    def serialize(self, stamp_ns: int, dt: float, velocities: np.ndarray) -> bytes:
        """``velocities`` ``(horizon, 2)`` m/s (world): sample j over ``[stamp + j dt, stamp + (j + 1) dt)``."""
        _STAMP.pack_into(self._buf, CDR_ORIGIN, stamp_ns // _NS_PER_S, stamp_ns % _NS_PER_S)
        struct.pack_into("<d", self._buf, self._dt, dt)
        self._vx[:] = velocities[:, 0]
        self._vy[:] = velocities[:, 1]
        return bytes(self._buf)
