"""Requests to the simulation node: parsing and validation, as pure functions.

The node's services use stock interfaces only (DESIGN.md, "ROS interface"), so the
meaning of their fields is a convention, written down here once and in
docs/ros_interface.md:

``spawn`` (rcl_interfaces/srv/SetParameters): one parameter per request item.
    * ``DOUBLE_ARRAY`` ``[x, y, goal_x, goal_y]``, optionally ``+ [goal_radius]`` and
      ``+ [goal_radius, v0]``: one walker from a point to a point.
    * ``STRING``: a JSON (or flow-style YAML) mapping, the scenario file's vocabulary::

          {"start": [x, y]}  or  {"source": {"rect": [x0, y0, x1, y1]}, "count": 5}
          "goal": [x, y] | {"circle": [x, y, r]} | ...   or  "goals": [...]  (a route)
          or "direction": [ex, ey]                        (walk on forever, periodic worlds)
          "goal_radius": 0.5, "on_arrival": "remove" | "loop" | "stop",
          "v0": 1.3  or  "speed": {"mean": 1.34, "std": 0.26, "min": 0.5, "max": 2.2},
          "flow": 0, "min_spacing": 0.4, "frame_id": "map"

    The reply has one ``SetParametersResult`` per parameter: ``successful`` and a
    ``reason`` that carries the new ids (``ids=17`` or ``ids=17,18,19``), or why the item
    was refused. :func:`ids_from_reason` reads the ids back.
``spawn_walker`` (nav_msgs/srv/GetPlan): start pose, goal pose, ``tolerance`` = goal
    radius (0: the node's default). See :func:`spawn_from_plan_request`.
``remove`` (rcl_interfaces/srv/SetParameters): each parameter an ``INTEGER`` id or an
    ``INTEGER_ARRAY`` of ids; one result per parameter.

Every number must be finite; every frame id must be empty or the node's frame. A bad
item raises :class:`RequestError` whose text says what was wrong and what was expected;
the node puts it in the reply and the log and carries on. Nothing here touches ROS
objects beyond the fields of messages (duck typing), so the module imports without
rclpy and is unit-tested on plain objects.
"""
from __future__ import annotations

import array
import json
import math
import re

import numpy as np
import yaml

from ..core.geometry import Area
from ..core.maps import OccupancyMap
from ..core.spawning import SpawnSpec
from ..core.spec import SpecError
from ..scenario import limits

#: rcl_interfaces/msg/ParameterType constants (ParameterType.msg, Jazzy).
P_NOT_SET, P_BOOL, P_INTEGER, P_DOUBLE, P_STRING = 0, 1, 2, 3, 4
P_BYTE_ARRAY, P_BOOL_ARRAY, P_INTEGER_ARRAY, P_DOUBLE_ARRAY, P_STRING_ARRAY = 5, 6, 7, 8, 9
TYPE_NAMES = {0: "not set", 1: "bool", 2: "integer", 3: "double", 4: "string",
              5: "byte array", 6: "bool array", 7: "integer array", 8: "double array",
              9: "string array"}

#: After the last goal: remove the walker, loop back to the first goal, or stop there
#: ("next" is the scenario files' name for stop).
ON_ARRIVAL = ("remove", "loop", "stop", "next")
SPAWN_KEYS = ("start", "x", "y", "source", "count", "goal", "goals", "direction",
              "goal_radius", "on_arrival", "v0", "speed", "flow", "min_spacing", "frame_id")
#: Largest grid SetMap accepts (cells), from its header (scenario/limits.py).
MAX_MAP_CELLS = limits.MAX_MAP_CELLS


class RequestError(ValueError):
    """A request item that cannot be served; the text is the reply's reason."""


# --------------------------------------------------------------------------- numbers
def _finite(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise RequestError(f"{what}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise RequestError(f"{what}: expected a finite number, got {v!r}")
    return v


def _point(value, what: str) -> np.ndarray:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
        raise RequestError(f"{what}: expected [x, y], got {value!r}")
    return np.array([_finite(value[0], f"{what}[0]"), _finite(value[1], f"{what}[1]")])


def _int(value, what: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and math.isfinite(value) and value == int(value):
            value = int(value)
        else:
            raise RequestError(f"{what}: expected an integer in [{lo}, {hi}], got {value!r}")
    if not lo <= int(value) <= hi:
        raise RequestError(f"{what}: expected an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


def check_frame(frame_id: str, expected: str, what: str) -> None:
    """Accept ``''`` (meaning the node's frame) or ``expected`` (a leading '/' ignored)."""
    f = (frame_id or "").lstrip("/")
    if f and f != expected.lstrip("/"):
        raise RequestError(f"{what}: unknown frame {frame_id!r}; expected {expected!r} (the "
                           "simulation's frame_id parameter) or empty; no TF lookup is done")


def area_of(value, what: str) -> Area:
    """``[x, y]`` (a point) or an area mapping ``{rect|circle|point|polygon: ...}``."""
    if isinstance(value, (list, tuple)) and len(value) == 2 and not isinstance(value[0],
                                                                               (list, tuple)):
        p = _point(value, what)
        return Area.point(float(p[0]), float(p[1]))
    try:
        return Area.from_spec(value)
    except (SpecError, ValueError, TypeError) as e:
        raise RequestError(f"{what}: {e}") from None


# --------------------------------------------------------------------------- spawn
def spawn_from_mapping(d: dict, label: str, frame: str, max_count: int) -> SpawnSpec:
    """Check a spawn mapping (see module docstring) for form and return its SpawnSpec
    (core/spawning.py checks it against the world)."""
    if not isinstance(d, dict):
        raise RequestError(f"expected a mapping with keys from {', '.join(SPAWN_KEYS)}, "
                           f"got {type(d).__name__} {d!r}")
    unknown = sorted(set(map(str, d)) - set(SPAWN_KEYS))
    if unknown:
        raise RequestError(f"unknown key(s) {', '.join(unknown)}; known: {', '.join(SPAWN_KEYS)}")
    check_frame(d.get("frame_id", ""), frame, "frame_id")
    s = SpawnSpec(label=label)
    has_xy = "x" in d or "y" in d
    starts = [k for k in ("start", "source") if k in d] + (["x/y"] if has_xy else [])
    if len(starts) != 1:
        raise RequestError("expected exactly one of start: [x, y], x and y, or source: <area>; "
                           f"got {', '.join(starts) or 'none'}")
    if has_xy:
        if "x" not in d or "y" not in d:
            raise RequestError("expected both x and y")
        s.start = np.array([_finite(d["x"], "x"), _finite(d["y"], "y")])
    elif "start" in d:
        s.start = _point(d["start"], "start")
    else:
        s.source = area_of(d["source"], "source")
    if "count" in d:
        s.count = _int(d["count"], "count", 1, max_count)
        if s.start is not None and s.count != 1:
            raise RequestError(f"count: expected 1 with a start point (walkers would stack); "
                               f"use source: <area> for {s.count} walkers")
    goals = [k for k in ("goal", "goals", "direction") if k in d]
    if len(goals) != 1:
        raise RequestError("expected exactly one of goal, goals or direction; got "
                           f"{', '.join(goals) or 'none'}")
    if "goal" in d:
        s.goals = [area_of(d["goal"], "goal")]
    elif "goals" in d:
        g = d["goals"]
        if not isinstance(g, (list, tuple)) or not g:
            raise RequestError(f"goals: expected a non-empty list of points or areas, got {g!r}")
        s.goals = [area_of(v, f"goals[{i}]") for i, v in enumerate(g)]
    else:
        e = _point(d["direction"], "direction")
        n = float(np.hypot(*e))
        if n == 0.0:
            raise RequestError("direction: expected a non-zero vector, got [0, 0]")
        s.direction = (float(e[0] / n), float(e[1] / n))
    if "goal_radius" in d:
        s.goal_radius = _finite(d["goal_radius"], "goal_radius")
        if s.goal_radius < 0:
            raise RequestError(f"goal_radius: expected >= 0 m, got {s.goal_radius!r}")
    if any(g.kind == "point" for g in s.goals) and s.goal_radius <= 0:
        raise RequestError("goal_radius: expected > 0 m for a point goal (a walker never "
                           "reaches a point exactly)")
    if "on_arrival" in d:
        if d["on_arrival"] not in ON_ARRIVAL:
            raise RequestError(f"on_arrival: expected one of {', '.join(ON_ARRIVAL)}, "
                               f"got {d['on_arrival']!r}")
        s.on_arrival = "stop" if d["on_arrival"] == "next" else d["on_arrival"]
    if "v0" in d and "speed" in d:
        raise RequestError("expected at most one of v0 and speed")
    if "v0" in d:
        s.v0 = _check_speed(d["v0"], "v0")
    if "speed" in d:
        sp = d["speed"]
        if isinstance(sp, (int, float)) and not isinstance(sp, bool):
            s.v0 = _check_speed(sp, "speed")
        elif isinstance(sp, dict):
            bad = sorted(set(sp) - {"mean", "std", "min", "max"})
            if bad:
                raise RequestError(f"speed: unknown key(s) {', '.join(map(str, bad))}; "
                                   "known: mean, std, min, max")
            s.speed = {k: _finite(v, f"speed.{k}") for k, v in sp.items()}
            for k, v in s.speed.items():
                if v < 0 or v > 10:
                    raise RequestError(f"speed.{k}: expected 0..10 m/s, got {v!r}")
            if s.speed.get("min", 0.0) > s.speed.get("max", 10.0):
                raise RequestError("speed: expected min <= max")
        else:
            raise RequestError(f"speed: expected a number or a mapping mean/std/min/max, "
                               f"got {sp!r}")
    if "flow" in d:
        s.flow = _int(d["flow"], "flow", 0, 2**31 - 1)
    if "min_spacing" in d:
        s.min_spacing = _finite(d["min_spacing"], "min_spacing")
        if not 0 <= s.min_spacing <= 10:
            raise RequestError(f"min_spacing: expected 0..10 m, got {s.min_spacing!r}")
    return s


class RequestCounts:
    """The walkers the items of one spawn request ask for: each at most ``limit``
    (max_walkers, and scenario.limits.MAX_SPAWN_PER_REQUEST), all together at most
    MAX_SPAWN_PER_REQUEST, so that one request is answered within the time a service
    may take."""

    def __init__(self, max_walkers: int):
        self.limit = min(int(max_walkers), limits.MAX_SPAWN_PER_REQUEST)
        self.asked = 0

    def take(self, spec: SpawnSpec) -> SpawnSpec:
        """Count ``spec`` in, or RequestError if the request would ask for too many."""
        most = limits.MAX_SPAWN_PER_REQUEST
        if self.asked + spec.count > most:
            raise RequestError(f"count: {spec.count} more walkers would make this request "
                               f"place more than {most} ({self.asked} asked for by its items "
                               "before; scenario/limits.py); send the rest in another "
                               "request")
        self.asked += spec.count
        return spec


def _check_speed(v, what: str) -> float:
    v = _finite(v, what)
    if not 0 < v <= 10:
        raise RequestError(f"{what}: expected a desired speed in (0, 10] m/s, got {v!r}")
    return v


def _parse_text(text: str):
    try:
        return json.loads(text)
    except ValueError:
        pass
    try:  # flow-style YAML, for hand-written requests: {start: [1, 2], goal: [5, 2]}
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise RequestError(f"expected a JSON or YAML mapping, got unparsable text {text[:80]!r}"
                           f" ({str(e).splitlines()[0]})") from None


def spawn_from_parameter(param, frame: str, max_count: int) -> SpawnSpec:
    """One rcl_interfaces/msg/Parameter of a spawn request (see module docstring)."""
    v = param.value
    name = param.name or ""
    if v.type == P_DOUBLE_ARRAY:
        a = list(v.double_array_value)
        if len(a) not in (4, 5, 6):
            raise RequestError(f"expected [x, y, goal_x, goal_y] with optional goal_radius "
                               f"and v0 (4 to 6 numbers), got {len(a)} numbers")
        vals = [_finite(x, w) for x, w in zip(a, ("x", "y", "goal_x", "goal_y",
                                                    "goal_radius", "v0"))]
        d = {"start": vals[:2], "goal": vals[2:4]}
        if len(vals) >= 5:
            d["goal_radius"] = vals[4]
        if len(vals) == 6:
            d["v0"] = vals[5]
        return spawn_from_mapping(d, name, frame, max_count)
    if v.type == P_STRING:
        return spawn_from_mapping(_parse_text(v.string_value), name, frame, max_count)
    raise RequestError(f"expected a double array [x, y, goal_x, goal_y] or a string (JSON "
                       f"mapping), got a {TYPE_NAMES.get(v.type, v.type)} parameter")


def _quat_yaw(q, what: str) -> float:
    x, y, z, w = (_finite(getattr(q, k), f"{what}.{k}") for k in ("x", "y", "z", "w"))
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n < 1e-9:
        return 0.0  # all-zero quaternion: an unset orientation, heading unspecified
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def spawn_from_plan_request(req, frame: str, default_radius: float) -> SpawnSpec:
    """nav_msgs/srv/GetPlan request: start pose -> spawn point, goal pose -> point goal,
    tolerance -> goal radius (0 or unset: ``default_radius``)."""
    for what, ps in (("start", req.start), ("goal", req.goal)):
        check_frame(ps.header.frame_id, frame, f"{what}.header.frame_id")
        p = ps.pose.position
        for k in ("x", "y", "z"):
            _finite(getattr(p, k), f"{what}.pose.position.{k}")
        _quat_yaw(ps.pose.orientation, f"{what}.pose.orientation")
    tol = _finite(req.tolerance, "tolerance")
    if tol < 0:
        raise RequestError(f"tolerance: expected a goal radius >= 0 m (0 = default "
                           f"{default_radius} m), got {tol!r}")
    sp, gp = req.start.pose.position, req.goal.pose.position
    return spawn_from_mapping({"start": [sp.x, sp.y], "goal": [gp.x, gp.y],
                               "goal_radius": tol if tol > 0 else default_radius},
                              "spawn_walker", frame, 1)


def ids_from_parameter(param) -> list[int]:
    """Ids of one parameter of a ``remove`` request: INTEGER or INTEGER_ARRAY."""
    v = param.value
    if v.type == P_INTEGER:
        ids = [v.integer_value]
    elif v.type == P_INTEGER_ARRAY:
        ids = list(v.integer_array_value)
        if not ids:
            raise RequestError("expected at least one id, got an empty integer array")
    else:
        raise RequestError(f"expected an integer id or an integer array of ids, got a "
                           f"{TYPE_NAMES.get(v.type, v.type)} parameter")
    bad = [i for i in ids if i < 0]
    if bad:
        raise RequestError(f"expected walker ids >= 0, got {bad[0]}")
    return [int(i) for i in ids]


# --------------------------------------------------------------------------- replies
def format_ids(ids) -> str:
    """``ids=3,4,5``: what a spawn reply's reason starts with."""
    return "ids=" + ",".join(str(int(i)) for i in ids)


_IDS = re.compile(r"ids=([0-9,]+)")


def ids_from_reason(reason: str) -> list[int]:
    """The ids in a spawn reply's reason (empty if refused)."""
    m = _IDS.search(reason or "")
    return [int(x) for x in m.group(1).split(",") if x] if m else []


WALKER_FRAME_PREFIX = "walker_"


def walker_id_from_plan(plan) -> int | None:
    """The id of the walker a ``spawn_walker`` (GetPlan) reply reports, else None.

    Convention: the plan's first pose is the spawn pose and its ``header.frame_id`` names
    the walker, ``walker_<id>``; every other pose (and the plan's own header) is in the
    simulation's frame. See docs/ros_interface.md for why.
    """
    if not plan.poses:
        return None
    f = plan.poses[0].header.frame_id
    if f.startswith(WALKER_FRAME_PREFIX) and f[len(WALKER_FRAME_PREFIX):].isdigit():
        return int(f[len(WALKER_FRAME_PREFIX):])
    return None


# --------------------------------------------------------------------------- world
def parse_polylines(strings, what: str, closed: bool) -> list[np.ndarray]:
    """World parameters: each string one polyline (walls) or polygon (obstacles) as
    ``"x0,y0 x1,y1 ..."`` (pairs separated by spaces or ';')."""
    out = []
    need = 3 if closed else 2
    for i, s in enumerate(strings):
        pts = []
        for tok in re.split(r"[;\s]+", s.strip()):
            if not tok:
                continue
            xy = tok.split(",")
            if len(xy) != 2:
                raise RequestError(f"{what}[{i}]: expected 'x,y x,y ...', got token {tok!r}")
            try:
                p = [float(xy[0]), float(xy[1])]
            except ValueError:
                raise RequestError(f"{what}[{i}]: expected numbers, got {tok!r}") from None
            if not all(math.isfinite(v) for v in p):
                raise RequestError(f"{what}[{i}]: expected finite numbers, got {tok!r}")
            pts.append(p)
        if len(pts) < need:
            raise RequestError(f"{what}[{i}]: expected at least {need} points 'x,y', got "
                               f"{len(pts)} in {s!r}")
        out.append(np.array(pts))
    return out


def format_polyline(points) -> str:
    """Inverse of :func:`parse_polylines` for one line (repr keeps every digit)."""
    return " ".join(f"{float(x)!r},{float(y)!r}" for x, y in np.asarray(points, float))


def check_bounds(values, what: str = "world.bounds") -> tuple:
    v = list(values)
    if len(v) != 4:
        raise RequestError(f"{what}: expected [xmin, ymin, xmax, ymax], got {len(v)} values")
    b = tuple(_finite(x, f"{what}[{i}]") for i, x in enumerate(v))
    if not (b[2] > b[0] and b[3] > b[1]):
        raise RequestError(f"{what}: expected xmin < xmax and ymin < ymax, got {list(b)}")
    try:
        limits.check_bounds(b, what)
    except limits.LimitError as e:
        raise RequestError(str(e)) from None
    return b


def map_from_grid(grid, frame: str, check=None) -> OccupancyMap | None:
    """nav_msgs/OccupancyGrid of a SetMap request -> OccupancyMap; a 0 x 0 grid -> None
    (clear the grid part of the world). The header is checked first (cells, resolution,
    origin, the world's area; then ``check(width, height, resolution, (x, y))``, the
    node's memory check, if given); only then is the data looked at and copied."""
    check_frame(grid.header.frame_id, frame, "map.header.frame_id")
    info = grid.info
    w, h = int(info.width), int(info.height)
    n = len(grid.data)
    if w == 0 and h == 0 and n == 0:
        return None
    if w <= 0 or h <= 0:
        raise RequestError(f"map.info: expected width, height >= 1 (or both 0 to clear), "
                           f"got {w} x {h}")
    if w * h > MAX_MAP_CELLS:
        raise RequestError(f"map.info: expected at most {MAX_MAP_CELLS} cells, got {w} x {h}")
    if n != w * h:
        raise RequestError(f"map.data: expected width*height = {w * h} cells, got {n}")
    res = _finite(info.resolution, "map.info.resolution")
    if res <= 0:
        raise RequestError(f"map.info.resolution: expected > 0 m/cell, got {res!r}")
    o = info.origin
    ox = _finite(o.position.x, "map.info.origin.position.x")
    oy = _finite(o.position.y, "map.info.origin.position.y")
    q = o.orientation
    qs = [_finite(getattr(q, k), f"map.info.origin.orientation.{k}") for k in "xyzw"]
    if abs(qs[0]) > 1e-9 or abs(qs[1]) > 1e-9 or abs(qs[2]) > 1e-9 or abs(abs(qs[3]) - 1) > 1e-6:
        if any(qs):  # the all-zero quaternion of an unset pose counts as identity
            raise RequestError("map.info.origin.orientation: expected the identity (rotated "
                               f"maps are not supported), got {qs}")
    check_bounds((ox, oy, ox + w * res, oy + h * res), "map.info (the grid's extent)")
    if check is not None:
        check(w, h, res, (ox, oy))
    raw = grid.data
    if isinstance(raw, (list, tuple)):
        data = np.asarray(raw, np.int64)
    else:  # rclpy gives array.array('b'); bytes also work
        data = np.frombuffer(raw, np.int8)
    if data.size and (data.min() < -1 or data.max() > 100):
        raise RequestError(f"map.data: expected -1 (unknown) or 0..100, got values "
                           f"{int(data.min())}..{int(data.max())}")
    return OccupancyMap(data.reshape(h, w).copy(), res, (ox, oy, 0.0))


def grid_to_msg(occ: OccupancyMap, grid) -> None:
    """Write ``occ`` into the info and data of a nav_msgs/OccupancyGrid (the inverse of
    :func:`map_from_grid`; the header is the caller's)."""
    grid.info.resolution = float(occ.resolution)
    grid.info.width, grid.info.height = occ.width, occ.height
    grid.info.origin.position.x, grid.info.origin.position.y = map(float, occ.origin[:2])
    grid.info.origin.orientation.w = 1.0
    grid.data = array.array("b", occ.data.tobytes())
