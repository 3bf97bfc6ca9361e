"""Communication graph and consensus protocols of the decentralized baseline (ROS-free).

* :func:`comm_graph`: agents closer than ``comm_range`` (m) are neighbours (a unit-disc graph).
* :func:`components`: its connected components (consensus needs one).
* :func:`flood`: exact agreement on a set of inputs by flooding (FloodSet): each round every agent
  sends what it learned in the previous round to each neighbour; it ends in the first round in which
  nobody learns anything new, i.e. after ``diameter + 1`` rounds on a connected graph. Used where
  the agents must agree *exactly* (the Phase 1 scans and poses, from which every agent computes the
  same plan; yes/no decisions).
* :func:`average_consensus`: the classic linear iteration ``x <- W x`` with Metropolis-Hastings
  weights ``w_ij = 1 / (1 + max(d_i, d_j))`` (Xiao, Boyd & Lall 2005), which converges to the mean of
  the initial values on any connected graph. Stopping rule (documented choice): the values of the
  first round ``q`` in which every edge's disagreement ``||x_i - x_j||`` is at most ``tol``, or of
  round ``max_rounds``. Every agent checks its own edges with the values it received in round q
  (:func:`edges_agree`) and floods that bit; the bits of round q reach everyone ``diameter`` rounds
  later (they ride on the next rounds' value messages, :class:`ConsensusAgent`), so the exchange runs
  ``q + diameter`` rounds and each agent then keeps its round-q value (it holds its history). Used for
  each Phase 2 step.

The per-agent pieces (:func:`consensus_update`, :func:`edges_agree`, :class:`FloodAgent`,
:class:`ConsensusAgent`) are what an agent computes from the messages it received; the whole-swarm
functions (:func:`flood`, :func:`average_consensus`) that the headless runner calls are built from the
same update and check, in the same summation order, so a ROS agent's values equal the headless ones
bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

import numpy as np


def comm_graph(positions: np.ndarray, comm_range: float) -> np.ndarray:
    """``(N, N)`` bool adjacency: ``||p_i - p_j|| < comm_range`` (m), i != j."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    adj = d < float(comm_range)
    np.fill_diagonal(adj, False)
    return adj


def components(adjacency: np.ndarray) -> list[list[int]]:
    """Connected components of the graph, each a sorted id list, ordered by their smallest id."""
    adj = np.asarray(adjacency, dtype=bool)
    n = adj.shape[0]
    seen = np.zeros(n, dtype=bool)
    out = []
    for s in range(n):
        if seen[s]:
            continue
        comp, frontier = {s}, [s]
        seen[s] = True
        while frontier:
            nxt = []
            for i in frontier:
                for j in np.flatnonzero(adj[i] & ~seen):
                    seen[j] = True
                    comp.add(int(j))
                    nxt.append(int(j))
            frontier = nxt
        out.append(sorted(comp))
    return out


@dataclasses.dataclass(frozen=True)
class FloodResult:
    """Outcome of :func:`flood`: rounds run, ``(N, N)`` bool ``known[i, j]`` (agent i holds j's input),
    and per round ``(N,)`` how many inputs each agent sent to each neighbour."""

    rounds: int
    known: np.ndarray
    sent_items: list[np.ndarray]

    @property
    def complete(self) -> bool:
        return bool(self.known.all())


def flood(adjacency: np.ndarray, max_rounds: int | None = None) -> FloodResult:
    """FloodSet over the graph (module docstring): every agent starts knowing its own input."""
    adj = np.asarray(adjacency, dtype=bool)
    n = adj.shape[0]
    known = np.eye(n, dtype=bool)
    new = known.copy()
    rounds, sent = 0, []
    limit = n + 1 if max_rounds is None else int(max_rounds)
    while rounds < limit:
        rounds += 1
        sent.append(new.sum(axis=1))  # agent i sends its new items to each neighbour
        got = (adj.astype(np.int64) @ new.astype(np.int64)) > 0  # got[i, j]: some neighbour of i sent j
        fresh = got & ~known
        known |= fresh
        new = fresh
        if not fresh.any():
            break
    return FloodResult(rounds=rounds, known=known, sent_items=sent)


def metropolis_weights(adjacency: np.ndarray) -> np.ndarray:
    """``(N, N)`` doubly stochastic Metropolis-Hastings weights of the graph."""
    adj = np.asarray(adjacency, dtype=bool)
    deg = adj.sum(axis=1)
    w = np.where(adj, 1.0 / (1.0 + np.maximum(deg[:, None], deg[None, :])), 0.0)
    np.fill_diagonal(w, 1.0 - w.sum(axis=1))
    return w


def diameter(adjacency: np.ndarray) -> int:
    """Longest shortest path (hops) of a connected graph (0 for one agent); of the largest component's
    eccentricities when the graph is split (the flood rounds of the agents still talking)."""
    adj = np.asarray(adjacency, dtype=bool)
    n = adj.shape[0]
    best = 0
    for s in range(n):
        dist = {s: 0}
        frontier = [s]
        while frontier:
            nxt = []
            for i in frontier:
                for j in np.flatnonzero(adj[i]).tolist():
                    if j not in dist:
                        dist[j] = dist[i] + 1
                        nxt.append(j)
            frontier = nxt
        best = max(best, max(dist.values()))
    return best


def consensus_update(values: Mapping[int, np.ndarray], w_row: np.ndarray) -> np.ndarray:
    """One agent's update ``x_i <- sum_j w_ij x_j`` over its closed neighbourhood (``values``: id -> its
    value this round, the agent's own included), summed in increasing id order (the one order both
    runners use); ``w_row`` its row of :func:`metropolis_weights`."""
    ids = sorted(values)
    acc: np.ndarray = w_row[ids[0]] * np.asarray(values[ids[0]], dtype=np.float64)
    for j in ids[1:]:
        acc = acc + w_row[j] * np.asarray(values[j], dtype=np.float64)
    return acc


def edges_agree(i: int, values: Mapping[int, np.ndarray], tol: float) -> tuple[bool, float]:
    """Agent ``i``'s stopping bit: every edge to a neighbour in ``values`` within ``tol`` (m); and its worst edge."""
    xi = values[i]
    worst = 0.0
    for j in sorted(values):
        if j != i:
            d0, d1 = float(xi[0] - values[j][0]), float(xi[1] - values[j][1])
            worst = max(worst, math.sqrt(d0 * d0 + d1 * d1))
    return worst <= tol, worst


@dataclasses.dataclass(frozen=True)
class ConsensusResult:
    """Outcome of :func:`average_consensus`: ``values`` ``(N, d)`` after ``rounds``; ``agreed`` when the
    stopping rule held (else ``max_rounds`` ran out); ``disagreement`` the largest edge disagreement;
    ``extra_rounds`` the rounds after ``rounds`` in which the stopping bits reach every agent."""

    values: np.ndarray
    rounds: int
    agreed: bool
    disagreement: float
    extra_rounds: int = 0


def average_consensus(values: np.ndarray, adjacency: np.ndarray, tol: float, max_rounds: int) -> ConsensusResult:
    """Average consensus of ``values`` ``(N, 2)`` over the graph (module docstring for the stopping rule).

    Round r: every agent sends its current value to its neighbours; if every edge disagrees by at most
    ``tol`` (every agent's :func:`edges_agree`) the agents keep their values and stop, else each
    updates with :func:`consensus_update`. ``rounds`` is the stopping round q; the exchange itself runs
    ``q + extra_rounds`` rounds (``extra_rounds`` = the graph's diameter: the stopping bits' flood).
    """
    x = np.asarray(values, dtype=np.float64).copy()
    adj = np.asarray(adjacency, dtype=bool)
    n = x.shape[0]
    w = metropolis_weights(adj)
    hoods = [sorted(np.flatnonzero(adj[i]).tolist() + [i]) for i in range(n)]
    extra = diameter(adj)
    rounds = 0
    while True:
        rounds += 1
        local = [{j: x[j] for j in hoods[i]} for i in range(n)]
        checks = [edges_agree(i, local[i], tol) for i in range(n)]
        dis = max((c[1] for c in checks), default=0.0)
        if all(c[0] for c in checks):
            return ConsensusResult(values=x, rounds=rounds, agreed=True, disagreement=dis, extra_rounds=extra)
        if rounds >= max_rounds:
            return ConsensusResult(values=x, rounds=rounds, agreed=False, disagreement=dis, extra_rounds=extra)
        x = np.array([consensus_update(local[i], w[i]) for i in range(n)], dtype=np.float64).reshape(n, -1)


class FloodAgent:
    """Agent ``agent_id``'s side of :func:`flood` over ``adjacency`` (every agent computes the graph from the
    step's poses, so each knows the round count and who sends in which round: :func:`flood`'s schedule).

    Round r (1-based): :meth:`outgoing` is what the agent sends each neighbour (the inputs it learned in
    round r - 1; its own in round 1), None when it has nothing new (it sends nothing, as the ledger counts);
    :meth:`senders` the neighbours whose round-r message it waits for; :meth:`receive` takes them (sender
    -> {input id -> input}). After :attr:`rounds` rounds :attr:`known` holds every input of its component.
    """

    def __init__(self, agent_id: int, adjacency: np.ndarray, own: Any) -> None:
        self.agent_id = int(agent_id)
        self.adj = np.asarray(adjacency, dtype=bool)
        self.n = self.adj.shape[0]
        self.schedule = flood(self.adj, max_rounds=self.n + 1)
        self.neighbours = np.flatnonzero(self.adj[self.agent_id]).tolist()
        self.known: dict[int, Any] = {self.agent_id: own}
        self._new = [self.agent_id]
        self.round = 0  # rounds completed

    @property
    def rounds(self) -> int:
        return self.schedule.rounds

    @property
    def done(self) -> bool:
        return bool(self.round >= self.schedule.rounds)

    @property
    def complete(self) -> bool:
        return bool(len(self.known) == self.n)

    def outgoing(self) -> dict[int, Any] | None:
        if self.done or not self.neighbours or not self._new:
            return None
        assert len(self._new) == int(self.schedule.sent_items[self.round][self.agent_id])
        return {j: self.known[j] for j in self._new}

    def senders(self) -> list[int]:
        if self.done:
            return []
        sent = self.schedule.sent_items[self.round]
        return [j for j in self.neighbours if sent[j] > 0]

    def receive(self, got: Mapping[int, Mapping[int, Any]]) -> None:
        fresh = set()
        for j in self.senders():
            for item_id, item in got[j].items():
                if int(item_id) not in self.known:
                    self.known[int(item_id)] = item
                    fresh.add(int(item_id))
        self._new = sorted(fresh)
        self.round += 1


class ConsensusAgent:
    """Agent ``agent_id``'s side of :func:`average_consensus` (module docstring: the stopping rule).

    Round r (1-based): :meth:`outgoing` carries the agent's value x_i^(r), every proposal mode it knows
    (flooded: :func:`~swarm_core.strategies.decentralized.swarm_mode` needs all) and, for the rounds
    q >= r - diameter, the agents it knows agreed in round q; :meth:`receive` takes its neighbours'
    round-r messages, computes its own bit for round r (:func:`edges_agree`), merges what they knew, and
    either stops (round r - diameter is the first round all agreed, or it is ``max_rounds``: then
    :attr:`result` holds the value of that round) or updates (:func:`consensus_update`).
    """

    def __init__(self, agent_id: int, adjacency: np.ndarray, value: np.ndarray, mode: str, tol: float,
                 max_rounds: int) -> None:
        self.agent_id = int(agent_id)
        adj = np.asarray(adjacency, dtype=bool)
        self.n = adj.shape[0]
        self.w_row = metropolis_weights(adj)[self.agent_id]
        self.neighbours = np.flatnonzero(adj[self.agent_id]).tolist()
        self.extra = diameter(adj)
        self.tol, self.max_rounds = float(tol), int(max_rounds)
        self.x = np.asarray(value, dtype=np.float64).copy()
        self.history = {1: self.x.copy()}
        self.modes: dict[int, str] = {self.agent_id: str(mode)}
        self.agree: dict[int, set[int]] = {}
        self.round = 0  # rounds completed
        self.result: ConsensusResult | None = None

    @property
    def done(self) -> bool:
        return self.result is not None

    def outgoing(self) -> dict[str, Any] | None:
        if self.done or not self.neighbours:
            return None
        r = self.round + 1
        return {"round": r, "x": self.x.copy(), "modes": dict(self.modes),
                "agree": {q: set(ids) for q, ids in self.agree.items() if q >= r - self.extra}}

    def senders(self) -> list[int]:
        return [] if self.done else list(self.neighbours)

    def receive(self, got: Mapping[int, Mapping[str, Any]]) -> None:
        r = self.round + 1
        local = {self.agent_id: self.x}
        for j in self.neighbours:
            local[j] = np.asarray(got[j]["x"], dtype=np.float64)
            self.modes.update(got[j]["modes"])
            for q, ids in got[j]["agree"].items():
                self.agree.setdefault(int(q), set()).update(ids)
        ok, worst = edges_agree(self.agent_id, local, self.tol)
        if ok:
            self.agree.setdefault(r, set()).add(self.agent_id)
        self.round = r
        q = r - self.extra
        if q >= 1:
            all_agreed = len(self.agree.get(q, ())) == self.n
            if all_agreed or q >= self.max_rounds:
                self.result = ConsensusResult(values=self.history[q], rounds=q, agreed=all_agreed,
                                              disagreement=worst, extra_rounds=self.extra)
                return
        self.x = consensus_update(local, self.w_row)
        self.history[r + 1] = self.x.copy()
