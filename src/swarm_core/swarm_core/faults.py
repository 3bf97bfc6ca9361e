"""Fault injection specs: what to break, when (sim time), for how long (ROS-free, pure).

Grammar of one fault (``--fault`` of ``scripts/simulate.py`` and ``scripts/launch_swarm.py``)::

    kill:agent=3@60        agent 3's process dies at t = 60 s (SIGKILL in a ROS run)
    kill:master@80         the master in force at t = 80 s dies
    kill:central@5         the central node dies at t = 5 s
    freeze:master@40+2     the master in force at t = 40 s stops for 2 s, then resumes (SIGSTOP, SIGCONT)
    freeze:agent=2@30+0.2  agent 2 stops for 0.2 s

Times are sim seconds. A fault hits *before* the data of step ``k_f = ceil(t / dt)``: the target
does not act at step k_f (no command, no scan, no plan, no ack); a freeze of ``d`` s ends before
step ``k_f + round(d / dt)``, where the target acts again. ``master`` is resolved at k_f to the
master of the term in force (none before the first designation: the fault then hits nobody and
says so). Faults are deterministic: the same list gives the same run, headless and in ROS lockstep.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Iterable

from swarm_core.errors import ConfigError
from swarm_core.vocabulary import CENTRAL, agent_name

__all__ = ["Fault", "parse_fault", "parse_faults", "FAULT_KINDS", "fault_step"]

FAULT_KINDS = ("kill", "freeze")
_SPEC = re.compile(r"^(?P<kind>[a-z]+):(?P<target>agent=\d+|master|central)@(?P<t>[0-9.]+)(\+(?P<d>[0-9.]+))?$")
_FIX = "write kind:target@t[+duration], e.g. kill:agent=3@60, kill:master@80, freeze:master@40+2, kill:central@5"


@dataclasses.dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` kill | freeze, ``target`` ``"master"``, ``"central"`` or ``"agent"`` with
    ``agent_id``, at sim time ``t_s`` s, for ``duration_s`` s (freeze only; 0 for a kill). ``observed``:
    "" for an injected fault, else how a death nobody injected was seen (a node that left the graph by
    itself, :meth:`SwarmHealth.died`)."""

    kind: str
    target: str
    t_s: float
    duration_s: float = 0.0
    agent_id: int = -1
    observed: str = ""

    @property
    def spec(self) -> str:
        who = f"agent={self.agent_id}" if self.target == "agent" else self.target
        tail = f"+{self.duration_s:g}" if self.kind == "freeze" else ""
        return f"{self.kind}:{who}@{self.t_s:g}{tail}"

    def step(self, dt: float) -> int:
        """k_f: the first step the target does not act (:func:`fault_step`)."""
        return fault_step(self.t_s, dt)

    def resume_step(self, dt: float) -> int | None:
        """The step a frozen target acts again (None for a kill)."""
        if self.kind != "freeze":
            return None
        return self.step(dt) + max(1, int(round(self.duration_s / dt)))

    def node_name(self, master_id: int = -1) -> str:
        """The node hit: ``robot_<i>`` or ``central`` (``master`` resolved to ``master_id``; "" when none)."""
        if self.target == "central":
            return CENTRAL
        who = self.agent_id if self.target == "agent" else master_id
        return agent_name(who) if who >= 0 else ""


def fault_step(t_s: float, dt: float) -> int:
    """The first step at or after sim time ``t_s``: ``ceil(t_s / dt - 1e-9)``."""
    return max(0, int(math.ceil(float(t_s) / float(dt) - 1e-9)))


def parse_fault(text: str, n_agents: int | None = None, field: str = "--fault") -> Fault:
    """One fault from its text (module docstring); ConfigError naming what is wrong."""
    m = _SPEC.match(text.strip())
    if m is None:
        raise ConfigError(f"{field} {text}", "not a fault spec", _FIX)
    kind, target = m["kind"], m["target"]
    if kind not in FAULT_KINDS:
        raise ConfigError(f"{field} {text}", f"unknown fault kind '{kind}'", f"use one of: {', '.join(FAULT_KINDS)}")
    try:
        t = float(m["t"])
        d = float(m["d"]) if m["d"] is not None else 0.0
    except ValueError:
        raise ConfigError(f"{field} {text}", "the time is not a number", _FIX) from None
    if kind == "freeze" and not d > 0:
        raise ConfigError(f"{field} {text}", "a freeze needs a duration", "append +seconds, e.g. freeze:master@40+2")
    if kind == "kill" and m["d"] is not None:
        raise ConfigError(f"{field} {text}", "a kill has no duration", "drop the +seconds, or use freeze")
    agent_id = -1
    if target.startswith("agent="):
        agent_id = int(target.split("=", 1)[1])
        target = "agent"
        if n_agents is not None and not 0 <= agent_id < n_agents:
            raise ConfigError(f"{field} {text}", f"agent {agent_id} is not one of 0..{n_agents - 1}",
                              "name a 0-based agent id of this swarm")
    if target == "central" and kind == "freeze":
        raise ConfigError(f"{field} {text}", "freezing the central node is not supported", "kill it instead")
    return Fault(kind=kind, target=target, t_s=t, duration_s=d, agent_id=agent_id)


def parse_faults(texts: Iterable[str], n_agents: int | None = None, field: str = "--fault") -> list[Fault]:
    """Every fault of ``texts``, sorted by time (ties keep their order)."""
    faults = [parse_fault(t, n_agents, field) for t in texts]
    return sorted(faults, key=lambda f: f.t_s)
