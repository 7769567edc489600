"""``handroid calibrate --port PORT --out FILE``: measure each joint's servo zero and sign.

The walk-through, with every servo's torque off:

1. Place the robot in the default pose of ``--pose`` (humanoid: standing straight, arms down,
   slides retracted; hand: the hand embodiment's default) and press Enter: the zero of each
   joint is its servo's reading minus the default angle in pulses (through the slide pinions).
2. With ``--signs``, for each joint in turn: turn it a little in its positive direction (the
   spec's sign convention, printed with the prompt) and press Enter: the servo's reading says
   whether it is mounted as the spec expects or reversed. Without it, the spec's nominal
   directions are kept.

The file (:mod:`envs.dxl_calibration`) is written only at the end, atomically; the robot's
backends read it with ``--calibration FILE``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from handroid_data.errors import HandroidError

MIN_TURN = 40  # pulses (3.5 deg): a smaller turn is asked again


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid calibrate`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    parser.add_argument("--port", required=True, help="serial device of the bus (or the emulator's pty)")
    parser.add_argument("--baud", type=int, default=1_000_000, help="bus baud rate (1000000)")
    parser.add_argument("--pose", choices=("humanoid", "hand"), default="humanoid", help="pose at step 1")
    parser.add_argument("--signs", action="store_true", help="also find each servo's direction (27 prompts)")
    parser.add_argument("--out", type=Path, required=True, help="calibration file to write (.json)")
    parser.set_defaults(run=_run)


def calibrate(
    port: str,
    baud: int = 1_000_000,
    pose: str = "humanoid",
    signs: bool = False,
    ask: Callable[[str], str] = input,
    say: Callable[[str], None] = print,
):
    """Run the walk-through (module docstring) on the bus at ``port``; returns the
    :class:`~envs.dxl_calibration.Calibration` (not saved). ``ask`` shows a prompt and waits for
    Enter; ``say`` prints."""
    from envs import dxl_models as dm
    from envs.dxl_bus import DynamixelBus, servo_label
    from envs.dxl_calibration import RAD_TO_PULSES, RATIO, Calibration, JointCalibration
    from envs.dynamixel_robot import check_servos
    from handroid_data.spec import SPEC

    bus = DynamixelBus(port, baud, tuple(j.servo_id for j in SPEC.joints))
    bus.open()
    try:
        check_servos(bus)
        bus.sync_write(dm.TORQUE_ENABLE, 1, np.zeros(len(SPEC.joints)))
        say(f"{port}: all {len(SPEC.joints)} servos found; torque is off, the joints move by hand.")

        def read() -> np.ndarray:
            for _ in range(3):
                block = bus.read_state(fast=False)
                if block.ok.all():
                    return block.position.astype(float)
            raise HandroidError(f"{port}: {servo_label(block.first_missing)} stopped answering")

        sign = np.array([j.servo_direction for j in SPEC.joints], dtype=float)
        if signs:
            for k, j in enumerate(SPEC.joints):
                while True:
                    before = read()[k]
                    ask(
                        f"[{k + 1}/{len(SPEC.joints)}] turn joint {j.number} {j.name} ({j.roles[pose]}) "
                        "a little in its positive direction, then press Enter "
                    )
                    turn = read()[k] - before
                    if abs(turn) >= MIN_TURN:
                        sign[k] = 1.0 if turn > 0 else -1.0
                        break
                    say(f"  servo ID {j.servo_id} turned only {turn:+.0f} pulses; turn it further")
        ask(f"place the robot in its {pose} default pose, then press Enter ")
        raw = read()
        q = np.array(SPEC.default_pose(pose))
        zero = np.rint(raw - sign * RATIO * q * RAD_TO_PULSES).astype(int)
        reversed_ = [j.name for j, s in zip(SPEC.joints, sign, strict=True) if s != j.servo_direction]
        say(
            f"zeros measured; {len(reversed_)} servo(s) mounted against the spec's direction"
            + (f": {', '.join(reversed_)}" if reversed_ else "")
        )
        rows = zip(SPEC.joints, zero, sign, strict=True)
        joints = tuple(JointCalibration(j.servo_id, int(z), int(s)) for j, z, s in rows)
        return Calibration(joints, port=port, pose=pose)
    finally:
        bus.close()


def _run(args: argparse.Namespace) -> int:
    from handroid_data.errors import check_output

    check_output(args.out, "--out")  # before the walk-through: its result is written there at the end
    calibration = calibrate(args.port, args.baud, args.pose, args.signs)
    path = calibration.save(args.out)
    print(f"wrote {path}")
    return 0
