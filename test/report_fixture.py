"""Test fixture: fly a small synthetic mission and record it as a real rosbag2/MCAP bag.

The mission uses swarm_core's own algorithms (Eq. 1 dynamics, packing, goal assignment, range
sensing, the Eq. 15-16 translation) on a hand-made world, follows the lockstep timing of
ARCHITECTURE.md (a plan made at step k takes effect at step k+1) and publishes what world_sim,
the central node and the master publish, as real rclpy messages serialised to CDR with
``rclpy.serialization.serialize_message`` and written with ``swarm_core.results.bagio.BagWriter``, with the
topics' QoS of ARCHITECTURE.md. It is not the real system: it exists so the report and replay
tests always have a recorded bag whose contents are known.

``fail=True`` steers the circle so the object's footprint hits an obstacle during transport: the
fragility model breaks it and the mission ends FAILED with that reason.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for sub in ("src/swarm_core", "src/swarm_sim"):
    if str(ROOT / sub) not in sys.path:
        sys.path.insert(0, str(ROOT / sub))

from workspace_check import require_workspace  # noqa: E402

require_workspace()  # the messages below come from the built workspace

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point, Point32, Polygon, Pose, PoseArray, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from swarm_msgs.msg import (  # noqa: E402
    GoalAssignment, MasterDesignation, MissionStatus, ObjectLoad, ObjectState, ObstacleMap, StepAck,
    VirtualRegion,
)

from swarm_core.assignment import assign_goals  # noqa: E402
from swarm_core.results.bagio import BagWriter, MessageDefinitionResolver, qos_dict  # noqa: E402
from swarm_core.dynamics import eq1_velocity, integrate  # noqa: E402
from swarm_core.object_model import ObjectModel  # noqa: E402
from swarm_core.params import Params  # noqa: E402
from swarm_core.sensing import RangeSensor  # noqa: E402
from swarm_core.vocabulary import PHASE_NAMES  # noqa: E402
from swarm_sim.markers import build_markers  # noqa: E402

#: The figures scripts/report.py must make (file names without .png), what the report tests expect.
FIGURE_NAMES = {"phase1_packing", "phase1_trajectories", "phase2_map", "distance", "formation_error", "fragility"}


def report_module():
    """scripts/report.py imported as a module (once per test process)."""
    from ros_harness import script_module

    return script_module("report")


RELIABLE = qos_dict(depth=10)
LATCHED = qos_dict(depth=1, durability="transient_local")
SENSOR = qos_dict(depth=5, reliability="best_effort")
ACKS = qos_dict(depth=100)

SCENARIO = "report_fixture"
BOUNDS = np.array([[-5.0, -5.0], [60.0, -5.0], [60.0, 60.0], [-5.0, 60.0]])
OBSTACLES = [
    np.array([[22.0, -5.0], [26.0, -5.0], [26.0, 12.0], [22.0, 12.0]]),
    np.array([[-5.0, 30.0], [14.0, 30.0], [14.0, 34.0], [-5.0, 34.0]]),
    np.array([[34.0, 22.0], [44.0, 22.0], [39.0, 28.0]]),
]
TARGET = np.array([45.0, 45.0])
FOOTPRINT_LOCAL = np.array([[-4.0, -2.5], [4.0, -2.5], [4.0, 2.5], [-4.0, 2.5]])
FIRST_CENTER = np.array([9.0, 10.0])
WAYPOINTS = [np.array([20.0, 24.0]), TARGET]
FAIL_WAYPOINTS = [np.array([30.0, 14.0]), TARGET]  # drives the object's footprint into the first block


@dataclass
class FixtureRun:
    """What the fixture recorded, for the tests to compare with what the report reads."""

    run_dir: Path
    bag_dir: Path
    n_agents: int
    seed: int
    failed: bool
    dt: float
    steps: int = 0
    positions: list[np.ndarray] = field(default_factory=list)  # one (N, 2) per step
    region_centers: list[np.ndarray] = field(default_factory=list)  # seq 1, 2, ...
    goals: np.ndarray | None = None  # Phase 1 goals (N, 2)
    master_id: int = -1
    final_phase: int = -1
    failure_reason: str = ""
    clock_ns: list[int] = field(default_factory=list)
    topics: dict[str, str] = field(default_factory=dict)  # topic -> type
    counts: dict[str, int] = field(default_factory=dict)


def _stamp(t: float) -> Time:
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(t: float) -> Header:
    return Header(stamp=_stamp(t), frame_id="world")


def _poly(xy: np.ndarray) -> Polygon:
    return Polygon(points=[Point32(x=float(x), y=float(y), z=0.0) for x, y in xy])


def _pt(xy: np.ndarray) -> Point:
    return Point(x=float(xy[0]), y=float(xy[1]), z=0.0)


class _Recorder:
    def __init__(self, bag_dir: Path, run: FixtureRun) -> None:
        resolver = MessageDefinitionResolver(search_dirs=[ROOT / "src"])
        self.bag = BagWriter(bag_dir, resolver=resolver)
        self.run = run

    def add(self, topic: str, msgtype: str, qos: dict) -> None:
        self.bag.add_topic(topic, msgtype, [qos])
        self.run.topics[topic] = msgtype

    def write(self, topic: str, msg: object, t: float) -> None:
        self.bag.write(topic, serialize_message(msg), int(round(t * 1e9)))
        self.run.counts[topic] = self.run.counts.get(topic, 0) + 1


def write_mission_bag(out_dir: Path, *, n_agents: int = 6, seed: int = 3, fail: bool = False,
                      with_summary: bool = True, markers_every: int = 5, max_time: float = 120.0) -> FixtureRun:
    """Fly the synthetic mission and record it to ``out_dir/bag`` (plus ``summary.json``)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    params = Params(n_agents=n_agents, target=tuple(TARGET), dt=0.1,
                    strain_tol=0.02)
    dt = params.dt
    run = FixtureRun(run_dir=out_dir, bag_dir=out_dir / "bag", n_agents=n_agents, seed=seed, failed=fail, dt=dt)
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0.0, 6.0, n_agents), rng.uniform(0.0, 5.0, n_agents)])
    sensor = RangeSensor(OBSTACLES, BOUNDS, params.sensor_range, params.m, seed=seed)
    rec = _Recorder(run.bag_dir, run)
    rec.add("/clock", "rosgraph_msgs/msg/Clock", RELIABLE)
    rec.add("/world/obstacles", "swarm_msgs/msg/ObstacleMap", LATCHED)
    rec.add("/swarm/poses", "geometry_msgs/msg/PoseArray", RELIABLE)
    rec.add("/swarm/status", "swarm_msgs/msg/MissionStatus", RELIABLE)
    rec.add("/swarm/object", "swarm_msgs/msg/ObjectState", RELIABLE)
    rec.add("/swarm/goals", "swarm_msgs/msg/GoalAssignment", LATCHED)
    rec.add("/swarm/region", "swarm_msgs/msg/VirtualRegion", LATCHED)
    rec.add("/swarm/master", "swarm_msgs/msg/MasterDesignation", LATCHED)
    rec.add("/swarm/load", "swarm_msgs/msg/ObjectLoad", LATCHED)
    rec.add("/swarm/step_ack", "swarm_msgs/msg/StepAck", ACKS)
    rec.add("/swarm/markers", "visualization_msgs/msg/MarkerArray", RELIABLE)
    for i in range(n_agents):
        rec.add(f"/robot_{i}/odom", "nav_msgs/msg/Odometry", RELIABLE)
        rec.add(f"/robot_{i}/scan", "sensor_msgs/msg/LaserScan", SENSOR)
        rec.add(f"/robot_{i}/cmd_vel", "geometry_msgs/msg/TwistStamped", RELIABLE)

    rec.write("/world/obstacles", ObstacleMap(header=_header(0.0), scenario=SCENARIO, bounds=_poly(BOUNDS),
                                             obstacles=[_poly(o) for o in OBSTACLES], target=_pt(TARGET)), 0.0)
    start_dist = float(np.linalg.norm(pos.mean(axis=0) - TARGET))
    phase = MissionStatus.PLANNING
    goals: np.ndarray | None = None
    pending: list = []  # plans published at step k, in force from k+1
    goals_seq = region_seq = load_seq = master_term = 0
    center = FIRST_CENTER.copy()
    regions = 0
    load_step = None
    load_center = None
    obj = ObjectModel(FOOTPRINT_LOCAL, params.strain_tol, params.speed_spread_tol, OBSTACLES, BOUNDS)
    ostat = obj.status()
    master = -1
    broken = False
    broken_reason = ""
    failure_reason = ""
    collisions = 0
    min_clear = math.inf
    waypoint = 0
    route = FAIL_WAYPOINTS if fail else WAYPOINTS
    prev_pos = pos.copy()
    k = 0
    while True:
        t = k * dt
        # plans decided at step k-1 take effect now
        for kind, value in pending:
            if kind == "goals":
                goals, goals_seq = value, 1
            elif kind == "region":
                region_seq = value
            elif kind == "load":
                load_seq = 1
            elif kind == "master":
                master, master_term = value, 1
        pending = []
        vel = (pos - prev_pos) / dt if k else np.zeros_like(pos)
        # object: rides on the formation once loaded (swarm_core's fragility model)
        loaded = load_step is not None and k > load_step
        if loaded and k == load_step + 1:
            ostat = obj.load(pos, load_center)
        elif loaded:
            ostat = obj.update(pos, vel)
        strain = ostat.strain if loaded else 0.0
        spread = ostat.speed_spread if loaded else float(np.ptp(np.linalg.norm(vel, axis=1)))
        obj_center = ostat.center if loaded else center.copy()
        clearance = ostat.clearance if loaded else obj.clearance_of(center + FOOTPRINT_LOCAL)
        if loaded and ostat.broken and not broken:
            broken, broken_reason = True, ostat.reason
        footprint = obj_center + FOOTPRINT_LOCAL
        ranges = sensor.scan(pos)
        min_clear = min(min_clear, float(np.min(ranges)))
        dist = float(np.linalg.norm((obj_center if loaded else pos.mean(axis=0)) - TARGET))
        if phase == MissionStatus.TRANSPORTING and broken:
            phase, failure_reason = MissionStatus.FAILED, f"object broken: {broken_reason}"
        if phase == MissionStatus.TRANSPORTING and np.linalg.norm(center - TARGET) < 1e-9 and \
                np.max(np.linalg.norm(vel, axis=1)) < 1e-3:
            phase = MissionStatus.ARRIVED
        if t > max_time and phase not in (MissionStatus.ARRIVED, MissionStatus.FAILED):
            phase, failure_reason = MissionStatus.FAILED, f"timeout: max_time {max_time} s reached"

        rec.write("/clock", Clock(clock=_stamp(t)), t)
        run.clock_ns.append(int(round(t * 1e9)))
        for i in range(n_agents):
            odo = Odometry(header=_header(t), child_frame_id=f"robot_{i}/base_link")
            odo.pose.pose.position = _pt(pos[i])
            odo.pose.pose.orientation.w = 1.0
            odo.twist.twist.linear.x, odo.twist.twist.linear.y = float(vel[i, 0]), float(vel[i, 1])
            rec.write(f"/robot_{i}/odom", odo, t)
        pa = PoseArray(header=_header(t))
        for p in pos:
            pose = Pose(position=_pt(p))
            pose.orientation.w = 1.0
            pa.poses.append(pose)
        rec.write("/swarm/poses", pa, t)
        run.positions.append(pos.copy())
        rec.write("/swarm/object", ObjectState(
            header=_header(t), loaded=loaded, broken=broken, broken_reason=broken_reason,
            pose=Pose(position=_pt(obj_center)), footprint=_poly(footprint),
            supporting_agents=[int(a) for a in ostat.supporting] if loaded else [], strain=strain,
            strain_tolerance=params.strain_tol, speed_spread=spread,
            speed_spread_tolerance=params.speed_spread_tol, clearance=float(min(clearance, 1e9))), t)
        eta = dist / params.v_max if phase == MissionStatus.TRANSPORTING else -1.0
        rec.write("/swarm/status", MissionStatus(
            header=_header(t), phase=phase, phase_name=PHASE_NAMES[phase], step=k,
            progress=max(0.0, 1.0 - dist / start_dist), distance_to_target=dist, eta_s=eta, goals_seq=goals_seq,
            region_seq=region_seq, load_seq=load_seq, master_term=master_term, master_id=master,
            collisions=collisions, min_clearance=min_clear, failure_reason=failure_reason), t)
        if k % markers_every == 0:
            rec.write("/swarm/markers", build_markers(
                t, OBSTACLES, pos, center if regions else None, params.r_c if regions else None, goals,
                footprint if loaded else None, strain, params.strain_tol, master, TARGET, bounds=BOUNDS), t)
        if phase in (MissionStatus.ARRIVED, MissionStatus.FAILED):
            run.final_phase, run.failure_reason = phase, failure_reason
            break

        # agents: scans and Eq. 1 commands with the goals in force at step k
        cmd = eq1_velocity(pos, goals, params) if goals is not None else np.zeros_like(pos)
        for i in range(n_agents):
            rec.write(f"/robot_{i}/scan", LaserScan(
                header=Header(stamp=_stamp(t), frame_id=f"robot_{i}/base_link"), angle_min=0.0,
                angle_max=float(2 * math.pi * (params.m - 1) / params.m), angle_increment=float(2 * math.pi / params.m),
                range_min=0.0, range_max=float(params.sensor_range), ranges=[float(r) for r in ranges[i]]), t)
            tw = TwistStamped(header=_header(t))
            tw.twist.linear.x, tw.twist.linear.y = float(cmd[i, 0]), float(cmd[i, 1])
            rec.write(f"/robot_{i}/cmd_vel", tw, t)

        # planners decide from step-k data
        ack_node = "central"
        if phase == MissionStatus.PLANNING:
            plan = assign_goals(center, params.r_c, params.n, center + FOOTPRINT_LOCAL, n_agents)
            run.goals = plan.goals.copy()
            rec.write("/swarm/goals", GoalAssignment(
                header=_header(t), seq=1, center=_pt(center), radius=params.r_c, n=params.n,
                centroid_spacing=params.centroid_spacing, chosen_segments=list(plan.chosen_segments),
                segment_counts=list(plan.segment_counts), matching="index", agent_ids=list(range(n_agents)),
                goals=[_pt(g) for g in plan.goals], goal_segments=[int(s) for s in plan.goal_segments]), t)
            regions = 1
            run.region_centers.append(center.copy())
            rec.write("/swarm/region", VirtualRegion(header=_header(t), center=_pt(center), radius=params.r_c, seq=1,
                                                     phase=1, mode=0, planner_id=-1), t)
            pending += [("goals", plan.goals.copy()), ("region", 1)]
            phase = MissionStatus.FORMING
        elif phase == MissionStatus.FORMING and goals is not None and k > 1 and \
                np.max(np.linalg.norm(pos - goals, axis=1)) < 0.02 and np.max(np.linalg.norm(vel, axis=1)) < 1e-4:
            rec.write("/swarm/load", ObjectLoad(header=_header(t), seq=1, center=_pt(center), yaw=0.0), t)
            load_step, load_center = k, center.copy()
            pending.append(("load", 1))
            phase = MissionStatus.LOADING
        elif phase == MissionStatus.LOADING and (k - load_step) * dt >= params.load_duration:
            master = int(rng.integers(n_agents))
            run.master_id = master
            rec.write("/swarm/master", MasterDesignation(header=_header(t), master_id=master, term=1, seed=seed,
                                                         reason="initial random choice"), t)
            pending.append(("master", master))
            phase = MissionStatus.TRANSPORTING
        elif phase == MissionStatus.TRANSPORTING and master_term and k % int(round(params.replan_period / dt)) == 0 \
                and np.linalg.norm(center - TARGET) > 1e-9:
            ack_node = f"robot_{master}"
            goal_wp = route[waypoint]
            step = goal_wp - center
            d = float(np.linalg.norm(step))
            new_center = goal_wp.copy() if d <= params.phase2_step else center + step / d * params.phase2_step
            if d <= params.phase2_step and waypoint < len(route) - 1:
                waypoint += 1
            mode = 3 if np.linalg.norm(new_center - TARGET) < 1e-9 else 1
            regions += 1
            run.region_centers.append(new_center.copy())
            rec.write("/swarm/region", VirtualRegion(header=_header(t), center=_pt(new_center), radius=params.r_c,
                                                     seq=regions, phase=2, mode=mode, planner_id=master), t)
            goals = goals + (new_center - center)  # Eqs. 15-16 (applied at once here; in force from k+1)
            center = new_center
            pending.append(("region", regions))
        rec.write("/swarm/step_ack", StepAck(header=_header(t), node=ack_node, step=k, goals_seq=goals_seq,
                                             region_seq=region_seq, load_seq=load_seq, master_term=master_term), t)
        prev_pos = pos.copy()
        pos = integrate(pos, cmd, dt)
        k += 1
    run.steps = k + 1
    rec.bag.close()
    if with_summary:
        summary = {
            "scenario": SCENARIO, "agents": n_agents, "seed": seed,
            "reached_target": run.final_phase == MissionStatus.ARRIVED, "object_broken": broken,
            "failure_reason": failure_reason, "phase1_time_s": None, "phase2_time_s": None,
            "total_time_s": k * dt, "max_strain": obj.max_strain, "collisions": collisions,
            "min_clearance": min_clear, "mean_formation_error_phase2": None, "wall_time_s": 0.0,
        }
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return run


def write_headless_bag(out_dir: Path, scenario: str = "narrow_corners", n_agents: int = 10,
                       seed: int = 1) -> tuple[FixtureRun, dict]:
    """Fly ``swarm_core.mission.HeadlessMission`` and record what world_sim would publish from it.

    The bag holds /world/obstacles, /swarm/poses, /swarm/goals, /swarm/region, /swarm/master,
    /swarm/status (phase, goals_seq, region_seq per step) and /swarm/object (re-run through
    swarm_core's ObjectModel from the recorded positions), as real CDR. Returns the run and the
    mission's own summary, so tests can compare what the report computes from the bag with what
    the mission measured in-process.
    """
    from swarm_core.mission import HeadlessMission
    from swarm_core.scenario import load_scenario

    out_dir = Path(out_dir)
    sc = load_scenario(scenario, n_agents=n_agents, seed=seed)
    result = HeadlessMission(sc, seed=seed).run()
    S, d, P = result.summary, result.trajectories, sc.params
    run = FixtureRun(out_dir, out_dir / "bag", n_agents, seed, not result.arrived, P.dt)
    rec = _Recorder(run.bag_dir, run)
    for topic, msgtype, qos in (("/world/obstacles", "swarm_msgs/msg/ObstacleMap", LATCHED),
                                ("/swarm/poses", "geometry_msgs/msg/PoseArray", RELIABLE),
                                ("/swarm/status", "swarm_msgs/msg/MissionStatus", RELIABLE),
                                ("/swarm/object", "swarm_msgs/msg/ObjectState", RELIABLE),
                                ("/swarm/goals", "swarm_msgs/msg/GoalAssignment", LATCHED),
                                ("/swarm/region", "swarm_msgs/msg/VirtualRegion", LATCHED),
                                ("/swarm/master", "swarm_msgs/msg/MasterDesignation", LATCHED)):
        rec.add(topic, msgtype, qos)
    rec.write("/world/obstacles", ObstacleMap(header=_header(0.0), scenario=sc.name, bounds=_poly(sc.bounds),
                                             obstacles=[_poly(o) for o in sc.obstacles], target=_pt(sc.target)), 0.0)
    t, pos, goals, phase, rseq, regions = d["t"], d["positions"], d["goals"], d["phase"], d["region_seq"], d["regions"]
    center0 = np.asarray(S["phase1_center"], dtype=float)
    k_goal = int(np.flatnonzero(np.isfinite(goals[:, 0, 0]))[0])
    obj = ObjectModel(sc.footprint_local, P.strain_tol, P.speed_spread_tol, sc.obstacles, sc.bounds)
    status = obj.status()
    loaded = False
    prev = pos[0]
    for k in range(len(t)):
        tk = float(t[k])
        if k == k_goal - 1:  # planned at step k_goal - 1, in force from k_goal
            run.goals = goals[k_goal].copy()
            rec.write("/swarm/goals", GoalAssignment(
                header=_header(tk), seq=1, center=_pt(center0), radius=P.r_c, n=P.n, centroid_spacing=P.centroid_spacing,
                chosen_segments=list(S["chosen_segments"]), segment_counts=list(S["segment_counts"]), matching=P.matching,
                agent_ids=list(range(n_agents)), goals=[_pt(g) for g in goals[k_goal]],
                goal_segments=[0] * n_agents), tk)
        for r in regions[regions[:, 4] == k]:
            run.region_centers.append(r[1:3].copy())
            rec.write("/swarm/region", VirtualRegion(
                header=_header(tk), center=_pt(r[1:3]), radius=P.r_c, seq=int(r[0]), phase=1 if r[0] == 1 else 2,
                mode=int(r[3]), planner_id=-1 if r[0] == 1 else int(S["master_id"])), tk)
        if phase[k] == MissionStatus.TRANSPORTING and not loaded:
            run.master_id = int(S["master_id"])
            rec.write("/swarm/master", MasterDesignation(header=_header(tk), master_id=run.master_id, term=1, seed=seed,
                                                         reason="initial random choice"), tk)
            status, loaded = obj.load(pos[k], center0), True
        elif loaded:
            status = obj.update(pos[k], (pos[k] - prev) / P.dt)
        prev = pos[k]
        pa = PoseArray(header=_header(tk))
        for p in pos[k]:
            pose = Pose(position=_pt(p))
            pose.orientation.w = 1.0
            pa.poses.append(pose)
        rec.write("/swarm/poses", pa, tk)
        run.positions.append(pos[k].copy())
        foot = status.footprint_world if loaded else sc.footprint_local + center0
        rec.write("/swarm/object", ObjectState(
            header=_header(tk), loaded=loaded, broken=bool(loaded and status.broken),
            broken_reason=status.reason if loaded else "", pose=Pose(position=_pt(status.center if loaded else center0)),
            footprint=_poly(foot), strain=float(status.strain) if loaded else 0.0, strain_tolerance=P.strain_tol,
            speed_spread=float(status.speed_spread) if loaded else 0.0, speed_spread_tolerance=P.speed_spread_tol,
            clearance=float(min(status.clearance, 1e9)) if loaded else 0.0), tk)
        final = k == len(t) - 1
        rec.write("/swarm/status", MissionStatus(
            header=_header(tk), phase=int(phase[k]), step=k, goals_seq=1 if k >= k_goal else 0, region_seq=int(rseq[k]),
            master_id=run.master_id if phase[k] >= MissionStatus.TRANSPORTING else -1,
            collisions=int(S["collisions"]) if final else 0,
            failure_reason=S["failure_reason"] if final and phase[k] == MissionStatus.FAILED else ""), tk)
    run.steps, run.final_phase = len(t), int(phase[-1])
    run.failure_reason = S["failure_reason"]
    rec.bag.close()
    return run, S
