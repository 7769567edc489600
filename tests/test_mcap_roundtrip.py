"""Every topic and the metadata come back with equal values and times; the file is complete
after a normal close, also after Ctrl-C; it opens in mcap's own reader and in Rerun."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from test_mcap_common import METADATA, make_episode

from handroid_data import topics as tp
from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from handroid_data.episode_writer import EpisodeWriter, part_path
from handroid_data.spec import JOINT_NAMES


@pytest.fixture(scope="module")
def episode(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    path = tmp_path_factory.mktemp("rt") / "episode.mcap"
    return path, make_episode(path, seconds=2.0)


def test_round_trip_every_topic(episode: tuple[Path, dict[str, Any]]) -> None:
    path, logged = episode
    r = EpisodeReader(path)
    assert r.complete and r.loss.nothing_lost
    assert r.metadata == {**METADATA.to_dict(), "seed": 7, "object": "mug"}
    assert r.metadata["software_version"] and r.metadata["spec_version"] == "1.0"
    imu_topics = [tp.imu_topic(n) for n in tp.SIM_IMU_NAMES]
    assert set(r.topics) == {*logged.keys() - {"events"}, tp.EVENTS} and len(imu_topics) == 3
    exact = np.testing.assert_array_equal

    def check(got: tuple[np.ndarray, ...], topic: str, *fields: str) -> None:
        exact(got[0], logged[topic]["t_ns"])
        assert got[0].dtype == np.int64
        for arr, name in zip(got[1:], fields, strict=True):
            exact(arr, logged[topic][name])

    check(r.joint_states(), tp.JOINT_STATES, "position", "velocity", "effort")
    check(r.joint_commands(), tp.JOINT_COMMANDS, "position")
    check(r.arm_joint_states(), tp.ARM_JOINT_STATES, "position", "velocity", "effort")
    check(r.arm_joint_commands(), tp.ARM_JOINT_COMMANDS, "position")
    for topic in tp.POSE_TOPICS:
        check(r.poses(topic), topic, "position", "quat_wxyz")
        assert set(r.frame_ids(topic)) == {"base"}
    t_ns, pts = r.points()
    assert pts.dtype == np.float32 and pts.shape == (len(t_ns), 512, 3)
    check((t_ns, pts), tp.OBJECT_POINTS, "points")
    check(r.operator_hand(), tp.OPERATOR_HAND, "keypoints", "wrist", "valid")
    assert sorted(r.imu_names()) == sorted(tp.SIM_IMU_NAMES)
    for name in tp.SIM_IMU_NAMES:
        check(r.imu(name), tp.imu_topic(name), "quat_wxyz", "angular_velocity", "linear_acceleration")
    assert r.events() == logged["events"]


def test_iter_messages_in_log_time_order(episode: tuple[Path, dict[str, Any]]) -> None:
    path, logged = episode
    r = EpisodeReader(path)
    msgs = list(r.iter_messages())
    assert len(msgs) == sum(r.topics.values())
    times = [m.t_ns for m in msgs]
    assert times == sorted(times)
    first_js = next(m for m in msgs if m.topic == tp.JOINT_STATES)
    np.testing.assert_array_equal(first_js.value["position"], logged[tp.JOINT_STATES]["position"][0])
    assert [m.value for m in msgs if m.topic == tp.EVENTS] == logged["events"]


def test_file_follows_the_documented_format(episode: tuple[Path, dict[str, Any]]) -> None:
    """Checked with mcap's own indexed reader and mcap-ros2-support's decoder."""
    path, logged = episode
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        spans = [c.message_end_time - c.message_start_time for c in summary.chunk_indexes]
        assert max(spans) < 0.5e9 and len(spans) >= 8
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert schemas[tp.JOINT_STATES] == "sensor_msgs/msg/JointState"
        assert schemas[tp.OBJECT_POINTS] == "sensor_msgs/msg/PointCloud2"
        assert schemas[tp.EE_POSE] == "geometry_msgs/msg/PoseStamped"
        assert schemas["/imu/torso"] == "sensor_msgs/msg/Imu"
        assert schemas[tp.OPERATOR_HAND] == "handroid_msgs/msg/OperatorHand"
        assert schemas[tp.EVENTS] == "handroid_msgs/msg/EpisodeEvent"
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["handroid"]["source"] == "synthetic" and meta["handroid"]["seed"] == "7"
        for _, channel, message, msg in reader.iter_decoded_messages(topics=[tp.JOINT_STATES, tp.EE_POSE]):
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == message.log_time
            if channel.topic == tp.JOINT_STATES:
                assert tuple(msg.name) == JOINT_NAMES
            else:  # xyzw in the ROS message, wxyz in the project
                q = logged[tp.EE_POSE]["quat_wxyz"][0]
                o = msg.pose.orientation
                assert [o.w, o.x, o.y, o.z] == q.tolist()
                break
        events = [
            {"kind": e.kind, "t_ns": m.log_time, **json.loads(e.payload)}
            for _, _, m, e in reader.iter_decoded_messages(topics=[tp.EVENTS])
        ]
        assert events == logged["events"]


def test_ctrl_c_inside_the_recording_still_closes_the_file(tmp_path: Path) -> None:
    path = tmp_path / "interrupted.mcap"
    with pytest.raises(KeyboardInterrupt):
        with EpisodeWriter(path, METADATA) as w:
            for k in range(50):
                w.log_joint_states(0.01 * k, np.zeros(27), np.zeros(27), np.zeros(27))
                w.log_joint_commands(0.01 * k, np.zeros(27))
            raise KeyboardInterrupt
    assert path.exists() and not part_path(path).exists()
    r = EpisodeReader(path)
    assert r.complete and r.loss.nothing_lost and r.topics[tp.JOINT_STATES] == 50


def test_cli_info(episode: tuple[Path, dict[str, Any]], capsys: pytest.CaptureFixture[str]) -> None:
    path, _ = episode
    assert main(["mcap", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "state:     complete" in out and "episode check: ok" in out
    assert "/handroid/joint_states         200    100.00  sensor_msgs/msg/JointState" in out
    assert main(["mcap", "info", "--json", str(path)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["state"] == "complete" and info["metadata"]["handroid"]["task"] == "grasp the mug"
    rows = {r["topic"]: r for r in info["topics"]}
    assert rows[tp.OBJECT_POINTS]["messages"] == 67
    assert rows[tp.JOINT_STATES]["rate_hz"] == pytest.approx(100.0)
    assert info["duration_s"] == pytest.approx(2.0)  # events at 0 s and 2 s


def test_rerun_mcap_importer_shows_joint_scalars_points_and_events(episode: tuple[Path, dict]) -> None:
    import pyarrow as pa
    import rerun.chunk as rrc

    path, logged = episode
    scalars: dict[str, list[list[float]]] = {}
    clouds: list[np.ndarray] = []
    events: list[dict[str, Any]] = []
    for chunk in rrc.McapReader(path, timeline_type="duration_ns").stream():
        batch = chunk.to_record_batch()
        entity = str(chunk.entity_path)
        if "Scalars:scalars" in batch.schema.names and entity.startswith(tp.JOINT_STATES):
            scalars.setdefault(entity, []).extend(batch.column("Scalars:scalars").to_pylist())
        if "Points3D:positions" in batch.schema.names and entity == tp.OBJECT_POINTS:
            col = batch.column("Points3D:positions")
            for row in col.to_pylist():
                clouds.append(np.array(row, np.float32))
        event_column = "handroid_msgs.msg.EpisodeEvent:message"  # decoded from the embedded definition
        if entity == tp.EVENTS and event_column in batch.schema.names:
            events += [row[0] for row in batch.column(event_column).to_pylist()]
        assert isinstance(batch, pa.RecordBatch)
    js = logged[tp.JOINT_STATES]
    for field in ("position", "velocity", "effort"):
        got = np.array(scalars[f"{tp.JOINT_STATES}/{field}"])
        np.testing.assert_array_equal(got, js[field])
    assert [(e["kind"], json.loads(e["payload"])) for e in events] == [
        (e["kind"], {k: v for k, v in e.items() if k not in ("kind", "t_ns")}) for e in logged["events"]
    ]
    assert len(clouds) == len(logged[tp.OBJECT_POINTS]["t_ns"])
    np.testing.assert_array_equal(np.stack(clouds), logged[tp.OBJECT_POINTS]["points"])
