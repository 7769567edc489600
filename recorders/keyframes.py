"""Keyframe motions: named joint-space poses, their arrival times, cyclic segments, and the
piecewise-linear interpolation that turns them into a dense joint-target trajectory.

A :class:`KeyframeMotion` holds

* ``keyframes``: named poses over all 27 joints (spec order; rad, m for the two slides);
* ``sequence``: entries ``(keyframe name, arrival time t in s)`` with strictly increasing times;
  a keyframe may appear in several entries;
* ``cycles``: segments ``sequence[start..end]`` (inclusive) played ``repeat`` times in all.

Cycle timing. Repetitions follow each other with the segment's own intervals; the move from
the segment's last entry back to its first entry (between two repetitions) takes the interval
between the segment's first two entries, so one repetition lasts the period
``P = (t[end] - t[start]) + (t[start + 1] - t[start])``. Repetition ``r`` (0-based) arrives at
entry ``k`` at ``t[k] + r * P``; entries after the segment are delayed by ``(repeat - 1) * P``.
One repetition, sampled at ``rate_hz`` over ``[t[start], t[start] + P)``, is the cycle's action
chunk: streaming it again and again loops the segment seamlessly.

The Temporal Interval Manager functions (:func:`set_interval`, :func:`scale_timing`) change
times only, never poses. Every function returns a new motion; a motion is immutable.

File format (JSON, ``format: handroid.keyframes/1``)::

    {"format": "handroid.keyframes/1", "embodiment": "humanoid", "rate_hz": 50,
     "joint_names": [27 spec names in spec order],
     "keyframes": [{"name": "stand", "q": [27 numbers]}],
     "sequence": [{"keyframe": "stand", "t": 0.0}],
     "cycles": [{"from": 1, "to": 6, "repeat": 4}]}
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from handroid_data.atomic_file import atomic_output
from handroid_data.errors import HandroidError
from handroid_data.spec import SPEC

FORMAT = "handroid.keyframes/1"
_N = len(SPEC.joint_names)
_LOWER = np.array([j.lower for j in SPEC.joints])
_UPPER = np.array([j.upper for j in SPEC.joints])
_TIME_EPS = 1e-9  # s: times closer than this are the same instant


class KeyframeError(HandroidError):
    """Raised for a bad keyframe file or a bad edit; the message names the field."""


@dataclass(frozen=True)
class Keyframe:
    """A named pose: 27 joint positions in spec order (rad; m for the slides)."""

    name: str
    q: tuple[float, ...]


@dataclass(frozen=True)
class SequenceEntry:
    """Keyframe ``keyframe`` reached at time ``t`` (s from the start of the motion)."""

    keyframe: str
    t: float


@dataclass(frozen=True)
class Cycle:
    """``sequence[start..end]`` (inclusive, ``start < end``) played ``repeat`` (>= 1) times in all."""

    start: int
    end: int
    repeat: int


@dataclass(frozen=True)
class KeyframeMotion:
    """A keyframe-authored motion (see the module docstring for timing and the file format)."""

    embodiment: str = "humanoid"
    rate_hz: float = 50.0
    keyframes: tuple[Keyframe, ...] = ()
    sequence: tuple[SequenceEntry, ...] = ()
    cycles: tuple[Cycle, ...] = field(default=())

    def __post_init__(self) -> None:
        check_motion(self, "keyframe motion")

    def pose(self, name: str) -> np.ndarray:
        """The pose (27,) of keyframe ``name``."""
        for k in self.keyframes:
            if k.name == name:
                return np.array(k.q)
        raise KeyframeError(f"keyframe motion: unknown keyframe {name!r}; expected one of {self.names}")

    @property
    def names(self) -> list[str]:
        """Names of the keyframes, in file order."""
        return [k.name for k in self.keyframes]

    @property
    def times(self) -> np.ndarray:
        """Arrival times (s) of the sequence entries, shape (n,)."""
        return np.array([e.t for e in self.sequence], dtype=float)

    def to_dict(self) -> dict[str, Any]:
        """The motion as the file's JSON object (``handroid.keyframes/1``, the module docstring)."""
        rate: float | int = int(self.rate_hz) if float(self.rate_hz).is_integer() else self.rate_hz
        return {
            "format": FORMAT,
            "embodiment": self.embodiment,
            "rate_hz": rate,
            "joint_names": list(SPEC.joint_names),
            "keyframes": [{"name": k.name, "q": list(k.q)} for k in self.keyframes],
            "sequence": [{"keyframe": e.keyframe, "t": e.t} for e in self.sequence],
            "cycles": [{"from": c.start, "to": c.end, "repeat": c.repeat} for c in self.cycles],
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the motion as JSON atomically (a temporary file, then a rename)."""
        path = Path(path)
        with atomic_output(path, "w") as f:
            f.write(_to_json(self.to_dict()))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> KeyframeMotion:
        """Read and validate a keyframe file; errors name the file and the field."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise KeyframeError(f"{path}: no such keyframe file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise KeyframeError(f"{path}: not a JSON keyframe file ({e})") from None
        return motion_from_dict(data, str(path))


def _to_json(d: dict[str, Any]) -> str:
    """The file text: one line per field, per keyframe, per sequence entry and per cycle."""
    lines = []
    for key, value in d.items():
        if isinstance(value, list) and key != "joint_names" and value:
            items = ",\n  ".join(json.dumps(v) for v in value)
            lines.append(f"{json.dumps(key)}: [\n  {items}\n ]")
        else:
            lines.append(f"{json.dumps(key)}: {json.dumps(value)}")
    return "{\n " + ",\n ".join(lines) + "\n}\n"


# --- parsing and validation ------------------------------------------------------------------


def _fail(where: str, field_name: str, expected: str, got: object) -> None:
    raise KeyframeError(f"{where}: field {field_name!r}: expected {expected}, got {got!r}")


def _number(where: str, name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        _fail(where, name, "a finite number", value)
    return float(value)  # type: ignore[arg-type]


def _integer(where: str, name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        _fail(where, name, "an integer", value)
    return int(value)  # type: ignore[arg-type]


def _items(where: str, name: str, value: object, keys: tuple[str, ...]) -> list[dict[str, Any]]:
    if not isinstance(value, list):
        _fail(where, name, "a list", type(value).__name__)
    for i, item in enumerate(value):  # type: ignore[arg-type]
        if not isinstance(item, dict) or set(item) != set(keys):
            found = sorted(item) if isinstance(item, dict) else type(item).__name__
            _fail(where, f"{name}[{i}]", f"an object with keys {list(keys)}", found)
    return value  # type: ignore[return-value]


def motion_from_dict(data: object, where: str = "keyframe file") -> KeyframeMotion:
    """Build a motion from the parsed JSON of a keyframe file (``where`` names it in errors)."""
    keys = ("format", "embodiment", "rate_hz", "joint_names", "keyframes", "sequence", "cycles")
    if not isinstance(data, dict):
        _fail(where, "(top level)", f"an object with keys {list(keys)}", type(data).__name__)
    missing = [k for k in keys if k not in data]  # type: ignore[operator]
    extra = sorted(set(data) - set(keys))  # type: ignore[arg-type]
    if missing or extra:
        raise KeyframeError(
            f"{where}: missing fields {missing}, unknown fields {extra}; expected {list(keys)}"
        )
    d: dict[str, Any] = data  # type: ignore[assignment]
    if d["format"] != FORMAT:
        _fail(where, "format", repr(FORMAT), d["format"])
    if d["joint_names"] != list(SPEC.joint_names):
        _fail(
            where,
            "joint_names",
            f"the {_N} spec names in spec order {list(SPEC.joint_names)}",
            d["joint_names"],
        )
    keyframes = []
    for i, k in enumerate(_items(where, "keyframes", d["keyframes"], ("name", "q"))):
        q = k["q"]
        if not isinstance(q, list) or len(q) != _N:
            _fail(where, f"keyframes[{i}].q", f"a list of {_N} numbers", q)
        keyframes.append(
            Keyframe(k["name"], tuple(_number(where, f"keyframes[{i}].q[{j}]", v) for j, v in enumerate(q)))
        )
    sequence = [
        SequenceEntry(e["keyframe"], _number(where, f"sequence[{i}].t", e["t"]))
        for i, e in enumerate(_items(where, "sequence", d["sequence"], ("keyframe", "t")))
    ]
    cycles = [
        Cycle(
            _integer(where, f"cycles[{i}].from", c["from"]),
            _integer(where, f"cycles[{i}].to", c["to"]),
            _integer(where, f"cycles[{i}].repeat", c["repeat"]),
        )
        for i, c in enumerate(_items(where, "cycles", d["cycles"], ("from", "to", "repeat")))
    ]
    rate = _number(where, "rate_hz", d["rate_hz"])
    return _checked(where, d["embodiment"], rate, keyframes, sequence, cycles)


def _checked(where, embodiment, rate, keyframes, sequence, cycles) -> KeyframeMotion:
    try:
        return KeyframeMotion(embodiment, rate, tuple(keyframes), tuple(sequence), tuple(cycles))
    except KeyframeError as e:
        raise KeyframeError(f"{where}: {str(e).removeprefix('keyframe motion: ')}") from None


def check_motion(m: KeyframeMotion, where: str) -> None:
    """Raise :class:`KeyframeError` naming the field unless ``m`` is consistent."""
    if m.embodiment not in SPEC.embodiments:
        _fail(where, "embodiment", f"one of {sorted(SPEC.embodiments)}", m.embodiment)
    if not (isinstance(m.rate_hz, int | float) and math.isfinite(m.rate_hz) and 1.0 <= m.rate_hz <= 2000.0):
        _fail(where, "rate_hz", "a rate in [1, 2000] Hz", m.rate_hz)
    seen: set[str] = set()
    for i, k in enumerate(m.keyframes):
        if not isinstance(k.name, str) or not k.name.strip() or k.name in seen:
            _fail(where, f"keyframes[{i}].name", "a non-empty name not used by another keyframe", k.name)
        seen.add(k.name)
        q = np.asarray(k.q, dtype=float)
        if q.shape != (_N,) or not np.all(np.isfinite(q)):
            _fail(where, f"keyframes[{i}].q", f"{_N} finite numbers", list(k.q))
        bad = np.flatnonzero((q < _LOWER - 1e-9) | (q > _UPPER + 1e-9))
        if bad.size:
            j = int(bad[0])
            joint = SPEC.joints[j]
            _fail(
                where,
                f"keyframes[{i}].q[{j}]",
                f"{joint.name} within [{joint.lower}, {joint.upper}]",
                float(q[j]),
            )
    last = -math.inf
    for i, e in enumerate(m.sequence):
        if e.keyframe not in seen:
            _fail(where, f"sequence[{i}].keyframe", f"one of the keyframe names {sorted(seen)}", e.keyframe)
        if not math.isfinite(e.t) or e.t < 0.0 or e.t <= last + _TIME_EPS:
            _fail(where, f"sequence[{i}].t", f"a time >= 0 s after the previous entry's {last} s", e.t)
        last = e.t
    covered: set[int] = set()
    for i, c in enumerate(m.cycles):
        if not (0 <= c.start < c.end < len(m.sequence)):
            _fail(
                where,
                f"cycles[{i}].from/to",
                f"0 <= from < to < {len(m.sequence)} (sequence length)",
                [c.start, c.end],
            )
        if c.repeat < 1:
            _fail(where, f"cycles[{i}].repeat", "an integer >= 1 (plays in all)", c.repeat)
        span = set(range(c.start, c.end + 1))
        if span & covered:
            _fail(
                where,
                f"cycles[{i}].from/to",
                "a segment that does not overlap another cycle",
                [c.start, c.end],
            )
        covered |= span


# --- the Temporal Interval Manager -------------------------------------------------------------


def _retimed(m: KeyframeMotion, times: np.ndarray) -> KeyframeMotion:
    entries = tuple(SequenceEntry(e.keyframe, float(t)) for e, t in zip(m.sequence, times, strict=True))
    return replace(m, sequence=entries)


def set_interval(m: KeyframeMotion, index: int, interval: float) -> KeyframeMotion:
    """Make entry ``index + 1`` arrive ``interval`` s after entry ``index``; every later entry
    shifts by the same amount. Poses are unchanged."""
    if not 0 <= index < len(m.sequence) - 1:
        _fail("set_interval", "index", f"0 <= index < {len(m.sequence) - 1}", index)
    if not math.isfinite(interval) or interval <= _TIME_EPS:
        _fail("set_interval", "interval", "a positive number of seconds", interval)
    t = m.times
    t[index + 1 :] += interval - (t[index + 1] - t[index])
    return _retimed(m, t)


def scale_timing(m: KeyframeMotion, first: int, last: int, factor: float) -> KeyframeMotion:
    """Scale the intervals between entries ``first .. last`` (inclusive) by ``factor``; entries
    after ``last`` shift by the change in duration. Poses are unchanged."""
    if not 0 <= first < last < len(m.sequence):
        _fail("scale_timing", "first/last", f"0 <= first < last < {len(m.sequence)}", [first, last])
    if not math.isfinite(factor) or factor <= 0.0:
        _fail("scale_timing", "factor", "a positive number", factor)
    t = m.times
    new = t.copy()
    new[first : last + 1] = t[first] + factor * (t[first : last + 1] - t[first])
    new[last + 1 :] += new[last] - t[last]
    return _retimed(m, new)


def set_poses(m: KeyframeMotion, poses: dict[str, np.ndarray]) -> KeyframeMotion:
    """A motion whose keyframes ``poses`` (name -> (27,)) are replaced; timing unchanged."""
    keyframes = tuple(
        Keyframe(k.name, tuple(float(v) for v in poses[k.name])) if k.name in poses else k
        for k in m.keyframes
    )
    return replace(m, keyframes=keyframes)


# --- cycles and interpolation ------------------------------------------------------------------


def cycle_period(m: KeyframeMotion, cycle: Cycle) -> float:
    """Duration (s) of one repetition of ``cycle``, the loop-back interval included."""
    t = m.times
    return float((t[cycle.end] - t[cycle.start]) + (t[cycle.start + 1] - t[cycle.start]))


def expand(m: KeyframeMotion) -> tuple[np.ndarray, np.ndarray]:
    """The flat timeline with every cycle unrolled: arrival times (n,) in s and poses (n, 27).

    Length: ``len(sequence) + sum((repeat - 1) * (to - from + 1))``."""
    t = m.times
    poses = [m.pose(e.keyframe) for e in m.sequence]
    by_start = {c.start: c for c in m.cycles}
    times_out: list[float] = []
    poses_out: list[np.ndarray] = []
    delay = 0.0
    i = 0
    while i < len(m.sequence):
        c = by_start.get(i)
        if c is None:
            times_out.append(t[i] + delay)
            poses_out.append(poses[i])
            i += 1
            continue
        period = cycle_period(m, c)
        for r in range(c.repeat):
            for k in range(c.start, c.end + 1):
                times_out.append(t[k] + delay + r * period)
                poses_out.append(poses[k])
        delay += (c.repeat - 1) * period
        i = c.end + 1
    return np.array(times_out), np.array(poses_out).reshape(len(times_out), _N)


def duration(m: KeyframeMotion) -> float:
    """Time (s) of the last arrival, cycles unrolled; 0 for an empty sequence."""
    return float(expand(m)[0][-1]) if m.sequence else 0.0


def pose_at(times: np.ndarray, poses: np.ndarray, t: float | np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation of ``poses`` (n, 27) arriving at ``times`` (n,) at time(s)
    ``t`` (s); before the first and after the last arrival the pose is held."""
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    out = np.stack([np.interp(tt, times, poses[:, j]) for j in range(poses.shape[1])], axis=-1)
    return out[0] if np.ndim(t) == 0 else out


def dense_trajectory(m: KeyframeMotion, rate_hz: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sample the interpolated motion every ``1 / rate_hz`` s (default the motion's rate) from
    0 s to the last arrival (included when it falls on a tick): times (T,) in s, targets (T, 27)."""
    if not m.sequence:
        raise KeyframeError("keyframe motion: field 'sequence': expected at least one entry, got none")
    rate = float(rate_hz if rate_hz is not None else m.rate_hz)
    times, poses = expand(m)
    n = int(math.floor(times[-1] * rate + 1e-6)) + 1
    t = np.arange(n) / rate
    return t, pose_at(times, poses, t)


def action_chunk(m: KeyframeMotion, cycle_index: int, rate_hz: float | None = None) -> np.ndarray:
    """One repetition of cycle ``cycle_index`` sampled at ``rate_hz`` over ``[t_from, t_from + P)``:
    targets (round(P * rate), 27) that loop seamlessly when streamed repeatedly."""
    if not 0 <= cycle_index < len(m.cycles):
        _fail("action_chunk", "cycle_index", f"0 <= index < {len(m.cycles)}", cycle_index)
    c = m.cycles[cycle_index]
    rate = float(rate_hz if rate_hz is not None else m.rate_hz)
    t = m.times[c.start : c.end + 1]
    poses = np.array([m.pose(e.keyframe) for e in m.sequence[c.start : c.end + 1]])
    period = cycle_period(m, c)
    # Close the loop: the first pose again, one first-interval after the last entry.
    times = np.append(t - t[0], period)
    poses = np.vstack([poses, poses[:1]])
    n = max(1, int(round(period * rate)))
    return pose_at(times, poses, np.arange(n) / rate)


def clip_to_limits(q: np.ndarray) -> np.ndarray:
    """``q`` (27,) clipped to the spec's joint limits."""
    return np.clip(np.asarray(q, dtype=float), _LOWER, _UPPER)


_SWAP_MODULES = {"II": "V", "V": "II", "III": "IV", "IV": "III"}
_NEGATED_PARTS = ("abd", "twist", "roll", "yaw")  # rotations about x (roll) or z (yaw) change sign


def _mirror_map() -> tuple[np.ndarray, np.ndarray]:
    """For each joint: the index of its mirror joint and the sign its value takes."""
    prefix = {"I": "m1", "II": "m2", "III": "m3", "IV": "m4", "V": "m5"}
    source = np.arange(_N)
    sign = np.ones(_N)
    for i, j in enumerate(SPEC.joints):
        name = j.name
        if j.module in _SWAP_MODULES:
            name = name.replace(prefix[j.module], prefix[_SWAP_MODULES[j.module]], 1)
        elif name.startswith("m6_slide_"):
            name = {"m6_slide_ii": "m6_slide_v", "m6_slide_v": "m6_slide_ii"}[name]
        source[i] = SPEC.index(name)
        if name.rsplit("_", 1)[-1] in _NEGATED_PARTS:
            sign[i] = -1.0
    return source, sign


_MIRROR_SOURCE, _MIRROR_SIGN = _mirror_map()


def mirror_pose(q: np.ndarray) -> np.ndarray:
    """The left/right mirror image of pose ``q`` (27,) in the torso's x-z plane: modules II <-> V
    and III <-> IV (and their slides) swap values; roll/abduction (about x) and yaw/twist (about
    z) angles change sign, flexions (about y) keep theirs."""
    q = np.asarray(q, dtype=float)
    return q[_MIRROR_SOURCE] * _MIRROR_SIGN
