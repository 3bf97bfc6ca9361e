"""Goal assignment, paper Eqs. 10-12, plus optional optimal matching.

* Segments S1..S4 are the four quadrants about ``O_c``, numbered counter-clockwise from +x in world
  axes: S1 holds angles in ``[0, pi/2)``, S2 ``[pi/2, pi)``, S3 ``[pi, 3pi/2)``, S4 ``[3pi/2, 2pi)``
  (a point exactly at ``O_c`` counts in S1). The test uses coordinate signs, so it is exact.
* Eq. 10: ``Delta_i`` counts triangle centroids inside segment i AND strictly inside the object's
  footprint (placed at ``O_c`` with fixed orientation).
* Segment pair (NOTES.md): the paper takes "the two segments with max Delta" and its example uses
  S1 and S3; "load evenly distributed" implies diagonally opposite quadrants.
  ``"opposite_max_min"`` (default) takes the opposite pair (1, 3) or (2, 4) maximising
  ``min(Delta_a, Delta_b)``, ties to (1, 3); ``"two_largest"`` is the literal reading (two largest
  Delta, ties to the lower index), which may pick neighbours.
* Eqs. 11-12: greedy without replacement, farthest from ``O_c`` first. The first segment of the
  pair (larger Delta; ties to the lower index) supplies ``ceil(N/2)`` goals to agents
  ``0..ceil(N/2)-1``, the other ``floor(N/2)`` goals to the rest. Odd N, which the paper does not
  cover, thus puts the extra agent in the better-filled segment. Ties in distance (the grid is
  symmetric) are broken by angle counter-clockwise from +x, then by centroid index. Distances and
  angles are computed from centroid offsets relative to ``O_c``, so the order does not depend on
  where the circle is.
* Matching: ``"index"`` is the paper's (agent i takes the i-th goal). The others reorder the same
  goal set (:func:`optimal_matching`): ``"total"`` minimises the total start-to-goal distance
  (``scipy.optimize.linear_sum_assignment``); ``"bottleneck"`` minimises the largest start-to-goal
  distance, then the total among those; ``"squared"`` (the default of
  :class:`~swarm_core.params.Params`) minimises the sum of squared distances, the CAPT assignment
  of Turpin et al. (2014): with synchronised straight-line motion (``phase1_sync``) the agents'
  paths keep apart by at least the goal/start spacing / sqrt(2), so no two agents meet while
  forming (the paper's index order lets a late agent drive through an agent already seated on a
  neighbouring goal). The ``"squared"`` optimum does not change when every goal moves by one offset,
  so :class:`GoalAssigner` matches once for the many circle centres a re-plan tries (its Eq. T1).
* Standing robots (a Phase 1 re-plan after agent loss, :func:`swarm_core.mission_faults.plan_replan`):
  the agents declared lost stand where they stopped and take no part in the assignment, so CAPT's
  guarantee, which holds between agents that all move under one assignment, says nothing about them,
  and Eq. 1's repulsion is far too weak beside the attraction to steer round one (at 5 cm it is
  about 0.06 m/s against ``k_c ||p - Omega||`` of metres per second). With ``standing`` positions
  the optimal matchings take only the pairs whose straight path keeps clear of every standing robot
  (:func:`blocked_paths`; the central planner's clearance is the contact distance ``2 agent_radius``
  plus the step ``v_max dt`` an agent still makes on its old goal,
  :meth:`~swarm_core.roles.CentralPlanner.standing_clearance`) and raise
  :class:`~swarm_core.errors.NoClearPaths` when no such assignment exists. ``"index"`` keeps the
  paper's order and gives no such guarantee (nor does it between moving agents).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import shapely

from swarm_core.errors import ConfigError, NoClearPaths
from swarm_core.geometry import as_points, as_polygon
from swarm_core.packing import _center, centroid_spacing, local_triangle_centroids
from swarm_core.params import MATCHING_RULES, SEGMENT_PAIR_RULES
from swarm_core.vocabulary import SegmentCounts, SegmentPair, segment_counts_of

#: Distances equal to within this (m) are ties in the Eq. 11-12 order.
TIE_QUANTUM = 1e-9
#: A path counts as keeping its clearance from a standing robot to within this (m) (:func:`blocked_paths`).
CLEARANCE_TOL = 1e-9
#: The matchings that reorder the Eq. 11-12 goals by the agents' start positions (all of
#: ``MATCHING_RULES`` but the paper's ``"index"``).
OPTIMAL_CRITERIA = tuple(rule for rule in MATCHING_RULES if rule != "index")


def segment_index(points: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Quadrant segment 1..4 of each point about ``center``, ``(K,)`` int (counter-clockwise from +x)."""
    pts = as_points(points)
    d = pts - _center(center)
    return _segment_of_offsets(d)


def _segment_of_offsets(d: np.ndarray) -> np.ndarray:
    x, y = d[:, 0], d[:, 1]
    seg = np.ones(d.shape[0], dtype=np.int64)
    seg[(x <= 0) & (y > 0)] = 2
    seg[(x < 0) & (y <= 0)] = 3
    seg[(x >= 0) & (y < 0)] = 4
    return seg


@dataclasses.dataclass(frozen=True)
class Assignment:
    """Result of Eqs. 10-12: one goal per agent (row = agent id), world frame, m."""

    goals: np.ndarray  # (N, 2)
    goal_segments: np.ndarray  # (N,) int 1..4, segment of each agent's goal
    chosen_segments: SegmentPair  # (first, second): first supplies ceil(N/2) goals
    segment_counts: SegmentCounts  # Delta_1..Delta_4 (Eq. 10)
    centroids: np.ndarray  # (2 n^2, 2) all triangle centroids (Eq. 9)
    in_footprint: np.ndarray  # (2 n^2,) bool, centroid strictly inside the footprint
    matching: str  # "index", "total", "bottleneck" or "squared"


def choose_segment_pair(counts: SegmentCounts, rule: str = "opposite_max_min") -> SegmentPair:
    """Pick the two segments (first, second); the first has the larger Delta (ties: lower index)."""
    if rule == "opposite_max_min":
        pairs = ((1, 3), (2, 4))
        score = [min(counts[a - 1], counts[b - 1]) for a, b in pairs]
        a, b = pairs[0] if score[0] >= score[1] else pairs[1]
    elif rule == "two_largest":
        order = sorted(range(1, 5), key=lambda s: (-counts[s - 1], s))
        a, b = order[0], order[1]
    else:
        raise ConfigError("segment_pair", f"unknown choice '{rule}'", f"use one of: {', '.join(SEGMENT_PAIR_RULES)}")
    if counts[b - 1] > counts[a - 1] or (counts[b - 1] == counts[a - 1] and b < a):
        a, b = b, a
    return int(a), int(b)


def farthest_first_order(offsets: np.ndarray) -> np.ndarray:
    """Indices of ``offsets`` (relative to ``O_c``) farthest first; ties by angle ccw from +x, then index."""
    dist = np.hypot(offsets[:, 0], offsets[:, 1])
    dq = np.round(dist / TIE_QUANTUM)
    ang = np.mod(np.arctan2(offsets[:, 1], offsets[:, 0]), 2.0 * np.pi)
    idx = np.arange(offsets.shape[0])
    return np.lexsort((idx, ang, -dq))


def assign_goals(center: np.ndarray, r_c: float, n: int, footprint_world: np.ndarray, n_agents: int,
                 segment_pair: str = "opposite_max_min", matching: str = "index",
                 start_positions: np.ndarray | None = None, standing: np.ndarray | None = None,
                 clearance: float | None = None) -> Assignment:
    """Eqs. 10-12: goals for ``n_agents`` agents in the circle ``(center, r_c)`` packed with n x n sub-squares.

    ``footprint_world`` is the object's polygon ``(K, 2)`` in the world frame (placed at ``O_c``).
    ``standing`` ``(S, 2)`` m, world frame: robots that stand still and are not assigned (lost agents
    in a re-plan); an optimal matching keeps every agent's straight path at least ``clearance`` m from
    them (:func:`blocked_paths`; default the goal spacing ``2 r_c / (3 n)``; module docstring). None
    or no rows: the plain Eqs. 10-12 (+ matching), bit for bit.
    Raises :class:`ConfigError` (field ``n_agents``) when a chosen segment holds fewer centroids under
    the object than the agents it must take, and for unknown rules or missing start positions;
    :class:`~swarm_core.errors.NoClearPaths` when no matching keeps the paths clear of ``standing``.
    """
    layout, perm = _assign(center, r_c, n, footprint_world, n_agents, segment_pair, matching, start_positions,
                           standing, clearance)
    return layout.assignment(perm, matching)


@dataclasses.dataclass(frozen=True)
class _Layout:
    """Eqs. 9-12 at one circle centre before any matching (:func:`_goal_layout`), world frame, m."""

    centroids: np.ndarray  # (2 n^2, 2) all triangle centroids (Eq. 9)
    inside: np.ndarray  # (2 n^2,) bool, centroid strictly inside the footprint
    counts: SegmentCounts  # Delta_1..Delta_4 (Eq. 10)
    pair: SegmentPair  # (first, second): first supplies ceil(N/2) goals
    rows: np.ndarray  # (N,) int: centroid row of goal k in the Eq. 11-12 order (agent k's under "index")
    segments: np.ndarray  # (N,) int 1..4, segment of goal k

    def goals(self) -> np.ndarray:
        """``(N, 2)`` m, the goals in the Eq. 11-12 order."""
        result: np.ndarray = self.centroids[self.rows]
        return result

    def assignment(self, perm: np.ndarray | None, matching: str) -> Assignment:
        """Agent i takes goal ``perm[i]`` (``(N,)`` int; None: goal i, the paper's order)."""
        rows, segments = (self.rows, self.segments) if perm is None else (self.rows[perm], self.segments[perm])
        return Assignment(goals=self.centroids[rows], goal_segments=segments, chosen_segments=self.pair,
                          segment_counts=self.counts, centroids=self.centroids, in_footprint=self.inside,
                          matching=matching)


def _assign(center: np.ndarray, r_c: float, n: int, footprint_world: np.ndarray, n_agents: int, segment_pair: str,
            matching: str, start_positions: np.ndarray | None, standing: np.ndarray | None,
            clearance: float | None) -> tuple[_Layout, np.ndarray | None]:
    """:func:`assign_goals` as its layout and matching permutation (None for ``"index"``)."""
    c = _center(center)
    if int(n_agents) != n_agents or n_agents < 1:
        raise ConfigError("n_agents", f"must be a whole number >= 1, got {n_agents}", "use at least one agent")
    n_agents = int(n_agents)
    if matching not in MATCHING_RULES:
        raise ConfigError("matching", f"unknown choice '{matching}'", f"use one of: {', '.join(MATCHING_RULES)}")
    if matching != "index" and start_positions is None:
        raise ConfigError("matching", f"'{matching}' matching needs the agents' start positions",
                          "pass start_positions, or use matching 'index'")
    layout = _goal_layout(c, r_c, n, footprint_world, n_agents, segment_pair)
    if matching == "index":
        return layout, None
    assert start_positions is not None  # refused above with a ConfigError
    start = as_points(start_positions, "start_positions")
    if start.shape[0] != n_agents:
        raise ConfigError("start_positions", f"expected {n_agents} start positions, got {start.shape[0]}",
                          "pass one [x, y] row per agent")
    goals = layout.goals()
    blocked = None
    if standing is not None and as_points(standing, "standing").shape[0]:
        gap = centroid_spacing(r_c, n) if clearance is None else float(clearance)
        if not (math.isfinite(gap) and gap >= 0.0):
            raise ConfigError("clearance", f"must be a finite distance >= 0 m, got {clearance}",
                              "pass the clearance from standing robots in metres, or None for 2 r_c / (3 n)")
        blocked = blocked_paths(start, goals, standing, gap)
    return layout, optimal_matching(start, goals, matching, blocked=blocked)


def _goal_layout(c: np.ndarray, r_c: float, n: int, footprint_world: np.ndarray, n_agents: int,
                 segment_pair: str) -> _Layout:
    """Eqs. 9-12 for ``n_agents`` (int >= 1) in the circle ``(c, r_c)``, ``c`` ``(2,)`` m (checked by the caller)."""
    poly = as_polygon(footprint_world, "footprint")
    local = local_triangle_centroids(r_c, n)
    centroids = c + local
    geom = shapely.Polygon(poly)
    if not geom.is_valid:
        raise ConfigError("footprint", f"the object footprint is not a simple polygon ({shapely.is_valid_reason(geom)})",
                          "list the footprint vertices in order around the boundary, without self-crossings")
    inside = shapely.contains_xy(geom, centroids[:, 0], centroids[:, 1])
    seg = _segment_of_offsets(local)
    counts = segment_counts_of(np.count_nonzero(inside & (seg == s)) for s in range(1, 5))
    first, second = choose_segment_pair(counts, segment_pair)
    need = ((first, (n_agents + 1) // 2), (second, n_agents // 2))
    goal_idx = []
    goal_seg = []
    for s, k in need:
        avail = np.flatnonzero(inside & (seg == s))
        if avail.size < k:
            raise ConfigError(
                "n_agents",
                f"{n_agents} agents need {k} goals in segment S{s}, but only {avail.size} triangle centroids of "
                f"S{s} lie under the object (Delta = {list(counts)}, n = {n})",
                "use fewer agents, a larger object, or a larger n (Theorem 1 permitting)")
        order = avail[farthest_first_order(local[avail])][:k]
        goal_idx.append(order)
        goal_seg.append(np.full(k, s, dtype=np.int64))
    return _Layout(centroids=centroids, inside=inside, counts=counts, pair=(first, second),
                   rows=np.concatenate(goal_idx), segments=np.concatenate(goal_seg))


class GoalAssigner:
    """:func:`assign_goals` for one swarm and one object at many circle centres: the tries of a re-plan
    around standing robots (:meth:`~swarm_core.roles.CentralPlanner._clear_of`), with one matching for
    ``"squared"`` instead of one per centre (a Hungarian matching of N x N each: about 0.6 s at N = 1000).

    ``footprint_local`` ``(K, 2)`` m: the object's polygon relative to ``O_c``; at centre ``c`` it is placed
    at ``footprint_local + c``, as :meth:`~swarm_core.roles.CentralPlanner.plan` places it.
    ``start_positions`` ``(N, 2)`` m, world frame, the same for every centre; the other arguments as for
    :func:`assign_goals` (no ``standing``: a blocked pair is not blocked after a translation).
    ``assigner(c)`` with ``c`` ``(2,)`` m returns ``assign_goals(c, r_c, n, footprint_local + c, ...)``.

    Why one matching serves every centre: Eqs. 9-12 work on the centroid offsets from ``O_c`` (the
    packing, the segments, Delta, the pair and the farthest-first order), so at centre ``c`` the goals
    ``g_k(c) = c + o_k`` are those at the first centre ``c0`` moved by ``t = c - c0`` whenever the same
    centroid rows come out in the same order (checked: the strict footprint test may flip a centroid
    that lies on the boundary up to round-off, and that centre then gets its own matching). For any
    perfect matching sigma (agent i takes goal sigma(i); starts ``s_i``)

        sum_i ||s_i - g_sigma(i)(c0) - t||^2
            = sum_i ||s_i - g_sigma(i)(c0)||^2 - 2 t . (sum_i s_i - sum_k g_k(c0)) + N ||t||^2,   (T1)

    and the last two terms of (T1) do not depend on sigma: the permutation with the least sum of squares
    at ``c0`` has the least at every ``c``. The goals are computed at ``c`` as :func:`assign_goals`
    computes them (``c + o_k``, not the ``c0`` goals plus ``t``), so a call returns :func:`assign_goals`'s
    result bit for bit unless ``linear_sum_assignment`` would break a tie (sums of squares equal up to
    round-off) the other way at ``c``; both are then optimal. ``"index"`` has no matching to save;
    ``"total"`` (sum of distances) and ``"bottleneck"`` (largest distance) are not invariant under a
    translation of the goals, so they match at every centre, as :func:`assign_goals` does.
    """

    def __init__(self, r_c: float, n: int, footprint_local: np.ndarray, n_agents: int,
                 segment_pair: str = "opposite_max_min", matching: str = "index",
                 start_positions: np.ndarray | None = None) -> None:
        self.r_c = r_c
        self.n = n
        self.footprint_local = np.asarray(footprint_local, dtype=np.float64)
        self.n_agents = n_agents
        self.segment_pair = segment_pair
        self.matching = matching
        self.start_positions = start_positions
        self._first: tuple[np.ndarray, np.ndarray] | None = None  # (layout rows, permutation) of "squared"

    def __call__(self, center: np.ndarray) -> Assignment:
        """The assignment at centre ``center`` ``(2,)`` m, world frame (errors as :func:`assign_goals`)."""
        c = _center(center)
        if self._first is not None:  # checked on the first call: n_agents, matching "squared", start positions
            layout = _goal_layout(c, self.r_c, self.n, self.footprint_local + c, int(self.n_agents),
                                  self.segment_pair)
            rows, perm = self._first
            if np.array_equal(layout.rows, rows):
                return layout.assignment(perm, self.matching)
        layout, got = _assign(c, self.r_c, self.n, self.footprint_local + c, self.n_agents, self.segment_pair,
                              self.matching, self.start_positions, None, None)
        if self.matching == "squared" and self._first is None:
            assert got is not None  # an optimal matching always has a permutation
            self._first = (layout.rows, got)
        return layout.assignment(got, self.matching)


def _squared_distance_matrix(start: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``(N, M)`` squared start-to-goal distances, m^2, for ``(N, 2)`` starts and ``(M, 2)`` goals."""
    diff = start[:, None, :] - goals[None, :, :]
    result: np.ndarray = np.einsum("ijk,ijk->ij", diff, diff)
    return result


def paths_blocked(start: np.ndarray, goals: np.ndarray, standing: np.ndarray, clearance: float) -> np.ndarray:
    """``(N,)`` bool: agent i's straight path ``start[i] -> goals[i]`` is blocked by a standing robot, the rule
    of :func:`blocked_paths` for the pairs of one assignment (``start``, ``goals`` ``(N, 2)``, m)."""
    s = as_points(start, "start_positions")
    g = as_points(goals, "goals")
    if s.shape != g.shape:
        raise ConfigError("goals", f"{g.shape[0]} goals for {s.shape[0]} agents", "pass one goal per agent")
    out = np.zeros(s.shape[0], dtype=bool)
    for yj in as_points(standing, "standing"):
        out |= _too_near(s - yj, g - s, clearance)
    return out


def _too_near(a: np.ndarray, b: np.ndarray, clearance: float) -> np.ndarray:
    """``a`` ``(..., 2)`` standing robot -> start, ``b`` ``(..., 2)`` start -> goal (m): the path comes nearer
    than ``min(clearance, ||a||)`` (less :data:`CLEARANCE_TOL`) to the robot, ``(...)`` bool."""
    ab = np.einsum("...k,...k->...", a, b)
    bb = np.einsum("...k,...k->...", b, b)
    t = np.clip(np.divide(-ab, bb, out=np.zeros_like(ab), where=bb > 0.0), 0.0, 1.0)
    q = a + t[..., None] * b  # the path's nearest point, relative to the robot
    d = np.sqrt(np.einsum("...k,...k->...", q, q))
    d0 = np.sqrt(np.einsum("...k,...k->...", a, a))
    result: np.ndarray = d < np.minimum(clearance, d0) - CLEARANCE_TOL
    return result


def synchronised_separation(start: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``(N,)`` m: each agent's least distance to any other while all move on straight lines ``start -> goals``
    reaching the same fraction of their paths at every instant (``phase1_sync``; Eq. 1 without repulsion).

    For agents i, j with ``dx = start_i - start_j`` and ``dg = goals_i - goals_j`` the distance at fraction
    ``s`` is ``||dx + s (dg - dx)||``, minimised over ``s`` in [0, 1]. ``inf`` for a single agent.
    """
    s = as_points(start, "start_positions")
    g = as_points(goals, "goals")
    n = s.shape[0]
    out = np.full(n, np.inf)
    for lo in range(0, n, 256):  # row blocks keep the (rows, N, 2) arrays small for large swarms
        dx = s[lo:lo + 256, None, :] - s[None, :, :]
        e = (g[lo:lo + 256, None, :] - g[None, :, :]) - dx
        ee = np.einsum("ijk,ijk->ij", e, e)
        xe = np.einsum("ijk,ijk->ij", dx, e)
        t = np.clip(np.divide(-xe, ee, out=np.zeros_like(xe), where=ee > 0.0), 0.0, 1.0)
        q = dx + t[:, :, None] * e
        d = np.sqrt(np.einsum("ijk,ijk->ij", q, q))
        rows = np.arange(d.shape[0])
        d[rows, lo + rows] = np.inf
        out[lo:lo + 256] = d.min(axis=1)
    return out


def capt_bound(start: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``(N,)`` m: the separation CAPT guarantees each agent under a min-sum-of-squares assignment,
    ``min_j min(||start_i - start_j||, ||goals_i - goals_j||) / sqrt(2)`` (Turpin et al. 2014)."""
    s = as_points(start, "start_positions")
    g = as_points(goals, "goals")
    if s.shape[0] < 2:
        return np.full(s.shape[0], np.inf)
    from scipy.spatial import cKDTree  # lazy: keeps scipy out of agent processes (RSS)

    ds = np.asarray(cKDTree(s).query(s, k=2)[0])[:, 1]
    dg = np.asarray(cKDTree(g).query(g, k=2)[0])[:, 1]
    result: np.ndarray = np.minimum(ds, dg) / math.sqrt(2.0)
    return result


def blocked_paths(start: np.ndarray, goals: np.ndarray, standing: np.ndarray, clearance: float) -> np.ndarray:
    """``(N, M)`` bool: agent i's straight path ``start[i] -> goals[k]`` passes a standing robot too close.

    ``start`` ``(N, 2)``, ``goals`` ``(M, 2)``, ``standing`` ``(S, 2)`` m (world frame), ``clearance`` m.
    A path is blocked when it comes nearer to some standing robot ``y`` than ``min(clearance,
    ||start[i] - y||)`` (less :data:`CLEARANCE_TOL`): a path clears every standing robot by the
    clearance, and an agent that already stands closer than that may only move away (its path never
    gets nearer than it is). With ``phase1_sync`` each agent moves along that straight line
    (Eq. 1's attraction; the repulsion cannot bend it), so an unblocked path keeps the clearance.
    """
    s = as_points(start, "start_positions")
    g = as_points(goals, "goals")
    out = np.zeros((s.shape[0], g.shape[0]), dtype=bool)
    y = as_points(standing, "standing")
    if y.shape[0] == 0 or s.shape[0] == 0 or g.shape[0] == 0:
        return out
    b = g[None, :, :] - s[:, None, :]  # (N, M, 2) path vectors
    for yj in y:
        a = np.broadcast_to((s - yj)[:, None, :], b.shape)  # standing robot -> start
        out |= _too_near(a, b, clearance)
    return out


def optimal_matching(start: np.ndarray, goals: np.ndarray, criterion: str,
                     blocked: np.ndarray | None = None) -> np.ndarray:
    """Permutation ``perm`` so agent i takes ``goals[perm[i]]``, optimal for ``criterion``.

    ``start`` ``(N, 2)`` and ``goals`` ``(N, 2)`` in metres, world frame. ``blocked`` ``(N, N)`` bool:
    pairs that may not be matched (:func:`blocked_paths`); the optimum is then taken over the other
    pairs, and :class:`~swarm_core.errors.NoClearPaths` is raised when they hold no perfect matching.
    ``"total"``: minimum sum of start-to-goal distances (Hungarian, ``linear_sum_assignment``).
    ``"bottleneck"``: minimum largest distance, found by binary search over the sorted distinct
    distances with a bipartite perfect-matching check (Hopcroft-Karp); then minimum total among the
    assignments that respect it.
    ``"squared"``: minimum sum of squared distances (Hungarian; CAPT, see the module docstring).
    """
    if criterion not in OPTIMAL_CRITERIA:
        raise ConfigError("matching", f"unknown optimal criterion '{criterion}'",
                          f"use one of: {', '.join(OPTIMAL_CRITERIA)}")
    squared = _squared_distance_matrix(as_points(start), as_points(goals))
    if squared.shape[0] != squared.shape[1]:
        raise ConfigError("start_positions", f"{squared.shape[0]} agents for {squared.shape[1]} goals",
                          "pass one start position per goal")
    from scipy.optimize import linear_sum_assignment  # lazy: keeps scipy out of agent processes (RSS)

    if blocked is not None and np.any(blocked):
        allowed = ~np.asarray(blocked, dtype=bool)
        if not _perfect(allowed, squared.shape[0]):
            stuck = np.flatnonzero(~allowed.any(axis=1))
            why = (f"agent rows {stuck.tolist()} have no goal" if stuck.size
                   else "no assignment gives every agent a goal")
            raise NoClearPaths(f"{why} whose straight path keeps clear of the standing robots "
                               f"({int(allowed.sum())} of {allowed.size} start-goal pairs are clear)")
        squared = np.where(allowed, squared, np.inf)
    if criterion == "squared":
        rows, cols = linear_sum_assignment(squared)
    else:
        cost = np.sqrt(squared)
        if criterion == "total":
            rows, cols = linear_sum_assignment(cost)
        else:  # "bottleneck"
            limit = bottleneck_value(cost)
            rows, cols = linear_sum_assignment(np.where(cost <= limit, cost, np.inf))
    perm = np.empty(squared.shape[0], dtype=np.int64)
    perm[rows] = cols
    return perm


def bottleneck_value(cost: np.ndarray) -> float:
    """Smallest threshold t such that a perfect matching uses only entries ``<= t``."""
    n = cost.shape[0]
    values = np.unique(cost)
    # the optimum is at least the largest row minimum and column minimum
    lower = max(cost.min(axis=1).max(), cost.min(axis=0).max())
    lo = int(np.searchsorted(values, lower))
    hi = values.size - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if _perfect(cost <= values[mid], n):
            hi = mid
        else:
            lo = mid + 1
    return float(values[lo])


def _perfect(adj: np.ndarray, n: int) -> bool:
    from scipy.sparse import csr_matrix  # lazy: keeps scipy out of agent processes (RSS)
    from scipy.sparse.csgraph import maximum_bipartite_matching

    match = maximum_bipartite_matching(csr_matrix(adj), perm_type="column")
    return bool(np.all(match >= 0)) and match.size == n


def matching_cost(start_positions: np.ndarray, goals: np.ndarray) -> tuple[float, float]:
    """(total, max) start-to-goal distance, m, when agent i goes to ``goals[i]``."""
    s = as_points(start_positions, "start_positions")
    g = as_points(goals, "goals")
    d = np.hypot(*(s - g).T)
    return float(d.sum()), float(d.max()) if d.size else 0.0
