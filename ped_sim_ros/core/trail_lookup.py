"""Reading the trail field at the walkers (module ``trail``): the force -grad V_tr
from the stored exact gradients, carried to each walker along their log-gradients
(``stored_gradient_at``, ``TRAIL_FORCE``); the turn of the desired direction by
grad G_vis in the direction coupling ([HKM97], ``turn``: central differences of the
smoothed field); values between cell centres (``values_at``). The discretisation is
described in ``trail``'s module docstring.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .forces import exp_neg
from .space import bilinear, grid_index, lower_corner
from .threads import twins

#: Largest |g_c . (p - r_c)| of the carried corner gradients (``stored_gradient_at``):
#: over the at most sqrt(2) res = 0.35 m from a corner a footprint e^{-b/sigma} changes
#: by e^{0.35/0.3} = e^{1.2} (|grad b| ~ 1); next to a footprint's focus |grad b| is
#: unbounded and the exponent is cut here [P].
EXTRAPOLATION_CLIP = 2.0
EXP_CLIP = math.exp(EXTRAPOLATION_CLIP)


@njit(cache=True)
def grad_cell(raw, r, c, res, periodic):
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
def grid_coords(H, W, x0, y0, res, periodic, px, py):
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
def grad_at(raw, x0, y0, res, periodic, px, py):
    """Bilinear interpolation of the cell-centre gradients at (px, py); (0, 0, False)
    outside the grid. Away from the edges the 4 x 4 block around the point is read
    once (12 values); near an edge each corner's gradient is taken by ``grad_cell``."""
    H, W = raw.shape
    fx, fy, inside = grid_coords(H, W, x0, y0, res, periodic, px, py)
    if not inside:
        return 0.0, 0.0, False
    c0, r0, tx, ty = lower_corner(fx - 0.5, fy - 0.5)
    if 1 <= c0 and c0 + 2 < W and 1 <= r0 and r0 + 2 < H:
        h = 0.5 / res
        # x-gradients at (r0, c0), (r0, c0+1), (r0+1, c0), (r0+1, c0+1)
        # 2-d indexing, no row views (``stored_gradient_at``)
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
            ax, ay = grad_cell(raw, rr, cc, res, periodic)
            gx += wgt * ax
            gy += wgt * ay
    return gx, gy, True


#: fast-math flags of the force lookup: fused multiply-adds and no signed zeros, but
#: NaN kept (a NaN position must still be found outside the grid, not read from it)
LOOKUP_MATH = {"contract", "nsz", "arcp"}


@njit(cache=True, fastmath=LOOKUP_MATH, error_model="numpy", inline="always")
def carried(val, ax, ay, ox, oy):
    """The factor exp(g_c . o) that carries a corner's gradient G_c = (ax, ay) by the
    offset o = (ox, oy) along its log-gradient g_c = G_c / val (``stored_gradient_at``),
    the exponent cut at +-``EXTRAPOLATION_CLIP``; 1 (to 1e-8) where val = 0 (no
    footprint there, so G_c = 0 too and the factor is not used). exp(e) is computed as
    e^clip exp(-(clip - e)) with the polynomial ``forces.exp_neg`` (relative error
    < 1e-8 up to 2 clip = 4): no libm call and no branch."""
    nz = val != 0.0
    e = (ax * ox + ay * oy) / (val if nz else 1.0)
    e = min(max(e, -EXTRAPOLATION_CLIP), EXTRAPOLATION_CLIP) if nz else 0.0
    return EXP_CLIP * exp_neg(EXTRAPOLATION_CLIP - e)


@njit(cache=True, fastmath=LOOKUP_MATH, error_model="numpy", inline="always")
def stored_gradient_at(raw, gxr, gyr, x0, y0, res, periodic, px, py):
    """grad raw at (px, py) from the stamped exact gradients at the four cell centres
    around it (module docstring, "Force"): each corner's gradient G_c is carried to the
    point as G_c exp(g_c . (p - r_c)), g_c = G_c / raw_c its log-gradient (exact for a
    locally exponential field, as every footprint is away from its ridge), and the four
    are weighted bilinearly. (0, 0, False) outside the grid.

    Away from the grid's edges (the common case) the four corners are read directly
    from two rows of each grid; next to an edge (clamped rows, wrapped columns) the
    general loop below does the same arithmetic through ``grid_index``."""
    H, W = raw.shape
    fx, fy, inside = grid_coords(H, W, x0, y0, res, periodic, px, py)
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
        m00 = w00 * carried(raw[r0, c0], gxr[r0, c0], gyr[r0, c0], ox0, oy0)
        m01 = w01 * carried(raw[r0, c1], gxr[r0, c1], gyr[r0, c1], ox1, oy0)
        m10 = w10 * carried(raw[r1, c0], gxr[r1, c0], gyr[r1, c0], ox0, oy1)
        m11 = w11 * carried(raw[r1, c1], gxr[r1, c1], gyr[r1, c1], ox1, oy1)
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
            m = wgt * carried(raw[rr, cc], ax, ay, ox, oy)
            gx += m * ax
            gy += m * ay
    return gx, gy, True


def trail_force(raw, gxr, gyr, scale, x0, y0, res, periodic, pos, n, acc):
    """acc -= grad V_tr(r_a) = scale * grad raw, for every walker a (V_tot, Eq1)."""
    for i in prange(n):
        gx, gy, inside = stored_gradient_at(raw, gxr, gyr, x0, y0, res, periodic,
                                             pos[i, 0], pos[i, 1])
        if inside:
            acc[i, 0] -= scale * gx
            acc[i, 1] -= scale * gy


TRAIL_FORCE = twins(trail_force, fastmath=LOOKUP_MATH, error_model="numpy")


@njit(cache=True)
def turn(raw, x0, y0, res, periodic, pos, n, kappa, sideways, edes):
    """e_a <- [e_a + kappa grad G_vis(r_a)] / |...| for walkers with e_a != 0 ([HKM97]);
    ``raw`` is G_vis on the grid. ``sideways``: only the part of the gradient across
    e_a. A zero sum (exactly opposed) keeps e_a."""
    for i in range(n):
        ex = edes[i, 0]
        ey = edes[i, 1]
        if ex == 0.0 and ey == 0.0:
            continue
        gx, gy, inside = grad_at(raw, x0, y0, res, periodic, pos[i, 0], pos[i, 1])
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


@njit(cache=True)
def values_at(raw, x0, y0, res, periodic, pts, out):
    """Bilinear interpolation of raw between cell centres (NaN outside the grid)."""
    H, W = raw.shape
    for i in range(pts.shape[0]):
        fx, fy, inside = grid_coords(H, W, x0, y0, res, periodic, pts[i, 0], pts[i, 1])
        if not inside:
            out[i] = np.nan
            continue
        out[i] = bilinear(raw, fx - 0.5, fy - 0.5, periodic)
