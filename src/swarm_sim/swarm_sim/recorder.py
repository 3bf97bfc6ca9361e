"""MCAP recorder for a running node: raw subscriptions into a rosbag2-compatible bag.

:class:`TopicRecorder` attaches to an existing :class:`rclpy.node.Node` (the world sim) and writes
every message of the topics it is given, as the exact CDR bytes received (``raw=True``
subscriptions), into a :class:`swarm_core.results.bagio.BagWriter` bag directory. log_time and
publish_time are the node's clock (sim time when ``use_sim_time`` is set) or the caller's
``time_fn``, in nanoseconds. Each topic's channel carries the QoS profiles its publishers offer
(from ``node.get_publishers_info_by_topic``) as ``offered_qos_profiles``, as rosbag2 writes them.

Messages the node publishes itself can be recorded without a DDS round trip with
:meth:`TopicRecorder.add_published` / :meth:`TopicRecorder.record` (same bytes: ``serialize_message``).

The world sim's lockstep barrier can ask :meth:`TopicRecorder.received_count` or
:meth:`TopicRecorder.last_decoded` whether the recorder already holds a plan, or pass ``on_message``.

Call :meth:`TopicRecorder.close` in the node's ``finally`` (SIGINT/SIGTERM make rclpy's spin
return, so the bag is finalised); it is idempotent and also runs at interpreter exit.
"""

from __future__ import annotations

import functools
import importlib
import threading
from pathlib import Path
from typing import Any, Callable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message

from swarm_core.results.bagio import BagWriter, normalize_type, qos_dict
from swarm_core.errors import ConfigError

#: ``on_message(topic, cdr_bytes, log_time_ns)``
MessageHook = Callable[[str, bytes, int], None]


def qos_to_dict(profile: QoSProfile) -> dict[str, Any]:
    """An rclpy QoS profile as a rosbag2 version-9 ``offered_qos_profiles`` entry."""
    def policy(value: Any) -> str:
        return str(getattr(value, "name", value)).lower()

    def ns(duration: Any) -> int:
        return int(getattr(duration, "nanoseconds", 0))

    return qos_dict(
        history=policy(profile.history),
        depth=int(profile.depth),
        reliability=policy(profile.reliability),
        durability=policy(profile.durability),
        deadline_ns=ns(profile.deadline),
        lifespan_ns=ns(profile.lifespan),
        liveliness=policy(profile.liveliness),
        liveliness_lease_duration_ns=ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


class _Entry:
    """Book-keeping of one recorded topic."""

    def __init__(self, topic: str, msgtype: str, qos: QoSProfile | None,
                 on_message: MessageHook | None, publisher: Publisher | None) -> None:
        self.topic = topic
        self.msgtype = msgtype
        self.qos = qos
        self.on_message = on_message
        self.publisher = publisher
        self.count = 0
        self.last: bytes | None = None
        self.last_time_ns = -1
        self.subscription: Any = None
        self.offered: QoSProfile | None = None  # a relayed topic's writers' QoS (add_relayed)
        self._msg_class: Any = None

    def msg_class(self) -> Any:
        if self._msg_class is None:
            self._msg_class = get_message(self.msgtype)
        return self._msg_class


class TopicRecorder:
    """Records topics seen by ``node`` into the bag directory ``bag`` (or an open BagWriter).

    ``time_fn`` returns the log time in ns; default: ``node.get_clock().now().nanoseconds``.
    ``callback_group`` is used for the raw subscriptions (default: the node's).
    """

    def __init__(self, node: Node, bag: BagWriter | str | Path, *,
                 time_fn: Callable[[], int] | None = None, callback_group: Any = None,
                 **writer_options: Any) -> None:
        self._node = node
        self._bag = bag if isinstance(bag, BagWriter) else BagWriter(bag, **writer_options)
        self._time_fn = time_fn or (lambda: node.get_clock().now().nanoseconds)
        self._callback_group = callback_group
        self._entries: dict[str, _Entry] = {}
        self._lock = threading.RLock()
        self._closed = False

    @property
    def bag(self) -> BagWriter:
        """The underlying bag writer."""
        return self._bag

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._closed

    # -- registering topics -------------------------------------------------------------------

    def add(self, topic: str, msg_type_str: str, qos_profile: QoSProfile | int = 10,
            on_message: MessageHook | None = None, event_callbacks: SubscriptionEventCallbacks | None = None) -> None:
        """Subscribe (raw) to ``topic`` of type ``pkg/msg/Type`` with ``qos_profile`` and record it.

        Choose a QoS compatible with the publishers: reliable topics can be recorded with a
        reliable subscription, best-effort ones (sensor data) need a best-effort one; subscribe
        transient-local to latched topics to get the message published before the recorder.
        ``event_callbacks`` are the subscription's QoS events (liveliness, incompatible QoS).
        """
        entry = self._register(topic, msg_type_str, qos_profile, on_message, None)
        entry.subscription = self._node.create_subscription(
            entry.msg_class(), topic, functools.partial(self._on_raw, entry),
            qos_profile, raw=True, callback_group=self._callback_group, event_callbacks=event_callbacks)

    def add_published(self, publisher: Publisher, msg_type_str: str | None = None,
                      on_message: MessageHook | None = None) -> None:
        """Record messages this node publishes on ``publisher`` via :meth:`record` (no subscription)."""
        msgtype = msg_type_str or _type_name(publisher.msg_type)
        self._register(publisher.topic_name, msgtype, publisher.qos_profile, on_message, publisher)

    def add_relayed(self, topic: str, msg_type_str: str, offered_qos: QoSProfile) -> None:
        """Record ``topic`` via :meth:`record` without subscribing to it: its messages reach this node inside other
        messages (an agent group's batches, swarm_ros.batch); ``offered_qos`` is what the bag lists as its writers'
        QoS (the profile the topic's own writers would offer)."""
        entry = self._register(topic, msg_type_str, offered_qos, None, None)
        entry.offered = offered_qos

    def subscription(self, topic: str) -> Any:
        """The raw subscription :meth:`add` made for ``topic`` (None for a published or relayed topic)."""
        entry = self._entries.get(topic)
        if entry is None:
            raise ConfigError(topic, "is not recorded", "call add(topic, ...) first")
        return entry.subscription

    def record(self, topic_or_publisher: str | Publisher, msg: Any,
               log_time_ns: int | None = None) -> None:
        """Write ``msg`` (a message object published by this node, or its CDR bytes when the node
        serialised it once to publish it) on a topic from :meth:`add_published` or :meth:`add_relayed`."""
        topic = topic_or_publisher if isinstance(topic_or_publisher, str) else topic_or_publisher.topic_name
        entry = self._entries.get(topic)
        if entry is None:
            raise ConfigError(topic, "is not recorded", "call add_published(publisher) first")
        self._write(entry, msg if isinstance(msg, (bytes, bytearray)) else serialize_message(msg), log_time_ns)

    # -- barrier hooks --------------------------------------------------------------------------

    def received_count(self, topic: str) -> int:
        """Messages recorded so far on ``topic`` (0 if unknown)."""
        entry = self._entries.get(topic)
        return entry.count if entry else 0

    def total_count(self) -> int:
        """Messages recorded so far on all topics."""
        return sum(e.count for e in self._entries.values())

    def last_message(self, topic: str) -> bytes | None:
        """CDR bytes of the latest message recorded on ``topic``, or None."""
        entry = self._entries.get(topic)
        return entry.last if entry else None

    def last_time_ns(self, topic: str) -> int:
        """log_time of the latest message on ``topic``, -1 if none."""
        entry = self._entries.get(topic)
        return entry.last_time_ns if entry else -1

    def last_decoded(self, topic: str) -> Any:
        """The latest message on ``topic`` deserialised (e.g. to read its ``seq``), or None."""
        entry = self._entries.get(topic)
        if entry is None or entry.last is None:
            return None
        return deserialize_message(entry.last, entry.msg_class())

    def topics(self) -> list[str]:
        """Recorded topic names."""
        return list(self._entries)

    # -- closing ----------------------------------------------------------------------------------

    def close(self) -> None:
        """Finalise the bag (topics without messages are still listed). Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                for entry in self._entries.values():
                    if not self._bag.closed and not self._bag.has_topic(entry.topic):
                        self._bag.add_topic(entry.topic, entry.msgtype, self._offered_qos(entry))
            finally:
                self._bag.close()

    # -- internals ----------------------------------------------------------------------------------

    def _register(self, topic: str, msgtype: str, qos: QoSProfile | int,
                  on_message: MessageHook | None, publisher: Publisher | None) -> _Entry:
        pkg, kind, name = normalize_type(msgtype)
        msgtype = f"{pkg}/{kind}/{name}"
        if topic in self._entries:
            raise ConfigError(topic, "is already recorded", "add each topic once")
        profile = qos if isinstance(qos, QoSProfile) else QoSProfile(depth=int(qos))
        entry = _Entry(topic, msgtype, profile, on_message, publisher)
        entry.msg_class()
        self._entries[topic] = entry
        return entry

    def _offered_qos(self, entry: _Entry) -> list[dict[str, Any]]:
        if entry.publisher is not None:
            return [qos_to_dict(entry.publisher.qos_profile)]
        if entry.offered is not None:
            return [qos_to_dict(entry.offered)]
        try:
            infos = self._node.get_publishers_info_by_topic(entry.topic)
        except Exception:  # noqa: BLE001 - graph queries fail only when the context is gone
            infos = []
        return [qos_to_dict(info.qos_profile) for info in infos]

    def _on_raw(self, entry: _Entry, data: bytes) -> None:
        self._write(entry, data, None)

    def _write(self, entry: _Entry, data: bytes | bytearray, log_time_ns: int | None) -> None:
        with self._lock:
            if self._closed or self._bag.closed:
                return
            t_ns = int(self._time_fn()) if log_time_ns is None else int(log_time_ns)
            t_ns = max(t_ns, 0)
            if not self._bag.has_topic(entry.topic):
                self._bag.add_topic(entry.topic, entry.msgtype, self._offered_qos(entry))
            self._bag.write(entry.topic, data, t_ns)
            entry.count += 1
            entry.last = bytes(data)
            entry.last_time_ns = t_ns
        if entry.on_message is not None:
            entry.on_message(entry.topic, entry.last, t_ns)


def get_message(msgtype: str) -> Any:
    """The generated Python class of ``pkg/msg/Type``; ConfigError naming the fix if missing."""
    pkg, kind, name = normalize_type(msgtype)
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError):
        raise ConfigError("msg_type", f"cannot import message type '{pkg}/{kind}/{name}'",
                          f"build the workspace and source it so that package '{pkg}' is "
                          "importable (scripts/env.sh)") from None


def _type_name(msg_class: Any) -> str:
    """``pkg/msg/Type`` of a generated message class."""
    module = msg_class.__module__.split(".")
    return f"{module[0]}/{module[1]}/{msg_class.__name__}"
