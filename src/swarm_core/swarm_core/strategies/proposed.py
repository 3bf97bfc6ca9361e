"""The paper's semi-decentralised scheme: a central node in Phase 1, a master agent in Phase 2.

Phase 1: the central node gathers every agent's scan (N messages in), plans (Eqs. 7-12) and sends
every agent its goal (N out); it sends the load decision and the master designation (N out each).
Phase 2: every ``replan_period`` the master gathers the other agents' scans (N - 1 in), fits the next
circle and sends the region (N - 1 out); every agent shifts its own goal (Eqs. 15-16). One exchange
(gather + broadcast) per decision: 1 round. With ``msg_latency`` = 0 this is exactly the lockstep
protocol the ROS nodes run (docs/ARCHITECTURE.md).
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from swarm_core.protocol import Term, first_term, live_master_choice
from swarm_core.roles import CentralPlanner, MasterPlanner
from swarm_core.scenario import Scenario
from swarm_core.strategies.base import Coordinator, Phase2Step
from swarm_core.strategies.costs import GOAL_BYTES, REGION_BYTES, scan_bytes
from swarm_core.vocabulary import RegionResult


class ProposedCoordinator(Coordinator):
    name = "proposed"
    has_master = True

    def __init__(self, scenario: Scenario, seed: int) -> None:
        super().__init__(scenario, seed)
        self.master: MasterPlanner | None = None
        self.master_id = -1

    def phase1(self, kind: str, step: int, positions: np.ndarray) -> int:
        led, c = self.ledger, self.ledger.central
        if kind == "plan":
            led.gather(c, self.agents, scan_bytes(self.params.m))
            led.scatter(c, self.agents, GOAL_BYTES)
        else:  # load, or the master designation ("start")
            led.scatter(c, self.agents, GOAL_BYTES)
        return self._delay(led.close(kind, step, rounds=1))

    def start_phase2(self, step: int, central: CentralPlanner, lost: Iterable[int] = ()) -> Term | None:
        term = first_term(live_master_choice(central.choose_master(), self.n, lost), step)
        self.master_id = term.master_id
        p = self.params
        self.master = MasterPlanner(p, central.first_region(), bounds=self.scenario.bounds, agent_id=term.master_id)
        self.master.fitter.add_points(central.fitter.points)
        return term

    def phase2(self, step: int, positions: np.ndarray, ranges: np.ndarray, points: np.ndarray) -> Phase2Step:
        assert self.master is not None  # start_phase2 ran (the designation is in force)
        region = self.master.plan(points)
        led = self.ledger
        led.gather(self.master_id, self.agents, scan_bytes(self.params.m))
        led.scatter(self.master_id, self.agents, REGION_BYTES)
        delay = self._delay(led.close("step", step, rounds=1))
        return Phase2Step(region=region, per_agent=None, delay=delay, blocked_reason=self.master.blocked_reason)

    def take_over(self, term: Term, region: RegionResult) -> None:
        """Failover: ``term``'s master plans from ``region`` (the region in force) with the map the old master
        had: every region carries the points its master merged (the map is replicated on every agent,
        docs/ARCHITECTURE.md "Failover"), so the successor's fitter starts from exactly those points.
        The Bug-mode state (following, turning side) starts afresh."""
        assert self.master is not None  # a term is in force
        old = self.master
        self.master = MasterPlanner(self.params, region, bounds=self.scenario.bounds, agent_id=term.master_id)
        self.master.fitter.add_points(old.fitter.points)
        self.master_id = term.master_id
