"""Placing walkers: one implementation for the simulation node's spawn services
(ros/sim_node.py) and for the flows of the headless ScenarioRun (core/scenario_run.py).

* :class:`SpawnSpec` is one request: a start point, or a source area and a count; a
  route of goal areas or a direction; desired speeds. ros/services.py parses ROS
  requests into it; ScenarioRun makes one for each arrival of a flow.
* :func:`positions` checks a start point against the world, or samples walkable free
  points in the source area (at least :data:`DEFAULT_MIN_SPACING` apart, where space
  allows, for up to :data:`SPACED_UP_TO` walkers); :func:`add` gives the walkers their
  desired speeds (Eq2) and puts them into the crowd on a route.
* :class:`Spawner` is what the node adds on top: a count that fits its source area
  (:func:`check_fits`: at most ``max_density`` walkers per m^2 of its free area; the
  node gives scenario.limits.MAX_DENSITY), goals checked against the world and made
  into destinations and routes once each (so repeated requests do not pile up route
  fields; a new route field must fit the memory the node leaves for them), walkers
  that could never reach their goal left out, and the path a lone walker follows (the
  ``spawn_walker`` reply).

No ROS here. A request the world cannot serve raises :class:`SpawnError`, whose text
says what was wrong and what was expected (the node puts it in its reply).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .geometry import Area

#: Arrival tolerance of a goal when the request gives none, m [P]: half a body length
#: beyond the goal point, as pedsim_ros' default waypoint radius.
DEFAULT_GOAL_RADIUS = 0.5
#: Walkers placed by one request are at least this far apart where space allows, m [P] ...
DEFAULT_MIN_SPACING = 0.4
#: ... when the request places at most this many; larger ones are placed without
#: spacing (spaced sampling compares every candidate with every walker placed).
SPACED_UP_TO = 500
#: Clearance from walls of the walkers a headless ScenarioRun's flows place, m [P]; the
#: node's spawn_clearance parameter (0.2 m by default) is its counterpart.
FLOW_CLEARANCE = 0.25
#: Points drawn to estimate the free part of a source area [P]: the walkable fraction
#: is then known to +-0.8 % (one standard error, sqrt(0.25 / 4096)).
FREE_AREA_SAMPLES = 4096


class SpawnError(ValueError):
    """A spawn the world cannot serve; the text is the reason given to the caller."""


@dataclass
class SpawnSpec:
    """One spawn request, checked for form (ros/services.py); checked against the world here.

    Exactly one of ``start`` (a point) and ``source`` (an area to sample ``count``
    walkable points in); ``goals`` (a route of areas) or ``direction`` (a unit vector).
    ``v0`` fixes the desired speed, else it is drawn from ``speed`` (mean, std, min,
    max; what is missing comes from the model's parameters).
    """

    label: str
    start: np.ndarray | None = None
    source: Area | None = None
    count: int = 1
    goals: list = field(default_factory=list)
    direction: tuple | None = None
    goal_radius: float = DEFAULT_GOAL_RADIUS
    on_arrival: str = "remove"
    v0: float | None = None
    speed: dict | None = None
    flow: int = 0
    min_spacing: float | None = None


# --------------------------------------------------------------------------- placing
def _check_inside(sim, xy, what: str) -> None:
    x0, y0, x1, y1 = sim.bounds
    x, y = float(xy[0]), float(xy[1])
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        raise SpawnError(f"{what} ({x:g}, {y:g}): outside the world; expected "
                         f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]")


def _check_overlaps(sim, area: Area, what: str) -> None:
    x0, y0, x1, y1 = sim.bounds
    bx0, by0, bx1, by1 = area.bbox
    if bx1 < x0 or bx0 > x1 or by1 < y0 or by0 > y1:
        raise SpawnError(f"{what} {area.to_dict()}: outside the world; expected inside "
                         f"[{x0:g}, {y0:g}, {x1:g}, {y1:g}]")


def positions(sim, spec: SpawnSpec, clearance: float) -> np.ndarray:
    """Where the walkers of ``spec`` start in ``sim`` (a core.sim.Simulation), (k, 2):
    its start point, which must be inside the world and ``clearance`` m off every wall,
    or up to ``count`` walkable free points sampled in its source area (at least one)."""
    if spec.start is not None:
        _check_inside(sim, spec.start, "start")
        if not sim.walkable(spec.start[None], clearance)[0]:
            raise SpawnError(f"start ({spec.start[0]:g}, {spec.start[1]:g}): inside a "
                             f"wall or obstacle, or closer than {clearance:g} m to one; "
                             "expected a walkable point")
        return spec.start[None].copy()
    _check_overlaps(sim, spec.source, "source")
    k = spec.count
    spacing = spec.min_spacing if spec.min_spacing is not None else (
        DEFAULT_MIN_SPACING if k <= SPACED_UP_TO else 0.0)
    xy = sim.sample_positions(spec.source, k, min_spacing=spacing, clearance=clearance)
    if len(xy) == 0:
        raise SpawnError(f"source {spec.source.to_dict()}: no walkable free spot "
                         "(all inside walls, outside the world or occupied)")
    return xy


def free_area(sim, area: Area, clearance: float) -> float:
    """m^2 of ``area`` where a walker may start in ``sim``: its area times the walkable
    fraction (inside the world, ``clearance`` off the walls, not in an obstacle or a
    blocked cell) of FREE_AREA_SAMPLES points drawn in it, by a generator of its own (the
    simulation's random numbers are left as they were)."""
    if area.area <= 0.0:
        return 0.0
    pts = np.asarray(area.sample(np.random.default_rng(0), FREE_AREA_SAMPLES), float)
    return float(area.area) * float(np.mean(sim.walkable(pts, clearance)))


def check_fits(sim, spec: SpawnSpec, clearance: float, max_density: float) -> None:
    """Refuse a source spawn of more walkers than fit its free area at ``max_density``
    walkers per m^2 (the jam density, scenario.limits.MAX_DENSITY); one walker is always
    tried (a point source, a full area: its placement then says whether there was
    room)."""
    if spec.source is None or spec.count <= 1:
        return
    free = free_area(sim, spec.source, clearance)
    room = max(1, int(max_density * free))
    if spec.count > room:
        raise SpawnError(
            f"count: {spec.count} walkers cannot fit the source's free area of {free:.3g} "
            f"m^2 (at most {max_density:g} walkers per m^2, the jam density); "
            f"expected at most {room}")


def add(sim, spec: SpawnSpec, xy: np.ndarray, route: int) -> np.ndarray:
    """Put walkers at ``xy`` into the crowd on ``route``, in ``spec``'s flow, with its
    desired speed ``v0`` or speeds drawn from its ``speed`` (Eq2); their ids."""
    if spec.v0 is not None:
        v0 = np.full(len(xy), spec.v0)
    else:
        sp = spec.speed or {}
        v0 = sim.sample_speeds(len(xy), sp.get("mean"), sp.get("std"), sp.get("min"),
                               sp.get("max"))
    return sim.add_walkers(xy, route, flow=spec.flow, v0=v0)


class SpacingCells:
    """Points in square cells of side ``spacing``: is a point at least ``spacing`` from
    all of them? (Only the 3 x 3 cells around it can hold a closer one.) The spaced
    sampling of core.sim.Simulation.sample_positions."""

    def __init__(self, spacing: float):
        self.h = float(spacing)
        self.cells: dict[tuple[int, int], list] = {}

    def _key(self, x: float, y: float) -> tuple[int, int]:
        return (math.floor(x / self.h), math.floor(y / self.h))

    def add(self, p) -> None:
        self.cells.setdefault(self._key(p[0], p[1]), []).append((float(p[0]), float(p[1])))

    def add_many(self, pts: np.ndarray) -> None:
        for p in pts:
            self.add(p)

    def clear(self, p) -> bool:
        x, y = float(p[0]), float(p[1])
        cx, cy = self._key(x, y)
        h2 = self.h * self.h
        for i in (cx - 1, cx, cx + 1):
            for j in (cy - 1, cy, cy + 1):
                for qx, qy in self.cells.get((i, j), ()):
                    if (qx - x) ** 2 + (qy - y) ** 2 < h2:
                        return False
        return True


# --------------------------------------------------------------------------- requests
class Spawner:
    """Spawn requests served in one Simulation: its goals, routes and walkers.

    Each distinct goal (area and radius, or direction) becomes one destination and each
    distinct route one route, the first time a request names them; a new Simulation
    gets a new Spawner.
    """

    def __init__(self, sim):
        self.sim = sim
        self._destinations: dict[tuple, int] = {}
        self._routes: dict[tuple, int] = {}
        #: walkers per m^2 of a source's free area a request may ask for (None: no
        #: bound; the node gives the jam density)
        self.max_density: float | None = None
        #: bytes all route fields together may take (the node's memory budget less
        #: what the walkers and the world's other grids need) and bytes of one route
        #: field of this world (the node's estimate); a goal whose route field would
        #: not fit is refused
        self.route_budget = math.inf
        self.route_field_bytes = 0.0

    def spawn(self, spec: SpawnSpec, *, clearance: float, max_walkers: int,
              max_destinations: int) -> tuple[np.ndarray, str]:
        """Place the walkers of ``spec``: (ids, note), the note saying how many of
        ``count`` found no place. Walkers from where the goal cannot be reached are left
        out (a single start point: refused). Raises SpawnError."""
        sim = self.sim
        if sim.state.n + spec.count > max_walkers:
            raise SpawnError(f"count: {spec.count} more walkers would exceed max_walkers "
                             f"= {max_walkers} ({sim.state.n} live)")
        if self.max_density is not None:
            check_fits(sim, spec, clearance, self.max_density)
        xy = positions(sim, spec, clearance)
        route, dests = self.route(spec, max_destinations)
        ok = self.reachable(dests[0], xy)
        if not ok.all():
            if spec.start is not None or not ok.any():
                raise SpawnError("goal: unreachable from the start (walls enclose the goal "
                                 "or the start)")
            xy = xy[ok]
        note = ""
        if len(xy) < spec.count:
            note = (f"; placed {len(xy)} of {spec.count}: no more walkable, free, goal-"
                    "reaching spots in the source area")
        return add(sim, spec, xy, route), note

    # ---------------------------------------------------------------- goals and routes
    def destination(self, max_destinations: int, area: Area | None = None,
                    direction=None, radius: float = DEFAULT_GOAL_RADIUS) -> int:
        """The destination of a goal area (with its arrival radius) or a direction,
        made the first time; at most ``max_destinations`` distinct ones."""
        key = self._key(area, direction, radius)
        if key in self._destinations:
            return self._destinations[key]
        if len(self._destinations) >= max_destinations:
            raise SpawnError(f"too many distinct goals ({len(self._destinations)}, the "
                             "max_destinations parameter); reuse goals or reset")
        if direction is None and not self.sim.borders.empty:
            self._check_route_memory()
        try:
            if direction is not None:
                d = self.sim.add_destination(direction=direction)
            else:
                d = self.sim.add_destination(area=area, radius=radius)
        except ValueError as e:
            raise SpawnError(f"goal: {e}") from None
        self._destinations[key] = d
        return d

    def _check_route_memory(self) -> None:
        k = len(self.sim.route_fields)
        need = (k + 1) * self.route_field_bytes
        if need > self.route_budget:
            raise SpawnError(
                f"goal: a route field round the walls for one more goal needs "
                f"{_mib(self.route_field_bytes)}, {_mib(need)} with the {k} there are; "
                f"expected at most the {_mib(max(self.route_budget, 0))} the memory budget "
                "leaves for them (PED_SIM_MEMORY_BUDGET); reuse goals, reset, or lower "
                "max_walkers")

    @staticmethod
    def _key(area, direction, radius) -> tuple:
        if direction is not None:
            return ("direction",) + tuple(direction)
        return (area.kind, area.coords, float(radius))

    def _check_goal(self, g: Area, what: str) -> None:
        _check_overlaps(self.sim, g, what)
        if g.kind == "point" and not self.sim.walkable(np.array([g.coords]), 0.0)[0]:
            raise SpawnError(f"{what} ({g.coords[0]:g}, {g.coords[1]:g}): inside a wall or "
                             "obstacle; expected a walkable point")

    def route(self, spec: SpawnSpec, max_destinations: int) -> tuple[int, list[int]]:
        """The route of ``spec``'s goals (or direction) and its destinations."""
        if spec.direction is not None:
            dests = [self.destination(max_destinations, direction=spec.direction)]
        else:
            for i, g in enumerate(spec.goals):
                self._check_goal(g, "goal" if len(spec.goals) == 1 else f"goals[{i}]")
            dests = [self.destination(max_destinations, area=g, radius=spec.goal_radius)
                     for g in spec.goals]
        key = (tuple(dests), spec.on_arrival)
        if key not in self._routes:
            self._routes[key] = self.sim.add_route(dests, spec.on_arrival)
        return self._routes[key], dests

    def _route_field(self, dest: int):
        d = self.sim.destinations[dest]
        fields = self.sim.route_fields
        return fields[d.route] if 0 <= d.route < len(fields) else None

    def reachable(self, dest: int, xy: np.ndarray) -> np.ndarray:
        """Has the route field a finite arrival time at (or next to) each point? The
        field blocks cells within its clearance of a wall, a little more than the
        spawn clearance, so the 3 x 3 cells around the point count."""
        rf = self._route_field(dest)
        if rf is None:
            return np.ones(len(xy), bool)
        c = np.floor((xy[:, 0] - rf.x0) / rf.res).astype(int)
        r = np.floor((xy[:, 1] - rf.y0) / rf.res).astype(int)
        ok = np.zeros(len(xy), bool)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr = np.clip(r + dr, 0, rf.ny - 1)
                cc = np.clip(c + dc, 0, rf.nx - 1)
                ok |= np.isfinite(rf.T[rr, cc])
        return ok

    # ---------------------------------------------------------------- paths
    def trace(self, spec: SpawnSpec, step: float = 0.1, spacing: float = 0.5):
        """Waypoints (K, 2) and their distances along the path (K,) that a walker
        spawned by ``spec`` (a start point, already spawned) follows to its first goal
        when alone: along the route field (walls) or straight to the goal area, one
        waypoint every ``spacing`` m."""
        g = spec.goals[0]
        dest = self._destinations[self._key(g, None, spec.goal_radius)]
        d = self.sim.destinations[dest]
        area = d.area
        rf = self._route_field(dest)
        p = np.asarray(spec.start, float).copy()
        pts = [p.copy()]
        x0, y0, x1, y1 = self.sim.bounds
        max_steps = int(4 * math.hypot(x1 - x0, y1 - y0) / step) + 10
        for _ in range(max_steps):
            q = _nearest(area, p)
            if float(np.hypot(*(q - p))) <= max(d.radius, 1e-6):
                break
            e = rf.directions(p[None])[0] if rf is not None else np.zeros(2)
            if not np.hypot(*e) > 1e-6:
                e = (q - p) / max(float(np.hypot(*(q - p))), 1e-12)
            p = p + step * e
            pts.append(p.copy())
        pts.append(_nearest(area, p))
        pts = np.array(pts)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        keep = np.unique(np.concatenate([[0], np.searchsorted(s, np.arange(spacing, s[-1],
                                                                         spacing)),
                                         [len(pts) - 1]]))
        return pts[keep], s[keep]


def _mib(n: float) -> str:
    return f"{n / 2**20:.1f} MiB"


def _nearest(area: Area, p) -> np.ndarray:
    return np.asarray(area.nearest_point(np.asarray(p, float)[None]), float)[0]
