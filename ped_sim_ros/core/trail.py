"""Trail potential V_tr of the active walker model, [HMS94] diffgl, intdar, prod.

Model
-----
Each walker leaves footprints that decay with the durability T (diffgl)::

    dV_tr(r, t)/dt = -V_tr(r, t)/T + sum_b Q_b(r, t),
    Q_a(r, t)      = -q V_a{b[r - r_a(t)]},   V_a(b) = V0 exp(-b/sigma)          (prod)

with b the semi-minor axis of the ellipse of Eq7 stretched along the walker's own step
s_a = v_a * step_time (the same shape as its repulsive potential, ``forces.ellipse_b``,
opposite sign). The paper's discretisation of intdar is used literally::

    V_tr(r, t) = dt * sum_{n >= 1} Q(r, t - n dt) exp(-n dt / T)

so the field a walker feels at time t holds the footprints of all earlier steps but not
the one it is making now. The trail force -grad V_tr joins the equation of motion through
V_tot = V_B + V_int + V_tr: ``attach(sim)`` adds it to ``sim.extra_forces``.

Discretisation
--------------
* Grid: square cells of side ``resolution`` covering the bounds, origin = (xmin, ymin),
  cell (row, col) has its centre at origin + ((col + 0.5) res, (row + 0.5) res); row 0 is
  the bottom row (y = ymin), the nav_msgs/OccupancyGrid convention, so
  ``field().ravel()`` is the OccupancyGrid data order.
* Production: each walker's stamp is evaluated at the cell centres where b <= ``cutoff``
  (default 1.5 m = 5 sigma, where V_a has fallen to e^-5 = 0.7 % of V0). The mass the
  truncation loses, ``stamp_mass_lost``, is 4.0 % for a standing walker and 1.6 % for a
  walking one (s = 2.7 m). exp(-b/sigma) comes from a table of ``TABLE_SIZE`` + 1 values
  on [0, cutoff] with linear interpolation: relative error <= (h/sigma)^2/8 = 3e-6 for
  the defaults (h = cutoff / TABLE_SIZE), 2.5x faster than calling exp per cell.
* Time: the production Q(t_m) of step m is booked after the forces of step m were
  evaluated (the positions are snapshotted in the force hook), then the field decays by
  exp(-dt/T): after step m+1 the field is exp(-dt/T) [V_tr(t_m) + dt Q(t_m)] =
  V_tr(t_{m+1}), the discrete sum above, exactly.
* ``stride`` k > 1 uses the same sum with the trail time step k*dt: walker ``id`` stamps
  in step m when (m + id) % k == 0, with weight k*dt. The cost of production drops by k;
  k = 1 is the paper's scheme.
* Decay without a pass over the grid: the field is ``scale * raw``; a decay multiplies
  ``scale`` by exp(-dt/T) and a deposit adds w/scale to ``raw``. float64 keeps its 53-bit
  relative precision at any scale, so this changes nothing but the rounding (~1e-16
  relative). When ``scale`` falls below ``RENORM_BELOW`` (1e-100, after 230 T of
  simulated time) ``raw`` is multiplied by ``scale`` once and ``scale`` reset to 1, long
  before ``raw`` could overflow.
* Force: the gradient at each cell centre by central differences (one-sided at the grid
  edge, wrapped in x for periodic worlds), interpolated bilinearly between the four cell
  centres around the walker; no force outside the grid. O(N) per step.
* Parallel production without races: the walkers that stamp are sorted into bands of
  rows (columns when the grid is wider than tall) at least as wide as the largest stamp;
  a stamp that starts in band j stays inside bands j and j+1, so all even bands are
  stamped in parallel, then all odd bands. The order of additions per cell is the same
  with one thread or many: parallel and serial results are identical.

OccupancyGrid mapping (``to_occupancy``)
----------------------------------------
value = round(100 * min(1, -V_tr / V_ref)), int8 0..100, never -1; V_ref is fixed by the
parameters (``TrailParams.reference``: ``occupancy_ref``, else q T V0, the steady state
under one walker standing still for ever). The same V_tr gives the same value in every
frame.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .params import TrailParams

#: ``raw`` is rescaled into the field when the global decay factor drops below this.
RENORM_BELOW = 1e-100
#: Intervals of the exp(-b/sigma) table on [0, cutoff].
TABLE_SIZE = 2048
#: Fewer bands than this and production runs serially (nothing to share between cores).
MIN_PARALLEL_BANDS = 4


def stamp_mass_lost(step: float, cutoff: float, sigma: float) -> float:
    """Fraction of the footprint's integral int V_a(b) d^2r lost by cutting at b = cutoff.

    The ellipse of semi-minor axis b and focal distance s has area pi b sqrt(b^2 + s^2/4),
    so the integral is int_0^inf e^{-b/sigma} d[pi b sqrt(b^2 + s^2/4)] (numerically).
    For s = 0 this is (1 + c/sigma) e^{-c/sigma}: 4.0 % at c = 5 sigma.
    """
    b = np.linspace(0.0, max(60.0 * sigma, 2.0 * cutoff), 400001)
    area = np.pi * b * np.sqrt(b * b + 0.25 * step * step)
    dens = np.exp(-b / sigma) * np.gradient(area, b)
    tot = np.trapezoid(dens, b)
    m = b <= cutoff
    return float(1.0 - np.trapezoid(dens[m], b[m]) / tot)


def footprint_table(sigma: float, cutoff: float, size: int = TABLE_SIZE) -> np.ndarray:
    """exp(-b/sigma) at b = k cutoff/size, k = 0..size (the stamp's lookup table)."""
    return np.exp(-np.linspace(0.0, cutoff, size + 1) / sigma)


# --------------------------------------------------------------------------- kernels
@njit(cache=True, fastmath=True)
def _stamp_one(raw, x0, y0, res, periodic, px, py, sx, sy, bc, w, tab, fscale, tmp):
    """raw += w * exp(-b/sigma) at the cell centres with b(r - r_a; s) <= bc (Eq7, prod).

    The cells are found row by row from the ellipse b = bc itself (foci r_a and r_a + s,
    semi-axes A = sqrt(bc^2 + s^2/4) along s and bc across), so no cell outside the
    stamp is visited; b is then computed exactly from the two focal distances.
    """
    H, W = raw.shape
    M = tab.shape[0] - 1
    s2 = sx * sx + sy * sy
    A2 = bc * bc + 0.25 * s2
    sl = math.sqrt(s2)
    if sl > 0.0:
        ux = sx / sl
        uy = sy / sl
    else:
        ux = 1.0
        uy = 0.0
    cx = px + 0.5 * sx
    cy = py + 0.5 * sy
    iA2 = 1.0 / A2
    iB2 = 1.0 / (bc * bc)
    # (X ux + Y uy)^2 / A^2 + (Y ux - X uy)^2 / bc^2 <= 1 with X = x - cx, Y = y - cy
    a2 = ux * ux * iA2 + uy * uy * iB2
    a1c = 2.0 * ux * uy * (iA2 - iB2)
    a0c = uy * uy * iA2 + ux * ux * iB2
    hy = math.sqrt(A2 * uy * uy + bc * bc * ux * ux)
    r0 = max(int(math.ceil((cy - hy - y0) / res - 0.5)), 0)
    r1 = min(int(math.floor((cy + hy - y0) / res - 0.5)), H - 1)
    fmax = M - 1e-9
    for r in range(r0, r1 + 1):
        yc = y0 + (r + 0.5) * res
        Y = yc - cy
        a1 = a1c * Y
        a0 = a0c * Y * Y - 1.0
        disc = a1 * a1 - 4.0 * a2 * a0
        if disc < 0.0:
            continue
        sd = math.sqrt(disc)
        xa = cx + (-a1 - sd) / (2.0 * a2)
        xb = cx + (-a1 + sd) / (2.0 * a2)
        c0 = int(math.ceil((xa - x0) / res - 0.5))
        c1 = int(math.floor((xb - x0) / res - 0.5))
        if not periodic:
            c0 = max(c0, 0)
            c1 = min(c1, W - 1)
        m = c1 - c0 + 1
        if m <= 0:
            continue
        if m > W:
            m = W
        yy = yc - py
        yy2 = yy * yy
        ys2 = (yy - sy) * (yy - sy)
        xs = x0 + (c0 + 0.5) * res - px
        for k in range(m):                 # branch-free: vectorises
            xx = xs + k * res
            d1 = math.sqrt(xx * xx + yy2)
            d2 = math.sqrt((xx - sx) * (xx - sx) + ys2)
            a = d1 + d2
            qq = max(a * a - s2, 0.0)
            tmp[k] = min(0.5 * math.sqrt(qq) * fscale, fmax)
        row = raw[r]
        if periodic:
            for k in range(m):
                f = tmp[k]
                j = int(f)
                c = (c0 + k) % W
                row[c] += w * (tab[j] + (f - j) * (tab[j + 1] - tab[j]))
        else:
            for k in range(m):
                f = tmp[k]
                j = int(f)
                row[c0 + k] += w * (tab[j] + (f - j) * (tab[j + 1] - tab[j]))


@njit(cache=True)
def _assign_bands(pos, vel, ids, n, step_time, bc, origin, res, axis, band_rows, nb,
                  stride, phase):
    """Counting sort of the stamping walkers by the band where their stamp's box starts
    (along rows for axis 0, columns for axis 1). Returns (items, start)."""
    key = np.empty(n, np.int64)
    counts = np.zeros(nb + 1, np.int64)
    for i in range(n):
        if stride > 1 and (phase + ids[i]) % stride != 0:
            key[i] = -1
            continue
        sx = vel[i, 0] * step_time
        sy = vel[i, 1] * step_time
        A2 = bc * bc + 0.25 * (sx * sx + sy * sy)
        sl = math.sqrt(sx * sx + sy * sy)
        ux, uy = (sx / sl, sy / sl) if sl > 0.0 else (1.0, 0.0)
        if axis == 0:
            h = math.sqrt(A2 * uy * uy + bc * bc * ux * ux)
            lo = pos[i, 1] + 0.5 * sy - h
        else:
            h = math.sqrt(A2 * ux * ux + bc * bc * uy * uy)
            lo = pos[i, 0] + 0.5 * sx - h
        k = int(math.floor((lo - origin) / res - 0.5)) // band_rows
        k = min(max(k, 0), nb - 1)
        key[i] = k
        counts[k + 1] += 1
    for k in range(nb):
        counts[k + 1] += counts[k]
    items = np.empty(counts[nb], np.int64)
    fill = counts[:nb].copy()
    for i in range(n):
        k = key[i]
        if k >= 0:
            items[fill[k]] = i
            fill[k] += 1
    return items, counts


def _stamp_bands(raw, x0, y0, res, periodic, pos, vel, items, start, nb, parity,
                 step_time, bc, w, tab, fscale):
    """Stamp all walkers of the bands with index = parity (mod 2); bands of one parity
    never write to the same cell (module docstring), so they run in parallel."""
    W = raw.shape[1]
    nbp = (nb - parity + 1) // 2
    for jb in prange(nbp):
        j = 2 * jb + parity
        tmp = np.empty(W + 1)
        for ii in range(start[j], start[j + 1]):
            i = items[ii]
            _stamp_one(raw, x0, y0, res, periodic, pos[i, 0], pos[i, 1],
                       vel[i, 0] * step_time, vel[i, 1] * step_time, bc, w, tab, fscale,
                       tmp)


_stamp_bands_parallel = njit(parallel=True, cache=True)(_stamp_bands)
_stamp_bands_serial = njit(cache=True)(_stamp_bands)


@njit(cache=True)
def _grad_cell(raw, r, c, res, periodic):
    """Central-difference gradient of raw at cell centre (r, c); one-sided at edges."""
    H, W = raw.shape
    if periodic:
        cl = (c - 1) % W
        cr = (c + 1) % W
        gx = (raw[r, cr] - raw[r, cl]) / (2.0 * res)
    elif W == 1:
        gx = 0.0
    elif c == 0:
        gx = (raw[r, 1] - raw[r, 0]) / res
    elif c == W - 1:
        gx = (raw[r, W - 1] - raw[r, W - 2]) / res
    else:
        gx = (raw[r, c + 1] - raw[r, c - 1]) / (2.0 * res)
    if H == 1:
        gy = 0.0
    elif r == 0:
        gy = (raw[1, c] - raw[0, c]) / res
    elif r == H - 1:
        gy = (raw[H - 1, c] - raw[H - 2, c]) / res
    else:
        gy = (raw[r + 1, c] - raw[r - 1, c]) / (2.0 * res)
    return gx, gy


@njit(cache=True)
def _grad_at(raw, x0, y0, res, periodic, px, py):
    """Bilinear interpolation of the cell-centre gradients at (px, py); (0, 0, False)
    outside the grid."""
    H, W = raw.shape
    fx = (px - x0) / res
    fy = (py - y0) / res
    if fy < 0.0 or fy > H or not (fy == fy):
        return 0.0, 0.0, False
    if not periodic and (fx < 0.0 or fx > W):
        return 0.0, 0.0, False
    fx -= 0.5
    fy -= 0.5
    c0 = int(math.floor(fx))
    r0 = int(math.floor(fy))
    tx = fx - c0
    ty = fy - r0
    gx = 0.0
    gy = 0.0
    for dr in range(2):
        rr = min(max(r0 + dr, 0), H - 1)
        wy = ty if dr else 1.0 - ty
        for dc in range(2):
            cc = c0 + dc
            if periodic:
                cc = cc % W
            else:
                cc = min(max(cc, 0), W - 1)
            wgt = wy * (tx if dc else 1.0 - tx)
            ax, ay = _grad_cell(raw, rr, cc, res, periodic)
            gx += wgt * ax
            gy += wgt * ay
    return gx, gy, True


def _trail_force(raw, scale, x0, y0, res, periodic, pos, n, acc):
    """acc -= grad V_tr(r_a) = scale * grad raw, for every walker a (V_tot, Eq1)."""
    for i in prange(n):
        gx, gy, inside = _grad_at(raw, x0, y0, res, periodic, pos[i, 0], pos[i, 1])
        if inside:
            acc[i, 0] -= scale * gx
            acc[i, 1] -= scale * gy


_trail_force_parallel = njit(parallel=True, cache=True)(_trail_force)
_trail_force_serial = njit(cache=True)(_trail_force)


@njit(cache=True)
def _values_at(raw, x0, y0, res, periodic, pts, out):
    """Bilinear interpolation of raw between cell centres (NaN outside the grid)."""
    H, W = raw.shape
    for i in range(pts.shape[0]):
        fx = (pts[i, 0] - x0) / res
        fy = (pts[i, 1] - y0) / res
        if fy < 0.0 or fy > H or not (fy == fy) or (not periodic and (fx < 0.0 or fx > W)):
            out[i] = np.nan
            continue
        fx -= 0.5
        fy -= 0.5
        c0 = int(math.floor(fx))
        r0 = int(math.floor(fy))
        tx = fx - c0
        ty = fy - r0
        v = 0.0
        for dr in range(2):
            rr = min(max(r0 + dr, 0), H - 1)
            for dc in range(2):
                cc = (c0 + dc) % W if periodic else min(max(c0 + dc, 0), W - 1)
                v += (ty if dr else 1.0 - ty) * (tx if dc else 1.0 - tx) * raw[rr, cc]
        out[i] = v


@njit(cache=True)
def _cells_of(pos, n, x0, y0, res, H, W, periodic, out):
    """Flat cell index (row * W + col) of each walker, -1 outside the grid."""
    for i in range(n):
        c = int(math.floor((pos[i, 0] - x0) / res))
        r = int(math.floor((pos[i, 1] - y0) / res))
        if periodic:
            c = c % W
        if r < 0 or r >= H or c < 0 or c >= W:
            out[i] = -1
        else:
            out[i] = r * W + c


@njit(cache=True)
def _count_usage(usage, cells, n):
    flat = usage.reshape(-1)
    for i in range(n):
        if cells[i] >= 0:
            flat[cells[i]] += 1


# --------------------------------------------------------------------------- field
class TrailField:
    """The trail potential V_tr on a grid over ``bounds`` (see the module docstring).

    ``attach(sim)`` makes it part of a ``core.sim.Simulation``: the force -grad V_tr is
    added to every walker's acceleration and each step's footprints are produced and
    decayed. Without a simulation, ``produce`` / ``decay`` / ``add_force`` drive it.
    Parameters may change at run time through ``set_params``.
    """

    def __init__(self, params: TrailParams, bounds, periodic_x: bool = False,
                 parallel: bool = True):
        if not isinstance(params, TrailParams):
            raise ValueError(f"params: expected a TrailParams, got {type(params).__name__}")
        b = tuple(float(v) for v in bounds)
        if len(b) != 4 or not all(math.isfinite(v) for v in b) or not (
                b[2] > b[0] and b[3] > b[1]):
            raise ValueError(f"bounds: expected (xmin, ymin, xmax, ymax) with xmin < xmax "
                             f"and ymin < ymax, got {bounds}")
        self.bounds = b
        self.periodic_x = bool(periodic_x)
        self.parallel = bool(parallel)
        self.params = params
        self._snap = None
        self._build()

    # ------------------------------------------------------------ grid and params
    def _build(self) -> None:
        p = self.params
        res = p.resolution
        xmin, ymin, xmax, ymax = self.bounds
        lx, ly = xmax - xmin, ymax - ymin
        W = int(math.ceil(lx / res - 1e-9))
        H = int(math.ceil(ly / res - 1e-9))
        if self.periodic_x and abs(W * res - lx) > 1e-6 * res:
            raise ValueError(f"trail.resolution: expected a divisor of the periodic width "
                             f"{lx} m, got {res}")
        if H * W > 50_000_000:
            raise ValueError(f"trail.resolution: {res} m gives a {H}x{W} grid over the "
                             f"bounds; expected at most 5e7 cells")
        self.origin = (xmin, ymin)
        self.resolution = res
        self.shape = (H, W)
        self.raw = np.zeros((H, W))
        self.usage = np.zeros((H, W), np.int64)
        self.scale = 1.0
        self.renormalisations = 0
        self._table_key = None
        self._table()

    def _table(self) -> np.ndarray:
        p = self.params
        key = (p.sigma, p.cutoff)
        if key != self._table_key:
            self._tab = footprint_table(p.sigma, p.cutoff)
            self._table_key = key
        return self._tab

    def set_params(self, params: TrailParams) -> bool:
        """Adopt new parameters (ROS parameter change). A new ``resolution`` rebuilds the
        grid and clears the trails (returns True); everything else keeps the field."""
        if not isinstance(params, TrailParams):
            raise ValueError(f"params: expected a TrailParams, got {type(params).__name__}")
        regrid = params.resolution != self.params.resolution
        self.params = params
        if regrid:
            self._build()
        return regrid

    @property
    def reference(self) -> float:
        """V_ref of the OccupancyGrid mapping (``TrailParams.reference``)."""
        return self.params.reference

    def clear(self) -> None:
        """Erase all trails and the usage counts (the 'clear trails' service)."""
        self.raw[:] = 0.0
        self.usage[:] = 0
        self.scale = 1.0
        self._snap = None

    # ------------------------------------------------------------ dynamics
    def produce(self, pos, vel, n: int, dt: float, step_time: float, ids=None,
                step_index: int = 0) -> None:
        """Add the footprints of one step, dt * Q(r) = -dt q sum_a V_a{b[r - r_a]} (prod),
        s_a = v_a * step_time. With ``stride`` k only walkers with
        (step_index + id) % k == 0 stamp, with weight k*dt."""
        p = self.params
        n = int(n)
        if n <= 0 or p.q == 0.0:
            return
        pos = np.ascontiguousarray(pos, np.float64)
        vel = np.ascontiguousarray(vel, np.float64)
        k = p.stride
        if ids is None:
            ids = np.arange(n, dtype=np.int64)
        ids = np.ascontiguousarray(ids, np.int64)
        w = -p.q * p.V0 * dt * k / self.scale
        H, W = self.shape
        axis = 1 if (W > H and not self.periodic_x) else 0
        extent = W if axis == 1 else H
        vmax = float(np.sqrt(np.max(vel[:n, 0] ** 2 + vel[:n, 1] ** 2)))
        a_max = math.sqrt(p.cutoff ** 2 + 0.25 * (vmax * step_time) ** 2)
        band = int(math.ceil(2.0 * a_max / self.resolution)) + 2
        nb = max(extent // band, 1)
        origin = self.origin[1] if axis == 0 else self.origin[0]
        items, start = _assign_bands(pos, vel, ids, n, step_time, p.cutoff, origin,
                                     self.resolution, axis, band, nb, k, int(step_index))
        tab = self._table()
        fscale = (tab.shape[0] - 1) / p.cutoff
        kern = _stamp_bands_parallel if (self.parallel and nb >= MIN_PARALLEL_BANDS) \
            else _stamp_bands_serial
        x0, y0 = self.origin
        for parity in (0, 1):
            kern(self.raw, x0, y0, self.resolution, self.periodic_x, pos, vel, items,
                 start, nb, parity, step_time, p.cutoff, w, tab, fscale)

    def decay(self, dt: float) -> None:
        """V_tr *= exp(-dt/T) (diffgl), as one multiplication of the global scale."""
        self.scale *= math.exp(-dt / self.params.T)
        if self.scale < RENORM_BELOW:
            self.renormalise()

    def renormalise(self) -> None:
        """Fold the global scale into the grid (one pass); the field is unchanged."""
        self.raw *= self.scale
        self.scale = 1.0
        self.renormalisations += 1

    def add_force(self, pos, n: int, acc) -> None:
        """acc[:n] -= grad V_tr at pos[:n] (bilinear between cell-centre gradients)."""
        n = int(n)
        if n <= 0:
            return
        kern = _trail_force_parallel if (self.parallel and n >= 2000) else _trail_force_serial
        x0, y0 = self.origin
        kern(self.raw, self.scale, x0, y0, self.resolution, self.periodic_x,
             np.ascontiguousarray(pos, np.float64), n, acc)

    def count_usage(self, pos, n: int) -> None:
        """usage[cell] += 1 for the cell of each walker (walker steps per cell)."""
        cells = self.cells_of(pos, n)
        _count_usage(self.usage, cells, len(cells))

    def cells_of(self, pos, n: int | None = None) -> np.ndarray:
        """Flat cell index row * W + col of each position (-1 outside the grid)."""
        pos = np.ascontiguousarray(np.asarray(pos, np.float64).reshape(-1, 2))
        n = len(pos) if n is None else int(n)
        out = np.empty(n, np.int64)
        H, W = self.shape
        _cells_of(pos, n, self.origin[0], self.origin[1], self.resolution, H, W,
                  self.periodic_x, out)
        return out

    # ------------------------------------------------------------ simulation hooks
    def attach(self, sim) -> "TrailField":
        """Join ``sim``'s equation of motion: the force -grad V_tr (``sim.extra_forces``)
        and, after each step, production + decay + usage (``sim.post_step``). The
        trail follows ``self.params.enabled`` at every step (off: no force, frozen field).
        """
        if bool(getattr(sim, "periodic_x", False)) != self.periodic_x:
            raise ValueError(f"trail: the simulation has periodic_x={sim.periodic_x} but "
                             f"the trail field was built with periodic_x={self.periodic_x}")
        if tuple(float(v) for v in sim.bounds) != self.bounds:
            raise ValueError(f"trail: bounds {self.bounds} differ from the simulation's "
                             f"{tuple(sim.bounds)}")
        if self._force_hook in sim.extra_forces:
            return self
        sim.extra_forces.append(self._force_hook)
        sim.post_step.append(self._post_hook)
        return self

    def detach(self, sim) -> None:
        if self._force_hook in sim.extra_forces:
            sim.extra_forces.remove(self._force_hook)
        if self._post_hook in sim.post_step:
            sim.post_step.remove(self._post_hook)

    @classmethod
    def for_sim(cls, sim, params: TrailParams) -> "TrailField":
        """A field over ``sim``'s world, attached to it."""
        return cls(params, sim.bounds, periodic_x=sim.periodic_x,
                   parallel=getattr(sim, "parallel", True)).attach(sim)

    def _force_hook(self, sim, acc) -> None:
        if not self.params.enabled:
            return
        st = sim.state
        n = st.n
        self.add_force(st.raw("pos"), n, acc)
        # the state of this step, whose footprints are booked after the step (intdar)
        self._snap = (sim.steps, st.pos.copy(), st.vel.copy(), st.id.copy())

    def _post_hook(self, sim) -> None:
        if not self.params.enabled:
            return
        snap = self._snap
        if snap is not None and snap[0] == sim.steps - 1:
            self.produce(snap[1], snap[2], len(snap[1]), sim.params.dt,
                         sim.params.step_time, snap[3], snap[0])
        self._snap = None
        self.decay(sim.params.dt)
        if sim.state.n:
            self.count_usage(sim.state.raw("pos"), sim.state.n)

    # ------------------------------------------------------------ publishing
    def field(self) -> np.ndarray:
        """V_tr (m^2/s^2) as float32 (H, W), row 0 = bottom (y = origin y)."""
        return (self.raw * self.scale).astype(np.float32)

    def field64(self) -> np.ndarray:
        """V_tr as a float64 copy (same layout as ``field``)."""
        return self.raw * self.scale

    def to_occupancy(self, reference: float | None = None) -> np.ndarray:
        """int8 (H, W) in 0..100: round(100 min(1, -V_tr / V_ref)); never -1.

        V_ref = ``reference`` or the parameters' fixed ``TrailParams.reference``, so the
        same V_tr maps to the same value in every frame.
        """
        ref = self.reference if reference is None else float(reference)
        if not (ref > 0):
            raise ValueError(f"reference: expected a strength > 0 m^2/s^2, got {reference}")
        if math.isinf(ref):
            return np.zeros(self.shape, np.int8)
        depth = self.raw * (-self.scale / ref)
        np.clip(depth, 0.0, 1.0, out=depth)
        return np.rint(depth * 100.0).astype(np.int8)

    def values_at(self, points) -> np.ndarray:
        """V_tr interpolated bilinearly between cell centres (NaN outside the grid)."""
        pts = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 2))
        out = np.empty(len(pts))
        _values_at(self.raw, self.origin[0], self.origin[1], self.resolution,
                   self.periodic_x, pts, out)
        return out * self.scale

    def gradient_at(self, points) -> np.ndarray:
        """grad V_tr at the points, (k, 2), as the force uses it (zero outside)."""
        pts = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 2))
        acc = np.zeros((len(pts), 2))
        self.add_force(pts, len(pts), acc)
        return -acc

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x of the columns' centres (W,), y of the rows' centres (H,)."""
        H, W = self.shape
        x0, y0 = self.origin
        r = self.resolution
        return x0 + (np.arange(W) + 0.5) * r, y0 + (np.arange(H) + 0.5) * r

    def steady_depth(self, dt: float) -> float:
        """-V_tr at the cell under a walker standing still for ever, per unit V_a(b):
        dt sum_{n>=1} e^{-n dt/T} = dt / (e^{dt/T} - 1) (-> T for dt << T), times q V0."""
        p = self.params
        return p.q * p.V0 * dt / math.expm1(dt / p.T)
