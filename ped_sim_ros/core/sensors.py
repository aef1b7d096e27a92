"""What a robot's sensors see: a simulated 2D lidar and a people detector with occlusion.

``LaserScanner``
    A planar range finder at a sensor pose (x, y, yaw) in the world frame. Beam i points
    at ``angle_min + i * angle_increment`` in the sensor frame (x forward, y left), for
    i = 0 .. n-1 with n = floor((angle_max - angle_min) / angle_increment) + 1, the
    convention of sensor_msgs/LaserScan. Each beam returns the distance to the first
    thing it meets: a border segment (walls, obstacle polygons and the outline of an
    occupancy map, i.e. ``Simulation.segments``) or a walker's body, a circle of
    ``body_radius`` (or, with ``legs``, two circles of ``leg_radius`` at +-``leg_offset``
    beside the walker's direction of motion). Ranges follow REP 117 ("Informational
    Distance Measurements"): +inf where nothing is within ``range_max`` (no return),
    -inf where the first hit is nearer than ``range_min`` (too close to measure), never
    NaN. Gaussian noise N(0, noise_std^2) from a seeded ``numpy.random.Generator`` is
    added to every measured range, which is then kept inside [range_min, range_max]
    (a detection stays a detection); n normal numbers are drawn per scan whatever the
    hits, so a seed reproduces a run.

``PeopleDetector`` / ``visible_walkers``
    The walkers a sensor sees: centre within ``range_max`` and inside the field of view
    [fov_min, fov_max] (sensor frame, rad), the sight line from the sensor to the
    centre crossing no border segment and (``occlusion``, default on) passing through
    no other walker's body circle that is nearer the sensor. Returned with their rows
    and their positions and velocities in the sensor frame, what a
    ``<robot>/people`` PointCloud2 holds. Velocities are the walkers' ground velocities
    expressed in the sensor's axes (rotated, not made relative to a moving robot).

Cost: one pass over the crowd and the segments keeps only what lies within range
(distance test in numba, O(N + M)); each kept circle or segment is then cast only on
the beams inside the angle it subtends as seen from the sensor, and the people
detector tests each sight line only against the occluders and segments listed in its
angular bin. Never all beams x the whole crowd. ``ped-sim bench`` (section sensors,
bench/sensors.py) measures both at 10,000 walkers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numba import njit

from .params import check_range
from .space import nearest_on_segment, segments_cross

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
def _point_segment_distance(px, py, ax, ay, bx, by):
    qx, qy = nearest_on_segment(px, py, ax, ay, bx, by)
    return math.sqrt((px - qx) ** 2 + (py - qy) ** 2)


@njit(cache=True)
def _segment_arc(ox, oy, ref, ax, ay, bx, by):
    """(lo, span): the angles a segment covers as seen from o, lo relative to ``ref`` in
    [0, 2 pi), span in [0, pi] (the short arc between the end points)."""
    pa = math.atan2(ay - oy, ax - ox) - ref
    pb = math.atan2(by - oy, bx - ox) - ref
    d = wrap_pi(pb - pa)
    if d >= 0.0:
        return wrap_2pi(pa), d
    return wrap_2pi(pb), -d


@njit(cache=True)
def _circle_arc(ox, oy, ref, cx, cy, r):
    """(lo, span) of a circle as seen from o (full circle if o is inside)."""
    dx = cx - ox
    dy = cy - oy
    d = math.sqrt(dx * dx + dy * dy)
    if d <= r:
        return 0.0, TWO_PI
    a = math.asin(r / d)
    return wrap_2pi(math.atan2(dy, dx) - ref - a), 2.0 * a


# --------------------------------------------------------------------------- laser
@njit(cache=True)
def _cast_arc(lo, span, inc, n, ox, oy, cdir, sdir, kind, ax, ay, bx, by, r, who,
              ranges, hit):
    """Cast the beams whose angle lies in [lo, lo + span] (relative to angle_min, with
    a one-beam margin and the 2 pi images) against one circle (kind 0: centre (ax, ay),
    radius r) or segment (kind 1); keep the nearest hit per beam."""
    for shift in range(-1, 2):
        a = lo + shift * TWO_PI
        b = a + span
        i0 = max(int(math.ceil(a / inc)) - 1, 0)
        i1 = min(int(math.floor(b / inc)) + 1, n - 1)
        for i in range(i0, i1 + 1):
            if kind == 0:
                t = ray_circle(ox, oy, cdir[i], sdir[i], ax, ay, r)
            else:
                t = ray_segment(ox, oy, cdir[i], sdir[i], ax, ay, bx, by)
            if t < ranges[i]:
                ranges[i] = t
                hit[i] = who


@njit(cache=True)
def _scan_kernel(ox, oy, yaw, angle_min, inc, rel_cos, rel_sin, range_max, segs, pos, vel,
                 n_walk, body_r, legs, leg_r, leg_off, ranges, hit):
    n = rel_cos.shape[0]
    cy_ = math.cos(yaw)
    sy_ = math.sin(yaw)
    cdir = np.empty(n)
    sdir = np.empty(n)
    for i in range(n):
        cdir[i] = rel_cos[i] * cy_ - rel_sin[i] * sy_
        sdir[i] = rel_cos[i] * sy_ + rel_sin[i] * cy_
        ranges[i] = np.inf
        hit[i] = -2
    ref = yaw + angle_min
    for s in range(segs.shape[0]):
        ax, ay, bx, by = segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3]
        if _point_segment_distance(ox, oy, ax, ay, bx, by) > range_max:
            continue
        lo, span = _segment_arc(ox, oy, ref, ax, ay, bx, by)
        _cast_arc(lo, span, inc, n, ox, oy, cdir, sdir, 1, ax, ay, bx, by, 0.0, -1,
                  ranges, hit)
    reach = range_max + (leg_off + leg_r if legs else body_r)
    reach2 = reach * reach
    for j in range(n_walk):
        px = pos[j, 0]
        py = pos[j, 1]
        if (px - ox) ** 2 + (py - oy) ** 2 > reach2:
            continue
        if legs:
            vx = vel[j, 0]
            vy = vel[j, 1]
            sp = math.sqrt(vx * vx + vy * vy)
            hx, hy = (vx / sp, vy / sp) if sp > 1e-9 else (1.0, 0.0)
            for side in range(2):
                sg = 1.0 if side == 0 else -1.0
                cx = px - sg * leg_off * hy
                cyy = py + sg * leg_off * hx
                lo, span = _circle_arc(ox, oy, ref, cx, cyy, leg_r)
                _cast_arc(lo, span, inc, n, ox, oy, cdir, sdir, 0, cx, cyy, 0.0, 0.0,
                          leg_r, j, ranges, hit)
        else:
            lo, span = _circle_arc(ox, oy, ref, px, py, body_r)
            _cast_arc(lo, span, inc, n, ox, oy, cdir, sdir, 0, px, py, 0.0, 0.0, body_r, j,
                      ranges, hit)


def _check(owner: str, name: str, value, lo, hi, lo_open: bool = False) -> float:
    try:
        check_range(name, value, lo, hi, lo_open)
    except ValueError as e:
        raise ValueError(f"{owner}.{e}") from None
    return float(value)


def _check_pose(owner: str, pose) -> tuple[float, float, float]:
    p = np.asarray(pose, np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{owner}: pose: expected three finite numbers (x, y, yaw), got {pose!r}")
    if np.any(np.abs(p[:2]) > 1e7):
        raise ValueError(f"{owner}: pose: expected |x|, |y| <= 1e7 m, got {pose!r}")
    return float(p[0]), float(p[1]), float(p[2])


@dataclass
class LaserSpec:
    """A 2D lidar, as sensor_msgs/LaserScan describes it. Defaults [P]: 720 beams over
    the full circle, 0.1-10 m, 1 cm noise, 10 Hz (a common indoor lidar class)."""

    angle_min: float = -math.pi                    # rad, sensor frame
    angle_max: float = math.pi - TWO_PI / 720      # rad
    angle_increment: float = TWO_PI / 720          # rad
    range_min: float = 0.1                         # m
    range_max: float = 10.0                        # m
    noise_std: float = 0.01                        # m, sigma of the Gaussian range noise
    rate: float = 10.0                             # Hz (for the node that publishes it)
    body_radius: float = 0.2                       # m, a walker's body as a circle
    legs: bool = False                             # two leg circles instead of the body
    leg_radius: float = 0.06                       # m [P] a calf, ~12 cm across
    leg_offset: float = 0.1                        # m [P] half the gap of the leg centres

    def __post_init__(self) -> None:
        o = "laser"
        self.angle_min = _check(o, "angle_min", self.angle_min, -TWO_PI, TWO_PI)
        self.angle_max = _check(o, "angle_max", self.angle_max, -TWO_PI, TWO_PI)
        self.angle_increment = _check(o, "angle_increment", self.angle_increment, 1e-4,
                                      math.pi, lo_open=False)
        if not self.angle_max >= self.angle_min:
            raise ValueError(f"laser.angle_max: expected >= angle_min ({self.angle_min}), "
                             f"got {self.angle_max}")
        if self.angle_max - self.angle_min > TWO_PI + 1e-9:
            raise ValueError(f"laser.angle_max: expected angle_max - angle_min <= 2 pi, got "
                             f"{self.angle_max - self.angle_min}")
        self.range_min = _check(o, "range_min", self.range_min, 0.0, 1e3)
        self.range_max = _check(o, "range_max", self.range_max, 0.0, 1e3, lo_open=True)
        if not self.range_max > self.range_min:
            raise ValueError(f"laser.range_max: expected > range_min ({self.range_min}), "
                             f"got {self.range_max}")
        self.noise_std = _check(o, "noise_std", self.noise_std, 0.0, 10.0)
        self.rate = _check(o, "rate", self.rate, 0.0, 1000.0, lo_open=True)
        self.body_radius = _check(o, "body_radius", self.body_radius, 0.0, 5.0, lo_open=True)
        self.leg_radius = _check(o, "leg_radius", self.leg_radius, 0.0, 1.0, lo_open=True)
        self.leg_offset = _check(o, "leg_offset", self.leg_offset, 0.0, 2.0)
        if not isinstance(self.legs, (bool, np.bool_)):
            raise ValueError(f"laser.legs: expected true or false, got {self.legs!r}")
        self.legs = bool(self.legs)
        if self.n_beams > 100_000:
            raise ValueError(f"laser.angle_increment: expected at most 100000 beams, got "
                             f"{self.n_beams}")

    @property
    def n_beams(self) -> int:
        return int(math.floor((self.angle_max - self.angle_min) / self.angle_increment
                              + 1e-9)) + 1

    def beam_angles(self) -> np.ndarray:
        """Beam angles in the sensor frame, rad."""
        return self.angle_min + self.angle_increment * np.arange(self.n_beams)

    @classmethod
    def from_dict(cls, d: dict, owner: str = "laser") -> "LaserSpec":
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"{owner}: unknown field(s) {', '.join(sorted(unknown))}; "
                             f"known: {', '.join(sorted(known))}")
        return cls(**d)


class LaserScanner:
    """A seeded 2D lidar (see the module docstring)::

        scanner = LaserScanner(LaserSpec(range_max=8.0), rng=np.random.default_rng(seed))
        ranges, hits = scanner.scan(sensor_pose(robot.pose, mount), sim.segments,
                                    sim.state.pos, sim.state.vel)

    ``ranges`` (n,) float64 in metres (+inf no return, -inf too close); ``hits`` (n,)
    int64: the walker row each beam hit, -1 a border segment, -2 nothing.
    """

    def __init__(self, spec: LaserSpec | None = None, rng: np.random.Generator | None = None):
        self.spec = spec or LaserSpec()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        a = self.spec.beam_angles()
        self._cos = np.ascontiguousarray(np.cos(a))
        self._sin = np.ascontiguousarray(np.sin(a))

    def scan(self, pose, segments, positions, velocities=None, n: int | None = None,
             noise: bool = True):
        """Ranges of one scan from sensor pose (x, y, yaw) in the world frame."""
        sp = self.spec
        ox, oy, yaw = _check_pose("laser", pose)
        segs = _segments(segments)
        pos = _rows(positions)
        k = _count("laser", n, len(pos))
        # velocities give the legs' orientation; without legs the kernel never reads them
        vel = _rows(velocities) if (velocities is not None and sp.legs) else _NO_ROWS
        if sp.legs and len(vel) < k:
            vel = np.zeros((k, 2))
        m = len(self._cos)
        ranges = np.empty(m)
        hits = np.empty(m, np.int64)
        _scan_kernel(ox, oy, yaw, sp.angle_min, sp.angle_increment, self._cos, self._sin,
                     sp.range_max, segs, pos, vel, k, sp.body_radius, sp.legs,
                     sp.leg_radius, sp.leg_offset, ranges, hits)
        eps = np.zeros(m)
        if noise and sp.noise_std > 0.0:
            eps = self.rng.normal(0.0, sp.noise_std, m)
        far = ranges > sp.range_max
        near = ranges < sp.range_min
        ranges = np.clip(ranges + eps, sp.range_min, sp.range_max)
        ranges[far] = np.inf
        ranges[near] = -np.inf
        hits[far] = -2
        return ranges, hits


_NO_ROWS = np.zeros((0, 2))


def _count(owner: str, n, rows: int) -> int:
    """How many leading rows to use (all by default; the crowd arrays may be longer)."""
    if n is None:
        return rows
    if not 0 <= int(n) <= rows:
        raise ValueError(f"{owner}: n: expected 0 <= n <= {rows} (rows given), got {n!r}")
    return int(n)


def _segments(segments) -> np.ndarray:
    if segments is None:
        return np.zeros((0, 4))
    return np.ascontiguousarray(np.asarray(segments, np.float64).reshape(-1, 4))


def _rows(a) -> np.ndarray:
    if a is None:
        return np.zeros((0, 2))
    return np.ascontiguousarray(np.asarray(a, np.float64).reshape(-1, 2))


def sensor_pose(robot_pose, mount=(0.0, 0.0, 0.0)) -> tuple[float, float, float]:
    """World pose of a sensor mounted at (dx, dy, dyaw) in the robot's base frame."""
    x, y, th = (float(v) for v in robot_pose)
    dx, dy, dth = (float(v) for v in mount)
    c, s = math.cos(th), math.sin(th)
    return x + c * dx - s * dy, y + s * dx + c * dy, th + dth


# --------------------------------------------------------------------------- people
@njit(cache=True)
def _bin_arcs(lo, span, m, nbins):
    """CSR lists of the items whose arc [lo, lo + span] touches each angular bin (one
    bin of margin on each side, so rounding never drops an item)."""
    width = TWO_PI / nbins
    start = np.zeros(nbins + 1, np.int64)
    items = np.empty(0, np.int64)
    fill = np.empty(0, np.int64)
    for p in range(2):
        if p == 1:
            for b in range(nbins):
                start[b + 1] += start[b]
            items = np.empty(start[nbins], np.int64)
            fill = start[:-1].copy()
        for q in range(m):
            if span[q] >= TWO_PI - 2.0 * width:
                b0 = 0
                b1 = nbins - 1
            else:
                b0 = int(math.floor(lo[q] / width)) - 1
                b1 = int(math.floor((lo[q] + span[q]) / width)) + 1
            for b in range(b0, b1 + 1):
                bb = b % nbins
                if p == 0:
                    start[bb + 1] += 1
                else:
                    items[fill[bb]] = q
                    fill[bb] += 1
    return start, items


@njit(cache=True)
def _visible_kernel(ox, oy, yaw, fov_min, fov_span, range_max, segs, pos, n_walk, body_r,
                    occlusion, nbins):
    # walkers within reach: candidates (centre within range) and occluders (body within)
    reach = range_max + body_r
    near = np.empty(n_walk, np.int64)
    dist = np.empty(n_walk)
    m = 0
    for j in range(n_walk):
        d2 = (pos[j, 0] - ox) ** 2 + (pos[j, 1] - oy) ** 2
        if d2 <= reach * reach:
            near[m] = j
            dist[m] = math.sqrt(d2)
            m += 1
    # border segments within range, binned by the arc they cover
    ms = 0
    sidx = np.empty(segs.shape[0], np.int64)
    for s in range(segs.shape[0]):
        if _point_segment_distance(ox, oy, segs[s, 0], segs[s, 1], segs[s, 2],
                                   segs[s, 3]) <= range_max:
            sidx[ms] = s
            ms += 1
    slo = np.empty(ms)
    sspan = np.empty(ms)
    for q in range(ms):
        s = sidx[q]
        slo[q], sspan[q] = _segment_arc(ox, oy, yaw, segs[s, 0], segs[s, 1], segs[s, 2],
                                        segs[s, 3])
    s_start, s_items = _bin_arcs(slo, sspan, ms, nbins)
    # the shadows of the walkers near the sensor
    olo = np.empty(m)
    ospan = np.empty(m)
    for q in range(m):
        j = near[q]
        olo[q], ospan[q] = _circle_arc(ox, oy, yaw, pos[j, 0], pos[j, 1], body_r)
    if occlusion:
        o_start, o_items = _bin_arcs(olo, ospan, m, nbins)
    else:
        o_start, o_items = _bin_arcs(olo, ospan, 0, nbins)
    width = TWO_PI / nbins
    out = np.empty(m, np.int64)
    k = 0
    for q in range(m):
        if dist[q] > range_max:
            continue
        j = near[q]
        px = pos[j, 0]
        py = pos[j, 1]
        bearing = wrap_2pi(math.atan2(py - oy, px - ox) - yaw)
        if wrap_2pi(bearing - fov_min) > fov_span:
            continue
        b = min(int(bearing / width), nbins - 1)
        seen = True
        for jj in range(s_start[b], s_start[b + 1]):
            s = sidx[s_items[jj]]
            if segments_cross(ox, oy, px, py, segs[s, 0], segs[s, 1], segs[s, 2],
                              segs[s, 3]):
                seen = False
                break
        if seen and occlusion:
            for jj in range(o_start[b], o_start[b + 1]):
                qq = o_items[jj]
                if qq == q or dist[qq] >= dist[q]:
                    continue
                kk = near[qq]
                if _point_segment_distance(pos[kk, 0], pos[kk, 1], ox, oy, px, py) < body_r:
                    seen = False
                    break
        if seen:
            out[k] = j
            k += 1
    return np.sort(out[:k])


class Seen(NamedTuple):
    """Walkers a sensor sees: rows into the crowd arrays, positions (K, 2) and velocities
    (K, 2) in the sensor frame (x forward, y left)."""

    rows: np.ndarray
    xy: np.ndarray
    vxy: np.ndarray


def visible_walkers(pose, segments, positions, velocities=None, range_max: float = 10.0,
                    fov_min: float = -math.pi, fov_max: float = math.pi,
                    body_radius: float = 0.2, occlusion: bool = True,
                    n: int | None = None, bins: int = 720) -> Seen:
    """The walkers seen from sensor pose (x, y, yaw) (see the module docstring).

    A walker is seen when its centre is within ``range_max`` and at a bearing within
    [fov_min, fov_max] of the sensor's x axis, the segment from the sensor to the centre
    touches no border segment (``world.segments_cross``, closed) and, with ``occlusion``,
    passes through (closer than ``body_radius`` to the centre of) no other walker whose
    centre is nearer the sensor.
    """
    ox, oy, yaw = _check_pose("people", pose)
    pos = _rows(positions)
    k = _count("people", n, len(pos))
    span = float(fov_max) - float(fov_min)
    if not (math.isfinite(span) and 0.0 <= span <= TWO_PI + 1e-9):
        raise ValueError(f"people.fov_max: expected fov_min <= fov_max <= fov_min + 2 pi, "
                         f"got [{fov_min}, {fov_max}]")
    rows = _visible_kernel(ox, oy, yaw, float(wrap_2pi(float(fov_min))),
                           span if span < TWO_PI else TWO_PI + 1.0, float(range_max),
                           _segments(segments), pos, k, float(body_radius), bool(occlusion),
                           int(bins))
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, s], [-s, c]])          # world -> sensor
    xy = (pos[rows] - (ox, oy)) @ rot.T
    if velocities is None:
        vxy = np.zeros_like(xy)
    else:
        vxy = _rows(velocities)[rows] @ rot.T
    return Seen(rows, xy, vxy)


@dataclass
class PeopleSpec:
    """A people detector (the ``<robot>/people`` cloud). Defaults [P]."""

    range_max: float = 10.0       # m
    fov_min: float = -math.pi     # rad, sensor frame
    fov_max: float = math.pi      # rad
    body_radius: float = 0.2      # m, occluder size and the walker's body
    occlusion: bool = True        # hidden behind nearer walkers
    position_noise: float = 0.0   # m, sigma of Gaussian noise on x and y
    rate: float = 10.0            # Hz (for the node that publishes it)

    def __post_init__(self) -> None:
        o = "people"
        self.range_max = _check(o, "range_max", self.range_max, 0.0, 1e3, lo_open=True)
        self.fov_min = _check(o, "fov_min", self.fov_min, -TWO_PI, TWO_PI)
        self.fov_max = _check(o, "fov_max", self.fov_max, -TWO_PI, TWO_PI)
        if not self.fov_min <= self.fov_max <= self.fov_min + TWO_PI + 1e-9:
            raise ValueError(f"people.fov_max: expected fov_min <= fov_max <= fov_min + 2 pi,"
                             f" got [{self.fov_min}, {self.fov_max}]")
        self.body_radius = _check(o, "body_radius", self.body_radius, 0.0, 5.0, lo_open=True)
        self.position_noise = _check(o, "position_noise", self.position_noise, 0.0, 10.0)
        self.rate = _check(o, "rate", self.rate, 0.0, 1000.0, lo_open=True)
        if not isinstance(self.occlusion, (bool, np.bool_)):
            raise ValueError(f"people.occlusion: expected true or false, got {self.occlusion!r}")
        self.occlusion = bool(self.occlusion)


class PeopleDetector:
    """``visible_walkers`` with a spec and a seeded generator for position noise."""

    def __init__(self, spec: PeopleSpec | None = None, rng: np.random.Generator | None = None):
        self.spec = spec or PeopleSpec()
        self.rng = rng if rng is not None else np.random.default_rng(0)

    def detect(self, pose, segments, positions, velocities=None, n: int | None = None) -> Seen:
        sp = self.spec
        seen = visible_walkers(pose, segments, positions, velocities, sp.range_max,
                               sp.fov_min, sp.fov_max, sp.body_radius, sp.occlusion, n)
        if sp.position_noise > 0.0 and len(seen.rows):
            xy = seen.xy + self.rng.normal(0.0, sp.position_noise, seen.xy.shape)
            seen = Seen(seen.rows, xy, seen.vxy)
        return seen
