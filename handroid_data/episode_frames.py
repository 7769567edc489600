"""One MCAP episode as fixed-rate LeRobot frames (``docs/architecture.md`` §5.2,
``docs/dataset_format.md``).

Which streams are required follows from the recording (:class:`StreamLayout`): the Handroid
joint states and commands always; the arm, end-effector, object and operator streams when the
recording has them. Every required stream is resampled onto one grid of ``fps`` ticks
(:mod:`handroid_data.resample`): joints and positions linearly, quaternions by slerp, the point
cloud and the operator keypoints by the latest sample at or before the tick. Values are float32
in SI units (rad, m), poses ``xyz + wxyz`` in the robot base frame.

The converter relies only on ``docs/recording_format.md`` (through :class:`EpisodeReader`,
which reads any file that follows it), never on how this project's writer happens to lay
files out. Recordings of other programs are read with a topic map and metadata defaults
(``topic_map``, ``defaults``; see :class:`EpisodeReader`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handroid_data import topics as tp
from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.episode_reader import EpisodeReader
from handroid_data.errors import HandroidError
from handroid_data.feature_keys import (
    ACTION,
    EE_POSE,
    JOINT_COMMANDS,
    OBJECT_POSE,
    OPERATOR_KEYPOINTS,
    POINT_CLOUD,
    STATE,
    VELOCITY_COMMAND,
    imu_key,
)
from handroid_data.metadata_defaults import FilledMetadata, MetadataDefaults, MissingMetadataError
from handroid_data.resample import (
    ResampleError,
    hold_latest,
    interpolate_linear,
    interpolate_slerp,
    longest_gap,
    tick_grid,
)
from handroid_data.spec import JOINT_NAMES
from handroid_data.topic_map import TopicMap

POSE_NAMES: tuple[str, ...] = ("x", "y", "z", "qw", "qx", "qy", "qz")
"""Layout of a 7-D pose feature: position (m) then unit quaternion ``wxyz``."""
IMU_NAMES: tuple[str, ...] = ("qw", "qx", "qy", "qz", "wx", "wy", "wz", "ax", "ay", "az")
"""Layout of an IMU feature: orientation ``wxyz``, angular velocity (rad/s), linear
acceleration (m/s^2), in the IMU's frame."""
COMMAND_NAMES: tuple[str, ...] = ("vx", "vy", "yaw_rate")
"""Layout of the velocity-command feature (m/s, m/s, rad/s; heading frame)."""


class EpisodeSkipped(HandroidError):
    """Raised when an episode cannot become frames; the message is the reason, naming the file."""


@dataclass(frozen=True)
class StreamLayout:
    """Which optional streams a recording has; they decide the features (and the required topics).

    ``imus``: the IMUs that become features (a humanoid recording's; none otherwise);
    ``teacher``: a distillation rollout with a teacher's labels (``/teacher/joint_commands``),
    which become the ``action`` while the targets sent become ``observation.joint_commands``.
    """

    arm: bool
    ee_pose: bool
    object_pose: bool
    point_cloud: bool
    operator: bool
    velocity_command: bool = False
    teacher: bool = False
    imus: tuple[str, ...] = ()

    @classmethod
    def of(cls, reader: EpisodeReader) -> StreamLayout:
        """The layout of the recording ``reader`` holds; raises :class:`EpisodeSkipped` when only
        one of the two arm topics is present."""
        has = reader.topics.keys()
        arm_topics = [t for t in (tp.ARM_JOINT_STATES, tp.ARM_JOINT_COMMANDS) if t in has]
        if len(arm_topics) == 1:
            missing = ({tp.ARM_JOINT_STATES, tp.ARM_JOINT_COMMANDS} - set(arm_topics)).pop()
            raise EpisodeSkipped(
                f"{reader.path}: {arm_topics[0]} present but {missing} missing; "
                "expected both arm topics or neither"
            )
        return cls(
            arm=bool(arm_topics),
            ee_pose=tp.EE_POSE in has,
            object_pose=tp.OBJECT_POSE in has,
            point_cloud=tp.OBJECT_POINTS in has,
            operator=tp.OPERATOR_HAND in has,
            velocity_command=tp.VELOCITY_COMMAND in has,
            teacher=tp.TEACHER_JOINT_COMMANDS in has,
            imus=tuple(sorted(reader.imu_names())) if reader.metadata.get("embodiment") == "humanoid" else (),
        )

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of ``observation.state`` and ``action``: the arm's 7 (if any), then Handroid's 27."""
        return (ARM_JOINT_NAMES if self.arm else ()) + JOINT_NAMES

    def features(self) -> dict[str, dict[str, Any]]:
        """The LeRobot feature dict (``dtype``, ``shape``, ``names``) of these streams."""
        n = len(self.joint_names)
        out: dict[str, dict[str, Any]] = {
            STATE: {"dtype": "float32", "shape": (n,), "names": list(self.joint_names)},
            ACTION: {"dtype": "float32", "shape": (n,), "names": list(self.joint_names)},
        }
        if self.point_cloud:
            out[POINT_CLOUD] = {"dtype": "float32", "shape": (tp.POINT_COUNT, 3), "names": ["points", "xyz"]}
        if self.object_pose:
            out[OBJECT_POSE] = {"dtype": "float32", "shape": (7,), "names": list(POSE_NAMES)}
        if self.ee_pose:
            out[EE_POSE] = {"dtype": "float32", "shape": (7,), "names": list(POSE_NAMES)}
        if self.operator:
            out[OPERATOR_KEYPOINTS] = {
                "dtype": "float32",
                "shape": (tp.KEYPOINT_COUNT, 3),
                "names": ["keypoints", "xyz"],
            }
        if self.velocity_command:
            out[VELOCITY_COMMAND] = {"dtype": "float32", "shape": (3,), "names": list(COMMAND_NAMES)}
        if self.teacher:
            out[JOINT_COMMANDS] = {"dtype": "float32", "shape": (n,), "names": list(self.joint_names)}
        for name in self.imus:
            out[imu_key(name)] = {"dtype": "float32", "shape": (len(IMU_NAMES),), "names": list(IMU_NAMES)}
        return out


@dataclass
class EpisodeFrames:
    """One episode on the fps grid: ``frames[key]`` is ``(T, *shape)`` float32 per feature."""

    path: Path
    layout: StreamLayout
    frames: dict[str, np.ndarray]
    task: str
    info: dict[str, Any]
    """Episode metadata kept in the dataset's sidecar (``docs/dataset_format.md``)."""
    warnings: list[str] = field(default_factory=list)
    filled: FilledMetadata | None = None
    """Where the metadata came from, for a recording without a ``handroid`` record."""

    @property
    def n_frames(self) -> int:
        """Number of frames T in the episode."""
        return len(self.frames[STATE])


def success_label(events: list[dict[str, Any]]) -> bool | None:
    """The episode's success label (``docs/recording_format.md`` §3, Events): the ``success``
    field of the last ``success`` or ``end`` event that carries a boolean one; ``None`` if none does."""
    label: bool | None = None
    for e in events:
        if e.get("kind") in ("success", "end") and isinstance(e.get("success"), bool):
            label = e["success"]
    return label


def task_text(reader: EpisodeReader) -> str:
    """The first ``task`` event's ``text``, else the metadata ``task``; may be empty."""
    for e in reader.events():
        if e.get("kind") == "task" and isinstance(e.get("text"), str) and e["text"]:
            return e["text"]
    return str(reader.metadata.get("task") or "")


def _check_frame(reader: EpisodeReader, topic: str) -> None:
    frames = set(reader.frame_ids(topic).tolist())
    if frames != {tp.BASE_FRAME}:
        raise EpisodeSkipped(
            f"{reader.path}: {topic} header.frame_id: expected {tp.BASE_FRAME!r} (robot base) in every "
            f"message, found {sorted(frames)}"
        )


def read_episode(
    path: str | Path,
    fps: int,
    max_gap_ms: float = 100.0,
    task: str | None = None,
    topic_map: TopicMap | None = None,
    defaults: MetadataDefaults | None = None,
) -> EpisodeFrames:
    """Read ``path`` and resample it onto the ``fps`` grid. Raises :class:`EpisodeSkipped` (the
    reason names the file, the topic and what was expected) for an unreadable recording, a
    gap longer than ``max_gap_ms`` in a required stream, or streams that cannot make frames;
    :class:`MissingMetadataError` (not a skip: the caller must say more) for a recording without
    a ``handroid`` record when ``defaults`` gives no embodiment. A truncated recording is
    converted up to its last complete data, with a warning."""
    try:
        reader = EpisodeReader(path, topic_map=topic_map, defaults=defaults)
    except MissingMetadataError:
        raise
    except (HandroidError, OSError) as e:
        raise EpisodeSkipped(f"unreadable recording: {e}") from None
    layout = StreamLayout.of(reader)
    where = reader.path
    t_js, q, _, _ = reader.joint_states()
    t_jc, c = reader.joint_commands()
    times: dict[str, np.ndarray] = {tp.JOINT_STATES: t_js, tp.JOINT_COMMANDS: t_jc}
    if layout.arm:
        t_as, aq, _, _ = reader.arm_joint_states()
        t_ac, ac = reader.arm_joint_commands()
        times |= {tp.ARM_JOINT_STATES: t_as, tp.ARM_JOINT_COMMANDS: t_ac}
    if layout.point_cloud:
        t_pts, pts = reader.points()
        if pts.shape[1] != tp.POINT_COUNT:
            raise EpisodeSkipped(
                f"{where}: {tp.OBJECT_POINTS} points: expected {tp.POINT_COUNT} points a cloud, "
                f"found {pts.shape[1]}"
            )
        _check_frame(reader, tp.OBJECT_POINTS)
        times[tp.OBJECT_POINTS] = t_pts
    poses: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for topic, present in ((tp.OBJECT_POSE, layout.object_pose), (tp.EE_POSE, layout.ee_pose)):
        if present:
            _check_frame(reader, topic)
            poses[topic] = reader.poses(topic)
            times[topic] = poses[topic][0]
    if layout.operator:
        t_op, kp, _, _ = reader.operator_hand()
        times[tp.OPERATOR_HAND] = t_op
    if layout.velocity_command:
        t_vc, vc = reader.velocity_commands()
        times[tp.VELOCITY_COMMAND] = t_vc
    if layout.teacher:
        t_tc, tc = reader.teacher_joint_commands()
        times[tp.TEACHER_JOINT_COMMANDS] = t_tc
    imus = {name: reader.imu(name) for name in layout.imus}
    times |= {tp.imu_topic(name): imu[0] for name, imu in imus.items()}

    try:
        ticks = tick_grid(list(times.values()), fps)
    except ResampleError as e:
        raise EpisodeSkipped(f"{where}: {e}") from None
    max_gap_ns = round(max_gap_ms * 1e6)
    for topic, t in times.items():
        gap = longest_gap(t, int(ticks[0]), int(ticks[-1]))
        if gap.length_ns > max_gap_ns:
            raise EpisodeSkipped(
                f"{where}: {topic}: gap of {gap.length_ns / 1e6:.1f} ms after log time "
                f"{gap.start_ns / 1e9:.3f} s; expected at most --max-gap-ms {max_gap_ms:g}"
            )

    state = interpolate_linear(t_js, q, ticks)
    action = interpolate_linear(t_jc, c, ticks)
    if layout.arm:
        state = np.concatenate([interpolate_linear(t_as, aq, ticks), state], axis=1)
        action = np.concatenate([interpolate_linear(t_ac, ac, ticks), action], axis=1)
    frames: dict[str, np.ndarray] = {STATE: state.astype(np.float32), ACTION: action.astype(np.float32)}
    if layout.point_cloud:
        frames[POINT_CLOUD] = hold_latest(t_pts, pts, ticks).astype(np.float32)
    for topic, key in ((tp.OBJECT_POSE, OBJECT_POSE), (tp.EE_POSE, EE_POSE)):
        if topic in poses:
            t, p, quat = poses[topic]
            pose = [interpolate_linear(t, p, ticks), interpolate_slerp(t, quat, ticks)]
            frames[key] = np.concatenate(pose, axis=1).astype(np.float32)
    if layout.operator:
        frames[OPERATOR_KEYPOINTS] = hold_latest(t_op, kp, ticks).astype(np.float32)
    if layout.velocity_command:
        frames[VELOCITY_COMMAND] = hold_latest(t_vc, vc, ticks).astype(np.float32)
    if layout.teacher:
        frames[JOINT_COMMANDS] = frames[ACTION]
        frames[ACTION] = interpolate_linear(t_tc, tc, ticks).astype(np.float32)
    for name, (t_imu, quat, gyro, accel) in imus.items():
        parts = [
            interpolate_slerp(t_imu, quat, ticks),
            interpolate_linear(t_imu, np.hstack([gyro, accel]), ticks),
        ]
        frames[imu_key(name)] = np.concatenate(parts, axis=1).astype(np.float32)

    text = task if task else task_text(reader)
    if not text:
        raise EpisodeSkipped(
            f"{where}: task: expected a 'task' event or a non-empty metadata task; found neither "
            "(pass --task)"
        )
    warnings = list(reader.warnings)
    if not reader.complete:
        warnings.append(
            f"{where}: truncated recording (no summary/footer); converted up to its last complete data, "
            f"log time {ticks[-1] / 1e9:.3f} s ({len(ticks)} frames)"
        )
    md = reader.metadata
    info = {
        "recording": reader.path.name,
        "object": md.get("object"),
        "source": md.get("source"),
        "success": success_label(reader.events()),
        "embodiment": md.get("embodiment"),
        "seed": md.get("seed"),
        "spec_version": md.get("spec_version"),
        "task": text,
        "recording_complete": reader.complete,
        "start_log_time_ns": int(ticks[0]),
    }
    return EpisodeFrames(Path(reader.path), layout, frames, text, info, warnings, reader.filled)
