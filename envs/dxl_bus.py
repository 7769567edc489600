"""Handroid's Dynamixel bus through the ROBOTIS Dynamixel SDK: ping, register access, and the
two group transfers of a control period.

Why the SDK and not lerobot's ``DynamixelMotorsBus``: lerobot's bus reads one register per
group read (position, velocity, current and temperature would be four transactions, and the bus
time of four headers per servo), does not know the XM430-W210-T or the 2XC430-W250-T (its model
tables stop at other X models), calibrates by writing homing offsets into the servos' EEPROM
rather than a file, and imports lerobot (seconds) for a robot that is often driven without it.
The SDK is ROBOTIS' own, small, and what lerobot itself uses underneath; its version stays below
3.9 so that ``lerobot[dynamixel]`` installs beside it.

One period's traffic is a sync write of the 27 goal positions and one (fast) sync read of
addresses 126..146 (current or load, velocity, position, trajectories, voltage, temperature).
The fast sync read (firmware 45+) answers in one status packet, 4 bytes of overhead per servo
instead of 11. Every transaction holds :attr:`DynamixelBus.lock`, so the safety watchdog can
turn torque off from its own thread.
"""

from __future__ import annotations

import os
import select
import threading
import time
from dataclasses import dataclass

import numpy as np
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from envs import dxl_models as dm
from envs.dxl_protocol import ALERT, HEADER, STATUS, PacketReader, crc16, wire_seconds
from handroid_data.errors import HandroidError
from handroid_data.spec import SPEC

_NAMES = {j.servo_id: j.name for j in SPEC.joints}
RX_MARGIN_S = 0.05
TRIES = 3  # attempts of a single-servo transaction that got no (valid) answer


def servo_label(servo_id: int) -> str:
    """``servo ID 12 (joint m3_twist, XC330-T288-T)``."""
    name = _NAMES.get(servo_id)
    if name is None:
        return f"servo ID {servo_id}"
    return f"servo ID {servo_id} (joint {name}, {SPEC.joint(name).actuator})"


class BusError(HandroidError):
    """Raised when the bus cannot be opened or a servo does not answer as expected."""


@dataclass(frozen=True)
class StateBlock:
    """One read of the state block of every servo, in request order.

    ``ok`` (N,) says which servos answered (the rest hold zeros); ``error`` (N,) their status
    error bytes; raw fields are the control table's integers."""

    ok: np.ndarray
    error: np.ndarray
    load: np.ndarray  # Present Current (mA units of the model) or Present Load (0.1 %)
    velocity: np.ndarray  # 0.229 rev/min
    position: np.ndarray  # pulses
    voltage: np.ndarray  # 0.1 V
    temperature: np.ndarray  # degC
    first_missing: int | None  # servo ID of the first servo that did not answer

    @classmethod
    def decode(cls, ids: tuple[int, ...], rows: dict[int, tuple[bytes, int]]) -> StateBlock:
        """Unpack the servos' state-block rows (``{servo_id: (bytes, error)}``) in the order of
        ``ids``; a missing or short row leaves that servo's fields 0 and ``ok`` False."""
        length = dm.STATE_BLOCK[1]
        raw = np.zeros((len(ids), length), dtype=np.uint8)
        ok = np.zeros(len(ids), dtype=bool)
        error = np.zeros(len(ids), dtype=np.uint8)
        for k, i in enumerate(ids):
            if i in rows and len(rows[i][0]) == length:
                raw[k] = np.frombuffer(bytes(rows[i][0]), dtype=np.uint8)
                ok[k], error[k] = True, rows[i][1]
        missing = [i for i, good in zip(ids, ok, strict=True) if not good]
        return cls(
            ok=ok,
            error=error,
            load=raw[:, 0:2].copy().view("<i2")[:, 0].astype(np.int64),
            velocity=raw[:, 2:6].copy().view("<i4")[:, 0].astype(np.int64),
            position=raw[:, 6:10].copy().view("<i4")[:, 0].astype(np.int64),
            voltage=raw[:, 18:20].copy().view("<u2")[:, 0].astype(np.int64),
            temperature=raw[:, 20].astype(np.int64),
            first_missing=missing[0] if missing else None,
        )

    @property
    def alert(self) -> np.ndarray:
        """(N,) bool: the servo reports a hardware error (Alert bit of its status)."""
        return (self.error & ALERT).astype(bool) & self.ok


class DynamixelBus:
    """The port and the servos ``ids`` on it (spec order)."""

    def __init__(self, port: str, baud: int, ids: tuple[int, ...]) -> None:
        if baud not in dm.BAUD_CODES:
            raise BusError(f"{port}: baud rate: expected one of {sorted(dm.BAUD_CODES)}, got {baud}")
        self.port_name, self.baud, self.ids = port, baud, tuple(ids)
        self.port = PortHandler(port)
        self.packets = PacketHandler(2.0)
        self.lock = threading.RLock()
        self.is_open = False

    def open(self) -> None:
        """Open the serial port at :attr:`baud` and drain stale bytes; raises :class:`BusError`
        if the port cannot be opened."""
        try:
            opened = self.port.openPort() and self.port.setBaudRate(self.baud)
        except Exception as exc:  # pyserial raises SerialException / OSError subclasses
            raise BusError(f"{self.port_name}: cannot open the serial port ({exc})") from None
        if not opened:
            raise BusError(f"{self.port_name}: cannot open the serial port at {self.baud} baud")
        self.is_open = True
        self.drain()

    def drain(self, quiet_s: float = 0.02, max_s: float = 0.5) -> None:
        """Discard what arrives until the line has been quiet for ``quiet_s`` (late answers to a
        host that went away), at most ``max_s``."""
        fd, end = self.port.ser.fd, time.perf_counter() + max_s
        with self.lock:
            while time.perf_counter() < end and select.select([fd], [], [], quiet_s)[0]:
                os.read(fd, 4096)

    def close(self) -> None:
        """Close the serial port (nothing if it is closed already)."""
        with self.lock:
            if self.is_open:
                self.port.closePort()
                self.is_open = False

    # --- single servos --------------------------------------------------------------------

    def ping(self, servo_id: int, tries: int = TRIES) -> tuple[int, int] | None:
        """``(model_number, firmware_version)`` of ``servo_id``, or ``None`` if it is silent
        (``tries`` pings: one lost packet does not make a servo missing)."""
        with self.lock:
            for _ in range(tries):
                self.port.ser.reset_input_buffer()
                model, result, _ = self.packets.ping(self.port, servo_id)
                if result == COMM_SUCCESS:
                    break
            else:
                return None
            firmware, result, _ = self.packets.read1ByteTxRx(self.port, servo_id, dm.FIRMWARE_VERSION)
        return (model, firmware if result == COMM_SUCCESS else 0)

    def write(self, servo_id: int, address: int, size: int, value: int, what: str) -> None:
        """Write ``value`` to ``address``; raises :class:`BusError` naming the servo and ``what``."""
        fn = {1: self.packets.write1ByteTxRx, 2: self.packets.write2ByteTxRx, 4: self.packets.write4ByteTxRx}
        with self.lock:
            for _ in range(TRIES):
                self.port.ser.reset_input_buffer()
                result, error = fn[size](self.port, servo_id, address, value & ((1 << (8 * size)) - 1))
                if result == COMM_SUCCESS:
                    break
        if result != COMM_SUCCESS or error & 0x7F:
            raise BusError(
                f"{self.port_name}: {servo_label(servo_id)}: writing {what} = {value} (address {address}) "
                f"failed: {self._why(result, error)}"
            )

    def read(self, servo_id: int, address: int, size: int, what: str) -> int:
        """Read ``size`` (1, 2 or 4) bytes at ``address`` of ``servo_id`` as an unsigned integer;
        raises :class:`BusError` naming the servo and ``what`` if every try fails or the servo
        reports an error."""
        fn = {1: self.packets.read1ByteTxRx, 2: self.packets.read2ByteTxRx, 4: self.packets.read4ByteTxRx}
        with self.lock:
            for _ in range(TRIES):
                self.port.ser.reset_input_buffer()
                value, result, error = fn[size](self.port, servo_id, address)
                if result == COMM_SUCCESS:
                    break
        if result != COMM_SUCCESS or error & 0x7F:
            raise BusError(
                f"{self.port_name}: {servo_label(servo_id)}: reading {what} (address {address}) failed: "
                f"{self._why(result, error)}"
            )
        return int(value)

    def _why(self, result: int, error: int) -> str:
        if result != COMM_SUCCESS:
            return self.packets.getTxRxResult(result)
        return self.packets.getRxPacketError(error)

    # --- group transfers ------------------------------------------------------------------

    def sync_write(self, address: int, size: int, values: np.ndarray) -> None:
        """One sync write of ``values`` (N,) to ``address`` of every servo (no answer)."""
        data = np.asarray(values, dtype="<i8").astype(f"<i{size}" if size > 1 else "<i1", copy=False)
        param = bytearray()
        raw = data.view(np.uint8).reshape(len(self.ids), size)
        for i, row in zip(self.ids, raw, strict=True):
            param.append(i)
            param += row.tobytes()
        with self.lock:
            result = self.packets.syncWriteTxOnly(self.port, address, size, list(param), len(param))
        if result != COMM_SUCCESS:
            raise BusError(f"{self.port_name}: sync write (address {address}): {self._why(result, 0)}")

    def read_state(self, fast: bool) -> StateBlock:
        """One (fast) sync read of the state block of every servo. Never raises for a servo that
        does not answer: :attr:`StateBlock.ok` says who did.

        The instruction goes out through the SDK; the answers are taken with one blocking read
        of the bytes they must have (pyserial waits in ``select``) and checked with
        :mod:`envs.dxl_protocol`, instead of the SDK's receive loop, which polls the port
        without sleeping and on a small host takes the CPU that the rest of the loop needs."""
        address, length = dm.STATE_BLOCK
        n = len(self.ids)
        expected = (10 + (length + 4) * n) if fast else n * (11 + length)
        with self.lock:
            self.port.ser.reset_input_buffer()  # late answers of an earlier read are not this one's
            result = self.packets.syncReadTx(self.port, address, length, list(self.ids), n, fast)
            if result != COMM_SUCCESS:
                return StateBlock.decode(self.ids, {})
            raw = self._receive(expected)
        return StateBlock.decode(self.ids, _fast_rows(raw, length) if fast else _sync_rows(raw, length))

    def _receive(self, n_bytes: int) -> bytes:
        """Up to ``n_bytes`` from the port, waiting at most their wire time plus
        :data:`RX_MARGIN_S` (the USB adapter's latency timer must be 1 ms, see the docs).
        Waits in ``select`` on the port's descriptor (POSIX), without touching the port's
        settings (pyserial's timeout setter re-applies termios)."""
        fd = self.port.ser.fd
        deadline = time.perf_counter() + wire_seconds(n_bytes, self.baud) * 1.5 + RX_MARGIN_S
        buf = bytearray()
        try:
            while len(buf) < n_bytes:
                left = deadline - time.perf_counter()
                if left <= 0 or not select.select([fd], [], [], left)[0]:
                    break
                buf += os.read(fd, n_bytes - len(buf))
        finally:
            self.port.is_using = False
        return bytes(buf)

    def read_block(self, device_id: int, address: int, length: int) -> bytes | None:
        """``length`` bytes from ``address`` of one device (one read instruction), or ``None``
        when it does not answer or answers with an error."""
        with self.lock:
            self.port.ser.reset_input_buffer()
            if self.packets.readTx(self.port, device_id, address, length) != COMM_SUCCESS:
                return None
            raw = self._receive(11 + length)
        for packet in PacketReader().feed(raw):
            if packet.is_status and packet.servo_id == device_id and len(packet.params) == length:
                return None if packet.error & 0x7F else packet.params
        return None

    def cycle_bytes(self, fast: bool, imu: bool = False) -> int:
        """Bytes on the wire for one period: the sync write of goals, the read and its answers
        (and the read of the torso IMU's block)."""
        n, length = len(self.ids), dm.STATE_BLOCK[1]
        write = 14 + 5 * n
        read = 14 + n
        answers = (10 + (length + 4) * n) if fast else n * (11 + length)
        return write + read + answers + ((14 + 11 + dm.IMU_BLOCK_SIZE) if imu else 0)

    def cycle_seconds(self, fast: bool, imu: bool = False) -> float:
        """Bus time (s) of one period's packets at this baud rate (return delay 0)."""
        return wire_seconds(self.cycle_bytes(fast, imu), self.baud)


def _sync_rows(raw: bytes, length: int) -> dict[int, tuple[bytes, int]]:
    """Answers of a sync read: one status packet per servo; stops at the first bad one."""
    rows: dict[int, tuple[bytes, int]] = {}
    reader = PacketReader()
    for packet in reader.feed(raw):
        if packet.is_status and len(packet.params) == length:
            rows[packet.servo_id] = (packet.params, packet.error or 0)
    return rows


def _fast_rows(raw: bytes, length: int) -> dict[int, tuple[bytes, int]]:
    """Answers of a fast sync read: one packet, ``error, ID, data, CRC`` per servo; all or none
    (a corrupted or cut packet loses every servo, as it does for the SDK)."""
    if len(raw) < 10 or raw[:4] != HEADER or raw[7] != STATUS:
        return {}
    size = raw[5] | raw[6] << 8
    if len(raw) != 7 + size or crc16(raw[:-2]) != (raw[-2] | raw[-1] << 8):
        return {}
    rows: dict[int, tuple[bytes, int]] = {}
    for k in range(8, len(raw) - 2 - length - 3, length + 4):
        rows[raw[k + 1]] = (raw[k + 2 : k + 2 + length], raw[k])
    return rows
