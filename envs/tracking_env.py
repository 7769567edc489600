"""The batched reference-tracking environment, as an rsl-rl ``VecEnv``.

N humanoids follow one reference motion at the control rate (50 Hz), with the mechanics of
:class:`envs.humanoid_vec_env.HumanoidVecEnv`: the actions (N, A), one per controlled joint,
become servo targets (:func:`envs.tracking_task.joint_targets`), and rewards, terminations and
observations are computed as arrays over all N (:mod:`envs.tracking_task`). Episodes start at
random frames of the reference (reference-state initialisation) with freshly drawn physics, and
end when the reference does (a time-out) or on a failure condition (a termination).

Observation groups (a ``TensorDict``): ``"policy"`` what the robot measures and the
reference (:func:`envs.tracking_task.actor_observation`), ``"critic"`` that plus the
privileged state (:func:`envs.tracking_task.privileged_observation`).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from envs.humanoid_vec_env import HumanoidVecEnv
from envs.tracking_task import (
    HISTORY,
    BodyState,
    TrackingConfig,
    TrackingReference,
    actor_observation,
    joint_targets,
    privileged_observation,
    reanchor_on,
    reward_terms,
    terminations,
    tracking_errors,
)
from handroid_data.reference_motion import ReferenceMotion
from handroid_data.rotations import quat_apply_inverse


class TrackingEnv(HumanoidVecEnv):
    """``num_envs`` humanoids tracking ``reference`` (see the module docstring).

    Args:
        reference: The motion to track (frame rate = ``cfg.control_hz``).
        num_envs: N.
        cfg: The task configuration (paper defaults).
        seed: Seed of every random draw (starts, physics, latencies, pushes).
        nthread: Simulation threads (0: all CPUs).
    """

    def __init__(
        self,
        reference: ReferenceMotion,
        num_envs: int,
        cfg: TrackingConfig | None = None,
        seed: int = 0,
        nthread: int = 0,
    ) -> None:
        task = cfg or TrackingConfig()
        self.ref = TrackingReference(reference, task.control_hz)
        super().__init__(
            task,
            num_envs,
            len(task.controlled),
            self.ref.num_frames - 1,
            self.ref.body_names,
            HISTORY,
            seed,
            nthread,
        )
        self._start_qpos, self._start_qvel = self.ref.start_states(self.sim.model)
        self.frame = np.zeros(num_envs, dtype=int)
        self._begin()

    # --- the task (HumanoidVecEnv's hooks) ------------------------------------------------

    def _advance(self) -> None:
        self.frame = np.minimum(self.frame + 1, self.ref.num_frames - 1)

    def _joint_targets(self, action: np.ndarray) -> np.ndarray:
        return joint_targets(self.task, self.ref, self.frame, action)

    def _measure(self) -> BodyState:
        pos, quat = self.sim.body_pose()
        lin, ang = self.sim.body_velocity()
        return BodyState(pos, quat, lin, ang)

    def _evaluate(self, body: BodyState):
        ref, sim = self.ref, self.sim
        anchored = reanchor_on(ref, self.frame, body)
        errors = tracking_errors(ref, self.frame, body, anchored)
        terms = reward_terms(
            self.task.rewards,
            errors,
            self.action,
            self.previous_action,
            sim.joint_pos,
            sim.self_contact,
            self.task.controlled_joints,
        )
        failed = terminations(self.task.terminations, ref, self.frame, body, anchored)
        return terms, errors, failed, self.frame >= ref.num_frames - 1

    def _observe(self, body: BodyState) -> TensorDict:
        sim, ref = self.sim, self.ref
        actor = actor_observation(
            ref, self.frame, sim.imu_quat, sim.imu_gyro, self.q_hist, self.qd_hist, self.a_hist
        )
        torso = ref.body_names.index(sim.model.body(sim.root_body).name)
        tq = body.quat[:, torso]
        critic = privileged_observation(
            ref,
            self.frame,
            body,
            quat_apply_inverse(tq, body.lin_vel[:, torso]),
            quat_apply_inverse(tq, body.ang_vel[:, torso]),
        )
        return TensorDict(
            {
                "policy": torch.from_numpy(actor),
                "critic": torch.from_numpy(np.concatenate([actor, critic], -1)),
            },
            batch_size=[self.num_envs],
        )

    def _start(self, ids: np.ndarray) -> np.ndarray:
        """Reference-state initialisation: each robot at a random frame of the reference."""
        frame = self.rng.integers(0, self.ref.num_frames - 1, size=len(ids))
        self.frame[ids] = frame
        targets = self.ref.joint_pos[frame]
        self.sim.set_state(ids, self._start_qpos[frame], self._start_qvel[frame], targets)
        return targets
