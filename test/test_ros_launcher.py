"""scripts/launch_swarm.py pieces without a full run: configuration, child commands and parameter
files, shutdown escalation (SIGINT -> SIGTERM -> SIGKILL, no orphans), domain choice, and the
standard swarm.launch.py (imported with ``launch`` when installed, else compiled and inspected)."""

from __future__ import annotations

import ast
import importlib.util
import os
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "swarm_core"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from launcher_harness import pid_alive  # noqa: E402

from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402

LAUNCH_FILE = ROOT / "src" / "swarm_sim" / "launch" / "swarm.launch.py"


@pytest.fixture(scope="module")
def launcher():
    spec = importlib.util.spec_from_file_location("launch_swarm", ROOT / "scripts" / "launch_swarm.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _cfg(launcher, argv):
    return launcher.load_config(launcher.parse_args(argv))


def test_config_file_then_command_line(launcher, tmp_path):
    cfg = _cfg(launcher, [])
    assert cfg["scenario"] == "narrow_corners" and cfg["agents"] == 10 and cfg["seed"] == 1 and cfg["rate"] == 0
    cfg = _cfg(launcher, ["--agents", "4", "--seed", "7", "--rate", "2.5", "--set", "v_max=1.0",
                          "--set", "target=[50, 60]", "--agents-per-process", "2"])
    assert (cfg["agents"], cfg["seed"], cfg["rate"], cfg["agents_per_process"]) == (4, 7, 2.5, 2)
    assert cfg["overrides"] == {"v_max": 1.0, "target": [50, 60]}
    own = tmp_path / "c.yaml"
    own.write_text("scenario: open_field\nagents: 6\noverrides: {dt: 0.1}\nworld_sim: {step_timeout: 5.0}\n")
    cfg = _cfg(launcher, ["--config", str(own), "--set", "v_max=2"])
    assert cfg["scenario"] == "open_field" and cfg["overrides"] == {"dt": 0.1, "v_max": 2}
    assert cfg["world_sim"]["step_timeout"] == 5.0 and cfg["shutdown"]["sigint_timeout"] == 10.0


@pytest.mark.parametrize("text, argv, word", [
    ("agentz: 3\n", [], "agentz"),
    ("world_sim: {step_timout: 3}\n", [], "step_timout"),
    ("shutdown: {sigint_timeout: -1}\n", [], "sigint_timeout"),
    ("agents: ten\n", [], "agents"),
    ("scenario: [1, 2\n", [], "YAML"),
    ("", ["--set", "novalue"], "--set"),
    ("", ["--agents-per-process", "0"], "agents_per_process"),
    ("", ["--domain-id", "300"], "domain"),
])
def test_bad_configuration_is_one_clear_error(launcher, tmp_path, text, argv, word):
    own = tmp_path / "c.yaml"
    own.write_text(text)
    with pytest.raises(ConfigError) as err:
        _cfg(launcher, ["--config", str(own), *argv])
    assert word in str(err.value) and "Fix:" in str(err.value)


def test_child_commands_and_parameter_files(launcher, tmp_path):
    if not (ROOT / "install" / "swarm_sim" / "lib" / "swarm_sim" / "world_sim").is_file():
        pytest.fail("the colcon install is not built. Fix: run scripts/bootstrap.sh (scripts/test builds first)")
    cfg = _cfg(launcher, ["--agents", "10", "--set", "v_max=1.0"])
    s = load_scenario(cfg["scenario"], n_agents=10, seed=cfg["seed"], overrides=cfg["overrides"], check_path=False)
    cmds = launcher.build_commands(cfg, s, tmp_path)
    names = [n for n, _ in cmds]
    assert names[:2] == ["world_sim", "central"] and names[2:] == [f"robot_{i}" for i in range(10)]
    assert cmds[2][1][0].endswith("lib/swarm_agent/agent_node") and "agent_id:=0" in cmds[2][1]
    mission = yaml.safe_load((tmp_path / "params" / "mission.yaml").read_text())["/**"]["ros__parameters"]
    assert mission["scenario"] == "narrow_corners" and mission["n_agents"] == 10 and mission["seed"] == 1
    assert mission["lockstep"] is True and yaml.safe_load(mission["overrides"]) == {"v_max": 1.0}
    sim = yaml.safe_load((tmp_path / "params" / "world_sim.yaml").read_text())["/world_sim"]["ros__parameters"]
    assert sim["mode"] == "lockstep" and sim["out_dir"] == str(tmp_path) and "use_sim_time" not in sim

    cfg = _cfg(launcher, ["--agents", "10", "--agents-per-process", "4", "--rate", "3"])
    cmds = launcher.build_commands(cfg, s, tmp_path / "g")
    groups = [c for n, c in cmds[2:]]
    assert len(groups) == 3 and all(g[0].endswith("lib/swarm_agent/agent_group") for g in groups)
    assert [(g[g.index("-p") + 1], g[-1]) for g in groups] == [("first_id:=0", "count:=4"), ("first_id:=4", "count:=4"),
                                                               ("first_id:=8", "count:=2")]
    sim = yaml.safe_load((tmp_path / "g" / "params" / "world_sim.yaml").read_text())["/world_sim"]["ros__parameters"]
    assert sim["mode"] == "realtime" and sim["rate"] == 3.0
    # real time: plans and command trajectories cover wall time at rate 3 (swarm_core.realtime_margins)
    agents = yaml.safe_load((tmp_path / "g" / "params" / "mission.yaml").read_text())["/**"]["ros__parameters"]
    assert agents["lockstep"] is False and agents["plan_latency"] == pytest.approx(1.0) and agents["cmd_horizon"] == 60
    assert agents["control_every"] == 2  # 60 samples per wall second, at most 30 control ticks
    assert "plan_latency" not in mission and "cmd_horizon" not in mission  # lockstep: the agents' defaults


STUBBORN = """
import signal, subprocess, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
kid = subprocess.Popen([sys.executable, "-c", "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(600)"])
print(kid.pid, flush=True)
time.sleep(600)
"""


def test_stop_all_escalates_and_leaves_no_orphans(launcher, tmp_path):
    polite = launcher.Child("polite", [sys.executable, "-c", "import time; print('up', flush=True); time.sleep(600)"],
                            dict(os.environ), tmp_path)
    stubborn = launcher.Child("stubborn", [sys.executable, "-c", STUBBORN], dict(os.environ), tmp_path)
    grandchild = None
    try:
        end = time.monotonic() + 20
        # both children past interpreter start-up (a SIGINT during it ends Python with 1, not by the signal)
        while time.monotonic() < end and not ((tmp_path / "stubborn.log").read_text().strip()
                                              and (tmp_path / "polite.log").read_text().strip()):
            time.sleep(0.05)
        grandchild = int((tmp_path / "stubborn.log").read_text().split()[0])
        assert pid_alive(grandchild)
        t0 = time.monotonic()
        launcher.stop_all([polite, stubborn], sigint_timeout=0.5, sigterm_timeout=0.5)
        assert time.monotonic() - t0 < 10
        assert polite.proc.returncode == -signal.SIGINT, "a well-behaved child ends on the forwarded SIGINT"
        assert stubborn.proc.returncode == -signal.SIGKILL, "SIGINT and SIGTERM ignored: SIGKILL"
        end = time.monotonic() + 5
        while time.monotonic() < end and pid_alive(grandchild):
            time.sleep(0.05)
        assert not pid_alive(grandchild), "the child's own child was left behind"
    finally:
        for c in (polite, stubborn):
            if c.proc.poll() is None:
                os.killpg(c.pid, signal.SIGKILL)
                c.proc.wait()
        if grandchild and pid_alive(grandchild):
            os.kill(grandchild, signal.SIGKILL)


def test_free_domain_id_is_in_range_and_claimed(launcher):
    from swarm_ros import domain_claim

    picked = [launcher.free_domain_id(seed) for seed in (0, 1, 12345, os.getpid())]
    assert all(1 <= d <= 101 for d in picked)
    assert all(domain_claim.claimed(d) for d in picked)
    assert len(set(picked)) == len(picked), f"a claimed domain was picked twice: {picked}"


_CLAIMER = r"""
import sys, time
from swarm_ros import domain_claim
assert domain_claim.claim(int(sys.argv[1]), sys.argv[2])
print("claimed", flush=True)
time.sleep(600)
"""


def test_a_domain_claimed_by_another_process_is_refused_until_it_dies(tmp_path):
    import subprocess

    from swarm_ros import domain_claim

    child = subprocess.Popen([sys.executable, "-c", _CLAIMER, "42", str(tmp_path)], stdout=subprocess.PIPE, text=True,
                             stdin=subprocess.DEVNULL)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "claimed"
        assert domain_claim.claimed(42, str(tmp_path))
        assert not domain_claim.claim(42, str(tmp_path))
        assert not domain_claim.claimed(43, str(tmp_path)) and domain_claim.claim(43, str(tmp_path))
        child.kill()
        child.wait(timeout=10)
        assert not domain_claim.claimed(42, str(tmp_path))
        assert domain_claim.claim(42, str(tmp_path))
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=10)


def test_standard_launch_file():
    source = LAUNCH_FILE.read_text()
    tree = ast.parse(source, filename=str(LAUNCH_FILE))
    compile(tree, str(LAUNCH_FILE), "exec")
    funcs = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in funcs
    for exe in ("world_sim", "central_node", "agent_node"):
        assert f'executable="{exe}"' in source
    assert "OnProcessExit(target_action=world_sim" in source  # the launch ends with world_sim
    if importlib.util.find_spec("launch") is None or importlib.util.find_spec("launch_ros") is None:
        return  # ros2 launch is not installable here: compile-only (users with ROS get the import below)
    from launch import LaunchContext
    from launch.actions import EmitEvent, OpaqueFunction, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch.events.process import ProcessExited
    from launch_ros.actions import Node

    spec = importlib.util.spec_from_file_location("swarm_launch", LAUNCH_FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ld = mod.generate_launch_description()
    assert ld.entities
    # launch's shutdown escalation as the launcher's (config/default.yaml: 10 s SIGINT, 5 s SIGTERM)
    defaults = {a.name: a.default_value[0].perform(None) for a in ld.get_launch_arguments()}
    shutdown = yaml.safe_load((ROOT / "config" / "default.yaml").read_text())["shutdown"]
    assert float(defaults["sigterm_timeout"]) == shutdown["sigint_timeout"]
    assert float(defaults["sigkill_timeout"]) == shutdown["sigterm_timeout"]
    # the node actions as ros2 launch builds them for n_agents:=3 (the other arguments' defaults)
    context = LaunchContext()
    context.launch_configurations.update({a.name: "".join(s.perform(context) for s in a.default_value)
                                          for a in ld.get_launch_arguments()})
    context.launch_configurations.update({"n_agents": "3", "out_dir": "/tmp/unused"})
    actions = [a for e in ld.entities if isinstance(e, OpaqueFunction) for a in e.execute(context)]
    nodes = [a for a in actions if isinstance(a, Node)]
    assert [n.node_executable for n in nodes] == ["world_sim", "central_node"] + ["agent_node"] * 3
    world_sim = nodes[0]
    handlers = [a.event_handler for a in actions if isinstance(a, RegisterEventHandler)]
    assert len(handlers) == 1 and isinstance(handlers[0], OnProcessExit)
    handler = handlers[0]

    def exited(action, code):
        return ProcessExited(action=action, name="world_sim-1", cmd=["world_sim"], cwd=None, env=None, pid=1,
                             returncode=code)

    assert not handler.matches(exited(nodes[1], 0)), "only world_sim's exit ends the launch"
    assert handler.matches(exited(world_sim, 0))
    # arrived: a Shutdown event (everyone gets SIGINT), ros2 launch returns 0
    (emit,) = handler.handle(exited(world_sim, 0), context)
    assert isinstance(emit, EmitEvent) and isinstance(emit.event, Shutdown)
    # failed: an exception, which LaunchService.run() turns into a shutdown and exit status 1
    with pytest.raises(mod.MissionNotArrived, match="exited with 1"):
        handler.handle(exited(world_sim, 1), context)
    # already shutting down (Ctrl-C): nothing more, no error
    context._set_is_shutdown(True)
    assert handler.handle(exited(world_sim, 130), context) is None


def test_children_die_with_a_killed_launcher(tmp_path):
    """Even when the launcher itself is SIGKILLed its children get SIGTERM (PR_SET_PDEATHSIG)."""
    script = tmp_path / "mini_launcher.py"
    script.write_text(f"""
import importlib.util, os, sys, time
spec = importlib.util.spec_from_file_location("launch_swarm", {str(ROOT / 'scripts' / 'launch_swarm.py')!r})
mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)
from pathlib import Path
c = mod.Child("sleeper", [sys.executable, "-c", "import time; time.sleep(600)"], dict(os.environ), Path({str(tmp_path)!r}))
print(c.pid, flush=True)
time.sleep(600)
""")
    import subprocess
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, start_new_session=True)
    child = None
    try:
        child = int(proc.stdout.readline())
        assert pid_alive(child)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        end = time.monotonic() + 10
        while time.monotonic() < end and pid_alive(child):
            time.sleep(0.05)
        assert not pid_alive(child), "the child outlived its killed launcher"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        if child and pid_alive(child):
            os.kill(child, signal.SIGKILL)
