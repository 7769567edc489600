"""Operator hand frames and the interface every hand-tracking source implements.

An :class:`OperatorFrame` is one tracking sample: 21 hand keypoints in MANO / MediaPipe order
(0 wrist; 1-4 thumb CMC, MCP, IP, tip; 5-8 index MCP, PIP, DIP, tip; 9-12 middle; 13-16 ring;
17-20 little; the indices are named in :mod:`handroid_data.hand_keypoints`) in metres,
expressed in a frame attached to the operator's wrist, plus the wrist pose in the operator's
world frame and a tracking-valid flag. A source is opened from its command-line form by
:func:`recorders.operator_sources.open_source`.

Frames:
* Operator world: z up, x forward (the direction the operator faces, which the teleop maps
  onto the robot base's +x), y to the operator's left. Sources convert into it.
* Wrist frame: any frame rigidly attached to the wrist, origin at the wrist keypoint. The
  retargeter does not rely on its axes: :func:`canonical_hand_frame` rebuilds a canonical one
  from the keypoints themselves (so each tracker's own axis convention does not matter).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from handroid_data.errors import HandroidError
from handroid_data.hand_keypoints import INDEX_MCP, LITTLE_MCP, MIDDLE_MCP, WRIST
from handroid_data.topics import KEYPOINT_COUNT


class SourceError(HandroidError):
    """A hand source cannot be opened or read (bad file, bad shape, unreachable host)."""


@dataclass(frozen=True)
class OperatorFrame:
    """One operator sample: time ``t`` (s, on the source's clock), ``keypoints`` (21, 3) m in
    the wrist frame, ``wrist`` (4, 4) pose of the wrist frame in the operator world, ``valid``."""

    t: float
    keypoints: np.ndarray
    wrist: np.ndarray
    valid: bool


def checked_frame(
    t: float, keypoints: np.ndarray, wrist: np.ndarray, valid: bool, where: str
) -> OperatorFrame:
    """Build a frame, raising :class:`SourceError` for wrong shapes and marking non-finite
    samples invalid (a tracker's dropout must hold the robot, not crash the recording)."""
    kp = np.asarray(keypoints, dtype=np.float64)
    wr = np.asarray(wrist, dtype=np.float64)
    if kp.shape != (KEYPOINT_COUNT, 3):
        raise SourceError(f"{where}: keypoints: expected shape (21, 3), got {kp.shape}")
    if wr.shape != (4, 4):
        raise SourceError(f"{where}: wrist: expected shape (4, 4), got {wr.shape}")
    finite = bool(np.all(np.isfinite(kp)) and np.all(np.isfinite(wr)))
    return OperatorFrame(float(t), kp, wr, bool(valid) and finite)


def canonical_hand_frame(keypoints: np.ndarray, side: str = "right") -> np.ndarray:
    """Rotation (3, 3) whose columns are the canonical hand axes in the keypoints' frame.

    z: wrist -> middle-finger MCP (along the fingers); x: the palm normal on the side the
    fingers flex to; y = z cross x. For a right hand y points to the thumb side, for a left
    hand to the little-finger side (the frame is right-handed for both).
    """
    w, index, middle, little = (keypoints[i] for i in (WRIST, INDEX_MCP, MIDDLE_MCP, LITTLE_MCP))
    z = middle - w
    z = z / np.linalg.norm(z)
    normal = _cross(index - w, little - w) if side == "right" else _cross(little - w, index - w)
    x = normal - normal.dot(z) * z
    x = x / np.linalg.norm(x)
    return np.column_stack([x, _cross(z, x), z])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The cross product a x b of two 3-vectors (np.cross costs 20 us, a tenth of a retargeting frame)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class HandSource(ABC):
    """A stream of operator frames. ``poll`` never blocks: it returns the newest frame at or
    before ``now`` (s since :meth:`start`), or ``None`` if nothing has arrived yet."""

    side: str = "right"  # which of the operator's hands drives the robot

    def start(self) -> None:  # noqa: B027 - optional hook
        """Start streaming (connect, open files); ``poll`` times count from here."""

    @abstractmethod
    def poll(self, now: float) -> OperatorFrame | None:
        """Newest frame available at time ``now`` (s since start)."""

    @property
    def finished(self) -> bool:
        """True when a finite source has no more frames (a live stream never finishes)."""
        return False

    @property
    def connected(self) -> bool:
        """False while a live source has lost its connection."""
        return True

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the connection or file."""

    def __enter__(self) -> HandSource:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()
