"""Inverse kinematics of the FR3 flange with mink (differential IK iterated to convergence).

Targets and forward kinematics are expressed in the arm *base frame*: the frame of the body that
carries ``fr3_joint1`` (``fr3_link0`` as built by :func:`envs.franka.add_franka`), which is the
world frame for :func:`envs.franka.arm_model`. Positions are in metres, quaternions ``wxyz``.

Each iteration solves one mink QP (solver ``daqp``): a ``FrameTask`` on the ``fr3_flange`` site,
a low-weight ``PostureTask`` toward ``ARM_HOME`` that picks the elbow in the arm's 1-DoF null
space, ``ConfigurationLimit`` for the joint ranges and, optionally, ``VelocityLimit`` with the
FR3 velocity limits. In a model with more degrees of freedom than the arm (a full scene), all
non-arm DoFs are frozen with an equality constraint, so only the arm's seven joints move.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from envs.franka import FLANGE_SITE, arm_model
from handroid_data.arm_spec import ARM_HOME, ARM_JOINT_NAMES, ARM_JOINTS
from handroid_data.errors import HandroidError, check_vector
from handroid_data.joint_addresses import joint_addresses


@dataclass(frozen=True)
class IKResult:
    """Outcome of :meth:`ArmIK.solve`.

    Attributes:
        q: Arm joint positions (7,), rad, in ``ARM_JOINT_NAMES`` order; always within limits.
        position_error: Distance from the flange to the target position (m).
        rotation_error: Angle of the rotation from the flange to the target orientation (rad).
        iterations: QP iterations performed.
        converged: Whether both errors fell below the tolerances.
    """

    q: np.ndarray
    position_error: float
    rotation_error: float
    iterations: int
    converged: bool


class ArmIKError(HandroidError):
    """An arm IK input out of its domain (shape, finiteness, a model without the FR3)."""


def _as_vector(name: str, value: np.ndarray | tuple[float, ...] | list[float], size: int) -> np.ndarray:
    return check_vector(value, size, name, ArmIKError)


def _rotation_angle(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """Angle (rad) of the relative rotation between two rotation matrices (3, 3)."""
    cos_angle = 0.5 * (float(np.trace(r_a.T @ r_b)) - 1.0)
    return math.acos(min(1.0, max(-1.0, cos_angle)))


class ArmIK:
    """Flange pose IK for the FR3, reusing one mink ``Configuration`` across solves.

    Args:
        model: A model containing the FR3 joints and the ``fr3_flange`` site; defaults to
            :func:`envs.franka.arm_model`. Its non-arm DoFs are held at the values that
            :meth:`set_other_qpos` gives (default: the model's ``qpos0``).
        position_cost: FrameTask position cost (1/m).
        orientation_cost: FrameTask orientation cost (1/rad).
        posture_cost: PostureTask cost toward ``ARM_HOME`` (1/rad); small, so that it only
            chooses among exact solutions.
        lm_damping: FrameTask Levenberg-Marquardt damping; keeps steps bounded near singularities
            and for unreachable targets.
        dt: Integration step per iteration (s). With ``velocity_limit`` each iteration moves each
            joint at most ``velocity_limit * dt``.
        velocity_limit: Also bound each step by the FR3 joint velocity limits.
    """

    def __init__(
        self,
        model: mujoco.MjModel | None = None,
        *,
        position_cost: float = 1.0,
        orientation_cost: float = 1.0,
        posture_cost: float = 1e-3,
        lm_damping: float = 0.1,
        dt: float = 1.0,
        velocity_limit: bool = False,
    ) -> None:
        self.model = arm_model() if model is None else model
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, FLANGE_SITE) < 0:
            raise ArmIKError(f"model: expected a site '{FLANGE_SITE}' (build it with envs.franka.add_franka)")
        if dt <= 0.0:
            raise ArmIKError(f"dt: expected > 0 s, got {dt}")
        arm = joint_addresses(self.model, ARM_JOINT_NAMES, error=ArmIKError)
        joint_ids = arm.ids
        self._qadr = arm.qpos.copy()
        self._lower = self.model.jnt_range[joint_ids, 0].copy()
        self._upper = self.model.jnt_range[joint_ids, 1].copy()
        self._base_body = int(self.model.body_parentid[self.model.jnt_bodyid[joint_ids[0]]])
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, FLANGE_SITE)
        self.dt = dt

        self.configuration = mink.Configuration(self.model)
        self._q_full = self.model.qpos0.copy()
        self._q_full[self._qadr] = ARM_HOME
        self._q_last = np.array(ARM_HOME, dtype=float)

        self.frame_task = mink.FrameTask(
            frame_name=FLANGE_SITE,
            frame_type="site",
            position_cost=position_cost,
            orientation_cost=orientation_cost,
            lm_damping=lm_damping,
        )
        arm_dofs = arm.dof
        posture_costs = np.zeros(self.model.nv)
        posture_costs[arm_dofs] = posture_cost
        self.posture_task = mink.PostureTask(self.model, cost=posture_costs)
        self.posture_task.set_target(self._q_full)
        self.tasks = [self.frame_task, self.posture_task]
        self.limits: list[mink.Limit] = [mink.ConfigurationLimit(self.model)]
        if velocity_limit:
            velocities = {j.name: j.velocity_limit for j in ARM_JOINTS}
            self.limits.append(mink.VelocityLimit(self.model, velocities))
        other_dofs = sorted(set(range(self.model.nv)) - set(arm_dofs.tolist()))
        self.constraints = [mink.DofFreezingTask(self.model, other_dofs)] if other_dofs else []

    def set_other_qpos(self, qpos: np.ndarray) -> None:
        """Set the full-model configuration (nq,) that non-arm DoFs are held at during solves."""
        qpos = _as_vector("qpos", qpos, self.model.nq)
        arm = self._q_full[self._qadr].copy()
        self._q_full = qpos.copy()
        self._q_full[self._qadr] = arm
        target = self._q_full.copy()
        target[self._qadr] = ARM_HOME
        self.posture_task.set_target(target)

    def _base_pose(self) -> mink.SE3:
        """Pose of the arm base in the world frame, from the configuration's current kinematics."""
        data = self.configuration.data
        return mink.SE3.from_rotation_and_translation(
            mink.SO3(data.xquat[self._base_body].copy()), data.xpos[self._base_body].copy()
        )

    def _set_arm(self, q: np.ndarray) -> None:
        self._q_full[self._qadr] = q
        self.configuration.update(self._q_full)

    def flange_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics: flange ``(position (3,) m, quaternion (4,) wxyz)`` in the base frame.

        Args:
            q: Arm joint positions (7,), rad.
        """
        q = _as_vector("q", q, len(ARM_JOINT_NAMES))
        self._set_arm(q)
        world_flange = self.configuration.get_transform_frame_to_world(FLANGE_SITE, "site")
        base_flange = self._base_pose().inverse() @ world_flange
        return base_flange.translation().copy(), base_flange.rotation().wxyz.copy()

    def _errors(self, world_target: mink.SE3) -> tuple[float, float]:
        data = self.configuration.data
        position_error = float(np.linalg.norm(data.site_xpos[self._site] - world_target.translation()))
        rotation = data.site_xmat[self._site].reshape(3, 3)
        return position_error, _rotation_angle(rotation, world_target.rotation().as_matrix())

    def solve(
        self,
        target_pos: np.ndarray,
        target_quat: np.ndarray,
        q_init: np.ndarray | None = None,
        max_iters: int = 50,
        pos_tol: float = 1e-4,
        rot_tol: float = 1e-3,
    ) -> IKResult:
        """Joint positions that bring the flange to a target pose.

        Args:
            target_pos: Flange target position (3,) in the arm base frame, m.
            target_quat: Flange target orientation (4,) wxyz in the arm base frame; normalised here.
            q_init: Start configuration (7,), rad, clipped to the joint limits. ``None`` warm-starts
                from the previous solution (``ARM_HOME`` before the first solve).
            max_iters: Most QP iterations; 1 with ``velocity_limit`` gives one control-rate step.
            pos_tol: Position tolerance for convergence, m.
            rot_tol: Rotation tolerance for convergence, rad.

        Returns:
            The :class:`IKResult`; ``q`` also becomes the next warm start.
        """
        target_pos = _as_vector("target_pos", target_pos, 3)
        target_quat = _as_vector("target_quat", target_quat, 4)
        norm = float(np.linalg.norm(target_quat))
        if norm < 1e-9:
            raise ArmIKError(f"target_quat: expected a unit quaternion (wxyz), got norm {norm}")
        if max_iters < 1:
            raise ArmIKError(f"max_iters: expected >= 1, got {max_iters}")
        if q_init is None:
            q_start = self._q_last
        else:
            q_start = _as_vector("q_init", q_init, len(ARM_JOINT_NAMES))
        self._set_arm(np.clip(q_start, self._lower, self._upper))

        base_target = mink.SE3.from_rotation_and_translation(mink.SO3(target_quat / norm), target_pos)
        world_target = self._base_pose() @ base_target
        self.frame_task.set_target(world_target)

        position_error, rotation_error = self._errors(world_target)
        iterations = 0
        converged = position_error <= pos_tol and rotation_error <= rot_tol
        while not converged and iterations < max_iters:
            velocity = mink.solve_ik(
                self.configuration,
                self.tasks,
                self.dt,
                solver="daqp",
                limits=self.limits,
                constraints=self.constraints,
            )
            self.configuration.integrate_inplace(velocity, self.dt)
            iterations += 1
            position_error, rotation_error = self._errors(world_target)
            converged = position_error <= pos_tol and rotation_error <= rot_tol

        q = np.clip(self.configuration.data.qpos[self._qadr], self._lower, self._upper)
        self._q_full[self._qadr] = q
        self._q_last = q.copy()
        return IKResult(q.copy(), position_error, rotation_error, iterations, bool(converged))
