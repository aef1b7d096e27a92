"""What the simulation node sends: its topics as CDR bytes, and the replies that carry
geometry.

Large crowds go out as CDR bytes built from numpy (ros/cdr.py), never as one Python
object per walker; with a tap (``ped-sim run --record``) every message is also handed
to it, and topics are then published even without subscribers, so that the recording
is complete. Every header is stamped with sim time and the node's ``frame_id``.

* a frame: ``pedestrians`` (PoseArray, orientation = heading), ``pedestrians_cloud``
  (PointCloud2: x, y, z, vx, vy, id), ``pedestrian_markers`` (one arrow per walker,
  id = walker id, colour = flow, DELETE for walkers removed since the last frame),
  all three in ascending walker id (ros/engines.py), so index k is the same walker
  in each; markers live for a few publish periods of wall time
  (:func:`marker_lifetime`: a crashed node's walkers vanish from RViz) and are sent
  again while the node is paused (:meth:`Publishing.keep_markers`); a reset sends one
  DELETEALL;
* ``clock``; the latched ``map`` and ``trail_potential`` (OccupancyGrid 0..100: a
  late transient-local subscriber such as Nav2's StaticLayer gets the last one; both
  are published whether or not anyone subscribes), ``trail_potential_raw`` (Image
  32FC1, V_tr itself, volatile); ``/diagnostics`` (ros/diagnostics.py);
* the replies of ``spawn_walker`` (the walker's expected path, nav_msgs/Path) and
  ``get_map``.

A NaN never reaches a message: a walker whose state is not finite is removed (and
logged) before the frame is encoded.
"""
from __future__ import annotations

import math
import time
from collections import defaultdict

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, PointCloud2
from visualization_msgs.msg import MarkerArray

from ..core.lattice import occupancy_from_field
from . import cdr
from . import services as sv
from .engines import LatticeEngine

#: Colours of flows 0..9 (matplotlib tab10), rgba in [0, 1]; flow k uses k mod 10.
PALETTE = np.array([
    (0.122, 0.467, 0.706, 1.0), (1.000, 0.498, 0.055, 1.0), (0.173, 0.627, 0.173, 1.0),
    (0.839, 0.153, 0.157, 1.0), (0.580, 0.404, 0.741, 1.0), (0.549, 0.337, 0.294, 1.0),
    (0.890, 0.467, 0.761, 1.0), (0.498, 0.498, 0.498, 1.0), (0.737, 0.741, 0.133, 1.0),
    (0.090, 0.745, 0.812, 1.0)], np.float32)

MSG_TYPE_NAMES = {
    PoseArray: "geometry_msgs/msg/PoseArray", PointCloud2: "sensor_msgs/msg/PointCloud2",
    MarkerArray: "visualization_msgs/msg/MarkerArray", OccupancyGrid: "nav_msgs/msg/OccupancyGrid",
    Clock: "rosgraph_msgs/msg/Clock", Image: "sensor_msgs/msg/Image",
    DiagnosticArray: "diagnostic_msgs/msg/DiagnosticArray",
}
#: QoS of every topic but ``map`` and ``trail_potential``.
QOS = QoSProfile(depth=10)
#: QoS of ``map`` and ``trail_potential``: a late subscriber still gets the last one.
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
#: Markers live this many publish periods (of wall time, as RViz counts) ...
MARKER_LIFETIME_PERIODS = 5
#: ... but at least this long, s: RViz drops expired markers once per rendered frame
#: (~30 per s), so a lifetime shorter than a few of those would make arrows flicker.
MARKER_LIFETIME_MIN_S = 0.25
#: ... and at most this long, s (a very slow real-time factor).
MARKER_LIFETIME_MAX_S = 3600.0


def marker_lifetime(rate: float, rtf: float, achieved: float = math.nan) -> float:
    """Lifetime of the walkers' markers, wall s: MARKER_LIFETIME_PERIODS frames apart
    in wall time (a frame every 1/``rate`` s of sim time, sim time running at the
    requested factor ``rtf`` or, if lower or ``rtf`` is 0, the ``achieved`` one),
    within [MARKER_LIFETIME_MIN_S, MARKER_LIFETIME_MAX_S]."""
    speeds = [r for r in (rtf, achieved) if math.isfinite(r) and r > 0]
    wall_period = (1.0 / rate) / (min(speeds) if speeds else 1.0)
    return min(max(MARKER_LIFETIME_PERIODS * wall_period, MARKER_LIFETIME_MIN_S),
               MARKER_LIFETIME_MAX_S)


def duration(seconds: float) -> tuple[int, int]:
    """(sec, nanosec) of a duration >= 0."""
    ns = int(round(seconds * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


#: Namespace of the walkers' markers.
MARKER_NS = "pedestrians"


def stamp(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a time in ns."""
    return ns // 1_000_000_000, ns % 1_000_000_000


class Publishing:
    """The publishers of ``node`` and what goes out on them. ``tap``: optional
    callable(topic, type_name, qos, data, time_ns) called with every message;
    ``stats``: the node's counters (frames, publish_s, lost_nonfinite)."""

    def __init__(self, node, frame_id: str, tap, stats: dict):
        self.node = node
        self.frame_id = frame_id
        self.tap = tap
        self.stats = stats
        #: messages published per topic
        self.published = defaultdict(int)
        #: something changed since the last frame (a paused node publishes one then)
        self.stale = True
        self._qos = {}
        self._deleted: list[np.ndarray] = []
        #: the last marker array sent: (publisher, bytes, wall time, lifetime s)
        self._markers = None

    def publisher(self, msg_type, topic: str, qos: QoSProfile):
        pub = self.node.create_publisher(msg_type, topic, qos)
        self._qos[pub.topic_name] = qos
        return pub

    def wanted(self, pub) -> bool:
        return self.tap is not None or pub.get_subscription_count() > 0

    def _emit(self, pub, msg_type, data: bytes, time_ns: int) -> None:
        pub.publish(data)
        self.published[pub.topic_name] += 1
        if self.tap is not None:
            self.tap(pub.topic_name, MSG_TYPE_NAMES[msg_type], self._qos[pub.topic_name], data,
                     time_ns)

    def clock(self, pub, ns: int) -> None:
        if self.wanted(pub):
            self._emit(pub, Clock, cdr.clock(*stamp(ns)), ns)

    def frame(self, engine, ns: int, poses, cloud, markers, marker_scale: float,
              marker_lifetime: float = 0.0):
        """The current state of ``engine`` (ros/engines.py) on ``poses``, ``cloud`` and
        (unless None) ``markers``, whose markers live ``marker_lifetime`` wall s (0:
        until replaced); returns what was sent: (ids, positions, velocities), in
        ascending id."""
        t0 = time.perf_counter()
        ids, xy, vel, flow, yaw, lost = engine.snapshot()
        if len(lost):
            self.stats["lost_nonfinite"] += len(lost)
            self.node.get_logger().error(f"removed {len(lost)} walkers with a non-finite "
                                         f"state (ids {list(lost[:10])}): physics diverged?")
        gone = engine.drain_removed()
        if len(gone):
            self._deleted.append(gone)
        st = stamp(ns)
        frame = self.frame_id
        if self.wanted(poses):
            self._emit(poses, PoseArray, cdr.pose_array(st, frame, xy, yaw), ns)
        if self.wanted(cloud):
            self._emit(cloud, PointCloud2, cdr.pointcloud2(st, frame, xy, vel, ids), ns)
        if markers is not None and self.wanted(markers):
            gone = (np.unique(np.concatenate(self._deleted))
                    if self._deleted else np.zeros(0, np.int64))
            gone = gone[~np.isin(gone, ids)]
            rgba = PALETTE[np.mod(flow, len(PALETTE))]
            data = cdr.marker_array_arrows(st, frame, MARKER_NS, xy, vel, ids, rgba, gone,
                                           scale=marker_scale,
                                           lifetime=duration(marker_lifetime))
            self._emit(markers, MarkerArray, data, ns)
            self._markers = (markers, data, time.monotonic(), marker_lifetime)
        self._deleted = []
        self.stats["frames"] += 1
        self.stale = False
        self.stats["publish_s"] += time.perf_counter() - t0
        return ids, xy, vel

    def delete_all(self, markers, ns: int) -> None:
        """One DELETEALL on ``markers`` (a reset, a model switch): RViz drops every
        marker; the walkers removed until now need no DELETE of their own."""
        self._deleted = []
        self._markers = None
        if markers is not None and self.wanted(markers):
            self._emit(markers, MarkerArray, cdr.marker_array_arrows(
                stamp(ns), self.frame_id, MARKER_NS, np.zeros((0, 2)), np.zeros((0, 2)),
                np.zeros(0, np.int64), np.zeros((0, 4)), delete_all=True), ns)

    def keep_markers(self) -> None:
        """While no frame goes out (paused), send the last marker array again before
        half its lifetime has passed, so that RViz keeps showing the crowd (to the
        subscribers only: a recording has it once)."""
        if self._markers is None:
            return
        pub, data, sent, lifetime = self._markers
        now = time.monotonic()
        if lifetime > 0 and now - sent >= 0.5 * lifetime and pub.get_subscription_count():
            pub.publish(data)
            self.published[pub.topic_name] += 1
            self._markers = (pub, data, now, lifetime)

    def trail(self, grids, ns: int, grid_pub, raw_pub) -> None:
        """``grids`` (:func:`trail_grids`, or None) on the two trail topics: the latched
        grid always, the raw image when wanted."""
        if grids is None:
            return
        occ, raw, origin, res = grids
        st = stamp(ns)
        h, w = occ.shape
        self._emit(grid_pub, OccupancyGrid, cdr.occupancy_grid(
            st, self.frame_id, res, w, h, origin, occ), ns)
        if self.wanted(raw_pub):
            self._emit(raw_pub, Image, cdr.image_32fc1(st, self.frame_id, raw), ns)

    def map_bytes(self, grid, ns: int) -> bytes:
        """The ``map`` message of an OccupancyMap (built before a world is committed)."""
        return cdr.occupancy_grid(stamp(ns), self.frame_id, grid.resolution, grid.width,
                                  grid.height, grid.origin[:2], grid.data)

    def map(self, pub, grid, ns: int, data: bytes | None = None) -> None:
        """An OccupancyMap on the latched ``map`` topic (``data``: its message, if
        built already)."""
        self._emit(pub, OccupancyGrid, data if data is not None else self.map_bytes(grid, ns),
                   ns)

    def diagnostics(self, pub, msg: DiagnosticArray, ns: int) -> None:
        """A status on ``/diagnostics`` (ros/diagnostics.py): small, once a second, so
        it goes out as a message object and is serialised for the tap only."""
        if self.tap is None:
            if pub.get_subscription_count() > 0:
                pub.publish(msg)
                self.published[pub.topic_name] += 1
            return
        self._emit(pub, DiagnosticArray, cdr.serialize(msg), ns)


def trail_grids(engine, trail, resolution: float, reference: float):
    """(occupancy int8 (H, W), V_tr float32 (H, W), origin (x, y), resolution) of the
    lattice's markings (0..100 maps ``reference``, 0 = lattice.saturation if set, else
    q T) or of the trail field ``trail`` (core/trail.py); None without either."""
    if isinstance(engine, LatticeEngine):
        raw = engine.model.field_to_grid(resolution)
        lp = engine.model.params
        vref = reference or (lp.saturation or lp.q * lp.T)
        return occupancy_from_field(raw, vref), raw.astype(np.float32), (0.0, 0.0), resolution
    if trail is None:
        return None
    raw = np.asarray(trail.field(), np.float32)
    occ = np.asarray(trail.to_occupancy(), np.int8)
    return occ, raw, tuple(trail.origin)[:2], float(trail.resolution)


def plan(frame_id: str, wid: int, pts: np.ndarray, s: np.ndarray, v0: float, ns0: int) -> Path:
    """The ``spawn_walker`` reply: walker ``wid``'s path through ``pts`` (distances
    ``s`` along it), each pose stamped with when a walker at ``v0`` passes it and headed
    to the next; the first pose's frame names the walker (services.walker_id_from_plan)."""
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp.sec, path.header.stamp.nanosec = stamp(ns0)
    for i, (pt, si) in enumerate(zip(pts, s)):
        ps = PoseStamped()
        ps.header.frame_id = (f"{sv.WALKER_FRAME_PREFIX}{wid}" if i == 0 else frame_id)
        ps.header.stamp.sec, ps.header.stamp.nanosec = stamp(
            ns0 + int(round(1e9 * si / max(v0, 1e-3))))
        ps.pose.position.x, ps.pose.position.y = float(pt[0]), float(pt[1])
        j = min(i + 1, len(pts) - 1)
        dx, dy = (pts[j] - pts[i]) if j != i else (pts[i] - pts[max(i - 1, 0)])
        yaw = math.atan2(dy, dx)
        ps.pose.orientation.z, ps.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        path.poses.append(ps)
    return path


def no_plan(frame_id: str, ns: int) -> Path:
    """The ``spawn_walker`` reply of a refused request: an empty path."""
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp.sec, path.header.stamp.nanosec = stamp(ns)
    return path


def map_reply(grid_msg, grid, frame_id: str, ns: int) -> None:
    """Fill the ``get_map`` reply's OccupancyGrid with the OccupancyMap ``grid``."""
    grid_msg.header.frame_id = frame_id
    grid_msg.header.stamp.sec, grid_msg.header.stamp.nanosec = stamp(ns)
    grid_msg.info.map_load_time = grid_msg.header.stamp
    sv.grid_to_msg(grid, grid_msg)
