"""The velocity issue's goals, measured for a teacher and its students on ``SimRobot``.

For each ``NAME=DIR`` policy folder (a velocity policy or a distilled student), with the
issue's randomised physics and pushes (``Randomization()``'s ranges, the same for every policy,
whatever it was trained with), seeds ``SeedSequence([7919002, seed, c, i])``
(disjoint from training and from the distillation rollouts):

* ``goal``: vx = 0.2 m/s for ``--goal-episodes`` episodes of ``--goal-seconds`` (the issue: error
  <= 0.03 m/s, no falls in 20 episodes of 20 s);
* ``grid``: every command of vx in {0, 0.1, 0.2, 0.3} m/s x vy in {-0.1, 0.1} m/s x yaw rate in
  {-0.5, 0.5} rad/s, ``--grid-episodes`` episodes of ``--grid-seconds`` each (the issue: error
  <= 0.05 m/s, yaw <= 0.1 rad/s, no falls).

Each evaluation is :func:`policies.velocity.evaluate.evaluate_velocity` (its folder under
``benchmarks/results/velocity_grid/NAME/``). The summary, ``benchmarks/results/velocity_grid.json``
(stem ``--summary``)
and ``.png``, has per policy the goal figures, the grid's worst and mean errors and falls, and
each policy's grid mean error relative to the first one (the teacher).

    .venv/bin/python benchmarks/velocity_grid.py teacher=assets/policies/velocity
        student=assets/policies/velocity_student student_bc=assets/policies/velocity_student/bc

(one command line).
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np
import torch

from envs.randomization import Randomization
from policies.velocity.evaluate import evaluate_velocity

RESULTS = Path(__file__).resolve().parent / "results"
GRID = [np.array(c) for c in itertools.product((0.0, 0.1, 0.2, 0.3), (-0.1, 0.1), (-0.5, 0.5))]
GOAL = np.array([0.2, 0.0, 0.0])


def summarise(goal: dict, grid: dict) -> dict:
    """The issue's figures from the two result payloads."""
    rows = grid["commands"]
    g = goal["commands"][0]

    def worst(key: str) -> float | None:
        values = [r[key] for r in rows if r[key] is not None]
        return max(values) if values else None

    errors = [r["velocity_error_m_s"] for r in rows if r["velocity_error_m_s"] is not None]
    return {
        "goal_velocity_error_m_s": g["velocity_error_m_s"],
        "goal_falls": g["falls"],
        "goal_episodes": g["episodes"],
        "goal_step_frequency_hz": g["step_frequency_hz"],
        "grid_max_velocity_error_m_s": worst("velocity_error_m_s"),
        "grid_mean_velocity_error_m_s": float(np.mean(errors)) if errors else None,
        "grid_max_yaw_rate_error_rad_s": worst("yaw_rate_error_rad_s"),
        "grid_falls": sum(r["falls"] for r in rows),
        "grid_episodes": sum(r["episodes"] for r in rows),
    }


def plot(summary: dict, path: Path) -> None:
    """Per grid command, each policy's velocity error (bars) with the goal line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary["policies"])
    fig, ax = plt.subplots(figsize=(12, 4), constrained_layout=True)
    width = 0.8 / max(len(names), 1)
    for k, name in enumerate(names):
        rows = summary["policies"][name]["grid_rows"]
        err = [r["velocity_error_m_s"] if r["velocity_error_m_s"] is not None else np.nan for r in rows]
        falls = [r["falls"] for r in rows]
        x = np.arange(len(rows)) + (k - (len(names) - 1) / 2) * width
        ax.bar(x, err, width, label=f"{name} ({sum(falls)} falls)")
    ax.axhline(0.05, color="k", ls="--", lw=0.8, label="goal 0.05 m/s")
    labels = [", ".join(f"{v:g}" for v in c) for c in GRID]
    ax.set_xticks(np.arange(len(GRID)), labels, rotation=60, fontsize=7)
    ax.set_xlabel("command vx, vy (m/s), yaw rate (rad/s)")
    ax.set_ylabel("planar velocity error (m/s)")
    ax.set_title("velocity tracking on SimRobot, randomised physics and pushes (held-out seeds)")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("policies", nargs="+", help="NAME=DIR, the first is the reference (the teacher)")
    parser.add_argument("--goal-episodes", type=int, default=20)
    parser.add_argument("--goal-seconds", type=float, default=20.0)
    parser.add_argument("--grid-episodes", type=int, default=3)
    parser.add_argument("--grid-seconds", type=float, default=12.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS / "velocity_grid")
    parser.add_argument("--summary", default="velocity_grid", help="summary file stem in benchmarks/results")
    args = parser.parse_args()
    torch.set_num_threads(1)
    summary: dict = {"seed": args.seed, "settings": {k: v for k, v in vars(args).items() if k != "out"}}
    summary["settings"]["out"] = str(args.out)
    summary["policies"] = {}
    for spec in args.policies:
        name, _, folder = spec.partition("=")
        started = time.perf_counter()
        goal = evaluate_velocity(Path(folder), [GOAL], args.goal_episodes, args.goal_seconds, args.seed,
                                 args.out / name / "goal", Randomization(), pushes=True)  # fmt: skip
        grid = evaluate_velocity(Path(folder), GRID, args.grid_episodes, args.grid_seconds, args.seed,
                                 args.out / name / "grid", Randomization(), pushes=True)  # fmt: skip
        entry = {"folder": folder, **summarise(goal, grid), "grid_rows": grid["commands"]}
        entry["eval_wall_seconds"] = round(time.perf_counter() - started, 1)
        summary["policies"][name] = entry
        print(
            f"{name}: " + ", ".join(f"{k} {v}" for k, v in entry.items() if k not in ("grid_rows", "folder"))
        )
    first = next(iter(summary["policies"].values()))
    for entry in summary["policies"].values():
        if first["grid_mean_velocity_error_m_s"] and entry["grid_mean_velocity_error_m_s"] is not None:
            entry["grid_mean_error_vs_first"] = (
                entry["grid_mean_velocity_error_m_s"] / first["grid_mean_velocity_error_m_s"]
            )
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.summary}.json").write_text(json.dumps(summary, indent=1))
    plot(summary, RESULTS / f"{args.summary}.png")
    print(f"wrote {RESULTS / args.summary}.json and .png")


if __name__ == "__main__":
    main()
