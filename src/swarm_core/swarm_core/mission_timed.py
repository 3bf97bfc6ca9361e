"""Headless mission under timed plans, optionally over the network model (sim time).

The protocol of :mod:`swarm_core.mission` with two changes (docs/ARCHITECTURE.md "Timed plans
and the network model"):

* plans carry the time they take effect (:mod:`swarm_core.timed_plan`): the Phase 1 goals and
  the master designation take effect ``lead`` s after the decision, a Phase 2 plan moves the
  circle along a path that starts ``lead`` s after it; each agent evaluates its goal at its own
  time from the plans it holds;
* every message between robots goes through :class:`~swarm_core.network.links.HeadlessLinks`:
  goals, designation and the central's map points (class ``plan``) to every agent; regions
  (``region``) from the master to the others; scans (``scan``) to the central node (until it has
  planned) and to the master; ``/swarm/poses`` (``pose``, one message per step, stamped) to every agent,
  which brings the others' rows to its own time (:class:`~swarm_core.pose_view.PoseView`: by its own
  displacement in Phase 2, with the samples' velocity before);
  its own row is its odometry (robot-local, exact).

The world side is unchanged: the sim's phase follows the decisions one step later (the status
is the simulator's bookkeeping, not a robot link), the object is loaded when the designation is
decided, and arrival / break / collision / timeout end the mission as before. The central node
plans once it holds a scan of every agent (each placed with the pose of its stamp); the master
becomes active once it holds the designation and the map points and its effect time has come,
and plans every ``replan_every`` steps from there with every scan that reached it since its last
plan (each placed with the pose of its own stamp: an old scan is aged, not taken as new).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable

import numpy as np

from swarm_core.errors import NoFreeCircle
from swarm_core.mission_result import MissionResult
from swarm_core.network import sizes
from swarm_core.network.links import HeadlessLinks
from swarm_core.network.model import NetworkModel, plan_key
from swarm_core.network.spec import NetworkSpec
from swarm_core.params import Params
from swarm_core.pose_view import PoseView
from swarm_core.protocol import CentralAction, Phase1Schedule, Schedule, distance_to_target, first_term, phase_in_force
from swarm_core.reasons import blocked_reason, broken_reason, collision_reason, planning_failure_reason, timeout_reason
from swarm_core.roles import (AgentBrain, CentralPlanner, MasterPlanner, WorldModel, batch_commands,
                              batch_commands_views)
from swarm_core.timed_plan import Knots, MasterPath, PlanTiming, plan_timing
from swarm_core.vocabulary import CENTRAL, MissionPhase, Phase1Plan, RegionResult, agent_name, region_mode_code

MOCAP = "mocap"  # the pose source's link name


def split_scans(positions: np.ndarray, ranges: np.ndarray, beta: float, max_range: float) -> list[np.ndarray]:
    """Each agent's scan as world points ``(K_j, 2)`` (Eqs. 3-5 per agent; rows of ``scan_points``)."""
    from swarm_core.sensing import scan_points

    pts = scan_points(positions, ranges, beta, max_range)
    hit = np.isfinite(ranges) & (ranges < max_range)
    return np.split(pts, np.cumsum(hit.sum(axis=1))[:-1])


def timing_for(params: Params, network: NetworkModel | None) -> PlanTiming:
    """The plans' lead and knots for ``params`` and the network (:func:`swarm_core.timed_plan.plan_timing`)."""
    return timing_for_spec(params, network.spec if network is not None else None)


def timing_for_spec(params: Params, spec: NetworkSpec | None) -> PlanTiming:
    """:func:`timing_for` from the spec alone (what a ROS node knows: its ``network`` parameter)."""
    if spec is None or not spec.enabled:
        return plan_timing(params)
    plan, region = spec.link("plan"), spec.link("region")
    return plan_timing(params, plan_delay_bound(params, spec), region.loss,
                       plan.retransmit if plan.loss > 0 else 0.0)


def transmit_s(bandwidth: float, size_bytes: int) -> float:
    """Time (s) one copy of ``size_bytes`` occupies a link capped at ``bandwidth`` bit/s (0 = no cap: 0 s)."""
    return 8.0 * size_bytes / bandwidth if bandwidth > 0 else 0.0


def plan_delay_bound(params: Params, spec: NetworkSpec) -> float:
    """Longest delay (s) of a plan copy that is not lost: per class, ``delay + jitter`` plus, under a
    bandwidth cap, the copy's own transmission time (:class:`~swarm_core.network.model.NetworkModel`
    queues each copy behind what its link was offered before, so the time a message occupies the link
    is part of its delay, which the lead left out before: a region of K knots is 84 + 24 K bytes, so at
    100 kbit/s an 8-knot region takes 22 ms, at 10 kbit/s 0.22 s). Regions with the knots a message carries
    (:attr:`PlanTiming.knots`), goals and designation for ``params.n_agents``. A link offered more than its
    capacity queues without bound; no lead covers that (the sweep shows it as a failure)."""
    plan = spec.link("plan")
    one_shot = max(sizes.goals_bytes(params.n_agents), sizes.designation_bytes())
    return max(_region_bound(params, spec), plan.delay_bound + transmit_s(plan.bandwidth, one_shot))


def _region_bound(params: Params, spec: NetworkSpec) -> float:
    """A region copy's delay bound (s): ``delay + jitter`` of the region class plus its transmission time."""
    region = spec.link("region")
    knots = plan_timing(params, spec.delay_bound("plan", "region"), region.loss).knots
    return region.delay_bound + transmit_s(region.bandwidth, sizes.region_bytes(knots))


def confirm_bound_of(spec: NetworkSpec | None, params: Params | None = None) -> float:
    """The delay (s) after a plan's decision from which an agent's scan confirms that the plan reached it
    (:meth:`swarm_core.timed_plan.MasterPath.confirm`): the region class's delay bound, plus a region
    copy's transmission time under a bandwidth cap when ``params`` are given (:func:`plan_delay_bound`)."""
    if spec is None:
        return 0.0
    return spec.link("region").delay_bound if params is None else _region_bound(params, spec)


def pose_degraded(spec: NetworkSpec | None) -> bool:
    """True when agents see the others through delayed pose samples (:class:`~swarm_core.pose_view.PoseView`)
    instead of the step's exact poses: the pose class is degraded or an outage is set."""
    return spec is not None and spec.enabled and (spec.link("pose").degraded or bool(spec.outages))


class TimedAgent:
    """What one agent holds under timed plans and does with it (one home for the headless runner and
    the ROS agent node): the plans and samples that reached it, its goal at its own time, its view.

    ``receive`` takes one delivered message ``(kind, value)`` as :class:`~swarm_core.network.links.HeadlessLinks`
    hands it: ``("plan", ("goals", (effect t s, Phase1Plan)))``, ``("plan", ("master", (effect t s, term,
    master id)))``, ``("plan", ("map_points", (K, 2) m))``, ``("region", RegionResult with path)``,
    ``("pose", (stamp s, (N, 2) m))``. Scans are the master's (:class:`TimedMaster`).
    """

    def __init__(self, agent_id: int, params: Params, brain: AgentBrain | None = None) -> None:
        self.agent_id = int(agent_id)
        self.brain = brain if brain is not None else AgentBrain(agent_id, params)
        self.pending_goals: tuple[float, Phase1Plan] | None = None
        self.goals_applied = False
        self.designation: tuple[float, int, int] | None = None  # (effect time s, term, master id), if it names me
        self.map_points: np.ndarray | None = None
        self.pose_view = PoseView()

    def receive(self, kind: str, value: Any) -> None:
        """One delivered message (class docstring); duplicates and late old plans change nothing."""
        if kind == "plan":
            what, payload = value
            if what == "goals":
                self.pending_goals = self.pending_goals or payload
            elif what == "master" and self.agent_id == payload[2]:
                self.designation = payload
            elif what == "map_points":
                self.map_points = payload
        elif kind == "region":
            self.brain.hold_path(value.seq, value.path)
        elif kind == "pose":
            self.pose_view.hold(value[0], value[1])

    def advance(self, t: float) -> None:
        """At the agent's time ``t`` (s): the goals take effect once their time has come, then the goal
        follows the circle path (:meth:`AgentBrain.advance_to`)."""
        held = self.pending_goals
        if not self.goals_applied and held is not None and t >= held[0] - 1e-9:
            g = held[1]
            self.brain.set_goal(g.goals[self.agent_id], center=g.center)
            self.goals_applied = True
        self.brain.advance_to(t)

    def view(self, t: float, own: np.ndarray, transporting: bool, starts: np.ndarray) -> np.ndarray:
        """The ``(N, 2)`` positions (m) this agent commands Eq. 1 against at ``t``: the others' last
        samples brought to ``t`` (rigidly by its own displacement once it follows a Phase 2 path in
        TRANSPORTING, else by the samples' velocity), ``starts`` before any sample; its own row ``own``."""
        i = self.agent_id
        path = self.brain.path
        rigid = path is not None and path.newest_seq > 0 and transporting
        v = self.pose_view.at(t, (i, own) if rigid else None)
        out = np.array(starts, dtype=np.float64) if v is None else v
        out[i] = own
        return out

    def master_due(self, t: float) -> bool:
        """True once this agent holds its designation as master, its time has come and it holds the
        central node's map points: it takes up the role (:class:`TimedMaster`) at ``t``."""
        d = self.designation
        return d is not None and t >= d[0] - 1e-9 and self.map_points is not None


@dataclasses.dataclass
class MasterDecision:
    """What the master did at one step: ``action`` "arrived" | "hold" | "plan" | "none"; ``region`` the
    timed plan (with its path knots) when it planned."""

    action: str
    region: RegionResult | None = None


class TimedMaster:
    """The master's side of timed plans (one home for the headless runner and the ROS master role):
    the scans that reached it, who was heard from when, the announced path, the hold rule.

    ``first_region``: the Phase 1 circle (seq 1) planning starts from; ``origin`` its centre;
    ``map_points`` ``(K, 2)`` m the central node's obstacle points; ``first_step`` the step it took up the role.
    """

    def __init__(self, params: Params, first_region: RegionResult, bounds: np.ndarray | None, agent_id: int,
                 map_points: np.ndarray, timing: PlanTiming, confirm_bound: float, first_step: int) -> None:
        self.params = params
        self.agent_id = int(agent_id)
        self.planner = MasterPlanner(params, first_region, bounds=bounds, agent_id=agent_id)
        self.planner.fitter.add_points(map_points)
        self.path = MasterPath(first_region.center, timing.knots)
        self.lead = timing.lead
        self.period = params.replan_every * params.dt
        self.confirm_bound = float(confirm_bound)
        self.first_step = int(first_step)
        self.scans: dict[int, tuple[int, np.ndarray]] = {}  # agent -> (stamp step, world points) newest not yet used
        self.heard: dict[int, float] = {}  # agent -> stamp (s) of its newest scan held
        self.last_plan_dec: float | None = None

    @property
    def region(self) -> RegionResult:
        """The master's newest region (the Phase 1 circle before its first plan)."""
        return self.planner.region

    def receive_scan(self, agent: int, stamp_step: int, points: np.ndarray) -> None:
        """Agent ``agent``'s scan of step ``stamp_step`` as world points (placed with the pose of its stamp)."""
        if agent not in self.scans or stamp_step > self.scans[agent][0]:
            self.scans[agent] = (int(stamp_step), points)
        self.heard[agent] = max(self.heard.get(agent, -math.inf), stamp_step * self.params.dt)

    def heard_since(self, n: int, t: float) -> float:
        """The oldest of the other agents' newest scan stamps (s); ``t`` alone in the swarm."""
        return min((self.heard.get(j, -math.inf) for j in range(n) if j != self.agent_id), default=t)

    def confirm(self, n: int, t: float) -> list[tuple[int, Knots]]:
        """Plans newly confirmed at ``t`` (:meth:`MasterPath.confirm`): its own robot follows only these."""
        return self.path.confirm(self.heard_since(n, t), self.confirm_bound, t)

    def replan_due(self, t: float) -> bool:
        """Real time: a re-plan is due at ``t`` (s, node clock) once ``replan_period`` has passed since the
        last plan decision (at once for the first); lockstep uses the schedule's steps instead."""
        return self.last_plan_dec is None or t >= self.last_plan_dec + self.period - 1e-9

    def step(self, k: int, t: float, n: int, schedule: Schedule | None, arrived: bool,
             own_points: np.ndarray) -> MasterDecision:
        """Step ``k`` (t s) in TRANSPORTING: ``arrived`` (the arrival rule holds) ends planning; on a
        re-plan step the master holds while an agent is silent since its last plan, else (after a hold:
        from the last confirmed centre) fits the next circle from the scans it holds and its own
        ``own_points`` and announces its segment ``lead`` s ahead. ``schedule`` None (real time): the
        re-plan is due by the clock (:meth:`replan_due`)."""
        if arrived:
            return MasterDecision("arrived")
        due = self.replan_due(t) if schedule is None else schedule.is_replan_step(k, self.first_step)
        if not due:
            return MasterDecision("none")
        if not MasterPath.links_up(self.heard_since(n, t), self.last_plan_dec):
            self.path.holding = True  # an agent has not been heard from since the last plan: hold
            return MasterDecision("hold")
        if self.path.holding:  # links are back: plan again from the last confirmed centre
            self.planner.region = dataclasses.replace(self.planner.region, center=self.path.rewind())
            self.path.holding = False
        self.last_plan_dec = t
        pts = np.vstack([self.scans[j][1] for j in sorted(self.scans)] + [own_points])
        self.scans = {}
        new = self.planner.plan(pts)
        knots = self.path.add(new.seq, new.center, t, t + self.lead, self.period)
        return MasterDecision("plan", RegionResult(center=new.center, radius=new.radius, seq=new.seq, mode=new.mode,
                                                   path=knots))


def central_fused(scans: dict[int, list[np.ndarray]], n: int) -> np.ndarray | None:
    """The central node's Phase 1 input under timed plans: every scan (world points) that reached it,
    agent by agent in arrival order, once it holds at least one of each of the ``n`` agents; else None."""
    if len(scans) < n or any(not scans.get(j) for j in range(n)):
        return None
    return np.vstack([pts for j in range(n) for pts in scans[j]]) if n else np.zeros((0, 2))


def run_timed(mission: Any, network: NetworkModel | None, progress: Any = None,
              on_step: Callable[[int, MissionPhase], None] | None = None) -> MissionResult:
    """Fly ``mission`` (a :class:`~swarm_core.mission.HeadlessMission`) under timed plans; returns its MissionResult."""
    wall0 = time.perf_counter()
    s, p = mission.scenario, mission.params
    n = s.n_agents
    names = [agent_name(i) for i in range(n)]
    world = WorldModel(s, mission.seed)
    central = CentralPlanner(s, mission.seed)
    agents = [TimedAgent(i, p) for i in range(n)]
    brains = [a.brain for a in agents]
    links = HeadlessLinks(network)
    spec = network.spec if network is not None else None
    schedule, phase1 = Schedule.of(p), Phase1Schedule.of(p)
    timing = timing_for(p, network)
    pose_net = pose_degraded(spec)
    central_scans: dict[int, list[np.ndarray]] = {}
    master: TimedMaster | None = None
    master_id = -1
    # world-side state (the sim's status), as in the step-timed runner
    phase, failure = MissionPhase.PLANNING, ""
    plan: Phase1Plan | None = None
    region: RegionResult | None = None
    world_pending: list[tuple[str, Any]] = []
    goals_seq = load_seq = master_term = 0
    load_center: np.ndarray | None = None
    arrival_decided = False
    t_formed = t_arrived = None
    transport_start_step = -1
    regions_log: list[tuple[int, float, float, int, int]] = []
    mode_counts: dict[str, int] = {}
    max_steps = int(math.ceil(p.max_time / p.dt))
    rec_t, rec_pos, rec_goal, rec_phase, rec_region = [], [], [], [], []
    nan_goals = np.full((n, 2), np.nan)
    k = 0
    while True:
        t = k * p.dt
        for kind, value in world_pending:
            if kind == "goals":
                goals_seq = 1
            elif kind == "load":
                load_center, load_seq = value, 1
            elif kind == "master":
                master_term = value
            elif kind == "arrived":
                arrival_decided = True
        world_pending = []
        new_phase = phase_in_force(phase, goals_seq, load_seq, master_term, arrival_decided)
        if new_phase == MissionPhase.TRANSPORTING and phase != MissionPhase.TRANSPORTING:
            transport_start_step = k
            assert load_center is not None  # the load is decided before the designation
            world.load_object(load_center)
        phase = new_phase
        world.phase = phase
        if phase.ended:
            break
        if k >= max_steps:
            phase, failure = MissionPhase.FAILED, timeout_reason(p.max_time)
            break
        # 1. deliveries that reached each receiver by t
        for i in range(n):
            for kind, value in links.take(names[i], t):
                if kind == "scan":
                    if master is not None and i == master_id:
                        _, j, stamp, pts = value
                        master.receive_scan(j, stamp, pts)
                else:
                    agents[i].receive(kind, value)
        for kind, value in links.take(CENTRAL, t):
            if kind == "scan":
                central_scans.setdefault(value[1], []).append(value[2])
        for a in agents:
            a.advance(t)
        if any(a.goals_applied for a in agents) and plan is not None:
            world.goals = np.array([b.goal if b.goal is not None else plan.goals[b.agent_id] for b in brains])
        # the master agent takes up its role once the designation is in force and it holds the map points
        if master is None and plan is not None:
            for a in agents:
                if a.master_due(t):
                    assert a.map_points is not None and a.designation is not None
                    master_id = a.designation[2]
                    master = TimedMaster(p, central.first_region(), s.bounds, master_id, a.map_points, timing,
                                         confirm_bound_of(spec, p), k)
                    break
        # 2. sense at p(t_k); scans and poses go out over the links
        ranges, points = world.sense()
        positions = world.positions
        per_agent = split_scans(positions, ranges, p.beta, p.sensor_range)
        for j in range(n):
            if phase1.plan_step is None:
                links.send("scan", names[j], [CENTRAL], k, t, ("scan", j, per_agent[j]), sizes.scan_bytes(p.m))
            if master is not None and j != master_id:
                links.send("scan", names[j], [agent_name(master_id)], k, t, ("scan", j, k, per_agent[j]),
                           sizes.scan_bytes(p.m))
        links.send("pose", MOCAP, names, k, t, (t, positions.copy()), sizes.pose_bytes(n))
        # 3. Eq. 1 commands: each agent with its own view of the others (own row: odometry, exact)
        if pose_net:
            transporting = phase == MissionPhase.TRANSPORTING
            views = np.stack([a.view(t, positions[a.agent_id], transporting, s.starts) for a in agents]) \
                if n else np.empty((0, 0, 2))
            v = batch_commands_views(brains, views)
        else:
            v = batch_commands(brains, positions)
        # 4. decisions: central (Phase 1), then the master
        action = phase1.action(k)
        fused = central_fused(central_scans, n) if action is CentralAction.PLAN else None
        if fused is not None:
            try:
                plan = central.plan(positions, fused)
            except NoFreeCircle as exc:
                phase, failure = MissionPhase.FAILED, planning_failure_reason(exc)
                break
            phase1.planned(k)
            central_scans.clear()
            links.send("plan", CENTRAL, names, plan_key("goals", 1), t, ("goals", (t + timing.oneshot_lead, plan)),
                       sizes.goals_bytes(n))
            links.send("plan", CENTRAL, names, plan_key("map_points", 1), t, ("map_points", central.fitter.points.copy()),
                       sizes.map_points_bytes(len(central.fitter.points)))
            world_pending.append(("goals", 1))
            region = central.first_region()
            regions_log.append((1, plan.center[0], plan.center[1], region_mode_code("initial"), k))
        elif action is CentralAction.AWAIT_FORMATION and plan is not None:
            if central.formation_converged(positions):
                t_formed = world.t
                phase1.loaded(k)
                world_pending.append(("load", plan.center.copy()))
        elif action is CentralAction.DESIGNATE:
            term = first_term(central.choose_master(), k)
            phase1.designated(k)
            links.send("plan", CENTRAL, names, plan_key("master", term.number), t,
                       ("master", (t + timing.oneshot_lead, term.number, term.master_id)), sizes.designation_bytes())
            world_pending.append(("master", term.number))
        if master is not None:
            for seq, knots in master.confirm(n, t):
                brains[master_id].hold_path(seq, knots)  # its own robot follows confirmed plans only
        if master is not None and phase == MissionPhase.TRANSPORTING:
            st = world.object_status()
            arrived = schedule.arrived(master.region.mode, distance_to_target(s.target, st.center, None, positions))
            decision = master.step(k, t, n, schedule, arrived, per_agent[master_id])
            if decision.action == "arrived":
                t_arrived = world.t
                world_pending.append(("arrived", True))
            elif decision.region is not None:
                timed = decision.region
                mode_counts[timed.mode] = mode_counts.get(timed.mode, 0) + 1
                regions_log.append((timed.seq, timed.center[0], timed.center[1], region_mode_code(timed.mode), k))
                if schedule.region_blocked(timed.mode):
                    phase, failure = MissionPhase.FAILED, blocked_reason(timed.seq)
                    break
                region = timed
                others = [names[j] for j in range(n) if j != master_id]
                links.send("region", names[master_id], others, timed.seq, t, timed, sizes.region_bytes(len(timed.path)))
        if k % mission.record_every == 0:
            rec_t.append(world.t)
            rec_pos.append(positions.copy())
            rec_goal.append(world.goals.copy() if world.goals is not None else nan_goals)
            rec_phase.append(int(phase))
            rec_region.append(region.seq if region is not None else 0)
        # 5. integrate to t_{k+1}
        world.step(v)
        k += 1
        st = world.object_status()
        if st.broken:
            phase, failure = MissionPhase.FAILED, broken_reason(st.reason)
        elif world.collisions:
            m = world.metrics
            phase, failure = MissionPhase.FAILED, collision_reason(m.obstacle_collision_agents,
                                                                   m.agent_collision_pairs, world.t)
        if progress is not None and (k % 20 == 0 or phase == MissionPhase.FAILED):
            dist = distance_to_target(s.target, st.center if st.loaded else None,
                                      plan.center if plan is not None else None, positions)
            progress.update(world.t, phase.label, dist, schedule.eta_s(phase, dist))
        if on_step is not None:
            on_step(k, phase)
        if phase == MissionPhase.FAILED:
            break
    rec_t.append(world.t)
    rec_pos.append(world.positions.copy())
    rec_goal.append(world.goals.copy() if world.goals is not None else nan_goals)
    rec_phase.append(int(phase))
    rec_region.append(region.seq if region is not None else 0)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress.close()
    trajectories = mission._trajectories(rec_t, rec_pos, rec_goal, rec_phase, rec_region, regions_log)
    summary = mission._summary(world, phase, failure, plan, master_id, t_formed, transport_start_step, t_arrived,
                               mode_counts, wall, trajectories)
    summary["plan_timing"] = "timed"
    summary["plan_lead_s"] = timing.lead
    summary["plan_knots"] = timing.knots
    summary["network"] = {"spec": network.spec.to_dict() if network is not None else None,
                          "counts": links.counts()}
    return MissionResult(summary=summary, trajectories=trajectories)

