"""The real system: scripts/launch_swarm.py records a bag; report and replay work on it.

No skip: if the launcher or the nodes are missing or broken, these tests fail.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ros_harness import Listener, domain_env, domain_id, start_replay, stop, wait_until

from report_fixture import FIGURE_NAMES, report_module  # noqa: E402  (after the workspace check)
from swarm_core.results.run_summary import summary_from_run  # noqa: E402

report = report_module()

ROOT = Path(__file__).resolve().parents[1]
N_AGENTS = 4


@pytest.fixture(scope="module")
def launched(tmp_path_factory):
    out = tmp_path_factory.mktemp("launch") / "run"
    dom = domain_id(90)
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "launch_swarm.py"), "--scenario", "open_field",
                          "--agents", str(N_AGENTS), "--seed", "2", "--out", str(out), "--domain-id", str(dom),
                          "--no-progress"], env=domain_env(dom), capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    return out, json.loads((out / "summary.json").read_text())


def test_report_on_a_launcher_bag(launched, tmp_path) -> None:
    out, summary = launched
    run, figures, md = report.make_report(out, tmp_path / "rep")
    assert set(figures) == FIGURE_NAMES
    for name in FIGURE_NAMES:
        assert (tmp_path / "rep" / f"{name}.png").stat().st_size > 10_000
    assert run.n_agents == N_AGENTS and summary["reached_target"]
    assert "Mission succeeded" in md.read_text()
    p2 = figures["phase2_map"].series
    assert len(p2["trajectories"]) == N_AGENTS
    assert len(p2["circles"]) == summary["regions"]  # one circle per planning step
    assert p2["master_id"] == summary["master_id"]
    assert len(figures["distance"].series["distance"]) == N_AGENTS
    assert len(figures["phase1_trajectories"].series["trajectories"]) == N_AGENTS
    computed = summary_from_run(run)
    for key in ("phase1_time_s", "phase2_time_s", "total_time_s", "max_strain", "mean_formation_error_phase2"):
        assert computed[key] == pytest.approx(summary[key], rel=1e-6, abs=1e-9), key
    e_t, e = figures["formation_error"].series["E"]
    k_c = int(np.searchsorted(e_t, summary["phase1_forming_time_s"] - 1e-9))
    assert e[0] > 1.0 and e[k_c] < 0.05  # far from the goals at the start, on them when Phase 1 converged


def test_launcher_bag_holds_markers(launched) -> None:
    from swarm_core.results.report_data import open_bag

    out, _summary = launched
    source = open_bag(out)
    assert source.topics["/swarm/markers"].message_count > 0
    raw = next(source.iter_raw(["/swarm/markers"]))
    arr = source.decode(raw)
    namespaces = {m.ns for m in arr.markers}
    assert {"obstacles", "agents", "target"} <= namespaces
    assert all(m.header.frame_id == "world" for m in arr.markers)


def test_replay_of_a_launcher_bag(launched) -> None:
    from swarm_msgs.msg import MissionStatus

    out, summary = launched
    dom = domain_id(91)
    listener = Listener(dom)
    proc = None
    try:
        proc = start_replay(dom, str(out), "--rate", "50", "--topics", "/swarm/status", "/swarm/poses", "/world/obstacles",
                      "/robot_0/scan", "--wait-for", "/swarm/status", "/swarm/poses", "/clock", "/world/obstacles",
                      "--min-depth", "5000", "--quiet")
        _o, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        n = summary["steps"] + 1
        assert wait_until(lambda: listener.count("/swarm/status") >= n, 15)
        with listener.lock:
            status = list(listener.got["/swarm/status"])
            clock = [m.clock.sec + 1e-9 * m.clock.nanosec for m in listener.got["/clock"]]
    finally:
        if proc is not None:
            stop(proc)
        listener.close()
    steps = [m.step for m in status]
    assert steps == list(range(n))  # every recorded status, in order
    assert all(isinstance(m, MissionStatus) for m in status) and status[-1].phase == MissionStatus.ARRIVED
    assert clock == sorted(clock) and clock[-1] == pytest.approx(summary["sim_time_s"], abs=0.06)
