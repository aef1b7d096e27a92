"""The robots' side of the simulation node: built-in robots, every robot's sensors,
contacts and social-navigation metrics (issue 13).

Built-in robots (parameter ``robots``, the scenario's ``robots:``; core/fleet.py has
the vocabulary) are core.robot.Robot bases the node steps before each physics step:

* ``<robot>/cmd_vel``: geometry_msgs/Twist or TwistStamped (``cmd_vel``: ``auto``
  follows the type its publishers offer, checked every wall second; best-effort, so
  reliable and best-effort publishers both match); a non-finite command is ignored
  (logged, throttled); no command for ``cmd_timeout`` s of sim time stops the robot;
* ``<robot>/odom``: nav_msgs/Odometry after every physics step, header.frame_id
  ``odom_frame``, child_frame_id ``base_frame``, stamped with sim time. The odom frame
  coincides with the sim frame (perfect odometry): the pose is the robot's pose in the
  sim frame;
* ``/tf`` (odom -> base, every step) and ``/tf_static`` (sim frame -> odom identity,
  base -> sensor frame) as tf2_msgs/TFMessage when tf2_msgs is importable (a full ROS
  install has it; the PyPI wheels used here do not: then one log line and no TF).

A built-in robot is pushed by nothing and stops at walls (core/robot.py); the crowd
sees it like an external robot (the robot term of the force model, its own radius)
and never steps into its footprint (core/contacts.py, wired in core/sim.py).

Sensors, for built-in robots and for external ones (``robot_sensors``; an external
robot is named by its topic's namespace), each at its own rate of sim time:

* ``<robot>/scan``: sensor_msgs/LaserScan (core.sensors.LaserScanner: walls, map
  obstacles, walker bodies; Gaussian range noise seeded from the node's ``seed``);
* ``<robot>/people``: sensor_msgs/PointCloud2 in the sensor frame of the walkers the
  robot sees (core.sensors.PeopleDetector: range, field of view, occlusion by borders
  and nearer walkers), fields x y z vx vy id as ``pedestrians_cloud``.

Metrics (core/socnav.py's SocNavMeter) per robot: one sample per published frame of
the crowd (its stamp, the crowd as the cloud carries it, float32, and the robot as its
odometry carries it), so that ``ped-sim evaluate`` on a recording gets the same
numbers. Contacts (a walker's body overlapping the footprint) are counted once per
event, logged (throttled) and published on ``<robot>/contacts`` (std_msgs/UInt32, the
count so far, transient local); ``<robot>/social_metrics``
(diagnostic_msgs/DiagnosticArray) carries all metrics every 1/``social_metrics_rate``
s of sim time. A ``reset`` puts built-in robots back at their start and restarts the
metrics.
"""
from __future__ import annotations

import json
import math

import numpy as np
import yaml
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import LaserScan, PointCloud2
from std_msgs.msg import UInt32
from diagnostic_msgs.msg import DiagnosticArray

from ..core import fleet as cf
from ..core.robot import Robot
from ..core.sensors import LaserScanner, PeopleDetector, sensor_pose
from ..core.socnav import RobotForce, SocNavMeter, SocNavSample
from . import cdr
from . import robot_msgs as rm

QOS = QoSProfile(depth=10)
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
#: cmd_vel: best effort matches reliable and best-effort publishers alike
CMD_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
TYPE_NAMES = {Odometry: "nav_msgs/msg/Odometry", LaserScan: "sensor_msgs/msg/LaserScan",
              PointCloud2: "sensor_msgs/msg/PointCloud2", UInt32: "std_msgs/msg/UInt32",
              DiagnosticArray: "diagnostic_msgs/msg/DiagnosticArray"}
CMD_TYPES = {"twist": Twist, "twist_stamped": TwistStamped}
_OFFERED = {"geometry_msgs/msg/Twist": "twist", "geometry_msgs/msg/TwistStamped": "twist_stamped"}


def parse_items(strings, what: str) -> list:
    """A string-array parameter of JSON (or flow-style YAML) mappings, as Python data."""
    out = []
    for i, text in enumerate(strings or []):
        try:
            out.append(json.loads(text))
            continue
        except ValueError:
            pass
        try:
            out.append(yaml.safe_load(text))
        except yaml.YAMLError as e:
            raise ValueError(f"{what}[{i}]: expected a JSON or YAML mapping, got unparsable "
                             f"text {text[:80]!r} ({str(e).splitlines()[0]})") from None
    return out


def quat_yaw(yaw: float) -> float:
    """``yaw`` as it reads back from the quaternion an Odometry carries (z = sin(yaw/2),
    w = cos(yaw/2)): the live metrics use this number, as ``evaluate`` does."""
    z, w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return math.atan2(2.0 * (w * z), 1.0 - 2.0 * (z * z))


class Sensors:
    """One robot's scan and people cloud: publishers, seeded sensors, schedules."""

    def __init__(self, fleet: "Fleet", name: str, setup: cf.SensorSetup, seed: int):
        self.setup = setup
        self.scanner = self.detector = None
        self.pub_scan = self.pub_people = None
        if setup.laser is not None:
            self.scanner = LaserScanner(setup.laser, cf.sensor_rng(seed, name, 0))
            self.scan_every = cf.Every(setup.laser.rate)
            self.pub_scan = fleet.publisher(LaserScan, f"{name}/scan", QOS)
        if setup.people is not None:
            self.detector = PeopleDetector(setup.people, cf.sensor_rng(seed, name, 1))
            self.people_every = cf.Every(setup.people.rate)
            self.pub_people = fleet.publisher(PointCloud2, f"{name}/people", QOS)

    def publishers(self) -> list:
        return [p for p in (self.pub_scan, self.pub_people) if p is not None]

    def sense(self, fleet: "Fleet", sim, robot_pose, ns: int, dt: float) -> None:
        """Scan and people cloud from ``robot_pose`` when they fall due at ``ns``."""
        t = ns / 1e9
        pose = None
        st = sim.state
        if self.scanner is not None and self.scan_every.due(t, dt):
            pose = sensor_pose(robot_pose, self.setup.mount)
            ranges, _ = self.scanner.scan(pose, sim.segments, st.raw("pos"), st.raw("vel"),
                                          n=st.n)
            if fleet.wanted(self.pub_scan):
                msg = rm.laser_scan(ns, self.setup.frame, self.setup.laser, ranges)
                fleet.emit(self.pub_scan, LaserScan, cdr.serialize(msg), ns)
        if self.detector is not None and self.people_every.due(t, dt):
            pose = pose or sensor_pose(robot_pose, self.setup.mount)
            seen = self.detector.detect(pose, sim.segments, st.raw("pos"), st.raw("vel"),
                                        n=st.n)
            if fleet.wanted(self.pub_people):
                fleet.emit(self.pub_people, PointCloud2,
                           rm.people(ns, self.setup.frame, seen, st.id[seen.rows]), ns)


class Score:
    """A robot's SocNavMeter, its contacts topic and its metrics topic."""

    def __init__(self, fleet: "Fleet", name: str, radius: float, goal, goal_radius: float):
        self.name = name
        self.radius, self.goal, self.goal_radius = float(radius), goal, float(goal_radius)
        self.pub_contacts = fleet.publisher(UInt32, f"{name}/contacts", LATCHED)
        self.pub_metrics = fleet.publisher(DiagnosticArray, f"{name}/social_metrics", QOS)
        self.meter = None
        self.t_start = None
        self.last_ns = -1

    def restart(self, fleet: "Fleet", sim, ns: int) -> None:
        self.meter = SocNavMeter(self.radius, float(sim.body_radius), self.goal,
                                 self.goal_radius, RobotForce.from_params(sim.params,
                                                                          sim.robot_V0))
        self.t_start = None
        self.last_ns = -1
        fleet.emit(self.pub_contacts, UInt32, cdr.serialize(UInt32(data=0)), ns)

    def publishers(self) -> list:
        return [self.pub_contacts, self.pub_metrics]

    def sample(self, fleet: "Fleet", ns: int, pose, body_twist, xy, vel, ids) -> None:
        """One frame: the robot at ``pose`` with ``body_twist``, the crowd as sent."""
        if ns <= self.last_ns:
            return                      # a frame republished at the same stamp (paused)
        self.last_ns = ns
        t = ns / 1e9
        x, y, yaw = pose
        s = SocNavSample.from_body_twist(t, x, y, quat_yaw(yaw), body_twist[0], body_twist[1],
                                         xy, vel, ids)
        began = self.meter.add(s)
        if self.t_start is None:
            self.t_start = t
        if began:
            m = self.meter
            ev = began[0]
            fleet.node.get_logger().warning(
                f"robot {self.name}: contact with walker {ev.walker_id} at sim time {t:.2f} s "
                f"(centres {ev.distance_m:.2f} m apart, footprint {self.radius:g} m + body "
                f"{m.body:g} m); {m.contacts} contact(s) so far", throttle_duration_sec=1.0)
            fleet.emit(self.pub_contacts, UInt32,
                       cdr.serialize(UInt32(data=min(m.contacts, 2**32 - 1))), ns)

    def config(self) -> dict:
        m = self.meter
        f = m.force
        g = self.goal
        return {"t_start_s": self.t_start, "t_end_s": self.last_ns / 1e9 if self.last_ns >= 0
                else None, "robot_radius_m": self.radius, "body_radius_m": m.body,
                "goal_x": None if g is None else g[0], "goal_y": None if g is None else g[1],
                "goal_radius_m": self.goal_radius, "force_V0": f.V0, "force_sigma": f.sigma,
                "force_step_time": f.step_time, "force_cutoff": f.cutoff,
                "force_cos_phi": f.cos_phi, "force_c": f.c}

    def publish(self, fleet: "Fleet", ns: int) -> None:
        if self.meter is None or not fleet.wanted(self.pub_metrics):
            return
        msg = rm.social_metrics(ns, fleet.frame_id, self.name, self.meter.summary(),
                                self.config())
        fleet.emit(self.pub_metrics, DiagnosticArray, cdr.serialize(msg), ns)


class BuiltIn:
    """A built-in robot: the core Robot, its cmd_vel subscription, odometry, TF."""

    def __init__(self, fleet: "Fleet", setup: cf.RobotSetup, sim, seed: int):
        self.setup = setup
        self.robot = Robot(setup.spec)
        x, y, yaw = setup.start
        try:
            self.robot.place(x, y, yaw, sim.segments)
        except ValueError as e:
            raise ValueError(f"robots: {setup.name}.start: {e}") from None
        self.robot.time = sim.time
        name = setup.name
        self.pub_odom = fleet.publisher(Odometry, f"{name}/odom", QOS)
        self.sensors = Sensors(fleet, name, setup.sensors, seed)
        self.score = Score(fleet, name, setup.spec.radius, setup.goal, setup.goal_radius)
        self.cmd_type = "twist" if setup.cmd_vel == "auto" else setup.cmd_vel
        self.sub = None
        self.odom_ns = None               # stamp of the last odometry (published or not)
        self._subscribe(fleet)

    def _subscribe(self, fleet: "Fleet") -> None:
        node = fleet.node
        if self.sub is not None:
            node.destroy_subscription(self.sub)
        typ = CMD_TYPES[self.cmd_type]
        self.sub = node.create_subscription(typ, f"{self.setup.name}/cmd_vel",
                                            lambda m: self.on_cmd(fleet, m), CMD_QOS)

    def follow_publishers(self, fleet: "Fleet") -> None:
        """cmd_vel auto: subscribe with the type the topic's publishers offer."""
        if self.setup.cmd_vel != "auto":
            return
        offered = {_OFFERED.get(i.topic_type) for i in
                   fleet.node.get_publishers_info_by_topic(self.sub.topic_name)}
        offered.discard(None)
        if offered and self.cmd_type not in offered:
            self.cmd_type = sorted(offered)[0]
            self._subscribe(fleet)
            fleet.node.get_logger().info(f"robot {self.setup.name}: cmd_vel is "
                                         f"{CMD_TYPES[self.cmd_type].__name__} now")

    def on_cmd(self, fleet: "Fleet", msg) -> None:
        tw = msg.twist if isinstance(msg, TwistStamped) else msg
        try:
            self.robot.command(tw.linear.x, tw.linear.y, tw.angular.z)
        except ValueError as e:
            fleet.node.get_logger().warning(f"{e}; command ignored", throttle_duration_sec=5.0)

    def publishers(self) -> list:
        return [self.pub_odom] + self.sensors.publishers() + self.score.publishers()

    @property
    def body_twist(self) -> tuple[float, float, float]:
        r = self.robot
        return r.vx, r.vy, r.wz

    def reset(self, sim) -> None:
        x, y, yaw = self.setup.start
        try:
            self.robot.place(x, y, yaw, sim.segments)
        except ValueError as e:        # the walls changed under the start: stay put
            self.robot.vx = self.robot.vy = self.robot.wz = 0.0
            self.robot.place(self.robot.x, self.robot.y, self.robot.yaw)
            raise ValueError(f"robot {self.setup.name}: back to the start refused ({e})") \
                from None
        finally:
            self.robot.command(0.0, 0.0, 0.0)


class Fleet:
    """Every robot of ``node`` (see the module docstring). ``out``: the node's
    ros/publishing.Publishing (its tap and its message counts)."""

    def __init__(self, node, out, frame_id: str, seed: int):
        self.node = node
        self.out = out
        self.frame_id = frame_id
        self.seed = int(seed)
        self.builtin: list[BuiltIn] = []
        self.external_setup: dict[str, cf.SensorSetup] = {}
        self.external_sensors: dict[str, Sensors] = {}
        self.external_scores: dict[str, Score] = {}
        self.external: dict[str, object] = {}       # name -> ros.robots.RobotState
        self.external_radius = 0.3
        self.metrics_every = cf.Every(1.0)
        self._pubs = []
        self._qos = {}
        self._tf_pub = self._tf_static_pub = None
        self._tf_checked = False
        self._timer = node.create_timer(1.0, self._follow_publishers)

    # ---------------------------------------------------------------- publishing
    def publisher(self, msg_type, topic: str, qos):
        pub = self.node.create_publisher(msg_type, topic, qos)
        self._qos[pub.topic_name] = qos
        self._pubs.append(pub)
        return pub

    def wanted(self, pub) -> bool:
        return self.out.wanted(pub)

    def emit(self, pub, msg_type, data: bytes, ns: int, type_name: str | None = None) -> None:
        pub.publish(data)
        self.out.published[pub.topic_name] += 1
        if self.out.tap is not None:
            self.out.tap(pub.topic_name, type_name or TYPE_NAMES[msg_type],
                         self._qos[pub.topic_name], data, ns)

    # ---------------------------------------------------------------- set-up
    @staticmethod
    def check(robots_param, sensors_param) -> tuple[list, dict]:
        """The parameters ``robots`` and ``robot_sensors`` parsed and checked
        (ValueError naming the item and field); (robot setups, {name: sensors})."""
        setups = cf.parse_robots(parse_items(robots_param, "robots"), "robots")
        ext = {}
        items = parse_items(sensors_param, "robot_sensors")
        if len(items) > cf.MAX_ROBOTS:
            raise ValueError(f"robot_sensors: expected at most {cf.MAX_ROBOTS} items, got "
                             f"{len(items)}")
        for i, item in enumerate(items):
            name, s = cf.parse_external_sensors(item, f"robot_sensors[{i}]")
            if name in ext:
                raise ValueError(f"robot_sensors[{i}].robot: expected a robot named once, "
                                 f"got {name!r} again")
            if any(r.name == name for r in setups):
                raise ValueError(f"robot_sensors[{i}].robot: expected an external robot, got "
                                 f"{name!r}, a built-in one (give its sensors in robots)")
            ext[name] = s
        return setups, ext

    def configure(self, setups: list, external: dict, sim) -> None:
        """Replace every robot (built-in ones start at their start pose); a start on a
        wall raises ValueError and leaves the old fleet as it was."""
        ns = int(round(sim.time * 1e9))
        old_pubs, old_builtin = self._pubs, self.builtin
        self._pubs = []
        try:
            fresh = [BuiltIn(self, s, sim, self.seed) for s in setups]
        except ValueError:
            for pub in self._pubs:
                self.node.destroy_publisher(pub)
            self._pubs = old_pubs
            raise
        for pub in old_pubs:
            self.node.destroy_publisher(pub)
        for b in old_builtin:
            self.node.destroy_subscription(b.sub)
        self.builtin = fresh
        self.external_setup = external
        self.external_sensors = {}
        self.external_scores = {}
        for b in self.builtin:
            b.score.restart(self, sim, ns)
        self._publish_static(ns)

    def set_seed(self, seed: int) -> None:
        self.seed = int(seed)

    def set_external(self, live: dict, radius: float) -> None:
        """The external robots heard lately ({topic: ros.robots.RobotState})."""
        self.external = {cf.external_name(t): r for t, r in live.items()}
        self.external_radius = float(radius)

    def reset(self, sim) -> None:
        """Built-in robots back at their start; every meter starts again; the sensors'
        noise reseeded."""
        ns = int(round(sim.time * 1e9))
        problems = []
        for b in self.builtin:
            try:
                b.reset(sim)
            except ValueError as e:
                problems.append(str(e))
            b.robot.time = sim.time
            b.odom_ns = None
            for s, kind in ((b.sensors.scanner, 0), (b.sensors.detector, 1)):
                if s is not None:
                    s.rng = cf.sensor_rng(self.seed, b.setup.name, kind)
            b.score.restart(self, sim, ns)
        for sc in self.external_scores.values():
            sc.restart(self, sim, ns)
        for p in problems:
            self.node.get_logger().warning(p)

    # ---------------------------------------------------------------- stepping
    def before_step(self, sim, dt: float) -> None:
        """Step the built-in robots (commands, limits, walls), then :meth:`hand_to`."""
        for b in self.builtin:
            b.robot.step(dt, sim.segments)
        self.hand_to(sim)

    def hand_to(self, sim) -> None:
        """Give the crowd every robot: built-in ones with their radius, external ones
        (heard lately) with ``robot_radius``."""
        pos, vel, rad = [], [], []
        for b in self.builtin:
            pos.append((b.robot.x, b.robot.y))
            vel.append(b.robot.velocity_world)
            rad.append(b.setup.spec.radius)
        for r in self.external.values():
            pos.append(tuple(r.pos))
            vel.append(tuple(r.vel))
            rad.append(self.external_radius)
        if pos or len(sim.robots_pos):
            sim.set_robots(np.array(pos, float).reshape(-1, 2),
                           np.array(vel, float).reshape(-1, 2), np.array(rad, float))

    def after_step(self, sim, ns: int, dt: float) -> None:
        """Odometry and TF of the built-in robots; every sensor that falls due."""
        dyn = []
        for b in self.builtin:
            r = b.robot
            b.odom_ns = ns
            if self.wanted(b.pub_odom):
                msg = rm.odometry(ns, b.setup.odom_frame, b.setup.base_frame, r.pose,
                                  b.body_twist)
                self.emit(b.pub_odom, Odometry, cdr.serialize(msg), ns)
            if self._tf():
                dyn += rm.transforms(ns, self.frame_id, b.setup, r.pose)[0]
            b.sensors.sense(self, sim, r.pose, ns, dt)
        if dyn:
            self._emit_tf(self._tf_pub, rm.tf_message(dyn), ns)
        for name, r in self.external.items():
            setup = self.external_setup.get(name)
            if setup is None:
                continue
            s = self.external_sensors.get(name)
            if s is None:
                s = self.external_sensors[name] = Sensors(self, name, setup, self.seed)
            s.sense(self, sim, (r.pos[0], r.pos[1], r.yaw), ns, dt)

    def frame(self, sim, ns: int, ids, xy, vel, dt: float) -> None:
        """A published crowd frame: every robot's metrics sample (the crowd as the cloud
        carries it, float32), contacts; the metrics topics when due."""
        if not self.builtin and not self.external and not self.external_scores:
            return
        xy32 = np.asarray(xy, np.float32).astype(np.float64)
        vel32 = np.asarray(vel, np.float32).astype(np.float64)
        for b in self.builtin:
            if b.odom_ns is None:
                continue                  # no odometry yet: evaluate could not pair it
            b.score.sample(self, ns, b.robot.pose, b.body_twist, xy32, vel32, ids)
        for name, r in self.external.items():
            sc = self.external_scores.get(name)
            if sc is None:
                sc = self.external_scores[name] = Score(self, name, self.external_radius,
                                                        None, 0.5)
                sc.restart(self, sim, ns)
            c, s = math.cos(r.yaw), math.sin(r.yaw)
            bt = (c * r.vel[0] + s * r.vel[1], -s * r.vel[0] + c * r.vel[1])
            sc.sample(self, ns, (r.pos[0], r.pos[1], r.yaw), bt, xy32, vel32, ids)
        if self.metrics_every.due(ns / 1e9, dt):
            for sc in self.scores():
                sc.publish(self, ns)

    def scores(self) -> list[Score]:
        return [b.score for b in self.builtin] + list(self.external_scores.values())

    # ---------------------------------------------------------------- tf
    def _tf(self) -> bool:
        """Is /tf published? (tf2_msgs importable; checked once, logged once.)"""
        if not self._tf_checked:
            self._tf_checked = True
            if rm.tf_message([]) is None:
                if self.builtin:
                    self.node.get_logger().info(
                        "tf2_msgs is not importable here (the PyPI wheels lack it; a full "
                        "ROS install has it): built-in robots publish no /tf")
            else:
                from tf2_msgs.msg import TFMessage
                self._tf_pub = self.node.create_publisher(TFMessage, "/tf", QOS)
                self._tf_static_pub = self.node.create_publisher(TFMessage, "/tf_static",
                                                                 LATCHED)
                self._qos[self._tf_pub.topic_name] = QOS
                self._qos[self._tf_static_pub.topic_name] = LATCHED
        return self._tf_pub is not None

    def _emit_tf(self, pub, msg, ns: int) -> None:
        if pub is not None and msg is not None and self.wanted(pub):
            self.emit(pub, None, cdr.serialize(msg), ns, rm.TF_TYPE)

    def _publish_static(self, ns: int) -> None:
        if not self.builtin or not self._tf():
            return
        static = []
        for b in self.builtin:
            static += rm.transforms(ns, self.frame_id, b.setup, b.robot.pose)[1]
        self._emit_tf(self._tf_static_pub, rm.tf_message(static), ns)

    def _follow_publishers(self) -> None:
        for b in self.builtin:
            b.follow_publishers(self)

    def names(self) -> list[str]:
        return [b.setup.name for b in self.builtin]
