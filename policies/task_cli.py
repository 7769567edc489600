"""``handroid task``: run a multi-phase task program in simulation.

    handroid task long-horizon [--seed S] --out DIR [--record] [--start-at PHASE] [--until PHASE]
                               [--walker DIR] [--grasp-policy DIR|scripted]
    handroid task long-horizon-grasps [--episodes N] [--seed S] --out DIR

Runs the long-horizon task program (``docs/long_horizon.md``) once on the layout of ``--seed``
(``EVAL_SEEDS`` 10000-10019 are held out for evaluation) and writes ``DIR/results.json`` (the
layout, every phase's outcome, the run's reason); ``--record`` also writes the episode as
``DIR/episode.mcap``; ``--start-at PHASE`` starts at that phase from its nominal start state
built from the layout (``policies/long_horizon/start_states.py``: a measurement of the phases
from there, not of the whole sequence); ``--until PHASE`` stops after that phase; ``--walker``
names the velocity policy (or distilled student) the humanoid walks with (default:
``assets/policies/velocity_walker``); ``--grasp-policy`` the diffusion grasp policy of
``pick_place`` (default: the shipped ``assets/policies/grasp_long_horizon``; ``scripted``: the
scripted side grasp). Prints one line per phase and a summary. Exit status 0 when every phase
run succeeded, 1 when a phase failed, 2 on bad input.

``long-horizon-grasps`` records the ``pick_place`` phase's scripted bottle grasp on the layouts
of seeds S, S+1, ... (default 1000: disjoint from every evaluation set) as MCAP episodes
``DIR/episodes/seed_S.mcap`` and converts them into the LeRobot dataset ``DIR/dataset``, the
demonstrations ``handroid train grasp`` trains the scene's grasp policy on
(``policies/long_horizon/grasp_demos.py``). Exit status 0 when every grasp lifted the bottle.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import TYPE_CHECKING

from handroid_data.errors import HandroidError, check_output

if TYPE_CHECKING:
    from policies.long_horizon.phases import ProgramConfig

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
        help="velocity policy or student folder to walk with (default: assets/policies/velocity_walker)",
    )
    add_grasp_policy_argument(long)
    long.set_defaults(run=_run_long_horizon)
    demos = sub.add_parser(
        "long-horizon-grasps",
        help="record scripted bottle grasps in the long-horizon scene as a LeRobot dataset",
        description="record the pick_place phase's scripted bottle grasp on seeded layouts "
        "(demonstrations for handroid train grasp)",
    )
    demos.add_argument("--episodes", type=int, default=60, help="demonstrations (default 60)")
    demos.add_argument("--seed", type=int, default=1000, help="first layout seed (default 1000)")
    demos.add_argument(
        "--out", type=Path, required=True, help="folder: episodes/ (MCAP) and dataset/ (LeRobot)"
    )
    demos.set_defaults(run=_record_grasps)


def add_grasp_policy_argument(parser: argparse.ArgumentParser) -> None:
    """``--grasp-policy DIR|scripted`` (``handroid task`` and ``handroid eval long-horizon``)."""
    parser.add_argument(
        "--grasp-policy",
        default=None,
        metavar="DIR|scripted",
        help="diffusion grasp policy folder (handroid train grasp) that grasps the bottle in "
        "pick_place, or 'scripted' (the scripted side grasp); default: assets/policies/grasp_long_horizon",
    )


def grasp_policy_option(value: str | None) -> Path | None:
    """The ``PickPlaceConfig.grasp_policy`` for ``--grasp-policy`` (absent: the shipped one;
    ``scripted``: ``None``), the folder checked; raises :class:`TaskCliError` for a folder that
    is not a grasp policy."""
    if value == "scripted":
        return None
    from policies.grasp_policy.model import CONFIG_FILE, WEIGHTS_FILE
    from policies.long_horizon.pick_place import SHIPPED_GRASP_POLICY

    path = SHIPPED_GRASP_POLICY if value is None else Path(value)
    if not (path / CONFIG_FILE).is_file() or not (path / WEIGHTS_FILE).is_file():
        raise TaskCliError(
            f"--grasp-policy: {path}: expected 'scripted' or a grasp policy folder "
            f"(handroid train grasp --out: {CONFIG_FILE} and {WEIGHTS_FILE})"
        )
    return path


def program_config(args: argparse.Namespace) -> ProgramConfig:
    """The ``ProgramConfig`` of ``--walker`` and ``--grasp-policy`` (``handroid task long-horizon``,
    ``handroid eval long-horizon``), both folders checked before anything runs."""
    from policies.long_horizon.phases import ProgramConfig
    from policies.long_horizon.pick_place import PickPlaceConfig
    from policies.long_horizon.walking import WalkConfig

    grasp = PickPlaceConfig(grasp_policy=grasp_policy_option(args.grasp_policy))
    config = ProgramConfig(pick_place=grasp)
    if args.walker is not None:
        from policies.velocity.evaluate import load_controller

        load_controller(args.walker)  # a bad folder fails here
        config = replace(config, walk=WalkConfig(policy=args.walker))
    return config


def _record_grasps(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise TaskCliError(f"--episodes: expected an integer >= 1, got {args.episodes}")
    from envs.long_horizon_scene import LongHorizonLayout

    LongHorizonLayout.from_seed(args.seed)  # a bad seed fails here, before anything is written
    out = check_output(args.out, "out", folder=True, error=TaskCliError)
    check_output(out / "dataset", "out", new=True, error=TaskCliError)
    from policies.long_horizon.grasp_demos import collect_grasp_demos

    done = collect_grasp_demos(args.episodes, args.seed, out)
    print(
        f"recorded {done.episodes} grasps ({done.successes} lifted) in {done.seconds:.0f} s "
        f"-> {out / 'episodes'}"
    )
    print(done.report.summary())
    return 0 if done.successes == done.episodes and not done.report.skipped else 1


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
    from policies.long_horizon.phases import run_episode

    config = program_config(args)  # before anything is written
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
        "grasp_policy": str(config.pick_place.grasp_policy or "scripted"),
        "layout": asdict(layout),
        **result.to_dict(),
    }
    with atomic_output(out / "results.json", "w") as f:
        json.dump(summary, f, indent=2)
    done = sum(p.success for p in result.phases)
    state = "succeeded" if result.success else f"failed: {result.reason}"
    print(f"long-horizon seed {args.seed}: {done} phase(s) done, {state}; wrote {out / 'results.json'}")
    return 0 if result.success else 1
