"""The fundamental diagram and the bottleneck flow as studies.fundamental and
studies.bottleneck measure them with PedPy (trajectories/pedpy_metrics.py), against
measurements restated here from the simulator's own state: walkers in the strip and
their instantaneous velocities at each sample, and the first step that takes a walker
past the line (what the experiments measured by hand before issue 16). The runs are
the experiments' own scenes (studies.scenes.fd_corridor, bottleneck_data), shorter."""
from __future__ import annotations

import math

import numpy as np
import pytest

pedpy = pytest.importorskip("pedpy")

from ped_sim_ros.core import metrics  # noqa: E402
from ped_sim_ros.core.scenario_run import ScenarioRun  # noqa: E402
from ped_sim_ros.scenario import bundled, load_scenario  # noqa: E402
from ped_sim_ros.studies import bottleneck as bn  # noqa: E402
from ped_sim_ros.studies import fundamental as fdm  # noqa: E402
from ped_sim_ros.studies.scenes import bottleneck_data, fd_corridor, run_scene  # noqa: E402
from ped_sim_ros.studies.sets import CALIBRATED, make_params  # noqa: E402
from ped_sim_ros.trajectories import FrameRecorder, Polygon  # noqa: E402
from ped_sim_ros.trajectories import pedpy_metrics as pm  # noqa: E402

#: The calibrated parameter set, which the fundamental diagram and bottleneck pages lead
#: with (docs/results.md).
PARAMS = make_params(CALIBRATED)
#: a short fundamental-diagram run: 1 /m^2, seed 1, 40 s, measured over 10-40 s
FD = {"density": 1.0, "seed": 1, "duration": 40.0, "t_from": 10.0}


def fd_by_hand(density, seed, duration, t_from, length=30.0, width=5.0, margin=1.0,
               sample=1.0):
    """The corridor of fd_run with a recorder taking a frame at every sample, and at
    each sample with t >= t_from: walkers strictly inside the strip / its area and the
    mean of their instantaneous v_x (the experiment's measurement before PedPy)."""
    sim = fd_corridor(PARAMS, seed, density, length, width)
    k = int(round(sample / PARAMS.dt))
    rec = FrameRecorder(sim, every=k)
    s = sim.state
    rho, v = [], []
    for _ in range(int(round(duration / sample))):
        sim.step(k)
        if sim.time >= t_from - 1e-9:
            m = (s.pos[:, 1] > margin) & (s.pos[:, 1] < width - margin)
            rho.append(m.sum() / (length * (width - 2 * margin)))
            v.append(float(np.mean(s.vel[m, 0])))
    traj = rec.trajectories(area=Polygon.rect(0.0, 0.0, length, width))
    return np.array(rho), np.array(v), traj


@pytest.fixture(scope="module")
def fd():
    rho, v, traj = fd_by_hand(**FD)
    res = pm.fundamental_diagram(traj, (0.0, 1.0, 30.0, 4.0), t_from=FD["t_from"])
    return rho, v, traj, res


def test_fd_run_measures_with_pedpy_on_the_same_frames(fd):
    rho, _, _, res = fd
    run = fdm.fd_run(PARAMS, FD["seed"], FD["density"], duration=FD["duration"],
                     t_from=FD["t_from"])
    # the experiment's numbers are PedPy's on the same (deterministic) run
    assert run["frames"] == res["frames"] == len(rho)
    assert run["density"] == pytest.approx(res["density_classic"]["mean"], abs=1e-12)
    assert run["speed"] == pytest.approx(res["speed_mean"]["mean"], abs=1e-12)
    assert run["density_voronoi"] == pytest.approx(res["density_voronoi"]["mean"], abs=1e-12)
    assert run["speed_voronoi"] == pytest.approx(res["speed_voronoi"]["mean"], abs=1e-12)
    assert run["rel_err"] == pytest.approx(
        run["speed"] / float(metrics.weidmann_speed(run["density"])) - 1, abs=1e-12)


def test_fd_classic_density_is_the_count_in_the_strip(fd):
    rho, _, _, res = fd
    # the same definition (walkers strictly inside the strip / its area) on the same
    # positions at the same instants: equal but for float rounding of the division
    np.testing.assert_allclose(res["series"]["density_classic"], rho, rtol=0, atol=1e-12)


def test_fd_mean_speed_agrees_with_the_instantaneous_one(fd):
    _, v, _, res = fd
    # by hand: the mean instantaneous v_x in the strip at each sample; PedPy: the mean
    # of (x(t + 1 s) - x(t - 1 s)) / 2 s, the velocity averaged over +-1 s. Both estimate
    # the time mean of the crowd's speed over the window; they differ by the sampling
    # error of a series whose sample-to-sample spread is sd(v): allow three standard
    # errors (measured over rho 0.5, 1, 1.5, 2 with seeds 1, 2: |diff| <= 0.95 of one).
    tol = 3 * np.std(v, ddof=1) / math.sqrt(len(v))
    assert tol < 0.05 * np.mean(v)                 # a meaningful bound, not a wide one
    assert abs(res["speed_mean"]["mean"] - np.mean(v)) <= tol


def test_fd_voronoi_density_agrees_with_classic(fd):
    rho, _, _, res = fd
    # Voronoi and classic density estimate the same mean density; they differ by the
    # cell mass carried across the strip's two long edges, which cancels in a
    # homogeneous crowd. The calibrated set at 0.5-2 /m^2 (docs/results.md, 2 seeds,
    # 30-90 s): Voronoi -1.4 .. +0.8 % from classic; 5 % keeps that with room for a
    # shorter run. (Not a bound for crowds that keep off the walls: the HM95 sets at
    # low density differ by up to a third, the page explains why. The periodic images
    # are checked by the next test.)
    assert res["density_voronoi"]["mean"] == pytest.approx(np.mean(rho), rel=0.05)
    # The Voronoi speed weights each walker by its cell: walkers with more room walk
    # faster, so it lies above the arithmetic mean, on the page by +0.7 .. +4.2 % for
    # the calibrated set at 0.5-2 /m^2 (more at higher density): 8 %.
    assert res["speed_voronoi"]["mean"] == pytest.approx(res["speed_mean"]["mean"], rel=0.08)


def test_periodic_voronoi_cells_tile_one_period(fd):
    _, _, traj, _ = fd
    some = traj.select(np.isin(traj.frame, [0, 15, traj.frame.max()]))
    cells = pm.periodic_voronoi_cells(some)
    import shapely
    per_frame = cells.assign(a=shapely.area(cells.polygon)).groupby("frame").a.sum()
    # with the images at +-L the walkers' own cells partition the corridor exactly
    # (cells cut at x = 0 and 30 would sum to 150 m^2 too, so check that the seam
    # cells reach across: some cross x = 0 or x = 30, as the periodic crowd's do)
    np.testing.assert_allclose(per_frame.to_numpy(), 30.0 * 5.0, rtol=1e-9)
    b = shapely.bounds(cells.polygon.to_numpy())
    assert ((b[:, 0] < 0) | (b[:, 2] > 30)).sum() >= 3
    assert len(cells) == len(some)


def bottleneck_by_hand(width, n, every, seed=1, corridor=2.0, duration=120.0):
    """bottleneck_run's scene and loop with a recorder every ``every`` steps, and the
    passing times by hand: the time of the first step after which a walker's x is past
    the corridor's end."""
    run = run_scene(bottleneck_data(width, n, corridor=corridor), PARAMS, seed)
    sim, s = run.sim, run.sim.state
    rec = FrameRecorder(sim, every=every)
    x_line = 10.0 + corridor
    past = {int(i): False for i in s.id}
    times = []
    for _ in range(int(round(duration / sim.params.dt))):
        sim.step()
        for i, x in zip(s.id.tolist(), s.pos[:, 0].tolist()):
            if not past.get(i, True) and x >= x_line:
                past[i] = True
                times.append(sim.time)
        sim.drain_removed()
        if s.n == 0:
            break
    return np.sort(times), rec.trajectories(world=run.scenario.world), sim.params.dt


@pytest.mark.parametrize("every", [1, 4])
def test_bottleneck_crossings_and_flow_agree_with_ours(every):
    n, width = 150, 1.2
    ts, traj, dt = bottleneck_by_hand(width, n, every)
    res = bn.bottleneck_measure(traj, n)
    assert len(ts) == n and res["passed"] == n
    # PedPy's N-t curve counts the crossings: N(t) = passings up to t, ending at n
    assert res["n_t"]["count"][-1] == n
    np.testing.assert_allclose(res["n_t"]["time"], np.unique(res["times"]), atol=1e-9)
    assert res["n_t"]["count"] == [int(np.sum(np.asarray(res["times"]) <= t + 1e-9))
                                   for t in res["n_t"]["time"]]
    # each PedPy crossing is the first frame at or after our crossing step, later by
    # 0 .. delta = (every - 1) dt; the k-th passing time shifts by as much at most, so
    # the steady flows differ by at most delta / (T - delta), T our 10 %-80 % span
    # (every = 1: the same instants, equal flows)
    ours = metrics.steady_flow(ts, n)
    T = ts[round(0.8 * n)] - ts[round(0.1 * n)]
    delta = (every - 1) * dt
    assert abs(res["flow"] / ours - 1) <= delta / (T - delta) + 1e-9
    np.testing.assert_allclose(res["times"], ts, atol=delta + 1e-9)
    assert np.all(np.asarray(res["times"]) >= ts - 1e-9)
    # PedPy's compute_flow over the same passings (5 s windows, their mean) against J:
    # the same kind of estimator on the same crossings, but PedPy drops the last,
    # incomplete window, the slowest part of a draining room's flow. Measured over the
    # page's runs that did not clog (docs/results.md: three parameter sets, b = 1-2.5 m,
    # seeds 1-3, 150 walkers): -0.4 % to +6.4 %; -2 % .. +8 % keeps that with room.
    assert res["windows"] >= 5                          # a 70 s phase in 5 s windows
    assert res["missed_crossings"] == 0
    assert -0.02 <= res["flow_pedpy"] / res["flow"] - 1 <= 0.08
    if every == 1:
        # the experiment's run is this one: the same numbers
        run = bn.bottleneck_run(PARAMS, 1, width, n=n)
        assert run["flow"] == res["flow"] == pytest.approx(ours, abs=1e-12)
        assert run["flow_pedpy"] == res["flow_pedpy"] and run["times"] == res["times"]


def test_missed_crossings_counts_what_pedpy_leaves_out():
    # two walkers cross x = 1 in steps of 0.1 m; the step of walker 2 ends 1e-6 m past
    # the line. PedPy 1.5 counts no step that ends within 1e-5 m of the line, and the
    # next one starts beyond the line: walker 2 is never counted. missed_crossings
    # finds it, so that passed + missed = the walkers whose steps touch the line.
    from ped_sim_ros.trajectories import Trajectories
    f = np.arange(21)
    traj = Trajectories(frame=np.r_[f, f], id=np.r_[np.ones(21), np.full(21, 2)],
                        x=np.r_[0.03 + 0.1 * f, 1e-6 + 0.1 * f], y=np.zeros(42),
                        orientation=np.zeros(42), frame_rate=10.0,
                        area=Polygon.rect(-1.0, -1.0, 4.0, 1.0))
    assert traj.x[traj.id == 2][10] - 1.0 == pytest.approx(1e-6, abs=1e-12)
    res = pm.bottleneck_flow(traj, [[1.0, -1.0], [1.0, 1.0]], n=2)
    assert res["passed"] + res["missed_crossings"] == 2
    if pedpy.__version__.startswith("1.5."):       # the behaviour documented for 1.5
        assert res["passed"] == 1 and res["missed_crossings"] == 1
    # a walker that never reaches the line is neither passed nor missed
    short = traj.select(traj.x < 0.95)
    res = pm.bottleneck_flow(short, [[1.0, -1.0], [1.0, 1.0]], n=2)
    assert res["passed"] == 0 and res["missed_crossings"] == 0


def test_clogged_exit_has_no_flow_but_its_n_t_curve():
    # 60 walkers, 0.8 m exit, calibrated set, 40 s (the page: every seed clogs at
    # 0.8 m, ~0.8 passings/s): about half pass, fewer than the 80 % the steady phase
    # ends at, so neither flow is defined, while the N-t curve counts who passed
    run = bn.bottleneck_run(PARAMS, 1, 0.8, n=60, duration=40.0)
    assert 10 <= run["passed"] < 48
    assert math.isnan(run["flow"]) and math.isnan(run["flow_pedpy"])
    assert run["n_t"]["count"][-1] == run["passed"] == len(run["times"])


def test_fd_in_a_bounded_world_with_an_obstacle():
    # the non-periodic path: Voronoi cells in the walkable area with the pillar as hole
    sc = load_scenario(bundled("default"))
    run = ScenarioRun(sc, parallel=False)
    rec = FrameRecorder(run, every=10)
    run.advance(20.0)
    traj = rec.trajectories(world=sc.world)
    res = pm.fundamental_diagram(traj, (5, 1, 25, 5), t_from=10, direction=None)
    t = traj.select((traj.time >= 10 - 1e-9))
    inside = (t.x > 5) & (t.x < 25) & (t.y > 1) & (t.y < 5)
    counts = np.bincount(t.frame[inside] - t.frame.min(), minlength=res["frames"])
    np.testing.assert_allclose(res["series"]["density_classic"], counts / 80.0, atol=1e-12)
    assert 0 < res["density_voronoi"]["mean"]
    # walkers of both flows walk near their desired speeds (mean 1.34 m/s) at ~0.4 /m^2
    # (measured 1.18 m/s): the speed |dX| / dt is well above a standing crowd's
    assert res["speed_mean"]["mean"] > 0.8
