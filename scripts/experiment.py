#!/usr/bin/env python3
"""The paper's Table II as one command: strategies x N x seeds x scenarios, headless, in parallel.

    scripts/experiment.py [--strategies proposed,centralized,decentralized] [--agents 3,7,10]
                          [--seeds 10] [--scenarios nonconvex_hexagon,narrow_corners]
                          [--worlds 100] [--set msg_latency=0.02 ...] [--jobs 2] [--out runs/experiment]
                          [--quick] [--ros [--domain-id D]]

Every run is a :class:`swarm_core.mission.HeadlessMission` with ``strategy`` set (README
"Baselines"); runs go to worker processes (``--jobs``, default all cores) and each finished run is
kept as ``<out>/runs/<key>.json``, so a second call skips it (resumable; ``--set`` values and a hash of the
``swarm_core`` sources are part of the key, so runs made by other code are run again). ``--worlds K`` replaces the scenarios by the seeded random worlds ``random:1..K`` (one run
per world and strategy and N, with the world's own seed) and lists every failure with its reason.

Writes ``<out>/results.csv`` (one row a run), ``<out>/table2.md`` (the paper's Table II layout: per
strategy and N the median, IQR and min-max over the successful runs, the success rate, and the
paper's figures beside ours) and ``<out>/time_vs_n.png`` (+ ``success_random.png`` with --worlds),
and prints the table and the wall time. Times are sim seconds:

* ``convergence_time_s``: NOTES.md's definition with the goal-tracking error
  ``E(t) = mean_i ||p_i - Omega_i||`` and tolerance ``convergence_tol`` (0.01 m): the first t
  (from the start of the mission) after which E stays below the tolerance in Phase 1 (the formation
  has converged on its goals; ``phase1_goal_error_convergence_s`` of summary.json);
* ``total_time_s``: mission time until the object's centre is within ``arrival_tol`` of T.

The ``--worlds`` table ends with every failure (strategy, world, N, reason) and the distinct kinds of
failure (the reason up to its first ':') with their counts.

``--seeds world``: one run per scenario with the scenario's own seed (``random:19``: 19) instead of 1..K.

``--quick``: one seed, N = 3, nonconvex_hexagon, every strategy (a test calls it); with ``--worlds K``:
N = 3 over the K worlds.

``--ros``: the chosen runs (default: proposed, N = 4, open_field, seed 1) flown one at a time
headless and through ``scripts/launch_swarm.py`` in lockstep, compared (outcome, reason, steps,
times to 1e-9 s; :mod:`experiment_ros`), table printed and written to ``<out>/ros_check.md`` (+
``ros_check.json``). A strategy the ROS nodes do not run is refused with their ConfigError (exit 2).
Exit status 0 when every run finished (successful or not; with ``--ros``: and every run agreed, else 1),
2 on bad input, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import csv
import functools
import hashlib
import json
import math
import multiprocessing as mp
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, NoReturn

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(_ROOT, "src", "swarm_core"))
sys.path.insert(0, os.path.join(_ROOT, "scripts"))

import numpy as np  # noqa: E402

from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.params import STRATEGIES  # noqa: E402

#: Table II of the paper (s, min-max; 10 agents unless said; NOTES.md "Results to compare against").
PAPER = {"proposed": {3: (26, 35), 7: (55, 62), 10: (91, 100)},
         "centralized": {3: (20, 25), 7: (78, 92), 10: (124, 145)},
         "decentralized": {3: (49, 62), 7: (110, 123), 10: (152, 180)}}
PAPER_NAMES = {"proposed": "Proposed", "centralized": "Huzaefa et al. (centralized)",
               "decentralized": "Medina et al. (decentralized)"}
COLUMNS = ("strategy", "scenario", "agents", "seed", "outcome", "failure_reason", "phase1_time_s",
           "convergence_time_s", "total_time_s", "max_strain", "max_formation_error_phase2", "collisions",
           "messages", "bytes", "messages_per_agent_per_s", "bytes_per_agent_per_s", "rounds_per_step",
           "coordination_s_per_step", "coordination_time_s", "msg_latency_s", "comm_range", "wall_time_s")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"experiment.py: error: {message}. Fix: see --help\n")


def _ints(text: str, field: str) -> list[int]:
    try:
        out = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(field, f"expected comma-separated whole numbers, got {text!r}", "write e.g. 3,7,10") from None
    if not out or min(out) < 1:
        raise ConfigError(field, f"needs numbers >= 1, got {text!r}", "write e.g. 3,7,10")
    return out


@functools.lru_cache(maxsize=4)
def code_version(root: Path | None = None) -> str:
    """A hash of what a headless run's result depends on: every source file and scenario of
    ``swarm_core`` (``root``, default this checkout's; path and bytes). A cached run made by other code
    is not taken as done."""
    root = root or Path(__file__).resolve().parents[1] / "src" / "swarm_core" / "swarm_core"
    h = hashlib.sha1()
    for f in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".yaml") and p.is_file()):
        h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:10]


def run_key(spec: dict) -> str:
    """File name of a run: strategy, scenario, N, seed, a hash of the overrides and the code version
    (:func:`code_version`: a finished run is reused only by the code that made it)."""
    h = hashlib.sha1(json.dumps(spec["overrides"], sort_keys=True).encode()).hexdigest()[:8]
    scen = spec["scenario"].replace(":", "-").replace("/", "_")
    return f"{spec['strategy']}__{scen}__N{spec['agents']}__s{spec['seed']}__{h}__c{code_version()}"


def run_one(spec: dict) -> dict:
    """One headless mission -> one results row (never raises: a bad run is a row saying why)."""
    from swarm_core.mission import HeadlessMission  # noqa: PLC0415
    from swarm_core.scenario import load_scenario  # noqa: PLC0415

    row: dict[str, Any] = {c: None for c in COLUMNS}
    row.update(strategy=spec["strategy"], scenario=spec["scenario"], agents=spec["agents"], seed=spec["seed"])
    try:
        overrides = dict(spec["overrides"], strategy=spec["strategy"])
        seed = None if spec["seed"] == "world" else int(spec["seed"])
        s = load_scenario(spec["scenario"], n_agents=spec["agents"], seed=seed, overrides=overrides)
        m = HeadlessMission(s, record_every=50).run().summary
    except ConfigError as exc:
        row.update(outcome="config error", failure_reason=str(exc))
        return row
    c = m["coordination"]
    step = c["decisions"].get("step", {})
    ok = m["reached_target"] and not m["object_broken"] and m["collisions"] == 0
    row.update(outcome="arrived" if ok else "failed", failure_reason=m["failure_reason"] or "",
               seed=m["seed"], phase1_time_s=m["phase1_time_s"],
               convergence_time_s=m["phase1_goal_error_convergence_s"], total_time_s=m["total_time_s"],
               max_strain=m["max_strain"], max_formation_error_phase2=m["max_formation_error_phase2"],
               collisions=m["collisions"], messages=c["messages"], bytes=c["bytes"],
               messages_per_agent_per_s=c["messages_per_agent_per_s"], bytes_per_agent_per_s=c["bytes_per_agent_per_s"],
               rounds_per_step=step.get("rounds_mean"), coordination_s_per_step=step.get("coordination_s_mean"),
               coordination_time_s=c["coordination_time_s"], msg_latency_s=c["msg_latency_s"],
               comm_range=m["params"]["comm_range"], wall_time_s=m["wall_time_s"])
    return row


def _worker_init() -> None:
    """Workers leave Ctrl-C to the parent, which terminates the pool (no traceback per worker).

    SIGTERM goes back to its default (die at once): the parent's own handler (:func:`_sigterm`, inherited
    through fork) would raise KeyboardInterrupt in a worker at any point, also while it holds the pool's
    queue lock, and ``Pool.terminate`` at the end of every sweep SIGTERMs the workers. A worker dying
    that way with the lock held left the other one waiting on it forever and the sweep hung (seen in
    ``test_experiment_quick_writes_table2`` on the loaded 2-core machine: one worker a zombie, the other
    in futex_wait, the parent joining it).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _sigterm(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


def _run_and_store(args: tuple[dict, str]) -> dict:
    spec, path = args
    row = run_one(spec)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(row, fh)
    os.replace(tmp, path)
    return row


class Bar:
    """A one-line progress bar on stderr (plain lines when stderr is not a terminal)."""

    def __init__(self, total: int, done: int) -> None:
        self.total, self.done, self.t0 = total, done, time.perf_counter()
        self.ran = 0
        self.tty = sys.stderr.isatty()
        self._last = -1.0

    def step(self, label: str) -> None:
        self.done += 1
        self.ran += 1
        el = time.perf_counter() - self.t0
        eta = el / self.ran * (self.total - self.done)
        frac = self.done / max(self.total, 1)
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        line = f"[experiment] |{bar}| {self.done}/{self.total}  {el:5.0f} s  ETA {eta:4.0f} s  {label}"
        if self.tty:
            sys.stderr.write("\r" + line[:150].ljust(150))
            if self.done == self.total:
                sys.stderr.write("\n")
        elif el - self._last >= 5 or self.done == self.total:
            sys.stderr.write(line + "\n")
            self._last = el
        sys.stderr.flush()


def _stats(values: list[float]) -> dict | None:
    if not values:
        return None
    v = np.asarray(values, dtype=float)
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return {"median": med, "q1": q1, "q3": q3, "min": v.min(), "max": v.max(), "n": v.size}


def _cell(rows: list[dict], key: str) -> str:
    ok = [r for r in rows if r["outcome"] == "arrived"]
    st = _stats([r[key] for r in ok if r[key] is not None])
    rate = f"{len(ok)}/{len(rows)}"
    if st is None:
        return f"- ({rate} ok)"
    return (f"{st['median']:.1f} [{st['q1']:.1f}-{st['q3']:.1f}] ({st['min']:.1f}-{st['max']:.1f}) {rate}")


def table2(rows: list[dict], strategies: list[str], agents: list[int], scenarios: list[str]) -> str:
    """The Table II layout per scenario and time: median [IQR] (min-max) success; the paper's figures beside."""
    out = []
    heads = " | ".join(f"N = {n}" for n in agents)
    for key, title in (("total_time_s", "mission time to T (s)"),
                       ("convergence_time_s", "Phase 1 formation convergence, E < convergence_tol (s)")):
        for scen in scenarios:
            out.append(f"\n### {scen}: {title}\n")
            out.append(f"| strategy | {heads} |")
            out.append("|---|" + "---|" * len(agents))
            for strat in strategies:
                cells = [_cell([r for r in rows if r["strategy"] == strat and r["scenario"] == scen
                                and r["agents"] == n], key) for n in agents]
                out.append(f"| {strat} (ours) | " + " | ".join(cells) + " |")
            for strat in strategies:
                paper = PAPER.get(strat, {})
                cells = [f"{paper[n][0]}-{paper[n][1]}" if n in paper else "-" for n in agents]
                out.append(f"| {PAPER_NAMES.get(strat, strat)} (paper) | " + " | ".join(cells) + " |")
    costs = ["\n### coordination costs (median over all runs)\n",
             "| strategy | N | msgs/agent/s | bytes/agent/s | rounds per Phase 2 step | coordination s per step |",
             "|---|---|---|---|---|---|"]
    for strat in strategies:
        for n in agents:
            sel = [r for r in rows if r["strategy"] == strat and r["agents"] == n and r["messages"] is not None]
            if not sel:
                continue

            def med(k: str) -> float:
                v = [r[k] for r in sel if r[k] is not None]
                return float(np.median(v)) if v else math.nan
            costs.append(f"| {strat} | {n} | {med('messages_per_agent_per_s'):.2f} | {med('bytes_per_agent_per_s'):.0f} | "
                         f"{med('rounds_per_step'):.1f} | {med('coordination_s_per_step'):.3f} |")
    out += costs
    out.append("\nCells: median [IQR q1-q3] (min-max) over the successful runs, then successful/all. "
               "Success: target reached, object intact, no collision.")
    return "\n".join(out) + "\n"


def figures(rows: list[dict], strategies: list[str], agents: list[int], out: str, random_worlds: bool) -> list[str]:
    """time_vs_n.png (median and IQR per strategy, one panel a scenario) and, with random worlds, success_random.png."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    paths = []
    scenarios = sorted({r["scenario"] for r in rows}) if not random_worlds else ["random worlds"]
    fig, axes = plt.subplots(1, len(scenarios), figsize=(5 * len(scenarios), 4), squeeze=False)
    for ax, scen in zip(axes[0], scenarios):
        for k, strat in enumerate(strategies):
            med, lo, hi, xs = [], [], [], []
            for n in agents:
                v = [r["total_time_s"] for r in rows if r["strategy"] == strat and r["agents"] == n
                     and r["outcome"] == "arrived" and (random_worlds or r["scenario"] == scen)]
                st = _stats(v)
                if st:
                    xs.append(n + 0.15 * (k - 1))
                    med.append(st["median"])
                    lo.append(st["median"] - st["q1"])
                    hi.append(st["q3"] - st["median"])
            if xs:
                ax.errorbar(xs, med, yerr=[lo, hi], marker="o", capsize=3, label=strat)
        ax.set_title(scen)
        ax.set_xlabel("agents N")
        ax.set_ylabel("mission time to T (s), median and IQR")
        ax.set_xticks(agents)
        ax.legend()
    fig.tight_layout()
    p = os.path.join(out, "time_vs_n.png")
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    if random_worlds:
        fig, ax = plt.subplots(figsize=(6, 4))
        width = 0.8 / max(len(strategies), 1)
        for k, strat in enumerate(strategies):
            rates = []
            for n in agents:
                sel = [r for r in rows if r["strategy"] == strat and r["agents"] == n]
                rates.append(100.0 * sum(r["outcome"] == "arrived" for r in sel) / max(len(sel), 1))
            ax.bar(np.arange(len(agents)) + k * width, rates, width, label=strat)
        ax.set_xticks(np.arange(len(agents)) + width * (len(strategies) - 1) / 2, [f"N = {n}" for n in agents])
        ax.set_ylabel("success rate over random worlds (%)")
        ax.set_ylim(0, 105)
        ax.legend()
        fig.tight_layout()
        p = os.path.join(out, "success_random.png")
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def _main_ros(specs: list[dict], args: argparse.Namespace, wall0: float) -> int:
    """``--ros``: every spec headless and through ROS lockstep (:mod:`experiment_ros`); 0 when all agree, 1 if not."""
    import experiment_ros  # noqa: PLC0415

    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    print(f"experiment.py --ros: {len(specs)} runs, each headless then through scripts/launch_swarm.py --rate 0 "
          "(one at a time)", file=sys.stderr)
    signal.signal(signal.SIGTERM, _sigterm)
    try:
        rows, text = experiment_ros.run(specs, Path(out), args.domain_id, run_key)
    except KeyboardInterrupt:
        print("\nexperiment.py --ros: interrupted; the launcher stopped every node", file=sys.stderr)
        return 130
    wall = time.perf_counter() - wall0
    header = f"# Headless vs ROS lockstep\n\n{len(rows)} runs, wall {wall:.0f} s\n\n"
    with open(os.path.join(out, "ros_check.md"), "w", encoding="utf-8") as fh:
        fh.write(header + text)
    with open(os.path.join(out, "ros_check.json"), "w", encoding="utf-8") as fh:
        json.dump(rows, fh, indent=1)
    print(header + text)
    bad = sum(not r["agree"] for r in rows)
    print(f"wrote {os.path.join(out, 'ros_check.md')}, ros_check.json; {len(rows) - bad}/{len(rows)} agree; "
          f"wall time {wall:.1f} s")
    return 0 if bad == 0 else 1


def failure_kinds(rows: list[dict]) -> list[tuple[str, int]]:
    """The distinct failure kinds (reason text up to its first ':' or the outcome) and how often, most first."""
    counts: dict[str, int] = {}
    for r in rows:
        if r["outcome"] == "arrived":
            continue
        kind = (r["failure_reason"] or r["outcome"] or "?").split(":")[0].strip()
        counts[kind] = counts.get(kind, 0) + 1
    return sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strategies", help=f"comma-separated (default {','.join(STRATEGIES)}; --ros: proposed)")
    ap.add_argument("--agents", help="comma-separated N values (default 3,7,10; --ros: 4)")
    ap.add_argument("--seeds", help="number of seeds (1..K) per cell (default 10; --ros: 1), or 'world': each scenario's own seed")
    ap.add_argument("--scenarios", help="comma-separated (default nonconvex_hexagon,narrow_corners; --ros: open_field)")
    ap.add_argument("--worlds", type=int, default=0, help="sweep the random worlds random:1..K instead")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="parameter override for every run (repeatable), e.g. --set msg_latency=0.02")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=os.path.join("runs", "experiment"))
    ap.add_argument("--quick", action="store_true",
                    help="one seed, N = 3, nonconvex_hexagon (with --worlds K: N = 3 over the K worlds)")
    ap.add_argument("--ros", action="store_true",
                    help="fly the chosen runs headless and through ROS lockstep, one at a time, and compare")
    ap.add_argument("--domain-id", type=int, help="--ros: ROS_DOMAIN_ID for the launcher (default: its own choice)")
    args = ap.parse_args(argv)
    defaults = {"strategies": ",".join(STRATEGIES), "agents": "3,7,10", "seeds": "10",
                "scenarios": "nonconvex_hexagon,narrow_corners"}
    if args.ros:
        from experiment_ros import ROS_DEFAULTS  # noqa: PLC0415

        defaults = ROS_DEFAULTS
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    wall0 = time.perf_counter()
    try:
        from simulate import parse_set  # noqa: PLC0415

        overrides = parse_set(args.sets)
        if "strategy" in overrides:
            raise ConfigError("--set strategy", "the sweep sets the strategy itself", "use --strategies instead")
        strategies = [s.strip() for s in args.strategies.split(",") if s.strip()]
        for s in strategies:
            if s not in STRATEGIES:
                raise ConfigError("--strategies", f"unknown strategy '{s}'", f"use some of: {', '.join(STRATEGIES)}")
        agents = [3] if args.quick else _ints(args.agents, "--agents")
        own_seed = args.seeds.strip() == "world"  # each scenario's own seed (a random world's: its number)
        n_seeds = 1 if args.quick or own_seed else _ints(args.seeds, "--seeds")[0]
        if args.worlds < 0:
            raise ConfigError("--worlds", f"must be >= 0, got {args.worlds}", "pass e.g. --worlds 100")
        if args.jobs < 1:
            raise ConfigError("--jobs", f"must be >= 1, got {args.jobs}", "pass e.g. --jobs 2")
        if args.worlds:
            scenarios = [f"random:{w}" for w in range(1, args.worlds + 1)]
            seeds: list = ["world"]
        else:
            scenarios = ["nonconvex_hexagon"] if args.quick else [s.strip() for s in args.scenarios.split(",") if s.strip()]
            seeds = ["world"] if own_seed and not args.quick else list(range(1, n_seeds + 1))
        from swarm_core.scenario import load_scenario  # noqa: PLC0415

        for scen in (scenarios if not args.worlds else scenarios[:1]):  # fail early on a bad name or --set
            load_scenario(scen, n_agents=agents[0], overrides=dict(overrides, strategy=strategies[0]))
        specs = [{"strategy": st, "scenario": sc, "agents": n, "seed": sd, "overrides": overrides}
                 for sc in scenarios for n in agents for sd in seeds for st in strategies]
        if args.ros:
            import experiment_ros  # noqa: PLC0415

            experiment_ros.check_supported(specs)  # the nodes' own refusal, before anything starts
    except ConfigError as exc:
        print(f"experiment.py: {exc}", file=sys.stderr)
        return 2
    if args.ros:
        return _main_ros(specs, args, wall0)
    run_dir = os.path.join(args.out, "runs")
    os.makedirs(run_dir, exist_ok=True)
    rows, todo = [], []
    for spec in specs:
        path = os.path.join(run_dir, run_key(spec) + ".json")
        if os.path.isfile(path):
            try:
                with open(path, encoding="utf-8") as fh:
                    rows.append(json.load(fh))
                continue
            except (OSError, json.JSONDecodeError):
                pass  # a damaged file is run again
        todo.append((spec, path))
    print(f"experiment.py: {len(specs)} runs ({len(specs) - len(todo)} already done), {args.jobs} processes, "
          f"overrides {overrides or '{}'}", file=sys.stderr)
    bar = Bar(len(specs), len(specs) - len(todo))
    try:
        if todo:
            ctx = mp.get_context("spawn" if sys.platform == "darwin" else "fork")
            signal.signal(signal.SIGTERM, _sigterm)  # SIGTERM too ends the pool's workers with the parent
            with ctx.Pool(min(args.jobs, len(todo)), initializer=_worker_init) as pool:
                for row in pool.imap_unordered(_run_and_store, todo):
                    rows.append(row)
                    bar.step(f"{row['strategy']} {row['scenario']} N={row['agents']} s={row['seed']}: {row['outcome']}")
    except KeyboardInterrupt:
        print("\nexperiment.py: interrupted; finished runs are kept, run again to resume", file=sys.stderr)
        return 130
    rank = {st: i for i, st in enumerate(strategies)}
    rows.sort(key=lambda r: (str(r["scenario"]), r["agents"], str(r["seed"]), rank.get(r["strategy"], 99)))
    csv_path = os.path.join(args.out, "results.csv")
    with open(csv_path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    if args.worlds:
        text = table2([dict(r, scenario="random worlds") for r in rows], strategies, agents, ["random worlds"])
        fails = [r for r in rows if r["outcome"] != "arrived"]
        text += f"\n### failures over {args.worlds} random worlds ({len(fails)})\n\n"
        kinds = failure_kinds(rows)
        if kinds:
            text += "By kind: " + "; ".join(f"{k} ({c})" for k, c in kinds) + "\n\n"
        text += "".join(f"- {r['strategy']} {r['scenario']} N={r['agents']}: {r['failure_reason']}\n" for r in fails)
    else:
        text = table2(rows, strategies, agents, scenarios)
    wall = time.perf_counter() - wall0
    header = (f"# Table II reproduction\n\n{len(rows)} runs, overrides {overrides or '{}'}, {args.jobs} processes, "
              f"wall {wall:.0f} s\n")
    md_path = os.path.join(args.out, "table2.md")
    with open(md_path, "w", encoding="utf-8") as fh:
        fh.write(header + text)
    figs = figures(rows, strategies, agents, args.out, bool(args.worlds))
    print(header + text)
    print(f"wrote {csv_path}, {md_path}, {', '.join(figs)}; wall time {wall:.1f} s")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BrokenPipeError:
        sys.stderr.close()
        sys.exit(0)
