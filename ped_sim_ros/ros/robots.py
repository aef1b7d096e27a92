"""External robots: their odometry or pose topics, turned into positions and world-frame
velocities, handed to the core where each repels walkers like a pedestrian moving with
the robot's velocity, widened by ``robot_radius`` (core/forces.py).

* nav_msgs/Odometry: the pose, and the twist rotated from ``child_frame_id`` into the
  node's frame (REP 105) unless it names that frame already;
* geometry_msgs/PoseStamped: the velocity is the difference of successive poses over
  their stamps (over the arrival times if the stamps do not advance); a jump faster
  than 10 m/s is a teleport, not a motion, and counts as standing.

A message in another frame than the node's, or with a non-finite number, is ignored
(and logged, throttled). A robot silent for ``robot_timeout`` wall seconds stops
repelling. A robot's name is its topic's namespace (``tb3/odom`` -> ``tb3``,
core.fleet.external_name): its sensors (``robot_sensors``) and metrics go by it.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry

from . import services as sv
from .services import RequestError

#: A pose that moved faster than this between two messages jumped (teleport, reset), m/s.
MAX_ROBOT_SPEED = 10.0


@dataclass
class RobotState:
    pos: np.ndarray
    vel: np.ndarray
    received: float           # wall time of the last message (time.monotonic)
    stamp_ns: int = 0         # header stamp of the last pose (PoseStamped differencing)
    yaw: float = 0.0          # heading in the node's frame, rad


def _yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


class Robots:
    """The robots of ``node`` (in frame ``frame_id``): ``latest`` holds the last state
    of each robot topic."""

    def __init__(self, node, frame_id: str):
        self.node = node
        self.frame_id = frame_id
        self.latest: dict[str, RobotState] = {}
        self._subs = []

    def subscribe(self, odometry_topics, pose_topics) -> None:
        """Listen to these topics (and no others); forgets every robot."""
        for s in self._subs:
            self.node.destroy_subscription(s)
        self._subs = []
        self.latest = {}
        for topic in odometry_topics:
            self._subs.append(self.node.create_subscription(
                Odometry, topic, lambda m, t=topic: self.on_odometry(t, m), 10))
        for topic in pose_topics:
            self._subs.append(self.node.create_subscription(
                PoseStamped, topic, lambda m, t=topic: self.on_pose(t, m), 10))

    def _warn(self, text: str) -> None:
        self.node.get_logger().warning(text, throttle_duration_sec=5.0)

    def _frame_ok(self, topic: str, frame_id: str) -> bool:
        try:
            sv.check_frame(frame_id, self.frame_id, f"robot {topic}: header.frame_id")
        except RequestError as e:
            self._warn(f"{e}; message ignored")
            return False
        return True

    def on_odometry(self, topic: str, msg: Odometry) -> None:
        if not self._frame_ok(topic, msg.header.frame_id):
            return
        p, q, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
        vals = [p.x, p.y, q.x, q.y, q.z, q.w, v.x, v.y]
        if not all(math.isfinite(x) for x in vals):
            self._warn(f"robot {topic}: non-finite odometry ignored")
            return
        vx, vy = v.x, v.y
        child = (msg.child_frame_id or "").lstrip("/")
        if child and child != self.frame_id.lstrip("/"):  # REP 105: twist in child frame
            yaw = _yaw(q)
            c, s = math.cos(yaw), math.sin(yaw)
            vx, vy = c * v.x - s * v.y, s * v.x + c * v.y
        self.latest[topic] = RobotState(np.array([p.x, p.y]), np.array([vx, vy]),
                                        time.monotonic(), yaw=_yaw(q))

    def on_pose(self, topic: str, msg: PoseStamped) -> None:
        if not self._frame_ok(topic, msg.header.frame_id):
            return
        p, q = msg.pose.position, msg.pose.orientation
        if not all(math.isfinite(v) for v in (p.x, p.y, q.x, q.y, q.z, q.w)):
            self._warn(f"robot {topic}: non-finite pose ignored")
            return
        now = time.monotonic()
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        pos = np.array([p.x, p.y])
        old = self.latest.get(topic)
        vel = np.zeros(2)
        if old is not None:
            dt = (ns - old.stamp_ns) * 1e-9 if ns > old.stamp_ns > 0 else now - old.received
            vel = old.vel
            if dt > 1e-4:
                vel = (pos - old.pos) / dt
                if float(np.hypot(*vel)) > MAX_ROBOT_SPEED:
                    vel = np.zeros(2)
        self.latest[topic] = RobotState(pos, vel, now, ns, _yaw(q))

    def live(self, timeout: float) -> dict[str, RobotState]:
        """{topic: state} of the robots heard from within ``timeout`` wall s (0 = ever)."""
        now = time.monotonic()
        return {t: r for t, r in self.latest.items()
                if timeout <= 0 or now - r.received <= timeout}
