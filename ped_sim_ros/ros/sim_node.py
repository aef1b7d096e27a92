"""The simulation node ``ped_sim``: the crowd of the core, published over ROS 2.

Table of contents (docs/ros_interface.md has the full tables); ``SimNode.__init__``
creates all of it, each callback is a few lines calling into:

* parameters (:data:`PARAMETERS`, ros/parameters.py): the model (``social_force.*`` =
  core.params.SocialForceParams, ``trail.*`` = TrailParams, ``lattice.*`` =
  core.lattice_params.LatticeParams), the world (``world.*``, ``map_file``; ros/world.py),
  robots (``robot_*``) and the node's own (rates, frame, limits). A change is checked
  whole and then applied (``_apply_changes``), or refused with its reason.
* the model that steps (ros/engines.py): the social force Simulation (with its trail
  field) or the lattice of the active walker model.
* publishes (ros/publishing.py), every 1/``publish_rate`` s of *sim* time, stamped with
  sim time and ``frame_id``: ``pedestrians`` (geometry_msgs/PoseArray),
  ``pedestrians_cloud`` (sensor_msgs/PointCloud2), ``pedestrian_markers``
  (visualization_msgs/MarkerArray), all in ascending walker id; every physics step
  ``/clock`` (rosgraph_msgs/Clock, absolute: the ``clock_topic`` parameter); on every
  change of the world's grid ``map`` (nav_msgs/OccupancyGrid, transient local; the
  world it starts with, then each different one once); with trails
  every 1/``trail_rate`` s ``trail_potential`` (OccupancyGrid 0..100, transient local)
  and ``trail_potential_raw`` (sensor_msgs/Image 32FC1); once per wall second
  ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, ros/diagnostics.py).
* services: ``spawn``, ``remove`` (rcl_interfaces/SetParameters), ``spawn_walker``
  (nav_msgs/GetPlan), ``reset``, ``clear_trails`` (std_srvs/Trigger), ``pause``
  (std_srvs/SetBool), ``set_map`` (nav_msgs/SetMap), ``get_map`` (nav_msgs/GetMap).
  ros/services.py parses the requests (and writes down what their fields mean);
  core/spawning.py places the walkers.
* subscribes to the robots listed in ``robot_odometry_topics`` (nav_msgs/Odometry)
  and ``robot_pose_topics`` (geometry_msgs/PoseStamped), ros/robots.py.
* the robots' side (ros/fleet.py): built-in robots (``robots``: ``<robot>/cmd_vel`` in,
  ``<robot>/odom`` and TF out), every robot's ``<robot>/scan`` and ``<robot>/people``
  (``robot_sensors`` for external robots), ``<robot>/contacts`` and
  ``<robot>/social_metrics``.
* one timer steps the physics so that sim time follows ``real_time_factor`` x wall
  time (ros/pacing.py); it runs on the steady clock, so ``use_sim_time`` (true in a
  Nav2 launch) changes nothing: this node is the clock's source. The kernels are
  compiled first, on a world of their own (core/warmup.py), so that the first steps are
  not taken for falling behind.
* bounds (scenario/limits.py, the scenario files' own): a spawn must fit its source
  area (the jam density) and one request places at most MAX_SPAWN_PER_REQUEST walkers;
  max_walkers, the world and its grids must fit the memory budget; a new world is
  built first and committed last (ros/world.py).

Everything runs in the executor's thread: service callbacks run between physics
steps, so no locks are needed. Every request is validated; a NaN never reaches a
message.

(Over 600 lines: the parameter table and one short method per topic, service and kind
of change; what they do is in the modules named above.)
"""
from __future__ import annotations

import math
import sys
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetMap, GetPlan, SetMap
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, PointCloud2
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from ..core.fleet import Every as fleet_every
from ..core.maps import OccupancyMap
from ..core.lattice_params import LatticeParams
from ..core.params import SocialForceParams, TrailParams
from ..core.spawning import DEFAULT_GOAL_RADIUS, SpawnError, Spawner
from ..core.warmup import warm_up
from ..scenario import limits
from . import context, diagnostics, engines, pacing, publishing
from . import services as sv
from . import world as wd
from .engines import MODELS, LatticeEngine, SocialForceEngine
from .fleet import Fleet
from .parameters import STRING_ARRAY, Declared, Parameters, touches
from .publishing import LATCHED, QOS, Publishing
from .robots import Robots
from .services import RequestError
from .world import World



def _budget() -> int:
    """The memory budget for the parameter table (an unreadable $PED_SIM_MEMORY_BUDGET
    is refused when the node starts)."""
    try:
        return limits.memory_budget()
    except ValueError:
        return limits.DEFAULT_MEMORY_BUDGET


#: The largest max_walkers the memory budget allows (scenario/limits.py); the default
#: is 200,000 (scenario.limits.MAX_WALKERS), or half of this with a budget too small
#: for that (room for the world).
MAX_WALKERS = limits.max_walkers_for(_budget())

#: The node's own parameters (ranges: lo, hi), declared in this order.
PARAMETERS = (
    Declared("frame_id", "map", "frame of every header and of every request pose",
             read_only=True),
    Declared("publish_rate", 20.0, "pedestrians, pedestrians_cloud, pedestrian_markers "
             "per second of sim time [Hz]", 0.1, 1000.0),
    Declared("real_time_factor", 1.0, "sim seconds per wall second; 0 = as fast as "
             "possible", 0.0, 1000.0),
    Declared("clock_topic", pacing.CLOCK_TOPIC, "topic of the sim time (rosgraph_msgs/"
             "Clock); absolute by default, so a namespace does not move it (as Gazebo)",
             read_only=True),
    Declared("start_paused", False, "start paused (the scenario node unpauses once the "
             "crowd is in)", read_only=True),
    Declared("seed", 0, "seed of the simulation's random numbers; a reset reseeds with it",
             0, 2**62),
    Declared("max_walkers", min(limits.MAX_WALKERS, MAX_WALKERS // 2), "spawn requests "
             "beyond this many live walkers are refused; the range is what the memory "
             f"budget ({limits.MEMORY_BUDGET_ENV}, default 4 GiB) holds at "
             f"{limits.NODE_WALKER_BYTES} bytes per walker, less what the world's grids "
             "take (scenario/limits.py)", 1, MAX_WALKERS),
    Declared("publish_markers", True, "publish pedestrian_markers (skipped anyway with no "
             "subscriber)"),
    Declared("marker_scale", 1.0, "arrow length = speed x marker_scale [s]", 0.0, 100.0),
    Declared("trail_rate", 1.0, "trail_potential messages per second of sim time [Hz]",
             0.01, 100.0),
    Declared("trail_reference", 0.0, "active_walker: |V_tr| shown as 100 in "
             "trail_potential; 0 = lattice.saturation if set, else q T (one walker's "
             "steady marking)", 0.0, 1e12),
    Declared("map_resolution", 0.1, "cell size of the map topic for vector walls [m]",
             0.01, 10.0),
    Declared("map_file", "", "Nav2 map YAML (map_server format) loaded as walls at "
             "start-up; the world bounds become the map's extent"),
    Declared("default_goal_radius", DEFAULT_GOAL_RADIUS, "goal radius of spawn_walker "
             "when tolerance is 0 [m]", 0.01, 100.0),
    Declared("spawn_clearance", 0.2, "a start closer than this to a wall is refused [m]",
             0.0, 5.0),
    Declared("parallel_min_walkers", 2000, "the force kernel uses all cores from this many "
             "walkers on (fewer: one thread, which is faster for small crowds); 0 = always",
             0, 10**9),
    Declared("max_destinations", 256, "distinct goals kept (each costs a route field when "
             "walls exist); a reset forgets them", 1, 100000),
    Declared("world.bounds", [0.0, 0.0, 50.0, 50.0], "[xmin, ymin, xmax, ymax] of the "
             "world [m]; walkers further than 5 m outside are removed"),
    Declared("world.periodic_x", False, "x wraps around (corridor without ends)"),
    Declared("world.walls", STRING_ARRAY,
             "wall polylines, one string each: 'x0,y0 x1,y1 ...' [m]"),
    Declared("world.obstacles", STRING_ARRAY,
             "obstacle polygons, one string each: 'x0,y0 x1,y1 x2,y2 ...'"),
    Declared("robot_odometry_topics", STRING_ARRAY,
             "nav_msgs/Odometry topics of robots (twist in child_frame_id)"),
    Declared("robot_pose_topics", STRING_ARRAY, "geometry_msgs/PoseStamped topics of "
             "robots (velocity from successive poses)"),
    Declared("robot_radius", 0.3, "body radius of a robot [m]", 0.0, 10.0),
    Declared("robot_V0", SocialForceParams().V0, "strength of a robot's repulsion "
             "[m^2/s^2] (default: the pedestrians' default V0)", 0.0, 1000.0),
    Declared("robot_timeout", 1.0, "a robot silent for this long (wall s) stops "
             "repelling; 0 = never", 0.0, 1e6),
    Declared("robots", STRING_ARRAY, "built-in robots, one JSON or YAML mapping each: "
             "name, start, model, radius, limits, goal, frames, sensors "
             "(docs/ros_interface.md#built-in-robots)"),
    Declared("robot_sensors", STRING_ARRAY, "sensors of external robots, one mapping "
             "each: robot (its topic's namespace), frame, mount, scan, people"),
    Declared("walker_body_radius", 0.2, "a walker's body disc: no walker steps it into a "
             "robot's footprint; overlap = contact [m]", 0.01, 5.0),
    Declared("social_metrics_rate", 1.0, "<robot>/social_metrics per second of sim time "
             "[Hz]", 0.01, 100.0),
    Declared("model", "social_force", "social_force (Eq1-Eq9, optional trails) or "
             "active_walker (lattice model of non-directed trails, Fig. 5)"),
)
#: The model's parameters: ``prefix.field`` for each field of each dataclass.
MODEL_PARAMETERS = (("social_force", SocialForceParams), ("trail", TrailParams),
                    ("lattice", LatticeParams))
#: Parameters whose change re-anchors the pacing and resets the step timer.
PACING_PARAMETERS = {"real_time_factor", "publish_rate", "social_force.dt",
                     "lattice.step_time"}


class SimNode(Node):
    """The ``ped_sim`` node. ``tap``: optional callable(topic, type_name, qos, data,
    time_ns) called with every message this node publishes (the recorder of
    ``ped-sim run --record``); with a tap, topics are published even without
    subscribers so that the recording is complete. ``grid``: the grid part of the
    world it starts with (a core.maps.OccupancyMap beside the ``world.*`` parameters;
    ``ped-sim run`` passes its scenario's map, a separate node takes ``map_file``)."""

    def __init__(self, node_name: str = "ped_sim", *, tap=None,
                 grid: OccupancyMap | None = None, **node_kwargs):
        super().__init__(node_name, **node_kwargs)
        p = self.params = Parameters(self, PARAMETERS, MODEL_PARAMETERS)
        self.frame_id = p("frame_id")
        self.stats = {"steps": 0, "frames": 0, "step_s": 0.0, "publish_s": 0.0,
                      "step_max_s": 0.0, "spawned": 0, "refused": 0, "lost_nonfinite": 0}

        self.sf_params = p.collect(SocialForceParams, "social_force")
        self.trail_params = p.collect(TrailParams, "trail")
        self.world = wd.from_parameters(p, occupancy=grid)
        if p("map_file"):
            self.world.occupancy, self.world.bounds = wd.load_map_file(p("map_file"))
            p.set_quietly(wd.as_parameters(self.world))
        self._check_memory("world", self.world)
        self._new_simulation(t0=0.0)
        self.engine = self._new_engine(p("model"), t0=0.0)

        out = self.out = Publishing(self, self.frame_id, tap, self.stats)
        self.published = out.published
        self.pub_poses = out.publisher(PoseArray, "pedestrians", QOS)
        self.pub_cloud = out.publisher(PointCloud2, "pedestrians_cloud", QOS)
        self.pub_markers = out.publisher(MarkerArray, "pedestrian_markers", QOS)
        self.pub_clock = out.publisher(
            Clock, pacing.checked_topic(self, p("clock_topic"), "clock_topic"), QOS)
        self.pub_map = out.publisher(OccupancyGrid, "map", LATCHED)
        self.pub_trail = out.publisher(OccupancyGrid, "trail_potential", LATCHED)
        self.pub_trail_raw = out.publisher(Image, "trail_potential_raw", QOS)
        self.pub_diagnostics = out.publisher(DiagnosticArray, diagnostics.TOPIC, QOS)

        self.create_service(SetParameters, "spawn", self._on_spawn)
        self.create_service(GetPlan, "spawn_walker", self._on_spawn_walker)
        self.create_service(SetParameters, "remove", self._on_remove)
        self.create_service(Trigger, "reset", self._on_reset)
        self.create_service(Trigger, "clear_trails", self._on_clear_trails)
        self.create_service(SetBool, "pause", self._on_pause)
        self.create_service(SetMap, "set_map", self._on_set_map)
        self.create_service(GetMap, "get_map", self._on_get_map)

        self.robots = Robots(self, self.frame_id)
        self.robots.subscribe(p("robot_odometry_topics"), p("robot_pose_topics"))
        self.fleet = Fleet(self, out, self.frame_id, p("seed"))
        self.fleet.metrics_every = fleet_every(p("social_metrics_rate"))
        self.fleet.configure(*Fleet.check(p("robots"), p("robot_sensors")), self.sim)

        p.on_change(self._apply_changes)

        self.paused = bool(p("start_paused"))
        self.health = diagnostics.Health(f"{self.get_fully_qualified_name().lstrip('/')}: "
                                         "simulation", self.get_logger())
        self.create_timer(diagnostics.PERIOD_S, self._publish_diagnostics,
                          clock=pacing.wall_clock())
        self._warm_up()
        self.pacing = pacing.Pacing(lambda: self.engine.time, self.engine.time)
        self._timer = self.create_timer(self._timer_period(), self._on_tick,
                                        clock=pacing.wall_clock())
        self._map: OccupancyMap | None = None      # the grid last sent on ``map``
        self._publish_map()
        self.get_logger().info(
            f"ped_sim ready: frame {self.frame_id!r}, {p('publish_rate'):g} Hz, real-time "
            f"factor {p('real_time_factor'):g}, world {list(self.world.bounds)}"
            + (" (paused)" if self.paused else ""))

    @property
    def time(self) -> float:
        """Sim time, s."""
        return self.engine.time

    def _time_ns(self) -> int:
        return int(round(self.engine.time * 1e9))

    # ---------------------------------------------------------------- stepping
    def _on_tick(self) -> None:
        """The step timer: step as far as the pacing says; paused, keep /clock going."""
        if self.pacing.retime_pending:
            self._retime()
        if self.paused:
            self._idle()
            return
        self._update_robots()
        rtf = self.params("real_time_factor")
        self.pacing.catch_up(self.step_once, lambda: not self.paused, rtf,
                             self.params("publish_rate"), self.engine.dt)
        if self.pacing.falling_behind(rtf):
            self._warn_behind(rtf)

    def _idle(self) -> None:
        self._publish_clock()
        if self.out.stale:
            self.publish_frame()
        self.out.keep_markers()

    def step_once(self) -> None:
        """One physics step, /clock, and the frame / trail messages that fall due. An
        error in the physics pauses the simulation (logged); the node stays up."""
        t0 = time.perf_counter()
        robots = isinstance(self.engine, SocialForceEngine)
        try:
            if robots:
                self.fleet.before_step(self.sim, self.engine.dt)
            self.engine.step()
        except Exception as e:  # keep serving: the user can fix the world and resume
            self.get_logger().error(f"physics step failed at sim time {self.time:.3f} s, "
                                    f"simulation paused: {type(e).__name__}: {e}\n"
                                    + traceback.format_exc())
            self.set_paused(True)
            return
        took = time.perf_counter() - t0
        self.stats["steps"] += 1
        self.stats["step_s"] += took
        self.stats["step_max_s"] = max(self.stats["step_max_s"], took)
        self._publish_clock()
        t, dt = self.engine.time, self.engine.dt
        if robots:
            self.fleet.after_step(self.sim, self._time_ns(), dt)
        if self.pacing.frame_due(t, dt, self.params("publish_rate")):
            self.publish_frame()
        if (self.trail is not None or isinstance(self.engine, LatticeEngine)) \
                and self.pacing.trail_due(t, dt, self.params("trail_rate")):
            self._publish_trail()
        if self.pacing.stop_due(t, dt):
            self.set_paused(True)

    def set_paused(self, paused: bool) -> None:
        if paused == self.paused:
            return
        self.paused = paused
        self.pacing.anchor()
        self._retime()

    def _timer_period(self) -> float:
        return pacing.timer_period(self.paused, self.params("real_time_factor"),
                                   self.params("publish_rate"), self.engine.dt)

    def _retime(self) -> None:
        self.pacing.retime_pending = False
        self._timer.timer_period_ns = int(self._timer_period() * 1e9)
        self._timer.reset()

    def _warn_behind(self, rtf: float) -> None:
        s = self.stats
        step_ms = 1e3 * s["step_s"] / max(s["steps"], 1)
        pub_ms = 1e3 * s["publish_s"] / max(s["frames"], 1)
        self.get_logger().warning(
            f"cannot keep up: achieved real-time factor {self.pacing.achieved_rtf:.2f} of "
            f"{rtf:g} requested ({self.engine.n} walkers, {step_ms:.1f} ms per step, "
            f"{pub_ms:.1f} ms per frame); lower real_time_factor, publish_rate or the "
            "crowd", throttle_duration_sec=5.0)

    def _update_robots(self) -> None:
        p = self.params
        self.fleet.set_external(self.robots.live(p("robot_timeout")), p("robot_radius"))
        self.fleet.hand_to(self.sim)
        self.sim.robot_V0 = float(p("robot_V0"))

    # ---------------------------------------------------------------- publishing
    def _publish_clock(self) -> None:
        self.out.clock(self.pub_clock, self._time_ns())

    def publish_frame(self) -> None:
        """pedestrians, pedestrians_cloud, pedestrian_markers of the current state."""
        p = self.params
        markers = self.pub_markers if p("publish_markers") else None
        lifetime = publishing.marker_lifetime(p("publish_rate"), p("real_time_factor"),
                                              getattr(self.pacing, "achieved_rtf", math.nan))
        ns = self._time_ns()
        ids, xy, vel = self.out.frame(self.engine, ns, self.pub_poses, self.pub_cloud, markers,
                                      p("marker_scale"), lifetime)
        if isinstance(self.engine, SocialForceEngine):
            self.fleet.frame(self.sim, ns, ids, xy, vel, self.engine.dt)

    def _publish_trail(self) -> None:
        """The trail grids (the latched one whether or not anyone listens)."""
        if self.trail is None and not isinstance(self.engine, LatticeEngine):
            return
        grids = publishing.trail_grids(self.engine, self.trail,
                                       float(self.trail_params.resolution),
                                       self.params("trail_reference"))
        self.out.trail(grids, self._time_ns(), self.pub_trail, self.pub_trail_raw)

    def _publish_diagnostics(self) -> None:
        """/diagnostics, once per wall second (ros/diagnostics.py)."""
        ns = self._time_ns()
        msg = self.health.array(publishing.stamp(ns), sim_time=self.time, walkers=self.engine.n,
                                paused=self.paused, rtf=self.params("real_time_factor"),
                                stats=self.stats, removed_outside=self.sim.removed_outside,
                                refused=self.stats["refused"] + self.params.refused)
        self.out.diagnostics(self.pub_diagnostics, msg, ns)

    def map_grid(self, world: World | None = None, changes: dict | None = None) -> OccupancyMap:
        """The walls (of ``world``, default the node's; map_resolution with pending
        ``changes``) as an occupancy grid: the map topic and the GetMap reply."""
        res = self.params("map_resolution", changes)
        if isinstance(self.engine, LatticeEngine):
            ew, eh = self.engine.model.extent
            return OccupancyMap.from_geometry((0.0, 0.0, ew, eh), res)
        return wd.map_grid(world or self.world, res)

    def _publish_map(self, grid: OccupancyMap | None = None, data: bytes | None = None) -> None:
        """The latched ``map``: the walls' grid (``data``: its message, if built), sent
        only when it differs from the last one (a world set again unchanged, an empty
        set_map over no grid, sends nothing: a recording holds each world once)."""
        grid = grid if grid is not None else self.map_grid()
        if wd.same_grid(self._map, grid):
            return
        self._map = grid
        self.out.map(self.pub_map, self._map, self._time_ns(), data)

    def _warm_up(self) -> None:
        """Compile the kernels before pacing starts (core/warmup.py); not counted in the
        step statistics."""
        took = warm_up(self.sf_params, self.trail_params,
                       self.params.collect(LatticeParams, "lattice"))
        self.get_logger().info(f"kernels warmed up in {took:.2f} s")

    # ---------------------------------------------------------------- the model
    def _new_simulation(self, t0: float) -> None:
        """An empty Simulation of the world (its spawner, its trail field) at ``t0``."""
        self.sim = engines.build_simulation(self.world, self.sf_params,
                                            int(self.params("seed")),
                                            self.params("robot_V0"), t0)
        self.spawner = Spawner(self.sim)
        self.trail = engines.attach_trail(self.sim, None, self.trail_params)
        self.sim.body_radius = float(self.params("walker_body_radius"))
        self.spawner.max_density = limits.MAX_DENSITY
        self._update_route_budget()

    def _check_memory(self, what: str, world: World, changes: dict | None = None) -> None:
        """RequestError if ``world`` (with pending parameter ``changes``) and max_walkers
        walkers exceed the memory budget (ros/world.py)."""
        wd.check_node_memory(self.params, what, world, wd.routes_of(getattr(self, "sim", None)),
                             self.trail_params, changes)

    def _update_route_budget(self, changes: dict | None = None) -> None:
        """What the memory budget leaves for route fields (core.spawning.Spawner)."""
        self.spawner.route_budget = wd.route_budget(self.params, self.world,
                                                    self.trail_params, changes)
        self.spawner.route_field_bytes = wd.route_field_bytes(self.world)

    def _new_engine(self, model: str, t0: float, changes: dict | None = None):
        if model == "active_walker":
            return engines.build_lattice(
                self.params.collect(LatticeParams, "lattice", changes), t0)
        return SocialForceEngine(self.sim, self.params("parallel_min_walkers"))

    def _switch_engine(self, model: str, changes: dict) -> None:
        """Run ``model`` from now on (or the lattice anew); the social force crowd waits
        while the lattice runs."""
        self.out.delete_all(self._markers_pub(), self._time_ns())
        t = self.engine.time
        self.engine = self._new_engine(model, t, changes)
        if model == "social_force":
            self.sim.time = max(self.sim.time, t)
        self.out.stale = True
        self._publish_map()

    def reset(self) -> int:
        """Empty the crowd, clear trails and forget goals; sim time runs on (no clock jump
        back, so TF buffers and sim-time subscribers need nothing special)."""
        n = self.engine.n
        self.out.delete_all(self._markers_pub(), self._time_ns())
        t = self.engine.time
        next_id, outside = self.sim.state.next_id, self.sim.removed_outside
        self.sim.drain_removed()
        self._new_simulation(t0=t)
        self.sim.state.next_id = next_id   # ids are never reused within a node's life
        self.sim.removed_outside = outside  # counted over the node's life
        self.engine = self._new_engine(self.engine.kind, t)
        self.fleet.reset(self.sim)
        self.out.stale = True
        self._publish_trail()
        return n

    def _markers_pub(self):
        return self.pub_markers if self.params("publish_markers") else None

    def _set_world(self, world: World, skip=frozenset(), changes: dict | None = None) -> None:
        """Replace the walls (and bounds): checked against the memory budget (with the
        pending parameter ``changes``), built beside the current world (borders, route
        fields, trail grid, the map and its message; ros/world.py), then committed, so
        that a refused or failed world changes nothing. Walkers now inside a wall are
        removed. The world.* parameters are updated to match, except those in ``skip``
        (being set by the caller)."""
        self._check_memory("world", world, changes)
        new = wd.prepare(self.sim, world, self.trail_params,
                         lambda w: self.map_grid(w, changes))
        changed = not wd.same_grid(self._map, new.grid)   # the map goes out if it changed
        try:
            data = self.out.map_bytes(new.grid, self._time_ns()) if changed else None
        except MemoryError:
            raise RequestError("map: out of memory while encoding the new map; the old "
                               "world is kept") from None
        # commit: nothing below allocates in proportion to the world
        self.sim.commit_world(new.plan)
        self.world = world
        gone = wd.evict(self.sim)
        if len(gone):
            self.get_logger().info(f"new walls: removed {len(gone)} walkers now inside "
                                   "a wall or outside the world")
        if self.trail is not None:
            self.trail.detach(self.sim)
        self.trail = new.trail.attach(self.sim) if new.trail is not None else None
        synced = [q for q in wd.as_parameters(world) if q.name not in skip]
        if synced:
            self.params.set_quietly(synced)
        self._update_route_budget(changes)
        self.out.stale = True
        if changed:
            self._publish_map(new.grid, data)

    def _apply_changes(self, c: dict) -> None:
        """A parameter change {name: value} (ros/parameters.py): all of it is checked
        first (raising leaves everything as it was), then applied."""
        p = self.params
        sf = p.collect(SocialForceParams, "social_force", c) if touches(c, "social_force.") \
            else None
        tr = p.collect(TrailParams, "trail", c) if touches(c, "trail.") else None
        lat = p.collect(LatticeParams, "lattice", c) if touches(c, "lattice.") else None
        model = p("model", c)
        if model not in MODELS:
            raise RequestError(f"model: expected one of {', '.join(MODELS)}, got {model!r}")
        world = wd.from_parameters(p, c, self.world.occupancy) if touches(c, "world.") \
            else None
        fleet = Fleet.check(p("robots", c), p("robot_sensors", c)) \
            if {"robots", "robot_sensors"} & set(c) else None
        if c.get("map_file"):
            occ, bounds = wd.load_map_file(c["map_file"])
            w = self.world
            world = world or World(w.bounds, w.periodic_x, w.walls, w.obstacles)
            world.occupancy = occ
            if "world.bounds" not in c:
                world.bounds = bounds
        tp = tr or self.trail_params
        if tp.enabled and (tr is not None or world is not None):
            engines.check_trail(tp, world or self.world)
        if world is not None or {"max_walkers", "map_resolution"} & set(c) \
                or tr is not None:
            self._check_memory("parameters", world or self.world, c)

        if sf is not None:
            rebuild_borders = sf.wall_cutoff != self.sf_params.wall_cutoff
            self.sf_params = sf
            self.sim.params = sf
            if rebuild_borders and world is None:
                world = self.world
        if world is not None:
            self._set_world(world, skip=set(c), changes=c)
        if tr is not None:
            self.trail_params = tr
            self.trail = engines.attach_trail(self.sim, self.trail, tr)
        if "parallel_min_walkers" in c and isinstance(self.engine, SocialForceEngine):
            self.engine.parallel_min = int(c["parallel_min_walkers"])
        if fleet is not None:
            self.fleet.configure(*fleet, self.sim)
        if "walker_body_radius" in c:
            self.sim.body_radius = float(c["walker_body_radius"])
        if "seed" in c:
            self.fleet.set_seed(c["seed"])
        if "social_metrics_rate" in c:
            self.fleet.metrics_every = fleet_every(c["social_metrics_rate"])
        if "robot_odometry_topics" in c or "robot_pose_topics" in c:
            self.robots.subscribe(p("robot_odometry_topics", c), p("robot_pose_topics", c))
        if model != self.engine.kind or (lat is not None and model == "active_walker"):
            self._switch_engine(model, c)
        if PACING_PARAMETERS & set(c):
            self.pacing.anchor()
            self.pacing.retime_pending = True
        self._update_route_budget(c)

    # ---------------------------------------------------------------- services
    def _refuse(self, service: str, item: str, err: Exception) -> str:
        """Log a refused request; returns the reason for the reply. A RequestError or
        SpawnError is the caller's fault; anything else is ours (logged with its
        traceback)."""
        self.stats["refused"] += 1
        if isinstance(err, (RequestError, SpawnError)):
            reason = str(err)
            self.get_logger().warning(f"{service} {item!r} refused: {reason}")
        else:
            reason = f"internal error: {type(err).__name__}: {err}"
            self.get_logger().error(f"{service} {item!r} refused: {reason}\n"
                                    + traceback.format_exc())
        return reason

    def _each_item(self, service: str, request, response, serve):
        """One result per parameter of a SetParameters request: ``serve(parameter)``
        returns the reason of a success, or raises the reason of a refusal."""
        for prm in request.parameters:
            try:
                response.results.append(SetParametersResult(successful=True,
                                                            reason=serve(prm)))
            except Exception as e:
                response.results.append(SetParametersResult(
                    successful=False, reason=self._refuse(service, prm.name, e)))
        return response

    def _require_social_force(self, what: str) -> None:
        if not isinstance(self.engine, SocialForceEngine):
            raise RequestError(f"{what}: the active_walker model has a fixed population of "
                               "lattice walkers (set lattice.n_walkers)")

    def spawn(self, spec) -> tuple:
        """Place the walkers of one request item (core.spawning.SpawnSpec); (ids, note),
        or RequestError / SpawnError."""
        self._require_social_force("spawn")
        p = self.params
        ids, note = self.spawner.spawn(spec, clearance=float(p("spawn_clearance")),
                                       max_walkers=int(p("max_walkers")),
                                       max_destinations=p("max_destinations"))
        self.stats["spawned"] += len(ids)
        self.out.stale = True
        return ids, note

    def _on_spawn(self, request, response):
        counts = sv.RequestCounts(int(self.params("max_walkers")))

        def serve(prm) -> str:
            spec = counts.take(sv.spawn_from_parameter(prm, self.frame_id, counts.limit))
            ids, note = self.spawn(spec)
            return sv.format_ids(ids) + note
        return self._each_item("spawn", request, response, serve)

    def _on_spawn_walker(self, request, response):
        try:
            spec = sv.spawn_from_plan_request(request, self.frame_id,
                                              float(self.params("default_goal_radius")))
            ids, _ = self.spawn(spec)
            wid = int(ids[0])
            v0 = float(self.sim.state.v0[self.sim.state.rows_of([wid])[0]])
            pts, s = self.spawner.trace(spec)
            response.plan = publishing.plan(self.frame_id, wid, pts, s, v0, self._time_ns())
        except Exception as e:
            self._refuse("spawn_walker", "", e)
            response.plan = publishing.no_plan(self.frame_id, self._time_ns())
        return response

    def _on_remove(self, request, response):
        def serve(prm) -> str:
            self._require_social_force("remove")
            ids = sv.ids_from_parameter(prm)
            gone = set(int(i) for i in self.sim.remove_walkers(ids))
            unknown = [i for i in ids if i not in gone]
            self.out.stale = True
            if unknown:
                raise RequestError(f"unknown id(s) {', '.join(map(str, unknown[:20]))} "
                                   f"(not live); removed {sv.format_ids(sorted(gone))}")
            return "removed " + sv.format_ids(ids)
        return self._each_item("remove", request, response, serve)

    def _on_reset(self, request, response):
        n = self.reset()
        response.success = True
        response.message = f"removed {n} walkers; trails cleared; sim time {self.time:.3f} s"
        self.get_logger().info(response.message)
        return response

    def _on_clear_trails(self, request, response):
        response.success = True
        if isinstance(self.engine, LatticeEngine):
            self.engine.model.V[:] = 0.0
            response.message = "lattice markings cleared"
        elif self.trail is not None:
            self.trail.clear()
            response.message = "trail potential cleared"
        else:
            response.message = "no trail field (trail.enabled is false): nothing to clear"
        self._publish_trail()   # the latched grid is the cleared one at once
        return response

    def _on_pause(self, request, response):
        was = self.paused
        self.set_paused(bool(request.data))
        response.success = True
        state = "paused" if self.paused else "running"
        response.message = f"{'already ' if was == self.paused else ''}{state} at sim time " \
                           f"{self.time:.3f} s"
        return response

    def _on_set_map(self, request, response):
        def header(width, height, resolution, origin):  # before the data is read
            self._check_memory("map", wd.with_grid(self.world, wd.MapShape(
                width, height, resolution, origin)))
        try:
            occ = sv.map_from_grid(request.map, self.frame_id, check=header)
            self._set_world(wd.with_grid(self.world, occ))
            response.success = True
            self.get_logger().info(
                "set_map: " + (f"{occ.width} x {occ.height} cells at {occ.resolution:g} m, "
                               f"world {list(self.world.bounds)}" if occ else "grid cleared"))
        except ValueError as e:   # RequestError, or the core refusing the geometry
            self._refuse("set_map", "", RequestError(str(e)))
            response.success = False
        except Exception as e:
            self._refuse("set_map", "", e)
            response.success = False
        return response

    def _on_get_map(self, request, response):
        publishing.map_reply(response.map, self._map, self.frame_id, self._time_ns())
        return response


def main(args=None) -> int:
    """``sim_node``: the simulation node alone (``--ros-args -p ... -r ...`` work).
    ``args`` None: this process's command line, and the process ends here. A stop
    signal ends it with 0 within 2 s, even in the middle of a long step (the
    session's Deadline, ros/context.py)."""
    # bad start-up parameters (RequestError is a ValueError; a value outside its
    # descriptor's range is rclpy's ParameterException): one line, exit code 2
    return context.main("sim_node", SimNode, args, refused=(ValueError, ParameterException),
                        hard_exit=True, process=args is None)


if __name__ == "__main__":
    sys.exit(main())
