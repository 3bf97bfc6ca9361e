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
"""

from __future__ import annotations

import json
import time
from typing import Any

from rclpy.node import Node
from std_msgs.msg import String
from swarm_core.faults import parse_faults
from swarm_core.mission_faults import StepFaults, begin_fault_step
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
            if ev["kind"] == "fault" and ev.get("node"):
                self.hold.add(f"{ev['fault']['spec']}@{ev['step']}")
                self._hold_since = time.monotonic()
        if out.claim is not None:
            self.claim = out.claim
        return out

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
        missed acks (no failover in real time: a claim is then refused as ``master_alive``)."""
        h = self.health
        missed = self._missed[1] if self._missed[0] == step else missed_steps(h.planner_ack, step)
        if not lockstep:
            missed = 0
        return {"planner_missed": missed,
                "silent_agents": [i for i in range(self.n) if not h.acts(i)], "lost_agents": sorted(h.lost)}
