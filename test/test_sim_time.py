"""Sim time as a Nav2 stack uses it, over real DDS on loopback (issue 11, "Sim time").

Every node of a Nav2 launch runs with ``use_sim_time:=true``; the simulation node is
the clock's source, so it must step and publish exactly as without it (its timers run
on the steady clock), at start or when the parameter is set at run time. ``/clock`` is
absolute whatever the namespace (a ``use_sim_time`` node listens on ``/clock``), and
``clock_topic`` moves it. The scenario node with ``use_sim_time:=true`` comes up
against a paused simulation (whose clock does not advance), runs its flows at their
sim-time rates, freezes them while the simulation is paused and stops them at the
scenario's duration.

The nodes run as their console scripts do (``python -m ...``), as subprocesses whose
log goes to a file; every wait is an event (a message, a reply, a log line) with a
timeout.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from rcl_interfaces.srv import SetParameters  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402
from std_srvs.srv import SetBool  # noqa: E402

from node_process import NodeProcess, node_env  # noqa: E402
from test_ros_nodes import (TIMEOUT, Client, cloud_points, pmsg,  # noqa: E402
                            stamp_s, tsec)

NS = "/crowd"                 # the namespace of the simulation under test (use_sim_time)
OTHER_CLOCK = "/sim2_clock"  # clock_topic of the second simulation (set at run time)
WORLD = ["-p", "world.bounds:=[0.0, 0.0, 30.0, 10.0]",
         "-p", 'world.walls:=["0,0 30,0", "0,10 30,10"]']


class Proc(NodeProcess):
    """A node's process, ``python -m module --ros-args args``, with its log in a file."""

    def __init__(self, module: str, args: list[str], log_path):
        super().__init__([sys.executable, "-m", module, "--ros-args", *args], log_path,
                         module, timeout=TIMEOUT)

    def stop(self) -> None:
        self.signal(signal.SIGINT, 10.0)          # as Ctrl-C; killed after 10 s


def clocks(c: Client, topic: str, start: int = 0) -> list[float]:
    return [tsec(m.clock) for m in c.since(topic, start)]


def wait_clock_advance(c: Client, topic: str, seconds: float, what: str) -> list[float]:
    """Wait until the clock on ``topic`` has advanced ``seconds`` past its current value;
    the clock values received meanwhile."""
    k = c.count(topic)
    c.wait(lambda: c.count(topic) > k, what=f"{what}: a message on {topic}")
    t0 = tsec(c.msgs[topic][k][1].clock)
    c.wait(lambda: tsec(c.msgs[topic][-1][1].clock) >= t0 + seconds,
           what=f"{what}: {topic} advancing {seconds} s")
    return clocks(c, topic, k)


@pytest.fixture(scope="module")
def client():
    c = Client()
    c.subscribe(Clock, "/clock")
    c.subscribe(Clock, OTHER_CLOCK)
    c.subscribe(Clock, f"{NS}/clock")
    c.subscribe(PointCloud2, f"{NS}/pedestrians_cloud")
    yield c
    c.close()


@pytest.fixture(scope="module")
def sim_time_sim(client, tmp_path_factory):
    """A simulation node as a Nav2 launch starts it: use_sim_time true from the start,
    in a namespace, real time; started paused, as ``ped-sim run`` starts it."""
    proc = Proc("ped_sim_ros.ros.sim_node", [
        "-r", f"__ns:={NS}", "-p", "use_sim_time:=true", "-p", "real_time_factor:=1.0",
        "-p", "start_paused:=true", *WORLD], tmp_path_factory.mktemp("simtime") / "sim.log")
    try:
        proc.wait_log("ped_sim ready", timeout=60.0)
        yield proc
    finally:
        proc.stop()


def test_use_sim_time_at_start_publishes_clock_and_crowd_on_absolute_clock(client,
                                                                          sim_time_sim):
    c = client
    # paused: /clock still goes out (frozen) even though this node's ROS clock is the
    # /clock it publishes itself
    c.wait(lambda: c.count("/clock") >= 5, what="/clock of a paused use_sim_time node")
    r = c.call(SetBool, f"{NS}/pause", SetBool.Request(data=False))
    assert r.success
    wall0 = time.monotonic()
    got = wait_clock_advance(c, "/clock", 3.0, "use_sim_time:=true at start")
    wall = time.monotonic() - wall0
    assert all(b >= a for a, b in zip(got, got[1:]))          # never backwards
    # real_time_factor 1: 3 s of sim time take about 3 s of wall time (the 2-core
    # machine is shared: 40 % either way, still far from 0 or from as-fast-as-possible)
    assert 3.0 / 1.4 <= wall <= 3.0 * 1.4 + 1.0, wall
    # the clock is on the absolute /clock, not in the node's namespace
    assert c.node.count_publishers("/clock") >= 1
    assert c.node.count_publishers(f"{NS}/clock") == 0 and c.count(f"{NS}/clock") == 0
    # ... and the crowd goes out, stamped with that clock
    req = SetParameters.Request()
    req.parameters = [pmsg(json.dumps({"source": {"rect": [1, 2, 4, 8]}, "count": 3,
                                       "goals": [{"rect": [26, 4, 28, 6]}]}), "w")]
    res = c.call(SetParameters, f"{NS}/spawn", req).results
    assert res[0].successful, res[0].reason
    k = c.count(f"{NS}/pedestrians_cloud")
    c.wait(lambda: c.count(f"{NS}/pedestrians_cloud") >= k + 10, what="10 crowd frames")
    frames = c.since(f"{NS}/pedestrians_cloud", k)
    assert any(len(cloud_points(m)) == 3 for m in frames)
    stamps = [stamp_s(m.header) for m in frames]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert stamps[-1] <= tsec(c.msgs["/clock"][-1][1].clock) + 1e-9


def test_use_sim_time_set_at_run_time_and_clock_topic(client, tmp_path):
    """A second simulation beside the first: its clock on ``clock_topic`` (so the two
    do not mix on /clock), use_sim_time switched on and off while it runs."""
    c = client
    proc = Proc("ped_sim_ros.ros.sim_node", [
        "-r", "__ns:=/other", "-r", "__node:=other_sim", "-p", f"clock_topic:={OTHER_CLOCK}",
        "-p", "real_time_factor:=2.0", *WORLD], tmp_path / "other.log")
    try:
        proc.wait_log("ped_sim ready", timeout=60.0)
        wait_clock_advance(c, OTHER_CLOCK, 1.0, "use_sim_time false")
        assert c.node.count_publishers("/other/clock") == 0
        for value in (True, False, True):
            req = SetParameters.Request()
            req.parameters = [pmsg(value, "use_sim_time")]
            r = c.call(SetParameters, "/other/other_sim/set_parameters", req).results
            assert r[0].successful, r[0].reason
            got = wait_clock_advance(c, OTHER_CLOCK, 2.0, f"use_sim_time set to {value}")
            assert all(b >= a for a, b in zip(got, got[1:]))
    finally:
        proc.stop()
    assert proc.p.returncode == 0, proc.log()


def test_bad_clock_topic_is_one_line_and_exit_2():
    out = subprocess.run([sys.executable, "-m", "ped_sim_ros.ros.sim_node", "--ros-args",
                          "-p", "clock_topic:=no spaces allowed"], capture_output=True,
                         text=True, env=node_env(), timeout=120)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "Traceback" not in out.stdout + out.stderr
    line, = [ln for ln in out.stdout.splitlines() if ln.startswith("sim_node:")]
    assert "clock_topic" in line and "expected a ROS topic name" in line


# --------------------------------------------------------------------------- scenario
FLOWS = """
name: sim_time_flows
seed: 5
duration: 10
world:
  bounds: [0, 0, 30, 10]
  walls: [[[0, 0], [30, 0]], [[0, 10], [30, 10]]]
flows:
  - name: regular
    source: {rect: [0.5, 1, 3, 9]}
    goals: [{rect: [27, 1, 29.5, 9]}]
    rate: 2.0
    process: regular
ros: {real_time_factor: 4.0}
"""


def test_scenario_node_with_use_sim_time_follows_sim_time_and_its_duration(
        client, sim_time_sim, tmp_path):
    """Against the paused simulation: comes up (its wait timer is steady), places the
    crowd; arrivals follow sim time (2/s, regular), none while paused, none after the
    scenario's 10 s."""
    c = client
    r = c.call(SetBool, f"{NS}/pause", SetBool.Request(data=True))
    assert r.success
    path = tmp_path / "flows.yaml"
    path.write_text(FLOWS)
    old = max([max(cloud_points(m), default=-1) for m in c.since(f"{NS}/pedestrians_cloud", 0)],
              default=-1)                      # ids are never reused: newer are the scenario's
    proc = Proc("ped_sim_ros.ros.scenario_node", [
        "-r", f"__ns:={NS}", "-p", "use_sim_time:=true", "-p", f"scenario_file:={path}"],
        tmp_path / "scenario.log")
    try:
        proc.wait_log("running: 0 walkers placed", timeout=60.0)
        first = {}                              # id -> sim time first seen
        seen = {"n": 0}

        def collect():
            msgs = c.msgs[f"{NS}/pedestrians_cloud"]
            for _, m in msgs[seen["n"]:]:
                t = stamp_s(m.header)
                for wid in cloud_points(m):
                    if wid > old:
                        first.setdefault(wid, t)
            seen["n"] = len(msgs)
            return first

        # every frame counts, from the first: older walkers are told apart by their ids
        # (the arrival due at t0 could reach us before "running" was read from the log)
        c.wait(lambda: len(collect()) >= 6, what="the first arrivals")
        # pause mid-run for about a second of wall time (20 frozen /clock messages at
        # publish_rate 20 per wall second): the flows must not spawn meanwhile
        r = c.call(SetBool, f"{NS}/pause", SetBool.Request(data=True))
        assert r.success
        k = c.count("/clock")
        c.wait(lambda: c.count("/clock") >= k + 22, what="/clock while paused")
        frozen = clocks(c, "/clock", k + 2)     # after the reply is out, the clock stands
        assert max(frozen) - min(frozen) < 1e-9
        during = set(collect())
        c.wait(lambda: c.count("/clock") >= k + 42, what="more /clock while paused")
        assert set(collect()) == during          # nothing arrived during the pause
        r = c.call(SetBool, f"{NS}/pause", SetBool.Request(data=False))
        assert r.success
        proc.wait_log("finished: duration 10 s reached", timeout=60.0)
        t_end = tsec(c.msgs["/clock"][-1][1].clock)
        # the last request (due at the duration itself) goes out with the end: wait for
        # its walker, or 8 s of sim time; then 4 s of sim time more, in which none may come
        c.wait(lambda: len(collect()) >= 21
               or tsec(c.msgs["/clock"][-1][1].clock) >= t_end + 8.0,
               what="the last arrival or 8 s of sim time after the scenario's end")
        t_last = tsec(c.msgs["/clock"][-1][1].clock)
        c.wait(lambda: tsec(c.msgs["/clock"][-1][1].clock) >= t_last + 4.0,
               what="4 s of sim time after the last arrival")
        collect()
    finally:
        proc.stop()
    assert proc.p.returncode == 0
    assert "flows stopped after 21 walkers requested" in proc.log()
    times = np.array(sorted(first.values()))
    # regular 2/s from the moment the crowd was placed: arrivals due at t0 + 0, 0.5,
    # ..., 10 s (21, the last at the duration itself), none after
    assert len(times) == 21, times
    # each is seen in the first frame after the simulation served its spawn: late by the
    # request's round trip, never early. Taking the least late as on time, none is
    # more than 1 s of sim time late (250 ms of wall time at 4x on the shared 2-core
    # machine); a flow paced by wall time would be seconds off after the pause
    late = times - 0.5 * np.arange(21)
    late -= late.min()
    assert late.max() <= 1.0, np.round(late, 3)
    assert np.median(np.diff(times)) == pytest.approx(0.5, abs=0.051)   # one frame
    assert "refused" not in proc.log().split("running: 0 walkers placed, 0 refused")[1]
