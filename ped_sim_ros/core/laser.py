"""A simulated 2D lidar: ``LaserSpec`` (what sensor_msgs/LaserScan describes) and the
seeded ``LaserScanner``.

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

Cost: each circle or segment within range is cast only on the beams inside the angle
it subtends as seen from the sensor (core/sensors.py, "Cost").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .sensors import (TWO_PI, as_rows, as_segments, check_field, check_pose, circle_arc,
                      ray_circle, ray_segment, row_count, segment_arc)
from .space import point_segment_distance
from .spec import from_fields

_NO_ROWS = np.zeros((0, 2))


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
        if point_segment_distance(ox, oy, ax, ay, bx, by) > range_max:
            continue
        lo, span = segment_arc(ox, oy, ref, ax, ay, bx, by)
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
                lo, span = circle_arc(ox, oy, ref, cx, cyy, leg_r)
                _cast_arc(lo, span, inc, n, ox, oy, cdir, sdir, 0, cx, cyy, 0.0, 0.0,
                          leg_r, j, ranges, hit)
        else:
            lo, span = circle_arc(ox, oy, ref, px, py, body_r)
            _cast_arc(lo, span, inc, n, ox, oy, cdir, sdir, 0, px, py, 0.0, 0.0, body_r, j,
                      ranges, hit)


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
        self.angle_min = check_field(o, "angle_min", self.angle_min, -TWO_PI, TWO_PI)
        self.angle_max = check_field(o, "angle_max", self.angle_max, -TWO_PI, TWO_PI)
        self.angle_increment = check_field(o, "angle_increment", self.angle_increment, 1e-4,
                                      math.pi, lo_open=False)
        if not self.angle_max >= self.angle_min:
            raise ValueError(f"laser.angle_max: expected >= angle_min ({self.angle_min}), "
                             f"got {self.angle_max}")
        if self.angle_max - self.angle_min > TWO_PI + 1e-9:
            raise ValueError(f"laser.angle_max: expected angle_max - angle_min <= 2 pi, got "
                             f"{self.angle_max - self.angle_min}")
        self.range_min = check_field(o, "range_min", self.range_min, 0.0, 1e3)
        self.range_max = check_field(o, "range_max", self.range_max, 0.0, 1e3, lo_open=True)
        if not self.range_max > self.range_min:
            raise ValueError(f"laser.range_max: expected > range_min ({self.range_min}), "
                             f"got {self.range_max}")
        self.noise_std = check_field(o, "noise_std", self.noise_std, 0.0, 10.0)
        self.rate = check_field(o, "rate", self.rate, 0.0, 1000.0, lo_open=True)
        self.body_radius = check_field(o, "body_radius", self.body_radius, 0.0, 5.0, lo_open=True)
        self.leg_radius = check_field(o, "leg_radius", self.leg_radius, 0.0, 1.0, lo_open=True)
        self.leg_offset = check_field(o, "leg_offset", self.leg_offset, 0.0, 2.0)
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
        return from_fields(cls, d, owner)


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
        ox, oy, yaw = check_pose("laser", pose)
        segs = as_segments(segments)
        pos = as_rows(positions)
        k = row_count("laser", n, len(pos))
        # velocities give the legs' orientation; without legs the kernel never reads them
        vel = as_rows(velocities) if (velocities is not None and sp.legs) else _NO_ROWS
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
