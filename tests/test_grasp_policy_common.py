"""A tiny synthetic grasp dataset for the grasp-policy tests: episodes written as MCAP by the
project's writer and converted by the project's converter (arm + Handroid joints, object pose
and a 512-point cloud around (0.5, y, 0.05) m in the base frame)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from handroid_data.convert import convert
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter

RATE = 30  # Hz, written on the dataset's grid


def joints(t: float, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Arm (7) and Handroid (27) positions (rad / m) at ``t`` s: slow sines, small amplitude."""
    arm = 0.2 * np.sin(0.8 * t + phase + np.arange(7))
    hand = 0.3 * np.sin(0.5 * t + phase + 0.1 * np.arange(27)) * (np.arange(27) % 3 != 2)
    return arm, hand


def write_episode(
    path: Path, seconds: float, phase: float, y: float, success: bool, obj: str = "apple"
) -> Path:
    meta = EpisodeMetadata(embodiment="hand", task="grasp", object=obj, source="synthetic", seed=0)
    points = np.random.default_rng(int(phase * 100)).normal(0.0, 0.03, (512, 3))
    with EpisodeWriter(path, meta) as w:
        w.log_event(0.0, "start")
        w.log_event(0.0, "task", text=f"grasp the {obj} and lift it")
        for k in range(int(round(seconds * RATE)) + 1):
            t = k / RATE
            arm, hand = joints(t, phase)
            arm_next, hand_next = joints(t + 1 / RATE, phase)
            w.log_joint_states(t, hand, np.zeros(27), np.zeros(27))
            w.log_joint_commands(t, hand_next)
            w.log_arm_joint_states(t, arm, np.zeros(7), np.zeros(7))
            w.log_arm_joint_commands(t, arm_next)
            centre = np.array([0.5, y, 0.05 + 0.02 * t])
            w.log_pose("/object/pose", t, centre, np.array([1.0, 0.0, 0.0, 0.0]))
            w.log_pose("/ee/pose", t, centre + 0.1, np.array([1.0, 0.0, 0.0, 0.0]))
            w.log_points(t, (points + centre).astype(np.float32))
        w.log_event(seconds, "end", success=success)
    return path


def make_dataset(
    tmp: Path,
    n_episodes: int = 2,
    seconds: float = 2.0,
    failed: tuple[int, ...] = (),
    objects: tuple[str, ...] = ("apple",),
) -> Path:
    """Convert ``n_episodes`` synthetic episodes into ``tmp/dataset``; episodes in ``failed`` are
    labelled unsuccessful; episode ``i`` grasps ``objects[i % len(objects)]`` (its task text)."""
    rec = tmp / "rec"
    rec.mkdir(parents=True, exist_ok=True)
    for i in range(n_episodes):
        write_episode(
            rec / f"ep{i}.mcap",
            seconds,
            phase=0.7 * i,
            y=-0.03 + 0.06 * i,
            success=i not in failed,
            obj=objects[i % len(objects)],
        )
    report = convert([rec], tmp / "dataset", fps=RATE, repo_id="local/test_grasp", progress=False)
    assert not report.skipped, report.summary()
    return tmp / "dataset"
