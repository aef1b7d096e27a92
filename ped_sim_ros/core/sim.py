"""The simulation: state + world + force law + integrator, one ``step()`` at a time.

    sim = Simulation(bounds=(0, 0, 50, 10), walls=[...], params=SocialForceParams())
    d = sim.add_destination(area=Area.rect(45, 0, 50, 10))   # or direction=(1, 0)
    r = sim.add_route([d], on_arrival="remove")
    ids = sim.add_walkers(xy, route=r, flow=0)
    sim.step(100)

A step: the desired directions e_a (towards each walker's destination, along a
``routes.RouteField`` where walls stand between), the accelerations of [HMS94] Eq8
(``forces``, on the cell lists of ``neighbours`` and the ``borders``), the integrator
(``integrate``), the wall guard (``borders.guard_crossings``), then arrivals.
``ScenarioRun`` turns a scenario (``ped_sim_ros.scenario``) into a Simulation and feeds
it the walkers of its flows (``flows.FlowScheduler``).

No ROS here: the ROS node (``ped_sim_ros.ros.sim_node``) and the CLI drive this class.
Randomness (desired speeds, fluctuations, spawn positions) comes from one seeded
``numpy.random.Generator``, so a seed reproduces a run exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import forces, spawning
from .borders import BorderField, grid_outline_segments, guard_crossings
from .geometry import point_in_polygon
from .integrate import integrate
from .neighbours import CellGrid, insertion_cell
from .params import SocialForceParams
from .flows import FlowScheduler
from .routes import RouteField, route_direction
from .spawning import SpawnError, SpawnSpec
from .state import CrowdState

# destination kinds in the numba tables
_RECT, _CIRCLE, _DIRECTION = 0, 1, 2


@dataclass
class Destination:
    """Where walkers head: an area (rect/circle/point) or a fixed direction."""

    kind: int
    param: tuple          # rect: x0,y0,x1,y1; circle: x,y,r; direction: ex,ey
    radius: float = 0.5   # arrival tolerance, m (distance to the area)
    route: int = -1       # index of the route field, -1 = straight line
    area: object = None   # the original Area object (for drawing, ROS replies)


@dataclass
class Route:
    destinations: list
    on_arrival: str = "remove"   # remove | loop | stop


def _area_to_table(area, radius):
    """Map an Area-like object (kind + data) to a destination row."""
    kind = getattr(area, "kind", None)
    data = getattr(area, "data", None)
    if kind == "rect":
        x0, y0, x1, y1 = (float(v) for v in data)
        return _RECT, (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))
    if kind == "circle":
        x, y, r = (float(v) for v in data)
        return _CIRCLE, (x, y, r, 0.0)
    if kind == "point":
        x, y = (float(v) for v in data)
        return _CIRCLE, (x, y, 0.0, 0.0)
    if kind == "polygon":
        pts = np.asarray(data, float)
        lo, hi = pts.min(0), pts.max(0)
        return _RECT, (lo[0], lo[1], hi[0], hi[1])
    raise ValueError(f"unsupported destination area {area!r}")


class Simulation:
    def __init__(self, bounds, walls=(), obstacles=(), occupancy=None,
                 periodic_x: bool = False, params: SocialForceParams | None = None,
                 seed: int = 0, parallel: bool = True, route_resolution: float = 0.2):
        self.params = params or SocialForceParams()
        self.bounds = tuple(float(v) for v in bounds)
        if not (self.bounds[2] > self.bounds[0] and self.bounds[3] > self.bounds[1]):
            raise ValueError(f"bounds: expected xmin < xmax and ymin < ymax, got {bounds}")
        self.periodic_x = bool(periodic_x)
        self._check_periodic(self.bounds, self.periodic_x)
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.parallel = parallel
        #: crowds smaller than this use the single-thread kernel even when parallel
        self.parallel_min = 1000
        self.state = CrowdState()
        self.time = 0.0
        self.steps = 0
        self.blocked_steps = 0
        self.route_resolution = route_resolution
        self.destinations: list[Destination] = []
        self.routes: list[Route] = []
        self._route_fields: list[RouteField] = []
        self._route_stack = np.zeros((0, 1, 1, 2))
        self.robots_pos = np.zeros((0, 2))
        self.robots_vel = np.zeros((0, 2))
        self.robots_radius = np.zeros(0)
        self.robot_V0 = self.params.V0
        #: callables (sim, acc) that add accelerations, e.g. the trail force -grad V_tr
        self.extra_forces = []
        #: callables (sim) run after each step, e.g. the trail production Q_a (prod)
        self.post_step = []
        #: callables (sim, edes) that modify the desired directions e_a in place, e.g. a
        #: trail coupling through the desired direction (HKM97) instead of a force
        self.direction_hooks = []
        self.removed_log: list[np.ndarray] = []  # ids removed since last drained
        self._obstacles = [np.asarray(o, float).reshape(-1, 2) for o in obstacles]
        self._walls = [np.asarray(w, float).reshape(-1, 2) for w in walls]
        self._occupancy = occupancy
        self._build_borders()
        self._grid = None
        self._grid_key = None
        self._tables_key = None   # the destination tables of _dest_tables, when built
        #: the velocities u whose multiple u * step_time was each walker's ellipse axis in
        #: the last force evaluation (Eq7, ``SocialForceParams.ellipse_axis``)
        self.axis_velocity = None

    # ----------------------------------------------------------------- world
    def _build_borders(self) -> None:
        segs, objs = [], []
        obj = 0
        for line in self._walls:
            if len(line) >= 2:
                segs.append(np.column_stack([line[:-1], line[1:]]))
                objs.append(np.full(len(line) - 1, obj))
                obj += 1
        for poly in self._obstacles:
            if len(poly) >= 3:
                closed = np.vstack([poly, poly[:1]])
                segs.append(np.column_stack([closed[:-1], closed[1:]]))
                objs.append(np.full(len(poly), obj))
                obj += 1
        occ = self._occupancy
        if occ is not None:
            ms, mo = grid_outline_segments(occ.occupied_mask(), occ.origin[0], occ.origin[1],
                                           occ.resolution)
            if len(ms):
                segs.append(ms)
                objs.append(mo + obj)
        self.segments = np.vstack(segs) if segs else np.zeros((0, 4))
        self.segment_objects = np.concatenate(objs) if objs else np.zeros(0, np.int64)
        p = self.params
        reach = max(p.wall_cutoff, 0.6)  # >= the longest step, for the crossing guard
        self.borders = BorderField(self.segments, self.segment_objects, self.bounds, reach)

    def set_world(self, bounds, walls=(), obstacles=(), occupancy=None,
                  periodic_x: bool = False) -> None:
        """Replace bounds, borders and periodicity at once (ROS parameters, SetMap);
        checked before anything changes, so a refused world leaves the old one."""
        b = tuple(float(v) for v in bounds)
        if not (b[2] > b[0] and b[3] > b[1]):
            raise ValueError(f"bounds: expected xmin < xmax and ymin < ymax, got {bounds}")
        self._check_periodic(b, bool(periodic_x))
        self.bounds = b
        self.periodic_x = bool(periodic_x)
        self._grid_key = None
        self.set_walls(walls, obstacles, occupancy)

    @property
    def route_fields(self) -> list:
        """The RouteField of each destination that has one (Destination.route indexes it)."""
        return list(self._route_fields)

    def _check_periodic(self, bounds, periodic_x: bool) -> None:
        if not periodic_x:
            return
        p = self.params
        s_max = p.max_speed_factor * p.speed_max * p.step_time
        reach = forces.interaction_radius(p.cutoff, s_max)
        length = bounds[2] - bounds[0]
        if length < 2 * reach:
            raise ValueError(
                f"periodic corridor of length {length:g} m is shorter than twice the "
                f"interaction reach ({reach:.2f} m): minimum image would miss partners")

    def set_walls(self, walls=(), obstacles=(), occupancy=None) -> None:
        """Replace the borders (ROS SetMap); route fields are recomputed."""
        self._walls = [np.asarray(w, float).reshape(-1, 2) for w in walls]
        self._obstacles = [np.asarray(o, float).reshape(-1, 2) for o in obstacles]
        self._occupancy = occupancy
        self._build_borders()
        fields = []
        for d in self.destinations:
            if d.route >= 0 or (not self.borders.empty and d.kind != _DIRECTION):
                d.route = len(fields)
                fields.append(self._make_route(d))
            else:
                d.route = -1
        self._route_fields = fields
        self._restack_routes()
        self._tables_key = None  # destinations' route indices changed

    def walkable(self, points, clearance: float = 0.2) -> np.ndarray:
        """Inside the bounds, off the walls by ``clearance``, not inside an obstacle or an
        occupied map cell."""
        pts = np.asarray(points, float).reshape(-1, 2)
        xmin, ymin, xmax, ymax = self.bounds
        ok = (pts[:, 0] >= xmin) & (pts[:, 0] <= xmax) & (pts[:, 1] >= ymin) & \
             (pts[:, 1] <= ymax) & np.all(np.isfinite(pts), axis=1)
        if not self.borders.empty and ok.any():
            ok[ok] = self.borders.distance(pts[ok]) >= clearance
        for poly in self._obstacles:
            if ok.any():
                ok[ok] &= ~point_in_polygon(pts[ok], poly)
        if self._occupancy is not None and ok.any():
            ok[ok] &= ~self._occupancy.blocked_at(pts[ok])
        return ok

    # ----------------------------------------------------------------- destinations
    def add_destination(self, area=None, direction=None, radius: float = 0.5) -> int:
        """Register a destination; walls between walkers and it get a route field."""
        if (area is None) == (direction is None):
            raise ValueError("give exactly one of area or direction")
        if direction is not None:
            e = np.asarray(direction, float)
            nrm = float(np.hypot(*e))
            if not math.isfinite(nrm) or nrm == 0:
                raise ValueError(f"direction: expected a non-zero finite vector, got {direction}")
            d = Destination(_DIRECTION, (e[0] / nrm, e[1] / nrm, 0.0, 0.0), 0.0, -1, None)
        else:
            kind, param = _area_to_table(area, radius)
            d = Destination(kind, param, float(radius), -1, area)
            if not self.borders.empty:
                d.route = len(self._route_fields)
                self._route_fields.append(self._make_route(d))
                self._restack_routes()
        self.destinations.append(d)
        return len(self.destinations) - 1

    def _make_route(self, d: Destination) -> RouteField:
        def goal_mask(centers):
            dist = _dest_distance(np.ascontiguousarray(centers, np.float64), d.kind,
                                  np.array(d.param, np.float64))
            return dist <= max(d.radius, 0.5 * self.route_resolution)
        return RouteField(self.bounds, self.borders, goal_mask, self.route_resolution)

    def _restack_routes(self) -> None:
        if self._route_fields:
            self._route_stack = np.ascontiguousarray(
                np.stack([f.grad for f in self._route_fields]))
        else:
            self._route_stack = np.zeros((0, 1, 1, 2))

    def add_route(self, destinations, on_arrival: str = "remove") -> int:
        if on_arrival not in ("remove", "loop", "stop"):
            raise ValueError(f"on_arrival: expected remove, loop or stop, got {on_arrival!r}")
        dests = [int(d) for d in destinations]
        if not dests or any(d < 0 or d >= len(self.destinations) for d in dests):
            raise ValueError(f"route: unknown destination in {dests}")
        self.routes.append(Route(dests, on_arrival))
        return len(self.routes) - 1

    # ----------------------------------------------------------------- walkers
    def sample_speeds(self, k: int, mean=None, std=None, lo=None, hi=None) -> np.ndarray:
        """Desired speeds from N(mean, std^2) truncated to [lo, hi] by resampling (Eq2)."""
        p = self.params
        mean = p.speed_mean if mean is None else mean
        std = p.speed_std if std is None else std
        lo = p.speed_min if lo is None else lo
        hi = p.speed_max if hi is None else hi
        out = self.rng.normal(mean, std, k)
        bad = (out < lo) | (out > hi)
        for _ in range(100):
            if not bad.any():
                break
            out[bad] = self.rng.normal(mean, std, int(bad.sum()))
            bad = (out < lo) | (out > hi)
        out[bad] = np.clip(out[bad], lo, hi)
        return out

    def add_walkers(self, xy, route: int, flow: int = 0, v0=None, vel=None,
                    tau=None) -> np.ndarray:
        xy = np.asarray(xy, float).reshape(-1, 2)
        k = len(xy)
        if k == 0:
            return np.zeros(0, np.int64)
        if not np.all(np.isfinite(xy)):
            raise ValueError("positions: expected finite numbers")
        if route < 0 or route >= len(self.routes):
            raise ValueError(f"route: unknown route {route}")
        v0 = self.sample_speeds(k) if v0 is None else np.broadcast_to(
            np.asarray(v0, float), (k,)).copy()
        tau = self.params.tau if tau is None else tau
        dest = self.routes[route].destinations[0]
        return self.state.add(xy, vel, v0, tau, flow, route, 0, dest, self.time)

    def sample_positions(self, area, k: int, min_spacing: float = 0.0,
                         clearance: float = 0.25, tries: int = 50) -> np.ndarray:
        """k walkable points in ``area`` (rejection sampling; spacing best effort)."""
        pts = np.zeros((0, 2))
        for _ in range(tries):
            need = k - len(pts)
            if need <= 0:
                break
            cand = np.asarray(area.sample(self.rng, max(2 * need, 8)), float)
            cand = cand[self.walkable(cand, clearance)]
            if min_spacing > 0 and len(cand):
                others = np.vstack([pts, self.state.pos]) if self.state.n else pts
                keep = []
                for c in cand:
                    if len(keep) + len(pts) >= k:
                        break
                    near = others if not keep else np.vstack([others, np.array(keep)])
                    if len(near) == 0 or np.min(np.hypot(*(near - c).T)) >= min_spacing:
                        keep.append(c)
                cand = np.array(keep).reshape(-1, 2)
            pts = np.vstack([pts, cand[:need]])
        return pts[:k]

    def remove_walkers(self, ids) -> np.ndarray:
        rows = self.state.rows_of(ids)
        rows = rows[rows >= 0]
        removed = self.state.remove_rows(rows)
        if len(removed):
            self.removed_log.append(removed)
        return removed

    def drain_removed(self) -> np.ndarray:
        out = np.concatenate(self.removed_log) if self.removed_log else np.zeros(0, np.int64)
        self.removed_log = []
        return out

    def reset(self) -> None:
        if self.state.n:
            self.removed_log.append(self.state.id.copy())
        self.state.clear()
        self.time = 0.0
        self.steps = 0

    def set_robots(self, pos, vel, radius) -> None:
        self.robots_pos = np.ascontiguousarray(np.asarray(pos, float).reshape(-1, 2))
        self.robots_vel = np.ascontiguousarray(np.asarray(vel, float).reshape(-1, 2))
        self.robots_radius = np.ascontiguousarray(np.asarray(radius, float).reshape(-1))

    # ----------------------------------------------------------------- dynamics
    def _dest_tables(self):
        key = len(self.destinations)
        if self._tables_key != key:
            self._dkind = np.array([d.kind for d in self.destinations] or [0], np.int64)
            self._dparam = np.array([d.param for d in self.destinations] or [(0, 0, 0, 0)],
                                    np.float64).reshape(-1, 4)
            self._droute = np.array([d.route for d in self.destinations] or [-1], np.int64)
            self._dradius = np.array([d.radius for d in self.destinations] or [0.0])
            self._tables_key = key
        return self._dkind, self._dparam, self._droute, self._dradius

    def desired_directions(self) -> np.ndarray:
        n = self.state.n
        out = np.zeros((n, 2))
        if n == 0:
            return out
        dkind, dparam, droute, _ = self._dest_tables()
        rf = self._route_fields[0] if self._route_fields else None
        rx0, ry0, rres = (rf.x0, rf.y0, rf.res) if rf else (0.0, 0.0, 1.0)
        _desired(self.state.raw("pos"), self.state.raw("dest"), n, dkind, dparam, droute,
                 self._route_stack, rx0, ry0, rres, self.periodic_x, out)
        for hook in self.direction_hooks:
            hook(self, out)
        return out

    def _neighbour_grid(self) -> CellGrid:
        p = self.params
        cell = insertion_cell(p.cutoff)
        key = (cell, self.bounds, self.periodic_x)
        if self._grid_key != key:
            self._check_periodic(self.bounds, self.periodic_x)
            self._grid = CellGrid.covering(self.bounds, cell, self.periodic_x)
            self._grid_key = key
        return self._grid

    def compute_accelerations(self, edes: np.ndarray | None = None) -> np.ndarray:
        st, p = self.state, self.params
        n = st.n
        acc = np.zeros((n, 2))
        if n == 0:
            return acc
        if edes is None:
            edes = self.desired_directions()
        g = self._neighbour_grid()
        # the ellipses' axes (Eq7): actual velocities or |v| times the desired directions
        self.axis_velocity = forces.ellipse_steps(st.raw("vel"), edes, n, p.ellipse_axis)
        pairs = g.pack(st.raw("pos"), self.axis_velocity, n, p.step_time, p.cutoff)
        # Threads pay from about a thousand walkers on; below, their start-up costs more
        # than they save (bench, 1,000 walkers: 0.44 ms on one thread, 0.31 ms on two;
        # a few dozen walkers were measured slower on two threads than on one).
        use_threads = self.parallel and n >= self.parallel_min
        kernel = forces.social_forces_parallel if use_threads else forces.social_forces_serial
        # visit walkers cell by cell: neighbours in a cell scan the same candidate list,
        # which then stays in cache (measured: 14.5 -> 13.6 ms at 10,000 walkers, 2 /m^2)
        _, aorder = g.bin(st.raw("pos"), n)
        crowd = (st.raw("pos"), st.raw("vel"), edes, st.raw("v0"), st.raw("tau"))
        robots = (self.robots_pos, self.robots_vel, self.robots_radius, self.robot_V0)
        kernel(aorder, n, crowd, pairs, forces.law_parameters(p), self.borders.arrays(),
               robots, acc)
        for extra in self.extra_forces:
            extra(self, acc)
        return acc

    def step(self, k: int = 1) -> None:
        for _ in range(int(k)):
            self._step_once()

    def _step_once(self) -> None:
        st, p = self.state, self.params
        n = st.n
        if n:
            edes = self.desired_directions()
            acc = self.compute_accelerations(edes)
            if p.noise > 0:
                kick = self.rng.normal(0.0, p.noise * math.sqrt(p.dt), (n, 2))
            else:
                kick = np.zeros((0, 2))
            old = st.pos.copy()
            integrate(st.raw("pos"), st.raw("vel"), acc, st.raw("v0"), n, p.dt,
                      p.max_speed_factor, kick)
            self.blocked_steps += guard_crossings(old, st.raw("pos"), st.raw("vel"), n,
                                                  self.borders.arrays())
            if self.periodic_x:
                xmin, _, xmax, _ = self.bounds
                pos = st.raw("pos")
                pos[:n, 0] = xmin + np.mod(pos[:n, 0] - xmin, xmax - xmin)
            self._arrivals()
        self.time += p.dt
        self.steps += 1
        for hook in self.post_step:
            hook(self)

    def _arrivals(self) -> None:
        st = self.state
        dkind, dparam, _, dradius = self._dest_tables()
        arrived = _arrived(st.raw("pos"), st.raw("dest"), st.n, dkind, dparam, dradius)
        rows = np.nonzero(arrived)[0]
        # walkers far outside the world are lost to it: remove them too
        xmin, ymin, xmax, ymax = self.bounds
        pos = st.pos
        m = 5.0
        out = np.nonzero((pos[:, 0] < xmin - m) | (pos[:, 0] > xmax + m) |
                         (pos[:, 1] < ymin - m) | (pos[:, 1] > ymax + m))[0]
        if len(rows) == 0 and len(out) == 0:
            return
        remove = list(out)
        for r in rows:
            route = self.routes[st.route[r]]
            stage = st.stage[r] + 1
            if stage < len(route.destinations):
                st.raw("stage")[r] = stage
                st.raw("dest")[r] = route.destinations[stage]
            elif route.on_arrival == "loop":
                st.raw("stage")[r] = 0
                st.raw("dest")[r] = route.destinations[0]
            elif route.on_arrival == "remove":
                remove.append(r)
            # "stop": stays at its last goal, the driving term holds it there
        if remove:
            removed = st.remove_rows(np.array(remove))
            self.removed_log.append(removed)


@njit(cache=True)
def _nearest_in_dest(px, py, kind, p):
    if kind == 0:
        return min(max(px, p[0]), p[2]), min(max(py, p[1]), p[3])
    dx = px - p[0]
    dy = py - p[1]
    d = math.sqrt(dx * dx + dy * dy)
    if d <= p[2] or d == 0.0:
        return px, py
    return p[0] + dx * p[2] / d, p[1] + dy * p[2] / d


@njit(cache=True)
def _dest_distance(points, kind, param):
    """Distance from each point to a destination area (0 inside), as the kernels see it."""
    out = np.empty(points.shape[0])
    p = np.asarray(param, np.float64)
    for i in range(points.shape[0]):
        qx, qy = _nearest_in_dest(points[i, 0], points[i, 1], kind, p)
        out[i] = math.sqrt((qx - points[i, 0]) ** 2 + (qy - points[i, 1]) ** 2)
    return out


@njit(cache=True)
def _desired(pos, dest, n, dkind, dparam, droute, rstack, rx0, ry0, rres, periodic, out):
    """e_a of Eq3: towards the nearest point of the destination area, or along the route
    field where walls stand between (fast marching, routes.RouteField), or a fixed
    direction."""
    for i in range(n):
        d = dest[i]
        k = dkind[d]
        if k == 2:
            out[i, 0] = dparam[d, 0]
            out[i, 1] = dparam[d, 1]
            continue
        px = pos[i, 0]
        py = pos[i, 1]
        r = droute[d]
        if r >= 0:
            gx, gy = route_direction(rstack[r], px, py, rx0, ry0, rres)
            if gx != 0.0 or gy != 0.0:
                out[i, 0] = gx
                out[i, 1] = gy
                continue
        qx, qy = _nearest_in_dest(px, py, k, dparam[d])
        dx = qx - px
        dy = qy - py
        nrm = math.sqrt(dx * dx + dy * dy)
        if nrm > 1e-9:
            out[i, 0] = dx / nrm
            out[i, 1] = dy / nrm
        else:
            out[i, 0] = 0.0
            out[i, 1] = 0.0


@njit(cache=True)
def _arrived(pos, dest, n, dkind, dparam, dradius):
    out = np.zeros(n, np.bool_)
    for i in range(n):
        d = dest[i]
        k = dkind[d]
        if k == 2:
            continue
        qx, qy = _nearest_in_dest(pos[i, 0], pos[i, 1], k, dparam[d])
        if (qx - pos[i, 0]) ** 2 + (qy - pos[i, 1]) ** 2 <= dradius[d] ** 2:
            out[i] = True
    return out


class ScenarioRun:
    """A scenario turned into a Simulation with its destinations, routes and schedule.

    ``inject(i, k)`` places k walkers of flow i in its source area (walkable points, at
    least 0.4 m apart where space allows); ``advance(seconds)`` steps the physics and
    injects scheduled arrivals. The ROS scenario node does the same through services.
    """

    def __init__(self, scenario, seed: int | None = None, parallel: bool = True):
        self.scenario = scenario
        w = scenario.world
        self.seed = scenario.seed if seed is None else int(seed)
        self.sim = Simulation(w.bounds, walls=w.walls, obstacles=w.obstacles,
                              occupancy=w.map, periodic_x=w.periodic_x,
                              params=scenario.social_force, seed=self.seed,
                              parallel=parallel)
        self.flow_routes = []
        for f in scenario.flows:
            if f.direction is not None:
                dests = [self.sim.add_destination(direction=f.direction)]
            else:
                dests = [self.sim.add_destination(area=g, radius=f.goal_radius)
                         for g in f.goals]
            # scenario "next" = stay at the last goal once reached
            on = {"next": "stop"}.get(f.on_arrival, f.on_arrival)
            self.flow_routes.append(self.sim.add_route(dests, on))
        self.schedule = FlowScheduler(scenario.flows, self.seed)
        self.refused = 0
        for i, k in self.schedule.initial():
            self.inject(i, k)

    def inject(self, i: int, k: int) -> np.ndarray:
        """Place up to k walkers of flow i in its source area with the placement of the
        node's spawn service (core/spawning.py: walkable, spaced; the flow's route was
        made once, above); their ids. Unlike the node, walkers that cannot reach the
        goal are not left out. Those that find no walkable free spot count as refused."""
        f = self.scenario.flows[i]
        spec = SpawnSpec(label=f.name, source=f.source, count=k, speed=f.speed, flow=i)
        try:
            xy = spawning.positions(self.sim, spec, clearance=spawning.FLOW_CLEARANCE)
        except SpawnError:  # not one free spot
            xy = np.zeros((0, 2))
        self.refused += k - len(xy)
        return spawning.add(self.sim, spec, xy, self.flow_routes[i])

    def advance(self, seconds: float) -> None:
        """Advance by ``seconds`` rounded to whole integration steps."""
        self.advance_steps(int(round(seconds / self.sim.params.dt)))

    def advance_steps(self, steps: int) -> None:
        for _ in range(int(steps)):
            self.sim.step(1)
            for i, k in self.schedule.due(self.sim.time):
                self.inject(i, k)
