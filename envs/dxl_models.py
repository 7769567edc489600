"""The three Dynamixel models in Handroid: their control-table addresses, units and settings.

Addresses are the X-series Protocol 2.0 control table (ROBOTIS e-Manual, e.g. "XM430-W210-T:
Control Table"); the three models share every address used here. Differences that matter:

* XC330-T288-T (model number 1220) and XM430-W210-T (1030) report Present Current (address
  126, signed, 1 mA resp. 2.69 mA per unit); the 2XC430-W250-T (1160, one ID per axis) has no
  current sensor and reports Present Load there (signed, 0.1 % of its maximum torque).
* Position: 4096 pulses per turn, 2048 at the servo's centre; velocity: 0.229 rev/min per unit;
  profile velocity: the same unit; temperature: 1 degC per unit.

The mainboard (the paper's ESP32 board that also carries the torso IMU) is modelled as one
more device on the bus, as ROBOTIS' OpenCR exposes its IMU: ID 200, a project-defined model
number, and one 40-byte block per IMU (:data:`IMU_BLOCKS`); the backend reads the torso's
block each period when the device answers at connect.

Effort is estimated from current with the datasheet's stall point (torque proportional to
current through the origin: ``tau = I * stall_torque / stall_current``), or from load as a
fraction of the stall torque; the emulator uses the same relation the other way, so a round
trip is exact and a real servo's reading is within the motor's no-load-current offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from handroid_data.errors import HandroidError

# --- control table (X series, Protocol 2.0) ----------------------------------------------------
MODEL_NUMBER = 0  # 2 bytes, read-only
FIRMWARE_VERSION = 6  # 1
ID = 7  # 1
BAUD_RATE = 8  # 1: 3 = 1 Mbaud, 4 = 2, 5 = 3, 6 = 4 Mbaud
RETURN_DELAY_TIME = 9  # 1, 2 us per unit
DRIVE_MODE = 10  # 1
OPERATING_MODE = 11  # 1
TEMPERATURE_LIMIT = 31  # 1, degC
MAX_POSITION_LIMIT = 48  # 4
MIN_POSITION_LIMIT = 52  # 4
TORQUE_ENABLE = 64  # 1
LED = 65  # 1
STATUS_RETURN_LEVEL = 68  # 1
HARDWARE_ERROR_STATUS = 70  # 1
POSITION_D_GAIN = 80  # 2
POSITION_I_GAIN = 82  # 2
POSITION_P_GAIN = 84  # 2
BUS_WATCHDOG = 98  # 1, 20 ms per unit; 0 off; reads -1 (0xFF) once it has fired
PROFILE_ACCELERATION = 108  # 4
PROFILE_VELOCITY = 112  # 4
GOAL_POSITION = 116  # 4
PRESENT_CURRENT = 126  # 2 (Present Load on the 2XC430)
PRESENT_VELOCITY = 128  # 4
PRESENT_POSITION = 132  # 4
POSITION_TRAJECTORY = 140  # 4
PRESENT_INPUT_VOLTAGE = 144  # 2, 0.1 V
PRESENT_TEMPERATURE = 146  # 1
CONTROL_TABLE_SIZE = 147

STATE_BLOCK = (PRESENT_CURRENT, PRESENT_TEMPERATURE + 1 - PRESENT_CURRENT)
"""(address, length) of the one read per period: current/load, velocity, position, the two
trajectories, input voltage and temperature (126..146, 21 bytes)."""

POSITION_MODE = 3
BAUD_CODES = {57_600: 1, 115_200: 2, 1_000_000: 3, 2_000_000: 4, 3_000_000: 5, 4_000_000: 6}
PULSES_PER_REV = 4096
CENTRE = 2048
VELOCITY_UNIT = 0.229 * 2.0 * math.pi / 60.0  # rad/s per unit
WATCHDOG_UNIT = 0.020  # s
FAST_SYNC_READ_FIRMWARE = 45
"""Firmware version from which X-series servos answer Fast Sync Read."""


class ServoModelError(HandroidError):
    """Raised for a servo model the backend does not know."""


@dataclass(frozen=True)
class ServoModel:
    """What the backend needs to know about one Dynamixel model.

    Attributes:
        name: The spec's actuator name.
        model_number: Control-table Model Number (address 0).
        current_unit: A per unit of Present Current; ``None`` where address 126 is Present Load.
        stall_torque: N*m, with ``stall_current`` (A) the datasheet's stall point (12 V; 11.1 V
            for the XC330-T288-T, the point its datasheet lists beside 0.92 N*m).
        position_p_gain / position_d_gain: Factory Position P/D gains (register values); written
            at connect, and the emulator scales the spec's simulated kp by ``P / default``.
    """

    name: str
    model_number: int
    current_unit: float | None
    stall_torque: float
    stall_current: float
    position_p_gain: int
    position_d_gain: int

    @property
    def has_current(self) -> bool:
        """Whether address 126 is Present Current (``current_unit`` known) rather than Present
        Load."""
        return self.current_unit is not None

    def effort_from_raw(self, raw: int) -> float:
        """N*m at the servo horn from a signed Present Current / Present Load value."""
        if self.current_unit is not None:
            return raw * self.current_unit * self.stall_torque / self.stall_current
        return raw * 0.001 * self.stall_torque

    def raw_from_effort(self, effort: float) -> int:
        """The inverse of :meth:`effort_from_raw`, rounded, as a signed 16-bit value."""
        if self.current_unit is not None:
            raw = effort * self.stall_current / (self.stall_torque * self.current_unit)
        else:
            raw = effort / (0.001 * self.stall_torque)
        return int(max(-32768, min(32767, round(raw))))


SERVO_MODELS: dict[str, ServoModel] = {
    m.name: m
    for m in (
        ServoModel("XC330-T288-T", 1220, 0.001, 0.92, 0.80, 400, 0),
        ServoModel("XM430-W210-T", 1030, 0.00269, 3.0, 2.3, 800, 0),
        ServoModel("2XC430-W250-T", 1160, None, 1.8, 1.4, 640, 4000),
    )
}
"""The spec's actuator names -> their Dynamixel data."""

MODEL_BY_NUMBER: dict[int, ServoModel] = {m.model_number: m for m in SERVO_MODELS.values()}


def servo_model(name: str) -> ServoModel:
    """The :class:`ServoModel` of a servo model name (the spec's actuator names).

    Args:
        name: a key of :data:`SERVO_MODELS`, e.g. ``"XC330-T288-T"``.

    Raises:
        ServoModelError: ``name`` is not a known model.
    """
    try:
        return SERVO_MODELS[name]
    except KeyError:
        raise ServoModelError(f"servo model {name!r}: expected one of {sorted(SERVO_MODELS)}") from None


def model_name(model_number: int) -> str:
    """A readable name for a Model Number, known or not."""
    m = MODEL_BY_NUMBER.get(model_number)
    return m.name if m is not None else f"model number {model_number}"


def to_signed(value: int, size: int) -> int:
    """Two's-complement value of an unsigned ``size``-byte register value."""
    bits = 8 * size
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


# --- the mainboard's IMUs, as a Protocol 2.0 device ---------------------------------------------
MAINBOARD_ID = 200
MAINBOARD_MODEL_NUMBER = 0x4844  # project-defined: the Handroid mainboard firmware
IMU_BLOCKS = {"torso": 128, "m3_tip": 168, "m4_tip": 208}
"""IMU name -> address of its 40-byte block: orientation quaternion w, x, y, z (sensor to world),
angular velocity x, y, z (rad/s, sensor frame), specific force x, y, z (m/s^2, sensor frame),
each a little-endian float32."""
IMU_BLOCK_SIZE = 40
MAINBOARD_TABLE_SIZE = 248
