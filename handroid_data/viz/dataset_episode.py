"""One episode of a Handroid LeRobot v3.0 dataset (``docs/dataset_format.md``) as a
:class:`~handroid_data.viz.episode.VizEpisode`.

Read straight from the parquet files with pyarrow (no ``LeRobotDataset``, so no video decoding
or hub access): ``observation.state`` / ``action`` hold the arm's 7 joints (when the names start
with them) then Handroid's 27; the optional pose, point-cloud and operator features become the
matching streams. Times are the dataset's ``timestamp`` (s from the episode start). The
operator's wrist pose is not part of the dataset, so its keypoints are shown at a fixed anchor.
Episode metadata (embodiment, success, task, object) comes from the sidecar
``meta/handroid_episodes.jsonl``; without it the embodiment is guessed from the slides.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.feature_keys import ACTION, EE_POSE, OBJECT_POSE, OPERATOR_KEYPOINTS, POINT_CLOUD, STATE
from handroid_data.spec import JOINT_NAMES
from handroid_data.viz.episode import (
    EventNote,
    OperatorSeries,
    PoseSeries,
    Series,
    VizEpisode,
    VizError,
    guess_embodiment,
)

SIDECAR = Path("meta/handroid_episodes.jsonl")


def is_dataset(path: Path) -> bool:
    """Whether ``path`` is a LeRobot dataset root (it has ``meta/info.json``)."""
    return (path / "meta" / "info.json").is_file()


def _info(root: Path) -> dict[str, Any]:
    path = root / "meta" / "info.json"
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise VizError(f"{path}: expected a LeRobot info.json, cannot read it ({e})") from None


def _sidecar_row(root: Path, episode: int) -> dict[str, Any]:
    path = root / SIDECAR
    if not path.is_file():
        return {}
    for line in path.read_text().splitlines():
        if line.strip():
            row = json.loads(line)
            if row.get("episode_index") == episode:
                return row
    return {}


def _data_file(root: Path, info: dict[str, Any], episode: int) -> Path:
    """The parquet file holding ``episode`` (from ``meta/episodes``)."""
    import pyarrow.parquet as pq

    files = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    cols = ["episode_index", "data/chunk_index", "data/file_index"]
    for f in files:
        table = pq.read_table(f, columns=cols).to_pydict()
        for i, index in enumerate(table["episode_index"]):
            if index == episode:
                rel = info["data_path"].format(
                    chunk_index=table["data/chunk_index"][i], file_index=table["data/file_index"][i]
                )
                return root / rel
    raise VizError(f"{root}/meta/episodes: episode {episode} not found")


def _array(table: Any, key: str, shape: tuple[int, ...]) -> np.ndarray:
    """Column ``key`` as ``(rows, *shape)`` float64 (fixed-size or nested lists)."""
    import pyarrow as pa

    col = table.column(key).combine_chunks()
    if isinstance(col, pa.ExtensionArray):  # `datasets` registers its Array2D type once imported
        col = col.storage
    for _ in shape:
        col = col.flatten()
    return np.asarray(col.to_numpy(zero_copy_only=False), np.float64).reshape(len(table), *shape)


def _pose(t: np.ndarray, values: np.ndarray) -> PoseSeries:
    quat = values[:, 3:7]
    return PoseSeries(t, values[:, :3], quat / np.linalg.norm(quat, axis=1, keepdims=True))


def load_dataset_episode(root: str | Path, episode: int) -> VizEpisode:
    """Read episode ``episode`` (its ``episode_index``) of the dataset at ``root``."""
    import pyarrow.parquet as pq

    root = Path(root)
    info = _info(root)
    total = int(info.get("total_episodes", 0))
    if not 0 <= episode < total:
        raise VizError(f"{root}: --episode: expected 0 .. {total - 1}, got {episode}")
    features: dict[str, Any] = info.get("features", {})
    names = list(features.get(STATE, {}).get("names") or [])
    arm = names[: len(ARM_JOINT_NAMES)] == list(ARM_JOINT_NAMES)
    expected = (list(ARM_JOINT_NAMES) if arm else []) + list(JOINT_NAMES)
    if names != expected:
        raise VizError(
            f"{root}/meta/info.json: features.{STATE}.names: expected {len(expected)} names "
            f"(arm joints when present, then the spec's 27), found {len(names)} names {names}"
        )
    path = _data_file(root, info, episode)
    table = pq.read_table(path, filters=[("episode_index", "==", episode)])
    table = table.sort_by("frame_index")
    if len(table) == 0:
        raise VizError(f"{path}: episode {episode}: expected frames, found none")
    n = len(expected)
    t = np.asarray(table.column("timestamp").to_numpy(), np.float64)
    t = t - t[0]
    state = _array(table, STATE, (n,))
    action = _array(table, ACTION, (n,)) if ACTION in features else None
    k = len(ARM_JOINT_NAMES) if arm else 0
    row = _sidecar_row(root, episode)
    ep = VizEpisode(
        name=f"episode_{episode:06d}",
        embodiment=str(row.get("embodiment") or guess_embodiment(state[:, k:])),
        joints=Series(t, state[:, k:]),
        commands=Series(t, action[:, k:]) if action is not None else None,
        arm=Series(t, state[:, :k]) if arm else None,
        arm_commands=Series(t, action[:, :k]) if arm and action is not None else None,
        success=row.get("success") if isinstance(row.get("success"), bool) else None,
        info={"path": str(root), "episode_index": episode, "fps": info.get("fps"), **row},
    )
    if OBJECT_POSE in features:
        ep.object_pose = _pose(t, _array(table, OBJECT_POSE, (7,)))
    if EE_POSE in features:
        ep.ee_pose = _pose(t, _array(table, EE_POSE, (7,)))
    if POINT_CLOUD in features:
        shape = tuple(features[POINT_CLOUD]["shape"])
        ep.points = Series(t, _array(table, POINT_CLOUD, shape).astype(np.float32))
    if OPERATOR_KEYPOINTS in features:
        kp = _array(table, OPERATOR_KEYPOINTS, (21, 3))
        ep.operator = OperatorSeries(t, kp, None, np.ones(len(t), bool))
    task = row.get("task")
    if task:
        ep.notes.append(EventNote(0.0, f"task text={task}"))
    ep.notes.append(
        EventNote(0.0, f"dataset episode {episode} of {root.name} ({len(t)} frames at {info.get('fps')} fps)")
    )
    return ep
