"""Issue 11 in real time: ``scripts/launch_swarm.py --rate 1 --agents-per-process 1 --fault kill:master@38``
really SIGKILLs the master's process mid Phase 2 at that sim time (world_sim's ``/clock``), the agents find
the master silent from the stamps of its designation and plans against their own clock
(``realtime_master_timeout``, 3 s at rate 1: :func:`swarm_core.realtime_margins.realtime_master_timeout`),
the successor (the succession rule) claims term 2 and plans from the region in force with the replicated
map, world_sim records the fault and the failover on ``/swarm/events`` (so in ``summary.json``) instead of
ending the mission as "node died", and the mission arrives with the object intact.

Mission: ``open_field``, N = 6, seed 1, target (40, 40): Phase 2 runs from 15.2 s to 61.75 s headless, so
38 s is its middle. One launcher, one at a time. Real time on a
shared machine is not deterministic: the test checks the outcome and bounds, not exact times, and prints
what it measured.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from launcher_harness import finish_launcher, start_launcher

KILL_AT_S = 38.0
TIMEOUT_S = 3.0  # realtime_master_timeout at rate 1 (plan latency 1 s): 2 x 1.0 + 1.0


def _domain(offset: int) -> int:
    from ros_harness import domain_id
    return domain_id(offset)


def _fly(tmp_path: Path, fault: str, offset: int) -> tuple[int, dict, str, Path]:
    """open_field N = 6 at rate 1 with ``fault``; (exit code, summary, launcher stderr, output dir)."""
    out = tmp_path / "run"
    args = ["--scenario", "open_field", "--agents", "6", "--seed", "1", "--rate", "1", "--agents-per-process", "1",
            "--set", "target=[40, 40]", "--fault", fault, "--out", str(out), "--domain-id", str(_domain(offset))]
    proc, err = start_launcher(args, tmp_path / "stderr.txt")
    code, text = finish_launcher(proc, err, tmp_path / "stderr.txt")
    assert "Traceback" not in text, text[-3000:]
    return code, json.loads((out / "summary.json").read_text()), text, out


def test_master_sigkilled_mid_phase_2_in_real_time_fails_over_to_term_2_and_arrives_intact(tmp_path: Path) -> None:
    code, summary, text, _out = _fly(tmp_path, f"kill:master@{KILL_AT_S:g}", 53)
    print(f"\nreal-time failover (load {os.getloadavg()[0]:.1f}): code {code}, "
          f"reason {summary.get('failure_reason')!r}, failovers {summary.get('failovers')}, "
          f"total {summary.get('total_time_s')} s, max strain {summary.get('max_strain')}, "
          f"wall {summary.get('wall_time_s')} s")
    assert code == 0, (summary.get("failure_reason"), text[-3000:])
    (fault,) = summary["faults"]
    victim = fault["target"]
    assert fault["spec"] == f"kill:master@{KILL_AT_S:g}" and victim.startswith("robot_")
    assert f"SIGKILL to {victim}" in text, text[-2000:]  # exactly that robot's process
    assert summary["reached_target"] and summary["object_intact"] and not summary["object_broken"]
    assert summary["master_term"] == 2
    (fo,) = summary["failovers"]
    old = int(victim.rsplit("_", 1)[1])
    assert fo["term"] == 2 and fo["from"] == old and fo["to"] == (old + 1) % 6  # the succession rule
    assert fo["silent_since_s"] == pytest.approx(KILL_AT_S, abs=0.051)  # the fault's step
    # detected once the newest stamp heard (at most one re-plan period before the kill) is TIMEOUT_S old
    assert TIMEOUT_S - 0.5 - 1e-6 <= fo["detection_delay_s"] <= TIMEOUT_S + 1.5, fo
    kinds = [e["kind"] for e in summary["events"]]
    assert kinds[:3] == ["fault", "master_silent", "new_master"], kinds
    assert summary["rejected"] == {}, summary["rejected"]


def test_master_frozen_5_s_in_real_time_steps_down_on_resuming_and_the_object_stays_intact(tmp_path: Path) -> None:
    """``freeze:master@38+5``: term 2 takes over while the master is stopped; on resuming, the old master finds
    itself silent past the timeout, takes the queued designation before it plans again and steps down
    (before, it planned once more under term 1, its robot drove to that plan and the object broke)."""
    code, summary, text, out = _fly(tmp_path, f"freeze:master@{KILL_AT_S:g}+5", 54)
    print(f"\nreal-time freeze (load {os.getloadavg()[0]:.1f}): code {code}, reason {summary.get('failure_reason')!r}, "
          f"events {[(e['kind'], e['t_s']) for e in summary.get('events', [])]}, max strain {summary.get('max_strain')}")
    assert code == 0, (summary.get("failure_reason"), text[-3000:])
    assert summary["reached_target"] and summary["object_intact"] and summary["master_term"] == 2
    kinds = [e["kind"] for e in summary["events"]]
    assert kinds == ["fault", "master_silent", "new_master", "resumed", "stepped_down"], kinds
    assert [fo["term"] for fo in summary["failovers"]] == [2]  # one master per term
    victim = summary["faults"][0]["target"]
    log = (out / "logs" / f"{victim}.log").read_text(errors="replace")
    assert "master role ends (designation term 2" in log  # it stepped down (before or while re-syncing)
    assert "no newer term seen; planning again" not in log  # it did not plan under term 1 after resuming
