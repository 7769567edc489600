"""Min-max normalisation of states and actions to [-1, 1], with lerobot's formula.

Statistics are ``min`` / ``max`` per dimension (rad or m) of ``observation.state`` and
``action``: from a dataset's ``meta/stats.json`` (the LeRobot wrapper) or, for the native
model, from the training windows of whatever it models (see
:func:`policies.grasp_policy.training.window_stats`). Joints that never move in the demonstrations (held
fingers, the slides) have ``max == min``; lerobot would divide by 1e-8 there, so any
deviation at deployment would blow up. :func:`widened_stats` first widens every range to at
least ``min_range`` about its centre; the same widened statistics feed lerobot's
``NormalizerProcessorStep`` in the LeRobot wrapper, so both paths compute the same numbers.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from handroid_data.errors import HandroidError
from handroid_data.feature_keys import ACTION, STATE


class StatsError(HandroidError):
    """Raised when ``meta/stats.json`` lacks what the policy needs."""


def widened_stats(stats: dict, min_range: float) -> dict[str, dict[str, np.ndarray]]:
    """``{STATE, ACTION: {"min", "max"}}`` float32 arrays, ranges widened to ``>= min_range``."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for key in (STATE, ACTION):
        if key not in stats or "min" not in stats[key] or "max" not in stats[key]:
            raise StatsError(f"stats: key {key!r}: expected 'min' and 'max' entries, found none")
        lo = np.asarray(stats[key]["min"], np.float64).reshape(-1)
        hi = np.asarray(stats[key]["max"], np.float64).reshape(-1)
        centre, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, min_range / 2)
        out[key] = {"min": (centre - half).astype(np.float32), "max": (centre + half).astype(np.float32)}
    return out


class MinMaxNormalizer(nn.Module):
    """``2 (x - min) / (max - min) - 1`` per joint for the state and the action (buffers, saved
    with the weights)."""

    def __init__(self, state_dim: int, action_dim: int):
        super().__init__()
        self.register_buffer("state_min", -torch.ones(state_dim))
        self.register_buffer("state_max", torch.ones(state_dim))
        self.register_buffer("action_min", -torch.ones(action_dim))
        self.register_buffer("action_max", torch.ones(action_dim))

    def set_stats(self, stats: dict[str, dict[str, np.ndarray]]) -> None:
        """Copy ``{STATE, ACTION: {"min", "max"}}`` (from :func:`widened_stats`) into the buffers;
        raises :class:`StatsError` for a shape that does not fit."""
        for key, name in ((STATE, "state"), (ACTION, "action")):
            for bound in ("min", "max"):
                buf = getattr(self, f"{name}_{bound}")
                value = torch.as_tensor(np.asarray(stats[key][bound]), dtype=buf.dtype)
                if value.shape != buf.shape:
                    raise StatsError(
                        f"stats {key}.{bound}: expected shape {tuple(buf.shape)}, got {tuple(value.shape)}"
                    )
                buf.copy_(value)

    def normalize_state(self, x: torch.Tensor) -> torch.Tensor:
        """States (rad / m, ``(..., state_dim)``) mapped to [-1, 1] over the state ranges."""
        return 2 * (x - self.state_min) / (self.state_max - self.state_min) - 1

    def normalize_action(self, x: torch.Tensor) -> torch.Tensor:
        """Actions (rad / m, ``(..., action_dim)``) mapped to [-1, 1] over the action ranges."""
        return 2 * (x - self.action_min) / (self.action_max - self.action_min) - 1

    def unnormalize_action(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised actions in [-1, 1] mapped back to joint units (rad / m)."""
        return (x + 1) / 2 * (self.action_max - self.action_min) + self.action_min
