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

Through ROS (lockstep only, README "Baselines"): the central node calls this coordinator for Phase 2
(:meth:`CentralizedCoordinator.start_phase2`, :meth:`~CentralizedCoordinator.phase2`), keeps every
agent's goal in a :class:`GoalTable` and sends each agent its goal every period on
``/robot_<i>/goal`` (``swarm_msgs/AgentGoal``); the agents execute it (:meth:`AgentBrain.take_goal`).
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from swarm_core.params import Params
from swarm_core.protocol import Term
from swarm_core.roles import AgentBrain, CentralPlanner, MasterPlanner, batch_on_region
from swarm_core.scenario import Scenario
from swarm_core.strategies.base import Coordinator, Phase2Step
from swarm_core.strategies.costs import GOAL_BYTES, Decision, scan_bytes
from swarm_core.vocabulary import Phase1Plan, RegionResult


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


class GoalTable:
    """Every agent's goal Omega_i (m, ``world``) as the centralized central node sends it each period.

    The same calls on the same :class:`AgentBrain` state as the headless runner makes on the agents'
    brains (:class:`swarm_core.mission.HeadlessMission` step 1): a Phase 1 plan sets every goal with
    the plan's centre, then the Phase 1 circle (region seq 1) is applied; every Phase 2 region shifts
    all goals by Eqs. 15-16 (:func:`swarm_core.roles.batch_on_region`). So the goals the agents
    execute are bit for bit those the headless agents compute themselves.
    """

    def __init__(self, params: Params, n_agents: int) -> None:
        self.brains = [AgentBrain(i, params) for i in range(int(n_agents))]
        self.goals_seq = 0

    def plan(self, plan: Phase1Plan, first_region: RegionResult) -> None:
        """A Phase 1 plan (goals seq + 1) and its circle (seq 1) are in force from the next step."""
        for b in self.brains:
            b.set_goal(plan.goals[b.agent_id], center=plan.center)
        batch_on_region(self.brains, first_region)
        self.goals_seq += 1

    def region(self, region: RegionResult) -> None:
        """A Phase 2 region decided now (in force from the next step): Eqs. 15-16 for every agent."""
        batch_on_region(self.brains, region)

    def goal(self, agent_id: int) -> tuple[np.ndarray, np.ndarray, int]:
        """Agent ``agent_id``'s (goal, reference centre, region seq); the goal is None before any plan."""
        b = self.brains[int(agent_id)]
        assert b.goal is not None and b.ref_center is not None, "GoalTable.plan() first"
        return b.goal, b.ref_center, b.region_seq
