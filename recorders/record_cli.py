"""``handroid record teleop``: record one teleoperation episode to MCAP."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from envs.scenes import SCENE_EMBODIMENT


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="record_command", metavar="KIND", required=True)
    p = sub.add_parser("teleop", help="teleoperate the hand (and the arm) and record the episode")
    p.add_argument("--source", required=True, help="avp:HOST[:PORT] | replay:PATH | synthetic[:SCRIPT]")
    p.add_argument(
        "--backend", choices=["sim"], default="sim", help="robot backend (the real one comes later)"
    )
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
    from envs.sim_robot import SimRobot
    from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
    from recorders.operator_frame import SourceError
    from recorders.operator_sources import open_source
    from recorders.retargeting import Retargeter
    from recorders.teleop import TeleopLoop
    from recorders.wrist_mapping import WristMapper

    live = args.source.startswith("avp:")
    if live and args.fast:
        raise SourceError(f"--fast: a live source ({args.source}) runs in real time")
    if args.seconds is None and args.source.startswith("synthetic"):
        raise SourceError("--seconds: a synthetic operator never ends; give the episode length")
    source = open_source(args.source, seed=args.seed)
    source.side = args.hand
    robot = SimRobot(args.scene, control_hz=args.rate)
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
        loop = TeleopLoop(
            source,
            robot,
            Retargeter(side=args.hand),
            wrist,
            writer,
            rate_hz=args.rate,
            realtime=not args.fast,
        )
        stats = loop.run(args.seconds, task=args.task)
    print(f"recorded {path}: {stats.line()}")
    return 0
