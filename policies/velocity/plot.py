"""Realised against commanded velocity, one panel per command (headless matplotlib)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_velocities(traces, commands: list[np.ndarray], path: Path, title: str) -> Path:
    """For each command, the first episode's realised CoM vx, vy (heading frame, m/s) and yaw
    rate (rad/s) against time, with the commanded values dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(commands)
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.2 * n + 0.6), squeeze=False, sharex=True)
    for ax, trace, command in zip(axes[:, 0], traces, commands, strict=True):
        for series, value, label, color in (
            (trace.velocity[:, 0], command[0], "vx (m/s)", "C0"),
            (trace.velocity[:, 1], command[1], "vy (m/s)", "C1"),
            (trace.yaw_rate, command[2], "yaw rate (rad/s)", "C2"),
        ):
            ax.plot(trace.times, series, color=color, lw=0.8, label=label)
            ax.axhline(value, color=color, ls="--", lw=1.0)
        if trace.fell_at is not None:
            ax.axvline(trace.fell_at, color="red", lw=1.0, label="fall")
        ax.set_title(f"command vx {command[0]:g}, vy {command[1]:g}, wz {command[2]:g}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=4, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
