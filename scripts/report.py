#!/usr/bin/env python3
"""Figures and a report.md from a recorded run: the paper's Figs. 3-5, 7, 8, 9 for this run.

    scripts/report.py RUN_DIR_OR_BAG [--out DIR] [--no-svg]

``RUN_DIR_OR_BAG`` is a run directory (holding ``bag/`` and maybe ``summary.json``), a rosbag2 bag
directory, or its ``.mcap`` file. Only the bag is read (not simulator internals); messages are
decoded from the schemas embedded in the bag, so no ROS build is needed. Writes into ``--out``
(default ``<run dir>/report``):

* ``phase1_packing.png/.svg``: the virtual circle, the square, the packed triangles, the four
  segments (the two chosen ones shaded, with their Delta counts), the object footprint, the goals
  (paper Figs. 3-4);
* ``phase1_trajectories``: starting positions, the circle, the goals and every agent's path to its
  goal (Fig. 5);
* ``phase2_map``: the world, every agent's trajectory, the successive circles, the master agent and
  the object's outline at intervals (Fig. 7);
* ``distance``: distance travelled by each agent against time (Fig. 8);
* ``formation_error``: goal-tracking error E and shape error E_s against time (Fig. 9, NOTES.md);
* ``fragility``: speed spread across agents and object strain against time, tolerances drawn;
* ``report.md`` embedding them, with the outcome (and why a failed mission failed) and a table of
  the run's summary figures (from ``summary.json`` beside the bag, and as computed from the bag).

Exit status: 0 on success, 2 when the bag is missing, empty, truncated or unreadable (a one-line
error, no traceback). The plotting functions return :class:`Figure` objects holding the series they
drew, so tests check contents, not just files.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import re
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT / "src" / "swarm_core") not in sys.path:
    sys.path.insert(0, str(_ROOT / "src" / "swarm_core"))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.patches import Circle, Polygon as MplPolygon, Wedge  # noqa: E402

from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.packing import triangle_vertices  # noqa: E402
from swarm_core.results.bagio import BagError  # noqa: E402
from swarm_core.results.report_data import LOADING, TRANSPORTING, RunData, load_run, resolve_bag_path  # noqa: E402
from swarm_core.vocabulary import PHASE_NAMES  # noqa: E402
from swarm_core.results.run_summary import summary_from_run  # noqa: E402

PHASE_COLORS = {"planning": "#dddddd", "forming": "#dbe9f6", "loading": "#fde9c9", "transporting": "#e2f2df",
                "arrived": "#c7e9c0", "failed": "#fcbba1"}
OUTLINE_SNAPSHOTS = 8
LOG_FLOOR = 1e-9  # smallest value drawn on the fragility figure's log axes
MAX_SVG_TRIANGLES = 20000


@dataclasses.dataclass
class Figure:
    """One report figure: the matplotlib figure, what it plots (``series``) and its caption."""

    name: str
    figure: Any
    caption: str
    series: dict[str, Any]
    svg: bool = True
    files: list[Path] = dataclasses.field(default_factory=list)


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def _xy(point: Any) -> tuple[float, float]:
    """An ``(x, y)`` point (array or sequence) as two floats, the form matplotlib's patches declare."""
    return float(point[0]), float(point[1])


def _agent_colors(n: int) -> list:
    cmap = plt.get_cmap("tab10" if n <= 10 else "turbo")
    return [cmap(i % 10) if n <= 10 else cmap(i / max(n - 1, 1)) for i in range(n)]


def _shade_phases(ax: Any, run: RunData, label: bool = True) -> None:
    """Background bands per mission phase (labelled once in the legend)."""
    seen: set[str] = set()
    for name, t0, t1 in run.phase_intervals():
        if t1 <= t0:
            continue
        ax.axvspan(t0, t1, color=PHASE_COLORS.get(name, "#eeeeee"), alpha=0.6, lw=0,
                   label=(f"phase: {name}" if label and name not in seen else None), zorder=0)
        seen.add(name)
    for ev in run.events:  # faults and reactions (issue 11): a vertical line each, labelled once per kind
        style = EVENT_STYLES.get(str(ev.get("kind")))
        if style is None:
            continue
        kind = str(ev["kind"])
        ax.axvline(float(ev["t_s"]), color=style[0], ls=style[1], lw=1.0, zorder=1,
                   label=(f"event: {kind.replace('_', ' ')}" if label and kind not in seen else None))
        seen.add(kind)


#: Line colour and style per event kind on the time plots (the rest stay in the events table).
EVENT_STYLES = {"fault": ("#d62728", "--"), "new_master": ("#1f77b4", "-"), "agent_lost": ("#ff7f0e", "-."),
                "stepped_down": ("#9467bd", ":"), "replan": ("#2ca02c", "-."), "safe_stop": ("#000000", "-"),
                "central_lost": ("#000000", "--")}


def events_table(run: RunData) -> str:
    """Markdown table of the run's ``/swarm/events`` (faults and the swarm's reactions), in order."""
    lines = ["| t (s) | step | event | detail |", "|---|---|---|---|"]
    for ev in run.events:
        lines.append(f"| {float(ev.get('t_s', 0.0)):.2f} | {ev.get('step', '')} | {ev.get('kind', '')} | "
                     f"{str(ev.get('detail', '')).replace('|', '/')} |")
    return "\n".join(lines)


def _phase1_end(run: RunData) -> float:
    """End of Phase 1 (start of transport), else the end of the recording."""
    t = run.phase_start(TRANSPORTING)
    return t if t is not None else run.end_time


def _load_footprint(run: RunData) -> np.ndarray | None:
    """The object's outline at loading (first loaded ObjectState), else the first one recorded."""
    usable = [k for k, f in enumerate(run.footprints) if len(f) >= 3]
    if not usable:
        return None
    loaded = [k for k in usable if k < len(run.loaded) and run.loaded[k]]
    return run.footprints[loaded[0] if loaded else usable[0]]


def _equal_map(ax: Any, xlim: tuple[float, float] | None = None, ylim: tuple[float, float] | None = None) -> None:
    ax.set_aspect("equal", adjustable="datalim" if xlim is None else "box")
    if xlim is not None:
        ax.set_xlim(*xlim)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.set_xlabel("x (m, frame world)")
    ax.set_ylabel("y (m, frame world)")
    ax.grid(True, lw=0.3, alpha=0.5)


def _legend_outside(ax: Any, **kw: Any) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=8, **kw)


def _box_around(points: np.ndarray, pad: float) -> tuple[tuple[float, float], tuple[float, float]]:
    lo = np.nanmin(points, axis=0) - pad
    hi = np.nanmax(points, axis=0) + pad
    span = float(max(hi - lo))
    mid = 0.5 * (lo + hi)
    return (mid[0] - span / 2, mid[0] + span / 2), (mid[1] - span / 2, mid[1] + span / 2)


def _finish_map(fig: Any, ax: Any, points: np.ndarray, pad: float, title: str) -> None:
    """A map panel's last touches: equal axes around ``points`` (m) plus ``pad``, title, legend, layout."""
    xlim, ylim = _box_around(points, pad)
    _equal_map(ax, xlim, ylim)
    ax.set_title(title, fontsize=11)
    _legend_outside(ax)
    fig.tight_layout()


def _no_data(name: str, title: str, why: str) -> Figure:
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.axis("off")
    ax.text(0.5, 0.5, why, ha="center", va="center", wrap=True)
    ax.set_title(title)
    return Figure(name, fig, f"{title}: not available ({why}).", {"missing": why})


# --------------------------------------------------------------------------------------------
# the figures
# --------------------------------------------------------------------------------------------


def _draw_packing(ax: Any, plan: Any, tris: np.ndarray, foot: np.ndarray | None, labels: bool) -> None:
    """Circle, segments, triangles, square, footprint and goals of ``plan`` on ``ax``."""
    c, r = plan.center, plan.radius
    for s in range(1, 5):
        chosen = s in plan.chosen_segments
        ax.add_patch(Wedge(c, r, 90 * (s - 1), 90 * s, facecolor="#ffd92f" if chosen else "none",
                           alpha=0.35 if chosen else 1.0, edgecolor="none", zorder=0,
                           label="chosen segments" if labels and chosen and s == min(plan.chosen_segments) else None))
    ax.add_collection(PolyCollection(list(tris), facecolors="none", edgecolors="m", linewidths=0.25, alpha=0.7,
                                     label=f"{len(tris)} packed triangles (n = {plan.n})" if labels else None,
                                     zorder=1))
    h = r / math.sqrt(2.0)
    square = np.array([[-h, -h], [h, -h], [h, h], [-h, h]]) + c
    ax.add_patch(MplPolygon(square, closed=True, fill=False, edgecolor="k", lw=1.0,
                            label="fitted square (Eq. 7)" if labels else None, zorder=2))
    ax.plot([c[0] - r, c[0] + r], [c[1], c[1]], "k--", lw=0.8, zorder=2)
    ax.plot([c[0], c[0]], [c[1] - r, c[1] + r], "k--", lw=0.8, zorder=2, label="segment borders" if labels else None)
    ax.add_patch(Circle(c, r, fill=False, edgecolor="b", lw=1.5, ls=":",
                        label=f"virtual circle r_c = {r:g} m" if labels else None, zorder=2))
    if foot is not None:
        ax.add_patch(MplPolygon(foot, closed=True, fill=False, edgecolor="#e7298a", lw=2.0,
                                label="object footprint" if labels else None, zorder=3))
    goals = plan.goals
    ax.plot(goals[:, 0], goals[:, 1], "x", color="g", ms=9, mew=2, label=f"goals ({len(goals)})" if labels else None,
            zorder=4)
    ax.plot(*c, "b+", ms=10, label="circle centre O_c" if labels else None, zorder=4)


def plot_phase1_packing(run: RunData) -> Figure:
    """Paper Figs. 3-4: circle, square, 2n^2 triangles, segments S1..S4 (chosen shaded), goals.

    The left panel shows the whole circle; one close-up per chosen segment shows its goals with the
    agent ids, since the goals sit a centroid spacing apart and would overlap at full scale.
    """
    title = f"Phase 1 packing and segments - {run.title()}"
    plan = run.plan
    if plan is None:
        return _no_data("phase1_packing", title, "no /swarm/goals message: the central node never planned")
    c, r = plan.center, plan.radius
    tris = triangle_vertices(c, r, plan.n)  # (2n^2, 3, 2), recomputed from the plan (Eqs. 7-9)
    foot = _load_footprint(run)
    fig = plt.figure(figsize=(13.5, 8))
    grid = fig.add_gridspec(2, 2, width_ratios=[2.1, 1.0], hspace=0.3, wspace=0.25)
    ax = fig.add_subplot(grid[:, 0])
    _draw_packing(ax, plan, tris, foot, labels=True)
    counts = plan.segment_counts
    for s in range(1, 5):
        chosen = s in plan.chosen_segments
        ang = math.radians(90 * (s - 1) + 45)
        ax.text(c[0] + 0.8 * r * math.cos(ang), c[1] + 0.8 * r * math.sin(ang),
                f"S{s}\n$\\Delta_{s}$ = {counts[s - 1] if len(counts) >= s else '?'}",
                ha="center", va="center", fontsize=10, fontweight="bold" if chosen else "normal",
                bbox=dict(boxstyle="round", fc="white", alpha=0.8, lw=0.5), zorder=5)
    _equal_map(ax, (c[0] - 1.1 * r, c[0] + 1.1 * r), (c[1] - 1.1 * r, c[1] + 1.1 * r))
    ax.set_title(title, fontsize=11)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, fontsize=8)
    goals = plan.goals
    zooms = []
    for k, seg in enumerate(plan.chosen_segments[:2]):
        zax = fig.add_subplot(grid[k, 1])
        _draw_packing(zax, plan, tris, foot, labels=False)
        sel = np.flatnonzero(plan.goal_segments == seg) if plan.goal_segments.size == len(goals) else np.arange(0)
        pts = goals[sel] if sel.size else goals
        pad = max(3.0 * plan.centroid_spacing, 0.3)
        xlim, ylim = _box_around(pts[np.all(np.isfinite(pts), axis=1)], pad)
        for i in sel:
            zax.annotate(f"{i}", goals[i], textcoords="offset points", xytext=(5, 3), fontsize=8, color="darkgreen",
                         fontweight="bold")
        _equal_map(zax, xlim, ylim)
        zax.set_title(f"close-up: goals in S{seg} (agent ids)", fontsize=9)
        zooms.append((int(seg), sel.copy()))
    caption = (f"The first virtual circle (centre ({c[0]:.2f}, {c[1]:.2f}) m, r_c = {r:g} m), its inscribed square "
               f"packed with {len(tris)} right isosceles triangles (n = {plan.n}, closest goal spacing "
               f"{plan.centroid_spacing:.3f} m), the four segments with their counts Delta = {list(counts)} of "
               f"centroids under the object, the chosen pair S{plan.chosen_segments[0]}/S{plan.chosen_segments[-1]} "
               f"shaded, and the {len(goals)} goals (green crosses); the close-ups on the right label each goal with "
               "its agent id. Paper Figs. 3-4.")
    h = r / math.sqrt(2.0)
    square = np.array([[-h, -h], [h, -h], [h, h], [-h, h]]) + c
    return Figure("phase1_packing", fig, caption,
                  {"circle": (c.copy(), r), "square": square, "triangles": tris, "chosen_segments": plan.chosen_segments,
                   "segment_counts": counts, "goals": goals.copy(), "footprint": foot, "zooms": zooms},
                  svg=len(tris) <= MAX_SVG_TRIANGLES)


def plot_phase1_trajectories(run: RunData) -> Figure:
    """Paper Fig. 5: starts, the circle, the goals and each agent's path to its goal."""
    title = f"Phase 1 trajectories - {run.title()}"
    n = run.n_agents
    t_end = _phase1_end(run)
    mask = run.segment_of_time(None, t_end)
    traj = run.positions[mask]
    fig, ax = plt.subplots(figsize=(9, 7.5))
    colors = _agent_colors(n)
    series_traj = []
    for i in range(n):
        ax.plot(traj[:, i, 0], traj[:, i, 1], "-", color=colors[i], lw=1.2,
                label="agent trajectories" if i == 0 else None)
        series_traj.append(traj[:, i, :].copy())
    starts = run.positions[0]
    ax.plot(starts[:, 0], starts[:, 1], "*", color="b", ms=11, label="starting positions", zorder=4)
    pts = [starts, traj[-1]]
    plan = run.plan
    circle = None
    if plan is not None:
        circle = (plan.center.copy(), plan.radius)
        ax.add_patch(Circle(_xy(plan.center), plan.radius, fill=False, edgecolor="b", lw=1.5, ls=":",
                            label=f"virtual circle r_c = {plan.radius:g} m"))
        ax.plot(plan.goals[:, 0], plan.goals[:, 1], "x", color="g", ms=8, mew=2, label="goals", zorder=5)
        pts.append(plan.center + plan.radius * np.array([[-1, -1], [1, 1]]))
    ax.plot(traj[-1, :, 0], traj[-1, :, 1], "o", mfc="none", color="k", ms=6,
            label=f"positions at t = {t_end:.1f} s (end of Phase 1)", zorder=5)
    foot = _load_footprint(run)
    if foot is not None and run.loaded.any():
        ax.add_patch(MplPolygon(foot, closed=True, fill=False, edgecolor="#e7298a", lw=1.5, label="object as loaded"))
    _finish_map(fig, ax, np.vstack(pts), 1.0, title)
    caption = (f"Every agent's path (one line per agent, {n} agents) from its starting position (blue star) to its "
               f"Phase 1 goal (green cross) inside the virtual circle, from t = 0 to t = {t_end:.1f} s "
               "(end of forming and loading). Paper Fig. 5.")
    return Figure("phase1_trajectories", fig, caption,
                  {"trajectories": series_traj, "starts": starts.copy(), "goals": None if plan is None else plan.goals,
                   "circle": circle, "t_end": t_end})


def plot_phase2_map(run: RunData) -> Figure:
    """Paper Fig. 7: world, trajectories, successive circles, master highlighted, object outlines."""
    title = f"Phase 2 transport - {run.title()}"
    n = run.n_agents
    fig, ax = plt.subplots(figsize=(10, 8.5))
    if run.bounds is not None and len(run.bounds):
        ax.add_patch(MplPolygon(run.bounds, closed=True, fill=False, edgecolor="k", lw=1.5, label="world bounds"))
    for k, poly in enumerate(run.obstacles):
        ax.add_patch(MplPolygon(poly, closed=True, facecolor="0.55", edgecolor="0.3", lw=0.8,
                                label="obstacles" if k == 0 else None))
    circles = [(r.center.copy(), r.radius, r.seq, r.mode) for r in run.regions]
    for k, (c, rad, _seq, _mode) in enumerate(circles):
        ax.add_patch(Circle(_xy(c), rad, fill=False, edgecolor="tab:blue", lw=0.6, alpha=0.35,
                            label=f"virtual circles ({len(circles)}, one per planning step)" if k == 0 else None))
    if circles:
        centers = np.array([c for c, *_ in circles])
        ax.plot(centers[:, 0], centers[:, 1], ".", color="tab:blue", ms=3, label="circle centres")
    t_tr = run.phase_start(TRANSPORTING)
    colors = _agent_colors(n)
    trajs = []
    for i in range(n):
        ax.plot(run.positions[:, i, 0], run.positions[:, i, 1], "-", color=colors[i], lw=0.9,
                label="agent trajectories" if i == 0 else None)
        trajs.append(run.positions[:, i, :].copy())
    master = run.master_id
    if 0 <= master < n:
        m_mask = run.segment_of_time(t_tr, None) if t_tr is not None else np.ones(run.pose_t.shape, bool)
        mp = run.positions[m_mask, master]
        ax.plot(mp[:, 0], mp[:, 1], "-", color="cyan", lw=2.5, alpha=0.9, label=f"master agent robot_{master}")
        every = max(len(mp) // 12, 1)
        ax.plot(mp[::every, 0], mp[::every, 1], "*", color="c", mec="k", mew=0.4, ms=11)
    outlines = []
    load_idx = np.flatnonzero(run.loaded)
    if load_idx.size:
        picks = np.unique(np.linspace(load_idx[0], load_idx[-1], OUTLINE_SNAPSHOTS).round().astype(int))
        last_label: np.ndarray | None = None
        for j, k in enumerate(picks):
            foot = run.footprints[k]
            if len(foot) < 3:
                continue
            broken = bool(run.broken[k])
            ax.add_patch(MplPolygon(foot, closed=True, fill=False, edgecolor="red" if broken else "m", lw=1.6,
                                    label=("object outline at intervals" if j == 0 else None), zorder=4))
            corner = foot[np.argmin(foot[:, 0] - foot[:, 1])]  # upper-left vertex: keeps the label off the path
            size = float(np.ptp(foot, axis=0).max())
            if last_label is None or np.linalg.norm(corner - last_label) > 0.6 * size or k == picks[-1]:
                ax.annotate(f"({j + 1}) {run.object_t[k]:.0f} s", corner, fontsize=7, ha="right", va="bottom",
                            color="darkmagenta", bbox=dict(boxstyle="round,pad=0.15", fc="white", alpha=0.7, lw=0),
                            zorder=6)
                last_label = corner
            outlines.append((float(run.object_t[k]), foot.copy()))
    broke = np.flatnonzero(run.broken)
    if broke.size:
        k = int(broke[0])
        label = f"object broke at t = {run.object_t[k]:.1f} s"
        if len(run.footprints[k]) >= 3:
            ax.add_patch(MplPolygon(run.footprints[k], closed=True, facecolor="red", alpha=0.3, edgecolor="red",
                                    lw=2.0, zorder=5, label=label))
        else:
            ax.plot(*run.object_center[k], "P", color="red", ms=12, zorder=9, label=label)
    starts = run.positions[0]
    ax.plot(starts[:, 0], starts[:, 1], "*", color="b", ms=8, label="starting positions")
    if run.target is not None:
        ax.plot(*run.target, "X", color="red", ms=14, mec="k", label="target T", zorder=10)
    ok, _ = run.outcome()
    end = run.positions[-1]
    ax.plot(end[:, 0], end[:, 1], "o", mfc="none", mec="g" if ok else "r", ms=6,
            label=f"final positions ({'arrived' if ok else 'mission ended'})")
    pts = [run.positions.reshape(-1, 2)]
    if run.bounds is not None and len(run.bounds):
        pts.append(run.bounds)
    if run.target is not None:
        pts.append(run.target[None])
    _finish_map(fig, ax, np.vstack(pts), 2.0, title)
    caption = (f"The world ({len(run.obstacles)} obstacles, grey), all {n} agents' trajectories, the {len(circles)} "
               "successive virtual circles fitted by the planners (blue), "
               + (f"the master agent's path (cyan stars, robot_{master})" if master >= 0
                  else "no master (the agents agreed on every circle; this report draws the plan topics' circles only)"
                  if run.summary.get("strategy") == "decentralized" else "no master (the central node planned every circle)")
               + f", the object's outline at {len(outlines)} moments (magenta, numbered; red once "
               "broken) and the target (red X). Paper Fig. 7.")
    return Figure("phase2_map", fig, caption,
                  {"trajectories": trajs, "circles": circles, "master_id": master, "outlines": outlines,
                   "obstacles": [o.copy() for o in run.obstacles], "target": run.target})


def plot_distance(run: RunData) -> Figure:
    """Paper Fig. 8: distance travelled by each agent against time."""
    title = f"Distance travelled per agent - {run.title()}"
    dist = run.distance_travelled()
    fig, ax = plt.subplots(figsize=(9, 5))
    _shade_phases(ax, run)
    colors = _agent_colors(run.n_agents)
    series = []
    for i in range(run.n_agents):
        ax.plot(run.pose_t, dist[:, i], color=colors[i], lw=1.2, label=f"robot_{i}" if run.n_agents <= 12 else None)
        series.append(dist[:, i].copy())
    ax.set_xlabel("sim time t (s)")
    ax.set_ylabel("distance travelled (m)")
    ax.set_title(title, fontsize=11)
    ax.grid(True, lw=0.3)
    _legend_outside(ax)
    fig.tight_layout()
    t_tr = run.phase_start(TRANSPORTING)
    extra = ""
    if t_tr is not None and dist.size:
        k = int(np.searchsorted(run.pose_t, t_tr))
        p2 = dist[-1] - dist[min(k, len(dist) - 1)]
        extra = (f" Phase 2 distances range {p2.min():.2f}-{p2.max():.2f} m (Eq. 17: every agent moves alike).")
    caption = (f"Cumulative path length of each of the {run.n_agents} agents from /swarm/poses, with the mission "
               f"phases shaded. Paper Fig. 8.{extra}")
    return Figure("distance", fig, caption, {"t": run.pose_t.copy(), "distance": series})


def _replan_period(run: RunData) -> float:
    """Median time between successive Phase 2 circles, s (0 when there are fewer than two)."""
    t = np.array([r.t for r in run.regions if r.seq > 1])
    return float(np.median(np.diff(t))) if t.size > 2 else 0.0


def moving_mean(t: np.ndarray, y: np.ndarray, window_s: float) -> np.ndarray:
    """Mean of ``y`` over the trailing ``window_s`` seconds at each sample (``y`` itself if window <= 0)."""
    if window_s <= 0 or len(y) == 0:
        return np.asarray(y, dtype=float).copy()
    c = np.concatenate([[0.0], np.cumsum(y)])
    lo = np.searchsorted(t, t - window_s + 1e-9, side="left")
    hi = np.arange(1, len(y) + 1)
    return (c[hi] - c[lo]) / (hi - lo)


def plot_formation_error(run: RunData) -> Figure:
    """Paper Fig. 9: formation error E (goal tracking) and E_s (shape), both NOTES.md definitions.

    E(t) jumps each time the master moves the circle (the goals step by up to phase2_step), so
    the raw series is drawn thin and its mean over one re-planning period bold.
    """
    title = f"Formation error - {run.title()}"
    e = run.goal_error()
    ts, es = run.shape_error()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    valid = np.isfinite(e)
    floor = 1e-6
    te, ev = run.pose_t[valid], e[valid]
    period = _replan_period(run)
    e_mean = moving_mean(te, ev, period)
    ax = axes[0]
    _shade_phases(ax, run)
    if len(ev):
        ax.semilogy(te, np.maximum(ev, floor), "-", color="0.55", lw=0.6,
                    label="E(t) = mean$_i$ ||p$_i$ - $\\Omega_i$(t)||")
        if period > 0:
            ax.semilogy(te, np.maximum(e_mean, floor), "-", color="k", lw=1.6,
                        label=f"E(t), mean over one re-planning period ({period:.2f} s)")
    ax.set_ylabel("E(t) (m, log)")
    ax = axes[1]
    _shade_phases(ax, run, label=False)
    if len(es):
        ax.semilogy(ts, np.maximum(es, floor), "-", color="k", lw=1.3,
                    label="E$_s$(t) = mean$_{i<j}$ | ||p$_i$-p$_j$|| - ||$\\Omega_i$-$\\Omega_j$|| |")
    ax.set_ylabel("E_s(t) (m, log)")
    t_load = run.phase_start(LOADING)
    for ax in axes:
        ax.grid(True, which="both", lw=0.3)
        if t_load is not None:
            ax.axvline(t_load, color="tab:orange", ls="--", lw=1, label=f"formation converged ({t_load:.1f} s)")
        _legend_outside(ax)
    axes[1].set_xlabel("sim time t (s)")
    axes[0].set_title(title, fontsize=11)
    fig.tight_layout()
    caption = ("Formation error against time, both definitions of NOTES.md: the goal-tracking error E(t) (top; the "
               "goals in force at each step, Phase 1 goals shifted by the region centre, Eqs. 15-16; it jumps at "
               "every re-plan, so its mean over one re-planning period is drawn bold) and the translation-invariant "
               "shape error E_s(t) against the Phase 1 goal shape (bottom). Log scale, values below "
               f"{floor:g} m drawn at {floor:g} m. Paper Fig. 9.")
    return Figure("formation_error", fig, caption,
                  {"E": (te.copy(), ev.copy()), "E_mean": (te.copy(), e_mean), "replan_period": period,
                   "E_s": (ts, es)})


def plot_fragility(run: RunData) -> Figure:
    """Speed spread across agents and object strain against time, with their break tolerances."""
    title = f"Object fragility - {run.title()}"
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    tv, v = run.speeds()
    spread_poses = (np.nanmax(v, axis=1) - np.nanmin(v, axis=1)) if v.size else np.zeros(0)
    ax = axes[0]
    _shade_phases(ax, run)
    if len(tv):
        ax.plot(tv, np.maximum(spread_poses, LOG_FLOOR), color="0.6", lw=0.8, label="all agents, from /swarm/poses")
    loaded = run.loaded
    if run.object_t.size:
        peak = f", max {np.nanmax(run.speed_spread[loaded]):.3g} m/s" if loaded.any() else ""
        ax.plot(run.object_t[loaded], np.maximum(run.speed_spread[loaded], LOG_FLOOR), ".", color="tab:blue", ms=2.5,
                label=f"supporting agents while loaded (/swarm/object{peak})")
    if math.isfinite(run.speed_spread_tolerance):
        ax.axhline(run.speed_spread_tolerance, color="red", ls="--", lw=1.2,
                   label=f"tolerance {run.speed_spread_tolerance:g} m/s")
    ax.set_yscale("log")
    ax.set_ylabel("speed spread max-min (m/s, log)")
    ax.grid(True, lw=0.3)
    _legend_outside(ax)
    ax = axes[1]
    _shade_phases(ax, run, label=False)
    if run.object_t.size:
        peak = f" (max {np.nanmax(run.strain[loaded]):.3g})" if loaded.any() else ""
        ax.plot(run.object_t[loaded], np.maximum(run.strain[loaded], LOG_FLOOR), "-", color="tab:purple", lw=1.3,
                label=f"object strain{peak}")
    if math.isfinite(run.strain_tolerance):
        ax.axhline(run.strain_tolerance, color="red", ls="--", lw=1.2, label=f"tolerance {run.strain_tolerance:g}")
    broke = np.flatnonzero(run.broken)
    t_broken = float(run.object_t[broke[0]]) if broke.size else None
    for a in axes:
        if t_broken is not None:
            why = run.broken_reason if len(run.broken_reason) <= 60 else run.broken_reason[:57] + "..."
            a.axvline(t_broken, color="red", lw=1.5,
                      label=f"object broke at {t_broken:.1f} s: {why}" if a is axes[1] else None)
    ax.set_yscale("log")
    ax.set_ylabel("strain (1, relative, log)")
    ax.set_xlabel("sim time t (s)")
    ax.grid(True, lw=0.3)
    _legend_outside(ax)
    axes[0].set_title(title, fontsize=11)
    fig.tight_layout()
    why = f" It broke at t = {t_broken:.1f} s: {run.broken_reason}." if t_broken is not None else ""
    caption = ("Top: spread (max minus min) of agent speeds, from the recorded poses for all agents (grey) and as "
               "the fragility model measured it over the supporting agents while loaded (blue). Bottom: the object's "
               "strain (largest relative change of supporter distances since loading). Red dashed lines: the "
               f"tolerances that break the object. Log scales, so the margin below each tolerance shows; values "
               f"below {LOG_FLOOR:g} are drawn at {LOG_FLOOR:g}.{why}")
    return Figure("fragility", fig, caption,
                  {"speed_spread": (run.object_t[loaded].copy(), run.speed_spread[loaded].copy()),
                   "speed_spread_poses": (tv, spread_poses), "strain": (run.object_t[loaded].copy(),
                                                                          run.strain[loaded].copy()),
                   "strain_tolerance": run.strain_tolerance,
                   "speed_spread_tolerance": run.speed_spread_tolerance, "t_broken": t_broken})


FIGURES: tuple[Callable[[RunData], Figure], ...] = (
    plot_phase1_packing, plot_phase1_trajectories, plot_phase2_map, plot_distance, plot_formation_error,
    plot_fragility,
)


def make_figures(run: RunData) -> dict[str, Figure]:
    """Every report figure, by name (``phase1_packing``, ``phase1_trajectories``, ``phase2_map``,
    ``distance``, ``formation_error``, ``fragility``)."""
    out = {}
    for fn in FIGURES:
        name = fn.__name__.removeprefix("plot_")
        if run.n_agents == 0 and fn is not plot_phase1_packing:
            fig = _no_data(name, f"{name.replace('_', ' ')} - {run.title()}",
                           "no /swarm/poses messages in the bag: the mission ended before its first step")
        else:
            fig = fn(run)
        out[fig.name] = fig
    return out


# --------------------------------------------------------------------------------------------
# report.md
# --------------------------------------------------------------------------------------------

SUMMARY_ROWS = (
    ("scenario", "scenario", ""),
    ("agents", "agents N", ""),
    ("seed", "seed", ""),
    ("reached_target", "target reached", ""),
    ("final_phase", "final phase", ""),
    ("object_broken", "object broken", ""),
    ("object_broken_reason", "why the object broke", ""),
    ("failure_reason", "failure reason", ""),
    ("phase1_time_s", "Phase 1 time (start to transport)", "s"),
    ("phase1_forming_time_s", "formation converged at", "s"),
    ("phase2_time_s", "Phase 2 time", "s"),
    ("total_time_s", "total time (arrival)", "s"),
    ("sim_time_s", "recorded sim time", "s"),
    ("max_support_offset", "max support (pad) offset from the rigid fit while loaded", "m"),
    ("max_accel", "max object acceleration while loaded", "m/s^2"),
    ("max_strain", "max strain while loaded", "1"),
    ("max_speed_spread", "max speed spread while loaded", "m/s"),
    ("collisions", "collisions", ""),
    ("min_clearance", "min agent clearance", "m"),
    ("mean_formation_error_phase2", "mean goal error E, Phase 2", "m"),
    ("mean_shape_error_phase2", "mean shape error E_s, Phase 2", "m"),
    ("regions", "virtual circles (planning steps)", ""),
    ("rejected", "command messages rejected (topic: reason: count)", ""),
    ("master_id", "master agent id", ""),
    ("path_length_min", "shortest path length", "m"),
    ("path_length_max", "longest path length", "m"),
    ("wall_time_s", "wall time", "s"),
    ("real_time_factor", "real-time factor", "x"),
)


def _fmt(value: Any) -> str:
    if value is None or value == "":
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.0f}"
    if isinstance(value, (list, tuple)):
        items = [_fmt(v) for v in value[:12]]
        return "[" + ", ".join(items) + (", ..." if len(value) > 12 else "") + "]"
    if isinstance(value, dict):
        if not value:
            return "none"
        return ", ".join(f"{k}: {_fmt(v)}" for k, v in list(value.items())[:12])
    return str(value).replace("|", "\\|").replace("\n", " ")


def summary_table(run: RunData) -> str:
    """Markdown table: each summary figure from summary.json (when present) and as computed from the bag."""
    computed = summary_from_run(run)
    given = run.summary if isinstance(run.summary, dict) else {}
    lines = ["| figure | unit | summary.json | from the bag |", "|---|---|---|---|"]
    known = {k for k, *_ in SUMMARY_ROWS}
    rows = list(SUMMARY_ROWS) + [(k, k, "") for k in given if k not in known]
    for key, label, unit in rows:
        a, b = given.get(key), computed.get(key)
        if a is None and b is None:
            continue
        lines.append(f"| {label} | {unit} | {_fmt(a) if given else 'no summary.json'} | "
                     f"{_fmt(b) if key in computed else 'n/a'} |")
    return "\n".join(lines)


def phase_table(run: RunData) -> str:
    lines = ["| phase | from (s) | to (s) | duration (s) |", "|---|---|---|---|"]
    for name, t0, t1 in run.phase_intervals():
        lines.append(f"| {name} | {t0:.2f} | {t1:.2f} | {t1 - t0:.2f} |")
    return "\n".join(lines)


def topic_table(run: RunData) -> str:
    """Markdown table of the recorded topics: type, message count and recorded QoS.

    Per-robot topics ``/robot_<i>/<name>`` are folded into one row ``/robot_*/<name>`` with the
    number of robots and the total count, so a 1000-agent run stays readable.
    """
    rows: dict[str, list] = {}
    for name in sorted(run.topics):
        info = run.topics[name]
        m = re.fullmatch(r"/robot_\d+(/.*)", name)
        key = f"/robot_*{m.group(1)}" if m else name
        qos = "; ".join(f"{p.get('reliability', '?')}, {p.get('durability', '?')}, {p.get('depth', '?')}"
                        for p in info.qos_profiles) or "-"
        row = rows.setdefault(key, [info.msgtype, 0, 0, qos])
        row[1] += info.message_count
        row[2] += 1
    lines = ["| topic | type | messages | QoS (reliability, durability, depth) |", "|---|---|---|---|"]
    for key, (msgtype, count, n_topics, qos) in rows.items():
        label = f"`{key}` ({n_topics} robots)" if n_topics > 1 or key.startswith("/robot_*") else f"`{key}`"
        lines.append(f"| {label} | {msgtype} | {count} | {qos} |")
    return "\n".join(lines)


def write_report_md(run: RunData, figures: dict[str, Figure], out_dir: Path) -> Path:
    ok, statement = run.outcome()
    lines = [f"# Mission report - {run.title()}", "",
             f"Bag: `{run.source}`  ", f"Recorded sim time: {run.end_time:.2f} s, {len(run.pose_t)} pose samples, "
             f"{len(run.regions)} virtual circles, "
             + (f"master agent robot_{run.master_id}." if run.master_id >= 0 else "no master designated."), "",
             "## Outcome", "", f"**{statement}**", ""]
    if not ok:
        details = []
        if run.failure_reason:
            details.append(f"- Mission status failure reason: {run.failure_reason}")
        if run.broken_reason:
            details.append(f"- Object model: {run.broken_reason}")
        last = PHASE_NAMES[run.final_phase] if 0 <= run.final_phase < 6 else "none"
        details.append(f"- Last recorded phase: {last} at t = {run.end_time:.2f} s")
        lines += details + [""]
    lines += ["## Summary", "", summary_table(run), "", "## Phases", "", phase_table(run), ""]
    if run.events:
        lines += ["## Faults and reactions", "", events_table(run), ""]
    lines += ["## Figures", ""]
    for fig in figures.values():
        png = next((f for f in fig.files if f.suffix == ".png"), None)
        if png is None:
            continue
        svg = next((f for f in fig.files if f.suffix == ".svg"), None)
        lines += [f"### {fig.name.replace('_', ' ')}", "", f"![{fig.name}]({png.name})", "", fig.caption
                  + (f" ([SVG]({svg.name}))" if svg is not None else ""), ""]
    if run.topics:
        lines += ["## Recorded topics", "", topic_table(run), ""]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines))
    return path


def default_out_dir(path: Path) -> Path:
    """``<run dir>/report``: the run dir holds ``bag/`` (or is the bag directory's parent)."""
    bag = resolve_bag_path(path)
    bag_dir = bag if bag.is_dir() else bag.parent
    run_dir = bag_dir.parent if (bag_dir.name == "bag" or (bag_dir.parent / "summary.json").is_file()) else bag_dir
    return run_dir / "report"


def make_report(path: str | Path, out_dir: str | Path | None = None, svg: bool = True) -> tuple[RunData, dict[str, Figure], Path]:
    """Read the bag at ``path``, write every figure and report.md into ``out_dir``; return them."""
    run = load_run(path)
    out = Path(out_dir) if out_dir is not None else default_out_dir(Path(path))
    out.mkdir(parents=True, exist_ok=True)
    figures = make_figures(run)
    for fig in figures.values():
        png = out / f"{fig.name}.png"
        fig.figure.savefig(png, dpi=130, bbox_inches="tight")
        fig.files.append(png)
        if svg and fig.svg:
            svg_path = out / f"{fig.name}.svg"
            fig.figure.savefig(svg_path, bbox_inches="tight")
            fig.files.append(svg_path)
        plt.close(fig.figure)
    md = write_report_md(run, figures, out)
    return run, figures, md


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Figures and report.md from a recorded swarm run (rosbag2/MCAP).")
    parser.add_argument("bag", help="run directory (holding bag/), bag directory, or .mcap file")
    parser.add_argument("--out", default=None, help="output directory (default: <run dir>/report)")
    parser.add_argument("--no-svg", action="store_true", help="write PNG only")
    args = parser.parse_args(argv)
    try:
        run, figures, md = make_report(args.bag, args.out, svg=not args.no_svg)
    except (BagError, ConfigError) as exc:
        print(f"report: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"report: error: {exc.filename or ''}: {exc.strerror or exc}. Fix: check the path and permissions",
              file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - a one-line message instead of a traceback at the command line
        if os.environ.get("SWARM_DEBUG"):
            raise
        print(f"report: internal error: {type(exc).__name__}: {exc} (set SWARM_DEBUG=1 for the traceback)",
              file=sys.stderr)
        return 1
    ok, statement = run.outcome()
    print(statement)
    print(f"report: {md}")
    print(f"figures: {', '.join(str(f) for fig in figures.values() for f in fig.files if f.suffix == '.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
