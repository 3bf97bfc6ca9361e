"""scripts/replay.py: recorded messages come back on their topics, in order, with their types, QoS and /clock."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from ros_harness import REPLAY, Listener, domain_env, domain_id, script_module, start_replay, stop, wait_until

from report_fixture import FixtureRun, write_mission_bag  # noqa: E402  (after the workspace check)
from geometry_msgs.msg import PoseArray  # noqa: E402
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from swarm_msgs.msg import MissionStatus  # noqa: E402

replay = script_module("replay")


def _domain_id(offset: int) -> int:
    """A free ROS domain id for this module's test ``offset`` (ros_harness probes the DDS ports)."""
    return domain_id(60 + offset)


@pytest.fixture(scope="module")
def bag_run(tmp_path_factory) -> FixtureRun:
    return write_mission_bag(tmp_path_factory.mktemp("replay_run"), n_agents=4, seed=5, fail=True, markers_every=10)


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def test_subscriber_gets_recorded_messages_in_order_with_types_and_clock(bag_run) -> None:
    dom = _domain_id(1)
    listener = Listener(dom)
    proc = None
    try:
        proc = start_replay(dom, str(bag_run.run_dir), "--rate", "10", "--topics", "/swarm/status", "/swarm/poses",
                      "/world/obstacles", "/robot_0/scan", "--wait-for", "/swarm/status", "/swarm/poses",
                      "/robot_0/scan", "/clock", "/world/obstacles", "--min-depth", "5000")
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        n_status = bag_run.counts["/swarm/status"]
        assert wait_until(lambda: listener.count("/swarm/status") >= n_status and
                           listener.count("/swarm/poses") >= bag_run.counts["/swarm/poses"], 10)
        with listener.lock:
            got = {k: list(v) for k, v in listener.got.items()}
    finally:
        if proc is not None:
            stop(proc)
        listener.close()
    status = got["/swarm/status"]
    assert all(isinstance(m, MissionStatus) for m in status)
    assert [m.step for m in status] == list(range(n_status))  # every status, in recorded order
    assert status[-1].phase == MissionStatus.FAILED and status[-1].failure_reason == bag_run.failure_reason
    poses = got["/swarm/poses"]
    assert all(isinstance(m, PoseArray) and len(m.poses) == bag_run.n_agents for m in poses)
    recorded_t = [k * bag_run.dt for k in range(len(bag_run.positions))]
    assert [_stamp(m) for m in poses] == pytest.approx(recorded_t, abs=1e-6)
    assert abs(poses[7].poses[2].position.x - bag_run.positions[7][2, 0]) < 1e-12
    obstacles = got["/world/obstacles"]
    assert len(obstacles) == 1 and obstacles[0].scenario == "report_fixture" and len(obstacles[0].obstacles) == 3
    scans = got["/robot_0/scan"]  # best effort: allowed to lose a few, never to reorder
    assert len(scans) >= 0.9 * bag_run.counts["/robot_0/scan"]
    scan_t = [_stamp(m) for m in scans]
    assert scan_t == sorted(scan_t) and all(isinstance(m, LaserScan) for m in scans)
    clock = [m.clock.sec + 1e-9 * m.clock.nanosec for m in got["/clock"]]
    assert clock == sorted(clock)  # /clock never goes back within one pass
    assert clock[0] == pytest.approx(0.0, abs=1e-9)
    assert clock[-1] == pytest.approx(recorded_t[-1], abs=1e-6)
    clock_ns = {m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in got["/clock"]}
    assert set(bag_run.clock_ns) <= clock_ns  # the clock passes through every recorded step time


def test_start_skips_but_latched_state_arrives(bag_run) -> None:
    dom = _domain_id(2)
    listener = Listener(dom)
    proc = None
    try:
        proc = start_replay(dom, str(bag_run.bag_dir), "--rate", "20", "--start", "15", "--topics", "/swarm/status",
                      "/world/obstacles", "--wait-for", "/swarm/status", "/world/obstacles", "/clock", "--quiet")
        _out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        expected = [k for k in range(bag_run.counts["/swarm/status"]) if k * bag_run.dt >= 15.0 - 1e-9]
        assert wait_until(lambda: listener.count("/swarm/status") >= len(expected), 10)
        assert wait_until(lambda: listener.count("/world/obstacles") >= 1, 5)
        with listener.lock:
            steps = [m.step for m in listener.got["/swarm/status"]]
            clock = [m.clock.sec + 1e-9 * m.clock.nanosec for m in listener.got["/clock"]]
    finally:
        if proc is not None:
            stop(proc)
        listener.close()
    assert steps == expected
    assert min(clock) >= 15.0 - 1e-9


def test_loop_uses_recorded_qos_and_sigint_stops_cleanly(bag_run) -> None:
    dom = _domain_id(3)
    listener = Listener(dom)
    proc = None
    try:
        proc = start_replay(dom, str(bag_run.run_dir), "--rate", "5", "--loop", "--topics", "/world/obstacles",
                      "/robot_0/scan", "/swarm/status")
        assert wait_until(lambda: listener.count("/swarm/status") > 3, 30), "replay never delivered"
        infos = {}
        for topic in ("/world/obstacles", "/robot_0/scan", "/swarm/status"):
            assert wait_until(lambda t=topic: len(listener.node.get_publishers_info_by_topic(t)) > 0, 10)
            infos[topic] = listener.node.get_publishers_info_by_topic(topic)[0].qos_profile
        assert infos["/world/obstacles"].durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert infos["/world/obstacles"].reliability == ReliabilityPolicy.RELIABLE
        assert infos["/robot_0/scan"].reliability == ReliabilityPolicy.BEST_EFFORT
        assert infos["/swarm/status"].durability == DurabilityPolicy.VOLATILE
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
        assert proc.returncode == 0, err
        assert "stopped" in out and "Traceback" not in err
    finally:
        if proc is not None:
            stop(proc)
        listener.close()


def test_qos_from_recorded_profiles() -> None:
    names = replay.qos_from_recorded([{"history": "keep_last", "depth": 1, "reliability": "reliable",
                                       "durability": "transient_local",
                                       "deadline": {"sec": 9223372036, "nsec": 854775807}}], "/x")
    assert names.durability == DurabilityPolicy.TRANSIENT_LOCAL and names.depth == 1
    numbers = replay.qos_from_recorded([{"history": 1, "depth": 5, "reliability": 2, "durability": 2}], "/x")
    assert numbers.reliability == ReliabilityPolicy.BEST_EFFORT and numbers.durability == DurabilityPolicy.VOLATILE
    mixed = replay.qos_from_recorded([{"depth": 1, "reliability": "reliable", "durability": "transient_local"},
                                      {"depth": 10, "reliability": "best_effort", "durability": "volatile"}], "/x")
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT and mixed.durability == DurabilityPolicy.VOLATILE
    assert mixed.depth == 10
    assert replay.qos_from_recorded([], "/x").reliability == ReliabilityPolicy.RELIABLE


@pytest.mark.damaged_bags  # case "truncated" cuts a copy of the bag short on purpose
@pytest.mark.parametrize("case", ["missing", "truncated", "bad_rate", "bad_topic", "start_past_end"])
def test_bad_input_one_line_error_exit_2(case: str, bag_run, tmp_path) -> None:
    args = [str(bag_run.run_dir)]
    if case == "missing":
        args = [str(tmp_path / "nope")]
    elif case == "truncated":
        import shutil
        shutil.copytree(bag_run.bag_dir, tmp_path / "bag")
        mcap = next((tmp_path / "bag").glob("*.mcap"))
        mcap.write_bytes(mcap.read_bytes()[:-100])
        args = [str(tmp_path / "bag")]
    elif case == "bad_rate":
        args += ["--rate", "0"]
    elif case == "bad_topic":
        args += ["--topics", "/not/recorded"]
    elif case == "start_past_end":
        args += ["--start", "1e6"]
    res = subprocess.run([sys.executable, str(REPLAY), *args], capture_output=True, text=True, timeout=60,
                         env=domain_env(_domain_id(4)))
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("replay: error: ") and "Fix:" in lines[0]


def test_no_clock_replays_the_recorded_clock_topic(bag_run) -> None:
    dom = _domain_id(5)
    listener = Listener(dom)
    proc = None
    try:
        proc = start_replay(dom, str(bag_run.run_dir), "--rate", "20", "--no-clock", "--wait-for", "/clock", "/swarm/status",
                      "--min-depth", "5000", "--quiet")
        _out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        assert wait_until(lambda: listener.count("/clock") >= bag_run.counts["/clock"], 10)
        with listener.lock:
            clock_ns = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in listener.got["/clock"]]
    finally:
        if proc is not None:
            stop(proc)
        listener.close()
    assert clock_ns == bag_run.clock_ns  # exactly the recorded /clock messages, no generated ones
