"""``handroid sim``: a scene's scripted rollout (:mod:`envs.sim_cli`), or, with ``--policy``, a
trained humanoid policy in simulation following a command schedule.

    handroid sim --scene humanoid --policy DIR --commands FILE [--seconds S] [--out EPISODE.mcap]

With ``--policy`` (a tracking or velocity policy, or a student distilled from one) this is
``handroid run --backend sim --fast``: the policy on ``SimRobot`` as fast as it computes, the
velocity commands from ``FILE`` (JSON ``{"commands": [[t, vx, vy, yaw_rate], ...]}`` or CSV
``t,vx,vy,yaw_rate``; see :mod:`policies.commands`), until the file's last row or ``--seconds``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from envs import sim_cli


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid sim`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sim_cli.add_arguments(parser)
    parser.add_argument(
        "--policy",
        type=Path,
        default=None,
        help="play this humanoid policy folder instead of the scripted motion",
    )
    parser.add_argument(
        "--commands", default=None, help="with --policy: a velocity command file (JSON or CSV)"
    )
    parser.set_defaults(run=_run, seconds=None)  # with --commands, the file says how long


def _run(args: argparse.Namespace) -> int:
    from handroid_data.errors import HandroidError

    if args.policy is None:
        if args.commands is not None:
            raise HandroidError("--commands: only with --policy (a velocity policy follows them)")
        args.seconds = 5.0 if args.seconds is None else args.seconds
        return sim_cli.run(args)
    if args.scene != "humanoid":
        raise HandroidError(f"--scene {args.scene}: a policy folder plays on the humanoid scene only")
    from policies import run_cli

    run_args = argparse.Namespace(
        policy=args.policy,
        backend="sim",
        port=None,
        baud=1_000_000,
        calibration=None,
        commands=args.commands,
        seconds=args.seconds,
        record=args.out,
        object=None,
        seed=0,
        fast=True,
    )
    return run_cli.run(run_args)
