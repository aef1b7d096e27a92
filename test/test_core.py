"""Physics core: force laws against their potentials, integrator, walls, state, seeds."""
import math
import operator
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st

from ped_sim_ros.core import SocialForceParams, Simulation
from ped_sim_ros.core import forces
from ped_sim_ros.core.neighbours import CellGrid
from ped_sim_ros.core.params import HM95, PRESETS
from ped_sim_ros.core.state import CrowdState
from ped_sim_ros.studies.executor import pool_map


class Rect:
    """Minimal area (the scenario package has the full one)."""

    kind = "rect"

    def __init__(self, x0, y0, x1, y1):
        self.data = (x0, y0, x1, y1)

    def sample(self, rng, k):
        x0, y0, x1, y1 = self.data
        return np.column_stack([rng.uniform(x0, x1, k), rng.uniform(y0, y1, k)])


# ------------------------------------------------------------------ force laws
def test_ellipse_b_limits():
    # s = 0: the ellipse is a circle, b = |r| (Eq7)
    assert forces.ellipse_b(3.0, 4.0, 0.0, 0.0) == pytest.approx(5.0)
    # b = 0 everywhere on the focal segment between r_beta and r_beta + s
    for u in (0.1, 0.5, 0.9):
        assert forces.ellipse_b(u * 2.0, 0.0, 2.0, 0.0) == pytest.approx(0.0, abs=1e-7)
    # perpendicular to the middle of the segment: b is the distance itself
    assert forces.ellipse_b(1.0, 0.7, 2.0, 0.0) == pytest.approx(0.7)


@settings(max_examples=200, deadline=None)
@given(st.floats(-4, 4), st.floats(-4, 4), st.floats(-3, 3), st.floats(-3, 3))
def test_pair_force_is_minus_gradient_of_potential(rx, ry, sx, sy):
    """f = -grad V0 exp(-b/sigma) (Eq5): compare with central finite differences."""
    V0, sigma = 2.1, 0.3
    b = forces.ellipse_b(rx, ry, sx, sy)
    # stay off the focal segment (b ~ 0, gradient singular) and the foci
    assume(b >= 0.05 and math.hypot(rx, ry) >= 0.05 and math.hypot(rx - sx, ry - sy) >= 0.05)
    h = 1e-6
    V = lambda x, y: forces.repulsion_potential(x, y, sx, sy, V0, sigma)
    fdx = -(V(rx + h, ry) - V(rx - h, ry)) / (2 * h)
    fdy = -(V(rx, ry + h) - V(rx, ry - h)) / (2 * h)
    _, fx, fy = forces.pair_force(rx, ry, sx, sy, V0, sigma)
    scale = max(1e-3, math.hypot(fdx, fdy))
    # central differences with h = 1e-6 are accurate to ~1e-8 relative here; 1e-5 leaves
    # room for rounding while catching any wrong term (a wrong factor shows as O(1))
    assert abs(fx - fdx) / scale < 1e-5 and abs(fy - fdy) / scale < 1e-5


@settings(max_examples=100, deadline=None)
@given(st.floats(-2, 2), st.floats(-2, 2))
def test_border_force_is_minus_gradient(dx, dy):
    U0, R = 10.0, 0.2
    assume(math.hypot(dx, dy) >= 0.01)   # off the border itself, where U has a kink
    h = 1e-6
    U = lambda x, y: U0 * math.exp(-math.hypot(x, y) / R)
    fdx = -(U(dx + h, dy) - U(dx - h, dy)) / (2 * h)
    fdy = -(U(dx, dy + h) - U(dx, dy - h)) / (2 * h)
    fx, fy = forces.border_force(dx, dy, U0, R)
    scale = max(1e-6, math.hypot(fdx, fdy))
    assert abs(fx - fdx) / scale < 1e-5 and abs(fy - fdy) / scale < 1e-5


def test_polynomial_exponential_of_the_pair_loop():
    """exp_neg (used so the pair loop vectorises) against math.exp over the whole range
    the kernel uses, b/sigma in [0, b_c/sigma = 6.7], with margin to 10."""
    rel = lambda x: abs(forces.exp_neg(x) / math.exp(-x) - 1.0)
    assert max(rel(x) for x in np.linspace(0.0, 2.0 / 0.3, 20001)) < 1e-8
    assert max(rel(x) for x in np.linspace(0.0, 10.0, 20001)) < 2e-7


def test_view_weight():
    # e = +x. A source straight ahead (force pointing back, -x) has weight 1 ...
    assert forces.view_weight(1.0, 0.0, -1.0, 0.0, math.cos(math.radians(100)), 0.5) == 1.0
    # ... one at 99 deg is still inside the 200 deg view, one at 101 deg is not (HM95)
    for ang, w in ((99, 1.0), (101, 0.5)):
        src = (math.cos(math.radians(ang)), math.sin(math.radians(ang)))
        f = (-src[0], -src[1])
        assert forces.view_weight(1.0, 0.0, f[0], f[1], math.cos(math.radians(100)), 0.5) == w


# ------------------------------------------------------------------ dynamics
def _open_sim(**kw):
    """An open world; no fluctuations unless asked (these tests check the deterministic
    integrator)."""
    kw.setdefault("noise", 0.0)
    return Simulation((-50, -50, 50, 50), params=SocialForceParams(**kw), seed=3)


def test_single_walker_relaxes_to_v0_with_time_constant_tau():
    """Eq3 alone: v(t) = v0 (1 - exp(-t/tau)). Semi-implicit Euler with dt = 0.01 s is
    exact to O(dt/tau) = 2 %: we allow 2.5 % of v0."""
    sim = _open_sim(dt=0.01)
    d = sim.add_destination(direction=(1, 0))
    r = sim.add_route([d])
    sim.add_walkers([[0, 0]], r, v0=1.3)
    tau = sim.params.tau
    worst = 0.0
    t_e = None
    for k in range(1, 301):
        sim.step()
        t = k * 0.01
        v = sim.state.vel[0, 0]
        worst = max(worst, abs(v - 1.3 * (1 - math.exp(-t / tau))))
        if t_e is None and v >= 1.3 * (1 - math.exp(-1)):
            t_e = t
    assert worst < 0.025 * 1.3
    # the measured time constant (time to reach 1 - 1/e of v0) is tau within 2 steps
    assert abs(t_e - tau) <= 0.02


def test_speed_never_exceeds_cap():
    """Head-on crowd pushes hard; |v| <= 1.3 v0 at every step (HM95 speed cap)."""
    sim = Simulation((0, 0, 20, 4), walls=[[[0, 0], [20, 0]], [[0, 4], [20, 4]]],
                     periodic_x=True, params=SocialForceParams(step_time=0.4), seed=5)
    de, dw = sim.add_destination(direction=(1, 0)), sim.add_destination(direction=(-1, 0))
    re, rw = sim.add_route([de]), sim.add_route([dw])
    xy = sim.sample_positions(Rect(0, 0.3, 20, 3.7), 160)
    sim.add_walkers(xy[:80], re, 0)
    sim.add_walkers(xy[80:], rw, 1)
    for _ in range(200):
        sim.step()
        sp = np.hypot(*sim.state.vel.T)
        assert np.all(sp <= 1.3 * sim.state.v0 * (1 + 1e-12))


def test_integration_step_default_is_stable():
    """Why dt = 0.05 s: two walkers squeezed at the minimum distance between walls
    (stiffest forces of the model: U0/R^2 = 250 /s^2 for the walls). With dt = 0.05 s
    the energy-like quantity stays bounded and no NaN appears; dt = 0.5 s (the HM95
    step time scale) blows the walker through (the crossing guard stops it) — we check
    that the default gives the same end state as dt = 0.01 s within 0.2 m after 8 s of
    interaction (measured: 0.132 m, both walkers that far behind along the corridor,
    0.001 m across it)."""
    ends = []
    for dt in (0.01, 0.05):
        sim = Simulation((0, 0, 30, 2), walls=[[[0, 0], [30, 0]], [[0, 2], [30, 2]]],
                         params=SocialForceParams(dt=dt, step_time=0.4, noise=0.0), seed=1)
        de, dw = sim.add_destination(direction=(1, 0)), sim.add_destination(direction=(-1, 0))
        sim.add_walkers([[5, 1.0]], sim.add_route([de]), v0=1.3)
        sim.add_walkers([[15, 1.05]], sim.add_route([dw]), v0=1.3)
        for _ in range(int(8 / dt)):
            sim.step()
        assert np.all(np.isfinite(sim.state.pos))
        ends.append(sim.state.pos[np.argsort(sim.state.id)].copy())
    assert np.max(np.abs(ends[0] - ends[1])) < 0.2  # measured 0.132 m
    # and the two walkers passed each other
    assert ends[1][0, 0] > ends[1][1, 0]


def test_same_seed_same_trajectory_and_other_seed_differs():
    def run(seed):
        sim = Simulation((0, 0, 30, 6), walls=[[[0, 0], [30, 0]], [[0, 6], [30, 6]]],
                         periodic_x=True, params=SocialForceParams(noise=0.3), seed=seed)
        de = sim.add_destination(direction=(1, 0))
        sim.add_walkers(sim.sample_positions(Rect(0, 0.5, 30, 5.5), 40), sim.add_route([de]))
        sim.step(100)
        return sim.state.pos.copy()
    a, b, c = run(7), run(7), run(8)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_serial_and_parallel_kernels_agree():
    sim = Simulation((0, 0, 30, 10), walls=[[[0, 0], [30, 0]], [[0, 10], [30, 10]]],
                     periodic_x=True, seed=2)
    de, dw = sim.add_destination(direction=(1, 0)), sim.add_destination(direction=(-1, 0))
    xy = sim.sample_positions(Rect(0, 0.3, 30, 9.7), 400)
    sim.add_walkers(xy[:200], sim.add_route([de]), vel=np.tile([1.0, 0.1], (200, 1)))
    sim.add_walkers(xy[200:], sim.add_route([dw]), vel=np.tile([-1.0, 0.0], (200, 1)))
    sim.parallel = True
    sim.parallel_min = 0  # force the threaded kernel for this small crowd
    a = sim.compute_accelerations()
    sim.parallel = False
    b = sim.compute_accelerations()
    assert np.allclose(a, b, rtol=0, atol=1e-12)


def test_cell_list_matches_all_pairs_within_documented_cutoff_error():
    """The cell list finds every pair with b <= cutoff: compare with a brute-force sum
    over all pairs; each neglected pair's force is at most (V0/sigma) e^{-b_c/sigma} A/b_c,
    A the semi-major axis of its ellipse at b_c (forces.cutoff_force_error)."""
    p = SocialForceParams.preset("hm95", step_time=0.4, ellipse_axis="velocity")
    sim = Simulation((0, 0, 20, 20), params=p, seed=4)
    d = sim.add_destination(direction=(1, 0))
    rng = np.random.default_rng(0)
    n = 300
    sim.add_walkers(rng.uniform(0, 20, (n, 2)), sim.add_route([d]),
                    vel=rng.normal(0, 0.8, (n, 2)))
    e = sim.desired_directions()
    got = sim.compute_accelerations(e)
    pos, vel = sim.state.pos, sim.state.vel
    want = np.zeros((n, 2))
    excess = []                  # neglected force / its bound, per neglected pair
    minor = []                   # neglected force / the minor-axis value
    for i in range(n):
        a = (sim.state.v0[i] * e[i] - vel[i]) / p.tau
        for j in range(n):
            if i == j:
                continue
            r = pos[i] - pos[j]
            s = vel[j] * p.step_time
            b, fx, fy = forces.pair_force(r[0], r[1], s[0], s[1], p.V0, p.sigma)
            w = forces.view_weight(e[i, 0], e[i, 1], fx, fy, p.cos_phi, p.c)
            if b <= p.cutoff:
                a = a + w * np.array([fx, fy])
            else:
                f = w * math.hypot(fx, fy)
                excess.append(f / forces.cutoff_force_error(p.cutoff, p.V0, p.sigma,
                                                            math.hypot(*s)))
                minor.append(f / forces.cutoff_force_error(p.cutoff, p.V0, p.sigma))
        want[i] = a
    # every pair inside the cutoff is found: the cell-list sum equals the brute force
    # restricted to b <= b_c (up to summation order)
    assert np.allclose(got, want, atol=1e-9)
    # no neglected pair exceeds its bound (rounding: 1e-9), and some come close to it (0.99
    # measured in 87,147 neglected pairs): the pairs just outside b_c in front of or behind
    # a partner, where the bound is attained; there the minor-axis value alone is exceeded
    assert len(excess) > 1000
    assert max(excess) <= 1.0 + 1e-9
    assert max(excess) > 0.9
    assert max(minor) > 1.0
    # HM95 at b_c = 2 m on the minor axis: the 0.0089 m/s^2 the docs quote
    assert forces.cutoff_force_error(p.cutoff, p.V0, p.sigma) == pytest.approx(
        0.0089, abs=5e-5)


def test_periodic_corridor_wraps_and_interacts_across_the_seam():
    sim = Simulation((0, 0, 20, 4), periodic_x=True,
                     params=SocialForceParams.preset("hm95", step_time=0.0), seed=0)
    d = sim.add_destination(direction=(1, 0))
    r = sim.add_route([d])
    sim.add_walkers([[19.8, 2.0], [0.2, 2.0]], r, v0=1.0)
    acc = sim.compute_accelerations() - 1.0 / sim.params.tau * np.array([1.0, 0.0])
    # minimum image: they are 0.4 m apart across the seam, the one at 19.8 is pushed -x
    # by (V0/sigma) e^{-0.4/sigma} = 1.85 m/s^2 (seen ahead, weight 1); the other +x,
    # seen behind (weight c = 0.5)
    assert acc[0, 0] == pytest.approx(-7.0 * math.exp(-0.4 / 0.3), rel=1e-9)
    assert acc[1, 0] == pytest.approx(0.5 * 7.0 * math.exp(-0.4 / 0.3), rel=1e-9)
    sim.step(100)
    assert np.all((sim.state.pos[:, 0] >= 0) & (sim.state.pos[:, 0] < 20))


# ------------------------------------------------------------------ walls and routes
def test_wall_force_matches_eq4():
    """U0/R exp(-d/R) = 50 exp(-5 d) m/s^2 with HM95 values, pointing away from the wall."""
    sim = Simulation((0, -5, 10, 5), walls=[[[0, 0], [10, 0]]],
                     params=SocialForceParams.preset("hm95", step_time=0.0), seed=0)
    d = sim.add_destination(direction=(1, 0))
    sim.add_walkers([[5, 0.5]], sim.add_route([d]), v0=1.0, vel=[[1.0, 0.0]])
    acc = sim.compute_accelerations()
    assert acc[0, 1] == pytest.approx(50 * math.exp(-5 * 0.5), rel=1e-9)
    assert acc[0, 0] == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.floats(0.5, 6.0), st.floats(0.0, 1.0))
def test_no_wall_crossing_no_nan_in_dense_crowds(seed, density, noise):
    """Random crowds up to 6 walkers/m^2 pushed against a wall with a narrow gap: nobody
    ends on the other side except through the gap, nothing becomes NaN."""
    W = 6.0
    walls = [[[0, 0], [12, 0]], [[0, W], [12, W]], [[0, 0], [0, W]], [[12, 0], [12, W]],
             [[6, 0], [6, 2.7]], [[6, 3.3], [6, W]]]
    sim = Simulation((0, 0, 12, W), walls=walls,
                     params=SocialForceParams(noise=noise, step_time=0.4), seed=seed)
    d = sim.add_destination(direction=(1, 0))
    n = int(density * 6 * W * 0.9)
    rng = np.random.default_rng(seed)
    xy = np.column_stack([rng.uniform(0.1, 5.9, n), rng.uniform(0.1, W - 0.1, n)])
    sim.add_walkers(xy, sim.add_route([d]))
    ids = sim.state.id.copy()
    prev = sim.state.pos.copy()
    for _ in range(60):
        sim.step()
        pos = sim.state.pos
        assert np.all(np.isfinite(pos)) and np.all(np.isfinite(sim.state.vel))
        # each step that went from left of x=6 to right of it passed through the gap
        crossed = (prev[:, 0] < 6) & (pos[:, 0] >= 6)
        if crossed.any():
            t = (6 - prev[crossed, 0]) / (pos[crossed, 0] - prev[crossed, 0])
            y = prev[crossed, 1] + t * (pos[crossed, 1] - prev[crossed, 1])
            assert np.all((y > 2.7) & (y < 3.3))
        assert np.all((pos[:, 0] > 0) & (pos[:, 0] < 12) & (pos[:, 1] > 0) & (pos[:, 1] < W))
        prev = pos.copy()
    assert np.array_equal(np.sort(sim.state.id), np.sort(ids))


def test_route_goes_around_a_wall():
    """A wall between walker and goal: the desired direction follows the shortest way
    around its end, not straight into it; the walker arrives."""
    walls = [[[10, -10], [10, 6]]]  # open above y = 6
    sim = Simulation((0, -12, 20, 12), walls=walls, seed=0)

    class Circle:
        kind = "circle"
        data = (18.0, 0.0, 0.5)
    d = sim.add_destination(area=Circle(), radius=0.3)
    r = sim.add_route([d], on_arrival="remove")
    ids = sim.add_walkers([[2, 0]], r, v0=1.3)
    e = sim.desired_directions()
    assert e[0, 1] > 0.5  # heads up towards the wall's end at (10, 6), not along +x
    for _ in range(int(60 / sim.params.dt)):
        sim.step()
        if sim.state.n == 0:
            break
    assert sim.state.n == 0, "walker did not arrive"
    assert np.array_equal(sim.drain_removed(), ids)
    assert sim.blocked_steps < 50


def test_walker_on_the_axis_of_a_symmetric_block_gets_around_it():
    """On the symmetry axis in front of a block both ways round are equally short; the
    route must still pick one (no noise here to break the tie)."""
    block = [[9, -1], [11, -1], [11, 1], [9, 1]]
    sim = Simulation((0, -8, 20, 8), obstacles=[block], seed=0)

    class Circle:
        kind = "circle"
        data = (18.0, 0.0, 0.5)
    d = sim.add_destination(area=Circle(), radius=0.3)
    sim.add_walkers([[2, 0]], sim.add_route([d]), v0=1.3)
    for _ in range(int(40 / sim.params.dt)):
        sim.step()
        if sim.state.n == 0:
            break
    assert sim.state.n == 0, f"stuck at {sim.state.pos}"


def test_walls_set_after_the_destination_reroute_its_walkers():
    """set_walls (ROS SetMap) gives existing destinations route fields; the walkers'
    desired directions must use them at once, not the straight line into the new wall."""
    sim = Simulation((0, -12, 20, 12), seed=0)

    class Circle:
        kind = "circle"
        data = (18.0, 0.0, 0.5)
    d = sim.add_destination(area=Circle(), radius=0.3)
    sim.add_walkers([[2, 0]], sim.add_route([d]), v0=1.3)
    assert sim.desired_directions()[0, 0] > 0.99       # open ground: straight
    sim.set_walls(walls=[[[10, -10], [10, 6]]])
    assert sim.desired_directions()[0, 1] > 0.5        # around the wall's end at y = 6


def test_too_short_periodic_world_is_refused_at_construction():
    with pytest.raises(ValueError, match="periodic corridor"):
        Simulation((0, 0, 4, 4), periodic_x=True)


# ------------------------------------------------------------------ state
def test_state_swap_remove_keeps_ids():
    s = CrowdState(capacity=2)
    ids = s.add(np.arange(20).reshape(10, 2), None, 1.0, 0.5, 0, 0, 0, 0, 0.0)
    assert list(ids) == list(range(10))
    s.remove_rows([0, 3, 9])
    assert s.n == 7
    assert sorted(s.id) == [1, 2, 4, 5, 6, 7, 8]
    for i, wid in enumerate(s.id):
        assert s.pos[i, 0] == 2 * wid  # each id kept its own row data
    assert list(s.rows_of([4, 3, 8])) == [list(s.id).index(4), -1, list(s.id).index(8)]
    more = s.add([[0, 0]], None, 1.0, 0.5, 0, 0, 0, 0, 0.0)
    assert more[0] == 10  # ids never reused


def test_desired_speed_distribution():
    """N(1.34, 0.26^2) truncated to [0.5, 2.2] (HM95; truncation 3 sd): mean and sd of
    1e5 draws within 0.01 of the truncated normal's (which differ from the untruncated
    by < 0.002)."""
    sim = _open_sim()
    v = sim.sample_speeds(100_000)
    assert v.min() >= 0.5 and v.max() <= 2.2
    assert abs(v.mean() - 1.34) < 0.01
    assert abs(v.std() - 0.26) < 0.01


def test_params_reject_bad_values_with_reason():
    with pytest.raises(ValueError, match="tau: expected"):
        SocialForceParams(tau=-1)
    with pytest.raises(ValueError, match="sigma: expected a finite"):
        SocialForceParams(sigma=float("nan"))
    with pytest.raises(ValueError, match="unknown parameter"):
        SocialForceParams().replace(taux=1)


def test_presets_differ_from_hm95_as_documented():
    """params.PRESETS is the one source of the named sets; each names every field in
    which a set could differ from the defaults (HM95's keys)."""
    hm95 = SocialForceParams.preset("hm95")
    assert (hm95.step_time, hm95.V0, hm95.ellipse_axis, hm95.noise) == (2.0, 2.1,
                                                                        "desired", 0.0)
    assert SocialForceParams.preset("hm95_step04") == hm95.replace(
        step_time=0.4, ellipse_axis="velocity")
    assert SocialForceParams.preset("calibrated", tau=0.6) == hm95.replace(
        step_time=0.8, V0=2.5, c=0.3, R=0.1, tau=0.6, ellipse_axis="velocity")
    # the defaults are the search's set: [HM95] but four values, with fluctuations
    assert SocialForceParams() == hm95.replace(step_time=0.8, V0=2.5, c=0.3, R=0.1,
                                               ellipse_axis="velocity", noise=0.1)
    assert all(set(HM95) <= set(s) for s in PRESETS.values())


def test_grid_refuses_too_short_periodic_corridor():
    with pytest.raises(ValueError, match="periodic corridor"):
        CellGrid.covering((0, 0, 3, 3), 2.0, periodic_x=True)


def test_worker_pool_leaves_the_parent_able_to_run_threads():
    """Sweeps run cases in spawned workers with one numba thread each; the parent's
    environment must come back unchanged, or numba refuses its parallel kernels later
    ("Cannot set NUMBA_NUM_THREADS ... once the threads have been launched")."""
    before = os.environ.get("NUMBA_NUM_THREADS")
    sim = Simulation((0, 0, 30, 10), seed=1)
    d = sim.add_destination(direction=(1, 0))
    sim.add_walkers(np.random.default_rng(0).uniform(1, 9, (50, 2)), sim.add_route([d]))
    sim.parallel_min = 0
    a = sim.compute_accelerations()          # threads launched before the pool
    assert pool_map(operator.neg, [1, 2, 3], workers=2) == [-1, -2, -3]
    assert os.environ.get("NUMBA_NUM_THREADS") == before
    assert np.array_equal(sim.compute_accelerations(), a)  # threads still usable
