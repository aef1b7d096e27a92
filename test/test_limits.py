"""Bounds on the simulation node's requests and the memory they imply (the node's part
of scenario/limits.py), and the core pieces
that keep requests cheap: spawns that must fit their source, spaced sampling among a
large crowd, a world built beside the current one, map rasters in row blocks, the
outline bound, the id order of a frame, the kernels' warm-up. No ROS here."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ped_sim_ros.core import maps
from ped_sim_ros.core.borders import grid_outline_segments
from ped_sim_ros.core.geometry import Area
from ped_sim_ros.core.maps import OccupancyMap
from ped_sim_ros.core.sim import Simulation
from ped_sim_ros.core.spawning import SpawnError, Spawner, SpawnSpec, check_fits, free_area
from ped_sim_ros.scenario import limits


# --------------------------------------------------------------------------- limits
def test_max_walkers_and_node_memory_name_the_bound():
    budget = 4 * 2**30
    n = limits.max_walkers_for(budget)
    assert n == 1_137_255       # (4 GiB - 300 MiB) / 3,500 B
    assert limits.BASE_BYTES + n * limits.NODE_WALKER_BYTES <= budget \
        < limits.BASE_BYTES + (n + 1) * limits.NODE_WALKER_BYTES
    limits.check_node_memory("map", 0, n, budget)                  # exactly fits
    with pytest.raises(limits.LimitError) as e:
        limits.check_node_memory("map", limits.NODE_WALKER_BYTES, n, budget)
    text = str(e.value)
    assert text.startswith("map: expected at most the memory budget of 4.0 GiB "
                           "($PED_SIM_MEMORY_BUDGET), got about")
    assert f"max_walkers = {n}" in text


def test_node_world_memory():
    open_world = limits.node_world_bytes((0, 0, 100, 100), raster_resolution=0.1)
    assert open_world == 1000 * 1000 * limits.ROS_MAP_CELL_BYTES
    walled = limits.node_world_bytes((0, 0, 100, 100), borders=True, routes=3,
                                     raster_resolution=0.1)
    rc = 500 * 500
    assert walled - open_world == 3 * rc * limits.ROUTE_CELL_BYTES + \
        rc * limits.ROUTE_BUILD_CELL_BYTES + 208 * 208 * limits.BUCKET_CELL_BYTES
    grid = limits.node_world_bytes((0, 0, 500, 500), map_cells=10**8, segments=1000)
    assert grid == 10**8 * limits.SET_MAP_CELL_BYTES + 1000 * limits.SEGMENT_BYTES
    assert limits.route_field_bytes((0, 0, 100, 100)) == rc * limits.ROUTE_CELL_BYTES


# --------------------------------------------------------------------------- spawning
def corridor(**kw) -> Simulation:
    """19 m x 9 m between two walls (the issue's world)."""
    return Simulation((0, 0, 19, 9), walls=[np.array([[0, 0], [19, 0]]),
                                            np.array([[0, 9], [19, 9]])], **kw)


def test_free_area_of_a_source_with_an_obstacle():
    sim = Simulation((0, 0, 20, 10), obstacles=[np.array([[5, 0], [10, 0], [10, 10],
                                                          [5, 10]])])
    rng_state = sim.rng.bit_generator.state
    free = free_area(sim, Area.rect(0, 0, 20, 10), clearance=0.0)
    # 150 m^2 of the 200 are free; 4096 samples: one standard error 200 sqrt(.75 .25
    # / 4096) = 1.35 m^2, so 4 of them is 5.4 m^2
    assert abs(free - 150.0) < 5.4
    assert free_area(sim, Area.point(2, 2), 0.0) == 0.0
    assert sim.rng.bit_generator.state == rng_state       # the run's random numbers


def test_a_spawn_that_cannot_fit_is_refused_before_placing():
    sim = corridor()
    spawner = Spawner(sim)
    spawner.max_density = limits.MAX_DENSITY
    spec = SpawnSpec(label="all", source=Area.rect(0, 0, 19, 9), count=200_000,
                     goals=[Area.rect(17, 1, 18, 8)])
    with pytest.raises(SpawnError) as e:
        spawner.spawn(spec, clearance=0.2, max_walkers=10**6, max_destinations=10)
    text = str(e.value)
    assert text.startswith("count: 200000 walkers cannot fit") and "5.4 walkers per m^2" in text
    room = int(text.rsplit("expected at most ", 1)[1])
    # the free area is 19 x 8.6 m (0.2 m clearance from each wall): 163 m^2, 883 walkers
    assert abs(room - 5.4 * 19 * 8.6) < 5.4 * 19 * 8.6 * 0.03
    assert sim.state.n == 0
    spec.count = room                                     # what fits is placed
    check_fits(sim, spec, 0.2, limits.MAX_DENSITY)
    one = SpawnSpec(label="one", source=Area.point(5, 5), count=1, goals=spec.goals)
    check_fits(sim, one, 0.2, limits.MAX_DENSITY)         # one walker is always tried
    spawner.max_density = None                            # (the core alone: no bound)
    spec.count = 2 * room
    assert len(spawner.spawn(spec, clearance=0.2, max_walkers=10**6,
                             max_destinations=10)[0]) > room


def test_a_goal_whose_route_field_exceeds_the_memory_left_is_refused():
    sim = corridor()
    spawner = Spawner(sim)
    spawner.route_field_bytes = limits.route_field_bytes(sim.bounds)
    spawner.route_budget = 1.5 * spawner.route_field_bytes   # room for one route field
    spec = SpawnSpec(label="a", start=np.array([2.0, 4.5]), goals=[Area.rect(17, 1, 18, 8)])
    spawner.spawn(spec, clearance=0.2, max_walkers=100, max_destinations=10)
    assert len(sim.route_fields) == 1
    again = SpawnSpec(label="b", start=np.array([2.0, 5.5]), goals=[Area.rect(17, 1, 18, 8)])
    spawner.spawn(again, clearance=0.2, max_walkers=100, max_destinations=10)  # reused
    other = SpawnSpec(label="c", start=np.array([2.0, 3.5]), goals=[Area.rect(10, 1, 11, 8)])
    with pytest.raises(SpawnError, match="route field round the walls for one more goal"):
        spawner.spawn(other, clearance=0.2, max_walkers=100, max_destinations=10)
    assert len(sim.route_fields) == 1 and sim.state.n == 2


def brute_spaced(sim, area, k, spacing, clearance, tries=50):
    """sample_positions as it was: every candidate against every walker."""
    pts = np.zeros((0, 2))
    for _ in range(tries):
        need = k - len(pts)
        if need <= 0:
            break
        cand = np.asarray(area.sample(sim.rng, max(2 * need, 8)), float)
        cand = cand[sim.walkable(cand, clearance)]
        others = np.vstack([pts, sim.state.pos]) if sim.state.n else pts
        keep = []
        for c in cand:
            if len(keep) + len(pts) >= k:
                break
            near = others if not keep else np.vstack([others, np.array(keep)])
            if len(near) == 0 or np.min(np.hypot(*(near - c).T)) >= spacing:
                keep.append(c)
        pts = np.vstack([pts, np.array(keep).reshape(-1, 2)[:need]])
    return pts[:k]


@pytest.mark.parametrize("k, spacing", [(40, 0.4), (300, 0.4), (60, 1.0)])
def test_spaced_sampling_is_the_brute_force_one(k, spacing):
    """Looking walkers up in cells gives exactly the points of the all-pairs test."""
    out = []
    for fn in (lambda s: s.sample_positions(Area.rect(2, 1, 8, 8), k, spacing, 0.25),
               lambda s: brute_spaced(s, Area.rect(2, 1, 8, 8), k, spacing, 0.25)):
        sim = corridor(seed=7)
        d = sim.add_destination(area=Area.rect(17, 1, 18, 8))
        crowd = Area.rect(0, 0.5, 12, 8.5).sample(np.random.default_rng(3), 100)
        sim.add_walkers(crowd, sim.add_route([d]))
        out.append(fn(sim))
    assert len(out[0]) > 0 and np.array_equal(out[0], out[1])
    d = np.hypot(*(out[0][:, None] - out[0][None]).transpose(2, 0, 1))
    assert d[np.triu_indices(len(d), 1)].min() >= spacing


# --------------------------------------------------------------------------- worlds
def test_a_prepared_world_changes_nothing_until_committed():
    sim = corridor()
    spawner = Spawner(sim)
    spawner.spawn(SpawnSpec(label="a", start=np.array([2.0, 4.5]),
                            goals=[Area.rect(17, 1, 18, 8)]),
                  clearance=0.2, max_walkers=10, max_destinations=10)
    borders, fields = sim.borders, sim.route_fields
    plan = sim.prepare_world((0, 0, 30, 9), walls=[np.array([[0, 0], [30, 0]])],
                             obstacles=[np.array([[20, 2], [22, 2], [22, 6]])])
    assert sim.bounds == (0, 0, 19, 9) and sim.borders is borders
    assert [f is g for f, g in zip(sim.route_fields, fields)] == [True]
    assert plan.route_fields[0].nx == 150 and fields[0].nx == 95       # 0.2 m cells
    sim.commit_world(plan)
    assert sim.bounds == (0, 0, 30, 9) and sim.borders is plan.borders
    assert sim.route_fields[0] is plan.route_fields[0]
    assert not sim.walkable(np.array([[21.5, 3.0]]), 0.0)[0]           # in the obstacle
    sim.step(2)                                                        # and it runs


def test_a_world_that_fails_to_build_leaves_the_old_one(monkeypatch):
    import ped_sim_ros.core.sim as core_sim
    sim = corridor()
    Spawner(sim).spawn(SpawnSpec(label="a", start=np.array([2.0, 4.5]),
                                 goals=[Area.rect(17, 1, 18, 8)]),
                       clearance=0.2, max_walkers=10, max_destinations=10)
    before = (sim.bounds, sim.borders, sim.route_fields[0], len(sim.segments))

    class Exhausted(core_sim.RouteField):
        def __init__(self, *a, **kw):
            raise MemoryError("no room for the route field")
    monkeypatch.setattr(core_sim, "RouteField", Exhausted)
    with pytest.raises(MemoryError):
        sim.set_world((0, 0, 1000, 1000), walls=[np.array([[0, 0], [1000, 0]])])
    assert (sim.bounds, sim.borders, sim.route_fields[0], len(sim.segments)) == before


# --------------------------------------------------------------------------- maps
def test_rasters_in_row_blocks_equal_the_whole_grid_at_once(monkeypatch):
    rng = np.random.default_rng(1)
    data = np.where(rng.random((37, 53)) < 0.3, 100, 0).astype(np.int8)
    data[rng.random((37, 53)) < 0.1] = -1
    base = OccupancyMap(data, 0.3, (-1.0, 0.5, 0.0))
    polys = [rng.random((5, 2)) * 20 - 3, np.array([[30.0, 30], [40, 30], [35, 40]])]
    segs = rng.random((4, 4)) * 20
    whole = OccupancyMap.from_geometry((-2, -1, 17, 12), 0.17, segs, polys, base=base)
    monkeypatch.setattr(maps, "_BLOCK_CELLS", 97)          # many blocks of a few rows
    blocks = OccupancyMap.from_geometry((-2, -1, 17, 12), 0.17, segs, polys, base=base)
    assert np.array_equal(whole.data, blocks.data)
    assert (whole.data == 100).sum() > 100 and (whole.data == -1).sum() > 10


@pytest.mark.parametrize("block", [1_000_000, 37])
def test_outline_edges_bound_the_outline(monkeypatch, block):
    monkeypatch.setattr(maps, "_BLOCK_CELLS", block)
    rng = np.random.default_rng(0)
    for shape in ((5, 7), (40, 33), (120, 90)):
        d = np.where(rng.random(shape) < 0.3, 100, 0).astype(np.int8)
        d[rng.random(shape) < 0.05] = -1
        g = OccupancyMap(d, 0.1)
        padded = np.pad(g.occupied_mask(), 1)                # the outside is free
        edges = int(np.count_nonzero(padded[:, 1:] != padded[:, :-1])
                    + np.count_nonzero(padded[1:] != padded[:-1]))
        assert g.outline_edges() == edges
        segs, _ = grid_outline_segments(g.occupied_mask(), 0.0, 0.0, 0.1)
        assert 0 < len(segs) <= edges


# --------------------------------------------------------------------------- frames
def test_id_order():
    from ped_sim_ros.ros.engines import id_order   # numpy only (the module needs no rclpy)
    assert id_order(np.array([3, 5, 9])) is None
    ids = np.array([0, 1, 2, 9, 4, 5, 6, 7, 8], np.int64)      # a removal's swap
    assert list(ids[id_order(ids)]) == sorted(ids)
    shuffled = np.random.default_rng(0).permutation(10_000)
    assert (np.diff(shuffled[id_order(shuffled)]) == 1).all()


# --------------------------------------------------------------------------- warm-up
def test_warm_up_runs_every_model():
    from ped_sim_ros.core.lattice_params import LatticeParams
    from ped_sim_ros.core.params import SocialForceParams, TrailParams
    from ped_sim_ros.core.warmup import warm_up
    took = warm_up(SocialForceParams(), TrailParams(coupling="direction"), LatticeParams())
    assert math.isfinite(took) and took > 0
