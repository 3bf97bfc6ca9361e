"""In-process ROS test harness for the swarm nodes: own context and domain, one executor, a fake peer node.

Used by test_ros_agent.py and test_ros_central.py. Every wait polls a condition while spinning (no
blind sleeps); discovery between nodes of one process is fast but still asynchronous.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

_ROOT = Path(__file__).resolve().parents[1]


def _launcher() -> ModuleType:
    """scripts/launch_swarm.py as a module: its free-domain probe is the one the tests use too."""
    mod = sys.modules.get("launch_swarm")
    if mod is None:
        spec = importlib.util.spec_from_file_location("launch_swarm", _ROOT / "scripts" / "launch_swarm.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules["launch_swarm"] = mod
        spec.loader.exec_module(mod)
    return mod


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
        for key, value in _launcher().dds_env().items():  # the launcher's DDS settings (UDPv4 only)
            os.environ.setdefault(key, value)
        self.ctx = Context()
        self.domain = domain_id(offset) if domain is None else int(domain)
        rclpy.init(context=self.ctx, domain_id=self.domain)
        # the nodes' executables default to the events executor; SWARM_TEST_EXECUTOR=single_threaded
        # runs the same tests on the classic one
        if os.environ.get("SWARM_TEST_EXECUTOR", "events") == "events":
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=self.ctx)
        else:
            self.executor = SingleThreadedExecutor(context=self.ctx)
        self.fake = Node("fake_peer", context=self.ctx)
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
