"""Clean shutdown (issue 11): SIGINT (Ctrl-C, what a launch system sends first) and
SIGTERM to ``sim_node``, ``scenario_node``, ``ped-sim run``, ``recorder_node`` and
``player_node``, idle or busy at 10,000 walkers: exit status 0, no traceback, within
2 s, and a recording finalised (summary present, readable by the MCAP reader).

Before the fix a busy node exited 1 with an RCLError traceback in 3 of 4 tries, and a
node stepping a huge crowd ignored SIGTERM. The busy simulation node is stopped 10
times, alternating the two signals.

Every process runs as its console script does (``python -m ...``) with its output in
a log file; waits are events (a message, a log line) with timeouts.
"""
from __future__ import annotations

import json
import signal
import sys
import time
from dataclasses import dataclass

import pytest

rclpy = pytest.importorskip("rclpy")
pytestmark = [pytest.mark.ros, pytest.mark.slow]

from rcl_interfaces.srv import SetParameters  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from ped_sim_ros.ros import mcap as ros_mcap  # noqa: E402
from node_process import NodeProcess  # noqa: E402
from test_ros_nodes import Client, pmsg  # noqa: E402

#: The issue's bound: a launch system (or a user at a terminal) waits about this long
#: after SIGINT before it escalates (SIGTERM, then SIGKILL). Not a speed measure: a
#: clean stop takes 0.1-0.6 s here, a forced one (a callback stuck in compiled code)
#: 1.3 s plus the exit (ros/watchdog.py).
STOP_WITHIN_S = 2.0
BUSY_N = 10_000
#: 10,000 walkers in 200 x 100 m: 0.5 per m², a dense but plausible crowd whose steps
#: take ~10-50 ms here, so the node is always stepping or publishing.
BUSY_WORLD = ["-p", "world.bounds:=[0.0, 0.0, 200.0, 100.0]"]
SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM}
STARTUP_S = 90.0     # a process start on the shared 2-core machine: rclpy, numba caches


def busy_spawn(n: int = BUSY_N) -> str:
    return json.dumps({"source": {"rect": [1, 1, 199, 99]}, "count": n,
                       "goals": [{"rect": [180, 40, 190, 60]}, {"rect": [10, 40, 20, 60]}],
                       "on_arrival": "loop"})


@dataclass
class Stopped:
    what: str
    rc: int
    seconds: float
    log: str

    def check(self) -> None:
        print(f"{self.what}: exit {self.rc} after {self.seconds:.2f} s")
        assert "Traceback" not in self.log, f"{self.what}:\n{self.log}"
        assert self.rc == 0, f"{self.what}: exit status {self.rc}:\n{self.log[-3000:]}"
        assert self.seconds < STOP_WITHIN_S, f"{self.what}: {self.seconds:.2f} s"


class Proc(NodeProcess):
    """A process with its output in a log file, stopped by a named signal."""

    def __init__(self, cmd: list[str], log_path, what: str):
        super().__init__(cmd, log_path, what, timeout=STARTUP_S)

    def stop(self, sig_name: str) -> Stopped:
        t0 = time.monotonic()
        rc, killed = self.signal(SIGNALS[sig_name], 30.0)
        seconds = time.monotonic() - t0
        if killed:
            pytest.fail(f"{self.what}: still running 30 s after {sig_name}:\n{self.log()}")
        return Stopped(f"{self.what} ({sig_name})", rc, seconds, self.log())


def module(name: str, *ros_args: str) -> list[str]:
    return [sys.executable, "-m", name, "--ros-args", *ros_args]


@pytest.fixture(scope="module")
def client():
    c = Client()
    c.subscribe(PointCloud2, "/busy/pedestrians_cloud")
    c.subscribe(PointCloud2, "/run_busy/pedestrians_cloud")
    yield c
    c.close()


def wait_busy(c: Client, topic: str, n: int = BUSY_N, frames: int = 5) -> None:
    """Until ``frames`` frames with ``n`` walkers have come on ``topic``: the crowd is in
    and the node is stepping it."""
    k = c.count(topic)

    def crowded() -> bool:
        return sum(1 for m in c.since(topic, k) if m.width >= n) >= frames
    c.wait(crowded, timeout=STARTUP_S, what=f"{frames} frames of {n} walkers on {topic}")


def start_busy_sim(c: Client, log_path) -> Proc:
    sim = Proc(module("ped_sim_ros.ros.sim_node", "-r", "__ns:=/busy",
                      "-p", "clock_topic:=/busy/clock", *BUSY_WORLD), log_path, "sim_node")
    try:
        sim.wait_log("ped_sim ready")
        req = SetParameters.Request()
        req.parameters = [pmsg(busy_spawn(), "crowd")]
        res = c.call(SetParameters, "/busy/spawn", req, timeout=STARTUP_S).results
        assert res[0].successful, res[0].reason
        wait_busy(c, "/busy/pedestrians_cloud")
    except BaseException:
        sim.kill()
        raise
    return sim


# --------------------------------------------------------------------------- sim_node
def test_busy_sim_node_stops_cleanly_ten_times_in_a_row(client, tmp_path):
    """10,000 walkers, stepped in real time and published to a subscriber; then the
    signal. 10 times, SIGINT and SIGTERM in turn."""
    results = []
    for i in range(10):
        sim = start_busy_sim(client, tmp_path / f"sim_{i}.log")
        results.append(sim.stop("SIGINT" if i % 2 == 0 else "SIGTERM"))
    print("busy sim_node:", [(r.what, r.rc, round(r.seconds, 2)) for r in results])
    for r in results:
        r.check()


def test_idle_sim_node_stops_cleanly(tmp_path):
    for sig in SIGNALS:
        sim = Proc(module("ped_sim_ros.ros.sim_node", "-r", "__ns:=/idle",
                          "-p", "clock_topic:=/idle/clock"), tmp_path / f"{sig}.log",
                   "idle sim_node")
        sim.wait_log("ped_sim ready")
        sim.stop(sig).check()


# --------------------------------------------------------------------------- scenario_node
BUSY_SCENARIO = """
name: busy
seed: 2
world:
  bounds: [0, 0, 200, 100]
flows:
  - name: crowd
    source: {rect: [1, 1, 199, 99]}
    goals: [{rect: [180, 40, 190, 60]}, {rect: [10, 40, 20, 60]}]
    on_arrival: loop
    initial: %d
    rate: 2.0
ros: {publish_markers: false}
"""

IDLE_SCENARIO = """
name: idle
world:
  bounds: [0, 0, 20, 10]
flows:
  - name: later
    source: {rect: [1, 1, 3, 9]}
    goals: [{rect: [17, 1, 19, 9]}]
    rate: 1.0
    start: 400000        # no walker comes in while the test runs (limit: 500000 s)
"""


def test_scenario_node_stops_cleanly_idle_and_busy(client, tmp_path):
    busy = tmp_path / "busy.yaml"
    busy.write_text(BUSY_SCENARIO % BUSY_N)
    # idle: waiting for a simulation that is not there
    for sig in SIGNALS:
        scen = Proc(module("ped_sim_ros.ros.scenario_node", "-r", "__ns:=/nobody",
                           "-p", f"scenario_file:={busy}"), tmp_path / f"idle_{sig}.log",
                    "idle scenario_node")
        scen.wait_log("waiting for the simulation's services")
        scen.stop(sig).check()
    # busy: it has placed 10,000 walkers in the busy simulation and runs its flow
    sim = start_busy_sim(client, tmp_path / "sim.log")
    try:
        for sig in SIGNALS:
            scen = Proc(module("ped_sim_ros.ros.scenario_node", "-r", "__ns:=/busy",
                               "-p", "clock_topic:=/busy/clock",
                               "-p", f"scenario_file:={busy}"), tmp_path / f"busy_{sig}.log",
                        "busy scenario_node")
            scen.wait_log(f"running: {BUSY_N} walkers placed")
            wait_busy(client, "/busy/pedestrians_cloud", frames=3)
            scen.stop(sig).check()
    finally:
        sim.stop("SIGINT").check()


# --------------------------------------------------------------------------- ped-sim run
def ped_sim_run(scenario, log_path, what, *more) -> Proc:
    return Proc([sys.executable, "-m", "ped_sim_ros.cli", "run", str(scenario), *more],
                log_path, what)


def test_ped_sim_run_stops_cleanly_idle_and_busy_with_its_recording(client, tmp_path):
    """No duration in the file and none given: it runs until the signal; then the
    recording is finalised, the summary printed, exit 0."""
    idle = tmp_path / "idle.yaml"
    idle.write_text(IDLE_SCENARIO)
    busy = tmp_path / "busy.yaml"
    busy.write_text(BUSY_SCENARIO % BUSY_N)
    for state, path in (("idle", idle), ("busy", busy)):
        for sig in SIGNALS:
            rec = tmp_path / f"{state}_{sig}.mcap"
            run = ped_sim_run(path, tmp_path / f"{state}_{sig}.log", f"{state} ped-sim run",
                              "--record", str(rec), "--ros-args", "-r", "__ns:=/run_busy",
                              "-p", "clock_topic:=/run_busy/clock")
            run.wait_log("running: ")
            if state == "busy":
                wait_busy(client, "/run_busy/pedestrians_cloud", frames=3)
            r = run.stop(sig)
            r.check()
            assert f"stopped_by: {sig}" in r.log
            info = ros_mcap.read_info(rec)
            assert info["complete"], info["problem"]             # summary and footer
            counts = {t: row["count"] for t, row in info["topics"].items()}
            assert counts["/run_busy/clock"] > 0 and counts["/run_busy/pedestrians"] > 0
            if state == "busy":
                last = list(ros_mcap.iter_messages(str(rec),
                                                   topics=["/run_busy/pedestrians_cloud"]))
                assert len(last) >= 3


# --------------------------------------------------------------------------- recorder, player
@pytest.fixture(scope="module")
def busy_sim(client, tmp_path_factory):
    sim = start_busy_sim(client, tmp_path_factory.mktemp("busy") / "sim.log")
    yield sim
    sim.stop("SIGINT").check()


def record_busy(client, path, log_path, sig) -> Stopped:
    rec = Proc(module("ped_sim_ros.ros.recorder", "-p", f"output:={path}",
                      "-p", "topics:=['/busy/clock', '/busy/pedestrians', "
                      "'/busy/pedestrians_cloud', '/busy/pedestrian_markers', '/busy/map']",
                      "-p", "discovery_period:=0.1"), log_path, "busy recorder_node")
    rec.wait_log("recording /busy/pedestrian_markers")
    wait_busy(client, "/busy/pedestrians_cloud", frames=20)   # ~1 s of 10,000 walkers
    return rec.stop(sig)


@pytest.fixture(scope="module")
def busy_recording(client, busy_sim, tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "busy.mcap"
    r = record_busy(client, path, path.with_suffix(".log"), "SIGINT")
    return path, r


def check_recording(path) -> dict:
    info = ros_mcap.read_info(path)
    assert info["complete"], info["problem"]
    counts = {t: row["count"] for t, row in info["topics"].items()}
    assert counts["/busy/pedestrians_cloud"] >= 10 and counts["/busy/map"] >= 1
    return counts


def test_recorder_stops_cleanly_idle_and_busy_and_finalises(client, busy_sim,
                                                            busy_recording, tmp_path):
    path, r = busy_recording
    r.check()
    check_recording(path)
    r = record_busy(client, tmp_path / "busy_term.mcap", tmp_path / "busy_term.log",
                    "SIGTERM")
    r.check()
    check_recording(tmp_path / "busy_term.mcap")
    for sig in SIGNALS:        # idle: a topic nobody publishes
        out = tmp_path / f"idle_{sig}.mcap"
        rec = Proc(module("ped_sim_ros.ros.recorder", "-p", f"output:={out}",
                          "-p", "topics:=['/nobody_publishes_this']"),
                   tmp_path / f"idle_{sig}.log", "idle recorder_node")
        rec.wait_log("recording to")
        rec.stop(sig).check()
        info = ros_mcap.read_info(out)
        assert info["complete"] and info["message_count"] == 0


def wait_node(c: Client, name: str, timeout: float = STARTUP_S) -> None:
    deadline = time.monotonic() + timeout
    while name not in c.node.get_node_names():
        if time.monotonic() > deadline:
            pytest.fail(f"node {name} did not appear within {timeout} s")
        time.sleep(0.05)   # polling the ROS graph for an event, with a deadline


def test_player_stops_cleanly_idle_and_busy(client, busy_recording, tmp_path):
    path, _ = busy_recording
    client.subscribe(PointCloud2, "/replayed/pedestrians_cloud")
    for sig in SIGNALS:
        # idle: waiting out its start delay
        play = Proc(module("ped_sim_ros.ros.player", "-p", f"file:={path}",
                           "-p", "delay:=60.0", "-r", f"__node:=idle_player_{sig.lower()}"),
                    tmp_path / f"idle_{sig}.log", "idle player_node")
        wait_node(client, f"idle_player_{sig.lower()}")
        play.stop(sig).check()
        # busy: republishing 10,000-walker frames (looped, so it is mid-file), the cloud
        # remapped away from the live simulation's
        play = Proc(module("ped_sim_ros.ros.player", "-p", f"file:={path}",
                           "-p", "loop:=true",
                           "-r", "/busy/pedestrians_cloud:=/replayed/pedestrians_cloud"),
                    tmp_path / f"busy_{sig}.log", "busy player_node")
        wait_busy(client, "/replayed/pedestrians_cloud", frames=5)
        play.stop(sig).check()


# --------------------------------------------------------------------------- long callbacks
def test_sim_node_in_a_long_step_stops_within_2_s(client, tmp_path):
    """80,000 walkers at 2 per m² with the largest interaction cutoff (20 m): one step
    is one numba call over ~2e8 pairs (1.5 s unloaded, 5-10 s on the shared machine),
    holding the GIL, so neither the stop flag nor Python can stop it before it returns;
    the Deadline (ros/watchdog.py) ends the process in time."""
    n = 80_000
    sim = Proc(module("ped_sim_ros.ros.sim_node", "-r", "__ns:=/busy",
                      "-p", "clock_topic:=/busy/clock", "-p", "social_force.cutoff:=20.0",
                      "-p", "world.bounds:=[0.0, 0.0, 200.0, 200.0]"),
               tmp_path / "sim.log", "sim_node in a long step")
    topic = "/busy/pedestrians_cloud"
    try:
        sim.wait_log("ped_sim ready")
        req = SetParameters.Request()
        req.parameters = [pmsg(json.dumps({
            "source": {"rect": [1, 1, 199, 199]}, "count": n, "on_arrival": "loop",
            "goals": [{"rect": [20, 90, 30, 110]}, {"rect": [170, 90, 180, 110]}]}), "dense")]
        res = client.call(SetParameters, "/busy/spawn", req, timeout=STARTUP_S).results
        assert res[0].successful, res[0].reason
        # one frame per step (far behind real time, every tick is one step): two
        # frames measure a step; the signal goes half a step after the next frame, in
        # the middle of a step (timing the stimulus, not waiting for a result)
        k = client.count(topic)
        client.wait(lambda: sum(m.width >= n for m in client.since(topic, k)) >= 2,
                    timeout=4 * STARTUP_S, what=f"two frames of {n} walkers")
        arrived = [t for t, m in client.msgs[topic][k:] if m.width >= n]
        step_s = arrived[1] - arrived[0]
        time.sleep(0.5 * step_s)
    except BaseException:
        sim.kill()
        raise
    r = sim.stop("SIGTERM")
    forced = "still busy in a callback" in r.log
    print(f"long step: {step_s:.2f} s per step, forced exit {forced}")
    r.check()
    if 0.5 * step_s > STOP_WITHIN_S + 0.5:
        assert forced, r.log      # the step could not have ended in time by itself


STUCK_NODE = """
import sys, time
from rclpy.node import Node
from ped_sim_ros.ros import context

class Stuck(Node):
    def __init__(self):
        super().__init__("stuck")
        self.create_timer(0.1, self.tick)

    def tick(self):
        print("in the callback", flush=True)
        time.sleep(60)          # a callback that does not come back (Python code)

sys.exit(context.main("stuck", Stuck, process=True))
"""


def test_a_node_stuck_in_a_python_callback_stops_within_2_s(tmp_path):
    """The grace (ros/context.py): a callback still running 0.8 s after the signal is
    interrupted, and the node shuts down in order."""
    script = tmp_path / "stuck.py"
    script.write_text(STUCK_NODE)
    for sig in SIGNALS:
        proc = Proc([sys.executable, str(script), "--ros-args", "-r", "__ns:=/stuck"],
                    tmp_path / f"{sig}.log", "stuck node")
        proc.wait_log("in the callback")
        r = proc.stop(sig)
        r.check()
        assert r.seconds >= 0.7          # it waited for the callback first (GRACE_S)
