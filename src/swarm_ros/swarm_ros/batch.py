"""Batched step outputs of an agent group (lockstep): one sample per group and kind instead of one per agent.

In lockstep every agent writes two samples a step, its ``/robot_<i>/cmd_vel`` and ``/robot_<i>/scan``, and the
sim and the planners take N of each. At N = 300 (groups of 100) an agent group spent 29 % of its wall time in
``Publisher.publish`` (py-spy, 2026-12-21: about 300 us per write), and every received sample costs the reader's
participant a pass over its readers (Fast DDS, section "fewer messages" of the README). With the parameter
``agent_batch`` = K > 0 (the launcher sets it for lockstep runs of ``agent_group`` processes) the members of a
group hand their step outputs to the group's :class:`StepBatcher`, which writes one ``swarm_msgs/AgentBatch`` per
kind and step on ``/agent_group_<a>to<b>/cmd_vel`` and ``/agent_group_<a>to<b>/scan`` (:func:`batch_topic`) once
every member's entry of that stamp is in. Each entry is exactly the CDR bytes the member would have written on
its own topic, so the readers hand entries to the same per-agent handlers as before, and world_sim records each
entry under ``/robot_<i>/<topic>``: the bag is the one a run without batches writes (same topics, types and
bytes; the order of the entries within a step may differ).

Groups are the runs of K consecutive ids the launcher starts (:func:`batch_groups`); every node reads K from the
same mission parameters. The per-agent topics stay for single-agent processes and real robots (K = 0), and for
what batches do not cover: real time, timed plans (``--net``) and the decentralized strategy (launcher rules).

:func:`encode_batch` / :func:`decode_batch` write and read AgentBatch's CDR directly (little-endian, as every
ROS 2 RMW on x86 and ARM writes it; tested against rclpy's serialiser); :class:`BatchedInputs` is the one
subscription helper of a reader of per-agent samples that may come batched (central node, master role).
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from swarm_core.errors import ConfigError

from swarm_ros import topics

#: The per-robot topics a batch may carry (the last name below ``/robot_<i>``) and their entries' type.
ENTRY_TYPES = {"cmd_vel": "geometry_msgs/msg/TwistStamped", "scan": "sensor_msgs/msg/LaserScan"}
BATCH_TYPE = "swarm_msgs/msg/AgentBatch"

_ENCAPSULATION = b"\x00\x01\x00\x00"  # little-endian classic CDR
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_NS_PER_S = 1_000_000_000


def batch_groups(n_agents: int, k: int) -> list[list[int]]:
    """The groups of a run of ``n_agents`` batched by ``k`` > 0: ids 0..k-1, k..2k-1, ... (the last may be shorter),
    the ``agent_group`` processes the launcher starts for ``--agents-per-process k``."""
    if k < 1 or n_agents < 1:
        raise ConfigError("agent_batch", f"needs K >= 1 and N >= 1, got K = {k}, N = {n_agents}",
                          "pass agent_batch:=0 (per-agent topics) or the group size")
    return [list(range(a, min(a + k, n_agents))) for a in range(0, n_agents, k)]


def declare_batch(node: Node, lockstep: bool, params: Any) -> int:
    """Declare and check the parameter ``agent_batch`` (int, default 0): the size K of the batched agent groups of the
    run (0 = every agent on its own topics). Batches are for lockstep runs without timed plans and not with the
    decentralized strategy (its agents read each other's topics); ConfigError naming the fix otherwise."""
    k = node.declare_parameter("agent_batch", 0).value
    if not isinstance(k, int) or k < 0:
        raise ConfigError("agent_batch", f"must be an integer >= 0 (agents per batched group), got {k!r}",
                          "pass agent_batch:=0 (per-agent topics) or the agents per group process")
    if k and (not lockstep or params.plan_timing == "timed" or params.strategy == "decentralized"):
        raise ConfigError("agent_batch", f"{k} in a {'lockstep' if lockstep else 'real-time'} run with plan_timing "
                          f"'{params.plan_timing}' and strategy '{params.strategy}': batches are for lockstep runs "
                          "without timed plans (--net) and not with the decentralized strategy", "pass agent_batch:=0")
    return int(k)


def batch_topic(agent_ids: list[int], kind: str) -> str:
    """``/agent_group_<a>to<b>/<kind>``: the AgentBatch topic of the group ``agent_ids`` for ``kind`` ("cmd_vel",
    "scan"), below the group node's name (:func:`swarm_ros.topics.group_node_name`)."""
    if kind not in ENTRY_TYPES:
        raise ConfigError("kind", f"'{kind}' is not batched", f"use one of {sorted(ENTRY_TYPES)}")
    return f"/{topics.group_node_name(agent_ids)}/{kind}"


def _string(text: str, offset: int) -> tuple[bytes, int]:
    """CDR of a string field starting at body offset ``offset`` (padding before it included), the offset after."""
    raw = text.encode() + b"\x00"
    pad = (-offset) % 4
    out = b"\x00" * pad + _U32.pack(len(raw)) + raw
    return out, offset + len(out)


def encode_batch(stamp_ns: int, kind: str, agent_ids: list[int], entries: list[bytes]) -> bytes:
    """The CDR bytes of an AgentBatch stamped ``stamp_ns`` (sim ns) holding ``entries`` (each a member's CDR message,
    in the order of ``agent_ids``), exactly what rclpy's serialiser writes for that message."""
    if len(agent_ids) != len(entries):
        raise ConfigError("agent_ids", f"{len(agent_ids)} ids for {len(entries)} entries", "give one id per entry")
    sec, nsec = divmod(int(stamp_ns), _NS_PER_S)
    parts = [_ENCAPSULATION, _STAMP.pack(sec, nsec)]
    off = _STAMP.size
    for text in (kind, ENTRY_TYPES[kind]):
        chunk, off = _string(text, off)
        parts.append(chunk)
    pad = (-off) % 4
    offsets = np.zeros(len(entries) + 1, dtype="<u4")
    np.cumsum([len(e) for e in entries], out=offsets[1:])
    parts += [b"\x00" * pad, _U32.pack(len(agent_ids)), np.asarray(agent_ids, dtype="<u4").tobytes(),
              _U32.pack(offsets.size), offsets.tobytes(), _U32.pack(int(offsets[-1])), *entries]
    return b"".join(parts)


@dataclass(frozen=True)
class Batch:
    """A decoded AgentBatch: ``stamp_ns`` (sim ns), ``kind`` ("cmd_vel" | "scan"), and one ``(agent id, CDR bytes)``
    per entry in ``entries``."""

    stamp_ns: int
    kind: str
    entries: list[tuple[int, bytes]]


def decode_batch(data: bytes, n_agents: int) -> Batch:
    """Read an AgentBatch's CDR bytes; ConfigError (field, what is wrong) when it is not a well-formed batch of
    agents 0..``n_agents``-1 of a known kind."""
    try:
        if data[:2] != _ENCAPSULATION[:2]:
            raise ValueError("not little-endian CDR")
        sec, nsec = _STAMP.unpack_from(data, 4)
        off = _STAMP.size
        texts = []
        for _ in range(2):
            off += (-off) % 4
            (length,) = _U32.unpack_from(data, 4 + off)
            texts.append(bytes(data[4 + off + 4:4 + off + 4 + length - 1]).decode())
            off += 4 + length
        off += (-off) % 4
        arrays = []
        for _ in range(2):
            (count,) = _U32.unpack_from(data, 4 + off)
            arrays.append(np.frombuffer(data, dtype="<u4", count=count, offset=4 + off + 4))
            off += 4 + 4 * count
        (size,) = _U32.unpack_from(data, 4 + off)
        body = memoryview(data)[4 + off + 4:4 + off + 4 + size]
    except (struct.error, ValueError, UnicodeDecodeError) as exc:
        raise ConfigError(BATCH_TYPE, f"malformed batch ({exc})", "send AgentBatch as swarm_ros.batch writes it") from None
    kind, typ = texts
    ids, offsets = arrays
    if ENTRY_TYPES.get(kind) != typ:
        raise ConfigError(BATCH_TYPE, f"topic '{kind}' with type '{typ}' is not a batched kind",
                          f"use one of {ENTRY_TYPES}")
    if offsets.size != ids.size + 1 or offsets[0] != 0 or int(offsets[-1]) != len(body) or \
            (offsets.size > 1 and np.any(np.diff(offsets.astype(np.int64)) < 0)):
        raise ConfigError(BATCH_TYPE, f"offsets {offsets[:4].tolist()}... do not cut {len(body)} bytes into "
                          f"{ids.size} entries", "offsets: one more than agent_ids, from 0 to len(data)")
    if ids.size and int(ids.max()) >= n_agents:
        raise ConfigError(BATCH_TYPE, f"agent id {int(ids.max())} is not in 0..{n_agents - 1}", "batch agents of this run")
    cuts = offsets.tolist()
    return Batch(sec * _NS_PER_S + nsec, kind,
                 [(int(i), bytes(body[cuts[j]:cuts[j + 1]])) for j, i in enumerate(ids.tolist())])


class StepBatcher:
    """An agent group's batched outputs (lockstep): one AgentBatch per kind and step on :func:`batch_topic`.

    ``node`` (the group's own node) creates one publisher per kind with ``qos[kind]``. :meth:`put` takes one
    member's entry; the batch of a stamp is written once every member's entry of that stamp is in (members act
    in id order within one callback, so this is after the last member's). A stamp older than the newest batch
    is ignored; the same stamp again (a member re-sending its scan while the step stalls) is collected anew and
    the batch re-written when every member has re-sent it."""

    def __init__(self, node: Node, agent_ids: list[int], qos: dict[str, QoSProfile], msg_type: Any) -> None:
        self.agent_ids = [int(i) for i in agent_ids]
        self.publishers: dict[str, Publisher] = {
            kind: node.create_publisher(msg_type, batch_topic(self.agent_ids, kind), qos[kind]) for kind in ENTRY_TYPES}
        self._pending: dict[str, tuple[int, dict[int, bytes]]] = {kind: (-1, {}) for kind in ENTRY_TYPES}
        self.written = dict.fromkeys(ENTRY_TYPES, 0)  # batches written per kind
        self._written_ns = dict.fromkeys(ENTRY_TYPES, -1)  # stamp (ns) of the newest batch written per kind
        self._logger = node.get_logger()
        #: in-process readers of the written batches, per kind: ``fn(agent id, entry CDR bytes)`` (:meth:`listen`)
        self._listeners: dict[str, list[Callable[[int, bytes], None]]] = {kind: [] for kind in ENTRY_TYPES}

    def listen(self, kind: str, on_entry: Callable[[int, bytes], None]) -> None:
        """Hand every batch of ``kind`` this group writes to ``on_entry(agent id, entry CDR bytes)`` too, right after
        it is published, entry by entry in id order: a reader in the group's own process (its master,
        :class:`BatchedInputs` with ``local``) takes the group's entries without a DDS delivery and a decode."""
        self._listeners[kind].append(on_entry)

    def unlisten(self, kind: str, on_entry: Callable[[int, bytes], None]) -> None:
        """Stop handing batches of ``kind`` to ``on_entry`` (given to :meth:`listen`)."""
        if on_entry in self._listeners[kind]:
            self._listeners[kind].remove(on_entry)

    def put(self, kind: str, agent_id: int, stamp_ns: int, data: bytes) -> None:
        """Member ``agent_id``'s CDR message ``data`` of step stamp ``stamp_ns`` (ns) for ``kind``."""
        stamp, held = self._pending[kind]
        if stamp_ns < stamp:
            return
        if stamp_ns > stamp:
            if held and stamp > self._written_ns[kind]:  # never written (a partial re-send is not news)
                self._logger.warning(
                    f"{self.publishers[kind].topic_name}: the {kind} batch of t = {stamp * 1e-9:.2f} s never got the "
                    f"entries of {', '.join(f'robot_{i}' for i in self.agent_ids if i not in held)}; dropped for "
                    f"t = {stamp_ns * 1e-9:.2f} s", throttle_duration_sec=5.0)
            stamp, held = int(stamp_ns), {}
            self._pending[kind] = (stamp, held)
        held[int(agent_id)] = data
        if len(held) == len(self.agent_ids):  # every member's entry, in id order
            self.publishers[kind].publish(encode_batch(stamp, kind, self.agent_ids, [held[i] for i in self.agent_ids]))
            self.written[kind] += 1
            self._written_ns[kind] = stamp
            self._pending[kind] = (stamp, {})
            for on_entry in list(self._listeners[kind]):
                for i in self.agent_ids:
                    on_entry(i, held[i])

    def missing(self, kind: str) -> list[int]:
        """The members whose entry of the newest stamp of ``kind`` is not in yet (all of them once it was written)."""
        held = self._pending[kind][1]
        return [i for i in self.agent_ids if i not in held]


class BatchedInputs:
    """A node's readers of one per-agent topic kind (``kind``: "scan") of agents ``ids``, per agent or batched.

    ``batch`` 0: one reader of ``/robot_<i>/<kind>`` per agent with ``qos``; K > 0: one reader of each group's
    :func:`batch_topic` with ``batch_qos``, whose entries of the agents in ``ids`` go to the same handler.
    ``on_sample(agent_id, cdr_bytes)`` either way. ``local``: the :class:`StepBatcher` of the reader's own group
    process (K > 0), whose batches are taken from it in-process (:meth:`StepBatcher.listen`: the same entry bytes,
    right after the group writes them) instead of by a reader of its topic. A master in a group thus acks as soon
    as its group's scans are out: at N = 10 in one group, one DDS delivery and one decode less on every step's
    critical path. :meth:`missing` names the topics without a publisher yet."""

    def __init__(self, node: Node, kind: str, n_agents: int, ids: list[int], batch: int,
                 on_sample: Callable[[int, bytes], None], qos: QoSProfile, batch_qos: QoSProfile,
                 single_type: Any, batch_type: Any, local: StepBatcher | None = None) -> None:
        self.node = node
        self.kind = kind
        self.n_agents = int(n_agents)
        self._on_sample = on_sample
        wanted = set(int(i) for i in ids)
        self._wanted = wanted
        self.subscriptions: list[Any] = []
        self._local: StepBatcher | None = None
        if batch <= 0:
            for i in sorted(wanted):
                self.subscriptions.append(node.create_subscription(
                    single_type, f"/{topics.robot_ns(i)}/{kind}", functools.partial(on_sample, i), qos, raw=True))
            return
        for group in batch_groups(self.n_agents, batch):
            if not wanted.intersection(group):
                continue
            if local is not None and group == local.agent_ids:
                self._local = local
                local.listen(kind, self._on_local)
                continue
            self.subscriptions.append(node.create_subscription(
                batch_type, batch_topic(group, kind), self._on_batch, batch_qos, raw=True))

    def _on_local(self, agent_id: int, entry: bytes) -> None:
        if agent_id in self._wanted:
            self._on_sample(agent_id, entry)

    def _on_batch(self, data: bytes) -> None:
        try:
            batch = decode_batch(data, self.n_agents)
        except ConfigError as exc:
            self.node.get_logger().error(f"ignoring a {self.kind} batch: {exc}", throttle_duration_sec=5.0)
            return
        for i, entry in batch.entries:
            if i in self._wanted:
                self._on_sample(i, entry)

    def missing(self) -> list[str]:
        """The topics read that have no publisher yet (discovery)."""
        return [s.topic_name for s in self.subscriptions if s.get_publisher_count() == 0]

    def destroy(self) -> None:
        for sub in self.subscriptions:
            self.node.destroy_subscription(sub)
        self.subscriptions = []
        if self._local is not None:
            self._local.unlisten(self.kind, self._on_local)
            self._local = None
