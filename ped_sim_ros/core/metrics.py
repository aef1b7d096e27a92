"""Measurements of collective phenomena: order parameters, counts, flows.

Definitions follow docs/physics.md, Measures; each function states its own.

Only what PedPy (the pedestrian-dynamics community's analysis library; the optional
extra ``analysis``, trajectories/pedpy_metrics.py) has no equivalent of is measured
here (issue 16): band_index and lane_order (lanes), runs_test (door oscillations),
rotation_order, correlation_time and lane_chirality (roundabouts), steady_flow (the flow
between the 10 % and the 80 % passing: PedPy selects no phase by passing number; it is
applied to PedPy's crossing times), plus a reference curve (weidmann_speed) and a fit
(linear_fit). The fundamental diagram's densities and speeds and the bottleneck's
crossings, N-t curve and windowed flow are PedPy's (studies.fundamental,
studies.bottleneck); the hand-written versions were deleted.
"""
from __future__ import annotations

import math

import numpy as np


def band_index(y: np.ndarray, direction: np.ndarray, y0: float, y1: float,
               width: float = 0.3, stride: float = 0.1) -> float:
    """Yamori's band index, weighted form: strips of ``width`` stepped by ``stride``
    across the corridor; Y = sum_b |n1_b - n2_b| / sum_b (n1_b + n2_b) with n1, n2 the
    walkers of each direction in strip b. 1 = perfectly separated lanes, a random
    mixture gives about 1/sqrt(<n per strip>)."""
    y = np.asarray(y, float)
    d = np.asarray(direction) > 0
    num = den = 0.0
    lo = y0
    while lo + width <= y1 + 1e-9:
        m = (y >= lo) & (y < lo + width)
        n1 = int(np.count_nonzero(m & d))
        n2 = int(np.count_nonzero(m & ~d))
        num += abs(n1 - n2)
        den += n1 + n2
        lo += stride
    return num / den if den else 0.0


def lane_order(y: np.ndarray, direction: np.ndarray, delta: float = 0.6) -> float:
    """Rex & Löwen's lane order parameter Phi = <((n_s - n_o)/(n_s + n_o))^2> over walkers
    j, counting the walkers k with |y_k - y_j| < delta/2 along the whole corridor
    (periodic in x) as same- (n_s) or opposite-direction (n_o) neighbours. Random
    mixture: Phi ~ 1/<n>; perfect lanes: 1."""
    y = np.asarray(y, float)
    d = np.where(np.asarray(direction) > 0, 1, -1)
    order = np.argsort(y)
    ys, ds = y[order], d[order]
    cs = np.concatenate([[0], np.cumsum(ds)])
    lo = np.searchsorted(ys, ys - delta / 2, side="right")
    hi = np.searchsorted(ys, ys + delta / 2, side="left")
    tot = (hi - lo) - 1                       # neighbours, excluding oneself
    signed = (cs[hi] - cs[lo]) - ds           # sum of directions of the neighbours
    same = (tot + signed * ds) / 2
    opp = tot - same
    ok = tot > 0
    if not ok.any():
        return 0.0
    return float(np.mean(((same[ok] - opp[ok]) / tot[ok]) ** 2))


def runs_test(signs) -> dict:
    """Wald-Wolfowitz runs test on a sequence of passing directions (+1/-1).

    runs = 1 + number of sign changes (so reversals = runs - 1); under random order
    mu = 1 + 2 n1 n2 / n, var = 2 n1 n2 (2 n1 n2 - n) / (n^2 (n - 1)); z = (runs - mu)/sd.
    Clustered passings (oscillation) give z << 0."""
    s = np.asarray(signs)
    n1 = int(np.count_nonzero(s > 0))
    n2 = int(np.count_nonzero(s < 0))
    n = n1 + n2
    runs = 1 + int(np.count_nonzero(s[1:] != s[:-1])) if n else 0
    if n1 == 0 or n2 == 0 or n < 3:
        return {"n": n, "n_pos": n1, "n_neg": n2, "runs": runs,
                "reversals": max(runs - 1, 0), "z": 0.0}
    mu = 1 + 2 * n1 * n2 / n
    var = 2 * n1 * n2 * (2 * n1 * n2 - n) / (n * n * (n - 1))
    z = (runs - mu) / math.sqrt(var) if var > 0 else 0.0
    return {"n": n, "n_pos": n1, "n_neg": n2, "runs": runs, "reversals": runs - 1,
            "z": float(z)}


def rotation_order(pos: np.ndarray, vel: np.ndarray, centre, radius: float) -> tuple:
    """Omega = < z . (r - c) x v / (|r - c| |v|) > over walkers within ``radius`` of the
    crossing centre c: +1 all circling anticlockwise, -1 clockwise, ~0 no rotation.
    Returns (Omega, number of walkers used)."""
    r = np.asarray(pos, float) - np.asarray(centre, float)
    v = np.asarray(vel, float)
    d = np.hypot(r[:, 0], r[:, 1])
    sp = np.hypot(v[:, 0], v[:, 1])
    m = (d < radius) & (d > 0.3) & (sp > 0.05)
    if not m.any():
        return 0.0, 0
    cross = r[m, 0] * v[m, 1] - r[m, 1] * v[m, 0]
    return float(np.mean(cross / (d[m] * sp[m]))), int(m.sum())


def weidmann_speed(rho, v0: float = 1.34, gamma: float = 1.913, rho_max: float = 5.4):
    """Weidmann (1993) speed-density relation, Kladek form:
    v = v0 (1 - exp(-gamma (1/rho - 1/rho_max)))."""
    rho = np.asarray(rho, float)
    return v0 * (1.0 - np.exp(-gamma * (1.0 / rho - 1.0 / rho_max)))


def steady_flow(times, n: int, lo: float = 0.1, hi: float = 0.8) -> float:
    """Flow (persons/s) through a line from the sorted passing ``times`` of ``n``
    walkers: J = (k_hi - k_lo) / (t[k_hi] - t[k_lo]) between passing number
    k_lo = round(lo n) and k_hi = round(hi n), so that the start-up (first walkers
    arriving at the exit) and the stragglers at the end are left out. NaN when fewer
    than k_hi + 1 walkers passed (the exit clogged)."""
    if not (0.0 <= lo < hi <= 1.0):
        raise ValueError(f"lo, hi: expected 0 <= lo < hi <= 1, got {lo}, {hi}")
    t = np.sort(np.asarray(times, float))
    k_lo, k_hi = int(round(lo * n)), int(round(hi * n))
    if len(t) <= k_hi or k_hi <= k_lo:
        return math.nan
    dt = t[k_hi] - t[k_lo]
    return float((k_hi - k_lo) / dt) if dt > 0 else math.nan


def linear_fit(x, y) -> dict:
    """Least-squares line y = slope x + intercept with its coefficient of determination
    R^2 = 1 - SS_res / SS_tot (1 = exactly linear)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2 or np.ptp(x) == 0:
        return {"slope": math.nan, "intercept": math.nan, "r2": math.nan, "n": int(len(x))}
    slope, intercept = np.polyfit(x, y, 1)
    res = y - (slope * x + intercept)
    tot = y - y.mean()
    ss_tot = float(np.sum(tot * tot))
    r2 = 1.0 - float(np.sum(res * res)) / ss_tot if ss_tot > 0 else 1.0
    return {"slope": float(slope), "intercept": float(intercept), "r2": r2, "n": int(len(x))}


def correlation_time(series, sample: float) -> float:
    """Time (s) at which the normalised autocorrelation of ``series`` (sampled every
    ``sample`` s) first drops below 1/e; the length of the series if it never does.
    A persistent rotation (roundabout) has a long one, walkers crossing independently
    a short one (about the time a walker spends in the measuring area)."""
    x = np.asarray(series, float)
    x = x - x.mean()
    if len(x) < 2 or not np.any(x):
        return 0.0
    ac = np.correlate(x, x, "full")[len(x) - 1:]
    ac = ac / ac[0]
    below = np.nonzero(ac < math.exp(-1))[0]
    return float(sample * (below[0] if len(below) else len(x)))


def lane_chirality(pos, desired, centre, half_width: float, inner: float,
                   outer: float) -> tuple:
    """Which side the counterflows keep in the arms of a crossing, signed as a rotation
    about the centre c: +1 all keep right (anticlockwise round the crossing), -1 all
    keep left, 0 mixed. East-west arms (inner < |x - cx| < outer, |y - cy| < half_width):
    chi_EW = < -(y - cy) e_x > / half_width; north-south arms likewise
    chi_NS = < (x - cx) e_y > / half_width, with e the walker's desired direction.
    Returns (chi_EW, chi_NS, n_EW, n_NS)."""
    p = np.asarray(pos, float)
    e = np.asarray(desired, float)
    dx, dy = p[:, 0] - centre[0], p[:, 1] - centre[1]
    ew = (np.abs(dx) > inner) & (np.abs(dx) < outer) & (np.abs(dy) < half_width) & \
        (np.abs(e[:, 0]) > 0.5)
    ns = (np.abs(dy) > inner) & (np.abs(dy) < outer) & (np.abs(dx) < half_width) & \
        (np.abs(e[:, 1]) > 0.5)
    chi_ew = float(np.mean(-dy[ew] * np.sign(e[ew, 0])) / half_width) if ew.any() else 0.0
    chi_ns = float(np.mean(dx[ns] * np.sign(e[ns, 1])) / half_width) if ns.any() else 0.0
    return chi_ew, chi_ns, int(ew.sum()), int(ns.sum())
