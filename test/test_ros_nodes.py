"""The simulation and scenario nodes over real DDS on loopback (conftest: LOCALHOST and
a domain of our own).

The simulation node runs as its console script would (``python -m
ped_sim_ros.ros.sim_node --ros-args -p ...``) in a subprocess whose log goes to a file;
this process talks to it only through topics, services and parameters, from a client
node spun in a background thread. Every wait is an event (a message, a reply, a log
line) with a timeout, never a fixed sleep. One simulation serves the whole module; each
test starts with a reset and sets what it needs. (That shared process is why this file
is longer than 600 lines: split, each part would start its own simulation node.)
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from geometry_msgs.msg import PoseArray, PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
from nav_msgs.srv import GetMap, GetPlan, SetMap  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.srv import DescribeParameters, GetParameters  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from node_process import node_env  # noqa: E402
from ped_sim_ros.ros import services as sv  # noqa: E402

RATE = 20.0                  # publish_rate of the node under test, Hz
DT = 0.05                    # social_force.dt (default): one frame per step at 20 Hz
TIMEOUT = 20.0               # generous: the CI machine has 2 cores shared with others
OBSTACLE = "14,0 16,0 16,2 14,2"
DEEP = QoSProfile(depth=1000)
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


# --------------------------------------------------------------------------- plumbing
def cloud_points(msg: PointCloud2) -> dict:
    """{id: (x, y, vx, vy)} of a pedestrians_cloud message."""
    rec = np.frombuffer(bytes(msg.data), dtype=np.dtype({
        "names": ["x", "y", "z", "vx", "vy", "id"],
        "formats": ["<f4"] * 5 + ["<u4"], "offsets": [0, 4, 8, 12, 16, 20],
        "itemsize": msg.point_step}), count=msg.width)
    return {int(r["id"]): (float(r["x"]), float(r["y"]), float(r["vx"]), float(r["vy"]))
            for r in rec}


def tsec(t) -> float:
    return t.sec + 1e-9 * t.nanosec


def stamp_s(header) -> float:
    return tsec(header.stamp)


class Client:
    """A node in this process: subscriptions recorded with their wall arrival time,
    blocking service calls with timeouts, a robot publisher."""

    def __init__(self):
        self.ctx = rclpy.Context()
        rclpy.init(args=[], context=self.ctx)
        self.node = rclpy.create_node(f"ped_sim_test_client_{os.getpid()}", context=self.ctx)
        self.cond = threading.Condition()
        self.msgs = defaultdict(list)          # topic -> [(monotonic time, msg)]
        self.clients = {}
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.robot = None                      # (publisher, message) published at 20 Hz
        self.node.create_timer(0.05, self._publish_robot)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.running:
            self.ex.spin_once(timeout_sec=0.05)

    def _publish_robot(self):
        if self.robot is not None:
            pub, msg = self.robot
            pub.publish(msg)

    def subscribe(self, typ, topic, qos=DEEP):
        def cb(m):
            with self.cond:
                self.msgs[topic].append((time.monotonic(), m))
                self.cond.notify_all()
        return self.node.create_subscription(typ, topic, cb, qos)

    def count(self, topic) -> int:
        with self.cond:
            return len(self.msgs[topic])

    def since(self, topic, i: int) -> list:
        with self.cond:
            return [m for _, m in self.msgs[topic][i:]]

    def wait(self, pred, timeout=TIMEOUT, what="a condition"):
        with self.cond:
            if not self.cond.wait_for(pred, timeout):
                pytest.fail(f"timed out after {timeout} s waiting for {what}")

    def wait_msg(self, topic, pred=lambda m: True, start=0, timeout=TIMEOUT, what=None):
        """The first message on ``topic`` at index >= start that satisfies pred."""
        found = []

        def check():
            for _, m in self.msgs[topic][start:]:
                if pred(m):
                    found.append(m)
                    return True
            return False
        self.wait(check, timeout, what or f"a message on {topic}")
        return found[0]

    def call(self, srv_type, name, request, timeout=TIMEOUT):
        cli = self.clients.get(name)
        if cli is None:
            cli = self.clients[name] = self.node.create_client(srv_type, name)
        if not cli.wait_for_service(timeout_sec=timeout):
            pytest.fail(f"service {name} not available after {timeout} s")
        done = threading.Event()
        fut = cli.call_async(request)
        fut.add_done_callback(lambda f: done.set())
        if not done.wait(timeout):
            pytest.fail(f"no reply from {name} after {timeout} s")
        return fut.result()

    def close(self):
        self.running = False
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def interrupt(proc: subprocess.Popen) -> None:
    """Stop a node's process as Ctrl-C does (killed if it has not exited after 10 s)."""
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


def pmsg(value, name="w") -> ParameterMsg:
    return Parameter(name, value=value).to_parameter_msg()


class Sim:
    """Calls on the simulation under test."""

    def __init__(self, client: Client, log_path: str):
        self.c = client
        self.log_path = log_path

    def spawn(self, *values):
        req = SetParameters.Request()
        req.parameters = [pmsg(v, f"item{i}") for i, v in enumerate(values)]
        return self.c.call(SetParameters, "spawn", req).results

    def spawn_ids(self, *values) -> list[int]:
        res = self.spawn(*values)
        assert all(r.successful for r in res), [r.reason for r in res]
        return [i for r in res for i in sv.ids_from_reason(r.reason)]

    def reset(self):
        r = self.c.call(Trigger, "reset", Trigger.Request())
        assert r.success, r.message

    def pause(self, on: bool):
        r = self.c.call(SetBool, "pause", SetBool.Request(data=on))
        assert r.success
        return r

    def set_params(self, **kw):
        req = SetParameters.Request()
        req.parameters = [pmsg(v, k.replace("__", ".")) for k, v in kw.items()]
        return self.c.call(SetParameters, "ped_sim/set_parameters", req).results

    def log_has(self, text: str, timeout=TIMEOUT) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with open(self.log_path, errors="replace") as f:
                if text in f.read():
                    return True
            time.sleep(0.05)   # polling a file for an event, with a deadline
        return False

    def cloud(self, pred=lambda pts: True, start=None, what=None) -> dict:
        i = self.c.count("pedestrians_cloud") if start is None else start
        m = self.c.wait_msg("pedestrians_cloud", lambda m: pred(cloud_points(m)), i,
                            what=what or "a pedestrians_cloud message")
        return cloud_points(m)

    def track(self, wid: int, until, timeout=TIMEOUT) -> np.ndarray:
        """Positions (k, 2) of walker ``wid`` from the cloud until ``until(x, y)`` or it
        is gone. Frames published before the walker first appears (a frame already on
        its way when the spawn was answered) are skipped, not taken as "gone"."""
        seen = {"next": self.c.count("pedestrians_cloud")}
        out = []

        def done():
            msgs = self.c.msgs["pedestrians_cloud"]
            for k in range(seen["next"], len(msgs)):
                seen["next"] = k + 1
                pts = cloud_points(msgs[k][1])
                if wid not in pts:
                    if not out:
                        continue
                    return True
                out.append(pts[wid][:2])
                if until(*pts[wid][:2]):
                    return True
            return False
        self.c.wait(done, timeout, f"walker {wid} to finish its walk")
        return np.array(out)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    log_path = str(tmp_path_factory.mktemp("sim") / "sim_node.log")
    env = node_env()
    args = [sys.executable, "-m", "ped_sim_ros.ros.sim_node", "--ros-args",
            "-p", f"publish_rate:={RATE}", "-p", "real_time_factor:=1.0",
            "-p", "world.bounds:=[0.0, 0.0, 20.0, 10.0]",
            "-p", 'world.walls:=["0,0 20,0", "0,10 20,10"]',
            "-p", f'world.obstacles:=["{OBSTACLE}"]',
            "-p", "max_walkers:=500", "-p", "map_resolution:=0.25",
            "-p", 'robot_pose_topics:=["robot/pose"]',
            "-p", 'robot_odometry_topics:=["robot/odom"]',
            "-p", "robot_timeout:=0.5",
            # the tests compare walkers' paths: no fluctuations (Eq1; the default
            # strength is tested in test_model_options)
            "-p", "social_force.noise:=0.0"]
    log = open(log_path, "w")
    proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env)
    client = Client()
    for typ, topic in ((PoseArray, "pedestrians"), (PointCloud2, "pedestrians_cloud"),
                       (Clock, "clock"), (MarkerArray, "pedestrian_markers")):
        client.subscribe(typ, topic)
    s = Sim(client, log_path)
    try:
        client.wait_msg("clock", timeout=60.0, what="the simulation node's first /clock")
        yield s
    finally:
        client.close()
        interrupt(proc)
        log.close()


def loopers(n=5):
    """n walkers that walk between two goals for ever (they stay in the crowd)."""
    return json.dumps({"source": {"rect": [1, 2, 4, 8]}, "count": n,
                       "goals": [{"rect": [11, 4, 12, 6]}, {"rect": [1, 4, 2, 6]}],
                       "on_arrival": "loop"})


# --------------------------------------------------------------------------- topics
def test_rate_stamps_and_clock_seen_from_another_process(sim):
    sim.reset()
    ids = sim.spawn_ids(loopers(5))
    assert len(ids) == 5
    sim.cloud(lambda pts: set(ids) <= set(pts), what="the spawned walkers in the cloud")
    c = sim.c
    starts = {t: c.count(t) for t in ("pedestrians", "pedestrians_cloud", "clock")}
    n = 41
    c.wait(lambda: all(len(c.msgs[t]) >= starts[t] + n for t in starts), what=f"{n} frames")
    for topic in ("pedestrians", "pedestrians_cloud"):
        got = c.msgs[topic][starts[topic]:starts[topic] + n]
        wall = [t for t, _ in got]
        rate = (n - 1) / (wall[-1] - wall[0])
        assert abs(rate - RATE) <= 0.1 * RATE, f"{topic}: {rate:.2f} Hz"   # the issue's 10 %
        stamps = [stamp_s(m.header) for _, m in got]
        steps = np.diff(stamps)
        assert (steps > 0).all()                                  # strictly increasing
        assert np.allclose(steps, 1.0 / RATE, atol=1e-6)          # one frame per 1/rate sim s
        assert all(m.header.frame_id == "map" for _, m in got)
    last = c.msgs["pedestrians"][starts["pedestrians"] + n - 1][1]
    assert len(last.poses) == 5
    q = last.poses[0].orientation
    assert math.isclose(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w, 1.0, rel_tol=1e-9)
    cl = c.msgs["pedestrians_cloud"][starts["pedestrians_cloud"] + n - 1][1]
    assert [f.name for f in cl.fields] == ["x", "y", "z", "vx", "vy", "id"]
    assert set(cloud_points(cl)) == set(ids)
    clocks = [tsec(m.clock) for _, m in c.msgs["clock"][starts["clock"]:]]
    assert clocks[-1] - clocks[0] >= (n - 2) * DT and (np.diff(clocks) > 0).all()


def test_markers_stable_ids_and_delete(sim):
    sim.reset()
    ids = sim.spawn_ids(loopers(3))
    i = sim.c.count("pedestrian_markers")
    m = sim.c.wait_msg("pedestrian_markers", lambda m: {k.id for k in m.markers
                                                          if k.action == Marker.ADD} == set(ids),
                       start=i, what="arrows for the spawned walkers")
    assert all(k.type == Marker.ARROW and k.ns == "pedestrians" for k in m.markers)
    req = SetParameters.Request()
    req.parameters = [pmsg(ids[0], "gone")]
    assert sim.c.call(SetParameters, "remove", req).results[0].successful
    m = sim.c.wait_msg("pedestrian_markers", lambda m: any(
        k.action == Marker.DELETE and k.id == ids[0] for k in m.markers), start=i,
        what="a DELETE marker for the removed walker")
    assert {k.id for k in m.markers if k.action == Marker.ADD} == set(ids[1:])


# --------------------------------------------------------------------------- services
def test_each_spawn_service_reports_the_id(sim):
    sim.reset()
    a, = sim.spawn_ids([2.0, 5.0, 12.0, 5.0])                         # double array
    group = sim.spawn_ids(json.dumps({"source": {"rect": [2, 6, 4, 8]}, "count": 3,
                                      "goal": {"circle": [12, 7, 1]}}))  # JSON mapping
    req = GetPlan.Request()
    req.start.header.frame_id = req.goal.header.frame_id = "map"
    req.start.pose.position.x, req.start.pose.position.y = 3.0, 2.8
    req.goal.pose.position.x, req.goal.pose.position.y = 12.0, 3.0
    req.tolerance = 0.4
    plan = sim.c.call(GetPlan, "spawn_walker", req).plan
    b = sv.walker_id_from_plan(plan)
    assert b is not None and len(plan.poses) >= 2
    end = plan.poses[-1].pose.position
    assert math.hypot(end.x - 12.0, end.y - 3.0) <= 0.4 + 1e-6
    assert len({a, b, *group}) == 5
    pts = sim.cloud(lambda pts: {a, b, *group} <= set(pts), what="all five new walkers")
    assert math.hypot(pts[a][0] - 2.0, pts[a][1] - 5.0) < 0.5       # where it was asked
    assert math.hypot(pts[b][0] - 3.0, pts[b][1] - 2.8) < 0.5
    assert all(2 - 0.5 <= pts[g][0] <= 4 + 0.5 and 6 - 0.5 <= pts[g][1] <= 8 + 0.5
               for g in group)


def test_invalid_requests_refused_with_reasons_while_publishing(sim):
    sim.reset()
    t_before = stamp_s(sim.c.wait_msg("pedestrians", start=sim.c.count("pedestrians")).header)
    bad = {
        "nan": ([math.nan, 5.0, 12.0, 5.0], "x: expected a finite number"),
        "inf": (json.dumps({"start": [2, 5], "goal": [1e999, 5]}).replace("Infinity", "1e999"),
                "expected a finite number"),
        "wall": ([15.0, 1.0, 5.0, 5.0], "start (15, 1): inside a wall or obstacle"),
        "outside": ([25.0, 5.0, 5.0, 5.0], "start (25, 5): outside the world"),
        "frame": (json.dumps({"start": [2, 5], "goal": [8, 5], "frame_id": "odom"}),
                  "unknown frame 'odom'"),
        "count0": (json.dumps({"source": {"rect": [1, 1, 3, 3]}, "goal": [8, 5], "count": 0}),
                   "count: expected an integer in [1, 500]"),
        "count_big": (json.dumps({"source": {"rect": [1, 1, 3, 3]}, "goal": [8, 5],
                                  "count": 10**6}), "count: expected an integer in [1, 500]"),
        "goal_out": ([2.0, 5.0, 30.0, 5.0], "outside the world"),
    }
    res = sim.spawn(*[v for v, _ in bad.values()])
    for (key, (_, text)), r in zip(bad.items(), res):
        assert not r.successful and text in r.reason, (key, r.reason)
    req = GetPlan.Request()
    req.start.header.frame_id = "base_link"
    req.goal.pose.position.x = 5.0
    assert sim.c.call(GetPlan, "spawn_walker", req).plan.poses == []     # unknown frame
    req.start.header.frame_id = "map"
    req.start.pose.position.y = math.nan
    assert sim.c.call(GetPlan, "spawn_walker", req).plan.poses == []     # NaN
    rm = SetParameters.Request()
    rm.parameters = [pmsg(123456, "nobody")]
    r = sim.c.call(SetParameters, "remove", rm).results[0]
    assert not r.successful and "unknown id(s) 123456" in r.reason
    sm = SetMap.Request()
    sm.map.info.width, sm.map.info.height, sm.map.info.resolution = 4, 4, 0.5
    sm.map.data = [0] * 3                                                # wrong length
    assert sim.c.call(SetMap, "set_map", sm).success is False
    r, = sim.set_params(social_force__tau=-2.0)
    assert not r.successful and "out of range" in r.reason
    r, = sim.set_params(social_force__speed_min=5.0)
    assert not r.successful and "speed_min: expected <= speed_max" in r.reason
    # ... each refusal is in the node's log too ...
    assert sim.log_has("refused: start (25, 5): outside the world")
    assert sim.log_has("set_map '' refused: map.data: expected width*height = 16 cells, got 3")
    assert sim.log_has("parameter change refused: speed_min")
    # ... and the simulation kept publishing, with later stamps
    m = sim.c.wait_msg("pedestrians", lambda m: stamp_s(m.header) > t_before + 0.5,
                       start=sim.c.count("pedestrians") - 1, what="a later frame")
    assert len(m.poses) == 0


def test_pause_stops_motion_and_resume_continues(sim):
    sim.reset()
    ids = sim.spawn_ids(loopers(4))
    sim.cloud(lambda pts: set(ids) <= set(pts) and all(
        math.hypot(pts[i][2], pts[i][3]) > 0.3 for i in ids), what="walkers in motion")
    r = sim.pause(True)
    assert r.message.startswith("paused")
    c = sim.c
    k = c.count("clock")
    c.wait(lambda: c.count("clock") >= k + 6, what="/clock while paused")
    frozen = [tsec(m.clock) for m in c.since("clock", k + 1)]
    assert len(set(frozen)) == 1                      # the clock stands still ...
    t_frozen = frozen[0]
    i = c.count("pedestrians")
    c.wait(lambda: c.count("clock") >= k + 12, what="more /clock while paused")
    assert all(stamp_s(m.header) <= t_frozen for m in c.since("pedestrians", 0))
    assert c.count("pedestrians") == i                # ... and no new frame is published
    before = cloud_points(c.msgs["pedestrians_cloud"][-1][1])
    sim.pause(False)
    after = sim.cloud(lambda pts: True, what="a frame after resume")
    m = c.wait_msg("pedestrians", lambda m: stamp_s(m.header) > t_frozen, start=i)
    assert stamp_s(m.header) == pytest.approx(t_frozen + DT, abs=1e-6)   # no jump
    later = sim.cloud(lambda pts: True, start=c.count("pedestrians_cloud") + 5)
    moved = max(math.hypot(later[i][0] - before[i][0], later[i][1] - before[i][1]) for i in ids)
    assert moved > 0.1 and set(after) == set(ids)     # 6 frames at ~1.3 m/s: ~0.4 m


def test_reset_empties_the_crowd(sim):
    sim.reset()
    ids = sim.spawn_ids(loopers(6))
    sim.cloud(lambda pts: set(ids) <= set(pts))
    i = sim.c.count("pedestrian_markers")
    r = sim.c.call(Trigger, "reset", Trigger.Request())
    assert r.success and r.message.startswith("removed 6 walkers")
    assert sim.cloud(lambda pts: not pts, what="an empty cloud") == {}
    # one DELETEALL takes the old crowd's arrows off RViz (docs/ros_interface.md)
    m = sim.c.wait_msg("pedestrian_markers", lambda m: any(
        k.action == Marker.DELETEALL for k in m.markers), start=i,
        what="a DELETEALL marker after the reset")
    assert [k.action for k in m.markers] == [Marker.DELETEALL]


def test_set_map_changes_the_walls(sim):
    sim.reset()
    sim.set_params(real_time_factor=4.0)
    try:
        grid = np.zeros((20, 40), np.int8)            # 0.5 m cells over 20 x 10 m
        grid[8:12, 8:12] = 100                        # a block at x 4..6, y 4..6
        req = SetMap.Request()
        req.map.header.frame_id = "map"
        req.map.info.resolution = 0.5
        req.map.info.width, req.map.info.height = 40, 20
        req.map.info.origin.orientation.w = 1.0
        req.map.data = grid.ravel().tolist()
        assert sim.c.call(SetMap, "set_map", req).success
        got = sim.c.call(GetMap, "get_map", GetMap.Request()).map
        data = np.array(got.data, np.int8).reshape(got.info.height, got.info.width)
        res = got.info.resolution
        assert data[int(5 / res), int(5 / res)] == 100                       # the block
        assert data[int(5 / res), int(2 / res)] == 0
        assert data[int(0.05 / res), int(10 / res)] == 100                   # the wall y = 0
        # a latecomer gets the same grid from the latched map topic
        sub = sim.c.subscribe(OccupancyGrid, "map", LATCHED)
        latched = sim.c.wait_msg("map", lambda m: m.info.width == got.info.width,
                                 what="the latched map")
        assert np.array_equal(np.array(latched.data, np.int8), np.array(got.data, np.int8))
        sim.c.node.destroy_subscription(sub)
        r, = sim.spawn([5.0, 5.0, 12.0, 5.0])
        assert not r.successful and "inside a wall or obstacle" in r.reason
        # (slightly off the block's axis: exactly on it the route field is a saddle)
        wid, = sim.spawn_ids([2.0, 5.3, 8.5, 5.3])
        path = sim.track(wid, lambda x, y: x > 7.0)
        inside = (path[:, 0] > 4.0) & (path[:, 0] < 6.0) & (path[:, 1] > 4.0) & (path[:, 1] < 6.0)
        assert path[-1, 0] > 7.0 and not inside.any()    # it walked around the new block
        clear = SetMap.Request()                          # a 0 x 0 grid removes it again
        clear.map.header.frame_id = "map"
        assert sim.c.call(SetMap, "set_map", clear).success
        assert sim.spawn([5.0, 5.0, 12.0, 5.0])[0].successful
    finally:
        sim.set_params(real_time_factor=1.0)


def test_robot_in_the_way_makes_the_walker_deviate(sim):
    sim.reset()
    sim.set_params(real_time_factor=4.0)
    spec = [2.0, 5.0, 13.0, 5.0, 0.5, 1.2]
    try:
        # control: alone on the line y = 5 nothing pushes it sideways (noise 0, walls far)
        wid, = sim.spawn_ids(spec)
        alone = sim.track(wid, lambda x, y: x > 11.0)
        assert np.abs(alone[:, 1] - 5.0).max() < 0.05
        for typ, topic, dy in ((PoseStamped, "robot/pose", 0.15), (Odometry, "robot/odom", -0.15)):
            pub = sim.c.node.create_publisher(typ, topic, 10)
            msg = typ()
            msg.header.frame_id = "map"
            pose = msg.pose if typ is PoseStamped else msg.pose.pose
            pose.position.x, pose.position.y = 7.0, 5.0 + dy
            pose.orientation.w = 1.0
            sim.c.wait(lambda: pub.get_subscription_count() > 0, what=f"the node on {topic}")
            sim.c.robot = (pub, msg)
            n0 = sim.c.count("clock")
            sim.c.wait(lambda: sim.c.count("clock") > n0 + 10, what="clock")
            wid, = sim.spawn_ids(spec)
            path = sim.track(wid, lambda x, y: x > 11.0)
            sim.c.robot = None
            off = path[:, 1] - 5.0
            # the robot stands 0.15 m beside the line; the walker goes round the other
            # side, by more than the robot's radius (0.3 m) at its widest
            side = -np.sign(dy)
            assert (side * off).max() > 0.3, (topic, off.min(), off.max())
            gap = np.hypot(path[:, 0] - 7.0, path[:, 1] - (5.0 + dy)).min()
            assert gap > 0.3                       # never inside the robot's body
            sim.c.node.destroy_publisher(pub)
            n0 = sim.c.count("clock")              # robot_timeout 0.5 s: it has left
            sim.c.wait(lambda: sim.c.count("clock") > n0 + 60, what="clock")
    finally:
        sim.c.robot = None
        sim.set_params(real_time_factor=1.0)


# --------------------------------------------------------------------------- parameters
def test_model_parameters_described_and_validated(sim):
    d = sim.c.call(DescribeParameters, "ped_sim/describe_parameters",
                   DescribeParameters.Request(names=["social_force.tau", "publish_rate"]))
    tau, rate = d.descriptors
    assert tau.floating_point_range[0].from_value == 0.01 and "Eq3" in tau.description
    assert rate.floating_point_range[0].to_value == 1000.0
    r, = sim.set_params(social_force__tau=0.8)
    assert r.successful
    got = sim.c.call(GetParameters, "ped_sim/get_parameters",
                     GetParameters.Request(names=["social_force.tau"])).values[0]
    assert got.double_value == 0.8
    r, = sim.set_params(social_force__tau=0.5)
    assert r.successful
    r, = sim.set_params(real_time_factor=-1.0)
    assert not r.successful


def test_ellipse_axis_parameter(sim):
    """social_force.ellipse_axis (Eq7): a string parameter with its two choices in the
    descriptor, changed at run time, a third value refused with the field's name."""
    d = sim.c.call(DescribeParameters, "ped_sim/describe_parameters",
                   DescribeParameters.Request(names=["social_force.ellipse_axis"]))
    desc = d.descriptors[0].description
    assert "velocity, desired" in desc and "Eq7" in desc
    got = lambda: sim.c.call(GetParameters, "ped_sim/get_parameters", GetParameters.Request(
        names=["social_force.ellipse_axis"])).values[0].string_value
    from ped_sim_ros.core.params import SocialForceParams
    default = SocialForceParams().ellipse_axis
    other = "desired" if default == "velocity" else "velocity"
    assert got() == default
    try:
        r, = sim.set_params(social_force__ellipse_axis=other)
        assert r.successful and got() == other
        r, = sim.set_params(social_force__ellipse_axis="ahead")
        assert not r.successful and "ellipse_axis: expected one of" in r.reason
        assert got() == other
    finally:
        sim.set_params(social_force__ellipse_axis=default)


def test_cannot_keep_up_warning(sim):
    sim.reset()
    sim.spawn_ids(loopers(5))
    r, = sim.set_params(real_time_factor=1000.0)
    try:
        assert r.successful
        # a few walkers at 1000x: the loop publishes every step, which costs more than
        # the 50 us a step may take; the node must say so with the achieved factor
        assert sim.log_has("cannot keep up: achieved real-time factor")
    finally:
        sim.set_params(real_time_factor=1.0)


# --------------------------------------------------------------------------- scenario node
SCENARIO = """
name: flows_test
seed: 3
duration: 60
world:
  bounds: [0, 0, 30, 10]
  walls: [[[0, 0], [30, 0]], [[0, 10], [30, 10]]]
flows:
  - name: regular
    source: {rect: [0.5, 1, 3, 9]}
    goals: [{rect: [27, 1, 29.5, 9]}]
    initial: 4
    rate: 2.0
    process: regular
  - name: poisson
    source: {rect: [27, 1, 29.5, 9]}
    goals: [{rect: [0.5, 1, 3, 9]}]
    rate: 1.0
    process: poisson
ros: {real_time_factor: 5.0}
"""


def test_scenario_node_flows_arrive_at_their_rates(sim, tmp_path):
    path = tmp_path / "flows.yaml"
    path.write_text(SCENARIO)
    log = open(tmp_path / "scenario.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "ped_sim_ros.ros.scenario_node",
                             "--ros-args", "-p", f"scenario_file:={path}"],
                            stdout=log, stderr=subprocess.STDOUT,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    c = sim.c
    try:
        first = {}                     # id -> (sim time first seen, x)
        i0 = c.count("pedestrians_cloud")
        old = max([max(cloud_points(m), default=-1) for _, m in c.msgs["pedestrians_cloud"]],
                  default=-1)          # ids are never reused: newer ids are the scenario's

        def collect():
            for _, m in c.msgs["pedestrians_cloud"][i0 + collect.n:]:
                collect.n += 1
                t = stamp_s(m.header)
                for wid, p in cloud_points(m).items():
                    if wid > old:
                        first.setdefault(wid, (t, p[0]))
            if len(first) < 4:
                return False
            t0 = min(t for t, _ in first.values())
            return max(t for t, _ in first.values()) > t0 + 31 or collect.t > t0 + 31
        collect.n = 0
        collect.t = 0.0

        def done():
            if c.msgs["pedestrians_cloud"]:
                collect.t = stamp_s(c.msgs["pedestrians_cloud"][-1][1].header)
            return collect()
        c.wait(done, timeout=90.0, what="30 s of sim time of the scenario's flows")
        t0 = min(t for t, _ in first.values())
        # the initial crowd: the four lowest new ids (placed first), all in the first
        # frame; an arrival due at once may share that frame (it did under load)
        initial = sorted(first)[:4]
        assert [first[w][0] for w in initial] == [t0] * 4, first
        window = (t0 + 0.5, t0 + 30.5)                       # 30 s of arrivals
        west = [w for w, (t, x) in first.items() if window[0] <= t < window[1] and x < 5]
        east = [w for w, (t, x) in first.items() if window[0] <= t < window[1] and x > 25]
        # regular, 2/s: one every 0.5 s -> 60 in 30 s; +-2 for the window's edges and the
        # service round trip between due time and placement
        assert abs(len(west) - 60) <= 2, len(west)
        # Poisson, 1/s: 30 expected, sd sqrt(30) = 5.5; 3 sd
        assert abs(len(east) - 30) <= 16, len(east)
        with open(tmp_path / "scenario.log") as f:
            assert "running: 4 walkers placed, 0 refused" in f.read()
    finally:
        interrupt(proc)
        log.close()


# --------------------------------------------------------------------------- one process
def test_run_system_records_what_it_publishes(tmp_path):
    """``ped-sim run``'s path: both nodes in one process (own namespace: the module's
    simulation shares the domain), recorded through the tap."""
    from ped_sim_ros.ros import mcap as mcap_io
    from ped_sim_ros.ros.system import run_system
    path = tmp_path / "sys.yaml"
    path.write_text(SCENARIO.replace("ros: {real_time_factor: 5.0}", ""))
    out = run_system(str(path), duration=5.0, record=str(tmp_path / "run.mcap"),
                     namespace="/run_system_test",   # /clock is absolute: moved apart
                     ros_args=["-p", "clock_topic:=/run_system_test/clock"])
    simulation = out["sim"]
    assert out["sim_time"] == pytest.approx(5.0, abs=1e-6)
    assert out["published"] == out["recorded"]               # the tap saw every message
    assert out["published"]["/run_system_test/pedestrians"] == out["frames"]
    assert out["spawned"] == simulation.state.next_id >= 4 + 9   # initial + 2/s regular
    assert out["refused"] == 0 and out["walkers_now"] == simulation.state.n
    counts = defaultdict(int)
    for rec in mcap_io.iter_messages(str(tmp_path / "run.mcap")):
        counts[rec.topic] += 1
    assert dict(counts) == out["recorded"]
