"""The decentralized strategy's transport for one agent (strategy ``decentralized``, lockstep; README "Baselines").

The rules are :class:`swarm_core.strategies.decentralized_agent.DecentralizedAgent`'s; this class
moves its messages. Every agent publishes ``/robot_<i>/flood`` (swarm_msgs/NeighbourFlood: Phase 1
floods and the Phase 2 scan round), ``/robot_<i>/consensus`` (swarm_msgs/ConsensusState) and
``/robot_<i>/decision`` (swarm_msgs/AgentDecision, its step ack) and subscribes to every other agent's
flood and consensus topics (NEIGHBOUR_QOS), taking a message only when it names this agent in ``to``
(the sender's neighbours in the step's graph). Step k, after the node has commanded: the agent starts
the step's exchange; each round it publishes its message (if it has one), waits for the messages of
the round from the neighbours the rules name, hands them over, and so on; when the exchange is over it
publishes its decision of step k. world_sim's barrier waits for the N decisions, so the step is held
while the rounds run.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from rclpy.node import Node

from swarm_core.roles import AgentBrain
from swarm_core.scenario import Scenario
from swarm_core.strategies.decentralized_agent import DecentralizedAgent
from swarm_core.vocabulary import REGION_MODES, region_mode_code
from swarm_msgs.msg import AgentDecision, ConsensusState, NeighbourFlood
from swarm_ros import convert, topics
from swarm_ros.qos import AGENT_GOAL_QOS, NEIGHBOUR_QOS

#: ConsensusState.modes entry of an agent whose proposal mode is not known yet.
UNKNOWN_MODE = 255


def _point(v: np.ndarray) -> Any:
    from geometry_msgs.msg import Point  # noqa: PLC0415

    return Point(x=float(v[0]), y=float(v[1]), z=0.0)


def flood_to_msg(step: int, stamp_ns: int, agent_id: int, kind: str, rnd: int, to: list[int],
                 payload: dict[int, Any]) -> NeighbourFlood:
    """A round's payload (input id -> (pose, ranges) or flag) as swarm_msgs/NeighbourFlood."""
    msg = NeighbourFlood(header=convert.header(convert.ns_to_stamp(stamp_ns)), step=int(step), agent_id=int(agent_id),
                         kind=kind, round=int(rnd), to=[int(j) for j in to])
    ids = sorted(payload)
    msg.ids = [int(j) for j in ids]
    if kind in ("plan", "scan"):
        msg.poses = [float(c) for j in ids for c in payload[j][0]]
        msg.ranges = [float(r) for j in ids for r in payload[j][1]]
    else:
        msg.flags = [bool(payload[j]) for j in ids]
    return msg


def msg_to_flood(msg: NeighbourFlood, m: int) -> dict[int, Any]:
    """swarm_msgs/NeighbourFlood -> the payload :meth:`DecentralizedAgent.receive` takes (``m`` ranges per scan)."""
    ids = [int(j) for j in msg.ids]
    if msg.kind in ("plan", "scan"):
        poses = np.asarray(msg.poses, dtype=np.float64).reshape(len(ids), 2)
        ranges = np.asarray(msg.ranges, dtype=np.float64).reshape(len(ids), m)
        return {j: (poses[k].copy(), ranges[k].copy()) for k, j in enumerate(ids)}
    return {j: bool(f) for j, f in zip(ids, msg.flags)}


def consensus_to_msg(step: int, stamp_ns: int, agent_id: int, rnd: int, to: list[int], payload: dict[str, Any],
                     n: int) -> ConsensusState:
    """A consensus round's payload as swarm_msgs/ConsensusState."""
    msg = ConsensusState(header=convert.header(convert.ns_to_stamp(stamp_ns)), step=int(step), agent_id=int(agent_id),
                         round=int(rnd), to=[int(j) for j in to], x=float(payload["x"][0]), y=float(payload["x"][1]))
    modes = [UNKNOWN_MODE] * n
    for j, mode in payload["modes"].items():
        modes[int(j)] = region_mode_code(mode)
    msg.modes = modes
    rounds = sorted(payload["agree"])
    first = rounds[0] if rounds else 0
    rows = []
    for q in range(first, (rounds[-1] + 1) if rounds else 0):
        ids = payload["agree"].get(q, set())
        rows += [1 if j in ids else 0 for j in range(n)]
    msg.agree_first_round = int(first)
    msg.agree = rows
    return msg


def msg_to_consensus(msg: ConsensusState, n: int) -> dict[str, Any]:
    """swarm_msgs/ConsensusState -> the payload :meth:`DecentralizedAgent.receive` takes."""
    modes = {j: REGION_MODES[int(c)] for j, c in enumerate(msg.modes) if int(c) != UNKNOWN_MODE}
    bits = np.asarray(msg.agree, dtype=np.uint8).reshape(-1, n) if len(msg.agree) else np.zeros((0, n), dtype=np.uint8)
    agree = {int(msg.agree_first_round) + q: set(np.flatnonzero(row).tolist()) for q, row in enumerate(bits)}
    return {"round": int(msg.round), "x": np.array([msg.x, msg.y], dtype=np.float64), "modes": modes, "agree": agree}


class DecentralRole:
    """Moves one :class:`DecentralizedAgent`'s messages over ROS (module docstring)."""

    def __init__(self, node: Node, scenario: Scenario, seed: int, agent_id: int, brain: AgentBrain,
                 on_done: Callable[[int], None]) -> None:
        self.node = node
        self.n = int(scenario.n_agents)
        self.m = int(scenario.params.m)
        self.agent_id = int(agent_id)
        self.agent = DecentralizedAgent(scenario, seed, agent_id, brain)
        self.on_done = on_done
        self._flood_pub = node.create_publisher(NeighbourFlood, topics.flood_topic(agent_id), NEIGHBOUR_QOS)
        self._cons_pub = node.create_publisher(ConsensusState, topics.consensus_topic(agent_id), NEIGHBOUR_QOS)
        self._decision_pub = node.create_publisher(AgentDecision, topics.decision_topic(agent_id), AGENT_GOAL_QOS)
        self.subs = []
        for j in range(self.n):
            if j != self.agent_id:
                self.subs.append(node.create_subscription(NeighbourFlood, topics.flood_topic(j), self._on_flood,
                                                          NEIGHBOUR_QOS))
                self.subs.append(node.create_subscription(ConsensusState, topics.consensus_topic(j),
                                                          self._on_consensus, NEIGHBOUR_QOS))
        #: (step, stage, round) -> {sender: payload}: rounds that arrived, the current one or ahead of it
        self._inbox: dict[tuple[int, str, int], dict[int, Any]] = {}
        self.step = -1
        self.stamp_ns = 0
        self._sent_round: tuple[str, int] | None = None
        self.busy = False

    def destroy(self) -> None:
        for sub in self.subs:
            self.node.destroy_subscription(sub)
        for pub in (self._flood_pub, self._cons_pub, self._decision_pub):
            self.node.destroy_publisher(pub)

    def _on_flood(self, msg: NeighbourFlood) -> None:
        if self.agent_id in msg.to and int(msg.step) >= self.step:
            self._inbox.setdefault((int(msg.step), str(msg.kind), int(msg.round)), {})[int(msg.agent_id)] = \
                msg_to_flood(msg, self.m)
            self._pump()

    def _on_consensus(self, msg: ConsensusState) -> None:
        if self.agent_id in msg.to and int(msg.step) >= self.step:
            self._inbox.setdefault((int(msg.step), "consensus", int(msg.round)), {})[int(msg.agent_id)] = \
                msg_to_consensus(msg, self.n)
            self._pump()

    def on_step(self, step: int, stamp_ns: int, positions: np.ndarray, ranges: np.ndarray, distance: float) -> None:
        """The node has commanded in step ``step``: run the step's exchange, then publish the decision."""
        self.step, self.stamp_ns, self.busy, self._sent_round = int(step), int(stamp_ns), True, None
        for key in [key for key in self._inbox if key[0] < self.step]:
            del self._inbox[key]
        self.agent.begin(step, positions, ranges, distance)
        self._pump()

    def waits(self) -> list[str]:
        """What the step under way waits for (one phrase; empty when idle)."""
        if not self.busy or self.agent.done:
            return []
        have = self._inbox.get((self.step, self.agent.stage, self.agent.round), {})
        missing = [j for j in self.agent.senders() if j not in have]
        return [f"the {self.agent.stage} round {self.agent.round} of step {self.step} from "
                f"{', '.join(topics.robot_ns(j) for j in missing)}"] if missing else []

    def _pump(self) -> None:
        a = self.agent
        while self.busy and not a.done:
            key = (a.stage, a.round)
            if self._sent_round != key:
                self._sent_round = key
                out = a.outgoing()
                if out is not None:
                    stage, rnd, payload, to = out
                    if stage == "consensus":
                        self._cons_pub.publish(consensus_to_msg(self.step, self.stamp_ns, self.agent_id, rnd, to,
                                                                payload, self.n))
                    else:
                        self._flood_pub.publish(flood_to_msg(self.step, self.stamp_ns, self.agent_id, stage, rnd, to,
                                                             payload))
            have = self._inbox.get((self.step, a.stage, a.round), {})
            senders = a.senders()
            if any(j not in have for j in senders):
                return  # the callbacks pump again
            self._inbox.pop((self.step, a.stage, a.round), None)
            a.receive({j: have[j] for j in senders})
        if self.busy and a.done:
            self.busy = False
            self._publish_decision()
            self.on_done(self.step)

    def _publish_decision(self) -> None:
        o = self.agent.outcome()
        msg = AgentDecision(header=convert.header(convert.ns_to_stamp(self.stamp_ns)), step=self.step,
                            agent_id=self.agent_id, goals_seq=o.goals_seq, load_seq=o.load_seq,
                            master_term=o.master_term, region_seq=o.region_seq,
                            region_mode=region_mode_code(o.region_mode) if o.region_mode else 0,
                            center=_point(o.center), goal=_point(o.goal), plan_center=_point(o.plan_center),
                            messages=int(o.messages), failure=o.failure)
        self._decision_pub.publish(msg)


__all__ = ["DecentralRole", "flood_to_msg", "msg_to_flood", "consensus_to_msg", "msg_to_consensus", "UNKNOWN_MODE"]
