"""Scenario files: the YAML schema, its loader and its validation.

A scenario says what world the walkers live in, which model moves them with which
parameters, and where crowds come from and go to. ``load_scenario(path)`` reads one,
checks every field and returns plain dataclasses (``Scenario``, ``World``, ``Flow``).
Anything wrong raises ``ScenarioError`` whose text is one line,

    <file>: <field.path>: expected <what>, got <what was there>

e.g. ``config/bad.yaml: flows[1].rate: expected a number >= 0, got -2``. Field paths use
dots and [i] indices. No traceback reaches the user of ``ped-sim check``.

Format (every key except ``world`` and ``flows`` is optional; defaults in brackets)::

    name: corridor            # [file name without .yaml]
    description: text         # ['']
    seed: 1                   # [0] integer >= 0, seeds the one RNG of a run
    duration: 120             # [60] simulated seconds, > 0
    model: social_force       # [social_force] or active_walker (lattice model; then
                              #   world and flows are optional and `lattice:` is used)
    world:
      bounds: [0, 0, 50, 10]  # xmin, ymin, xmax, ymax; optional with a map (its extent)
      periodic_x: false       # [false] x wraps around (bounds' x extent is the period)
      walls:                  # [[]] open polylines, each >= 2 points; zero thickness
        - [[0, 0], [50, 0]]
        - [[0, 10], [50, 10]]
      obstacles:              # [[]] closed simple polygons, each >= 3 vertices
        - [[20, 4], [22, 4], [22, 6], [20, 6]]
      map: maps/room.yaml     # [none] Nav2 map_server YAML, relative to this file;
                              #   walls/obstacles and a map may be combined
    social_force:             # overrides of core.params.SocialForceParams fields
      step_time: 0.4
    trail: {enabled: true, q: 5, T: 200}   # overrides of core.params.TrailParams
    lattice: {}               # core.lattice.LatticeParams fields (active_walker)
    flows:                    # social_force: at least one
      - name: east            # [flow<i>] unique
        source: {rect: [1, 1, 5, 9]}        # where walkers appear (an area, below)
        goals: [{rect: [45, 0.5, 49.5, 9.5]}]  # visited in order ...
        # direction: [1, 0]   # ... or, instead of goals, walk this way for ever
        on_arrival: remove    # [remove] after the last goal: remove | loop (back to
                              #   goals[0]) | next (keep the last goal: stay there).
                              #   Before the last goal a walker always takes the next.
        initial: 20           # [0] walkers placed uniformly in the source at t = 0
        rate: 0.5             # [0] walkers per second entering through the source
        process: poisson      # [poisson] or regular (one every 1/rate s)
        start: 0              # [0] s, first arrival time of the rate process
        stop: null            # [null = until the end] s, last arrival time
        speed: {mean: 1.34, std: 0.26, min: 0.5, max: 2.2}  # [social_force speed_*]
        goal_radius: 0.5      # [0.5] m, arrival when this close to the goal area
    robots:                   # [[]] built-in robots of the ROS node (core/fleet.py)
      - name: r1              # required; its topics are r1/cmd_vel, r1/odom, r1/scan ...
        start: [2, 5, 0]      # required: x, y, yaw; the footprint clear of the walls
        model: diff_drive     # radius, limits, goal, frames, sensors: docs/scenario_format.md
    ros: {publish_rate: 20, trail_rate: 2, frame_id: map}   # free, for the ROS nodes
    metrics: {}               # free, for the experiments

Areas: ``{rect: [x0, y0, x1, y1]}``, ``{circle: [x, y, r]}``, ``{point: [x, y]}``,
``{polygon: [[x, y], ...]}`` (see ``core.geometry.Area``). A flow needs initial > 0 or
rate > 0. Sources and goals must lie inside the world bounds and contain walkable space
(not entirely inside an obstacle or on blocked map cells; a point not on a wall); a
flow's first goal must differ from its source. Initial walkers are placed uniformly in
the source area (blocked places are the spawner's to reject).

Full description with examples: docs/scenario_format.md.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import os
from pathlib import Path

import numpy as np
import yaml

from ped_sim_ros.core import fleet
from ped_sim_ros.core.geometry import Area, point_in_polygon, polyline_segments
from ped_sim_ros.core.maps import MapError, load_nav2_map
from ped_sim_ros.core.params import PRESETS, SocialForceParams, TrailParams
from ped_sim_ros.core.space import nearest_on_segments
from ped_sim_ros.core.spec import (
    SpecError, Yaml12Loader, is_number, kind_of, parse_numbers, parse_points, show,
    show_number,
)
from ped_sim_ros.scenario import limits, safe_yaml
from ped_sim_ros.scenario.bundled import bundled, list_bundled
from ped_sim_ros.scenario.limits import LimitError
from ped_sim_ros.scenario.model import DEFAULT_GOAL_RADIUS, Flow, Scenario, World

MODELS = ("social_force", "active_walker")
ON_ARRIVAL = ("remove", "next", "loop")
PROCESSES = ("poisson", "regular")
TOP_KEYS = ("name", "description", "seed", "duration", "model", "world", "social_force",
            "trail", "lattice", "flows", "robots", "ros", "metrics")
WORLD_KEYS = ("bounds", "periodic_x", "walls", "obstacles", "map")
FLOW_KEYS = ("name", "source", "goals", "direction", "on_arrival", "initial", "rate",
             "process", "start", "stop", "speed", "goal_radius")
SPEED_KEYS = ("mean", "std", "min", "max")
DEFAULT_DURATION = 60.0
#: A point source or goal closer than this to a wall is "on the wall" [P]: 1 cm, far
#: below any walker spacing, only catches points placed on the line itself.
ON_WALL = 0.01
#: Characters of an error message after the file name and field (a line of a terminal
#: or two; values in it are already cut by ``show``).
MESSAGE_LIMIT = 300


class ScenarioError(Exception):
    """A scenario that cannot be used. ``str`` is one line:
    ``<file>: <field.path>: <expected ...>, got <...>``."""

    def __init__(self, source: str, path: str, message: str):
        self.source = str(source)
        self.path = path
        if len(message) > MESSAGE_LIMIT:  # one readable line, whatever a value renders to
            message = message[:MESSAGE_LIMIT - 3] + "..."
        self.message = message
        super().__init__(f"{self.source}: {path}: {message}" if path
                         else f"{self.source}: {message}")


# --------------------------------------------------------------------------- checks
class _Checker:
    """Validation helpers that know the file name; each failure is a ScenarioError."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, expected: str, got: str):
        raise ScenarioError(self.source, path, f"{expected}, got {got}")

    def mapping(self, value, path: str, allowed=None, required=()) -> dict:
        if value is None:
            value = {}
        if not isinstance(value, dict):
            self.fail(path or "(top level)", "expected a mapping of keys",
                      f"{kind_of(value)} {show(value)}")
        if allowed is not None:
            for k in value:
                if k not in allowed:
                    hint = difflib.get_close_matches(str(k), allowed, n=1)
                    hint = f" (did you mean {hint[0]!r}?)" if hint else ""
                    self.fail(_join(path, str(k)), f"expected one of the keys "
                              f"{', '.join(allowed)}", f"unknown key {show(k)}{hint}")
        for k in required:
            if k not in value:
                self.fail(_join(path, k), "expected a value (required)", "nothing")
        return value

    def number(self, value, path: str, lo=None, lo_open=False, hi=None) -> float:
        bound = ""
        if lo is not None:
            bound = f" {'>' if lo_open else '>='} {show_number(lo)}"
        if hi is not None:
            bound += f"{' and' if bound else ''} <= {show_number(hi)}"
        expected = f"expected a number{bound}"
        if not is_number(value):
            self.fail(path, expected, f"{kind_of(value)} {show(value)}")
        v = float(value)
        if not math.isfinite(v):
            self.fail(path, expected.replace("a number", "a finite number"), show(v))
        if lo is not None and (v < lo or (lo_open and v == lo)):
            self.fail(path, expected, show(value))
        if hi is not None and v > hi:
            self.fail(path, expected, show(value))
        return v

    def integer(self, value, path: str, lo: int = 0, hi: int | None = None) -> int:
        ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
        if isinstance(value, float) and math.isfinite(value) and value == int(value):
            ok = True
        expected = f"expected an integer >= {lo}" + (f" and <= {hi}" if hi is not None else "")
        if not ok:
            self.fail(path, expected, f"{kind_of(value)} {show(value)}")
        if int(value) < lo or (hi is not None and int(value) > hi):
            self.fail(path, expected, show(value))
        return int(value)

    def boolean(self, value, path: str) -> bool:
        if not isinstance(value, bool):
            self.fail(path, "expected true or false", f"{kind_of(value)} {show(value)}")
        return value

    def string(self, value, path: str, choices=None) -> str:
        if choices is not None:
            if not isinstance(value, str) or value not in choices:
                self.fail(path, f"expected one of {', '.join(choices)}", show(value))
            return value
        if not isinstance(value, str):
            self.fail(path, "expected a string", f"{kind_of(value)} {show(value)}")
        return value

    def spec(self, base: str, err: SpecError):
        """Re-raise a geometry SpecError under the field path ``base``."""
        raise ScenarioError(self.source, _join(base, err.field),
                            f"{err.expected}, got {err.got}") from None

    def bounded(self, check, *args):
        """Run a ``limits`` check; its LimitError becomes a ScenarioError."""
        try:
            return check(*args)
        except LimitError as e:
            raise ScenarioError(self.source, e.field, f"{e.expected}, got {e.got}") from None


def _join(path: str, key: str) -> str:
    if not key:
        return path
    if not path:
        return key
    return f"{path}{key}" if key.startswith("[") else f"{path}.{key}"


# --------------------------------------------------------------------------- loading
class _UniqueKeyLoader(safe_yaml.BoundedComposer, Yaml12Loader):
    """SafeLoader that refuses a key given twice in one mapping (PyYAML keeps the last
    silently, which hides typos), reads YAML 1.2 floats such as ``1e-3`` and bounds
    size, nesting and alias expansion (``safe_yaml``)."""


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            continue  # the base constructor reports unhashable keys itself
        if key in seen:
            raise _DuplicateKey(key, key_node.start_mark.line + 1, seen[key])
        seen[key] = key_node.start_mark.line + 1
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


class _DuplicateKey(Exception):
    def __init__(self, key, line, first):
        self.key, self.line, self.first = key, line, first


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_mapping)


def parse_yaml(text: str, source: str):
    """YAML text -> Python data; parse errors become a ScenarioError with the line."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
    except _DuplicateKey as e:
        raise ScenarioError(source, f"line {e.line}", f"expected each key once per mapping, "
                            f"got {show(e.key)} again (first on line {e.first})") from None
    except safe_yaml.YamlLimitError as e:
        raise ScenarioError(source, f"line {e.line}", e.message) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None) or getattr(e, "context_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "(YAML)"
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ScenarioError(source, where, f"expected valid YAML, got a syntax error: "
                            f"{' '.join(str(problem).split())}") from None


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file. ``path`` may also be the name of a bundled
    scenario (``lanes``, ``door``, ...) when no such file exists."""
    p = Path(path)
    if p.is_dir():
        raise ScenarioError(str(path), "", "expected a scenario file, got a directory")
    if not p.is_file():
        name = str(path)
        if os.sep not in name and "/" not in name:
            try:
                p = Path(bundled(name))
            except FileNotFoundError:
                pass
        if not p.is_file():
            known = ", ".join(list_bundled()) or "none found"
            raise ScenarioError(str(path), "", f"expected an existing scenario file (or a "
                                f"bundled name: {known}), got no such file")
    source = str(path) if Path(path).is_file() else str(p)
    size = p.stat().st_size
    if size > limits.MAX_FILE_BYTES:
        raise ScenarioError(source, "", f"expected a scenario file of at most "
                            f"{limits.MAX_FILE_BYTES} bytes, got {size} bytes")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(source, "", f"expected a readable UTF-8 text file, got "
                            f"{type(e).__name__}: {e}") from None
    data = parse_yaml(text, source)
    if data is None:
        raise ScenarioError(source, "(top level)", "expected a mapping of scenario keys "
                            f"({', '.join(TOP_KEYS)}), got an empty document")
    return scenario_from_dict(data, source=source, base_dir=p.parent, path=str(p))


def scenario_from_dict(data, source: str = "<dict>", base_dir=None,
                       path: str | None = None) -> Scenario:
    """Validate a scenario given as Python data (e.g. from a ROS parameter or a test).
    ``base_dir`` resolves a relative ``world.map`` (default: the current directory)."""
    c = _Checker(source)
    d = c.mapping(data, "", TOP_KEYS)
    model = c.string(d.get("model", "social_force"), "model", MODELS)
    default_name = Path(path).stem if path else "scenario"
    name = c.string(d.get("name", default_name), "name")
    description = c.string(d.get("description", "") or "", "description")
    seed = c.integer(d.get("seed", 0), "seed", 0, limits.SEED_MAX)
    duration = c.number(d.get("duration", DEFAULT_DURATION), "duration", 0.0, lo_open=True)

    social_force = _params(c, d.get("social_force"), "social_force", SocialForceParams)
    if model == "social_force":
        c.bounded(limits.check_steps, "duration", duration, social_force.dt)
    trail_sec = c.mapping(d.get("trail"), "trail",
                          [f.name for f in dataclasses.fields(TrailParams)])
    if "enabled" in trail_sec:
        c.boolean(trail_sec["enabled"], "trail.enabled")
    trail = _params(c, trail_sec, "trail", TrailParams)
    lattice = c.mapping(d.get("lattice"), "lattice")
    if model == "active_walker":
        _lattice(c, lattice, seed)
    ros = c.mapping(d.get("ros"), "ros")
    metrics = c.mapping(d.get("metrics"), "metrics")

    flows_raw = d.get("flows")
    world = None
    if "world" in d or model == "social_force":
        if "world" not in d:
            c.fail("world", "expected a value (required for model social_force)", "nothing")
        world = _world(c, d["world"], Path(base_dir) if base_dir is not None else Path.cwd())
        c.bounded(limits.check_trail, trail, world.bounds)
    flows: list[Flow] = []
    if model == "social_force" or flows_raw is not None:
        if flows_raw is None:
            c.fail("flows", "expected a list of at least one flow (required for model "
                   "social_force)", "nothing")
        if not isinstance(flows_raw, list):
            c.fail("flows", "expected a list of flows", f"{kind_of(flows_raw)} {show(flows_raw)}")
        if model == "social_force" and not flows_raw:
            c.fail("flows", "expected a list of at least one flow", "an empty list")
        if flows_raw and world is None:
            c.fail("world", "expected a value (flows need a world)", "nothing")
        c.bounded(limits.check_count, "flows", flows_raw, limits.MAX_FLOWS, "flows")
        names: dict[str, int] = {}
        for i, fr in enumerate(flows_raw):
            f = _flow(c, fr, f"flows[{i}]", i, world, social_force)
            if f.name in names:
                c.fail(f"flows[{i}].name", "expected a unique flow name",
                       f"{f.name!r} again (also flows[{names[f.name]}])")
            names[f.name] = i
            flows.append(f)
        _crowd_limits(c, flows)
    robots = _robots(c, d.get("robots"), world)
    return Scenario(path=path, name=name, description=description, seed=seed,
                    duration=duration, model=model, world=world, social_force=social_force,
                    trail=trail, flows=flows, lattice=dict(lattice), ros=dict(ros),
                    metrics=dict(metrics), robots=robots,
                    duration_set="duration" in d)


def _robots(c: _Checker, raw, world: World | None) -> list:
    """The ``robots:`` section (core/fleet.py's vocabulary); every start inside the
    bounds with its footprint clear of walls, obstacles and blocked map cells."""
    if raw is None:
        return []
    try:
        robots = fleet.parse_robots(raw, "robots")
    except ValueError as e:
        raise ScenarioError(c.source, "", str(e)) from None
    for i, r in enumerate(robots):
        x, y, _ = r.start
        if world is None:
            c.fail("robots", "expected a world for the robots to stand in", "none")
        if world.blocked(np.array([[x, y]]), clearance=r.spec.radius)[0]:
            c.fail(f"robots[{i}].start", f"expected a start inside the world bounds with the "
                   f"footprint (radius {show_number(r.spec.radius)} m) clear of walls, "
                   "obstacles and blocked map cells", show(list(r.start)))
    return robots


def _params(c: _Checker, section, path: str, cls):
    """Construct a params dataclass from overrides; its ValueError gets a field path."""
    names = [f.name for f in dataclasses.fields(cls)]
    presets = cls is SocialForceParams   # the named sets of params.PRESETS
    sec = c.mapping(section, path, names + (["preset"] if presets else []))
    try:
        if presets and "preset" in sec:
            sec = dict(sec)
            name = sec.pop("preset")
            if name not in PRESETS:
                raise ScenarioError(c.source, f"{path}.preset",
                                    f"expected one of {', '.join(PRESETS)}, got {name!r}")
            return cls.preset(name, **sec)
        return cls(**sec)
    except ValueError as e:
        msg = str(e)
        head, _, rest = msg.partition(": ")
        if head in names and rest:
            raise ScenarioError(c.source, f"{path}.{head}", rest) from None
        raise ScenarioError(c.source, path, msg) from None


def _world(c: _Checker, raw, base_dir: Path) -> World:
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
        c.bounded(limits.check_map_file, mp)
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


def _point_lists(c: _Checker, w: dict, key: str, what: str) -> list:
    """world.walls / world.obstacles: a list (empty if absent) of point lists."""
    raw = w.get(key) or []
    if not isinstance(raw, list):
        c.fail(f"world.{key}", f"expected a list of {what} [[x, y], ...]",
               f"{kind_of(raw)} {show(raw)}")
    return raw


def _area(c: _Checker, raw, path: str) -> Area:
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


def _check_place(c: _Checker, world: World, area: Area, path: str) -> None:
    """A source or goal must lie in the bounds and have walkable space."""
    x0, y0, x1, y1 = world.bounds
    bx0, by0, bx1, by1 = area.bbox
    tol = 1e-9 * max(1.0, abs(x0), abs(x1), abs(y0), abs(y1))
    if bx0 < x0 - tol or by0 < y0 - tol or bx1 > x1 + tol or by1 > y1 + tol:
        c.fail(path, f"expected an area inside the world bounds {show(list(world.bounds))}",
               f"{show(area.to_dict())} reaching {show([bx0, by0, bx1, by1])}")
    probe = _probe_points(area)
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


def _probe_points(area: Area, n: int = 21) -> np.ndarray:
    """Deterministic points covering the area (a grid over its bbox, kept inside)."""
    if area.kind == "point":
        return np.array([area.coords], dtype=np.float64)
    x0, y0, x1, y1 = area.bbox
    gx, gy = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    pts = np.stack([gx.ravel(), gy.ravel()], 1)
    pts = np.concatenate([pts[area.contains(pts)], area.center[None, :]])
    return pts[area.contains(pts)]


def _flow(c: _Checker, raw, path: str, index: int, world: World,
          sf: SocialForceParams) -> Flow:
    f = c.mapping(raw, path, FLOW_KEYS, required=("source",))
    name = c.string(f.get("name", f"flow{index}"), f"{path}.name")
    source = _area(c, f["source"], f"{path}.source")
    _check_place(c, world, source, f"{path}.source")

    has_goals = f.get("goals") is not None
    has_dir = f.get("direction") is not None
    if has_goals == has_dir:
        c.fail(path, "expected exactly one of goals (a list of areas) or direction [dx, dy]",
               "both" if has_goals else "neither")
    goals: list[Area] = []
    direction = None
    if has_goals:
        g = f["goals"]
        if isinstance(g, dict):
            c.fail(f"{path}.goals", "expected a list of areas, e.g. [{rect: [...]}]",
                   f"a single mapping {show(g)} (put it in [ ])")
        if not isinstance(g, list) or not g:
            c.fail(f"{path}.goals", "expected a non-empty list of areas",
                   f"{kind_of(g)} {show(g)}")
        c.bounded(limits.check_count, f"{path}.goals", g, limits.MAX_DESTINATIONS, "goals")
        for k, graw in enumerate(g):
            gp = f"{path}.goals[{k}]"
            goal = _area(c, graw, gp)
            _check_place(c, world, goal, gp)
            prev = source if k == 0 else goals[-1]
            if goal == prev:
                c.fail(gp, f"expected a goal different from the {'source' if k == 0 else 'previous goal'}",
                       f"the same area {show(goal.to_dict())}")
            goals.append(goal)
    else:
        try:
            dx, dy = parse_numbers(f["direction"], 2, "", "[dx, dy]")
        except SpecError as e:
            c.spec(f"{path}.direction", e)
        norm = math.hypot(dx, dy)
        if norm == 0:
            c.fail(f"{path}.direction", "expected a non-zero vector [dx, dy]",
                   show(f["direction"]))
        direction = (dx / norm, dy / norm)

    on_arrival = c.string(f.get("on_arrival", "remove"), f"{path}.on_arrival", ON_ARRIVAL)
    initial = c.integer(f.get("initial", 0), f"{path}.initial", 0, limits.MAX_WALKERS)
    c.bounded(_check_density, f"{path}.initial", initial, world, source)
    rate = c.number(f.get("rate", 0.0), f"{path}.rate", 0.0, hi=limits.MAX_RATE)
    if initial == 0 and rate == 0:
        c.fail(path, "expected initial > 0 or rate > 0 (a flow that brings walkers)",
               "initial 0 and rate 0")
    process = c.string(f.get("process", "poisson"), f"{path}.process", PROCESSES)
    t_max = limits.MAX_STEPS * sf.dt
    start = c.number(f.get("start", 0.0), f"{path}.start", 0.0, hi=t_max)
    stop = f.get("stop")
    if stop is not None:
        stop = c.number(stop, f"{path}.stop", start, hi=t_max)
    speed = _speed(c, f.get("speed"), f"{path}.speed", sf)
    goal_radius = c.number(f.get("goal_radius", DEFAULT_GOAL_RADIUS), f"{path}.goal_radius",
                           0.0, hi=limits.MAX_GOAL_RADIUS)
    return Flow(name=name, source=source, goals=goals, direction=direction,
                on_arrival=on_arrival, initial=initial, rate=rate, process=process,
                start=start, stop=stop, speed=speed, goal_radius=goal_radius)


def _check_density(field: str, initial: int, world: World, source: Area) -> None:
    """Initial walkers fit into the free part of the source: at most MAX_DENSITY per m^2
    (at least one walker, e.g. on a point)."""
    if initial <= 1:
        return
    probe = _probe_points(source)
    free = source.area * (float(np.mean(~world.blocked(probe))) if len(probe) else 0.0)
    room = max(1, int(limits.MAX_DENSITY * free))
    if initial > room:
        raise LimitError(field, f"expected at most {limits.MAX_DENSITY:g} walkers per m^2 of "
                         f"free source area ({free:.4g} m^2: {room} walkers)", str(initial))


def _crowd_limits(c: _Checker, flows: list) -> None:
    """Limits over all flows: the initial crowd and the distinct destinations."""
    total = sum(f.initial for f in flows)
    if total > limits.MAX_WALKERS:
        c.fail("flows", f"expected at most {limits.MAX_WALKERS} initial walkers in total (the "
               f"ROS node's max_walkers)", str(total))
    n = len(limits.destinations(flows))
    if n > limits.MAX_DESTINATIONS:
        c.fail("flows", f"expected at most {limits.MAX_DESTINATIONS} distinct destinations "
               f"(goals with their goal_radius, directions; the ROS node's max_destinations)",
               str(n))


def _lattice(c: _Checker, lattice: dict, seed: int) -> None:
    """model active_walker: the lattice section as core.lattice.LatticeParams, and its
    size, walkers and work within the limits (``ped-sim check`` refuses what the run
    would)."""
    from ped_sim_ros.studies.nondirected import lattice_params_from_scenario
    try:
        params = lattice_params_from_scenario({"model": "active_walker", "seed": seed,
                                               "lattice": dict(lattice)})
    except (ValueError, TypeError) as e:
        head, _, rest = str(e).partition(": ")
        raise ScenarioError(c.source, head if rest else "lattice", rest or str(e)) from None
    c.bounded(limits.check_lattice, params)
    c.bounded(limits.check_seed, params.seed, "lattice.seed")


def _speed(c: _Checker, raw, path: str, sf: SocialForceParams) -> dict:
    s = c.mapping(raw, path, SPEED_KEYS)
    out = {}
    for k in SPEED_KEYS:
        if k in s:
            out[k] = c.number(s[k], f"{path}.{k}", 0.0, lo_open=(k in ("mean", "max")), hi=10.0)
    lo = out.get("min", sf.speed_min)
    hi = out.get("max", sf.speed_max)
    if lo > hi:
        c.fail(f"{path}.min" if "min" in out else f"{path}.max",
               f"expected speed min <= max ({show_number(lo)} > {show_number(hi)})",
               f"min {show_number(lo)}, max {show_number(hi)}")
    return out
