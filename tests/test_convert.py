"""``handroid convert``: MCAP episodes -> LeRobot v3.0, end to end through the CLI."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from test_convert_common import (
    CLOUD_RATE,
    HAND_RATE,
    arm,
    arm_commands,
    commands,
    ee_pose,
    grid,
    joints,
    object_pose,
    write_grasp,
    write_keyframe,
)

from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.cli import main
from handroid_data.convert import SIDECAR, read_sidecar
from handroid_data.spec import JOINT_NAMES


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("recordings")
    rec = {
        "grasp0": write_grasp(d / "grasp0.mcap", seconds=2.0, success=True),
        "grasp1": write_grasp(d / "grasp1.mcap", seconds=1.5, success=False),
        "keyframe": write_keyframe(d / "keyframe.mcap"),
        "gap": write_grasp(d / "gap.mcap", seconds=1.5, gap=(0.5, 0.8)),
        "no_operator": write_grasp(d / "no_operator.mcap", seconds=1.0, with_operator=False),
    }
    bad = d / "bad.mcap"
    bad.write_bytes(b"this is not an MCAP file")
    rec["bad"] = bad
    full = write_grasp(d / "full.mcap", seconds=2.0)
    truncated = d / "truncated.mcap.part"  # a recorder killed after about 60 % of the episode
    truncated.write_bytes(full.read_bytes()[: int(full.stat().st_size * 0.6)])
    full.unlink()
    rec["truncated"] = truncated
    return rec


@pytest.fixture(scope="module")
def grasp_root(recordings: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("out") / "grasp"
    code = main(["convert", str(recordings["grasp0"]), str(recordings["grasp1"]), "--out", str(root)])
    assert code == 0
    return root


def _data_table(root: Path):
    import pyarrow.parquet as pq

    return pq.read_table(sorted((root / "data").glob("*/*.parquet")))


def test_grasp_features_values_and_metadata(grasp_root: Path) -> None:
    info = json.loads((grasp_root / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["robot_type"] == "handroid" and info["fps"] == 30
    assert info["total_episodes"] == 2 and info["total_frames"] == 61 + 46
    f = info["features"]
    names = list(ARM_JOINT_NAMES) + list(JOINT_NAMES)
    assert f["observation.state"] == {"dtype": "float32", "shape": [34], "names": names}
    assert f["action"]["names"] == names
    assert f["observation.point_cloud"]["shape"] == [512, 3]
    assert f["observation.object_pose"]["names"] == ["x", "y", "z", "qw", "qx", "qy", "qz"]
    assert f["observation.ee_pose"]["shape"] == [7]
    assert f["observation.operator.keypoints"]["shape"] == [21, 3]
    assert not any(ft["dtype"] in ("video", "image") for ft in f.values())

    from handroid_data.window_loader import WindowDataset

    ds = WindowDataset(grasp_root, n_obs=1, horizon=1)
    a = ds.arrays
    ep0 = a["episode_index"] == 0
    t = grid(61)  # 0 .. 2 s at 30 fps: every stream starts at 0 s and lasts 2 s
    np.testing.assert_allclose(a["timestamp"][ep0], t, atol=1e-6)
    np.testing.assert_allclose(a["observation.state"][ep0], np.hstack([arm(t), joints(t)]), atol=1e-5)
    np.testing.assert_allclose(a["action"][ep0], np.hstack([arm_commands(t), commands(t)]), atol=1e-5)
    np.testing.assert_allclose(a["observation.ee_pose"][ep0], ee_pose(t), atol=1e-6)
    np.testing.assert_allclose(a["observation.object_pose"][ep0], object_pose(t), atol=1e-6)
    cloud_k = np.floor(t * CLOUD_RATE + 1e-6)  # latest cloud at or before the tick
    np.testing.assert_array_equal(a["observation.point_cloud"][ep0][:, 0, 0], cloud_k)
    hand_k = np.floor(t * HAND_RATE + 1e-6)
    np.testing.assert_allclose(a["observation.operator.keypoints"][ep0][:, 5, 1], hand_k / 1000, atol=1e-7)
    assert ds.tasks == ["grasp the mug"]

    rows = read_sidecar(grasp_root)
    assert [(r["episode_index"], r["recording"], r["success"], r["frames"]) for r in rows] == [
        (0, "grasp0.mcap", True, 61),
        (1, "grasp1.mcap", False, 46),
    ]
    assert (
        rows[0]["object"] == "mug" and rows[0]["source"] == "synthetic" and rows[0]["task"] == "grasp the mug"
    )
    assert rows[0]["recording_complete"] is True and rows[0]["embodiment"] == "hand"


def test_loads_offline_with_lerobot_delta_timestamps(grasp_root: Path) -> None:
    from handroid_data.lerobot_compat import open_dataset

    dt = {"observation.state": [-1 / 30, 0.0], "action": [k / 30 for k in range(16)]}
    ds = open_dataset("local/grasp", grasp_root, delta_timestamps=dt)
    assert len(ds) == 107 and ds.meta.total_episodes == 2
    item = ds[60]  # last frame of episode 0
    assert item["observation.state"].shape == (2, 34) and item["action"].shape == (16, 34)
    assert item["action_is_pad"].tolist() == [False] + [True] * 15
    assert item["task"] == "grasp the mug" and int(item["episode_index"]) == 0


def test_keyframe_playback_has_joints_only(recordings: dict[str, Path], tmp_path: Path) -> None:
    root = tmp_path / "keyframe"
    assert main(["convert", str(recordings["keyframe"]), "--out", str(root), "--fps", "25"]) == 0
    info = json.loads((root / "meta" / "info.json").read_text())
    keys = {k for k in info["features"] if k not in ("timestamp", "frame_index", "episode_index", "index")}
    assert keys == {"observation.state", "action", "task_index"}
    assert info["features"]["observation.state"]["names"] == list(JOINT_NAMES)
    assert info["fps"] == 25 and info["total_frames"] == 26
    row = read_sidecar(root)[0]
    assert row["task"] == "wave" and row["success"] is None and row["object"] is None
    assert row["source"] == "keyframe" and row["embodiment"] == "humanoid"


def test_skips_are_reported_and_set_the_exit_status(
    recordings: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "mixed"
    names = ["grasp0", "keyframe", "gap", "bad", "truncated", "no_operator"]
    code = main(["convert", *(str(recordings[n]) for n in names), "--out", str(root), "--task", "pick"])
    err = capsys.readouterr()
    assert code == 3
    assert f"{recordings['gap']}: /object/points: gap of 300.0 ms after log time 0.500 s; " in err.err
    assert "expected at most --max-gap-ms 100" in err.err
    assert f"skipped: unreadable recording: {recordings['bad']}" in err.err
    assert (
        f"skipped: {recordings['keyframe']}: its streams do not match the dataset's features: missing ["
        in err.err
    )
    assert f"skipped: {recordings['no_operator']}: its streams do not match" in err.err
    assert "'observation.operator.keypoints'" in err.err
    assert f"warning: {recordings['truncated']}: truncated recording" in err.err
    assert "converted 2 episodes" in err.out and "skipped 4" in err.out
    rows = read_sidecar(root)
    assert [r["recording"] for r in rows] == ["grasp0.mcap", "truncated.mcap.part"]
    assert rows[1]["recording_complete"] is False and 0 < rows[1]["frames"] < 61
    assert {r["task"] for r in rows} == {"pick"}
    # a looser gap limit lets the gap episode through
    loose = tmp_path / "loose"
    assert main(["convert", str(recordings["gap"]), "--out", str(loose), "--max-gap-ms", "400"]) == 0


def test_nothing_converted_writes_nothing(recordings: dict[str, Path], tmp_path: Path) -> None:
    root = tmp_path / "none"
    assert main(["convert", str(recordings["bad"]), "--out", str(root), "--no-progress"]) == 1
    assert not root.exists() and list(tmp_path.iterdir()) == []


def test_an_unreadable_file_is_reported_before_lerobot_is_imported(tmp_path: Path) -> None:
    """A garbage file is skipped in well under a second: lerobot (about 10 s to import here) is
    only loaded once there is an episode to write."""
    import subprocess
    import sys
    import time

    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(np.random.default_rng(0).bytes(5000))
    probe = (
        "import sys; from handroid_data.cli import main; "
        f"code = main(['convert', {str(garbage)!r}, '--out', {str(tmp_path / 'ds')!r}, '--no-progress']); "
        "print('lerobot' in sys.modules); sys.exit(code)"
    )
    start = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    elapsed = time.perf_counter() - start
    assert run.returncode == 1 and "not an MCAP file" in run.stderr
    assert run.stdout.splitlines()[-1] == "False", "lerobot was imported for a file that holds no episode"
    assert elapsed < 5.0 and not (tmp_path / "ds").exists()


def test_bad_arguments_are_errors_without_traceback(
    grasp_root: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["convert", str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "x")]) == 2
    assert (
        "missing.mcap: input not found; expected an MCAP file or a folder of them" in capsys.readouterr().err
    )
    src = tmp_path / "src"
    src.mkdir()
    assert main(["convert", str(src), "--out", str(grasp_root)]) == 2
    assert "expected MCAP recordings (*.mcap) in this folder" in capsys.readouterr().err
    write_keyframe(src / "k.mcap")
    assert main(["convert", str(src), "--out", str(grasp_root)]) == 2
    assert "already exists; expected a new path (or pass --append" in capsys.readouterr().err
    assert main(["convert", str(src), "--out", str(tmp_path / "x"), "--append"]) == 2
    assert "--append expects an existing LeRobot dataset" in capsys.readouterr().err
    assert main(["convert", str(src), "--out", str(grasp_root), "--append", "--fps", "10"]) == 2
    assert "meta/info.json fps, robot_type: expected 10, 'handroid'" in capsys.readouterr().err


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*.parquet"))
        if "data" in p.parts or "episodes" in p.parts
    }


def test_append_keeps_existing_episodes(recordings: dict[str, Path], tmp_path: Path) -> None:
    root = tmp_path / "grow"
    assert main(["convert", str(recordings["grasp0"]), "--out", str(root)]) == 0
    before = _digest(root)
    old = _data_table(root)
    assert main(["convert", str(recordings["grasp1"]), "--out", str(root), "--append"]) == 0
    after = _digest(root)
    assert {k: after[k] for k in before} == before and len(after) > len(before)
    table = _data_table(root)
    assert table.slice(0, old.num_rows).equals(old)
    assert [r["recording"] for r in read_sidecar(root)] == ["grasp0.mcap", "grasp1.mcap"]
    assert [r["episode_index"] for r in read_sidecar(root)] == [0, 1]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left

    from handroid_data.lerobot_compat import open_dataset

    ds = open_dataset("local/grow", root)
    assert ds.meta.total_episodes == 2 and len(ds) == 61 + 46
    assert int(ds[61]["episode_index"]) == 1 and int(ds[61]["frame_index"]) == 0
    # an append whose episodes all fail leaves the dataset as it was
    assert main(["convert", str(recordings["keyframe"]), "--out", str(root), "--append"]) == 1
    assert _digest(root) == after and len(read_sidecar(root)) == 2


def test_failure_midway_leaves_no_dataset(
    recordings: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from handroid_data import lerobot_compat

    calls = []
    original = lerobot_compat.LeRobotDataset.save_episode

    def failing(self, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003
        calls.append(1)
        if len(calls) == 2:
            raise OSError("disk full")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(lerobot_compat.LeRobotDataset, "save_episode", failing)
    root = tmp_path / "broken"
    with pytest.raises(OSError, match="disk full"):
        main(["convert", str(recordings["grasp0"]), str(recordings["grasp1"]), "--out", str(root)])
    assert list(tmp_path.iterdir()) == []


def test_sidecar_is_inside_the_dataset(grasp_root: Path) -> None:
    assert (grasp_root / SIDECAR).is_file()
    assert sorted(p.name for p in (grasp_root / "meta").iterdir()) == [
        "episodes",
        "handroid_episodes.jsonl",
        "info.json",
        "stats.json",
        "tasks.parquet",
    ]
