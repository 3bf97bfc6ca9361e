"""``scripts/experiment.py --ros``: a subset of the sweep flown headless and through ROS lockstep, compared.

The end-to-end test starts the real launcher (world_sim, central_node, 4 agent_node processes) through
experiment.py, in its own session and ROS domain (``ros_harness.domain_id``), and ends that session by
its PID in a finally block; afterwards every node PID the launcher printed must be gone.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "src" / "swarm_core"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from launcher_harness import child_pids, pid_alive  # noqa: E402
from launcher_harness import experiment_ros as experiment_ros_row  # noqa: E402

import experiment_ros  # noqa: E402


def _summary() -> dict:
    return {"reached_target": True, "object_broken": False, "failure_reason": "", "collisions": 0, "steps": 2525,
            "regions": 200, "master_id": 2, "phase1_time_s": 12.3, "phase2_time_s": 100.0, "total_time_s": 126.2,
            "max_strain": 0.004, "mean_formation_error_phase2": 0.01}


def test_compare_holds_the_documented_tolerances():
    head = _summary()
    assert experiment_ros.compare(head, dict(head, total_time_s=126.2 + 5e-10)) == []
    assert experiment_ros.compare(head, dict(head, max_strain=0.004 * (1 + 1e-12))) == []
    late = experiment_ros.compare(head, dict(head, total_time_s=126.2 + 2e-9))
    assert len(late) == 1 and late[0].startswith("total_time_s")
    other = experiment_ros.compare(head, dict(head, reached_target=False, failure_reason="timeout: x", steps=2524))
    assert [d.split(":")[0] for d in other] == ["reached_target", "failure_reason", "steps"]
    assert experiment_ros.compare(head, dict(head, phase2_time_s=None))[0].startswith("phase2_time_s")


def test_launcher_argv_is_lockstep_with_the_strategy_and_overrides(tmp_path):
    spec = {"strategy": "proposed", "scenario": "open_field", "agents": 4, "seed": 1, "overrides": {"target": [20, 20]}}
    argv = experiment_ros.launcher_argv(spec, tmp_path / "run", 17)
    text = " ".join(argv[1:])
    for part in ("--rate 0", "--agents 4", "--seed 1", "--scenario open_field", "--set strategy=proposed",
                 "--domain-id 17", "--set target=[20, 20]", "--agents-per-process 1"):
        assert part in text, part


@pytest.mark.usefixtures("ros_workspace")
def test_ros_subset_agrees_with_headless_and_leaves_no_process(tmp_path):
    from ros_harness import domain_id

    out = tmp_path / "exp"
    stdout, r = experiment_ros_row(["--strategies", "proposed", "--agents", "4", "--scenarios", "open_field",
                                    "--seeds", "1"], out, domain_id(83))
    assert r["steps"] > 1000
    assert "| proposed | open_field | 4 | 1 | arrived | arrived |" in stdout
    logs = list((out / "ros").glob("*.launcher.txt"))
    assert len(logs) == 1
    pids = child_pids(logs[0].read_text())
    assert len(pids) == 6, logs[0].read_text()[-2000:]  # world_sim, central_node, 4 agents
    assert not [p for p in pids if pid_alive(p)], "node processes left behind"
