"""The simulation node's world: its walls as parameters, as a Simulation's borders and
as the ``map`` grid.

The vector part (bounds, periodicity, wall polylines, obstacle polygons) is the
``world.*`` parameters; the grid part comes from ``map_file`` or ``set_map``
(an occupancy grid whose extent becomes the bounds). :func:`map_grid` rasterises all
of it for the ``map`` topic and the ``get_map`` reply.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from rclpy.parameter import Parameter

from ..core.geometry import polyline_segments
from ..core.maps import OccupancyMap, load_nav2_map
from . import services as sv
from .services import RequestError


@dataclass
class World:
    """What the walls are: bounds, polylines, polygons and an occupancy grid."""

    bounds: tuple = (0.0, 0.0, 50.0, 50.0)
    periodic_x: bool = False
    walls: list = field(default_factory=list)
    obstacles: list = field(default_factory=list)
    occupancy: OccupancyMap | None = None


def from_parameters(p, changes: dict | None = None,
                    occupancy: OccupancyMap | None = None) -> World:
    """The world of the ``world.*`` parameters (``p``: ros.parameters.Parameters) with
    pending ``changes``, and ``occupancy``; raises RequestError."""
    return World(sv.check_bounds(p("world.bounds", changes)),
                 bool(p("world.periodic_x", changes)),
                 sv.parse_polylines(p("world.walls", changes), "world.walls", False),
                 sv.parse_polylines(p("world.obstacles", changes), "world.obstacles", True),
                 occupancy)


def load_map_file(path: str) -> tuple[OccupancyMap, tuple]:
    """A Nav2 map YAML (map_server format) and its extent; raises RequestError."""
    try:
        occ = load_nav2_map(path)
    except (ValueError, OSError) as e:
        raise RequestError(f"map_file: {e}") from None
    return occ, occ.bounds()


def as_parameters(world) -> list[Parameter]:
    """The ``world.*`` parameters of ``world`` (its vector part; a World, or a
    scenario's world)."""
    return [
        Parameter("world.bounds", Parameter.Type.DOUBLE_ARRAY, [float(v) for v in world.bounds]),
        Parameter("world.periodic_x", Parameter.Type.BOOL, bool(world.periodic_x)),
        Parameter("world.walls", Parameter.Type.STRING_ARRAY,
                  [sv.format_polyline(x) for x in world.walls]),
        Parameter("world.obstacles", Parameter.Type.STRING_ARRAY,
                  [sv.format_polyline(x) for x in world.obstacles])]


def apply(sim, world: World) -> None:
    """Give a core.sim.Simulation the bounds and borders of ``world`` (ValueError if the
    core refuses them; it then keeps its old ones)."""
    sim.set_world(bounds=world.bounds, walls=world.walls, obstacles=world.obstacles,
                  occupancy=world.occupancy, periodic_x=world.periodic_x)


def evict(sim) -> np.ndarray:
    """Remove the walkers of a core.sim.Simulation that new walls enclose or that are
    outside its world now; their ids."""
    st = sim.state
    if not st.n:
        return np.zeros(0, np.int64)
    bad = ~sim.walkable(st.pos, clearance=0.0)
    return sim.remove_walkers(st.id[bad]) if bad.any() else np.zeros(0, np.int64)


def map_grid(world: World, resolution: float) -> OccupancyMap:
    """The walls as an occupancy grid: the given grid itself when it is all there is,
    else the vector walls rasterised at ``resolution`` (the grid's, if there is one)
    over it."""
    w = world
    if w.occupancy is not None and not w.walls and not w.obstacles \
            and tuple(w.bounds) == tuple(w.occupancy.bounds()):
        return w.occupancy
    res = w.occupancy.resolution if w.occupancy is not None else resolution
    segs = [polyline_segments(line) for line in w.walls]
    segs = np.vstack(segs) if segs else np.zeros((0, 4))
    return OccupancyMap.from_geometry(w.bounds, res, segs, w.obstacles, base=w.occupancy)
