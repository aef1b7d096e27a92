"""What a robot's sensors share: the sensor's pose, angles, rays and arcs, input checks.

The sensors themselves: core/laser.py (``LaserScanner``, a simulated 2D lidar) and
core/people.py (``PeopleDetector`` / ``visible_walkers``, a people detector with
occlusion). Both take a sensor pose (x, y, yaw) in the world frame (``sensor_pose``:
a mount on the robot's base), the border segments (walls, obstacle polygons and the
outline of an occupancy map, i.e. ``Simulation.segments``) and the crowd's arrays.

Cost: one pass over the crowd and the segments keeps only what lies within range
(distance test in numba, O(N + M)); what is kept is then tested only where it can
matter, by the angle it subtends as seen from the sensor (``segment_arc``,
``circle_arc``): the lidar casts only the beams inside that angle, the people detector
tests each sight line only against the occluders and segments listed in its angular
bin. Never all beams x the whole crowd. ``ped-sim bench`` (section sensors,
bench/sensors.py) measures both at 10,000 walkers.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import check_range

TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- geometry
@njit(cache=True)
def wrap_2pi(a):
    """a mod 2 pi, in [0, 2 pi)."""
    r = a - TWO_PI * math.floor(a / TWO_PI)
    if r >= TWO_PI or r < 0.0:
        r = 0.0
    return r


@njit(cache=True)
def wrap_pi(a):
    """a mod 2 pi, in [-pi, pi)."""
    return wrap_2pi(a + math.pi) - math.pi


@njit(cache=True)
def ray_circle(ox, oy, dx, dy, cx, cy, r):
    """Distance along the unit ray o + t d (t >= 0) to the circle (c, r); inf if missed,
    0 if o is inside. Written as (|w|^2 - r^2) / (w.d + sqrt(r^2 - h^2)), which has no
    cancellation (w = c - o, h the distance of c from the ray's line)."""
    wx = cx - ox
    wy = cy - oy
    w2 = wx * wx + wy * wy
    r2 = r * r
    if w2 <= r2:
        return 0.0
    tc = wx * dx + wy * dy
    if tc <= 0.0:
        return np.inf
    q = r2 - (w2 - tc * tc)
    if q < 0.0:
        return np.inf
    return (w2 - r2) / (tc + math.sqrt(q))


@njit(cache=True)
def ray_segment(ox, oy, dx, dy, ax, ay, bx, by):
    """Distance along the unit ray o + t d (t >= 0) to segment a-b; inf if missed or
    parallel. From o + t d = a + u (b - a): t = (w x s)/(d x s), u = (w x d)/(d x s)."""
    sx = bx - ax
    sy = by - ay
    den = dx * sy - dy * sx
    if den == 0.0:
        return np.inf
    wx = ax - ox
    wy = ay - oy
    t = (wx * sy - wy * sx) / den
    u = (wx * dy - wy * dx) / den
    if t >= 0.0 and -1e-12 <= u <= 1.0 + 1e-12:
        return t
    return np.inf


@njit(cache=True)
def segment_arc(ox, oy, ref, ax, ay, bx, by):
    """(lo, span): the angles a segment covers as seen from o, lo relative to ``ref`` in
    [0, 2 pi), span in [0, pi] (the short arc between the end points)."""
    pa = math.atan2(ay - oy, ax - ox) - ref
    pb = math.atan2(by - oy, bx - ox) - ref
    d = wrap_pi(pb - pa)
    if d >= 0.0:
        return wrap_2pi(pa), d
    return wrap_2pi(pb), -d


@njit(cache=True)
def circle_arc(ox, oy, ref, cx, cy, r):
    """(lo, span) of a circle as seen from o (full circle if o is inside)."""
    dx = cx - ox
    dy = cy - oy
    d = math.sqrt(dx * dx + dy * dy)
    if d <= r:
        return 0.0, TWO_PI
    a = math.asin(r / d)
    return wrap_2pi(math.atan2(dy, dx) - ref - a), 2.0 * a


# --------------------------------------------------------------------------- inputs
def check_field(owner: str, name: str, value, lo, hi, lo_open: bool = False) -> float:
    """A spec field within [lo, hi] (core.params.check_range), its error under ``owner``."""
    try:
        check_range(name, value, lo, hi, lo_open)
    except ValueError as e:
        raise ValueError(f"{owner}.{e}") from None
    return float(value)


def check_pose(owner: str, pose) -> tuple[float, float, float]:
    """A sensor pose (x, y, yaw): three finite numbers, |x|, |y| <= 1e7 m."""
    p = np.asarray(pose, np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{owner}: pose: expected three finite numbers (x, y, yaw), got {pose!r}")
    if np.any(np.abs(p[:2]) > 1e7):
        raise ValueError(f"{owner}: pose: expected |x|, |y| <= 1e7 m, got {pose!r}")
    return float(p[0]), float(p[1]), float(p[2])


def row_count(owner: str, n, rows: int) -> int:
    """How many leading rows to use (all by default; the crowd arrays may be longer)."""
    if n is None:
        return rows
    if not 0 <= int(n) <= rows:
        raise ValueError(f"{owner}: n: expected 0 <= n <= {rows} (rows given), got {n!r}")
    return int(n)


def as_segments(segments) -> np.ndarray:
    """Border segments as a contiguous (M, 4) float64 array (None: none)."""
    if segments is None:
        return np.zeros((0, 4))
    return np.ascontiguousarray(np.asarray(segments, np.float64).reshape(-1, 4))


def as_rows(a) -> np.ndarray:
    """Crowd positions or velocities as a contiguous (N, 2) float64 array (None: none)."""
    if a is None:
        return np.zeros((0, 2))
    return np.ascontiguousarray(np.asarray(a, np.float64).reshape(-1, 2))


def sensor_pose(robot_pose, mount=(0.0, 0.0, 0.0)) -> tuple[float, float, float]:
    """World pose of a sensor mounted at (dx, dy, dyaw) in the robot's base frame."""
    x, y, th = (float(v) for v in robot_pose)
    dx, dy, dth = (float(v) for v in mount)
    c, s = math.cos(th), math.sin(th)
    return x + c * dx - s * dy, y + s * dx + c * dy, th + dth
