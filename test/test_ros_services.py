"""Request parsing and validation of the simulation node's services (ros/services.py),
and the node's own checks, without DDS: messages are built as rclpy objects and the
node's handlers are called directly in a private context (nothing is spun)."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from ped_sim_ros.core.spawning import DEFAULT_GOAL_RADIUS
from ped_sim_ros.ros import services as sv
from ped_sim_ros.ros.services import RequestError

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PoseArray, PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from nav_msgs.srv import GetPlan, SetMap  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402


def pmsg(value, name="w"):
    """rcl_interfaces/msg/Parameter from a Python value (as a client would send it)."""
    return Parameter(name, value=value).to_parameter_msg()


def spec_of(value, max_count=1000):
    return sv.spawn_from_parameter(pmsg(value), "map", max_count)


# --------------------------------------------------------------------------- pure parsing
def test_parameter_type_constants_match_rcl_interfaces():
    assert (sv.P_BOOL, sv.P_INTEGER, sv.P_DOUBLE, sv.P_STRING, sv.P_INTEGER_ARRAY,
            sv.P_DOUBLE_ARRAY) == (ParameterType.PARAMETER_BOOL, ParameterType.PARAMETER_INTEGER,
                                   ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_STRING,
                                   ParameterType.PARAMETER_INTEGER_ARRAY,
                                   ParameterType.PARAMETER_DOUBLE_ARRAY)


def test_double_array_forms():
    s = spec_of([1.0, 2.0, 8.0, 3.0])
    assert np.allclose(s.start, [1, 2]) and s.goals[0].kind == "point"
    assert s.goals[0].coords == (8.0, 3.0) and s.goal_radius == DEFAULT_GOAL_RADIUS
    s = spec_of([1.0, 2.0, 8.0, 3.0, 0.8, 1.1])
    assert s.goal_radius == 0.8 and s.v0 == 1.1 and s.count == 1


def test_json_and_yaml_mappings():
    s = spec_of(json.dumps({"source": {"rect": [0, 0, 2, 2]}, "count": 7,
                            "goals": [{"circle": [9, 9, 1]}, [1, 1]], "on_arrival": "loop",
                            "speed": {"mean": 1.0, "std": 0.1}, "flow": 3}))
    assert s.source.kind == "rect" and s.count == 7 and s.on_arrival == "loop"
    assert [g.kind for g in s.goals] == ["circle", "point"] and s.flow == 3
    assert s.speed == {"mean": 1.0, "std": 0.1}
    y = spec_of("{x: 1, y: 2, direction: [0, 3], on_arrival: next}")
    assert np.allclose(y.start, [1, 2]) and y.direction == (0.0, 1.0)
    assert y.on_arrival == "stop"  # the scenario files' "next"


@pytest.mark.parametrize("value, expected", [
    ([float("nan"), 2.0, 8.0, 3.0], "x: expected a finite number"),
    ([1.0, 2.0, float("inf"), 3.0], "goal_x: expected a finite number"),
    ([1.0, 2.0, 3.0], "4 to 6 numbers"),
    (json.dumps({"start": [1, 2]}), "exactly one of goal, goals or direction"),
    (json.dumps({"goal": [1, 2]}), "exactly one of start"),
    (json.dumps({"start": [1, 2], "source": {"rect": [0, 0, 1, 1]}, "goal": [3, 3]}),
     "exactly one of start"),
    (json.dumps({"start": [1, 2], "goal": [3, 3], "count": 2}), "count: expected 1"),
    (json.dumps({"source": {"rect": [0, 0, 1, 1]}, "goal": [3, 3], "count": 0}),
     "count: expected an integer in [1, 1000]"),
    (json.dumps({"source": {"rect": [0, 0, 1, 1]}, "goal": [3, 3], "count": -4}),
     "count: expected an integer in [1, 1000]"),
    (json.dumps({"source": {"rect": [0, 0, 1, 1]}, "goal": [3, 3], "count": 2.5}),
     "count: expected an integer"),
    (json.dumps({"source": {"rect": [0, 0, 1, 1]}, "goal": [3, 3], "count": 5000}),
     "count: expected an integer in [1, 1000]"),
    (json.dumps({"start": [1, 2], "goal": [3, 3], "frame_id": "odom"}), "unknown frame 'odom'"),
    (json.dumps({"start": [1, 2], "goal": [3, 3], "speed_up": 2}), "unknown key(s) speed_up"),
    (json.dumps({"start": [1, 2], "goal": [3, 3], "v0": -1}), "v0: expected a desired speed"),
    (json.dumps({"start": [1, 2], "goal": [3, 3], "goal_radius": 0}),
     "goal_radius: expected > 0 m for a point goal"),
    (json.dumps({"start": [1, 2], "direction": [0, 0]}), "direction: expected a non-zero"),
    (json.dumps({"start": [1, 2], "goal": {"rect": [3, 3, 1, 1]}}), "x0 < x1"),
    (json.dumps({"start": [1, 2], "goal": [3, 3], "on_arrival": "vanish"}), "on_arrival"),
    ("{start: [1, 2", "expected a JSON or YAML mapping"),
    ("[1, 2]", "expected a mapping"),
    (True, "got a bool parameter"),
])
def test_bad_spawn_items_have_reasons(value, expected):
    with pytest.raises(RequestError) as e:
        spec_of(value)
    assert expected in str(e.value)


def test_ids_in_reasons_round_trip():
    assert sv.ids_from_reason(sv.format_ids([3, 4, 17]) + "; placed 3 of 5") == [3, 4, 17]
    assert sv.ids_from_reason("start (1, 2): inside a wall") == []


def test_remove_ids():
    assert sv.ids_from_parameter(pmsg(5)) == [5]
    assert sv.ids_from_parameter(pmsg([1, 2, 3])) == [1, 2, 3]
    for bad, text in ((-1, "ids >= 0"), ("7", "integer id"), (1.5, "integer id")):
        with pytest.raises(RequestError, match=text):
            sv.ids_from_parameter(pmsg(bad))


def plan_request(sx=1.0, sy=2.0, gx=8.0, gy=2.0, frame="map", tol=0.0):
    req = GetPlan.Request()
    for ps, (x, y) in ((req.start, (sx, sy)), (req.goal, (gx, gy))):
        ps.header.frame_id = frame
        ps.pose.position.x, ps.pose.position.y = x, y
        ps.pose.orientation.w = 1.0
    req.tolerance = tol
    return req


def test_plan_request():
    s = sv.spawn_from_plan_request(plan_request(tol=0.0), "map", 0.5)
    assert np.allclose(s.start, [1, 2]) and s.goals[0].coords == (8.0, 2.0)
    assert s.goal_radius == 0.5
    assert sv.spawn_from_plan_request(plan_request(tol=1.5), "map", 0.5).goal_radius == 1.5
    assert sv.spawn_from_plan_request(plan_request(frame=""), "map", 0.5) is not None
    with pytest.raises(RequestError, match="start.pose.position.x: expected a finite"):
        sv.spawn_from_plan_request(plan_request(sx=math.nan), "map", 0.5)
    with pytest.raises(RequestError, match="unknown frame 'base_link'"):
        sv.spawn_from_plan_request(plan_request(frame="base_link"), "map", 0.5)
    with pytest.raises(RequestError, match="tolerance"):
        sv.spawn_from_plan_request(plan_request(tol=-1.0), "map", 0.5)
    req = plan_request()
    req.goal.pose.orientation.z = math.inf
    with pytest.raises(RequestError, match="goal.pose.orientation.z"):
        sv.spawn_from_plan_request(req, "map", 0.5)


def grid_msg(w=4, h=3, res=0.5, data=None, frame="map"):
    g = OccupancyGrid()
    g.header.frame_id = frame
    g.info.width, g.info.height, g.info.resolution = w, h, res
    g.info.origin.position.x, g.info.origin.position.y = -1.0, 2.0
    g.info.origin.orientation.w = 1.0
    g.data = list(data if data is not None else [0] * (w * h))
    return g


def test_map_from_grid():
    data = [0] * 12
    data[5] = 100
    m = sv.map_from_grid(grid_msg(data=data), "map")
    assert m.data.shape == (3, 4) and m.data[1, 1] == 100 and m.origin[:2] == (-1.0, 2.0)
    assert m.bounds() == (-1.0, 2.0, 1.0, 3.5)
    assert sv.map_from_grid(grid_msg(0, 0, data=[]), "map") is None   # clears the grid
    for kw, text in (({"data": [0] * 11}, "width*height = 12"),
                     ({"res": math.nan}, "resolution: expected a finite"),
                     ({"res": 0.0}, "resolution: expected > 0"),
                     ({"frame": "odom"}, "unknown frame"),
                     ({"w": 0, "h": 3, "data": []}, "width, height >= 1")):
        with pytest.raises(RequestError, match=re.escape(text)):
            sv.map_from_grid(grid_msg(**kw), "map")
    g = grid_msg()
    g.info.origin.orientation.z, g.info.origin.orientation.w = 0.7071, 0.7071
    with pytest.raises(RequestError, match="rotated maps are not supported"):
        sv.map_from_grid(g, "map")


def test_polylines_round_trip_and_errors():
    lines = sv.parse_polylines(["0,0 10,0", "0,5;10,5;10,6"], "world.walls", False)
    assert [len(x) for x in lines] == [2, 3]
    again = sv.parse_polylines([sv.format_polyline(x) for x in lines], "w", False)
    assert all(np.array_equal(a, b) for a, b in zip(lines, again))
    for bad, text in ((["0,0"], "at least 2 points"), (["0,0 1"], "expected 'x,y"),
                      (["0,0 a,1"], "expected numbers"), (["0,0 nan,1"], "finite")):
        with pytest.raises(RequestError, match=text):
            sv.parse_polylines(bad, "world.walls", False)
    with pytest.raises(RequestError, match="at least 3 points"):
        sv.parse_polylines(["0,0 1,1"], "world.obstacles", True)
    with pytest.raises(RequestError, match="xmin < xmax"):
        sv.check_bounds([0, 0, -1, 5])


# --------------------------------------------------------------------------- the node, in process
@pytest.fixture(scope="module")
def node():
    """A SimNode in a private context, never spun: handlers are called directly."""
    from ped_sim_ros.ros.sim_node import SimNode
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    n = SimNode(context=ctx, use_global_arguments=False, parameter_overrides=[
        Parameter("start_paused", value=True), Parameter("max_walkers", value=50),
        Parameter("world.bounds", value=[0.0, 0.0, 20.0, 10.0]),
        Parameter("world.walls", value=["0,0 20,0", "0,10 20,10"]),
        Parameter("world.obstacles", value=["9,0 11,0 11,6 9,6"])])
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def spawn(node, *values):
    req = SetParameters.Request()
    req.parameters = [pmsg(v, f"w{i}") for i, v in enumerate(values)]
    return node._on_spawn(req, SetParameters.Response()).results


def test_spawn_checks_the_world(node):
    node.reset()
    ok, wall, outside, unreachable_goal_in_wall, many = spawn(
        node, [2.0, 5.0, 18.0, 5.0], [10.0, 3.0, 18.0, 5.0], [25.0, 5.0, 18.0, 5.0],
        [2.0, 5.0, 10.0, 2.0],
        json.dumps({"source": {"rect": [1, 1, 5, 9]}, "count": 50, "goal": [18, 5]}))
    assert ok.successful and sv.ids_from_reason(ok.reason) == [0]
    assert not wall.successful and "inside a wall or obstacle" in wall.reason
    assert not outside.successful and "outside the world" in outside.reason
    assert not unreachable_goal_in_wall.successful
    assert "goal (10, 2): inside a wall" in unreachable_goal_in_wall.reason
    assert not many.successful and "exceed max_walkers = 50" in many.reason
    assert node.sim.state.n == 1


def test_unreachable_goal_refused(node):
    node.reset()
    w = node.world
    # a closed ring of wall around (15, 8): its inside is walkable but cut off
    ring = np.array([[14, 7], [16, 7], [16, 9], [14, 9], [14, 7]], float)
    node._set_world(w.__class__(w.bounds, False, w.walls + [ring], w.obstacles))
    try:
        res, = spawn(node, json.dumps({"start": [2, 5], "goal": {"rect": [14.5, 7.5, 15.5, 8.5]}}))
        assert not res.successful and "unreachable" in res.reason
        inside, = spawn(node, json.dumps({"start": [15, 8], "goal": {"rect": [14.5, 7.5, 15.5, 8.5]}}))
        assert inside.successful   # from inside the ring the goal is reachable
    finally:
        node._set_world(w)


def test_spawn_walker_plan_goes_around_the_obstacle(node):
    node.reset()
    resp = node._on_spawn_walker(plan_request(2.0, 3.0, 18.0, 3.0, tol=0.5),
                                 GetPlan.Response())
    poses = resp.plan.poses
    assert sv.walker_id_from_plan(resp.plan) is not None
    assert resp.plan.header.frame_id == "map" and all(
        p.header.frame_id == "map" for p in poses[1:])
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in poses])
    assert np.hypot(*(xy[-1] - [18, 3])) <= 0.5 + 1e-6
    # the obstacle spans x 9..11, y 0..6: the straight line y = 3 crosses it; the route
    # must pass above it (y > 6) where x is between 9 and 11
    mid = xy[(xy[:, 0] > 9.2) & (xy[:, 0] < 10.8)]
    assert len(mid) and mid[:, 1].min() > 6.0
    stamps = [p.header.stamp.sec + 1e-9 * p.header.stamp.nanosec for p in poses]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))   # expected passing times
    bad = node._on_spawn_walker(plan_request(10.0, 3.0, 18.0, 3.0), GetPlan.Response())
    assert bad.plan.poses == [] and node.sim.state.n == 1


def test_remove_reports_unknown_ids(node):
    node.reset()
    ids = sv.ids_from_reason(spawn(node, json.dumps(
        {"source": {"rect": [1, 1, 5, 9]}, "count": 3, "goal": [18, 5]}))[0].reason)
    assert len(ids) == 3
    req = SetParameters.Request()
    req.parameters = [pmsg(ids[0], "a"), pmsg([ids[1], 999], "b")]
    a, b = node._on_remove(req, SetParameters.Response()).results
    assert a.successful and not b.successful and "unknown id(s) 999" in b.reason
    assert list(node.sim.state.id) == [ids[2]]


def test_set_map_refuses_bad_grids_and_keeps_the_world(node):
    before = node.map_grid().data.copy()
    req = SetMap.Request()
    req.map = grid_msg(data=[0] * 5)
    assert node._on_set_map(req, SetMap.Response()).success is False
    assert np.array_equal(node.map_grid().data, before)


def test_parameter_changes_validated(node):
    r = node.set_parameters([Parameter("social_force.tau", value=0.7)])[0]
    assert r.successful and node.sim.params.tau == 0.7
    r = node.set_parameters([Parameter("social_force.speed_min", value=3.0)])[0]
    assert not r.successful and "speed_min: expected <= speed_max" in r.reason
    assert node.sim.params.speed_min == 0.5
    r = node.set_parameters([Parameter("social_force.tau", value=-1.0)])[0]
    assert not r.successful and "out of range" in r.reason         # the descriptor's range
    r = node.set_parameters([Parameter("social_force.tau", value=math.nan)])[0]
    assert not r.successful
    r = node.set_parameters([Parameter("world.walls", value=["0,0 1"])])[0]
    assert not r.successful and "world.walls[0]" in r.reason
    d = node.describe_parameter("social_force.V0")
    assert d.floating_point_range and d.floating_point_range[0].to_value == 1e3
    assert "Eq5" in d.description and "HM95" in d.description


def test_nan_never_published(node):
    """A walker whose state turned NaN is removed before any message is encoded."""
    node.reset()
    ids = sv.ids_from_reason(spawn(node, json.dumps(
        {"source": {"rect": [1, 1, 5, 9]}, "count": 4, "goal": [18, 5]}))[0].reason)
    node.sim.state.raw("pos")[1] = (math.nan, 1.0)
    node.sim.state.raw("vel")[2] = (0.0, math.inf)
    got = []
    node.out.tap = lambda topic, typ, qos, data, ns: got.append((topic, data))
    try:
        node.publish_frame()
    finally:
        node.out.tap = None
    from rclpy.serialization import deserialize_message
    pa = deserialize_message(next(d for t, d in got if t.endswith("pedestrians")), PoseArray)
    xy = np.array([[p.position.x, p.position.y] for p in pa.poses])
    assert len(xy) == 2 and np.isfinite(xy).all()
    assert sorted(node.sim.state.id) == sorted([ids[0], ids[3]])
    assert node.stats["lost_nonfinite"] >= 2


def test_robot_messages_to_world_velocity(node):
    """Odometry twist is in child_frame_id (REP 105): rotated by the robot's yaw;
    PoseStamped velocity is the difference of successive poses over their stamps."""
    from nav_msgs.msg import Odometry
    node.robots.latest.clear()
    od = Odometry()
    od.header.frame_id, od.child_frame_id = "map", "base_link"
    od.pose.pose.position.x, od.pose.pose.position.y = 3.0, 4.0
    od.pose.pose.orientation.z = od.pose.pose.orientation.w = math.sqrt(0.5)   # yaw 90 deg
    od.twist.twist.linear.x = 1.0                                            # forward
    node.robots.on_odometry("odom", od)
    assert np.allclose(node.robots.latest["odom"].vel, [0.0, 1.0], atol=1e-12)
    od.child_frame_id = ""                                  # twist already in the map frame
    node.robots.on_odometry("odom", od)
    assert np.allclose(node.robots.latest["odom"].vel, [1.0, 0.0])
    ps = PoseStamped()
    ps.header.frame_id = "map"
    ps.header.stamp.sec = 10
    ps.pose.position.x = 1.0
    node.robots.on_pose("pose", ps)
    ps.header.stamp.nanosec = 200_000_000
    ps.pose.position.x, ps.pose.position.y = 1.1, 3.0      # 3 m in 0.2 s: a teleport
    node.robots.on_pose("pose", ps)
    assert np.allclose(node.robots.latest["pose"].vel, [0.0, 0.0])
    ps.header.stamp.nanosec = 400_000_000
    ps.pose.position.x, ps.pose.position.y = 1.3, 3.1
    node.robots.on_pose("pose", ps)
    assert np.allclose(node.robots.latest["pose"].vel, [1.0, 0.5])
    ps.header.frame_id = "odom"                             # wrong frame: ignored
    ps.pose.position.x = 9.0
    node.robots.on_pose("pose", ps)
    assert node.robots.latest["pose"].pos[0] == pytest.approx(1.3)
    node._update_robots()
    assert len(node.sim.robots_pos) == 2 and np.allclose(node.sim.robots_radius, 0.3)
    node.robots.latest.clear()
    node._update_robots()
    assert len(node.sim.robots_pos) == 0


def captured(node, steps, stop=lambda got: False):
    """Messages the node publishes in ``steps`` steps (or until ``stop(got)``)."""
    got = []
    node.out.tap = lambda topic, typ, qos, data, ns: got.append((topic, typ, data))
    try:
        for _ in range(steps):
            node.step_once()
            if stop(got):
                break
    finally:
        node.out.tap = None
    return got


def test_trail_potential_published_with_a_fixed_mapping(node):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image
    node.reset()
    r = node.set_parameters_atomically([Parameter("trail.enabled", value=True),
                                        Parameter("trail.q", value=2.0)])
    try:
        assert r.successful and node.trail is not None
        spawn(node, json.dumps({"source": {"rect": [1, 3, 3, 7]}, "count": 10, "goal": [18, 5]}))
        # at trail_rate 1 Hz the second trail message is due 1 s after the first: stop
        # right after it, so that the field still is the one published
        got = captured(node, 40, lambda got: sum(t.endswith("/trail_potential_raw")
                                                 for t, _, _ in got) == 2)
        grids = [deserialize_message(d, OccupancyGrid) for t, _, d in got
                 if t.endswith("/trail_potential")]
        raws = [deserialize_message(d, Image) for t, _, d in got
                if t.endswith("/trail_potential_raw")]
        assert len(grids) == len(raws) == 2
        g, img = grids[-1], raws[-1]
        tf = node.trail
        assert (g.info.height, g.info.width) == tf.shape and g.info.resolution == pytest.approx(
            tf.resolution)
        assert (g.info.origin.position.x, g.info.origin.position.y) == tf.origin
        data = np.array(g.data, np.int8).reshape(tf.shape)
        assert np.array_equal(data, tf.to_occupancy()) and data.max() > 0 and data.min() >= 0
        field = np.frombuffer(bytes(img.data), "<f4").reshape(img.height, img.width)
        assert img.encoding == "32FC1" and np.allclose(field, tf.field())
        assert field.min() < 0                                         # footprints
    finally:
        node.set_parameters([Parameter("trail.enabled", value=False)])
    assert node.trail is None


def test_active_walker_model_in_the_node(node):
    r = node.set_parameters_atomically([Parameter("model", value="active_walker"),
                                        Parameter("lattice.size", value=[40, 40]),
                                        Parameter("lattice.n_walkers", value=30)])
    try:
        assert r.successful and node.engine.kind == "active_walker"
        t0 = node.time
        got = captured(node, 5)
        assert node.time == pytest.approx(t0 + 5 * node.engine.dt)
        from rclpy.serialization import deserialize_message
        pa = [deserialize_message(d, PoseArray) for t, _, d in got
              if t.endswith("/pedestrians")]
        assert len(pa) == 5 and all(len(m.poses) == 30 for m in pa)
        grids = [deserialize_message(d, OccupancyGrid) for t, _, d in got
                 if t.endswith("/trail_potential")]
        assert grids and max(grids[-1].data) > 0                       # the markings
        res, = spawn(node, [2.0, 5.0, 18.0, 5.0])
        assert not res.successful and "fixed population" in res.reason
    finally:
        node.set_parameters([Parameter("model", value="social_force")])
    assert node.engine.kind == "social_force" and node.time >= t0 + 5 * 1.0 - 1e-9
