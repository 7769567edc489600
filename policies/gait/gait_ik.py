"""Per-frame whole-body IK of a gait plan with mink: the planned CoM and foot poses -> joints.

Each frame solves a weighted differential-IK problem on the humanoid scene, floating base
included (the base is how the CoM and the feet are placed):

* ``ComTask``: the whole-body CoM at the planned (x, y) and the constant pendulum height;
* two ``FrameTask`` on the sole sites ``tip_m3`` / ``tip_m4`` (frame type "site"): the
  planned sole pose, sole parallel to the ground, yaw from the plan; a stance foot gets the
  high ``stance_cost``, a swinging one the lower ``swing_cost``;
* a ``FrameTask`` on the torso body, orientation only: upright, facing the mean yaw of the
  feet;
* a ``PostureTask`` toward the default pose, strong on the non-leg joints (head, arms,
  slides: they stay at their defaults) and weak on the legs and the hip yaw (it only picks
  among exact solutions);
* ``ConfigurationLimit``: joint limits hold, and the knees stay bent (``knee_bend``);
* ``DofFreezingTask`` as an equality constraint: the joints the humanoid holds (the two
  slides) stay exactly at their defaults (a posture cost alone let them drift by 8 mm, which
  their servos could not follow at the IK's speed).

Costs are per unit of error (1/m for positions, 1/rad for angles). Each frame is warm-started
from the previous solution and refined by ``iterations`` (12) QP solves (solver ``daqp``),
each integrated with ``configuration.integrate_inplace``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from envs.handroid_body import TORSO
from handroid_data.joint_addresses import joint_addresses
from handroid_data.reference_motion import ReferenceMotion, reference_from_qpos, robot_root_body
from handroid_data.spec import SPEC
from policies.gait.footsteps import GaitError, Side
from policies.gait.planner import SOLE_SITES, GaitPlan

LEG_MODULES = ("III", "IV")
ROOT = 1  # mink's ComTask tracks the CoM of body 1's subtree: Handroid's root must be body 1
KNEE_ROLES = ("left_knee_pitch", "right_knee_pitch")
YAW_JOINTS = tuple(
    j.name for j in SPEC.joints if j.roles["humanoid"] in ("hip_yaw", "left_thigh_yaw", "right_thigh_yaw")
)
"""The hip yaw and the two thigh yaws: with both feet placed they form a null space (the
pelvis can turn against the thighs), so they get a stronger posture cost."""


@dataclass(frozen=True)
class IKSettings:
    """Task costs (1/m, 1/rad), the knee bend and solver settings of :class:`GaitIK`.

    ``knee_bend`` (rad) is the least knee flexion the IK may use: the knees' upper limit
    becomes ``-knee_bend`` (a knee bends toward negative angles), which keeps them off the
    straight-leg singularity and off the wrong (hyper-extended) branch. Targets that need a
    straighter leg are then met only approximately; :mod:`policies.gait.quality` reports it.
    """

    com: float = 20.0
    stance_position: float = 50.0
    stance_orientation: float = 10.0
    swing_position: float = 10.0
    swing_orientation: float = 1.0
    torso_orientation: float = 1.0
    posture_other: float = 1.0
    posture_leg: float = 0.05
    posture_yaw: float = 0.3
    knee_bend: float = 0.15
    damping: float = 1e-6
    iterations: int = 12
    dt: float = 1.0


@dataclass(frozen=True)
class IKTrajectory:
    """The IK's result at the plan's ``K`` frames.

    ``qpos`` (K, nq) configurations; ``com`` (K, 3) their CoM, m; ``sole_pos`` (K, 2, 3) and
    ``sole_yaw`` (K, 2) their sole sites (columns left, right), m and rad; ``sole_tilt``
    (K, 2) the angle (rad) between each sole's normal and world z.
    """

    qpos: np.ndarray
    com: np.ndarray
    sole_pos: np.ndarray
    sole_yaw: np.ndarray
    sole_tilt: np.ndarray


def _sole_target(pos: np.ndarray, yaw: float) -> mink.SE3:
    half = 0.5 * yaw
    return mink.SE3.from_rotation_and_translation(
        mink.SO3(np.array([math.cos(half), 0.0, 0.0, math.sin(half)])), pos
    )


class GaitIK:
    """Whole-body IK for gait plans on ``model`` (the humanoid scene); see the module docstring."""

    def __init__(self, model: mujoco.MjModel, settings: IKSettings | None = None) -> None:
        self.settings = w = settings or IKSettings()
        if robot_root_body(model) != ROOT:
            raise GaitError(
                f"GaitIK: model: expected Handroid's root to be body {ROOT} (mink's ComTask tracks it), "
                f"found {robot_root_body(model)}"
            )
        self.model = model = copy.copy(model)  # the IK's own copy, with the knee limit
        for j in SPEC.joints:
            if j.roles["humanoid"] in KNEE_ROLES:
                jid = model.joint(j.name).id
                model.jnt_range[jid, 1] = min(model.jnt_range[jid, 1], -w.knee_bend)
        self.configuration = mink.Configuration(model)
        self.com_task = mink.ComTask(cost=w.com)
        self.feet = {
            side: mink.FrameTask(
                site, "site", position_cost=w.stance_position, orientation_cost=w.stance_orientation
            )
            for side, site in SOLE_SITES.items()
        }
        self.torso_task = mink.FrameTask(
            TORSO, "body", position_cost=0.0, orientation_cost=w.torso_orientation
        )
        cost = np.zeros(model.nv)
        joints = joint_addresses(model, SPEC.joint_names)
        for j, dof in zip(SPEC.joints, joints.dof, strict=True):
            if j.name in YAW_JOINTS:
                cost[dof] = w.posture_yaw
            else:
                cost[dof] = w.posture_leg if j.module in LEG_MODULES else w.posture_other
        self.posture_task = mink.PostureTask(model, cost=cost)
        self.tasks = [self.com_task, *self.feet.values(), self.torso_task, self.posture_task]
        self.limits = [mink.ConfigurationLimit(model)]
        held = SPEC.embodiment("humanoid").held
        self.constraints = [
            mink.DofFreezingTask(model, dof_indices=[int(d) for d in joint_addresses(model, held).dof])
        ]
        self._sites = {side: model.site(site).id for side, site in SOLE_SITES.items()}
        ids = joints.ids
        self._qadr = joints.qpos
        self._lower, self._upper = model.jnt_range[ids, 0], model.jnt_range[ids, 1]

    def _set_targets(self, plan: GaitPlan, k: int) -> None:
        w = self.settings
        self.com_task.set_target(plan.com[k])
        for col, side in enumerate((Side.LEFT, Side.RIGHT)):
            task = self.feet[side]
            stance = bool(plan.stance[k, col])
            task.set_position_cost(w.stance_position if stance else w.swing_position)
            task.set_orientation_cost(w.stance_orientation if stance else w.swing_orientation)
            task.set_target(_sole_target(plan.feet.pos[k, col], float(plan.feet.yaw[k, col])))
        heading = float(np.mean(plan.feet.yaw[k]))
        self.torso_task.set_target(_sole_target(np.zeros(3), heading))

    def solve(self, plan: GaitPlan, progress: bool = False) -> IKTrajectory:
        """Joint configurations for every frame of ``plan``, starting from its standing pose."""
        w = self.settings
        self.configuration.update(plan.start.qpos.copy())
        self.posture_task.set_target(plan.start.qpos.copy())
        n = len(plan.times)
        qpos = np.empty((n, self.model.nq))
        com = np.empty((n, 3))
        sole_pos = np.empty((n, 2, 3))
        sole_yaw = np.empty((n, 2))
        sole_tilt = np.empty((n, 2))
        frames = range(n)
        if progress:
            from tqdm import tqdm

            frames = tqdm(frames, desc="gait IK", unit="frame")
        data = self.configuration.data
        for k in frames:
            self._set_targets(plan, k)
            for _ in range(w.iterations):
                vel = mink.solve_ik(
                    self.configuration,
                    self.tasks,
                    w.dt,
                    solver="daqp",
                    damping=w.damping,
                    limits=self.limits,
                    constraints=self.constraints,
                )
                self.configuration.integrate_inplace(vel, w.dt)
            # The QP keeps the joints within their limits up to its tolerance (~1e-6); clip the rest.
            q = self.configuration.q
            q[self._qadr] = np.clip(q[self._qadr], self._lower, self._upper)
            self.configuration.update(q)
            qpos[k] = q
            com[k] = data.subtree_com[ROOT]
            for col, side in enumerate((Side.LEFT, Side.RIGHT)):
                sid = self._sites[side]
                mat = data.site_xmat[sid].reshape(3, 3)
                sole_pos[k, col] = data.site_xpos[sid]
                sole_yaw[k, col] = math.atan2(mat[1, 0], mat[0, 0])
                sole_tilt[k, col] = math.acos(min(1.0, max(-1.0, float(mat[2, 2]))))
        return IKTrajectory(qpos, com, sole_pos, np.unwrap(sole_yaw, axis=0), sole_tilt)


def reference_from_plan(
    model: mujoco.MjModel, plan: GaitPlan, settings: IKSettings | None = None, progress: bool = False
) -> tuple[ReferenceMotion, IKTrajectory]:
    """Solve the IK of ``plan`` and build its reference motion (at the plan's frame rate)."""
    ik = GaitIK(model, settings).solve(plan, progress=progress)
    return reference_from_qpos(model, ik.qpos, plan.fps), ik
