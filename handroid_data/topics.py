"""Canonical topics of a Handroid MCAP episode, their message schemas, and the conversion
between project values (numpy arrays, wxyz quaternions, float seconds) and ROS 2 messages.

Every topic is CDR-encoded (``message_encoding = "cdr"``) with a ``ros2msg`` schema whose
name is the ROS 2 type name (``sensor_msgs/msg/JointState``): that spelling is what rosbag2,
rosbags, Foxglove and Rerun's MCAP importer look up. ``/episode/events`` is the custom
``handroid_msgs/msg/EpisodeEvent`` (kind, level, the fields as a JSON string); format 1 wrote it
as JSON with a ``jsonschema`` (:data:`EVENT_SCHEMA_V1`), which the reader still takes.

Quaternions are ``wxyz`` inside the project and ``xyzw`` in ROS messages: the conversion happens
here and nowhere else. Times: MCAP log time and ``header.stamp`` are the same integer
nanoseconds, ``round(t * 1e9)`` of the float seconds given to the writer.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

JOINT_STATES = "/handroid/joint_states"
JOINT_COMMANDS = "/handroid/joint_commands"
ARM_JOINT_STATES = "/arm/joint_states"
ARM_JOINT_COMMANDS = "/arm/joint_commands"
EE_POSE = "/ee/pose"
EE_TARGET = "/ee/target"
OBJECT_POSE = "/object/pose"
OBJECT_POINTS = "/object/points"
OPERATOR_HAND = "/operator/hand"
IMU_PREFIX = "/imu/"
VELOCITY_COMMAND = "/command/velocity"
"""A humanoid velocity command (``geometry_msgs/msg/TwistStamped``, frame ``heading``)."""
TEACHER_JOINT_COMMANDS = "/teacher/joint_commands"
"""The 27 position targets a teacher policy would send (its label; distillation rollouts)."""
EVENTS = "/episode/events"

POSE_TOPICS: tuple[str, ...] = (EE_POSE, EE_TARGET, OBJECT_POSE)
SIM_IMU_NAMES: tuple[str, ...] = ("torso", "m3_tip", "m4_tip")
"""IMU names in the simulated robot; other names are allowed (``[a-z0-9_]+``)."""
EVENT_KINDS: tuple[str, ...] = (
    "start",
    "end",
    "success",
    "embodiment_switch",
    "task",
    "engage",  # teleop: the operator took control of the arm
    "tracking_lost",  # teleop: no fresh valid operator frame; the command is held (field "reason")
    "tracking_resumed",
    "safety",  # hardware backend: torque off / held command / clamp (fields action, reason, servo_id, joint)
)
METADATA_NAME = "handroid"
"""Name of the MCAP metadata record that describes the episode."""
RECOVERY_METADATA_NAME = "handroid_recovery"
"""Name of the metadata record that ``handroid mcap recover`` adds to a rewritten file."""
FORMAT_VERSION = "2"
"""2: events as ``handroid_msgs/msg/EpisodeEvent`` (CDR); 1: events as JSON."""
POINT_COUNT = 512
"""Points in the canonical object surface cloud."""
KEYPOINT_COUNT = 21
BASE_FRAME = "base"
"""Robot base frame id; z up. Poses and point clouds are in it unless stated otherwise."""

_IMU_NAME = re.compile(r"[a-z0-9_]+")


def imu_topic(name: str) -> str:
    """Topic of IMU ``name`` (``/imu/torso``)."""
    if not _IMU_NAME.fullmatch(name):
        raise ValueError(f"IMU name {name!r}: expected lower-case letters, digits and '_'")
    return IMU_PREFIX + name


@dataclass(frozen=True)
class MessageSchema:
    """An MCAP schema plus the channel message encoding that goes with it."""

    name: str
    encoding: str  # schema encoding: "ros2msg" or "jsonschema"
    text: str
    message_encoding: str  # "cdr" or "json"

    @property
    def data(self) -> bytes:
        """The schema text as UTF-8 bytes, as an MCAP schema record stores it."""
        return self.text.encode()


_SEP = "=" * 80 + "\n"


def _ros2(name: str, text: str, *deps: str) -> MessageSchema:
    full = text + "".join(_SEP + f"MSG: {d}\n" + _DEPENDENCIES[d] for d in deps)
    return MessageSchema(name=name, encoding="ros2msg", text=full, message_encoding="cdr")


_DEPENDENCIES: dict[str, str] = {
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Twist": "Vector3  linear\nVector3  angular\n",
    "sensor_msgs/PointField": (
        "uint8 INT8    = 1\nuint8 UINT8   = 2\nuint8 INT16   = 3\nuint8 UINT16  = 4\n"
        "uint8 INT32   = 5\nuint8 UINT32  = 6\nuint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\n"
        "string name\nuint32 offset\nuint8  datatype\nuint32 count\n"
    ),
}
_HDR = ("std_msgs/Header", "builtin_interfaces/Time")

JOINT_STATE = _ros2(
    "sensor_msgs/msg/JointState",
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
    *_HDR,
)
POSE_STAMPED = _ros2(
    "geometry_msgs/msg/PoseStamped",
    "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    *_HDR,
    "geometry_msgs/Pose",
    "geometry_msgs/Point",
    "geometry_msgs/Quaternion",
)
POINT_CLOUD2 = _ros2(
    "sensor_msgs/msg/PointCloud2",
    "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\n"
    "bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n",
    *_HDR,
    "sensor_msgs/PointField",
)
IMU = _ros2(
    "sensor_msgs/msg/Imu",
    "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
    "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
    "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    *_HDR,
    "geometry_msgs/Quaternion",
    "geometry_msgs/Vector3",
)
TWIST_STAMPED = _ros2(
    "geometry_msgs/msg/TwistStamped",
    "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
    *_HDR,
    "geometry_msgs/Twist",
    "geometry_msgs/Vector3",
)
OPERATOR_HAND_SCHEMA = _ros2(
    "handroid_msgs/msg/OperatorHand",
    "# Operator hand as received from the hand tracker.\n"
    "std_msgs/Header header\n"
    "# 21 keypoints in the operator's wrist frame (m); order 0 wrist, 1-4 thumb, 5-8 index,\n"
    "# 9-12 middle, 13-16 ring, 17-20 little (base to tip).\n"
    "geometry_msgs/Point[21] keypoints\n"
    "# Wrist pose in the operator world frame: row-major 4x4 homogeneous transform (m).\n"
    "float64[16] wrist_pose\n"
    "# False when the tracker lost the hand; the other fields then repeat what it sent.\n"
    "bool tracking_valid\n",
    *_HDR,
    "geometry_msgs/Point",
)
EVENT_SCHEMA = _ros2(
    "handroid_msgs/msg/EpisodeEvent",
    "# An episode event: what happened at header.stamp.\n"
    "std_msgs/Header header\n"
    "# start, end, success, embodiment_switch, task, engage, tracking_lost, tracking_resumed\n"
    "string kind\n"
    "# INFO or WARN (a failure, or teleop tracking lost): the level a log viewer shows\n"
    "string level\n"
    '# The event\'s fields as a UTF-8 JSON object, e.g. {"success":true}; {} when it has none\n'
    "string payload\n",
    *_HDR,
)
EVENT_SCHEMA_V1 = MessageSchema(
    name="handroid_msgs/EpisodeEvent",
    encoding="jsonschema",
    message_encoding="json",
    text=json.dumps(
        {
            "title": "handroid_msgs/EpisodeEvent",
            "type": "object",
            "properties": {
                "kind": {"type": "string", "enum": list(EVENT_KINDS)},
                "success": {"type": "boolean"},
                "embodiment": {"type": "string"},
                "text": {"type": "string"},
            },
            "required": ["kind"],
        },
        indent=1,
    ),
)
"""Format 1's events schema (JSON); read, never written."""


def schema_for_topic(topic: str) -> MessageSchema | None:
    """The schema a canonical topic must have, or ``None`` for a non-canonical topic."""
    if topic in (JOINT_STATES, JOINT_COMMANDS, ARM_JOINT_STATES, ARM_JOINT_COMMANDS, TEACHER_JOINT_COMMANDS):
        return JOINT_STATE
    if topic == VELOCITY_COMMAND:
        return TWIST_STAMPED
    if topic in POSE_TOPICS:
        return POSE_STAMPED
    if topic == OBJECT_POINTS:
        return POINT_CLOUD2
    if topic == OPERATOR_HAND:
        return OPERATOR_HAND_SCHEMA
    if topic == EVENTS:
        return EVENT_SCHEMA
    if topic.startswith(IMU_PREFIX) and _IMU_NAME.fullmatch(topic[len(IMU_PREFIX) :]):
        return IMU
    return None


# --- project values -> ROS messages (plain dicts for mcap_ros2's encoder) -------------------


def _header(t_ns: int, frame_id: str) -> dict[str, Any]:
    return {"stamp": {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}, "frame_id": frame_id}


def _xyz(v: np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat(q_wxyz: np.ndarray) -> dict[str, float]:
    return {"x": float(q_wxyz[1]), "y": float(q_wxyz[2]), "z": float(q_wxyz[3]), "w": float(q_wxyz[0])}


def joint_state_msg(
    t_ns: int,
    names: tuple[str, ...],
    position: np.ndarray,
    velocity: np.ndarray | None,
    effort: np.ndarray | None,
) -> dict[str, Any]:
    """JointState in the given joint order; a command leaves velocity and effort empty."""
    return {
        "header": _header(t_ns, ""),
        "name": list(names),
        "position": position.tolist(),
        "velocity": [] if velocity is None else velocity.tolist(),
        "effort": [] if effort is None else effort.tolist(),
    }


def pose_msg(t_ns: int, position: np.ndarray, quat_wxyz: np.ndarray, frame_id: str) -> dict[str, Any]:
    """A ``geometry_msgs/PoseStamped`` message dict.

    Args:
        t_ns: the header stamp, ns.
        position: (3,) position, m, in ``frame_id``.
        quat_wxyz: (4,) orientation quaternion, scalar first, in ``frame_id``.
        frame_id: the frame the pose is expressed in.
    """
    return {
        "header": _header(t_ns, frame_id),
        "pose": {"position": _xyz(position), "orientation": _quat(quat_wxyz)},
    }


_XYZ_FIELDS = [{"name": n, "offset": 4 * i, "datatype": 7, "count": 1} for i, n in enumerate("xyz")]


def points_msg(t_ns: int, points: np.ndarray, frame_id: str) -> dict[str, Any]:
    """An unorganised cloud (height 1) of float32 x, y, z, little-endian, 12 bytes a point."""
    pts = np.ascontiguousarray(points, dtype="<f4")
    n = pts.shape[0]
    return {
        "header": _header(t_ns, frame_id),
        "height": 1,
        "width": n,
        "fields": _XYZ_FIELDS,
        "is_bigendian": False,
        "point_step": 12,
        "row_step": 12 * n,
        "data": pts.tobytes(),
        "is_dense": True,
    }


def operator_hand_msg(t_ns: int, keypoints: np.ndarray, wrist: np.ndarray, valid: bool) -> dict[str, Any]:
    """An operator hand message dict (the teleop input topic), frame ``operator_wrist``.

    Args:
        t_ns: the header stamp, ns.
        keypoints: (21, 3) hand keypoints, m, in the wrist frame (MANO order).
        wrist: (4, 4) wrist pose in the operator world (m).
        valid: whether the hand was tracked.
    """
    return {
        "header": _header(t_ns, "operator_wrist"),
        "keypoints": [_xyz(k) for k in keypoints],
        "wrist_pose": wrist.reshape(16).tolist(),
        "tracking_valid": bool(valid),
    }


HEADING_FRAME = "heading"
"""Frame id of a velocity command: the torso's yaw frame (x forward, z up)."""


def velocity_command_msg(t_ns: int, command: np.ndarray) -> dict[str, Any]:
    """A ``TwistStamped`` of a velocity command (3,): vx, vy (m/s) and yaw rate (rad/s) in the
    heading frame; the other three components are zero."""
    return {
        "header": _header(t_ns, HEADING_FRAME),
        "twist": {
            "linear": {"x": float(command[0]), "y": float(command[1]), "z": 0.0},
            "angular": {"x": 0.0, "y": 0.0, "z": float(command[2])},
        },
    }


def decode_velocity_command(msg: SimpleNamespace) -> np.ndarray:
    """vx, vy (m/s), yaw rate (rad/s) (3,) of a ``TwistStamped``."""
    t = msg.twist
    return np.array([t.linear.x, t.linear.y, t.angular.z])


def imu_msg(
    t_ns: int, name: str, quat_wxyz: np.ndarray, angular_velocity: np.ndarray, linear_acceleration: np.ndarray
) -> dict[str, Any]:
    """Covariances are zero: 'unknown' in the ROS convention. Frame id is the IMU name."""
    zeros = [0.0] * 9
    return {
        "header": _header(t_ns, name),
        "orientation": _quat(quat_wxyz),
        "orientation_covariance": zeros,
        "angular_velocity": _xyz(angular_velocity),
        "angular_velocity_covariance": zeros,
        "linear_acceleration": _xyz(linear_acceleration),
        "linear_acceleration_covariance": zeros,
    }


def event_level(kind: str, fields: dict[str, Any]) -> str:
    """``WARN`` for a failure (``success: false``), lost teleop tracking, or a safety action
    other than a clamp or the torque off of a normal close; else ``INFO``."""
    failed = kind in ("success", "end") and fields.get("success") is False
    unsafe = kind == "safety" and fields.get("action") != "clamp" and fields.get("reason") != "close"
    return "WARN" if failed or unsafe or kind == "tracking_lost" else "INFO"


def event_msg(t_ns: int, kind: str, fields: dict[str, Any]) -> dict[str, Any]:
    """An ``EpisodeEvent``; ``fields`` must be JSON-serialisable (else ``TypeError``/``ValueError``)."""
    return {
        "header": _header(t_ns, ""),
        "kind": kind,
        "level": event_level(kind, fields),
        "payload": json.dumps(fields, separators=(",", ":"), allow_nan=False),
    }


# --- ROS messages (as decoded by mcap_ros2) -> project values -------------------------------


def decode_joint_state(msg: SimpleNamespace) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """Names and position, velocity, effort (float64; empty arrays where the message had none)."""
    as64 = np.asarray
    return (
        list(msg.name),
        as64(msg.position, np.float64),
        as64(msg.velocity, np.float64),
        as64(msg.effort, np.float64),
    )


def decode_pose(msg: SimpleNamespace) -> tuple[np.ndarray, np.ndarray, str]:
    """Position (3,), quaternion wxyz (4,), frame id."""
    p, q = msg.pose.position, msg.pose.orientation
    return np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z]), msg.header.frame_id


_PF_FLOAT32 = 7


def decode_points(msg: SimpleNamespace) -> tuple[np.ndarray, str]:
    """(N, 3) float32 x, y, z from any PointCloud2 with float32 x, y, z fields."""
    offsets = {f.name: f.offset for f in msg.fields if f.datatype == _PF_FLOAT32 and f.count == 1}
    if not {"x", "y", "z"} <= offsets.keys():
        found = [(f.name, f.datatype) for f in msg.fields]
        raise ValueError(f"expected float32 fields x, y, z; found (name, datatype) {found}")
    n = int(msg.height) * int(msg.width)
    step = int(msg.point_step)
    raw = bytes(msg.data)
    if len(raw) < n * step:
        raise ValueError(f"expected {n * step} data bytes for {n} points of {step} bytes, found {len(raw)}")
    dtype = np.dtype(
        {
            "names": ["x", "y", "z"],
            "formats": [">f4" if msg.is_bigendian else "<f4"] * 3,
            "offsets": [offsets["x"], offsets["y"], offsets["z"]],
            "itemsize": step,
        }
    )
    rec = np.frombuffer(raw, dtype=dtype, count=n)
    out = np.empty((n, 3), np.float32)
    out[:, 0], out[:, 1], out[:, 2] = rec["x"], rec["y"], rec["z"]
    return out, msg.header.frame_id


def decode_operator_hand(msg: SimpleNamespace) -> tuple[np.ndarray, np.ndarray, bool]:
    """Keypoints (21, 3) in the wrist frame, wrist pose (4, 4) in the operator world, valid flag."""
    kp = np.array([[k.x, k.y, k.z] for k in msg.keypoints], np.float64)
    return kp, np.asarray(msg.wrist_pose, np.float64).reshape(4, 4), bool(msg.tracking_valid)


def decode_imu(msg: SimpleNamespace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orientation wxyz (4,), angular velocity (3,) rad/s, linear acceleration (3,) m/s^2."""
    q, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return np.array([q.w, q.x, q.y, q.z]), np.array([w.x, w.y, w.z]), np.array([a.x, a.y, a.z])


def decode_event(msg: SimpleNamespace) -> dict[str, Any]:
    """``{"kind": ..., "t_ns": header stamp, **payload fields}`` of an ``EpisodeEvent``."""
    fields = json.loads(msg.payload)
    if not isinstance(fields, dict) or {"kind", "t_ns"} & fields.keys():
        raise ValueError(f"payload: expected a JSON object without 'kind' or 't_ns', found {msg.payload!r}")
    t_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    return {"kind": str(msg.kind), "t_ns": t_ns, **fields}


def decode_event_v1(data: bytes) -> dict[str, Any]:
    """A format-1 event: the JSON object ``{"kind": ..., "t_ns": ..., **fields}``."""
    value = json.loads(data.decode("utf-8"))
    if not isinstance(value, dict) or not isinstance(value.get("kind"), str):
        raise ValueError(f"expected a JSON object with a string 'kind', found {value!r}")
    return value
