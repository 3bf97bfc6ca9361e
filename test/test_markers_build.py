"""swarm_sim.markers: MarkerArray contents, built without a running ROS graph."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "swarm_sim"))

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from swarm_sim.markers import build_markers, delete_all_markers, strain_color  # noqa: E402


def _by_ns(arr: MarkerArray) -> dict[str, Marker]:
    out = {}
    for m in arr.markers:
        assert (m.ns, m.id) not in {(k, v.id) for k, v in out.items()}, "duplicate ns/id"
        out[m.ns] = m
    return out


def _full(strain: float = 0.0) -> MarkerArray:
    obstacles = [np.array([[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]]),
                 np.array([[30.0, 0.0], [40.0, 0.0], [35.0, 5.0]])]
    positions = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    goals = positions + 0.5
    foot = np.array([[-1.0, -1.0], [2.0, -1.0], [2.0, 2.0], [-1.0, 2.0]])
    return build_markers(12.5, obstacles, positions, (0.5, 0.5), 8.5, goals, foot, strain, 0.02, 2,
                         (100.0, 100.0), bounds=np.array([[-5, -5], [105, -5], [105, 105], [-5, 105]]))


def test_every_marker_present_in_world_frame_with_stable_ids() -> None:
    arr = _full()
    ns = _by_ns(arr)
    assert set(ns) == {"obstacles", "bounds", "agents", "master", "region", "goals", "object", "target", "labels"}
    for m in arr.markers:
        assert m.header.frame_id == "world"
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (12, 500_000_000)
        assert m.id == 0 and m.action == Marker.ADD
    assert ns["obstacles"].type == Marker.LINE_LIST
    assert len(ns["obstacles"].points) == 2 * (4 + 3)  # one point pair per polygon edge
    first_edge = [(p.x, p.y) for p in ns["obstacles"].points[:2]]
    assert first_edge == [(10.0, 10.0), (20.0, 10.0)]
    last_edge = [(p.x, p.y) for p in ns["obstacles"].points[-2:]]
    assert last_edge == [(35.0, 5.0), (30.0, 0.0)]  # closing edge of the triangle
    assert ns["agents"].type == Marker.SPHERE_LIST and len(ns["agents"].points) == 4
    assert [(p.x, p.y) for p in ns["agents"].points][3] == (1.0, 1.0)
    assert ns["master"].type == Marker.SPHERE
    assert (ns["master"].pose.position.x, ns["master"].pose.position.y) == (0.0, 1.0)  # agent 2
    assert ns["master"].scale.x > ns["agents"].scale.x
    region = np.array([(p.x, p.y) for p in ns["region"].points])
    assert ns["region"].type == Marker.LINE_STRIP
    assert np.allclose(np.hypot(region[:, 0] - 0.5, region[:, 1] - 0.5), 8.5)
    assert np.allclose(region[0], region[-1])
    assert ns["goals"].type == Marker.POINTS and len(ns["goals"].points) == 4
    obj = ns["object"]
    assert obj.type == Marker.LINE_STRIP and len(obj.points) == 5  # closed ring
    assert (obj.points[0].x, obj.points[0].y) == (obj.points[-1].x, obj.points[-1].y)
    assert ns["target"].pose.position.x == 100.0 and ns["target"].type == Marker.CYLINDER
    assert "strain" in ns["labels"].text


def test_footprint_colour_goes_green_to_red_with_strain() -> None:
    ok = _by_ns(_full(0.0))["object"].color
    half = _by_ns(_full(0.01))["object"].color
    bad = _by_ns(_full(0.05))["object"].color
    assert ok.g > 0.5 and ok.r < 0.2
    assert bad.r > 0.8 and bad.g < 0.2
    assert ok.r < half.r < bad.r and ok.g > half.g > bad.g
    assert strain_color(None, 0.02) == strain_color(0.01, 0.0)  # unknown -> the same neutral grey


def test_none_arguments_give_no_marker_and_no_master() -> None:
    arr = build_markers(None, None, None, None, None, None, None, None, None, None, None)
    assert arr.markers == []
    arr = build_markers(1.0, None, np.zeros((3, 2)), None, None, None, None, None, None, -1, None)
    assert [m.ns for m in arr.markers] == ["agents"]
    arr = build_markers(1.0, None, np.zeros((3, 2)), (0, 0), None, None, None, None, None, 7, None)
    assert [m.ns for m in arr.markers] == ["agents"]  # master id out of range, radius unknown


def test_serialises_as_cdr_and_delete_all() -> None:
    arr = _full(0.005)
    back = deserialize_message(serialize_message(arr), MarkerArray)
    assert [m.ns for m in back.markers] == [m.ns for m in arr.markers]
    clear = delete_all_markers(3.0)
    assert len(clear.markers) == 1 and clear.markers[0].action == Marker.DELETEALL
