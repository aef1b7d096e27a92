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

The checks of one record at a byte offset (a good chunk, a plausible record, a
message index, the opcode scan of step 3) and the file reads are :mod:`.probe`'s;
what a loss cost and its line of text are :mod:`.loss`'s.
"""
from __future__ import annotations

import bisect
import os
import struct
import zlib
from typing import Any, Callable, Iterator

from mcap.reader import make_reader

from .errors import McapReadError
from .format import (FOOTER_LEN, MAGIC, MAX_RECORD, OP_ATTACHMENT, OP_CHANNEL, OP_CHUNK,
                     OP_DATA_END, OP_FOOTER, OP_HEADER, OP_MESSAGE, OP_MESSAGE_INDEX,
                     OP_METADATA, OP_NAMES, OP_SCHEMA, RECORD_HEAD_LEN, Buf, Channel, Corrupt,
                     Schema, chunk_records, compression_label, exact, read_chunk_head,
                     read_header, read_metadata, read_schema, read_channel, read_message,
                     record_head)
from .loss import Loss, account, loss_text
from .probe import Probe, plausible_op

#: Summary-section records: in the data section they can only be damage.
DATA_SECTION_NEVER = frozenset({8, 10, 11, 13, 14})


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
            self._f = Probe(self.path)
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
        self._f.summary_start = self.summary_start    # where the data section ends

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
                exact(body, body.b)
                if verified and s.id not in self._trusted_schemas:
                    self.schemas[s.id] = s
                    self._trusted_schemas.add(s.id)
                else:
                    self.schemas.setdefault(s.id, s)
            elif op == OP_CHANNEL:
                c = read_channel(body)
                exact(body, body.b)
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
            if not plausible_op(op) or length > MAX_RECORD:
                problem = f"corrupt record at byte {pos}: {name} claims {length} bytes"
            elif end > self.size:
                problem = (f"truncated {name} record at byte {pos}: {length} bytes "
                           f"announced, {self.size - pos - RECORD_HEAD_LEN} present "
                           "(recording was interrupted)")
            elif op == OP_FOOTER and pos != self.size - len(MAGIC) - FOOTER_LEN:
                problem, claimed = f"corrupt record at byte {pos}: a footer inside the file", end
            elif op == OP_DATA_END and (length != 4 or not self._f.data_end_candidate(pos)):
                problem, claimed = (f"corrupt record at byte {pos}: a data-end record "
                                    "that does not end the data section"), end
            elif op != OP_CHUNK and pos in self._chunk_index:
                problem, claimed = (f"corrupt record at byte {pos}: the chunk index lists a "
                                    f"chunk there, the file has {name}"), end
            if problem is None and op == OP_MESSAGE_INDEX and \
                    self._f.message_index_at(pos) is None:
                problem, claimed = (f"corrupt {name} record at byte {pos}: not a "
                                    "well-formed message index"), end
            if problem is None and op in DATA_SECTION_NEVER:
                problem, claimed = (f"corrupt record at byte {pos}: {name} does not belong "
                                    "in the data section"), end
            if problem is None and op == OP_ATTACHMENT and not self._f.attachment_ok(pos, length):
                problem, claimed = (f"corrupt {name} record at byte {pos}: its fields "
                                    "disagree with its length"), end
            if (op != OP_CHUNK or problem is not None) and \
                    self._f.chunk_candidate(pos, True, any_op=True):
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
                        found = self._f.chunk_at(pos, check_crc=False, any_op=True)
                        if found is not None and found[2] == length and \
                                skip_chunk(found[0].start, found[0].end):
                            self._count_chunk(found[0].compression)
                            pos = end
                            continue
                    found = self._f.chunk_at(pos, any_op=True)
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
                if op == OP_MESSAGE and self._f.message_index_at(pos, any_op=True):
                    # Our writer puts every message in a chunk: a "message" shaped
                    # exactly like a message index is one with a damaged opcode.
                    self._note(pos, f"corrupt record at byte {pos}: a message index with "
                                    "a damaged opcode (skipped as an index)")
                    pos = end
                    continue
                if op == OP_MESSAGE and self._f.channel_shaped(pos, length):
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
                        exact(b, rec)
                        self.header = header
                    elif op == OP_METADATA:
                        b = Buf(rec)
                        mname, meta = read_metadata(b)
                        exact(b, rec)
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
            found = self._f.chunk_at(offset, any_op=True)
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
            found = self._f.resync(pos + 1)
            if claimed_end is not None and self._f.plausible_at(claimed_end) and \
                    (found is None or claimed_end <= found):
                found = claimed_end
            nxt = found
        if nxt is None and runs_past_end:
            self._truncate(pos, reason)            # the recording simply stops here
            return None
        loss = Loss(pos, self.size if nxt is None else nxt, reason)
        account(loss, op, self._f, self._chunk_index)
        self.losses.append(loss)
        if nxt is None and not self.footer_ok:
            self._truncate(pos, reason)
        return nxt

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

