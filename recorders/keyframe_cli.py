"""``handroid keyframe``: author, play and export keyframe motions (``docs/keyframes.md``).

* ``edit [FILE] [--port 8080]``: the Viser keyframe editor in the browser.
* ``play FILE --backend sim|dynamixel [--port PORT] [--out DIR]``: stream the motion through the
  robot interface at its ``rate_hz``, print whether it stayed upright, optionally record an MCAP
  episode into DIR.
* ``export FILE --to reference|mcap|lerobot --out PATH``: a tracking reference ``.npz``, an
  MCAP episode, or a LeRobot v3 dataset.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from handroid_data.errors import HandroidError, check_output


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid keyframe`` (edit / play / export) options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    edit = sub.add_parser("edit", help="open the keyframe editor (Viser, in the browser)")
    edit.add_argument("file", nargs="?", type=Path, help="keyframe file to open (created on save)")
    edit.add_argument("--port", type=int, default=8080, help="HTTP port of the editor page (8080)")
    edit.add_argument("--host", default="127.0.0.1", help="address to listen on (127.0.0.1)")
    edit.add_argument("--embodiment", choices=("humanoid", "hand"), default="humanoid", help="for a new file")
    edit.set_defaults(run=_edit)

    from envs.backends import add_backend_arguments
    from recorders.keyframe_playback import ROOT_MODES

    play = sub.add_parser("play", help="stream a motion through the robot and record it")
    play.add_argument("file", type=Path)
    add_backend_arguments(play)
    play.add_argument("--out", type=Path, help="record an MCAP episode into this folder")
    play.add_argument("--lead-in", type=float, default=1.0, help="seconds to move to the first pose (1.0)")
    play.add_argument("--hold", type=float, default=1.0, help="seconds to hold the last pose (1.0)")
    play.set_defaults(run=_play)

    export = sub.add_parser("export", help="export a motion for training")
    export.add_argument("file", type=Path)
    export.add_argument("--to", choices=("reference", "mcap", "lerobot"), required=True)
    export.add_argument("--out", type=Path, required=True, help="output .npz, .mcap or dataset folder")
    export.add_argument(
        "--root",
        choices=ROOT_MODES,
        default="floor",
        help="reference root: 'floor' (authored joints, feet on the floor) or 'physics' (simulated)",
    )
    export.add_argument("--fps", type=int, help="LeRobot frame rate (default: the motion's rate_hz)")
    export.set_defaults(run=_export)


def _task(path: Path) -> str:
    return f"keyframe motion {path.stem}"


def _edit(args: argparse.Namespace) -> int:
    from recorders.keyframe_editor import serve

    if not 0 <= args.port <= 65535:
        raise HandroidError(f"--port: expected a TCP port 0..65535, got {args.port}")
    serve(args.file, port=args.port, host=args.host, embodiment=args.embodiment)
    return 0


def _play(args: argparse.Namespace) -> int:
    from recorders.keyframe_playback import record
    from recorders.keyframes import KeyframeMotion

    motion = KeyframeMotion.load(args.file)
    if args.lead_in < 0 or args.hold < 0:
        raise HandroidError(f"--lead-in/--hold: expected seconds >= 0, got {args.lead_in} and {args.hold}")
    if args.out is not None:
        check_output(args.out, "--out", folder=True)
    hardware = {"port": args.port, "baud": args.baud, "calibration": args.calibration}
    if args.out is None:
        from recorders.keyframe_playback import make_robot, play

        robot = make_robot(args.backend, motion.embodiment, motion.rate_hz, **hardware)
        try:
            summary = play(motion, robot, None, args.lead_in, args.hold)
        finally:
            robot.close()
        print(f"{args.file.name}: {summary.line()}")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{args.file.stem}-{time.strftime('%Y%m%d-%H%M%S')}.mcap"
    n = 1
    while path.exists():
        path = args.out / f"{args.file.stem}-{time.strftime('%Y%m%d-%H%M%S')}-{n}.mcap"
        n += 1
    summary = record(motion, path, _task(args.file), args.backend, args.lead_in, args.hold, **hardware)
    print(f"{args.file.name}: {summary.line()}; recorded {path}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from recorders import keyframe_playback as kp
    from recorders.keyframes import KeyframeMotion

    motion = KeyframeMotion.load(args.file)
    if args.out.exists():
        raise HandroidError(f"{args.out}: already exists; expected a new output path")
    check_output(args.out, "--out")
    if args.fps is not None and args.fps < 1:
        raise HandroidError(f"--fps: expected a positive integer, got {args.fps}")
    if args.to == "reference":
        ref = kp.export_reference(motion, args.out, root=args.root)
        print(
            f"{args.file.name}: reference {ref.num_frames} frames at {ref.fps:g} fps "
            f"({ref.duration:.2f} s), {len(ref.body_names)} bodies, root {args.root} -> {args.out}"
        )
    elif args.to == "mcap":
        summary = kp.export_mcap(motion, args.out, _task(args.file))
        print(f"{args.file.name}: {summary.line()}; recorded {args.out}")
    else:
        report = kp.export_lerobot(motion, args.out, _task(args.file), fps=args.fps)
        print(f"{args.file.name}: {report.summary()}")
        return 0 if report.written else 1
    return 0
