"""Recorder node: subscribes to topics with serialized subscriptions and writes MCAP.

``recorder_node --ros-args -p output:=run.mcap [-p topics:="['/pedestrians', '/map']"]``
(or ``python -m ped_sim_ros.ros.recorder ...``) records like ``ros2 bag record``: for
each topic it finds (``topics`` empty = every topic it discovers, except those in
``exclude_topics``) it subscribes with ``raw=True`` (the CDR bytes as they come off
the wire, nothing decoded) using a QoS adapted to the publishers' offers (reliable
only if every publisher is, transient local only if every publisher is, so a latched
``map`` is received even though it was published before the recorder started), and
writes each message with :class:`~ped_sim_ros.ros.mcap.McapWriter`. The recorded
``offered_qos_profiles`` are the publishers' QoS as discovered.

log_time is the node's ROS clock at reception (wall time, or sim time with
``-p use_sim_time:=true``); publish_time is the DDS source timestamp (see
ros/mcap/writer.py's docstring, "Which time is log_time").

Parameters: output (path, default ``recording_<date>.mcap``), topics (string array),
exclude_topics (default /rosout and /parameter_events), compression (zstd | lz4 |
none), chunk_size (bytes, 1 MiB), max_chunk_duration (s, 1.0: what a hard kill may
lose at most; the first chunk is written 0.25 s after its first message),
discovery_period (s, 0.5), queue_depth (100, subscription history), overwrite
(false: an existing output is refused), bag_dir (false; true: ``output`` is a rosbag2
bag directory, ``output/<name>_0.mcap`` + ``metadata.yaml``, ros/mcap/bag.py).

Ctrl-C (SIGINT) and SIGTERM stop the node and finalise the file (summary, footer);
after SIGKILL the complete chunks are readable (ros/mcap/reader.py, iter_messages).

For recording inside the simulation process, use McapWriter directly (the "tap"):
no DDS in between, so the count recorded equals the count published.
"""
from __future__ import annotations

import sys
import time
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import ParameterDescriptor, ParameterType

from ped_sim_ros.ros import context
from ped_sim_ros.ros.mcap import (McapWriteError, McapWriter, absolute_topic, canonical_type_name,
                                  import_message_class)
from ped_sim_ros.ros.mcap.qos import request_qos

DEFAULT_EXCLUDE = ["/rosout", "/parameter_events"]


def _string_array(name: str, description: str) -> ParameterDescriptor:
    return ParameterDescriptor(name=name, type=ParameterType.PARAMETER_STRING_ARRAY,
                               description=description)


class RecorderNode(Node):
    """Node ``recorder``: discovered topics -> serialized subscriptions -> MCAP."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        self._declare_parameters()
        period = self._read_parameters()
        self.writer = self._open_writer()
        self._subs: dict[str, Any] = {}          # topic -> serialized subscription
        self._skipped: set[str] = set()          # topics whose type is not installed here
        self.lost = 0                            # messages the middleware dropped
        self.error: McapWriteError | None = None
        self._discovery = self.create_timer(period, self.discover)
        self.discover()
        self.get_logger().info(f"recording to {self.output}"
                               + (f" topics {sorted(self._topics)}" if self._topics else
                                  " all topics"))

    # ------------------------------------------------------------------ set-up
    def _declare_parameters(self) -> None:
        default_out = time.strftime("recording_%Y_%m_%d-%H_%M_%S.mcap")
        self.declare_parameter("output", default_out)
        self.declare_parameter("topics", Parameter.Type.STRING_ARRAY,
                               _string_array("topics", "topics to record; empty = all"))
        self.declare_parameter("exclude_topics", DEFAULT_EXCLUDE,
                               _string_array("exclude_topics", "never recorded"))
        self.declare_parameter("compression", "zstd")
        self.declare_parameter("chunk_size", 1 << 20)
        self.declare_parameter("max_chunk_duration", 1.0)
        self.declare_parameter("discovery_period", 0.5)
        self.declare_parameter("queue_depth", 100)
        self.declare_parameter("overwrite", False)
        self.declare_parameter("bag_dir", False)

    def _read_parameters(self) -> float:
        """Output, topics and queue depth from the parameters, checked; returns the
        discovery period (s)."""
        p = self.get_parameter
        self.output = p("output").value
        self._topics = {absolute_topic(t) for t in (
            self.get_parameter_or("topics", Parameter("topics", value=[])).value or [])}
        self._exclude = {absolute_topic(t) for t in (p("exclude_topics").value or [])}
        depth = int(p("queue_depth").value)
        if depth < 1:
            raise ValueError(f"queue_depth must be >= 1, got {depth}")
        self._depth = depth
        period = float(p("discovery_period").value)
        if not period > 0.0:
            raise ValueError(f"discovery_period must be > 0 s, got {period}")
        return period

    def _open_writer(self) -> McapWriter:
        p = self.get_parameter
        use_sim = p("use_sim_time").value
        return McapWriter(self.output, chunk_size=int(p("chunk_size").value),
                          max_chunk_duration=float(p("max_chunk_duration").value),
                          compression=str(p("compression").value),
                          time_source="sim (use_sim_time)" if use_sim
                          else "receive (wall clock)",
                          overwrite=bool(p("overwrite").value),
                          bag_dir=bool(p("bag_dir").value))

    # ------------------------------------------------------------------ callbacks
    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher and is not recorded yet."""
        if self.error is not None:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or name in self._skipped or name in self._exclude:
                continue
            if self._topics and name not in self._topics:
                continue
            self._subscribe(name, types)

    def _subscribe(self, topic: str, types: list[str]) -> None:
        log = self.get_logger()
        if len(types) != 1:
            log.warning(f"topic {topic} has several types {types}; recording {types[0]}")
        type_name = canonical_type_name(types[0])
        try:
            msg_type = import_message_class(type_name)
        except LookupError:
            log.warning(f"not recording {topic}: message type {type_name} is not installed")
            self._skipped.add(topic)
            return
        offers = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        if not offers:
            return                                  # only subscribers so far: retry later
        self.writer.add_topic(topic, type_name, offers)

        def on_message(data: bytes, info: dict, _topic: str = topic) -> None:
            self._record(_topic, data, info)

        events = SubscriptionEventCallbacks(message_lost=self._on_lost)
        self._subs[topic] = self.create_subscription(
            msg_type, topic, on_message, request_qos(offers, self._depth), raw=True,
            event_callbacks=events)
        log.info(f"recording {topic} ({type_name})")

    def _record(self, topic: str, data: bytes, info: dict) -> None:
        """Write one received message, stamped with this node's clock."""
        if self.error is not None:
            return
        log_time = self.get_clock().now().nanoseconds
        pub_time = info.get("source_timestamp") if isinstance(info, dict) else None
        try:
            self.writer.write(topic, data, log_time, pub_time or log_time)
        except McapWriteError as exc:
            self.error = exc
            self.get_logger().error(f"recording stopped: {exc}")

    def _on_lost(self, status: Any) -> None:
        n = int(getattr(status, "total_count_change", 1) or 1)
        self.lost += n
        self.get_logger().warning(f"the middleware lost {n} message(s) before the recorder "
                                  f"read them ({self.lost} in all); raise queue_depth")

    def close(self) -> None:
        """Finalise the recording (idempotent)."""
        try:
            self.writer.close()
        except McapWriteError as exc:
            self.error = self.error or exc
        counts = self.writer.counts
        self.get_logger().info(f"closed {self.output}: {sum(counts.values())} messages "
                               f"{counts}")


def main(args: list[str] | None = None) -> int:
    """Console script ``recorder_node``: record until SIGINT/SIGTERM, then finalise.

    Exit code 0 after a clean stop, 1 if the recording could not be written. ``args``
    None: this process's command line, and the process ends here."""
    return context.main("recorder_node", RecorderNode, args, refused=(McapWriteError,),
                        refused_rc=1, to=sys.stderr, run=_record, loopback=True,
                        process=args is None)


def _record(node: RecorderNode, ros: context.Session) -> int:
    """Spin until stopped or until the file fails, then finalise it; the exit code."""
    rc = 0
    try:
        ros.spin(node, until=lambda: 1 if node.error is not None else None)
    except McapWriteError as exc:
        print(f"recorder_node: {exc}", file=sys.stderr)
        rc = 1
    finally:
        node.close()
    return 1 if node.error is not None else rc


if __name__ == "__main__":
    sys.exit(main())
