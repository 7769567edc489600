"""Rewrite a truncated or damaged MCAP file as a complete, indexed one.

Everything :func:`~handroid_data.mcap_scan.scan_mcap` can read is copied byte for byte (no
re-encoding): schemas, channels, metadata records (a rosbag2 bag's ``rosbag2`` record too) and
every message of every valid chunk and of every damaged chunk before its damage, in log-time
order. A ``handroid_recovery`` metadata record notes the source, what was lost and how many
messages came from damaged chunks without a CRC check.
The output appears complete or not at all (written to a temporary name, then renamed).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

from mcap.writer import CompressionType, Writer

from handroid_data.errors import RecordingError, check_output
from handroid_data.mcap_scan import LossReport, McapScan, scan_mcap
from handroid_data.topics import RECOVERY_METADATA_NAME


class RecoveryStatus(IntEnum):
    """Also the exit status of ``handroid mcap recover``."""

    NOTHING_LOST = 0
    NOTHING_READ = 1
    SOME_LOST = 3


@dataclass(frozen=True)
class RecoveryResult:
    """What :func:`recover` kept and lost.

    Args:
        source: the damaged or unfinished file read.
        output: the complete file written, ``None`` when nothing could be read (nothing written).
        kept: topic -> number of messages written to the output.
        loss: the damaged or missing regions of the source.
    """

    source: Path
    output: Path | None  # None when nothing could be read (no output written)
    kept: dict[str, int]  # messages per topic written to the output
    loss: LossReport

    @property
    def status(self) -> RecoveryStatus:
        """Nothing read (no message kept), nothing lost, or some lost: the command's exit status."""
        if not self.kept:
            return RecoveryStatus.NOTHING_READ
        return RecoveryStatus.NOTHING_LOST if self.loss.nothing_lost else RecoveryStatus.SOME_LOST


def write_scan(scan: McapScan, out: Path) -> None:
    """Write the readable content of ``scan`` to ``out`` as a complete MCAP file."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=out.name + ".", suffix=".tmp", dir=out.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as f:
            writer = Writer(f, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
            writer.start(profile=scan.profile, library=scan.library or "handroid-data recover")
            for name, record in scan.metadata.items():
                if name != RECOVERY_METADATA_NAME:
                    writer.add_metadata(name, record)
            writer.add_metadata(RECOVERY_METADATA_NAME, _recovery_note(scan))
            schema_ids = {0: 0}
            for s in scan.schemas.values():
                schema_ids[s.id] = writer.register_schema(s.name, s.encoding, s.data)
            channel_ids: dict[int, int] = {}
            for c in scan.channels.values():
                if c.schema_id not in schema_ids:
                    continue  # its schema was lost; its messages were counted as lost
                channel_ids[c.id] = writer.register_channel(
                    c.topic, c.message_encoding, schema_ids[c.schema_id], dict(c.metadata)
                )
            for m in sorted(scan.messages, key=lambda m: m.log_time):
                if m.channel_id in channel_ids:
                    writer.add_message(
                        channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence
                    )
            writer.finish()
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _recovery_note(scan: McapScan) -> dict[str, str]:
    loss = scan.loss
    return {
        "source": str(scan.path),
        "source_complete": str(loss.complete).lower(),
        "lost_bytes": str(loss.lost_bytes),
        "lost_messages": json.dumps(loss.lost_messages, sort_keys=True),
        "unverified_messages": json.dumps(loss.unverified, sort_keys=True),
        "damaged": json.dumps([[d.offset, d.length, d.reason] for d in loss.damaged]),
    }


def recover(
    source: str | os.PathLike[str], output: str | os.PathLike[str], overwrite: bool = False
) -> RecoveryResult:
    """Scan ``source`` and write what it holds to ``output`` (not when nothing is readable).

    Raises :class:`RecordingError` when ``source`` is not MCAP, or ``output`` is ``source``, exists
    already (unless ``overwrite``: nothing recorded is replaced by default) or cannot be a file (a
    file where its folder should be).
    """
    src, out = Path(source), Path(output)
    if out.exists() and src.exists() and out.resolve() == src.resolve():
        raise RecordingError(f"{out}: output must differ from the input file {src}")
    check_output(out, "output", new=not overwrite, error=RecordingError)
    scan = scan_mcap(src)
    kept: dict[str, int] = {}
    schema_ok = {cid for cid, c in scan.channels.items() if c.schema_id == 0 or c.schema_id in scan.schemas}
    for m in scan.messages:
        topic = scan.channels[m.channel_id].topic
        counts = kept if m.channel_id in schema_ok else scan.loss.lost_messages
        counts[topic] = counts.get(topic, 0) + 1
    if not kept:
        return RecoveryResult(src, None, {}, scan.loss)
    write_scan(scan, out)
    return RecoveryResult(src, out, dict(sorted(kept.items())), scan.loss)
