"""One emulated Dynamixel X-series servo: its control table and the rules the firmware enforces.

The table is the model's byte image (:mod:`envs.dxl_models` addresses, little-endian). The
rules kept, because the backend depends on them:

* EEPROM fields (addresses below 64: ID, baud rate, return delay, operating mode, limits) can
  be written only with torque off (else Access Error);
* read-only fields (model number, firmware, hardware error, present values) refuse writes;
* Goal Position outside Min/Max Position Limit is refused in position mode (Data Limit Error);
  extended position mode (4) takes any value;
* on Torque Enable 1, Goal Position becomes Present Position (the servo holds where it is);
* overheating (Present Temperature above Temperature Limit) sets the Hardware Error Status bit,
  turns torque off and raises the Alert bit in every status packet until a reboot;
* the Bus Watchdog: with a non-zero value, no instruction for that many 20 ms stops the servo
  (goal := present), the field reads 0xFF and goal writes get Data Range Error until 0 is
  written.

Physics (present position, velocity, current, temperature) is written by
:class:`envs.fake_bus_physics.ServoPhysics` through :meth:`set_present`.
"""

from __future__ import annotations

from envs import dxl_models as dm
from envs.dxl_protocol import ALERT, HardwareError, StatusError

_READ_ONLY = (
    (dm.MODEL_NUMBER, 2),
    (dm.FIRMWARE_VERSION, 1),
    (dm.HARDWARE_ERROR_STATUS, 1),
    (dm.PRESENT_CURRENT - 6, dm.CONTROL_TABLE_SIZE - (dm.PRESENT_CURRENT - 6)),  # 120..146
)
_EEPROM_END = 64
FIRMWARE = 46
AMBIENT_C = 30.0


def _in(address: int, length: int, field: tuple[int, int]) -> bool:
    return address < field[0] + field[1] and field[0] < address + length


class EmulatedServo:
    """A servo of ``model`` answering at ``servo_id`` (see the module docstring)."""

    def __init__(self, servo_id: int, model: dm.ServoModel, baud: int = 1_000_000) -> None:
        self.model = model
        self.table = bytearray(dm.CONTROL_TABLE_SIZE)
        self._set(dm.MODEL_NUMBER, 2, model.model_number)
        self._set(dm.FIRMWARE_VERSION, 1, FIRMWARE)
        self._set(dm.ID, 1, servo_id)
        self._set(dm.BAUD_RATE, 1, dm.BAUD_CODES[baud])
        self._set(dm.RETURN_DELAY_TIME, 1, 250)
        self._set(dm.OPERATING_MODE, 1, dm.POSITION_MODE)
        self._set(dm.TEMPERATURE_LIMIT, 1, 80 if model.has_current and model.stall_torque > 1 else 70)
        self._set(dm.MAX_POSITION_LIMIT, 4, dm.PULSES_PER_REV - 1)
        self._set(dm.MIN_POSITION_LIMIT, 4, 0)
        self._set(dm.STATUS_RETURN_LEVEL, 1, 2)
        self._set(dm.POSITION_P_GAIN, 2, model.position_p_gain)
        self._set(dm.POSITION_D_GAIN, 2, model.position_d_gain)
        self._set(dm.PRESENT_INPUT_VOLTAGE, 2, 120)
        self.temperature = AMBIENT_C  # degC, continuous (the table holds it rounded)
        self._set(dm.PRESENT_TEMPERATURE, 1, round(AMBIENT_C))
        self.watchdog_fired = False

    # --- raw access ----------------------------------------------------------------------

    def _set(self, address: int, size: int, value: int) -> None:
        self.table[address : address + size] = (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little")

    def get(self, address: int, size: int, signed: bool = False) -> int:
        """The little-endian integer of ``size`` bytes at ``address`` (two's complement if
        ``signed``)."""
        return int.from_bytes(self.table[address : address + size], "little", signed=signed)

    @property
    def servo_id(self) -> int:
        """The servo's ID, as its table holds it."""
        return self.table[dm.ID]

    @property
    def baud(self) -> int:
        """The baud rate its Baud Rate field selects (57 600 for an unknown code)."""
        code = self.table[dm.BAUD_RATE]
        return next((b for b, c in dm.BAUD_CODES.items() if c == code), 57_600)

    @property
    def torque_on(self) -> bool:
        """Whether Torque Enable is on."""
        return bool(self.table[dm.TORQUE_ENABLE])

    @property
    def hardware_error(self) -> int:
        """The Hardware Error Status bits (:class:`envs.dxl_protocol.HardwareError`)."""
        return self.table[dm.HARDWARE_ERROR_STATUS]

    @property
    def return_delay_s(self) -> float:
        """The servo's Return Delay Time, s (2 us per unit)."""
        return self.table[dm.RETURN_DELAY_TIME] * 2e-6

    @property
    def extended(self) -> bool:
        """Whether the servo is in extended position mode (operating mode 4: no position limits)."""
        return self.table[dm.OPERATING_MODE] == 4

    def goal(self) -> int:
        """Goal Position, pulses (signed)."""
        return self.get(dm.GOAL_POSITION, 4, signed=True)

    def error_byte(self, result: StatusError = StatusError.NONE) -> int:
        """The status packet's error byte: ``result``, with the Alert bit while a hardware error is
        set."""
        return int(result) | (ALERT if self.hardware_error else 0)

    # --- instructions ------------------------------------------------------------------

    def read(self, address: int, length: int) -> tuple[StatusError, bytes]:
        """``length`` bytes of the table from ``address``, or Data Range Error past its end."""
        if length < 1 or address + length > dm.CONTROL_TABLE_SIZE:
            return StatusError.DATA_RANGE, b""
        return StatusError.NONE, bytes(self.table[address : address + length])

    def write(self, address: int, data: bytes) -> StatusError:
        """Write ``data`` at ``address`` under the firmware's rules (module docstring); returns the
        status error, ``StatusError.NONE`` when written."""
        n = len(data)
        if n < 1 or address + n > dm.CONTROL_TABLE_SIZE:
            return StatusError.DATA_RANGE
        if any(_in(address, n, f) for f in _READ_ONLY):
            return StatusError.ACCESS
        if address < _EEPROM_END and self.torque_on:
            return StatusError.ACCESS
        if _in(address, n, (dm.GOAL_POSITION, 4)):
            if self.watchdog_fired:
                return StatusError.DATA_RANGE
            if address != dm.GOAL_POSITION or n < 4:
                return StatusError.DATA_LENGTH
            goal = int.from_bytes(data[:4], "little", signed=True)
            low, high = self.get(dm.MIN_POSITION_LIMIT, 4), self.get(dm.MAX_POSITION_LIMIT, 4)
            if not self.extended and not low <= goal <= high:
                return StatusError.DATA_LIMIT
        if _in(address, n, (dm.TORQUE_ENABLE, 1)):
            on = data[dm.TORQUE_ENABLE - address]
            if on and self.hardware_error:
                return StatusError.RESULT_FAIL  # a servo in shutdown refuses torque until rebooted
            if on and not self.torque_on:
                self._set(dm.GOAL_POSITION, 4, self.get(dm.PRESENT_POSITION, 4, signed=True))
        if _in(address, n, (dm.BUS_WATCHDOG, 1)) and data[dm.BUS_WATCHDOG - address] == 0:
            self.watchdog_fired = False
        self.table[address : address + n] = data
        return StatusError.NONE

    def reboot(self) -> None:
        """Clear a shutdown: torque off, hardware error cleared, watchdog off."""
        self._set(dm.TORQUE_ENABLE, 1, 0)
        self._set(dm.HARDWARE_ERROR_STATUS, 1, 0)
        self._set(dm.BUS_WATCHDOG, 1, 0)
        self.watchdog_fired = False

    # --- the firmware's own reactions ------------------------------------------------------

    def check_watchdog(self, silent_s: float) -> None:
        """Fire the Bus Watchdog if no instruction came for longer than its period."""
        period = self.table[dm.BUS_WATCHDOG]
        if 0 < period < 0xFF and silent_s > period * dm.WATCHDOG_UNIT and not self.watchdog_fired:
            self.watchdog_fired = True
            self._set(dm.BUS_WATCHDOG, 1, 0xFF)
            self._set(dm.GOAL_POSITION, 4, self.get(dm.PRESENT_POSITION, 4, signed=True))

    def set_present(self, position: int, velocity: int, load: int, temperature: float) -> None:
        """Present values from physics (pulses, 0.229 rev/min units, current/load units, degC)."""
        self._set(dm.PRESENT_POSITION, 4, position)
        self._set(dm.PRESENT_VELOCITY, 4, velocity)
        self._set(dm.PRESENT_CURRENT, 2, load)
        self._set(dm.POSITION_TRAJECTORY, 4, self.goal())
        self.temperature = temperature
        self._set(dm.PRESENT_TEMPERATURE, 1, max(0, min(255, round(temperature))))
        if (
            temperature > self.table[dm.TEMPERATURE_LIMIT]
            and not self.hardware_error & HardwareError.OVERHEATING
        ):
            self._set(dm.HARDWARE_ERROR_STATUS, 1, self.hardware_error | HardwareError.OVERHEATING)
            self._set(dm.TORQUE_ENABLE, 1, 0)
