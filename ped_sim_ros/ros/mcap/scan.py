"""Walking a recording's data section record by record, through damage.

:class:`Scan` reads an MCAP file from its start without trusting anything that is not
checked: every chunk's size and CRC are verified before a message in it is used
(:func:`.format.chunk_records`), and the summary is used only when its own CRC (in
the footer) matches. A record that fails a check is a :class:`Loss`; reading goes
on at the next record that is known to be good:

1. with a usable summary, at the next chunk its chunk index lists (every chunk's
   offset is there);
2. without one, at the end the bad record claims if a plausible record starts
   there (its length field was intact: the damage was inside its body);
3. otherwise at the next chunk found by an opcode scan: a byte 0x06 whose length
   fits the file, whose chunk head is well formed (known compression, the length
   of its records field agrees with the record length) and whose records pass the
   size and CRC check; or the data-end record, whichever comes first.

So one flipped bit loses the one chunk it hit, not the rest of the file. What each
loss cost is counted from the message index records written after every chunk (a
(log time, offset) pair per message, readable without the chunk), or from the
summary's chunk index: chunks, messages per channel, and their log-time range.

A file that simply stops (a hard-killed recorder, a full disk) ends with a record
that runs past the end of the file and nothing good after it: that is
``truncated``, not a loss (nothing after that byte was ever written completely).

The file is read with ``os.pread`` (not mmap: a recorder may be cutting the file
back after a write error while we read it, and a mapped page past the new end
would kill the reader with SIGBUS).
"""
from __future__ import annotations

import bisect
import os
import struct
import zlib
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

from mcap.reader import make_reader

from .errors import McapReadError
from .format import (CHUNK_HEAD_MAX, FOOTER_LEN, MAGIC, MAX_RECORD, OP_CHANNEL, OP_CHUNK,
                     OP_DATA_END, OP_FOOTER, OP_HEADER, OP_MESSAGE, OP_METADATA, OP_NAMES,
                     OP_SCHEMA, RECORD_HEAD_LEN, Buf, Channel, Corrupt, Schema, chunk_records,
                     compression_label, decompress, read_channel, read_chunk_head, read_header,
                     read_message, read_metadata, read_schema, record_head)

OP_MESSAGE_INDEX = 7
#: Opcodes of records that may follow the data-end record (the summary section).
SUMMARY_OPS = frozenset({2, 3, 4, 8, 10, 11, 13, 14})
KNOWN_COMPRESSIONS = ("", "zstd", "lz4")
_BLOCK = 1 << 20                      # bytes per read while searching for a record
_DATA_END = bytes([OP_DATA_END]) + struct.pack("<Q", 4)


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


class _File:
    """Positional reads (and a block-wise search) on an open file."""

    def __init__(self, path: str) -> None:
        self.fd = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
        self.size = os.fstat(self.fd).st_size

    def read(self, offset: int, n: int) -> bytes:
        n = max(0, min(n, self.size - offset))
        parts, got = [], 0
        while got < n:
            b = os.pread(self.fd, n - got, offset + got)
            if not b:
                break
            parts.append(b)
            got += len(b)
        return b"".join(parts)

    def find(self, pattern: bytes, start: int, end: int) -> int:
        """First offset in [start, end) where ``pattern`` begins, or -1."""
        pos = start
        while pos < end:
            data = self.read(pos, _BLOCK + len(pattern) - 1)
            i = data.find(pattern)
            if 0 <= i and pos + i < end:
                return pos + i
            if len(data) < len(pattern):
                return -1
            pos += _BLOCK
        return -1

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


OP_ATTACHMENT = 9
#: Summary-section records: in the data section they can only be damage.
DATA_SECTION_NEVER = frozenset({8, 10, 11, 13, 14})


def _exact(b: Buf, rec) -> None:
    """The fields read from a record must fill it exactly (else its length, or a
    length inside it, was damaged)."""
    if b.i != len(rec):
        raise Corrupt(f"its fields fill {b.i} of its {len(rec)} bytes")


def _plausible_op(op: int) -> bool:
    """An opcode a record may have (1..15 are defined, >= 0x80 private)."""
    return 1 <= op <= 0x0F or op >= 0x80


class Scan:
    """Reads a recording's data section record by record (see the module docstring).

    After (or during) :meth:`records` / :meth:`units`: ``schemas``, ``channels``,
    ``header``, ``metadata``, ``chunk_count``, ``compressions``, ``losses`` (list of
    :class:`Loss`), ``truncated`` (+ ``truncated_at``, ``truncated_reason``),
    ``unknown_channel`` (messages of a channel whose record was lost), and from the
    footer ``footer_ok``, ``summary`` (mcap's Summary, or None), ``summary_problem``.
    """

    def __init__(self, path: str | os.PathLike, use_summary: bool = True) -> None:
        self.path = os.fspath(path)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.header: tuple[str, str] | None = None
        self.metadata: dict[str, dict] = {}
        self.compressions: set[str] = set()
        self.chunk_count = 0
        self.losses: list[Loss] = []
        self.truncated = False
        self.truncated_at: int | None = None
        self.truncated_reason: str | None = None
        self.unknown_channel = 0
        self.data_end = False
        self.footer_ok = False
        self.summary_start = 0
        self.summary: Any = None
        self.summary_header: Any = None
        self.summary_problem: str | None = None
        self.magic_problem: str | None = None
        self._trusted_schemas: set[int] = set()    # from the summary or a checked chunk
        self._trusted_channels: set[int] = set()
        self._chunk_starts: list[int] = []
        self._chunk_index: dict[int, Any] = {}
        try:
            self._f = _File(self.path)
        except OSError as exc:
            raise McapReadError(f"cannot read {self.path!r}: {exc.strerror}") from exc
        self.size = self._f.size
        if self.size == 0:
            self._f.close()
            raise McapReadError(f"{self.path!r} is empty (0 bytes): not an MCAP recording")
        self._check_magic()
        self._check_footer()
        if use_summary and self.footer_ok:
            self._load_summary()

    def close(self) -> None:
        self._f.close()

    # ------------------------------------------------------------------ file ends
    def _check_magic(self) -> None:
        head = self._f.read(0, len(MAGIC))
        if head == MAGIC:
            return
        # One damaged bit in the magic is still this file (the rest is checked
        # anyway) if the closing magic or a header record vouches for it.
        tail = self._f.read(self.size - len(MAGIC), len(MAGIC))
        flipped = sum(bin(a ^ b).count("1") for a, b in zip(head, MAGIC))
        nxt = self._f.read(len(MAGIC), RECORD_HEAD_LEN)
        header_next = len(nxt) == RECORD_HEAD_LEN and record_head(nxt)[0] == OP_HEADER \
            and 2 * len(MAGIC) + record_head(nxt)[1] <= self.size
        if len(head) == len(MAGIC) and flipped == 1 and (tail == MAGIC or header_next):
            self.magic_problem = "the file's leading magic has one damaged bit"
            return
        self._f.close()
        raise McapReadError(
            f"{self.path!r} is not an MCAP file: it starts with {head[:8]!r}, expected "
            f"the MCAP magic {MAGIC!r}")

    def _check_footer(self) -> None:
        """Footer record + closing magic at the end of the file -> footer_ok."""
        if self.size < 2 * len(MAGIC) + FOOTER_LEN:
            return
        at = self.size - len(MAGIC) - FOOTER_LEN
        tail = self._f.read(at, FOOTER_LEN + len(MAGIC))
        op, length = record_head(tail[:RECORD_HEAD_LEN])
        if tail[-len(MAGIC):] != MAGIC or op != OP_FOOTER or length != 20:
            return
        self.footer_ok = True
        self.summary_start, self._summary_offset_start, self._summary_crc = \
            struct.unpack_from("<QQI", tail, RECORD_HEAD_LEN)
        self._footer_at = at

    def _load_summary(self) -> None:
        """The summary (mcap's parser), if its CRC matches; else summary_problem."""
        start = self.summary_start
        if start == 0:
            self.summary_problem = "the file has no summary section"
            return
        if not (len(MAGIC) <= start <= self._footer_at):
            self.summary_problem = (f"the footer points the summary at byte {start}, "
                                    "outside the file")
            return
        if self._summary_crc:
            data = self._f.read(start, self._footer_at + RECORD_HEAD_LEN + 16 - start)
            if zlib.crc32(data) != self._summary_crc:
                self.summary_problem = (f"the summary section (byte {start} on) is damaged "
                                        "(CRC mismatch): not used")
                return
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f)
                summary = reader.get_summary()
                header = reader.get_header()
        except Exception as exc:  # noqa: BLE001 - any failure: read without it
            self.summary_problem = f"the summary section is unreadable ({exc})"
            return
        if summary is None:
            self.summary_problem = "the summary section is unreadable"
            return
        self.summary, self.summary_header = summary, header
        for s in summary.schemas.values():
            self.schemas[s.id] = Schema(s.id, s.name, s.encoding, s.data)
        for c in summary.channels.values():
            self.channels[c.id] = Channel(c.id, c.schema_id, c.topic, c.message_encoding,
                                          dict(c.metadata))
        self._trusted_schemas.update(self.schemas)
        self._trusted_channels.update(self.channels)
        self._chunk_index = {ci.chunk_start_offset: ci for ci in summary.chunk_indexes}
        self._chunk_starts = sorted(self._chunk_index)

    # ------------------------------------------------------------------ reading
    def _count_chunk(self, compression: str) -> None:
        self.chunk_count += 1
        self.compressions.add(compression_label(compression))

    def _inner(self, rec: bytes | memoryview, want: Callable[[int, int], bool] | None,
               verified: bool = False):
        """Schema/channel/message records inside a chunk (or at top level).

        A schema or channel from a CRC-checked chunk (``verified``) or the summary
        replaces an unchecked copy of the same id (a top-level record, which a flipped
        bit could have changed unnoticed); otherwise the first copy stays."""
        b = Buf(memoryview(rec))
        out = []
        while b.i < len(rec):
            op = b.u("B")
            length = b.u("Q")
            body = Buf(b.take(length))
            if op == OP_SCHEMA:
                s = read_schema(body)
                _exact(body, body.b)
                if verified and s.id not in self._trusted_schemas:
                    self.schemas[s.id] = s
                    self._trusted_schemas.add(s.id)
                else:
                    self.schemas.setdefault(s.id, s)
            elif op == OP_CHANNEL:
                c = read_channel(body)
                _exact(body, body.b)
                if verified and c.id not in self._trusted_channels:
                    self.channels[c.id] = c
                    self._trusted_channels.add(c.id)
                else:
                    self.channels.setdefault(c.id, c)
            elif op == OP_MESSAGE:
                cid, log, pub, data = read_message(body)
                if cid not in self.channels:
                    self.unknown_channel += 1
                elif want is None or want(cid, log):
                    out.append((cid, log, pub, bytes(data)))
            elif op == 0:
                raise Corrupt("record with opcode 0 (invalid)")
        return out

    def records(self, want: Callable[[int, int], bool] | None = None,
                skip_chunk: Callable[[int, int], bool] | None = None
                ) -> Iterator[tuple[int, int, int, bytes]]:
        """Yield (channel id, log time, publish time, data) in file order, over every
        readable record (see the module docstring for what is skipped).

        want(channel id, log time): only the messages it accepts are copied out.
        skip_chunk(start, end): chunks (by their log-time span) not to decompress."""
        for _offset, msgs in self.units(want, skip_chunk):
            yield from msgs

    def units(self, want: Callable[[int, int], bool] | None = None,
              skip_chunk: Callable[[int, int], bool] | None = None
              ) -> Iterator[tuple[int, list]]:
        """Yield (offset, messages) per readable chunk or top-level message record,
        in file order; :meth:`unit_at` reads one of them again."""
        f = self._f
        pos = len(MAGIC)
        while True:
            if pos >= self.size:
                if not self.data_end:
                    self._truncate(pos, f"the file ends at byte {pos} without a data-end "
                                        "record or summary (recording was interrupted: "
                                        "truncated)")
                return
            hdr = f.read(pos, RECORD_HEAD_LEN)
            if len(hdr) < RECORD_HEAD_LEN:
                self._truncate(pos, f"truncated record header at byte {pos} "
                                    f"({len(hdr)} of {RECORD_HEAD_LEN} bytes)")
                return
            op, length = record_head(hdr)
            name = OP_NAMES.get(op, f"opcode 0x{op:02x}")
            end = pos + RECORD_HEAD_LEN + length
            problem, claimed = None, None
            if not _plausible_op(op) or length > MAX_RECORD:
                problem = f"corrupt record at byte {pos}: {name} claims {length} bytes"
            elif end > self.size:
                problem = (f"truncated {name} record at byte {pos}: {length} bytes "
                           f"announced, {self.size - pos - RECORD_HEAD_LEN} present "
                           "(recording was interrupted)")
            elif op == OP_FOOTER and pos != self.size - len(MAGIC) - FOOTER_LEN:
                problem, claimed = f"corrupt record at byte {pos}: a footer inside the file", end
            elif op == OP_DATA_END and (length != 4 or not self._data_end_candidate(pos)):
                problem, claimed = (f"corrupt record at byte {pos}: a data-end record "
                                    "that does not end the data section"), end
            elif op != OP_CHUNK and pos in self._chunk_index:
                problem, claimed = (f"corrupt record at byte {pos}: the chunk index lists a "
                                    f"chunk there, the file has {name}"), end
            if problem is None and op == OP_MESSAGE_INDEX and \
                    self._message_index_at(pos) is None:
                problem, claimed = (f"corrupt {name} record at byte {pos}: not a "
                                    "well-formed message index"), end
            if problem is None and op in DATA_SECTION_NEVER:
                problem, claimed = (f"corrupt record at byte {pos}: {name} does not belong "
                                    "in the data section"), end
            if problem is None and op == OP_ATTACHMENT and not self._attachment_ok(pos, length):
                problem, claimed = (f"corrupt {name} record at byte {pos}: its fields "
                                    "disagree with its length"), end
            if (op != OP_CHUNK or problem is not None) and \
                    self._chunk_candidate(pos, True, any_op=True):
                if op != OP_CHUNK:                   # a chunk with a damaged opcode
                    self._note(pos, f"corrupt record at byte {pos}: {name} whose body is "
                                    "a good chunk (damaged opcode): read as the chunk")
                op, problem = OP_CHUNK, None         # (a bad length: noted when read)
            if problem is not None:
                pos = self._recover(pos, claimed, problem, op,
                                    runs_past_end=end > self.size and claimed is None)
                if pos is None:
                    return
                continue
            if op == OP_FOOTER:
                return
            try:
                if op == OP_CHUNK:
                    if skip_chunk is not None:
                        found = self._chunk_at(pos, check_crc=False, any_op=True)
                        if found is not None and found[2] == length and \
                                skip_chunk(found[0].start, found[0].end):
                            self._count_chunk(found[0].compression)
                            pos = end
                            continue
                    found = self._chunk_at(pos, any_op=True)
                    if found is None:
                        raise Corrupt(self._chunk_problem(pos, length))
                    head, records, total = found
                    if total != length:
                        self._note(pos, f"corrupt chunk record at byte {pos}: its length "
                                        f"field says {length} bytes, its records {total}: "
                                        "read by its records")
                        end = pos + RECORD_HEAD_LEN + total
                    msgs = self._inner(records, want, bool(head.crc))
                    self._count_chunk(head.compression)
                    yield pos, msgs
                    pos = end
                    continue
                if op == OP_MESSAGE and self._message_index_at(pos, any_op=True):
                    # Our writer puts every message in a chunk: a "message" shaped
                    # exactly like a message index is one with a damaged opcode.
                    self._note(pos, f"corrupt record at byte {pos}: a message index with "
                                    "a damaged opcode (skipped as an index)")
                    pos = end
                    continue
                if op == OP_MESSAGE and self._channel_shaped(pos, length):
                    # ... and one shaped exactly like a channel record (opcode 4 -> 5).
                    self._note(pos, f"corrupt record at byte {pos}: a channel record with "
                                    "a damaged opcode (read as the channel)")
                    self._inner(bytes([OP_CHANNEL]) + hdr[1:]
                                + f.read(pos + RECORD_HEAD_LEN, length), None)
                    pos = end
                    continue
                if op not in (OP_CHUNK, OP_MESSAGE_INDEX):
                    rec = f.read(pos + RECORD_HEAD_LEN, length)
                    if op in (OP_SCHEMA, OP_CHANNEL):
                        self._inner(hdr + rec, want)
                    elif op == OP_MESSAGE:
                        yield pos, self._inner(hdr + rec, want)
                    elif op == OP_HEADER:
                        b = Buf(rec)
                        header = read_header(b)
                        _exact(b, rec)
                        self.header = header
                    elif op == OP_METADATA:
                        b = Buf(rec)
                        mname, meta = read_metadata(b)
                        _exact(b, rec)
                        self.metadata[mname] = meta
                    elif op == OP_DATA_END:
                        self.data_end = True
                        return
            except Corrupt as exc:
                pos = self._recover(pos, end, f"corrupt {name} record at byte {pos}: {exc}",
                                    op)
                if pos is None:
                    return
                continue
            pos = end

    def _chunk_problem(self, pos: int, length: int) -> str:
        """Why the chunk at ``pos`` does not read (for the loss report)."""
        body = self._f.read(pos + RECORD_HEAD_LEN, length)
        try:
            chunk_records(body, read_chunk_head(Buf(body)))
        except Corrupt as exc:
            return str(exc)
        return "its head or length fields are inconsistent"

    def _note(self, pos: int, reason: str) -> None:
        """Damage that cost nothing (a record repaired or skipped safely)."""
        self.losses.append(Loss(pos, pos, reason, messages=0))

    def unit_at(self, offset: int, want: Callable[[int, int], bool] | None = None) -> list:
        """The messages of the chunk or message record at ``offset`` (one that
        :meth:`units` yielded), read again; [] if it no longer reads."""
        hdr = self._f.read(offset, RECORD_HEAD_LEN)
        if len(hdr) < RECORD_HEAD_LEN:
            return []
        op, length = record_head(hdr)
        try:
            found = self._chunk_at(offset, any_op=True)
            if found is not None:
                return self._inner(found[1], want, bool(found[0].crc))
            return self._inner(hdr + self._f.read(offset + RECORD_HEAD_LEN, length), want)
        except Corrupt:
            return []

    # ------------------------------------------------------------------ damage
    def _truncate(self, pos: int, reason: str) -> None:
        self.truncated, self.truncated_at, self.truncated_reason = True, pos, reason

    def _recover(self, pos: int, claimed_end: int | None, reason: str, op: int,
                 runs_past_end: bool = False) -> int | None:
        """Where reading goes on after the bad record at ``pos`` (None: nowhere);
        the stretch in between is recorded as a Loss, or as the truncation."""
        nxt = None
        if self._chunk_starts:
            i = bisect.bisect_right(self._chunk_starts, pos)
            if i < len(self._chunk_starts):
                nxt = self._chunk_starts[i]
        if nxt is None:
            # The earliest of: the end the record claims (if a record starts there;
            # the damage was inside its body) and the next good chunk or data end
            # (which is before it if the claimed length itself was damaged).
            found = self._resync(pos + 1)
            if claimed_end is not None and self._plausible_at(claimed_end) and \
                    (found is None or claimed_end <= found):
                found = claimed_end
            nxt = found
        if nxt is None and runs_past_end:
            self._truncate(pos, reason)            # the recording simply stops here
            return None
        loss = Loss(pos, self.size if nxt is None else nxt, reason)
        self._account(loss, op)
        self.losses.append(loss)
        if nxt is None and not self.footer_ok:
            self._truncate(pos, reason)
        return nxt

    def _plausible_at(self, pos: int) -> bool:
        """A record (known opcode, length within the file) starts at ``pos``, or the
        file ends there."""
        if pos == self.size:
            return True
        hdr = self._f.read(pos, RECORD_HEAD_LEN)
        if len(hdr) < RECORD_HEAD_LEN:
            return False
        op, length = record_head(hdr)
        return _plausible_op(op) and pos + RECORD_HEAD_LEN + length <= self.size

    def _chunk_at(self, q: int, check_crc: bool = True, any_op: bool = False
                  ) -> tuple[Any, bytes | None, int] | None:
        """(head, records, record length) of a chunk starting at ``q``, else None.

        The chunk head (not covered by the CRC) must be well formed: known
        compression, start <= end, a sane size, its records inside the file. The
        record's own length field is tried first, then the records-length field
        inside the chunk, so a damaged length field does not lose a good chunk. With check_crc the
        records must decompress to the size given and match the CRC (records is
        None without). any_op: whatever the opcode byte says."""
        hdr = self._f.read(q, RECORD_HEAD_LEN)
        if len(hdr) < RECORD_HEAD_LEN:
            return None
        op, claimed = record_head(hdr)
        if op != OP_CHUNK and not any_op:
            return None
        raw = self._f.read(q + RECORD_HEAD_LEN, CHUNK_HEAD_MAX)
        try:
            b = Buf(raw)
            head = read_chunk_head(b)
            records_len = b.u("Q")
        except Corrupt:
            return None
        if head.compression not in KNOWN_COMPRESSIONS or head.start > head.end \
                or head.size > MAX_RECORD:
            return None
        # Which length: the record's own length field, or the records-length field
        # inside the chunk (either may carry the damaged bit). Preferred: the one
        # after which a record (or the end of the file) follows, the record's own
        # first; a compressed frame followed by stray bytes still decompresses, so a
        # length that passes the CRC is not proof enough on its own.
        outer = claimed - head.records_at - 8
        fallback = None
        for n in (outer, records_len) if records_len != outer else (outer,):
            total = head.records_at + 8 + n
            if n < 0 or q + RECORD_HEAD_LEN + total > self.size:
                continue
            followed = self._plausible_at(q + RECORD_HEAD_LEN + total)
            if not check_crc:
                if followed:
                    return head, None, total
                fallback = fallback or (head, None, total)
                continue
            start = q + RECORD_HEAD_LEN + head.records_at + 8
            try:
                data = decompress(head.compression, self._f.read(start, n), head.size)
            except Corrupt:
                continue
            if len(data) == head.size and (not head.crc or zlib.crc32(data) == head.crc):
                if followed:
                    return head, data, total
                if n == outer:                   # the next record may be the damage
                    fallback = fallback or (head, data, total)
        return fallback

    def _chunk_candidate(self, q: int, check_crc: bool, any_op: bool = False) -> Any:
        """The chunk head at ``q`` if a good chunk record starts there (see _chunk_at)."""
        found = self._chunk_at(q, check_crc, any_op)
        return None if found is None else found[0]

    def _channel_shaped(self, pos: int, length: int) -> bool:
        """The record at ``pos`` parses exactly as a channel record (whatever its
        opcode says): a topic, a message encoding and a metadata map filling it."""
        rec = self._f.read(pos + RECORD_HEAD_LEN, length)
        try:
            b = Buf(rec)
            c = read_channel(b)
            _exact(b, rec)
        except Corrupt:
            return False
        return c.topic.startswith("/") and c.message_encoding.isprintable()

    def _attachment_ok(self, pos: int, length: int) -> bool:
        """An attachment record's fields (times, name, media type, data, CRC) add up
        to its length."""
        try:
            b = Buf(self._f.read(pos + RECORD_HEAD_LEN, min(length, 1 << 16)))
            b.u("Q")
            b.u("Q")
            b.string()
            b.string()
            n = b.u("Q")
        except Corrupt:
            return False
        return b.i + n + 4 == length

    def _data_end_candidate(self, q: int) -> bool:
        """A data-end record at ``q``, followed by the summary, the footer or the end."""
        after = q + RECORD_HEAD_LEN + 4
        if after > self.size:
            return False
        if self.footer_ok and self.summary_start:
            return after == self.summary_start
        if after == self.size:
            return True
        nxt = self._f.read(after, 1)
        return bool(nxt) and nxt[0] in SUMMARY_OPS

    def _resync(self, start: int) -> int | None:
        """The next good chunk or data-end record at or after ``start`` (opcode scan)."""
        limit = self.summary_start if self.footer_ok and self.summary_start else self.size
        end_at = self._f.find(_DATA_END, start, limit)
        while end_at >= 0 and not self._data_end_candidate(end_at):
            end_at = self._f.find(_DATA_END, end_at + 1, limit)
        stop = end_at if end_at >= 0 else limit
        q = self._f.find(bytes([OP_CHUNK]), start, stop)
        while q >= 0:
            if self._chunk_candidate(q, check_crc=True) is not None:
                return q
            q = self._f.find(bytes([OP_CHUNK]), q + 1, stop)
        return end_at if end_at >= 0 else None

    def _message_index_at(self, q: int, any_op: bool = False
                          ) -> tuple[int, list[int], int] | None:
        """(channel id, log times, end offset) of a well-formed message index record
        at ``q``, else None (any_op: whatever its opcode byte says)."""
        hdr = self._f.read(q, RECORD_HEAD_LEN + 6)
        if len(hdr) < RECORD_HEAD_LEN + 6:
            return None
        op, length = record_head(hdr[:RECORD_HEAD_LEN])
        if (op != OP_MESSAGE_INDEX and not any_op) or length < 6 or length > MAX_RECORD \
                or q + RECORD_HEAD_LEN + length > self.size:
            return None
        cid, n_bytes = struct.unpack_from("<HI", hdr, RECORD_HEAD_LEN)
        if n_bytes != length - 6 or n_bytes % 16:
            return None
        body = self._f.read(q + RECORD_HEAD_LEN + 6, n_bytes)
        times = [t for t, _ in struct.iter_unpack("<QQ", body)]
        return cid, times, q + RECORD_HEAD_LEN + length

    def _add_index(self, loss: Loss, found: tuple[int, list[int], int]) -> None:
        cid, times, _end = found
        loss.messages = (loss.messages or 0) + len(times)
        loss.by_channel[cid] = loss.by_channel.get(cid, 0) + len(times)
        if times:
            loss.add_times(min(times), max(times))

    def _account(self, loss: Loss, op: int) -> None:
        """Count what ``loss`` cost: chunks, messages per channel, log-time range."""
        if self._chunk_index:                       # the summary lists every chunk
            lost = [ci for off, ci in self._chunk_index.items()
                    if loss.offset <= off < loss.end]
            loss.chunks = len(lost)
            known = True
            for ci in lost:
                loss.add_times(ci.message_start_time, ci.message_end_time)
                found = [self._message_index_at(o) for o in ci.message_index_offsets.values()]
                if ci.message_index_offsets and all(found):
                    for x in found:
                        self._add_index(loss, x)
                else:
                    known = False
            if lost and not known:
                loss.messages = None
            elif not lost:
                loss.messages = 0
            return
        # No summary: the message index records in the stretch and right after it.
        if self._message_index_at(loss.offset, any_op=True) is not None:
            loss.messages = 0                       # a damaged index: nothing lost
            return
        head = self._chunk_candidate(loss.offset, check_crc=False, any_op=True)
        loss.chunks = int(op == OP_CHUNK or head is not None)
        q = self._f.find(bytes([OP_CHUNK]), loss.offset + 1, loss.end)
        while q >= 0:
            if self._chunk_candidate(q, check_crc=False) is not None:
                loss.chunks += 1
            q = self._f.find(bytes([OP_CHUNK]), q + 1, loss.end)
        q = self._f.find(bytes([OP_MESSAGE_INDEX]), loss.offset + 1, loss.end)
        while q >= 0:
            found = self._message_index_at(q)
            if found is not None:
                self._add_index(loss, found)
                q = self._f.find(bytes([OP_MESSAGE_INDEX]), found[2], loss.end)
            else:
                q = self._f.find(bytes([OP_MESSAGE_INDEX]), q + 1, loss.end)
        q = loss.end if loss.chunks else self.size
        while q < self.size:                        # the lost chunk's own indexes
            found = self._message_index_at(q)
            if found is None:
                break
            self._add_index(loss, found)
            q = found[2]
        if loss.messages is None and loss.chunks == 0:
            loss.messages = 0
        if loss.messages is None and head is not None:   # the head's claim, unchecked
            loss.add_times(head.start, head.end)

    # ------------------------------------------------------------------ report
    @property
    def problems(self) -> list[tuple[int, str]]:
        """(byte offset, text) of every problem found so far, in file order."""
        out = []
        if self.magic_problem:
            out.append((0, self.magic_problem))
        out += [(x.offset, loss_text(x, self.channels)) for x in self.losses]
        if self.truncated:
            out.append((self.truncated_at, self.truncated_reason))
        if self.summary_problem and self.footer_ok:
            out.append((self.summary_start, self.summary_problem))
        return sorted(out, key=lambda p: p[0])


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
