"""summary.json of a ROS run, computed from its recorded bag (ROS-free: numpy + swarm_core.report_data).

The figures use the definitions of :class:`swarm_core.mission.HeadlessMission` so a lockstep ROS
run and a headless run of the same seed can be compared key by key:

* ``phase1_time_s``: sim time of the first step whose status is TRANSPORTING (k_d + 1);
* ``total_time_s``: the step in which the sim decided the arrival = the last TRANSPORTING status
  (the final ARRIVED status is one step later, after that step was integrated);
* ``phase2_time_s``: their difference; ``phase1_forming_time_s``: the last FORMING step (k_c);
* ``max_strain`` / ``max_speed_spread``: maxima over every ``/swarm/object`` message;
* ``collisions`` / ``min_clearance``: from the final ``/swarm/status``;
* ``mean_formation_error_phase2``: mean over the integrated TRANSPORTING steps k of
  ``E = mean_i ||p_i(t_{k+1}) - Omega_i(k)||`` (poses after the step, goals in force during it),
  as ``swarm_core.metrics`` records it.

Units: metres, seconds (sim time); frame ``world``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from swarm_core.report_data import (ARRIVED, FAILED, FORMING, PHASE_NAMES, REPORT_TOPICS, TRANSPORTING, RunData,
                                   open_bag, run_data_from_messages)

#: The keys every summary.json has (the headless runner's), in order.
HEADLESS_KEYS = ("scenario", "agents", "seed", "reached_target", "object_broken", "failure_reason", "phase1_time_s",
                 "phase2_time_s", "total_time_s", "max_strain", "collisions", "min_clearance",
                 "mean_formation_error_phase2")


def _finite(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def summary_from_run(run: RunData, dt: float) -> dict[str, Any]:
    """The headless runner's summary keys (plus a few more) from a recorded run; ``dt`` in s."""
    steps = np.rint(run.status_t / dt).astype(np.int64) if run.status_t.size else np.zeros(0, dtype=np.int64)
    final = int(run.phase[-1]) if run.phase.size else -1
    arrived = final == ARRIVED
    tr = np.flatnonzero(run.phase == TRANSPORTING)
    fo = np.flatnonzero(run.phase == FORMING)
    t_transport = float(steps[tr[0]] * dt) if tr.size else None
    t_arrived = float(steps[tr[-1]] * dt) if (tr.size and arrived) else None
    t_formed = float(steps[fo[-1]] * dt) if fo.size else None
    loaded = run.loaded
    strain = run.strain[loaded] if loaded.size else np.zeros(0)
    spread = run.speed_spread[loaded] if loaded.size else np.zeros(0)
    return {
        "scenario": run.scenario,
        "agents": run.n_agents,
        "seed": run.seed,
        "reached_target": bool(arrived),
        "final_phase": PHASE_NAMES[final] if 0 <= final < len(PHASE_NAMES) else "unknown",
        "object_broken": bool(run.broken.any()) if run.broken.size else False,
        "object_broken_reason": run.broken_reason,
        "failure_reason": run.failure_reason if final == FAILED else ("" if arrived else
                                                                      (run.failure_reason or "mission did not end")),
        "phase1_time_s": t_transport,
        "phase1_forming_time_s": t_formed,
        "phase2_time_s": (t_arrived - t_transport) if (t_arrived is not None and t_transport is not None) else None,
        "total_time_s": t_arrived,
        "sim_time_s": float(steps[-1] * dt) if steps.size else 0.0,
        "steps": int(steps[-1]) if steps.size else 0,
        "max_strain": float(strain.max()) if strain.size else 0.0,
        "max_speed_spread": float(spread.max()) if spread.size else 0.0,
        "collisions": int(run.collisions[-1]) if run.collisions.size else 0,
        "min_clearance": _finite(run.min_clearance[-1]) if run.min_clearance.size else None,
        "mean_formation_error_phase2": _formation_error_phase2(run, steps, dt),
        "master_id": run.master_id,
        "regions": len(run.regions),
    }


def _formation_error_phase2(run: RunData, steps: np.ndarray, dt: float) -> float | None:
    """Mean of E over the TRANSPORTING steps that were integrated (see the module docstring)."""
    if not run.goal_plans or run.pose_t.size == 0 or steps.size == 0:
        return None
    pose_step = {int(s): i for i, s in enumerate(np.rint(run.pose_t / dt).astype(np.int64))}
    plans = {p.seq: p for p in run.goal_plans}
    regions = run.region_by_seq()
    last: dict[int, int] = {}
    for i, s in enumerate(steps):
        last[int(s)] = i  # the last status of a step (a failure may repeat a step's stamp)
    errors = []
    for k, i in sorted(last.items()):
        if run.phase[i] != TRANSPORTING or (k + 1) not in pose_step:
            continue
        plan = plans.get(int(run.goals_seq[i]))
        if plan is None:
            continue
        r = int(run.region_seq[i])
        shift = regions[r].center - plan.center if r in regions else np.zeros(2)
        d = run.positions[pose_step[k + 1]] - (plan.goals + shift)
        errors.append(float(np.mean(np.hypot(d[:, 0], d[:, 1]))))
    return float(np.mean(errors)) if errors else None


def summary_from_bag(path: str | Path, dt: float) -> dict[str, Any]:
    """Read the bag at ``path`` (run dir, bag dir or .mcap) and summarise it; raises BagError.

    A bag without poses (the mission failed before the clock started, e.g. a discovery timeout)
    still gives its final status and failure reason.
    """
    source = open_bag(path)
    present = [t for t in REPORT_TOPICS if t in source.topics]
    msgs = ((raw.topic, raw.log_time_ns * 1e-9, dec) for raw, dec in source.iter_decoded(present))
    return summary_from_run(run_data_from_messages(msgs, source=str(source.path)), dt)
