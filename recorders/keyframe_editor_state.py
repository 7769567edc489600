"""What the keyframe editor edits, without any UI: the motion, the slider pose, the selection.

:class:`KeyframeEditorState` is the editor's model. The Viser page (:mod:`recorders.keyframe_editor`)
only turns clicks into calls on it and draws what it holds, so every editing rule lives (and is
tested) here. Poses are 27 joint positions in spec order (rad; m for the two slides); times in s.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from handroid_data.spec import SPEC
from recorders import keyframes as kf
from recorders.keyframes import Cycle, Keyframe, KeyframeError, KeyframeMotion, SequenceEntry

DEFAULT_INTERVAL = 0.5
"""Seconds between a newly added entry and the one before it."""


class KeyframeEditorState:
    """The motion being authored, the pose on the sliders (``pose``) and the selected entry.

    Edits go through the methods; each validates and replaces ``motion`` (an immutable
    :class:`~recorders.keyframes.KeyframeMotion`), so a failed edit leaves the state as it was.
    """

    def __init__(self, motion: KeyframeMotion | None = None, path: str | os.PathLike[str] | None = None):
        self.motion = motion if motion is not None else KeyframeMotion()
        self.path = Path(path) if path is not None else None
        self.selected: int | None = 0 if self.motion.sequence else None
        self.pose = self._default_pose()
        if self.selected is not None:
            self.select(self.selected)
        self.default_interval = DEFAULT_INTERVAL

    @classmethod
    def open(cls, path: str | os.PathLike[str], embodiment: str = "humanoid") -> KeyframeEditorState:
        """Load ``path`` if it exists, else start an empty motion that will be saved there."""
        path = Path(path)
        if path.exists():
            return cls(KeyframeMotion.load(path), path)
        return cls(KeyframeMotion(embodiment=embodiment), path)

    def _default_pose(self) -> np.ndarray:
        return np.array(SPEC.default_pose(self.motion.embodiment))

    # --- the slider pose ----------------------------------------------------------------------

    def set_joint(self, name: str, value: float) -> None:
        """Set one joint of the slider pose (clipped to the spec's limits)."""
        i = SPEC.index(name)
        joint = SPEC.joints[i]
        self.pose[i] = float(np.clip(value, joint.lower, joint.upper))

    def set_pose(self, q: np.ndarray) -> None:
        """Set the slider pose to ``q`` (27,; rad / m), clipped to the spec's limits; raises
        :class:`KeyframeError` for another shape."""
        q = np.asarray(q, dtype=float)
        if q.shape != (len(SPEC.joints),):
            raise KeyframeError(f"set_pose: q: expected shape ({len(SPEC.joints)},), got {q.shape}")
        self.pose = kf.clip_to_limits(q)

    def mirror_pose(self) -> None:
        """Mirror the slider pose left/right (:func:`recorders.keyframes.mirror_pose`)."""
        self.pose = kf.clip_to_limits(kf.mirror_pose(self.pose))

    def reset_pose(self) -> None:
        """Put the sliders at the embodiment's default pose."""
        self.pose = self._default_pose()

    # --- keyframes and the sequence ---------------------------------------------------------

    def _unique_name(self, base: str = "kf") -> str:
        names = set(self.motion.names)
        n = len(self.motion.keyframes) + 1
        while f"{base}{n}" in names:
            n += 1
        return f"{base}{n}"

    def _insert(self, keyframes: tuple[Keyframe, ...], name: str, interval: float | None) -> int:
        """Insert an entry for ``name`` after the selection (or at the end); later entries shift."""
        dt = self.default_interval if interval is None else float(interval)
        if not dt > 0.0:
            raise KeyframeError(f"add keyframe: interval: expected a positive number of seconds, got {dt}")
        seq = list(self.motion.sequence)
        at = len(seq) if self.selected is None else self.selected + 1
        t = seq[at - 1].t + dt if at > 0 else 0.0
        shifted = [replace(e, t=e.t + dt) for e in seq[at:]]
        seq = [*seq[:at], SequenceEntry(name, t), *shifted]
        cycles = tuple(
            Cycle(c.start + (c.start >= at), c.end + (c.end >= at), c.repeat) for c in self.motion.cycles
        )
        self.motion = replace(self.motion, keyframes=keyframes, sequence=tuple(seq), cycles=cycles)
        self.selected = at
        return at

    def add_keyframe(self, name: str | None = None, interval: float | None = None) -> int:
        """Make a new keyframe from the slider pose and insert it into the sequence after the
        selected entry (or at the end), ``interval`` s (default :data:`DEFAULT_INTERVAL`) after
        its predecessor; later entries shift by the same amount. Returns the new entry's index."""
        name = self._unique_name() if name is None else name.strip()
        if not name or name in self.motion.names:
            raise KeyframeError(f"add keyframe: name: expected a new non-empty name, got {name!r}")
        keyframes = (*self.motion.keyframes, Keyframe(name, tuple(float(v) for v in self.pose)))
        return self._insert(keyframes, name, interval)

    def insert_existing(self, name: str, interval: float | None = None) -> int:
        """Insert another entry of the existing keyframe ``name`` (as :meth:`add_keyframe` places it)."""
        self.motion.pose(name)
        index = self._insert(self.motion.keyframes, name, interval)
        self.pose = self.motion.pose(name)
        return index

    def _require_selection(self, what: str) -> int:
        if self.selected is None or not 0 <= self.selected < len(self.motion.sequence):
            raise KeyframeError(f"{what}: expected a selected sequence entry, got none")
        return self.selected

    def select(self, index: int) -> None:
        """Select sequence entry ``index`` and put its pose on the sliders."""
        if not 0 <= index < len(self.motion.sequence):
            raise KeyframeError(
                f"select: index: expected 0 <= index < {len(self.motion.sequence)}, got {index}"
            )
        self.selected = index
        self.pose = self.motion.pose(self.motion.sequence[index].keyframe)

    def update_keyframe(self) -> None:
        """Replace the selected entry's keyframe pose by the slider pose (every entry using it
        changes). Timing is unchanged."""
        i = self._require_selection("update keyframe")
        self.motion = kf.set_poses(self.motion, {self.motion.sequence[i].keyframe: self.pose})

    def delete_entry(self) -> None:
        """Remove the selected entry and the interval leading into it (the interval after it,
        for the first entry); later entries move earlier. A keyframe no entry uses any more is
        removed too; a cycle that loses its last two entries is dropped."""
        i = self._require_selection("delete")
        seq = list(self.motion.sequence)
        gone = seq.pop(i)
        if seq:
            dt = (gone.t - seq[i - 1].t) if i > 0 else (seq[0].t - gone.t)
            seq = seq[:i] + [replace(e, t=e.t - dt) for e in seq[i:]]
            if i == 0:
                seq[0] = replace(seq[0], t=gone.t)
        cycles = []
        for c in self.motion.cycles:
            start = c.start - (c.start > i)
            end = c.end - (c.end >= i)
            if start < end:
                cycles.append(Cycle(start, end, c.repeat))
        used = {e.keyframe for e in seq}
        keyframes = tuple(k for k in self.motion.keyframes if k.name in used or k.name != gone.keyframe)
        self.motion = replace(self.motion, keyframes=keyframes, sequence=tuple(seq), cycles=tuple(cycles))
        self.selected = min(i, len(seq) - 1) if seq else None
        if self.selected is not None:
            self.select(self.selected)

    def rename_keyframe(self, new_name: str) -> None:
        """Rename the selected entry's keyframe (and every entry that uses it)."""
        i = self._require_selection("rename")
        old = self.motion.sequence[i].keyframe
        new_name = new_name.strip()
        if not new_name or (new_name != old and new_name in self.motion.names):
            raise KeyframeError(f"rename: name: expected a new non-empty name, got {new_name!r}")
        keyframes = tuple(replace(k, name=new_name) if k.name == old else k for k in self.motion.keyframes)
        seq = tuple(replace(e, keyframe=new_name) if e.keyframe == old else e for e in self.motion.sequence)
        self.motion = replace(self.motion, keyframes=keyframes, sequence=seq)

    def move_entry(self, offset: int) -> None:
        """Swap the selected entry's keyframe with the one ``offset`` (-1 or +1) places away; the
        arrival times stay where they are (reordering changes the order of poses, not the rhythm)."""
        i = self._require_selection("reorder")
        j = i + offset
        if offset not in (-1, 1) or not 0 <= j < len(self.motion.sequence):
            raise KeyframeError(
                f"reorder: offset: expected -1 or +1 within the sequence, got {offset} at {i}"
            )
        seq = list(self.motion.sequence)
        seq[i], seq[j] = replace(seq[i], keyframe=seq[j].keyframe), replace(seq[j], keyframe=seq[i].keyframe)
        self.motion = replace(self.motion, sequence=tuple(seq))
        self.selected = j

    # --- timing (the Temporal Interval Manager) and cycles ---------------------------------

    def set_interval(self, index: int, seconds: float) -> None:
        """Entry ``index + 1`` arrives ``seconds`` after entry ``index``; later entries shift."""
        self.motion = kf.set_interval(self.motion, index, seconds)

    def scale_timing(self, first: int, last: int, factor: float) -> None:
        """Scale the intervals between entries ``first .. last`` by ``factor``
        (:func:`recorders.keyframes.scale_timing`)."""
        self.motion = kf.scale_timing(self.motion, first, last, factor)

    def set_rate(self, rate_hz: float) -> None:
        """Set the rate the motion is sampled at into a dense trajectory, Hz."""
        self.motion = replace(self.motion, rate_hz=float(rate_hz))

    def add_cycle(self, first: int, last: int, repeat: int) -> None:
        """Add a cycle: entries ``first .. last`` (inclusive) played ``repeat`` times in all; the
        cycles stay sorted by their first entry."""
        cycles = sorted(
            (*self.motion.cycles, Cycle(int(first), int(last), int(repeat))), key=lambda c: c.start
        )
        self.motion = replace(self.motion, cycles=tuple(cycles))

    def remove_cycles(self) -> None:
        """Remove every cycle."""
        self.motion = replace(self.motion, cycles=())

    def set_embodiment(self, embodiment: str) -> None:
        """Switch the embodiment; keyframes keep their 27 values, an empty motion's sliders go to
        the new default pose."""
        self.motion = replace(self.motion, embodiment=embodiment)
        if not self.motion.sequence:
            self.reset_pose()

    # --- the interpolated motion ----------------------------------------------------------------

    def duration(self) -> float:
        """Time of the last arrival, s, cycles unrolled (0 for an empty sequence)."""
        return kf.duration(self.motion)

    def pose_at(self, t: float) -> np.ndarray:
        """The interpolated pose (27,) at time ``t`` (s), cycles unrolled; the slider pose when
        the sequence is empty."""
        if not self.motion.sequence:
            return self.pose.copy()
        times, poses = kf.expand(self.motion)
        return kf.pose_at(times, poses, float(t))

    def physics_preview(self, lead_in_s: float = 0.5, hold_s: float = 1.0):
        """Simulate the motion under the actuator model
        (:func:`recorders.keyframe_playback.physics_preview`)."""
        from recorders.keyframe_playback import physics_preview

        if not self.motion.sequence:
            raise KeyframeError("physics preview: sequence: expected at least one entry, got none")
        return physics_preview(self.motion, lead_in_s=lead_in_s, hold_s=hold_s)

    # --- files and labels ------------------------------------------------------------------------

    def save(self, path: str | os.PathLike[str] | None = None) -> Path:
        """Write the motion to ``path`` (default: the file it came from) and make that its file;
        returns the path. Raises :class:`KeyframeError` when there is no path at all."""
        target = Path(path) if path is not None else self.path
        if target is None:
            raise KeyframeError("save: path: expected a file name, got none")
        self.path = self.motion.save(target)
        return self.path

    def load(self, path: str | os.PathLike[str]) -> None:
        """Replace the motion with the file at ``path``; the first entry is selected (its pose on
        the sliders), or, for an empty sequence, the default pose."""
        self.motion = KeyframeMotion.load(path)
        self.path = Path(path)
        self.selected = None
        self.pose = self._default_pose()
        if self.motion.sequence:
            self.select(0)

    def entry_labels(self) -> list[str]:
        """One label per sequence entry: ``"3: squat @ 1.500 s"``."""
        return [f"{i}: {e.keyframe} @ {e.t:.3f} s" for i, e in enumerate(self.motion.sequence)]

    def timeline_text(self) -> str:
        """A short description of the sequence, its intervals and cycles (Markdown)."""
        m = self.motion
        if not m.sequence:
            return "No keyframes yet: set the sliders and press **Add keyframe**."
        t = m.times
        lines = [
            f"{len(m.sequence)} entries, {len(m.keyframes)} keyframes, "
            f"{self.duration():.3f} s at {m.rate_hz:g} Hz"
        ]
        lines += [
            f"- {c.start}..{c.end} x{c.repeat} (period {kf.cycle_period(m, c):.3f} s)" for c in m.cycles
        ]
        if len(t) > 1:
            lines.append("intervals: " + ", ".join(f"{d:.3f}" for d in np.diff(t)))
        return "\n\n".join(lines)
