"""``handroid collect grasp``: scripted teleop demonstrations of the grasp task, as a dataset."""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

from envs.objects import OBJECTS, object_keys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid collect grasp`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="collect_command", metavar="TASK", required=True)
    p = sub.add_parser(
        "grasp", help="record scripted grasp demonstrations and convert them to a LeRobot dataset"
    )
    p.add_argument("--per-object", type=int, default=10, help="episodes per object")
    p.add_argument("--objects", default=None, help=f"comma-separated, default all: {','.join(OBJECTS)}")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2, help="parallel recording processes")
    p.add_argument("--out", type=Path, required=True, help="folder: episodes/ (MCAP) and dataset/ (LeRobot)")
    p.add_argument(
        "--perturb",
        default=None,
        metavar="PRESET|KEY=VALUE,...",
        help="record under a grasp perturbation (as eval grasp --perturb): the physics, servos and "
        "latencies drawn per trial; the recording holds the pose estimate and its cloud",
    )
    p.set_defaults(run=_collect)


def _collect(args: argparse.Namespace) -> int:
    from envs.grasp_perturbation import parse_perturbation
    from handroid_data.convert import convert
    from handroid_data.errors import HandroidError, check_output
    from recorders.grasp_demos import run_trials

    keys = object_keys(args.objects)
    if args.per_object < 1:
        raise HandroidError(f"--per-object: expected an integer >= 1, got {args.per_object}")
    check_output(args.out, "--out", folder=True)
    check_output(args.out / "dataset", "--out", new=True)
    episodes = args.out / "episodes"
    episodes.mkdir(parents=True, exist_ok=True)
    perturbation = None if args.perturb is None else parse_perturbation(args.perturb)
    jobs = [
        (k, "collect", args.seed, t, str(episodes), perturbation)
        for k in keys
        for t in range(args.per_object)
    ]
    start = time.perf_counter()
    results = run_trials(jobs, args.workers)
    by_object: dict[str, list[bool]] = defaultdict(list)
    for r in results:
        by_object[r.key].append(r.success)
    for key in keys:
        wins = by_object[key]
        print(f"{key:<10} scripted success {sum(wins)}/{len(wins)}")
    total = sum(sum(v) for v in by_object.values())
    seconds = time.perf_counter() - start
    print(f"recorded {len(results)} episodes ({total} successful) in {seconds:.0f} s -> {episodes}")
    report = convert([episodes], args.out / "dataset", fps=30, repo_id="local/handroid_grasp", progress=False)
    print(report.summary())
    return 0 if not report.skipped else 3
