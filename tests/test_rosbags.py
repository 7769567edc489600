"""Every episode the toolkit writes opens in ``rosbags`` (the pure-Python rosbag2 reader), with
no channel skipped and every field equal to what the project's own reader returns; episodes of
format 1 (events as JSON) still read, convert, recover and replay."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from handroid_data import topics as tp
from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from handroid_data.reference_motion import ReferenceMotion
from handroid_data.spec import JOINT_NAMES

rosbags = pytest.importorskip("rosbags.highlevel", reason="rosbags is in the test extra")

ROOT = Path(__file__).resolve().parents[1]
FORMAT1 = Path(__file__).resolve().parent / "data" / "format1_teleop.mcap"
"""A 1 s synthetic teleop episode (hand on the arm) written by the format-1 writer (commit d44db69)."""


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _fields(topic: str, msg: Any) -> dict[str, Any]:
    """What ``EpisodeReader.iter_messages`` gives for a message, from rosbags' object."""
    if msg.__msgtype__ == "sensor_msgs/msg/JointState":
        assert tuple(msg.name) == (ARM_JOINT_NAMES if topic.startswith("/arm/") else JOINT_NAMES)
        keys = ("position",) if topic.endswith("commands") else ("position", "velocity", "effort")
        return {k: np.asarray(getattr(msg, k)) for k in keys}
    if msg.__msgtype__ == "geometry_msgs/msg/PoseStamped":
        p, q = msg.pose.position, msg.pose.orientation
        frame = msg.header.frame_id
        return {"position": [p.x, p.y, p.z], "quat_wxyz": [q.w, q.x, q.y, q.z], "frame_id": frame}
    if msg.__msgtype__ == "sensor_msgs/msg/PointCloud2":
        assert [(f.name, f.offset, f.datatype) for f in msg.fields] == [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]
        points = np.frombuffer(bytes(msg.data), "<f4").reshape(msg.width, 3)
        return {"points": points, "frame_id": msg.header.frame_id}
    if msg.__msgtype__ == "sensor_msgs/msg/Imu":
        q, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        return {
            "quat_wxyz": [q.w, q.x, q.y, q.z],
            "angular_velocity": [w.x, w.y, w.z],
            "linear_acceleration": [a.x, a.y, a.z],
            "frame_id": msg.header.frame_id,
        }
    if msg.__msgtype__ == "handroid_msgs/msg/OperatorHand":
        return {
            "keypoints": [[k.x, k.y, k.z] for k in msg.keypoints],
            "wrist": np.asarray(msg.wrist_pose).reshape(4, 4),
            "valid": bool(msg.tracking_valid),
        }
    assert msg.__msgtype__ == "handroid_msgs/msg/EpisodeEvent"
    fields = json.loads(msg.payload)
    assert msg.level == tp.event_level(msg.kind, fields)
    return {"kind": msg.kind, "t_ns": _stamp_ns(msg.header), **fields}


def assert_rosbags_reads_everything(path: Path) -> set[str]:
    """Every message of every channel deserialised by rosbags equals the project reader's."""
    ours = list(EpisodeReader(path).iter_messages())
    theirs: list[tuple[str, int, dict[str, Any]]] = []
    with rosbags.AnyReader([path]) as reader:
        assert {c.topic for c in reader.connections} == {m.topic for m in ours}
        for conn, t_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if hasattr(msg, "header"):
                assert _stamp_ns(msg.header) == t_ns, conn.topic
            theirs.append((conn.topic, t_ns, _fields(conn.topic, msg)))
    key = lambda m: (m[0], m[1])  # noqa: E731  (topic, time): both readers keep order within a topic
    ours_sorted = sorted(((m.topic, m.t_ns, m.value) for m in ours), key=key)
    assert len(theirs) == len(ours_sorted)
    for (topic, t_ns, got), (_, t_ours, value) in zip(sorted(theirs, key=key), ours_sorted, strict=True):
        assert t_ns == t_ours, topic
        assert set(got) == set(value), topic
        for k, v in value.items():
            if isinstance(v, np.ndarray) and v.dtype.kind in "fb":
                np.testing.assert_array_equal(np.asarray(got[k], v.dtype), v, err_msg=f"{topic} {k}")
            else:
                assert got[k] == (v.tolist() if isinstance(v, np.ndarray) else v), f"{topic} {k}"
    return {m.topic for m in ours}


@pytest.mark.slow
def test_teleop_grasp_demo_with_arm_and_cloud(tmp_path: Path) -> None:
    from recorders.grasp_demos import record_trial

    result = record_trial("wd40", "collect", 0, 0, str(tmp_path))
    topics = assert_rosbags_reads_everything(Path(result.path))
    assert {tp.OBJECT_POINTS, tp.ARM_JOINT_STATES, tp.OPERATOR_HAND, tp.EVENTS, "/imu/torso"} <= topics


def test_keyframe_playback_of_the_humanoid(tmp_path: Path) -> None:
    args = ["keyframe", "play", str(ROOT / "assets/keyframes/squat.json"), "--out", str(tmp_path)]
    assert main([*args, "--lead-in", "0.2", "--hold", "0.2"]) == 0
    (path,) = tmp_path.glob("*.mcap")
    assert {tp.JOINT_STATES, tp.JOINT_COMMANDS, tp.EVENTS} <= assert_rosbags_reads_everything(path)
    # What `mcap recover` rewrites from a cut file opens in rosbags too.
    cut = tmp_path / "cut" / "cut.mcap"
    cut.parent.mkdir()
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert main(["mcap", "recover", str(cut), str(tmp_path / "recovered.mcap")]) == 3  # some lost
    assert tp.EVENTS in assert_rosbags_reads_everything(tmp_path / "recovered.mcap")


def test_policy_rollout(tmp_path: Path) -> None:
    walk = ReferenceMotion.load(ROOT / "assets/policies/track_walk/reference.npz")
    k = slice(0, 50)  # the first second
    short = dataclasses.replace(
        walk,
        **{f: getattr(walk, f)[k] for f in ("joint_pos", "joint_vel", "body_pos", "body_quat")},
        **{f: getattr(walk, f)[k] for f in ("body_lin_vel", "body_ang_vel")},
    )
    ref = short.save(tmp_path / "walk_1s.npz")
    out = tmp_path / "rollout.mcap"
    policy = str(ROOT / "assets/policies/track_walk")
    assert main(["gait", "play", str(ref), "--policy", policy, "--record", str(out)]) == 0
    assert EpisodeReader(out).metadata["source"] == "policy"
    assert {tp.JOINT_STATES, tp.EVENTS} <= assert_rosbags_reads_everything(out)


def test_format1_episode_still_reads_converts_recovers_and_replays(tmp_path: Path, capsys) -> None:
    reader = EpisodeReader(FORMAT1)
    assert [e["kind"] for e in reader.events()] == ["start", "engage", "end"]
    assert reader.events()[0] == {"kind": "start", "t_ns": 0, "task": "grasp the mug"}
    assert main(["mcap", "info", str(FORMAT1)]) == 0
    out = capsys.readouterr().out
    assert "format_version='1'" in out and "episode check: ok" in out
    episodes = tmp_path / "episodes"
    episodes.mkdir()
    shutil.copy(FORMAT1, episodes / FORMAT1.name)
    assert main(["convert", str(episodes), "--out", str(tmp_path / "dataset"), "--fps", "30"]) == 0
    assert "converted 1 episode" in capsys.readouterr().out
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(FORMAT1.read_bytes()[: FORMAT1.stat().st_size * 2 // 3])
    assert main(["mcap", "recover", str(cut), str(tmp_path / "recovered.mcap")]) == 3  # some lost
    recovered = EpisodeReader(tmp_path / "recovered.mcap")
    assert recovered.events()[:2] == reader.events()[:2]
    from handroid_data.viz.episode import load_mcap_episode

    notes = load_mcap_episode(FORMAT1).notes
    assert [n.text for n in notes][:2] == ["start task=grasp the mug", "engage"]
