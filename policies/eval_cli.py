"""``handroid eval grasp``: evaluate a grasp controller on held-out object poses."""

from __future__ import annotations

import argparse
from pathlib import Path

from envs.objects import OBJECTS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="eval_command", metavar="TASK", required=True)
    p = sub.add_parser("grasp", help="per-object success on held-out poses, in the paper's Table 1 format")
    p.add_argument("--policy", required=True, help="'scripted' (the scripted teleop operator)")
    p.add_argument("--trials", type=int, default=10, help="trials per object")
    p.add_argument("--objects", default=None, help=f"comma-separated, default all: {','.join(OBJECTS)}")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2, help="parallel rollout processes")
    p.add_argument("--record", action="store_true", help="write each rollout as an MCAP episode")
    p.add_argument("--out", type=Path, required=True)
    p.set_defaults(run=_eval)


def _eval(args: argparse.Namespace) -> int:
    from policies.grasp_eval import evaluate
    from recorders.collect_cli import object_list

    evaluate(
        args.policy, object_list(args.objects), args.trials, args.seed, args.out, args.workers, args.record
    )
    print((args.out / "results.md").read_text())
    print(f"wrote {args.out / 'results.json'}, {args.out / 'results.md'}, {args.out / 'results.png'}")
    return 0
