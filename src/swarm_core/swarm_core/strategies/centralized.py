"""Centralized baseline (after Huzaefa et al. 2019; see README "Baselines").

One controller, the central node, all the way: every control period (dt) it receives every agent's
scan and pose (N messages in) and sends every agent its goal Omega_i (N out); the agents only execute
(Eq. 1 towards the goal they were sent). It plans the Phase 1 circle and goals exactly as the proposed
scheme's central node does, and the Phase 2 circles with the same fitter, cadence (``replan_period``)
and fused map the master would use, so the comparison isolates the architecture: all traffic goes
through one node, whose link carries 2N messages per period. A decision (plan, load, start, Phase 2
step) is in force once the goals that carry it have reached every agent, i.e. after the period's
2N-message exchange (``2 N msg_latency``). When that exchange is longer than dt the centre's period
stretches to ``ceil(2 N msg_latency / dt)`` steps (the agents hold their last goal meanwhile), so the
traffic is counted once per such period. There is no master.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from swarm_core.protocol import Term
from swarm_core.roles import CentralPlanner, MasterPlanner
from swarm_core.scenario import Scenario
from swarm_core.strategies.base import Coordinator, Phase2Step
from swarm_core.strategies.costs import GOAL_BYTES, Decision, scan_bytes


class CentralizedCoordinator(Coordinator):
    name = "centralized"

    def __init__(self, scenario: Scenario, seed: int) -> None:
        super().__init__(scenario, seed)
        self.planner: MasterPlanner | None = None
        self._period: Decision | None = None
        self._next_period = 0

    def every_step(self, step: int) -> None:
        if self._period is not None and step < self._next_period:
            return
        led, c = self.ledger, self.ledger.central
        led.gather(c, self.agents, scan_bytes(self.params.m))
        led.scatter(c, self.agents, GOAL_BYTES)
        self._period = led.close("period", step, rounds=1)
        self._next_period = step + max(1, self._delay(self._period))

    def _decided(self, kind: str, step: int) -> int:
        """A decision rides on this period's goal messages: its delay is the period's exchange."""
        d = self.ledger.close(kind, step, rounds=1)
        d.coordination_s = self._period.coordination_s if self._period is not None else 0.0
        return self._delay(d)

    def phase1(self, kind: str, step: int, positions: np.ndarray) -> int:
        return self._decided(kind, step)

    def start_phase2(self, step: int, central: CentralPlanner, lost: Iterable[int] = ()) -> Term | None:
        self.planner = MasterPlanner(self.params, central.first_region(), bounds=self.scenario.bounds, agent_id=-1)
        self.planner.fitter.add_points(central.fitter.points)
        return None

    def phase2(self, step: int, positions: np.ndarray, ranges: np.ndarray, points: np.ndarray) -> Phase2Step:
        assert self.planner is not None  # start_phase2 ran
        region = self.planner.plan(points)
        return Phase2Step(region=region, per_agent=None, delay=self._decided("step", step),
                          blocked_reason=self.planner.blocked_reason)
