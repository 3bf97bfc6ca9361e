#!/usr/bin/env python3
"""Benchmark of the recording path: BagWriter alone, then rclpy publisher -> TopicRecorder -> bag.

Prints messages per second and microseconds per message for
  1. ``BagWriter.write`` of LaserScan-sized CDR payloads (no ROS),
  2. ``TopicRecorder`` raw subscriptions fed by a publisher in the same process (one executor),
  3. ``TopicRecorder.record`` of messages the node publishes itself (serialize_message path),
and the read-back rate of ``read_bag``. Run with the workspace sourced (``. scripts/env.sh``):

    python scripts/benchmark_bag_io.py [--messages 20000] [--beams 36]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def bench_writer(out: Path, n: int, payload: bytes) -> float:
    from swarm_core.results.bagio import BagWriter, qos_dict

    bag = BagWriter(out)
    bag.add_topic("/robot_0/scan", "sensor_msgs/msg/LaserScan",
                  [qos_dict(reliability="best_effort", depth=5)])
    start = time.perf_counter()
    for i in range(n):
        bag.write("/robot_0/scan", payload, i * 1_000_000)
    bag.close()
    return time.perf_counter() - start


def bench_read(out: Path) -> tuple[int, float]:
    from swarm_core.results.bagio import read_bag

    start = time.perf_counter()
    count = sum(1 for _ in read_bag(out))
    return count, time.perf_counter() - start


def bench_recorder(out: Path, n: int, beams: int) -> tuple[float, float]:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import LaserScan

    from swarm_sim.recorder import TopicRecorder

    context = Context()
    rclpy.init(context=context, domain_id=1 + os.getpid() % 100)
    executor = SingleThreadedExecutor(context=context)
    try:
        node = rclpy.create_node("bench_recorder", context=context)
        talker = rclpy.create_node("bench_talker", context=context)
        executor.add_node(node)
        executor.add_node(talker)
        recorder = TopicRecorder(node, out / "sub", time_fn=lambda: 0)
        recorder.add("/scan", "sensor_msgs/msg/LaserScan", 1000)
        pub = talker.create_publisher(LaserScan, "/scan", 1000)
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        scan = LaserScan(ranges=[1.0] * beams)
        start = time.perf_counter()
        for i in range(n):
            pub.publish(scan)
            while recorder.received_count("/scan") <= i - 500:
                executor.spin_once(timeout_sec=0.01)
        while recorder.received_count("/scan") < n and time.monotonic() < deadline + 120:
            executor.spin_once(timeout_sec=0.01)
        sub_s = time.perf_counter() - start
        got = recorder.received_count("/scan")
        recorder.close()

        own = TopicRecorder(talker, out / "own", time_fn=lambda: 0)
        own_pub = talker.create_publisher(LaserScan, "/own_scan", 10)
        own.add_published(own_pub)
        start = time.perf_counter()
        for _ in range(n):
            own.record(own_pub, scan)
        own_s = time.perf_counter() - start
        own.close()
        if got < n:
            print(f"  note: the subscription path received {got} of {n} messages")
        return sub_s, own_s
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=20000)
    parser.add_argument("--beams", type=int, default=36)
    args = parser.parse_args()
    payload = bytes(4 + 4 * 10 + 7 * 4 + 8 + 4 * args.beams)  # LaserScan-sized CDR
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        n = args.messages
        w = bench_writer(tmp_path / "w", n, payload)
        print(f"BagWriter.write          {n / w:10.0f} msg/s  {w / n * 1e6:7.1f} us/msg")
        count, r = bench_read(tmp_path / "w")
        print(f"read_bag                 {count / r:10.0f} msg/s  {r / count * 1e6:7.1f} us/msg")
        sub_s, own_s = bench_recorder(tmp_path, n, args.beams)
        print(f"TopicRecorder raw sub    {n / sub_s:10.0f} msg/s  {sub_s / n * 1e6:7.1f} us/msg "
              "(publish + DDS + callback + write)")
        print(f"TopicRecorder.record     {n / own_s:10.0f} msg/s  {own_s / n * 1e6:7.1f} us/msg "
              "(serialize_message + write)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
