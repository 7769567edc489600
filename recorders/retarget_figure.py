"""A picture of retargeting a person can judge: operator hands beside the robot hands they drove.

For a dozen frames of a recording (open, fist, spread, each pinch, each finger curled alone),
the operator's 21-keypoint skeleton is drawn beside Handroid's hand placed by forward kinematics
of the joint commands sent for that frame (matplotlib 3-D, headless). Both are drawn in the
robot's torso axes (fingers down, palm normal toward the viewer's right, index side left), the
operator mapped with the same axes the retargeter uses, each at its own scale.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from envs.handroid_body import TORSO_HALF
from handroid_data.hand_keypoints import FINGER_CHAINS, FINGERTIPS, WRIST
from recorders.digit_mapping import finger_axes
from recorders.hand_kinematics import CoupledHand

DIGIT_COLOURS = ("#e08a2e", "#3f8ce6", "#4cbf66", "#cc5999", "#8c73e6")
DIGIT_NAMES = ("thumb", "index", "middle", "ring", "little")
_TORSO_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def representative_frames(
    keypoints: np.ndarray, pinching: np.ndarray | None = None, count: int = 12, held: int = 10
) -> list[tuple[int, str]]:
    """Frame indices with labels: open, fist, spread, each pinch held ``held`` frames, each finger
    curled alone, then evenly spaced frames up to ``count``.

    Args:
        keypoints: (T, 21, 3) operator keypoints in the canonical hand frame, m.
        pinching: (T, 4) the retargeter's pinch flags (thumb-index .. thumb-little); ``None``:
            a thumb-finger distance under 2 cm is a pinch.
        count: how many frames to return.
        held: a pinch frame must follow this many pinching frames.
    """
    chains = keypoints[:, np.array(FINGER_CHAINS)]  # (T, 5, 4, 3)
    length = np.linalg.norm(np.diff(chains, axis=2), axis=3).sum(axis=2)  # (T, 5)
    curl = 1.0 - np.linalg.norm(chains[:, :, 3] - chains[:, :, 0], axis=2) / length  # 0 straight
    fingers = curl[:, 1:]
    tips = keypoints[:, list(FINGERTIPS)]
    picks: list[tuple[int, str]] = [
        (int(np.argmin(fingers.sum(1))), "open"),
        (int(np.argmax(fingers.sum(1))), "fist"),
    ]
    spread = np.linalg.norm(tips[:, 1] - tips[:, 4], axis=1) * (fingers.max(axis=1) < 0.15)
    picks.append((int(np.argmax(spread)), "spread"))
    names = ("index", "middle", "ring", "little")
    for f, name in enumerate(names):
        gap = np.linalg.norm(tips[:, f + 1] - tips[:, 0], axis=1)
        flags = gap < 0.02 if pinching is None else pinching[:, f]
        close = np.convolve(flags, np.ones(held), mode="full")[: len(gap)] >= held
        if close.any():
            k = int(np.flatnonzero(close)[np.argmin(gap[close])])
            picks.append((k, f"pinch thumb-{name}"))
    for f, name in enumerate(names):
        alone = fingers[:, f] - np.delete(fingers, f, axis=1).max(axis=1)
        picks.append((int(np.argmax(alone)), f"{name} curled"))
    chosen = {k for k, _ in picks}
    for k in np.linspace(0, len(keypoints) - 1, count + 2).astype(int)[1:-1]:
        if len(picks) >= count:
            break
        if all(abs(int(k) - c) > 5 for c in chosen):
            picks.append((int(k), "along the recording"))
            chosen.add(int(k))
    unique: dict[int, str] = {}
    for k, label in picks:
        unique.setdefault(k, label)
    return list(unique.items())[:count]


def _operator_lines(kp: np.ndarray, side: str) -> list[np.ndarray]:
    """The operator's skeleton (per digit: wrist, base .. tip) in torso axes, m."""
    axes = finger_axes(side)
    return [np.vstack([kp[WRIST], kp[list(chain)]]) @ axes.T for chain in FINGER_CHAINS]


def _torso_corners() -> np.ndarray:
    """The torso box's 8 corners (8, 3), torso frame, m."""
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * np.array(
        TORSO_HALF
    )


def _set_equal(ax, points: np.ndarray) -> None:
    centre = (points.max(axis=0) + points.min(axis=0)) / 2.0
    radius = float((points.max(axis=0) - points.min(axis=0)).max()) / 2.0 + 1e-3
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - radius, c + radius)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xticks([]), ax.set_yticks([]), ax.set_zticks([])


def draw_retargeting(
    path: Path,
    keypoints: np.ndarray,
    commands: np.ndarray,
    frames: list[tuple[int, str]],
    side: str = "right",
    notes: list[str] | None = None,
    title: str = "",
) -> Path:
    """Write the figure to ``path`` (PNG) and return it.

    Args:
        path: output file; written to a temporary name first, then renamed.
        keypoints: (T, 21, 3) operator keypoints in the canonical hand frame, m.
        commands: (T, 27) joint commands sent for each frame, spec order.
        frames: (index, label) pairs to draw (:func:`representative_frames`).
        side: the operator's hand.
        notes: one line per frame under its label (residuals, distances), or ``None``.
        title: the figure's title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hand = CoupledHand()
    columns = 3
    rows = -(-len(frames) // columns)
    fig = plt.figure(figsize=(5.6 * columns, 3.2 * rows))
    corners = _torso_corners()
    for i, (k, label) in enumerate(frames):
        human = fig.add_subplot(rows, 2 * columns, 2 * i + 1, projection="3d")
        robot = fig.add_subplot(rows, 2 * columns, 2 * i + 2, projection="3d")
        lines = _operator_lines(keypoints[k], side)
        for colour, line in zip(DIGIT_COLOURS, lines, strict=True):
            human.plot(*line.T, "-o", color=colour, markersize=2, linewidth=2)
        _set_equal(human, np.vstack(lines))
        robot_lines = hand.digit_polylines(commands[k])
        for a, b in _TORSO_EDGES:
            robot.plot(*np.stack([corners[a], corners[b]]).T, color="0.55", linewidth=1)
        for colour, line in zip(DIGIT_COLOURS, robot_lines, strict=True):
            robot.plot(*line.T, "-o", color=colour, markersize=2, linewidth=2.5)
        _set_equal(robot, np.vstack([*robot_lines, corners]))
        for ax in (human, robot):
            ax.view_init(elev=12, azim=-35)
        human.set_title(f"frame {k}: {label}", fontsize=9, loc="left")
        robot.set_title(notes[i] if notes else "robot (commanded)", fontsize=7, loc="left")
    fig.suptitle(
        title or "operator (left of each pair) and the retargeted Handroid hand (right)", fontsize=11
    )
    handles = [plt.Line2D([], [], color=c, linewidth=3) for c in DIGIT_COLOURS]
    fig.tight_layout(rect=(0.0, 0.03, 1.0, 0.97))
    fig.legend(handles, DIGIT_NAMES, loc="lower center", ncol=5, frameon=False, fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(path)
    return path
