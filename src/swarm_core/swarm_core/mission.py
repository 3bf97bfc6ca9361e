"""Headless mission: the four roles of :mod:`swarm_core.roles` driven in one process, in lockstep.

Step k (time ``t_k = k dt``), exactly as docs/ARCHITECTURE.md "Timing model":

1. the plans decided at step k-1 take effect (goals, region, loading, master designation);
2. every agent senses at ``p(t_k)`` (Eqs. 2-5);
3. every agent commands Eq. 1 with the goals in force at step k;
4. the planner in charge (central in Phase 1, the master in Phase 2) decides from the step-k data;
   its output is queued for step k+1;
5. the world integrates to ``t_{k+1}`` and updates the object and the metrics.

Every decision step comes from :mod:`swarm_core.protocol`, as in the ROS nodes: the phase from the
plans in force (:func:`~swarm_core.protocol.phase_in_force`), the planner in charge
(:func:`~swarm_core.protocol.planner_in_charge`), the central controller's plan / load / designation
steps (:class:`~swarm_core.protocol.Phase1Schedule`), the master's re-plan steps and the arrival
rule (:class:`~swarm_core.protocol.Schedule`). State machine: PLANNING -> FORMING -> LOADING (hold
``load_duration``) -> TRANSPORTING -> ARRIVED, or FAILED with a reason ("no free circle: ...",
"object broken: ...", "collision: ...", "timeout: ...", texts from :mod:`swarm_core.reasons`).

Who decides, from which data and at what cost is the coordination strategy's
(``params.strategy``, :mod:`swarm_core.strategies`): the runner asks its coordinator for each Phase 1
decision's delay, for the Phase 2 steps, and for the per-period traffic. A decision whose coordination
takes C s (``msg_latency`` > 0) is in force ``ceil(C / dt)`` steps later than the lockstep k + 1, and
the next Phase 2 decision starts no earlier than that (:meth:`~swarm_core.protocol.Schedule.next_plan_step`).
With the default ``msg_latency`` 0 the proposed strategy is exactly the ROS lockstep protocol.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable, Sequence

import numpy as np

from swarm_core.errors import ConfigError, NoClearPaths, NoFreeCircle
from swarm_core.network.model import NetworkModel
from swarm_core.network.spec import NetworkSpec
from swarm_core.metrics import convergence_time
from swarm_core.faults import Fault
from swarm_core.mission_faults import apply_replan, begin_fault_step, plan_replan
from swarm_core.protocol import (CentralAction, LossAction, Phase1Schedule, Schedule, Term, distance_to_target,
                                 phase_after_replan, phase_in_force, planner_in_charge)
from swarm_core.reasons import blocked_reason, broken_reason, collision_reason, planning_failure_reason, timeout_reason
from swarm_core.roles import AgentBrain, CentralPlanner, WorldModel, batch_commands, batch_on_region
from swarm_core.scenario import Scenario, scenario_to_dict
from swarm_core.sensing import scan_points
from swarm_core.strategies import Phase2Step, make_coordinator
from swarm_core.vocabulary import MissionPhase, Phase1Plan, RegionResult, region_mode_code
from swarm_core.mission_result import MissionResult
from swarm_core.swarm_health import SwarmHealth


def _apply_region(brains: list[AgentBrain], value: RegionResult | Phase2Step) -> RegionResult:
    """Eqs. 15-16 for every agent: one region for all, or each agent's own agreed centre (decentralized)."""
    if isinstance(value, RegionResult):
        batch_on_region(brains, value)
        return value
    if value.per_agent is None:
        batch_on_region(brains, value.region)
    else:
        r = value.region
        for b in brains:
            b.on_region(RegionResult(center=value.per_agent[b.agent_id], radius=r.radius, seq=r.seq, mode=r.mode))
    return value.region


class HeadlessMission:
    """Runs one mission of ``scenario`` with the roles in lockstep (see the module docstring)."""

    def __init__(self, scenario: Scenario, seed: int | None = None, record_every: int = 1,
                 network: NetworkSpec | None = None, faults: Sequence[Fault] = ()) -> None:
        self.scenario = scenario
        self.params = scenario.params
        self.seed = int(scenario.seed if seed is None else seed)
        if record_every < 1:
            raise ConfigError("record_every", f"must be >= 1, got {record_every}", "record every step (1) or every k-th")
        self.record_every = int(record_every)
        #: the network model (seeded with the mission seed unless its spec names one); None = perfect
        self.network = network if network is not None and network.enabled else None
        if self.network is not None and self.params.plan_timing != "timed":
            self.params = self.params.replace(plan_timing="timed")  # the network runs the timed protocol
            self.scenario = dataclasses.replace(scenario, params=self.params)
        #: injected faults (swarm_core.faults); the step-timed proposed protocol only
        self.faults = list(faults)
        if self.faults and (self.params.plan_timing != "step" or self.params.strategy != "proposed"):
            raise ConfigError("--fault", "faults are injected into the step-timed proposed protocol only",
                              "drop --net / plan_timing / strategy settings when injecting faults")
        for f in self.faults:
            if f.target == "agent" and not 0 <= f.agent_id < scenario.n_agents:
                raise ConfigError(f"--fault {f.spec}", f"agent {f.agent_id} is not one of 0..{scenario.n_agents - 1}",
                                  "name a 0-based agent id of this swarm")

    def run(self, progress: Any = None, on_step: Callable[[int, MissionPhase], None] | None = None) -> MissionResult:
        """Fly the mission; ``progress`` is a :class:`~swarm_core.progress.Progress`-like object or None.

        Under ``plan_timing = "timed"`` (always with a network model) :func:`swarm_core.mission_timed.run_timed`
        flies it; else the step-timed loop below (the paper's protocol)."""
        if self.params.plan_timing == "timed":
            from swarm_core.mission_timed import run_timed

            model = None
            if self.network is not None:
                model = NetworkModel(self.network.seeded(self.seed))
            return run_timed(self, model, progress=progress, on_step=on_step)
        wall0 = time.perf_counter()
        s, p = self.scenario, self.params
        n = s.n_agents
        world = WorldModel(s, self.seed)
        central = CentralPlanner(s, self.seed)
        brains = [AgentBrain(i, p) for i in range(n)]
        schedule = Schedule.of(p)
        phase1 = Phase1Schedule.of(p)
        coord = make_coordinator(s, self.seed)
        health = SwarmHealth(n, p.dt, self.faults, p.master_timeout, p.agent_timeout)
        term: Term | None = None  # the designation in force
        claimed: Term | None = None  # a successor's claim not yet in force
        former_masters: set[int] = set()
        master_id = -1
        next_plan_step = -1
        phase = MissionPhase.PLANNING
        failure = ""
        plan: Phase1Plan | None = None
        region: RegionResult | None = None
        pending: list[tuple[int, str, Any]] = []  # (step it takes effect, kind, value)
        goals_seq = load_seq = master_term = 0  # plans in force (the sim's status seqs)
        load_center: np.ndarray | None = None
        arrival_decided = False
        t_formed = t_arrived = None
        transport_start_step = -1
        regions_log: list[tuple[int, float, float, int, int]] = []
        mode_counts: dict[str, int] = {}
        max_steps = int(math.ceil(p.max_time / p.dt))
        rec_t, rec_pos, rec_goal, rec_phase, rec_region = [], [], [], [], []
        nan_goals = np.full((n, 2), np.nan)
        target = s.target

        k = 0
        while True:
            # 1. plans from step k-1 (or later, with coordination delay) take effect now; the phase
            # follows from the plans in force
            due = [(kind, value) for at, kind, value in pending if at <= k]
            pending = [item for item in pending if item[0] > k]
            for kind, value in due:
                if kind == "goals":
                    for b in brains:
                        b.set_goal(value.goals[b.agent_id], center=value.center)
                    world.goals = value.goals.copy()
                    goals_seq = 1
                elif kind == "region":
                    region = _apply_region(brains, value)
                    world.goals = np.array([b.goal for b in brains])
                elif kind == "load":
                    load_center, load_seq = value, 1
                elif kind == "master":  # the master's term (proposed), or None: Phase 2 starts (baselines)
                    master_id, master_term = (value.master_id, value.number) if value is not None else (-1, 1)
                    term, claimed = value, None
                elif kind == "arrived":
                    arrival_decided = True
            new_phase = phase_in_force(phase, goals_seq, load_seq, master_term, arrival_decided)
            if new_phase == MissionPhase.TRANSPORTING and phase != MissionPhase.TRANSPORTING:
                transport_start_step = next_plan_step = k
                assert load_center is not None  # the load (seq 1) is in force in TRANSPORTING
                world.load_object(load_center, exclude=sorted(health.lost))  # on the formation from k_d + 1
            phase = new_phase
            world.phase = phase
            if phase.ended:
                break
            if k >= max_steps:
                phase, failure = MissionPhase.FAILED, timeout_reason(p.max_time)
                break
            # faults due before step k, lockstep liveness, agent loss, failover (mission_faults)
            fs = None
            if health.any_fault:
                fs = begin_fault_step(health, world, k, phase, p, term, claimed is not None,
                                      planner_in_charge(master_term, master_id).is_central, former_masters)
                if fs.failure:
                    phase, failure = MissionPhase.FAILED, fs.failure
                    break
            # 2. sense at p(t_k) (every step, as the agents do in the ROS system); a silent agent scans nothing
            ranges, points = world.sense()
            positions = world.positions
            if not health.all_act:
                rows = health.acting()
                points = scan_points(positions[rows], ranges[rows], world.beta[rows], p.sensor_range)
            # 3. Eq. 1 commands with the goals in force at step k; a silent robot is carried by the object
            # or stands (WorldModel.passive_velocities)
            v = batch_commands(brains, positions)
            if fs is not None:
                if fs.loss is not None and fs.loss.action is LossAction.REPLAN:
                    # the central node plans again from step-k data (begin_fault_step failed the mission
                    # if it is gone): the acting agents' scans, the live agents' poses, the lost ones standing
                    live = health.live()
                    try:
                        plan = plan_replan(central, positions, points, live)
                    except (NoFreeCircle, NoClearPaths) as exc:
                        phase, failure = MissionPhase.FAILED, planning_failure_reason(exc)
                        break
                    apply_replan(brains, world, plan, live, positions)
                    pending = [item for item in pending if item[1] not in ("goals", "region", "load", "master")]
                    phase1 = Phase1Schedule.of(p)
                    phase1.planned(k)
                    load_seq, load_center = 0, None
                    region = central.first_region()  # the Phase 1 circle in force moves with the goals
                    phase = world.phase = phase_after_replan(phase)
                    regions_log.append((1, plan.center[0], plan.center[1], region_mode_code("initial"), k))
                if fs.claim is not None:
                    claimed = fs.claim
                    assert region is not None  # a term is in force: so is a region
                    coord.take_over(claimed, region)
                    pending.append((k + 1, "master", claimed))
                    next_plan_step = claimed.first_step  # the successor plans when it is in charge, then every period
            # 4. the planner in charge decides from step-k data (the strategy says at what cost)
            coord.every_step(k)
            central_in_charge = (planner_in_charge(master_term, master_id).is_central if coord.has_master
                                 else master_term < 1)  # baselines: no master, Phase 2 once started
            if central_in_charge and health.central_dead:
                pass  # a dead central node decides nothing (begin_fault_step fails the mission once it is silent)
            elif central_in_charge:
                health.planner_acked(k)
                action = phase1.action(k)
                if action is CentralAction.PLAN:
                    try:
                        plan = central.plan(positions, points)
                    except NoFreeCircle as exc:
                        phase, failure = MissionPhase.FAILED, planning_failure_reason(exc)
                        break
                    phase1.planned(k)
                    at = k + 1 + coord.phase1("plan", k, positions)
                    pending += [(at, "goals", plan), (at, "region", central.first_region())]
                    regions_log.append((1, plan.center[0], plan.center[1], region_mode_code("initial"), k))
                elif action is CentralAction.AWAIT_FORMATION:
                    if central.formation_converged(positions[health.live()]):
                        assert plan is not None  # AWAIT_FORMATION follows PLAN
                        t_formed = world.t
                        delay = coord.phase1("load", k, positions)
                        phase1.loaded(k + delay)  # the hold starts when the load is in force
                        pending.append((k + 1 + delay, "load", plan.center.copy()))
                elif action is CentralAction.DESIGNATE:
                    first = coord.start_phase2(k, central, lost=health.lost)
                    phase1.designated(k)
                    pending.append((k + 1 + coord.phase1("start", k, positions), "master", first))
                if coord.failure:
                    phase, failure = MissionPhase.FAILED, coord.failure
                    break
            else:
                st = world.object_status()
                mode = region.mode if region is not None else None
                if schedule.arrived(mode, distance_to_target(target, st.center, None, positions)):
                    t_arrived = world.t
                    pending.append((k + 1, "arrived", True))
                elif not health.acts(master_id):
                    if k == next_plan_step:  # a silent master misses its plan step; the cadence goes on
                        next_plan_step = schedule.next_plan_step(k, 0)
                elif k == next_plan_step:
                    decision = coord.phase2(k, positions, ranges, points)
                    new_region = decision.region
                    if decision.failure:
                        phase, failure = MissionPhase.FAILED, decision.failure
                        break
                    mode_counts[new_region.mode] = mode_counts.get(new_region.mode, 0) + 1
                    regions_log.append((new_region.seq, new_region.center[0], new_region.center[1],
                                        region_mode_code(new_region.mode), k))
                    if schedule.region_blocked(new_region.mode):
                        phase, failure = MissionPhase.FAILED, blocked_reason(new_region.seq, self.params.strategy)
                        break
                    next_plan_step = schedule.next_plan_step(k, decision.delay)
                    pending.append((k + 1 + decision.delay, "region", decision))
            if k % self.record_every == 0:
                rec_t.append(world.t)
                rec_pos.append(positions.copy())
                rec_goal.append(world.goals.copy() if world.goals is not None else nan_goals)
                rec_phase.append(int(phase))
                rec_region.append(region.seq if region is not None else 0)
            if not central_in_charge and health.acts(master_id):
                health.planner_acked(k)
            if not health.all_act:
                v = world.passive_velocities(v, [i for i in range(n) if not health.acts(i)])
            health.commanded(k)
            # 5. integrate to t_{k+1}
            world.step(v)
            k += 1
            st = world.object_status()
            if st.broken:
                phase, failure = MissionPhase.FAILED, broken_reason(st.reason)
            elif world.collisions:
                m = world.metrics
                phase, failure = MissionPhase.FAILED, collision_reason(m.obstacle_collision_agents,
                                                                       m.agent_collision_pairs, world.t)
            if progress is not None and (k % 20 == 0 or phase == MissionPhase.FAILED):
                dist = distance_to_target(target, st.center if st.loaded else None,
                                          plan.center if plan is not None else None, positions)
                progress.update(world.t, phase.label, dist, schedule.eta_s(phase, dist))
            if on_step is not None:
                on_step(k, phase)
            if phase == MissionPhase.FAILED:
                break
        # final sample
        rec_t.append(world.t)
        rec_pos.append(world.positions.copy())
        rec_goal.append(world.goals.copy() if world.goals is not None else nan_goals)
        rec_phase.append(int(phase))
        rec_region.append(region.seq if region is not None else 0)
        wall = time.perf_counter() - wall0
        if progress is not None:
            progress.close()
        trajectories = self._trajectories(rec_t, rec_pos, rec_goal, rec_phase, rec_region, regions_log)
        summary = self._summary(world, phase, failure, plan, master_id, t_formed, transport_start_step,
                                t_arrived, mode_counts, wall, trajectories)
        summary["strategy"] = coord.name
        summary["coordination"] = coord.summary(world.t)
        summary.update(health.summary())
        summary["master_term"] = term.number if term is not None else 0
        return MissionResult(summary=summary, trajectories=trajectories)

    def _trajectories(self, rec_t: list[float], rec_pos: list[np.ndarray], rec_goal: list[np.ndarray],
                      rec_phase: list[int], rec_region: list[int],
                      regions_log: list[tuple[int, float, float, int, int]]) -> dict[str, np.ndarray]:
        """The ``trajectories.npz`` arrays from the per-step records."""
        s = self.scenario
        return {
            "t": np.asarray(rec_t),
            "positions": np.asarray(rec_pos),
            "goals": np.asarray(rec_goal),
            "phase": np.asarray(rec_phase, dtype=np.int8),
            "region_seq": np.asarray(rec_region, dtype=np.int32),
            "regions": np.asarray(regions_log, dtype=np.float64).reshape(-1, 5),  # seq, x, y, mode code, step
            "obstacles_flat": np.vstack(s.obstacles) if s.obstacles else np.zeros((0, 2)),
            "obstacle_sizes": np.asarray([len(o) for o in s.obstacles], dtype=np.int32),
            "bounds": s.bounds,
            "footprint": s.footprint_local,
            "target": s.target,
        }

    def _summary(self, world: WorldModel, phase: MissionPhase, failure: str, plan: Phase1Plan | None, master_id: int,
                 t_formed: float | None, transport_start_step: int, t_arrived: float | None,
                 mode_counts: dict[str, int], wall: float, traj: dict[str, np.ndarray]) -> dict[str, Any]:
        p, s = self.params, self.scenario
        ws = world.summary()
        t_transport = transport_start_step * p.dt if transport_start_step >= 0 else None
        arrived = phase == MissionPhase.ARRIVED
        arr = world.metrics.arrays()
        ph = arr["phase"]
        in_p2 = ph == int(MissionPhase.TRANSPORTING)
        e_p2 = arr["goal_error"][in_p2]
        es_p2 = arr["shape_error"][in_p2]
        e_p1 = arr["goal_error"][ph == int(MissionPhase.FORMING)]
        t_p1 = arr["t"][ph == int(MissionPhase.FORMING)]
        conv = convergence_time(t_p1, e_p1, p.convergence_tol) if e_p1.size else None
        sim_time = world.t
        out = {
            "scenario": s.name,
            "agents": s.n_agents,
            "seed": self.seed,
            "reached_target": arrived,
            "final_phase": phase.label,
            "object_broken": ws["object_broken"],
            "object_broken_reason": ws["object_broken_reason"],
            "failure_reason": failure,
            "phase1_time_s": t_transport,
            "phase1_forming_time_s": t_formed,
            "phase1_goal_error_convergence_s": conv,
            "phase2_time_s": (t_arrived - t_transport) if (arrived and t_arrived is not None and t_transport is not None) else None,
            "total_time_s": t_arrived if arrived else None,
            "sim_time_s": sim_time,
            "steps": ws["steps"],
            "max_strain": ws["max_strain"],
            "max_speed_spread": ws["max_speed_spread"],
            "max_support_offset": ws["max_support_offset"],
            "max_accel": ws["max_accel"],
            "break_criterion": p.break_criterion,
            "plan_timing": p.plan_timing,
            "network": None,
            "collisions": ws["collisions"],
            "agents_hit_obstacle": ws["agents_hit_obstacle"],
            "agent_pairs_in_contact": ws["agent_pairs_in_contact"],
            "min_clearance": ws["min_clearance"],
            "object_min_clearance": ws["object_min_clearance"],
            "mean_formation_error_phase2": float(np.mean(e_p2)) if e_p2.size else None,
            "max_formation_error_phase2": float(np.max(e_p2)) if e_p2.size else None,
            "mean_shape_error_phase2": float(np.mean(es_p2)) if es_p2.size else None,
            "max_shape_error_phase2": float(np.max(es_p2)) if es_p2.size else None,
            "distance_per_agent": ws["distance_per_agent"],
            "master_id": master_id,
            "matching": p.matching,
            "phase1_center": plan.center.tolist() if plan is not None else None,
            "chosen_segments": list(plan.chosen_segments) if plan is not None else None,
            "segment_counts": list(plan.segment_counts) if plan is not None else None,
            "regions": int(traj["regions"].shape[0]),
            "region_modes": mode_counts,
            "wall_time_s": wall,
            "real_time_factor": (sim_time / wall) if wall > 0 else None,
            "params": p.to_dict(),
            "scenario_def": scenario_to_dict(s),
        }
        return out

