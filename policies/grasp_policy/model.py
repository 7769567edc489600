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
from policies.grasp_policy.config import GraspConfigError, GraspPolicyConfig
from policies.grasp_policy.diffusion import GraspDiffusion
from policies.grasp_policy.flange_space import ARM_DOF
from policies.grasp_policy.normalizer import ACTION, STATE, MinMaxNormalizer

CLOUD = "observation.point_cloud"
FLANGE_STATE, FLANGE_ACTION = "observation.flange", "action.flange"  # derived: flange_space
CONFIG_FILE, WEIGHTS_FILE = "config.json", "model.safetensors"


class CheckpointError(HandroidError):
    """Raised for a folder that is not a grasp-policy checkpoint."""


class GraspPolicyModel(nn.Module):
    """Raw observations in, raw joint-target chunks out."""

    def __init__(self, cfg: GraspPolicyConfig):
        super().__init__()
        self.cfg = cfg
        self.normalizer = MinMaxNormalizer(cfg.net_state_dim, cfg.net_action_dim)
        self.diffusion = GraspDiffusion(cfg)

    def network_state(
        self, states: torch.Tensor, centre: torch.Tensor, flange: torch.Tensor | None
    ) -> torch.Tensor:
        """The network's raw proprioceptive input ``(B, n_obs, net_state_dim)`` from raw ``states
        (B, n_obs, S)``; in flange space followed by the measured ``flange (B, n_obs, 9)`` pose,
        its position taken relative to the cloud ``centre (B, 3)`` (m)."""
        states = states.float()
        if self.cfg.action_space == "joint":
            return states
        flange = _required(flange, "flange poses (B, n_obs, 9)").float()
        pos = flange[..., :3] - centre[:, None, :]
        return torch.cat([states, pos, flange[..., 3:]], dim=-1)

    def network_action(
        self, actions: torch.Tensor, centre: torch.Tensor, targets: torch.Tensor | None
    ) -> torch.Tensor:
        """What the network models for raw ``actions (B, T, A)``: the actions, or in flange space
        the commanded flange ``targets (B, T, 9)`` (position relative to the cloud ``centre (B,
        3)`` of the current frame, rotation absolute) and the Handroid targets.

        (Flange targets relative to the measured flange pose instead fit the training windows
        better open-loop, 6 mm against 10 mm median, but scored 15 % against 70 % on 20
        held-out poses: their errors accumulate in closed loop.)"""
        actions = actions.float()
        if self.cfg.action_space == "joint":
            return actions
        targets = _required(targets, "flange targets (B, T, 9)").float()
        pos = targets[..., :3] - centre[:, None, :]
        return torch.cat([pos, targets[..., 3:], actions[..., ARM_DOF:]], dim=-1)

    def batch_loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        """Training loss on a :class:`WindowDataset` batch (``action_offset = 1 - n_obs``):
        ``observation.state (B, n_obs, S)``, ``observation.point_cloud (B, n_obs, N, 3)``,
        ``action (B, horizon, A)``, ``action_is_pad (B, horizon)``; in flange space also
        ``observation.flange (B, n_obs, 9)`` and ``action.flange (B, horizon, 9)``."""
        cloud = batch[CLOUD][:, -1].float()
        centre = cloud.mean(dim=1)
        states = self.network_state(batch[STATE], centre, batch.get(FLANGE_STATE))
        actions = self.network_action(batch[ACTION], centre, batch.get(FLANGE_ACTION))
        return self.diffusion.loss(
            self.normalizer.normalize_state(states),
            cloud,
            self.normalizer.normalize_action(actions),
            batch.get(f"{ACTION}_is_pad"),
            generator,
        )

    @torch.no_grad()
    def predict_chunk(
        self,
        states: torch.Tensor,
        cloud: torch.Tensor,
        generator: torch.Generator | None = None,
        flange: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """``states (B, n_obs, S)`` raw, ``cloud (B, N, 3)`` (and in flange space the measured
        ``flange (B, n_obs, 9)``) -> the ``n_action`` targets from the current frame on, ``(B,
        n_action, net_action_dim)``: joint targets (rad / m), or in flange space flange poses in
        the base frame (m) followed by the Handroid targets."""
        cloud = cloud.float()
        centre = cloud.mean(dim=1)
        net_states = self.normalizer.normalize_state(self.network_state(states, centre, flange))
        actions = self.diffusion.sample(net_states, cloud, generator)
        start = self.cfg.n_obs - 1
        chunk = self.normalizer.unnormalize_action(actions[:, start : start + self.cfg.n_action])
        if self.cfg.action_space == "flange":
            chunk = torch.cat([chunk[..., :3] + centre[:, None, :], chunk[..., 3:]], dim=-1)
        return chunk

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


def _required(value: torch.Tensor | None, what: str) -> torch.Tensor:
    if value is None:
        raise GraspConfigError(f"action_space 'flange': expected {what}, got none")
    return value
