"""Is the ROS 2 workspace built and sourced? The one check behind every ROS test (itself ROS-free).

A ROS test must fail, never skip, when the workspace is missing, and name the fix. Modules that
import ROS packages at module level call :func:`require_workspace` before those imports: a
fixture would come too late, the import error happens while pytest collects the module (the
failure then shows as a collection error carrying the message below). Every other ROS test asks
for the ``ros_workspace`` fixture of ``test/conftest.py``, which calls the same function.
"""

from __future__ import annotations

import functools
import importlib
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: (package, executable) of every node the tests start as a process.
EXECUTABLES = (("swarm_sim", "world_sim"), ("swarm_central", "central_node"), ("swarm_agent", "agent_node"),
               ("swarm_agent", "agent_group"))
#: Modules the ROS tests import: rclpy (the venv or /opt/ros), the built messages and nodes (install/).
MODULES = ("rclpy", "swarm_msgs.msg", "swarm_agent.agent_node", "swarm_central.central_node", "swarm_sim.world_sim")
FIX_BUILD = "run scripts/bootstrap.sh (or scripts/test, which builds first)"
FIX_SOURCE = "run through scripts/test, or '. scripts/env.sh' first"


def install_prefix() -> Path:
    """The colcon install the tests run against: the first of COLCON_PREFIX_PATH, else ``install/``."""
    first = os.environ.get("COLCON_PREFIX_PATH", "").split(os.pathsep)[0]
    return Path(first) if first else ROOT / "install"


def executable(package: str, name: str) -> Path:
    """Path of an installed node executable (``<prefix>/<package>/lib/<package>/<name>``)."""
    return install_prefix() / package / "lib" / package / name


@functools.lru_cache(maxsize=1)
def workspace_problem() -> str | None:
    """One line "what is wrong. Fix: ..." when the workspace is not built or not importable, else None."""
    missing = [str(p) for p in (executable(pkg, exe) for pkg, exe in EXECUTABLES) if not p.is_file()]
    if missing:
        return f"the colcon install is not built ({', '.join(missing)} missing). Fix: {FIX_BUILD}"
    for name in MODULES:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            return f"the ROS 2 workspace is not importable ({exc}). Fix: {FIX_SOURCE}"
    return None


def require_workspace() -> None:
    """Fail the calling test (or the collection of the calling module) when the workspace is not usable."""
    problem = workspace_problem()
    if problem:
        pytest.fail(problem, pytrace=False)
