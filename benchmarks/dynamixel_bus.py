"""The Dynamixel backend against the bus emulator: how fast one control period's traffic goes,
what the bytes alone allow, and whether the real-time loops hold their rate.

* cycle rate: unpaced periods of :class:`envs.dynamixel_robot.DynamixelRobot` (one sync write of
  27 goals, one read of the 27 state blocks; fast sync read and plain sync read; with and without
  the mainboard's torso IMU read) at 1 Mbaud and 4 Mbaud, each against a fresh emulator
  (``handroid fake-bus``, a separate process), beside the bus time the packets need
  (:meth:`envs.dxl_bus.DynamixelBus.cycle_bytes`, 10 bits a byte, return delay 0) and the rate
  that bus time allows;
* holding the rate for ``--hold`` s (60): ``handroid record teleop`` (synthetic operator, 30 Hz,
  the hand scene) and ``handroid run`` of the shipped squat tracking policy (50 Hz, its
  reference repeated to cover the time) on the Dynamixel backend at 1 Mbaud; late ticks (more
  than two periods after their time) and the tick intervals.

The emulator and the host share this machine's CPUs (other work may be running on them); the
bus time is what a real bus needs for the same packets. Results: ``results/dynamixel_bus.json``.

    .venv/bin/python benchmarks/dynamixel_bus.py [--cycles 500] [--hold 60]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from envs.dynamixel_robot import DynamixelConfig, DynamixelRobot
from envs.fake_bus_process import FakeBusProcess
from handroid_data.spec import SPEC

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "dynamixel_bus.json"
SQUAT = ROOT / "assets" / "policies" / "track_squat"


def cycle_rate(baud: int, fast: bool, imu: bool, cycles: int) -> dict:
    """Unpaced control periods against a fresh emulator."""
    with FakeBusProcess("humanoid", baud) as bus:
        cfg = DynamixelConfig(
            port=bus.port, baud=baud, control_hz=50.0, fast_read=fast, mainboard=imu, realtime=False
        )
        robot = DynamixelRobot(cfg)
        try:
            goal = np.array(SPEC.default_pose("humanoid"))
            for _ in range(20):  # warm up
                robot.command(goal)
                robot.step()
            times = []
            start = time.perf_counter()
            for _ in range(cycles):
                t = time.perf_counter()
                robot.command(goal)
                robot.step()
                times.append(time.perf_counter() - t)
            wall = time.perf_counter() - start
            bus_s = robot.bus.cycle_seconds(fast, robot.has_imu)
            return {
                "baud": baud,
                "read": "fast sync read" if fast else "sync read",
                "imu": robot.has_imu,
                "cycles": cycles,
                "rate_hz": round(cycles / wall, 1),
                "cycle_ms_median": round(1e3 * statistics.median(times), 3),
                "cycle_ms_p99": round(1e3 * float(np.percentile(times, 99)), 3),
                "bus_bytes": robot.bus.cycle_bytes(fast, robot.has_imu),
                "bus_ms": round(1e3 * bus_s, 3),
                "bus_limited_rate_hz": round(1.0 / bus_s, 1),
                "overhead_ms": round(1e3 * (statistics.median(times) - bus_s), 3),
            }
        finally:
            robot.close()


def _repeated_squat(folder: Path, seconds: float) -> Path:
    """A copy of the squat policy folder whose reference plays the squat enough times over."""
    import shutil

    from handroid_data.reference_motion import ReferenceMotion

    out = Path(tempfile.mkdtemp(prefix="squat-repeated-")) / "track_squat"
    shutil.copytree(folder, out)
    ref = ReferenceMotion.load(folder / "reference.npz")
    times = int(np.ceil(seconds / ref.duration)) + 1
    arrays = {f.name: getattr(ref, f.name) for f in dataclasses.fields(ref)}
    arrays = {k: np.concatenate([v] * times, axis=0) for k, v in arrays.items() if isinstance(v, np.ndarray)}
    repeated = dataclasses.replace(ref, **arrays)
    repeated.save(out / "reference.npz")
    return out


def _handroid(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"}
    argv = [sys.executable, "-m", "handroid_data.cli", *args]
    return subprocess.run(argv, capture_output=True, text=True, env=env)


def hold_teleop(seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as out, FakeBusProcess("hand_fixed") as bus:
        done = _handroid(
            "record", "teleop", "--source", "synthetic", "--backend", "dynamixel", "--port", bus.port,
            "--scene", "hand_fixed", "--rate", "30", "--seconds", str(seconds), "--out", out,
        )  # fmt: skip
        if done.returncode != 0:
            return {"error": done.stderr[-500:]}
        line = done.stdout.strip().splitlines()[-1]
        ticks, late = re.search(r"(\d+) ticks \((\d+)/s\), (\d+) late", line).group(1, 3)
        tick_ms = re.search(r"loop ([\d.]+) ms/tick median, ([\d.]+) ms p99", line).groups()
        return {
            "loop": "record teleop, synthetic operator, 30 Hz, hand_fixed",
            "seconds": seconds,
            "ticks": int(ticks),
            "expected_ticks": int(round(seconds * 30)),
            "late_ticks_over_one_period": int(late),
            "tick_ms_median": float(tick_ms[0]),
            "tick_ms_p99": float(tick_ms[1]),
            "summary": line,
        }


def hold_policy(seconds: float) -> dict:
    import shutil

    folder = _repeated_squat(SQUAT, seconds)
    try:
        return _hold_policy(folder, seconds)
    finally:
        shutil.rmtree(folder.parent, ignore_errors=True)


def _hold_policy(folder: Path, seconds: float) -> dict:
    with FakeBusProcess("humanoid") as bus:
        episode = folder.parent / "run.mcap"
        done = _handroid(
            "run", "--policy", str(folder), "--backend", "dynamixel", "--port", bus.port,
            "--seconds", str(seconds), "--record", str(episode),
        )  # fmt: skip
        if done.returncode != 0:
            return {"error": done.stderr[-500:]}
        line = done.stdout.strip().splitlines()[-1]
    numbers = re.search(
        r"(\d+) ticks at ([\d.]+) Hz over ([\d.]+) s, (\d+) late by more than two periods "
        r"\(worst ([\d.]+) ms\); tick interval ([\d.]+) ms median, ([\d.]+) ms p99; "
        r"torso tilt at most ([\d.]+) deg",
        line,
    ).groups()
    keys = ("ticks", "rate_hz", "wall_s", "late_ticks_over_two_periods", "worst_late_ms")
    keys += ("interval_ms_median", "interval_ms_p99", "max_tilt_deg")
    figures = {k: float(v) for k, v in zip(keys, numbers, strict=True)}
    return {
        "loop": "handroid run track_squat (reference repeated), 50 Hz",
        "seconds": seconds,
        **figures,
        "summary": line,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=500)
    parser.add_argument("--hold", type=float, default=60.0, help="seconds each real-time loop runs")
    parser.add_argument("--skip-hold", action="store_true")
    args = parser.parse_args()
    rates = []
    for baud in (1_000_000, 4_000_000):
        for fast, imu in ((True, False), (False, False), (True, True)):
            r = cycle_rate(baud, fast, imu, args.cycles)
            rates.append(r)
            print(
                f"{baud} baud, {r['read']}{' + IMU' if imu else ''}: {r['rate_hz']:.1f} Hz "
                f"({r['cycle_ms_median']:.2f} ms median, {r['cycle_ms_p99']:.2f} ms p99); "
                f"bus {r['bus_bytes']} bytes = {r['bus_ms']:.2f} ms "
                f"-> at most {r['bus_limited_rate_hz']:.0f} Hz"
            )
    machine = {"cpus": os.cpu_count(), "load_avg_1min": round(os.getloadavg()[0], 2)}
    result = {"machine": machine, "cycle": rates}
    if not args.skip_hold:
        result["teleop_hold"] = hold_teleop(args.hold)
        print("teleop:", result["teleop_hold"].get("summary", result["teleop_hold"]))
        result["policy_hold"] = hold_policy(args.hold)
        print("policy:", result["policy_hold"].get("summary", result["policy_hold"]))
    result["machine"]["load_avg_1min_end"] = round(os.getloadavg()[0], 2)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    tmp = RESULTS.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    tmp.replace(RESULTS)
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
