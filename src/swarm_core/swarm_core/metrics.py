"""Mission metrics (the paper's Figs. 8-9 and the issue's safety figures). World frame, SI units.

The paper cites a formation error without defining it; both readings of NOTES.md are here:
goal-tracking ``E(t) = mean_i ||p_i - Omega_i||`` and the translation-invariant shape error
``E_s(t) = mean_{i<j} | ||p_i - p_j|| - ||Omega_i - Omega_j|| |``. Convergence time is the first t after
which an error stays below a tolerance.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import shapely

from swarm_core.geometry import (SegmentSet, as_points, pair_distances, point_segment_distance, points_in_polygons,
                                 to_shapely, triu_pairs)

_DENSE_PAIRS_MAX = 200


def goal_error(positions: np.ndarray, goals: np.ndarray) -> float:
    """Goal-tracking formation error ``E = mean_i ||p_i - Omega_i||``, m."""
    d = as_points(positions) - as_points(goals)
    return float(np.mean(np.hypot(d[:, 0], d[:, 1]))) if d.size else 0.0


def shape_error(positions: np.ndarray, goals: np.ndarray) -> float:
    """Shape error ``E_s = mean_{i<j} | ||p_i - p_j|| - ||Omega_i - Omega_j|| |``, m (0 for N < 2)."""
    p = as_points(positions)
    if p.shape[0] < 2:
        return 0.0
    return float(np.mean(np.abs(pair_distances(p) - pair_distances(as_points(goals)))))


def convergence_time(times: np.ndarray, errors: np.ndarray, tol: float) -> float | None:
    """First time after which ``errors`` stays below ``tol`` to the end of the record; None if it never does."""
    t = np.asarray(times, dtype=np.float64)
    e = np.asarray(errors, dtype=np.float64)
    if t.size == 0:
        return None
    bad = np.flatnonzero(~(e < tol))
    if bad.size == 0:
        return float(t[0])
    k = int(bad[-1]) + 1
    return float(t[k]) if k < t.size else None


def path_length(trajectory: np.ndarray) -> np.ndarray:
    """Cumulative distance travelled per agent, ``(T, N)`` m (0 at the first sample)."""
    traj = np.asarray(trajectory, dtype=np.float64)
    out = np.zeros(traj.shape[:2])
    if traj.shape[0] > 1:
        step = np.diff(traj, axis=0)
        np.cumsum(np.hypot(step[..., 0], step[..., 1]), axis=0, out=out[1:])
    return out


def clearance(positions: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance from each agent centre to the nearest obstacle or bounds edge, ``(N,)`` m."""
    return point_segment_distance(positions, segments)


def agent_obstacle_collisions(positions: np.ndarray, agent_radius: float, segments: np.ndarray,
                              obstacles: Sequence[np.ndarray]) -> np.ndarray:
    """``(N,)`` bool: agent centre inside an obstacle, or closer than ``agent_radius`` to an edge."""
    near = point_segment_distance(positions, segments) < agent_radius
    if len(obstacles):
        near |= points_in_polygons(positions, obstacles)
    return near


def agent_agent_collisions(positions: np.ndarray, agent_radius: float) -> np.ndarray:
    """Pairs ``(i, j)``, i < j, of agents closer than ``2 agent_radius``, ``(P, 2)`` int, sorted."""
    p = as_points(positions)
    lim = 2.0 * agent_radius
    n = p.shape[0]
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    if n <= _DENSE_PAIRS_MAX:
        i, j = triu_pairs(n)
        close = pair_distances(p) < lim
        pairs = np.column_stack([i[close], j[close]])
    else:
        from scipy.spatial import cKDTree  # lazy: keeps scipy out of agent processes (RSS)

        pairs = cKDTree(p).query_pairs(lim, output_type="ndarray")
        if pairs.size:
            d = np.hypot(*(p[pairs[:, 0]] - p[pairs[:, 1]]).T)
            pairs = np.sort(pairs[d < lim], axis=1)
            pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return pairs.astype(np.int64).reshape(-1, 2)


class MetricsAccumulator:
    """Per-step scalars of a run, cheap to record and ready to plot or dump.

    Each :meth:`record` stores t, E, E_s, the minimum agent clearance, the number of agents touching an
    obstacle, the number of agent pairs in contact, the speed spread (max - min speed over all
    agents) and the mission phase. ``segments``/``obstacles`` are the world's edges ((S, 4), m) and
    polygons; ``agent_radius`` in m. ``min_clearance`` keeps the running minimum (m).

    E_s is exact while the swarm has at most ``shape_pairs_max`` agent pairs (N <= 128 by default).
    Above that an exact E_s costs O(N^2) per step (several ms at N = 1000), so it is estimated from a
    fixed, seeded uniform sample of ``shape_pairs_max`` pairs (unbiased; relative standard error
    about ``std / mean / sqrt(shape_pairs_max)``). The :func:`shape_error` function is always exact.
    """

    FIELDS = ("t", "goal_error", "shape_error", "min_clearance", "obstacle_collisions", "agent_collisions",
              "speed_spread", "phase")

    def __init__(self, agent_radius: float, segments: np.ndarray, obstacles: Sequence[np.ndarray],
                 shape_pairs_max: int = 8192) -> None:
        self.agent_radius = float(agent_radius)
        self.segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
        self._segset = SegmentSet(self.segments)
        self._blocked = None
        if len(obstacles):
            self._blocked = shapely.union_all(to_shapely(list(obstacles)))
            shapely.prepare(self._blocked)
        self.shape_pairs_max = int(shape_pairs_max)
        self._sample: tuple[int, np.ndarray, np.ndarray] | None = None
        self._buf = np.zeros((1024, len(self.FIELDS)))
        self._len = 0
        self.min_clearance = float("inf")  # running minimum over all records, m
        self.obstacle_collision_agents: set[int] = set()
        self.agent_collision_pairs: set[tuple[int, int]] = set()

    def _sampled_pairs(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """A fixed uniform sample of distinct agent pairs for N with too many pairs (seeded by N)."""
        if self._sample is None or self._sample[0] != n:
            rng = np.random.default_rng([n, 0x45735F70])
            i = rng.integers(0, n, self.shape_pairs_max)
            j = rng.integers(0, n - 1, self.shape_pairs_max)
            j = j + (j >= i)
            self._sample = (n, i, j)
        return self._sample[1], self._sample[2]

    def record(self, t: float, positions: np.ndarray, goals: np.ndarray | None, velocities: np.ndarray | None,
               phase: int = -1) -> None:
        """Append one step: positions ``(N, 2)`` m, goals ``(N, 2)`` m or None, velocities ``(N, 2)`` m/s or None."""
        p = as_points(positions)
        n = p.shape[0]
        g = None if goals is None else as_points(goals, "goals")
        e = es = float("nan")
        exact = n * (n - 1) // 2 <= self.shape_pairs_max
        pd = pair_distances(p) if (exact and n > 1) else None
        if g is not None:
            dg = p - g
            e = float(np.mean(np.sqrt(dg[:, 0] * dg[:, 0] + dg[:, 1] * dg[:, 1]))) if n else 0.0
            if n < 2:
                es = 0.0
            elif exact:
                es = float(np.mean(np.abs(pd - pair_distances(g))))
            else:
                i, j = self._sampled_pairs(n)
                x, y, gx, gy = p[:, 0], p[:, 1], g[:, 0], g[:, 1]
                dx, dy, ex, ey = x[i] - x[j], y[i] - y[j], gx[i] - gx[j], gy[i] - gy[j]
                es = float(np.mean(np.abs(np.sqrt(dx * dx + dy * dy) - np.sqrt(ex * ex + ey * ey))))
        clear = self._segset.distance(p)
        hit = clear < self.agent_radius
        if self._blocked is not None:
            hit |= shapely.intersects_xy(self._blocked, p[:, 0], p[:, 1])
        if pd is not None and n <= _DENSE_PAIRS_MAX:
            close = pd < 2.0 * self.agent_radius
            if np.any(close):
                ti, tj = triu_pairs(n)
                pairs = np.column_stack([ti[close], tj[close]])
            else:
                pairs = np.zeros((0, 2), dtype=np.int64)
        else:
            pairs = agent_agent_collisions(p, self.agent_radius)
        if np.any(hit):
            self.obstacle_collision_agents.update(int(i) for i in np.flatnonzero(hit))
        if pairs.size:
            self.agent_collision_pairs.update((int(a), int(b)) for a, b in pairs)
        if velocities is None:
            spread = float("nan")
        else:
            v = np.asarray(velocities, dtype=np.float64)
            s = np.hypot(v[:, 0], v[:, 1])
            spread = float(s.max() - s.min()) if s.size else 0.0
        min_clear = float(clear.min()) if clear.size else float("inf")
        self.min_clearance = min(self.min_clearance, min_clear)
        if self._len == self._buf.shape[0]:
            self._buf = np.vstack([self._buf, np.zeros_like(self._buf)])
        self._buf[self._len] = (float(t), e, es, min_clear, float(np.count_nonzero(hit)), float(pairs.shape[0]),
                                spread, float(phase))
        self._len += 1

    def __len__(self) -> int:
        return self._len

    def arrays(self) -> dict[str, np.ndarray]:
        """Each field as a ``(T,)`` float array (collision counts and phase as floats)."""
        data = self._buf[:self._len]
        return {name: data[:, k].copy() for k, name in enumerate(self.FIELDS)}

    def as_dict(self) -> dict[str, object]:
        """JSON-ready summary: per-step lists plus totals (NaN/inf become None)."""
        arr = self.arrays()

        def clean(x: np.ndarray) -> list[float | None]:
            return [float(v) if np.isfinite(v) else None for v in x]

        out: dict[str, object] = {name: clean(values) for name, values in arr.items()}
        finite_clear = arr["min_clearance"][np.isfinite(arr["min_clearance"])]
        out["totals"] = {
            "steps": self._len,
            "min_clearance": float(finite_clear.min()) if finite_clear.size else None,
            "agents_hit_obstacle": sorted(self.obstacle_collision_agents),
            "agent_pairs_in_contact": sorted([list(p) for p in self.agent_collision_pairs]),
            "obstacle_collision_steps": int(np.count_nonzero(arr["obstacle_collisions"])),
            "agent_collision_steps": int(np.count_nonzero(arr["agent_collisions"])),
        }
        return out
