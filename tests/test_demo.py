"""``handroid demo --quick`` runs end to end and leaves outputs that open in lerobot and Rerun."""

import json

import pytest
from test_viz_common import Rrd

from envs.objects import OBJECTS
from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from handroid_data.reference_motion import ReferenceMotion
from handroid_data.window_loader import WindowDataset


@pytest.mark.slow
def test_demo_quick(tmp_path, capsys):
    assert main(["demo", "--quick", "--out", str(tmp_path)]) == 0
    assert "0 stage(s) failed" in capsys.readouterr().out
    episodes = sorted((tmp_path / "grasp" / "episodes").glob("*.mcap"))
    assert len(episodes) == 6 and EpisodeReader(episodes[0]).complete
    from handroid_data.lerobot_compat import LeRobotDataset

    dataset = LeRobotDataset("local/handroid_grasp", root=tmp_path / "grasp" / "dataset")
    assert dataset.num_episodes == 6
    windows = WindowDataset(tmp_path / "grasp" / "dataset", n_obs=2, horizon=16)
    assert windows[0]["observation.point_cloud"].shape == (2, 512, 3)
    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert set(results["objects"]) == set(OBJECTS) and results["policy"] == "policy (ensemble)"
    assert (tmp_path / "policy" / "model.safetensors").is_file() and (
        tmp_path / "policy" / "loss.png"
    ).is_file()
    for name in ("demonstration", "rollout"):
        rrd = Rrd.read(tmp_path / f"{name}.rrd")
        assert rrd.n_recordings == 1 and any(e.startswith("/world/robot") for e in rrd.entities)
    assert ReferenceMotion.load(tmp_path / "gait" / "walk.npz").joint_pos.shape[1] == 27
    # The default walk, tracked by the shipped policy, recorded and saved for Rerun.
    tracked = EpisodeReader(tmp_path / "gait" / "tracked_walk.mcap")
    assert tracked.complete and tracked.episode_metadata.source == "policy"
    rrd = Rrd.read(tmp_path / "walk.rrd")
    assert rrd.n_recordings == 1 and any(e.startswith("/world/robot") for e in rrd.entities)
