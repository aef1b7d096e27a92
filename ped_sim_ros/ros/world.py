"""The simulation node's world: its walls as parameters, as a Simulation's borders and
as the ``map`` grid.

The vector part (bounds, periodicity, wall polylines, obstacle polygons) is the
``world.*`` parameters; the grid part comes from ``map_file`` or ``set_map``
(an occupancy grid whose extent becomes the bounds). :func:`map_grid` rasterises all
of it for the ``map`` topic and the ``get_map`` reply.

A new world is checked against the memory budget first (:func:`check_memory`,
scenario/limits.py: its grids beside ``max_walkers`` walkers), then built beside the
current one (:func:`prepare`: borders, route fields, trail grid, map raster and its
message) and only then committed by the node: a refused or failed change, a
MemoryError included, leaves everything as it was.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from rclpy.parameter import Parameter

from ..core.geometry import polyline_segments
from ..core.maps import OccupancyMap, load_nav2_map
from ..core.params import TrailParams
from ..core.sim import WorldPlan
from ..core.trail import TrailField
from ..scenario import limits
from . import services as sv
from .parameters import touches
from .services import RequestError


@dataclass
class World:
    """What the walls are: bounds, polylines, polygons and an occupancy grid."""

    bounds: tuple = (0.0, 0.0, 50.0, 50.0)
    periodic_x: bool = False
    walls: list = field(default_factory=list)
    obstacles: list = field(default_factory=list)
    occupancy: OccupancyMap | None = None
    _edges: int | None = field(default=None, repr=False, compare=False)

    def outline_edges(self) -> int:
        """Edges of the grid's blocked cells (OccupancyMap.outline_edges), counted once;
        0 without a grid or for a MapShape (its data is not read yet)."""
        if self._edges is None:
            occ = self.occupancy
            self._edges = occ.outline_edges() if isinstance(occ, OccupancyMap) else 0
        return self._edges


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


def _raster(world: World, resolution: float) -> float | None:
    """Cell size of the map topic's raster of ``world``, or None when its grid is
    published as it is (see :func:`map_grid`)."""
    w = world
    if w.occupancy is not None and not w.walls and not w.obstacles \
            and tuple(w.bounds) == tuple(w.occupancy.bounds()):
        return None
    return w.occupancy.resolution if w.occupancy is not None else resolution


def memory(world: World, *, routes: int, map_resolution: float, trail) -> int:
    """Bytes the grids of ``world`` need (scenario.limits.node_world_bytes): its
    occupancy grid and the segments of its outline (at most its blocked cells' edges;
    unknown for a MapShape, whose data is not read yet), border buckets and ``routes``
    route fields, the map topic's raster, the trail grid of TrailParams ``trail``."""
    occ = world.occupancy
    return limits.node_world_bytes(
        world.bounds, map_cells=occ.width * occ.height if occ is not None else 0,
        segments=world.outline_edges(),
        borders=bool(world.walls or world.obstacles or occ is not None), routes=routes,
        raster_resolution=_raster(world, map_resolution), trail=trail)


def check_memory(what: str, world: World, *, routes: int, map_resolution: float, trail,
                 max_walkers: int) -> None:
    """RequestError if ``world`` (with ``routes`` route fields) and ``max_walkers``
    walkers would exceed the memory budget, or its bounds the world's area or
    coordinates (scenario/limits.py)."""
    try:
        limits.check_bounds(world.bounds, what)
        limits.check_node_memory(what, memory(world, routes=routes,
                                              map_resolution=map_resolution, trail=trail),
                                 int(max_walkers))
    except ValueError as e:          # a LimitError, or the budget's variable unreadable
        raise RequestError(str(e)) from None


def check_node_memory(p, what: str, world: World, routes: int, trail,
                      changes: dict | None = None) -> None:
    """:func:`check_memory` with a node's parameters ``p`` (ros.parameters.Parameters)
    and pending ``changes``: max_walkers, map_resolution, the trail (TrailParams
    ``trail`` unless ``trail.*`` changes)."""
    if touches(changes or {}, "trail."):
        trail = p.collect(TrailParams, "trail", changes)
    check_memory(what, world, routes=routes, map_resolution=p("map_resolution", changes),
                 trail=trail, max_walkers=p("max_walkers", changes))


def route_budget(p, world: World, trail, changes: dict | None = None) -> float:
    """Bytes the route fields of ``world`` may take in all: the budget less the node,
    the walkers and the world's other grids (core.spawning.Spawner.route_budget); ``p``
    the node's parameters with pending ``changes``."""
    other = memory(world, routes=0, map_resolution=p("map_resolution", changes), trail=trail)
    return float(limits.memory_budget() - limits.BASE_BYTES
                 - int(p("max_walkers", changes)) * limits.NODE_WALKER_BYTES - other)


def route_field_bytes(world: World) -> float:
    """Bytes of one route field of ``world`` (core.spawning.Spawner.route_field_bytes)."""
    return float(limits.route_field_bytes(world.bounds))


def with_grid(world: World, occupancy) -> World:
    """``world`` with the grid part ``occupancy`` (an OccupancyMap, a MapShape, or None
    to clear it): SetMap makes the grid's extent the bounds."""
    bounds = tuple(occupancy.bounds()) if occupancy is not None else world.bounds
    return World(bounds, world.periodic_x, world.walls, world.obstacles, occupancy)


def routes_of(sim) -> int:
    """Route fields a world with borders gives ``sim``'s destinations (all but the
    directions); 0 before there is a simulation."""
    return 0 if sim is None else sum(d.area is not None for d in sim.destinations)


@dataclass
class MapShape:
    """The header of a grid (width, height, resolution, origin (x, y)): what
    :func:`memory` needs of an OccupancyMap before its data is read."""

    width: int
    height: int
    resolution: float
    origin: tuple

    def bounds(self) -> tuple:
        x, y = (float(v) for v in self.origin[:2])
        return (x, y, x + self.width * self.resolution, y + self.height * self.resolution)


@dataclass
class Prepared:
    """A world built beside the node's (:func:`prepare`), ready to be committed."""

    world: World
    plan: WorldPlan
    trail: TrailField | None
    grid: OccupancyMap


def prepare(sim, world: World, trail_params, grid_of) -> Prepared:
    """Build everything ``world`` needs without touching ``sim`` (a core.sim.Simulation):
    the borders and route fields (``sim.prepare_world``), an empty trail grid when
    trails are on, and the map topic's grid ``grid_of(world)``. RequestError if the
    core refuses the geometry or memory runs out on the way."""
    what = "world"
    try:
        plan = sim.prepare_world(world.bounds, world.walls, world.obstacles,
                                 world.occupancy, world.periodic_x)
        what = "trail"
        trail = (TrailField(trail_params, world.bounds, periodic_x=world.periodic_x,
                            parallel=sim.parallel) if trail_params.enabled else None)
        what = "map"
        grid = grid_of(world)
    except MemoryError:
        raise RequestError(f"{what}: out of memory while building the new world "
                           f"(lower its size or resolution, or raise "
                           f"{limits.MEMORY_BUDGET_ENV}); the old world is kept") from None
    except ValueError as e:
        raise RequestError(f"{what}: {e}") from None
    return Prepared(world, plan, trail, grid)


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
