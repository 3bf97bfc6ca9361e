"""Step-keyed caches: what a node holds per sim step (or per stamp) while the lockstep barrier waits.

Lockstep needs the data of one or two steps; a node keeps :data:`KEEP` so that a hiccup (a late
status, a re-sent scan) finds its step still there, and no more, so a long run does not grow.
"""

from __future__ import annotations

from typing import Any, TypeVar

V = TypeVar("V")

#: Entries kept per cache (the newest keys).
KEEP = 16


class StepCache(dict):
    """A dict keyed by step number or stamp (ns) that keeps only its ``keep`` largest keys.

    Insert with :meth:`put` or :meth:`slot` (both trim); plain ``cache[key] = value`` does not trim.
    """

    def __init__(self, keep: int = KEEP) -> None:
        super().__init__()
        if keep < 1:
            raise ValueError(f"keep must be >= 1, got {keep}")
        self.keep = int(keep)

    def trim(self) -> None:
        """Drop the smallest keys until at most ``keep`` remain."""
        while len(self) > self.keep:
            del self[min(self)]

    def put(self, key: int, value: Any) -> None:
        """``cache[key] = value``, then trim."""
        self[key] = value
        self.trim()

    def slot(self, key: int) -> dict:
        """The dict stored under ``key`` (created empty if absent, e.g. stamp -> {agent id: scan}), then trim.

        When ``key`` is older than every one of ``keep`` others it is dropped at once and the returned
        dict is detached (what is put into it is forgotten), as for a stale message.
        """
        value = self.setdefault(key, {})
        self.trim()
        return value

    def near(self, key: int, tol: int) -> Any:
        """The value stored under ``key``, else under the stored key nearest to it within ``tol`` (the
        earlier one on a tie); None when none is that close. For a scan stamped by a real lidar on its
        odometry's clock (the drivers stamp odometry every dt/2), placed with the pose sample of its
        instant: in simulation the stamps match exactly and this is ``cache.get(key)``."""
        if key in self:
            return self[key]
        near = [(abs(k - key), k) for k in self if abs(k - key) <= tol]
        return self[min(near)[1]] if near else None

    def drop_below(self, key: int) -> None:
        """Drop every entry whose key is smaller than ``key`` (steps already done)."""
        for old in [k for k in self if k < key]:
            del self[old]
