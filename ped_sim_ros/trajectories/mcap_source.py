"""Our MCAP recordings as a ``Trajectories`` table, with the ``mcap`` package and numpy
only (no rclpy, no message classes).

What is read
------------
The simulation node publishes each frame twice from one snapshot (ros/sim_node.py
``publish_frame``, ros/publishing.py ``frame``): ``pedestrians`` (geometry_msgs/PoseArray, the walkers in the
order of the cloud, heading as a rotation about z) and ``pedestrians_cloud``
(sensor_msgs/PointCloud2, one point per walker with float32 fields x y z vx vy and a
uint32 ``id``: ros/cdr.py ``POINTCLOUD2_FIELDS``). Rows come from the cloud: its ids,
its x and y. The orientation is the PoseArray's yaw of the message with the same
header stamp (the sim's heading: velocity, or desired direction when standing); when
that message is missing, the heading of the cloud's (vx, vy).

Both are decoded from their CDR bytes (XCDR1 little endian, the layout ros/cdr.py
writes and rmw_fastrtps uses: alignment relative to the payload after the 4-byte
encapsulation header). The cloud's fields are found by name in its ``fields`` table,
so clouds of other producers with extra or reordered fields read as well.

Times and frames
----------------
A frame's time is the message's header stamp (sim time; the MCAP log_time is the
recorder's clock, which is wall time for ``recorder_node``). Several messages with one
stamp (the node republishes while paused, e.g. during set-up) count once: the last one
wins. The frame interval is the shortest interval between stamps; every stamp must lie
on that grid (within 1 % of an interval), frame = round((stamp - first) / interval),
so a rate that is not a multiple of the step leaves frames without rows rather than
misplaced times. Stamps going backwards (a reset) are an error: export the part you
want with ``start``/``end`` (sim seconds).

Geometry and periodicity come from the scenario (``scenario=`` a Scenario or a path,
or ``world=``); without one, the walkable area is the extent of the recorded
``map`` (nav_msgs/OccupancyGrid) if there is one, else the positions' bounding box
grown by 0.5 m, and that choice is kept in the table's notes. A periodic corridor is
only known from the scenario: pass it, or the wrapped tracks are written as they are.

Damaged files: a recording without a summary is read record by record; one cut short
yields the frames before the cut (a ``McapTruncatedWarning`` says where).
"""
from __future__ import annotations

import math
import struct
import warnings
from pathlib import Path

import numpy as np

from .table import Polygon, Trajectories, TrajectoryError

CLOUD_TYPE = "sensor_msgs/msg/PointCloud2"
POSES_TYPE = "geometry_msgs/msg/PoseArray"
MAP_TYPE = "nav_msgs/msg/OccupancyGrid"
CLOUD_SUFFIX = "pedestrians_cloud"
#: sensor_msgs/PointField datatypes -> little-endian numpy dtypes
_PF_DTYPES = {1: "<i1", 2: "<u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}
_GRID_TOL = 0.01            # stamps must lie within 1 % of a frame interval of the grid
BBOX_MARGIN = 0.5           # m around the positions when there is no geometry at all


class McapTruncatedWarning(UserWarning):
    """The recording ends early; the frames before the damage were read."""


# --------------------------------------------------------------------------- CDR
class _Cdr:
    """Reader of one plain-CDR little-endian message (primitives aligned to their size,
    relative to the byte after the encapsulation header)."""

    __slots__ = ("buf", "pos", "what")

    def __init__(self, data, what: str):
        b = memoryview(data).cast("B")
        if len(b) < 4:
            raise TrajectoryError(f"{what}: expected a CDR message, got {len(b)} bytes")
        if bytes(b[:2]) != b"\x00\x01":
            raise TrajectoryError(f"{what}: expected little-endian plain CDR (00 01), got "
                                  f"encapsulation {bytes(b[:2]).hex(' ')}")
        self.buf = b[4:]
        self.pos = 0
        self.what = what

    def _take(self, fmt: str, size: int):
        self.pos += -self.pos % size
        end = self.pos + struct.calcsize("<" + fmt)
        if end > len(self.buf):
            raise TrajectoryError(f"{self.what}: message ends at byte {len(self.buf)}, "
                                  f"expected at least {end}")
        out = struct.unpack_from("<" + fmt, self.buf, self.pos)
        self.pos = end
        return out

    def u8(self) -> int:
        return self._take("B", 1)[0]

    def u32(self) -> int:
        return self._take("I", 4)[0]

    def stamp_ns(self) -> int:
        sec, nsec = self._take("iI", 4)
        return sec * 1_000_000_000 + nsec

    def string(self) -> str:
        n = self.u32()
        raw = self.block(n)
        return bytes(raw[:-1] if n and raw[-1] == 0 else raw).decode("utf-8", "replace")

    def block(self, n: int, align: int = 1) -> memoryview:
        if n and align > 1:
            self.pos += -self.pos % align
        end = self.pos + n
        if end > len(self.buf):
            raise TrajectoryError(f"{self.what}: message ends at byte {len(self.buf)}, "
                                  f"expected at least {end}")
        out = self.buf[self.pos:end]
        self.pos = end
        return out

    def header(self) -> int:
        ns = self.stamp_ns()
        self.string()                           # frame_id
        return ns


def decode_cloud(data, what: str = "PointCloud2") -> tuple[int, dict]:
    """(stamp ns, {field name: array (N,)}) of a sensor_msgs/PointCloud2 message."""
    r = _Cdr(data, what)
    stamp = r.header()
    height, width = r.u32(), r.u32()
    fields = {}
    for _ in range(r.u32()):
        name = r.string()
        offset = r.u32()
        datatype = r.u8()
        count = r.u32()
        fields[name] = (offset, datatype, count)
    bigendian = r.u8()
    point_step, row_step = r.u32(), r.u32()
    n_bytes = r.u32()
    raw = r.block(n_bytes)
    if bigendian:
        raise TrajectoryError(f"{what}: expected a little-endian cloud, got is_bigendian")
    n = height * width
    if n and (row_step != point_step * width or n_bytes < n * point_step):
        raise TrajectoryError(f"{what}: expected {n} points of {point_step} bytes in rows "
                              f"of {point_step * width}, got row_step {row_step} and "
                              f"{n_bytes} bytes")
    out = {}
    for name, (offset, datatype, count) in fields.items():
        if count != 1 or datatype not in _PF_DTYPES:
            continue
        dt = np.dtype(_PF_DTYPES[datatype])
        if offset + dt.itemsize > point_step:
            raise TrajectoryError(f"{what}: field {name}: offset {offset} beyond the point "
                                  f"step {point_step}")
        if n == 0:
            out[name] = np.zeros(0, dt)
            continue
        view = np.ndarray((n,), dtype=dt, buffer=raw, offset=offset, strides=(point_step,))
        out[name] = view.copy()
    return stamp, out


def decode_pose_array(data, what: str = "PoseArray") -> tuple[int, np.ndarray, np.ndarray]:
    """(stamp ns, positions (N, 2), yaw (N,)) of a geometry_msgs/PoseArray message; yaw
    of the quaternion (x, y, z, w) about z, atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))."""
    r = _Cdr(data, what)
    stamp = r.header()
    n = r.u32()
    poses = np.frombuffer(r.block(56 * n, 8), dtype="<f8").reshape(n, 7)
    qx, qy, qz, qw = poses[:, 3], poses[:, 4], poses[:, 5], poses[:, 6]
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return stamp, poses[:, :2].copy(), yaw


def decode_map_extent(data, what: str = "OccupancyGrid") -> tuple:
    """(xmin, ymin, xmax, ymax) of a nav_msgs/OccupancyGrid (origin + size * resolution;
    the origin's rotation is ignored, as the simulator refuses rotated maps)."""
    r = _Cdr(data, what)
    r.header()
    r.stamp_ns()                                # info.map_load_time
    res = r._take("f", 4)[0]
    width, height = r.u32(), r.u32()
    ox, oy = r._take("2d", 8)
    return (ox, oy, ox + width * res, oy + height * res)


# --------------------------------------------------------------------------- reading
def _iter_records(path: Path):
    """(schema name, topic, data) of every message in file order. A file whose summary
    cannot be read (cut short, no footer) is streamed from the start; what precedes
    damage is yielded, then a ``McapTruncatedWarning``."""
    from mcap.reader import NonSeekingReader, SeekingReader
    count = 0
    with open(path, "rb") as f:
        for streaming in (False, True):
            f.seek(0)
            try:
                reader = NonSeekingReader(f) if streaming else SeekingReader(f)
                for schema, channel, message in reader.iter_messages(log_time_order=False):
                    count += 1
                    yield (schema.name if schema is not None else ""), channel.topic, \
                        message.data
                return
            except TrajectoryError:
                raise
            except Exception as e:  # the mcap package's errors, EOF, struct errors
                if count == 0 and not streaming:
                    continue        # no usable summary: read it record by record
                if count == 0:
                    raise TrajectoryError(f"{path}: not a readable MCAP recording "
                                          f"({type(e).__name__}: {e})") from None
                warnings.warn(f"{path}: recording damaged or cut short after {count} "
                              f"messages ({type(e).__name__}: {e}); using what came before",
                              McapTruncatedWarning, stacklevel=3)
                return


def read_mcap(path, scenario=None, world=None, cloud_topic: str | None = None,
              poses_topic: str | None = None, every: int = 1, start: float | None = None,
              end: float | None = None, frame_rate: float | None = None) -> Trajectories:
    """The pedestrians of a recording as a table (module docstring). ``every``: keep
    every k-th frame, or ``frame_rate``: keep every round(recorded rate / frame_rate)-th
    (at least every frame); ``start``/``end``: sim-time window in s (inclusive)."""
    p = Path(path)
    if not p.is_file():
        raise TrajectoryError(f"{path}: expected an MCAP recording, got no such file")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or \
            not 1 <= every <= 100_000:
        raise TrajectoryError(f"every: expected an integer in 1..100000, got {every!r}")
    if frame_rate is not None and not (isinstance(frame_rate, (int, float)) and
                                       math.isfinite(frame_rate) and frame_rate > 0):
        raise TrajectoryError(f"frame_rate: expected a number > 0 frames/s, got {frame_rate!r}")
    for name, v in (("start", start), ("end", end)):
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise TrajectoryError(f"{name}: expected a finite time in s, got {v!r}")
    if scenario is not None:
        if isinstance(scenario, (str, Path)):
            from ped_sim_ros.scenario import load_scenario
            scenario = load_scenario(str(scenario))
        world = scenario.world
    clouds: dict[int, tuple] = {}           # stamp -> (index, fields)
    poses: dict[int, np.ndarray] = {}       # stamp -> yaw
    last_stamp = None
    extent = None
    seen_clouds = set()
    for schema, topic, data in _iter_records(p):
        if schema == CLOUD_TYPE:
            if cloud_topic is None and not topic.endswith(CLOUD_SUFFIX):
                continue
            if cloud_topic is not None and topic != cloud_topic:
                continue
            seen_clouds.add(topic)
            if len(seen_clouds) > 1:
                raise TrajectoryError(f"{path}: several pedestrian clouds "
                                      f"({', '.join(sorted(seen_clouds))}): pass cloud_topic")
            stamp, fields = decode_cloud(data, f"{path}: {topic}")
            if last_stamp is not None and stamp < last_stamp:
                raise TrajectoryError(f"{path}: {topic}: stamps go backwards ({stamp / 1e9:.3f} s "
                                      f"after {last_stamp / 1e9:.3f} s, a reset?): pass start/end")
            last_stamp = stamp
            clouds[stamp] = fields
        elif schema == POSES_TYPE:
            if poses_topic is not None and topic != poses_topic:
                continue
            if poses_topic is None and not topic.endswith(CLOUD_SUFFIX[:-len("_cloud")]):
                continue
            stamp, _, yaw = decode_pose_array(data, f"{path}: {topic}")
            poses[stamp] = (topic, yaw)
        elif schema == MAP_TYPE and topic.endswith("map") and extent is None:
            extent = decode_map_extent(data, f"{path}: {topic}")
    if not clouds:
        raise TrajectoryError(f"{path}: expected {CLOUD_TYPE} messages on "
                              f"{cloud_topic or '<ns>/' + CLOUD_SUFFIX}, got none")
    cloud_name = next(iter(seen_clouds))
    want_poses = poses_topic or cloud_name[:-len("_cloud")]
    stamps = np.array(sorted(clouds), dtype=np.int64)
    lo = -math.inf if start is None else start * 1e9
    hi = math.inf if end is None else end * 1e9
    stamps = stamps[(stamps >= lo - 0.5) & (stamps <= hi + 0.5)]
    if len(stamps) < 2:
        raise TrajectoryError(f"{path}: {cloud_name}: expected at least 2 frames (in the "
                              f"window), got {len(stamps)}")
    step = int(np.diff(stamps).min())
    rel = (stamps - stamps[0]) / step
    frames = np.round(rel).astype(np.int64)
    off = np.abs(rel - frames)
    if off.max() > _GRID_TOL:
        k = int(np.argmax(off))
        raise TrajectoryError(f"{path}: {cloud_name}: stamp {stamps[k] / 1e9:.6f} s is off the "
                              f"frame grid of {step / 1e9:g} s by {off[k]:.2f} intervals")
    if frame_rate is not None:
        every = max(1, int(round(1e9 / step / frame_rate)))
    keep = frames % every == 0
    stamps, frames = stamps[keep], frames[keep] // every
    parts = {"frame": [], "id": [], "x": [], "y": [], "orientation": []}
    from_velocity = 0
    for s, f in zip(stamps.tolist(), frames.tolist()):
        c = clouds[s]
        for need in ("x", "y", "id"):
            if need not in c:
                raise TrajectoryError(f"{path}: {cloud_name}: expected a field {need!r}, got "
                                      f"fields {', '.join(c) or 'none'}")
        n = len(c["id"])
        pose = poses.get(s)
        if pose is not None and pose[0] == want_poses and len(pose[1]) == n:
            yaw = pose[1]
        else:
            from_velocity += 1
            vx, vy = c.get("vx", np.zeros(n)), c.get("vy", np.zeros(n))
            yaw = np.arctan2(np.asarray(vy, float), np.asarray(vx, float))
        parts["frame"].append(np.full(n, f, np.int64))
        parts["id"].append(c["id"].astype(np.int64))
        parts["x"].append(c["x"].astype(np.float64))
        parts["y"].append(c["y"].astype(np.float64))
        parts["orientation"].append(yaw)
    cols = {k: np.concatenate(v) for k, v in parts.items()}
    notes = {"cloud_topic": cloud_name, "frames_oriented_from_velocity": str(from_velocity)}
    pts = np.column_stack([cols["x"], cols["y"]])
    area, periodic = None, None
    if world is not None:
        from .geometry import area_of_world
        area = area_of_world(world, pts, what=f"{path}: world")
        notes["geometry"] = "scenario world"
        if world.periodic_x:
            periodic = (float(world.bounds[0]), float(world.bounds[2] - world.bounds[0]))
    elif len(pts):
        if extent is not None and _covers(extent, pts):
            area, notes["geometry"] = Polygon.rect(*extent), "map extent"
        else:
            lo_, hi_ = pts.min(0) - BBOX_MARGIN, pts.max(0) + BBOX_MARGIN
            area = Polygon.rect(lo_[0], lo_[1], hi_[0], hi_[1])
            notes["geometry"] = "bounding box of the positions + 0.5 m"
    frame_dt = step * every / 1e9
    return Trajectories(frame=cols["frame"], id=cols["id"], x=cols["x"], y=cols["y"],
                        orientation=cols["orientation"], frame_rate=1.0 / frame_dt,
                        t0=stamps[0] / 1e9, area=area, periodic_x=periodic,
                        source=str(path), notes=notes)


def _covers(extent, pts) -> bool:
    x0, y0, x1, y1 = extent
    return bool(x1 > x0 and y1 > y0 and pts[:, 0].min() >= x0 and pts[:, 0].max() <= x1
                and pts[:, 1].min() >= y0 and pts[:, 1].max() <= y1)
