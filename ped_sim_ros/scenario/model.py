"""What a scenario file becomes: plain dataclasses, checked by ``load``.

``Scenario`` (name, duration, seed, model, parameters, ``World``, ``Flow`` s, the free
``lattice`` / ``ros`` / ``metrics`` sections); ``World`` (bounds, walls, obstacles, a
Nav2 map; the queries spawners and the ROS map topic need); ``Flow`` (a stream of
walkers from a source through goals). ``summary`` is the account ``ped-sim check``
prints. The format itself is described in ``load`` and docs/scenario_format.md.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ped_sim_ros.core.geometry import Area, point_in_polygon, polygon_segments, polyline_segments
from ped_sim_ros.core.maps import OccupancyMap
from ped_sim_ros.core.params import SocialForceParams, TrailParams
from ped_sim_ros.core.space import nearest_on_segments
from ped_sim_ros.core.spec import show, show_number

DEFAULT_GOAL_RADIUS = 0.5


# --------------------------------------------------------------------------- data
@dataclass
class World:
    """Where walkers walk. ``walls``: open polylines (k, 2); ``obstacles``: closed
    polygons (k, 2); ``map``: a Nav2 occupancy grid or None. Bounds are not walls."""

    bounds: tuple
    walls: list = field(default_factory=list)
    obstacles: list = field(default_factory=list)
    map: OccupancyMap | None = None
    periodic_x: bool = False
    map_file: str | None = None   # the map path as written in the scenario

    @property
    def size(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.bounds
        return (x1 - x0, y1 - y0)

    def segments(self) -> np.ndarray:
        """All wall and obstacle segments (M, 4) as rows x0, y0, x1, y1 (map cells not
        included: the core outlines ``map.occupied_mask()`` itself)."""
        return self.segments_with_objects()[0]

    def segments_with_objects(self) -> tuple[np.ndarray, np.ndarray]:
        """(segments (M, 4), object (M,)): object i < len(walls) is walls[i], then
        obstacles[i - len(walls)]."""
        parts = [polyline_segments(w) for w in self.walls]
        parts += [polygon_segments(o) for o in self.obstacles]
        if not parts:
            return np.zeros((0, 4)), np.zeros(0, dtype=np.int64)
        obj = np.concatenate([np.full(len(p), i, dtype=np.int64) for i, p in enumerate(parts)])
        return np.concatenate(parts).reshape(-1, 4), obj

    def in_bounds(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        x0, y0, x1, y1 = self.bounds
        return (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)

    def blocked(self, points, clearance: float = 0.0) -> np.ndarray:
        """bool (N,): outside the bounds, inside an obstacle, on a blocked map cell
        (occupied or unknown), or closer than ``clearance`` to a wall or obstacle edge.
        Spawners use it to reject sampled positions."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out = ~self.in_bounds(p)
        for poly in self.obstacles:
            out |= point_in_polygon(p, poly)
        if self.map is not None:
            out |= self.map.blocked_at(p)
        if clearance > 0:
            segs = self.segments()
            if len(segs):
                _, d, _ = nearest_on_segments(p, segs)
                out |= d < clearance
        return out

    def occupancy(self, resolution: float | None = None) -> OccupancyMap:
        """One grid of all borders over the bounds (walls, obstacles, map), e.g. for a
        ROS ``map`` topic. Resolution: the map's, else 0.05 m."""
        res = resolution or (self.map.resolution if self.map is not None else 0.05)
        return OccupancyMap.from_geometry(self.bounds, res, self.segments(),
                                          self.obstacles, base=self.map)


@dataclass
class Flow:
    """A stream of walkers from ``source`` through ``goals`` (or along ``direction``)."""

    name: str
    source: Area
    goals: list = field(default_factory=list)
    direction: tuple | None = None
    on_arrival: str = "remove"
    initial: int = 0
    rate: float = 0.0
    process: str = "poisson"
    start: float = 0.0
    stop: float | None = None
    speed: dict = field(default_factory=dict)
    goal_radius: float = DEFAULT_GOAL_RADIUS

    def expected_count(self, duration: float) -> float:
        """Walkers this flow brings in over a run of ``duration`` s (mean)."""
        end = duration if self.stop is None else min(self.stop, duration)
        return self.initial + self.rate * max(0.0, end - self.start)


@dataclass
class Scenario:
    path: str | None
    name: str
    description: str
    seed: int
    duration: float
    model: str
    world: World | None
    social_force: SocialForceParams
    trail: TrailParams
    flows: list
    lattice: dict
    ros: dict
    metrics: dict
    robots: list = field(default_factory=list)   # core.fleet.RobotSetup, ROS node only
    #: the file sets ``duration`` (else it is the default, which ``ped-sim run`` in ROS
    #: mode and the scenario node do not impose: they run until stopped)
    duration_set: bool = True

    def summary(self) -> str:
        return summary(self)

    def input_files(self) -> list[str]:
        """The files a run of this scenario reads, which no output may write over: the
        scenario file, its Nav2 map YAML and image (as the loader resolved them)."""
        grid = self.world.map if self.world is not None else None
        maps = (grid.source, grid.image) if grid is not None else ()
        return [p for p in (self.path, *maps) if p]


# --------------------------------------------------------------------------- summary
def _fmt_area(a: Area) -> str:
    return show(a.to_dict(), 80)


def summary(s: Scenario) -> str:
    """Human-readable account of a scenario (``ped-sim check``)."""
    lines = [f"scenario {s.name!r}" + (f" ({s.path})" if s.path else "")]
    if s.description:
        lines.append(f"  {' '.join(s.description.split())}")
    lines.append(f"model {s.model}, duration {show_number(s.duration)} s, seed {s.seed}")
    w = s.world
    if w is not None:
        wx, wy = w.size
        segs = w.segments()
        lines.append(f"world {show_number(wx)} x {show_number(wy)} m, bounds {show(list(w.bounds))}"
                     f"{', periodic in x' if w.periodic_x else ''}")
        lines.append(f"  {len(w.walls)} wall polyline(s), {len(w.obstacles)} obstacle(s), "
                     f"{len(segs)} border segment(s)")
        if w.map is not None:
            m = w.map
            blocked = 100.0 * m.occupied_mask().mean()
            lines.append(f"  map {w.map_file}: {m.width} x {m.height} cells at "
                         f"{show_number(m.resolution)} m, origin {show(list(m.origin[:2]))}, "
                         f"{blocked:.1f} % blocked (occupied or unknown)")
    total = 0.0
    if s.flows:
        lines.append(f"flows ({len(s.flows)}):")
    for f in s.flows:
        n = f.expected_count(s.duration)
        total += n
        if f.goals:
            route = " -> ".join(_fmt_area(g) for g in f.goals)
            route = f"goals {route}, then {'loop' if f.on_arrival == 'loop' else f.on_arrival}"
        else:
            route = f"direction {show(list(np.round(f.direction, 3)))}"
        stop = "the end" if f.stop is None else f"{show_number(f.stop)} s"
        inflow = (f"{show_number(f.rate)}/s {f.process} from {show_number(f.start)} s to {stop}"
                  if f.rate > 0 else "no inflow")
        speed = ", ".join(f"{k} {show_number(v)}" for k, v in f.speed.items()) or "defaults"
        lines.append(f"  {f.name}: source {_fmt_area(f.source)}; {route}")
        lines.append(f"    initial {f.initial}, {inflow}; ~{n:.0f} walkers in total; "
                     f"speed {speed}; goal radius {show_number(f.goal_radius)} m")
    if s.flows:
        lines.append(f"walkers over the run: ~{total:.0f}")
    for label, params in (("social_force", s.social_force), ("trail", s.trail)):
        default = type(params)()
        diff = [f"{f.name} {getattr(params, f.name)!r} (default {getattr(default, f.name)!r})"
                for f in dataclasses.fields(params)
                if getattr(params, f.name) != getattr(default, f.name)]
        lines.append(f"{label}: " + ("; ".join(diff) if diff else "defaults"))
    for r in s.robots:
        sp = r.spec
        sensors = [k for k, v in (("scan", r.sensors.laser), ("people", r.sensors.people))
                   if v is not None]
        lines.append(f"robot {r.name}: {sp.model}, radius {show_number(sp.radius)} m, start "
                     f"{show(list(r.start))}, max {show_number(sp.max_speed)} m/s"
                     + (f", goal {show(list(r.goal))}" if r.goal is not None else "")
                     + f"; sensors {', '.join(sensors) or 'none'} in {r.sensors.frame}")
    for label in ("lattice", "ros", "metrics"):
        v = getattr(s, label)
        if v:
            lines.append(f"{label}: {show(v, 200)}")
    if s.model != "active_walker" and s.trail.enabled:
        ext = s.trail.extensions()
        lines.append("trail model: " + ("the paper's (HMS94: -grad V_tr in the force)"
                                        if not ext else f"{len(ext)} departure(s) from "
                                        "[HMS94]:"))
        lines += [f"  {e}" for e in ext]
    if s.model == "active_walker":
        from ped_sim_ros.core.lattice_params import LatticeParams, extensions
        ext = extensions(LatticeParams.from_dict(s.lattice))
        lines.append("lattice model: " + ("only the paper's rules" if not ext else
                                          f"{len(ext)} extension(s) of [HMS94]:"))
        lines += [f"  {e}" for e in ext]
    return "\n".join(lines)
