"""Geometric primitives shared by the kernels and the readers; one implementation each.

Points are arrays of shape (N, 2); segments are rows ``x0, y0, x1, y1`` of an (M, 4)
array; grids are square cells of side ``cell`` from the origin ``(x0, y0)``. The scalar
functions are numba kernels that the force, border, route and trail kernels call; the
array functions (``as_points``, ``segments_intersect``, ``nearest_on_segments``) are
what areas, maps and the scenario checks use.

Cells
    ``cell_of`` (column, row) of a point, clamped onto the grid (a point outside counts
    in the border cell: monotone, so nobody is lost); ``cell_index`` the same cell as
    one flat index ``row * nx + column``; ``floor_cell`` the unclamped index along one
    axis, for callers that treat the outside themselves.
Periodic worlds
    ``minimum_image``: the shortest of the periodic images of a difference.
Bilinear lookup
    ``lower_corner`` splits grid coordinates into the sample below-left and the
    fractions towards the next samples; ``grid_index`` clamps (or wraps) a sample index;
    ``bilinear`` interpolates a grid with both.
Segments
    ``nearest_on_segment`` / ``nearest_on_segments`` (nearest point), and two crossing
    tests that differ on purpose: ``segments_intersect`` is closed (touching, ending on
    or running along a segment counts; the test for simple polygons and the scenario
    checks), ``segments_cross`` lets a move run along a wall (parallel moves never
    cross; the integrator's guard, ``borders.guard_crossings``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


# --------------------------------------------------------------------------- points
def as_points(points) -> np.ndarray:
    """``points`` as a float (N, 2) array; a single point (2,) becomes (1, 2)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1:
        p = p.reshape(1, -1)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points: expected an array of shape (N, 2), got shape {p.shape}")
    return p


# --------------------------------------------------------------------------- cells
@njit(cache=True)
def floor_cell(x, x0, cell):
    """Index of the cell holding coordinate x along one axis (not clamped)."""
    return int(math.floor((x - x0) / cell))


@njit(cache=True)
def cell_of(x, y, x0, y0, cell, nx, ny):
    """(column, row) of the cell holding (x, y), clamped onto the nx x ny grid."""
    cx = floor_cell(x, x0, cell)
    cy = floor_cell(y, y0, cell)
    cx = min(max(cx, 0), nx - 1)
    cy = min(max(cy, 0), ny - 1)
    return cx, cy


@njit(cache=True)
def cell_index(x, y, x0, y0, cell, nx, ny):
    """Flat index ``row * nx + column`` of the (clamped) cell holding (x, y)."""
    cx, cy = cell_of(x, y, x0, y0, cell, nx, ny)
    return cy * nx + cx


@njit(cache=True)
def minimum_image(d, period):
    """The periodic image of the difference d closest to 0 (|result| <= period / 2)."""
    return d - period * np.rint(d / period)


# --------------------------------------------------------------------------- bilinear
@njit(cache=True)
def lower_corner(u, v):
    """(c0, r0, tx, ty) for grid coordinates (u, v) in samples (sample (r, c) at u = c,
    v = r): the sample at the lower left and the fractions towards the next ones."""
    c0 = int(math.floor(u))
    r0 = int(math.floor(v))
    return c0, r0, u - c0, v - r0


@njit(cache=True)
def grid_index(k, n, periodic):
    """Sample index k onto 0..n-1: wrapped when ``periodic``, else clamped to the edge."""
    if periodic:
        return k % n
    return min(max(k, 0), n - 1)


@njit(cache=True)
def bilinear(grid, u, v, periodic):
    """Bilinear interpolation of grid[r, c] at grid coordinates (u, v) (``lower_corner``);
    samples beyond the edge are clamped (wrapped in c when ``periodic``)."""
    H, W = grid.shape
    c0, r0, tx, ty = lower_corner(u, v)
    val = 0.0
    for dr in range(2):
        rr = grid_index(r0 + dr, H, False)
        for dc in range(2):
            cc = grid_index(c0 + dc, W, periodic)
            val += (ty if dr else 1.0 - ty) * (tx if dc else 1.0 - tx) * grid[rr, cc]
    return val


# --------------------------------------------------------------------------- segments
@njit(cache=True)
def cross(ax, ay, bx, by):
    """z component of the cross product a x b."""
    return ax * by - ay * bx


@njit(cache=True)
def nearest_with_end(px, py, x0, y0, x1, y1):
    """(qx, qy, end): the nearest point of segment (x0,y0)-(x1,y1) to (px,py), and which
    end it is (0 start, 1 end, -1 inside the segment)."""
    ux = x1 - x0
    uy = y1 - y0
    l2 = ux * ux + uy * uy
    t = 0.0
    if l2 > 0.0:
        t = ((px - x0) * ux + (py - y0) * uy) / l2
        t = min(max(t, 0.0), 1.0)
    end = 0 if t <= 0.0 else (1 if t >= 1.0 else -1)
    return x0 + t * ux, y0 + t * uy, end


@njit(cache=True)
def nearest_on_segment(px, py, x0, y0, x1, y1):
    """Nearest point of segment (x0,y0)-(x1,y1) to (px,py)."""
    qx, qy, _ = nearest_with_end(px, py, x0, y0, x1, y1)
    return qx, qy


@njit(cache=True)
def point_segment_distance(px, py, x0, y0, x1, y1):
    """Distance from (px, py) to segment (x0,y0)-(x1,y1)."""
    qx, qy = nearest_on_segment(px, py, x0, y0, x1, y1)
    return math.sqrt((px - qx) ** 2 + (py - qy) ** 2)


@njit(cache=True)
def segments_cross(px, py, qx, qy, x0, y0, x1, y1):
    """True if the move p->q touches segment (x0,y0)-(x1,y1) (closed test, so ending
    exactly on a wall counts as crossing; a move parallel to the wall never does)."""
    rx, ry = qx - px, qy - py
    sx, sy = x1 - x0, y1 - y0
    den = cross(rx, ry, sx, sy)
    wx, wy = x0 - px, y0 - py
    if den == 0.0:
        return False  # parallel: a move along a wall does not pass through it
    t = cross(wx, wy, sx, sy) / den
    u = cross(wx, wy, rx, ry) / den
    return -1e-12 <= t <= 1.0 + 1e-12 and -1e-12 <= u <= 1.0 + 1e-12


@njit(cache=True)
def _touches(ax, ay, bx, by, cx, cy, dx, dy):
    """Closed segment test of ``segments_intersect`` for a-b against c-d."""
    o1 = cross(bx - ax, by - ay, cx - ax, cy - ay)
    o2 = cross(bx - ax, by - ay, dx - ax, dy - ay)
    o3 = cross(dx - cx, dy - cy, ax - cx, ay - cy)
    o4 = cross(dx - cx, dy - cy, bx - cx, by - cy)
    straddle = (np.sign(o1) * np.sign(o2) <= 0) and (np.sign(o3) * np.sign(o4) <= 0)
    boxes = (min(ax, bx) <= max(cx, dx) and min(cx, dx) <= max(ax, bx)
             and min(ay, by) <= max(cy, dy) and min(cy, dy) <= max(ay, by))
    return straddle and boxes


@njit(cache=True)
def _intersect_any(a, b, s, out):
    for i in range(a.shape[0]):
        for j in range(s.shape[0]):
            if _touches(a[i, 0], a[i, 1], b[i, 0], b[i, 1], s[j, 0], s[j, 1], s[j, 2],
                        s[j, 3]):
                out[i] = True
                break


def segments_intersect(p0, p1, segs) -> np.ndarray:
    """Does the move p0 -> p1 touch any of the segments ``segs`` (M, 4)?

    ``p0``, ``p1``: (2,) or (N, 2). Returns bool (N,). The test is closed: touching a
    segment, ending on it, or running along it (collinear overlap) counts. Orientation
    signs of both segments' end points plus a bounding-box overlap test, which also
    settles the collinear and degenerate (zero-length) cases exactly.
    """
    a = as_points(p0)
    b = as_points(p1)
    if len(a) != len(b):
        a, b = np.broadcast_arrays(a, b)
    s = np.ascontiguousarray(np.asarray(segs, dtype=np.float64).reshape(-1, 4))
    out = np.zeros(len(a), dtype=bool)
    if len(a) and len(s):
        _intersect_any(np.ascontiguousarray(a), np.ascontiguousarray(b), s, out)
    return out


@njit(cache=True)
def _nearest_all(p, s, q, dist, k):
    for i in range(p.shape[0]):
        px, py = p[i, 0], p[i, 1]
        best = 0.0
        for j in range(s.shape[0]):
            qx, qy = nearest_on_segment(px, py, s[j, 0], s[j, 1], s[j, 2], s[j, 3])
            d2 = (px - qx) ** 2 + (py - qy) ** 2
            # the first of equally near segments; NaN wins, as in numpy's argmin
            if j == 0 or d2 < best or (d2 != d2 and best == best):
                best = d2
                k[i] = j
                q[i, 0] = qx
                q[i, 1] = qy
        dist[i] = math.sqrt(best)


def nearest_on_segments(points, segs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point the nearest point of any segment: (nearest (N, 2), distance (N,),
    segment index (N,)). With no segments the distance is +inf and the index -1."""
    p = as_points(points)
    s = np.ascontiguousarray(np.asarray(segs, dtype=np.float64).reshape(-1, 4))
    if len(s) == 0:
        return p.copy(), np.full(len(p), np.inf), np.full(len(p), -1, dtype=np.int64)
    q = np.empty_like(p)
    dist = np.empty(len(p))
    k = np.zeros(len(p), dtype=np.int64)
    _nearest_all(np.ascontiguousarray(p), s, q, dist, k)
    return q, dist, k
