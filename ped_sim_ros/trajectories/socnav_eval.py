"""Social-navigation metrics of a robot from a recording (``ped-sim evaluate``), with the
``mcap`` package and numpy only (no rclpy).

What is read: the crowd's cloud (``<ns>/pedestrians_cloud``, sensor_msgs/PointCloud2:
x, y, vx, vy, id) and the robot's odometry (``<ns>/<robot>/odom``, nav_msgs/Odometry:
pose in the sim frame, twist in the base frame, REP 105), and, when recorded, the
robot's live ``<robot>/social_metrics`` (diagnostic_msgs/DiagnosticArray, ros/fleet.py).

Samples are what the live node takes (ros/fleet.py, ``Score.sample``): one per cloud
stamp (the first message of a stamp; a paused node republishes), with the robot's
odometry of the latest stamp at or before it and at most ``MAX_ODOM_AGE`` older, fed
to core.socnav.SocNavMeter. The meter's settings (robot radius, body radius, goal,
the force constants) come from the last recorded social_metrics message of the robot
when there is one, else the defaults; every one can be given instead. With
``match_live`` the window is the one of that last live message (its ``t_start_s`` and
``t_end_s``), so that both give the same numbers.
"""
from __future__ import annotations

import bisect
import dataclasses
import math
from pathlib import Path

import numpy as np

from ..core.socnav import RobotForce, SocNavMeter, SocNavSample
from .mcap_source import CLOUD_SUFFIX, CLOUD_TYPE, _Cdr, _iter_records, decode_cloud
from .table import TrajectoryError

ODOM_TYPE = "nav_msgs/msg/Odometry"
DIAG_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
#: a cloud frame is paired with odometry at most this much older, s [P]: a robot
#: silent for longer is not where its last odometry says
MAX_ODOM_AGE = 1.0


def decode_odometry(data, what: str = "Odometry") -> tuple:
    """(stamp ns, x, y, yaw, v_forward, v_left) of a nav_msgs/Odometry message."""
    r = _Cdr(data, what)
    stamp = r.header()
    r.string()                                      # child_frame_id
    px, py, _pz, qx, qy, qz, qw = r._take("7d", 8)
    r._take("36d", 8)                               # pose covariance
    vx, vy = r._take("6d", 8)[:2]
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return stamp, px, py, yaw, vx, vy


def decode_diagnostics(data, what: str = "DiagnosticArray") -> tuple[int, list]:
    """(stamp ns, [(name, hardware_id, {key: text})]) of a DiagnosticArray message."""
    r = _Cdr(data, what)
    stamp = r.header()
    out = []
    for _ in range(r.u32()):
        r.u8()                                      # level (byte)
        name, _msg, hw = r.string(), r.string(), r.string()
        values = {}
        for _ in range(r.u32()):
            k = r.string()
            values[k] = r.string()
        out.append((name, hw, values))
    return stamp, out


def _value(text: str):
    if text in ("none", ""):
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


def robots_of(path) -> list[str]:
    """Names of the robots whose odometry ``<ns>/<name>/odom`` a recording holds."""
    names = set()
    for schema, topic, _ in _iter_records(Path(path)):
        if schema == ODOM_TYPE and topic.endswith("/odom"):
            names.add(topic.strip("/")[:-len("odom")].rstrip("/"))
    return sorted(names)


def _topic_robot(topic: str, robot: str, leaf: str) -> bool:
    return topic.strip("/") == f"{robot}/{leaf}" or topic.endswith(f"/{robot}/{leaf}")


def evaluate(path, robot: str | None = None, start: float | None = None,
             end: float | None = None, match_live: bool = False,
             radius: float | None = None, body_radius: float | None = None,
             goal=None, goal_radius: float | None = None,
             cloud_topic: str | None = None) -> dict:
    """The metrics of ``robot`` (the only one recorded, if None) in the recording at
    ``path`` (module docstring): {"robot", "recording", "window": [t_first, t_last],
    "samples", "metrics": SocNavMeter.summary(), "settings", "live": the last live
    message's values or None}. Raises TrajectoryError naming what is missing."""
    p = Path(path)
    if not p.is_file():
        raise TrajectoryError(f"{path}: expected an MCAP recording, got no such file")
    for name, v in (("start", start), ("end", end)):
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise TrajectoryError(f"{name}: expected a finite sim time in s, got {v!r}")
    if robot is None:
        names = robots_of(p)
        if len(names) != 1:
            raise TrajectoryError(f"{path}: expected the odometry of one robot "
                                  f"(<robot>/odom), got {len(names)}"
                                  + (f" ({', '.join(names)}): pass --robot" if names else ""))
        robot = names[0]
    clouds: dict[int, tuple] = {}
    seen_clouds = set()
    odom: list[tuple] = []
    live = None
    for schema, topic, data in _iter_records(p):
        if schema == CLOUD_TYPE and (topic == cloud_topic if cloud_topic
                                     else topic.endswith(CLOUD_SUFFIX)):
            seen_clouds.add(topic)
            if len(seen_clouds) > 1:
                raise TrajectoryError(f"{path}: several pedestrian clouds "
                                      f"({', '.join(sorted(seen_clouds))}): pass --cloud-topic")
            stamp, fields = decode_cloud(data, f"{path}: {topic}")
            clouds.setdefault(stamp, fields)         # the first message of a stamp
        elif schema == ODOM_TYPE and _topic_robot(topic, robot, "odom"):
            odom.append(decode_odometry(data, f"{path}: {topic}"))
        elif schema == DIAG_TYPE and _topic_robot(topic, robot, "social_metrics"):
            _, statuses = decode_diagnostics(data, f"{path}: {topic}")
            for _name, hw, values in statuses:
                if hw == robot:
                    live = {k: _value(v) for k, v in values.items()}
    if not odom:
        raise TrajectoryError(f"{path}: expected {ODOM_TYPE} messages on <ns>/{robot}/odom, "
                              "got none")
    if not clouds:
        raise TrajectoryError(f"{path}: expected {CLOUD_TYPE} messages on "
                              f"{cloud_topic or '<ns>/' + CLOUD_SUFFIX}, got none")
    cfg = live or {}
    if match_live:
        if live is None:
            raise TrajectoryError(f"{path}: match_live: expected a recorded "
                                  f"{robot}/social_metrics message, got none")
        start, end = cfg.get("t_start_s"), cfg.get("t_end_s")

    def pick(given, key, default):
        if given is not None:
            return given
        v = cfg.get(key)
        return default if v is None else v

    R = float(pick(radius, "robot_radius_m", 0.3))
    body = float(pick(body_radius, "body_radius_m", 0.2))
    if goal is None and cfg.get("goal_x") is not None:
        goal = (cfg["goal_x"], cfg["goal_y"])
    gr = float(pick(goal_radius, "goal_radius_m", 0.5))
    d = RobotForce()
    force = RobotForce(**{f.name: float(pick(None, f"force_{f.name}", getattr(d, f.name)))
                          for f in dataclasses.fields(RobotForce)})
    try:
        meter = SocNavMeter(R, body, goal, gr, force)
    except ValueError as e:
        raise TrajectoryError(str(e)) from None
    odom.sort(key=lambda o: o[0])
    ostamps = [o[0] for o in odom]
    lo = -math.inf if start is None else start * 1e9
    hi = math.inf if end is None else end * 1e9
    window = []
    for stamp in sorted(clouds):
        if not lo - 0.5 <= stamp <= hi + 0.5:
            continue
        k = bisect.bisect_right(ostamps, stamp) - 1
        if k < 0 or stamp - ostamps[k] > MAX_ODOM_AGE * 1e9:
            continue
        _, x, y, yaw, vf, vl = odom[k]
        c = clouds[stamp]
        for need in ("x", "y", "id"):
            if need not in c:
                raise TrajectoryError(f"{path}: cloud: expected a field {need!r}")
        n = len(c["id"])
        xy = np.column_stack([c["x"], c["y"]]).astype(np.float64)
        vel = np.column_stack([c.get("vx", np.zeros(n)), c.get("vy", np.zeros(n))]) \
            .astype(np.float64)
        meter.add(SocNavSample.from_body_twist(stamp / 1e9, x, y, yaw, vf, vl, xy, vel,
                                               c["id"].astype(np.int64)))
        window.append(stamp / 1e9)
    if not window:
        raise TrajectoryError(f"{path}: expected cloud frames with {robot}'s odometry in the "
                              "window, got none")
    settings = {"robot_radius_m": R, "body_radius_m": body,
                "goal": None if goal is None else [float(goal[0]), float(goal[1])],
                "goal_radius_m": gr, "force": dataclasses.asdict(force)}
    return {"robot": robot, "recording": str(p), "window": [window[0], window[-1]],
            "samples": meter.n, "metrics": meter.summary(), "settings": settings,
            "live": live}


def table(result: dict) -> str:
    """The metrics as a two- or three-column table (offline, and live when recorded)."""
    live = result.get("live") or {}
    w = result["window"]
    lines = [f"robot {result['robot']} in {result['recording']}: {result['samples']} "
             f"samples, sim time {w[0]:.3f} .. {w[1]:.3f} s"]
    head = f"{'metric':32s} {'offline':>16s}" + (f" {'live (last)':>16s}" if live else "")
    lines.append(head)

    def fmt(v):
        if v is None:
            return "-"
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v:.4f}"
        return str(v)
    for k, v in result["metrics"].items():
        row = f"{k:32s} {fmt(v):>16s}"
        if live:
            row += f" {fmt(live.get(k)):>16s}"
        lines.append(row)
    return "\n".join(lines)

