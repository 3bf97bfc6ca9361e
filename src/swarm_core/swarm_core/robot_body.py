"""One omnidirectional robot body that moves itself: what a robot's driver does with ``cmd_vel`` (ROS-free).

:class:`RobotBody` holds the robot's position (m, frame ``world``) and the velocity commands it
was sent (m/s, frame ``world``, as the agent's Eq. 1 gives them), each saturated at ``v_max``
(``swarm_core.dynamics.saturate``: the robot's physical limit).

A command is a *stamped set-point*: the agent computed it from the pose sample stamped ``stamp``,
and the body applies it from ``stamp + cmd_delay`` on its own clock, whatever its delivery took.
Every robot of the swarm receives its command of one pose sample at a different moment (the
network, a busy computer), but all of them switch at the same instant, so the formation under a
fragile object keeps its shape. A command whose moment the body has already been moved past
(:meth:`advance`) is applied from the body's current time and counted in :attr:`RobotBody.late`:
the caller advances the body as time passes, so "late" means late for the robot's motion, which
a busy driver process computes lazily but a real robot performs continuously. ``cmd_delay`` 0 applies every command on arrival.
:meth:`RobotBody.advance` moves the body up to ``now`` with the commands in force piecewise
(``swarm_core.dynamics.integrate``, the simulator's Euler step, exact for piecewise-constant velocity).
When the command in force is older than ``cmd_timeout`` s (the agent is dead, frozen or cut off)
the robot stops (a driver's safety stop); the next command moves it again.

A command may also be a short trajectory (:meth:`RobotBody.command_trajectory`,
:class:`swarm_core.command_trajectory.CommandTrajectory`): sample j is a set-point applied from
``t0 + j dt + cmd_delay``, and a newer trajectory replaces whatever was queued from its own first
sample on, so a late or lost command leaves the robot on the agent's prediction instead of the
previous velocity. A trajectory not newer than the last one taken is ignored (reordering); the
safety stop counts from the start of the last sample in force.

Times are seconds on the robot's clock, which must agree with the stamps' (one host, or NTP/PTP).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from swarm_core.command_trajectory import TIME_SLACK_S, CommandTrajectory
from swarm_core.dynamics import integrate, saturate
from swarm_core.errors import ConfigError


class RobotBody:
    """Position ``start`` ``(2,)`` m; top speed ``v_max`` m/s; commands applied ``cmd_delay`` s after their
    stamp; safety stop after ``cmd_timeout`` s without a new command in force."""

    def __init__(self, start: np.ndarray, v_max: float, cmd_timeout: float, cmd_delay: float = 0.0) -> None:
        for field, value in (("v_max", v_max), ("cmd_timeout", cmd_timeout)):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(field, f"must be a positive number, got {value}", f"pass {field}:=0.5")
        if not (math.isfinite(cmd_delay) and cmd_delay >= 0):
            raise ConfigError("cmd_delay", f"must be >= 0 s, got {cmd_delay}", "pass cmd_delay:=0.1 (0 = on arrival)")
        self.position = np.asarray(start, dtype=np.float64).reshape(2).copy()
        self.velocity = np.zeros(2)  # in force at the last advance, m/s
        self.v_max = float(v_max)
        self.cmd_timeout = float(cmd_timeout)
        self.cmd_delay = float(cmd_delay)
        self._pending: list[tuple[float, int, np.ndarray]] = []  # (apply time, arrival no., velocity)
        self._cmd = np.zeros(2)
        self._cmd_time: float | None = None  # when the command in force took effect
        self._time: float | None = None
        self._count = 0
        self.late = 0  # commands that arrived after stamp + cmd_delay
        self._traj_t0: float | None = None  # stamp of the newest trajectory taken
        self.stopped_for_timeout = False

    def command(self, velocity: np.ndarray, stamp: float) -> bool:
        """Take a command ``(2,)`` m/s stamped ``stamp`` s; False (ignored) if not finite."""
        v = np.asarray(velocity, dtype=np.float64).reshape(2)
        if not (np.all(np.isfinite(v)) and math.isfinite(stamp)):
            return False
        due = float(stamp) + self.cmd_delay
        if self._time is not None and due < self._time:
            self.late += 1
            due = self._time
        self._count += 1
        bisect.insort(self._pending, (due, self._count, saturate(v[None, :], self.v_max)[0]))
        return True

    def command_trajectory(self, traj: CommandTrajectory) -> bool:
        """Take ``traj``: sample j applies from ``traj.t0 + j dt + cmd_delay``; False (ignored) when its stamp is
        not newer than the last trajectory's. Samples whose moment has passed are skipped but for the one
        in force now, which applies from now (counted in :attr:`late`)."""
        if self._traj_t0 is not None and traj.t0 <= self._traj_t0 + TIME_SLACK_S:
            return False
        self._traj_t0 = traj.t0
        start = traj.t0 + self.cmd_delay
        self._pending = [e for e in self._pending if e[0] < start - TIME_SLACK_S]  # superseded from its start on
        dues = [start + j * traj.dt for j in range(traj.horizon)]
        first = 0
        if self._time is not None and dues[0] < self._time:
            self.late += 1
            first = max(j for j, d in enumerate(dues) if d <= self._time + TIME_SLACK_S)
            dues[first] = self._time
        v = saturate(traj.velocities, self.v_max)
        for j in range(first, traj.horizon):
            self._count += 1
            bisect.insort(self._pending, (dues[j], self._count, v[j]))
        return True

    def advance(self, now: float) -> np.ndarray:
        """Move from the previous call to ``now`` s with the commands in force; returns the position ``(2,)`` m."""
        if self._time is None:
            self._time = float(now)
        while self._time < now:
            nxt = self._pending[0][0] if self._pending else math.inf
            stop = self._cmd_time + self.cmd_timeout if self._cmd_time is not None else math.inf
            end = min(now, nxt, stop)
            fresh = self._cmd_time is not None and self._time < stop
            v = self._cmd if fresh else np.zeros(2)
            self.position = integrate(self.position[None, :], v[None, :], end - self._time)[0]
            self._time = end
            if end == nxt:
                _due, _n, self._cmd = self._pending.pop(0)
                self._cmd_time = end
            elif end == stop:
                self._cmd_time, self._cmd = None, np.zeros(2)
                self.stopped_for_timeout = True
        while self._pending and self._pending[0][0] <= self._time:  # due exactly now
            _due, _n, self._cmd = self._pending.pop(0)
            self._cmd_time = self._time
        if self._cmd_time is not None:
            self.stopped_for_timeout = False
        self.velocity = self._cmd.copy() if self._cmd_time is not None else np.zeros(2)
        return self.position
