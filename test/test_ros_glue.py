"""swarm_ros's shared pieces: the one CDR Header parser, topic names, the step cache and the match gate."""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ros_harness import Harness  # noqa: E402  (first: fails, naming the fix, when the workspace is not built)

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseArray, TwistStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from swarm_core.errors import ConfigError  # noqa: E402
from swarm_ros import convert, topics  # noqa: E402
from swarm_ros.cdr import CDR_ORIGIN, align, read_header, read_stamp  # noqa: E402
from swarm_ros.matched import MatchGate  # noqa: E402
from swarm_ros.qos import COMMAND_QOS  # noqa: E402
from swarm_ros.step_cache import KEEP, StepCache  # noqa: E402


@pytest.mark.parametrize("frame", ["", "w", "abc", "world", "robot_3/base_link", "x" * 9])
@pytest.mark.parametrize("cls", [TwistStamped, LaserScan, PoseArray])
def test_read_header_equals_rclpy_for_every_frame_length(cls, frame):
    ns = 1_234_567_890_123
    msg = cls(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame))
    data = serialize_message(msg)
    head = read_header(data)
    assert head is not None and head.stamp_ns == ns and head.frame_id == frame
    # the next field starts right after the NUL: for PoseArray the uint32 pose count (0 here)
    assert head.end == 12 + len(frame) + 1
    if cls is PoseArray:
        assert struct.unpack_from("<I", data, CDR_ORIGIN + align(head.end, 4)) == (0,)
    assert read_header(data, frame=False).frame_id == "" and read_stamp(data, cls) == ns


def test_read_header_declines_other_encodings_and_short_buffers():
    data = bytearray(serialize_message(TwistStamped(header=Header(frame_id="world"))))
    assert read_header(bytes(data[:15])) is None
    data[1] = 0  # big-endian CDR: not parsed here, rclpy's deserialiser handles it
    assert read_header(bytes(data)) is None
    assert [align(x, 8) for x in (0, 1, 8, 9)] == [0, 8, 8, 16] and align(13, 4) == 16


def test_pose_array_reader_reports_a_truncated_message():
    data = serialize_message(convert.array_to_pose_array(np.zeros((3, 2)), convert.ns_to_stamp(5)))
    assert convert.pose_array_cdr_to_array(data, 3)[0] == 5
    for cut in (24, len(data) - 8):
        with pytest.raises(ConfigError, match="truncated"):
            convert.pose_array_cdr_to_array(data[:cut], 3)


def test_topic_names():
    assert (topics.scan_topic(4), topics.cmd_vel_topic(4), topics.odom_topic(4)) == \
        ("/robot_4/scan", "/robot_4/cmd_vel", "/robot_4/odom")
    assert topics.robot_ns(12) == "robot_12" and topics.base_link_frame(0) == "robot_0/base_link"
    assert convert.ranges_to_scan(np.ones(8), convert.ns_to_stamp(0), 2, 0.0, 10.0).header.frame_id == \
        topics.base_link_frame(2)
    names = [topics.CLOCK, topics.OBSTACLES, topics.POSES, topics.STATUS, topics.OBJECT, topics.MARKERS,
             topics.GOALS, topics.REGION, topics.MASTER, topics.LOAD, topics.MAP_POINTS, topics.STEP_ACK]
    assert len(set(names)) == len(names) and all(n.startswith("/") for n in names)


def test_step_cache_keeps_the_newest_keys():
    c = StepCache(keep=3)
    for k in (5, 1, 7, 3):
        c.put(k, str(k))
    assert sorted(c) == [3, 5, 7]
    c.slot(9)["a"] = 1
    assert sorted(c) == [5, 7, 9] and c[9] == {"a": 1}
    c.slot(2)["b"] = 2  # older than every kept key: dropped at once
    assert 2 not in c
    c.drop_below(7)
    assert sorted(c) == [7, 9]
    assert StepCache().keep == KEEP
    with pytest.raises(ValueError):
        StepCache(keep=0)


def test_step_cache_near_finds_the_pose_sample_of_a_lidar_stamp():
    dt = 50_000_000
    poses = StepCache()
    for k in range(4):
        poses.put(k * dt, f"pose {k}")
    assert poses.near(2 * dt, dt // 2) == "pose 2"  # exact: simulation
    assert poses.near(2 * dt + dt // 2, dt // 2) == "pose 2"  # odometry on the dt/2 grid: the earlier on a tie
    assert poses.near(2 * dt + 30_000_000, dt // 2) == "pose 3"
    assert poses.near(9 * dt, dt // 2) is None  # no sample that close

def test_match_gate_opens_once_a_subscriber_is_matched_and_stays_open():
    h = Harness(offset=75)
    try:
        node = h.add(Node("gate_owner", context=h.ctx))
        pub = node.create_publisher(TwistStamped, "/gate_test/cmd", COMMAND_QOS)
        gate = MatchGate(node, pub)
        calls: list[int] = []
        assert not gate.ready()
        gate.when_ready(lambda: calls.append(1))
        h.spin_for(0.2)
        assert calls == [] and gate.polling
        sub = h.fake.create_subscription(TwistStamped, "/gate_test/cmd", lambda m: None, COMMAND_QOS)
        h.spin_until(lambda: calls == [1], what="the gate's callback after the match")
        assert gate.ready() and not gate.polling
        h.fake.destroy_subscription(sub)
        h.spin_for(0.2)
        assert gate.ready()  # checked until it first holds, not afterwards
        assert MatchGate(node, pub, open=True).ready()
    finally:
        h.close()


_SHUTDOWN_ORDER = r"""
from rclpy.node import Node
from std_msgs.msg import String
from swarm_ros import node_common
order = []
make = node_common.make_executor

class Spy:  # the node's executor, with its shutdown on record
    def __init__(self, node):
        self.inner = make(node)
    def add_node(self, node):
        self.inner.add_node(node)
    def spin_once(self, timeout_sec=None):
        self.inner.spin_once(timeout_sec=timeout_sec)
    def shutdown(self, timeout_sec=None):
        order.append("executor shutdown")
        return self.inner.shutdown(timeout_sec)

class Probe(Node):
    def __init__(self):
        super().__init__("shutdown_probe")
        self.create_publisher(String, "/probe", 10)  # publisher and subscription: QoS event handlers (matched)
        self.create_subscription(String, "/probe", lambda _m: None, 10)
        self.spins = 0
    def destroy_node(self):
        order.append("destroy_node")
        super().destroy_node()

node_common.make_executor = Spy
def done(n):
    n.spins += 1
    return n.spins > 3
code = node_common.run_node_main("shutdown_probe", lambda: [Probe()], [], done=done)
print("order:", ", ".join(order), "exit", code, flush=True)
"""


def test_a_node_main_shuts_its_executor_down_before_it_destroys_the_nodes():
    """run_node_main: the executor lets go of the nodes' entities before they are destroyed (else an event handler's
    destruction waited for the executor object's end, after rclpy shut down, and a node sometimes hung at exit)."""
    import subprocess

    from ros_harness import domain_env, domain_id

    out = subprocess.run([sys.executable, "-c", _SHUTDOWN_ORDER], env=domain_env(domain_id(97)), capture_output=True,
                         text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert "order: executor shutdown, destroy_node exit 0" in out.stdout, (out.stdout, out.stderr)


_STUCK_TEARDOWN = r"""
import ctypes, sys, time
from rclpy.node import Node
from swarm_ros import node_common

class Stuck(Node):
    def __init__(self):
        super().__init__("stuck_probe")
        self.exit_code = 3
    def close_outputs(self):
        print("outputs closed", flush=True)
    def destroy_node(self):  # as the middleware's teardown hangs at times (TeardownWatchdog)
        if sys.argv[1] == "gil_held":
            ctypes.PyDLL(None).sleep(60)  # native code that keeps the GIL, as rcl's spin did
        else:
            time.sleep(60)

node_common.run_node_main("stuck_probe", lambda: [Stuck()], [], done=lambda n: True, teardown_timeout_s=1.0)
print("not reached", flush=True)
"""


@pytest.mark.parametrize("gil", ["gil_released", "gil_held"])
def test_a_teardown_that_hangs_ends_the_process_after_its_outputs(gil):
    """TeardownWatchdog: close_outputs runs first; a destroy_node that does not return ends the process after the
    timeout: with the node's exit code and one line naming what happened, or, when the hang keeps the GIL, by
    faulthandler's watchdog 5 s later (exit 1, "Timeout" and the stacks). No SIGKILL needed either way."""
    import subprocess
    import time

    from ros_harness import domain_env, domain_id

    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-c", _STUCK_TEARDOWN, gil], env=domain_env(domain_id(98)),
                         capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    took = time.monotonic() - t0
    assert out.stdout == "outputs closed\n", (out.returncode, out.stdout, out.stderr)
    if gil == "gil_released":
        assert out.returncode == 3, (out.returncode, out.stderr)
        assert "stuck_probe: the ROS teardown (executor, nodes, DDS participant) did not end within 1 s" in out.stderr
    else:
        assert out.returncode == 1 and "Timeout (0:00:06)!" in out.stderr and "destroy_node" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr and took < 30, (took, out.stderr)
