"""Player node: republishes an MCAP recording with its timing and /clock.

``ped-sim replay FILE.mcap [--rate R] [--loop] [--topics ...] [--start S]`` or
``player_node --ros-args -p file:=FILE.mcap [-p rate:=2.0] ...``.

- Messages are read with :func:`~ped_sim_ros.ros.mcap.iter_messages` (so the
  readable prefix of a truncated recording plays too) and published as the recorded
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
- ``loop`` starts again at the end; ``wait_for_subscribers`` (N) waits, up to
  ``wait_timeout`` s, until each volatile topic has N subscribers before playing
  (transient local topics reach late subscribers anyway); ``delay`` s before playing.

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
from rclpy.qos import DurabilityPolicy, QoSProfile
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rosgraph_msgs.msg import Clock

from ped_sim_ros.ros import context
from ped_sim_ros.ros.mcap import (McapError, RecordedMessage, import_message_class,
                                 iter_messages, playback_qos, read_info)
from ped_sim_ros.ros.mcap.format import NS
from ped_sim_ros.ros.mcap.playback import (Timeline, playback_order, select_topics,
                                          start_log_time)

CLOCK_TOPIC = "/clock"
#: Seconds ``ped-sim replay`` waits before playing (DDS discovery of its publishers).
CLI_DELAY = 0.5


class PlayerNode(Node):
    """Node ``player``. Constructor arguments override the ROS parameters of the same
    name (file, rate, loop, topics, start, delay, wait_for_subscribers)."""

    def __init__(self, file: str | None = None, rate: float | None = None,
                 loop: bool | None = None, topics: Sequence[str] | None = None,
                 start: float | None = None, delay: float | None = None,
                 wait_for_subscribers: int | None = None, **kwargs: Any) -> None:
        super().__init__("player", **kwargs)
        self._declare_parameters()
        chosen = self._read_parameters(file=file, rate=rate, loop=loop, topics=topics,
                                       start=start, delay=delay,
                                       wait_for_subscribers=wait_for_subscribers)
        self.info = self._read_recording()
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
        self.declare_parameter("delay", 0.0)
        self.declare_parameter("wait_for_subscribers", 0)
        self.declare_parameter("wait_timeout", 10.0)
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
        self.wait_timeout = float(self.get_parameter("wait_timeout").value)
        self.clock_rate = float(self.get_parameter("clock_rate").value)
        if not self.file:
            raise ValueError("no recording given: set the parameter file:=FILE.mcap")
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f"rate must be a positive number, got {self.rate}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ValueError(f"start must be >= 0 seconds, got {self.start_s}")
        if not (math.isfinite(self.clock_rate) and self.clock_rate > 0.0):
            raise ValueError(f"clock_rate must be > 0 Hz, got {self.clock_rate}")
        return chosen

    def _read_recording(self) -> dict:
        info = read_info(self.file)
        if not info["complete"]:
            self.get_logger().warning(f"{self.file} is damaged: {info['problem']}; "
                                      f"playing the {info['message_count']} readable "
                                      "messages")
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

    def _wait_for_subscribers(self) -> None:
        need = self.wait_for_subscribers
        if need <= 0:
            return
        pubs = [p for t, p in self.publishers_.items() if t not in self.latched]
        deadline = time.monotonic() + self.wait_timeout
        while any(p.get_subscription_count() < need for p in pubs):
            if time.monotonic() > deadline:
                self.get_logger().warning(f"not every topic has {need} subscriber(s) after "
                                          f"{self.wait_timeout} s; playing anyway")
                return
            if self._stop.wait(0.02):
                return

    def _play_once(self) -> bool:
        """One pass over the recording, paced by log time; False if stopped."""
        if self.info["start_ns"] is None:
            return True
        log_start = start_log_time(self.info["start_ns"], self.start_s)
        messages = iter_messages(self.file, topics=list(self.publishers_),
                                 on_problem=self.get_logger().warning, require_importable=True)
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

    def _run(self) -> None:
        try:
            self._wait_for_subscribers()
            if self.delay > 0 and self._stop.wait(self.delay):
                return
            while not self._stop.is_set():
                if not self._play_once():
                    break
                self.loops += 1
                if not self.loop:
                    break
            for pub in self.publishers_.values():      # let reliable readers catch up
                try:
                    pub.wait_for_all_acked(Duration(seconds=2.0))
                except Exception:  # noqa: BLE001 - best effort at the end only
                    pass
        except McapError as exc:
            self.get_logger().error(f"playback stopped: {exc}")
        finally:
            self.done.set()


def _play(node: PlayerNode, ros: context.Session) -> int:
    """Play until the end of the file (or a stop signal); exit code 0."""
    node.start()
    try:
        ros.spin(node, until=lambda: 0 if node.done.is_set() else None, poll_s=0.05)
    finally:
        node.stop()
    return 0


def cmd_replay(args: Any) -> int:
    """``ped-sim replay FILE [--rate R] [--loop] [--topics ...] [--start S]``: play until
    the end (or until Ctrl-C/SIGTERM with --loop), exit 0 (1 if the file cannot be
    played at all). ``--delay`` (0: the default 0.5 s) lets subscribers that are
    already running discover the new publishers, so the first messages are not lost."""
    def make_node() -> PlayerNode:
        return PlayerNode(file=args.file, rate=args.rate, loop=args.loop,
                          topics=args.topics, start=args.start,
                          delay=args.delay or CLI_DELAY,
                          wait_for_subscribers=args.wait_for_subscribers)

    def run(node: PlayerNode, ros: context.Session) -> int:
        print(f"replaying {args.file}: {len(node.publishers_)} topics, rate {node.rate}"
              + (", looped" if node.loop else ""), file=sys.stderr)
        _play(node, ros)
        print(f"replayed {node.published} messages", file=sys.stderr)
        return 0
    return context.main("ped-sim replay", make_node, refused=(McapError, ValueError),
                        refused_rc=1, to=sys.stderr, run=run, loopback=True)


def main(args: list[str] | None = None) -> int:
    """Console script ``player_node`` (parameters as ROS parameters)."""
    return context.main("player_node", PlayerNode, args, refused=(McapError, ValueError),
                        refused_rc=1, to=sys.stderr, run=_play, loopback=True)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
