"""The batched velocity-control environment, as an rsl-rl ``VecEnv``.

N humanoids follow velocity commands (:mod:`envs.velocity_task`) at the control rate, with the
mechanics of :class:`envs.humanoid_vec_env.HumanoidVecEnv`. Episodes start standing at the
scene's ``home`` pose with a fresh command; commands are redrawn during the episode.

Observation groups (a ``TensorDict``):

* ``"policy"``, what the robot measures (the paper's actor): the command (3), joint positions
  relative to the default pose (25), joint velocities (25, rad/s), the previous action (one per
  controlled joint) and,
  with ``actor_imu``, the torso IMU's angular velocity (3, rad/s) and projected gravity (3),
  and with a gait clock its sine and cosine (2);
* ``"critic"``: that plus the privileged state: the torso's linear and angular velocity (torso
  frame), projected gravity, and per foot its height above standing (m), flight time (s),
  contact state and normal contact force (in robot weights).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from envs.humanoid_batch import FEET
from envs.humanoid_vec_env import HumanoidVecEnv
from envs.tracking_task import projected_gravity
from envs.velocity_task import (
    DEFAULT_POSE,
    FeetState,
    VelocityConfig,
    actor_observation,
    gait_phase,
    heading_velocity,
    joint_targets,
    reward_terms,
    sample_commands,
    swing_progress,
    tilt,
)
from handroid_data.rotations import quat_apply_inverse


class VelocityEnv(HumanoidVecEnv):
    """``num_envs`` humanoids under velocity commands (see the module docstring).

    Args:
        num_envs: N.
        cfg: The task configuration (paper defaults).
        seed: Seed of every random draw (commands, physics, latencies, pushes).
        nthread: Simulation threads (0: all CPUs).
    """

    def __init__(
        self, num_envs: int, cfg: VelocityConfig | None = None, seed: int = 0, nthread: int = 0
    ) -> None:
        task = cfg or VelocityConfig()
        super().__init__(
            task,
            num_envs,
            len(task.controlled),
            int(round(task.episode_s * task.control_hz)),
            ("handroid_torso", *FEET),
            1,
            seed,
            nthread,
        )
        m = self.sim.model
        self.weight = float(m.body_subtreemass[self.sim.root_body] * -m.opt.gravity[2])
        self.command = np.zeros((num_envs, 3))
        self.next_command = np.zeros(num_envs)
        self.air_time = np.zeros((num_envs, 2))
        self.was_in_contact = np.ones((num_envs, 2), bool)
        self._home = m.key("home")
        self._stand_height: np.ndarray | None = None
        self._begin()

    # --- the task (HumanoidVecEnv's hooks) ------------------------------------------------

    def _advance(self) -> None:
        self.next_command -= self.dt
        due = np.flatnonzero(self.next_command <= 0.0)
        if len(due):
            self._draw_commands(due)

    def _joint_targets(self, action: np.ndarray) -> np.ndarray:
        return joint_targets(self.task, action)

    def _measure(self) -> dict[str, np.ndarray]:
        sim = self.sim
        pos, quat = sim.body_pose()
        lin, ang = sim.body_velocity()
        torso_quat = quat[:, 0]
        if self._stand_height is None:
            self._stand_height = pos[0, 1:, 2].copy()  # feet at the home pose, before any step
        return {
            "torso_quat": torso_quat,
            "gravity": projected_gravity(torso_quat),
            "torso_lin_vel": quat_apply_inverse(torso_quat, lin[:, 0]),
            "torso_ang_vel": quat_apply_inverse(torso_quat, ang[:, 0]),
            "yaw_rate": ang[:, 0, 2],
            "com_vel": heading_velocity(torso_quat, sim.com_velocity),
            "contact": sim.foot_contacts > 0,
            "force": sim.foot_forces[..., 2],
            "height": pos[:, 1:, 2] - self._stand_height,
            "foot_speed": np.linalg.norm(lin[:, 1:, :2], axis=-1),
        }

    def _evaluate(self, s: dict[str, np.ndarray]):
        contact = s["contact"]
        touchdown = contact & ~self.was_in_contact
        landed = np.where(touchdown, self.air_time + self.dt, 0.0)
        self.air_time = np.where(contact, 0.0, self.air_time + self.dt)
        self.was_in_contact = contact
        feet = FeetState(contact, s["force"], s["height"], s["foot_speed"], self.air_time)
        progress = None
        if self.task.gait_period is not None:
            moving = np.linalg.norm(self.command, axis=-1) > 1e-6
            phase = gait_phase(self.task, self.episode_length_buf.numpy())
            progress = swing_progress(self.task, phase, moving)
        terms = reward_terms(
            self.task.rewards,
            self.command,
            s["com_vel"],
            s["yaw_rate"],
            s["gravity"],
            s["torso_ang_vel"],
            self.sim.joint_pos,
            self.action,
            self.previous_action,
            feet,
            touchdown,
            landed,
            self.weight,
            self.sim.self_contact,
            progress,
            self.task.controlled_joints,
        )
        figures = {
            "lin_vel": np.linalg.norm(s["com_vel"][:, :2] - self.command[:, :2], axis=-1),
            "yaw_rate": np.abs(s["yaw_rate"] - self.command[:, 2]),
        }
        failed = {"tilt": tilt(s["gravity"]) > np.radians(self.task.max_tilt_deg)}
        if self.task.rewards.termination:
            terms["termination"] = self.task.rewards.termination / self.dt * failed["tilt"]
        time_out = (self.episode_length_buf.numpy() + 1) >= self.max_episode_length
        return terms, figures, failed, time_out

    def _observe(self, s: dict[str, np.ndarray]) -> TensorDict:
        sim = self.sim
        actor = actor_observation(
            self.task,
            self.command,
            sim.joint_pos,
            sim.joint_vel,
            self.action,
            sim.imu_gyro,
            sim.imu_quat,
            self.episode_length_buf.numpy(),
        )
        privileged = np.concatenate(
            [
                s["torso_lin_vel"],
                s["torso_ang_vel"],
                s["gravity"],
                s["height"],
                self.air_time,
                s["contact"].astype(float),
                s["force"] / self.weight,
            ],
            axis=-1,
        ).astype(np.float32)
        return TensorDict(
            {
                "policy": torch.from_numpy(actor),
                "critic": torch.from_numpy(np.concatenate([actor, privileged], -1)),
            },
            batch_size=[self.num_envs],
        )

    def _start(self, ids: np.ndarray) -> np.ndarray:
        """Standing at the home pose (the default joints), with a fresh command."""
        n = len(ids)
        qpos = np.broadcast_to(self._home.qpos, (n, self.sim.model.nq)).copy()
        qpos[:, self.sim.qadr] = DEFAULT_POSE
        targets = np.broadcast_to(DEFAULT_POSE, (n, 27)).copy()
        self.sim.set_state(ids, qpos, np.zeros((n, self.sim.model.nv)), targets)
        self._draw_commands(ids)
        self.air_time[ids] = 0.0
        self.was_in_contact[ids] = True
        return targets

    def _draw_commands(self, ids: np.ndarray) -> None:
        c = self.task.commands
        self.command[ids] = sample_commands(self.rng, c, len(ids))
        self.next_command[ids] = self.rng.uniform(*c.interval, size=len(ids))
