"""rosbag2 bag directories: a folder holding the ``.mcap`` file and ``metadata.yaml``.

``ros2 bag record -o NAME`` writes a directory ``NAME/`` with ``NAME_0.mcap`` and a
``metadata.yaml`` that ``ros2 bag info``/``play`` and ``rosbags`` read first.

- :func:`recording_file`: what to read when given a path. A file is itself; a
  directory must hold exactly one recording: the one ``metadata.yaml`` names
  (``relative_file_paths``, storage ``mcap``) when it is there, else its only
  ``*.mcap`` file. Anything else is a one-line :class:`McapReadError`.
- :func:`bag_layout`: where a recording asked for as a bag directory goes
  (``DIR/DIR_0.mcap``, rosbag2's naming).
- :func:`write_bag_metadata`: ``metadata.yaml`` (rosbag2 metadata version 9, the
  Jazzy format) of a finished recording, from what is actually in the file
  (:func:`.info.read_info`: CRC-checked counts, not the writer's intentions).

Compression: our chunks are compressed inside the MCAP file (as rosbag2's
``zstd_fast`` storage preset does), so rosbag2's own file/message compression fields
are empty, as rosbag2 writes them for such a bag.
"""
from __future__ import annotations

import os
from typing import Any

import yaml

from .errors import McapReadError, McapWriteError

METADATA = "metadata.yaml"
METADATA_VERSION = 9                    # Jazzy's rosbag2 (QoS as a YAML list)


def recording_file(path: str | os.PathLike) -> str:
    """The MCAP file to read for ``path`` (a file, or a bag directory holding one)."""
    path = os.fspath(path)
    if not os.path.isdir(path):
        return path
    meta = os.path.join(path, METADATA)
    if os.path.isfile(meta):
        try:
            with open(meta, encoding="utf-8") as f:
                info = (yaml.safe_load(f) or {})["rosbag2_bagfile_information"]
            storage = info.get("storage_identifier")
            files = list(info.get("relative_file_paths") or [])
        except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError) as exc:
            raise McapReadError(f"{meta!r} is not a rosbag2 metadata file "
                                f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
                                "; expected the key rosbag2_bagfile_information") from None
        if storage != "mcap":
            raise McapReadError(f"{meta!r}: storage_identifier is {storage!r}; only 'mcap' "
                                "bags can be read here")
        if len(files) != 1:
            raise McapReadError(f"{meta!r} lists {len(files)} files in relative_file_paths; "
                                "expected exactly one .mcap file")
        target = os.path.join(path, os.path.basename(str(files[0])))
        if not os.path.isfile(target):
            raise McapReadError(f"{meta!r} names {files[0]!r}, which is not in {path!r}")
        return target
    found = sorted(n for n in os.listdir(path) if n.endswith(".mcap")
                   and os.path.isfile(os.path.join(path, n)))
    if len(found) != 1:
        raise McapReadError(f"{path!r} is a directory with {len(found)} .mcap files "
                            f"{found[:5] if found else ''}; expected a recording file or a "
                            "bag directory holding exactly one")
    return os.path.join(path, found[0])


def bag_layout(bag_dir: str | os.PathLike, overwrite: bool = False) -> str:
    """Create the bag directory ``bag_dir`` and return its recording's path
    ``bag_dir/<name>_0.mcap``. An existing directory is refused unless ``overwrite``
    (then its metadata.yaml is removed at once and rewritten on close, its recording
    replaced; nothing else is touched);
    McapWriteError (one line) when it cannot be made."""
    bag_dir = os.path.normpath(os.fspath(bag_dir))
    name = os.path.basename(os.path.abspath(bag_dir))
    if os.path.exists(bag_dir) and not os.path.isdir(bag_dir):
        raise McapWriteError(f"cannot make the bag directory {bag_dir!r}: a file of that "
                             "name exists (expected a new directory name)")
    if os.path.isdir(bag_dir) and not overwrite:
        raise McapWriteError(f"bag directory {bag_dir!r} already exists; refusing to "
                             "overwrite it (pass overwrite to replace its recording)")
    parent = os.path.dirname(os.path.abspath(bag_dir))
    if not os.path.isdir(parent):
        raise McapWriteError(f"cannot make the bag directory {bag_dir!r}: directory "
                             f"{parent!r} does not exist")
    try:
        os.makedirs(bag_dir, exist_ok=True)
        stale = os.path.join(bag_dir, METADATA)
        if os.path.lexists(stale):      # it would describe the old recording until close
            os.unlink(stale)
    except OSError as exc:
        raise McapWriteError(f"cannot make the bag directory {bag_dir!r}: "
                             f"{exc.strerror}") from None
    return os.path.join(bag_dir, f"{name}_0.mcap")


def _time(ns: int | None) -> dict:
    return {"nanoseconds_since_epoch": int(ns or 0)}


def bag_metadata(info: dict, file_name: str, ros_distro: str = "jazzy") -> dict:
    """rosbag2's metadata (version 9) of a recording from :func:`.info.read_info`."""
    topics = []
    for name, row in info["topics"].items():
        qos = yaml.safe_load(row.get("qos") or "[]") or []
        meta: dict[str, Any] = {"name": name, "type": row["type"],
                                "serialization_format": row["serialization_format"],
                                "offered_qos_profiles": qos,
                                "type_description_hash": row.get("type_hash") or ""}
        topics.append({"topic_metadata": meta, "message_count": int(row["count"])})
    duration = {"nanoseconds": int(info["duration_ns"])}
    return {"rosbag2_bagfile_information": {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": duration,
        "starting_time": _time(info["start_ns"]),
        "message_count": int(info["message_count"]),
        "topics_with_message_count": topics,
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": _time(info["start_ns"]),
                   "duration": duration, "message_count": int(info["message_count"])}],
        "custom_data": None,
        "ros_distro": ros_distro,
    }}


def write_bag_metadata(mcap_path: str | os.PathLike) -> str:
    """Write ``metadata.yaml`` beside the finished recording ``mcap_path`` (its
    directory is the bag); returns the metadata file's path."""
    from .info import read_info
    mcap_path = os.fspath(mcap_path)
    info = read_info(mcap_path)
    text = yaml.safe_dump(bag_metadata(info, os.path.basename(mcap_path)),
                          sort_keys=False, default_flow_style=False)
    out = os.path.join(os.path.dirname(os.path.abspath(mcap_path)), METADATA)
    tmp = out + ".tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, out)
    except OSError as exc:
        raise McapWriteError(f"cannot write {out!r}: {exc.strerror}") from None
    return out
