"""MCAP files written by ped_sim_ros.ros.mcap, read back by independent readers.

Messages are built as rclpy objects and serialized by rclpy; the file is read by
mcap-ros2-support (mcap's reader + its ros2msg decoder) and by the ``rosbags``
library (its own MCAP reader and CDR deserializer), and every field of every
message must equal what was written. Values are compared, never bytes (rclpy leaves
CDR padding uninitialised, DESIGN.md "Facts").
"""
from __future__ import annotations

import array
import os
import re
import subprocess
import sys
import textwrap
import threading
import time
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy,  # noqa: E402
                       QoSProfile, ReliabilityPolicy)
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402

from ped_sim_ros.ros import mcap as ros_mcap  # noqa: E402
from ped_sim_ros.ros.mcap import (McapReadError, McapReadWarning,  # noqa: E402
                                  McapWriteError, McapWriter)
from ped_sim_ros.bench.record import bench_record  # noqa: E402
from ped_sim_ros.ros.mcap.playback import (Timeline, playback_order,  # noqa: E402
                                          select_topics, start_log_time)
from ped_sim_ros.ros.mcap.types import _msg_dependencies, _share_dir  # noqa: E402

MS = 1_000_000
TYPES = {"/pedestrians": "geometry_msgs/msg/PoseArray",
         "/pedestrians/cloud": "sensor_msgs/msg/PointCloud2",
         "/map": "nav_msgs/msg/OccupancyGrid",
         "/clock": "rosgraph_msgs/msg/Clock"}
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STREAM = QoSProfile(depth=10)


# --------------------------------------------------------------------------- messages

def stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def pose_array(k: int, t_ns: int, n: int = 4) -> PoseArray:
    msg = PoseArray()
    msg.header.stamp = stamp(t_ns)
    msg.header.frame_id = "map"
    rng = np.random.default_rng(k)
    for x, y, yaw in rng.uniform(-20, 20, (n, 3)):
        msg.poses.append(Pose(position=Point(x=float(x), y=float(y), z=0.0),
                              orientation=Quaternion(z=float(np.sin(yaw / 2)),
                                                     w=float(np.cos(yaw / 2)))))
    return msg


def cloud(k: int, t_ns: int, n: int = 5) -> PointCloud2:
    rng = np.random.default_rng(1000 + k)
    rec = np.zeros(n, np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("vx", "<f4"),
                                ("vy", "<f4"), ("id", "<u4")]))
    for name in ("x", "y", "vx", "vy"):
        rec[name] = rng.normal(0, 3, n)
    rec["id"] = np.arange(n) + 7 * k
    msg = PointCloud2(height=1, width=n, is_bigendian=False, point_step=24,
                      row_step=24 * n, is_dense=True)
    msg.header.stamp = stamp(t_ns)
    msg.header.frame_id = "map"
    msg.fields = [PointField(name=nm, offset=4 * i, datatype=PointField.FLOAT32 if nm != "id"
                             else PointField.UINT32, count=1)
                  for i, nm in enumerate(("x", "y", "z", "vx", "vy", "id"))]
    msg.data = array.array("B", rec.tobytes())
    return msg


def occupancy(t_ns: int) -> OccupancyGrid:
    msg = OccupancyGrid()
    msg.header.stamp = stamp(t_ns)
    msg.header.frame_id = "map"
    msg.info.resolution = 0.25
    msg.info.width, msg.info.height = 4, 3
    msg.info.origin.position.x = -1.5
    msg.info.origin.orientation.w = 1.0
    msg.data = [-1, 0, 100, 50, 0, 0, 100, 100, 7, -1, 3, 99]
    return msg


def clock(t_ns: int) -> Clock:
    return Clock(clock=stamp(t_ns))


def build_messages(steps: int = 30, dt_ms: int = 50):
    """[(topic, rclpy message, log_time_ns)] in write order: map once, then per step
    a clock, a PoseArray and a PointCloud2."""
    out = [("/map", occupancy(0), 0)]
    for k in range(steps):
        t = k * dt_ms * MS
        out += [("/clock", clock(t), t), ("/pedestrians", pose_array(k, t), t),
                ("/pedestrians/cloud", cloud(k, t), t)]
    return out


def write_file(path, messages, **kw) -> McapWriter:
    with McapWriter(path, time_source="sim", **kw) as w:
        for topic, typ in TYPES.items():
            w.add_topic(topic, typ, LATCHED if topic == "/map" else STREAM)
        for topic, msg, t in messages:
            w.write(topic, serialize_message(msg), t)
    return w


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    msgs = build_messages()
    # A small chunk size so that the file has many chunks (truncation tests below).
    w = write_file(path, msgs, chunk_size=4096)
    return SimpleNamespace(path=path, messages=msgs, writer=w)


# --------------------------------------------------------------------------- comparison

def assert_same(ref, other, where="msg"):
    """Field-by-field equality of an rclpy message with a decoded object from another
    library (attributes of the same names), recursively."""
    if hasattr(ref, "get_fields_and_field_types"):              # a message: each field
        for name in ref.get_fields_and_field_types():
            assert_same(getattr(ref, name), getattr(other, name), f"{where}.{name}")
    elif isinstance(ref, (list, tuple, array.array, np.ndarray, bytes)):   # each element
        ref_l, other_l = list(ref), list(other)
        assert len(ref_l) == len(other_l), f"{where}: length {len(other_l)} != {len(ref_l)}"
        for i, (a, b) in enumerate(zip(ref_l, other_l)):
            assert_same(a, b, f"{where}[{i}]")
    elif isinstance(ref, float):
        assert float(other) == ref, f"{where}: {other!r} != {ref!r}"
    else:
        assert other == ref, f"{where}: {other!r} != {ref!r}"


# --------------------------------------------------------------------------- schemas

@pytest.mark.parametrize("type_name", sorted(set(TYPES.values())))
def test_schema_text_has_rosbag2_layout(type_name):
    text = ros_mcap.message_definition(type_name)
    pkg, _, name = type_name.split("/")
    own = Path(_share_dir(pkg)) / "msg" / f"{name}.msg"
    # The text starts with the type's own .msg file, verbatim.
    assert text.startswith(own.read_text())
    blocks = text.split("\n" + "=" * 80 + "\n")
    headers = [b.splitlines()[0] for b in blocks[1:]]
    assert all(re.fullmatch(r"MSG: [a-z_]+/[A-Za-z0-9]+", h) for h in headers), headers
    assert len(headers) == len(set(headers)), "a dependency is written twice"
    # Delimiters are exactly 80 '=' on their own line; nested names are pkg/Type.
    assert all(len(line) == 80 for line in text.splitlines() if line.startswith("=="))
    assert "/msg/" not in text
    # Every non-primitive field type has its block (closure of the dependencies).
    bodies = [(pkg, blocks[0])] + [(h[5:].split("/")[0], b.split("\n", 1)[1])
                                   for h, b in zip(headers, blocks[1:])]
    for context, body in bodies:
        for dep in _msg_dependencies(body, context):
            assert f"MSG: {dep}" in headers or dep == f"{pkg}/{name}"


def test_schema_dependencies_of_pose_array():
    text = ros_mcap.message_definition("geometry_msgs/msg/PoseArray")
    headers = re.findall(r"^MSG: (\S+)$", text, flags=re.M)
    assert headers == ["geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
                       "std_msgs/Header", "builtin_interfaces/Time"]


@pytest.mark.parametrize("introspect", [False, True])
@pytest.mark.parametrize("type_name", sorted(set(TYPES.values())))
def test_schema_hash_matches_rosidl(type_name, introspect):
    """rosbags parses our schema text and computes its RIHS01 hash: it must equal
    the hash rosidl generated (share/<pkg>/msg/<Type>.json), for the .msg-file text
    and for the text generated from Python introspection (the fallback)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    text = ros_mcap.message_definition(type_name, introspect=introspect)
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(text, type_name))
    expected = ros_mcap.type_hash(type_name)
    assert expected is not None and expected.startswith("RIHS01_")
    assert store.hash_rihs01(type_name) == expected


def test_type_names():
    assert ros_mcap.canonical_type_name("geometry_msgs/PoseArray") == "geometry_msgs/msg/PoseArray"
    assert ros_mcap.type_name_of(PoseArray) == "geometry_msgs/msg/PoseArray"
    with pytest.raises(ValueError, match="not understood"):
        ros_mcap.canonical_type_name("PoseArray")
    with pytest.raises(LookupError, match="not importable"):
        ros_mcap.message_definition("no_such_msgs/msg/Thing")


# --------------------------------------------------------------------------- QoS

QOS_CASES = [
    LATCHED,
    QoSProfile(depth=10),
    QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.BEST_EFFORT,
               deadline=Duration(seconds=1, nanoseconds=5),
               lifespan=Duration(nanoseconds=9_223_372_036_854_775_807),
               liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
               liveliness_lease_duration=Duration(seconds=3),
               avoid_ros_namespace_conventions=True),
]


@pytest.mark.parametrize("qos", QOS_CASES)
def test_qos_yaml_round_trip(qos):
    text = ros_mcap.qos_profiles_yaml(qos)
    assert ros_mcap.qos_from_yaml(text) == qos


def test_qos_yaml_is_rosbag2_v9_format():
    import yaml
    text = ros_mcap.qos_profiles_yaml([LATCHED, STREAM])
    items = yaml.safe_load(text)
    assert [list(i) for i in items] == [[
        "history", "depth", "reliability", "durability", "deadline", "lifespan",
        "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"]] * 2
    assert items[0]["durability"] == "transient_local" and items[0]["history"] == "keep_last"
    assert items[0]["deadline"] == {"sec": 0, "nsec": 0}
    inf = ros_mcap.qos_profiles_yaml(QOS_CASES[2])
    assert "sec: 9223372036\n    nsec: 854775807" in inf   # RMW_DURATION_INFINITE
    # Metadata version 8 (integers) and Foxy's Fast DDS "infinity" are read too.
    old = text.replace("keep_last", "1").replace("transient_local", "1")
    assert ros_mcap.qos_from_yaml(old).durability == DurabilityPolicy.TRANSIENT_LOCAL
    foxy = text.replace("sec: 0\n    nsec: 0", "sec: 2147483647\n    nsec: 4294967295", 1)
    assert ros_mcap.qos_from_yaml(foxy).deadline.nanoseconds == 9_223_372_036_854_775_807
    with pytest.raises(ValueError, match="durability 'sticky'"):
        ros_mcap.qos_from_yaml(text.replace("transient_local", "sticky"))


def test_playback_qos_from_discovered_offer():
    # What DDS discovery reports for a latched publisher: history unknown, depth 0.
    offered = QoSProfile(history=HistoryPolicy.UNKNOWN, depth=0,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Duration(nanoseconds=9_223_372_036_854_775_807))
    q = ros_mcap.playback_qos(ros_mcap.qos_profiles_yaml([offered, offered]))
    assert q.history == HistoryPolicy.KEEP_LAST and q.depth == 10
    assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL
    mixed = ros_mcap.qos_profiles_yaml([offered, QoSProfile(depth=5)])
    assert ros_mcap.playback_qos(mixed).durability == DurabilityPolicy.VOLATILE
    assert ros_mcap.playback_qos("") == QoSProfile(depth=10)


# --------------------------------------------------------------------------- round trip

def test_round_trip_mcap_ros2(recording):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    got = []
    with open(recording.path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=False):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert schema.name == TYPES[channel.topic]
            got.append((channel.topic, decoded, message.log_time))
    assert len(got) == len(recording.messages)
    for (topic, ref, t), (g_topic, decoded, g_t) in zip(recording.messages, got):
        assert (g_topic, g_t) == (topic, t)
        assert_same(ref, decoded, topic)
    # Chunked, zstd, indexed.
    assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
    assert all(c.message_index_offsets for c in summary.chunk_indexes)
    for ch in summary.channels.values():
        meta = ch.metadata
        expected = LATCHED if ch.topic == "/map" else STREAM
        assert ros_mcap.qos_from_yaml(meta["offered_qos_profiles"]) == expected
        assert meta["topic_type_hash"] == ros_mcap.type_hash(TYPES[ch.topic])


def test_round_trip_rosbags(recording):
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability
    got = []
    with AnyReader([Path(recording.path)]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {t: c.msgtype for t, c in conns.items()} == TYPES
        qos = conns["/map"].ext.offered_qos_profiles
        assert len(qos) == 1 and qos[0].durability == QosDurability.TRANSIENT_LOCAL
        assert qos[0].depth == 1
        for conn, t, raw in reader.messages():
            got.append((conn.topic, reader.deserialize(raw, conn.msgtype), t))
    # rosbags yields in log-time order (ties in any order): same messages, same times.
    times = [t for _, _, t in got]
    assert times == sorted(times)
    assert sorted((tp, t) for tp, _, t in got) == \
        sorted((tp, t) for tp, _, t in recording.messages)
    by_key = {}
    for topic, decoded, t in got:
        by_key.setdefault((topic, t), []).append(decoded)
    for topic, ref, t in recording.messages:
        assert_same(ref, by_key[(topic, t)].pop(0), topic)


def test_iter_messages_and_info(recording):
    with warnings.catch_warnings():
        warnings.simplefilter("error")        # a complete file reads without a warning
        got = list(ros_mcap.iter_messages(recording.path))
    assert [(m.topic, m.log_time_ns) for m in got] == \
        [(tp, t) for tp, _, t in recording.messages]
    assert all(m.type_name == TYPES[m.topic] for m in got)
    from rclpy.serialization import deserialize_message
    for m, (_, ref, _) in zip(got, recording.messages):
        assert deserialize_message(m.data, type(ref)) == ref
    only = list(ros_mcap.iter_messages(recording.path, topics=["/map", "clock"],
                                      start_ns=500 * MS))
    assert {m.topic for m in only} == {"/clock"}          # the map is at t = 0
    assert min(m.log_time_ns for m in only) == 500 * MS

    info = ros_mcap.read_info(recording.path)
    assert info["complete"] and not info["truncated"] and info["summary_present"]
    counts = {t: r["count"] for t, r in info["topics"].items()}
    assert counts == {"/map": 1, "/clock": 30, "/pedestrians": 30, "/pedestrians/cloud": 30}
    assert counts == recording.writer.counts
    assert info["message_count"] == 91 and info["compression"] == ["zstd"]
    assert info["start_ns"] == 0 and info["duration_ns"] == 29 * 50 * MS
    assert info["schemas"] == sorted(TYPES.values())
    assert info["metadata"]["ped_sim_ros"]["log_time_source"] == "sim"


def test_cmd_info_prints_table(recording, capsys):
    rc = ros_mcap.cmd_info(SimpleNamespace(file=str(recording.path)))
    out = capsys.readouterr().out
    assert rc == 0
    assert "Topic: /pedestrians | Type: geometry_msgs/msg/PoseArray | Count: 30" in out
    assert "Messages:          91" in out and "Duration:          1.450000000s" in out
    assert "zstd" in out and "complete" in out


# --------------------------------------------------------------------------- chunking

def test_chunks_bounded_in_log_time(tmp_path):
    path = tmp_path / "long.mcap"
    with McapWriter(path, chunk_size=1 << 20, max_chunk_duration=1.0) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", STREAM)
        for k in range(100):                         # 10 s of sim time, tiny messages
            w.write("/clock", serialize_message(clock(k * 100 * MS)), k * 100 * MS)
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    # 1 MiB would hold all 100 messages: only the duration bound splits them.
    assert len(chunks) >= 9
    assert all(c.message_end_time - c.message_start_time < 1_000_000_000 for c in chunks)


def test_idle_chunk_is_flushed_by_wall_time(tmp_path):
    """A message written and then nothing: the background thread writes its chunk
    after max_chunk_duration of wall time, so a hard kill would not lose it."""
    path = tmp_path / "idle.mcap"
    w = McapWriter(path, max_chunk_duration=0.2)
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock", STREAM)
    w.write("/clock", serialize_message(clock(5)), 5)
    found = []
    deadline = time.monotonic() + 5.0
    while not found and time.monotonic() < deadline:
        found = list(ros_mcap.iter_messages(path, on_problem=lambda _t: None))
        time.sleep(0.02)
    w.close()
    assert [m.log_time_ns for m in found] == [5]


def test_topics_are_on_disk_as_soon_as_added(tmp_path):
    """Schemas and channels are written when a topic is added, before any message:
    a file cut right then (a hard kill) still says what its topics are."""
    path = tmp_path / "early.mcap"
    w = McapWriter(path)
    try:
        for topic, typ in TYPES.items():
            w.add_topic(topic, typ, LATCHED if topic == "/map" else STREAM)
        info = ros_mcap.read_info(path)                    # the writer is still open
        assert {t: (r["type"], r["count"]) for t, r in info["topics"].items()} == \
            {t: (typ, 0) for t, typ in TYPES.items()}
        assert ros_mcap.qos_from_yaml(info["topics"]["/map"]["qos"]) == LATCHED
    finally:
        w.close()


def test_first_chunk_is_due_within_a_quarter_second(tmp_path):
    """The wall-time bound of the first chunk is FIRST_CHUNK_S (0.25 s), of later
    ones max_chunk_duration (1 s by default): checked on the writer's own decision
    with given clock values, so the test does not depend on the machine's load."""
    from ped_sim_ros.ros.mcap.writer import FIRST_CHUNK_S
    assert FIRST_CHUNK_S <= 0.25
    w = McapWriter(tmp_path / "first.mcap")                 # max_chunk_duration = 1.0
    try:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", STREAM)
        w.write("/clock", serialize_message(clock(0)), 0)
        opened = w._chunk_opened
        assert not w._chunk_too_old(opened + FIRST_CHUNK_S - 0.01)
        assert w._chunk_too_old(opened + FIRST_CHUNK_S)
        w.flush()                                           # the first chunk is written
        w.write("/clock", serialize_message(clock(1)), 1)
        opened = w._chunk_opened
        assert not w._chunk_too_old(opened + 0.99)
        assert w._chunk_too_old(opened + 1.0)
    finally:
        w.close()


def test_bag_directory_is_read_by_rosbags(recording, tmp_path):
    """bag_dir=True: DIR/DIR_0.mcap and metadata.yaml (rosbag2 version 9), which
    rosbags.rosbag2.Reader opens as a bag: same topics, types, QoS, counts, times
    and messages; our reader and info take the directory too."""
    from rosbags.rosbag2 import Reader
    bag = tmp_path / "run"
    with McapWriter(bag, bag_dir=True, time_source="sim") as w:
        for topic, typ in TYPES.items():
            w.add_topic(topic, typ, LATCHED if topic == "/map" else STREAM)
        for topic, msg, t in recording.messages:
            w.write(topic, serialize_message(msg), t)
    assert sorted(os.listdir(bag)) == ["metadata.yaml", "run_0.mcap"]
    info = ros_mcap.read_info(bag)
    assert info["complete"] and info["file"] == str(bag / "run_0.mcap")
    with Reader(bag) as r:
        assert r.message_count == len(recording.messages) == info["message_count"]
        assert r.duration == info["duration_ns"] + 1          # rosbags: end - start + 1
        assert r.start_time == info["start_ns"]
        topics = {name: (t.msgtype, t.msgcount) for name, t in r.topics.items()}
        assert topics == {t: (typ, info["topics"][t]["count"]) for t, typ in TYPES.items()}
        by_topic = {c.topic: c for c in r.connections}
        from rosbags.interfaces import QosDurability
        map_qos = by_topic["/map"].ext.offered_qos_profiles[0]
        assert map_qos.durability == QosDurability.TRANSIENT_LOCAL and map_qos.depth == 1
        assert by_topic["/clock"].digest == info["topics"]["/clock"]["type_hash"]
        read = [(c.topic, t) for c, t, _raw in r.messages()]
    assert sorted(read) == sorted((tp, t) for tp, _, t in recording.messages)
    assert [(m.topic, m.log_time_ns) for m in ros_mcap.iter_messages(bag)] == \
        [(tp, t) for tp, _, t in recording.messages]
    with pytest.raises(McapWriteError, match="already exists") as e:
        McapWriter(bag, bag_dir=True)
    one_line_error(e)
    w = McapWriter(bag, bag_dir=True, overwrite=True)     # until closed: no stale metadata
    try:
        assert sorted(os.listdir(bag)) == ["run_0.mcap"]
    finally:
        w.close()
    assert sorted(os.listdir(bag)) == ["metadata.yaml", "run_0.mcap"]
    with Reader(bag) as r:
        assert r.message_count == 0


def test_bag_directory_needs_exactly_one_recording(tmp_path, recording):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(McapReadError, match="0 .mcap files"):
        ros_mcap.read_info(empty)
    two = tmp_path / "two"
    two.mkdir()
    for name in ("a.mcap", "b.mcap"):
        (two / name).write_bytes(recording.path.read_bytes())
    with pytest.raises(McapReadError, match="2 .mcap files"):
        list(ros_mcap.iter_messages(two))
    (two / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n"
        "  relative_file_paths: [b.mcap]\n")
    assert ros_mcap.read_info(two)["file"] == str(two / "b.mcap")   # metadata decides
    assert ros_mcap.cmd_info(SimpleNamespace(file=str(empty))) == 1


def test_tap_adds_topics_on_first_use(tmp_path):
    path = tmp_path / "tap.mcap"
    with McapWriter(path, time_source="sim") as w:
        for k in range(3):
            w.tap("clock", "rosgraph_msgs/msg/Clock", STREAM, serialize_message(clock(k)), k)
        w.tap("/map", "nav_msgs/msg/OccupancyGrid", LATCHED, serialize_message(occupancy(0)), 3)
    assert w.counts == {"/clock": 3, "/map": 1}
    info = ros_mcap.read_info(path)
    assert {t: r["count"] for t, r in info["topics"].items()} == w.counts
    assert ros_mcap.qos_from_yaml(info["topics"]["/map"]["qos"]) == LATCHED


def test_concurrent_writers_lose_nothing(tmp_path):
    path = tmp_path / "threads.mcap"
    w = McapWriter(path, chunk_size=2048)
    w.add_topic("/a", "rosgraph_msgs/msg/Clock", STREAM)
    w.add_topic("/b", "rosgraph_msgs/msg/Clock", STREAM)

    def feed(topic):
        for k in range(400):
            w.write(topic, serialize_message(clock(k)), k)
    threads = [threading.Thread(target=feed, args=(t,)) for t in ("/a", "/b")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    w.close()
    assert w.counts == {"/a": 400, "/b": 400}
    info = ros_mcap.read_info(path)
    assert {t: r["count"] for t, r in info["topics"].items()} == {"/a": 400, "/b": 400}


# --------------------------------------------------------------------------- damage

def chunk_table(path):
    """The chunk indexes of a complete file, in file order."""
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        return sorted(make_reader(f).get_summary().chunk_indexes,
                      key=lambda c: c.chunk_start_offset)


def in_chunk(recording, c):
    """(topic, log time) of the messages that chunk ``c`` of the intact file holds
    (log times are distinct per topic)."""
    scan = ros_mcap.reader.Scan(recording.path)
    try:
        return [(scan.channels[cid].topic, log)
                for cid, log, _pub, _data in scan.unit_at(c.chunk_start_offset)]
    finally:
        scan.close()


def data_section_end(path) -> int:
    """Byte after the last chunk's message indexes (where the data end record is)."""
    return max(c.chunk_start_offset + c.chunk_length + c.message_index_length
               for c in chunk_table(path))


@pytest.mark.parametrize("cut", [2, 3, "summary"])
def test_truncated_file_yields_prefix(recording, tmp_path, cut, capsys):
    """Cut inside chunk k: exactly the messages of the chunks before it; cut after
    the data section: all of them. Either way the file reads as truncated."""
    data = recording.path.read_bytes()
    chunks = chunk_table(recording.path)
    if cut == "summary":
        n = data_section_end(recording.path) + 5
    else:
        n = chunks[cut].chunk_start_offset + chunks[cut].chunk_length // 2
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[:n])
    with pytest.warns(McapReadWarning, match=r"byte \d+"):
        got = list(ros_mcap.iter_messages(path))
    expected = [(tp, t) for tp, _, t in recording.messages]
    if cut != "summary":
        expected = [m for c in chunks[:cut] for m in in_chunk(recording, c)]
    assert [(m.topic, m.log_time_ns) for m in got] == expected
    info = ros_mcap.read_info(path)
    assert info["truncated"] and not info["complete"]
    assert info["message_count"] == len(got)
    assert re.search(r"byte \d+", info["problem"])
    rc = ros_mcap.cmd_info(SimpleNamespace(file=str(path)))
    out, err = capsys.readouterr()
    assert rc == 0 and "truncated or corrupt" in err and str(info["problem_offset"]) in err
    assert "Status:            INCOMPLETE" in out


def corrupt(data: bytes, at: int, n: int = 16) -> bytes:
    out = bytearray(data)
    out[at:at + n] = bytes(b ^ 0xA5 for b in out[at:at + n])
    return bytes(out)


@pytest.mark.parametrize("summary", [True, False])
def test_corrupt_chunk_is_skipped_and_the_rest_read(recording, tmp_path, summary, capsys):
    """A damaged chunk in the middle: every other message is read, in order, and
    info reports DAMAGED with exactly what was lost: the chunk, its messages per
    topic and their log-time range, counted from the summary's chunk index or, with
    no summary, from the message index records written after the chunk."""
    chunks = chunk_table(recording.path)
    bad = chunks[2]
    data = corrupt(recording.path.read_bytes(), bad.chunk_start_offset + bad.chunk_length // 2)
    if not summary:
        data = data[:data_section_end(recording.path)]          # no data end, no summary
    path = tmp_path / "corrupt.mcap"
    path.write_bytes(data)
    lost = in_chunk(recording, bad)
    expected = [(tp, t) for tp, _, t in recording.messages if (tp, t) not in lost]
    problems = []
    got = list(ros_mcap.iter_messages(path, on_problem=problems.append))
    assert [(m.topic, m.log_time_ns) for m in got] == expected and len(lost) > 0
    where = [p for p in problems if f"byte {bad.chunk_start_offset}" in p]
    assert len(where) == 1 and "1 chunk" in where[0] and f"{len(lost)} messages" in where[0]
    info = ros_mcap.read_info(path)
    assert not info["complete"] and info["damaged"]
    assert info["chunks_lost"] == 1 and info["messages_lost"] == len(lost)
    assert info["message_count"] == len(expected)
    (loss,) = info["losses"]
    assert (loss["start_ns"], loss["end_ns"]) == (bad.message_start_time, bad.message_end_time)
    per_topic = {}
    for tp, _ in lost:
        per_topic[tp] = per_topic.get(tp, 0) + 1
    assert loss["topics"] == dict(sorted(per_topic.items()))
    assert {t: r["lost"] for t, r in info["topics"].items() if r["lost"]} == per_topic
    assert ros_mcap.cmd_info(SimpleNamespace(file=str(path))) == 0
    out = capsys.readouterr().out
    assert f"Status:            DAMAGED: 1 chunk unreadable; {len(lost)}" in out


def test_damaged_chunk_length_field(recording, tmp_path):
    """No summary, and a chunk's length field itself is damaged (it claims ~1 TiB).
    Its records are intact: the chunk is read by the records-length field inside it,
    nothing is lost (the damage is still reported). Its records damaged too: the
    reader finds the next chunk by its opcode (checked by its CRC) and goes on, and
    the loss is counted from the message indexes found in the skipped stretch."""
    chunks = chunk_table(recording.path)
    bad = chunks[1]
    data = bytearray(recording.path.read_bytes()[:data_section_end(recording.path)])
    data[bad.chunk_start_offset + 1 + 5] ^= 0x10          # the record's length field
    path = tmp_path / "bad_length.mcap"
    path.write_bytes(bytes(data))
    everything = [(tp, t) for tp, _, t in recording.messages]
    got = list(ros_mcap.iter_messages(path, on_problem=lambda _t: None))
    assert [(m.topic, m.log_time_ns) for m in got] == everything
    info = ros_mcap.read_info(path)
    assert info["damaged"] and info["messages_lost"] == 0
    assert any("length field" in p and "read by its records" in p for p in info["problems"])

    path.write_bytes(corrupt(bytes(data), bad.chunk_start_offset + bad.chunk_length // 2))
    lost = in_chunk(recording, bad)
    got = list(ros_mcap.iter_messages(path, on_problem=lambda _t: None))
    assert [(m.topic, m.log_time_ns) for m in got] == [m for m in everything if m not in lost]
    info = ros_mcap.read_info(path)
    assert info["damaged"] and info["messages_lost"] == len(lost) and info["chunks_lost"] == 1
    assert info["losses"][0]["end"] == chunks[2].chunk_start_offset


def test_damaged_summary_is_not_trusted(recording, tmp_path):
    """A flipped bit in the summary (its statistics): the summary's CRC no longer
    matches, so it is not used; the data section still gives every message."""
    data = bytearray(recording.path.read_bytes())
    scan = ros_mcap.reader.Scan(recording.path)
    start = scan.summary_start
    scan.close()
    data[start + 40] ^= 0x01
    path = tmp_path / "bad_summary.mcap"
    path.write_bytes(bytes(data))
    info = ros_mcap.read_info(path)
    assert not info["complete"] and info["damaged"] and info["messages_lost"] == 0
    assert info["message_count"] == len(recording.messages)
    assert any("summary" in p and "CRC" in p for p in info["problems"])
    got = list(ros_mcap.iter_messages(path, on_problem=lambda _t: None))
    assert len(got) == len(recording.messages)


@pytest.mark.parametrize("summary", [True, False])
def test_any_flipped_bit_costs_at_most_its_chunk(recording, tmp_path, summary):
    """Every single-bit flip (random positions over the whole file): the messages
    read are the written ones (none altered, none invented), minus at most those of
    the one chunk the bit is in; whenever something is lost, info says so and counts
    it exactly. Without a summary too (schemas and channels are also written outside
    the chunks, so a lost chunk does not take them along)."""
    import random
    ref_data = recording.path.read_bytes()
    if not summary:
        ref_data = ref_data[:data_section_end(recording.path)]
    # The bytes as written (not re-serialized: rclpy leaves CDR padding uninitialised).
    ref = [(m.topic, m.log_time_ns, m.data) for m in ros_mcap.iter_messages(recording.path)]
    assert len(ref) == len(recording.messages)
    chunks = chunk_table(recording.path)
    rng = random.Random(12)
    path = tmp_path / "flip.mcap"
    for _ in range(200):
        at, bit = rng.randrange(len(ref_data)), rng.randrange(8)
        data = bytearray(ref_data)
        data[at] ^= 1 << bit
        path.write_bytes(bytes(data))
        got = [(m.topic, m.log_time_ns, m.data)
               for m in ros_mcap.iter_messages(path, on_problem=lambda _t: None)]
        hit = [c for c in chunks if c.chunk_start_offset <= at < c.chunk_start_offset
               + c.chunk_length]
        may_lose = set(in_chunk(recording, hit[0])) if hit else set()
        missing = [m for m in ref if m not in got]
        where = f"bit {bit} of byte {at}"
        assert all(m in ref for m in got), where                  # nothing invented
        assert all((tp, t) in may_lose for tp, t, _ in missing), where
        if missing:
            info = ros_mcap.read_info(path)
            assert not info["complete"] and info["messages_lost"] == len(missing), where


def test_channel_record_with_a_damaged_opcode_invents_no_message(recording, tmp_path):
    """Schemas and channels are also written outside the chunks, unprotected by a
    CRC: a channel record whose opcode bit flipped (4 -> 5) reads exactly like a
    message of that channel. It is recognised by its shape, read as the channel, and
    no message is invented (the player would have published its bytes)."""
    from ped_sim_ros.ros.mcap.format import OP_CHANNEL, record_head
    data = bytearray(recording.path.read_bytes())
    pos = 8
    while record_head(bytes(data[pos:pos + 9]))[0] != OP_CHANNEL:
        pos += 9 + record_head(bytes(data[pos:pos + 9]))[1]
    data[pos] ^= 0x01
    path = tmp_path / "channel_op.mcap"
    path.write_bytes(bytes(data))
    ref = [(m.topic, m.log_time_ns, m.data) for m in ros_mcap.iter_messages(recording.path)]
    got = [(m.topic, m.log_time_ns, m.data)
           for m in ros_mcap.iter_messages(path, on_problem=lambda _t: None)]
    assert got == ref
    info = ros_mcap.read_info(path)
    assert info["damaged"] and info["messages_lost"] == 0
    assert info["message_count"] == len(ref)
    assert any("channel record with a damaged opcode" in p for p in info["problems"])


def test_log_time_order_whatever_the_file_order(tmp_path):
    """Legal MCAP with log times out of order inside chunks and across them
    (overlapping chunks): iter_messages yields log-time order, equal times in file
    order; log_time_order=False gives the file order."""
    from mcap.writer import Writer
    path = tmp_path / "shuffled.mcap"
    times = [5, 3, 9, 1, 9, 4, 2, 8, 6, 0, 7, 3]          # written in this order
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=200)                        # a few messages per chunk
        w.start(profile="ros2", library="test")
        sid = w.register_schema("rosgraph_msgs/msg/Clock", "ros2msg",
                                ros_mcap.message_definition("rosgraph_msgs/msg/Clock").encode())
        cid = w.register_channel("/clock", "cdr", sid)
        for k, t in enumerate(times):
            w.add_message(cid, t * 100 * MS, serialize_message(clock(k)), t * 100 * MS)
        w.finish()
    assert len(chunk_table(path)) >= 3
    from rclpy.serialization import deserialize_message
    got = [(m.log_time_ns // (100 * MS), deserialize_message(m.data, Clock).clock.nanosec)
           for m in ros_mcap.iter_messages(path)]
    expected = sorted(((t, k * 0) for k, t in enumerate(times)))
    assert [t for t, _ in got] == [t for t, _ in expected]
    # Equal log times keep the file order: (3: k=1 then k=11), (9: k=2 then k=4).
    ks = [deserialize_message(m.data, Clock).clock.nanosec for m in ros_mcap.iter_messages(path)]
    order = sorted(range(len(times)), key=lambda k: (times[k], k))
    assert ks == [clock(k).clock.nanosec for k in order]
    in_file = [m.log_time_ns // (100 * MS)
               for m in ros_mcap.iter_messages(path, log_time_order=False)]
    assert in_file == times


def test_garbage_file_clear_error(tmp_path, capsys):
    path = tmp_path / "garbage.mcap"
    path.write_bytes(os.urandom(2000))
    with pytest.raises(McapReadError, match="not an MCAP file"):
        ros_mcap.read_info(path)
    with pytest.raises(McapReadError, match="not an MCAP file"):
        list(ros_mcap.iter_messages(path))
    assert ros_mcap.cmd_info(SimpleNamespace(file=str(path))) == 1
    assert "not an MCAP file" in capsys.readouterr().err
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(McapReadError, match="empty"):
        ros_mcap.read_info(empty)
    assert ros_mcap.cmd_info(SimpleNamespace(file=str(tmp_path / "missing.mcap"))) == 1


def test_unknown_schema_skipped_with_warning(tmp_path):
    from mcap.writer import Writer
    path = tmp_path / "mixed.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        good = w.register_schema("rosgraph_msgs/msg/Clock", "ros2msg",
                                 ros_mcap.message_definition("rosgraph_msgs/msg/Clock").encode())
        js = w.register_schema("Thing", "jsonschema", b"{}")
        alien = w.register_schema("alien_msgs/msg/Probe", "ros2msg", b"int32 x\n")
        c_good = w.register_channel("/clock", "cdr", good)
        c_js = w.register_channel("/json", "json", js)
        c_alien = w.register_channel("/probe", "cdr", alien)
        for k in range(3):
            w.add_message(c_good, k, serialize_message(clock(k)), k)
            w.add_message(c_js, k, b"{}", k)
            w.add_message(c_alien, k, b"\x00\x01\x00\x00\x05\x00\x00\x00", k)
        w.finish()
    with pytest.warns(McapReadWarning, match="/json"):
        got = list(ros_mcap.iter_messages(path))
    assert [m.topic for m in got] == ["/clock", "/probe"] * 3
    with pytest.warns(McapReadWarning, match="alien_msgs/msg/Probe"):
        got = list(ros_mcap.iter_messages(path, topics=["/clock", "/probe"],
                                         require_importable=True))
    assert [m.topic for m in got] == ["/clock"] * 3


# --------------------------------------------------------------------------- write errors

def one_line_error(exc_info) -> str:
    text = str(exc_info.value)
    assert text and "\n" not in text
    return text


def test_unwritable_path_clear_error(tmp_path):
    """Missing directory, a directory, a file as directory, a path that cannot be
    created: one McapWriteError line each, naming the path."""
    missing = tmp_path / "no" / "such" / "dir" / "x.mcap"
    with pytest.raises(McapWriteError, match="does not exist") as e:
        McapWriter(missing)
    assert str(missing) in one_line_error(e)
    with pytest.raises(McapWriteError, match="is a directory") as e:
        McapWriter(tmp_path)
    one_line_error(e)
    a_file = tmp_path / "plain"
    a_file.write_text("x")
    with pytest.raises(McapWriteError, match="is not a directory") as e:
        McapWriter(a_file / "x.mcap")
    one_line_error(e)
    with pytest.raises(McapWriteError, match="cannot open") as e:   # even root cannot
        McapWriter("/proc/ped_sim_test.mcap")
    one_line_error(e)
    if os.path.exists("/dev/full"):                       # ENOSPC on the first write
        with pytest.raises(McapWriteError, match="(?i)no space") as e:
            McapWriter("/dev/full", overwrite=True)
        one_line_error(e)
    with pytest.raises(ValueError, match="compression"):
        McapWriter(tmp_path / "x.mcap", compression="gzip")


def test_existing_file_and_inputs_are_never_overwritten(tmp_path):
    """An existing file is refused unless overwrite=True; an input of the run is
    refused even then (also through a symlink), and stays as it was."""
    old = tmp_path / "old.mcap"
    old.write_bytes(b"precious")
    with pytest.raises(McapWriteError, match="exists; refusing to overwrite") as e:
        McapWriter(old)
    assert str(old) in one_line_error(e) and old.read_bytes() == b"precious"
    with McapWriter(old, overwrite=True) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock", STREAM)
        w.write("/clock", serialize_message(clock(1)), 1)
    assert ros_mcap.read_info(old)["complete"]
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("name: x\n")
    link = tmp_path / "link.yaml"
    link.symlink_to(scenario)
    for target in (scenario, link, tmp_path / "." / "scenario.yaml"):
        with pytest.raises(McapWriteError, match="input of this run") as e:
            McapWriter(target, overwrite=True, inputs=[str(scenario)])
        one_line_error(e)
        assert scenario.read_text() == "name: x\n"


def test_write_api_errors(tmp_path):
    w = McapWriter(tmp_path / "x.mcap")
    with pytest.raises(KeyError, match="add_topic"):
        w.write("/nope", b"\x00\x01\x00\x00", 0)
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock", STREAM)
    with pytest.raises(ValueError, match="was added as"):
        w.add_topic("/clock", "geometry_msgs/msg/PoseArray", STREAM)
    with pytest.raises(ValueError, match="uint64"):
        w.write("/clock", serialize_message(clock(0)), -1)
    w.close()
    with pytest.raises(McapWriteError, match="closed"):
        w.write("/clock", serialize_message(clock(0)), 0)


DISK_FULL = textwrap.dedent("""
    import resource, signal, sys
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # EFBIG instead of being killed
    resource.setrlimit(resource.RLIMIT_FSIZE, (60000, 60000))
    from ped_sim_ros.ros.mcap import McapWriter, McapWriteError
    w = McapWriter(sys.argv[1], chunk_size=8192, compression="none")
    w.add_topic("/blob", "std_msgs/msg/String", None)
    blob = b"\\x00\\x01\\x00\\x00" + (1000).to_bytes(4, "little") + b"x" * 999 + b"\\x00"
    try:
        for k in range(1000):
            w.write("/blob", blob, k)
        w.close()
    except McapWriteError as exc:
        print("ERROR", exc)
        print("WRITTEN", w.counts["/blob"])
        sys.exit(3)
""")


def test_disk_full_mid_recording_never_looks_complete(tmp_path):
    """The file size limit (RLIMIT_FSIZE) stands in for a full disk: the writer must
    raise, and the file must read as a truncated prefix, not as a complete file."""
    path = tmp_path / "full.mcap"
    proc = subprocess.run([sys.executable, "-c", DISK_FULL, str(path)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert "cut back to its last complete chunk" in proc.stdout
    written = int(re.search(r"WRITTEN (\d+)", proc.stdout).group(1))
    info = ros_mcap.read_info(path)
    assert not info["complete"] and info["truncated"]
    # The readable prefix: every message of the complete chunks (8 per 8 KiB chunk),
    # at most those accepted before the error.
    assert 0 < info["message_count"] <= written
    with pytest.warns(McapReadWarning):
        got = list(ros_mcap.iter_messages(path))
    assert [m.log_time_ns for m in got] == list(range(len(got)))


# --------------------------------------------------------------------------- playback

def test_playback_order_holds_latched_until_start():
    """From 0.5 s on: the last map before it first (held), then everything on time."""
    def m(topic, t_ms):
        return ros_mcap.RecordedMessage(topic, "", b"", t_ms * MS, "")
    msgs = [m("/map", 0), m("/p", 100), m("/map", 200), m("/p", 500), m("/map", 600)]
    got = [(x.topic, x.log_time_ns // MS, held)
           for x, held in playback_order(msgs, 500 * MS, {"/map"})]
    assert got == [("/map", 200, True), ("/p", 500, False), ("/map", 600, False)]
    # Nothing from the start on: the held messages still come, at the end.
    got = [(x.topic, held) for x, held in playback_order(msgs[:3], 500 * MS, {"/map"})]
    assert got == [("/map", True)]


def test_timeline_and_topic_selection():
    line = Timeline(log_start=2 * 10**9, rate=2.0, wall_start=100.0)
    assert line.due(3 * 10**9) == 100.5                  # 1 s of log time at rate 2
    assert line.log_at(100.5) == 3 * 10**9
    assert start_log_time(10**9, 0.25) == 1_250_000_000
    recorded = ["/clock", "/map", "/peds"]
    assert select_topics(recorded, [], always="/clock") == (recorded, [])
    assert select_topics(recorded, ["peds", "/nope"], always="/clock") == \
        (["/clock", "/peds"], ["/nope"])


# --------------------------------------------------------------------------- bench

def test_bench_record_small_counts():
    res = bench_record(n_walkers=200, rate_hz=10, sim_seconds=2.0)
    assert res["messages_given"] == 40 and res["messages_in_file"] == 40
    assert res["drops"] == 0 and res["file_bytes"] > 0 and res["cpu_s"] > 0
