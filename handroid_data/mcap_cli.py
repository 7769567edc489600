"""``handroid mcap``: inspect and recover MCAP episode recordings.

``handroid mcap info FILE`` prints topics, message counts, rates, duration, metadata (and what
a ``rosbag2`` record says), and whether the file is complete or truncated, then checks it as an
episode; a recording of another program is checked with the flags of
:mod:`handroid_data.recording_options_cli` (``--embodiment``, ``--topic-map``, ...).
``handroid mcap recover IN OUT`` rewrites a truncated or damaged file as a complete one, with
every complete message of a damaged chunk before the damage; its exit status is 0 if nothing
was lost, 3 if something was, 1 if nothing could be read.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from handroid_data.errors import HandroidError, RecordingError
from handroid_data.mcap_scan import McapScan, resolve_recording, scan_mcap
from handroid_data.recording_options_cli import add_recording_options, flag_error, recording_options
from handroid_data.rosbag2_metadata import ROSBAG2_METADATA_NAME, parse_rosbag2_record


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid mcap`` (info / recover) options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="mcap_command", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="topics, counts, rates, duration, metadata, completeness")
    info.add_argument("file", help="episode .mcap (or .mcap.part)")
    info.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    add_recording_options(info)
    info.set_defaults(run=run_info)
    rec = sub.add_parser("recover", help="rewrite a truncated/damaged file as a complete one")
    rec.add_argument("input", help="damaged or unfinished .mcap / .mcap.part")
    rec.add_argument("output", help="new complete .mcap")
    rec.set_defaults(run=run_recover)


def _topic_table(scan: McapScan) -> list[dict[str, Any]]:
    times: dict[int, list[int]] = {}
    for m in scan.messages:
        times.setdefault(m.channel_id, []).append(m.log_time)
    rows = []
    for cid, ts in times.items():
        ch = scan.channels[cid]
        schema = scan.schemas.get(ch.schema_id)
        span = (max(ts) - min(ts)) / 1e9
        rows.append(
            {
                "topic": ch.topic,
                "schema": schema.name if schema else "",
                "messages": len(ts),
                "rate_hz": (len(ts) - 1) / span if span > 0 else None,
            }
        )
    return sorted(rows, key=lambda r: r["topic"])


def info_dict(scan: McapScan) -> dict[str, Any]:
    """What ``handroid mcap info`` reports, as plain data."""
    times = [m.log_time for m in scan.messages]
    loss = scan.loss
    bag = scan.metadata.get(ROSBAG2_METADATA_NAME)
    return {
        "file": str(scan.path),
        "state": "complete" if loss.complete else "truncated",
        "profile": scan.profile,
        "library": scan.library,
        "messages": len(scan.messages),
        "chunks": len(scan.chunks),
        "start_ns": min(times) if times else None,
        "end_ns": max(times) if times else None,
        "duration_s": (max(times) - min(times)) / 1e9 if times else 0.0,
        "metadata": scan.metadata,
        "topics": _topic_table(scan),
        "nothing_lost": loss.nothing_lost,
        "lost_bytes": loss.lost_bytes,
        "lost_messages": loss.lost_messages,
        "unverified_messages": loss.unverified,
        "damaged": [{"offset": d.offset, "length": d.length, "reason": d.reason} for d in loss.damaged],
        "rosbag2": parse_rosbag2_record(bag).describe() if bag is not None else None,
    }


def run_info(args: argparse.Namespace) -> int:
    """Run ``handroid mcap info``: print the episode's summary; the exit status.

    Args:
        args: the parsed options of the ``info`` action.
    """
    from handroid_data.episode_reader import EpisodeReader
    from handroid_data.metadata_defaults import MissingMetadataError

    path = resolve_recording(args.file)
    topic_map, defaults = recording_options(args)
    try:
        scan = scan_mcap(path)
    except RecordingError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    info = info_dict(scan)
    info["warnings"] = []
    try:
        reader = EpisodeReader(path, topic_map=topic_map, defaults=defaults)
        info["episode_check"] = "ok"
        info["warnings"] = reader.warnings
    except MissingMetadataError as e:
        info["episode_check"] = str(flag_error(e))
    except HandroidError as e:
        info["episode_check"] = str(e)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"file:      {info['file']}")
    print(f"state:     {info['state']}  ({scan.loss.file_size} bytes, {info['chunks']} valid chunks)")
    print(f"library:   {info['library']}  (profile {info['profile'] or '-'})")
    print(f"duration:  {info['duration_s']:.3f} s  ({info['messages']} messages)")
    for name, record in info["metadata"].items():
        if name == ROSBAG2_METADATA_NAME:
            print(f"rosbag2:   {info['rosbag2']}")
        else:
            print(f"metadata {name}: " + ", ".join(f"{k}={v!r}" for k, v in record.items()))
    width = max([len(r["topic"]) for r in info["topics"]] + [5])
    print(f"{'topic':<{width}}  {'messages':>8}  {'rate Hz':>8}  schema")
    for r in info["topics"]:
        rate = f"{r['rate_hz']:.2f}" if r["rate_hz"] is not None else "-"
        print(f"{r['topic']:<{width}}  {r['messages']:>8}  {rate:>8}  {r['schema']}")
    for d in scan.loss.damaged:
        print(f"damaged:   byte {d.offset}, {d.length} bytes: {d.reason}")
    for topic, n in sorted(scan.loss.lost_messages.items()):
        print(f"lost:      {n} messages on {topic}")
    for topic, n in sorted(scan.loss.unverified.items()):
        print(f"unverified: {n} messages on {topic} kept from damaged chunks (no CRC check possible)")
    for w in info["warnings"]:
        print(f"warning:   {w}")
    print(f"episode check: {info['episode_check']}")
    return 0


def run_recover(args: argparse.Namespace) -> int:
    """Run ``handroid mcap recover``; the exit status (a :class:`RecoveryStatus`).

    Args:
        args: the parsed options of the ``recover`` action.
    """
    from handroid_data.mcap_recover import RecoveryStatus, recover

    source = resolve_recording(args.input)
    try:
        result = recover(source, args.output)
    except RecordingError as e:
        print(f"error: {e}", file=sys.stderr)
        return int(RecoveryStatus.NOTHING_READ)
    for topic, n in result.kept.items():
        lost = result.loss.lost_messages.get(topic, 0)
        unverified = result.loss.unverified.get(topic, 0)
        notes = [f"lost {lost}"] if lost else []
        notes += [f"{unverified} from damaged chunks, not CRC-verified"] if unverified else []
        print(f"kept {n:>7} messages on {topic}" + (f" ({'; '.join(notes)})" if notes else ""))
    for topic, n in sorted(result.loss.lost_messages.items()):
        if topic not in result.kept:
            print(f"kept       0 messages on {topic} (lost {n})")
    for d in result.loss.damaged:
        print(f"damaged byte {d.offset}, {d.length} bytes: {d.reason}")
    status = result.status
    if status is RecoveryStatus.NOTHING_READ:
        print(f"nothing could be read from {source}; no output written", file=sys.stderr)
    else:
        unverified = sum(result.loss.unverified.values())
        what = (
            "nothing lost"
            if status is RecoveryStatus.NOTHING_LOST
            else f"{result.loss.lost_bytes} damaged bytes"
            + (f", {unverified} of the messages kept from them without a CRC check" if unverified else "")
        )
        print(f"wrote {result.output} ({sum(result.kept.values())} messages; {what})")
    return int(status)
