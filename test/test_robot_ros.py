"""The robots' side of the simulation node (issue 13) over real DDS on loopback: a
built-in robot's scan and people cloud (occlusion, Nav2-style marking), walkers kept
out of its footprint, contacts, a closed loop through a crowd driven by its scan, and
``ped-sim evaluate`` on that run's recording against the live metrics.

The simulation node runs as its console script would, in a subprocess (module
fixture, like test_ros_nodes.py); the closed-loop run uses the node in this process
with the recorder's tap (what ``ped-sim run --record`` does), so that the recording
holds every message the node published. Every wait is an event with a timeout.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import threading

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from sensor_msgs.msg import LaserScan, PointCloud2  # noqa: E402
from std_msgs.msg import UInt32  # noqa: E402

from node_process import node_env  # noqa: E402
from test_ros_nodes import (Client, Sim, cloud_points, interrupt,  # noqa: E402
                            stamp_s)

from ped_sim_ros.ros import robot_msgs as rm  # noqa: E402

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
R, BODY = 0.3, 0.2          # footprint and walker body radii (the defaults)
MOUNT = 0.1                 # the sensor 0.1 m ahead of the base
CORRIDOR = ["0,0 20,0", "0,10 20,10"]


def robot(name="r1", start=(4.0, 5.0, 0.0), **kw) -> str:
    d = {"name": name, "start": list(start),
         "sensors": {"mount": [MOUNT, 0.0, 0.0], "scan": {"range_max": 12.0},
                     "people": {"range_max": 12.0}}}
    d.update(kw)
    return json.dumps(d)


def standing(x, y) -> str:
    """A walker that stays where it is (its goal 0.1 m away, on_arrival stop)."""
    return json.dumps({"start": [x, y], "goal": [x + 0.1, y], "goal_radius": 0.3,
                       "on_arrival": "stop"})


def metrics(msg: DiagnosticArray) -> dict:
    return rm.read_metrics(msg.status[0].values)


def yaw_of(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def people_points(msg: PointCloud2) -> dict:
    return cloud_points(msg)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    log_path = str(tmp_path_factory.mktemp("robot") / "sim_node.log")
    env = node_env()
    # the robot as a Nav2 user writes it on a command line: a YAML flow mapping
    args = [sys.executable, "-m", "ped_sim_ros.ros.sim_node", "--ros-args",
            "-r", "__ns:=/rr", "-p", "publish_rate:=20.0", "-p", "real_time_factor:=1.0",
            "-p", "world.bounds:=[0.0, 0.0, 20.0, 10.0]",
            "-p", f"world.walls:={json.dumps(CORRIDOR)}",
            "-p", "robots:=['{name: r1, start: [4, 5, 0], sensors: {mount: [0.1, 0, 0]}}']"]
    log = open(log_path, "w")
    proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env)
    client = Client()
    for typ, topic in ((PointCloud2, "/rr/pedestrians_cloud"), (LaserScan, "/rr/r1/scan"),
                       (PointCloud2, "/rr/r1/people"), (Odometry, "/rr/r1/odom"),
                       (DiagnosticArray, "/rr/r1/social_metrics")):
        client.subscribe(typ, topic)
    client.subscribe(UInt32, "/rr/r1/contacts", LATCHED)
    s = RobotSim(client, log_path)
    try:
        client.wait_msg("/rr/r1/scan", timeout=60.0, what="the robot's first scan")
        yield s
    finally:
        client.close()
        interrupt(proc)
        log.close()


class RobotSim(Sim):
    """The calls of test_ros_nodes.Sim on the namespaced node, and waits on its topics."""

    def spawn(self, *values):
        from rcl_interfaces.srv import SetParameters
        from test_ros_nodes import pmsg
        req = SetParameters.Request()
        req.parameters = [pmsg(v, f"item{i}") for i, v in enumerate(values)]
        return self.c.call(SetParameters, "/rr/spawn", req).results

    def reset(self):
        from std_srvs.srv import Trigger
        r = self.c.call(Trigger, "/rr/reset", Trigger.Request())
        assert r.success, r.message

    def set(self, **kw):
        from rcl_interfaces.srv import SetParameters
        req = SetParameters.Request()
        req.parameters = [Parameter(k.replace("__", "."), value=v).to_parameter_msg()
                          if v != [] else Parameter(k.replace("__", "."),
                                                    Parameter.Type.STRING_ARRAY, [])
                          .to_parameter_msg() for k, v in kw.items()]
        res = self.c.call(SetParameters, "/rr/ped_sim/set_parameters", req).results
        assert all(r.successful for r in res), [r.reason for r in res]

    def next_msg(self, topic, pred=lambda m: True, skip=2, what=None):
        """A message on ``topic`` published after now (``skip`` newer ones pass first:
        one may already be on its way)."""
        i = self.c.count(topic) + skip
        return self.c.wait_msg(topic, pred, start=i, what=what or f"a message on {topic}")

    def ground_truth(self, stamp: float) -> dict:
        """{id: (x, y, vx, vy)} of the crowd cloud with this stamp."""
        m = self.c.wait_msg("/rr/pedestrians_cloud", lambda m: abs(stamp_s(m.header) - stamp)
                            < 1e-6, what=f"the crowd cloud of stamp {stamp}")
        return cloud_points(m)

    def odom_at(self, stamp: float):
        m = self.c.wait_msg("/rr/r1/odom", lambda m: abs(stamp_s(m.header) - stamp) < 1e-6,
                            what=f"the robot's odometry of stamp {stamp}")
        p = m.pose.pose
        return p.position.x, p.position.y, yaw_of(p.orientation)


def beam(scan: LaserScan, angle: float) -> float:
    i = int(round((angle - scan.angle_min) / scan.angle_increment))
    return float(scan.ranges[i])


# --------------------------------------------------------------------------- perception
def test_a_walker_behind_a_wall_is_not_seen_until_the_wall_is_gone(sim):
    sim.reset()
    sim.set(robots=[robot()], world__walls=CORRIDOR + ["7,3.5 7,6.5"])
    wid, = sim.spawn_ids(standing(10.0, 5.0))
    sim.next_msg("/rr/pedestrians_cloud", lambda m: wid in cloud_points(m), 0,
                 "the walker in the crowd cloud")
    people = sim.next_msg("/rr/r1/people")
    scan = sim.next_msg("/rr/r1/scan")
    assert people.header.frame_id == "r1/base_scan" == scan.header.frame_id
    assert wid not in people_points(people)               # hidden by the wall
    # beam 0 (straight ahead) ends on the wall: 7 - 4.1 m, 1 cm noise (5 sigma)
    assert beam(scan, 0.0) == pytest.approx(7.0 - 4.0 - MOUNT, abs=0.05)

    sim.set(world__walls=CORRIDOR)                        # the wall removed
    people = sim.next_msg("/rr/r1/people", lambda m: wid in people_points(m),
                          what="the walker in the robot's people cloud")
    scan = sim.next_msg("/rr/r1/scan")
    x, y = people_points(people)[wid][:2]
    # it stands about 6 m ahead (it sways round its goal 0.1 m further by < 0.3 m)
    assert x == pytest.approx(10.0 - 4.0 - MOUNT, abs=0.4) and abs(y) < 0.4
    truth = sim.ground_truth(stamp_s(people.header))[wid]
    # now the beam ends on its body (radius 0.2 m), not on the far wall
    assert beam(scan, math.atan2(truth[1] - 5.0, truth[0] - 4.1)) == pytest.approx(
        math.hypot(truth[0] - 4.1, truth[1] - 5.0) - BODY, abs=0.06)


def test_nav2_marking_of_the_robot_frame_cloud(sim):
    """What a Nav2 obstacle layer does with ``<robot>/people``: transform the points with
    the robot's pose (odometry + mount) and mark those within obstacle_max_range 2.5 m
    of the sensor origin, which is the cloud frame's origin. It marks exactly the
    walkers within 2.5 m of the sensor; the crowd cloud (frame map, origin (0, 0))
    would mark none of them."""
    sim.reset()
    yaw = 0.5
    sim.set(robots=[robot(start=(8.0, 5.0, yaw))], world__walls=CORRIDOR)
    sx, sy = 8.0 + MOUNT * math.cos(yaw), 5.0 + MOUNT * math.sin(yaw)
    spots = [(sx + 1.5, sy), (sx - 0.4, sy + 2.1), (sx - 1.7, sy - 0.3),     # within 2.5
             (sx + 3.0, sy - 1.6), (sx - 0.5, sy + 3.6), (sx + 1.0, sy - 3.2)]  # beyond
    ids = sim.spawn_ids(*[standing(x, y) for x, y in spots])
    sim.next_msg("/rr/pedestrians_cloud", lambda m: set(ids) <= set(cloud_points(m)), 0)
    msg = sim.next_msg("/rr/r1/people")
    t = stamp_s(msg.header)
    truth = sim.ground_truth(t)
    x, y, th = sim.odom_at(t)
    ox, oy = x + MOUNT * math.cos(th), y + MOUNT * math.sin(th)
    c, s = math.cos(th), math.sin(th)
    marked, obstacle_max_range = set(), 2.5
    for wid, (px, py, vx, vy) in people_points(msg).items():
        gx, gy = ox + c * px - s * py, oy + s * px + c * py      # sensor -> map
        assert (gx, gy) == pytest.approx(truth[wid][:2], abs=1e-4)   # float32
        assert (c * vx - s * vy, s * vx + c * vy) == pytest.approx(truth[wid][2:], abs=1e-4)
        if math.hypot(gx - ox, gy - oy) < obstacle_max_range:
            marked.add(wid)
    near = {w for w in ids if math.hypot(truth[w][0] - ox, truth[w][1] - oy) < 2.5}
    assert len(near) == 3 and marked == near
    # the map-frame cloud: ranges from (0, 0); every walker is > 6 m away from it
    assert not [w for w in ids if math.hypot(*truth[w][:2]) < obstacle_max_range]


# --------------------------------------------------------------------------- contacts
def test_walkers_never_step_into_the_footprint(sim):
    """A flow aimed straight through a standing robot whose repulsion is off
    (robot_V0 0: nothing but the footprint guard keeps them out). Over 15 s of sim
    time no walker's centre comes closer than R + body to the robot's, measured on
    every crowd frame; they do press against it (so the guard was needed); no
    contact is counted."""
    sim.reset()
    sim.set(robots=[robot(start=(10.0, 5.0, 0.0))], world__walls=CORRIDOR, robot_V0=0.0)
    try:
        sim.spawn_ids(json.dumps({"source": {"rect": [1, 4.4, 4, 5.6]}, "count": 12,
                                  "goal": {"rect": [18, 4.8, 19, 5.2]}}))
        i = sim.c.count("/rr/pedestrians_cloud")
        t0 = stamp_s(sim.next_msg("/rr/pedestrians_cloud").header)
        last = sim.next_msg("/rr/pedestrians_cloud", lambda m: stamp_s(m.header) > t0 + 15,
                            what="15 s of the flow")
        worst = math.inf
        for m in sim.c.since("/rr/pedestrians_cloud", i):
            pts = np.array([p[:2] for p in cloud_points(m).values()]).reshape(-1, 2)
            if len(pts):
                worst = min(worst, float(np.hypot(pts[:, 0] - 10.0, pts[:, 1] - 5.0).min()))
        # float32 positions near x = 10 m: 1e-6 m resolution
        assert worst >= R + BODY - 1e-5, worst
        assert worst < R + BODY + 0.05           # they pressed against the footprint
        sm = sim.next_msg("/rr/r1/social_metrics", lambda m: stamp_s(m.header) >=
                          stamp_s(last.header))
        assert metrics(sm)["contacts"] == 0
    finally:
        sim.set(robot_V0=2.1)


def test_driving_into_a_standing_walker_is_a_contact(sim):
    """The robot (cmd_vel auto) driven by TwistStamped, as Jazzy's Nav2 sends it,
    straight at a walker standing 3 m ahead that does not dodge (robot_V0 0): the
    contact is counted on <robot>/contacts and in the metrics, and logged."""
    sim.reset()
    sim.set(robots=[robot(start=(4.0, 5.0, 0.0), cmd_vel="auto")], world__walls=CORRIDOR,
            robot_V0=0.0)
    try:
        wid, = sim.spawn_ids(standing(7.5, 5.0))
        pub = sim.c.node.create_publisher(TwistStamped, "/rr/r1/cmd_vel", 10)
        msg = TwistStamped()
        msg.header.frame_id = "r1/base_link"
        msg.twist.linear.x = 0.5
        sim.c.robot = (pub, msg)                  # published at 20 Hz
        assert sim.log_has("robot r1: cmd_vel is TwistStamped now")
        c = sim.next_msg("/rr/r1/contacts", lambda m: m.data >= 1, 0,
                         "a contact on /rr/r1/contacts")
        sim.c.robot = None
        assert sim.log_has(f"robot r1: contact with walker {wid}")
        sm = sim.next_msg("/rr/r1/social_metrics", lambda m: metrics(m)["contacts"] >= 1)
        assert metrics(sm)["contacts"] >= c.data >= 1
        assert sm.status[0].level == sm.status[0].WARN
        # the robot's doing: it drove up to the walker (centres R + body apart, the walker
        # swaying round its goal at 7.6 m by < 0.3 m)
        x, _, _ = sim.odom_at(stamp_s(sm.header))
        assert x >= 7.6 - R - BODY - 0.3
    finally:
        sim.c.robot = None
        sim.set(robot_V0=2.1)


def test_bad_robot_parameters_are_refused_with_the_field(sim):
    from rcl_interfaces.srv import SetParameters
    for bad, field in ((robot(start=(4.0, 0.1, 0.0)), "start"),
                       (robot(max_speed=-1.0), "robots[0].max_speed"),
                       (json.dumps({"name": "r1", "start": [4, 5, 0],
                                    "sensors": {"scan": {"range_max": math.inf}}}),
                        "robots[0].sensors.scan.range_max"),
                       ("{name: r1", "robots[0]")):
        req = SetParameters.Request()
        req.parameters = [Parameter("robots", value=[bad]).to_parameter_msg()]
        r = sim.c.call(SetParameters, "/rr/ped_sim/set_parameters", req).results[0]
        assert not r.successful and field in r.reason and "expected" in r.reason, r.reason


def test_an_external_robot_gets_its_own_people_cloud_and_metrics(sim):
    """A robot of robot_odometry_topics (tb3/odom, heading -x) with robot_sensors: its
    people cloud is in its frame from its pose, and it is scored like a built-in one."""
    sim.reset()
    sim.set(robots=[], world__walls=CORRIDOR, robot_odometry_topics=["tb3/odom"],
            robot_sensors=['{robot: tb3, frame: tb3/laser, scan: false, '
                           'people: {range_max: 5.0}}'])
    sim.c.subscribe(PointCloud2, "/rr/tb3/people")
    sim.c.subscribe(DiagnosticArray, "/rr/tb3/social_metrics")
    pub = sim.c.node.create_publisher(Odometry, "/rr/tb3/odom", 10)
    od = Odometry()
    od.header.frame_id, od.child_frame_id = "map", "tb3/base_link"
    od.pose.pose.position.x, od.pose.pose.position.y = 12.0, 5.0
    od.pose.pose.orientation.z, od.pose.pose.orientation.w = 1.0, 0.0     # yaw pi
    try:
        sim.c.robot = (pub, od)
        wid, = sim.spawn_ids(standing(9.0, 5.0))
        m = sim.next_msg("/rr/tb3/people", lambda m: wid in people_points(m), 0,
                         "the walker in tb3's people cloud")
        assert m.header.frame_id == "tb3/laser"
        x, y = people_points(m)[wid][:2]
        # 3 m ahead of a robot facing -x (the walker sways round 9.1 m by < 0.3 m)
        assert x == pytest.approx(12.0 - 9.1, abs=0.35) and abs(y) < 0.35
        sm = sim.next_msg("/rr/tb3/social_metrics")
        got = metrics(sm)
        assert sm.status[0].hardware_id == "tb3" and got["robot_radius_m"] == R
        assert got["min_distance_m"] == pytest.approx(12.0 - 9.1 - R, abs=0.35)
    finally:
        sim.c.robot = None
        sim.set(robot_odometry_topics=[], robot_sensors=[])


# --------------------------------------------------------------------------- TF content
def test_tf_content_without_tf2_msgs():
    from ped_sim_ros.core.fleet import parse_robot
    setup = parse_robot({"name": "r1", "start": [1, 2, 0.3],
                         "sensors": {"mount": [0.2, 0.0, 0.1]}})
    dyn, static = rm.transforms(1_500_000_000, "map", setup, (3.0, 4.0, 1.0))
    (odom_base,) = dyn
    assert (odom_base.header.frame_id, odom_base.child_frame_id) == ("r1/odom", "r1/base_link")
    assert odom_base.header.stamp.sec == 1 and odom_base.header.stamp.nanosec == 500_000_000
    assert odom_base.transform.translation.x == 3.0 and yaw_of(
        odom_base.transform.rotation) == pytest.approx(1.0)
    (map_odom, base_sensor) = static
    assert (map_odom.header.frame_id, map_odom.child_frame_id) == ("map", "r1/odom")
    assert map_odom.transform.rotation.w == 1.0 and map_odom.transform.translation.x == 0.0
    assert (base_sensor.header.frame_id, base_sensor.child_frame_id) == ("r1/base_link",
                                                                         "r1/base_scan")
    assert base_sensor.transform.translation.x == 0.2
    assert yaw_of(base_sensor.transform.rotation) == pytest.approx(0.1)
    try:
        import tf2_msgs  # noqa: F401
    except ImportError:
        assert rm.tf_message(dyn) is None     # the PyPI wheels: no TF, the node says so
    else:
        assert list(rm.tf_message(dyn).transforms) == dyn


# --------------------------------------------------------------------------- closed loop
class InProcessSim:
    """The simulation node in this process, its every message recorded through the
    tap (``ped-sim run --record``'s path), spun in a thread; its own DDS participant,
    so the controller talks to it over loopback."""

    def __init__(self, path: str, namespace: str, overrides: list):
        from ped_sim_ros.ros import context
        from ped_sim_ros.ros.mcap import McapWriter
        from ped_sim_ros.ros.sim_node import SimNode
        self.writer = McapWriter(path, time_source="sim")
        self.ctx = context.init([], private=True, loopback=True)
        self.node = SimNode(context=self.ctx, tap=self.writer.tap, namespace=namespace,
                            parameter_overrides=overrides, use_global_arguments=False)
        self.ex = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.running:
            self.ex.spin_once(timeout_sec=0.05)

    def close(self):
        self.running = False
        self.thread.join(timeout=10)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
        self.writer.close()


class ScanController:
    """Follow the corridor to the goal, slow down near people, from the scan alone
    (plus odometry for the goal's bearing): head for the free direction (>= 1.2 m
    clear within +-20 deg) nearest the goal's bearing; speed falls to zero as the
    nearest return ahead (+-35 deg) comes within 0.6 m."""

    def __init__(self, client: Client, ns: str, goal, vmax: float):
        self.goal, self.vmax = goal, vmax
        self.pose = None
        self.pub = client.node.create_publisher(Twist, f"{ns}/r1/cmd_vel", 10)
        client.node.create_subscription(Odometry, f"{ns}/r1/odom", self.on_odom, 10)
        client.node.create_subscription(LaserScan, f"{ns}/r1/scan", self.on_scan, 10)
        self.enabled = True

    def on_odom(self, m):
        p = m.pose.pose
        self.pose = (p.position.x, p.position.y, yaw_of(p.orientation))

    def on_scan(self, m):
        if self.pose is None or not self.enabled:
            return
        r = np.asarray(m.ranges, float)
        r[~np.isfinite(r)] = np.where(r[~np.isfinite(r)] > 0, m.range_max, m.range_min)
        a = m.angle_min + m.angle_increment * np.arange(len(r))
        x, y, th = self.pose
        gb = math.atan2(self.goal[1] - y, self.goal[0] - x) - th
        gb = (gb + math.pi) % (2 * math.pi) - math.pi

        def clear(h, half):
            d = np.abs((a - h + math.pi) % (2 * math.pi) - math.pi)
            return float(r[d <= half].min())
        cands = np.radians(np.arange(-90, 91, 5))
        free = [h for h in cands if clear(h, math.radians(20)) >= 1.2]
        head = min(free, key=lambda h: abs(h - gb)) if free else \
            max(cands, key=lambda h: clear(h, math.radians(20)))
        front = clear(0.0, math.radians(35))
        v = self.vmax * min(max((front - 0.6) / 1.0, 0.0), 1.0) * max(math.cos(head), 0.0)
        cmd = Twist()
        cmd.linear.x = v
        cmd.angular.z = float(np.clip(1.5 * head, -1.5, 1.5))
        self.pub.publish(cmd)


@pytest.mark.slow
def test_a_scan_driven_robot_crosses_a_crowd_and_evaluate_agrees(tmp_path):
    """A built-in robot in a 24 x 4 m corridor against a flow of 14 walkers, driven by
    ScanController over DDS, reaches its goal; the recording of the run (every
    message, through the tap) gives ``ped-sim evaluate`` the numbers the live
    ``r1/social_metrics`` gave; and it was slower near people than in the free."""
    ns = "/loop"
    goal = (21.5, 2.0)
    walls = ["0,0 24,0", "0,4 24,4"]
    r1 = json.dumps({"name": "r1", "start": [1.5, 2.0, 0.0], "goal": list(goal),
                     "goal_radius": 0.4, "max_speed": 0.7,
                     "sensors": {"mount": [0.1, 0.0, 0.0], "scan": {"range_max": 8.0},
                                 "people": False}})
    path = str(tmp_path / "loop.mcap")
    sim = InProcessSim(path, ns, [
        Parameter("world.bounds", value=[0.0, 0.0, 24.0, 4.0]),
        Parameter("world.walls", value=walls), Parameter("robots", value=[r1]),
        Parameter("real_time_factor", value=2.0), Parameter("seed", value=5)])
    client = Client()
    try:
        client.subscribe(DiagnosticArray, f"{ns}/r1/social_metrics")
        ctl = ScanController(client, ns, goal, 0.7)
        from rcl_interfaces.srv import SetParameters
        from test_ros_nodes import pmsg
        req = SetParameters.Request()
        req.parameters = [pmsg(json.dumps({"source": {"rect": [14, 0.6, 22, 3.4]},
                                           "count": 14, "goal": {"rect": [0.3, 0.5, 1, 3.5]},
                                           "on_arrival": "remove"}), "crowd")]
        assert client.call(SetParameters, f"{ns}/spawn", req).results[0].successful
        topic = f"{ns}/r1/social_metrics"
        done = client.wait_msg(topic, lambda m: metrics(m)["goal_reached"], timeout=240.0,
                               what="the robot at its goal")
        ctl.enabled = False
        n = client.count(topic)
        live_msg = client.wait_msg(topic, start=n, what="one more metrics message")
        live = metrics(live_msg)
        assert metrics(done)["time_to_goal_s"] == live["time_to_goal_s"] < 120.0
    finally:
        client.close()
        sim.close()
    assert live["samples"] > 100 and live["path_length_m"] >= 19.0
    assert live["min_distance_m"] < 1.2       # it did meet the crowd
    # offline, the same window: the same numbers (the live meter sees what was sent)
    from ped_sim_ros.trajectories.socnav_eval import evaluate
    res = evaluate(path, "r1", start=live["t_start_s"], end=live["t_end_s"])
    assert res["samples"] == live["samples"]
    for k, v in res["metrics"].items():
        if isinstance(v, float):
            assert v == pytest.approx(live[k], rel=1e-12, abs=1e-12), k
        else:
            assert v == live[k], k
    # the command: a table, or --json with the same numbers
    out = tmp_path / "eval.json"
    with open(out, "w") as f:
        rc = subprocess.run([sys.executable, "-m", "ped_sim_ros.cli", "evaluate", path,
                             "--robot", "r1", "--match-live", "--json"], stdout=f).returncode
    assert rc == 0
    assert json.loads(out.read_text())["metrics"]["path_length_m"] == pytest.approx(
        live["path_length_m"], rel=1e-9)
    # slower near people: speed samples by the distance to the nearest walker
    from ped_sim_ros.trajectories.mcap_source import _iter_records, decode_cloud
    from ped_sim_ros.trajectories.socnav_eval import decode_odometry
    odo, crowd = {}, {}
    from pathlib import Path
    for _schema, topic, data in _iter_records(Path(path)):
        if topic == f"{ns}/r1/odom":
            st, x, y, _, vf, _ = decode_odometry(data)
            odo[st] = (x, y, vf)
        elif topic == f"{ns}/pedestrians_cloud":
            st, c = decode_cloud(data)
            crowd.setdefault(st, np.column_stack([c["x"], c["y"]]))
    near, free = [], []
    for st, (x, y, vf) in odo.items():
        c = crowd.get(st)
        if c is None or x > goal[0] - 1.0:
            continue
        d = np.hypot(c[:, 0] - x, c[:, 1] - y).min() - R if len(c) else math.inf
        (near if d < 0.8 else free if d > 3.0 else []).append(vf)
    assert near and free
    assert np.mean(near) < 0.6 * np.mean(free)
