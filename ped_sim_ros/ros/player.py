"""Player node: republishes an MCAP recording with its timing and /clock.

``ped-sim replay FILE.mcap [--rate R] [--loop] [--topics ...] [--start S]`` or
``player_node --ros-args -p file:=FILE.mcap [-p rate:=2.0] ...``; FILE may also be a
rosbag2 directory holding one ``.mcap`` (ros/mcap/bag.py).

- Messages are read with :func:`~ped_sim_ros.ros.mcap.iter_messages` (so what
  survives of a truncated or damaged recording plays too) and published as the recorded
  CDR bytes (``Publisher.publish(bytes)``: nothing decoded or re-encoded), one
  publisher per topic with the recorded QoS (:func:`~ped_sim_ros.ros.mcap.playback_qos`:
  a latched ``map`` is offered transient local again, so late subscribers get it).
- Timing: message k goes out at ``t0 + (log_time_k - log_time_start) / rate`` on the
  monotonic clock (ros/mcap/playback.py; replay follows log_time: ros/mcap/writer.py,
  "Which time is log_time").
- /clock: a recorded ``/clock`` topic is replayed as recorded (always, even when
  ``topics`` does not list it: it is the time base of the other messages); a
  recording without one gets a /clock derived from the log times, published at
  ``clock_rate`` Hz and with every message.
- ``start`` skips the first S seconds, but the last message of every transient local
  topic before that point is still published at the start (the map stays known).
- Order: log-time order (as ``ros2 bag play``), whatever the order in the file, so
  ``/clock`` never runs backwards.
- ``loop`` starts again at the end.
- Before the first message (:meth:`PlayerNode.wait_before_playing`, README "Replay"):
  the player waits at least ``delay`` seconds (discovery), then until every
  subscription that the ROS graph shows on a played topic (and whose QoS can match)
  is matched by the player's publisher, and, with ``wait_for_subscribers`` N > 0,
  until N distinct subscriber nodes are subscribed to played topics; the state must
  hold for :data:`SETTLE_S` seconds. After ``wait_timeout`` seconds it plays anyway,
  with a warning saying what was missing.
- A damaged recording plays everything that can be read (ros/mcap/scan.py) and the
  player says what it skipped. A recording with nothing to play, or a ``start``
  past its end, is refused with one line.

Topics whose type is not installed here, or whose schema is not ros2msg/cdr, are
skipped with a warning.
"""
from __future__ import annotations

import math
import sys
import threading
import time
from typing import Any, Sequence

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rosgraph_msgs.msg import Clock

from ped_sim_ros.ros import context
from ped_sim_ros.ros.mcap import (McapError, RecordedMessage, import_message_class,
                                 iter_messages, playback_qos, read_info)
from ped_sim_ros.ros.mcap.format import NS
from ped_sim_ros.ros.mcap.info import status_text
from ped_sim_ros.ros.mcap.playback import (Timeline, playback_order, select_topics,
                                          start_log_time)

CLOCK_TOPIC = "/clock"
#: Seconds ``ped-sim replay`` waits at least before playing: time for DDS discovery to
#: show the subscribers that already run (then it waits until they are matched).
CLI_DELAY = 1.0
#: Seconds the subscriber state must hold before playing starts (the subscriber side
#: matching the player's publishers lags the publisher side by milliseconds).
SETTLE_S = 0.25


def _can_match(offered: QoSProfile, requested: QoSProfile) -> bool:
    """Whether a subscription can ever match a publisher, by the two policies that
    decide it for our publishers: a reliable request needs a reliable offer, a
    transient-local request a transient-local offer. (rclpy's qos_check_compatible
    also compares deadline and lease, which the graph reports for subscriptions with
    values a default publisher profile never equals: it calls every pair an error.)"""
    if requested.reliability == ReliabilityPolicy.RELIABLE and \
            offered.reliability != ReliabilityPolicy.RELIABLE:
        return False
    return not (requested.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and offered.durability != DurabilityPolicy.TRANSIENT_LOCAL)


class NothingToPlay(McapError):
    """The recording has no message that could be played."""


class StartPastEnd(ValueError):
    """``start`` lies past the last message of the recording."""


class PlayerNode(Node):
    """Node ``player``. Constructor arguments override the ROS parameters of the same
    name (file, rate, loop, topics, start, delay, wait_for_subscribers, wait_timeout);
    ``info``: :func:`check_recording` of the file when the caller has it already."""

    def __init__(self, file: str | None = None, rate: float | None = None,
                 loop: bool | None = None, topics: Sequence[str] | None = None,
                 start: float | None = None, delay: float | None = None,
                 wait_for_subscribers: int | None = None, wait_timeout: float | None = None,
                 info: dict | None = None, **kwargs: Any) -> None:
        super().__init__("player", **kwargs)
        self._declare_parameters()
        chosen = self._read_parameters(file=file, rate=rate, loop=loop, topics=topics,
                                       start=start, delay=delay,
                                       wait_for_subscribers=wait_for_subscribers,
                                       wait_timeout=wait_timeout)
        self.info = self._read_recording(info)
        self.topics, unknown = select_topics(self.info["topics"], chosen, always=CLOCK_TOPIC)
        if unknown:
            self.get_logger().warning(f"not in the recording: {unknown}")
        self.publishers_: dict[str, Any] = {}            # topic -> publisher
        self.latched: set[str] = set()                   # topics offered transient local
        for topic in self.topics:
            self._create_publisher(topic, self.info["topics"][topic])
        self.synthetic_clock = CLOCK_TOPIC not in self.publishers_
        if self.synthetic_clock:
            self._clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=10))
        self.published = 0
        self.loops = 0
        self.skipped: list[str] = []                     # problems the reader reported
        self.done = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="player", daemon=True)

    # ------------------------------------------------------------------ set-up
    def _declare_parameters(self) -> None:
        self.declare_parameter("file", "")
        self.declare_parameter("rate", 1.0)
        self.declare_parameter("loop", False)
        self.declare_parameter("topics", Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            name="topics", type=ParameterType.PARAMETER_STRING_ARRAY,
            description="topics to play; empty = all"))
        self.declare_parameter("start", 0.0)
        self.declare_parameter("delay", CLI_DELAY)
        self.declare_parameter("wait_for_subscribers", 0)
        self.declare_parameter("wait_timeout", 30.0)
        self.declare_parameter("clock_rate", 100.0)

    def _read_parameters(self, **overrides: Any) -> list[str]:
        """Settings from the parameters (or the constructor's overrides), checked;
        returns the chosen topics."""
        def pick(name):
            if overrides[name] is not None:
                return overrides[name]
            return self.get_parameter_or(name, Parameter(name, value=None)).value
        self.file = str(pick("file"))
        self.rate = float(pick("rate"))
        self.loop = bool(pick("loop"))
        chosen = pick("topics") or []
        self.start_s = float(pick("start"))
        self.delay = float(pick("delay"))
        self.wait_for_subscribers = int(pick("wait_for_subscribers"))
        self.wait_timeout = float(pick("wait_timeout"))
        self.clock_rate = float(self.get_parameter("clock_rate").value)
        if not self.file:
            raise ValueError("no recording given: set the parameter file:=FILE.mcap")
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f"rate must be a positive number, got {self.rate}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ValueError(f"start must be >= 0 seconds, got {self.start_s}")
        if not (math.isfinite(self.clock_rate) and self.clock_rate > 0.0):
            raise ValueError(f"clock_rate must be > 0 Hz, got {self.clock_rate}")
        if not (math.isfinite(self.delay) and self.delay >= 0.0):
            raise ValueError(f"delay must be >= 0 seconds, got {self.delay}")
        if not (math.isfinite(self.wait_timeout) and self.wait_timeout >= 0.0):
            raise ValueError(f"wait_timeout must be >= 0 seconds, got {self.wait_timeout}")
        if self.wait_for_subscribers < 0:
            raise ValueError(f"wait_for_subscribers must be >= 0, got "
                             f"{self.wait_for_subscribers}")
        return chosen

    def _read_recording(self, info: dict | None) -> dict:
        """:func:`check_recording` of the file (``info``: its result, already had)."""
        info = check_recording(self.file, self.start_s) if info is None else info
        if not info["complete"]:
            self.get_logger().warning(f"{self.file}: {status_text(info)}; playing the "
                                      f"{info['message_count']} readable messages")
        return info

    def _create_publisher(self, topic: str, row: dict) -> None:
        """A publisher with the recorded type and QoS; none if the type is unknown here."""
        try:
            msg_type = import_message_class(row["type"])
        except (LookupError, ValueError) as exc:
            self.get_logger().warning(f"skipping {topic}: {exc}")
            return
        qos = playback_qos(row["qos"])
        if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            self.latched.add(topic)
        self.publishers_[topic] = self.create_publisher(msg_type, topic, qos)

    # ------------------------------------------------------------------ control
    def start(self) -> None:
        """Start playing in a background thread (``done`` is set at the end)."""
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    # ------------------------------------------------------------------ playback
    def _publish(self, msg: RecordedMessage) -> None:
        self.publishers_[msg.topic].publish(msg.data)
        self.published += 1

    def _publish_clock(self, t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(max(int(t_ns), 0), NS)
        self._clock_pub.publish(msg)

    def _wait_until(self, target: float, log_at) -> bool:
        """Sleep until monotonic ``target`` (publishing the synthetic clock meanwhile);
        False if stopped."""
        tick = 1.0 / self.clock_rate
        while True:
            now = time.monotonic()
            if now >= target:
                return not self._stop.is_set()
            if self.synthetic_clock:
                self._publish_clock(log_at(now))
            if self._stop.wait(min(target - now, tick)):
                return False

    def subscriber_state(self) -> tuple[set, list[str]]:
        """(subscriber nodes on the played topics, topics with a subscription the
        graph shows but the publisher has not matched yet). Subscriptions whose QoS
        can never match the publisher's are left out."""
        pubs = dict(self.publishers_)
        if self.synthetic_clock:
            pubs[CLOCK_TOPIC] = self._clock_pub
        nodes: set = set()
        unmatched = []
        for topic, pub in pubs.items():
            subs = [i for i in self.get_subscriptions_info_by_topic(topic)
                    if _can_match(pub.qos_profile, i.qos_profile)]
            nodes |= {(i.node_namespace, i.node_name) for i in subs}
            if pub.get_subscription_count() < len(subs):
                unmatched.append(topic)
        return nodes, unmatched

    def wait_before_playing(self) -> bool:
        """Wait before playing (see the module docstring); False if stopped."""
        need = self.wait_for_subscribers
        t0 = time.monotonic()
        settled = None
        while True:
            now = time.monotonic()
            nodes, unmatched = self.subscriber_state()
            if now - t0 >= self.delay and len(nodes) >= need and not unmatched:
                settled = now if settled is None else settled
                if now - settled >= SETTLE_S:
                    return True
            else:
                settled = None
            if now - t0 > max(self.wait_timeout, self.delay):
                self.get_logger().warning(
                    f"after {self.wait_timeout:g} s: {len(nodes)} subscriber node(s) of "
                    f"{need} wanted" + (f", not yet matched on {unmatched}" if unmatched
                                        else "") + "; playing anyway")
                return True
            if self._stop.wait(0.02):
                return False

    def _play_once(self) -> bool:
        """One pass over the recording, paced by log time; False if stopped."""
        if self.info["start_ns"] is None:
            return True
        log_start = start_log_time(self.info["start_ns"], self.start_s)
        messages = iter_messages(self.file, topics=list(self.publishers_),
                                 on_problem=self._on_problem, require_importable=True)
        timeline: Timeline | None = None
        for msg, held in playback_order(messages, log_start, self.latched):
            if timeline is None:
                timeline = Timeline(log_start, self.rate, time.monotonic())
            if not held:
                if not self._wait_until(timeline.due(msg.log_time_ns), timeline.log_at):
                    return False
                if self.synthetic_clock:
                    self._publish_clock(msg.log_time_ns)
            self._publish(msg)
        return not self._stop.is_set()

    def _on_problem(self, text: str) -> None:
        if self.loops == 0:                            # said once, not on every loop
            self.skipped.append(text)
            self.get_logger().warning(text)

    def _run(self) -> None:
        try:
            if not self.wait_before_playing():
                return
            while not self._stop.is_set():
                if not self._play_once():
                    break
                self.loops += 1
                if not self.loop:
                    break
            for pub in self.publishers_.values():      # let reliable readers catch up
                if self._stop.is_set():                 # (not when told to stop: 2 s each)
                    break
                try:
                    pub.wait_for_all_acked(Duration(seconds=2.0))
                except Exception:  # noqa: BLE001 - best effort at the end only
                    pass
        except McapError as exc:
            self.get_logger().error(f"playback stopped: {exc}")
        finally:
            self.done.set()


def _play(node: PlayerNode, ros: context.Session, prog: str = "player_node") -> int:
    """Play until the end of the file (or a stop signal), then say what was played:
    exit code 0, or 1 with one line saying why when the replay ran and no message was
    played (``player_node`` and ``ped-sim replay`` alike); stopped by a signal, 0."""
    node.start()
    try:
        ros.spin(node, until=lambda: 0 if node.done.is_set() else None, poll_s=0.05)
    finally:
        node.stop()
    print(f"replayed {node.published} messages", file=sys.stderr)
    if not node.info["complete"]:
        print(f"{prog}: skipped what {node.file} lost: {status_text(node.info)}",
              file=sys.stderr)
    if node.published == 0:
        print(f"{prog}: replayed 0 messages: {_why_nothing(node, ros.stop)}",
              file=sys.stderr)
        # told to stop (SIGINT/SIGTERM, as a launch system does) is a clean shutdown,
        # exit 0 (issue 11); a replay that ran and played nothing is a failure
        return 0 if ros.stop.is_set() else 1
    return 0


def check_recording(file: str, start_s: float = 0.0) -> dict:
    """read_info of ``file`` if it can be played from ``start_s`` seconds on; else
    NothingToPlay (an McapError) or StartPastEnd (a ValueError), one line each."""
    info = read_info(file)
    if info["message_count"] == 0:
        why = f": {info['problem']}" if info["problem"] else ""
        raise NothingToPlay(f"{file} holds no readable message{why}; nothing to replay")
    start_s = float(start_s or 0.0)
    if math.isfinite(start_s) and start_log_time(info["start_ns"], start_s) > info["end_ns"]:
        raise StartPastEnd(f"start {start_s:g} s lies past the end of {file}: its messages "
                           f"span {info['duration_ns'] / NS:.3f} s")
    return info


def cmd_replay(args: Any) -> int:
    """``ped-sim replay FILE|BAG_DIR [--rate R] [--loop] [--topics ...] [--start S]``:
    play until the end (or until Ctrl-C/SIGTERM with --loop).

    Exit 0 after playing; 2 for an argument that cannot be played (``--start`` past
    the end, a bad rate); 1 when the recording cannot be read, holds nothing to play,
    or no message was replayed; each with one line saying why. A damaged recording
    plays what can be read, and a line says what was skipped. Optional attributes
    ``delay`` (None: :data:`CLI_DELAY`), ``wait_for_subscribers`` and ``wait_timeout``
    are used when the parser has them (see :meth:`PlayerNode.wait_before_playing`)."""
    try:
        info = check_recording(args.file, args.start)     # before any ROS start-up
    except McapError as exc:
        print(f"ped-sim replay: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"ped-sim replay: {exc}", file=sys.stderr)
        return 2
    delay = getattr(args, "delay", None)

    def make_node() -> PlayerNode:
        return PlayerNode(file=args.file, rate=args.rate, loop=args.loop,
                          topics=args.topics, start=args.start,
                          delay=CLI_DELAY if delay is None else delay,
                          wait_for_subscribers=getattr(args, "wait_for_subscribers", None),
                          wait_timeout=getattr(args, "wait_timeout", None), info=info)

    def run(node: PlayerNode, ros: context.Session) -> int:
        print(f"replaying {args.file}: {len(node.publishers_)} topics, rate {node.rate}"
              + (", looped" if node.loop else ""), file=sys.stderr)
        return _play(node, ros, "ped-sim replay")
    # What is refused now is an argument (the file was checked above): exit 2.
    return context.main("ped-sim replay", make_node, refused=(McapError, ValueError),
                        refused_rc=2, to=sys.stderr, run=run, loopback=True)


def _why_nothing(node: PlayerNode, stop: threading.Event) -> str:
    """Why a replay published nothing, in a few words."""
    if stop.is_set():
        return "stopped before the first message"
    if not node.publishers_:
        return ("none of the recorded topics can be published here (types not installed "
                "or not ros2msg/cdr, or not among --topics)")
    return "no readable message on the chosen topics" + (
        f" ({node.skipped[0]})" if node.skipped else "")


def main(args: list[str] | None = None) -> int:
    """Console script ``player_node`` (parameters as ROS parameters). ``args`` None:
    this process's command line, and the process ends here. Exit codes as ``ped-sim
    replay``'s: 0 after playing, 2 for a parameter that cannot be played (``start``
    past the end, a bad rate), 1 when the recording cannot be read, holds nothing to
    play or no message was replayed; each with one line saying why."""
    return context.main("player_node", PlayerNode, args, refused=(McapError, ValueError),
                        refused_rc=2, refused_codes={McapError: 1}, to=sys.stderr,
                        run=_play, loopback=True, process=args is None)


if __name__ == "__main__":
    sys.exit(main())
