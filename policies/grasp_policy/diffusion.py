"""The diffusion policy core: observation encoders + FiLM U-Net, DDPM training, DDIM sampling.

Everything here works on normalised states and actions (``[-1, 1]`` per joint, see
:mod:`policies.grasp_policy.normalizer`) and on raw point clouds in the arm base frame (m):
the cloud is centred on its mean here, the centre becomes a conditioning feature. Noise
schedules are diffusers' ``DDPMScheduler`` (training) and ``DDIMScheduler`` (deployment, eta 0,
so sampling is deterministic given the initial noise).
"""

from __future__ import annotations

import torch
from diffusers import DDIMScheduler, DDPMScheduler
from torch import nn

from policies.grasp_policy.config import GraspConfigError, GraspPolicyConfig
from policies.grasp_policy.encoders import ProprioEncoder, make_cloud_encoder
from policies.grasp_policy.unet import ConditionalUnet1D


class GraspDiffusion(nn.Module):
    """Noise model and schedules. Shapes: states ``(B, n_obs, net_state_dim)`` normalised; cloud
    ``(B, n_points, 3)`` base frame (m), the current frame's; actions ``(B, horizon,
    net_action_dim)`` normalised, the first at frame ``t - n_obs + 1`` (see
    :attr:`GraspPolicyConfig.net_action_dim`)."""

    def __init__(self, cfg: GraspPolicyConfig):
        super().__init__()
        self.cfg = cfg
        self.cloud_encoder = make_cloud_encoder(cfg)
        self.proprio_encoder = ProprioEncoder(cfg)
        cond_dim = self.cloud_dim + self.proprio_encoder.out_dim
        self.unet = ConditionalUnet1D(
            cfg.net_action_dim,
            cond_dim,
            tuple(cfg.down_dims),
            cfg.kernel_size,
            cfg.n_groups,
            cfg.step_embed_dim,
        )
        self.register_buffer("center_ref", torch.tensor(cfg.cloud_center_ref, dtype=torch.float32))
        schedule = {
            "num_train_timesteps": cfg.num_train_timesteps,
            "beta_schedule": cfg.beta_schedule,
            "prediction_type": cfg.prediction_type,
            "clip_sample": cfg.clip_sample,
        }
        self.train_scheduler = DDPMScheduler(**schedule)
        self.sample_scheduler = DDIMScheduler(**schedule, set_alpha_to_one=True, steps_offset=0)

    def _check(self, name: str, x: torch.Tensor, shape: tuple[int, ...]) -> None:
        if tuple(x.shape[1:]) != shape:
            raise GraspConfigError(
                f"{name}: expected shape (B, {', '.join(map(str, shape))}), got {tuple(x.shape)}"
            )

    @property
    def cloud_dim(self) -> int:
        """Width of :meth:`cloud_feature`: the encoder's feature, the centre (3) and, with an
        anchor (:attr:`GraspPolicyConfig.uses_anchor`), the displacement from it (3)."""
        return self.cloud_encoder.out_dim + (6 if self.cfg.uses_anchor else 3)

    def cloud_feature(self, cloud: torch.Tensor, anchor: torch.Tensor | None = None) -> torch.Tensor:
        """``(B, cloud_dim)``: the encoder's feature of the centred, scaled cloud, then its
        centre ``(c - cloud_center_ref) / cloud_center_scale``, then with an anchor (the cloud
        centre at the episode's first frame, ``(B, 3)`` m) ``(c - anchor) / cloud_center_scale``."""
        cfg = self.cfg
        self._check("cloud", cloud, (cfg.n_points, 3))
        centre = cloud.mean(dim=1)
        local = (cloud - centre[:, None, :]) / cfg.cloud_scale
        parts = [self.cloud_encoder(local), (centre - self.center_ref) / cfg.cloud_center_scale]
        if cfg.uses_anchor:
            if anchor is None:
                raise GraspConfigError("flange_frame 'start': expected the anchor (B, 3), got none")
            parts.append((centre - anchor) / cfg.cloud_center_scale)
        return torch.cat(parts, dim=-1)

    def condition(
        self, states: torch.Tensor, cloud: torch.Tensor, anchor: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Global condition ``(B, cond_dim)``: :meth:`cloud_feature`, proprio feature."""
        self._check("states", states, (self.cfg.n_obs, self.cfg.net_state_dim))
        return torch.cat([self.cloud_feature(cloud, anchor), self.proprio_encoder(states)], dim=-1)

    def loss(
        self,
        states: torch.Tensor,
        cloud: torch.Tensor,
        actions: torch.Tensor,
        action_is_pad: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
        cond: torch.Tensor | None = None,
        anchor: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """DDPM denoising MSE of the ``prediction_type`` target (the clean chunk or the noise),
        padded action steps left out; ``cond`` is :meth:`condition`'s, if computed already."""
        self._check("actions", actions, (self.cfg.horizon, self.cfg.net_action_dim))
        cond = self.condition(states, cloud, anchor) if cond is None else cond
        b = actions.shape[0]
        noise = torch.randn(actions.shape, generator=generator, device=actions.device, dtype=actions.dtype)
        steps = torch.randint(
            0, self.cfg.num_train_timesteps, (b,), generator=generator, device=actions.device
        )
        noisy = self.train_scheduler.add_noise(actions, noise, steps)
        pred = self.unet(noisy, steps, cond)
        target = noise if self.cfg.prediction_type == "epsilon" else actions
        err = ((pred - target) ** 2).mean(dim=-1)  # (B, T)
        if action_is_pad is None:
            return err.mean()
        keep = (~action_is_pad).to(err.dtype)
        return (err * keep).sum() / keep.sum().clamp_min(1.0)

    @torch.no_grad()
    def sample(
        self,
        states: torch.Tensor,
        cloud: torch.Tensor,
        generator: torch.Generator | None = None,
        num_steps: int | None = None,
        anchor: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """DDIM sampling of normalised actions ``(B, horizon, net_action_dim)``."""
        cond = self.condition(states, cloud, anchor)
        shape = (states.shape[0], self.cfg.horizon, self.cfg.net_action_dim)
        x = torch.randn(shape, generator=generator, device=states.device, dtype=states.dtype)
        scheduler = self.sample_scheduler
        scheduler.set_timesteps(num_steps or self.cfg.num_inference_steps)
        for t in scheduler.timesteps:
            step = torch.full((shape[0],), int(t), dtype=torch.long, device=states.device)
            eps = self.unet(x, step, cond)
            x = scheduler.step(eps, t, x).prev_sample
        return x
