"""swarm_core.results.report_data: CDR fast path, goals in force, formation errors and outcome from messages."""

from __future__ import annotations

import numpy as np
import pytest

from workspace_check import require_workspace

require_workspace()  # swarm_msgs comes from the built workspace

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point, Pose, PoseArray  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from swarm_msgs.msg import GoalAssignment, MissionStatus, VirtualRegion  # noqa: E402

from swarm_core.results.report_data import PoseXY, decode_pose_array_xy, run_data_from_messages  # noqa: E402


def _pose_array(n: int, frame: str, t: float, rng: np.random.Generator) -> tuple[PoseArray, np.ndarray]:
    xy = rng.normal(0.0, 50.0, (n, 2))
    msg = PoseArray(header=Header(stamp=Time(sec=int(t), nanosec=int(round((t % 1) * 1e9))), frame_id=frame))
    for x, y in xy:
        pose = Pose(position=Point(x=float(x), y=float(y), z=0.5))
        pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg, xy


@pytest.mark.parametrize("n,frame", [(0, "world"), (1, ""), (3, "w"), (10, "world"), (257, "a_longer_frame_name")])
def test_pose_array_fast_path_matches_full_decode(n: int, frame: str) -> None:
    rng = np.random.default_rng(n)
    msg, xy = _pose_array(n, frame, 12.25, rng)
    data = serialize_message(msg)
    fast = decode_pose_array_xy(data)
    assert fast is not None
    assert fast.stamp_s == pytest.approx(12.25)
    assert fast.xy.shape == (n, 2) and np.array_equal(fast.xy, xy)
    full = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(data, "geometry_msgs/msg/PoseArray")
    assert np.array_equal(fast.xy, np.array([[p.position.x, p.position.y] for p in full.poses]).reshape(-1, 2))


def test_pose_array_fast_path_rejects_other_buffers() -> None:
    assert decode_pose_array_xy(b"") is None
    assert decode_pose_array_xy(b"\x00\x00\x00\x00" + bytes(40)) is None  # big-endian encapsulation
    msg, _ = _pose_array(5, "world", 1.0, np.random.default_rng(0))
    assert decode_pose_array_xy(serialize_message(msg)[:-8]) is None  # truncated


def _stamp(t: float) -> Time:
    return Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))


def _messages(final_phase: int | None):
    """Two agents; goals seq 1 at t=0; region 2 moves the centre by (1, 0) at t=0.2 (in force from 0.3)."""
    goals = np.array([[1.0, 0.0], [-1.0, 0.0]])
    plan = GoalAssignment(header=Header(stamp=_stamp(0.0)), seq=1, center=Point(), radius=8.5, n=49,
                          centroid_spacing=2 * 8.5 / 147, chosen_segments=[1, 3], segment_counts=[5, 5, 5, 5],
                          matching="index", agent_ids=[1, 0], goals=[Point(x=g[0], y=g[1]) for g in goals[::-1]],
                          goal_segments=[3, 1])
    yield "/swarm/goals", 0.0, plan
    yield "/swarm/region", 0.0, VirtualRegion(header=Header(stamp=_stamp(0.0)), center=Point(), radius=8.5, seq=1,
                                              phase=1, mode=0, planner_id=-1)
    positions = [np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([[1.0, 0.0], [-1.0, 0.0]]),
                 np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([[1.5, 0.0], [-0.5, 0.0]])]
    region_seq = [0, 1, 1, 2]
    for k, p in enumerate(positions):
        t = 0.1 * k
        phase = MissionStatus.FORMING if k < 3 else MissionStatus.TRANSPORTING
        if final_phase is not None and k == 3:
            phase = final_phase
        yield "/swarm/poses", t, PoseXY(t, p)
        yield "/swarm/status", t, MissionStatus(header=Header(stamp=_stamp(t)), phase=phase, step=k,
                                                goals_seq=0 if k == 0 else 1, region_seq=region_seq[k],
                                                failure_reason="timeout" if phase == MissionStatus.FAILED else "")
        if k == 2:
            yield "/swarm/region", t, VirtualRegion(header=Header(stamp=_stamp(t)), center=Point(x=1.0), radius=8.5,
                                                    seq=2, phase=2, mode=1, planner_id=0)
            yield "/swarm/region", t, VirtualRegion(header=Header(stamp=_stamp(t)), center=Point(x=1.0), radius=8.5,
                                                    seq=2, phase=2, mode=1, planner_id=0)  # a duplicate: ignored


def test_goals_in_force_follow_status_seqs_and_errors() -> None:
    run = run_data_from_messages(_messages(MissionStatus.ARRIVED), source="test")
    assert run.n_agents == 2 and len(run.regions) == 2 and [r.mode for r in run.regions] == ["initial", "direct"]
    assert np.allclose(run.plan.goals, [[1.0, 0.0], [-1.0, 0.0]])  # re-ordered by agent id
    om = run.goals_in_force()
    assert np.all(np.isnan(om[0]))
    assert np.allclose(om[1], [[1.0, 0.0], [-1.0, 0.0]]) and np.allclose(om[2], om[1])
    assert np.allclose(om[3], [[2.0, 0.0], [0.0, 0.0]])  # shifted by region 2's centre (Eqs. 15-16)
    e = run.goal_error()
    assert np.isnan(e[0]) and e[1] == 0.0 and e[3] == pytest.approx(0.5)
    ts, es = run.shape_error()
    assert np.allclose(ts, [0.1, 0.2, 0.3]) and np.allclose(es, 0.0)  # the shape never changed
    assert np.allclose(run.distance_travelled()[-1], [1.5, 1.5])
    ok, text = run.outcome()
    assert ok and "succeeded" in text


def test_outcome_failed_and_interrupted() -> None:
    ok, text = run_data_from_messages(_messages(MissionStatus.FAILED)).outcome()
    assert not ok and "FAILED" in text and "timeout" in text
    ok, text = run_data_from_messages(_messages(None)).outcome()
    assert not ok and "did not finish" in text and "transporting" in text
