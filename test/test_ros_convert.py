"""swarm_ros.convert: numpy <-> ROS message round trips through real CDR serialisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from workspace_check import require_workspace

require_workspace()

from geometry_msgs.msg import PoseArray  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import LaserScan, PointCloud2  # noqa: E402
from swarm_ros import convert  # noqa: E402
from swarm_core.errors import ConfigError  # noqa: E402
from swarm_core.roles import CentralPlanner  # noqa: E402
from swarm_core.vocabulary import PHASE_NAMES, REGION_MODES, MissionPhase, RegionResult  # noqa: E402
from swarm_core.scenario import load_scenario  # noqa: E402
from swarm_core.sensing import RangeSensor, scan_points  # noqa: E402
from swarm_msgs.msg import GoalAssignment, MissionStatus, ObstacleMap, VirtualRegion  # noqa: E402


def _wire(msg):
    """Serialise and deserialise ``msg`` (CDR), as a subscriber receives it."""
    return deserialize_message(serialize_message(msg), type(msg))


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("narrow_corners", check_path=False)


def _scans(scenario, beta=0.0):
    p = scenario.params
    sensor = RangeSensor(scenario.obstacles, scenario.bounds, p.sensor_range, p.m)
    pos = scenario.starts
    return pos, sensor.scan(pos, beta)


def test_scan_layout_and_world_points_equal_scan_points(scenario):
    p = scenario.params
    pos, ranges = _scans(scenario)
    assert np.any(ranges >= p.sensor_range) and np.any(ranges < p.sensor_range)  # both kinds of beams
    stamp = convert.ns_to_stamp(1_250_000_000)
    msgs = [_wire(convert.ranges_to_scan(ranges[i], stamp, i, p.beta, p.sensor_range)) for i in range(len(pos))]
    m0 = msgs[0]
    assert len(m0.ranges) == p.m
    assert m0.angle_min == pytest.approx(p.beta)
    assert m0.angle_increment == pytest.approx(2 * math.pi / p.m, rel=1e-6)
    assert m0.range_max == pytest.approx(p.sensor_range)
    assert m0.header.frame_id == "robot_0/base_link"
    assert convert.stamp_to_ns(m0.header.stamp) == 1_250_000_000
    no_return = ranges[0] >= p.sensor_range
    assert np.all(np.isinf(np.asarray(m0.ranges)[no_return]))  # REP 117: +inf for no return
    fused = convert.scans_to_world_points(msgs, pos)
    # identical to the core's Eq. 3-5 on the float32 ranges that travel on the wire
    expected = scan_points(pos, ranges.astype(np.float32).astype(np.float64), p.beta, p.sensor_range)
    np.testing.assert_array_equal(fused, expected)
    np.testing.assert_allclose(fused, scan_points(pos, ranges, p.beta, p.sensor_range), atol=1e-5)


def test_an_agents_own_scan_as_scan_data_and_template_bytes_equal_the_laserscan(scenario):
    """An agent hands its planners :func:`convert.ranges_to_scan_data` and sends :class:`LaserScanTemplate` bytes
    instead of building a LaserScan per step: the same world points as the message before it is sent, and bytes
    that decode to the message rclpy would send (a reader's ScanData is the same too)."""
    from swarm_ros.cdr import LaserScanTemplate

    p = scenario.params
    pos, ranges = _scans(scenario, beta=0.3)
    for beta in (0.0, 0.3):
        tpl = LaserScanTemplate(convert.ranges_to_scan(np.ones(p.m), convert.ns_to_stamp(0), 3, beta,
                                                       p.sensor_range, scan_time=p.dt))
        for i, ns in ((3, 0), (3, 1_250_000_001), (3, 17 * 10**9 + 5)):
            msg = convert.ranges_to_scan(ranges[i], convert.ns_to_stamp(ns), i, beta, p.sensor_range, scan_time=p.dt)
            data = convert.ranges_to_scan_data(ranges[i], ns, i, beta, p.sensor_range)
            np.testing.assert_array_equal(convert.scan_to_world_points(data, pos[i]),
                                          convert.scan_to_world_points(msg, pos[i]))
            assert convert.scan_stamp_ns(data) == ns and data.frame_id == msg.header.frame_id
            wire = tpl.serialize(ns, data.ranges)
            assert deserialize_message(wire, LaserScan) == _wire(msg)
            got = convert.scan_cdr_to_data(wire)
            np.testing.assert_array_equal(got.ranges, data.ranges)
            np.testing.assert_array_equal(convert.scan_to_world_points(got, pos[i]),
                                          convert.scan_to_world_points(_wire(msg), pos[i]))


def test_scan_with_heading_and_generic_lidar_layout(scenario):
    p = scenario.params
    pos, ranges = _scans(scenario, beta=0.3)
    msg = _wire(convert.ranges_to_scan(ranges[2], convert.ns_to_stamp(0), 2, 0.3, p.sensor_range))
    np.testing.assert_allclose(convert.scan_to_world_points(msg, pos[2]),
                               scan_points(pos[2:3], ranges[2:3], 0.3, p.sensor_range), atol=1e-5)
    # a 4-beam lidar covering a half turn: angles come from the message, not from 2 pi / m
    lidar = LaserScan(angle_min=-math.pi / 2, angle_increment=math.pi / 3, range_min=0.1, range_max=10.0)
    lidar.ranges = [1.0, float("inf"), 0.05, 2.0]  # one no-return, one below range_min
    pts = convert.scan_to_world_points(_wire(lidar), np.array([1.0, 1.0]))
    np.testing.assert_allclose(pts, [[1.0, 0.0], [1.0 + 2.0 * math.cos(math.pi / 2), 1.0 + 2.0]], atol=1e-6)


def test_bad_scan_is_a_config_error():
    with pytest.raises(ConfigError, match="no beams"):
        convert.scan_to_world_points(LaserScan(range_max=5.0), np.zeros(2))
    bad = LaserScan(range_max=float("nan"))
    bad.ranges = [1.0]
    with pytest.raises(ConfigError, match="range_max"):
        convert.scan_ranges(bad)


def test_phase1_plan_round_trip(scenario):
    p = scenario.params
    pos, ranges = _scans(scenario)
    planner = CentralPlanner(scenario, scenario.seed)
    plan = planner.plan(pos, scan_points(pos, ranges, p.beta, p.sensor_range))
    msg = _wire(convert.plan_to_goal_msg(plan, 1, convert.ns_to_stamp(0)))
    assert msg.seq == 1 and len(msg.goals) == scenario.n_agents and msg.header.frame_id == "world"
    back = convert.goal_msg_to_plan(msg, scenario.n_agents)
    np.testing.assert_array_equal(back.goals, plan.goals)
    np.testing.assert_array_equal(back.center, plan.center)
    np.testing.assert_array_equal(back.goal_segments, plan.goal_segments)
    assert back.radius == plan.radius and back.n == plan.n and back.matching == plan.matching
    assert back.chosen_segments == tuple(plan.chosen_segments)
    assert back.segment_counts == tuple(plan.segment_counts)
    assert back.centroid_spacing == plan.centroid_spacing
    # agent ids in any order map back by id
    shuffled = GoalAssignment(agent_ids=list(reversed(msg.agent_ids)), goals=list(reversed(msg.goals)),
                              goal_segments=list(reversed(msg.goal_segments)), center=msg.center,
                              segment_counts=msg.segment_counts)
    back = convert.goal_msg_to_plan(shuffled, scenario.n_agents)
    np.testing.assert_array_equal(back.goals, plan.goals)
    np.testing.assert_array_equal(back.goal_segments, plan.goal_segments)


def test_bad_goal_assignment_is_a_config_error(scenario):
    pos, ranges = _scans(scenario)
    plan = CentralPlanner(scenario, 0).plan(pos, scan_points(pos, ranges, 0.0, scenario.params.sensor_range))
    msg = convert.plan_to_goal_msg(plan, 1, convert.ns_to_stamp(0))
    msg.agent_ids = list(msg.agent_ids[:-1]) + [0]
    with pytest.raises(ConfigError, match="exactly once"):
        convert.goal_msg_to_plan(msg, scenario.n_agents)
    msg = convert.plan_to_goal_msg(plan, 1, convert.ns_to_stamp(0))
    msg.goals[3].x = float("nan")
    with pytest.raises(ConfigError, match=r"goals\[3\].*finite"):
        convert.goal_msg_to_plan(msg, scenario.n_agents)


def test_vocabulary_equals_the_message_constants():
    """swarm_core.vocabulary is the one list of phases and region modes; the messages' constants agree."""
    for phase in MissionPhase:
        assert getattr(MissionStatus, phase.name) == phase.value and PHASE_NAMES[phase] == phase.name.lower()
    assert len(PHASE_NAMES) == len(MissionPhase)
    for code, mode in enumerate(REGION_MODES):
        assert getattr(VirtualRegion, "MODE_" + mode.upper()) == code
        assert convert.REGION_MODE_CODES[mode] == code and convert.REGION_MODE_NAMES[code] == mode
    modes = sorted(n for n in dir(VirtualRegion) if n.startswith("MODE_"))
    assert modes == sorted("MODE_" + m.upper() for m in REGION_MODES)


@pytest.mark.parametrize("mode", ["initial", "direct", "boundary", "arrived", "blocked"])
def test_region_round_trip(mode):
    region = RegionResult(center=np.array([12.345678901234, -3.25]), radius=8.5, seq=7, mode=mode)
    msg = _wire(convert.region_to_msg(region, convert.ns_to_stamp(3), planner_id=4))
    assert msg.phase == VirtualRegion.PHASE_2 and msg.planner_id == 4 and msg.seq == 7
    back = convert.msg_to_region(msg)
    np.testing.assert_array_equal(back.center, region.center)
    assert (back.radius, back.seq, back.mode) == (8.5, 7, mode)
    first = convert.region_to_msg(RegionResult(center=np.zeros(2), radius=8.5, seq=1, mode="initial"),
                                  convert.ns_to_stamp(0), -1)
    assert first.phase == VirtualRegion.PHASE_1


def test_poses_points_and_obstacles_round_trip(scenario):
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(13, 2)) * 40.0
    msg = _wire(convert.array_to_pose_array(pos, convert.ns_to_stamp(10)))
    np.testing.assert_array_equal(convert.poses_to_array(msg, 13), pos)
    with pytest.raises(ConfigError, match="expected 12 poses"):
        convert.poses_to_array(msg, 12)
    bad = PoseArray()
    bad.header.frame_id = "map"
    with pytest.raises(ConfigError, match="world"):
        convert.poses_to_array(bad)
    cloud = _wire(convert.points_to_cloud(pos, convert.ns_to_stamp(0)))
    assert isinstance(cloud, PointCloud2)
    np.testing.assert_array_equal(convert.cloud_to_points(cloud), pos)
    omap = ObstacleMap(bounds=convert.array_to_polygon(scenario.bounds),
                       obstacles=[convert.array_to_polygon(o) for o in scenario.obstacles])
    obstacles, bounds = convert.obstacle_map_to_arrays(_wire(omap))
    assert len(obstacles) == len(scenario.obstacles)
    for a, b in zip(obstacles, scenario.obstacles):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-4)  # Point32 is float32
    np.testing.assert_allclose(bounds, scenario.bounds, rtol=1e-6)


@pytest.mark.parametrize("n,frame", [(0, "world"), (1, ""), (10, "world"), (100, "world"), (7, "")])
def test_raw_pose_array_decoding_equals_deserialisation(n, frame):
    rng = np.random.default_rng(n)
    pos = rng.normal(size=(n, 2)) * 50.0
    msg = convert.array_to_pose_array(pos, convert.ns_to_stamp(3_141_592_653))
    msg.header.frame_id = frame
    msg.poses = list(msg.poses)
    for pose in msg.poses:
        pose.position.z = 1.5  # other fields must not leak into x, y
        pose.orientation.z = 0.25
    data = serialize_message(msg)
    stamp_ns, got = convert.pose_array_cdr_to_array(data, n)
    assert stamp_ns == 3_141_592_653
    np.testing.assert_array_equal(got.reshape(-1, 2), pos.reshape(-1, 2))
    np.testing.assert_array_equal(got.reshape(-1, 2), convert.poses_to_array(deserialize_message(data, PoseArray)))


def test_raw_pose_array_rejects_wrong_frame_count_and_truncation():
    msg = convert.array_to_pose_array(np.zeros((3, 2)), convert.ns_to_stamp(0))
    msg.header.frame_id = "map"
    with pytest.raises(ConfigError, match="world"):
        convert.pose_array_cdr_to_array(serialize_message(msg))
    data = serialize_message(convert.array_to_pose_array(np.zeros((3, 2)), convert.ns_to_stamp(0)))
    with pytest.raises(ConfigError, match="expected 4 poses"):
        convert.pose_array_cdr_to_array(data, 4)
    with pytest.raises(ConfigError, match="truncated"):
        convert.pose_array_cdr_to_array(data[:-8], 3)


@pytest.mark.parametrize("agent_id", [0, 7, 123])
def test_raw_scan_decoding_gives_the_same_world_points(scenario, agent_id):
    p = scenario.params
    pos, ranges = _scans(scenario, beta=0.2)
    msg = convert.ranges_to_scan(ranges[1], convert.ns_to_stamp(987_654_321), agent_id, 0.2, p.sensor_range)
    data = serialize_message(msg)
    fast = convert.scan_cdr_to_data(data)
    slow = deserialize_message(data, LaserScan)
    assert fast.stamp_ns == 987_654_321 and fast.frame_id == f"robot_{agent_id}/base_link"
    assert convert.scan_stamp_ns(slow) == fast.stamp_ns
    np.testing.assert_array_equal(convert.scan_ranges(fast), convert.scan_ranges(slow))
    np.testing.assert_array_equal(convert.scan_to_world_points(fast, pos[1]), convert.scan_to_world_points(slow, pos[1]))
    with pytest.raises(ConfigError, match="truncated"):
        convert.scan_cdr_to_data(data[:-12])
