"""Who may take command: the acceptance rules for master designations and plans (ROS-free, pure).

Issue 11, part 5. A message on a command topic changes the mission only if it passes these
rules; every other one is *rejected* (logged once with the reason, counted in ``summary.json``
``rejected``, marked in the bag on ``/swarm/rejections``). The nodes identify the publisher of each
sample from the DDS writer GID of the sample (``swarm_ros.admission``) and pass it here as a
*publisher identity*: ``"central"`` for the central node, ``"robot_<i>"`` for agent i's node
(namespace ``/robot_<i>``), the fully qualified node name for anything else (``"/_ros2cli_4711"``),
or ``None`` when the graph does not know the writer.

Designations (``/swarm/master``, :func:`accept_designation`), against the highest term the node has
accepted so far (``held``):

* term 1 comes from the central node (its seeded choice at k_d; :func:`swarm_core.protocol.first_term`);
* term ``n > h`` names the agent the succession chain gives (:func:`succession_chain` =
  :func:`swarm_core.protocol.expected_master`, the one succession rule: each term after h names the next agent after the previous master in cyclic id order that the node does not
  know to be lost, :func:`swarm_core.protocol.successor`; a node that missed a term computes the
  same chain), is published by that agent itself or by the central node, and is only accepted once
  the term-h master has been silent, as the node sees it, for at least
  :data:`CLAIM_SILENCE_FRACTION` of ``master_timeout`` (the claimant saw the full timeout; the
  fraction absorbs the difference between two observers' clocks of "last heard"; in lockstep the
  silence is sim time, the steps the master did not ack, :func:`swarm_core.protocol.silent`);
* a lower term is stale, the same term naming another agent conflicts; the same term naming the
  same agent again is a duplicate (ignored, not a rejection: latched topics re-deliver).

Plans (``/swarm/region``, ``/swarm/goals``, ``/swarm/load``; :func:`accept_plan`): the Phase 1 plans
(goals, load, region seq 1) only from the central node; a Phase 2 region (seq >= 2) only from the
master of the highest accepted term, with ``planner_id`` naming that master; seqs only grow (a seq
at or below the last accepted one is a replay). A region planned under a term above the one held is
not judged yet but *deferred* until that term's designation is taken (the two travel on different
topics, so a node can read the region first).

Centralized strategy (``central_plans``, README "Baselines"): there is no master. The central node
starts Phase 2 with term 1 naming no agent (``master_id`` -1, :data:`NO_MASTER`), the only
designation accepted then, and every plan, Phase 2 regions included, comes from the central node
with ``planner_id`` -1; an agent's designation or region is rejected (``wrong_publisher`` /
``bad_master_id``).

Step acks (``/swarm/step_ack``, :func:`accept_ack`): the ack's ``node`` must be its writer (the sim
then takes it only from the planner in charge, as before), so nobody can release the lockstep
barrier on the master's behalf.

Signatures (optional, :mod:`swarm_core.signing`) are checked before these rules: with a swarm key
an unsigned or badly signed message is rejected whatever it says (:func:`signature_decision`).
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Iterable

from swarm_core.protocol import Term, claim_valid, expected_master, plan_term_verdict
from swarm_core.vocabulary import CENTRAL, agent_name

__all__ = ["NO_MASTER", "Verdict", "Decision", "REASONS", "CLAIM_SILENCE_FRACTION", "accept_designation", "accept_plan",
           "signature_decision", "publisher_identity", "succession_chain", "accept_ack", "PLAN_KINDS"]

#: ``MasterDesignation.master_id`` of the centralized strategy's Phase 2 start: no master, the central node plans.
NO_MASTER = -1

#: A successor's claim is accepted once the current master has been silent for this fraction of
#: ``master_timeout`` as the accepting node sees it.
CLAIM_SILENCE_FRACTION = 0.5

#: Plan kinds :func:`accept_plan` knows: the topic's last name part.
PLAN_KINDS = ("region", "goals", "load")

#: Every rejection reason (the keys of ``summary.json`` ``rejected[topic]``) and what it means.
REASONS: dict[str, str] = {
    "unsigned": "signing is on and the message carries no signature",
    "bad_signature": "signing is on and the signature does not match the message",
    "malformed": "the message does not decode or a field is out of range",
    "unknown_publisher": "the DDS writer of the sample is not in the ROS graph",
    "wrong_publisher": "published by a node the rule does not allow",
    "bad_master_id": "names no agent of the swarm",
    "stale_term": "a term below the one in force",
    "conflicting_term": "the term in force, naming another agent",
    "term_gap": "a term above the designations held (a designation above 1 with none held; a plan of a term "
                "whose designation did not arrive in time)",
    "not_successor": "does not name the successor the succession rule gives",
    "master_alive": "claims a new term while the master in force is still heard",
    "no_designation": "a Phase 2 plan before any master is designated",
    "wrong_planner": "planner_id does not name the master in force",
    "stale_seq": "a seq at or below the last accepted one (replay)",
}


class Verdict(enum.Enum):
    """What becomes of one message."""

    ACCEPT = "accept"  # it takes effect
    DUPLICATE = "duplicate"  # the same decision again (a latched re-delivery): ignored, not counted
    REJECT = "reject"  # ignored, logged, counted and marked in the bag
    DEFER = "defer"  # ahead of the designation held: kept, and judged again once that designation is taken


@dataclasses.dataclass(frozen=True)
class Decision:
    """A verdict, and for a rejection its reason (a key of :data:`REASONS`) and one line of detail."""

    verdict: Verdict
    reason: str = ""
    detail: str = ""

    @property
    def accepted(self) -> bool:
        return self.verdict is Verdict.ACCEPT

    @property
    def rejected(self) -> bool:
        return self.verdict is Verdict.REJECT

    @property
    def deferred(self) -> bool:
        return self.verdict is Verdict.DEFER


ACCEPT = Decision(Verdict.ACCEPT)
DUPLICATE = Decision(Verdict.DUPLICATE)


def _reject(reason: str, detail: str) -> Decision:
    if reason not in REASONS:
        raise ValueError(f"unknown rejection reason {reason!r}")
    return Decision(Verdict.REJECT, reason, detail)


def publisher_identity(node_namespace: str, node_name: str) -> str:
    """The publisher identity of a ROS node: ``robot_<i>`` for any node in namespace ``/robot_<i>``
    (an agent, also inside an ``agent_group`` process), ``central`` for ``/central``, otherwise the
    fully qualified name (``/ns/name``)."""
    ns = "/" + node_namespace.strip("/")
    top = ns.strip("/").split("/")[0] if ns != "/" else ""
    if top.startswith("robot_") and top[len("robot_"):].isdigit() and ns.count("/") == 1:
        return top
    full = (ns.rstrip("/") + "/" + node_name)
    return CENTRAL if full == "/" + CENTRAL else full


def _who(publisher: str | None) -> str:
    return "an unknown writer" if publisher is None else publisher


def signature_decision(signing: bool, signature: bytes, valid: bool) -> Decision | None:
    """With signing on: ``unsigned`` when ``signature`` is empty, ``bad_signature`` when it does not
    verify (``valid`` False); None when the signature is fine or signing is off (go on with the rules)."""
    if not signing:
        return None
    if not signature:
        return _reject("unsigned", "no signature, and this swarm requires one (swarm key set)")
    if not valid:
        return _reject("bad_signature", "the signature does not match the message under the swarm key")
    return None


def succession_chain(held: Term, number: int, n_agents: int, lost: Iterable[int] = ()) -> int | None:
    """Who may hold term ``number`` (> ``held.number``): :func:`swarm_core.protocol.expected_master` (the one
    succession rule; kept under this name for the admission API)."""
    return expected_master(held, number, n_agents, lost)


def accept_designation(term: int, master_id: int, publisher: str | None, held: Term | None, n_agents: int,
                       lost: Iterable[int] = (), master_silent_s: float | None = None,
                       master_timeout_s: float | None = None, central_plans: bool = False) -> Decision:
    """Accept, ignore or reject a ``/swarm/master`` claim: term ``term`` naming agent ``master_id``.

    ``publisher``: the identity of the sample's writer (:func:`publisher_identity`, None = unknown);
    ``held``: the highest term this node has accepted (None before any); ``n_agents``: N;
    ``lost``: the agent ids this node knows to be lost (default none); ``master_silent_s``: how
    long (s, the caller's clock) the node has not heard the master of ``held`` (None = no view);
    ``master_timeout_s``: the liveness timeout on that clock; ``central_plans``: the centralized strategy
    (only the central node's term 1 naming :data:`NO_MASTER`). Rules in the module docstring.
    """
    if central_plans:
        if master_id != NO_MASTER:
            return _reject("bad_master_id", f"term {term} names agent {master_id}; strategy centralized has no "
                           f"master (the central node starts Phase 2 with master_id {NO_MASTER})")
        if publisher is None:
            return _reject("unknown_publisher", f"term {term} (no master) from a writer the graph does not know")
        if publisher != CENTRAL:
            return _reject("wrong_publisher", f"term {term} (no master) from {publisher}; Phase 2 starts by the "
                           "central node")
        if term != 1:
            return _reject("term_gap", f"term {term}: strategy centralized has term 1 only")
        return ACCEPT if held is None else DUPLICATE
    if not 0 <= master_id < n_agents:
        return _reject("bad_master_id", f"term {term} names agent {master_id}, not one of 0..{n_agents - 1}")
    if publisher is None:
        return _reject("unknown_publisher", f"term {term} ({agent_name(master_id)}) from a writer the graph "
                       "does not know")
    if held is None:
        if term != 1:
            return _reject("term_gap", f"term {term} before term 1 (no designation held)")
        if publisher != CENTRAL:
            return _reject("wrong_publisher", f"term 1 from {publisher}; term 1 is the central node's choice")
        return ACCEPT
    if term < held.number:
        return _reject("stale_term", f"term {term} ({agent_name(master_id)}) from {publisher}, "
                       f"term {held.number} is in force")
    if term == held.number:
        if master_id == held.master_id:
            return DUPLICATE
        return _reject("conflicting_term", f"term {term} names {agent_name(master_id)} (from {publisher}); "
                       f"term {term} names {agent_name(held.master_id)}")
    if not claim_valid(held, term, master_id, n_agents, lost):
        expected = expected_master(held, term, n_agents, lost)
        want = "nobody (no other live agent)" if expected is None else agent_name(expected)
        return _reject("not_successor", f"term {term} names {agent_name(master_id)} (from {publisher}); "
                       f"the succession rule gives {want} after {agent_name(held.master_id)} (term {held.number})")
    if publisher not in (agent_name(master_id), CENTRAL):
        return _reject("wrong_publisher", f"term {term} for {agent_name(master_id)} published by {publisher}; "
                       "a successor claims its own term (or the central node designates)")
    if master_silent_s is not None and master_timeout_s is not None \
            and master_silent_s < CLAIM_SILENCE_FRACTION * master_timeout_s:
        return _reject("master_alive", f"term {term} claimed by {publisher} while {agent_name(held.master_id)} "
                       f"(term {held.number}) was heard {master_silent_s:.3f} s ago "
                       f"(timeout {master_timeout_s:g} s)")
    return ACCEPT


def accept_plan(kind: str, seq: int, planner_id: int, publisher: str | None, held: Term | None,
                last_seq: int, term: int = 0, central_plans: bool = False) -> Decision:
    """Accept or reject a plan of ``kind`` (``region`` | ``goals`` | ``load``) numbered ``seq``.

    ``planner_id``: the message's ``planner_id`` (regions; -1 = central; ignored for goals/load);
    ``publisher``: the writer's identity (None = unknown); ``held``: the highest accepted
    designation (None before any); ``last_seq``: the highest seq of this kind accepted so far (0 =
    none). ``term``: the master term a Phase 2 region says it was planned under (0 = not given); it must
    be the term in force (:func:`swarm_core.protocol.plan_term_verdict`: a lower one is an old master's,
    rejected; a higher one is ahead of the designation this node holds: *deferred*, ``Verdict.DEFER``
    with reason ``term_gap``, for the caller to judge again once it holds that term's designation, which
    travels on another topic and may arrive second; a caller that never gets it rejects the plan as
    ``term_gap``). Exact re-deliveries are the caller's to drop before (they are duplicates, not replays).
    ``central_plans``: the centralized strategy, every plan (Phase 2 regions too) from the central node
    with ``planner_id`` -1.
    """
    if kind not in PLAN_KINDS:
        raise ValueError(f"unknown plan kind {kind!r}; one of {PLAN_KINDS}")
    name = f"{kind} seq {seq}"
    if seq < 1:
        return _reject("malformed", f"{name}: seqs start at 1")
    if publisher is None:
        return _reject("unknown_publisher", f"{name} from a writer the graph does not know")
    if kind != "region" or seq == 1 or central_plans:
        if publisher != CENTRAL:
            return _reject("wrong_publisher", f"{name} from {publisher}; "
                           f"{'every plan comes' if central_plans else 'Phase 1 plans come'} from the central node")
        if kind == "region" and planner_id != -1:
            return _reject("wrong_planner", f"{name} names planner {planner_id}; the "
                           f"{'region' if central_plans else 'Phase 1 region'} is the central node's (-1)")
    else:
        if term and (held is None or plan_term_verdict(term, held.number) == "ahead"):
            # the designation of its term is on another topic and may come second (seen after a freeze: the
            # resumed old master read the new master's region before the designation naming it)
            return Decision(Verdict.DEFER, "term_gap", f"{name} planned under term {term}, above the term held "
                            f"({held.number if held else 'none'}): kept until that designation is taken")
        if held is None:
            return _reject("no_designation", f"{name} from {publisher} before any master designation")
        master = agent_name(held.master_id)
        if publisher != master:
            return _reject("wrong_publisher", f"{name} from {publisher}; the master in force is {master} "
                           f"(term {held.number})")
        if planner_id != held.master_id:
            return _reject("wrong_planner", f"{name} names planner {planner_id}; the master in force is {master}")
        verdict = plan_term_verdict(term, held.number) if term else "accept"
        if verdict == "stale":
            return _reject("stale_term", f"{name} planned under term {term}; term {held.number} is in force")
        if verdict == "ahead":
            return _reject("term_gap", f"{name} planned under term {term}, above the term in force ({held.number})")
    if seq <= last_seq:
        return _reject("stale_seq", f"{name} from {publisher}: {kind} seq {last_seq} already accepted")
    return ACCEPT


def accept_ack(node: str, step: int, publisher: str | None) -> Decision:
    """Accept a ``/swarm/step_ack`` for ``step`` whose ``node`` field says ``node`` only from that node
    (``publisher``: the writer's identity, None = unknown). Whether it is the planner in charge is the
    barrier's check (:func:`swarm_core.protocol.planner_in_charge`)."""
    if publisher is None:
        return _reject("unknown_publisher", f"ack of step {step} for {node} from a writer the graph does not know")
    if publisher != node:
        return _reject("wrong_publisher", f"ack of step {step} says {node}, published by {publisher}")
    return ACCEPT
