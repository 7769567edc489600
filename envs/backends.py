"""``--backend sim|dynamixel``: one place that turns the command line into a :class:`Robot`.

Every verb that drives a robot (``record teleop``, ``keyframe play``, ``gait play``, ``run``)
takes the same options (:func:`add_backend_arguments`) and builds its robot with
:func:`make_robot`: the simulated scene, or the Dynamixel bus at ``--port`` (a U2D2, or the pty
that ``handroid fake-bus`` prints) with the calibration file of ``handroid calibrate``.
:func:`record_events` routes a robot's own events (the safety layer's) into an episode.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

from envs.robot import Robot
from handroid_data.errors import HandroidError

BACKENDS: tuple[str, ...] = ("sim", "dynamixel")


class BackendError(HandroidError):
    """Raised for backend options that do not fit together (names the flag)."""


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """``--backend``, and for the Dynamixel bus ``--port``, ``--baud``, ``--calibration``."""
    parser.add_argument("--backend", choices=BACKENDS, default="sim", help="robot backend (sim)")
    parser.add_argument(
        "--port", default=None, help="--backend dynamixel: serial device of the servo bus (or fake-bus's pty)"
    )
    parser.add_argument(
        "--baud", type=int, default=1_000_000, help="--backend dynamixel: baud rate (1000000)"
    )
    parser.add_argument(
        "--calibration", type=Path, default=None, help="--backend dynamixel: file from `handroid calibrate`"
    )


def make_robot(
    backend: str,
    scene: str,
    rate_hz: float,
    port: str | None = None,
    baud: int = 1_000_000,
    calibration: Path | None = None,
    embodiment: str | None = None,
    paced: bool = True,
) -> Robot:
    """The robot of ``backend`` controlled at ``rate_hz``: ``scene`` in simulation, the bus at
    ``port`` on hardware (which must be in ``embodiment`` when one is given). ``paced``: the
    hardware's step waits for the period (``False`` where the caller's loop keeps the rate)."""
    if backend == "sim":
        from envs.sim_robot import SimRobot

        if port is not None:
            raise BackendError(f"--port {port}: only for --backend dynamixel")
        return SimRobot(scene, control_hz=rate_hz)
    if backend != "dynamixel":
        raise BackendError(f"backend: expected one of {list(BACKENDS)}, got {backend!r}")
    if not port:
        raise BackendError(
            "port: expected the servo bus's serial device with --backend dynamixel "
            "(e.g. /dev/ttyUSB0, or the path `handroid fake-bus` prints)"
        )
    from envs.dxl_calibration import Calibration
    from envs.dynamixel_robot import DynamixelConfig, DynamixelRobot

    cal = Calibration.load(calibration) if calibration is not None else Calibration.nominal()
    config = DynamixelConfig(port=port, baud=baud, control_hz=rate_hz, calibration=cal, realtime=paced)
    robot = DynamixelRobot(config)
    if embodiment is not None and robot.embodiment != embodiment:
        robot.close()
        raise BackendError(
            f"{port}: the robot is in the {robot.embodiment} embodiment (from its slides); this needs the "
            f"{embodiment} embodiment: switch it first"
        )
    return robot


def robot_from_args(
    args: argparse.Namespace, scene: str, rate_hz: float, embodiment: str | None = None, paced: bool = True
) -> Robot:
    """:func:`make_robot` from the options of :func:`add_backend_arguments`."""
    return make_robot(args.backend, scene, rate_hz, args.port, args.baud, args.calibration, embodiment, paced)


class EventRecorder:
    """Logs a robot's own events into an episode writer, stamped by ``clock`` (the recording's
    time, s; the robot's time kept as ``robot_time``) or, without one, by the robot's time minus
    ``offset``. :attr:`last_t` is the latest time logged, so an ``end`` event can follow it."""

    def __init__(self, writer, clock: Callable[[], float] | None = None, offset: float = 0.0) -> None:
        self.writer, self.clock, self.offset = writer, clock, offset
        self.last_t = 0.0

    def __call__(self, t: float, kind: str, **fields) -> None:
        """Log event ``kind`` with ``fields`` at robot time ``t`` (s), restamped by ``clock``
        (``t`` kept as ``robot_time``) or as ``t - offset``, and never before the previous event."""
        if self.clock is not None:
            fields["robot_time"] = round(t, 6)
            t = self.clock()
        else:
            t = t - self.offset
        t = max(t, self.last_t)
        self.writer.log_event(t, kind, **fields)
        self.last_t = t

    def end_time(self, t: float) -> float:
        """``t``, or later if an event was logged after it."""
        return max(t, self.last_t)

    def not_before(self, t: float) -> None:
        """Stamp later events at ``t`` or after (the caller logged an event at ``t``)."""
        self.last_t = max(self.last_t, t)


def record_events(
    robot: Robot, writer, clock: Callable[[], float] | None = None, offset: float = 0.0
) -> EventRecorder:
    """Route ``robot``'s own events into ``writer`` (an ``EpisodeWriter``); see :class:`EventRecorder`."""
    recorder = EventRecorder(writer, clock, offset)
    robot.set_event_sink(recorder)
    return recorder


def wall_clock() -> Callable[[], float]:
    """Seconds since now (a recording's clock for a real-time loop)."""
    start = time.perf_counter()
    return lambda: time.perf_counter() - start
