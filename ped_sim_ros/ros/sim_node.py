"""The simulation node ``ped_sim``: the crowd of the core, published over ROS 2.

Table of contents (docs/ros_interface.md has the full tables); ``SimNode.__init__``
creates all of it, each callback is a few lines calling into:

* parameters (:data:`PARAMETERS`, ros/parameters.py): the model (``social_force.*`` =
  core.params.SocialForceParams, ``trail.*`` = TrailParams, ``lattice.*`` =
  core.lattice.LatticeParams), the world (``world.*``, ``map_file``; ros/world.py),
  robots (``robot_*``) and the node's own (rates, frame, limits). A change is checked
  whole and then applied (``_apply_changes``), or refused with its reason.
* the model that steps (ros/engines.py): the social force Simulation (with its trail
  field) or the lattice of the active walker model.
* publishes (ros/publishing.py), every 1/``publish_rate`` s of *sim* time, stamped with
  sim time and ``frame_id``: ``pedestrians`` (geometry_msgs/PoseArray),
  ``pedestrians_cloud`` (sensor_msgs/PointCloud2), ``pedestrian_markers``
  (visualization_msgs/MarkerArray); every physics step ``clock`` (rosgraph_msgs/Clock);
  on every change of the world ``map`` (nav_msgs/OccupancyGrid, transient local); with
  trails every 1/``trail_rate`` s ``trail_potential`` (OccupancyGrid 0..100) and
  ``trail_potential_raw`` (sensor_msgs/Image 32FC1).
* services: ``spawn``, ``remove`` (rcl_interfaces/SetParameters), ``spawn_walker``
  (nav_msgs/GetPlan), ``reset``, ``clear_trails`` (std_srvs/Trigger), ``pause``
  (std_srvs/SetBool), ``set_map`` (nav_msgs/SetMap), ``get_map`` (nav_msgs/GetMap).
  ros/services.py parses the requests (and writes down what their fields mean);
  core/spawning.py places the walkers.
* subscribes to the robots listed in ``robot_odometry_topics`` (nav_msgs/Odometry)
  and ``robot_pose_topics`` (geometry_msgs/PoseStamped), ros/robots.py.
* one timer steps the physics so that sim time follows ``real_time_factor`` x wall
  time (ros/pacing.py).

Everything runs in the executor's thread: service callbacks run between physics
steps, so no locks are needed. Every request is validated; a NaN never reaches a
message.
"""
from __future__ import annotations

import sys
import time
import traceback

from geometry_msgs.msg import PoseArray
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetMap, GetPlan, SetMap
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, PointCloud2
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from ..core.maps import OccupancyMap
from ..core.lattice import LatticeParams
from ..core.params import SocialForceParams, TrailParams
from ..core.spawning import DEFAULT_GOAL_RADIUS, SpawnError, Spawner
from . import context, engines, pacing, publishing
from . import services as sv
from . import world as wd
from .engines import MODELS, LatticeEngine, SocialForceEngine
from .parameters import STRING_ARRAY, Declared, Parameters, touches
from .publishing import LATCHED, QOS, Publishing
from .robots import Robots
from .services import RequestError
from .world import World

#: The node's own parameters (ranges: lo, hi), declared in this order.
PARAMETERS = (
    Declared("frame_id", "map", "frame of every header and of every request pose",
             read_only=True),
    Declared("publish_rate", 20.0, "pedestrians, pedestrians_cloud, pedestrian_markers "
             "per second of sim time [Hz]", 0.1, 1000.0),
    Declared("real_time_factor", 1.0, "sim seconds per wall second; 0 = as fast as "
             "possible", 0.0, 1000.0),
    Declared("start_paused", False, "start paused (the scenario node unpauses once the "
             "crowd is in)", read_only=True),
    Declared("seed", 0, "seed of the simulation's random numbers; a reset reseeds with it",
             0, 2**62),
    Declared("max_walkers", 200000, "spawn requests beyond this many live walkers are "
             "refused", 1, 10**8),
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
    subscribers so that the recording is complete."""

    def __init__(self, node_name: str = "ped_sim", *, tap=None, **node_kwargs):
        super().__init__(node_name, **node_kwargs)
        p = self.params = Parameters(self, PARAMETERS, MODEL_PARAMETERS)
        self.frame_id = p("frame_id")
        self.stats = {"steps": 0, "frames": 0, "step_s": 0.0, "publish_s": 0.0,
                      "spawned": 0, "refused": 0, "lost_nonfinite": 0}

        self.sf_params = p.collect(SocialForceParams, "social_force")
        self.trail_params = p.collect(TrailParams, "trail")
        self.world = wd.from_parameters(p)
        if p("map_file"):
            self.world.occupancy, self.world.bounds = wd.load_map_file(p("map_file"))
            p.set_quietly(wd.as_parameters(self.world))
        self._new_simulation(t0=0.0)
        self.engine = self._new_engine(p("model"), t0=0.0)

        out = self.out = Publishing(self, self.frame_id, tap, self.stats)
        self.published = out.published
        self.pub_poses = out.publisher(PoseArray, "pedestrians", QOS)
        self.pub_cloud = out.publisher(PointCloud2, "pedestrians_cloud", QOS)
        self.pub_markers = out.publisher(MarkerArray, "pedestrian_markers", QOS)
        self.pub_clock = out.publisher(Clock, "clock", QOS)
        self.pub_map = out.publisher(OccupancyGrid, "map", LATCHED)
        self.pub_trail = out.publisher(OccupancyGrid, "trail_potential", QOS)
        self.pub_trail_raw = out.publisher(Image, "trail_potential_raw", QOS)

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

        p.on_change(self._apply_changes)

        self.paused = bool(p("start_paused"))
        self.pacing = pacing.Pacing(lambda: self.engine.time, self.engine.time)
        self._timer = self.create_timer(self._timer_period(), self._on_tick)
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

    def step_once(self) -> None:
        """One physics step, /clock, and the frame / trail messages that fall due. An
        error in the physics pauses the simulation (logged); the node stays up."""
        t0 = time.perf_counter()
        try:
            self.engine.step()
        except Exception as e:  # keep serving: the user can fix the world and resume
            self.get_logger().error(f"physics step failed at sim time {self.time:.3f} s, "
                                    f"simulation paused: {type(e).__name__}: {e}\n"
                                    + traceback.format_exc())
            self.set_paused(True)
            return
        self.stats["steps"] += 1
        self.stats["step_s"] += time.perf_counter() - t0
        self._publish_clock()
        t, dt = self.engine.time, self.engine.dt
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
        self.robots.hand_to(self.sim, p("robot_timeout"), p("robot_radius"), p("robot_V0"))

    # ---------------------------------------------------------------- publishing
    def _publish_clock(self) -> None:
        self.out.clock(self.pub_clock, self._time_ns())

    def publish_frame(self) -> None:
        """pedestrians, pedestrians_cloud, pedestrian_markers of the current state."""
        markers = self.pub_markers if self.params("publish_markers") else None
        self.out.frame(self.engine, self._time_ns(), self.pub_poses, self.pub_cloud, markers,
                       self.params("marker_scale"))

    def _publish_trail(self) -> None:
        if self.out.wanted(self.pub_trail) or self.out.wanted(self.pub_trail_raw):
            grids = publishing.trail_grids(self.engine, self.trail,
                                           float(self.trail_params.resolution),
                                           self.params("trail_reference"))
            self.out.trail(grids, self._time_ns(), self.pub_trail, self.pub_trail_raw)

    def map_grid(self) -> OccupancyMap:
        """The walls as an occupancy grid: the map topic and the GetMap reply."""
        if isinstance(self.engine, LatticeEngine):
            ew, eh = self.engine.model.extent
            return OccupancyMap.from_geometry((0.0, 0.0, ew, eh), self.params("map_resolution"))
        return wd.map_grid(self.world, self.params("map_resolution"))

    def _publish_map(self) -> None:
        self._map = self.map_grid()
        self.out.map(self.pub_map, self._map, self._time_ns())

    # ---------------------------------------------------------------- the model
    def _new_simulation(self, t0: float) -> None:
        """An empty Simulation of the world (its spawner, its trail field) at ``t0``."""
        self.sim = engines.build_simulation(self.world, self.sf_params,
                                            int(self.params("seed")),
                                            self.params("robot_V0"), t0)
        self.spawner = Spawner(self.sim)
        self.trail = engines.attach_trail(self.sim, None, self.trail_params)

    def _new_engine(self, model: str, t0: float, changes: dict | None = None):
        if model == "active_walker":
            return engines.build_lattice(
                self.params.collect(LatticeParams, "lattice", changes), t0)
        return SocialForceEngine(self.sim, self.params("parallel_min_walkers"))

    def _switch_engine(self, model: str, changes: dict) -> None:
        """Run ``model`` from now on (or the lattice anew); the social force crowd waits
        while the lattice runs."""
        self.out.deleted(self.engine.snapshot()[0])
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
        self.out.deleted(self.engine.snapshot()[0])
        t = self.engine.time
        next_id = self.sim.state.next_id
        self.sim.drain_removed()
        self._new_simulation(t0=t)
        self.sim.state.next_id = next_id   # ids are never reused within a node's life
        self.engine = self._new_engine(self.engine.kind, t)
        self.out.stale = True
        return n

    def _set_world(self, world: World, skip=frozenset()) -> None:
        """Replace the walls (and bounds); walkers now inside a wall are removed. The
        world.* parameters are updated to match, except those in ``skip`` (being set by
        the caller). If the core refuses the new world, the old one is restored."""
        old = self.world
        try:
            wd.apply(self.sim, world)
        except ValueError as e:
            wd.apply(self.sim, old)
            raise RequestError(f"world: {e}") from None
        self.world = world
        gone = wd.evict(self.sim)
        if len(gone):
            self.get_logger().info(f"new walls: removed {len(gone)} walkers now inside "
                                   "a wall or outside the world")
        if self.trail is not None:
            self.trail = engines.attach_trail(self.sim, self.trail, self.trail_params,
                                              regrid=True)
        synced = [q for q in wd.as_parameters(world) if q.name not in skip]
        if synced:
            self.params.set_quietly(synced)
        self.out.stale = True
        self._publish_map()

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

        if sf is not None:
            rebuild_borders = sf.wall_cutoff != self.sf_params.wall_cutoff
            self.sf_params = sf
            self.sim.params = sf
            if rebuild_borders and world is None:
                world = self.world
        if world is not None:
            self._set_world(world, skip=set(c))
        if tr is not None:
            self.trail_params = tr
            self.trail = engines.attach_trail(self.sim, self.trail, tr)
        if "parallel_min_walkers" in c and isinstance(self.engine, SocialForceEngine):
            self.engine.parallel_min = int(c["parallel_min_walkers"])
        if "robot_odometry_topics" in c or "robot_pose_topics" in c:
            self.robots.subscribe(p("robot_odometry_topics", c), p("robot_pose_topics", c))
        if model != self.engine.kind or (lat is not None and model == "active_walker"):
            self._switch_engine(model, c)
        if PACING_PARAMETERS & set(c):
            self.pacing.anchor()
            self.pacing.retime_pending = True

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
        limit = int(self.params("max_walkers"))

        def serve(prm) -> str:
            ids, note = self.spawn(sv.spawn_from_parameter(prm, self.frame_id, limit))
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
        try:
            occ = sv.map_from_grid(request.map, self.frame_id)
            w = self.world
            bounds = tuple(occ.bounds()) if occ is not None else w.bounds
            self._set_world(World(bounds, w.periodic_x, w.walls, w.obstacles, occ))
            response.success = True
            self.get_logger().info(
                "set_map: " + (f"{occ.width} x {occ.height} cells at {occ.resolution:g} m, "
                               f"world {list(bounds)}" if occ else "grid cleared"))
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
    """``sim_node``: the simulation node alone (``--ros-args -p ... -r ...`` work)."""
    # bad start-up parameters (RequestError is a ValueError): one line, exit code 2
    return context.main("sim_node", SimNode, args, refused=(ValueError,))


if __name__ == "__main__":
    sys.exit(main())
