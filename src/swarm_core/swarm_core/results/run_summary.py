"""The mission summary of a recorded run, computed from its bag (ROS-free: numpy + swarm_core.results.report_data).

The one implementation behind the launcher's ``summary.json`` (``scripts/launch_swarm.py``) and the
report's "from the bag" column (``scripts/report.py``), so the two agree by construction. It
stands above :mod:`swarm_core.results.report_data` (it reads a :class:`RunData`; report_data knows nothing
of summaries). The figures use the definitions of
:class:`swarm_core.mission.HeadlessMission`, so a lockstep ROS run and a headless run of the same
seed can be compared key by key. Step ``k`` is the status stamp divided by ``dt`` (rounded):

* ``phase1_time_s``: sim time of the first step whose status is TRANSPORTING (k_d + 1);
* ``total_time_s``: the step in which the sim decided the arrival = the last TRANSPORTING status
  (the final ARRIVED status is one step later, after that step was integrated); ``None`` unless
  the target was reached;
* ``phase2_time_s``: their difference; ``phase1_forming_time_s``: the last FORMING step (k_c);
* ``max_strain`` / ``max_speed_spread`` / ``max_support_offset`` (m) / ``max_accel`` (m/s^2): maxima
  over the ``/swarm/object`` messages with the object loaded (0 when it never was; the last two None
  in a bag recorded before ObjectState carried them);
* ``collisions`` / ``min_clearance``: from the final ``/swarm/status``;
* ``regions``: the planning circles: the regions the run accepted (a ``/swarm/region`` sample marked on
  ``/swarm/rejections`` is not counted) plus one per Phase 1 re-plan (``/swarm/goals`` seq >= 2, whose
  centre is the new Phase 1 circle), as the headless runner logs them; ``rejected``: ``{topic: {reason: count}}`` of the marked
  samples (reasons: :data:`swarm_core.admission.REASONS`);
* ``mean_formation_error_phase2`` / ``mean_shape_error_phase2``: means over the integrated
  TRANSPORTING steps k of ``E = mean_i ||p_i(t_{k+1}) - Omega_i(k)||`` and of E_s with the same
  poses and goals (poses after the step, goals in force during it), as ``swarm_core.metrics``
  records them; E_s over at most ``max_shape_steps`` evenly spaced steps (pairs grow as N^2).

``dt`` (s) is the scenario's step; when it is not given it is the smallest gap between distinct
status stamps (every lockstep or real-time step publishes one status).

Units: metres, seconds (sim time); frame ``world``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from swarm_core.timed_plan import CirclePath

from swarm_core.results.report_data import (ARRIVED, FAILED, FORMING, REPORT_TOPICS, TRANSPORTING, RunData, open_bag,
                                            region_shift, run_data_from_messages)
from swarm_core.swarm_health import summary_from_events
from swarm_core.vocabulary import PHASE_NAMES

#: The keys every summary.json has (the headless runner's), in order.
HEADLESS_KEYS = ("scenario", "agents", "seed", "reached_target", "object_broken", "failure_reason", "phase1_time_s",
                 "phase2_time_s", "total_time_s", "max_strain", "collisions", "min_clearance",
                 "mean_formation_error_phase2")


def _loaded_max(values: np.ndarray, loaded: np.ndarray) -> float | None:
    """The largest of ``values`` over the /swarm/object messages with the object loaded (0 when it never
    was); None for a bag whose ObjectState does not carry the field (recorded before it existed)."""
    v = values[loaded] if (loaded.size and values.size == loaded.size) else np.zeros(0)
    if v.size and np.isnan(v).all():
        return None
    return float(np.nanmax(v)) if v.size else 0.0


def _finite(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def infer_dt(status_t: np.ndarray) -> float | None:
    """The smallest gap (s) between distinct status stamps, ``None`` with fewer than two.

    Stamps are whole nanoseconds, so the gap is rounded to one: a scenario ``dt`` of 0.05 s comes
    back as exactly ``0.05``."""
    gaps = np.diff(np.unique(np.rint(np.asarray(status_t, dtype=np.float64) * 1e9)))
    gaps = gaps[gaps > 0]
    return float(gaps.min()) / 1e9 if gaps.size else None


def rejected_counts(run: RunData) -> dict[str, dict[str, int]]:
    """``{topic: {reason: count}}`` of the command samples the run rejected (``/swarm/rejections``),
    topics and reasons sorted; ``{}`` when none was."""
    counts: dict[str, dict[str, int]] = {}
    for r in run.rejections:
        by_reason = counts.setdefault(r.topic, {})
        by_reason[r.reason] = by_reason.get(r.reason, 0) + 1
    return {t: dict(sorted(counts[t].items())) for t in sorted(counts)}


def summary_from_run(run: RunData, dt: float | None = None, max_shape_steps: int = 2000) -> dict[str, Any]:
    """The headless runner's summary keys (plus a few more) from a recorded run; ``dt`` in s."""
    if dt is None:
        dt = infer_dt(run.status_t)
    if dt is not None and run.status_t.size:
        steps = np.rint(run.status_t / dt).astype(np.int64)
        times = steps * dt
    else:  # at most one distinct status stamp: no step was integrated
        steps = np.zeros(run.status_t.size, dtype=np.int64)
        times = np.asarray(run.status_t, dtype=np.float64)
    final = int(run.phase[-1]) if run.phase.size else -1
    arrived = final == ARRIVED
    tr = np.flatnonzero(run.phase == TRANSPORTING)
    fo = np.flatnonzero(run.phase == FORMING)
    t_transport = float(times[tr[0]]) if tr.size else None
    t_arrived = float(times[tr[-1]]) if (tr.size and arrived) else None
    t_formed = float(times[fo[-1]]) if fo.size else None
    loaded = run.loaded
    strain = run.strain[loaded] if loaded.size else np.zeros(0)
    spread = run.speed_spread[loaded] if loaded.size else np.zeros(0)
    reason = ""
    if not arrived:
        reason = run.failure_reason or run.broken_reason or ("" if final == FAILED else "mission did not end")
    e_p2, es_p2 = _formation_errors_phase2(run, steps, dt, max_shape_steps)
    dist = run.distance_travelled()
    return {
        "scenario": run.scenario,
        "agents": run.n_agents,
        "seed": run.seed,
        "reached_target": bool(arrived),
        "final_phase": PHASE_NAMES[final] if 0 <= final < len(PHASE_NAMES) else "unknown",
        "object_broken": bool(run.broken.any()) if run.broken.size else False,
        "object_broken_reason": run.broken_reason,
        "failure_reason": reason,
        "phase1_time_s": t_transport,
        "phase1_forming_time_s": t_formed,
        "phase2_time_s": (t_arrived - t_transport) if (t_arrived is not None and t_transport is not None) else None,
        "total_time_s": t_arrived,
        "sim_time_s": float(times[-1]) if times.size else run.end_time,
        "steps": int(steps[-1]) if steps.size else 0,
        "max_strain": float(strain.max()) if strain.size else 0.0,
        "max_speed_spread": float(spread.max()) if spread.size else 0.0,
        "max_support_offset": _loaded_max(run.support_offset, loaded),
        "max_accel": _loaded_max(run.accel, loaded),
        "collisions": int(run.collisions[-1]) if run.collisions.size else 0,
        "min_clearance": _finite(run.min_clearance[-1]) if run.min_clearance.size else None,
        "mean_formation_error_phase2": e_p2,
        "mean_shape_error_phase2": es_p2,
        "master_id": run.master_id,
        "regions": len(run.regions) + len({p.seq for p in run.goal_plans if p.seq >= 2}),
        "rejected": rejected_counts(run),
        **summary_from_events(run.events),
        "master_term": max((d.term for d in run.masters), default=0),
        "path_length_min": float(dist[-1].min()) if dist.size else None,
        "path_length_max": float(dist[-1].max()) if dist.size else None,
    }


def _formation_errors_phase2(run: RunData, steps: np.ndarray, dt: float | None,
                             max_shape_steps: int) -> tuple[float | None, float | None]:
    """Means of E and E_s over the TRANSPORTING steps that were integrated (see the module docstring)."""
    if dt is None or not run.goal_plans or run.pose_t.size == 0 or steps.size == 0:
        return None, None
    pose_step = {int(s): i for i, s in enumerate(np.rint(run.pose_t / dt).astype(np.int64))}
    plans = {p.seq: p for p in run.goal_plans}
    regions = run.region_by_seq()
    last: dict[int, int] = {}
    for i, s in enumerate(steps):
        last[int(s)] = i  # the last status of a step (a failure may repeat a step's stamp)
    pairs: list[tuple[np.ndarray, np.ndarray]] = []  # (p(t_{k+1}), Omega(k)) per TRANSPORTING step k
    timed = any(r.path for r in run.regions)  # timed plans: Omega_i(t) = Omega_i^0 + C(t) - O_c (timed_plan.py)
    paths: dict[int, CirclePath] = {}
    held: dict[int, int] = {}
    for k, i in sorted(last.items()):
        if run.phase[i] != TRANSPORTING or (k + 1) not in pose_step:
            continue
        plan = plans.get(int(run.goals_seq[i]))
        if plan is None:
            continue
        if timed:
            # the circle path of every plan named so far (what each agent holds when none was lost too late)
            path = paths.setdefault(plan.seq, CirclePath(plan.center))
            for seq in range(held.get(plan.seq, 1) + 1, int(run.region_seq[i]) + 1):
                if seq in regions and regions[seq].path:
                    path.hold(seq, regions[seq].path)
            held[plan.seq] = max(held.get(plan.seq, 1), int(run.region_seq[i]))
            pairs.append((run.positions[pose_step[k + 1]], plan.goals + path.offset_at(k * dt)))
            continue
        shift = region_shift(plan.center, regions.get(int(run.region_seq[i])))
        pairs.append((run.positions[pose_step[k + 1]], plan.goals + shift))
    return _pair_errors(pairs, max_shape_steps)


def _pair_errors(pairs: list[tuple[np.ndarray, np.ndarray]], max_shape_steps: int) -> tuple[float | None, float | None]:
    """Means of E and E_s over ``(p(t_{k+1}), Omega(k))`` pairs, ``(N, 2)`` m each."""
    if not pairs:
        return None, None
    errors = [float(np.mean(np.hypot(*(p - g).T))) for p, g in pairs]
    n = pairs[0][0].shape[0]
    shape = None
    if n >= 2:
        iu = np.triu_indices(n, 1)
        pick = np.unique(np.linspace(0, len(pairs) - 1, min(max_shape_steps, len(pairs))).round().astype(int))
        vals = []
        for j in pick:
            p, g = pairs[j]
            dp = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)[iu]
            dg = np.linalg.norm(g[:, None, :] - g[None, :, :], axis=2)[iu]
            vals.append(float(np.mean(np.abs(dp - dg))))
        shape = float(np.mean(vals))
    elif n == 1:
        shape = 0.0
    return float(np.mean(errors)), shape


#: The centralized strategy's per-agent goal topics, ``/robot_<i>/goal`` (swarm_msgs/AgentGoal).
AGENT_GOAL_TOPIC = re.compile(r"/robot_\d+/goal")


def summary_from_bag(path: str | Path, dt: float | None = None) -> dict[str, Any]:
    """Read the bag at ``path`` (run dir, bag dir or .mcap) and summarise it; raises BagError.

    A bag without poses (the mission failed before the clock started, e.g. a discovery timeout)
    still gives its final status and failure reason. A centralized run's bag also gives
    ``agent_goal_messages``: the goals the central node sent the agents (``/robot_<i>/goal``, one per
    agent per period), the headless ``coordination.central_messages`` of that strategy.
    """
    source = open_bag(path)
    present = [t for t in REPORT_TOPICS if t in source.topics]
    msgs = ((raw.topic, raw.log_time_ns * 1e-9, source.decode(raw)) for raw in source.iter_admitted(present))
    run = run_data_from_messages(msgs, source=str(source.path))
    out = summary_from_run(run, dt)
    goal_topics = sorted(t for t in source.topics if AGENT_GOAL_TOPIC.fullmatch(t))
    if goal_topics:
        out["agent_goal_messages"] = int(sum(source.topics[t].message_count for t in goal_topics))
    decision_topics = sorted(t for t in source.topics if DECISION_TOPIC.fullmatch(t))
    if decision_topics:
        out.update(_decentralized_figures(source, run, decision_topics, dt if dt is not None else infer_dt(run.status_t)))
    return out


#: The decentralized strategy's topics: each agent's decision (its step ack) and its rounds to its neighbours.
DECISION_TOPIC = re.compile(r"/robot_\d+/decision")
NEIGHBOUR_TOPIC = re.compile(r"/robot_\d+/(flood|consensus)")


def _decentralized_figures(source: Any, run: RunData, decision_topics: list[str], dt: float | None,
                           max_shape_steps: int = 2000) -> dict[str, Any]:
    """A decentralized run's bag: the goals and regions are the agents' decisions (``/robot_<i>/decision``, each
    agent's own goal from k + 1), not /swarm/goals and /swarm/region; so ``regions`` (the circles decided: the
    Phase 1 circle and every Phase 2 one), the Phase 2 formation errors (each agent against its own goal), and
    ``neighbour_messages``: the messages of the agents' rounds, one per receiver (``to``), the headless
    ``coordination.messages`` of that strategy."""
    n = run.n_agents
    goals: dict[int, np.ndarray] = {}
    regions = 0
    for _raw, msg in source.iter_decoded(decision_topics):
        row = goals.setdefault(int(msg.step), np.full((n, 2), np.nan))
        row[int(msg.agent_id)] = (msg.goal.x, msg.goal.y)
        regions = max(regions, int(msg.region_seq))
    sent = sum(len(msg.to) for _raw, msg in source.iter_decoded(sorted(t for t in source.topics
                                                                       if NEIGHBOUR_TOPIC.fullmatch(t))))
    out: dict[str, Any] = {"regions": regions, "neighbour_messages": int(sent), "master_id": -1}
    if dt is None or run.pose_t.size == 0 or run.status_t.size == 0:
        return out
    steps = np.rint(run.status_t / dt).astype(np.int64)
    pose_step = {int(k): i for i, k in enumerate(np.rint(run.pose_t / dt).astype(np.int64))}
    last: dict[int, int] = {}
    for i, k in enumerate(steps):
        last[int(k)] = i
    pairs = [(run.positions[pose_step[k + 1]], goals[k - 1]) for k, i in sorted(last.items())
             if run.phase[i] == TRANSPORTING and (k + 1) in pose_step and (k - 1) in goals]
    out["mean_formation_error_phase2"], out["mean_shape_error_phase2"] = _pair_errors(pairs, max_shape_steps)
    return out
