"""``handroid fake-bus``: the Protocol 2.0 servo-bus emulator on a pseudo-terminal.

    handroid fake-bus [--scene humanoid] [--baud 1000000] [--assembled SEED] [--link PATH]
                      [--fault T:COMMAND ...] [--seconds S]

Prints ``fake-bus: 27 servos (...) on /dev/pts/N`` and serves until ``quit`` / end of input /
Ctrl-C; console commands on stdin inject faults (:mod:`envs.fake_bus`).
"""

from __future__ import annotations

import argparse

from envs.scenes import SCENES


def _fault(text: str) -> tuple[float, str]:
    at, sep, command = text.partition(":")
    try:
        return float(at), command
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T:COMMAND like '2.0:silent 12', got {text!r}") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid fake-bus`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    parser.add_argument("--scene", choices=SCENES, default="humanoid", help="MuJoCo scene the servos move")
    parser.add_argument("--baud", type=int, default=1_000_000, help="the servos' baud rate (1000000)")
    parser.add_argument(
        "--assembled",
        type=int,
        metavar="SEED",
        default=None,
        help="servos mounted with random zero offsets and a few reversed (what calibration must find)",
    )
    parser.add_argument(
        "--link", default=None, help="also make this symlink to the pty (e.g. /tmp/ttyHANDROID)"
    )
    parser.add_argument(
        "--fault",
        type=_fault,
        action="append",
        default=[],
        metavar="T:COMMAND",
        help="run a console command T s after start, e.g. '2.0:silent 12', '1:heat 13 20', '3:crc 0.5'",
    )
    parser.add_argument("--seconds", type=float, default=None, help="stop after this long")
    parser.add_argument("--seed", type=int, default=0, help="seed of the CRC-fault draws")
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    import sys

    from envs.fake_bus import FakeBus, FakeBusError
    from envs.fake_bus_physics import Mounting

    if args.seconds is not None and not args.seconds > 0:
        raise FakeBusError(f"--seconds: expected a positive duration (s), got {args.seconds}")
    mounting = Mounting.assembled(args.assembled) if args.assembled is not None else None
    bus = FakeBus(args.scene, args.baud, mounting, seed=args.seed)
    for at, command in args.fault:
        try:
            bus.check_command(command)
        except FakeBusError as exc:
            raise FakeBusError(f"--fault {at:g}:{command}: {exc}") from None
    console = sys.stdin if sys.stdin is not None and not sys.stdin.closed else None
    try:
        bus.serve(console=console, link=args.link, schedule=args.fault, seconds=args.seconds)
    except KeyboardInterrupt:
        pass
    return 0
