"""The world sim's side of fault injection and lockstep liveness (issue 11 parts 2-4).

The sim is the lockstep barrier, so its view of who acts at step k *is* the liveness signal: it
keeps a :class:`swarm_core.swarm_health.SwarmHealth` over the run's faults (parameter ``faults``,
the launcher's ``--fault`` specs) and starts every step with
:func:`swarm_core.mission_faults.begin_fault_step`, the headless runner's call, so both decide at the
same step. Per step k it

* publishes every new event on ``/swarm/events`` (``std_msgs/String``, one JSON object each,
  recorded in the bag; the launcher reads ``fault`` events to send the signal);
* holds step k's state, when a fault is due at k, until the launcher confirms on
  ``/swarm/fault_applied`` that its signal has landed (the process is gone or stopped), so the fault
  hits exactly step k as in the headless run;
* waits only for the agents that act (:meth:`SwarmHealth.acts`) and for the planner in charge only
  while it acts; when a successor's claim is due it waits for the claimant's ack of step k naming the
  new term (and for the designation itself);
* tells the agents in ``MissionStatus`` (``planner_missed``, ``silent_agents``, ``lost_agents``).

In real time (``mode:=realtime``) there is no barrier to hold: :meth:`begin_realtime` applies the
faults due at the step the clock has reached and publishes their events at once (the launcher's
signal lands a few ms to a few hundred ms of wall time later; the robot the fault hit is carried by the object from that step on,
:meth:`WorldModel.passive_velocities`, as in lockstep), and the failover is the agents' decision:
:meth:`claim_seen` records, as ``master_silent`` / ``new_master`` events, each successor's claim the
sim's admission accepts, with the detection delay from the moment the fault hit the old master (or,
with no fault, from its last plan's stamp). Agent loss is not decided in real time (the killed robot
is known from the fault; a live agent is never declared lost).

A node that leaves the graph with no fault injected (its process crashed or was killed by hand) is taken
as killed at the step under way (:meth:`died`), in lockstep and in real time, and the same rules decide
from there: a dead master fails over, a dead agent is lost after ``agent_timeout``.
"""

from __future__ import annotations

import json
import time
from typing import Any, Callable

from rclpy.node import Node
from std_msgs.msg import String
from swarm_core.faults import parse_faults
from swarm_core.mission_faults import StepFaults, begin_fault_step, record_failover
from swarm_core.params import Params
from swarm_core.protocol import Term, missed_steps
from swarm_core.roles import WorldModel
from swarm_core.swarm_health import SwarmHealth
from swarm_core.vocabulary import CENTRAL, MissionPhase, agent_name

from swarm_ros import topics
from swarm_ros.qos import EVENT_LOG_QOS

#: Wall s the sim waits for the launcher's confirmation of a fault before it goes on anyway (and says so).
FAULT_HOLD_TIMEOUT_S = 20.0


class SimFaults:
    """Faults and liveness of one world sim (module docstring). ``faults``: comma-separated specs."""

    def __init__(self, node: Node, n_agents: int, params: Params, faults: str) -> None:
        self.node = node
        self.n = int(n_agents)
        specs = [f for f in (x.strip() for x in faults.split(",")) if f]
        self.health = SwarmHealth(self.n, params.dt, parse_faults(specs, self.n, field="faults"),
                                  params.master_timeout, params.agent_timeout)
        self.params = params
        # transient local, keep all: the launcher (and a late reader) gets every event
        self.pub = node.create_publisher(String, topics.EVENTS, EVENT_LOG_QOS)
        self.applied: set[str] = set()  # "<spec>@<step>" the launcher confirmed
        if self.health.any_fault:
            node.create_subscription(String, topics.FAULT_APPLIED, self._on_applied, EVENT_LOG_QOS)
        self._sent = 0
        self.hold: set[str] = set()
        self._hold_since = 0.0
        self.claim: Term | None = None
        self.former_masters: set[int] = set()
        self._missed = (-1, 0)
        #: real time: agent id -> sim s it resumed after a freeze (its robot waits for a command from after it)
        self.resumed_s: dict[int, float] = {}
        #: agent id -> wall s (monotonic) its injected freeze ended (its writer's liveliness takes a moment to return)
        self.resumed_wall: dict[int, float] = {}

    @property
    def active(self) -> bool:
        return self.health.any_fault

    def begin(self, step: int, term: Term | None, central_in_charge: bool, phase: MissionPhase,
              world: WorldModel) -> StepFaults:
        """Start step ``step`` (faults, liveness, loss policy, claim); new kills go into :attr:`hold`."""
        before = len(self.health.events)
        self._missed = (step, missed_steps(self.health.planner_ack, step))  # as the step starts (before a claim)
        if self.claim is not None and term is not None and term.number >= self.claim.number:
            self.claim = None  # in force now
        out = begin_fault_step(self.health, world, step, phase, self.params, term, self.claim is not None,
                               central_in_charge, self.former_masters)
        for ev in self.health.events[before:]:
            if ev["kind"] == "resumed":
                self.resumed_wall[int(ev["agent"])] = time.monotonic()
            if ev["kind"] == "fault" and ev.get("node"):
                self.hold.add(f"{ev['fault']['spec']}@{ev['step']}")
                self._hold_since = time.monotonic()
        if out.claim is not None:
            self.claim = out.claim
        return out

    def died(self, agents: dict[int, str], step: int, done: Callable[[int], bool]) -> list[int]:
        """``agents`` (id -> how its death was seen) are gone with no fault injected (:meth:`SwarmHealth.died`):
        each is taken as killed from ``step`` (the step under way) unless its part of it is ``done`` (then from
        ``step + 1``). The fault machinery is on from then (a run without faults is untouched until a node
        dies). Returns the agents recorded (not those already dead or lost); their events go out with the
        next :meth:`publish`."""
        return [i for i, why in agents.items()
                if self.health.died(i, step + 1 if done(i) else step, under_way=step, why=why)]

    def begin_realtime(self, step: int, master_id: int) -> list[int]:
        """Real time: apply the faults due at ``step`` (the master in force is ``master_id``, -1 = none) and
        note an old master that resumes after a freeze stepping down; returns the agents that do not act."""
        before = len(self.health.events)
        self.health.begin_step(step, master_id)
        for ev in self.health.events[before:]:
            if ev["kind"] == "resumed":
                self.resumed_s[int(ev["agent"])] = float(ev["t_s"])
                self.resumed_wall[int(ev["agent"])] = time.monotonic()
            if ev["kind"] == "resumed" and ev["agent"] in self.former_masters and ev["agent"] != master_id:
                self.health.event(step, "stepped_down", f"{agent_name(ev['agent'])} resumed, saw the newer term "
                                  f"({agent_name(master_id)}) and stepped down", agent=ev["agent"])
        return [i for i in range(self.n) if not self.health.acts(i)]

    def stale_after_resume(self, newest_t0: dict[int, float | None]) -> list[int]:
        """Real time: the resumed agents whose newest command trajectory (``newest_t0``: agent -> its stamp s,
        None = none) is from before their resumption. Their robots keep free-wheeling until the agent, running
        again, sends a command from after it: the trajectory held from before the freeze is seconds old, and
        its last sample (held past its end) would drive the robot out of the formation (measured: 62 mm)."""
        stale = []
        for i, since in sorted(self.resumed_s.items()):
            t0 = newest_t0.get(i)
            if t0 is None or t0 < since - 1e-9:
                stale.append(i)
        return stale

    def claim_seen(self, old: Term, new: Term, decided_s: float, last_heard_s: float | None) -> None:
        """Real time: the admission accepted ``new`` (term + 1, stamped ``decided_s``) after ``old``; record the
        failover. Silent since: the newest fault that hit the old master at or before the claim, else its
        last plan's stamp (``last_heard_s``, as the sim heard it), else the claim's own time."""
        hits = [float(e["t_s"]) for e in self.health.events
                if e["kind"] == "fault" and e.get("agent") == old.master_id and float(e["t_s"]) <= decided_s + 1e-9]
        since = hits[-1] if hits else (last_heard_s if last_heard_s is not None else decided_s)
        step = int(round(decided_s / self.params.dt))
        extra = {} if last_heard_s is None else {"last_heard_s": round(float(last_heard_s), 9)}
        record_failover(self.health, old, new, step, round(since, 9), round(decided_s, 9), round(decided_s, 9), **extra)
        self.former_masters.add(old.master_id)

    def publish(self, recorder_pub: Any) -> None:
        """Publish (and record, through ``recorder_pub(pub, msg)``) the events not sent yet."""
        for ev in self.health.events[self._sent:]:
            recorder_pub(self.pub, String(data=json.dumps(ev, sort_keys=True)))
        self._sent = len(self.health.events)

    def _on_applied(self, msg: String) -> None:
        try:
            self.applied.add(str(json.loads(msg.data)["applied"]))
        except (ValueError, KeyError, TypeError):
            self.node.get_logger().warning(f"ignoring a malformed {topics.FAULT_APPLIED}: {msg.data[:80]!r}")

    def holding(self) -> bool:
        """True while a fault due at this step has not been confirmed applied by the launcher."""
        if not self.hold:
            return False
        self.hold -= self.applied
        if self.hold and time.monotonic() - self._hold_since > FAULT_HOLD_TIMEOUT_S:
            self.node.get_logger().warning(f"fault: no confirmation of {', '.join(sorted(self.hold))} after "
                                           f"{FAULT_HOLD_TIMEOUT_S:.0f} s (is the launcher injecting it?); going on")
            self.hold.clear()
        return bool(self.hold)

    # --- the barrier's questions --------------------------------------------------------------
    def acts(self, agent_id: int) -> bool:
        return self.health.acts(agent_id)

    def planner_acts(self, planner: str) -> bool:
        """The planner in charge (``central`` or ``robot_<i>``) acts at this step."""
        if planner == CENTRAL:
            return not self.health.central_dead
        return self.health.acts(int(planner.rsplit("_", 1)[1]))

    def ack_from(self, planner: str) -> str:
        """Whose ack the barrier takes at this step: the claimant's while a claim is due, else the planner's."""
        return agent_name(self.claim.master_id) if self.claim is not None else planner

    def status_fields(self, step: int, lockstep: bool = True) -> dict[str, Any]:
        """``MissionStatus`` liveness fields; outside lockstep the sim keeps no barrier, so it reports no
        missed acks (in real time the agents judge the master from its plans' stamps themselves)."""
        h = self.health
        missed = self._missed[1] if self._missed[0] == step else missed_steps(h.planner_ack, step)
        if not lockstep:
            missed = 0
        return {"planner_missed": missed,
                "silent_agents": [i for i in range(self.n) if not h.acts(i)], "lost_agents": sorted(h.lost)}
