"""Borders and routes: what the walls do to walkers.

``BorderField``
    Every border is a set of straight segments: wall polylines, obstacle polygons, and
    the outline of the occupied cells of a Nav2 map (merged runs of cell edges). Each
    connected piece of border is one *border object*; following [HMS94] Eq4 ("the piece of
    the border that is nearest") each object repels from its nearest point only, and the
    objects' forces add ([HM95] sums over borders B). A bucket grid lists, per cell, the
    segments within reach, sorted by object, so a walker looks at a handful of segments.
    The same lists guard the integrator: a step that would cross a segment is cancelled
    (``guard_crossings``), so walkers never pass through walls, whatever the pressure.

``RouteField``
    The shortest walkable way to a destination: the arrival time of a front started at
    the goal, by first-order fast marching (Sethian 1996) on a grid, around cells closer
    than ``clearance`` to a wall. The desired direction e_a of Eq3 is -grad T, so walkers
    walk around walls instead of into them.
"""
from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

from .neighbours import cell_of


# --------------------------------------------------------------------------- borders
@njit(cache=True)
def nearest_on_segment(px, py, x0, y0, x1, y1):
    """Nearest point of segment (x0,y0)-(x1,y1) to (px,py)."""
    ux = x1 - x0
    uy = y1 - y0
    l2 = ux * ux + uy * uy
    t = 0.0
    if l2 > 0.0:
        t = ((px - x0) * ux + (py - y0) * uy) / l2
        t = min(max(t, 0.0), 1.0)
    return x0 + t * ux, y0 + t * uy


@njit(cache=True)
def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


@njit(cache=True)
def segments_cross(px, py, qx, qy, x0, y0, x1, y1):
    """True if the move p->q touches segment (x0,y0)-(x1,y1) (closed test, so ending
    exactly on a wall counts as crossing)."""
    rx, ry = qx - px, qy - py
    sx, sy = x1 - x0, y1 - y0
    den = _cross(rx, ry, sx, sy)
    wx, wy = x0 - px, y0 - py
    if den == 0.0:
        return False  # parallel: a move along a wall does not pass through it
    t = _cross(wx, wy, sx, sy) / den
    u = _cross(wx, wy, rx, ry) / den
    return -1e-12 <= t <= 1.0 + 1e-12 and -1e-12 <= u <= 1.0 + 1e-12


@njit(cache=True)
def _point_segment_dist(px, py, x0, y0, x1, y1):
    nx_, ny_ = nearest_on_segment(px, py, x0, y0, x1, y1)
    return math.sqrt((px - nx_) ** 2 + (py - ny_) ** 2)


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
            lo_x = int(math.floor((min(ax, bx) - reach - x0) / cell)) - 1
            hi_x = int(math.floor((max(ax, bx) + reach - x0) / cell)) + 1
            lo_y = int(math.floor((min(ay, by) - reach - y0) / cell)) - 1
            hi_y = int(math.floor((max(ay, by) + reach - y0) / cell)) + 1
            for cy in range(max(lo_y, 0), min(hi_y, ny - 1) + 1):
                for cx in range(max(lo_x, 0), min(hi_x, nx - 1) + 1):
                    ccx = x0 + (cx + 0.5) * cell
                    ccy = y0 + (cy + 0.5) * cell
                    if _point_segment_dist(ccx, ccy, ax, ay, bx, by) <= reach + half_diag:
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


class BorderField:
    """Segments of all borders with a bucket grid for O(1) lookups (see module doc)."""

    def __init__(self, segments: np.ndarray, objects: np.ndarray, bounds,
                 reach: float, bucket: float = 0.5):
        self.segs = np.ascontiguousarray(np.asarray(segments, np.float64).reshape(-1, 4))
        self.obj = np.ascontiguousarray(np.asarray(objects, np.int64).reshape(-1))
        if len(self.obj) != len(self.segs):
            raise ValueError("one object id per segment expected")
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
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
        else:
            self.start = np.zeros(self.nx * self.ny + 1, np.int64)
            self.items = np.zeros(0, np.int64)

    @property
    def empty(self) -> bool:
        return len(self.segs) == 0

    def arrays(self):
        """The tuple the numba kernels take."""
        return (self.segs, self.obj, self.start, self.items, self.x0, self.y0, self.cell,
                self.nx, self.ny)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest border (inf where none within reach)."""
        pts = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 2))
        return _border_distance(pts, *self.arrays())


@njit(cache=True)
def _border_distance(pts, segs, obj, start, items, x0, y0, cell, nx, ny):
    out = np.full(pts.shape[0], np.inf)
    for i in range(pts.shape[0]):
        k = bucket_of(pts[i, 0], pts[i, 1], x0, y0, cell, nx, ny)
        for j in range(start[k], start[k + 1]):
            s = items[j]
            d = _point_segment_dist(pts[i, 0], pts[i, 1], segs[s, 0], segs[s, 1],
                                    segs[s, 2], segs[s, 3])
            if d < out[i]:
                out[i] = d
    return out


@njit(cache=True)
def guard_crossings(old, pos, vel, n, segs, seg_obj, bstart, bitems, bx0, by0, bcell,
                    bnx, bny):
    """Cancel any step old[i] -> pos[i] that touches a border: the walker stays where it
    was and keeps only the velocity component along the wall. Steps are shorter than
    the bucket reach, so the buckets of the old position hold every segment a step can
    touch. Returns the number of cancelled steps."""
    hits = 0
    if segs.shape[0] == 0:
        return 0
    for i in range(n):
        px, py = old[i, 0], old[i, 1]
        k = bucket_of(px, py, bx0, by0, bcell, bnx, bny)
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


@njit(cache=True)
def bucket_of(px, py, x0, y0, cell, nx, ny):
    """Index of the bucket holding (px, py) (clamped onto the grid)."""
    cx, cy = cell_of(px, py, x0, y0, cell, nx, ny)
    return cy * nx + cx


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
    labels = -np.ones((h, w), np.int64)
    stack = np.empty((h * w, 2), np.int64)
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


# --------------------------------------------------------------------------- routes
class RouteField:
    """Arrival time T(x) of a front from the goal (fast marching); e = -grad T / |grad T|."""

    def __init__(self, bounds, borders: BorderField, goal_mask_fn, resolution: float = 0.2,
                 clearance: float = 0.25):
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
        self.res = float(resolution)
        self.x0, self.y0 = xmin, ymin
        self.nx = max(int(math.ceil((xmax - xmin) / self.res)), 2)
        self.ny = max(int(math.ceil((ymax - ymin) / self.res)), 2)
        cx = self.x0 + (np.arange(self.nx) + 0.5) * self.res
        cy = self.y0 + (np.arange(self.ny) + 0.5) * self.res
        gx, gy = np.meshgrid(cx, cy)
        centers = np.column_stack([gx.ravel(), gy.ravel()])
        if borders.empty:
            blocked = np.zeros(len(centers), bool)
        else:
            blocked = borders.distance(centers) < clearance
        goal = np.asarray(goal_mask_fn(centers), bool)
        if not goal.any():
            raise ValueError("destination covers no routing cell; make it larger than "
                             f"{self.res} m or lower the routing resolution")
        # Walls inflated by the clearance may swallow a goal next to a wall: keep goals.
        blocked &= ~goal
        self.blocked = blocked.reshape(self.ny, self.nx)
        self.T = _fast_march(self.blocked, goal.reshape(self.ny, self.nx), self.res)
        self.grad = _direction_field(self.T, self.res)

    def directions(self, pos: np.ndarray) -> np.ndarray:
        """Unit desired directions at pos (N,2); zero rows where no route is known."""
        out = np.zeros((len(pos), 2))
        _lookup(np.ascontiguousarray(pos, np.float64), self.grad, self.x0, self.y0,
                self.res, out)
        return out


def _fast_march(blocked: np.ndarray, goal: np.ndarray, h: float) -> np.ndarray:
    ny, nx = blocked.shape
    return _fmm(blocked, goal, h, ny, nx)


@njit(cache=True)
def _fmm(blocked, goal, h, ny, nx):
    inf = np.inf
    T = np.full((ny, nx), inf)
    state = np.zeros((ny, nx), np.int8)  # 0 far, 1 trial, 2 known
    heap = [(0.0, 0, 0)]
    heap.pop()
    for r in range(ny):
        for c in range(nx):
            if goal[r, c]:
                T[r, c] = 0.0
                state[r, c] = 1
                heapq.heappush(heap, (0.0, r, c))
    while len(heap) > 0:
        t, r, c = heapq.heappop(heap)
        if state[r, c] == 2 or t > T[r, c]:
            continue
        state[r, c] = 2
        for k in range(4):
            rr = r + (1 if k == 0 else -1 if k == 1 else 0)
            cc = c + (1 if k == 2 else -1 if k == 3 else 0)
            if rr < 0 or rr >= ny or cc < 0 or cc >= nx:
                continue
            if blocked[rr, cc] or state[rr, cc] == 2:
                continue
            a = inf
            if cc > 0 and state[rr, cc - 1] == 2:
                a = T[rr, cc - 1]
            if cc < nx - 1 and state[rr, cc + 1] == 2:
                a = min(a, T[rr, cc + 1])
            b = inf
            if rr > 0 and state[rr - 1, cc] == 2:
                b = T[rr - 1, cc]
            if rr < ny - 1 and state[rr + 1, cc] == 2:
                b = min(b, T[rr + 1, cc])
            if a > b:
                a, b = b, a
            # solve (t-a)^2 + (t-b)^2 = h^2 if both upwind, else t = a + h
            if b == inf or b - a >= h:
                tn = a + h
            else:
                tn = 0.5 * (a + b + math.sqrt(2.0 * h * h - (a - b) ** 2))
            if tn < T[rr, cc]:
                T[rr, cc] = tn
                state[rr, cc] = 1
                heapq.heappush(heap, (tn, rr, cc))
    return T


@njit(cache=True)
def _direction_field(T, h):
    """Unit vectors -grad T at cell centres (one-sided where a neighbour is blocked)."""
    ny, nx = T.shape
    g = np.zeros((ny, nx, 2))
    for r in range(ny):
        for c in range(nx):
            t = T[r, c]
            if not np.isfinite(t):
                continue
            best = 0.0
            gx = 0.0
            gy = 0.0
            # upwind differences: steepest descent towards the goal over 8 neighbours
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    if dr == 0 and dc == 0:
                        continue
                    rr, cc = r + dr, c + dc
                    if rr < 0 or rr >= ny or cc < 0 or cc >= nx:
                        continue
                    tn = T[rr, cc]
                    if not np.isfinite(tn):
                        continue
                    dist = h * math.sqrt(dr * dr + dc * dc)
                    slope = (t - tn) / dist
                    if slope > best:
                        best = slope
                        gx = dc / math.sqrt(dr * dr + dc * dc)
                        gy = dr / math.sqrt(dr * dr + dc * dc)
            # refine with central differences where both neighbours are reachable
            if 0 < c < nx - 1 and np.isfinite(T[r, c - 1]) and np.isfinite(T[r, c + 1]) \
                    and 0 < r < ny - 1 and np.isfinite(T[r - 1, c]) \
                    and np.isfinite(T[r + 1, c]):
                cx = -(T[r, c + 1] - T[r, c - 1])
                cy = -(T[r + 1, c] - T[r - 1, c])
                nrm = math.sqrt(cx * cx + cy * cy)
                # |grad T| = nrm / 2h is 1 on a proper front; well below 1 the cell sits
                # on a ridge where two ways are equally short (e.g. on the axis in front
                # of a symmetric block) and the central difference points into the
                # obstacle: keep the steepest-descent neighbour, which picks a side.
                if nrm > h:
                    gx = cx / nrm
                    gy = cy / nrm
            g[r, c, 0] = gx
            g[r, c, 1] = gy
    return g


@njit(cache=True)
def route_direction(grad, px, py, x0, y0, h):
    """Unit direction at (px, py) from a direction field grad (ny, nx, 2) sampled at cell
    centres: bilinear interpolation, renormalised. Where the four surrounding
    directions disagree by more than 90 degrees (a ridge between two equally short
    ways, where averaging would point straight at the obstacle between them) the
    nearest cell's direction is taken instead. Returns (0, 0) where nothing is known."""
    ny, nx = grad.shape[0], grad.shape[1]
    fx = (px - x0) / h - 0.5
    fy = (py - y0) / h - 0.5
    c0 = int(math.floor(fx))
    r0 = int(math.floor(fy))
    tx = fx - c0
    ty = fy - r0
    sx = 0.0
    sy = 0.0
    split = False
    for dr in range(2):
        for dc in range(2):
            r = min(max(r0 + dr, 0), ny - 1)
            c = min(max(c0 + dc, 0), nx - 1)
            w = (tx if dc else 1.0 - tx) * (ty if dr else 1.0 - ty)
            gx, gy = grad[r, c, 0], grad[r, c, 1]
            for dr2 in range(2):
                for dc2 in range(2):
                    r2 = min(max(r0 + dr2, 0), ny - 1)
                    c2 = min(max(c0 + dc2, 0), nx - 1)
                    if gx * grad[r2, c2, 0] + gy * grad[r2, c2, 1] < 0.0:
                        split = True
            sx += w * gx
            sy += w * gy
    if split:
        r = min(max(r0 + (1 if ty >= 0.5 else 0), 0), ny - 1)
        c = min(max(c0 + (1 if tx >= 0.5 else 0), 0), nx - 1)
        sx, sy = grad[r, c, 0], grad[r, c, 1]
    nrm = math.sqrt(sx * sx + sy * sy)
    if nrm > 1e-9:
        return sx / nrm, sy / nrm
    return 0.0, 0.0


@njit(cache=True)
def _lookup(pos, grad, x0, y0, h, out):
    """Desired directions at pos from a route's direction field (``route_direction``)."""
    for i in range(pos.shape[0]):
        out[i, 0], out[i, 1] = route_direction(grad, pos[i, 0], pos[i, 1], x0, y0, h)
