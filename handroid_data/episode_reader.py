"""Read one MCAP episode into numpy arrays (see ``docs/recording_format.md``).

The reader works on complete, truncated and damaged files alike: it keeps every message of
every chunk whose CRC validates, and those before the damage in a damaged chunk, and reports
the rest in :attr:`EpisodeReader.loss`. It then checks the episode strictly and raises
:class:`~handroid_data.errors.RecordingError`, naming the file, topic and field, for: a non-MCAP
file, a canonical topic with a foreign schema, a missing required topic, joint names that
disagree with the spec, NaN/inf values, and log times that do not increase.

Recordings of other programs (a ROS 2 bag): without a ``handroid`` metadata record, what it
would say comes from ``defaults`` (:mod:`handroid_data.metadata_defaults`; the embodiment must
be given), and ``topic_map`` (:mod:`handroid_data.topic_map`) says which recorded topics are
the canonical ones. Their JointState messages, and those of every mapped topic, are taken by
joint name (:mod:`handroid_data.joint_order`). What was filled in or adapted is listed in
:attr:`EpisodeReader.warnings`; a ``rosbag2`` record is read into :attr:`EpisodeReader.rosbag2`.

Arrays: times are int64 ns (MCAP log time); values float64 (points float32) in spec order;
quaternions wxyz; positions m; angles rad.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from handroid_data import topics as tp
from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.episode_metadata import EpisodeMetadata
from handroid_data.errors import RecordingError
from handroid_data.joint_order import joints_by_name
from handroid_data.joint_state_batch import joint_states
from handroid_data.mcap_scan import ChannelRecord, LossReport, RawMessage, resolve_recording, scan_mcap
from handroid_data.metadata_defaults import FilledMetadata, MetadataDefaults, fill_metadata
from handroid_data.ros2_codec import Ros2Codec
from handroid_data.rosbag2_metadata import ROSBAG2_METADATA_NAME, Rosbag2Info, parse_rosbag2_record
from handroid_data.spec import JOINT_NAMES, SPEC
from handroid_data.topic_map import TopicMap

DEFAULT_REQUIRED_TOPICS: tuple[str, ...] = (tp.JOINT_STATES, tp.JOINT_COMMANDS)


@dataclass(frozen=True)
class EpisodeMessage:
    """One message: ``value`` maps field names to arrays (see the accessors), or is the event
    dict for ``/episode/events``, or the raw bytes for a non-canonical topic."""

    topic: str
    t_ns: int
    value: Any


@dataclass
class _Stream:
    t_ns: np.ndarray
    fields: dict[str, np.ndarray]
    values: list[Any] | None = None  # events, or raw bytes of a non-canonical topic


class EpisodeReader:
    """Load and check ``path`` (``NAME.mcap``, or ``NAME.mcap.part`` if only that exists).

    Args:
        required_topics: canonical topics the episode must have.
        topic_map: recorded topics to read as canonical ones (other programs' names).
        defaults: what a missing ``handroid`` record would say; ignored when the file has one.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        required_topics: Iterable[str] = DEFAULT_REQUIRED_TOPICS,
        topic_map: TopicMap | None = None,
        defaults: MetadataDefaults | None = None,
    ) -> None:
        self.path = resolve_recording(path)
        scan = scan_mcap(self.path)
        self.loss: LossReport = scan.loss
        self.complete: bool = scan.loss.complete
        self.profile, self.library = scan.profile, scan.library
        self.warnings: list[str] = []
        """What was filled in or adapted to read the file (foreign recordings)."""
        bag = scan.metadata.get(ROSBAG2_METADATA_NAME)
        self.rosbag2: Rosbag2Info | None = parse_rosbag2_record(bag) if bag is not None else None
        record = scan.metadata.get(tp.METADATA_NAME)
        self.filled: FilledMetadata | None = None
        """Where the metadata came from when the file has no ``handroid`` record."""
        if record is None:
            self.filled = fill_metadata(defaults, self.path, scan.library, sorted(scan.metadata))
            self.episode_metadata = self.filled.metadata
            self.warnings.append(
                f"{self.path}: no {tp.METADATA_NAME!r} metadata record (written by "
                f"{scan.library or 'an unnamed library'!r}); read with {self.filled.describe()}"
            )
        else:
            self.episode_metadata = EpisodeMetadata.from_record(record, str(self.path))
            given = defaults.embodiment if defaults else None
            if given and given != self.episode_metadata.embodiment:
                self.warnings.append(
                    f"{self.path}: embodiment {given!r} given, but the {tp.METADATA_NAME!r} record "
                    f"says {self.episode_metadata.embodiment!r}; the record's is used"
                )
        self.metadata: dict[str, Any] = self.episode_metadata.to_dict()
        self.extra_metadata = {k: v for k, v in scan.metadata.items() if k != tp.METADATA_NAME}
        by_topic: dict[str, list[RawMessage]] = {}
        channel_of: dict[str, ChannelRecord] = {}
        for m in scan.messages:
            ch = scan.channels[m.channel_id]
            by_topic.setdefault(ch.topic, []).append(m)
            channel_of.setdefault(ch.topic, ch)
        mapped = (topic_map or TopicMap()).sources(by_topic, str(self.path))
        origin: dict[str, str] = {}  # topic as read -> recorded topic, in the file's order
        for t in by_topic:
            origin |= {c: t for c, r in mapped.items() if r == t} or {t: t}
        missing = [t for t in required_topics if t not in origin]
        if missing:
            hint = f" (map a recorded topic onto it: topic map entry '{missing[0]}=RECORDED')"
            hint = hint if record is None else ""
            raise RecordingError(
                f"{self.path}: required topics {missing} missing; found topics {sorted(by_topic)}{hint}"
            )
        self._codec = Ros2Codec()
        self._streams: dict[str, _Stream] = {}
        for topic, recorded in origin.items():
            ch = channel_of[recorded]
            schema = scan.schemas.get(ch.schema_id)
            by_name = record is None or recorded != topic
            where = f"{self.path}: {topic}" if recorded == topic else f"{self.path}: {recorded} (as {topic})"
            self._streams[topic] = self._decode_topic(where, topic, ch, schema, by_topic[recorded], by_name)
        self.topics: dict[str, int] = {t: len(s.t_ns) for t, s in sorted(self._streams.items())}

    # --- accessors ----------------------------------------------------------------------------

    def joint_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(t_ns (T,), position (T,27), velocity (T,27), effort (T,27))``, spec order."""
        f = self._get(tp.JOINT_STATES)
        return f.t_ns, f.fields["position"], f.fields["velocity"], f.fields["effort"]

    def joint_commands(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t_ns (T,), position targets (T,27))``, spec order."""
        f = self._get(tp.JOINT_COMMANDS)
        return f.t_ns, f.fields["position"]

    def teacher_joint_commands(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t_ns (T,), the teacher's position targets (T,27))``, spec order."""
        f = self._get(tp.TEACHER_JOINT_COMMANDS)
        return f.t_ns, f.fields["position"]

    def velocity_commands(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t_ns (T,), command (T,3))``: vx, vy (m/s), yaw rate (rad/s), heading frame."""
        f = self._get(tp.VELOCITY_COMMAND)
        return f.t_ns, f.fields["command"]

    def arm_joint_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(t_ns, position (T,7), velocity (T,7), effort (T,7))`` in ``ARM_JOINT_NAMES`` order."""
        f = self._get(tp.ARM_JOINT_STATES)
        return f.t_ns, f.fields["position"], f.fields["velocity"], f.fields["effort"]

    def arm_joint_commands(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t_ns, position targets (T,7))``."""
        f = self._get(tp.ARM_JOINT_COMMANDS)
        return f.t_ns, f.fields["position"]

    def poses(self, topic: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t_ns, position (T,3) m, quat_wxyz (T,4))`` of ``/ee/pose``, ``/ee/target`` or
        ``/object/pose``, in the frame of :meth:`frame_ids`."""
        if topic not in tp.POSE_TOPICS:
            raise RecordingError(
                f"{self.path}: poses topic: expected one of {list(tp.POSE_TOPICS)}, got {topic!r}"
            )
        f = self._get(topic)
        return f.t_ns, f.fields["position"], f.fields["quat_wxyz"]

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t_ns, points (T,N,3) float32 m)``, N = 512 canonically, robot base frame."""
        f = self._get(tp.OBJECT_POINTS)
        return f.t_ns, f.fields["points"]

    def operator_hand(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(t_ns, keypoints (T,21,3) m in the wrist frame, wrist (T,4,4) in the operator
        world frame, valid (T,) bool)``."""
        f = self._get(tp.OPERATOR_HAND)
        return f.t_ns, f.fields["keypoints"], f.fields["wrist"], f.fields["valid"]

    def imu(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(t_ns, quat_wxyz (T,4), angular_velocity (T,3) rad/s, linear_acceleration (T,3)
        m/s^2)`` of IMU ``name``, in the IMU's frame."""
        f = self._get(tp.IMU_PREFIX + name)
        return f.t_ns, f.fields["quat_wxyz"], f.fields["angular_velocity"], f.fields["linear_acceleration"]

    def imu_names(self) -> list[str]:
        """Names of the IMUs recorded (the ``NAME`` of each ``/imu/NAME`` topic)."""
        return [t[len(tp.IMU_PREFIX) :] for t in self._streams if t.startswith(tp.IMU_PREFIX)]

    def frame_ids(self, topic: str) -> np.ndarray:
        """Header frame id of every message of a pose, point-cloud or IMU topic, (T,) str."""
        f = self._get(topic)
        if "frame_id" not in f.fields:
            raise RecordingError(f"{self.path}: {topic}: messages of this topic carry no frame id")
        return f.fields["frame_id"]

    def events(self) -> list[dict[str, Any]]:
        """The events in log-time order, each ``{"kind": ..., "t_ns": ..., **fields}``."""
        if tp.EVENTS not in self._streams:
            return []
        return [dict(e) for e in self._get(tp.EVENTS).values or []]

    def iter_messages(self) -> Iterator[EpisodeMessage]:
        """Every message of every topic in log-time order (ties keep file order per topic)."""
        entries: list[tuple[int, int, str, int]] = []
        for rank, (topic, s) in enumerate(self._streams.items()):
            entries += [(int(t), rank, topic, i) for i, t in enumerate(s.t_ns)]
        entries.sort()
        for t_ns, _, topic, i in entries:
            s = self._streams[topic]
            value = s.values[i] if s.values is not None else {k: v[i] for k, v in s.fields.items()}
            yield EpisodeMessage(topic, t_ns, value)

    def _get(self, topic: str) -> _Stream:
        s = self._streams.get(topic)
        if s is None:
            raise RecordingError(
                f"{self.path}: topic {topic!r} not in the recording; found {sorted(self._streams)}"
            )
        return s

    # --- decoding and checks ------------------------------------------------------------------

    def _decode_topic(
        self, where: str, topic: str, ch: ChannelRecord, schema: Any, msgs: list[RawMessage], by_name: bool
    ) -> _Stream:
        """Decode one topic's messages; ``by_name``: take JointState joints by name
        (:func:`~handroid_data.joint_order.joints_by_name`) instead of requiring the spec's list."""
        t_ns = np.array([m.log_time for m in msgs], np.int64)
        expected = tp.schema_for_topic(topic)
        legacy = topic == tp.EVENTS and schema is not None and schema.encoding == tp.EVENT_SCHEMA_V1.encoding
        if legacy:
            expected = tp.EVENT_SCHEMA_V1
        if expected is not None:
            found = (schema.name, schema.encoding) if schema else ("<none>", "")
            if (
                found != (expected.name, expected.encoding)
                or ch.message_encoding != expected.message_encoding
            ):
                raise RecordingError(
                    f"{where}: foreign schema; expected {expected.name} ({expected.encoding}, "
                    f"{expected.message_encoding}), found {found[0]} ({found[1]}, {ch.message_encoding})"
                )
        joints_by_name_here = by_name and expected is tp.JOINT_STATE
        if not joints_by_name_here:  # else checked on the messages that carry these joints
            _check_times(where, t_ns, strict=topic != tp.EVENTS)
        if expected is None:
            return _Stream(t_ns, {}, [m.data for m in msgs])
        if legacy:
            return _Stream(
                t_ns, {}, [self._decode_one(where, i, tp.decode_event_v1, m.data) for i, m in enumerate(msgs)]
            )
        decode = self._codec.decoder(schema.name, schema.data.decode("utf-8", "replace"))
        if topic == tp.EVENTS:
            events = [
                self._decode_one(where, i, lambda d: tp.decode_event(decode(d)), m.data)
                for i, m in enumerate(msgs)
            ]
            return _Stream(t_ns, {}, events)
        rows = _joint_state_rows(msgs, decode) if expected is tp.JOINT_STATE else None
        if rows is None:
            rows = [
                self._decode_one(where, i, lambda d: _FIELDS[expected.name](decode(d)), m.data)
                for i, m in enumerate(msgs)
            ]
        if joints_by_name_here:
            return self._joints_by_name(where, topic, rows, t_ns)
        fields = self._stack(where, topic, rows, t_ns)
        return _Stream(t_ns, fields)

    def _joints_by_name(
        self, where: str, topic: str, rows: list[dict[str, Any]], t_ns: np.ndarray
    ) -> _Stream:
        arm = topic.startswith("/arm/")
        target = ARM_JOINT_NAMES if arm else JOINT_NAMES
        fill = None if arm else np.array(SPEC.default_pose(self.episode_metadata.embodiment))
        keys = ("position",) if topic.endswith("commands") else ("position", "velocity", "effort")
        fields, keep, notes = joints_by_name(rows, target, fill, where, keys)
        t_ns = t_ns[keep]
        _check_times(where, t_ns, strict=True)
        position = fields["position"]
        if not np.isfinite(position).all():
            i = int(np.argwhere(~np.isfinite(position))[0][0])
            raise RecordingError(
                f"{where}: message {i} (t = {t_ns[i]} ns) position: expected finite values, found NaN/inf"
            )
        self.warnings += notes
        return _Stream(t_ns, fields)

    @staticmethod
    def _decode_one(where: str, i: int, fn: Any, data: bytes) -> Any:
        try:
            return fn(data)
        except Exception as e:  # a decoder may raise anything on bad bytes
            raise RecordingError(
                f"{where}: message {i} cannot be decoded ({type(e).__name__}: {e})"
            ) from None

    def _stack(
        self, where: str, topic: str, rows: list[dict[str, Any]], t_ns: np.ndarray
    ) -> dict[str, np.ndarray]:
        if topic in (
            tp.JOINT_STATES,
            tp.JOINT_COMMANDS,
            tp.ARM_JOINT_STATES,
            tp.ARM_JOINT_COMMANDS,
            tp.TEACHER_JOINT_COMMANDS,
        ):
            names = ARM_JOINT_NAMES if topic.startswith("/arm/") else JOINT_NAMES
            for i, r in enumerate(rows):
                if tuple(r["name"]) != names:
                    raise RecordingError(
                        f"{where}: message {i}: joint names disagree with the spec; "
                        f"expected {len(names)} names "
                        f"{list(names)}, found {len(r['name'])} names {list(r['name'])}"
                    )
            keys = ("position",) if topic.endswith("commands") else ("position", "velocity", "effort")
            shapes = {k: (len(names),) for k in keys}
        elif topic in tp.POSE_TOPICS:
            shapes = {"position": (3,), "quat_wxyz": (4,)}
        elif topic == tp.OBJECT_POINTS:
            shapes = {"points": rows[0]["points"].shape}
        elif topic == tp.OPERATOR_HAND:
            shapes = {"keypoints": (tp.KEYPOINT_COUNT, 3), "wrist": (4, 4), "valid": ()}
        elif topic == tp.VELOCITY_COMMAND:
            shapes = {"command": (3,)}
        else:  # IMU
            shapes = {"quat_wxyz": (4,), "angular_velocity": (3,), "linear_acceleration": (3,)}
        out: dict[str, np.ndarray] = {}
        for key, shape in shapes.items():
            for i, r in enumerate(rows):
                if np.shape(r[key]) != shape:
                    raise RecordingError(
                        f"{where}: message {i} {key}: expected shape {shape}, found {np.shape(r[key])}"
                    )
            arr = np.stack([r[key] for r in rows]) if rows else np.zeros((0, *shape))
            if arr.dtype.kind == "f" and not np.isfinite(arr).all():
                i = int(np.argwhere(~np.isfinite(arr))[0][0])
                raise RecordingError(
                    f"{where}: message {i} (t = {t_ns[i]} ns) {key}: expected finite values, found NaN/inf"
                )
            out[key] = arr
        if "frame_id" in rows[0]:
            out["frame_id"] = np.array([r["frame_id"] for r in rows], dtype=str)
        return out


def _check_times(where: str, t_ns: np.ndarray, strict: bool) -> None:
    """Log times increase (``strict``) or do not decrease; else :class:`RecordingError`."""
    steps = np.diff(t_ns)
    bad = np.flatnonzero(steps <= 0 if strict else steps < 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise RecordingError(
            f"{where}: non-monotonic time; expected log times "
            f"{'increasing' if strict else 'non-decreasing'}, "
            f"found {t_ns[i]} ns after {t_ns[i - 1]} ns at message {i}"
        )


def _joint_state_rows(msgs: list[RawMessage], decode: Any) -> list[dict[str, Any]] | None:
    """The rows of a joint-state topic from one batch decode (:mod:`handroid_data.joint_state_batch`),
    checked against the generic decoder on the first message; ``None``: decode one by one."""
    batch = joint_states([m.data for m in msgs])
    if batch is None:
        return None
    names, p, v, e = batch
    try:
        reference = _joint_fields(decode(msgs[0].data))
    except Exception:  # noqa: BLE001 - the one-by-one path reports it with the message index
        return None
    first = {"name": names, "position": p[0], "velocity": v[0], "effort": e[0]}
    if names != reference["name"] or any(
        not np.array_equal(first[k], reference[k]) for k in ("position", "velocity", "effort")
    ):
        return None
    return [{"name": names, "position": p[i], "velocity": v[i], "effort": e[i]} for i in range(len(msgs))]


def _joint_fields(msg: Any) -> dict[str, Any]:
    names, p, v, e = tp.decode_joint_state(msg)
    return {"name": names, "position": p, "velocity": v, "effort": e}


def _pose_fields(msg: Any) -> dict[str, Any]:
    p, q, frame = tp.decode_pose(msg)
    return {"position": p, "quat_wxyz": q, "frame_id": frame}


def _points_fields(msg: Any) -> dict[str, Any]:
    pts, frame = tp.decode_points(msg)
    return {"points": pts, "frame_id": frame}


def _hand_fields(msg: Any) -> dict[str, Any]:
    kp, wrist, valid = tp.decode_operator_hand(msg)
    return {"keypoints": kp, "wrist": wrist, "valid": np.bool_(valid)}


def _imu_fields(msg: Any) -> dict[str, Any]:
    q, w, a = tp.decode_imu(msg)
    return {"quat_wxyz": q, "angular_velocity": w, "linear_acceleration": a, "frame_id": msg.header.frame_id}


def _twist_fields(msg: Any) -> dict[str, Any]:
    return {"command": tp.decode_velocity_command(msg), "frame_id": msg.header.frame_id}


_FIELDS = {
    tp.JOINT_STATE.name: _joint_fields,
    tp.POSE_STAMPED.name: _pose_fields,
    tp.POINT_CLOUD2.name: _points_fields,
    tp.OPERATOR_HAND_SCHEMA.name: _hand_fields,
    tp.IMU.name: _imu_fields,
    tp.TWIST_STAMPED.name: _twist_fields,
}
