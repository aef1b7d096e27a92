"""Recorder and player over real DDS on loopback (conftest: LOCALHOST, own domain).

A test node publishes PoseArray and Clock streams and a latched OccupancyGrid; the
recorder runs as a subprocess and is stopped by SIGINT, SIGTERM or SIGKILL; the file
is read back; the player republishes it to subscribers. Waits are events or polling
loops with deadlines, never fixed sleeps.
"""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import time
from types import SimpleNamespace

import pytest

rclpy = pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from geometry_msgs.msg import Point, Pose, PoseArray  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from node_process import discovery_range_seen  # noqa: E402
from ped_sim_ros.ros import mcap as ros_mcap  # noqa: E402
from ped_sim_ros.ros.player import PlayerNode  # noqa: E402

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DEEP = QoSProfile(depth=500)                    # holds a whole test stream: nothing dropped
N = 40
MAX_CHUNK = 0.5                                 # recorder's max_chunk_duration (s)
_ids = itertools.count()


def quiet(_text):
    pass


def wait_for(pred, timeout, what):
    """Poll ``pred`` every 20 ms until true; fail naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


@pytest.fixture(scope="module")
def ros():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f"record_replay_test_{os.getpid()}", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield SimpleNamespace(ctx=ctx, node=node, executor=executor)
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    thread.join(timeout=5)


def grid() -> OccupancyGrid:
    m = OccupancyGrid()
    m.header.frame_id = "map"
    m.info.resolution = 0.5
    m.info.width, m.info.height = 3, 2
    m.info.origin.orientation.w = 1.0
    m.data = [0, 100, -1, 0, 42, 100]
    return m


def peds(i: int) -> PoseArray:
    m = PoseArray()
    m.header.frame_id = "map"
    m.header.stamp.sec = i
    m.poses = [Pose(position=Point(x=0.5 * i, y=-float(i), z=0.0)) for _ in range(3)]
    return m


def clk(i: int) -> Clock:
    m = Clock()
    m.clock.sec, m.clock.nanosec = i // 10, (i % 10) * 100_000_000
    return m


class Feed:
    """Publishers of one test: ``<prefix>/map`` (latched, published at once),
    ``<prefix>/pedestrians`` and a clock topic."""

    def __init__(self, node, clock_topic=None):
        self.node = node
        self.prefix = f"/rr{next(_ids)}_{os.getpid()}"
        self.topics = {"map": f"{self.prefix}/map", "peds": f"{self.prefix}/pedestrians",
                       "clock": clock_topic or f"{self.prefix}/clock"}
        self.map_pub = node.create_publisher(OccupancyGrid, self.topics["map"], LATCHED)
        self.ped_pub = node.create_publisher(PoseArray, self.topics["peds"], DEEP)
        self.clock_pub = node.create_publisher(Clock, self.topics["clock"], DEEP)
        self.map = grid()
        self.map_pub.publish(self.map)       # before the recorder exists: latched
        self.sent = 0
        self.sent_at: list[float] = []

    def publish(self, i: int) -> None:
        self.ped_pub.publish(peds(i))
        self.clock_pub.publish(clk(i))
        self.sent_at.append(time.monotonic())
        self.sent = i + 1

    def matched(self) -> bool:
        return all(p.get_subscription_count() >= 1
                   for p in (self.map_pub, self.ped_pub, self.clock_pub))

    def destroy(self) -> None:
        for p in (self.map_pub, self.ped_pub, self.clock_pub):
            self.node.destroy_publisher(p)


def start_recorder(path, feed: Feed) -> subprocess.Popen:
    topics = ", ".join(feed.topics.values())
    cmd = [sys.executable, "-m", "ped_sim_ros.ros.recorder", "--ros-args",
           "-p", f"output:={path}", "-p", f"topics:=[{topics}]",
           "-p", f"max_chunk_duration:={MAX_CHUNK}", "-p", "discovery_period:=0.1"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def file_count(path) -> int:
    if not os.path.exists(path) or os.path.getsize(path) < 30:
        return 0
    return sum(1 for _ in ros_mcap.iter_messages(path, on_problem=quiet))


def stop(proc: subprocess.Popen, sig) -> tuple[int, str]:
    proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"process did not exit after signal {sig}:\n{out}")
    return proc.returncode, out


def record(ros, tmp_path, sig, clock_topic=None):
    """Record N messages per stream plus the latched map, stop with ``sig``."""
    feed = Feed(ros.node, clock_topic)
    path = str(tmp_path / f"rec_{feed.prefix.strip('/')}.mcap")
    proc = start_recorder(path, feed)
    try:
        wait_for(feed.matched, 30, "the recorder to subscribe to all three topics")
        pace = threading.Event()                  # never set: wait() paces at 100 Hz
        for i in range(N):
            feed.publish(i)
            pace.wait(0.01)
        # Everything is on disk (chunks close within MAX_CHUNK) before the signal.
        wait_for(lambda: file_count(path) == 2 * N + 1, 20, "all messages in the file")
        rc, out = stop(proc, sig)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        feed.destroy()
    return SimpleNamespace(path=path, feed=feed, rc=rc, out=out)


def check_file(rec):
    info = ros_mcap.read_info(rec.path)
    assert info["complete"], info["problem"]
    t = rec.feed.topics
    counts = {k: info["topics"][v]["count"] for k, v in t.items()}
    assert counts == {"map": 1, "peds": N, "clock": N}
    assert info["topics"][t["map"]]["type"] == "nav_msgs/msg/OccupancyGrid"
    # Offered QoS recorded as discovered: the map publisher was transient local.
    assert ros_mcap.qos_from_yaml(info["topics"][t["map"]]["qos"]).durability == \
        DurabilityPolicy.TRANSIENT_LOCAL
    got = {k: [] for k in t}
    inverse = {v: k for k, v in t.items()}
    for m in ros_mcap.iter_messages(rec.path):
        got[inverse[m.topic]].append(m)
    types = {"map": OccupancyGrid, "peds": PoseArray, "clock": Clock}
    decoded = {k: [deserialize_message(m.data, types[k]) for m in v] for k, v in got.items()}
    assert decoded["map"] == [rec.feed.map]
    assert decoded["peds"] == [peds(i) for i in range(N)]           # in order
    assert decoded["clock"] == [clk(i) for i in range(N)]
    logs = [m.log_time_ns for m in got["peds"]]
    assert logs == sorted(logs)


@pytest.fixture(scope="module")
def sigint_recording(ros, tmp_path_factory):
    # The real /clock topic: the replay test checks that the player replays it.
    return record(ros, tmp_path_factory.mktemp("sigint"), signal.SIGINT, clock_topic="/clock")


def test_sigint_finalises_file(sigint_recording):
    assert sigint_recording.rc == 0, sigint_recording.out
    check_file(sigint_recording)


def test_sigterm_finalises_file(ros, tmp_path):
    rec = record(ros, tmp_path, signal.SIGTERM)
    assert rec.rc == 0, rec.out
    check_file(rec)


def test_sigkill_keeps_complete_chunks(ros, tmp_path):
    feed = Feed(ros.node)
    path = str(tmp_path / "killed.mcap")
    proc = start_recorder(path, feed)
    stop_pub = threading.Event()

    def publish_loop():                                   # ~50 Hz until stop_pub is set
        for i in itertools.count():
            feed.publish(i)
            if stop_pub.wait(0.02):
                break
    pub_thread = threading.Thread(target=publish_loop, daemon=True)
    try:
        wait_for(feed.matched, 30, "the recorder to subscribe")
        pub_thread.start()
        # Record for a while: at least 3 chunk durations' worth on disk.
        wait_for(lambda: file_count(path) > 2 * 50 * 3 * MAX_CHUNK, 20, "messages on disk")
        t_kill = time.monotonic()
        proc.kill()
        proc.communicate(timeout=10)
        stop_pub.set()
        pub_thread.join(5)
    finally:
        stop_pub.set()
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        feed.destroy()
    info = ros_mcap.read_info(path)
    assert info["truncated"] and not info["complete"] and not info["summary_present"]
    got = [deserialize_message(m.data, Clock)
           for m in ros_mcap.iter_messages(path, topics=[feed.topics["clock"]], on_problem=quiet)]
    # A chunk is written at most MAX_CHUNK after its first message arrived, plus the
    # writer's flush-poll period (MAX_CHUNK / 4) and loopback delivery (ms): every
    # message published more than MAX_CHUNK + 0.5 s before the kill is on disk.
    old = sum(1 for t in feed.sent_at if t < t_kill - MAX_CHUNK - 0.5)
    assert old > 0
    assert got[:old] == [clk(i) for i in range(old)]
    assert got == [clk(i) for i in range(len(got))]        # a prefix, in order, no gap
    maps = list(ros_mcap.iter_messages(path, topics=[feed.topics["map"]], on_problem=quiet))
    assert len(maps) == 1


def test_replay_to_subscribers(ros, sigint_recording):
    """Record -> replay (player_node subprocess, rate 2, looped) -> subscriber: same
    messages, in order, paced by the log times; the map reaches a late subscriber."""
    t = sigint_recording.feed.topics
    got = {"peds": [], "clock": []}
    arrived = {"peds": []}
    lock = threading.Lock()

    def on_peds(msg):
        with lock:
            got["peds"].append(msg)
            arrived["peds"].append(time.monotonic())

    def on_clock(msg):
        with lock:
            got["clock"].append(msg)
    subs = [ros.node.create_subscription(PoseArray, t["peds"], on_peds, DEEP),
            ros.node.create_subscription(Clock, "/clock", on_clock, DEEP)]
    rate = 2.0
    cmd = [sys.executable, "-m", "ped_sim_ros.ros.player", "--ros-args",
           "-p", f"file:={sigint_recording.path}", "-p", f"rate:={rate}",
           "-p", "loop:=true", "-p", "wait_for_subscribers:=1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    late = None
    try:
        wait_for(lambda: len(got["peds"]) >= N and len(got["clock"]) >= N, 30,
                 "the replayed messages")
        with lock:
            first_peds, first_clock = got["peds"][:N], got["clock"][:N]
            span = arrived["peds"][N - 1] - arrived["peds"][0]
        assert first_peds == [peds(i) for i in range(N)]
        assert first_clock == [clk(i) for i in range(N)]
        # Pacing: the recorded span (log times) divided by the rate. Unpaced
        # publishing would take milliseconds; allow scheduling jitter both ways.
        logs = [m.log_time_ns for m in ros_mcap.iter_messages(
            sigint_recording.path, topics=[t["peds"]])]
        expected = (logs[-1] - logs[0]) / 1e9 / rate
        assert expected > 0.05
        assert 0.5 * expected <= span <= expected + 1.0
        # A subscriber that joins after the map was replayed still gets it.
        maps = []
        late = ros.node.create_subscription(OccupancyGrid, t["map"], maps.append, LATCHED)
        wait_for(lambda: maps, 15, "the latched map at a late subscriber")
        assert maps[0] == sigint_recording.feed.map
        rc, out = stop(proc, signal.SIGINT)
        assert rc == 0, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        for s in subs + ([late] if late else []):
            ros.node.destroy_subscription(s)


def test_cli_replay_plays_everything_and_exits(sigint_recording):
    proc = subprocess.run([sys.executable, "-m", "ped_sim_ros.cli", "replay",
                           sigint_recording.path, "--rate", "10"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert f"replayed {2 * N + 1} messages" in proc.stderr


def tap_file(path, chunk_size=1 << 20):
    """A file as the in-process tap writes it: sim-time log times, no /clock topic."""
    with ros_mcap.McapWriter(path, chunk_size=chunk_size, time_source="sim") as w:
        w.add_topic("/tap/map", "nav_msgs/msg/OccupancyGrid", LATCHED)
        w.add_topic("/tap/pedestrians", "geometry_msgs/msg/PoseArray", DEEP)
        w.write("/tap/map", serialize_message(grid()), 0)
        for i in range(20):                                 # 0 .. 0.95 s, 20 Hz
            w.write("/tap/pedestrians", serialize_message(peds(i)), i * 50_000_000)


def test_player_start_offset_synthetic_clock(ros, tmp_path):
    """In-process PlayerNode: --start skips the first 0.5 s but still publishes the
    latched map; with no recorded /clock, /clock follows the log times."""
    path = str(tmp_path / "tap.mcap")
    tap_file(path)
    got, clocks, maps = [], [], []
    subs = [ros.node.create_subscription(PoseArray, "/tap/pedestrians", got.append, DEEP),
            ros.node.create_subscription(Clock, "/clock", clocks.append, DEEP),
            ros.node.create_subscription(OccupancyGrid, "/tap/map", maps.append, LATCHED)]
    player = PlayerNode(file=path, rate=2.0, start=0.5, wait_for_subscribers=1,
                        context=ros.ctx)
    try:
        assert player.synthetic_clock
        player.start()
        assert player.done.wait(20), "the player did not finish"
        wait_for(lambda: len(got) >= 10 and maps, 10, "the replayed messages")
        assert got == [peds(i) for i in range(10, 20)]       # log time >= 0.5 s
        assert maps == [grid()]
        wait_for(lambda: clocks, 5, "/clock")
        ns = [c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in clocks]
        assert ns == sorted(ns)                               # time never runs back
        assert 500_000_000 <= ns[0] and ns[-1] <= 950_000_000  # within the played span
        assert player.published == 11
    finally:
        player.stop()
        for s in subs:
            ros.node.destroy_subscription(s)
        player.destroy_node()


def test_player_plays_prefix_of_truncated_file(ros, tmp_path):
    path = tmp_path / "tap.mcap"
    tap_file(path, chunk_size=1024)                          # a few messages per chunk
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        last = make_reader(f).get_summary().chunk_indexes[-1]
    cut = tmp_path / "cut.mcap"                              # cut inside the last chunk
    cut.write_bytes(path.read_bytes()[:last.chunk_start_offset + last.chunk_length // 2])
    readable = sum(1 for _ in ros_mcap.iter_messages(cut, on_problem=quiet))
    assert 0 < readable < 21
    player = PlayerNode(file=str(cut), rate=50.0, context=ros.ctx)
    try:
        assert not player.info["complete"]
        player.start()
        assert player.done.wait(20)
        assert player.published == readable
    finally:
        player.stop()
        player.destroy_node()


def test_recorder_unwritable_output_exits_with_clear_error(tmp_path):
    out = tmp_path / "missing_dir" / "x.mcap"
    proc = subprocess.run([sys.executable, "-m", "ped_sim_ros.ros.recorder", "--ros-args",
                           "-p", f"output:={out}"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "does not exist" in proc.stderr and str(out) in proc.stderr


def start_recorder_default_chunks(path, feed: Feed, *extra: str,
                                  only=("map", "peds", "clock")) -> subprocess.Popen:
    """recorder_node with its default chunk bounds (max_chunk_duration 1 s), on the
    feed's topics ``only``."""
    topics = ", ".join(feed.topics[k] for k in only)
    cmd = [sys.executable, "-m", "ped_sim_ros.ros.recorder", "--ros-args",
           "-p", f"output:={path}", "-p", f"topics:=[{topics}]",
           "-p", "discovery_period:=0.1", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


FIRST_RECEIVED = r"""
import sys
import ped_sim_ros.ros.recorder as rec
record = rec.RecorderNode._record

def probe(self, topic, data, info):       # says when the first message reached the writer
    record(self, topic, data, info)
    if not getattr(self, "_probe_said", False):
        self._probe_said = True
        print("FIRST", flush=True)
rec.RecorderNode._record = probe
sys.exit(rec.main(sys.argv))
"""


def test_sigkill_in_the_first_second_leaves_messages(ros, tmp_path):
    """recorder_node with the default chunk bounds, killed 0.9 s after its first
    message reached the writer (a probe in the recorder process prints when): the
    topics (written when added) and the first chunk (written 0.25 s after its first
    message, + the 0.1 s poll) are on disk. Before, the first chunk waited 1 s (+ a
    0.25 s poll) and such a kill left a header-only file. The messages read back
    are a gap-free prefix of what was published."""
    feed = Feed(ros.node)
    path = str(tmp_path / "early_kill.mcap")
    topics = ", ".join(feed.topics.values())
    proc = subprocess.Popen([sys.executable, "-c", FIRST_RECEIVED, "--ros-args",
                             "-p", f"output:={path}", "-p", f"topics:=[{topics}]",
                             "-p", "discovery_period:=0.1"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    stop_pub = threading.Event()

    def publish_loop():                                   # ~50 Hz until stop_pub is set
        for i in itertools.count():
            feed.publish(i)
            if stop_pub.wait(0.02):
                break
    pub_thread = threading.Thread(target=publish_loop, daemon=True)
    try:
        wait_for(feed.matched, 30, "the recorder to subscribe")
        pub_thread.start()
        assert proc.stdout.readline().strip() == "FIRST"    # blocks until the probe speaks
        threading.Event().wait(0.9)
        proc.kill()
        proc.communicate(timeout=10)
    finally:
        stop_pub.set()
        pub_thread.join(5)
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        feed.destroy()
    info = ros_mcap.read_info(path)
    assert not info["complete"] and not info["summary_present"]
    assert set(feed.topics.values()) == set(info["topics"])     # every channel on disk
    assert info["message_count"] >= 1
    clocks = [deserialize_message(m.data, Clock) for m in ros_mcap.iter_messages(
        path, topics=[feed.topics["clock"]], on_problem=quiet)]
    assert clocks == [clk(i) for i in range(len(clocks))]


def run_cli(*args, timeout=60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ped_sim_ros.cli", *args],
                          capture_output=True, text=True, timeout=timeout)


def test_replay_refuses_start_past_the_end(tmp_path):
    path = str(tmp_path / "tap.mcap")
    tap_file(path)                                          # 0 .. 0.95 s
    proc = run_cli("replay", path, "--start", "5")
    assert proc.returncode == 2, proc.stderr
    lines = [x for x in proc.stderr.splitlines() if x.startswith("ped-sim replay:")]
    assert len(lines) == 1 and "past the end" in lines[0] and "0.950 s" in lines[0]


def test_replay_of_nothing_exits_nonzero(tmp_path):
    """A recording with topics but no message, and one whose only topic has a type
    not installed here: exit 1 with one line saying why (was: exit 0 after
    "replayed 0 messages")."""
    empty = str(tmp_path / "empty.mcap")
    with ros_mcap.McapWriter(empty) as w:
        w.add_topic("/tap/pedestrians", "geometry_msgs/msg/PoseArray", DEEP)
    proc = run_cli("replay", empty)
    assert proc.returncode == 1, proc.stderr
    assert "holds no readable message" in proc.stderr
    alien = str(tmp_path / "alien.mcap")
    with ros_mcap.McapWriter(alien) as w:
        w.add_topic("/probe", "alien_msgs/msg/Probe", DEEP, definition="int32 x\n")
        w.write("/probe", b"\x00\x01\x00\x00\x05\x00\x00\x00", 0)
    proc = run_cli("replay", alien)
    assert proc.returncode == 1, proc.stderr
    assert "replayed 0 messages: none of the recorded topics can be published" in proc.stderr


def test_replay_plays_around_a_damaged_chunk_and_says_what_it_skipped(tmp_path):
    path = tmp_path / "tap.mcap"
    tap_file(path, chunk_size=1024)                         # a few messages per chunk
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    bad = chunks[1]
    data = bytearray(path.read_bytes())
    data[bad.chunk_start_offset + bad.chunk_length // 2] ^= 0x04      # one flipped bit
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    info = ros_mcap.read_info(damaged)
    lost = info["messages_lost"]
    assert info["damaged"] and lost > 0 and info["message_count"] == 21 - lost
    proc = run_cli("replay", str(damaged), "--rate", "20")
    assert proc.returncode == 0, proc.stderr
    assert f"replayed {21 - lost} messages" in proc.stderr
    assert f"skipped what {damaged} lost: DAMAGED: 1 chunk unreadable; {lost} of 21 " \
           "messages lost" in proc.stderr


def test_replay_in_log_time_order_clock_never_runs_back(ros, tmp_path):
    """A legal MCAP file whose /clock log times are out of order (within and across
    chunks): the player publishes in log-time order, so /clock never goes back."""
    from mcap.writer import Writer
    path = str(tmp_path / "shuffled.mcap")
    order = [3, 0, 7, 1, 5, 2, 9, 4, 8, 6, 11, 10]          # tenths of a second
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=150)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("rosgraph_msgs/msg/Clock", "ros2msg",
                                ros_mcap.message_definition("rosgraph_msgs/msg/Clock").encode())
        cid = w.register_channel("/clock", "cdr", sid, {"offered_qos_profiles": ""})
        for i in order:
            t = i * 100_000_000
            w.add_message(cid, t, serialize_message(clk(i)), t)
        w.finish()
    clocks = []
    sub = ros.node.create_subscription(Clock, "/clock", clocks.append, DEEP)
    player = PlayerNode(file=path, rate=5.0, wait_for_subscribers=1, context=ros.ctx)
    try:
        assert not player.synthetic_clock
        player.start()
        assert player.done.wait(20), "the player did not finish"
        wait_for(lambda: len(clocks) >= len(order), 10, "all clock messages")
        assert clocks == [clk(i) for i in sorted(order)]
    finally:
        player.stop()
        ros.node.destroy_subscription(sub)
        player.destroy_node()


LATE_SUBSCRIBER = r"""
import sys, time
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from geometry_msgs.msg import PoseArray
rclpy.init()
node = rclpy.create_node("late_subscriber")
got = []
node.create_subscription(PoseArray, sys.argv[1], lambda m: got.append(m.header.stamp.sec),
                         QoSProfile(depth=1000))
ex = SingleThreadedExecutor()
ex.add_node(node)
print("ready", flush=True)
end = time.monotonic() + float(sys.argv[3])
while time.monotonic() < end and len(got) < int(sys.argv[2]):
    ex.spin_once(timeout_sec=0.05)
print(" ".join(map(str, got)), flush=True)
"""

BUSY = "import time\nend = time.monotonic() + float(__import__('sys').argv[1])\n" \
       "while time.monotonic() < end:\n    pass\n"


@pytest.mark.parametrize("subscriber", ["running", "late"])
def test_subscribers_get_every_message_under_load(tmp_path, subscriber):
    """Every core busy, `ped-sim replay --wait-for-subscribers 1`: a subscriber
    process that is up before the player starts ("running"), or started 2 s after it
    ("late"), receives every message, the first included, in order: the player
    plays only once it has discovered that node and matched its subscription.
    (Without the option the player waits a fixed discovery time, which under enough
    load may end before the subscriber is discovered: README, "Waiting for
    subscribers".)"""
    n = 120
    path = str(tmp_path / "stream.mcap")
    with ros_mcap.McapWriter(path, time_source="sim") as w:
        w.add_topic("/late/pedestrians", "geometry_msgs/msg/PoseArray", DEEP)
        for i in range(n):
            w.write("/late/pedestrians", serialize_message(peds(i)), i * 20_000_000)
    load = [subprocess.Popen([sys.executable, "-c", BUSY, "40"])
            for _ in range(2 * (os.cpu_count() or 2))]       # bounded: 40 s at most
    player = sub = None
    sub_cmd = [sys.executable, "-c", LATE_SUBSCRIBER, "/late/pedestrians", str(n), "40"]
    replay = [sys.executable, "-m", "ped_sim_ros.cli", "replay", path]
    try:
        replay += ["--wait-for-subscribers", "1"]
        if subscriber == "running":
            sub = subprocess.Popen(sub_cmd, stdout=subprocess.PIPE, text=True)
            assert sub.stdout.readline().strip() == "ready"
            player = subprocess.Popen(replay, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True)
        else:
            player = subprocess.Popen(replay, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True)
            threading.Event().wait(2.0)                       # the subscriber starts late
            sub = subprocess.Popen(sub_cmd, stdout=subprocess.PIPE, text=True)
            assert sub.stdout.readline().strip() == "ready"
        out, _ = sub.communicate(timeout=60)
        _, err = player.communicate(timeout=60)
    finally:
        for p in load + [x for x in (player, sub) if x is not None]:
            if p.poll() is None:
                p.kill()
                p.communicate()
    assert player.returncode == 0, err
    assert [int(x) for x in out.split()] == list(range(n)), err


def test_recorder_bag_dir_is_a_rosbag2_bag_and_replays(ros, tmp_path):
    """recorder_node -p bag_dir:=true writes DIR/DIR_0.mcap + metadata.yaml on a
    clean stop; rosbags reads the directory as a bag; `ped-sim replay DIR` and
    `ped-sim info DIR` take it."""
    from rosbags.rosbag2 import Reader
    feed = Feed(ros.node)
    bag = tmp_path / "bag"
    proc = start_recorder_default_chunks(str(bag), feed, "-p", "bag_dir:=true")
    try:
        wait_for(feed.matched, 30, "the recorder to subscribe")
        for i in range(N):
            feed.publish(i)
            threading.Event().wait(0.01)
        mcap_file = bag / "bag_0.mcap"
        wait_for(lambda: mcap_file.exists() and file_count(mcap_file) == 2 * N + 1, 20,
                 "all messages in the file")
        rc, out = stop(proc, signal.SIGINT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        feed.destroy()
    assert rc == 0, out
    assert sorted(os.listdir(bag)) == ["bag_0.mcap", "metadata.yaml"]
    with Reader(bag) as r:
        counts = {name: t.msgcount for name, t in r.topics.items()}
        assert sum(1 for _ in r.messages()) == 2 * N + 1
    assert counts == {feed.topics["map"]: 1, feed.topics["peds"]: N, feed.topics["clock"]: N}
    info = run_cli("info", str(bag))
    assert info.returncode == 0 and "complete" in info.stdout, info.stderr
    played = run_cli("replay", str(bag), "--rate", "10")
    assert played.returncode == 0, played.stderr
    assert f"replayed {2 * N + 1} messages" in played.stderr


def test_recorder_refuses_an_existing_output(tmp_path):
    out = tmp_path / "taken.mcap"
    out.write_bytes(b"not yours")
    proc = subprocess.run([sys.executable, "-m", "ped_sim_ros.ros.recorder", "--ros-args",
                           "-p", f"output:={out}"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "exists; refusing to overwrite" in proc.stderr and str(out) in proc.stderr
    assert out.read_bytes() == b"not yours"


RANGE_PROBE = r"""
import os, sys
import ped_sim_ros.ros.recorder as rec
from ped_sim_ros.ros.mcap import McapWriteError

class Probe:                      # stands in for the node: reports, creates nothing
    def __init__(self, *a, **k):
        print("RANGE", os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"), flush=True)
        raise McapWriteError("probe")
rec.RecorderNode = Probe
sys.exit(rec.main([]))
"""


@pytest.mark.parametrize("env, expected", [(None, "LOCALHOST"), ("OFF", "OFF")])
def test_recorder_node_discovery_range_is_the_environments_or_localhost(env, expected):
    """README, Networking: recorder_node takes ROS_AUTOMATIC_DISCOVERY_RANGE from the
    environment when set, LOCALHOST when not (checked in its main(); the probe
    replaces the node, so nothing is discovered or sent)."""
    out = discovery_range_seen(RANGE_PROBE, env, timeout=60)
    assert f"RANGE {expected}" in out, out


def test_run_system_never_records_over_its_scenario(tmp_path):
    """`ped-sim run X.yaml --record X.yaml` used to replace the scenario with an MCAP
    file: run_system refuses (it is the run's input, overwrite or not) before any
    node starts, and the scenario is untouched; another existing file is refused
    unless overwrite=True."""
    from ped_sim_ros.ros.mcap import McapWriteError
    from ped_sim_ros.ros.system import run_system
    scenario = tmp_path / "x.yaml"
    text = open(os.path.join(os.path.dirname(__file__), "..", "config", "default.yaml")).read()
    scenario.write_text(text)
    for overwrite in (False, True):
        with pytest.raises(McapWriteError, match="input of this run"):
            run_system(str(scenario), duration=0.5, record=str(scenario), overwrite=overwrite)
    assert scenario.read_text() == text
    other = tmp_path / "old.mcap"
    other.write_bytes(b"an older run")
    with pytest.raises(McapWriteError, match="the file exists"):
        run_system(str(scenario), duration=0.5, record=str(other))
    assert other.read_bytes() == b"an older run"


def run_player(*params: str, timeout=60) -> subprocess.CompletedProcess:
    """``player_node --ros-args -p ...`` as a user starts it."""
    cmd = [sys.executable, "-m", "ped_sim_ros.ros.player", "--ros-args"]
    for p in params:
        cmd += ["-p", p]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def test_player_node_says_why_it_played_nothing(tmp_path):
    """The standalone player_node exits as ``ped-sim replay`` does: 1 after playing
    nothing (no message in the file; none it can publish), 2 for a start past the end,
    each with one line saying why, no traceback (it exited 0 after playing nothing)."""
    empty = str(tmp_path / "empty.mcap")
    with ros_mcap.McapWriter(empty) as w:
        w.add_topic("/tap/pedestrians", "geometry_msgs/msg/PoseArray", DEEP)
    alien = str(tmp_path / "alien.mcap")
    with ros_mcap.McapWriter(alien) as w:
        w.add_topic("/probe", "alien_msgs/msg/Probe", DEEP, definition="int32 x\n")
        w.write("/probe", b"\x00\x01\x00\x00\x05\x00\x00\x00", 0)
    short = str(tmp_path / "tap.mcap")
    tap_file(short)                                         # 0 .. 0.95 s
    for params, rc, why in (
            ([f"file:={empty}"], 1, "holds no readable message"),
            ([f"file:={alien}", "delay:=0.0"], 1,
             "replayed 0 messages: none of the recorded topics can be published"),
            ([f"file:={short}", "start:=5.0"], 2, "past the end"),
            (["file:=" + str(tmp_path / "missing.mcap")], 1, "missing.mcap")):
        proc = run_player(*params)
        lines = [x for x in proc.stderr.splitlines() if x.startswith("player_node:")]
        assert proc.returncode == rc and "Traceback" not in proc.stderr, (params, proc.stderr)
        assert len(lines) == 1 and why in lines[0], (params, proc.stderr)


def test_recorder_takes_the_discovery_range_from_the_environment(ros, tmp_path):
    """recorder_node (and player_node: the same start-up, ros/context.py) keeps DDS
    discovery on this machine when ROS_AUTOMATIC_DISCOVERY_RANGE is unset, and follows
    the variable when it is set (README, Networking): two recorders of one feed, one
    without the variable (it records the feed), one with OFF (it discovers nothing;
    the first one's file bounds the wait)."""
    code = ("import os; from ped_sim_ros.ros import context; ctx = context.init([], "
            "private=True, loopback=True); print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])")
    env = {k: v for k, v in os.environ.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    for value, want in ((None, "LOCALHOST"), ("SUBNET", "SUBNET")):
        e = env if value is None else dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE=value)
        out = subprocess.run([sys.executable, "-c", code], env=e, capture_output=True,
                             text=True, timeout=60)
        assert out.stdout.split()[-1:] == [want], out.stderr
    feed = Feed(ros.node)
    unset, off = str(tmp_path / "unset.mcap"), str(tmp_path / "off.mcap")
    topics = ", ".join(feed.topics.values())
    procs = []
    for path, e in ((unset, env), (off, dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF"))):
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "ped_sim_ros.ros.recorder", "--ros-args", "-p",
             f"output:={path}", "-p", f"topics:=[{topics}]", "-p",
             f"max_chunk_duration:={MAX_CHUNK}", "-p", "discovery_period:=0.1"],
            env=e, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    try:
        wait_for(feed.matched, 30, "the first recorder to subscribe")
        for i in range(N):
            feed.publish(i)
        wait_for(lambda: file_count(unset) == 2 * N + 1, 30, "the feed in unset.mcap")
        assert [p.get_subscription_count() for p in (feed.map_pub, feed.ped_pub)] == [1, 1]
        for p in procs:
            assert stop(p, signal.SIGINT)[0] == 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()
        feed.destroy()
    info = ros_mcap.read_info(off)            # a finalised recording, of nothing
    assert info["complete"] and info["message_count"] == 0, info
