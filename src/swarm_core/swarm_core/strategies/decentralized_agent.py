"""One agent of the decentralized baseline, deciding from the messages it receives (ROS-free).

The headless :class:`~swarm_core.strategies.decentralized.DecentralizedCoordinator` decides for the
whole swarm at once; through ROS each agent process holds one :class:`DecentralizedAgent` and decides
for itself with the same calls on the same data, so both runners take the same trajectory:

* every step k it knows the step's poses (the world's ``/swarm/poses`` broadcast, as every strategy),
  hence the communication graph (:func:`~swarm_core.strategies.graph.comm_graph`) and what every
  neighbour will send in each round;
* Phase 1 (the central node's rules, :class:`~swarm_core.protocol.Phase1Schedule`, on its own
  :class:`~swarm_core.roles.CentralPlanner`): at the plan step it floods its pose and ranges
  (:class:`~swarm_core.strategies.graph.FloodAgent`) and plans from all N in id order (every agent
  the same plan); at the load and Phase 2 start steps (found from the poses with the same rule as the
  headless runner) it floods its yes flag and decides once every flag is in;
* each Phase 2 step (:meth:`~swarm_core.protocol.Schedule.master_plans`): one round of scans to the
  neighbours, its own proposal on its local map (:func:`~swarm_core.strategies.decentralized.propose`),
  the consensus rounds (:class:`~swarm_core.strategies.graph.ConsensusAgent`), and it shifts its goal by
  its own agreed centre (Eqs. 15-16).

The transport (who sends what to whom) is the node's: :meth:`DecentralizedAgent.outgoing` is the
message of the current round (None: it sends nothing), :meth:`DecentralizedAgent.senders` the
neighbours whose message of this round it needs, :meth:`DecentralizedAgent.receive` takes them. A
decision taken at step k is in force from k + 1 (lockstep, ``msg_latency`` 0): when the step is
:attr:`~DecentralizedAgent.done` the agent has already applied it to its brain, and
:meth:`DecentralizedAgent.outcome` is what it holds from k + 1 (the world records it).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import numpy as np

from swarm_core.errors import NoFreeCircle
from swarm_core.protocol import CentralAction, Phase1Schedule, Schedule, phase_in_force
from swarm_core.reasons import planning_failure_reason
from swarm_core.roles import AgentBrain, CentralPlanner, MasterPlanner, batch_on_region
from swarm_core.scenario import Scenario
from swarm_core.sensing import scan_points
from swarm_core.strategies.decentralized import propose, split_reason, swarm_mode
from swarm_core.strategies.graph import ConsensusAgent, FloodAgent, comm_graph
from swarm_core.vocabulary import MissionPhase, Phase1Plan, RegionResult

#: The message kinds of the agents' neighbour topics: Phase 1 floods, the Phase 2 scan round, consensus.
FLOOD_KINDS = ("plan", "load", "start", "scan")


@dataclasses.dataclass(frozen=True)
class AgentOutcome:
    """What one agent holds from step k + 1 after deciding at step k (the world records it).

    ``goals_seq`` / ``load_seq`` / ``master_term``: 1 once its Phase 1 plan / load / Phase 2 start is in
    force (master_term 1 names no master); ``region_seq`` and ``region_mode`` its region in force;
    ``center`` its agreed centre (m), ``goal`` its goal Omega_i (m; NaN before a plan), ``plan_center``
    the Phase 1 plan's centre (the load's centre); ``messages`` the neighbour messages it sent in step k
    (one per receiver); ``failure`` why the swarm cannot decide ("" = it can)."""

    goals_seq: int
    load_seq: int
    master_term: int
    region_seq: int
    region_mode: str
    center: np.ndarray
    goal: np.ndarray
    plan_center: np.ndarray
    messages: int
    failure: str


class _OneRound:
    """The Phase 2 scan round: every agent sends its own (pose, ranges) to each neighbour, once."""

    def __init__(self, agent_id: int, adjacency: np.ndarray, own: Any) -> None:
        self.agent_id = int(agent_id)
        self.neighbours = np.flatnonzero(np.asarray(adjacency, dtype=bool)[self.agent_id]).tolist()
        self.known: dict[int, Any] = {self.agent_id: own}
        self.round = 0

    @property
    def done(self) -> bool:
        return self.round >= 1

    def outgoing(self) -> dict[int, Any] | None:
        return None if self.done or not self.neighbours else {self.agent_id: self.known[self.agent_id]}

    def senders(self) -> list[int]:
        return [] if self.done else list(self.neighbours)

    def receive(self, got: Mapping[int, Mapping[int, Any]]) -> None:
        for j in self.neighbours:
            self.known[j] = got[j][j]
        self.round = 1


class DecentralizedAgent:
    """Agent ``agent_id``'s decentralized protocol (module docstring); ``brain`` is the agent's own."""

    def __init__(self, scenario: Scenario, seed: int, agent_id: int, brain: AgentBrain) -> None:
        self.scenario = scenario
        self.params = scenario.params
        self.n = int(scenario.n_agents)
        self.agent_id = int(agent_id)
        self.brain = brain
        self.central = CentralPlanner(scenario, int(seed))
        self.phase1 = Phase1Schedule.of(self.params)
        self.schedule = Schedule.of(self.params)
        self.planner: MasterPlanner | None = None
        self.plan: Phase1Plan | None = None
        self.region: RegionResult | None = None  # in force (its own agreed centre in Phase 2)
        self.goals_seq = self.load_seq = self.master_term = 0
        self.phase = MissionPhase.PLANNING
        self.first_step: int | None = None  # the first TRANSPORTING step (the Phase 2 cadence starts there)
        self.seq = 1
        self.step = -1
        self.stage = ""  # "" (nothing to exchange) | a FLOOD_KINDS entry | "consensus"
        self.exchange: Any = None
        self.messages = 0
        self.failure = ""
        self._pending: list[tuple[str, Any]] = []
        self._positions = np.zeros((self.n, 2))
        self._adj = np.zeros((self.n, self.n), dtype=bool)

    # ------------------------------------------------------------------ the step
    def begin(self, step: int, positions: np.ndarray, ranges: np.ndarray, distance: float) -> None:
        """Step ``step``: the agent has commanded with the plans in force; ``positions`` ``(N, 2)`` the
        step's poses (m), ``ranges`` ``(m,)`` its own scan (m, Eq. 2), ``distance`` the step's distance to
        the target (m, :func:`swarm_core.protocol.distance_to_target`). Starts the step's exchange, if any."""
        p = self.params
        self.step, self.messages, self.stage, self.exchange = int(step), 0, "", None
        self._positions = np.asarray(positions, dtype=np.float64).reshape(self.n, 2)
        own = (self._positions[self.agent_id].copy(), np.asarray(ranges, dtype=np.float64).reshape(-1).copy())
        self._adj = comm_graph(self._positions, p.comm_range)
        if self.master_term < 1:
            action = self.phase1.action(self.step)
            if action is CentralAction.PLAN:
                self._start("plan", FloodAgent(self.agent_id, self._adj, own))
            elif action is CentralAction.AWAIT_FORMATION and self.central.formation_converged(self._positions):
                self._start("load", FloodAgent(self.agent_id, self._adj, True))
            elif action is CentralAction.DESIGNATE:
                self._start("start", FloodAgent(self.agent_id, self._adj, True))
        elif self.first_step is not None and self.region is not None and self.schedule.master_plans(
                self.step, self.first_step, self.region.mode, float(distance)):
            split = split_reason(self._adj, p.comm_range)
            if split:
                self.failure = f"decentralized Phase 2 step impossible: {split}"
            else:
                self._start("scan", _OneRound(self.agent_id, self._adj, own))
        self._finish_stages()

    def _start(self, stage: str, exchange: Any) -> None:
        self.stage, self.exchange = stage, exchange

    @property
    def done(self) -> bool:
        """The step's exchange is over (its decision, if any, is applied)."""
        return self.exchange is None

    def outgoing(self) -> tuple[str, int, Any, list[int]] | None:
        """This round's message: (stage, round 1-based, payload, receivers), or None (nothing to send)."""
        if self.exchange is None:
            return None
        payload = self.exchange.outgoing()
        if payload is None:
            return None
        to = list(self.exchange.neighbours)
        self.messages += len(to)
        return self.stage, self.exchange.round + 1, payload, to

    def senders(self) -> list[int]:
        """The neighbours whose message of the current round the agent waits for."""
        return [] if self.exchange is None else self.exchange.senders()

    @property
    def round(self) -> int:
        """The current round (1-based) of the current stage."""
        return 0 if self.exchange is None else self.exchange.round + 1

    def receive(self, got: Mapping[int, Any]) -> None:
        """The current round's messages of :meth:`senders` (sender -> payload; empty when it waits for
        nobody this round); advances the exchange. Per round: :meth:`outgoing` once, then this."""
        assert self.exchange is not None
        self.exchange.receive(got)
        self._finish_stages()

    def _finish_stages(self) -> None:
        """A finished exchange decides (and may start the next stage); with none left the decision takes effect."""
        while self.exchange is not None and self.exchange.done:
            stage, ex = self.stage, self.exchange
            self.exchange, self.stage = None, ""
            getattr(self, f"_decide_{stage}")(ex)
        if self.exchange is None:
            self._take_effect()

    # ------------------------------------------------------------------ decisions
    def _flood_failed(self, kind: str, ex: FloodAgent) -> bool:
        if ex.complete:
            return False
        self.failure = f"decentralized {kind} decision impossible: {split_reason(self._adj, self.params.comm_range)}"
        return True

    def _decide_plan(self, ex: FloodAgent) -> None:
        if self._flood_failed("plan", ex):
            return
        ids = range(self.n)
        pos = np.array([ex.known[j][0] for j in ids])
        ranges = np.array([ex.known[j][1] for j in ids])
        points = scan_points(pos, ranges, np.full(self.n, self.params.beta), self.params.sensor_range)
        try:
            self.plan = self.central.plan(pos, points)
        except NoFreeCircle as exc:
            self.failure = planning_failure_reason(exc)
            return
        self.phase1.planned(self.step)
        self._pending += [("goals", self.plan), ("region", self.central.first_region())]

    def _decide_load(self, ex: FloodAgent) -> None:
        if self._flood_failed("load", ex) or not all(ex.known.values()):
            return
        self.phase1.loaded(self.step)
        self._pending.append(("load", None))

    def _decide_start(self, ex: FloodAgent) -> None:
        first = self.central.first_region()
        self.planner = MasterPlanner(self.params, first, bounds=self.scenario.bounds, agent_id=-1)
        self.planner.fitter.add_points(self.central.fitter.points)  # every agent holds the flooded Phase 1 map
        self.phase1.designated(self.step)
        if self._flood_failed("start", ex):
            return
        self._pending.append(("master", None))

    def _decide_scan(self, ex: _OneRound) -> None:
        p = self.params
        assert self.planner is not None and self.region is not None  # Phase 2 started
        ids = sorted(ex.known)
        local = scan_points(np.array([ex.known[j][0] for j in ids]), np.array([ex.known[j][1] for j in ids]),
                            np.full(len(ids), p.beta), p.sensor_range)
        r = propose(self.planner, self.region.center, self.seq, local)
        self._start("consensus", ConsensusAgent(self.agent_id, self._adj, r.center, r.mode, p.consensus_tol,
                                                p.consensus_max_rounds))

    def _decide_consensus(self, ex: ConsensusAgent) -> None:
        assert ex.result is not None
        self.seq += 1
        mode = swarm_mode([ex.modes[j] for j in range(self.n)])
        self._pending.append(("region", RegionResult(center=ex.result.values.copy(), radius=float(self.params.r_c),
                                                     seq=self.seq, mode=mode)))

    def _take_effect(self) -> None:
        """The step's decision is in force from k + 1: apply it now (the brain is not used again before)."""
        for kind, value in self._pending:
            if kind == "goals":
                self.brain.set_goal(value.goals[self.agent_id], center=value.center)
                self.goals_seq = 1
            elif kind == "region":
                if value.seq == 1:
                    batch_on_region([self.brain], value)  # the Phase 1 circle, as the headless runner applies it
                else:
                    self.brain.on_region(value)  # its own agreed centre (Eqs. 15-16)
                self.region = value
            elif kind == "load":
                self.load_seq = 1
            elif kind == "master":
                self.master_term = 1
        self._pending = []
        new = phase_in_force(self.phase, self.goals_seq, self.load_seq, self.master_term, False)
        if new == MissionPhase.TRANSPORTING and self.phase != MissionPhase.TRANSPORTING:
            self.first_step = self.step + 1
        self.phase = new

    def outcome(self) -> AgentOutcome:
        """What the agent holds from k + 1 (call once :attr:`done`)."""
        nan = np.full(2, np.nan)
        r = self.region
        return AgentOutcome(goals_seq=self.goals_seq, load_seq=self.load_seq, master_term=self.master_term,
                            region_seq=r.seq if r is not None else 0, region_mode=r.mode if r is not None else "",
                            center=np.asarray(r.center, dtype=np.float64) if r is not None else nan,
                            goal=np.asarray(self.brain.goal, dtype=np.float64) if self.brain.goal is not None else nan,
                            plan_center=self.plan.center.copy() if self.plan is not None else nan,
                            messages=self.messages, failure=self.failure)
