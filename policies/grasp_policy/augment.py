"""Training augmentation: the whole grasp scene turned about the arm base's vertical axis, and
the object cloud resampled.

Turning the object, the arm and the hand together about the axis of ``fr3_joint1`` (the base
frame's z axis through its origin) maps a demonstration onto another valid one: gravity and the
table are unchanged by it, the arm's configuration only differs in joint 1 (plus the angle), and
the scripted operator's grasps follow the object the same way (a side grasp faces the object
radially, a top or face-aligned grasp turns with its yaw). With 10 demonstrations per object
it supplies intermediate object poses and yaws to learn from (on the 100 simulated
demonstrations it did not raise the success rate: the figures are in the README).

What is turned, by the same angle per window: the point clouds (base frame, m), joint 1 of the
arm in the states and actions (rad), and the flange poses of the flange action space (position
and both rotation columns, :mod:`policies.grasp_policy.flange_space`) and its anchor point. The
Handroid joints are unchanged.

Pose-estimate error (:func:`pose_estimate_error`, issue 29's ``train grasp --randomize``): at
deployment the cloud is the object's mesh placed at a pose estimate, off by millimetres and
degrees. Each window's cloud is moved rigidly by one drawn error (a Gaussian translation per
base axis and a rotation vector, about the cloud's bounding-box centre), and the anchor (the
first frame's cloud centre, which the flange targets are relative to) by the same error, as it
is computed from the erroneous estimate at deployment; the states and actions keep the truth.

Resampling (:func:`resample_cloud`): an episode's cloud is one fixed draw of 512 surface points,
so with 10 demonstrations per object the encoder sees 10 point sets of each; at deployment the
draw is another. Each window's cloud is replaced by a bootstrap of its points (the same indices
in all its frames: a random subset of about 63 %, the rest repeats, which max pooling ignores)
plus Gaussian jitter, so that what tells the objects apart must survive a different sample.
"""

from __future__ import annotations

from typing import Any

import torch

from handroid_data.feature_keys import ACTION, POINT_CLOUD, STATE
from policies.grasp_policy.batch_keys import ANCHOR, FLANGE_ACTION, FLANGE_STATE

JOINT1 = 0  # fr3_joint1's index in the state / action layout (arm 7 then Handroid 27)


def _turn_xyz(v: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    """Turn the 3-vectors in the last dimension of ``v (B, ..., 3)`` about z; ``cos``, ``sin``
    broadcast as ``(B, 1, ...)``."""
    x, y = v[..., 0], v[..., 1]
    return torch.stack([cos * x - sin * y, sin * x + cos * y, v[..., 2]], dim=-1)


def turn_flange(pose: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Flange poses ``(B, T, 9)`` (position + two rotation columns) turned about the base z axis
    by ``angle (B,)`` rad."""
    c, s = torch.cos(angle)[:, None], torch.sin(angle)[:, None]
    parts = [_turn_xyz(pose[..., k : k + 3], c, s) for k in (0, 3, 6)]
    return torch.cat(parts, dim=-1)


def turn_about_base(batch: dict[str, Any], angle: torch.Tensor) -> dict[str, Any]:
    """A copy of a training ``batch`` (:class:`~handroid_data.window_loader.WindowDataset`
    layout; keys it lacks are left out) with every window turned by its ``angle (B,)`` rad about
    the base z axis."""
    out = dict(batch)
    angle = angle.to(torch.float32)
    c, s = torch.cos(angle)[:, None, None], torch.sin(angle)[:, None, None]
    out[POINT_CLOUD] = _turn_xyz(batch[POINT_CLOUD].float(), c, s)
    for key in (STATE, ACTION):
        if key in batch:
            values = batch[key].float().clone()
            values[..., JOINT1] += angle[:, None]
            out[key] = values
    for key in (FLANGE_STATE, FLANGE_ACTION):
        if key in batch:
            out[key] = turn_flange(batch[key].float(), angle)
    if ANCHOR in batch:
        out[ANCHOR] = _turn_xyz(batch[ANCHOR].float(), c[:, 0, 0], s[:, 0, 0])
    return out


def random_turn(batch: dict[str, Any], max_angle: float, generator: torch.Generator | None) -> dict[str, Any]:
    """``batch`` turned by angles drawn uniformly from ``[-max_angle, max_angle]`` rad, one per
    window; the batch itself when ``max_angle`` is 0."""
    if max_angle <= 0.0:
        return batch
    n = batch[STATE].shape[0]
    angle = (2.0 * torch.rand(n, generator=generator) - 1.0) * max_angle
    return turn_about_base(batch, angle)


def resample_cloud(batch: dict[str, Any], jitter: float, generator: torch.Generator | None) -> dict[str, Any]:
    """A copy of ``batch`` whose clouds ``(B, T, N, 3)`` (m) are bootstrapped per window (``N``
    indices drawn with replacement, shared by the window's ``T`` frames) and jittered by Gaussian
    noise of ``jitter`` m per coordinate, clipped at three times that."""
    cloud = batch[POINT_CLOUD].float()
    b, _, n, _ = cloud.shape
    index = torch.randint(n, (b, 1, n, 1), generator=generator).expand(-1, cloud.shape[1], -1, 3)
    noise = torch.randn(cloud.shape, generator=generator).clamp_(-3.0, 3.0) * jitter
    return {**batch, POINT_CLOUD: torch.gather(cloud, 2, index) + noise}


def _rotation_matrices(rotvec: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``(B, 3, 3)`` of rotation vectors ``(B, 3)`` rad (Rodrigues)."""
    angle = rotvec.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    k = rotvec / angle
    zero = torch.zeros_like(k[:, 0])
    cross = torch.stack(
        [zero, -k[:, 2], k[:, 1], k[:, 2], zero, -k[:, 0], -k[:, 1], k[:, 0], zero], dim=-1
    ).reshape(-1, 3, 3)
    sin, cos = torch.sin(angle)[..., None], torch.cos(angle)[..., None]
    eye = torch.eye(3, dtype=rotvec.dtype).expand_as(cross)
    return eye + sin * cross + (1.0 - cos) * (cross @ cross)


def pose_estimate_error(
    batch: dict[str, Any], pos_sigma: float, rot_sigma: float, generator: torch.Generator | None
) -> dict[str, Any]:
    """A copy of ``batch`` whose clouds ``(B, T, N, 3)`` (m, base frame) and anchors ``(B, 3)``
    are moved by one pose error per window: a rotation vector with ``rot_sigma`` rad per base
    axis about the window's first cloud's bounding-box centre, then a translation with
    ``pos_sigma`` m per axis (Gaussian, clipped at three sigma); the batch itself when both
    are 0."""
    if pos_sigma <= 0.0 and rot_sigma <= 0.0:
        return batch
    cloud = batch[POINT_CLOUD].float()
    b = cloud.shape[0]
    shift = torch.randn(b, 3, generator=generator).clamp_(-3.0, 3.0) * pos_sigma
    rot = _rotation_matrices(torch.randn(b, 3, generator=generator).clamp_(-3.0, 3.0) * rot_sigma)
    first = cloud[:, 0]
    centre = 0.5 * (first.amin(dim=1) + first.amax(dim=1))  # (B, 3)

    def move(points: torch.Tensor) -> torch.Tensor:  # (B, ..., 3)
        shape = points.shape
        flat = points.reshape(b, -1, 3) - centre[:, None]
        return (flat @ rot.transpose(1, 2) + centre[:, None] + shift[:, None]).reshape(shape)

    out = {**batch, POINT_CLOUD: move(cloud)}
    if ANCHOR in batch:
        out[ANCHOR] = move(batch[ANCHOR].float())
    return out
