"""The paper's phenomena and empirical pedestrian data as measured tests.

Each test runs the real simulator on a bundled scenario (or the experiment's geometry)
with short runs and few seeds, measures an order parameter, a count or a flow with
``core.metrics`` and compares it with a threshold whose reason is written beside it.
The spreads quoted come from 8 seeds of exactly the run the test does (measured with
this code, December 2026); the full runs and the results page are
``ped-sim experiment all --out docs/results`` (ped_sim_ros/studies/). The tests that
run several full scenarios (5-12 s each on the 2-core machine) are marked ``slow``:
``./dev test -m "not slow"`` leaves them out.
"""
import math

import numpy as np
import pytest

from ped_sim_ros.core import metrics
from ped_sim_ros.studies.bottleneck import bottleneck_run
from ped_sim_ros.studies.crossing import crossing_run
from ped_sim_ros.studies.door import door_run
from ped_sim_ros.studies.executor import Executor
from ped_sim_ros.studies.fundamental import fd_run
from ped_sim_ros.studies.lanes import lanes_run
from ped_sim_ros.studies.scenes import scenario_params
from ped_sim_ros.studies.sets import DEFAULT, HM95, HM95_STEP04, make_params


# =========================================================================== metrics
def test_band_index_is_one_for_lanes_and_low_for_a_mixture():
    y = np.repeat(np.arange(0.05, 10, 0.3), 2)
    lanes = np.where((y // 2.0) % 2 == 0, 1, -1)          # 2 m wide alternating lanes
    assert metrics.band_index(y, lanes, 0, 10) > 0.85      # only the lane borders mix
    mixed = np.tile([1, -1], len(y) // 2)                  # both directions in each strip
    assert metrics.band_index(y, mixed, 0, 10) == 0.0
    assert metrics.band_index([], [], 0, 10) == 0.0


def test_lane_order_counts_neighbours_in_the_strip():
    # walkers at one y all walking east: every neighbour is same-direction -> Phi = 1
    assert metrics.lane_order(np.zeros(5), np.ones(5)) == 1.0
    # two walkers east and two west at the same y: for each, 1 same, 2 opposite
    # -> ((1 - 2)/3)^2 = 1/9
    assert metrics.lane_order(np.zeros(4), [1, 1, -1, -1]) == pytest.approx(1 / 9)
    # nobody within delta/2: no neighbours, nothing to average
    assert metrics.lane_order([0.0, 5.0], [1, -1]) == 0.0


def test_runs_test_matches_the_textbook_formula():
    # 3 up then 3 down: runs = 2, mu = 1 + 2*9/6 = 4, var = 2*9*(18-6)/(36*5) = 1.2
    r = metrics.runs_test([1, 1, 1, -1, -1, -1])
    assert (r["runs"], r["reversals"]) == (2, 1)
    assert r["z"] == pytest.approx((2 - 4) / math.sqrt(1.2))
    # strict alternation has the most runs: z > 0
    assert metrics.runs_test([1, -1] * 10)["z"] > 3
    assert metrics.runs_test([1, 1, 1])["z"] == 0.0   # one direction only: no test


def test_rotation_order_is_plus_minus_one_for_circling_walkers():
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    pos = 3 * np.column_stack([np.cos(a), np.sin(a)])
    ccw = np.column_stack([-np.sin(a), np.cos(a)])
    assert metrics.rotation_order(pos, ccw, (0, 0), 5)[0] == pytest.approx(1.0)
    assert metrics.rotation_order(pos, -ccw, (0, 0), 5)[0] == pytest.approx(-1.0)
    radial = pos / 3
    assert metrics.rotation_order(pos, radial, (0, 0), 5)[0] == pytest.approx(0.0, abs=1e-12)
    assert metrics.rotation_order(pos, ccw, (0, 0), 1)[1] == 0     # nobody inside r = 1


def test_lane_chirality_signs_keep_right_as_anticlockwise():
    # east arm (x > c): eastbound walkers south of the axis, westbound north = keep right
    pos = np.array([[30, 19], [31, 21], [20, 10], [20.0, 30]])
    e = np.array([[1, 0], [-1, 0], [0, 1], [0, 1.0]])
    chi_ew, chi_ns, n_ew, n_ns = metrics.lane_chirality(pos, e, (20, 20), 2.0, 3.0, 15.0)
    assert (n_ew, n_ns) == (2, 2) and chi_ew == pytest.approx(0.5)
    assert chi_ns == 0.0                          # both northbound on the axis


def test_steady_flow_linear_fit_and_correlation_time():
    t = np.arange(100) * 0.5                      # one passing every 0.5 s
    assert metrics.steady_flow(t, 100) == pytest.approx(2.0)
    assert math.isnan(metrics.steady_flow(t[:50], 100))     # clogged: too few passed
    with pytest.raises(ValueError, match="lo, hi"):
        metrics.steady_flow(t, 100, lo=0.9, hi=0.1)
    f = metrics.linear_fit([1, 2, 3], [3, 5, 7])
    assert (f["slope"], f["intercept"], f["r2"]) == pytest.approx((2, 1, 1))
    rng = np.random.default_rng(0)
    assert metrics.correlation_time(rng.normal(size=2000), 0.5) == 0.5   # white noise
    slow = np.sin(np.arange(2000) * 2 * np.pi / 400)           # period 200 s at 0.5 s
    assert 25 < metrics.correlation_time(slow, 0.5) < 50       # cos(2 pi t/200) = 1/e


def test_weidmann_values_of_the_reference_table():
    # docs/physics.md, Empirical anchors (v0 = 1.34, gamma = 1.913, rho_max = 5.4)
    v = metrics.weidmann_speed([0.5, 1.0, 1.5, 2.0, 3.0])
    assert np.allclose(v, [1.298, 1.058, 0.807, 0.606, 0.331], atol=1e-3)


# =========================================================================== phenomena
@pytest.mark.slow
def test_lanes_form_in_counterflow_and_not_without_repulsion():
    """[HMS94] Fig. 2 with config/lanes.yaml (the package defaults), 120 s, mean over
    60-120 s.

    8 seeds (measured after the merge of main's cell-sorted state): band index Y
    0.50-0.58 (mean 0.54), Phi 0.27-0.39 (mean 0.32); V0 = 0 control Y 0.29-0.38, Phi
    0.07-0.12. Thresholds on the mean of seeds 1-4 (0.53 / 0.32): Y >= 0.47 and Phi >=
    0.24 (set before the merge at the worst four of 8 seeds, 0.48 / 0.25; now 0.52 /
    0.29); each control seed (1, 2) must stay below Y 0.4 and Phi 0.15 (its largest of
    8: 0.38, 0.12)."""
    p = scenario_params("lanes")
    runs = Executor().calls(lanes_run, [{"params": q, "seed": s, "duration": 120,
                                         "t_from": 60}
                                        for q, s in [(p, 1), (p, 2), (p, 3), (p, 4),
                                                     (p.replace(V0=0.0), 1),
                                                     (p.replace(V0=0.0), 2)]])
    Y = np.mean([r["Y_mean"] for r in runs[:4]])
    Phi = np.mean([r["Phi_mean"] for r in runs[:4]])
    ctrl = runs[4:]
    assert Y >= 0.47 and Phi >= 0.24, (Y, Phi)
    assert all(c["Y_mean"] < 0.4 and c["Phi_mean"] < 0.15 for c in ctrl), \
        [(c["Y_mean"], c["Phi_mean"]) for c in ctrl]
    assert Y - max(c["Y_mean"] for c in ctrl) >= 0.1


def test_no_lanes_with_the_published_two_second_step():
    """The finding behind the default step time: with the [HM95] preset (step_time 2 s,
    the paper's ellipse axis, no fluctuations) the same corridor does not sort: 8 seeds
    x 120 s, Phi over 60-120 s 0.13-0.17. Threshold Phi < 0.24, the lane test's lower
    bound, on seed 1 (0.16)."""
    r = lanes_run(make_params(HM95), 1, duration=120, t_from=60)
    assert r["Phi_mean"] < 0.24, r["Phi_mean"]


@pytest.mark.slow
def test_narrow_door_passed_in_bursts_wide_door_both_ways():
    """[HMS94] Fig. 3 with config/door.yaml (1 m door, the package defaults), 120 s.

    8 seeds at 1 m: 63-83 passings, 16-25 reversals, runs-test z -5.1 ... -2.4 (mean
    -4.2); at 3 m: 100 passings, 34-58 reversals, z -3.2 ... +1.6 (mean +0.2, as for a
    random order; one seed at -3.2). Seeds 1-4: at 1 m every seed >= 30 passings and
    >= 2 reversals (docs/physics.md, Validation P2) and mean z <= -3 (worst four of the
    8: -3.5; -2 is the 2-sigma level of one run); at 3 m mean z > -1.5 (worst four of
    the 8: -0.75) and mean bursts at least 1.3 times shorter than at 1 m (8 seeds:
    1.7-2.9 vs 2.7-4.4 passings per burst, means 2.0 vs 3.8, ratio 1.9)."""
    p = scenario_params("door")
    runs = Executor().calls(door_run, [{"params": p, "seed": s, "width": w}
                                       for w in (1.0, 3.0) for s in (1, 2, 3, 4)])
    narrow, wide = runs[:4], runs[4:]
    assert np.mean([r["z"] for r in narrow]) <= -3, [r["z"] for r in narrow]
    assert all(r["n"] >= 30 and r["reversals"] >= 2 for r in narrow), \
        [(r["n"], r["reversals"]) for r in narrow]
    assert np.mean([r["z"] for r in wide]) > -1.5, [r["z"] for r in wide]
    burst = [np.mean([np.mean(r["bursts"]) for r in rs]) for rs in (narrow, wide)]
    assert burst[0] >= 1.3 * burst[1], burst
    assert min(r["n"] for r in wide) > max(r["n"] for r in narrow)   # wide door: faster


@pytest.mark.slow
def test_roundabout_rotation_outlives_the_walkers_that_make_it():
    """[HMS94] Fig. 4 with config/crossing.yaml (preset hm95_step04: [HM95] with the
    0.4 s step time; the package defaults give no roundabouts, docs/results.md), 0.8
    walkers/s per flow, 600 s: correlation time of Omega over the dwell time.

    8 seeds (after the merge of main's cell-sorted state): 0.54-1.83 (median 1.16, mean
    1.15), 15-22 sign changes of the 10 s window mean; controls (seeds 1, 2): V0 = 0
    0.48-0.49, two flows 0.42-0.43. The ratio varies a lot from seed to seed, so the
    threshold is on the median of seeds 1-5 (1.17) >= 0.8; the controls (seed 1) below
    0.6, and the sense of rotation changes (>= 2 sign changes in every run)."""
    p = scenario_params("crossing")
    runs = Executor().calls(crossing_run, [{"params": p, "seed": s} for s in range(1, 6)] +
                            [{"params": p.replace(V0=0.0), "seed": 1},
                             {"params": p, "seed": 1, "flows": ["east", "north"]}])
    main, no_rep, two = runs[:5], runs[5], runs[6]
    ratios = [r["ratio"] for r in main]
    assert np.median(ratios) >= 0.8, ratios
    assert no_rep["ratio"] < 0.6 and two["ratio"] < 0.6, (no_rep["ratio"], two["ratio"])
    assert min(r["sign_changes"] for r in main) >= 2


def test_speeds_follow_weidmann_with_the_defaults():
    """Fundamental diagram, unidirectional periodic corridor 30 x 5 m, seed 1, 60 s
    (mean over 20-60 s), the package defaults, measured with PedPy (classic density,
    mean speed). 8 seeds: error vs Weidmann at the measured density -4.8..+3.5 % (0.5
    /m^2), +6.5..+10.9 % (1), +16.2..+18.4 % (1.5). Threshold 25 % (the page's
    criterion is 20 % on longer runs) and speeds strictly decreasing. Contrast: [HM95]
    with step_time 0.4 s is +85..+92 % at 1.5 /m^2 (8 seeds); it must stay > +50 % (the
    reason the defaults do not use it)."""
    pytest.importorskip("pedpy")           # fd_run measures with PedPy
    p = make_params(DEFAULT)
    rows = [fd_run(p, 1, rho, duration=60, t_from=20, voronoi=False)
            for rho in (0.5, 1.0, 1.5)]
    errs = [r["rel_err"] for r in rows]
    assert all(abs(e) <= 0.25 for e in errs), errs
    v = [r["speed"] for r in rows]
    assert v[0] > v[1] > v[2], v
    fast = fd_run(make_params(HM95_STEP04), 1, 1.5, duration=60, t_from=20, voronoi=False)
    assert fast["rel_err"] > 0.5, fast["rel_err"]


@pytest.mark.slow
def test_bottleneck_flow_is_linear_in_width_within_the_published_range():
    """100 walkers leave a 10 x 10 m room through exits of 1.2-2.5 m (the package
    defaults), seeds 1, 2, measured with PedPy. 8 seeds: J/b 1.36-1.54 (1.2 m),
    1.38-1.65 (1.6 m), 1.47-1.64 (2 m), 1.42-1.70 (2.5 m) persons/(m s); R^2 of one
    seed's line J(b) 0.977-0.995.
    Thresholds: seed-mean J/b within [1.0, 1.8] at every width (published 1.2-2.0,
    Seyfried 2009, Liao 2014; margin for two seeds) and R^2 >= 0.95 of the line through
    the seed means."""
    pytest.importorskip("pedpy")           # bottleneck_run measures with PedPy
    p = make_params(DEFAULT)
    widths = (1.2, 1.6, 2.0, 2.5)
    runs = Executor().calls(bottleneck_run, [{"params": p, "seed": s, "width": w, "n": 100}
                                             for w in widths for s in (1, 2)])
    J = [np.mean([runs[2 * i]["flow"], runs[2 * i + 1]["flow"]]) for i in range(len(widths))]
    spec = [j / w for j, w in zip(J, widths)]
    assert all(1.0 <= s <= 1.8 for s in spec), spec
    fit = metrics.linear_fit(widths, J)
    assert fit["r2"] >= 0.95 and fit["slope"] > 0, fit
