"""Neighbour search in O(N): a grid of square cells and the lists binned on it.

``CellGrid`` is the geometry (origin, cell side, counts; with ``periodic_x`` the columns
wrap and the cell side divides the period exactly). Two things are binned on it:

* ``CellGrid.pack`` lists each walker in every cell its interaction ellipse touches (the
  pair kernel, ``forces``, then scans a walker's own cell only). The list is built in
  parallel (``threads``): each chunk of walkers counts its insertions per cell, a prefix
  sum over (cell, chunk) gives every chunk its own slots, each chunk fills them. Within
  a cell the entries stand in walker order whatever the number of chunks, so the list,
  and everything computed from it, is the same on one thread and on many.
* ``CellGrid.order`` sorts the walkers themselves by cell (the same counting sort), the
  order ``Simulation`` keeps its state in (``state.CrowdState.permute``), so that the
  kernels read neighbours one after the other.

The lists hold rows (int32, 4 bytes an entry) into a per-walker source table
(x, y, s_x, s_y), not copies of the walkers: at 100,000 walkers and 14 entries per
walker that is 5.5 MB to write per step instead of 44 MB, and the rows of a cell, the
state being sorted, lie close together. Periodic worlds: columns wrap, x is wrapped into
the period, and the pair kernel takes the minimum image of each pair. Points outside the grid
are clamped into the border cells (``space.cell_of``); clamping is monotone, so nobody
is lost, only the border cells get fuller. The border buckets are ``borders.BorderField``'s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .space import cell_index, cell_of, floor_cell
from .threads import chunk, pick, thread_chunks, twins


@dataclass
class CellGrid:
    """Geometry of the cell list; the per-step lists are ``bin`` and ``pack``."""

    x0: float
    y0: float
    cell: float          # cell side in x and y (>= interaction radius)
    nx: int
    ny: int
    periodic_x: bool = False
    period: float = 0.0  # length of the periodic direction (x)

    @classmethod
    def covering(cls, bounds, radius: float, periodic_x: bool = False,
                 max_cells: int = 4_000_000) -> "CellGrid":
        xmin, ymin, xmax, ymax = bounds
        radius = max(float(radius), 1e-3)
        lx, ly = xmax - xmin, ymax - ymin
        if periodic_x:
            nx = max(int(lx // radius), 1)
            cell_x = lx / nx
            if nx < 3:
                # a periodic corridor this short cannot hold the interaction reach either
                # (Simulation checks the exact bound: twice the reach)
                raise ValueError(f"periodic corridor of length {lx} m is shorter than three "
                                 f"interaction radii ({radius:.2f} m)")
        else:
            cell_x = radius
            nx = max(int(math.ceil(lx / radius)), 1)
        ny = max(int(math.ceil(ly / radius)), 1)
        while nx * ny > max_cells:  # huge open worlds: coarser cells, still correct
            radius *= 2.0
            nx = max(int(math.ceil(lx / radius)), 1)
            ny = max(int(math.ceil(ly / radius)), 1)
            cell_x = lx / nx if periodic_x else radius
        # one cell side in x and y (cell_x == radius unless the period rounds it)
        return cls(float(xmin), float(ymin), float(cell_x), nx, ny, periodic_x,
                   float(lx) if periodic_x else 0.0)

    def __post_init__(self):
        self._buffers = {}

    def _buffer(self, name: str, shape: tuple, dtype) -> np.ndarray:
        """A work array of at least ``shape`` kept between steps (no fresh pages to fault
        in every step); grows by a quarter when too small, so a growing crowd
        reallocates rarely."""
        a = self._buffers.get(name)
        if a is None or a.shape[1:] != tuple(shape[1:]) or a.dtype != dtype:
            a = np.empty(shape, dtype)
        elif a.shape[0] < shape[0]:
            a = np.empty((max(shape[0], a.shape[0] + a.shape[0] // 4),) + tuple(shape[1:]),
                         dtype)
        self._buffers[name] = a
        return a

    def bin(self, pos: np.ndarray, n: int):
        """(cell_start (ncells+1,), order (n,)) for the first n rows of pos."""
        return bin_walkers(pos, n, self.x0, self.y0, self.cell, self.nx, self.ny)

    def order(self, pos: np.ndarray, n: int, threads: int = 1) -> np.ndarray:
        """The first n rows of pos sorted by cell (cells in ``strip_key`` order), a
        counting sort on ``threads`` chunks (stable, the same order for any number): row
        r of the sorted state is row order[r] of this one. A fresh array."""
        kern, nchunk = pick(_CELL_COUNT, n, threads, light=True)
        nkey = strip_keys(self.nx, self.ny)
        counts = self._buffer("order_counts", (nchunk, nkey), np.int64)
        start = self._buffer("order_start", (nkey + 1,), np.int64)
        key = self._buffer("key", (max(n, 1),), np.int64)
        order = np.empty(n, np.int64)
        kern(pos, n, self.x0, self.y0, self.cell, self.nx, self.ny, self.periodic_x,
             self.period, nchunk, counts, key)
        _scan(counts, nchunk, nkey, start, threads)
        _CELL_FILL[0 if nchunk > 1 else 1](n, nchunk, counts, key, order)
        return order

    def pack(self, pos: np.ndarray, vel: np.ndarray, n: int, step_time: float,
             b_cut: float, threads: int = 1) -> tuple:
        """The ellipse cell lists of the first n walkers with the grid, as the tuple the
        pair kernel takes: (cell_start, idx, src, maxc, x0, y0, cell, nx, ny, periodic,
        period). Cell k lists the walkers idx[cell_start[k]:cell_start[k+1]] (int32
        rows, in row order) whose ellipse box touches it; src[i] = (x, y, s_x, s_y) of
        walker i (x wrapped into the period); maxc is the longest list. Built on one
        chunk of walkers per thread (the same lists for any number). The arrays are
        this grid's work buffers: valid until the next ``pack``."""
        nchunk = thread_chunks(n, threads, per_thread=1)
        i = 0 if nchunk > 1 else 1
        ncell = self.nx * self.ny
        counts = self._buffer("counts", (nchunk, ncell), np.int64)
        start = self._buffer("start", (ncell + 1,), np.int64)
        span = self._buffer("span", (max(n, 1), 4), np.int32)
        src = self._buffer("src", (max(n, 1), 4), np.float64)
        _PACK_COUNT[i](pos, vel, n, step_time, b_cut, self.x0, self.y0, self.cell,
                       self.nx, self.ny, self.periodic_x, self.period, nchunk, span, src,
                       counts)
        kern, nranges = pick(_ROW_SUMS, ncell, threads, light=True)
        kern(counts, nchunk, self.nx, self.ny, min(nranges, self.ny))
        m, maxc = _scan(counts, nchunk, ncell, start, threads)
        idx = self._buffer("idx", (max(int(m), 1),), np.int32)
        _PACK_FILL[i](n, self.nx, self.periodic_x, nchunk, span, counts, idx)
        return (start, idx, src, int(maxc), self.x0, self.y0, self.cell, self.nx, self.ny,
                self.periodic_x, self.period)


@njit(cache=True)
def bin_walkers(pos, n, x0, y0, cell, nx, ny):
    """Counting sort of walkers into cells. Walkers of cell k are
    order[cell_start[k]:cell_start[k+1]]."""
    ncell = nx * ny
    counts = np.zeros(ncell + 1, np.int64)
    which = np.empty(n, np.int64)
    for i in range(n):
        k = cell_index(pos[i, 0], pos[i, 1], x0, y0, cell, nx, ny)
        which[i] = k
        counts[k + 1] += 1
    for k in range(ncell):
        counts[k + 1] += counts[k]
    fill = counts[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        k = which[i]
        order[fill[k]] = i
        fill[k] += 1
    return counts, order


# --------------------------------------------------------------------------- ellipses
def insertion_cell(cutoff_b: float) -> float:
    """Cell side of the interaction grid: each walker beta is listed in every cell that
    the bounding box of its interaction ellipse {b <= b_c} touches, so a walker alpha
    only scans its own cell. Smaller cells mean fewer false candidates but more
    insertions (about 14 per walker at 1.5 m, 5.4 at 3 m, HM95 step time 2 s); the
    lists hold 4-byte rows, so insertions are cheap. Measured (one thread, list build +
    pair kernel, best of 24, ms) for cells of 0.5 / 0.75 / 1 b_c: 10,000 walkers
    2.58 / 2.43 / 2.32 at 0.5 /m^2 and 4.55 / 4.64 / 4.61 at 2 /m^2; 100,000 walkers
    26.0 (0.75) / 25.0 (1) at 0.5 /m^2 and 46.5 / 47.7 at 2 /m^2: within 5 %; with
    40-byte copies in the lists (before) 0.75 b_c beat 1.5 b_c by 11 % at 2 /m^2.

    This is the side a world starts with; for crowds of ``Simulation.sort_min`` walkers
    or more ``choose_cell`` adapts it to the crowd's density at every sort (since the
    pair kernel scans every candidate, dense crowds gain from smaller cells)."""
    return max(0.5, 0.75 * cutoff_b)


#: Cell sides the interaction grid may take, as multiples of b_c (``choose_cell``).
CELL_FACTORS = (0.5, 0.625, 0.75, 0.875, 1.0, 1.25)
#: Cost of one list insertion relative to one candidate of the pair kernel
#: (``choose_cell``), fitted to the best cell side measured in the bench corridor
#: (10,000 walkers, two threads, interleaved runs): at 0.5 /m^2 1 b_c beat 0.75 b_c
#: (2.00 against 2.09 ms), which the model reproduces for a ratio above 0.57; at
#: 2 /m^2 0.5 b_c beat 0.75 b_c (3.57 against 3.71 ms), for a ratio below 0.80.
INSERTION_COST = 0.7
#: A new cell side is taken only if it is predicted cheaper by this fraction (the
#: model predicts about half the gains measured: 2 % where 4 % were measured).
CELL_SWITCH_GAIN = 0.01


def choose_cell(load, cell: float, b_cut: float) -> float:
    """The cell side (a multiple ``CELL_FACTORS`` of b_c, at least 0.5 m) predicted to
    make list build + pair kernel cheapest, given ``list_load``'s figures measured with
    the current side ``cell``; ``cell`` itself unless another is cheaper by
    ``CELL_SWITCH_GAIN``.

    Model, per walker: a walker's box W x H (its ellipse {b <= b_c}) touches about
    (W/c + 1)(H/c + 1) cells of side c (insertions), and alpha's cell lists the betas
    whose box centre lies in a (W + c) x (H + c) region around it (candidates), so
    cost(c) = INSERTION_COST * mean[(W/c + 1)(H/c + 1)] + rho * mean[(W + c)(H + c)],
    with the local density rho = (candidates per walker now) / mean[(W + cell)(H +
    cell)]: dense crowds want small cells (few false candidates), sparse ones large
    cells (few insertions)."""
    cand, boxes = load
    sides = [max(0.5, f * b_cut) for f in CELL_FACTORS]
    if cand <= 0.0:
        return cell
    W, H = boxes[:, 0], boxes[:, 1]
    region = float(np.mean((W + cell) * (H + cell)))
    rho = cand / max(region, 1e-12)

    def cost(c):
        return INSERTION_COST * float(np.mean((W / c + 1.0) * (H / c + 1.0))) + \
            rho * float(np.mean((W + c) * (H + c)))

    now = cost(cell)
    best = min(sides, key=cost)
    return best if cost(best) < (1.0 - CELL_SWITCH_GAIN) * now else cell


@njit(cache=True)
def list_load(pos, src, n, start, x0, y0, cell, nx, ny, periodic, period, b_cut,
              every):
    """(mean candidates per walker, boxes): the length of the list each walker's cell
    holds (what the pair kernel scans for it), averaged over every ``every``-th walker,
    and those walkers' ellipse boxes (W, H) = (2 hx, 2 hy) from the source table
    ``src``. Serial and in row order: the same figures on any number of threads."""
    m = (n + every - 1) // every
    boxes = np.empty((m, 2))
    tot = 0
    j = 0
    for i in range(0, n, every):
        xw = wrap_x(pos[i, 0], x0, period) if periodic else pos[i, 0]
        k = cell_index(xw, pos[i, 1], x0, y0, cell, nx, ny)
        tot += start[k + 1] - start[k]
        sx = src[i, 2]
        sy = src[i, 3]
        s2 = sx * sx + sy * sy
        a2 = b_cut * b_cut + 0.25 * s2
        ux2 = sx * sx / s2 if s2 > 0.0 else 1.0
        uy2 = sy * sy / s2 if s2 > 0.0 else 0.0
        boxes[j, 0] = 2.0 * math.sqrt(a2 * ux2 + b_cut * b_cut * uy2)
        boxes[j, 1] = 2.0 * math.sqrt(a2 * uy2 + b_cut * b_cut * ux2)
        j += 1
    return tot / max(m, 1), boxes


@njit(cache=True)
def _ellipse_box(px, py, vx, vy, step_time, b_cut):
    """Step s = v step_time, squared semi-major axis a^2, centre and half-widths (hx, hy)
    of the axis-aligned box around the ellipse {b <= b_c} of a walker at (px, py)."""
    sx = vx * step_time
    sy = vy * step_time
    s2 = sx * sx + sy * sy
    a2 = b_cut * b_cut + 0.25 * s2     # semi-major axis^2 of {b <= b_c}
    cx = px + 0.5 * sx
    cy = py + 0.5 * sy
    if s2 > 0.0:
        ux2 = sx * sx / s2
        uy2 = sy * sy / s2
    else:
        ux2 = 1.0
        uy2 = 0.0
    b2 = b_cut * b_cut
    hx = math.sqrt(a2 * ux2 + b2 * uy2)
    hy = math.sqrt(a2 * uy2 + b2 * ux2)
    return sx, sy, a2, cx, cy, hx, hy


@njit(cache=True)
def wrap_x(x, x0, period):
    """x moved into [x0, x0 + period) by whole periods (unchanged when already inside,
    so the kernels see the same number wherever they wrap it)."""
    if x < x0 or x >= x0 + period:
        x = x0 + (x - x0) % period
        if x >= x0 + period:   # (x - x0) % period rounded up to the period itself
            x = x0
    return x


def _scan_cells(counts, nrows, ncell, start, nranges):
    """counts[t, k] (insertions of chunk t < nrows into cell k) -> the first slot of
    chunk t in cell k, in place; start[k] = the first slot of cell k, start[ncell] = the
    total. Slots run cell by cell and, inside a cell, chunk by chunk. Two passes over
    ``nranges`` ranges of cells (totals, then slots), the ranges' offsets summed in
    between in range order. Returns (total, longest list)."""
    tot = np.zeros(nranges, np.int64)
    longest = np.zeros(nranges, np.int64)
    for c in prange(nranges):
        lo, hi = chunk(c, nranges, ncell)
        s = 0
        mx = 0
        for k in range(lo, hi):
            ck = 0
            for t in range(nrows):
                ck += counts[t, k]
            s += ck
            mx = max(mx, ck)
        tot[c] = s
        longest[c] = mx
    base = 0
    for c in range(nranges):
        b = tot[c]
        tot[c] = base
        base += b
    for c in prange(nranges):
        lo, hi = chunk(c, nranges, ncell)
        run = tot[c]
        for k in range(lo, hi):
            start[k] = run
            for t in range(nrows):
                ck = counts[t, k]
                counts[t, k] = run
                run += ck
    start[ncell] = base
    return base, longest.max()


def _scan(counts, nrows, ncell, start, threads):
    """``_scan_cells`` on the threads when there are enough cells to share."""
    kern, nranges = pick(_SCAN_CELLS, ncell, threads, light=True)
    return kern(counts, nrows, ncell, start, nranges)


@njit(cache=True)
def _box_columns(cx, hx, x0, cell, nx, periodic):
    """Columns [ix0, ix1] of the ellipse box around cx, clamped onto the grid; periodic:
    not clamped (column ix stands for ix mod nx), at most nx of them, so that no column
    lists a walker twice (the kernel takes the minimum image of each pair)."""
    ix0 = floor_cell(cx - hx, x0, cell)
    ix1 = floor_cell(cx + hx, x0, cell)
    if periodic:
        if ix1 - ix0 >= nx:
            ix0 = 0
            ix1 = nx - 1
    else:
        ix0 = min(max(ix0, 0), nx - 1)
        ix1 = min(max(ix1, 0), nx - 1)
    return ix0, ix1


def _pack_count(pos, vel, n, step_time, b_cut, x0, y0, cell, nx, ny, periodic, period,
                nchunk, span, src, counts):
    """Pass 1 of the ellipse lists: for each walker beta its row of the kernel's source
    table, src[i] = (x, y, s_x, s_y) (x wrapped into the period), and the box of its
    ellipse {b <= b_c} (centre r_b + s/2, semi-axes a = sqrt(b_c^2 + s^2/4) along s and
    b_c across) in cells, span[i] = (ix0, ix1, iy0, iy1); the insertions per (chunk,
    cell) as differences along each row of cells (+1 where a box's columns begin, -1
    after they end: two updates per row instead of one per cell, measured 0.34 -> 0.17
    ms at 10,000 walkers), summed up by ``_row_sums``."""
    ncell = nx * ny
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        for k in range(ncell):
            counts[t, k] = 0
        for i in range(lo, hi):
            xw = wrap_x(pos[i, 0], x0, period) if periodic else pos[i, 0]
            sx, sy, a2, cx, cy, hx, hy = _ellipse_box(xw, pos[i, 1], vel[i, 0], vel[i, 1],
                                                      step_time, b_cut)
            ix0, ix1 = _box_columns(cx, hx, x0, cell, nx, periodic)
            iy0 = min(max(floor_cell(cy - hy, y0, cell), 0), ny - 1)
            iy1 = min(max(floor_cell(cy + hy, y0, cell), 0), ny - 1)
            span[i, 0] = ix0
            span[i, 1] = ix1
            span[i, 2] = iy0
            span[i, 3] = iy1
            src[i, 0] = xw
            src[i, 1] = pos[i, 1]
            src[i, 2] = sx
            src[i, 3] = sy
            # columns a..b, wrapping once past the seam in a periodic world
            w0 = ix0 // nx if periodic else 0
            a = ix0 - w0 * nx
            b = ix1 - w0 * nx
            for iy in range(iy0, iy1 + 1):
                row = iy * nx
                counts[t, row + a] += 1
                if b + 1 < nx:
                    counts[t, row + b + 1] -= 1
                elif b >= nx:                      # wrapped: a..nx-1 and 0..b-nx
                    counts[t, row] += 1
                    if b + 1 - nx < nx:
                        counts[t, row + b + 1 - nx] -= 1


def _row_sums(counts, nrows, nx, ny, nranges):
    """Differences along the rows of cells (``_pack_count``) -> counts per cell, in
    place, for each of the ``nrows`` chunks; ``nranges`` ranges of rows."""
    for c in prange(nranges):
        lo, hi = chunk(c, nranges, ny)
        for t in range(nrows):
            for iy in range(lo, hi):
                run = 0
                for k in range(iy * nx, iy * nx + nx):
                    run += counts[t, k]
                    counts[t, k] = run


def _pack_fill(n, nx, periodic, nchunk, span, counts, idx):
    """Pass 2: each chunk writes the rows of its walkers into its own slots (``counts``
    holds them, from ``_scan_cells``), so a cell lists its walkers in walker order."""
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        for i in range(lo, hi):
            ix0 = span[i, 0]
            w0 = ix0 // nx if periodic else 0
            for iy in range(span[i, 2], span[i, 3] + 1):
                ix = ix0 - w0 * nx
                row = iy * nx
                for _ in range(ix0, span[i, 1] + 1):
                    j = counts[t, row + ix]
                    counts[t, row + ix] = j + 1
                    idx[j] = i
                    ix += 1
                    if ix == nx:
                        ix = 0


#: Width, in cells, of the strips of the walker order (``strip_key``).
STRIP = 8


@njit(cache=True)
def strip_key(ix, iy, nx, ny):
    """Place of cell (ix, iy) in the walker order: strips of ``STRIP`` columns one after
    the other, in a strip row by row, in a row column by column. Walkers that follow one
    another are then neighbours in x *and* y, whatever the shape of the world: the list
    build (``_pack_fill``) writes the slots of a few cells at a time, where with plain
    rows a long corridor (13,333 x 7 cells at 100,000 walkers) swept through 6 MB per
    row and wrote every cache line of the lists five times, from five rows apart
    (measured: 19 ms of list fill at 100,000 walkers, one thread, before this order)."""
    strip = ix // STRIP
    return strip * (STRIP * ny) + iy * STRIP + (ix - strip * STRIP)


def strip_keys(nx: int, ny: int) -> int:
    """Number of places of ``strip_key`` (nx rounded up to whole strips, times ny)."""
    return -(-nx // STRIP) * STRIP * ny


def _cell_count(pos, n, x0, y0, cell, nx, ny, periodic, period, nchunk, counts, key):
    """Pass 1 of ``CellGrid.order``: each walker's place (``strip_key`` of its cell; x
    wrapped in a periodic world) and the walkers per (chunk, place)."""
    nkey = counts.shape[1]
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        for k in range(nkey):
            counts[t, k] = 0
        for i in range(lo, hi):
            xw = wrap_x(pos[i, 0], x0, period) if periodic else pos[i, 0]
            ix, iy = cell_of(xw, pos[i, 1], x0, y0, cell, nx, ny)
            k = strip_key(ix, iy, nx, ny)
            key[i] = k
            counts[t, k] += 1


def _cell_fill(n, nchunk, counts, key, order):
    """Pass 2 of ``CellGrid.order``: order[slot] = row, slots from ``_scan_cells``. Stable:
    the walkers of one cell keep their order."""
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        for i in range(lo, hi):
            k = key[i]
            order[counts[t, k]] = i
            counts[t, k] += 1


_PACK_COUNT = twins(_pack_count)
_PACK_FILL = twins(_pack_fill)
_SCAN_CELLS = twins(_scan_cells)
_ROW_SUMS = twins(_row_sums)
_CELL_COUNT = twins(_cell_count)
_CELL_FILL = twins(_cell_fill)
