"""Figures of RL tracking: the learning curve, tracked vs reference joints, the hip's path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from handroid_data.atomic_file import atomic_output


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    _pyplot().close(fig)
    return path


def plot_curve(curve: list[dict], path: str | Path, title: str = "PPO") -> Path:
    """Episode return and fall rate against env steps (bottom axis) and wall-clock minutes
    (top axis) from the rows of ``curve.json``."""
    plt = _pyplot()
    rows = [r for r in curve if "episode_return" in r]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    if rows:
        steps = np.array([r["env_steps"] for r in rows]) / 1e6
        minutes = np.array([r["wall_seconds"] for r in rows]) / 60.0
        for ax, key, label in (
            (axes[0], "episode_return", "episode return"),
            (axes[1], "fall_rate", "fall rate (episodes ending in a termination)"),
        ):
            ax.plot(steps, [r[key] for r in rows], lw=1.2)
            ax.set_xlabel("env steps (M)")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            if len(rows) < 2 or minutes[-1] <= minutes[0]:
                continue
            top = ax.secondary_xaxis(
                "top",
                functions=(
                    lambda s, st=steps, mi=minutes: np.interp(s, st, mi),
                    lambda m, st=steps, mi=minutes: np.interp(m, mi, st),
                ),
            )
            top.set_xlabel("wall-clock (min)")
    fig.suptitle(title)
    return _save(fig, Path(path))


def plot_joints(
    times: np.ndarray,
    tracked: np.ndarray,
    reference: np.ndarray,
    names: list[str],
    path: str | Path,
    title: str,
) -> Path:
    """Tracked (solid) vs reference (dashed) positions (rad) of ``names`` over ``times`` (s);
    ``tracked`` and ``reference`` are (T, len(names))."""
    plt = _pyplot()
    n = len(names)
    cols = 3
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(13, 2.3 * rows), sharex=True, constrained_layout=True)
    for k, ax in enumerate(np.ravel(axes)):
        if k >= n:
            ax.axis("off")
            continue
        ax.plot(times, reference[:, k], "--", color="0.4", lw=1.0, label="reference")
        ax.plot(times, tracked[:, k], color="tab:blue", lw=1.0, label="tracked")
        ax.set_title(names[k], fontsize=9)
        ax.grid(alpha=0.3)
    np.ravel(axes)[0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, Path(path))


def plot_hip_path(paths: dict[str, np.ndarray], reference: np.ndarray, path: str | Path, title: str) -> Path:
    """Top view (x, y, m) of the hip link's path for each rollout in ``paths`` against the
    reference's (T, 3)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    ax.plot(reference[:, 0], reference[:, 1], "--", color="0.3", lw=1.5, label="reference")
    for label, p in paths.items():
        ax.plot(p[:, 0], p[:, 1], lw=1.0, label=label)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _save(fig, Path(path))
