"""Every bound on what a scenario may ask for, and the memory a scenario needs.

One definition for the scenario loader (``ped-sim check`` refuses what ``run`` would
choke on), the CLI overrides (``--duration``, ``--seed``) and the ROS node and its
services (some of which still declare a number of their own: it is the one here, see
the comment of each). The node's run-time requests (spawn, set_map, parameter changes)
are bounded by the section "the simulation node" at the end: the density, world area,
map cells and memory budget of the scenario files, the node's own measured bytes per
walker and per set_map cell, and one spawn request's walkers. docs/limits.md lists
them all.

Nothing here imports the rest of the package at module level, so any layer (core,
scenario, ros) may import it. Failures raise ``LimitError`` (``field: expected ...,
got ...``), which the loader prefixes with the file name.

The memory estimate (``estimate_memory``) adds up what a run allocates: a fixed base
(interpreter, numpy, numba and its compiled kernels), the walkers (the live crowd is
at most ``MAX_WALKERS``, the cap the ROS node and the headless run share) and every
grid: route fields (one per goal when there are borders), the border bucket grid, the
neighbour cell list, the trail grid, the Nav2 map and its outline, the map topic of the
ROS node, the lattice of the active walker model. The bytes per item were measured
(peak RSS, ``python -m ped_sim_ros.scenario.memory_probe``; numbers in docs/limits.md)
and rounded up. ``check_resources`` refuses a scenario whose estimate exceeds the
budget: ``--memory-budget`` of ``ped-sim run``/``check``, else the environment variable
``PED_SIM_MEMORY_BUDGET``, else ``DEFAULT_MEMORY_BUDGET``.
"""
from __future__ import annotations

import math
import os
import re

from ped_sim_ros.scenario.lattice_section import lattice_params

# ----------------------------------------------------------------------- files, YAML
#: Bytes of a scenario or map YAML file: the largest bundled scenario is 4 KB, a
#: 1,000-flow file ~60 KB. PyYAML (pure Python) loads 50-200 KB per second here.
MAX_FILE_BYTES = 2**20
#: Nodes (values, lists, mappings) of one YAML document, counted while it is composed:
#: a 1,000-flow scenario has ~15,000. PyYAML handles 10,000 (machine under load) to
#: 50,000 nodes per second (measured; our loader costs the same as yaml.SafeLoader), so
#: no file keeps ``check`` busy for more than 2-10 s.
MAX_YAML_NODES = 100_000
#: Nesting levels of lists and mappings in a YAML document (a polygon goal is 5 deep:
#: flows[i].goals[j].polygon[k][x]); far below Python's recursion limit.
MAX_YAML_DEPTH = 32
#: Nodes that aliases (*name) may stand for, summed over all aliases of a document: a
#: goal list shared by 1,000 flows is ~10,000; the "billion laughs" bomb is 10^12.
MAX_ALIAS_NODES = 10_000

# ----------------------------------------------------------------------- world
#: |coordinate| of any point (bounds, walls, obstacles, areas, map origin) [m]: float64
#: keeps 2e-10 m resolution there, and grid indices stay far inside int64.
MAX_COORD = 1e6
#: Area of world.bounds [m^2] (10 km x 10 km), the ROS node's too: ros/services.py
#: check_bounds (world.bounds, a set_map grid's extent) uses check_bounds below.
MAX_WORLD_AREA = 1e8
#: Wall and obstacle segments in total: a detailed building floor has ~10^4 (larger
#: geometry comes as a Nav2 map). 30,000 points take 90,000 YAML nodes.
MAX_SEGMENTS = 30_000
#: Obstacle polygons: each is tested against every source and goal in Python.
MAX_OBSTACLES = 1_000
#: Vertices of one polygon (obstacle or area): the simple-polygon test is O(k^2) in
#: Python (256 vertices: 0.4 s) and the map topic rasterises N cells x k vertices.
MAX_POLYGON_VERTICES = 256
#: Cells of a Nav2 map image, read from the image header before anything is decoded;
#: the ROS node's SetMap limit too (ros/services.py MAX_MAP_CELLS is this).
MAX_MAP_CELLS = 100_000_000
#: Smallest map resolution and ROS map-topic cell size [m]: the node's map_resolution
#: parameter range starts here.
MIN_MAP_RESOLUTION = 0.01
#: The ROS node's map topic resolution for vector walls (map_resolution default) [m].
ROS_MAP_RESOLUTION = 0.1

# ----------------------------------------------------------------------- crowd
#: Live walkers of one run: the ROS node's max_walkers default (ros/sim_node.py; the
#: parameter may be raised to what the memory budget holds, max_walkers_for); the
#: headless run refuses arrivals beyond it as the node does by default.
MAX_WALKERS = 200_000
#: Initial walkers per m^2 of free source area: Weidmann's jam density rho_max = 5.4 /m^2
#: (docs/physics.md, Empirical anchors), where the fundamental diagram's speed reaches 0.
MAX_DENSITY = 5.4
#: Arrivals per second of one flow: 5x the 19 /s of a 10 m wide bottleneck at the
#: largest measured specific flow (1.9 /(m s), docs/physics.md, Empirical anchors). The scheduler makes
#: one Python iteration per arrival.
MAX_RATE = 100.0
#: Flows of a scenario (the largest experiment has 12; each flow costs a Python loop
#: iteration per step and route fields for its goals).
MAX_FLOWS = 1_000
#: Distinct destinations (goal areas with their radius, directions): the ROS node's
#: max_destinations default (ros/sim_node.py); each costs a route field with walls.
MAX_DESTINATIONS = 256
#: goal_radius [m]: the range of the ROS node's default_goal_radius parameter.
MAX_GOAL_RADIUS = 100.0

# ----------------------------------------------------------------------- time, seeds
#: Integration steps of one run (duration / social_force.dt, or lattice steps):
#: 10^7 steps are 5.8 days of simulated time at dt = 0.05 s.
MAX_STEPS = 10_000_000
#: Largest seed: the ROS node's seed parameter range (0 .. 2^62); numpy's Generator
#: takes any integer, the lattice model up to 2^63 - 1, so this one number fits all.
SEED_MAX = 2**62

# ----------------------------------------------------------------------- grids
#: Trail grid cells: core.trail.TrailField's own limit.
MAX_TRAIL_CELLS = 50_000_000
#: Lattice sites, walkers: core.lattice_params.LatticeParams' limits.
MAX_LATTICE_SITES = 100_000_000
MAX_LATTICE_WALKERS = 10_000_000
#: Work of a lattice run, steps x (sites + LATTICE_WALKER_COST x walkers) in site-steps:
#: measured 2.7e8 site-steps/s (1000 x 1000 sites) and 1.5e7 walker-steps/s (100,000
#: walkers) on this 2-core machine under load, so a walker-step costs ~18 site-steps and
#: 1e12 site-steps take about an hour.
MAX_LATTICE_WORK = 1e12
LATTICE_WALKER_COST = 18

# ----------------------------------------------------------------------- memory
#: Budget of the estimated peak memory of a run [bytes] (24 GiB machine: a sixth).
DEFAULT_MEMORY_BUDGET = 4 * 2**30
MEMORY_BUDGET_ENV = "PED_SIM_MEMORY_BUDGET"
# Bytes per item, measured by ``python -m ped_sim_ros.scenario.memory_probe`` (peak RSS
# and peak virtual size of child processes at two sizes; docs/limits.md has the table)
# and rounded up.
#: A small headless run: RSS 154 MiB, virtual 340 MiB (interpreter, numpy, numba
#: kernels); the ROS nodes add ~100 MiB.
BASE_BYTES = 300 * 2**20
#: Per live walker of a headless run: measured 450 B (state arrays, force and neighbour
#: buffers, 200,000 walkers), rounded up. A run with the ROS node counts
#: NODE_WALKER_BYTES (the node's section below: its messages, 2.6-3.0 KB measured).
WALKER_BYTES = 1_000
#: Per cell of one route field (T, gradient, blocked mask, the stacked gradients):
#: measured 56 B per extra goal; building one adds a few bytes per cell.
ROUTE_CELL_BYTES = 64
ROUTE_BUILD_CELL_BYTES = 32
#: Route fields are built on this grid [m] (core.sim.Simulation route_resolution).
ROUTE_RESOLUTION = 0.2
#: Border bucket grid (core.world.BorderField): cells of 0.5 m, at most 8e6, int64.
BUCKET_CELLS_MAX = 8_000_000
BUCKET_CELL_BYTES = 16
#: Per border segment: the segment (4 float64), its object, its bucket entries.
SEGMENT_BYTES = 400
#: Trail grid per cell: measured 16 B virtual (potential float64, usage int64) with
#: the force coupling, 74 B with the direction coupling (visibility-smoothed field,
#: FFT convolution on a padded grid).
TRAIL_CELL_BYTES = 24
TRAIL_DIRECTION_CELL_BYTES = 96
#: Nav2 map per image cell: measured 35 B (decoding, the grid, the outline's labels).
MAP_CELL_BYTES = 48
#: ROS map topic (OccupancyMap.from_geometry) per cell: measured 1 B (the int8 grid;
#: its message copies it), plus per cell and obstacle vertex 17 B (the point-in-polygon
#: test of every cell centre).
ROS_MAP_CELL_BYTES = 8
ROS_MAP_VERTEX_BYTES = 24
#: Lattice model per site: measured 262 B (field, visit counts, neighbour table,
#: statistics); per walker (site, heading) a few bytes; a picture draws one hexagon per
#: site (matplotlib): measured 518 B per site.
LATTICE_SITE_BYTES = 320
LATTICE_WALKER_BYTES = 64
LATTICE_PICTURE_SITE_BYTES = 800


class LimitError(ValueError):
    """A value over a bound: ``field: expected ..., got ...`` (as core SpecError)."""

    def __init__(self, field: str, expected: str, got: str):
        self.field = field
        self.expected = expected
        self.got = got
        super().__init__(f"{field}: {expected}, got {got}" if field else f"{expected}, got {got}")


def fmt(x: float) -> str:
    """A bound for a message: 200000, 1e+08, 0.05."""
    x = float(x)
    if math.isfinite(x) and x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return f"{x:.3g}"


def fmt_bytes(n: float) -> str:
    n = float(n)
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n:.0f} B"


# ----------------------------------------------------------------------- simple checks
def at_most(field: str, value: float, bound: float, what: str, unit: str = "") -> None:
    """Refuse ``value > bound`` (and NaN): ``field: expected at most <bound> <what>``."""
    if not (value <= bound):
        u = f" {unit}" if unit else ""
        raise LimitError(field, f"expected at most {fmt(bound)}{u} {what}".rstrip(),
                         f"{fmt(value)}{u}")


def check_count(field: str, seq, bound: int, what: str) -> None:
    """A list no longer than ``bound`` (before its items are looked at)."""
    if isinstance(seq, (list, tuple)) and len(seq) > bound:
        raise LimitError(field, f"expected at most {bound} {what}", f"{len(seq)}")


def check_coords(field: str, values) -> None:
    """Every number of a (nested) sequence within +-MAX_COORD (NaN passes: the parsers
    refuse it with their own message, as they do values that are not numbers)."""
    import numpy as np
    try:
        a = np.abs(np.asarray(values, dtype=np.float64))
    except (TypeError, ValueError, OverflowError):
        return
    a = a[~np.isnan(a)]
    if a.size and not (a.max() <= MAX_COORD):
        raise LimitError(field, f"expected coordinates within +-{fmt(MAX_COORD)} m",
                         f"{fmt(float(a.max()))} m")


def check_bounds(bounds, field: str = "world.bounds") -> None:
    """Coordinates and area of [xmin, ymin, xmax, ymax] (finite, ordered already)."""
    check_coords(field, bounds)
    x0, y0, x1, y1 = (float(v) for v in bounds)
    area = (x1 - x0) * (y1 - y0)
    if not area <= MAX_WORLD_AREA:
        raise LimitError(field, f"expected an area of at most {fmt(MAX_WORLD_AREA)} m^2 "
                         f"(10 km x 10 km, the ROS node's limit)", f"{area:.3g} m^2")


def check_seed(value: int, field: str = "seed") -> None:
    if not 0 <= int(value) <= SEED_MAX:
        raise LimitError(field, "expected an integer in 0 .. 2^62 (the ROS seed parameter's "
                         "range)", _int_text(value))


def _int_text(v: int) -> str:
    v = int(v)
    if v.bit_length() > 64:
        return f"an integer of {len(str(abs(v))) if v.bit_length() < 10_000 else 'many'} digits"
    return str(v)


def check_steps(field: str, duration: float, dt: float, unit: str = "integration step") -> int:
    """Steps of a run of ``duration`` s at ``dt`` s per step, at most MAX_STEPS."""
    steps = duration / dt
    if not steps <= MAX_STEPS:
        raise LimitError(field, f"expected at most {fmt(MAX_STEPS)} {unit}s ({fmt(MAX_STEPS * dt)}"
                         f" s at {fmt(dt)} s per step)", f"{fmt(duration)} s = "
                         f"{steps:.3g} steps")
    return int(round(steps))


def cells(bounds, resolution: float) -> int:
    x0, y0, x1, y1 = (float(v) for v in bounds)
    return max(1, math.ceil((x1 - x0) / resolution - 1e-9)) * \
        max(1, math.ceil((y1 - y0) / resolution - 1e-9))


def check_trail(trail, bounds, field: str = "trail.resolution") -> None:
    if trail is None or not getattr(trail, "enabled", False) or bounds is None:
        return
    n = cells(bounds, trail.resolution)
    if n > MAX_TRAIL_CELLS:
        raise LimitError(field, f"expected at most {fmt(MAX_TRAIL_CELLS)} trail grid cells "
                         f"over the world bounds (a coarser resolution)",
                         f"{fmt(trail.resolution)} m: {n:.3g} cells")


def check_lattice(params, field: str = "lattice") -> None:
    """Sites, walkers and work of a LatticeParams (its own ranges are checked by it)."""
    W, H = params.size
    at_most(f"{field}.size", W * H, MAX_LATTICE_SITES, "sites (W x H)")
    at_most(f"{field}.n_walkers", params.n_walkers, MAX_LATTICE_WALKERS, "walkers")
    at_most(f"{field}.steps", params.steps, MAX_STEPS, "steps")
    work = float(W * H + LATTICE_WALKER_COST * params.n_walkers) * params.steps
    if work > MAX_LATTICE_WORK:
        raise LimitError(f"{field}.steps", f"expected at most {fmt(MAX_LATTICE_WORK)} site-steps"
                         f" of work, steps x (sites + {LATTICE_WALKER_COST} x walkers) (about "
                         f"an hour)", f"{params.steps} x ({W * H} + {LATTICE_WALKER_COST} x "
                         f"{params.n_walkers}) = {work:.3g}")


# ----------------------------------------------------------------------- memory
def memory_budget(value=None) -> int:
    """The budget in bytes: ``value`` (a number of bytes or text such as '4GiB',
    '512M'), else $PED_SIM_MEMORY_BUDGET, else DEFAULT_MEMORY_BUDGET."""
    if value is None:
        value = os.environ.get(MEMORY_BUDGET_ENV) or DEFAULT_MEMORY_BUDGET
    return parse_bytes(value)


_UNITS = {"": 1, "b": 1, "k": 2**10, "kb": 10**3, "kib": 2**10, "m": 2**20, "mb": 10**6,
          "mib": 2**20, "g": 2**30, "gb": 10**9, "gib": 2**30, "t": 2**40, "tb": 10**12,
          "tib": 2**40}


def parse_bytes(value) -> int:
    """'4GiB', '4 G', '512MB', '1e9', 4294967296 -> bytes (> 0); ValueError otherwise."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        n = float(value)
    else:
        m = re.fullmatch(r"\s*([0-9.]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*", str(value))
        if not m or m.group(2).lower() not in _UNITS:
            raise ValueError(f"memory budget: expected a size such as 4GiB, 512MiB or a "
                             f"number of bytes, got {str(value)[:40]!r}")
        n = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not (math.isfinite(n) and n > 0):
        raise ValueError(f"memory budget: expected a size > 0, got {value!r}")
    return int(n)


def peak_walkers(scenario, duration: float | None = None) -> int:
    """Upper bound of the live crowd: the initial walkers plus every arrival of the run,
    capped at MAX_WALKERS (arrivals beyond it are refused)."""
    dur = float(scenario.duration if duration is None else duration)
    n = 0.0
    for f in scenario.flows or ():
        end = dur if f.stop is None else min(f.stop, dur)
        n += f.initial + f.rate * max(0.0, end - f.start)
    return int(min(math.ceil(n), MAX_WALKERS))


def estimate_memory(scenario, duration: float | None = None, picture: bool = False,
                    ros: bool = True) -> dict:
    """Estimated peak bytes of a run by component (see the module docstring), with
    ``total``. ``ros``: a run with the ROS node (``ped-sim run`` without ``--headless``):
    its map topic, and its walkers at NODE_WALKER_BYTES each."""
    out = {"base": BASE_BYTES}
    if scenario.model == "active_walker":
        p = lattice_params(scenario.lattice, default_seed=scenario.seed)
        sites = p.size[0] * p.size[1]
        out["lattice"] = sites * LATTICE_SITE_BYTES + p.n_walkers * LATTICE_WALKER_BYTES
        if picture:
            out["lattice picture"] = sites * LATTICE_PICTURE_SITE_BYTES
        out["total"] = sum(out.values())
        return out
    w = scenario.world
    b = w.bounds
    out["walkers"] = peak_walkers(scenario, duration) * (NODE_WALKER_BYTES if ros
                                                         else WALKER_BYTES)
    segs = sum(max(len(x) - 1, 0) for x in w.walls) + sum(len(o) for o in w.obstacles)
    map_segs = 0
    if w.map is not None:
        out["map"] = w.map.width * w.map.height * MAP_CELL_BYTES
        map_segs = _outline_edges(w.map)
    out["segments"] = (segs + map_segs) * SEGMENT_BYTES
    x0, y0, x1, y1 = b
    margin = 2.0
    out["border buckets"] = min(cells((x0 - margin, y0 - margin, x1 + margin, y1 + margin),
                                      0.5), BUCKET_CELLS_MAX) * BUCKET_CELL_BYTES
    if segs + map_segs > 0:
        dests = len(destinations(scenario.flows))
        rc = cells(b, ROUTE_RESOLUTION)
        out["route fields"] = dests * rc * ROUTE_CELL_BYTES + rc * ROUTE_BUILD_CELL_BYTES
    t = scenario.trail
    if t is not None and t.enabled:
        per = TRAIL_DIRECTION_CELL_BYTES if t.coupling == "direction" else TRAIL_CELL_BYTES
        out["trail grid"] = cells(b, t.resolution) * per
    if ros:
        res = w.map.resolution if w.map is not None else ROS_MAP_RESOLUTION
        mc = cells(b, res)
        kmax = max((len(o) for o in w.obstacles), default=0)
        out["ROS map topic"] = mc * (ROS_MAP_CELL_BYTES + kmax * ROS_MAP_VERTEX_BYTES)
    if picture:
        # matplotlib's figure is fixed-size; the trail picture draws the trail grid
        out["picture"] = 100 * 2**20
    out["total"] = sum(out.values())
    return out


def _outline_edges(grid) -> int:
    """Upper bound of the map outline's segments: cell edges between blocked and free."""
    import numpy as np
    m = grid.occupied_mask()
    return int(np.count_nonzero(m[1:, :] != m[:-1, :]) + np.count_nonzero(m[:, 1:] != m[:, :-1])
               + m[0, :].sum() + m[-1, :].sum() + m[:, 0].sum() + m[:, -1].sum())


def destinations(flows) -> set:
    """Distinct destinations of flows as the ROS node counts them: (area, goal radius)
    of every goal, and each direction."""
    out = set()
    for f in flows or ():
        if f.direction is not None:
            out.add(("direction", tuple(f.direction)))
        for g in f.goals:
            out.add((g.kind, g.coords, float(f.goal_radius)))
    return out


def check_resources(scenario, duration: float | None = None, budget=None,
                    picture: bool = False, ros: bool = True) -> dict:
    """Refuse a scenario whose estimated peak memory exceeds the budget (LimitError on
    the field ``memory``). Returns the estimate."""
    limit = memory_budget(budget)
    est = estimate_memory(scenario, duration, picture=picture, ros=ros)
    if est["total"] > limit:
        parts = sorted(((v, k) for k, v in est.items() if k not in ("total", "base")),
                       reverse=True)
        top = ", ".join(f"{k} {fmt_bytes(v)}" for v, k in parts[:3] if v > 0)
        raise LimitError("memory", f"expected an estimated peak of at most {fmt_bytes(limit)} "
                         f"(--memory-budget or ${MEMORY_BUDGET_ENV})",
                         f"{fmt_bytes(est['total'])} ({top})")
    return est


# ----------------------------------------------------------------------- CLI overrides
def check_overrides(scenario, duration=None, seed=None) -> int | None:
    """``--duration`` and ``--seed`` of ``ped-sim run``. Returns the lattice steps that
    ``--duration`` asks for (model active_walker: duration / lattice.step_time, at least
    one), else None."""
    if seed is not None:
        check_seed(seed, "--seed")
    if duration is None:
        return None
    if not (math.isfinite(duration) and duration > 0):
        raise LimitError("--duration", "expected a positive number of seconds", fmt(duration))
    if scenario.model == "active_walker":
        p = lattice_params(scenario.lattice, default_seed=scenario.seed)
        steps = check_steps("--duration", duration, p.step_time, "lattice step")
        if steps < 1:
            raise LimitError("--duration", f"expected at least one lattice step "
                             f"(lattice.step_time {fmt(p.step_time)} s)", f"{fmt(duration)} s")
        check_lattice(p.replace(steps=steps), "lattice")
        return steps
    check_steps("--duration", duration, scenario.social_force.dt)
    return None


# ----------------------------------------------------------------------- the simulation node
# What a running simulation node may be asked for (ros/sim_node.py: spawn requests,
# set_map, parameter changes): the scenario files' density, world area, map cells and
# memory budget above, with what the node itself costs. Measured with ``python -m
# ped_sim_ros.bench.node_memory`` (peak resident memory of a node process; docs/limits.md,
# "The simulation node") and rounded up.
#: Walkers one spawn request places (all its items together): 200,000 were placed in
#: 0.12-0.16 s (sampling, wall clearance, reachability; 400 m x 400 m walled world, the
#: goal's route field already built), the whole request answered in 0.1-0.35 s, so a
#: request at this bound answers within the 1 s a service may take. Larger crowds take
#: several requests (the node steps and serves other requests between them).
MAX_SPAWN_PER_REQUEST = 200_000
#: Per live walker in the node with a subscriber to pedestrians, pedestrians_cloud and
#: pedestrian_markers at 20 Hz: 2,600-3,000 B measured (state and force buffers, the
#: frame's snapshot, its three messages (56 + 24 + ~430 B per walker) and the ten of
#: each that a depth-10 publisher keeps); WALKER_BYTES above is the headless core's.
NODE_WALKER_BYTES = 3_500
#: Per cell of a set_map grid: 11.5-16.4 B measured (the request as DDS and rclpy hold
#: it, the grid, its blocked mask, the outline's int32 labels and stack, the message);
#: MAP_CELL_BYTES above adds the decoding of a map image.
SET_MAP_CELL_BYTES = 24


def max_walkers_for(budget: int) -> int:
    """The largest ``max_walkers`` of a node a budget holds (its world's grids need
    more): (budget - BASE_BYTES) / NODE_WALKER_BYTES."""
    return max(1, int((budget - BASE_BYTES) // NODE_WALKER_BYTES))


def route_field_bytes(bounds) -> int:
    """Memory of one route field over ``bounds`` (0.2 m cells)."""
    return cells(bounds, ROUTE_RESOLUTION) * ROUTE_CELL_BYTES


def node_world_bytes(bounds, *, map_cells: int = 0, segments: int = 0,
                     borders: bool = False, routes: int = 0,
                     raster_resolution: float | None = None, trail=None) -> int:
    """Memory a node's world needs beyond the walkers: a set_map grid of ``map_cells``
    cells whose outline has up to ``segments`` segments; with ``borders`` (walls,
    obstacles or a grid) the border buckets and ``routes`` route fields (one per goal);
    the map topic's raster at ``raster_resolution`` (None: the grid is published as it
    is; filled in row blocks, so no term per polygon vertex); the trail grid of
    TrailParams ``trail`` when enabled."""
    need = map_cells * SET_MAP_CELL_BYTES + segments * SEGMENT_BYTES
    if borders:
        x0, y0, x1, y1 = (float(v) for v in bounds)
        need += min(cells((x0 - 2.0, y0 - 2.0, x1 + 2.0, y1 + 2.0), 0.5),
                    BUCKET_CELLS_MAX) * BUCKET_CELL_BYTES
        if routes:
            rc = cells(bounds, ROUTE_RESOLUTION)
            need += routes * rc * ROUTE_CELL_BYTES + rc * ROUTE_BUILD_CELL_BYTES
    if raster_resolution is not None:
        need += cells(bounds, raster_resolution) * ROS_MAP_CELL_BYTES
    if trail is not None and trail.enabled:
        per = TRAIL_DIRECTION_CELL_BYTES if trail.coupling == "direction" else TRAIL_CELL_BYTES
        need += cells(bounds, trail.resolution) * per
    return int(need)


def check_node_memory(field: str, world: int, walkers: int, budget: int | None = None) -> None:
    """Refuse a node world needing ``world`` bytes (node_world_bytes) beside
    ``walkers`` (max_walkers) walkers and the node itself, over the budget."""
    budget = memory_budget(budget)
    need = BASE_BYTES + walkers * NODE_WALKER_BYTES + world
    if need > budget:
        raise LimitError(field, f"expected at most the memory budget of {fmt_bytes(budget)} "
                         f"(${MEMORY_BUDGET_ENV})",
                         f"about {fmt_bytes(need)} ({fmt_bytes(world)} for the world's "
                         f"grids, {fmt_bytes(walkers * NODE_WALKER_BYTES)} for max_walkers = "
                         f"{walkers}, {fmt_bytes(BASE_BYTES)} for the node)")
