"""``central_node``: the Phase 1 central controller (``lib/swarm_central/central_node``).

Paper Sec. III. In lockstep (docs/ARCHITECTURE.md) it is the planner in charge from step 0 until
the master designation is in force, and acks every such step on ``/swarm/step_ack``:

* step 0 (``PLANNING``): waits for all N step-0 scans, fuses them (Eqs. 3-5), fits the first free
  circle, packs and assigns goals (Eqs. 7-12, :meth:`CentralPlanner.plan`), publishes
  ``/swarm/region`` seq 1 (the Phase 1 circle) and ``/swarm/goals`` seq 1 (both latched);
* later steps: checks :meth:`CentralPlanner.formation_converged` on the step's ``/swarm/poses``;
  on convergence publishes ``/swarm/load`` (latched, object centred at O_c, yaw 0);
* ``load_duration`` (sim s) later publishes ``/swarm/master`` (term 1, seeded random agent,
  :meth:`CentralPlanner.choose_master`, latched) and steps back: from the first step whose status
  shows ``master_term >= 1`` the master acks instead.

Agent loss before loading (issue 11 part 3): when a step's status declares agents lost that were not
before and :func:`swarm_core.protocol.agent_loss_decision` re-plans Phase 1, the node plans again from
that step's scans of the agents that act and the poses of the live ones, publishes
``/swarm/map_points`` and ``/swarm/goals`` under the next seq (one goal per agent, a lost agent's where
it stands, :func:`swarm_core.mission_faults.replan_goals`), restarts its Phase 1 schedule at that step
and goes on (load under the next load seq, designation of a live agent,
:func:`swarm_core.protocol.live_master_choice`), as the headless runner does. It keeps the scan
subscriptions until it steps back for that.

The decision steps are :class:`swarm_core.protocol.Phase1Schedule`'s, the same object
:class:`swarm_core.mission.HeadlessMission` follows (docs/ARCHITECTURE.md "Decision steps"), so a ROS
run reproduces the headless one. At step 0 it also hands its fitter's
obstacle points to the future master on ``/swarm/map_points`` (latched PointCloud2).

Strategy ``centralized`` (README "Baselines", lockstep only): the node plans all the way. Phase 1 as
above; at k_d it starts Phase 2 with ``/swarm/master`` term 1 naming no agent (``master_id`` -1,
:data:`swarm_core.admission.NO_MASTER`), never steps back, and acks every Phase 2 step itself: on
:class:`~swarm_core.protocol.Schedule`'s steps it fuses all N step-k scans and asks the strategy's
coordinator for the next circle (:meth:`CentralizedCoordinator.phase2`, the headless runner's call),
publishes it on ``/swarm/region`` (planner -1). Every period from the Phase 1 plan on it sends every
agent its goal on ``/robot_<i>/goal`` (``swarm_msgs/AgentGoal``, stamped t_k, in force from k + 1;
:class:`swarm_core.strategies.centralized.GoalTable` applies Eqs. 15-16 for all of them); the agents
only execute.

Failure: when no free circle or not enough goals exist, the node logs one clear error and exits
with code 1; its publishers leave the graph and the world sim fails the mission (the rule is in
docs/ARCHITECTURE.md, "Lockstep protocol").
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseArray
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription
from sensor_msgs.msg import LaserScan, PointCloud2
from swarm_core.errors import ConfigError, NoClearPaths, NoFreeCircle
from swarm_core.mission_faults import plan_replan, replan_goals
from swarm_core.mission_timed import central_fused, timing_for_spec
from swarm_core.admission import NO_MASTER
from swarm_core.protocol import (CentralAction, LossAction, Phase1Schedule, Schedule, agent_loss_decision, first_term,
                                 live_master_choice, planner_in_charge)
from swarm_core.reasons import planning_failure_reason
from swarm_core.roles import CentralPlanner
from swarm_core.scenario import Scenario
from swarm_core.strategies import check_ros_supported, make_coordinator
from swarm_core.strategies.centralized import GoalTable
from swarm_core.vocabulary import RegionResult
from swarm_core.vocabulary import CENTRAL, MissionPhase, Phase1Plan, agent_name
from swarm_msgs.msg import AgentBatch, AgentGoal, GoalAssignment, MasterDesignation, MissionStatus, ObjectLoad, StepAck, VirtualRegion

from swarm_ros import convert, topics
from swarm_ros.admission import load_swarm_key, sign_message
from swarm_ros.batch import BatchedInputs, declare_batch
from swarm_ros.matched import MatchGate
from swarm_core.network import sizes
from swarm_ros.net_filter import declare_network
from swarm_ros.node_common import EXIT_FAILURE, declare_mission, default_sim_time, run_node_main
from swarm_ros.qos import ACK_QOS, AGENT_GOAL_QOS, BATCH_SCAN_QOS, LATCHED_QOS, SENSOR_QOS, state_sub_qos
from swarm_ros.step_cache import StepCache


class CentralNode(Node):
    """Phase 1 central controller: first circle, goals, loading, master designation.

    Parameters: the mission ones (``scenario``, ``n_agents``, ``seed``, ``overrides``, see
    :mod:`swarm_ros.node_common`), ``lockstep`` (bool, default true), ``network`` and
    ``net_report_dir`` (the agent's: the network model on the scans it receives, its counts file);
    ``use_sim_time`` defaults to true. Under timed plans (``plan_timing: timed``, with ``--net``) it
    plans from the scans the model has handed over (:func:`swarm_core.mission_timed.central_fused`).
    """

    def __init__(self, **kwargs) -> None:
        super().__init__(CENTRAL, **kwargs)
        self.exit_code = 0
        default_sim_time(self)
        self.scenario: Scenario = declare_mission(self)
        self.key = load_swarm_key(self)  # None: plans go unsigned (swarm_core.signing)
        self.params = self.scenario.params
        self.n_agents = self.scenario.n_agents
        self.lockstep = bool(self.declare_parameter("lockstep", True).value)
        check_ros_supported(self.params, lockstep=self.lockstep)  # centralized: lockstep only
        self.planner = CentralPlanner(self.scenario, self.scenario.seed)
        #: timed plans (with the network model, swarm_ros.net_filter): Phase 1 from the scans that reached it
        self.timed = self.params.plan_timing == "timed"
        spec, self.net, self.net_report_dir = declare_network(self, CENTRAL, self.timed, int(self.scenario.seed),
                                                              self.params.dt, self.lockstep)
        self.timing = timing_for_spec(self.params, spec)
        self._delivered: dict[int, list[np.ndarray]] = {}  # timed: agent -> world points of each scan handed over
        self._raw_scans: StepCache = StepCache(64)  # timed: stamp ns -> {agent: scan} not yet offered to the model

        #: the decision steps (plan at 0, load at k_c, designate at k_d) and what has been decided
        self.schedule = Phase1Schedule.of(self.params)
        self.plan: Phase1Plan | None = None
        self.goals_seq = 0
        self.region_seq = 0
        self.load_seq = 0
        self.master_term = 0
        self.last_step = -1
        self.stepped_back = False
        self._lost: set[int] = set()  # agents declared lost (the status's lost_agents) as of the last step

        self._scans: StepCache = StepCache()  # stamp ns -> {agent id -> scan}
        self._poses: StepCache = StepCache()  # stamp ns -> (N, 2) positions
        self._statuses: StepCache = StepCache()  # step -> MissionStatus
        self._status_sub: Subscription | None = None
        self._poses_sub: Subscription | None = None
        self._held_ack: tuple[int, int] | None = None  # (step, stamp ns) decided but not acked yet

        self._goals_pub = self.create_publisher(GoalAssignment, topics.GOALS, LATCHED_QOS)
        self._region_pub: Publisher | None = self.create_publisher(VirtualRegion, topics.REGION, LATCHED_QOS)
        self._load_pub = self.create_publisher(ObjectLoad, topics.LOAD, LATCHED_QOS)
        self._master_pub = self.create_publisher(MasterDesignation, topics.MASTER, LATCHED_QOS)
        self._ack_pub = self.create_publisher(StepAck, topics.STEP_ACK, ACK_QOS)
        #: acks are volatile: the first one waits until the ack writer has matched the sim's reader
        self._ack_gate = MatchGate(self, self._ack_pub)
        self._points_pub = self.create_publisher(PointCloud2, topics.MAP_POINTS, LATCHED_QOS)
        #: strategy centralized: this node plans Phase 2 too (the strategy's coordinator) and sends every agent its
        #: goal every period; the agents execute it
        self.central_plans = self.params.strategy == "centralized"
        self.coord = make_coordinator(self.scenario, self.scenario.seed) if self.central_plans else None
        self.goal_table = GoalTable(self.params, self.n_agents) if self.central_plans else None
        self.p2schedule = Schedule.of(self.params)
        self._region_in_force: RegionResult | None = None  # centralized: the newest region decided (in force next step)
        self._goal_pubs = [self.create_publisher(AgentGoal, topics.goal_topic(i), AGENT_GOAL_QOS)
                           for i in range(self.n_agents)] if self.central_plans else []
        #: every agent's scan, per agent or in its group's batch (swarm_ros.batch, parameter agent_batch)
        self._scan_in = BatchedInputs(self, "scan", self.n_agents, list(range(self.n_agents)),
                                      declare_batch(self, self.lockstep, self.params), self._on_scan, SENSOR_QOS,
                                      BATCH_SCAN_QOS, LaserScan, AgentBatch)
        self._started = time.monotonic()
        self._last_wait_log = 0.0
        if self.lockstep:
            # Subscribe to the sim's step only once every scan publisher is matched, so the sim (which
            # waits for this node's status subscription) cannot start before the step-0 scans can arrive.
            self._match_timer = self.create_timer(0.05, self._wait_for_scans,
                                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self._subscribe_world()
            self._tick_timer = self.create_timer(self.params.dt, self._control_tick)
        self.get_logger().info(f"central up: scenario '{self.scenario.name}', N = {self.n_agents}, "
                               f"seed {self.scenario.seed}, {'lockstep' if self.lockstep else 'real time'}")

    # --- start-up -----------------------------------------------------------------------------

    def _wait_for_scans(self) -> None:
        missing = self._scan_in.missing()
        if missing:
            now = time.monotonic()
            if now - self._last_wait_log > 5.0:
                self._last_wait_log = now
                self.get_logger().info(f"waiting for the publishers of {len(missing)} scan topic(s) "
                                       f"(e.g. {missing[0]})")
            return
        self.destroy_timer(self._match_timer)
        self.get_logger().info(f"all {self.n_agents} scan publishers matched after "
                               f"{time.monotonic() - self._started:.1f} s")
        self._subscribe_world()

    def _subscribe_world(self) -> None:
        self._poses_sub = self.create_subscription(PoseArray, topics.POSES, self._on_poses,
                                                   state_sub_qos(self.lockstep), raw=True)
        self._status_sub = self.create_subscription(MissionStatus, topics.STATUS, self._on_status,
                                                    state_sub_qos(self.lockstep))

    # --- inputs -------------------------------------------------------------------------------------

    def _on_scan(self, agent_id: int, data: bytes) -> None:
        try:
            msg = convert.scan_cdr_to_data(data)
        except ConfigError as exc:
            self.get_logger().error(f"ignoring {topics.scan_topic(agent_id)}: {exc}", throttle_duration_sec=5.0)
            return
        if self.timed:
            self._raw_scans.slot(convert.scan_stamp_ns(msg))[agent_id] = msg
        else:
            self._scans.slot(convert.scan_stamp_ns(msg))[agent_id] = msg
        self._try_step()

    def _on_poses(self, data: bytes) -> None:
        try:
            stamp_ns, pos = convert.pose_array_cdr_to_array(data, self.n_agents)
        except ConfigError as exc:
            self.get_logger().error(f"ignoring {topics.POSES}: {exc}", throttle_duration_sec=5.0)
            return
        self._poses.put(stamp_ns, pos)
        self._try_step()

    def _on_status(self, msg: MissionStatus) -> None:
        self._statuses.put(int(msg.step), msg)
        self._try_step()

    # --- lockstep ------------------------------------------------------------------------------------

    def _try_step(self) -> None:
        if not self.lockstep or self.stepped_back:
            return
        while not self.stepped_back:
            if self._held_ack is not None:
                if not self._ack_gate.ready():
                    self._ack_gate.when_ready(self._try_step)  # steady-timer poll until matched
                    return
                step, stamp_ns = self._held_ack
                self._held_ack = None
                self._ack(step, stamp_ns)
                self.last_step = step
                continue
            pending = [k for k in self._statuses if k > self.last_step]
            if not pending:
                return
            step = min(pending)
            status = self._statuses[step]
            stamp_ns = convert.stamp_to_ns(status.header.stamp)
            if not planner_in_charge(int(status.master_term), int(status.master_id)).is_central:
                self._step_back(step)
                return
            if int(status.phase) in (MissionPhase.ARRIVED, MissionPhase.FAILED):
                self.last_step = step
                continue
            if stamp_ns not in self._poses:
                return
            if self.timed:
                if not self._timed_step(step, stamp_ns):
                    return
                self._held_ack = (step, stamp_ns)
                continue
            lost = {int(a) for a in status.lost_agents}
            replan = self._replan_due(step, status, lost)
            # the step-k scans of the agents that act (the headless runner's rows); the status of a step may come
            # again naming agents that died in it (world_sim's _node_died): their scans are then not waited for
            need = _acting(status, self.n_agents) if replan or self._needs_scans(step, status) else []
            held = self._scans.get(stamp_ns, {})
            if any(i not in held for i in need):
                return
            self._lost = lost
            positions = self._poses[stamp_ns]
            if replan:
                self._replan(step, stamp_ns, positions, need)
                if self.exit_code:
                    return
            self._decide(step, stamp_ns, positions, status)
            if self.exit_code:
                return
            if self.goal_table is not None and self.goal_table.goals_seq:
                self._send_goals(stamp_ns)
            self._held_ack = (step, stamp_ns)  # acked at the top of the loop once the writer has matched

    def _scans_sent_to_me(self, k: int) -> bool:
        """Timed plans: the agents send their scan of step ``k`` to this node until it has planned (that step included)."""
        return self.schedule.plan_step is None or k <= self.schedule.plan_step

    def _timed_step(self, step: int, stamp_ns: int) -> bool:
        """Timed plans, step k (:func:`swarm_core.mission_timed.run_timed`): the scans of step k-1 must have
        reached this node over DDS (False: wait); they go to the model, each placed with the pose of its own
        stamp; the Phase 1 decision uses what the model has handed over by t_k."""
        prev = (step - 1) * self.net.dt_ns
        if step >= 1 and self._scans_sent_to_me(step - 1):
            held = self._raw_scans.get(prev, {})
            if any(i not in held for i in range(self.n_agents)):
                return False
        for stamp in sorted(q for q in self._raw_scans if q < stamp_ns):
            k = self.net.send_step(stamp)
            scans = self._raw_scans.pop(stamp)
            if not self._scans_sent_to_me(k) or stamp not in self._poses:
                continue
            pos = self._poses[stamp]
            for j in sorted(scans):
                points = convert.scan_to_world_points(scans[j], pos[j], topics.scan_topic(j))
                self.net.receive("scan", agent_name(j), k, stamp, ("scan", (j, points)), sizes.scan_bytes(self.params.m))
        for _kind, (j, points) in self.net.step(step):
            self._delivered.setdefault(j, []).append(points)
        positions = self._poses[stamp_ns]
        if self.schedule.action(step) is CentralAction.PLAN:
            fused = central_fused(self._delivered, self.n_agents)
            if fused is not None:
                self._plan(positions, fused, convert.ns_to_stamp(stamp_ns), step)
                self._delivered.clear()
        else:
            self._decide(step, stamp_ns, positions)
        return not self.exit_code

    def destroy_node(self) -> None:
        self.close_outputs()
        super().destroy_node()

    def close_outputs(self) -> None:
        """Write the node's files (its network counts), before the ROS teardown (``run_node_main``). Idempotent."""
        self.net.close_report(self.net_report_dir, "central_node")

    def _needs_scans(self, step: int, status: MissionStatus) -> bool:
        """The decision of step k fuses all N step-k scans: the Phase 1 plan, and (centralized) a Phase 2 plan step."""
        action = self.schedule.action(step)
        if action is CentralAction.PLAN:
            return True
        return action is CentralAction.DONE and self.central_plans and self._phase2_plans(step, status)

    def _phase2_plans(self, step: int, status: MissionStatus) -> bool:
        """Centralized: the centre fits a new region at step k (:meth:`Schedule.master_plans`, the rule the master
        and the headless runner follow: on the re-plan cadence from k_d + 1, not once arrived)."""
        first = self.schedule.first_master_step
        assert first is not None and self._region_in_force is not None  # DONE: designated, so planned
        return self.p2schedule.master_plans(step, first, self._region_in_force.mode, float(status.distance_to_target))

    def _decide(self, step: int, stamp_ns: int, positions: np.ndarray, status: MissionStatus | None = None) -> None:
        """The decision of step k (:meth:`Phase1Schedule.action`; centralized: then Phase 2's); in force at step k+1."""
        stamp = convert.ns_to_stamp(stamp_ns)
        action = self.schedule.action(step)
        if action is CentralAction.PLAN:
            assert status is not None  # lockstep, untimed: the timed plan step fuses what the model delivered
            self._plan(positions, self._fused(stamp_ns, positions, _acting(status, self.n_agents)), stamp, step)
        elif action is CentralAction.AWAIT_FORMATION:
            if self.planner.formation_converged(positions[self._live()]):
                self._load(stamp, stamp_ns, step)
        elif action is CentralAction.DESIGNATE:
            self._designate(stamp, step)
        elif action is CentralAction.DONE and self.central_plans and status is not None:
            self._phase2_step(step, stamp_ns, positions, status)

    def _phase2_step(self, step: int, stamp_ns: int, positions: np.ndarray, status: MissionStatus) -> None:
        """Centralized, Phase 2 step k: on a plan step fuse all N step-k scans and ask the coordinator for the next
        circle (``CentralizedCoordinator.phase2``, as the headless runner does); publish it and shift every goal."""
        if not self._phase2_plans(step, status):
            return
        assert self.coord is not None and self.goal_table is not None and self._region_pub is not None
        points = self._fused(stamp_ns, positions, _acting(status, self.n_agents))
        decision = self.coord.phase2(step, positions, np.zeros((self.n_agents, 0)), points)
        region = decision.region
        stamp = convert.ns_to_stamp(stamp_ns)
        self._region_pub.publish(sign_message(convert.region_to_msg(region, stamp, -1, self.master_term), topics.REGION,
                                              self.key))
        self.region_seq = region.seq
        self._region_in_force = region
        self.goal_table.region(region)
        if region.mode == "blocked":
            self.get_logger().error(f"step {step}: region seq {region.seq} blocked: {decision.blocked_reason}")

    def _send_goals(self, stamp_ns: int) -> None:
        """Centralized: every agent's goal in force from the next step, stamped with this step's t_k."""
        assert self.goal_table is not None
        stamp = convert.ns_to_stamp(stamp_ns)
        for i, pub in enumerate(self._goal_pubs):
            goal, center, region_seq = self.goal_table.goal(i)
            pub.publish(AgentGoal(header=convert.header(stamp), goals_seq=self.goal_table.goals_seq,
                                  goal=Point(x=float(goal[0]), y=float(goal[1]), z=0.0),
                                  center=Point(x=float(center[0]), y=float(center[1]), z=0.0),
                                  region_seq=int(region_seq)))

    def _fused(self, stamp_ns: int, positions: np.ndarray, rows: list[int]) -> np.ndarray:
        """The step's scans of agents ``rows`` (ascending ids) in one ``(K, 2)`` world cloud (Eq. 5), m, each placed
        at its agent's pose in ``positions`` ``(N, 2)``: the cloud the headless runner's central plans from."""
        held = self._scans[stamp_ns]
        return convert.scans_to_world_points([held[i] for i in rows], positions[rows], ids=rows)

    def _live(self) -> list[int]:
        """The agents not declared lost (the status's ``lost_agents``), ascending: the rows a re-plan is for."""
        return [i for i in range(self.n_agents) if i not in self._lost]

    def _replan_due(self, step: int, status: MissionStatus, lost: set[int]) -> bool:
        """True when the status of ``step`` declares agents lost that were not before and the agent-loss policy
        (:func:`swarm_core.protocol.agent_loss_decision`, the headless runner's) re-plans Phase 1 for the rest.
        A safe stop is the world sim's to carry out (it fails the mission in this step)."""
        new = sorted(lost - self._lost)
        if not new or self.schedule.plan_step is None:
            return False
        decision = agent_loss_decision(new, round(step * self.params.dt, 9),
                                       [i for i in range(self.n_agents) if i not in lost],
                                       loaded=int(status.phase) == MissionPhase.TRANSPORTING)
        return decision.action is LossAction.REPLAN

    # --- decisions -----------------------------------------------------------------------------------

    def _plan(self, positions: np.ndarray, points: np.ndarray, stamp, step: int) -> None:
        try:
            self.plan = self.planner.plan(positions, points)
        except (NoFreeCircle, ConfigError) as exc:
            self._fail_plan("planning", step, stamp, exc)
            return
        region = self.planner.first_region()
        self._points_pub.publish(convert.points_to_cloud(self.planner.fitter.points, stamp))
        assert self._region_pub is not None  # withdrawn only once the master is in charge
        self._region_pub.publish(sign_message(convert.region_to_msg(region, stamp, -1), topics.REGION, self.key))
        self.region_seq = region.seq
        self._goals_pub.publish(sign_message(convert.plan_to_goal_msg(self.plan, 1, stamp), topics.GOALS, self.key))
        self.goals_seq = 1
        self._region_in_force = region
        if self.goal_table is not None:
            self.goal_table.plan(self.plan, region)
        self.schedule.planned(step)
        if not self.lockstep:
            self._drop_scans()  # real time: no re-plan (faults are lockstep only)
        c = self.plan.center
        self.get_logger().info(f"step {step}: first circle at ({c[0]:.2f}, {c[1]:.2f}), r_c {self.plan.radius}, "
                               f"n {self.plan.n}, segments {self.plan.chosen_segments}, {len(self.plan.goals)} goals")

    def _replan(self, step: int, stamp_ns: int, positions: np.ndarray, acting: list[int]) -> None:
        """Agent loss before loading (:attr:`LossAction.REPLAN`), as the headless runner: plan again from the
        step-k scans of the ``acting`` agents and the poses of the live ones, around the lost ones standing
        (:func:`swarm_core.mission_faults.plan_replan`), send every agent its goal under
        the next goals seq (a lost agent's is where it stands, :func:`swarm_core.mission_faults.replan_goals`)
        and the fitter's map (the master starts from it), and restart the Phase 1 schedule at this step."""
        stamp = convert.ns_to_stamp(stamp_ns)
        points = self._fused(stamp_ns, positions, acting)
        live = self._live()
        try:  # the lost agents stand: obstacles to the plan (the headless runner's call)
            self.plan = plan_replan(self.planner, positions, points, live)
        except (NoFreeCircle, NoClearPaths, ConfigError) as exc:
            self._fail_plan("re-plan", step, stamp, exc)
            return
        self._points_pub.publish(convert.points_to_cloud(self.planner.fitter.points, stamp))
        self.goals_seq += 1
        full = replan_goals(self.plan, live, positions)
        self._goals_pub.publish(sign_message(convert.plan_to_goal_msg(full, self.goals_seq, stamp), topics.GOALS,
                                             self.key))
        self.schedule = Phase1Schedule.of(self.params)
        self.schedule.planned(step)
        c = self.plan.center
        self.get_logger().warning(f"step {step}: agents {sorted(self._lost)} lost, re-planned Phase 1 for the "
                                  f"{len(live)} remaining: circle at ({c[0]:.2f}, {c[1]:.2f}), goals seq {self.goals_seq}")

    def _load(self, stamp, stamp_ns: int, step: int) -> None:
        assert self.plan is not None  # the load follows the plan
        seq = self.load_seq + 1  # a re-plan's load comes under the next seq
        self._load_pub.publish(sign_message(convert.load_msg(seq, self.plan.center, 0.0, stamp), topics.LOAD, self.key))
        self.load_seq = seq
        self.schedule.loaded(step, stamp_ns)
        self.get_logger().info(f"step {step}: formation converged, loading the object")

    def _designate(self, stamp, step: int) -> None:
        if self.central_plans:
            self._start_phase2(stamp, step)
            return
        term = first_term(live_master_choice(self.planner.choose_master(), self.n_agents, self._lost), step)
        self._master_pub.publish(sign_message(convert.master_msg(term.master_id, term.number, self.scenario.seed,
                                                                 term.reason, stamp), topics.MASTER, self.key))
        self.master_term = term.number
        self.schedule.designated(step)
        self.get_logger().info(f"step {step}: designated {agent_name(term.master_id)} as master (term {term.number}, "
                               f"seed {self.scenario.seed})")

    def _start_phase2(self, stamp, step: int) -> None:
        """Centralized, at k_d: Phase 2 starts from k_d + 1 with no master (term 1 naming :data:`NO_MASTER`, which
        world_sim and the agents need to place the object and count the phase); this node keeps planning."""
        assert self.coord is not None
        self.coord.start_phase2(step, self.planner, lost=self._lost)
        self._master_pub.publish(sign_message(convert.master_msg(NO_MASTER, 1, self.scenario.seed,
                                                                 "strategy centralized: no master, the central node "
                                                                 "plans Phase 2", stamp), topics.MASTER, self.key))
        self.master_term = 1
        self.schedule.designated(step)
        self.get_logger().info(f"step {step}: Phase 2 starts (strategy centralized: the central node plans it, "
                               "no master)")

    def _fail_plan(self, what: str, step: int, stamp: Time, exc: Exception) -> None:
        """Phase 1 ``what`` ("planning", "re-plan") of ``step`` raised ``exc``: in lockstep send the step's ack with
        the mission's failure reason (:func:`swarm_core.reasons.planning_failure_reason`, the headless runner's
        words), which the sim ends the mission with, and wait (at most 2 s) until the sim's reader has it; then
        :meth:`_fail` (the sim's fallback when no ack comes: this node left the graph)."""
        reason = planning_failure_reason(exc)
        if self.lockstep:
            self._ack(step, convert.stamp_to_ns(stamp), failure=reason)
            self._ack_pub.wait_for_all_acked(Duration(seconds=2.0))
        self._fail(f"Phase 1 {what} failed at step {step}: {reason}")

    def _fail(self, reason: str) -> None:
        """Planning failure: one clear log line, exit code 1 (the sim fails the mission)."""
        self.get_logger().error(reason)
        print(f"central_node: {reason}", file=sys.stderr)
        self.exit_code = EXIT_FAILURE
        rclpy.try_shutdown(context=self.context)

    def _ack(self, step: int, stamp_ns: int, failure: str = "") -> None:
        """This node's StepAck of ``step`` (its seqs; ``failure``: the mission's failure reason, :meth:`_fail_plan`)."""
        self._ack_pub.publish(StepAck(header=convert.header(convert.ns_to_stamp(stamp_ns)), node=CENTRAL,
                                      step=int(step), goals_seq=self.goals_seq, region_seq=self.region_seq,
                                      load_seq=self.load_seq, master_term=self.master_term, failure=failure))

    def _step_back(self, step: int) -> None:
        """The designation is in force: the master is in charge from ``step`` on; stop acking."""
        self.stepped_back = True
        self.last_step = step
        self._drop_world_readers()
        self._statuses.clear()
        self._drop_scans()
        self._retire_region_writer()
        self.get_logger().info(f"step {step}: master designation in force, central controller steps back")

    def _drop_world_readers(self) -> None:
        """Stepped back: drop the ``/swarm/poses`` and ``/swarm/status`` readers (each sample costs the sim a
        delivery and this node a decode; in real time they came at 1/dt of sim time) and what they held."""
        for sub in (self._status_sub, self._poses_sub):  # both exist once the world is subscribed
            if sub is not None:
                self.destroy_subscription(sub)
        self._status_sub = self._poses_sub = None
        self._poses.clear()

    def _drop_scans(self) -> None:
        """No Phase 1 decision needs scans any more (designated): drop the N scan subscriptions."""
        self._scan_in.destroy()
        self._scans.clear()

    def _retire_region_writer(self) -> None:
        """The master publishes ``/swarm/region`` from now on: withdraw this node's latched seq 1.

        Two transient-local writers on one topic would both hand their last sample to a subscriber
        that joins late (RViz, ``ros2 topic echo``, a restarted node), the stale Phase 1 circle among
        them; with only the master's writer left it gets the plan in force. Readers that were there
        already keep what they received.
        """
        if self._region_pub is not None:
            self.destroy_publisher(self._region_pub)
            self._region_pub = None

    # --- real time -------------------------------------------------------------------------------------

    def _control_tick(self) -> None:
        """Real-time mode: decide on the latest scans and poses at 1/dt (node clock)."""
        if self.stepped_back or not self._poses:
            return
        stamp_ns = max(self._poses)
        positions = self._poses[stamp_ns]
        now = self.get_clock().now()
        step = int(self._statuses[max(self._statuses)].step) if self._statuses else 0
        action = self.schedule.action(step, now_ns=now.nanoseconds)
        if self.timed and action is CentralAction.PLAN:
            # timed plans: the scans the model has handed over by now, each placed with the pose of its stamp
            for stamp in sorted(q for q in self._raw_scans if q <= stamp_ns):
                scans = self._raw_scans.pop(stamp)
                pos = self._poses.near(stamp, self.net.dt_ns // 2)  # a lidar's stamp: its odometry's (dt/2 grid)
                if pos is None:
                    continue
                for j in sorted(scans):
                    points = convert.scan_to_world_points(scans[j], pos[j], topics.scan_topic(j))
                    self.net.receive("scan", agent_name(j), self.net.send_step(stamp), stamp, ("scan", (j, points)),
                                     sizes.scan_bytes(self.params.m))
            for _kind, (j, points) in self.net.take(now.nanoseconds * 1e-9):
                self._delivered.setdefault(j, []).append(points)
            fused = central_fused(self._delivered, self.n_agents)
            if fused is not None:
                self._plan(positions, fused, now.to_msg(), step)
                self._delivered.clear()
            return
        if action is CentralAction.PLAN:
            latest: dict[int, convert.ScanData] = {}
            for s in sorted(self._scans):
                latest.update(self._scans[s])
            if len(latest) < self.n_agents:
                return
            points = convert.scans_to_world_points([latest[i] for i in range(self.n_agents)], positions)
            self._plan(positions, points, now.to_msg(), step)
        elif action is CentralAction.AWAIT_FORMATION:
            if self.planner.formation_converged(positions):
                self._load(now.to_msg(), now.nanoseconds, step)
        elif action is CentralAction.DESIGNATE:
            self._designate(now.to_msg(), step)
            self.stepped_back = True
            self._drop_scans()
            self._drop_world_readers()
            self.destroy_timer(self._tick_timer)  # nothing is left to decide: no tick at 1/dt (of sim time) any more
            self._retire_region_writer()


def _acting(status: MissionStatus, n: int) -> list[int]:
    """The agents (ascending ids of ``0..n-1``) that act at the status's step: not named in ``silent_agents``."""
    silent = {int(a) for a in status.silent_agents}
    return [i for i in range(n) if i not in silent]


def main(args: list[str] | None = None) -> None:
    """Entry point ``lib/swarm_central/central_node``."""
    sys.exit(run_node_main("central_node", lambda: [CentralNode()], args))


if __name__ == "__main__":
    main()
