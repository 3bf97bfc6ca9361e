"""``agent_node``: one robot of the swarm (``lib/swarm_agent/agent_node``).

Per sim step k (lockstep, docs/ARCHITECTURE.md "Lockstep protocol") the node waits until it holds
the step-k poses (``/swarm/poses``, stamp t_k) and status (``/swarm/status``) and every plan the
status names (goals, region, master designation), then

1. applies the plans in force: its Phase 1 goal Omega_i (``/swarm/goals``) and, in Phase 2, every
   new region centre (Eqs. 15-16: Omega_i += O_c(new) - O_c(old), :meth:`AgentBrain.on_region`);
2. senses: simulated (Eqs. 2-5, :class:`swarm_core.sensing.RangeSensor` on ``/world/obstacles``) or
   a real lidar's topic; publishes ``/robot_<i>/scan`` stamped t_k;
3. publishes ``/robot_<i>/cmd_vel`` (Eq. 1 against all neighbours, stamped t_k) exactly once;
4. if it is the planner in charge (:func:`swarm_core.protocol.planner_in_charge`: the designation
   in force names it), hands the step to its :class:`~swarm_agent.master_role.MasterRole`, which
   fuses all scans, plans (on :class:`swarm_core.protocol.Schedule`'s steps) and acks.

Strategy ``centralized`` (lockstep only, README "Baselines"): the agent only executes. From the step
after the Phase 1 plan on, step k waits for its own ``/robot_<i>/goal`` stamped t_{k-1} (the central
node's goal for it, ``swarm_msgs/AgentGoal``) and takes it (:meth:`AgentBrain.take_goal`) instead of
applying goals and regions itself; it senses and commands as above, and is never the master.

Strategy ``decentralized`` (lockstep only, README "Baselines"): no central node and no master. The agent
decides itself (:class:`~swarm_agent.decentral_role.DecentralRole`): step k applies what it decided at
step k - 1, senses, commands, then runs the step's rounds with its neighbours (``/robot_<i>/flood``,
``/robot_<i>/consensus``) and publishes its decision (``/robot_<i>/decision``, its step ack).

Outside lockstep (real robots, ``lockstep:=false``) the node acts on each new ``/swarm/poses``
sample (at most once per dt of sample time; after a stall, on the newest one queued, with every plan
queued before it) with the latest data instead; plans switch over at their stamp + ``plan_latency``
on the sample clock, and the master plans every ``replan_period``. Each command also goes out as a
short trajectory (``/robot_<i>/cmd_trajectory``, ``cmd_horizon`` samples of dt,
:mod:`swarm_core.command_trajectory`) that the robot side follows while the next command is late.

Frames: positions and velocities in ``world`` (m, m/s); scans in ``robot_<i>/base_link`` whose
axes stay parallel to ``world`` (heading beta constant).
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, Callable, Iterable

import numpy as np
import rclpy
from geometry_msgs.msg import PoseArray, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.subscription import Subscription
from sensor_msgs.msg import LaserScan, PointCloud2
from swarm_core.command_trajectory import extrapolate_regions, predict_commands
from swarm_core.errors import ConfigError
from swarm_core.mission_timed import MOCAP, TimedAgent, TimedMaster, confirm_bound_of, pose_degraded, timing_for_spec
from swarm_core.network.model import plan_key
from swarm_core.protocol import Planner, Term, expected_master, master_timeout, planner_in_charge, silent
from swarm_core.realtime_margins import SampleGrid, realtime_master_timeout
from swarm_core.roles import AgentBrain
from swarm_core.scenario import Scenario
from swarm_core.sensing import RangeSensor
from swarm_core.strategies import check_ros_supported
from swarm_core.vocabulary import CENTRAL, MissionPhase, RegionResult, agent_name
from swarm_msgs.msg import AgentGoal, CommandTrajectory, GoalAssignment, MasterDesignation, MissionStatus, ObstacleMap, VirtualRegion
from swarm_ros import convert, shm, topics
from swarm_ros.admission import Admission, load_swarm_key, sign_message
from swarm_ros.batch import StepBatcher, declare_batch
from swarm_ros.matched import MatchGate
from swarm_ros.cdr import CommandTrajectoryTemplate, LaserScanTemplate, TwistStampedTemplate, read_odometry
from swarm_ros.convert import ScanData
from swarm_core.network import sizes
from swarm_ros.net_filter import declare_network
from swarm_ros.node_common import check_positive, declare_mission, default_sim_time, run_node_main
from swarm_ros.pose_clock import PoseClock
from swarm_ros.qos import AGENT_GOAL_QOS, AGENT_COMMAND_QOS, COMMAND_QOS, LATCHED_QOS, LATCHED_SUB_QOS, MAP_DELTA_QOS, SENSOR_QOS, state_sub_qos
from swarm_ros.step_cache import StepCache

from swarm_agent.decentral_role import DecentralRole
from swarm_agent.map_replica import MapReplica
from swarm_agent.master_role import MasterRole

SENSING_SOURCES = ("simulated", "topic")
#: Scan re-sends per stalled step (lockstep), every ``scan_resend_period`` wall seconds.
MAX_RESENDS = 30
#: Wall s between start-up checks (lockstep, until the first step is done).
STARTUP_PERIOD = 0.02
#: Wall s between "still waiting for ..." lines while the first step has not happened.
WAIT_LOG_PERIOD = 5.0
#: Real time: the longest time (s) the agent's own odometry is extrapolated to a poses sample's stamp.
ODOM_LEAD_MAX_S = 0.25
#: Real time: default samples per command trajectory (swarm_core.realtime_margins at rate 1, dt 0.05: 1 s).
DEFAULT_CMD_HORIZON = 20


def decode_pose_sample(node: Node, data: bytes, n_agents: int) -> tuple[int, np.ndarray] | None:
    """A raw ``/swarm/poses`` sample -> (stamp ns, (N, 2) positions, m, world), or None after logging (throttled on
    ``node``) why it is ignored; one decoder for a single agent and an agent group's shared reader."""
    try:
        return convert.pose_array_cdr_to_array(data, n_agents)
    except ConfigError as exc:
        node.get_logger().error(f"ignoring {topics.POSES}: {exc}", throttle_duration_sec=5.0)
        return None


class AgentNode(Node):
    """One agent: sensing, Eq. 1 control, Phase 2 goal update, optional master role.

    Parameters (besides the mission ones of :func:`swarm_ros.node_common.declare_mission`):
    ``agent_id`` (int, 0..N-1), ``sensing_source`` ("simulated" | "topic"), ``scan_input_topic``
    (string, the lidar topic when sensing_source is "topic"), ``lockstep`` (bool, default true),
    ``scan_resend_period`` (wall s, default 1.0: lockstep re-sends the current scan while the step stalls,
    because scans are best effort), ``plan_latency`` (s of node clock, default -1 = 2 dt: in real
    time a goal/region plan stamped t is applied at t + plan_latency, the same tick on every agent),
    ``cmd_horizon`` (int samples, default 20: the real-time command trajectory's length),
    ``control_every`` (int control steps, default 1: in real time the agent acts on the pose samples on the
    grid of this many dt and its robot follows the command trajectory between them;
    :mod:`swarm_core.realtime_margins`),
    ``realtime_master_timeout`` (s of node clock, default -1 = the rate-1 value of
    :func:`swarm_core.realtime_margins.realtime_master_timeout` for this plan latency: in real time the
    master is silent, and its successor claims term + 1, after this long without its designation's or a
    plan's stamp; the launcher passes the value for its rate), ``network``
    (string, a ``--net`` spec, default "" = perfect: the model applied to what the agent receives,
    :mod:`swarm_ros.net_filter`; needs ``plan_timing: timed``), ``net_report_dir`` (string:
    where the node writes its network counts when it ends, "" = nowhere), ``executor``
    ("events" | "single_threaded", see
    :func:`~swarm_ros.node_common.make_executor`). ``use_sim_time`` defaults to true.

    Own position: in lockstep the step's ``/swarm/poses`` row (the sim's odometry is the same
    value); in real time ``/robot_<i>/odom`` (pose in ``world``) when it arrives, else the poses row.
    """

    def __init__(self, agent_id: int | None = None, shared_inputs: bool = False, batcher: StepBatcher | None = None,
                 **kwargs) -> None:
        """``agent_id`` names the node ``/robot_<i>/agent`` (None: the ``agent_id`` parameter decides).

        ``shared_inputs``: the node does not subscribe to the per-step topics ``/swarm/poses`` and
        ``/swarm/status``; its owner (:class:`~swarm_agent.agent_group.AgentGroupNode`) reads them once
        per process and hands every sample to :meth:`feed_poses` and :meth:`feed_status`.
        """
        namespace = kwargs.pop("namespace", None)
        if namespace is None and agent_id is not None:
            namespace = "/" + topics.robot_ns(agent_id)
        super().__init__("agent", namespace=namespace or "", **kwargs)
        self.exit_code = 0
        default_sim_time(self)
        #: sim time from the /swarm/poses stamps, not a /clock reader of its own (swarm_ros.pose_clock)
        self.sim_clock = PoseClock(self)
        declared_id = self.declare_parameter("agent_id", -1 if agent_id is None else int(agent_id)).value
        self.scenario: Scenario = declare_mission(self)
        self.params = self.scenario.params
        self.n_agents = self.scenario.n_agents
        if not 0 <= declared_id < self.n_agents:
            raise ConfigError("agent_id", f"must be in 0..{self.n_agents - 1} for N = {self.n_agents}, got {declared_id}",
                              "pass agent_id:=<0-based robot index>")
        self.agent_id = int(declared_id)
        self.sensing_source = self.declare_parameter("sensing_source", "simulated").value
        if self.sensing_source not in SENSING_SOURCES:
            raise ConfigError("sensing_source", f"unknown source '{self.sensing_source}'",
                              f"use one of: {', '.join(SENSING_SOURCES)}")
        self.scan_input_topic = self.declare_parameter("scan_input_topic", "").value
        if self.sensing_source == "topic" and not self.scan_input_topic:
            raise ConfigError("scan_input_topic", "is empty but sensing_source is 'topic'",
                              "pass scan_input_topic:=/your_robot/scan (a sensor_msgs/LaserScan topic)")
        self.lockstep = bool(self.declare_parameter("lockstep", True).value)
        check_ros_supported(self.params, lockstep=self.lockstep)  # centralized: lockstep only
        #: strategy centralized: execute the central node's goal of every period (/robot_<i>/goal)
        self.central_plans = self.params.strategy == "centralized"
        if self.params.strategy == "decentralized" and self.sensing_source != "simulated":
            raise ConfigError("sensing_source", f"'{self.sensing_source}' with strategy decentralized: its agents "
                              "flood their simulated scans", "use sensing_source simulated, or another strategy")
        self.resend_period = check_positive("scan_resend_period", self.declare_parameter("scan_resend_period", 1.0).value,
                                            "pass scan_resend_period:=1.0 (wall seconds)")
        latency = float(self.declare_parameter("plan_latency", -1.0).value)
        if latency < 0 and latency != -1.0:
            raise ConfigError("plan_latency", f"must be >= 0 s or -1 (= 2 dt), got {latency}", "pass plan_latency:=0.1")
        #: real time: a plan stamped t is applied at the first control tick at or after t + plan_latency
        self.plan_latency_ns = int(round((2 * self.params.dt if latency == -1.0 else latency) * 1e9))
        horizon = self.declare_parameter("cmd_horizon", DEFAULT_CMD_HORIZON).value
        if not isinstance(horizon, int) or horizon < 1:
            raise ConfigError("cmd_horizon", f"must be an integer >= 1 (samples of dt), got {horizon!r}",
                              f"pass cmd_horizon:={DEFAULT_CMD_HORIZON}")
        #: real time: samples of the command trajectory sent beside each cmd_vel (swarm_core.command_trajectory)
        self.cmd_horizon = int(horizon)
        every = self.declare_parameter("control_every", 1).value
        if not isinstance(every, int) or not 1 <= every <= self.cmd_horizon:
            raise ConfigError("control_every", f"must be an integer in [1, cmd_horizon = {self.cmd_horizon}] "
                              f"(control steps), got {every!r}", "pass control_every:=1")
        #: real time: the agent acts on the pose samples on the grid of this many control steps
        self.control_every = int(every)
        rt_timeout = float(self.declare_parameter("realtime_master_timeout", -1.0).value)
        if not (rt_timeout == -1.0 or (np.isfinite(rt_timeout) and rt_timeout > 0)):
            raise ConfigError("realtime_master_timeout", f"must be > 0 s or -1 (derived), got {rt_timeout}",
                              "pass realtime_master_timeout:=3.0")
        #: real time: the master is silent after this long (s, node clock) without a stamp of its (failover)
        self.rt_master_timeout = rt_timeout if rt_timeout > 0 else realtime_master_timeout(
            1.0, self.plan_latency_ns * 1e-9, self.params.replan_period)

        self.brain = AgentBrain(self.agent_id, self.params)
        #: timed plans (plan_timing "timed", always with a network model): swarm_core.mission_timed's rules;
        #: the network model on what this agent receives (swarm_ros.net_filter), counted per class
        self.timed = self.params.plan_timing == "timed"
        spec, self.net, self.net_report_dir = declare_network(self, agent_name(self.agent_id), self.timed,
                                                              int(self.scenario.seed), self.params.dt, self.lockstep)
        self.timing = timing_for_spec(self.params, spec)
        self._confirm_bound = confirm_bound_of(spec, self.params)
        self._pose_net = pose_degraded(spec)
        self.tagent = TimedAgent(self.agent_id, self.params, brain=self.brain)
        self.tmaster: TimedMaster | None = None
        self._master_scans: StepCache = StepCache(64)  # timed master: stamp ns -> {agent: scan} not yet offered
        self._prev_scan: LaserScan | ScanData | None = None
        #: command messages pass the acceptance rules first (swarm_core.admission; rejections are logged)
        self.swarm_key = load_swarm_key(self)
        self._lost: list[int] = []  # agents declared lost (the status's lost_agents)
        self.admission = Admission(self, self.n_agents, key=self.swarm_key, lost=lambda: self._lost,
                                   master_timeout_s=self.params.master_timeout if self.lockstep else self.rt_master_timeout,
                                   dt=self.params.dt, realtime=not self.lockstep, central_plans=self.central_plans)
        self.own_scan_topic = topics.scan_topic(self.agent_id)

        # step data, keyed by stamp (ns) or step number (the newest few, see swarm_ros.step_cache)
        self._poses: StepCache = StepCache()  # stamp ns -> (N, 2) positions
        self._statuses: StepCache = StepCache()  # step -> MissionStatus
        self._input_scans: StepCache = StepCache()  # stamp ns -> LaserScan (sensing_source topic)
        self._goal_plans: StepCache = StepCache()  # GoalAssignment.seq -> Phase1Plan
        self._own_goals: StepCache = StepCache()  # centralized: stamp ns -> AgentGoal (the central node's, per period)
        self._dt_ns = int(round(self.params.dt * 1e9))
        self._map_points: np.ndarray | None = None  # central node's obstacle points (/swarm/map_points)
        self._map_stamp_ns = -1  # their stamp: the Phase 1 plan they were sent with
        self._regions: dict[int, RegionResult] = {}
        self._designations: dict[int, MasterDesignation] = {}
        self._resends = 0
        self._plan_stamps: dict[tuple[str, int], int] = {}  # (kind, seq) -> header stamp ns (real time)
        self._last_tick_ns: int | None = None
        self._min_tick_ns = int(round(self.params.dt * 1e9 * 0.999))
        #: real time: the samples this agent acts on (control_every) and publishes its scan on (Params.scan_period)
        self._tick_grid = SampleGrid(self.control_every)
        self._scan_grid = SampleGrid(self.params.realtime_scan_every)
        self._own_odom: tuple[int, np.ndarray, np.ndarray] | None = None  # (stamp ns, position, world velocity)
        self._odoms: StepCache = StepCache(64)  # stamp ns -> (position, world velocity): the newest few (real time)
        self._sensor: RangeSensor | None = None
        self._applied_goals_seq = 0
        self._applied_region_seq = 0
        self._applied_term = 0
        self._region_in_force: RegionResult | None = None
        self.last_step = -1
        self.steps_done = 0
        self.master: MasterRole | None = None
        self.replica = MapReplica()  # the master's map, replicated (failover)
        self._claimed_term = 0
        self._claim_pub: Any = None  # /swarm/master publisher, made at the first claim
        self._last_scan: LaserScan | ScanData | None = None
        self._last_progress = time.monotonic()
        self._ended_logged = False

        #: lockstep agent group with batches (swarm_ros.batch): the step's scan and cmd_vel go into the group's
        #: AgentBatch samples instead of this agent's own topics, which are then not created; the master role
        #: reads the other agents' scans batched
        self.batch_k = declare_batch(self, self.lockstep, self.params)
        if (self.batch_k > 0) != (batcher is not None):
            raise ConfigError("agent_batch", f"{self.batch_k} in {'an agent_group' if batcher else 'a single agent_node'} "
                              "process that " + ("was given no batcher" if self.batch_k else "batches"),
                              "agent_batch is set for agent_group processes only (the launcher does it)")
        self._batch = batcher
        #: set by an agent group (lockstep): called instead of stepping this agent alone (the group steps all ready
        #: members together)
        self.step_hook: Callable[[], None] | None = None
        self._scan_pub: Any = None
        if batcher is not None:
            self._scan_pub, self._cmd_pub = batcher.publishers["scan"], batcher.publishers["cmd_vel"]
        else:
            if self.sensing_source == "simulated" or self.scan_input_topic != self.own_scan_topic:
                self._scan_pub = self.create_publisher(LaserScan, self.own_scan_topic, SENSOR_QOS)
            self._cmd_pub = self.create_publisher(TwistStamped, topics.cmd_vel_topic(self.agent_id), AGENT_COMMAND_QOS)
        self._cmd_tpl = TwistStampedTemplate(topics.WORLD_FRAME)
        #: the simulated scan's wire form (m beams from beta, Eq. 3); a real lidar's scans are passed on as received
        self._scan_tpl = LaserScanTemplate(convert.ranges_to_scan(
            np.ones(self.params.m), convert.ns_to_stamp(0), self.agent_id, self.params.beta, self.params.sensor_range,
            scan_time=self.params.dt))
        self._traj_tpl = CommandTrajectoryTemplate(topics.WORLD_FRAME, self.cmd_horizon)
        #: real time: the command as a short trajectory the robot side follows between messages (issue 7.3)
        self._traj_pub = None if self.lockstep else self.create_publisher(
            CommandTrajectory, topics.cmd_trajectory_topic(self.agent_id), COMMAND_QOS)
        self._poses_sub: Subscription | None = None
        if not shared_inputs:
            self._poses_sub = self.create_subscription(PoseArray, topics.POSES, self._on_poses,
                                                       state_sub_qos(self.lockstep), raw=True)
            self.create_subscription(MissionStatus, topics.STATUS, self._on_status, state_sub_qos(self.lockstep))
        self._latched_subs: list[Subscription] = [
            self._admitted_subscription(GoalAssignment, topics.GOALS, self._on_goals),
            self._admitted_subscription(VirtualRegion, topics.REGION, self._on_region),
            self._admitted_subscription(MasterDesignation, topics.MASTER, self._on_master),
            self.create_subscription(PointCloud2, topics.MAP_POINTS, self._on_map_points, LATCHED_SUB_QOS)]
        self.create_subscription(PointCloud2, topics.MAP_DELTA, self._on_map_delta, MAP_DELTA_QOS)
        if self.central_plans:
            self._latched_subs.append(self.create_subscription(AgentGoal, topics.goal_topic(self.agent_id),
                                                               self._on_own_goal, AGENT_GOAL_QOS))
        if self.sensing_source == "simulated":
            self._latched_subs.append(
                self.create_subscription(ObstacleMap, topics.OBSTACLES, self._on_obstacles, LATCHED_SUB_QOS))
        else:
            self.create_subscription(LaserScan, self.scan_input_topic, self._on_input_scan, SENSOR_QOS)
        #: lockstep: the first step waits until cmd_vel's writer has matched its subscribers (the sim):
        #: a volatile command published before that is lost (swarm_ros.matched)
        self._cmd_gate = MatchGate(self, self._cmd_pub, open=not self.lockstep)
        #: strategy decentralized: the agent's own decisions and its rounds with its neighbours
        self.decentral: DecentralRole | None = None
        if self.params.strategy == "decentralized":
            self.decentral = DecentralRole(self, self.scenario, int(self.scenario.seed), self.agent_id, self.brain,
                                           on_done=lambda _step: self._try_step())
        self._startup_timer = None
        self._last_drain = -float("inf")
        self._started_wall = time.monotonic()
        self._last_wait_log = self._started_wall
        self._resync_since_ns: int | None = None  # real time: a master back from a silence, re-syncing since (ns)
        self._away_until_ns = -1  # real time: back from being away itself, it only takes queued plans until (ns)
        self._resynced_s = -math.inf  # real time: when its last re-sync ended (sim s)
        if self.lockstep:
            self.create_timer(self.resend_period / 2.0, self._resend, clock=Clock(clock_type=ClockType.STEADY_TIME))
            self._startup_timer = self.create_timer(STARTUP_PERIOD, self._startup_tick,
                                                    clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            # own position from odometry (real robot); in lockstep the step's /swarm/poses row is used
            self._odom_sub = self.create_subscription(Odometry, topics.odom_topic(self.agent_id), self._on_odom,
                                                      state_sub_qos(self.lockstep), raw=True)
        self.get_logger().info(
            f"agent {self.agent_id}/{self.n_agents} up: scenario '{self.scenario.name}', sensing "
            f"{self.sensing_source}{' ' + self.scan_input_topic if self.sensing_source == 'topic' else ''}, "
            f"{'lockstep' if self.lockstep else 'real time'}")

    # --- inputs ------------------------------------------------------------------------------

    def _admitted_subscription(self, msg_type: type, topic: str, handler) -> Subscription:
        """A latched command subscription whose samples pass :class:`~swarm_ros.admission.Admission` first."""
        self.admission.watch(topic, LATCHED_SUB_QOS)
        def on_data(data: bytes) -> None:
            self.admission.admit(topic, data, handler)
        return self.create_subscription(msg_type, topic, on_data, LATCHED_SUB_QOS, raw=True)

    def destroy_node(self) -> None:
        self.admission.destroy()
        if self.decentral is not None:
            self.decentral.destroy()
        self.close_outputs()
        super().destroy_node()

    def close_outputs(self) -> None:
        """Write the node's files (its network counts), before the ROS teardown (``run_node_main``). Idempotent."""
        self.net.close_report(self.net_report_dir, "agent_node")

    def _on_odom(self, data: bytes) -> None:
        stamp_ns, x, y, vx, vy = read_odometry(data)  # CDR bytes (raw subscription): no Odometry object per sample
        c, s = np.cos(self.params.beta), np.sin(self.params.beta)  # twist is in base_link (heading beta)
        self._own_odom = (stamp_ns, np.array([x, y]), np.array([c * vx - s * vy, s * vx + c * vy]))
        self._odoms.put(self._own_odom[0], self._own_odom[1:])

    def _on_poses(self, data: bytes) -> None:
        if self._put_poses(data):
            self.poses_arrived()

    def feed_poses(self, stamp_ns: int, positions: np.ndarray) -> None:
        """Shared inputs: the ``/swarm/poses`` sample stamped ``stamp_ns`` (ns), ``(N, 2)`` positions (m, world),
        decoded once by the owner and shared by its members (read-only; every use here copies before writing).
        Call :meth:`poses_arrived` after feeding a batch."""
        self.sim_clock.advance(stamp_ns)
        self._poses.put(stamp_ns, positions)

    def feed_status(self, msg: MissionStatus) -> None:
        """Shared inputs: one ``/swarm/status`` sample (the same message object for every member; not changed)."""
        self._on_status(msg)

    def poses_arrived(self) -> None:
        """Act on the poses held: lockstep, the step if it is ready; real time, a control tick on the newest."""
        if self.lockstep:
            self._try_step()
            return
        # real time: a process that stalled has newer samples (and maybe a plan) queued behind this one;
        # take them now and act on the newest only, with every plan that has arrived (an older sample's
        # command would be late anyway, and its trajectory would miss the queued plan)
        self._drain_queued_poses()
        self._drain_queued_odom()  # the own row comes from the newest odometry, not one queued behind
        self.take_queued_latched()
        newest = max(self._poses)
        if self._last_tick_ns is None or newest > self._last_tick_ns:
            self._control_tick(newest)

    def _put_poses(self, data: bytes) -> bool:
        sample = decode_pose_sample(self, data, self.n_agents)
        if sample is None:
            return False
        self.sim_clock.advance(sample[0])
        self._poses.put(*sample)
        return True

    def _drain_queued_odom(self) -> None:
        """Take every own odometry sample already queued (real time), keeping the newest."""
        sub = self._odom_sub
        with sub.handle:
            while (info := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                self._on_odom(info[0])

    def _drain_queued_poses(self) -> int:
        """Take every ``/swarm/poses`` sample already queued on the subscription (real time); returns the count.
        With shared inputs the owner has drained its subscription before feeding (0 here)."""
        sub, taken = self._poses_sub, 0
        if sub is None:
            return 0
        with sub.handle:
            while (info := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                taken += int(self._put_poses(info[0]))
        return taken

    def _on_status(self, msg: MissionStatus) -> None:
        held = self.admission.held
        if held is not None and int(msg.master_term) == held.number and int(msg.master_id) == held.master_id:
            # lockstep liveness: the barrier says how many steps the master in force has not acked
            self.admission.heard_master(int(msg.step) - 1 - int(msg.planner_missed))
        self._lost = sorted(int(a) for a in msg.lost_agents)
        self._statuses.put(int(msg.step), msg)
        if self.master is not None and msg.silent_agents:  # the step's status again, naming agents that died in it
            self.master.drop_silent(int(msg.step), {int(a) for a in msg.silent_agents})
        self._try_step()

    def _on_goals(self, msg: GoalAssignment) -> None:
        try:
            plan = convert.goal_msg_to_plan(msg, self.n_agents)
        except ConfigError as exc:
            self.get_logger().error(f"ignoring /swarm/goals seq {msg.seq}: {exc}")
            return
        self._goal_plans.put(int(msg.seq), plan)
        stamp = convert.stamp_to_ns(msg.header.stamp)
        self._plan_stamps[("goals", int(msg.seq))] = stamp
        if self.timed:
            effect = self._sent_at(stamp) + self.timing.oneshot_lead
            self.net.receive("plan", CENTRAL, plan_key("goals", int(msg.seq)), stamp, ("plan", ("goals", (effect, plan))),
                             sizes.goals_bytes(self.n_agents))
        self._try_step()

    def _on_own_goal(self, msg: AgentGoal) -> None:
        self._own_goals.put(convert.stamp_to_ns(msg.header.stamp), msg)
        self._try_step()

    def _goal_due(self, status: MissionStatus) -> int | None:
        """Centralized: the stamp (ns) of the goal step k executes, t_{k-1}, once a Phase 1 plan is in force (the
        central node sends one every period from its plan on); None before, and in the final status."""
        if not status.goals_seq or int(status.phase) in (MissionPhase.ARRIVED, MissionPhase.FAILED):
            return None
        return convert.stamp_to_ns(status.header.stamp) - self._dt_ns

    def _on_region(self, msg: VirtualRegion) -> None:
        try:
            self._regions[int(msg.seq)] = convert.msg_to_region(msg)
            self._plan_stamps[("region", int(msg.seq))] = convert.stamp_to_ns(msg.header.stamp)
        except ConfigError as exc:
            self.get_logger().error(f"ignoring /swarm/region: {exc}")
            return
        if self.timed and int(msg.planner_id) >= 0 and int(msg.planner_id) != self.agent_id:
            # timed plans: the master's plan over its link (its own robot follows confirmed plans only; the
            # central node's Phase 1 circle is the world's bookkeeping, its goals carry the centre)
            self.net.receive("region", agent_name(int(msg.planner_id)), int(msg.seq),
                             self._plan_stamps[("region", int(msg.seq))], ("region", self._regions[int(msg.seq)]),
                             sizes.region_bytes(len(msg.path)))
        for old in [q for q in self._regions if q < self._applied_region_seq - 1]:
            del self._regions[old]  # applied already; keep the one in force, the one before it and newer ones
            self._plan_stamps.pop(("region", old), None)
        self._try_step()

    def _on_master(self, msg: MasterDesignation) -> None:
        self._designations[int(msg.term)] = msg
        if self.timed:
            stamp = convert.stamp_to_ns(msg.header.stamp)
            effect = self._sent_at(stamp) + self.timing.oneshot_lead
            self.net.receive("plan", CENTRAL, plan_key("master", int(msg.term)), stamp,
                             ("plan", ("master", (effect, int(msg.term), int(msg.master_id)))), sizes.designation_bytes())
        newest = max(self._designations)
        if msg.term == newest:
            self._update_master_role(msg)
        self._try_step()

    def _on_map_points(self, msg: PointCloud2) -> None:
        try:
            self._map_points = convert.cloud_to_points(msg)
        except ConfigError as exc:
            self.get_logger().error(f"ignoring /swarm/map_points: {exc}")
            return
        self.replica.base = self._map_points
        self._map_stamp_ns = convert.stamp_to_ns(msg.header.stamp)
        if self.timed:
            self.net.receive("plan", CENTRAL, plan_key("map_points", 1), self._map_stamp_ns,
                             ("plan", ("map_points", self._map_points.copy())), sizes.map_points_bytes(len(self._map_points)))
        self._try_step()

    def _on_map_delta(self, msg: PointCloud2) -> None:
        try:
            self.replica.add_delta(convert.stamp_to_ns(msg.header.stamp), convert.cloud_to_points(msg, topics.MAP_DELTA))
        except ConfigError as exc:
            self.get_logger().error(f"ignoring {topics.MAP_DELTA}: {exc}")

    def _on_obstacles(self, msg: ObstacleMap) -> None:
        obstacles, bounds = convert.obstacle_map_to_arrays(msg)
        obstacles, bounds = self._prefer_scenario_geometry(obstacles, bounds)
        self._sensor = RangeSensor(obstacles, bounds, self.params.sensor_range, self.params.m,
                                   self.params.sensor_noise_std, self._sensor_seed())
        self._try_step()

    def _on_input_scan(self, msg: LaserScan) -> None:
        self._input_scans.put(convert.stamp_to_ns(msg.header.stamp), msg)
        self._try_step()

    # --- helpers ------------------------------------------------------------------------------

    def _sensor_seed(self) -> int:
        """Per-agent noise seed (only matters with sensor_noise_std > 0)."""
        return int(self.scenario.seed) * 100_003 + self.agent_id

    def _prefer_scenario_geometry(self, obstacles: list[np.ndarray], bounds: np.ndarray | None):
        """Use the scenario's float64 polygons when the map equals them up to float32 rounding.

        The map's Point32 vertices are float32; the sim's own sensor uses the float64 scenario, so
        the exact polygons keep simulated ranges bit-identical to the headless run.
        """
        mine = list(self.scenario.obstacles)
        if len(mine) != len(obstacles) or any(a.shape != b.shape or not np.allclose(a, b, rtol=1e-6, atol=1e-4)
                                              for a, b in zip(mine, obstacles)):
            return obstacles, bounds
        if bounds is not None and (bounds.shape != self.scenario.bounds.shape
                                   or not np.allclose(bounds, self.scenario.bounds, rtol=1e-6, atol=1e-4)):
            return obstacles, bounds
        return mine, (self.scenario.bounds if bounds is not None else None)

    def _update_master_role(self, msg: MasterDesignation) -> None:
        """Create or destroy the master component when the newest designation changes."""
        mine = int(msg.master_id) == self.agent_id
        if self.master is not None and (not mine or self.master.term != msg.term):
            self.get_logger().info(f"master role ends (designation term {msg.term} names {msg.master_id})")
            self.master.destroy()
            self.master = None
        if mine and self.master is None:
            self.get_logger().info(f"designated master, term {msg.term}: {msg.reason}")
            self.master = self._master_role(int(msg.term))

    def _apply_plans(self, goals_seq: int, region_seq: int, master_term: int, step: int) -> None:
        """Bring the brain up to the plans in force (seqs from the status, or the latest held)."""
        if goals_seq and goals_seq != self._applied_goals_seq:
            plan = self._goal_plans[goals_seq]
            self.brain.set_goal(plan.goals[self.agent_id], center=plan.center)
            self._applied_goals_seq = goals_seq
            if goals_seq >= 2 and self._applied_region_seq <= 1:
                # a Phase 1 re-plan (agent loss): its circle is the Phase 1 region in force from now on,
                # which the first master starts from (the central planner's first_region, headless)
                self._region_in_force = plan.region()
        for seq in sorted(s for s in self._regions if self._applied_region_seq < s <= region_seq):
            region = self._regions[seq]
            self.brain.on_region(region)
            self._region_in_force = region
            self._applied_region_seq = seq
        if master_term and master_term != self._applied_term:
            self._applied_term = master_term
        in_charge = self.planner_in_charge()
        if self.master is not None and not self.master.active and in_charge.agent_id == self.agent_id \
                and in_charge.term >= self.master.term:
            if self._region_in_force is None:
                raise ConfigError("/swarm/region", "the master was designated before any region was published",
                                  "the central node must publish the Phase 1 region (seq 1) first")
            self.master.activate(self._region_in_force, step, self.replica.points())

    def planner_in_charge(self) -> Planner:
        """The planner in charge under the designation term in force (central before any)."""
        designation = self._designations.get(self._applied_term)
        return planner_in_charge(self._applied_term, int(designation.master_id) if designation is not None else -1)

    def _sense(self, positions: np.ndarray, stamp_ns: int, ranges: np.ndarray | None = None) -> "LaserScan | ScanData | None":
        """This step's scan: simulated (Eqs. 2-5; as :class:`~swarm_ros.convert.ScanData`, sent as the bytes of its
        LaserScan; ``ranges`` ``(m,)`` m when its group simulated it already) or the lidar's (the LaserScan
        received); published on /robot_<i>/scan."""
        scan: LaserScan | ScanData
        if self.sensing_source == "simulated":
            assert self._sensor is not None  # steps start once the obstacle map has built it
            if ranges is None:
                ranges = self._sensor.scan(positions[self.agent_id:self.agent_id + 1], self.params.beta)[0]
            scan = convert.ranges_to_scan_data(ranges, stamp_ns, self.agent_id, self.params.beta,
                                               self.params.sensor_range)
        else:
            src = self._input_scans.get(stamp_ns) if self.lockstep else (
                self._input_scans[max(self._input_scans)] if self._input_scans else None)
            if src is None:
                return None
            scan = src
        if self._scan_pub is not None and self._scan_due(stamp_ns):
            self._send_scan(scan)
        return scan

    def _send_scan(self, scan: "LaserScan | ScanData") -> None:
        """Write ``scan`` on /robot_<i>/scan, or (batched) hand its bytes to the group's batch of its step."""
        wire = self._scan_wire(scan)
        if self._batch is None:
            self._scan_pub.publish(wire)
            return
        assert isinstance(wire, bytes) and isinstance(scan, ScanData)  # groups sense simulated only
        self._batch.put("scan", self.agent_id, scan.stamp_ns, wire)

    def _scan_wire(self, scan: "LaserScan | ScanData") -> "LaserScan | bytes":
        """What goes out on /robot_<i>/scan for ``scan``: a simulated scan's CDR bytes (the message
        :func:`~swarm_ros.convert.ranges_to_scan` would build, from the template), a received one as it is."""
        if isinstance(scan, ScanData):
            return self._scan_tpl.serialize(scan.stamp_ns, scan.ranges)
        return scan

    def _scan_due(self, stamp_ns: int) -> bool:
        """Whether the scan of the sample stamped ``stamp_ns`` (ns) is published. Lockstep: always (every step's
        scan is part of the step). Real time: on the grid of ``Params.realtime_scan_every`` control steps (a
        10 Hz lidar by default, :class:`~swarm_core.realtime_margins.SampleGrid`); the agent still senses every
        tick (a master plans with its own newest scan)."""
        return self.lockstep or self._scan_grid.due(stamp_ns, self.params.dt)

    def _command(self, positions: np.ndarray, stamp_ns: int) -> np.ndarray:
        """Eq. 1 for this agent (zero without a goal), published as TwistStamped in ``world``.

        Real time: also the command trajectory from this sample (``cmd_horizon`` samples of dt,
        :func:`swarm_core.command_trajectory.predict_commands`, with the plans held but not yet in
        force switched in at their effect times), on ``/robot_<i>/cmd_trajectory``."""
        v = self.brain.command(positions)
        samples = None if self._traj_pub is None else predict_commands(
            self.brain, positions, v, self.params.dt, self.cmd_horizon, t0=stamp_ns * 1e-9,
            pending=self._pending_plans())
        self._publish_command(stamp_ns, v, samples)
        return v

    def _publish_command(self, stamp_ns: int, v: np.ndarray, samples: np.ndarray | None) -> None:
        """``cmd_vel`` ``v`` ``(2,)`` m/s (world) and, in real time, the trajectory ``samples`` ``(H, 2)`` m/s, both
        stamped ``stamp_ns``, as CDR bytes from templates (:mod:`swarm_ros.cdr`: no message objects per tick)."""
        wire = self._cmd_tpl.serialize(stamp_ns, float(v[0]), float(v[1]))
        if self._batch is None:
            self._cmd_pub.publish(wire)
        else:
            self._batch.put("cmd_vel", self.agent_id, stamp_ns, wire)
        if self._traj_pub is None or samples is None:
            return
        if samples.shape[0] == self._traj_tpl.horizon:
            self._traj_pub.publish(self._traj_tpl.serialize(stamp_ns, self.params.dt, samples))
        else:
            self._traj_pub.publish(convert.trajectory_to_msg(samples, convert.ns_to_stamp(stamp_ns), self.params.dt))

    def _pending_plans(self) -> list:
        """Real time: the goal and region plans held but not applied yet, as ``(effect time s, apply)``
        in the order :meth:`_apply_plans` would apply them (goals first, then regions by seq)."""
        lat = self.plan_latency_ns
        out: list = []
        for seq in sorted(q for q in self._goal_plans if q > self._applied_goals_seq):
            if ("goals", seq) in self._plan_stamps:
                plan = self._goal_plans[seq]
                out.append(((self._plan_stamps[("goals", seq)] + lat) * 1e-9,
                            lambda b, g=plan.goals[self.agent_id], c=plan.center: b.set_goal(g, center=c)))
        for seq in sorted(q for q in self._regions if q > self._applied_region_seq):
            if ("region", seq) in self._plan_stamps:
                out.append(((self._plan_stamps[("region", seq)] + lat) * 1e-9,
                            lambda b, r=self._regions[seq]: b.on_region(r)))
        # beyond the newest plan held, the circle's next moves as expected (only shapes the late samples)
        newest = [((self._plan_stamps[("region", q)] + lat) * 1e-9, self._regions[q])
                  for q in sorted(self._regions)[-2:] if ("region", q) in self._plan_stamps]
        now = (self._last_tick_ns or 0) * 1e-9
        until = now + self.cmd_horizon * self.params.dt
        for t, region in extrapolate_regions(newest, until, 2.0 * self.params.replan_period, now=now,
                                             hold_before=0.5 * self.plan_latency_ns * 1e-9):
            out.append((t, lambda b, r=region: b.on_region(r)))
        return out

    # --- lockstep -------------------------------------------------------------------------------

    def _sent_at(self, stamp_ns: int) -> float:
        """Sim time (s) of the step stamped ``stamp_ns``, computed as the headless runner's ``k dt``."""
        return self.net.send_step(stamp_ns) * self.params.dt

    def _ready_timed(self, status: MissionStatus) -> bool:
        """Timed plans: every message stamped before this step that the model may hand over now has been
        received over DDS: the map points sent with the goals, and (master) every other agent's last scan."""
        if status.goals_seq and self._map_points is None:
            return False
        if self.tmaster is not None and int(status.step) - 1 >= self.tmaster.first_step:
            prev = self._master_scans.get((int(status.step) - 1) * self.net.dt_ns, {})
            if any(j not in prev for j in range(self.n_agents) if j != self.agent_id):
                return False
        return True

    def _ready(self, status: MissionStatus) -> bool:
        stamp = convert.stamp_to_ns(status.header.stamp)
        if stamp not in self._poses:
            return False
        if self.timed and not self._ready_timed(status):
            return False
        if self.decentral is not None:  # it holds its own plans; the step before must be decided
            return not self.decentral.busy and self._cmd_gate.ready() and self._sensor is not None
        if self.central_plans:
            due = self._goal_due(status)
            if due is not None and due not in self._own_goals:
                return False
            if not self._cmd_gate.ready():
                return False
            return self._sensor is not None if self.sensing_source == "simulated" else stamp in self._input_scans
        if status.goals_seq and status.goals_seq not in self._goal_plans:
            return False
        if status.region_seq and status.region_seq not in self._regions:
            return False
        if status.master_term and status.master_term not in self._designations:
            return False
        if (not self.timed and self.master is not None and not self.master.active and status.master_term >= self.master.term
                and (self._map_points is None
                     or self._map_stamp_ns < self._plan_stamps.get(("goals", int(status.goals_seq)), 0))):
            return False  # the master starts from the map of the Phase 1 plan in force (a re-plan sends a new one)
        if not self._cmd_gate.ready():
            return False
        if self.sensing_source == "simulated":
            return self._sensor is not None
        return stamp in self._input_scans

    def _try_step(self) -> None:
        if not self.lockstep:
            return
        if self.step_hook is not None:  # an agent group steps its members together (AgentGroupNode)
            self.step_hook()
            return
        while (ready := self.step_ready()) is not None:
            self._do_step(*ready)

    def step_ready(self) -> tuple[int, MissionStatus] | None:
        """Lockstep: the next step this agent can take now and its status (poses, plans and gate are in), else None."""
        pending = [k for k in self._statuses if k > self.last_step]
        if not pending:
            return None
        step = min(pending)
        status = self._statuses[step]
        return (step, status) if self._ready(status) else None

    def _do_step(self, step: int, status: MissionStatus) -> None:
        if self.timed:
            self._do_step_timed(step, status)
            return
        stamp_ns = convert.stamp_to_ns(status.header.stamp)
        positions = self._poses[stamp_ns]
        if self.decentral is not None:
            self._do_step_decentral(step, status, stamp_ns, positions)
            return
        self.begin_step(step, status)
        self.finish_step(step, status, stamp_ns, positions)

    def poses_at(self, stamp_ns: int) -> np.ndarray:
        """The ``(N, 2)`` positions (m, world) of the pose sample stamped ``stamp_ns`` (ns), as held (read-only when
        shared by a group)."""
        result: np.ndarray = self._poses[stamp_ns]
        return result

    @property
    def sensor(self) -> RangeSensor | None:
        """The simulated range sensor (None before the obstacle map arrived, or with a real lidar)."""
        return self._sensor

    def begin_step(self, step: int, status: MissionStatus) -> None:
        """Lockstep step ``step`` (a ready one, :meth:`step_ready`), first part: bring the brain up to the plans in
        force (the central node's goal of the step, or the goals, region and designation the status names)."""
        if self.central_plans:
            self._take_own_goal(status)
        else:
            self._apply_plans(int(status.goals_seq), int(status.region_seq), int(status.master_term), step)

    def finish_step(self, step: int, status: MissionStatus, stamp_ns: int, positions: np.ndarray,
                    ranges: np.ndarray | None = None, v: np.ndarray | None = None) -> None:
        """Lockstep step ``step`` after :meth:`begin_step`: sense, command (Eq. 1), book-keeping, the master's step
        and a claim. ``ranges`` ``(m,)`` m and ``v`` ``(2,)`` m/s: this agent's scan and command as its group computed
        them for all members at once (the same numbers, :func:`swarm_core.roles.group_commands`); None: computed
        here."""
        scan = self._sense(positions, stamp_ns, ranges)
        if v is None:
            self._command(positions, stamp_ns)
        else:
            self._publish_command(stamp_ns, v, None)  # lockstep: no command trajectory
        self._step_done(step, scan)
        silent_ids = {int(a) for a in status.silent_agents}
        if self.agent_id in silent_ids:
            # the sim names this agent silent at this step: it was stopped (a freeze) and takes the step from its
            # backlog after resuming. It keeps its brain in step (the headless runner commands every brain) but
            # decides nothing for that time: no plan, no ack, no claim (the headless frozen master misses its
            # plan steps). Before, a master resumed after freeze:master@20+0.5 planned its missed steps under its
            # old term once it held their scans (CI of 29f2ae6: the barrier then waited for it at step 410)
            self._log_end(step, status)
            return
        if self.master is not None and self.master.active:
            mode = self._region_in_force.mode if self._region_in_force is not None else None
            self.master.on_step(step, stamp_ns, positions, scan, mode, float(status.distance_to_target),
                                acting=[j for j in range(self.n_agents) if j not in silent_ids])
        self._maybe_claim(step, stamp_ns, status)
        self._log_end(step, status)

    def _step_done(self, step: int, scan: "LaserScan | ScanData | None") -> None:
        """Lockstep book-keeping once step ``step`` is sensed and commanded: its scan is the one re-sent while the
        next step stalls, and the stall clock restarts."""
        self.last_step = step
        self.steps_done += 1
        self._last_scan = scan
        self._resends = 0
        self._last_progress = time.monotonic()

    def _log_end(self, step: int, status: MissionStatus) -> bool:
        """True once the mission has ended (``status`` ARRIVED or FAILED); the first time, one log line."""
        ended = int(status.phase) in (MissionPhase.ARRIVED, MissionPhase.FAILED)
        if ended and not self._ended_logged:
            self._ended_logged = True
            self.get_logger().info(f"mission ended at step {step}: {status.phase_name} {status.failure_reason}")
        return ended

    def _do_step_decentral(self, step: int, status: MissionStatus, stamp_ns: int, positions: np.ndarray) -> None:
        """Decentralized: sense, command with what it decided before, then the step's rounds (DecentralRole)."""
        assert self.decentral is not None and self._sensor is not None  # _ready
        ranges = self._sensor.scan(positions[self.agent_id:self.agent_id + 1], self.params.beta)[0]
        scan = convert.ranges_to_scan_data(ranges, stamp_ns, self.agent_id, self.params.beta, self.params.sensor_range)
        if self._scan_pub is not None:
            self._send_scan(scan)
        self._command(positions, stamp_ns)
        self._step_done(step, scan)
        if self._log_end(step, status):
            return
        self.decentral.on_step(step, stamp_ns, positions, ranges, float(status.distance_to_target))

    def _take_own_goal(self, status: MissionStatus) -> None:
        """Centralized: execute the central node's goal for this step (stamped t_{k-1}, :meth:`_goal_due`)."""
        due = self._goal_due(status)
        if due is None:
            return
        msg = self._own_goals[due]
        self.brain.take_goal(np.array([msg.goal.x, msg.goal.y]), np.array([msg.center.x, msg.center.y]),
                             int(msg.goals_seq), int(msg.region_seq))

    def _do_step_timed(self, step: int, status: MissionStatus) -> None:
        """Lockstep step k under timed plans, in :func:`swarm_core.mission_timed.run_timed`'s order: what the
        model hands over by t_k, the goal at t_k, the master role once due, sense, Eq. 1 against the
        agent's view, then (master) confirm, hold or plan, and ack."""
        stamp_ns = convert.stamp_to_ns(status.header.stamp)
        t = step * self.params.dt
        positions = self._poses[stamp_ns]
        ended = int(status.phase) in (MissionPhase.ARRIVED, MissionPhase.FAILED)
        self._applied_term = int(status.master_term)
        self._offer_master_scans(step)
        self._take_released(self.net.step(step))
        if not ended:
            self.tagent.advance(t)
            if self.tmaster is None and self.master is not None and self.tagent.master_due(t):
                self._take_up_timed_master(step)
        scan = self._sense(positions, stamp_ns)
        view = positions
        if self._pose_net:
            view = self.tagent.view(t, positions[self.agent_id], int(status.phase) == MissionPhase.TRANSPORTING,
                                    self.scenario.starts)
        self._command(view, stamp_ns)
        if not ended:
            # the pose source's sample of this step reaches the agent over its link (handed over from step k+1)
            self.net.receive("pose", MOCAP, step, stamp_ns, ("pose", (t, positions.copy())), sizes.pose_bytes(self.n_agents))
        self._prev_scan = self._last_scan
        self._step_done(step, scan)
        if self.master is not None and not ended and int(status.master_term) == self.master.term:
            if self.tmaster is not None:
                self._timed_master_step(step, stamp_ns, t, positions, scan, status)
            self.master.timed_ack(step, stamp_ns)
        self._log_end(step, status)

    def _take_up_timed_master(self, step: int) -> None:
        """Timed plans: the designation held names this agent, its time has come, it holds the map points."""
        assert self.master is not None and self.tagent.map_points is not None
        held = self.tagent.pending_goals
        plan = held[1] if held is not None else self._goal_plans[max(self._goal_plans)]
        self.tmaster = TimedMaster(self.params, plan.region(), self.scenario.bounds, self.agent_id,
                                   self.tagent.map_points, self.timing, self._confirm_bound, step)
        self.get_logger().info(f"master (term {self.master.term}) takes up timed plans at step {step}, lead "
                               f"{self.timing.lead:.3f} s, {self.timing.segments_ahead} segments ahead")

    def on_master_scan(self, agent_id: int, scan: Any) -> None:
        """Timed plans: another agent's scan reached the master role over DDS (offered to the model at the next step)."""
        self._master_scans.slot(convert.scan_stamp_ns(scan))[agent_id] = scan
        self._try_step()

    def _offer_master_scans(self, step: int) -> None:
        """Offer the scans stamped before ``step`` (from the step the role was taken up) to the model, each
        placed with the pose of its own stamp (the headless runner's world points of that step)."""
        if self.tmaster is None:
            return
        first = self.tmaster.first_step
        for stamp in sorted(q for q in self._master_scans if q < step * self.net.dt_ns):
            k = self.net.send_step(stamp)
            scans = self._master_scans.pop(stamp)
            pos = self._poses.near(stamp, self.net.dt_ns // 2)  # a lidar's stamp: its odometry's (dt/2 grid)
            if k < first or pos is None:
                continue
            for j in sorted(scans):
                points = convert.scan_to_world_points(scans[j], pos[j], topics.scan_topic(j))
                self.net.receive("scan", agent_name(j), k, stamp, ("scan", (j, k, points)), sizes.scan_bytes(self.params.m))

    def _timed_master_step(self, step: int, stamp_ns: int, t: float, positions: np.ndarray, scan: Any,
                           status: MissionStatus) -> None:
        assert self.tmaster is not None and self.master is not None
        for seq, knots in self.tmaster.confirm(self.n_agents, t):
            self.brain.hold_path(seq, knots)  # its own robot follows confirmed plans only
        if int(status.phase) != MissionPhase.TRANSPORTING:
            return
        arrived = self.master.schedule.arrived(self.tmaster.region.mode, float(status.distance_to_target))
        own = convert.scan_to_world_points(scan, positions[self.agent_id], self.own_scan_topic)
        decision = self.tmaster.step(step, t, self.n_agents, self.master.schedule, arrived, own)
        if decision.region is not None:
            self.master.publish_timed(decision.region, convert.ns_to_stamp(stamp_ns))

    def _maybe_claim(self, step: int, stamp_ns: int, status: MissionStatus) -> None:
        """Failover (lockstep): the master in force has missed ``planner_missed`` acks; once that is
        ``master_timeout`` (:func:`swarm_core.protocol.silent`) and the succession rule
        (:func:`swarm_core.protocol.expected_master`, skipping lost agents) names this agent, claim term + 1
        decided at this step: publish the designation and ack this step naming it (the sim waits for both)."""
        held = self.admission.held
        if held is None or int(status.master_term) != held.number or self._claimed_term > held.number:
            return
        if int(status.phase) != MissionPhase.TRANSPORTING:
            return
        last = step - 1 - int(status.planner_missed)
        if not silent(last, step, self.params.dt, self.params.master_timeout):
            return
        if expected_master(held, held.number + 1, self.n_agents, self._lost) != self.agent_id:
            return
        self._claim(held, (last + 1) * self.params.dt, stamp_ns, f"step {step}")
        assert self.master is not None  # _claim made the role
        self.master.claim(step, stamp_ns)

    def _maybe_claim_realtime(self, stamp_ns: int, status: MissionStatus | None) -> None:
        """Failover (real time): the master in force was last heard at the stamp of its designation or of its
        newest plan (:attr:`Admission.master_heard_at_s`); once this sample's stamp is
        ``realtime_master_timeout`` past that (:func:`swarm_core.protocol.master_timeout`) and the succession
        rule names this agent, claim term + 1 stamped with this sample. The new role plans from the region in
        force and the replicated map once its designation is settled (:meth:`_designation_settled`)."""
        held = self.admission.held
        heard = self.admission.master_heard_at_s
        if held is None or heard is None or self._claimed_term > held.number or held.master_id == self.agent_id:
            return
        if status is None or int(status.phase) != MissionPhase.TRANSPORTING:
            return
        if not master_timeout(heard, stamp_ns * 1e-9, self.rt_master_timeout):
            return
        if expected_master(held, held.number + 1, self.n_agents, self._lost) != self.agent_id:
            return
        self._claim(held, heard, stamp_ns, f"t = {stamp_ns * 1e-9:.2f} s (last heard {heard:.2f} s, "
                    f"timeout {self.rt_master_timeout:g} s)")

    def _claim(self, held: Term, since_s: float, stamp_ns: int, when: str) -> None:
        """Claim term ``held.number + 1`` (stamped ``stamp_ns``): publish the designation, take the master role."""
        term = held.number + 1
        reason = f"failover: {agent_name(held.master_id)} (term {held.number}) silent since t = {since_s:.2f} s"
        if self._claim_pub is None:
            self._claim_pub = self.create_publisher(MasterDesignation, topics.MASTER, LATCHED_QOS)
        msg = MasterDesignation(header=convert.header(convert.ns_to_stamp(stamp_ns)), master_id=self.agent_id,
                                term=term, seed=int(self.scenario.seed), reason=reason)
        self._claim_pub.publish(sign_message(msg, topics.MASTER, self.swarm_key))
        self._claimed_term = term
        self.get_logger().warning(f"claiming term {term} at {when}: {reason}")
        if self.master is not None:
            self.master.destroy()
        self.master = self._master_role(term)

    def _master_role(self, term: int) -> MasterRole:
        """The master role of designation ``term`` (from a designation or a claim): it reads the scans as this run
        writes them (batched or per agent), its own group's batches in-process."""
        return MasterRole(self, self.agent_id, self.n_agents, self.params, term, bounds=self.scenario.bounds,
                          key=self.swarm_key, batch=self.batch_k, batcher=self._batch)

    def take_queued_latched(self) -> int:
        """Take every sample already queued on the latched subscriptions and handle it; returns the count.

        rclpy's events executor takes a subscription's messages only when the middleware reports a
        "new message" event; a transient-local sample whose event was missed (it arrived while the
        subscription was being attached to the executor) then sits in the reader's queue for good,
        and the agent never holds the obstacle map or a plan. Taking the queue directly is harmless
        when there is nothing to take and works with every executor.
        """
        taken = 0
        for sub in self._latched_subs:
            with sub.handle:
                while (info := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                    sub.callback(info[0])
                    taken += 1
        return taken

    def _startup_tick(self) -> None:
        """Lockstep, until the first step is done: retry the step (waiting on the cmd_vel match) and, once
        the executor runs and then every ``scan_resend_period`` while stalled, take queued latched samples."""
        if self.last_step >= 0:
            if self._startup_timer is not None:
                self.destroy_timer(self._startup_timer)
            self._startup_timer = None
            return
        now = time.monotonic()
        if now - self._last_drain >= self.resend_period:
            self._last_drain = now
            if self.take_queued_latched():
                self.get_logger().debug("took latched samples the executor had not delivered")
        self._try_step()
        if self.last_step < 0 and now - self._last_wait_log >= WAIT_LOG_PERIOD:
            self._last_wait_log = now
            self.get_logger().info(f"step 0 not done after {now - self._started_wall:.0f} s: {self.startup_state()}")

    def startup_state(self) -> str:
        """What the node holds and still waits for before its first lockstep step (one line).

        Names the data it has taken (statuses, poses, plans, the obstacle map) and what it sees of
        the graph: publishers of ``/swarm/status`` and ``/swarm/poses``, subscribers matched by its
        ``cmd_vel`` writer. A node that sees the publishers but has taken nothing receives no data
        (a transport problem); one that sees no publishers has not discovered the sim. A shared-memory
        port of this process deleted while in use (:func:`swarm_ros.shm.deleted_in_use`) is named: it
        is the one transport problem known to cause that.
        """
        waits = []
        pending = [k for k in self._statuses if k > self.last_step]
        status = self._statuses[min(pending)] if pending else None
        if status is None:
            waits.append("a /swarm/status")
        else:
            if convert.stamp_to_ns(status.header.stamp) not in self._poses:
                waits.append(f"the /swarm/poses of step {status.step}")
            due = self._goal_due(status) if self.central_plans else None
            if due is not None and due not in self._own_goals:
                waits.append(f"the {topics.goal_topic(self.agent_id)} stamped {due * 1e-9:.2f} s")
            for name, seq, have in (("goals", status.goals_seq, self._goal_plans), ("region", status.region_seq,
                                    self._regions), ("master", status.master_term, self._designations)):
                if seq and seq not in have and not self.central_plans and self.decentral is None:
                    waits.append(f"/swarm/{name} {seq}")
            if (self.master is not None and not self.master.active and status.master_term >= self.master.term
                    and (self._map_points is None
                         or self._map_stamp_ns < self._plan_stamps.get(("goals", int(status.goals_seq)), 0))):
                waits.append(f"the {topics.MAP_POINTS} of the goals in force")
        if self.master is not None and self.master.active:
            waits.extend(self.master.waits())
        if self.decentral is not None:
            waits.extend(self.decentral.waits())
        if self.sensing_source == "simulated" and self._sensor is None:
            waits.append(f"the {topics.OBSTACLES} map")
        if not self._cmd_gate.ready():
            waits.append(f"{self._cmd_pub.topic_name}'s subscribers to match")
        graph = (f"graph: {self.count_publishers(topics.STATUS)} {topics.STATUS} and "
                 f"{self.count_publishers(topics.POSES)} {topics.POSES} publisher(s), cmd_vel matched by "
                 f"{self._cmd_pub.get_subscription_count()}")
        held = (f"taken: {len(self._statuses)} status, {len(self._poses)} poses, {len(self._goal_plans)} goals, "
                f"{len(self._regions)} region, {len(self._designations)} master")
        deleted = _own_deleted_ports()
        lost = f"; DDS shared-memory file(s) deleted in use: {', '.join(deleted)}" if deleted else ""
        return f"waiting for {', '.join(waits) or 'nothing (next status)'}; {held}; {graph}{lost}"

    def _resend(self) -> None:
        """Re-send the current step's scan while the step stalls (scans are best effort).

        At most ``MAX_RESENDS`` times per step and never after the mission ended, so a finished or
        hung run is not flooded; planners ignore duplicates.
        """
        now = time.monotonic()
        if self.last_step >= 0 and not self._ended_logged and now - self._last_progress >= WAIT_LOG_PERIOD and \
                now - self._last_wait_log >= WAIT_LOG_PERIOD:
            self._last_wait_log = now  # a stalled step says what this node waits for (the sim names who stalls)
            self.get_logger().info(f"step {self.last_step + 1} not done after {now - self._last_progress:.0f} s: "
                                   f"{self.startup_state()}")
        if self._last_scan is None or self._scan_pub is None or self._ended_logged or self._resends >= MAX_RESENDS:
            return
        if time.monotonic() - self._last_progress >= self.resend_period:
            if self.timed and self._prev_scan is not None:
                self._send_scan(self._prev_scan)  # timed plans: the planners wait for the step before's
            self._send_scan(self._last_scan)
            self._resends += 1
            self._last_progress = time.monotonic()

    # --- real time --------------------------------------------------------------------------------

    def _control_tick(self, stamp_ns: int) -> None:
        """Real-time mode: act on the poses sample stamped ``stamp_ns`` (ns), the latest plans and scan.

        Driven by the arrival of ``/swarm/poses`` (at most once per dt of sample time), so every
        agent computes from the same pose sample; the sample's stamp is the tick's time, used for the
        output stamps and for the plan switch-over (stamp + plan_latency), which thereby happens on
        the same sample on every agent whatever the delivery delays (the object is fragile).
        """
        if self._last_tick_ns is not None and stamp_ns - self._last_tick_ns < self._min_tick_ns:
            return
        if not self._tick_grid.due(stamp_ns, self.params.dt):
            return  # between this agent's control ticks (control_every): its robot follows the trajectory
        prev_ns, self._last_tick_ns = self._last_tick_ns, stamp_ns
        if self.timed:
            self._control_tick_timed(stamp_ns)
            return
        if self._back_from_away(prev_ns, stamp_ns):
            return
        positions = self._poses[stamp_ns].copy()
        odom_ns = max((q for q in self._odoms if q <= stamp_ns), default=None)
        if odom_ns is not None:
            # own odometry at the sample's instant (the sample's other rows are at it too): the newest one not
            # after it, extrapolated with its twist over the stamp difference, at most ODOM_LEAD_MAX_S (0 when
            # the sim stamps both alike). One stamped after the sample (a stalled agent that took a newer
            # odometry than poses) is not extrapolated backwards: the sample's own row is used then.
            pos, vel = self._odoms[odom_ns]
            lead = min((stamp_ns - odom_ns) * 1e-9, ODOM_LEAD_MAX_S)
            positions[self.agent_id] = pos + vel * lead
        status = self._statuses[max(self._statuses)] if self._statuses else None
        due = stamp_ns - self.plan_latency_ns
        goals_seq = max((q for q in self._goal_plans if self._plan_stamps.get(("goals", q), 0) <= due), default=0)
        region_seq = max((q for q in self._regions if self._plan_stamps.get(("region", q), 0) <= due), default=0)
        term = max(self._designations, default=0)
        self._apply_plans(goals_seq, region_seq, term, int(status.step) if status else 0)
        scan = None
        if self.sensing_source == "topic" or self._sensor is not None:
            scan = self._sense(positions, stamp_ns)
        self._command(positions, stamp_ns)
        self.steps_done += 1
        if self.master is not None and self.master.active:
            if scan is not None:
                self.master.add_own_scan(scan)
            if self._designation_settled(stamp_ns) and self._master_may_plan(stamp_ns):
                self.master.plan_latest(positions, stamp_ns, int(status.step) if status else self.steps_done,
                                        poses_at=self._poses.get)
        self._maybe_claim_realtime(stamp_ns, status)

    def _back_from_away(self, prev_ns: int | None, stamp_ns: int) -> bool:
        """Real time: True while this agent re-syncs after being away itself. Between the pose sample it acted on
        last (``prev_ns``) and this one it was stopped or starved for the master timeout or more (the rule the
        others judge a master by, :func:`swarm_core.protocol.master_timeout`), so a new term may have been
        claimed meanwhile and its designation and regions may still be queued. For 2 plan latencies of sample
        time it then takes every queued latched sample and does nothing else: no command from its stale view
        (world_sim lets its robot free-wheel with the object until a command from after its return,
        ``SimFaults.stale_after_resume``), no plan, no claim. Measured before: the master resumed after
        ``freeze:master@38+5`` drove its robot 0.6 s to its 5-s-old goal before it took the term-2
        designation (62 mm, broken; 1 run of 5)."""
        if prev_ns is not None and master_timeout(prev_ns * 1e-9, stamp_ns * 1e-9, self.rt_master_timeout):
            self._away_until_ns = stamp_ns + 2 * self.plan_latency_ns
            self.get_logger().warning(f"away from t = {prev_ns * 1e-9:.2f} s to {stamp_ns * 1e-9:.2f} s: taking "
                                      f"the queued plans before acting again (until {self._away_until_ns * 1e-9:.2f} s)")
        if stamp_ns >= self._away_until_ns:
            return False
        self.take_queued_latched()
        return True

    def _master_may_plan(self, stamp_ns: int) -> bool:
        """Real time: a master that has itself been silent for the master timeout (the rule the others judge it
        by, :func:`swarm_core.protocol.master_timeout` on the stamps of its designation and plans: it was frozen
        or starved) may have been replaced while it was away. It takes every queued designation first, and
        plans again only after 2 plan latencies of sample time without seeing a newer term (it steps down at
        once when it does). Without this, a master resumed after a freeze planned once more under its old term
        before it read the successor's designation, and its own robot drove to that plan (62 mm, broken)."""
        assert self.master is not None
        heard = self.admission.master_heard_at_s
        if self._resync_since_ns is None:
            if heard is None or not master_timeout(max(heard, self._resynced_s), stamp_ns * 1e-9,
                                                   self.rt_master_timeout):
                return True
            self._resync_since_ns = stamp_ns
            self.get_logger().warning(f"master (term {self.master.term}) silent since t = {heard:.2f} s (now "
                                      f"{stamp_ns * 1e-9:.2f} s): taking queued designations before planning again")
        self.take_queued_latched()
        if not self.master.active:
            self._resync_since_ns = None
            return False
        if stamp_ns - self._resync_since_ns < 2 * self.plan_latency_ns:
            return False
        self._resync_since_ns = None
        self._resynced_s = stamp_ns * 1e-9  # heard as of now: its next plan follows
        self.get_logger().info(f"master (term {self.master.term}): no newer term seen; planning again")
        return True

    def _take_released(self, released: Iterable[tuple[str, Any]]) -> None:
        """Hand what the network model released to the timed roles: scans to the master role (if any), the
        rest (plans, poses) to the timed agent."""
        for kind, value in released:
            if kind == "scan":
                if self.tmaster is not None:
                    j, stamp_step, points = value
                    self.tmaster.receive_scan(j, stamp_step, points)
            else:
                self.tagent.receive(kind, value)

    def _own_row(self, positions: np.ndarray, stamp_ns: int) -> np.ndarray:
        """Real time: ``positions`` with the own row from the newest odometry not after the sample (see
        :meth:`_control_tick`)."""
        odom_ns = max((q for q in self._odoms if q <= stamp_ns), default=None)
        if odom_ns is not None:
            pos, vel = self._odoms[odom_ns]
            positions[self.agent_id] = pos + vel * min((stamp_ns - odom_ns) * 1e-9, ODOM_LEAD_MAX_S)
        return positions

    def _control_tick_timed(self, stamp_ns: int) -> None:
        """Real time under timed plans: what the model has handed over by the sample's time, the goal at
        that time, the master role once due, sense, Eq. 1 against the agent's view (with a command
        trajectory whose samples follow the circle path, :meth:`AgentBrain.advance_to`), then the master's
        confirm / hold / plan by its clock (:meth:`TimedMaster.replan_due`)."""
        t = self._sent_at(stamp_ns)
        step = self.net.send_step(stamp_ns)
        positions = self._own_row(self._poses[stamp_ns].copy(), stamp_ns)
        status = self._statuses[max(self._statuses)] if self._statuses else None
        self._applied_term = max(self._designations, default=0)
        self._offer_master_scans(step + 1)
        self._take_released(self.net.take(t))
        self.tagent.advance(t)
        if self.tmaster is None and self.master is not None and self.tagent.master_due(t):
            self._take_up_timed_master(step)
        scan = None
        if self.sensing_source == "topic" or self._sensor is not None:
            scan = self._sense(positions, stamp_ns)
        transporting = status is not None and int(status.phase) == MissionPhase.TRANSPORTING
        view = self.tagent.view(t, positions[self.agent_id], transporting, self.scenario.starts) \
            if self._pose_net else positions
        v = self.brain.command(view)
        samples = None
        if self._traj_pub is not None:
            dt = self.params.dt
            follow = [(t + j * dt, lambda b, tt=t + j * dt: b.advance_to(tt)) for j in range(1, self.cmd_horizon)]
            samples = predict_commands(self.brain, view, v, dt, self.cmd_horizon, t0=t, pending=follow)
        self._publish_command(stamp_ns, v, samples)
        self.net.receive("pose", MOCAP, step, stamp_ns, ("pose", (t, self._poses[stamp_ns].copy())),
                         sizes.pose_bytes(self.n_agents))
        self.steps_done += 1
        if self.tmaster is None or self.master is None or scan is None or status is None:
            return
        for seq, knots in self.tmaster.confirm(self.n_agents, t):
            self.brain.hold_path(seq, knots)
        if not transporting:
            return
        if self.tmaster.last_plan_dec is None and not (self.master.region_writer_ready()
                                                        and self._designation_settled(stamp_ns)):
            return  # the first plan of the term waits until every agent can take it (see _designation_settled)
        arrived = self.master.schedule.arrived(self.tmaster.region.mode, float(status.distance_to_target))
        own = convert.scan_to_world_points(scan, positions[self.agent_id], self.own_scan_topic)
        decision = self.tmaster.step(step, t, self.n_agents, None, arrived, own)
        if decision.region is not None:
            self.master.publish_timed(decision.region, convert.ns_to_stamp(stamp_ns))

    def _designation_settled(self, stamp_ns: int) -> bool:
        """Real time: True once the master's designation is 2 plan latencies old on the sample clock.

        An agent that takes the new master's first region before the designation rejects it for good
        (swarm_core.admission: no designation), and one that has not discovered the new writer holds it
        back; both would switch late and break the object. The formation is loaded and holds still
        meanwhile, so waiting costs only that time."""
        assert self.master is not None
        designation = self._designations.get(self.master.term)
        if designation is None:
            return False
        return stamp_ns >= convert.stamp_to_ns(designation.header.stamp) + 2 * self.plan_latency_ns


_deleted_cache: tuple[float, list[str]] = (-math.inf, [])


def _own_deleted_ports(max_age_s: float = 1.0) -> list[str]:
    """:func:`swarm_ros.shm.deleted_in_use` of this process, read at most once per ``max_age_s`` (wall s): the
    members of a group process log their waits at once, and each read is the whole ``/proc/self/maps``
    (py-spy at N = 300: a quarter of a stalled group's time)."""
    global _deleted_cache
    now = time.monotonic()
    if now - _deleted_cache[0] >= max_age_s:
        _deleted_cache = (now, shm.deleted_in_use())
    return _deleted_cache[1]


def probe_agent_id() -> int | None:
    """Read the ``agent_id`` parameter from the command line before the node is built (for naming)."""
    probe = rclpy.create_node("_agent_probe", start_parameter_services=False, enable_rosout=False)  # hidden name
    try:
        value = probe.declare_parameter("agent_id", -1).value
    finally:
        probe.destroy_node()
    return int(value) if isinstance(value, int) and value >= 0 else None


def main(args: list[str] | None = None) -> None:
    """Entry point ``lib/swarm_agent/agent_node``."""
    sys.exit(run_node_main("agent_node", lambda: [AgentNode(probe_agent_id())], args))


if __name__ == "__main__":
    main()
