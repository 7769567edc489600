"""Where each of Handroid's fingertips should be for an operator's hand: the retargeting targets.

Handroid's palm is not a scaled human palm. Its index and little fingers (the arm modules) start
beside the torso, 6 cm to either side of the centre line and 9 cm below the wrist point; its
middle and ring fingers (the leg modules) start 11 cm below it; its thumb (the head module)
starts at the wrist point and points away from the fingers. One scale applied to the operator's
wrist -> fingertip vectors (the first implementation) asked for fingertips 3-12 cm outside what
the robot's open hand reaches, so every vector missed by more than the Huber threshold and the
objective was flat and had several minima (issue 20).

So the palm part of each wrist -> fingertip vector comes from the robot and the finger part from
the operator: the target of digit ``d`` is

    P_d = B_d + (l_d / L_d) M_d (h_tip,d - h_base,d)

with ``B_d`` the robot digit's base (its abduction joint) in the torso frame, ``l_d`` the robot
digit's straight length, ``L_d`` the operator's digit length (the sum of its three bones,
averaged over the frames seen: a person's bones do not change length, and the average removes
the tracker's noise), ``h_base`` the operator's MCP (thumb: CMC) and ``h_tip`` the fingertip in
the canonical hand frame, and ``M_d`` the canonical hand axes -> torso axes (fingers -> torso
-z, palm normal -> torso +x, index side -> torso +y). An open operator finger maps onto the
robot's straight finger, a curled one onto the robot finger curled as much (the chord shrinks
by the same fraction of the digit's length), spread onto abduction. The thumb's ``M`` sends the
operator's thumb direction (toward the fingertips) to torso +z, where Handroid's thumb points,
keeping the palm normal and the side: a thumb curling toward the palm curls the robot's forward.

Frames: operator points in the canonical hand frame
(:func:`~recorders.operator_frame.canonical_hand_frame`), robot points in the torso frame; m.
"""

from __future__ import annotations

import mujoco
import numpy as np

from envs.handroid_body import TIP_SITES
from handroid_data.hand_keypoints import FINGER_CHAINS, FINGERTIPS
from handroid_data.joint_addresses import joint_addresses
from handroid_data.spec import SPEC, SpecError

DIGITS = ("I", "II", "III", "IV", "V")  # modules of the thumb, index, middle, ring, little
NOMINAL_DIGIT_LENGTHS = (0.100, 0.093, 0.104, 0.098, 0.078)
"""m, bone sums (CMC/MCP -> tip) of the adult hand of :mod:`recorders.human_hand`: the operator's
lengths until a frame has been seen, and those :meth:`DigitMapping.operator_keypoints` draws."""
# Canonical hand axes -> torso axes, per operator side: fingers, then thumb (whose z is kept).
_FINGER_AXES = {"right": np.diag([1.0, 1.0, -1.0]), "left": np.diag([1.0, -1.0, -1.0])}
_THUMB_AXES = {"right": np.diag([1.0, 1.0, 1.0]), "left": np.diag([1.0, -1.0, 1.0])}
_BASES = [chain[0] for chain in FINGER_CHAINS]  # operator keypoints: thumb CMC, the four MCPs


def finger_axes(side: str) -> np.ndarray:
    """Canonical hand axes -> torso axes (3, 3) for the fingers of an operator's ``side`` hand."""
    return _FINGER_AXES[side]


class DigitMapping:
    """Operator digit shapes -> robot fingertip targets (see the module docstring).

    Args:
        model: Handroid's kinematics model, torso frame = world
            (:func:`envs.scenes.hand_kinematics_model`).
        side: the operator's hand, ``"right"`` or ``"left"``.
    """

    def __init__(self, model: mujoco.MjModel, side: str = "right"):
        if side not in _FINGER_AXES:
            raise SpecError(f"side: expected 'right' or 'left', got {side!r}")
        self.side = side
        self.axes = np.stack([_THUMB_AXES[side]] + [_FINGER_AXES[side]] * 4)  # (5, 3, 3)
        self._signs = np.einsum("dii->di", self.axes)  # (5, 3): the axes maps are diagonal
        self._chains = np.array(FINGER_CHAINS)
        self._tips, self._bases = np.array(FINGERTIPS), np.array(_BASES)
        data = mujoco.MjData(model)
        active = SPEC.embodiment("hand").active
        q = np.array(SPEC.default_pose("hand"))
        q[[SPEC.index(n) for n in active]] = 0.0  # every digit straight, no abduction
        data.qpos[joint_addresses(model, SPEC.joint_names).qpos] = q
        mujoco.mj_kinematics(model, data)
        abd = [next(n for n in active if n.endswith("_abd") and SPEC.joint(n).module == d) for d in DIGITS]
        self.robot_bases = np.array([data.xanchor[model.joint(n).id] for n in abd])  # (5, 3)
        tips = np.array([data.site_xpos[model.site(TIP_SITES[d]).id] for d in DIGITS])
        self.robot_lengths = np.linalg.norm(tips - self.robot_bases, axis=1)  # (5,) m
        self.reset()

    def reset(self) -> None:
        """Forget the operator's digit lengths (a new operator)."""
        self._length_sum = np.zeros(5)
        self._frames = 0

    @property
    def operator_lengths(self) -> np.ndarray:
        """The operator's digit lengths (5,) m: the mean over the frames seen, else nominal."""
        if self._frames == 0:
            return np.array(NOMINAL_DIGIT_LENGTHS)
        return self._length_sum / self._frames

    def observe(self, keypoints: np.ndarray) -> None:
        """Add one frame's digit lengths (bone sums of ``keypoints`` (21, 3), m) to the mean."""
        bones = np.diff(keypoints[self._chains], axis=1)  # (5, 3, 3)
        self._length_sum += np.sqrt(np.einsum("dbi,dbi->db", bones, bones)).sum(axis=1)
        self._frames += 1

    def targets(self, keypoints: np.ndarray) -> np.ndarray:
        """Robot fingertip targets (5, 3), torso frame, for operator ``keypoints`` (21, 3) in the
        canonical hand frame (thumb, index, middle, ring, little)."""
        shape = keypoints[self._tips] - keypoints[self._bases]  # (5, 3) base -> tip, operator
        gain = (self.robot_lengths / self.operator_lengths)[:, None] * self._signs
        return self.robot_bases + gain * shape

    def operator_keypoints(self, robot_tips: np.ndarray, bases: np.ndarray) -> np.ndarray:
        """Operator keypoints (21, 3) that :meth:`targets` maps onto ``robot_tips`` (5, 3).

        ``bases`` (5, 3) are the operator's thumb CMC and MCPs (canonical frame); each digit is
        drawn with three equal bones of the nominal lengths, bent toward the palm in the plane
        of its chord, so that its bone sum is the nominal length whatever its curl: a mapping
        that sees only such keypoints keeps the nominal operator lengths and maps them back onto
        ``robot_tips`` exactly. Used by the scripted operator and by tests.
        """
        lengths = np.array(NOMINAL_DIGIT_LENGTHS)
        shape = np.einsum("dji,dj->di", self.axes, robot_tips - self.robot_bases)  # axes are orthonormal
        shape *= (lengths / self.robot_lengths)[:, None]
        kp = np.zeros((21, 3))
        for d, chain in enumerate(FINGER_CHAINS):
            kp[list(chain)] = _three_bones(bases[d], bases[d] + shape[d], lengths[d] / 3.0)
        return kp


def _three_bones(base: np.ndarray, tip: np.ndarray, bone: float) -> np.ndarray:
    """Four points (4, 3) from ``base`` to ``tip`` joined by three bones of length ``bone`` (m): a
    regular polygon arc in the plane of the chord and the palm normal (+x), bulging away from the
    palm (a curled finger's knuckles)."""
    chord = tip - base
    c = float(np.linalg.norm(chord))
    if c >= 3.0 * bone * (1.0 - 1e-9) or c < 1e-9:
        return base + np.linspace(0.0, 1.0, 4)[:, None] * chord
    u = chord / c
    away = np.array([-1.0, 0.0, 0.0])  # the back of the hand
    v = away - away.dot(u) * u
    if np.linalg.norm(v) < 1e-6:
        v = np.cross(u, [0.0, 1.0, 0.0])
    v /= np.linalg.norm(v)
    # Each bone subtends alpha on a circle of radius R: bone = 2R sin(a/2), chord = 2R sin(3a/2),
    # so chord / bone = 3 - 4 sin^2(a/2).
    alpha = 2.0 * np.arcsin(np.sqrt((3.0 - c / bone) / 4.0))
    radius = bone / (2.0 * np.sin(alpha / 2.0))
    theta = np.array([-1.5, -0.5, 0.5, 1.5]) * alpha
    mid = base + 0.5 * chord
    return mid + radius * (np.sin(theta)[:, None] * u + (np.cos(theta) - np.cos(1.5 * alpha))[:, None] * v)
