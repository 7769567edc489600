"""Teleoperation on the shared recorded hand motion (621 frames, 30 Hz) and on a still noisy hand.

* retargeting time per frame (median, p99) of this implementation and of the previous one
  (``recorders/retargeting.py`` at ``LEGACY_COMMIT``, loaded from git history), in the same
  process, interleaved frame by frame (the machine may be shared: compare the two, not runs);
* command smoothness, both implementations: per-joint change per tick (p95, p99, max) for an
  open hand held still with 1.5 mm keypoint noise (seed 0) and for the recording; the
  commands as sent (the teleop loop's servo speed limit) for this implementation;
* a closing step of the hand (open -> fist): ticks until half of the final flexion, also with
  the commands capped at 0.1 rad per tick (the recording's p99 goal, which the step goal's
  100 ms = 3 ticks then cannot meet);
* the residual per group (robot scale, mm), and whether each held pinch of the recording is a
  pinch on the robot (thumb tip within 2 cm of the finger);
* loop capacity: ticks per second of the unthrottled teleop loop (sim backend, hand_on_arm,
  retargeting + arm IK + physics), without and with MCAP recording, against the bare simulator;
* ``results/teleop_retargeting.png``: a dozen frames of the recording, the operator's hand
  beside the robot hand placed by forward kinematics of the commands sent.

Goals (issue 20): still hand p95 <= 0.02 rad; recording: no tick above a servo's speed, p99
<= 0.1 rad, pinches kept; half of a closing step within 100 ms; retargeting <= 1 ms median,
<= 2 ms p99. Results: ``results/teleop.json``.

    .venv/bin/python benchmarks/teleop.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

import numpy as np

from envs.sim_robot import SimRobot
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from handroid_data.spec import SPEC
from recorders.command_filter import servo_speed_limits, speed_limited
from recorders.human_hand import HandPose, hand_keypoints
from recorders.operator_frame import OperatorFrame
from recorders.replay_source import ReplaySource
from recorders.retarget_figure import draw_retargeting, representative_frames
from recorders.retargeting import RESIDUAL_GROUPS, Retargeter
from recorders.teleop import TeleopLoop
from recorders.wrist_mapping import WristMapper

ROOT = Path(__file__).resolve().parents[1]
HAND = ROOT.parent / "shared" / "data" / "human_hand" / "human_joint_right.npy"
RESULTS = Path(__file__).resolve().parent / "results"
LEGACY_COMMIT = "b6db450"  # the last commit of the first retargeter (issue 5), before issue 20
RATE = 30.0
ACTIVE = [SPEC.index(n) for n in SPEC.embodiment("hand").active]
FLEXION = [k for k in ACTIVE if "_flex" in SPEC.joints[k].name and not SPEC.joints[k].name.startswith("m1")]
LIMITS = servo_speed_limits()


def legacy_retargeter() -> type | None:
    """The previous ``Retargeter`` class from git history, or ``None`` (with a message) without git."""
    where = f"{LEGACY_COMMIT}:recorders/retargeting.py"
    try:
        shown = subprocess.run(
            ["git", "-C", str(ROOT), "show", where], capture_output=True, text=True, check=False
        )
    except OSError as exc:
        print(f"previous implementation not compared: git not available ({exc})")
        return None
    if shown.returncode != 0:
        print(f"previous implementation not compared: git show {where}: {shown.stderr.strip()}")
        return None
    module = types.ModuleType("legacy_retargeting")
    sys.modules[module.__name__] = module  # dataclasses look their module up
    exec(compile(shown.stdout, where, "exec"), module.__dict__)
    return module.Retargeter


def still_frames(seconds: float = 3.0, noise: float = 0.0015, seed: int = 0) -> list[OperatorFrame]:
    """An open hand held still, with Gaussian keypoint noise (m, per coordinate)."""
    rng = np.random.default_rng(seed)
    kp = hand_keypoints(HandPose(closure=(0.0,) * 5, spread=0.3))
    n = int(round(seconds * RATE))
    return [OperatorFrame(k / RATE, kp + rng.normal(0.0, noise, kp.shape), np.eye(4), True) for k in range(n)]


def step_frames(noise: float = 0.0015, seed: int = 1) -> list[OperatorFrame]:
    """An open hand for 1 s, then a fist for 1 s (the step at frame 30)."""
    rng = np.random.default_rng(seed)
    open_, fist = (hand_keypoints(HandPose(closure=(c,) * 5, spread=0.3)) for c in (0.0, 1.0))
    return [
        OperatorFrame(
            k / RATE, (open_ if k < 30 else fist) + rng.normal(0.0, noise, open_.shape), np.eye(4), True
        )
        for k in range(60)
    ]


def stream(
    rt, frames: list[OperatorFrame], limit: bool, limits: np.ndarray = LIMITS
) -> tuple[np.ndarray, list]:
    """Commands (T, 27) for frames streamed in order (``limit``: through the loop's speed limit,
    ``limits`` rad/s per joint: the servos')."""
    out, results, previous = [], [], None
    for frame in frames:
        result = rt(frame)
        q = result.targets
        if limit and previous is not None:
            q = speed_limited(previous, q, limits, 1.0 / RATE)
        out.append(q)
        results.append(result)
        previous = q
    return np.array(out), results


def smoothness(commands: np.ndarray, skip: int = 0) -> dict[str, float]:
    """Per-joint change per tick over the active joints, the worst joint's p95 / p99, the max."""
    d = np.abs(np.diff(commands[skip:, ACTIVE], axis=0))
    step = (LIMITS * (1.0 / RATE))[ACTIVE]
    return {
        "p95_rad": float(np.percentile(d, 95, axis=0).max()),
        "p99_rad": float(np.percentile(d, 99, axis=0).max()),
        "max_rad": float(d.max()),
        "ticks_over_0p3_rad": float(np.mean(d.max(axis=1) > 0.3)),
        "ticks_over_servo_speed": int(np.sum(np.any(d > step + 1e-9, axis=1))),
    }


def timing(new: Retargeter, old, frames: list[OperatorFrame], repeats: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame retargeting times (repeats, frames) in ms of both, interleaved frame by frame
    (alternating which goes first); the previous implementation's are empty without it."""
    t_new, t_old = np.zeros((repeats, len(frames))), np.zeros((repeats, len(frames) if old else 0))
    for rep in range(repeats):
        new.reset()
        if old is not None:
            old.reset()
        for k, frame in enumerate(frames):
            for rt in (new, old) if k % 2 == 0 else (old, new):
                if rt is None:
                    continue
                start = time.perf_counter()
                rt(frame)
                (t_new if rt is new else t_old)[rep, k] = (time.perf_counter() - start) * 1000.0
    return t_new, t_old


def time_figures(times: np.ndarray, prefix: str) -> dict[str, float]:
    """Median and p99 over every sample, and the p99 over frames of each frame's fastest repeat
    (what the frame costs without the preemptions of a shared machine), ms."""
    return {
        f"{prefix}ms_median": float(np.median(times)),
        f"{prefix}ms_p99": float(np.percentile(times, 99)),
        f"{prefix}ms_p99_best_of_repeats": float(np.percentile(times.min(axis=0), 99)),
    }


def half_step_ticks(commands: np.ndarray) -> dict[str, int]:
    """Ticks after the step (frame 30) until the hand's total finger flexion, and each finger
    joint, reaches half of its final change."""
    start, final = commands[29], commands[-1]
    total = (commands[:, FLEXION] - start[FLEXION]).sum(axis=1) / (final[FLEXION] - start[FLEXION]).sum()
    per_joint = [
        int(np.argmax((commands[30:, j] - start[j]) / (final[j] - start[j]) >= 0.5))
        for j in FLEXION
        if abs(final[j] - start[j]) > 0.1
    ]
    return {"hand_flexion": int(np.argmax(total[30:] >= 0.5)), "worst_joint": max(per_joint)}


def pinches(rt: Retargeter, commands: np.ndarray, results: list, held: int = 10) -> dict[str, object]:
    """Robot thumb-tip-to-finger distance (m) over the pinches the retargeter detected, once held
    ``held`` frames (the servos need that long to bring a finger 20 cm across to the thumb)."""
    flags = np.array([r.pinching for r in results])
    worst, frames, short = 0.0, 0, 0
    for f in range(4):
        run = 0
        for k in range(len(commands)):
            run = run + 1 if flags[k, f] else 0
            if run >= held:
                points = rt.robot_points(commands[k])
                worst = max(worst, float(np.linalg.norm(points[f + 2] - points[1])))
                frames += 1
            elif run and (k + 1 == len(commands) or not flags[k + 1, f]):
                short += 1
    return {"held_frames": frames, "max_distance_m": worst, "runs_shorter_than_held": short}


def mean_residuals(results: list) -> dict[str, float]:
    """Mean residual per group (mm) over the frames where the group exists (a pinch held)."""
    out = {}
    for group in RESIDUAL_GROUPS:
        values = [r.residual_mm[group] for r in results if np.isfinite(r.residual_mm[group])]
        out[group] = float(np.mean(values)) if values else float("nan")
    return out


def loop_rate(record: bool) -> tuple[float, dict]:
    robot = SimRobot("hand_on_arm", control_hz=RATE)
    with tempfile.TemporaryDirectory() as tmp:
        writer = None
        if record:
            meta = EpisodeMetadata(embodiment="hand", task="benchmark", object=None, source="replay", seed=0)
            writer = EpisodeWriter(Path(tmp) / "bench.mcap", meta).__enter__()
        try:
            loop = TeleopLoop(ReplaySource(HAND), robot, Retargeter(), WristMapper(), writer, realtime=False)
            stats = loop.run()
        finally:
            if writer is not None:
                writer.__exit__(None, None, None)
    return stats.ticks / stats.wall_s, stats.summary()


def bare_sim_rate(ticks: int) -> float:
    robot = SimRobot("hand_on_arm", control_hz=RATE)
    state = robot.read_state()
    start = time.perf_counter()
    for _ in range(ticks):
        robot.command(state.position, state.arm_position)
        robot.step()
    return ticks / (time.perf_counter() - start)


def figure(rt: Retargeter, frames: list[OperatorFrame], commands: np.ndarray, results: list) -> Path:
    keypoints = np.array([rt.operator_keypoints(f) for f in frames])
    chosen = representative_frames(keypoints, np.array([r.pinching for r in results]))
    notes = []
    for k, _ in chosen:
        r = results[k].residual_mm
        note = f"residual: fingers {r['fingers']:.0f} mm, pairs {r['finger_pairs']:.0f} mm"
        if np.isfinite(r["pinch"]):
            points = rt.robot_points(commands[k])
            f = results[k].pinching.index(True)
            note += f"\nthumb tip {np.linalg.norm(points[f + 2] - points[1]) * 1000:.0f} mm from the finger"
        notes.append(note)
    title = (
        "recorded human hand (dex-retargeting's example) -> Handroid, commands as sent at 30 Hz: "
        "operator (left of each pair), robot by forward kinematics (right)"
    )
    return draw_retargeting(
        RESULTS / "teleop_retargeting.png", keypoints, commands, chosen, notes=notes, title=title
    )


def report(result: dict) -> str:
    """The benchmark's summary, a few lines."""

    def ms(prefix: str) -> str:
        return (
            f"{result[prefix + 'ms_median']:.2f} ms median, {result[prefix + 'ms_p99']:.2f} ms p99 "
            f"({result[prefix + 'ms_p99_best_of_repeats']:.2f} ms p99 of each frame's best repeat)"
        )

    lines = [f"retargeting {ms('retarget_')}"]
    if result["legacy_commit"]:
        lines.append(f"  previous implementation, same run, interleaved: {ms('legacy_retarget_')}")
    for name in ("still_hand", "recording"):
        parts = [
            f"{k} p95 {v['p95_rad']:.3f}, p99 {v['p99_rad']:.3f}, max {v['max_rad']:.2f} rad"
            for k, v in result[name].items()
        ]
        lines.append(f"{name}: " + "; ".join(parts))
    r, p = result["residual_mm_mean"], result["pinches"]
    lines.append(
        f"residual (robot scale) fingers {r['fingers']:.1f} mm, finger pairs {r['finger_pairs']:.1f} mm, "
        f"thumb {r['thumb']:.1f} mm, pinches {r['pinch']:.1f} mm"
    )
    lines.append(
        f"held pinches: thumb tip within {p['max_distance_m'] * 1000:.1f} mm over {p['held_frames']} frames; "
        f"closing step: half in {result['closing_step_ticks_to_half']} ticks "
        f"({result['closing_step_ticks_to_half_at_0p1_rad_per_tick']} at 0.1 rad per tick)"
    )
    lines.append(
        f"loop {result['loop_ticks_per_s']:.0f} ticks/s, "
        f"{result['loop_ticks_per_s_recording']:.0f} while recording; "
        f"bare simulator {result['bare_sim_ticks_per_s']:.0f} ticks/s"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    legacy = legacy_retargeter()
    source = ReplaySource(HAND)
    recording = [source.poll(t) for t in source.t]
    still = still_frames()

    new_ms, old_ms = timing(Retargeter(), legacy() if legacy else None, recording, args.repeats)
    rt = Retargeter()
    sent, results = stream(rt, recording, limit=True)
    raw = stream(Retargeter(), recording, limit=False)[0]
    result = {
        "benchmark": "teleop",
        "frames": len(recording),
        "repeats": args.repeats,
        "legacy_commit": LEGACY_COMMIT if legacy else None,
        **time_figures(new_ms, "retarget_"),
        "retarget_iterations_median": float(np.median([r.iterations for r in results])),
        "still_hand": {"sent": smoothness(stream(Retargeter(), still, limit=True)[0], skip=30)},
        "recording": {"sent": smoothness(sent), "retargeter_output": smoothness(raw)},
        "closing_step_ticks_to_half": half_step_ticks(stream(Retargeter(), step_frames(), limit=True)[0]),
        # the goals' conflict: commands capped at the recording's p99 goal (0.1 rad per tick)
        "closing_step_ticks_to_half_at_0p1_rad_per_tick": half_step_ticks(
            stream(Retargeter(), step_frames(), limit=True, limits=np.full_like(LIMITS, 0.1 * RATE))[0]
        ),
        "residual_mm_mean": mean_residuals(results),
        "pinches": pinches(rt, sent, results),
    }
    if legacy:
        result.update(time_figures(old_ms, "legacy_retarget_"))
        result["still_hand"]["legacy"] = smoothness(stream(legacy(), still, limit=False)[0], skip=30)
        result["recording"]["legacy"] = smoothness(stream(legacy(), recording, limit=False)[0])
    rates, rec_rates, bare, summary = [], [], [], {}
    for _ in range(args.repeats):
        rate, summary = loop_rate(record=False)
        rates.append(rate)
        rec_rates.append(loop_rate(record=True)[0])
        bare.append(bare_sim_rate(len(recording)))
    result.update(
        loop_ticks_per_s=statistics.median(rates),
        loop_ticks_per_s_recording=statistics.median(rec_rates),
        bare_sim_ticks_per_s=statistics.median(bare),
        loop_vs_bare_sim=statistics.median(bare) / statistics.median(rates),
        loop_speed_limited_ticks=summary["speed_limited_ticks"],
    )
    png = figure(rt, recording, sent, results)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "teleop.json").write_text(json.dumps(result, indent=2))
    print(report(result))
    print(f"wrote {RESULTS / 'teleop.json'} and {png}")


if __name__ == "__main__":
    main()
