"""world_sim's readers of the agents' step outputs: each agent's cmd_vel and scan, per agent or batched.

Per agent (``agent_batch`` 0): one recorded raw reader of ``/robot_<i>/cmd_vel`` (requesting the liveliness lease,
``swarm_ros.qos.command_watch_qos``) and one of ``/robot_<i>/scan`` per agent, as before batches existed.
Batched (K > 0, lockstep agent groups, :mod:`swarm_ros.batch`): one reader of each group's cmd_vel batch (the
lease watch, its liveliness events standing for every member: one process) and one of its scan batch; every
entry is recorded under the member's own topic (``/robot_<i>/cmd_vel``, ``/robot_<i>/scan``: the bag a run
without batches writes) and handed to the same per-agent handler. The batch topics themselves are not
recorded (the entries are).

:meth:`AgentInputs.cmd_sub` / :meth:`AgentInputs.cmd_topic` (and the scan pair) give world_sim the reader and
the topic name that stand for agent ``i`` in its discovery check, its liveliness rules and its messages.
"""

from __future__ import annotations

import functools
from typing import Any, Callable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile
from swarm_core.errors import ConfigError
from swarm_msgs.msg import AgentBatch

from swarm_ros import topics
from swarm_ros.batch import ENTRY_TYPES, batch_groups, batch_topic, decode_batch
from swarm_ros.qos import AGENT_COMMAND_QOS, RECORD_RELIABLE_QOS, RECORD_SENSOR_QOS, SENSOR_QOS

#: ``handler(agent_id, cdr_bytes)`` of one agent's sample
Handler = Callable[[int, bytes], None]
#: ``event(agent_id, status)`` of a QoS event that concerns agent ``agent_id``'s cmd_vel writer
Event = Callable[[int, Any], None]


class AgentInputs:
    """The cmd_vel and scan readers of world_sim ``node`` for ``n`` agents, per agent (``batch`` 0) or batched.

    ``watch_qos``: the cmd_vel reader's QoS (lease included); ``recorder``: world_sim's TopicRecorder or None;
    ``time_fn()``: the log time (sim ns) of a relayed entry; ``on_cmd`` / ``on_scan``: the per-agent handlers;
    ``on_liveliness`` / ``on_incompatible``: cmd_vel QoS events, per agent."""

    def __init__(self, node: Node, n: int, batch: int, watch_qos: QoSProfile, recorder: Any,
                 time_fn: Callable[[], int], on_cmd: Handler, on_scan: Handler, on_liveliness: Event,
                 on_incompatible: Event) -> None:
        self.node = node
        self.n = int(n)
        self.batch = int(batch)
        self.recorder = recorder
        self._time_fn = time_fn
        self._handlers = {"cmd_vel": on_cmd, "scan": on_scan}
        self._subs: dict[str, list[Any]] = {"cmd_vel": [], "scan": []}  # per agent: the reader standing for it
        self.batches = {"cmd_vel": 0, "scan": 0}  # batch samples taken per kind
        if self.batch <= 0:
            self._per_agent(watch_qos, on_liveliness, on_incompatible)
        else:
            self._batched(watch_qos, on_liveliness, on_incompatible)

    def _per_agent(self, watch_qos: QoSProfile, on_liveliness: Event, on_incompatible: Event) -> None:
        for i in range(self.n):
            events = SubscriptionEventCallbacks(liveliness=functools.partial(on_liveliness, i),
                                                incompatible_qos=functools.partial(on_incompatible, i))
            for kind, qos, ev in (("cmd_vel", watch_qos, events), ("scan", RECORD_SENSOR_QOS, None)):
                topic = f"/{topics.robot_ns(i)}/{kind}"
                handler = functools.partial(self._handlers[kind], i)
                if self.recorder is not None:
                    self.recorder.add(topic, ENTRY_TYPES[kind], qos, on_message=lambda _t, data, _ns, h=handler: h(data),
                                      event_callbacks=ev)
                    sub = self.recorder.subscription(topic)
                else:
                    from swarm_sim.recorder import get_message  # noqa: PLC0415
                    sub = self.node.create_subscription(get_message(ENTRY_TYPES[kind]), topic, handler, qos, raw=True,
                                                        event_callbacks=ev)
                self._subs[kind].append(sub)

    def _batched(self, watch_qos: QoSProfile, on_liveliness: Event, on_incompatible: Event) -> None:
        for group in batch_groups(self.n, self.batch):
            def each(event: Event, status: Any, members: list[int] = group) -> None:
                for i in members:
                    event(i, status)
            events = SubscriptionEventCallbacks(liveliness=functools.partial(each, on_liveliness),
                                                incompatible_qos=functools.partial(each, on_incompatible))
            for kind, qos, ev in (("cmd_vel", watch_qos, events), ("scan", RECORD_RELIABLE_QOS, None)):
                sub = self.node.create_subscription(AgentBatch, batch_topic(group, kind),
                                                    functools.partial(self._on_batch, kind), qos, raw=True,
                                                    event_callbacks=ev)
                self._subs[kind].extend([sub] * len(group))
        if self.recorder is not None:
            for i in range(self.n):  # the entries are recorded as the agents' own topics, with their writers' QoS
                self.recorder.add_relayed(topics.cmd_vel_topic(i), ENTRY_TYPES["cmd_vel"], AGENT_COMMAND_QOS)
                self.recorder.add_relayed(topics.scan_topic(i), ENTRY_TYPES["scan"], SENSOR_QOS)

    def _on_batch(self, kind: str, data: bytes) -> None:
        try:
            batch = decode_batch(data, self.n)
        except ConfigError as exc:
            self.node.get_logger().error(f"ignoring a {kind} batch: {exc}", throttle_duration_sec=5.0)
            return
        if batch.kind != kind:
            self.node.get_logger().error(f"ignoring a '{batch.kind}' batch on a {kind} batch topic",
                                         throttle_duration_sec=5.0)
            return
        self.batches[kind] += 1
        handler = self._handlers[kind]
        t_ns = self._time_fn()
        for i, entry in batch.entries:
            if self.recorder is not None:
                self.recorder.record(f"/{topics.robot_ns(i)}/{kind}", entry, t_ns)
            handler(i, entry)

    def cmd_sub(self, i: int) -> Any:
        """The reader that carries agent ``i``'s cmd_vel (its own, or its group's batch)."""
        return self._subs["cmd_vel"][i]

    def scan_sub(self, i: int) -> Any:
        """The reader that carries agent ``i``'s scan (its own, or its group's batch)."""
        return self._subs["scan"][i]

    def cmd_topic(self, i: int) -> str:
        """The topic agent ``i``'s cmd_vel arrives on (for messages): ``/robot_<i>/cmd_vel`` or its group's batch."""
        return str(self.cmd_sub(i).topic_name)

    def scan_topic(self, i: int) -> str:
        """The topic agent ``i``'s scan arrives on (for messages)."""
        return str(self.scan_sub(i).topic_name)
