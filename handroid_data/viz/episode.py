"""One episode as the viewer needs it, whatever it was read from (MCAP or LeRobot dataset).

Times are float seconds since the episode's start (the first Handroid joint-state sample);
joint values are in spec order (rad, prismatic m); poses are ``position (T, 3)`` m and
``quat_wxyz (T, 4)`` in the robot base frame (= the scene's world frame); the operator's
keypoints are in the wrist frame (m) and the wrist pose in the operator's world frame.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handroid_data import topics as tp
from handroid_data.errors import HandroidError
from handroid_data.metadata_defaults import MetadataDefaults
from handroid_data.spec import SLIDE_TRAVEL, SPEC
from handroid_data.topic_map import TopicMap


class VizError(HandroidError):
    """Raised for an input the viewer cannot show: a bad path, a missing episode or stream."""


@dataclass(frozen=True)
class Series:
    """Samples ``values[k]`` at times ``t[k]`` (s since the episode start)."""

    t: np.ndarray  # (T,) float64 s
    values: np.ndarray  # (T, ...)


@dataclass(frozen=True)
class PoseSeries:
    """A pose stream: ``position (T, 3)`` m and unit ``quat_wxyz (T, 4)``, base frame."""

    t: np.ndarray
    position: np.ndarray
    quat_wxyz: np.ndarray


@dataclass(frozen=True)
class OperatorSeries:
    """Operator hand: ``keypoints (T, 21, 3)`` m in the wrist frame (MANO order), ``wrist
    (T, 4, 4)`` in the operator world frame or ``None`` if not recorded, ``valid (T,)``."""

    t: np.ndarray
    keypoints: np.ndarray
    wrist: np.ndarray | None
    valid: np.ndarray


@dataclass(frozen=True)
class EventNote:
    """One line of the episode log at time ``t`` (s); ``level`` is a Rerun text-log level."""

    t: float
    text: str
    level: str = "INFO"


@dataclass
class VizEpisode:
    """Everything one episode shows. ``joints`` (measured) is required; the rest is optional."""

    name: str
    embodiment: str  # "hand" or "humanoid", at the episode's start
    joints: Series  # (T, 27)
    commands: Series | None = None  # (T, 27) position targets
    arm: Series | None = None  # (T, 7) FR3 joints
    arm_commands: Series | None = None
    ee_pose: PoseSeries | None = None
    ee_target: PoseSeries | None = None
    object_pose: PoseSeries | None = None
    points: Series | None = None  # (T, N, 3) float32
    operator: OperatorSeries | None = None
    notes: list[EventNote] = field(default_factory=list)
    success: bool | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        """Robot frames: one per Handroid joint-state sample."""
        return len(self.joints.t)

    @property
    def duration(self) -> float:
        """Time from the first to the last joint-state sample, s (0 without samples)."""
        return float(self.joints.t[-1] - self.joints.t[0]) if self.n_frames else 0.0


def guess_embodiment(joints: np.ndarray) -> str:
    """``hand`` or ``humanoid`` from the slides' mean position (joints 9 and 26, m): the hand
    has them out at ``SLIDE_TRAVEL``, the humanoid in at 0. For dataset episodes whose sidecar
    row lacks the embodiment (MCAP recordings always have one: recorded or given)."""
    slides = [SPEC.index("m6_slide_ii"), SPEC.index("m6_slide_v")]
    return "hand" if float(np.mean(joints[:, slides])) > SLIDE_TRAVEL / 2 else "humanoid"


def _event_note(event: dict[str, Any], t0_ns: int) -> EventNote:
    kind = str(event.get("kind"))
    extra = {k: v for k, v in event.items() if k not in ("kind", "t_ns")}
    text = kind + (" " + " ".join(f"{k}={v}" for k, v in extra.items()) if extra else "")
    return EventNote((int(event["t_ns"]) - t0_ns) / 1e9, text, tp.event_level(kind, extra))


def load_mcap_episode(
    path: str | os.PathLike[str],
    name: str | None = None,
    topic_map: TopicMap | None = None,
    defaults: MetadataDefaults | None = None,
) -> VizEpisode:
    """Read an MCAP episode (``docs/recording_format.md``) into a :class:`VizEpisode`;
    ``topic_map`` and ``defaults`` read a recording of another program (see ``EpisodeReader``)."""
    from handroid_data.episode_frames import success_label
    from handroid_data.episode_reader import EpisodeReader

    reader = EpisodeReader(path, topic_map=topic_map, defaults=defaults)
    topics = reader.topics
    t_js, q, _, _ = reader.joint_states()
    if len(t_js) == 0:
        raise VizError(f"{reader.path}: {tp.JOINT_STATES}: expected at least one message, found none")
    t0 = int(t_js[0])

    def secs(t_ns: np.ndarray) -> np.ndarray:
        return (t_ns.astype(np.int64) - t0) / 1e9

    def pose(topic: str) -> PoseSeries | None:
        if topic not in topics:
            return None
        t, p, quat = reader.poses(topic)
        return PoseSeries(secs(t), p, quat)

    t_jc, c = reader.joint_commands()
    ep = VizEpisode(
        name=name or Path(reader.path).name.split(".mcap")[0],
        embodiment=reader.episode_metadata.embodiment,  # recorded or given, never guessed
        joints=Series(secs(t_js), q),
        commands=Series(secs(t_jc), c),
        ee_pose=pose(tp.EE_POSE),
        ee_target=pose(tp.EE_TARGET),
        object_pose=pose(tp.OBJECT_POSE),
        info={"path": str(reader.path), **reader.metadata},
    )
    if tp.ARM_JOINT_STATES in topics:
        t, aq, _, _ = reader.arm_joint_states()
        ep.arm = Series(secs(t), aq)
    if tp.ARM_JOINT_COMMANDS in topics:
        t, ac = reader.arm_joint_commands()
        ep.arm_commands = Series(secs(t), ac)
    if tp.OBJECT_POINTS in topics:
        t, pts = reader.points()
        ep.points = Series(secs(t), pts)
    if tp.OPERATOR_HAND in topics:
        t, kp, wrist, valid = reader.operator_hand()
        ep.operator = OperatorSeries(secs(t), kp, wrist, valid)
    events = reader.events()
    ep.notes = [_event_note(e, t0) for e in events]
    ep.success = success_label(events)  # the recording format's rule, shared with the converter
    if not reader.complete:
        ep.notes.insert(
            0, EventNote(0.0, "recording truncated (no summary); shown up to its last data", "WARN")
        )
    ep.notes[:0] = [EventNote(0.0, w, "WARN") for w in reader.warnings]
    return ep
