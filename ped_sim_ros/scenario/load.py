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
    lattice: {}               # core.lattice_params.LatticeParams fields (active_walker)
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

Here: the file, its YAML, the top-level keys, the model parameters, the robots and the
lattice section. The ``world`` section and the areas in it are read by world_section.py,
the ``flows`` by flows_section.py; ScenarioError and the field checks are checks.py's.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import yaml

from ped_sim_ros.core import fleet
from ped_sim_ros.core.params import PRESETS, SocialForceParams, TrailParams
from ped_sim_ros.core.spec import Yaml12Loader, kind_of, show, show_number
from ped_sim_ros.scenario import limits, safe_yaml
from ped_sim_ros.scenario.bundled import bundled, list_bundled
from ped_sim_ros.scenario.checks import Checker, ScenarioError
from ped_sim_ros.scenario.flows_section import crowd_limits, read_flow
from ped_sim_ros.scenario.lattice_section import lattice_params
from ped_sim_ros.scenario.model import Flow, Scenario, World
from ped_sim_ros.scenario.world_section import read_world

MODELS = ("social_force", "active_walker")
TOP_KEYS = ("name", "description", "seed", "duration", "model", "world", "social_force",
            "trail", "lattice", "flows", "robots", "ros", "metrics")
DEFAULT_DURATION = 60.0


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
    c = Checker(source)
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
        world = read_world(c, d["world"], Path(base_dir) if base_dir is not None else Path.cwd())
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
            f = read_flow(c, fr, f"flows[{i}]", i, world, social_force)
            if f.name in names:
                c.fail(f"flows[{i}].name", "expected a unique flow name",
                       f"{f.name!r} again (also flows[{names[f.name]}])")
            names[f.name] = i
            flows.append(f)
        crowd_limits(c, flows)
    robots = _robots(c, d.get("robots"), world)
    return Scenario(path=path, name=name, description=description, seed=seed,
                    duration=duration, model=model, world=world, social_force=social_force,
                    trail=trail, flows=flows, lattice=dict(lattice), ros=dict(ros),
                    metrics=dict(metrics), robots=robots,
                    duration_set="duration" in d)


def _robots(c: Checker, raw, world: World | None) -> list:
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


def _params(c: Checker, section, path: str, cls):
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


def _lattice(c: Checker, lattice: dict, seed: int) -> None:
    """model active_walker: the lattice section as core.lattice_params.LatticeParams, and its
    size, walkers and work within the limits (``ped-sim check`` refuses what the run
    would)."""
    try:
        params = lattice_params(dict(lattice), default_seed=seed)
    except (ValueError, TypeError) as e:
        head, _, rest = str(e).partition(": ")
        raise ScenarioError(c.source, head if rest else "lattice", rest or str(e)) from None
    c.bounded(limits.check_lattice, params)
    c.bounded(limits.check_seed, params.seed, "lattice.seed")
