"""The mission monitor of a run without a simulator: object, fragility, phase and the end (ROS-free).

When real robots (or their stand-ins, ``swarm_robots``) move themselves, nobody integrates the
world, but somebody must still watch the carried object and say when the mission is over. That is
:class:`MissionMonitor`: it *observes* the robots' poses (``(N, 2)`` m, frame ``world``, one sample
at a time, stamped in s) and the plans the swarm publishes, and decides with the same rules the
simulator uses:

* the phase in force (:func:`swarm_core.protocol.phase_in_force`) from the newest goals, load and
  master designation held; the object is placed (:meth:`ObjectModel.load`, centre of the load
  request) on the first sample once the designation is held, as ``world_sim`` does in real time;
* the object and its fragility (:class:`swarm_core.object_model.ObjectModel`), with the robots'
  velocities taken as finite differences of consecutive samples (m/s);
* collisions and clearance (:class:`swarm_core.metrics.MetricsAccumulator`);
* arrival (:meth:`swarm_core.protocol.Schedule.arrived`, the one rule: the newest region has mode
  ``arrived`` and the object's centre is within ``arrival_tol`` of T): ARRIVED from the next sample;
* failure: object broken, a collision, a ``blocked`` region, or ``max_time`` of mission time.

Mission time ``t`` (s) is the sample's stamp minus the first sample's: the monitor's clock starts at
its first observation. The failure texts are :mod:`swarm_core.reasons`'.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from swarm_core.geometry import polygon_segments
from swarm_core.metrics import MetricsAccumulator
from swarm_core.object_model import ObjectModel, ObjectStatus
from swarm_core.phase2 import translate_goals
from swarm_core.protocol import Schedule, distance_to_target, phase_in_force
from swarm_core.reasons import broken_reason, collision_reason, timeout_reason
from swarm_core.scenario import Scenario
from swarm_core.vocabulary import MissionPhase


@dataclasses.dataclass(frozen=True)
class Observation:
    """What one pose sample showed: the mission state to publish (``/swarm/status``, ``/swarm/object``)."""

    t: float  # mission time, s since the first sample
    step: int  # round(t / dt)
    phase: MissionPhase
    object: ObjectStatus
    distance_to_target: float  # m (MissionStatus.distance_to_target)
    failure: str  # "" unless FAILED


class MissionMonitor:
    """Watches the swarm of ``scenario`` from its observed poses and the plans it publishes (module docstring)."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.params = p = scenario.params
        self.schedule = Schedule.of(p)
        self.target = np.asarray(scenario.target, dtype=np.float64)
        self.object = ObjectModel.of_scenario(scenario)
        self.metrics = MetricsAccumulator(p.agent_radius, polygon_segments(list(scenario.obstacles) + [scenario.bounds]),
                                          scenario.obstacles)
        self.phase = MissionPhase.PLANNING
        self.goal_plans: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # seq -> (O_c (2,), goals (N, 2))
        self.regions: dict[int, tuple[np.ndarray, str]] = {}  # seq -> (centre (2,), mode)
        self.loads: dict[int, np.ndarray] = {}  # seq -> centre (2,)
        self.designations: dict[int, int] = {}  # term -> master id
        self.t0: float | None = None
        self.t = 0.0
        self._last: tuple[float, np.ndarray] | None = None
        self._arrival_decided = False
        self.failure = ""

    # --- plans (any order, duplicates harmless) ------------------------------------------------
    def on_goals(self, seq: int, center: np.ndarray, goals: np.ndarray) -> None:
        """Phase 1 goals ``(N, 2)`` (row = agent id) of plan ``seq`` around ``center`` (O_c)."""
        self.goal_plans[int(seq)] = (np.asarray(center, dtype=np.float64).copy(), np.asarray(goals, dtype=np.float64))

    def on_region(self, seq: int, center: np.ndarray, mode: str) -> None:
        self.regions[int(seq)] = (np.asarray(center, dtype=np.float64).copy(), str(mode))

    def on_load(self, seq: int, center: np.ndarray) -> None:
        self.loads[int(seq)] = np.asarray(center, dtype=np.float64).copy()

    def on_master(self, term: int, master_id: int) -> None:
        self.designations[int(term)] = int(master_id)

    # --- what is in force -------------------------------------------------------------------------
    def seqs(self) -> dict[str, int]:
        """The newest goals / region / load seq and master term held (0 = none)."""
        return {"goals": max(self.goal_plans, default=0), "region": max(self.regions, default=0),
                "load": max(self.loads, default=0), "master": max(self.designations, default=0)}

    @property
    def master_id(self) -> int:
        return self.designations[max(self.designations)] if self.designations else -1

    def goals_in_force(self) -> np.ndarray | None:
        """Omega ``(N, 2)``: the newest Phase 1 goals translated to the newest region (Eqs. 15-16)."""
        if not self.goal_plans:
            return None
        center, goals = self.goal_plans[max(self.goal_plans)]
        if self.regions:
            return translate_goals(goals, center, self.regions[max(self.regions)][0])
        return goals

    def _plan_center(self) -> np.ndarray | None:
        return self.goal_plans[max(self.goal_plans)][0] if self.goal_plans else None

    @property
    def ended(self) -> bool:
        return self.phase.ended

    # --- one sample -----------------------------------------------------------------------------------
    def observe(self, stamp_s: float, positions: np.ndarray) -> Observation:
        """Take the pose sample ``positions`` ``(N, 2)`` m stamped ``stamp_s`` (s, any clock); decide.

        A sample not newer than the previous one is ignored (the previous observation's state is
        returned again). After the mission ended the state stays final.
        """
        pos = np.asarray(positions, dtype=np.float64)
        if self.t0 is None:
            self.t0 = float(stamp_s)
        t = float(stamp_s) - self.t0
        if self.ended or (self._last is not None and t <= self._last[0]):
            return self.observation()
        vel = np.zeros_like(pos) if self._last is None else (pos - self._last[1]) / (t - self._last[0])
        self._last = (t, pos.copy())
        self.t = t
        s = self.seqs()
        phase = phase_in_force(self.phase, s["goals"], s["load"], s["master"], self._arrival_decided)
        if phase == MissionPhase.TRANSPORTING and self.phase != MissionPhase.TRANSPORTING:
            center = self.loads.get(s["load"], self._plan_center())
            self.object.load(pos, pos.mean(axis=0) if center is None else center)
        self.phase = phase
        st = self.object.update(pos, vel)
        self.metrics.record(t, pos, self.goals_in_force(), vel, int(phase))
        if phase == MissionPhase.ARRIVED:
            return self.observation()
        mode = self.regions[s["region"]][1] if s["region"] else None
        if self.schedule.region_blocked(mode):
            self.fail(f"no free circle: region seq {s['region']} is blocked")
        elif st.broken:
            self.fail(broken_reason(st.reason))
        elif self.metrics.obstacle_collision_agents or self.metrics.agent_collision_pairs:
            self.fail(collision_reason(self.metrics.obstacle_collision_agents, self.metrics.agent_collision_pairs, t))
        elif t >= self.params.max_time:
            self.fail(timeout_reason(self.params.max_time))
        elif phase == MissionPhase.TRANSPORTING and self.schedule.arrived(mode, self._distance(st, pos)):
            self._arrival_decided = True  # ARRIVED from the next sample, as the simulator does
        return self.observation()

    def fail(self, reason: str) -> None:
        """End the mission FAILED with ``reason`` (also for what the caller detects: a silent pose source)."""
        self.phase = MissionPhase.FAILED
        self.failure = reason

    def _distance(self, st: ObjectStatus, positions: np.ndarray) -> float:
        return distance_to_target(self.target, st.center if st.loaded else None, self._plan_center(), positions)

    def observation(self) -> Observation:
        """The state after the latest sample (the start positions before any)."""
        st = self.object.status()
        pos = self._last[1] if self._last is not None else np.asarray(self.scenario.starts, dtype=np.float64)
        return Observation(t=self.t, step=int(round(self.t / self.params.dt)), phase=self.phase, object=st,
                           distance_to_target=self._distance(st, pos), failure=self.failure)

    @property
    def collisions(self) -> int:
        return len(self.metrics.obstacle_collision_agents) + len(self.metrics.agent_collision_pairs)

    def min_clearance(self) -> float:
        """Smallest robot-obstacle clearance seen so far, m (inf before any sample)."""
        return float(self.metrics.min_clearance)
