"""McapWriter: a thread-safe, chunked, crash-tolerant MCAP writer (rosbag2 ``ros2`` profile).

Messages are written as the CDR bytes given (nothing decoded or re-encoded), one
Schema per message type (:func:`.types.message_definition`) and one Channel per
topic with ``offered_qos_profiles`` (:func:`.qos.qos_profiles_yaml`) and
``topic_type_hash``; chunks are zstd compressed (or lz4, or none) with message
indexes, and the summary (schemas, channels, statistics, chunk indexes) is written
on close by ``mcap.writer``. Every byte goes straight to the OS (:class:`_FileSink`).

Which time is log_time
----------------------
rosbag2 stores the *receive* time of the recorder's clock as log_time and the
publisher's send time as publish_time; ``ros2 bag play`` and our player pace the
replay by log_time. We keep that meaning: **log_time is the time on the recording
node's clock when the message was recorded.**

- ``recorder_node`` (over DDS): its ROS clock at reception: wall (system) time by
  default, or sim time from ``/clock`` with ``-p use_sim_time:=true`` (as
  ``ros2 bag record --use-sim-time``). publish_time = the DDS source timestamp
  (wall time at the publisher) when the middleware gives it, else log_time.
- the in-process tap of the simulation node (``ped-sim run --record``): the sim
  node's clock is the simulation clock, so log_time = **sim time** of the message
  (the value published on ``/clock`` at that step), publish_time = wall time at
  publication. Reason: the simulation may run many times faster (or slower) than
  real time (``--real-time-factor 0``); pacing a replay by wall time would replay
  the compute speed of the machine that made the file, not the simulated crowd.
  With sim time, ``ped-sim replay --rate 1`` shows one simulated second per real
  second, and the replayed ``/clock`` and the log times agree.

The writer does not care which clock the caller uses, only that log times are
nanoseconds (uint64) in one epoch per file; :data:`LOG_TIME_DOC` is stored in the
file's ``ped_sim_ros`` metadata record when the caller passes ``time_source``.

Interruption
------------
Schemas and channels are written the moment a topic is added, as records of their
own in the data section (and again in the next chunk and in the summary, as MCAP
allows), so a file cut at any point still says what its topics are, and a lost
chunk does not take the channel definitions with it. A chunk is written
(compressed, with its message index) when it holds ``chunk_size`` bytes, when its
messages span ``max_chunk_duration`` seconds of log time, or when its first message
is ``max_chunk_duration`` wall seconds old; the file's *first* chunk already when its
first message is :data:`FIRST_CHUNK_S` (0.25 s) old, so a recorder killed in its
first second leaves messages, not a header. A background thread checks the wall-time
bounds every :data:`FLUSH_POLL_S` (at most 0.1 s). After a hard kill everything but
the last ``max_chunk_duration`` (+ the poll period) is on disk in complete chunks,
which :func:`.reader.iter_messages` and :func:`.info.read_info` read back by
scanning the data section when the summary is missing. An I/O error (disk full, ...) while recording cuts the
file back to the end of the last complete chunk and raises :class:`McapWriteError`:
the file then has no summary and reads as truncated, never as complete.

Output path
-----------
An existing file is never replaced unless ``overwrite=True`` (``ros2 bag record``
refuses an existing output too), and never one of ``inputs`` (the files the run reads,
e.g. its scenario), whatever ``overwrite`` says. A missing directory, a directory, a
path that cannot be created or opened: :class:`McapWriteError`, one line naming the
path and what was expected. ``bag_dir=True``: ``path`` is a rosbag2 bag directory
(made here), the recording is ``path/<name>_0.mcap`` and ``metadata.yaml`` is written
beside it on close (:mod:`.bag`).

In-process tap (for the simulation node): ``McapWriter`` is thread safe; call
:meth:`McapWriter.add_topic` (or :meth:`McapWriter.add_publisher`) once per
publisher and :meth:`McapWriter.write` with the same bytes you ``publish()`` (or
simply :meth:`McapWriter.tap`, which adds the topic on first use), so the count
recorded equals the count published (:attr:`McapWriter.counts`).
"""
from __future__ import annotations

import atexit
import os
import threading
import time
import weakref
from importlib.metadata import version
from typing import Any, Callable

from mcap.records import Channel, Schema
from mcap.data_stream import RecordBuilder
from mcap.writer import CompressionType, Writer

from ped_sim_ros import __version__

from .bag import bag_layout, write_bag_metadata
from .errors import McapError, McapWriteError
from .format import MAGIC, MESSAGE_ENCODING, NS, PROFILE, SCHEMA_ENCODING
from .qos import qos_profiles_yaml
from .types import (absolute_topic, canonical_type_name, message_definition, type_hash,
                    type_name_of)

#: Wall seconds after its first message at which the file's first chunk is written.
FIRST_CHUNK_S = 0.25
#: Longest period of the background check of the wall-time chunk bounds (s).
FLUSH_POLL_S = 0.1

LOG_TIME_DOC = ("log_time = time on the recording node's clock when recorded "
                "(sim time for the in-process tap, receive time for recorder_node); "
                "replay is paced by log_time")


def _library_string() -> str:
    try:
        mcap_version = version("mcap")
    except Exception:  # noqa: BLE001 - only for a label
        mcap_version = "?"
    return f"ped_sim_ros {__version__} (mcap-python {mcap_version})"


class _FileSink:
    """Unbuffered binary output for mcap.writer.Writer: every write reaches the OS
    at once (so a hard kill loses nothing already written), position tracked."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.pos = 0

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        while view.nbytes:
            n = os.write(self.fd, view)
            self.pos += n
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        pass


_open_writers: "weakref.WeakSet[McapWriter]" = weakref.WeakSet()


@atexit.register
def _close_open_writers() -> None:                       # pragma: no cover - at exit
    for w in list(_open_writers):
        try:
            w.close()
        except McapError:
            pass


_COMPRESSIONS = {"zstd": "ZSTD", "lz4": "LZ4", "none": "NONE", "": "NONE"}


class McapWriter:
    """Thread-safe MCAP writer with the rosbag2 ``ros2`` profile.

    ``McapWriter(path, chunk_size=1 MiB, max_chunk_duration=1.0, compression="zstd")``;
    ``add_topic(topic, type_name, qos) -> channel id``; ``write(topic, cdr_bytes,
    log_time_ns, publish_time_ns=None)``; ``close()`` (or use it as a context
    manager). See this module's docstring for chunking, interruption and log_time.

    chunk_size: uncompressed bytes after which a chunk is written (>= 1 KiB).
    max_chunk_duration: seconds (log time or wall time, whichever comes first) after
    which a chunk is written; bounds what a hard kill loses. None = size only.
    compression: "zstd" (default, as rosbag2's ``zstd_fast`` preset), "lz4" or "none".
    metadata: extra key/value pairs stored in a ``ped_sim_ros`` metadata record.
    time_source: what the caller's log times are (e.g. "sim" or "receive"); stored
    in that record with :data:`LOG_TIME_DOC`.
    overwrite: replace an existing file (default: refuse). inputs: paths this run
    reads, never written over. bag_dir: ``path`` is a rosbag2 bag directory (see the
    module docstring, "Output path").

    Raises McapWriteError at construction when the path cannot (or may not) be written.
    """

    def __init__(self, path: str | os.PathLike, chunk_size: int = 1 << 20,
                 max_chunk_duration: float | None = 1.0, compression: str = "zstd",
                 *, metadata: dict[str, str] | None = None,
                 time_source: str | None = None, overwrite: bool = False,
                 inputs: tuple | list = (), bag_dir: bool = False) -> None:
        if not isinstance(chunk_size, int) or isinstance(chunk_size, bool) or chunk_size < 1024:
            raise ValueError(f"chunk_size must be an integer >= 1024 bytes, got {chunk_size!r}")
        if max_chunk_duration is not None and not (float(max_chunk_duration) > 0.0):
            raise ValueError("max_chunk_duration must be a positive number of seconds or "
                             f"None, got {max_chunk_duration!r}")
        key = str(compression).lower()
        if key not in _COMPRESSIONS:
            raise ValueError(f"compression {compression!r} not supported; expected "
                             "'zstd', 'lz4' or 'none'")
        if not hasattr(Writer, "flush"):
            raise McapWriteError("the installed mcap package is too old (no Writer.flush); "
                                 "expected mcap >= 1.6")
        self.path = os.fspath(path)
        self.bag_dir = None
        self.overwrite = bool(overwrite)
        self._check_inputs(self.path, inputs)
        if bag_dir:
            self.bag_dir = self.path
            self.path = bag_layout(self.path, overwrite=self.overwrite)
            self._check_inputs(self.path, inputs)
        self.chunk_size = chunk_size
        self.max_chunk_duration = None if max_chunk_duration is None else float(max_chunk_duration)
        self.compression = "none" if key == "" else key
        self._lock = threading.RLock()
        self._closed = False
        self._error: BaseException | None = None
        self._channels: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._schemas: dict[str, int] = {}
        self._counts: dict[str, int] = {}
        self._given: dict[str, int] = {}
        self._chunk_bytes = 0
        self._chunk_first_log: int | None = None
        self._chunk_opened = 0.0
        self._chunks_written = 0
        self._good_offset = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

        self._fd = self._open(self.path)
        self._sink = _FileSink(self._fd)
        try:
            self._w = Writer(self._sink, chunk_size=1 << 62,   # chunks closed by us
                             compression=getattr(CompressionType, _COMPRESSIONS[key]))
            self._w.start(profile=PROFILE, library=_library_string())
            meta = dict(metadata or {})
            if time_source is not None:
                meta["log_time_source"] = str(time_source)
                meta["log_time"] = LOG_TIME_DOC
            if meta:
                self._w.add_metadata("ped_sim_ros", {str(k): str(v) for k, v in meta.items()})
        except OSError as exc:
            os.close(self._fd)
            self._unlink_quietly()
            raise McapWriteError(f"cannot write MCAP file {self.path!r}: {exc.strerror or exc}"
                                 " (expected a writable file on a disk with free space)") from exc
        self._good_offset = self._sink.pos
        _open_writers.add(self)
        if self.max_chunk_duration is not None:
            self._thread = threading.Thread(target=self._flush_loop, name="mcap-chunk-flush",
                                            daemon=True)
            self._thread.start()

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _check_inputs(path: str, inputs) -> None:
        """Refuse ``path`` if it is (or links to) one of the run's input files."""
        for inp in inputs or ():
            if inp is None:
                continue
            inp = os.fspath(inp)
            same = os.path.abspath(path) == os.path.abspath(inp)
            try:
                same = same or os.path.samefile(path, inp)
            except OSError:
                pass
            if same:
                raise McapWriteError(f"cannot record to {path!r}: it is an input of this run "
                                     f"({inp!r}); choose another output path")

    def _open(self, path: str) -> int:
        parent = os.path.dirname(os.path.abspath(path)) or "."
        if os.path.isdir(path):
            raise McapWriteError(f"cannot record to {path!r}: it is a directory "
                                 "(expected a file path such as run.mcap)")
        if not os.path.exists(parent):
            raise McapWriteError(f"cannot record to {path!r}: directory {parent!r} does not "
                                 "exist (expected an existing, writable directory)")
        if not os.path.isdir(parent):
            raise McapWriteError(f"cannot record to {path!r}: {parent!r} is not a directory "
                                 "(expected an existing, writable directory)")
        if os.path.lexists(path) and not self.overwrite:
            raise McapWriteError(f"cannot record to {path!r}: the file exists; refusing to "
                                 "overwrite it (pass --overwrite / overwrite=True)")
        excl = 0 if self.overwrite else os.O_EXCL
        flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | excl | getattr(os, "O_CLOEXEC", 0)
        try:
            fd = os.open(path, flags, 0o644)
        except FileExistsError:
            raise McapWriteError(f"cannot record to {path!r}: the file exists; refusing to "
                                 "overwrite it (pass --overwrite / overwrite=True)") from None
        except OSError as exc:
            raise McapWriteError(f"cannot open {path!r} for writing: {exc.strerror} "
                                 "(expected a writable file path)") from None
        try:
            st = os.fstat(fd)
            if (st.st_mode & 0o170000) == 0o100000:         # regular file: check space
                vfs = os.fstatvfs(fd)
                free = vfs.f_bavail * vfs.f_frsize
                if free < 2 * self.chunk_size:
                    raise McapWriteError(
                        f"not enough free disk space for {path!r}: {free} bytes free, "
                        f"expected at least {2 * self.chunk_size} (two chunks)")
        except McapWriteError:
            os.close(fd)
            self._unlink_quietly()
            raise
        except OSError:
            pass
        return fd

    def _unlink_quietly(self) -> None:
        try:
            if os.path.isfile(self.path) and os.path.getsize(self.path) <= len(MAGIC) + 256:
                os.unlink(self.path)
        except OSError:
            pass

    # ------------------------------------------------------------------ API
    def add_topic(self, topic: str, type_name: str, qos: Any = None, *,
                  definition: str | None = None) -> int:
        """Register ``topic`` (made absolute: ``/`` is prepended if missing) with its
        message type (``pkg/msg/Type``) and offered QoS (a QoSProfile, a list of them,
        or None). Returns the channel id; adding a topic again with the same type
        returns the same id. ``definition`` overrides the schema text."""
        topic = self._topic_name(topic)
        type_name = canonical_type_name(type_name)
        with self._lock:
            self._check_usable()
            if topic in self._channels:
                if self._types[topic] != type_name:
                    raise ValueError(f"topic {topic!r} was added as {self._types[topic]}, "
                                     f"not {type_name}")
                return self._channels[topic]
            out = RecordBuilder()                   # written now, outside any chunk
            if type_name not in self._schemas:
                text = definition if definition is not None else message_definition(type_name)
                data = text.encode("utf-8")
                sid = self._guard(self._w.register_schema, type_name, SCHEMA_ENCODING, data)
                self._schemas[type_name] = sid
                Schema(id=sid, name=type_name, encoding=SCHEMA_ENCODING, data=data).write(out)
            meta = {"offered_qos_profiles": "" if qos is None else qos_profiles_yaml(qos)}
            h = type_hash(type_name)
            if h:
                meta["topic_type_hash"] = h
            cid = self._guard(self._w.register_channel, topic, MESSAGE_ENCODING,
                              self._schemas[type_name], meta)
            Channel(id=cid, topic=topic, message_encoding=MESSAGE_ENCODING,
                    schema_id=self._schemas[type_name], metadata=meta).write(out)
            # mcap's Writer holds nothing outside its open chunk between calls, so
            # these bytes land between two chunks (offsets come from the sink).
            self._guard(self._sink.write, out.end())
            if self._chunk_first_log is None:
                self._good_offset = self._sink.pos
            self._channels[topic] = cid
            self._types[topic] = type_name
            self._counts[topic] = 0
            self._given[topic] = 0
            return cid

    def add_publisher(self, publisher: Any) -> int:
        """add_topic from an rclpy Publisher: its full topic name, type and QoS."""
        return self.add_topic(publisher.topic_name, type_name_of(publisher.msg_type),
                              publisher.qos_profile)

    def write(self, topic: str, data: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one message (its CDR bytes) to ``topic`` (added before)."""
        topic = self._topic_name(topic)
        with self._lock:
            if topic in self._given:
                self._given[topic] += 1
            self._check_usable()
            cid = self._channels.get(topic)
            if cid is None:
                raise KeyError(f"topic {topic!r} was not added to the recording; call "
                               "add_topic(topic, type_name, qos) first")
            log_time = int(log_time_ns)
            pub_time = log_time if publish_time_ns is None else int(publish_time_ns)
            if not (0 <= log_time < 2 ** 64 and 0 <= pub_time < 2 ** 64):
                raise ValueError(f"log/publish times must be uint64 nanoseconds, got "
                                 f"{log_time_ns!r}, {publish_time_ns!r}")
            if self._chunk_first_log is not None and self.max_chunk_duration is not None \
                    and log_time - self._chunk_first_log >= self.max_chunk_duration * NS:
                self._flush_chunk()             # a chunk spans < max_chunk_duration
            count = self._counts[topic]
            self._guard(self._w.add_message, cid, log_time, data, pub_time,
                        (count + 1) & 0xFFFFFFFF)
            self._counts[topic] = count + 1
            now = time.monotonic()
            if self._chunk_first_log is None:
                self._chunk_first_log = log_time
                self._chunk_opened = now
            self._chunk_bytes += len(data) + 40
            if self._chunk_bytes >= self.chunk_size or self._chunk_too_old(now):
                self._flush_chunk()

    def tap(self, topic: str, type_name: str, qos: Any, data: bytes, log_time_ns: int,
            publish_time_ns: int | None = None) -> None:
        """One call per published message, for ``SimNode(tap=writer.tap)``: adds the
        topic on first use, then writes ``data`` at ``log_time_ns`` (the sim time of
        the message); publish_time defaults to the wall time now."""
        with self._lock:
            if self._topic_name(topic) not in self._channels:
                self.add_topic(topic, type_name, qos)
            self.write(topic, data, log_time_ns,
                       time.time_ns() if publish_time_ns is None else publish_time_ns)

    def flush(self) -> None:
        """Write the open chunk now (it is then safe against a hard kill)."""
        with self._lock:
            self._check_usable()
            self._flush_chunk()

    def close(self) -> None:
        """Finish the file: last chunk, data end, summary, footer; fsync; close.
        Safe to call twice; after a write error it only releases the file."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._stop.set()
            _open_writers.discard(self)
            if self._error is None:
                try:
                    self._w.finish()
                    os.fsync(self._fd)
                except OSError as exc:
                    self._fail(exc, "finishing")
                finally:
                    self._close_fd()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        if self.bag_dir is not None and self._error is None:
            write_bag_metadata(self.path)

    def __enter__(self) -> "McapWriter":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # ------------------------------------------------------------------ state
    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        with self._lock:
            return dict(self._counts)

    @property
    def given_counts(self) -> dict[str, int]:
        """write() calls per topic (written + refused after an error)."""
        with self._lock:
            return dict(self._given)

    @property
    def message_count(self) -> int:
        with self._lock:
            return sum(self._counts.values())

    @property
    def bytes_written(self) -> int:
        return self._sink.pos

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def error(self) -> BaseException | None:
        """The I/O error that stopped the recording, if any."""
        return self._error

    # ------------------------------------------------------------------ internals
    @staticmethod
    def _topic_name(topic: str) -> str:
        if not isinstance(topic, str) or not topic.strip("/"):
            raise ValueError(f"topic name {topic!r} is not valid; expected e.g. '/pedestrians'")
        return absolute_topic(topic)

    def _check_usable(self) -> None:
        if self._error is not None:
            raise McapWriteError(f"recording to {self.path!r} stopped after an error: "
                                 f"{self._error}") from self._error
        if self._closed:
            raise McapWriteError(f"recording to {self.path!r} is closed")

    def _chunk_too_old(self, now: float) -> bool:
        """The open chunk's first message is max_chunk_duration wall seconds old
        (FIRST_CHUNK_S for the file's first chunk)."""
        if self.max_chunk_duration is None or self._chunk_first_log is None:
            return False
        limit = self.max_chunk_duration
        if self._chunks_written == 0:
            limit = min(limit, FIRST_CHUNK_S)
        return now - self._chunk_opened >= limit

    def _guard(self, fn: Callable, *args):
        try:
            return fn(*args)
        except OSError as exc:
            self._fail(exc, "writing")

    def _flush_chunk(self) -> None:
        if self._chunk_first_log is None:
            return
        self._guard(self._w.flush)
        self._good_offset = self._sink.pos
        self._chunks_written += 1
        self._chunk_bytes = 0
        self._chunk_first_log = None

    def _fail(self, exc: OSError, what: str) -> None:
        """Cut the file back to its last complete chunk, release it, raise."""
        self._error = exc
        self._closed = True
        self._stop.set()
        _open_writers.discard(self)
        try:
            os.ftruncate(self._fd, self._good_offset)
        except OSError:
            pass
        self._close_fd()
        raise McapWriteError(
            f"{what} {self.path!r} failed at byte {self._sink.pos}: "
            f"{exc.strerror or exc}; the file was cut back to its last complete chunk "
            f"(byte {self._good_offset}) and has no summary, so readers see it as "
            "truncated") from exc

    def _close_fd(self) -> None:
        if self._fd >= 0:
            try:
                os.close(self._fd)
            except OSError:
                pass
            self._fd = -1

    def _flush_loop(self) -> None:
        period = max(0.02, min(FLUSH_POLL_S, self.max_chunk_duration / 4.0))
        while not self._stop.wait(period):
            with self._lock:
                if self._closed or self._error is not None:
                    return
                if self._chunk_too_old(time.monotonic()):
                    try:
                        self._flush_chunk()
                    except McapWriteError:
                        return          # raised again to the next write() / flush()
