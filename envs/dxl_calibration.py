"""Servo calibration: the map between each joint's position (spec frame) and its servo's pulses.

For joint ``j`` with servo angle ``theta`` (rad at the horn; a slide's pinion turns
``theta = x / PINION_RADIUS`` for travel ``x`` in m)::

    pulses = zero_j + sign_j * theta * 4096 / (2 pi)

``zero_j`` is the servo's reading at joint position 0 and ``sign_j`` (+1 / -1) how the servo is
mounted. Without a file, ``zero`` is the servo's centre (2048) and ``sign`` the spec's nominal
``servo_direction``. ``handroid calibrate --port PORT`` measures both and writes the file
(:mod:`envs.calibrate_cli`). Velocities and efforts use the same sign and pinion.

The file (JSON, written atomically)::

    {"format": 1, "spec_version": "1.0", "port": "/dev/ttyUSB0", "pose": "humanoid",
     "joints": {"m1_abd": {"servo_id": 1, "zero": 2051, "sign": 1}, ...}}
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envs.dxl_models import CENTRE, PULSES_PER_REV, VELOCITY_UNIT
from handroid_data.atomic_file import atomic_output
from handroid_data.errors import HandroidError
from handroid_data.spec import PINION_RADIUS, SPEC, JointType

FORMAT = 1
RAD_TO_PULSES = PULSES_PER_REV / (2.0 * math.pi)
RATIO = np.array([1.0 / PINION_RADIUS if j.type is JointType.PRISMATIC else 1.0 for j in SPEC.joints])
"""Servo rad per joint unit, spec order: 1 for a revolute joint, 1 / pinion radius for a slide."""


class CalibrationError(HandroidError):
    """Raised for a missing or malformed calibration file (names the file, joint and field)."""


@dataclass(frozen=True)
class JointCalibration:
    """Where one servo's zero is and which way it turns.

    Args:
        servo_id: the servo's bus ID.
        zero: the servo position (pulses) at joint position 0.
        sign: +1 if a positive joint angle is a positive pulse count, -1 if the servo is reversed.
    """

    servo_id: int
    zero: int  # pulses at joint position 0
    sign: int  # +1 or -1


@dataclass(frozen=True)
class Calibration:
    """Per-joint zero and sign for the 27 joints in spec order (see the module docstring)."""

    joints: tuple[JointCalibration, ...]
    port: str | None = None
    pose: str = "humanoid"

    def __post_init__(self) -> None:
        if len(self.joints) != len(SPEC.joints):
            raise CalibrationError(f"calibration: expected {len(SPEC.joints)} joints, got {len(self.joints)}")

    @classmethod
    def nominal(cls) -> Calibration:
        """Servo centre at joint zero, the spec's mounting signs."""
        return cls(tuple(JointCalibration(j.servo_id, CENTRE, j.servo_direction) for j in SPEC.joints))

    @property
    def ids(self) -> tuple[int, ...]:
        """The servo IDs of the 27 joints, spec order."""
        return tuple(c.servo_id for c in self.joints)

    # --- conversions (arrays in spec order) ------------------------------------------------

    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cached = self.__dict__.get("_cache")
        if cached is None:
            zero = np.array([c.zero for c in self.joints], dtype=float)
            sign = np.array([c.sign for c in self.joints], dtype=float)
            cached = (zero, sign, RATIO)
            object.__setattr__(self, "_cache", cached)
        return cached

    def pulses(self, q: np.ndarray) -> np.ndarray:
        """Goal pulses (int64, 27) for joint positions ``q`` (rad / m)."""
        zero, sign, ratio = self._arrays()
        return np.rint(zero + sign * ratio * np.asarray(q, dtype=float) * RAD_TO_PULSES).astype(np.int64)

    def position(self, pulses: np.ndarray) -> np.ndarray:
        """Joint positions (rad / m) from present pulses."""
        zero, sign, ratio = self._arrays()
        return (np.asarray(pulses, dtype=float) - zero) * sign / (ratio * RAD_TO_PULSES)

    def velocity(self, raw: np.ndarray) -> np.ndarray:
        """Joint velocities (rad/s / m/s) from Present Velocity values (0.229 rev/min)."""
        _, sign, ratio = self._arrays()
        return np.asarray(raw, dtype=float) * VELOCITY_UNIT * sign / ratio

    def effort(self, horn_torque: np.ndarray) -> np.ndarray:
        """Joint efforts (N*m / N) from servo horn torques (N*m)."""
        _, sign, ratio = self._arrays()
        return np.asarray(horn_torque, dtype=float) * sign * ratio

    # --- file ---------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """The calibration as the file's JSON object (see the module docstring)."""
        return {
            "format": FORMAT,
            "spec_version": SPEC.version,
            "port": self.port,
            "pose": self.pose,
            "joints": {
                j.name: {"servo_id": c.servo_id, "zero": c.zero, "sign": c.sign}
                for j, c in zip(SPEC.joints, self.joints, strict=True)
            },
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the calibration file to ``path`` atomically; returns the path."""
        path = Path(path)
        with atomic_output(path, "w") as f:
            f.write(json.dumps(self.to_dict(), indent=2) + "\n")
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Calibration:
        """Read a calibration file; raises :class:`CalibrationError` naming the file, joint and
        field when it is missing, not JSON, of another format, or has a servo ID, zero or sign
        that does not fit the spec."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise CalibrationError(
                f"{path}: no such calibration file; write one with `handroid calibrate --port PORT`"
            ) from None
        except json.JSONDecodeError as exc:
            raise CalibrationError(f"{path}: not JSON ({exc})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            got = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise CalibrationError(f"{path}: field 'format': expected {FORMAT}, got {got!r}")
        joints = data.get("joints")
        if not isinstance(joints, dict):
            raise CalibrationError(f"{path}: field 'joints': expected an object keyed by joint name")
        unknown = sorted(set(joints) - set(SPEC.joint_names))
        if unknown:
            raise CalibrationError(f"{path}: field 'joints': unknown joints {unknown}")
        out = []
        for j in SPEC.joints:
            entry = joints.get(j.name)
            where = f"{path}: joint {j.name!r} (servo ID {j.servo_id})"
            if not isinstance(entry, dict):
                raise CalibrationError(f"{where}: missing; expected {{'servo_id', 'zero', 'sign'}}")
            if entry.get("servo_id") != j.servo_id:
                raise CalibrationError(
                    f"{where}: field 'servo_id': expected {j.servo_id} (the spec's), "
                    f"got {entry.get('servo_id')!r}"
                )
            zero = entry.get("zero")
            if not isinstance(zero, int) or isinstance(zero, bool):
                raise CalibrationError(f"{where}: field 'zero': expected integer pulses, got {zero!r}")
            if entry.get("sign") not in (1, -1):
                raise CalibrationError(f"{where}: field 'sign': expected 1 or -1, got {entry.get('sign')!r}")
            out.append(JointCalibration(j.servo_id, zero, int(entry["sign"])))
        return cls(tuple(out), port=data.get("port"), pose=str(data.get("pose", "humanoid")))
