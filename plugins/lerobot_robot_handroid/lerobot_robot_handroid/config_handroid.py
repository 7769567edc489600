"""The configs of the Handroid robot and of the keyframe teleoperator (lerobot's registry)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.robots.config import RobotConfig
from lerobot.teleoperators.config import TeleoperatorConfig


@RobotConfig.register_subclass("handroid")
@dataclass(kw_only=True)
class HandroidConfig(RobotConfig):
    """``--robot.type=handroid --robot.port=/dev/ttyUSB0``.

    Attributes:
        port: Serial device of the servo bus (a U2D2, or the pty of ``handroid fake-bus``).
        baud: Bus baud rate.
        fps: Control rate the robot is driven at (lerobot's ``--dataset.fps``), 1/s; sets the
            safety layer's step limit.
        calibration: ``"nominal"`` (the spec's mounting), a calibration file from
            ``handroid calibrate``, or ``None``: lerobot's calibration file for this robot id,
            written by ``lerobot-calibrate`` (which runs Handroid's walk-through).
        embodiment: ``"hand"`` / ``"humanoid"``; ``None``: read from the slides.
        watchdog_s: Torque goes off when no action arrives for this long, s. lerobot's loops
            pause between episodes while they save, hence longer than the toolkit's default.
        cameras: None yet; lerobot's scripts expect the field.
    """

    port: str
    baud: int = 1_000_000
    fps: float = 30.0
    calibration: str | None = "nominal"
    embodiment: str | None = None
    watchdog_s: float = 10.0
    cameras: dict = field(default_factory=dict)


@TeleoperatorConfig.register_subclass("handroid_keyframes")
@dataclass(kw_only=True)
class HandroidKeyframesConfig(TeleoperatorConfig):
    """``--teleop.type=handroid_keyframes --teleop.file=motion.json``: a keyframe motion
    (``handroid keyframe edit``) as joint-position actions, in time since connect; the last pose
    is held after the end (``loop``: start again)."""

    file: Path
    loop: bool = False
