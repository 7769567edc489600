"""DexPilot-style retargeting of an operator's hand onto Handroid's 20 hand joints.

Objective (Handa et al. 2020, as used by AnyTeleop): over the 5 fingertips, the 10
fingertip-pair vectors and the 5 wrist -> fingertip vectors of the robot should equal the
operator's vectors scaled by ``scale``:

    min_q  sum_k w_k huber(| v_k(q) - s * A h_k |)  +  lambda | q - q_prev |^2,  q in limits

where ``v_k`` is a robot vector in the robot wrist frame, ``h_k`` the operator's vector in the
canonical hand frame (:func:`~recorders.operator_frame.canonical_hand_frame`) and ``A`` maps
the canonical hand axes onto the robot's (fingers -> torso -z, palm normal -> torso +x,
index side -> torso +y; for a right operator hand this is a mirror, since Handroid's index is
module II on the torso's +y side, a left-handed layout). Thumb-finger pairs closer than
``pinch_on`` (released above ``pinch_off``: hysteresis) become pinches: their target shrinks
to ``pinch_distance`` along the operator's direction with a higher weight; two fingers that
pinch the thumb together are kept ``pinch_separation`` apart.

Solved per frame by a few Gauss-Newton / Levenberg-Marquardt steps with iteratively
reweighted Huber weights, warm-started from the previous solution, with MuJoCo's analytic
site Jacobians. Each finger's distal flexion is coupled to its middle flexion
(``dip_coupling``, as in human fingers), which makes the fingertip objective determine the
pose; held joints stay at the hand embodiment's defaults.

Handroid's thumb (the head module) sits at the opposite end of the palm from the fingers, so
an operator's thumb vectors cannot be matched in an open hand; weighting them fully would curl
every finger toward the thumb. Thumb vectors therefore weigh ``thumb_weight`` (0.1) unless the
pair pinches, when they weigh ``pinch_weight``: the fingers follow their own wrist vectors and
the thumb closes onto a finger when the operator pinches.

The robot wrist point is the centre of the torso's top face (next to the thumb module, as
the human thumb base sits next to the wrist); all robot vectors are in the torso frame.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mujoco
import numpy as np

from envs.handroid_body import TIP_SITES, TORSO_HALF
from envs.scenes import hand_kinematics_model
from handroid_data.hand_keypoints import FINGERTIPS, WRIST
from handroid_data.spec import SPEC
from recorders.operator_frame import OperatorFrame, canonical_hand_frame

DIGITS = ("I", "II", "III", "IV", "V")  # thumb, index, middle, ring, little
ROBOT_WRIST = np.array([0.0, 0.0, TORSO_HALF[2]])  # m, torso frame
NOMINAL_HUMAN_HAND = 0.18  # m, wrist to middle fingertip of an adult hand
# Canonical hand axes (x palm normal, y = z cross x, z fingers) -> torso axes.
HAND_TO_ROBOT = {"right": np.diag([1.0, 1.0, -1.0]), "left": np.diag([1.0, -1.0, -1.0])}


@dataclass(frozen=True)
class RetargeterConfig:
    scale: float | None = None  # robot / human vector scale; None: robot hand length / 0.18 m
    huber_delta: float = 0.015  # m, Huber threshold on a vector residual
    regularization: float = 2e-4  # lambda, (m^2 / rad^2): pull toward the previous solution
    damping: float = 1e-5  # Levenberg-Marquardt damping (m^2 / rad^2)
    iterations: int = 6  # at most this many Gauss-Newton steps per frame
    tolerance: float = 2e-3  # rad, stop when no joint moved more than this in a step
    pinch_on: float = 0.02  # m, operator thumb-finger distance that starts a pinch
    pinch_off: float = 0.04  # m, ... and that ends it
    pinch_distance: float = 0.005  # m, robot thumb-finger target distance while pinching
    pinch_separation: float = 0.03  # m, robot distance kept between two pinching fingers
    pinch_weight: float = 10.0
    thumb_weight: float = 0.1  # weight of thumb vectors while not pinching (see the module docstring)
    dip_coupling: float = 0.8  # flex3 = dip_coupling * flex2 on every digit
    lowpass: float | None = None  # exponential filter factor in (0, 1] on the output, None: off
    max_hyperextension: float = 0.2  # rad, flexion joints stay above -this (a hand, not a humanoid arm)
    max_abduction: float = 0.6  # rad, |abduction| stays below this


@dataclass(frozen=True)
class RetargetResult:
    targets: np.ndarray  # (27,) joint targets in spec order (held joints at defaults)
    residual_mm: float  # mean |v_k - target_k| over the 15 vectors, mm
    pinching: tuple[bool, ...]  # thumb-index, thumb-middle, thumb-ring, thumb-little


class Retargeter:
    """Maps operator frames to Handroid hand-joint targets (see the module docstring)."""

    def __init__(self, config: RetargeterConfig | None = None, side: str = "right"):
        self.config = config or RetargeterConfig()
        if side not in HAND_TO_ROBOT:
            raise ValueError(f"side: expected 'right' or 'left', got {side!r}")
        self.side = side
        self.model = hand_kinematics_model()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._tips = [m.site(TIP_SITES[d]).id for d in DIGITS]
        active = SPEC.embodiment("hand").active
        self._active = np.array([SPEC.index(n) for n in active])
        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in SPEC.joint_names])
        self._dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in active])
        self._coupling = self._coupling_matrix(active)  # q_active = B z
        free = np.flatnonzero(np.abs(self._coupling).sum(axis=0) > 0)
        self._coupling = self._coupling[:, free]
        lower, upper = self._hand_range(active)
        self._z_lower, self._z_upper = self._bounds(lower, upper)
        self.default = np.array(SPEC.default_pose("hand"))
        self._points = np.vstack([ROBOT_WRIST, np.zeros((5, 3))])
        self._jacp = np.zeros((5, 3, m.nv))
        self._jac = np.zeros((6, 3, self._coupling.shape[1]))
        self.reset()
        self.scale = self.config.scale or self._robot_hand_length() / NOMINAL_HUMAN_HAND
        # pairs: (a, b) over [wrist, thumb, index, middle, ring, little], vector = p_b - p_a
        self._pairs = [(0, k) for k in range(1, 6)] + list(itertools.combinations(range(1, 6), 2))
        self._a = np.array([a for a, _ in self._pairs])
        self._b = np.array([b for _, b in self._pairs])
        self._pinch = [False] * 4

    # --- set-up -----------------------------------------------------------------------

    def _coupling_matrix(self, active: tuple[str, ...]) -> np.ndarray:
        b = np.eye(len(active))
        for k, name in enumerate(active):
            if name.endswith("_flex3"):
                b[k] = 0.0
                b[k, active.index(name.replace("_flex3", "_flex2"))] = self.config.dip_coupling
        return b

    def _hand_range(self, active: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """The joint limits narrowed to what a hand uses: no hyperextension, modest abduction."""
        c = self.config
        lower = np.array([SPEC.joint(n).lower for n in active])
        upper = np.array([SPEC.joint(n).upper for n in active])
        for k, name in enumerate(active):
            if "_flex" in name:
                lower[k] = max(lower[k], -c.max_hyperextension)
            elif name.endswith("_abd"):
                lower[k], upper[k] = max(lower[k], -c.max_abduction), min(upper[k], c.max_abduction)
        return lower, upper

    def _bounds(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on the free variables z so that q = B z respects every joint's limits."""
        b = self._coupling
        z_lo, z_hi = np.full(b.shape[1], -np.inf), np.full(b.shape[1], np.inf)
        for row in range(b.shape[0]):
            for col in np.flatnonzero(b[row]):
                lo, hi = sorted((lower[row] / b[row, col], upper[row] / b[row, col]))
                z_lo[col], z_hi[col] = max(z_lo[col], lo), min(z_hi[col], hi)
        return z_lo, z_hi

    def _robot_hand_length(self) -> float:
        self._forward(self.z)
        return float(np.linalg.norm(self.data.site_xpos[self._tips[2]] - ROBOT_WRIST))

    def reset(self) -> None:
        """Forget the previous solution: restart from the hand's default pose."""
        q_active = self.default[self._active]
        self.z = np.clip(
            np.linalg.lstsq(self._coupling, q_active, rcond=None)[0], self._z_lower, self._z_upper
        )
        self._output: np.ndarray | None = None
        self._pinch = [False] * 4

    # --- kinematics ---------------------------------------------------------------------

    def _forward(self, z: np.ndarray) -> None:
        q = self.default.copy()
        q[self._active] = self._coupling @ z
        self.data.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def robot_points(self, q: np.ndarray) -> np.ndarray:
        """Wrist point and the 5 fingertips (6, 3) in the torso frame for joint positions ``q`` (27,)."""
        self.data.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        return np.vstack([ROBOT_WRIST, self.data.site_xpos[self._tips]])

    def _points_and_jacobians(self) -> tuple[np.ndarray, np.ndarray]:
        """Wrist + fingertip positions (6, 3) and their Jacobians (6, 3, n) w.r.t. z (the wrist
        point is fixed in the torso, so its Jacobian is zero)."""
        points = self._points
        points[1:] = self.data.site_xpos[self._tips]
        for k, site in enumerate(self._tips):
            mujoco.mj_jacSite(self.model, self.data, self._jacp[k], None, site)
        self._jac[1:] = self._jacp[:, :, self._dof] @ self._coupling
        return points, self._jac

    # --- the objective ------------------------------------------------------------------

    def operator_points(self, frame: OperatorFrame) -> np.ndarray:
        """The operator's wrist and 5 fingertips (6, 3) in the canonical hand frame (m)."""
        kp = frame.keypoints - frame.keypoints[WRIST]
        rot = canonical_hand_frame(kp, self.side)
        return np.vstack([kp[WRIST], kp[list(FINGERTIPS)]]) @ rot

    def _targets(self, human: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.config
        mapped = self.scale * human @ HAND_TO_ROBOT[self.side].T
        targets = mapped[self._b] - mapped[self._a]
        weights = np.where(self._a == 1, c.thumb_weight, 1.0)  # thumb-finger pairs
        weights[0] = c.thumb_weight  # wrist -> thumb
        for f in range(4):  # thumb (point 1) with finger f + 2
            d = np.linalg.norm(human[f + 2] - human[1])
            self._pinch[f] = d < c.pinch_on or (self._pinch[f] and d < c.pinch_off)
        for k, (a, b) in enumerate(self._pairs):
            if a == 1 and self._pinch[b - 2]:
                targets[k] *= c.pinch_distance / max(np.linalg.norm(targets[k]), 1e-9)
                weights[k] = c.pinch_weight
            elif a >= 2 and self._pinch[a - 2] and self._pinch[b - 2]:
                targets[k] *= c.pinch_separation / max(np.linalg.norm(targets[k]), 1e-9)
                weights[k] = c.pinch_weight
        return targets, weights

    def __call__(self, frame: OperatorFrame) -> RetargetResult:
        """Retarget one (valid) frame; warm-starts from, and regularises toward, the last one."""
        c = self.config
        targets, weights = self._targets(self.operator_points(frame))
        z_prev = self.z.copy()
        z = self.z.copy()
        eye = np.eye(len(z))
        for _ in range(c.iterations):
            self._forward(z)
            points, jac = self._points_and_jacobians()
            r = points[self._b] - points[self._a] - targets  # (15, 3) vector residuals, m
            norm = np.linalg.norm(r, axis=1)
            w = weights * np.where(norm <= c.huber_delta, 1.0, c.huber_delta / np.maximum(norm, 1e-12))
            j = (jac[self._b] - jac[self._a]).reshape(-1, len(z))  # (15 * 3, n)
            wj = np.repeat(w, 3)[:, None] * j
            hess = j.T @ wj + (c.regularization + c.damping) * eye
            grad = wj.T @ r.reshape(-1) + c.regularization * (z - z_prev)
            z_new = np.clip(z - np.linalg.solve(hess, grad), self._z_lower, self._z_upper)
            converged = np.max(np.abs(z_new - z)) < c.tolerance
            z = z_new
            if converged:
                break
        self._forward(z)
        self.z = z
        points = np.vstack([ROBOT_WRIST, self.data.site_xpos[self._tips]])
        residual = float(np.mean(np.linalg.norm(points[self._b] - points[self._a] - targets, axis=1)))
        out = self.default.copy()
        out[self._active] = self._coupling @ z
        if c.lowpass is not None and self._output is not None:
            out = self._output + c.lowpass * (out - self._output)
        self._output = out
        return RetargetResult(targets=out, residual_mm=residual * 1000.0, pinching=tuple(self._pinch))

    def keypoints_from_robot(self, q: np.ndarray) -> np.ndarray:
        """Operator keypoints (21, 3) that this retargeter maps back to the pose ``q`` (27,).

        The robot's wrist -> fingertip vectors, divided by the scale and mapped into the
        canonical hand frame; the MCP keypoints define that frame (identity here); the other
        keypoints are interpolated. Used to test retargeting against known answers.
        """
        points = self.robot_points(q)
        tips = (points[1:] - points[0]) / self.scale @ HAND_TO_ROBOT[self.side]  # A is its own inverse
        kp = np.zeros((21, 3))
        y_index = 1.0 if self.side == "right" else -1.0  # y: thumb side for a right hand
        mcp = {
            1: (0.01, 0.03 * y_index, 0.03),
            5: (0.0, 0.025 * y_index, 0.09),
            9: (0.0, 0.0, 0.09),
            13: (0.0, -0.02 * y_index, 0.085),
            17: (0.0, -0.04 * y_index, 0.075),
        }
        for chain_start, tip in zip((1, 5, 9, 13, 17), range(5), strict=True):
            base = np.array(mcp[chain_start])
            for k in range(4):
                kp[chain_start + k] = base + (tips[tip] - base) * (k / 3.0)
        return kp
