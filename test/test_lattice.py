"""Simplified active walker model of non-directed trails ([HMS94] Fig. 5, frank2, diffgl).

Phenomenon thresholds come from measured sweeps (docs/nondirected.md, "Measured"):
bundled scenario (q = 1, T = 1000, gamma = 1, V_max = 10, 100 walkers, 100 x 100, 5000
steps, centre start), 16 seeds unless stated.
"""
import json
import math

import numpy as np
import pytest
import yaml

from ped_sim_ros.core.lattice import (SQRT3_2, LatticeModel, _walk, mark, nearest_site,
                                      neighbour_table, occupancy_from_field, site_xy)
from ped_sim_ros.core.lattice_params import (LatticeParams, kappa, lattice_diffusion,
                                             lattice_mobility, view_turns)
from ped_sim_ros.core.lattice_stats import trail_statistics
from ped_sim_ros.core.lattice_theory import d_crit_lattice, d_crit_theory, linear_growth_factor
from ped_sim_ros.cli.main import build_parser
from ped_sim_ros.cli.sweep_d import main as cmd_sweep
from ped_sim_ros.studies.nondirected import (
    lattice_params_from_scenario, run_lattice_scenario, sweep_D)

SEEDS = 3


@pytest.fixture(scope="module")
def fig5():
    """The bundled scenario's parameters (config/nondirected.yaml)."""
    return lattice_params_from_scenario(None)


@pytest.fixture(scope="module")
def control_share(fig5):
    """Top-5 % share of the no-feedback control, mean over SEEDS (measured 0.068 +- 0.001)."""
    return float(np.mean([trail_statistics(LatticeModel(fig5.replace(feedback=False,
                                                                     seed=s)).run())
                          ["top5_share"] for s in range(SEEDS)]))


# --------------------------------------------------------------------------- T1: field

def test_decay_without_walkers_is_exponential():
    V = np.linspace(-5.0, 0.0, 50)
    V0 = V.copy()
    vis = np.zeros(50, dtype=np.int64)
    T = 37.0
    for _ in range(200):
        mark(V, vis, np.zeros(0, dtype=np.int64), 1.0, math.exp(-1.0 / T), 0.0)
    np.testing.assert_allclose(V, V0 * math.exp(-200 / T), rtol=1e-12)
    assert vis.sum() == 0


def test_pinned_walker_closed_form():
    """Decay then deposit: V_n = -q (1 - e^{-n/T}) / (1 - e^{-1/T}) -> -q/(1-e^{-1/T})."""
    q, T = 0.7, 50.0
    d = math.exp(-1.0 / T)
    V = np.zeros(4)
    vis = np.zeros(4, dtype=np.int64)
    site = np.array([2], dtype=np.int64)
    for n in range(1, 2001):
        mark(V, vis, site, q, d, 0.0)
        if n in (1, 10, 2000):
            assert V[2] == pytest.approx(-q * (1 - d ** n) / (1 - d), rel=1e-12)
    assert V[2] == pytest.approx(-q / (1 - d), rel=1e-12)
    assert abs(V[2] / (-q * T) - 1) < 1 / T      # ~ -q T for T >> 1
    assert vis[2] == 2000 and V[[0, 1, 3]].tolist() == [0.0, 0.0, 0.0]


def test_saturation_bounds_the_marking():
    """-q (1 + V/V_max): a pinned site converges to the fixed point, never below -V_max."""
    q, T, vmax = 1.0, 1000.0, 10.0
    d = math.exp(-1.0 / T)
    V = np.zeros(1)
    vis = np.zeros(1, dtype=np.int64)
    three = np.zeros(3, dtype=np.int64)      # three walkers on one site, every step
    for _ in range(5000):
        mark(V, vis, three, q, d, vmax)
        assert V[0] >= -vmax
    # fixed point of one step: V = x (1 - q/vmax)^3 - q [1 + (1 - q/vmax) + (1 - q/vmax)^2]
    r = 1 - q / vmax
    fp = -q * (1 + r + r * r) / (1 - d * r ** 3)
    assert V[0] == pytest.approx(fp, rel=1e-9)


def test_deposits_sum_to_q_per_walker_and_step(fig5):
    # without saturation the total follows sum V_{n+1} = e^{-1/T} sum V_n - q N exactly
    m = LatticeModel(fig5.replace(start="uniform", n_walkers=37, saturation=0, seed=3))
    d = math.exp(-1.0 / fig5.T)
    total = 0.0
    for _ in range(50):
        m.step(1)
        total = d * total - 37 * fig5.q
    assert m.field.sum() == pytest.approx(total, rel=1e-12)
    assert m.visits.sum() == 37 * 50


# --------------------------------------------------------------------------- reproducible

def test_same_seed_same_field_any_step_split(fig5):
    p = fig5.replace(steps=1200)
    a = LatticeModel(p).run()
    b = LatticeModel(p).step(1).step(499).step(700)
    c = LatticeModel(p.replace(seed=p.seed + 1)).run()
    assert np.array_equal(a.field, b.field) and np.array_equal(a.visits, b.visits)
    assert np.array_equal(a.site, b.site) and np.array_equal(a.heading, b.heading)
    assert not np.array_equal(a.field, c.field)


def test_q_zero_equals_no_feedback_control(fig5):
    """q = 0 (nothing to follow) walks exactly as the control (markings ignored)."""
    p = fig5.replace(steps=800, seed=5)
    q0 = LatticeModel(p.replace(q=0.0, saturation=0.0)).run()
    ctl = LatticeModel(p.replace(feedback=False)).run()
    assert np.array_equal(q0.visits, ctl.visits)
    assert np.array_equal(q0.site, ctl.site)
    assert np.all(q0.field == 0.0)
    # same at D = 0 (greedy choice; all-equal field -> uniform tie break)
    g0 = LatticeModel(p.replace(q=0.0, saturation=0.0, D=0.0)).run()
    assert np.array_equal(g0.visits, ctl.visits)
    # and the feedback does change the walk
    fb = LatticeModel(p).run()
    assert not np.array_equal(fb.visits, ctl.visits)


# --------------------------------------------------------------------------- choice rule

def test_view_is_respected_no_backward_steps():
    """Every step goes to a neighbour in the view: turn in {-1, 0, +1} (view 3)."""
    p = LatticeParams(size=(30, 30), n_walkers=200, start="uniform", D=0.3, seed=2)
    for view, allowed in ((3, {-1, 0, 1}), (5, {-2, -1, 0, 1, 2})):
        m = LatticeModel(p.replace(view=view))
        turns_seen = set()
        for _ in range(300):
            s0, h0 = m.site.copy(), m.heading.copy()
            m.step(1)
            turn = (m.heading - h0 + 3) % 6 - 3
            turns_seen |= set(turn.tolist())
            assert np.all(m.nbr[s0, m.heading] == m.site)     # moved along the new heading
        assert turns_seen == allowed, (view, turns_seen)


def test_reflecting_boundary_keeps_walkers_inside():
    """No step wraps around: every step has length a, positions stay in the rectangle."""
    p = LatticeParams(size=(12, 9), n_walkers=300, start="uniform", boundary="reflecting",
                      D=0.5, seed=4, spacing=0.5)
    m = LatticeModel(p)
    w, h = m.extent
    xy0 = m.positions_xy()
    for _ in range(400):
        m.step(1)
        xy = m.positions_xy()
        step = np.linalg.norm(xy - xy0, axis=1)
        np.testing.assert_allclose(step, 0.5, rtol=1e-12)
        assert np.all((xy[:, 0] > 0) & (xy[:, 0] < w) & (xy[:, 1] > 0) & (xy[:, 1] < h))
        xy0 = xy
    assert np.all(m.visits.sum(axis=0) > 0) and np.all(m.visits.sum(axis=1) > 0)


def test_lattice_drift_and_diffusion_match_the_derivation():
    """D_L = (1+c)/(4(1-c)), mu = (1+c)/(2 theta): the basis of theta = kappa gamma D.

    40000 walkers, 100 steps after 20 steps of heading burn-in, weak linear potential
    V = g x (g theta^-1 = 0.05, linear response). Statistical error measured: mu +- 1.3 %,
    D_L +- 0.7 % (1 sd); the finite-time MSD is 1.5 % below the asymptotic D_L for view 3
    (heading correlations decay as (2/3)^t). Tolerances 5 % (mu) and 4 % (D_L).
    """
    W = H = 600
    nbr = neighbour_table(W, H, "periodic")
    x = site_xy(np.arange(W * H), W)[:, 0]
    rng = np.random.default_rng(11)
    N, steps, theta, g = 40000, 100, 1.0, 0.05
    for view in (3, 6):
        turns = view_turns(view)
        res = {}
        for grad in (0.0, g):
            V = grad * x
            vis = np.zeros(W * H, dtype=np.int64)
            site = np.full(N, (H // 2) * W + W // 2, dtype=np.int64)
            head = rng.integers(0, 6, N).astype(np.int64)
            _walk(V, vis, site, head, nbr, turns, rng.random((20, N)), theta, True, 0.0,
                  1.0, 0.0)
            x0 = site_xy(site, W)
            _walk(V, vis, site, head, nbr, turns, rng.random((steps, N)), theta, True, 0.0,
                  1.0, 0.0)
            res[grad] = site_xy(site, W) - x0
        D_L = np.mean((res[0.0] ** 2).sum(axis=1)) / (4 * steps)
        mu = -np.mean(res[g][:, 0]) / steps / g
        assert D_L == pytest.approx(lattice_diffusion(view), rel=0.04), view
        assert mu == pytest.approx(lattice_mobility(view, theta), rel=0.05), view
        # the ratio the rule is built on: mu/D_L = kappa/theta, = 1/(gamma D) for
        # theta = kappa gamma D (frank2's drift/diffusion ratio)
        assert mu / D_L == pytest.approx(kappa(view) / theta, rel=0.07)


def test_kappa_values():
    assert kappa(6) == pytest.approx(2.0)        # isotropic: exp(-V/(2 gamma D))
    assert kappa(5) == pytest.approx(1.6)
    assert kappa(3) == pytest.approx(2.0 / 3.0)  # three forward neighbours
    assert LatticeParams(D=3.0, gamma=2.0).theta == pytest.approx(4.0)


def test_lattice_linearisation_threshold_is_the_estimate():
    """The lattice mean-field map (persistence and lattice scale included) turns unstable
    exactly at D_crit = n q T / (gamma (1 + s)^2): growth factor > 1 at 0.97 D_crit, < 1
    at 1.03 D_crit for all views, with and without saturation."""
    for sat in (0.0, 10.0, 40.0):
        for view in (3, 5, 6):
            p = LatticeParams(view=view, saturation=sat, T=500.0, gamma=0.5)
            dc = d_crit_theory(p)
            assert linear_growth_factor(p.replace(D=0.97 * dc), nk=36) > 1.0, (sat, view)
            assert linear_growth_factor(p.replace(D=1.03 * dc), nk=36) < 1.0, (sat, view)
    p = LatticeParams(saturation=0.0)
    assert d_crit_lattice(p) == pytest.approx(d_crit_theory(p), rel=0.005)


# --------------------------------------------------------------------------- T2: Fig. 5

def test_small_D_concentrates_markings(fig5, control_share):
    """D = 0.2 D_crit: top-5 % share measured 1.000 (16 seeds, min 0.99996), control
    0.068 +- 0.001. Threshold 0.9 and >= 10x control leave a wide margin."""
    dc = d_crit_theory(fig5)
    for s in range(SEEDS):
        st = trail_statistics(LatticeModel(fig5.replace(D=0.2 * dc, seed=s)).run())
        assert st["top5_share"] >= 0.9
        assert st["top5_share"] >= 10 * control_share
        assert st["coverage"] <= 0.1           # measured 0.008 +- 0.005: partially covered


def test_far_above_d_crit_statistics_fall_to_control(fig5, control_share):
    """D = 5 D_crit: top-5 % share measured <= 1.06x control (16 seeds), coverage 1.0 as
    the control, participation 0.951..0.963 vs 0.968, no trail segments. Thresholds:
    share <= 1.15x control, participation within 0.04, coverage == control, 0 segments."""
    dc = d_crit_theory(fig5)
    ctl = [trail_statistics(LatticeModel(fig5.replace(feedback=False, seed=s)).run())
           for s in range(SEEDS)]
    for s in range(SEEDS):
        st = trail_statistics(LatticeModel(fig5.replace(D=5 * dc, seed=s)).run())
        assert st["top5_share"] <= 1.15 * control_share
        assert abs(st["participation"] - ctl[s]["participation"]) < 0.04
        assert st["coverage"] == pytest.approx(ctl[s]["coverage"], abs=0.005)
        assert st["n_segments"] == 0 == ctl[s]["n_segments"]


def test_density_of_trails_grows_with_D(fig5):
    """[HMS94]: "the density of trails increases with D". Coverage measured (16 seeds,
    mean +- sd) 0.070 +- 0.040, 0.229 +- 0.069, 0.534 +- 0.045, 0.806 +- 0.015 at 0.6,
    0.7, 0.8, 0.9 D_crit: the steps are >= 4 sd of a 3-seed mean, so it must increase
    strictly. (Below 0.6 D_crit the walkers sit on a few small loops, coverage ~0.01-0.03
    with no trend resolvable by a few seeds.)"""
    dc = d_crit_theory(fig5)
    cov = [np.mean([trail_statistics(LatticeModel(fig5.replace(D=f * dc, seed=s)).run())
                    ["coverage"] for s in range(SEEDS)]) for f in (0.6, 0.7, 0.8, 0.9)]
    assert all(b > a for a, b in zip(cov, cov[1:])), cov


@pytest.mark.parametrize("vmax", [5.0, 10.0, 20.0])
def test_transition_where_the_estimate_says(fig5, vmax):
    """Two measurements of the transition against D_crit = n q T/(gamma (1+s)^2).

    The theory moves D_crit by a factor 4 between V_max = 5 and 20 (1.11, 2.5, 4.44).
    (a) Half-way point of the top-5 % share (order parameter): measured 0.79 +- 0.01,
        0.73 +- 0.02, 0.78 +- 0.05 x theory (per seed, 12-16 seeds); 3-seed curves
        0.69..0.81. It lies below D_crit because the share already falls while D
        approaches the threshold (finite run, continuous crossover). Accepted [0.6, 1.0].
    (b) From the fluctuations on the disordered side, D (1 - var_ctrl/var): measured
        1.24, 1.02, 1.03 x theory (4 seeds; V_max = 5 saturates within a few visits, so
        the linear response is least accurate there). Accepted [0.85, 1.4].
    """
    p = fig5.replace(saturation=vmax)
    dc = d_crit_theory(p)
    grid = [f * dc for f in (0.2, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.4, 2.0, 3.0)]
    res = sweep_D(p, grid, SEEDS)
    assert 0.6 <= res["ratio_measured_theory"] <= 1.0, res["ratio_measured_theory"]
    assert 0.85 <= res["ratio_fluctuation_theory"] <= 1.4, res["ratio_fluctuation_theory"]


def test_without_saturation_trails_persist_above_d_crit(fig5):
    """Without saturation the transition is subcritical: clusters started in the middle
    survive above the linear threshold (measured top-5 % share 0.87 +- 0.02 at 1.5
    D_crit, 3 seeds; half-way point 2.6 D_crit), and far above it the share still falls
    to the control's (0.085 vs 0.079 at 5 D_crit)."""
    p = fig5.replace(saturation=0.0)
    dc = d_crit_theory(p)
    for s in range(2):
        hi = trail_statistics(LatticeModel(p.replace(D=1.5 * dc, seed=s)).run())
        assert hi["top5_share"] >= 0.6
        far = trail_statistics(LatticeModel(p.replace(D=5 * dc, seed=s)).run())
        ctl = trail_statistics(LatticeModel(p.replace(feedback=False, seed=s)).run())
        assert far["top5_share"] <= 1.15 * ctl["top5_share"]


# --------------------------------------------------------------------------- geometry

def test_neighbours_are_at_unit_distance_and_symmetric():
    W, H = 8, 6
    nbr = neighbour_table(W, H, "periodic")
    xy = site_xy(np.arange(W * H), W)
    for s in range(W * H):
        assert len(set(nbr[s])) == 6
        for d in range(6):
            j = nbr[s, d]
            assert nbr[j, (d + 3) % 6] == s                     # opposite direction back
            dx = xy[j] - xy[s]
            dx[0] -= W * round(dx[0] / W)                       # minimum image
            dx[1] -= H * SQRT3_2 * round(dx[1] / (H * SQRT3_2))
            np.testing.assert_allclose(dx, [math.cos(math.pi / 3 * d),
                                            math.sin(math.pi / 3 * d)], atol=1e-12)
    ref = neighbour_table(W, H, "reflecting")
    assert (ref == -1).any() and np.all(ref[ref >= 0] == nbr[ref >= 0])


def test_field_to_grid_mapping():
    """Each grid cell takes the value of the site whose hexagon contains its centre:
    every site owns ~ a h / res^2 cells; a site's own centre maps to itself."""
    p = LatticeParams(size=(10, 8), n_walkers=1, spacing=2.0)
    m = LatticeModel(p)
    m.V[:] = -np.arange(m.V.size, dtype=np.float64)
    res = 0.1
    g = m.field_to_grid(res)
    w, h = m.extent
    assert g.shape == (math.ceil(h / res - 1e-9), math.ceil(w / res - 1e-9))
    counts = np.bincount((-g).astype(np.int64).ravel(), minlength=m.V.size)
    cell = 2.0 * 2.0 * SQRT3_2 / res ** 2                       # hexagon area / cell area
    assert np.all(np.abs(counts / cell - 1) < 0.08)             # pixelisation of the edges
    c = site_xy(np.arange(m.V.size), m.W, 2.0)
    r, col = (c[:, 1] / res).astype(int), (c[:, 0] / res).astype(int)
    assert np.array_equal(-g[r, col], np.arange(m.V.size))
    assert np.array_equal(nearest_site(c[:, 0], c[:, 1], 10, 8, 2.0), np.arange(80))
    occ = occupancy_from_field(g)
    assert occ.dtype == np.int8 and occ.min() == 0 and occ.max() == 100
    with pytest.raises(ValueError, match="resolution"):
        m.field_to_grid(0.0)


# --------------------------------------------------------------------------- validation

@pytest.mark.parametrize("kw, field", [
    ({"D": -1.0}, "D"), ({"T": 0.0}, "T"), ({"gamma": 0.0}, "gamma"),
    ({"q": float("nan")}, "q"), ({"n_walkers": 0}, "n_walkers"),
    ({"n_walkers": 2.5}, "n_walkers"), ({"steps": True}, "steps"),
    ({"view": 4}, "view"), ({"boundary": "open"}, "boundary"),
    ({"start": "corner"}, "start"), ({"size": [10, 11]}, "size"),
    ({"size": [10]}, "size"), ({"size": [2, 10]}, "size"),
    ({"saturation": 0.5, "q": 1.0}, "saturation"), ({"feedback": "yes"}, "feedback"),
    ({"seed": -1}, "seed"), ({"spacing": 0.0}, "spacing"),
])
def test_invalid_params_raise_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=rf"^{field}\b.*expected"):
        LatticeParams(**kw)


def test_scenario_validation_names_the_field():
    base = {"name": "x", "model": "active_walker", "lattice": {"D": 1.0}}
    assert lattice_params_from_scenario(base).D == 1.0
    assert lattice_params_from_scenario({**base, "seed": 9}).seed == 9
    with pytest.raises(ValueError, match=r"^lattice: unknown parameter\(s\): Dee"):
        lattice_params_from_scenario({**base, "lattice": {"Dee": 1.0}})
    with pytest.raises(ValueError, match=r"^lattice\.D: expected >= 0"):
        lattice_params_from_scenario({**base, "lattice": {"D": -2}})
    with pytest.raises(ValueError, match=r"^lattice: expected a mapping"):
        lattice_params_from_scenario({**base, "lattice": [1, 2]})
    with pytest.raises(ValueError, match=r"^model: expected 'active_walker'"):
        lattice_params_from_scenario({**base, "model": "social_force"})
    p = LatticeParams.from_dict({"size": [20, 20], "saturation": None})
    assert p.size == (20, 20) and p.saturation == 0.0


# --------------------------------------------------------------------------- study API

def test_run_bundled_scenario_writes_picture(tmp_path):
    """Fig. 5 run: a trail system (top-5 % share measured 0.59..0.70 for seeds 1-3,
    control 0.068) covering part of the surface (coverage 0.23..0.29)."""
    out = run_lattice_scenario(None, picture=tmp_path / "fig5.png")
    assert (tmp_path / "fig5.png").stat().st_size > 10_000
    st = out["statistics"]
    assert out["steps_done"] == 5000 and out["D_over_Dcrit"] == pytest.approx(0.7)
    assert st["top5_share"] >= 0.4 and 0.05 <= st["coverage"] <= 0.6
    json.dumps(out)


def sweep_args(*argv):
    """The namespace ``ped-sim sweep-d ARGV`` gives the command (the real parser)."""
    return build_parser("sweep-d").parse_args(["sweep-d", *argv])


def test_cmd_sweep_json_and_plot(tmp_path, capsys):
    sc = {"name": "small", "model": "active_walker", "seed": 0,
          "lattice": {"size": [40, 40], "n_walkers": 16, "steps": 1500, "T": 400.0,
                      "saturation": 10.0, "D": 0.5}}
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(sc))
    rc = cmd_sweep(sweep_args("--scenario", str(path), "--seeds", "2",
                              "--plot", str(tmp_path / "s.png"), "--json"))
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert res["d_crit_theory"] == pytest.approx(d_crit_theory(
        lattice_params_from_scenario(str(path))))
    assert len(res["D"]) == len(res["stats"]["top5_share"]["mean"]) >= 8
    assert (tmp_path / "s.png").stat().st_size > 10_000
    rc = cmd_sweep(sweep_args("--scenario", str(tmp_path / "none.yaml"), "--seeds", "2",
                              "--plot", ""))
    assert rc == 2
