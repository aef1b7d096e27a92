"""The fast path of a step against a plain reference, and one thread against two.

The reference is written here from the equations, with no part of the fast path:
every pair of walkers (minimum image in a periodic world), Eq3 (driving term), Eq5-Eq7
(elliptical repulsion with the exact gradient of b, b's 1/b clamped at forces.B_MIN,
zero at the foci; the ellipse along the velocity or, ``ellipse_axis: desired``, along
|v| e_b), the [HM95] perception weight, Eq4 (nearest point of each segment within the
wall cutoff unless a segment touching it there is nearer: the corner-aware rule of
borders.py, written here over all segments) and the robot term, summed as Eq8. The fast path
(neighbours.CellGrid.pack + forces._forces_range, on one thread or two) must give the
same accelerations to 1e-9 on random crowds, and one thread and two must give the same
results bit for bit, steps included (threads.py).
"""
import math

import numpy as np
import pytest

from ped_sim_ros.core import SocialForceParams, Simulation
from ped_sim_ros.core import forces
from ped_sim_ros.core.borders import TOUCH
from ped_sim_ros.core.neighbours import strip_key
from ped_sim_ros.core.space import cell_of
from ped_sim_ros.core.threads import MIN_ROWS_LIGHT


# ------------------------------------------------------------------ the reference
def _ellipse(r, s):
    """b of Eq7, its gradient in r and the condition number of b, for arrays of r (m, 2)
    and s (m, 2). Near the focal segment 2b = sqrt(A^2 - s^2) cancels: a rounding of r
    by a relative 1e-16 moves b by kappa = A^2 / (4 b^2) times as much."""
    d1 = np.hypot(r[:, 0], r[:, 1])
    rs = r - s
    d2 = np.hypot(rs[:, 0], rs[:, 1])
    A = d1 + d2
    b = 0.5 * np.sqrt(np.maximum(A * A - (s * s).sum(1), 0.0))
    foci = (d1 == 0.0) | (d2 == 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = A / (4.0 * np.maximum(b, forces.B_MIN))
        g = k[:, None] * (r / d1[:, None] + rs / d2[:, None])
    g[foci] = 0.0
    kappa = A * A / (4.0 * np.maximum(b, forces.B_MIN) ** 2)
    return b, g, kappa


def _weighted(e, f, p):
    """w f with w = 1 inside the view cone around e, c outside ([HM95])."""
    fn = np.hypot(f[:, 0], f[:, 1])
    w = np.where(-(f @ e) >= fn * p.cos_phi, 1.0, p.c)
    return w[:, None] * f


def _nearest(x, a):
    """(point, distance, t): the nearest point of segment a = [x0, y0, x1, y1] to x, with
    its parameter t in [0, 1] along the segment."""
    u = a[2:] - a[:2]
    t = float(np.clip((x - a[:2]) @ u / (u @ u), 0.0, 1.0)) if u @ u > 0 else 0.0
    c = a[:2] + t * u
    return c, float(np.hypot(*(x - c))), t


def reference_accelerations(sim, edes):
    """(accelerations (n, 2), scale (n,), cond (n,)): Eq8 term by term over all pairs,
    borders and robots; scale is the sum of the magnitudes of the terms (the size of the
    rounding a sum of them can carry), cond the sum of |f| kappa over the pairs (how far
    an ill-conditioned pair, near the focal segment of an ellipse, moves when its r is
    rounded differently, per unit of relative rounding)."""
    p, st = sim.params, sim.state
    n = st.n
    pos, vel = st.pos, st.vel
    xmin, _, xmax, _ = sim.bounds
    acc = np.zeros((n, 2))
    scale = np.zeros(n)
    cond = np.zeros(n)
    segs = sim.segments
    for i in range(n):
        e = edes[i]
        drive = (st.v0[i] * e - vel[i]) / st.tau[i]                     # Eq3
        terms = [drive[None, :]]
        # pedestrians, Eq5-Eq7, every other walker
        others = np.arange(n) != i
        r = pos[i] - pos[others]
        if sim.periodic_x:
            L = xmax - xmin
            r[:, 0] -= L * np.round(r[:, 0] / L)
        if p.ellipse_axis == "desired":                                # Eq7 as written
            s = np.hypot(vel[others, 0], vel[others, 1])[:, None] * edes[others] * p.step_time
        else:
            s = vel[others] * p.step_time
        b, g, kappa = _ellipse(r, s)
        near = b <= p.cutoff
        f = (p.V0 / p.sigma) * np.exp(-b[near] / p.sigma)[:, None] * g[near]
        terms.append(_weighted(e, f, p))
        cond[i] = (np.hypot(f[:, 0], f[:, 1]) * kappa[near]).sum()
        # robots: a pedestrian with the robot's velocity, b widened by the radius
        if len(sim.robots_pos):
            rr = pos[i] - sim.robots_pos
            b, g, _ = _ellipse(rr, sim.robots_vel * p.step_time)
            be = np.maximum(b - sim.robots_radius, 0.0)
            near = be <= p.cutoff
            f = (sim.robot_V0 / p.sigma) * np.exp(-be[near] / p.sigma)[:, None] * g[near]
            terms.append(_weighted(e, f, p))
        # borders, Eq4: the nearest point of each segment, unless it is an end of the
        # segment and another segment touching that end (within borders.TOUCH) is nearer
        # to the walker (equally near: the lower index counts)
        near_pts = [_nearest(pos[i], a) for a in segs]
        dist = np.array([d for _, d, _ in near_pts])
        for k, (q, d, t) in enumerate(near_pts):
            if not 0.0 < d <= p.wall_cutoff:
                continue
            if t <= 0.0 or t >= 1.0:
                v = segs[k, :2] if t <= 0.0 else segs[k, 2:]
                touching = [o for o in range(len(segs)) if o != k and
                            _nearest(v, segs[o])[1] <= TOUCH]
                if any(dist[o] < d or (dist[o] == d and o < k) for o in touching):
                    continue
            terms.append((p.U0 / p.R * math.exp(-d / p.R) * (pos[i] - q) / d)[None])
        allt = np.vstack(terms)
        acc[i] = allt.sum(0)
        scale[i] = np.hypot(allt[:, 0], allt[:, 1]).sum()
    return acc, scale, cond


# ------------------------------------------------------------------ random crowds
def _crowd(seed, periodic, params, n, length=30.0):
    rng = np.random.default_rng(seed)
    if periodic:
        W, L = 8.0, float(length)
        sim = Simulation((0, 0, L, W), walls=[[[0, 0], [L, 0]], [[0, W], [L, W]]],
                         periodic_x=True, params=params, seed=seed)
        xy = np.column_stack([rng.uniform(0, L, n), rng.uniform(0.2, W - 0.2, n)])
        xy[:10, 0] = rng.uniform(-0.5, 0.5, 10) % L          # on both sides of the seam
    else:
        sim = Simulation((0, 0, 20, 16), walls=[[[0, 0], [20, 0], [20, 16]],
                                                [[3, 8], [9, 8]]],
                         obstacles=[[[12, 5], [15, 5], [14, 9]]], params=params, seed=seed)
        xy = rng.uniform(0.3, 15.7, (n, 2))
        xy[:, 0] *= 20 / 16
        sim.set_robots([[6.0, 6.0], [16.0, 12.0]], [[0.8, 0.2], [0.0, 0.0]], [0.3, 0.4])
    vel = rng.normal(0.0, 0.9, (n, 2))
    vel[:5] = 0.0                       # standing walkers: the ellipse is a circle
    xy[5] = xy[6]                       # two walkers on the same spot (zero force)
    vel[7] = 3.0 * vel[7]               # faster than any cap, a long ellipse
    if periodic and length < 20.0:      # ellipses as long as the period: boxes wrap
        vel[8:40] = rng.normal(0.0, 3.0, (32, 2))
    d = sim.add_destination(direction=(1, 0))
    sim.add_walkers(xy, sim.add_route([d]), vel=vel,
                    v0=rng.uniform(0.6, 1.8, n))
    return sim, rng


CASES = [
    (1, False, SocialForceParams(), 30.0),
    (2, True, SocialForceParams(), 30.0),
    (3, False, SocialForceParams(step_time=0.4, c=0.3, phi_deg=60.0), 30.0),  # cos phi > 0
    (4, True, SocialForceParams(step_time=0.0, cutoff=1.2), 30.0),
    (5, False, SocialForceParams.preset("calibrated"), 30.0),
    (7, False, SocialForceParams.preset("hm95"), 30.0),        # the paper's ellipse axis
    (8, True, SocialForceParams(ellipse_axis="desired"), 30.0),
    # the shortest corridor allowed (twice the reach, 12.7 m), walkers up to 10 m/s:
    # ellipse boxes wider than the period, wrapping round the seam
    (6, True, SocialForceParams(), 12.8),
]


@pytest.mark.parametrize("seed,periodic,params,length", CASES)
def test_fast_path_equals_reference_kernel(seed, periodic, params, length):
    """Every term of Eq8 within 1e-9 of the plain reference: absolute where forces are
    below 1 m/s^2, relative to the sum of the magnitudes of a walker's terms above. The
    fast path's exp (forces.exp_neg) is within 3.5e-9 relative of exp for b <= b_c,
    i.e. within 3e-11 m/s^2 absolute per pair at the cutoff, where the force is
    0.009 m/s^2, and within 1e-15 relative where forces are large (b <= 0.5 m). Pairs
    on the focal segment of an ellipse (b ~ 1e-3 m) are ill-conditioned in both: there
    the bound adds 1e-15 |f| kappa, a relative rounding of r of ten ulps, amplified
    (measured worst case: 1.5e-8 m/s^2 for a pair at b = 4e-4 m with |f| = 8 m/s^2)."""
    sim, rng = _crowd(seed, periodic, params, 260 if length > 20 else 120, length)
    edes = rng.normal(size=(sim.state.n, 2))
    edes /= np.hypot(edes[:, 0], edes[:, 1])[:, None]
    want, scale, cond = reference_accelerations(sim, edes)
    for parallel in (False, True):
        sim.parallel = parallel
        sim.parallel_min = 0
        got = sim.compute_accelerations(edes)
        err = np.abs(got - want).max(axis=1)
        assert np.all(err <= 1e-9 * np.maximum(1.0, scale) + 1e-15 * cond), \
            f"parallel={parallel}: worst error {err.max():.3g} m/s^2 at walker {err.argmax()}"


def test_reference_is_not_trivially_equal_to_the_driving_term():
    """The crowds above interact: the pair and border terms are far from zero, so the
    comparison tests them (a kernel that dropped them would fail by > 1 m/s^2)."""
    sim, rng = _crowd(1, False, SocialForceParams(), 260)
    e = np.tile([1.0, 0.0], (sim.state.n, 1))
    want, _, _ = reference_accelerations(sim, e)
    drive = (sim.state.v0[:, None] * e - sim.state.vel) / sim.state.tau[:, None]
    assert np.median(np.hypot(*(want - drive).T)) > 1.0


# ------------------------------------------------------------------ threads
def _corridor(n=3000, seed=3, noise=0.2):
    W, L = 10.0, n / (1.5 * 10.0)
    sim = Simulation((0, 0, L, W), walls=[[[0, 0], [L, 0]], [[0, W], [L, W]]],
                     periodic_x=True, params=SocialForceParams(noise=noise), seed=seed)
    de, dw = sim.add_destination(direction=(1, 0)), sim.add_destination(direction=(-1, 0))
    rng = np.random.default_rng(seed)
    xy = np.column_stack([rng.uniform(0, L, n), rng.uniform(0.3, W - 0.3, n)])
    sim.add_walkers(xy[::2], sim.add_route([de]))
    sim.add_walkers(xy[1::2], sim.add_route([dw]))
    return sim


def test_one_thread_and_two_agree_bit_for_bit():
    """The lists, the accelerations and 30 steps (with noise, sorted by cell every 10
    steps) on two threads equal those on one exactly: each row is computed by the same
    code in the same order whatever the split (threads.py). The crowd is large enough
    for the light loops (desired directions, arrivals, the sort's gathers) to be split
    too."""
    runs = []
    for parallel in (False, True):
        sim = _corridor(n=2 * MIN_ROWS_LIGHT + 1000)
        sim.sort_every = 10
        sim.parallel = parallel
        sim.parallel_min = 0
        sim.sort_min = 0
        if parallel and sim.threads() < 2:
            pytest.skip("numba has one thread here: nothing to compare")
        g = sim._neighbour_grid()
        st, p = sim.state, sim.params
        start, idx, src, maxc, *_ = g.pack(st.raw("pos"), st.raw("vel"), st.n, p.step_time,
                                           p.cutoff, threads=sim.threads())
        lists = (start.copy(), idx[:start[-1]].copy(), src[:st.n].copy(), maxc)
        acc = sim.compute_accelerations()
        sim.step(30)
        runs.append((lists, acc, st.pos.copy(), st.vel.copy(), st.id.copy()))
    (l1, a1, p1, v1, i1), (l2, a2, p2, v2, i2) = runs
    for x, y in zip(l1[:3], l2[:3]):
        assert np.array_equal(x, y)
    assert l1[3] == l2[3]
    assert np.array_equal(a1, a2)
    assert np.array_equal(i1, i2) and np.array_equal(p1, p2) and np.array_equal(v1, v2)


def test_sorting_by_cell_keeps_each_walker_and_only_rounds_differently():
    """The state sorted by cell holds the same walkers with the same data; stepping a
    sorted and an unsorted copy gives the same trajectories up to rounding (the pair
    sums add the same terms in another order: ~1e-15 m/s^2 per step)."""
    a, b = _corridor(noise=0.0), _corridor(noise=0.0)
    before = {int(i): (p.copy(), v.copy()) for i, p, v in zip(a.state.id, a.state.pos,
                                                                a.state.vel)}
    a.sort_by_cell()
    st = a.state
    g = a._neighbour_grid()
    keys = [strip_key(*cell_of(x, y, g.x0, g.y0, g.cell, g.nx, g.ny), g.nx, g.ny)
            for x, y in st.pos]
    assert np.all(np.diff(keys) >= 0)                      # in cell order now
    assert not np.all(np.diff(st.id) > 0)                  # and not in id order
    for i, p, v in zip(st.id, st.pos, st.vel):
        assert np.array_equal(before[int(i)][0], p) and np.array_equal(before[int(i)][1], v)
    rows = st.rows_of(st.id[::7])
    assert np.array_equal(rows, np.arange(0, st.n, 7))
    a.sort_every = 1            # sorted before every step
    a.sort_min = b.sort_min = 0
    b.sort_every = 0            # never sorted
    a.step(5)
    b.step(5)
    pa = a.state.pos[np.argsort(a.state.id)]
    pb = b.state.pos[np.argsort(b.state.id)]
    assert np.max(np.abs(pa - pb)) < 1e-10
