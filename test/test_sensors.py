"""Simulated lidar and people detector (core/laser.py, core/people.py, core/sensors.py):
analytic ranges, REP 117, noise statistics, walls and walkers that hide walkers, and
agreement with brute force."""
import json
import math

import numpy as np
import pytest

from ped_sim_ros.core.laser import LaserScanner, LaserSpec
from ped_sim_ros.core.people import PeopleDetector, PeopleSpec, visible_walkers
from ped_sim_ros.core.sensors import sensor_pose

WALL = np.array([[4.0, -3.0, 4.0, 3.0]])       # a wall across the x axis at x = 4


def scanner(**kw):
    kw.setdefault("noise_std", 0.0)
    return LaserScanner(LaserSpec(**kw), np.random.default_rng(1))


def line_distance(o, th, a, b):
    """Distance along the ray (o, th) to the infinite line through a and b (textbook)."""
    d = np.array([math.cos(th), math.sin(th)])
    n = np.array([-(b[1] - a[1]), b[0] - a[0]])
    den = n @ d
    return (n @ (np.asarray(a) - o)) / den if den != 0 else math.inf


# ------------------------------------------------------------------ analytic ranges
@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (0.3, -0.7, 0.25), (-1.2, 2.1, -2.9)])
def test_range_to_a_wall_is_the_analytic_distance(pose):
    """Every beam that meets the wall x = 4 (within its ends and range) reads the
    distance to the line, (4 - x) / cos(theta), to 1e-9 without noise."""
    sc = scanner(range_max=20.0)
    ranges, hits = sc.scan(pose, WALL, np.zeros((0, 2)))
    o = np.array(pose[:2])
    checked = 0
    for a, r, h in zip(sc.spec.beam_angles(), ranges, hits):
        th = pose[2] + a
        t = line_distance(o, th, (4.0, -3.0), (4.0, 3.0))
        y = o[1] + t * math.sin(th)
        if 0 < t <= 20.0 and -3.0 + 1e-6 < y < 3.0 - 1e-6:
            assert abs(r - t) < 1e-9 and h == -1
            checked += 1
        elif not (0 < t <= 20.0 and -3.0 - 1e-6 <= y <= 3.0 + 1e-6):
            assert r == math.inf and h == -2     # REP 117: no return is +inf
    assert checked > 20


def test_range_to_a_walker_is_the_analytic_distance():
    """A walker body (circle r = 0.2 m at (3, 1)): each beam that meets it reads
    w.d - sqrt(r^2 - h^2) (textbook ray-circle), to 1e-9; the others read +inf."""
    sc = scanner(body_radius=0.2)
    c = np.array([3.0, 1.0])
    ranges, hits = sc.scan((0.0, 0.0, 0.0), None, c[None, :])
    hit_beams = 0
    for a, r, h in zip(sc.spec.beam_angles(), ranges, hits):
        d = np.array([math.cos(a), math.sin(a)])
        tc = c @ d
        h2 = c @ c - tc * tc
        if tc > 0 and h2 < 0.2 ** 2 - 1e-12:
            assert abs(r - (tc - math.sqrt(0.2 ** 2 - h2))) < 1e-9 and h == 0
            hit_beams += 1
        elif tc <= 0 or h2 > 0.2 ** 2 + 1e-12:
            assert r == math.inf and h == -2
    # the body subtends 2 asin(0.2 / sqrt(10)) = 7.25 deg = 14.5 beams of 0.5 deg
    assert 13 <= hit_beams <= 16


def test_legs_are_two_circles_beside_the_heading():
    """With legs, a walker 3 m ahead walking away from the sensor (+y) shows two leg
    circles (r 0.06 m at +-0.1 m across its heading, i.e. x = +-0.1 m); the beam at its
    centre passes between them. Seen from the side, one leg hides the other."""
    sc = scanner(legs=True, angle_increment=math.radians(0.1), angle_min=math.radians(80),
                 angle_max=math.radians(100))
    pos = np.array([[0.0, 3.0]])
    ranges, hits = sc.scan((0.0, 0.0, 0.0), None, pos, np.array([[0.0, 1.3]]))
    a = sc.spec.beam_angles()
    centre = int(np.argmin(np.abs(a - math.pi / 2)))
    assert ranges[centre] == math.inf
    legs = [np.array([-0.1, 3.0]), np.array([0.1, 3.0])]
    for lg in legs:
        for i, ang in enumerate(a):
            d = np.array([math.cos(ang), math.sin(ang)])
            tc = lg @ d
            h2 = lg @ lg - tc * tc
            if h2 < 0.06 ** 2 - 1e-12:
                assert abs(ranges[i] - (tc - math.sqrt(0.06 ** 2 - h2))) < 1e-9
                assert hits[i] == 0
    # two separate runs of hit beams
    on = (hits == 0).astype(int)
    assert np.sum(np.diff(on) == 1) == 2
    # from the side (walking along +x), the legs are one behind the other: one run
    _, hits = sc.scan((0.0, 0.0, 0.0), None, pos, np.array([[1.3, 0.0]]))
    assert np.sum(np.diff((hits == 0).astype(int)) == 1) == 1


# ------------------------------------------------------------------ REP 117, noise
def test_no_return_is_inf_too_close_is_minus_inf_and_never_nan():
    sc = LaserScanner(LaserSpec(range_min=0.5, range_max=5.0, noise_std=0.05),
                      np.random.default_rng(3))
    # a walker 0.4 m ahead (surface 0.2 m: nearer than range_min), open space elsewhere
    ranges, hits = sc.scan((0.0, 0.0, 0.0), None, np.array([[0.4, 0.0]]))
    a = sc.spec.beam_angles()
    assert ranges[np.argmin(np.abs(a))] == -math.inf
    assert ranges[np.argmin(np.abs(a - math.pi / 2))] == math.inf
    assert not np.any(np.isnan(ranges))
    rng = np.random.default_rng(0)
    pos = rng.uniform(-6, 6, (300, 2))
    segs = rng.uniform(-6, 6, (40, 4))
    for _ in range(10):
        r, _ = sc.scan((rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-4, 4)), segs, pos)
        assert not np.any(np.isnan(r))
        fin = r[np.isfinite(r)]
        assert np.all((fin >= 0.5) & (fin <= 5.0))


def test_noise_has_the_configured_sigma_and_is_seeded():
    """Range noise over 20 scans x 720 beams of a square room (all ranges 5-7.1 m, far
    from range_min/max so nothing is clipped): the sample standard deviation of
    measured - true is within 3 % of sigma and the mean within 5 standard errors of 0.
    The sample sd's relative standard error is 1/sqrt(2(n-1)) = 0.59 % for n = 14,400,
    so 3 % is five of them; the mean's is sigma/sqrt(n)."""
    sigma = 0.03
    room = np.array([[-5, -5, 5, -5], [5, -5, 5, 5], [5, 5, -5, 5], [-5, 5, -5, -5]], float)
    sc = LaserScanner(LaserSpec(noise_std=sigma), np.random.default_rng(42))
    true, _ = sc.scan((0.0, 0.0, 0.3), room, None, noise=False)
    res = np.concatenate([sc.scan((0.0, 0.0, 0.3), room, None)[0] - true for _ in range(20)])
    n = len(res)
    assert n == 14_400
    assert abs(res.std(ddof=1) / sigma - 1.0) < 0.03
    assert abs(res.mean()) < 5 * sigma / math.sqrt(n)
    a = LaserScanner(LaserSpec(noise_std=sigma), np.random.default_rng(7)).scan(
        (0, 0, 0.3), room, None)[0]
    b = LaserScanner(LaserSpec(noise_std=sigma), np.random.default_rng(7)).scan(
        (0, 0, 0.3), room, None)[0]
    assert np.array_equal(a, b)


# ------------------------------------------------------------------ walls and occlusion
def test_walker_behind_a_wall_is_absent_and_present_once_the_wall_is_removed():
    pos = np.array([[6.0, 0.0], [2.0, 2.0]])    # row 0 behind the wall, row 1 in front
    vel = np.array([[-1.0, 0.0], [0.0, 1.0]])
    sc = scanner()
    _, hits = sc.scan((0.0, 0.0, 0.0), WALL, pos)
    assert 0 not in hits and 1 in hits
    assert list(visible_walkers((0.0, 0.0, 0.0), WALL, pos, vel).rows) == [1]
    _, hits = sc.scan((0.0, 0.0, 0.0), np.zeros((0, 4)), pos)
    assert 0 in hits and 1 in hits
    assert list(visible_walkers((0.0, 0.0, 0.0), np.zeros((0, 4)), pos, vel).rows) == [0, 1]


def test_a_walker_hidden_behind_another_is_occluded():
    """B at 4 m exactly behind A at 2 m: A's body (0.2 m) covers B's sight line; B is
    not seen (option on), is seen with occlusion off, and is seen again once it steps
    0.5 m aside (its sight line passes A's centre at 0.25 m > 0.2 m)."""
    pos = np.array([[2.0, 0.0], [4.0, 0.0]])
    assert list(visible_walkers((0, 0, 0), None, pos).rows) == [0]
    assert list(visible_walkers((0, 0, 0), None, pos, occlusion=False).rows) == [0, 1]
    pos[1, 1] = 0.5
    assert list(visible_walkers((0, 0, 0), None, pos).rows) == [0, 1]
    # a walker farther than B does not hide B, even on the same line
    pos = np.array([[4.0, 0.0], [6.0, 0.0]])
    assert list(visible_walkers((0, 0, 0), None, pos).rows) == [0]
    # the lidar: A's shadow (5.7 deg half angle) covers all of B (2.9 deg)
    _, hits = scanner().scan((0, 0, 0), None, np.array([[2.0, 0.0], [4.0, 0.0]]))
    assert 0 in hits and 1 not in hits


def test_range_and_field_of_view_and_sensor_frame():
    # sensor at (1, 0) facing +y: world (1, 1) is 1 m straight ahead, world +y is forward
    pos = np.array([[1.0, 1.0], [1.0, -1.0], [1.0, 12.0], [0.0, 0.0]])
    vel = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    seen = visible_walkers((1.0, 0.0, math.pi / 2), None, pos, vel, range_max=10.0,
                           fov_min=-math.pi / 2, fov_max=math.pi / 2)
    assert list(seen.rows) == [0, 3]     # behind (row 1) and beyond range (row 2) are not
    assert np.allclose(seen.xy, [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)
    assert np.allclose(seen.vxy, [[1.0, 0.0], [0.0, -1.0]], atol=1e-12)
    # a field of view that wraps through the back: (90 deg .. 270 deg)
    seen = visible_walkers((1.0, 0.0, math.pi / 2), None, pos, vel,
                           fov_min=math.pi / 2, fov_max=3 * math.pi / 2)
    assert list(seen.rows) == [1, 3]
    # mounting offset: a sensor 0.2 m ahead of a robot at (1, 1) facing +y is at (1, 1.2)
    assert np.allclose(sensor_pose((1.0, 1.0, math.pi / 2), (0.2, 0.0, 0.0)),
                       (1.0, 1.2, math.pi / 2))


# ------------------------------------------------------------------ against brute force
def brute_scan(pose, segs, pos, spec):
    """All beams x all objects, numpy: the reference the windowed kernel must match."""
    o = np.array(pose[:2])
    th = pose[2] + spec.beam_angles()
    d = np.column_stack([np.cos(th), np.sin(th)])
    best = np.full(len(th), np.inf)
    for c in pos:
        w = c - o
        tc = d @ w
        q = spec.body_radius ** 2 - (w @ w - tc ** 2)
        t = np.where((q >= 0) & (tc > 0), tc - np.sqrt(np.maximum(q, 0)), np.inf)
        if w @ w <= spec.body_radius ** 2:
            t[:] = 0.0
        best = np.minimum(best, t)
    for a0, a1, b0, b1 in segs:
        s = np.array([b0 - a0, b1 - a1])
        w = np.array([a0, a1]) - o
        den = d[:, 0] * s[1] - d[:, 1] * s[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[0] * s[1] - w[1] * s[0]) / den
            u = (w[0] * d[:, 1] - w[1] * d[:, 0]) / den
        ok = (den != 0) & (t >= 0) & (u >= -1e-12) & (u <= 1 + 1e-12)
        best = np.minimum(best, np.where(ok, t, np.inf))
    best[best > spec.range_max] = np.inf
    return best


def brute_visible(pose, segs, pos, rmax, r):
    o = np.array(pose[:2])
    out = []
    for j, p in enumerate(pos):
        dj = np.linalg.norm(p - o)
        if dj > rmax:
            continue
        blocked = False
        for a0, a1, b0, b1 in segs:
            # closed crossing test of the sight line o-p with the segment
            rr, ss = p - o, np.array([b0 - a0, b1 - a1])
            den = rr[0] * ss[1] - rr[1] * ss[0]
            if den == 0:
                continue
            w = np.array([a0, a1]) - o
            t = (w[0] * ss[1] - w[1] * ss[0]) / den
            u = (w[0] * rr[1] - w[1] * rr[0]) / den
            if -1e-12 <= t <= 1 + 1e-12 and -1e-12 <= u <= 1 + 1e-12:
                blocked = True
                break
        for k, q in enumerate(pos):
            if blocked:
                break
            if k == j or np.linalg.norm(q - o) >= dj:
                continue
            t = np.clip((q - o) @ (p - o) / ((p - o) @ (p - o)), 0, 1)
            if np.linalg.norm(o + t * (p - o) - q) < r:
                blocked = True
        if not blocked:
            out.append(j)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_windowed_kernels_equal_brute_force(seed):
    """The kernels cast each object only on the beams of its angle and test each sight
    line only against its angular bin; on random crowds and walls (dense: 0.6 /m^2
    within range, walkers touching the sensor's range limit) they must give exactly
    what casting everything against everything gives."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-8, 8, (150, 2))
    segs = np.column_stack([rng.uniform(-8, 8, (25, 2)), np.zeros((25, 2))])
    segs[:, 2:] = segs[:, :2] + rng.uniform(-3, 3, (25, 2))
    pose = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi))
    spec = LaserSpec(range_max=7.0, noise_std=0.0, range_min=0.0,
                     angle_increment=math.radians(0.37))
    r, _ = LaserScanner(spec).scan(pose, segs, pos)
    ref = brute_scan(pose, segs, pos, spec)
    assert np.array_equal(np.isinf(r), np.isinf(ref))
    fin = np.isfinite(r)
    assert fin.sum() > 100 and np.max(np.abs(r[fin] - ref[fin])) < 1e-9
    ref = brute_visible(pose, segs, pos, 7.0, 0.2)
    assert len(ref) > 3
    # the default 720 bins, and coarse bins, where every bin edge is crossed by many arcs
    for bins in (720, 7):
        assert list(visible_walkers(pose, segs, pos, range_max=7.0, bins=bins).rows) == ref


# ------------------------------------------------------------------ inputs
def test_bad_inputs_are_refused_with_the_field_named():
    with pytest.raises(ValueError, match=r"laser\.range_max"):
        LaserSpec(range_max=-1.0)
    with pytest.raises(ValueError, match=r"laser\.range_max: expected > range_min"):
        LaserSpec(range_min=5.0, range_max=4.0)
    with pytest.raises(ValueError, match=r"laser\.angle_max"):
        LaserSpec(angle_min=-4.0, angle_max=4.0)
    with pytest.raises(ValueError, match=r"laser\.noise_std"):
        LaserSpec(noise_std=float("nan"))
    with pytest.raises(ValueError, match=r"people\.fov_max"):
        PeopleSpec(fov_min=1.0, fov_max=0.5)
    with pytest.raises(ValueError, match=r"laser: pose"):
        scanner().scan((0.0, float("nan"), 0.0), None, None)
    with pytest.raises(ValueError, match=r"unknown field"):
        LaserSpec.from_dict({"range_maxx": 3.0})
    with pytest.raises(ValueError, match=r"people: n: expected 0 <= n <= 1"):
        visible_walkers((0.0, 0.0, 0.0), None, np.zeros((1, 2)), n=5)


def test_people_detector_noise_is_seeded_and_output_is_finite():
    rng = np.random.default_rng(5)
    pos = rng.uniform(-5, 5, (200, 2))
    vel = rng.normal(0, 1, (200, 2))
    det = lambda: PeopleDetector(PeopleSpec(position_noise=0.05), np.random.default_rng(9))
    a = det().detect((0.0, 0.0, 0.0), None, pos, vel)
    b = det().detect((0.0, 0.0, 0.0), None, pos, vel)
    assert np.array_equal(a.xy, b.xy) and len(a.rows) > 5
    clean = visible_walkers((0.0, 0.0, 0.0), None, pos, vel)
    assert np.array_equal(a.rows, clean.rows)
    assert 0 < np.abs(a.xy - clean.xy).max() < 0.05 * 6
    json.dumps(a.xy.tolist(), allow_nan=False)
