"""Compiling (or loading from numba's cache) the kernels before a run is paced.

numba compiles a kernel on its first call, or loads it from its on-disk cache, which
still costs tens to hundreds of milliseconds per kernel: measured here, the first step
of one walker took 69 ms with a warm cache (10 s without one) and the first parallel
step another 50 ms, where later steps take 0.1 ms. A node that paces sim time against
wall time would count that as falling behind ("cannot keep up (1 walkers, 215 ms per
step)" at the start of most runs). :func:`warm_up` calls every kernel a run uses once,
on a tiny world of its own that nobody sees: the border buckets, the wall distance and
crossing guard, the route field (fast marching), the outline of an occupancy grid,
spawn sampling, the sort of the rows by cell, the force kernels on one thread and on
all (with a robot: its repulsion and the footprint guard; a crowd of a thousand for
the parallel twins of core/threads.py), the integrator, arrivals,
the trail field (production, decay, force or turn) and, if asked, the lattice model.

No ROS here; the simulation node calls it before its pacing starts.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
from numba import get_num_threads

from .geometry import Area
from .maps import OccupancyMap
from .params import SocialForceParams, TrailParams
from .sim import Simulation
from .threads import MIN_ROWS_PER_CHUNK


def warm_up(params: SocialForceParams | None = None, trail: TrailParams | None = None,
            lattice=None) -> float:
    """Run every kernel once on a 12 m x 6 m world with a wall, an obstacle, a blocked
    grid cell, a robot and four walkers, and on a periodic corridor: the rows sorted by
    cell, two steps on one thread, two on all, with a trail field of ``trail``'s
    coupling (trails on); a lattice of
    core.lattice_params.LatticeParams ``lattice`` (its size and walkers cut down) for a few
    steps, if given. Returns the wall seconds it took."""
    t0 = time.perf_counter()
    grid = np.zeros((12, 24), np.int8)
    grid[0, 0] = 100
    sim = Simulation((0.0, 0.0, 12.0, 6.0), walls=[np.array([[0.0, 0.0], [12.0, 0.0]])],
                     obstacles=[np.array([[6.0, 2.0], [7.0, 2.0], [7.0, 3.0]])],
                     occupancy=OccupancyMap(grid, 0.5, (0.0, 0.0, 0.0)),
                     params=params or SocialForceParams(), seed=0)
    dest = sim.add_destination(area=Area.rect(10.0, 1.0, 11.0, 5.0))
    route = sim.add_route([dest])
    xy = sim.sample_positions(Area.rect(1.0, 1.0, 3.0, 5.0), 4, min_spacing=0.4)
    sim.add_walkers(xy, route)
    if trail is not None:
        from .trail import TrailField
        TrailField.for_sim(sim, dataclasses.replace(trail, enabled=True))
    # a periodic corridor (minimum image) whose walkers walk a direction
    ring = Simulation((0.0, 0.0, 100.0, 6.0), walls=[np.array([[0.0, 0.0], [100.0, 0.0]])],
                      periodic_x=True, params=params or SocialForceParams(), seed=0)
    ring.add_walkers(np.array([[1.0, 2.0], [99.5, 2.5]]),
                     ring.add_route([ring.add_destination(direction=(1.0, 0.0))]))
    # a robot standing in the way (its repulsion, the footprint guard)
    sim.set_robots(np.array([[4.0, 3.0]]), np.array([[0.0, 0.0]]), np.array([0.3]))
    for s in (sim, ring):
        for parallel in (False, True):
            s.parallel = parallel
            s.parallel_min = 0 if parallel else 10**9
            s.sort_by_cell()          # what a crowd of sort_min walkers does every few steps
            s.step(2)
        s.desired_directions()
    # the parallel twins of the heavy loops (core/threads.py) run from two chunks of
    # MIN_ROWS_PER_CHUNK rows per thread on: a crowd of that size, one step (0.1 s); the
    # light loops' twins start at 32,768 rows and are left to the first crowd that big
    n = 2 * MIN_ROWS_PER_CHUNK * max(get_num_threads(), 1)
    big = Simulation((0.0, 0.0, 40.0, 40.0), walls=[np.array([[0.0, 0.0], [40.0, 0.0]])],
                     params=params or SocialForceParams(), seed=0)
    goal = big.add_route([big.add_destination(area=Area.rect(38.0, 1.0, 39.0, 39.0))])
    big.add_walkers(big.sample_positions(Area.rect(1.0, 1.0, 36.0, 39.0), n), goal)
    big.parallel, big.parallel_min = True, 0
    big.sort_by_cell()
    big.step(1)
    if lattice is not None:
        from .lattice import LatticeModel
        small = dataclasses.replace(lattice, size=(12, 12), n_walkers=min(lattice.n_walkers, 4))
        LatticeModel(small).step(3)
    return time.perf_counter() - t0
