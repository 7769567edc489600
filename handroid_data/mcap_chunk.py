"""One MCAP chunk record: its header, its full decode with the CRC check, and the salvage of a
cut or damaged one (https://mcap.dev/spec#chunk-op0x06).

A chunk holds schema, channel and message records, compressed together (``zstd``, ``lz4`` or
``""``: stored), with the CRC-32 of the uncompressed records (0: the writer computed none, as
rosbag2 does by default). An intact chunk decodes whole and its CRC is checked when it has one.

A damaged chunk (the file ends inside it, its compressed stream breaks off, or a record inside
it runs past the end) is decoded as far as its data goes: the uncompressed prefix that the
available bytes yield (:func:`decompressed_prefix`), then every complete record of that prefix.
Those records cannot be checked against the CRC, which covers the whole chunk; the caller
reports them as unverified. A chunk that decodes whole but whose CRC disagrees is damaged
somewhere unknown, so none of its records can be told good from bad: it yields nothing. (Where
its records stop parsing is no guide: a corrupt byte of a compressed stream garbles output that
the decoder has already produced, before any record breaks.)
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import lz4.frame
import zstandard

from handroid_data.lz4_prefix import lz4_frame_prefix

CHUNK_OPCODE = 6
CHUNK_RECORDS = (3, 4, 5)  # schema, channel, message: what a chunk may hold
_FIXED = 8 + 8 + 8 + 4  # start time, end time, uncompressed size, CRC
_ZSTD_STEP = 4096  # bytes fed at a time when looking for where a corrupt zstd stream breaks


class ChunkError(Exception):
    """A chunk that cannot be used whole (internal to the MCAP scan: becomes a damage note)."""


class CrcMismatch(ChunkError):
    """The chunk decoded whole, but its CRC disagrees: the damage cannot be located."""


@dataclass(frozen=True)
class ChunkHeader:
    """The fields before a chunk's records. ``stored`` is the compressed bytes present (fewer
    than ``stored_size`` when the file ends inside the chunk)."""

    uncompressed_size: int
    crc: int
    compression: str
    stored_size: int
    stored: bytes

    @property
    def cut(self) -> bool:
        """Whether the file ends inside the chunk (fewer bytes stored than ``stored_size``)."""
        return len(self.stored) < self.stored_size


def chunk_header(body: memoryview) -> ChunkHeader:
    """Parse the chunk record body ``body`` (possibly cut short); raises :class:`ChunkError` when
    even the header is incomplete or implausible."""
    if len(body) < _FIXED + 4:
        raise ChunkError(f"chunk header cut ({len(body)} bytes)")
    _, _, usize, crc = struct.unpack_from("<QQQI", body, 0)
    (clen,) = struct.unpack_from("<I", body, _FIXED)
    p = _FIXED + 4 + clen
    if p + 8 > len(body):
        raise ChunkError("chunk header cut (compression name or records length)")
    try:
        compression = bytes(body[_FIXED + 4 : p]).decode("utf-8")
    except UnicodeDecodeError:
        raise ChunkError("chunk compression name is not UTF-8") from None
    (rlen,) = struct.unpack_from("<Q", body, p)
    if usize > max(1 << 26, 256 * rlen):
        raise ChunkError(f"implausible uncompressed size {usize} for {rlen} stored bytes")
    return ChunkHeader(usize, crc, compression, rlen, bytes(body[p + 8 : p + 8 + rlen]))


def decode_chunk(header: ChunkHeader) -> bytes:
    """The whole uncompressed, CRC-checked records of an intact chunk; raises
    :class:`ChunkError` (:class:`CrcMismatch` when only the CRC disagrees)."""
    if header.cut:
        raise ChunkError(f"chunk data of {header.stored_size} bytes runs past the record")
    data, usize = header.stored, header.uncompressed_size
    if header.compression == "zstd":
        try:
            if zstandard.frame_content_size(data) not in (-1, usize):
                raise ChunkError(f"zstd frame size disagrees with the chunk's uncompressed size {usize}")
            data = zstandard.ZstdDecompressor().decompress(data, max_output_size=usize)
        except zstandard.ZstdError as e:
            raise ChunkError(f"zstd data corrupt ({e}); CRC not checkable") from None
    elif header.compression == "lz4":
        try:
            data = lz4.frame.decompress(data)
        except RuntimeError as e:
            raise ChunkError(f"lz4 data corrupt ({e}); CRC not checkable") from None
    elif header.compression != "":
        raise ChunkError(f"unsupported chunk compression {header.compression!r}")
    if len(data) != usize:
        raise ChunkError(f"uncompressed size {len(data)}, expected {usize}")
    if header.crc != 0 and zlib.crc32(data) != header.crc:
        raise CrcMismatch(f"CRC mismatch: stored 0x{header.crc:08x}, computed 0x{zlib.crc32(data):08x}")
    return data


def decompressed_prefix(header: ChunkHeader) -> tuple[bytes, str | None]:
    """The uncompressed records that the chunk's present bytes yield (at most its uncompressed
    size), and why decoding stopped short (``None``: it did not)."""
    data, usize = header.stored, header.uncompressed_size
    if header.compression == "":
        return data[:usize], ("stored data cut" if len(data) < usize else None)
    if header.compression == "lz4":
        return lz4_frame_prefix(data, usize)
    if header.compression == "zstd":
        return _zstd_prefix(data, usize)
    return b"", f"unsupported chunk compression {header.compression!r}"


def _zstd_prefix(data: bytes, usize: int) -> tuple[bytes, str | None]:
    """zstd streams out each block once the whole block is present (blocks hold up to 128 KiB)."""
    try:
        out = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        return out[:usize], ("zstd data cut" if len(out) < usize else None)
    except zstandard.ZstdError:
        pass
    # Corrupt somewhere: feed it in steps to keep the output of every block before the damage.
    obj, parts = zstandard.ZstdDecompressor().decompressobj(), []
    for k in range(0, len(data), _ZSTD_STEP):
        try:
            parts.append(obj.decompress(data[k : k + _ZSTD_STEP]))
        except zstandard.ZstdError as e:
            return b"".join(parts)[:usize], f"zstd data corrupt near stored byte {k} ({e})"
    return b"".join(parts)[:usize], "zstd data cut"


def split_records(data: bytes | memoryview) -> tuple[list[tuple[int, memoryview]], int, str | None]:
    """The complete records ``(opcode, body)`` at the start of ``data``, the number of bytes they
    fill, and why parsing stopped before the end (``None``: it did not)."""
    view = memoryview(data)
    out: list[tuple[int, memoryview]] = []
    p, n = 0, len(view)
    while p < n:
        if n - p < 9:
            return out, p, "records end mid-header"
        opcode = view[p]
        (length,) = struct.unpack_from("<Q", view, p + 1)
        if p + 9 + length > n:
            return out, p, "a record runs past the end of the chunk data"
        out.append((opcode, view[p + 9 : p + 9 + length]))
        p += 9 + length
    return out, p, None
