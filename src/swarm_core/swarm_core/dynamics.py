"""Agent dynamics, paper Eq. 1, with a top speed.

Eq. 1: ``dp_i/dt = -k_c (p_i - Omega_i) + k_r sum_{j != i} w(||p_i - p_j||) (p_i - p_j)``.
The printed weight is ``w(d) = exp(-d / r_s^2)`` (``params.repulsion == "literal"``); the default is the
squared reading ``w(d) = exp(-d^2 / r_s^2)`` of the source model (Gazi & Passino 2004; NOTES.md),
whose repulsion region is about ``2 r_s`` as Theorem 1 assumes. Real robots have a top speed the
paper does not state, so each agent's velocity is saturated at ``params.v_max`` (direction kept).

Neighbours farther than the cutoff, where ``w(d) d`` has fallen below 1e-12 of its peak, are
skipped (a k-d tree finds the rest above 40 agents); the result equals the dense sum to that relative
accuracy.
"""

from __future__ import annotations

import functools
import math
from typing import Callable, Sequence

import numpy as np

from swarm_core.errors import ConfigError
from swarm_core.geometry import as_points
from swarm_core.params import Params

#: Relative size of the neglected repulsion terms.
CUTOFF_REL = 1e-12
#: Below this many agents the O(N^2) dense sum is cheaper than a k-d tree.
_DENSE_MAX = 40


def repulsion_weight(d: np.ndarray, r_s: float, form: str) -> np.ndarray:
    """Eq. 1 repulsion weight ``w(d)`` (dimensionless) for distances ``d`` in m."""
    if form == "squared":
        result: np.ndarray = np.exp(-(d * d) / (r_s * r_s))
        return result
    if form == "literal":
        return np.exp(-d / (r_s * r_s))
    raise ConfigError("repulsion", f"unknown choice '{form}'", "use one of: squared, literal")


@functools.lru_cache(maxsize=64)
def repulsion_cutoff(r_s: float, form: str, rel: float = CUTOFF_REL) -> float:
    """Distance (m) beyond which ``w(d) d`` stays below ``rel`` times its peak value."""
    f: Callable[[float], float]
    if form == "squared":
        peak_d = r_s / math.sqrt(2.0)
        f = lambda d: d * math.exp(-(d * d) / (r_s * r_s))  # noqa: E731
    elif form == "literal":
        peak_d = r_s * r_s
        f = lambda d: d * math.exp(-d / (r_s * r_s))  # noqa: E731
    else:
        raise ConfigError("repulsion", f"unknown choice '{form}'", "use one of: squared, literal")
    target = rel * f(peak_d)
    lo, hi = peak_d, peak_d * 2.0
    while f(hi) > target:
        lo, hi = hi, hi * 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid) > target:
            lo = mid
        else:
            hi = mid
    return hi


def saturate(velocities: np.ndarray, v_max: float) -> np.ndarray:
    """Scale every row whose norm exceeds ``v_max`` (m/s) down to ``v_max``, direction kept."""
    v = np.asarray(velocities, dtype=np.float64)
    speed = np.sqrt(np.einsum("ij,ij->i", v, v))
    over = speed > v_max
    if np.any(over):
        v = v.copy()
        # 4 ulp inside v_max, so no norm implementation rounds the result above it
        v[over] *= (v_max * (1.0 - 4.0 * np.finfo(np.float64).eps) / speed[over])[:, None]
    return v


def _repulsion_dense(pos: np.ndarray, rows: np.ndarray | None, r_s: float, form: str, cutoff: float) -> np.ndarray:
    """Sum of Eq. 1 repulsion terms for ``rows`` (all if None) against all agents, ``(R, 2)`` (without k_r)."""
    p = pos if rows is None else pos[rows]
    dx = p[:, 0:1] - pos[:, 0]
    dy = p[:, 1:2] - pos[:, 1]
    d2 = dx * dx + dy * dy
    if form == "squared":
        w = np.exp(d2 * (-1.0 / (r_s * r_s)))
    else:
        w = np.exp(np.sqrt(d2) * (-1.0 / (r_s * r_s)))
    w[d2 > cutoff * cutoff] = 0.0
    return np.column_stack([(w * dx).sum(axis=1), (w * dy).sum(axis=1)])


def _repulsion_tree(pos: np.ndarray, r_s: float, form: str, cutoff: float) -> np.ndarray:
    """Sum of Eq. 1 repulsion terms for all agents using k-d tree neighbour pairs, ``(N, 2)``."""
    from scipy.spatial import cKDTree  # lazy: keeps scipy out of agent processes (RSS)

    pairs = cKDTree(pos).query_pairs(cutoff, output_type="ndarray")
    out = np.zeros_like(pos)
    if pairs.shape[0] == 0:
        return out
    i, j = pairs[:, 0], pairs[:, 1]
    diff = pos[i] - pos[j]
    d2 = np.einsum("ij,ij->i", diff, diff)
    w = np.exp(-d2 / (r_s * r_s)) if form == "squared" else np.exp(-np.sqrt(d2) / (r_s * r_s))
    n = pos.shape[0]
    tx, ty = w * diff[:, 0], w * diff[:, 1]
    out[:, 0] = np.bincount(i, tx, n) - np.bincount(j, tx, n)
    out[:, 1] = np.bincount(i, ty, n) - np.bincount(j, ty, n)
    return out


def eq1_velocity(positions: np.ndarray, goals: np.ndarray, params: Params,
                 rows: np.ndarray | Sequence[int] | None = None, dense: bool = False) -> np.ndarray:
    """Eq. 1 velocity command (m/s, world frame), saturated at ``params.v_max``.

    ``positions`` ``(N, 2)`` m, row = agent id. Without ``rows``: ``goals`` is ``(N, 2)`` and the
    result ``(N, 2)``. With ``rows`` (agent ids): only those agents are computed (against all
    neighbours); ``goals`` is then ``(len(rows), 2)`` in the order of ``rows`` or, when it has N rows
    and ``len(rows) != N``, the full goal table indexed by agent id. ``dense`` (with ``rows``): every
    row's repulsion is the dense sum over all N agents, the one a one-row call takes, so each row equals
    that call's result bit for bit (an agent group's members, :func:`swarm_core.roles.group_commands`);
    else many rows of a large swarm use the k-d tree (the same terms, summed in another order).
    """
    pos = as_points(positions, "positions")
    g = as_points(goals, "goals")
    n = pos.shape[0]
    if rows is None:
        sel = None
        if g.shape[0] != n:
            raise ConfigError("goals", f"expected {n} goals (one per agent), got {g.shape[0]}", "pass an (N, 2) goal array")
    else:
        sel = np.atleast_1d(np.asarray(rows, dtype=np.int64))
        if sel.size and (sel.min() < 0 or sel.max() >= n):
            raise ConfigError("rows", f"agent ids must be in 0..{n - 1}, got {sel.tolist()}", "pass valid agent ids")
        if g.shape[0] == sel.size:
            pass
        elif g.shape[0] == n:
            g = g[sel]
        else:
            raise ConfigError("goals", f"expected {sel.size} or {n} goals, got {g.shape[0]}",
                              "pass the goals of the selected rows or the full (N, 2) table")
    p_sel = pos if sel is None else pos[sel]
    v = -params.k_c * (p_sel - g)
    if params.k_r != 0.0 and n > 1:
        cutoff = repulsion_cutoff(params.r_s, params.repulsion)
        if sel is None:
            if n <= _DENSE_MAX:
                rep = _repulsion_dense(pos, None, params.r_s, params.repulsion, cutoff)
            else:
                rep = _repulsion_tree(pos, params.r_s, params.repulsion, cutoff)
        elif dense or sel.size * n <= 64 * _DENSE_MAX or sel.size <= 8:
            rep = _repulsion_dense(pos, sel, params.r_s, params.repulsion, cutoff)
        else:
            rep = _repulsion_tree(pos, params.r_s, params.repulsion, cutoff)[sel]
        v = v + params.k_r * rep
    return saturate(v, params.v_max)


def eq1_velocity_views(views: np.ndarray, goals: np.ndarray, params: Params) -> np.ndarray:
    """Eq. 1 for every agent against its own view of the others, ``(N, 2)`` m/s, saturated at ``v_max``.

    ``views`` ``(N, N, 2)`` m: ``views[i]`` is agent i's picture of all positions (its own row
    ``views[i, i]``); ``goals`` ``(N, 2)``. Row i equals ``eq1_velocity(views[i], goals[i], params,
    rows=[i])`` (the same dense sum, element by element).
    """
    v3 = np.asarray(views, dtype=np.float64)
    n = v3.shape[0]
    idx = np.arange(n)
    p = v3[idx, idx]
    v = -params.k_c * (p - np.asarray(goals, dtype=np.float64))
    if params.k_r != 0.0 and n > 1:
        cutoff = repulsion_cutoff(params.r_s, params.repulsion)
        dx = p[:, 0:1] - v3[:, :, 0]
        dy = p[:, 1:2] - v3[:, :, 1]
        d2 = dx * dx + dy * dy
        if params.repulsion == "squared":
            w = np.exp(d2 * (-1.0 / (params.r_s * params.r_s)))
        else:
            w = np.exp(np.sqrt(d2) * (-1.0 / (params.r_s * params.r_s)))
        w[d2 > cutoff * cutoff] = 0.0
        v = v + params.k_r * np.column_stack([(w * dx).sum(axis=1), (w * dy).sum(axis=1)])
    return saturate(v, params.v_max)


def eq1_velocity_dense(positions: np.ndarray, goals: np.ndarray, params: Params) -> np.ndarray:
    """Reference Eq. 1 with the full O(N^2) sum and no cutoff (for tests and benchmarks)."""
    pos = as_points(positions, "positions")
    diff = pos[:, None, :] - pos[None, :, :]
    d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    w = repulsion_weight(d, params.r_s, params.repulsion)
    np.fill_diagonal(w, 0.0)
    v = -params.k_c * (pos - as_points(goals, "goals")) + params.k_r * np.einsum("ij,ijk->ik", w, diff)
    return saturate(v, params.v_max)


def integrate(positions: np.ndarray, velocities: np.ndarray, dt: float) -> np.ndarray:
    """Explicit (forward) Euler step ``p + v dt``: m, m/s, s. Velocities are held over the step."""
    return np.asarray(positions, dtype=np.float64) + dt * np.asarray(velocities, dtype=np.float64)
