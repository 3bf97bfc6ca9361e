"""Virtual circle fitting (paper Sec. III-A and IV; the method itself is only cited, see NOTES.md).

A circle of radius r_c centred at c is *free* when every known obstacle point lies at least
``R = r_c + circle_margin`` from c and, if ``bounds`` are given, the disc of radius R lies inside
them. A move c0 -> c1 is *safe* when the capsule swept by the disc of radius R along the segment
holds no point either; a point that is already nearer than R to c0 (seen only now) only has to get
no nearer during the move and end farther than before (and beyond r_c), so the circle can back away
from it instead of being stuck. A returned circle never holds a point within r_c.

* :meth:`CircleFitter.initial` (Phase 1): the free circle nearest the swarm's centroid, searched on
  rings of candidates around it (least travel for the swarm).
* :meth:`CircleFitter.next` (Phase 2): one step of at most ``phase2_step`` towards the target T.
  ``direct``: the safe step making the most progress towards T (straight at T when that is safe).
  ``boundary``: when no safe step gets closer to T, follow the blocking obstacle Bug-style: keep one
  turning side, hug the obstacle (the first safe heading sweeping from the obstacle side), and
  leave it (Bug2 / tangent-bug rule) when the straight step towards T is safe and the circle is
  closer to T than where it met the obstacle. ``arrived``: within ``arrival_tol`` of T (the centre
  snaps to T when that circle is free). :class:`~swarm_core.errors.NoFreeCircle` when no safe
  candidate exists at all (Assumption 2 fails).

Obstacle points may be accumulated over time (``params.accumulate_points``); they are stored
exactly (only bit-identical repeats are dropped), so every guarantee above holds for every point
ever seen, not for a grid representative of it. Candidate evaluation is vectorised: only points within reach of the candidates are
considered, found by one distance pass over the stored points.
"""

from __future__ import annotations

import dataclasses
import math
from typing import cast

import numpy as np

from swarm_core.errors import NoFreeCircle
from swarm_core.geometry import SegmentSet, points_in_polygons, polygon_segments, segment_distance_matrix, to_shapely
from swarm_core.params import Params

#: Candidate headings per Phase 2 fit (every 5 degrees).
N_HEADINGS = 72
#: Progress (m) a direct step must make towards T to count as progress.
MIN_PROGRESS_FRAC = 0.05
#: Phase 1: the line from the swarm centroid to the circle centre keeps this far from sensed points, m.
VISIBILITY_CLEARANCE = 0.5


@dataclasses.dataclass(frozen=True)
class FitResult:
    """Outcome of one Phase 2 fit: the new centre (m, world) and how it was found."""

    center: np.ndarray
    mode: str  # "direct" | "boundary" | "arrived"


def swept_distance(origin: np.ndarray, ends: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(P, C)`` distance (m) of each point to each segment ``origin -> ends[c]``.

    The segment is the path of a centre moving from ``origin`` ``(2,)`` to ``ends`` ``(C, 2)``;
    a point is at least ``R`` from the whole path exactly when it lies outside the capsule the
    disc of radius ``R`` sweeps (:meth:`CircleFitter.move_safe`, :meth:`CircleFitter._visible`).
    """
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
    starts = np.broadcast_to(np.asarray(origin, dtype=np.float64).reshape(1, 2), ends.shape)
    return segment_distance_matrix(points, np.hstack([starts, ends]))


#: m: the spacing of the candidate rings around the swarm centroid, and of the candidates along each ring
#: (:meth:`CircleFitter.initial`, :meth:`CircleFitter.free_ring_centres`).
RING_STEP_M = 0.25


def _ring_radii(limit: float) -> np.ndarray:
    """The radii (m) of the candidate rings: every :data:`RING_STEP_M` out to ``limit`` m."""
    result: np.ndarray = np.arange(RING_STEP_M, limit + 1e-9, RING_STEP_M)
    return result


def _ring(center: np.ndarray, r: float, step: float) -> np.ndarray:
    """Candidate centres on the circle of radius ``r`` m about ``center``, about ``step`` m apart (at least 8)."""
    k = max(8, int(math.ceil(2 * math.pi * r / step)))
    a = np.arange(k) * (2 * math.pi / k)
    result: np.ndarray = center + r * np.column_stack([np.cos(a), np.sin(a)])
    return result


class CircleFitter:
    """Fits free virtual circles of radius ``params.r_c`` (see the module docstring).

    ``bounds``: the outer world polygon ``(K, 2)``, known a priori, or None. The fitter is stateful
    in Phase 2 (accumulated points, Bug mode, turning side, hit distance).
    """

    def __init__(self, params: Params, bounds: np.ndarray | None = None) -> None:
        self.params = params
        self.radius = float(params.r_c + params.circle_margin)
        self.bounds = None if bounds is None else np.asarray(bounds, dtype=np.float64)
        self._bound_geom = None if self.bounds is None else to_shapely([self.bounds])[0]  # prepared
        self._bound_edges = None if self.bounds is None else SegmentSet(polygon_segments([self.bounds]))
        self._points = np.zeros((0, 2))
        self._known: set[bytes] = set()
        self.following = False
        self.side = 0  # +1: turn left around the obstacle (obstacle on the right), -1: turn right
        self.d_hit = math.inf
        self.heading: np.ndarray | None = None
        ang = np.arange(N_HEADINGS) * (2 * np.pi / N_HEADINGS)
        self._unit = np.column_stack([np.cos(ang), np.sin(ang)])

    # ------------------------------------------------------------------ points
    @property
    def points(self) -> np.ndarray:
        """Obstacle points known to the fitter, ``(K, 2)`` m."""
        return self._points

    def add_points(self, points: np.ndarray) -> np.ndarray:
        """Merge sensed points into the store (or replace it without accumulation); returns the store."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if not self.params.accumulate_points:
            self._points = pts
            return pts
        if pts.shape[0] == 0:
            return self._points
        pts = np.ascontiguousarray(pts)
        rows = cast("list[bytes]", pts.view(np.dtype((np.void, 16))).ravel().tolist())  # the 16 bytes of each (x, y)
        new = []
        for i, row in enumerate(rows):
            if row not in self._known:
                self._known.add(row)
                new.append(i)
        if new:
            self._points = np.vstack([self._points, pts[new]])
        return self._points

    def _local(self, center: np.ndarray, reach: float, points: np.ndarray) -> np.ndarray:
        d = points - center
        near = np.einsum("ij,ij->i", d, d) <= reach * reach
        result: np.ndarray = points[near]
        return result

    # -------------------------------------------------------------- predicates
    def _inside_bounds(self, centers: np.ndarray) -> np.ndarray:
        """``(C,)`` bool: the disc of radius ``r_c + circle_margin`` about each centre lies inside the bounds.

        The centre must be inside the polygon and at least that radius from every edge. A centre on
        the boundary is at distance 0 < radius, so whether the polygon test counts the boundary
        as inside cannot change the result; the strict test is used (a centre on an edge is out).
        """
        if self._bound_geom is None or self._bound_edges is None:  # no bounds
            return np.ones(centers.shape[0], dtype=bool)
        inside = points_in_polygons(centers, [self._bound_geom], include_boundary=False)
        result: np.ndarray = inside & (self._bound_edges.distance(centers) >= self.radius)
        return result

    def disc_free(self, centers: np.ndarray, points: np.ndarray) -> np.ndarray:
        """``(C,)`` bool: no point nearer than ``r_c + circle_margin`` to each centre, disc inside bounds."""
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
        ok = self._inside_bounds(c)
        if points.shape[0]:
            from scipy.spatial import cKDTree

            if points.shape[0] * c.shape[0] > 200_000:
                d, _ = cKDTree(points).query(c, k=1)
            else:
                diff = c[:, None, :] - points[None, :, :]
                d = np.sqrt(np.min(np.einsum("ijk,ijk->ij", diff, diff), axis=1))
            ok &= d >= self.radius
        return ok

    def move_safe(self, c0: np.ndarray, c1: np.ndarray, points: np.ndarray) -> np.ndarray:
        """``(C,)`` bool: the move from ``c0`` to each ``c1`` row is safe (see the module docstring).

        Every point must end at least ``r_c + circle_margin`` from ``c1``, except a point already
        inside that margin at ``c0`` (seen only now): it may stay in the margin band if it ends
        farther than it was (the circle backs away from it) and outside ``r_c``. The disc never
        sweeps nearer than ``min(r_c + margin, d0)`` to any point.
        """
        c1 = np.asarray(c1, dtype=np.float64).reshape(-1, 2)
        ok = self._inside_bounds(c1)
        if points.shape[0] == 0:
            return ok
        dseg = swept_distance(c0, c1, points)  # (P, C) point to the centre's path
        w = points - c0  # (P, 2)
        d0 = np.sqrt(np.einsum("ij,ij->i", w, w))[:, None]  # (P, 1) point to the old centre
        ex = w[:, 0:1] - (c1[:, 0] - c0[0])
        ey = w[:, 1:2] - (c1[:, 1] - c0[1])
        d1 = np.sqrt(ex * ex + ey * ey)  # (P, C) point to the new centre
        end_ok = (d1 >= self.radius) | ((d0 < self.radius) & (d1 >= self.params.r_c) & (d1 > d0 + 1e-6))
        ok &= np.all(end_ok & (dseg >= np.minimum(self.radius, d0) - 1e-9), axis=0)
        return ok

    def _visible(self, origin: np.ndarray, centers: np.ndarray, points: np.ndarray) -> np.ndarray:
        """``(C,)`` bool: the segment origin -> centre passes no point closer than VISIBILITY_CLEARANCE."""
        if points.shape[0] == 0:
            return np.ones(centers.shape[0], dtype=bool)
        result: np.ndarray = np.all(swept_distance(origin, centers, points) >= VISIBILITY_CLEARANCE, axis=0)
        return result

    # ---------------------------------------------------------------- Phase 1
    def initial(self, positions: np.ndarray, points: np.ndarray, max_search: float | None = None) -> np.ndarray:
        """First free circle near the swarm: the free centre closest to the swarm centroid, ``(2,)`` m.

        Candidates lie on rings every :data:`RING_STEP_M` (0.25 m) around the centroid (about as far apart
        along each ring), out to ``max_search`` (default ``r_c``: the swarm's centroid stays inside the circle,
        so a circle cannot be fitted behind a wall the agents sensed); the straight line from the
        centroid to the centre must also pass no sensed point closer than ``VISIBILITY_CLEARANCE``.
        The best is refined on a 2 cm grid around it (a few rounds, until it stops improving).
        Raises NoFreeCircle when none is free.
        """
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        pts = self.add_points(points) if self.params.accumulate_points else np.asarray(points, float).reshape(-1, 2)
        centroid = pos.mean(axis=0)
        if self.disc_free(centroid[None], pts)[0]:
            result: np.ndarray = centroid
            return result
        limit = self.params.r_c if max_search is None else max_search
        radii = _ring_radii(limit)
        local = self._local(centroid, limit + self.radius, pts)
        for lo in range(0, radii.size, 8):
            ring_r = radii[lo:lo + 8]
            cand = np.vstack([_ring(centroid, float(r), RING_STEP_M) for r in ring_r])
            ok = self.disc_free(cand, local) & self._visible(centroid, cand, local)
            if np.any(ok):
                good = cand[ok]
                d = np.einsum("ij,ij->i", good - centroid, good - centroid)
                best = good[int(np.argmin(d))]
                # refine on a 2 cm grid around the best candidate until it stops improving
                g = np.arange(-0.3, 0.3001, 0.02)
                offsets = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
                for _ in range(6):
                    fine = best + offsets
                    ok = self.disc_free(fine, local) & self._visible(centroid, fine, local)
                    good = np.vstack([fine[ok], best[None]])
                    d = np.einsum("ij,ij->i", good - centroid, good - centroid)
                    k = int(np.argmin(d))
                    if k == good.shape[0] - 1:
                        break
                    best = good[k]
                result = best
                return result
        raise NoFreeCircle(f"no free circle of radius r_c + margin = {self.radius:.2f} m within {limit:.1f} m of the "
                           f"swarm centroid {np.round(centroid, 2).tolist()}")

    def free_ring_centres(self, positions: np.ndarray, points: np.ndarray, max_search: float | None = None) -> np.ndarray:
        """Every free centre on :meth:`initial`'s candidate rings, nearest the swarm centroid first, ``(C, 2)`` m.

        The same rings (every 0.25 m out to ``max_search``, default ``r_c``), the same tests (free
        disc, the line from the centroid visible) against ``points`` ``(K, 2)`` as given (the store is
        not changed), no refinement; ties in distance keep the ring order. Used when the nearest
        centre is not good enough for a reason the fitter does not know (a re-plan around robots that
        stand, :meth:`swarm_core.roles.CentralPlanner.plan`)."""
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        centroid = pos.mean(axis=0)
        limit = self.params.r_c if max_search is None else max_search
        radii = _ring_radii(limit)
        local = self._local(centroid, limit + self.radius, pts)
        parts = []
        # eight rings at a time, as initial(): all rings at once made (points, candidates) arrays of about 1 GB
        # at N = 1000 (3,600 candidates; central's RSS 1.4 GB in a re-plan round three standing robots)
        for lo in range(0, max(radii.size, 1), 8):  # the centroid alone when no ring fits in max_search
            cand = np.vstack(([centroid[None]] if lo == 0 else [])
                             + [_ring(centroid, float(r), RING_STEP_M) for r in radii[lo:lo + 8]])
            parts.append(cand[self.disc_free(cand, local) & self._visible(centroid, cand, local)])
        good = np.vstack(parts)
        d = np.einsum("ij,ij->i", good - centroid, good - centroid)
        result: np.ndarray = good[np.argsort(d, kind="stable")]
        return result

    # ---------------------------------------------------------------- Phase 2
    def next(self, center: np.ndarray, target: np.ndarray, points: np.ndarray) -> FitResult:
        """Next free circle towards ``target``, at most ``phase2_step`` from ``center`` (module doc)."""
        p = self.params
        c0 = np.asarray(center, dtype=np.float64).reshape(2)
        tgt = np.asarray(target, dtype=np.float64).reshape(2)
        pts = self.add_points(points)
        step = p.phase2_step
        local = self._local(c0, step + self.radius + 1e-6, pts)
        to_t = tgt - c0
        dist = float(math.hypot(to_t[0], to_t[1]))
        if dist <= step and self.move_safe(c0, tgt[None], local)[0]:
            self.following = False
            return FitResult(tgt.copy(), "arrived")
        if dist <= p.arrival_tol and self.disc_free(c0[None], local)[0]:
            return FitResult(c0.copy(), "arrived")
        if dist > 1e-12:
            u_t = to_t / dist
        else:  # on T but T's circle is not free (a point seen only now): step off it
            u_t = self.heading if self.heading is not None else np.array([1.0, 0.0])
        direct = c0 + min(step, dist if dist > 1e-12 else step) * u_t
        direct_ok = bool(self.move_safe(c0, direct[None], local)[0])
        cands = c0 + step * self._unit
        ok = self.move_safe(c0, cands, local)
        if not np.any(ok) and not direct_ok:
            raise NoFreeCircle(f"no safe circle within {step} m of {np.round(c0, 2).tolist()} (all "
                               f"{N_HEADINGS} headings blocked)")
        if self.following:
            if direct_ok and (dist < self.d_hit - 1e-6 or not np.any(ok)):
                self.following = False
            else:
                return self._follow(c0, cands, ok, u_t)
        if direct_ok:
            self.heading = u_t
            return FitResult(direct, "direct")
        d_new = np.hypot(tgt[0] - cands[:, 0], tgt[1] - cands[:, 1])
        progress = dist - d_new
        good = ok & (progress >= MIN_PROGRESS_FRAC * step)
        if np.any(good):
            k = int(np.argmax(np.where(good, progress, -np.inf)))
            self.heading = self._unit[k]
            return FitResult(cands[k], "direct")
        # blocked: start following the boundary; the turning side is the one whose nearest free
        # heading deviates least from the direction of T
        self.following = True
        self.d_hit = dist
        ang_t = math.atan2(u_t[1], u_t[0])
        ang = np.arange(N_HEADINGS) * (2 * np.pi / N_HEADINGS)
        dev = (ang - ang_t + np.pi) % (2 * np.pi) - np.pi
        dev = np.where(ok, dev, np.nan)
        k = int(np.nanargmin(np.abs(dev)))
        self.side = 1 if dev[k] >= 0 else -1
        self.heading = self._unit[k]
        return FitResult(cands[k], "boundary")

    def _follow(self, c0: np.ndarray, cands: np.ndarray, ok: np.ndarray, u_t: np.ndarray) -> FitResult:
        """Bug-style hugging: sweep headings from the obstacle side towards the turning side."""
        h = self.heading if self.heading is not None else u_t
        ang_h = math.atan2(h[1], h[0])
        ang = np.arange(N_HEADINGS) * (2 * np.pi / N_HEADINGS)
        # offset from (heading - side * 135 deg), measured in the turning direction
        start = ang_h - self.side * (3 * np.pi / 4)
        off = ((ang - start) * self.side) % (2 * np.pi)
        order = np.argsort(np.where(ok, off, np.inf), kind="stable")
        k = int(order[0])
        self.heading = self._unit[k]
        return FitResult(cands[k], "boundary")

    def reset_mode(self) -> None:
        """Forget the Bug state (not the points)."""
        self.following = False
        self.side = 0
        self.d_hit = math.inf
        self.heading = None
