"""A built-in robot: a velocity-commanded base with limits, that stops at walls. No ROS.

Kinematics (body frame: x forward, y left; world frame: the map's)
    ``diff_drive``  commands (v, omega) = (Twist linear.x, angular.z); linear.y is ignored.
    ``holonomic``   commands (vx, vy, omega) = (linear.x, linear.y, angular.z).
Each ``step(dt, segments)``:
  1. the target is the last command, or zero once no command arrived for longer than
     ``cmd_timeout`` (ros2_control's diff_drive_controller stops the same way after its
     ``cmd_vel_timeout``, 0.5 s by default) or before any command;
  2. the target is clamped to the velocity limits (|v| <= max_speed, for a holonomic
     base on the norm of (vx, vy); |omega| <= max_angular_speed);
  3. the velocity moves towards the target by at most max_accel dt (norm of the change
     of the linear velocity) and max_angular_accel dt;
  4. the pose advances with that velocity held for dt, integrated exactly: with the
     body velocity constant, the heading turns by omega dt and the world displacement is
     int_0^dt R(theta + omega t) v_b dt (closed form, an arc for a differential drive);
  5. walls: the footprint (a disc of ``radius``) must never touch a border segment. If
     any part of the step would bring it within ``radius + SKIN`` of a segment, the
     step is clamped to the largest fraction that keeps it clear (bisection on a
     conservative test: the chord of the arc, inflated by the arc's sagitta, against
     every segment near the robot), the linear velocity is set to zero and the heading
     still turns for the rest of dt (a disc turning in place touches nothing).
The robot feels no force: walkers do not push it, it is the user's to steer.

A node drives it in a few lines per frame::

    robot.command(msg.linear.x, msg.linear.y, msg.angular.z)     # cmd_vel callback
    robot.step(sim.params.dt, sim.segments)                       # each physics step
    pos, vel, radius = robots_arrays(robots)                      # -> sim.set_robots(...)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .params import check_range
from .space import point_segment_distance, segments_cross
from .spec import from_fields

MODELS = ("diff_drive", "holonomic")

#: clearance kept between the footprint and a wall, m: stopping "at" a wall leaves this
#: gap, so rounding never lets the footprint touch it.
SKIN = 1e-4


@dataclass
class RobotSpec:
    """A robot base. Default limits [P] from Nav2's velocity_smoother defaults
    (max_velocity 0.5 m/s, 2.5 rad/s; max_accel 2.5 m/s^2, 3.2 rad/s^2); command
    timeout from ros2_control's diff_drive_controller (cmd_vel_timeout 0.5 s)."""

    name: str = "robot"
    model: str = "diff_drive"           # diff_drive | holonomic
    radius: float = 0.3                 # m, footprint disc
    max_speed: float = 0.5              # m/s, |v| (holonomic: |(vx, vy)|), either way
    max_angular_speed: float = 2.5      # rad/s
    max_accel: float = 2.5              # m/s^2
    max_angular_accel: float = 3.2      # rad/s^2
    cmd_timeout: float = 0.5            # s without a command -> target zero

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or len(self.name) > 128 \
                or not all(c.isalnum() or c in "_/" for c in self.name):
            raise ValueError(f"robot.name: expected 1-128 characters of letters, digits, _ "
                             f"or /, got {self.name!r}")
        o = f"robot {self.name}"
        if self.model not in MODELS:
            raise ValueError(f"{o}: model: expected one of {', '.join(MODELS)}, "
                             f"got {self.model!r}")
        for name, lo, hi in (("radius", 0.0, 10.0), ("max_speed", 0.0, 20.0),
                             ("max_angular_speed", 0.0, 20.0), ("max_accel", 0.0, 100.0),
                             ("max_angular_accel", 0.0, 200.0),
                             ("cmd_timeout", 0.0, 3600.0)):
            v = getattr(self, name)
            try:
                check_range(name, v, lo, hi, lo_open=True)
            except ValueError as e:
                raise ValueError(f"{o}: {e}") from None
            setattr(self, name, float(v))

    @classmethod
    def from_dict(cls, d: dict) -> "RobotSpec":
        return from_fields(cls, d, f"robot {d.get('name', '?')}")


# --------------------------------------------------------------------------- geometry
@njit(cache=True)
def _seg_seg(px, py, qx, qy, ax, ay, bx, by):
    """Distance between segments p-q and a-b (0 if they cross)."""
    if segments_cross(px, py, qx, qy, ax, ay, bx, by):
        return 0.0
    return min(min(point_segment_distance(px, py, ax, ay, bx, by),
                   point_segment_distance(qx, qy, ax, ay, bx, by)),
               min(point_segment_distance(ax, ay, px, py, qx, qy),
                   point_segment_distance(bx, by, px, py, qx, qy)))


@njit(cache=True)
def segments_near(px, py, reach, segs):
    """Indices of the segments within ``reach`` of (px, py): one linear pass."""
    out = np.empty(segs.shape[0], np.int64)
    k = 0
    for s in range(segs.shape[0]):
        if point_segment_distance(px, py, segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3]) <= reach:
            out[k] = s
            k += 1
    return out[:k]


@njit(cache=True)
def path_clearance(px, py, qx, qy, segs, idx):
    """Smallest distance from the segment p-q to the segments segs[idx]."""
    best = np.inf
    for s in idx:
        d = _seg_seg(px, py, qx, qy, segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3])
        if d < best:
            best = d
    return best


@njit(cache=True)
def point_clearance(px, py, segs, idx):
    best = np.inf
    for s in idx:
        d = point_segment_distance(px, py, segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3])
        if d < best:
            best = d
    return best


def advance(x, y, th, vx, vy, wz, dt):
    """Pose after holding body velocity (vx, vy, wz) for dt (exact, see module doc)."""
    a = wz * dt
    if abs(a) < 1e-9:
        # second-order expansion of the closed form below (error O(a^2 |v| dt))
        c, s = math.cos(th + 0.5 * a), math.sin(th + 0.5 * a)
        return x + (c * vx - s * vy) * dt, y + (s * vx + c * vy) * dt, th + a
    th1 = th + a
    S = (math.sin(th1) - math.sin(th)) / wz       # int cos(theta) dt
    C = (math.cos(th1) - math.cos(th)) / wz       # -int sin(theta) dt
    return x + vx * S + vy * C, y - vx * C + vy * S, th1


def _sagitta(chord: float, turn: float) -> float:
    """Largest distance of an arc of turning angle ``turn`` from its chord."""
    t = min(abs(turn), math.pi)
    return 0.5 * chord * math.tan(0.25 * t)


class Robot:
    """State and kinematics of one built-in robot (see the module docstring). The
    constructor knows no walls: a node places the robot with ``place(x, y, yaw,
    sim.segments)``, which refuses a start pose whose footprint touches a wall."""

    def __init__(self, spec: RobotSpec, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
                 time: float = 0.0):
        self.spec = spec
        self.x, self.y, self.yaw = _finite_pose(spec.name, x, y, yaw)
        self.vx = 0.0           # body frame, m/s
        self.vy = 0.0
        self.wz = 0.0           # rad/s
        self.time = float(time)
        self._cmd = (0.0, 0.0, 0.0)
        self._cmd_time = -math.inf
        #: steps in which a wall stopped the robot
        self.wall_stops = 0

    # ---------------------------------------------------------------- inputs
    def command(self, linear_x: float, linear_y: float = 0.0, angular_z: float = 0.0,
                stamp: float | None = None) -> None:
        """A velocity command (body frame), received at sim time ``stamp`` (default: the
        robot's current time). Non-finite values are refused; limits apply in step."""
        vals = (linear_x, linear_y, angular_z)
        for name, v in zip(("linear.x", "linear.y", "angular.z"), vals):
            if not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise ValueError(f"robot {self.spec.name}: cmd_vel.{name}: expected a finite "
                                 f"number, got {v!r}")
        self._cmd = tuple(float(v) for v in vals)
        self._cmd_time = self.time if stamp is None else float(stamp)

    def place(self, x: float, y: float, yaw: float = 0.0, segments=None) -> None:
        """Teleport (start pose, reset); refused if the footprint would touch a wall."""
        x, y, yaw = _finite_pose(self.spec.name, x, y, yaw)
        segs = _segs(segments)
        if len(segs):
            idx = segments_near(x, y, self.spec.radius + SKIN, segs)
            if len(idx):
                raise ValueError(
                    f"robot {self.spec.name}: pose: ({x:g}, {y:g}) puts the footprint "
                    f"(radius {self.spec.radius:g} m) on a wall; expected a clearance "
                    f"> {self.spec.radius:g} m")
        self.x, self.y, self.yaw = x, y, yaw
        self.vx = self.vy = self.wz = 0.0

    # ---------------------------------------------------------------- outputs
    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw

    @property
    def velocity_world(self) -> tuple[float, float]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return c * self.vx - s * self.vy, s * self.vx + c * self.vy

    @property
    def timed_out(self) -> bool:
        return self.time - self._cmd_time > self.spec.cmd_timeout

    # ---------------------------------------------------------------- dynamics
    def _target(self) -> tuple[float, float, float]:
        sp = self.spec
        if self.timed_out:
            return 0.0, 0.0, 0.0
        vx, vy, wz = self._cmd
        if sp.model == "diff_drive":
            vy = 0.0
            vx = min(max(vx, -sp.max_speed), sp.max_speed)
        else:
            n = math.hypot(vx, vy)
            if n > sp.max_speed:
                vx, vy = vx * sp.max_speed / n, vy * sp.max_speed / n
        wz = min(max(wz, -sp.max_angular_speed), sp.max_angular_speed)
        return vx, vy, wz

    def step(self, dt: float, segments=None) -> bool:
        """Advance by dt seconds; returns True if a wall stopped the robot."""
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0.0 < dt <= 1.0):
            raise ValueError(f"robot {self.spec.name}: dt: expected 0 < dt <= 1 s, got {dt!r}")
        sp = self.spec
        tx, ty, tw = self._target()
        dvx, dvy = tx - self.vx, ty - self.vy
        dv = math.hypot(dvx, dvy)
        lim = sp.max_accel * dt
        if dv > lim:
            dvx, dvy = dvx * lim / dv, dvy * lim / dv
        self.vx += dvx
        self.vy += dvy
        dw = min(max(tw - self.wz, -sp.max_angular_accel * dt), sp.max_angular_accel * dt)
        self.wz += dw
        self.time += dt
        stopped = self._move(dt, _segs(segments))
        if stopped:
            self.wall_stops += 1
        return stopped

    def _move(self, dt: float, segs: np.ndarray) -> bool:
        x0, y0, th0 = self.x, self.y, self.yaw
        x1, y1, th1 = advance(x0, y0, th0, self.vx, self.vy, self.wz, dt)
        if len(segs) == 0 or (x1 == x0 and y1 == y0):
            self.x, self.y, self.yaw = x1, y1, th1
            return False
        R = self.spec.radius
        chord = math.hypot(x1 - x0, y1 - y0)
        reach = R + SKIN + chord + _sagitta(chord, self.wz * dt) + 1e-9
        idx = segments_near(x0, y0, reach, segs)
        if len(idx) == 0:
            self.x, self.y, self.yaw = x1, y1, th1
            return False
        start = point_clearance(x0, y0, segs, idx)

        def clear(f: float) -> bool:
            xf, yf, _ = advance(x0, y0, th0, self.vx, self.vy, self.wz, f * dt)
            c = math.hypot(xf - x0, yf - y0)
            need = R + SKIN + _sagitta(c, self.wz * f * dt)
            if start <= R + SKIN:
                # already at a wall (it appeared on the robot, or the last stop): a move
                # that ends farther from every wall, crossing none, is allowed
                for s in idx:
                    if segments_cross(x0, y0, xf, yf, *segs[s]):
                        return False
                return point_clearance(xf, yf, segs, idx) > start
            return path_clearance(x0, y0, xf, yf, segs, idx) > need

        if clear(1.0):
            self.x, self.y, self.yaw = x1, y1, th1
            return False
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if clear(mid):
                lo = mid
            else:
                hi = mid
        self.x, self.y, _ = advance(x0, y0, th0, self.vx, self.vy, self.wz, lo * dt)
        self.yaw = th1
        self.vx = self.vy = 0.0
        return True


def _finite_pose(name, x, y, yaw):
    vals = (x, y, yaw)
    if not all(isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v)
               for v in vals):
        raise ValueError(f"robot {name}: pose: expected finite x, y, yaw, got {vals!r}")
    if abs(x) > 1e7 or abs(y) > 1e7:
        raise ValueError(f"robot {name}: pose: expected |x|, |y| <= 1e7 m, got {vals!r}")
    return float(x), float(y), float(yaw)


def _segs(segments) -> np.ndarray:
    if segments is None:
        return np.zeros((0, 4))
    return np.ascontiguousarray(np.asarray(segments, np.float64).reshape(-1, 4))


def robots_arrays(robots) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions (k, 2), world velocities (k, 2), radii (k,)) for Simulation.set_robots."""
    pos = np.array([(r.x, r.y) for r in robots], float).reshape(-1, 2)
    vel = np.array([r.velocity_world for r in robots], float).reshape(-1, 2)
    rad = np.array([r.spec.radius for r in robots], float)
    return pos, vel, rad
