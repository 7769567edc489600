"""Feasible range of each ``handroid gait plan`` parameter, measured against the documented one.

For each parameter, with the others at their defaults, a grid of values around the default is
planned (6 s walks, the planner and IK of ``gait plan``) and checked as ``gait plan`` checks it
(:meth:`policies.gait.quality.PlanReport.failures` and
:meth:`policies.gait.demands.ServoDemands.failures`). The measured range is the contiguous run of
feasible grid values that contains the default; the documented range
(:data:`policies.gait.quality.FEASIBLE_RANGES`) must lie inside it. Writes
``results/gait_ranges.json`` (every grid value with its failures) and prints a table.

    .venv/bin/python benchmarks/gait_ranges.py [--duration 6]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from envs.scenes import load_model
from policies.gait.demands import servo_demands
from policies.gait.footsteps import GaitTiming
from policies.gait.gait_ik import reference_from_plan
from policies.gait.planner import GaitParameters, plan_gait
from policies.gait.quality import FEASIBLE_RANGES, plan_report

RESULTS = Path(__file__).resolve().parent / "results"
DEFAULTS = {
    "vx": 0.05,
    "vy": 0.0,
    "yaw_rate": 0.0,
    "cycle": 1.0,
    "ratio": 2.0,
    "step_height": 0.01,
    "crouch": 0.02,
}
GRIDS = {
    "vx": np.arange(-0.10, 0.1001, 0.01),
    "vy": np.arange(-0.05, 0.0501, 0.01),
    "yaw_rate": np.arange(-1.0, 1.001, 0.2),
    "cycle": np.arange(0.6, 3.001, 0.2),
    "ratio": np.arange(0.5, 4.501, 0.5),
    "step_height": np.array([0.002, 0.003, 0.005, 0.01, 0.015, 0.02, 0.025]),
    "crouch": np.arange(0.0, 0.0501, 0.01),
}


def failures(model, values: dict[str, float], duration: float) -> list[str]:
    """What ``gait plan`` would refuse a walk with these parameters for (empty: feasible)."""
    params = GaitParameters(
        timing=GaitTiming(cycle=values["cycle"], ratio=values["ratio"]),
        step_height=values["step_height"],
        crouch=values["crouch"],
    )
    plan = plan_gait(model, params, (values["vx"], values["vy"], values["yaw_rate"]), duration)
    reference, ik = reference_from_plan(model, plan)
    return plan_report(plan, ik, reference, model).failures() + servo_demands(model, reference).failures()


def measured_range(grid: np.ndarray, feasible: list[bool], default: float) -> tuple[float, float]:
    """The contiguous run of feasible grid values around ``default`` (its nearest grid value)."""
    k = int(np.argmin(np.abs(grid - default)))
    lo = hi = k
    while lo > 0 and feasible[lo - 1]:
        lo -= 1
    while hi < len(grid) - 1 and feasible[hi + 1]:
        hi += 1
    return float(grid[lo]), float(grid[hi])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=6.0, help="plan length (s)")
    args = parser.parse_args()
    model = load_model("humanoid")
    payload: dict = {"benchmark": "gait_ranges", "duration_s": args.duration, "parameters": {}}
    print(f"{'parameter':<12} {'documented':>18} {'measured':>18}  inside")
    all_inside = True
    for name, grid in GRIDS.items():
        rows = []
        for value in grid:
            why = failures(model, {**DEFAULTS, name: float(value)}, args.duration)
            rows.append({"value": round(float(value), 4), "feasible": not why, "failures": why})
        low, high = measured_range(grid, [r["feasible"] for r in rows], DEFAULTS[name])
        doc_low, doc_high, unit = FEASIBLE_RANGES[name]
        inside = low - 1e-9 <= doc_low and doc_high <= high + 1e-9
        all_inside &= inside
        payload["parameters"][name] = {
            "unit": unit,
            "documented": [doc_low, doc_high],
            "measured": [round(low, 4), round(high, 4)],
            "documented_inside_measured": inside,
            "grid": rows,
        }
        print(f"{name:<12} {doc_low:>8g} .. {doc_high:<7g} {low:>8g} .. {high:<7g}  {inside}")
    payload["all_documented_ranges_feasible"] = all_inside
    RESULTS.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".gait_ranges.", suffix=".json", dir=RESULTS)
    with os.fdopen(fd, "w") as f:
        json.dump(payload, f, indent=1)
    os.replace(tmp, RESULTS / "gait_ranges.json")
    print(f"wrote {RESULTS / 'gait_ranges.json'}")


if __name__ == "__main__":
    main()
