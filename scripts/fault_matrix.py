#!/usr/bin/env python3
"""The fault matrix of issue 11: each case flown with its faults, one table row per run.

    scripts/fault_matrix.py [--quick] [--ros] [--cases 2,5,7] [--json out.json]

Cases: no fault; master killed early / mid / late in Phase 2; master killed twice; master frozen
2 s; one agent killed in Phase 1; one agent killed in Phase 2; central killed in Phase 1. Full:
``narrow_corners``, N = 10, seed 1 (the default mission). ``--quick``: ``open_field``, N = 6,
seed 1, target (40, 40), the times scaled to its shorter mission. Headless always
(:class:`swarm_core.mission.HeadlessMission` with the faults); ``--ros`` also flies every case
through ``scripts/launch_swarm.py --fault ...`` in lockstep (one run at a time) and says whether the
two agree (outcome, reason, events, total time to 1e-9). ``--cases``: only these cases (1-based
numbers in the order above, comma-separated); the fault-free run is flown headless anyway for the
"vs fault-free" column.

Columns: outcome, failure reason (cut), detection delay (sim s: each failover's, then each agent
loss's), object intact, total time and its difference to the fault-free run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "swarm_core"))

from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.faults import parse_faults  # noqa: E402
from swarm_core.mission import HeadlessMission  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402

FULL: dict[str, Any] = {"scenario": "narrow_corners", "agents": 10, "overrides": {}, "cases": [
    ("no fault", []),
    ("master killed early in Phase 2", ["kill:master@15"]),
    ("master killed mid Phase 2", ["kill:master@60"]),
    ("master killed late in Phase 2", ["kill:master@120"]),
    ("master killed twice", ["kill:master@40", "kill:master@90"]),
    ("master frozen 2 s", ["freeze:master@40+2"]),
    ("agent killed in Phase 1", ["kill:agent=3@5"]),
    ("agent killed in Phase 2", ["kill:agent=3@60"]),
    ("central killed in Phase 1", ["kill:central@5"]),
]}
QUICK: dict[str, Any] = {"scenario": "open_field", "agents": 6, "overrides": {"target": [40, 40]}, "cases": [
    ("no fault", []),
    ("master killed early in Phase 2", ["kill:master@18"]),
    ("master killed mid Phase 2", ["kill:master@30"]),
    ("master killed late in Phase 2", ["kill:master@50"]),
    ("master killed twice", ["kill:master@20", "kill:master@35"]),
    ("master frozen 2 s", ["freeze:master@25+2"]),
    ("agent killed in Phase 1", ["kill:agent=3@5"]),
    ("agent killed in Phase 2", ["kill:agent=3@30"]),
    ("central killed in Phase 1", ["kill:central@5"]),
]}


def headless(matrix: dict[str, Any], faults: list[str]) -> dict[str, Any]:
    scen = load_scenario(matrix["scenario"], n_agents=matrix["agents"], seed=1, overrides=matrix["overrides"] or None)
    return HeadlessMission(scen, seed=1, faults=parse_faults(faults, matrix["agents"])).run().summary


def ros(matrix: dict[str, Any], faults: list[str], out: Path) -> dict[str, Any]:
    args = [sys.executable, str(ROOT / "scripts" / "launch_swarm.py"), "--no-progress", "--scenario",
            matrix["scenario"], "--agents", str(matrix["agents"]), "--seed", "1", "--rate", "0", "--out", str(out),
            "--agents-per-process", "1"]
    for f in faults:
        args += ["--fault", f]
    for k, v in matrix["overrides"].items():
        args += ["--set", f"{k}={json.dumps(v)}"]
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    subprocess.run(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=3600, check=False)
    path = out / "summary.json"
    return json.loads(path.read_text()) if path.is_file() else {"failure_reason": "no summary", "events": []}


def row(case: str, faults: list[str], s: dict[str, Any], base: float | None) -> dict[str, Any]:
    delays = [f["detection_delay_s"] for f in s.get("failovers", [])] + \
        [a["detection_delay_s"] for a in s.get("agents_lost", [])]
    total = s.get("total_time_s")
    return {"case": case, "faults": " ".join(faults) or "-", "outcome": "arrived" if s.get("reached_target") else "FAILED",
            "reason": (s.get("failure_reason") or "-"), "detection_s": delays,
            "terms": s.get("master_term"), "object_intact": not s.get("object_broken", False), "total_s": total,
            "vs_fault_free_s": (total - base) if (total is not None and base is not None) else None}


def agree(a: dict[str, Any], b: dict[str, Any]) -> bool:
    ta, tb = a.get("total_time_s"), b.get("total_time_s")
    same_t = (ta is None and tb is None) or (ta is not None and tb is not None and abs(ta - tb) <= 1e-9)
    strip = lambda evs: [{k: v for k, v in e.items() if k != "resume_step"} for e in evs]  # noqa: E731
    return bool(same_t and a.get("reached_target") == b.get("reached_target")
                and a.get("failure_reason") == b.get("failure_reason")
                and strip(a.get("events", [])) == strip(b.get("events", [])))


def fmt(r: dict[str, Any], width: int) -> str:
    t = "-" if r["total_s"] is None else f"{r['total_s']:.2f}"
    d = "-" if r["vs_fault_free_s"] is None else f"{r['vs_fault_free_s']:+.2f}"
    det = ", ".join(f"{x:.2f}" for x in r["detection_s"]) or "-"
    reason = r["reason"] if len(r["reason"]) <= width else r["reason"][:width - 3] + "..."
    extra = f" | {r['agree']}" if "agree" in r else ""
    return (f"| {r['case']} | {r['faults']} | {r['outcome']} | {reason} | {det} | {r['terms']} | "
            f"{'yes' if r['object_intact'] else 'NO'} | {t} | {d}{extra} |")


def pick_cases(cases: list[tuple[str, list[str]]], spec: str | None) -> list[tuple[str, list[str]]]:
    """The cases ``spec`` names (``"2,5,7"``: 1-based numbers), all for None; ConfigError for a bad number."""
    if spec is None:
        return list(cases)
    out = []
    for part in (x.strip() for x in spec.split(",")):
        if not part.isdigit() or not 1 <= int(part) <= len(cases):
            raise ConfigError("--cases", f"'{part}' is not a case number 1..{len(cases)}",
                              "pass numbers from the case list, e.g. --cases 3,5")
        out.append(cases[int(part) - 1])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="open_field N = 6, near target (about 1 min headless)")
    ap.add_argument("--ros", action="store_true", help="also fly every case through ROS lockstep (slow)")
    ap.add_argument("--cases", help="only these cases: 1-based numbers, comma-separated (default: all)")
    ap.add_argument("--json", help="write the rows here too")
    ap.add_argument("--reason-width", type=int, default=90, help="cut reasons to this many characters")
    args = ap.parse_args(argv)
    matrix = QUICK if args.quick else FULL
    rows: list[dict[str, Any]] = []
    try:
        cases = pick_cases(matrix["cases"], args.cases)
        base = None
        if not any(not faults for _case, faults in cases):
            base = headless(matrix, []).get("total_time_s")
        for case, faults in cases:
            s = headless(matrix, faults)
            if not faults:
                base = s.get("total_time_s")
            r = {**row(case, faults, s, base), "runner": "headless"}
            if args.ros:
                with tempfile.TemporaryDirectory(prefix="fault_matrix_") as tmp:
                    rs = ros(matrix, faults, Path(tmp) / "run")
                rr = {**row(case, faults, rs, base), "runner": "ros"}
                r["agree"] = rr["agree"] = "agree" if agree(s, rs) else "DIFFER"
                rows += [r, rr]
            else:
                rows.append(r)
            print(f"fault_matrix: {case}: {r['outcome']}", file=sys.stderr)
    except ConfigError as exc:
        print(f"fault_matrix.py: {exc}", file=sys.stderr)
        return 2
    head = "| case | faults | outcome | reason | detection delay (sim s) | final term | object intact | total (s) | vs fault-free (s)"
    print(f"{matrix['scenario']}, N = {matrix['agents']}, seed 1{', ' + str(matrix['overrides']) if matrix['overrides'] else ''}")
    print(head + (" | headless vs ROS |" if args.ros else " |"))
    print("|" + "---|" * (10 if args.ros else 9))
    for r in rows:
        label = dict(r, case=f"{r['case']} ({r['runner']})") if args.ros else r
        print(fmt(label, args.reason_width))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
