"""The grasp diffusion policy on lerobot's ``PreTrainedPolicy`` (``save_pretrained`` /
``from_pretrained``, ``lerobot-train``). Normalisation is done by the processors
(:mod:`policies.grasp_policy.processor_handroid_grasp`), so batches arrive here with
``observation.state`` and ``action`` in ``[-1, 1]`` and the cloud in the base frame (m).
``select_action`` executes chunks by receding horizon (lerobot's convention); temporal
ensembling lives in :mod:`policies.grasp_policy.controller`.
"""

from __future__ import annotations

from collections import deque

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.policies.utils import populate_queues
from torch import Tensor

from handroid_data.feature_keys import ACTION, POINT_CLOUD, STATE
from handroid_data.lerobot_compat import LeRobotDataset  # noqa: F401  (lerobot, imported quietly)
from policies.grasp_policy.augment import resample_cloud
from policies.grasp_policy.configuration_handroid_grasp import POLICY_TYPE, HandroidGraspDiffusionConfig
from policies.grasp_policy.diffusion import GraspDiffusion


class HandroidGraspDiffusionPolicy(PreTrainedPolicy):
    """PointNet++ / PointNet + proprio MLP conditioning a FiLM 1-D U-Net; DDPM / DDIM."""

    config_class = HandroidGraspDiffusionConfig
    name = POLICY_TYPE

    def __init__(self, config: HandroidGraspDiffusionConfig, **kwargs: object):
        super().__init__(config)
        config.validate_features()
        self.config = config
        state_dim = config.input_features[STATE].shape[0]
        action_dim = config.output_features[ACTION].shape[0]
        core = config.core_config(state_dim, action_dim)
        core.n_points = config.input_features[POINT_CLOUD].shape[0]
        self.diffusion = GraspDiffusion(core)
        self.reset()

    def get_optim_params(self) -> dict:
        """The policy's parameters, for lerobot's optimizer."""
        return self.parameters()

    def reset(self) -> None:
        """Clear the observation history and the action queue (call at an episode's start)."""
        self._queues = {
            STATE: deque(maxlen=self.config.n_obs_steps),
            POINT_CLOUD: deque(maxlen=self.config.n_obs_steps),
            ACTION: deque(maxlen=self.config.n_action_steps),
        }

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict | None]:
        """Training loss: ``observation.state (B, n_obs, S)``, ``observation.point_cloud (B, n_obs,
        N, 3)``, ``action (B, horizon, A)``, ``action_is_pad (B, horizon)``; normalised."""
        cloud = batch[POINT_CLOUD]
        if self.training and self.config.cloud_jitter > 0.0:
            cloud = resample_cloud({POINT_CLOUD: cloud}, self.config.cloud_jitter, None)[POINT_CLOUD]
        loss = self.diffusion.loss(batch[STATE], cloud[:, -1], batch[ACTION], batch.get(f"{ACTION}_is_pad"))
        return loss, {"loss": float(loss.detach())}

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: object) -> Tensor:
        """Normalised actions ``(B, n_action_steps, A)`` from the current step on. Uses the
        observation queues when ``select_action`` has filled them, else the batch (which then
        carries the ``n_obs`` history: ``(B, n_obs, ...)``)."""
        generator = kwargs.get("generator")
        if len(self._queues[STATE]) > 0:
            states = torch.stack(list(self._queues[STATE]), dim=1)
            cloud = self._queues[POINT_CLOUD][-1]
        else:
            states, cloud = batch[STATE], batch[POINT_CLOUD]
            cloud = cloud[:, -1] if cloud.ndim == 4 else cloud
        actions = self.diffusion.sample(states, cloud, generator)  # type: ignore[arg-type]
        start = self.config.n_obs_steps - 1
        return actions[:, start : start + self.config.n_action_steps]

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: object) -> Tensor:
        """One normalised action ``(B, A)`` for this step (``observation.state (B, S)``,
        ``observation.point_cloud (B, N, 3)``); a new chunk every ``n_action_steps`` steps."""
        batch = {k: v for k, v in batch.items() if k != ACTION}
        if batch[POINT_CLOUD].ndim == 2:  # lerobot's AddBatchDimension step batches 1-D states only
            batch[POINT_CLOUD] = batch[POINT_CLOUD][None]
        self._queues = populate_queues(self._queues, batch)
        if len(self._queues[ACTION]) == 0:
            self._queues[ACTION].extend(self.predict_action_chunk(batch, **kwargs).transpose(0, 1))
        return self._queues[ACTION].popleft()
