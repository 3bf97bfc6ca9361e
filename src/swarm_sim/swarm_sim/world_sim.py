"""``world_sim``: the simulated world of the transport swarm (``lib/swarm_sim/world_sim``).

One node, :class:`WorldSimNode`, a thin wrapper around :class:`swarm_core.roles.WorldModel`:

* publishes ``/clock`` (it owns sim time, so it runs on wall time itself), ``/world/obstacles``
  (latched), ``/robot_<i>/odom`` (nav_msgs/Odometry, ``world`` -> ``robot_<i>/base_link``),
  ``/swarm/poses`` (PoseArray, index = agent id), ``/swarm/object`` (ObjectState),
  ``/swarm/status`` (MissionStatus) and ``/swarm/markers`` (MarkerArray, every ``markers_period``);
* integrates every robot from its ``/robot_<i>/cmd_vel`` (TwistStamped, frame ``world``, Eq. 1
  computed by the agent), runs the object / fragility model, detects collisions;
* follows the goals, regions, load request and master designation to track the mission phase and
  to place the object (``WorldModel.load_object``, not on lost robots) exactly as docs/ARCHITECTURE.md
  "Decision steps" and :class:`swarm_core.mission.HeadlessMission` do; after a Phase 1 re-plan (agent
  loss, :class:`swarm_core.protocol.LossAction` REPLAN) it is FORMING again and takes the central
  node's next goals seq (:meth:`WorldSimNode._replan`);
* records every topic of the run into ``<out_dir>/bag`` (:class:`swarm_sim.recorder.TopicRecorder`,
  log_time = sim time) and finalises the bag at mission end and on SIGINT/SIGTERM.

Modes (parameter ``mode``):

``lockstep``
    Deterministic, as fast as the nodes go. Step k: publish ``/clock`` t_k, odometry, poses, object,
    status; then wait until the recorder holds every agent's step-k ``cmd_vel`` (stamp t_k), the
    step-k ``/swarm/step_ack`` of the planner in charge and every plan that ack names (and, briefly,
    every step-k scan, so the bag misses nothing); then integrate to t_{k+1}. Strategy ``centralized``:
    the central node stays the planner in charge all the way (its Phase 2 start names no master), and
    the barrier also waits for its N ``/robot_<i>/goal`` stamped t_k (recorded in the bag). Strategy
    ``decentralized`` (no central node, ``expect_central:=false``): no planner acks; the barrier waits for
    the N ``/robot_<i>/decision`` of step k (each agent's ack, sent once its rounds with its neighbours are
    over), checks they agree, fails the mission with their failure reason or a blocked circle, and takes
    what they hold from k + 1 (each agent's own goal, the load centre, the Phase 2 start, the region mode);
    the agents' ``/robot_<i>/flood`` and ``/robot_<i>/consensus`` rounds are recorded in the bag.
``realtime``
    A wall-clock timer steps the world every ``dt / rate`` wall seconds. Over the period starting
    at t_k each robot runs the sample in force of its agent's newest command trajectory
    (``/robot_<i>/cmd_trajectory``, :class:`swarm_core.command_trajectory.TrajectoryFollower`), so a
    command that misses its period costs the agent's prediction error, not a period on the old
    velocity; a robot whose agent sends none runs on its latest ``cmd_vel``. Faults (``faults``) hit at
    the step the clock reaches, without holding it; the agents fail over on their own
    (:mod:`swarm_sim.sim_faults`), and the sim records each claim it accepts.

The clock does not start until every expected node is matched (agents' cmd_vel/scan publishers and
their status/poses/odometry subscriptions, the central node's publishers); after
``discovery_timeout`` wall seconds the node fails naming who is missing.

Exit code: 0 arrived, 1 mission failed (reason in the final status), 2 bad parameters, 130 interrupted.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import time
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Header
from swarm_core.admission import NO_MASTER
from swarm_core.command_trajectory import TrajectoryFollower
from swarm_core.errors import ConfigError
from swarm_core.launch_defaults import WORLD_SIM as SIM_DEFAULTS
from swarm_core.phase2 import translate_goals
from swarm_core.protocol import (LossAction, Schedule, Term, distance_to_target, load_counts, master_heard_s,
                                 phase_after_replan, phase_in_force, planner_in_charge, realtime_gone_before_loading)
from swarm_core.realtime_margins import realtime_margins
from swarm_core.reasons import blocked_reason, broken_reason, collision_reason, timeout_reason
from swarm_core.roles import WorldModel
from swarm_core.scenario import Scenario
from swarm_core.strategies import check_ros_supported
from swarm_core.vocabulary import CENTRAL, REGION_MODES, MissionPhase, agent_name
from swarm_msgs.msg import (AgentDecision, AgentGoal, CommandTrajectory, GoalAssignment, MasterDesignation, MissionStatus, ObjectLoad, ObjectState, ObstacleMap,
                            Rejection, StepAck, VirtualRegion)
from swarm_ros import startup_gate, topics
from swarm_ros.admission import Admission, load_swarm_key
from swarm_ros.batch import declare_batch
from swarm_ros.cdr import ClockTemplate, OdometryTemplate, PoseArrayTemplate, read_stamp, read_twist_stamped
from swarm_ros.convert import array_to_polygon, msg_to_trajectory, ns_to_stamp, object_state_msg
from swarm_ros.node_common import declare_mission, executor_of, init_ros, teardown_ros
from swarm_ros.qos import (EVENTS_QOS, LATCHED_QOS, RECORD_LATCHED_QOS, RECORD_RELIABLE_QOS,
                           RECORD_SENSOR_QOS, STATE_QOS, command_watch_lease_s,
                           command_watch_qos)
from visualization_msgs.msg import MarkerArray

from swarm_sim.agent_inputs import AgentInputs
from swarm_sim.sim_faults import SimFaults

if TYPE_CHECKING:
    from swarm_sim.recorder import TopicRecorder

EXIT_ARRIVED = 0
EXIT_FAILED = 1
EXIT_CONFIG = 2
EXIT_INTERRUPTED = 130

MODES = ("lockstep", "realtime")
#: Real time: most steps one timer tick takes to catch up with the wall clock (see WorldSimNode._realtime_tick).
REALTIME_CATCH_UP = 4
EXECUTORS = ("events", "single_threaded")
WORLD_FRAME = topics.WORLD_FRAME
_NS = 1_000_000_000


def yaw_quaternion(yaw: float) -> Quaternion:
    """Rotation about z by ``yaw`` rad."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def _stamp_s(stamp: Time) -> float:
    """A header stamp in s."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def _endpoint_owners(namespace: str, name: str) -> list[str]:
    """Whom a reader serves: ``/robot_<i>`` for an agent (its namespace), every member ``/robot_<i>`` for an
    ``agent_group`` process's own node (it reads the shared per-step topics for its members,
    :func:`swarm_ros.topics.group_members`), ``/central`` for the central node, else the full name."""
    namespace = "/" + namespace.strip("/")
    if namespace.startswith("/robot_"):
        return [namespace]
    members = topics.group_members(name)
    if members:
        return ["/" + agent_name(i) for i in members]
    return [namespace.rstrip("/") + "/" + name]


class _Barrier:
    """What the lockstep barrier of one step still waits for (filled by the recorder hooks)."""

    __slots__ = ("step", "stamp_ns", "cmds", "n_cmds", "scans", "goals", "decisions", "ack", "ready_since")

    def __init__(self, n: int) -> None:
        self.step = -1
        self.stamp_ns = -1
        self.cmds = np.zeros((n, 2))
        self.n_cmds = 0  # agents whose step command is in (NaN rows of cmds are the others)
        self.scans = np.zeros(n, dtype=bool)
        self.goals = np.zeros(n, dtype=bool)  # centralized: the central node's /robot_<i>/goal of this step
        self.decisions: list[AgentDecision | None] = [None] * n  # decentralized: every agent's decision of this step
        self.ack: StepAck | None = None
        self.ready_since: float | None = None

    def reset(self, step: int, stamp_ns: int) -> None:
        self.step = step
        self.stamp_ns = stamp_ns
        self.cmds[:] = np.nan
        self.n_cmds = 0
        self.scans[:] = False
        self.goals[:] = False
        self.decisions = [None] * len(self.decisions)
        self.ack = None
        self.ready_since = None


#: Wall s a cmd_vel writer stays without liveliness (after its lease ran out) before its agent is taken as dead.
LIVELINESS_GRACE_S = 2.0
#: Wall s after which, before the clock starts, a cmd_vel writer that lost its liveliness but is still matched
#: counts as alive: longer than Fast DDS's participant lease (20 s by default), so its participant is still
#: announcing itself (a dead or stopped one would have left the graph) and Fast DDS missed reporting the
#: recovery. Seen at N = 1000 under the start-up's load: 15 agents stayed "lost" for 430 s while they ran.
LIVELINESS_STALE_S = 30.0
#: The launcher's node, whose /swarm/status reader the clock waits for with ``expect_launcher``.
LAUNCHER_NODE = "/launcher"
#: Lockstep steps whose wall time scales the liveliness grace (:meth:`WorldSimNode._liveliness_grace`).
STEP_WALLS_KEPT = 20

class WorldSimNode(Node):
    """The world: integration, object and fragility model, mission phase, ``/clock`` and the recording.

    Parameters (all declared and validated; wall seconds unless said):

    ``scenario`` (str, built-in name or YAML path), ``n_agents`` (int, 0 = the scenario's),
    ``seed`` (int, -1 = the scenario's), ``overrides`` (str, YAML mapping of Params fields),
    ``mode`` ("lockstep" | "realtime"), ``rate`` (float > 0, realtime factor; 1 = real time),
    ``out_dir`` (str, the bag goes to ``<out_dir>/bag``), ``record`` (bool),
    ``expect_central`` (bool, wait for the central node), ``expect_launcher`` (bool, wait for the launcher's
    ``/swarm/status`` reader, node ``/launcher``), ``discovery_timeout`` (s),
    ``step_timeout`` (s without progress before the mission fails naming the silent nodes),
    ``scan_grace`` (s the barrier waits for missing best-effort scans once all else is in),
    ``markers_period`` (sim s between MarkerArrays, 0 = none), ``resend_period`` (s a lockstep step
    may stall before its state is re-sent, for a subscriber matched late), ``executor`` ("events" |
    "single_threaded"), ``faults`` (str, comma-separated ``--fault`` specs), ``realtime_master_timeout``
    (sim s, real time: the agents' failover timeout, used by the sim's admission to judge a claim;
    -1 = :func:`swarm_core.realtime_margins.realtime_margins` at ``rate``). ``use_sim_time`` must stay false.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("world_sim", **kwargs)
        # its participant and ports exist: the rest only adds endpoints (about 4 per agent), which took minutes
        # at N = 1000 under the start-up's load while every other process waited for the gate
        startup_gate.release()
        self.exit_code = EXIT_ARRIVED
        self.done = False
        self._declare_and_validate()
        s, p = self.scenario, self.params
        self.n = s.n_agents
        self.dt_ns = int(round(p.dt * _NS))
        self.world = WorldModel(s, self.seed)
        self.schedule = Schedule.of(p)
        self.phase = MissionPhase.PLANNING
        self.failure = ""
        self.arrival_decided = False
        self.target = np.asarray(s.target, dtype=np.float64)
        self.start_distance = float(np.hypot(*(s.starts.mean(axis=0) - self.target)))
        self.max_steps = int(math.ceil(p.max_time / p.dt))
        # plans received (by the recorder's raw subscriptions) and in force
        self.goal_plans: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # seq -> (center, goals)
        self.regions: dict[int, tuple[np.ndarray, float, int]] = {}  # seq -> (center, radius, mode code)
        self.loads: dict[int, np.ndarray] = {}  # seq -> center
        self.designations: dict[int, int] = {}  # term -> master id
        self.in_force = {"goals": 0, "region": 0, "load": 0, "master": 0}
        self.applied_region = 0
        self._applied_goals = 0  # the goals seq applied (a Phase 1 re-plan brings a higher one)
        self._replan_load = 0  # the load seq in force at the last Phase 1 re-plan (protocol.load_counts)
        self.master_id = -1
        self.goals: np.ndarray | None = None
        self.goal_ref: np.ndarray | None = None
        self.plan_center: np.ndarray | None = None
        self._goals_region = -1
        self._published_step = -1
        self._next_behind_log = 0.0  # wall s (monotonic) of the next "not sustained" warning
        self._not_alive_since: dict[int, float] = {}  # agent -> wall s its cmd_vel writer lost its liveliness
        #: wall s: the liveliness lease this node's cmd_vel readers request (longer in a large run; qos module)
        self.watch_lease_s = command_watch_lease_s(self.n)
        #: agents with a cmd_vel writer that offered QoS the sim's reader cannot take (no liveliness lease, ...)
        self.incompatible_cmd_vel: set[int] = set()
        self._start_flaps = [0, 0]  # cmd_vel liveliness losses and recoveries before the clock started
        self._not_alive_sim_ns: dict[int, int] = {}  # agent -> sim ns (step index x dt) when the loss was reported
        self._step_had_death = False  # lockstep: an unscheduled death was taken in the step under way
        self._step_walls: deque[float] = deque(maxlen=STEP_WALLS_KEPT)  # lockstep: wall s of the last steps
        self._agents_seen: set[int] = set()  # discovery: agents whose cmd_vel and scan publishers were found
        self._last_wait_log = 0.0
        self.last_publish_wall = time.monotonic()
        self.resends = 0
        self.started = False
        self.step_started_wall = time.monotonic()
        self.wall_start: float | None = None
        self.next_marker_ns = 0
        self.dropped_scans = 0
        self.latest_cmds = np.zeros((self.n, 2))
        #: real time: the robots follow their agents' command trajectories between messages
        self.follower = TrajectoryFollower(self.n)
        self.barrier = _Barrier(self.n)
        self._all_ids: list[int] = list(range(self.n))  # the barrier's acting agents when no fault silences one
        self._waiting_master_pub = False
        self._hold_timer: Timer | None = None
        self._fault_step_done = -1  # the last step whose faults and liveness were decided
        self._rt_silent: list[int] = []  # real time: the robots faults silence at this step
        self._last_liveness_check = 0.0
        self._build_publishers()
        #: faults (launcher --fault) and lockstep liveness: who the barrier waits for (sim_faults)
        self.faults = SimFaults(self, self.n, p, self.fault_specs)
        # command messages pass the acceptance rules (swarm_core.admission) before the sim uses them;
        # rejected ones are published on /swarm/rejections and so marked in the bag
        #: strategy centralized: the central node plans all the way and sends every agent its goal each period
        self.central_plans = p.strategy == "centralized"
        #: strategy decentralized: no central node, no master; every agent decides and acks its own step
        self.decentral = p.strategy == "decentralized"
        self.admission = Admission(self, self.n, key=self.swarm_key, on_reject=self._on_rejected,
                                   central_plans=self.central_plans,
                                   master_timeout_s=p.master_timeout if self.mode == "lockstep" else self.rt_master_timeout,
                                   dt=p.dt, lost=lambda: sorted(self.faults.health.lost),
                                   realtime=self.mode == "realtime")
        #: real time: per term, the stamps (sim s) of its designation and newest plan (the failover record)
        self._term_heard_s: dict[int, float] = {}
        self.recorder: TopicRecorder | None = None
        self._build_recorder()
        self._publish_obstacles()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.created_wall = time.monotonic()
        self._discovery_timer = self.create_timer(0.02, self._check_discovery, clock=steady)
        self._watchdog = self.create_timer(0.25, self._watch, clock=steady)
        self._rt_timer: Timer | None = None
        self.get_logger().info(
            f"world_sim: scenario '{s.name}', N = {self.n}, seed {self.seed}, {self.mode}"
            f"{f' x{self.rate:g}' if self.mode == 'realtime' else ''}, "
            f"{'recording to ' + self.bag_dir if self.record else 'not recording'}; waiting for nodes")

    # ------------------------------------------------------------------------------ parameters
    def _declare_and_validate(self) -> None:
        if self.get_parameter("use_sim_time").value:
            raise ConfigError("use_sim_time", "world_sim publishes /clock itself and must run on wall time",
                              "do not set use_sim_time for world_sim (only for the agents and the central node)")
        self.scenario: Scenario = declare_mission(self)
        self.mode = self.declare_parameter("mode", "lockstep").value
        self.rate = float(self.declare_parameter("rate", 1.0).value)
        out_dir = self.declare_parameter("out_dir", "").value
        # defaults: swarm_core.launch_defaults.WORLD_SIM (the launcher's and config/default.yaml's too)
        self.record = bool(self.declare_parameter("record", bool(SIM_DEFAULTS["record"])).value)
        self.expect_central = bool(self.declare_parameter("expect_central", True).value)
        #: the launcher (scripts/launch_swarm.py) watches /swarm/status from its node /launcher: wait for that
        #: reader too, or a short fast run (N = 6 in groups: 600 steps in 2.9 s) ends before it has matched
        self.expect_launcher = bool(self.declare_parameter("expect_launcher", False).value)
        self.discovery_timeout = float(self.declare_parameter(
            "discovery_timeout", float(SIM_DEFAULTS["discovery_timeout"])).value)
        self.step_timeout = float(self.declare_parameter("step_timeout", float(SIM_DEFAULTS["step_timeout"])).value)
        self.scan_grace = float(self.declare_parameter("scan_grace", float(SIM_DEFAULTS["scan_grace"])).value)
        self.markers_period = float(self.declare_parameter(
            "markers_period", float(SIM_DEFAULTS["markers_period"])).value)
        self.resend_period = float(self.declare_parameter("resend_period", 2.0).value)
        self.executor_kind = self.declare_parameter("executor", "events").value
        self.fault_specs = str(self.declare_parameter("faults", "").value)
        self.rt_master_timeout = float(self.declare_parameter("realtime_master_timeout", -1.0).value)
        self.swarm_key = load_swarm_key(self)
        if self.executor_kind not in EXECUTORS:
            raise ConfigError("executor", f"unknown executor '{self.executor_kind}'", f"use one of: {', '.join(EXECUTORS)}")
        if self.mode not in MODES:
            raise ConfigError("mode", f"unknown mode '{self.mode}'", f"use one of: {', '.join(MODES)}")
        for field, value, fix in (("rate", self.rate, "pass rate:=1.0 (1 = real time, 10 = ten times faster)"),
                                  ("discovery_timeout", self.discovery_timeout, "pass discovery_timeout:=60.0"),
                                  ("step_timeout", self.step_timeout, "pass step_timeout:=30.0"),
                                  ("resend_period", self.resend_period, "pass resend_period:=2.0")):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(field, f"must be a positive number, got {value}", fix)
        for field, value in (("scan_grace", self.scan_grace), ("markers_period", self.markers_period)):
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(field, f"must be >= 0, got {value}", f"pass {field}:=0.5 (0 disables)")
        if self.record and not out_dir:
            raise ConfigError("out_dir", "is empty but record is true", "pass out_dir:=runs/my_run or record:=false")
        self.params = self.scenario.params
        check_ros_supported(self.params, lockstep=self.mode == "lockstep", faults=bool(self.fault_specs.strip()))
        if not (self.rt_master_timeout == -1.0 or (math.isfinite(self.rt_master_timeout) and self.rt_master_timeout > 0)):
            raise ConfigError("realtime_master_timeout", f"must be > 0 s or -1 (derived), got {self.rt_master_timeout}",
                              "pass realtime_master_timeout:=3.0")
        if self.rt_master_timeout == -1.0:  # the agents' timeout at this rate (the launcher passes it to both)
            self.rt_master_timeout = realtime_margins(self.rate, self.params.dt, self.params.replan_period).master_timeout
        #: lockstep agent groups write their members' cmd_vel and scans as batches (swarm_ros.batch; 0 = per agent)
        self.batch_k = declare_batch(self, self.mode == "lockstep", self.params)
        self.seed = int(self.scenario.seed)
        self.out_dir = out_dir
        self.bag_dir = os.path.join(out_dir, "bag") if out_dir else ""
        if self.record and os.path.exists(self.bag_dir):
            raise ConfigError("out_dir", f"'{self.bag_dir}' already exists", "choose a new out_dir or delete the old run")

    # ------------------------------------------------------------------------------ set-up
    def _build_publishers(self) -> None:
        self.clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, STATE_QOS)
        self.obstacles_pub = self.create_publisher(ObstacleMap, topics.OBSTACLES, LATCHED_QOS)
        self.odom_pubs = [self.create_publisher(Odometry, topics.odom_topic(i), STATE_QOS) for i in range(self.n)]
        self.poses_pub = self.create_publisher(PoseArray, topics.POSES, STATE_QOS)
        self.object_pub = self.create_publisher(ObjectState, topics.OBJECT, STATE_QOS)
        self.status_pub = self.create_publisher(MissionStatus, topics.STATUS, STATE_QOS)
        self.markers_pub = self.create_publisher(MarkerArray, topics.MARKERS, STATE_QOS)
        self.rejections_pub = self.create_publisher(Rejection, topics.REJECTIONS, EVENTS_QOS)
        # reusable messages (mutated in place every step)
        q = yaw_quaternion(self.params.beta)
        self._odoms = []
        for i in range(self.n):
            o = Odometry()
            o.header.frame_id = WORLD_FRAME
            o.child_frame_id = topics.base_link_frame(i)
            o.pose.pose.orientation = q
            self._odoms.append(o)
        self._poses = PoseArray(header=Header(frame_id=WORLD_FRAME),
                                poses=[Pose(orientation=q) for _ in range(self.n)])
        self._cos_b, self._sin_b = math.cos(self.params.beta), math.sin(self.params.beta)
        self._odom_tpl = [OdometryTemplate(o) for o in self._odoms]
        self._poses_tpl = PoseArrayTemplate(self._poses)
        self._clock_tpl = ClockTemplate()

    def _build_recorder(self) -> None:
        """Raw subscriptions for every topic others publish (also the barrier's inputs), own topics direct."""
        subs: list[tuple[str, str, QoSProfile, Any]] = []
        own = [self.clock_pub, self.obstacles_pub, *self.odom_pubs, self.poses_pub, self.object_pub,
               self.status_pub, self.markers_pub, self.rejections_pub, self.faults.pub]
        if self.record:
            from swarm_sim.recorder import TopicRecorder  # noqa: PLC0415 (only when recording)
            os.makedirs(self.out_dir, exist_ok=True)
            self.recorder = TopicRecorder(self, self.bag_dir, time_fn=self._sim_ns)
            for pub in own:
                self.recorder.add_published(pub)
        #: each agent's cmd_vel writer (or its group's batch writer) offers a liveliness lease
        #: (qos.AGENT_COMMAND_QOS); its one reader here requests it (the reader's lease is the one Fast DDS checks):
        #: so the sim learns within about a second that an agent's process is gone or stopped (the graph keeps a
        #: SIGKILLed participant about 20 s). One reader, not a second one for the lease: Fast DDS addresses a
        #: writer's samples to its reader only when it has one (else to every reader of this participant, about 3N
        #: of them; qos module docstring)
        self.inputs = AgentInputs(self, self.n, self.batch_k, command_watch_qos(self.mode == "lockstep", self.watch_lease_s),
                                  self.recorder, self._sim_ns, self._on_cmd, self._on_scan, self._on_liveliness,
                                  self._on_incompatible_cmd_vel)
        for i in range(self.n):
            if self.central_plans:
                subs.append((topics.goal_topic(i), "swarm_msgs/msg/AgentGoal", RECORD_LATCHED_QOS,
                             lambda _t, data, _ns, i=i: self._on_agent_goal(i, data)))
            if self.decentral:
                subs += [(topics.decision_topic(i), "swarm_msgs/msg/AgentDecision", RECORD_LATCHED_QOS,
                          lambda _t, data, _ns, i=i: self._on_decision(i, data)),
                         (topics.flood_topic(i), "swarm_msgs/msg/NeighbourFlood", RECORD_LATCHED_QOS, None),
                         (topics.consensus_topic(i), "swarm_msgs/msg/ConsensusState", RECORD_LATCHED_QOS, None)]
            if self.mode == "realtime":  # agents send trajectories only in real time
                subs.append((topics.cmd_trajectory_topic(i), "swarm_msgs/msg/CommandTrajectory", RECORD_SENSOR_QOS,
                             lambda _t, data, _ns, i=i: self._on_trajectory(i, data)))
        subs += [
            (topics.GOALS, "swarm_msgs/msg/GoalAssignment", RECORD_LATCHED_QOS, self._admitted(self._on_goals)),
            (topics.REGION, "swarm_msgs/msg/VirtualRegion", RECORD_LATCHED_QOS, self._admitted(self._on_region)),
            (topics.LOAD, "swarm_msgs/msg/ObjectLoad", RECORD_LATCHED_QOS, self._admitted(self._on_load)),
            (topics.MASTER, "swarm_msgs/msg/MasterDesignation", RECORD_LATCHED_QOS, self._admitted(self._on_master)),
            (topics.MAP_POINTS, "sensor_msgs/msg/PointCloud2", RECORD_LATCHED_QOS, None),
            (topics.MAP_DELTA, "sensor_msgs/msg/PointCloud2", RECORD_LATCHED_QOS, None),  # the map replica (failover)
            (topics.STEP_ACK, "swarm_msgs/msg/StepAck", RECORD_RELIABLE_QOS, self._admitted(self._on_ack)),
        ]
        for topic in (topics.GOALS, topics.REGION, topics.LOAD, topics.MASTER):
            self.admission.watch(topic, RECORD_LATCHED_QOS)
        self.admission.watch(topics.STEP_ACK, RECORD_RELIABLE_QOS)
        if self.recorder is not None:
            for topic, typ, qos, hook in subs:
                self.recorder.add(topic, typ, qos, on_message=hook)
        else:
            from swarm_sim.recorder import get_message  # noqa: PLC0415
            for topic, typ, qos, hook in subs:
                cb = (lambda data, h=hook, t=topic: h(t, data, self._sim_ns())) if hook else (lambda data: None)
                self.create_subscription(get_message(typ), topic, cb, qos, raw=True)
        self._subs = {sub.topic_name: sub for sub in self.subscriptions}

    def _admitted(self, handler: Any) -> Any:
        """A recorder hook that passes the sample through the acceptance rules before ``handler``."""
        def hook(topic: str, data: bytes, ns: int) -> None:
            self.admission.admit(topic, data, lambda _msg: handler(topic, data, ns))
        return hook

    def _on_rejected(self, topic: str, publisher: str | None, decision: Any, number: int, digest: str) -> None:
        """Mark a rejected command sample in the bag: a swarm_msgs/Rejection on /swarm/rejections."""
        t_ns = self._sim_ns()
        msg = Rejection(header=Header(stamp=ns_to_stamp(t_ns), frame_id=WORLD_FRAME), topic=topic,
                        publisher=publisher or "", reason=decision.reason, detail=decision.detail,
                        number=max(0, int(number)), digest=digest)
        self._pub(self.rejections_pub, msg, t_ns)

    def destroy_node(self) -> None:
        self.admission.destroy()
        super().destroy_node()

    def _sim_ns(self) -> int:
        """Current sim time t_k in ns (log time of everything recorded during step k)."""
        return self.world.step_index * self.dt_ns

    def _publish_obstacles(self) -> None:
        s = self.scenario
        msg = ObstacleMap(header=Header(stamp=ns_to_stamp(0), frame_id=WORLD_FRAME), scenario=s.name,
                          bounds=array_to_polygon(s.bounds), obstacles=[array_to_polygon(o) for o in s.obstacles],
                          target=Point(x=float(self.target[0]), y=float(self.target[1]), z=0.0))
        self._pub(self.obstacles_pub, msg, 0)

    def _pub(self, pub: Any, msg: Any, t_ns: int, records: list[tuple[Any, Any, int]] | None = None) -> None:
        """Publish ``msg`` (a message or its CDR bytes) and record the same bytes (serialised once).

        ``records``: append (publisher, bytes, t_ns) there instead of recording now (:meth:`_publish_state`
        records once the step is out)."""
        data = msg if isinstance(msg, bytes) else serialize_message(msg)
        pub.publish(data)
        if records is not None:
            records.append((pub, data, t_ns))
        elif self.recorder is not None:
            self.recorder.record(pub, data, t_ns)

    # ------------------------------------------------------------------------------ discovery
    def missing_peers(self, full: bool = True) -> list[str]:
        """Who the clock still waits for: one short phrase per missing node or endpoint.

        ``full`` False skips the agents whose publishers an earlier call found (and whose liveliness has not
        been lost since): the check runs every 20 ms, and at N = 1000 a full pass (2 N matched-count calls)
        took seconds under the start-up's load, which starved the node's other callbacks, Ctrl-C included.
        The clock starts only after a full pass finds nothing missing (:meth:`_check_discovery`)."""
        missing: list[str] = []
        now = time.monotonic()
        for i in range(self.n):
            if not full and i in self._agents_seen and i not in self._not_alive_since:
                continue
            if self.inputs.cmd_sub(i).get_publisher_count() < 1:
                missing.append(f"{agent_name(i)} (no publisher on {self.inputs.cmd_topic(i)}"
                               f"{'; one offers incompatible QoS, see the error above' if i in self.incompatible_cmd_vel else ''})")
            elif self.inputs.scan_sub(i).get_publisher_count() < 1:
                missing.append(f"{agent_name(i)} (no publisher on {self.inputs.scan_topic(i)})")
            elif i in self._not_alive_since and now - self._not_alive_since[i] < LIVELINESS_STALE_S:
                # e.g. restarted by the launcher: the graph may still list the old one for a while
                missing.append(f"{agent_name(i)} (its {self.inputs.cmd_topic(i)} writer lost its liveliness and has "
                               "not asserted it again)")
            else:
                self._agents_seen.add(i)
        need = {"/" + agent_name(i) for i in range(self.n)}
        if self.expect_central:
            if self._subs[topics.GOALS].get_publisher_count() < 1:
                missing.append(f"{CENTRAL} (no publisher on {topics.GOALS})")
            if self._subs[topics.STEP_ACK].get_publisher_count() < 1:
                missing.append(f"{CENTRAL} (no publisher on {topics.STEP_ACK})")
            need.add("/" + CENTRAL)
        for topic, pub in ((topics.STATUS, self.status_pub), (topics.POSES, self.poses_pub)):
            infos = self.get_subscriptions_info_by_topic(topic)
            present = {o for e in infos for o in _endpoint_owners(e.node_namespace, e.node_name)}
            wanted = need | ({LAUNCHER_NODE} if topic == topics.STATUS and self.expect_launcher else set())
            absent = sorted(wanted - present, key=lambda x: (len(x), x))
            if absent:
                missing.append(f"{', '.join(a.strip('/') for a in absent[:5])}{' ...' if len(absent) > 5 else ''} "
                               f"(no subscriber on {topic})")
            elif pub.get_subscription_count() < len(infos):
                # every subscriber the graph knows must be matched by our writer, or it misses step 0
                missing.append(f"{len(infos) - pub.get_subscription_count()} subscriber(s) of {topic} not matched yet")
        return missing

    def _check_discovery(self) -> None:
        if self.started or self.done:
            return
        missing = self.missing_peers(full=False) or self.missing_peers(full=True)
        waited = time.monotonic() - self.created_wall
        if not missing:
            self.destroy_timer(self._discovery_timer)
            self.started = True
            self.wall_start = time.monotonic()
            self.get_logger().info(f"all {self.n} agents{' and the central node' if self.expect_central else ''} "
                                   f"matched after {waited:.1f} s: starting the clock")
            if any(self._start_flaps):
                self.get_logger().info(f"during the start-up {self._start_flaps[0]} cmd_vel liveliness loss(es) and "
                                       f"{self._start_flaps[1]} recovery(ies) were reported (lease "
                                       f"{self.watch_lease_s:g} s)")
            for i in sorted(self._not_alive_since):  # passed by the stale rule (missing_peers): alive by the graph
                self._believe_alive(i, f"still matched {time.monotonic() - self._not_alive_since[i]:.0f} s after its "
                                       "liveliness loss")
            self._begin_step()
            if self.mode == "realtime":
                self._rt_timer = self.create_timer(self.params.dt / self.rate, self._realtime_tick,
                                                   clock=Clock(clock_type=ClockType.STEADY_TIME))
            return
        if waited - self._last_wait_log >= 5.0:
            self._last_wait_log = waited
            self.get_logger().info(f"waiting {waited:.0f} s for: {'; '.join(missing[:4])}"
                                   f"{f' (+{len(missing) - 4} more)' if len(missing) > 4 else ''}")
        if waited > self.discovery_timeout:
            self._finish_failed(f"discovery timeout after {self.discovery_timeout:.0f} s: still missing "
                                f"{'; '.join(missing[:6])}{' ...' if len(missing) > 6 else ''}", publish=False)

    # ------------------------------------------------------------------------------ inputs
    def _on_cmd(self, i: int, data: bytes) -> None:
        stamp_ns, vx, vy = read_twist_stamped(data)
        v = (vx, vy)
        if not (math.isfinite(v[0]) and math.isfinite(v[1])):
            self.get_logger().error(f"{agent_name(i)}: non-finite cmd_vel ({v[0]}, {v[1]}) ignored, using zero",
                                    throttle_duration_sec=5.0)
            v = (0.0, 0.0)
        self.latest_cmds[i] = v
        if self._not_alive_since and i in self._not_alive_since:
            self._cmd_while_not_alive(i, stamp_ns)
        if self.mode == "lockstep" and stamp_ns == self.barrier.stamp_ns:
            if math.isnan(self.barrier.cmds[i, 0]):
                self.barrier.n_cmds += 1  # v is finite: the row is set for good
            self.barrier.cmds[i] = v
            self._try_advance()

    def _on_trajectory(self, i: int, data: bytes) -> None:
        """Real time: hold agent ``i``'s command trajectory (an older stamp than the newest is ignored)."""
        try:
            traj = msg_to_trajectory(deserialize_message(data, CommandTrajectory))
        except ConfigError as exc:
            self.get_logger().error(f"{agent_name(i)}: {exc}; ignored", throttle_duration_sec=5.0)
            return
        if self._not_alive_since and i in self._not_alive_since:
            self._cmd_while_not_alive(i, round(traj.t0 * 1e9))
        self.follower.offer(i, traj)

    def _on_scan(self, i: int, data: bytes) -> None:
        if self.mode != "lockstep" or self.barrier.scans[i]:
            return
        if read_stamp(data, LaserScan) == self.barrier.stamp_ns:
            self.barrier.scans[i] = True
            self._try_advance()

    def _on_agent_goal(self, i: int, data: bytes) -> None:
        """Centralized: the central node's goal for agent ``i``; the barrier waits for the N of its step."""
        if self.mode == "lockstep" and not self.barrier.goals[i] and read_stamp(data, AgentGoal) == self.barrier.stamp_ns:
            self.barrier.goals[i] = True
            self._try_advance()

    def _on_decision(self, i: int, data: bytes) -> None:
        """Decentralized: agent ``i``'s decision of a step (its ack); the barrier waits for the N of its step."""
        if self.mode != "lockstep":
            return
        msg = deserialize_message(data, AgentDecision)
        if int(msg.step) == self.barrier.step and self.barrier.decisions[i] is None:
            self.barrier.decisions[i] = msg
            self._try_advance()

    def _on_goals(self, _topic: str, data: bytes, _ns: int) -> None:
        msg = deserialize_message(data, GoalAssignment)
        goals = np.array([[g.x, g.y] for g in msg.goals], dtype=np.float64).reshape(-1, 2)
        ids = list(msg.agent_ids)
        if len(ids) != self.n or sorted(ids) != list(range(self.n)) or goals.shape[0] != self.n:
            self.get_logger().error(f"/swarm/goals seq {msg.seq}: expected one goal per agent 0..{self.n - 1}, "
                                    f"got {len(ids)} ids and {goals.shape[0]} goals; ignored")
            return
        ordered = np.empty_like(goals)
        ordered[np.asarray(ids)] = goals
        self.goal_plans[int(msg.seq)] = (np.array([msg.center.x, msg.center.y]), ordered)
        self._try_advance()

    def _on_region(self, _topic: str, data: bytes, _ns: int) -> None:
        msg = deserialize_message(data, VirtualRegion)  # validated by the admission (convert.msg_to_region)
        self.regions[int(msg.seq)] = (np.array([msg.center.x, msg.center.y]), float(msg.radius), int(msg.mode))
        if int(msg.seq) >= 2 and int(msg.term) in self._term_heard_s:
            self._term_heard_s[int(msg.term)] = master_heard_s(self._term_heard_s[int(msg.term)],
                                                               [_stamp_s(msg.header.stamp)])
        self._try_advance()

    def _on_load(self, _topic: str, data: bytes, _ns: int) -> None:
        msg = deserialize_message(data, ObjectLoad)
        self.loads[int(msg.seq)] = np.array([msg.center.x, msg.center.y])
        self._try_advance()

    def _on_master(self, _topic: str, data: bytes, _ns: int) -> None:
        msg = deserialize_message(data, MasterDesignation)
        term, stamp_s = int(msg.term), _stamp_s(msg.header.stamp)
        old = max(self.designations, default=0)
        if self.mode == "realtime" and term > old >= 1:  # the agents failed over: record it as lockstep does
            self.faults.claim_seen(Term(number=old, master_id=self.designations[old], decided_step=0),
                                   Term(number=term, master_id=int(msg.master_id), decided_step=0, reason=str(msg.reason)),
                                   stamp_s, self._term_heard_s.get(old))
            self.faults.publish(lambda pub, m: self._pub(pub, m, self._sim_ns()))
            self.get_logger().warning(f"failover: term {term} names {agent_name(int(msg.master_id))} (t = {stamp_s:.2f} s): "
                                      f"{msg.reason}")
        self._term_heard_s[term] = stamp_s
        self.designations[term] = int(msg.master_id)
        self._try_advance()

    def _on_ack(self, _topic: str, data: bytes, _ns: int) -> None:
        if self.mode != "lockstep":
            return
        msg = deserialize_message(data, StepAck)
        if msg.failure and msg.node == CENTRAL and self._planner_in_charge() == CENTRAL:
            # the central node could not plan (its last ack names why, the headless runner's words): fail with them
            self.get_logger().error(f"step {int(msg.step)}: {CENTRAL} could not plan: {msg.failure}")
            self._finish_failed(str(msg.failure))
            return
        planner = self._planner_in_charge()
        if self.faults.active and self.faults.claim is None and not self.faults.planner_acts(planner):
            return  # a silenced planner's late ack (its signal landed after it sent it) is not the barrier's
        if int(msg.step) == self.barrier.step and msg.node == self.faults.ack_from(planner):
            self.barrier.ack = msg
            self._try_advance()

    def _planner_in_charge(self) -> str:
        """Name of the planner in charge (:func:`swarm_core.protocol.planner_in_charge`): ``"central"``
        until the master designation is in force, then ``"robot_<master>"``."""
        return planner_in_charge(self.in_force["master"], self.master_id).name

    # ------------------------------------------------------------------------------ stepping
    def _apply_plans_in_force(self, seqs: dict[str, int]) -> None:
        """Plans named for step k take effect now (Decision steps): goals, regions, load, master; phase."""
        f = self.in_force
        for key in ("goals", "region", "load", "master"):
            f[key] = max(f[key], int(seqs.get(key, 0)))
        if f["goals"] and f["goals"] != self._applied_goals and f["goals"] in self.goal_plans:
            # the first plan, or a re-plan after an agent loss (its circle is the Phase 1 circle from now on)
            center, goals = self.goal_plans[f["goals"]]
            self.goals, self.goal_ref, self.plan_center = goals.copy(), center.copy(), center.copy()
            self._applied_goals = f["goals"]
            self._goals_region = -1  # world.goals follows below
        while self.applied_region < f["region"] and self.goals is not None:
            seq = self.applied_region + 1
            if seq not in self.regions:
                break
            center = self.regions[seq][0]
            assert self.goal_ref is not None  # set with the goals
            self.goals = translate_goals(self.goals, self.goal_ref, center)
            self.goal_ref = center.copy()
            self.applied_region = seq
        if f["master"] and f["master"] in self.designations:
            self.master_id = self.designations[f["master"]]
        if self.goals is not None and (self.world.goals is None or self.applied_region != self._goals_region):
            self.world.goals = self.goals.copy()
            self._goals_region = self.applied_region
        phase = phase_in_force(self.phase, f["goals"], load_counts(f["load"], self._replan_load), f["master"],
                               self.arrival_decided)
        if phase == MissionPhase.TRANSPORTING and self.phase != MissionPhase.TRANSPORTING:
            assert self.plan_center is not None  # TRANSPORTING needs the goals (and so the plan) in force
            # rests on the formation from now, not on a lost robot that stands under it
            self.world.load_object(self.loads.get(f["load"], self.plan_center),
                                   exclude=sorted(self.faults.health.lost))
        self.phase = phase
        self.world.phase = phase

    def _begin_step(self) -> None:
        """Publish the state of step k (t_k); then wait for the barrier (lockstep)."""
        k = self.world.step_index
        t_ns = k * self.dt_ns
        if self.phase == MissionPhase.ARRIVED:
            self._finish(MissionPhase.ARRIVED, "")
            return
        if k >= self.max_steps:
            self._finish_failed(timeout_reason(self.params.max_time))
            return
        self.barrier.reset(k, t_ns)
        now = time.monotonic()
        if self.mode == "lockstep" and k > 0 and not self._step_had_death:  # a step that waited for a death
            self._step_walls.append(now - self.step_started_wall)  # would make the next detection slower
        self._step_had_death = False
        self.step_started_wall = now
        if self.mode == "lockstep" and self.faults.active and self._begin_fault_step(k):
            return
        if self.mode == "realtime" and self.faults.active:
            # no barrier to hold: the faults due now hit, their events go out (the launcher signals), and the
            # robots they silence are carried by the object from this step on (_realtime_tick)
            self._rt_silent = self.faults.begin_realtime(k, self.master_id if self.in_force["master"] >= 1 else -1)
            self.faults.publish(lambda pub, msg: self._pub(pub, msg, t_ns))
        self._publish_state(t_ns)
        if self.mode == "lockstep":
            self._decide_arrival()

    def _begin_fault_step(self, k: int) -> bool:
        """Faults and liveness at step k (SimFaults); True when the step is held (a kill has not landed) or
        the mission ended (safe stop). A Phase 1 re-plan starts here (:meth:`_replan`)."""
        if self._fault_step_done != k:
            self._fault_step_done = k
            term = (Term(number=self.in_force["master"], master_id=self.master_id, decided_step=0)
                    if self.in_force["master"] >= 1 and self.master_id >= 0 else None)
            out = self.faults.begin(k, term, self._planner_in_charge() == CENTRAL, self.phase, self.world)
            failure = out.failure
            if not failure and out.loss is not None and out.loss.action is LossAction.REPLAN:
                self._replan(k, out.loss.reason)
            self.faults.publish(lambda pub, msg: self._pub(pub, msg, k * self.dt_ns))
            if failure:
                self._finish_failed(failure)
                return True
        if self.faults.holding():
            if self._hold_timer is None:
                self._hold_timer = self.create_timer(0.01, self._resume_held, clock=Clock(clock_type=ClockType.STEADY_TIME))
            return True
        return False

    def _replan(self, k: int, reason: str) -> None:
        """The agent-loss policy re-plans Phase 1 at step k (as the headless runner does): the swarm is FORMING
        again from k (:func:`swarm_core.protocol.phase_after_replan`), a load in force no longer counts
        (:func:`~swarm_core.protocol.load_counts`), and the central node, which reads the loss in this step's
        status, plans again: its ack of step k names the next goals seq, in force from k + 1."""
        self._replan_load = self.in_force["load"]
        self.phase = phase_after_replan(self.phase)
        self.world.phase = self.phase
        self.get_logger().warning(f"step {k}: {reason}")

    def _resume_held(self) -> None:
        if self.faults.holding() or self.done:
            return
        assert self._hold_timer is not None
        self.destroy_timer(self._hold_timer)
        self._hold_timer = None
        self.step_started_wall = time.monotonic()
        self._publish_state(self.barrier.stamp_ns)
        self._decide_arrival()

    def _decide_arrival(self) -> None:
        """At step k: the arrival rule (:meth:`swarm_core.protocol.Schedule.arrived`) -> ARRIVED at k+1."""
        if self.phase != MissionPhase.TRANSPORTING or self.arrival_decided:
            return
        region = self.regions.get(self.in_force["region"])
        mode = REGION_MODES[region[2]] if region is not None else None
        if self.schedule.arrived(mode, self._distance(self.world.object_status())):
            self.arrival_decided = True

    def _try_advance(self) -> None:
        """Lockstep barrier: every step-k cmd_vel, the planner's ack and every plan it names are held."""
        if self.mode != "lockstep" or not self.started or self.done:
            return
        b = self.barrier
        if b.step < 0 or self._hold_timer is not None or b.step != self._published_step:
            return
        if not self.faults.active:
            # every agent acts: count the commands in, no O(N) scan at each of the N commands (py-spy at N = 100:
            # the scan was 12 % of world_sim's wall time)
            if b.n_cmds < self.n:
                return
            acting = self._all_ids
        else:
            acting = self._acting()
            if np.isnan(b.cmds[acting]).any():
                return
        if self.decentral:
            self._try_advance_decentral(b)
            return
        planner = self._planner_in_charge()
        if b.ack is None and (self.faults.claim is not None or self.faults.planner_acts(planner)):
            return
        ack = b.ack
        if ack is None:  # the planner in charge is silent (faults): nothing new is named
            named = dict(self.in_force)
        else:
            named = {"goals": int(ack.goals_seq), "region": int(ack.region_seq), "load": int(ack.load_seq),
                     "master": int(ack.master_term)}
        if (named["goals"] and named["goals"] not in self.goal_plans) or \
                any(s not in self.regions for s in range(self.applied_region + 1, named["region"] + 1)) or \
                (named["load"] and named["load"] not in self.loads) or \
                (named["master"] and named["master"] not in self.designations):
            return
        if self.central_plans and named["goals"] and not b.goals.all():
            return  # every agent's goal of this step (from the Phase 1 plan on) is in the bag before the step ends
        for seq in range(self.in_force["region"] + 1, named["region"] + 1):
            if self.schedule.region_blocked(REGION_MODES[self.regions[seq][2]]):
                self._finish_failed(blocked_reason(seq, self.params.strategy))
                return
        if not self._scans_in(b, acting):
            return
        if named["master"] > self.in_force["master"] and not self._master_ack_ready(named["master"]):
            return
        if b.ack is not None:
            self.faults.health.planner_acked(b.step)
            if b.ack.node != CENTRAL:
                self.admission.heard_master(b.step)
        self.faults.health.commanded(b.step)
        velocities = b.cmds
        if self.faults.active and len(acting) < self.n:
            cmds = np.nan_to_num(b.cmds, nan=0.0)
            velocities = self.world.passive_velocities(cmds, [i for i in range(self.n) if i not in set(acting)])
        self._advance(velocities, named)

    def _scans_in(self, b: _Barrier, acting: list[int]) -> bool:
        """Every acting agent's step scan is in the bag, or the grace for best-effort scans is over."""
        if not b.scans[acting].all():
            now = time.monotonic()
            if b.ready_since is None:
                b.ready_since = now
            if now - b.ready_since < self.scan_grace:
                return False  # the watchdog timer re-checks
            self.dropped_scans += int((~b.scans[acting]).sum())
            self.get_logger().warning(f"step {b.step}: scans of robot(s) {np.flatnonzero(~b.scans).tolist()} "
                                      "did not reach the recorder (best effort); going on", throttle_duration_sec=5.0)
        return True

    def _try_advance_decentral(self, b: _Barrier) -> None:
        """Decentralized barrier: the N decisions of step k are in and agree; a failure or a blocked circle ends
        the mission (the headless reasons), else step k is integrated and what they hold is in force from k + 1."""
        if any(d is None for d in b.decisions):
            return
        ds: list[AgentDecision] = [d for d in b.decisions if d is not None]
        keys = {(d.goals_seq, d.load_seq, d.master_term, d.region_seq, d.region_mode, d.failure) for d in ds}
        if len(keys) != 1:
            self._finish_failed(f"the decentralized agents disagree at step {b.step}: "
                                f"(goals, load, start, region seq, mode, failure) {sorted(keys)}")
            return
        d0 = ds[0]
        if d0.failure:
            self._finish_failed(str(d0.failure))
            return
        if int(d0.region_seq) > self.in_force["region"] and \
                self.schedule.region_blocked(REGION_MODES[int(d0.region_mode)]):
            self._finish_failed(blocked_reason(int(d0.region_seq), self.params.strategy))
            return
        if not self._scans_in(b, self._all_ids):
            return
        self.faults.health.commanded(b.step)
        self._advance(b.cmds, dict(self.in_force), decisions=ds)

    def _apply_decisions(self, ds: list[AgentDecision]) -> None:
        """Decentralized: what the agents decided at step k is in force from k + 1 (each agent's own goal)."""
        d0, f = ds[0], self.in_force
        f.update(goals=int(d0.goals_seq), region=int(d0.region_seq), load=int(d0.load_seq), master=int(d0.master_term))
        if d0.goals_seq:
            self.goals = np.array([[d.goal.x, d.goal.y] for d in ds], dtype=np.float64)
            self.plan_center = np.array([d0.plan_center.x, d0.plan_center.y], dtype=np.float64)
            self.world.goals = self.goals.copy()
        if d0.region_seq and int(d0.region_seq) not in self.regions:
            centres = np.array([[d.center.x, d.center.y] for d in ds], dtype=np.float64)
            self.regions[int(d0.region_seq)] = (centres.mean(axis=0), float(self.params.r_c), int(d0.region_mode))
        self.applied_region = int(d0.region_seq)
        if d0.load_seq and self.plan_center is not None:
            self.loads.setdefault(1, self.plan_center.copy())
        if d0.master_term:
            self.designations.setdefault(1, NO_MASTER)
            self.master_id = NO_MASTER
        phase = phase_in_force(self.phase, f["goals"], load_counts(f["load"], self._replan_load), f["master"],
                               self.arrival_decided)
        if phase == MissionPhase.TRANSPORTING and self.phase != MissionPhase.TRANSPORTING:
            assert self.plan_center is not None  # TRANSPORTING needs the plan in force
            self.world.load_object(self.plan_center)
        self.phase = phase
        self.world.phase = phase

    def _acting(self) -> list[int]:
        """The agents the barrier waits for at this step (all, unless faults silenced some)."""
        return [i for i in range(self.n) if self.faults.acts(i)] if self.faults.active else list(self._all_ids)

    def _master_ack_ready(self, term: int) -> bool:
        """Before the master is in charge, make sure its ack publisher is matched (volatile topic)."""
        mid = self.designations[term]
        if mid < 0:
            return True  # no master (strategy centralized): the central node goes on acking
        ns = "/" + agent_name(mid)
        infos = self.get_publishers_info_by_topic(topics.STEP_ACK)
        if not any(e.node_namespace == ns for e in infos):
            if not self._waiting_master_pub:
                self._waiting_master_pub = True
                self.get_logger().info(f"waiting for the master {agent_name(mid)}'s {topics.STEP_ACK} publisher")
            return False
        return self._subs[topics.STEP_ACK].get_publisher_count() >= len(infos)

    def _advance(self, velocities: np.ndarray, named: dict[str, int],
                 decisions: list[AgentDecision] | None = None) -> None:
        """Integrate step k to t_{k+1}; check object and collisions; publish step k+1 (plans in force from
        ``named``, or the decentralized agents' ``decisions``)."""
        self.world.step(velocities)
        st = self.world.object_status()
        if st.broken:
            self._finish_failed(broken_reason(st.reason))
            return
        if self.world.collisions:
            m = self.world.metrics
            self._finish_failed(collision_reason(m.obstacle_collision_agents, m.agent_collision_pairs, self.world.t))
            return
        if decisions is not None:
            self._apply_decisions(decisions)
        else:
            self._apply_plans_in_force(named)
        self._begin_step()

    def _realtime_tick(self) -> None:
        """Real-time mode: integrate with the latest commands every dt / rate wall seconds.

        The timer (period dt / rate) drops the periods it was late for, and one step per tick would leave
        the sim behind the wall clock for good after every late tick (measured before: 3.6-3.7x at rate 4,
        N = 10, with a third of the 2 cores idle). A tick therefore takes every step that is due by the
        wall clock, at most :data:`REALTIME_CATCH_UP` (the robots moved meanwhile, on their trajectories);
        past that the sim stays behind, and says so."""
        assert self.wall_start is not None  # set before the real-time timer starts
        for _ in range(REALTIME_CATCH_UP):
            if self.done:
                return
            self._realtime_step()
            if (time.monotonic() - self.wall_start) * self.rate - self.world.t < self.params.dt:
                break
        behind = (time.monotonic() - self.wall_start) * self.rate - self.world.t
        if behind > 1.0 and time.monotonic() >= self._next_behind_log:
            # every 10 s, timed here: rclpy's throttle inspects the caller's frame on every call (7 % of the sim at rate 4)
            self._next_behind_log = time.monotonic() + 10.0
            self.get_logger().warning(
                f"real time x{self.rate:g} is not sustained: the sim is {behind:.1f} sim s behind the wall clock "
                "(the nodes' control timers lag too, which disturbs the formation); lower rate or use lockstep")

    def _realtime_step(self) -> None:
        """One real-time step: plans named so far, arrival, the robots' velocities from their trajectories."""
        named = {"goals": max(self.goal_plans, default=0), "region": max(self.regions, default=0),
                 "load": max(self.loads, default=0), "master": max(self.designations, default=0)}
        for seq in range(self.in_force["region"] + 1, named["region"] + 1):
            if seq in self.regions and self.schedule.region_blocked(REGION_MODES[self.regions[seq][2]]):
                self._finish_failed(blocked_reason(seq, self.params.strategy))
                return
        self._decide_arrival()
        t_s = self.world.step_index * self.dt_ns * 1e-9
        velocities = self.follower.velocities(t_s, self.latest_cmds)
        silent = sorted(set(self._rt_silent) | set(self.follower.ended(t_s)))
        if self.faults.resumed_s:  # back from a freeze: free-wheel until the agent commands from after it
            newest = {i: (tr.t0 if (tr := self.follower.newest(i)) is not None else None) for i in self.faults.resumed_s}
            silent = sorted(set(silent) | set(self.faults.stale_after_resume(newest)))
        if silent:  # killed or frozen robots free-wheel, carried by the object (as in lockstep)
            velocities = self.world.passive_velocities(velocities, silent)
        self._advance(velocities, named)

    # ------------------------------------------------------------------------------ outputs
    def _publish_state(self, t_ns: int, failure: str = "") -> None:
        """Step-k messages: /clock, odometry, poses, object, status, then the markers (viewers only).

        They are recorded in protocol order (/clock, odometry, poses, object, markers, status), but once the
        status is out: the agents step on it while this node builds the markers and writes the bag (about
        N + 4 writes), and the odometry nobody reads (lockstep) is serialised only then (measured
        2026-12-21: recording was 31 % of world_sim's busy time at N = 100)."""
        stamp = ns_to_stamp(t_ns)
        self._published_step = self.world.step_index
        self.last_publish_wall = time.monotonic()
        w = self.world
        records: list[tuple[Any, Any, int]] = []  # (publisher, CDR bytes or a callable giving them, t_ns)
        self._pub(self.clock_pub, self._clock_tpl.serialize(t_ns), t_ns, records=records)
        pos = w.positions.tolist()
        c, s = self._cos_b, self._sin_b
        vel = w.velocities
        body = np.column_stack([c * vel[:, 0] + s * vel[:, 1], -s * vel[:, 0] + c * vel[:, 1]]).tolist()
        for i in range(self.n):  # twist in the body frame robot_<i>/base_link (rotated by beta)
            pub, tpl = self.odom_pubs[i], self._odom_tpl[i]
            if pub.get_subscription_count() > 0:
                self._pub(pub, tpl.serialize(t_ns, pos[i][0], pos[i][1], *body[i]), t_ns, records=records)
            else:  # volatile, no reader: only the bag gets it (serialised below)
                records.append((pub, functools.partial(tpl.serialize, t_ns, pos[i][0], pos[i][1], *body[i]), t_ns))
        self._pub(self.poses_pub, self._poses_tpl.serialize(t_ns, w.positions), t_ns, records=records)
        st = w.object_status()
        self._pub(self.object_pub, self._object_msg(st, stamp), t_ns, records=records)
        self._pub(self.status_pub, self._status_msg(st, stamp, failure), t_ns, records=records)
        if self.markers_period > 0 and t_ns >= self.next_marker_ns:  # viewers only: built after the status
            self.next_marker_ns = t_ns + int(round(self.markers_period * _NS))
            markers: list[tuple[Any, Any, int]] = []
            self._publish_markers(st, stamp, t_ns, markers)
            records[-1:-1] = markers  # the bag keeps the protocol order: markers before the status
        if self.recorder is not None:
            for pub, data, at_ns in records:
                self.recorder.record(pub, data if isinstance(data, bytes) else data(), at_ns)

    def _object_msg(self, st: Any, stamp: Time) -> ObjectState:
        return object_state_msg(st, self.params, stamp)

    def _distance(self, st: Any) -> float:
        """``MissionStatus.distance_to_target`` (m): :func:`swarm_core.protocol.distance_to_target`."""
        return distance_to_target(self.target, st.center if st.loaded else None, self.plan_center,
                                  self.world.positions)

    def _status_msg(self, st: Any, stamp: Time, failure: str = "") -> MissionStatus:
        dist = self._distance(st)
        eta = self.schedule.eta_s(self.phase, dist)
        eta = -1.0 if eta is None else eta  # MissionStatus: -1 = no estimate
        progress = 1.0 - dist / self.start_distance if self.start_distance > 0 else 1.0
        return MissionStatus(
            header=Header(stamp=stamp, frame_id=WORLD_FRAME), phase=int(self.phase),
            phase_name=self.phase.label, step=int(self.world.step_index),
            progress=float(min(1.0, max(0.0, progress))), distance_to_target=dist, eta_s=float(eta),
            goals_seq=self.in_force["goals"], region_seq=self.in_force["region"], load_seq=self.in_force["load"],
            master_term=self.in_force["master"], master_id=int(self.master_id),
            collisions=int(self.world.collisions), min_clearance=float(self.world.min_clearance()),
            failure_reason=failure, **self.faults.status_fields(int(self.world.step_index), self.mode == "lockstep"))

    def _publish_markers(self, st: Any, stamp: Time, t_ns: int, records: list[tuple[Any, Any, int]]) -> None:
        try:
            from swarm_sim.markers import build_markers  # noqa: PLC0415 (H5's module; optional at import)
        except ImportError:
            return
        region = self.regions.get(self.in_force["region"])
        center = region[0] if region else None
        if region is not None and self.in_force["region"] <= 1 and self.plan_center is not None:
            center = self.plan_center  # the Phase 1 circle of the goals in force (a re-plan moves it)
        msg = build_markers(stamp, self.scenario.obstacles, self.world.positions,
                            center, region[1] if region else None, self.goals,
                            st.footprint_world if st.loaded else None, float(st.strain) if st.loaded else None,
                            float(self.params.strain_tol), self.master_id if self.master_id >= 0 else None,
                            self.target, bounds=self.scenario.bounds)
        self._pub(self.markers_pub, msg, t_ns, records=records)

    # ------------------------------------------------------------------------------ watchdog and end
    def _watch(self) -> None:
        """Wall-clock checks: lost scans grace, silent or exited nodes, the step timeout."""
        if not self.started or self.done:
            return
        now = time.monotonic()
        if self.mode == "lockstep":
            self._try_advance()
            if self.done:
                return
        if now - self._last_liveness_check >= 1.0:
            self._last_liveness_check = now
            gone = {i: why for i in range(self.n) if i not in self.faults.health.dead
                    and i not in self.faults.health.lost and (why := self._gone_why(i, now))}
            if gone:
                self._node_died(gone)
                if self.done:
                    return
            if self.expect_central and self._planner_in_charge() == CENTRAL and \
                    self.count_publishers(topics.GOALS) == 0 and not self.faults.health.central_dead:
                self._finish_failed("central node exited: Phase 1 planning failed (see its log)")
                return
        if self.mode == "lockstep" and now - self.last_publish_wall > self.resend_period and \
                self._hold_timer is None and np.isnan(self.barrier.cmds[self._acting(), 0]).any():
            # a subscriber matched late may have missed this step's state (volatile topics): send it again;
            # agents ignore a status or poses of a step they have already acted on
            self.resends += 1
            missing = [agent_name(i) for i in self._acting() if np.isnan(self.barrier.cmds[i, 0])]
            self.get_logger().warning(f"step {self.barrier.step}: no cmd_vel from {', '.join(missing[:6])} after "
                                      f"{self.resend_period:.1f} s; re-sending the step's state",
                                      throttle_duration_sec=5.0)
            if self.barrier.step == 0:
                # a node whose executor was attached after the latched map arrived may not have taken it
                self._publish_obstacles()
            self._publish_state(self.barrier.stamp_ns)
        if self.mode == "lockstep" and now - self.step_started_wall > self.step_timeout:
            b = self.barrier
            silent = [agent_name(i) for i in self._acting() if np.isnan(b.cmds[i, 0])]
            if self.decentral:
                silent += [f"{agent_name(i)} (no decision)" for i in self._acting() if b.decisions[i] is None]
            elif b.ack is None:
                silent.append(f"{self._planner_in_charge()} (no step ack)")
            self._finish_failed(f"node died or stalled: no progress for {self.step_timeout:.0f} s at step {b.step}; "
                                f"waiting for {', '.join(silent[:8]) or 'plans named in the ack'}")

    def _on_liveliness(self, i: int, status: Any) -> None:
        """Liveliness of agent ``i``'s cmd_vel writer changed (``status.alive_count`` writers alive now).

        Before the clock starts the changes are only counted (:attr:`_start_flaps`, logged once at the start;
        the 5 s waiting line names who is still not alive): a loaded start-up of N = 1000 flapped thousands of
        times, and a log line per change (rclpy's logger reads the caller's source line each time) kept
        world_sim from answering its discovery check for minutes."""
        quiet = not self.started
        if int(status.alive_count) > 0:
            self._not_alive_sim_ns.pop(i, None)
            if self._not_alive_since.pop(i, None) is not None:
                if quiet:
                    self._start_flaps[1] += 1
                else:
                    self.get_logger().info(f"{agent_name(i)}'s {self.inputs.cmd_topic(i)} writer is alive again")
        elif i not in self._not_alive_since:
            self._not_alive_since[i] = time.monotonic()
            self._not_alive_sim_ns[i] = int(self.world.step_index) * self.dt_ns
            if quiet:
                self._start_flaps[0] += 1
            else:
                self.get_logger().warning(f"{agent_name(i)}'s {self.inputs.cmd_topic(i)} writer lost its liveliness "
                                          f"(lease {self.watch_lease_s:g} s): its process is gone or stopped")

    def _on_incompatible_cmd_vel(self, i: int, status: Any) -> None:
        """A writer on agent ``i``'s cmd_vel does not match this node's reader (``status.last_policy_kind``, e.g.
        liveliness: it offers no lease of at most :attr:`watch_lease_s`): its commands do not reach the sim."""
        policy = getattr(status.last_policy_kind, "name", str(status.last_policy_kind))
        self.incompatible_cmd_vel.add(i)
        self.get_logger().error(
            f"a {self.inputs.cmd_topic(i)} writer offers QoS this sim cannot take (policy {policy}): its commands are "
            f"ignored. Fix: offer a reliable{'' if self.mode == 'lockstep' else ' or best-effort'} writer with automatic "
            f"liveliness and a lease of at most {self.watch_lease_s:g} s (swarm_ros.qos.AGENT_COMMAND_QOS; "
            "`ros2 topic pub` offers none)", throttle_duration_sec=5.0)

    def _liveliness_grace(self) -> float:
        """Wall s a cmd_vel writer stays without liveliness before its agent is taken as dead: LIVELINESS_GRACE_S,
        or in lockstep twice the longest of the last STEP_WALLS_KEPT steps if that is longer. A step of a large
        swarm on a loaded machine lasts tens of seconds (N = 1000: step 0 took 34 s), long enough for Fast DDS's
        starved threads to miss 1 s leases of live agents, and then a step's delay is no cost to detect a
        death in (the graph drops a dead participant after 20 s anyway). A step in which a death was taken is not
        counted (it waited for the death), and the grace stays below half the step timeout."""
        walls = self._step_walls
        if not walls:
            return LIVELINESS_GRACE_S
        # below half the step timeout, so that a death is still taken by these rules rather than ending the run
        return max(LIVELINESS_GRACE_S, min(2.0 * max(walls), 0.5 * self.step_timeout))

    def _cmd_while_not_alive(self, i: int, stamp_ns: int) -> None:
        """A command of agent ``i`` stamped ``stamp_ns`` (sim ns: the pose sample or step state it was computed
        from) arrived while its cmd_vel writer counts as not alive (``_not_alive_since``): proof of life when
        the stamp is later than the sim time at which the loss was reported (``_not_alive_sim_ns``), since the
        agent then acted on a state sent after the loss (a command written before a death, delivered late, has
        an older stamp). An agent frozen by a fault, dead or lost is left to those rules."""
        health = self.faults.health
        if i in health.frozen or i in health.dead or i in health.lost:
            return
        if stamp_ns > self._not_alive_sim_ns.get(i, -1):
            self._believe_alive(i, "its commands still arrive")

    def _believe_alive(self, i: int, why: str) -> None:
        """Take agent ``i``'s writer as alive although Fast DDS reported its liveliness lost and no recovery since
        (seen at N = 1000 under a loaded start-up: 14 running agents stayed "lost" for minutes and were taken as
        killed at step 0). Fast DDS reports no further loss of a writer it holds as not alive, so from here on
        its death is seen when it leaves the graph (its participant's lease, 20 s by default) or by the step
        timeout, until Fast DDS reports it alive again."""
        since = self._not_alive_since.pop(i)
        self._not_alive_sim_ns.pop(i, None)
        self.get_logger().warning(
            f"{agent_name(i)}'s {self.inputs.cmd_topic(i)} writer counts as not alive since {time.monotonic() - since:.1f} "
            f"s, but {why}: taken as alive (Fast DDS missed reporting the recovery); its death will be seen when it "
            "leaves the graph")

    def _gone_why(self, i: int, now: float) -> str:
        """How agent ``i``'s node is seen to be gone at wall time ``now``, "" while it is not: it left the graph,
        or its cmd_vel writer has not asserted its liveliness for :meth:`_liveliness_grace` past its lease while the
        agent is not frozen by an injected fault (nor just back from one), so its process is gone or stopped
        though the graph still lists it (Fast DDS asserts the liveliness from its own thread, so a busy Python
        side does not lose it). A loss its own later commands contradict is dropped (:meth:`_cmd_while_not_alive`)."""
        topic = self.inputs.cmd_topic(i)
        if self.inputs.cmd_sub(i).get_publisher_count() == 0:
            return f"left the graph (no publisher on {topic})"
        since = self._not_alive_since.get(i)
        if since is None or now - since < self._liveliness_grace() or i in self.faults.health.frozen or \
                now - self.faults.resumed_wall.get(i, -math.inf) < 2 * LIVELINESS_GRACE_S + self.watch_lease_s:
            return ""
        return f"stopped asserting its {topic} liveliness ({now - since:.1f} s past the {self.watch_lease_s:g} s lease)"

    def _node_died(self, gone: dict[int, str]) -> None:
        """Agents whose nodes left the graph with no fault injected: taken as killed (SimFaults.died) at the step
        under way (lockstep: the next one for an agent whose part of it is in, its command and, if it is the
        planner in charge, its ack; real time: the next step),
        the barrier stops waiting for them, and the protocol decides from there as for an injected kill."""
        b = self.barrier
        lockstep = self.mode == "lockstep"
        step = max(0, b.step if lockstep else int(self.world.step_index) + 1)
        acker = self.faults.ack_from(self._planner_in_charge())

        def done(i: int) -> bool:  # its part of the step under way is in: its command, and its ack if it acks
            return lockstep and not np.isnan(b.cmds[i, 0]) and not (acker == agent_name(i) and b.ack is None)

        self._step_had_death = True
        now_silent = False  # a death taken at the step under way itself
        for i in self.faults.died(gone, step, done):
            k = step + 1 if done(i) else step
            now_silent |= k == step
            self.get_logger().warning(f"{agent_name(i)} {gone[i]} and no fault injected it: taken as killed from "
                                      f"step {k} (t = {k * self.params.dt:.2f} s)")
        self.faults.publish(lambda pub, msg: self._pub(pub, msg, step * self.dt_ns))
        if lockstep and now_silent and b.step == self._published_step and not self.done:
            # the step's status again, naming them silent: a planner that started the step waits for the scans of
            # every agent acting in it (the master, MasterRole.drop_silent), and these will not come
            st = self.world.object_status()
            self._pub(self.status_pub, self._status_msg(st, ns_to_stamp(b.stamp_ns)), b.stamp_ns)
        if not lockstep:
            reason = realtime_gone_before_loading(gone, self.world.t, self.world.object_status().loaded)
            if reason:
                self._finish_failed(reason)
                return
        if lockstep:
            self._try_advance()

    def _finish_failed(self, reason: str, publish: bool = True) -> None:
        self._finish(MissionPhase.FAILED, reason, publish)

    def _finish(self, phase: MissionPhase, reason: str, publish: bool = True) -> None:
        """Publish and record the final status, close the bag, and let main() exit."""
        if self.done:
            return
        self.phase = phase
        self.world.phase = phase
        self.failure = reason
        self.exit_code = EXIT_ARRIVED if phase == MissionPhase.ARRIVED else EXIT_FAILED
        t_ns = self.world.step_index * self.dt_ns
        st = self.world.object_status()
        msg = self._status_msg(st, ns_to_stamp(t_ns), reason)
        if publish:
            if self._published_step != self.world.step_index:
                self._publish_state(t_ns, failure=reason)  # the last step was integrated: its poses too
            else:
                self._pub(self.object_pub, self._object_msg(st, ns_to_stamp(t_ns)), t_ns)
                self._pub(self.status_pub, msg, t_ns)
            self.status_pub.wait_for_all_acked(Duration(seconds=2.0))
        elif self.recorder is not None:
            self.recorder.record(self.status_pub, msg, t_ns)
        wall = time.monotonic() - self.wall_start if self.wall_start else 0.0
        level = self.get_logger().info if phase == MissionPhase.ARRIVED else self.get_logger().error
        level(f"mission {phase.label} at t = {self.world.t:.2f} s (step {self.world.step_index}, "
              f"{wall:.1f} s wall{f', {self.world.t / wall:.1f}x real time' if wall > 0 else ''})"
              f"{': ' + reason if reason else ''}")
        if self.mode == "realtime":
            c = self.follower.counts.as_dict()
            self.get_logger().info(
                f"command trajectories: {c['fresh']} robot periods on a fresh command, {c['predicted']} on a predicted "
                f"sample (the command was late), {c['held']} past a trajectory's end, {c['none']} before the first; "
                f"worst lag per robot (periods): {c['max_lag_periods']}; max support offset "
                f"{self.world.object.max_support_offset * 1000:.2f} mm")
        self.close_recording()
        self.done = True

    def record_interrupted(self) -> None:
        """SIGINT/SIGTERM: put a FAILED status in the bag (not published: the context is gone)."""
        if self.done or self.recorder is None or self.recorder.closed:
            return
        t_ns = self.world.step_index * self.dt_ns
        self.phase = MissionPhase.FAILED
        msg = self._status_msg(self.world.object_status(), ns_to_stamp(t_ns), "interrupted (SIGINT/SIGTERM)")
        try:
            self.recorder.record(self.status_pub, msg, t_ns)
        except Exception as exc:  # noqa: BLE001 - the bag must still be closed
            print(f"world_sim: could not record the interruption: {exc}", file=sys.stderr)

    def close_recording(self) -> None:
        if self.recorder is not None:
            self.recorder.close()


def main(args: list[str] | None = None) -> None:
    """Entry point ``lib/swarm_sim/world_sim``: spin until the mission ends; exit 0 arrived, 1 failed."""
    try:
        stop = init_ros(args)  # SIGINT/SIGTERM become stop.requested: a callback is never cut short
    except Exception as exc:  # noqa: BLE001 - bad --ros-args
        print(f"world_sim: bad ROS arguments: {' '.join(str(exc).split())}. Fix: check the --ros-args syntax",
              file=sys.stderr)
        sys.exit(EXIT_CONFIG)
    node: WorldSimNode | None = None
    executor: rclpy.executors.Executor | None = None
    code = EXIT_CONFIG
    try:
        try:
            node = WorldSimNode()
        finally:
            startup_gate.release()  # its participant and ports exist (or building failed)
        executor = executor_of(node.executor_kind, node)
        executor.add_node(node)
        while rclpy.ok() and not node.done and not stop.requested:
            executor.spin_once(timeout_sec=0.1)
        code = node.exit_code if node.done else EXIT_INTERRUPTED
    except ConfigError as exc:
        print(f"world_sim: {exc}", file=sys.stderr)
        code = EXIT_CONFIG
    except ParameterException as exc:
        print(f"world_sim: {' '.join(str(exc).split())}. Fix: pass a value of the declared type "
              "(see README, 'ROS interface')", file=sys.stderr)
        code = EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        code = EXIT_INTERRUPTED
    finally:
        if node is not None:
            if not node.done:
                node.record_interrupted()
                code = EXIT_INTERRUPTED
            node.close_recording()
        teardown_ros("world_sim", code, executor, [node] if node is not None else [])  # the bag is closed first
    sys.exit(code)


if __name__ == "__main__":
    main()
