"""``handroid viz DATASET --episode N``: a LeRobot episode (converted from synthetic MCAP
recordings) saved to ``.rrd`` and read back with rerun's own reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_convert_common import write_grasp
from test_viz_common import Rrd, fk_body, rotation_xyzw

from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.cli import main
from handroid_data.spec import JOINT_NAMES

FPS = 30


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from handroid_data.convert import convert

    d = tmp_path_factory.mktemp("dataset")
    recordings = [
        write_grasp(d / "grasp0.mcap", seconds=1.0, success=True),
        write_grasp(d / "grasp1.mcap", seconds=1.5, success=False),
    ]
    report = convert(recordings, d / "grasp", fps=FPS, progress=False, log=lambda _: None)
    assert report.written and report.episodes == 2
    return d / "grasp"


@pytest.fixture(scope="module")
def episode_rrd(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Rrd:
    out = tmp_path_factory.mktemp("rrd") / "episode1.rrd"
    assert main(["viz", str(dataset), "--episode", "1", "--save", str(out)]) == 0
    return Rrd.read(out)


def _episode_rows(root: Path, episode: int) -> dict[str, np.ndarray]:
    import pyarrow.parquet as pq

    table = pq.read_table(
        sorted((root / "data").glob("*/*.parquet")), filters=[("episode_index", "==", episode)]
    )
    table = table.sort_by("frame_index")
    return {
        "state": np.array(table.column("observation.state").to_pylist(), np.float64),
        "action": np.array(table.column("action").to_pylist(), np.float64),
        "timestamp": np.array(table.column("timestamp").to_pylist(), np.float64),
        "object_pose": np.array(table.column("observation.object_pose").to_pylist(), np.float64),
    }


def test_dataset_entity_paths_and_frames(dataset: Path, episode_rrd: Rrd) -> None:
    assert episode_rrd.n_recordings == 1 and episode_rrd.n_blueprints == 1
    rows = _episode_rows(dataset, 1)
    n = len(rows["state"])
    assert n == 46  # 1.5 s at 30 fps, both ends included
    for path in (
        "/world/robot/m2_flex3_link",
        "/world/robot/fr3_link3",
        "/world/object/points",
        "/world/object/pose",
        "/world/ee/pose",
        "/world/operator/wrist/keypoints",
        "/joints/arm/fr3_joint7/measured",
        "/joints/V/m5_abd/command",
        "/events",
    ):
        assert path in episode_rrd.temporal, path
    assert "/world/ee/target" not in episode_rrd.entities  # the dataset has no ee target
    frames, _ = episode_rrd.column("/world/robot/m2_flex3_link", "Transform3D:translation")
    assert frames.tolist() == list(range(n))
    times, _ = episode_rrd.column("/joints/II/m2_abd/measured", "Scalars:scalars", index="time")
    np.testing.assert_allclose(times, rows["timestamp"] - rows["timestamp"][0], atol=1e-6)
    _, clouds = episode_rrd.column("/world/object/points", "Points3D:positions")
    assert len(clouds) == n and len(clouds[0]) == 512


@pytest.mark.parametrize("frame", [0, 29])
def test_dataset_body_transform_equals_forward_kinematics(
    dataset: Path, episode_rrd: Rrd, frame: int
) -> None:
    state = _episode_rows(dataset, 1)["state"][frame]
    arm, joints = state[: len(ARM_JOINT_NAMES)], state[len(ARM_JOINT_NAMES) :]
    for body in ("m4_flex3_link", "fr3_link6"):
        entity = f"/world/robot/{body}"
        frames, translation = episode_rrd.column(entity, "Transform3D:translation")
        _, quaternion = episode_rrd.column(entity, "Transform3D:quaternion")
        pos, rot = fk_body("hand_on_arm", body, joints, arm)
        np.testing.assert_allclose(translation[frame][0], pos, atol=2e-6)
        np.testing.assert_allclose(rotation_xyzw(quaternion[frame][0]), rot, atol=2e-6)


def test_dataset_series_object_pose_and_label(dataset: Path, episode_rrd: Rrd) -> None:
    rows = _episode_rows(dataset, 1)
    k = len(ARM_JOINT_NAMES) + JOINT_NAMES.index("m5_flex2")
    _, command = episode_rrd.column("/joints/V/m5_flex2/command", "Scalars:scalars")
    np.testing.assert_allclose(np.ravel(command), rows["action"][:, k], atol=1e-7)
    _, arm = episode_rrd.column("/joints/arm/fr3_joint2/measured", "Scalars:scalars")
    np.testing.assert_allclose(np.ravel(arm), rows["state"][:, 1], atol=1e-7)
    _, obj = episode_rrd.column("/world/object/pose", "Transform3D:translation")
    np.testing.assert_allclose(obj[10][0], rows["object_pose"][10, :3], atol=1e-6)
    _, text = episode_rrd.column("/events", "TextLog:text")
    flat = [s for row in text for s in row]
    assert flat[-1] == "success label: False" and "task text=grasp the mug" in flat


def test_dataset_episode_out_of_range(dataset: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["viz", str(dataset), "--episode", "2"]) == 2
    assert (
        capsys.readouterr().err.strip()
        == f"handroid viz: error: {dataset}: --episode: expected 0 .. 1, got 2"
    )
