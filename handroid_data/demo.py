"""``handroid demo``: the toolkit end to end on embedded defaults (simulation, the scripted
operator, local folders, no network).

Each stage is the CLI command a user would type, run in-process and echoed, so the demo is also
a tour of the commands: model checks; scripted teleop grasp demonstrations recorded to MCAP and
converted to a LeRobot dataset (and its training windows loaded); the diffusion grasp policy
fine-tuned on that dataset from the shipped checkpoint (or trained from scratch when none is
installed); the trained policy evaluated on held-out poses with the results table and plot;
Rerun recordings of one demonstration and one rollout; the default walking reference planned,
played open-loop (the baseline, which falls), then closed-loop with the shipped RL tracking
policy, recorded and saved for Rerun.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

QUICK_OBJECTS = "wd40,chip_tube,sprayer"
SHIPPED_POLICY = Path(__file__).resolve().parents[1] / "assets" / "policies" / "grasp_diffusion"
"""The checkpoint that ships with the project (``handroid train grasp``, see the README)."""
SHIPPED_WALK = Path(__file__).resolve().parents[1] / "assets" / "policies" / "track_walk"
"""The tracking policy for the default walk (``handroid train track``, see the README)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid demo`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    parser.add_argument("--out", type=Path, help="output folder (default: a new temporary folder)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"demonstrations of 3 objects ({QUICK_OBJECTS}), shorter training, 1 trial per object",
    )
    parser.set_defaults(run=_run)


def _stage(title: str, argv: list[str]) -> bool:
    from handroid_data.cli import main

    print(f"\n== {title}\n$ handroid {' '.join(argv)}", flush=True)
    return main(argv) == 0


def _run(args: argparse.Namespace) -> int:
    from handroid_data.errors import check_output

    out = (
        check_output(args.out, "out", folder=True)
        if args.out
        else Path(tempfile.mkdtemp(prefix="handroid_demo_"))
    )
    out.mkdir(parents=True, exist_ok=True)
    objects = ["--objects", QUICK_OBJECTS] if args.quick else []
    per_object, trials = ("2", "1") if args.quick else ("3", "2")
    grasp, policy, evaluation, gait = out / "grasp", out / "policy", out / "eval", out / "gait"
    start = time.perf_counter()
    ok = [_stage("1. the robot: spec vs MuJoCo models", ["model", "check"])]
    ok.append(
        _stage(
            "2. scripted teleop demonstrations (operator frames -> retargeting + arm IK -> sim robot -> MCAP)"
            " -> LeRobot dataset",
            ["collect", "grasp", "--per-object", per_object, *objects, "--seed", "0", "--out", str(grasp)],
        )
    )
    if ok[-1]:
        _show_windows(grasp / "dataset")
    if SHIPPED_POLICY.is_dir():
        title = f"3. the diffusion grasp policy fine-tuned on these demonstrations from {SHIPPED_POLICY.name}"
        train = ["--init", str(SHIPPED_POLICY), "--steps", "60" if args.quick else "300", "--lr", "3e-4"]
    else:
        title = "3. the diffusion grasp policy trained on these demonstrations (no shipped checkpoint)"
        train = ["--config", "light", "--steps", "200" if args.quick else "1500"]
    ok.append(
        _stage(title, ["train", "grasp", "--dataset", str(grasp / "dataset"), "--out", str(policy), *train])
    )
    ok.append(
        _stage(
            "4. the trained policy on held-out object poses (Table 1 format), every rollout recorded",
            ["eval", "grasp", "--policy", str(policy), "--mode", "ensemble", "--trials", trials,
             "--seed", "1", "--record", "--out", str(evaluation)],
        )
    )  # fmt: skip
    demo_episode = next(iter(sorted((grasp / "episodes").glob("*.mcap"))), None)
    rollout = next(iter(sorted((evaluation / "episodes").glob("*.mcap"))), None)
    for label, name, episode in (("5a", "demonstration", demo_episode), ("5b", "rollout", rollout)):
        if episode is not None:
            ok.append(
                _stage(
                    f"{label}. Rerun recording of one {name}",
                    ["viz", str(episode), "--save", str(out / f"{name}.rrd")],
                )
            )
    gait.mkdir(exist_ok=True)
    ok.append(
        _stage(
            "6. the default ZMP walking reference, planned with mink IK",
            ["gait", "plan", "--out", str(gait / "walk.npz"), "--plot", str(gait / "walk.png")],
        )
    )
    ok.append(
        _stage("7. ... played open-loop (the tracking baseline)", ["gait", "play", str(gait / "walk.npz")])
    )
    tracked = gait / "tracked_walk.mcap"
    if SHIPPED_WALK.is_dir():
        ok.append(
            _stage(
                f"8. ... tracked closed-loop by the shipped RL policy ({SHIPPED_WALK.name}), recorded",
                [
                    "gait",
                    "play",
                    str(gait / "walk.npz"),
                    "--policy",
                    str(SHIPPED_WALK),
                    "--record",
                    str(tracked),
                ],
            )
        )
        ok.append(
            _stage(
                "9. Rerun recording of the tracked walk",
                ["viz", str(tracked), "--save", str(out / "walk.rrd")],
            )
        )
    failed = ok.count(False)
    print(f"\n== done in {time.perf_counter() - start:.0f} s, {failed} stage(s) failed. Outputs in {out}:")
    print(f"  demonstrations: {grasp / 'episodes'}   (handroid mcap info {demo_episode})")
    dataset = grasp / "dataset"
    print(f"  dataset:        {dataset}   (LeRobotDataset('local/handroid_grasp', root='{dataset}'))")
    print(f"  policy:         {policy}   (loss curve {policy / 'loss.png'})")
    print(f"  results:        {evaluation / 'results.md'}, results.json, results.png")
    rerun = Path(sys.executable).parent / "rerun"
    print(f"  Rerun:          {rerun} {out / 'demonstration.rrd'}   and   {rerun} {out / 'rollout.rrd'}")
    print(f"  gait:           {gait / 'walk.npz'}, {gait / 'walk.png'}, tracked: {tracked}")
    print(f"  Rerun (walk):   {rerun} {out / 'walk.rrd'}")
    return 0 if failed == 0 else 1


def _show_windows(root: Path) -> None:
    from handroid_data.window_loader import WindowDataset

    windows = WindowDataset(root, n_obs=2, horizon=16)
    sample = windows[0]
    shapes = ", ".join(
        f"{k} {tuple(v.shape)}" for k, v in sample.items() if hasattr(v, "shape") and v.ndim > 1
    )
    print(f"  training windows: {len(windows)} samples; {shapes}")
