"""Tests for scripts/simulate.py: exit codes, one-line errors, output files."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIM = os.path.join(ROOT, "scripts", "simulate.py")


def run(*args, cwd=None):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the script finds swarm_core itself
    return subprocess.run([sys.executable, SIM, *args], capture_output=True, text=True, timeout=300, env=env,
                          cwd=cwd or ROOT)


def test_success_writes_summary_and_trajectories(tmp_path):
    out = tmp_path / "run"
    r = run("--scenario", "open_field", "--agents", "3", "--seed", "4", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "ARRIVED" in r.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["reached_target"] and s["agents"] == 3 and s["seed"] == 4 and s["scenario"] == "open_field"
    for key in ("phase1_time_s", "phase2_time_s", "total_time_s", "max_strain", "collisions", "min_clearance",
                "mean_formation_error_phase2", "wall_time_s", "object_broken", "failure_reason"):
        assert key in s
    tr = np.load(out / "trajectories.npz")
    assert tr["positions"].shape[1:] == (3, 2)


def test_progress_is_shown_on_stderr(tmp_path):
    r = run("--scenario", "open_field", "--agents", "3", "--out", str(tmp_path / "p"))
    assert r.returncode == 0
    assert "transporting" in r.stderr


def test_set_overrides_reach_the_summary(tmp_path):
    out = tmp_path / "o"
    r = run("--scenario", "open_field", "--agents", "3", "--out", str(out), "--quiet", "--set", "v_max=1.0",
            "--set", "matching=total")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["params"]["v_max"] == 1.0 and s["matching"] == "total"


def test_mission_failure_exit_1(tmp_path):
    out = tmp_path / "f"
    r = run("--scenario", "open_field", "--agents", "3", "--out", str(out), "--quiet", "--set", "max_time=15")
    assert r.returncode == 1
    assert "FAILED (timeout" in r.stdout
    s = json.loads((out / "summary.json").read_text())
    assert not s["reached_target"] and s["failure_reason"].startswith("timeout")


@pytest.mark.parametrize("args, fragment", [
    (["--scenario", "atlantis"], "unknown scenario 'atlantis'"),
    (["--scenario", "open_field", "--set", "v_max=fast"], "params.v_max"),
    (["--scenario", "open_field", "--set", "v_max"], "expected key=value"),
    (["--scenario", "open_field", "--set", "n=60"], "Theorem 1"),
    (["--scenario", "open_field", "--agents", "5000"], "too small for 5000 agents"),
    (["--scenario", "open_field", "--set", "bogus=1"], "unknown parameter"),
    (["--scenario", "open_field", "--agents", "x"], "invalid int value"),
    (["--agents", "3"], "--scenario"),
])
def test_bad_input_exit_2_one_line(args, fragment):
    r = run(*args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert fragment in lines[0] and "Fix:" in lines[0]


def test_bad_yaml_file_exit_2(tmp_path):
    f = tmp_path / "broken.yaml"
    f.write_text("name: x\nbounds: [[0, 0], [1, 0]\n")
    r = run("--scenario", str(f))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "malformed YAML at line" in r.stderr


def test_runs_from_another_directory(tmp_path):
    r = run("--scenario", "open_field", "--agents", "3", "--quiet", "--out", str(tmp_path / "c"), cwd=str(tmp_path))
    assert r.returncode == 0, r.stderr
