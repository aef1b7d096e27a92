"""The ``world`` section of a scenario (bounds, walls, obstacles, a Nav2 map), and the
places in it: an area of a flow's source or goal, checked against the world.

``read_world`` returns the model's ``World``: bounds (from the section, or the map's
extent), open wall polylines, closed obstacle polygons, the map grid; counts and
coordinates within scenario/limits.py's bounds. ``read_area`` reads one area spec
(core.geometry.Area); ``check_place`` refuses one outside the bounds, a point on a wall
or an area without walkable space; ``probe_points`` are the points it tests.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ped_sim_ros.core.geometry import Area, point_in_polygon, polyline_segments
from ped_sim_ros.core.maps import MapError
from ped_sim_ros.scenario.nav2_map import check_map_file, load_nav2_map
from ped_sim_ros.core.space import nearest_on_segments
from ped_sim_ros.core.spec import SpecError, kind_of, parse_numbers, parse_points, show
from ped_sim_ros.scenario import limits
from ped_sim_ros.scenario.checks import Checker, ScenarioError
from ped_sim_ros.scenario.model import World

WORLD_KEYS = ("bounds", "periodic_x", "walls", "obstacles", "map")
#: A point source or goal closer than this to a wall is "on the wall" [P]: 1 cm, far
#: below any walker spacing, only catches points placed on the line itself.
ON_WALL = 0.01


def read_world(c: Checker, raw, base_dir: Path) -> World:
    w = c.mapping(raw, "world", WORLD_KEYS)
    grid = None
    map_file = None
    if w.get("map") is not None:
        map_file = c.string(w["map"], "world.map")
        mp = Path(os.path.expanduser(map_file))
        mp = mp if mp.is_absolute() else base_dir / mp
        if not mp.is_file():
            c.fail("world.map", "expected an existing Nav2 map YAML file (relative to the "
                   "scenario file)", f"{map_file!r} (no such file {mp})")
        c.bounded(check_map_file, mp)
        try:
            grid = load_nav2_map(mp)
        except MapError as e:
            raise ScenarioError(c.source, "world.map", f"map file {e}") from None
    if "bounds" in w and w["bounds"] is not None:
        try:
            bounds = tuple(parse_numbers(w["bounds"], 4, "", "[xmin, ymin, xmax, ymax]"))
        except SpecError as e:
            c.spec("world.bounds", e)
        if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
            c.fail("world.bounds", "expected [xmin, ymin, xmax, ymax] with xmin < xmax and "
                   "ymin < ymax", show(w["bounds"]))
        c.bounded(limits.check_bounds, bounds)
    elif grid is not None:
        bounds = grid.bounds()
        c.bounded(limits.check_bounds, bounds, "world.map")
    else:
        c.fail("world.bounds", "expected [xmin, ymin, xmax, ymax] (required unless "
               "world.map gives the extent)", "nothing")
    periodic = c.boolean(w.get("periodic_x", False), "world.periodic_x")

    walls = []
    walls_raw = _point_lists(c, w, "walls", "polylines")
    c.bounded(limits.check_count, "world.walls", walls_raw, limits.MAX_SEGMENTS,
              "wall polylines")
    n_segments = 0
    for i, line in enumerate(walls_raw):
        c.bounded(limits.check_count, f"world.walls[{i}]", line, limits.MAX_SEGMENTS + 1,
                  "points")
        try:
            walls.append(parse_points(line, "", 2, "a polyline of at least 2 points "
                                      "[[x, y], ...]"))
        except SpecError as e:
            c.spec(f"world.walls[{i}]", e)
        c.bounded(limits.check_coords, f"world.walls[{i}]", walls[-1])
        n_segments += len(walls[-1]) - 1
        c.bounded(limits.at_most, "world.walls", n_segments, limits.MAX_SEGMENTS,
                  "wall and obstacle segments in total")
    obstacles = []
    obs_raw = _point_lists(c, w, "obstacles", "polygons")
    c.bounded(limits.check_count, "world.obstacles", obs_raw, limits.MAX_OBSTACLES,
              "obstacles")
    for i, poly in enumerate(obs_raw):
        c.bounded(limits.check_count, f"world.obstacles[{i}]", poly,
                  limits.MAX_POLYGON_VERTICES, "polygon vertices")
        c.bounded(limits.check_coords, f"world.obstacles[{i}]", poly)
        try:
            area = Area("polygon", poly)
        except SpecError as e:
            e.field = e.field[len("polygon"):] if e.field.startswith("polygon") else e.field
            c.spec(f"world.obstacles[{i}]", e)
        obstacles.append(area.vertices)
        n_segments += len(area.vertices)
        c.bounded(limits.at_most, "world.obstacles", n_segments, limits.MAX_SEGMENTS,
                  "wall and obstacle segments in total")
    return World(bounds=bounds, walls=walls, obstacles=obstacles, map=grid,
                 periodic_x=periodic, map_file=map_file)


def _point_lists(c: Checker, w: dict, key: str, what: str) -> list:
    """world.walls / world.obstacles: a list (empty if absent) of point lists."""
    raw = w.get(key) or []
    if not isinstance(raw, list):
        c.fail(f"world.{key}", f"expected a list of {what} [[x, y], ...]",
               f"{kind_of(raw)} {show(raw)}")
    return raw


def read_area(c: Checker, raw, path: str) -> Area:
    if isinstance(raw, dict) and len(raw) == 1:
        kind, coords = next(iter(raw.items()))
        if kind == "polygon":
            c.bounded(limits.check_count, f"{path}.polygon", coords,
                      limits.MAX_POLYGON_VERTICES, "polygon vertices")
        c.bounded(limits.check_coords, f"{path}.{kind}", coords)
    try:
        return Area.from_spec(raw)
    except SpecError as e:
        c.spec(path, e)


def check_place(c: Checker, world: World, area: Area, path: str) -> None:
    """A source or goal must lie in the bounds and have walkable space."""
    x0, y0, x1, y1 = world.bounds
    bx0, by0, bx1, by1 = area.bbox
    tol = 1e-9 * max(1.0, abs(x0), abs(x1), abs(y0), abs(y1))
    if bx0 < x0 - tol or by0 < y0 - tol or bx1 > x1 + tol or by1 > y1 + tol:
        c.fail(path, f"expected an area inside the world bounds {show(list(world.bounds))}",
               f"{show(area.to_dict())} reaching {show([bx0, by0, bx1, by1])}")
    probe = probe_points(area)
    if area.kind == "point" and len(world.walls):
        wall_segs = np.concatenate([polyline_segments(wl) for wl in world.walls])
        _, d, k = nearest_on_segments(probe, wall_segs)
        if d[0] < ON_WALL:
            owner = np.concatenate([np.full(len(polyline_segments(wl)), i)
                                    for i, wl in enumerate(world.walls)])[k[0]]
            c.fail(path, "expected a point off the walls", f"{show(area.to_dict())} on "
                   f"world.walls[{owner}]")
    for i, poly in enumerate(world.obstacles):
        if point_in_polygon(probe, poly).all():
            c.fail(path, "expected an area with walkable space", f"{show(area.to_dict())} "
                   f"inside world.obstacles[{i}]")
    if world.map is not None:
        if world.map.blocked_at(probe).all():
            c.fail(path, "expected an area with walkable space", f"{show(area.to_dict())} on "
                   f"occupied or unknown cells of the map {world.map_file}")
    if world.blocked(probe).all():
        c.fail(path, "expected an area with walkable space", f"{show(area.to_dict())} "
               "covered by obstacles and blocked map cells")


def probe_points(area: Area, n: int = 21) -> np.ndarray:
    """Deterministic points covering the area (a grid over its bbox, kept inside)."""
    if area.kind == "point":
        return np.array([area.coords], dtype=np.float64)
    x0, y0, x1, y1 = area.bbox
    gx, gy = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    pts = np.stack([gx.ravel(), gy.ravel()], 1)
    pts = np.concatenate([pts[area.contains(pts)], area.center[None, :]])
    return pts[area.contains(pts)]
