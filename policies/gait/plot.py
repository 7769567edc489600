"""The classic ZMP-planning plot: CoM, desired and realised ZMP, and the support polygon over
time for x and y, plus a top view of the footprints. World frame, m, s."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from handroid_data.atomic_file import atomic_output
from policies.gait.planner import GaitPlan


def plot_zmp(
    plan: GaitPlan, path: str | Path, title: str | None = None, ik_com: np.ndarray | None = None
) -> Path:
    """Save the plot of ``plan`` to ``path`` (PNG, written atomically); ``ik_com`` (K, 3)
    optionally overlays the whole-body CoM that the IK realised."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    path = Path(path)
    t = plan.times
    polygons = plan.support_polygons()
    lo = np.array([p.min(axis=0) for p in polygons])
    hi = np.array([p.max(axis=0) for p in polygons])
    margin = plan.zmp_margins()

    fig = plt.figure(figsize=(12, 11), constrained_layout=True)
    grid = fig.add_gridspec(3, 1, height_ratios=(1.0, 1.0, 0.9))
    for row, axis in enumerate("xy"):
        ax = fig.add_subplot(grid[row, 0])
        ax.fill_between(t, lo[:, row], hi[:, row], step="post", color="0.85", label="support polygon extent")
        ax.plot(t, plan.zmp_ref[:, row], "--", color="tab:red", lw=1.4, label="desired ZMP")
        ax.plot(t, plan.lipm.zmp[:, row], color="tab:orange", lw=1.2, label="realised ZMP (LIPM)")
        ax.plot(t, plan.lipm.com[:, row], color="tab:blue", lw=1.8, label="planned CoM")
        if ik_com is not None:
            ax.plot(t, ik_com[:, row], ":", color="k", lw=1.2, label="IK whole-body CoM")
        for phase in plan.schedule.phases:
            if phase.swing is not None:
                ax.axvspan(
                    phase.start,
                    phase.end,
                    color="tab:green" if phase.swing.value == "right" else "tab:purple",
                    alpha=0.06,
                    lw=0,
                )
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{axis} (m)")
        ax.set_xlim(t[0], t[-1])
        ax.grid(alpha=0.3)
        if row == 0:
            ax.legend(loc="upper left", fontsize=8)
            ax.set_title(
                "single support shaded: purple = left foot swings, green = right foot swings", fontsize=9
            )

    top = fig.add_subplot(grid[2, 0])
    steps = [plan.schedule.phases[0].left, plan.schedule.phases[0].right, *plan.schedule.steps]
    for step in steps:
        colour = "tab:purple" if step.side.value == "left" else "tab:green"
        top.add_patch(Polygon(plan.sole.corners(step), closed=True, fill=True, alpha=0.25, color=colour))
    top.plot(plan.zmp_ref[:, 0], plan.zmp_ref[:, 1], "--", color="tab:red", lw=1.2, label="desired ZMP")
    top.plot(plan.lipm.zmp[:, 0], plan.lipm.zmp[:, 1], color="tab:orange", lw=1.0, label="realised ZMP")
    top.plot(plan.lipm.com[:, 0], plan.lipm.com[:, 1], color="tab:blue", lw=1.6, label="CoM")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.grid(alpha=0.3)
    top.legend(loc="best", fontsize=8)
    top.set_title("top view (purple = left footprints, green = right)", fontsize=9)
    fig.suptitle(
        (title + "\n" if title else "") + f"h_com = {plan.com_height:.3f} m, "
        f"min ZMP margin {margin.min() * 1e3:.1f} mm inside the support polygon",
        fontsize=11,
    )
    try:
        with atomic_output(path, "wb") as f:
            fig.savefig(f, format="png", dpi=110)
    finally:
        plt.close(fig)
    return path
