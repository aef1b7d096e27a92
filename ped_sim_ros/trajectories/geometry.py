"""The walkable area of a world as one polygon with holes (what JuPedSim and PedPy use).

Our worlds (scenario/model.py ``World``, core/sim.py ``Simulation``) are a bounds
rectangle, zero-thickness walls (open polylines), obstacles (closed polygons) and
optionally the blocked cells of an occupancy map. JuPedSim's SQLite format and PedPy's
``WalkableArea`` want a single polygon with holes, so:

1. every wall segment, obstacle edge and map-cell outline, clipped to the bounds, and
   the four edges of the bounds are noded into one planar line arrangement;
2. its faces (``shapely.polygonize``) are the regions a walker cannot leave without
   crossing a line: rooms, corridors, obstacle interiors, blocked map components;
3. the walkable area is the union of the faces that hold at least one of the given
   points (the recorded positions): obstacle interiors and unreachable pockets behind
   walls hold none and drop out, obstacles inside a room become its holes.

A dangling wall (one that closes no face) has no area and stays inside the polygon.
Walkers on both sides of a closed wall (two visited faces sharing an edge) give one
polygon without that wall (a zero-thickness wall between two walkable faces has no
area to cut out), with a ``GeometryWarning``; visited regions that do not touch at
all cannot be one polygon: that raises ``TrajectoryError``.

Periodic corridors: the faces are those of one period (the bounds), chosen with the
positions wrapped into it; ``Polygon.repeated_x`` (table.py) joins copies shifted by
whole periods for unwrapped tracks.
"""
from __future__ import annotations

import numpy as np

from ped_sim_ros.core.borders import grid_outline_segments

from .table import Polygon, TrajectoryError


class GeometryWarning(UserWarning):
    """The walkable area is coarser than the world (walls between visited regions)."""


def _shapely():
    try:
        import shapely
    except ImportError:  # pragma: no cover - shapely is an install requirement
        raise TrajectoryError("walkable area: needs the shapely package "
                              "(pip install shapely)") from None
    return shapely


def walkable_area(bounds, segments, points, what: str = "world") -> Polygon:
    """Union of the faces of (bounds edges + ``segments`` (M, 4) rows x0 y0 x1 y1) that
    contain one of ``points`` (N, 2); see the module docstring."""
    shapely = _shapely()
    x0, y0, x1, y1 = (float(v) for v in bounds)
    if not (x0 < x1 and y0 < y1):
        raise TrajectoryError(f"{what}: bounds: expected xmin < xmax and ymin < ymax, "
                              f"got {tuple(bounds)}")
    box = shapely.box(x0, y0, x1, y1)
    segs = np.asarray(segments, float).reshape(-1, 4)
    segs = segs[np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]) > 0]
    pts = np.asarray(points, float).reshape(-1, 2)
    if not len(pts):
        raise TrajectoryError(f"{what}: expected positions to tell the walkable faces, "
                              "got none")
    if not len(segs):
        return Polygon.rect(x0, y0, x1, y1)
    lines = shapely.linestrings(segs.reshape(-1, 2, 2))
    lines = shapely.intersection(lines, box)
    lines = lines[~shapely.is_empty(lines)]
    noded = shapely.union_all(np.concatenate([lines, [box.exterior]]))
    faces = np.asarray(shapely.get_parts(shapely.polygonize(shapely.get_parts(noded))))
    # a few thousand distinct places are plenty to tell which faces are visited
    pts = np.unique(np.round(pts, 2), axis=0)
    keep = [f for f in faces if shapely.contains_xy(f, pts[:, 0], pts[:, 1]).any()]
    if not keep:
        raise TrajectoryError(f"{what}: expected positions inside the bounds "
                              f"{(x0, y0, x1, y1)}, got none inside any region")
    area = shapely.union_all(keep)
    if len(keep) > 1 and area.geom_type == "Polygon":
        import warnings
        warnings.warn(f"{what}: walkers in {len(keep)} regions closed off by walls; the "
                      "walkable area joins them (the walls between them are not in it)",
                      GeometryWarning, stacklevel=3)
    area = shapely.normalize(shapely.make_valid(area))
    if area.geom_type != "Polygon":
        parts = shapely.get_parts(area)
        raise TrajectoryError(f"{what}: walkable area: expected one connected region, got "
                              f"{len(parts)} separated by walls (JuPedSim and PedPy take "
                              "one polygon)")
    return Polygon.from_shapely(area)


def world_segments(world) -> np.ndarray:
    """All border segments of a scenario ``World``: walls, obstacle outlines and the
    outline of the blocked cells of its map (as the simulator builds them)."""
    segs = [np.asarray(world.segments(), float).reshape(-1, 4)]
    if world.map is not None:
        m = world.map
        ms, _ = grid_outline_segments(m.occupied_mask(), m.origin[0], m.origin[1],
                                      m.resolution)
        segs.append(np.asarray(ms, float).reshape(-1, 4))
    return np.concatenate(segs)


def area_of_world(world, points, what: str = "world") -> Polygon:
    """``walkable_area`` of a scenario ``World`` and positions (wrapped into the bounds
    when the world is periodic)."""
    pts = wrap_points(points, world.bounds, world.periodic_x)
    return walkable_area(world.bounds, world_segments(world), pts, what)


def area_of_sim(sim, points, what: str = "simulation") -> Polygon:
    """``walkable_area`` of a core ``Simulation`` (its bounds and border segments,
    map outline included) and positions."""
    pts = wrap_points(points, sim.bounds, sim.periodic_x)
    return walkable_area(sim.bounds, sim.segments, pts, what)


def wrap_points(points, bounds, periodic_x: bool) -> np.ndarray:
    p = np.array(points, float).reshape(-1, 2)
    if periodic_x:
        x0, x1 = float(bounds[0]), float(bounds[2])
        p[:, 0] = x0 + np.mod(p[:, 0] - x0, x1 - x0)
    return p
