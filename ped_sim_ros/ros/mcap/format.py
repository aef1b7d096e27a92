"""The MCAP file format at byte level: magic, opcodes, record layouts, chunk CRC.

What :mod:`.reader` needs to walk a file record by record without the ``mcap``
library (which needs an intact summary): the bounds-checked little-endian buffer
:class:`Buf`, the layouts of the records we read (header, schema, channel, message,
chunk, metadata, footer) and the check of a chunk's size and CRC. Writing goes
through ``mcap.writer`` (see :mod:`.writer`). Layouts as in the MCAP specification
(https://mcap.dev/spec): a record is opcode (uint8), length (uint64), body.
"""
from __future__ import annotations

import struct
import zlib
from typing import NamedTuple

import lz4.frame
import zstandard

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
NS = 1_000_000_000                                      # MCAP times: uint64 nanoseconds

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_METADATA, OP_DATA_END = 0x0C, 0x0F
OP_NAMES = {1: "header", 2: "footer", 3: "schema", 4: "channel", 5: "message", 6: "chunk",
            7: "message index", 8: "chunk index", 9: "attachment", 10: "attachment index",
            11: "statistics", 12: "metadata", 13: "metadata index", 14: "summary offset",
            15: "data end"}
RECORD_HEAD_LEN = 1 + 8                                 # opcode, length
FOOTER_LEN = 1 + 8 + 20
MAX_RECORD = 1 << 34                                    # 16 GiB: anything larger is junk
# A chunk's fields before its records: start, end, uncompressed size, CRC, then the
# compression name (at most 256 bytes here: anything longer is not a name we read).
CHUNK_HEAD_MAX = 8 * 3 + 4 + 4 + 256


class Corrupt(Exception):
    """A record does not have the layout it claims (caught and reported by the reader)."""


class Buf:
    """Bounds-checked little-endian reads from one record's bytes."""

    __slots__ = ("b", "i")

    def __init__(self, b: bytes | memoryview, i: int = 0) -> None:
        self.b, self.i = b, i

    def take(self, n: int) -> bytes | memoryview:
        if n < 0 or self.i + n > len(self.b):
            raise Corrupt(f"field of {n} bytes runs past the end of the record")
        out = self.b[self.i:self.i + n]
        self.i += n
        return out

    def u(self, fmt: str) -> int:
        size = struct.calcsize(fmt)
        if self.i + size > len(self.b):
            raise Corrupt("field runs past the end of the record")
        (v,) = struct.unpack_from("<" + fmt, self.b, self.i)
        self.i += size
        return v

    def string(self) -> str:
        try:
            return bytes(self.take(self.u("I"))).decode("utf-8")
        except UnicodeDecodeError:
            raise Corrupt("string is not UTF-8") from None

    def str_map(self) -> dict[str, str]:
        end = self.i + self.u("I")
        if end > len(self.b):
            raise Corrupt("map runs past the end of the record")
        out = {}
        while self.i < end:
            k = self.string()
            out[k] = self.string()
        return out


class Schema(NamedTuple):
    id: int
    name: str
    encoding: str
    data: bytes


class Channel(NamedTuple):
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict


class ChunkHead(NamedTuple):
    start: int                  # log time of its first message (ns)
    end: int                    # log time of its last message (ns)
    size: int                   # uncompressed size of its records
    crc: int                    # CRC-32 of the uncompressed records (0: not given)
    compression: str            # "" (none), "zstd" or "lz4"
    records_at: int             # offset in the body of the records' length field


def record_head(b: bytes) -> tuple[int, int]:
    """(opcode, body length) of the RECORD_HEAD_LEN bytes that start a record."""
    return struct.unpack("<BQ", b)


def read_header(b: Buf) -> tuple[str, str]:
    """Header record: (profile, library)."""
    return b.string(), b.string()


def read_schema(b: Buf) -> Schema:
    return Schema(b.u("H"), b.string(), b.string(), bytes(b.take(b.u("I"))))


def read_channel(b: Buf) -> Channel:
    return Channel(b.u("H"), b.u("H"), b.string(), b.string(), b.str_map())


def read_message(b: Buf) -> tuple[int, int, int, bytes | memoryview]:
    """Message record: (channel id, log time, publish time, data). The data is a
    slice of ``b`` (not copied: the reader copies only the messages it keeps)."""
    cid, _seq, log, pub = b.u("H"), b.u("I"), b.u("Q"), b.u("Q")
    return cid, log, pub, b.b[b.i:]


def read_metadata(b: Buf) -> tuple[str, dict[str, str]]:
    """Metadata record: (name, {key: value})."""
    name = b.string()
    return name, b.str_map()


def read_chunk_head(b: Buf) -> ChunkHead:
    start, end, size, crc = b.u("Q"), b.u("Q"), b.u("Q"), b.u("I")
    compression = b.string()
    return ChunkHead(start, end, size, crc, compression, b.i)


def chunk_records(body: bytes | memoryview, head: ChunkHead) -> bytes:
    """The uncompressed records of a chunk (its whole body), checked against the
    size and CRC of its head; Corrupt if they disagree."""
    b = Buf(body, head.records_at)
    data = decompress(head.compression, b.take(b.u("Q")), head.size)
    if len(data) != head.size:
        raise Corrupt(f"chunk holds {len(data)} bytes, header says {head.size}")
    if head.crc and zlib.crc32(data) != head.crc:
        raise Corrupt("chunk CRC mismatch")
    return data


def footer_summary_start(tail: bytes) -> int | None:
    """The summary start offset from the file's last FOOTER_LEN + len(MAGIC) bytes,
    or None if they are not a footer record and the closing magic."""
    op, length = record_head(tail[:RECORD_HEAD_LEN])
    if tail[-len(MAGIC):] == MAGIC and op == OP_FOOTER and length == 20:
        return struct.unpack_from("<Q", tail, 9)[0]
    return None


def compression_label(compression: str) -> str:
    """A chunk's compression as ``ped-sim info`` names it ("" -> "none")."""
    return compression or "none"


def decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        try:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except (OverflowError, MemoryError, ValueError) as exc:
            raise Corrupt(f"chunk claims an impossible size ({exc})") from None
        except zstandard.ZstdError as exc:
            raise Corrupt(f"zstd data does not decompress ({exc})") from None
    if compression == "lz4":
        try:
            return lz4.frame.decompress(data)
        except (OverflowError, MemoryError, ValueError) as exc:
            raise Corrupt(f"chunk claims an impossible size ({exc})") from None
        except RuntimeError as exc:
            raise Corrupt(f"lz4 data does not decompress ({exc})") from None
    raise Corrupt(f"unsupported chunk compression {compression!r}")
