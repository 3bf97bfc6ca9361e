"""ROS-free rosbag2 / MCAP helpers: the bag writer used by the recorder, and readers for report/replay.

A bag is a rosbag2 (Jazzy) bag directory::

    <bag_dir>/metadata.yaml      rosbag2_bagfile_information, version 9, storage_identifier mcap
    <bag_dir>/<name>_0.mcap      MCAP, profile "ros2", zstd (or lz4) chunks, full summary

What the MCAP file holds, and why it matches what rosbag2's MCAP storage plugin writes:

* one Schema per message type, named ``pkg/msg/Type``, encoding ``ros2msg``, whose data is the
  ``.msg`` text of the type followed by every dependency as
  ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + text`` (depth first, dependencies of each type in
  sorted order, each type once), the format of rosbag2's ``message_definition_cache.cpp``;
* one Channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles`` (the YAML
  string rosbag2's ``serialize_rclcpp_qos_vector`` writes, version 9 policy names) and
  ``topic_type_hash`` (``RIHS01_...``);
* Messages whose data are the exact CDR bytes seen on the wire; log_time and publish_time are the
  sim time in nanoseconds;
* a Metadata record named ``rosbag2`` with ``serialized_metadata`` (the bag metadata as YAML) and
  ``ROS_DISTRO``;
* Statistics, chunk indexes, message indexes and summary offsets (written by the mcap library).

Crash safety: ``metadata.yaml`` is written when the bag is opened (zero counts), rewritten at every
periodic flush (a background thread writes the open chunk out and updates the counts every
``flush_interval_s`` of wall time while messages arrive) and at :meth:`BagWriter.close`. Close is
idempotent and also runs at interpreter exit; nodes wire SIGINT/SIGTERM to it. A process killed
hard (SIGKILL, power loss) leaves a file without summary, holding everything up to the last
flush: :func:`read_bag` then raises :class:`BagError` naming :func:`recover_bag`
(``python -m swarm_core.results.bagio recover <bag>``), which keeps every complete chunk.

Interrupted writes: an exception raised inside the MCAP writer (``KeyboardInterrupt`` from a
signal handler, ``MemoryError``...) can leave a half-written record in the open chunk, which would
make the finished file unreadable. The writer notices (the call did not return), keeps every
message not yet in a chunk on disk in memory (at most one chunk, ``chunk_size`` bytes) and, at
:meth:`BagWriter.close`, rebuilds the bag from the complete records on disk plus those messages:
nothing accepted by :meth:`BagWriter.write` is lost and the result is consistent. (The swarm's
nodes never raise from a signal in the first place: ``swarm_ros.node_common.init_ros``.)
"""

from __future__ import annotations

import argparse
import atexit
import copy
import os
import re
import struct
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Iterable, Iterator, Mapping, NamedTuple, Sequence, cast

import yaml

from swarm_core.errors import ConfigError

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9
STORAGE_ID = "mcap"
DELIMITER = "=" * 80 + "\n"
INFINITE_DURATION_NS = 9223372036854775807
LIBRARY = "swarm_core.results.bagio 0.1.0"

#: Primitive (builtin) field types of the ROS 2 .msg language.
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$")


class BagError(ConfigError):
    """A bag that is missing, empty, truncated, or not a rosbag2/MCAP bag.

    ``str(err)`` is one line: ``"<path>: <reason>. Fix: <fix>"``.
    """


# --------------------------------------------------------------------------------------------
# Message definitions
# --------------------------------------------------------------------------------------------

def normalize_type(msgtype: str) -> tuple[str, str, str]:
    """Split ``pkg/msg/Type`` or ``pkg/Type`` into ``(pkg, "msg", Type)``; ConfigError if malformed."""
    match = _TYPE_RE.match(msgtype.strip())
    if not match:
        raise ConfigError("msgtype", f"'{msgtype}' is not a ROS message type name",
                          "write it as 'package/msg/Type', e.g. 'std_msgs/msg/Header'")
    return match.group(1), match.group(2) or "msg", match.group(3)


def _strip_comment(line: str) -> str:
    """Remove a ``#`` comment that is not inside a quoted string default."""
    quote = ""
    for index, char in enumerate(line):
        if quote:
            if char == quote:
                quote = ""
        elif char in "\"'":
            quote = char
        elif char == "#":
            return line[:index]
    return line


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text, as ``pkg/Type``, sorted like rosbag2 (byte order).

    Handles comments, constants, arrays (``T[]``, ``T[3]``, ``T[<=3]``), bounded strings
    (``string<=10``), same-package short names and the legacy ``Header`` (-> ``std_msgs/Header``).
    """
    deps: set[str] = set()
    for raw in text.splitlines():
        line = _strip_comment(raw).strip()
        if not line:
            continue
        field_type = line.split()[0]
        base = field_type.split("[", 1)[0].split("<=", 1)[0]
        if not base or base in PRIMITIVE_TYPES:
            continue
        if "/" in base:
            pkg, _, name = normalize_type(base)
            deps.add(f"{pkg}/{name}")
        elif base == "Header":
            deps.add("std_msgs/Header")
        else:
            deps.add(f"{package}/{base}")
    return sorted(deps)


def ament_prefixes(prefixes: Sequence[str | os.PathLike[str]] | None = None) -> list[Path]:
    """The install prefixes to search: ``prefixes``, else every entry of ``AMENT_PREFIX_PATH``."""
    if prefixes is None:
        prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [Path(p) for p in prefixes]


class MessageDefinitionResolver:
    """Reads ``.msg`` texts from the ament index and builds rosbag2's concatenated definitions.

    ``prefixes`` defaults to ``AMENT_PREFIX_PATH``; extra ``search_dirs`` are share-like
    directories laid out as ``<dir>/<pkg>/msg/<Type>.msg`` (used for source trees in tests).
    """

    def __init__(self, prefixes: Sequence[str | os.PathLike[str]] | None = None,
                 search_dirs: Sequence[str | os.PathLike[str]] = ()) -> None:
        self._share_dirs = [p / "share" for p in ament_prefixes(prefixes)]
        self._share_dirs += [Path(d) for d in search_dirs]
        self._texts: dict[str, str] = {}

    def msg_path(self, msgtype: str) -> Path:
        """Path of the ``.msg`` file of ``msgtype``; ConfigError naming the fix if not found."""
        pkg, kind, name = normalize_type(msgtype)
        for share in self._share_dirs:
            candidate = share / pkg / kind / f"{name}.msg"
            if candidate.is_file():
                return candidate
        searched = ", ".join(str(s) for s in self._share_dirs) or "(AMENT_PREFIX_PATH is empty)"
        raise ConfigError("msgtype", f"no definition of '{msgtype}' ({pkg}/{kind}/{name}.msg) "
                          f"under {searched}",
                          "build and source the workspace (scripts/env.sh or install/setup.bash) "
                          f"so that package '{pkg}' is on AMENT_PREFIX_PATH")

    def msg_text(self, msgtype: str) -> str:
        """The ``.msg`` text of one type, verbatim."""
        pkg, _, name = normalize_type(msgtype)
        key = f"{pkg}/{name}"
        if key not in self._texts:
            self._texts[key] = self.msg_path(msgtype).read_text(encoding="utf-8")
        return self._texts[key]

    def full_text(self, msgtype: str) -> str:
        """The ros2msg schema text rosbag2 stores: the type's text, then every dependency once."""
        seen: set[str] = set()

        def append(type_name: str, depth: int) -> str:
            if depth <= 0:
                raise ConfigError("msgtype", f"dependencies of '{msgtype}' nest deeper than 50",
                                  "check the .msg files for a dependency cycle")
            pkg, _, _ = normalize_type(type_name)
            text = self.msg_text(type_name)
            for dep in msg_dependencies(text, pkg):
                if dep not in seen:
                    seen.add(dep)
                    text += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
            return text

        return append(msgtype, 50)

    def type_hash(self, msgtype: str) -> str:
        """The ``RIHS01_...`` type hash from the installed ``<Type>.json``, or "" if absent."""
        pkg, kind, name = normalize_type(msgtype)
        full = f"{pkg}/{kind}/{name}"
        for share in self._share_dirs:
            candidate = share / pkg / kind / f"{name}.json"
            if candidate.is_file():
                try:
                    import json
                    for entry in json.loads(candidate.read_text(encoding="utf-8"))["type_hashes"]:
                        if entry.get("type_name") == full:
                            return str(entry["hash_string"])
                except (OSError, ValueError, KeyError, TypeError):
                    return ""
        return ""


# --------------------------------------------------------------------------------------------
# QoS profiles as rosbag2 serialises them
# --------------------------------------------------------------------------------------------

def qos_dict(*, history: str = "keep_last", depth: int = 10, reliability: str = "reliable",
             durability: str = "volatile", deadline_ns: int = INFINITE_DURATION_NS,
             lifespan_ns: int = INFINITE_DURATION_NS, liveliness: str = "automatic",
             liveliness_lease_duration_ns: int = INFINITE_DURATION_NS,
             avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    """One offered QoS profile in rosbag2's version-9 form (policy names, durations as sec/nsec).

    Policy names are rmw's: history keep_last|keep_all|system_default, reliability
    reliable|best_effort|system_default|best_available, durability volatile|transient_local|
    system_default|best_available, liveliness automatic|manual_by_topic|system_default.
    """
    def duration(ns: int) -> dict[str, int]:
        return {"sec": int(ns) // 1_000_000_000, "nsec": int(ns) % 1_000_000_000}

    return {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": duration(deadline_ns),
        "lifespan": duration(lifespan_ns),
        "liveliness": liveliness,
        "liveliness_lease_duration": duration(liveliness_lease_duration_ns),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def serialize_qos_profiles(profiles: Iterable[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` string as rosbag2 writes it (yaml-cpp block style, no final newline)."""
    lines: list[str] = []
    for profile in profiles:
        first = True
        for key in ("history", "depth", "reliability", "durability", "deadline", "lifespan",
                    "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"):
            value = profile[key]
            lead = "- " if first else "  "
            first = False
            if isinstance(value, Mapping):
                lines.append(f"{lead}{key}:")
                lines.append(f"    sec: {int(value['sec'])}")
                lines.append(f"    nsec: {int(value['nsec'])}")
            elif isinstance(value, bool):
                lines.append(f"{lead}{key}: {'true' if value else 'false'}")
            else:
                lines.append(f"{lead}{key}: {value}")
    return "\n".join(lines) if lines else "[]"


def parse_qos_profiles(text: str) -> list[dict[str, Any]]:
    """Parse an ``offered_qos_profiles`` string back into dicts; ConfigError if malformed."""
    try:
        data = yaml.safe_load(text) if text else []
    except yaml.YAMLError as exc:
        raise ConfigError("offered_qos_profiles", f"not valid YAML ({exc})",
                          "re-record the bag with swarm_core.results.bagio") from None
    if data is None:
        return []
    if not isinstance(data, list) or not all(isinstance(p, dict) for p in data):
        raise ConfigError("offered_qos_profiles", "is not a list of QoS profiles",
                          "re-record the bag with swarm_core.results.bagio")
    return data


# --------------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------------

class _IndentDumper(yaml.SafeDumper):
    """Indents block sequences under their key, the way yaml-cpp (rosbag2) does."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> Any:
        return super().increase_indent(flow, False)


#: The placeholders of :meth:`BagWriter._metadata_text`'s template carry this per-process random token,
#: so no text a topic name or custom data holds can pass for one.
_HOLE_TOKEN = os.urandom(8).hex()
#: A placeholder as the dumper quotes it.
_HOLE = re.compile(r"'@@" + _HOLE_TOKEN + r":(\d+)@@'")


def _hole(slot: int | str) -> str:
    """Placeholder ``slot`` of :meth:`BagWriter._metadata_text`'s templates (as a value to dump)."""
    return f"@@{_HOLE_TOKEN}:{slot}@@"


def _dump_yaml(data: Any) -> str:
    return yaml.dump(data, Dumper=_IndentDumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True, width=4096)


class _PositionedFile:
    """The bag's file as the mcap writer's stream: writes go through ``fh`` (a buffered binary file opened at
    offset 0, written only through here) and the position is counted here, so :meth:`tell` makes no ``lseek``
    system call. :meth:`BagWriter.write` asks it twice per message whether a chunk went out: as ``lseek64`` that
    was 8.5 % of world_sim's busy main thread at N = 10 in agent groups (py-spy --native, 2026-12-21)."""

    def __init__(self, fh: Any) -> None:
        self._fh = fh
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        written = int(self._fh.write(data))
        self._pos += written
        return written

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        self._fh.flush()

    def fileno(self) -> int:
        return int(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


@dataclass
class _Topic:
    name: str
    msgtype: str
    channel_id: int
    qos_profiles: list[dict[str, Any]]
    type_hash: str
    count: int = 0
    definition: str | None = None


@dataclass
class BagWriter:
    """Writes one rosbag2-compatible MCAP bag directory (see the module docstring).

    Usage::

        with BagWriter("runs/x/bag") as bag:
            bag.add_topic("/clock", "rosgraph_msgs/msg/Clock", [qos_dict(depth=10)])
            bag.write("/clock", cdr_bytes, log_time_ns=t_ns)

    ``bag_dir`` must not exist or be empty (``overwrite=True`` replaces an existing bag).
    Thread-safe: ``write`` may be called from several executor threads.
    """

    bag_dir: str | os.PathLike[str]
    name: str = "bag"
    compression: str = "zstd"
    chunk_size: int = 1024 * 1024
    flush_interval_s: float = 2.0
    ros_distro: str = ROS_DISTRO
    custom_data: Mapping[str, str] = field(default_factory=dict)
    resolver: MessageDefinitionResolver | None = None
    overwrite: bool = False

    def __post_init__(self) -> None:
        from mcap.writer import CompressionType, Writer

        self.bag_dir = Path(self.bag_dir)
        if self.compression not in ("zstd", "lz4", "none"):
            raise ConfigError("compression", f"'{self.compression}' is not supported",
                              "use 'zstd', 'lz4' or 'none'")
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", self.name):
            raise ConfigError("name", f"'{self.name}' is not a plain file name",
                              "use letters, digits, '_', '-' or '.'")
        existing = [c for c in self.bag_dir.iterdir() if c.suffix == ".mcap"
                    or c.name == "metadata.yaml"] if self.bag_dir.is_dir() else []
        if existing:
            if not self.overwrite:
                raise BagError(str(self.bag_dir), "already holds a bag "
                               f"({', '.join(sorted(c.name for c in existing))})",
                               "choose a new output directory (or pass overwrite=True)")
            for child in existing:
                child.unlink()
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self._resolver = self.resolver or MessageDefinitionResolver()
        self.resolver = self._resolver
        self.file_name = f"{self.name}_0.mcap"
        self.mcap_path = self.bag_dir / self.file_name
        self.metadata_path = self.bag_dir / "metadata.yaml"
        self._lock = threading.RLock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._count = 0
        self._closed = False
        #: a writer call was cut short (see the module docstring, "Interrupted writes")
        self._torn = False
        #: (topic, data, log_time, publish_time, sequence) of every message not yet in a chunk on disk
        self._pending: list[tuple[str, bytes, int, int, int]] = []
        #: metadata.yaml topic block per kind of topic (:meth:`_topic_block`), name and count as placeholders
        self._meta_kinds: dict[str, str] = {}
        self._stream = _PositionedFile(open(self.mcap_path, "wb"))  # noqa: SIM115 - closed in close()
        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[self.compression]
        # the mcap writer calls only write() and tell() on its stream (a file-like object, not an IO subclass)
        self._writer = Writer(cast(IO[Any], self._stream), chunk_size=self.chunk_size, compression=kind)
        self._writer.start(profile="ros2", library=LIBRARY)
        self._stream.flush()
        self._write_metadata_yaml()
        self._dirty = False
        self._stop = threading.Event()
        self._flusher: threading.Thread | None = None
        if self.flush_interval_s > 0:
            self._flusher = threading.Thread(target=self._flush_loop, name="bag-flush", daemon=True)
            self._flusher.start()
        atexit.register(self.close)

    # -- topics and messages ------------------------------------------------------------------

    def add_topic(self, topic: str, msgtype: str,
                  qos_profiles: Sequence[Mapping[str, Any]] | None = None,
                  type_hash: str | None = None, definition: str | None = None) -> None:
        """Register a topic (once; a repeat with the same type is ignored).

        ``msgtype`` is ``pkg/msg/Type``; ``qos_profiles`` are the publishers' offered profiles
        (:func:`qos_dict`); ``type_hash`` defaults to the installed type description;
        ``definition`` (the full ros2msg text) defaults to the resolver's.
        """
        pkg, kind, name = normalize_type(msgtype)
        msgtype = f"{pkg}/{kind}/{name}"
        with self._lock:
            self._check_open()
            known = self._topics.get(topic)
            if known is not None:
                if known.msgtype != msgtype:
                    raise ConfigError(topic, f"already recorded as {known.msgtype}, not {msgtype}",
                                      "record each topic with one message type")
                return
            text = None
            if msgtype not in self._schemas:
                text = definition if definition is not None else self._resolver.full_text(msgtype)
            profiles = copy.deepcopy([dict(p) for p in (qos_profiles or [])])  # nothing shared: no YAML aliases
            if type_hash is None:
                type_hash = self._resolver.type_hash(msgtype)
            try:
                if text is not None:
                    self._schemas[msgtype] = self._writer.register_schema(
                        name=msgtype, encoding="ros2msg", data=text.encode("utf-8"))
                channel_id = self._writer.register_channel(
                    topic=topic, message_encoding="cdr", schema_id=self._schemas[msgtype],
                    metadata={"offered_qos_profiles": serialize_qos_profiles(profiles),
                              "topic_type_hash": type_hash})
            except BaseException:
                self._torn = True
                raise
            self._topics[topic] = _Topic(topic, msgtype, channel_id, profiles, type_hash,
                                         definition=definition)

    def has_topic(self, topic: str) -> bool:
        """True once ``topic`` is registered."""
        return topic in self._topics

    def write(self, topic: str, data: bytes | bytearray, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one CDR-serialised message of a registered topic at ``log_time_ns`` (sim time)."""
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise ConfigError("log_time_ns", f"{log_time_ns} is negative",
                              "pass the sim time in nanoseconds (>= 0)")
        with self._lock:
            self._check_open()
            entry = self._topics.get(topic)
            if entry is None:
                raise ConfigError(topic, "is not registered in this bag",
                                  "call add_topic(topic, msgtype, qos) before write()")
            data = bytes(data)
            publish_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
            self._pending.append((topic, data, log_time_ns, publish_ns, int(sequence)))
            try:  # from here on the message is kept: in the file, or in _pending for the rebuild at close
                entry.count += 1
                self._count += 1
                self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
                self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
                self._dirty = True
                if not self._torn:  # once torn, messages only go to _pending
                    at = self._stream.tell()
                    self._writer.add_message(channel_id=entry.channel_id, log_time=log_time_ns, data=data,
                                             publish_time=publish_ns, sequence=sequence)
                    if self._stream.tell() != at:  # a full chunk went to the stream, this message in it
                        self._pending.clear()
            except BaseException:  # cut short anywhere above: the file may hold half a record
                self._torn = True
                raise

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._count

    def topic_count(self, topic: str) -> int:
        """Messages written so far on ``topic`` (0 if unknown)."""
        entry = self._topics.get(topic)
        return entry.count if entry else 0

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._closed

    def flush(self) -> None:
        """Write the open chunk out and update metadata.yaml (a later hard kill keeps all so far)."""
        with self._lock:
            if not self._closed:
                self._flush_locked()

    def close(self) -> None:
        """Finalise the bag: last chunk, rosbag2 metadata record, summary, metadata.yaml. Idempotent.

        After an interrupted writer call the bag is rebuilt instead (module docstring).
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._stop.set()
            if self._torn:
                self._rebuild_torn()
                return
            try:
                self._writer.add_metadata("rosbag2", {
                    "serialized_metadata": _dump_yaml(self._metadata_dict()),
                    "ROS_DISTRO": self.ros_distro,
                })
                self._writer.finish()
                self._stream.flush()
                os.fsync(self._stream.fileno())
            except BaseException:
                self._torn = True
                self._rebuild_torn()
                raise
            finally:
                if not self._torn:
                    self._stream.close()
                    self._write_metadata_yaml()
                atexit.unregister(self.close)

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ----------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(str(self.bag_dir), "is closed", "open a new BagWriter to record more")

    def _flush_locked(self) -> None:
        if self._torn:
            return
        try:
            self._writer.flush()
        except BaseException:
            self._torn = True
            raise
        self._pending.clear()
        self._write_metadata_yaml()
        self._dirty = False

    def _rebuild_torn(self) -> None:
        """Rewrite the bag after an interrupted writer call: complete records on disk + pending messages."""
        try:
            self._stream.flush()
        finally:
            self._stream.close()
        torn = self.mcap_path.with_name(self.mcap_path.name + ".torn")
        os.replace(self.mcap_path, torn)
        _, channels, on_disk = _read_complete_records(torn)
        seen = {(channels[m.channel_id].topic, m.log_time, m.sequence, bytes(m.data))
                for m in on_disk if m.channel_id in channels}
        rows = [(channels[m.channel_id].topic, bytes(m.data), m.log_time, m.publish_time, m.sequence)
                for m in on_disk if m.channel_id in channels]
        rows += [row for row in self._pending if (row[0], row[2], row[4], row[1]) not in seen]
        rows.sort(key=lambda row: row[2])
        fresh = BagWriter(self.bag_dir, name=self.name, compression=self.compression, chunk_size=self.chunk_size,
                          flush_interval_s=-1, ros_distro=self.ros_distro, custom_data=self.custom_data,
                          resolver=self.resolver, overwrite=True)
        for t in self._topics.values():
            fresh.add_topic(t.name, t.msgtype, t.qos_profiles, type_hash=t.type_hash, definition=t.definition)
        for topic, data, log_ns, pub_ns, seq in rows:
            fresh.write(topic, data, log_ns, pub_ns, seq)
        fresh.close()
        torn.unlink()
        self._count, self._pending = fresh.message_count, []
        for t in self._topics.values():
            t.count = fresh.topic_count(t.name)
        print(f"bagio: a write to {self.mcap_path} was interrupted; the bag was rebuilt with all "
              f"{self._count} messages", file=sys.stderr)

    def _flush_loop(self) -> None:
        """Background flush every ``flush_interval_s`` while new messages arrive (bounded loss on a hard kill)."""
        while not self._stop.wait(self.flush_interval_s):
            with self._lock:
                if self._closed:
                    return
                if self._dirty:
                    self._flush_locked()

    def _metadata_dict(self) -> dict[str, Any]:
        start = self._start_ns or 0
        duration = (self._end_ns - start) if self._end_ns is not None else 0
        topics = [{
            "topic_metadata": {
                "name": t.name,
                "type": t.msgtype,
                "serialization_format": "cdr",
                "offered_qos_profiles": t.qos_profiles,
                "type_description_hash": t.type_hash,
            },
            "message_count": t.count,
        } for t in self._topics.values()]
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self._count,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{
                "path": self.file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": self._count,
            }],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": self.ros_distro,
        }

    def _metadata_text(self) -> str:
        """metadata.yaml's text, equal to ``_dump_yaml({"rosbag2_bagfile_information": self._metadata_dict()})``.

        The dump (pure-Python PyYAML: libyaml cannot indent block sequences the yaml-cpp way) is built from
        templates with placeholders where the counts and times go, which each flush fills in: one for the
        document around the topic list (rendered again only when custom data change) and one block per
        topic (rendered once, when the topic is added; topics are never removed). A full dump of the 4
        topics per robot took about 7 % of world_sim's wall time at N = 10 and seconds at N = 100 (every
        2 s flush, and whenever a topic was added; py-spy, README "A lockstep that scales"), holding the
        GIL the stepping thread needs."""
        d = self._metadata_dict()
        items = d["topics_with_message_count"]
        if not items:
            return _dump_yaml({"rosbag2_bagfile_information": d})
        key = (repr(dict(self.custom_data)), self.ros_distro, self.file_name)
        if getattr(self, "_meta_key", None) != key:
            outer = dict(d)
            outer.update(duration={"nanoseconds": _hole(0)}, starting_time={"nanoseconds_since_epoch": _hole(1)},
                         message_count=_hole(2), topics_with_message_count=[_hole("topics")])
            outer["files"] = [dict(d["files"][0], starting_time={"nanoseconds_since_epoch": _hole(3)},
                                   duration={"nanoseconds": _hole(4)}, message_count=_hole(5))]
            self._meta_outer = _dump_yaml({"rosbag2_bagfile_information": outer})
            self._meta_key = key
            self._meta_blocks: list[str] = []
        blocks = self._meta_blocks
        for i in range(len(blocks), len(items)):  # a new topic: its block
            blocks.append(self._topic_block(d, items[i]["topic_metadata"], 6 + i))
        files = d["files"][0]
        values = [d["duration"]["nanoseconds"], d["starting_time"]["nanoseconds_since_epoch"], d["message_count"],
                  files["starting_time"]["nanoseconds_since_epoch"], files["duration"]["nanoseconds"],
                  files["message_count"], *(t["message_count"] for t in items)]
        slot = next(line for line in self._meta_outer.splitlines(True) if _hole("topics") in line)
        text = self._meta_outer.replace(slot, "".join(blocks), 1)
        return _HOLE.sub(lambda m: str(int(values[int(m.group(1))])), text)

    def _topic_block(self, d: dict[str, Any], meta: dict[str, Any], slot: int) -> str:
        """One topic's block of metadata.yaml, its count as placeholder ``slot``. Cut out of a one-topic dump
        of the document, made once per kind of topic (type, QoS, hash; the name and count as placeholders)
        and filled in: at N = 1000 a dump per topic (about 4,000 of them) kept world_sim closing its bag for
        minutes under load."""
        def cut(one: dict[str, Any]) -> str:
            text = _dump_yaml({"rosbag2_bagfile_information": dict(d, topics_with_message_count=[one])})
            head = text.index("\n  topics_with_message_count:\n") + len("\n  topics_with_message_count:\n")
            return text[head:text.index("\n  compression_format:", head) + 1]

        name = _dump_yaml([meta["name"]])  # the name as the dumper writes a scalar: "- <scalar>\n"
        if "\n" in name[:-1] or len(name) > 1000:  # may fold at another column in place: dump this one whole
            return cut({"topic_metadata": meta, "message_count": _hole(slot)})
        key = repr({k: v for k, v in meta.items() if k != "name"})
        block = self._meta_kinds.get(key)
        if block is None:
            block = self._meta_kinds[key] = cut({"topic_metadata": dict(meta, name=_hole("name")), "message_count": _hole("count")})
        return block.replace(f"'{_hole('name')}'", name[2:-1], 1).replace(f"'{_hole('count')}'", f"'{_hole(slot)}'", 1)

    def _write_metadata_yaml(self) -> None:
        text = self._metadata_text()
        tmp = self.metadata_path.with_name(".metadata.yaml.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, self.metadata_path)


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------

class BagMessage(NamedTuple):
    """One recorded message: topic, ``pkg/msg/Type``, log time (sim ns) and the CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: its type, count, offered QoS profiles, type hash and schema text."""

    name: str
    msgtype: str
    message_count: int
    qos_profiles: list[dict[str, Any]]
    type_hash: str
    definition: str


@dataclass(frozen=True)
class BagInfo:
    """Summary of a bag read from the MCAP summary (Statistics) and metadata records."""

    path: Path
    mcap_path: Path
    message_count: int
    start_ns: int
    end_ns: int
    topics: dict[str, TopicInfo]
    profile: str
    library: str
    rosbag2_metadata: dict[str, Any] | None

    @property
    def duration_ns(self) -> int:
        """End minus start log time, ns (0 for an empty bag)."""
        return self.end_ns - self.start_ns if self.message_count else 0


_MAGIC = b"\x89MCAP0\r\n"
_READ_FIX = "pass a bag directory written by the launcher (runs/<stamp>/bag) or its .mcap file"


def find_mcap(path: str | os.PathLike[str]) -> Path:
    """The .mcap file of a bag directory (via metadata.yaml) or the file itself; BagError otherwise."""
    path = Path(path)
    if not path.exists():
        raise BagError(str(path), "no such file or directory", _READ_FIX)
    if path.is_file():
        return path
    meta = path / "metadata.yaml"
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
            names = [Path(p).name for p in info["relative_file_paths"]]
        except (yaml.YAMLError, KeyError, TypeError, OSError) as exc:
            raise BagError(str(meta), f"is not a rosbag2 metadata file ({exc})",
                           "run 'python -m swarm_core.results.bagio recover <bag_dir>' to rebuild it") from None
        files = [path / n for n in names if (path / n).is_file()]
        if not files:
            raise BagError(str(path), f"metadata.yaml names {names} but no such file exists",
                           "copy the whole bag directory, .mcap file included")
        return files[0]
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(str(path), "contains no metadata.yaml and no .mcap file", _READ_FIX)
    return files[0]


def _check_complete(mcap_path: Path) -> None:
    size = mcap_path.stat().st_size
    if size == 0:
        raise BagError(str(mcap_path), "is empty (0 bytes): the recorder never wrote to it",
                       "record the run again; the recorder was stopped before it started")
    with open(mcap_path, "rb") as stream:
        head = stream.read(len(_MAGIC))
        if head != _MAGIC[:len(head)] or len(head) < len(_MAGIC):
            raise BagError(str(mcap_path), "is not an MCAP file (bad magic bytes)", _READ_FIX)
        stream.seek(max(0, size - len(_MAGIC)))
        tail = stream.read()
    if tail != _MAGIC or size < 2 * len(_MAGIC) + 1 + 8 + 20:
        raise BagError(str(mcap_path), "is truncated: it has no MCAP footer (the recording process "
                       "was killed before it could close the bag)",
                       f"run 'python -m swarm_core.results.bagio recover {mcap_path.parent}' to keep every "
                       "complete chunk")


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """Read the summary of a complete bag; BagError for missing, empty, truncated or foreign files."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    mcap_path = find_mcap(path)
    _check_complete(mcap_path)
    try:
        with open(mcap_path, "rb") as stream:
            reader = make_reader(stream)
            header = reader.get_header()
            summary = reader.get_summary()
            if summary is None:
                raise BagError(str(mcap_path), "has no summary section",
                               f"run 'python -m swarm_core.results.bagio recover {mcap_path.parent}'")
            rosbag2_meta = None
            for record in reader.iter_metadata():
                if record.name == "rosbag2" and "serialized_metadata" in record.metadata:
                    rosbag2_meta = yaml.safe_load(record.metadata["serialized_metadata"])
    except McapError as exc:
        raise BagError(str(mcap_path), f"cannot be read as MCAP ({exc})",
                       f"run 'python -m swarm_core.results.bagio recover {mcap_path.parent}'") from None
    stats = summary.statistics
    topics: dict[str, TopicInfo] = {}
    for channel_id, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        qos_text = channel.metadata.get("offered_qos_profiles", "")
        topics[channel.topic] = TopicInfo(
            name=channel.topic,
            msgtype=schema.name if schema else "",
            message_count=stats.channel_message_counts.get(channel_id, 0) if stats else 0,
            qos_profiles=parse_qos_profiles(qos_text),
            type_hash=channel.metadata.get("topic_type_hash", ""),
            definition=schema.data.decode("utf-8") if schema else "",
        )
    count = stats.message_count if stats else 0
    return BagInfo(
        path=Path(path), mcap_path=mcap_path, message_count=count,
        start_ns=stats.message_start_time if stats and count else 0,
        end_ns=stats.message_end_time if stats and count else 0,
        topics=topics, profile=header.profile, library=header.library,
        rosbag2_metadata=rosbag2_meta,
    )


def read_bag(path: str | os.PathLike[str], topics: Iterable[str] | None = None,
             log_time_order: bool = True) -> Iterator[BagMessage]:
    """Iterate over the messages of a complete bag (directory or .mcap) as :class:`BagMessage`.

    ``topics`` restricts to those topics. Raises :class:`BagError` before yielding anything when
    the bag is missing, empty, truncated or not MCAP.
    """
    mcap_path = find_mcap(path)
    _check_complete(mcap_path)
    wanted = list(topics) if topics is not None else None
    return _iter_messages(mcap_path, wanted, log_time_order)


def _iter_messages(mcap_path: Path, topics: list[str] | None,
                   log_time_order: bool) -> Iterator[BagMessage]:
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(mcap_path, "rb") as stream:
            reader = make_reader(stream)
            for schema, channel, message in reader.iter_messages(
                    topics=topics, log_time_order=log_time_order):
                yield BagMessage(channel.topic, schema.name if schema else "",
                                 message.log_time, bytes(message.data))
    except McapError as exc:
        raise BagError(str(mcap_path), f"is damaged ({exc})",
                       f"run 'python -m swarm_core.results.bagio recover {mcap_path.parent}'") from None


def _read_complete_records(src: Path) -> tuple[dict[int, Any], dict[int, Any], list[Any]]:
    """Schemas, channels (by id) and messages of an .mcap, read in order up to the first incomplete record."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    with open(src, "rb") as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
        except (McapError, ValueError, EOFError, OSError, IndexError, struct.error):
            pass
    return schemas, channels, messages


def recover_bag(path: str | os.PathLike[str], out_dir: str | os.PathLike[str] | None = None) -> BagInfo:
    """Rewrite a truncated bag (hard kill) into a complete one with every complete record kept.

    Reads the damaged .mcap sequentially until the first incomplete record, then writes a new bag
    (same topics, schemas, QoS metadata, messages) into ``out_dir`` (default: in place, the damaged
    file is kept as ``<file>.damaged``). Returns the new bag's :class:`BagInfo`.
    """
    src = find_mcap(path)
    if src.stat().st_size == 0:
        raise BagError(str(src), "is empty (0 bytes): nothing to recover", "record the run again")
    schemas, channels, messages = _read_complete_records(src)
    if not channels and not schemas:
        raise BagError(str(src), "holds no readable MCAP records", "record the run again")

    in_place = out_dir is None
    bag_dir = src.parent if out_dir is None else Path(out_dir)
    name = src.stem[:-2] if src.stem.endswith("_0") else src.stem
    if in_place:
        damaged = src.with_name(src.name + ".damaged")
        os.replace(src, damaged)
        meta = bag_dir / "metadata.yaml"
        if meta.exists():
            os.replace(meta, bag_dir / "metadata.yaml.damaged")
    writer = BagWriter(bag_dir, name=name, flush_interval_s=-1, overwrite=not in_place)
    for channel in channels.values():
        schema = schemas.get(channel.schema_id)
        if schema is None:
            continue
        writer.add_topic(channel.topic, schema.name,
                         parse_qos_profiles(channel.metadata.get("offered_qos_profiles", "")),
                         type_hash=channel.metadata.get("topic_type_hash", ""),
                         definition=schema.data.decode("utf-8"))
    for message in sorted(messages, key=lambda m: m.log_time):
        channel = channels.get(message.channel_id)
        if channel is not None and writer.has_topic(channel.topic):
            writer.write(channel.topic, message.data, message.log_time,
                         message.publish_time, message.sequence)
    writer.close()
    return bag_info(bag_dir)


# --------------------------------------------------------------------------------------------
# Command line: python -m swarm_core.results.bagio info|recover <bag>
# --------------------------------------------------------------------------------------------

def _print_info(info: BagInfo) -> None:
    print(f"bag:       {info.path}")
    print(f"file:      {info.mcap_path} (profile {info.profile!r}, {info.library})")
    print(f"messages:  {info.message_count}")
    print(f"sim time:  {info.start_ns / 1e9:.3f} s .. {info.end_ns / 1e9:.3f} s")
    width = max((len(t) for t in info.topics), default=5)
    for topic in sorted(info.topics.values(), key=lambda t: t.name):
        qos = topic.qos_profiles[0] if topic.qos_profiles else {}
        print(f"  {topic.name:<{width}}  {topic.msgtype:<34} {topic.message_count:>8}  "
              f"{qos.get('reliability', '?')}/{qos.get('durability', '?')}")


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m swarm_core.results.bagio",
                                     description="Inspect or repair a swarm rosbag2/MCAP bag.")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("info", help="print topics, types, counts and QoS").add_argument("bag")
    rec = sub.add_parser("recover", help="rebuild a truncated bag from its complete records")
    rec.add_argument("bag")
    rec.add_argument("--out", default=None, help="write the repaired bag here instead of in place")
    args = parser.parse_args(argv)
    try:
        if args.command == "info":
            _print_info(bag_info(args.bag))
        else:
            _print_info(recover_bag(args.bag, args.out))
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # e.g. piped into `head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())
