"""The ellipse lists of ``neighbours.CellGrid.pack``: every walker beta whose ellipse
{b <= b_c} holds a point is listed in the cell of that point, inside the grid or
clamped into it from outside (the pair kernel scans nothing else).

(Listing only the cells the ellipse itself touches in each row, not its whole box,
was measured: 13 % fewer entries for diagonal ellipses, 59 -> 52 candidates per walker
at 2 /m^2, but the rows' extents, computed in both passes, cost more than the
candidates saved: 10,000 walkers, two threads, 1.97 -> 3.9 ms per step at 0.5 /m^2 and
3.6 -> 5.3 ms at 2 /m^2; not taken.)"""
from __future__ import annotations

import math

import numpy as np
import pytest

from ped_sim_ros.core import forces
from ped_sim_ros.core.neighbours import CellGrid, wrap_x
from ped_sim_ros.core.space import cell_index

B_CUT, STEP_TIME = 2.0, 2.0


def _lists(bounds, periodic, pos, vel):
    grid = CellGrid.covering(bounds, 0.75 * B_CUT, periodic)
    start, idx, src, *_ = grid.pack(pos, vel, len(pos), STEP_TIME, B_CUT)
    return grid, start, idx, src


@pytest.mark.parametrize("periodic", [False, True])
def test_every_beta_whose_ellipse_holds_a_point_is_in_its_cell(periodic):
    """400 walkers with random velocities (ellipses up to 2 x 3.2 m long, in every
    direction, some reaching past the grid), 4000 points inside and outside the grid:
    no pair with b <= b_c is missing from the point's cell (periodic: minimum image)."""
    rng = np.random.default_rng(3)
    bounds = (0.0, 0.0, 24.0, 15.0)
    pos = np.column_stack([rng.uniform(-1, 25, 400), rng.uniform(-1, 16, 400)])
    if periodic:
        pos[:, 0] = np.clip(pos[:, 0], 0.0, 23.999)
    ang = rng.uniform(0, 2 * math.pi, 400)
    sp = rng.uniform(0.0, 1.6, 400)
    vel = np.column_stack([sp * np.cos(ang), sp * np.sin(ang)])
    grid, start, idx, src = _lists(bounds, periodic, pos, vel)
    pts = np.column_stack([rng.uniform(-3, 27, 4000), rng.uniform(-3, 18, 4000)])
    found = checked = 0
    for px, py in pts:
        if periodic:
            px = wrap_x(px, 0.0, 24.0)
        k = cell_index(px, py, grid.x0, grid.y0, grid.cell, grid.nx, grid.ny)
        listed = set(idx[start[k]:start[k + 1]].tolist())
        for j in range(len(pos)):
            rx = px - src[j, 0]
            if periodic:
                rx -= 24.0 * np.rint(rx / 24.0)
            b = forces.ellipse_b(rx, py - src[j, 1], src[j, 2], src[j, 3])
            if b <= B_CUT:
                checked += 1
                found += j in listed
    assert checked > 5000                 # the points do meet many ellipses
    assert found == checked


def test_dense_crowds_get_smaller_cells_and_sparse_ones_larger():
    """``choose_cell`` on the bench corridor: at 2 /m^2 it picks a side below the
    default 0.75 b_c (measured best: 0.5-0.625 b_c), at 0.5 /m^2 one above it (measured
    best: 1 b_c); and a simulation adopts the choice at its next sort step."""
    from ped_sim_ros.bench.scenes import corridor
    from ped_sim_ros.core.neighbours import choose_cell, insertion_cell, list_load
    chosen = {}
    for density in (0.5, 2.0):
        sim = corridor(4000, density, params="hm95")
        sim.step(1)
        st, p = sim.state, sim.params
        g = sim._neighbour_grid()
        start, _, src, _, x0, y0, cell, nx, ny, per, period = g.pack(
            st.raw("pos"), sim.axis_velocity, st.n, p.step_time, p.cutoff)
        load = list_load(st.raw("pos"), src, st.n, start, x0, y0, cell, nx, ny, per,
                         period, p.cutoff, 1)
        chosen[density] = choose_cell(load, insertion_cell(p.cutoff), p.cutoff)
        sim.step(sim.sort_every)                   # passes a sort step
        assert sim._neighbour_grid().cell == pytest.approx(chosen[density], rel=0.01)
    default = insertion_cell(2.0)
    assert chosen[2.0] < default < chosen[0.5]


def test_small_crowds_keep_the_default_cell():
    """Below ``sort_min`` walkers the grid keeps ``insertion_cell`` (every scenario of
    the repository: their seeded results stay as they were)."""
    from ped_sim_ros.bench.scenes import corridor
    from ped_sim_ros.core.neighbours import insertion_cell
    sim = corridor(1500, 2.0, params="hm95")
    sim.step(2 * sim.sort_every + 1)
    assert sim.state.n < sim.sort_min
    assert sim._cell_side() == insertion_cell(sim.params.cutoff)
