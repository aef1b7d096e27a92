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
