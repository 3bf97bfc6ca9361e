"""How far ahead a real-time run plans and commands, from its rate (issue 7 part 3; ROS-free).

Process stalls and delivery delays are wall-clock things (this 2-core machine: an agent process
stalls 0.1-0.3 s under contention; a robot's computer or WiFi: similar), while plans and command
trajectories are stamped in sim (or robot) seconds. At ``rate`` R one wall second is R sim seconds,
so a margin that covers a wall stall ``S`` must be ``R S`` sim seconds long:

* ``plan_latency`` (s of the nodes' clock): a goal / region plan stamped t takes effect at
  ``t + plan_latency`` on every agent (README "ROS interface"); a plan that reaches one agent after
  that instant switches in late on that agent alone and puts its support behind the others, so the
  latency covers :data:`PLAN_WALL_MARGIN_S` of wall time, never less than 2 dt (the lockstep-era
  default: one period to deliver, one to act) and never more than :data:`MAX_PLAN_LATENCY_S` of
  sim time: the formation trails the master's circle by the latency, so its scans (from which the
  master fits the next circle) see less of what lies ahead (measured: at 2 s, rate 2, the circle
  went into boundary following at the fourth corner and never arrived; at 1 s it arrived);
* ``cmd_horizon`` (samples of dt): the length of each command trajectory
  (:mod:`swarm_core.command_trajectory`), which the robot side runs on while the next command is
  late; it covers :data:`CMD_WALL_HORIZON_S` of wall time, at least :data:`MIN_CMD_HORIZON` samples;
* ``control_every`` (control steps): an agent acts on every this many-th pose sample (on the grid of
  ``control_every`` dt, so all agents act on the same samples) and its robot follows the command
  trajectory in between; it keeps the agents' wall rate of control ticks at most
  :data:`MAX_CONTROL_WALL_HZ` (a robot computer's controller rate). At dt 0.05: 1 up to rate 1.5, 2 at
  rates 2-3, 3 at rate 4. Measured on this 2-core machine (N = 10, narrow_corners, 2 agent groups,
  2026-12-21): an agent tick costs 2.5 ms of one core (Eq. 1, an 80-sample trajectory, 3 publishes);
  at 40 ticks per wall second (rate 4, every 2nd sample) the 10 agents took 1.0 of the 2 cores beside
  the sim's 0.55 and the sim reached only 3.8-3.9x; at rate 5 with every 3rd sample it held 5.0x;
* ``master_timeout`` (s of the nodes' clock, real-time failover, :func:`swarm_core.protocol.master_timeout`):
  an agent that has not heard the master (its designation's stamp, then each plan's stamp) for this
  long claims term + 1. The longest regular gap between two such stamps is
  ``max(2 plan_latency, replan_period)`` (a new master's first plan waits two plan latencies after
  its designation, then one plan per ``replan_period``); the timeout adds
  :data:`MASTER_WALL_MARGIN_S` of wall time for a stalled master or late delivery (this 2-core
  machine: stalls of 0.1-0.4 s at rate 1). Rate 1, dt 0.05 (plan latency 1 s): 2.0 + 1.0 = 3.0 s.

Above ``MAX_PLAN_LATENCY_S / PLAN_WALL_MARGIN_S`` (rate 1) the plan margin in wall time shrinks as
the rate grows: that is one limit of the real-time rate. A longer command horizon costs a few
predicted samples per command (at most :data:`MAX_CMD_HORIZON`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarm_core.errors import ConfigError

#: Wall s a plan has to reach every agent before it takes effect.
PLAN_WALL_MARGIN_S = 1.0
#: Longest plan latency (sim s): the formation trails the circle by it (see above).
MAX_PLAN_LATENCY_S = 1.0
#: Wall s a command trajectory lasts (a stalled agent's robot runs on its prediction that long).
CMD_WALL_HORIZON_S = 1.0
#: Wall s a live master may stall (or its plan be delayed) beyond its regular gap before the swarm replaces it.
MASTER_WALL_MARGIN_S = 1.0
#: Most control ticks per wall second an agent makes (real time); above it an agent acts on every k-th sample.
MAX_CONTROL_WALL_HZ = 30.0
#: Fewest and most samples of a command trajectory.
MIN_CMD_HORIZON = 8
MAX_CMD_HORIZON = 80


@dataclass(frozen=True)
class RealtimeMargins:
    """``plan_latency`` (s, node clock), ``cmd_horizon`` (samples), ``master_timeout`` (s, node clock) and
    ``control_every`` (control steps between an agent's ticks) of a real-time run."""

    plan_latency: float
    cmd_horizon: int
    master_timeout: float
    control_every: int = 1


def realtime_master_timeout(rate: float, plan_latency: float, replan_period: float) -> float:
    """Real-time ``master_timeout`` (s): ``max(2 plan_latency, replan_period) + rate MASTER_WALL_MARGIN_S``."""
    return float(max(2.0 * plan_latency, replan_period) + rate * MASTER_WALL_MARGIN_S)


def realtime_margins(rate: float, dt: float, replan_period: float = 0.5, control_period: float = -1.0) -> RealtimeMargins:
    """The margins at real-time factor ``rate`` (> 0; 1 = real time) with control period ``dt`` s, the
    master's re-plan period ``replan_period`` s (``Params.replan_period``) and ``control_period`` s
    (``Params.control_period``: -1 = from :data:`MAX_CONTROL_WALL_HZ`, else rounded to whole dt)."""
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError("rate", f"must be > 0 for a real-time run, got {rate}", "pass --rate 1")
    if not (math.isfinite(dt) and dt > 0):
        raise ConfigError("dt", f"must be > 0 s, got {dt}", "set dt: 0.05")
    latency = max(2.0 * dt, min(rate * PLAN_WALL_MARGIN_S, MAX_PLAN_LATENCY_S))
    horizon = min(MAX_CMD_HORIZON, max(MIN_CMD_HORIZON, int(math.ceil(rate * CMD_WALL_HORIZON_S / dt - 1e-9))))
    every = max(1, int(math.ceil(rate / (dt * MAX_CONTROL_WALL_HZ) - 1e-9)) if control_period == -1.0
                else int(round(control_period / dt)))
    return RealtimeMargins(float(latency), int(horizon), realtime_master_timeout(rate, latency, replan_period),
                           min(every, horizon))


class SampleGrid:
    """Real time: which pose samples an agent acts on (its control ticks, ``control_every``) or publishes a
    scan on (``Params.realtime_scan_every``): those of control step ``k`` (the sample's stamp / dt) on the
    grid ``k % every == 0``, the same samples on every agent, or the first one past a grid point this
    agent skipped (it was late). Its robot follows the command trajectory in between."""

    def __init__(self, every: int) -> None:
        if every < 1:
            raise ConfigError("control_every", f"must be >= 1 control step, got {every}", "pass control_every:=1")
        self.every = int(every)
        self._next = 0

    def due(self, stamp_ns: int, dt: float) -> bool:
        """Whether the sample stamped ``stamp_ns`` (ns) of a ``dt`` s control period is due (and take it)."""
        k = int(round(stamp_ns * 1e-9 / dt))
        if k < self._next:
            return False
        self._next = (k // self.every + 1) * self.every
        return True
