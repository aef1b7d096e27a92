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
V_tot = V_B + V_int + V_tr: ``attach(sim)`` adds it to ``sim.extra_forces``
(``TrailParams.coupling = "force"``, the default).

Direction coupling (``coupling = "direction"``, [HKM97], [HSKM97])
------------------------------------------------------------------
The later active walker model lets trails turn the desired direction instead of pulling::

    e_a = [e_a^0 + kappa grad G_vis(r_a)] / |e_a^0 + kappa grad G_vis(r_a)|
    G_vis(r) = sum_r' e^{-|r - r'|/sigma_vis} G(r') / sum_r' e^{-|r - r'|/sigma_vis}
    G(r) = -V_tr(r) / (q T V0)

e_a^0 is the core's desired direction (route field), G the ground structure in units of
the steady depth under one walker standing still for ever (the OccupancyGrid scale, so
q cancels: only kappa = ``attractiveness`` (m) and sigma_vis = ``visibility`` (m) set
the coupling), G_vis what a walker sees of it within its visibility range. There is no
trail force, so the speed stays v0 and no pit can trap anyone. G_vis is one FFT
convolution of the grid (kernel cut at 5 sigma_vis, normalised by its sum, zero ground
outside the grid, wrapped in x for periodic worlds), recomputed every ``view_interval``
seconds; its gradient is interpolated like the force's. ``sideways`` keeps only the part
of the gradient across e_a^0 (a [P] variant: trails turn walkers by less than 90 degrees,
never back). ``saturation`` G_max makes production I (1 - G/G_max) as in HKM97. ``attach`` registers the turn
in ``sim.direction_hooks`` (called at the end of ``Simulation.desired_directions``).
``attractiveness = 0`` is the plain model bit for bit.

Discretisation
--------------
* Grid: square cells of side ``resolution`` covering the bounds, origin = (xmin, ymin),
  cell (row, col) has its centre at origin + ((col + 0.5) res, (row + 0.5) res); row 0 is
  the bottom row (y = ymin), the nav_msgs/OccupancyGrid convention, so
  ``field().ravel()`` is the OccupancyGrid data order.
* Production: each walker's stamp is evaluated at the cell centres where b <= ``cutoff``
  (default 1.5 m = 5 sigma, where V_a has fallen to e^-5 = 0.7 % of V0). The mass the
  truncation loses, ``stamp_mass_lost``, is 4.0 % for a standing walker and 1.6 % for a
  walking one (s = 2.7 m). exp(-b/sigma) is ``forces.exp_neg``, (Taylor_7(x/32))^32,
  x = b/sigma <= ``POLY_MAX``: relative error < 1e-7, branch-free, so each row of the
  stamp runs in SIMD lanes (30 % faster than a table, 2x faster than calling exp).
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
* Force: each stamp also adds its exact gradient, w grad e^{-b/sigma} = -(w/sigma)
  e^{-b/sigma} A (r d2 + t d1) / (4 b d1 d2), to two more grids (``graw_x``,
  ``graw_y``, same scale as ``raw``). At a walker the four cell-centre gradients
  around it are carried to it along their own log-gradient, G_c exp(g_c . (p - r_c)),
  g_c = G_c / V_c (exact where the field is locally exponential, as a footprint is
  away from its ridge; exponent cut at +-``EXTRAPOLATION_CLIP``), and weighted
  bilinearly; no force outside the grid. O(N) per step. Against the analytic
  gradient of the same footprints at the defaults (0.25 m, sigma = 0.3 m): median
  error 1.7 %, direction 0.24 deg for sparse footprints, 7.5 % / 0.1 deg beside a
  trail of 30 walkers, whose footprints' ridges (where the exact gradient flips)
  are denser than the grid (test/test_trail_force_accuracy.py; central differences of
  the cell values, used before: 20 % and 22 %). The gradient grids cost 30 % more
  production (bench, one thread). The lookup reads the four corners of the three
  grids by 2-d index (no row views, whose reference counts numba updates) and carries
  them without a branch or a libm call: 108 -> 44 ns per walker (one thread, warm
  cache; in a step, where the grids come from memory, about 70-100 ns). The direction
  coupling still differentiates G_vis (smooth) by central differences (``_grad_at``).
* Cost. A stamp evaluates b, grad b and exp(-b/sigma) at every cell of its ellipse,
  about 120 cells at the defaults (3 square roots and a division each, in SIMD lanes,
  the rows padded to whole lanes): 0.7-0.9 us per walker and step on one core,
  5-7 ns per cell, of which the divider is about a fifth (measured without it). This,
  not the decay (one multiplication, above) or the lookup, is the trail's cost;
  ``stride`` divides it (docs/performance.md has the figures and the accuracy of
  each stride).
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

Length: about 930 lines, over the house's 600, because the trail field is one model
whose kernels (stamp, production bands, gradient, turn) all follow the discretisation
above and share its grid convention; this docstring is the one place that explains
them, so they stay beside it.
"""
from __future__ import annotations

import math
import types

import numpy as np
from numba import njit, prange

from .forces import exp_neg
from .params import TrailParams
from .space import bilinear, floor_cell, grid_index, lower_corner

#: ``raw`` is rescaled into the field when the global decay factor drops below this.
RENORM_BELOW = 1e-100
#: Largest b/sigma (cutoff/sigma) for the polynomial exponential ``forces.exp_neg``; beyond,
#: math.exp is called per cell.
POLY_MAX = 10.0
#: Semi-minor axis (m) below which the stamped gradient is scaled down (``_footprint_cell``).
STAMP_B_MIN = 1e-4
#: Largest |g_c . (p - r_c)| of the carried corner gradients (``_stored_gradient_at``):
#: over the at most sqrt(2) res = 0.35 m from a corner a footprint e^{-b/sigma} changes
#: by e^{0.35/0.3} = e^{1.2} (|grad b| ~ 1); next to a footprint's focus |grad b| is
#: unbounded and the exponent is cut here [P].
EXTRAPOLATION_CLIP = 2.0
EXP_CLIP = math.exp(EXTRAPOLATION_CLIP)
#: From this many stamping walkers production runs on all cores (measured on 2 cores:
#: 125 stamps 0.06 ms vs 0.10 ms on one; below, waking the threads is not worth it).
PARALLEL_MIN_WALKERS = 100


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


# --------------------------------------------------------------------------- kernels
@njit(cache=True, fastmath=True, error_model="numpy", inline="always")
def _footprint_cell(xx, yy, sx, sy, s2):
    """(b, d b/dx, d b/dy) of the footprint at r = (xx, yy) from the walker, step s
    (Eq7): grad b = A/(4b) (r/d1 + t/d2) = A (r d2 + t d1) / (4 b d1 d2), t = r - s, one
    division per cell. b is the plain formula (its cancellation matters only within
    ~1e-7 m of the focal segment) and clamped at ``STAMP_B_MIN`` in the gradient: a
    cell centre that close to a footprint's ridge (rare: the ridge must pass within
    1e-4 m of it) gets a gradient scaled by b / STAMP_B_MIN, where the force is
    interpolated across the ridge anyway. Zero at the foci. Branch-free."""
    dx2 = xx - sx
    dy2 = yy - sy
    d1 = math.sqrt(xx * xx + yy * yy)
    d2 = math.sqrt(dx2 * dx2 + dy2 * dy2)
    a = d1 + d2
    b = 0.5 * math.sqrt(max(a * a - s2, 0.0))
    rk = a / (4.0 * max(b, STAMP_B_MIN) * max(d1 * d2, 1e-300))
    return b, rk * (xx * d2 + dx2 * d1), rk * (yy * d2 + dy2 * d1)


@njit(cache=True, fastmath=True, error_model="numpy")
def _stamp_one(raw, gxr, gyr, x0, y0, res, periodic, px, py, sx, sy, bc, w, inv_sigma,
               poly, sat):
    """raw += w exp(-b/sigma) and (gxr, gyr) += its exact gradient, w grad exp(-b/sigma),
    at the cell centres with b(r - r_a; s) <= bc (Eq7, prod).

    The cells are found row by row from the ellipse b = bc itself (foci r_a and r_a + s,
    semi-axes A = sqrt(bc^2 + s^2/4) along s and bc across), so no cell outside the
    stamp is visited; b and grad b are then computed exactly from the two focal
    distances (``_footprint_cell``). With ``poly`` the exponential is ``forces.exp_neg``
    (branch-free, the row loop vectorises). ``sat`` > 0: saturation [HKM97]
    I (1 - G/G_max), the deposit (and its gradient) is multiplied by max(1 + sat * raw,
    0) with sat = scale / (q T V0 G_max); sat = 0 multiplies by 1.0 exactly (the
    unsaturated field bit for bit).
    """
    H, W = raw.shape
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
        if c1 - c0 >= W:
            c1 = c0 + W - 1
        yy = yc - py
        row = raw[r]
        grow = gxr[r]
        hrow = gyr[r]
        # in a periodic world the interval may wrap: up to three pieces, each inside the
        # grid, each at its own image (offset o*W columns)
        for o in range(-1, 2) if periodic else range(0, 1):
            lo = max(c0 - o * W, 0)
            hi = min(c1 - o * W, W - 1)
            if hi < lo:
                continue
            xs = x0 + (lo + o * W + 0.5) * res - px
            # error_model="numpy": no zero-division checks, so these loops run in SIMD
            # lanes (the divisors are bounded away from zero anyway). The piece is
            # padded to whole SIMD blocks of 4 cells to its right, the padding's
            # deposit multiplied by 0.0 (the cells keep their values exactly), so that
            # no scalar remainder runs: 1-3 cells of it, latency-bound, cost as much as
            # the vector part of a 12-cell row (7-10 % of the stamp, 10,000 stamps).
            m = hi - lo + 1
            mp = (m + 3) // 4 * 4
            if poly and lo + mp <= W:
                for k in range(mp):
                    bb, gbx, gby = _footprint_cell(xs + k * res, yy, sx, sy, s2)
                    keep = 1.0 if k < m else 0.0
                    # min(): exp_neg's argument bounded in the padding (exact below)
                    dv = w * exp_neg(min(bb * inv_sigma, 4.0 * POLY_MAX)) * max(
                        1.0 + sat * row[lo + k], 0.0) * keep
                    row[lo + k] += dv
                    grow[lo + k] -= dv * inv_sigma * gbx
                    hrow[lo + k] -= dv * inv_sigma * gby
            elif poly:
                for k in range(m):
                    bb, gbx, gby = _footprint_cell(xs + k * res, yy, sx, sy, s2)
                    dv = w * exp_neg(bb * inv_sigma) * max(1.0 + sat * row[lo + k], 0.0)
                    row[lo + k] += dv
                    grow[lo + k] -= dv * inv_sigma * gbx
                    hrow[lo + k] -= dv * inv_sigma * gby
            else:
                for k in range(hi - lo + 1):
                    bb, gbx, gby = _footprint_cell(xs + k * res, yy, sx, sy, s2)
                    dv = w * math.exp(-bb * inv_sigma) * max(1.0 + sat * row[lo + k], 0.0)
                    row[lo + k] += dv
                    grow[lo + k] -= dv * inv_sigma * gbx
                    hrow[lo + k] -= dv * inv_sigma * gby


def _production(raw, gxr, gyr, usage, x0, y0, res, periodic, spos, svel, sid, ns,
                step_time, bc, w, inv_sigma, poly, stride, phase, axis, cpos, nc, sat):
    """One step of production (prod): the footprints of the ns snapshotted walkers
    (``stride``: only those with (phase + id) % stride == 0), then the usage count of
    the nc walkers at their new cells. Bands (module docstring) make the two prange
    loops race-free: bands of one parity never touch the same cell."""
    H, W = raw.shape
    # --- bands: size >= the tallest stamp box along ``axis``
    v2 = 0.0
    for i in range(ns):
        v2 = max(v2, svel[i, 0] ** 2 + svel[i, 1] ** 2)
    smax = math.sqrt(v2) * step_time
    # bands of columns are 3 wider: a stamp's rows are padded by up to 3 cells to the
    # right (``_stamp_one``)
    band = int(math.ceil(2.0 * math.sqrt(bc * bc + 0.25 * smax * smax) / res)) + (
        5 if axis == 1 else 2)
    extent = W if axis == 1 else H
    nb = max(extent // band, 1)
    origin = x0 if axis == 1 else y0
    key = np.empty(ns, np.int64)
    start = np.zeros(nb + 1, np.int64)
    for i in range(ns):
        if stride > 1 and (phase + sid[i]) % stride != 0:
            key[i] = -1
            continue
        sx = svel[i, 0] * step_time
        sy = svel[i, 1] * step_time
        A2 = bc * bc + 0.25 * (sx * sx + sy * sy)
        sl = math.sqrt(sx * sx + sy * sy)
        ux = sx / sl if sl > 0.0 else 1.0
        uy = sy / sl if sl > 0.0 else 0.0
        if axis == 0:
            lo = spos[i, 1] + 0.5 * sy - math.sqrt(A2 * uy * uy + bc * bc * ux * ux)
        else:
            lo = spos[i, 0] + 0.5 * sx - math.sqrt(A2 * ux * ux + bc * bc * uy * uy)
        k = int(math.floor((lo - origin) / res - 0.5)) // band
        k = min(max(k, 0), nb - 1)
        key[i] = k
        start[k + 1] += 1
    for k in range(nb):
        start[k + 1] += start[k]
    items = np.empty(start[nb], np.int64)
    fill = start[:nb].copy()
    for i in range(ns):
        k = key[i]
        if k >= 0:
            items[fill[k]] = i
            fill[k] += 1
    # --- stamps: even bands in parallel, then odd bands
    for parity in range(2):
        nbp = (nb - parity + 1) // 2
        for jb in prange(nbp):
            j = 2 * jb + parity
            for ii in range(start[j], start[j + 1]):
                i = items[ii]
                _stamp_one(raw, gxr, gyr, x0, y0, res, periodic, spos[i, 0], spos[i, 1],
                           svel[i, 0] * step_time, svel[i, 1] * step_time, bc, w,
                           inv_sigma, poly, sat)
    # --- usage: walker steps per cell, at the positions after the step
    flat = usage.reshape(-1)
    for i in range(nc):
        c = floor_cell(cpos[i, 0], x0, res)
        r = floor_cell(cpos[i, 1], y0, res)
        if periodic:
            c = c % W
        if 0 <= r < H and 0 <= c < W:
            flat[r * W + c] += 1
    return start[nb]


def _named(f, name):
    """A copy of function f under another name: numba's on-disk cache is keyed by the
    qualified name and line, so a parallel and a serial compilation of one Python
    function would share (and overwrite) one cache entry."""
    g = types.FunctionType(f.__code__.replace(co_name=name, co_qualname=name),
                           f.__globals__, name, f.__defaults__, f.__closure__)
    g.__qualname__ = name
    g.__doc__ = f.__doc__
    return g


_production_parallel = njit(parallel=True, cache=True)(
    _named(_production, "_production_parallel"))
_production_serial = njit(cache=True)(_named(_production, "_production_serial"))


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
def _grid_coords(H, W, x0, y0, res, periodic, px, py):
    """(fx, fy, inside): (px, py) in cell units of an H x W grid, and whether it lies on
    the grid (rows always bounded, columns unless periodic; NaN is outside)."""
    fx = (px - x0) / res
    fy = (py - y0) / res
    if fy < 0.0 or fy > H or not (fy == fy):
        return fx, fy, False
    if not periodic and (fx < 0.0 or fx > W):
        return fx, fy, False
    return fx, fy, True


@njit(cache=True)
def _grad_at(raw, x0, y0, res, periodic, px, py):
    """Bilinear interpolation of the cell-centre gradients at (px, py); (0, 0, False)
    outside the grid. Away from the edges the 4 x 4 block around the point is read
    once (12 values); near an edge each corner's gradient is taken by ``_grad_cell``."""
    H, W = raw.shape
    fx, fy, inside = _grid_coords(H, W, x0, y0, res, periodic, px, py)
    if not inside:
        return 0.0, 0.0, False
    c0, r0, tx, ty = lower_corner(fx - 0.5, fy - 0.5)
    if 1 <= c0 and c0 + 2 < W and 1 <= r0 and r0 + 2 < H:
        h = 0.5 / res
        # x-gradients at (r0, c0), (r0, c0+1), (r0+1, c0), (r0+1, c0+1)
        # 2-d indexing, no row views (``_stored_gradient_at``)
        r1 = r0 + 1
        gx00 = (raw[r0, c0 + 1] - raw[r0, c0 - 1]) * h
        gx01 = (raw[r0, c0 + 2] - raw[r0, c0]) * h
        gx10 = (raw[r1, c0 + 1] - raw[r1, c0 - 1]) * h
        gx11 = (raw[r1, c0 + 2] - raw[r1, c0]) * h
        gy00 = (raw[r1, c0] - raw[r0 - 1, c0]) * h
        gy01 = (raw[r1, c0 + 1] - raw[r0 - 1, c0 + 1]) * h
        gy10 = (raw[r0 + 2, c0] - raw[r0, c0]) * h
        gy11 = (raw[r0 + 2, c0 + 1] - raw[r0, c0 + 1]) * h
        w00 = (1.0 - tx) * (1.0 - ty)
        w01 = tx * (1.0 - ty)
        w10 = (1.0 - tx) * ty
        w11 = tx * ty
        return (w00 * gx00 + w01 * gx01 + w10 * gx10 + w11 * gx11,
                w00 * gy00 + w01 * gy01 + w10 * gy10 + w11 * gy11, True)
    gx = 0.0
    gy = 0.0
    for dr in range(2):
        rr = grid_index(r0 + dr, H, False)
        wy = ty if dr else 1.0 - ty
        for dc in range(2):
            cc = grid_index(c0 + dc, W, periodic)
            wgt = wy * (tx if dc else 1.0 - tx)
            ax, ay = _grad_cell(raw, rr, cc, res, periodic)
            gx += wgt * ax
            gy += wgt * ay
    return gx, gy, True


#: fast-math flags of the force lookup: fused multiply-adds and no signed zeros, but
#: NaN kept (a NaN position must still be found outside the grid, not read from it)
_LOOKUP_MATH = {"contract", "nsz", "arcp"}


@njit(cache=True, fastmath=_LOOKUP_MATH, error_model="numpy", inline="always")
def _carried(val, ax, ay, ox, oy):
    """The factor exp(g_c . o) that carries a corner's gradient G_c = (ax, ay) by the
    offset o = (ox, oy) along its log-gradient g_c = G_c / val (``_stored_gradient_at``),
    the exponent cut at +-``EXTRAPOLATION_CLIP``; 1 (to 1e-8) where val = 0 (no
    footprint there, so G_c = 0 too and the factor is not used). exp(e) is computed as
    e^clip exp(-(clip - e)) with the polynomial ``forces.exp_neg`` (relative error
    < 1e-8 up to 2 clip = 4): no libm call and no branch."""
    nz = val != 0.0
    e = (ax * ox + ay * oy) / (val if nz else 1.0)
    e = min(max(e, -EXTRAPOLATION_CLIP), EXTRAPOLATION_CLIP) if nz else 0.0
    return EXP_CLIP * exp_neg(EXTRAPOLATION_CLIP - e)


@njit(cache=True, fastmath=_LOOKUP_MATH, error_model="numpy", inline="always")
def _stored_gradient_at(raw, gxr, gyr, x0, y0, res, periodic, px, py):
    """grad raw at (px, py) from the stamped exact gradients at the four cell centres
    around it (module docstring, "Force"): each corner's gradient G_c is carried to the
    point as G_c exp(g_c . (p - r_c)), g_c = G_c / raw_c its log-gradient (exact for a
    locally exponential field, as every footprint is away from its ridge), and the four
    are weighted bilinearly. (0, 0, False) outside the grid.

    Away from the grid's edges (the common case) the four corners are read directly
    from two rows of each grid; next to an edge (clamped rows, wrapped columns) the
    general loop below does the same arithmetic through ``grid_index``."""
    H, W = raw.shape
    fx, fy, inside = _grid_coords(H, W, x0, y0, res, periodic, px, py)
    if not inside:
        return 0.0, 0.0, False
    u = fx - 0.5
    v = fy - 0.5
    c0, r0, tx, ty = lower_corner(u, v)
    if 0 <= r0 and r0 + 1 < H and 0 <= c0 and c0 + 1 < W:
        ox0 = tx * res
        ox1 = (tx - 1.0) * res
        oy0 = ty * res
        oy1 = (ty - 1.0) * res
        w00 = (1.0 - ty) * (1.0 - tx)
        w01 = (1.0 - ty) * tx
        w10 = ty * (1.0 - tx)
        w11 = ty * tx
        r1 = r0 + 1
        c1 = c0 + 1
        # 2-d indexing, no row views: a view is an array object whose reference count
        # numba maintains (an atomic increment and decrement per view and walker)
        m00 = w00 * _carried(raw[r0, c0], gxr[r0, c0], gyr[r0, c0], ox0, oy0)
        m01 = w01 * _carried(raw[r0, c1], gxr[r0, c1], gyr[r0, c1], ox1, oy0)
        m10 = w10 * _carried(raw[r1, c0], gxr[r1, c0], gyr[r1, c0], ox0, oy1)
        m11 = w11 * _carried(raw[r1, c1], gxr[r1, c1], gyr[r1, c1], ox1, oy1)
        gx = m00 * gxr[r0, c0] + m01 * gxr[r0, c1] + m10 * gxr[r1, c0] + m11 * gxr[r1, c1]
        gy = m00 * gyr[r0, c0] + m01 * gyr[r0, c1] + m10 * gyr[r1, c0] + m11 * gyr[r1, c1]
        return gx, gy, True
    gx = 0.0
    gy = 0.0
    for dr in range(2):
        rr = grid_index(r0 + dr, H, False)
        wy = ty if dr else 1.0 - ty
        oy = (v - rr) * res
        for dc in range(2):
            cc = grid_index(c0 + dc, W, periodic)
            wgt = wy * (tx if dc else 1.0 - tx)
            ox = (u - (c0 + dc if periodic else cc)) * res
            ax = gxr[rr, cc]
            ay = gyr[rr, cc]
            m = wgt * _carried(raw[rr, cc], ax, ay, ox, oy)
            gx += m * ax
            gy += m * ay
    return gx, gy, True


def _trail_force(raw, gxr, gyr, scale, x0, y0, res, periodic, pos, n, acc):
    """acc -= grad V_tr(r_a) = scale * grad raw, for every walker a (V_tot, Eq1)."""
    for i in prange(n):
        gx, gy, inside = _stored_gradient_at(raw, gxr, gyr, x0, y0, res, periodic,
                                             pos[i, 0], pos[i, 1])
        if inside:
            acc[i, 0] -= scale * gx
            acc[i, 1] -= scale * gy


_trail_force_parallel = njit(parallel=True, cache=True, fastmath=_LOOKUP_MATH,
                             error_model="numpy")(
    _named(_trail_force, "_trail_force_parallel"))
_trail_force_serial = njit(cache=True, fastmath=_LOOKUP_MATH, error_model="numpy")(
    _named(_trail_force, "_trail_force_serial"))


@njit(cache=True)
def _turn(raw, x0, y0, res, periodic, pos, n, kappa, sideways, edes):
    """e_a <- [e_a + kappa grad G_vis(r_a)] / |...| for walkers with e_a != 0 ([HKM97]);
    ``raw`` is G_vis on the grid. ``sideways``: only the part of the gradient across
    e_a. A zero sum (exactly opposed) keeps e_a."""
    for i in range(n):
        ex = edes[i, 0]
        ey = edes[i, 1]
        if ex == 0.0 and ey == 0.0:
            continue
        gx, gy, inside = _grad_at(raw, x0, y0, res, periodic, pos[i, 0], pos[i, 1])
        if not inside:
            continue
        if sideways:
            nr = math.sqrt(ex * ex + ey * ey)
            par = (gx * ex + gy * ey) / (nr * nr)
            gx -= par * ex
            gy -= par * ey
        ex += kappa * gx
        ey += kappa * gy
        nrm = math.sqrt(ex * ex + ey * ey)
        if nrm > 0.0:
            edes[i, 0] = ex / nrm
            edes[i, 1] = ey / nrm


def visibility_kernel(resolution: float, visibility: float) -> np.ndarray:
    """exp(-|d|/sigma_vis) at cell offsets d up to 5 sigma_vis (square (2R+1)^2 array,
    centre = offset 0), normalised to sum 1 ([HKM97] visibility; the cut loses
    (1 + 5) e^-5 = 4 % of the continuous weight, which the normalisation restores)."""
    R = max(int(math.ceil(5.0 * visibility / resolution)), 1)
    d = np.arange(-R, R + 1) * resolution
    k = np.exp(-np.hypot(d[:, None], d[None, :]) / visibility)
    return k / k.sum()


def smooth_visibility(g: np.ndarray, resolution: float, visibility: float,
                      periodic_x: bool = False) -> np.ndarray:
    """G_vis = the grid g convolved with ``visibility_kernel`` (zero outside the grid;
    wrapped in x when ``periodic_x``), by FFT."""
    H, W = g.shape
    k = visibility_kernel(resolution, visibility)
    R = k.shape[0] // 2
    Ny = H + 2 * R
    if periodic_x:
        Nx = W
        kk = np.zeros((Ny, Nx))
        cols = np.arange(-R, R + 1) % Nx
        for j, c in enumerate(cols):
            kk[: 2 * R + 1, c] += k[:, j]
        # offsets -R..R in y sit at rows 0..2R (shifted by R), in x at their own column
        out = np.fft.irfft2(np.fft.rfft2(np.pad(g, ((0, 2 * R), (0, 0)))) *
                            np.fft.rfft2(kk), s=(Ny, Nx))
        return out[R:R + H, :]
    Nx = W + 2 * R
    kk = np.zeros((Ny, Nx))
    kk[: 2 * R + 1, : 2 * R + 1] = k
    out = np.fft.irfft2(np.fft.rfft2(g, s=(Ny, Nx)) * np.fft.rfft2(kk), s=(Ny, Nx))
    return out[R:R + H, R:R + W]


@njit(cache=True)
def _values_at(raw, x0, y0, res, periodic, pts, out):
    """Bilinear interpolation of raw between cell centres (NaN outside the grid)."""
    H, W = raw.shape
    for i in range(pts.shape[0]):
        fx, fy, inside = _grid_coords(H, W, x0, y0, res, periodic, pts[i, 0], pts[i, 1])
        if not inside:
            out[i] = np.nan
            continue
        out[i] = bilinear(raw, fx - 0.5, fy - 0.5, periodic)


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
        self._spos = np.empty((0, 2))
        self._svel = np.empty((0, 2))
        self._sid = np.empty(0, np.int64)
        self._sn = 0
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
        #: the exact gradient of the stamped footprints, d raw/dx and d raw/dy at the
        #: cell centres (same scale as raw), from which the force is interpolated
        self.graw_x = np.zeros((H, W))
        self.graw_y = np.zeros((H, W))
        self.usage = np.zeros((H, W), np.int64)
        self.scale = 1.0
        self.renormalisations = 0
        self._snap_step = None
        self._view = None             # G_vis (direction coupling), None = stale
        self._view_time = -math.inf

    def set_params(self, params: TrailParams) -> bool:
        """Adopt new parameters (ROS parameter change). A new ``resolution`` rebuilds the
        grid and clears the trails (returns True); everything else keeps the field."""
        if not isinstance(params, TrailParams):
            raise ValueError(f"params: expected a TrailParams, got {type(params).__name__}")
        regrid = params.resolution != self.params.resolution
        self.params = params
        self._view = None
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
        self.graw_x[:] = 0.0
        self.graw_y[:] = 0.0
        self.usage[:] = 0
        self.scale = 1.0
        self._snap_step = None
        self._view = None

    # ------------------------------------------------------------ dynamics
    def _run_production(self, pos, vel, ids, n, dt, step_time, step_index, cpos, nc):
        p = self.params
        if p.q == 0.0:
            n = 0                     # nothing to stamp (q = 0: the plain model)
        if n == 0 and nc == 0:
            return 0
        H, W = self.shape
        axis = 1 if (W > H and not self.periodic_x) else 0
        w = -p.q * p.V0 * dt * p.stride / self.scale
        stamping = n // p.stride
        kern = _production_parallel if (self.parallel and stamping >= PARALLEL_MIN_WALKERS) \
            else _production_serial
        x0, y0 = self.origin
        return kern(self.raw, self.graw_x, self.graw_y, self.usage, x0, y0, self.resolution,
                    self.periodic_x,
                    pos, vel, ids, n, step_time, p.cutoff, w, 1.0 / p.sigma,
                    p.cutoff / p.sigma <= POLY_MAX, p.stride, int(step_index), axis,
                    cpos, nc, self._saturation_factor())

    def _saturation_factor(self) -> float:
        """sat of ``_stamp_one``: scale / (q T V0 G_max), 0 without saturation."""
        p = self.params
        ref = p.q * p.T * p.V0
        if p.saturation <= 0.0 or ref <= 0.0:
            return 0.0
        return self.scale / (ref * p.saturation)

    def produce(self, pos, vel, n: int | None = None, dt: float = 0.05,
                step_time: float = 2.0, ids=None, step_index: int = 0) -> int:
        """Add the footprints of one step, dt * Q(r) = -dt q sum_a V_a{b[r - r_a]} (prod),
        s_a = v_a * step_time. With ``stride`` k only walkers with
        (step_index + id) % k == 0 stamp, with weight k*dt. Returns how many stamped."""
        pos = np.ascontiguousarray(np.asarray(pos, np.float64).reshape(-1, 2))
        vel = np.ascontiguousarray(np.asarray(vel, np.float64).reshape(-1, 2))
        n = len(pos) if n is None else int(n)
        if len(vel) < n:
            raise ValueError(f"vel: expected {n} rows like pos, got {len(vel)}")
        if not (np.all(np.isfinite(pos[:n])) and np.all(np.isfinite(vel[:n]))):
            raise ValueError("pos, vel: expected finite numbers")
        ids = np.arange(n, dtype=np.int64) if ids is None else \
            np.ascontiguousarray(ids, np.int64)
        return self._run_production(pos, vel, ids, n, dt, step_time, step_index,
                                    np.zeros((0, 2)), 0)

    def decay(self, dt: float) -> None:
        """V_tr *= exp(-dt/T) (diffgl), as one multiplication of the global scale."""
        self.scale *= math.exp(-dt / self.params.T)
        if self.scale < RENORM_BELOW:
            self.renormalise()

    def renormalise(self) -> None:
        """Fold the global scale into the grid (one pass); the field is unchanged."""
        self.raw *= self.scale
        self.graw_x *= self.scale
        self.graw_y *= self.scale
        self.scale = 1.0
        self.renormalisations += 1

    def add_force(self, pos, n: int, acc) -> None:
        """acc[:n] -= grad V_tr at pos[:n] (bilinear between cell-centre gradients)."""
        n = int(n)
        if n <= 0:
            return
        kern = _trail_force_parallel if (self.parallel and n >= 4000) else _trail_force_serial
        x0, y0 = self.origin
        kern(self.raw, self.graw_x, self.graw_y, self.scale, x0, y0, self.resolution,
             self.periodic_x, pos, n, acc)

    # ------------------------------------------------------------ direction coupling
    def ground_structure(self) -> np.ndarray:
        """G = -V_tr / (q T V0) (dimensionless; 1 = the steady depth under one walker
        standing still for ever); zeros when q = 0."""
        p = self.params
        ref = p.q * p.T * p.V0
        if ref <= 0.0:
            return np.zeros(self.shape)
        return self.raw * (-self.scale / ref)

    def seen_structure(self) -> np.ndarray:
        """G_vis: the ground structure as seen within the visibility range ([HKM97]),
        computed now from the current field."""
        return smooth_visibility(self.ground_structure(), self.resolution,
                                 self.params.visibility, self.periodic_x)

    def refresh_view(self, now: float | None = None) -> None:
        """Recompute the G_vis that ``turn_directions`` uses (stamped with ``now``)."""
        self._view = np.ascontiguousarray(self.seen_structure())
        self._view_time = -math.inf if now is None else float(now)

    def turn_directions(self, pos, n: int, edes) -> None:
        """edes[:n] <- [edes + kappa grad G_vis] / |...| in place (direction coupling);
        uses the last ``refresh_view`` (computed now if there is none)."""
        n = int(n)
        kappa = self.params.attractiveness
        if n <= 0 or kappa == 0.0 or self.params.q == 0.0:
            return
        if self._view is None:
            self.refresh_view()
        x0, y0 = self.origin
        _turn(self._view, x0, y0, self.resolution, self.periodic_x,
              np.ascontiguousarray(pos, np.float64), n, kappa, self.params.sideways, edes)

    def _direction_hook(self, sim, edes) -> None:
        p = self.params
        if not p.enabled or p.coupling != "direction" or p.attractiveness == 0.0 \
                or p.q == 0.0:
            return
        if self._view is None or sim.time - self._view_time >= p.view_interval - 1e-9:
            self.refresh_view(sim.time)
        self.turn_directions(sim.state.raw("pos"), sim.state.n, edes)

    # ------------------------------------------------------------ simulation hooks
    def attach(self, sim) -> "TrailField":
        """Join ``sim``'s equation of motion: the force -grad V_tr (``sim.extra_forces``;
        coupling "force") or the turn of the desired directions (``sim.direction_hooks``;
        coupling "direction") and, after each step, production + decay + usage (``sim.post_step``). The
        trail follows ``self.params.enabled`` at every step (off: no force, frozen field).
        A periodic world (``sim.periodic_x``) makes the grid wrap in x too (the grid is
        rebuilt, empty, if the field was built for the other topology).
        """
        if tuple(float(v) for v in sim.bounds) != self.bounds:
            raise ValueError(f"trail: bounds {self.bounds} differ from the simulation's "
                             f"{tuple(sim.bounds)}")
        periodic = bool(sim.periodic_x)
        if periodic != self.periodic_x:
            # adopt the world's topology (x wraps in a periodic corridor); new grid
            self.periodic_x = periodic
            self._build()
        if self._force_hook in sim.extra_forces:
            return self
        sim.extra_forces.append(self._force_hook)
        sim.post_step.append(self._post_hook)
        sim.direction_hooks.append(self._direction_hook)
        return self

    def detach(self, sim) -> None:
        if self._force_hook in sim.extra_forces:
            sim.extra_forces.remove(self._force_hook)
        if self._post_hook in sim.post_step:
            sim.post_step.remove(self._post_hook)
        if self._direction_hook in sim.direction_hooks:
            sim.direction_hooks.remove(self._direction_hook)

    @classmethod
    def for_sim(cls, sim, params: TrailParams) -> "TrailField":
        """A field over ``sim``'s world, attached to it."""
        return cls(params, sim.bounds, periodic_x=sim.periodic_x,
                   parallel=sim.parallel).attach(sim)

    def _force_hook(self, sim, acc) -> None:
        if not self.params.enabled:
            return
        st = sim.state
        n = st.n
        if self.params.coupling == "force":
            self.add_force(st.raw("pos"), n, acc)
        # this step's state, whose footprints are booked after the step (intdar, n >= 1)
        if len(self._spos) < n:
            cap = max(2 * len(self._spos), n, 64)
            self._spos = np.empty((cap, 2))
            self._svel = np.empty((cap, 2))
            self._sid = np.empty(cap, np.int64)
        self._spos[:n] = st.pos
        # the footprint has the shape of the walker's own ellipse (prod), axis as in Eq7
        axis = getattr(sim, "axis_velocity", None)
        self._svel[:n] = st.vel if axis is None else axis[:n]
        self._sid[:n] = st.id
        self._sn = n
        self._snap_step = sim.steps

    def _post_hook(self, sim) -> None:
        if not self.params.enabled:
            return
        fresh = self._snap_step is not None and self._snap_step == sim.steps - 1
        ns = self._sn if fresh else 0
        self._snap_step = None
        st = sim.state
        self._run_production(self._spos, self._svel, self._sid, ns, sim.params.dt,
                             sim.params.step_time, sim.steps - 1, st.raw("pos"), st.n)
        self.decay(sim.params.dt)

    # ------------------------------------------------------------ publishing
    def copy_field(self, other: "TrailField") -> None:
        """Take over ``other``'s trails (potential and its gradient) on the same grid."""
        if other.shape != self.shape or other.resolution != self.resolution:
            raise ValueError(f"other: expected a field on the same {self.shape} grid of "
                             f"{self.resolution} m, got {other.shape} of {other.resolution} m")
        for name in ("raw", "graw_x", "graw_y"):
            getattr(self, name)[:] = getattr(other, name) * other.scale
        self.scale = 1.0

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
