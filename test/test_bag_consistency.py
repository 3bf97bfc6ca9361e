"""Bags stay whole: the consistency check itself, and writes cut short by an exception (issue 12).

The defect: SIGINT made rclpy's handler chain to Python's, which raised KeyboardInterrupt in the
middle of a recorder callback, half-way through an MCAP Message record; the next record (the
final status) was swallowed by it and the bag was unreadable (``../shared/evidence/sigint-bag-*``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap import data_stream
from rosbags.typesys import Stores, get_typestore

from swarm_core.results.bagcheck import bag_problems
from swarm_core.results.bagio import BagWriter, MessageDefinitionResolver, qos_dict, read_bag

REPO = Path(__file__).resolve().parents[1]
EVIDENCE = REPO.parent / "shared" / "evidence" / "sigint-bag-2026-12-16"


@pytest.fixture(scope="module")
def resolver() -> MessageDefinitionResolver:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    prefixes += [str(p) for p in (REPO / "install").glob("*") if (p / "share").is_dir()]
    return MessageDefinitionResolver(prefixes)


def _strings(n: int) -> list[bytes]:
    store = get_typestore(Stores.ROS2_JAZZY)
    cls = store.types["std_msgs/msg/String"]
    return [bytes(store.serialize_cdr(cls(data=f"message {i} " + "x" * (i % 50)), "std_msgs/msg/String"))
            for i in range(n)]


@pytest.mark.skipif(not EVIDENCE.is_dir(), reason="needs ../shared/evidence (the project's shared folder)")
@pytest.mark.damaged_bags
def test_check_finds_the_evidence_bag_defect() -> None:
    problems = bag_problems(EVIDENCE)
    assert any("/robot_4/scan" in p and "CDR header" in p for p in problems)
    assert any("/swarm/status" in p and "messages in the file 2122" in p for p in problems)


@pytest.mark.damaged_bags
def test_check_finds_truncation_and_count_mismatch(tmp_path, resolver) -> None:
    data = _strings(30)
    bag = BagWriter(tmp_path / "bag", resolver=resolver, flush_interval_s=-1)
    bag.add_topic("/a", "std_msgs/msg/String", [qos_dict()])
    for i, d in enumerate(data):
        bag.write("/a", d, i)
    bag.close()
    assert bag_problems(tmp_path / "bag") == []
    meta = tmp_path / "bag" / "metadata.yaml"
    meta.write_text(meta.read_text().replace("message_count: 30", "message_count: 31", 1))
    assert any("metadata.yaml" in p for p in bag_problems(tmp_path / "bag"))
    mcap = tmp_path / "bag" / "bag_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[:-40])
    assert any("no MCAP summary" in p or "unreadable" in p for p in bag_problems(tmp_path / "bag"))


# every write8/write call of Message.write, and calls inside a chunk's finalisation
@pytest.mark.parametrize("fail_at", [1, 2, 3, 5, 8, 13, 40, 97, 150])
def test_write_cut_short_by_keyboard_interrupt_loses_nothing(tmp_path, resolver, monkeypatch, fail_at) -> None:
    """An exception raised inside the MCAP writer mid-record: the bag is rebuilt, every message kept."""
    data = _strings(60)
    bag = BagWriter(tmp_path / "bag", resolver=resolver, flush_interval_s=-1, chunk_size=600)
    bag.add_topic("/a", "std_msgs/msg/String", [qos_dict()])
    bag.add_topic("/b", "std_msgs/msg/String", [qos_dict()])
    calls = {"n": 0}
    real_write = data_stream.RecordBuilder.write

    def flaky_write(self, payload):  # every field of every record goes through here
        calls["n"] += 1
        if calls["n"] == 40 * 7 + fail_at:  # after 40 whole messages (7 calls each)
            raise KeyboardInterrupt
        return real_write(self, payload)

    monkeypatch.setattr(data_stream.RecordBuilder, "write", flaky_write)
    written = []
    with pytest.raises(KeyboardInterrupt):
        for i, d in enumerate(data):
            topic = "/a" if i % 2 else "/b"
            written.append((topic, i, d))
            bag.write(topic, d, i)
    monkeypatch.setattr(data_stream.RecordBuilder, "write", real_write)
    bag.write("/b", data[-1], 10_000)  # what world_sim's record_interrupted does next
    written.append(("/b", 10_000, data[-1]))
    bag.close()
    assert bag_problems(tmp_path / "bag") == []
    got = [(m.topic, m.log_time_ns, m.data) for m in read_bag(tmp_path / "bag")]
    assert sorted(got) == sorted(written)
    assert not list((tmp_path / "bag").glob("*.torn"))


_RECORDING_NODE = r"""
import sys, time
from swarm_ros.node_common import init_ros
from swarm_core.results.bagio import BagWriter, qos_dict
stop = init_ros() if sys.argv[2] == "init_ros" else None
if stop is None:
    import rclpy, signal
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a foreground process
    rclpy.init()
from rclpy.serialization import serialize_message
from std_msgs.msg import String
bag = BagWriter(sys.argv[1], flush_interval_s=0.2)
bag.add_topic("/a", "std_msgs/msg/String", [qos_dict()])
a = serialize_message(String(data="a" * 60))
print("ready", flush=True)
t = 0
try:
    while stop is None or not stop.requested:
        t += 1
        bag.write("/a", a, t)
except KeyboardInterrupt:
    pass
finally:
    bag.write("/a", a, t + 1)
    bag.close()
print("wrote", t + 1, flush=True)
"""


@pytest.mark.parametrize("mode", ["init_ros", "rclpy_default"])
def test_sigint_while_recording_leaves_a_consistent_bag(tmp_path, mode) -> None:
    """A process recording flat out gets SIGINT at random moments: every bag consistent, nothing lost.

    ``init_ros`` (the nodes' way) never raises from the signal; with rclpy's default handlers the
    KeyboardInterrupt lands inside the writer about one run in three, and the writer rebuilds.
    """
    env = dict(os.environ, PYTHONUNBUFFERED="1", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    for k in range(4):
        out = tmp_path / f"bag{k}"
        proc = subprocess.Popen([sys.executable, "-c", _RECORDING_NODE, str(out), mode], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == "ready"
            time.sleep(0.05 + 0.11 * k)
            proc.send_signal(signal.SIGINT)
            stdout, stderr = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert proc.returncode == 0, stderr
        assert "Traceback" not in stderr
        assert bag_problems(out) == []
        attempted = int(stdout.split("wrote")[1])  # the interrupt may land between t += 1 and write()
        assert sum(1 for _ in read_bag(out)) in (attempted, attempted - 1)
