"""The robots' messages, built from the core's numbers (no node, no publishing here).

* ``odometry``: nav_msgs/Odometry of a built-in robot: pose in ``odom_frame`` (which
  coincides with the sim frame: perfect odometry, see ros/fleet.py), twist in
  ``base_frame`` (REP 105), covariances zero (exact);
* ``laser_scan``: sensor_msgs/LaserScan from core.sensors.LaserScanner's ranges
  (REP 117: +inf no return, -inf too close, never NaN);
* ``people``: the ``<robot>/people`` PointCloud2 in the sensor frame, with
  ros/cdr.py's encoder (fields x y z vx vy id as the crowd's cloud);
* ``social_metrics``: diagnostic_msgs/DiagnosticArray of core.socnav.SocNavMeter's
  summary, one KeyValue per metric (floats in ``repr``, so the numbers read back
  exactly), and :func:`read_metrics` that reads it back;
* ``transforms``: the geometry_msgs/TransformStamped a robot's TF holds (map -> odom,
  odom -> base, base -> sensor), without tf2_msgs; :func:`tf_message` wraps them in a
  tf2_msgs/TFMessage when that package is importable (a full ROS install has it; the
  PyPI wheels used here do not), else returns None.
"""
from __future__ import annotations

import array
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan

from . import cdr

TF_TYPE = "tf2_msgs/msg/TFMessage"


def _stamp(msg_header, ns: int, frame: str) -> None:
    msg_header.stamp.sec, msg_header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    msg_header.frame_id = frame


def _yaw_quat(q, yaw: float) -> None:
    q.x = q.y = 0.0
    q.z, q.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def _finite(what: str, *values) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what}: expected finite numbers, got {values!r}")


def odometry(ns: int, odom_frame: str, base_frame: str, pose, body_twist) -> Odometry:
    """Odometry at ``pose`` (x, y, yaw) moving with ``body_twist`` (vx, vy, wz) in the
    base frame."""
    x, y, yaw = (float(v) for v in pose)
    vx, vy, wz = (float(v) for v in body_twist)
    _finite("odometry", x, y, yaw, vx, vy, wz)
    m = Odometry()
    _stamp(m.header, ns, odom_frame)
    m.child_frame_id = base_frame
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    _yaw_quat(m.pose.pose.orientation, yaw)
    m.twist.twist.linear.x, m.twist.twist.linear.y = vx, vy
    m.twist.twist.angular.z = wz
    return m


def laser_scan(ns: int, frame: str, spec, ranges: np.ndarray) -> LaserScan:
    """LaserScan of ``ranges`` (n,) measured with core.sensors.LaserSpec ``spec``; the
    scan is instantaneous (time_increment 0), scan_time = 1/rate."""
    r = np.asarray(ranges, np.float32)
    if np.isnan(r).any():
        raise ValueError("laser_scan: ranges: expected no NaN (REP 117: +-inf)")
    m = LaserScan()
    _stamp(m.header, ns, frame)
    m.angle_min, m.angle_max = float(spec.angle_min), float(spec.angle_max)
    m.angle_increment = float(spec.angle_increment)
    m.time_increment = 0.0
    m.scan_time = 1.0 / float(spec.rate)
    m.range_min, m.range_max = float(spec.range_min), float(spec.range_max)
    a = array.array("f")
    a.frombytes(r.astype("<f4").tobytes())
    m.ranges = a
    return m


def people(ns: int, frame: str, seen, ids: np.ndarray) -> bytes:
    """The ``<robot>/people`` cloud (CDR bytes) of a core.sensors.Seen: positions and
    velocities in the sensor frame, the walkers' ids."""
    return cdr.pointcloud2((ns // 1_000_000_000, ns % 1_000_000_000), frame, seen.xy,
                           seen.vxy, np.asarray(ids, np.int64))


def _text(v) -> str:
    if v is None:
        return "none"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def social_metrics(ns: int, frame: str, robot: str, summary: dict, config: dict
                   ) -> DiagnosticArray:
    """One DiagnosticStatus for ``robot``: name ``<robot>: social navigation``,
    hardware_id the robot's name, level WARN once it had a contact (else OK), message
    a one-line digest; values: every key of ``summary`` (core.socnav), then ``config``
    (what the numbers were computed with)."""
    m = DiagnosticArray()
    _stamp(m.header, ns, frame)
    st = DiagnosticStatus()
    st.name = f"{robot}: social navigation"
    st.hardware_id = robot
    contacts = int(summary.get("contacts") or 0)
    st.level = DiagnosticStatus.WARN if contacts else DiagnosticStatus.OK
    md = summary.get("min_distance_m")
    st.message = (f"{contacts} contact(s), min distance "
                  + ("none" if md is None else f"{md:.2f} m")
                  + f", {summary.get('samples', 0)} samples")
    st.values = [KeyValue(key=k, value=_text(v)) for k, v in {**summary, **config}.items()]
    m.status = [st]
    return m


def _parse(text: str):
    if text == "none":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def read_metrics(values) -> dict:
    """The mapping of a DiagnosticStatus's KeyValues (what :func:`social_metrics` wrote),
    values as numbers, booleans or None again."""
    return {kv.key: _parse(kv.value) for kv in values}


def transform(ns: int, parent: str, child: str, pose) -> TransformStamped:
    x, y, yaw = (float(v) for v in pose)
    _finite(f"transform {parent} -> {child}", x, y, yaw)
    t = TransformStamped()
    _stamp(t.header, ns, parent)
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y = x, y
    _yaw_quat(t.transform.rotation, yaw)
    return t


def transforms(ns: int, sim_frame: str, setup, pose) -> tuple[list, list]:
    """(dynamic, static) TransformStamped of a built-in robot (core.fleet.RobotSetup) at
    ``pose``: odom -> base (the pose; dynamic), sim frame -> odom (identity) and
    base -> sensor frame (the mount; static)."""
    dynamic = [transform(ns, setup.odom_frame, setup.base_frame, pose)]
    static = [transform(ns, sim_frame, setup.odom_frame, (0.0, 0.0, 0.0)),
              transform(ns, setup.base_frame, setup.sensors.frame, setup.sensors.mount)]
    return dynamic, static


def tf_message(tfs: list):
    """tf2_msgs/TFMessage of ``tfs``, or None where tf2_msgs is not importable."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage(transforms=list(tfs))
