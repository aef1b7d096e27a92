"""Way systems between entry points: the planning use of the trail model [HMS94].

"One has to specify the advantage q of using existing trails and to simulate the
expected flows of pedestrians that enter the considered system at certain entry points
with the intention to reach certain destinations" (HMS94, after Eq. V_tot). This module
does that for three entry points at the corners of an equilateral triangle and four at
the corners of a square, and measures the way system that evolves:

* scenarios: ``way_system_dict`` / ``way_system_scenario`` (the format of
  config/triangle.yaml and config/square.yaml): one Poisson flow per ordered pair of
  entries, open ground, trail field on;
* ``run_trail_scenario``: runs one on the core (``ScenarioRun`` + ``TrailField``) with a
  ``TrailRecorder`` (time-averaged field, share of walker steps on trails, closest
  approach of two walkers, speeds);
* ``network_length``: length of the trail network = thresholded field -> skeleton
  (Zhang-Suen thinning) -> branches traced and measured as polylines, outside the entry
  disks; compared with the direct system (all pairs joined by straight lines: 3a,
  (4 + 2 sqrt 2) a) and the minimal one (Steiner tree: sqrt 3 a, (1 + sqrt 3) a),
  clipped the same way. lambda = (L - L_St) / (L_dir - L_St): 1 = direct, 0 = minimal;
* ``q_sweep``: lambda against q over seeds; ``draw_trail_picture``: grey-scale picture
  of V_tr with the entries marked (paper Fig. 5 style); ``bench_trail``: step time with
  and without the trail field.

``python -m ped_sim_ros.trail_study sweep|run|bench ...`` runs them from a shell.
Parameter sources: core/params.py; choices of this module are marked [P] and explained
in docs/trails.md.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
from numba import njit

from ped_sim_ros.core.params import TrailParams
from ped_sim_ros.core.trail import TrailField

SQRT3 = math.sqrt(3.0)
KINDS = ("triangle", "square")


# --------------------------------------------------------------------------- geometry
def entry_points(kind: str, a: float, margin: float = 0.0) -> np.ndarray:
    """Corners of an equilateral triangle or a square of side ``a`` (m), lower-left
    corner at (margin, margin)."""
    if kind == "triangle":
        pts = [(0.0, 0.0), (a, 0.0), (0.5 * a, 0.5 * SQRT3 * a)]
    elif kind == "square":
        pts = [(0.0, 0.0), (a, 0.0), (a, a), (0.0, a)]
    else:
        raise ValueError(f"kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    return np.array(pts) + margin


def direct_segments(entries) -> np.ndarray:
    """The direct way system: a straight line between every pair of entries (k, 4)."""
    e = np.asarray(entries, float)
    return np.array([(*e[i], *e[j]) for i in range(len(e)) for j in range(i + 1, len(e))])


def steiner_segments(entries) -> np.ndarray:
    """The minimal way system (Steiner tree) of an equilateral triangle (a star from the
    centre) or a square (two Steiner points on the mid-line, 120 degrees everywhere)."""
    e = np.asarray(entries, float)
    if len(e) == 3:
        c = e.mean(0)
        return np.array([(*c, *p) for p in e])
    if len(e) == 4:
        c = e.mean(0)
        a = np.linalg.norm(e[1] - e[0])
        d = 0.5 * a / SQRT3                        # Steiner points at c -+ (a/2 - d) x
        ex = (e[1] - e[0]) / a
        s1 = c - (0.5 * a - d) * ex
        s2 = c + (0.5 * a - d) * ex
        return np.array([(*s1, *e[0]), (*s1, *e[3]), (*s2, *e[1]), (*s2, *e[2]),
                         (*s1, *s2)])
    raise ValueError(f"entries: expected 3 or 4 points, got {len(e)}")


def reference_length(kind: str, a: float, which: str) -> float:
    """Exact lengths: direct 3a | (4 + 2 sqrt 2) a; minimal sqrt(3) a | (1 + sqrt 3) a."""
    table = {("triangle", "direct"): 3.0, ("triangle", "minimal"): SQRT3,
             ("square", "direct"): 4.0 + 2.0 * math.sqrt(2.0),
             ("square", "minimal"): 1.0 + SQRT3}
    if (kind, which) not in table:
        raise ValueError(f"expected kind in {KINDS} and which in (direct, minimal), got "
                         f"{kind!r}, {which!r}")
    return table[(kind, which)] * a


def clipped_length(segments, centres, radius: float, step: float = 0.005) -> float:
    """Length of the union of segments outside the disks of ``radius`` around
    ``centres`` (each segment sampled every ``step`` m; overlaps are not merged)."""
    segs = np.asarray(segments, float).reshape(-1, 4)
    c = np.asarray(centres, float).reshape(-1, 2)
    total = 0.0
    for x0, y0, x1, y1 in segs:
        L = math.hypot(x1 - x0, y1 - y0)
        k = max(int(math.ceil(L / step)), 1)
        t = (np.arange(k) + 0.5) / k
        pts = np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)])
        if len(c):
            d = np.min(np.hypot(pts[:, None, 0] - c[None, :, 0],
                                pts[:, None, 1] - c[None, :, 1]), axis=1)
            total += L * float(np.mean(d > radius))
        else:
            total += L
    return total


# --------------------------------------------------------------------------- scenarios
#: Defaults of the bundled way-system scenarios [P] (docs/trails.md, "Choices"):
#: side 30 m; 0.1 walkers/s per ordered pair; T = 400 s (40 walkers of each pair per
#: durability, so trails are reinforced before they fade); footprint range sigma = 1 m
#: (with the repulsion's 0.3 m trails never reach each other: no way system changes);
#: q (None: ``DEFAULT_Q``) below the collapse; 2500 s ~ 6 T; 0.5 m cells (sigma / 2);
#: stride 4 (stamps 0.27 m apart: field within 0.5 % of stride 1 along a trail).
WAY_DEFAULTS = dict(a=30.0, rate=0.1, q=None, T=400.0, duration=2500.0, seed=1,
                    resolution=0.5, stride=4, step_time=2.0, source_radius=1.0,
                    goal_radius=1.0, goal_area=1.0, margin=6.0, sigma=1.0, cutoff=5.0,
                    coupling="force", attractiveness=0.0, visibility=3.0, saturation=0.0,
                    sideways=False)
#: q of the bundled scenarios [P]: the largest sweep value at which no seed collapsed
#: (docs/trails.md, table): the triangle collapses from 0.016, the square (whose
#: diagonals cross in a four-trail junction) from 0.008.
DEFAULT_Q = {"triangle": 0.012, "square": 0.004}


def way_system_dict(kind: str = "triangle", **kw) -> dict:
    """A way-system scenario in the YAML format of docs/scenario_format.md: open ground
    (no walls), an entry at each corner, one Poisson flow of ``rate`` walkers/s per
    ordered pair of entries (from a disc of ``source_radius`` around one corner to the
    other corner, arrival within ``goal_radius``), trail field on. The geometry is also
    written to ``metrics.way_system`` for ``trail_metrics``."""
    unknown = set(kw) - set(WAY_DEFAULTS)
    if unknown:
        raise ValueError(f"unknown way-system setting(s) {sorted(unknown)}; known: "
                         f"{sorted(WAY_DEFAULTS)}")
    o = {**WAY_DEFAULTS, **kw}
    if o["q"] is None:
        o["q"] = DEFAULT_Q.get(kind, 0.004)
    a, m = float(o["a"]), float(o["margin"])
    e = entry_points(kind, a, m)
    hi = e.max(0) + m
    names = "ABCD"
    flows = []
    for i in range(len(e)):
        for j in range(len(e)):
            if i == j:
                continue
            flows.append({"name": f"{names[i]}->{names[j]}",
                          "source": {"circle": [float(e[i, 0]), float(e[i, 1]),
                                                float(o["source_radius"])]},
                          "goals": [{"circle": [float(e[j, 0]), float(e[j, 1]),
                                                float(o["goal_area"])]}
                                    if o["goal_area"] > 0 else
                                    {"point": [float(e[j, 0]), float(e[j, 1])]}],
                          "goal_radius": float(o["goal_radius"]),
                          "on_arrival": "remove", "rate": float(o["rate"]),
                          "process": "poisson"})
    n_pairs = len(e) * (len(e) - 1)
    return {
        "name": kind,
        "description": f"Way system between {len(e)} entry points at the corners of a "
                       f"{kind} of side {a:g} m; {o['rate']:g} walkers/s for each of the "
                       f"{n_pairs} ordered pairs; trails with q = {o['q']:g} 1/s, "
                       f"T = {o['T']:g} s.",
        "seed": int(o["seed"]),
        "duration": float(o["duration"]),
        "model": "social_force",
        "world": {"bounds": [0.0, 0.0, float(hi[0]), float(hi[1])]},
        "social_force": {"step_time": float(o["step_time"])},
        "trail": {"enabled": True, "q": float(o["q"]), "T": float(o["T"]),
                  "resolution": float(o["resolution"]), "stride": int(o["stride"]),
                  "sigma": float(o["sigma"]), "cutoff": float(o["cutoff"]),
                  **({"coupling": "direction", "attractiveness": float(o["attractiveness"]),
                      "visibility": float(o["visibility"]), "sideways": bool(o["sideways"])}
                     if o["coupling"] == "direction" else {}),
                  **({"saturation": float(o["saturation"])} if o["saturation"] else {})},
        "flows": flows,
        "metrics": {"way_system": {"kind": kind, "side": a,
                                   "entries": e.tolist(), "rate": float(o["rate"])}},
    }


def way_system_scenario(kind: str = "triangle", **kw):
    """``way_system_dict`` validated by the scenario loader (``Scenario``)."""
    from ped_sim_ros.scenario import scenario_from_dict
    return scenario_from_dict(way_system_dict(kind, **kw), source=f"<way system {kind}>")


def way_geometry(scenario) -> dict | None:
    """(kind, side, entries, rate) of a way-system scenario: ``metrics.way_system`` if
    present, else inferred from the flows' sources (each source centre = one entry)."""
    ws = (getattr(scenario, "metrics", None) or {}).get("way_system")
    if ws:
        return {"kind": ws["kind"], "side": float(ws["side"]),
                "entries": np.asarray(ws["entries"], float),
                "rate": float(ws.get("rate", 0.0))}
    return None


# --------------------------------------------------------------------------- recording
@njit(cache=True)
def _closest_pairs(pos, n, centres, rclip, contact):
    """Smallest distance between two walkers that are both farther than ``rclip`` from
    every entry, and the number of such pairs closer than ``contact``."""
    keep = np.ones(n, np.bool_)
    for i in range(n):
        for k in range(centres.shape[0]):
            if (pos[i, 0] - centres[k, 0]) ** 2 + (pos[i, 1] - centres[k, 1]) ** 2 \
                    < rclip * rclip:
                keep[i] = False
    dmin = np.inf
    close = 0
    for i in range(n):
        if not keep[i]:
            continue
        for j in range(i + 1, n):
            if not keep[j]:
                continue
            d = math.sqrt((pos[i, 0] - pos[j, 0]) ** 2 + (pos[i, 1] - pos[j, 1]) ** 2)
            if d < dmin:
                dmin = d
            if d < contact:
                close += 1
    return dmin, close


#: Body radius below which two walkers' centres count as a collision [P]: 0.2 m, the
#: shoulder half-width used by JuPedSim's social force agents and HM95's pictures.
CONTACT = 0.2


class TrailRecorder:
    """Measurements taken during a run (a ``sim.post_step`` hook).

    * ``mean_field``: V_tr averaged over samples every ``sample_s`` seconds from
      ``average_from`` on (the network is measured on it, not on one noisy frame);
    * ``on_trail``: per window of ``window_s``, the share of walker steps (outside the
      entry disks) taken where V_tr <= -threshold;
    * closest approach of two walkers outside the entry disks (``CONTACT``: collision);
    * mean speed outside the entry disks.
    """

    def __init__(self, trail: TrailField, entries, threshold: float, clip_radius: float,
                 average_from: float, sample_s: float = 1.0, window_s: float = 100.0):
        self.trail = trail
        self.entries = np.ascontiguousarray(np.asarray(entries, float).reshape(-1, 2))
        self.threshold = float(threshold)
        self.clip = float(clip_radius)
        self.average_from = float(average_from)
        self.sample_s = float(sample_s)
        self.window_s = float(window_s)
        self.sum_field = np.zeros(trail.shape)
        self.n_field = 0
        self.windows: dict[int, list] = {}
        self.dmin = math.inf
        self.close_steps = 0
        self.pair_steps = 0
        self.speed_sum = 0.0
        self.speed_n = 0
        self._next_sample = 0.0

    def attach(self, sim) -> "TrailRecorder":
        sim.post_step.append(self)
        return self

    def __call__(self, sim) -> None:
        st = sim.state
        n = st.n
        if n >= 2:
            d, c = _closest_pairs(st.raw("pos"), n, self.entries, self.clip, CONTACT)
            self.dmin = min(self.dmin, d)
            self.close_steps += c
        if sim.time + 1e-9 < self._next_sample:
            return
        self._next_sample += self.sample_s
        if n:
            pos = st.pos
            far = np.min(np.hypot(pos[:, None, 0] - self.entries[None, :, 0],
                                  pos[:, None, 1] - self.entries[None, :, 1]), 1) > self.clip
            if far.any():
                v = self.trail.values_at(pos[far])
                w = self.windows.setdefault(int(sim.time // self.window_s), [0, 0])
                w[0] += int(np.sum(v <= -self.threshold))
                w[1] += int(far.sum())
                sp = np.hypot(st.vel[far, 0], st.vel[far, 1])
                self.speed_sum += float(sp.sum())
                self.speed_n += len(sp)
        if sim.time >= self.average_from - 1e-9:
            self.sum_field += self.trail.field64()
            self.n_field += 1

    @property
    def mean_field(self) -> np.ndarray:
        return self.sum_field / max(self.n_field, 1)

    def on_trail_share(self) -> list[tuple[float, float]]:
        """[(window start s, share of sampled walker positions on trail cells)]."""
        return [(k * self.window_s, w[0] / w[1]) for k, w in sorted(self.windows.items())
                if w[1] > 0]

    @property
    def mean_speed(self) -> float:
        return self.speed_sum / self.speed_n if self.speed_n else math.nan


def pass_depth(step_time: float, speed: float, sigma: float, cutoff: float) -> float:
    """Time-integral (s) of V_a/V0 on the centre line of one walker's path, i.e. how deep
    (in units of q V0) one passage makes a trail: (1/v) int e^{-b/sigma} dxi along the
    path, b = 0 on the focal segment (length s = v step_time) and b = sqrt(e (s + e))
    at a distance e beyond either end (Eq7 on the axis), cut at b = cutoff."""
    s = speed * step_time
    e_c = 0.5 * (-s + math.sqrt(s * s + 4.0 * cutoff * cutoff))
    e = np.linspace(0.0, e_c, 20001)
    tail = np.trapezoid(np.exp(-np.sqrt(e * (s + e)) / sigma), e)
    return (s + 2.0 * tail) / speed


#: The network is the set of cells deeper than this fraction of D_pair [P]
#: (docs/trails.md: validated on synthetic fields; 1/4 keeps a direct trail of one pair
#: whose walkers spread over a metre).
THRESHOLD_FRACTION = 0.25


def pair_depth(scenario) -> float:
    """D_pair (m^2/s^2): steady depth of the trail of one pair of entries if all its
    walkers (both directions, ``rate`` each) used one line: 2 nu T q V0 c_pass, with
    c_pass = ``pass_depth`` at the mean desired speed."""
    geo = way_geometry(scenario)
    if geo is None:
        raise ValueError("scenario: expected a way-system scenario (metrics.way_system)")
    tp, sf = scenario.trail, scenario.social_force
    c = pass_depth(sf.step_time, sf.speed_mean, tp.sigma, tp.cutoff)
    return 2.0 * geo["rate"] * tp.T * tp.q * tp.V0 * c


# --------------------------------------------------------------------------- network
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


# --------------------------------------------------------------------------- runs
def _as_scenario(scenario_or_path):
    if isinstance(scenario_or_path, (str, bytes)) or hasattr(scenario_or_path, "__fspath__"):
        from ped_sim_ros.scenario import load_scenario
        return load_scenario(scenario_or_path)
    return scenario_or_path


def _with_trail(scenario, **changes):
    """A copy of the scenario with trail parameters changed (e.g. q for a sweep)."""
    import dataclasses
    return dataclasses.replace(scenario, trail=scenario.trail.replace(**changes))


class TrailRun:
    """A way-system run: ``run`` (core ScenarioRun), ``trail`` (TrailField),
    ``recorder`` (TrailRecorder), ``scenario``, ``geometry`` (entries...)."""

    def __init__(self, scenario, seed=None, parallel: bool = True,
                 average_last: float | None = None):
        from ped_sim_ros.core.sim import ScenarioRun
        self.scenario = scenario
        self.geometry = way_geometry(scenario)
        self.run = ScenarioRun(scenario, seed=seed, parallel=parallel)
        self.sim = self.run.sim
        self.trail = TrailField.for_sim(self.sim, scenario.trail)
        self.recorder = None
        self.collapsed_at = None
        if self.geometry is not None:
            dur = scenario.duration
            avg = average_last if average_last is not None else min(dur / 3.0,
                                                                     scenario.trail.T)
            self.threshold = THRESHOLD_FRACTION * pair_depth(scenario)
            self.recorder = TrailRecorder(self.trail, self.geometry["entries"],
                                          self.threshold, CLIP_RADIUS,
                                          average_from=dur - avg).attach(self.sim)

    def expected_walkers(self) -> float:
        """Walkers present in free flow: sum over flows of rate x distance / speed."""
        sc = self.scenario
        v = sc.social_force.speed_mean
        total = 0.0
        for f in sc.flows:
            if f.goals:
                g = f.goals[0].coords
                d = math.hypot(g[0] - f.source.coords[0], g[1] - f.source.coords[1])
                total += f.rate * d / v
        return total

    def advance(self, seconds: float, progress=None) -> "TrailRun":
        """Run on; stops early (``collapsed_at`` set) when walkers pile up: more than
        ``COLLAPSE_FACTOR`` times the free-flow number are in the world, i.e. the trails
        hold them (the paper's "q too large")."""
        t_end = self.sim.time + seconds
        limit = COLLAPSE_FACTOR * self.expected_walkers() + 10
        while self.sim.time < t_end - 1e-9 and self.collapsed_at is None:
            self.run.advance(min(10.0, t_end - self.sim.time))
            if self.sim.state.n > limit:
                self.collapsed_at = self.sim.time
            if progress:
                progress(self.sim.time)
        return self


#: A run has collapsed when this many times the free-flow number of walkers are in the
#: world [P]: Poisson fluctuations of the free flow stay below 2x (pilot runs); a
#: collapse piles up 10x and more within a few T.
COLLAPSE_FACTOR = 3.0


def run_trail_scenario(scenario, duration: float | None = None, seed: int | None = None,
                       picture: str | None = None, progress: bool = False,
                       **trail_changes) -> dict:
    """Run a trail scenario (path or ``Scenario``) headless; ``trail_changes`` override
    TrailParams (e.g. q=0.1). Returns ``trail_metrics`` plus the run itself (key
    ``run``: a ``TrailRun``)."""
    sc = _as_scenario(scenario)
    if trail_changes:
        sc = _with_trail(sc, **trail_changes)
    if duration is not None:
        import dataclasses
        sc = dataclasses.replace(sc, duration=float(duration))
    tr = TrailRun(sc, seed=seed)
    prog = None
    if progress:
        def prog(t):
            print(f"\r{sc.name}: {t:7.1f}/{sc.duration:.0f} s, {tr.sim.state.n} walkers",
                  end="", file=sys.stderr, flush=True)
    tr.advance(sc.duration, prog)
    if progress:
        print(file=sys.stderr)
    out = trail_metrics(tr)
    if picture:
        draw_trail_picture(tr, tr.trail, picture)
        out["picture"] = picture
    out["run"] = tr
    return out


def trail_metrics(run, sim=None, trail=None) -> dict:
    """Measurements of a trail run, JSON-ready.

    ``trail_metrics(trail_run)`` for a ``TrailRun``; ``trail_metrics(scenario, sim,
    trail)`` for any run (the CLI's): the network length needs a way-system scenario
    (``metrics.way_system``), the rest works for any scenario.
    """
    if isinstance(run, TrailRun):
        tr, scenario, sim, trail = run, run.scenario, run.sim, run.trail
    else:
        tr, scenario = None, run
        if sim is None or trail is None:
            raise ValueError("trail_metrics: expected a TrailRun, or (scenario, sim, trail)")
    f = trail.field64()
    out = {"time_s": round(float(sim.time), 3), "q": trail.params.q, "T": trail.params.T,
           "stride": trail.params.stride, "coupling": trail.params.coupling,
           "attractiveness": trail.params.attractiveness,
           "visibility": trail.params.visibility,
           "min_V_tr": float(f.min()) if f.size else 0.0,
           "walker_steps_counted": int(trail.usage.sum()),
           "cells_used": int((trail.usage > 0).sum())}
    geo = way_geometry(scenario)
    if geo is None:
        return out
    rec = tr.recorder if tr is not None else None
    field = rec.mean_field if (rec is not None and rec.n_field) else f
    thr = THRESHOLD_FRACTION * pair_depth(scenario) if scenario.trail.q > 0 else math.inf
    if not math.isfinite(thr):
        net = {"length": 0.0, "branches": 0, "spurs_dropped": 0, "area_m2": 0.0}
    else:
        net = network_length(field, trail.origin, trail.resolution, thr, geo["entries"])
    ref = references(geo["kind"], geo["side"], geo["entries"])
    L, Ld, Lm = net["length"], ref["direct_clipped"], ref["minimal_clipped"]
    out.update({"kind": geo["kind"], "side_m": geo["side"], "threshold": thr,
                "network_length_m": round(L, 3), "direct_m": round(Ld, 3),
                "minimal_m": round(Lm, 3), "direct_exact_m": round(ref["direct"], 3),
                "minimal_exact_m": round(ref["minimal"], 3),
                "lambda": round((L - Lm) / (Ld - Lm), 4),
                "branches": net["branches"], "trail_area_m2": round(net["area_m2"], 2),
                "clip_radius_m": CLIP_RADIUS})
    if rec is not None:
        out.update({"on_trail_share": [(t, round(s, 4)) for t, s in rec.on_trail_share()],
                    "min_distance_m": round(rec.dmin, 4) if math.isfinite(rec.dmin) else None,
                    "contact_pair_steps": rec.close_steps,
                    "mean_speed": round(rec.mean_speed, 4),
                    "field_samples": rec.n_field})
    out["walkers_total"] = int(sim.state.next_id)
    if tr is not None:
        out["collapsed_at_s"] = tr.collapsed_at
        out["walkers_now"] = int(sim.state.n)
        out["walkers_free_flow"] = round(tr.expected_walkers(), 2)
        out["trail_force_scale"] = round(pair_depth(scenario) / scenario.trail.sigma, 3)
        out["contacts_per_walker_s"] = round(
            rec.close_steps * sim.params.dt / max(sim.state.next_id, 1), 5) if rec else None
    return out


# --------------------------------------------------------------------------- picture
def draw_trail_picture(sim_or_run, trail: TrailField, path: str, entries=None,
                       title: str | None = None, field=None) -> str:
    """Grey-scale picture of V_tr (darker = deeper trail, like the paper's Fig. 5) with
    the entry points marked and the walkers as dots. ``sim_or_run``: a Simulation,
    ScenarioRun or TrailRun; ``entries`` (k, 2) default: the way system's. ``field``:
    another field to draw (e.g. the recorder's time average)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sim = getattr(sim_or_run, "sim", sim_or_run)
    if entries is None and isinstance(sim_or_run, TrailRun) and sim_or_run.geometry:
        entries = sim_or_run.geometry["entries"]
    f = trail.field64() if field is None else np.asarray(field, float)
    H, W = f.shape
    x0, y0 = trail.origin
    ext = (x0, x0 + W * trail.resolution, y0, y0 + H * trail.resolution)
    depth = -f
    top = np.percentile(depth[depth > 0], 99.5) if np.any(depth > 0) else 1.0
    w = ext[1] - ext[0]
    h = ext[3] - ext[2]
    sc = 7.0 / max(w, h)
    fig, ax = plt.subplots(figsize=(w * sc + 0.6, h * sc + 0.9), dpi=120)
    ax.imshow(np.clip(depth / top, 0, 1), origin="lower", cmap="Greys", vmin=0, vmax=1,
              extent=ext, interpolation="bilinear")
    st = sim.state
    if st.n:
        ax.plot(st.pos[:, 0], st.pos[:, 1], ".", ms=3, color="#d35400", label="walkers")
    if entries is not None:
        e = np.asarray(entries, float).reshape(-1, 2)
        ax.plot(e[:, 0], e[:, 1], "o", ms=9, mfc="none", mec="#1f3a93", mew=2,
                label="entry points")
        for k, (x, y) in enumerate(e):
            ax.annotate("ABCDEFGH"[k % 8], (x, y), xytext=(6, 6),
                        textcoords="offset points", color="#1f3a93", fontsize=11)
    p = trail.params
    ax.set_title(title or f"trail potential, t = {sim.time:.0f} s  (q = {p.q:g} 1/s, "
                          f"T = {p.T:g} s; black = -V_tr >= {top:.3g} m^2/s^2)",
                 fontsize=9)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- sweep
def q_sweep(kind: str = "triangle", qs=(0.001, 0.002, 0.004, 0.008, 0.012, 0.016, 0.024),
            seeds=(1, 2, 3), workers: int = 1, pictures: str | None = None,
            key: str = "q", **way) -> list[dict]:
    """lambda (and the rest of ``trail_metrics``) for each value of ``key`` (a
    way-system setting: q, or attractiveness with coupling="direction") and seed.
    ``workers`` > 1 runs cases in parallel processes (one numba thread each)."""
    if key not in WAY_DEFAULTS:
        raise ValueError(f"key: expected a way-system setting ({sorted(WAY_DEFAULTS)}), "
                         f"got {key!r}")
    jobs = [(kind, key, float(q), int(s), way, pictures) for q in qs for s in seeds]
    from ped_sim_ros.pool import pool_map
    return pool_map(_sweep_case, jobs, workers)


def _sweep_case(job) -> dict:
    kind, key, q, seed, way, pictures = job
    sc = way_system_scenario(kind, **{**way, key: q, "seed": seed})
    t0 = time.perf_counter()
    tag = "q" if key == "q" else "k" if key == "attractiveness" else key
    pic = f"{pictures}/{kind}_{tag}{q:g}_seed{seed}.png" if pictures else None
    out = run_trail_scenario(sc, picture=pic)
    out.pop("run")
    out.pop("on_trail_share_full", None)
    out["seed"] = seed
    out["sweep_key"] = key
    out["sweep_value"] = q
    out["wall_s"] = round(time.perf_counter() - t0, 2)
    return out


def summarise_sweep(rows) -> list[dict]:
    """Per q: mean and spread of lambda over the seeds that did not collapse, how many
    collapsed, contacts per walker and speed."""
    by_q: dict[float, list] = {}
    for r in rows:
        by_q.setdefault(r.get("sweep_value", r["q"]), []).append(r)
    out = []
    for q in sorted(by_q):
        rs = by_q[q]
        ok = [r for r in rs if r.get("collapsed_at_s") is None]
        lam = [r["lambda"] for r in ok]
        out.append({"kind": rs[0]["kind"], rs[0].get("sweep_key", "q"): q,
                    "seeds": len(rs),
                    "collapsed": len(rs) - len(ok),
                    "trail_force_scale": rs[0]["trail_force_scale"],
                    "lambda_mean": round(float(np.mean(lam)), 4) if lam else None,
                    "lambda_min": round(float(np.min(lam)), 4) if lam else None,
                    "lambda_max": round(float(np.max(lam)), 4) if lam else None,
                    "contacts_per_walker_s": round(float(np.mean(
                        [r["contacts_per_walker_s"] for r in rs])), 5),
                    "mean_speed": round(float(np.nanmean([r["mean_speed"] for r in ok])), 4)
                    if ok else None})
    return out


# --------------------------------------------------------------------------- bench
def _bench_world(n: int, side: float, seed: int = 0, parallel: bool = True):
    """A square hall side x side (walls at y = 0 and y = side, periodic in x) with n
    walkers, half walking each way: the lead's bench corridor, widened to fill the
    400 x 400 trail grid."""
    from ped_sim_ros.bench import corridor
    return corridor(n, 0.0, parallel=parallel, seed=seed, width=side, length=side)


def _time_steps(sim, steps: int, repeats: int = 5) -> float:
    """Best ms per step over ``repeats`` blocks of ``steps`` steps (the minimum: other
    processes on a shared 2-core machine only ever add time)."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.step(steps)
        out.append((time.perf_counter() - t0) / steps * 1e3)
    return float(np.min(out))


def _time_call(fn, reps: int, repeats: int = 5) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for m in range(reps):
            fn(m)
        best = min(best, (time.perf_counter() - t0) / reps * 1e3)
    return best


def bench_trail(sizes=(1000, 10000), grid=(400, 400), strides=(1, 4, 8),
                resolution: float = 0.25) -> list[dict]:
    """ms per step of the plain model vs the same crowd with the trail field on a
    ``grid`` (cells of ``resolution`` m, so a hall of grid * resolution m), for each
    ``stride``; the production and force kernels alone; overhead %. Target (issue 4):
    trails add at most 30 % to the plain step time. Times are the best of 5 blocks.
    The same crowd (seed) with and without trails; q = 0.001 keeps the crowds alike."""
    H, W = grid
    if H != W:
        raise ValueError(f"grid: expected a square grid, got {grid}")
    side = W * resolution
    rows = []
    for n in sizes:
        steps = max(10, min(100, int(1_000_000 / n)))
        plain = _bench_world(n, side)
        plain.step(5)
        t_plain = _time_steps(plain, steps)
        for k in strides:
            sim = _bench_world(n, side)
            tp = TrailParams(enabled=True, q=0.001, T=100.0, resolution=resolution,
                             stride=k)
            tf = TrailField.for_sim(sim, tp)
            sim.step(5)
            t_trail = _time_steps(sim, steps)
            # the kernels alone, on this crowd
            st = sim.state
            acc = np.zeros((st.n, 2))
            reps = max(5, steps // 4)
            t_prod = _time_call(lambda m: tf.produce(
                st.pos, st.vel, st.n, sim.params.dt, sim.params.step_time, st.id, m), reps)
            t_force = _time_call(lambda m: tf.add_force(st.raw("pos"), st.n, acc), reps)
            rows.append({"section": "trail", "n": n, "grid": f"{H}x{W}",
                         "resolution_m": resolution, "stride": k,
                         "ms_per_step_plain": round(t_plain, 3),
                         "ms_per_step_trail": round(t_trail, 3),
                         "overhead_pct": round(100.0 * (t_trail / t_plain - 1.0), 1),
                         "ms_production": round(t_prod, 3), "ms_force": round(t_force, 3),
                         "target_pct": 30.0})
    return rows


# --------------------------------------------------------------------------- CLI
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ped_sim_ros.trail_study",
                                description="way systems of the trail model (docs/trails.md)")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("sweep", help="lambda against q over seeds")
    s.add_argument("--kind", choices=KINDS, default="triangle")
    s.add_argument("--q", default="0.001,0.002,0.004,0.008,0.012,0.016,0.024",
                   help="values of --key")
    s.add_argument("--key", default="q",
                   help="setting to sweep: q, or attractiveness (with --set "
                        "coupling=direction)")
    s.add_argument("--seeds", default="1,2,3")
    s.add_argument("--workers", type=int, default=2)
    s.add_argument("--pictures", default=None, help="directory for one picture per run")
    s.add_argument("--set", action="append", default=[],
                   help="way-system setting key=value (e.g. sigma=0.3 cutoff=1.5)")
    s.add_argument("--json", default=None, help="write all rows to this file")
    r = sub.add_parser("run", help="one scenario file, with picture and metrics")
    r.add_argument("scenario")
    r.add_argument("--picture", default=None)
    r.add_argument("--q", type=float, default=None)
    r.add_argument("--seed", type=int, default=None)
    r.add_argument("--duration", type=float, default=None)
    b = sub.add_parser("bench", help="trail cost per step (bench_trail)")
    b.add_argument("--sizes", default="1000,10000")
    b.add_argument("--strides", default="1,4,8")
    a = p.parse_args(argv)
    if a.cmd == "sweep":
        way = {}
        for kv in a.set:
            k, _, v = kv.partition("=")
            way[k] = v if k == "coupling" else v.lower() in ("1", "true") \
                if k == "sideways" else \
                float(v) if k not in ("stride", "seed") else int(v)
        rows = q_sweep(a.kind, [float(x) for x in a.q.split(",")],
                       [int(x) for x in a.seeds.split(",")], a.workers, a.pictures,
                       key=a.key, **way)
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(rows, fh, indent=1, default=str)
        for row in summarise_sweep(rows):
            print(json.dumps(row))
    elif a.cmd == "run":
        kw = {} if a.q is None else {"q": a.q}
        out = run_trail_scenario(a.scenario, a.duration, a.seed, a.picture, progress=True,
                                 **kw)
        out.pop("run")
        print(json.dumps(out, indent=1, default=str))
    else:
        for row in bench_trail([int(x) for x in a.sizes.split(",")],
                               strides=[int(x) for x in a.strides.split(",")]):
            print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())


_YAML_HEAD = {
    "triangle": """# Way system between three entry points [HMS94] "Trail formation of pedestrians":
# the corners A, B, C of an equilateral triangle of side {a:g} m on open ground (no walls).
# Each entry is one Poisson flow ({rate:g} walkers/s) per destination among the other
# two; walkers appear within {sr:g} m of their corner and leave {arr:g} m before the
# destination's. Trails: footprints Q_a = -q V_a{{b}} (prod) of range sigma = {sigma:g} m,
# durability T = {T:g} s, q = {q:g} 1/s (the sweep collapses from q ~ 0.016;
# docs/trails.md). Direct way system 3a = {ld:.0f} m, minimal (Steiner star)
# sqrt(3) a = {lm:.0f} m. Run: python -m ped_sim_ros.trail_study run config/triangle.yaml
# --picture tri.png   (or: ped-sim run config/triangle.yaml --headless --picture tri.png)
# Generated by ped_sim_ros.trail_study.write_way_yaml("triangle", path).
""",
    "square": """# Way system between four entry points [HMS94] "Trail formation of pedestrians":
# the corners A, B, C, D of a square of side {a:g} m on open ground (no walls). Each
# entry is one Poisson flow ({rate:g} walkers/s) per destination among the other three;
# walkers appear within {sr:g} m of their corner and leave {arr:g} m before the
# destination's. Trails: footprint range sigma = {sigma:g} m, durability T = {T:g} s,
# q = {q:g} 1/s (the crossing of the diagonals collapses from q ~ 0.008;
# docs/trails.md). Direct way system (4 + 2 sqrt 2) a = {ld:.0f} m, minimal (Steiner
# tree) (1 + sqrt 3) a = {lm:.0f} m. Run: python -m ped_sim_ros.trail_study run
# config/square.yaml --picture sq.png
# Generated by ped_sim_ros.trail_study.write_way_yaml("square", path).
"""}


def write_way_yaml(kind: str, path: str, **kw) -> str:
    """Write ``way_system_dict(kind, **kw)`` as a commented scenario file (how
    config/triangle.yaml and config/square.yaml were made)."""
    import textwrap

    def f(v):
        return f"{v:.3f}".rstrip("0").rstrip(".")
    d = way_system_dict(kind, **kw)
    t, ws = d["trail"], d["metrics"]["way_system"]
    o = {**WAY_DEFAULTS, **kw}
    a = ws["side"]
    lines = [_YAML_HEAD[kind].format(
        a=a, rate=ws["rate"], sr=o["source_radius"], arr=o["goal_area"] + o["goal_radius"],
        sigma=t["sigma"], T=t["T"], q=t["q"], ld=reference_length(kind, a, "direct"),
        lm=reference_length(kind, a, "minimal"))]
    lines.append(f"name: {d['name']}")
    lines.append("description: >\n" + textwrap.indent(textwrap.fill(d["description"], 84),
                                                      "  "))
    lines.append(f"seed: {d['seed']}")
    lines.append(f"duration: {f(d['duration'])}   # ~6 T: the way system settles in 2-3 T")
    lines.append("model: social_force")
    lines.append(f"world:\n  bounds: [{', '.join(f(v) for v in d['world']['bounds'])}]"
                 f"   # corners {f(o['margin'])} m inside; no walls")
    lines.append(f"social_force:\n  step_time: {f(d['social_force']['step_time'])}"
                 "   # HM95: the footprint ellipse reaches v * 2 s ahead")
    lines.append("trail:\n  enabled: true\n"
                 f"  q: {t['q']:g}          # 1/s, strength of new footprints (prod)\n"
                 f"  T: {f(t['T'])}            # s, durability (diffgl)\n"
                 f"  sigma: {f(t['sigma'])}          # m, footprint range (the repulsion's "
                 "0.3 m: no way system forms)\n"
                 f"  cutoff: {f(t['cutoff'])}         # m, stamps cut at b = 5 sigma\n"
                 f"  resolution: {f(t['resolution'])}   # m, cells of sigma / 2\n"
                 f"  stride: {t['stride']}          # a stamp every 4 steps (0.27 m apart), "
                 "weight 4 dt")
    lines.append("flows:")
    for fl in d["flows"]:
        src = fl["source"]["circle"]
        g = fl["goals"][0]
        gk, gv = next(iter(g.items()))
        s_txt = ", ".join(f(v) for v in src)
        g_txt = ", ".join(f(v) for v in gv)
        lines.append(f"  - {{name: {fl['name']}, source: {{circle: [{s_txt}]}},"
                     f" goals: [{{{gk}: [{g_txt}]}}],\n"
                     f"     goal_radius: {f(fl['goal_radius'])}, on_arrival: remove, "
                     f"rate: {fl['rate']:g}, process: poisson}}")
    ent = ", ".join("[" + ", ".join(f(v) for v in p) + "]" for p in ws["entries"])
    lines.append("metrics:\n  way_system:   # read by trail_study.trail_metrics\n"
                 f"    kind: {kind}\n    side: {f(a)}\n    rate: {ws['rate']:g}\n"
                 f"    entries: [{ent}]")
    text = "\n".join(lines) + "\n"
    with open(path, "w") as fh:
        fh.write(text)
    return path
