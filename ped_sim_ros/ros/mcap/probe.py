"""What starts at a given byte of a recording that may be damaged: positional reads and
the checks of one record at a time, for :class:`.scan.Scan`.

Every check reads only the bytes it needs and trusts nothing it has not verified: a
chunk (:meth:`Probe.chunk_at`) must have a well-formed head and, when asked, records
that decompress to the size given and match its CRC; a message index, a channel or an
attachment record must have fields that fill its length exactly; a data-end record
must be followed by the summary, the footer or the end of the file. :meth:`Probe.resync`
finds the next good chunk or data-end record by an opcode scan (the module docstring
of :mod:`.scan` says when it is used).

The file is read with ``os.pread`` (not mmap: a recorder may be cutting the file
back after a write error while we read it, and a mapped page past the new end
would kill the reader with SIGBUS).
"""
from __future__ import annotations

import os
import struct
import zlib
from typing import Any

from .format import (CHUNK_HEAD_MAX, MAX_RECORD, OP_CHUNK, OP_DATA_END, OP_MESSAGE_INDEX,
                     RECORD_HEAD_LEN, Buf, Corrupt, decompress, exact, read_channel,
                     read_chunk_head, record_head)

#: Opcodes of records that may follow the data-end record (the summary section).
SUMMARY_OPS = frozenset({2, 3, 4, 8, 10, 11, 13, 14})
KNOWN_COMPRESSIONS = ("", "zstd", "lz4")
_BLOCK = 1 << 20                      # bytes per read while searching for a record
_DATA_END = bytes([OP_DATA_END]) + struct.pack("<Q", 4)


def plausible_op(op: int) -> bool:
    """An opcode a record may have (1..15 are defined, >= 0x80 private)."""
    return 1 <= op <= 0x0F or op >= 0x80


class Probe:
    """Positional reads (and a block-wise search) on an open recording, and the checks
    of the record at a byte offset (see the module docstring)."""

    def __init__(self, path: str) -> None:
        self.fd = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
        self.size = os.fstat(self.fd).st_size
        #: where a good footer puts the summary section (0: none, or not known yet);
        #: the data section ends there (set by the Scan once it checked the footer)
        self.summary_start = 0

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

    def plausible_at(self, pos: int) -> bool:
        """A record (known opcode, length within the file) starts at ``pos``, or the
        file ends there."""
        if pos == self.size:
            return True
        hdr = self.read(pos, RECORD_HEAD_LEN)
        if len(hdr) < RECORD_HEAD_LEN:
            return False
        op, length = record_head(hdr)
        return plausible_op(op) and pos + RECORD_HEAD_LEN + length <= self.size

    def chunk_at(self, q: int, check_crc: bool = True, any_op: bool = False
                  ) -> tuple[Any, bytes | None, int] | None:
        """(head, records, record length) of a chunk starting at ``q``, else None.

        The chunk head (not covered by the CRC) must be well formed: known
        compression, start <= end, a sane size, its records inside the file. The
        record's own length field is tried first, then the records-length field
        inside the chunk, so a damaged length field does not lose a good chunk. With check_crc the
        records must decompress to the size given and match the CRC (records is
        None without). any_op: whatever the opcode byte says."""
        hdr = self.read(q, RECORD_HEAD_LEN)
        if len(hdr) < RECORD_HEAD_LEN:
            return None
        op, claimed = record_head(hdr)
        if op != OP_CHUNK and not any_op:
            return None
        raw = self.read(q + RECORD_HEAD_LEN, CHUNK_HEAD_MAX)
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
            followed = self.plausible_at(q + RECORD_HEAD_LEN + total)
            if not check_crc:
                if followed:
                    return head, None, total
                fallback = fallback or (head, None, total)
                continue
            start = q + RECORD_HEAD_LEN + head.records_at + 8
            try:
                data = decompress(head.compression, self.read(start, n), head.size)
            except Corrupt:
                continue
            if len(data) == head.size and (not head.crc or zlib.crc32(data) == head.crc):
                if followed:
                    return head, data, total
                if n == outer:                   # the next record may be the damage
                    fallback = fallback or (head, data, total)
        return fallback

    def chunk_candidate(self, q: int, check_crc: bool, any_op: bool = False) -> Any:
        """The chunk head at ``q`` if a good chunk record starts there (see chunk_at)."""
        found = self.chunk_at(q, check_crc, any_op)
        return None if found is None else found[0]

    def channel_shaped(self, pos: int, length: int) -> bool:
        """The record at ``pos`` parses exactly as a channel record (whatever its
        opcode says): a topic, a message encoding and a metadata map filling it."""
        rec = self.read(pos + RECORD_HEAD_LEN, length)
        try:
            b = Buf(rec)
            c = read_channel(b)
            exact(b, rec)
        except Corrupt:
            return False
        return c.topic.startswith("/") and c.message_encoding.isprintable()

    def attachment_ok(self, pos: int, length: int) -> bool:
        """An attachment record's fields (times, name, media type, data, CRC) add up
        to its length."""
        try:
            b = Buf(self.read(pos + RECORD_HEAD_LEN, min(length, 1 << 16)))
            b.u("Q")
            b.u("Q")
            b.string()
            b.string()
            n = b.u("Q")
        except Corrupt:
            return False
        return b.i + n + 4 == length

    def data_end_candidate(self, q: int) -> bool:
        """A data-end record at ``q``, followed by the summary, the footer or the end."""
        after = q + RECORD_HEAD_LEN + 4
        if after > self.size:
            return False
        if self.summary_start:
            return after == self.summary_start
        if after == self.size:
            return True
        nxt = self.read(after, 1)
        return bool(nxt) and nxt[0] in SUMMARY_OPS

    def resync(self, start: int) -> int | None:
        """The next good chunk or data-end record at or after ``start`` (opcode scan)."""
        limit = self.summary_start if self.summary_start else self.size
        end_at = self.find(_DATA_END, start, limit)
        while end_at >= 0 and not self.data_end_candidate(end_at):
            end_at = self.find(_DATA_END, end_at + 1, limit)
        stop = end_at if end_at >= 0 else limit
        q = self.find(bytes([OP_CHUNK]), start, stop)
        while q >= 0:
            if self.chunk_candidate(q, check_crc=True) is not None:
                return q
            q = self.find(bytes([OP_CHUNK]), q + 1, stop)
        return end_at if end_at >= 0 else None

    def message_index_at(self, q: int, any_op: bool = False
                          ) -> tuple[int, list[int], int] | None:
        """(channel id, log times, end offset) of a well-formed message index record
        at ``q``, else None (any_op: whatever its opcode byte says)."""
        hdr = self.read(q, RECORD_HEAD_LEN + 6)
        if len(hdr) < RECORD_HEAD_LEN + 6:
            return None
        op, length = record_head(hdr[:RECORD_HEAD_LEN])
        if (op != OP_MESSAGE_INDEX and not any_op) or length < 6 or length > MAX_RECORD \
                or q + RECORD_HEAD_LEN + length > self.size:
            return None
        cid, n_bytes = struct.unpack_from("<HI", hdr, RECORD_HEAD_LEN)
        if n_bytes != length - 6 or n_bytes % 16:
            return None
        body = self.read(q + RECORD_HEAD_LEN + 6, n_bytes)
        times = [t for t, _ in struct.iter_unpack("<QQ", body)]
        return cid, times, q + RECORD_HEAD_LEN + length
