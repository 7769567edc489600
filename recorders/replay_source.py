"""Replay of a recorded hand motion as an operator hand source.

Files: ``.npy`` of shape (T, 21, 3) (keypoints only), or ``.npz`` with ``keypoints`` (T, 21, 3),
optional ``wrist`` (T, 4, 4) (default: the identity, a still wrist) and optional ``t`` (T,) in
seconds (default: ``1 / rate`` apart, 30 Hz). Keypoints are metres in a wrist frame, MANO order.
A sample with non-finite values is replayed as a tracking dropout (``valid=False``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from recorders.operator_frame import HandSource, OperatorFrame, SourceError, checked_frame


class ReplaySource(HandSource):
    """Hand frames replayed from a ``.npy`` / ``.npz`` file (the module docstring).

    Args:
        path: the file: keypoints (T, 21, 3) in m, wrist frame; optional wrist poses and times.
        rate: the sample rate when the file has no times, Hz.
        side: the hand the frames are of, ``"right"`` or ``"left"``.

    Raises:
        SourceError: the file cannot be read or its arrays have the wrong shapes.
    """

    def __init__(self, path: str | Path, rate: float = 30.0, side: str = "right"):
        self.path = Path(path)
        self.side = side
        keypoints, wrist, t = _load(self.path, rate)
        self.keypoints, self.wrist, self.t = keypoints, wrist, t - t[0]
        self._last = -1

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Time (s) from the first to the last sample."""
        return float(self.t[-1])

    def poll(self, now: float) -> OperatorFrame | None:
        """The last sample at or before ``now`` (s since the first sample), or ``None`` before
        it; a non-finite sample comes back as a frame with ``valid=False``."""
        k = int(np.searchsorted(self.t, now + 1e-6, side="right")) - 1  # 1 us: float tick times
        if k < 0:
            return None
        self._last = k
        return checked_frame(self.t[k], self.keypoints[k], self.wrist[k], True, str(self.path))

    @property
    def finished(self) -> bool:
        """Whether the last sample has been returned."""
        return self._last >= len(self.t) - 1


def _load(path: Path, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not path.is_file():
        raise SourceError(f"{path}: no such file")
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise SourceError(f"{path}: not a .npy/.npz array file ({exc})") from None
    if isinstance(data, np.ndarray):
        keypoints, wrist, t = data, None, None
    else:
        if "keypoints" not in data:
            raise SourceError(f"{path}: missing field 'keypoints'; expected keypoints (T, 21, 3)")
        keypoints = data["keypoints"]
        wrist = data["wrist"] if "wrist" in data else None
        t = data["t"] if "t" in data else None
    if keypoints.ndim != 3 or keypoints.shape[1:] != (21, 3) or len(keypoints) == 0:
        raise SourceError(f"{path}: keypoints: expected shape (T, 21, 3) with T > 0, got {keypoints.shape}")
    n = len(keypoints)
    if wrist is None:
        wrist = np.broadcast_to(np.eye(4), (n, 4, 4))
    elif wrist.shape != (n, 4, 4):
        raise SourceError(f"{path}: wrist: expected shape ({n}, 4, 4), got {wrist.shape}")
    if t is None:
        t = np.arange(n) / rate
    elif t.shape != (n,):
        raise SourceError(f"{path}: t: expected shape ({n},), got {t.shape}")
    elif not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise SourceError(f"{path}: t: expected finite, strictly increasing seconds")
    return keypoints.astype(np.float64), wrist.astype(np.float64), t.astype(np.float64)
