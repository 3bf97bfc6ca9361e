"""``scripts/experiment.py --ros``: a chosen subset of the sweep through the full multi-process system.

Every run of the subset is flown twice, one after the other (never two ROS runs at once):

1. headless, :class:`swarm_core.mission.HeadlessMission` (the figures ``results.csv`` holds);
2. through ``scripts/launch_swarm.py`` in lockstep (``--rate 0``, one ``agent_node`` process per
   agent), which writes ``<out>/ros/<key>/summary.json`` from its bag.

and the two summaries are compared (:func:`compare`). Tolerance, as ``test/test_ros_e2e.py``:
lockstep ROS and headless follow the same timing model, so outcome, failure reason, object state,
collisions, step and region counts and the master must be *equal*, the times (``phase1_time_s``,
``phase2_time_s``, ``total_time_s``, s) equal to 1e-9 s, ``max_strain`` to a relative 1e-9 and the
mean Phase 2 formation error to 1e-9 m (the bag-side mean sums in another order). Traffic both runs
count (:data:`COUNTER_KEYS`) must be equal too: for ``centralized`` the goals the central node sent
(the bag's ``/robot_<i>/goal`` messages vs the headless ledger's ``central_messages``, N per period);
for ``decentralized`` the agents' neighbour messages (the bag's ``/robot_<i>/flood`` and
``/robot_<i>/consensus`` messages, one per receiver, vs the ledger's ``messages``). A mission the ROS
nodes do not run is refused before anything starts, with the nodes' own ConfigError
(:func:`swarm_core.strategies.check_ros_supported`).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]

#: The subset ``--ros`` flies when the command line does not choose one (a short run, about 1 min
#: of lockstep on an idle machine).
ROS_DEFAULTS = {"strategies": "proposed", "agents": "4", "seeds": "1", "scenarios": "open_field"}
#: Keys that must be equal in both summaries.
EQUAL_KEYS = ("reached_target", "object_broken", "failure_reason", "collisions", "steps", "regions", "master_id")
#: Keys equal to ``TIME_TOL`` s.
TIME_KEYS = ("phase1_time_s", "phase2_time_s", "total_time_s")
TIME_TOL = 1e-9
#: (key, relative tolerance, absolute tolerance) for the float figures.
FLOAT_KEYS = (("max_strain", 1e-9, 1e-12), ("mean_formation_error_phase2", 0.0, 1e-9))
#: (ROS summary key, headless ``coordination`` key, the strategies it applies to): counters equal in both.
COUNTER_KEYS = (("agent_goal_messages", "central_messages", ("centralized",)),
                ("neighbour_messages", "messages", ("decentralized",)))


def check_supported(specs: list[dict]) -> None:
    """ConfigError (the ROS nodes' own) for the first spec the ROS nodes would refuse."""
    from swarm_core.scenario import load_scenario  # noqa: PLC0415
    from swarm_core.strategies import check_ros_supported  # noqa: PLC0415

    seen: set[tuple[str, str]] = set()
    for spec in specs:
        if (spec["strategy"], spec["scenario"]) in seen:
            continue
        seen.add((spec["strategy"], spec["scenario"]))
        s = load_scenario(spec["scenario"], n_agents=spec["agents"],
                          overrides=dict(spec["overrides"], strategy=spec["strategy"]))
        check_ros_supported(s.params)


def headless_summary(spec: dict) -> dict[str, Any]:
    """The headless summary of ``spec`` (every step recorded, as the ROS bag is)."""
    from swarm_core.mission import HeadlessMission  # noqa: PLC0415
    from swarm_core.scenario import load_scenario  # noqa: PLC0415

    seed = None if spec["seed"] == "world" else int(spec["seed"])
    s = load_scenario(spec["scenario"], n_agents=spec["agents"], seed=seed,
                      overrides=dict(spec["overrides"], strategy=spec["strategy"]))
    return HeadlessMission(s).run().summary


def launcher_argv(spec: dict, out: Path, domain_id: int | None) -> list[str]:
    """The ``scripts/launch_swarm.py`` command line of ``spec`` (lockstep, one process per agent)."""
    seed = -1 if spec["seed"] == "world" else int(spec["seed"])
    argv = [sys.executable, str(ROOT / "scripts" / "launch_swarm.py"), "--no-progress", "--scenario", spec["scenario"],
            "--agents", str(spec["agents"]), "--seed", str(seed), "--rate", "0", "--out", str(out),
            "--agents-per-process", "1", "--set", f"strategy={spec['strategy']}"]
    if domain_id is not None:
        argv += ["--domain-id", str(domain_id)]
    for k, v in spec["overrides"].items():
        argv += ["--set", f"{k}={json.dumps(v)}"]
    return argv


def ros_summary(spec: dict, out: Path, domain_id: int | None, timeout_s: float) -> tuple[int | None, dict | None]:
    """Fly ``spec`` through the launcher into ``out`` (emptied first); (exit status, summary or None).

    The launcher runs in this process's group, so a Ctrl-C at the terminal reaches both; on
    KeyboardInterrupt (Ctrl-C or SIGTERM to this process) it is sent SIGINT too, and waited for (it
    stops every node and writes its summary), then the interrupt goes on.
    """
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    with open(out.parent / (out.name + ".launcher.txt"), "wb") as log:
        proc = subprocess.Popen(launcher_argv(spec, out, domain_id), env=env, stdin=subprocess.DEVNULL,
                                stdout=log, stderr=subprocess.STDOUT)
        try:
            code: int | None = proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=120)
            code = None
        except KeyboardInterrupt:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=120)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            raise
    path = out / "summary.json"
    if not path.is_file():
        return code, None
    with open(path, encoding="utf-8") as fh:
        return code, json.load(fh)


def compare(head: dict[str, Any], ros: dict[str, Any]) -> list[str]:
    """Every way ``ros`` differs from ``head`` beyond the tolerances of the module docstring ([] = agree)."""
    diffs = []
    for key in EQUAL_KEYS:
        if ros.get(key) != head.get(key):
            diffs.append(f"{key}: ROS {ros.get(key)!r} vs headless {head.get(key)!r}")
    for key in TIME_KEYS:
        a, b = ros.get(key), head.get(key)
        if (a is None) != (b is None) or (a is not None and b is not None and abs(a - b) > TIME_TOL):
            diffs.append(f"{key}: ROS {a!r} vs headless {b!r}")
    for key, rel, ab in FLOAT_KEYS:
        a, b = ros.get(key), head.get(key)
        if (a is None) != (b is None) or (a is not None and b is not None
                                          and not math.isclose(a, b, rel_tol=rel, abs_tol=ab)):
            diffs.append(f"{key}: ROS {a!r} vs headless {b!r}")
    for key, head_key, strategies in COUNTER_KEYS:
        if head.get("strategy") in strategies:
            a, b = ros.get(key), (head.get("coordination") or {}).get(head_key)
            if a is None or a != b:
                diffs.append(f"{key}: ROS {a!r} vs headless coordination.{head_key} {b!r}")
    return diffs


def _fmt(v: Any) -> str:
    return "-" if v is None else f"{v:.2f}"


def run(specs: list[dict], out: Path, domain_id: int | None, run_key: Callable[[dict], str],
        timeout_s: float = 3600.0) -> tuple[list[dict], str]:
    """Fly every spec headless then through ROS; (rows, the markdown table). Progress on stderr.
    ``run_key``: a run's file name (``experiment.run_key``, passed in so this module does not import its caller)."""
    rows = []
    t0 = time.perf_counter()
    for i, spec in enumerate(specs, 1):
        label = f"{spec['strategy']} {spec['scenario']} N={spec['agents']} s={spec['seed']}"
        print(f"[experiment --ros] {i}/{len(specs)} {label}: headless ...", file=sys.stderr, flush=True)
        head = headless_summary(spec)
        print(f"[experiment --ros] {i}/{len(specs)} {label}: ROS lockstep ...", file=sys.stderr, flush=True)
        t_ros = time.perf_counter()
        code, ros = ros_summary(spec, out / "ros" / run_key(spec), domain_id, timeout_s)
        wall = time.perf_counter() - t_ros
        if ros is None:
            diffs = [f"launcher exited {code} without a summary (log: {out / 'ros' / (run_key(spec) + '.launcher.txt')})"]
        else:
            diffs = compare(head, ros)
        dt = None if ros is None or ros.get("total_time_s") is None or head.get("total_time_s") is None \
            else abs(ros["total_time_s"] - head["total_time_s"])
        rows.append({"strategy": spec["strategy"], "scenario": spec["scenario"], "agents": spec["agents"],
                     "seed": head["seed"], "headless_outcome": "arrived" if head["reached_target"] else "failed",
                     "ros_outcome": None if ros is None else ("arrived" if ros["reached_target"] else "failed"),
                     "headless_total_s": head["total_time_s"], "ros_total_s": None if ros is None else ros["total_time_s"],
                     "abs_diff_total_s": dt, "steps": head["steps"], "launcher_exit": code,
                     "ros_wall_s": wall, "agree": not diffs, "differences": diffs})
        print(f"[experiment --ros] {i}/{len(specs)} {label}: {'agree' if not diffs else 'DIFFER'} "
              f"(ROS {wall:.0f} s wall, {time.perf_counter() - t0:.0f} s so far)", file=sys.stderr, flush=True)
    lines = ["| strategy | scenario | N | seed | headless | ROS lockstep | total headless (s) | total ROS (s) | "
             "abs diff (s) | steps | ROS wall (s) | agree |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d = "-" if r["abs_diff_total_s"] is None else f"{r['abs_diff_total_s']:.1e}"
        lines.append(f"| {r['strategy']} | {r['scenario']} | {r['agents']} | {r['seed']} | {r['headless_outcome']} | "
                     f"{r['ros_outcome'] or '-'} | {_fmt(r['headless_total_s'])} | {_fmt(r['ros_total_s'])} | {d} | "
                     f"{r['steps']} | {r['ros_wall_s']:.0f} | {'yes' if r['agree'] else 'NO'} |")
    for r in rows:
        for d in r["differences"]:
            lines.append(f"\n- {r['strategy']} {r['scenario']} N={r['agents']} s={r['seed']}: {d}")
    text = "\n".join(lines) + (f"\n\nTolerance: outcome, reason, object, collisions, steps, regions and master equal; "
                               f"times to {TIME_TOL:g} s; max_strain relative 1e-9; centralized: goals sent by the centre equal; "
                               "decentralized: neighbour messages equal.\n")
    return rows, text
