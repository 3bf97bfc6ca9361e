"""Counts of what the network model did, per topic class (for summary.json ``network.counts``)."""

from __future__ import annotations

import dataclasses
from typing import Any


@dataclasses.dataclass
class ClassCounts:
    """One topic class: messages offered to links, lost for good, delivered late, re-sent copies."""

    sent: int = 0  # messages put on an inter-robot link (one per receiver)
    lost: int = 0  # never delivered
    delayed: int = 0  # delivered with a delay > 0
    retransmitted: int = 0  # extra copies of reliable messages (lost attempts)
    delay_sum: float = 0.0  # s, over delivered messages
    delay_max: float = 0.0  # s

    def to_dict(self) -> dict[str, Any]:
        delivered = self.sent - self.lost
        return {"sent": self.sent, "lost": self.lost, "delayed": self.delayed, "retransmitted": self.retransmitted,
                "mean_delay_s": (self.delay_sum / delivered) if delivered else 0.0, "max_delay_s": self.delay_max}


class NetworkCounters:
    """Per-class :class:`ClassCounts`; :meth:`count` takes one :class:`~swarm_core.network.model.Fate`."""

    def __init__(self) -> None:
        self.classes: dict[str, ClassCounts] = {}

    def count(self, topic_class: str, fate: Any) -> None:
        c = self.classes.setdefault(topic_class, ClassCounts())
        c.sent += 1
        c.retransmitted += max(0, fate.attempts - 1) if not fate.lost else 0
        if fate.lost:
            c.lost += 1
            return
        if fate.delay > 0:
            c.delayed += 1
        c.delay_sum += fate.delay
        c.delay_max = max(c.delay_max, fate.delay)

    def merge(self, other: "NetworkCounters") -> None:
        """Add ``other``'s counts (e.g. one node's into the run's total)."""
        for name, o in other.classes.items():
            c = self.classes.setdefault(name, ClassCounts())
            c.sent += o.sent
            c.lost += o.lost
            c.delayed += o.delayed
            c.retransmitted += o.retransmitted
            c.delay_sum += o.delay_sum
            c.delay_max = max(c.delay_max, o.delay_max)

    def to_raw(self) -> dict[str, dict[str, float]]:
        """The raw sums per class (what :meth:`from_raw` reads back): one node's report for the run's total."""
        return {name: dataclasses.asdict(c) for name, c in sorted(self.classes.items())}

    @classmethod
    def from_raw(cls, raw: dict[str, Any]) -> "NetworkCounters":
        out = cls()
        fields = {f.name for f in dataclasses.fields(ClassCounts)}
        for name, values in raw.items():
            out.classes[name] = ClassCounts(**{k: v for k, v in dict(values).items() if k in fields})
        return out

    def to_dict(self) -> dict[str, Any]:
        """``{class: {sent, lost, delayed, retransmitted, mean_delay_s, max_delay_s}, "total": {...}}``."""
        out = {name: c.to_dict() for name, c in sorted(self.classes.items())}
        total = ClassCounts()
        for c in self.classes.values():
            total.sent += c.sent
            total.lost += c.lost
            total.delayed += c.delayed
            total.retransmitted += c.retransmitted
            total.delay_sum += c.delay_sum
            total.delay_max = max(total.delay_max, c.delay_max)
        out["total"] = total.to_dict()
        return out
