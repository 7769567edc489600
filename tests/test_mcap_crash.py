"""Crash safety and recovery: a killed recorder, truncated prefixes, flipped bytes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from test_mcap_common import make_episode

from handroid_data import topics as tp
from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from handroid_data.episode_writer import part_path
from handroid_data.errors import RecordingError
from handroid_data.mcap_recover import RecoveryStatus, recover
from handroid_data.mcap_scan import scan_mcap

RECORDER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
    md = EpisodeMetadata(embodiment="hand", task="kill me", object=None, source="synthetic", seed=1)
    w = EpisodeWriter(sys.argv[1], md)
    w.log_event(0.0, "start")
    t0 = time.monotonic()
    for k in range(100000):
        t = 0.01 * k
        while time.monotonic() - t0 < t:
            time.sleep(0.001)
        w.log_joint_states(t, np.full(27, k, float), np.zeros(27), np.zeros(27))
        w.log_joint_commands(t, np.full(27, k, float))
        if k % 3 == 0:
            w.log_points(t, np.full((512, 3), k, np.float32))
        print(k, flush=True)
    """
)


def test_sigkill_mid_episode_loses_at_most_the_last_half_second(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-c", RECORDER, str(path)], stdout=subprocess.PIPE, text=True, cwd=tmp_path
    )
    assert proc.stdout is not None
    last = -1
    for line in proc.stdout:
        last = int(line)
        if last >= 150:  # 1.5 s of log time
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert last >= 150, "the recorder died before it logged 1.5 s"
    assert not path.exists() and part_path(path).exists()
    out = tmp_path / "recovered.mcap"
    code = main(["mcap", "recover", str(path), str(out)])  # finds killed.mcap.part by itself
    assert code in (RecoveryStatus.NOTHING_LOST, RecoveryStatus.SOME_LOST)
    r = EpisodeReader(out)
    assert r.complete
    horizon = round((0.01 * last - 0.5) * 1e9)
    t_ns, pos, _, _ = r.joint_states()
    must = [round(0.01 * k * 1e9) for k in range(last + 1) if round(0.01 * k * 1e9) < horizon]
    assert t_ns[: len(must)].tolist() == must
    np.testing.assert_array_equal(pos[: len(must), 0], np.arange(len(must)))
    assert r.joint_commands()[0][: len(must)].tolist() == must
    pts_t, pts = r.points()
    must_pts = [t for t in must if (t // 10_000_000) % 3 == 0]
    assert pts_t[: len(must_pts)].tolist() == must_pts
    assert r.events()[0]["kind"] == "start" and r.metadata["task"] == "kill me"


@pytest.fixture(scope="module")
def small_episode(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    path = tmp_path_factory.mktemp("crash") / "episode.mcap"
    return path, make_episode(path, seconds=1.5, seed=3)


def _count(path: Path) -> int:
    try:
        return len(scan_mcap(path).messages)
    except RecordingError:
        return 0


def test_truncation_at_50_offsets(small_episode: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    path, _ = small_episode
    data = path.read_bytes()
    total = len(scan_mcap(path).messages)
    previous = -1
    signal.alarm(60)  # a hang fails the test instead of blocking the suite
    try:
        for size in np.linspace(0, len(data), 50).astype(int):
            cut = tmp_path / f"cut_{size}.mcap"
            cut.write_bytes(data[:size])
            try:
                r = EpisodeReader(cut, required_topics=())
                kept = sum(r.topics.values())
                assert r.complete == (size == len(data))
                assert r.loss.nothing_lost or r.loss.damaged
            except RecordingError:
                kept = _count(cut)
            assert kept >= previous, f"prefix of {size} bytes recovers {kept} < {previous} messages"
            previous = kept
            out = tmp_path / f"rec_{size}.mcap"
            try:
                result = recover(cut, out)
            except RecordingError as e:
                assert size < 8 and "not an MCAP file" in str(e)
            else:
                assert (result.output is None) == (result.status is RecoveryStatus.NOTHING_READ)
                assert sum(result.kept.values()) == _count(cut) == kept
            cut.unlink()
    finally:
        signal.alarm(0)
    assert previous == total


def _chunks(path: Path) -> list[Any]:
    with open(path, "rb") as f:
        return sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)


def _messages(path: Path) -> set[tuple[str, int, int]]:
    scan = scan_mcap(path)
    return {(scan.channels[m.channel_id].topic, m.log_time, m.sequence) for m in scan.messages}


@pytest.mark.parametrize("where", ["crc_field", "payload", "length_field"])
def test_flipped_bytes_in_one_chunk(
    small_episode: tuple[Path, dict[str, Any]], tmp_path: Path, where: str
) -> None:
    path, _ = small_episode
    chunks = _chunks(path)
    victim = chunks[len(chunks) // 2]
    data = bytearray(path.read_bytes())
    start = victim.chunk_start_offset
    if where == "crc_field":  # opcode, length, start/end time, uncompressed size, then the CRC
        pos = [start + 9 + 24]
    elif where == "payload":
        pos = list(range(start + victim.chunk_length // 2, start + victim.chunk_length // 2 + 8))
    else:
        pos = [start + 8]  # most significant byte of the record length
    for p in pos:
        data[p] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))

    r = EpisodeReader(bad)
    assert r.complete and len(r.loss.damaged) == 1
    damage = r.loss.damaged[0]
    assert damage.offset == start
    if where == "crc_field":
        assert damage.reason.startswith("Chunk: CRC mismatch: stored 0x")
    elif where == "payload":
        assert "CRC" in damage.reason
    else:
        assert damage.reason.startswith("unreadable Chunk record; resumed at the next valid chunk")
    expected = {
        m for m in _messages(path) if not victim.message_start_time <= m[1] <= victim.message_end_time
    }
    assert _messages(bad) == expected
    lost = sum(r.loss.lost_messages.values())
    assert lost == len(_messages(path)) - len(expected) > 0
    assert r.loss.lost_messages[tp.JOINT_STATES] > 0

    out = tmp_path / "fixed.mcap"
    assert main(["mcap", "recover", str(bad), str(out)]) == RecoveryStatus.SOME_LOST
    fixed = EpisodeReader(out)
    assert fixed.complete and fixed.loss.nothing_lost
    assert sum(fixed.topics.values()) == len(expected)
    assert fixed.extra_metadata["handroid_recovery"]["lost_bytes"] == str(r.loss.lost_bytes)


def test_recover_exit_statuses(small_episode: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    path, _ = small_episode
    assert main(["mcap", "recover", str(path), str(tmp_path / "same.mcap")]) == RecoveryStatus.NOTHING_LOST
    assert len(_messages(tmp_path / "same.mcap")) == len(_messages(path))
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"definitely not mcap")
    assert main(["mcap", "recover", str(junk), str(tmp_path / "o.mcap")]) == RecoveryStatus.NOTHING_READ
    header_only = tmp_path / "header_only.mcap"
    header_only.write_bytes(path.read_bytes()[:200])
    assert (
        main(["mcap", "recover", str(header_only), str(tmp_path / "o.mcap")]) == RecoveryStatus.NOTHING_READ
    )
    assert not (tmp_path / "o.mcap").exists()
