"""The distillation learning curve: normalised loss per epoch, per stage (BC, DAgger rounds)."""

from __future__ import annotations

from pathlib import Path

from policies.tracking.plot import _pyplot, _save


def plot_losses(curve: list[dict], path: str | Path, title: str = "student distillation") -> Path:
    """Training and validation loss (normalised MSE, log scale) against the epoch, the stages
    marked, from the rows of ``curve.json``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    epochs = [r["epoch"] for r in curve]
    ax.plot(epochs, [r["train_loss"] for r in curve], label="training")
    val = [(r["epoch"], r["validation_loss"]) for r in curve if "validation_loss" in r]
    if val:
        ax.plot(*zip(*val, strict=True), label="held-out episodes")
    for i, r in enumerate(curve):
        if i and r["stage"] != curve[i - 1]["stage"]:
            ax.axvline(r["epoch"] - 0.5, color="0.7", lw=0.8)
            ax.text(r["epoch"], ax.get_ylim()[1], r["stage"], fontsize=7, va="top", color="0.4")
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (normalised MSE)")
    ax.set_title(title)
    ax.legend()
    return _save(fig, path)
