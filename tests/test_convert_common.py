"""Synthetic episodes for the conversion tests, and the resampling rules on their own.

The signals are linear in time (joints, positions) or turn at a constant rate (quaternions),
so linear interpolation and slerp reproduce them exactly at any tick; the slow streams carry
their sample number, so the zero-order hold can be checked by value.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from handroid_data.resample import (
    ResampleError,
    hold_latest,
    interpolate_linear,
    interpolate_slerp,
    longest_gap,
    tick_grid,
)

GRASP = EpisodeMetadata(embodiment="hand", task="grasp", object="mug", source="synthetic", seed=3)
KEYFRAME = EpisodeMetadata(embodiment="humanoid", task="wave", object=None, source="keyframe", seed=None)
JOINT_RATE, CLOUD_RATE, HAND_RATE = 100, 20, 30  # Hz


def joints(t: np.ndarray | float) -> np.ndarray:
    """Handroid joint positions (rad | m) at times ``t`` (s): ``(…, 27)``, linear in t."""
    t = np.asarray(t, np.float64)[..., None]
    return 0.01 * np.arange(27) + (0.1 + 0.01 * np.arange(27)) * t


def commands(t: np.ndarray | float) -> np.ndarray:
    return joints(t) + 0.05


def arm(t: np.ndarray | float) -> np.ndarray:
    t = np.asarray(t, np.float64)[..., None]
    return -0.2 * np.arange(7) + 0.3 * t


def arm_commands(t: np.ndarray | float) -> np.ndarray:
    return arm(t) - 0.01


def yaw_quat(angle: np.ndarray | float, axis: int) -> np.ndarray:
    """``wxyz`` of a rotation by ``angle`` (rad) about base axis ``axis`` (0 x, 1 y, 2 z)."""
    a = np.asarray(angle, np.float64)
    q = np.zeros((*a.shape, 4))
    q[..., 0] = np.cos(a / 2)
    q[..., 1 + axis] = np.sin(a / 2)
    return q


def ee_pose(t: np.ndarray | float) -> np.ndarray:
    """``(…, 7)`` xyz + wxyz: moving along x while turning about z at 0.5 rad/s."""
    t = np.asarray(t, np.float64)
    p = np.stack([0.3 + 0.1 * t, np.zeros_like(t), np.full_like(t, 0.5)], axis=-1)
    return np.concatenate([p, yaw_quat(0.5 * t, 2)], axis=-1)


def object_pose(t: np.ndarray | float) -> np.ndarray:
    t = np.asarray(t, np.float64)
    p = np.stack([np.full_like(t, 0.5), 0.1 * t, np.full_like(t, 0.02)], axis=-1)
    return np.concatenate([p, yaw_quat(-0.3 * t, 0)], axis=-1)


def write_grasp(
    path: Path,
    seconds: float = 2.0,
    gap: tuple[float, float] | None = None,
    success: bool = True,
    with_operator: bool = True,
    metadata: EpisodeMetadata = GRASP,
) -> Path:
    """A grasp demonstration with every stream: joints and arm at 100 Hz, ee and object poses at
    100 Hz, the object cloud at 20 Hz (cloud k is filled with k), operator keypoints at 30 Hz
    (filled with k / 1000), a torso IMU. ``gap = (t0, t1)`` drops the clouds in between."""
    schedule = [(k / JOINT_RATE, 0, k) for k in range(int(round(seconds * JOINT_RATE)) + 1)]
    schedule += [(k / CLOUD_RATE, 1, k) for k in range(int(round(seconds * CLOUD_RATE)) + 1)]
    if with_operator:
        schedule += [(k / HAND_RATE, 2, k) for k in range(int(round(seconds * HAND_RATE)) + 1)]
    with EpisodeWriter(path, metadata) as w:
        w.log_event(0.0, "start")
        w.log_event(0.0, "task", text="grasp the mug")
        for t, stream, k in sorted(schedule):  # in time order, as a recorder logs them
            if stream == 0:
                w.log_joint_states(t, joints(t), np.zeros(27), np.zeros(27))
                w.log_joint_commands(t, commands(t))
                w.log_arm_joint_states(t, arm(t), np.zeros(7), np.zeros(7))
                w.log_arm_joint_commands(t, arm_commands(t))
                e, o = ee_pose(t), object_pose(t)
                w.log_pose("/ee/pose", t, e[:3], e[3:])
                w.log_pose("/object/pose", t, o[:3], o[3:])
                w.log_imu("torso", t, [1.0, 0.0, 0.0, 0.0], np.zeros(3), [0.0, 0.0, 9.81])
            elif stream == 1 and (gap is None or not gap[0] < t < gap[1]):
                w.log_points(t, np.full((512, 3), k, np.float32))
            elif stream == 2:
                w.log_operator_hand(t, np.full((21, 3), k / 1000), np.eye(4), True)
        w.log_event(seconds, "success", success=not success)  # overruled by the later end event
        w.log_event(seconds, "end", success=success)
    return path


def write_keyframe(path: Path, seconds: float = 1.0) -> Path:
    """A humanoid keyframe playback: Handroid joints only, 50 Hz, task from the metadata."""
    with EpisodeWriter(path, KEYFRAME) as w:
        w.log_event(0.0, "start")
        for k in range(int(round(seconds * 50)) + 1):
            t = k / 50
            w.log_joint_states(t, joints(t), np.zeros(27), np.zeros(27))
            w.log_joint_commands(t, commands(t))
        w.log_event(seconds, "end")
    return path


def grid(n: int, fps: int = 30) -> np.ndarray:
    """The tick times (s) of a grid that starts at 0 s."""
    return np.rint(np.arange(n) * 1e9 / fps) / 1e9


# --- the resampling rules ------------------------------------------------------------------


def test_tick_grid_spans_the_overlap_of_all_streams() -> None:
    a = np.arange(0, 1_000_000_001, 10_000_000)  # 0 .. 1 s at 100 Hz
    b = np.arange(50_000_000, 900_000_001, 50_000_000)  # 0.05 .. 0.9 s at 20 Hz
    ticks = tick_grid([a, b], 30)
    assert ticks[0] == 50_000_000 and ticks[-1] <= 900_000_000 < ticks[-1] + 33_333_334
    np.testing.assert_array_equal(ticks, 50_000_000 + np.rint(np.arange(26) * 1e9 / 30).astype(np.int64))
    with pytest.raises(ResampleError, match="streams do not overlap"):
        tick_grid([a[:10], a[20:]], 30)
    with pytest.raises(ResampleError, match="fps: expected a positive integer, got 0"):
        tick_grid([a], 0)


def test_linear_slerp_and_hold() -> None:
    t = np.array([0, 100, 200], np.int64)
    v = np.array([[0.0, 1.0], [1.0, 3.0], [3.0, 3.0]])
    out = interpolate_linear(t, v, np.array([0, 50, 150, 200]))
    np.testing.assert_allclose(out, [[0, 1], [0.5, 2], [2, 3], [3, 3]])
    q = yaw_quat(np.array([0.0, 1.0, 2.0]), 2)
    q[1] *= -1  # the same rotation: slerp must take the short way through it
    s = interpolate_slerp(t, q, np.array([25, 100, 150]))
    np.testing.assert_allclose(s[0], yaw_quat(0.25, 2), atol=1e-12)
    np.testing.assert_allclose(s[1], q[1], atol=1e-12)
    np.testing.assert_allclose(np.abs(s[2] @ yaw_quat(1.5, 2)), 1.0, atol=1e-12)
    held = hold_latest(t, np.array([10, 20, 30]), np.array([0, 99, 100, 250]))
    assert held.tolist() == [10, 10, 20, 30]
    with pytest.raises(ResampleError, match="expected no extrapolation"):
        interpolate_linear(t, v, np.array([250]))
    with pytest.raises(ResampleError, match="expected a sample at or before the first tick"):
        hold_latest(t + 10, v, np.array([0]))


def test_longest_gap_counts_only_the_grid_span() -> None:
    t = np.array([0, 10, 20, 100, 110, 300], np.int64)
    assert longest_gap(t, 0, 110).length_ns == 80
    assert longest_gap(t, 0, 110).start_ns == 20
    assert longest_gap(t, 0, 105).length_ns == 80
    assert longest_gap(t, 100, 200).length_ns == 190  # until the first sample after the span
    assert longest_gap(t, 30, 40).length_ns == 80
