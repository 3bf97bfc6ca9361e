"""Shared ROS test harness: own context and domain, one executor, a fake peer node; a listener
thread; script modules; bounded waits.

Used by the ROS test modules (test_ros_agent, test_ros_central, test_ros_latched, test_ros_sim,
test_replay_topics, test_report_launcher, ...). Importing it first checks that the workspace is
built and sourced (:func:`workspace_check.require_workspace`): without it, the importing module
fails at collection with the fix named. Every wait polls a condition (no blind sleeps);
discovery between nodes of one process is fast but still asynchronous.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import ModuleType
from typing import Callable

from workspace_check import require_workspace

require_workspace()

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from swarm_ros import startup_gate  # noqa: E402

_ROOT = Path(__file__).resolve().parents[1]
REPLAY = _ROOT / "scripts" / "replay.py"
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# best effort like sensor data, but a deep queue: what is counted is what the replay delivers, not how far
# the test's own spinning thread falls behind on a loaded machine (depth 5 lost 40 % of the scans at load 15)
SENSOR_DEEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)


def script_module(name: str) -> ModuleType:
    """``scripts/<name>.py`` imported as the module ``<name>`` (once per test process)."""
    mod = sys.modules.get(name)
    if mod is None:
        spec = importlib.util.spec_from_file_location(name, _ROOT / "scripts" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return mod


def _launcher() -> ModuleType:
    """scripts/launch_swarm.py as a module: its free-domain probe is the one the tests use too."""
    return script_module("launch_swarm")


def wait_until(cond: Callable[[], bool], timeout: float, period: float = 0.05) -> bool:
    """Poll ``cond()`` every ``period`` s until it holds or ``timeout`` wall seconds pass; its last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(period)
    return cond()


def domain_id(offset: int) -> int:
    """A free ROS domain id (1..101) for this test process and test.

    Starts from a value derived from the pid and ``offset`` and skips domains in which another
    participant (another helper's run, another test) already lives, so tests never cross-talk.
    """
    base = int(os.environ.get("SWARM_TEST_DOMAIN_BASE", "0"))
    first = (base * 7 + os.getpid() * 3 + offset) % 101
    found = _launcher().first_free_domain(first)
    if found is None:
        raise RuntimeError("no free ROS domain id in 1..101")
    return found


class Harness:
    """A private rclpy context with an executor; ``fake`` is a plain node for fake peers."""

    def __init__(self, offset: int = 0, domain: int | None = None) -> None:
        for key, value in _launcher().dds_env().items():  # the launcher's DDS settings
            os.environ.setdefault(key, value)
        self.ctx = Context()
        self.domain = domain_id(offset) if domain is None else int(domain)
        startup_gate.acquire()  # participants are created one at a time, like the nodes' (init_ros)
        try:
            rclpy.init(context=self.ctx, domain_id=self.domain)
            self.fake = Node("fake_peer", context=self.ctx)
        finally:
            startup_gate.release()
        # the nodes' executables default to the events executor; SWARM_TEST_EXECUTOR=single_threaded
        # runs the same tests on the classic one
        if os.environ.get("SWARM_TEST_EXECUTOR", "events") == "events":
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=self.ctx)
        else:
            self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.fake)
        self.nodes: list[Node] = [self.fake]

    def add(self, node: Node) -> Node:
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(self, cond: Callable[[], bool], timeout: float = 10.0, what: str = "condition") -> None:
        """Spin until ``cond()`` holds; fail with ``what`` after ``timeout`` wall seconds."""
        end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds`` wall seconds (used only to check that something does NOT happen)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.ctx)


class Listener:
    """Subscribers on their own context and domain, spinning in a thread; records what arrives.

    Topics: /swarm/status and /swarm/poses (keep all), /world/obstacles (latched), /robot_0/scan
    (sensor data), /clock (keep all); ``got[topic]`` holds the messages in arrival order.
    """

    def __init__(self, domain_id: int) -> None:
        from geometry_msgs.msg import PoseArray
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import LaserScan
        from swarm_msgs.msg import MissionStatus, ObstacleMap

        self.ctx = Context()
        startup_gate.acquire()
        try:
            rclpy.init(context=self.ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
            self.node = rclpy.create_node("replay_test_listener", context=self.ctx)
        finally:
            startup_gate.release()
        self.got: dict[str, list] = {"/swarm/status": [], "/swarm/poses": [], "/world/obstacles": [],
                                     "/robot_0/scan": [], "/clock": []}
        self.lock = threading.Lock()
        for topic, mtype, qos in (("/swarm/status", MissionStatus, KEEP_ALL), ("/swarm/poses", PoseArray, KEEP_ALL),
                                  ("/world/obstacles", ObstacleMap, LATCHED),
                                  ("/robot_0/scan", LaserScan, SENSOR_DEEP), ("/clock", Clock, KEEP_ALL)):
            self.node.create_subscription(mtype, topic, self._cb(topic), qos)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self.ctx.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - context shut down under us at the end
                return

    def _cb(self, topic: str):
        def cb(msg) -> None:
            with self.lock:
                self.got[topic].append(msg)
        return cb

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self.got[topic])

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
        self.thread.join(timeout=5)


def domain_env(domain_id: int) -> dict[str, str]:
    """This process's environment with ``ROS_DOMAIN_ID`` and localhost-only discovery."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def start_replay(domain_id: int, *args: str) -> subprocess.Popen:
    """``scripts/replay.py args...`` in ``domain_id``, stdout and stderr piped (text)."""
    return subprocess.Popen([sys.executable, str(REPLAY), *args], env=domain_env(domain_id), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def stop(proc: subprocess.Popen) -> None:
    """Test clean-up: kill ``proc`` (by its PID) if it still runs and reap it."""
    if proc.poll() is None:
        proc.kill()
        proc.wait(timeout=10)
