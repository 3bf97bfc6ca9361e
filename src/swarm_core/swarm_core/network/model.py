"""The seeded network model: what happens to one message on one link (ROS-free).

:meth:`NetworkModel.fate` answers, for one message sent at sim time ``t`` on link
``sender -> receiver`` of a topic class, whether it arrives and when. Draws come from
:func:`swarm_core.network.draws.unit_draws`, so the headless runner and every ROS node agree on
each message's fate. Every call is counted (:class:`~swarm_core.network.counters.NetworkCounters`).
"""

from __future__ import annotations

import dataclasses
import math

from swarm_core.network.counters import NetworkCounters
from swarm_core.network.draws import unit_draws
from swarm_core.network.spec import MAX_ATTEMPTS, TOPIC_CLASSES, NetworkSpec


@dataclasses.dataclass(frozen=True)
class Fate:
    """What the link does to one message: ``lost`` for good, else ``delay`` s after sending."""

    lost: bool
    delay: float  # s, inf when lost
    attempts: int  # copies sent (1 unless a reliable class re-sent it)

    @property
    def arrival(self) -> float:
        """Sim time offset (s) of delivery; inf when lost."""
        return self.delay


#: A perfect delivery (robot-local links, model off).
PERFECT = Fate(lost=False, delay=0.0, attempts=1)


#: Message keys of the ``plan`` class: one number space per topic (goals and map points seq, master term).
_PLAN_TOPICS = {"goals": 0, "map_points": 1, "master": 2}


def plan_key(topic: str, seq: int) -> int:
    """The draw key of plan message ``seq`` on ``topic`` ("goals", "map_points", "master")."""
    return (_PLAN_TOPICS[topic] << 32) | int(seq)


def is_local(sender: str, receiver: str) -> bool:
    """True for a robot-local link: a node talking to its own robot (same name)."""
    return sender == receiver


class NetworkModel:
    """Applies a :class:`~swarm_core.network.spec.NetworkSpec` to messages, one fate per (link, key)."""

    def __init__(self, spec: NetworkSpec) -> None:
        self.spec = spec
        self.counters = NetworkCounters()
        self._links = {name: s for name, s in spec.classes}
        #: (class, sender, receiver) -> sim time (s) the link has sent everything offered to it so far
        self._busy_until: dict[tuple[str, str, str], float] = {}

    @property
    def enabled(self) -> bool:
        return self.spec.enabled

    def _in_outage(self, t: float) -> bool:
        return any(t0 <= t < t1 for t0, t1 in self.spec.outages)

    def fate(self, topic_class: str, sender: str, receiver: str, key: int, t_send: float,
             size_bytes: int = 0) -> Fate:
        """The fate of message ``key`` (a plan seq or a step) sent at ``t_send`` (s) on ``sender -> receiver``.

        Unreliable classes: lost with probability ``loss`` (or in an outage); else delayed by
        ``max(0, delay + jitter (2u - 1))`` of propagation after its transmission. Reliable classes
        re-send a lost copy every ``retransmit`` s (each attempt drawn anew) up to
        :data:`~swarm_core.network.spec.MAX_ATTEMPTS`; the delay then counts from the first send.

        Bandwidth cap (``bandwidth`` > 0 bit/s): each attempt occupies the link for ``8 size_bytes /
        bandwidth`` s and starts once the link has sent what was offered to it before (a FIFO queue per
        class and link, :mod:`swarm_core.network.sizes` for the sizes), so a link offered more than its
        capacity delays every later message further: a cap, not a fixed cost. Lost attempts occupy
        the link too (they were sent); in an outage nothing is sent. Callers offer each link's messages
        in send order (the headless runner and :class:`swarm_ros.net_filter.NetFilter` do).
        """
        if topic_class not in TOPIC_CLASSES:
            raise KeyError(topic_class)
        if self.spec.local_exempt and is_local(sender, receiver):
            return PERFECT
        link = self._links[topic_class]
        if not (link.degraded or self.spec.outages):
            self.counters.count(topic_class, PERFECT)
            return PERFECT
        reliable = TOPIC_CLASSES[topic_class]
        attempts = MAX_ATTEMPTS if reliable else 1
        result = None
        queue = (topic_class, sender, receiver)
        for a in range(attempts):
            t_a = t_send + a * link.retransmit
            if self._in_outage(t_a):
                continue
            sent = t_a  # s, when the attempt has left the sender
            if link.bandwidth > 0:
                sent = max(t_a, self._busy_until.get(queue, -math.inf)) + 8.0 * size_bytes / link.bandwidth
                self._busy_until[queue] = sent
            u_loss, u_delay = unit_draws(self.spec.seed, topic_class, sender, receiver, key, a)
            if u_loss < link.loss:
                continue
            d = max(0.0, link.delay + link.jitter * (2.0 * u_delay - 1.0))
            result = Fate(lost=False, delay=(sent - t_send) + d, attempts=a + 1)
            break
        if result is None:
            result = Fate(lost=True, delay=math.inf, attempts=attempts)
        self.counters.count(topic_class, result)
        return result
