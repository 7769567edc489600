"""Resampling of time series onto a fixed-rate grid.

Times are int64 nanoseconds (MCAP log time); values are arrays whose first axis is time.
Three rules, one per kind of stream:

* :func:`interpolate_linear` for joints and positions;
* :func:`interpolate_slerp` for unit quaternions (``wxyz``), along the shorter arc;
* :func:`hold_latest` for slow or event-like streams (point clouds, operator keypoints): the
  latest sample at or before each tick (zero-order hold).

The grid (:func:`tick_grid`) starts at the first instant every stream has data and ends at
the last instant every stream still has data, so every tick is bracketed by real samples of
every stream and nothing is extrapolated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from handroid_data.errors import HandroidError


class ResampleError(HandroidError):
    """Raised when streams cannot be put on a common grid (no overlap, bad input)."""


NS_PER_S = 1_000_000_000


def tick_grid(stream_times: Sequence[np.ndarray], fps: int) -> np.ndarray:
    """Ticks ``t_k = t_start + round(k * 1e9 / fps)`` ns for ``k = 0, 1, ...`` while ``t_k <=
    t_end``, where ``t_start`` is the latest first sample and ``t_end`` the earliest last sample
    over ``stream_times`` (each an increasing int64 ns array). Raises :class:`ResampleError` if
    a stream is empty or the streams do not overlap."""
    if fps <= 0:
        raise ResampleError(f"fps: expected a positive integer, got {fps}")
    if not stream_times or any(len(t) == 0 for t in stream_times):
        raise ResampleError("tick_grid: expected at least one sample in every stream")
    t_start = max(int(t[0]) for t in stream_times)
    t_end = min(int(t[-1]) for t in stream_times)
    if t_end < t_start:
        raise ResampleError(
            f"tick_grid: streams do not overlap in time (latest start {t_start} ns > earliest end {t_end} ns)"
        )
    n = int((t_end - t_start) * fps // NS_PER_S) + 1
    ticks = t_start + np.rint(np.arange(n) * (NS_PER_S / fps)).astype(np.int64)
    return ticks[ticks <= t_end]


def _brackets(t_src: np.ndarray, t_grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index ``i`` of the sample at or before each tick (clipped so ``i + 1`` exists) and the
    fraction ``w`` in [0, 1] of the way to sample ``i + 1``."""
    if len(t_src) == 0:
        raise ResampleError("interpolate: expected at least one source sample")
    if t_grid.size and (t_grid[0] < t_src[0] or t_grid[-1] > t_src[-1]):
        raise ResampleError(
            f"interpolate: ticks [{t_grid[0]}, {t_grid[-1]}] ns outside the samples "
            f"[{t_src[0]}, {t_src[-1]}] ns; expected no extrapolation"
        )
    if len(t_src) == 1:
        return np.zeros(len(t_grid), np.int64), np.zeros(len(t_grid))
    i = np.clip(np.searchsorted(t_src, t_grid, side="right") - 1, 0, len(t_src) - 2)
    dt = (t_src[i + 1] - t_src[i]).astype(np.float64)
    w = (t_grid - t_src[i]).astype(np.float64) / dt
    return i, np.clip(w, 0.0, 1.0)


def interpolate_linear(t_src: np.ndarray, values: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values (T, ...)`` at ``t_grid`` (inside the sample span); float64."""
    v = np.asarray(values, np.float64)
    i, w = _brackets(t_src, t_grid)
    if len(t_src) == 1:
        return np.repeat(v[:1], len(t_grid), axis=0)
    w = w.reshape(-1, *([1] * (v.ndim - 1)))
    return v[i] * (1.0 - w) + v[i + 1] * w


def interpolate_slerp(t_src: np.ndarray, quat_wxyz: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions ``(T, 4)`` (``wxyz``) at ``t_grid``,
    along the shorter arc (``q`` and ``-q`` are the same rotation); unit-norm float64 ``(G, 4)``.
    Where a tick falls on a sample, that sample is returned as it is (same sign)."""
    q = np.asarray(quat_wxyz, np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ResampleError(f"interpolate_slerp quat_wxyz: expected shape (T, 4), got {q.shape}")
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    i, w = _brackets(t_src, t_grid)
    if len(t_src) == 1:
        return np.repeat(q[:1], len(t_grid), axis=0)
    q0, q1 = q[i], q[i + 1]
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0.0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-9  # (almost) the same rotation: linear blend is exact enough
    safe = np.where(near, 1.0, sin_theta)
    a = np.where(near, 1.0 - w, np.sin((1.0 - w) * theta) / safe)
    b = np.where(near, w, np.sin(w * theta) / safe)
    out = a[:, None] * q0 + b[:, None] * q1
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def hold_latest(t_src: np.ndarray, values: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """Zero-order hold: for each tick, the latest sample at or before it (same dtype as ``values``).
    Every tick must be at or after the first sample."""
    if len(t_src) == 0 or (t_grid.size and t_grid[0] < t_src[0]):
        raise ResampleError("hold_latest: expected a sample at or before the first tick")
    i = np.searchsorted(t_src, t_grid, side="right") - 1
    return np.asarray(values)[i]


@dataclass(frozen=True)
class Gap:
    """The longest interval without samples of a stream over a grid span."""

    length_ns: int
    start_ns: int  # time of the sample before the gap


def longest_gap(t_src: np.ndarray, t_first: int, t_last: int) -> Gap:
    """Longest time between consecutive samples among those that cover ``[t_first, t_last]``
    (from the last sample at or before ``t_first`` to the first at or after ``t_last``, or the
    last sample if none is after)."""
    lo = max(int(np.searchsorted(t_src, t_first, side="right")) - 1, 0)
    hi = min(int(np.searchsorted(t_src, t_last, side="left")), len(t_src) - 1)
    t = t_src[lo : hi + 1]
    if len(t) < 2:
        return Gap(0, int(t[0]) if len(t) else t_first)
    d = np.diff(t)
    k = int(np.argmax(d))
    return Gap(int(d[k]), int(t[k]))
