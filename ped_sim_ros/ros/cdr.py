"""Fast CDR encoders: numpy arrays straight to serialized ROS 2 messages.

Why: publishing a crowd the ordinary rclpy way builds one ``Pose`` (plus its
``Point`` and ``Quaternion``) per walker in Python and then converts each back
to C, which costs milliseconds per thousand walkers. Here a message is laid out
once per call as a handful of small header fields and one numpy block for the
per-walker data, so the cost is a few vectorised copies whatever N is, and no
Python object is made per walker (DESIGN.md, "Publishing large crowds").

Wire format: XCDR1 ("plain CDR") little endian, as rmw_fastrtps_cpp uses: a
4-byte encapsulation header ``00 01 00 00`` (CDR_LE), then the payload, every
primitive aligned to its own size (8 at most) *relative to the first payload
byte*, strings as ``uint32 length-including-NUL`` + bytes + NUL, sequences as
``uint32 count`` + elements, no trailing padding. The output decodes to the same
values as ``rclpy.serialization.serialize_message`` of the equivalent message
(the padding bytes differ: rclpy leaves them uninitialised, these encoders zero
them), which test/test_cdr.py checks with rclpy's own deserializer and with an
independent reader (mcap_ros2).

Publishing: ``rclpy.publisher.Publisher.publish(msg)`` on rclpy 7.1.x (Jazzy)
accepts ``bytes`` and hands them to ``rcl_publish_serialized_message``
(``publish_raw``); checked in rclpy/publisher.py and by the loopback test in
test/test_cdr.py. It must be ``bytes`` exactly (not ``bytearray`` or
``memoryview``), which is what every encoder here returns::

    pub = node.create_publisher(PoseArray, "pedestrians", 10)
    pub.publish(cdr.pose_array((sec, nanosec), "map", xy, yaw))

Subscribers receive ordinary deserialized messages; the serialized bytes are
also what an MCAP ``cdr`` message record holds, so the recorder can write them
as they are.

Validation: every float input must be finite (a NaN or inf never reaches the
wire, ``ValueError`` naming the array and the first bad index), float32 fields
must fit a float32, ids must fit their integer type, frame ids and marker
namespaces must be ASCII without NUL. The caller (the node) decides what to do
with the error.

Encoders need only numpy; ``rclpy`` is imported lazily by :func:`serialize`. The
benchmark against rclpy message objects is ped_sim_ros/bench/publish.py.
"""
from __future__ import annotations

import math
import operator
import struct
from typing import Any, Iterable

import numpy as np

__all__ = [
    "pose_array", "pointcloud2", "occupancy_grid", "image_32fc1", "clock",
    "marker_array_arrows", "serialize", "POINTCLOUD2_FIELDS",
    "MIN_ARROW_LENGTH",
]

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"

_F32_MAX = float(np.finfo(np.float32).max)
_INT32 = (-(2 ** 31), 2 ** 31 - 1)
_UINT32 = (0, 2 ** 32 - 1)

# sensor_msgs/PointField datatypes.
_PF_UINT32 = 6
_PF_FLOAT32 = 7
#: PointCloud2 fields as (name, offset, datatype, count): x, y, z first as float32
#: so that a Nav2 costmap obstacle layer (and any PCL consumer) reads it as is.
POINTCLOUD2_FIELDS = (
    ("x", 0, _PF_FLOAT32, 1),
    ("y", 4, _PF_FLOAT32, 1),
    ("z", 8, _PF_FLOAT32, 1),
    ("vx", 12, _PF_FLOAT32, 1),
    ("vy", 16, _PF_FLOAT32, 1),
    ("id", 20, _PF_UINT32, 1),
)
_POINT_STEP = 24

# visualization_msgs/Marker constants.
_MARKER_ARROW = 0
_MARKER_ADD = 0
_MARKER_DELETE = 2
_MARKER_DELETEALL = 3
#: Shortest arrow drawn for a walker (m), so that a standing walker stays visible.
MIN_ARROW_LENGTH = 0.1


# --------------------------------------------------------------------------- validation

def _check_finite(name: str, a: np.ndarray) -> None:
    """Raise ValueError if any element of ``a`` is NaN or infinite.

    Fast path: the sum of finite numbers is finite unless it overflows, and a
    NaN or inf anywhere makes it non-finite; only then is each element looked at.
    """
    if a.size == 0 or math.isfinite(float(np.add.reduce(a, axis=None))):
        return
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name} has a non-finite value {a[idx]!r} at index {idx} "
            f"({int(bad.sum())} in all); expected finite numbers")


def _check_float32(name: str, a: np.ndarray) -> None:
    """Finite and within float32 range (the field on the wire is float32)."""
    _check_finite(name, a)
    if a.size and (float(a.max()) > _F32_MAX or float(a.min()) < -_F32_MAX):
        raise ValueError(f"{name} has values beyond the float32 range (|x| > {_F32_MAX:.3g})")


def _floats(name: str, value: Any, shape: tuple, dtype=np.float64) -> np.ndarray:
    """``value`` as a C-contiguous float array of ``shape`` (-1 = any length), finite."""
    a = np.asarray(value)
    if a.dtype.kind not in "fiub":
        raise ValueError(f"{name} must be numeric, got dtype {a.dtype}")
    if a.ndim != len(shape) or any(s not in (-1, d) for s, d in zip(shape, a.shape)):
        want = "(" + ", ".join("N" if s == -1 else str(s) for s in shape)
        want += ",)" if len(shape) == 1 else ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if np.dtype(dtype) == np.float32 and a.dtype != np.float32:
        _check_float32(name, np.asarray(a, dtype=np.float64))   # before the cast can overflow
    a = np.ascontiguousarray(a, dtype=dtype)
    _check_finite(name, a)
    return a


def _ints(name: str, value: Any, n: int, bounds: tuple[int, int]) -> np.ndarray:
    """``value`` as an int64 array of length ``n`` within ``bounds`` (inclusive)."""
    a = np.asarray(value)
    if a.size == 0:
        a = a.astype(np.int64)
    if a.dtype.kind not in "iu":
        raise ValueError(f"{name} must be integers, got dtype {a.dtype}")
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    if n and (int(a.min()) < bounds[0] or int(a.max()) > bounds[1]):
        raise ValueError(f"{name} must lie in [{bounds[0]}, {bounds[1]}], "
                         f"got [{int(a.min())}, {int(a.max())}]")
    return a.astype(np.int64, copy=False)


def _ascii(name: str, text: Any) -> bytes:
    if not isinstance(text, str):
        raise ValueError(f"{name} must be a str, got {type(text).__name__}")
    try:
        raw = text.encode("ascii")
    except UnicodeEncodeError:
        raise ValueError(f"{name} must be ASCII, got {text!r}") from None
    if b"\0" in raw:
        raise ValueError(f"{name} must not contain NUL characters, got {text!r}")
    return raw


def _stamp(value: Any, name: str = "stamp") -> tuple[int, int]:
    """(sec, nanosec) from a pair or from anything with ``.sec`` and ``.nanosec``."""
    if hasattr(value, "sec") and hasattr(value, "nanosec"):
        sec, nsec = value.sec, value.nanosec
    else:
        try:
            sec, nsec = value
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be (sec, nanosec), got {value!r}") from None
    try:
        sec, nsec = operator.index(sec), operator.index(nsec)
    except TypeError:
        raise ValueError(f"{name} must be two integers (sec, nanosec), got {value!r}") from None
    if not _INT32[0] <= sec <= _INT32[1]:
        raise ValueError(f"{name} sec must fit int32, got {sec}")
    if not 0 <= nsec < 1_000_000_000:
        raise ValueError(f"{name} nanosec must be in [0, 1e9), got {nsec}")
    return sec, nsec


def _real(name: str, value: Any, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0.0):
        raise ValueError(f"{name} must be {'positive and ' if positive else ''}finite, got {v!r}")
    return v


# --------------------------------------------------------------------------- layout

class _Layout:
    """Plans one CDR payload: small fields packed now, big blocks reserved for numpy.

    Offsets are relative to the payload start (the byte after the encapsulation
    header), which is what CDR alignment is relative to. :meth:`build` returns
    the whole message as a zeroed uint8 array whose *payload* starts at an
    8-byte aligned address, so that float64 views of 8-aligned blocks are
    aligned in memory too.
    """

    __slots__ = ("pos", "chunks")

    def __init__(self, start: int = 0) -> None:
        self.pos = start
        self.chunks: list[tuple[int, bytes]] = []

    def align(self, n: int) -> None:
        self.pos += -self.pos % n

    def put(self, fmt: str, *values) -> int:
        """Pack primitives of one kind (``fmt`` is a struct code, e.g. 'iI' or '7d')."""
        self.align(struct.calcsize("<" + fmt.lstrip("0123456789")[0]))
        off = self.pos
        data = struct.pack("<" + fmt, *values)
        self.chunks.append((off, data))
        self.pos += len(data)
        return off

    def string(self, raw: bytes) -> None:
        self.put("I", len(raw) + 1)
        self.chunks.append((self.pos, raw + b"\0"))
        self.pos += len(raw) + 1

    def header(self, stamp: tuple[int, int], frame: bytes) -> None:
        """std_msgs/Header: builtin_interfaces/Time stamp, string frame_id."""
        self.put("iI", *stamp)
        self.string(frame)

    def reserve(self, nbytes: int, align: int) -> int:
        """Room for ``nbytes`` of array data; an empty sequence is not aligned
        (as Fast CDR does: no element, no padding before it)."""
        if nbytes:
            self.align(align)
        off = self.pos
        self.pos += nbytes
        return off

    def template(self, start: int) -> np.ndarray:
        """The packed bytes from ``start`` to the end, as uint8 (for record templates)."""
        out = np.zeros(self.pos - start, np.uint8)
        for off, data in self.chunks:
            out[off - start:off - start + len(data)] = np.frombuffer(data, np.uint8)
        return out

    def build(self) -> tuple[np.ndarray, np.ndarray]:
        """(message incl. encapsulation header, payload view into it)."""
        base = np.zeros(self.pos + 12, np.uint8)
        shift = 4 - base.ctypes.data % 8
        msg = base[shift % 8:shift % 8 + 4 + self.pos]
        msg[:4] = (0, 1, 0, 0)
        payload = msg[4:]
        for off, data in self.chunks:
            payload[off:off + len(data)] = np.frombuffer(data, np.uint8)
        return msg, payload


def _block(payload: np.ndarray, off: int, nbytes: int, dtype, shape) -> np.ndarray:
    return payload[off:off + nbytes].view(dtype).reshape(shape)


# --------------------------------------------------------------------------- encoders

def pose_array(stamp, frame_id: str, xy, yaw) -> bytes:
    """geometry_msgs/PoseArray of N walkers: position (x, y, 0), heading as a quaternion.

    The orientation is the rotation by ``yaw`` about z: q = (0, 0, sin(yaw/2), cos(yaw/2)).
    """
    stamp = _stamp(stamp)
    frame = _ascii("frame_id", frame_id)
    xy = _floats("xy", xy, (-1, 2))
    n = xy.shape[0]
    yaw = _floats("yaw", yaw, (n,))
    lay = _Layout()
    lay.header(stamp, frame)
    lay.put("I", n)
    off = lay.reserve(56 * n, 8)
    msg, payload = lay.build()
    poses = _block(payload, off, 56 * n, "<f8", (n, 7))
    poses[:, 0:2] = xy                      # position.z and orientation.x, .y stay 0
    half = 0.5 * yaw
    np.sin(half, out=poses[:, 5])
    np.cos(half, out=poses[:, 6])
    return msg.tobytes()


def pointcloud2(stamp, frame_id: str, xy, vxy, ids) -> bytes:
    """sensor_msgs/PointCloud2, one point per walker: x, y, z, vx, vy (float32), id (uint32).

    height 1, width N, point_step 24, row_step 24 N, little endian, is_dense
    true (no invalid points: inputs are checked finite). z = 0.
    """
    stamp = _stamp(stamp)
    frame = _ascii("frame_id", frame_id)
    xy = _floats("xy", xy, (-1, 2))
    n = xy.shape[0]
    vxy = _floats("vxy", vxy, (n, 2))
    _check_float32("xy", xy)
    _check_float32("vxy", vxy)
    ids = _ints("ids", ids, n, _UINT32)
    lay = _Layout()
    lay.header(stamp, frame)
    lay.put("II", 1, n)                     # height, width
    lay.put("I", len(POINTCLOUD2_FIELDS))
    for name, offset, datatype, count in POINTCLOUD2_FIELDS:
        lay.string(name.encode())
        lay.put("I", offset)
        lay.put("B", datatype)
        lay.put("I", count)
    lay.put("B", 0)                         # is_bigendian
    lay.put("II", _POINT_STEP, _POINT_STEP * n)
    lay.put("I", _POINT_STEP * n)           # data length
    off = lay.reserve(_POINT_STEP * n, 1)
    lay.put("B", 1)                         # is_dense
    msg, payload = lay.build()
    rec = _block(payload, off, _POINT_STEP * n, "<f4", (n, 6))
    rec[:, 0:2] = xy                        # z stays 0
    rec[:, 3:5] = vxy
    rec.view("<u4")[:, 5] = ids
    return msg.tobytes()


def occupancy_grid(stamp, frame_id: str, resolution: float, width: int, height: int,
                   origin_xy, data, map_load_time=None) -> bytes:
    """nav_msgs/OccupancyGrid; ``data[row, col]`` with row 0 at the bottom (origin side).

    Values are occupancy in percent, 0..100, or -1 for unknown (nav_msgs). The
    origin is the real-world pose of cell (0, 0)'s corner, orientation identity.
    ``map_load_time`` defaults to ``stamp``.
    """
    stamp = _stamp(stamp)
    load = stamp if map_load_time is None else _stamp(map_load_time, "map_load_time")
    frame = _ascii("frame_id", frame_id)
    res = _real("resolution", resolution, positive=True)
    if res > _F32_MAX:
        raise ValueError(f"resolution must fit float32, got {res!r}")
    try:
        width, height = operator.index(width), operator.index(height)
    except TypeError:
        raise ValueError(f"width and height must be integers, got {width!r}, {height!r}") from None
    if not (0 <= width <= _UINT32[1] and 0 <= height <= _UINT32[1]):
        raise ValueError(f"width and height must be non-negative uint32, got {width}, {height}")
    origin = _floats("origin_xy", origin_xy, (2,))
    grid = np.asarray(data)
    if grid.shape != (height, width):
        raise ValueError(f"data must have shape (height, width) = ({height}, {width}), "
                         f"got {grid.shape}")
    if grid.dtype.kind not in "iu":
        raise ValueError(f"data must be integers (int8 occupancy), got dtype {grid.dtype}")
    if grid.size and (int(grid.min()) < -1 or int(grid.max()) > 100):
        raise ValueError(f"data must be -1 (unknown) or 0..100, got "
                         f"[{int(grid.min())}, {int(grid.max())}]")
    grid = np.ascontiguousarray(grid, dtype=np.int8)
    lay = _Layout()
    lay.header(stamp, frame)
    lay.put("iI", *load)                    # info.map_load_time
    lay.put("f", res)
    lay.put("II", width, height)
    lay.put("7d", origin[0], origin[1], 0.0, 0.0, 0.0, 0.0, 1.0)
    lay.put("I", grid.size)
    off = lay.reserve(grid.size, 1)
    msg, payload = lay.build()
    payload[off:off + grid.size] = grid.reshape(-1).view(np.uint8)
    return msg.tobytes()


def image_32fc1(stamp, frame_id: str, field) -> bytes:
    """sensor_msgs/Image of a float32 field (H, W): encoding 32FC1, little endian, step 4 W."""
    stamp = _stamp(stamp)
    frame = _ascii("frame_id", frame_id)
    img = _floats("field", field, (-1, -1), np.float32)
    h, w = img.shape
    lay = _Layout()
    lay.header(stamp, frame)
    lay.put("II", h, w)
    lay.string(b"32FC1")
    lay.put("B", 0)                         # is_bigendian
    lay.put("I", 4 * w)                     # step
    lay.put("I", 4 * h * w)
    off = lay.reserve(4 * h * w, 1)
    msg, payload = lay.build()
    _block(payload, off, 4 * h * w, "<f4", (h, w))[:] = img
    return msg.tobytes()


def clock(sec: int, nanosec: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return ENCAPSULATION_CDR_LE + struct.pack("<iI", *_stamp((sec, nanosec), "clock"))


def _marker_record(start: int, stamp, frame: bytes, ns: bytes, lifetime=(0, 0)):
    """Layout of one visualization_msgs/Marker starting at payload offset ``start``.

    Returns (template uint8 bytes of the record, structured dtype of its
    per-walker fields with offsets relative to the record start). Field order
    as in Jazzy's Marker.msg (read from share/visualization_msgs/msg):
    header, ns, id, type, action, pose, scale, color, lifetime, frame_locked,
    points[], colors[], texture_resource, texture (sensor_msgs/CompressedImage:
    header, format, data[]), uv_coordinates[], text, mesh_resource,
    mesh_file (filename, data[]), mesh_use_embedded_materials.
    """
    lay = _Layout(start)
    lay.header(stamp, frame)
    lay.string(ns)
    o_id = lay.put("i", 0)
    lay.put("i", _MARKER_ARROW)
    o_action = lay.put("i", _MARKER_ADD)
    o_pose = lay.reserve(56, 8)
    o_scale = lay.reserve(24, 8)
    o_color = lay.reserve(16, 4)
    lay.put("iI", *lifetime)                # lifetime (0 = forever)
    lay.put("B", 0)                         # frame_locked
    lay.put("I", 0)                         # points[]
    lay.put("I", 0)                         # colors[]
    lay.string(b"")                         # texture_resource
    lay.header((0, 0), b"")                 # texture.header
    lay.string(b"")                         # texture.format
    lay.put("I", 0)                         # texture.data[]
    lay.put("I", 0)                         # uv_coordinates[]
    lay.string(b"")                         # text
    lay.string(b"")                         # mesh_resource
    lay.string(b"")                         # mesh_file.filename
    lay.put("I", 0)                         # mesh_file.data[]
    lay.put("B", 0)                         # mesh_use_embedded_materials
    tmpl = lay.template(start)
    fields = np.dtype({
        "names": ["id", "action", "pose", "scale", "color"],
        "formats": ["<i4", "<i4", ("<f8", (7,)), ("<f8", (3,)), ("<f4", (4,))],
        "offsets": [o - start for o in (o_id, o_action, o_pose, o_scale, o_color)],
        "itemsize": len(tmpl),
    })
    return tmpl, fields


def _marker_stride(stamp, frame: bytes, ns: bytes, lifetime=(0, 0)):
    """Layout of the Marker records of a MarkerArray: (template, dtype, stride).

    The first record starts at payload offset 4 (after the uint32 count of
    markers[]). A record's padding depends only on its start offset mod 8 (it
    contains float64s), so records share one layout iff each next record starts
    at the same residue. They do, whatever the lengths of frame_id and ns: the
    pose starts 8-aligned, and everything after it (scale, color, lifetime,
    flags, empty strings and sequences) has a fixed size and at most 4-byte
    alignment, so the next start (end aligned to 4) has a fixed residue mod 8;
    for Jazzy's Marker it is 4 again. That is checked here (a change of the
    message definition would raise, not corrupt), and test_cdr.py decodes
    arrays for many frame_id and ns lengths.
    """
    tmpl, fields = _marker_record(4, stamp, frame, ns, lifetime)
    stride = len(tmpl) + (-(4 + len(tmpl)) % 4)
    if stride % 8:
        raise RuntimeError("Marker records would alternate between two CDR layouts; "
                           "the encoder assumes one (Marker.msg changed?)")
    return tmpl, fields, stride


def marker_array_arrows(stamp, frame_id: str, ns: str, xy, vxy, ids, rgba,
                        deleted_ids: Iterable[int] = (), scale: float = 1.0,
                        width: float = 0.1, lifetime=(0, 0),
                        delete_all: bool = False) -> bytes:
    """visualization_msgs/MarkerArray: one ARROW per walker, one DELETE per removed id.

    With ``delete_all`` the array starts with one DELETEALL marker (id 0, in ``ns``),
    which RViz applies before the markers after it.

    Walker k: id = ids[k] (stable, so RViz moves the same arrow), action ADD,
    pose at (x, y, 0) turned to the heading of its velocity (atan2(vy, vx); 0
    when standing), scale = (max(MIN_ARROW_LENGTH, scale * |v|), width, width)
    with ``scale`` in seconds (the arrow shows where the walker is ``scale``
    seconds ahead), colour rgba[k] in [0, 1]. Then, for each id in
    ``deleted_ids``, a DELETE marker in the same namespace. ``lifetime`` (sec,
    nanosec) of every marker, (0, 0) = until replaced (RViz counts it in wall time
    from the marker's arrival); frame_locked false, every other field empty.
    """
    stamp = _stamp(stamp)
    frame = _ascii("frame_id", frame_id)
    ns_raw = _ascii("ns", ns)
    xy = _floats("xy", xy, (-1, 2))
    n = xy.shape[0]
    vxy = _floats("vxy", vxy, (n, 2))
    ids = _ints("ids", ids, n, _INT32)
    rgba = _floats("rgba", rgba, (n, 4), np.float32)
    if n and (float(rgba.min()) < 0.0 or float(rgba.max()) > 1.0):
        raise ValueError("rgba must lie in [0, 1]")
    deleted = np.asarray(list(deleted_ids) if not isinstance(deleted_ids, np.ndarray)
                         else deleted_ids)
    deleted = _ints("deleted_ids", deleted.reshape(-1), deleted.size, _INT32)
    scale = _real("scale", scale)
    if scale < 0.0:
        raise ValueError(f"scale must be >= 0 (seconds of travel per arrow), got {scale}")
    width = _real("width", width, positive=True)
    lifetime = _stamp(lifetime, "lifetime")
    k = 1 if delete_all else 0
    m = k + n + deleted.size

    # Per-marker values: the DELETEALL, arrows, then deletions.
    all_ids = np.concatenate([np.zeros(k, np.int64), ids, deleted]).astype(np.int32)
    action = np.full(m, _MARKER_DELETE, np.int32)
    action[:k] = _MARKER_DELETEALL
    action[k:k + n] = _MARKER_ADD
    pose = np.zeros((m, 7))
    pose[:, 6] = 1.0
    pose[k:k + n, 0:2] = xy
    half = 0.5 * np.arctan2(vxy[:, 1], vxy[:, 0])
    pose[k:k + n, 5] = np.sin(half)
    pose[k:k + n, 6] = np.cos(half)
    scl = np.full((m, 3), width)
    scl[:, 0] = MIN_ARROW_LENGTH
    scl[k:k + n, 0] = np.maximum(MIN_ARROW_LENGTH, scale * np.hypot(vxy[:, 0], vxy[:, 1]))
    _check_finite("arrow length (scale * speed)", scl)
    color = np.zeros((m, 4), np.float32)
    color[k:k + n] = rgba

    tmpl, fields, stride = _marker_stride(stamp, frame, ns_raw, lifetime)
    lay = _Layout()
    lay.put("I", m)
    lay.pos = 4 + stride * (m - 1) + len(tmpl) if m else 4
    msg, payload = lay.build()
    if m:
        rows = np.ndarray((m, len(tmpl)), np.uint8, buffer=payload, offset=4,
                          strides=(stride, 1))
        rows[:] = tmpl
        rec = np.ndarray((m,), fields, buffer=payload, offset=4, strides=(stride,))
        rec["id"] = all_ids
        rec["action"] = action
        rec["pose"] = pose
        rec["scale"] = scl
        rec["color"] = color
    return msg.tobytes()


def serialize(msg) -> bytes:
    """Any other message: rclpy's own serializer (CDR, same wire format)."""
    from rclpy.serialization import serialize_message
    return serialize_message(msg)
