"""A tolerant front-to-back walk over the records of an MCAP file.

It never trusts the summary: it reads every record from the start, validates each chunk (size,
decompression, CRC of the uncompressed data), keeps every message of every good chunk, and
notes each damaged or missing region in a :class:`LossReport`. After a damaged record it
resynchronises on the next chunk whose CRC validates, so one bad chunk costs only itself.

A damaged chunk gives up what it holds (:mod:`handroid_data.mcap_chunk`): a chunk that the file
ends inside, whose compressed stream breaks off, or whose records stop parsing is decoded as far
as its data goes and every complete message before the damage is kept, counted in
:attr:`LossReport.unverified` (the chunk's CRC covers all of it, so they cannot be checked). A
file cut short (a killed recorder, a rosbag2 bag whose only chunk was never closed) so keeps
everything before the cut; files written without chunks keep every complete message anyway.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from handroid_data.errors import RecordingError
from handroid_data.mcap_chunk import (
    CHUNK_RECORDS,
    ChunkError,
    CrcMismatch,
    chunk_header,
    decode_chunk,
    decompressed_prefix,
    split_records,
)
from handroid_data.topics import RECOVERY_METADATA_NAME

MAGIC = b"\x89MCAP0\r\n"
_OP = {
    1: "Header",
    2: "Footer",
    3: "Schema",
    4: "Channel",
    5: "Message",
    6: "Chunk",
    7: "MessageIndex",
    8: "ChunkIndex",
    9: "Attachment",
    10: "AttachmentIndex",
    11: "Statistics",
    12: "Metadata",
    13: "MetadataIndex",
    14: "SummaryOffset",
    15: "DataEnd",
}
_CHUNK, _MESSAGE_INDEX = 6, 7


@dataclass(frozen=True)
class SchemaRecord:
    """An MCAP Schema record as read.

    Args:
        id: the schema id channels refer to.
        name: the schema name (the message type).
        encoding: the schema encoding, e.g. ``ros2msg``.
        data: the schema text, as bytes.
    """

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelRecord:
    """An MCAP Channel record as read.

    Args:
        id: the channel id messages refer to.
        schema_id: the id of its :class:`SchemaRecord`.
        topic: the topic name.
        message_encoding: the message encoding, e.g. ``cdr``.
        metadata: the channel's metadata.
    """

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class RawMessage:
    """An MCAP Message record as read, its data still encoded.

    Args:
        channel_id: the id of its :class:`ChannelRecord`.
        sequence: the writer's sequence number.
        log_time: time the message was logged, ns.
        publish_time: time the message was published, ns.
        data: the encoded message.
    """

    channel_id: int
    sequence: int
    log_time: int  # ns
    publish_time: int  # ns
    data: bytes


@dataclass(frozen=True)
class Damage:
    """A byte range that could not be used, and why."""

    offset: int
    length: int
    reason: str


@dataclass
class LossReport:
    """What a file lacks. ``complete``: it ends with a summary, a footer and the magic.
    ``lost_messages``: per-topic counts known from sequence gaps, message indexes of damaged
    chunks and the summary statistics; messages whose channel definition was lost are counted
    under ``"<unknown channel N>"``. A cut-off tail loses an unknown number of messages.
    ``unverified``: per-topic counts of messages kept from damaged chunks, before the damage,
    without a CRC check (the chunk's CRC covers the whole chunk)."""

    complete: bool = False
    damaged: list[Damage] = field(default_factory=list)
    lost_messages: dict[str, int] = field(default_factory=dict)
    file_size: int = 0
    unverified: dict[str, int] = field(default_factory=dict)

    @property
    def truncated(self) -> bool:
        """Whether the file lacks its summary, footer or closing magic."""
        return not self.complete

    @property
    def lost_bytes(self) -> int:
        """Bytes in the damaged regions, all together."""
        return sum(d.length for d in self.damaged)

    @property
    def nothing_lost(self) -> bool:
        """No damaged bytes and no known lost message (a clean cut between chunks counts as
        nothing lost: all that reached the file is kept)."""
        return not self.damaged and not any(self.lost_messages.values())

    def describe(self) -> str:
        """The report as lines of text: completeness and size, each damaged region, the messages
        lost and kept unverified per topic, or ``nothing lost``."""
        lines = [
            f"{'complete' if self.complete else 'truncated (no summary/footer)'}, {self.file_size} bytes"
        ]
        lines += [f"damaged at byte {d.offset} ({d.length} bytes): {d.reason}" for d in self.damaged]
        lines += [f"lost {n} messages on {t}" for t, n in sorted(self.lost_messages.items()) if n]
        lines += [
            f"kept {n} messages on {t} from damaged chunks, not CRC-verified"
            for t, n in sorted(self.unverified.items())
        ]
        if self.nothing_lost:
            lines.append("nothing lost")
        return "\n".join(lines)


@dataclass
class McapScan:
    """Everything readable in one MCAP file, in file order."""

    path: Path
    profile: str = ""
    library: str = ""
    schemas: dict[int, SchemaRecord] = field(default_factory=dict)
    channels: dict[int, ChannelRecord] = field(default_factory=dict)
    messages: list[RawMessage] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    chunks: list[tuple[int, int]] = field(default_factory=list)  # (offset, length) of good chunks
    loss: LossReport = field(default_factory=LossReport)

    def topic_counts(self) -> dict[str, int]:
        """Messages read per topic (messages whose channel is unknown are not counted)."""
        counts: dict[str, int] = {}
        for m in self.messages:
            ch = self.channels.get(m.channel_id)
            if ch is not None:
                counts[ch.topic] = counts.get(ch.topic, 0) + 1
        return counts


def resolve_recording(path: str | os.PathLike[str]) -> Path:
    """``path``, or ``path + '.part'`` when only the unfinished recording exists."""
    p = Path(path)
    part = p.with_name(p.name + ".part")
    if not p.exists() and part.exists():
        return part
    return p


class _Bad(Exception):
    """A record that cannot be parsed (internal: becomes a :class:`Damage`)."""


def _str(buf: memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise _Bad("string runs past the record")
    return bytes(buf[pos + 4 : end]).decode("utf-8"), end


def _map(buf: memoryview, pos: int) -> tuple[dict[str, str], int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise _Bad("map runs past the record")
    out: dict[str, str] = {}
    pos += 4
    while pos < end:
        k, pos = _str(buf, pos)
        v, pos = _str(buf, pos)
        out[k] = v
    return out, end


class _Walker:
    def __init__(self, path: Path, buf: bytes) -> None:
        self.scan = McapScan(path=path)
        self.scan.loss.file_size = len(buf)
        self.buf = memoryview(buf)
        self.raw = buf
        self.index_counts: dict[int, int] = {}  # channel -> messages indexed for damaged chunks
        self.after_damaged_chunk = False
        self.salvaged: dict[int, int] = {}  # channel -> messages kept from the last damaged chunk
        self.unverified: dict[int, int] = {}  # channel -> messages kept from all damaged chunks
        self.stats: dict[int, int] | None = None

    def damage(self, offset: int, length: int, reason: str) -> None:
        self.scan.loss.damaged.append(Damage(offset, length, reason))

    def walk(self) -> None:
        buf, n, pos = self.buf, len(self.buf), len(MAGIC)
        while pos < n:
            if n - pos < 9:
                self.damage(pos, n - pos, f"file ends inside a record header ({n - pos} of 9 bytes)")
                return
            opcode = buf[pos]
            (length,) = struct.unpack_from("<Q", buf, pos + 1)
            end = pos + 9 + length
            name = _OP.get(opcode, f"opcode 0x{opcode:02x}")
            if end > n or opcode == 0 or 0x10 <= opcode < 0x80:
                nxt = self.resync(pos + 1)
                if nxt is None:
                    what = f"file ends inside a {name} record" if end > n else f"invalid record {name}"
                    what += f" (record needs {9 + length} bytes, {n - pos} left)"
                    if opcode == _CHUNK and end > n:
                        self.salvage(buf[pos + 9 : n], pos, n - pos, what)
                    else:
                        self.damage(pos, n - pos, what)
                    return
                self.damage(pos, nxt - pos, f"unreadable {name} record; resumed at the next valid chunk")
                pos = nxt
                continue
            body = buf[pos + 9 : end]
            try:
                self.record(opcode, body, pos)
            except (_Bad, struct.error, UnicodeDecodeError, ValueError) as e:
                self.damage(pos, end - pos, f"{name} record: {e}")
            if opcode == 2:  # Footer
                self.footer(body, pos, end)
                return
            pos = end

    def record(self, opcode: int, body: memoryview, pos: int) -> None:
        scan = self.scan
        if opcode != _MESSAGE_INDEX:
            self.after_damaged_chunk = False
        if opcode == 1:
            scan.profile, p = _str(body, 0)
            scan.library, _ = _str(body, p)
        elif opcode == 3:
            (sid,) = struct.unpack_from("<H", body, 0)
            name, p = _str(body, 2)
            enc, p = _str(body, p)
            (dlen,) = struct.unpack_from("<I", body, p)
            if p + 4 + dlen > len(body):
                raise _Bad("schema data runs past the record")
            scan.schemas[sid] = SchemaRecord(sid, name, enc, bytes(body[p + 4 : p + 4 + dlen]))
        elif opcode == 4:
            cid, sid = struct.unpack_from("<HH", body, 0)
            topic, p = _str(body, 4)
            enc, p = _str(body, p)
            meta, _ = _map(body, p)
            scan.channels[cid] = ChannelRecord(cid, sid, topic, enc, meta)
        elif opcode == 5:
            scan.messages.append(self.message(body))
        elif opcode == _CHUNK:
            self.chunk(body, pos)
        elif opcode == _MESSAGE_INDEX and self.after_damaged_chunk:
            cid, nbytes = struct.unpack_from("<HI", body, 0)
            lost = max(0, nbytes // 16 - self.salvaged.get(cid, 0))
            self.index_counts[cid] = self.index_counts.get(cid, 0) + lost
        elif opcode == 11:
            self.statistics(body)
        elif opcode == 12:
            name, p = _str(body, 0)
            scan.metadata[name], _ = _map(body, p)

    @staticmethod
    def message(body: memoryview) -> RawMessage:
        if len(body) < 22:
            raise _Bad(f"message record of {len(body)} bytes, expected at least 22")
        cid, seq, log_time, pub_time = struct.unpack_from("<HIQQ", body, 0)
        return RawMessage(cid, seq, log_time, pub_time, bytes(body[22:]))

    def chunk(self, body: memoryview, pos: int) -> None:
        kept = len(self.scan.messages)
        try:
            records, _, problem = split_records(decode_chunk(chunk_header(body)))
            if problem:
                raise ChunkError(problem)
            for opcode, rec in records:
                if opcode in CHUNK_RECORDS:
                    self.record(opcode, rec, pos)
        except CrcMismatch as e:  # known bad, but not where: nothing in it can be trusted
            del self.scan.messages[kept:]
            self.after_damaged_chunk, self.salvaged = True, {}
            self.damage(pos, 9 + len(body), f"Chunk: {e}; the damage cannot be located, no message kept")
            return
        except (ChunkError, _Bad, struct.error, UnicodeDecodeError, ValueError, MemoryError) as e:
            del self.scan.messages[kept:]
            self.salvage(body, pos, 9 + len(body), f"Chunk: {e}")
            return
        self.scan.chunks.append((pos, 9 + len(body)))

    def salvage(self, body: memoryview, pos: int, length: int, problem: str) -> None:
        """Keep the complete records of the damaged chunk ``body`` that precede the damage."""
        self.after_damaged_chunk, self.salvaged = True, {}
        try:
            header = chunk_header(body)
        except ChunkError as e:
            self.damage(pos, length, f"{problem}; {e}; nothing kept")
            return
        data, stop = decompressed_prefix(header)
        records, used, _ = split_records(data)
        kept = len(self.scan.messages)
        for opcode, rec in records:
            if opcode not in CHUNK_RECORDS:
                continue
            try:
                self.record(opcode, rec, pos)
            except (_Bad, struct.error, UnicodeDecodeError, ValueError):
                break  # garbage from here on: keep what came before
        self.after_damaged_chunk = True  # record() cleared it; the chunk's message indexes follow
        for m in self.scan.messages[kept:]:
            self.salvaged[m.channel_id] = self.salvaged.get(m.channel_id, 0) + 1
            self.unverified[m.channel_id] = self.unverified.get(m.channel_id, 0) + 1
        why = f"; {stop}" if stop and not (header.cut and "cut" in stop) else ""  # the cut: said
        count = len(self.scan.messages) - kept
        what = (
            f"kept the {count} complete messages before the damage ({used} of "
            f"{header.uncompressed_size} uncompressed bytes), not CRC-verified"
            if count
            else "no complete message before the damage"
        )
        self.damage(pos, length, f"{problem}{why}; {what}")

    def statistics(self, body: memoryview) -> None:
        p = 8 + 2 + 4 + 4 + 4 + 4 + 8 + 8
        (nbytes,) = struct.unpack_from("<I", body, p)
        counts = {}
        for k in range(nbytes // 10):
            cid, count = struct.unpack_from("<HQ", body, p + 4 + 10 * k)
            counts[cid] = count
        self.stats = counts

    def resync(self, start: int) -> int | None:
        """Offset of the next chunk record at or after ``start`` that fully validates."""
        raw, n = self.raw, len(self.raw)
        pos = raw.find(b"\x06", start)
        while pos != -1:
            if pos + 9 <= n:
                (length,) = struct.unpack_from("<Q", raw, pos + 1)
                if pos + 9 + length <= n and length >= 40:
                    try:
                        decode_chunk(chunk_header(self.buf[pos + 9 : pos + 9 + length]))
                        return pos
                    except (ChunkError, struct.error, ValueError, MemoryError):
                        pass
            pos = raw.find(b"\x06", pos + 1)
        return None

    def footer(self, body: memoryview, pos: int, end: int) -> None:
        if bytes(self.buf[end : end + 8]) != MAGIC:
            self.damage(end, len(self.buf) - end, "footer is not followed by the MCAP magic")
            return
        summary_start, _, crc = struct.unpack_from("<QQI", body, 0)
        if crc != 0 and summary_start:
            computed = zlib.crc32(self.buf[summary_start : pos + 9 + 16])
            if computed != crc:
                self.damage(summary_start, pos - summary_start, f"summary CRC mismatch: stored 0x{crc:08x}")
                return
        self.scan.loss.complete = True

    def count_losses(self) -> None:
        """Per-topic lost messages: the largest of the three estimates for each channel."""
        kept: dict[int, list[int]] = {}
        for m in self.scan.messages:
            kept.setdefault(m.channel_id, []).append(m.sequence)
        lost: dict[int, int] = dict(self.index_counts)
        # Gaps in a recovered file are the losses its recovery record already lists.
        recovered = RECOVERY_METADATA_NAME in self.scan.metadata
        for cid, seqs in kept.items():
            if min(seqs) > 0 and not recovered:  # writer numbered them 1, 2, ...: gaps are losses
                gaps = max(seqs) - len(set(seqs))
                lost[cid] = max(lost.get(cid, 0), gaps)
        for cid, total in (self.stats or {}).items():
            lost[cid] = max(lost.get(cid, 0), total - len(kept.get(cid, [])))
        out: dict[str, int] = {}
        for cid, count in lost.items():
            ch = self.scan.channels.get(cid)
            key = ch.topic if ch else f"<unknown channel {cid}>"
            out[key] = out.get(key, 0) + count
        orphans = [m for m in self.scan.messages if m.channel_id not in self.scan.channels]
        for m in orphans:
            key = f"<unknown channel {m.channel_id}>"
            out[key] = out.get(key, 0) + 1
        self.scan.messages = [m for m in self.scan.messages if m.channel_id in self.scan.channels]
        self.scan.loss.lost_messages = {k: v for k, v in out.items() if v > 0}
        unverified: dict[str, int] = {}
        for cid, count in self.unverified.items():
            if cid in self.scan.channels:
                topic = self.scan.channels[cid].topic
                unverified[topic] = unverified.get(topic, 0) + count
        self.scan.loss.unverified = unverified


def scan_mcap(path: str | os.PathLike[str]) -> McapScan:
    """Read everything recoverable from ``path``.

    Raises :class:`RecordingError` only when the file cannot be opened or is not MCAP.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise RecordingError(f"{p}: cannot read the file ({e.strerror or e})") from None
    if raw[: len(MAGIC)] != MAGIC:
        raise RecordingError(
            f"{p}: not an MCAP file; expected the 8-byte magic {MAGIC!r}, found {raw[: len(MAGIC)]!r}"
        )
    walker = _Walker(p, raw)
    walker.walk()
    walker.count_losses()
    return walker.scan
