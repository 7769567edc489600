"""Simulated steps per second of each scene: the project's ``Robot`` interface vs raw ``mj_step``.

For every scene, in one process and interleaved over several repeats:
* raw: a Python loop of ``mujoco.mj_step(model, data)`` on the scene's model;
* robot@500Hz: ``SimRobot.command`` + ``SimRobot.step`` with one physics step per control
  period (the worst case for the interface: a full state read per physics step);
* robot@50Hz: the same at the usual control rate (10 physics steps per call).
Rates are physics steps per second (medians over repeats); overhead = raw / interface.

    .venv/bin/python benchmarks/sim_speed.py [--steps 4000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np

from envs.scenes import SCENE_EMBODIMENT, SCENES, load_model
from envs.sim_robot import SimRobot
from handroid_data.spec import SPEC

RESULTS = Path(__file__).resolve().parent / "results"


def raw_rate(scene: str, steps: int) -> float:
    model = load_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps / (time.perf_counter() - start)


def robot_rate(scene: str, steps: int, control_hz: float) -> float:
    robot = SimRobot(scene, control_hz=control_hz)
    targets = np.array(SPEC.default_pose(SCENE_EMBODIMENT[scene]))
    calls = max(1, steps // robot.n_substeps)
    start = time.perf_counter()
    for _ in range(calls):
        robot.command(targets)
        robot.step()
    return calls * robot.n_substeps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000, help="physics steps per measurement")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    results: dict[str, dict[str, float]] = {}
    for scene in SCENES:
        runs: dict[str, list[float]] = {"raw": [], "robot_500hz": [], "robot_50hz": []}
        for _ in range(args.repeats):
            runs["raw"].append(raw_rate(scene, args.steps))
            runs["robot_500hz"].append(robot_rate(scene, args.steps, 500.0))
            runs["robot_50hz"].append(robot_rate(scene, args.steps, 50.0))
        med = {k: statistics.median(v) for k, v in runs.items()}
        results[scene] = {
            "raw_steps_per_s": med["raw"],
            "robot_500hz_steps_per_s": med["robot_500hz"],
            "robot_50hz_steps_per_s": med["robot_50hz"],
            "overhead_500hz": med["raw"] / med["robot_500hz"],
            "overhead_50hz": med["raw"] / med["robot_50hz"],
        }
    out = {
        "benchmark": "sim_speed",
        "steps": args.steps,
        "repeats": args.repeats,
        "machine": platform.processor() or platform.machine(),
        "mujoco": mujoco.__version__,
        "scenes": results,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "sim_speed.json").write_text(json.dumps(out, indent=2))
    print(
        f"{'scene':<12} {'raw steps/s':>12} {'robot@500Hz':>12} {'ratio':>6} {'robot@50Hz':>11} {'ratio':>6}"
    )
    for scene, r in results.items():
        print(
            f"{scene:<12} {r['raw_steps_per_s']:>12,.0f} {r['robot_500hz_steps_per_s']:>12,.0f} "
            f"{r['overhead_500hz']:>6.2f} {r['robot_50hz_steps_per_s']:>11,.0f} {r['overhead_50hz']:>6.2f}"
        )
    print(f"wrote {RESULTS / 'sim_speed.json'}")


if __name__ == "__main__":
    main()
