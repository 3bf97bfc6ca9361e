"""Scenarios: world, swarm start, target, object footprint and parameters, from YAML.

A scenario file (see ``swarm_core/scenarios/*.yaml`` for commented examples) holds:

* ``name``, ``description``, ``seed`` (default seed of the start region and sensor noise);
* ``bounds``: the outer world polygon, as a vertex list or ``{min: [x, y], max: [x, y]}``;
* ``obstacles``: a list of polygons (vertex lists, or ``{rectangle: {center, width, height}}``);
* ``corridors`` (optional): ``{width, paths: [[[x, y], ...], ...]}``; everything inside the bounds
  and outside these buffered poly-lines becomes obstacle (handy for maze-like worlds);
* ``starts``: an explicit list of ``[x, y]`` (the first N are used) or a seeded region
  ``{region: {min: [x, y], max: [x, y]}, min_spacing: s}``;
* ``target``: ``[x, y]`` (the paper's T; written into ``params.target``);
* ``footprint``: ``{rectangle: {width, height}}``, ``{hexagon: {radius}}`` or ``{polygon: [[x, y], ...]}``
  (any simple polygon, vertices relative to the object centre, which sits at O_c);
* ``params``: any :class:`~swarm_core.params.Params` field.

``load_scenario("random:<seed>")`` builds a seeded random world instead (:func:`random_scenario` on
:func:`swarm_core.worldgen.random_world`).

Everything is validated into :class:`~swarm_core.errors.ConfigError` (field, reason, fix):
Assumption 1 (the footprint fits in the circle), Theorem 1 (via Params), enough goals for N,
starts and target clear of obstacles and inside the bounds, and Assumption 2 (a coarse grid search
for a corridor wide enough for the circle of radius ``r_c + circle_margin`` from the start area to T).
Odd N is accepted: the assignment splits it ceil(N/2) / floor(N/2) over the two segments.
"""

from __future__ import annotations

import dataclasses
import math
import os
from importlib import resources
from typing import Any, Mapping

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry
import yaml

from swarm_core.errors import ConfigError
from swarm_core.params import Params
from swarm_core.worldgen import random_world

#: Grid resolution of the Assumption 2 path check, m.
PATH_GRID_RES = 0.25
_TOP_KEYS = ("name", "description", "seed", "bounds", "obstacles", "corridors", "starts", "target", "footprint",
             "params")


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A fully validated mission set-up (world frame, metres)."""

    name: str
    description: str
    bounds: np.ndarray  # (K, 2) outer world polygon
    obstacles: list[np.ndarray]  # (K_i, 2) polygons
    starts: np.ndarray  # (N, 2) initial agent positions
    target: np.ndarray  # (2,) T, equals params.target
    footprint_local: np.ndarray  # (K, 2) object outline about the object centre
    params: Params
    seed: int

    @property
    def n_agents(self) -> int:
        return int(self.starts.shape[0])


def builtin_dir() -> str:
    """Directory of the built-in scenario files."""
    return str(resources.files("swarm_core").joinpath("scenarios"))


def builtin_scenarios() -> list[str]:
    """Names of the built-in scenarios (files ``swarm_core/scenarios/<name>.yaml``)."""
    d = builtin_dir()
    return sorted(f[:-5] for f in os.listdir(d) if f.endswith(".yaml"))


def load_scenario(name_or_path: str, n_agents: int | None = None, seed: int | None = None,
                  overrides: Mapping[str, Any] | None = None, check_path: bool = True) -> Scenario:
    """Load and validate a built-in scenario (by name) or a YAML file (by path).

    ``n_agents`` and ``seed`` override the file; ``overrides`` are Params fields (e.g. from
    ``--set v_max=1.0``) applied over the file's ``params:`` block. Raises ConfigError.
    """
    if isinstance(name_or_path, str) and (name_or_path == "random" or name_or_path.startswith("random:")):
        tail = name_or_path.partition(":")[2]
        if tail and not tail.isdigit():
            raise ConfigError("scenario", f"'{name_or_path}' is not random:<seed>", "write e.g. random:7")
        # random:<w> names the world; ``seed`` is then the mission seed (start positions, master
        # choice), as for a built-in scenario. Bare "random": the world of ``seed`` (0 if None).
        world_seed = int(tail) if tail else (0 if seed is None else int(seed))
        return random_scenario(world_seed, n_agents=n_agents, overrides=overrides, mission_seed=seed if tail else None)
    text, where = _read_source(name_or_path)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        line = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(where, f"malformed YAML{line}: {problem}",
                          "fix the YAML syntax there (indentation, colons, brackets)") from None
    if not isinstance(data, Mapping):
        raise ConfigError(where, "the file must hold a mapping of keys (name, bounds, obstacles, ...)",
                          "start the file with 'name: ...' lines, see swarm_core/scenarios/open_field.yaml")
    return scenario_from_dict(data, where=where, n_agents=n_agents, seed=seed, overrides=overrides,
                              check_path=check_path)


def random_scenario(seed: int, n_agents: int | None = None, overrides: Mapping[str, Any] | None = None,
                    mission_seed: int | None = None, **kwargs: Any) -> Scenario:
    """A validated scenario of :func:`swarm_core.worldgen.random_world` (path-checked, Assumption 2).

    ``seed``: the world's. ``kwargs`` go to ``random_world``. A draw whose path check fails is
    redrawn (up to 8 draws, seeds ``seed * 1000 + attempt``). The scenario's seed (start positions,
    master choice) is ``mission_seed``, or the world's ``seed`` when None.
    """
    for attempt in range(8):
        data = random_world(seed if attempt == 0 else seed * 1000 + attempt, **kwargs)
        data["seed"] = int(seed)
        try:
            return scenario_from_dict(data, where=f"random:{seed}", n_agents=n_agents, seed=mission_seed,
                                      overrides=overrides)
        except ConfigError as exc:
            if not exc.field.endswith(": path"):
                raise
    raise ConfigError(f"random:{seed}", "no world with a path was found in 8 draws", "try another seed")


def _read_source(name_or_path: str) -> tuple[str, str]:
    if not isinstance(name_or_path, str) or not name_or_path:
        raise ConfigError("scenario", f"expected a scenario name or YAML path, got {name_or_path!r}",
                          f"use one of: {', '.join(builtin_scenarios())} or a path to a .yaml file")
    looks_like_path = os.sep in name_or_path or name_or_path.endswith((".yaml", ".yml"))
    if looks_like_path or os.path.isfile(name_or_path):
        path = name_or_path
        if not os.path.isfile(path):
            raise ConfigError("scenario", f"file '{path}' does not exist",
                              f"give an existing YAML file or a built-in name: {', '.join(builtin_scenarios())}")
        where = os.path.basename(path)
    else:
        if name_or_path not in builtin_scenarios():
            raise ConfigError("scenario", f"unknown scenario '{name_or_path}'",
                              f"use one of: {', '.join(builtin_scenarios())}, or a path to a .yaml file")
        path = os.path.join(builtin_dir(), name_or_path + ".yaml")
        where = name_or_path + ".yaml"
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read(), where
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("scenario", f"cannot read '{path}': {exc}", "check the file's permissions and encoding") from None


def scenario_from_dict(data: Mapping[str, Any], where: str = "scenario", n_agents: int | None = None,
                       seed: int | None = None, overrides: Mapping[str, Any] | None = None,
                       check_path: bool = True) -> Scenario:
    """Build a validated :class:`Scenario` from a parsed mapping (see the module docstring)."""
    for key in data:
        if key not in _TOP_KEYS:
            raise ConfigError(f"{where}.{key}", "unknown key", f"use only: {', '.join(_TOP_KEYS)}")
    for key in ("bounds", "starts", "target", "footprint"):
        if key not in data:
            raise ConfigError(f"{where}.{key}", "missing", f"add '{key}:' (see swarm_core/scenarios/open_field.yaml)")
    name = str(data.get("name", os.path.splitext(where)[0]))
    description = str(data.get("description", ""))
    file_seed = data.get("seed", 0)
    if isinstance(file_seed, bool) or not isinstance(file_seed, int):
        raise ConfigError(f"{where}.seed", f"expected a whole number, got {file_seed!r}", "write seed: 0")
    use_seed = int(file_seed if seed is None else seed)
    if use_seed < 0:
        raise ConfigError("seed", f"must be >= 0, got {use_seed}", "use a non-negative integer seed")

    # --- parameters: file block, then target, then overrides, then n_agents ---
    raw_params = data.get("params") or {}
    if not isinstance(raw_params, Mapping):
        raise ConfigError(f"{where}.params", "expected a mapping of parameter names to values",
                          "write one 'name: value' per line under params:")
    merged: dict[str, Any] = dict(raw_params)
    target = _point(data["target"], f"{where}.target")
    if "target" in merged and tuple(float(v) for v in merged["target"]) != tuple(target):
        raise ConfigError(f"{where}.params.target", "conflicts with the top-level target",
                          "give the target once, at the top level")
    merged["target"] = list(target)
    if overrides:
        merged.update(overrides)
    if n_agents is not None:
        merged["n_agents"] = n_agents
    elif not isinstance(data["starts"], Mapping) and "n_agents" not in merged:
        merged["n_agents"] = len(data["starts"]) if isinstance(data["starts"], list) else merged.get("n_agents", 10)
    params = Params.from_dict(merged, where=f"{where}: params")
    n = params.n_agents

    bounds = _polygon_or_box(data["bounds"], f"{where}.bounds")
    bounds_geom = _simple_polygon(bounds, f"{where}.bounds")
    obstacles = _obstacles(data.get("obstacles") or [], f"{where}.obstacles")
    if "corridors" in data and data["corridors"] is not None:
        obstacles += _corridor_walls(data["corridors"], bounds_geom, f"{where}.corridors")
    obstacle_geoms = [_simple_polygon(p, f"{where}.obstacles[{k}]") for k, p in enumerate(obstacles)]
    footprint = _footprint(data["footprint"], f"{where}.footprint")

    rng = np.random.default_rng(use_seed)
    starts = _starts(data["starts"], n, params, rng, f"{where}.starts")
    scen = Scenario(name=name, description=description, bounds=bounds, obstacles=obstacles, starts=starts,
                    target=np.asarray(params.target, dtype=np.float64), footprint_local=footprint, params=params,
                    seed=use_seed)
    validate_scenario(scen, where=where, bounds_geom=bounds_geom, obstacle_geoms=obstacle_geoms,
                      check_path=check_path)
    return scen


# ----------------------------------------------------------------------------------------- parsing
def _number(value: Any, field: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        hint = " (units are implied: metres, no suffix)" if isinstance(value, str) else ""
        raise ConfigError(field, f"expected a number, got {value!r}{hint}", "write a plain number in metres")
    if positive and value <= 0:
        raise ConfigError(field, f"must be > 0, got {value}", "use a positive size in metres")
    return float(value)


def _point(value: Any, field: str) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(field, f"expected [x, y] in metres, got {value!r}", "write a point as [x, y]")
    return np.array([_number(v, f"{field}[{i}]") for i, v in enumerate(value)])


def _vertex_list(value: Any, field: str) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) < 3:
        raise ConfigError(field, f"expected a list of at least 3 [x, y] vertices, got {value!r}"[:200],
                          "write a polygon as [[x0, y0], [x1, y1], [x2, y2], ...] in metres")
    arr = np.array([_point(v, f"{field}[{i}]") for i, v in enumerate(value)])
    if np.array_equal(arr[0], arr[-1]):
        arr = arr[:-1]
    return arr


def _box(value: Mapping[str, Any], field: str) -> np.ndarray:
    lo = _point(value.get("min"), f"{field}.min")
    hi = _point(value.get("max"), f"{field}.max")
    if not np.all(hi > lo):
        raise ConfigError(field, f"max {hi.tolist()} must exceed min {lo.tolist()} in x and y", "swap or fix the corners")
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def _polygon_or_box(value: Any, field: str) -> np.ndarray:
    if isinstance(value, Mapping):
        if set(value) != {"min", "max"}:
            raise ConfigError(field, f"a box needs exactly 'min' and 'max', got {sorted(value)}",
                              "write {min: [x, y], max: [x, y]} or a vertex list")
        return _box(value, field)
    return _vertex_list(value, field)


def _rectangle(value: Any, field: str, centred: bool) -> np.ndarray:
    if not isinstance(value, Mapping):
        raise ConfigError(field, f"expected {{width, height{'' if centred else ', center'}}}, got {value!r}",
                          "write rectangle: {width: w, height: h}")
    allowed = {"width", "height"} | (set() if centred else {"center"})
    extra = set(value) - allowed
    if extra:
        raise ConfigError(f"{field}.{sorted(extra)[0]}", "unknown key", f"use only: {', '.join(sorted(allowed))}")
    w = _number(value.get("width"), f"{field}.width", positive=True)
    h = _number(value.get("height"), f"{field}.height", positive=True)
    c = np.zeros(2) if centred else _point(value.get("center"), f"{field}.center")
    result: np.ndarray = c + np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
    return result


def _simple_polygon(vertices: np.ndarray, field: str) -> shapely.Polygon:
    geom = shapely.Polygon(vertices)
    if not geom.is_valid or geom.area <= 0:
        reason = shapely.is_valid_reason(geom)
        raise ConfigError(field, f"not a simple polygon ({reason})",
                          "list the vertices in order around the outline, without self-crossings or repeats")
    return geom


def _obstacles(value: Any, field: str) -> list[np.ndarray]:
    if not isinstance(value, list):
        raise ConfigError(field, f"expected a list of polygons, got {type(value).__name__}",
                          "write obstacles: [ [[x, y], ...], {rectangle: {center: [x, y], width: w, height: h}} ]")
    out = []
    for k, item in enumerate(value):
        f = f"{field}[{k}]"
        if isinstance(item, Mapping):
            if set(item) == {"rectangle"}:
                out.append(_rectangle(item["rectangle"], f"{f}.rectangle", centred=False))
            elif set(item) == {"polygon"}:
                out.append(_vertex_list(item["polygon"], f"{f}.polygon"))
            else:
                raise ConfigError(f, f"unknown obstacle kind {sorted(item)}", "use a vertex list, {polygon: ...} or {rectangle: ...}")
        else:
            out.append(_vertex_list(item, f))
    return out


def _corridor_walls(value: Any, bounds_geom: shapely.Polygon, field: str) -> list[np.ndarray]:
    """Obstacles = bounds minus the union of the corridors (poly-lines buffered by width / 2)."""
    if not isinstance(value, Mapping) or "width" not in value or "paths" not in value:
        raise ConfigError(field, "expected {width: w, paths: [[[x, y], ...], ...]}", "give the corridor width and centre lines")
    width = _number(value["width"], f"{field}.width", positive=True)
    paths = value["paths"]
    if not isinstance(paths, list) or not paths:
        raise ConfigError(f"{field}.paths", "expected a non-empty list of poly-lines", "write paths: [[[x0, y0], [x1, y1], ...]]")
    lines = []
    for k, path in enumerate(paths):
        if not isinstance(path, list) or len(path) < 2:
            raise ConfigError(f"{field}.paths[{k}]", "a corridor centre line needs at least 2 points", "write [[x0, y0], [x1, y1], ...]")
        lines.append(shapely.LineString([_point(p, f"{field}.paths[{k}][{i}]") for i, p in enumerate(path)]))
    free = shapely.union_all([shapely.buffer(ln, width / 2, cap_style="square", join_style="mitre") for ln in lines])
    walls = shapely.difference(bounds_geom, free)
    polys = [walls] if isinstance(walls, shapely.Polygon) else list(getattr(walls, "geoms", []))
    out = []
    for poly in polys:
        if not isinstance(poly, shapely.Polygon) or poly.area < 1e-9:
            continue
        if len(poly.interiors):
            raise ConfigError(field, "the corridors enclose a wall island with a hole (a loop)",
                              "break the loop or add the island as an explicit obstacle")
        out.append(np.asarray(poly.exterior.coords)[:-1].copy())
    return out


def _footprint(value: Any, field: str) -> np.ndarray:
    if isinstance(value, list):
        return _vertex_list(value, field)
    if not isinstance(value, Mapping) or len(value) != 1:
        raise ConfigError(field, f"expected one of rectangle, hexagon, polygon, got {value!r}"[:200],
                          "write footprint: {rectangle: {width: w, height: h}} (or hexagon: {radius: r}, polygon: [...])")
    kind, spec = next(iter(value.items()))
    if kind == "rectangle":
        poly = _rectangle(spec, f"{field}.rectangle", centred=True)
    elif kind == "hexagon":
        if not isinstance(spec, Mapping) or set(spec) != {"radius"}:
            raise ConfigError(f"{field}.hexagon", "expected {radius: r}", "write hexagon: {radius: 6.0} (circumradius, m)")
        r = _number(spec["radius"], f"{field}.hexagon.radius", positive=True)
        ang = np.arange(6) * np.pi / 3.0
        poly = r * np.column_stack([np.cos(ang), np.sin(ang)])
    elif kind == "polygon":
        poly = _vertex_list(spec, f"{field}.polygon")
    else:
        raise ConfigError(f"{field}.{kind}", "unknown footprint kind", "use rectangle, hexagon or polygon")
    _simple_polygon(poly, field)
    return poly


def _starts(value: Any, n: int, params: Params, rng: np.random.Generator, field: str) -> np.ndarray:
    if isinstance(value, list):
        pts = np.array([_point(p, f"{field}[{i}]") for i, p in enumerate(value)]) if value else np.zeros((0, 2))
        if pts.shape[0] < n:
            raise ConfigError(field, f"lists {pts.shape[0]} start positions but N = {n} agents were asked for",
                              f"list at least {n} starts, ask for fewer agents, or use a start region")
        return pts[:n].copy()
    if not isinstance(value, Mapping) or "region" not in value:
        raise ConfigError(field, "expected a list of [x, y] or {region: {min, max}, min_spacing: s}",
                          "write starts: {region: {min: [-5, -5], max: [5, 5]}, min_spacing: 0.5}")
    extra = set(value) - {"region", "min_spacing"}
    if extra:
        raise ConfigError(f"{field}.{sorted(extra)[0]}", "unknown key", "use only: region, min_spacing")
    box = _box(value["region"], f"{field}.region") if isinstance(value["region"], Mapping) else None
    if box is None:
        raise ConfigError(f"{field}.region", "expected {min: [x, y], max: [x, y]}", "give the start rectangle's corners")
    spacing = _number(value.get("min_spacing", 0.5), f"{field}.min_spacing", positive=True)
    return sample_region(box[0], box[2], n, spacing, rng, field)


def sample_region(lo: np.ndarray, hi: np.ndarray, n: int, spacing: float, rng: np.random.Generator,
                  field: str = "starts") -> np.ndarray:
    """n seeded points in the box [lo, hi], pairwise at least ``spacing`` apart (jittered grid).

    The box is cut into square cells of side ``2 * spacing``; n distinct cells are drawn and each
    point is jittered inside the central half of its cell, so any two points are >= spacing apart.
    """
    cell = 2.0 * spacing
    nx = int(math.floor((hi[0] - lo[0]) / cell))
    ny = int(math.floor((hi[1] - lo[1]) / cell))
    if nx * ny < n:
        side = math.sqrt(n) * cell
        raise ConfigError(f"{field}.region", f"too small for {n} agents {spacing} m apart ({nx * ny} slots)",
                          f"enlarge the region to at least {side:.1f} m x {side:.1f} m or lower min_spacing")
    cells = rng.choice(nx * ny, size=n, replace=False)
    cx, cy = cells % nx, cells // nx
    jitter = rng.uniform(0.25, 0.75, size=(n, 2)) * cell
    pts = np.column_stack([lo[0] + cx * cell, lo[1] + cy * cell]) + jitter
    return pts


# -------------------------------------------------------------------------------------- validation
def footprint_goal_capacity(footprint_local: np.ndarray, params: Params) -> tuple[int, tuple[int, int, int, int]]:
    """Goals available per chosen segment and Delta_1..4 (Eq. 10) for the object centred at O_c.

    Counts are independent of O_c (the packing translates with the circle). Segments are quadrants
    counted counter-clockwise from +x; the capacity is min(Delta_a, Delta_b) of the best pair the
    ``segment_pair`` rule may choose.
    """
    from swarm_core.assignment import choose_segment_pair, segment_index
    from swarm_core.vocabulary import segment_counts_of
    from swarm_core.packing import local_triangle_centroids

    cen = local_triangle_centroids(params.r_c, params.n)
    inside = shapely.contains_xy(shapely.Polygon(footprint_local), cen[:, 0], cen[:, 1])
    seg = segment_index(cen[inside], np.zeros(2))
    counts = segment_counts_of(np.count_nonzero(seg == s) for s in range(1, 5))
    a, b = choose_segment_pair(counts, params.segment_pair)
    cap = min(counts[a - 1], counts[b - 1])
    return cap, counts


def validate_scenario(s: Scenario, where: str = "scenario", bounds_geom: shapely.Polygon | None = None,
                      obstacle_geoms: list[shapely.Polygon] | None = None, check_path: bool = True) -> None:
    """Raise ConfigError when the scenario breaks an assumption of the paper (see module doc)."""
    p = s.params
    bounds_geom = bounds_geom if bounds_geom is not None else _simple_polygon(s.bounds, f"{where}.bounds")
    obstacle_geoms = obstacle_geoms if obstacle_geoms is not None else [
        _simple_polygon(o, f"{where}.obstacles[{k}]") for k, o in enumerate(s.obstacles)]
    # Assumption 1: the object fits in the virtual circle (it sits centred at O_c, no rotation).
    reach = float(np.max(np.hypot(s.footprint_local[:, 0], s.footprint_local[:, 1])))
    if reach > p.r_c + 1e-9:
        raise ConfigError(f"{where}.footprint",
                          f"Assumption 1 violated: the object reaches {reach:.2f} m from its centre, beyond r_c = {p.r_c} m "
                          f"(largest dimension must fit in 2 r_c = {2 * p.r_c} m)",
                          f"shrink the object or raise params.r_c to >= {reach:.2f}")
    from swarm_core.object_model import MIN_SUPPORTERS

    if p.n_agents < MIN_SUPPORTERS:
        raise ConfigError("n_agents", f"N = {p.n_agents} agents cannot hold the object (at least {MIN_SUPPORTERS} "
                          "must support it)", f"use {MIN_SUPPORTERS} or more agents")
    cap, counts = footprint_goal_capacity(s.footprint_local, p)
    need = (p.n_agents + 1) // 2
    if need > cap:
        raise ConfigError("n_agents",
                          f"N = {p.n_agents} needs {need} goals per chosen segment but the footprint holds only {cap} "
                          f"(Delta = {list(counts)}, rule {p.segment_pair})",
                          f"use at most {2 * cap} agents, a larger object or a larger n")
    walls = shapely.union_all(obstacle_geoms) if obstacle_geoms else shapely.Polygon()
    shapely.prepare(bounds_geom)
    # starts: inside the bounds, clear of obstacles by the agent radius, apart from each other
    sx, sy = s.starts[:, 0], s.starts[:, 1]
    outside = ~shapely.contains_xy(bounds_geom, sx, sy)
    if np.any(outside):
        k = int(np.flatnonzero(outside)[0])
        raise ConfigError(f"{where}.starts[{k}]", f"start {s.starts[k].tolist()} is outside the bounds",
                          "move the start (or start region) inside the bounds")
    if not walls.is_empty:
        shapely.prepare(walls)
        clear = shapely.distance(walls, shapely.points(s.starts))
        bad = clear <= p.agent_radius
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise ConfigError(f"{where}.starts[{k}]", f"start {s.starts[k].tolist()} is inside or touching an obstacle",
                              "move the start (or start region) into free space")
    if s.starts.shape[0] > 1:
        d1 = _nearest_distances(s.starts)
        k = int(np.argmin(d1))
        if d1[k] <= 2 * p.agent_radius:
            raise ConfigError(f"{where}.starts[{k}]",
                              f"agents start {d1[k]:.3f} m apart, overlapping (agent radius {p.agent_radius} m)",
                              f"space the starts more than {2 * p.agent_radius} m apart")
    t = s.target
    if not shapely.contains_xy(bounds_geom, t[0], t[1]):
        raise ConfigError(f"{where}.target", f"target {t.tolist()} is outside the bounds", "move the target inside the bounds")
    if not walls.is_empty and shapely.intersects_xy(walls, t[0], t[1]):
        raise ConfigError(f"{where}.target", f"target {t.tolist()} is inside an obstacle", "move the target into free space")
    if check_path:
        check_path_exists(s, bounds_geom, walls, where)


def _nearest_distances(points: np.ndarray) -> np.ndarray:
    """Distance (m) from each point to its nearest other point.

    Dense numpy up to 500 points, so loading a scenario (every node does) needs no scipy (it would
    add about 35 MB to each agent process); a k-d tree above.
    """
    n = points.shape[0]
    if n <= 500:
        diff = points[:, None, :] - points[None, :, :]
        d = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
        np.fill_diagonal(d, np.inf)
        result: np.ndarray = d.min(axis=1)
        return result
    from scipy.spatial import cKDTree

    return np.asarray(cKDTree(points).query(points, k=2)[0])[:, 1]


def check_path_exists(s: Scenario, bounds_geom: shapely.Polygon, walls: BaseGeometry, where: str = "scenario") -> None:
    """Assumption 2: a circle of radius r_c + circle_margin can travel from the start area to T.

    Coarse occupancy grid (``PATH_GRID_RES``), Euclidean distance transform of the free space, and
    connected components of the cells whose clearance exceeds the radius (plus a cell). The start
    cell is the feasible cell nearest the starts' centroid (where the Phase 1 circle will be fitted);
    it must lie within r_c of that centroid, the Phase 1 fitter's search radius.
    """
    p = s.params
    radius = p.r_c + p.circle_margin
    res = PATH_GRID_RES
    xmin, ymin, xmax, ymax = bounds_geom.bounds
    xs = np.arange(xmin + res / 2, xmax, res)
    ys = np.arange(ymin + res / 2, ymax, res)
    gx, gy = np.meshgrid(xs, ys)
    free = shapely.contains_xy(bounds_geom, gx, gy)
    if not walls.is_empty:
        free &= ~shapely.intersects_xy(walls, gx, gy)
    from scipy import ndimage  # lazy: keeps scipy out of agent processes (RSS)

    clearance = ndimage.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1] * res  # outside the grid is wall
    ok = clearance > radius + res
    field = f"{where}: path"
    ti = int(round((s.target[1] - ys[0]) / res)), int(round((s.target[0] - xs[0]) / res))
    ti = (min(max(ti[0], 0), len(ys) - 1), min(max(ti[1], 0), len(xs) - 1))
    if not ok[ti]:
        raise ConfigError(f"{where}.target",
                          f"Assumption 2 violated at the target: no circle of radius r_c + margin = {radius:.2f} m fits around "
                          f"{s.target.tolist()} (clearance {clearance[ti]:.2f} m)",
                          "move the target away from walls or lower r_c")
    labels, _ = ndimage.label(ok)
    cells = np.argwhere(ok)
    c = s.starts.mean(axis=0)
    d2 = (xs[cells[:, 1]] - c[0]) ** 2 + (ys[cells[:, 0]] - c[1]) ** 2
    start_cell = tuple(cells[int(np.argmin(d2))])
    if math.sqrt(float(d2.min())) > p.r_c:
        raise ConfigError(f"{where}.starts",
                          f"no room for the Phase 1 circle (radius r_c + margin = {radius:.2f} m) within r_c of the "
                          f"starts' centroid {np.round(c, 2).tolist()}",
                          "move the start area into open space or lower r_c")
    if labels[start_cell] != labels[ti]:
        raise ConfigError(field,
                          f"Assumption 2 violated: no corridor lets a circle of radius r_c + margin = {radius:.2f} m travel "
                          f"from the start area near {np.round(c, 2).tolist()} to the target {s.target.tolist()}",
                          "widen the corridors (to > 2 (r_c + circle_margin)), remove a blocking obstacle or lower r_c")


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """Plain JSON/YAML-able dict of a scenario (for ROS parameters and summary.json)."""
    return {
        "name": s.name,
        "description": s.description,
        "seed": int(s.seed),
        "bounds": s.bounds.tolist(),
        "obstacles": [o.tolist() for o in s.obstacles],
        "starts": s.starts.tolist(),
        "target": s.target.tolist(),
        "footprint": s.footprint_local.tolist(),
        "params": s.params.to_dict(),
    }


def scenario_from_plain(d: Mapping[str, Any]) -> Scenario:
    """Inverse of :func:`scenario_to_dict` (explicit starts, already-expanded obstacles)."""
    data = {
        "name": d["name"], "description": d.get("description", ""), "seed": int(d.get("seed", 0)),
        "bounds": d["bounds"], "obstacles": d.get("obstacles", []), "starts": d["starts"],
        "target": d["target"], "footprint": {"polygon": d["footprint"]},
        "params": {k: v for k, v in d["params"].items() if k != "target"},
    }
    return scenario_from_dict(data, where=str(d["name"]), check_path=False)
