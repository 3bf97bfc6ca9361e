"""The carried object and its fragility model (the paper's "fragile object", made measurable).

Once loaded at ``O_c`` (fixed orientation, as in the paper) the object rides rigidly on its supporting
agents: the agents under its footprint at loading. Its centre follows their mean displacement since
loading. Three quantities are watched every step:

* strain: the largest relative change of any supporter-to-supporter distance against the loading
  configuration, ``max_ij | ||p_i - p_j|| - d0_ij | / d0_ij`` (dimensionless);
* speed spread: ``max - min`` speed over the supporters, m/s (the paper's "uniform velocities");
* clearance: distance from the footprint polygon to the nearest obstacle or the outside of the world
  bounds, m; 0 when it touches or overlaps one.

Two break criteria (``criterion``; ``Params.break_criterion``):

* ``"rigid_fit"`` (default), a physical reading: the object is rigid and rests on compliant pads.
  Every step the rigid motion of the supports since loading is fitted by least squares (Kabsch,
  :mod:`swarm_core.rigid_fit`); a support's *offset* from the fit is how far its pad is deformed.
  The object breaks (slips off or is torn) when an offset exceeds ``pad_tol`` (m, the pads'
  compliance), when the object's acceleration (second difference of its centre over ``dt``)
  exceeds ``accel_tol`` (m/s², the inertial load the pads' grip holds; 0 = no limit), or when its
  footprint touches an obstacle. Strain and speed spread are still measured (``max_strain``,
  ``max_speed_spread``) but do not break it.
* ``"strain"`` (the earlier criterion): strain exceeds ``strain_tol``, the spread exceeds
  ``speed_spread_tol``, or the clearance reaches 0.

Either way the largest support offset and acceleration are measured (``max_support_offset``,
``max_accel``). Breaking is latched and keeps the first reason. Loading with fewer than 3
supporters (no stable support) also leaves the object broken, with that reason; :meth:`ObjectModel.load`
does not raise for it, so the mission can report it as a failure.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import numpy as np
import shapely

from swarm_core.errors import ConfigError
from swarm_core.geometry import as_points, as_polygon, pair_distances
from swarm_core.rigid_fit import fit_rigid

#: Minimum number of supporting agents for a stable load.
MIN_SUPPORTERS = 3
#: Break criteria (:class:`ObjectModel` ``criterion``).
BREAK_CRITERIA = ("rigid_fit", "strain")


@dataclasses.dataclass(frozen=True)
class ObjectStatus:
    """Snapshot of the object (world frame, SI units)."""

    loaded: bool
    broken: bool
    reason: str  # first reason it broke, "" while intact
    center: np.ndarray  # (2,) m
    footprint_world: np.ndarray  # (K, 2) m
    supporting: np.ndarray  # (M,) int agent ids
    strain: float  # 1
    speed_spread: float  # m/s
    clearance: float  # m, 0 when touching an obstacle
    support_offset: float = 0.0  # m, largest support offset from the rigid fit
    accel: float = 0.0  # m/s^2, the object's acceleration (0 until two steps after loading)


class ObjectModel:
    """Rigid object of footprint ``footprint_local`` (``(K, 2)`` m about its centre) carried by agents.

    ``obstacles``: list of ``(K, 2)`` polygons; ``bounds``: outer world polygon or None (leaving it is
    a collision too). ``strain_tol`` (1) and ``speed_spread_tol`` (m/s) are the break thresholds.
    ``support_radius`` (m): an agent supports the object when its centre lies within this distance of
    the footprint (0: centre on or under the footprint; pass the agent radius to count every agent
    whose body touches the object's underside). ``criterion`` (:data:`BREAK_CRITERIA`), ``pad_tol``
    (m), ``accel_tol`` (m/s², 0 = none) and ``dt`` (s, the update period) as in the module docstring;
    the constructor's default is the earlier ``"strain"`` criterion; :meth:`of_scenario` builds the
    mission's object (``Params.break_criterion`` and its tolerances), as every runner must.
    """

    @classmethod
    def of_scenario(cls, scenario: Any) -> "ObjectModel":
        """The mission's object: ``scenario``'s footprint, obstacles and bounds, and its Params' break
        criterion, tolerances and step (the world model and the standalone monitor both call this)."""
        p = scenario.params
        return cls(scenario.footprint_local, p.strain_tol, p.speed_spread_tol, scenario.obstacles, scenario.bounds,
                   criterion=p.break_criterion, pad_tol=p.pad_tol, accel_tol=p.accel_tol, dt=p.dt)

    def __init__(self, footprint_local: np.ndarray, strain_tol: float, speed_spread_tol: float,
                 obstacles: Sequence[np.ndarray], bounds: np.ndarray | None, *, support_radius: float = 0.0,
                 criterion: str = "strain", pad_tol: float = 0.01, accel_tol: float = 0.0, dt: float = 0.05) -> None:
        if criterion not in BREAK_CRITERIA:
            raise ConfigError("break_criterion", f"unknown criterion '{criterion}'",
                              f"use one of: {', '.join(BREAK_CRITERIA)}")
        for name, value in (("pad_tol", pad_tol), ("dt", dt)):
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(name, f"must be a positive finite number, got {value}", f"set {name} > 0")
        if not (np.isfinite(accel_tol) and accel_tol >= 0):
            raise ConfigError("accel_tol", f"must be >= 0 (0 = no limit), got {accel_tol}", "set accel_tol >= 0 m/s^2")
        self.criterion = criterion
        self.pad_tol = float(pad_tol)
        self.accel_tol = float(accel_tol)
        self.dt = float(dt)
        self.max_support_offset = 0.0
        self.max_accel = 0.0
        self._centers: list[np.ndarray] = []
        if not (np.isfinite(support_radius) and support_radius >= 0):
            raise ConfigError("support_radius", f"must be >= 0, got {support_radius}",
                              "pass 0 (agent centres under the footprint) or the agent radius in metres")
        self.support_radius = float(support_radius)
        self.footprint_local = as_polygon(footprint_local, "object.footprint")
        if not shapely.Polygon(self.footprint_local).is_valid:
            raise ConfigError("object.footprint", "the footprint is not a simple polygon",
                              "list its vertices in order around the boundary, without self-crossings")
        for name, value in (("strain_tol", strain_tol), ("speed_spread_tol", speed_spread_tol)):
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(name, f"must be a positive finite number, got {value}", f"set {name} > 0")
        self.strain_tol = float(strain_tol)
        self.speed_spread_tol = float(speed_spread_tol)
        geoms = [shapely.make_valid(shapely.Polygon(as_polygon(p, f"obstacles[{k}]"))) for k, p in enumerate(obstacles)]
        if bounds is not None:
            b = shapely.Polygon(as_polygon(bounds, "bounds"))
            x0, y0, x1, y1 = b.bounds
            pad = max(x1 - x0, y1 - y0) + 1.0
            geoms.append(shapely.box(x0 - pad, y0 - pad, x1 + pad, y1 + pad).difference(b))
        self._blocked = shapely.union_all(geoms) if geoms else None
        if self._blocked is not None:
            shapely.prepare(self._blocked)
        self.max_strain = 0.0
        self.max_speed_spread = 0.0
        self.min_clearance = np.inf
        self._loaded = False
        self._broken = False
        self._reason = ""
        self._supporting = np.zeros(0, dtype=np.int64)
        self._ref_positions = np.zeros((0, 2))
        self._ref_dist = np.zeros(0)
        self._ref_ok = False
        self._inv_ref = np.zeros(0)
        self._load_center = np.zeros(2)
        self._status = ObjectStatus(loaded=False, broken=False, reason="", center=np.zeros(2),
                                    footprint_world=self.footprint_local.copy(),
                                    supporting=self._supporting, strain=0.0, speed_spread=0.0, clearance=np.inf)

    def clearance_of(self, footprint_world: np.ndarray) -> float:
        """Distance (m) from a world footprint to the nearest obstacle or the outside of the bounds; 0 if touching."""
        if self._blocked is None:
            return float("inf")
        # distance is 0 for touching or overlapping geometries
        return float(shapely.distance(shapely.Polygon(footprint_world), self._blocked))

    def load(self, positions: np.ndarray, center: np.ndarray, exclude: Sequence[int] = ()) -> ObjectStatus:
        """Place the object at ``center`` (m) on the agents now under its footprint (see ``support_radius``).

        Records the supporters' positions and pairwise distances as the reference for strain. With
        fewer than 3 supporters, or a footprint touching an obstacle, the object is broken at once.
        Loading again starts a fresh load (the latch is cleared; ``max_strain`` etc. keep running).
        ``exclude``: agent ids that cannot support it (lost robots, their lift lowered).
        """
        pos = as_points(positions, "positions")
        c = np.asarray(center, dtype=np.float64).reshape(2)
        footprint = self.footprint_local + c
        geom = shapely.Polygon(footprint)
        if self.support_radius > 0:
            geom = geom.buffer(self.support_radius)
        inside = shapely.intersects_xy(geom, pos[:, 0], pos[:, 1])
        if len(exclude):  # lost agents (lift lowered) do not take the object
            inside[np.asarray(list(exclude), dtype=np.int64)] = False
        self._supporting = np.flatnonzero(inside).astype(np.int64)
        self._ref_positions = pos[self._supporting].copy()
        self._ref_dist = pair_distances(self._ref_positions) if self._supporting.size > 1 else np.zeros(0)
        self._ref_ok = bool(np.all(self._ref_dist > 0))
        self._inv_ref = 1.0 / self._ref_dist if self._ref_ok else np.zeros(0)
        self._load_center = c.copy()
        self._centers = [c.copy()]
        self._loaded = True
        self._broken = False
        self._reason = ""
        clear = self.clearance_of(footprint)
        if self._supporting.size < MIN_SUPPORTERS:
            self._break(f"only {self._supporting.size} agents under the object at loading "
                        f"(at least {MIN_SUPPORTERS} are needed to hold it)")
        elif np.any(self._ref_dist <= 0):
            self._break("two supporting agents occupy the same point at loading")
        if clear <= 0:
            self._break("the object's footprint touches an obstacle at loading")
        self.min_clearance = min(self.min_clearance, clear)
        self._status = ObjectStatus(loaded=True, broken=self._broken, reason=self._reason, center=c.copy(),
                                    footprint_world=footprint, supporting=self._supporting.copy(), strain=0.0,
                                    speed_spread=0.0, clearance=clear)
        return self._status

    def _break(self, reason: str) -> None:
        if not self._broken:
            self._broken = True
            self._reason = reason

    def update(self, positions: np.ndarray, velocities: np.ndarray) -> ObjectStatus:
        """Move the object with its supporters and check strain, speed spread and clearance.

        ``positions`` ``(N, 2)`` m and ``velocities`` ``(N, 2)`` m/s of all agents (row = id).
        Before :meth:`load` this returns the unloaded status unchanged.
        """
        if not self._loaded:
            return self._status
        sup = self._supporting
        pos = np.asarray(positions, dtype=np.float64)[sup]
        vel = np.asarray(velocities, dtype=np.float64)[sup]
        if sup.size:
            center = self._load_center + (pos - self._ref_positions).mean(axis=0)
        else:
            center = self._load_center.copy()
        footprint = self.footprint_local + center
        strain = 0.0
        if self._ref_dist.size and self._ref_ok:
            strain = float(np.max(np.abs(pair_distances(pos) - self._ref_dist) * self._inv_ref))
        if sup.size:
            speed = np.sqrt(vel[:, 0] * vel[:, 0] + vel[:, 1] * vel[:, 1])
            spread = float(speed.max() - speed.min())
        else:
            spread = 0.0
        clear = self.clearance_of(footprint)
        fit = fit_rigid(self._ref_positions, pos)
        offset = fit.max_offset
        self._centers = (self._centers + [center])[-3:]
        accel = 0.0
        if len(self._centers) == 3:
            c0, c1, c2 = self._centers
            accel = float(np.hypot(*((c2 - 2.0 * c1 + c0) / (self.dt * self.dt))))
        if self.criterion == "strain":
            if strain > self.strain_tol:
                self._break(f"strain {strain:.4f} exceeded strain_tol {self.strain_tol}")
            if spread > self.speed_spread_tol:
                self._break(f"speed spread {spread:.3f} m/s exceeded speed_spread_tol {self.speed_spread_tol} m/s")
        else:
            if offset > self.pad_tol:
                worst = int(sup[int(np.argmax(fit.offsets))])
                self._break(f"support robot_{worst} moved {offset * 1000:.1f} mm from the object's rigid motion "
                            f"(pad_tol {self.pad_tol * 1000:g} mm)")
            if self.accel_tol > 0 and accel > self.accel_tol:
                self._break(f"acceleration {accel:.2f} m/s^2 exceeded accel_tol {self.accel_tol} m/s^2")
        if clear <= 0:
            self._break(f"the object's footprint hit an obstacle near ({center[0]:.2f}, {center[1]:.2f})")
        self.max_strain = max(self.max_strain, strain)
        self.max_speed_spread = max(self.max_speed_spread, spread)
        self.min_clearance = min(self.min_clearance, clear)
        self.max_support_offset = max(self.max_support_offset, offset)
        self.max_accel = max(self.max_accel, accel)
        self._status = ObjectStatus(loaded=True, broken=self._broken, reason=self._reason, center=center,
                                    footprint_world=footprint, supporting=sup.copy(), strain=strain,
                                    speed_spread=spread, clearance=clear, support_offset=offset, accel=accel)
        return self._status

    def status(self) -> ObjectStatus:
        """Latest status (the unloaded one before :meth:`load`)."""
        return self._status
