#!/usr/bin/env python3
"""How fast the full ROS system can run in real time with the object intact (issue 7 part 3).

    scripts/realtime_sweep.py [--rates 1,2,4] [--runs 3] [--loads idle,busy] [--scenario narrow_corners]
                              [--agents 10] [--agents-per-process K] [--out DIR] [--timeout 900] [--set key=value ...]
                              [--net none --net loss=0.1,delay=0.05,jitter=0.02 ...] [--quick]

For every load and every rate it flies ``--runs`` missions with ``scripts/launch_swarm.py --rate R``
one after the other (never two at once: the machine is shared), each into its own directory, and
reads back per run: the outcome and failure reason (``summary.json``), the sim's real-time factor,
the largest support offset from the object's rigid motion and what the robots ran on (world_sim's
last log lines: periods on a fresh command, on a predicted trajectory sample because the command was
late, the worst lag in periods). ``busy`` keeps one core busy for the whole run with a process that
spins (pinned to core 0 where affinity can be set; killed by its PID after the run). Every run
records ``uptime`` (load averages) before it starts. It prints a table (rate, load, runs, arrived,
broken, other failures, max support offset, real-time factor, late share) and writes
``realtime_sweep.json`` beside the runs. ``--net SPEC`` (repeatable; ``none`` = the perfect network,
the default) flies every rate and load once per network spec (``launch_swarm.py --net``), so the
table compares the total time with and without the network model run for run.

``--quick`` (used by the test suite): one run of the short open-ground mission
(``config/scenarios/short_field.yaml``, N = 4, about 31 s of sim time) at rate 2 with one core kept
busy. Exit status: 0 when every run arrived with the object intact, 1 otherwise, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src" / "swarm_core") not in sys.path:
    sys.path.insert(0, str(ROOT / "src" / "swarm_core"))
LAUNCHER = ROOT / "scripts" / "launch_swarm.py"
QUICK_SCENARIO = ROOT / "config" / "scenarios" / "short_field.yaml"
LOADS = ("idle", "busy")
_FOLLOWER = re.compile(r"command trajectories: (\d+) robot periods on a fresh command, (\d+) on a predicted sample.*?"
                       r"worst lag per robot \(periods\): \[([0-9, ]*)\]; max support offset ([0-9.]+) mm")
_MISSION = re.compile(r"mission (?:arrived|failed) at t = ([0-9.]+) s .*?([0-9.]+)x real time")


def uptime() -> str:
    """``uptime``'s line (load averages over 1, 5, 15 min), or /proc/loadavg."""
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "loadavg " + Path("/proc/loadavg").read_text().strip()


#: ``--net`` value for the perfect network (no model).
NO_NET = "none"


def busy_core() -> subprocess.Popen:
    """A process spinning on one core (core 0 where affinity can be set); the caller kills it by PID."""
    code = "import os\ntry:\n    os.sched_setaffinity(0, {0})\nexcept OSError:\n    pass\nwhile True:\n    pass\n"
    return subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def follower_figures(world_sim_log: Path) -> dict[str, Any]:
    """What world_sim logged at the end: fresh / predicted periods, worst lag, max support offset (mm)."""
    text = world_sim_log.read_text(errors="replace") if world_sim_log.is_file() else ""
    out: dict[str, Any] = {"fresh": None, "predicted": None, "max_lag_periods": None, "max_support_offset_mm": None,
                           "sim_real_time_factor": None}
    m = _FOLLOWER.search(text)
    if m:
        lags = [int(x) for x in m.group(3).split(",") if x.strip()]
        out.update(fresh=int(m.group(1)), predicted=int(m.group(2)), max_lag_periods=max(lags, default=0),
                   max_support_offset_mm=float(m.group(4)))
    m = _MISSION.search(text)
    if m:
        out["sim_real_time_factor"] = float(m.group(2))
    return out


def run_one(rate: float, load: str, index: int, args: argparse.Namespace, out: Path,
            net: str = NO_NET) -> dict[str, Any]:
    """One launcher run at ``rate`` under ``load`` over network ``net`` (:data:`NO_NET`: none); its row."""
    cmd = [sys.executable, str(LAUNCHER), "--no-progress", "--rate", f"{rate:g}", "--scenario", args.scenario,
           "--agents", str(args.agents), "--seed", str(args.seed), "--out", str(out),
           "--agents-per-process", str(args.agents_per_process)]
    if net != NO_NET:
        cmd += ["--net", net]
    for item in args.set:
        cmd += ["--set", item]
    load_before = uptime()
    busy = busy_core() if load == "busy" else None
    t0 = time.monotonic()
    out.parent.mkdir(parents=True, exist_ok=True)
    log_path = out.parent / f"{out.name}.launcher.log"
    try:
        with open(log_path, "w") as log:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                    start_new_session=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
            try:
                code = proc.wait(timeout=args.timeout)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGTERM)  # the launcher stops its children and finalises the bag
                try:
                    code = proc.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    code = proc.wait()
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
    summary: dict[str, Any] = {}
    if (out / "summary.json").is_file():
        summary = json.loads((out / "summary.json").read_text())
    reason = str(summary.get("failure_reason") or ("" if summary else "no summary.json (see the launcher log)"))
    row = {"net": net, "rate": rate, "load": load, "run": index, "exit": code, "uptime_before": load_before,
           "agents_per_process": args.agents_per_process,
           "busy_pid": busy.pid if busy is not None else None,
           "outcome": summary.get("outcome", "no summary"), "arrived": bool(summary.get("reached_target")),
           "broken": bool(summary.get("object_broken")) or reason.startswith("object broken"),
           "failure_reason": reason, "total_time_s": summary.get("total_time_s"),
           "wall_s": round(time.monotonic() - t0, 1), "dir": str(out), **follower_figures(out / "logs" / "world_sim.log")}
    row["intact"] = row["arrived"] and not row["broken"]
    return row


def table(rows: list[dict[str, Any]]) -> str:
    """The markdown table: one line per (network, rate, load)."""
    lines = ["| network | rate | load | runs | arrived | broken | other failures | total s (arrived) | "
             "max support offset (mm) | sim x real time | late periods | load avg before (1 min) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    nets = list(dict.fromkeys(r.get("net", NO_NET) for r in rows))
    keys = sorted({(r.get("net", NO_NET), r["rate"], r["load"]) for r in rows},
                  key=lambda k: (nets.index(k[0]), LOADS.index(k[2]), k[1]))
    for net, rate, load in keys:
        cell = [r for r in rows if r.get("net", NO_NET) == net and r["rate"] == rate and r["load"] == load]
        times = sorted(float(r["total_time_s"]) for r in cell if r["intact"] and r["total_time_s"] is not None)
        total = (f"{times[0]:.2f}-{times[-1]:.2f}" if len(times) > 1 else f"{times[0]:.2f}") if times else "-"
        offsets = [r["max_support_offset_mm"] for r in cell if r["max_support_offset_mm"] is not None]
        rtf = [r["sim_real_time_factor"] for r in cell if r["sim_real_time_factor"] is not None]
        fresh = sum(r["fresh"] or 0 for r in cell)
        late = sum(r["predicted"] or 0 for r in cell)
        loads = [re.search(r"load average: ([0-9.]+)", r["uptime_before"]) for r in cell]
        la = "/".join(m.group(1) for m in loads if m) or "?"
        other = sum(not r["arrived"] and not r["broken"] for r in cell)
        worst = f"{max(offsets):.2f}" if offsets else "?"
        speed = f"{min(rtf):.2f}-{max(rtf):.2f}" if rtf else "?"
        share = f"{100.0 * late / (fresh + late):.1f} %" if fresh + late else "?"
        lines.append(f"| {net} | {rate:g} | {load} | {len(cell)} | {sum(r['intact'] for r in cell)} | "
                     f"{sum(r['broken'] for r in cell)} | {other} | {total} | {worst} | {speed} | {share} | {la} |")
    return "\n".join(lines)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rates", default="1,2,4", help="comma-separated real-time factors (> 0)")
    ap.add_argument("--runs", type=int, default=3, help="runs per rate and load")
    ap.add_argument("--loads", default="idle,busy", help=f"comma-separated, of: {', '.join(LOADS)}")
    ap.add_argument("--scenario", default="narrow_corners")
    ap.add_argument("--agents", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--agents-per-process", type=int, default=1, metavar="K",
                    help="agents per process (launch_swarm.py --agents-per-process; 5 at N = 10: 2 agent_group processes)")
    ap.add_argument("--set", action="append", default=[], help="a Params override for every run (key=value)")
    ap.add_argument("--timeout", type=float, default=900.0, help="wall s per run before it is stopped")
    ap.add_argument("--out", default="", help="output directory (default runs/realtime_sweep_<UTC time>)")
    ap.add_argument("--net", action="append", default=[], metavar="SPEC",
                    help=f"a network spec to fly every cell over (launch_swarm.py --net; repeatable; "
                         f"'{NO_NET}' = the perfect network, the default)")
    ap.add_argument("--quick", action="store_true", help="one short run at rate 2, one core busy (tests)")
    args = ap.parse_args(argv)
    args.net_list = list(dict.fromkeys(args.net or [NO_NET]))
    from swarm_core.errors import ConfigError  # noqa: PLC0415
    from swarm_core.network import parse_net  # noqa: PLC0415
    for spec in args.net_list:
        try:
            if spec != NO_NET:
                parse_net(spec, where="--net")
        except ConfigError as exc:
            ap.exit(2, f"realtime_sweep.py: {exc}\n")
    if args.quick:
        args.rates, args.runs, args.loads = "2", 1, "busy"
        args.scenario, args.agents, args.timeout = str(QUICK_SCENARIO), 4, 240.0
    try:
        args.rate_list = [float(x) for x in args.rates.split(",") if x.strip()]
    except ValueError:
        ap.exit(2, f"realtime_sweep.py: --rates {args.rates!r}: not numbers. Fix: pass e.g. --rates 1,2,4\n")
    if not args.rate_list or any(not r > 0 for r in args.rate_list):
        ap.exit(2, f"realtime_sweep.py: --rates {args.rates!r}: every rate must be > 0. Fix: pass e.g. --rates 1,2,4\n")
    args.load_list = [x.strip() for x in args.loads.split(",") if x.strip()]
    if not args.load_list or any(x not in LOADS for x in args.load_list):
        ap.exit(2, f"realtime_sweep.py: --loads {args.loads!r}: use {', '.join(LOADS)}. Fix: pass e.g. --loads idle,busy\n")
    if args.runs < 1:
        ap.exit(2, f"realtime_sweep.py: --runs {args.runs}: must be >= 1. Fix: pass --runs 3\n")
    if args.agents_per_process < 1:
        ap.exit(2, f"realtime_sweep.py: --agents-per-process {args.agents_per_process}: must be >= 1. "
                   "Fix: pass --agents-per-process 1 (or 5)\n")
    return args


def _save(root: Path, args: argparse.Namespace, rows: list[dict[str, Any]]) -> None:
    (root / "realtime_sweep.json").write_text(json.dumps({"args": dict(vars(args)), "rows": rows}, indent=1,
                                                         default=str))


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d_%H%M%S")
    root = Path(args.out) if args.out else ROOT / "runs" / f"realtime_sweep_{stamp}"
    root.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    try:
        for load in args.load_list:
            for rate in args.rate_list:
                for k in range(args.runs):
                    for n_i, net in enumerate(args.net_list):  # with and without the network, run for run
                        tag = "" if net == NO_NET else f"_net{n_i}"
                        row = run_one(rate, load, k, args, root / f"rate{rate:g}_{load}_{k}{tag}", net)
                        rows.append(row)
                        _save(root, args, rows)  # after every run: an interrupted sweep keeps what it measured
                        off = row["max_support_offset_mm"]
                        print(f"{'' if net == NO_NET else net + ' '}rate {rate:g} {load} run {k}: {row['outcome']}"
                              f"{' (' + row['failure_reason'] + ')' if row['failure_reason'] else ''}, max support offset "
                              f"{'?' if off is None else f'{off:.1f}'} mm, sim {row['sim_real_time_factor']}x real time, "
                              f"{row['wall_s']} s wall; before: {row['uptime_before']}", flush=True)
    except KeyboardInterrupt:
        print("realtime_sweep.py: interrupted; the table has the runs done so far", file=sys.stderr)
    _save(root, args, rows)
    print(table(rows))
    print(f"wrote {root / 'realtime_sweep.json'}")
    return 0 if rows and all(r["intact"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
