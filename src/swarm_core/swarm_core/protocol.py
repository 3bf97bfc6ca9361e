"""The mission protocol as pure decisions: who decides at step k, what, and when (ROS-free).

The headless runner (:class:`swarm_core.mission.HeadlessMission`), the central node, the agent's
master role and the world sim all take their decision steps from here; none re-derives them
(docs/ARCHITECTURE.md "Decision steps"). Lockstep timing: step k has sim time ``t_k = k dt``; a
plan decided from the data of step k is in force from step k + 1.

Phase 1 schedule (the central controller, :class:`Phase1Schedule`)::

    k = 0      PLAN       fuse the N scans, fit, pack, assign (Eqs. 7-12)   -> FORMING from 1
    k = k_c    LOAD       first k >= 1 with the formation converged         -> LOADING from k_c + 1
    k = k_d    DESIGNATE  first k > k_c with (k - k_c) dt >= load_duration  -> TRANSPORTING from k_d + 1
                          (1e-9 s slack, :data:`LOAD_SLACK_S`), master term 1

Phase 2 (the master, :class:`Schedule`): from ``k_1 = k_d + 1`` the master plans at every step with
``(k - k_1) % replan_every == 0`` (:meth:`Schedule.is_replan_step`), except once the arrival rule
holds (:meth:`Schedule.arrived`: the region in force has mode ``arrived`` and the object's centre is
within ``arrival_tol`` of T); then the mission is ARRIVED from k + 1. A region of mode ``blocked``
fails it (:meth:`Schedule.region_blocked`).

Planner in charge at step k (:func:`planner_in_charge`): the central controller until a master
designation (term >= 1) is in force at k, then the master of the term in force. It is the one
that acks step k.

Master terms (:class:`Term`): term 1 is the central controller's seeded choice at k_d; a later term
names a successor (:func:`successor`, :func:`expected_master`) when the master falls silent.

Lockstep liveness (issue 11 parts 2-3, in sim time, so that the headless runner and the ROS
lockstep decide at the same step): the planner in charge acks every step it is in charge of (its
``/swarm/step_ack``), every agent "acks" every step with its ``cmd_vel``. At the data of step k a
party whose last ack was for step j has missed ``k - 1 - j`` steps (:func:`missed_steps`); it is
silent once ``(k - 1 - j) dt >= timeout`` (:func:`silent`, with ``master_timeout`` /
``agent_timeout`` s of sim time, :data:`LIVENESS_SLACK_S` slack). A new term counts as heard at the
step it was decided. Then:

* master silent at step k: the successor (:func:`expected_master`, skipping the agents known to be
  lost) claims term + 1 decided at k, in force from k + 1, and plans at k + 1 from the region in
  force and the replicated map (docs/ARCHITECTURE.md "Failover");
* a party that holds a lower term than one it sees steps down (:func:`steps_down`); agents follow
  only the highest valid term (:func:`claim_valid`), and take a plan only under the term in force
  (:func:`plan_term_verdict`);
* agent silent at step k: it is lost (:func:`lost_agents`), and the agent-loss policy
  (:func:`agent_loss_decision`) says what the swarm does: before the object is loaded, re-plan
  Phase 1 for the remaining agents while at least :data:`MIN_AGENTS` remain (the central controller
  plans again from the data of step k: the scans of the agents that act, the poses of those not lost;
  a lost agent's goal is where it stands; the plan is in force from k + 1 under the next goals seq,
  the swarm is FORMING again from k, :func:`phase_after_replan`, and the Phase 1 schedule restarts
  at k; a load decided before no longer counts, :func:`load_counts`); once it is loaded, go on
  only if the object's centre of mass lies inside the convex hull of the remaining supports by at
  least ``support_margin`` (:func:`support_margin_of`), else stop safely (every agent holds still and
  the mission fails with the reason).

Real-time liveness (issue 11, ``--rate R > 0``): there is no barrier and no per-step ack, so every
agent judges the master from what it holds, on its own clock (the sim time of the pose sample it
acts on). The master of the term in force is *heard* at the stamp of its designation and at the
stamp of every Phase 2 plan of its term (:func:`master_heard_s`); it is silent once ``now - heard``
reaches the real-time timeout (:func:`master_timeout`, the same comparison as the lockstep
:func:`silent`, :func:`timed_out`). The timeout must exceed the longest regular gap between two of
those stamps (``replan_period``; ``2 plan_latency`` from a designation to its master's first plan)
plus the stalls of a loaded machine: :func:`swarm_core.realtime_margins.realtime_margins` gives it
(3.0 s at rate 1). The successor is the same (:func:`expected_master`), it claims term + 1 stamped
with its own clock, and the claim is accepted by the others' admission only when they, too, have
not heard the master for half the timeout (``swarm_core.admission``).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Iterable, Mapping

import numpy as np

from swarm_core.errors import ConfigError
from swarm_core.params import Params
from swarm_core.vocabulary import CENTRAL, MissionPhase, agent_name

__all__ = ["LOAD_SLACK_S", "Schedule", "CentralAction", "Phase1Schedule", "load_held", "designation_due",
           "phase_in_force", "phase_after_replan", "load_counts", "Planner", "planner_in_charge", "distance_to_target", "Term", "first_term",
           "successor", "master_timeout", "agent_timeout", "LIVENESS_SLACK_S", "MIN_AGENTS", "expected_master",
           "claim_valid", "plan_term_verdict", "steps_down", "missed_steps", "silent", "lost_agents",
           "LossAction", "LossDecision", "support_margin_of", "agent_loss_decision", "live_master_choice",
           "timed_out", "master_heard_s"]

#: Slack (s) of the load-hold comparison, so that ``(k - k_c) dt`` equal to ``load_duration`` up to
#: float round-off counts as held.
LOAD_SLACK_S = 1e-9
#: Slack (s) of the liveness comparisons, so that ``6 * 0.05`` counts as 0.3 s of silence.
LIVENESS_SLACK_S = 1e-9
#: Fewest agents that can carry on (Phase 1 re-plans for the remaining ones while at least this many remain).
MIN_AGENTS = 3


# ------------------------------------------------------------------------------ Phase 1 timing
def load_held(elapsed_s: float, load_duration: float) -> bool:
    """True once the formation has held still for ``load_duration`` s: ``elapsed_s >= load_duration - 1e-9``."""
    return elapsed_s >= load_duration - LOAD_SLACK_S


def designation_due(step: int, load_step: int, dt: float, load_duration: float) -> bool:
    """Lockstep: the master is designated at step ``k`` when ``k > k_c`` and ``(k - k_c) dt >= load_duration``.

    ``load_step`` is k_c (the step whose data showed the formation converged); ``dt`` s.
    """
    return step > load_step and load_held((step - load_step) * dt, load_duration)


class CentralAction(enum.Enum):
    """What the central controller does with the data of one step (:meth:`Phase1Schedule.action`)."""

    PLAN = "plan"  # step 0: fuse all N scans, plan Phase 1 (goals + region seq 1)
    AWAIT_FORMATION = "await formation"  # load (seq 1) in this step if the formation has converged
    HOLD = "hold"  # loading: the formation holds still, nothing to decide
    DESIGNATE = "designate"  # designate the master (term 1) in this step
    DONE = "done"  # designated: the central controller decides nothing more


@dataclasses.dataclass
class Phase1Schedule:
    """The central controller's decision steps and what it has decided so far (see module docstring).

    The caller asks :meth:`action` for step k, carries the action out, and records it with
    :meth:`planned`, :meth:`loaded` or :meth:`designated`. ``dt`` and ``load_duration`` in s.
    Real-time mode passes the sim time of the data (ns) instead of counting steps.
    """

    dt: float
    load_duration: float
    plan_step: int | None = None  # k_0 (0 in lockstep)
    load_step: int | None = None  # k_c
    load_time_ns: int | None = None  # t of the load decision, ns (real-time hold)
    designation_step: int | None = None  # k_d

    @classmethod
    def of(cls, params: Params) -> "Phase1Schedule":
        return cls(dt=float(params.dt), load_duration=float(params.load_duration))

    def action(self, step: int, now_ns: int | None = None) -> CentralAction:
        """The action for the data of step ``step``; with ``now_ns`` (real time) the load hold is measured
        as ``now_ns - load_time_ns`` of sim time instead of ``(step - k_c) dt``."""
        if self.plan_step is None:
            return CentralAction.PLAN
        if self.load_step is None:
            return CentralAction.AWAIT_FORMATION
        if self.designation_step is None:
            if now_ns is None:
                due = designation_due(step, self.load_step, self.dt, self.load_duration)
            else:
                assert self.load_time_ns is not None, "real-time loaded() records the load time"
                due = load_held((int(now_ns) - int(self.load_time_ns)) * 1e-9, self.load_duration)
            return CentralAction.DESIGNATE if due else CentralAction.HOLD
        return CentralAction.DONE

    def planned(self, step: int) -> None:
        """The Phase 1 plan was decided from step ``step``'s data (goals and region seq 1)."""
        self.plan_step = int(step)

    def loaded(self, step: int, time_ns: int | None = None) -> None:
        """The load was decided at step ``step`` (k_c), sim time ``time_ns`` (default ``step dt``)."""
        self.load_step = int(step)
        self.load_time_ns = int(round(step * self.dt * 1e9)) if time_ns is None else int(time_ns)

    def designated(self, step: int) -> None:
        """The master (term 1) was designated at step ``step`` (k_d)."""
        self.designation_step = int(step)

    @property
    def first_master_step(self) -> int | None:
        """``k_d + 1``: the first step the master is in charge (None before the designation)."""
        return None if self.designation_step is None else self.designation_step + 1


# ------------------------------------------------------------------------------ the schedule
@dataclasses.dataclass(frozen=True)
class Schedule:
    """The protocol's numbers from :class:`~swarm_core.params.Params` and the rules that use them.

    ``dt``, ``load_duration``, ``replan_period`` s; ``replan_every`` steps; ``arrival_tol`` m;
    ``v_max`` m/s; ``phase2_step`` m (longest move of the circle centre per plan).
    """

    dt: float
    load_duration: float
    replan_every: int
    replan_period: float
    arrival_tol: float
    v_max: float
    phase2_step: float

    @classmethod
    def of(cls, params: Params) -> "Schedule":
        p = params
        return cls(dt=float(p.dt), load_duration=float(p.load_duration), replan_every=int(p.replan_every),
                   replan_period=float(p.replan_period), arrival_tol=float(p.arrival_tol), v_max=float(p.v_max),
                   phase2_step=float(p.phase2_step))

    def is_replan_step(self, step: int, first_step: int) -> bool:
        """Lockstep: the master plans at ``first_step, first_step + replan_every, ...`` (first_step = k_d + 1)."""
        return step >= first_step and (step - first_step) % self.replan_every == 0

    def next_plan_step(self, step: int, delay_steps: int = 0) -> int:
        """The step of the next Phase 2 decision after one decided at ``step`` whose coordination delays it
        by ``delay_steps`` (in force at ``step + 1 + delay_steps``): ``step + max(replan_every, 1 + delay_steps)``.

        With no delay this is :meth:`is_replan_step`'s cadence; a decision is never started before
        the previous one is in force (stop-and-wait), so slow coordination stretches the cadence.
        """
        return int(step) + max(self.replan_every, 1 + int(delay_steps))

    def replan_due(self, now_ns: int, last_plan_ns: int | None) -> bool:
        """Real time: plan when ``replan_period`` s of node time have passed since the last plan (or none yet)."""
        return last_plan_ns is None or now_ns - last_plan_ns >= int(self.replan_period * 1e9)

    def replan_slot_ns(self, now_ns: int, first_plan_ns: int | None) -> int:
        """Real time: the stamp (ns) a plan made at node time ``now_ns`` carries: the newest point at or before
        ``now_ns`` of the term's re-plan grid ``first_plan_ns + j replan_period`` (``now_ns`` itself for the
        term's first plan, ``first_plan_ns`` None). A master that runs late then still stamps its plans on the
        grid (36.50 s, not 36.55 s), so every agent switches them in at ``stamp + plan_latency`` on the
        period the command trajectories extrapolate (:func:`swarm_core.command_trajectory.extrapolate_regions`).
        A plan is due when this is newer than the last plan's stamp (:meth:`replan_due` on the grid)."""
        if first_plan_ns is None:
            return int(now_ns)
        period = int(round(self.replan_period * 1e9))
        return int(first_plan_ns) + max(0, (int(now_ns) - int(first_plan_ns)) // period) * period

    def arrived(self, region_mode: str | None, distance_to_target: float) -> bool:
        """Arrival rule at step k: the region in force has mode ``arrived`` and the object's centre is
        within ``arrival_tol`` (m) of T (``distance_to_target``, :func:`distance_to_target`)."""
        return region_mode == "arrived" and distance_to_target <= self.arrival_tol

    @staticmethod
    def region_blocked(region_mode: str | None) -> bool:
        """A region of mode ``blocked`` (no free circle ahead, Assumption 2 failed) fails the mission in
        the step it is decided (headless) or named in an ack (ROS)."""
        return region_mode == "blocked"

    def master_plans(self, step: int, first_step: int, region_mode: str | None, distance: float) -> bool:
        """Lockstep: the master fits a new region at step k (on the schedule and not arrived)."""
        return not self.arrived(region_mode, distance) and self.is_replan_step(step, first_step)

    @property
    def transport_speed(self) -> float:
        """Speed of the object in Phase 2, m/s: ``min(v_max, phase2_step / replan_period)``."""
        return min(self.v_max, self.phase2_step / self.replan_period)

    def eta_s(self, phase: MissionPhase, distance: float) -> float | None:
        """Estimated time to arrival (s): ``distance / transport_speed`` while TRANSPORTING, 0 once
        ARRIVED, None in the other phases (no estimate)."""
        if phase == MissionPhase.TRANSPORTING:
            return distance / self.transport_speed
        if phase == MissionPhase.ARRIVED:
            return 0.0
        return None


def distance_to_target(target: np.ndarray, object_center: np.ndarray | None, plan_center: np.ndarray | None,
                       positions: np.ndarray) -> float:
    """Distance (m) to T of the object's centre once loaded, else of the Phase 1 circle, else of the swarm's mean.

    ``object_center`` None while the object is not loaded; ``plan_center`` None before the Phase 1
    plan; ``positions`` ``(N, 2)``. This is ``MissionStatus.distance_to_target``.
    """
    if object_center is not None:
        c = object_center
    elif plan_center is not None:
        c = plan_center
    else:
        c = np.asarray(positions).mean(axis=0)
    return float(np.hypot(*(c - target)))


def phase_in_force(phase: MissionPhase, goals_seq: int, load_seq: int, master_term: int,
                   arrived: bool = False) -> MissionPhase:
    """The phase at step k from the phase at k - 1 and the plans in force at k.

    PLANNING -> FORMING once goals are in force, -> LOADING once a load is, -> TRANSPORTING once a
    master term is (the object is placed in that step), -> ARRIVED once the arrival was decided at
    k - 1. ARRIVED and FAILED are final.
    """
    if phase.ended:
        return phase
    if phase == MissionPhase.PLANNING and goals_seq:
        phase = MissionPhase.FORMING
    if phase == MissionPhase.FORMING and load_seq:
        phase = MissionPhase.LOADING
    if phase == MissionPhase.LOADING and master_term:
        phase = MissionPhase.TRANSPORTING
    if arrived:
        phase = MissionPhase.ARRIVED
    return phase


def phase_after_replan(phase: MissionPhase) -> MissionPhase:
    """The phase at step k when the agent-loss policy re-plans Phase 1 at k (:attr:`LossAction.REPLAN`).

    The remaining agents form anew on the new goals from step k on: a load decided under the old
    plan no longer holds (LOADING -> FORMING) and the next load must come from the new schedule
    (:meth:`Phase1Schedule.planned` at k); PLANNING and FORMING stay. The headless runner and the
    world sim both call this; a load decided before the re-plan does not count again
    (:func:`load_counts`).
    """
    return MissionPhase.FORMING if phase == MissionPhase.LOADING else phase


def load_counts(load_seq: int, replan_load_seq: int) -> int:
    """The load seq that counts for :func:`phase_in_force` after a Phase 1 re-plan: ``load_seq`` once it is
    above ``replan_load_seq`` (the load seq in force when the last re-plan was decided, 0 without one), else 0."""
    return int(load_seq) if int(load_seq) > int(replan_load_seq) else 0


# ------------------------------------------------------------------------------ who is in charge
@dataclasses.dataclass(frozen=True)
class Planner:
    """The planner in charge of a step: the central controller (``term`` 0, ``agent_id`` -1) or the master."""

    term: int
    agent_id: int

    @property
    def is_central(self) -> bool:
        return self.term < 1

    @property
    def name(self) -> str:
        """``"central"`` or ``"robot_<i>"``: the ``swarm_msgs/StepAck.node`` of its acks."""
        return CENTRAL if self.is_central else agent_name(self.agent_id)


def planner_in_charge(master_term: int, master_id: int) -> Planner:
    """The planner in charge at step k: the master ``master_id`` once a designation (``master_term >= 1``)
    is in force at k, else the central controller (also while the master's id is unknown, < 0)."""
    if master_term >= 1 and master_id >= 0:
        return Planner(term=int(master_term), agent_id=int(master_id))
    return Planner(term=0, agent_id=-1)


# ------------------------------------------------------------------------------ master terms
@dataclasses.dataclass(frozen=True)
class Term:
    """One master designation (``swarm_msgs/MasterDesignation``): term ``number`` >= 1 names ``master_id``.

    Decided from the data of step ``decided_step``; in force (the master in charge) from
    ``first_step = decided_step + 1``. Higher numbers supersede lower ones.
    """

    number: int
    master_id: int
    decided_step: int
    reason: str = "initial random choice"

    def __post_init__(self) -> None:
        if self.number < 1:
            raise ConfigError("term", f"must be >= 1, got {self.number}", "number master terms from 1")
        if self.master_id < 0:
            raise ConfigError("term.master_id", f"must be an agent id >= 0, got {self.master_id}",
                              "name a 0-based agent id")

    @property
    def first_step(self) -> int:
        return self.decided_step + 1

    @property
    def planner(self) -> Planner:
        return Planner(term=self.number, agent_id=self.master_id)


def first_term(master_id: int, step: int) -> Term:
    """Term 1: the central controller's seeded choice ``master_id`` at step ``step`` (k_d)."""
    return Term(number=1, master_id=int(master_id), decided_step=int(step))


def successor(term: Term, n_agents: int, alive: Iterable[int], step: int) -> Term | None:
    """The successor of ``term`` decided at step ``step``: term ``number + 1`` naming the first agent after
    the current master in cyclic id order (``master_id + 1, ..., N - 1, 0, ...``) that is in ``alive``.

    Every party that knows the term and the set of live agents computes the same successor, so no
    election is needed. None when no other agent is alive.
    """
    if n_agents < 1:
        raise ConfigError("n_agents", f"must be >= 1, got {n_agents}", "pass the swarm size N")
    live = {int(a) for a in alive}
    for offset in range(1, n_agents):
        candidate = (term.master_id + offset) % n_agents
        if candidate in live:
            return Term(number=term.number + 1, master_id=candidate, decided_step=int(step),
                        reason=f"failover: {agent_name(term.master_id)} (term {term.number}) timed out")
    return None


def _check_timeout(timeout_s: float, field: str) -> None:
    if not (timeout_s > 0 and np.isfinite(timeout_s)):
        raise ConfigError(field, f"must be a positive number of seconds, got {timeout_s}", f"pass {field}:=2.0")


def timed_out(silence_s: float, timeout_s: float, field: str = "master_timeout") -> bool:
    """The one liveness comparison: a party silent for ``silence_s`` s is silent once that is
    ``>= timeout_s`` (> 0, s; :data:`LIVENESS_SLACK_S` slack). Lockstep (:func:`silent`) and real time
    (:func:`master_timeout`) differ only in how they measure the silence."""
    _check_timeout(timeout_s, field)
    return float(silence_s) >= timeout_s - LIVENESS_SLACK_S


def master_timeout(last_heard_s: float, now_s: float, timeout_s: float) -> bool:
    """True when the master has been silent (no ack or region) for at least ``timeout_s`` s.

    ``last_heard_s`` and ``now_s`` on one clock (s); ``timeout_s`` > 0 (``master_timeout``). Real time:
    ``last_heard_s`` is :func:`master_heard_s`, ``now_s`` the stamp of the pose sample the agent acts on.
    """
    return timed_out(now_s - last_heard_s, timeout_s, "master_timeout")


def master_heard_s(designated_s: float, plan_stamps_s: Iterable[float] = ()) -> float:
    """Real time: when the master of the term in force was last heard (s, sim clock): the newest of the
    stamp of its designation ``designated_s`` and the stamps of the Phase 2 plans of its term it sent."""
    return max([float(designated_s), *(float(t) for t in plan_stamps_s)])


def agent_timeout(last_heard_s: Mapping[int, float], now_s: float, timeout_s: float) -> list[int]:
    """The ids (ascending) of the agents silent for at least ``timeout_s`` s (``agent_timeout``), from
    ``last_heard_s`` = {agent id: time it was last heard, s}; the complement is the live set for
    :func:`successor`."""
    _check_timeout(timeout_s, "agent_timeout")
    return sorted(int(i) for i, t in last_heard_s.items() if now_s - t >= timeout_s - LIVENESS_SLACK_S)


# ------------------------------------------------------------------------------ succession and split brain
def expected_master(held: Term, number: int, n_agents: int, lost: Iterable[int] = ()) -> int | None:
    """Who may hold term ``number`` (> ``held.number``) for a party holding ``held``: apply
    :func:`successor` over the agents not in ``lost`` once per term (a party that missed a term
    computes the same chain). None when nobody is left or ``number`` is not above the held term.

    This is the one succession rule: :mod:`swarm_core.admission` checks claims with it, and the
    headless runner and the agents pick the successor with it.
    """
    gone = {int(a) for a in lost}
    live = [a for a in range(int(n_agents)) if a not in gone]
    if number <= held.number:
        return None
    term = held
    for _ in range(int(number) - held.number):
        nxt = successor(term, n_agents, live, held.decided_step)
        if nxt is None:
            return None
        term = nxt
    return term.master_id


def claim_valid(held: Term | None, number: int, master_id: int, n_agents: int, lost: Iterable[int] = ()) -> bool:
    """True when a claim of term ``number`` naming ``master_id`` may supersede ``held``: with nothing held only
    term 1 (any agent id, the central node's seeded choice); else a higher term naming exactly the agent
    :func:`expected_master` gives. A claim that fails this is ignored by every agent (no split brain)."""
    if not 0 <= int(master_id) < int(n_agents):
        return False
    if held is None:
        return int(number) == 1
    return int(number) > held.number and expected_master(held, number, n_agents, lost) == int(master_id)


def plan_term_verdict(plan_term: int, held_term: int) -> str:
    """A Phase 2 plan made under ``plan_term`` by a party that holds ``held_term``: ``"accept"`` when equal,
    ``"stale"`` when lower (an old master that has not stepped down yet: ignored), ``"ahead"`` when
    higher (the designation it comes under has not been taken yet: take the designation first)."""
    if plan_term == held_term:
        return "accept"
    return "stale" if plan_term < held_term else "ahead"


def steps_down(own_term: int, highest_seen: int) -> bool:
    """A master of ``own_term`` that sees a higher term (``highest_seen``) stops planning and acking at once."""
    return int(highest_seen) > int(own_term)


def missed_steps(last_ack_step: int, step: int) -> int:
    """Steps not acked before step ``step``: ``max(0, step - 1 - last_ack_step)`` (the ack of ``step`` is not due yet)."""
    return max(0, int(step) - 1 - int(last_ack_step))


def silent(last_ack_step: int, step: int, dt: float, timeout_s: float, field: str = "master_timeout") -> bool:
    """Lockstep liveness at the data of step ``step``: the party last acked step ``last_ack_step`` and has
    missed :func:`missed_steps` steps of ``dt`` s; silent once that is ``>= timeout_s`` (sim s)."""
    return timed_out(missed_steps(last_ack_step, step) * float(dt), timeout_s, field)


def lost_agents(last_ack_steps: Mapping[int, int], step: int, dt: float, timeout_s: float) -> list[int]:
    """The agents (ascending ids) :func:`silent` for ``agent_timeout`` at step ``step``, from
    ``last_ack_steps`` = {agent id: last step it commanded}."""
    return sorted(int(i) for i, j in last_ack_steps.items() if silent(j, step, dt, timeout_s, "agent_timeout"))


def live_master_choice(draw: int, n_agents: int, lost: Iterable[int] = ()) -> int:
    """Term 1's master from the central node's seeded ``draw`` in 0..N-1: the draw itself when that agent
    is not lost, else the next live agent in cyclic id order (so a Phase 1 loss never names a dead master;
    with nobody lost this is the draw, the fault-free choice)."""
    gone = {int(a) for a in lost}
    for offset in range(int(n_agents)):
        candidate = (int(draw) + offset) % int(n_agents)
        if candidate not in gone:
            return candidate
    raise ConfigError("n_agents", "no live agent to designate", "the swarm has lost every agent")


# ------------------------------------------------------------------------------ agent-loss policy
class LossAction(enum.Enum):
    """What the swarm does when agents are declared lost (:func:`agent_loss_decision`)."""

    REPLAN = "replan"  # before loading: Phase 1 plans again for the remaining agents
    CONTINUE = "continue"  # loaded, the remaining supports hold the object: Phase 2 goes on
    SAFE_STOP = "safe stop"  # every agent holds still, the mission is FAILED with the reason


@dataclasses.dataclass(frozen=True)
class LossDecision:
    action: LossAction
    reason: str  # one line; the failure reason for SAFE_STOP


def support_margin_of(center: np.ndarray, supports: np.ndarray) -> float:
    """How far (m) the point ``center`` lies inside the convex hull of ``supports`` ``(M, 2)`` m: the distance
    to the nearest hull edge, negative outside; ``-inf`` with fewer than 3 supports or collinear ones."""
    pts = np.asarray(supports, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(center, dtype=np.float64).reshape(2)
    if pts.shape[0] < 3:
        return -math.inf
    try:
        from scipy.spatial import ConvexHull, QhullError

        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        return -math.inf
    # each facet: n . x + b <= 0 inside, n unit
    eq = hull.equations
    return float(-np.max(eq[:, :2] @ c + eq[:, 2]))


def agent_loss_decision(lost: Iterable[int], t_s: float, remaining: Iterable[int], loaded: bool,
                        center: np.ndarray | None = None, supports: np.ndarray | None = None,
                        margin: float = 0.05) -> LossDecision:
    """The agent-loss policy (module docstring) for the agents ``lost`` declared lost at sim time ``t_s``.

    ``remaining``: the live agent ids after the loss; ``loaded``: the object rests on the swarm;
    ``center`` (2,) m: the object's centre of mass (its footprint's centre); ``supports`` ``(M, 2)`` m:
    the positions of the remaining agents under it; ``margin`` m (``support_margin``).

    Rule: not loaded -> REPLAN while ``len(remaining) >= MIN_AGENTS`` else SAFE_STOP; loaded ->
    CONTINUE when :func:`support_margin_of` ``(center, supports) >= margin``, else SAFE_STOP.
    """
    ids = sorted(int(a) for a in lost)
    who = ", ".join(str(a) for a in ids)
    head = f"agent{'s' if len(ids) > 1 else ''} {who} lost at t = {t_s:.2f} s"
    live = sorted(int(a) for a in remaining)
    if not loaded:
        if len(live) >= MIN_AGENTS:
            return LossDecision(LossAction.REPLAN, f"{head}; Phase 1 re-plans for the {len(live)} remaining agents")
        return LossDecision(LossAction.SAFE_STOP, f"{head}; only {len(live)} agents remain "
                            f"(at least {MIN_AGENTS} are needed)")
    if center is None or supports is None:
        raise ValueError("a loaded object needs its centre and the remaining supports")
    inside = support_margin_of(center, supports)
    if inside >= margin:
        return LossDecision(LossAction.CONTINUE, f"{head}; the remaining {len(supports)} supports hold the object "
                            f"(centre of mass {inside:.2f} m inside their hull, margin {margin:g} m)")
    where = "outside" if inside < 0 else f"{inside:.2f} m inside"
    if not math.isfinite(inside):
        where = "not inside (fewer than 3 supports)"
    return LossDecision(LossAction.SAFE_STOP, f"{head}; the remaining supports cannot hold the object "
                        f"(centre of mass {where} their hull, margin {margin:g} m needed)")


def realtime_gone_before_loading(gone: Mapping[int, str], t_s: float, loaded: bool) -> str:
    """Real time: the failure reason when agent nodes are gone (id -> how it was seen) before loading, else "".

    In real time agent loss is not decided (README "Faults"): the central node's Phase 1 waits for a
    scan of every agent, then for every agent at its goal, so one whose node died or went deaf
    before the object is loaded would keep the mission waiting until ``t_max`` (seen on 2026-12-20
    at rate 4, load 14: a node whose Fast DDS port was removed at the start ran into the 900-s
    timeout). No object rests on the robots yet, so stopping at once is safe; a loaded object goes
    on with the remaining supports as before (its pads are the break criterion's business).
    ``t_s``: sim time s at which the sim saw it.
    """
    if loaded or not gone:
        return ""
    ids = sorted(int(a) for a in gone)
    seen = "; ".join(f"robot_{i} {gone[i]}" for i in ids)
    return (f"agent{'s' if len(ids) > 1 else ''} {', '.join(str(i) for i in ids)} gone before loading "
            f"(t = {t_s:.2f} s: {seen}); real time does not re-plan Phase 1 for the rest: stopped safely")
