"""Who is alive, step by step: faults applied, lockstep liveness, and the record of every reaction (ROS-free).

:class:`SwarmHealth` is the headless runner's view of the processes (the world sim keeps the same
view from the ROS graph and the acks). It applies the :mod:`swarm_core.faults` due at each step,
tracks the last step each agent commanded and the planner in charge acked, and asks
:mod:`swarm_core.protocol` (:func:`~swarm_core.protocol.silent`, :func:`~swarm_core.protocol.lost_agents`)
who has fallen silent. It decides nothing itself: the mission applies the protocol's reactions and
records them here as events.

Events (``summary.json`` ``events``, and the ``/swarm/events`` topic of a ROS run) are dicts with
``t_s``, ``step``, ``kind`` and ``detail``; kinds: ``fault`` (injected), ``resumed``,
``master_silent``, ``new_master``, ``stepped_down``, ``agent_lost``, ``replan``, ``continue``,
``safe_stop``, ``central_lost``. A ``fault`` that nobody injected (a node of a ROS run that left the
graph by itself, :meth:`SwarmHealth.died`) has ``"observed": true`` in its record.
"""

from __future__ import annotations

from typing import Any, Iterable

from swarm_core.faults import Fault
from swarm_core.protocol import lost_agents, missed_steps, silent
from swarm_core.vocabulary import agent_name

__all__ = ["SwarmHealth", "summary_from_events"]


def summary_from_events(events: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """The ``summary.json`` keys ``faults``, ``failovers``, ``agents_lost`` and ``events`` from the events
    (the headless runner's list, or a ROS run's ``/swarm/events`` read back from its bag): ``fault``
    events carry their ``fault`` record, ``new_master`` their ``failover``, ``agent_lost`` their ``lost``."""
    evs = list(events)
    return {"faults": [e["fault"] for e in evs if e["kind"] == "fault"],
            "failovers": [e["failover"] for e in evs if e["kind"] == "new_master"],
            "agents_lost": [e["lost"] for e in evs if e["kind"] == "agent_lost"],
            "events": evs}


class SwarmHealth:
    """Liveness of N agents and the central node under ``faults`` (see the module docstring); ``dt`` s."""

    def __init__(self, n_agents: int, dt: float, faults: Iterable[Fault], master_timeout: float,
                 agent_timeout: float) -> None:
        self.n = int(n_agents)
        self.dt = float(dt)
        self.master_timeout = float(master_timeout)
        self.agent_timeout = float(agent_timeout)
        self.faults = sorted(faults, key=lambda f: f.t_s)
        self._pending = list(self.faults)
        self.dead: set[int] = set()
        self.frozen: dict[int, int] = {}  # agent id -> step it acts again
        self.central_dead = False
        self.lost: set[int] = set()
        self.last_cmd = {i: -1 for i in range(self.n)}
        self.planner_ack = -1  # last step the planner in charge (of the term in force) acked
        self.events: list[dict[str, Any]] = []
        self.step = -1  # the step begun last (begin_step)

    # --- events -------------------------------------------------------------------------------------
    def event(self, step: int, kind: str, detail: str, **extra: Any) -> dict[str, Any]:
        ev = {"t_s": round(step * self.dt, 9), "step": int(step), "kind": kind, "detail": detail, **extra}
        self.events.append(ev)
        return ev

    # --- faults -------------------------------------------------------------------------------------
    @property
    def any_fault(self) -> bool:
        return bool(self.faults)

    def begin_step(self, step: int, master_id: int) -> None:
        """Apply the faults due before the data of ``step`` (the master resolved to ``master_id``) and end
        the freezes that are over."""
        self.step = int(step)
        for i, until in sorted(self.frozen.items()):
            if until <= step:
                del self.frozen[i]
                state = "declared lost, it stands by" if i in self.lost else "it acts again"
                self.event(step, "resumed", f"{agent_name(i)} resumes after its freeze; {state}", agent=i)
        while self._pending and self._pending[0].step(self.dt) <= step:
            self._apply(self._pending.pop(0), step, master_id)

    def died(self, agent_id: int, step: int, under_way: int | None = None, why: str = "left the graph") -> bool:
        """Agent ``agent_id``'s node left the graph and no fault did it (its process crashed, or was killed by
        hand): from the data of ``step`` on it is taken as killed, exactly as ``kill:agent=<id>@<step dt>``
        (the caller passes the step under way when the agent has not commanded it yet, else the next one),
        and the liveness rules decide from there. ``under_way``: the step under way (default: the last
        :meth:`begin_step`; a run without faults does not call it). The ``fault`` event says ``observed``
        and names no node (nobody is to send a signal). False (nothing recorded) when it is already dead or
        declared lost. ``why``: how its death was seen, for the event's detail."""
        agent_id, step = int(agent_id), int(step)
        if agent_id in self.dead or agent_id in self.lost or \
                any(f.kind == "kill" and f.target == "agent" and f.agent_id == agent_id for f in self._pending):
            return False
        fault = Fault(kind="kill", target="agent", t_s=round(step * self.dt, 9), agent_id=agent_id, observed=why)
        self.faults.append(fault)
        now = self.step if under_way is None else int(under_way)
        if step <= now:  # the step under way: it does not act at it
            self.step = max(self.step, now)
            self._apply(fault, now, -1)
        else:
            self._pending.append(fault)
            self._pending.sort(key=lambda f: f.t_s)
        return True

    def _apply(self, f: Fault, step: int, master_id: int) -> None:
        """Fault ``f`` hits at ``step`` (``master`` resolved to ``master_id``): record it, mark its target."""
        who = f.agent_id if f.target == "agent" else (master_id if f.target == "master" else -1)
        node = f.node_name(master_id)
        record: dict[str, Any] = {"spec": f.spec, "kind": f.kind, "target": node or None, "t_s": f.t_s,
                                  "step": int(step)}
        if f.target == "central":
            self.central_dead = True
            self.event(step, "fault", f"{f.spec}: central killed", fault=record, node=node)
            return
        if who < 0:
            self.event(step, "fault", f"{f.spec}: no master in force, nothing hit", fault=record, node="")
            return
        if f.kind == "kill":
            self.dead.add(who)
            self.frozen.pop(who, None)
            if f.observed:  # nobody injected it: nothing for the launcher to signal (no node)
                record["observed"] = True
                self.event(step, "fault", f"{agent_name(who)} {f.observed} (no fault injected it): taken as killed "
                           f"at t = {step * self.dt:.2f} s", agent=who, fault=record, node="")
            else:
                self.event(step, "fault", f"{f.spec}: {agent_name(who)} killed", agent=who, fault=record, node=node)
        else:
            resume = f.resume_step(self.dt)
            assert resume is not None
            if who not in self.dead:
                self.frozen[who] = max(resume, self.frozen.get(who, resume))
            self.event(step, "fault", f"{f.spec}: {agent_name(who)} frozen until t = {resume * self.dt:.2f} s",
                       agent=who, fault=record, node=node, resume_step=resume)

    def acts(self, agent_id: int) -> bool:
        """Agent ``agent_id`` runs at this step: not dead, not frozen, not declared lost."""
        return agent_id not in self.dead and agent_id not in self.frozen and agent_id not in self.lost

    @property
    def all_act(self) -> bool:
        return not (self.dead or self.frozen or self.lost)

    def acting(self) -> list[int]:
        return [i for i in range(self.n) if self.acts(i)]

    def live(self) -> list[int]:
        """The agents not declared lost (frozen or silent ones included until they are)."""
        return [i for i in range(self.n) if i not in self.lost]

    # --- liveness -----------------------------------------------------------------------------------
    def commanded(self, step: int) -> None:
        """Every acting agent sent its command of ``step`` (its per-step ack)."""
        for i in range(self.n):
            if self.acts(i):
                self.last_cmd[i] = int(step)

    def planner_acked(self, step: int) -> None:
        self.planner_ack = int(step)

    def term_started(self, decided_step: int) -> None:
        """A new term (decided at ``decided_step``): its master counts as heard at that step."""
        self.planner_ack = int(decided_step)

    def planner_silent(self, step: int) -> bool:
        """The planner in charge has not acked for ``master_timeout`` at the data of ``step``."""
        return silent(self.planner_ack, step, self.dt, self.master_timeout)

    def silent_since_s(self, last_ack_step: int) -> float:
        """Sim time (s) of the first step not acked after ``last_ack_step``."""
        return round((last_ack_step + 1) * self.dt, 9)

    def newly_lost(self, step: int) -> list[int]:
        """Agents that are silent for ``agent_timeout`` at ``step`` and not yet lost (then marked lost)."""
        watch = {i: j for i, j in self.last_cmd.items() if i not in self.lost}
        new = lost_agents(watch, step, self.dt, self.agent_timeout)
        self.lost.update(new)  # a frozen one stays in ``frozen``: its resumption is still an event
        return new

    def missed(self, agent_id: int, step: int) -> int:
        return missed_steps(self.last_cmd[agent_id], step)

    def summary(self) -> dict[str, Any]:
        return summary_from_events(self.events)
