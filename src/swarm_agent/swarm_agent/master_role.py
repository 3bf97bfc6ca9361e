"""The Phase 2 master role, a component an agent node creates and destroys as designations change.

The paper's master agent receives every agent's range readings (star topology), fits the next
virtual circle towards the target T and tells the swarm its centre (Sec. III end, Sec. IV). Here
that is :class:`MasterRole`: it subscribes to every other agent's ``/robot_<j>/scan`` (the node hands
it its own scan directly), fuses the scans of one step into world points (Eqs. 3-5, each scan with
that agent's pose at the scan's stamp), runs :class:`swarm_core.roles.MasterPlanner` on the
protocol's schedule (:meth:`swarm_core.protocol.Schedule.master_plans`, the headless mission's),
publishes ``/swarm/region`` (seq increasing) and then ``/swarm/step_ack`` for every step it is in
charge.

Because the role owns its subscriptions and publishers, a later designation (higher term) naming
another agent simply destroys it here and creates it there: master failover needs no other change.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import LaserScan, PointCloud2
from swarm_core.errors import ConfigError
from swarm_core.params import Params
from swarm_core.protocol import Schedule
from swarm_core.roles import MasterPlanner
from swarm_core.vocabulary import RegionResult, agent_name
from swarm_msgs.msg import AgentBatch, StepAck, VirtualRegion

from swarm_ros import convert, topics
from swarm_ros.admission import sign_message
from swarm_ros.batch import BatchedInputs, StepBatcher
from swarm_ros.matched import MatchGate
from swarm_ros.qos import ACK_QOS, BATCH_SCAN_QOS, LATCHED_QOS, MAP_DELTA_QOS, SENSOR_QOS
from swarm_ros.step_cache import StepCache


class MasterRole:
    """Master duties of agent ``agent_id`` for designation ``term`` (see module docstring)."""

    def __init__(self, node: Node, agent_id: int, n_agents: int, params: Params, term: int,
                 bounds: np.ndarray | None = None, key: bytes | None = None, batch: int = 0,
                 batcher: StepBatcher | None = None) -> None:
        """``batch``: the run's ``agent_batch`` K (0: per-agent scan topics); ``batcher``: the StepBatcher of the
        agent's own group process, whose scans the role takes in-process (:class:`swarm_ros.batch.BatchedInputs`)."""
        self.node = node
        self.key = key  # swarm key: regions are signed with it (swarm_core.signing), None = unsigned
        self.agent_id = int(agent_id)
        self.n_agents = int(n_agents)
        self.params = params
        self.schedule = Schedule.of(params)
        self.term = int(term)
        self.bounds = bounds
        self.planner: MasterPlanner | None = None
        self.first_step: int | None = None
        self.region_seq = 0  # latest VirtualRegion.seq published by this role (0 = none)
        self.last_region: RegionResult | None = None
        self._scans: StepCache = StepCache()  # stamp ns -> {agent id -> scan}
        #: (step, stamp ns, positions, region mode in force, distance to target) of the step to finish
        self._pending: tuple[int, int, np.ndarray, str | None, float] | None = None
        self._acked_step = -1
        self._last_plan_ns: int | None = None  # real time: stamp of the last plan (on the grid)
        self._first_plan_ns: int | None = None  # real time: stamp of the term's first plan, the grid's origin
        #: the other agents' scans, per agent or in their groups' batches (swarm_ros.batch)
        self._scan_in = BatchedInputs(node, "scan", self.n_agents, [j for j in range(self.n_agents) if j != self.agent_id],
                                      batch, self._on_scan_cdr, SENSOR_QOS, BATCH_SCAN_QOS, LaserScan, AgentBatch,
                                      local=batcher)
        self._region_pub = node.create_publisher(VirtualRegion, topics.REGION, LATCHED_QOS)
        self._delta_pub = node.create_publisher(PointCloud2, topics.MAP_DELTA, MAP_DELTA_QOS)
        self._acting: list[int] = list(range(self.n_agents))  # the agents whose scans the step fuses
        self._claim_ack: tuple[int, int] | None = None  # (step, stamp ns): a successor's ack of its claim step
        self._timed_acks: list[tuple[int, int]] = []  # timed plans: (step, stamp ns) to ack once the writer matched
        self._ack_pub = node.create_publisher(StepAck, topics.STEP_ACK, ACK_QOS)
        # the ack is volatile: hold the first one until our writer has matched the sim's reader
        self._ack_gate = MatchGate(node, self._ack_pub)
        self._ack_gate.when_ready(self.try_finish)
        # real time: the first plan of the term waits until the new region writer has matched every reader,
        # else an agent that has not discovered it yet holds the plan back (admission) and switches late
        self._region_gate = MatchGate(node, self._region_pub)

    # --- life cycle ---------------------------------------------------------------------------

    @property
    def active(self) -> bool:
        """True once the designation is in force (a region to start from has been handed over)."""
        return self.planner is not None

    def activate(self, first_region: RegionResult, first_step: int, map_points: np.ndarray | None) -> None:
        """Start planning from ``first_region`` (the region in force) at sim step ``first_step``.

        ``map_points`` ``(K, 2)``: the central node's obstacle points (``/swarm/map_points``), which the
        planner starts from, as in the headless mission.
        """
        self.planner = MasterPlanner(self.params, first_region, bounds=self.bounds, agent_id=self.agent_id)
        if map_points is not None:
            self.planner.fitter.add_points(map_points)
        self.first_step = int(first_step)
        self.last_region = first_region
        self.node.get_logger().info(
            f"master (term {self.term}) active from step {first_step}, first region seq {first_region.seq} "
            f"at ({first_region.center[0]:.2f}, {first_region.center[1]:.2f})")

    def destroy(self) -> None:
        """Drop every subscription and publisher of the role (designation moved elsewhere)."""
        self._ack_gate.cancel()
        self._scan_in.destroy()
        self.node.destroy_publisher(self._region_pub)
        self.node.destroy_publisher(self._delta_pub)
        self.node.destroy_publisher(self._ack_pub)
        self._scans.clear()

    # --- data -------------------------------------------------------------------------------

    def _on_scan_cdr(self, agent_id: int, data: bytes) -> None:
        try:
            scan = convert.scan_cdr_to_data(data)
        except ConfigError as exc:
            self.node.get_logger().error(f"ignoring {topics.scan_topic(agent_id)}: {exc}", throttle_duration_sec=5.0)
            return
        if self.params.plan_timing == "timed":
            self.node.on_master_scan(agent_id, scan)  # type: ignore[attr-defined]  # the agent node's model filter
            return
        self.add_scan(agent_id, scan)

    # --- timed plans (lockstep) -----------------------------------------------------------------

    def timed_ack(self, step: int, stamp_ns: int) -> None:
        """Timed plans: ack step ``step`` (the agent node did the master's work of the step,
        :class:`swarm_core.mission_timed.TimedMaster`), once the ack writer has matched the sim's reader."""
        self._timed_acks.append((int(step), int(stamp_ns)))
        self.try_finish()

    def region_writer_ready(self) -> bool:
        """Real time: True once the role's ``/swarm/region`` writer has matched every reader (first plan)."""
        return self._region_gate.ready()

    def publish_timed(self, region: RegionResult, stamp) -> None:
        """Timed plans: publish the master's plan ``region`` (seq, centre, mode and its path knots)."""
        if region.seq <= self.region_seq:
            raise RuntimeError(f"TimedMaster returned seq {region.seq} after {self.region_seq}")
        self._region_pub.publish(sign_message(convert.region_to_msg(region, stamp, self.agent_id, self.term),
                                              topics.REGION, self.key))
        self.region_seq = region.seq
        self.last_region = region

    def add_scan(self, agent_id: int, msg: "LaserScan | convert.ScanData") -> None:
        """Store agent ``agent_id``'s scan under its stamp; finish the pending step when complete."""
        stamp = convert.scan_stamp_ns(msg)
        if self._pending is not None and stamp < self._pending[1]:
            return
        self._scans.slot(stamp)[agent_id] = msg
        self.try_finish()

    # --- lockstep -------------------------------------------------------------------------------

    def claim(self, step: int, stamp_ns: int) -> None:
        """Failover: this agent claimed the role at step ``step``; ack that step naming the new term (the sim
        takes it in place of the silent master's), once the ack writer has matched."""
        self._claim_ack = (int(step), int(stamp_ns))
        self.try_finish()

    def on_step(self, step: int, stamp_ns: int, positions: np.ndarray, own_scan: LaserScan,
                region_mode: str | None, distance_to_target: float, acting: list[int] | None = None) -> None:
        """The node has acted in step ``step`` (poses ``positions`` at ``stamp_ns``); plan and ack it.

        ``region_mode``: the mode of the region in force at the step (None before any);
        ``distance_to_target`` (m): the step's ``MissionStatus.distance_to_target``. Together they
        decide the arrival rule: once it holds the master acks without planning.
        """
        self._pending = (int(step), int(stamp_ns), positions, region_mode, float(distance_to_target))
        self._acting = list(range(self.n_agents)) if acting is None else sorted(acting)
        self._scans.setdefault(stamp_ns, {})[self.agent_id] = own_scan
        self._scans.drop_below(stamp_ns)
        self.try_finish()

    def drop_silent(self, step: int, silent: set[int]) -> None:
        """The sim names ``silent`` (agent ids) silent at ``step`` after this role started it (a death taken at the
        step under way, world_sim's ``_node_died``): the pending step stops waiting for their scans, as the headless
        master fuses only the agents that act (a scan already held is still fused: it acted)."""
        if self._pending is None or self._pending[0] != int(step):
            return
        held = self._scans.get(self._pending[1], {})
        acting = [j for j in self._acting if j not in silent or j in held]
        if acting != self._acting:
            self._acting = acting
            self.try_finish()

    def waits(self) -> list[str]:
        """What the pending lockstep step waits for (one phrase each; empty when nothing is pending)."""
        if self._pending is None:
            return []
        out = []
        if not self._ack_gate.ready():
            out.append("the step_ack subscribers to match")
        held = self._scans.get(self._pending[1], {})
        missing = [j for j in self._acting if j not in held]
        if missing:
            out.append(f"the scans of step {self._pending[0]} from {', '.join(agent_name(j) for j in missing[:6])}")
        return out

    def try_finish(self) -> None:
        """When all N scans of the pending step are held: plan (on schedule), publish, ack."""
        while self._timed_acks and self._ack_gate.ready():
            step, stamp_ns = self._timed_acks.pop(0)
            self._ack(step, convert.ns_to_stamp(stamp_ns))
        if self._claim_ack is not None and self._ack_gate.ready():
            step, stamp_ns = self._claim_ack
            self._claim_ack = None
            self._ack(step, convert.ns_to_stamp(stamp_ns), master_term=self.term)
        if self._pending is None or not self.active or not self._ack_gate.ready():
            return
        step, stamp_ns, positions, region_mode, distance = self._pending
        held = self._scans.get(stamp_ns, {})
        if any(j not in held for j in self._acting):
            return
        assert self.first_step is not None  # active: start() has run
        if self.schedule.master_plans(step, self.first_step, region_mode, distance):
            rows = self._acting
            points = convert.scans_to_world_points([held[j] for j in rows], positions[rows], ids=rows)
            self._plan(points, convert.ns_to_stamp(stamp_ns))
        self._ack(step, convert.ns_to_stamp(stamp_ns))
        self._pending = None
        del self._scans[stamp_ns]

    # --- real time -----------------------------------------------------------------------------

    def add_own_scan(self, msg: LaserScan) -> None:
        """Real-time mode: keep the master's own latest scan beside the others'."""
        self._scans.setdefault(convert.scan_stamp_ns(msg), {})[self.agent_id] = msg

    def plan_latest(self, positions: np.ndarray, now_ns: int, step: int,
                    poses_at: Callable[[int], np.ndarray | None] | None = None) -> None:
        """Real-time mode: every ``replan_period`` (node clock) fuse each agent's latest scan and plan.

        Each scan is placed with the poses stamped like it (``poses_at(stamp ns)`` -> ``(N, 2)`` m, world, or
        None when not held), else with ``positions`` (the latest): agents publish a scan every
        ``Params.scan_period`` (0.1 s), so the latest may be two control periods older than the poses, and
        an agent at 1.2 m/s would move its obstacle points 0.12 m.
        The plan (region, map delta, ack) is stamped on the term's re-plan grid
        (:meth:`swarm_core.protocol.Schedule.replan_slot_ns`), not with ``now_ns``.
        """
        if not self.active:
            return
        slot_ns = self.schedule.replan_slot_ns(now_ns, self._first_plan_ns)
        if self._last_plan_ns is not None and slot_ns <= self._last_plan_ns:
            return
        if self._last_plan_ns is None and not self._region_gate.ready():
            return
        latest: dict[int, tuple[int, LaserScan]] = {}
        for stamp in sorted(self._scans):
            latest.update({j: (stamp, scan) for j, scan in self._scans[stamp].items()})
        if not latest:
            return
        ids = sorted(latest)
        at = np.array([_row(poses_at, latest[j][0], j, positions) for j in ids])
        points = convert.scans_to_world_points([latest[j][1] for j in ids], at, ids=ids)
        self._last_plan_ns = slot_ns
        if self._first_plan_ns is None:
            self._first_plan_ns = slot_ns
        stamp = convert.ns_to_stamp(slot_ns)
        self._plan(points, stamp)
        self._ack(step, stamp)
        newest = max(self._scans)
        for old in [s for s in self._scans if s < newest]:
            del self._scans[old]

    # --- output ---------------------------------------------------------------------------------

    def _plan(self, points: np.ndarray, stamp) -> None:
        assert self.planner is not None  # active: start() has run
        before = self.planner.fitter.points.shape[0]
        region = self.planner.plan(points)
        delta = self.planner.fitter.points[before:]
        if region.seq <= self.region_seq:
            raise RuntimeError(f"MasterPlanner returned seq {region.seq} after {self.region_seq}")
        self._region_pub.publish(sign_message(convert.region_to_msg(region, stamp, self.agent_id, self.term), topics.REGION,
                                              self.key))
        self._delta_pub.publish(convert.points_to_cloud(delta, stamp))  # the map replica (map_replica.py)
        self.region_seq = region.seq
        self.last_region = region

    def _ack(self, step: int, stamp, master_term: int = 0) -> None:
        self._ack_pub.publish(StepAck(header=convert.header(stamp), node=agent_name(self.agent_id),
                                      step=int(step), goals_seq=0, region_seq=self.region_seq, load_seq=0,
                                      master_term=int(master_term)))
        self._acked_step = step


def _row(poses_at: Callable[[int], np.ndarray | None] | None, stamp_ns: int, j: int, latest: np.ndarray) -> np.ndarray:
    """Agent ``j``'s position (m, world) at ``stamp_ns`` from ``poses_at``, or its row of ``latest``."""
    held = poses_at(stamp_ns) if poses_at is not None else None
    return (held if held is not None else latest)[j]
