"""Statistics of a trail system on the lattice ([HMS94] Fig. 5, module ``lattice``):
how concentrated the markings are (top share, participation), how much of the lattice
they cover, and how many separate trail segments they form (connected components)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .lattice import LatticeModel, neighbour_table
from .lattice_params import BOUNDARIES


@njit(cache=True)
def components(mask, nbr, min_size):
    """Connected components of mask (M,) bool on the lattice graph nbr; sizes >= min_size."""
    M = mask.size
    label = np.full(M, -1, dtype=np.int64)
    stack = np.empty(M, dtype=np.int64)
    sizes = []
    n = 0
    for s0 in range(M):
        if not mask[s0] or label[s0] >= 0:
            continue
        label[s0] = n
        top = 0
        stack[0] = s0
        size = 0
        while top >= 0:
            s = stack[top]
            top -= 1
            size += 1
            for d in range(6):
                j = nbr[s, d]
                if j >= 0 and mask[j] and label[j] < 0:
                    label[j] = n
                    top += 1
                    stack[top] = j
        sizes.append(size)
        n += 1
    count = 0
    for z in sizes:
        if z >= min_size:
            count += 1
    return count, n


#: share of sites whose markings form the "top" share statistic
TOP_FRACTION = 0.05
#: a site is "covered" if |V| > q e^{-1}: at least one footprint no older than T
COVER_LEVEL = math.exp(-1.0)
#: a site belongs to a trail if |V| exceeds this multiple of the mean |V| over all sites
TRAIL_FACTOR = 3.0
#: connected trail sets with fewer sites are not counted as segments
MIN_SEGMENT = 10


def trail_statistics(source, visits=None, *, q: float | None = None,
                     boundary: str = "periodic") -> dict:
    """Measures of the trail system of a field V (or of a LatticeModel).

    - ``top5_share``: share of all markings sum|V| held by the 5 % most marked sites
      (uniform use: ~0.05 plus shot noise; one trail: -> 1).
    - ``coverage``: fraction of sites with |V| > q e^{-1} (one footprint of age <= T):
      the part of the surface "covered with markings" ([HMS94]: only partially
      covered when trails exist).
    - ``n_segments``: connected components (six-neighbour lattice graph) of the trail
      set {|V| > 3 <|V|>} with at least 10 sites. Uniform use gives shot-noise peaks
      of a few sites only (Poisson: P(X > 3 mean) is tiny for mean >= 5), a trail is a
      line of sites each marked at several times the average.
    - ``participation``: (sum|V|)^2 / (M sum|V|^2), 1 for uniform, m/M for m equal sites.
    - ``visit_top5_share``: top5 share of the frequency of use (visits), if given.
    """
    if isinstance(source, LatticeModel):
        model = source
        V = model.V.reshape(model.H, model.W)
        visits = model.visits if visits is None else visits
        q = model.params.q if q is None else q
        nbr = model.nbr
    else:
        V = np.asarray(source, dtype=np.float64)
        if V.ndim != 2:
            raise ValueError(f"field: expected a 2-d (H, W) array, got shape {V.shape}")
        if not np.all(np.isfinite(V)):
            raise ValueError("field: expected finite values, got NaN or inf")
        if boundary not in BOUNDARIES:
            raise ValueError(f"boundary: expected one of {BOUNDARIES}, got {boundary!r}")
        q = 1.0 if q is None else q
        nbr = neighbour_table(V.shape[1], V.shape[0], boundary)
    a = np.abs(V).ravel()
    M = a.size
    total = float(a.sum())
    out = {"total_marking": total}
    if total > 0:
        k = max(1, int(round(TOP_FRACTION * M)))
        top = np.partition(a, M - k)[M - k:]
        out["top5_share"] = float(top.sum() / total)
        out["participation"] = float(total * total / (M * float(np.dot(a, a))))
        mask = a > TRAIL_FACTOR * (total / M)
        nseg, _ = components(mask, nbr, MIN_SEGMENT)
        out["n_segments"] = int(nseg)
        out["trail_area"] = float(mask.mean())
    else:
        out.update(top5_share=0.0, participation=0.0, n_segments=0, trail_area=0.0)
    out["coverage"] = float(np.mean(a > COVER_LEVEL * q)) if q > 0 else 0.0
    out["field_variance"] = float(np.var(V))
    if visits is not None:
        vis = np.asarray(visits, dtype=np.float64).ravel()
        vt = float(vis.sum())
        if vt > 0:
            k = max(1, int(round(TOP_FRACTION * vis.size)))
            out["visit_top5_share"] = float(np.partition(vis, vis.size - k)[vis.size - k:].sum()
                                            / vt)
            out["visited_fraction"] = float(np.mean(vis > 0))
    return out
