#!/usr/bin/env python3
"""What a sample costs the participant that receives it, by how many readers it holds (prints a table; not a test).

    scripts/benchmark_dds_dispatch.py [--others 0,1000,3000] [--readers 1,2] [--messages 5000] [--rate 1000] [--quick]

Why. Fast DDS (2.14, the Jazzy wheels) addresses a writer's DATA and HEARTBEAT submessages to its reader's
entity id only when all the writer's matched readers share one entity id (in practice: it has one reader);
otherwise to ``ENTITYID_UNKNOWN``, and the receiving participant then offers the submessage to *every* reader
it holds (``MessageReceiver::findAllReaders``), each checking whether it knows the writer. world_sim holds
about 3 N readers (a cmd_vel, a scan and, before this benchmark, a liveliness reader per agent), so at N = 1000
every per-agent sample with two readers cost its receive thread thousands of such checks.

Each row: a receiver process holding ``others`` readers of other topics (matched to nothing) and ``readers``
reliable readers of ``/bench/t`` (TwistStamped; the first reliable depth 100, the others best effort depth 1,
like world_sim's former recorder and liveliness readers), and a sender process publishing ``messages``
samples at ``rate`` per second to it, reliable, after discovery has settled. The figure is the receiver
process's CPU time (user + system, all its threads: Fast DDS's receive thread and the Python callbacks,
the same callbacks in every row) from the first to the last sample, per sample received. UDPv4 only
(``FASTDDS_BUILTIN_TRANSPORTS``), as the launcher's runs from N = 200 on; both processes in this run's own
``ROS_DOMAIN_ID`` (``--domain``, default one derived from the pid), ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.

``--quick`` (used by a test): others 0 and 300, readers 1 and 2, 600 samples. Run it through the built
workspace (``. scripts/env.sh`` first). The machine is shared: compare rows of one run, not runs.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import time

TOPIC = "/bench/t"
SETTLE_S = 3.0  # wall s the sender waits after its first match, so the receiver's discovery traffic is over


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def receive(others: int, readers: int, messages: int, rate: float) -> None:
    """The receiver process: prints one JSON line (received, cpu_us_per_sample, wall_s)."""
    import rclpy  # noqa: PLC0415 (the parent process needs no ROS)
    from geometry_msgs.msg import TwistStamped  # noqa: PLC0415
    from rclpy.experimental import EventsExecutor  # noqa: PLC0415
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415

    reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    best_effort = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)
    rclpy.init()
    try:
        node = rclpy.create_node("dispatch_rx")
        for k in range(others):
            node.create_subscription(TwistStamped, f"/bench/other_{k}", lambda _d: None, reliable, raw=True)
        got = [0]

        def on_sample(_data: bytes) -> None:
            got[0] += 1

        node.create_subscription(TwistStamped, TOPIC, on_sample, reliable, raw=True)
        for _ in range(readers - 1):
            node.create_subscription(TwistStamped, TOPIC, lambda _d: None, best_effort, raw=True)
        executor = EventsExecutor()
        executor.add_node(node)
        print(json.dumps({"ready": True}), flush=True)
        deadline = time.monotonic() + 120.0
        while got[0] == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        cpu0, wall0 = _cpu_s(), time.monotonic()
        first = got[0]
        end = wall0 + messages / rate + 3.0
        while got[0] < messages and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.2)
        cpu1, wall1 = _cpu_s(), time.monotonic()
        n = got[0] - first
        print(json.dumps({"received": got[0], "cpu_us": 1e6 * (cpu1 - cpu0) / n if n > 0 else None,
                          "wall_s": wall1 - wall0}), flush=True)
    finally:
        rclpy.try_shutdown()


def send(messages: int, rate: float) -> None:
    """The sender process: waits for its reader, lets discovery settle, publishes ``messages`` at ``rate``."""
    import rclpy  # noqa: PLC0415
    from geometry_msgs.msg import TwistStamped  # noqa: PLC0415
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415

    rclpy.init()
    try:
        node = rclpy.create_node("dispatch_tx")
        pub = node.create_publisher(TwistStamped, TOPIC, QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE))
        deadline = time.monotonic() + 120.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(SETTLE_S)
        msg = TwistStamped()
        t0 = time.monotonic()
        for k in range(messages):
            pub.publish(msg)
            wait = t0 + (k + 1) / rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        time.sleep(2.0)  # let the last samples and their acks go out before the participant leaves
    finally:
        rclpy.try_shutdown()


def _env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
    return env


def run_row(others: int, readers: int, messages: int, rate: float, domain: int) -> dict:
    """One receiver and one sender process; the receiver's figures (or an ``error``)."""
    env = _env(domain)
    rx = subprocess.Popen([sys.executable, __file__, "--role", "rx", "--others", str(others), "--readers",
                           str(readers), "--messages", str(messages), "--rate", str(rate)],
                          env=env, stdout=subprocess.PIPE, text=True)
    tx: subprocess.Popen | None = None
    try:
        assert rx.stdout is not None
        if json.loads(rx.stdout.readline() or "{}").get("ready"):
            tx = subprocess.Popen([sys.executable, __file__, "--role", "tx", "--messages", str(messages),
                                   "--rate", str(rate)], env=env)
        line = rx.stdout.readline()
        rx.wait(timeout=60)
        if tx is not None:
            tx.wait(timeout=60)
        result = json.loads(line) if line.strip() else {"error": f"receiver exited {rx.returncode} without figures"}
    finally:
        for proc in (tx, rx):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
    return {"others": others, "readers": readers, **result}


def _free_domain() -> int:
    """A ROS domain id in 40..99 that no other run on this machine has claimed (swarm_ros.domain_claim), claimed
    for the life of this process."""
    from swarm_ros import domain_claim  # noqa: PLC0415

    start = os.getpid() % 60
    for k in range(60):
        domain = 40 + (start + k) % 60
        if domain_claim.claim(domain):
            return domain
    raise SystemExit("benchmark_dds_dispatch: every domain id in 40..99 is claimed by another run; give --domain D")


def table(rows: list[dict], messages: int) -> str:
    lines = ["| other readers in the receiving participant | readers of the topic | samples received | "
             "receiver CPU us per sample |", "|---|---|---|---|"]
    for r in rows:
        cpu = "-" if r.get("cpu_us") is None else f"{r['cpu_us']:.0f}"
        got = r.get("error") or f"{r['received']} of {messages}"
        lines.append(f"| {r['others']} | {r['readers']} | {got} | {cpu} |")
    return "\n".join(lines)


def _ints(text: str, what: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"benchmark_dds_dispatch: --{what} {text!r} is not a comma-separated list of integers") from None
    if not values or min(values) < (1 if what == "readers" else 0):
        raise SystemExit(f"benchmark_dds_dispatch: --{what} {text!r}: give integers >= {1 if what == 'readers' else 0}")
    return values


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--others", default="0,1000,3000", help="comma-separated counts of other readers")
    ap.add_argument("--readers", default="1,2", help="comma-separated counts of readers of the measured topic")
    ap.add_argument("--messages", type=int, default=5000)
    ap.add_argument("--rate", type=float, default=1000.0, help="samples per second")
    ap.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID of the two processes")
    ap.add_argument("--quick", action="store_true", help="others 0,300; readers 1,2; 600 samples")
    ap.add_argument("--role", choices=("rx", "tx"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.messages < 1 or a.rate <= 0:
        raise SystemExit("benchmark_dds_dispatch: --messages must be >= 1 and --rate > 0")
    try:
        if a.role == "rx":
            receive(_ints(a.others, "others")[0], _ints(a.readers, "readers")[0], a.messages, a.rate)
            return 0
        if a.role == "tx":
            send(a.messages, a.rate)
            return 0
        others, readers, messages = _ints(a.others, "others"), _ints(a.readers, "readers"), a.messages
        if a.quick:
            others, readers, messages = [0, 300], [1, 2], 600
        domain = a.domain if a.domain is not None else _free_domain()
        print(f"benchmark_dds_dispatch: UDPv4 loopback, domain {domain}, {messages} samples at {a.rate:g}/s per row, "
              f"load {os.getloadavg()[0]:.1f}", flush=True)
        rows = [run_row(o, r, messages, a.rate, domain) for o in others for r in readers]
        print(table(rows, messages))
        print(f"load after: {os.getloadavg()[0]:.1f}")
        return 0 if all("error" not in r for r in rows) else 1
    except KeyboardInterrupt:
        print("benchmark_dds_dispatch: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
