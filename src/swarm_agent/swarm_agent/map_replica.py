"""Every agent's copy of the master's obstacle map, so a successor plans on the map the old master had.

Design (docs/ARCHITECTURE.md "Failover"): the master's fitter starts from the central node's points
(``/swarm/map_points``) and merges the fused scans of every plan. After each plan the master
publishes the points that plan merged (``/swarm/map_delta``, a PointCloud2 stamped with the plan's
step, reliable and transient local); every agent keeps them. The replica is the central points
followed by the deltas in stamp order: exactly the old master's ``fitter.points``, so the
successor's fitter, started from it, holds the same points (the headless runner copies
``fitter.points`` the same way, :meth:`swarm_core.strategies.proposed.ProposedCoordinator.take_over`).
"""

from __future__ import annotations

import numpy as np


class MapReplica:
    """The central node's points plus every master's deltas (stamp ns -> ``(K, 2)`` m)."""

    def __init__(self) -> None:
        self.base: np.ndarray | None = None
        self.deltas: dict[int, np.ndarray] = {}

    def add_delta(self, stamp_ns: int, points: np.ndarray) -> None:
        self.deltas[int(stamp_ns)] = np.asarray(points, dtype=np.float64).reshape(-1, 2)

    def points(self) -> np.ndarray | None:
        """The replicated map (None before the central node's points arrived)."""
        if self.base is None:
            return None
        parts = [self.base] + [self.deltas[k] for k in sorted(self.deltas)]
        return np.vstack(parts) if len(parts) > 1 else self.base
