"""Production of the trail potential (module ``trail``): every walker adds its
footprint Q_a = -q V_a(b) (``prod``: the walker's own repulsion potential of Eq5-Eq7,
cut at b = cutoff) and the footprint's exact gradient to the field's grids, one stamp
per walker and step. The discretisation and its accuracy are described in ``trail``'s
module docstring; ``TrailField`` calls ``PRODUCTION``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .forces import exp_neg
from .space import floor_cell
from .threads import twins

#: Largest b/sigma (cutoff/sigma) for the polynomial exponential ``forces.exp_neg``; beyond,
#: math.exp is called per cell.
POLY_MAX = 10.0
#: Semi-minor axis (m) below which the stamped gradient is scaled down (``footprint_cell``).
STAMP_B_MIN = 1e-4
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


@njit(cache=True, fastmath=True, error_model="numpy", inline="always")
def footprint_cell(xx, yy, sx, sy, s2):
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
def stamp_one(raw, gxr, gyr, x0, y0, res, periodic, px, py, sx, sy, bc, w, inv_sigma,
               poly, sat):
    """raw += w exp(-b/sigma) and (gxr, gyr) += its exact gradient, w grad exp(-b/sigma),
    at the cell centres with b(r - r_a; s) <= bc (Eq7, prod).

    The cells are found row by row from the ellipse b = bc itself (foci r_a and r_a + s,
    semi-axes A = sqrt(bc^2 + s^2/4) along s and bc across), so no cell outside the
    stamp is visited; b and grad b are then computed exactly from the two focal
    distances (``footprint_cell``). With ``poly`` the exponential is ``forces.exp_neg``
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
                    bb, gbx, gby = footprint_cell(xs + k * res, yy, sx, sy, s2)
                    keep = 1.0 if k < m else 0.0
                    # min(): exp_neg's argument bounded in the padding (exact below)
                    dv = w * exp_neg(min(bb * inv_sigma, 4.0 * POLY_MAX)) * max(
                        1.0 + sat * row[lo + k], 0.0) * keep
                    row[lo + k] += dv
                    grow[lo + k] -= dv * inv_sigma * gbx
                    hrow[lo + k] -= dv * inv_sigma * gby
            elif poly:
                for k in range(m):
                    bb, gbx, gby = footprint_cell(xs + k * res, yy, sx, sy, s2)
                    dv = w * exp_neg(bb * inv_sigma) * max(1.0 + sat * row[lo + k], 0.0)
                    row[lo + k] += dv
                    grow[lo + k] -= dv * inv_sigma * gbx
                    hrow[lo + k] -= dv * inv_sigma * gby
            else:
                for k in range(hi - lo + 1):
                    bb, gbx, gby = footprint_cell(xs + k * res, yy, sx, sy, s2)
                    dv = w * math.exp(-bb * inv_sigma) * max(1.0 + sat * row[lo + k], 0.0)
                    row[lo + k] += dv
                    grow[lo + k] -= dv * inv_sigma * gbx
                    hrow[lo + k] -= dv * inv_sigma * gby


def production(raw, gxr, gyr, usage, x0, y0, res, periodic, spos, svel, sid, ns,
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
    # right (``stamp_one``)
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
                stamp_one(raw, gxr, gyr, x0, y0, res, periodic, spos[i, 0], spos[i, 1],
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


#: ``production`` on all cores and on one (the same results bit for bit, threads.py).
PRODUCTION = twins(production)
