"""What a reference motion asks of each servo: peak joint speed and torque against its limits.

Torques come from floating-base inverse dynamics of the reference. Velocities and
accelerations of every degree of freedom (the floating base's included) are finite
differences of the configurations (``mj_differentiatePos``); ``mj_inverse`` without contacts
gives the generalised forces the motion needs; the six base rows of those, which only the
ground can supply, are distributed over the feet in contact (a sole within ``contact_height``
of the ground) as the least-norm pair of sole wrenches that produces them; the joint torques
are what is left: ``tau = qfrc_inverse - J_feet^T f``. The servo model's limit is speed
dependent (:mod:`envs.actuator`): in the direction of motion only ``peak (1 - |qd| / w_max)``
is available, so each frame's demand is compared with the limit at that frame's speed.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from handroid_data.joint_addresses import joint_addresses
from handroid_data.reference_motion import ReferenceMotion, start_qpos
from handroid_data.spec import SPEC
from policies.gait.planner import SOLE_SITES

CONTACT_HEIGHT = 0.002
"""m: a sole this close to the ground (its height at the first frame) carries load."""


@dataclass(frozen=True)
class ServoDemands:
    """Per joint (spec order, arrays (27,)): ``peak_speed`` |qd| (rad/s or m/s) and its
    fraction of the velocity limit ``speed_ratio``; ``peak_torque`` |tau| (N*m or N) and
    ``torque_ratio``, the largest over the frames of |tau| / the torque available at that
    frame's speed (above 1: the servo cannot produce it), over the frames within the velocity
    limit."""

    peak_speed: np.ndarray
    speed_ratio: np.ndarray
    peak_torque: np.ndarray
    torque_ratio: np.ndarray

    def worst(self) -> tuple[str, float, str, float]:
        """(joint, speed ratio, joint, torque ratio) of the most demanding joints."""
        i, j = int(np.argmax(self.speed_ratio)), int(np.argmax(self.torque_ratio))
        return (
            SPEC.joint_names[i],
            float(self.speed_ratio[i]),
            SPEC.joint_names[j],
            float(self.torque_ratio[j]),
        )

    def line(self) -> str:
        """The worst joint speed and torque demands (:meth:`worst`) as one line, in % of the
        limits."""
        js, s, jt, t = self.worst()
        torque = f"{t:.0%} of" if t < 10.0 else "over 10 times"
        return (
            f"peak joint speed {s:.0%} of the limit ({js}), "
            f"peak torque {torque} the limit at its speed ({jt})"
        )

    def over(self, fraction: float = 1.0) -> list[str]:
        """Joints whose speed or torque demand exceeds ``fraction`` of the limit."""
        bad = (self.speed_ratio > fraction) | (self.torque_ratio > fraction)
        return [SPEC.joint_names[i] for i in np.flatnonzero(bad)]

    def failures(self) -> list[str]:
        """A sentence naming the joints the servos cannot follow, or nothing (as
        :meth:`policies.gait.quality.PlanReport.failures`)."""
        over = self.over(1.0)
        if not over:
            return []
        return [
            f"the servos cannot follow {', '.join(over)} (speed or torque beyond the servo model's "
            f"limit; {self.line()})"
        ]


def servo_demands(model: mujoco.MjModel, reference: ReferenceMotion) -> ServoDemands:
    """The servo demands of ``reference`` on the humanoid scene ``model`` (module docstring)."""
    model = copy.copy(model)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    data = mujoco.MjData(model)
    dt = 1.0 / reference.fps
    qpos = np.stack([start_qpos(model, reference, k) for k in range(reference.num_frames)])
    frames = len(qpos)
    qvel = np.zeros((frames, model.nv))
    for k in range(frames - 1):
        mujoco.mj_differentiatePos(model, qvel[k], dt, qpos[k], qpos[k + 1])
    qvel[-1] = qvel[-2]
    qacc = np.gradient(qvel, dt, axis=0)
    vadr = joint_addresses(model, SPEC.joint_names).dof
    sites = [model.site(s).id for s in SOLE_SITES.values()]
    data.qpos[:] = qpos[0]
    mujoco.mj_kinematics(model, data)
    ground = min(data.site_xpos[s][2] for s in sites)
    torque = np.zeros((frames, len(vadr)))
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for k in range(frames):
        data.qpos[:], data.qvel[:], data.qacc[:] = qpos[k], qvel[k], qacc[k]
        mujoco.mj_inverse(model, data)
        tau = data.qfrc_inverse.copy()
        jac = []
        for s in sites:
            if data.site_xpos[s][2] - ground <= CONTACT_HEIGHT:
                mujoco.mj_jacSite(model, data, jacp, jacr, s)
                jac.append(np.vstack([jacp, jacr]))
        if jac:
            j = np.vstack(jac)  # (6 * feet, nv)
            wrench, *_ = np.linalg.lstsq(j[:, :6].T, tau[:6], rcond=None)
            tau = tau - j.T @ wrench
        torque[k] = tau[vadr]
    speed = np.abs(qvel[:, vadr])
    drives = [j.drive for j in SPEC.joints]
    peak = np.array([d.peak_effort for d in drives])
    w_max = np.array([d.velocity_limit for d in drives])
    with_motion = np.sign(torque) == np.sign(qvel[:, vadr])
    within = speed < w_max  # beyond the velocity limit the speed ratio already says it all
    available = np.where(with_motion, peak * (1.0 - np.minimum(speed / w_max, 1.0)), peak)
    ratio = np.where(within, np.abs(torque) / np.maximum(available, 1e-9), 0.0)
    return ServoDemands(
        peak_speed=speed.max(axis=0),
        speed_ratio=(speed / w_max).max(axis=0),
        peak_torque=np.abs(torque).max(axis=0),
        torque_ratio=ratio.max(axis=0),
    )
