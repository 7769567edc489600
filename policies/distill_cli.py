"""``handroid distill collect``: teacher rollouts recorded as MCAP and converted into the LeRobot
dataset a student is trained from (``handroid train distill``)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid distill`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="distill_command", metavar="STEP", required=True)
    c = sub.add_parser(
        "collect",
        help="teacher rollouts on randomised episodes -> OUT/recordings (MCAP) and OUT/dataset (LeRobot)",
    )
    c.add_argument(
        "--teacher", type=Path, required=True, help="the teacher's policy folder (handroid train velocity)"
    )
    c.add_argument("--episodes", type=int, required=True, help="rollouts to record")
    c.add_argument("--out", type=Path, required=True, help="new folder: recordings/, dataset/")
    c.add_argument(
        "--seconds", type=float, default=20.0, help="length of each rollout (s; shorter at a fall)"
    )
    c.add_argument("--seed", type=int, default=0, help="seeds SeedSequence([7919003, SEED, episode])")
    c.add_argument("--no-pushes", action="store_true", help="no kicks (training has them)")
    c.set_defaults(run=_collect)


def _collect(args: argparse.Namespace) -> int:
    from handroid_data.errors import HandroidError
    from policies.distill.dataset import collect
    from policies.distill.rollout import RolloutSettings

    if args.episodes < 1:
        raise HandroidError(f"--episodes: expected an integer >= 1, got {args.episodes}")
    if not args.seconds > 0:
        raise HandroidError(f"--seconds: expected a positive number of seconds, got {args.seconds}")
    settings = RolloutSettings(args.episodes, args.seconds, args.seed, pushes=not args.no_pushes)
    dataset, rollouts = collect(args.teacher, args.out, settings)
    print(f"{rollouts.line()}; dataset {dataset}")
    return 0
