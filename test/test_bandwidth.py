"""swarm_core.results.bandwidth: per-topic rates and one robot's link, from a bag written here."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm_core.results.bagio import BagWriter, qos_dict
from swarm_core.results.bandwidth import main, robot_link, topic_rates

pytestmark = pytest.mark.usefixtures("ros_workspace")  # rclpy serialises the messages


SIZES: dict[str, int] = {}


def _payloads() -> dict[str, bytes]:
    """Real CDR (the suite checks that every recorded message decodes), one message per topic kind."""
    from geometry_msgs.msg import Pose, PoseArray  # noqa: PLC0415
    from nav_msgs.msg import Odometry  # noqa: PLC0415
    from rclpy.serialization import serialize_message  # noqa: PLC0415
    from sensor_msgs.msg import LaserScan  # noqa: PLC0415
    from swarm_msgs.msg import VirtualRegion  # noqa: PLC0415
    from visualization_msgs.msg import Marker, MarkerArray  # noqa: PLC0415

    data = {"scan": serialize_message(LaserScan(ranges=[1.0] * 16)),
            "odom": serialize_message(Odometry()),
            "poses": serialize_message(PoseArray(poses=[Pose()] * 4)),
            "region": serialize_message(VirtualRegion()),
            "markers": serialize_message(MarkerArray(markers=[Marker()] * 10))}
    SIZES.update({k: len(v) for k, v in data.items()})
    return data


def _bag(path: Path) -> Path:
    """10 sim s: 2 robots' scans at 20 Hz, odometry (robot-local) at 20 Hz, poses at 20 Hz (and one
    more at t = 10 s), regions at 2 Hz, markers at 2 Hz (viewers only)."""
    p = _payloads()
    bag = BagWriter(path)
    be = [qos_dict(reliability="best_effort", depth=5)]
    rel = [qos_dict()]
    for i in range(2):
        bag.add_topic(f"/robot_{i}/scan", "sensor_msgs/msg/LaserScan", be)
        bag.add_topic(f"/robot_{i}/odom", "nav_msgs/msg/Odometry", rel)
    bag.add_topic("/swarm/poses", "geometry_msgs/msg/PoseArray", rel)
    bag.add_topic("/swarm/region", "swarm_msgs/msg/VirtualRegion", rel)
    bag.add_topic("/swarm/markers", "visualization_msgs/msg/MarkerArray", rel)
    for k in range(201):  # t = 0 .. 10 s every 50 ms
        t = k * 50_000_000
        bag.write("/swarm/poses", p["poses"], t)
        if k == 200:
            break
        for i in range(2):
            bag.write(f"/robot_{i}/scan", p["scan"], t)
            bag.write(f"/robot_{i}/odom", p["odom"], t)
        if k % 10 == 0:
            bag.write("/swarm/region", p["region"], t)
            bag.write("/swarm/markers", p["markers"], t)
    bag.close()
    return path


def test_rates_per_topic_are_payload_bytes_per_sim_second(tmp_path: Path) -> None:
    rates = {r.topic: r for r in topic_rates(_bag(tmp_path / "bag"))}
    assert rates["/robot_0/scan"].count == 200 and rates["/robot_0/scan"].duration_s == pytest.approx(10.0)
    assert rates["/robot_0/scan"].bytes_per_s == pytest.approx(200 * SIZES["scan"] / 10.0)
    assert rates["/robot_0/scan"].hz == pytest.approx(20.0)
    assert rates["/swarm/region"].mean_size == pytest.approx(SIZES["region"])


def test_a_robot_link_counts_what_crosses_the_network(tmp_path: Path) -> None:
    link = robot_link(topic_rates(_bag(tmp_path / "bag")))
    assert link.n_robots == 2
    scan = 200 * SIZES["scan"] / 10.0
    assert link.sent == pytest.approx(scan)  # its scan; odometry stays on the robot
    # poses + regions, not the markers (viewers only)
    assert link.taken == pytest.approx(201 * SIZES["poses"] / 10.0 + 20 * SIZES["region"] / 10.0)
    assert link.master_taken == pytest.approx(scan)  # the other robot's scan
    assert link.master_sent == pytest.approx(20 * SIZES["region"] / 10.0)  # its regions to the one other robot


def test_command_line_prints_tables_and_names_a_bad_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(_bag(tmp_path / "bag"))]) == 0
    out = capsys.readouterr().out
    assert "| `/robot_<i>/scan` (2 topics) |" in out
    assert f"| an agent | {200 * SIZES['scan'] / 10.0 / 1e3:.2f} (its scan) |" in out
    assert "not in this bag, so not counted: /swarm/status" in out
    assert main([str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bandwidth: ") and "Traceback" not in err
