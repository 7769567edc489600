"""``handroid record teleop``: record one teleoperation episode to MCAP.

``--backend sim`` drives the chosen scene; ``--backend dynamixel --port PORT`` drives the real
hand on its servo bus (no arm: the wrist is not mapped), in real time, with the safety layer's
events in the episode. A safety stop ends the episode with an ``end`` event that says why, and
the file stays complete.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from envs.backends import add_backend_arguments
from envs.scenes import SCENE_EMBODIMENT


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid record teleop`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="record_command", metavar="KIND", required=True)
    p = sub.add_parser("teleop", help="teleoperate the hand (and the arm) and record the episode")
    p.add_argument("--source", required=True, help="avp:HOST[:PORT] | replay:PATH | synthetic[:SCRIPT]")
    add_backend_arguments(p)
    p.add_argument("--scene", choices=["hand_on_arm", "hand_fixed"], default="hand_on_arm")
    p.add_argument("--object", default=None, help="object name stored in the episode metadata")
    p.add_argument("--task", default="teleoperation", help="task text stored in the episode")
    p.add_argument("--rate", type=float, default=30.0, help="loop rate (Hz)")
    p.add_argument(
        "--seconds", type=float, default=None, help="episode length (default: until the source ends / Ctrl-C)"
    )
    p.add_argument(
        "--hand", choices=["right", "left"], default="right", help="which operator hand drives the robot"
    )
    p.add_argument(
        "--fast", action="store_true", help="run unthrottled on simulated time (replay/synthetic sources)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True, help="folder for the episode")
    p.set_defaults(run=_teleop)


def _teleop(args: argparse.Namespace) -> int:
    import math

    from envs.backends import robot_from_args
    from handroid_data.errors import check_output
    from recorders.operator_frame import SourceError
    from recorders.operator_sources import open_source

    if not math.isfinite(args.rate) or args.rate <= 0:
        raise SourceError(f"--rate: expected a positive loop rate (Hz), got {args.rate}")
    if args.seconds is not None and not args.seconds > 0:
        raise SourceError(f"--seconds: expected a positive episode length (s), got {args.seconds}")
    check_output(args.out, "--out", folder=True, error=SourceError)
    live = args.source.startswith("avp:")
    if live and args.fast:
        raise SourceError(f"--fast: a live source ({args.source}) runs in real time")
    if args.backend != "sim" and args.fast:
        raise SourceError(f"--fast: the {args.backend} backend runs in real time")
    if args.seconds is None and args.source.startswith("synthetic"):
        raise SourceError("--seconds: a synthetic operator never ends; give the episode length")
    source = open_source(args.source, seed=args.seed)
    source.side = args.hand
    # the teleop loop keeps the rate itself: the hardware's step must not wait a second time
    robot = robot_from_args(args, args.scene, args.rate, embodiment=SCENE_EMBODIMENT[args.scene], paced=False)
    try:
        stats, path = _record(args, source, robot)
    finally:
        robot.close()  # the hardware backend turns torque off here
    print(f"recorded {path}: {stats.line()}")
    return 0


def _record(args: argparse.Namespace, source, robot):
    from envs.backends import record_events, wall_clock
    from envs.robot_safety import SafetyStop
    from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
    from recorders.retargeting import Retargeter
    from recorders.teleop import TeleopLoop
    from recorders.wrist_mapping import WristMapper

    wrist = WristMapper() if robot.has_arm else None
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"teleop_{time.strftime('%Y%m%dT%H%M%S')}_s{args.seed}.mcap"
    meta = EpisodeMetadata(
        embodiment=SCENE_EMBODIMENT[args.scene],
        task=args.task,
        object=args.object,
        source=args.source.split(":")[0],
        seed=args.seed,
    )
    with source, EpisodeWriter(path, meta) as writer:
        retargeter = Retargeter(side=args.hand)
        loop = TeleopLoop(source, robot, retargeter, wrist, writer, rate_hz=args.rate, realtime=not args.fast)
        clock = wall_clock() if not args.fast else None
        events = record_events(robot, writer, clock)
        try:
            stats = loop.run(args.seconds, task=args.task)
            # the loop's end event is at most a period after now: the torque off at close follows it
            events.not_before((clock() if clock else robot.read_state().time) + 1.0 / args.rate)
        except SafetyStop as stop:
            robot.close()  # torque is off already; this delivers the last events
            writer.log_event(clock() if clock else robot.read_state().time, "end", safety_stop=str(stop))
            print(f"recorded {path} up to the safety stop", file=sys.stderr)
            raise
        finally:
            robot.close()
            robot.set_event_sink(None)
    return stats, path
