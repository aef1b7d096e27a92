"""Options of the social force model: the ellipse's axis (Eq7), the force next to the
focal segment (the limit b -> 0), and the fluctuations of Eq1."""
from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest

from ped_sim_ros.core import Simulation, SocialForceParams
from ped_sim_ros.core import forces

V0, SIGMA = 2.1, 0.3


def b_decimal(rx, ry, sx, sy) -> float:
    """b of Eq7 in 60-digit decimal arithmetic, straight from the formula."""
    getcontext().prec = 60
    rx, ry, sx, sy = (Decimal(float(v)) for v in (rx, ry, sx, sy))
    a = (rx * rx + ry * ry).sqrt() + ((rx - sx) ** 2 + (ry - sy) ** 2).sqrt()
    return float((a * a - (sx * sx + sy * sy)).sqrt() / 2)


# --------------------------------------------------------------------------- b -> 0
def test_b_is_exact_next_to_the_focal_segment():
    """At 1e-3 .. 1e-12 m from the focal segment (any direction of s) b agrees with the
    60-digit formula to 1e-9 relative; the plain formula A^2 - s^2 loses everything
    below ~1e-8 m (cancellation), which is what the old clamp hid."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        th = rng.uniform(0, 2 * math.pi)
        S = rng.uniform(0.3, 3.0)
        u = rng.uniform(0.05, 0.95) * S
        h = 10.0 ** rng.uniform(-12, -3) * rng.choice([-1, 1])
        c, s = math.cos(th), math.sin(th)
        rx, ry = u * c - h * s, u * s + h * c
        assert forces.ellipse_b(rx, ry, S * c, S * s) == pytest.approx(
            b_decimal(rx, ry, S * c, S * s), rel=1e-9)


@pytest.mark.parametrize("h", [1e-3, 1e-5, 1e-6, 1e-8])
@pytest.mark.parametrize("frac", [0.1, 0.5, 0.8])
def test_force_near_the_focal_segment_tends_to_its_limit(h, frac):
    """The force at lateral distance h from the focal segment, at a fraction frac of its
    length, is (V0/sigma) e^{-b/sigma} |s| / (2 sqrt(u (|s| - u))) across the segment
    as h -> 0 (forces.focal_limit; 2b = |s| h / sqrt(u(|s| - u)) + O(h^3)). The
    relative difference is b/sigma to first order (from e^{-b/sigma}, b = h times the
    limit slope) plus O(h^2 / (u (|s| - u))) from the gradient: bounded by 1.2 times
    the first plus ten times the second. The
    clamp at b = 1e-4 m used to give 0.07 m/s^2 at h = 1e-6 m, frac 0.5, where the
    limit is 7.0 m/s^2."""
    S, th = 2.7, 0.4
    c, s = math.cos(th), math.sin(th)
    u = frac * S
    rx, ry = u * c - h * s, u * s + h * c
    b, fx, fy = forces.pair_force(rx, ry, S * c, S * s, V0, SIGMA)
    slope = forces.focal_limit(u, S)
    limit = V0 / SIGMA * slope
    # + 1e-7: rounding of e1 + e2 (1e-16) times A / 4b is ~1e-8 relative at h = 1e-8 m
    tol = 1.2 * h * slope / SIGMA + 10 * h * h / (u * (S - u)) + 1e-7
    assert math.hypot(fx, fy) == pytest.approx(limit, rel=tol)
    # across the segment, away from it (the side of r); the part along it is O(h / u)
    assert -fx * s + fy * c > 0
    assert abs(fx * c + fy * s) < 2 * h / min(u, S - u) * limit + 1e-7 * limit


def test_pair_kernel_uses_the_same_limit():
    """The vectorised pair loop of the simulation (not only the scalar law): walker a
    1e-6 m beside the middle of b's focal segment feels 7.0 m/s^2 (V0/sigma times
    |s| / (2 sqrt(u (|s| - u))) = 1 at the middle)."""
    p = SocialForceParams.preset("hm95", step_time=2.0, c=1.0,   # c = 1: no perception
                                 ellipse_axis="velocity")       # weight; V0/sigma = 7
    sim = Simulation((-10, -10, 10, 10), params=p, seed=0, parallel=False)
    route_a = sim.add_route([sim.add_destination(direction=(0, 1))])
    route_b = sim.add_route([sim.add_destination(direction=(1, 0))])
    sim.add_walkers([[1.0, 1e-6]], route_a, v0=0.0, vel=[[0.0, 0.0]])
    sim.add_walkers([[0.0, 0.0]], route_b, v0=1.0, vel=[[1.0, 0.0]])   # s = (2, 0)
    acc = sim.compute_accelerations()
    assert acc[0, 1] == pytest.approx(7.0, rel=1e-5)
    assert abs(acc[0, 0]) < 1e-4


# --------------------------------------------------------------------------- axis
def test_ellipse_axis_is_validated():
    assert SocialForceParams().ellipse_axis == "velocity"
    assert SocialForceParams(ellipse_axis="desired").ellipse_axis == "desired"
    with pytest.raises(ValueError, match="ellipse_axis: expected one of 'velocity', "
                                         "'desired', got 'sideways'"):
        SocialForceParams(ellipse_axis="sideways")


@pytest.mark.parametrize("axis", ["velocity", "desired"])
def test_ellipse_axis_in_the_kernel(axis):
    """Beta walks north-east but wants to go east. With ``velocity`` its ellipse points
    along its velocity, with ``desired`` along |v| e_beta (Eq7 as written): the force
    on alpha is the pair law with that step, s = u * step_time."""
    p = SocialForceParams(step_time=1.0, c=1.0, ellipse_axis=axis)
    sim = Simulation((-10, -10, 10, 10), params=p, seed=0, parallel=False)
    ra = sim.add_route([sim.add_destination(direction=(0, 1))])
    rb = sim.add_route([sim.add_destination(direction=(1, 0))])
    vb = np.array([0.8, 0.6])                             # |v| = 1, heading 37 degrees
    sim.add_walkers([[1.2, 0.5]], ra, v0=0.0, vel=[[0.0, 0.0]])
    sim.add_walkers([[0.0, 0.0]], rb, v0=1.0, vel=[vb])
    acc = sim.compute_accelerations()
    e_b = np.array([1.0, 0.0])
    u = vb if axis == "velocity" else np.hypot(*vb) * e_b
    _, fx, fy = forces.pair_force(1.2, 0.5, u[0], u[1], p.V0, p.sigma)
    assert acc[0] == pytest.approx([fx, fy], rel=1e-9)
    other = np.hypot(*vb) * e_b if axis == "velocity" else vb
    _, gx, gy = forces.pair_force(1.2, 0.5, other[0], other[1], p.V0, p.sigma)
    assert math.hypot(fx - gx, fy - gy) > 0.1 * math.hypot(fx, fy)   # the axes differ


def test_ellipse_axis_from_a_scenario_file(tmp_path):
    from ped_sim_ros.scenario import load_scenario
    f = tmp_path / "s.yaml"
    f.write_text("world: {bounds: [0, 0, 10, 10]}\nsocial_force: {ellipse_axis: desired}\n"
                 "flows: [{source: {rect: [1, 1, 2, 2]}, goals: [{point: [8, 8]}], "
                 "initial: 1}]\n")
    assert load_scenario(f).social_force.ellipse_axis == "desired"
    f.write_text(f.read_text().replace("desired", "forward"))
    with pytest.raises(Exception, match="social_force.ellipse_axis: expected one of"):
        load_scenario(f)


# --------------------------------------------------------------------------- Eq1 noise
def head_on(noise: float, seed: int, T: float = 30.0, params=None):
    """Two walkers 10 m apart walking exactly at each other (same line, same speed),
    with the defaults (or ``params``) and fluctuations ``noise``. Returns (time at which
    they have passed, closest distance); time None if not."""
    p = (params or SocialForceParams()).replace(noise=noise)
    sim = Simulation((-20, -10, 20, 10), params=p, seed=seed, parallel=False)
    de = sim.add_route([sim.add_destination(direction=(1, 0))])
    dw = sim.add_route([sim.add_destination(direction=(-1, 0))])
    sim.add_walkers([[-5.0, 0.0]], de, v0=1.34, vel=[[1.34, 0.0]])
    sim.add_walkers([[5.0, 0.0]], dw, v0=1.34, vel=[[-1.34, 0.0]])
    closest = math.inf
    for _ in range(int(round(T / p.dt))):
        sim.step(1)
        x = sim.state.pos
        closest = min(closest, math.hypot(*(x[0] - x[1])))
        if x[0, 0] > x[1, 0] + 1.0:            # east walker 1 m past the west walker
            return sim.time, closest
    return None, closest


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_head_on_pair_passes_with_the_default_fluctuations(seed):
    """With the default fluctuation strength the pair passes: without interaction they
    would be 1 m past each other after 11 m / 2.68 m/s = 4.1 s; we allow 10 s (the
    dodge costs ~0.3 s in the runs measured: 4.3-4.4 s for seeds 0-4 with the package
    defaults, 4.2-4.5 s with the [HM95] values). They keep apart while passing:
    closest centre distance > 0.2 m (measured 0.47-0.54 m)."""
    assert SocialForceParams().noise > 0
    t, closest = head_on(SocialForceParams().noise, seed)
    assert t is not None and t < 10.0, (t, closest)
    assert closest > 0.2


def test_head_on_pair_deadlocks_without_fluctuations():
    """The control: with no fluctuations the exact symmetry is never broken; the two
    stand still face to face for ever (30 s here): 0.34 m apart with the package
    defaults, 0.29 m with the [HM95] values, as issue 14 reports."""
    t, closest = head_on(0.0, 0)
    assert t is None and closest == pytest.approx(0.34, abs=0.02)
    t, closest = head_on(0.0, 0, params=SocialForceParams.preset("hm95"))
    assert t is None and closest == pytest.approx(0.29, abs=0.02)
