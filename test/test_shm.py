"""Fast DDS shared-memory files: the step-0 stall's mechanism, the run's domain-scoped clean, the detection.

``test_deleted_port_stalls_later_peers`` runs two real processes: a subscriber whose listening port
file is deleted from /dev/shm while it runs no longer receives from a publisher that starts
afterwards, although the publisher matches it (the stall's signature: peers seen, no sample taken),
and :func:`swarm_ros.shm.deleted_in_use` names the port. The control run (nothing deleted) shows the
same set-up delivers. The clean is tested on a scratch directory with real flocks, the start-up gate
with real processes (one holder at a time, a frozen holder passed after the timeout, a killed one
freed by the kernel, a node holding it while it is built and not after).
"""

from __future__ import annotations

import fcntl
import mmap
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_harness import domain_env, domain_id, stop, wait_until  # noqa: E402

from swarm_ros import shm  # noqa: E402

pytestmark = pytest.mark.usefixtures("ros_workspace")

_SUB = r"""
import sys, rclpy
from std_msgs.msg import String
rclpy.init()
n = rclpy.create_node("shm_sub")
def cb(m):
    print("got", m.data, flush=True)
n.create_subscription(String, "/shm_probe", cb, 10)
print("ready", flush=True)
rclpy.spin(n)
"""

_PUB = r"""
import rclpy
from std_msgs.msg import String
rclpy.init()
n = rclpy.create_node("shm_pub")
p = n.create_publisher(String, "/shm_probe", 10)
state = {"i": 0, "said": False}
def tick():
    if p.get_subscription_count() > 0 and not state["said"]:
        print("matched", flush=True)
        state["said"] = True
    state["i"] += 1
    p.publish(String(data=str(state["i"])))
n.create_timer(0.05, tick)
rclpy.spin(n)
"""


class _Proc:
    """A python -c child in a domain; its stdout lines collected by a reader thread."""

    def __init__(self, code: str, env: dict[str, str]) -> None:
        import threading  # noqa: PLC0415

        self.proc = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True)
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.strip())

    def count(self, prefix: str) -> int:
        return sum(1 for x in list(self.lines) if x.startswith(prefix))


def _user_port_files(pid: int, domain: int) -> list[str]:
    """The /dev/shm port files of the domain's range that ``pid`` maps (its listening ports)."""
    text = Path(f"/proc/{pid}/maps").read_text()
    ports = shm.domain_ports(domain)
    names = set()
    for line in text.splitlines():
        part = line.rsplit("/", 1)[-1]
        if part.startswith("fastrtps_port") and part[len("fastrtps_port"):].isdigit() \
                and int(part[len("fastrtps_port"):]) in ports:
            names.add(part)
    return sorted(names)


@pytest.mark.parametrize("delete", [False, True], ids=["control", "port-deleted"])
def test_deleted_port_stalls_later_peers(delete: bool) -> None:
    dom = domain_id(61 + int(delete))
    env = domain_env(dom)
    sub = _Proc(_SUB, env)
    pub = None
    try:
        assert wait_until(lambda: sub.count("ready") > 0 and _user_port_files(sub.proc.pid, dom), 30), sub.lines
        ports = _user_port_files(sub.proc.pid, dom)
        if delete:
            for name in ports:  # this test's own participant, in this test's own domain
                (shm.SHM_DIR / name).unlink()
            assert sorted(set(shm.deleted_in_use(sub.proc.pid)) & set(ports)) == ports
        else:
            assert not set(shm.deleted_in_use(sub.proc.pid)) & set(ports)
        pub = _Proc(_PUB, env)
        assert wait_until(lambda: pub.count("matched") > 0, 30), f"publisher never matched: {pub.lines}"
        # up to 3 s of publishing at 20 Hz after the match (all 3 s when nothing arrives)
        wait_until(lambda: sub.count("got") > 0, 3.0)
        got = sub.count("got")
        if delete:
            assert got == 0, f"the subscriber received {got} samples through a deleted port: Fast DDS changed"
        else:
            assert got > 0, "control run: nothing delivered"
    finally:
        for p in (pub, sub):
            if p is not None:
                stop(p.proc)


def _file(d: Path, name: str) -> Path:
    p = d / name
    p.write_bytes(b"x")
    return p


def test_clean_removes_only_this_domains_unheld_ports(tmp_path: Path) -> None:
    d = 7
    base = 7400 + 250 * d
    stale = [f"fastrtps_port{base + 11}", f"fastrtps_port{base + 11}_el", f"sem.fastrtps_port{base + 11}_mutex"]
    bare = [f"fastrtps_port{base + 13}"]  # a segment whose listener closed cleanly (no lock file)
    held = [f"fastrtps_port{base + 15}", f"fastrtps_port{base + 15}_sl", f"sem.fastrtps_port{base + 15}_mutex"]
    other = [f"fastrtps_port{base + 250 + 11}", f"fastrtps_port{base + 250 + 11}_el",  # domain d + 1
             "fastrtps_port7000", "fastrtps_port7000_el",  # per-participant, any domain: Fast DDS's own
             "fastrtps_0123456789abcdef", "fastrtps_0123456789abcdef_el", "unrelated"]
    for name in stale + bare + held + other:
        _file(tmp_path, name)
    fd = os.open(tmp_path / held[1], os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_SH)  # a live listener holds its shared lock
    try:
        removed = shm.clean_domain_files(d, tmp_path)
    finally:
        os.close(fd)
    assert sorted(removed) == sorted(stale + bare)
    assert sorted(os.listdir(tmp_path)) == sorted(held + other)


def _own_port(path: Path) -> tuple[mmap.mmap, int]:
    """Map a fake port segment at ``path`` and hold its ``_el`` lock file open, as the port's listener does."""
    path.write_bytes(b"\0" * mmap.PAGESIZE)
    with open(path, "r+b") as f:
        m = mmap.mmap(f.fileno(), mmap.PAGESIZE)
    lock = path.with_name(path.name + "_el")
    lock.write_bytes(b"")
    return m, os.open(lock, os.O_RDWR)


def test_deleted_in_use_names_an_unlinked_mapping(tmp_path: Path) -> None:
    path = tmp_path / "fastrtps_port31999"
    m, fd = _own_port(path)
    peer = tmp_path / "fastrtps_port31998"  # a peer's port this process writes to: mapped, lock file not held
    peer.write_bytes(b"\0" * mmap.PAGESIZE)
    with open(peer, "r+b") as f:
        m2 = mmap.mmap(f.fileno(), mmap.PAGESIZE)
    try:
        assert shm.deleted_in_use() == []
        path.unlink()
        peer.unlink()
        assert shm.deleted_in_use() == ["fastrtps_port31999"]
        assert shm.deleted_in_use(os.getpid()) == ["fastrtps_port31999"]
        assert "fastrtps_port31999" in shm.describe_deleted("robot_3", ["fastrtps_port31999"])
    finally:
        m.close()
        m2.close()
        os.close(fd)
    assert shm.deleted_in_use(99999999) == []


def test_launcher_names_a_node_whose_port_was_deleted(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``launch_swarm.ShmWatch`` checks its children's maps; a deleted in-use port is named once."""
    from ros_harness import script_module  # noqa: PLC0415

    launcher = script_module("launch_swarm")

    class _Me:  # a stand-in child: this test process
        name = "robot_3"
        pid = os.getpid()

        def poll(self) -> None:
            return None

    path = tmp_path / "fastrtps_port31997"
    m, fd = _own_port(path)
    try:
        watch = launcher.ShmWatch(period=0.0)
        watch.check([_Me()])
        assert watch.found == {}
        path.unlink()
        watch.check([_Me()])
        watch.check([_Me()], force=True)
        assert watch.found == {"robot_3": ["fastrtps_port31997"]}
        err = capsys.readouterr().err
        assert err.count("robot_3: its Fast DDS shared-memory file(s) fastrtps_port31997 were deleted") == 1
    finally:
        m.close()
        os.close(fd)


def test_launcher_restarts_an_agent_before_the_start_and_only_names_the_sim(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Before the start an agent (or central) is restarted, at most ``max_restarts`` times; the sim only named."""
    from ros_harness import script_module  # noqa: PLC0415

    launcher = script_module("launch_swarm")
    restartable = sys.modules["launcher.shm_watch"].restartable
    assert [restartable(n) for n in ("robot_12", "central", "agents_0-4", "world_sim", "object_monitor",
                                              "bag_recorder", "robot_1_driver", "pose_source")] == \
        [True, True, True, False, False, False, False, False]

    class _Child:  # a stand-in child: this test process, whose restarts are counted
        def __init__(self, name: str) -> None:
            self.name, self.pid, self.reasons = name, os.getpid(), []

        def poll(self) -> None:
            return None

        def restart(self, reason: str) -> None:
            self.reasons.append(reason)

    path = tmp_path / "fastrtps_port31996"
    m, fd = _own_port(path)
    try:
        path.unlink()
        agent, sim = _Child("robot_1"), _Child("world_sim")
        watch = launcher.ShmWatch(period=0.0, max_restarts=2)
        for _ in range(3):
            watch.check([sim, agent], before_start=True)
        assert len(agent.reasons) == 2 and "fastrtps_port31996" in agent.reasons[0]
        assert watch.restarted == {"robot_1": [["fastrtps_port31996"], ["fastrtps_port31996"]]}
        assert watch.found == {"world_sim": ["fastrtps_port31996"], "robot_1": ["fastrtps_port31996"]}
        assert sim.reasons == []
        err = capsys.readouterr().err
        assert err.count("restarted it before the mission started") == 2 and "restart 2 of 2" in err
        late = _Child("robot_2")
        watch.check([late], before_start=False)  # the mission runs: a restart would change it
        assert late.reasons == [] and watch.found["robot_2"] == ["fastrtps_port31996"]
    finally:
        m.close()
        os.close(fd)


def test_listening_ports_are_the_ports_whose_lock_file_a_process_holds_open(tmp_path: Path) -> None:
    """A port is ``pid``'s own when ``pid`` holds its ``_el``/``_sl`` lock file open (a writer only maps it)."""
    for name in ("fastrtps_port31990_el", "fastrtps_port31992_sl", "fastrtps_port31993"):
        (tmp_path / name).write_bytes(b"")
    assert shm.listening_ports() == []
    fds = [os.open(tmp_path / n, os.O_RDWR) for n in ("fastrtps_port31990_el", "fastrtps_port31992_sl",
                                                      "fastrtps_port31993")]
    try:
        assert shm.listening_ports() == ["fastrtps_port31990", "fastrtps_port31992"]
        assert shm.listening_ports(os.getpid()) == ["fastrtps_port31990", "fastrtps_port31992"]
        (tmp_path / "fastrtps_port31990_el").unlink()  # Fast DDS's zombie reset removes the lock file too
        assert shm.listening_ports() == ["fastrtps_port31990", "fastrtps_port31992"]
        assert shm.listening_ports(99999999) == []
    finally:
        for fd in fds:
            os.close(fd)


def test_deleted_data_segments_are_not_reported(tmp_path: Path) -> None:
    """A writer's data segment (``fastrtps_<16 hex>``) is unlinked by its owner on exit while readers map it."""
    path = tmp_path / "fastrtps_0123456789abcdef"
    path.write_bytes(b"\0" * mmap.PAGESIZE)
    with open(path, "r+b") as f:
        m = mmap.mmap(f.fileno(), mmap.PAGESIZE)
    try:
        path.unlink()
        assert shm.deleted_in_use() == []
    finally:
        m.close()


_NODE = r"""
import time, rclpy
from swarm_ros.node_common import init_ros
init_ros()
n = rclpy.create_node("shm_zombie_probe")
print("up", flush=True)
end = time.monotonic() + 60
while time.monotonic() < end:
    time.sleep(0.1)
"""


def test_fast_dds_warnings_show_a_port_reset() -> None:
    """With SWARM_DDS_WARNINGS=1 a node's output names the zombie port Fast DDS resets (swarm_ros.dds_log).

    A participant of this test's domain is SIGKILLed (its listening port stays behind, a zombie);
    the next one takes the same port number, and Fast DDS resets it: a Warning it prints only at
    the raised verbosity. Without the variable nothing is printed (the control).
    """
    dom = domain_id(63)
    port = 7400 + 250 * dom + 11  # participant 0's user-data unicast port (RTPS 9.6.1.1, d3 = 11)
    outputs = {}
    for flag in ("1", "0"):
        env = dict(domain_env(dom), SWARM_DDS_WARNINGS="1")
        first = _Proc(_NODE, env)
        try:
            assert wait_until(lambda: first.count("up") > 0 and (shm.SHM_DIR / f"fastrtps_port{port}").exists(), 30), \
                first.lines
        finally:
            first.proc.kill()  # SIGKILL: the port and its lock file stay behind
            first.proc.wait(timeout=10)
        env["SWARM_DDS_WARNINGS"] = flag
        second = _Proc(_NODE, env)
        try:
            assert wait_until(lambda: second.count("up") > 0, 30), second.lines
            wait_until(lambda: any(f"Port {port} Zombie" in x for x in second.lines), 3.0)
            outputs[flag] = list(second.lines)
        finally:
            stop(second.proc)
    assert any(f"Port {port} Zombie. Reset the port" in x for x in outputs["1"]), outputs["1"]
    assert not any("Zombie" in x for x in outputs["0"]), outputs["0"]


# ------------------------------------------------------------------ the start-up gate (swarm_ros.startup_gate)
_HOLDER = r"""
import sys, time
from swarm_ros import startup_gate
assert startup_gate.acquire() == "", "the holder did not get the gate"
print("held", flush=True)
time.sleep(float(sys.argv[1]))
startup_gate.release()
print("released", flush=True)
time.sleep(600)
"""


def _holder(gate: Path, hold_s: float) -> subprocess.Popen:
    env = dict(os.environ, SWARM_DDS_STARTUP_LOCK=str(gate))
    p = subprocess.Popen([sys.executable, "-c", _HOLDER, str(hold_s)], env=env, stdout=subprocess.PIPE, text=True,
                         stdin=subprocess.DEVNULL)
    assert p.stdout is not None and p.stdout.readline().strip() == "held"
    return p


def test_startup_gate_lets_one_process_in_at_a_time(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from swarm_ros import startup_gate  # noqa: PLC0415
    import time  # noqa: PLC0415

    gate = tmp_path / "gate.lock"
    monkeypatch.setenv(startup_gate.ENV, str(gate))
    holder = _holder(gate, 1.0)
    try:
        t0 = time.monotonic()
        assert startup_gate.acquire(timeout_s=20) == ""
        waited = time.monotonic() - t0
        assert startup_gate.held()
        assert waited >= 0.5, f"got the gate after {waited:.2f} s while another process held it for 1 s"
        startup_gate.release()
        startup_gate.release()  # idempotent
        assert not startup_gate.held()
    finally:
        stop(holder)


def test_startup_gate_times_out_on_a_frozen_holder_and_frees_on_a_killed_one(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from swarm_ros import startup_gate  # noqa: PLC0415

    gate = tmp_path / "gate.lock"
    monkeypatch.setenv(startup_gate.ENV, str(gate))
    holder = _holder(gate, 600)
    try:
        note = startup_gate.acquire(timeout_s=0.3)
        assert "still held by another process" in note and not startup_gate.held()
        holder.kill()  # the kernel drops a dead holder's flock
        holder.wait(timeout=10)
        assert startup_gate.acquire(timeout_s=5) == "" and startup_gate.held()
    finally:
        startup_gate.release()
        stop(holder)
    monkeypatch.setenv(startup_gate.ENV, "off")
    assert startup_gate.acquire() == "" and not startup_gate.held()


_NODE_MAIN = r"""
import sys
from rclpy.node import Node
from swarm_ros import node_common, startup_gate
seen = {}
def build():
    seen["building"] = startup_gate.held()
    return [Node("gate_probe")]
def done(_n):
    seen["spinning"] = startup_gate.held()
    return True
code = node_common.run_node_main("gate_probe", build, [], done=done)
print("held while building", seen["building"], "held while spinning", seen["spinning"], "exit", code, flush=True)
"""


def test_nodes_hold_the_gate_while_they_are_built_and_not_after(tmp_path: Path) -> None:
    env = dict(domain_env(domain_id(63)), SWARM_DDS_STARTUP_LOCK=str(tmp_path / "gate.lock"))
    out = subprocess.run([sys.executable, "-c", _NODE_MAIN], env=env, capture_output=True, text=True, timeout=60,
                         stdin=subprocess.DEVNULL)
    assert "held while building True held while spinning False exit 0" in out.stdout, (out.stdout, out.stderr)
