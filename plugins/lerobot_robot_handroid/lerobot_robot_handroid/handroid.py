"""Handroid as a lerobot ``Robot``: the toolkit's Dynamixel backend behind lerobot's interface.

Observations and actions are flat dicts keyed ``<joint>.pos`` (the spec's 27 joints, spec order;
rad, m for the two slides), what lerobot's dataset writer stores as ``observation.state`` and
``action``. :meth:`Handroid.send_action` is one control period of
:class:`envs.dynamixel_robot.DynamixelRobot` (the sync write of the goals and the sync read of
the state, through the safety layer) and returns the action actually sent (clamped to the joint
limits and the largest step); :meth:`Handroid.get_observation` returns the state read then (at
connect: the state read at connect). lerobot's loop keeps the rate, so the backend does not
wait for the period itself.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np
from lerobot.robots.robot import Robot

from envs.dxl_calibration import Calibration
from envs.robot_safety import SafetyLimits
from handroid_data.errors import HandroidError
from handroid_data.spec import JOINT_NAMES
from lerobot_robot_handroid.config_handroid import HandroidConfig

KEYS = tuple(f"{name}.pos" for name in JOINT_NAMES)


class Handroid(Robot):
    """Handroid as a lerobot ``Robot`` (``--robot.type=handroid``; the module docstring).

    Args:
        config: the port, baud rate, calibration and safety settings (:class:`HandroidConfig`).
    """

    config_class = HandroidConfig
    name = "handroid"

    def __init__(self, config: HandroidConfig) -> None:
        self.handroid_calibration: Calibration | None = None
        super().__init__(config)
        self.config = config
        self.robot = None
        self.cameras: dict = {}

    # --- features -------------------------------------------------------------------------

    @cached_property
    def observation_features(self) -> dict[str, type]:
        """``<joint>.pos`` for the 27 spec joints (rad, m for the slides), each a float."""
        return dict.fromkeys(KEYS, float)

    @cached_property
    def action_features(self) -> dict[str, type]:
        """``<joint>.pos`` for the 27 spec joints: position targets (rad, m for the slides)."""
        return dict.fromkeys(KEYS, float)

    # --- calibration (Handroid's file format, not lerobot's MotorCalibration) ------------------

    def _load_calibration(self, fpath: Path | None = None) -> None:
        self.handroid_calibration = Calibration.load(fpath or self.calibration_fpath)

    def _save_calibration(self, fpath: Path | None = None) -> None:
        self.handroid_calibration.save(fpath or self.calibration_fpath)

    def _calibration(self) -> Calibration | None:
        c = self.config.calibration
        if c == "nominal":
            return Calibration.nominal()
        if c is not None:
            return Calibration.load(c)
        return self.handroid_calibration

    @property
    def is_calibrated(self) -> bool:
        """Whether a calibration is at hand: ``nominal``, a file given in the config, or the one
        loaded from lerobot's calibration file."""
        return self._calibration() is not None

    def calibrate(self) -> None:
        """Handroid's walk-through (``handroid calibrate``): zeros at the default pose, then the
        direction of each servo; saved to lerobot's calibration file for this robot id."""
        from envs.calibrate_cli import calibrate

        was_connected = self.is_connected
        if was_connected:
            self.disconnect()
        self.handroid_calibration = calibrate(self.config.port, self.config.baud, signs=True)
        self._save_calibration()
        print(f"calibration saved to {self.calibration_fpath}")
        if was_connected:
            self.connect(calibrate=False)

    # --- connection -------------------------------------------------------------------------

    @property
    def is_connected(self) -> bool:
        """Whether the Dynamixel backend is open."""
        return self.robot is not None

    def connect(self, calibrate: bool = True) -> None:
        """Open the Dynamixel backend on the configured port (the robot's own connect: checks,
        configuration, torque on); without a calibration, run :meth:`calibrate` first, or raise
        :class:`HandroidError` when ``calibrate`` is False."""
        from envs.dynamixel_robot import DynamixelConfig, DynamixelRobot

        if self.is_connected:
            raise HandroidError(f"{self}: already connected to {self.config.port}")
        if not self.is_calibrated:
            if not calibrate:
                raise HandroidError(
                    f"{self}: no calibration at {self.calibration_fpath}; run lerobot-calibrate, or pass "
                    "--robot.calibration=nominal or a file from `handroid calibrate`"
                )
            self.calibrate()
        cfg = self.config
        self.robot = DynamixelRobot(
            DynamixelConfig(
                port=cfg.port,
                baud=cfg.baud,
                control_hz=cfg.fps,
                calibration=self._calibration(),
                embodiment=cfg.embodiment,
                safety=SafetyLimits(watchdog_s=cfg.watchdog_s),
                realtime=False,  # lerobot's loop waits for the period
            )
        )

    def configure(self) -> None:
        """Done at connect (operating modes, limits, gains, profile velocity, watchdog)."""

    def disconnect(self) -> None:
        """Close the backend: torque off, port closed (nothing if not connected)."""
        if self.robot is not None:
            self.robot.close()  # torque off
            self.robot = None

    # --- data ---------------------------------------------------------------------------------

    def _require(self):
        if self.robot is None:
            raise HandroidError(f"{self}: not connected; call connect() first")
        return self.robot

    def get_observation(self) -> dict[str, float]:
        """The 27 joint positions of the latest state read, keyed ``<joint>.pos`` (rad / m)."""
        state = self._require().read_state()
        return dict(zip(KEYS, (float(v) for v in state.position), strict=True))

    def send_action(self, action: dict[str, float]) -> dict[str, float]:
        """Run one control period towards ``action`` (``<joint>.pos``, rad / m; a joint left out
        keeps its last target); returns the targets actually sent, after the safety clamps."""
        robot = self._require()
        unknown = sorted(set(action) - set(KEYS))
        if unknown:
            raise HandroidError(
                f"{self}: action keys {unknown}: expected '<joint>.pos' for the spec's joints"
            )
        targets = robot.last_sent.copy()
        for k, key in enumerate(KEYS):
            if key in action:
                targets[k] = float(action[key])
        robot.command(targets)
        robot.step()
        return dict(zip(KEYS, (float(v) for v in np.asarray(robot.last_sent)), strict=True))
