"""Suite-wide settings and checks.

* Every bag the suite records is checked for consistency (:func:`swarm_core.results.bagcheck.bag_problems`:
  metadata.yaml, MCAP Statistics and the file agree, every message decodes with its own schema,
  rosbags opens it) when the session ends; an inconsistent one fails the run, naming it. Tests that
  damage bags on purpose carry ``@pytest.mark.damaged_bags`` and their ``tmp_path`` is not swept.
* ``ros_workspace``: the fixture every ROS test that does not import ROS at module level depends
  on; it fails (never skips) with the fix named when the workspace is not built or not sourced
  (:func:`workspace_check.require_workspace`, the same check the ROS test modules run before their
  imports).
* Two workers (``scripts/test`` runs pytest-xdist ``-n 2 --dist loadgroup``; ``SWARM_TEST_WORKERS=1`` runs
  serially): every test of a module that starts DDS participants, node processes or a launcher (:func:`_starts_ros`)
  is in the xdist group ``ros``, which one worker runs alone, one test after another, as the serial suite did.
  The pure-Python tests run on the other worker meanwhile: at most one more busy core beside a ROS test, the
  loaded machine the timing-sensitive tests must stand anyway (the brief's standard).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from workspace_check import require_workspace

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT / "src" / "swarm_core") not in sys.path:
    sys.path.insert(0, str(_ROOT / "src" / "swarm_core"))


_EXEMPT: set[Path] = set()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "damaged_bags: the test damages bags on purpose (not swept for consistency)")


#: Words in a test module's source that mean it may start DDS participants or processes (ROS nodes, a launcher,
#: the scripts that run them): rclpy or the project's ROS packages, the harnesses, subprocesses.
_ROS_WORDS = ("rclpy", "swarm_ros", "swarm_msgs", "ros_harness", "launcher_harness", "lockstep_world", "subprocess",
              "ros_workspace", "scripts/", "SCRIPTS")
#: Modules with such words that start no DDS participant and no node: they use ROS message types, serialise CDR,
#: write bags, import the launcher's module or run a headless script (simulate.py, report.py).
_NO_ROS_ANYWAY = {"test_bag_writer.py", "test_bandwidth.py", "test_core_cli.py", "test_core_layers.py",
                  "test_launch_defaults.py", "test_launcher_topology.py", "test_markers_build.py",
                  "test_package_deps.py", "test_report_data.py", "test_report_figures.py", "test_ros_convert.py",
                  "test_suite_rules.py"}
_ROS_MODULES: dict[Path, bool] = {}


def _starts_ros(path: Path) -> bool:
    """True when the test module at ``path`` may start ROS (see :data:`_ROS_WORDS`); read once per module."""
    if path not in _ROS_MODULES:
        text = path.read_text(encoding="utf-8")
        _ROS_MODULES[path] = path.name not in _NO_ROS_ANYWAY and any(word in text for word in _ROS_WORDS)
    return _ROS_MODULES[path]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The ROS tests share one xdist group, so one worker runs them in turn (module docstring)."""
    for item in items:
        if _starts_ros(Path(str(item.path))):
            item.add_marker(pytest.mark.xdist_group("ros"))


@pytest.fixture(autouse=True)
def _damaged_bags_exempt(request: pytest.FixtureRequest) -> None:
    if request.node.get_closest_marker("damaged_bags") is not None:
        _EXEMPT.add(Path(request.getfixturevalue("tmp_path")).resolve())


def _bag_dirs(root: Path) -> list[Path]:
    dirs = {p.parent.resolve() for p in root.rglob("metadata.yaml")} | {p.parent.resolve() for p in root.rglob("*.mcap")}
    return sorted(d for d in dirs if not any(d == e or e in d.parents for e in _EXEMPT))


@pytest.fixture(scope="session", autouse=True)
def _every_recorded_bag_is_consistent(tmp_path_factory: pytest.TempPathFactory):
    """At the end of the session: every bag under the session's temp dir is consistent."""
    yield
    from swarm_core.results.bagcheck import bag_problems

    root = tmp_path_factory.getbasetemp()
    dirs = _bag_dirs(root)
    # every message of every bag is decoded (about 1.3 s per 25,000 messages): one worker per core, spawned
    # (not forked from this process, whose DDS threads may hold locks)
    with ProcessPoolExecutor(max_workers=max(1, min(len(dirs), os.cpu_count() or 1)),
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        bad = [problem for problems in pool.map(bag_problems, dirs) for problem in problems] if dirs else []
    checked = len(dirs)
    print(f"\nconftest: checked {checked} recorded bag(s) for consistency, {len(bad)} problem(s)")
    if bad:
        pytest.fail("inconsistent bags recorded by the suite:\n  " + "\n  ".join(bad[:20]), pytrace=False)


@pytest.fixture(scope="session")
def ros_workspace() -> None:
    require_workspace()
