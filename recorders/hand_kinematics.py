"""Handroid's hand as the retargeter sees it: 15 variables, their limits, the fingertips and
their Jacobians.

Each digit's distal flexion follows its middle flexion (``flex3 = dip_coupling * flex2``, as in
human fingers), so three variables place each fingertip: abduction, proximal and middle
flexion (``z``, 5 digits x 3, in the spec's digit order). The joint limits are narrowed to what
a hand uses (no hyperextension beyond ``max_hyperextension``, ``|abduction| <=
max_abduction``); held joints (the slides, the leg modules' twist and roll, the hip) stay at the
hand embodiment's defaults. Positions are in the torso frame (m), with MuJoCo's analytic site
Jacobians (m/rad).
"""

from __future__ import annotations

import mujoco
import numpy as np

from envs.handroid_body import TIP_SITES, TORSO_HALF
from envs.scenes import hand_kinematics_model
from handroid_data.joint_addresses import joint_addresses
from handroid_data.spec import SPEC
from recorders.digit_mapping import DIGITS

ROBOT_WRIST = np.array([0.0, 0.0, TORSO_HALF[2]])
"""m, torso frame: the robot's wrist point, the centre of the torso's top face (next to the thumb
module, as the human thumb base sits next to the wrist)."""


class CoupledHand:
    """The hand with coupled distal joints (see the module docstring).

    Args:
        dip_coupling: flex3 / flex2 on every digit.
        max_hyperextension: flexion joints stay above -this (rad).
        max_abduction: |abduction| stays below this (rad).
    """

    def __init__(
        self, dip_coupling: float = 0.8, max_hyperextension: float = 0.0, max_abduction: float = 0.6
    ):
        self.model = hand_kinematics_model()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.active_names = SPEC.embodiment("hand").active
        self.active = np.array([SPEC.index(n) for n in self.active_names])  # spec indices (20,)
        self.default = np.array(SPEC.default_pose("hand"))
        b = np.eye(len(self.active_names))
        for k, name in enumerate(self.active_names):
            if name.endswith("_flex3"):
                b[k] = 0.0
                b[k, self.active_names.index(name.replace("_flex3", "_flex2"))] = dip_coupling
        self.coupling = b[:, np.flatnonzero(np.abs(b).sum(axis=0) > 0)]  # q_active = coupling @ z
        self.n = self.coupling.shape[1]
        self.lower, self.upper = self._bounds(*self._hand_range(max_hyperextension, max_abduction))
        self._qadr = joint_addresses(m, SPEC.joint_names).qpos
        self._qpos0 = np.zeros(m.nq)
        self._qpos0[self._qadr] = self.default
        self._qpos0[self._qadr[self.active]] = 0.0
        self._qpos_of_z = np.zeros((m.nq, self.n))  # qpos = qpos0 + this @ z
        self._qpos_of_z[self._qadr[self.active]] = self.coupling
        self._dof_of_z = np.zeros((m.nv, self.n))  # joint velocities = this @ dz/dt
        self._dof_of_z[joint_addresses(m, self.active_names).dof] = self.coupling
        self._tips = [m.site(TIP_SITES[d]).id for d in DIGITS]
        self._points = np.vstack([ROBOT_WRIST, np.zeros((5, 3))])
        self._qpos_buffer = np.zeros(m.nq)
        self._qpos = self.data.qpos  # views into the data, looked up once
        self._site_xpos = self.data.site_xpos
        self._tip_index = np.array(self._tips)
        self._jacp = np.zeros((5, 3, m.nv))
        self._jac = np.zeros((6, 3, self.n))  # the wrist point is fixed in the torso: zero

    def _hand_range(self, max_hyperextension: float, max_abduction: float) -> tuple[np.ndarray, np.ndarray]:
        lower = np.array([SPEC.joint(n).lower for n in self.active_names])
        upper = np.array([SPEC.joint(n).upper for n in self.active_names])
        for k, name in enumerate(self.active_names):
            if "_flex" in name:
                lower[k] = max(lower[k], -max_hyperextension)
            elif name.endswith("_abd"):
                lower[k], upper[k] = max(lower[k], -max_abduction), min(upper[k], max_abduction)
        return lower, upper

    def _bounds(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on z so that q = coupling @ z respects every joint's (narrowed) limits."""
        b = self.coupling
        z_lo, z_hi = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        for row in range(b.shape[0]):
            for col in np.flatnonzero(b[row]):
                lo, hi = sorted((lower[row] / b[row, col], upper[row] / b[row, col]))
                z_lo[col], z_hi[col] = max(z_lo[col], lo), min(z_hi[col], hi)
        return z_lo, z_hi

    def q_of(self, z: np.ndarray) -> np.ndarray:
        """Joint positions (27,), spec order, for the variables ``z`` (n,)."""
        q = self.default.copy()
        q[self.active] = self.coupling @ z
        return q

    def z_of(self, q: np.ndarray) -> np.ndarray:
        """The variables (n,) closest to the joint positions ``q`` (27,), within the limits."""
        z = np.linalg.lstsq(self.coupling, np.asarray(q)[self.active], rcond=None)[0]
        return np.clip(z, self.lower, self.upper)

    def forward(self, z: np.ndarray) -> np.ndarray:
        """Wrist point and fingertips (6, 3) at ``z``; the array is reused by the next call."""
        np.dot(self._qpos_of_z, z, out=self._qpos_buffer)
        self._qpos_buffer += self._qpos0
        self._qpos[:] = self._qpos_buffer
        mujoco.mj_kinematics(self.model, self.data)
        np.take(self._site_xpos, self._tip_index, axis=0, out=self._points[1:])
        return self._points

    def jacobian(self) -> np.ndarray:
        """d(points)/dz (6, 3, n) at the pose of the last :meth:`forward`; reused by the next call."""
        mujoco.mj_comPos(self.model, self.data)
        for k, site in enumerate(self._tips):
            mujoco.mj_jacSite(self.model, self.data, self._jacp[k], None, site)
        self._jac[1:] = self._jacp @ self._dof_of_z
        return self._jac

    def points(self, q: np.ndarray) -> np.ndarray:
        """Wrist point and the 5 fingertips (6, 3) for joint positions ``q`` (27,), spec order."""
        self.data.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return np.vstack([ROBOT_WRIST, self.data.site_xpos[self._tips]])

    def digit_polylines(self, q: np.ndarray) -> list[np.ndarray]:
        """Per digit (thumb, index, middle, ring, little) its joint positions from base to tip and
        the tip (k, 3), torso frame, for joint positions ``q`` (27,): a skeleton to draw."""
        self.points(q)
        lines = []
        for digit in DIGITS:
            joints = [j for j in SPEC.joints_of_module(digit) if j.name in self.active_names]
            anchors = [self.data.xanchor[self.model.joint(j.name).id] for j in joints]
            tip = self.data.site_xpos[self.model.site(TIP_SITES[digit]).id]
            lines.append(np.array([*anchors, tip]))
        return lines
