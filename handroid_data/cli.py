"""The ``handroid`` console script.

Each subcommand lives in its own module, which is imported only when that subcommand runs,
so ``handroid --help`` and light commands stay fast. A subcommand module provides
``add_arguments(parser)``, which sets ``parser.set_defaults(run=FUNC)``; ``FUNC(args)``
returns the exit status.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("handroid_data.demo", "run the toolkit end to end on embedded defaults"),
    "model": ("envs.model_cli", "show the robot spec and check the MuJoCo models"),
    "mcap": ("handroid_data.mcap_cli", "inspect and recover MCAP episode recordings"),
    "sim": (
        "policies.sim_cli",
        "a scene's scripted rollout, or a trained humanoid policy following commands",
    ),
    "record": ("recorders.record_cli", "record teleoperation episodes to MCAP"),
    "convert": ("handroid_data.convert_cli", "convert MCAP episodes into a LeRobot v3 dataset"),
    "collect": ("recorders.collect_cli", "record scripted task demonstrations as a LeRobot dataset"),
    "eval": ("policies.eval_cli", "evaluate controllers in simulation (per-object success tables)"),
    "train": ("policies.train_cli", "train policies from LeRobot datasets"),
    "distill": (
        "policies.distill_cli",
        "record an RL teacher's rollouts as a dataset to distil a student from",
    ),
    "gait": ("policies.gait_cli", "plan ZMP walking references and play them open-loop"),
    "task": ("policies.task_cli", "run a multi-phase task program in simulation (the long-horizon task)"),
    "keyframe": ("recorders.keyframe_cli", "author, play and export keyframe motions"),
    "viz": ("handroid_data.viz_cli", "inspect an episode in Rerun"),
    "run": ("policies.run_cli", "run a trained policy on the simulated or the real robot, at its rate"),
    "calibrate": ("envs.calibrate_cli", "measure each servo's zero and direction (calibration file)"),
    "fake-bus": ("envs.fake_bus_cli", "emulate the robot's Dynamixel bus on a pty (simulated physics)"),
}


def build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    """The ``handroid`` parser, with the options of the subcommand named in ``argv`` only.

    Only that subcommand's module is imported (the others stay names in :data:`COMMANDS`), so
    ``handroid <verb> --help`` does not load torch or MuJoCo for the other verbs.

    Args:
        argv: the command line after the program name.
    """
    parser = argparse.ArgumentParser(prog="handroid", description="Handroid toolkit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if argv and argv[0] == name:
            importlib.import_module(module).add_arguments(p)
    return parser


def _options(parser: argparse.ArgumentParser) -> set[str]:
    """Every option string of ``parser`` and of its subcommands, recursively."""
    found: set[str] = set()
    for action in parser._actions:
        found.update(action.option_strings)
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found |= _options(sub)
    return found


def as_flag(message: str, options: set[str]) -> str:
    """A library error names its parameter first (``fps: expected ...``); on the command line
    the user typed the flag, so the message names that (``--fps: expected ...``) when the
    subcommand has it. A field of a configuration (``GraspPolicyConfig.n_obs: ...``) is named by
    its flag the same way (``--n-obs: ...``)."""
    head, sep, rest = message.partition(": ")
    owner, dot, field = head.rpartition(".")
    if dot and owner.isidentifier() and field.isidentifier():
        head = field
    flag = "--" + head.replace("_", "-")
    return f"{flag}{sep}{rest}" if sep and head.isidentifier() and flag in options else message


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``handroid`` on ``argv``; the exit status.

    A :class:`HandroidError` is reported in one line naming the option the user typed, with
    status 2, instead of a traceback.

    Args:
        argv: the command line after the program name (default: ``sys.argv[1:]``).
    """
    from handroid_data.errors import HandroidError

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except HandroidError as exc:
        command = parser._subparsers._group_actions[0].choices[args.command]
        print(f"handroid {args.command}: error: {as_flag(str(exc), _options(command))}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
