"""Decode an LZ4 frame as far as its bytes go: the prefix of a cut or damaged chunk.

MCAP's ``lz4`` chunks are one LZ4 frame each (https://github.com/lz4/lz4/blob/dev/doc/lz4_Frame_format.md):
a header, then blocks of at most 64 KiB .. 4 MiB of output, each a 4-byte size (high bit set: stored
uncompressed) and its bytes. Complete blocks are decoded by the C library (``lz4.block``, with the
output so far as the dictionary, so linked blocks work). The cut block is decoded here in Python:
an LZ4 block is a forward sequence of (literals, back-reference) pairs, so every sequence whose
bytes are present yields correct output, and a cut at byte ``k`` of a block loses only what the
bytes after ``k`` would have produced. (zstd cannot do this: its entropy-coded streams are read
from the end of each block, so a zstd chunk decodes up to its last complete block.)
"""

from __future__ import annotations

import struct

import lz4.block

_MAGIC = 0x184D2204
_BLOCK_MAX = {4: 64 << 10, 5: 256 << 10, 6: 1 << 20, 7: 4 << 20}
_WINDOW = 64 << 10  # LZ4 back-references reach at most 64 KiB back


def lz4_frame_prefix(data: bytes, limit: int) -> tuple[bytes, str | None]:
    """The output of the LZ4 frame ``data`` up to where its bytes end or stop making sense, at
    most ``limit`` bytes, and why decoding stopped (``None``: the frame ended normally)."""
    if len(data) < 7:
        return b"", f"LZ4 frame header cut ({len(data)} bytes)"
    (magic,) = struct.unpack_from("<I", data, 0)
    if magic != _MAGIC:
        return b"", f"not an LZ4 frame (magic 0x{magic:08x})"
    flg, bd = data[4], data[5]
    if flg >> 6 != 1 or (bd >> 4) & 7 not in _BLOCK_MAX:
        return b"", f"unsupported LZ4 frame descriptor (FLG 0x{flg:02x}, BD 0x{bd:02x})"
    block_max = _BLOCK_MAX[(bd >> 4) & 7]
    block_checksum = bool(flg & 0x10)
    pos = 6 + (8 if flg & 0x08 else 0) + (4 if flg & 0x01 else 0) + 1  # content size, dict id, HC
    out = bytearray()
    while len(out) < limit:
        if pos + 4 > len(data):
            return bytes(out[:limit]), "LZ4 data cut at a block header"
        (size,) = struct.unpack_from("<I", data, pos)
        pos += 4
        if size == 0:
            return bytes(out[:limit]), None
        stored, size = bool(size & 0x80000000), size & 0x7FFFFFFF
        if size > block_max:
            return bytes(out[:limit]), f"LZ4 block size {size} at frame byte {pos - 4} exceeds {block_max}"
        block = data[pos : pos + size]
        cut = len(block) < size
        if stored:
            out += block
        elif not cut:
            try:
                out += lz4.block.decompress(block, uncompressed_size=block_max, dict=bytes(out[-_WINDOW:]))
            except lz4.block.LZ4BlockError:
                return bytes(out[:limit]), f"LZ4 block at frame byte {pos - 4} corrupt"
        else:
            problem = _partial_block(block, out, block_max)
            return bytes(out[:limit]), problem or f"LZ4 data cut inside the block at frame byte {pos - 4}"
        if cut:
            return bytes(out[:limit]), f"LZ4 data cut inside the stored block at frame byte {pos - 4}"
        pos += size + (4 if block_checksum else 0)
    return bytes(out[:limit]), None


def _partial_block(src: bytes, out: bytearray, block_max: int) -> str | None:
    """Append to ``out`` what the cut LZ4 block ``src`` decodes to; a reason if it is corrupt."""
    start, pos, n = len(out), 0, len(src)
    while pos < n:
        token = src[pos]
        pos += 1
        literals = token >> 4
        if literals == 15:
            while pos < n:
                literals += src[pos]
                pos += 1
                if src[pos - 1] != 255:
                    break
            else:
                return None
        out += src[pos : pos + literals]
        pos += literals
        if pos + 2 > n:
            return None  # cut inside the literals or the offset: all that is present is kept
        (offset,) = struct.unpack_from("<H", src, pos)
        pos += 2
        length = token & 15
        if length == 15:
            while pos < n:
                length += src[pos]
                pos += 1
                if src[pos - 1] != 255:
                    break
            else:
                return None
        length += 4
        if offset == 0 or offset > len(out) or len(out) - start + length > block_max:
            return f"LZ4 block corrupt (back-reference {offset} at output byte {len(out)})"
        begin = len(out) - offset
        if offset >= length:
            out += out[begin : begin + length]
        else:  # the match overlaps its own output: a repeating pattern
            pattern = bytes(out[begin:])
            out += (pattern * (length // offset + 1))[:length]
    return None
