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
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from handroid_data.atomic_file import atomic_output
from handroid_data.errors import HandroidError
from handroid_data.feature_keys import ACTION, POINT_CLOUD, STATE
from policies.grasp_policy.augment import turn_about_base, turn_flange
from policies.grasp_policy.batch_keys import ANCHOR, CLOCK, FLANGE_ACTION, FLANGE_STATE, TASK
from policies.grasp_policy.config import GraspConfigError, GraspPolicyConfig
from policies.grasp_policy.diffusion import GraspDiffusion
from policies.grasp_policy.flange_space import ARM_DOF
from policies.grasp_policy.normalizer import MinMaxNormalizer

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

    def bearing(self, anchor: torch.Tensor | None) -> torch.Tensor | None:
        """With ``radial_frame``: the anchor's bearing ``(B,)`` rad about the base z axis
        (``atan2(y, x)``), the angle windows are turned back by; otherwise ``None``."""
        if not self.cfg.radial_frame:
            return None
        anchor = _required(anchor, "the anchor (B, 3)", "radial_frame").float()
        return torch.atan2(anchor[:, 1], anchor[:, 0])

    def radial(self, batch: dict[str, Any]) -> dict[str, Any]:
        """``batch`` in the radial frame (``radial_frame``; the batch itself without it): every
        window turned about the base z axis by minus its anchor's bearing."""
        angle = self.bearing(batch.get(ANCHOR))
        return batch if angle is None else turn_about_base(batch, -angle)

    def origin(self, centre: torch.Tensor, anchor: torch.Tensor | None) -> torch.Tensor:
        """The point ``(B, 3)`` (m, base frame) flange positions are taken relative to
        (``flange_frame``): the ``anchor`` (the cloud centre at the episode's first frame) or the
        current cloud ``centre``."""
        if not self.cfg.uses_anchor:
            return centre
        return _required(anchor, "the anchor (B, 3)", "flange_frame 'start'").float()

    def network_state(
        self,
        states: torch.Tensor,
        origin: torch.Tensor,
        flange: torch.Tensor | None,
        clock: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The network's raw proprioceptive input ``(B, n_obs, net_state_dim)`` from raw ``states
        (B, n_obs, S)``; in flange space followed by the measured ``flange (B, n_obs, 9)`` pose,
        its position taken relative to ``origin (B, 3)`` (m, :meth:`origin`); with
        ``clock_frames`` followed by the ``clock (B, n_obs, 1)`` (control steps since the
        episode's start, capped at ``clock_frames``)."""
        parts = [states.float()]
        if self.cfg.action_space == "flange":
            flange = _required(flange, "flange poses (B, n_obs, 9)").float()
            parts += [flange[..., :3] - origin[:, None, :], flange[..., 3:]]
        if self.cfg.clock_frames:
            clock = _required(clock, "the clock (B, n_obs, 1)", "clock_frames > 0").float()
            parts.append(clock.clamp(0.0, float(self.cfg.clock_frames)))
        return torch.cat(parts, dim=-1)

    def network_action(
        self, actions: torch.Tensor, origin: torch.Tensor, targets: torch.Tensor | None
    ) -> torch.Tensor:
        """What the network models for raw ``actions (B, T, A)``: the actions, or in flange space
        the commanded flange ``targets (B, T, 9)`` (position relative to ``origin (B, 3)``,
        :meth:`origin`; rotation absolute) and the Handroid targets.

        (Flange targets relative to the measured flange pose instead fit the training windows
        better open-loop, 6 mm against 10 mm median, but scored 15 % against 70 % on 20
        held-out poses: their errors accumulate in closed loop.)"""
        actions = actions.float()
        if self.cfg.action_space == "joint":
            return actions
        targets = _required(targets, "flange targets (B, T, 9)").float()
        pos = targets[..., :3] - origin[:, None, :]
        return torch.cat([pos, targets[..., 3:], actions[..., ARM_DOF:]], dim=-1)

    def batch_loss(
        self,
        batch: dict[str, Any],
        generator: torch.Generator | None = None,
        task_head: nn.Module | None = None,
    ) -> dict[str, torch.Tensor]:
        """Training losses on a :class:`WindowDataset` batch (``action_offset = 1 - n_obs``):
        ``observation.state (B, n_obs, S)``, ``observation.point_cloud (B, n_obs, N, 3)``,
        ``action (B, horizon, A)``, ``action_is_pad (B, horizon)``; in flange space also
        ``observation.flange (B, n_obs, 9)`` and ``action.flange (B, horizon, 9)`` (and with
        ``flange_frame`` "start" ``observation.anchor (B, 3)``); with ``clock_frames`` also
        ``observation.clock (B, n_obs, 1)``.

        ``{"denoise": ...}``, and with ``task_head`` (cloud feature -> task logits) ``"task"``:
        its cross-entropy against ``task_index (B,)``."""
        batch = self.radial(batch)
        cloud = batch[POINT_CLOUD][:, -1].float()
        anchor = batch.get(ANCHOR)
        origin = self.origin(cloud.mean(dim=1), anchor)
        states = self.network_state(batch[STATE], origin, batch.get(FLANGE_STATE), batch.get(CLOCK))
        states = self.normalizer.normalize_state(states)
        actions = self.network_action(batch[ACTION], origin, batch.get(FLANGE_ACTION))
        cond = self.diffusion.condition(states, cloud, anchor)
        out = {
            "denoise": self.diffusion.loss(
                states,
                cloud,
                self.normalizer.normalize_action(actions),
                batch.get(f"{ACTION}_is_pad"),
                generator,
                cond,
            )
        }
        if task_head is not None:
            cloud_feature = cond[:, : self.diffusion.cloud_dim]  # condition(): cloud feature first
            out["task"] = nn.functional.cross_entropy(task_head(cloud_feature), batch[TASK].long())
        return out

    @torch.no_grad()
    def predict_chunk(
        self,
        states: torch.Tensor,
        cloud: torch.Tensor,
        generator: torch.Generator | None = None,
        flange: torch.Tensor | None = None,
        clock: torch.Tensor | None = None,
        anchor: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """``states (B, n_obs, S)`` raw, ``cloud (B, N, 3)`` (and in flange space the measured
        ``flange (B, n_obs, 9)`` and with ``flange_frame`` "start" the ``anchor (B, 3)``, the
        cloud centre at the episode's first frame; with ``clock_frames`` the ``clock (B, n_obs,
        1)``) -> the ``n_action`` targets from the current frame on, ``(B, n_action,
        net_action_dim)``: joint targets (rad / m), or in flange space flange poses in the base
        frame (m) followed by the Handroid targets."""
        cloud = cloud.float()
        bearing = self.bearing(anchor)
        if bearing is not None:
            window = {STATE: states, POINT_CLOUD: cloud[:, None], FLANGE_STATE: flange, ANCHOR: anchor}
            window = turn_about_base(window, -bearing)
            states, cloud, flange, anchor = (window[k] for k in (STATE, POINT_CLOUD, FLANGE_STATE, ANCHOR))
            cloud = cloud[:, 0]
        origin = self.origin(cloud.mean(dim=1), anchor)
        net_states = self.normalizer.normalize_state(self.network_state(states, origin, flange, clock))
        actions = self.diffusion.sample(net_states, cloud, generator, anchor=anchor)
        start = self.cfg.n_obs - 1
        chunk = self.normalizer.unnormalize_action(actions[:, start : start + self.cfg.n_action])
        if self.cfg.action_space == "flange":
            pose = torch.cat([chunk[..., :3] + origin[:, None, :], chunk[..., 3:9]], dim=-1)
            if bearing is not None:
                pose = turn_flange(pose, bearing)  # back to the base frame
            chunk = torch.cat([pose, chunk[..., 9:]], dim=-1)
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
        cfg = GraspPolicyConfig.from_dict(read_config(folder))
        model = cls(cfg)
        try:
            model.load_state_dict(load_file(str(folder / WEIGHTS_FILE)))
        except (SafetensorError, RuntimeError, OSError) as exc:  # not safetensors / another architecture
            raise CheckpointError(
                f"{folder / WEIGHTS_FILE}: expected the weights of the model {CONFIG_FILE} describes ({exc})"
            ) from None
        return model.eval()


def read_config(folder: Path) -> dict[str, Any]:
    """The saved configuration of the checkpoint folder ``folder`` (its ``config.json``, as a dict
    for :meth:`GraspPolicyConfig.from_dict`), or :class:`CheckpointError` naming the file."""
    path = Path(folder) / CONFIG_FILE
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(
            f"{folder}: expected a grasp-policy checkpoint with {CONFIG_FILE}, not found"
        ) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(
            f"{path}: expected a grasp-policy config (JSON object), unreadable ({exc})"
        ) from None
    if not isinstance(data, dict):
        raise CheckpointError(
            f"{path}: expected a grasp-policy config (JSON object), found {type(data).__name__}"
        )
    return data


def _required(value: torch.Tensor | None, what: str, setting: str = "action_space 'flange'") -> torch.Tensor:
    if value is None:
        raise GraspConfigError(f"{setting}: expected {what}, got none")
    return value
