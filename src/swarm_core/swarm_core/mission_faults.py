"""The headless runner's reactions to faults: failover claims, agent loss, central loss (ROS-free).

Each function carries out one decision of :mod:`swarm_core.protocol` on the headless roles and
records it in :class:`~swarm_core.swarm_health.SwarmHealth` (events, ``failovers``, ``agents_lost``);
:mod:`swarm_core.mission` calls them at the step the protocol names. The world sim and the agents
carry out the same decisions in a ROS run.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import numpy as np

from swarm_core.params import Params
from swarm_core.protocol import LossAction, LossDecision, Term, agent_loss_decision, expected_master
from swarm_core.roles import AgentBrain, CentralPlanner, WorldModel
from swarm_core.swarm_health import SwarmHealth
from swarm_core.vocabulary import MissionPhase, Phase1Plan, agent_name

__all__ = ["claim_successor", "record_failover", "loss_reaction", "plan_replan", "replan_goals", "apply_replan",
           "replan_failure", "central_lost_reason", "StepFaults", "begin_fault_step"]


def claim_successor(health: SwarmHealth, term: Term, n_agents: int, step: int) -> Term | None:
    """The master of ``term`` is silent at ``step``: the successor the rule gives (skipping lost agents)
    claims term + 1, decided at ``step``, in force from ``step + 1``. None while that successor does not
    act itself (dead or frozen, not yet declared lost: nobody else may claim for it)."""
    cand = expected_master(term, term.number + 1, n_agents, health.lost)
    if cand is None or not health.acts(cand):
        return None
    since = health.silent_since_s(health.planner_ack)
    t = round(step * health.dt, 9)
    new = Term(number=term.number + 1, master_id=cand, decided_step=step,
               reason=f"failover: {agent_name(term.master_id)} (term {term.number}) silent since t = {since:.2f} s")
    record_failover(health, term, new, step, since, t, round((step + 1) * health.dt, 9))
    health.term_started(step)
    return new


def record_failover(health: SwarmHealth, old: Term, new: Term, step: int, since_s: float, decided_s: float,
                    in_force_s: float, **extra: float) -> dict[str, Any]:
    """Record a failover from ``old`` to ``new`` (the ``master_silent`` and ``new_master`` events, the
    ``failovers`` record): the old master silent since ``since_s``, the claim decided at ``decided_s``, in
    force from ``in_force_s`` (sim s; ``step`` the event's step). Lockstep decides it here
    (:func:`claim_successor`); in real time the agents decide it and the world sim records the claim it
    accepts with this (``extra`` adds keys to the record, e.g. the claimant's ``last_heard_s``)."""
    record = {"term": new.number, "from": old.master_id, "to": new.master_id, "silent_since_s": since_s,
              "decided_s": decided_s, "in_force_s": in_force_s, "detection_delay_s": round(decided_s - since_s, 9),
              **extra}
    health.event(step, "master_silent", f"{agent_name(old.master_id)} (term {old.number}) silent since "
                 f"t = {since_s:.2f} s", agent=old.master_id)
    health.event(step, "new_master", f"term {new.number}: {agent_name(new.master_id)} takes over from "
                 f"{agent_name(old.master_id)}", agent=new.master_id, term=new.number, failover=record)
    return record


def loss_reaction(world: WorldModel, health: SwarmHealth, lost: list[int], step: int, phase: MissionPhase,
                  params: Params) -> LossDecision:
    """Agents ``lost`` were declared lost at ``step``; the agent-loss policy decides from the supports that
    still drive (a lost robot under the object is only carried, :meth:`WorldModel.passive_velocities`)."""
    t = round(step * health.dt, 9)
    loaded = phase == MissionPhase.TRANSPORTING
    center = supports = None
    if loaded:
        st = world.object_status()
        driving = [int(i) for i in st.supporting if int(i) not in health.lost]
        center, supports = st.center, world.positions[driving]
    decision = agent_loss_decision(lost, t, health.live(), loaded, center, supports, params.support_margin)
    for a in lost:
        since = health.silent_since_s(health.last_cmd[a])
        record = {"agent": a, "silent_since_s": since, "lost_s": t, "detection_delay_s": round(t - since, 9),
                  "action": decision.action.value, "reason": decision.reason}
        health.event(step, "agent_lost", f"{agent_name(a)} silent since t = {since:.2f} s", agent=a, lost=record)
    if decision.action is not LossAction.SAFE_STOP:
        health.event(step, decision.action.value.replace(" ", "_"), decision.reason)
    return decision


def plan_replan(central: CentralPlanner, positions: np.ndarray, points: np.ndarray, live: Sequence[int]) -> Phase1Plan:
    """The central node's Phase 1 re-plan after agent loss, for the ``live`` agents (ascending ids).

    ``positions`` ``(N, 2)`` m: every agent's pose at the step of the decision (world frame);
    ``points`` ``(K, 2)`` m: the fused scans of the agents that act. The other agents (lost) stand
    where they are (their goal is where they stand, :func:`replan_goals`): they are obstacles to the
    plan, passed in ascending id order as :meth:`CentralPlanner.plan`'s ``standing``, so the circle
    and its successors keep clear of them and no live agent's path runs through one. The headless
    runner and the central node both call this. Raises what :meth:`CentralPlanner.plan` raises."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    rows = [int(i) for i in live]
    keep = set(rows)
    standing = pos[[i for i in range(pos.shape[0]) if i not in keep]]
    return central.plan(pos[rows], points, standing=standing)


def replan_goals(plan: Phase1Plan, live: Sequence[int], positions: np.ndarray) -> Phase1Plan:
    """The re-plan ``plan`` for the ``live`` agents (rows of ``plan.goals`` in that order) as a plan for all N
    agents of ``positions`` ``(N, 2)`` m: a lost agent's goal is where it stands (goal segment 0, none).
    This is what the central node sends as ``/swarm/goals`` (one goal per agent) and what the headless
    runner gives every brain."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    rows = np.asarray(list(live), dtype=np.int64)
    goals = pos.copy()
    goals[rows] = np.asarray(plan.goals, dtype=np.float64).reshape(-1, 2)
    segments = np.zeros(pos.shape[0], dtype=np.int64)
    segments[rows] = np.asarray(plan.goal_segments, dtype=np.int64).reshape(-1)
    return dataclasses.replace(plan, goals=goals, goal_segments=segments)


def apply_replan(brains: list[AgentBrain], world: WorldModel, plan: Phase1Plan, live: list[int],
                 positions: np.ndarray) -> None:
    """A Phase 1 re-plan for the ``live`` agents (rows of ``plan.goals`` in that order): every brain takes its
    row of :func:`replan_goals` and the new circle (the lost ones keep standing: their goal is where they
    stand, as the agent nodes receive it in ROS)."""
    full = replan_goals(plan, live, positions)
    for b in brains:
        b.set_goal(full.goals[b.agent_id], center=plan.center)
    world.goals = full.goals.copy()


def replan_failure(health: SwarmHealth, step: int, loss: LossDecision) -> str:
    """A re-plan (``loss``, REPLAN) needs the central node: when it is dead the mission stops safely with the
    reason (recorded as a ``safe_stop`` event); "" when the re-plan can go ahead."""
    if loss.action is not LossAction.REPLAN or not health.central_dead:
        return ""
    failure = f"{loss.reason}; the central node is gone"
    health.event(step, "safe_stop", failure)
    return failure


def central_lost_reason(health: SwarmHealth, step: int) -> str:
    since = health.silent_since_s(health.planner_ack)
    return (f"central node lost at t = {since:.2f} s (silent, detected at t = {step * health.dt:.2f} s); "
            "Phase 1 cannot go on without it")


@dataclasses.dataclass
class StepFaults:
    """What the faults and the liveness rules decided at the start of one step (:func:`begin_fault_step`)."""

    loss: LossDecision | None = None  # agents declared lost this step and the policy's answer
    claim: Term | None = None  # the successor's claim decided this step (in force from the next)
    failure: str = ""  # safe stop / central lost: the mission fails with this reason


def begin_fault_step(health: SwarmHealth, world: WorldModel, step: int, phase: MissionPhase, params: Params,
                     term: Term | None, claim_pending: bool, central_in_charge: bool,
                     former_masters: set[int]) -> StepFaults:
    """The start of step ``step`` for the headless runner and the world sim alike: apply the faults due, note
    a resumed old master stepping down, declare silent agents lost (and ask the agent-loss policy), fail
    when the central node is silent while in charge or a re-plan is due without it
    (:func:`replan_failure`), and decide a successor's claim when the master in force (``term``) is
    silent and no claim is pending. A REPLAN in ``loss`` with no ``failure`` is the caller's to carry out
    (the headless runner: :func:`apply_replan`; ROS: the central node plans, the world sim follows)."""
    out = StepFaults()
    before = len(health.events)
    health.begin_step(step, term.master_id if term is not None else -1)
    for ev in health.events[before:]:
        if ev["kind"] == "resumed" and term is not None and ev["agent"] != term.master_id \
                and ev["agent"] in former_masters:
            health.event(step, "stepped_down", f"{agent_name(ev['agent'])} resumed, saw term {term.number} "
                         f"({agent_name(term.master_id)}) and stepped down", agent=ev["agent"])
    if not health.any_fault:
        return out
    lost = health.newly_lost(step)
    if lost:
        out.loss = loss_reaction(world, health, lost, step, phase, params)
        if out.loss.action is LossAction.SAFE_STOP:
            out.failure = out.loss.reason
            health.event(step, "safe_stop", out.failure)
            return out
    if central_in_charge and health.central_dead and health.planner_silent(step):
        out.failure = central_lost_reason(health, step)
        health.event(step, "central_lost", out.failure)
        return out
    if out.loss is not None:
        out.failure = replan_failure(health, step, out.loss)
        if out.failure:
            return out
    if term is not None and not central_in_charge and not claim_pending and health.planner_silent(step):
        out.claim = claim_successor(health, term, world.positions.shape[0], step)
        if out.claim is not None:
            former_masters.add(term.master_id)
    return out
