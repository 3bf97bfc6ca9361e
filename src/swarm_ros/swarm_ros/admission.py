"""The gate every command message passes before a node acts on it (issue 11 part 5, ROS glue).

:class:`Admission` sits between a node's subscriptions to ``/swarm/master``, ``/swarm/region``,
``/swarm/goals``, ``/swarm/load`` (and, in world_sim, ``/swarm/step_ack``, whose ``node`` must be
its writer: :func:`swarm_core.admission.accept_ack`) and its handlers. For each sample it

1. finds the sample's DDS writer (:class:`swarm_ros.writer_tap.WriterTap`, the GID of the message
   info) and its node in the ROS graph (``get_publishers_info_by_topic``: GID -> node name and
   namespace -> :func:`swarm_core.admission.publisher_identity`); a sample whose writer is not
   known yet waits (in arrival order, every sample behind it too) up to :data:`IDENTIFY_TIMEOUT_S`;
2. with a swarm key, checks its signature (:mod:`swarm_core.signing` over :func:`canonical_bytes`);
3. decodes and validates it (``swarm_ros.convert``);
4. applies :func:`swarm_core.admission.accept_designation` / :func:`~swarm_core.admission.accept_plan`
   against what it has accepted so far (the highest term, the last seq of each plan kind).

Accepted samples go to the handler; a sample already decided (the same bytes again) is dropped;
a region planned under a term above the designation held is deferred (``Verdict.DEFER``) and judged
again each time a designation is taken, or rejected as ``term_gap`` after :data:`DEFER_TIMEOUT_S`;
a rejected one is logged once (warning) and handed to ``on_reject`` (the world sim publishes it on
``/swarm/rejections``, which its recorder writes). The rules are ROS-free and in
``swarm_core.admission``; this module only gathers their inputs.
"""

from __future__ import annotations

import array
import functools
import hashlib
import json
import time
from collections import deque
from typing import Any, Callable, Iterable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.timer import Timer
from swarm_core import admission as rules
from swarm_core import signing
from swarm_core.errors import ConfigError
from swarm_core.protocol import Term, master_heard_s, missed_steps
from swarm_msgs.msg import GoalAssignment, MasterDesignation, ObjectLoad, StepAck, VirtualRegion

from swarm_ros import convert, topics
from swarm_ros.writer_tap import WriterTap

#: The command topics and their types.
COMMAND_TYPES: dict[str, Any] = {topics.MASTER: MasterDesignation, topics.REGION: VirtualRegion,
                                 topics.GOALS: GoalAssignment, topics.LOAD: ObjectLoad, topics.STEP_ACK: StepAck}
#: Plan kind (swarm_core.admission.PLAN_KINDS) of each plan topic.
PLAN_KIND = {topics.REGION: "region", topics.GOALS: "goals", topics.LOAD: "load"}
_NUMBER = {topics.MASTER: "term", topics.STEP_ACK: "step"}
#: The node name rmw gives an endpoint whose participant's node list has not arrived yet (rmw_dds_common).
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"

#: Wall s a sample may wait for its writer to appear in the graph before it is rejected as unknown.
IDENTIFY_TIMEOUT_S = 2.0
#: Wall s a deferred plan (planned under a term above the one held) waits for that term's designation
#: before it is rejected as ``term_gap``; the designation is sent just before the plan, so it is ms behind.
DEFER_TIMEOUT_S = 2.0
#: Deferred plans kept at most (the oldest is rejected beyond): a flood of plans of unknown terms stays bounded.
DEFER_MAX = 64
#: Wall s between retries while a sample waits for its writer.
RETRY_PERIOD_S = 0.005
#: Master liveness timeout (sim s) when the node passes none (``Params.master_timeout``'s default).
DEFAULT_MASTER_TIMEOUT_S = 0.3

#: on_reject(topic, publisher identity or None, decision, term/seq or 0, sha256 hex of the CDR)
RejectHook = Callable[[str, "str | None", rules.Decision, int, str], None]


def _canonical(value: Any) -> Any:
    if hasattr(value, "get_fields_and_field_types"):
        return [_canonical(getattr(value, f)) for f in value.get_fields_and_field_types()]
    if isinstance(value, (bytes, bytearray)):
        return value.hex()
    if isinstance(value, (list, tuple, array.array)) or hasattr(value, "tolist"):
        return [_canonical(v) for v in (value.tolist() if hasattr(value, "tolist") else value)]
    return value  # bool, int, float (json writes repr: exact), str


def canonical_bytes(msg: Any) -> bytes:
    """The signed content of ``msg``: its fields in definition order, recursively, without the top-level
    ``signature``, as compact JSON (floats by ``repr``, exact; sequences as lists).

    Not the CDR: Fast CDR leaves padding bytes uninitialised (two serialisations of one
    VirtualRegion differed in the 3 bytes after its empty frame_id), so CDR bytes cannot be signed.
    """
    fields = [f for f in msg.get_fields_and_field_types() if f != "signature"]
    return json.dumps([_canonical(getattr(msg, f)) for f in fields], separators=(",", ":"),
                      ensure_ascii=False).encode("utf-8")


def sign_message(msg: Any, topic: str, key: bytes | None) -> Any:
    """Set ``msg.signature`` to the HMAC of :func:`canonical_bytes` on ``topic`` under ``key`` (no-op
    without a key); returns ``msg``."""
    if key is not None:
        msg.signature = array.array("B", signing.sign(key, topic, canonical_bytes(msg)))
    return msg


def signature_valid(msg: Any, topic: str, key: bytes) -> bool:
    """True when ``msg.signature`` is the HMAC of ``msg``'s :func:`canonical_bytes` on ``topic`` under ``key``."""
    return signing.verify(key, topic, canonical_bytes(msg), bytes(msg.signature))


def load_swarm_key(node: Node) -> bytes | None:
    """Declare ``swarm_key_file`` (str, default "" = no signing) and read the key; ConfigError when bad."""
    path = str(node.declare_parameter("swarm_key_file", "").value)
    return signing.load_key(path, field="swarm_key_file") if path else None


@functools.lru_cache(maxsize=16)
def _decoded(data: bytes, msg_type: Any) -> Any:
    """``deserialize_message(data, msg_type)``, once per process for the same bytes: an agent group's members each
    admit the same plan sample (at N = 1000 a GoalAssignment of 1000 goals, decoded by each of 100 members, was
    most of a group's time). The message is shared: readers only, nobody writes into it."""
    return deserialize_message(data, msg_type)


@functools.lru_cache(maxsize=16)
def _signed(data: bytes, topic: str, key: bytes) -> bool:
    """:func:`signature_valid` of the sample ``data`` on ``topic`` under ``key``, once per process for the same bytes
    (the HMAC runs over the JSON of the whole message: 1000 goals at N = 1000, for each member of a group)."""
    return signature_valid(_decoded(data, COMMAND_TYPES[topic]), topic, key)


class Admission:
    """Per node: the acceptance state and the gate of its command subscriptions (module docstring).

    ``n_agents`` N; ``key`` the swarm key (None: no signing); ``on_reject`` see :data:`RejectHook`;
    ``lost``: the agent ids this node knows to be lost (default none); ``master_timeout_s`` sim s;
    ``dt`` s (the lockstep step). Liveness is lockstep by default, in sim time
    (:func:`swarm_core.protocol.silent`): the node calls :meth:`heard_master` with the last step the
    master in force acked, and a claim stamped at step k finds the master silent for
    ``missed_steps(last, k) dt``. With ``realtime`` the master is heard at the stamps of what this gate
    accepts from it (its designation, the Phase 2 regions of its term:
    :func:`swarm_core.protocol.master_heard_s`), and a claim stamped t finds it silent for
    ``t - heard`` (:meth:`master_silent_s`). ``central_plans``: the centralized strategy's rules (its
    Phase 2 start names no master, so :attr:`held` stays None).
    """

    def __init__(self, node: Node, n_agents: int, key: bytes | None = None, on_reject: RejectHook | None = None,
                 lost: Callable[[], Iterable[int]] | None = None,
                 master_timeout_s: float = DEFAULT_MASTER_TIMEOUT_S, dt: float = 0.05,
                 realtime: bool = False, central_plans: bool = False) -> None:
        self.node = node
        #: strategy centralized: no master, every plan from the central node (swarm_core.admission)
        self.central_plans = bool(central_plans)
        self.n_agents = int(n_agents)
        self.key = key
        self.on_reject = on_reject
        self.lost = lost
        self.master_timeout_s = float(master_timeout_s)
        self.held: Term | None = None  # highest accepted designation
        self.last_seq = {kind: 0 for kind in rules.PLAN_KINDS}
        self.rejected = 0
        self._taps: dict[str, WriterTap] = {}
        self._decided: dict[str, set[str]] = {}
        self._names: dict[bytes, str] = {}
        self._queue: deque[tuple[str, bytes, Callable[[Any], None], float]] = deque()
        #: plans of a term above the one held (swarm_core.admission Verdict.DEFER), in arrival order:
        #: (topic, data, deliver, publisher, digest, wall s deferred)
        self._deferred: deque[tuple[str, bytes, Callable[[Any], None], str | None, str, float]] = deque()
        self._timer: Timer | None = None
        self.dt = float(dt)
        self._master_heard: int | None = None  # last step the master in force acked
        self.realtime = bool(realtime)
        self._master_heard_s: float | None = None  # real time: when the master in force was last heard (sim s)
        self._designated_s = 0.0  # real time: the stamp (sim s) of the designation in force
        self._plan_stamps_s: deque[float] = deque(maxlen=64)  # real time: its newest plans' stamps (sim s)

    # --- set-up ------------------------------------------------------------------------------------

    def watch(self, topic: str, qos: QoSProfile) -> None:
        """Start identifying the writers of ``topic`` (one of :data:`COMMAND_TYPES`) with QoS ``qos``
        (the node's own subscription's, so the tap gets the same samples)."""
        if topic not in COMMAND_TYPES:
            raise ValueError(f"{topic} is not a command topic ({', '.join(COMMAND_TYPES)})")
        if topic not in self._taps:
            self._taps[topic] = WriterTap(self.node, COMMAND_TYPES[topic], topic, qos)
            self._decided[topic] = set()

    def destroy(self) -> None:
        """Release the taps and the retry timer (before the node is destroyed)."""
        self._cancel_timer()
        for tap in self._taps.values():
            tap.destroy()
        self._taps.clear()

    def heard_master(self, step: int) -> None:
        """The master of the term in force acked step ``step`` (lockstep liveness, sim time)."""
        self._master_heard = int(step) if self._master_heard is None else max(self._master_heard, int(step))

    def master_silent_s(self, now_s: float) -> float | None:
        """Real time: sim s since the master in force was last heard, at ``now_s`` (None before any term)."""
        if self._master_heard_s is None:
            return None
        # heard *up to* now_s: a plan stamped after a claim (an old master that resumed and planned before it took
        # the claim) does not make the claimant's timeout wrong
        return float(now_s) - master_heard_s(self._designated_s, [t for t in self._plan_stamps_s if t <= now_s])

    @property
    def master_heard_at_s(self) -> float | None:
        """Real time: when the master in force was last heard (sim s; None before any term)."""
        return self._master_heard_s

    def _step_of(self, stamp: Any) -> int:
        return int(round(convert.stamp_to_ns(stamp) / (self.dt * 1e9)))

    # --- the gate ----------------------------------------------------------------------------------

    def admit(self, topic: str, data: bytes, deliver: Callable[[Any], None]) -> None:
        """Decide the sample ``data`` (CDR) of ``topic``: ``deliver(msg)`` when accepted (now or, when its
        writer is not identified yet, later, in arrival order)."""
        self._queue.append((topic, bytes(data), deliver, time.monotonic()))
        self._run_queue()

    def _run_queue(self) -> None:
        while self._queue:
            topic, data, deliver, since = self._queue[0]
            publisher = self._identify(topic, data)
            if publisher is None and time.monotonic() - since < IDENTIFY_TIMEOUT_S:
                self._ensure_timer()
                return
            self._queue.popleft()
            self._decide(topic, data, deliver, publisher)
        self._expire_deferred()
        if not self._deferred:
            self._cancel_timer()

    def _identify(self, topic: str, data: bytes) -> str | None:
        tap = self._taps.get(topic)
        if tap is None:
            raise ValueError(f"{topic}: Admission.watch() it first")
        gid = tap.writer_of(data)
        if gid is None:
            return None
        if gid not in self._names:
            for info in self.node.get_publishers_info_by_topic(topic):
                if info.node_name == UNKNOWN_NODE_NAME:
                    continue  # endpoint discovered, its node's name not yet (rmw placeholder): not identified
                self._names[bytes(info.endpoint_gid)[:len(gid)]] = rules.publisher_identity(info.node_namespace,
                                                                                            info.node_name)
        name = self._names.get(gid)
        if name is None:
            tap.unread(data, gid)  # not in the graph yet: keep it for the next try
        return name

    def _decide(self, topic: str, data: bytes, deliver: Callable[[Any], None], publisher: str | None) -> None:
        digest = hashlib.sha256(data).hexdigest()
        if digest in self._decided[topic]:
            return  # the same sample again (latched re-delivery): decided once
        self._decided[topic].add(digest)
        msg, number, decision = self._judge(topic, data, publisher)
        if decision.deferred:
            self._deferred.append((topic, data, deliver, publisher, digest, time.monotonic()))
            while len(self._deferred) > DEFER_MAX:
                self._settle_deferred(self._deferred.popleft(), final=True)
            self._ensure_timer()
            return
        self._settle(topic, msg, number, decision, deliver, publisher, digest)
        if decision.accepted and topic == topics.MASTER:
            self._judge_deferred()

    def _settle(self, topic: str, msg: Any, number: int, decision: rules.Decision, deliver: Callable[[Any], None],
                publisher: str | None, digest: str) -> None:
        if decision.accepted:
            self._record(topic, msg)
            deliver(msg)
        elif decision.rejected or decision.deferred:  # a deferred one settled for good: its term never came
            self.rejected += 1
            self.node.get_logger().warning(
                f"rejected {topic} {_NUMBER.get(topic, 'seq')} {number} from "
                f"{publisher or 'an unidentified writer'}: {decision.reason} ({decision.detail})")
            if self.on_reject is not None:
                self.on_reject(topic, publisher, decision, number, digest)

    def _settle_deferred(self, item: tuple[str, bytes, Callable[[Any], None], str | None, str, float],
                         final: bool) -> bool:
        """Judge one deferred plan again; True when it is settled (accepted or rejected). ``final``: its wait
        is over, so a plan still ahead of the designations held is rejected (``term_gap``)."""
        topic, data, deliver, publisher, digest, _since = item
        msg, number, decision = self._judge(topic, data, publisher)
        if decision.deferred and not final:
            return False
        self._settle(topic, msg, number, decision, deliver, publisher, digest)
        return True

    def _judge_deferred(self) -> None:
        """A designation was taken: judge the deferred plans again, in arrival order."""
        waiting, self._deferred = self._deferred, deque()
        for item in waiting:
            if not self._settle_deferred(item, final=False):
                self._deferred.append(item)

    def _expire_deferred(self) -> None:
        now = time.monotonic()
        while self._deferred and now - self._deferred[0][5] >= DEFER_TIMEOUT_S:
            self._settle_deferred(self._deferred.popleft(), final=True)

    def _judge(self, topic: str, data: bytes, publisher: str | None) -> tuple[Any, int, rules.Decision]:
        try:
            msg = _decoded(bytes(data), COMMAND_TYPES[topic])
        except Exception as exc:  # noqa: BLE001 - rclpy raises several types for bad CDR
            return None, 0, rules.Decision(rules.Verdict.REJECT, "malformed", f"does not decode ({exc})")
        if topic == topics.STEP_ACK:  # not signed: only the writer is checked
            return msg, int(msg.step), rules.accept_ack(str(msg.node), int(msg.step), publisher)
        number = int(msg.term if topic == topics.MASTER else msg.seq)
        if self.key is not None:
            verdict = rules.signature_decision(True, bytes(msg.signature), _signed(bytes(data), topic, self.key))
            if verdict is not None:
                return msg, number, verdict
        try:
            if topic == topics.REGION:
                convert.msg_to_region(msg)
            elif topic == topics.GOALS:
                convert.goal_msg_to_plan(msg, self.n_agents)
        except ConfigError as exc:
            return msg, number, rules.Decision(rules.Verdict.REJECT, "malformed", str(exc))
        if topic == topics.MASTER:
            if self.realtime:
                silent = self.master_silent_s(convert.stamp_to_ns(msg.header.stamp) * 1e-9)
            else:
                silent = None if self._master_heard is None else \
                    missed_steps(self._master_heard, self._step_of(msg.header.stamp)) * self.dt
            lost = () if self.lost is None else list(self.lost())
            return msg, number, rules.accept_designation(number, int(msg.master_id), publisher, self.held,
                                                         self.n_agents, lost, silent, self.master_timeout_s,
                                                         central_plans=self.central_plans)
        kind = PLAN_KIND[topic]
        planner = int(msg.planner_id) if topic == topics.REGION else -1
        term = int(msg.term) if topic == topics.REGION else 0
        return msg, number, rules.accept_plan(kind, number, planner, publisher, self.held, self.last_seq[kind], term,
                                              central_plans=self.central_plans)

    def _record(self, topic: str, msg: Any) -> None:
        if topic == topics.STEP_ACK:
            return
        if topic == topics.MASTER and self.central_plans:
            return  # Phase 2 starts with no master: nothing to hold, no master liveness to follow
        if topic == topics.MASTER:
            self.held = Term(number=int(msg.term), master_id=int(msg.master_id), decided_step=0,
                             reason=str(msg.reason))
            self._master_heard = self._step_of(msg.header.stamp)  # a new term counts as heard when decided
            self._designated_s = convert.stamp_to_ns(msg.header.stamp) * 1e-9
            self._plan_stamps_s.clear()
            self._master_heard_s = master_heard_s(self._designated_s)
        else:
            kind = PLAN_KIND[topic]
            self.last_seq[kind] = max(self.last_seq[kind], int(msg.seq))
            if topic == topics.REGION and int(msg.seq) >= 2 and self._master_heard_s is not None:
                # a Phase 2 plan of the term in force (accept_plan checked planner and term): the master is heard
                self._plan_stamps_s.append(convert.stamp_to_ns(msg.header.stamp) * 1e-9)
                self._master_heard_s = master_heard_s(self._master_heard_s, [self._plan_stamps_s[-1]])

    # --- retry timer -------------------------------------------------------------------------------

    def _ensure_timer(self) -> None:
        if self._timer is None:
            self._timer = self.node.create_timer(RETRY_PERIOD_S, self._run_queue,
                                                 clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _cancel_timer(self) -> None:
        if self._timer is not None:
            self.node.destroy_timer(self._timer)
            self._timer = None
