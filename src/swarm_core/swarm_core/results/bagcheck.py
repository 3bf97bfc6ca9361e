"""Consistency check of a recorded rosbag2/MCAP bag directory (ROS-free): is it whole and readable?

:func:`bag_problems` returns one line per problem (an empty list: the bag is consistent):

* the MCAP file has its summary (Statistics) and reads to the end;
* per topic, the counts in ``metadata.yaml``, in the MCAP Statistics and of the Message records
  actually in the file are equal (and so are the totals);
* every message decodes with its own channel's schema (``rosbags``' rosbag2 reader, which also
  checks the bag opens the way other rosbag2-compatible tools open it);
* every message starts with a CDR encapsulation header (``00 01`` little endian / ``00 00`` big).

:func:`startup_problems` checks a mission bag for the start-up: every agent's ``cmd_vel`` and the
planner's ``/swarm/step_ack`` of step 0 are there (each node reached its first step).

Command line: ``python -m swarm_core.results.bagcheck <bag_dir> [...]`` prints the problems and
exits 1 if any bag has one.
"""

from __future__ import annotations

import re
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import yaml

_CDR_HEADERS = (b"\x00\x01", b"\x00\x00")
_CMD_TOPIC = re.compile(r"^/robot_(\d+)/cmd_vel$")


def _metadata_counts(bag_dir: Path) -> tuple[dict[str, int], int, list[str]]:
    meta_path = bag_dir / "metadata.yaml"
    if not meta_path.is_file():
        return {}, 0, [f"{bag_dir}: no metadata.yaml"]
    info = (yaml.safe_load(meta_path.read_text(encoding="utf-8")) or {}).get("rosbag2_bagfile_information") or {}
    counts = {t["topic_metadata"]["name"]: int(t["message_count"]) for t in info.get("topics_with_message_count", [])}
    files = [str(f) for f in info.get("relative_file_paths", [])]
    problems = [] if len(files) == 1 else [f"{meta_path}: expected one file in relative_file_paths, got {files}"]
    return counts, int(info.get("message_count", -1)), problems


def bag_problems(bag_dir: str | Path, decode: bool = True) -> list[str]:
    """Every inconsistency of the bag in ``bag_dir`` as one line each; ``[]`` if it is consistent.

    ``decode=False`` skips the (slower) decoding of every message with rosbags.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    bag_dir = Path(bag_dir)
    meta, meta_total, problems = _metadata_counts(bag_dir)
    mcaps = sorted(bag_dir.glob("*.mcap"))
    if len(mcaps) != 1:
        return problems + [f"{bag_dir}: expected one .mcap file, found {len(mcaps)}"]
    path = mcaps[0]
    in_file: Counter[str] = Counter()
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return problems + [f"{path}: no MCAP summary (not closed: truncated or still being written)"]
            topic_of = {cid: ch.topic for cid, ch in summary.channels.items()}
            stats = Counter({topic_of.get(cid, f"<channel {cid}>"): n
                             for cid, n in summary.statistics.channel_message_counts.items()})
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                in_file[channel.topic] += 1
                if bytes(message.data[:2]) not in _CDR_HEADERS:
                    problems.append(f"{path}: a message on {channel.topic} at log time {message.log_time} ns "
                                    f"does not start with a CDR header ({bytes(message.data[:8]).hex(' ')})")
    except (McapError, ValueError, EOFError, OSError, KeyError, IndexError) as exc:
        return problems + [f"{path}: unreadable MCAP ({type(exc).__name__}: {' '.join(str(exc).split())[:160]})"]
    for topic in sorted(set(meta) | set(stats) | set(in_file)):
        a, b, c = meta.get(topic, 0), stats.get(topic, 0), in_file.get(topic, 0)
        if not a == b == c:
            problems.append(f"{bag_dir}: {topic}: metadata.yaml counts {a}, MCAP Statistics {b}, "
                            f"messages in the file {c}")
    if meta_total != sum(in_file.values()):
        problems.append(f"{bag_dir}: metadata.yaml message_count {meta_total}, messages in the file "
                        f"{sum(in_file.values())}")
    if decode and not problems:
        problems += _decode_problems(bag_dir)
    return problems


def _decode_problems(bag_dir: Path) -> list[str]:
    """Open with rosbags' rosbag2 reader and decode every message with its connection's own schema."""
    from rosbags.highlevel import AnyReader

    problems: list[str] = []
    try:
        with AnyReader([bag_dir]) as reader:
            for conn, timestamp, raw in reader.messages():
                try:
                    reader.deserialize(raw, conn.msgtype)
                except Exception as exc:  # noqa: BLE001 - any decoding failure is a problem to report
                    problems.append(f"{bag_dir}: a message on {conn.topic} at {timestamp} ns does not decode as "
                                    f"{conn.msgtype} ({type(exc).__name__}: {' '.join(str(exc).split())[:100]})")
                    if len(problems) >= 10:
                        break
    except Exception as exc:  # noqa: BLE001 - rosbags refusing the bag is the problem
        problems.append(f"{bag_dir}: rosbags cannot open the bag ({type(exc).__name__}: "
                        f"{' '.join(str(exc).split())[:160]})")
    return problems


def startup_problems(bag_dir: str | Path) -> list[str]:
    """Mission bags: the nodes that never reached step 0 (no step-0 cmd_vel / no step-0 ack)."""
    from mcap.reader import make_reader

    bag_dir = Path(bag_dir)
    mcaps = sorted(bag_dir.glob("*.mcap"))
    if len(mcaps) != 1:
        return [f"{bag_dir}: expected one .mcap file, found {len(mcaps)}"]
    step0_cmd: set[int] = set()
    agents: set[int] = set()
    ack0 = False
    with open(mcaps[0], "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        for channel in (summary.channels.values() if summary else []):
            found = _CMD_TOPIC.match(channel.topic)
            if found:
                agents.add(int(found.group(1)))
        for _schema, channel, message in reader.iter_messages(topics=[f"/robot_{i}/cmd_vel" for i in agents]
                                                              + ["/swarm/step_ack"], log_time_order=False):
            if message.log_time != 0:
                continue
            found = _CMD_TOPIC.match(channel.topic)
            if found:
                step0_cmd.add(int(found.group(1)))
            else:
                ack0 = True
    problems = [f"{bag_dir}: robot_{i} sent no step-0 cmd_vel" for i in sorted(agents - step0_cmd)]
    if agents and not ack0:
        problems.append(f"{bag_dir}: no step-0 /swarm/step_ack (the central node never planned step 0)")
    return problems


def main(argv: list[str] | None = None) -> int:
    """``python -m swarm_core.results.bagcheck BAG_DIR...``: print problems, exit 1 if there are any."""
    args: list[Any] = list(sys.argv[1:] if argv is None else argv)
    if not args:
        print("usage: python -m swarm_core.results.bagcheck BAG_DIR [BAG_DIR ...]", file=sys.stderr)
        return 2
    bad = 0
    for arg in args:
        problems = bag_problems(arg)
        bad += bool(problems)
        print(f"{arg}: {'consistent' if not problems else 'INCONSISTENT'}")
        for line in problems:
            print(f"  {line}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
