"""The batched reference-tracking environment, as an rsl-rl ``VecEnv``.

N humanoids (:class:`envs.humanoid_batch.HumanoidBatch`) follow one reference motion at the
control rate (50 Hz). Each step: the actions (N, A), one per controlled joint, become servo targets
(:func:`envs.tracking_task.joint_targets`), the batch runs one control period in C threads
(with each robot's action latency), and rewards, terminations and observations are computed
as arrays over all N (:mod:`envs.tracking_task`). Episodes start at random frames of the
reference (reference-state initialisation) with freshly drawn physics, and end when the
reference does (a time-out) or on a failure condition (a termination).

Observation groups (a ``TensorDict``): ``"policy"`` what the robot measures and the
reference (:func:`envs.tracking_task.actor_observation`), ``"critic"`` that plus the
privileged state (:func:`envs.tracking_task.privileged_observation`).
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from envs.humanoid_batch import HumanoidBatch
from envs.tracking_task import (
    HISTORY,
    OBSERVED,
    BodyState,
    TrackingConfig,
    TrackingReference,
    actor_observation,
    joint_targets,
    latency_steps,
    privileged_observation,
    reanchor_on,
    reward_terms,
    terminations,
    tracking_errors,
)
from handroid_data.reference_motion import ReferenceMotion
from handroid_data.rotations import quat_apply_inverse


class TrackingEnv(VecEnv):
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
        self.task = cfg or TrackingConfig()
        self.cfg = asdict(self.task)
        self.ref = TrackingReference(reference, self.task.control_hz)
        self.sim = HumanoidBatch(
            num_envs, 1.0 / self.task.control_hz, nthread, self.ref.body_names, self.task.physics_dt
        )
        self.num_envs = num_envs
        self.num_actions = len(self.task.controlled)
        self.max_episode_length = self.ref.num_frames - 1
        self.device = "cpu"
        self.dt = 1.0 / self.task.control_hz
        self.rng = np.random.default_rng(seed)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self._start_qpos, self._start_qvel = self.ref.start_states(self.sim.model)
        n, nj = num_envs, len(OBSERVED)
        self.frame = np.zeros(n, dtype=int)
        self.action = np.zeros((n, self.num_actions))
        self.previous_action = np.zeros((n, self.num_actions))
        self.targets = np.zeros((n, 27))
        self.q_hist = np.zeros((n, HISTORY, nj))
        self.qd_hist = np.zeros((n, HISTORY, nj))
        self.a_hist = np.zeros((n, HISTORY, self.num_actions))
        self.latency = np.zeros(n, dtype=int)
        self.next_push = np.zeros(n)
        self.episode_return = np.zeros(n)
        self._stats: dict[str, list[float]] = {"return": [], "length": [], "terminated": []}
        self._log_sums: dict[str, float] = {}
        self._log_count = 0
        self._reset(np.arange(n))
        self._obs = self._observe(self._body_state())

    # --- rsl-rl VecEnv -----------------------------------------------------------------

    def get_observations(self) -> TensorDict:
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Apply ``actions`` (N, A: one per controlled joint) for one control period.

        Returns ``(obs, rewards (N,), dones (N,), extras)``; ``extras["time_outs"]`` (N,) marks
        episodes that ended with the reference, ``extras["log"]`` the mean of every reward
        term and termination over this step.
        """
        sim, ref = self.sim, self.ref
        action = actions.detach().cpu().numpy().astype(np.float64)  # targets are clipped to the limits
        self.previous_action, self.action = self.action, action
        self.frame = np.minimum(self.frame + 1, ref.num_frames - 1)
        previous = self.targets
        self.targets = joint_targets(self.task, ref, self.frame, action)
        self._push()
        sim.step(previous, self.targets, self.latency)
        body = self._body_state()
        anchored = reanchor_on(ref, self.frame, body)
        errors = tracking_errors(ref, self.frame, body, anchored)
        terms = reward_terms(
            self.task.rewards,
            errors,
            action,
            self.previous_action,
            sim.joint_pos,
            sim.self_contact,
            self.task.controlled_joints,
        )
        reward = self.dt * sum(terms.values())
        failed = terminations(self.task.terminations, ref, self.frame, body, anchored)
        terminated = np.any(np.stack(list(failed.values())), axis=0)
        time_out = (self.frame >= ref.num_frames - 1) & ~terminated
        done = terminated | time_out
        self._record_history()
        self.episode_return += reward
        self.episode_length_buf += 1
        log = {f"/reward/{k}": float(np.mean(v)) for k, v in terms.items()}
        log.update({f"/error/{k}": float(np.mean(v)) for k, v in errors.items()})
        log.update({f"/termination/{k}": float(np.mean(v)) for k, v in failed.items()})
        log["/termination/time_out"] = float(np.mean(time_out))
        for key, value in log.items():
            self._log_sums[key] = self._log_sums.get(key, 0.0) + value
        self._log_count += 1
        ids = np.flatnonzero(done)
        if len(ids):
            self._stats["return"].extend(self.episode_return[ids].tolist())
            self._stats["length"].extend((self.episode_length_buf[torch.from_numpy(ids)] * self.dt).tolist())
            self._stats["terminated"].extend(terminated[ids].astype(float).tolist())
            self._reset(ids)
            body = self._body_state()  # the reset robots moved
        self._obs = self._observe(body)
        extras = {"time_outs": torch.from_numpy(time_out), "log": log}
        return (
            self._obs,
            torch.from_numpy(reward.astype(np.float32)),
            torch.from_numpy(done),
            extras,
        )

    def pop_statistics(self) -> dict[str, float]:
        """Means since the last call: of every ``extras["log"]`` entry over the steps, and over
        the episodes that ended, their return, length (s) and the fraction that ended in a
        termination (``fall_rate``); ``episodes`` counts them."""
        out = {k: v / max(self._log_count, 1) for k, v in self._log_sums.items()}
        s = self._stats
        out["episodes"] = float(len(s["return"]))
        if s["return"]:
            out["episode_return"] = float(np.mean(s["return"]))
            out["episode_length_s"] = float(np.mean(s["length"]))
            out["fall_rate"] = float(np.mean(s["terminated"]))
        self._stats = {k: [] for k in s}
        self._log_sums, self._log_count = {}, 0
        return out

    # --- internals ---------------------------------------------------------------------

    def _body_state(self) -> BodyState:
        pos, quat = self.sim.body_pose()
        lin, ang = self.sim.body_velocity()
        return BodyState(pos, quat, lin, ang)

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

    def _record_history(self, ids: np.ndarray | None = None) -> None:
        """Push the current joint state and action into the histories (newest first); with
        ``ids``, fill those robots' whole histories with the current values instead."""
        q = self.sim.joint_pos[:, OBSERVED]
        qd = self.sim.joint_vel[:, OBSERVED]
        if ids is None:
            for hist, new in ((self.q_hist, q), (self.qd_hist, qd), (self.a_hist, self.action)):
                hist[:, 1:] = hist[:, :-1]
                hist[:, 0] = new
        else:
            self.q_hist[ids] = q[ids, None]
            self.qd_hist[ids] = qd[ids, None]
            self.a_hist[ids] = 0.0

    def _reset(self, ids: np.ndarray) -> None:
        """New episodes for ``ids``: a random start frame, fresh physics, latency and pushes."""
        rng, r, n = self.rng, self.task.randomization, len(ids)
        frame = rng.integers(0, self.ref.num_frames - 1, size=n)
        self.frame[ids] = frame
        nbody = self.sim.model.nbody
        self.sim.set_physics(
            ids,
            rng.uniform(*r.friction, size=n),
            rng.uniform(*r.mass_scale, size=(n, nbody)),
            rng.uniform(*r.gain_scale, size=(n, 27)),
            rng.uniform(*r.torque_scale, size=(n, 27)),
        )
        self.latency[ids] = latency_steps(rng.uniform(*r.latency, size=n), self.sim.model.opt.timestep)
        self.next_push[ids] = rng.uniform(*r.push_interval, size=n)
        self.targets[ids] = self.ref.joint_pos[frame]
        self.sim.set_state(ids, self._start_qpos[frame], self._start_qvel[frame], self.targets[ids])
        self.action[ids] = 0.0
        self.previous_action[ids] = 0.0
        self._record_history(ids)
        self.episode_length_buf[torch.from_numpy(ids)] = 0
        self.episode_return[ids] = 0.0

    def _push(self) -> None:
        """Kick the torsos whose push is due: a random horizontal velocity change."""
        r = self.task.randomization
        self.next_push -= self.dt
        due = np.flatnonzero(self.next_push <= 0.0)
        if len(due) == 0:
            return
        self.next_push[due] = self.rng.uniform(*r.push_interval, size=len(due))
        if r.push_velocity > 0.0:
            kick = self.rng.uniform(-r.push_velocity, r.push_velocity, size=(len(due), 2))
            v = self.sim.root_vadr
            self.sim.qvel[due, v : v + 2] += kick
