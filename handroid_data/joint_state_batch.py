"""All ``sensor_msgs/msg/JointState`` messages of a topic decoded at once, when they share a layout.

A recorder writes every joint-state message of a topic with the same frame id, the same joint
names and the same array lengths; in CDR those messages then have the same bytes except the
stamp and the three ``float64`` arrays, at the same offsets. Decoding them one by one with the
generic decoder (``mcap_ros2``, pure Python) re-reads the 27 names of every message and costs
about half of a conversion; here the first message's layout is walked once, every message is
checked to match it byte for byte outside the stamp and the arrays, and the arrays are read
for all messages with one numpy view. Anything else (another layout in one of the messages, a
big-endian file, trailing bytes) returns ``None`` and the caller decodes message by message.

CDR (XCDR1, ROS 2's ``cdr`` encoding): a 4-byte encapsulation header (``00 01`` = little
endian), then the fields in order, each aligned to its size relative to the end of the header;
a string is a ``uint32`` length (with the terminating NUL) and its bytes; a sequence a
``uint32`` count and its elements (aligned only if there is one).
"""

from __future__ import annotations

import struct

import numpy as np

_CDR_LE = b"\x00\x01"
_HEADER = 4
_STAMP = slice(4, 12)  # int32 sec, uint32 nanosec


class _Walker:
    """Reads a CDR buffer field by field (alignment relative to the encapsulation header)."""

    def __init__(self, data: bytes) -> None:
        self.data, self.pos = data, _HEADER

    def align(self, size: int) -> None:
        self.pos += -(self.pos - _HEADER) % size

    def uint32(self) -> int:
        self.align(4)
        (value,) = struct.unpack_from("<I", self.data, self.pos)
        self.pos += 4
        return value

    def string(self) -> str:
        length = self.uint32()
        raw = self.data[self.pos : self.pos + length]
        if length == 0 or len(raw) != length or raw[-1] != 0:
            raise ValueError("bad string")
        self.pos += length
        return raw[:-1].decode("utf-8")

    def float64_array(self) -> tuple[int, int]:
        """(offset, count) of a ``float64[]`` sequence (an empty one has no alignment padding)."""
        count = self.uint32()
        if count:
            self.align(8)
        offset = self.pos
        self.pos += 8 * count
        if self.pos > len(self.data):
            raise ValueError("array past the end")
        return offset, count


def joint_states(datas: list[bytes]) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray] | None:
    """Names and position, velocity, effort (N, count) float64 arrays (count 0: an empty array)
    of the CDR messages ``datas``, or ``None`` if they do not all share the first one's layout."""
    if not datas or datas[0][:2] != _CDR_LE:
        return None
    first = datas[0]
    try:
        w = _Walker(first)
        w.pos = _STAMP.stop
        w.string()  # frame id
        names = [w.string() for _ in range(w.uint32())]
        arrays = [w.float64_array() for _ in range(3)]
    except (ValueError, struct.error, UnicodeDecodeError):
        return None
    length = len(first)
    if w.pos != length or any(len(d) != length for d in datas):
        return None
    buf = np.frombuffer(b"".join(datas), np.uint8).reshape(len(datas), length)
    skeleton = np.ones(length, bool)
    skeleton[_STAMP] = False
    for offset, count in arrays:
        skeleton[offset : offset + 8 * count] = False
    if not (buf[:, skeleton] == buf[0, skeleton]).all():
        return None
    values = [
        np.ascontiguousarray(buf[:, offset : offset + 8 * count]).view("<f8").astype(np.float64, copy=False)
        for offset, count in arrays
    ]
    return names, values[0], values[1], values[2]
