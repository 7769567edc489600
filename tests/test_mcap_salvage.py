"""A damaged chunk gives up what it holds: bags written the way rosbag2 writes them (one chunk of
up to 768 KiB; stored without CRC as rosbag2 does by default, lz4 and zstd with CRC) cut inside
that chunk, corrupt compressed streams, broken records, and files written without chunks."""

from __future__ import annotations

import json
import signal
import struct
from pathlib import Path

import lz4.frame
import numpy as np
import pytest
import zstandard
from mcap.reader import make_reader
from rosbag2_bag import write_bag

from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from handroid_data.mcap_recover import RecoveryStatus, recover
from handroid_data.mcap_scan import scan_mcap
from handroid_data.metadata_defaults import MetadataDefaults
from handroid_data.topic_map import TopicMap

FOREIGN = {
    "topic_map": TopicMap({"/handroid/joint_states": "/joint_states"}),
    "defaults": MetadataDefaults(embodiment="hand"),
}


def _only_chunk(path: Path):  # noqa: ANN202 - mcap's ChunkIndex
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) == 1, "the bag must hold exactly one chunk"
    return chunks[0]


def _layout(path: Path) -> tuple[int, int, str, bytes]:
    """(file offset of the chunk's stored data, its length, compression, uncompressed records)."""
    chunk = _only_chunk(path)
    raw = path.read_bytes()
    p = chunk.chunk_start_offset + 9 + 8 + 8 + 8 + 4
    (clen,) = struct.unpack_from("<I", raw, p)
    compression = raw[p + 4 : p + 4 + clen].decode()
    (rlen,) = struct.unpack_from("<Q", raw, p + 4 + clen)
    start = p + 4 + clen + 8
    stored = raw[start : start + rlen]
    records = {"": lambda d: d, "lz4": lz4.frame.decompress, "zstd": zstandard.decompress}[compression](
        stored
    )
    return start, rlen, compression, records


def _message_ends(records: bytes) -> list[int]:
    """End offset (in the uncompressed records) of each message record, in order."""
    ends, p = [], 0
    while p < len(records):
        opcode = records[p]
        (length,) = struct.unpack_from("<Q", records, p + 1)
        p += 9 + length
        if opcode == 5:
            ends.append(p)
    return ends


def _reference_output(compression: str, stored_prefix: bytes) -> int:
    """How many uncompressed bytes the compression library's own streaming decoder gets from a
    cut stream: the bar the salvage must reach."""
    if compression == "":
        return len(stored_prefix)
    if compression == "lz4":
        return len(lz4.frame.LZ4FrameDecompressor().decompress(stored_prefix))
    return len(zstandard.ZstdDecompressor().decompressobj().decompress(stored_prefix))


def _kept(path: Path) -> list[tuple[int, int, bytes]]:
    return [(m.channel_id, m.log_time, m.data) for m in scan_mcap(path).messages]


def test_sixty_percent_prefix_recovers_what_was_written_before_the_cut(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The issue's goal: rosbag2's default (one stored chunk, no CRC), cut at 60 % of the file."""
    bag = write_bag(tmp_path / "bag.mcap")
    raw = bag.path.read_bytes()
    start, length, compression, records = _layout(bag.path)
    cut = int(0.6 * len(raw))
    assert compression == "" and start < cut < start + length  # inside the only chunk
    written_before = sum(start + end <= cut for end in _message_ends(records))
    part = tmp_path / "bag.mcap.part"
    part.write_bytes(raw[:cut])
    out = tmp_path / "recovered.mcap"
    capsys.readouterr()
    assert main(["mcap", "recover", str(part), str(out)]) == RecoveryStatus.SOME_LOST == 3
    printed = capsys.readouterr().out
    assert "not CRC-verified" in printed
    r = EpisodeReader(out, **FOREIGN)
    recovered = sum(r.topics.values())
    print(f"60 % prefix: recovered {recovered} of {written_before} messages written before the cut")
    assert 0.95 * written_before <= recovered <= written_before
    assert recovered == written_before  # a stored chunk: every complete message
    note = r.extra_metadata["handroid_recovery"]
    assert sum(json.loads(note["unverified_messages"]).values()) == recovered
    t, q, _, _ = r.joint_states()  # values as written, in spec order
    from rosbag2_bag import T0_NS, joint_signal

    np.testing.assert_allclose(q, joint_signal((t - T0_NS) / 1e9), atol=1e-12)


@pytest.mark.parametrize(("compression", "crc"), [("none", False), ("lz4", True), ("zstd", True)])
def test_cuts_at_50_offsets_inside_the_chunk_never_recover_less(
    tmp_path: Path, compression: str, crc: bool
) -> None:
    bag = write_bag(tmp_path / "bag.mcap", compression=compression, chunk_crc=crc)
    raw = bag.path.read_bytes()
    start, length, comp, records = _layout(bag.path)
    ends = _message_ends(records)
    full = _kept(bag.path)
    assert len(full) == len(ends) == bag.messages
    previous, counts = -1, []
    signal.alarm(120)  # a hang fails the test instead of blocking the suite
    try:
        for cut in np.linspace(start + 1, start + length - 1, 50).astype(int):
            part = tmp_path / "cut.mcap"
            part.write_bytes(raw[:cut])
            kept = _kept(part)
            assert kept == full[: len(kept)], f"cut at {cut}: not a prefix of what was written"
            assert len(kept) >= previous, f"cut at {cut}: {len(kept)} < {previous} messages"
            reference = _reference_output(comp, raw[start:cut])
            bar = sum(end <= reference for end in ends)
            assert len(kept) >= bar, f"cut at {cut}: {len(kept)} messages, the library's decoder gets {bar}"
            loss = scan_mcap(part).loss
            assert sum(loss.unverified.values()) == len(kept) and len(loss.damaged) == 1
            result = recover(part, tmp_path / "out.mcap", overwrite=True)
            assert result.status is (RecoveryStatus.SOME_LOST if kept else RecoveryStatus.NOTHING_READ)
            previous = len(kept)
            counts.append(len(kept))
    finally:
        signal.alarm(0)
    print(f"{compression}: messages kept at 50 cuts: {counts} of {len(full)}")
    if compression != "zstd":  # zstd yields whole blocks only (up to 128 KiB): the bar above
        assert counts[-1] >= len(full) - 1  # 1 byte short of the chunk's end: the last one at most


def test_corrupt_compressed_streams_keep_the_messages_before_the_damage(tmp_path: Path) -> None:
    for compression in ("lz4", "zstd"):
        bag = write_bag(tmp_path / f"{compression}.mcap", compression=compression, chunk_crc=True)
        raw = bytearray(bag.path.read_bytes())
        start, length, _, _ = _layout(bag.path)
        full = _kept(bag.path)
        block = _block_headers(compression, bytes(raw[start : start + length]))
        victim = start + block[len(block) // 2]  # a block header in the middle of the stream
        raw[victim : victim + 3] = b"\xff\xff\xff"  # lz4: size past the maximum; zstd: reserved type
        bad = tmp_path / f"bad_{compression}.mcap"
        bad.write_bytes(bytes(raw))
        kept = _kept(bad)
        assert 0 < len(kept) < len(full) and kept == full[: len(kept)], compression
        r = EpisodeReader(bad, **FOREIGN)
        assert r.complete and len(r.loss.damaged) == 1
        assert compression.upper() in r.loss.damaged[0].reason.upper()
        assert sum(r.loss.unverified.values()) == len(kept)
        assert sum(r.loss.lost_messages.values()) == len(full) - len(kept)  # from the message indexes


def _block_headers(compression: str, frame: bytes) -> list[int]:
    """Offsets of the block headers in an lz4 or zstd frame (as the formats lay them out)."""
    out = []
    if compression == "lz4":
        flg = frame[4]
        pos = 7 + (8 if flg & 0x08 else 0) + (4 if flg & 0x01 else 0)
        while (size := struct.unpack_from("<I", frame, pos)[0]) != 0:
            out.append(pos)
            pos += 4 + (size & 0x7FFFFFFF) + (4 if flg & 0x10 else 0)
        return out
    fhd = frame[4]
    single, fcs, did = (fhd >> 5) & 1, fhd >> 6, fhd & 3
    pos = 5 + (0 if single else 1) + (0, 1, 2, 4)[did] + ((1 if single else 0), 2, 4, 8)[fcs]
    while True:
        header = int.from_bytes(frame[pos : pos + 3], "little")
        out.append(pos)
        kind, size = (header >> 1) & 3, header >> 3
        pos += 3 + (1 if kind == 1 else size)
        if header & 1:
            return out


def test_a_broken_record_keeps_those_before_it_unless_the_crc_disagrees(tmp_path: Path) -> None:
    """A stored chunk whose 100th message record claims to run past the chunk: without a CRC
    (rosbag2's default) the 99 records before it are kept; with one, the CRC disagrees and the
    damage could be anywhere in the chunk, so none is."""
    for crc in (False, True):
        bag = write_bag(tmp_path / f"crc{crc}.mcap", chunk_crc=crc)
        raw = bytearray(bag.path.read_bytes())
        start, _, _, records = _layout(bag.path)
        ends = _message_ends(records)
        begin = ends[98]  # the 100th message record starts where the 99th ends
        assert records[begin] == 5
        raw[start + begin + 1 : start + begin + 9] = struct.pack("<Q", 1 << 40)
        bad = tmp_path / f"broken{crc}.mcap"
        bad.write_bytes(bytes(raw))
        kept = _kept(bad)
        reason = scan_mcap(bad).loss.damaged[0].reason
        if crc:
            assert kept == [] and "CRC mismatch" in reason and "cannot be located" in reason
        else:
            assert kept == _kept(bag.path)[:99] and "kept the 99 complete messages" in reason


def test_a_file_without_chunks_keeps_every_complete_message(tmp_path: Path) -> None:
    """rosbag2's ``fastwrite`` preset: messages straight in the data section."""
    bag = write_bag(tmp_path / "fast.mcap", seconds=1.0, chunked=False)
    raw = bag.path.read_bytes()
    ends, p = [], 8
    while raw[p] != 15:  # DataEnd
        (length,) = struct.unpack_from("<Q", raw, p + 1)
        p += 9 + length
        if raw[p - 9 - length] == 5:
            ends.append(p)
    previous = -1
    for cut in np.linspace(ends[0] - 10, ends[-1] + 10, 50).astype(int):
        part = tmp_path / "cut.mcap"
        part.write_bytes(raw[:cut])
        kept = len(scan_mcap(part).messages)
        assert kept == sum(e <= cut for e in ends) >= previous
        previous = kept
    assert previous == bag.messages
