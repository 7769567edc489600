"""DexPilot-style retargeting of an operator's hand onto Handroid's 20 hand joints.

Objective (Handa et al. 2020, as used by AnyTeleop): over the 5 fingertips, the 10
fingertip-pair vectors and the 5 wrist -> fingertip vectors of the robot should equal target
vectors built from the operator's hand:

    min_z  sum_k w_k huber(|v_k(z) - t_k|) + lambda/2 |z - z_prev|^2,  z in limits

``v_k`` is a robot vector in the torso frame and ``t_k = P_b - P_a`` the difference of two
target points: the robot wrist point and the five fingertip targets of
:class:`~recorders.digit_mapping.DigitMapping` (the robot's own palm, the operator's digit
shapes scaled to the robot's digit lengths). Because the targets are points the robot's hand
can reach, an open or curled operator finger is matched to within millimetres. ``z`` are the
15 variables of :class:`~recorders.hand_kinematics.CoupledHand` (abduction, proximal and
middle flexion per digit). Flexion joints do not hyperextend (``max_hyperextension`` 0): a
fingertip alone does not fix how a near-straight finger bends (its length changes only to
second order, so an S shape, one joint backwards, and a C shape reach the same tip), and with
0.2 rad of hyperextension allowed the solution for a still open hand wandered between the two
by 0.2-0.3 rad per frame (issue 20).

Thumb-finger pairs closer than ``pinch_on`` (released above ``pinch_off``: hysteresis) become
pinches: their target shrinks to ``pinch_distance`` along the target direction with a higher
weight; two fingers that pinch the thumb together are kept ``pinch_separation`` apart.
Handroid's thumb (the head module) points away from the fingers, so its vectors to the
fingertips cannot be matched in an open hand; weighting them fully would curl every finger
toward the thumb. Thumb vectors therefore weigh ``thumb_weight`` (0.1) unless the pair pinches,
when they weigh ``pinch_weight``: the fingers follow their own targets and the thumb closes
onto a finger when the operator pinches.

Solved per frame by Levenberg-Marquardt on the iteratively reweighted Huber cost: a step is
taken only if it lowers the cost (else the damping grows), the limits are kept by projection,
and the iterations stop when no variable moves more than ``tolerance`` or a step lowers the
cost by less than ``cost_tolerance`` of it. Warm-started from the previous solution. The
commands then pass :class:`~recorders.command_filter.CommandFilter`, which removes the
tracker's noise (see there for its latency).

Why the first implementation jumped (issue 20): its targets were the operator's wrist ->
fingertip vectors times one scale, 3-12 cm out of the robot's reach (see ``digit_mapping``), so
all vectors sat in Huber's linear range, whose reweighting divides the curvature by the
residual; with the thumb's 0.1 weight the smallest curvature fell below the regularisation
(2e-4 m^2/rad^2), the undamped Gauss-Newton steps were 0.8-1.7 rad, half of them raised the
cost, and no frame converged in its 6 iterations: each command was wherever the sixth step
landed. ``benchmarks/teleop.py`` measures both implementations.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, fields

import mujoco
import numpy as np

from handroid_data.errors import HandroidError
from handroid_data.hand_keypoints import FINGERTIPS, WRIST
from recorders.command_filter import CommandFilter, FilterConfig
from recorders.digit_mapping import DigitMapping
from recorders.hand_kinematics import ROBOT_WRIST, CoupledHand
from recorders.operator_frame import OperatorFrame, canonical_hand_frame

# Vector k goes from point a_k to point b_k over [wrist, thumb, index, middle, ring, little].
PAIRS = [(0, k) for k in range(1, 6)] + list(itertools.combinations(range(1, 6), 2))
RESIDUAL_GROUPS = {
    "fingers": "the four fingers' wrist -> tip vectors",
    "finger_pairs": "the six finger-finger vectors",
    "thumb": "the thumb's vectors that do not pinch (weight 0.1: Handroid's thumb points away)",
    "pinch": "the thumb-finger vectors of the pinches held (nan without one)",
}
"""Groups of :attr:`RetargetResult.residual_mm`: mean |v_k - t_k|, robot scale (torso frame), mm."""
_GROUPS = {
    "fingers": [k for k, (a, b) in enumerate(PAIRS) if a == 0 and b >= 2],
    "finger_pairs": [k for k, (a, _) in enumerate(PAIRS) if a >= 2],
    "thumb": [k for k, pair in enumerate(PAIRS) if 1 in pair],
}


_PIN = 1e8
"""Curvature of the spring holding a variable on its limit, relative to the largest curvature."""


class RetargetingConfigError(HandroidError):
    """A :class:`RetargeterConfig` field is out of its range."""


@dataclass(frozen=True)
class RetargeterConfig:
    """Weights, thresholds and solver settings; lengths in m, angles in rad.

    Args:
        huber_delta: Huber threshold on a vector residual (m): residuals above it (a pose the
            robot cannot make) count linearly, so one cannot dominate.
        regularization: lambda (m^2 / rad^2), the pull toward the previous solution.
        damping: initial Levenberg-Marquardt damping (m^2 / rad^2).
        iterations: at most this many accepted steps per frame.
        max_step: no variable moves more than this in a frame's first step (rad): the
            linearisation is good only near the current pose.
        grow_gain, max_radius: a step cut to that length whose cost decrease was at least
            ``grow_gain`` of the predicted one doubles the length allowed, up to ``max_radius``
            (rad): a finger crossing the hand to the thumb (up to 2 rad in a frame of the
            recorded hand) needs fewer steps. With 6 iterations, the recorded hand's pinches
            are held within 17 mm (mean residual 18 mm); without the growth, 29 mm (27 mm),
            and 8 iterations were needed for the same.
        tolerance: stop when no variable moved more than this in a step (rad).
        cost_tolerance: stop after a step that lowered the cost by less than this fraction of
            it: a flat valley, along which the joints would wander by 0.03-0.16 rad per step
            without moving a fingertip (with 8 iterations, 16 of the recorded hand's 38 frames
            that took all 8).
        pinch_on, pinch_off: operator thumb-finger distance that starts / ends a pinch (m).
        pinch_distance: robot thumb-finger target distance while pinching (m).
        pinch_separation: robot distance kept between two fingers pinching the thumb (m).
        pinch_weight: weight of pinching vectors.
        thumb_weight: weight of thumb vectors while not pinching (see the module docstring).
        dip_coupling: flex3 = dip_coupling * flex2 on every digit.
        max_hyperextension: flexion joints stay above -this (a hand, not a humanoid arm).
        max_abduction: |abduction| stays below this.
        filter: the command filter after the solver (:class:`FilterConfig`); ``None``: off.
    """

    huber_delta: float = 0.02
    regularization: float = 2e-4
    damping: float = 1e-5
    iterations: int = 6
    max_step: float = 0.3
    tolerance: float = 5e-3
    cost_tolerance: float = 1e-3
    grow_gain: float = 0.75
    max_radius: float = 1.2
    pinch_on: float = 0.02
    pinch_off: float = 0.04
    pinch_distance: float = 0.005
    pinch_separation: float = 0.03
    pinch_weight: float = 10.0
    thumb_weight: float = 0.1
    dip_coupling: float = 0.8
    max_hyperextension: float = 0.0
    max_abduction: float = 0.6
    filter: FilterConfig | None = FilterConfig()

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("filter", "iterations"):
                continue
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0.0):
                raise RetargetingConfigError(
                    f"RetargeterConfig.{f.name}: expected a finite number >= 0, got {value!r}"
                )
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise RetargetingConfigError(
                f"RetargeterConfig.iterations: expected an integer >= 1, got {self.iterations!r}"
            )
        if self.pinch_off < self.pinch_on:
            raise RetargetingConfigError(
                f"RetargeterConfig.pinch_off: expected >= pinch_on ({self.pinch_on}), got {self.pinch_off}"
            )


@dataclass(frozen=True)
class RetargetResult:
    """One retargeted frame.

    Args:
        targets: (27,) joint targets in spec order (held joints at defaults), rad / m.
        residual_mm: mean |v_k - t_k| per group of :data:`RESIDUAL_GROUPS`, robot scale, mm.
        pinching: thumb-index, thumb-middle, thumb-ring, thumb-little.
        iterations: solver steps taken.
    """

    targets: np.ndarray
    residual_mm: dict[str, float]
    pinching: tuple[bool, ...]
    iterations: int


class Retargeter:
    """Maps operator frames to Handroid hand-joint targets (see the module docstring).

    Args:
        config: weights and solver settings.
        side: the operator's hand driving the robot, ``"right"`` or ``"left"``.
    """

    def __init__(self, config: RetargeterConfig | None = None, side: str = "right"):
        self.config = c = config or RetargeterConfig()
        self.hand = CoupledHand(c.dip_coupling, c.max_hyperextension, c.max_abduction)
        self.mapping = DigitMapping(self.hand.model, side)
        self.side = side
        self.default = self.hand.default
        n = self.hand.n
        self._diff = np.zeros((len(PAIRS), 6))  # vectors = diff @ points
        for k, (a, b) in enumerate(PAIRS):
            self._diff[k, a], self._diff[k, b] = -1.0, 1.0
        self._a = np.array([a for a, _ in PAIRS])
        self._fingertips = list(FINGERTIPS)
        self._base_weights = np.where(self._a == 1, c.thumb_weight, 1.0)  # thumb-finger pairs
        self._base_weights[0] = c.thumb_weight  # wrist -> thumb
        self._points = np.vstack([ROBOT_WRIST, np.zeros((5, 3))])
        self._group_mean = np.zeros((len(_GROUPS), len(PAIRS)))  # residual group means = this @ norms
        for g, ks in enumerate(_GROUPS.values()):
            self._group_mean[g, ks] = 1.0 / len(ks)
        self._regularization = c.regularization * np.eye(n)
        self._chol = np.zeros((n, n))
        self._diagonal = np.arange(n) * (n + 1)  # of the flattened (n, n)
        self._step = np.zeros(n)
        self._filter = None if c.filter is None else CommandFilter(c.filter, self.hand.active_names)
        self.reset()

    def reset(self) -> None:
        """Forget the previous solution, the operator's digit lengths and the filter's state:
        restart from the hand's default pose."""
        self.z = self.hand.z_of(self.default)
        self._pinch = [False] * 4
        self.mapping.reset()
        if self._filter is not None:
            self._filter.reset()

    def robot_points(self, q: np.ndarray) -> np.ndarray:
        """Wrist point and the 5 fingertips (6, 3) in the torso frame for joint positions ``q`` (27,)."""
        return self.hand.points(q)

    # --- the objective ------------------------------------------------------------------

    def operator_keypoints(self, frame: OperatorFrame) -> np.ndarray:
        """The operator's 21 keypoints (21, 3) in the canonical hand frame (m)."""
        kp = frame.keypoints - frame.keypoints[WRIST]
        return kp @ canonical_hand_frame(kp, self.side)

    def _targets(self, kp: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """Target vectors (15, 3), their weights (15,) and the pinching vectors' indices."""
        c = self.config
        self._points[1:] = self.mapping.targets(kp)
        targets = self._diff @ self._points
        weights = self._base_weights.copy()
        tips = kp[self._fingertips]
        gaps = np.sqrt(np.einsum("ij,ij->i", tips[1:] - tips[0], tips[1:] - tips[0]))  # thumb to each finger
        for f, gap in enumerate(gaps.tolist()):
            self._pinch[f] = gap < c.pinch_on or (self._pinch[f] and gap < c.pinch_off)
        pinching = []
        if any(self._pinch):
            for k, (a, b) in enumerate(PAIRS):
                if a == 1 and self._pinch[b - 2]:
                    targets[k] *= c.pinch_distance / max(np.linalg.norm(targets[k]), 1e-9)
                    weights[k] = c.pinch_weight
                    pinching.append(k)
                elif a >= 2 and self._pinch[a - 2] and self._pinch[b - 2]:
                    targets[k] *= c.pinch_separation / max(np.linalg.norm(targets[k]), 1e-9)
                    weights[k] = c.pinch_weight
        return targets, weights, pinching

    def _cost(
        self, z: np.ndarray, z_prev: np.ndarray, targets: np.ndarray, weights: np.ndarray
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """The objective at ``z``, the vector residuals (15, 3) and their norms (15,), m."""
        c = self.config
        r = self._diff @ self.hand.forward(z)
        r -= targets
        norm = np.sqrt(np.einsum("ij,ij->i", r, r))
        clipped = np.minimum(norm, c.huber_delta)
        huber = clipped * (norm - 0.5 * clipped)  # n^2 / 2 below delta, delta (n - delta / 2) above
        dz = z - z_prev
        return float(weights @ huber) + 0.5 * c.regularization * float(dz @ dz), r, norm

    def _solve(self, targets: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Levenberg-Marquardt from the previous solution: (z, residual norms (15,) m, steps taken)."""
        c, hand = self.config, self.hand
        z_prev = self.z
        z = z_prev.copy()
        cost, r, norm = self._cost(z, z_prev, targets, weights)
        at_z, mu, grow, steps, radius = True, c.damping, 2.0, 0, c.max_step
        while steps < c.iterations:
            if not at_z:  # a rejected trial left the kinematics elsewhere
                hand.forward(z)
            jac = (self._diff @ hand.jacobian().reshape(6, -1)).reshape(-1, hand.n)  # (45, n)
            w = np.repeat(weights * (np.minimum(norm, c.huber_delta) / np.maximum(norm, 1e-12)), 3)
            wj = w[:, None] * jac
            hess = jac.T @ wj + self._regularization
            grad = wj.T @ r.reshape(-1) + c.regularization * (z - z_prev)
            while True:
                self._bounded_step(z, hess, grad, mu)
                longest = float(np.abs(self._step).max())
                if longest > radius:  # a trust region: the model is only good near z
                    self._step *= radius / longest
                z_new = np.minimum(np.maximum(z - self._step, hand.lower), hand.upper)
                step = z - z_new
                moved = float(np.abs(step).max())
                if moved < c.tolerance:  # converged: a step this small cannot matter
                    return z, norm, steps
                cost_new, r_new, norm_new = self._cost(z_new, z_prev, targets, weights)
                predicted = float(step @ grad - 0.5 * step @ hess @ step)  # by the quadratic model
                if cost_new < cost and predicted > 0.0:
                    break
                at_z, mu, grow = False, mu * grow, grow * 2.0
            # Nielsen's damping update from the gain ratio (actual / predicted decrease).
            gain = (cost - cost_new) / predicted
            mu, grow = max(mu * max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3), 1e-9), 2.0
            if longest > radius and gain > c.grow_gain:
                radius = min(radius * 2.0, c.max_radius)
            stalled = cost - cost_new < c.cost_tolerance * cost
            z, cost, r, norm, at_z, steps = z_new, cost_new, r_new, norm_new, True, steps + 1
            if stalled:
                break
        return z, norm, steps

    def _damped_step(
        self, hess: np.ndarray, grad: np.ndarray, mu: float, held: np.ndarray, fixed: np.ndarray | None
    ) -> None:
        """``self._step`` = (hess + mu I)^-1 grad over the free variables; the ``held`` ones'
        (a mask) steps are ``fixed`` (zero where ``None``). A stiff spring on each held variable
        (``_PIN`` times the largest curvature) keeps the system whole, so that nearly every
        step, which has an open finger on its hyperextension limit, is one factorisation
        without a reduced copy; the free variables' steps are exact to ~1e-8 of their size."""
        chol = self._chol
        np.copyto(chol, hess)
        pin = _PIN * float(hess.max())
        diagonal = chol.reshape(-1)[self._diagonal]
        chol.reshape(-1)[self._diagonal] = diagonal + mu + pin * held
        if fixed is not None:
            grad = np.where(held, (diagonal + mu + pin) * fixed, grad)
        elif held.any():
            grad = np.where(held, 0.0, grad)
        mujoco.mju_cholFactor(chol, 0.0)
        mujoco.mju_cholSolve(self._step, chol, grad)
        if fixed is not None:
            np.copyto(self._step, fixed, where=held)
        else:
            self._step[held] = 0.0

    def _bounded_step(self, z: np.ndarray, hess: np.ndarray, grad: np.ndarray, mu: float) -> None:
        """The damped step (subtracted from ``z``) with an active set: a variable that the step
        would take past a limit stops on it, and the others' step is solved again with it there
        (clipping it after a full step would spoil theirs: a fingertip overshot by the joints
        beside the clipped one)."""
        room_down, room_up = z - self.hand.lower, z - self.hand.upper  # the step must lie in [up, down]
        held = ((room_down <= 0.0) & (grad > 0.0)) | ((room_up >= 0.0) & (grad < 0.0))
        fixed = None
        for _ in range(4):
            self._damped_step(hess, grad, mu, held, fixed)
            step = self._step
            down, up = step > room_down, step < room_up  # held ones sit exactly on their limits
            crossing = down | up
            if not crossing.any():
                return
            fixed = np.where(down, room_down, np.where(up, room_up, 0.0 if fixed is None else fixed))
            held |= crossing

    def __call__(self, frame: OperatorFrame) -> RetargetResult:
        """Retarget one (valid) frame; warm-starts from, and regularises toward, the last one."""
        kp = self.operator_keypoints(frame)
        self.mapping.observe(kp)
        targets, weights, pinching = self._targets(kp)
        self.z, norm, steps = self._solve(targets, weights)
        q = self.hand.q_of(self.z)
        if self._filter is not None:
            q[self.hand.active] = self._filter(frame.t, q[self.hand.active])
        return RetargetResult(
            targets=q,
            residual_mm=self._residuals(norm, pinching),
            pinching=tuple(self._pinch),
            iterations=steps,
        )

    def _residuals(self, norm: np.ndarray, pinching: list[int]) -> dict[str, float]:
        """Mean residual per group (mm) from the vector residual norms (15,) m."""
        norm = norm * 1000.0
        if not pinching:
            return {
                **dict(zip(_GROUPS, (self._group_mean @ norm).tolist(), strict=True)),
                "pinch": float("nan"),
            }
        means = dict(zip(_GROUPS, (self._group_mean[:2] @ norm).tolist(), strict=False))
        thumb = [k for k in _GROUPS["thumb"] if k not in pinching]
        return {**means, "thumb": float(np.mean(norm[thumb])), "pinch": float(np.mean(norm[pinching]))}

    def keypoints_from_robot(self, q: np.ndarray) -> np.ndarray:
        """Operator keypoints (21, 3) that this retargeter maps back onto the pose ``q`` (27,).

        The robot's fingertips as the digit shapes of a nominal hand
        (:meth:`DigitMapping.operator_keypoints`), in the canonical hand frame; the MCP
        keypoints define that frame (the identity here). Used by the scripted operator and to
        test retargeting against known answers.
        """
        tips = self.hand.points(q)[1:]
        y_index = 1.0 if self.side == "right" else -1.0  # y: thumb side for a right hand
        bases = np.array(
            [
                (0.012, 0.026 * y_index, 0.028),
                (0.0, 0.025 * y_index, 0.09),
                (0.0, 0.0, 0.09),
                (0.0, -0.02 * y_index, 0.085),
                (0.0, -0.04 * y_index, 0.075),
            ]
        )
        return self.mapping.operator_keypoints(tips, bases)
