"""``handroid run``: a trained policy on the simulated or the real robot, at its control rate.

    handroid run --policy DIR [--backend sim|dynamixel] [--port PORT] [--calibration FILE]
                 [--commands FILE|keyboard|gamepad] [--seconds S] [--record EPISODE.mcap]

Tracking and velocity policies run on either backend (the real robot's torso IMU comes from the
mainboard on the bus); a grasp policy runs in its simulated grasp task (``--object``). The run
goes through the safety layer on hardware and is recorded to MCAP with ``--record``
(:mod:`policies.deploy`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from envs.backends import add_backend_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid run`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    parser.add_argument("--policy", type=Path, required=True, help="policy folder (handroid train ... --out)")
    add_backend_arguments(parser)
    parser.add_argument(
        "--commands", default=None, help="velocity policy: a command file, 'keyboard' or 'gamepad[:DEVICE]'"
    )
    parser.add_argument(
        "--seconds", type=float, default=None, help="stop after this long (default: the policy's end)"
    )
    parser.add_argument("--record", type=Path, default=None, help="record the run as an MCAP episode here")
    parser.add_argument("--object", default=None, help="grasp policy: the object (default: the first one)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fast", action="store_true", help="--backend sim: do not wait for the wall clock")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand on its parsed ``args``; the exit status."""
    import torch

    from envs.backends import BackendError, robot_from_args
    from handroid_data.errors import check_output
    from policies.deploy import load_policy, run_policy

    if args.seconds is not None and not args.seconds > 0:
        raise BackendError(f"--seconds: expected a positive duration (s), got {args.seconds}")
    if args.record is not None:
        check_output(args.record, "--record", new=True, error=BackendError)  # a recording is never replaced
    torch.set_num_threads(1)  # one robot, a small network: threads only contend
    loaded = load_policy(args.policy)
    if args.fast and args.backend != "sim":
        raise BackendError(f"--fast: the {args.backend} backend runs in real time")
    if loaded.kind == "grasp":
        return _run_grasp(args, loaded)
    commands = None
    if args.commands is not None:
        import numpy as np

        from policies.commands import open_commands

        if not loaded.takes_commands:
            raise BackendError(
                f"--commands: only for a velocity policy; {args.policy} is a {loaded.kind} policy"
            )
        c = loaded.policy.task.commands
        commands = open_commands(
            args.commands,
            np.array([c.vx[0], c.vy[0], c.yaw_rate[0]]),
            np.array([c.vx[1], c.vy[1], c.yaw_rate[1]]),
        )
    robot = robot_from_args(args, "humanoid", loaded.control_hz, embodiment=loaded.embodiment)
    try:
        if args.record is None:
            stats = run_policy(robot, loaded, commands, args.seconds, realtime=not args.fast)
        else:
            from policies.tracking.evaluate import open_recording

            with open_recording(args.record, f"policy {args.policy.name}", "policy", args.seed) as writer:
                stats = run_policy(robot, loaded, commands, args.seconds, writer, realtime=not args.fast)
            print(f"recorded {args.record}")
    finally:
        robot.close()
        if commands is not None:
            commands.close()
    print(f"{args.policy} ({loaded.kind}) on {args.backend}: {stats.line()}")
    return 0


def _run_grasp(args: argparse.Namespace, loaded) -> int:
    from envs.backends import BackendError
    from envs.objects import OBJECTS

    if args.backend != "sim":
        raise BackendError(
            f"--backend {args.backend}: a grasp policy observes the object's point cloud and drives the arm; "
            "this robot has neither (run it with --backend sim)"
        )
    from policies.grasp_policy.rollout import rollout_policy

    key = args.object or next(iter(OBJECTS))
    if key not in OBJECTS:
        raise BackendError(f"--object: expected one of {list(OBJECTS)}, got {key!r}")
    seconds = args.seconds or 12.0
    if args.record is None:
        success, lift = rollout_policy(loaded.policy, key, "eval", args.seed, 0, seconds)
    else:
        from handroid_data.episode_metadata import EpisodeMetadata
        from handroid_data.episode_writer import EpisodeWriter

        meta = EpisodeMetadata(
            embodiment="hand", task=f"grasp {key}", object=key, source="policy", seed=args.seed
        )
        args.record.parent.mkdir(parents=True, exist_ok=True)
        with EpisodeWriter(args.record, meta) as writer:
            success, lift = rollout_policy(loaded.policy, key, "eval", args.seed, 0, seconds, writer)
        print(f"recorded {args.record}")
    print(
        f"{args.policy} (grasp) on sim: {key}: {'success' if success else 'failure'}, "
        f"lifted {lift * 1e3:.0f} mm"
    )
    return 0
