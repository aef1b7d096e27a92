"""What a damaged stretch of a recording cost, and how it is told.

A :class:`Loss` is a stretch of the data section that :class:`.scan.Scan` could not
read (or a record it repaired or skipped at no cost: ``offset == end``).
:func:`account` counts what was in it: from the summary's chunk index when there is a
usable one (every chunk's offset, its log-time range and its message index records),
else from the message index records written after every chunk (a (log time, offset)
pair per message, readable without the chunk) in and right after the stretch.
:func:`loss_text` is its one line for ``ped-sim info`` and the reader's warnings.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .format import OP_CHUNK, OP_MESSAGE_INDEX, Channel
from .probe import Probe


@dataclass
class Loss:
    """A stretch of the data section that could not be read, and what was in it."""
    offset: int                        # byte where the damage starts
    end: int                           # byte where reading went on (or the end)
    reason: str
    chunks: int = 0                    # chunk records in the stretch
    messages: int | None = None        # messages in them; None = not known
    by_channel: dict[int, int] = field(default_factory=dict)
    start_ns: int | None = None        # log-time range of the lost messages
    end_ns: int | None = None

    def add_times(self, t0: int, t1: int) -> None:
        self.start_ns = t0 if self.start_ns is None else min(self.start_ns, t0)
        self.end_ns = t1 if self.end_ns is None else max(self.end_ns, t1)


def _add_index(loss: Loss, found: tuple[int, list[int], int]) -> None:
    cid, times, _end = found
    loss.messages = (loss.messages or 0) + len(times)
    loss.by_channel[cid] = loss.by_channel.get(cid, 0) + len(times)
    if times:
        loss.add_times(min(times), max(times))


def account(loss: Loss, op: int, probe: Probe, chunk_index: dict[int, Any]) -> None:
    """Count what ``loss`` cost: chunks, messages per channel, log-time range (from
    ``chunk_index``, the summary's chunk indexes by offset, when there is one; else
    from the records in and after the stretch, read through ``probe``)."""
    if chunk_index:                           # the summary lists every chunk
        lost = [ci for off, ci in chunk_index.items()
                if loss.offset <= off < loss.end]
        loss.chunks = len(lost)
        known = True
        for ci in lost:
            loss.add_times(ci.message_start_time, ci.message_end_time)
            found = [probe.message_index_at(o) for o in ci.message_index_offsets.values()]
            if ci.message_index_offsets and all(found):
                for x in found:
                    _add_index(loss, x)
            else:
                known = False
        if lost and not known:
            loss.messages = None
        elif not lost:
            loss.messages = 0
        return
    # No summary: the message index records in the stretch and right after it.
    if probe.message_index_at(loss.offset, any_op=True) is not None:
        loss.messages = 0                     # a damaged index: nothing lost
        return
    head = probe.chunk_candidate(loss.offset, check_crc=False, any_op=True)
    loss.chunks = int(op == OP_CHUNK or head is not None)
    q = probe.find(bytes([OP_CHUNK]), loss.offset + 1, loss.end)
    while q >= 0:
        if probe.chunk_candidate(q, check_crc=False) is not None:
            loss.chunks += 1
        q = probe.find(bytes([OP_CHUNK]), q + 1, loss.end)
    q = probe.find(bytes([OP_MESSAGE_INDEX]), loss.offset + 1, loss.end)
    while q >= 0:
        found = probe.message_index_at(q)
        if found is not None:
            _add_index(loss, found)
            q = probe.find(bytes([OP_MESSAGE_INDEX]), found[2], loss.end)
        else:
            q = probe.find(bytes([OP_MESSAGE_INDEX]), q + 1, loss.end)
    q = loss.end if loss.chunks else probe.size
    while q < probe.size:                     # the lost chunk's own indexes
        found = probe.message_index_at(q)
        if found is None:
            break
        _add_index(loss, found)
        q = found[2]
    if loss.messages is None and loss.chunks == 0:
        loss.messages = 0
    if loss.messages is None and head is not None:   # the head's claim, unchecked
        loss.add_times(head.start, head.end)


def _ns_text(ns: int) -> str:
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def loss_text(loss: Loss, channels: dict[int, Channel]) -> str:
    """One line: where, why, and what was lost."""
    if loss.offset == loss.end:
        return loss.reason                         # repaired or skipped: nothing lost
    if loss.messages is None:
        what = "an unknown number of messages"
    else:
        per = ", ".join(f"{channels[c].topic if c in channels else f'channel {c}'} {n}"
                        for c, n in sorted(loss.by_channel.items()))
        what = f"{loss.messages} messages" + (f" ({per})" if per else "")
    span = (f", log time {_ns_text(loss.start_ns)}..{_ns_text(loss.end_ns)} s"
            if loss.start_ns is not None else "")
    return (f"{loss.reason}; skipped bytes {loss.offset}..{loss.end}: {loss.chunks} "
            f"chunk{'s' if loss.chunks != 1 else ''}, {what}{span}")
