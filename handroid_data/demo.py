"""``handroid demo``: the toolkit end to end on embedded defaults (simulation, a scripted
operator, local folders, no network).

Each stage is the CLI command a user would type, run in-process and echoed, so the demo is
also a tour of the commands: model checks; a scripted teleop demonstration recorded to MCAP;
its conversion to a LeRobot dataset and a training-window load; a walking reference planned
and played open-loop. Imports of the other packages happen inside the stages.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, help="output folder (default: a new temporary folder)")
    parser.add_argument("--quick", action="store_true", help="shorter episodes (about a minute in all)")
    parser.set_defaults(run=_run)


def _stage(title: str, argv: list[str]) -> int:
    from handroid_data.cli import main

    print(f"\n== {title}\n$ handroid {' '.join(argv)}", flush=True)
    return main(argv)


def _run(args: argparse.Namespace) -> int:
    out = args.out or Path(tempfile.mkdtemp(prefix="handroid_demo_"))
    out.mkdir(parents=True, exist_ok=True)
    seconds = "4" if args.quick else "10"
    start = time.perf_counter()
    failures = 0
    failures += _stage("1. the robot: spec vs MuJoCo models", ["model", "check"]) != 0
    demos = out / "demos"
    failures += (
        _stage(
            "2. a teleop demonstration (scripted operator -> retargeting + arm IK -> sim robot -> MCAP)",
            [
                "record",
                "teleop",
                "--source",
                "synthetic:open_close",
                "--fast",
                "--seconds",
                seconds,
                "--task",
                "open and close the hand",
                "--out",
                str(demos),
            ],
        )
        != 0
    )
    dataset = out / "dataset"
    failures += (
        _stage(
            "3. MCAP -> LeRobot v3 dataset",
            [
                "convert",
                str(demos),
                "--out",
                str(dataset),
                "--fps",
                "30",
                "--repo-id",
                "local/handroid_demo",
                "--no-progress",
            ],
        )
        != 0
    )
    _show_windows(dataset)
    gait = out / "gait"
    gait.mkdir(exist_ok=True)
    failures += (
        _stage(
            "4. a ZMP walking reference, planned with mink IK",
            [
                "gait",
                "plan",
                "--duration",
                "3" if args.quick else "6",
                "--out",
                str(gait / "walk.npz"),
                "--plot",
                str(gait / "walk.png"),
            ],
        )
        != 0
    )
    failures += (
        _stage("5. ... played open-loop (the tracking baseline)", ["gait", "play", str(gait / "walk.npz")])
        != 0
    )
    episode = next(demos.glob("*.mcap"), None)
    print(f"\n== done in {time.perf_counter() - start:.0f} s, {failures} stage(s) failed. Outputs in {out}:")
    print(f"  episode:   {episode}        (handroid mcap info {episode})")
    print(f"  dataset:   {dataset}        (LeRobotDataset('local/handroid_demo', root='{dataset}'))")
    print(f"  reference: {gait / 'walk.npz'}  plot: {gait / 'walk.png'}")
    return 0 if failures == 0 else 1


def _show_windows(root: Path) -> None:
    from handroid_data.window_loader import WindowDataset

    windows = WindowDataset(root, n_obs=2, horizon=16)
    sample = windows[0]
    shapes = ", ".join(
        f"{k} {tuple(v.shape)}" for k, v in sample.items() if hasattr(v, "shape") and v.ndim > 1
    )
    print(f"  training windows: {len(windows)} samples; {shapes}")
