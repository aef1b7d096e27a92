"""Where walkers go: destinations (an area or a fixed direction), routes through them,
the desired direction e_a of [HMS94] Eq3 and the arrival test, for
``sim.Simulation``.

A destination is a row of the numba tables (kind, param, radius, route): a rectangle
(x0, y0, x1, y1), a circle (x, y, r; a point is a circle of radius 0) or a direction
(ex, ey). e_a points at the nearest point of the area, or along the route field
(``routes.RouteField``, fast marching round the walls) where walls stand between.
The kernels run over chunks of rows on all cores or one (``threads.twins``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .routes import route_direction
from .threads import chunk, twins

#: destination kinds in the numba tables
RECT, CIRCLE, DIRECTION = 0, 1, 2


@dataclass
class Destination:
    """Where walkers head: an area (rect/circle/point) or a fixed direction."""

    kind: int
    param: tuple          # rect: x0,y0,x1,y1; circle: x,y,r; direction: ex,ey
    radius: float = 0.5   # arrival tolerance, m (distance to the area)
    route: int = -1       # index of the route field, -1 = straight line
    area: object = None   # the original Area object (for drawing, ROS replies)


@dataclass
class Route:
    destinations: list
    on_arrival: str = "remove"   # remove | loop | stop


def area_to_table(area, radius):
    """Map an Area-like object (kind + data) to a destination row."""
    kind = getattr(area, "kind", None)
    data = getattr(area, "data", None)
    if kind == "rect":
        x0, y0, x1, y1 = (float(v) for v in data)
        return RECT, (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))
    if kind == "circle":
        x, y, r = (float(v) for v in data)
        return CIRCLE, (x, y, r, 0.0)
    if kind == "point":
        x, y = (float(v) for v in data)
        return CIRCLE, (x, y, 0.0, 0.0)
    if kind == "polygon":
        pts = np.asarray(data, float)
        lo, hi = pts.min(0), pts.max(0)
        return RECT, (lo[0], lo[1], hi[0], hi[1])
    raise ValueError(f"unsupported destination area {area!r}")



@njit(cache=True)
def nearest_in_dest(px, py, kind, p):
    if kind == 0:
        return min(max(px, p[0]), p[2]), min(max(py, p[1]), p[3])
    dx = px - p[0]
    dy = py - p[1]
    d = math.sqrt(dx * dx + dy * dy)
    if d <= p[2] or d == 0.0:
        return px, py
    return p[0] + dx * p[2] / d, p[1] + dy * p[2] / d


@njit(cache=True)
def dest_distance(points, kind, param):
    """Distance from each point to a destination area (0 inside), as the kernels see it."""
    out = np.empty(points.shape[0])
    p = np.asarray(param, np.float64)
    for i in range(points.shape[0]):
        qx, qy = nearest_in_dest(points[i, 0], points[i, 1], kind, p)
        out[i] = math.sqrt((qx - points[i, 0]) ** 2 + (qy - points[i, 1]) ** 2)
    return out


def _desired(pos, dest, n, dkind, dparam, droute, rstack, rx0, ry0, rres, periodic, out,
             nchunk):
    """e_a of Eq3: towards the nearest point of the destination area, or along the route
    field where walls stand between (fast marching, routes.RouteField), or a fixed
    direction. Rows in ``nchunk`` chunks (threads.py)."""
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        for i in range(lo, hi):
            d = dest[i]
            k = dkind[d]
            if k == 2:
                out[i, 0] = dparam[d, 0]
                out[i, 1] = dparam[d, 1]
                continue
            px = pos[i, 0]
            py = pos[i, 1]
            r = droute[d]
            if r >= 0:
                gx, gy = route_direction(rstack[r], px, py, rx0, ry0, rres)
                if gx != 0.0 or gy != 0.0:
                    out[i, 0] = gx
                    out[i, 1] = gy
                    continue
            qx, qy = nearest_in_dest(px, py, k, dparam[d])
            dx = qx - px
            dy = qy - py
            nrm = math.sqrt(dx * dx + dy * dy)
            if nrm > 1e-9:
                out[i, 0] = dx / nrm
                out[i, 1] = dy / nrm
            else:
                out[i, 0] = 0.0
                out[i, 1] = 0.0


def _arrived(pos, dest, n, dkind, dparam, dradius, box, flag, nchunk):
    """flag[i] |= 1 where walker i reached its destination (within its radius), |= 2
    where it is outside ``box`` (xmin, ymin, xmax, ymax); rows in ``nchunk`` chunks."""
    bx0, by0, bx1, by1 = box
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        for i in range(lo, hi):
            px = pos[i, 0]
            py = pos[i, 1]
            f = 0
            if px < bx0 or px > bx1 or py < by0 or py > by1:
                f = 2
            d = dest[i]
            k = dkind[d]
            if k != 2:
                qx, qy = nearest_in_dest(px, py, k, dparam[d])
                if (qx - px) ** 2 + (qy - py) ** 2 <= dradius[d] ** 2:
                    f |= 1
            flag[i] = f


DESIRED = twins(_desired)
ARRIVED = twins(_arrived)
