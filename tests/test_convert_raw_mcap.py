"""A recording written by another program, straight from ``docs/recording_format.md`` with the
plain ``mcap`` + ``mcap_ros2`` writers (no project code, standard chunking: schemas only in the
first chunk that needs them), converts exactly like the same episode written by EpisodeWriter."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from mcap_ros2.writer import Writer as Ros2Writer
from test_convert_common import GRASP, arm, arm_commands, commands, grid, joints, object_pose

from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.cli import main
from handroid_data.convert import read_sidecar
from handroid_data.episode_writer import EpisodeWriter
from handroid_data.spec import JOINT_NAMES

SEP = "=" * 80 + "\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
JOINT_STATE = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
    + SEP
    + HEADER
    + SEP
    + TIME
)
POSE_STAMPED = (
    "std_msgs/Header header\ngeometry_msgs/Pose pose\n"
    + SEP
    + HEADER
    + SEP
    + TIME
    + SEP
    + "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
    + SEP
    + "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
    + SEP
    + "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
)
POINT_CLOUD2 = (
    "std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\n"
    "bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n"
    + SEP
    + HEADER
    + SEP
    + TIME
    + SEP
    + "MSG: sensor_msgs/PointField\nuint8 FLOAT32 = 7\n"
    + "string name\nuint32 offset\nuint8 datatype\nuint32 count\n"
)
SECONDS, RATE, CLOUD_EVERY = 1.5, 100, 4  # joints at 100 Hz, a cloud every 4th tick (25 Hz)


def _stamp(t_ns: int, frame: str) -> dict:
    return {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}, "frame_id": frame}


def _cloud(k: int) -> np.ndarray:
    return np.full((512, 3), k, np.float32) + np.arange(512, dtype=np.float32)[:, None] / 1000


def write_raw(path: Path) -> None:
    with open(path, "wb") as f:
        w = Ros2Writer(f, chunk_size=16 * 1024)
        w.add_metadata("handroid", {**GRASP.to_record(), "software_version": "other-recorder/2.0"})
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        ps = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED)
        pc = w.register_msgdef("sensor_msgs/msg/PointCloud2", POINT_CLOUD2)
        raw = w._writer  # the plain mcap writer underneath, for the JSON events channel
        ev_schema = raw.register_schema("handroid_msgs/EpisodeEvent", "jsonschema", b'{"type": "object"}')
        ev = raw.register_channel("/episode/events", "json", ev_schema)
        seq: dict[str, int] = {}

        def put(topic: str, schema, msg: dict, t_ns: int) -> None:  # noqa: ANN001
            seq[topic] = seq.get(topic, 0) + 1
            w.write_message(topic, schema, msg, log_time=t_ns, publish_time=t_ns, sequence=seq[topic])

        def event(t_ns: int, **fields) -> None:  # noqa: ANN003
            data = json.dumps({"t_ns": t_ns, **fields}).encode()
            raw.add_message(ev, log_time=t_ns, data=data, publish_time=t_ns, sequence=0)

        event(0, kind="start")
        event(0, kind="task", text="grasp the mug")
        for k in range(int(SECONDS * RATE) + 1):
            t_ns = k * 10_000_000
            t = t_ns / 1e9
            for topic, names, p in (
                ("/handroid/joint_states", JOINT_NAMES, joints(t)),
                ("/arm/joint_states", ARM_JOINT_NAMES, arm(t)),
            ):
                zero = [0.0] * len(names)
                msg = {"header": _stamp(t_ns, ""), "name": list(names), "position": p.tolist()}
                put(topic, js, {**msg, "velocity": zero, "effort": zero}, t_ns)
            for topic, names, p in (
                ("/handroid/joint_commands", JOINT_NAMES, commands(t)),
                ("/arm/joint_commands", ARM_JOINT_NAMES, arm_commands(t)),
            ):
                msg = {"header": _stamp(t_ns, ""), "name": list(names), "position": p.tolist()}
                put(topic, js, {**msg, "velocity": [], "effort": []}, t_ns)
            o = object_pose(t)
            pose = {
                "position": dict(zip("xyz", o[:3].tolist(), strict=True)),
                "orientation": dict(zip("wxyz", o[3:].tolist(), strict=True)),  # named: order-free
            }
            put("/object/pose", ps, {"header": _stamp(t_ns, "base"), "pose": pose}, t_ns)
            if k % CLOUD_EVERY == 0:
                fields = [
                    {"name": n, "offset": 4 * i, "datatype": 7, "count": 1} for i, n in enumerate("xyz")
                ]
                cloud = {
                    "header": _stamp(t_ns, "base"),
                    "height": 1,
                    "width": 512,
                    "fields": fields,
                    "is_bigendian": False,
                    "point_step": 12,
                    "row_step": 12 * 512,
                    "data": _cloud(k).astype("<f4").tobytes(),
                    "is_dense": True,
                }
                put("/object/points", pc, cloud, t_ns)
        event(int(SECONDS * 1e9), kind="end", success=False)
        w.finish()


def write_twin(path: Path) -> None:
    """The same episode through the project's EpisodeWriter."""
    with EpisodeWriter(path, GRASP) as w:
        w.log_event(0.0, "start")
        w.log_event(0.0, "task", text="grasp the mug")
        for k in range(int(SECONDS * RATE) + 1):
            t = k * 10_000_000 / 1e9
            w.log_joint_states(t, joints(t), np.zeros(27), np.zeros(27))
            w.log_arm_joint_states(t, arm(t), np.zeros(7), np.zeros(7))
            w.log_joint_commands(t, commands(t))
            w.log_arm_joint_commands(t, arm_commands(t))
            o = object_pose(t)
            w.log_pose("/object/pose", t, o[:3], o[3:])
            if k % CLOUD_EVERY == 0:
                w.log_points(t, _cloud(k))
        w.log_event(SECONDS, "end", success=False)


def test_foreign_recording_converts_like_our_own(tmp_path: Path) -> None:
    write_raw(tmp_path / "a_foreign.mcap")
    write_twin(tmp_path / "b_ours.mcap")
    root = tmp_path / "ds"
    assert main(["convert", str(tmp_path), "--out", str(root), "--no-progress"]) == 0

    from handroid_data.window_loader import WindowDataset

    a = WindowDataset(root, n_obs=1, horizon=1).arrays
    ep = a["episode_index"]
    assert (ep == 0).sum() == (ep == 1).sum() == 45  # up to the last cloud, 1.48 s
    for key in ("observation.state", "action", "observation.object_pose", "observation.point_cloud"):
        np.testing.assert_array_equal(a[key][ep == 0], a[key][ep == 1], err_msg=key)
    t = grid(45)
    np.testing.assert_allclose(a["observation.state"][ep == 0], np.hstack([arm(t), joints(t)]), atol=1e-5)
    np.testing.assert_allclose(a["observation.object_pose"][ep == 0], object_pose(t), atol=1e-6)
    assert set(a) >= {"observation.point_cloud"} and "observation.ee_pose" not in a
    rows = read_sidecar(root)
    assert [(r["recording"], r["success"], r["task"], r["object"]) for r in rows] == [
        ("a_foreign.mcap", False, "grasp the mug", "mug"),
        ("b_ours.mcap", False, "grasp the mug", "mug"),
    ]
