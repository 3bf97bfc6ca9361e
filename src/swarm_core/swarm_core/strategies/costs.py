"""What coordination costs: messages, bytes, rounds and the time they take (ROS-free).

Every strategy reports its traffic to one :class:`CommLedger`, in *stages*: a stage is a set of
messages that can travel at the same time (e.g. "every agent sends its scan to the master"); the
next stage needs the previous one's result. Nodes: agents ``0..N-1`` and the central node ``N``.

Latency model (``Params.msg_latency`` = tau, s): one message occupies the link of its sender and of
its receiver for tau; a node handles its messages one after another (one radio), different nodes
work in parallel. So a stage lasts ``tau * max_node(messages sent + received by that node)`` and a
decision's coordination time is the sum over its stages. tau = 0 (default) makes coordination free,
which is what the lockstep runs assume.

Message sizes (bytes) are the CDR sizes of the ROS messages that carry the data (header 24 B with a
short frame id); they are a model, written here once:
``scan_bytes(m)`` a LaserScan of m ranges with its pose, ``GOAL_BYTES`` a goal point,
``REGION_BYTES`` a VirtualRegion, ``STATE_BYTES`` one consensus state (id, round, x, y),
``FLAG_BYTES`` a one-bit decision flag with its header.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

HEADER_BYTES = 24
GOAL_BYTES = HEADER_BYTES + 16 + 8  # header, x y float64, seq
REGION_BYTES = HEADER_BYTES + 24 + 8 + 4  # header, centre + radius float64, seq, mode
STATE_BYTES = HEADER_BYTES + 8 + 16  # header, agent id + round, x y float64
FLAG_BYTES = HEADER_BYTES + 8  # header, agent id, bit
POSE_BYTES = 16


def consensus_bytes(n_agents: int, window: int) -> int:
    """A consensus message: :data:`STATE_BYTES` plus every agent's proposal mode (1 B each, flooded) and the
    stopping bits of the last ``window`` rounds (1 B per agent per round)."""
    return STATE_BYTES + int(n_agents) * (1 + int(window))


def scan_bytes(m: int) -> int:
    """A LaserScan of ``m`` float32 ranges (7 float32 fields, header) plus the sender's pose (x, y float64)."""
    return HEADER_BYTES + 28 + 4 * int(m) + 8 + POSE_BYTES


@dataclasses.dataclass
class Decision:
    """One coordinated decision: its kind, the rounds of message exchange it took and its time (s)."""

    kind: str  # "plan" | "load" | "start" | "step" (Phase 2) | "period" (centralized per-period traffic)
    step: int
    rounds: int
    coordination_s: float
    agreed: bool = True


class CommLedger:
    """Counts the coordination traffic of one mission (see the module docstring for the model).

    ``n_agents`` N; ``latency`` tau (s per message at a node). Per-node counters are arrays of
    length N + 1 (index N = the central node).
    """

    def __init__(self, n_agents: int, latency: float) -> None:
        self.n = int(n_agents)
        self.latency = float(latency)
        self.sent = np.zeros(self.n + 1, dtype=np.int64)  # messages sent per node
        self.sent_bytes = np.zeros(self.n + 1, dtype=np.int64)
        self.decisions: list[Decision] = []
        self._stage_time = 0.0

    @property
    def central(self) -> int:
        return self.n

    def stage(self, senders: np.ndarray, receivers: np.ndarray, nbytes: np.ndarray | int) -> float:
        """Record one stage of messages ``senders[k] -> receivers[k]`` of ``nbytes`` (scalar or per message);
        returns its duration ``tau * max_node(sent + received)`` (s) and adds it to the open decision."""
        s = np.asarray(senders, dtype=np.int64).reshape(-1)
        r = np.asarray(receivers, dtype=np.int64).reshape(-1)
        if s.size == 0:
            return 0.0
        b = np.broadcast_to(np.asarray(nbytes, dtype=np.int64), s.shape)
        np.add.at(self.sent, s, 1)
        np.add.at(self.sent_bytes, s, b)
        load = np.bincount(s, minlength=self.n + 1) + np.bincount(r, minlength=self.n + 1)
        t = self.latency * float(load.max())
        self._stage_time += t
        return t

    def gather(self, hub: int, members: np.ndarray, nbytes: int) -> float:
        """Every node of ``members`` sends one message of ``nbytes`` to ``hub``."""
        m = np.asarray([i for i in np.asarray(members).reshape(-1) if i != hub], dtype=np.int64)
        return self.stage(m, np.full(m.size, hub), nbytes)

    def scatter(self, hub: int, members: np.ndarray, nbytes: int) -> float:
        """``hub`` sends one message of ``nbytes`` to every node of ``members`` (unicast)."""
        m = np.asarray([i for i in np.asarray(members).reshape(-1) if i != hub], dtype=np.int64)
        return self.stage(np.full(m.size, hub), m, nbytes)

    def exchange(self, adjacency: np.ndarray, nbytes: np.ndarray | int) -> float:
        """One round over a communication graph: every agent sends one message to each neighbour.

        ``adjacency`` ``(N, N)`` bool, symmetric, no self loops; ``nbytes`` scalar or ``(N,)`` per sender.
        """
        i, j = np.nonzero(np.asarray(adjacency, dtype=bool))
        b: np.ndarray | int = nbytes if isinstance(nbytes, int) else np.asarray(nbytes, dtype=np.int64)[i]
        return self.stage(i, j, b)

    def close(self, kind: str, step: int, rounds: int, agreed: bool = True) -> Decision:
        """Close the open decision (the stages recorded since the last close) and return it."""
        d = Decision(kind=kind, step=int(step), rounds=int(rounds), coordination_s=self._stage_time, agreed=agreed)
        self._stage_time = 0.0
        self.decisions.append(d)
        return d

    def delay_steps(self, decision: Decision, dt: float) -> int:
        """Whole control steps (dt s) the decision's coordination adds before it takes effect: ceil(C / dt)."""
        return int(math.ceil(decision.coordination_s / dt - 1e-9)) if decision.coordination_s > 0 else 0

    def summary(self, duration_s: float) -> dict[str, Any]:
        """The figures of summary.json's ``coordination`` block over a mission of ``duration_s`` s."""
        n, dur = self.n, max(float(duration_s), 1e-12)
        kinds: dict[str, list[Decision]] = {}
        for d in self.decisions:
            kinds.setdefault(d.kind, []).append(d)
        per_kind = {}
        for kind, ds in kinds.items():
            rounds = np.array([d.rounds for d in ds], dtype=float)
            times = np.array([d.coordination_s for d in ds])
            per_kind[kind] = {"count": len(ds), "rounds_mean": float(rounds.mean()), "rounds_max": int(rounds.max()),
                              "coordination_s_mean": float(times.mean()), "coordination_s_max": float(times.max()),
                              "not_agreed": int(sum(not d.agreed for d in ds))}
        total_coord = float(sum(d.coordination_s for d in self.decisions if d.kind != "period"))
        return {
            "msg_latency_s": self.latency,
            "messages": int(self.sent.sum()),
            "bytes": int(self.sent_bytes.sum()),
            "messages_per_agent_per_s": float(self.sent.sum()) / n / dur,
            "bytes_per_agent_per_s": float(self.sent_bytes.sum()) / n / dur,
            "central_messages": int(self.sent[n]),
            "max_node_messages_per_s": float(self.sent.max()) / dur,
            "decisions": per_kind,
            "coordination_time_s": total_coord,
        }
