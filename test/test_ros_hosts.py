"""``launch_swarm.py --hosts K`` and ``--discovery server`` (scripts/launcher/).

* K = 4 network namespaces, lockstep, ``open_field`` N = 4: every node runs in the namespace of its
  host (world_sim and central on host 0, agents spread over 1..3), no node maps a Fast DDS
  shared-memory segment (UDPv4 only), and the mission figures equal the single-host run's
  (run at the same time; 1e-9) and the headless runner's; afterwards no namespace, veth, bridge
  or process of the run is left;
* SIGINT to the launcher, and SIGKILL of the launcher (its janitor then cleans up), leave nothing
  behind either;
* without root: one clear line (reason and fix), exit 2, nothing started;
* the discovery server: the mission arrives with every node a client of the launcher's server (a
  simple-discovery participant does not see the nodes; a super client of the server does), the
  server is stopped afterwards; and the same across 3 hosts;
* ``--transport udp`` on this host (what ``auto`` picks for large swarms): no node maps a Fast DDS
  shared-memory segment, an agent group included, and the figures equal the headless runner's.

These tests need root (network namespaces), as CI has: without it they fail saying so.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "swarm_core"))
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from launcher_harness import child_pids, kill_group, pid_alive, start_launcher  # noqa: E402

from swarm_core.mission import HeadlessMission  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402

LAUNCHER = ROOT / "scripts" / "launch_swarm.py"
FIGURES = ("reached_target", "object_broken", "failure_reason", "collisions", "steps", "master_id", "regions",
           "phase1_time_s", "phase2_time_s", "total_time_s", "max_strain", "min_clearance",
           "mean_formation_error_phase2")

pytestmark = pytest.mark.usefixtures("ros_workspace")


@pytest.fixture(scope="module", autouse=True)
def _root() -> None:
    if os.geteuid() != 0:
        pytest.fail("--hosts needs root (network namespaces). Fix: run the suite as root (CI does)")


def _domain(offset: int) -> int:
    from ros_harness import domain_id
    return domain_id(offset)


def _leftovers(tag: int) -> list[str]:
    """This run's namespaces and links that still exist."""
    from launcher.hosts import links_of, namespaces_of
    return namespaces_of(str(tag)) + links_of(str(tag))


def _netns_inode(path: str) -> int | None:
    try:
        return os.stat(path).st_ino
    except OSError:
        return None


def _shm_segments(pid: int) -> list[str]:
    """Fast DDS shared-memory files the process maps (``/dev/shm/fastrtps_*``)."""
    try:
        return sorted({line.split()[-1] for line in Path(f"/proc/{pid}/maps").read_text().splitlines()
                       if "/dev/shm/fastrtps" in line})
    except OSError:
        return []


def _assert_same_figures(run: dict, ref: dict) -> None:
    """The mission figures of ``run`` equal ``ref``'s: floats to 1e-9, the rest exactly."""
    for key in FIGURES:
        a, b = run[key], ref[key]
        if isinstance(a, float):
            assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9), (key, a, b)
        else:
            assert a == b, (key, a, b)


def _wait_clock(out: Path, proc: subprocess.Popen, timeout: float = 180) -> bool:
    from ros_harness import wait_until
    log = out / "logs" / "world_sim.log"
    return wait_until(lambda: proc.poll() is not None or
                      (log.is_file() and "starting the clock" in log.read_text(errors="replace")), timeout, 0.1) \
        and proc.poll() is None


def test_four_hosts_lockstep_equals_the_single_host_run_over_udp_only_and_leaves_nothing(tmp_path):
    base = ["--scenario", "open_field", "--agents", "4", "--seed", "1", "--rate", "0"]
    multi, single = tmp_path / "hosts4", tmp_path / "single"
    pm, em = start_launcher([*base, "--hosts", "4", "--out", str(multi), "--domain-id", str(_domain(81))],
                    tmp_path / "hosts4.txt")
    ps, es = start_launcher([*base, "--out", str(single), "--domain-id", str(_domain(82))], tmp_path / "single.txt")
    ns: dict[str, int | None] = {}  # network namespace (inode) of each node, read from the kernel
    shm: dict[str, list[str]] = {}
    try:
        assert _wait_clock(multi, pm), (tmp_path / "hosts4.txt").read_text()[-3000:]
        text = (tmp_path / "hosts4.txt").read_text()
        names = ["world_sim", "central"] + [f"robot_{i}" for i in range(4)]
        for name, pid in zip(names, child_pids(text)):
            ns[name] = _netns_inode(f"/proc/{pid}/ns/net")
            shm[name] = _shm_segments(pid)
        code_m = pm.wait(timeout=600)
        code_s = ps.wait(timeout=600)
    finally:
        kill_group(pm)
        kill_group(ps)
        em.close()
        es.close()
    text = (tmp_path / "hosts4.txt").read_text()
    assert code_m == 0, text[-3000:]
    assert code_s == 0, (tmp_path / "single.txt").read_text()[-3000:]

    # placement: world_sim and central share host 0's namespace; the agents are on hosts 1..3
    pids = child_pids(text)
    assert len(pids) == 6
    root_ns = _netns_inode("/proc/self/ns/net")
    assert len(set(ns.values())) == 4 and root_ns not in ns.values() and None not in ns.values(), ns
    assert ns["world_sim"] == ns["central"] and ns["robot_0"] != ns["world_sim"], ns
    assert ns["robot_0"] == ns["robot_3"] and len({ns[f"robot_{i}"] for i in range(3)} | {ns["world_sim"]}) == 4, ns
    assert all(not segs for segs in shm.values()), f"shared memory mapped: {shm}"

    # the figures equal the single-host run's and the headless runner's
    rm = json.loads((multi / "summary.json").read_text())
    rs = json.loads((single / "summary.json").read_text())
    head = HeadlessMission(load_scenario("open_field", n_agents=4, seed=1), seed=1).run().summary
    assert rm["reached_target"] is True and rm["hosts"] == 4
    assert rm["process_hosts"] == {"world_sim": 0, "central": 0, "robot_0": 1, "robot_1": 2, "robot_2": 3,
                                   "robot_3": 1}
    for ref in (rs, head):
        _assert_same_figures(rm, ref)

    # nothing left: no namespace, veth or bridge of this run, no process
    assert _leftovers(pm.pid) == []
    assert not [p for p in pids if pid_alive(p)]


def test_udp_on_the_loopback_uses_no_shared_memory_and_equals_headless(tmp_path):
    out = tmp_path / "run"
    proc, err = start_launcher(["--scenario", "open_field", "--agents", "4", "--seed", "1", "--rate", "0",
                                "--agents-per-process", "2", "--transport", "udp", "--out", str(out),
                                "--domain-id", str(_domain(86))], tmp_path / "stderr.txt")
    shm: dict[int, list[str]] = {}
    try:
        assert _wait_clock(out, proc), (tmp_path / "stderr.txt").read_text()[-3000:]
        pids = child_pids((tmp_path / "stderr.txt").read_text())
        assert len(pids) == 4  # world_sim, central, two groups of two
        shm = {pid: _shm_segments(pid) for pid in pids}
        code = proc.wait(timeout=600)
    finally:
        kill_group(proc)
        err.close()
    text = (tmp_path / "stderr.txt").read_text()
    assert code == 0, text[-3000:]
    assert "Fast DDS over UDPv4 on the loopback only" in text, text
    assert all(not segs for segs in shm.values()), f"shared memory mapped: {shm}"
    xml = (out / "dds" / "loopback.xml").read_text()
    assert "<address>127.0.0.1</address>" in xml and "<receiveBufferSize>" in xml, xml
    summary = json.loads((out / "summary.json").read_text())
    assert summary["transport"] == "udp" and summary["hosts"] == 0
    head = HeadlessMission(load_scenario("open_field", n_agents=4, seed=1), seed=1).run().summary
    _assert_same_figures(summary, head)
    assert not [p for p in pids if pid_alive(p)]


@pytest.mark.parametrize("how", ["sigint", "sigkill"])
def test_interrupted_or_killed_launcher_leaves_no_namespace_bridge_or_process(tmp_path, how):
    from ros_harness import wait_until

    out = tmp_path / "run"
    proc, err = start_launcher(["--scenario", "open_field", "--agents", "3", "--hosts", "3", "--out", str(out),
                        "--domain-id", str(_domain(83 if how == "sigint" else 84))], tmp_path / "stderr.txt")
    try:
        assert _wait_clock(out, proc), (tmp_path / "stderr.txt").read_text()[-3000:]
        assert len(_leftovers(proc.pid)) == 3 + 1 + 3, "3 namespaces, the bridge and 3 veths while running"
        pids = child_pids((tmp_path / "stderr.txt").read_text())
        os.kill(proc.pid, signal.SIGINT if how == "sigint" else signal.SIGKILL)
        code = proc.wait(timeout=60)
    finally:
        kill_group(proc)
        err.close()
    text = (tmp_path / "stderr.txt").read_text()
    if how == "sigint":
        assert code == 130, text[-2000:]
        assert "Traceback" not in text
        assert _leftovers(proc.pid) == [], "the launcher itself removes everything"
    else:
        assert code == -signal.SIGKILL
        # the janitor notices the launcher's end and removes the rest
        assert wait_until(lambda: not _leftovers(proc.pid) and not [p for p in pids if pid_alive(p)], 60, 0.2), \
            (_leftovers(proc.pid), [p for p in pids if pid_alive(p)])
    assert len(pids) == 5 and not [p for p in pids if pid_alive(p)]


def test_without_root_one_clear_line_and_nothing_started(tmp_path):
    code = ("import os, sys; os.geteuid = lambda: 1000; sys.argv[0] = %r; "
            "sys.path.insert(0, %r); import launch_swarm; sys.exit(launch_swarm.run(sys.argv[1:]))"
            % (str(LAUNCHER), str(ROOT / "scripts")))
    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-c", code, "--hosts", "4", "--no-progress", "--out", str(out)],
                         capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    text = res.stderr.strip()
    assert res.returncode == 2, text
    assert len(text.splitlines()) == 1 and "Traceback" not in text, text
    assert "--hosts" in text and "root" in text and "Fix:" in text, text
    assert not out.exists(), "nothing may start"


def _probe(env: dict[str, str], seconds: float) -> str:
    """Whether a fresh participant with ``env`` sees the /swarm/status topic within ``seconds``."""
    code = ("import sys, time, rclpy\n"
            "rclpy.init(); n = rclpy.create_node('probe'); end = time.monotonic() + float(sys.argv[1])\n"
            "seen = False\n"
            "while time.monotonic() < end and not seen:\n"
            "    rclpy.spin_once(n, timeout_sec=0.1)\n"
            "    seen = '/swarm/status' in [t for t, _ in n.get_topic_names_and_types()]\n"
            "print('seen' if seen else 'unseen')\n")
    res = subprocess.run([sys.executable, "-c", code, str(seconds)], env=env, capture_output=True, text=True,
                         timeout=seconds + 60, stdin=subprocess.DEVNULL)
    return res.stdout.strip().splitlines()[-1] if res.stdout.strip() else f"probe failed: {res.stderr[-500:]}"


def test_discovery_server_mission_arrives_with_every_node_a_client_of_it(tmp_path):
    domain = _domain(85)
    out = tmp_path / "run"
    proc, err = start_launcher(["--scenario", "open_field", "--agents", "3", "--discovery", "server", "--out", str(out),
                        "--domain-id", str(domain)], tmp_path / "stderr.txt")
    try:
        assert _wait_clock(out, proc), (tmp_path / "stderr.txt").read_text()[-3000:]
        text = (tmp_path / "stderr.txt").read_text()
        m = re.search(r"discovery server at (127\.0\.0\.1:\d+)", text)
        assert m, text
        env = {k: v for k, v in os.environ.items() if k not in ("ROS_DISCOVERY_SERVER", "ROS_SUPER_CLIENT")}
        env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        # a super client of the server is told about every endpoint; a simple-discovery participant
        # hears nothing: the nodes announce themselves to the server only
        assert _probe(dict(env, ROS_DISCOVERY_SERVER=m.group(1), ROS_SUPER_CLIENT="TRUE"), 30) == "seen"
        assert _probe(env, 5) == "unseen"
        code = proc.wait(timeout=600)
    finally:
        kill_group(proc)
        err.close()
    text = (tmp_path / "stderr.txt").read_text()
    assert code == 0, text[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reached_target"] is True and summary["discovery"] == "server"
    log = (out / "logs" / "discovery_server.log").read_text()
    assert "Server is running" in log and "Server shut down" in log, log


def test_discovery_server_across_three_hosts(tmp_path):
    out = tmp_path / "run"
    proc, err = start_launcher(["--scenario", "open_field", "--agents", "3", "--hosts", "3", "--discovery", "server",
                        "--out", str(out), "--domain-id", str(_domain(86)), "--set", "max_time=3.0"],
                       tmp_path / "stderr.txt")
    try:
        code = proc.wait(timeout=300)
    finally:
        kill_group(proc)
        err.close()
    text = (tmp_path / "stderr.txt").read_text()
    # max_time cuts the mission short (exit 1, "time limit"): what counts is that every node matched
    # through the server on host 0 and the steps ran
    assert code == 1, text[-3000:]
    assert re.search(r"discovery server at 10\.\d+\.\d+\.1:11811", text), text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] >= 30 and summary["startup_wall_time_s"] > 0, summary
    sim_log = (out / "logs" / "world_sim.log").read_text()
    assert "starting the clock" in sim_log
    assert _leftovers(proc.pid) == []
    assert not [p for p in child_pids(text) if pid_alive(p)]


def test_benchmark_discovery_quick_prints_both_modes(tmp_path):
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark_discovery.py"), "--quick",
                          "--out", str(tmp_path / "bench")], capture_output=True, text=True, timeout=900,
                         stdin=subprocess.DEVNULL, env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    rows = [line for line in res.stdout.splitlines() if line.startswith("| 6 |")]
    assert [r.split("|")[5].strip() for r in rows] == ["simple", "server"], res.stdout
    for r in rows:
        cells = [c.strip() for c in r.split("|")[1:-1]]
        discovery, waited, first_step = float(cells[5]), float(cells[6]), float(cells[7])
        assert 0 <= waited <= discovery <= first_step, r  # world_sim waits within the start-up; step 0 after it
    runs = json.loads((tmp_path / "bench" / "benchmark_discovery.json").read_text())
    assert len(runs) == 2 and all(r["steps"] >= 1 and r["processes"] == 5 for r in runs), runs
