"""How a trained grasp policy's action chunks become control steps (no torch needed here).

``"ensemble"``: temporal ensembling of overlapping chunks (the paper's choice), a chunk predicted
every ``replan_every`` control steps (1: every step; ACT's query frequency otherwise), each step
the weighted mean of the chunks that cover it; ``"receding"``: predict a chunk, execute its
``n_action`` steps open loop, predict again.
"""

from __future__ import annotations

from dataclasses import dataclass

from handroid_data.errors import HandroidError

MODES = ("ensemble", "receding")


@dataclass(frozen=True)
class Deployment:
    """How a trained policy's action chunks become control steps.

    Attributes:
        mode: ``"ensemble"`` or ``"receding"`` (module docstring).
        ddim_steps: DDIM steps per chunk; ``None``: the checkpoint's.
        replan_every: ensemble: control steps between chunk predictions (1: every step, the
            paper's temporal ensembling); at most the checkpoint's ``n_action``.
        decay: ensembling weight decay per chunk, oldest first
            (:class:`~policies.grasp_policy.ensembling.TemporalEnsembler`).
    """

    mode: str = "ensemble"
    ddim_steps: int | None = None
    replan_every: int = 1
    decay: float = 0.01

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise HandroidError(f"mode: expected one of {list(MODES)}, got {self.mode!r}")
        if self.ddim_steps is not None and self.ddim_steps < 1:
            raise HandroidError(f"ddim_steps: expected an integer >= 1, got {self.ddim_steps}")
        if self.replan_every < 1:
            raise HandroidError(f"replan_every: expected an integer >= 1, got {self.replan_every}")

    def label(self) -> str:
        """``"ensemble"``, ``"ensemble, replan every 4"``, ``"receding, 5 DDIM steps"`` ..."""
        parts = [self.mode]
        if self.mode == "ensemble" and self.replan_every > 1:
            parts.append(f"replan every {self.replan_every}")
        if self.ddim_steps is not None:
            parts.append(f"{self.ddim_steps} DDIM steps")
        return ", ".join(parts)


PAPER_DEPLOYMENT = Deployment()
"""The paper's: temporal ensembling of a chunk predicted at every step, the checkpoint's DDIM steps."""
