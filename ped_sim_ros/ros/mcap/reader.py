"""Reading recordings: messages in log-time order, and what survives of a damaged file.

:func:`iter_messages` yields the messages of a recording as the CDR bytes recorded,
in log-time order as ``ros2 bag play`` (and mcap's reader, ``log_time_order=True``)
plays them: MCAP does not require log times to grow through the file (several
writers, late arrivals), and a replay in file order would make ``/clock`` run
backwards. Messages with equal log times keep their file order.

The messages come from :class:`.scan.Scan`, which checks every chunk's CRC, skips
damaged chunks and goes on after them (its docstring says how), so a damaged file
plays everything that can be read; each problem is reported once, through
``on_problem`` or a :class:`McapReadWarning`.

Log-time order costs two passes over the file. The first notes, for every readable
chunk (or top-level message), its offset and the log-time range of the messages
wanted from it; the second reads them again in file order and merges: a message is
released once no chunk still to be read holds an earlier one (the minimum start of
the chunks left). When the chunks do not overlap (the usual case) nothing waits;
otherwise only the overlapping messages are held in memory.
"""
from __future__ import annotations

import heapq
import os
import warnings
from typing import Any, Callable, Iterable, Iterator, NamedTuple

from .bag import recording_file
from .errors import McapReadWarning
from .format import MESSAGE_ENCODING, SCHEMA_ENCODING
from .scan import Loss, Scan
from .types import absolute_topic, is_importable

__all__ = ["RecordedMessage", "iter_messages", "read_summary", "Scan", "Loss"]


class RecordedMessage(NamedTuple):
    """One message of a recording, as :func:`iter_messages` yields it."""
    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    qos_yaml: str


def read_summary(path: str) -> tuple[Any, Any] | None:
    """mcap's own (summary, header) of a file (schemas, channels, statistics, chunk
    indexes) when its summary is present and its CRC matches, else None."""
    scan = Scan(path)
    try:
        return (scan.summary, scan.summary_header) if scan.summary is not None else None
    finally:
        scan.close()


def _warn(on_problem: Callable[[str], None] | None, text: str) -> None:
    if on_problem is not None:
        on_problem(text)
    else:
        warnings.warn(text, McapReadWarning, stacklevel=3)


def _log_time_order(scan: Scan, want: Callable[[int, int], bool]
                    ) -> Iterator[tuple[int, int, int, bytes]]:
    """The wanted messages of ``scan`` merged into log-time order (module docstring)."""
    units = []                                    # (offset, first log, last log)
    ordered = True
    last = None
    logs: list[int] = []

    def note(cid: int, log: int) -> bool:         # pass 1 copies no message data
        if want(cid, log):
            logs.append(log)
        return False
    for offset, _none in scan.units(note):
        if not logs:
            continue
        lo, hi = min(logs), max(logs)
        if ordered and (logs != sorted(logs) or (last is not None and lo < last)):
            ordered = False
        last = hi if last is None else max(last, hi)
        units.append((offset, lo, hi))
        logs.clear()
    if ordered:
        for offset, _lo, _hi in units:
            yield from scan.unit_at(offset, want)
        return
    later_min = [0] * len(units)                  # min first log of units i+1..
    bound = None
    for i in range(len(units) - 1, -1, -1):
        later_min[i] = bound
        bound = units[i][1] if bound is None else min(bound, units[i][1])
    heap: list = []
    seq = 0
    for i, (offset, _lo, _hi) in enumerate(units):
        for m in scan.unit_at(offset, want):
            heapq.heappush(heap, (m[1], seq, m))
            seq += 1
        limit = later_min[i]
        while heap and (limit is None or heap[0][0] <= limit):
            yield heapq.heappop(heap)[2]


def iter_messages(path: str | os.PathLike, topics: Iterable[str] | None = None,
                  start_ns: int | None = None, *,
                  on_problem: Callable[[str], None] | None = None,
                  require_importable: bool = False,
                  log_time_order: bool = True) -> Iterator[RecordedMessage]:
    """Yield the messages of a recording as :class:`RecordedMessage`
    ``(topic, type_name, cdr_bytes, log_time_ns, qos_yaml)``, in log-time order
    (``log_time_order=False``: file order, one pass).

    path: an MCAP file, or a rosbag2 directory holding one (:func:`.bag.recording_file`).
    topics: only these topics (None = all). start_ns: skip messages logged before
    this absolute log time (ns). A damaged or truncated file yields every message
    that can be read; each problem (byte offset, what was skipped) is reported with a
    :class:`McapReadWarning` or a call of ``on_problem(text)``. Channels that are not
    ros2msg/cdr (or, with ``require_importable``, whose type has no Python class
    here) are skipped with a warning. Raises McapReadError if the file is not MCAP.
    """
    path = recording_file(path)
    wanted = None if topics is None else {absolute_topic(t) for t in topics}
    scan = Scan(path)
    decision: dict[int, tuple | None] = {}

    def resolve(cid: int):
        if cid in decision:
            return decision[cid]
        ch = scan.channels[cid]
        result = None
        if wanted is None or ch.topic in wanted:
            sch = scan.schemas.get(ch.schema_id)
            if sch is None or sch.encoding != SCHEMA_ENCODING or \
                    ch.message_encoding != MESSAGE_ENCODING:
                enc = "no schema" if sch is None else f"schema encoding {sch.encoding!r}"
                _warn(on_problem, f"{path}: skipping topic {ch.topic!r} ({enc}, message "
                                  f"encoding {ch.message_encoding!r}; expected "
                                  f"{SCHEMA_ENCODING!r}/{MESSAGE_ENCODING!r})")
            elif require_importable and not is_importable(sch.name):
                _warn(on_problem, f"{path}: skipping topic {ch.topic!r}: message type "
                                  f"{sch.name!r} is not installed here")
            else:
                result = (ch.topic, sch.name, ch.metadata.get("offered_qos_profiles", ""))
        decision[cid] = result
        return result

    def want(cid: int, log: int) -> bool:
        return (start_ns is None or log >= start_ns) and resolve(cid) is not None

    try:
        if log_time_order:
            source = _log_time_order(scan, want)
        else:
            skip = None
            if scan.summary is not None and start_ns is not None:
                def skip(_start: int, end: int) -> bool:
                    return end < start_ns
            source = scan.records(want, skip)
        for cid, log, _pub, data in source:
            topic, type_name, qos = decision[cid]
            yield RecordedMessage(topic, type_name, data, log, qos)
        for _offset, text in scan.problems:
            _warn(on_problem, f"{path}: {text}")
        if scan.unknown_channel:
            _warn(on_problem, f"{path}: {scan.unknown_channel} messages skipped: their "
                              "channel record was in a damaged part of the file")
    finally:
        scan.close()

