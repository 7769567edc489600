"""WindowDataset returns exactly what LeRobotDataset returns with the equivalent delta_timestamps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from test_convert_common import write_grasp

from handroid_data.convert import convert
from handroid_data.window_loader import DatasetFormatError, WindowDataset, WindowSpec, collate_windows


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("windows")
    # one episode shorter than the action horizon, so windows clamp at both ends
    paths = [write_grasp(d / f"ep{i}.mcap", seconds=s) for i, s in enumerate((1.0, 0.3, 0.7))]
    report = convert(paths, d / "ds", fps=30, progress=False)
    assert report.episodes == 3 and report.frames == 31 + 10 + 22
    return d / "ds"


def assert_same_item(ours: dict, theirs: dict, where: str) -> None:
    assert ours.keys() == theirs.keys(), f"{where}: keys {ours.keys() ^ theirs.keys()}"
    for key, ref in theirs.items():
        got = ours[key]
        if isinstance(ref, str | list):  # task text(s)
            assert got == ref, f"{where} {key}"
            continue
        assert got.dtype == ref.dtype and got.shape == ref.shape, f"{where} {key}: {got.dtype} {got.shape}"
        assert torch.equal(got, ref), f"{where} {key}"


def _lerobot(root: Path, ds: WindowDataset):
    from handroid_data.lerobot_compat import open_dataset

    return open_dataset("local/ds", root, delta_timestamps=ds.delta_timestamps)


@pytest.mark.slow  # about 10 s: LeRobotDataset serves some 20 windows/s here
def test_equals_lerobot_on_200_random_indices(root: Path) -> None:
    ours = WindowDataset(root, n_obs=2, horizon=16)
    assert ours.delta_timestamps["action"] == [k / 30 for k in range(16)]
    assert ours.delta_timestamps["observation.point_cloud"] == [-1 / 30, 0.0]
    assert set(ours.delta_timestamps) == {k for k in ours.features if k.startswith("observation.")} | {
        "action"
    }
    theirs = _lerobot(root, ours)
    assert len(ours) == len(theirs) == 63
    rng = np.random.default_rng(0)
    # random, plus the edges: episode starts (observation padding), the short episode's end
    indices = np.concatenate([[0, 31, 40], rng.integers(0, len(ours), 197)])
    for i in indices:
        assert_same_item(ours[int(i)], theirs[int(i)], f"index {i}")
    batch = ours.get_batch(indices)
    assert batch["action"].shape == (200, 16, 34) and batch["observation.point_cloud"].shape == (
        200,
        2,
        512,
        3,
    )
    assert batch["observation.state_is_pad"][1].tolist() == [True, False]
    assert batch["action_is_pad"][2].tolist() == [False] + [True] * 15


def test_other_windows_and_memmap_equal_lerobot(root: Path, tmp_path: Path) -> None:
    ours = WindowDataset(root, n_obs=3, horizon=4, action_offset=-2, memmap_dir=tmp_path / "cache")
    assert isinstance(ours.arrays["observation.point_cloud"], np.memmap)
    assert ours.delta_timestamps["action"] == [-2 / 30, -1 / 30, 0.0, 1 / 30]
    theirs = _lerobot(root, ours)
    for i in (0, 1, 2, 30, 31, 32, 40, 41, 62, 17):
        assert_same_item(ours[i], theirs[i], f"index {i}")
    again = WindowDataset(root, n_obs=3, horizon=4, action_offset=-2, memmap_dir=tmp_path / "cache")
    assert_same_item(again[-1], theirs[62], "index -1")


def test_dataloader_batches_equal_the_items(root: Path) -> None:
    ds = WindowDataset(root, n_obs=2, horizon=16)
    loader = torch.utils.data.DataLoader(ds, batch_size=16, shuffle=True, collate_fn=collate_windows)
    loader.generator = torch.Generator().manual_seed(0)
    seen = []
    for batch in loader:
        seen += batch["index"].tolist()
        for b, i in enumerate(batch["index"].tolist()):
            one = {k: v[b] for k, v in batch.items()}
            assert_same_item(one, ds[i], f"batch item {i}")
    assert sorted(seen) == list(range(len(ds)))
    default = next(iter(torch.utils.data.DataLoader(ds, batch_size=8)))  # default collate works too
    assert_same_item(default, ds.get_batch(range(8)), "default collate")


def test_bad_specs_and_paths(tmp_path: Path) -> None:
    with pytest.raises(DatasetFormatError, match="WindowSpec n_obs: expected an integer >= 1, got 0"):
        WindowSpec(n_obs=0)
    with pytest.raises(DatasetFormatError, match="WindowSpec horizon: expected an integer >= 1, got 1.5"):
        WindowSpec(horizon=1.5)  # type: ignore[arg-type]
    with pytest.raises(
        DatasetFormatError, match=r"nowhere/meta/info.json: expected a LeRobot dataset's info"
    ):
        WindowDataset(tmp_path / "nowhere")


def test_index_out_of_range(root: Path) -> None:
    ds = WindowDataset(root)
    with pytest.raises(IndexError, match="expected 0 <= index < 63, got 63 .. 63"):
        ds[63]
