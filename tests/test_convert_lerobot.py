"""lerobot integration: the quiet import, the writer shortcut, and lerobot's own visualiser."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from test_convert_common import write_grasp, write_keyframe

from handroid_data import lerobot_compat as lc
from handroid_data.convert import convert, episode_buffer
from handroid_data.episode_frames import read_episode


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("viz")
    paths = [write_grasp(d / "a.mcap", seconds=0.5), write_grasp(d / "b.mcap", seconds=0.4)]
    assert convert(paths, d / "ds", progress=False).episodes == 2
    return d / "ds"


def test_torchcodec_noise_is_filtered(caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture) -> None:
    from lerobot.utils.import_utils import get_safe_default_video_backend

    with caplog.at_level(logging.DEBUG):
        backend = get_safe_default_video_backend()  # what LeRobotDataset() calls without video_backend
    assert backend in ("pyav", "torchcodec")
    assert "torchcodec" not in caplog.text
    assert "Traceback" not in capfd.readouterr().err


@pytest.mark.parametrize("record", [write_grasp, write_keyframe])
def test_tabular_writes_change_nothing_on_disk(record, tmp_path: Path) -> None:  # noqa: ANN001
    episode = read_episode(record(tmp_path / "ep.mcap"), fps=30)
    features = episode.layout.features()
    tables, stats = [], []
    for name, fast in (("stock", False), ("fast", True)):
        ds = lc.create_dataset("local/x", tmp_path / name, 30, features, "handroid")
        with lc.quiet_datasets():
            if fast:
                with lc.tabular_writes(ds):
                    ds.save_episode(episode_data=episode_buffer(episode, 0, 30))
            else:
                ds.save_episode(episode_data=episode_buffer(episode, 0, 30))
        ds.finalize()
        tables.append(pq.read_table(tmp_path / name / "data" / "chunk-000" / "file-000.parquet"))
        stats.append(json.loads((tmp_path / name / "meta" / "stats.json").read_text()))
    assert tables[0].schema == tables[1].schema and tables[0].equals(tables[1])
    assert stats[0] == stats[1]
    import lerobot.datasets.dataset_writer as dw

    assert dw.embed_images is not lc._identity  # restored after the block


def test_lerobot_visualiser_writes_a_recording(root: Path, tmp_path: Path) -> None:
    rrd = lc.visualize_episode("local/ds", root, 1, tmp_path)
    assert rrd == tmp_path / "local_ds_episode_1.rrd"
    data = rrd.read_bytes()
    assert data[:4] == b"RRF2"  # a Rerun recording file
    assert b"action" in data and b"state" in data  # the entities the visualiser logs


@pytest.mark.slow
def test_lerobot_dataset_viz_command(root: Path, tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("lerobot-dataset-viz")
    args = [str(exe), "--repo-id", "local/ds", "--root", str(root), "--episode-index", "0"]
    args += ["--save", "1", "--output-dir", str(tmp_path), "--num-workers", "0"]
    done = subprocess.run(
        args, capture_output=True, text=True, timeout=300, env={**os.environ, "HF_HUB_OFFLINE": "1"}
    )
    assert done.returncode == 0, done.stderr[-2000:]
    data = (tmp_path / "local_ds_episode_0.rrd").read_bytes()
    assert data[:4] == b"RRF2" and b"action" in data and b"state" in data
