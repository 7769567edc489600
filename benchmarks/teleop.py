"""Teleoperation speed on the shared recorded hand motion (621 frames, 30 Hz).

* retargeting time per frame (median, p99), the frames streamed in order;
* loop capacity: ticks per second of the unthrottled teleop loop (sim backend, hand_on_arm,
  retargeting + arm IK + physics), without and with MCAP recording; in the same run, the bare
  simulator (the same ticks, commands held) as the baseline it is compared with.
Medians over repeats; the goals are retargeting <= 1 ms and capacity >= 200 ticks/s (10x the
paper's 20 Hz).

    .venv/bin/python benchmarks/teleop.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from envs.sim_robot import SimRobot
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from recorders.replay_source import ReplaySource
from recorders.retargeting import Retargeter
from recorders.teleop import TeleopLoop
from recorders.wrist_mapping import WristMapper

HAND = Path(__file__).resolve().parents[2] / "shared" / "data" / "human_hand" / "human_joint_right.npy"
RESULTS = Path(__file__).resolve().parent / "results"


def retarget_times(source: ReplaySource) -> list[float]:
    rt = Retargeter()
    frames = [source.poll(t) for t in source.t]
    out = []
    for frame in frames:
        start = time.perf_counter()
        rt(frame)
        out.append((time.perf_counter() - start) * 1000.0)
    return out


def loop_rate(source: ReplaySource, record: bool) -> tuple[float, dict]:
    robot = SimRobot("hand_on_arm", control_hz=30.0)
    with tempfile.TemporaryDirectory() as tmp:
        writer = None
        if record:
            meta = EpisodeMetadata(embodiment="hand", task="benchmark", object=None, source="replay", seed=0)
            writer = EpisodeWriter(Path(tmp) / "bench.mcap", meta).__enter__()
        try:
            loop = TeleopLoop(source, robot, Retargeter(), WristMapper(), writer, realtime=False)
            stats = loop.run()
        finally:
            if writer is not None:
                writer.__exit__(None, None, None)
    return stats.ticks / stats.wall_s, stats.summary()


def bare_sim_rate(ticks: int) -> float:
    robot = SimRobot("hand_on_arm", control_hz=30.0)
    state = robot.read_state()
    start = time.perf_counter()
    for _ in range(ticks):
        robot.command(state.position, state.arm_position)
        robot.step()
    return ticks / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    source = ReplaySource(HAND)
    times, rates, rec_rates, bare = [], [], [], []
    summary = {}
    for _ in range(args.repeats):
        times += retarget_times(source)
        rate, summary = loop_rate(ReplaySource(HAND), record=False)
        rates.append(rate)
        rec_rates.append(loop_rate(ReplaySource(HAND), record=True)[0])
        bare.append(bare_sim_rate(len(source)))
    result = {
        "benchmark": "teleop",
        "frames": len(source),
        "repeats": args.repeats,
        "retarget_ms_median": float(np.median(times)),
        "retarget_ms_p99": float(np.percentile(times, 99)),
        "loop_ticks_per_s": statistics.median(rates),
        "loop_ticks_per_s_recording": statistics.median(rec_rates),
        "bare_sim_ticks_per_s": statistics.median(bare),
        "loop_vs_bare_sim": statistics.median(bare) / statistics.median(rates),
        "residual_mm_mean": summary["residual_mm_mean"],
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "teleop.json").write_text(json.dumps(result, indent=2))
    print(
        f"retargeting {result['retarget_ms_median']:.2f} ms median, {result['retarget_ms_p99']:.2f} ms p99 "
        f"(goal <= 1 ms); loop {result['loop_ticks_per_s']:.0f} ticks/s, "
        f"{result['loop_ticks_per_s_recording']:.0f} ticks/s while recording (goal >= 200); "
        f"bare simulator {result['bare_sim_ticks_per_s']:.0f} ticks/s "
        f"(loop costs {result['loop_vs_bare_sim']:.1f}x); residual {result['residual_mm_mean']:.1f} mm"
    )
    print(f"wrote {RESULTS / 'teleop.json'}")


if __name__ == "__main__":
    main()
