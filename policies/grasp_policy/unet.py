"""The noise model: a conditional 1-D U-Net over the action horizon with FiLM conditioning
(Chi et al., Diffusion Policy). Input ``(B, T, action_dim)`` noisy (normalised) actions, the
diffusion step ``(B,)`` and a global condition ``(B, cond_dim)``; output the predicted noise
``(B, T, action_dim)``. Convolutions run along time ``T`` (frames)."""

from __future__ import annotations

import math

import torch
from torch import nn


class SinusoidalStepEmbedding(nn.Module):
    """Sinusoidal embedding of the integer diffusion step -> ``(B, dim)``."""

    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim

    def forward(self, step: torch.Tensor) -> torch.Tensor:
        """Embedding ``(B, dim)`` of the diffusion steps ``(B,)``: sines then cosines."""
        half = self.dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=step.device) / max(1, half - 1))
        arg = step.float()[:, None] * freqs[None, :]
        return torch.cat([arg.sin(), arg.cos()], dim=-1)


class ConvBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish."""

    def __init__(self, c_in: int, c_out: int, kernel: int, groups: int):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2), nn.GroupNorm(groups, c_out), nn.Mish()
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, c_out, T)`` from ``(B, c_in, T)``."""
        return self.net(x)


class FiLMResidualBlock(nn.Module):
    """Two conv blocks; the condition sets a per-channel scale and bias (FiLM) after the first."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel: int, groups: int):
        super().__init__()
        self.block1 = ConvBlock(c_in, c_out, kernel, groups)
        self.block2 = ConvBlock(c_out, c_out, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()
        self.c_out = c_out

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """The block's output ``(B, c_out, T)`` for ``x`` ``(B, c_in, T)``: FiLM-modulated by
        ``cond`` ``(B, cond_dim)``, plus the skip path."""
        scale, bias = self.film(cond)[:, :, None].chunk(2, dim=1)
        h = self.block1(x) * (1 + scale) + bias
        return self.block2(h) + self.skip(x)


class ConditionalUnet1D(nn.Module):
    """U-Net over time with ``len(down_dims)`` levels (the horizon halves at each but the last)."""

    def __init__(
        self,
        action_dim: int,
        cond_dim: int,
        down_dims: tuple[int, ...] = (64, 128),
        kernel: int = 5,
        groups: int = 8,
        step_embed_dim: int = 64,
    ):
        super().__init__()
        self.step_embed = nn.Sequential(
            SinusoidalStepEmbedding(step_embed_dim),
            nn.Linear(step_embed_dim, 4 * step_embed_dim),
            nn.Mish(),
            nn.Linear(4 * step_embed_dim, step_embed_dim),
        )
        c = step_embed_dim + cond_dim
        dims = [action_dim, *down_dims]
        self.down = nn.ModuleList()
        for i, (a, b) in enumerate(zip(dims[:-1], dims[1:], strict=True)):
            last = i == len(down_dims) - 1
            self.down.append(
                nn.ModuleList(
                    [
                        FiLMResidualBlock(a, b, c, kernel, groups),
                        FiLMResidualBlock(b, b, c, kernel, groups),
                        nn.Conv1d(b, b, 3, stride=2, padding=1) if not last else nn.Identity(),
                    ]
                )
            )
        mid = down_dims[-1]
        self.mid = nn.ModuleList(
            [FiLMResidualBlock(mid, mid, c, kernel, groups), FiLMResidualBlock(mid, mid, c, kernel, groups)]
        )
        self.up = nn.ModuleList()
        rev = list(reversed(down_dims))
        for a, b in zip(rev[:-1], rev[1:], strict=True):
            self.up.append(
                nn.ModuleList(
                    [
                        FiLMResidualBlock(2 * a, b, c, kernel, groups),
                        FiLMResidualBlock(b, b, c, kernel, groups),
                        nn.ConvTranspose1d(b, b, 4, stride=2, padding=1),
                    ]
                )
            )
        self.final = nn.Sequential(
            ConvBlock(down_dims[0], down_dims[0], kernel, groups), nn.Conv1d(down_dims[0], action_dim, 1)
        )

    def forward(self, sample: torch.Tensor, step: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """``sample (B, T, A)``, ``step (B,)`` int, ``cond (B, cond_dim)`` -> ``(B, T, A)``."""
        if step.ndim == 0:
            step = step.expand(sample.shape[0])
        c = torch.cat([self.step_embed(step), cond], dim=-1)
        x = sample.transpose(1, 2)
        skips = []
        for res1, res2, downsample in self.down:
            x = res2(res1(x, c), c)
            skips.append(x)
            x = downsample(x)
        for res in self.mid:
            x = res(x, c)
        for res1, res2, upsample in self.up:
            x = torch.cat([x, skips.pop()], dim=1)
            x = upsample(res2(res1(x, c), c))
        return self.final(x).transpose(1, 2)
