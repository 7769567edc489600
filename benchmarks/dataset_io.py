"""Benchmark dataset I/O: MCAP -> LeRobot conversion, and training windows.

Data: ``--episodes`` (100) recordings of ``--frames`` (300) frames at 30 fps: Handroid and arm
joint states and commands (34-D state, 34-D action) and a 512 x 3 object cloud, every stream at
30 Hz on the grid (so each dataset frame is one recorded sample; the MCAP files are written
once into ``--work`` and reused). Measured in one run, on the same data:

1. conversion: ``handroid_data.convert.convert`` (read MCAP, resample, write with lerobot's
   writer) in frames/s, against a plain lerobot loop of ``add_frame`` per frame and
   ``save_episode`` per episode over the same frames (``--baseline-episodes`` of them: that loop
   is slow on a shared machine; both rates are per frame, so they compare);
2. windows (n_obs 2, horizon 16): ``WindowDataset`` through a torch ``DataLoader`` (batches of
   ``--batch-size``, shuffled, ``collate_windows``), against ``LeRobotDataset.__getitem__``
   with the equivalent ``delta_timestamps`` on ``--lerobot-items`` random indices.

Medians are over repeats (per-episode times; loader epochs; per-item times). Writes
``benchmarks/results/dataset_io.json`` and prints a summary.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from handroid_data.feature_keys import ACTION, OBSERVATION_PREFIX

RESULTS = Path(__file__).resolve().parent / "results" / "dataset_io.json"
FPS = 30
METADATA = EpisodeMetadata(embodiment="hand", task="grasp the mug", object="mug", source="synthetic", seed=0)


def write_recordings(folder: Path, episodes: int, frames: int) -> list[Path]:
    """``episodes`` MCAP files of ``frames`` samples a stream at 30 Hz (kept for reuse)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for e in range(episodes):
        path = folder / f"ep{e:03d}.mcap"
        paths.append(path)
        if path.exists():
            continue
        rng = np.random.default_rng(e)
        with EpisodeWriter(path, METADATA) as w:
            w.log_event(0.0, "start")
            for k in range(frames):
                t = k / FPS
                q, aq = rng.normal(size=27), rng.normal(size=7)
                w.log_joint_states(t, q, np.zeros(27), np.zeros(27))
                w.log_joint_commands(t, q + 0.01)
                w.log_arm_joint_states(t, aq, np.zeros(7), np.zeros(7))
                w.log_arm_joint_commands(t, aq + 0.01)
                w.log_points(t, rng.normal(size=(512, 3)).astype(np.float32))
            w.log_event((frames - 1) / FPS, "end", success=bool(e % 2))
    return paths


def bench_convert(paths: list[Path], root: Path) -> dict[str, Any]:
    """The conversion's rate, and its split: decode (``EpisodeReader``: MCAP scan and CDR),
    resample (the rest of ``read_episode``: the grid), write (the rest of ``convert``: lerobot's
    writer), from two extra passes over the same files before the conversion."""
    from handroid_data.convert import convert
    from handroid_data.episode_frames import read_episode
    from handroid_data.episode_reader import EpisodeReader

    t0 = time.perf_counter()
    for p in paths:
        EpisodeReader(p)
    decode = time.perf_counter() - t0
    t0 = time.perf_counter()
    for p in paths:
        read_episode(p, FPS, 100.0, None)
    read = time.perf_counter() - t0
    t0 = time.perf_counter()
    report = convert(paths, root, fps=FPS, progress=False)
    seconds = time.perf_counter() - t0
    assert report.episodes == len(paths) and not report.skipped, report.skipped
    split = {"decode": decode, "resample": max(read - decode, 0.0), "write": max(seconds - read, 0.0)}
    return {
        "episodes": report.episodes,
        "frames": report.frames,
        "seconds": seconds,
        "frames_per_s": report.frames / seconds,
        "mean_episode_s": seconds / report.episodes,
        "split_s": {k: round(v, 3) for k, v in split.items()},
        "split_ms_per_frame": {k: round(1000 * v / report.frames, 4) for k, v in split.items()},
    }


def bench_add_frame_loop(root: Path, source: Path, episodes: int) -> dict[str, Any]:
    """lerobot's plain recording loop over the frames ``source`` holds (its first episodes)."""
    from handroid_data import lerobot_compat as lc
    from handroid_data.window_loader import WindowDataset

    src = WindowDataset(source, n_obs=1, horizon=1)
    keys = [k for k in src.features if k.startswith(OBSERVATION_PREFIX) or k == ACTION]
    features = {k: {x: src.features[k][x] for x in ("dtype", "shape", "names")} for k in keys}
    for ft in features.values():
        ft["shape"] = tuple(ft["shape"])
    ds = lc.create_dataset("local/baseline", root, FPS, features, "handroid")
    per_episode = []
    frames = 0
    with lc.quiet_datasets():
        for e in range(episodes):
            rows = np.flatnonzero(src.arrays["episode_index"] == e)
            t0 = time.perf_counter()
            for i in rows:
                ds.add_frame({**{k: np.array(src.arrays[k][i]) for k in keys}, "task": src.tasks[0]})
            ds.save_episode()
            per_episode.append(time.perf_counter() - t0)
            frames += len(rows)
        t0 = time.perf_counter()
        ds.finalize()
        finalize = time.perf_counter() - t0
    seconds = sum(per_episode) + finalize
    return {
        "episodes": episodes,
        "frames": frames,
        "seconds": seconds,
        "frames_per_s": frames / seconds,
        "median_episode_s": statistics.median(per_episode),
    }


def bench_window_loader(root: Path, batch_size: int, epochs: int) -> dict[str, Any]:
    from handroid_data.window_loader import WindowDataset, collate_windows

    t0 = time.perf_counter()
    ds = WindowDataset(root, n_obs=2, horizon=16)
    load_s = time.perf_counter() - t0
    loader = torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=True, collate_fn=collate_windows)
    rates = []
    for _ in range(epochs):
        t0 = time.perf_counter()
        n = sum(len(batch["index"]) for batch in loader)
        rates.append(n / (time.perf_counter() - t0))
    rng = np.random.default_rng(1)
    single = rng.integers(0, len(ds), 2000)
    t0 = time.perf_counter()
    for i in single:
        ds[int(i)]
    single_rate = len(single) / (time.perf_counter() - t0)
    return {
        "load_s": load_s,
        "samples": len(ds),
        "batch_size": batch_size,
        "epoch_samples_per_s": rates,
        "median_samples_per_s": statistics.median(rates),
        "single_item_per_s": single_rate,
    }


def bench_lerobot_getitem(root: Path, items: int) -> dict[str, Any]:
    from handroid_data.lerobot_compat import open_dataset
    from handroid_data.window_loader import WindowDataset

    dt = WindowDataset(root, n_obs=2, horizon=16).delta_timestamps
    ds = open_dataset("local/bench", root, delta_timestamps=dt)
    rng = np.random.default_rng(2)
    times = []
    for i in rng.integers(0, len(ds), items):
        t0 = time.perf_counter()
        ds[int(i)]
        times.append(time.perf_counter() - t0)
    return {
        "items": items,
        "delta_timestamps_keys": sorted(dt),
        "median_item_s": statistics.median(times),
        "items_per_s": 1.0 / statistics.median(times),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--baseline-episodes", type=int, default=20, help="episodes for the add_frame loop")
    parser.add_argument("--lerobot-items", type=int, default=100)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--epochs", type=int, default=5)
    parser.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "handroid_dataset_io")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()

    import handroid_data.lerobot_compat  # noqa: F401  (import lerobot once, outside the timings)

    t0 = time.perf_counter()
    paths = write_recordings(args.work / f"mcap_{args.episodes}x{args.frames}", args.episodes, args.frames)
    setup_s = time.perf_counter() - t0
    for name in ("dataset", "baseline"):
        shutil.rmtree(args.work / name, ignore_errors=True)
    root = args.work / "dataset"
    conv = bench_convert(paths, root)
    base = bench_add_frame_loop(args.work / "baseline", root, min(args.baseline_episodes, args.episodes))
    loader = bench_window_loader(root, args.batch_size, args.epochs)
    lerobot = bench_lerobot_getitem(root, args.lerobot_items)
    result = {
        "data": {
            "episodes": args.episodes,
            "frames_per_episode": args.frames,
            "fps": FPS,
            "state_dim": 34,
            "action_dim": 34,
            "point_cloud": [512, 3],
            "mcap_mb": sum(p.stat().st_size for p in paths) / 1e6,
            "mcap_write_s": setup_s,
        },
        "convert": conv,
        "lerobot_add_frame_loop": base,
        "convert_vs_add_frame_loop": conv["frames_per_s"] / base["frames_per_s"],
        "window_loader": loader,
        "lerobot_getitem": lerobot,
        "loader_vs_lerobot_getitem": loader["median_samples_per_s"] / lerobot["items_per_s"],
        "torch_threads": torch.get_num_threads(),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(
        f"convert: {conv['frames_per_s']:.0f} frames/s ({conv['frames']} frames, {conv['seconds']:.1f} s) vs "
        f"lerobot add_frame loop {base['frames_per_s']:.0f} frames/s ({base['frames']} frames): "
        f"{result['convert_vs_add_frame_loop']:.2f}x"
    )
    split = ", ".join(f"{k} {v:.3f}" for k, v in conv["split_ms_per_frame"].items())
    print(f"convert split, ms per frame: {split}")
    print(
        f"windows (n_obs 2, horizon 16): WindowDataset {loader['median_samples_per_s']:.0f} samples/s "
        f"(batch {args.batch_size}, median of {args.epochs} epochs; single items "
        f"{loader['single_item_per_s']:.0f}/s) vs LeRobotDataset.__getitem__ "
        f"{lerobot['items_per_s']:.1f} items/s: {result['loader_vs_lerobot_getitem']:.0f}x"
    )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
