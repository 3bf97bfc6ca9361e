"""Commands as short stamped trajectories, and the robot side that follows them (issue 7 part 3; ROS-free).

In real time every agent runs in its own process (on a real swarm: its own computer) and a command
may reach the robot late: a busy CPU, a stalled process, the network. When a robot holds only the
last velocity it was sent, a command that misses its control period leaves that one support moving
on the previous period's velocity while the others switch (at a Phase 2 re-plan that is up to
``v_max`` - a decaying speed, times ``dt``: 15 mm or more, past the pad tolerance). So each command
is a short trajectory instead:

* the agent computes it for the pose sample stamped ``t0`` (s), the instant it takes effect, not
  the instant it happens to be delivered: sample 0 is Eq. 1 for the sample's poses (exactly the
  ``cmd_vel`` sent with it), samples ``j >= 1`` are what Eq. 1 will give at ``t0 + j dt`` if the
  robot follows the trajectory (:func:`predict_commands`: its own position integrated with the
  samples before, Eq. 1's forward Euler step; the neighbours' positions relative to it held,
  i.e. the formation moves as one over the horizon, so the repulsion sum keeps its value; the
  plans it already holds switched in at their own effect times);
* the robot side (:class:`TrajectoryFollower`: world_sim for simulated robots;
  :class:`swarm_core.robot_body.RobotBody` on a robot) runs, over the period starting at ``t``,
  sample ``floor((t - t0) / dt)`` of the newest trajectory it holds with ``t0 <= t``. A late or
  missing command then costs only the prediction's error (the repulsion's change and a plan the
  agent did not hold yet), not a whole period of the wrong velocity.

Units and frames: seconds on the clock of the stamps (sim time, or the robots' synchronised
clocks), velocities in m/s in the ``world`` frame, positions in m in ``world``. Sample ``j`` is
held (zero-order) over ``[t0 + j dt, t0 + (j + 1) dt)``, which is what the simulator's Euler step
does with a velocity. Past the last sample the follower holds the last one (world_sim, as it held
the last ``cmd_vel`` before); a robot's driver stops on its own ``cmd_timeout``.
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from swarm_core.dynamics import eq1_velocity
from swarm_core.errors import ConfigError
from swarm_core.params import Params
from swarm_core.roles import AgentBrain
from swarm_core.vocabulary import RegionResult

#: Slack (s) when a time is compared with a sample boundary (stamps are whole ns, dt a float).
TIME_SLACK_S = 1e-6
#: Trajectories kept per robot (the newest few by stamp; one with a stamp ahead of the follower's
#: time waits there while the one before it is followed).
KEEP = 4


@dataclass(frozen=True)
class CommandTrajectory:
    """Velocity samples ``(H, 2)`` m/s (``world``) of one robot from ``t0`` s, one per ``dt`` s."""

    t0: float
    dt: float
    velocities: np.ndarray

    def __post_init__(self) -> None:
        v = np.asarray(self.velocities, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 1:
            raise ConfigError("velocities", f"must be (H, 2) with H >= 1, got shape {v.shape}",
                              "send at least one [vx, vy] sample")
        if not (math.isfinite(self.t0) and math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError("dt", f"stamp {self.t0} s and period {self.dt} s must be finite, dt > 0",
                              "stamp with the pose sample and send the control period dt")
        if not np.all(np.isfinite(v)):
            raise ConfigError("velocities", "must be finite", "send finite [vx, vy] samples")
        object.__setattr__(self, "velocities", v)

    @property
    def horizon(self) -> int:
        """Number of samples H."""
        return int(self.velocities.shape[0])

    @property
    def end(self) -> float:
        """Time (s) the last sample ends."""
        return self.t0 + self.horizon * self.dt

    def index_at(self, t: float) -> int:
        """Sample index in force at ``t`` s (may be < 0 before ``t0`` or >= H past the end)."""
        return int(math.floor((t - self.t0) / self.dt + TIME_SLACK_S / self.dt))

    def at(self, t: float) -> np.ndarray:
        """Velocity ``(2,)`` m/s over the period starting at ``t`` s (the last sample past the end)."""
        j = min(max(self.index_at(t), 0), self.horizon - 1)
        sample: np.ndarray = self.velocities[j]
        return sample


@functools.lru_cache(maxsize=16)
def _repulsion_only(params: Params) -> Params:
    """``params`` without a top speed: Eq. 1 with the goal at the agent's own position is its repulsion sum."""
    return params.replace(v_max=1e12)


def repulsion_term(positions: np.ndarray, agent_id: int, params: Params) -> np.ndarray:
    """Eq. 1's repulsion ``k_r sum_j w(||p_i - p_j||) (p_i - p_j)`` ``(2,)`` m/s of agent ``agent_id``."""
    pos = np.asarray(positions, dtype=np.float64)
    result: np.ndarray = eq1_velocity(pos, pos[agent_id][None, :], _repulsion_only(params), rows=[agent_id])[0]
    return result


def predict_commands(brain: AgentBrain, positions: np.ndarray, first: np.ndarray, dt: float, horizon: int,
                     t0: float = 0.0, pending: Sequence[tuple[float, Callable[[AgentBrain], None]]] = ()
                     ) -> np.ndarray:
    """The trajectory ``(horizon, 2)`` m/s of ``brain``'s robot from the poses ``positions`` ``(N, 2)`` m at ``t0`` s.

    ``first`` ``(2,)`` is sample 0, the command ``brain.command(positions)`` already gave (the
    caller publishes it as ``cmd_vel``; ``brain`` is not changed here). Sample ``j`` is Eq. 1 on a
    copy of the brain at ``t0 + j dt``: the robot's own position moved by the samples before it
    (forward Euler, as the robot side integrates them), the other rows moved by the same
    displacement (the neighbours' relative positions held, so the repulsion sum keeps its sample-0
    value), under the brain's speed limit; every ``pending`` plan ``(effect time s, apply)`` whose
    time is ``<= t0 + j dt`` is applied to the copy first (the agent's own rule: a plan switches
    in at the first sample at or after its effect time).
    """
    if horizon < 1:
        raise ConfigError("cmd_horizon", f"must be >= 1 sample, got {horizon}", "pass cmd_horizon:=8")
    first = np.asarray(first, dtype=np.float64).reshape(2)
    if horizon == 1:
        return first[None, :].copy()
    pos = np.asarray(positions, dtype=np.float64)
    me = brain.agent_id
    p0 = pos[me]
    future = copy.copy(brain)  # its arrays are replaced, never mutated, by set_goal / on_region / command
    todo = sorted(range(len(pending)), key=lambda k: float(pending[k][0]))
    k_c = float(brain.params.k_c)
    rep: np.ndarray | None = None
    x, y = float(p0[0]), float(p0[1])
    vx, vy = float(first[0]), float(first[1])
    rows = [(vx, vy)]
    changed = True  # the copy's goal or limit may have to be (re)read
    gx = gy = limit = 0.0
    for j in range(1, horizon):
        x += vx * dt
        y += vy * dt
        t = t0 + j * dt
        while todo and float(pending[todo[0]][0]) <= t + TIME_SLACK_S:
            pending[todo.pop(0)][1](future)
            changed = True
        if changed:
            changed = False
            if future.goal is not None:
                future.settle_limit(pos + np.array([x - p0[0], y - p0[1]]))
                gx, gy, limit = float(future.goal[0]), float(future.goal[1]), float(future.speed_limit)
                if rep is None:
                    rep = repulsion_term(pos, me, brain.params)
        if future.goal is None or rep is None:
            vx = vy = 0.0  # no goal: Eq. 1 commands zero
        else:
            ux = float(rep[0]) - k_c * (x - gx)
            uy = float(rep[1]) - k_c * (y - gy)
            scale = min(1.0, limit / max(math.hypot(ux, uy), 1e-300))
            vx, vy = ux * scale, uy * scale
        rows.append((vx, vy))
    return np.array(rows)


def extrapolate_regions(newest: Sequence[tuple[float, RegionResult]], until: float,
                        max_period: float, now: float | None = None,
                        hold_before: float = 0.0) -> list[tuple[float, RegionResult]]:
    """The master's next circles as the agent expects them, for its prediction only: ``(effect time s, region)``.

    ``newest``: the agent's two newest Phase 2 regions ``(effect time s, region)``, oldest first. When
    both are ``direct`` moves (seq >= 2), consecutive and ``0 < period <= max_period`` s apart, the
    circle is taken to go on at that velocity: region ``seq + k`` takes effect ``k`` periods after
    the newest with its centre moved ``k`` times the last move, up to ``until`` s. Otherwise (a
    corner, boundary following, arrival, a gap) nothing is extrapolated. With ``now`` (s, the
    agent's clock) nothing is extrapolated either once ``now`` is past the next plan's effect time
    minus ``hold_before`` s without the agent holding that plan: the master has missed its period
    (late, stalled or dead, as in a failover), and a guessed move the others do not make would put a
    late robot out of step. The agent passes ``hold_before`` = half its plan latency: a plan stamped
    on time is held long before that (it is stamped a whole plan latency before its effect), and a
    robot whose agent computed a guess before the master died runs it only if that agent then stalls
    for more than ``hold_before``. The real plan replaces the
    guess as soon as the agent holds it; the guess only shapes the samples a robot runs while its
    agent is late past the plan latency (without it, such a robot would keep going to the old goal
    while the others switch).
    """
    if len(newest) < 2:
        return []
    (t_a, a), (t_b, b) = newest[-2], newest[-1]
    period = t_b - t_a
    if not (a.seq >= 2 and b.seq == a.seq + 1 and a.mode == "direct" and b.mode == "direct"
            and 0.0 < period <= max_period + TIME_SLACK_S):
        return []
    if now is not None and t_b + period - hold_before < now - TIME_SLACK_S:
        return []  # the next plan is overdue: the master is off its period
    step = np.asarray(b.center, dtype=np.float64) - np.asarray(a.center, dtype=np.float64)
    out: list[tuple[float, RegionResult]] = []
    k = 1
    while t_b + k * period <= until + TIME_SLACK_S:
        out.append((t_b + k * period, RegionResult(np.asarray(b.center, dtype=np.float64) + k * step, b.radius,
                                                   b.seq + k, "direct")))
        k += 1
    return out


@dataclass
class FollowerCounts:
    """What the follower ran, per robot: periods on a fresh sample 0, on a predicted sample, past the end."""

    fresh: np.ndarray
    predicted: np.ndarray
    held: np.ndarray
    none: np.ndarray
    max_lag: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly totals and the worst lag (periods) per robot."""
        return {"fresh": int(self.fresh.sum()), "predicted": int(self.predicted.sum()), "held": int(self.held.sum()),
                "none": int(self.none.sum()), "max_lag_periods": [int(x) for x in self.max_lag]}


class TrajectoryFollower:
    """The robot side of :class:`CommandTrajectory` for ``n`` robots (world_sim's real-time step).

    :meth:`offer` keeps the newest few trajectories of a robot by stamp (an older or repeated stamp
    is ignored: reordering and duplicates never move a robot back); :meth:`velocities` gives, for
    the period starting at ``t`` s, every robot's sample in force (:class:`CommandTrajectory.at` of
    its newest trajectory with ``t0 <= t``), and counts whether it was sample 0 (fresh), a
    predicted sample (the command of that period was late or lost) or the last sample held past the
    end. A robot with no trajectory yet takes the caller's fallback velocity.
    """

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self._held: list[list[CommandTrajectory]] = [[] for _ in range(self.n)]
        z = np.zeros(self.n, dtype=np.int64)
        self.counts = FollowerCounts(z.copy(), z.copy(), z.copy(), z.copy(), z.copy())

    def offer(self, i: int, traj: CommandTrajectory) -> bool:
        """Hold robot ``i``'s ``traj``; False when its stamp is not newer than the newest held."""
        held = self._held[i]
        if held and traj.t0 <= held[-1].t0 + TIME_SLACK_S:
            return False
        held.append(traj)
        del held[:-KEEP]
        return True

    def newest(self, i: int) -> CommandTrajectory | None:
        """Robot ``i``'s newest trajectory (None before the first)."""
        return self._held[i][-1] if self._held[i] else None

    def in_force(self, i: int, t: float) -> CommandTrajectory | None:
        """Robot ``i``'s newest trajectory stamped at or before ``t`` s."""
        for traj in reversed(self._held[i]):
            if traj.t0 <= t + TIME_SLACK_S:
                return traj
        return None

    def ended(self, t: float) -> list[int]:
        """The robots whose trajectory in force at ``t`` s has run out (its agent sent nothing newer for a whole
        horizon: dead, stopped, or starved that long). world_sim lets them free-wheel (carried by the object,
        :meth:`WorldModel.passive_velocities`, as a silent robot in lockstep) instead of driving the last
        sample on: measured, a SIGKILLed master's robot held its last sample and tore the object (17 mm)
        before its death was detected."""
        out = []
        for i in range(self.n):
            traj = self.in_force(i, t)
            if traj is not None and traj.index_at(t) >= traj.horizon:
                out.append(i)
        return out

    def velocities(self, t: float, fallback: np.ndarray) -> np.ndarray:
        """``(n, 2)`` m/s over the period starting at ``t`` s; ``fallback`` ``(n, 2)`` for robots without one."""
        out = np.array(fallback, dtype=np.float64, copy=True).reshape(self.n, 2)
        c = self.counts
        for i in range(self.n):
            traj = self.in_force(i, t)
            if traj is None:
                c.none[i] += 1
                continue
            j = traj.index_at(t)
            out[i] = traj.at(t)
            if j <= 0:
                c.fresh[i] += 1
            elif j < traj.horizon:
                c.predicted[i] += 1
            else:
                c.held[i] += 1
            c.max_lag[i] = max(int(c.max_lag[i]), j)
        return out
