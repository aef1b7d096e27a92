"""Borders: what the walls do to walkers.

``BorderField``
    Every border is a set of straight segments: wall polylines, obstacle polygons, and
    the outline of the occupied cells of a Nav2 map (merged runs of cell edges,
    ``grid_outline_segments``). [HMS94] Eq4 lets a border repel from "the piece of the
    border that is nearest"; [HM95] sums such forces over the borders B. Which points
    count is decided per segment, by geometry alone, so the force does not depend on how
    an outline was split into walls, polylines or polygons (``border_points``):

    * a segment whose nearest point to the walker lies inside it counts (a wall the
      walker stands in front of);
    * a segment whose nearest point is one of its ends, V, counts only if no other
      segment touching V (sharing the vertex, or with V on it: a T-junction) is nearer
      to the walker; among segments equally near (all of them nearest at V) the one
      with the lowest index counts, so a vertex counts once.

    Consequences: a straight wall split anywhere gives the force of the unsplit wall
    (to rounding), walls that touch nothing the force of the per-object rule used
    before (bit for bit: one nearest point each); in a room corner both walls push (inside a
    right-angled corner a walker at (0.3, 0.3) m gets (11.2, 11.2) m/s^2 whether the
    room is one polyline or two walls); outside a convex corner (a pillar) the corner
    pushes once, from the vertex, and the force is continuous around it. At an inner
    corner wider than 90 degrees the two walls both push only inside the wedge between
    their normals at the vertex, so the force steps at the wedge's edges (by the far
    wall's U(d); docs/physics.md, "Borders").

    A bucket grid lists, per cell, the segments within reach, and a second list holds,
    per segment end, the segments touching it (within ``TOUCH`` m). Buckets are 0.5 m,
    or coarser in worlds so large that 0.5 m would make more than ``MAX_BUCKETS`` of
    them: every walker reads its bucket's start every step, and a start table larger
    than the cache turns that read into a miss (measured, the 20 km bench corridor of
    100,000 walkers, 1.1 million buckets of 0.5 m: the border part of the pair kernel
    58.6 ns per walker against 24 ns at 10,000 walkers; with 1 m buckets 34 ns, 2 m
    23 ns). The same buckets
    guard the integrator: a step that would cross a segment is cancelled
    (``guard_crossings``), so walkers never pass through walls, whatever the pressure.

The kernels take the field as the tuple ``BorderField.arrays()``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .space import (cell_index, floor_cell, nearest_with_end, point_segment_distance,
                    segments_cross)

#: A segment end closer than this (m) to another segment touches it: a shared vertex or
#: a T-junction (``border_points``). Far below any drawn gap, above map rounding.
TOUCH = 1e-6


# --------------------------------------------------------------------------- buckets
#: Bucket cells at most before the bucket side grows beyond its default (module
#: docstring): 2 MB of int64 starts.
MAX_BUCKETS = 262_144

@njit(cache=True)
def _build_buckets(segs, seg_obj, x0, y0, cell, nx, ny, reach):
    """CSR lists of the segments within ``reach`` of each bucket cell, sorted by object."""
    m = segs.shape[0]
    half_diag = cell * 0.7072
    counts = np.zeros(nx * ny + 1, np.int64)
    # two passes: count, then fill
    for p in range(2):
        if p == 1:
            for k in range(nx * ny):
                counts[k + 1] += counts[k]
            fill = counts[:-1].copy()
            out = np.empty(counts[-1], np.int64)
        for s in range(m):
            ax, ay, bx, by = segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3]
            lo_x = floor_cell(min(ax, bx) - reach, x0, cell) - 1
            hi_x = floor_cell(max(ax, bx) + reach, x0, cell) + 1
            lo_y = floor_cell(min(ay, by) - reach, y0, cell) - 1
            hi_y = floor_cell(max(ay, by) + reach, y0, cell) + 1
            for cy in range(max(lo_y, 0), min(hi_y, ny - 1) + 1):
                for cx in range(max(lo_x, 0), min(hi_x, nx - 1) + 1):
                    ccx = x0 + (cx + 0.5) * cell
                    ccy = y0 + (cy + 0.5) * cell
                    if point_segment_distance(ccx, ccy, ax, ay, bx, by) <= reach + half_diag:
                        k = cy * nx + cx
                        if p == 0:
                            counts[k + 1] += 1
                        else:
                            out[fill[k]] = s
                            fill[k] += 1
    # sort each bucket by object id (insertion sort: buckets are short)
    for k in range(nx * ny):
        a, b = counts[k], counts[k + 1]
        for i in range(a + 1, b):
            v = out[i]
            j = i - 1
            while j >= a and seg_obj[out[j]] > seg_obj[v]:
                out[j + 1] = out[j]
                j -= 1
            out[j + 1] = v
    return counts, out


@njit(cache=True)
def _build_touches(segs, start, items, x0, y0, cell, nx, ny):
    """CSR lists, per segment end (index 2 s + e, e = 0 start, 1 end), of the other
    segments within ``TOUCH`` of that end; the candidates are the bucket's segments."""
    m = segs.shape[0]
    counts = np.zeros(2 * m + 1, np.int64)
    out = np.empty(0, np.int64)
    for p in range(2):
        if p == 1:
            for k in range(2 * m):
                counts[k + 1] += counts[k]
            out = np.empty(counts[2 * m], np.int64)
            fill = counts[:-1].copy()
        for s in range(m):
            for e in range(2):
                ex = segs[s, 2 * e]
                ey = segs[s, 2 * e + 1]
                k = cell_index(ex, ey, x0, y0, cell, nx, ny)
                for jj in range(start[k], start[k + 1]):
                    o = items[jj]
                    if o == s:
                        continue
                    if point_segment_distance(ex, ey, segs[o, 0], segs[o, 1], segs[o, 2],
                                              segs[o, 3]) <= TOUCH:
                        if p == 0:
                            counts[2 * s + e + 1] += 1
                        else:
                            out[fill[2 * s + e]] = o
                            fill[2 * s + e] += 1
    return counts, out


@njit(cache=True)
def end_is_covered(px, py, s, end, d, segs, tstart, titems):
    """True if the end ``end`` of segment s, at distance d from (px, py), is left to a
    segment touching it: one nearer to the walker, or equally near with a lower index
    (the rule of the module docstring)."""
    for jj in range(tstart[2 * s + end], tstart[2 * s + end + 1]):
        o = titems[jj]
        do = point_segment_distance(px, py, segs[o, 0], segs[o, 1], segs[o, 2], segs[o, 3])
        if do < d or (do == d and o < s):
            return True
    return False


@njit(cache=True)
def border_points(px, py, k, borders, cutoff, out):
    """The border points that repel a walker at (px, py) in bucket k (module docstring):
    rows (dx, dy) = walker - point written to ``out``; returns how many."""
    segs, _, bstart, bitems, _, _, _, _, _, tstart, titems = borders
    m = 0
    for jj in range(bstart[k], bstart[k + 1]):
        s = bitems[jj]
        qx, qy, end = nearest_with_end(px, py, segs[s, 0], segs[s, 1], segs[s, 2],
                                       segs[s, 3])
        dx = px - qx
        dy = py - qy
        d = math.sqrt(dx * dx + dy * dy)
        if d > cutoff:
            continue
        if end >= 0 and end_is_covered(px, py, s, end, d, segs, tstart, titems):
            continue
        out[m, 0] = dx
        out[m, 1] = dy
        m += 1
    return m


class BorderField:
    """Segments of all borders with a bucket grid for O(1) lookups (see module doc)."""

    def __init__(self, segments: np.ndarray, objects: np.ndarray, bounds,
                 reach: float, bucket: float = 0.5):
        self.segs = np.ascontiguousarray(np.asarray(segments, np.float64).reshape(-1, 4))
        self.obj = np.ascontiguousarray(np.asarray(objects, np.int64).reshape(-1))
        if len(self.obj) != len(self.segs):
            raise ValueError("one object id per segment expected")
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
        # the side that keeps the grid within MAX_BUCKETS (margin of the default side)
        area = (xmax - xmin + 2 * (reach + bucket)) * (ymax - ymin + 2 * (reach + bucket))
        bucket = max(float(bucket), math.sqrt(area / MAX_BUCKETS))
        margin = reach + bucket
        self.x0, self.y0 = xmin - margin, ymin - margin
        self.cell = float(bucket)
        self.nx = max(int(math.ceil((xmax - xmin + 2 * margin) / bucket)), 1)
        self.ny = max(int(math.ceil((ymax - ymin + 2 * margin) / bucket)), 1)
        while self.nx * self.ny > 8_000_000:
            self.cell *= 2
            self.nx = max(int(math.ceil((xmax - xmin + 2 * margin) / self.cell)), 1)
            self.ny = max(int(math.ceil((ymax - ymin + 2 * margin) / self.cell)), 1)
        self.reach = float(reach)
        if len(self.segs):
            self.start, self.items = _build_buckets(self.segs, self.obj, self.x0, self.y0,
                                                    self.cell, self.nx, self.ny, self.reach)
            self.tstart, self.titems = _build_touches(self.segs, self.start, self.items,
                                                      self.x0, self.y0, self.cell, self.nx,
                                                      self.ny)
        else:
            self.start = np.zeros(self.nx * self.ny + 1, np.int64)
            self.items = np.zeros(0, np.int64)
            self.tstart = np.zeros(1, np.int64)
            self.titems = np.zeros(0, np.int64)

    @property
    def empty(self) -> bool:
        return len(self.segs) == 0

    def arrays(self):
        """The tuple the numba kernels take: (segs, obj, start, items, x0, y0, cell, nx,
        ny, tstart, titems); the segments of bucket k are items[start[k]:start[k + 1]],
        those touching end e of segment s titems[tstart[2s + e]:tstart[2s + e + 1]]."""
        return (self.segs, self.obj, self.start, self.items, self.x0, self.y0, self.cell,
                self.nx, self.ny, self.tstart, self.titems)

    def force_points(self, point) -> np.ndarray:
        """The vectors walker - border point of every point that repels a walker at
        ``point`` (``border_points``), within the reach of the buckets."""
        px, py = (float(v) for v in np.asarray(point, float).reshape(2))
        k = cell_index(px, py, self.x0, self.y0, self.cell, self.nx, self.ny)
        out = np.empty((max(len(self.items), 1), 2))
        m = border_points(px, py, k, self.arrays(), self.reach, out)
        return out[:m].copy()

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest border (inf where none within reach)."""
        pts = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 2))
        return _border_distance(pts, self.arrays())


@njit(cache=True)
def _border_distance(pts, borders):
    segs, obj, start, items, x0, y0, cell, nx, ny, _, _ = borders
    out = np.full(pts.shape[0], np.inf)
    for i in range(pts.shape[0]):
        k = cell_index(pts[i, 0], pts[i, 1], x0, y0, cell, nx, ny)
        for j in range(start[k], start[k + 1]):
            s = items[j]
            d = point_segment_distance(pts[i, 0], pts[i, 1], segs[s, 0], segs[s, 1],
                                       segs[s, 2], segs[s, 3])
            if d < out[i]:
                out[i] = d
    return out


@njit(cache=True)
def guard_crossings(old, pos, vel, n, borders):
    """Cancel any step old[i] -> pos[i] that touches a border (``borders``: the tuple
    ``BorderField.arrays()``): the walker stays where it was and keeps only the velocity
    component along the wall. Steps are shorter than the bucket reach, so the buckets of
    the old position hold every segment a step can touch. Returns the number of
    cancelled steps."""
    segs, _, bstart, bitems, bx0, by0, bcell, bnx, bny, _, _ = borders
    hits = 0
    if segs.shape[0] == 0:
        return 0
    for i in range(n):
        px, py = old[i, 0], old[i, 1]
        k = cell_index(px, py, bx0, by0, bcell, bnx, bny)
        for jj in range(bstart[k], bstart[k + 1]):
            s = bitems[jj]
            if segments_cross(px, py, pos[i, 0], pos[i, 1],
                              segs[s, 0], segs[s, 1], segs[s, 2], segs[s, 3]):
                pos[i, 0] = px
                pos[i, 1] = py
                sx, sy = segs[s, 2] - segs[s, 0], segs[s, 3] - segs[s, 1]
                l2 = sx * sx + sy * sy
                if l2 > 0.0:
                    vt = (vel[i, 0] * sx + vel[i, 1] * sy) / l2
                    vel[i, 0] = vt * sx
                    vel[i, 1] = vt * sy
                hits += 1
                break
    return hits


# --------------------------------------------------------------------------- map outlines
def grid_outline_segments(blocked: np.ndarray, x0: float, y0: float, res: float):
    """Segments along the outline of the blocked cells of a grid, with object ids.

    blocked[row, col], row 0 at y0 (ROS map convention). Cell edges between a blocked and
    a free cell (or the outside) are merged into maximal straight runs; the object id is
    the 8-connected component of blocked cells the edge belongs to.
    """
    blocked = np.ascontiguousarray(blocked, dtype=np.bool_)
    labels = _label8(blocked)
    segs, objs = _outline(blocked, labels, float(x0), float(y0), float(res))
    return segs, objs


@njit(cache=True)
def _label8(blocked):
    h, w = blocked.shape
    # int32: 12 bytes per cell instead of 24 (a 10,000 x 10,000 map: 1.2 GB less);
    # a grid has at most scenario.limits.MAX_MAP_CELLS = 1e8 < 2^31 cells
    labels = -np.ones((h, w), np.int32)
    stack = np.empty((h * w, 2), np.int32)
    nlab = 0
    for r in range(h):
        for c in range(w):
            if blocked[r, c] and labels[r, c] < 0:
                top = 0
                stack[0, 0] = r
                stack[0, 1] = c
                labels[r, c] = nlab
                top = 1
                while top > 0:
                    top -= 1
                    rr, cc = stack[top, 0], stack[top, 1]
                    for dr in range(-1, 2):
                        for dc in range(-1, 2):
                            r2, c2 = rr + dr, cc + dc
                            if 0 <= r2 < h and 0 <= c2 < w and blocked[r2, c2] \
                                    and labels[r2, c2] < 0:
                                labels[r2, c2] = nlab
                                stack[top, 0] = r2
                                stack[top, 1] = c2
                                top += 1
                nlab += 1
    return labels


@njit(cache=True)
def _outline(blocked, labels, x0, y0, res):
    h, w = blocked.shape
    cap = 16
    segs = np.empty((cap, 4))
    objs = np.empty(cap, np.int64)
    n = 0
    # horizontal edges: between row r-1 and r (y = y0 + r*res), for r in 0..h
    for side in range(2):
        lines = h + 1 if side == 0 else w + 1
        length = w if side == 0 else h
        for li in range(lines):
            run_start = -1
            run_lab = -1
            for k in range(length + 1):
                lab = -1
                if k < length:
                    if side == 0:
                        a = blocked[li - 1, k] if li - 1 >= 0 else False
                        b = blocked[li, k] if li < h else False
                        if a != b:
                            lab = labels[li - 1, k] if a else labels[li, k]
                    else:
                        a = blocked[k, li - 1] if li - 1 >= 0 else False
                        b = blocked[k, li] if li < w else False
                        if a != b:
                            lab = labels[k, li - 1] if a else labels[k, li]
                if lab != run_lab:
                    if run_lab >= 0:
                        if n == cap:
                            cap *= 2
                            s2 = np.empty((cap, 4))
                            s2[:n] = segs[:n]
                            segs = s2
                            o2 = np.empty(cap, np.int64)
                            o2[:n] = objs[:n]
                            objs = o2
                        if side == 0:
                            yy = y0 + li * res
                            segs[n, 0] = x0 + run_start * res
                            segs[n, 1] = yy
                            segs[n, 2] = x0 + k * res
                            segs[n, 3] = yy
                        else:
                            xx = x0 + li * res
                            segs[n, 0] = xx
                            segs[n, 1] = y0 + run_start * res
                            segs[n, 2] = xx
                            segs[n, 3] = y0 + k * res
                        objs[n] = run_lab
                        n += 1
                    run_start = k
                    run_lab = lab
    return segs[:n].copy(), objs[:n].copy()


def world_borders(bounds, walls, obstacles, occupancy, wall_cutoff: float):
    """(segments (M, 4), object of each segment, BorderField) of a world's walls
    (polylines), obstacles (polygons) and an occupancy grid's outline; each polyline,
    polygon and 8-connected piece of the grid is one border object."""
    segs, objs = [], []
    obj = 0
    for line in walls:
        if len(line) >= 2:
            segs.append(np.column_stack([line[:-1], line[1:]]))
            objs.append(np.full(len(line) - 1, obj))
            obj += 1
    for poly in obstacles:
        if len(poly) >= 3:
            closed = np.vstack([poly, poly[:1]])
            segs.append(np.column_stack([closed[:-1], closed[1:]]))
            objs.append(np.full(len(poly), obj))
            obj += 1
    if occupancy is not None:
        ms, mo = grid_outline_segments(occupancy.occupied_mask(), occupancy.origin[0],
                                       occupancy.origin[1], occupancy.resolution)
        if len(ms):
            segs.append(ms)
            objs.append(mo + obj)
    segments = np.vstack(segs) if segs else np.zeros((0, 4))
    objects = np.concatenate(objs) if objs else np.zeros(0, np.int64)
    reach = max(wall_cutoff, 0.6)  # >= the longest step, for the crossing guard
    return segments, objects, BorderField(segments, objects, bounds, reach)
