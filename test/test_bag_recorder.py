"""swarm_sim.recorder.TopicRecorder with real rclpy publishers: bag read back by independent readers,
and a recorder process stopped by SIGINT / SIGTERM (or killed hard) mid-run leaves a readable bag."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from ros_harness import domain_id, wait_until  # first: names the fix when the workspace is not built

import rclpy  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import (DurabilityPolicy, QoSProfile, ReliabilityPolicy,  # noqa: E402
                       qos_profile_sensor_data)
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.rosbag2 import Reader as Rosbag2Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from swarm_core.results.bagio import BagError, bag_info, parse_qos_profiles, read_bag, recover_bag  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)


def _spin_until(executor, predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.02)
    return predicate()


def test_recorder_pub_sub_bag_read_by_rosbags_and_mcap(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from geometry_msgs.msg import PoseArray, Pose, TwistStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import LaserScan
    from swarm_msgs.msg import VirtualRegion

    from swarm_sim.recorder import TopicRecorder

    context = Context()
    rclpy.init(context=context, domain_id=domain_id(1))
    executor = SingleThreadedExecutor(context=context)
    try:
        talker = rclpy.create_node("bag_test_talker", context=context)
        sim = rclpy.create_node("bag_test_sim", context=context)
        executor.add_node(talker)
        executor.add_node(sim)
        pub_scan = talker.create_publisher(LaserScan, "/robot_0/scan", qos_profile_sensor_data)
        pub_cmd = talker.create_publisher(TwistStamped, "/robot_0/cmd_vel", 10)
        pub_region = talker.create_publisher(VirtualRegion, "/swarm/region", LATCHED)
        region = VirtualRegion(radius=1.5, seq=1, phase=1)
        region.center.x = 2.0
        pub_region.publish(region)  # before the recorder exists: latched delivery

        sim_time_ns = [0]
        recorder = TopicRecorder(sim, tmp_path / "bag", time_fn=lambda: sim_time_ns[0])
        recorder.add("/robot_0/scan", "sensor_msgs/msg/LaserScan", qos_profile_sensor_data)
        recorder.add("/robot_0/cmd_vel", "geometry_msgs/msg/TwistStamped", 10)
        recorder.add("/swarm/region", "swarm_msgs/msg/VirtualRegion", LATCHED)
        recorder.add("/unused", "std_msgs/msg/String", 10)
        pub_clock = sim.create_publisher(Clock, "/clock", 10)
        pub_poses = sim.create_publisher(PoseArray, "/swarm/poses", 10)
        recorder.add_published(pub_clock)
        recorder.add_published(pub_poses, "geometry_msgs/msg/PoseArray")

        assert _spin_until(executor, lambda: pub_scan.get_subscription_count() > 0
                           and pub_cmd.get_subscription_count() > 0
                           and recorder.received_count("/swarm/region") == 1, 20.0)
        assert recorder.last_decoded("/swarm/region").center.x == 2.0

        steps = 30
        for k in range(steps):
            sim_time_ns[0] = k * 100_000_000
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(sim_time_ns[0], 10**9)
            pub_clock.publish(clock)
            recorder.record(pub_clock, clock)
            poses = PoseArray()
            poses.header.frame_id = "world"
            poses.poses = [Pose() for _ in range(3)]
            poses.poses[1].position.x = float(k)
            recorder.record("/swarm/poses", poses)
            scan = LaserScan(range_min=0.0, range_max=5.0, ranges=[float(k)] * 16)
            pub_scan.publish(scan)
            cmd = TwistStamped()
            cmd.twist.linear.x = 0.01 * k
            pub_cmd.publish(cmd)
            # lockstep-style barrier on the recorder's counters
            assert _spin_until(executor, lambda: recorder.received_count("/robot_0/cmd_vel") == k + 1
                               and recorder.received_count("/robot_0/scan") == k + 1, 10.0), k
        assert recorder.total_count() == 1 + 4 * steps
        recorder.close()
        recorder.close()
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)

    bag_dir = tmp_path / "bag"
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts == {"/swarm/region": 1, "/clock": steps, "/swarm/poses": steps,
                      "/robot_0/scan": steps, "/robot_0/cmd_vel": steps, "/unused": 0}
    assert meta["message_count"] == 1 + 4 * steps

    # Independent reader with only the bag's own schemas: every message decodes, counts match.
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        decoded: dict[str, list] = {}
        for connection, timestamp, raw in reader.messages():
            decoded.setdefault(connection.topic, []).append(
                (timestamp, reader.deserialize(raw, connection.msgtype)))
    assert {t: len(v) for t, v in decoded.items()} == {t: c for t, c in counts.items() if c}
    assert [round(m.ranges[0]) for _, m in decoded["/robot_0/scan"]] == list(range(steps))
    assert [ts for ts, _ in decoded["/robot_0/scan"]] == [k * 100_000_000 for k in range(steps)]
    assert decoded["/swarm/poses"][-1][1].poses[1].position.x == steps - 1
    assert decoded["/swarm/region"][0][1].radius == 1.5

    with Rosbag2Reader(bag_dir) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert qos["/robot_0/scan"][0].reliability.name == "BEST_EFFORT"
    assert qos["/swarm/region"][0].durability.name == "TRANSIENT_LOCAL"
    assert qos["/robot_0/cmd_vel"][0].reliability.name == "RELIABLE"

    with open(bag_dir / "bag_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        assert summary.statistics.message_count == 1 + 4 * steps
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "ros2msg" and schema.name.count("/") == 2
            if channel.topic != "/unused":
                assert parse_qos_profiles(channel.metadata["offered_qos_profiles"]), channel.topic
        odom_schema = next(s for s in summary.schemas.values()
                           if s.name == "swarm_msgs/msg/VirtualRegion").data.decode()
        assert "MSG: std_msgs/Header" in odom_schema and "MSG: geometry_msgs/Point" in odom_schema
        assert "MSG: builtin_interfaces/Time" in odom_schema


RECORDER_CHILD = r'''
import sys
import rclpy
from rclpy.executors import ExternalShutdownException
from swarm_sim.recorder import TopicRecorder

rclpy.init()
node = rclpy.create_node("bag_signal_recorder")
recorder = TopicRecorder(node, sys.argv[1], flush_interval_s=float(sys.argv[2]))
reported = [0]
def progress(topic, data, t_ns):
    n = recorder.received_count(topic)
    if n - reported[0] >= 5:
        reported[0] = n
        print(f"got {n}", flush=True)
recorder.add("/chatter", "std_msgs/msg/String", 1000, on_message=progress)
print("ready", flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
finally:
    recorder.close()
    node.destroy_node()
    rclpy.try_shutdown()
print(f"closed {recorder.received_count('/chatter')}", flush=True)
'''


def _flushed_count(bag_dir: Path) -> int:
    """Messages the writer's last flush put on disk, from ``metadata.yaml`` (0 before the first)."""
    try:
        meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())
    except (OSError, yaml.YAMLError):  # not written yet, or (never: it is replaced atomically) partial
        return 0
    return int(meta["rosbag2_bagfile_information"]["message_count"])


def _read_line(proc: subprocess.Popen, timeout_s: float) -> str:
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    if not ready:
        return ""
    return proc.stdout.readline().strip()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL],
                         ids=["SIGINT", "SIGTERM", "SIGKILL"])
def test_signal_mid_run_leaves_readable_bag(tmp_path, monkeypatch, sig):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from std_msgs.msg import String

    domain = domain_id(10 + int(sig))
    bag_dir = tmp_path / "bag"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    flush_interval = "0.2"
    proc = subprocess.Popen([sys.executable, "-c", RECORDER_CHILD, str(bag_dir), flush_interval],
                            stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True, env=env)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    executor = SingleThreadedExecutor(context=context)
    try:
        assert _read_line(proc, 60) == "ready"
        node = rclpy.create_node("bag_signal_talker", context=context)
        executor.add_node(node)
        pub = node.create_publisher(String, "/chatter", 1000)
        assert _spin_until(executor, lambda: pub.get_subscription_count() > 0, 30.0)
        sent = 0
        confirmed = 0
        while confirmed < 40:
            pub.publish(String(data=f"m{sent}"))
            sent += 1
            executor.spin_once(timeout_sec=0.005)
            ready, _, _ = select.select([proc.stdout], [], [], 0)
            if ready:
                line = proc.stdout.readline().strip()
                assert line.startswith("got "), line
                confirmed = int(line.split()[1])
            assert sent < 5000, "the recorder child never confirmed 40 messages"
        if sig == signal.SIGKILL:
            # a hard kill keeps what was flushed: wait (bounded) until a periodic flush has put every
            # confirmed message on disk (metadata.yaml is rewritten after the chunk at each flush)
            assert wait_until(lambda: _flushed_count(bag_dir) >= confirmed, 30.0, period=0.02), \
                f"no flush of {confirmed} messages within 30 s"
        # Mid-run: keep publishing while the signal arrives.
        proc.send_signal(sig)
        for _ in range(20):
            pub.publish(String(data=f"m{sent}"))
            sent += 1
            executor.spin_once(timeout_sec=0.001)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pytest.fail(f"recorder child did not exit within 30 s of {sig.name}")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
        proc.stdout.close()

    if sig == signal.SIGKILL:
        with pytest.raises(BagError, match="truncated"):
            read_bag(bag_dir)
        recover_bag(bag_dir)
    info = bag_info(bag_dir)
    data = [m.data for m in read_bag(bag_dir)]
    store = get_typestore(Stores.ROS2_JAZZY)
    texts = [store.deserialize_cdr(d, "std_msgs/msg/String").data for d in data]
    # Nothing recorded before the signal is lost, and the bag holds a gap-free prefix.
    assert len(texts) >= confirmed
    assert texts == [f"m{i}" for i in range(len(texts))]
    assert info.message_count == len(texts)
    with Rosbag2Reader(bag_dir) as reader:
        assert reader.message_count == len(texts)
        assert sum(1 for _ in reader.messages()) == len(texts)
