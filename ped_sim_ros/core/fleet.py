"""What a robot is in a run: its base, start, goal, frames and sensors, read from one
vocabulary (the scenario's ``robots:`` section, the node's ``robots`` and
``robot_sensors`` parameters); and the small pieces a node needs to run them. No ROS.

A built-in robot (``parse_robot``)::

    name: r1                  # required: letters, digits, _ or /; the topics' prefix
    start: [2.0, 5.0, 0.0]    # required: x, y (m), yaw (rad) in the sim frame
    model: diff_drive         # ... and every other field of core.robot.RobotSpec:
    radius: 0.3               #   radius, max_speed, max_angular_speed, max_accel,
                              #   max_angular_accel, cmd_timeout
    goal: [18.0, 5.0]         # [none] for the metrics: time to goal, goal distance
    goal_radius: 0.5          # [0.5] m
    cmd_vel: auto             # [auto] geometry_msgs Twist or TwistStamped: auto (the
                              #   type the publishers offer) | twist | twist_stamped
    odom_frame: r1/odom       # [<name>/odom]      frame of <name>/odom's header
    base_frame: r1/base_link  # [<name>/base_link] its child_frame_id
    sensors: {...}            # [scan and people, defaults] see below

Sensors of a robot (``parse_sensors``; for an external robot the same mapping with
``robot: NAME`` in the ``robot_sensors`` parameter, ``parse_external_sensors``)::

    frame: r1/base_scan       # [<name>/base_scan] frame of <name>/scan and <name>/people
    mount: [0.1, 0.0, 0.0]    # [0, 0, 0] x, y (m), yaw (rad) of the sensor in the base frame
    scan: {range_max: 8.0}    # [{}] the fields of core.sensors.LaserSpec; false = no scan
    people: {range_max: 6.0}  # [{}] the fields of core.sensors.PeopleSpec; false = none

Every mistake is a ValueError of one line naming the field, e.g.
``robots[0].sensors.scan.range_max: expected > 0.0, got -1``.
"""
from __future__ import annotations

import math
import re
import zlib
from dataclasses import dataclass, field, fields

import numpy as np

from .robot import RobotSpec
from .sensors import LaserSpec, PeopleSpec

CMD_VEL_TYPES = ("auto", "twist", "twist_stamped")
ROBOT_KEYS = ("name", "start", "goal", "goal_radius", "cmd_vel", "odom_frame", "base_frame",
              "sensors") + tuple(f.name for f in fields(RobotSpec) if f.name != "name")
SENSOR_KEYS = ("frame", "mount", "scan", "people")
#: at most this many built-in robots and this many sensor sets per node [P]: each costs
#: a subscription, four to six publishers and a scan per sensor period
MAX_ROBOTS = 64
#: |x|, |y| of a start, goal or mount, m (the core's pose bound)
MAX_COORD = 1e7
_FRAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_/.\-]{0,127}")


@dataclass
class SensorSetup:
    """Where a robot's sensors sit and what they are; ``laser`` / ``people`` None = off."""

    frame: str
    mount: tuple = (0.0, 0.0, 0.0)
    laser: LaserSpec | None = field(default_factory=LaserSpec)
    people: PeopleSpec | None = field(default_factory=PeopleSpec)


@dataclass
class RobotSetup:
    """One built-in robot (module docstring)."""

    spec: RobotSpec
    start: tuple
    sensors: SensorSetup
    goal: tuple | None = None
    goal_radius: float = 0.5
    cmd_vel: str = "auto"
    odom_frame: str = ""
    base_frame: str = ""

    @property
    def name(self) -> str:
        return self.spec.name


def _fail(where: str, expected: str, got) -> None:
    raise ValueError(f"{where}: expected {expected}, got {got!r}")


def _numbers(value, k: int, where: str, what: str) -> tuple:
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__") \
            or len(value) != k:
        _fail(where, what, value)
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(v)) or abs(float(v)) > MAX_COORD:
            _fail(where, f"{what} (finite, |value| <= {MAX_COORD:g})", value)
        out.append(float(v))
    return tuple(out)


def _frame(value, where: str) -> str:
    if not isinstance(value, str) or not _FRAME.fullmatch(value):
        _fail(where, "a frame id of 1-128 characters (letters, digits, _ / . -)", value)
    return value


def _mapping(value, where: str, keys) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        _fail(where, "a mapping", value)
    unknown = [k for k in value if k not in keys]
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: expected one of the keys "
                         f"{', '.join(keys)}, got unknown key {unknown[0]!r}")
    return value


def _spec(cls, value, where: str, prefix: str):
    """A LaserSpec / PeopleSpec from a mapping (None = defaults, false = off); its
    complaint ``prefix.field: ...`` comes back as ``where.field: ...``."""
    if value is False:
        return None
    if value is None or value is True:
        value = {}
    d = _mapping(value, where, [f.name for f in fields(cls)])
    try:
        return cls(**d)
    except (ValueError, TypeError) as e:
        msg = str(e)
        if msg.startswith(prefix + "."):
            msg = msg[len(prefix) + 1:]
        raise ValueError(f"{where}.{msg}") from None


def parse_sensors(value, name: str, where: str) -> SensorSetup:
    """The ``sensors`` mapping of robot ``name`` (module docstring)."""
    d = _mapping(value, where, SENSOR_KEYS)
    frame = _frame(d.get("frame", f"{name}/base_scan"), f"{where}.frame")
    mount = _numbers(d.get("mount", (0.0, 0.0, 0.0)), 3, f"{where}.mount",
                     "[x, y, yaw] in the base frame")
    if math.hypot(mount[0], mount[1]) > 100.0:
        _fail(f"{where}.mount", "a sensor within 100 m of the base", list(d["mount"]))
    return SensorSetup(frame, mount, _spec(LaserSpec, d.get("scan"), f"{where}.scan", "laser"),
                       _spec(PeopleSpec, d.get("people"), f"{where}.people", "people"))


def parse_robot(value, where: str = "robot") -> RobotSetup:
    """One built-in robot from its mapping (module docstring)."""
    d = _mapping(value, where, ROBOT_KEYS)
    if "name" not in d:
        _fail(f"{where}.name", "a robot name (required)", None)
    if "start" not in d:
        _fail(f"{where}.start", "[x, y, yaw] (required)", None)
    kw = {f.name: d[f.name] for f in fields(RobotSpec) if f.name in d}
    try:
        spec = RobotSpec(**kw)
    except (ValueError, TypeError) as e:
        msg = re.sub(r"^robot(\.| [^:]*: )", "", str(e))
        raise ValueError(f"{where}.{msg}") from None
    name = spec.name
    start = _numbers(d["start"], 3, f"{where}.start", "[x, y, yaw]")
    goal = None
    if d.get("goal") is not None:
        goal = _numbers(d["goal"], 2, f"{where}.goal", "[x, y]")
    gr = d.get("goal_radius", 0.5)
    if isinstance(gr, bool) or not isinstance(gr, (int, float)) or not 0.0 < gr <= 1e3:
        _fail(f"{where}.goal_radius", "a number in (0, 1000] m", gr)
    cmd = d.get("cmd_vel", "auto")
    if cmd not in CMD_VEL_TYPES:
        _fail(f"{where}.cmd_vel", f"one of {', '.join(CMD_VEL_TYPES)}", cmd)
    odom = _frame(d.get("odom_frame", f"{name}/odom"), f"{where}.odom_frame")
    base = _frame(d.get("base_frame", f"{name}/base_link"), f"{where}.base_frame")
    if odom == base:
        _fail(f"{where}.base_frame", f"a frame other than odom_frame {odom!r}", base)
    sensors = parse_sensors(d.get("sensors"), name, f"{where}.sensors")
    if sensors.frame in (odom, base):
        _fail(f"{where}.sensors.frame", "a frame other than odom_frame and base_frame",
              sensors.frame)
    return RobotSetup(spec, start, sensors, goal, float(gr), cmd, odom, base)


def parse_external_sensors(value, where: str = "robot_sensors") -> tuple[str, SensorSetup]:
    """(robot name, sensors) of an external robot: the sensors mapping + ``robot``."""
    d = _mapping(value, where, ("robot",) + SENSOR_KEYS)
    name = d.get("robot")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_/]{1,128}", name or ""):
        _fail(f"{where}.robot", "the robot's name (its topic's namespace, e.g. 'tb3' for "
              "'tb3/odom')", name)
    rest = {k: v for k, v in d.items() if k != "robot"}
    return name, parse_sensors(rest, name, where)


def parse_robots(items, where: str = "robots") -> list[RobotSetup]:
    """A list of robot mappings; names unique, at most MAX_ROBOTS."""
    if items is None:
        return []
    if not isinstance(items, (list, tuple)):
        _fail(where, "a list of robots", items)
    if len(items) > MAX_ROBOTS:
        _fail(where, f"at most {MAX_ROBOTS} robots", f"{len(items)} robots")
    out, seen = [], {}
    for i, item in enumerate(items):
        r = parse_robot(item, f"{where}[{i}]")
        if r.name in seen:
            _fail(f"{where}[{i}].name", f"a unique name (also {where}[{seen[r.name]}])",
                  r.name)
        seen[r.name] = i
        out.append(r)
    return out


def as_dict(r: RobotSetup) -> dict:
    """The mapping that parses back to ``r`` (a scenario's robots as node parameters)."""
    d = {f.name: getattr(r.spec, f.name) for f in fields(RobotSpec)}
    d.update(start=list(r.start), goal_radius=r.goal_radius, cmd_vel=r.cmd_vel,
             odom_frame=r.odom_frame, base_frame=r.base_frame)
    if r.goal is not None:
        d["goal"] = list(r.goal)
    s = r.sensors
    d["sensors"] = {"frame": s.frame, "mount": list(s.mount),
                    "scan": False if s.laser is None else
                    {f.name: getattr(s.laser, f.name) for f in fields(LaserSpec)},
                    "people": False if s.people is None else
                    {f.name: getattr(s.people, f.name) for f in fields(PeopleSpec)}}
    return d


def external_name(topic: str) -> str:
    """An external robot's name: its topic's namespace (``tb3/odom`` -> ``tb3``,
    ``/a/b/pose`` -> ``a/b``), or the topic itself without slashes when it has none."""
    t = topic.strip("/")
    head, _, _ = t.rpartition("/")
    return head or t


def sensor_rng(seed: int, name: str, kind: int) -> np.random.Generator:
    """The generator of one sensor's noise: from the run's seed, the robot's name and the
    sensor kind (0 scan, 1 people), so that robots and sensors draw independently and a
    seed reproduces every scan."""
    return np.random.default_rng([int(seed), zlib.crc32(name.encode()), int(kind)])


class Every:
    """A rate in sim time: ``due(t, dt)`` is True once per 1/rate s (the first time at
    once); a step of dt counts as on time within 1e-3 dt (float sums drift)."""

    def __init__(self, rate: float):
        self.period = 1.0 / float(rate)
        self.next = -math.inf

    def due(self, t: float, dt: float) -> bool:
        if t < self.next - 1e-9 - 1e-3 * dt:
            return False
        self.next = self.next + self.period if math.isfinite(self.next) else t + self.period
        if self.next <= t:
            self.next = t + self.period
        return True
