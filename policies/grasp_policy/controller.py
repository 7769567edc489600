"""Deployment: a trained grasp policy as a step-by-step controller for ``Handroid/Grasp-v0``.

``act(obs)`` takes the env's observation dict (``state`` (34,) rad / m, ``point_cloud`` (512, 3)
base frame, m) and returns the joint targets (34,) for this control step. How chunks become
steps (temporal ensembling, the paper's, at every step or every ``replan_every`` steps; or
receding horizon) is a :class:`~policies.grasp_policy.deployment.Deployment`; ensembling uses
:class:`~policies.grasp_policy.ensembling.TemporalEnsembler`.

The proprioceptive history holds the last ``n_obs`` states; at the first step it is filled
with the first state, as the training windows are padded at an episode's start. A policy with
a clock input (``clock_frames``) reads the controller's step count since :meth:`reset` as the
frame index. A policy in the flange action space also reads ``ee_pose`` (7,), ensembles
flange-space chunks and turns the executed flange target into arm joint targets with IK
(:class:`FlangeIK`); its anchor (``flange_frame`` "start") is the first observation's cloud
centre.
"""

from __future__ import annotations

import warnings
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from handroid_data.errors import HandroidError
from policies.grasp_policy.deployment import PAPER_DEPLOYMENT, Deployment
from policies.grasp_policy.ensembling import TemporalEnsembler
from policies.grasp_policy.flange_space import ARM_DOF, FlangeIK, flange_features
from policies.grasp_policy.model import GraspPolicyModel

if TYPE_CHECKING:
    from envs.grasp_env import GraspObservation


class ObservationError(HandroidError):
    """Raised for an observation dict without the expected keys or shapes."""


class GraspController:
    """A policy with its observation history and chunk buffer; one instance per episode stream."""

    def __init__(self, model: GraspPolicyModel, deployment: Deployment = PAPER_DEPLOYMENT, seed: int = 0):
        cfg = model.cfg
        if deployment.replan_every > cfg.n_action:
            raise HandroidError(
                f"replan_every: expected at most the policy's n_action = {cfg.n_action}, "
                f"got {deployment.replan_every}"
            )
        self.model, self.deployment, self.seed = model.eval(), deployment, seed
        self.ensembler = TemporalEnsembler(cfg.n_action, cfg.net_action_dim, deployment.decay)
        self.ik = FlangeIK() if cfg.action_space == "flange" else None
        self.history: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=cfg.n_obs)
        self.queue: deque[np.ndarray] = deque()
        self.generator = torch.Generator()
        self.step = 0
        self.anchor: torch.Tensor | None = None  # (1, 3) m: the first cloud's centre (flange_frame)
        self.reset()

    def reset(self) -> None:
        """Forget the episode: history, chunks, step counter; reseed the sampling noise."""
        self.history.clear()
        self.queue.clear()
        self.ensembler.reset()
        self.generator.manual_seed(self.seed)
        self.step = 0
        self.anchor = None
        if self.ik is not None:
            self.ik.reset()

    def _check(self, obs: GraspObservation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """State (34,), cloud (N, 3) and flange features (9,) of a checked observation."""
        cfg = self.model.cfg
        expected = {"state": (cfg.state_dim,), "point_cloud": (cfg.n_points, 3)}
        if self.ik is not None:
            expected["ee_pose"] = (7,)
        out = []
        for key, shape in expected.items():
            if key not in obs:
                raise ObservationError(
                    f"observation: key {key!r}: expected an array of shape {shape}, missing"
                )
            value = np.asarray(obs[key], np.float32)
            if value.shape != shape:
                raise ObservationError(f"observation {key!r}: expected shape {shape}, got {value.shape}")
            out.append(value)
        flange = (
            flange_features(out[2]).astype(np.float32) if self.ik is not None else np.zeros(9, np.float32)
        )
        return out[0], out[1], flange

    def predict_chunk(self, cloud: np.ndarray) -> np.ndarray:
        """The chunk ``(n_action, net_action_dim)`` from the current history and ``cloud``."""
        states, flange, clock = (
            torch.from_numpy(np.stack(parts))[None] for parts in zip(*self.history, strict=True)
        )
        cloud = torch.from_numpy(cloud)[None]
        chunk = self.model.predict_chunk(states, cloud, self.generator, flange, clock, self.anchor)
        return chunk[0].numpy().astype(np.float64)

    def act(self, obs: GraspObservation) -> np.ndarray:
        """Joint targets ``(action_dim,)`` (rad / m) for this control step."""
        state, cloud, flange = self._check(obs)
        # the flange pose (9,) is zeros in the joint action space; the clock unread without clock_frames
        frame = (state, flange, np.array([self.step], np.float32))
        if not self.history:
            self.history.extend([frame] * self.history.maxlen)
            self.anchor = torch.from_numpy(cloud.mean(axis=0))[None]
            if self.ik is not None:
                self.ik.reset(state[:ARM_DOF])
        else:
            self.history.append(frame)
        if self.deployment.mode == "ensemble":
            if self.step % self.deployment.replan_every == 0:
                self.ensembler.add(self.step, self.predict_chunk(cloud))
            action = self.ensembler.action(self.step)
        else:
            if not self.queue:
                self.queue.extend(self.predict_chunk(cloud))
            action = self.queue.popleft()
        self.step += 1
        return action if self.ik is None else self.ik.joint_action(action)


def trace_for_deployment(model: GraspPolicyModel) -> GraspPolicyModel:
    """Replace the U-Net and the cloud encoder by TorchScript traces frozen for batch 1 (the
    U-Net about twice as fast on one CPU thread, the encoder a quarter; same arithmetic up to
    float rounding)."""
    cfg = model.cfg
    diffusion = model.diffusion
    cond_dim = diffusion.unet.down[0][0].film[1].in_features - cfg.step_embed_dim
    unet_args = (
        torch.zeros(1, cfg.horizon, cfg.net_action_dim),
        torch.zeros(1, dtype=torch.long),
        torch.zeros(1, cond_dim),
    )
    cloud_args = (torch.rand(1, cfg.n_points, 3),)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TorchScript's deprecation and tracer notes; shapes are fixed
        diffusion.unet = torch.jit.freeze(torch.jit.trace(diffusion.unet.eval(), unet_args))
        diffusion.cloud_encoder = torch.jit.freeze(
            torch.jit.trace(diffusion.cloud_encoder.eval(), cloud_args)
        )
    return model


def load_controller(
    path: str | Path, deployment: Deployment = PAPER_DEPLOYMENT, seed: int = 0, fast: bool = True
) -> GraspController:
    """The controller for the checkpoint folder ``path`` (``handroid train grasp --out``),
    deployed as ``deployment`` says (its ``ddim_steps`` override the checkpoint's)."""
    model = GraspPolicyModel.load(Path(path))
    if deployment.ddim_steps is not None:
        model.cfg.num_inference_steps = deployment.ddim_steps
    return GraspController(trace_for_deployment(model) if fast else model, deployment, seed)
