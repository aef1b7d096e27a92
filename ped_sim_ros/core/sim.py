"""The simulation: state + world + force law + integrator, one ``step()`` at a time.

    sim = Simulation(bounds=(0, 0, 50, 10), walls=[...], params=SocialForceParams())
    d = sim.add_destination(area=Area.rect(45, 0, 50, 10))   # or direction=(1, 0)
    r = sim.add_route([d], on_arrival="remove")
    ids = sim.add_walkers(xy, route=r, flow=0)
    sim.step(100)

A step: the desired directions e_a (``destinations``: towards each walker's
destination, along a ``routes.RouteField`` where walls stand between), the
accelerations of [HMS94] Eq8 (``forces``, on the cell lists of ``neighbours`` and the
``borders``), the integrator
(``integrate``), the wall guard (``borders.guard_crossings``), the footprint guard
(``contacts.guard_footprints``: no walker steps its body, a disc of ``body_radius``,
into a robot's footprint), then arrivals. Every part runs over chunks of rows on all
cores from ``parallel_min`` walkers on, with the same results as on one core
(``threads``); every ``sort_every`` steps the state is re-sorted by cell
(``CrowdState.permute``: ids move with their rows), so that the kernels read
neighbours one after the other whatever the order walkers came in; ``timings``
takes a ``step_clock.StepClock`` that times the phases (the benchmark's shares).
``scenario_run.ScenarioRun`` turns a scenario (``ped_sim_ros.scenario``) into a
Simulation and feeds it the walkers of its flows.

No ROS here: the ROS node (``ped_sim_ros.ros.sim_node``) and the CLI drive this class.
Randomness (desired speeds, fluctuations, spawn positions) comes from one seeded
``numpy.random.Generator``, so a seed reproduces a run exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import get_num_threads

from . import forces, spawning
from .borders import BorderField, world_borders
from .contacts import BODY_RADIUS, guard_footprints
from .destinations import (ARRIVED, DESIRED, DIRECTION, Destination, Route, area_to_table,
                           dest_distance)
from .geometry import point_in_polygon
from .integrate import ADVANCE
from .neighbours import CellGrid, choose_cell, insertion_cell, list_load
from .noise import Fluctuations
from .params import SocialForceParams
from .routes import RouteField
from .state import CrowdState
from .step_clock import NO_CLOCK
from .threads import pick

#: Steps between two sorts of the state by cell, and the crowd size from which it is
#: sorted. Measured (corridor of bench.py, 0.5 /m^2, one thread, CPU time per step,
#: best of 3 x 20 steps): 100,000 walkers 73 ms in the order they came in, 43 ms
#: sorted before every step (a sort costs 3 ms), 35 ms every 10 steps, 34 ms sorted
#: once and then left for 60 steps; 10,000 walkers 3.5 -> 2.9 ms; 2,000 walkers
#: 0.94 -> 0.88 ms; 1,000 walkers no difference. Every 20 steps (1 s) a walker has
#: moved at most 2.9 m, two cells, since the last sort.
SORT_EVERY = 20
SORT_MIN = 2000



@dataclass
class WorldPlan:
    """A world built beside a Simulation's own (``Simulation.prepare_world``)."""

    bounds: tuple
    periodic_x: bool
    walls: list
    obstacles: list
    occupancy: object
    segments: np.ndarray
    objects: np.ndarray
    borders: BorderField
    route_fields: list
    route_index: list



#: ``BorderField.arrays()`` of a world without borders (the types of a real one)
_NO_BORDERS = (np.zeros((0, 4)), np.zeros(0, np.int64), np.zeros(2, np.int64),
               np.zeros(0, np.int64), 0.0, 0.0, 1.0, 1, 1, np.zeros(1, np.int64),
               np.zeros(0, np.int64))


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
        #: the kicks of Eq1's fluctuations, drawn on all cores for large crowds
        self.fluctuations = Fluctuations(self.rng)
        self.parallel = parallel
        #: crowds smaller than this use the single-thread kernels even when parallel
        self.parallel_min = 1000
        #: the rows are re-sorted by cell every this many steps, from ``sort_min``
        #: walkers on (below, the whole state stays in cache anyway)
        self.sort_every = SORT_EVERY
        self.sort_min = SORT_MIN
        self._work: dict[str, np.ndarray] = {}
        #: a ``StepClock`` to time the phases of every step (bench), or None
        self.timings = None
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
        #: m, a walker's body disc for the footprint guard (issue 13)
        self.body_radius = BODY_RADIUS
        #: cancel the steps that take a walker's body into a robot's footprint
        self.footprint_guard = True
        #: walker steps the footprint guard cancelled
        self.footprint_steps = 0
        #: callables (sim, acc) that add accelerations, e.g. the trail force -grad V_tr
        self.extra_forces = []
        #: callables (sim) run after each step, e.g. the trail production Q_a (prod)
        self.post_step = []
        #: callables (sim, edes) that modify the desired directions e_a in place, e.g. a
        #: trail coupling through the desired direction (HKM97) instead of a force
        self.direction_hooks = []
        self.removed_log: list[np.ndarray] = []  # ids removed since last drained
        #: walkers removed because they were more than 5 m outside the bounds
        self.removed_outside = 0
        self._obstacles = [np.asarray(o, float).reshape(-1, 2) for o in obstacles]
        self._walls = [np.asarray(w, float).reshape(-1, 2) for w in walls]
        self._occupancy = occupancy
        self._build_borders()
        self._grid = None
        self._grid_key = None
        #: (cutoff, cell side) chosen by ``_adapt_cells``; None: ``insertion_cell``
        self._cell_choice = None
        #: re-choose the interaction grid's cell side from the crowd's list load at
        #: every sort of a crowd of ``sort_min`` walkers or more (``neighbours.choose_cell``)
        self.adaptive_cells = True
        self._tables_key = None   # the destination tables of _dest_tables, when built
        #: the velocities u whose multiple u * step_time was each walker's ellipse axis in
        #: the last force evaluation (Eq7, ``SocialForceParams.ellipse_axis``)
        self.axis_velocity = None

    # ----------------------------------------------------------------- world
    def _build_borders(self) -> None:
        self.segments, self.segment_objects, self.borders = world_borders(
            self.bounds, self._walls, self._obstacles, self._occupancy,
            self.params.wall_cutoff)

    def prepare_world(self, bounds, walls=(), obstacles=(), occupancy=None,
                      periodic_x: bool = False) -> "WorldPlan":
        """Everything a new world needs, built beside the current one: checked bounds,
        the borders, a route field for each destination that needs one. Nothing of
        the simulation changes (a failure, a MemoryError included, leaves it as it
        was) until :meth:`commit_world` adopts the plan."""
        b = tuple(float(v) for v in bounds)
        if not (b[2] > b[0] and b[3] > b[1]):
            raise ValueError(f"bounds: expected xmin < xmax and ymin < ymax, got {bounds}")
        self._check_periodic(b, bool(periodic_x))
        walls = [np.asarray(w, float).reshape(-1, 2) for w in walls]
        obstacles = [np.asarray(o, float).reshape(-1, 2) for o in obstacles]
        segments, objects, borders = world_borders(b, walls, obstacles, occupancy,
                                                   self.params.wall_cutoff)
        fields, index = [], []
        for d in self.destinations:
            if d.route >= 0 or (not borders.empty and d.kind != DIRECTION):
                index.append(len(fields))
                fields.append(self._make_route(d, b, borders))
            else:
                index.append(-1)
        return WorldPlan(b, bool(periodic_x), walls, obstacles, occupancy, segments, objects,
                         borders, fields, index)

    def commit_world(self, plan: "WorldPlan") -> None:
        """Adopt a world built by :meth:`prepare_world` (no allocation of its size)."""
        self.bounds = plan.bounds
        self.periodic_x = plan.periodic_x
        self._walls, self._obstacles, self._occupancy = (plan.walls, plan.obstacles,
                                                         plan.occupancy)
        self.segments, self.segment_objects, self.borders = (plan.segments, plan.objects,
                                                             plan.borders)
        for d, r in zip(self.destinations, plan.route_index):
            d.route = r
        self._route_fields = list(plan.route_fields)
        self._restack_routes()
        self._grid_key = None
        self._tables_key = None  # destinations' route indices changed

    def set_world(self, bounds, walls=(), obstacles=(), occupancy=None,
                  periodic_x: bool = False) -> None:
        """Replace bounds, borders and periodicity at once (ROS parameters, SetMap);
        built before anything changes, so a refused world leaves the old one."""
        self.commit_world(self.prepare_world(bounds, walls, obstacles, occupancy, periodic_x))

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
        self.set_world(self.bounds, walls, obstacles, occupancy, self.periodic_x)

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
            d = Destination(DIRECTION, (e[0] / nrm, e[1] / nrm, 0.0, 0.0), 0.0, -1, None)
        else:
            kind, param = area_to_table(area, radius)
            d = Destination(kind, param, float(radius), -1, area)
            if not self.borders.empty:
                d.route = len(self._route_fields)
                self._route_fields.append(self._make_route(d))
                self._restack_routes()
        self.destinations.append(d)
        return len(self.destinations) - 1

    def _make_route(self, d: Destination, bounds=None, borders=None) -> RouteField:
        def goal_mask(centers):
            dist = dest_distance(np.ascontiguousarray(centers, np.float64), d.kind,
                                  np.array(d.param, np.float64))
            return dist <= max(d.radius, 0.5 * self.route_resolution)
        return RouteField(self.bounds if bounds is None else bounds,
                          self.borders if borders is None else borders, goal_mask,
                          self.route_resolution)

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
        """k walkable points in ``area`` (rejection sampling; spacing best effort).

        A candidate is kept if it is at least ``min_spacing`` from every walker and every
        point kept before it; only the walkers within ``min_spacing`` of the area's
        bounding box can be that close, and they are looked up in cells of
        ``min_spacing`` (a spaced spawn into a crowd of 200,000 took 5 s comparing each
        candidate with all of them)."""
        pts = np.zeros((0, 2))
        near = None
        if min_spacing > 0:
            near = spawning.SpacingCells(min_spacing)
            x0, y0, x1, y1 = area.bbox
            pos = self.state.pos
            box = ((pos[:, 0] >= x0 - min_spacing) & (pos[:, 0] <= x1 + min_spacing) &
                   (pos[:, 1] >= y0 - min_spacing) & (pos[:, 1] <= y1 + min_spacing))
            near.add_many(pos[box])
        for _ in range(tries):
            need = k - len(pts)
            if need <= 0:
                break
            cand = np.asarray(area.sample(self.rng, max(2 * need, 8)), float)
            cand = cand[self.walkable(cand, clearance)]
            if near is not None and len(cand):
                keep = []
                for c in cand:
                    if len(keep) + len(pts) >= k:
                        break
                    if near.clear(c):
                        keep.append(c)
                        near.add(c)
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

    def threads(self) -> int:
        """Threads the kernels of a step use now: all of numba's from ``parallel_min``
        walkers on when ``parallel``, else one."""
        if self.parallel and self.state.n >= self.parallel_min:
            return get_num_threads()
        return 1

    def _buffer(self, name: str, rows: int, cols: int = 2) -> np.ndarray:
        """A work array of ``rows`` rows kept between steps (no fresh pages each step)."""
        a = self._work.get(name)
        if a is None or a.shape[0] < rows:
            a = np.empty((max(rows, 64) + max(rows, 64) // 4, cols))
            self._work[name] = a
        return a[:rows]

    def desired_directions(self) -> np.ndarray:
        """e_a of Eq3 for every walker (a fresh array), direction hooks applied."""
        out = np.zeros((self.state.n, 2))
        self._desired_into(out)
        return out

    def _desired_into(self, out: np.ndarray) -> None:
        n = self.state.n
        if n == 0:
            return
        dkind, dparam, droute, _ = self._dest_tables()
        rf = self._route_fields[0] if self._route_fields else None
        rx0, ry0, rres = (rf.x0, rf.y0, rf.res) if rf else (0.0, 0.0, 1.0)
        kern, nchunk = pick(DESIRED, n, self.threads(), light=True)
        kern(self.state.raw("pos"), self.state.raw("dest"), n, dkind, dparam, droute,
             self._route_stack, rx0, ry0, rres, self.periodic_x, out, nchunk)
        for hook in self.direction_hooks:
            hook(self, out)

    def _cell_side(self) -> float:
        """The interaction grid's cell side: ``insertion_cell`` of the cutoff, or the
        side ``_adapt_cells`` chose for this cutoff."""
        p = self.params
        if self._cell_choice is not None and self._cell_choice[0] == p.cutoff:
            return self._cell_choice[1]
        return insertion_cell(p.cutoff)

    def _adapt_cells(self, pairs, n: int) -> None:
        """At a sort step of a crowd of ``sort_min`` or more: the cell side predicted
        cheapest for the next steps (``neighbours.choose_cell``, from the list lengths
        the walkers scan now and their ellipse boxes; deterministic, so one thread and
        two choose alike). A new side makes the next step rebuild the grid; the
        accelerations change only by rounding (the order of the candidates)."""
        p = self.params
        if not self.adaptive_cells or n < self.sort_min or self.sort_every <= 0 or \
                self.steps % self.sort_every != 0:
            return
        start, _, src, _, x0, y0, cell, nx, ny, periodic, period = pairs
        load = list_load(self.state.raw("pos"), src, n, start, x0, y0, cell, nx, ny,
                         periodic, period, p.cutoff, max(1, n // 4096))
        now = self._cell_side()
        new = choose_cell(load, now, p.cutoff)
        if new != now:
            self._cell_choice = (p.cutoff, new)

    def _neighbour_grid(self) -> CellGrid:
        cell = self._cell_side()
        key = (cell, self.bounds, self.periodic_x)
        if self._grid_key != key:
            self._check_periodic(self.bounds, self.periodic_x)
            self._grid = CellGrid.covering(self.bounds, cell, self.periodic_x)
            self._grid_key = key
        return self._grid

    def compute_accelerations(self, edes: np.ndarray | None = None) -> np.ndarray:
        """The accelerations of Eq8 (extra forces included) for the current state, as a
        fresh array; ``edes`` defaults to ``desired_directions()``."""
        n = self.state.n
        acc = np.zeros((n, 2))
        if n == 0:
            return acc
        if edes is None:
            edes = self.desired_directions()
        self._accelerations(np.ascontiguousarray(edes, np.float64), acc)
        return acc

    def _accelerations(self, edes: np.ndarray, acc: np.ndarray, clock=None) -> None:
        st, p = self.state, self.params
        n = st.n
        clock = clock or NO_CLOCK
        g = self._neighbour_grid()
        # the ellipses' axes (Eq7): actual velocities or |v| times the desired directions
        self.axis_velocity = forces.ellipse_steps(st.raw("vel"), edes, n, p.ellipse_axis)
        # Threads pay from about a thousand walkers on; below, their start-up costs more
        # than they save (bench, 1,000 walkers: 0.44 ms on one thread, 0.31 ms on two;
        # a few dozen walkers were measured slower on two threads than on one).
        T = self.threads()
        pairs = g.pack(st.raw("pos"), self.axis_velocity, n, p.step_time, p.cutoff,
                       threads=T)
        self._adapt_cells(pairs, n)
        clock.mark("lists")
        kernel, nchunk = pick(forces.SOCIAL_FORCES, n, T)
        crowd = (st.raw("pos"), st.raw("vel"), edes, st.raw("v0"), st.raw("tau"))
        robots = (self.robots_pos, self.robots_vel, self.robots_radius, self.robot_V0)
        args = (n, nchunk, crowd, pairs, forces.law_parameters(p))
        kernel(*args, self.borders.arrays(), robots, acc)
        clock.mark("forces")
        if clock.split_borders:
            # the same kernel without borders, into a scratch array, to split its time
            # between pairs and borders; this run is not part of the step's time
            kernel(*args, _NO_BORDERS, robots, self._buffer("scratch", n))
            clock.mark("forces_without_borders", counted=False)
        for extra in self.extra_forces:
            extra(self, acc)
        clock.mark("extra_forces")

    def sort_by_cell(self) -> None:
        """Put the rows in cell order (the interaction grid's cells, row-major): the
        neighbours of a walker then sit next to it in memory. Ids move with their rows."""
        st = self.state
        if st.n > 1:
            T = self.threads()
            st.permute(self._neighbour_grid().order(st.raw("pos"), st.n, T), threads=T)

    def step(self, k: int = 1) -> None:
        for _ in range(int(k)):
            self._step_once()

    def _step_once(self) -> None:
        st, p = self.state, self.params
        n = st.n
        clock = self.timings if self.timings is not None else NO_CLOCK
        clock.start()
        if n:
            if n >= self.sort_min and self.sort_every > 0 and \
                    self.steps % self.sort_every == 0:
                self.sort_by_cell()
            clock.mark("sort")
            edes = self._buffer("edes", n)      # every row is written: no zeroing
            self._desired_into(edes)
            clock.mark("desired")
            acc = self._buffer("acc", n)
            self._accelerations(edes, acc, clock)
            if p.noise > 0:
                kick = self.fluctuations.draw(n, p.noise * math.sqrt(p.dt),
                                              self.threads())
            else:
                kick = np.zeros((0, 2))
            kern, nchunk = pick(ADVANCE, n, self.threads())
            hits = np.zeros(nchunk, np.int64)
            xmin, _, xmax, _ = self.bounds
            old = self._buffer("old", n)
            kern(
                st.raw("pos"), st.raw("vel"), acc, st.raw("v0"), n, p.dt,
                p.max_speed_factor, kick, old, self.borders.arrays(),
                self.periodic_x, xmin, xmax - xmin, nchunk, hits)
            self.blocked_steps += int(hits.sum())
            if self.footprint_guard and len(self.robots_pos):
                # after the wall guard; the step old -> new is taken by minimum image,
                # so a walker the periodic wrap moved is judged by the step it made
                period = xmax - xmin if self.periodic_x else 0.0
                self.footprint_steps += guard_footprints(
                    old, st.raw("pos"), st.raw("vel"), n, self.robots_pos,
                    self.robots_radius, float(self.body_radius), period)
            clock.mark("integration")
            self._arrivals()
            clock.mark("arrivals")
        self.time += p.dt
        self.steps += 1
        for hook in self.post_step:
            hook(self)
        clock.mark("post_step")
        clock.stop()

    def _arrivals(self) -> None:
        st = self.state
        dkind, dparam, _, dradius = self._dest_tables()
        # 1: arrived; 2: far outside the world, lost to it (removed too); 3: both
        flag = np.zeros(st.n, np.int8)
        xmin, ymin, xmax, ymax = self.bounds
        kern, nchunk = pick(ARRIVED, st.n, self.threads(), light=True)
        kern(st.raw("pos"), st.raw("dest"), st.n, dkind, dparam, dradius,
             (xmin - 5.0, ymin - 5.0, xmax + 5.0, ymax + 5.0), flag, nchunk)
        hit = np.nonzero(flag)[0]
        if len(hit) == 0:
            return
        rows = hit[(flag[hit] & 1) != 0]
        out = hit[(flag[hit] & 2) != 0]
        self.removed_outside += len(out)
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
