"""MCAP recordings in the rosbag2 layout: schemas, QoS metadata, writer, reader, info.

A file written here is what Jazzy's ``rosbag2_storage_mcap`` writes, so ``ros2 bag
info``/``play``, Foxglove, ``mcap`` tools and independent readers (mcap-ros2-support,
``rosbags``) open it:

- profile ``ros2``; one Schema per message type, encoding ``ros2msg``, holding the
  type's ``.msg`` text followed by each dependency once, each preceded by a line of 80
  ``=`` and ``MSG: pkg/Type`` (see :func:`message_definition`);
- one Channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles``
  (the YAML list rosbag2's metadata version 9 writes, :func:`qos_profiles_yaml`) and
  ``topic_type_hash`` (RIHS01) when the type's hash is known;
- Message records carry the CDR bytes exactly as published (serialized subscriptions,
  or the publisher's own bytes in-process), so nothing is decoded or re-encoded;
- chunked (bounded size *and* duration) and zstd compressed, with message indexes and
  a summary (schemas, channels, statistics, chunk indexes) written on close.

Modules: ``format`` (bytes: opcodes, record layouts, chunk CRC), ``types`` (type
names, message definitions, type hashes), ``qos`` (QoS <-> offered_qos_profiles),
``writer`` (McapWriter; what log_time means; what a hard kill or a full disk leaves;
output paths), ``scan`` (the data section walked record by record, every chunk
checked, through damage), ``reader`` (messages in log-time order), ``bag`` (rosbag2
bag directories, ``metadata.yaml``), ``info`` (``ped-sim info``),
``playback`` (replay order and timing, for ros/player.py), ``errors``. This module
names the public API; the ``record`` benchmark section is ped_sim_ros/bench/record.py.

Inside this package ``mcap`` (absolute import) is the third-party library; run the
nodes as installed scripts or with ``python -m`` (a file run by path from
``ped_sim_ros/ros/`` would put this package first on sys.path under that name).
"""
from .bag import recording_file, write_bag_metadata
from .errors import McapError, McapReadError, McapReadWarning, McapWriteError
from .info import cmd_info, format_info, read_info
from .qos import playback_qos, qos_from_yaml, qos_list_from_yaml, qos_profiles_yaml
from .reader import RecordedMessage, iter_messages
from .types import (absolute_topic, canonical_type_name, import_message_class,
                    message_definition, type_hash, type_name_of)
from .writer import LOG_TIME_DOC, McapWriter

__all__ = [
    "McapError", "McapWriteError", "McapReadError", "McapReadWarning",
    "message_definition", "type_hash", "canonical_type_name", "type_name_of",
    "import_message_class", "absolute_topic",
    "qos_profiles_yaml", "qos_from_yaml", "qos_list_from_yaml", "playback_qos",
    "McapWriter", "LOG_TIME_DOC", "RecordedMessage", "iter_messages", "read_info",
    "format_info", "cmd_info", "recording_file", "write_bag_metadata",
]
