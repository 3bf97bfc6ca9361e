#!/usr/bin/env python3
"""Sweep the network model: loss x delay, several seeds, headless missions in parallel processes.

    scripts/network_sweep.py [--scenario narrow_corners] [--agents 10] [--seeds 5]
                             [--loss 0,0.05,0.1,0.2,0.3] [--delay 0,0.05,0.1,0.2] [--jitter-ratio 0.5]
                             [--bandwidth BPS] [--jobs 2] [--out runs/network_sweep] [--quick]

Every cell (loss p, mean delay d, jitter ``d * jitter_ratio`` on every inter-robot link and topic
class, swarm_core.network.spec) is flown headless (``HeadlessMission``, timed plans, sim time) for
seeds 1..S, the network model seeded with the mission seed. Writes into ``--out``:

* ``sweep.csv`` and ``sweep.md``: per cell the success rate, the worst support (pad) offset from
  the object's rigid fit (mm), the mean total time and its excess over the cell without faults,
  the plans' lead, the messages lost / sent, and the failure reasons (a failure is a reason and a
  stop, never a silent drift);
* ``sweep_success.png`` and ``sweep_offset.png``: heat maps of the success rate and of the worst
  pad offset (mm) over the grid;
* ``sweep.json``: every run's figures.

A progress line counts finished runs. Exit 0 when the sweep ran (whatever the cells' outcomes), 2
on bad input. ``--quick``: open_field, N = 4, loss {0, 0.2} x delay {0, 0.1}, one seed (the test suite
runs it).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src" / "swarm_core") not in sys.path:
    sys.path.insert(0, str(ROOT / "src" / "swarm_core"))

from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.mission import HeadlessMission  # noqa: E402
from swarm_core.network import NetworkSpec  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402


def cell_spec(loss: float, delay: float, jitter_ratio: float, seed: int, bandwidth: float = 0.0) -> NetworkSpec:
    """The same loss, delay, jitter and bandwidth cap (bit/s, 0 = none) on every topic class."""
    return NetworkSpec.from_dict({"loss": loss, "delay": delay, "jitter": delay * jitter_ratio, "seed": seed,
                                  "bandwidth": bandwidth})


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """One headless mission of the grid (runs in a worker process)."""
    t0 = time.perf_counter()
    s = load_scenario(job["scenario"], n_agents=job["agents"], seed=job["seed"], overrides={"plan_timing": "timed"})
    spec = cell_spec(job["loss"], job["delay"], job["jitter_ratio"], job["seed"], job.get("bandwidth", 0.0))
    m = HeadlessMission(s, network=spec).run().summary
    tot = (m.get("network") or {}).get("counts", {}).get("total", {})
    return {**job, "arrived": bool(m["reached_target"]), "failure_reason": m["failure_reason"],
            "total_time_s": m["total_time_s"], "max_support_offset_m": m["max_support_offset"],
            "max_strain": m["max_strain"], "max_speed_spread": m["max_speed_spread"], "plan_lead_s": m.get("plan_lead_s"),
            "sent": tot.get("sent", 0), "lost": tot.get("lost", 0), "wall_s": time.perf_counter() - t0}


def floats(text: str, name: str) -> list[float]:
    try:
        out = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"--{name}", f"expected comma-separated numbers, got {text!r}", f"write e.g. --{name} 0,0.1") from None
    if not out:
        raise ConfigError(f"--{name}", "is empty", f"write e.g. --{name} 0,0.1")
    return out


def summarise(runs: list[dict[str, Any]], losses: list[float], delays: list[float]) -> list[dict[str, Any]]:
    """One row per cell (loss, delay) with the figures named in the module docstring."""
    base = [r["total_time_s"] for r in runs if r["loss"] == 0 and r["delay"] == 0 and r["arrived"]]
    base_t = sum(base) / len(base) if base else None
    rows = []
    for loss in losses:
        for delay in delays:
            cell = [r for r in runs if r["loss"] == loss and r["delay"] == delay]
            ok = [r for r in cell if r["arrived"]]
            t = sum(r["total_time_s"] for r in ok) / len(ok) if ok else None
            reasons = sorted({r["failure_reason"].split(":")[0] + ": " + r["failure_reason"].split(":", 1)[-1].strip()[:60]
                              for r in cell if not r["arrived"]})
            rows.append({"loss": loss, "delay_s": delay, "runs": len(cell), "success_rate": len(ok) / len(cell) if cell else 0.0,
                         "worst_pad_offset_mm": 1000.0 * max(r["max_support_offset_m"] for r in cell) if cell else None,
                         "mean_total_time_s": t,
                         "time_excess_pct": (100.0 * (t / base_t - 1.0)) if (t is not None and base_t) else None,
                         "plan_lead_s": cell[0]["plan_lead_s"] if cell else None,
                         "lost_of_sent": f"{sum(r['lost'] for r in cell)}/{sum(r['sent'] for r in cell)}",
                         "failures": "; ".join(reasons)})
    return rows


def fmt(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def write_outputs(out: Path, runs: list[dict[str, Any]], rows: list[dict[str, Any]], losses: list[float],
                  delays: list[float], header: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps({"runs": runs, "cells": rows}, indent=2) + "\n")
    with open(out / "sweep.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = [header, "",
             "| loss | delay ms | runs | success | worst pad offset mm | mean total s | excess % | lead s | lost/sent | failures |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['loss']:.2f} | {1000 * r['delay_s']:.0f} | {r['runs']} | {100 * r['success_rate']:.0f} % | "
                     f"{fmt(r['worst_pad_offset_mm'], '.3f')} | {fmt(r['mean_total_time_s'])} | "
                     f"{fmt(r['time_excess_pct'], '.1f')} | {fmt(r['plan_lead_s'])} | {r['lost_of_sent']} | "
                     f"{r['failures'] or '-'} |")
    (out / "sweep.md").write_text("\n".join(lines) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    for key, title, fname, cmap in (("success_rate", "success rate", "sweep_success.png", "RdYlGn"),
                                    ("worst_pad_offset_mm", "worst pad offset (mm)", "sweep_offset.png", "viridis")):
        grid = np.array([[next(r[key] for r in rows if r["loss"] == lo and r["delay_s"] == d) for d in delays]
                         for lo in losses], dtype=float)
        fig, ax = plt.subplots(figsize=(1.4 * len(delays) + 2.5, 1.0 * len(losses) + 1.8))
        im = ax.imshow(grid, cmap=cmap, origin="lower", aspect="auto",
                       vmin=0.0 if key == "success_rate" else None, vmax=1.0 if key == "success_rate" else None)
        ax.set_xticks(range(len(delays)), [f"{1000 * d:.0f}" for d in delays])
        ax.set_yticks(range(len(losses)), [f"{100 * lo:.0f} %" for lo in losses])
        ax.set_xlabel("mean delay (ms), jitter = delay x ratio")
        ax.set_ylabel("loss per message")
        for i in range(len(losses)):
            for j in range(len(delays)):
                ax.text(j, i, f"{grid[i, j]:.2f}" if key == "success_rate" else f"{grid[i, j]:.3f}", ha="center",
                        va="center", color="black", fontsize=8,
                        bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none", "pad": 1.5})
        fig.colorbar(im, ax=ax)
        ax.set_title(f"{header.split(': ', 1)[-1].split(', jitter')[0]}\n{title}", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="narrow_corners")
    ap.add_argument("--agents", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=5, help="mission seeds 1..S per cell")
    ap.add_argument("--loss", default="0,0.05,0.1,0.2,0.3")
    ap.add_argument("--delay", default="0,0.05,0.1,0.2", help="mean one-way delays, s")
    ap.add_argument("--jitter-ratio", type=float, default=0.5, help="jitter = delay x ratio (half-width, s)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    ap.add_argument("--out", default="runs/network_sweep")
    ap.add_argument("--bandwidth", type=float, default=0.0,
                    help="bit/s cap on every link and class in every cell (0 = none; queued, swarm_core.network.model)")
    ap.add_argument("--quick", action="store_true", help="a 2 x 2 grid on open_field, N = 4, one seed")
    args = ap.parse_args(argv)
    try:
        if args.quick:
            args.scenario, args.agents, args.seeds, args.loss, args.delay = "open_field", 4, 1, "0,0.2", "0,0.1"
        losses, delays = floats(args.loss, "loss"), floats(args.delay, "delay")
        if args.seeds < 1 or args.jobs < 1:
            raise ConfigError("--seeds/--jobs", "must be >= 1", "pass --seeds 5 --jobs 2")
        cell_spec(0.0, 0.0, 0.0, 1, args.bandwidth)
        for lo in losses:
            cell_spec(lo, 0.0, 0.0, 1)
        for d in delays:
            cell_spec(0.0, d, args.jitter_ratio, 1)
        load_scenario(args.scenario, n_agents=args.agents)
    except ConfigError as exc:
        print(f"network_sweep.py: {exc}", file=sys.stderr)
        return 2
    jobs = [{"scenario": args.scenario, "agents": args.agents, "seed": s, "loss": lo, "delay": d,
             "jitter_ratio": args.jitter_ratio, "bandwidth": args.bandwidth} for lo in losses for d in delays for s in range(1, args.seeds + 1)]
    runs: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    try:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = [pool.submit(run_one, j) for j in jobs]
            for fut in as_completed(futures):
                runs.append(fut.result())
                r = runs[-1]
                print(f"[{len(runs)}/{len(jobs)}] loss {r['loss']:.2f} delay {1000 * r['delay']:.0f} ms seed {r['seed']}: "
                      f"{'arrived' if r['arrived'] else 'FAILED (' + r['failure_reason'] + ')'}, "
                      f"pad offset {1000 * r['max_support_offset_m']:.3f} mm ({time.perf_counter() - t0:.0f} s)",
                      flush=True)
    except KeyboardInterrupt:
        print("network_sweep.py: interrupted", file=sys.stderr)
        return 130
    runs.sort(key=lambda r: (r["loss"], r["delay"], r["seed"]))
    rows = summarise(runs, losses, delays)
    header = (f"# Network sweep: {args.scenario}, N = {args.agents}, seeds 1..{args.seeds}, "
              f"jitter = {args.jitter_ratio:g} x delay"
              f"{f', bandwidth cap {args.bandwidth:g} bit/s per link' if args.bandwidth else ''}, headless (sim time)")
    out = Path(args.out)
    write_outputs(out, runs, rows, losses, delays, header)
    print((out / "sweep.md").read_text())
    print(f"wrote {out}/sweep.md, sweep.csv, sweep.json, sweep_success.png, sweep_offset.png "
          f"({time.perf_counter() - t0:.0f} s wall, {args.jobs} jobs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
