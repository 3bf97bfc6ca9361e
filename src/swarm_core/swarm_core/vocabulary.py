"""The words every part of the system shares: mission phases, region modes, the plan types, party names.

One definition each, used by the headless runner, the roles, the nodes (through ``swarm_ros.convert``),
the bag reader and the report alike:

* :class:`MissionPhase` and :data:`PHASE_NAMES`: the mission state; the values equal the
  ``swarm_msgs/MissionStatus`` constants (``PLANNING = 0`` ... ``FAILED = 5``), the names are what
  ``MissionStatus.phase_name``, the summary's ``final_phase`` and the progress line print;
* :data:`REGION_MODES`: how a virtual circle was found; the index of a mode is its
  ``swarm_msgs/VirtualRegion`` ``MODE_*`` constant and its code in ``trajectories.npz["regions"]``;
* :class:`Phase1Plan` (what ``swarm_msgs/GoalAssignment`` carries) and :class:`RegionResult`
  (what ``swarm_msgs/VirtualRegion`` carries);
* :data:`CENTRAL` and :func:`agent_name`: the names of the planners (``swarm_msgs/StepAck.node``)
  and of the agents' namespaces (``robot_<i>``, agent ids 0-based).

Arrays are numpy float64 in metres, frame ``world``; agent id = row index. ROS-free.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Iterable
from typing import SupportsInt

import numpy as np

from swarm_core.errors import ConfigError

__all__ = ["MissionPhase", "PHASE_NAMES", "REGION_MODES", "region_mode_code", "region_mode_name", "Phase1Plan", "RegionResult",
           "CENTRAL", "agent_name"]


class MissionPhase(enum.IntEnum):
    """Mission state; values equal the swarm_msgs/MissionStatus constants.

    PLANNING -> FORMING -> LOADING -> TRANSPORTING -> ARRIVED, or FAILED from any of them
    (the transitions are :func:`swarm_core.protocol.phase_in_force`).
    """

    PLANNING = 0
    FORMING = 1
    LOADING = 2
    TRANSPORTING = 3
    ARRIVED = 4
    FAILED = 5

    @property
    def label(self) -> str:
        """Lower-case name, e.g. ``"transporting"`` (MissionStatus.phase_name, summary ``final_phase``)."""
        return self.name.lower()

    @property
    def ended(self) -> bool:
        """True for the two final phases (ARRIVED, FAILED)."""
        return self in (MissionPhase.ARRIVED, MissionPhase.FAILED)


#: ``PHASE_NAMES[phase]`` is the label of phase value ``phase`` (0..5).
PHASE_NAMES: tuple[str, ...] = tuple(p.label for p in MissionPhase)

#: Region modes; ``REGION_MODES[code]`` is the mode of swarm_msgs/VirtualRegion ``MODE_*`` = ``code``.
REGION_MODES: tuple[str, ...] = ("initial", "direct", "boundary", "arrived", "blocked")


def region_mode_code(mode: str) -> int:
    """The integer code (0..4) of region mode ``mode``; ConfigError for an unknown mode."""
    try:
        return REGION_MODES.index(mode)
    except ValueError:
        raise ConfigError("region.mode", f"unknown mode '{mode}'", f"use one of: {', '.join(REGION_MODES)}") from None


def region_mode_name(code: int) -> str:
    """The mode of code ``code`` (the inverse of :func:`region_mode_code`); a code outside 0..4 as its
    decimal text, so a reader of a recorded bag shows what was sent instead of failing."""
    return REGION_MODES[code] if 0 <= code < len(REGION_MODES) else str(code)


#: The two segments (1..4) that supply the goals, first supplies ceil(N/2) of them (Eq. 11).
SegmentPair = tuple[int, int]
#: Delta_1..Delta_4: triangle centroids under the object in each segment (Eq. 10).
SegmentCounts = tuple[int, int, int, int]


def segment_counts_of(values: Iterable[SupportsInt]) -> SegmentCounts:
    """The four counts in ``values`` as :data:`SegmentCounts` (ValueError unless exactly four)."""
    d1, d2, d3, d4 = (int(v) for v in values)
    return (d1, d2, d3, d4)


@dataclasses.dataclass(frozen=True)
class Phase1Plan:
    """The Phase 1 plan (what swarm_msgs/GoalAssignment carries), world frame, m."""

    center: np.ndarray  # (2,) O_c
    radius: float  # r_c
    n: int
    centroid_spacing: float
    chosen_segments: tuple[int, ...]  # 1..4: the planner's SegmentPair; GoalAssignment's uint8[] may carry any count
    segment_counts: SegmentCounts
    matching: str
    goals: np.ndarray  # (N, 2), row = agent id
    goal_segments: np.ndarray  # (N,) int

    def region(self) -> "RegionResult":
        """The plan's circle as the Phase 1 region: seq 1, mode ``initial``, centre O_c (m), radius r_c (m).

        A Phase 1 re-plan (agent loss, :class:`swarm_core.protocol.LossAction` REPLAN) moves this circle
        with its goals: the region seq 1 in force is then the circle of the goals plan in force, and the
        first master starts from it (the central planner's ``first_region``, the agent node alike)."""
        return RegionResult(center=np.asarray(self.center, dtype=np.float64).copy(), radius=float(self.radius), seq=1,
                            mode="initial")


@dataclasses.dataclass(frozen=True)
class RegionResult:
    """A virtual circle (what swarm_msgs/VirtualRegion carries): centre (2,) m, radius m, seq, mode.

    ``path``: under timed plans (:mod:`swarm_core.timed_plan`) the circle path's last knots
    ``((t s, x m, y m), ...)``; empty in step timing.
    """

    center: np.ndarray
    radius: float
    seq: int  # 1 = Phase 1 circle, then 2, 3, ...
    mode: str  # one of REGION_MODES
    path: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        region_mode_code(self.mode)  # validates


#: Name of the central controller: its StepAck.node and its node name (``/central``).
CENTRAL = "central"


def agent_name(agent_id: int) -> str:
    """Name of agent ``agent_id`` (0-based): ``robot_<i>``, its namespace and its StepAck.node as master."""
    return f"robot_{int(agent_id)}"
