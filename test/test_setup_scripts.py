"""The set-up scripts: valid bash, clear failures before touching anything, a usable env.sh."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = ["scripts/bootstrap.sh", "scripts/env.sh", "scripts/run", "scripts/test", ".ci/run"]


@pytest.mark.parametrize("script", SCRIPTS)
def test_scripts_parse_and_are_executable(script):
    path = REPO / script
    subprocess.run(["bash", "-n", str(path)], check=True, timeout=30)
    if script != "scripts/env.sh":  # sourced, not executed
        assert os.access(path, os.X_OK), f"{script} is not executable"


def _bootstrap(*args: str, **env: str) -> subprocess.CompletedProcess:
    full_env = {k: v for k, v in os.environ.items() if k not in ("ROS_DISTRO", "SWARM_BOOTSTRAP_MODE")}
    full_env.update(env)
    return subprocess.run(["bash", str(REPO / "scripts" / "bootstrap.sh"), *args], cwd="/",
                          capture_output=True, text=True, env=full_env, timeout=60)


def test_bootstrap_rejects_unknown_option():
    proc = _bootstrap("--bogus")
    assert proc.returncode == 2
    assert "unknown option '--bogus'" in proc.stderr


def test_bootstrap_names_the_fix_when_python311_is_missing():
    proc = _bootstrap("--venv", SWARM_PYTHON="python3.no-such-version")
    assert proc.returncode == 1
    assert "python3.no-such-version' not found" in proc.stderr
    assert "Fix:" in proc.stderr and "Traceback" not in proc.stderr


def test_bootstrap_stock_mode_needs_a_sourced_jazzy():
    proc = _bootstrap("--stock")
    assert proc.returncode == 1
    assert "source /opt/ros/jazzy/setup.bash" in proc.stderr


def test_env_sh_gives_ros_and_core_from_any_directory(tmp_path, ros_workspace):
    code = ('set -euo pipefail; . "$1"; python -c "import rclpy, swarm_msgs.msg, swarm_core.results.bagio; '
            'import swarm_core, os; print(swarm_core.__file__); print(os.environ[\'AMENT_PREFIX_PATH\'])"')
    proc = subprocess.run(["bash", "-c", code, "x", str(REPO / "scripts" / "env.sh")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120,
                          env={"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    core_file, prefixes = proc.stdout.splitlines()[-2:]
    assert core_file.startswith(str(REPO / "src" / "swarm_core"))
    assert str(REPO / "install" / "swarm_msgs") in prefixes.split(os.pathsep)
