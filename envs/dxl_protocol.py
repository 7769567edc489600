"""Dynamixel Protocol 2.0 packets: CRC-16, byte stuffing, instruction and status packets.

The wire format (ROBOTIS e-Manual, "DYNAMIXEL Protocol 2.0")::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM ... | CRC_L CRC_H

``LEN`` counts the bytes after itself (instruction, parameters after stuffing, CRC). A status
packet is an instruction packet whose instruction is ``0x55`` and whose first parameter is the
error byte. Inside the instruction and parameters, every ``FF FF FD`` is sent as
``FF FF FD FD`` (byte stuffing) so that a header never appears inside a packet; the CRC covers
the stuffed bytes from the header to the last parameter. The CRC is CRC-16 with polynomial
``0x8005``, initial value 0, no reflection (CRC-16/BUYPASS), sent low byte first.

This module is the emulator's codec (:mod:`envs.fake_bus`); the hardware backend speaks through
the Dynamixel SDK, and the tests check the two against each other and against the e-Manual's
example packets. Multi-byte values are little-endian everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, IntFlag

from handroid_data.errors import HandroidError

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
STATUS = 0x55
MAX_ID = 252
BITS_PER_BYTE = 10
"""UART frame of one byte on the Dynamixel bus: start bit, 8 data bits, stop bit."""


class PacketError(HandroidError):
    """Raised for bytes that are not a valid Protocol 2.0 packet (names what is wrong)."""


class Instruction(IntEnum):
    """Dynamixel Protocol 2.0 instruction codes (the INST byte of an instruction packet)."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REBOOT = 0x08
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92


class StatusError(IntEnum):
    """Bits 0-6 of a status packet's error byte: the instruction's result."""

    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7


ALERT = 0x80
"""Bit 7 of the error byte: the servo has a hardware error (read Hardware Error Status, 70)."""


class HardwareError(IntFlag):
    """Bits of Hardware Error Status (address 70)."""

    INPUT_VOLTAGE = 0x01
    OVERHEATING = 0x04
    MOTOR_ENCODER = 0x08
    ELECTRICAL_SHOCK = 0x10
    OVERLOAD = 0x20


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """The Protocol 2.0 CRC of ``data`` (CRC-16/BUYPASS: poly 0x8005, init 0, unreflected);
    ``crc`` continues a CRC computed over the bytes before ``data``."""
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) ^ table[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """``body`` (instruction + parameters) with ``FD`` inserted after every ``FF FF FD``."""
    return body.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def unstuff(body: bytes) -> bytes:
    """The inverse of :func:`stuff`."""
    return body.replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


def encode(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """One packet (instruction, or status with ``instruction=STATUS``) with stuffing and CRC."""
    if not 0 <= servo_id <= BROADCAST_ID:
        raise PacketError(f"packet ID: expected 0..{BROADCAST_ID}, got {servo_id}")
    body = stuff(bytes((instruction,)) + bytes(params))
    length = len(body) + 2
    head = HEADER + bytes((servo_id, length & 0xFF, length >> 8))
    packet = head + body
    crc = crc16(packet)
    return packet + bytes((crc & 0xFF, crc >> 8))


def encode_status(servo_id: int, error: int = 0, params: bytes = b"") -> bytes:
    """A status packet: ``0x55``, the error byte, then ``params``."""
    return encode(servo_id, STATUS, bytes((error,)) + bytes(params))


@dataclass(frozen=True)
class Packet:
    """A decoded packet: ``params`` unstuffed; for a status packet ``error`` is the error byte
    and ``params`` what follows it; ``size`` the bytes it took on the wire."""

    servo_id: int
    instruction: int
    params: bytes
    error: int | None = None
    size: int = 0

    @property
    def is_status(self) -> bool:
        """Whether this is a status packet (instruction ``0x55``)."""
        return self.instruction == STATUS


def decode(packet: bytes) -> Packet:
    """Decode one whole packet; raises :class:`PacketError` naming the bad field."""
    if len(packet) < 10:
        raise PacketError(f"packet: expected at least 10 bytes, got {len(packet)}: {packet.hex(' ')}")
    if packet[:4] != HEADER:
        raise PacketError(f"packet header: expected ff ff fd 00, got {packet[:4].hex(' ')}")
    length = packet[5] | (packet[6] << 8)
    if len(packet) != 7 + length:
        raise PacketError(f"packet length field: says {length} bytes follow it, got {len(packet) - 7}")
    crc = packet[-2] | (packet[-1] << 8)
    expected = crc16(packet[:-2])
    if crc != expected:
        raise PacketError(f"packet CRC: expected 0x{expected:04x}, got 0x{crc:04x}")
    body = unstuff(packet[7:-2])
    instruction = body[0]
    if instruction == STATUS:
        if len(body) < 2:
            raise PacketError("status packet: expected an error byte after 0x55")
        return Packet(packet[4], instruction, body[2:], body[1], len(packet))
    return Packet(packet[4], instruction, body[1:], size=len(packet))


class PacketReader:
    """Splits a byte stream into packets, as a servo's receiver does.

    :meth:`feed` bytes as they arrive; it returns the packets completed so far. Bytes before a
    header are skipped (line noise, a partial packet); a packet with a bad CRC is counted in
    :attr:`crc_errors` and dropped, as a servo drops it (it answers nothing).
    """

    MAX_LENGTH = 1024  # bytes after the length field; longer means a corrupted length

    def __init__(self) -> None:
        self._buf = bytearray()
        self.crc_errors = 0
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[Packet]:
        """Append ``data`` to the buffer; returns the packets it completed, in order (a partial
        packet waits for the next call)."""
        self._buf += data
        out: list[Packet] = []
        buf = self._buf
        while True:
            start = buf.find(HEADER)
            if start < 0:
                keep = 3 if len(buf) >= 3 else len(buf)  # a header may be split across reads
                self.skipped_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                break
            if start:
                self.skipped_bytes += start
                del buf[:start]
            if len(buf) < 7:
                break
            length = buf[5] | (buf[6] << 8)
            if length < 3 or length > self.MAX_LENGTH:
                self.skipped_bytes += 1
                del buf[:1]
                continue
            if len(buf) < 7 + length:
                break
            raw = bytes(buf[: 7 + length])
            del buf[: 7 + length]
            try:
                out.append(decode(raw))
            except PacketError:
                self.crc_errors += 1
        return out


# --- parameters of the instructions the emulator and the tests build ------------------------


def u16(value: int) -> bytes:
    """``value`` as two little-endian bytes (Protocol 2.0's byte order).

    Args:
        value: an integer; only its low 16 bits are kept.
    """
    return (value & 0xFFFF).to_bytes(2, "little")


def read_params(address: int, length: int) -> bytes:
    """Parameters of a READ: the control-table address and the length.

    Args:
        address: the first control-table address to read.
        length: the number of bytes to read.
    """
    return u16(address) + u16(length)


def write_params(address: int, data: bytes) -> bytes:
    """Parameters of a WRITE: the control-table address, then the data.

    Args:
        address: the first control-table address to write.
        data: the bytes to write there.
    """
    return u16(address) + bytes(data)


def sync_read_params(address: int, length: int, ids: list[int] | tuple[int, ...]) -> bytes:
    """Parameters of a SYNC READ: address, length, then the servo IDs to read.

    Args:
        address: the control-table address read on every servo.
        length: the number of bytes read on every servo.
        ids: the bus IDs of the servos, in the order they answer.
    """
    return u16(address) + u16(length) + bytes(ids)


def sync_write_params(address: int, length: int, data: dict[int, bytes]) -> bytes:
    """Parameters of a SYNC WRITE: address, length, then each ID with its data.

    Args:
        address: the control-table address written on every servo.
        length: the number of bytes written on every servo.
        data: bus ID -> its ``length`` bytes.

    Raises:
        PacketError: one servo's data is not ``length`` bytes.
    """
    out = bytearray(u16(address) + u16(length))
    for servo_id, value in data.items():
        if len(value) != length:
            raise PacketError(f"sync write ID {servo_id}: expected {length} data bytes, got {len(value)}")
        out += bytes((servo_id,)) + bytes(value)
    return bytes(out)


def fast_sync_read_status(replies: list[tuple[int, int, bytes]]) -> bytes:
    """The one status packet of a Fast Sync Read, for ``(servo_id, error, data)`` replies in
    request order: ``0x55``, then per servo ``error, ID, data, CRC`` (the CRC of the packet so
    far), under broadcast ID; the whole packet's CRC ends it. Not byte-stuffed (the SDK
    decodes it without unstuffing)."""
    if not replies:
        raise PacketError("fast sync read: expected at least one reply")
    size = sum(len(d) + 4 for _, _, d in replies) + 3  # + instruction + final CRC
    packet = bytearray(HEADER + bytes((BROADCAST_ID, size & 0xFF, size >> 8, STATUS)))
    crc = crc16(packet)
    for servo_id, error, data in replies:
        part = bytes((error, servo_id)) + bytes(data)
        crc = crc16(part, crc)
        tail = bytes((crc & 0xFF, crc >> 8))
        crc = crc16(tail, crc)
        packet += part + tail
    return bytes(packet + bytes((crc & 0xFF, crc >> 8)))


def wire_seconds(n_bytes: int, baud: int) -> float:
    """Time (s) that ``n_bytes`` take on a bus at ``baud`` bits/s (10 bits per byte)."""
    return n_bytes * BITS_PER_BYTE / baud
