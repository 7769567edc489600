"""Record one episode to one MCAP file (see ``docs/recording_format.md``).

The ``log_*`` methods run on the control thread and only validate (shape, finite, time order)
and queue a copy of the values; encoding, compression and I/O happen on a background thread
(:class:`~handroid_data.mcap_sink.McapSink`). While recording, the file is ``NAME.mcap.part``;
a normal close (also after an exception or Ctrl-C inside the ``with`` block) writes the summary
and renames it to ``NAME.mcap``. After a crash, ``handroid mcap recover NAME.mcap.part NAME.mcap``
rebuilds a complete file from every chunk that reached the disk.

Times are float seconds (any fixed epoch, e.g. episode start); the file stores
``round(t * 1e9)`` ns. Positions in m, angles in rad, quaternions ``wxyz``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from handroid_data import topics as tp
from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.episode_metadata import SOURCES, EpisodeMetadata
from handroid_data.errors import RecordingError
from handroid_data.mcap_sink import McapSink
from handroid_data.spec import JOINT_NAMES, SPEC

__all__ = ["SOURCES", "EpisodeMetadata", "EpisodeWriter", "part_path"]

_N = len(JOINT_NAMES)
_NA = len(ARM_JOINT_NAMES)


def part_path(path: str | os.PathLike[str]) -> Path:
    """The name a recording has while it is being written: ``NAME.mcap.part``."""
    p = Path(path)
    return p.with_name(p.name + ".part")


class EpisodeWriter:
    """Context manager writing one episode.

    ``chunk_interval_s`` (at most 0.5 s) bounds what a killed process loses; ``fsync=True``
    also forces each chunk to the disk (power-loss safety, costs I/O on the sink thread).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        metadata: EpisodeMetadata,
        *,
        chunk_interval_s: float = 0.25,
        fsync: bool = False,
        overwrite: bool = False,
    ) -> None:
        if not isinstance(metadata, EpisodeMetadata):
            raise RecordingError(f"{path}: metadata: expected EpisodeMetadata, got {type(metadata).__name__}")
        if not 0.0 < chunk_interval_s <= 0.5:
            raise RecordingError(
                f"{path}: chunk_interval_s: expected 0 < value <= 0.5 s, got {chunk_interval_s}"
            )
        self.path = Path(path)
        self.part = part_path(self.path)
        self.metadata = metadata
        if self.path.exists() and not overwrite:
            raise RecordingError(f"{self.path}: already exists; expected a new file name (or overwrite=True)")
        try:
            self._file = open(self.part, "wb" if overwrite else "xb")
        except FileExistsError:
            raise RecordingError(
                f"{self.part}: an unfinished recording is in the way; recover it "
                f"(handroid mcap recover {self.part} OUT) or remove it"
            ) from None
        self._sink = McapSink(self._file, metadata.to_record(), chunk_interval_s, fsync)
        self._last: dict[str, int] = {}
        self._point_count: int | None = None
        self._closed = False
        self.messages_logged = 0
        self._registered: set[str] = set()
        self._register(tp.JOINT_STATES, tp.JOINT_STATE, _joint_state_builder(JOINT_NAMES))
        self._register(tp.JOINT_COMMANDS, tp.JOINT_STATE, _joint_command_builder(JOINT_NAMES))
        self._register(tp.ARM_JOINT_STATES, tp.JOINT_STATE, _joint_state_builder(ARM_JOINT_NAMES))
        self._register(tp.ARM_JOINT_COMMANDS, tp.JOINT_STATE, _joint_command_builder(ARM_JOINT_NAMES))
        for topic in tp.POSE_TOPICS:
            self._register(topic, tp.POSE_STAMPED, tp.pose_msg)
        self._register(tp.OBJECT_POINTS, tp.POINT_CLOUD2, tp.points_msg)
        self._register(tp.OPERATOR_HAND, tp.OPERATOR_HAND_SCHEMA, tp.operator_hand_msg)
        self._register(tp.EVENTS, tp.EVENT_SCHEMA, _event_builder)
        self._register(tp.TEACHER_JOINT_COMMANDS, tp.JOINT_STATE, _joint_command_builder(JOINT_NAMES))
        self._register(tp.VELOCITY_COMMAND, tp.TWIST_STAMPED, tp.velocity_command_msg)

    # --- context manager ------------------------------------------------------------------

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Write what is queued, the summary and the footer; rename ``.part`` to the final name."""
        if self._closed:
            return
        self._closed = True
        self._sink.close()
        self._file.close()
        if self._sink.error is not None:
            raise RecordingError(
                f"{self.part}: writing failed ({self._sink.error!r}); the file was left as is, "
                f"recover it with 'handroid mcap recover {self.part} {self.path}'"
            ) from self._sink.error
        os.replace(self.part, self.path)

    @property
    def backlog(self) -> int:
        """Messages logged but not yet written by the background thread."""
        return self._sink.backlog

    # --- the log calls (control thread) -----------------------------------------------------

    def log_joint_states(self, t: float, position: Any, velocity: Any, effort: Any) -> None:
        """The 27 Handroid joints in spec order: position (rad | m), velocity (rad/s | m/s),
        effort (N*m | N)."""
        topic = tp.JOINT_STATES
        t_ns = self._stamp(topic, t)
        args = (
            self._array(topic, "position", position, (_N,)),
            self._array(topic, "velocity", velocity, (_N,)),
        )
        self._put(topic, t_ns, (*args, self._array(topic, "effort", effort, (_N,))))

    def log_joint_commands(self, t: float, position: Any) -> None:
        """The 27 joint position targets actually sent (the action), spec order, rad | m."""
        topic = tp.JOINT_COMMANDS
        self._put(topic, self._stamp(topic, t), (self._array(topic, "position", position, (_N,)),))

    def log_teacher_joint_commands(self, t: float, position: Any) -> None:
        """The 27 position targets a teacher policy would send at ``t`` (its label for the state
        logged at ``t``; a distillation rollout), spec order, rad | m."""
        topic = tp.TEACHER_JOINT_COMMANDS
        self._put(topic, self._stamp(topic, t), (self._array(topic, "position", position, (_N,)),))

    def log_velocity_command(self, t: float, command: Any) -> None:
        """The humanoid's velocity command in force from ``t``: vx, vy (m/s) and yaw rate
        (rad/s) in the heading frame (the torso's yaw)."""
        topic = tp.VELOCITY_COMMAND
        self._put(topic, self._stamp(topic, t), (self._array(topic, "command", command, (3,)),))

    def log_arm_joint_states(self, t: float, position: Any, velocity: Any, effort: Any) -> None:
        """The 7 arm joints in ``ARM_JOINT_NAMES`` order: rad, rad/s, N*m."""
        topic = tp.ARM_JOINT_STATES
        t_ns = self._stamp(topic, t)
        args = (
            self._array(topic, "position", position, (_NA,)),
            self._array(topic, "velocity", velocity, (_NA,)),
        )
        self._put(topic, t_ns, (*args, self._array(topic, "effort", effort, (_NA,))))

    def log_arm_joint_commands(self, t: float, position: Any) -> None:
        """The 7 arm joint position targets sent, rad."""
        topic = tp.ARM_JOINT_COMMANDS
        self._put(topic, self._stamp(topic, t), (self._array(topic, "position", position, (_NA,)),))

    def log_pose(
        self, topic: str, t: float, position_xyz: Any, quat_wxyz: Any, frame_id: str = tp.BASE_FRAME
    ) -> None:
        """A pose on ``/ee/pose``, ``/ee/target`` or ``/object/pose``: position (m) and unit
        quaternion (wxyz) of the body in ``frame_id`` (default: robot base)."""
        if topic not in tp.POSE_TOPICS:
            raise RecordingError(
                f"{self.part}: log_pose topic: expected one of {list(tp.POSE_TOPICS)}, got {topic!r}"
            )
        t_ns = self._stamp(topic, t)
        pos = self._array(topic, "position_xyz", position_xyz, (3,))
        self._put(
            topic, t_ns, (pos, self._quaternion(topic, "quat_wxyz", quat_wxyz), self._frame(topic, frame_id))
        )

    def log_points(self, t: float, points: Any, frame_id: str = tp.BASE_FRAME) -> None:
        """The object's surface cloud (N, 3) in m (N = 512 canonically; constant in an episode),
        stored as float32 in ``frame_id`` (default: robot base)."""
        topic = tp.OBJECT_POINTS
        t_ns = self._stamp(topic, t)
        n = self._point_count
        pts = self._array(topic, "points", points, (n if n is not None else -1, 3), np.float32)
        if pts.shape[0] == 0:
            raise RecordingError(
                f"{self.part}: {topic} points: expected at least one point, got shape {pts.shape}"
            )
        self._put(topic, t_ns, (pts, self._frame(topic, frame_id)))
        self._point_count = pts.shape[0]

    def log_operator_hand(self, t: float, keypoints: Any, wrist: Any, valid: bool) -> None:
        """Operator hand as received: 21 keypoints (21, 3) in the wrist frame (m), the wrist's
        4x4 pose in the operator world frame (m), and the tracker's valid flag."""
        topic = tp.OPERATOR_HAND
        t_ns = self._stamp(topic, t)
        kp = self._array(topic, "keypoints", keypoints, (tp.KEYPOINT_COUNT, 3))
        w = self._array(topic, "wrist", wrist, (4, 4))
        if not isinstance(valid, bool | np.bool_):
            raise RecordingError(f"{self.part}: {topic} valid: expected a bool, got {type(valid).__name__}")
        self._put(topic, t_ns, (kp, w, bool(valid)))

    def log_imu(
        self, name: str, t: float, quat_wxyz: Any, angular_velocity: Any, linear_acceleration: Any
    ) -> None:
        """IMU ``name`` on ``/imu/NAME``: orientation (wxyz, unit), angular velocity (rad/s) and
        linear acceleration (m/s^2), all in the IMU's own frame (frame id = NAME)."""
        try:
            topic = tp.imu_topic(name)
        except (ValueError, TypeError) as e:
            raise RecordingError(f"{self.part}: log_imu name: {e}") from None
        if topic not in self._registered:
            self._register(topic, tp.IMU, _imu_builder(name))
        t_ns = self._stamp(topic, t)
        q = self._quaternion(topic, "quat_wxyz", quat_wxyz)
        w = self._array(topic, "angular_velocity", angular_velocity, (3,))
        self._put(topic, t_ns, (q, w, self._array(topic, "linear_acceleration", linear_acceleration, (3,))))

    def log_event(self, t: float, kind: str, **fields: Any) -> None:
        """An episode event (``handroid_msgs/msg/EpisodeEvent``, the fields as JSON).

        Kinds and their fields: ``start``; ``end`` (optional
        ``success: bool``); ``success`` (``success: bool``); ``embodiment_switch``
        (``embodiment``: a spec embodiment); ``task`` (``text: str``). Extra JSON fields are kept."""
        topic = tp.EVENTS
        if kind not in tp.EVENT_KINDS:
            raise RecordingError(
                f"{self.part}: {topic} kind: expected one of {list(tp.EVENT_KINDS)}, got {kind!r}"
            )
        if "kind" in fields or "t_ns" in fields:
            raise RecordingError(f"{self.part}: {topic} fields: 'kind' and 't_ns' are reserved")
        _check_event_fields(self.part, kind, fields)
        t_ns = self._stamp(topic, t, strict=False)
        try:
            msg = tp.event_msg(t_ns, kind, fields)
        except (TypeError, ValueError) as e:
            raise RecordingError(
                f"{self.part}: {topic} fields: expected JSON-serialisable values ({e})"
            ) from None
        self._put(topic, t_ns, (msg,))

    # --- validation helpers -------------------------------------------------------------------

    def _register(self, topic: str, schema: tp.MessageSchema, builder: Callable[..., Any]) -> None:
        self._registered.add(topic)
        self._sink.register(topic, schema, builder)

    def _put(self, topic: str, t_ns: int, args: tuple[Any, ...]) -> None:
        if self._closed:
            raise RecordingError(f"{self.path}: {topic}: the recording is closed")
        if self._sink.error is not None:
            raise RecordingError(f"{self.part}: {topic}: the writer thread failed: {self._sink.error!r}")
        self._sink.put(topic, t_ns, args)
        self._last[topic] = t_ns
        self.messages_logged += 1

    def _stamp(self, topic: str, t: float, strict: bool = True) -> int:
        try:
            t_f = float(t)
        except (TypeError, ValueError):
            raise RecordingError(f"{self.part}: {topic} t: expected float seconds, got {t!r}") from None
        if not (t_f >= 0.0 and t_f < 1.8e10):  # rejects NaN too; 1.8e10 s ~ the uint64 ns range
            raise RecordingError(f"{self.part}: {topic} t: expected finite seconds >= 0, got {t!r}")
        t_ns = round(t_f * 1e9)
        last = self._last.get(topic)
        if last is not None and (t_ns < last or (strict and t_ns == last)):
            order = "increasing" if strict else "non-decreasing"
            raise RecordingError(
                f"{self.part}: {topic} t: expected {order} times, got {t_ns} ns after {last} ns"
            )
        return t_ns

    def _array(
        self, topic: str, field: str, value: Any, shape: tuple[int, ...], dtype: type = np.float64
    ) -> np.ndarray:
        try:
            a = np.array(value, dtype=dtype)  # a copy: the caller may reuse its buffer
        except (TypeError, ValueError) as e:
            raise RecordingError(
                f"{self.part}: {topic} {field}: expected numbers of shape {shape} ({e})"
            ) from None
        if a.ndim != len(shape) or any(s not in (-1, d) for s, d in zip(shape, a.shape, strict=True)):
            dims = ["N" if s == -1 else str(s) for s in shape]
            want = f"({dims[0]},)" if len(dims) == 1 else f"({', '.join(dims)})"
            raise RecordingError(f"{self.part}: {topic} {field}: expected shape {want}, got {a.shape}")
        if not np.isfinite(a).all():
            bad = np.argwhere(~np.isfinite(a))[0].tolist()
            raise RecordingError(
                f"{self.part}: {topic} {field}: expected finite values, got {a[tuple(bad)]} at index {bad}"
            )
        return a

    def _quaternion(self, topic: str, field: str, value: Any) -> np.ndarray:
        q = self._array(topic, field, value, (4,))
        norm = float(np.sqrt(q @ q))
        if abs(norm - 1.0) > 1e-3:
            raise RecordingError(
                f"{self.part}: {topic} {field}: expected a unit quaternion (wxyz), got norm {norm:.6g}"
            )
        return q

    def _frame(self, topic: str, frame_id: Any) -> str:
        if not isinstance(frame_id, str) or not frame_id:
            raise RecordingError(
                f"{self.part}: {topic} frame_id: expected a non-empty string, got {frame_id!r}"
            )
        return frame_id


def _check_event_fields(where: Path, kind: str, fields: dict[str, Any]) -> None:
    need: dict[str, tuple[type, ...]] = {
        "success": {"success": (bool,)},
        "embodiment_switch": {"embodiment": (str,)},
        "task": {"text": (str,)},
    }.get(kind, {})
    if kind == "end" and "success" in fields:
        need = {"success": (bool,)}
    for key, types in need.items():
        if not isinstance(fields.get(key), types):
            raise RecordingError(
                f"{where}: {tp.EVENTS} {kind} event: field {key!r}: expected {types[0].__name__}, "
                f"got {fields.get(key)!r}"
            )
    if kind == "embodiment_switch" and fields["embodiment"] not in SPEC.embodiments:
        raise RecordingError(
            f"{where}: {tp.EVENTS} embodiment_switch: expected one of {sorted(SPEC.embodiments)}, "
            f"got {fields['embodiment']!r}"
        )


def _joint_state_builder(names: tuple[str, ...]) -> Callable[..., dict[str, Any]]:
    return lambda t_ns, p, v, e: tp.joint_state_msg(t_ns, names, p, v, e)


def _joint_command_builder(names: tuple[str, ...]) -> Callable[..., dict[str, Any]]:
    return lambda t_ns, p: tp.joint_state_msg(t_ns, names, p, None, None)


def _imu_builder(name: str) -> Callable[..., dict[str, Any]]:
    return lambda t_ns, q, w, a: tp.imu_msg(t_ns, name, q, w, a)


def _event_builder(t_ns: int, msg: dict[str, Any]) -> dict[str, Any]:
    return msg
