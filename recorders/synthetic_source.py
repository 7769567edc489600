"""The scripted (synthetic) operator: a hand source driven by a script instead of a person.

A script maps time (s) to an :class:`OperatorCommand` (hand pose and wrist pose in the
operator world: z up, x forward). Built-in scripts: ``open_close`` (the hand closes and opens
every 4 s while the wrist traces a small circle), ``pinch`` (thumb-index pinches), ``still``.
Grasp strategies pass their own callable. Frames are produced at ``rate`` Hz, with optional
small tracking noise (seeded), like a tracker's output.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from recorders.human_hand import HandPose, hand_keypoints
from recorders.operator_frame import HandSource, OperatorFrame, SourceError

# Palm facing down, fingers pointing forward (+x): canonical hand axes in the operator world.
PALM_DOWN = np.column_stack([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class OperatorCommand:
    """What a synthetic operator does at one instant.

    Args:
        hand: a hand pose, or the 21 keypoints (21, 3) themselves (m, wrist frame).
        wrist: (4, 4) the wrist pose in the operator world (m).
    """

    hand: HandPose | np.ndarray  # a hand pose, or the 21 keypoints (21, 3) themselves (m, wrist frame)
    wrist: np.ndarray  # (4, 4) wrist pose in the operator world, m


Script = Callable[[float], OperatorCommand]


def _pose(position, rotation=PALM_DOWN) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, position
    return out


def open_close(t: float) -> OperatorCommand:
    """Script: the hand opens and closes (4 s period) while the wrist circles (3 cm, 6 s).

    Args:
        t: time since the start, s.
    """
    c = 0.5 - 0.5 * np.cos(2 * np.pi * t / 4.0)
    circle = 0.03 * np.array([np.cos(2 * np.pi * t / 6.0) - 1.0, np.sin(2 * np.pi * t / 6.0), 0.0])
    return OperatorCommand(HandPose(closure=(0.6 * c, c, c, c, c), spread=0.3 * (1 - c)), _pose(circle))


def pinch(t: float) -> OperatorCommand:
    """Script: the thumb and index close toward a pinch and open again (3 s period), the wrist still.

    Args:
        t: time since the start, s.
    """
    c = 0.5 - 0.5 * np.cos(2 * np.pi * t / 3.0)
    return OperatorCommand(
        HandPose(closure=(0.35 + 0.35 * c, 0.2 + 0.45 * c, 0.1, 0.1, 0.1), opposition=0.2), _pose(0)
    )


def still(t: float) -> OperatorCommand:
    """Script: the hand relaxed (:class:`HandPose` defaults), the wrist still.

    Args:
        t: time since the start, s (unused).
    """
    return OperatorCommand(HandPose(), _pose(np.zeros(3)))


SCRIPTS: dict[str, Script] = {"open_close": open_close, "pinch": pinch, "still": still}


class SyntheticOperator(HandSource):
    """Frames from ``script`` at ``rate`` Hz; ``duration`` (s) ends a finite script."""

    def __init__(
        self,
        script: str | Script = "open_close",
        rate: float = 60.0,
        duration: float | None = None,
        noise: float = 0.0005,
        seed: int = 0,
        side: str = "right",
    ):
        if isinstance(script, str):
            if script not in SCRIPTS:
                raise SourceError(f"synthetic:{script}: unknown script; expected one of {sorted(SCRIPTS)}")
            script = SCRIPTS[script]
        self.script, self.rate, self.duration, self.noise, self.side = script, rate, duration, noise, side
        self._rng = np.random.default_rng(seed)
        self._now = 0.0

    def poll(self, now: float) -> OperatorFrame | None:
        """The script's frame at ``now`` (s) rounded down to the ``1 / rate`` grid (held at
        ``duration``): keypoints (21, 3; m, wrist frame) plus Gaussian noise of ``noise`` m, and
        the wrist pose (4, 4)."""
        self._now = now
        t = np.floor(now * self.rate + 1e-9) / self.rate
        if self.duration is not None:
            t = min(t, self.duration)
        command = self.script(t)
        hand = command.hand
        keypoints = (
            hand_keypoints(hand, self.side) if isinstance(hand, HandPose) else np.array(hand, dtype=float)
        )
        if self.noise > 0:
            keypoints = keypoints + self._rng.normal(0.0, self.noise, keypoints.shape)
        return OperatorFrame(float(t), keypoints, command.wrist, True)

    @property
    def finished(self) -> bool:
        """Whether a finite script has been polled at or past its ``duration``."""
        return self.duration is not None and self._now >= self.duration
