"""The numpy CDR encoders decode to the same values as rclpy's own messages.

Each encoder's bytes are decoded by rclpy (deserialize_message) and by an
independent pure-Python CDR reader (mcap_ros2, given the .msg definition text
the way rosbag2 stores it) and compared, value by value, with the inputs and
with the message built the ordinary rclpy way. Bytes are never compared:
rclpy leaves CDR padding uninitialised (DESIGN.md, "Facts"). The serialized
*length* is compared, since it is deterministic and shows that no field was
added or dropped.
"""
from __future__ import annotations

import array
import os
import re
import sys
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ped_sim_ros.ros import cdr

rclpy = pytest.importorskip("rclpy")
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Image, PointCloud2, PointField  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

SIZES = (0, 1, 7, 1000)
STAMP = (1_700_000_123, 456_789_012)


def rng(n):
    return np.random.default_rng(1000 + n)


# ----------------------------------------------------------------- message definitions

_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}


def _msg_file(pkg: str, name: str) -> str:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes + [sys.prefix]:
        path = os.path.join(prefix, "share", pkg, "msg", name + ".msg")
        if os.path.exists(path):
            return path
    raise FileNotFoundError(f"{pkg}/msg/{name}.msg")


def msg_definition(full_name: str) -> str:
    """The concatenated ros2msg definition (main type, then each dependency once)."""
    order, seen = [], set()

    def visit(pkg, name):
        if (pkg, name) in seen:
            return
        seen.add((pkg, name))
        with open(_msg_file(pkg, name)) as f:
            text = f.read()
        order.append((pkg, name, text))
        for line in text.splitlines():
            line = line.split("#", 1)[0].strip()
            if not line or "=" in line.split()[0] or "=" in line:
                continue
            typ = re.sub(r"\[.*\]$", "", line.split()[0])
            typ = re.sub(r"<=\d+$", "", typ)
            if typ in _PRIMITIVES:
                continue
            dep_pkg, dep_name = typ.split("/") if "/" in typ else (pkg, typ)
            visit(dep_pkg, dep_name)

    pkg, _, name = full_name.split("/")
    visit(pkg, name)
    parts = [order[0][2]]
    for dep_pkg, dep_name, text in order[1:]:
        parts.append("=" * 80 + f"\nMSG: {dep_pkg}/{dep_name}\n" + text)
    return "\n".join(parts)


def mcap_decode(full_name: str, data: bytes):
    from mcap_ros2._dynamic import generate_dynamic
    return generate_dynamic(full_name, msg_definition(full_name))[full_name](data)


def header(frame="map", stamp=STAMP):
    from std_msgs.msg import Header
    return Header(stamp=Time(sec=stamp[0], nanosec=stamp[1]), frame_id=frame)


def assert_same_length(ours: bytes, reference_msg) -> None:
    assert ours[:4] == b"\x00\x01\x00\x00", "XCDR1 little-endian encapsulation header"
    assert len(ours) == len(serialize_message(reference_msg))


# ----------------------------------------------------------------- PoseArray

def reference_pose_array(xy, yaw, frame="map", stamp=STAMP):
    msg = PoseArray(header=header(frame, stamp))
    qz, qw = np.sin(0.5 * yaw), np.cos(0.5 * yaw)
    msg.poses = [Pose(position=Point(x=float(x), y=float(y)),
                      orientation=Quaternion(x=0.0, y=0.0, z=float(z), w=float(w)))
                 for (x, y), z, w in zip(xy, qz, qw)]
    return msg


@pytest.mark.parametrize("n", SIZES)
def test_pose_array_matches_rclpy(n):
    r = rng(n)
    xy = r.uniform(-1e3, 1e3, (n, 2))
    yaw = r.uniform(-10, 10, n)                # beyond +-pi on purpose
    data = cdr.pose_array(STAMP, "map", xy, yaw)
    msg = deserialize_message(data, PoseArray)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == STAMP
    assert msg.header.frame_id == "map"
    assert len(msg.poses) == n
    got = np.array([[p.position.x, p.position.y, p.position.z, p.orientation.x,
                     p.orientation.y, p.orientation.z, p.orientation.w]
                    for p in msg.poses]).reshape(n, 7)
    np.testing.assert_array_equal(got[:, :2], xy)
    np.testing.assert_array_equal(got[:, 2:5], 0.0)
    # The quaternion is the rotation by yaw about z: its heading is yaw mod 2 pi.
    heading = 2 * np.arctan2(got[:, 5], got[:, 6])
    np.testing.assert_allclose(np.angle(np.exp(1j * (heading - yaw))), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(got[:, 3:], axis=1), 1.0, rtol=1e-15)
    ref = reference_pose_array(xy, yaw)
    assert msg == ref
    assert_same_length(data, ref)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(0, 12), data=st.data(),
       frame=st.text(st.characters(min_codepoint=1, max_codepoint=127), max_size=12),
       sec=st.integers(-2 ** 31, 2 ** 31 - 1), nsec=st.integers(0, 999_999_999))
def test_pose_array_any_finite_values(n, data, frame, sec, nsec):
    floats = st.floats(allow_nan=False, allow_infinity=False)
    xy = np.array(data.draw(st.lists(floats, min_size=2 * n, max_size=2 * n))).reshape(n, 2)
    yaw = np.array(data.draw(st.lists(st.floats(-1e6, 1e6), min_size=n, max_size=n)))
    out = cdr.pose_array((sec, nsec), frame, xy, yaw)
    ref = reference_pose_array(xy, yaw, frame, (sec, nsec))
    assert deserialize_message(out, PoseArray) == ref
    assert_same_length(out, ref)


@pytest.mark.parametrize("n", (0, 1, 7, 1000))
def test_pose_array_independent_decoder(n):
    r = rng(n)
    xy, yaw = r.normal(0, 30, (n, 2)), r.uniform(-np.pi, np.pi, n)
    m = mcap_decode("geometry_msgs/msg/PoseArray", cdr.pose_array(STAMP, "odom", xy, yaw))
    assert m.header.frame_id == "odom"
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == STAMP
    got = np.array([[p.position.x, p.position.y, p.position.z,
                     p.orientation.z, p.orientation.w] for p in m.poses]).reshape(n, 5)
    np.testing.assert_array_equal(got[:, :2], xy)
    np.testing.assert_array_equal(got[:, 2], 0.0)
    np.testing.assert_array_equal(got[:, 3], np.sin(0.5 * yaw))
    np.testing.assert_array_equal(got[:, 4], np.cos(0.5 * yaw))


# ----------------------------------------------------------------- PointCloud2

_PF_NUMPY = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


def read_points_numpy(msg) -> np.ndarray:
    """A generic reader that, like sensor_msgs_py.read_points, trusts only the fields."""
    assert not msg.is_bigendian
    dt = np.dtype({"names": [f.name for f in msg.fields],
                   "formats": ["<" + _PF_NUMPY[f.datatype] for f in msg.fields],
                   "offsets": [f.offset for f in msg.fields], "itemsize": msg.point_step})
    return np.frombuffer(bytes(msg.data), dt, count=msg.width * msg.height)


def reference_pointcloud2(xy, vxy, ids):
    n = len(xy)
    rec = np.zeros((n, 6), "<f4")
    rec[:, 0:2], rec[:, 3:5] = xy, vxy
    rec.view("<u4")[:, 5] = ids
    fields = [PointField(name=nm, offset=o, datatype=d, count=c)
              for nm, o, d, c in (("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1),
                                  ("vx", 12, 7, 1), ("vy", 16, 7, 1), ("id", 20, 6, 1))]
    return PointCloud2(header=header(), height=1, width=n, fields=fields,
                       is_bigendian=False, point_step=24, row_step=24 * n,
                       data=array.array("B", rec.tobytes()), is_dense=True)


@pytest.mark.parametrize("n", SIZES)
def test_pointcloud2_matches_rclpy(n):
    r = rng(n)
    xy, vxy = r.uniform(-100, 100, (n, 2)), r.normal(0, 1.3, (n, 2))
    ids = r.choice(2 ** 32, n, replace=False)
    data = cdr.pointcloud2(STAMP, "map", xy, vxy, ids)
    msg = deserialize_message(data, PointCloud2)
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, n, 24, 24 * n)
    assert msg.is_dense and not msg.is_bigendian
    # A Nav2 costmap obstacle layer iterates float32 fields named x, y, z.
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields[:3]] == [
        ("x", 0, PointField.FLOAT32, 1), ("y", 4, PointField.FLOAT32, 1),
        ("z", 8, PointField.FLOAT32, 1)]
    pts = read_points_numpy(msg)
    np.testing.assert_array_equal(pts["x"], xy[:, 0].astype(np.float32))
    np.testing.assert_array_equal(pts["y"], xy[:, 1].astype(np.float32))
    np.testing.assert_array_equal(pts["z"], 0.0)
    np.testing.assert_array_equal(pts["vx"], vxy[:, 0].astype(np.float32))
    np.testing.assert_array_equal(pts["vy"], vxy[:, 1].astype(np.float32))
    np.testing.assert_array_equal(pts["id"], ids)
    ref = reference_pointcloud2(xy, vxy, ids)
    assert msg == ref
    assert_same_length(data, ref)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 10), data=st.data())
def test_pointcloud2_any_float32_values(n, data):
    f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
    xy = np.array(data.draw(st.lists(f32, min_size=2 * n, max_size=2 * n)), float).reshape(n, 2)
    vxy = np.array(data.draw(st.lists(f32, min_size=2 * n, max_size=2 * n)), float).reshape(n, 2)
    ids = np.array(data.draw(st.lists(st.integers(0, 2 ** 32 - 1), min_size=n, max_size=n)),
                   np.int64)
    msg = deserialize_message(cdr.pointcloud2(STAMP, "map", xy, vxy, ids), PointCloud2)
    assert msg == reference_pointcloud2(xy, vxy, ids)


@pytest.mark.parametrize("n", (0, 1, 7, 1000))
def test_pointcloud2_independent_decoder(n):
    r = rng(n)
    xy, vxy, ids = r.normal(0, 30, (n, 2)), r.normal(0, 1, (n, 2)), np.arange(n) * 3
    m = mcap_decode("sensor_msgs/msg/PointCloud2", cdr.pointcloud2(STAMP, "map", xy, vxy, ids))
    assert (m.height, m.width, m.point_step, m.is_dense) == (1, n, 24, True)
    assert [(f.name, f.offset, f.datatype) for f in m.fields] == [
        (nm, o, d) for nm, o, d, _ in cdr.POINTCLOUD2_FIELDS]
    pts = np.frombuffer(bytes(m.data), "<f4").reshape(n, 6)
    np.testing.assert_array_equal(pts[:, 0:2], xy.astype(np.float32))
    np.testing.assert_array_equal(pts[:, 3:5], vxy.astype(np.float32))
    np.testing.assert_array_equal(pts.view("<u4")[:, 5], ids)


def test_pointcloud2_sensor_msgs_py_read_points():
    pc2 = pytest.importorskip("sensor_msgs_py.point_cloud2")
    r = rng(7)
    xy, vxy, ids = r.normal(size=(7, 2)), r.normal(size=(7, 2)), np.arange(7)
    msg = deserialize_message(cdr.pointcloud2(STAMP, "map", xy, vxy, ids), PointCloud2)
    pts = pc2.read_points(msg, field_names=("x", "y", "z", "id"))
    np.testing.assert_array_equal(pts["x"], xy[:, 0].astype(np.float32))
    np.testing.assert_array_equal(pts["id"], ids)


# ----------------------------------------------------------------- OccupancyGrid

def reference_grid(res, w, h, origin, data, load):
    msg = OccupancyGrid(header=header())
    msg.info.map_load_time = Time(sec=load[0], nanosec=load[1])
    msg.info.resolution = float(np.float32(res))
    msg.info.width, msg.info.height = w, h
    msg.info.origin.position.x, msg.info.origin.position.y = map(float, origin)
    msg.info.origin.orientation.w = 1.0
    msg.data = array.array("b", data.astype(np.int8).tobytes())
    return msg


@pytest.mark.parametrize("shape", [(0, 0), (1, 1), (7, 3), (40, 25)])
def test_occupancy_grid_matches_rclpy(shape):
    h, w = shape
    r = rng(h * 100 + w)
    grid = r.integers(-1, 101, shape).astype(np.int8)
    origin = r.normal(0, 10, 2)
    data = cdr.occupancy_grid(STAMP, "map", 0.1, w, h, origin, grid, map_load_time=(5, 6))
    msg = deserialize_message(data, OccupancyGrid)
    assert (msg.info.width, msg.info.height) == (w, h)
    assert msg.info.resolution == pytest.approx(0.1, rel=1e-7)   # float32 on the wire
    assert (msg.info.map_load_time.sec, msg.info.map_load_time.nanosec) == (5, 6)
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == tuple(origin)
    # Row-major from the bottom row: cell (row, col) is data[row * width + col].
    np.testing.assert_array_equal(np.array(msg.data, np.int8).reshape(h, w), grid)
    ref = reference_grid(0.1, w, h, origin, grid, (5, 6))
    assert msg == ref
    assert_same_length(data, ref)
    m = mcap_decode("nav_msgs/msg/OccupancyGrid", data)
    np.testing.assert_array_equal(np.array(m.data, np.int8).reshape(h, w), grid)
    assert m.info.origin.orientation.w == 1.0 and m.info.width == w


def test_occupancy_grid_load_time_defaults_to_stamp():
    msg = deserialize_message(cdr.occupancy_grid(STAMP, "map", 0.5, 2, 1, (0, 0),
                                                 np.array([[0, 100]], np.int8)), OccupancyGrid)
    assert (msg.info.map_load_time.sec, msg.info.map_load_time.nanosec) == STAMP


# ----------------------------------------------------------------- Image, Clock, fallback

@pytest.mark.parametrize("shape", [(0, 0), (1, 1), (7, 5), (64, 48)])
def test_image_32fc1_matches_rclpy(shape):
    h, w = shape
    field = rng(h + w).normal(0, 5, shape).astype(np.float32)
    data = cdr.image_32fc1(STAMP, "map", field)
    msg = deserialize_message(data, Image)
    assert (msg.height, msg.width, msg.encoding, msg.is_bigendian, msg.step) == (
        h, w, "32FC1", 0, 4 * w)
    np.testing.assert_array_equal(np.frombuffer(bytes(msg.data), "<f4").reshape(h, w), field)
    ref = Image(header=header(), height=h, width=w, encoding="32FC1", is_bigendian=0,
                step=4 * w, data=array.array("B", field.tobytes()))
    assert msg == ref
    assert_same_length(data, ref)
    m = mcap_decode("sensor_msgs/msg/Image", data)
    assert m.encoding == "32FC1" and m.step == 4 * w


@pytest.mark.parametrize("sec,nsec", [(0, 0), (1, 999_999_999), (2 ** 31 - 1, 5)])
def test_clock(sec, nsec):
    data = cdr.clock(sec, nsec)
    ref = Clock(clock=Time(sec=sec, nanosec=nsec))
    assert deserialize_message(data, Clock) == ref
    assert_same_length(data, ref)


def test_serialize_fallback_round_trips():
    ref = reference_pose_array(np.ones((3, 2)), np.zeros(3))
    assert deserialize_message(cdr.serialize(ref), PoseArray) == ref


# ----------------------------------------------------------------- MarkerArray

def reference_markers(frame, ns, xy, vxy, ids, rgba, deleted, scale, width):
    out = MarkerArray()
    for (x, y), (vx, vy), i, c in zip(xy, vxy, ids, rgba):
        m = Marker(header=header(frame), ns=ns, id=int(i), type=Marker.ARROW,
                   action=Marker.ADD)
        m.pose.position.x, m.pose.position.y = float(x), float(y)
        half = 0.5 * np.arctan2(vy, vx)
        m.pose.orientation.z, m.pose.orientation.w = float(np.sin(half)), float(np.cos(half))
        m.scale.x = max(cdr.MIN_ARROW_LENGTH, scale * float(np.hypot(vx, vy)))
        m.scale.y = m.scale.z = width
        m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in c)
        out.markers.append(m)
    for i in deleted:
        m = Marker(header=header(frame), ns=ns, id=int(i), type=Marker.ARROW,
                   action=Marker.DELETE)
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = cdr.MIN_ARROW_LENGTH, width, width
        out.markers.append(m)
    return out


@pytest.mark.parametrize("n", SIZES)
def test_marker_array_matches_rclpy(n):
    r = rng(n)
    xy, vxy = r.uniform(-50, 50, (n, 2)), r.normal(0, 1.3, (n, 2))
    vxy[: n // 3] = 0.0                                  # standing walkers: shortest arrow
    ids = r.choice(2 ** 31 - 1, n, replace=False)
    rgba = r.uniform(0, 1, (n, 4)).astype(np.float32)
    deleted = [3, 99, 2 ** 31 - 1][: min(n, 3)]
    data = cdr.marker_array_arrows(STAMP, "map", "walkers", xy, vxy, ids, rgba, deleted,
                                   scale=0.8, width=0.12)
    msg = deserialize_message(data, MarkerArray)
    assert len(msg.markers) == n + len(deleted)
    assert [m.id for m in msg.markers] == list(ids) + deleted
    assert [m.action for m in msg.markers] == [Marker.ADD] * n + [Marker.DELETE] * len(deleted)
    assert all(m.ns == "walkers" and m.header.frame_id == "map" and m.type == Marker.ARROW
               for m in msg.markers)
    lengths = np.array([m.scale.x for m in msg.markers[:n]])
    np.testing.assert_allclose(lengths, np.maximum(0.1, 0.8 * np.hypot(*vxy.T)), rtol=1e-15)
    ref = reference_markers("map", "walkers", xy, vxy, ids, rgba, deleted, 0.8, 0.12)
    assert msg == ref
    assert_same_length(data, ref)


@settings(max_examples=60, deadline=None)
@given(frame=st.text(st.characters(min_codepoint=1, max_codepoint=127), max_size=17),
       ns=st.text(st.characters(min_codepoint=1, max_codepoint=127), max_size=17),
       n=st.integers(0, 4), n_deleted=st.integers(0, 3))
def test_marker_layout_for_any_frame_and_ns_length(frame, ns, n, n_deleted):
    # The record layout depends on the string lengths (padding before the
    # float64 pose); every residue of len(frame_id) and len(ns) mod 8 occurs here.
    r = np.random.default_rng(len(frame) * 31 + len(ns))
    xy, vxy = r.normal(size=(n, 2)), r.normal(size=(n, 2))
    rgba = r.uniform(size=(n, 4)).astype(np.float32)
    ids, deleted = np.arange(n) + 10, list(range(n_deleted))
    data = cdr.marker_array_arrows(STAMP, frame, ns, xy, vxy, ids, rgba, deleted)
    ref = reference_markers(frame, ns, xy, vxy, ids, rgba, deleted, 1.0, 0.1)
    assert deserialize_message(data, MarkerArray) == ref
    assert_same_length(data, ref)


@pytest.mark.parametrize("n", [0, 1, 7])
def test_marker_lifetime_and_delete_all_match_rclpy(n):
    """A lifetime on every marker, and a DELETEALL first when asked (a reset)."""
    r = rng(n)
    xy, vxy = r.normal(size=(n, 2)), r.normal(size=(n, 2))
    rgba = r.uniform(size=(n, 4)).astype(np.float32)
    ids = np.arange(n) + 3
    data = cdr.marker_array_arrows(STAMP, "map", "pedestrians", xy, vxy, ids, rgba, [1],
                                   lifetime=(0, 250_000_000), delete_all=True)
    ref = reference_markers("map", "pedestrians", xy, vxy, ids, rgba, [1], 1.0, 0.1)
    first = Marker(header=header("map"), ns="pedestrians", id=0, type=Marker.ARROW,
                   action=Marker.DELETEALL)
    first.pose.orientation.w = 1.0
    first.scale.x, first.scale.y, first.scale.z = cdr.MIN_ARROW_LENGTH, 0.1, 0.1
    ref.markers.insert(0, first)
    for m in ref.markers:
        m.lifetime.sec, m.lifetime.nanosec = 0, 250_000_000
    msg = deserialize_message(data, MarkerArray)
    assert msg == ref
    assert [m.action for m in msg.markers] == [Marker.DELETEALL] + [Marker.ADD] * n + [
        Marker.DELETE]
    assert_same_length(data, ref)
    with pytest.raises(ValueError, match="lifetime nanosec"):
        cdr.marker_array_arrows(STAMP, "map", "w", xy, vxy, ids, rgba, lifetime=(0, 10**9))


def test_marker_array_independent_decoder():
    r = rng(5)
    xy, vxy = r.normal(size=(5, 2)), r.normal(size=(5, 2))
    rgba = r.uniform(size=(5, 4)).astype(np.float32)
    data = cdr.marker_array_arrows(STAMP, "map_x", "flow_a", xy, vxy, np.arange(5), rgba, [9])
    m = mcap_decode("visualization_msgs/msg/MarkerArray", data)
    assert [k.id for k in m.markers] == [0, 1, 2, 3, 4, 9]
    assert [k.ns for k in m.markers] == ["flow_a"] * 6
    assert m.markers[-1].action == Marker.DELETE
    got = np.array([[k.pose.position.x, k.pose.position.y] for k in m.markers[:5]])
    np.testing.assert_array_equal(got, xy)
    np.testing.assert_array_equal([[k.color.r, k.color.g, k.color.b, k.color.a]
                                   for k in m.markers[:5]], rgba)
    assert m.markers[0].mesh_file.filename == "" and m.markers[0].text == ""


# ----------------------------------------------------------------- bad input

def _good():
    r = rng(3)
    return dict(xy=r.normal(size=(3, 2)), vxy=r.normal(size=(3, 2)), yaw=r.normal(size=3),
                ids=np.arange(3), rgba=np.full((3, 4), 0.5, np.float32))


ENCODERS = {
    "pose_array": lambda a: cdr.pose_array(STAMP, "map", a["xy"], a["yaw"]),
    "pointcloud2": lambda a: cdr.pointcloud2(STAMP, "map", a["xy"], a["vxy"], a["ids"]),
    "marker_array": lambda a: cdr.marker_array_arrows(STAMP, "map", "w", a["xy"], a["vxy"],
                                                      a["ids"], a["rgba"], []),
}


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("encoder,array_name", [
    ("pose_array", "xy"), ("pose_array", "yaw"), ("pointcloud2", "xy"),
    ("pointcloud2", "vxy"), ("marker_array", "xy"), ("marker_array", "vxy"),
    ("marker_array", "rgba")])
def test_non_finite_input_is_refused_naming_the_array(encoder, array_name, bad):
    args = _good()
    args[array_name] = args[array_name].copy()
    args[array_name].flat[-1] = bad
    with pytest.raises(ValueError, match=rf"^{array_name} has a non-finite value"):
        ENCODERS[encoder](args)


@pytest.mark.parametrize("call,match", [
    (lambda: cdr.occupancy_grid(STAMP, "map", 0.1, 1, 1, (np.nan, 0), np.zeros((1, 1))),
     "origin_xy has a non-finite"),
    (lambda: cdr.occupancy_grid(STAMP, "map", np.inf, 1, 1, (0, 0), np.zeros((1, 1), int)),
     "resolution must be positive and finite"),
    (lambda: cdr.occupancy_grid(STAMP, "map", 0.1, 2, 1, (0, 0), np.zeros((1, 1), int)),
     r"data must have shape \(height, width\)"),
    (lambda: cdr.occupancy_grid(STAMP, "map", 0.1, 1, 1, (0, 0), np.full((1, 1), 101)),
     "data must be -1 .unknown. or 0..100"),
    (lambda: cdr.occupancy_grid(STAMP, "map", 0.1, 1, 1, (0, 0), np.full((1, 1), 0.5)),
     "data must be integers"),
    (lambda: cdr.image_32fc1(STAMP, "map", np.array([[1.0, np.nan]], np.float32)),
     "field has a non-finite"),
    (lambda: cdr.image_32fc1(STAMP, "map", np.array([[1e39]])), "field has values beyond"),
    (lambda: cdr.pointcloud2(STAMP, "map", [[1e39, 0]], [[0, 0]], [1]), "xy has values beyond"),
    (lambda: cdr.pointcloud2(STAMP, "map", [[0, 0]], [[0, 0]], [-1]), r"ids must lie in"),
    (lambda: cdr.pointcloud2(STAMP, "map", [[0, 0]], [[0, 0]], [0.5]), "ids must be integers"),
    (lambda: cdr.pose_array(STAMP, "mäp", [[0, 0]], [0]), "frame_id must be ASCII"),
    (lambda: cdr.pose_array(STAMP, "a\0b", [[0, 0]], [0]), "frame_id must not contain NUL"),
    (lambda: cdr.pose_array(STAMP, "map", [[0, 0, 0]], [0]), r"xy must have shape \(N, 2\)"),
    (lambda: cdr.pose_array(STAMP, "map", [[0, 0]], [0, 1]), r"yaw must have shape \(1,\)"),
    (lambda: cdr.pose_array((1, 10 ** 9), "map", [[0, 0]], [0]), "stamp nanosec"),
    (lambda: cdr.pose_array((1.5, 0), "map", [[0, 0]], [0]), "stamp must be two integers"),
    (lambda: cdr.clock(2 ** 31, 0), "clock sec must fit int32"),
    (lambda: cdr.marker_array_arrows(STAMP, "map", "ñ", [[0, 0]], [[0, 0]], [1],
                                     [[1, 1, 1, 1]], []), "ns must be ASCII"),
    (lambda: cdr.marker_array_arrows(STAMP, "map", "w", [[0, 0]], [[0, 0]], [2 ** 31],
                                     [[1, 1, 1, 1]], []), "ids must lie in"),
    (lambda: cdr.marker_array_arrows(STAMP, "map", "w", [[0, 0]], [[0, 0]], [1],
                                     [[1, 1, 1, 2]], []), r"rgba must lie in \[0, 1\]"),
    (lambda: cdr.marker_array_arrows(STAMP, "map", "w", [[0, 0]], [[0, 0]], [1],
                                     [[1, 1, 1, 1]], [], scale=np.nan), "scale must be"),
])
def test_bad_input_is_refused_with_reason(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_stamp_accepts_builtin_time():
    msg = deserialize_message(cdr.pose_array(Time(sec=3, nanosec=4), "map", np.zeros((1, 2)),
                                             [0.0]), PoseArray)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 4)


# ----------------------------------------------------------------- real publish

@pytest.fixture(scope="module")
def ros_node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("test_cdr", context=ctx)
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)


def _publish_until_received(node, executor, typ, topic, data, timeout=10.0):
    """Publish ``data`` (bytes) until the subscriber's callback fires; return its message."""
    got = []
    pub = node.create_publisher(typ, topic, 10)
    sub = node.create_subscription(typ, topic, got.append, 10)
    try:
        deadline = time.monotonic() + timeout
        while not got and time.monotonic() < deadline:
            if pub.get_subscription_count():
                pub.publish(data)
            executor.spin_once(timeout_sec=0.05)
        assert got, f"no {typ.__name__} received on {topic} within {timeout} s"
        return got[0]
    finally:
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)


@pytest.mark.ros
def test_published_bytes_arrive_as_equal_messages(ros_node):
    node, executor = ros_node
    r = rng(1000)
    n = 1000
    xy, vxy, yaw = r.normal(0, 20, (n, 2)), r.normal(0, 1, (n, 2)), r.uniform(-3, 3, n)
    ids = np.arange(n) + 7
    got = _publish_until_received(node, executor, PoseArray, "cdr_test/poses",
                                  cdr.pose_array(STAMP, "map", xy, yaw))
    assert isinstance(got, PoseArray) and got == reference_pose_array(xy, yaw)
    got = _publish_until_received(node, executor, PointCloud2, "cdr_test/cloud",
                                  cdr.pointcloud2(STAMP, "map", xy, vxy, ids))
    assert got == reference_pointcloud2(xy, vxy, ids)
    grid = r.integers(0, 101, (30, 20)).astype(np.int8)
    got = _publish_until_received(node, executor, OccupancyGrid, "cdr_test/grid",
                                  cdr.occupancy_grid(STAMP, "map", 0.25, 20, 30, (1, 2), grid,
                                                     map_load_time=STAMP))
    assert got == reference_grid(0.25, 20, 30, (1, 2), grid, STAMP)


@pytest.mark.ros
def test_publish_needs_bytes_not_bytearray(ros_node):
    # Documented caveat: rclpy 7.1 publishes serialized data only for ``bytes``.
    node, _ = ros_node
    pub = node.create_publisher(Clock, "cdr_test/clock", 10)
    try:
        pub.publish(cdr.clock(1, 2))
        with pytest.raises(TypeError):
            pub.publish(bytearray(cdr.clock(1, 2)))
    finally:
        node.destroy_publisher(pub)
