"""What a Nav2 stack reads from the simulation node, over real DDS on loopback (issue 11,
"Topics a consumer can use as is" and "Requests that must stay cheap"; issue 12,
set_map).

The node runs as its console script would, in a namespace (``-r __ns:=/crowd``; its
clock stays on /clock) as in a robot's launch file, with a memory budget of 1 GiB
(``PED_SIM_MEMORY_BUDGET``) so that the memory bounds bite at sizes a test can send;
the clients are rclpy nodes in this process (test_ros_nodes.Client), with
transient-local subscriptions where Nav2 uses them, and the node is stopped with
SIGINT as a launch system stops it. Every wait is an
event with a timeout.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseArray  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from nav_msgs.srv import GetMap, SetMap  # noqa: E402
from rcl_interfaces.srv import DescribeParameters, GetParameters  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402
from node_process import node_env  # noqa: E402
from test_ros_nodes import TIMEOUT, Client, cloud_points, interrupt, pmsg, stamp_s, tsec  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from ped_sim_ros.scenario import limits  # noqa: E402
from ped_sim_ros.ros import services as sv  # noqa: E402

NS = "/crowd"
CLOCK = "/clock"             # absolute, whatever the namespace (ros/pacing.py)
BUDGET = 2**30               # PED_SIM_MEMORY_BUDGET of the node under test
# What Nav2's StaticLayer asks for (transient local, reliable, depth 1)
STATIC_LAYER = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                          reliability=ReliabilityPolicy.RELIABLE)
DEEP = QoSProfile(depth=1000)


def start_node(log_path, *params, ns=NS, budget=BUDGET) -> subprocess.Popen:
    env = node_env(PED_SIM_MEMORY_BUDGET=str(budget))
    args = [sys.executable, "-m", "ped_sim_ros.ros.sim_node", "--ros-args"]
    if ns:
        args += ["-r", f"__ns:={ns}"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, stdout=open(log_path, "w"), stderr=subprocess.STDOUT,
                            env=env)


def log_text(path) -> str:
    with open(path, errors="replace") as f:
        return f.read()


def wait_log(path, text, timeout=TIMEOUT) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in log_text(path):
            return True
        time.sleep(0.05)   # polling a file for an event, with a deadline
    return False


class Crowd:
    """Calls on the namespaced node under test."""

    def __init__(self, client: Client, log_path):
        self.c = client
        self.log_path = log_path

    def name(self, topic: str) -> str:
        return f"{NS}/{topic}"

    def spawn(self, *values):
        req = SetParameters.Request()
        req.parameters = [pmsg(v, f"item{i}") for i, v in enumerate(values)]
        return self.c.call(SetParameters, self.name("spawn"), req).results

    def spawn_ids(self, *values) -> list[int]:
        res = self.spawn(*values)
        assert all(r.successful for r in res), [r.reason[:300] for r in res]
        return [i for r in res for i in sv.ids_from_reason(r.reason)]

    def reset(self):
        assert self.c.call(Trigger, self.name("reset"), Trigger.Request()).success

    def pause(self, on: bool):
        assert self.c.call(SetBool, self.name("pause"), SetBool.Request(data=on)).success

    def set_params(self, **kw):
        req = SetParameters.Request()
        req.parameters = [pmsg(v, k.replace("__", ".")) for k, v in kw.items()]
        return self.c.call(SetParameters, self.name("ped_sim/set_parameters"), req).results

    def get_param(self, name: str):
        req = GetParameters.Request(names=[name])
        return self.c.call(GetParameters, self.name("ped_sim/get_parameters"), req).values[0]

    def status(self, pred=lambda s: True, start=None, what="a /diagnostics status"):
        """The first ped_sim status on /diagnostics (index >= start) that satisfies
        pred(status, values)."""
        i = self.c.count("/diagnostics") if start is None else start

        def ours(m):
            return any(s.name.startswith("crowd/ped_sim") and pred(s, values_of(s))
                       for s in m.status)
        m = self.c.wait_msg("/diagnostics", ours, i, what=what)
        return next(s for s in m.status if s.name.startswith("crowd/ped_sim"))


def cloud_points_ordered(cloud):
    """(ids, xy) of a pedestrians_cloud message in the order of its points."""
    rec = np.frombuffer(bytes(cloud.data), np.dtype({
        "names": ["x", "y", "id"], "formats": ["<f4", "<f4", "<u4"],
        "offsets": [0, 4, 20], "itemsize": cloud.point_step}), count=cloud.width)
    return rec["id"].astype(np.int64), np.column_stack([rec["x"], rec["y"]])


def values_of(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


@pytest.fixture(scope="module")
def crowd(tmp_path_factory):
    log_path = tmp_path_factory.mktemp("crowd") / "sim_node.log"
    proc = start_node(log_path, "publish_rate:=20.0", "real_time_factor:=1.0",
                      "world.bounds:=[0.0, 0.0, 20.0, 10.0]",
                      'world.walls:=["0,0 20,0", "0,10 20,10"]', "trail.enabled:=true",
                      "max_walkers:=150000")
    client = Client()
    for typ, topic in ((PoseArray, "pedestrians"), (PointCloud2, "pedestrians_cloud"),
                       (MarkerArray, "pedestrian_markers")):
        client.subscribe(typ, f"{NS}/{topic}")
    client.subscribe(Clock, CLOCK)
    client.subscribe(DiagnosticArray, "/diagnostics")
    try:
        client.wait_msg(CLOCK, timeout=60.0, what="the node's first /clock")
        yield Crowd(client, log_path)
    finally:
        client.close()
        interrupt(proc)


def loopers(n, rect=(1, 2, 4, 8)):
    return json.dumps({"source": {"rect": list(rect)}, "count": n,
                       "goals": [{"rect": [11, 4, 12, 6]}, {"rect": [1, 4, 2, 6]}],
                       "on_arrival": "loop"})


# --------------------------------------------------------------------------- topics
def test_trail_potential_latched_for_a_late_subscriber(crowd):
    """Nav2's StaticLayer subscribes transient local: it must get the trail grid even
    when it comes after the last one was published (here: the node is paused)."""
    c = crowd.c
    c.wait_msg(CLOCK, lambda m: tsec(m.clock) > 0.2, what="a few steps")
    crowd.pause(True)
    try:
        sub = c.subscribe(OccupancyGrid, f"{NS}/trail_potential", STATIC_LAYER)
        grid = c.wait_msg(f"{NS}/trail_potential", what="the latched trail_potential")
        res = grid.info.resolution
        assert (grid.info.width, grid.info.height) == (round(20 / res), round(10 / res))
        assert min(grid.data) >= 0 and max(grid.data) <= 100
        c.node.destroy_subscription(sub)
        qos = {t: [i.qos_profile for i in c.node.get_publishers_info_by_topic(f"{NS}/{t}")]
               for t in ("trail_potential", "trail_potential_raw", "map")}
        assert [q.durability for q in qos["trail_potential"]] == [
            DurabilityPolicy.TRANSIENT_LOCAL]
        # (the depth is not part of what discovery tells: it reads 0 here)
        assert qos["trail_potential"][0].reliability == ReliabilityPolicy.RELIABLE
        assert [q.durability for q in qos["trail_potential_raw"]] == [DurabilityPolicy.VOLATILE]
    finally:
        crowd.pause(False)


def frames_by_stamp(c, start: dict) -> dict:
    """{stamp: {topic: [messages]}} of the frames received since ``start`` (counts)."""
    out: dict = {}
    for topic in ("pedestrians", "pedestrians_cloud", "pedestrian_markers"):
        for m in c.since(f"{NS}/{topic}", start[topic]):
            if topic == "pedestrian_markers":
                if not m.markers:
                    continue
                header = m.markers[0].header
            else:
                header = m.header
            out.setdefault(stamp_s(header), {}).setdefault(topic, []).append(m)
    return out


def test_frames_in_ascending_id_order(crowd):
    """Walkers leave (arrive at their goal) while others stay: in every frame the poses,
    points and arrows are in ascending id, index k the same walker on all three."""
    crowd.reset()
    c = crowd.c
    start = {t: c.count(f"{NS}/{t}") for t in
             ("pedestrians", "pedestrians_cloud", "pedestrian_markers")}
    stay = crowd.spawn_ids(loopers(30))
    leave = crowd.spawn_ids(json.dumps({"source": {"rect": [1, 2, 4, 8]}, "count": 30,
                                        "goal": {"rect": [6, 1, 7, 9]}}))
    assert min(leave) > max(stay)

    seen = []                  # a cloud with every leaver in it has come

    def left(m) -> bool:       # 10 of the leavers have arrived (and were removed)
        pts = set(cloud_points(m))
        if set(leave) <= pts:
            seen.append(True)
        # (a cloud sent between the two spawns holds none of the leavers: not an arrival)
        return bool(seen) and set(stay) <= pts and len(set(leave) - pts) >= 10
    c.wait_msg(f"{NS}/pedestrians_cloud", left, start["pedestrians_cloud"],
               what="10 walkers arriving while 30 stay")
    frames = frames_by_stamp(c, start)
    checked = 0
    for t, f in sorted(frames.items()):
        for cloud in f.get("pedestrians_cloud", []):
            ids = cloud_points_ordered(cloud)[0]
            assert (np.diff(ids) > 0).all(), f"cloud at {t}: ids not ascending {list(ids)}"
        if any(len(f.get(k, [])) != 1 for k in ("pedestrians", "pedestrians_cloud")):
            continue           # (a stamp sent twice, or a frame not received: not paired)
        ids, xy_cloud = cloud_points_ordered(f["pedestrians_cloud"][0])
        xy = np.array([[p.position.x, p.position.y] for p in f["pedestrians"][0].poses])
        assert xy.reshape(-1, 2).shape == (len(ids), 2), (t, xy.shape, list(ids))
        assert np.allclose(xy.reshape(-1, 2), xy_cloud, atol=1e-4), t       # float32 cloud
        if len(f.get("pedestrian_markers", [])) == 1:
            add = [k for k in f["pedestrian_markers"][0].markers if k.action == Marker.ADD]
            assert [k.id for k in add] == list(ids), t
            assert np.allclose([[k.pose.position.x, k.pose.position.y] for k in add],
                               xy_cloud, atol=1e-4), t
        checked += 1
    # the leavers' removals happened inside the frames checked (20 Hz, 1-3 s of walking)
    assert checked >= 20


def test_markers_live_a_few_periods_and_are_refreshed_while_paused(crowd):
    """An arrow expires a few publish periods (wall time, as RViz counts) after it was
    sent, so a crashed node's crowd vanishes; a paused node sends them again."""
    crowd.reset()
    c = crowd.c
    ids = crowd.spawn_ids(loopers(3))
    topic = f"{NS}/pedestrian_markers"
    m = c.wait_msg(topic, lambda m: {k.id for k in m.markers if k.action == Marker.ADD}
                   == set(ids), c.count(topic), what="the arrows of the spawned walkers")
    life = [k.lifetime.sec + 1e-9 * k.lifetime.nanosec for k in m.markers
            if k.action == Marker.ADD]
    # 20 Hz at real time: five periods are 0.25 s, the floor (publishing.py); at most
    # a second (the node measured a slower real-time factor than requested)
    assert all(0.25 - 1e-6 <= x <= 1.0 for x in life), life
    crowd.pause(True)
    try:
        k0, p0 = c.count(topic), c.count(f"{NS}/pedestrians")
        n0 = c.count(CLOCK)
        # the paused clock goes out at publish_rate per wall second: 40 ticks are 2 s
        c.wait(lambda: c.count(CLOCK) >= n0 + 40, what="2 s of paused /clock")
        with c.cond:
            arrivals = [t for t, _ in c.msgs[topic][k0:]]
        assert c.count(f"{NS}/pedestrians") <= p0 + 1           # no new frames ...
        # ... but the arrows again before they expire: every half lifetime, 2 s / 0.125 s
        # = 16, at least a quarter of them on a loaded machine
        assert len(arrivals) >= 4
        assert np.diff(arrivals).max() < 1.0
    finally:
        crowd.pause(False)


def test_diagnostics_on_the_absolute_topic_count_walkers_lost_at_the_bounds(crowd):
    """/diagnostics is absolute (the node is in /crowd): walkers, real-time factor, step
    and frame times; walkers that walk out of the world are counted and logged."""
    crowd.reset()
    ids = crowd.spawn_ids(loopers(5))
    crowd.status(lambda s, v: v["walkers"] == "5", what="a status with the 5 walkers")
    # the next one measures a whole window with them (none paused)
    s = crowd.status(lambda s, v: v["walkers"] == "5", what="a second status")
    v = values_of(s)
    assert s.hardware_id == "ped_sim_ros" and s.name == "crowd/ped_sim: simulation"
    for key in ("real_time_factor_achieved", "step_ms", "step_ms_max", "publish_ms",
                "removed_at_bounds", "refused_requests", "sim_time_s"):
        assert key in v, key
    assert 0.5 < float(v["real_time_factor_achieved"]) < 1.5         # rtf 1, tiny crowd
    lost0 = int(v["removed_at_bounds"])
    refused0 = int(v["refused_requests"])
    # five walkers heading east out of the world (no wall at x = 20): removed 5 m past it
    out = crowd.spawn_ids(json.dumps({"source": {"rect": [17, 3, 19, 7]}, "count": 5,
                                      "direction": [1, 0], "v0": 1.3}))
    assert len(out) == 5 and not set(out) & set(ids)
    r, = crowd.spawn([25.0, 5.0, 5.0, 5.0])                              # refused
    assert not r.successful
    s = crowd.status(lambda s, v: int(v["removed_at_bounds"]) >= lost0 + 5,
                     what="the walkers removed at the bounds in a status")
    v = values_of(s)
    assert int(v["removed_at_bounds"]) == lost0 + 5
    assert int(v["refused_requests"]) >= refused0 + 1
    assert wait_log(crowd.log_path, "walked more than 5 m past the world's bounds")
    lost_in_a_status = crowd.status(lambda s, v: int(v["removed_at_bounds_recent"]) > 0,
                                    start=0)
    assert lost_in_a_status.level == DiagnosticStatus.WARN
    assert "removed at the world's bounds" in lost_in_a_status.message


# --------------------------------------------------------------------------- requests
def test_spawn_that_cannot_fit_is_refused_and_the_node_keeps_serving(crowd):
    """150,000 walkers into 20 m x 10 m (5.4 /m^2 of it: ~1,000) are refused with the
    reason at once; the node publishes on and serves the next request."""
    crowd.reset()
    c = crowd.c
    r, = crowd.spawn(json.dumps({"source": {"rect": [0, 0, 20, 10]}, "count": 150_000,
                                 "goal": [18, 5]}))
    assert not r.successful and "cannot fit the source's free area" in r.reason, r.reason[:300]
    assert "at most 5.4 walkers per m^2" in r.reason
    i = c.count(f"{NS}/pedestrians")
    c.wait(lambda: c.count(f"{NS}/pedestrians") >= i + 5, what="frames after the refusal")
    assert len(crowd.spawn_ids(json.dumps({"source": {"rect": [1, 1, 5, 9]}, "count": 100,
                                           "goal": [18, 5]}))) == 100


def test_max_walkers_bounded_by_the_memory_budget(crowd):
    """max_walkers cannot be raised past what the budget holds (1 GiB here): the range
    is in the descriptor, the refusal names the bound."""
    bound = limits.max_walkers_for(BUDGET)
    d = crowd.c.call(DescribeParameters, crowd.name("ped_sim/describe_parameters"),
                     DescribeParameters.Request(names=["max_walkers"])).descriptors[0]
    assert d.integer_range[0].to_value == bound < 10**6
    assert "memory budget" in d.description and "PED_SIM_MEMORY_BUDGET" in d.description
    r, = crowd.set_params(max_walkers=10**8)
    assert not r.successful and f"Max: {bound}" in r.reason, r.reason[:300]
    assert crowd.get_param("max_walkers").integer_value == 150_000


def test_set_map_refusals_change_nothing(crowd):
    """A grid whose world is too large, or whose memory exceeds the budget, is refused
    before anything is built: bounds, map and walls stay as they were."""
    c = crowd.c
    before = c.call(GetMap, crowd.name("get_map"), GetMap.Request()).map
    bounds0 = list(crowd.get_param("world.bounds").double_array_value)

    def grid(w, h, res):
        req = SetMap.Request()
        req.map.header.frame_id = "map"
        req.map.info.width, req.map.info.height, req.map.info.resolution = w, h, res
        req.map.info.origin.orientation.w = 1.0
        req.map.data = bytes(w * h)
        return req
    # 2 x 1 cells of 10 km: a 2e8 m^2 world (the bound is 1e8)
    assert c.call(SetMap, crowd.name("set_map"), grid(2, 1, 10_000.0)).success is False
    assert wait_log(crowd.log_path, "expected an area of at most 100000000 m^2")
    # 3000 x 3000 cells: 9e6 x 24 B = 216 MB of grid beside 150,000 walkers (525 MB) and
    # the node (400 MB) exceed the 1 GiB budget
    assert c.call(SetMap, crowd.name("set_map"), grid(3000, 3000, 0.05)).success is False
    assert wait_log(crowd.log_path, "expected at most the memory budget of 1.0 GiB")
    after = c.call(GetMap, crowd.name("get_map"), GetMap.Request()).map
    assert (after.info.width, after.info.height) == (before.info.width, before.info.height)
    assert bytes(after.data) == bytes(before.data)
    assert list(crowd.get_param("world.bounds").double_array_value) == bounds0
    # a grid that fits is taken
    ok = grid(400, 200, 0.05)
    assert c.call(SetMap, crowd.name("set_map"), ok).success
    assert list(crowd.get_param("world.bounds").double_array_value) == pytest.approx(
        [0.0, 0.0, 20.0, 10.0])     # (the resolution is a float32 on the wire)
    clear = SetMap.Request()
    clear.map.header.frame_id = "map"
    assert c.call(SetMap, crowd.name("set_map"), clear).success


# --------------------------------------------------------------------------- own nodes
def test_kernels_warmed_up_before_pacing(tmp_path):
    """The first steps after start-up are not compiles: no "cannot keep up" for one
    walker, and the largest step of the first seconds is far below a compile."""
    log = tmp_path / "sim_node.log"
    proc = start_node(log, "real_time_factor:=1.0", "clock_topic:=/warm/clock", ns="/warm")
    c = Client()
    c.subscribe(Clock, "/warm/clock")
    c.subscribe(DiagnosticArray, "/diagnostics", DEEP)
    try:
        c.wait_msg("/warm/clock", timeout=60.0, what="the first /warm/clock")
        text = log_text(log)
        assert "kernels warmed up" in text and \
            text.index("kernels warmed up") < text.index("ped_sim ready")
        req = SetParameters.Request()
        req.parameters = [pmsg([2.0, 2.0, 40.0, 40.0])]
        assert c.call(SetParameters, "/warm/spawn", req).results[0].successful
        i = c.count("/diagnostics")

        def ours(m):
            return [s for s in m.status if s.name.startswith("warm/")
                    and int(values_of(s)["steps"]) > 0]
        # three statuses with steps of the walker: 3 s of pacing, more than one window
        # of the pacing's own check (2 s)
        c.wait(lambda: sum(bool(ours(m)) for m in c.since("/diagnostics", i)) >= 3,
               what="three statuses with steps")
        for m in c.since("/diagnostics", i):
            for s in ours(m):
                # a compile or a load from numba's cache takes 50-10,000 ms
                # (core/warmup.py), a step of one walker 0.1 ms: 40 ms leaves room for
                # a loaded machine and still tells the two apart
                assert float(values_of(s)["step_ms_max"]) < 40.0, values_of(s)
                assert s.level == DiagnosticStatus.OK, s.message
        assert "cannot keep up" not in log_text(log)
    finally:
        c.close()
        interrupt(proc)


@pytest.mark.slow
def test_services_answer_while_the_largest_spawn_is_placed(tmp_path):
    """The largest request (MAX_SPAWN_PER_REQUEST walkers, in an open 1 km x 1 km
    world) is placed in one callback: another client's request waits for it, and is
    answered within the second a service may take. The other client has found the
    service before (its first call includes DDS discovery, 1.5 s under load, which is
    not the node's answer time)."""
    log = tmp_path / "sim_node.log"
    proc = start_node(log, "world.bounds:=[0.0, 0.0, 1000.0, 1000.0]", "map_resolution:=1.0",
                      "start_paused:=true", "clock_topic:=/big/clock", ns="/big",
                      budget=limits.DEFAULT_MEMORY_BUDGET)
    a, b = Client(), Client()
    try:
        b.call(Trigger, "/big/reset", Trigger.Request(), timeout=120.0)
        cheap = GetParameters.Request(names=["max_walkers"])
        b.call(GetParameters, "/big/ped_sim/get_parameters", cheap)   # discovered
        req = SetParameters.Request()
        req.parameters = [pmsg(json.dumps({"source": {"rect": [0, 0, 1000, 1000]},
                                           "count": limits.MAX_SPAWN_PER_REQUEST,
                                           "goal": {"rect": [990, 0, 1000, 1000]}}))]
        cli = a.node.create_client(SetParameters, "/big/spawn")
        assert cli.wait_for_service(timeout_sec=TIMEOUT)
        done = []
        sent = time.monotonic()
        fut = cli.call_async(req)
        fut.add_done_callback(lambda f: done.append(time.monotonic()))
        waits = []
        while not done and time.monotonic() - sent < 30.0:
            t = time.monotonic()
            b.call(GetParameters, "/big/ped_sim/get_parameters", cheap)
            waits.append(time.monotonic() - t)
        assert done, "no reply to the spawn in 30 s"
        assert waits, "no request was sent while the spawn was being placed"
        res = fut.result().results[0]
        assert res.successful and len(sv.ids_from_reason(res.reason)) == \
            limits.MAX_SPAWN_PER_REQUEST, res.reason[:300]
        # the bound: a service answers within 1 s while a large spawn is placed
        took = f"spawn answered in {done[0] - sent:.3f} s, other requests waited {waits}"
        assert max(waits) < 1.0, took
        assert done[0] - sent < 1.0, took
    finally:
        a.close()
        b.close()
        interrupt(proc)
