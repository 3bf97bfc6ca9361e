"""Rules the test suite keeps (issue 8): no test skips itself silently, tests share helpers through the
harness modules instead of importing each other, and a wait polls a condition instead of sleeping."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TEST_DIR = Path(__file__).resolve().parent
MODULES = sorted(TEST_DIR.glob("*.py"))
TEST_MODULES = {p.stem for p in MODULES if p.stem.startswith("test_")}
#: time.sleep outside a polling loop, on purpose: what it is for.
SLEEP_ALLOWED = {
    "test_bag_consistency.py": "SIGINT at chosen moments of a recording (the moment is the test)",
}


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_no_silent_skip_of_ros_tests(path):
    """A missing workspace fails with the fix named (workspace_check / the ros_workspace fixture)."""
    calls = [n.lineno for n in ast.walk(_tree(path)) if isinstance(n, ast.Attribute) and n.attr == "importorskip"]
    assert not calls, f"{path.name}:{calls[0]}: pytest.importorskip skips silently; use ros_harness / ros_workspace"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_tests_do_not_import_each_other(path):
    """Shared helpers live in the harness modules (ros_harness, lockstep_world, report_fixture, workspace_check)."""
    for node in ast.walk(_tree(path)):
        names = [node.module] if isinstance(node, ast.ImportFrom) and node.module else \
            [a.name for a in node.names] if isinstance(node, ast.Import) else []
        for name in names:
            assert name.split(".")[0] not in TEST_MODULES - {path.stem}, \
                f"{path.name}:{node.lineno} imports the test module {name}; move the helper into the harness"


def _sleeps_outside_loops(tree: ast.Module) -> list[int]:
    out: list[int] = []

    def visit(node: ast.AST, in_while: bool) -> None:
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "sleep" \
                and isinstance(node.func.value, ast.Name) and node.func.value.id == "time" and not in_while:
            out.append(node.lineno)
        for child in ast.iter_child_nodes(node):
            visit(child, in_while or isinstance(node, ast.While))

    visit(tree, False)
    return out


@pytest.mark.parametrize("path", [p for p in MODULES if p.name not in SLEEP_ALLOWED], ids=lambda p: p.name)
def test_waits_poll_a_condition(path):
    """``time.sleep`` only as the period of a ``while`` loop that re-checks its condition (ros_harness.wait_until)."""
    lines = _sleeps_outside_loops(_tree(path))
    assert not lines, f"{path.name}:{lines[0]}: time.sleep outside a polling loop; wait on the condition instead"


def test_modules_run_beside_the_ros_tests_start_no_participant():
    """conftest's pure-Python exceptions (run on the second xdist worker, beside a ROS test) start no DDS participant,
    no node and no process that could: else two ROS tests would share the machine's domains and cores."""
    import conftest

    starts = ("Harness(", "start_launcher(", "rclpy.init(", "create_node(", "run_node_main(", "Popen(", "Listener(")
    assert conftest._NO_ROS_ANYWAY <= {p.name for p in MODULES}, "a listed module does not exist"
    for name in sorted(conftest._NO_ROS_ANYWAY - {Path(__file__).name}):  # this module names the calls above
        text = (TEST_DIR / name).read_text(encoding="utf-8")
        found = [w for w in starts if w in text]
        assert not found, f"{name} calls {found}: it starts ROS, so it belongs in the xdist group 'ros' (conftest)"
    assert conftest._starts_ros(TEST_DIR / "test_ros_e2e.py") and not conftest._starts_ros(TEST_DIR / "test_core_mission.py")
