"""Plans that survive the network: the virtual circle as a path in time (ROS-free).

Under ``Params.plan_timing = "timed"`` (the protocol the network model runs) a plan does not
take effect "at the next step" but at a time it carries, so every agent computes the same goal
at the same time from whatever plans it holds, whenever they arrived:

* the master's plan ``s`` (a new circle centre ``c_s``, decided at ``t_dec``) moves the circle
  from ``c_{s-1}`` at ``t_s = t_dec + lead`` to ``c_s`` at ``t_s + R`` (``R = replan_period``),
  in a straight line at constant speed (the circle's velocity ``(c_s - c_{s-1}) / R``);
* the plan message carries the last :data:`KNOTS` knots ``(t, x, y)`` of that path
  (:class:`MasterPath`), so it repeats the segments before it: a lost region message costs
  nothing when a later one arrives before the segment it missed starts;
* each agent keeps the plans it holds (:class:`CirclePath`) and evaluates the circle centre at
  its own current time, ``C(t)``, by linear interpolation; past the last knot it holds the last
  centre. A long outage therefore makes every agent decelerate onto the last circle verified free
  and stop there: all agents hold the same knots, so they stop together;
* Eqs. 15-16 become ``Omega_i(t) = Omega_i^0 + C(t) - O_c`` (Phase 1 goal plus the circle's
  displacement since the Phase 1 circle ``O_c``);
* the master plans ahead by ``lead`` > the delay it expects (:func:`plan_timing`): with
  ``lead >= J R + delay bound`` each segment is carried by ``J + 1`` messages that arrive in time,
  so ``J`` lost messages in a row cost nothing; ``J`` grows with the loss it expects.

Monotone by construction: :meth:`CirclePath.hold` ignores a seq it holds already, and the path is
composed newest plan first, so a duplicate or an old plan arriving late never changes the centre
at any time the newer plans cover (never moves a plan backwards).
Units: s (sim or node clock, the same on every robot), m, frame ``world``.
"""

from __future__ import annotations

import dataclasses
import math

from typing import Iterable, Sequence

import numpy as np

from swarm_core.errors import ConfigError
from swarm_core.params import Params

#: A circle path's knots as a message carries them: ``((t s, x m, y m), ...)``.
Knots = tuple[tuple[float, float, float], ...]
#: Fewest knots a timed region message carries (5 segments).
KNOTS = 6
#: Accepted probability that one agent lacks one segment of the path in time (:func:`plan_timing`).
MISS_PROBABILITY = 1e-6
#: Plans a :class:`CirclePath` keeps.
KEEP_PLANS = 16


@dataclasses.dataclass(frozen=True)
class PlanTiming:
    """How far ahead the master plans: ``lead`` s between a decision and its effect; ``knots`` per message."""

    lead: float  # s, Phase 2 circle plans
    knots: int
    segments_ahead: int  # later plans that can still bring a segment in time (J)
    oneshot_lead: float = 0.0  # s, the Phase 1 goals and the master designation (reliable, sent once)


def plan_timing(params: Params, delay_bound: float = 0.0, loss: float = 0.0, retransmit: float = 0.0) -> PlanTiming:
    """The lead and the knots per message for ``params`` and the network the master expects.

    A segment is needed at ``t_dec + lead``; plan ``s + j`` (sent ``j R`` later, with the last
    ``knots`` knots) still brings it in time when ``j R + delay_bound <= lead``. With a per-copy
    loss ``loss`` an agent lacks a segment with probability ``loss^(J+1)``; ``J`` is the smallest
    with ``loss^(J+1) <= MISS_PROBABILITY`` (1 without loss), and
    ``lead = J R + 2 delay_bound + 2 retransmit + dt`` (the second delay: the scans that confirm the
    plan to the master, :class:`MasterPath`; two re-sends of a reliable plan; one step for the
    agents' sampling). ``params.plan_lead >= 0`` sets the lead itself (J follows from it).
    The one-shot plans (goals, designation; reliable) take effect ``delay_bound + 2 retransmit + dt``
    after the decision: a copy re-sent more often only makes that agent start a little later.
    """
    R = float(params.replan_period)
    if params.plan_lead >= 0:
        lead = float(params.plan_lead)
        j = max(0, int(math.floor((lead - delay_bound) / R + 1e-9)))
    else:
        j = 1 if loss <= 0 else max(1, int(math.ceil(math.log(MISS_PROBABILITY) / math.log(loss) - 1e-9)) - 1)
        if loss >= 1:
            j = 1
        lead = j * R + 2.0 * float(delay_bound) + 2.0 * float(retransmit) + float(params.dt)
    oneshot = float(delay_bound) + 2.0 * float(retransmit) + float(params.dt)
    return PlanTiming(lead=lead, knots=max(KNOTS, j + 3), segments_ahead=j, oneshot_lead=oneshot)


class MasterPath:
    """The master's side: the circle path it has announced, as segments, and which are confirmed.

    ``origin`` (2,) m: the Phase 1 circle centre, where the path starts; ``knots``: how many of the
    last knots a message carries (:attr:`PlanTiming.knots`).

    Confirmation (why: a master whose own robot follows a plan the others never got drives away
    from them). Plan ``s`` is *confirmed* once every other agent was heard from (a scan stamped)
    at or after ``t_dec(s) + delay_bound``, i.e. its links were up after the plan reached it; the
    master's own robot follows confirmed plans only (:meth:`confirmed_knots`). The master makes a
    new plan only while every agent was heard from since its previous plan (:meth:`links_up`);
    otherwise it holds (makes none), and on resuming it drops the unconfirmed plans and plans
    again from the last confirmed centre with fresh times (:meth:`rewind`), so nobody is handed a
    segment that lies in the past.
    """

    def __init__(self, origin: np.ndarray, knots: int = KNOTS) -> None:
        c = np.asarray(origin, dtype=np.float64).reshape(2)
        self.keep = max(2, int(knots))
        self.origin = c.copy()
        #: (seq, t_dec, t0, start (2,), t1, end (2,)) in plan order
        self._segments: list[tuple[int, float, float, np.ndarray, float, np.ndarray]] = []
        self.confirmed_seq = 0
        self.holding = False

    def _knots(self) -> list[tuple[float, float, float]]:
        out: list[tuple[float, float, float]] = []
        for _, _, t0, a, t1, b in self._segments:
            if not out or out[-1] != (t0, float(a[0]), float(a[1])):
                out.append((t0, float(a[0]), float(a[1])))
            out.append((t1, float(b[0]), float(b[1])))
        return out

    def end(self) -> np.ndarray:
        """The centre where the announced path ends (the origin before any plan)."""
        return self._segments[-1][5].copy() if self._segments else self.origin.copy()

    def add(self, seq: int, center: np.ndarray, t_dec: float, t_start: float,
            duration: float) -> Knots:
        """Append plan ``seq``'s segment to ``center`` over ``[t_start, t_start + duration]`` (s), decided at
        ``t_dec``; returns the knots its message carries (the last ``knots``).

        The segment starts where the path is at ``t_start`` (its end when ``t_start`` is past the
        last knot; else the path is cut there, for a plan decided early in real time).
        """
        c = np.asarray(center, dtype=np.float64).reshape(2).copy()
        t0, t1 = float(t_start), float(t_start) + float(duration)
        start = self.center_at(t0)
        self._segments = [g for g in self._segments if g[2] < t0]
        if self._segments and self._segments[-1][4] > t0:
            g = self._segments[-1]
            self._segments[-1] = (g[0], g[1], g[2], g[3], t0, start)
        self._segments.append((int(seq), float(t_dec), t0, start, t1, c))
        self._segments = self._segments[-2 * self.keep:]
        return tuple(self._knots()[-self.keep:])

    def center_at(self, t: float) -> np.ndarray:
        end = self.end()
        return _interp(self._knots(), t, (float(end[0]), float(end[1])))

    def confirm(self, heard_since: float, delay_bound: float, now: float) -> list[tuple[int, Knots]]:
        """Confirm every plan with ``t_dec + delay_bound <= heard_since`` (s: the oldest of the other
        agents' newest scan stamps) before its segment starts (``now <= t0``: a plan confirmed only
        later, after an outage, is stale and :meth:`rewind` drops it); returns ``(seq, knots)`` of
        the newly confirmed, in order."""
        out = []
        for seq, t_dec, t0, *_ in self._segments:
            if seq > self.confirmed_seq and t_dec + delay_bound <= heard_since + 1e-9 and now <= t0 + 1e-9:
                self.confirmed_seq = seq
                out.append((seq, self.confirmed_knots()))
        return out

    def confirmed_knots(self) -> Knots:
        """Knots of the confirmed part of the path (what the master's own robot follows)."""
        keep = [g for g in self._segments if g[0] <= self.confirmed_seq]
        out: list[tuple[float, float, float]] = []
        for _, _, t0, a, t1, b in keep:
            if not out or out[-1] != (t0, float(a[0]), float(a[1])):
                out.append((t0, float(a[0]), float(a[1])))
            out.append((t1, float(b[0]), float(b[1])))
        return tuple(out[-self.keep:])

    @staticmethod
    def links_up(heard_since: float, last_plan_dec: float | None) -> bool:
        """True when every other agent was heard from at or after the previous plan's decision."""
        return last_plan_dec is None or heard_since >= last_plan_dec - 1e-9

    def rewind(self) -> np.ndarray:
        """Drop the unconfirmed plans (after a hold); returns the centre planning resumes from."""
        self._segments = [g for g in self._segments if g[0] <= self.confirmed_seq]
        return self.end()


def check_ros_timing(params: Params, lockstep: bool = True) -> None:
    """The plan timings the ROS nodes run (lockstep and real time): a ConfigError naming ``plan_timing``
    for an unknown one."""
    if params.plan_timing not in ("step", "timed"):
        raise ConfigError("overrides.plan_timing", f"unknown plan timing '{params.plan_timing}'", "use step or timed")


def _interp(knots: list[tuple[float, float, float]], t: float, default: tuple[float, float]) -> np.ndarray:
    """Piecewise-linear centre at ``t`` through sorted ``knots``; before the first knot its centre,
    after the last the last centre; ``default`` without knots."""
    if not knots:
        return np.array(default, dtype=np.float64)
    if t <= knots[0][0]:
        return np.array(knots[0][1:], dtype=np.float64)
    for (ta, xa, ya), (tb, xb, yb) in zip(knots, knots[1:]):
        if t <= tb:
            if tb <= ta:
                return np.array((xb, yb), dtype=np.float64)
            w = (t - ta) / (tb - ta)
            return np.array((xa + w * (xb - xa), ya + w * (yb - ya)), dtype=np.float64)
    return np.array(knots[-1][1:], dtype=np.float64)


class CirclePath:
    """An agent's side: the circle centre ``C(t)`` from the timed plans it holds (see module docstring).

    ``origin`` (2,) m: the Phase 1 circle centre O_c (the centre before any Phase 2 plan).
    """

    def __init__(self, origin: np.ndarray) -> None:
        self.origin = np.asarray(origin, dtype=np.float64).reshape(2).copy()
        self._plans: dict[int, tuple[tuple[float, float, float], ...]] = {}
        self._composed: list[tuple[float, float, float]] = []

    @property
    def newest_seq(self) -> int:
        """The highest plan seq held (0 = none)."""
        return max(self._plans, default=0)

    @property
    def start_time(self) -> float:
        """Time (s) of the first knot held (inf without plans): when the circle starts to move."""
        return self._composed[0][0] if self._composed else float("inf")

    def hold(self, seq: int, knots: Iterable[Sequence[float]]) -> bool:
        """Keep plan ``seq`` with its ``knots`` ((t, x, y) with t increasing); False for one held
        already (a duplicate) or one older than every plan kept (too late to matter)."""
        seq = int(seq)
        if seq in self._plans or (len(self._plans) >= KEEP_PLANS and seq < min(self._plans)):
            return False
        ks = tuple((float(t), float(x), float(y)) for t, x, y in knots)
        if any(b[0] < a[0] for a, b in zip(ks, ks[1:])):
            raise ValueError(f"plan {seq}: knot times must not decrease")
        self._plans[seq] = ks
        while len(self._plans) > KEEP_PLANS:
            del self._plans[min(self._plans)]
        self._compose()
        return True

    def _compose(self) -> None:
        out: list[tuple[float, float, float]] = []
        for seq in sorted(self._plans, reverse=True):
            ks = self._plans[seq]
            if not ks:
                continue
            first = out[0][0] if out else float("inf")
            older = [k for k in ks if k[0] < first]
            out = older + out
        self._composed = out

    def center_at(self, t: float) -> np.ndarray:
        """``C(t)`` (m): the origin before any plan, else the composed path at ``t``."""
        return _interp(self._composed, t, (float(self.origin[0]), float(self.origin[1])))

    def offset_at(self, t: float) -> np.ndarray:
        """``C(t) - O_c`` (m): how far every goal has moved since Phase 1 (Eqs. 15-16)."""
        return self.center_at(t) - self.origin
