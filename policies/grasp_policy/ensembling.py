"""Temporal ensembling of overlapping action chunks (ACT, Zhao et al. 2023).

At control step ``t`` every chunk predicted at a step ``s`` with ``t - n_action < s <= t``
proposes its element ``t - s``. The executed action is their weighted mean with weights
``exp(-decay * i)``, ``i = 0`` for the oldest chunk, so older predictions count more when
``decay > 0`` (ACT's choice, which smooths the trajectory) and all count equally at 0.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from handroid_data.errors import HandroidError


class EnsembleError(HandroidError):
    """Raised for chunks of the wrong shape or steps out of order."""


class TemporalEnsembler:
    """Holds the chunks that still cover future steps; ``action(t)`` combines them."""

    def __init__(self, n_action: int, action_dim: int, decay: float = 0.01):
        self.n_action, self.action_dim, self.decay = n_action, action_dim, decay
        self.chunks: deque[tuple[int, np.ndarray]] = deque()

    def reset(self) -> None:
        """Forget every chunk (call at an episode's start)."""
        self.chunks.clear()

    def add(self, step: int, chunk: np.ndarray) -> None:
        """Add the chunk predicted at control step ``step``: ``(n_action, action_dim)``, its row
        ``k`` the action for step ``step + k``."""
        chunk = np.asarray(chunk, np.float64)
        if chunk.shape != (self.n_action, self.action_dim):
            raise EnsembleError(
                f"chunk: expected shape ({self.n_action}, {self.action_dim}), got {chunk.shape}"
            )
        if self.chunks and step <= self.chunks[-1][0]:
            raise EnsembleError(f"chunk step: expected > {self.chunks[-1][0]}, got {step}")
        self.chunks.append((step, chunk))

    def action(self, step: int) -> np.ndarray:
        """The ensembled action for ``step`` (``(action_dim,)``); drops chunks that ended."""
        while self.chunks and self.chunks[0][0] + self.n_action <= step:
            self.chunks.popleft()
        proposals = [c[step - s] for s, c in self.chunks if 0 <= step - s < self.n_action]
        if not proposals:
            raise EnsembleError(f"ensemble: no chunk covers step {step}")
        weights = np.exp(-self.decay * np.arange(len(proposals)))
        return (weights[:, None] * np.stack(proposals)).sum(0) / weights.sum()
