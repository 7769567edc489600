"""The grasp policy's flange action space: arm targets as FR3 flange poses relative to the object.

With ``action_space = "flange"`` the network does not model the seven arm joint targets but the
flange pose they put the arm in: its position relative to the object cloud's centre at the
current frame (m, arm base frame axes) and its orientation as the first two columns of the
rotation matrix (the continuous 6-D representation of Zhou et al. 2019), 9 numbers in all; the
27 Handroid joint targets stay as they are. Grasps are then nearly the same numbers wherever
the object stands, instead of a different inverse-kinematics solution for every pose. The
proprioceptive input gains the measured flange pose in the same 9 numbers.

At deployment :class:`FlangeIK` turns a flange target back into arm joint targets with the same
mink IK (:class:`envs.arm_ik.ArmIK`, 12 iterations warm-started from the previous solution) that
the teleoperation loop used when the demonstrations were recorded.

Layouts: a joint-space vector is ``arm 7 + Handroid 27`` (the dataset's ``action``); a
flange-space vector is ``flange position 3 + rotation 6 + Handroid 27``.
"""

from __future__ import annotations

import numpy as np

from envs.arm_ik import ArmIK
from handroid_data.arm_spec import ARM_HOME, ARM_JOINT_NAMES
from handroid_data.rotations import matrix_to_quat, quat_to_matrix

ARM_DOF = len(ARM_JOINT_NAMES)
"""The FR3's joints: the first entries of a joint-space state or action."""
FLANGE_DIM = 9  # position (3) + rotation 6-D (6)


def flange_features(pose: np.ndarray) -> np.ndarray:
    """``pose (..., 7)`` = position (m) + quaternion (wxyz) -> ``(..., 9)`` = position + the
    rotation matrix's first two columns."""
    pose = np.asarray(pose, np.float64)
    rot = quat_to_matrix(pose[..., 3:7])
    return np.concatenate([pose[..., :3], rot[..., :, 0], rot[..., :, 1]], axis=-1)


def matrix_from_rot6d(r6: np.ndarray) -> np.ndarray:
    """The rotation matrix (3, 3) nearest a 6-D rotation (two columns, Gram-Schmidt)."""
    a, b = np.asarray(r6[:3], np.float64), np.asarray(r6[3:6], np.float64)
    x = a / np.linalg.norm(a)
    b = b - x * float(x @ b)
    y = b / np.linalg.norm(b)
    return np.column_stack([x, y, np.cross(x, y)])


def flange_targets(arm_targets: np.ndarray) -> np.ndarray:
    """Flange poses ``(N, 9)`` (base frame) that arm joint targets ``(N, 7)`` (rad) command, by
    forward kinematics of the FR3."""
    ik = ArmIK()
    out = np.empty((len(arm_targets), 7))
    for i, q in enumerate(np.asarray(arm_targets, np.float64)):
        pos, quat = ik.flange_pose(q)
        out[i, :3], out[i, 3:] = pos, quat
    return flange_features(out)


class FlangeIK:
    """Flange-space actions -> joint-space actions, one control step at a time."""

    def __init__(self) -> None:
        self.ik = ArmIK()
        self.reset()

    def reset(self, arm_q: np.ndarray | None = None) -> None:
        """Warm-start the next solve from ``arm_q`` (7,) rad (``ARM_HOME`` by default)."""
        self.q = np.array(ARM_HOME if arm_q is None else arm_q, np.float64)

    def joint_action(self, action: np.ndarray) -> np.ndarray:
        """``action (9 + H,)`` flange target (base frame, m) + Handroid targets -> ``(7 + H,)``
        arm joint targets (rad) + the same Handroid targets."""
        action = np.asarray(action, np.float64)
        rot = matrix_from_rot6d(action[3:FLANGE_DIM])
        result = self.ik.solve(action[:3], matrix_to_quat(rot), q_init=self.q, max_iters=12)
        self.q = result.q
        return np.concatenate([result.q, action[FLANGE_DIM:]])
