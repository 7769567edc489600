"""Checks of a planned reference: ZMP margin, CoM tracking, stance-foot slip, joint limits.

All distances in m, angles in rad, world frame. Besides the pendulum's ZMP, the report gives
the ZMP of the reference's whole-body motion (:func:`multibody_zmp`): it includes the CoM
height variations and the rate of change of the centroidal angular momentum (swing legs,
arms) that the linear inverted pendulum leaves out, so it tells whether the IK's motion,
not just its model, is balanced on flat feet.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from handroid_data.reference_motion import ReferenceMotion, robot_root_body
from handroid_data.spec import SPEC
from policies.gait.gait_ik import IKTrajectory
from policies.gait.planner import GaitPlan

FEASIBLE_RANGES: dict[str, tuple[float, float, str]] = {
    "vx": (-0.07, 0.07, "m/s"),
    "vy": (-0.03, 0.03, "m/s"),
    "yaw_rate": (-0.6, 0.6, "rad/s"),
    "cycle": (0.8, 2.0, "s"),
    "ratio": (1.0, 4.0, ""),
    "step_height": (0.003, 0.015, "m"),
    "crouch": (0.01, 0.04, "m"),
}
"""Per gait parameter (``handroid gait plan``'s flags): the range in which the plan passes
every check (:meth:`PlanReport.failures`) and the servos can follow it
(:meth:`policies.gait.demands.ServoDemands.failures`), with the other parameters at their
defaults; measured by ``benchmarks/gait_ranges.py``. They interact: a longer cycle at the same
speed takes longer steps, so a walk with several parameters near their ends may still fail."""


@dataclass(frozen=True)
class PlanReport:
    """How good a reference is.

    Attributes:
        zmp_margin: Smallest distance (m) of the pendulum's realised ZMP inside the support
            polygon over all frames (negative = it left the polygon).
        desired_zmp_margin: The same for the desired ZMP.
        multibody_zmp_margin: The same for the ZMP of the whole-body reference motion.
        com_error: Largest distance (m) between the IK's whole-body CoM and the planned CoM.
        stance_slip: Largest displacement (m) of a foot's sole site during one uninterrupted
            contact, from where it was at the first frame of that contact.
        swing_error: Largest distance (m) of a swinging sole from its planned position.
        sole_tilt: Largest angle (rad) of a stance sole from flat.
        limit_violation: Largest excursion (rad or m) of a joint beyond its limits (0 = held).
        frames: Number of frames; ``duration`` s; ``distance`` m the anchor's planned travel.
    """

    zmp_margin: float
    desired_zmp_margin: float
    multibody_zmp_margin: float
    com_error: float
    stance_slip: float
    swing_error: float
    sole_tilt: float
    limit_violation: float
    frames: int
    duration: float
    distance: float

    def to_dict(self) -> dict[str, float]:
        """The figures as a JSON-ready dict, keyed by field name."""
        return asdict(self)

    def line(self) -> str:
        """The figures as one line: frames, duration, travel, ZMP margins, CoM error, stance slip
        and swing error (mm) and the joint-limit excess."""
        return (
            f"{self.frames} frames ({self.duration:.2f} s), anchor travels {self.distance:.3f} m; "
            f"ZMP margin {self.zmp_margin * 1e3:.1f} mm (desired {self.desired_zmp_margin * 1e3:.1f} mm, "
            f"whole-body {self.multibody_zmp_margin * 1e3:.1f} mm), "
            f"CoM error {self.com_error * 1e3:.2f} mm, stance slip {self.stance_slip * 1e3:.2f} mm, "
            f"swing error {self.swing_error * 1e3:.2f} mm, joint-limit excess {self.limit_violation:.1e}"
        )

    def failures(self, limits: FeasibilityLimits | None = None) -> list[str]:
        """Each check this reference fails against ``limits`` (default: :class:`FeasibilityLimits`),
        as a sentence with the measured value and the bound; empty for a feasible reference."""
        lim = limits or FeasibilityLimits()
        at_least, at_most = True, False
        checks = (  # what goes wrong, the figure, its value and bound (m), the bound's side
            ("the pendulum's ZMP leaves the support polygon", "ZMP margin",
             self.zmp_margin, lim.zmp_margin, at_least),
            ("the whole-body motion's ZMP leaves the support polygon", "whole-body ZMP margin",
             self.multibody_zmp_margin, lim.zmp_margin, at_least),
            ("the IK cannot follow the planned CoM", "CoM error", self.com_error, lim.com_error, at_most),
            ("a stance foot slides", "stance slip", self.stance_slip, lim.stance_slip, at_most),
            ("a swing foot misses its path", "swing error", self.swing_error, lim.swing_error, at_most),
        )  # fmt: skip
        failed = [
            f"{why}: {name} {value * 1e3:.2f} mm (expected {'>=' if low else '<='} {bound * 1e3:.2f} mm)"
            for why, name, value, bound, low in checks
            if (value < bound if low else value > bound)
        ]
        if self.limit_violation > lim.limit_violation:
            failed.append(
                f"a joint leaves its range: joint-limit excess {self.limit_violation:.2e} "
                f"(expected <= {lim.limit_violation:.0e})"
            )
        return failed


@dataclass(frozen=True)
class FeasibilityLimits:
    """What a reference must meet to be one the robot can walk (m; joint-limit excess in rad or m).

    Both ZMPs (the pendulum's and the whole-body motion's) inside the support polygon; the
    IK's CoM within ``com_error`` of the plan; no stance foot sliding more than ``stance_slip``;
    swing feet within ``swing_error`` of their path; joints inside their ranges. The default gait
    has 10.8 / 11.2 mm ZMP margins, 0.64 mm CoM error, 0.01 mm slip, 1.3 mm swing error.
    """

    zmp_margin: float = 0.0
    com_error: float = 0.002
    stance_slip: float = 0.001
    swing_error: float = 0.005
    limit_violation: float = 1e-6


def stance_slip(stance: np.ndarray, sole_pos: np.ndarray) -> float:
    """Largest displacement (m) of a sole during one contact.

    Args:
        stance: (K, 2) bool, whether each foot is planned on the ground.
        sole_pos: (K, 2, 3) the realised sole positions, m.
    """
    worst = 0.0
    for col in range(stance.shape[1]):
        start = None
        for k in range(stance.shape[0] + 1):
            down = k < stance.shape[0] and bool(stance[k, col])
            if down and start is None:
                start = k
            elif not down and start is not None:
                disp = np.linalg.norm(sole_pos[start:k, col] - sole_pos[start, col], axis=1)
                worst = max(worst, float(disp.max()))
                start = None
    return worst


def multibody_zmp(model: mujoco.MjModel, qpos: np.ndarray, fps: float, ground_z: float) -> np.ndarray:
    """ZMP (K, 2), m, on the plane ``z = ground_z`` of the whole-body motion ``qpos`` (K, nq).

    With total mass ``m``, CoM ``c`` (height ``z`` above the ground) and angular momentum ``L``
    about the CoM (world frame), ``p_x = c_x - z c_ddot_x / (g + c_ddot_z) - L_dot_y / (m (g + c_ddot_z))``
    and ``p_y = c_y - z c_ddot_y / (g + c_ddot_z) + L_dot_x / (m (g + c_ddot_z))``. Velocities
    are central differences of ``qpos``; ``c_ddot`` and ``L_dot`` central differences again.
    """
    data = mujoco.MjData(model)
    dt = 1.0 / fps
    n = len(qpos)
    com = np.empty((n, 3))
    ang = np.empty((n, 3))
    qvel = np.empty(model.nv)
    root = robot_root_body(model)  # its subtree is the whole robot
    for k in range(n):
        a, b = max(k - 1, 0), min(k + 1, n - 1)
        mujoco.mj_differentiatePos(model, qvel, (b - a) * dt, qpos[a], qpos[b])
        data.qpos[:], data.qvel[:] = qpos[k], qvel
        mujoco.mj_forward(model, data)
        mujoco.mj_subtreeVel(model, data)
        com[k], ang[k] = data.subtree_com[root], data.subtree_angmom[root]
    acc = np.gradient(np.gradient(com, dt, axis=0), dt, axis=0)
    ang_rate = np.gradient(ang, dt, axis=0)
    mass = float(model.body_subtreemass[root])
    den = -float(model.opt.gravity[2]) + acc[:, 2]
    height = com[:, 2] - ground_z
    px = com[:, 0] - height * acc[:, 0] / den - ang_rate[:, 1] / (mass * den)
    py = com[:, 1] - height * acc[:, 1] / den + ang_rate[:, 0] / (mass * den)
    return np.stack([px, py], axis=1)


def limit_violation(joint_pos: np.ndarray) -> float:
    """Largest excursion of ``joint_pos`` (T, 27) beyond the spec's limits (0 if none)."""
    lower = np.array([j.lower for j in SPEC.joints])
    upper = np.array([j.upper for j in SPEC.joints])
    return float(max(0.0, np.max(lower - joint_pos), np.max(joint_pos - upper)))


def plan_report(
    plan: GaitPlan, ik: IKTrajectory, reference: ReferenceMotion, model: mujoco.MjModel
) -> PlanReport:
    """Measure ``plan``, its IK solution and the reference built from it (on ``model``)."""
    swing = ~plan.stance
    swing_err = np.linalg.norm(ik.sole_pos - plan.feet.pos, axis=2)[swing]
    anchor = reference.body_index(reference.anchor_body)
    travel = reference.body_pos[-1, anchor, :2] - reference.body_pos[0, anchor, :2]
    return PlanReport(
        zmp_margin=float(plan.zmp_margins().min()),
        desired_zmp_margin=float(plan.zmp_margins(plan.zmp_ref).min()),
        multibody_zmp_margin=float(
            plan.zmp_margins(multibody_zmp(model, ik.qpos, plan.fps, plan.start.ground_z)).min()
        ),
        com_error=float(np.linalg.norm(ik.com - plan.com, axis=1).max()),
        stance_slip=stance_slip(plan.stance, ik.sole_pos),
        swing_error=float(swing_err.max()) if swing_err.size else 0.0,
        sole_tilt=float(ik.sole_tilt[plan.stance].max()),
        limit_violation=limit_violation(reference.joint_pos),
        frames=reference.num_frames,
        duration=reference.duration,
        distance=float(np.linalg.norm(travel)),
    )
