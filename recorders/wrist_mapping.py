"""Relative wrist-to-end-effector mapping for arm teleoperation (the paper's appendix).

At engage time the operator's wrist pose ``W0`` (operator world) and the flange pose ``E0``
(arm base frame) are recorded. Afterwards, with ``R_bo`` the rotation from the operator world
into the base frame (identity when the operator faces the robot's +x):

    p_target = clip(p_E0 + s * R_bo (p_W - p_W0))               within the workspace box
    R_target = (R_bo (R_W R_W0^T) R_bo^T) R_E0                    the wrist's rotation, in base axes

so only the operator's relative motion matters, and the same mapping fits any arm. The
target then goes through mink IK (:class:`envs.arm_ik.ArmIK`: joint limits, posture
regularisation toward the ready pose, warm start from the previous solution).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from envs.arm_ik import ArmIK, IKResult
from handroid_data.rotations import matrix_to_quat, quat_to_matrix


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned box (m, arm base frame) the flange target is clipped to."""

    lower: tuple[float, float, float] = (0.20, -0.45, 0.08)
    upper: tuple[float, float, float] = (0.75, 0.45, 0.80)

    def clip(self, p: np.ndarray) -> np.ndarray:
        """``p`` (3,; m, arm base frame) clipped into the box."""
        return np.clip(p, self.lower, self.upper)


@dataclass
class WristMapper:
    """The relative wrist-to-flange mapping then the arm IK (the module docstring).

    Args:
        ik: the FR3 IK the target goes through.
        base_from_operator: (3, 3) rotation from the operator world into the arm base frame
            (``R_bo``; identity when the operator faces the robot's +x).
        workspace: the box (m, arm base frame) the flange target is clipped to.
        motion_scale: ``s``, the factor on the operator's wrist displacement.
    """

    ik: ArmIK = field(default_factory=ArmIK)
    base_from_operator: np.ndarray = field(default_factory=lambda: np.eye(3))
    workspace: Workspace = field(default_factory=Workspace)
    motion_scale: float = 1.0

    def __post_init__(self) -> None:
        self._w0: np.ndarray | None = None
        self._e0_pos = np.zeros(3)
        self._e0_rot = np.eye(3)
        self.q: np.ndarray | None = None

    @property
    def engaged(self) -> bool:
        """Whether :meth:`engage` has recorded the reference wrist and flange poses."""
        return self._w0 is not None

    def engage(self, wrist: np.ndarray, arm_q: np.ndarray) -> None:
        """Start following: remember the wrist pose (4, 4) and the flange pose at ``arm_q`` (7,)."""
        self._w0 = np.array(wrist, dtype=float)
        pos, quat = self.ik.flange_pose(arm_q)
        self._e0_pos, self._e0_rot = pos, quat_to_matrix(quat)
        self.q = np.array(arm_q, dtype=float)

    def target(self, wrist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flange target (position m, quaternion wxyz) in the arm base frame for a wrist pose."""
        if self._w0 is None:
            raise RuntimeError("WristMapper.target: call engage() first")
        r_bo = self.base_from_operator
        delta_p = wrist[:3, 3] - self._w0[:3, 3]
        delta_r = wrist[:3, :3] @ self._w0[:3, :3].T
        pos = self.workspace.clip(self._e0_pos + self.motion_scale * r_bo @ delta_p)
        rot = r_bo @ delta_r @ r_bo.T @ self._e0_rot
        return pos, matrix_to_quat(rot)

    def solve(self, wrist: np.ndarray) -> tuple[IKResult, np.ndarray, np.ndarray]:
        """IK for the wrist pose, warm-started from the last solution: (result, target pos, quat)."""
        pos, quat = self.target(wrist)
        result = self.ik.solve(pos, quat, q_init=self.q, max_iters=12)
        self.q = result.q
        return result, pos, quat
