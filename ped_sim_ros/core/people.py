"""A people detector with occlusion: ``visible_walkers``, and ``PeopleDetector`` (a
``PeopleSpec`` and a seeded generator for position noise).

The walkers a sensor sees: centre within ``range_max`` and inside the field of view
[fov_min, fov_max] (sensor frame, rad), the sight line from the sensor to the
centre crossing no border segment and (``occlusion``, default on) passing through
no other walker's body circle that is nearer the sensor. Returned with their rows
and their positions and velocities in the sensor frame, what a
``<robot>/people`` PointCloud2 holds. Velocities are the walkers' ground velocities
expressed in the sensor's axes (rotated, not made relative to a moving robot).

Cost: each sight line is tested only against the occluders and segments listed in its
angular bin (core/sensors.py, "Cost").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from .sensors import (TWO_PI, as_rows, as_segments, check_field, check_pose, circle_arc,
                      row_count, segment_arc, wrap_2pi)
from .space import point_segment_distance, segments_cross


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
        if point_segment_distance(ox, oy, segs[s, 0], segs[s, 1], segs[s, 2],
                                   segs[s, 3]) <= range_max:
            sidx[ms] = s
            ms += 1
    slo = np.empty(ms)
    sspan = np.empty(ms)
    for q in range(ms):
        s = sidx[q]
        slo[q], sspan[q] = segment_arc(ox, oy, yaw, segs[s, 0], segs[s, 1], segs[s, 2],
                                        segs[s, 3])
    s_start, s_items = _bin_arcs(slo, sspan, ms, nbins)
    # the shadows of the walkers near the sensor
    olo = np.empty(m)
    ospan = np.empty(m)
    for q in range(m):
        j = near[q]
        olo[q], ospan[q] = circle_arc(ox, oy, yaw, pos[j, 0], pos[j, 1], body_r)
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
                if point_segment_distance(pos[kk, 0], pos[kk, 1], ox, oy, px, py) < body_r:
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
    ox, oy, yaw = check_pose("people", pose)
    pos = as_rows(positions)
    k = row_count("people", n, len(pos))
    span = float(fov_max) - float(fov_min)
    if not (math.isfinite(span) and 0.0 <= span <= TWO_PI + 1e-9):
        raise ValueError(f"people.fov_max: expected fov_min <= fov_max <= fov_min + 2 pi, "
                         f"got [{fov_min}, {fov_max}]")
    rows = _visible_kernel(ox, oy, yaw, float(wrap_2pi(float(fov_min))),
                           span if span < TWO_PI else TWO_PI + 1.0, float(range_max),
                           as_segments(segments), pos, k, float(body_radius), bool(occlusion),
                           int(bins))
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, s], [-s, c]])          # world -> sensor
    xy = (pos[rows] - (ox, oy)) @ rot.T
    if velocities is None:
        vxy = np.zeros_like(xy)
    else:
        vxy = as_rows(velocities)[rows] @ rot.T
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
        self.range_max = check_field(o, "range_max", self.range_max, 0.0, 1e3, lo_open=True)
        self.fov_min = check_field(o, "fov_min", self.fov_min, -TWO_PI, TWO_PI)
        self.fov_max = check_field(o, "fov_max", self.fov_max, -TWO_PI, TWO_PI)
        if not self.fov_min <= self.fov_max <= self.fov_min + TWO_PI + 1e-9:
            raise ValueError(f"people.fov_max: expected fov_min <= fov_max <= fov_min + 2 pi,"
                             f" got [{self.fov_min}, {self.fov_max}]")
        self.body_radius = check_field(o, "body_radius", self.body_radius, 0.0, 5.0, lo_open=True)
        self.position_noise = check_field(o, "position_noise", self.position_noise, 0.0, 10.0)
        self.rate = check_field(o, "rate", self.rate, 0.0, 1000.0, lo_open=True)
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
