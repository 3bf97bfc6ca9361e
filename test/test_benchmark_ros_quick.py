"""scripts/benchmark_ros.py --quick: the issue-10 benchmark measures what its table says (one short run each of
N = 4 with one agent per process and with two per process, capped at 15 s of sim time): steps and real-time
factor from the run, agent, sim and central memory from the processes, the per-agent memory of a group, and
the JSON beside the table. The targets themselves (N = 10, 100, 1000) are measured by hand (README)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quick_benchmark_measures_both_runs_and_the_memory_table(tmp_path, ros_workspace) -> None:
    out = tmp_path / "bench"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark_ros.py"), "--quick", "--max-time", "15",
                           "--out", str(out)], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = json.loads((out / "benchmark_ros.json").read_text())
    assert [(r["agents"], r["per_process"]) for r in rows] == [(4, 1), (4, 2)], rows
    for r in rows:
        assert r["outcome"] == "failed" and r["failure"].startswith("timeout"), r  # capped by --max-time
        assert r["steps"] == 300 and r["sim_time_s"] == 15.0, r  # 15 s of dt 0.05
        assert r["rtf"] > 0 and r["stepping_wall_s"] > 0 and r["agent_processes"] == 4 // r["per_process"], r
        assert 20 < min(r["agent_rss_mb"]) <= max(r["agent_rss_mb"]) < 1000, r
        assert r["sim_rss_mb"] > 20 and r["central_rss_mb"] > 20, r
        assert r["cpu_sim_s"] > 0 and r["cpu_agents_s"] > 0, r
        # CPU per step while stepping: found both marks in world_sim's log, and less than the whole run's CPU
        assert 0 < r["step_ms_sim"] * r["steps"] / 1e3 <= r["cpu_sim_s"], r
        assert 0 < r["step_ms_agents"] * r["steps"] / 1e3 <= r["cpu_agents_s"], r
    assert [r["batch"] for r in rows] == [0, 2], rows  # the group run batches (the launcher's default)
    text = proc.stdout
    assert "| N | K | batch | scenario | outcome | steps | stepping wall s | RTF |" in text
    assert "| one-agent process RSS (median of the K = 1 runs) |" in text and "| per additional agent, N = 4, K = 2 |" in text


def test_table_says_capped_only_for_a_run_its_cap_ended() -> None:
    sys.path.insert(0, str(ROOT / "scripts"))
    import benchmark_ros  # noqa: PLC0415

    run = {"agents": 1000, "per_process": 100, "scenario": "open_field", "steps": 33, "stepping_wall_s": 261.2,
           "rtf": 0.0063, "agent_rss_mb": [288.0], "load": (29.2, 11.4), "max_time": 10.0, "outcome": "failed"}
    timed_out = benchmark_ros.table([dict(run, failure="timeout: not arrived after 10.0 s")])
    interrupted = benchmark_ros.table([dict(run, failure="interrupted (SIGINT/SIGTERM)")])
    assert "| capped at 10 s |" in timed_out and "| 0.01x | >= 0.5x | NO |" in timed_out, timed_out
    assert "| failed |" in interrupted and "capped" not in interrupted and "| - |" in interrupted, interrupted
