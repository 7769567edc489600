"""``handroid viz``: an MCAP episode and an evaluation folder saved to ``.rrd`` and read back
with rerun's own reader (entity paths, frame counts, body poses against forward kinematics)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_viz_common import (
    CLOUD_RATE,
    HAND_RATE,
    INVALID_HAND_SAMPLE,
    RATE,
    Rrd,
    arm_joints,
    fk_body,
    hand_joints,
    rotation_xyzw,
    write_episode,
)

from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.cli import main
from handroid_data.spec import JOINT_NAMES, SPEC

SECONDS = 1.0
FRAMES = int(SECONDS * RATE) + 1


@pytest.fixture(scope="module")
def mcap_rrd(tmp_path_factory: pytest.TempPathFactory) -> Rrd:
    d = tmp_path_factory.mktemp("viz")
    episode = write_episode(d / "grasp.mcap", SECONDS)
    out = d / "grasp.rrd"
    assert main(["viz", str(episode), "--save", str(out)]) == 0
    assert not out.with_name("grasp.rrd.part").exists()
    return Rrd.read(out)


def test_entity_paths(mcap_rrd: Rrd) -> None:
    assert mcap_rrd.n_recordings == 1 and mcap_rrd.n_blueprints == 1
    for body in ("handroid_torso", "m2_flex3_link", "m6_slide_v_carriage", "fr3_link0", "fr3_link7", "table"):
        assert f"/world/robot/{body}" in mcap_rrd.static, body
    for path in (
        "/world/object/points",
        "/world/object/pose",
        "/world/ee/pose",
        "/world/ee/target",
        "/world/operator/wrist",
        "/world/operator/wrist/keypoints",
        "/world/operator/wrist/skeleton",
        "/events",
    ):
        assert path in mcap_rrd.temporal, path
    joints = {e for e in mcap_rrd.temporal if e.startswith("/joints/")}
    expected = {f"/joints/arm/{n}/{k}" for n in ARM_JOINT_NAMES for k in ("measured", "command")}
    expected |= {f"/joints/{j.module}/{j.name}/{k}" for j in SPEC.joints for k in ("measured", "command")}
    assert joints == expected
    # Series are named from the spec: the joint's role in the hand embodiment.
    names = mcap_rrd.static_value("/joints/II/m2_flex1/measured", "SeriesLines:names")
    assert names == ["index_mcp_flexion (measured)"]


def test_frame_counts_and_timelines(mcap_rrd: Rrd) -> None:
    frames, translations = mcap_rrd.column("/world/robot/m2_flex3_link", "Transform3D:translation")
    assert frames.tolist() == list(range(FRAMES)) and len(translations) == FRAMES
    times, _ = mcap_rrd.column("/world/robot/m2_flex3_link", "Transform3D:translation", index="time")
    np.testing.assert_allclose(times, np.arange(FRAMES) / RATE, atol=1e-9)
    # Bodies welded to the world (arm base, table) are logged once, statically.
    assert "/world/robot/fr3_link0" not in mcap_rrd.temporal
    _, clouds = mcap_rrd.column("/world/object/points", "Points3D:positions")
    assert len(clouds) == int(SECONDS * CLOUD_RATE) + 1 and all(len(c) == 512 for c in clouds)
    assert np.asarray(clouds[2]).tolist() == [[2.0, 2.0, 2.0]] * 512
    cloud_frames, _ = mcap_rrd.column("/world/object/points", "Points3D:positions")
    assert cloud_frames.tolist() == [round(k * RATE / CLOUD_RATE) for k in range(len(clouds))]
    _, keypoints = mcap_rrd.column("/world/operator/wrist/keypoints", "Points3D:positions")
    assert len(keypoints) == int(SECONDS * HAND_RATE) + 1 - 1  # the invalid sample is not drawn
    _, strips = mcap_rrd.column("/world/operator/wrist/skeleton", "LineStrips3D:strips")
    assert len(strips[0]) == 5 and all(len(s) == 5 for s in strips[0])
    assert len(keypoints[INVALID_HAND_SAMPLE]) == 21


@pytest.mark.parametrize("frame", [0, 17, FRAMES - 1])
def test_body_transform_equals_forward_kinematics(mcap_rrd: Rrd, frame: int) -> None:
    t = np.arange(FRAMES) / RATE
    q, a = hand_joints(t)[frame], arm_joints(t)[frame]
    for body in ("m2_flex3_link", "handroid_torso", "fr3_link5"):
        entity = f"/world/robot/{body}"
        frames, translation = mcap_rrd.column(entity, "Transform3D:translation")
        _, quaternion = mcap_rrd.column(entity, "Transform3D:quaternion")
        k = int(np.flatnonzero(frames == frame)[0])
        pos, rot = fk_body("hand_on_arm", body, q, a)
        np.testing.assert_allclose(translation[k][0], pos, atol=2e-6)
        np.testing.assert_allclose(rotation_xyzw(quaternion[k][0]), rot, atol=2e-6)


def test_joint_series_and_event_log(mcap_rrd: Rrd) -> None:
    t = np.arange(FRAMES) / RATE
    i = JOINT_NAMES.index("m3_flex2")
    _, measured = mcap_rrd.column("/joints/III/m3_flex2/measured", "Scalars:scalars")
    _, command = mcap_rrd.column("/joints/III/m3_flex2/command", "Scalars:scalars")
    np.testing.assert_allclose(np.ravel(measured), hand_joints(t)[:, i], atol=1e-12)
    np.testing.assert_allclose(np.ravel(command), hand_joints(t)[:, i] + 0.01, atol=1e-12)
    _, arm_command = mcap_rrd.column("/joints/arm/fr3_joint4/command", "Scalars:scalars")
    np.testing.assert_allclose(np.ravel(arm_command), arm_joints(t)[:, 3] - 0.02, atol=1e-12)
    _, text = mcap_rrd.column("/events", "TextLog:text")
    flat = [s for row in text for s in row]
    assert flat[0] == "start" and "task text=grasp the mug" in flat
    assert flat[-1] == "success label: True" and "end success=True" in flat
    # The ee target is logged as a pose with xyzw quaternions (wxyz (0, 1, 0, 0) -> xyzw (1, 0, 0, 0)).
    _, target_q = mcap_rrd.column("/world/ee/target", "Transform3D:quaternion")
    assert target_q[0][0] == [1.0, 0.0, 0.0, 0.0]


@pytest.fixture(scope="module")
def eval_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("eval")
    (root / "rollouts").mkdir()
    write_episode(root / "rollouts" / "arm.mcap", 0.4)
    write_episode(root / "fixed.mcap", 0.3, arm=False)
    write_episode(root / "walk.mcap", 0.2, arm=False, embodiment="humanoid")
    (root / "results.json").write_text("{}")
    return root


def test_evaluation_folder_one_prefix_per_episode(eval_folder: Path, tmp_path: Path) -> None:
    from envs.scenes import load_model
    from handroid_data.viz import visualize

    report = visualize(eval_folder, save=tmp_path / "eval.rrd")
    assert [(e.name, e.prefix, e.scene, e.n_frames) for e in report.episodes] == [
        ("fixed", "episodes/fixed", "hand_fixed", 16),
        ("rollouts_arm", "episodes/rollouts_arm", "hand_on_arm", 21),
        ("walk", "episodes/walk", "humanoid", 11),
    ]
    rrd = Rrd.read(tmp_path / "eval.rrd")
    assert rrd.n_recordings == 1 and rrd.n_blueprints == 1
    assert "/episodes/rollouts_arm/joints/arm/fr3_joint1/measured" in rrd.temporal
    assert not any(e.startswith("/episodes/fixed/joints/arm") for e in rrd.entities)
    # Humanoid without a base-pose stream: the torso stays at its home pose, limbs follow the joints.
    home = load_model("humanoid").key("home").qpos
    _, torso = rrd.column("/episodes/walk/world/robot/handroid_torso", "Transform3D:translation")
    np.testing.assert_allclose(np.array([p[0] for p in torso]), np.tile(home[:3], (11, 1)), atol=1e-6)
    _, hip = rrd.column("/episodes/walk/joints/III/m3_flex1/measured", "Scalars:scalars")
    assert len(hip) == 11
    assert rrd.static_value("/episodes/walk/joints/III/m3_flex1/measured", "SeriesLines:names") == [
        "left_hip_pitch (measured)"
    ]
    frames, foot = rrd.column("/episodes/walk/world/robot/m3_roll_link", "Transform3D:translation")
    t = np.arange(11) / RATE
    pos, _ = fk_body("humanoid", "m3_roll_link", hand_joints(t, "humanoid")[7])
    np.testing.assert_allclose(foot[7][0], pos, atol=2e-6)
    # Hand without an arm: the fixed hand, whose torso never moves (static transform).
    assert "/episodes/fixed/world/robot/handroid_torso" not in rrd.temporal
    _, tip = rrd.column("/episodes/fixed/world/robot/m5_flex3_link", "Transform3D:translation")
    pos, _ = fk_body("hand_fixed", "m5_flex3_link", hand_joints(np.arange(16) / RATE)[9])
    np.testing.assert_allclose(tip[9][0], pos, atol=2e-6)


def test_episode_option_and_errors(eval_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from handroid_data.viz import find_episodes

    assert [s.name for s in find_episodes(eval_folder, episode=2)] == ["walk"]
    assert main(["viz", str(eval_folder), "--episode", "3", "--save", str(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err
    assert (
        err.strip() == f"handroid viz: error: {eval_folder}: --episode: expected 0 .. 2 (3 recordings), got 3"
    )
    assert main(["viz", str(eval_folder / "fixed.mcap"), "--episode", "0"]) == 2
    assert "--episode applies to a dataset or a folder of episodes" in capsys.readouterr().err
    assert main(["viz", str(tmp_path / "missing.mcap")]) == 2
    assert "not found; expected an MCAP episode, a LeRobot dataset root" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["viz", str(tmp_path / "empty")]) == 2
    assert "expected MCAP episodes (*.mcap) below this folder" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.rrd*"))


def test_default_output_is_a_temporary_rrd(eval_folder: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["viz", str(eval_folder / "walk.mcap")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("saved ") and "; open it with: " in out[0]
    viewer, rrd = out[0].split("; open it with: ")[1].rsplit(" ", 1)
    assert Path(viewer).name == "rerun"  # on PATH, or the one installed with rerun-sdk
    path = Path(rrd)
    assert path.name == "walk.rrd" and path.is_file()
    assert out[-1].startswith("logged 1 episodes, 11 robot frames -> ")
    assert Rrd.read(path).n_recordings == 1
    path.unlink()
    path.parent.rmdir()


def test_spawn_without_a_display_fails_before_writing(
    eval_folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    out = tmp_path / "walk.rrd"
    assert main(["viz", str(eval_folder / "walk.mcap"), "--spawn", "--save", str(out)]) == 2
    assert capsys.readouterr().err.strip() == (
        "handroid viz: error: --spawn: no display (DISPLAY / WAYLAND_DISPLAY unset); "
        "use --save OUT.rrd or --serve"
    )
    assert not list(tmp_path.iterdir())
