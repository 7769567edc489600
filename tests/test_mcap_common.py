"""A synthetic episode shared by the MCAP tests, and the writer's input checks."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from handroid_data import topics as tp
from handroid_data.episode_reader import EpisodeReader
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter, part_path
from handroid_data.errors import RecordingError

METADATA = EpisodeMetadata(embodiment="hand", task="grasp the mug", object="mug", source="synthetic", seed=7)


def _unit_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def make_episode(path: Path, seconds: float = 2.0, seed: int = 0) -> dict[str, Any]:
    """Log every topic (joints 100 Hz, clouds and hand 30 Hz-ish) and return what was logged:
    ``{topic: {"t_ns": [...], field: [...]}}`` plus ``"events"``."""
    rng = np.random.default_rng(seed)
    log: dict[str, dict[str, list[Any]]] = {}

    def keep(topic: str, t: float, **values: Any) -> None:
        entry = log.setdefault(topic, {"t_ns": []})
        entry["t_ns"].append(round(t * 1e9))
        for k, v in values.items():
            entry.setdefault(k, []).append(v)

    events = [
        (0.0, "start", {}),
        (0.0, "task", {"text": "grasp the mug"}),
        (0.5, "embodiment_switch", {"embodiment": "hand"}),
    ]
    with EpisodeWriter(path, METADATA) as w:
        for t, kind, fields in events:
            w.log_event(t, kind, **fields)
        for k in range(int(round(seconds * 100))):
            t = 0.01 * k + 1e-4  # not a multiple of the chunk interval
            p, v, e = rng.normal(size=(3, 27))
            w.log_joint_states(t, p, v, e)
            keep(tp.JOINT_STATES, t, position=p, velocity=v, effort=e)
            c = rng.normal(size=27)
            w.log_joint_commands(t, c)
            keep(tp.JOINT_COMMANDS, t, position=c)
            ap, av, ae = rng.normal(size=(3, 7))
            w.log_arm_joint_states(t, ap, av, ae)
            keep(tp.ARM_JOINT_STATES, t, position=ap, velocity=av, effort=ae)
            ac = rng.normal(size=7)
            w.log_arm_joint_commands(t, ac)
            keep(tp.ARM_JOINT_COMMANDS, t, position=ac)
            for topic in tp.POSE_TOPICS:
                pos, q = rng.normal(size=3), _unit_quat(rng)
                w.log_pose(topic, t, pos, q)
                keep(topic, t, position=pos, quat_wxyz=q)
            for name in tp.SIM_IMU_NAMES:
                q, gyro, acc = _unit_quat(rng), rng.normal(size=3), rng.normal(size=3)
                w.log_imu(name, t, q, gyro, acc)
                keep(tp.imu_topic(name), t, quat_wxyz=q, angular_velocity=gyro, linear_acceleration=acc)
            if k % 3 == 0:
                pts = rng.normal(size=(tp.POINT_COUNT, 3)).astype(np.float32)
                w.log_points(t, pts)
                keep(tp.OBJECT_POINTS, t, points=pts)
                kp, wrist, valid = rng.normal(size=(21, 3)), rng.normal(size=(4, 4)), bool(k % 2)
                w.log_operator_hand(t, kp, wrist, valid)
                keep(tp.OPERATOR_HAND, t, keypoints=kp, wrist=wrist, valid=valid)
        end = (seconds, "end", {"success": True})
        w.log_event(end[0], end[1], **end[2])
        events.append(end)
    out: dict[str, Any] = {topic: {k: np.array(v) for k, v in d.items()} for topic, d in log.items()}
    out["events"] = [{"kind": kind, "t_ns": round(t * 1e9), **f} for t, kind, f in events]
    return out


# --- the writer's checks on the control thread ---------------------------------------------


@pytest.fixture
def writer(tmp_path: Path):
    w = EpisodeWriter(tmp_path / "ep.mcap", METADATA)
    yield w
    w.close()


def test_shape_error_names_file_topic_field_and_shapes(writer: EpisodeWriter) -> None:
    with pytest.raises(RecordingError) as e:
        writer.log_joint_states(0.0, np.zeros(26), np.zeros(27), np.zeros(27))
    assert str(e.value) == f"{writer.part}: /handroid/joint_states position: expected shape (27,), got (26,)"


def test_non_finite_and_time_order_and_topic_errors(writer: EpisodeWriter) -> None:
    bad = np.zeros(27)
    bad[4] = np.nan
    with pytest.raises(
        RecordingError, match=r"joint_commands position: expected finite values, got nan at index \[4\]"
    ):
        writer.log_joint_commands(0.0, bad)
    writer.log_joint_commands(1.0, np.zeros(27))
    with pytest.raises(
        RecordingError, match="t: expected increasing times, got 500000000 ns after 1000000000 ns"
    ):
        writer.log_joint_commands(0.5, np.zeros(27))
    with pytest.raises(RecordingError, match=r"t: expected finite seconds >= 0, got -1"):
        writer.log_joint_commands(-1, np.zeros(27))
    with pytest.raises(RecordingError, match="log_pose topic: expected one of"):
        writer.log_pose("/ee/poses", 0.0, [0, 0, 0], [1, 0, 0, 0])
    with pytest.raises(RecordingError, match="quat_wxyz: expected a unit quaternion"):
        writer.log_pose(tp.EE_POSE, 0.0, [0, 0, 0], [2, 0, 0, 0])
    with pytest.raises(RecordingError, match="kind: expected one of"):
        writer.log_event(0.0, "started")
    with pytest.raises(RecordingError, match="field 'success': expected bool"):
        writer.log_event(0.0, "success", success="yes")
    with pytest.raises(RecordingError, match=r"points: expected shape \(N, 3\), got \(512, 2\)"):
        writer.log_points(0.0, np.zeros((512, 2)))
    writer.log_points(0.0, np.zeros((512, 3)))
    with pytest.raises(RecordingError, match=r"points: expected shape \(512, 3\), got \(100, 3\)"):
        writer.log_points(1.0, np.zeros((100, 3)))
    with pytest.raises(RecordingError, match="log_imu name"):
        writer.log_imu("Torso IMU", 0.0, [1, 0, 0, 0], [0, 0, 0], [0, 0, 0])


def test_errors_lose_nothing_already_logged(tmp_path: Path) -> None:
    path = tmp_path / "ep.mcap"
    with EpisodeWriter(path, METADATA) as w:
        w.log_joint_commands(0.0, np.ones(27))
        with pytest.raises(RecordingError):
            w.log_joint_commands(0.01, np.ones(3))
        w.log_joint_commands(0.02, np.full(27, 2.0))
    with pytest.raises(RecordingError, match="the recording is closed"):
        w.log_joint_commands(0.03, np.ones(27))
    t_ns, pos = EpisodeReader(path, required_topics=[tp.JOINT_COMMANDS]).joint_commands()
    assert t_ns.tolist() == [0, 20_000_000]
    assert pos[:, 0].tolist() == [1.0, 2.0]


def test_writer_refuses_to_clobber(tmp_path: Path) -> None:
    path = tmp_path / "ep.mcap"
    with EpisodeWriter(path, METADATA):
        with pytest.raises(RecordingError, match="an unfinished recording is in the way"):
            EpisodeWriter(path, METADATA)
    with pytest.raises(RecordingError, match="already exists"):
        EpisodeWriter(path, METADATA)
    assert not part_path(path).exists()


def test_metadata_is_validated() -> None:
    with pytest.raises(RecordingError, match=r"source: expected one of \['synthetic'"):
        EpisodeMetadata(embodiment="hand", task="t", object=None, source="teleop", seed=None)
    with pytest.raises(RecordingError, match="embodiment: expected one of"):
        EpisodeMetadata(embodiment="quadruped", task="t", object=None, source="avp", seed=None)
