"""Decentralized baseline (after Medina et al. 2020 and Alonso-Mora et al.; see README "Baselines").

No central node and no master. Agents closer than ``comm_range`` talk directly
(:func:`~swarm_core.strategies.graph.comm_graph`, recomputed at each decision from the poses).

* Phase 1 plan: the agents flood their step-0 scans and poses over the graph (FloodSet,
  :func:`~swarm_core.strategies.graph.flood`, diameter + 1 rounds) until every agent holds all N; each
  then runs the same deterministic planner (circle, packing, assignment; Eqs. 7-12) on the same data,
  so all compute the same plan without a coordinator (computed once here: it is the same computation).
* Load and start of Phase 2: the yes/no decision ("every agent is at its goal"; "the hold is over")
  is flooded too (diameter + 1 rounds of one-bit flags).
* Each Phase 2 step: (1) one round in which every agent sends its scan to its neighbours; each agent's
  own fitter accumulates its own and its neighbours' points (its *local* map); (2) each agent proposes
  the next circle centre with its own fitter (same rule as the master: Sec. IV, Bug-style boundary
  following); (3) average consensus on the proposals (Metropolis weights; rounds until every edge
  disagrees by at most ``consensus_tol``, at most ``consensus_max_rounds``); (4) each agent shifts its
  goal by its own agreed centre (Eqs. 15-16). The mode is ``blocked`` when any agent found no free
  circle (a one-bit flag that travels with the consensus values) and ``arrived`` when all did.
* A communication graph that is not connected cannot agree: the mission fails, naming the split.

Agents whose closed neighbourhoods have been identical at every decision so far, and whose agreed
centres are bit-identical, hold identical local maps and fitter states; they share one fitter object
here (an exact shortcut: the same inputs give the same outputs), which is what makes N fitters
affordable in the headless sweep. Through ROS every agent runs its own (:func:`propose`, the same call).

Traffic counted: the consensus runs ``q + diameter`` rounds (the stopping bits flood on the value
messages, :mod:`~swarm_core.strategies.graph`), each message :func:`~swarm_core.strategies.costs.consensus_bytes`.
"""

from __future__ import annotations

import copy

from typing import Iterable, Sequence

import numpy as np

from swarm_core.protocol import Term
from swarm_core.roles import CentralPlanner, MasterPlanner
from swarm_core.scenario import Scenario
from swarm_core.sensing import scan_points
from swarm_core.strategies.base import Coordinator, Phase2Step
from swarm_core.strategies.costs import FLAG_BYTES, HEADER_BYTES, consensus_bytes, scan_bytes
from swarm_core.strategies.graph import average_consensus, comm_graph, components, flood
from swarm_core.vocabulary import RegionResult


def propose(planner: MasterPlanner, center: np.ndarray, seq: int, local_points: np.ndarray) -> RegionResult:
    """One agent's Phase 2 proposal (step (2)): its planner, told the agent's own agreed centre (m) and the
    region seq in force, fits the next circle on its local map ``local_points`` ``(K, 2)`` (m, ``world``)."""
    planner.region = RegionResult(center=np.array(center, dtype=np.float64), radius=float(planner.params.r_c),
                                  seq=int(seq), mode=planner.region.mode)
    return planner.plan(local_points)


def split_reason(adjacency: np.ndarray, comm_range: float) -> str:
    """"" for a connected communication graph, else the failure text naming its parts (every agent can
    compute it: the graph follows from the step's poses)."""
    comps = components(adjacency)
    return "" if len(comps) == 1 else f"communication graph split into {len(comps)} parts {comps} (comm_range {comm_range} m)"


def swarm_mode(modes: Sequence[str]) -> str:
    """The swarm's region mode from every agent's proposal mode (the flag that travels with the consensus
    values): blocked when any agent is, arrived when all are, else boundary when any is, else direct."""
    if any(m == "blocked" for m in modes):
        return "blocked"
    if all(m == "arrived" for m in modes):
        return "arrived"
    if any(m == "boundary" for m in modes):
        return "boundary"
    return "direct"


class DecentralizedCoordinator(Coordinator):
    name = "decentralized"

    def __init__(self, scenario: Scenario, seed: int) -> None:
        super().__init__(scenario, seed)
        self.groups: list[tuple[frozenset[int], MasterPlanner]] = []  # (members, their shared planner)
        self.centers: np.ndarray | None = None  # (N, 2) each agent's agreed centre
        self.seq = 1
        self.split = ""

    # ------------------------------------------------------------------ helpers
    def _graph(self, positions: np.ndarray) -> np.ndarray:
        adj = comm_graph(positions, self.params.comm_range)
        self.split = split_reason(adj, self.params.comm_range)
        return adj

    def _flood(self, kind: str, step: int, adj: np.ndarray, item_bytes: int) -> int:
        fl = flood(adj, max_rounds=self.n + 1)
        for items in fl.sent_items:
            i, j = np.nonzero(adj & (items > 0)[:, None])
            self.ledger.stage(i, j, HEADER_BYTES + items[i] * item_bytes)
        if not fl.complete:
            self.failure = f"decentralized {kind} decision impossible: {self.split}"
        return self._delay(self.ledger.close(kind, step, rounds=fl.rounds, agreed=fl.complete))

    # ------------------------------------------------------------------ Phase 1
    def phase1(self, kind: str, step: int, positions: np.ndarray) -> int:
        adj = self._graph(positions)
        size = scan_bytes(self.params.m) if kind == "plan" else FLAG_BYTES - HEADER_BYTES
        return self._flood(kind, step, adj, size)

    def start_phase2(self, step: int, central: CentralPlanner, lost: Iterable[int] = ()) -> Term | None:
        planner = MasterPlanner(self.params, central.first_region(), bounds=self.scenario.bounds, agent_id=-1)
        planner.fitter.add_points(central.fitter.points)  # every agent holds the flooded Phase 1 map
        self.groups = [(frozenset(range(self.n)), planner)]
        self.centers = np.tile(central.first_region().center, (self.n, 1))
        return None

    # ------------------------------------------------------------------ Phase 2
    def _regroup(self, adj: np.ndarray) -> list[frozenset[int]]:
        assert self.centers is not None  # start_phase2 ran
        hood = [frozenset(np.flatnonzero(adj[i]).tolist() + [i]) for i in range(self.n)]
        groups = []
        for members, planner in self.groups:
            parts: dict[tuple[frozenset[int], bytes], list[int]] = {}
            for i in sorted(members):  # same neighbourhood and bit-identical agreed centre: same planner input
                parts.setdefault((hood[i], self.centers[i].tobytes()), []).append(i)
            for k, (_h, ids) in enumerate(sorted(parts.items(), key=lambda kv: min(kv[1]))):
                groups.append((frozenset(ids), planner if k == 0 else copy.deepcopy(planner)))
        self.groups = groups
        return hood

    def phase2(self, step: int, positions: np.ndarray, ranges: np.ndarray, points: np.ndarray) -> Phase2Step:
        p = self.params
        assert self.centers is not None  # start_phase2 ran
        adj = self._graph(positions)
        if self.split:
            return Phase2Step(region=RegionResult(center=self.centers.mean(axis=0), radius=float(p.r_c), seq=self.seq,
                                                  mode="blocked"), per_agent=None, delay=0,
                              failure=f"decentralized Phase 2 step impossible: {self.split}")
        self.ledger.exchange(adj, scan_bytes(p.m))  # (1) scans to the neighbours
        hood = self._regroup(adj)
        beta = np.full(self.n, p.beta)
        proposals = np.zeros((self.n, 2))
        modes = [""] * self.n
        reasons = []
        for members, planner in self.groups:
            ids = sorted(hood[min(members)])
            local = scan_points(positions[ids], ranges[ids], beta[ids], p.sensor_range)
            i0 = min(members)
            r = propose(planner, self.centers[i0], self.seq, local)  # (2) own proposal from the local map
            if r.mode == "blocked":
                reasons.append(planner.blocked_reason)
            for i in members:
                proposals[i] = r.center
                modes[i] = r.mode
        cons = average_consensus(proposals, adj, p.consensus_tol, p.consensus_max_rounds)  # (3)
        nbytes = consensus_bytes(self.n, cons.extra_rounds)
        for _ in range(cons.rounds + cons.extra_rounds):  # the stopping bits' flood rides on extra rounds
            self.ledger.exchange(adj, nbytes)
        delay = self._delay(self.ledger.close("step", step, rounds=1 + cons.rounds + cons.extra_rounds,
                                              agreed=cons.agreed))
        self.seq += 1
        self.centers = cons.values.copy()
        mode = swarm_mode(modes)
        region = RegionResult(center=cons.values.mean(axis=0), radius=float(p.r_c), seq=self.seq, mode=mode)
        return Phase2Step(region=region, per_agent=cons.values.copy(), delay=delay,
                          blocked_reason="; ".join(sorted(set(reasons))))
