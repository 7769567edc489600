"""Keyframe playback through the Robot interface, MCAP recording, the exports and the CLI."""

import json

import numpy as np
import pytest

import assets
from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from handroid_data.reference_motion import ReferenceMotion
from handroid_data.spec import SPEC
from recorders import keyframe_playback as kp
from recorders.keyframes import Keyframe, KeyframeMotion, SequenceEntry, dense_trajectory

D = np.array(SPEC.default_pose("humanoid"))


def _squat(rate: float = 50.0) -> KeyframeMotion:
    down = D.copy()
    for leg in ("m3", "m4"):
        down[SPEC.index(f"{leg}_flex1")] = 0.7
        down[SPEC.index(f"{leg}_flex2")] = -1.4
        down[SPEC.index(f"{leg}_flex3")] = 0.7
    return KeyframeMotion(
        "humanoid",
        rate,
        (Keyframe("stand", tuple(D)), Keyframe("down", tuple(down))),
        (SequenceEntry("stand", 0.0), SequenceEntry("down", 0.6), SequenceEntry("stand", 1.2)),
    )


@pytest.fixture()
def squat_file(tmp_path):
    return _squat().save(tmp_path / "squat.json")


def test_exported_reference_has_consistent_shapes_and_finite_difference_velocities(tmp_path):
    m = _squat()
    ref = kp.export_reference(m, tmp_path / "ref.npz")
    loaded = ReferenceMotion.load(tmp_path / "ref.npz")
    t, q = dense_trajectory(m)
    T, B = len(t), len(loaded.body_names)
    assert loaded.fps == 50.0 and loaded.num_frames == T == 61
    assert loaded.joint_pos.shape == loaded.joint_vel.shape == (T, 27)
    assert loaded.body_pos.shape == loaded.body_lin_vel.shape == loaded.body_ang_vel.shape == (T, B, 3)
    assert loaded.body_quat.shape == (T, B, 4) and loaded.anchor_body == "m7_yaw_link"
    np.testing.assert_allclose(loaded.joint_pos, q)  # the authored joints, exactly
    dt = 1.0 / 50.0
    np.testing.assert_allclose(loaded.joint_vel[1:-1], (q[2:] - q[:-2]) / (2 * dt), atol=1e-9)
    np.testing.assert_allclose(loaded.joint_vel[0], (q[1] - q[0]) / dt, atol=1e-9)
    p = loaded.body_pos
    np.testing.assert_allclose(loaded.body_lin_vel[1:-1], (p[2:] - p[:-2]) / (2 * dt), atol=1e-9)
    np.testing.assert_allclose(loaded.body_lin_vel[-1], (p[-1] - p[-2]) / dt, atol=1e-9)
    # The root rests on the floor: the hip goes down in the squat and comes back.
    hip = p[:, loaded.body_index("m7_yaw_link"), 2]
    assert hip[30] < hip[0] - 0.02 and hip[-1] == pytest.approx(hip[0], abs=1e-6)
    np.testing.assert_allclose(ref.body_pos, loaded.body_pos)


def test_reference_from_physics_uses_the_simulated_root(tmp_path):
    ref = kp.export_reference(_squat(), tmp_path / "ref.npz", root="physics")
    assert ref.num_frames == 61
    torso = ref.body_pos[:, ref.body_index("handroid_torso")]
    assert np.ptp(torso[:, 2]) > 0.02  # it squats under physics too
    with pytest.raises(kp.PlaybackError, match="root: expected one of"):
        kp.export_reference(_squat(), tmp_path / "x.npz", root="air")


def test_play_streams_the_targets_and_records_commands_and_states(tmp_path):
    m = _squat()
    summary = kp.record(m, tmp_path / "ep.mcap", task="squat", lead_in_s=0.2, hold_s=0.2)
    assert summary.ticks == 10 + 61 + 10 and summary.upright and summary.max_tilt_deg < 10
    reader = EpisodeReader(tmp_path / "ep.mcap")
    t_c, cmd = reader.joint_commands()
    t_s, pos, _, _ = reader.joint_states()
    assert len(t_c) == summary.ticks and len(t_s) == summary.ticks + 1
    np.testing.assert_allclose(cmd[10:71], dense_trajectory(m)[1])
    np.testing.assert_allclose(np.diff(t_c) * 1e-9, 1.0 / 50.0, atol=1e-6)
    assert np.abs(pos[-1] - cmd[-1]).max() < 0.05  # the servos got there
    assert [e["kind"] for e in reader.events()] == ["start", "end"]
    assert reader.metadata["source"] == "keyframe" and reader.metadata["task"] == "squat"


def test_play_rejects_a_robot_at_another_rate():
    robot = kp.make_robot("sim", "humanoid", 100.0)
    with pytest.raises(kp.PlaybackError, match="does not match rate_hz 50"):
        kp.play(_squat(), robot)
    with pytest.raises(kp.PlaybackError, match="backend: expected one of"):
        kp.make_robot("moon", "humanoid", 50.0)


def test_fall_detection_flags_a_tipping_motion():
    lean = D.copy()
    for leg in ("m3", "m4"):
        lean[SPEC.index(f"{leg}_flex3")] = -1.3  # ankles far back: the robot tips forward
        lean[SPEC.index(f"{leg}_flex1")] = 1.5
    m = KeyframeMotion(
        "humanoid",
        50.0,
        (Keyframe("stand", tuple(D)), Keyframe("lean", tuple(lean))),
        (SequenceEntry("stand", 0.0), SequenceEntry("lean", 0.5)),
    )
    preview = kp.physics_preview(m, lead_in_s=0.0, hold_s=1.5)
    assert not preview.summary.upright and "FALLS at" in preview.summary.line()
    assert preview.qpos.shape == (preview.summary.ticks + 1, 34)


def test_cli_play_and_bad_file(squat_file, tmp_path, capsys):
    assert (
        main(["keyframe", "play", str(squat_file), "--backend", "sim", "--out", str(tmp_path / "eps")]) == 0
    )
    out = capsys.readouterr().out
    assert "stays upright" in out and "recorded" in out
    assert len(list((tmp_path / "eps").glob("squat-*.mcap"))) == 1
    data = json.loads(squat_file.read_text())
    data["sequence"][1]["keyframe"] = "jump"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert main(["keyframe", "play", str(bad), "--backend", "sim"]) == 2
    assert (
        f"{bad}: field 'sequence[1].keyframe': expected one of the keyframe names" in capsys.readouterr().err
    )


def test_cli_export_reference_and_mcap(squat_file, tmp_path, capsys):
    ref = tmp_path / "squat.npz"
    assert main(["keyframe", "export", str(squat_file), "--to", "reference", "--out", str(ref)]) == 0
    assert ReferenceMotion.load(ref).num_frames == 61
    ep = tmp_path / "squat.mcap"
    assert main(["keyframe", "export", str(squat_file), "--to", "mcap", "--out", str(ep)]) == 0
    assert EpisodeReader(ep).topics["/handroid/joint_commands"] == 61 + 25
    assert main(["keyframe", "export", str(squat_file), "--to", "mcap", "--out", str(ep)]) == 2
    assert "already exists" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_export_lerobot(squat_file, tmp_path):
    root = tmp_path / "ds"
    assert main(["keyframe", "export", str(squat_file), "--to", "lerobot", "--out", str(root)]) == 0
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["fps"] == 50 and info["total_episodes"] == 1 and info["total_frames"] == 61 + 25
    assert info["features"]["action"]["names"] == list(SPEC.joint_names)
    assert not list(tmp_path.glob(".keyframe-export-*"))  # the temporary episode is gone


@pytest.mark.parametrize(
    "name, upright", [("walk", True), ("squat", True), ("wave", True), ("pushup", False)]
)
def test_examples_behave_as_docs_keyframes_md_says(name, upright):
    m = KeyframeMotion.load(assets.path("keyframes", f"{name}.json"))
    summary = kp.play(m, kp.make_robot("sim", m.embodiment, m.rate_hz))
    assert summary.upright is upright, summary.line()
