"""``handroid demo --quick`` runs end to end and leaves outputs that open."""

import pytest

from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from handroid_data.reference_motion import ReferenceMotion
from handroid_data.window_loader import WindowDataset


@pytest.mark.slow
def test_demo_quick(tmp_path, capsys):
    assert main(["demo", "--quick", "--out", str(tmp_path)]) == 0
    assert "0 stage(s) failed" in capsys.readouterr().out
    (episode,) = (tmp_path / "demos").glob("*.mcap")
    assert EpisodeReader(episode).complete
    windows = WindowDataset(tmp_path / "dataset", n_obs=2, horizon=16)
    assert len(windows) > 100 and windows[0]["observation.state"].shape == (2, 34)
    assert ReferenceMotion.load(tmp_path / "gait" / "walk.npz").joint_pos.shape[1] == 27
    assert (tmp_path / "gait" / "walk.png").stat().st_size > 10_000
