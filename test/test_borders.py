"""The border force (Eq4) does not depend on how an outline is drawn.

``core.borders`` decides per segment which nearest points repel (a segment's end counts
only if no segment touching it is nearer; a vertex counts once). These tests draw the
same outlines in different ways -- one polyline, separate walls, a polygon obstacle, a
wall split anywhere, a T-junction with and without a vertex at the junction -- and
compare the forces at many points, and check that plain straight walls give exactly
the sum of Eq4 over their nearest points, as before the rule existed.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from ped_sim_ros.core import Simulation, SocialForceParams
from ped_sim_ros.core import forces
from ped_sim_ros.core.space import nearest_on_segment

U0, R = 10.0, 0.2          # HM95: U(d) = U0 exp(-d/R), |f| = 50 exp(-5 d) m/s^2


def border_acc(points, walls=(), obstacles=(), bounds=(-6, -6, 6, 6)):
    """The acceleration of a standing walker (v0 = 0, no partner) at each point: the
    border force alone."""
    sim = Simulation(bounds, walls=walls, obstacles=obstacles,
                     params=SocialForceParams(step_time=0.0, U0=U0, R=R), seed=0)
    route = sim.add_route([sim.add_destination(direction=(1, 0))])
    out = []
    for p in np.asarray(points, float).reshape(-1, 2):
        sim.state.clear()
        sim.add_walkers([p], route, v0=0.0, vel=[[0.0, 0.0]])
        out.append(sim.compute_accelerations()[0].copy())
    return np.array(out)


def ring(centre, radius, k=720):
    a = np.linspace(0.0, 2 * math.pi, k, endpoint=False)
    return np.column_stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)])


SQUARE = [[0, 0], [3, 0], [3, 3], [0, 3]]


def square_drawings():
    """The outline of the square SQUARE, drawn four ways."""
    p = [list(map(float, v)) for v in SQUARE]
    return {
        "closed polyline": dict(walls=[p + [p[0]]]),
        "four walls": dict(walls=[[p[i], p[(i + 1) % 4]] for i in range(4)]),
        "two polylines": dict(walls=[[p[0], p[1], p[2]], [p[2], p[3], p[0]]]),
        "polygon obstacle": dict(obstacles=[p]),
    }


def test_room_corner_pushes_from_both_walls_however_drawn():
    """Inside a right-angled corner at (0.3, 0.3) m both walls push: (U(0.3) each) =
    (11.16, 11.16) m/s^2, for the room as one polyline and as two walls (the example of
    issue 14: one polyline used to give (0, 11.2))."""
    want = U0 / R * math.exp(-0.3 / R)
    one = border_acc([[0.3, 0.3]], walls=[[[3, 0], [0, 0], [0, 3]]])[0]
    two = border_acc([[0.3, 0.3]], walls=[[[3, 0], [0, 0]], [[0, 0], [0, 3]]])[0]
    assert one == pytest.approx([want, want], rel=1e-12)
    assert np.array_equal(one, two)


@pytest.mark.parametrize("radius", [0.15, 0.4, 1.0])
def test_square_drawn_four_ways_gives_one_force(radius):
    """Points inside and outside the square, near its corners and along its sides:
    every drawing gives the same force (to rounding: the sums may run in another
    order)."""
    pts = np.vstack([ring(c, radius, 360) for c in SQUARE] +
                    [ring((1.5, 1.5), 1.5 + radius, 360), ring((1.5, 1.5), 1.5 - radius, 360)])
    got = {name: border_acc(pts, **kw) for name, kw in square_drawings().items()}
    ref = got.pop("closed polyline")
    assert np.abs(ref).max() > 1.0          # the points do feel the walls
    for name, acc in got.items():
        assert np.abs(acc - ref).max() <= 1e-12 * np.abs(ref).max(), name


def test_convex_corner_counts_once_and_is_continuous():
    """Outside a pillar's corner the vertex pushes once: on the diagonal the force is
    U(d) along the diagonal (not twice that), and going round the corner at 0.3 m the
    force changes smoothly (largest jump between neighbouring points 1 degree apart
    below 2 % of U(0.3); a double count or a dropped wall would jump by ~100 %)."""
    obst = [[[0, 0], [2, 0], [2, 2], [0, 2]]]
    d = 0.3
    acc = border_acc([[-d / math.sqrt(2), -d / math.sqrt(2)]], obstacles=obst)[0]
    want = U0 / R * math.exp(-d / R) / math.sqrt(2)
    assert acc == pytest.approx([-want, -want], rel=1e-12)
    # from the bottom side round the corner to the left side, 0.3 m off
    a = np.radians(np.arange(-90.0, -180.5, -1.0))
    pts = np.column_stack([d * np.cos(a), d * np.sin(a)])
    pts = np.vstack([[[x, -d] for x in np.linspace(0.5, 0.0, 20)], pts,
                     [[-d, y] for y in np.linspace(0.0, 0.5, 20)]])
    f = border_acc(pts, obstacles=obst)
    jumps = np.abs(np.diff(f, axis=0)).max()
    assert jumps < 0.02 * U0 / R * math.exp(-d / R)
    mag = np.hypot(*f.T)
    assert mag == pytest.approx(U0 / R * math.exp(-d / R), rel=1e-9)


@pytest.mark.parametrize("split", [[0.5], [0.2, 0.7], [0.1, 0.35, 0.6, 0.9]])
def test_straight_wall_split_anywhere_is_the_unsplit_wall(split):
    """A wall from (-2, 0) to (2, 0) and the same wall cut at the given fractions: the
    same force everywhere, to rounding (the nearest point x0 + t (x1 - x0) is computed
    from another x0)."""
    xs = [-2.0] + [-2.0 + 4.0 * f for f in split] + [2.0]
    pieces = [[[xs[i], 0.0], [xs[i + 1], 0.0]] for i in range(len(xs) - 1)]
    rng = np.random.default_rng(1)
    pts = rng.uniform([-3, -1.2], [3, 1.2], (3000, 2))
    pts = pts[np.abs(pts[:, 1]) > 1e-3]
    whole = border_acc(pts, walls=[[[-2.0, 0.0], [2.0, 0.0]]])
    for walls in (pieces, [[[x, 0.0] for x in xs]]):       # separate pieces, one polyline
        cut = border_acc(pts, walls=walls)
        assert np.abs(cut - whole).max() <= 1e-12 * np.abs(whole).max()
    cuts = np.array([[x, y] for x in xs[1:-1] for y in (-0.3, 0.3)])
    assert np.abs(border_acc(cuts, walls=pieces) - border_acc(
        cuts, walls=[[[-2.0, 0.0], [2.0, 0.0]]])).max() < 1e-12


def test_t_junction_with_or_without_a_vertex_at_the_junction():
    """A partition ending on a wall (the door scenario's walls): the wall drawn in one
    piece or cut at the junction gives the same force on both sides; behind the wall the
    partition's end does not push through it."""
    stem = [[0.0, 0.0], [0.0, 2.0]]
    walls_a = [[[-3.0, 0.0], [3.0, 0.0]], stem]
    walls_b = [[[-3.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [3.0, 0.0]], stem]
    walls_c = [[[-3.0, 0.0], [0.0, 0.0], [3.0, 0.0]], stem]
    pts = np.vstack([ring((0, 0), r, 360) for r in (0.2, 0.5, 1.0)])
    pts = pts[np.abs(pts[:, 1]) > 1e-6]
    a = border_acc(pts, walls=walls_a)
    for w in (walls_b, walls_c):
        assert np.abs(border_acc(pts, walls=w) - a).max() <= 1e-12 * np.abs(a).max()
    # behind the wall (y < 0) only the wall pushes: the force is U(|y|) straight down
    behind = pts[pts[:, 1] < -0.05]
    f = border_acc(behind, walls=walls_a)
    assert np.allclose(f[:, 0], 0.0, atol=1e-12)
    assert f[:, 1] == pytest.approx(-U0 / R * np.exp(-np.abs(behind[:, 1]) / R), rel=1e-12)
    # beside the stem, in the corner it makes with the wall, both push
    f = border_acc([[0.3, 0.3], [-0.3, 0.3]], walls=walls_a)
    u = U0 / R * math.exp(-0.3 / R)
    assert np.allclose(f, [[u, u], [-u, u]], rtol=1e-12, atol=0)


def test_separate_straight_walls_are_the_plain_sum_of_eq4():
    """Walls that touch nothing (corridor walls, a door's partitions, free-standing
    pieces): the force is exactly the sum of forces.border_force over each wall's
    nearest point within the cutoff, the rule before corners were handled."""
    walls = [[[0.0, 0.0], [8.0, 0.0]], [[0.0, 3.0], [8.0, 3.0]], [[4.0, 1.0], [4.0, 1.4]],
             [[6.0, 1.5], [7.0, 2.0]]]
    rng = np.random.default_rng(2)
    pts = rng.uniform([-1, -1], [9, 4], (2000, 2))
    got = border_acc(pts, walls=walls, bounds=(-2, -2, 10, 5))
    cutoff = SocialForceParams().wall_cutoff
    for p, g in zip(pts, got):
        ax = ay = 0.0
        for (x0, y0), (x1, y1) in walls:
            qx, qy = nearest_on_segment(p[0], p[1], x0, y0, x1, y1)
            if math.hypot(p[0] - qx, p[1] - qy) <= cutoff:
                fx, fy = forces.border_force(p[0] - qx, p[1] - qy, U0, R)
                ax += fx
                ay += fy
        assert (g[0], g[1]) == (ax, ay)


def test_map_outline_corner_is_the_drawn_corner():
    """A Nav2-style grid block gives the force of the same square drawn as a polygon
    (its outline is cell edges merged into runs that share vertices)."""
    from ped_sim_ros.core.maps import OccupancyMap
    res = 0.5
    data = np.zeros((12, 12), np.int8)
    data[4:8, 4:8] = 100                              # the square [2, 4] x [2, 4] m
    occ = OccupancyMap(data, res, (0.0, 0.0, 0.0))
    pts = np.vstack([ring((2, 2), 0.3, 90), ring((4, 4), 0.6, 90), ring((3, 2), 0.4, 90)])
    sim = Simulation((0, 0, 6, 6), occupancy=occ,
                     params=SocialForceParams(step_time=0.0, U0=U0, R=R), seed=0)
    route = sim.add_route([sim.add_destination(direction=(1, 0))])
    grid = []
    for p in pts:
        sim.state.clear()
        sim.add_walkers([p], route, v0=0.0, vel=[[0.0, 0.0]])
        grid.append(sim.compute_accelerations()[0].copy())
    poly = border_acc(pts, obstacles=[[[2, 2], [4, 2], [4, 4], [2, 4]]], bounds=(0, 0, 6, 6))
    inside = (np.abs(pts - 3.0) < 1.0).all(axis=1)   # points inside the block see its cells
    assert np.abs(np.array(grid)[~inside] - poly[~inside]).max() < 1e-9
