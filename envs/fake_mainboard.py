"""The emulated mainboard: the robot's IMUs as a read-only Protocol 2.0 device (ID 200).

Its table (:data:`envs.dxl_models.IMU_BLOCKS`) holds, per IMU, the orientation quaternion (wxyz,
sensor to world), angular velocity (rad/s) and specific force (m/s^2) as float32, taken from the
scene's IMU sensors each time physics advances. Writes are refused (Access Error).
"""

from __future__ import annotations

import numpy as np

from envs import dxl_models as dm
from envs.dxl_protocol import StatusError
from envs.robot import ImuReading


class EmulatedMainboard:
    """Answers ping and read at :data:`envs.dxl_models.MAINBOARD_ID`."""

    model = None  # not a servo

    def __init__(self, baud: int = 1_000_000) -> None:
        self.baud = baud
        self.table = bytearray(dm.MAINBOARD_TABLE_SIZE)
        self.table[dm.MODEL_NUMBER : dm.MODEL_NUMBER + 2] = dm.MAINBOARD_MODEL_NUMBER.to_bytes(2, "little")
        self.table[dm.FIRMWARE_VERSION] = 1
        self.table[dm.ID] = dm.MAINBOARD_ID
        self.table[dm.STATUS_RETURN_LEVEL] = 2
        self.hardware_error = 0
        self.return_delay_s = 0.0

    @property
    def servo_id(self) -> int:
        """The mainboard's bus ID, :data:`envs.dxl_models.MAINBOARD_ID`."""
        return dm.MAINBOARD_ID

    def error_byte(self, result: StatusError = StatusError.NONE) -> int:
        """The status packet's error byte: ``result`` (a mainboard raises no Alert)."""
        return int(result)

    def read(self, address: int, length: int) -> tuple[StatusError, bytes]:
        """``length`` bytes of the table from ``address``, or Data Range Error past its end."""
        if length < 1 or address + length > len(self.table):
            return StatusError.DATA_RANGE, b""
        return StatusError.NONE, bytes(self.table[address : address + length])

    def write(self, address: int, data: bytes) -> StatusError:
        """Refuse every write (Access Error): the table is read-only."""
        return StatusError.ACCESS

    def reboot(self) -> None:
        """Nothing to clear."""

    def publish(self, imus: dict[str, ImuReading]) -> None:
        """Write each IMU in :data:`envs.dxl_models.IMU_BLOCKS` found in ``imus`` into its table
        block: quaternion (wxyz), angular velocity (rad/s), specific force (m/s^2), float32."""
        for name, address in dm.IMU_BLOCKS.items():
            imu = imus.get(name)
            if imu is None:
                continue
            values = np.concatenate([imu.quat, imu.angular_velocity, imu.linear_acceleration]).astype("<f4")
            self.table[address : address + dm.IMU_BLOCK_SIZE] = values.tobytes()
