"""swarm_core.results.bagio without ROS: writer layout, schema texts, QoS metadata, reader, errors, recovery."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import get_types_from_msg

from swarm_core.results.bagio import (DELIMITER, BagError, BagWriter, MessageDefinitionResolver,
                              bag_info, msg_dependencies, parse_qos_profiles, qos_dict,
                              read_bag, recover_bag, serialize_qos_profiles)
from swarm_core.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]


def _prefixes() -> list[str]:
    """AMENT_PREFIX_PATH plus the venv and the workspace install, so the test runs bare too."""
    found = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    found.append(sys.prefix)
    found += [str(p) for p in (REPO / "install").glob("*") if (p / "share").is_dir()]
    return found


@pytest.fixture(scope="module")
def resolver() -> MessageDefinitionResolver:
    return MessageDefinitionResolver(_prefixes())


def _cdr_typestore():
    """An independent encoder/decoder (rosbags) with the standard Jazzy types."""
    return get_typestore(Stores.ROS2_JAZZY)


def _string_cdr(store, text: str) -> bytes:
    msg = store.types["std_msgs/msg/String"](data=text)
    return bytes(store.serialize_cdr(msg, "std_msgs/msg/String"))


def _write_sample(bag_dir: Path, resolver, n: int = 40, **options) -> BagWriter:
    store = _cdr_typestore()
    bag = BagWriter(bag_dir, resolver=resolver, **options)
    bag.add_topic("/chatter", "std_msgs/msg/String", [qos_dict(depth=10)])
    bag.add_topic("/latched", "std_msgs/String",
                  [qos_dict(depth=1, durability="transient_local")])
    Pose = store.types["geometry_msgs/msg/Pose"]
    Point = store.types["geometry_msgs/msg/Point"]
    Quat = store.types["geometry_msgs/msg/Quaternion"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    PoseArray = store.types["geometry_msgs/msg/PoseArray"]
    bag.add_topic("/swarm/poses", "geometry_msgs/msg/PoseArray", [qos_dict()])
    bag.write("/latched", _string_cdr(store, "once"), 0)
    for i in range(n):
        t_ns = i * 50_000_000
        bag.write("/chatter", _string_cdr(store, f"msg {i}"), t_ns)
        poses = [Pose(position=Point(x=float(i), y=float(k), z=0.0),
                      orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)) for k in range(3)]
        msg = PoseArray(header=Header(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9),
                                      frame_id="world"), poses=poses)
        bag.write("/swarm/poses", bytes(store.serialize_cdr(msg, "geometry_msgs/msg/PoseArray")),
                  t_ns)
    return bag


def test_layout_metadata_and_counts(tmp_path, resolver):
    bag_dir = tmp_path / "bag"
    bag = _write_sample(bag_dir, resolver, n=40)
    # metadata.yaml exists while the bag is open (crash safety) and is rewritten at close.
    assert (bag_dir / "metadata.yaml").is_file()
    bag.close()
    bag.close()  # idempotent
    assert sorted(p.name for p in bag_dir.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag_0.mcap"]
    assert meta["ros_distro"] == "jazzy"
    assert meta["message_count"] == 81
    assert meta["duration"]["nanoseconds"] == 39 * 50_000_000
    assert meta["starting_time"]["nanoseconds_since_epoch"] == 0
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    assert counts == {"/chatter": 40, "/latched": 1, "/swarm/poses": 40}
    for topic in meta["topics_with_message_count"]:
        tm = topic["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"].startswith("RIHS01_")
        assert isinstance(tm["offered_qos_profiles"], list) and tm["offered_qos_profiles"]
    assert meta["files"][0]["path"] == "bag_0.mcap"
    assert meta["files"][0]["message_count"] == 81


def test_mcap_reader_sees_profile_schemas_channels_stats_indexes(tmp_path, resolver):
    bag_dir = tmp_path / "bag"
    _write_sample(bag_dir, resolver, n=40, chunk_size=2048).close()
    with open(bag_dir / "bag_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == "ros2"
        assert reader.get_header().library
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 81
        assert len(summary.chunk_indexes) >= 2
        assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
        names = {s.name for s in summary.schemas.values()}
        assert names == {"std_msgs/msg/String", "geometry_msgs/msg/PoseArray"}
        assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            profiles = parse_qos_profiles(channel.metadata["offered_qos_profiles"])
            assert profiles and profiles[0]["history"] == "keep_last"
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        latched = next(c for c in summary.channels.values() if c.topic == "/latched")
        assert parse_qos_profiles(latched.metadata["offered_qos_profiles"])[0]["durability"] == \
            "transient_local"
        meta_records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(meta_records) == 1
        serialized = yaml.safe_load(meta_records[0].metadata["serialized_metadata"])
        assert serialized["version"] == 9 and serialized["message_count"] == 81
        assert meta_records[0].metadata["ROS_DISTRO"] == "jazzy"
        assert sum(1 for _ in reader.iter_messages()) == 81


def test_rosbags_reads_and_decodes_with_embedded_schemas_only(tmp_path, resolver):
    bag_dir = tmp_path / "bag"
    _write_sample(bag_dir, resolver, n=25).close()
    with Rosbag2Reader(bag_dir) as reader:
        assert reader.message_count == 51
        by_topic = {c.topic: c for c in reader.connections}
        assert by_topic["/chatter"].msgcount == 25
        qos = by_topic["/latched"].ext.offered_qos_profiles[0]
        assert qos.durability.name == "TRANSIENT_LOCAL" and qos.depth == 1
    # An empty typestore: every type must come from the definitions embedded in the bag.
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        decoded = [(c.topic, reader.deserialize(raw, c.msgtype))
                   for c, _, raw in reader.messages()]
    assert len(decoded) == 51
    chatter = [m.data for topic, m in decoded if topic == "/chatter"]
    assert chatter == [f"msg {i}" for i in range(25)]
    poses = [m for topic, m in decoded if topic == "/swarm/poses"]
    assert poses[-1].poses[2].position.y == 2.0 and poses[-1].header.frame_id == "world"


def _split_definition(text: str) -> list[tuple[str | None, str]]:
    blocks = text.split("\n" + DELIMITER)
    out: list[tuple[str | None, str]] = [(None, blocks[0])]
    for block in blocks[1:]:
        head, _, body = block.partition("\n")
        assert head.startswith("MSG: "), head
        out.append((head[len("MSG: "):], body))
    return out


@pytest.mark.parametrize("msgtype", [
    "nav_msgs/msg/Odometry", "sensor_msgs/msg/LaserScan", "visualization_msgs/msg/MarkerArray",
    "geometry_msgs/msg/TwistStamped", "rosgraph_msgs/msg/Clock",
])
def test_schema_text_holds_every_dependency_once(resolver, msgtype):
    text = resolver.full_text(msgtype)
    blocks = _split_definition(text)
    pkg, _, name = msgtype.split("/")
    assert blocks[0][1] == resolver.msg_text(msgtype)
    names = [n for n, _ in blocks[1:]]
    assert len(names) == len(set(names))
    for dep_name, body in blocks[1:]:
        assert body == resolver.msg_text(dep_name)
    # Independent closure: rosbags' own .msg parser lists the field types of each block.
    closure: set[str] = set()
    todo = [msgtype]
    while todo:
        current = todo.pop()
        cpkg, _, cname = current.replace("/msg/", "/").partition("/")
        types = get_types_from_msg(resolver.msg_text(current), f"{cpkg}/msg/{cname}")
        for _, fields in types.values():
            for _, desc in fields:
                for part in _field_types(desc):
                    short = part.replace("/msg/", "/")
                    if short not in closure:
                        closure.add(short)
                        todo.append(short)
    assert set(names) == closure


def _field_types(desc) -> list[str]:
    """Message type names referenced by a rosbags field description."""
    kind, detail = desc
    if kind.name == "NAME":
        return [detail]
    if kind.name in ("ARRAY", "SEQUENCE"):
        return _field_types(detail[0])
    return []


def test_schema_for_workspace_messages_and_order(resolver):
    text = resolver.full_text("swarm_msgs/msg/GoalAssignment")
    names = [n for n, _ in _split_definition(text)[1:]]
    # rosbag2 order: dependencies of each type sorted, depth first.
    assert names == ["geometry_msgs/Point", "std_msgs/Header", "builtin_interfaces/Time"]


def test_dependency_parser_edge_cases():
    text = "\n".join([
        "# comment with geometry_msgs/Point in it",
        "uint8 CONST = 3  # constant",
        "string<=10 bounded",
        "string<=5[<=3] bounded_array",
        "Header header",
        "Other[] others",
        "Other[4] fixed",
        "other_pkg/msg/Thing[<=2] things",
        "wstring wide",
        "string s \"default # not a comment\"",
        "",
    ])
    assert msg_dependencies(text, "my_pkg") == ["my_pkg/Other", "other_pkg/Thing",
                                                 "std_msgs/Header"]


def test_qos_string_matches_rosbag2_layout():
    text = serialize_qos_profiles([qos_dict(depth=5, reliability="best_effort")])
    assert text.splitlines()[:4] == ["- history: keep_last", "  depth: 5",
                                     "  reliability: best_effort", "  durability: volatile"]
    assert "  deadline:\n    sec: 9223372036\n    nsec: 854775807" in text
    assert text.endswith("avoid_ros_namespace_conventions: false")
    assert parse_qos_profiles(text)[0]["depth"] == 5


def test_read_bag_api_yields_tuples(tmp_path, resolver):
    bag_dir = tmp_path / "bag"
    _write_sample(bag_dir, resolver, n=10).close()
    messages = list(read_bag(bag_dir))
    assert len(messages) == 21
    topic, msgtype, log_time_ns, data = messages[-1]
    assert msgtype in ("std_msgs/msg/String", "geometry_msgs/msg/PoseArray")
    assert log_time_ns == 9 * 50_000_000 and isinstance(data, bytes)
    assert [m.log_time_ns for m in messages] == sorted(m.log_time_ns for m in messages)
    only = list(read_bag(bag_dir / "bag_0.mcap", topics=["/chatter"]))
    assert len(only) == 10 and {m.topic for m in only} == {"/chatter"}
    info = bag_info(bag_dir)
    assert info.message_count == 21 and info.topics["/chatter"].message_count == 10
    assert info.duration_ns == 9 * 50_000_000


@pytest.mark.damaged_bags
def test_bag_errors_are_clear(tmp_path, resolver):
    with pytest.raises(BagError, match="no such file"):
        read_bag(tmp_path / "nope")
    (tmp_path / "emptydir").mkdir()
    with pytest.raises(BagError, match="no metadata.yaml and no .mcap"):
        read_bag(tmp_path / "emptydir")
    empty = tmp_path / "empty" / "bag_0.mcap"
    empty.parent.mkdir()
    empty.write_bytes(b"")
    with pytest.raises(BagError, match="empty"):
        bag_info(empty.parent)
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"this is not an mcap file at all" * 4)
    with pytest.raises(BagError, match="not an MCAP file"):
        read_bag(garbage)
    bag_dir = tmp_path / "bag"
    _write_sample(bag_dir, resolver, n=30).close()
    data = (bag_dir / "bag_0.mcap").read_bytes()
    (bag_dir / "bag_0.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match="truncated") as err:
        read_bag(bag_dir)
    assert "Fix:" in str(err.value) and "recover" in str(err.value) and "\n" not in str(err.value)
    (bag_dir / "bag_0.mcap").unlink()
    with pytest.raises(BagError, match="no such file exists"):
        read_bag(bag_dir)
    with pytest.raises(BagError, match="already holds a bag"):
        BagWriter(bag_dir, resolver=resolver)
    with pytest.raises(ConfigError, match="not registered"):
        with BagWriter(tmp_path / "other", resolver=resolver) as bag:
            bag.write("/x", b"", 0)
    with pytest.raises(ConfigError, match="no definition"):
        BagWriter(tmp_path / "third", resolver=resolver).add_topic("/y", "no_pkg/msg/Nope")


HARD_KILL_CHILD = """
import os, sys
from rosbags.typesys import Stores, get_typestore
from swarm_core.results.bagio import BagWriter, MessageDefinitionResolver, qos_dict
store = get_typestore(Stores.ROS2_JAZZY)
def cdr(text):
    return bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String"))
bag = BagWriter(sys.argv[1], resolver=MessageDefinitionResolver(sys.argv[2].split(os.pathsep)),
                flush_interval_s=-1)
bag.add_topic("/chatter", "std_msgs/msg/String", [qos_dict()])
for i in range(20):
    bag.write("/chatter", cdr(f"m{i}"), i)
bag.flush()
for i in range(20, 25):
    bag.write("/chatter", cdr(f"m{i}"), i)
os._exit(9)  # a hard kill: no close(), no atexit
"""


def test_recover_truncated_bag_keeps_flushed_messages(tmp_path):
    bag_dir = tmp_path / "bag"
    env = dict(os.environ, PYTHONPATH=str(REPO / "src" / "swarm_core"))
    proc = subprocess.run([sys.executable, "-c", HARD_KILL_CHILD, str(bag_dir),
                           os.pathsep.join(_prefixes())], env=env, timeout=120)
    assert proc.returncode == 9
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == 20  # rewritten at the flush
    with pytest.raises(BagError, match="truncated"):
        read_bag(bag_dir)
    info = recover_bag(bag_dir)
    assert info.message_count == 20
    store = _cdr_typestore()
    assert [m.data for m in read_bag(bag_dir)] == [_string_cdr(store, f"m{i}") for i in range(20)]
    assert (bag_dir / "bag_0.mcap.damaged").is_file()
    with Rosbag2Reader(bag_dir) as reader:
        assert reader.message_count == 20


def test_cli_prints_one_line_errors(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO / "src" / "swarm_core"))
    proc = subprocess.run([sys.executable, "-m", "swarm_core.results.bagio", "info", str(tmp_path / "x")],
                          capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith("error: ") and "Fix:" in proc.stderr


def test_metadata_yaml_from_the_template_equals_the_full_dump(tmp_path, resolver):
    """The flush's metadata.yaml text (a template rendered once per set of topics, counts and times filled
    in) is the full dump of the metadata, byte for byte, as topics, messages and custom data change."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import serialize_message
    from swarm_core.results import bagio

    cdr = serialize_message(TwistStamped())
    w = BagWriter(tmp_path / "bag", flush_interval_s=-1, resolver=resolver)
    full = lambda: bagio._dump_yaml({"rosbag2_bagfile_information": w._metadata_dict()})  # noqa: E731, SLF001
    assert w._metadata_text() == full()  # noqa: SLF001 - no topic yet
    for i in range(30):
        w.add_topic(f"/robot_{i}/cmd_vel", "geometry_msgs/msg/TwistStamped", [qos_dict(depth=10 + i)])
        for k in range(i % 4):
            w.write(f"/robot_{(i * 7) % (i + 1)}/cmd_vel", cdr, (i * 4 + k) * 50_000_000)
        assert w._metadata_text() == full(), i  # noqa: SLF001
    shared = qos_dict(depth=5)  # one profile object for two topics: no YAML alias in either text
    w.add_topic("/shared_a", "geometry_msgs/msg/TwistStamped", [shared])
    w.add_topic("/shared_b", "geometry_msgs/msg/TwistStamped", [shared])
    assert w._metadata_text() == full() and "&id" not in full()  # noqa: SLF001
    for name in ("/same_0", "/same_1", "/x'y", "/a: b", "/#c", "/\u00fc", "/0x1f", "/true"):  # one kind of topic
        w.add_topic(name, "geometry_msgs/msg/TwistStamped", [qos_dict(depth=7)])
    w.write("/x'y", cdr, 10**11)
    assert w._metadata_text() == full()  # noqa: SLF001 - names filled into the one template, quoted as dumped
    assert len(w._meta_kinds) < len(w._topics)  # noqa: SLF001
    w.custom_data = {"run": "a", "note": "'@@x:1@@' stays text"}
    w.write("/robot_3/cmd_vel", cdr, 10**12)
    assert w._metadata_text() == full()  # noqa: SLF001
    w.close()
    assert yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"][
        "custom_data"]["note"] == "'@@x:1@@' stays text"
