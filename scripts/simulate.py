#!/usr/bin/env python3
"""Headless mission runner: flies a whole mission in one process with the swarm_core roles.

    scripts/simulate.py --scenario narrow_corners [--agents 10] [--seed 1] [--out runs/sim]
                        [--set v_max=1.0 --set matching=total ...] [--net loss=0.1,delay=0.05,jitter=0.02]
                        [--fault kill:agent=3@60 --fault kill:master@80 --fault freeze:master@40+2 ...]

Writes ``<out>/summary.json`` and ``<out>/trajectories.npz`` (t, positions (T, N, 2), goals,
phase per step, regions). Exit code 0 when the target is reached, 1 when the mission fails
(no free circle, object broken, collision, timeout), 2 on bad input (a one-line error naming the
field, the reason and the fix). ``--net`` puts the seeded network model between the robots (sim
time; swarm_core.network.spec for the keys) and flies the timed-plan protocol; its counts of lost
and delayed messages go into summary.json ``network``. ``--fault`` (repeatable, sim seconds;
swarm_core.faults for the grammar) kills or freezes an agent, the master in force or the central
node; the reactions (failover, agent loss, safe stop) go into summary.json ``faults``,
``failovers``, ``agents_lost`` and ``events``. Needs no colcon build: it imports swarm_core from src/swarm_core.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import NoReturn

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(_ROOT, "src", "swarm_core"))

import yaml  # noqa: E402

from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.faults import parse_faults  # noqa: E402
from swarm_core.mission import HeadlessMission  # noqa: E402
from swarm_core.network import parse_net  # noqa: E402
from swarm_core.scenario import builtin_scenarios, load_scenario  # noqa: E402


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2, like a ConfigError
        self.exit(2, f"simulate.py: error: {message}. Fix: see --help\n")


def parse_set(items: list[str]) -> dict:
    """``key=value`` strings into a dict; values are parsed as YAML scalars/lists (1.5, true, [1, 2])."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set {item}", "expected key=value", "write e.g. --set v_max=1.0")
        key, raw = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ConfigError(f"--set {item}", "empty parameter name", "write e.g. --set v_max=1.0")
        try:
            out[key] = yaml.safe_load(raw) if raw.strip() else raw
        except yaml.YAMLError:
            raise ConfigError(f"--set {key}", f"cannot parse value {raw!r}", "write a number, true/false, a word or [x, y]") from None
    return out


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", required=True,
                    help=f"built-in name ({', '.join(builtin_scenarios())}) or a path to a scenario YAML file")
    ap.add_argument("--agents", type=int, default=None, help="number of agents N (default: the scenario's)")
    ap.add_argument("--seed", type=int, default=None, help="seed of the start region, sensor noise and master choice")
    ap.add_argument("--out", default=None, help="output directory (default: runs/sim_<scenario>_N<agents>_s<seed>)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="override a parameter (repeatable), e.g. --set v_max=1.0")
    ap.add_argument("--net", default="", metavar="SPEC",
                    help="network model between robots, e.g. loss=0.1,delay=0.05,jitter=0.02 (per class: scan.loss=0.3; "
                         "outage=20-25; seed=S; default: perfect network)")
    ap.add_argument("--fault", dest="faults", action="append", default=[], metavar="SPEC",
                    help="inject a fault (repeatable, sim s): kill:agent=3@60, kill:master@80, freeze:master@40+2, "
                         "kill:central@5")
    ap.add_argument("--record-every", type=int, default=1, help="keep every k-th step in trajectories.npz")
    ap.add_argument("--quiet", action="store_true", help="no progress display")
    args = ap.parse_args(argv)
    try:
        overrides = parse_set(args.sets)
        scenario = load_scenario(args.scenario, n_agents=args.agents, seed=args.seed, overrides=overrides)
        network = parse_net(args.net)
        faults = parse_faults(args.faults, scenario.n_agents)
        mission = HeadlessMission(scenario, record_every=args.record_every, network=network, faults=faults)
    except ConfigError as exc:
        print(f"simulate.py: {exc}", file=sys.stderr)
        return 2
    out = args.out or os.path.join("runs", f"sim_{scenario.name}_N{scenario.n_agents}_s{scenario.seed}")
    progress = None
    if not args.quiet:
        try:
            from swarm_core.progress import Progress

            start = scenario.starts.mean(axis=0)
            progress = Progress(f"{scenario.name} {scenario.n_agents} agents",
                                float(math.hypot(*(scenario.target - start))))
        except ImportError:
            progress = None
    try:
        result = mission.run(progress=progress)
    except ConfigError as exc:
        print(f"simulate.py: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("simulate.py: interrupted", file=sys.stderr)
        return 130
    spath, tpath = result.save(out)
    s = result.summary
    verdict = "ARRIVED" if s["reached_target"] else f"FAILED ({s['failure_reason']})"

    def fmt(v: float | None) -> str:
        return "-" if v is None else f"{v:.2f}"

    print(f"{verdict}: phase 1 {fmt(s['phase1_time_s'])} s, phase 2 {fmt(s['phase2_time_s'])} s, "
          f"total {fmt(s['total_time_s'])} s, max strain {s['max_strain']:.2e}, collisions {s['collisions']}, "
          f"wall {s['wall_time_s']:.2f} s ({s['real_time_factor']:.0f}x real time)")
    net = s.get("network") or {}
    if net.get("counts"):
        tot = net["counts"]["total"]
        print(f"network: {tot['sent']} messages between robots, {tot['lost']} lost, {tot['delayed']} delayed "
              f"(mean {tot['mean_delay_s'] * 1000:.0f} ms, max {tot['max_delay_s'] * 1000:.0f} ms); "
              f"plans {s['plan_lead_s']:.2f} s ahead; worst pad offset {s['max_support_offset'] * 1000:.2f} mm")
    for ev in s.get("events", []):
        if ev["kind"] != "resumed":
            print(f"  t = {ev['t_s']:7.2f} s  {ev['kind']:<13} {ev['detail']}")
    print(f"wrote {spath} and {tpath}")
    return 0 if s["reached_target"] else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BrokenPipeError:  # output piped into e.g. head: the files are already written
        sys.stderr.close()
        sys.exit(0)
