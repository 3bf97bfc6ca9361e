#!/usr/bin/env python3
"""Benchmark of the full multi-process ROS 2 system against the issue-10 targets (prints a table; not a test).

    scripts/benchmark_ros.py [--runs 10:1,100:10] [--full] [--quick] [--scenario narrow_corners] [--seed 1]
                             [--max-time S] [--discovery simple|server] [--transport auto|shm|udp]
                             [--batch on|off|both] [--out DIR]

Each run is ``scripts/launch_swarm.py`` in lockstep (``--rate 0``, recording on, as the launcher
runs by default) with N agents and K agent nodes per process (``N:K[:scenario]``; K = 1 is one
``agent_node`` process per agent, K > 1 uses ``agent_group``, whose members' step outputs go out as one batch
per group and kind, swarm_ros.batch; ``--batch both`` runs every K > 1 item batched and then with
``--no-batch``, a pair measured in one invocation). ``--full`` adds
``1000:100:open_field``; ``--quick`` runs ``4:1:open_field,4:2:open_field`` only (a smoke check of
the measuring, minutes not tens of minutes). Figures per run:

* real-time factor: sim time / wall time of the stepping (first to last ``/swarm/status`` the
  launcher saw; discovery and start-up are reported separately);
* memory of every child process, sampled every 0.25 s from ``/proc/<pid>/status`` (VmRSS, the
  peak is reported) and ``/proc/<pid>/smaps_rollup`` (Pss: shared library pages split between the
  processes that map them);
* CPU seconds (user + system) of the sim, the central node and the agent processes, over the whole run
  and per step while stepping (from world_sim's "starting the clock" to its "mission ..." line, sampled
  every 0.25 s: without the imports, node start-up and discovery, which a short run is mostly made of).

Runs with N >= 300 get a 600 s discovery timeout (``benchmark_discovery.launcher_config``): the start-up
of a large swarm is measured, not cut. ``--transport`` is the launcher's (``auto``: UDPv4 on the loopback
from N = 200 on, shared memory below).

The table compares them with the targets (2-core machine, quiet; issue 10 part 3): N = 10 at
>= 20x real time, N = 100 at >= 5x, N = 1000 (``open_field``, agent groups) arrives at >= 0.5x;
<= 100 MB RSS for a one-agent process (median of the K = 1 runs) and <= 5 MB per additional agent
in a group process ((median group RSS - one-agent RSS) / (K - 1), needs a K = 1 run in the same
invocation). The load average is printed with every run: figures under load are not the quiet ones.

Run it through the built workspace (``. scripts/env.sh`` first, or ``scripts/run``'s environment).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAUNCHER = ROOT / "scripts" / "launch_swarm.py"
sys.path.insert(0, str(ROOT / "scripts"))
from benchmark_discovery import launcher_config  # noqa: E402 - one home for the benchmarks' long-timeout config
from launcher.topology import TRANSPORTS, UDP_FROM_N  # noqa: E402
from swarm_core.reasons import is_timeout  # noqa: E402
_TICK = os.sysconf("SC_CLK_TCK")


def _children(ppid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == ppid:
            out.append(int(d))
    return out


def _kb(path: str, key: str) -> int | None:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _cpu_s(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / _TICK


def process_kind(pid: int) -> str:
    """Which node executable process ``pid`` runs (world_sim, central_node, agent_group, agent_node), or "?"."""
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return "?"
    for exe in ("world_sim", "central_node", "agent_group", "agent_node"):
        if f"lib/swarm_{'sim' if exe == 'world_sim' else 'central' if exe == 'central_node' else 'agent'}/{exe}" in cmd:
            return exe
    return "?"


def run_one(n: int, k: int, scenario: str, seed: int, out: Path, max_time: float | None = None,
            discovery: str = "simple", config: Path | None = None, transport: str = "auto", batch: bool = True) -> dict:
    cmd = [sys.executable, str(LAUNCHER), "--no-progress", "--scenario", scenario, "--agents", str(n),
           "--seed", str(seed), "--rate", "0", "--agents-per-process", str(k), "--out", str(out),
           "--discovery", discovery, "--transport", transport, *([] if batch else ["--no-batch"])]
    if config is not None:
        cmd += ["--config", str(config)]
    if max_time is not None:
        cmd += ["--set", f"max_time={max_time:g}"]
    if out.is_dir() and any(out.iterdir()):
        # the launcher would refuse it (exit 2) and the summary.json there would be read as this run's figures
        raise SystemExit(f"benchmark_ros: {out} already holds a run. Fix: give a new --out directory (or remove it)")
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    peak_rss: dict[int, int] = {}
    peak_pss: dict[int, int] = {}
    cpu: dict[int, float] = {}
    kinds: dict[int, str] = {}
    window = _SteppingWindow(out / "logs" / "world_sim.log")
    try:
        while proc.poll() is None:
            for pid in _children(proc.pid):
                if kinds.get(pid, "?") == "?":  # again until known: seen between fork and exec, it is still the launcher
                    kinds[pid] = process_kind(pid)
                rss = _kb(f"/proc/{pid}/status", "VmRSS")
                pss = _kb(f"/proc/{pid}/smaps_rollup", "Pss")
                c = _cpu_s(pid)
                if rss:
                    peak_rss[pid] = max(peak_rss.get(pid, 0), rss)
                if pss:
                    peak_pss[pid] = max(peak_pss.get(pid, 0), pss)
                if c is not None:
                    cpu[pid] = c
            window.poll(cpu)
            time.sleep(0.25)
        err = proc.stderr.read() if proc.stderr is not None else ""
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
            proc.wait()
    wall = time.monotonic() - t0
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else {}

    def by_kind(d: Mapping[int, float], kind: str) -> list[float]:
        return [v for pid, v in d.items() if kinds.get(pid) == kind]

    agent_kind = "agent_node" if k <= 1 else "agent_group"
    mb = 1024.0
    return {
        "agents": n, "per_process": k, "batch": summary.get("agent_batch"), "exit": proc.returncode, "outcome": summary.get("final_phase"),
        "failure": summary.get("failure_reason"), "sim_time_s": summary.get("sim_time_s"),
        "steps": summary.get("steps"), "stepping_wall_s": summary.get("stepping_wall_time_s"),
        "wall_s": wall, "rtf": summary.get("real_time_factor"),
        "startup_s": (wall - summary["stepping_wall_time_s"]) if summary.get("stepping_wall_time_s") else None,
        "agent_processes": len(by_kind(peak_rss, agent_kind)),
        "agent_rss_mb": [v / mb for v in by_kind(peak_rss, agent_kind)],
        "agent_pss_mb": [v / mb for v in by_kind(peak_pss, agent_kind)],
        "sim_rss_mb": max(by_kind(peak_rss, "world_sim"), default=0) / mb,
        "central_rss_mb": max(by_kind(peak_rss, "central_node"), default=0) / mb,
        "cpu_sim_s": sum(by_kind(cpu, "world_sim")), "cpu_central_s": sum(by_kind(cpu, "central_node")),
        "cpu_agents_s": sum(by_kind(cpu, agent_kind)),
        **_stepping_cpu(window, kinds, agent_kind, summary.get("steps")),
        "stderr_tail": err.strip().splitlines()[-2:],
    }


#: world_sim's log lines that open and close the stepping window (``starting the clock``; the mission's end:
#: "mission arrived at t = ..." / "mission failed at t = ...").
_START_MARK = b"starting the clock"
_END_MARK = b"] [world_sim]: mission "


class _SteppingWindow:
    """The CPU s per pid when world_sim's log first shows the stepping begin (:attr:`start`) and end
    (:attr:`end`). Each :meth:`poll` reads only what the log gained since the last one (at N = 1000 the log
    grows by megabytes during the start-up)."""

    def __init__(self, sim_log: Path) -> None:
        self._log = sim_log
        self._pos = 0
        self._tail = b""  # a line not yet ended at the last read
        self.start: dict[int, float] | None = None
        self.end: dict[int, float] | None = None

    def poll(self, cpu: Mapping[int, float]) -> None:
        if self.end is not None:
            return
        try:
            with self._log.open("rb") as f:
                f.seek(self._pos)
                chunk = f.read()
        except OSError:
            return
        self._pos += len(chunk)
        *lines, self._tail = (self._tail + chunk).split(b"\n")
        for line in lines:
            if self.start is None and _START_MARK in line:
                self.start = dict(cpu)
            elif self.start is not None and _END_MARK in line:
                self.end = dict(cpu)
                return


def _stepping_cpu(window: _SteppingWindow, kinds: Mapping[int, str], agent_kind: str,
                  steps: int | None) -> dict[str, float | None]:
    """CPU ms per step of each kind of process between the two marks (0.25 s sampling; start-up and
    shutdown excluded): what the lockstep costs per step, without the imports and the discovery."""
    start, end = window.start, window.end
    if start is None or end is None or not steps:
        return {"step_ms_sim": None, "step_ms_central": None, "step_ms_agents": None}

    def ms(kind: str) -> float:
        return sum(end[p] - start.get(p, 0.0) for p in end if kinds.get(p) == kind) / steps * 1e3

    return {"step_ms_sim": ms("world_sim"), "step_ms_central": ms("central_node"), "step_ms_agents": ms(agent_kind)}


#: Real-time factor targets by N (issue 10 part 3); N = 1000 must also arrive.
RTF_TARGETS = {10: 20.0, 100: 5.0, 1000: 0.5}
#: Memory targets (MB): one-agent process RSS, and each additional agent of a group process.
RSS_ONE_AGENT_MB = 100.0
RSS_PER_EXTRA_AGENT_MB = 5.0
QUICK_RUNS = "4:1:open_field,4:2:open_field"
FULL_RUN = "1000:100:open_field"


def parse_runs(text: str, scenario: str) -> list[tuple[int, int, str]]:
    """``N:K[:scenario],...`` -> [(N, K, scenario)]; a bad item exits with one line naming it."""
    out = []
    for item in text.split(","):
        parts = item.strip().split(":")
        try:
            if len(parts) not in (2, 3):
                raise ValueError
            out.append((int(parts[0]), int(parts[1]), parts[2] if len(parts) == 3 else scenario))
        except ValueError:
            sys.exit(f"benchmark_ros: --runs item '{item}' is not N:K[:scenario] (e.g. 100:10 or 1000:100:open_field)")
    return out


def _ok(value: float | None, target: float, larger_better: bool) -> str:
    if value is None:
        return "-"
    return "yes" if (value >= target if larger_better else value <= target) else "NO"


def table(results: list[dict]) -> str:
    """The targets table (markdown): one row per run, then the memory rows."""
    rows = ["| N | K | batch | scenario | outcome | steps | stepping wall s | RTF | target | met | agent RSS MB (median) | "
            "CPU ms/step: sim / central / agents | load 1 min |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        target = RTF_TARGETS.get(r["agents"])
        # a time-capped run ends failed by its timeout; its rate still counts (not when it ended otherwise)
        capped = r.get("max_time") is not None and is_timeout(r.get("failure"))
        rtf = r["rtf"] if r["outcome"] == "arrived" or (capped and r["rtf"]) else None
        rss = statistics.median(r["agent_rss_mb"]) if r["agent_rss_mb"] else None
        outcome = f"capped at {r['max_time']:g} s" if capped and r["outcome"] != "arrived" else r["outcome"]
        step_ms = ("-" if r.get("step_ms_sim") is None else
                   f"{r['step_ms_sim']:.1f} / {r['step_ms_central']:.1f} / {r['step_ms_agents']:.1f}")
        rows.append(f"| {r['agents']} | {r['per_process']} | {'yes' if r.get('batch') else 'no'} | {r['scenario']} | "
                    f"{outcome} | {r['steps']} | {r['stepping_wall_s'] or 0:.1f} | {r['rtf'] or 0:.2f}x | "
                    f"{f'>= {target:g}x' if target else '-'} | {_ok(rtf, target, True) if target else '-'} | "
                    f"{rss or 0:.0f} | {step_ms} | {r['load'][0]:.1f} -> {r['load'][1]:.1f} |")
    singles = [v for r in results if r["per_process"] == 1 for v in r["agent_rss_mb"]]
    one = statistics.median(singles) if singles else None
    rows.append("")
    rows.append("| memory | measured | target | met |")
    rows.append("|---|---|---|---|")
    rows.append(f"| one-agent process RSS (median of the K = 1 runs) | "
                f"{f'{one:.0f} MB' if one is not None else 'no K = 1 run'} | <= {RSS_ONE_AGENT_MB:g} MB | "
                f"{_ok(one, RSS_ONE_AGENT_MB, False)} |")
    for r in results:
        if r["per_process"] > 1 and r["agent_rss_mb"] and one is not None:
            extra = (statistics.median(r["agent_rss_mb"]) - one) / (r["per_process"] - 1)
            rows.append(f"| per additional agent, N = {r['agents']}, K = {r['per_process']} | {extra:.1f} MB | "
                        f"<= {RSS_PER_EXTRA_AGENT_MB:g} MB | {_ok(extra, RSS_PER_EXTRA_AGENT_MB, False)} |")
    return "\n".join(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", default="10:1,100:10", help="comma-separated N:K[:scenario] (agents : agents per process)")
    ap.add_argument("--full", action="store_true", help=f"also {FULL_RUN} (long)")
    ap.add_argument("--quick", action="store_true", help=f"only {QUICK_RUNS} (checks the measuring)")
    ap.add_argument("--scenario", default="narrow_corners", help="scenario of the runs that name none")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-time", type=float, help="cap every run at this sim time (s; --set max_time): the run "
                    "ends failed by timeout, its real-time factor is still reported (a shorter measurement)")
    ap.add_argument("--out", help="keep the runs here (default: a temporary directory)")
    ap.add_argument("--discovery", choices=("simple", "server"), default="simple",
                    help="DDS discovery of every run (launcher --discovery; server: a Fast DDS discovery server)")
    ap.add_argument("--transport", choices=TRANSPORTS, default="auto",
                    help=f"Fast DDS transport of every run (launcher --transport; auto: UDPv4 on the loopback from "
                         f"N = {UDP_FROM_N} on, else shared memory)")
    ap.add_argument("--batch", choices=("on", "off", "both"), default="on",
                    help="agent groups (K > 1) write batches (on: the launcher's default), per-agent topics (off, "
                         "launcher --no-batch), or each K > 1 run twice in turn, batched first (both: a paired ratio)")
    args = ap.parse_args()
    runs = parse_runs(QUICK_RUNS if args.quick else args.runs + ("," + FULL_RUN if args.full else ""), args.scenario)
    plan = [(n, k, sc, b) for n, k, sc in runs
            for b in ((True, False) if args.batch == "both" and k > 1 else (args.batch != "off",))]
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="benchmark_ros_"))
    base.mkdir(parents=True, exist_ok=True)
    # the start-up of a large swarm can outlast the default 60 s discovery timeout: the figures are what is
    # measured, the timeout must not cut them (the same config as benchmark_discovery.py)
    config = launcher_config(base) if max(n for n, _, _ in runs) >= 300 else None
    print(f"benchmark_ros: seed {args.seed}, lockstep, recording, {args.discovery} discovery, transport {args.transport}"
          f"{'' if config is None else ', discovery timeout 600 s'}; machine: {os.cpu_count()} CPUs; runs in {base}")
    results = []
    for idx, (n, k, scenario, batch) in enumerate(plan):
        load0 = os.getloadavg()[0]
        r = run_one(n, k, scenario, args.seed, base / f"{idx}_n{n}_k{k}_{scenario}{'' if batch else '_nobatch'}",
                    args.max_time, args.discovery, config, args.transport, batch)
        r["scenario"], r["load"], r["max_time"] = scenario, (load0, os.getloadavg()[0]), args.max_time
        results.append(r)
        rss, pss = r["agent_rss_mb"], r["agent_pss_mb"]
        print(f"\nN = {n:3d} ({scenario}, load {r['load'][0]:.1f} -> {r['load'][1]:.1f}), {k} agent(s)/process ({r['agent_processes']} agent processes{', batched' if r['batch'] else ''}): {r['outcome']} "
              f"{('(' + r['failure'] + ')') if r['failure'] else ''}")
        if r["rtf"]:
            print(f"  sim {r['sim_time_s']:.1f} s in {r['steps']} steps, stepping wall {r['stepping_wall_s']:.1f} s "
                  f"-> real-time factor {r['rtf']:.1f}x; start-up and shutdown {r['startup_s']:.1f} s")
        if rss:
            print(f"  agent process RSS peak: median {statistics.median(rss):.0f} MB, max {max(rss):.0f} MB; "
                  f"PSS median {statistics.median(pss):.0f} MB; world_sim RSS {r['sim_rss_mb']:.0f} MB, "
                  f"central RSS {r['central_rss_mb']:.0f} MB")
        print(f"  CPU s: world_sim {r['cpu_sim_s']:.1f}, central {r['cpu_central_s']:.1f}, "
              f"agents {r['cpu_agents_s']:.1f} in total")
        if r["step_ms_sim"] is not None:
            print(f"  CPU ms per step while stepping: world_sim {r['step_ms_sim']:.2f}, central "
                  f"{r['step_ms_central']:.2f}, agents {r['step_ms_agents']:.2f} in total "
                  f"({r['step_ms_agents'] / n:.2f} per agent)")
        if r["exit"] not in (0,):
            print(f"  launcher exit {r['exit']}: {' / '.join(r['stderr_tail'])}")
    print("\n" + table(results))
    (base / "benchmark_ros.json").write_text(json.dumps(results, indent=2))
    print(f"\nfigures also in {base / 'benchmark_ros.json'}")
    failed = [r for r in results if r["exit"] != 0 and not (r["max_time"] is not None and r["rtf"])]
    if failed:
        print(f"benchmark_ros: {len(failed)} of {len(results)} runs did not arrive; their figures are not valid",
              file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
