"""Length of the trail network in a field: thresholded cells -> skeleton (Zhang-Suen
thinning) -> branches traced as polylines, inside the region between the entries."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ped_sim_ros.studies.way_systems.geometry import (clipped_length, direct_segments,
                                                      reference_length, steiner_segments)


@njit(cache=True)
def _thin(img):
    """Zhang & Suen (1984) thinning of a binary image to an 8-connected skeleton."""
    a = img.copy()
    H, W = a.shape
    changed = True
    rm = np.zeros((H, W), np.bool_)
    while changed:
        changed = False
        for sub in range(2):
            for r in range(H):
                for c in range(W):
                    rm[r, c] = False
                    if not a[r, c] or r == 0 or c == 0 or r == H - 1 or c == W - 1:
                        continue
                    # P2..P9 clockwise from "up" (r + 1 here; the rule is symmetric)
                    p2 = a[r + 1, c]
                    p3 = a[r + 1, c + 1]
                    p4 = a[r, c + 1]
                    p5 = a[r - 1, c + 1]
                    p6 = a[r - 1, c]
                    p7 = a[r - 1, c - 1]
                    p8 = a[r, c - 1]
                    p9 = a[r + 1, c - 1]
                    nb = p2 + p3 + p4 + p5 + p6 + p7 + p8 + p9
                    if nb < 2 or nb > 6:
                        continue
                    seq = (p2, p3, p4, p5, p6, p7, p8, p9, p2)
                    trans = 0
                    for k in range(8):
                        if (not seq[k]) and seq[k + 1]:
                            trans += 1
                    if trans != 1:
                        continue
                    if sub == 0:
                        if (p2 and p4 and p6) or (p4 and p6 and p8):
                            continue
                    else:
                        if (p2 and p4 and p8) or (p2 and p6 and p8):
                            continue
                    rm[r, c] = True
            for r in range(H):
                for c in range(W):
                    if rm[r, c]:
                        a[r, c] = False
                        changed = True
    return a


_N8 = np.array([(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)])


@njit(cache=True)
def _m_neighbours(sk, r, c, out):
    """m-adjacent skeleton neighbours of (r, c): the four 4-neighbours, and a diagonal
    one only when neither common 4-neighbour is set (no double links on staircases).
    Writes (dr, dc) pairs into out; returns their number."""
    H, W = sk.shape
    k = 0
    for i in range(8):
        dr, dc = _N8[i, 0], _N8[i, 1]
        rr, cc = r + dr, c + dc
        if rr < 0 or cc < 0 or rr >= H or cc >= W or not sk[rr, cc]:
            continue
        if i >= 4 and (sk[r + dr, c] or sk[r, c + dc]):
            continue
        out[k, 0] = rr
        out[k, 1] = cc
        k += 1
    return k


@njit(cache=True)
def _branches(sk, sub):
    """Trace the skeleton's branches (maximal chains of pixels with <= 2 m-neighbours,
    extended by the junction pixel each end touches). Returns for every branch its
    polyline length in pixels (every ``sub``-th pixel joined), its number of free ends
    (0..2), and the total length of links between junction pixels."""
    H, W = sk.shape
    deg = np.zeros((H, W), np.int64)
    nbr = np.zeros((8, 2), np.int64)
    for r in range(H):
        for c in range(W):
            if sk[r, c]:
                deg[r, c] = _m_neighbours(sk, r, c, nbr)
    seen = np.zeros((H, W), np.bool_)
    lengths = []
    free = []
    chain = np.zeros((H * W + 2, 2), np.int64)
    junction_links = 0.0
    for r in range(H):
        for c in range(W):
            if not sk[r, c]:
                continue
            if deg[r, c] >= 3:
                k = _m_neighbours(sk, r, c, nbr)
                for j in range(k):
                    rr, cc = nbr[j, 0], nbr[j, 1]
                    if deg[rr, cc] >= 3 and (rr > r or (rr == r and cc > c)):
                        junction_links += math.hypot(rr - r, cc - c)
                continue
            if seen[r, c]:
                continue
            # walk to one end of this chain
            pr, pc = -1, -1
            cr, cc_ = r, c
            closed = False
            while True:
                k = _m_neighbours(sk, cr, cc_, nbr)
                nxt_r, nxt_c = -1, -1
                for j in range(k):
                    rr, cc = nbr[j, 0], nbr[j, 1]
                    if deg[rr, cc] >= 3 or (rr == pr and cc == pc):
                        continue
                    nxt_r, nxt_c = rr, cc
                    break
                if nxt_r < 0:
                    break
                if nxt_r == r and nxt_c == c:
                    closed = True
                    break
                pr, pc = cr, cc_
                cr, cc_ = nxt_r, nxt_c
            # now walk from that end through the chain, recording it
            m = 0
            ends_free = 0
            # junction at the start?
            k = _m_neighbours(sk, cr, cc_, nbr)
            jstart = False
            for j in range(k):
                rr, cc = nbr[j, 0], nbr[j, 1]
                if deg[rr, cc] >= 3:
                    chain[m, 0] = rr
                    chain[m, 1] = cc
                    m += 1
                    jstart = True
                    break
            if not jstart and not closed:
                ends_free += 1
            pr, pc = -1, -1
            while True:
                seen[cr, cc_] = True
                chain[m, 0] = cr
                chain[m, 1] = cc_
                m += 1
                k = _m_neighbours(sk, cr, cc_, nbr)
                nxt_r, nxt_c = -1, -1
                for j in range(k):
                    rr, cc = nbr[j, 0], nbr[j, 1]
                    if deg[rr, cc] >= 3 or seen[rr, cc]:
                        continue
                    nxt_r, nxt_c = rr, cc
                    break
                if nxt_r < 0:
                    break
                pr, pc = cr, cc_
                cr, cc_ = nxt_r, nxt_c
            if closed:
                chain[m, 0] = chain[0, 0]
                chain[m, 1] = chain[0, 1]
                m += 1
            else:
                k = _m_neighbours(sk, cr, cc_, nbr)
                jend = False
                for j in range(k):
                    rr, cc = nbr[j, 0], nbr[j, 1]
                    if deg[rr, cc] >= 3 and not (m >= 2 and jstart and rr == chain[0, 0]
                                                  and cc == chain[0, 1] and m == 2):
                        chain[m, 0] = rr
                        chain[m, 1] = cc
                        m += 1
                        jend = True
                        break
                if not jend:
                    ends_free += 1
            # polyline through every sub-th pixel and the last one
            L = 0.0
            i = 0
            while i < m - 1:
                j = min(i + sub, m - 1)
                L += math.hypot(chain[j, 0] - chain[i, 0], chain[j, 1] - chain[i, 1])
                i = j
            lengths.append(L)
            free.append(ends_free)
    return lengths, free, junction_links


#: Dangling branches shorter than this are thinning noise, not trails [P].
SPUR = 1.0
#: Pixels per polyline piece along a traced branch [P]: a digital line deviates from
#: the true one by <= 1/2 pixel, so pieces of 4 pixels err by <= 1/32 in length.
SUBSAMPLE = 4


def skeleton_length(skel, resolution: float, spur: float = SPUR) -> dict:
    """Length (m) of a skeleton: traced branches as polylines (``SUBSAMPLE``) plus half a
    pixel per free end, dangling branches (a free end) shorter than ``spur`` dropped."""
    sk = np.ascontiguousarray(np.asarray(skel, bool))
    lengths, free, jl = _branches(sk, SUBSAMPLE)
    lengths = np.asarray(lengths, float) * resolution
    free = np.asarray(free, np.int64)
    keep = (free == 0) | (lengths >= spur)
    # a chain of pixel centres is half a pixel short at each free end (the end pixel
    # covers half a pixel beyond its centre; a clipped end lies on average half a pixel
    # beyond the clip circle)
    ends = 0.5 * resolution * free[keep].sum()
    return {"length": float(lengths[keep].sum() + jl * resolution + ends),
            "branches": int(keep.sum()), "spurs_dropped": int((~keep).sum())}


def region_mask(shape, origin, resolution, entries, clip_radius, hull_margin):
    """Cells inside the convex hull of the entries grown by ``hull_margin`` and outside
    the entry disks of ``clip_radius``: where the network is measured (the disks hold
    the spawn and arrival blobs; outside the hull lie only the footprints walkers put
    ahead of themselves when they arrive)."""
    H, W = shape
    xs = origin[0] + (np.arange(W) + 0.5) * resolution
    ys = origin[1] + (np.arange(H) + 0.5) * resolution
    X, Y = np.meshgrid(xs, ys)
    P = np.column_stack([X.ravel(), Y.ravel()])
    e = np.asarray(entries, float)
    c = e.mean(0)
    order = np.argsort(np.arctan2(e[:, 1] - c[1], e[:, 0] - c[0]))
    hull = e[order]
    # signed distance outside the convex polygon: max over edges of the outward offset
    out = np.full(len(P), -np.inf)
    for i in range(len(hull)):
        p0, p1 = hull[i], hull[(i + 1) % len(hull)]
        t = p1 - p0
        nrm = np.array([t[1], -t[0]]) / np.hypot(*t)    # outward for counter-clockwise
        out = np.maximum(out, (P - p0) @ nrm)
    inside = out <= hull_margin
    # beyond a corner the outward offset underestimates the distance: use the true one
    far_corner = np.min(np.hypot(P[:, None, 0] - e[None, :, 0],
                                 P[:, None, 1] - e[None, :, 1]), 1)
    inside &= far_corner > clip_radius
    return inside.reshape(H, W)


#: Measuring region [P]: entry disks of this radius are left out (walkers appear within
#: 1 m of a corner and leave 2 m from it; 0.5 m more for the footprints there) ...
CLIP_RADIUS = 2.5
#: ... and the hull of the entries is grown by this much (trails bowing outwards).
HULL_MARGIN = 1.5


def network_length(field, origin, resolution, threshold: float, entries,
                   clip_radius: float = CLIP_RADIUS, hull_margin: float = HULL_MARGIN,
                   spur: float = SPUR) -> dict:
    """Length of the trail network in ``field`` (V_tr, row 0 at the bottom): the cells
    with V_tr <= -threshold, thinned to a skeleton, restricted to ``region_mask``, then
    ``skeleton_length``. Returns length, the mask, the skeleton and branch counts."""
    f = np.asarray(field, float)
    mask = f <= -abs(threshold)
    skel = _thin(mask)
    region = region_mask(f.shape, origin, resolution, entries, clip_radius, hull_margin)
    sk = skel & region
    out = skeleton_length(sk, resolution, spur)
    out.update(mask=mask, skeleton=sk, area_m2=float(mask[region].sum() * resolution ** 2))
    return out


def references(kind: str, a: float, entries, clip_radius: float = CLIP_RADIUS) -> dict:
    """Direct and minimal lengths, exact and clipped by the entry disks as measured."""
    return {"direct": reference_length(kind, a, "direct"),
            "minimal": reference_length(kind, a, "minimal"),
            "direct_clipped": clipped_length(direct_segments(entries), entries, clip_radius),
            "minimal_clipped": clipped_length(steiner_segments(entries), entries,
                                              clip_radius)}
