"""The one interface the headless runner calls for every coordination strategy (ROS-free).

All strategies share the sensing (Eqs. 2-5), the agents' Eq. 1 dynamics and their goal shifts
(Eqs. 15-16), the object model and the metrics; they differ in *who* computes each decision, from
*which* data, and what the exchange costs. The decisions themselves (when to plan, load, start
Phase 2, re-plan, arrive) follow :mod:`swarm_core.protocol` in every strategy.

:class:`Coordinator` (one subclass per module of this package):

* ``phase1(kind, step, positions)``: record the traffic of a Phase 1 decision (``"plan"``,
  ``"load"``, ``"start"``) and return the whole steps its coordination delays it (lockstep: a plan
  decided from step-k data is in force from ``k + 1 + delay``).
* ``every_step(step)``: traffic sent every control period whatever happens (centralized only).
* ``start_phase2(step, central)``: Phase 2 begins; returns the master term (proposed) or None.
* ``phase2(step, positions, ranges, points)``: one Phase 2 decision -> :class:`Phase2Step`.
* ``failure``: "" or why the strategy cannot decide (the runner fails the mission with it).
* ``ledger``: the :class:`~swarm_core.strategies.costs.CommLedger` of the mission.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterable

import numpy as np

from swarm_core.errors import ConfigError
from swarm_core.params import Params
from swarm_core.protocol import Term
from swarm_core.roles import CentralPlanner
from swarm_core.scenario import Scenario
from swarm_core.strategies.costs import CommLedger, Decision
from swarm_core.vocabulary import RegionResult


@dataclasses.dataclass(frozen=True)
class Phase2Step:
    """One Phase 2 decision: ``region`` the swarm's region (seq, mode, the agreed centre); ``per_agent``
    the centre each agent shifts its goal to (``(N, 2)`` m, None = ``region.center`` for all);
    ``delay`` whole steps of coordination before it is in force; ``blocked_reason`` when mode is blocked;
    ``failure`` a strategy failure (e.g. the communication graph split), "" when none."""

    region: RegionResult
    per_agent: np.ndarray | None
    delay: int
    blocked_reason: str = ""
    failure: str = ""


class Coordinator:
    """Base class: the traffic-free parts and the bookkeeping every strategy shares."""

    name = "base"
    #: True when Phase 2 has a master agent (the proposed scheme), so summary.json names it.
    has_master = False

    def __init__(self, scenario: Scenario, seed: int) -> None:
        self.scenario = scenario
        self.params: Params = scenario.params
        self.seed = int(seed)
        self.n = int(scenario.n_agents)
        self.ledger = CommLedger(self.n, self.params.msg_latency)
        self.agents = np.arange(self.n)
        #: Set when the strategy cannot decide at all (e.g. the decentralized graph split); the runner
        #: fails the mission with this reason.
        self.failure = ""

    def _delay(self, decision: Decision) -> int:
        return self.ledger.delay_steps(decision, self.params.dt)

    def phase1(self, kind: str, step: int, positions: np.ndarray) -> int:
        raise NotImplementedError

    def every_step(self, step: int) -> None:
        """Per-period traffic; none for the strategies that only talk when they decide."""

    def start_phase2(self, step: int, central: CentralPlanner, lost: Iterable[int] = ()) -> Term | None:
        """Phase 2 begins at ``step``; ``lost``: agents declared lost (never designated)."""
        raise NotImplementedError

    def take_over(self, term: Term, region: RegionResult) -> None:
        """Failover: the master of ``term`` plans from now on, from ``region`` (in force) and the old master's map."""
        raise ConfigError("faults", f"strategy '{self.name}' has no master to fail over",
                          "inject master faults with strategy proposed")

    def phase2(self, step: int, positions: np.ndarray, ranges: np.ndarray, points: np.ndarray) -> Phase2Step:
        raise NotImplementedError

    def summary(self, duration_s: float) -> dict[str, Any]:
        out = self.ledger.summary(duration_s)
        out["strategy"] = self.name
        return out
