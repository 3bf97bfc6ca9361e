"""swarm_ros.batch: the AgentBatch wire form (against rclpy's serialiser), the groups, the batcher's rules."""

from __future__ import annotations

import array

import pytest

from ros_harness import Harness  # noqa: F401  (first: names the fix when the workspace is not built)

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from swarm_core.errors import ConfigError  # noqa: E402
from swarm_msgs.msg import AgentBatch  # noqa: E402
from swarm_ros.batch import (ENTRY_TYPES, BatchedInputs, StepBatcher, batch_groups, batch_topic,  # noqa: E402
                             decode_batch, encode_batch)
from swarm_ros.cdr import TwistStampedTemplate  # noqa: E402

TPL = TwistStampedTemplate("world")


def _entries(stamp_ns: int, ids: list[int]) -> list[bytes]:
    return [TPL.serialize(stamp_ns, 0.1 * i, -0.2 * i) for i in ids]


@pytest.mark.parametrize("kind", sorted(ENTRY_TYPES))
@pytest.mark.parametrize("ids", [[], [7], [0, 1, 2], [10, 11, 12, 13, 14]])
def test_encoded_batch_is_what_rclpy_reads_and_writes(kind, ids):
    stamp_ns = 12_345_000_017
    entries = _entries(stamp_ns, ids)
    data = encode_batch(stamp_ns, kind, ids, entries)
    msg = deserialize_message(data, AgentBatch)
    assert (msg.stamp.sec, msg.stamp.nanosec) == (12, 345_000_017)
    assert msg.topic == kind and msg.type == ENTRY_TYPES[kind] and list(msg.agent_ids) == ids
    assert bytes(msg.data) == b"".join(entries)
    assert list(msg.offsets) == [sum(len(e) for e in entries[:j]) for j in range(len(ids) + 1)]
    # rclpy's bytes of the same message decode to the same entries (padding bytes may differ: Fast CDR leaves
    # them uninitialised, so the two byte strings are not compared)
    ours = serialize_message(msg)
    assert len(ours) == len(data)
    back = decode_batch(ours, 20)
    assert back.stamp_ns == stamp_ns and back.kind == kind and back.entries == list(zip(ids, entries))


def test_malformed_batches_are_refused_naming_what_is_wrong():
    good = AgentBatch(topic="cmd_vel", type=ENTRY_TYPES["cmd_vel"], agent_ids=[1, 2], offsets=[0, 3, 5],
                      data=array.array("B", b"abcde"))
    assert decode_batch(serialize_message(good), 3).entries == [(1, b"abc"), (2, b"de")]
    cases = {
        "not a batched kind": AgentBatch(topic="odom", type="nav_msgs/msg/Odometry", agent_ids=[], offsets=[0]),
        "do not cut": AgentBatch(topic="cmd_vel", type=ENTRY_TYPES["cmd_vel"], agent_ids=[1, 2], offsets=[0, 3],
                                 data=array.array("B", b"abc")),
        "is not in 0..2": AgentBatch(topic="cmd_vel", type=ENTRY_TYPES["cmd_vel"], agent_ids=[5], offsets=[0, 1],
                                     data=array.array("B", b"a")),
    }
    for words, msg in cases.items():
        with pytest.raises(ConfigError, match=words):
            decode_batch(serialize_message(msg), 3)
    with pytest.raises(ConfigError, match="malformed"):
        decode_batch(serialize_message(good)[:30], 3)
    with pytest.raises(ConfigError, match="malformed"):
        decode_batch(b"\x01\x00\x00\x00" + serialize_message(good)[4:], 3)  # big-endian CDR


def test_groups_are_the_launchers_runs_of_k_ids():
    assert batch_groups(7, 3) == [[0, 1, 2], [3, 4, 5], [6]]
    assert batch_groups(4, 4) == [[0, 1, 2, 3]]
    assert batch_topic([3, 4, 5], "scan") == "/agent_group_3to5/scan"
    with pytest.raises(ConfigError, match="agent_batch"):
        batch_groups(4, 0)
    with pytest.raises(ConfigError, match="is not batched"):
        batch_topic([0], "odom")


class _Pub:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def publish(self, data: bytes) -> None:
        self.sent.append(data)


class _Logger:
    def __init__(self) -> None:
        self.warnings: list[str] = []

    def warning(self, text: str, **_kw) -> None:
        self.warnings.append(text)


class _Node:
    def __init__(self) -> None:
        self.pubs: dict[str, _Pub] = {}
        self.subs: list[str] = []
        self.logger = _Logger()

    def create_publisher(self, _type, topic, _qos) -> _Pub:
        pub = self.pubs.setdefault(topic, _Pub())
        pub.topic_name = topic  # type: ignore[attr-defined]
        return pub

    def get_logger(self) -> _Logger:
        return self.logger

    def create_subscription(self, _type, topic, _cb, _qos, raw=False) -> str:
        self.subs.append(topic)
        return topic

    def destroy_subscription(self, sub) -> None:
        self.subs.remove(sub)


def test_batcher_writes_once_every_member_is_in_and_again_on_a_full_resend():
    node = _Node()
    b = StepBatcher(node, [4, 5, 6], {"cmd_vel": None, "scan": None}, AgentBatch)  # type: ignore[arg-type, dict-item]
    sent = node.pubs["/agent_group_4to6/cmd_vel"].sent
    e = _entries(100, [4, 5, 6])
    b.put("cmd_vel", 6, 100, e[2])
    b.put("cmd_vel", 4, 100, e[0])
    assert sent == [] and b.missing("cmd_vel") == [5]
    b.put("cmd_vel", 5, 100, e[1])
    assert len(sent) == 1 and decode_batch(sent[0], 10).entries == list(zip([4, 5, 6], e))  # in id order
    b.put("cmd_vel", 4, 50, e[0])  # an older step: ignored
    assert b.missing("cmd_vel") == [4, 5, 6] and len(sent) == 1
    for i, entry in zip([4, 5, 6], e):  # the same step again (re-sent while it stalls): written again once all are in
        b.put("cmd_vel", i, 100, entry)
    assert len(sent) == 2 and sent[1] == sent[0]
    b.put("cmd_vel", 4, 100, e[0])  # a partial re-send of a step already written, then the next step: not news
    f = _entries(200, [4, 5, 6])
    b.put("cmd_vel", 4, 200, f[0])
    assert node.logger.warnings == []
    b.put("cmd_vel", 5, 300, f[1])  # a newer stamp before the older batch was complete: the older one is dropped
    assert b.missing("cmd_vel") == [4, 6] and len(sent) == 2
    assert b.written == {"cmd_vel": 2, "scan": 0} and node.pubs["/agent_group_4to6/scan"].sent == []
    (warning,) = node.logger.warnings  # ... and said, naming who did not send
    assert "t = 0.00 s never got the entries of robot_5, robot_6" in warning and "/agent_group_4to6/cmd_vel" in warning


def test_a_reader_in_the_group_process_takes_its_own_groups_batches_in_process_and_reads_the_others():
    """BatchedInputs with ``local`` (a master in a group): no reader of its own group's batch topic; each batch the
    group writes reaches the handler right after it is published, with the same entry bytes, in id order, for the
    wanted agents only; destroy() stops it."""
    node = _Node()
    b = StepBatcher(node, [3, 4, 5], {"cmd_vel": None, "scan": None}, AgentBatch)  # type: ignore[arg-type, dict-item]
    got: list[tuple[int, bytes, int]] = []
    sent = node.pubs["/agent_group_3to5/scan"].sent
    inputs = BatchedInputs(node, "scan", 9, [0, 1, 2, 3, 5, 6, 7, 8], 3,  # type: ignore[arg-type]  # the reader: 4
                           lambda i, data: got.append((i, data, len(sent))), None, None, None, AgentBatch,  # type: ignore[arg-type]
                           local=b)
    assert node.subs == ["/agent_group_0to2/scan", "/agent_group_6to8/scan"]
    e = _entries(100, [3, 4, 5])
    b.put("scan", 5, 100, e[2])
    b.put("scan", 3, 100, e[0])
    assert got == []  # not before the batch is complete
    b.put("scan", 4, 100, e[1])
    assert got == [(3, e[0], 1), (5, e[2], 1)]  # after the write, in id order; agent 4 (the reader itself) not wanted
    b.put("cmd_vel", 3, 100, e[0])
    assert len(got) == 2  # another kind is not handed over
    inputs.destroy()
    assert node.subs == []
    for i, entry in zip([3, 4, 5], _entries(200, [3, 4, 5])):
        b.put("scan", i, 200, entry)
    assert len(got) == 2 and len(sent) == 2
