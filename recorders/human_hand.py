"""A simple kinematic model of an adult right (or left) human hand that makes 21 MANO keypoints.

Used by the scripted operator: a grasp strategy sets per-digit closure and the thumb's
opposition, and the model produces keypoints as a hand tracker would report them.

Frame: the canonical hand frame of :func:`recorders.operator_frame.canonical_hand_frame`
(origin at the wrist; z toward the middle-finger MCP; x the palm normal on the flexion side;
y = z cross x, the thumb side for a right hand). Lengths in metres, angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# MCP (thumb: CMC) positions for a right hand, and phalanx lengths (proximal, middle, distal).
_BASES = {
    "thumb": (0.012, 0.026, 0.028),
    "index": (0.0, 0.024, 0.090),
    "middle": (0.0, 0.0, 0.092),
    "ring": (0.0, -0.020, 0.087),
    "little": (0.0, -0.038, 0.077),
}
_BONES = {
    "thumb": (0.040, 0.032, 0.028),
    "index": (0.045, 0.026, 0.022),
    "middle": (0.050, 0.030, 0.024),
    "ring": (0.047, 0.028, 0.023),
    "little": (0.037, 0.021, 0.020),
}
_SPREAD = {"index": 0.12, "middle": 0.0, "ring": -0.10, "little": -0.22}  # rad, abduction at spread 1
DIGIT_NAMES = ("thumb", "index", "middle", "ring", "little")


@dataclass(frozen=True)
class HandPose:
    """Closure of each digit in [0, 1] (0 open, 1 fist), spread in [0, 1], and the thumb's
    opposition in [0, 1] (0 beside the index, 1 across the palm toward the little finger)."""

    closure: tuple[float, float, float, float, float] = (0.1, 0.1, 0.1, 0.1, 0.1)
    spread: float = 0.3
    opposition: float = 0.3


def hand_keypoints(pose: HandPose, side: str = "right") -> np.ndarray:
    """The 21 keypoints (21, 3) of ``pose`` in the canonical hand frame (m)."""
    kp = np.zeros((21, 3))
    x = np.array([1.0, 0.0, 0.0])
    for d, name in enumerate(DIGIT_NAMES):
        c = float(np.clip(pose.closure[d], 0.0, 1.0))
        base = np.array(_BASES[name])
        if name == "thumb":
            o = float(np.clip(pose.opposition, 0.0, 1.0))
            start = np.array([0.25 + 0.35 * o, 0.75 - 0.55 * o, 0.55])  # open: radial and distal
            curl = np.array([0.5, -0.6 - 0.3 * o, 0.45])  # toward the palm and the fingers
            flex = np.array([0.55, 0.5, 0.45]) * c * 1.9
        else:
            a = _SPREAD[name] * pose.spread * (1.0 - c)
            start = np.array([0.0, np.sin(a), np.cos(a)])
            curl = x
            flex = np.array([0.9, 1.4, 0.9]) * c
        start, curl = start / np.linalg.norm(start), curl - curl.dot(start / np.linalg.norm(start)) * start
        curl = curl / np.linalg.norm(curl)
        point, angle = base, 0.0
        first = 1 + 4 * d
        kp[first] = base
        for k in range(3):
            angle += flex[k]
            point = point + _BONES[name][k] * (np.cos(angle) * start + np.sin(angle) * curl)
            kp[first + k + 1] = point
    if side == "left":
        kp[:, 1] *= -1.0  # the mirror image; the canonical frame stays right-handed
    return kp
