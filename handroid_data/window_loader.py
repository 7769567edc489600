"""Fast training windows from a LeRobot v3.0 dataset, equal to what ``LeRobotDataset`` returns.

:class:`WindowDataset` reads the dataset's parquet files once into contiguous numpy arrays (or
memory-maps ``.npy`` copies of them) and cuts observation-history / action-horizon windows by
fancy indexing, a whole batch at a time. It returns exactly what

    LeRobotDataset(repo_id, root=ROOT, delta_timestamps=spec.delta_timestamps(features, fps))

returns for the same index (same keys, dtypes, shapes and values): every ``observation.*`` key
gets the observation deltas ``-(n_obs-1) .. 0`` frames (as lerobot's
``resolve_delta_timestamps`` gives them to policies), ``action`` gets ``action_offset ..
action_offset + horizon - 1`` frames; indices outside the episode are clamped to its first or
last frame and flagged in ``KEY_is_pad``; the other columns (``timestamp``, ``frame_index``,
``episode_index``, ``index``, ``task_index``) are the current frame's, and ``task`` its text.

Use with a torch ``DataLoader``::

    ds = WindowDataset(root, n_obs=2, horizon=16)
    loader = DataLoader(ds, batch_size=256, shuffle=True, collate_fn=collate_windows)

``__getitems__`` serves the whole batch in one call; :func:`collate_windows` passes it through.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from handroid_data.errors import HandroidError
from handroid_data.feature_keys import ACTION, OBSERVATION_PREFIX

INDEX_COLUMNS: tuple[str, ...] = ("frame_index", "episode_index", "index", "task_index")
"""lerobot's int64 bookkeeping columns; ``timestamp`` (float32, s) is the fifth default column."""


class DatasetFormatError(HandroidError):
    """Raised when a dataset folder is not a readable LeRobot v3.0 dataset."""


@dataclass(frozen=True)
class WindowSpec:
    """Observation history and action horizon, in frames of the dataset's fps.

    ``action_offset`` is the first action step relative to the current frame: 0 (default)
    gives the actions from now on; lerobot's diffusion policy uses ``1 - n_obs``."""

    n_obs: int = 2
    horizon: int = 16
    action_offset: int = 0

    def __post_init__(self) -> None:
        for name in ("n_obs", "horizon"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise DatasetFormatError(f"WindowSpec {name}: expected an integer >= 1, got {value!r}")

    def delta_indices(self, feature_keys: Sequence[str]) -> dict[str, list[int]]:
        """Frame offsets per windowed key (the observation keys and ``action`` present)."""
        out = {k: list(range(1 - self.n_obs, 1)) for k in feature_keys if k.startswith(OBSERVATION_PREFIX)}
        if ACTION in feature_keys:
            out[ACTION] = list(range(self.action_offset, self.action_offset + self.horizon))
        return out

    def delta_timestamps(self, feature_keys: Sequence[str], fps: int) -> dict[str, list[float]]:
        """The equivalent ``delta_timestamps`` argument of ``LeRobotDataset`` (seconds)."""
        return {k: [d / fps for d in v] for k, v in self.delta_indices(feature_keys).items()}


def _column(table: pa.Table, key: str, shape: tuple[int, ...], dtype: str, where: Path) -> np.ndarray:
    """One column as a contiguous ``(rows, *shape)`` array; fixed-size lists, lists and
    ``datasets`` ArrayND extension columns are flattened (their offsets are honoured)."""
    if key not in table.column_names:
        raise DatasetFormatError(f"{where}: column {key!r}: expected by meta/info.json, not in the data")
    parts = []
    for chunk in table.column(key).chunks:
        arr = chunk.storage if isinstance(chunk, pa.ExtensionArray) else chunk
        while (
            pa.types.is_list(arr.type)
            or pa.types.is_fixed_size_list(arr.type)
            or (pa.types.is_large_list(arr.type))
        ):
            arr = arr.flatten()
        parts.append(arr.to_numpy(zero_copy_only=False))
    flat = np.concatenate(parts) if parts else np.zeros(0, dtype)
    shape = () if shape == (1,) else shape
    rows = table.num_rows
    if flat.size != rows * int(np.prod(shape, dtype=np.int64)):
        raise DatasetFormatError(
            f"{where}: column {key!r}: expected {rows} rows of shape {shape}, found {flat.size} values"
        )
    return np.ascontiguousarray(flat.astype(dtype, copy=False).reshape(rows, *shape))


def _read_parquet_dir(folder: Path, columns: Sequence[str] | None = None) -> tuple[pa.Table, list[Path]]:
    paths = sorted(folder.glob("*/*.parquet"))  # lerobot's order: chunk-XXX/file-YYY.parquet
    if not paths:
        raise DatasetFormatError(f"{folder}: expected parquet files chunk-*/file-*.parquet, found none")
    tables = [pq.read_table(p, columns=list(columns) if columns else None) for p in paths]
    return pa.concat_tables(tables), paths


class WindowDataset(torch.utils.data.Dataset):
    """Windows of the dataset at ``root``; ``len`` is the number of frames.

    ``memmap_dir``: if given, the arrays are stored there as ``.npy`` files on first use (and
    reused while the dataset's data files are unchanged) and memory-mapped instead of held in
    RAM; useful for large point-cloud datasets and many DataLoader workers."""

    def __init__(
        self,
        root: str | os.PathLike[str],
        n_obs: int = 2,
        horizon: int = 16,
        action_offset: int = 0,
        memmap_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        self.root = Path(root)
        self.spec = WindowSpec(n_obs, horizon, action_offset)
        info_path = self.root / "meta" / "info.json"
        try:
            self.info: dict[str, Any] = json.loads(info_path.read_text())
        except (OSError, ValueError) as e:
            raise DatasetFormatError(f"{info_path}: expected a LeRobot dataset's info.json ({e})") from None
        self.fps: int = int(self.info["fps"])
        self.features: dict[str, dict[str, Any]] = self.info["features"]
        bad = [k for k, ft in self.features.items() if ft["dtype"] in ("image", "video", "string")]
        if bad:
            raise DatasetFormatError(f"{info_path}: features {bad}: expected numeric features only")
        self.delta_indices = {
            k: np.asarray(v, np.int64) for k, v in self.spec.delta_indices(self.features).items()
        }
        table, paths = _read_parquet_dir(self.root / "data")
        self.arrays = self._load_arrays(table, paths, memmap_dir)
        n = table.num_rows
        if not np.array_equal(self.arrays["index"], np.arange(n)):
            raise DatasetFormatError(
                f"{self.root / 'data'}: column 'index': expected 0 .. {n - 1} in file order, found otherwise"
            )
        episodes, _ = _read_parquet_dir(
            self.root / "meta" / "episodes", ["episode_index", "dataset_from_index", "dataset_to_index"]
        )
        ep_index = episodes.column("episode_index").to_numpy()
        lookup_from = np.zeros(int(ep_index.max()) + 1, np.int64)
        lookup_to = np.zeros_like(lookup_from)
        lookup_from[ep_index] = episodes.column("dataset_from_index").to_numpy()
        lookup_to[ep_index] = episodes.column("dataset_to_index").to_numpy()
        row_episode = self.arrays["episode_index"]
        self.episode_start: np.ndarray = lookup_from[row_episode]
        self.episode_end: np.ndarray = lookup_to[row_episode]
        import pandas as pd

        self.tasks: list[str] = [str(t) for t in pd.read_parquet(self.root / "meta" / "tasks.parquet").index]

    def _load_arrays(
        self, table: pa.Table, paths: list[Path], memmap_dir: str | os.PathLike[str] | None
    ) -> dict[str, np.ndarray]:
        def build(key: str) -> np.ndarray:
            ft = self.features[key]
            return _column(table, key, tuple(ft["shape"]), ft["dtype"], self.root / "data")

        if memmap_dir is None:
            return {k: build(k) for k in self.features}
        cache = Path(memmap_dir)
        cache.mkdir(parents=True, exist_ok=True)
        stamp = [[str(p.relative_to(self.root)), p.stat().st_size, p.stat().st_mtime_ns] for p in paths]
        stamp_path = cache / "source.json"
        fresh = stamp_path.exists() and json.loads(stamp_path.read_text()) == stamp
        out = {}
        for key in self.features:
            path = cache / f"{key}.npy"
            if not (fresh and path.exists()):
                tmp = cache / f"{key}.tmp.npy"
                np.save(tmp, build(key))
                os.replace(tmp, path)
            out[key] = np.load(path, mmap_mode="r")
        stamp_path.write_text(json.dumps(stamp))
        return out

    def add_array(self, key: str, values: np.ndarray, like: str) -> None:
        """Serve a derived per-frame array ``values (frames, ...)`` as ``key``, windowed (and
        padded) as the existing key ``like`` is, e.g. a quantity computed from ``action``."""
        values = np.asarray(values)
        if key in self.arrays:
            raise DatasetFormatError(f"WindowDataset.add_array: key {key!r} exists already")
        if like not in self.arrays or len(values) != len(self):
            raise DatasetFormatError(
                f"WindowDataset.add_array {key!r}: expected {len(self)} frames windowed like an existing "
                f"key, got {len(values)} frames like {like!r}"
            )
        self.arrays[key] = values
        if like in self.delta_indices:
            self.delta_indices[key] = self.delta_indices[like]

    @property
    def delta_timestamps(self) -> dict[str, list[float]]:
        """The ``delta_timestamps`` that make ``LeRobotDataset`` return these windows (s)."""
        return self.spec.delta_timestamps(list(self.features), self.fps)

    def __len__(self) -> int:
        return len(self.episode_start)

    def get_batch(self, indices: Sequence[int] | np.ndarray) -> dict[str, Any]:
        """The windows of frames ``indices`` stacked on a leading batch axis: windowed keys
        ``(B, D, *shape)`` with ``KEY_is_pad (B, D)`` bool, other keys ``(B, *shape)``, ``task`` a
        list of B strings."""
        idx = np.asarray(indices, np.int64).reshape(-1)
        n = len(self)
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise IndexError(
                f"WindowDataset index: expected 0 <= index < {n}, got {idx.min()} .. {idx.max()}"
            )
        start, end = self.episode_start[idx, None], self.episode_end[idx, None]
        out: dict[str, Any] = {}
        for key, arr in self.arrays.items():
            deltas = self.delta_indices.get(key)
            if deltas is None:
                out[key] = torch.from_numpy(np.asarray(arr[idx]))
                continue
            query = idx[:, None] + deltas[None, :]
            out[f"{key}_is_pad"] = torch.from_numpy((query < start) | (query >= end))
            out[key] = torch.from_numpy(np.asarray(arr[np.clip(query, start, end - 1)]))
        out["task"] = [self.tasks[t] for t in self.arrays["task_index"][idx].tolist()]
        return out

    def __getitems__(self, indices: Sequence[int]) -> WindowBatch:
        """The DataLoader's batched fetch: one :meth:`get_batch` call for the whole batch."""
        return WindowBatch(self.get_batch(indices))

    def __getitem__(self, index: int | Sequence[int] | np.ndarray) -> dict[str, Any]:
        """One frame's window (like ``LeRobotDataset[index]``), or a batch for a sequence."""
        if isinstance(index, int | np.integer):
            i = int(index) + (len(self) if index < 0 else 0)
            return {k: v[0] for k, v in self.get_batch([i]).items()}
        return self.get_batch(index)


class WindowBatch(Sequence[dict[str, Any]]):
    """A batch as ``__getitems__`` returns it: ``data`` holds the stacked tensors; as a sequence
    it is the B single windows, so torch's ``default_collate`` also works (it re-stacks them)."""

    def __init__(self, data: dict[str, Any]) -> None:
        self.data = data
        self._size = len(data["index"])

    def __len__(self) -> int:
        return self._size

    def __getitem__(self, i: int) -> dict[str, Any]:  # type: ignore[override]
        if not isinstance(i, int | np.integer):
            raise TypeError(f"WindowBatch index: expected an int, got {type(i).__name__}")
        if not -self._size <= i < self._size:
            raise IndexError(f"WindowBatch index: expected -{self._size} <= index < {self._size}, got {i}")
        return {k: v[i] for k, v in self.data.items()}


def collate_windows(batch: WindowBatch | Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``collate_fn`` for a ``DataLoader`` over :class:`WindowDataset`: a batch stacked by
    ``__getitems__`` is passed through as it is; anything else goes to ``default_collate``."""
    if isinstance(batch, WindowBatch):
        return batch.data
    return torch.utils.data.default_collate(list(batch))
