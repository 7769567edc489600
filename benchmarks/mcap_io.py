"""Benchmark MCAP episode I/O: EpisodeWriter vs the raw mcap writer, the reader, and the time
the control thread spends per log call.

A 60 s episode: 27-joint states and commands, 7-joint arm states and commands, three poses at
100 Hz, a 512-point cloud at 30 Hz. Three measurements:

1. unpaced write: EpisodeWriter as fast as it goes (open to close, i.e. including the
   background thread draining its queue), against ``mcap.writer.Writer`` given the same
   messages pre-serialised (same zstd, same 0.25 s chunks) in the same run;
2. read: ``EpisodeReader`` (scan, CRC checks, CDR decoding, validation, stacking);
3. paced: the control loop at its real rates (100 Hz, points at 30 Hz) for ``--paced-seconds``,
   timing every log call on the control thread (worst and 99th percentile).

Writes ``benchmarks/results/mcap_io.json`` and prints a summary.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from handroid_data import topics as tp
from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.episode_reader import EpisodeReader
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from handroid_data.ros2_codec import Ros2Codec
from handroid_data.spec import JOINT_NAMES

RESULTS = Path(__file__).resolve().parent / "results" / "mcap_io.json"
METADATA = EpisodeMetadata(embodiment="hand", task="benchmark", object="mug", source="synthetic", seed=0)
RATE_HZ, CLOUD_HZ = 100, 30


def make_calls(seconds: float, seed: int = 0) -> list[tuple[float, str, tuple[Any, ...]]]:
    """``(t, method, args)`` for every log call of the episode, in time order."""
    rng = np.random.default_rng(seed)
    calls: list[tuple[float, str, tuple[Any, ...]]] = []
    clouds = 0
    for k in range(int(seconds * RATE_HZ)):
        t = k / RATE_HZ
        p, v, e = rng.normal(size=(3, 27))
        calls.append((t, "log_joint_states", (t, p, v, e)))
        calls.append((t, "log_joint_commands", (t, rng.normal(size=27))))
        ap, av, ae = rng.normal(size=(3, 7))
        calls.append((t, "log_arm_joint_states", (t, ap, av, ae)))
        calls.append((t, "log_arm_joint_commands", (t, rng.normal(size=7))))
        for topic in tp.POSE_TOPICS:
            q = rng.normal(size=4)
            calls.append((t, "log_pose", (topic, t, rng.normal(size=3), q / np.linalg.norm(q))))
        if int(t * CLOUD_HZ) >= clouds:
            clouds += 1
            calls.append((t, "log_points", (t, rng.normal(size=(512, 3)).astype(np.float32))))
    return calls


def write_episode(path: Path, calls: list[tuple[float, str, tuple[Any, ...]]], paced: bool) -> dict[str, Any]:
    lat = np.empty(len(calls))
    start = time.perf_counter()
    with EpisodeWriter(path, METADATA) as w:
        methods = {name: getattr(w, name) for name in {c[1] for c in calls}}
        for i, (t, name, args) in enumerate(calls):
            if paced:
                while time.perf_counter() - start < t:
                    time.sleep(0.0005)
            t0 = time.perf_counter()
            methods[name](*args)
            lat[i] = time.perf_counter() - t0
        logged = time.perf_counter() - start
        backlog = w.backlog
    total = time.perf_counter() - start
    return {
        "seconds_total": total,
        "seconds_logging": logged,
        "backlog_at_close": backlog,
        "call_us_p50": float(np.percentile(lat, 50) * 1e6),
        "call_us_p99": float(np.percentile(lat, 99) * 1e6),
        "call_us_max": float(lat.max() * 1e6),
    }


def serialise(calls: list[tuple[float, str, tuple[Any, ...]]]) -> list[tuple[str, int, bytes]]:
    """The messages of ``calls`` as ``(topic, t_ns, CDR bytes)``, built like the writer does."""
    codec = Ros2Codec()
    enc = codec.encoder
    out = []
    for t, name, args in calls:
        t_ns = round(t * 1e9)
        if name in ("log_joint_states", "log_arm_joint_states"):
            names = JOINT_NAMES if name == "log_joint_states" else ARM_JOINT_NAMES
            topic = tp.JOINT_STATES if name == "log_joint_states" else tp.ARM_JOINT_STATES
            out.append((topic, t_ns, enc(tp.JOINT_STATE)(tp.joint_state_msg(t_ns, names, *args[1:]))))
        elif name in ("log_joint_commands", "log_arm_joint_commands"):
            names = JOINT_NAMES if name == "log_joint_commands" else ARM_JOINT_NAMES
            topic = tp.JOINT_COMMANDS if name == "log_joint_commands" else tp.ARM_JOINT_COMMANDS
            out.append(
                (topic, t_ns, enc(tp.JOINT_STATE)(tp.joint_state_msg(t_ns, names, args[1], None, None)))
            )
        elif name == "log_pose":
            msg = tp.pose_msg(t_ns, args[2], args[3], tp.BASE_FRAME)
            out.append((args[0], t_ns, enc(tp.POSE_STAMPED)(msg)))
        else:
            out.append(
                (tp.OBJECT_POINTS, t_ns, enc(tp.POINT_CLOUD2)(tp.points_msg(t_ns, args[1], tp.BASE_FRAME)))
            )
    return out


def write_raw(path: Path, messages: list[tuple[str, int, bytes]]) -> float:
    schemas = {tp.OBJECT_POINTS: tp.POINT_CLOUD2, **{t: tp.POSE_STAMPED for t in tp.POSE_TOPICS}}
    start = time.perf_counter()
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=64 * 1024 * 1024, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="raw")
        w.add_metadata(tp.METADATA_NAME, METADATA.to_record())
        sids: dict[str, int] = {}
        cids: dict[str, int] = {}
        chunk_start: int | None = None
        for topic, t_ns, data in messages:
            if topic not in cids:
                schema = schemas.get(topic, tp.JOINT_STATE)
                if schema.name not in sids:
                    sids[schema.name] = w.register_schema(schema.name, schema.encoding, schema.data)
                cids[topic] = w.register_channel(topic, "cdr", sids[schema.name])
            if chunk_start is not None and t_ns - chunk_start >= 250_000_000:
                w.flush()
                chunk_start = None
            chunk_start = t_ns if chunk_start is None else chunk_start
            w.add_message(cids[topic], t_ns, data, t_ns)
        w.finish()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="episode length (s)")
    parser.add_argument("--paced-seconds", type=float, default=20.0, help="length of the real-time run (s)")
    args = parser.parse_args()
    calls = make_calls(args.seconds)
    paced_calls = [c for c in calls if c[0] < args.paced_seconds]
    with tempfile.TemporaryDirectory() as tmp:
        ep, raw = Path(tmp) / "episode.mcap", Path(tmp) / "raw.mcap"
        unpaced = write_episode(ep, calls, paced=False)
        size = ep.stat().st_size
        messages = serialise(calls)
        raw_s = write_raw(raw, messages)
        raw_size = raw.stat().st_size
        t0 = time.perf_counter()
        reader = EpisodeReader(ep)
        read_s = time.perf_counter() - t0
        assert sum(reader.topics.values()) == len(calls)
        paced = write_episode(Path(tmp) / "paced.mcap", paced_calls, paced=True)
    n = len(calls)
    result = {
        "episode_seconds": args.seconds,
        "messages": n,
        "file_mb": size / 1e6,
        "writer": {
            "msg_per_s": n / unpaced["seconds_total"],
            "mb_per_s": size / 1e6 / unpaced["seconds_total"],
            **unpaced,
        },
        "raw_mcap_writer_preserialised": {
            "seconds": raw_s,
            "msg_per_s": n / raw_s,
            "mb_per_s": raw_size / 1e6 / raw_s,
        },
        "overhead_ratio": unpaced["seconds_total"] / raw_s,
        "reader": {"seconds": read_s, "msg_per_s": n / read_s, "mb_per_s": size / 1e6 / read_s},
        "paced_control_thread": {"seconds": args.paced_seconds, "calls": len(paced_calls), **paced},
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    w, r, p = result["writer"], result["reader"], result["paced_control_thread"]
    raw_rate = result["raw_mcap_writer_preserialised"]["msg_per_s"]
    print(
        f"mcap_io: {n} messages, {args.seconds:.0f} s episode, {result['file_mb']:.1f} MB | "
        f"EpisodeWriter {w['msg_per_s']:.0f} msg/s {w['mb_per_s']:.1f} MB/s, raw writer "
        f"{raw_rate:.0f} msg/s (overhead x{result['overhead_ratio']:.1f}) | "
        f"reader {r['msg_per_s']:.0f} msg/s | control thread at 100 Hz: p99 {p['call_us_p99']:.0f} us, "
        f"max {p['call_us_max']:.0f} us (unpaced p99 {w['call_us_p99']:.0f} us, "
        f"max {w['call_us_max']:.0f} us)"
    )
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
