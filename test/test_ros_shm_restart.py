"""A node whose Fast DDS shared-memory port is deleted before the mission starts is restarted, and the run
arrives as headless (``scripts/launcher/shm_watch.py``; the start-up defect seen in a clean-clone CI run on
2026-12-20, where a peer found robot_4's live port ``NOT Healthy`` and removed it).

The run is held before its start without touching the DDS traffic: the test holds the run's start-up gate
(a private ``SWARM_DDS_STARTUP_LOCK`` file) until every child exists, then freezes robot_2 (SIGSTOP) before
it builds its participant, so world_sim keeps waiting for it. robot_1 is built meanwhile; the test removes
the segment files of the ports robot_1 listens on (``swarm_ros.shm.listening_ports``), as Fast DDS's health
check did, and waits for the launcher to restart robot_1. Then robot_2 goes on and the mission runs.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import sys
from pathlib import Path

from launcher_harness import ROOT, finish_launcher, kill_group, start_launcher, wait_for

sys.path.insert(0, str(ROOT / "src" / "swarm_core"))
sys.path.insert(0, str(ROOT / "src" / "swarm_ros"))

from swarm_core.mission import HeadlessMission  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402
from swarm_ros import shm  # noqa: E402

TARGET = [20, 20]
RESTARTED = "restarted it before the mission started"


def _agent_children(launcher_pid: int) -> dict[int, int]:
    """agent id -> PID of the launcher's agent_node children (``-p agent_id:=<i>`` on their command line)."""
    found: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            ppid = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
            argv = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid != launcher_pid:
            continue
        for arg in argv:
            if arg.startswith(b"agent_id:="):
                found[int(arg.split(b"=", 1)[1])] = int(entry)
    return found


def test_a_node_whose_port_is_deleted_before_the_start_is_restarted_and_the_run_arrives(tmp_path: Path) -> None:
    from ros_harness import domain_id  # noqa: PLC0415

    gate = tmp_path / "startup_gate.lock"
    out = tmp_path / "run"
    stderr = tmp_path / "stderr.txt"
    fd = os.open(gate, os.O_RDWR | os.O_CREAT, 0o666)
    fcntl.flock(fd, fcntl.LOCK_EX)  # every child waits at the gate until the test lets them in
    env = dict(os.environ, SWARM_DDS_STARTUP_LOCK=str(gate))
    proc, err = start_launcher(["--scenario", "open_field", "--agents", "3", "--seed", "1", "--rate", "0",
                                "--set", f"target={TARGET}", "--out", str(out), "--domain-id", str(domain_id(61))],
                               stderr, env=env)
    stopped: int | None = None
    try:
        agents = wait_for(lambda: (a := _agent_children(proc.pid)) and len(a) == 3 and a, 60,
                          "the three agent processes")
        stopped = agents[2]
        os.kill(stopped, signal.SIGSTOP)  # before its participant exists (the gate is still ours)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
        fd = -1
        log1 = out / "logs" / "robot_1.log"
        ports = wait_for(lambda: (
            "agent 1/3 up" in (log1.read_text(errors="replace") if log1.is_file() else "")
            and shm.listening_ports(agents[1])), 90, "robot_1 built and listening")
        for name in ports:
            (shm.SHM_DIR / name).unlink()  # what Fast DDS's failed health check did to robot_4's port
        wait_for(lambda: RESTARTED in stderr.read_text(errors="replace"), 60, "the launcher's restart line")
        assert "starting the clock" not in (out / "logs" / "world_sim.log").read_text(errors="replace")
        os.kill(stopped, signal.SIGCONT)
        stopped = None
        code, text = finish_launcher(proc, err, stderr, timeout=600)
    finally:
        if fd >= 0:
            os.close(fd)
        if stopped is not None:
            os.kill(stopped, signal.SIGCONT)
        kill_group(proc)
    assert code == 0, text[-3000:]
    assert text.count(RESTARTED) == 1 and "robot_1: its Fast DDS shared-memory file(s)" in text, text[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["dds_shm_restarted_before_start"] == {"robot_1": [ports]}
    assert "dds_shm_deleted_in_use" not in summary
    head = HeadlessMission(load_scenario("open_field", n_agents=3, seed=1, overrides={"target": TARGET}),
                           seed=1).run().summary
    assert summary["reached_target"] and head["reached_target"]
    for key in ("steps", "regions", "master_id", "collisions"):
        assert summary[key] == head[key], (key, summary[key], head[key])
    for key in ("phase1_time_s", "total_time_s"):
        assert abs(summary[key] - head[key]) <= 1e-9, (key, summary[key], head[key])
