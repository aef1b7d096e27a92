"""Trail potential (core/trail.py) and way systems (studies/way_systems/), [HMS94]
diffgl, intdar, prod, V_tot. Small grids and short runs; the full studies are in
studies/way_systems."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ped_sim_ros.core import trail as trail_mod
from ped_sim_ros.core import trail_stamp, trail_visibility
from ped_sim_ros.core.forces import ellipse_b
from ped_sim_ros.core.geometry import Area
from ped_sim_ros.core.params import SocialForceParams, TrailParams
from ped_sim_ros.core.sim import Simulation
from ped_sim_ros.core.trail import TrailField
from ped_sim_ros.core.trail_stamp import stamp_mass_lost
from ped_sim_ros.studies.way_systems import geometry as ws_geo
from ped_sim_ros.studies.way_systems import network as ws_net
from ped_sim_ros.studies.way_systems import recorder as ws_rec
from ped_sim_ros.studies.way_systems import run as ws_run
from ped_sim_ros.studies.way_systems import scenarios as ws_sc


def _standing_sim(x=5.0, y=5.0, bounds=(0, 0, 10, 10), params=None):
    """One walker with desired speed 0 at a cell corner: its own round pit is symmetric
    about it, so it feels no net force and stays (the closed-form set-up of T1)."""
    sim = Simulation(bounds, params=params or SocialForceParams(), seed=0, parallel=False)
    d = sim.add_destination(direction=(1, 0))
    r = sim.add_route([d])
    sim.add_walkers([[x, y]], r, v0=0.0)
    return sim


def _footprint(tf, x, y, sx, sy, V0, sigma, cutoff):
    """V_a{b[r - r_a]} at every cell centre, 0 where b > cutoff (the stamp, exactly)."""
    xs, ys = tf.cell_centres()
    out = np.zeros(tf.shape)
    inside = np.zeros(tf.shape, bool)
    for r, yc in enumerate(ys):
        for c, xc in enumerate(xs):
            b = ellipse_b(xc - x, yc - y, sx, sy)
            if b <= cutoff:
                out[r, c] = V0 * math.exp(-b / sigma)
                inside[r, c] = True
    return out, inside


# --------------------------------------------------------------------------- T1
def test_standing_walker_matches_the_discrete_sum():
    """After m steps the field under a standing walker is dt sum_{n=1}^{m} Q e^{-n dt/T}
    = -q V_a dt g (1 - g^m) / (1 - g), g = e^{-dt/T}: the paper's discretised intdar,
    n from 1 (the step being taken is not yet in the field)."""
    tp = TrailParams(enabled=True, q=0.5, T=3.0, resolution=0.25)
    sim = _standing_sim()
    tf = TrailField.for_sim(sim, tp)
    m = 300
    sim.step(m)
    assert np.allclose(sim.state.pos, [[5.0, 5.0]], atol=1e-9)   # it did stand still
    dt = sim.params.dt
    g = math.exp(-dt / tp.T)
    series = dt * g * (1 - g ** m) / (1 - g)
    shape, inside = _footprint(tf, 5.0, 5.0, 0.0, 0.0, tp.V0, tp.sigma, tp.cutoff)
    want = -tp.q * series * shape
    got = tf.field64()
    # 2e-6: the polynomial exponential (< 1e-7) and the walker's 1e-9 m drift
    assert np.max(np.abs(got - want)) <= 2e-6 * np.max(np.abs(want))
    # no footprint outside the truncation (cells more than 1 mm off the b = cutoff line)
    xs, ys = tf.cell_centres()
    X, Y = np.meshgrid(xs, ys)
    far = np.hypot(X - 5, Y - 5) > tp.cutoff + 1e-3
    assert np.all(got[far] == 0.0)


def test_standing_walker_steady_state_is_minus_q_T_V():
    """m -> infinity: V_tr -> -q V_a dt/(e^{dt/T} - 1) = -q T V_a (1 - dt/2T + ...)."""
    tp = TrailParams(enabled=True, q=0.2, T=0.5, resolution=0.25)
    sim = _standing_sim()
    tf = TrailField.for_sim(sim, tp)
    sim.step(800)                     # 40 s = 80 T: g^m = e^-80
    dt = sim.params.dt
    centre = tf.values_at([[5.125, 5.125]])[0]      # a cell centre 0.177 m away
    b = math.hypot(0.125, 0.125)
    steady = -tp.q * tp.V0 * math.exp(-b / tp.sigma) * tf.steady_depth(dt) / (tp.q * tp.V0)
    assert centre == pytest.approx(steady, rel=2e-6)
    # and the continuous limit -q T V_a, up to the discretisation dt/2T = 5 %
    assert centre == pytest.approx(-tp.q * tp.T * tp.V0 * math.exp(-b / tp.sigma),
                                   rel=0.051)


def test_pure_decay_is_exponential():
    """No walkers: V(t) = V(0) e^{-t/T} (diffgl with Q = 0), to rounding."""
    tp = TrailParams(enabled=True, q=1.0, T=7.0, resolution=0.25)
    tf = TrailField(tp, (0, 0, 10, 10))
    tf.produce([[3.0, 4.0], [6.0, 6.0]], [[1.0, 0.0], [0.0, -0.5]], dt=0.05, step_time=2.0)
    v0 = tf.field64()
    sim = Simulation((0, 0, 10, 10), seed=0)
    tf.attach(sim)
    sim.step(200)                     # 10 s
    assert np.allclose(tf.field64(), v0 * math.exp(-10.0 / tp.T), rtol=1e-12, atol=0)


def test_renormalisation_is_invisible(monkeypatch):
    """The global scale folded into the grid every few steps gives the same field as
    never folding it (relative 1e-12: rounding only)."""
    tp = TrailParams(enabled=True, q=1.0, T=0.2, resolution=0.25)
    rng = np.random.default_rng(3)

    def history(tf):
        for m in range(60):
            pos = rng.uniform(2, 8, (5, 2))
            vel = rng.normal(0, 1, (5, 2))
            tf.produce(pos, vel, dt=0.05, step_time=2.0, step_index=m)
            tf.decay(0.05)
        return tf

    rng = np.random.default_rng(3)
    plain = history(TrailField(tp, (0, 0, 10, 10)))
    assert plain.renormalisations == 0
    monkeypatch.setattr(trail_mod, "RENORM_BELOW", 0.5)   # fold every ~3 steps
    rng = np.random.default_rng(3)
    folded = history(TrailField(tp, (0, 0, 10, 10)))
    assert folded.renormalisations >= 15
    a, b = plain.field64(), folded.field64()
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a))


def test_stamp_truncation_mass():
    """Lost mass of the cut stamp: closed form (1 + c/sigma) e^{-c/sigma} for s = 0, and
    the grid sum of one stamp = (1 - lost) q V0 dt 2 pi sigma^2 (to 1 %: cells of 0.1 m)."""
    assert stamp_mass_lost(0.0, 1.5, 0.3) == pytest.approx(6 * math.exp(-5), rel=1e-4)
    assert stamp_mass_lost(2.68, 1.5, 0.3) < stamp_mass_lost(0.0, 1.5, 0.3)
    tp = TrailParams(enabled=True, q=1.0, resolution=0.1)
    tf = TrailField(tp, (0, 0, 10, 10))
    tf.produce([[5.0, 5.0]], [[0.0, 0.0]], dt=0.05, step_time=2.0)
    mass = -tf.field64().sum() * 0.1 ** 2
    want = (1 - stamp_mass_lost(0.0, tp.cutoff, tp.sigma)) * 0.05 * tp.V0 * 2 * math.pi * 0.09
    assert mass == pytest.approx(want, rel=0.01)


def test_walking_stamp_is_the_ellipse_of_eq7():
    """A walker's footprint is V_a{b} with b of Eq7 stretched along its step s = v dt_step
    (``forces.ellipse_b``), cut at b = cutoff."""
    tp = TrailParams(enabled=True, q=1.0, resolution=0.25)
    tf = TrailField(tp, (0, 0, 12, 12))
    v = np.array([0.8, -0.9])
    tf.produce([[4.0, 7.0]], [v], dt=1.0, step_time=2.0)
    want, inside = _footprint(tf, 4.0, 7.0, *(v * 2.0), tp.V0, tp.sigma, tp.cutoff)
    got = -tf.field64()
    assert np.max(np.abs(got - want)) <= 1e-6 * tp.V0
    assert got[inside].min() > 0


# --------------------------------------------------------------------------- identity
def _crowd(seed=1, n=60):
    sim = Simulation((0, 0, 30, 12), seed=seed, parallel=False)
    d1 = sim.add_destination(direction=(1, 0))
    d2 = sim.add_destination(direction=(-1, 0))
    r1, r2 = sim.add_route([d1]), sim.add_route([d2])
    xy = np.random.default_rng(0).uniform((3, 1), (27, 11), (n, 2))
    sim.add_walkers(xy[: n // 2], r1)
    sim.add_walkers(xy[n // 2:], r2)
    return sim


def _step_all(steps, *sims):
    """Step the simulations side by side, one step each in turn."""
    for _ in range(steps):
        for sim in sims:
            sim.step()


def test_q_zero_is_the_plain_model_bit_for_bit():
    plain, with_q0, with_q = _crowd(), _crowd(), _crowd()
    TrailField.for_sim(with_q0, TrailParams(enabled=True, q=0.0))
    TrailField.for_sim(with_q, TrailParams(enabled=True, q=0.05))
    _step_all(150, plain, with_q0, with_q)
    assert np.array_equal(plain.state.pos, with_q0.state.pos)
    assert np.array_equal(plain.state.vel, with_q0.state.vel)
    # the hook is live: with q > 0 the trajectories do change
    assert np.max(np.abs(plain.state.pos - with_q.state.pos)) > 1e-3


# --------------------------------------------------------------------------- force
def _lay_trail(tf, y, x0=1.0, x1=19.0, passes=30, q_dt=0.05):
    """Footprints of ``passes`` walkers having walked along y = const."""
    xs = np.arange(x0, x1, 1.34 * q_dt)
    for _ in range(passes):
        for m, x in enumerate(xs):
            tf.produce([[x, y]], [[1.34, 0.0]], dt=q_dt, step_time=2.0, step_index=m)


def test_force_points_onto_a_trail_and_pulls_a_walker_onto_it():
    tp = TrailParams(enabled=True, q=0.02, T=1e6, resolution=0.25, sigma=0.3)
    bounds = (0, 0, 20, 10)
    tf = TrailField(tp, bounds)
    _lay_trail(tf, y=5.0, passes=10)
    # -grad V_tr beside the trail points at it, on both sides
    g = tf.gradient_at([[10.0, 5.6], [10.0, 4.4]])
    assert -g[0, 1] < 0 < -g[1, 1]
    assert abs(g[0, 0]) < 0.05 * abs(g[0, 1])          # across, not along, the trail
    # at a cell centre the force is the stamped exact gradient of that cell
    # (test_trail_force_accuracy checks the stamped gradient and the interpolation)
    xs, ys = tf.cell_centres()
    r, c = 22, 40
    gc = tf.gradient_at([[xs[c], ys[r]]])[0]
    assert gc == pytest.approx([tf.scale * tf.graw_x[r, c], tf.scale * tf.graw_y[r, c]],
                               rel=1e-7)

    def walker_y(trail):
        sim = Simulation(bounds, seed=0, parallel=False,
                         params=SocialForceParams(noise=0.0))   # a straight walk
        d = sim.add_destination(direction=(1, 0))
        sim.add_walkers([[2.0, 5.6]], sim.add_route([d]), v0=1.3, vel=[[1.3, 0.0]])
        if trail is not None:
            trail.attach(sim)
        sim.step(160)                                  # 8 s, ~10 m
        return sim.state.pos[0, 1]

    tf_static = TrailField(tp.replace(q=0.0), bounds)  # the laid trail, no new prints
    tf_static.copy_field(tf)
    assert walker_y(None) == pytest.approx(5.6, abs=1e-6)
    # pulled from 0.6 m off to within 0.2 m of the trail (the footprint range 0.3 m)
    assert abs(walker_y(tf_static) - 5.0) < 0.2


@pytest.mark.parametrize("bounds", [(0, 0, 60, 60), (0, 0, 160, 20)],
                         ids=["bands of rows", "bands of columns"])
def test_parallel_production_equals_serial_bit_for_bit(bounds):
    """Band colouring: the same additions per cell in the same order on any thread
    count (module docstring), so the parallel and serial fields (potential and
    gradient grids) and the forces read from them are identical. A grid wider than
    tall is cut into bands of columns, into which the rows' SIMD padding reaches."""
    n = 3 * trail_stamp.PARALLEL_MIN_WALKERS
    rng = np.random.default_rng(5)
    pos = rng.uniform(bounds[:2], bounds[2:], (n, 2))
    vel = rng.normal(0, 1.0, (n, 2))
    pts = rng.uniform(bounds[:2], bounds[2:], (5000, 2))
    out = []
    for parallel in (False, True):
        tf = TrailField(TrailParams(q=1.0, resolution=0.25), bounds, parallel=parallel)
        tf.produce(pos, vel, dt=0.05, step_time=2.0)
        out.append((tf.field64(), tf.graw_x.copy(), tf.graw_y.copy(), tf.gradient_at(pts)))
    for a, b in zip(*out):
        assert np.array_equal(a, b)
    assert np.count_nonzero(out[0][0]) > 0.5 * out[0][0].size


def test_periodic_stamp_wraps_across_the_seam():
    tp = TrailParams(q=1.0, resolution=0.25)
    a = TrailField(tp, (0, 0, 20, 10), periodic_x=True)
    b = TrailField(tp, (0, 0, 20, 10), periodic_x=True)
    a.produce([[0.3, 5.0]], [[1.0, 0.5]], dt=0.05, step_time=2.0)      # at the seam
    b.produce([[10.3, 5.0]], [[1.0, 0.5]], dt=0.05, step_time=2.0)     # 40 cells on
    assert np.allclose(np.roll(b.field64(), -40, axis=1), a.field64(), rtol=0, atol=1e-12)
    ga = a.gradient_at([[0.05, 5.3]])[0]
    gb = b.gradient_at([[10.05, 5.3]])[0]
    assert np.allclose(ga, gb, rtol=1e-9, atol=1e-12)


def test_stride_keeps_the_mass_and_the_shape():
    """stride k: every k-th step with weight k dt (staggered by id). Same mass per pass
    (to 1e-5: the grid sum of one stamp depends a little on where in its cell the walker
    stands), same field to 3 % for stamps 0.27 m apart
    with a 1 m footprint (docs/trails.md has the table for other cases)."""
    def lay(k):
        tf = TrailField(TrailParams(q=1.0, T=1e6, resolution=0.25, sigma=1.0, cutoff=5.0,
                                    stride=k), (0, 0, 60, 20))
        for m in range(448):                 # 30 m; 112 stamps each at stride 4
            tf.produce([[15 + 1.34 * 0.05 * m, 10.0], [45 - 1.34 * 0.05 * m, 9.0]],
                       [[1.34, 0], [-1.34, 0]], dt=0.05, step_time=2.0,
                       ids=[0, 1], step_index=m)
        return tf.field64()
    f1, f4 = lay(1), lay(4)
    assert f4.sum() == pytest.approx(f1.sum(), rel=1e-5)
    assert np.max(np.abs(f4 - f1)) < 0.03 * np.max(np.abs(f1))


# --------------------------------------------------------------------------- occupancy
def test_occupancy_mapping_is_fixed_and_never_unknown():
    tp = TrailParams(enabled=True, q=0.1, T=50.0, resolution=0.25)
    assert tp.reference == pytest.approx(0.1 * 50 * 2.1)
    tf = TrailField(tp, (0, 0, 10, 8))
    tf.produce([[3.0, 2.0]], [[1.0, 0.0]], dt=1.0, step_time=2.0)
    occ1 = tf.to_occupancy()
    f1 = tf.field64()
    assert occ1.dtype == np.int8 and occ1.shape == tf.shape == (32, 40)
    assert occ1.min() >= 0 and occ1.max() <= 100
    want = np.rint(100 * np.clip(-f1 / tp.reference, 0, 1)).astype(np.int8)
    assert np.array_equal(occ1, want)
    # another frame: the field has decayed, been folded, and got a deep pit elsewhere;
    # a cell with the same V_tr maps to the same value (no per-frame rescale)
    cell = np.unravel_index(np.argmin(f1), f1.shape)
    tf.decay(20.0)
    tf.renormalise()
    for _ in range(60):                                # 60 s standing at a cell centre:
        tf.produce([[8.125, 6.125]], [[0.0, 0.0]], dt=1.0, step_time=2.0)   # > q T V0
    tf.raw[cell] = f1[cell]                           # same V_tr at that cell again
    occ2 = tf.to_occupancy()
    assert occ2[cell] == occ1[cell] > 0
    assert occ2.max() == 100                          # the pit saturates, nothing else moves
    # row 0 is the bottom: the print at y = 2 m sits in the rows below y = 4 m
    rows = np.nonzero(occ1.any(axis=1))[0]
    assert rows.max() * 0.25 < 4.0
    assert tf.field().dtype == np.float32 and tf.origin == (0.0, 0.0)
    # q = 0 and no explicit reference: nothing is produced, everything maps to 0
    assert not TrailField(TrailParams(q=0.0), (0, 0, 5, 5)).to_occupancy().any()
    with pytest.raises(ValueError, match="reference"):
        tf.to_occupancy(reference=0.0)


def test_usage_counter_and_clear():
    sim = _standing_sim(5.1, 5.1)
    tf = TrailField.for_sim(sim, TrailParams(enabled=True, q=0.1))
    sim.step(40)
    r, c = int(5.1 // 0.25), int(5.1 // 0.25)
    assert tf.usage[r, c] == 40 and tf.usage.sum() == 40
    tf.clear()
    assert not tf.usage.any() and not tf.field64().any() and tf.scale == 1.0


def test_bad_input_is_refused_with_a_clear_message():
    with pytest.raises(ValueError, match="params: expected a TrailParams"):
        TrailField({"q": 1}, (0, 0, 1, 1))
    with pytest.raises(ValueError, match="bounds"):
        TrailField(TrailParams(), (0, 0, -1, 1))
    tf = TrailField(TrailParams(q=1.0), (0, 0, 5, 5))
    with pytest.raises(ValueError, match="finite"):
        tf.produce([[1.0, np.nan]], [[0.0, 0.0]])
    with pytest.raises(ValueError, match="stride: expected an integer"):
        TrailParams(stride=2.5)
    with pytest.raises(ValueError, match="resolution: expected a divisor"):
        TrailField(TrailParams(resolution=0.3), (0, 0, 10, 5), periodic_x=True)


# --------------------------------------------------------------------------- q too large
def _head_on(depth_passes, q=0.02):
    """Two walkers head-on, 0.3 m apart sideways, on open ground with a trail along the
    middle laid by ``depth_passes`` earlier walkers. Returns their closest approach."""
    tp = TrailParams(enabled=True, q=q, T=1e6, resolution=0.25)
    bounds = (0, 0, 20, 10)
    sim = Simulation(bounds, seed=0, parallel=False)
    de, dw = sim.add_destination(direction=(1, 0)), sim.add_destination(direction=(-1, 0))
    sim.add_walkers([[2.0, 5.15]], sim.add_route([de]), v0=1.3, vel=[[1.3, 0]])
    sim.add_walkers([[18.0, 4.85]], sim.add_route([dw]), v0=1.3, vel=[[-1.3, 0]])
    tf = TrailField(tp, bounds)
    if depth_passes:
        _lay_trail(tf, 5.0, passes=depth_passes)
    tf.attach(sim)
    dmin = np.inf
    for _ in range(300):
        sim.step()
        p = sim.state.pos
        dmin = min(dmin, float(np.hypot(*(p[0] - p[1]))))
    return dmin


def test_strong_trails_overwhelm_the_repulsion():
    """The paper's 'q too large': with a weak trail two walkers meeting head-on still
    keep apart (closest approach > 0.4 m, two body radii); on a deep trail (10x the
    depth) the trail's pull beats the repulsion and they collide (closest approach
    below one body radius 0.2 m)."""
    weak = _head_on(depth_passes=1)
    strong = _head_on(depth_passes=10, q=0.2)
    assert weak > 0.4
    assert strong < ws_rec.CONTACT


# --------------------------------------------------------------------------- network
def _synthetic(segs, shape, res, sigma=0.3):
    """-exp(-d/sigma) of the distance d to the nearest segment (a trail network)."""
    H, W = shape
    xs = (np.arange(W) + 0.5) * res
    ys = (np.arange(H) + 0.5) * res
    X, Y = np.meshgrid(xs, ys)
    P = np.column_stack([X.ravel(), Y.ravel()])
    d = np.full(len(P), np.inf)
    for x0, y0, x1, y1 in np.asarray(segs, float).reshape(-1, 4):
        a, b = np.array([x0, y0]), np.array([x1, y1])
        t = np.clip((P - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        d = np.minimum(d, np.hypot(*(P - (a + t[:, None] * (b - a))).T))
    return -np.exp(-d / sigma).reshape(H, W)


@pytest.mark.parametrize("kind,which", [("line", "direct"), ("triangle", "direct"),
                                        ("triangle", "minimal"), ("square", "direct"),
                                        ("square", "minimal")])
@pytest.mark.parametrize("sigma", [0.3, 1.0])
def test_network_length_of_known_networks(kind, which, sigma):
    """Thresholded at 1/4 of the depth, thinned, traced: a straight line, the triangle's
    3 sides, the Steiner star, the square's 6 lines and its Steiner tree, all measured
    to 2 % (digital lines: SUBSAMPLE; ends: the clip disks)."""
    res = 0.25
    if kind == "line":
        e = np.array([[4.0, 5.0], [24.0, 9.0]])
        segs = e.reshape(1, 4)
        shape = (56, 112)
    else:
        e = ws_geo.entry_points(kind, 20.0, 5.0)
        segs = ws_geo.direct_segments(e) if which == "direct" else ws_geo.steiner_segments(e)
        hi = e.max(0) + 5
        shape = (int(hi[1] / res), int(hi[0] / res))
    f = _synthetic(segs, shape, res, sigma)
    got = ws_net.network_length(f, (0.0, 0.0), res, 0.25, e)["length"]
    want = ws_geo.clipped_length(segs, e, ws_net.CLIP_RADIUS)
    assert got == pytest.approx(want, rel=0.02)


def test_reference_lengths():
    a = 20.0
    assert ws_geo.reference_length("triangle", a, "direct") == pytest.approx(60.0)
    assert ws_geo.reference_length("square", a, "minimal") == pytest.approx((1 + 3 ** 0.5) * a)
    for kind in ws_geo.KINDS:
        e = ws_geo.entry_points(kind, a)
        for which, segs in (("direct", ws_geo.direct_segments(e)),
                            ("minimal", ws_geo.steiner_segments(e))):
            L = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]).sum()
            assert L == pytest.approx(ws_geo.reference_length(kind, a, which), rel=1e-12)


# --------------------------------------------------------------------------- way systems
SHORT = dict(a=20.0, T=200.0, duration=1200.0)   # short version of config/triangle.yaml


def _short_run(q, seed):
    sc = ws_sc.way_system_scenario("triangle", q=q, seed=seed, **SHORT)
    out = ws_run.run_trail_scenario(sc)
    out.pop("run")
    return out


def test_way_system_moves_from_direct_toward_minimal_as_q_grows():
    """Triangle of side 20 m, T = 200 s, 1200 s, seeds 1 and 2. With weak trails
    (q = 0.002, trail force scale 0.45 m/s^2) the network is the direct one; with
    q = 0.018 (4 m/s^2, below the collapse, which starts at 0.024 for seed 1 since the
    force is the exact gradient of the footprints: it pulls harder into a trail's ridge
    than the central differences did) the junctions move in from the corners and the
    network is shorter, still longer than the Steiner star.
    Thresholds: the measured direct network is up to 15 % longer than 3 straight lines
    (its skeleton closes the loop round each corner where one entry's fans merge;
    measured lambda 1.14, 1.08, 1.06 for seeds 1-3); the weak-to-strong drop in lambda
    was 0.15, 0.07, 0.08 for seeds 1-3, so it must be at least 0.05 here."""
    for seed in (1, 2):
        weak, strong = _short_run(0.002, seed), _short_run(0.018, seed)
        assert weak["collapsed_at_s"] is None and strong["collapsed_at_s"] is None
        Ld, Lm = weak["direct_m"], weak["minimal_m"]
        assert Lm < strong["network_length_m"] < weak["network_length_m"] <= 1.15 * Ld
        assert strong["lambda"] <= weak["lambda"] - 0.05
        assert 0.0 < strong["lambda"]
        # the share of walker steps on trail cells rises as the trails form
        share = [s for _, s in strong["on_trail_share"]]
        assert share[0] < 0.5 < share[2]


def test_too_large_q_collapses_the_crowd():
    """q = 0.064 (trail force scale 14 m/s^2): walkers meeting in the junctions cannot
    leave the pits they dig; the crowd piles up (more than COLLAPSE_FACTOR x the free-flow
    number) and walkers overlap: > 100x the contact time per walker of q = 0.002."""
    big, weak = _short_run(0.064, 1), _short_run(0.002, 1)
    assert big["collapsed_at_s"] is not None and big["collapsed_at_s"] < SHORT["duration"]
    assert big["contacts_per_walker_s"] > 100 * max(weak["contacts_per_walker_s"], 1e-4)


def test_bundled_scenarios_load_run_and_draw(tmp_path):
    """config/triangle.yaml and square.yaml load, run (30 s here) and give a picture."""
    root = Path(__file__).resolve().parents[1] / "config"
    for kind in ws_geo.KINDS:
        out = ws_run.run_trail_scenario(str(root / f"{kind}.yaml"), duration=30.0,
                                    picture=str(tmp_path / f"{kind}.png"))
        assert out["kind"] == kind and out["walkers_total"] > 0
        # the CLI's call: trail_metrics(scenario, sim, trail) of any run
        tr = out["run"]
        m = ws_run.trail_metrics(tr.scenario, tr.sim, tr.trail)
        assert m["direct_m"] > m["minimal_m"] > 0 and "network_length_m" in m
        png = (tmp_path / f"{kind}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
        # the file is what write_way_yaml makes of the defaults
        again = ws_sc.write_way_yaml(kind, str(tmp_path / f"{kind}.yaml"))
        assert Path(again).read_text() == (root / f"{kind}.yaml").read_text()


def _detour_share(trail_passes: int, seed: int = 0) -> float:
    """T3 of docs/physics.md, Validation: a 2 x 1 m pillar in the way of 40 walkers (start y uniform in
    5.4..6.6, pillar 5.5..6.5); share that pass it above. With ``trail_passes`` > 0 a trail
    laid by that many earlier walkers bends over the pillar's top side."""
    bounds = (0, 0, 30, 12)
    sim = Simulation(bounds, obstacles=[[[14, 5.5], [16, 5.5], [16, 6.5], [14, 6.5]]],
                     seed=seed, parallel=False)
    route = sim.add_route([sim.add_destination(area=Area.rect(28, 0.5, 29.5, 11.5),
                                               radius=0.3)])
    tp = TrailParams(enabled=True, q=0.0, T=1e6)        # no new prints: the laid trail only
    tf = TrailField(tp, bounds)
    if trail_passes:
        layer = TrailField(tp.replace(q=0.02), bounds)
        xs = np.arange(1, 29, 1.34 * 0.05)
        ys = 6 + 1.3 * np.exp(-((xs - 15) / 4) ** 2)
        vy = np.gradient(ys, xs) * 1.34
        for _ in range(trail_passes):
            for m, x in enumerate(xs):
                layer.produce([[x, ys[m]]], [[1.34, vy[m]]], dt=0.05, step_time=2.0,
                              step_index=m)
        tf.copy_field(layer)
    tf.attach(sim)
    crossed = {}

    def at_pillar(s):
        st = s.state
        for i, x, y in zip(st.id, st.pos[:, 0], st.pos[:, 1]):
            if i not in crossed and x >= 15.0:
                crossed[i] = y
    sim.post_step.append(at_pillar)
    rng = np.random.default_rng(seed)
    for _ in range(40):
        sim.add_walkers([[2.0, rng.uniform(5.4, 6.6)]], route, v0=1.3)
        sim.step(40)
    sim.step(400)
    assert len(crossed) == 40
    return float(np.mean(np.array(list(crossed.values())) > 6.0))


def test_walkers_prefer_the_detour_with_a_trail():
    """T3: without a trail the two detours round a pillar are taken about equally (the
    route field splits the starts at y = 6: 0.5 +- 0.15 for 40 walkers, pilot 0.60); with
    a trail of 20 passes (q = 0.02) over the top, >= 75 % go over the top (pilot 0.875)."""
    plain = _detour_share(0)
    trailed = _detour_share(20)
    assert 0.35 <= plain <= 0.65
    assert trailed >= 0.75 and trailed >= plain + 0.15


# --------------------------------------------------------------------------- direction
def test_direction_coupling_with_zero_attractiveness_is_the_plain_model_bit_for_bit():
    """coupling='direction' with kappa = 0 (and trails produced, q > 0) leaves the crowd
    exactly as without trails: no trail force, no turn. kappa > 0 changes it (the hook
    is live)."""
    tp = TrailParams(enabled=True, q=0.05, coupling="direction", visibility=2.0,
                     view_interval=0.0)
    plain, k0, k1 = _crowd(), _crowd(), _crowd()
    t0 = TrailField.for_sim(k0, tp.replace(attractiveness=0.0))
    TrailField.for_sim(k1, tp.replace(attractiveness=50.0))
    _step_all(150, plain, k0, k1)
    assert np.array_equal(plain.state.pos, k0.state.pos)
    assert np.array_equal(plain.state.vel, k0.state.vel)
    assert t0.field64().min() < 0.0                   # trails were produced all along
    assert np.max(np.abs(plain.state.pos - k1.state.pos)) > 1e-3


def test_walker_beside_a_trail_turns_toward_it_in_direction_mode():
    """A walker 1.5 m beside a straight trail, heading along it: in direction mode its
    desired direction turns toward the trail by atan(kappa |grad G_vis|), the gradient
    checked against a direct sum of the visibility convolution; no trail force acts. In
    force mode the desired direction is the plain one."""
    kappa = 100.0
    tp = TrailParams(enabled=True, q=0.02, T=100.0, resolution=0.25, sigma=0.3,
                     visibility=2.0, view_interval=0.0, coupling="direction",
                     attractiveness=kappa)
    bounds = (0, 0, 20, 10)

    def walker_sim():
        sim = Simulation(bounds, seed=0, parallel=False)
        d = sim.add_destination(direction=(1, 0))
        sim.add_walkers([[10.0, 6.5]], sim.add_route([d]), v0=1.3, vel=[[1.3, 0.0]])
        return sim

    sim, plain = walker_sim(), walker_sim()
    tf = TrailField.for_sim(sim, tp)
    _lay_trail(tf, y=5.0, passes=10)                   # (no step: nothing else is stamped)
    e = sim.desired_directions()[0]
    assert e[1] < -0.05 and e[0] > 0.0                 # turned toward the trail (y = 5)
    assert math.hypot(*e) == pytest.approx(1.0, abs=1e-12)
    # G_vis gradient by a direct sum: G = -V_tr/(q T V0), kernel exp(-d/sigma_vis)
    xs, ys = tf.cell_centres()
    X, Y = np.meshgrid(xs, ys)
    G = -tf.field64() / (0.02 * 100.0 * 2.1)

    off = np.arange(-40, 41) * 0.25                    # the kernel's offsets, 5 sigma_vis
    norm = np.exp(-np.hypot(off[:, None], off[None, :]) / 2.0).sum()

    def gvis(x, y):                                    # at cell centres (x, y)
        d = np.hypot(X - x, Y - y)
        w = np.where((np.abs(X - x) < 10.01) & (np.abs(Y - y) < 10.01), np.exp(-d / 2.0), 0)
        return float((w * G).sum() / norm)
    # the walker's cell row 25 (y = 6.375) and 26 (6.625), column 40 (x = 10.125)
    h = 0.25
    gy = 0.25 * sum((gvis(xc, yc + h) - gvis(xc, yc - h)) / (2 * h)
                    for xc in (9.875, 10.125) for yc in (6.375, 6.625))
    assert gy < 0
    # the turn: tan(angle) = kappa dG_vis/dy (the along-trail gradient is ~0 mid-trail);
    # 2 % covers the bilinear interpolation between the four cell-centre gradients
    assert math.atan2(e[1], e[0]) == pytest.approx(math.atan(kappa * gy), rel=0.02)
    assert math.degrees(math.atan2(e[1], e[0])) < -10.0
    # no trail force in direction mode: the acceleration is the plain one
    edes = sim.desired_directions()
    assert np.array_equal(sim.compute_accelerations(edes),
                          plain.compute_accelerations(edes.copy()))
    # force mode: the desired direction is untouched
    tf.set_params(tp.replace(coupling="force"))
    assert np.array_equal(sim.desired_directions(), plain.desired_directions())


def test_visibility_smoothing_keeps_mass_and_wraps_periodic_worlds():
    """The FFT convolution equals the kernel placed by hand: a single cell spreads into
    the normalised kernel (sum 1 inside the grid), a uniform field stays uniform away
    from the edges, and a periodic grid wraps the kernel across the seam."""
    g = np.zeros((41, 41))
    g[20, 20] = 1.0
    k = trail_visibility.visibility_kernel(0.5, 1.0)
    out = trail_visibility.smooth_visibility(g, 0.5, 1.0)
    R = k.shape[0] // 2
    assert np.allclose(out[20 - R:21 + R, 20 - R:21 + R], k, atol=1e-14)
    assert out.sum() == pytest.approx(1.0, abs=1e-12)
    u = trail_visibility.smooth_visibility(np.ones((60, 60)), 0.5, 1.0)
    assert np.allclose(u[R:-R, R:-R], 1.0, atol=1e-12)
    gp = np.zeros((41, 40))
    gp[20, 0] = 1.0
    op = trail_visibility.smooth_visibility(gp, 0.5, 1.0, periodic_x=True)
    assert op[20, 39] == pytest.approx(op[20, 1], rel=1e-12) and op[20, 39] > 0
    assert op.sum() == pytest.approx(1.0, abs=1e-12)


def test_direction_coupling_moves_the_way_system_to_the_minimal_one():
    """Triangle of side 20 m, T = 200 s, 800 s, direction coupling (sideways): without
    attractiveness the network is the direct one, with kappa = 200 m it is the Steiner
    star (docs/trails.md). Pilot, seeds 1-4 / 1-3: lambda 1.11-1.20 at kappa = 0,
    -0.11..0.015 at kappa = 200; so kappa = 0 must give > 0.9 and kappa = 200 < 0.4,
    a drop of at least 0.6 (the measured drop is >= 1.1)."""
    for seed in (1, 2):
        lam = {}
        for k in (0.0, 200.0):
            sc = ws_sc.way_system_scenario("triangle", a=20.0, T=200.0, duration=800.0,
                                        seed=seed, coupling="direction",
                                        attractiveness=k, sideways=True)
            out = ws_run.run_trail_scenario(sc)
            assert out["collapsed_at_s"] is None
            lam[k] = out["lambda"]
        assert lam[0.0] > 0.9 and lam[200.0] < 0.4
        assert lam[200.0] <= lam[0.0] - 0.6
