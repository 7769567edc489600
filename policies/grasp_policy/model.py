"""The Handroid-native grasp policy: normaliser + diffusion core, saved as one folder.

A checkpoint folder holds ``config.json`` (:class:`GraspPolicyConfig`) and
``model.safetensors`` (the EMA weights, normaliser statistics included). Inputs are raw:
states in rad / m (arm 7 then Handroid 27), clouds in the arm base frame (m).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from handroid_data.atomic_file import atomic_output
from handroid_data.errors import HandroidError
from policies.grasp_policy.config import GraspPolicyConfig
from policies.grasp_policy.diffusion import GraspDiffusion
from policies.grasp_policy.normalizer import ACTION, STATE, MinMaxNormalizer

CLOUD = "observation.point_cloud"
CONFIG_FILE, WEIGHTS_FILE = "config.json", "model.safetensors"


class CheckpointError(HandroidError):
    """Raised for a folder that is not a grasp-policy checkpoint."""


class GraspPolicyModel(nn.Module):
    """Raw observations in, raw joint-target chunks out."""

    def __init__(self, cfg: GraspPolicyConfig):
        super().__init__()
        self.cfg = cfg
        self.normalizer = MinMaxNormalizer(cfg.state_dim, cfg.action_dim)
        self.diffusion = GraspDiffusion(cfg)

    def batch_loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        """Training loss on a :class:`WindowDataset` batch (``action_offset = 1 - n_obs``):
        ``observation.state (B, n_obs, S)``, ``observation.point_cloud (B, n_obs, N, 3)``,
        ``action (B, horizon, A)``, ``action_is_pad (B, horizon)``."""
        states = self.normalizer.normalize_state(batch[STATE].float())
        actions = self.normalizer.normalize_action(self.action_target(batch[STATE], batch[ACTION]))
        cloud = batch[CLOUD][:, -1].float()
        return self.diffusion.loss(states, cloud, actions, batch.get(f"{ACTION}_is_pad"), generator)

    def action_target(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """What the network models for raw ``actions (B, T, A)`` given raw ``states (B, n_obs,
        S)``: the actions themselves, or with ``relative_actions`` their offsets from the
        current (last) state."""
        actions = actions.float()
        return actions - states[:, -1:, :].float() if self.cfg.relative_actions else actions

    @torch.no_grad()
    def predict_chunk(
        self, states: torch.Tensor, cloud: torch.Tensor, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """``states (B, n_obs, S)`` raw, ``cloud (B, N, 3)`` -> the ``n_action`` joint targets from
        the current frame on, ``(B, n_action, A)`` (rad / m)."""
        actions = self.diffusion.sample(
            self.normalizer.normalize_state(states.float()), cloud.float(), generator
        )
        start = self.cfg.n_obs - 1
        chunk = self.normalizer.unnormalize_action(actions[:, start : start + self.cfg.n_action])
        return chunk + states[:, -1:, :].float() if self.cfg.relative_actions else chunk

    def save(self, folder: Path, extra: dict[str, Any] | None = None) -> None:
        """Write ``config.json`` and ``model.safetensors`` into ``folder`` (each atomically)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        tensors = {k: v.detach().contiguous().clone() for k, v in self.state_dict().items()}
        tmp = folder / f".{WEIGHTS_FILE}.tmp"
        save_file(tensors, str(tmp))
        tmp.replace(folder / WEIGHTS_FILE)
        with atomic_output(folder / CONFIG_FILE, "w") as f:
            json.dump({**self.cfg.to_dict(), "extra": {**self.cfg.extra, **(extra or {})}}, f, indent=2)

    @classmethod
    def load(cls, folder: Path) -> GraspPolicyModel:
        """The model saved in ``folder`` by :meth:`save`, in eval mode."""
        folder = Path(folder)
        for name in (CONFIG_FILE, WEIGHTS_FILE):
            if not (folder / name).is_file():
                raise CheckpointError(f"{folder}: expected a grasp-policy checkpoint with {name}, not found")
        cfg = GraspPolicyConfig.from_dict(json.loads((folder / CONFIG_FILE).read_text()))
        model = cls(cfg)
        model.load_state_dict(load_file(str(folder / WEIGHTS_FILE)))
        return model.eval()
