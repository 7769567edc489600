"""``handroid task``: run a multi-phase task program in simulation.

    handroid task long-horizon [--seed S] --out DIR [--record] [--start-at PHASE] [--until PHASE]
                               [--walker DIR]

Runs the long-horizon task program (``docs/long_horizon.md``) once on the layout of ``--seed``
(``EVAL_SEEDS`` 10000-10019 are held out for evaluation) and writes ``DIR/results.json`` (the
layout, every phase's outcome, the run's reason); ``--record`` also writes the episode as
``DIR/episode.mcap``; ``--start-at PHASE`` starts at that phase from its nominal start state
built from the layout (``policies/long_horizon/start_states.py``: a measurement of the phases
from there, not of the whole sequence); ``--until PHASE`` stops after that phase; ``--walker``
names the velocity policy (or distilled student) the humanoid walks with (default: the shipped
teacher). Prints one line per phase and a summary. Exit status 0 when every phase run
succeeded, 1 when a phase failed (a full run today: always, at ``navigate``: the walking
policy cannot turn round the obstacle), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

from handroid_data.errors import HandroidError, check_output

PHASE_NAMES = ("switch_detach", "navigate", "push", "dock", "pick_place")
"""The program's phases (``policies.long_horizon.phases.PHASE_NAMES``; not imported, so that
``--help`` stays fast)."""


class TaskCliError(HandroidError):
    """A bad ``handroid task`` option."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid task`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="task_command", metavar="TASK", required=True)
    long = sub.add_parser(
        "long-horizon",
        help="switch, detach, walk round an obstacle, push a box, re-dock, pick and place",
        description="run the long-horizon task program on one seeded layout",
    )
    long.add_argument("--seed", type=int, default=0, help="layout seed (>= 0; 10000-10019 are held out)")
    long.add_argument("--out", type=Path, required=True, help="folder for results.json (and episode.mcap)")
    long.add_argument("--record", action="store_true", help="also record the episode as DIR/episode.mcap")
    long.add_argument(
        "--start-at",
        choices=PHASE_NAMES,
        default=None,
        help="start at this phase from its nominal start state built from the layout (default: the first)",
    )
    long.add_argument(
        "--until", choices=PHASE_NAMES, default=None, help="stop after this phase (default: run them all)"
    )
    long.add_argument(
        "--walker",
        type=Path,
        default=None,
        help="velocity policy or student folder to walk with (default: assets/policies/velocity)",
    )
    long.set_defaults(run=_run_long_horizon)


def _run_long_horizon(args: argparse.Namespace) -> int:
    from envs.long_horizon_scene import LongHorizonLayout
    from handroid_data.atomic_file import atomic_output

    LongHorizonLayout.from_seed(args.seed)  # a bad seed fails here, before anything is written
    if args.start_at is not None and args.until is not None:
        if PHASE_NAMES.index(args.until) < PHASE_NAMES.index(args.start_at):
            raise TaskCliError(f"until: expected {args.start_at!r} or a later phase, got {args.until!r}")
    out = check_output(args.out, "out", folder=True, error=TaskCliError)
    episode = out / "episode.mcap"
    if args.record and (episode.exists() or episode.with_name(episode.name + ".part").exists()):
        raise TaskCliError(f"out: {episode}: already exists; expected a folder without an episode.mcap")
    from policies.long_horizon.phases import ProgramConfig, run_episode
    from policies.long_horizon.walking import WalkConfig
    from policies.velocity.evaluate import load_controller

    config = ProgramConfig()
    if args.walker is not None:
        load_controller(args.walker)  # a bad folder fails here, before anything is written
        config = ProgramConfig(walk=WalkConfig(policy=args.walker))
    out.mkdir(parents=True, exist_ok=True)
    record = episode if args.record else None
    result, layout = run_episode(args.seed, record, config, args.until, args.start_at)
    for phase in result.phases:
        mark = "ok  " if phase.success else "FAIL"
        print(f"{mark} {phase.name:<14} {phase.start_s:6.2f}-{phase.end_s:6.2f} s  {phase.reason}")
    summary = {
        "task": "long-horizon",
        "seed": args.seed,
        "start_at": args.start_at,
        "until": args.until,
        "walker": str(config.walk.policy),
        "layout": asdict(layout),
        **result.to_dict(),
    }
    with atomic_output(out / "results.json", "w") as f:
        json.dump(summary, f, indent=2)
    done = sum(p.success for p in result.phases)
    state = "succeeded" if result.success else f"failed: {result.reason}"
    print(f"long-horizon seed {args.seed}: {done} phase(s) done, {state}; wrote {out / 'results.json'}")
    return 0 if result.success else 1
