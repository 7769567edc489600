"""Observation encoders in pure torch: PointNet++ and single-stage PointNet for the object cloud,
and an MLP for the proprioceptive history.

Point clouds enter as ``(B, N, 3)``: centred on the cloud mean and divided by the config's
``cloud_scale`` (so coordinates are object-sized, about unit range); ball-query radii are given
in metres and divided by the same scale. No compiled extensions: farthest point sampling is a
loop over the sampled points on precomputed pairwise distances, ball query a masked top-k over
squared distances.
"""

from __future__ import annotations

import torch
from torch import nn

from policies.grasp_policy.config import GraspConfigError, GraspPolicyConfig


def farthest_point_sample(xyz: torch.Tensor, m: int) -> torch.Tensor:
    """Indices ``(B, m)`` of ``m`` points of ``xyz (B, N, 3)`` chosen by farthest point sampling,
    starting from the point farthest from the cloud mean (deterministic). The pairwise distances
    are computed once, so each of the ``m`` sequential steps is one row gather, a minimum and an
    argmax (batch 1, 512 points, 64 centres: about 0.6 ms on one CPU thread)."""
    b, n, _ = xyz.shape
    if not 1 <= m <= n:
        raise GraspConfigError(f"farthest_point_sample m: expected 1 <= m <= {n}, got {m}")
    pairwise = torch.cdist(xyz, xyz, compute_mode="donot_use_mm_for_euclid_dist")  # (B, N, N)
    idx = torch.empty(b, m, dtype=torch.long, device=xyz.device)
    rows = torch.arange(b, device=xyz.device)
    current = ((xyz - xyz.mean(dim=1, keepdim=True)) ** 2).sum(-1).argmax(-1)
    dist = pairwise[rows, current]
    idx[:, 0] = current
    for i in range(1, m):
        current = dist.argmax(-1)
        idx[:, i] = current
        dist = torch.minimum(dist, pairwise[rows, current])
    return idx


def ball_query(xyz: torch.Tensor, centres: torch.Tensor, radius: float, k: int) -> torch.Tensor:
    """For each centre ``(B, M, 3)``, the indices ``(B, M, k)`` of the first ``k`` points of ``xyz
    (B, N, 3)`` (in index order) within ``radius``; missing slots repeat the first one found.
    Every centre must be one of the points (so at least one is found)."""
    n = xyz.shape[1]
    d2 = torch.cdist(centres, xyz) ** 2  # (B, M, N)
    order = torch.arange(n, device=xyz.device).expand_as(d2)
    key = torch.where(d2 <= radius * radius, order, torch.full_like(order, n))
    k_eff = min(k, n)
    found = torch.topk(key, k_eff, dim=-1, largest=False, sorted=True).values  # (B, M, k)
    first = found[..., :1]
    found = torch.where(found == n, first.expand_as(found), found)
    first_missing = (first == n).expand_as(found)  # no point in range: use the nearest point
    nearest = d2.argmin(-1, keepdim=True).expand_as(found)
    found = torch.where(first_missing, nearest, found)
    if k_eff < k:
        found = torch.cat([found, found[..., :1].expand(*found.shape[:-1], k - k_eff)], dim=-1)
    return found


def gather_points(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``values (B, N, C)`` gathered at ``idx (B, ...)`` -> ``(B, ..., C)``."""
    b = values.shape[0]
    flat = idx.reshape(b, -1)
    out = torch.gather(values, 1, flat[..., None].expand(-1, -1, values.shape[-1]))
    return out.reshape(*idx.shape, values.shape[-1])


def shared_mlp(dims: tuple[int, ...] | list[int]) -> nn.Sequential:
    """Linear + ReLU layers applied to the last axis (a PointNet shared MLP)."""
    layers: list[nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:], strict=True):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class SetAbstraction(nn.Module):
    """One PointNet++ stage: FPS centres, ball-query groups, shared MLP, max over each group."""

    def __init__(self, centres: int, radius: float, neighbours: int, in_dim: int, mlp: tuple[int, ...]):
        super().__init__()
        self.centres, self.radius, self.neighbours = centres, radius, neighbours
        self.mlp = shared_mlp([in_dim + 3, *mlp])
        self.out_dim = mlp[-1]

    def forward(self, xyz: torch.Tensor, feats: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """``xyz (B, N, 3)``, ``feats (B, N, C)`` or None -> centres ``(B, M, 3)``, ``(B, M, out_dim)``."""
        centre_idx = farthest_point_sample(xyz, min(self.centres, xyz.shape[1]))
        centres = gather_points(xyz, centre_idx)
        group_idx = ball_query(xyz, centres, self.radius, self.neighbours)
        local = (gather_points(xyz, group_idx) - centres[:, :, None, :]) / self.radius
        if feats is not None:
            local = torch.cat([local, gather_points(feats, group_idx)], dim=-1)
        return centres, self.mlp(local).amax(dim=2)


class PointNet2Encoder(nn.Module):
    """PointNet++ (single-scale grouping): set-abstraction stages, then a global stage (shared MLP
    on every remaining centre with its position, max pooled) -> ``(B, out_dim)``."""

    def __init__(self, cfg: GraspPolicyConfig):
        super().__init__()
        stages, in_dim = [], 0
        for m, r, k, mlp in zip(cfg.sa_centres, cfg.sa_radii, cfg.sa_neighbours, cfg.sa_mlps, strict=True):
            stages.append(SetAbstraction(m, r / cfg.cloud_scale, k, in_dim, tuple(mlp)))
            in_dim = stages[-1].out_dim
        self.stages = nn.ModuleList(stages)
        self.global_mlp = shared_mlp([in_dim + 3, 2 * in_dim, 2 * in_dim])
        self.head = nn.Sequential(
            nn.Linear(2 * in_dim, cfg.cloud_feature_dim), nn.LayerNorm(cfg.cloud_feature_dim)
        )
        self.out_dim = cfg.cloud_feature_dim

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """Cloud feature ``(B, out_dim)`` from centred, scaled points ``(B, N, 3)``."""
        xyz, feats = points, None
        for stage in self.stages:
            xyz, feats = stage(xyz, feats)
        return self.head(self.global_mlp(torch.cat([xyz, feats], dim=-1)).amax(dim=1))


class PointNetEncoder(nn.Module):
    """Single-stage PointNet: shared MLP on every point, max pooled -> ``(B, out_dim)``."""

    def __init__(self, cfg: GraspPolicyConfig):
        super().__init__()
        self.mlp = shared_mlp([3, *cfg.pointnet_mlp])
        self.head = nn.Sequential(
            nn.Linear(cfg.pointnet_mlp[-1], cfg.cloud_feature_dim), nn.LayerNorm(cfg.cloud_feature_dim)
        )
        self.out_dim = cfg.cloud_feature_dim

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """Cloud feature ``(B, out_dim)`` from centred, scaled points ``(B, N, 3)``."""
        return self.head(self.mlp(points).amax(dim=1))


class ProprioEncoder(nn.Module):
    """MLP over the normalised proprioceptive history ``(B, n_obs, net_state_dim)`` -> ``(B, out_dim)``."""

    def __init__(self, cfg: GraspPolicyConfig):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(cfg.n_obs * cfg.net_state_dim, cfg.proprio_hidden),
            nn.Mish(),
            nn.Linear(cfg.proprio_hidden, cfg.proprio_hidden),
            nn.Mish(),
            nn.Linear(cfg.proprio_hidden, cfg.proprio_feature_dim),
        )
        self.out_dim = cfg.proprio_feature_dim

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        """Proprioceptive feature ``(B, out_dim)`` from the history ``(B, n_obs, net_state_dim)``."""
        return self.net(states.flatten(1))


def make_cloud_encoder(cfg: GraspPolicyConfig) -> nn.Module:
    """The cloud encoder named by ``cfg.encoder``."""
    return PointNet2Encoder(cfg) if cfg.encoder == "pointnet2" else PointNetEncoder(cfg)
