"""Bandwidth from a recording (ROS-free): bytes per second per topic, and what one robot sends and takes.

For a real deployment (issue 10 part 4: one computer per robot on one network) the question is how
much each robot's link carries. A mission bag holds every message the swarm exchanged, with its
CDR payload as it went on the wire and its log time in *sim* seconds, so a topic's rate is
``bytes / (bag duration)`` per sim second, which is per wall second in real time at rate 1.

Counted: the CDR payload only (the bytes the bag holds). Not counted: RTPS / UDP / IP headers of
each message (add them per message from the message rate), DDS discovery and heartbeats, and the
lockstep-only topics' share in a real-time run (``/swarm/step_ack`` exists only in lockstep).

Which topics cross the network, by the README's Topics table (each robot's computer runs its agent
node; the simulator, the central node and motion capture are other computers):

* a robot **sends**: its ``/robot_<i>/scan`` (to the central node until its first circle, then to the
  master). ``/robot_<i>/cmd_vel``, ``cmd_trajectory`` and ``odom`` stay on the robot (agent and base
  on one computer). The master also sends the plans (``/swarm/region``, ``/swarm/master`` from a
  successor, ``/swarm/map_delta``) to every other robot;
* a robot **takes**: ``/swarm/poses``, ``/swarm/status`` and the plans (goals, region, master, map
  points, map delta); the master also takes every other robot's scan;
* the rest is the simulator's or a viewer's (``/clock``, ``/world/obstacles``, ``/swarm/object``,
  ``/swarm/markers``, ``/swarm/events``, ``/swarm/rejections``, ``/swarm/fault_applied``,
  ``/swarm/load``, ``/swarm/step_ack``): on a real swarm they do not reach a robot's link.

Command line: ``python -m swarm_core.results.bandwidth <bag_dir>`` prints both tables (Markdown).
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from swarm_core.errors import ConfigError
from swarm_core.results.bagio import bag_info, read_bag

__all__ = ["TopicRate", "RobotLink", "topic_rates", "robot_link", "render", "main"]

_ROBOT_TOPIC = re.compile(r"^/robot_(\d+)/(\w+)$")
#: shared topics a robot's computer subscribes to (takes over its link)
TAKEN_BY_EVERY_ROBOT = ("/swarm/poses", "/swarm/status", "/swarm/goals", "/swarm/region", "/swarm/master",
                        "/swarm/map_points", "/swarm/map_delta")
#: shared topics the master sends to every other robot
SENT_BY_THE_MASTER = ("/swarm/region", "/swarm/map_delta")
#: per-robot topics that stay on the robot's own computer
ROBOT_LOCAL = ("cmd_vel", "cmd_trajectory", "odom")


@dataclass(frozen=True)
class TopicRate:
    """One topic of a bag: ``count`` messages, ``bytes`` of CDR payload over ``duration_s`` sim s."""

    topic: str
    msgtype: str
    count: int
    bytes: int
    duration_s: float

    @property
    def hz(self) -> float:
        """Messages per sim second."""
        return self.count / self.duration_s if self.duration_s > 0 else 0.0

    @property
    def bytes_per_s(self) -> float:
        """Payload bytes per sim second."""
        return self.bytes / self.duration_s if self.duration_s > 0 else 0.0

    @property
    def mean_size(self) -> float:
        """Mean payload per message, bytes."""
        return self.bytes / self.count if self.count else 0.0


@dataclass(frozen=True)
class RobotLink:
    """Payload bytes per sim second over one robot's network link (mean over the robots of the bag)."""

    n_robots: int
    sent: float            # an ordinary robot: its scan
    taken: float           # an ordinary robot: the shared topics it subscribes to
    master_sent: float     # the master, on top of ``sent``: its plans, one copy to each of the other N - 1 robots
    #                        (DDS over UDP unicast sends a copy per reader)
    master_taken: float    # the master, on top of ``taken``: the other N - 1 robots' scans
    scan: float            # one robot's scan alone


def topic_rates(bag_dir: str | Path) -> list[TopicRate]:
    """Per topic of the bag at ``bag_dir``: messages, payload bytes, over the bag's sim duration."""
    info = bag_info(bag_dir)
    duration_s = info.duration_ns / 1e9
    counts: dict[str, int] = {}
    sizes: dict[str, int] = {}
    for msg in read_bag(bag_dir, log_time_order=False):
        counts[msg.topic] = counts.get(msg.topic, 0) + 1
        sizes[msg.topic] = sizes.get(msg.topic, 0) + len(msg.data)
    return [TopicRate(name, t.msgtype, counts.get(name, 0), sizes.get(name, 0), duration_s)
            for name, t in sorted(info.topics.items())]


def _robot_topics(rates: Iterable[TopicRate], kind: str) -> list[TopicRate]:
    return [r for r in rates if (m := _ROBOT_TOPIC.match(r.topic)) and m.group(2) == kind]


def robot_link(rates: Sequence[TopicRate]) -> RobotLink:
    """What one robot's link carries (module docstring), from :func:`topic_rates`."""
    scans = _robot_topics(rates, "scan")
    n = len({m.group(1) for r in rates if (m := _ROBOT_TOPIC.match(r.topic))})
    by_topic = {r.topic: r for r in rates}
    scan = sum(r.bytes_per_s for r in scans) / len(scans) if scans else 0.0
    taken = sum(by_topic[t].bytes_per_s for t in TAKEN_BY_EVERY_ROBOT if t in by_topic)
    plans = sum(by_topic[t].bytes_per_s for t in SENT_BY_THE_MASTER if t in by_topic)
    return RobotLink(n_robots=n, sent=scan, taken=taken, master_sent=plans * max(n - 1, 0),
                     master_taken=scan * max(n - 1, 0), scan=scan)


def _role(topic: str) -> str:
    m = _ROBOT_TOPIC.match(topic)
    if m:
        return "robot-local" if m.group(2) in ROBOT_LOCAL else "robot -> network"
    if topic in TAKEN_BY_EVERY_ROBOT:
        return "network -> every robot"
    return "sim / viewers"


def render(rates: Sequence[TopicRate]) -> str:
    """Both tables as Markdown: per topic (robot topics summed over the robots), then per robot link."""
    rows: dict[str, list[TopicRate]] = {}
    for r in rates:
        m = _ROBOT_TOPIC.match(r.topic)
        rows.setdefault(f"/robot_<i>/{m.group(2)}" if m else r.topic, []).append(r)
    duration = rates[0].duration_s if rates else 0.0
    out = [f"bag: {duration:.1f} sim s; payload (CDR) bytes only, per sim second",
           "", "| topic | type | role | messages | mean bytes | Hz | kB/s |", "|---|---|---|---|---|---|---|"]
    for name, group in sorted(rows.items(), key=lambda kv: -sum(r.bytes for r in kv[1])):
        count = sum(r.count for r in group)
        total = sum(r.bytes for r in group)
        each = f" ({len(group)} topics)" if len(group) > 1 else ""
        out.append(f"| `{name}`{each} | {group[0].msgtype} | {_role(group[0].topic)} | {count} | "
                   f"{total / count if count else 0:.0f} | {sum(r.hz for r in group):.1f} | "
                   f"{sum(r.bytes_per_s for r in group) / 1e3:.2f} |")
    link = robot_link(rates)
    present = {r.topic for r in rates}
    absent = [t for t in TAKEN_BY_EVERY_ROBOT if t not in present]
    out += ["", f"One robot's link (N = {link.n_robots}), kB/s"
            + (f" (not in this bag, so not counted: {', '.join(absent)})" if absent else "") + ":", "",
            "| robot | sends | takes |", "|---|---|---|",
            f"| an agent | {link.sent / 1e3:.2f} (its scan) | {link.taken / 1e3:.2f} (poses, status, plans) |",
            f"| the master | {(link.sent + link.master_sent) / 1e3:.2f} (its scan, its plans to N - 1) | "
            f"{(link.taken + link.master_taken) / 1e3:.2f} (+ N - 1 scans) |"]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """``python -m swarm_core.results.bandwidth BAG_DIR``: print the tables."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m swarm_core.results.bandwidth BAG_DIR", file=sys.stderr)
        return 2
    try:
        print(render(topic_rates(args[0])))
    except (ConfigError, OSError, ValueError) as exc:  # a bad path or a broken bag: one line, no traceback
        print(f"bandwidth: {args[0]}: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
