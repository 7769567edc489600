"""ZMP gait references: generation speed (planner and IK separately), reference quality and the
open-loop playback baseline.

For the default gait (vx 0.05 m/s for 12 s, cycle 1.0 s, ratio 2, step height 0.01 m, the CoM
2 cm below the default pose's, 50 frames/s), repeated and interleaved:
* planner: footsteps + desired ZMP + preview control + swing feet (``plan_gait``), frames/s;
* IK: the per-frame mink solve (12 iterations a frame, ``GaitIK.solve``), frames/s;
then, once per command (forward = the default gait, backward, turning, sidestep), the
reference's checks (ZMP margin, CoM error, stance slip), its servo demands (peak speed and
torque against the limits) and its open-loop playback through the servo model (distance
walked, time until fall, tracking errors). Rates are medians.

    .venv/bin/python benchmarks/gait.py [--repeats 3]

Writes ``benchmarks/results/gait.json`` and ``benchmarks/results/gait_zmp.png`` (the ZMP plot
of the default gait).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import mujoco

from envs.scenes import load_model
from handroid_data.reference_motion import reference_from_qpos
from policies.gait.demands import servo_demands
from policies.gait.gait_ik import GaitIK
from policies.gait.planner import GaitParameters, plan_gait
from policies.gait.playback import play_open_loop
from policies.gait.plot import plot_zmp
from policies.gait.quality import plan_report

RESULTS = Path(__file__).resolve().parent / "results"
DEFAULT_COMMAND = (0.05, 0.0, 0.0)
DURATION = 12.0
COMMANDS = {
    "forward": DEFAULT_COMMAND,
    "backward": (-0.04, 0.0, 0.0),
    "turn": (0.0, 0.0, 0.3),
    "sidestep": (0.0, 0.03, 0.0),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    model = load_model("humanoid")
    params = GaitParameters()
    plan_rates, ik_rates = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        plan = plan_gait(model, params, DEFAULT_COMMAND, DURATION)
        plan_rates.append(len(plan.times) / (time.perf_counter() - start))
        solver = GaitIK(model)
        start = time.perf_counter()
        solver.solve(plan)
        ik_rates.append(len(plan.times) / (time.perf_counter() - start))

    commands = {}
    for name, command in COMMANDS.items():
        plan = plan_gait(model, params, command, DURATION)
        ik = GaitIK(model).solve(plan)
        reference = reference_from_qpos(model, ik.qpos, plan.fps)
        report = plan_report(plan, ik, reference, model)
        playback = play_open_loop(reference)
        demands = servo_demands(model, reference)
        commands[name] = {
            "command": list(command),
            "plan": report.to_dict(),
            "servo_demands": {"peak_speed_ratio": float(demands.speed_ratio.max()),
                              "peak_torque_ratio": float(demands.torque_ratio.max()),
                              "line": demands.line()},
            "playback": playback.to_dict(),
        }  # fmt: skip
        if name == "forward":
            RESULTS.mkdir(parents=True, exist_ok=True)
            plot_zmp(
                plan,
                RESULTS / "gait_zmp.png",
                title=(
                    f"Handroid ZMP gait, default: vx {DEFAULT_COMMAND[0]} m/s, "
                    f"T_cyc {params.timing.cycle} s, "
                    f"rho {params.timing.ratio}, step height {params.step_height} m, crouch {params.crouch} m"
                ),
                ik_com=ik.com,
            )

    out = {
        "benchmark": "gait",
        "repeats": args.repeats,
        "machine": platform.processor() or platform.machine(),
        "mujoco": mujoco.__version__,
        "default_gait": {
            "command": list(DEFAULT_COMMAND),
            "duration_s": DURATION,
            "fps": params.fps,
            "cycle_s": params.timing.cycle,
            "ratio": params.timing.ratio,
            "step_height_m": params.step_height,
            "crouch_m": params.crouch,
            "step_length_m": DEFAULT_COMMAND[0] * params.timing.step,
            "ik_iterations_per_frame": GaitIK(model).settings.iterations,
        },
        "planner_frames_per_s": statistics.median(plan_rates),
        "ik_frames_per_s": statistics.median(ik_rates),
        "commands": commands,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".gait.", suffix=".json", dir=RESULTS)
    with os.fdopen(fd, "w") as f:
        json.dump(out, f, indent=2)
    os.replace(tmp, RESULTS / "gait.json")

    print(
        f"planner {out['planner_frames_per_s']:,.0f} frames/s, "
        f"IK {out['ik_frames_per_s']:,.0f} frames/s (12 iterations)"
    )
    print(
        f"{'command':<9} {'ZMP margin':>10} {'whole-body':>10} {'CoM err':>8} {'slip':>7} "
        f"{'walked':>8} {'planned':>8} "
        f"{'fall at':>8} {'joint RMS':>9} {'body RMS':>9}"
    )
    for name, r in commands.items():
        p, b = r["plan"], r["playback"]
        fall = "-" if b["time_to_fall"] is None else f"{b['time_to_fall']:.2f} s"
        print(
            f"{name:<9} {p['zmp_margin'] * 1e3:>7.1f} mm {p['multibody_zmp_margin'] * 1e3:>7.1f} mm "
            f"{p['com_error'] * 1e3:>5.2f} mm {p['stance_slip'] * 1e3:>4.2f} mm "
            f"{b['distance']:>6.3f} m {b['planned_distance']:>6.3f} m {fall:>8} {b['joint_rms']:>5.3f} rad "
            f"{b['body_pos_rms'] * 1e3:>6.1f} mm"
        )
    print(f"wrote {RESULTS / 'gait.json'} and {RESULTS / 'gait_zmp.png'}")


if __name__ == "__main__":
    main()
