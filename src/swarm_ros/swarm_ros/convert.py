"""numpy <-> ROS message conversions shared by the agent, central and sim nodes.

Everything is in the world frame ``world`` (metres, seconds, radians) except LaserScan ranges,
which are along beams in ``robot_<i>/base_link`` (axes parallel to ``world``: agents never rotate,
heading beta_i constant). Bad messages raise :class:`~swarm_core.errors.ConfigError` naming the
field, so a node can log one clear line instead of crashing.

Precision: LaserScan ranges/angles and geometry_msgs/Point32 (polygons) are float32 on the wire;
everything else (poses, goals, region centres) is float64, so only scans and obstacle polygons lose
precision (about 1e-7 relative) against the headless run.
"""

from __future__ import annotations

import array
import dataclasses
import math
import struct
from typing import Any, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Point32, Polygon, Pose, PoseArray, Quaternion
from sensor_msgs.msg import LaserScan, PointCloud2, PointField
from std_msgs.msg import Header
from swarm_core.cdr_header import CdrTruncated, read_pose_array
from swarm_core.command_trajectory import CommandTrajectory
from swarm_core.errors import ConfigError
from swarm_core.sensing import scan_points
from swarm_core.vocabulary import REGION_MODES, Phase1Plan, RegionResult, region_mode_code, segment_counts_of
from swarm_msgs.msg import CommandTrajectory as CommandTrajectoryMsg
from swarm_msgs.msg import GoalAssignment, MasterDesignation, ObjectLoad, ObjectState, ObstacleMap, PathKnot, VirtualRegion

from swarm_ros.cdr import CDR_ORIGIN, align, read_header
from swarm_ros.topics import WORLD_FRAME, base_link_frame, scan_topic

#: RegionResult.mode (swarm_core.vocabulary.REGION_MODES) -> VirtualRegion.MODE_<MODE> constant, by name.
REGION_MODE_CODES: dict[str, int] = {mode: int(getattr(VirtualRegion, "MODE_" + mode.upper())) for mode in REGION_MODES}
REGION_MODE_NAMES: dict[int, str] = {v: k for k, v in REGION_MODE_CODES.items()}

_NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds (exact)."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time (exact)."""
    ns = int(ns)
    return Time(sec=ns // _NS_PER_S, nanosec=ns % _NS_PER_S)


def header(stamp: Time, frame_id: str = WORLD_FRAME) -> Header:
    """std_msgs/Header with ``stamp`` and ``frame_id`` (default ``world``)."""
    return Header(stamp=stamp, frame_id=frame_id)


def _finite_xy(x: float, y: float, field: str) -> np.ndarray:
    v = np.array([x, y], dtype=np.float64)
    if not np.all(np.isfinite(v)):
        raise ConfigError(field, f"coordinates must be finite, got {v.tolist()}", "publish finite positions in metres")
    return v


# --- poses ---------------------------------------------------------------------------------

def poses_to_array(msg: PoseArray, n_agents: int | None = None) -> np.ndarray:
    """geometry_msgs/PoseArray (index = agent id) -> ``(N, 2)`` positions, m, world frame."""
    if msg.header.frame_id not in ("", WORLD_FRAME):
        raise ConfigError("/swarm/poses.header.frame_id", f"expected '{WORLD_FRAME}', got '{msg.header.frame_id}'",
                          "publish the poses in the world frame")
    pos = np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=np.float64).reshape(-1, 2)
    if n_agents is not None and pos.shape[0] != n_agents:
        raise ConfigError("/swarm/poses.poses", f"expected {n_agents} poses (one per agent), got {pos.shape[0]}",
                          "publish one pose per agent, index = agent id")
    if not np.all(np.isfinite(pos)):
        raise ConfigError("/swarm/poses.poses", "positions must be finite", "publish finite positions in metres")
    return pos


def pose_array_cdr_to_array(data: bytes, n_agents: int | None = None) -> tuple[int, np.ndarray]:
    """Serialized (CDR) geometry_msgs/PoseArray -> (stamp ns, ``(N, 2)`` positions), without building
    N Python Pose objects (about 100x faster than deserialising at N = 100; used every step).

    Reads the classic little-endian CDR that rmw_fastrtps writes (encapsulation 0x0001) with
    :func:`swarm_core.cdr_header.read_pose_array`; any other encoding falls back to
    :func:`rclpy.serialization.deserialize_message`.
    """
    try:
        parsed = read_pose_array(data)
    except CdrTruncated as exc:
        raise ConfigError("/swarm/poses", f"truncated message: {exc}", "publish a valid geometry_msgs/PoseArray") from None
    if parsed is None:
        from rclpy.serialization import deserialize_message

        msg = deserialize_message(bytes(data), PoseArray)
        return stamp_to_ns(msg.header.stamp), poses_to_array(msg, n_agents)
    head, table = parsed
    if head.frame_id not in ("", WORLD_FRAME):
        raise ConfigError("/swarm/poses.header.frame_id", f"expected '{WORLD_FRAME}', got '{head.frame_id}'",
                          "publish the poses in the world frame")
    count = table.shape[0]
    pos = np.ascontiguousarray(table[:, :2], dtype=np.float64)
    if n_agents is not None and count != n_agents:
        raise ConfigError("/swarm/poses.poses", f"expected {n_agents} poses (one per agent), got {count}",
                          "publish one pose per agent, index = agent id")
    if not np.all(np.isfinite(pos)):
        raise ConfigError("/swarm/poses.poses", "positions must be finite", "publish finite positions in metres")
    return head.stamp_ns, pos


def array_to_pose_array(positions: np.ndarray, stamp: Time) -> PoseArray:
    """``(N, 2)`` positions (m, world) -> PoseArray, identity orientation (agents never rotate)."""
    msg = PoseArray(header=header(stamp))
    msg.poses = [Pose() for _ in range(len(positions))]
    for pose, (x, y) in zip(msg.poses, np.asarray(positions, dtype=np.float64)):
        pose.position.x = float(x)
        pose.position.y = float(y)
        pose.orientation.w = 1.0
    return msg


# --- scans ---------------------------------------------------------------------------------

def ranges_to_scan_data(ranges: np.ndarray, stamp_ns: int, agent_id: int, beta: float, max_range: float) -> "ScanData":
    """The :class:`ScanData` of :func:`ranges_to_scan`'s message, field for field as a planner reads that
    message before it is sent (angles and range limits as Python floats, the ranges as float32, ``+inf``
    where there is no return); an agent hands its own scan to its planners in this form and sends the
    message's bytes from a :class:`swarm_ros.cdr.LaserScanTemplate`."""
    d = np.asarray(ranges, dtype=np.float64).reshape(-1)
    out = np.where(np.isfinite(d) & (d < max_range), d, np.inf).astype(np.float32)
    return ScanData(stamp_ns=int(stamp_ns), frame_id=base_link_frame(agent_id), angle_min=float(beta),
                    angle_increment=2.0 * math.pi / d.size, range_min=0.0, range_max=float(max_range), ranges=out)


def ranges_to_scan(ranges: np.ndarray, stamp: Time, agent_id: int, beta: float, max_range: float,
                   scan_time: float = 0.0) -> LaserScan:
    """One agent's ``(m,)`` ranges (m, Eq. 2) -> LaserScan in ``robot_<i>/base_link``.

    Beam j (0-based) points at ``beta + j 2 pi / m`` (Eq. 3): ``angle_min = beta``,
    ``angle_increment = 2 pi / m``, ``range_max = max_range``. Beams with no return (reading
    ``>= max_range``) are sent as ``+inf`` (REP 117).
    """
    data = ranges_to_scan_data(ranges, stamp_to_ns(stamp), agent_id, beta, max_range)  # the one home of the fields
    msg = LaserScan(header=header(stamp, data.frame_id))
    msg.angle_min = data.angle_min
    msg.angle_increment = data.angle_increment
    msg.angle_max = float(beta + (data.ranges.size - 1) * data.angle_increment)
    msg.time_increment = 0.0
    msg.scan_time = float(scan_time)
    msg.range_min = data.range_min
    msg.range_max = data.range_max
    msg.ranges = array.array("f", data.ranges.tobytes())
    return msg


@dataclasses.dataclass(frozen=True)
class ScanData:
    """The LaserScan fields the planners use, decoded straight from CDR (see :func:`scan_cdr_to_data`).

    Duck-types with sensor_msgs/LaserScan for :func:`scan_ranges` / :func:`scan_to_world_points`.
    """

    stamp_ns: int
    frame_id: str
    angle_min: float  # rad
    angle_increment: float  # rad
    range_min: float  # m
    range_max: float  # m
    ranges: np.ndarray  # (m,) float32, m


def scan_stamp_ns(msg: "LaserScan | ScanData") -> int:
    """Stamp of a LaserScan or ScanData, integer ns."""
    return msg.stamp_ns if isinstance(msg, ScanData) else stamp_to_ns(msg.header.stamp)


def scan_cdr_to_data(data: bytes) -> "ScanData | LaserScan":
    """Serialized (CDR) sensor_msgs/LaserScan -> :class:`ScanData` without Python message objects.

    Classic little-endian CDR (rmw_fastrtps, encapsulation 0x0001, header by :func:`swarm_ros.cdr.read_header`);
    anything else is deserialised
    normally and returned as a LaserScan. Raises ConfigError for a truncated message.
    """
    buf = memoryview(data)
    head = read_header(buf)
    if head is None:
        from rclpy.serialization import deserialize_message

        return deserialize_message(bytes(data), LaserScan)
    body = buf[CDR_ORIGIN:]
    off = align(head.end, 4)
    if off + 32 > len(body):
        raise ConfigError("scan", "truncated LaserScan", "publish a valid sensor_msgs/LaserScan")
    a_min, _a_max, a_inc, _t_inc, _scan_t, r_min, r_max, count = struct.unpack_from("<7fI", body, off)
    off += 32
    if off + 4 * count > len(body):
        raise ConfigError("scan.ranges", f"truncated: {count} ranges do not fit in {len(body)} bytes",
                          "publish a valid sensor_msgs/LaserScan")
    ranges = np.frombuffer(body, dtype="<f4", count=count, offset=off).copy()
    return ScanData(stamp_ns=head.stamp_ns, frame_id=head.frame_id, angle_min=a_min,
                    angle_increment=a_inc, range_min=r_min, range_max=r_max, ranges=ranges)


def scan_ranges(msg: LaserScan, field: str = "scan") -> np.ndarray:
    """LaserScan -> ``(m,)`` float64 ranges; no return / invalid (inf, NaN, out of
    ``[range_min, range_max)``) reads ``range_max`` like :class:`swarm_core.sensing.RangeSensor`."""
    d = np.asarray(msg.ranges, dtype=np.float64)
    if d.size == 0:
        raise ConfigError(f"{field}.ranges", "the scan has no beams", "publish at least one range")
    rmax = float(msg.range_max)
    if not (math.isfinite(rmax) and rmax > 0):
        raise ConfigError(f"{field}.range_max", f"must be a positive distance, got {rmax}", "set range_max in metres")
    ok = np.isfinite(d) & (d >= float(msg.range_min)) & (d < rmax)
    return np.where(ok, d, rmax)


def scan_to_world_points(msg: LaserScan, position: np.ndarray, field: str = "scan") -> np.ndarray:
    """Real returns of one LaserScan as world points ``(K, 2)``, m (Eq. 3 with the scan's angles).

    ``position``: the scanning agent's position at the scan's stamp, m, world frame. When the scan is
    the paper's sensor (``angle_increment = 2 pi / m``) this is exactly
    :func:`swarm_core.sensing.scan_points` with ``beta = angle_min``; any other lidar layout uses
    beam ``j`` at ``angle_min + j angle_increment``.
    """
    d = scan_ranges(msg, field)
    pos = np.asarray(position, dtype=np.float64).reshape(1, 2)
    rmax = float(msg.range_max)
    m = d.size
    inc32 = np.float32(2.0 * math.pi / m)
    if np.float32(msg.angle_increment) == inc32:
        return scan_points(pos, d.reshape(1, m), float(msg.angle_min), rmax)
    angles = float(msg.angle_min) + np.arange(m, dtype=np.float64) * float(msg.angle_increment)
    hit = d < rmax
    return np.column_stack([pos[0, 0] + d[hit] * np.cos(angles[hit]), pos[0, 1] + d[hit] * np.sin(angles[hit])])


def scans_to_world_points(scans: Sequence[LaserScan], positions: np.ndarray,
                          ids: Sequence[int] | None = None) -> np.ndarray:
    """Fuse the scans of agents ``ids`` (default ``0..N-1``; row ``r`` of ``positions`` ``(N, 2)`` m is the pose of
    the agent whose scan is ``scans[r]``) into one ``(K, 2)`` cloud (Eq. 5), m. A bad scan's error names its
    agent's topic."""
    names = range(len(scans)) if ids is None else ids
    parts = [scan_to_world_points(s, positions[r], scan_topic(i)) for r, (i, s) in enumerate(zip(names, scans))]
    return np.vstack(parts) if parts else np.zeros((0, 2))


# --- Phase 1 plan <-> GoalAssignment -----------------------------------------------------------

def trajectory_to_msg(velocities: np.ndarray, stamp: Time, dt: float) -> CommandTrajectoryMsg:
    """swarm_msgs/CommandTrajectory: samples ``(H, 2)`` m/s (``world``) from ``stamp``, one per ``dt`` s."""
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
    return CommandTrajectoryMsg(header=header(stamp), dt=float(dt), vx=array.array("d", v[:, 0].tolist()),
                                vy=array.array("d", v[:, 1].tolist()))


def msg_to_trajectory(msg: CommandTrajectoryMsg) -> CommandTrajectory:
    """swarm_msgs/CommandTrajectory -> :class:`swarm_core.command_trajectory.CommandTrajectory` (t0 in s).

    Raises ConfigError (field ``cmd_trajectory``) for unequal sample counts, no sample, a bad dt or
    a non-finite value."""
    vx, vy = np.asarray(msg.vx, dtype=np.float64), np.asarray(msg.vy, dtype=np.float64)
    if vx.shape != vy.shape:
        raise ConfigError("cmd_trajectory", f"{vx.size} vx samples but {vy.size} vy samples",
                          "send one vx and one vy per sample")
    try:
        return CommandTrajectory(stamp_to_ns(msg.header.stamp) * 1e-9, float(msg.dt), np.column_stack([vx, vy]))
    except ConfigError as exc:
        raise ConfigError("cmd_trajectory", f"{exc.field}: {exc.reason}", exc.fix) from None


def plan_to_goal_msg(plan: Phase1Plan, seq: int, stamp: Time) -> GoalAssignment:
    """vocabulary.Phase1Plan -> swarm_msgs/GoalAssignment (agent_ids = rows 0..N-1)."""
    msg = GoalAssignment(header=header(stamp), seq=int(seq))
    msg.center = Point(x=float(plan.center[0]), y=float(plan.center[1]), z=0.0)
    msg.radius = float(plan.radius)
    msg.n = int(plan.n)
    msg.centroid_spacing = float(plan.centroid_spacing)
    msg.chosen_segments = [int(s) for s in plan.chosen_segments]
    msg.segment_counts = [int(c) for c in plan.segment_counts]
    msg.matching = str(plan.matching)
    goals = np.asarray(plan.goals, dtype=np.float64)
    msg.agent_ids = list(range(goals.shape[0]))
    msg.goals = [Point(x=float(x), y=float(y), z=0.0) for x, y in goals]
    msg.goal_segments = [int(s) for s in np.asarray(plan.goal_segments).reshape(-1)]
    return msg


def goal_msg_to_plan(msg: GoalAssignment, n_agents: int) -> Phase1Plan:
    """swarm_msgs/GoalAssignment -> vocabulary.Phase1Plan with goals ordered by agent id.

    Raises ConfigError when the message does not give exactly one finite goal per agent.
    """
    field = "/swarm/goals"
    ids = list(msg.agent_ids)
    if len(ids) != len(msg.goals) or len(msg.goal_segments) not in (0, len(ids)):
        raise ConfigError(f"{field}.agent_ids", f"{len(ids)} ids, {len(msg.goals)} goals and "
                          f"{len(msg.goal_segments)} goal_segments do not match", "publish one goal per agent id")
    if sorted(ids) != list(range(n_agents)):
        raise ConfigError(f"{field}.agent_ids", f"expected each id 0..{n_agents - 1} once, got {ids}",
                          "assign a goal to every agent exactly once")
    xy = np.array([(p.x, p.y) for p in msg.goals], dtype=np.float64).reshape(-1, 2)
    bad = np.flatnonzero(~np.isfinite(xy).all(axis=1))
    if bad.size:  # one check for all goals (per goal it was most of a 1000-agent group's time on each plan)
        _finite_xy(float(xy[bad[0], 0]), float(xy[bad[0], 1]), f"{field}.goals[{int(bad[0])}]")
    order = np.asarray(ids, dtype=np.int64)
    goals = np.zeros((n_agents, 2))
    goals[order] = xy
    segs = np.zeros(n_agents, dtype=np.int64)
    if len(msg.goal_segments):
        segs[order] = np.asarray(msg.goal_segments, dtype=np.int64)
    center = _finite_xy(msg.center.x, msg.center.y, f"{field}.center")
    return Phase1Plan(center=center, radius=float(msg.radius), n=int(msg.n),
                      centroid_spacing=float(msg.centroid_spacing),
                      chosen_segments=tuple(int(s) for s in msg.chosen_segments),
                      segment_counts=segment_counts_of(msg.segment_counts), matching=str(msg.matching),
                      goals=goals, goal_segments=segs)


# --- RegionResult <-> VirtualRegion --------------------------------------------------------------

def region_to_msg(region: RegionResult, stamp: Time, planner_id: int, term: int = 0) -> VirtualRegion:
    """vocabulary.RegionResult -> swarm_msgs/VirtualRegion; ``planner_id`` -1 for the central node; ``term``
    the master term it is planned under (0 for the central node's)."""
    region_mode_code(region.mode)  # ConfigError for an unknown mode
    msg = VirtualRegion(header=header(stamp))
    msg.center = Point(x=float(region.center[0]), y=float(region.center[1]), z=0.0)
    msg.radius = float(region.radius)
    msg.seq = int(region.seq)
    msg.phase = VirtualRegion.PHASE_1 if int(region.seq) == 1 else VirtualRegion.PHASE_2
    msg.mode = REGION_MODE_CODES[region.mode]
    msg.planner_id = int(planner_id)
    msg.term = int(term)
    msg.path = [PathKnot(t=float(t), x=float(x), y=float(y)) for t, x, y in region.path]  # timed plans
    return msg


def msg_to_region(msg: VirtualRegion) -> RegionResult:
    """swarm_msgs/VirtualRegion -> vocabulary.RegionResult."""
    if msg.mode not in REGION_MODE_NAMES:
        raise ConfigError("/swarm/region.mode", f"unknown mode {msg.mode}", "use a VirtualRegion.MODE_* constant")
    if msg.seq < 1:
        raise ConfigError("/swarm/region.seq", f"must be >= 1, got {msg.seq}", "number regions from 1")
    knots = tuple((float(k.t), float(k.x), float(k.y)) for k in msg.path)
    if not all(math.isfinite(v) for knot in knots for v in knot):
        raise ConfigError("/swarm/region.path", "a knot is not finite", "publish finite (t s, x m, y m) knots")
    if any(b[0] < a[0] for a, b in zip(knots, knots[1:])):
        raise ConfigError("/swarm/region.path", "knot times decrease", "publish the knots in time order")
    return RegionResult(center=_finite_xy(msg.center.x, msg.center.y, "/swarm/region.center"),
                        radius=float(msg.radius), seq=int(msg.seq), mode=REGION_MODE_NAMES[msg.mode], path=knots)


# --- designation, load, obstacles ------------------------------------------------------------------

def master_msg(master_id: int, term: int, seed: int, reason: str, stamp: Time) -> MasterDesignation:
    """swarm_msgs/MasterDesignation."""
    return MasterDesignation(header=header(stamp), master_id=int(master_id), term=int(term), seed=int(seed),
                             reason=str(reason))


def load_msg(seq: int, center: np.ndarray, yaw: float, stamp: Time) -> ObjectLoad:
    """swarm_msgs/ObjectLoad: place the object at ``center`` (m, world) with ``yaw`` (rad)."""
    return ObjectLoad(header=header(stamp), seq=int(seq), center=Point(x=float(center[0]), y=float(center[1]), z=0.0),
                      yaw=float(yaw))


def polygon_to_array(poly: Polygon) -> np.ndarray:
    """geometry_msgs/Polygon (float32 Point32) -> ``(K, 2)`` float64 vertices, m."""
    return np.array([[p.x, p.y] for p in poly.points], dtype=np.float64).reshape(-1, 2)


def array_to_polygon(vertices: np.ndarray) -> Polygon:
    """``(K, 2)`` vertices (m) -> geometry_msgs/Polygon (float32 on the wire)."""
    return Polygon(points=[Point32(x=float(x), y=float(y), z=0.0) for x, y in np.asarray(vertices, dtype=np.float64)])


def object_state_msg(st: Any, params: Any, stamp: Time) -> ObjectState:
    """``/swarm/object`` from a :class:`swarm_core.object_model.ObjectStatus` ``st`` and the mission's
    :class:`~swarm_core.params.Params` (its tolerances); one builder for world_sim and object_monitor.
    Centre and footprint in frame ``world`` (m, orientation fixed: the object does not turn); strain
    (1), speed spread (m/s), clearance (m), support offset (m) and acceleration (m/s^2) as measured."""
    return ObjectState(
        header=header(stamp), loaded=bool(st.loaded), broken=bool(st.broken), broken_reason=str(st.reason),
        pose=Pose(position=Point(x=float(st.center[0]), y=float(st.center[1]), z=0.0), orientation=Quaternion(w=1.0)),
        footprint=array_to_polygon(st.footprint_world), supporting_agents=[int(a) for a in st.supporting],
        strain=float(st.strain), strain_tolerance=float(params.strain_tol), speed_spread=float(st.speed_spread),
        speed_spread_tolerance=float(params.speed_spread_tol), clearance=float(st.clearance),
        support_offset=float(st.support_offset), support_offset_tolerance=float(params.pad_tol),
        acceleration=float(st.accel))


def obstacle_map_to_arrays(msg: ObstacleMap) -> tuple[list[np.ndarray], np.ndarray | None]:
    """ObstacleMap -> (obstacle polygons, bounds polygon or None when empty), m, world frame."""
    obstacles = [polygon_to_array(p) for p in msg.obstacles]
    bounds = polygon_to_array(msg.bounds)
    return obstacles, (bounds if bounds.shape[0] >= 3 else None)


# --- obstacle points (central -> master handover) ---------------------------------------------------

_XY_FIELDS = [PointField(name="x", offset=0, datatype=PointField.FLOAT64, count=1),
              PointField(name="y", offset=8, datatype=PointField.FLOAT64, count=1)]


def points_to_cloud(points: np.ndarray, stamp: Time) -> PointCloud2:
    """``(K, 2)`` world points (m) -> PointCloud2 with float64 ``x``, ``y`` (exact), frame ``world``."""
    pts = np.ascontiguousarray(np.asarray(points, dtype="<f8").reshape(-1, 2))
    k = pts.shape[0]
    return PointCloud2(header=header(stamp), height=1, width=k, fields=list(_XY_FIELDS), is_bigendian=False,
                       point_step=16, row_step=16 * k, data=array.array("B", pts.tobytes()), is_dense=True)


def cloud_to_points(msg: PointCloud2, field: str = "/swarm/map_points") -> np.ndarray:
    """PointCloud2 with float64 ``x``, ``y`` (as :func:`points_to_cloud` writes) -> ``(K, 2)`` m."""
    names = {f.name: f for f in msg.fields}
    if "x" not in names or "y" not in names or any(names[c].datatype != PointField.FLOAT64 for c in "xy"):
        raise ConfigError(f"{field}.fields", "expected float64 fields x and y", "publish with points_to_cloud()")
    if msg.is_bigendian:
        raise ConfigError(f"{field}.is_bigendian", "big-endian clouds are not supported", "publish little-endian")
    k = int(msg.width) * int(msg.height)
    step = int(msg.point_step)
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if raw.size < k * step or step < 16:
        raise ConfigError(f"{field}.data", f"{raw.size} bytes cannot hold {k} points of {step} bytes",
                          "publish with points_to_cloud()")
    rows = raw[:k * step].reshape(k, step)
    xs = rows[:, names["x"].offset:names["x"].offset + 8].copy().view("<f8").reshape(-1)
    ys = rows[:, names["y"].offset:names["y"].offset + 8].copy().view("<f8").reshape(-1)
    return np.column_stack([xs, ys])
