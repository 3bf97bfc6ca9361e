#!/usr/bin/env python3
"""Where the lockstep step time goes: sample the sim, the central node and one agent process with py-spy.

    scripts/profile_ros.py [--agents 10] [--per-process 1] [--scenario narrow_corners] [--warmup 12]
                           [--duration 10] [--discovery simple|server] [--py-spy PATH] [--out DIR]

Runs ``scripts/launch_swarm.py`` in lockstep (``--rate 0``), waits until world_sim starts the clock
(its log says "starting the clock") plus ``--warmup`` wall seconds, then samples ``world_sim``,
``central_node`` and the first agent process (``agent_node``, or ``agent_group`` with
``--per-process`` > 1) for ``--duration`` s at 100 Hz with ``py-spy record --nonblocking`` (out of
process: the nodes run unchanged; only samples of running threads are recorded). Prints, per process:
busy = running samples / (100 Hz x duration) (the rest of the wall time it waited in the executor:
for the barrier, for the others), and the functions with the largest own (self) and inclusive share,
as % of the wall time sampled. The run is then stopped (SIGINT to the launcher).

py-spy is not a project requirement: install it anywhere (``pip install py-spy``) and pass its path
(default: ``py-spy`` on PATH). It needs ptrace rights on the children (root, or
``kernel.yama.ptrace_scope`` 0). Not a test; figures under load are inflated (report ``uptime``).
"""

from __future__ import annotations

import argparse
import collections
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from benchmark_ros import process_kind  # noqa: E402 - one place that tells the node processes apart
from benchmark_discovery import launcher_config  # noqa: E402 - the same 600 s discovery timeout
LAUNCHER = ROOT / "scripts" / "launch_swarm.py"
#: py-spy's sampling rate (Hz).
RATE = 100


def _children(ppid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == ppid:
                out.append(int(d))
    return out


def _frame_name(frame: str) -> str:
    """``func (path/to/module.py:123)`` -> ``func (module.py)``: one name per function, any line."""
    name, _, where = frame.partition(" (")
    path = where.rsplit(":", 1)[0]
    return f"{name} ({'/'.join(Path(path).parts[-2:])})" if path else name


def summarize(raw: Path, top: int, duration: float) -> str:
    """py-spy raw (collapsed stacks ``frame;frame;... count``, running threads only) -> busy share of the
    ``duration`` s sampled, top self and inclusive functions (% of that wall time)."""
    own: collections.Counter[str] = collections.Counter()
    incl: collections.Counter[str] = collections.Counter()
    busy = 0
    total = RATE * duration
    for line in raw.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not count.isdigit():
            continue
        n = int(count)
        frames = [f for f in stack.split(";") if f and not f.startswith("process ") and not f.startswith("thread ")]
        if not frames:
            continue
        busy += n
        names = [_frame_name(f) for f in frames]
        own[names[-1]] += n
        for name in set(names):
            incl[name] += n
    lines = [f"  {busy} running samples in {duration:g} s: busy {100.0 * busy / total:.0f} % of the wall time "
             "(all threads; the rest waiting)"]
    lines.append("  own time (% of the wall time; native code counts to the Python frame that called it):")
    lines += [f"    {100.0 * n / total:5.1f} %  {name}" for name, n in own.most_common(top)]
    lines.append("  inclusive, project code only (% of the wall time):")
    ours = [(name, n) for name, n in incl.most_common() if "swarm_" in name]
    lines += [f"    {100.0 * n / total:5.1f} %  {name}" for name, n in ours[:top]]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", type=int, default=10)
    ap.add_argument("--per-process", type=int, default=1)
    ap.add_argument("--scenario", default="narrow_corners")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--warmup", type=float, default=3.0, help="wall s after the clock starts")
    ap.add_argument("--duration", type=float, default=10.0, help="wall s of sampling")
    ap.add_argument("--top", type=int, default=12)
    ap.add_argument("--discovery", choices=("simple", "server"), default="simple",
                    help="DDS discovery (launcher --discovery); runs of N >= 300 also get a 600 s discovery timeout")
    ap.add_argument("--py-spy", default="py-spy")
    ap.add_argument("--out", help="keep the run and the raw profiles here (default: a temporary directory)")
    args = ap.parse_args()
    spy = shutil.which(args.py_spy) or args.py_spy
    if not Path(spy).is_file():
        print(f"profile_ros: py-spy not found at '{args.py_spy}'. Fix: pip install py-spy, pass --py-spy PATH",
              file=sys.stderr)
        return 2
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="profile_ros_"))
    base.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, str(LAUNCHER), "--no-progress", "--scenario", args.scenario, "--agents", str(args.agents),
           "--seed", str(args.seed), "--rate", "0", "--agents-per-process", str(args.per_process), "--out",
           str(base / "run"), "--discovery", args.discovery]
    if args.agents >= 300:  # a large swarm's start-up is profiled after it, not cut by the 60 s default timeout
        cmd += ["--config", str(launcher_config(base))]
    print(f"profile_ros: N = {args.agents}, {args.per_process} agent(s)/process, {args.scenario}; load "
          f"{os.getloadavg()[0]:.2f}; output in {base}", flush=True)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=open(base / "launcher_stderr.txt", "w"),
                            start_new_session=True)
    try:
        want = {"world_sim", "central_node", "agent_group" if args.per_process > 1 else "agent_node"}
        pids: dict[str, int] = {}
        deadline = time.monotonic() + 120.0
        while proc.poll() is None and time.monotonic() < deadline and set(pids) != want:
            for pid in sorted(_children(proc.pid)):
                kind = process_kind(pid)
                if kind in want and kind not in pids:
                    pids[kind] = pid
            time.sleep(0.2)
        if set(pids) != want:
            print(f"profile_ros: the children did not come up ({sorted(pids)})", file=sys.stderr)
            return 1
        log = base / "run" / "logs" / "world_sim.log"
        while proc.poll() is None and time.monotonic() < deadline + 600.0:
            if log.is_file() and "starting the clock" in log.read_text(errors="replace"):
                break
            time.sleep(0.2)
        time.sleep(args.warmup)
        spies = {kind: subprocess.Popen([spy, "record", "--pid", str(pid), "--rate", str(RATE), "--nonblocking",
                                         "--duration", str(int(args.duration)), "--format", "raw",
                                         "-o", str(base / f"{kind}.txt")],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                 for kind, pid in pids.items()}
        for kind, sp in spies.items():
            _, err = sp.communicate(timeout=args.duration + 60)
            if sp.returncode != 0:
                print(f"profile_ros: py-spy on {kind} exited {sp.returncode}: {err.strip()[-300:]}", file=sys.stderr)
        print(f"load after sampling {os.getloadavg()[0]:.2f}")
        for kind in sorted(pids):
            raw = base / f"{kind}.txt"
            print(f"\n{kind} (pid {pids[kind]}):")
            print(summarize(raw, args.top, args.duration) if raw.is_file() else "  no profile")
    finally:
        if proc.poll() is None:  # the profile is taken: stop the run (the launcher ends its children on SIGINT)
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
