"""The four roles of the system (one class per kind of node), shared by the headless runner and ROS.

* :class:`CentralPlanner` (``central_node``): Phase 1, the first free circle, the square and its
  triangle packing (Eqs. 7-9), the goal assignment (Eqs. 10-12), the formation check and the
  seeded choice of the master agent.
* :class:`AgentBrain` (``agent_node``, one per robot): holds its goal Omega_i, shifts it by the
  change of circle centre in Phase 2 (Eqs. 15-16 as a pure translation) and commands Eq. 1.
* :class:`MasterPlanner` (inside the master agent's node): Phase 2, fits the next free circle
  towards T from the fused scans of all agents (Sec. IV).
* :class:`WorldModel` (``world_sim``): the simulated world: positions, range sensors (Eqs. 2-5),
  integration, the fragile object and the metrics.

Arrays are numpy float64, positions ``(N, 2)`` in metres, frame ``world``, agent id = row index.
Timing (docs/ARCHITECTURE.md, lockstep): a plan computed from step-k data takes effect at step k+1;
the roles hold no timing policy beyond that, the caller (mission or node) applies it.
"""

from __future__ import annotations

import functools
from typing import Any, Sequence

import numpy as np

from swarm_core.assignment import (CLEARANCE_TOL, Assignment, GoalAssigner, assign_goals, capt_bound,
                                   paths_blocked, synchronised_separation)
from swarm_core.circle_fit import CircleFitter
from swarm_core.dynamics import eq1_velocity, eq1_velocity_views, integrate, saturate
from swarm_core.errors import ConfigError, NoClearPaths, NoFreeCircle
from swarm_core.geometry import polygon_segments
from swarm_core.metrics import MetricsAccumulator
from swarm_core.object_model import ObjectModel, ObjectStatus
from swarm_core.params import Params
from swarm_core.phase2 import translate_goals
from swarm_core.timed_plan import CirclePath, Knots
from swarm_core.scenario import Scenario
from swarm_core.sensing import RangeSensor, scan_points
from swarm_core.vocabulary import MissionPhase, Phase1Plan, RegionResult, segment_counts_of

__all__ = ["CentralPlanner", "AgentBrain", "MasterPlanner", "WorldModel", "batch_commands", "batch_on_region",
           "group_commands",
           "NoFreeCircle"]


#: A re-plan around standing robots tries at most this many free ring centres besides the fitter's own
#: (:meth:`CentralPlanner.plan`): each try is one goal assignment; with ``"squared"`` the tries share the
#: first one's matching (:class:`~swarm_core.assignment.GoalAssigner`); with ``"total"`` and
#: ``"bottleneck"`` each try matches anew (Hungarian, about 10 ms at N = 300, 0.6 s at N = 1000).
CLEAR_TRIES = 48


# ----------------------------------------------------------------------------------- central node
class CentralPlanner:
    """Phase 1 decisions of the central controller (paper Sec. III)."""

    def __init__(self, scenario: Scenario, seed: int) -> None:
        self.scenario = scenario
        self.params = scenario.params
        self.seed = int(seed)
        self.fitter = CircleFitter(self.params, bounds=scenario.bounds)
        self.last_plan: Phase1Plan | None = None

    def plan(self, positions: np.ndarray, scan_points: np.ndarray, standing: np.ndarray | None = None) -> Phase1Plan:
        """Fit the first free circle near the swarm, pack it and assign goals (Eqs. 7-12).

        ``positions`` ``(N, 2)`` m of the agents to plan for, ``scan_points`` ``(K, 2)`` m the fused
        obstacle points (Eq. 5), world frame. ``standing`` ``(S, 2)`` m: robots that stand still and get
        no goal (the lost agents of a re-plan, :func:`swarm_core.mission_faults.plan_replan`). They are
        obstacles: their positions join the obstacle points of the circle fit (after the scan points),
        so the circle keeps ``r_c + circle_margin`` from them and, as the fitter's map goes to the
        master, so does every Phase 2 circle (the object is never placed or carried over one); and
        every live agent's straight path keeps :meth:`standing_clearance` from them (the circle and
        matching are chosen for it, :meth:`_clear_of`).
        None or no rows: the plan without them, bit for bit.
        The object footprint is centred at O_c. Raises NoFreeCircle, NoClearPaths or ConfigError.
        """
        p = self.params
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        still = None if standing is None else np.asarray(standing, dtype=np.float64).reshape(-1, 2)
        if still is not None and still.shape[0] == 0:
            still = None
        obstacles = scan_points if still is None else np.vstack([np.asarray(scan_points, dtype=np.float64)
                                                                 .reshape(-1, 2), still])
        center = self.fitter.initial(pos, obstacles)
        if still is None:
            a = assign_goals(center, p.r_c, p.n, self.scenario.footprint_local + center, pos.shape[0],
                             segment_pair=p.segment_pair, matching=p.matching, start_positions=pos)
        else:
            center, a = self._clear_of(center, pos, obstacles, still)
        self.last_plan = Phase1Plan(center=np.asarray(center, dtype=np.float64).copy(), radius=float(p.r_c), n=int(p.n),
                                    centroid_spacing=float(p.centroid_spacing), chosen_segments=tuple(a.chosen_segments),
                                    segment_counts=segment_counts_of(a.segment_counts), matching=a.matching,
                                    goals=np.asarray(a.goals, dtype=np.float64), goal_segments=np.asarray(a.goal_segments))
        return self.last_plan

    def _clear_of(self, center: np.ndarray, pos: np.ndarray, obstacles: np.ndarray,
                  still: np.ndarray) -> tuple[np.ndarray, Assignment]:
        """The circle and goals of a re-plan around the robots ``still`` ``(S, 2)`` m that stand (:meth:`plan`).

        First choice: the plain assignment (the configured matching; CAPT with ``"squared"``) in a free
        circle whose every straight path keeps :meth:`standing_clearance` from each standing robot:
        ``center`` (the fitter's) if it is one, else the nearest of at most :data:`CLEAR_TRIES` free ring
        centres (:meth:`CircleFitter.free_ring_centres`) that is. Then CAPT's guarantee between the
        moving agents holds unchanged. Else, with an optimal matching, the matching restricted to the
        clear pairs in ``center`` (:func:`~swarm_core.assignment.assign_goals` with ``standing``), taken
        only if no two agents come closer on their synchronised paths than CAPT's bound
        (:func:`~swarm_core.assignment.synchronised_separation` >= :func:`~swarm_core.assignment.capt_bound`).
        Else :class:`~swarm_core.errors.NoClearPaths`. The plain assignments come from one
        :class:`~swarm_core.assignment.GoalAssigner` (with ``"squared"`` one matching for every circle)."""
        p = self.params
        gap = self.standing_clearance()
        fp = self.scenario.footprint_local
        plain = GoalAssigner(p.r_c, p.n, fp, pos.shape[0], segment_pair=p.segment_pair, matching=p.matching,
                             start_positions=pos)
        first = plain(center)
        if not paths_blocked(pos, first.goals, still, gap).any():
            return center, first
        store = self.fitter.points if p.accumulate_points else obstacles
        for c in self.fitter.free_ring_centres(pos, store)[:CLEAR_TRIES]:
            a = plain(c)
            if not paths_blocked(pos, a.goals, still, gap).any():
                return np.asarray(c, dtype=np.float64).copy(), a
        if p.matching == "index":
            raise NoClearPaths(f"the paper's index matching sends an agent within {gap:.3f} m of a standing robot in "
                               f"each of {CLEAR_TRIES + 1} circles tried; use an optimal matching (e.g. 'squared')")
        a = assign_goals(center, p.r_c, p.n, fp + center, pos.shape[0], segment_pair=p.segment_pair,
                         matching=p.matching, start_positions=pos, standing=still, clearance=gap)
        short = synchronised_separation(pos, a.goals) < capt_bound(pos, a.goals) - CLEARANCE_TOL
        if short.any():
            raise NoClearPaths(f"no circle of {CLEAR_TRIES + 1} tried has paths clear of the standing robots, and "
                               f"matching round them brings {int(short.sum())} agents closer than CAPT's bound")
        return center, a

    def standing_clearance(self) -> float:
        """How far (m) a re-plan keeps every live agent's straight path from a standing robot's centre.

        The contact distance ``2 agent_radius`` plus ``v_max dt``: a plan decided from step-k poses is
        in force from step k+1, so an agent makes one more step of at most ``v_max dt`` on its old goal
        first, and its real path (from ``p(k+1)``) lies within that distance of the planned one (from
        ``p(k)``). So even an agent at full speed never touches a standing robot; one at its Phase 1
        synchronised speed ``limit_i < v_max`` keeps ``(v_max - limit_i) dt`` more."""
        p = self.params
        return float(2.0 * p.agent_radius + p.v_max * p.dt)

    def first_region(self) -> RegionResult:
        """The Phase 1 circle as region seq 1 (mode "initial")."""
        if self.last_plan is None:
            raise RuntimeError("plan() has not run yet")
        return self.last_plan.region()

    def formation_converged(self, positions: np.ndarray) -> bool:
        """True when every agent is within ``convergence_tol`` (m) of its Phase 1 goal."""
        if self.last_plan is None:
            return False
        d = np.asarray(positions, dtype=np.float64) - self.last_plan.goals
        return bool(np.all(np.einsum("ij,ij->i", d, d) <= self.params.convergence_tol ** 2))

    def choose_master(self) -> int:
        """The master agent id, drawn uniformly at random from a generator seeded with the mission seed."""
        rng = np.random.default_rng([self.seed, 0x6D617374])  # "mast": own stream, same id on every call
        return int(rng.integers(self.params.n_agents))


@functools.lru_cache(maxsize=16)
def _unsaturated(params: Params) -> Params:
    """``params`` with an unreachable top speed: Eq. 1 before the agent applies its own limit."""
    return params.replace(v_max=1e12)


def _limit_rows(u: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Scale each row of ``u`` (m/s) whose norm exceeds its limit down to it, direction kept."""
    speed = np.sqrt(np.einsum("ij,ij->i", u, u))
    scale = np.minimum(1.0, limits / np.maximum(speed, 1e-300))
    result: np.ndarray = u * scale[:, None]
    return result


# ------------------------------------------------------------------------------------ agent node
class AgentBrain:
    """One robot's decisions: its goal Omega_i and its Eq. 1 command.

    Speed limit: ``params.v_max`` in Phase 2. In Phase 1 with ``params.phase1_sync`` (default) the
    agent keeps the synchronous convergence of the unsaturated Eq. 1 (all agents move on straight
    lines and arrive together) under the top speed: at its first command after :meth:`set_goal`
    with the plan's centre it sets ``limit_i = d_i / T_1`` with ``d_i`` its distance to its goal and
    ``T_1 = (max_j ||p_j - O_c|| + r_c) / v_max`` the longest any agent can need (every goal lies
    within r_c of O_c), which every agent computes alike from the poses it receives. So
    ``limit_i <= v_max`` and every agent's remaining fraction of its path is the same at all times.
    """

    def __init__(self, agent_id: int, params: Params) -> None:
        self.agent_id = int(agent_id)
        self.params = params
        self.goal: np.ndarray | None = None
        self.ref_center: np.ndarray | None = None
        self.region_seq = 0
        self.goals_seq = 0  # centralized: the Phase 1 plan of the goals the central node sent (take_goal)
        self.speed_limit = float(params.v_max)
        self._sync_pending = False
        #: timed plans (Params.plan_timing "timed"): the Phase 1 goal Omega_i^0 and the circle path
        self.goal0: np.ndarray | None = None
        self.path: CirclePath | None = None
        self._early_paths: list[tuple[int, Knots]] = []

    def set_goal(self, goal: np.ndarray, center: np.ndarray | None = None) -> None:
        """Set the Phase 1 goal Omega_i (m). ``center`` (the plan's O_c) sets the reference circle
        and, with ``phase1_sync``, makes the next :meth:`command` fix the synchronised speed limit."""
        g = np.asarray(goal, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(g)):
            raise ConfigError("goal", f"must be finite, got {g.tolist()}", "send a finite [x, y] goal")
        self.goal = g.copy()
        self.speed_limit = float(self.params.v_max)
        if center is not None:
            self.ref_center = np.asarray(center, dtype=np.float64).reshape(2).copy()
            self._sync_pending = bool(self.params.phase1_sync) and self.region_seq <= 1
            if self.params.plan_timing == "timed":
                self.goal0 = g.copy()
                self.path = CirclePath(self.ref_center)
                for seq, knots in self._early_paths:
                    self.path.hold(seq, knots)
                self._early_paths = []

    def hold_path(self, seq: int, knots: Knots) -> bool:
        """Timed plans: keep region plan ``seq`` and its circle-path ``knots`` ((t, x, y), s and m);
        False for a duplicate or stale one. Kept for later when it comes before the Phase 1 goal."""
        if self.path is None:
            self._early_paths.append((int(seq), tuple(knots)))
            return True
        return self.path.hold(seq, knots)

    def advance_to(self, t: float) -> None:
        """Timed plans: set the goal to ``Omega_i^0 + C(t) - O_c`` for the agent's own time ``t`` (s).

        Once the circle path has started (t past its first knot) the speed limit is the full
        ``v_max``, as with a Phase 2 region in step timing."""
        if self.path is None or self.goal0 is None:
            return
        self.goal = self.goal0 + self.path.offset_at(t)
        if self.path.newest_seq and self.speed_limit != self.params.v_max and t >= self.path.start_time:
            self.speed_limit = float(self.params.v_max)
            self._sync_pending = False

    def sync_limit(self, positions: np.ndarray) -> float:
        """The Phase 1 synchronised speed limit (m/s) for the poses ``positions`` (see class doc)."""
        pos = np.asarray(positions, dtype=np.float64)
        p = self.params
        assert self.ref_center is not None and self.goal is not None  # set by set_goal(goal, center)
        reach = float(np.max(np.hypot(pos[:, 0] - self.ref_center[0], pos[:, 1] - self.ref_center[1]))) + p.r_c
        d_i = float(np.hypot(*(pos[self.agent_id] - self.goal)))
        return max(min(p.v_max, p.v_max * d_i / reach), 1e-9)

    def settle_limit(self, positions: np.ndarray) -> None:
        """Fix a pending Phase 1 synchronised speed limit for the poses ``positions`` (what :meth:`command`
        does first); used by a caller that computes Eq. 1 itself (``swarm_core.command_trajectory``)."""
        if self._sync_pending and self.goal is not None:
            self.speed_limit = self.sync_limit(positions)
            self._sync_pending = False

    def on_region(self, region: RegionResult) -> None:
        """Eqs. 15-16 (corrected): ``Omega_i += O_c(new) - O_c(previous)``.

        The first region seen (seq 1, the Phase 1 circle) only sets the reference centre; regions
        with a seq not above the last one are ignored (duplicates, late deliveries).
        """
        if region.seq <= self.region_seq:
            return
        center = np.asarray(region.center, dtype=np.float64).reshape(2)
        self.region_seq = int(region.seq)
        if region.seq >= 2:  # Phase 2: every agent moves alike at the full top speed
            self.speed_limit = float(self.params.v_max)
            self._sync_pending = False
        if self.ref_center is None or self.goal is None:
            self.ref_center = center.copy()
            return
        self.goal = translate_goals(self.goal, self.ref_center, center)
        self.ref_center = center.copy()

    def take_goal(self, goal: np.ndarray, center: np.ndarray, goals_seq: int, region_seq: int) -> None:
        """Centralized strategy: execute the goal Omega_i (m) the central node computed (``swarm_msgs/AgentGoal``).

        The agent shifts nothing itself: the central node applied Eqs. 15-16 for every agent with
        :func:`batch_on_region` (the headless runner's own call, so the goals are the same numbers).
        The speed rules stay the agent's, as with its own goals: a new ``goals_seq`` (a Phase 1 plan)
        is :meth:`set_goal` with the plan's ``center`` (the synchronised Phase 1 speed), and the first
        ``region_seq >= 2`` (Phase 2) switches to the full top speed, as :meth:`on_region` does.
        """
        if int(goals_seq) != self.goals_seq:
            self.set_goal(goal, center=center)
            self.goals_seq = int(goals_seq)
        else:
            g = np.asarray(goal, dtype=np.float64).reshape(2)
            if not np.all(np.isfinite(g)):
                raise ConfigError("goal", f"must be finite, got {g.tolist()}", "send a finite [x, y] goal")
            self.goal = g.copy()
        if int(region_seq) > self.region_seq:
            self.region_seq = int(region_seq)
            if self.region_seq >= 2:  # Phase 2: every agent moves alike at the full top speed (on_region)
                self.speed_limit = float(self.params.v_max)
                self._sync_pending = False

    def command(self, positions: np.ndarray) -> np.ndarray:
        """Eq. 1 velocity (m/s, world) for this agent's row of ``positions``; zero without a goal."""
        if self.goal is None:
            return np.zeros(2)
        if self._sync_pending:
            self.speed_limit = self.sync_limit(positions)
            self._sync_pending = False
        u = eq1_velocity(positions, self.goal[None, :], _unsaturated(self.params), rows=[self.agent_id])
        result: np.ndarray = _limit_rows(u, np.array([self.speed_limit]))[0]
        return result


def batch_commands(brains: Sequence[AgentBrain], positions: np.ndarray) -> np.ndarray:
    """The commands of all ``brains`` at once, ``(N, 2)`` m/s: the same maths as ``AgentBrain.command``.

    Used by the headless runner (one vectorised Eq. 1 instead of N calls); agents without a goal
    command zero. Row i is ``brains[i]`` whose agent id must be i.
    """
    pos = np.asarray(positions, dtype=np.float64)
    have = [b.goal is not None for b in brains]
    if not any(have):
        return np.zeros_like(pos)
    for b in brains:
        if b._sync_pending:
            b.speed_limit = b.sync_limit(pos)
            b._sync_pending = False
    fast = _unsaturated(brains[0].params)
    limits = np.array([b.speed_limit for b in brains])
    if all(have):
        goals = np.array([b.goal for b in brains])
        return _limit_rows(eq1_velocity(pos, goals, fast), limits)
    rows = np.flatnonzero(have)
    goals = np.array([brains[int(i)].goal for i in rows])
    out = np.zeros_like(pos)
    out[rows] = _limit_rows(eq1_velocity(pos, goals, fast, rows=rows), limits[rows])
    return out


def group_commands(brains: Sequence[AgentBrain], positions: np.ndarray) -> np.ndarray:
    """``brains[j].command(positions)`` for every brain of one swarm at once (any agent ids), ``(len(brains), 2)``
    m/s, row j for ``brains[j]``: one vectorised Eq. 1 for an agent group's members (``swarm_agent.agent_group``),
    equal to the members' own calls bit for bit (each row's repulsion is the dense sum a one-row call takes,
    ``eq1_velocity(..., dense=True)``; a pending synchronised limit is settled first, as there)."""
    pos = np.asarray(positions, dtype=np.float64)
    out = np.zeros((len(brains), 2))
    act = [j for j, b in enumerate(brains) if b.goal is not None]
    if not act:
        return out
    for j in act:
        brains[j].settle_limit(pos)
    goals = np.array([brains[j].goal for j in act])
    u = eq1_velocity(pos, goals, _unsaturated(brains[0].params), rows=[brains[j].agent_id for j in act], dense=True)
    out[act] = _limit_rows(u, np.array([brains[j].speed_limit for j in act]))
    return out


def batch_commands_views(brains: Sequence[AgentBrain], views: np.ndarray) -> np.ndarray:
    """``AgentBrain.command(views[i])`` for every brain at once, ``(N, 2)`` m/s (each agent its own view).

    ``views`` ``(N, N, 2)`` m (:func:`swarm_core.dynamics.eq1_velocity_views`); agents without a
    goal command zero. Row i is ``brains[i]`` whose agent id must be i.
    """
    n = len(brains)
    have = np.array([b.goal is not None for b in brains])
    out = np.zeros((n, 2))
    if not have.any():
        return out
    for i, b in enumerate(brains):
        if b._sync_pending and b.goal is not None:
            b.speed_limit = b.sync_limit(views[i])
            b._sync_pending = False
    goals = np.array([b.goal if b.goal is not None else np.zeros(2) for b in brains])
    u = eq1_velocity_views(views, goals, _unsaturated(brains[0].params))
    limits = np.array([b.speed_limit for b in brains])
    out[have] = _limit_rows(u, limits)[have]
    return out


def batch_on_region(brains: Sequence[AgentBrain], region: RegionResult) -> None:
    """``AgentBrain.on_region`` for many brains with one validation of the region (headless runner).

    Each goal moves by :func:`swarm_core.phase2.translate_goals` (Eqs. 15-16 as a pure
    translation), as in :meth:`AgentBrain.on_region`.
    """
    center = np.asarray(region.center, dtype=np.float64).reshape(2)
    if not np.all(np.isfinite(center)):
        raise ConfigError("region.center", f"must be finite, got {center.tolist()}", "send a finite [x, y] centre")
    seq = int(region.seq)
    v_max = None
    for b in brains:
        if seq <= b.region_seq:
            continue
        b.region_seq = seq
        if seq >= 2:
            v_max = b.params.v_max if v_max is None else v_max
            b.speed_limit = float(v_max)
            b._sync_pending = False
        if b.ref_center is None or b.goal is None:
            b.ref_center = center.copy()
            continue
        b.goal = translate_goals(b.goal, b.ref_center, center)  # Eqs. 15-16 (phase2, one home)
        b.ref_center = center


# --------------------------------------------------------------------------------- master agent
class MasterPlanner:
    """Phase 2 planner of the master agent: the next free circle towards T from all agents' scans."""

    def __init__(self, params: Params, first_region: RegionResult, bounds: np.ndarray | None = None,
                 agent_id: int = -1) -> None:
        self.params = params
        self.agent_id = int(agent_id)
        self.fitter = CircleFitter(params, bounds=bounds)
        self.target = np.asarray(params.target, dtype=np.float64)
        self.region = first_region
        self.blocked_reason = ""

    def plan(self, scan_points: np.ndarray) -> RegionResult:
        """Fit the next circle from the fused scan points ``(K, 2)`` (accumulated if configured).

        Returns the new region (seq + 1). When no free circle exists the region keeps the last
        centre with mode "blocked" and ``blocked_reason`` says why (Assumption 2 failed).
        """
        try:
            fit = self.fitter.next(self.region.center, self.target, scan_points)
            center, mode = fit.center, fit.mode
        except NoFreeCircle as exc:
            center, mode = self.region.center.copy(), "blocked"
            self.blocked_reason = str(exc)
        self.region = RegionResult(center=np.asarray(center, dtype=np.float64).copy(), radius=float(self.params.r_c),
                                   seq=self.region.seq + 1, mode=mode)
        return self.region


# ------------------------------------------------------------------------------------ world sim
class WorldModel:
    """The simulated world: agents, sensors, integration, the fragile object and the metrics.

    Velocities are saturated at the agents' top speed by the agents (Eq. 1); the world applies the
    same clamp again as the robots' physical limit, so a faulty command cannot exceed ``v_max``.
    """

    def __init__(self, scenario: Scenario, seed: int) -> None:
        self.scenario = scenario
        self.params = p = scenario.params
        self.seed = int(seed)
        self.positions = np.asarray(scenario.starts, dtype=np.float64).copy()
        self.t = 0.0
        self.step_index = 0
        n = self.positions.shape[0]
        self.beta = np.full(n, p.beta)
        self.sensor = RangeSensor(scenario.obstacles, scenario.bounds, p.sensor_range, p.m, p.sensor_noise_std,
                                  seed=np.random.SeedSequence([self.seed, 0x73656E73]))
        self.object = ObjectModel.of_scenario(scenario)
        segments = polygon_segments(list(scenario.obstacles) + [scenario.bounds])
        self.metrics = MetricsAccumulator(p.agent_radius, segments, scenario.obstacles)
        self.velocities = np.zeros_like(self.positions)
        self.start_positions = self.positions.copy()
        self.distance = np.zeros(n)
        self.phase = MissionPhase.PLANNING
        self.goals: np.ndarray | None = None

    def sense(self) -> tuple[np.ndarray, np.ndarray]:
        """Every agent's ranges ``(N, m)`` (Eq. 2) at the current positions and the fused points ``(K, 2)`` (Eq. 5)."""
        ranges = self.sensor.scan(self.positions, self.beta)
        return ranges, scan_points(self.positions, ranges, self.beta, self.params.sensor_range)

    def load_object(self, center: np.ndarray, exclude: Sequence[int] = ()) -> None:
        """Place the object centred at ``center`` (m) on the agents now under its footprint (not ``exclude``: lost ones)."""
        self.object.load(self.positions, center, exclude=exclude)

    def passive_velocities(self, velocities: np.ndarray, silent: Sequence[int]) -> np.ndarray:
        """Velocities ``(N, 2)`` m/s with the robots that sent no command this step filled in (faults).

        World model of a silent robot (its process dead, stopped, or declared lost; docs/ARCHITECTURE.md
        "Failover"): its motors are unpowered and free-wheel, so while it supports the loaded object the
        rigid object carries it along at the mean velocity of the commanding supports (the object's
        translation); otherwise it stands still. ``silent``: agent ids.
        """
        v = np.asarray(velocities, dtype=np.float64).copy()
        quiet = {int(i) for i in silent}
        if not quiet:
            return v
        st = self.object.status()
        sup = {int(i) for i in st.supporting} if st.loaded else set()
        driving = sorted(sup - quiet)
        carry = v[driving].mean(axis=0) if driving else np.zeros(2)
        for i in sorted(quiet):
            v[i] = carry if i in sup else 0.0
        return v

    def step(self, velocities: np.ndarray) -> None:
        """Integrate ``velocities`` ``(N, 2)`` m/s over dt, then update the object and the metrics."""
        v = saturate(np.asarray(velocities, dtype=np.float64).reshape(self.positions.shape), self.params.v_max)
        new = integrate(self.positions, v, self.params.dt)
        d = new - self.positions
        self.distance += np.sqrt(np.einsum("ij,ij->i", d, d))
        self.positions = new
        self.velocities = v
        self.t = (self.step_index + 1) * self.params.dt
        self.step_index += 1
        self.object.update(self.positions, v)
        self.metrics.record(self.t, self.positions, self.goals, v, int(self.phase))

    def object_status(self) -> ObjectStatus:
        return self.object.status()

    @property
    def collisions(self) -> int:
        """Agents that touched an obstacle plus agent pairs that touched, so far."""
        return len(self.metrics.obstacle_collision_agents) + len(self.metrics.agent_collision_pairs)

    def min_clearance(self) -> float:
        arr = self.metrics.arrays()["min_clearance"]
        return float(np.min(arr)) if arr.size else float("inf")

    def summary(self) -> dict[str, Any]:
        """World-side figures: time, collisions, clearance, strain, distance travelled per agent."""
        st = self.object.status()
        return {
            "t": self.t,
            "steps": self.step_index,
            "collisions": self.collisions,
            "agents_hit_obstacle": sorted(self.metrics.obstacle_collision_agents),
            "agent_pairs_in_contact": sorted([list(p) for p in self.metrics.agent_collision_pairs]),
            "min_clearance": self.min_clearance(),
            "object_loaded": bool(st.loaded),
            "object_broken": bool(st.broken),
            "object_broken_reason": st.reason,
            "max_strain": float(self.object.max_strain),
            "max_speed_spread": float(self.object.max_speed_spread),
            "max_support_offset": float(self.object.max_support_offset),
            "max_accel": float(self.object.max_accel),
            "object_min_clearance": float(self.object.min_clearance),
            "distance_per_agent": self.distance.tolist(),
        }

