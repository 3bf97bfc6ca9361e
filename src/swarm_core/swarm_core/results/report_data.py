"""A recorded run as arrays: read a rosbag2/MCAP bag and turn its messages into numpy series.

ROS-free (numpy, ``mcap`` through :mod:`swarm_core.results.bagio`, ``rosbags`` for decoding): the report and the replay work on any machine,
with or without a ROS build. Messages are decoded with a ``rosbags`` typestore built from the
``ros2msg`` schemas embedded in the bag, so the bag is self-describing.

* :func:`open_bag` finds the bag (a run directory holding ``bag/``, a bag directory with
  ``metadata.yaml``, or one ``.mcap`` file) and gives a :class:`BagSource` built on
  :mod:`swarm_core.results.bagio`: its topics, types and recorded QoS, raw CDR messages
  (:meth:`BagSource.iter_raw`, for replay) and decoded messages (:meth:`BagSource.iter_decoded`).
* :func:`load_run` reads the topics the report needs into a :class:`RunData`: per-agent
  trajectories from ``/swarm/poses``, Phase 1 plans (``/swarm/goals``), regions, master
  designations, mission statuses and object states, the command samples the run rejected
  (``/swarm/rejections``; the rejected samples themselves are left out of the plans), plus derived series (goals in force, formation
  errors E and E_s, distance travelled, speeds, phase times, outcome).

Every read problem (missing path, empty bag, truncated or corrupt file, undecodable message) raises
:class:`swarm_core.results.bagio.BagError`, whose ``str()`` is one line saying what is wrong and how to fix it.

Units: metres, seconds (sim time), frame ``world``; agent id = pose index.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path
from typing import Any, Iterable, Iterator, NamedTuple, Sequence

import numpy as np

from swarm_core.cdr_header import CdrTruncated, read_pose_array
from swarm_core.results.bagio import BagError, BagInfo, BagMessage, TopicInfo, bag_info, read_bag
from swarm_core.vocabulary import PHASE_NAMES, MissionPhase, region_mode_name

#: MissionStatus phase constants (swarm_msgs/MissionStatus) by name, as plain ints.
PLANNING, FORMING, LOADING, TRANSPORTING, ARRIVED, FAILED = (int(p) for p in MissionPhase)

#: Topics the report reads (scans, commands, odometry and markers are not needed).
REPORT_TOPICS = (
    "/world/obstacles",
    "/swarm/poses",
    "/swarm/goals",
    "/swarm/region",
    "/swarm/master",
    "/swarm/status",
    "/swarm/object",
    "/swarm/load",
    "/swarm/rejections",
    "/swarm/events",
)

#: The command topics whose samples the nodes accept or reject (swarm_core.admission); a rejected
#: sample stays in the bag, and a ``/swarm/rejections`` record names it by the SHA-256 of its CDR.
COMMAND_TOPICS = ("/swarm/master", "/swarm/region", "/swarm/goals", "/swarm/load")
REJECTIONS_TOPIC = "/swarm/rejections"


BagReadError = BagError  # the report's read errors are bagio's: one line "<path>: <reason>. Fix: <fix>"

_FIX_RECORD = "record a run first (./scripts/run or scripts/launch_swarm.py) and pass its output directory"


# --------------------------------------------------------------------------------------------
# Reading the bag (on top of swarm_core.results.bagio)
# --------------------------------------------------------------------------------------------


def _time_s(stamp: Any) -> float:
    """``builtin_interfaces/Time`` -> seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def resolve_bag_path(path: str | Path) -> Path:
    """The bag directory or .mcap file for ``path``: a run directory holding ``bag/`` resolves to it."""
    p = Path(path)
    if p.is_dir() and not (p / "metadata.yaml").exists() and not list(p.glob("*.mcap")) and (p / "bag").is_dir():
        return p / "bag"
    return p


class BagSource:
    """An opened, complete bag: ``info`` (:class:`swarm_core.results.bagio.BagInfo`), ``topics``, raw and
    decoded messages. ``summary_json`` is the run's ``summary.json`` when it lies beside the bag.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = resolve_bag_path(path)
        self.info: BagInfo = bag_info(self.path)  # BagError: missing, empty file, truncated, not MCAP
        if self.info.message_count == 0:
            raise BagError(str(self.path), "holds no messages (the recorder stopped before the first step)",
                           _FIX_RECORD)
        self.topics: dict[str, TopicInfo] = self.info.topics
        self.summary_json = self._find_summary()
        self._typestore: Any = None
        self._rejected: set[str] | None = None

    def _find_summary(self) -> Path | None:
        base = self.path if self.path.is_dir() else self.path.parent
        for cand in (base / "summary.json", base.parent / "summary.json"):
            if cand.is_file():
                return cand
        return None

    def iter_raw(self, topics: Iterable[str] | None = None, start_ns: int | None = None) -> Iterator[BagMessage]:
        """Recorded messages as CDR bytes in log-time order (``start_ns``: drop earlier ones)."""
        for msg in read_bag(self.path, topics=topics):
            if start_ns is None or msg.log_time_ns >= start_ns:
                yield msg

    def typestore(self) -> Any:
        """A ``rosbags`` typestore of every type whose full ros2msg schema the bag embeds."""
        if self._typestore is None:
            from rosbags.typesys import Stores, get_types_from_msg, get_typestore

            store = get_typestore(Stores.EMPTY)
            for info in self.topics.values():
                if not info.definition or info.msgtype in store.fielddefs:
                    continue
                try:
                    types = get_types_from_msg(info.definition, info.msgtype)
                    store.register({k: v for k, v in types.items() if k not in store.fielddefs})
                except Exception as exc:  # noqa: BLE001 - rosbags raises several parser errors
                    raise BagError(str(self.path), f"the embedded schema of {info.msgtype} does not parse ({exc})",
                                   "record with swarm_core.results.bagio, which embeds full ros2msg schemas") from None
            if any(t.msgtype not in store.fielddefs for t in self.topics.values()):
                fallback = get_typestore(Stores.ROS2_JAZZY)  # schema-less topics of standard types
                store.register({k: v for k, v in fallback.fielddefs.items() if k not in store.fielddefs})
            self._typestore = store
        return self._typestore

    def decode(self, raw: BagMessage) -> Any:
        """Decode one message; the result has the ROS field names (``msg.header.stamp.sec`` ...)."""
        try:
            return self.typestore().deserialize_cdr(raw.data, raw.msgtype)
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise BagError(str(self.path), f"a {raw.msgtype} message on {raw.topic} at t = "
                           f"{raw.log_time_ns * 1e-9:.3f} s does not decode ({type(exc).__name__}: {exc})",
                           "the bag is corrupt or its schema does not match its data; record the run again") from None

    def iter_decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[BagMessage, Any]]:
        """``(raw, decoded)`` pairs in log-time order."""
        for raw in self.iter_raw(topics):
            yield raw, self.decode(raw)

    def rejected_digests(self) -> set[str]:
        """SHA-256 (hex) of every command sample the world sim rejected (its ``/swarm/rejections``)."""
        if self._rejected is None:
            self._rejected = set()
            if REJECTIONS_TOPIC in self.topics:
                self._rejected = {str(self.decode(raw).digest) for raw in self.iter_raw([REJECTIONS_TOPIC])}
        return self._rejected

    def iter_admitted(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """:meth:`iter_raw` without the command samples the run rejected (they are marked, not plans)."""
        rejected = self.rejected_digests()
        for raw in self.iter_raw(topics):
            if rejected and raw.topic in COMMAND_TOPICS and hashlib.sha256(raw.data).hexdigest() in rejected:
                continue
            yield raw


class PoseXY(NamedTuple):
    """A ``geometry_msgs/PoseArray`` reduced to what the report needs: stamp (s) and x, y (N, 2)."""

    stamp_s: float
    xy: np.ndarray


def decode_pose_array_xy(data: bytes) -> PoseXY | None:
    """Fast path for ``geometry_msgs/PoseArray`` CDR (little-endian XCDR1): stamp and positions.

    Parsed by :func:`swarm_core.cdr_header.read_pose_array` (the nodes' parser). Returns ``None``
    when the buffer is not in that form (big-endian, truncated), so the caller can fall back to a
    full decode.
    """
    try:
        parsed = read_pose_array(data)
    except CdrTruncated:
        return None
    if parsed is None:
        return None
    sec, nanosec = divmod(parsed.header.stamp_ns, 1_000_000_000)  # exact: stamp_ns = sec 1e9 + nanosec
    return PoseXY(sec + 1e-9 * nanosec, parsed.poses[:, :2].astype(np.float64))


def _report_messages(source: BagSource, topics: Sequence[str]) -> Iterator[tuple[str, float, Any]]:
    """``(topic, log_time_s, message)`` for the report: poses by the fast path, the rest decoded."""
    for raw in source.iter_admitted(topics):
        if raw.topic == "/swarm/poses" and raw.msgtype == "geometry_msgs/msg/PoseArray":
            fast = decode_pose_array_xy(raw.data)
            if fast is not None:
                yield raw.topic, raw.log_time_ns * 1e-9, fast
                continue
        yield raw.topic, raw.log_time_ns * 1e-9, source.decode(raw)


def open_bag(path: str | Path) -> BagSource:
    """Open a run directory (holding ``bag/``), a rosbag2 bag directory or one ``.mcap`` file.

    Raises :class:`BagError` (one line) when it is missing, empty, truncated or not a bag.
    """
    return BagSource(path)


# --------------------------------------------------------------------------------------------
# The run as arrays
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass
class GoalPlan:
    """One ``swarm_msgs/GoalAssignment``: the Phase 1 plan (Eqs. 7-12); ``goals`` row = agent id."""

    t: float
    seq: int
    center: np.ndarray
    radius: float
    n: int
    centroid_spacing: float
    chosen_segments: tuple[int, ...]
    segment_counts: tuple[int, ...]
    matching: str
    goals: np.ndarray
    goal_segments: np.ndarray


@dataclasses.dataclass
class Region:
    """One ``swarm_msgs/VirtualRegion``: a virtual circle (seq 1 = Phase 1, then one per Phase 2 plan)."""

    t: float
    seq: int
    center: np.ndarray
    radius: float
    phase: int
    mode: str
    planner_id: int
    #: timed plans: the circle path's knots ((t s, x m, y m), ...) the message carried; () in step timing
    path: tuple[tuple[float, float, float], ...] = ()


def _knots(path: Any) -> tuple[tuple[float, float, float], ...]:
    """VirtualRegion.path (swarm_msgs/PathKnot t, x, y) as knots; () for none (an old bag has no path)."""
    return tuple((float(k.t), float(k.x), float(k.y)) for k in path)


def region_shift(plan_center: np.ndarray, region: "Region | None") -> np.ndarray:
    """How far (m) the goals of a Phase 1 plan centred at ``plan_center`` have moved under ``region`` in force
    (Eqs. 15-16: a pure translation): ``region.center - plan_center`` for a Phase 2 region (seq >= 2), zero
    for none or the Phase 1 region (seq 1), which a re-plan (agent loss) has superseded: the goals of a
    re-plan are taken from the new circle, and the first Phase 2 region moves from there."""
    if region is None or region.seq < 2:
        return np.zeros(2)
    return np.asarray(region.center, dtype=np.float64) - np.asarray(plan_center, dtype=np.float64)


@dataclasses.dataclass
class Designation:
    """One ``swarm_msgs/MasterDesignation``."""

    t: float
    master_id: int
    term: int
    seed: int
    reason: str


@dataclasses.dataclass
class RejectionRecord:
    """One ``swarm_msgs/Rejection``: a command sample the world sim refused (swarm_core.admission)."""

    t: float
    topic: str
    publisher: str
    reason: str
    detail: str
    number: int


@dataclasses.dataclass
class RunData:
    """Everything the report plots, in numpy arrays (metres, seconds, frame ``world``)."""

    source: str
    scenario: str = ""
    seed: int | None = None
    bounds: np.ndarray | None = None
    obstacles: list[np.ndarray] = dataclasses.field(default_factory=list)
    target: np.ndarray | None = None
    # /swarm/poses
    pose_t: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    positions: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0, 2)))
    # plans
    goal_plans: list[GoalPlan] = dataclasses.field(default_factory=list)
    regions: list[Region] = dataclasses.field(default_factory=list)
    masters: list[Designation] = dataclasses.field(default_factory=list)
    load_t: list[float] = dataclasses.field(default_factory=list)
    rejections: list[RejectionRecord] = dataclasses.field(default_factory=list)  # /swarm/rejections
    events: list[dict[str, Any]] = dataclasses.field(default_factory=list)  # /swarm/events (faults, issue 11)
    # /swarm/status
    status_t: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    phase: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=int))
    goals_seq: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=int))
    region_seq: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=int))
    distance_to_target: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    collisions: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=int))
    min_clearance: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    failure_reason: str = ""
    # /swarm/object
    object_t: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    loaded: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=bool))
    broken: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=bool))
    broken_reason: str = ""
    object_center: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
    footprints: list[np.ndarray] = dataclasses.field(default_factory=list)
    strain: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    strain_tolerance: float = math.nan
    speed_spread: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    speed_spread_tolerance: float = math.nan
    clearance: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    #: the largest support (pad) offset from the object's rigid fit (m) and the object's acceleration
    #: (m/s^2) per /swarm/object message; NaN in a bag recorded before ObjectState carried them
    support_offset: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    support_offset_tolerance: float = math.nan
    accel: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    #: s subtracted from every stamp: 0 for a simulated run (sim time starts at 0), the first
    #: ``/swarm/status`` stamp for a run on the system clock (:data:`WALL_CLOCK_STAMP_S`)
    time_origin_s: float = 0.0
    summary: dict[str, Any] = dataclasses.field(default_factory=dict)
    topics: dict[str, TopicInfo] = dataclasses.field(default_factory=dict)  # every recorded topic

    # -- basic facts -------------------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return int(self.positions.shape[1]) if self.positions.ndim == 3 else 0

    @property
    def swarm_size(self) -> int:
        """N: from the poses, else summary.json's ``agents``, else the number of ``/robot_<i>/`` namespaces."""
        if self.n_agents:
            return self.n_agents
        agents = self.summary.get("agents") if isinstance(self.summary, dict) else None
        if isinstance(agents, int) and agents > 0:
            return agents
        ids = {name.split("/")[1] for name in self.topics if name.startswith("/robot_")}
        return len(ids)

    @property
    def end_time(self) -> float:
        ends = [a[-1] for a in (self.pose_t, self.status_t, self.object_t) if len(a)]
        return float(max(ends)) if ends else 0.0

    @property
    def plan(self) -> GoalPlan | None:
        """The first Phase 1 plan (the one the paper's Figs. 3-5 show)."""
        return self.goal_plans[0] if self.goal_plans else None

    @property
    def master_id(self) -> int:
        return self.masters[-1].master_id if self.masters else -1

    def title(self) -> str:
        """``"narrow_corners, N = 10, seed 1"``: names the run in figure titles."""
        parts = [self.scenario or "unknown scenario", f"N = {self.swarm_size}"]
        if self.seed is not None:
            parts.append(f"seed {self.seed}")
        return ", ".join(parts)

    # -- phases ------------------------------------------------------------------------------
    def phase_at(self, t: np.ndarray) -> np.ndarray:
        """Mission phase in force at times ``t`` (from the latest status at or before t; -1 before any)."""
        t = np.asarray(t, dtype=float)
        if not len(self.status_t):
            return np.full(t.shape, -1, dtype=int)
        idx = np.searchsorted(self.status_t, t + 1e-9, side="right") - 1
        out = np.where(idx >= 0, self.phase[np.clip(idx, 0, None)], -1)
        return out.astype(int)

    def phase_start(self, phase: int) -> float | None:
        """First sim time (s) with status ``phase``, ``None`` if never reached."""
        hit = np.flatnonzero(self.phase == phase)
        return float(self.status_t[hit[0]]) if hit.size else None

    def phase_intervals(self) -> list[tuple[str, float, float]]:
        """Consecutive runs of one phase: ``(name, t_start, t_end)``."""
        out: list[tuple[str, float, float]] = []
        if not len(self.status_t):
            return out
        change = np.flatnonzero(np.diff(self.phase) != 0) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [len(self.phase)]])
        for s, e in zip(starts, ends):
            t_end = float(self.status_t[e]) if e < len(self.status_t) else float(self.status_t[-1])
            out.append((PHASE_NAMES[int(self.phase[s])] if 0 <= self.phase[s] < 6 else str(self.phase[s]),
                        float(self.status_t[s]), t_end))
        return out

    @property
    def final_phase(self) -> int:
        return int(self.phase[-1]) if len(self.phase) else -1

    def outcome(self) -> tuple[bool, str]:
        """``(success, one-sentence statement)`` of how the mission ended, and why if it failed."""
        end = self.end_time
        if self.final_phase == ARRIVED:
            return True, f"Mission succeeded: the object reached the target intact at t = {end:.1f} s."
        if self.final_phase == FAILED:
            why = self.failure_reason or self.broken_reason or "no reason was recorded"
            return False, f"Mission FAILED at t = {end:.1f} s: {why}."
        if self.broken.any():
            return False, f"Mission FAILED: the object broke ({self.broken_reason or 'no reason recorded'})."
        name = PHASE_NAMES[self.final_phase] if 0 <= self.final_phase < 6 else "unknown"
        return False, (f"Mission did not finish: the recording ends at t = {end:.1f} s in phase '{name}' "
                       "with no ARRIVED or FAILED status (the run was interrupted or timed out).")

    # -- derived series ----------------------------------------------------------------------
    def region_by_seq(self) -> dict[int, Region]:
        return {r.seq: r for r in self.regions}

    def goals_in_force(self) -> np.ndarray:
        """Omega_i at each pose sample, ``(S, N, 2)``; NaN before the first plan is in force.

        Goals are the Phase 1 plan named by the status's ``goals_seq`` shifted by the change of
        region centre since that plan (Eqs. 15-16: a pure translation), using the status's
        ``region_seq``. Without statuses the latest plan/region published before each sample is used.
        """
        s, n = self.pose_t.size, self.n_agents
        out = np.full((s, n, 2), np.nan)
        if not self.goal_plans or s == 0:
            return out
        plans = {p.seq: p for p in self.goal_plans}
        regions = self.region_by_seq()
        if len(self.status_t):
            idx = np.searchsorted(self.status_t, self.pose_t + 1e-9, side="right") - 1
            gseq = np.where(idx >= 0, self.goals_seq[np.clip(idx, 0, None)], 0)
            rseq = np.where(idx >= 0, self.region_seq[np.clip(idx, 0, None)], 0)
        else:
            pt = np.array([p.t for p in self.goal_plans])
            rt = np.array([r.t for r in self.regions]) if self.regions else np.zeros(0)
            gi = np.searchsorted(pt, self.pose_t, side="left") - 1
            gseq = np.array([self.goal_plans[i].seq if i >= 0 else 0 for i in gi])
            ri = np.searchsorted(rt, self.pose_t, side="left") - 1 if len(rt) else np.full(s, -1)
            rseq = np.array([self.regions[i].seq if i >= 0 else 0 for i in ri])
        for k in np.unique(np.stack([gseq, rseq], axis=1), axis=0):
            g, r = int(k[0]), int(k[1])
            plan = plans.get(g)
            if plan is None or plan.goals.shape[0] != n:
                continue
            rows = (gseq == g) & (rseq == r)
            out[rows] = plan.goals + region_shift(plan.center, regions.get(r))
        return out

    def goal_error(self) -> np.ndarray:
        """E(t) = mean_i ||p_i - Omega_i(t)||, m, per pose sample (NaN before goals exist)."""
        om = self.goals_in_force()
        return np.linalg.norm(self.positions - om, axis=2).mean(axis=1) if self.n_agents else np.zeros(0)

    def shape_error(self, max_samples: int = 2000) -> tuple[np.ndarray, np.ndarray]:
        """E_s(t) = mean_{i<j} | ||p_i - p_j|| - ||Omega_i - Omega_j|| |, m: ``(t, E_s)``.

        Translation invariant, so it measures the formation's shape against the Phase 1 goals
        whatever the region. At most ``max_samples`` evenly spaced pose samples (pairs grow as N^2).
        """
        om = self.goals_in_force()
        valid = np.flatnonzero(np.isfinite(om[:, 0, 0])) if self.n_agents else np.zeros(0, dtype=int)
        if valid.size == 0 or self.n_agents < 2:
            return np.zeros(0), np.zeros(0)
        pick = valid[np.unique(np.linspace(0, valid.size - 1, min(max_samples, valid.size)).round().astype(int))]
        iu = np.triu_indices(self.n_agents, 1)
        vals = np.empty(pick.size)
        for k, row in enumerate(pick):
            p, g = self.positions[row], om[row]
            dp = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)[iu]
            dg = np.linalg.norm(g[:, None, :] - g[None, :, :], axis=2)[iu]
            vals[k] = np.abs(dp - dg).mean()
        return self.pose_t[pick], vals

    def distance_travelled(self) -> np.ndarray:
        """Cumulative path length of each agent, ``(S, N)`` m (0 at the first sample)."""
        if self.pose_t.size == 0:
            return np.zeros((0, self.n_agents))
        steps = np.linalg.norm(np.diff(self.positions, axis=0), axis=2)
        return np.vstack([np.zeros((1, self.n_agents)), np.cumsum(steps, axis=0)])

    def speeds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-agent speed from successive poses: ``(t_mid (S-1,), speeds (S-1, N))``, m/s."""
        if self.pose_t.size < 2:
            return np.zeros(0), np.zeros((0, self.n_agents))
        dt = np.diff(self.pose_t)
        dt = np.where(dt > 0, dt, np.nan)
        v = np.linalg.norm(np.diff(self.positions, axis=0), axis=2) / dt[:, None]
        return 0.5 * (self.pose_t[1:] + self.pose_t[:-1]), v

    def segment_of_time(self, t0: float | None, t1: float | None) -> np.ndarray:
        """Boolean mask of pose samples with ``t0 <= t <= t1`` (``None`` = open end)."""
        m = np.ones(self.pose_t.shape, dtype=bool)
        if t0 is not None:
            m &= self.pose_t >= t0 - 1e-9
        if t1 is not None:
            m &= self.pose_t <= t1 + 1e-9
        return m


def _xy(point: Any) -> np.ndarray:
    return np.array([float(point.x), float(point.y)])


def _polygon(poly: Any) -> np.ndarray:
    return np.array([[float(p.x), float(p.y)] for p in poly.points], dtype=float).reshape(-1, 2)


#: A first ``/swarm/status`` stamped later than this (s, 1973) is on the system clock (a run without
#: world_sim: real robots or their stand-ins); sim time starts at 0.
WALL_CLOCK_STAMP_S = 1e8


def _to_mission_time(run: RunData) -> None:
    """Stamps on the system clock become mission time: s since the first ``/swarm/status`` (the monitor's start)."""
    if not run.status_t.size or run.status_t[0] < WALL_CLOCK_STAMP_S:
        return
    t0 = float(run.status_t[0])
    run.time_origin_s = t0
    for name in ("pose_t", "status_t", "object_t"):
        setattr(run, name, getattr(run, name) - t0)
    run.load_t = [t - t0 for t in run.load_t]
    run.goal_plans = [dataclasses.replace(g, t=g.t - t0) for g in run.goal_plans]
    run.regions = [dataclasses.replace(r, t=r.t - t0) for r in run.regions]
    run.masters = [dataclasses.replace(m, t=m.t - t0) for m in run.masters]


def run_data_from_messages(messages: Iterable[tuple[str, float, Any]], source: str = "") -> RunData:
    """Build :class:`RunData` from ``(topic, log_time_s, decoded_message)`` in log-time order.

    Works with any decoded objects with ROS field names (rosbags or rclpy messages). Times are the
    messages' header stamps (sim time), falling back to log time; a run stamped on the system
    clock (no world_sim) is shifted to mission time, 0 at its first status (:attr:`RunData.time_origin_s`).
    """
    run = RunData(source=source)
    pose_t: list[float] = []
    poses: list[np.ndarray] = []
    st: dict[str, list[Any]] = {k: [] for k in ("t", "phase", "goals_seq", "region_seq", "dist", "coll", "clear")}
    ob: dict[str, list[Any]] = {k: [] for k in ("t", "loaded", "broken", "center", "strain", "spread", "clear",
                                                 "offset", "accel")}
    seen_regions: set[int] = set()

    def stamp_of(msg: Any, log_t: float) -> float:
        header = getattr(msg, "header", None)
        if header is None:
            return log_t
        t = _time_s(header.stamp)
        return t if (t > 0.0 or log_t == 0.0) else log_t

    for topic, log_t, msg in messages:
        if topic == "/world/obstacles":
            if run.bounds is None:
                run.scenario = str(msg.scenario)
                run.bounds = _polygon(msg.bounds)
                run.obstacles = [_polygon(p) for p in msg.obstacles]
                run.target = _xy(msg.target)
        elif topic == "/swarm/poses":
            if isinstance(msg, PoseXY):
                arr, t_msg = msg.xy, (msg.stamp_s if (msg.stamp_s > 0.0 or log_t == 0.0) else log_t)
            else:
                arr = np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=float).reshape(-1, 2)
                t_msg = stamp_of(msg, log_t)
            if poses and arr.shape != poses[-1].shape:
                raise BagError(source or "/swarm/poses", f"/swarm/poses changes from {poses[-1].shape[0]} to "
                               f"{arr.shape[0]} agents mid-run", "record one mission with a fixed swarm size per bag")
            pose_t.append(t_msg)
            poses.append(arr)
        elif topic == "/swarm/goals":
            ids = np.asarray(list(msg.agent_ids), dtype=int)
            goals = np.array([[g.x, g.y] for g in msg.goals], dtype=float).reshape(-1, 2)
            segs = np.asarray(list(msg.goal_segments), dtype=int)
            if ids.size == goals.shape[0] and ids.size and ids.min() >= 0:
                order = np.full((ids.max() + 1, 2), np.nan)
                order[ids] = goals
                so = np.zeros(ids.max() + 1, dtype=int)
                so[ids] = segs if segs.size == ids.size else 0
                goals, segs = order, so
            run.goal_plans.append(GoalPlan(
                t=stamp_of(msg, log_t), seq=int(msg.seq), center=_xy(msg.center), radius=float(msg.radius),
                n=int(msg.n), centroid_spacing=float(msg.centroid_spacing),
                chosen_segments=tuple(int(s) for s in msg.chosen_segments),
                segment_counts=tuple(int(s) for s in msg.segment_counts), matching=str(msg.matching),
                goals=goals, goal_segments=segs))
        elif topic == "/swarm/region":
            seq = int(msg.seq)
            if seq in seen_regions:
                continue
            seen_regions.add(seq)
            mode = int(msg.mode)
            run.regions.append(Region(
                t=stamp_of(msg, log_t), seq=seq, center=_xy(msg.center), radius=float(msg.radius),
                phase=int(msg.phase), mode=region_mode_name(mode),
                planner_id=int(msg.planner_id), path=_knots(getattr(msg, "path", ()))))
        elif topic == "/swarm/master":
            run.masters.append(Designation(stamp_of(msg, log_t), int(msg.master_id), int(msg.term),
                                           int(msg.seed), str(msg.reason)))
        elif topic == "/swarm/load":
            run.load_t.append(stamp_of(msg, log_t))
        elif topic == REJECTIONS_TOPIC:
            run.rejections.append(RejectionRecord(stamp_of(msg, log_t), str(msg.topic), str(msg.publisher),
                                                  str(msg.reason), str(msg.detail), int(msg.number)))
        elif topic == "/swarm/events":
            try:
                run.events.append(json.loads(str(msg.data)))
            except ValueError:
                pass  # not an event of ours
        elif topic == "/swarm/status":
            st["t"].append(stamp_of(msg, log_t))
            st["phase"].append(int(msg.phase))
            st["goals_seq"].append(int(msg.goals_seq))
            st["region_seq"].append(int(msg.region_seq))
            st["dist"].append(float(msg.distance_to_target))
            st["coll"].append(int(msg.collisions))
            st["clear"].append(float(msg.min_clearance))
            if msg.failure_reason:
                run.failure_reason = str(msg.failure_reason)
        elif topic == "/swarm/object":
            ob["t"].append(stamp_of(msg, log_t))
            ob["loaded"].append(bool(msg.loaded))
            ob["broken"].append(bool(msg.broken))
            ob["center"].append([msg.pose.position.x, msg.pose.position.y])
            ob["strain"].append(float(msg.strain))
            ob["spread"].append(float(msg.speed_spread))
            ob["clear"].append(float(msg.clearance))
            ob["offset"].append(float(getattr(msg, "support_offset", math.nan)))
            ob["accel"].append(float(getattr(msg, "acceleration", math.nan)))
            run.support_offset_tolerance = float(getattr(msg, "support_offset_tolerance", math.nan))
            run.footprints.append(_polygon(msg.footprint))
            run.strain_tolerance = float(msg.strain_tolerance)
            run.speed_spread_tolerance = float(msg.speed_spread_tolerance)
            if msg.broken and msg.broken_reason and not run.broken_reason:
                run.broken_reason = str(msg.broken_reason)

    if poses:
        order = np.argsort(np.asarray(pose_t), kind="stable")
        run.pose_t = np.asarray(pose_t)[order]
        run.positions = np.stack(poses)[order]
    run.status_t = np.asarray(st["t"], dtype=float)
    run.phase = np.asarray(st["phase"], dtype=int)
    run.goals_seq = np.asarray(st["goals_seq"], dtype=int)
    run.region_seq = np.asarray(st["region_seq"], dtype=int)
    run.distance_to_target = np.asarray(st["dist"], dtype=float)
    run.collisions = np.asarray(st["coll"], dtype=int)
    run.min_clearance = np.asarray(st["clear"], dtype=float)
    run.object_t = np.asarray(ob["t"], dtype=float)
    run.loaded = np.asarray(ob["loaded"], dtype=bool)
    run.broken = np.asarray(ob["broken"], dtype=bool)
    run.object_center = np.asarray(ob["center"], dtype=float).reshape(-1, 2)
    run.strain = np.asarray(ob["strain"], dtype=float)
    run.support_offset = np.asarray(ob["offset"], dtype=float)
    run.accel = np.asarray(ob["accel"], dtype=float)
    run.speed_spread = np.asarray(ob["spread"], dtype=float)
    run.clearance = np.asarray(ob["clear"], dtype=float)
    run.regions.sort(key=lambda r: r.seq)
    if run.masters:
        run.seed = run.masters[0].seed  # the central node designates with the mission seed; summary.json wins
    _to_mission_time(run)
    return run


def load_run(path: str | Path, topics: Sequence[str] = REPORT_TOPICS) -> RunData:
    """Read the bag at ``path`` (run dir, bag dir or .mcap) into :class:`RunData`.

    ``summary.json`` beside the bag, when present, supplies the seed, scenario and summary figures.
    Raises :class:`BagError` when the bag is missing, empty, truncated or undecodable. A bag without
    ``/swarm/poses`` (a mission that failed before its first step) still loads: ``n_agents`` is 0
    and :meth:`RunData.outcome` says why it failed.
    """
    source = open_bag(path)
    present = [t for t in topics if t in source.topics]
    run = run_data_from_messages(_report_messages(source, present), source=str(source.path))
    run.topics = dict(source.topics)
    if source.summary_json is not None:
        try:
            run.summary = json.loads(source.summary_json.read_text())
        except (OSError, ValueError):
            run.summary = {}
    if isinstance(run.summary, dict):
        if run.summary.get("seed") is not None:
            try:
                run.seed = int(run.summary["seed"])
            except (TypeError, ValueError):
                run.seed = None
        if not run.scenario and run.summary.get("scenario"):
            run.scenario = str(run.summary["scenario"])
    return run
