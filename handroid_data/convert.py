"""MCAP episodes -> one LeRobot v3.0 dataset, written by lerobot's own writer.

The dataset appears complete or not at all: it is built under a hidden temporary name next to
the output (``.NAME.partial-PID``) and renamed on success. ``append=True`` builds the new
version from a staged copy of the existing dataset (its episode files are hard-linked, never
rewritten: lerobot puts appended episodes in new files) and swaps it in at the end, so the
existing episodes are not touched and a failed append leaves the old dataset as it was.

Episode-level metadata that lerobot has no field for (object, source, success label, ...)
lives in the sidecar ``meta/handroid_episodes.jsonl`` (``docs/dataset_format.md``).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handroid_data.episode_frames import EpisodeFrames, EpisodeSkipped, read_episode
from handroid_data.errors import HandroidError
from handroid_data.metadata_defaults import MetadataDefaults
from handroid_data.topic_map import TopicMap

ROBOT_TYPE = "handroid"
SIDECAR = Path("meta/handroid_episodes.jsonl")
"""Per-episode Handroid metadata, one JSON object a line, in episode order."""
_HARD_LINKED = ("data", "meta/episodes")
"""Folders whose files lerobot never rewrites when appending (new episodes get new files)."""


class ConvertError(HandroidError):
    """Raised for a conversion that cannot start: bad paths, options, or an incompatible dataset."""


@dataclass
class ConversionReport:
    """What a conversion did. ``skipped`` and ``warnings`` hold one message per event;
    ``filled`` counts the converted episodes without a ``handroid`` record per description of
    what they were read with (:meth:`FilledMetadata.describe`)."""

    root: Path
    episodes: int = 0
    frames: int = 0
    skipped: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    written: bool = False
    filled: dict[str, int] = field(default_factory=dict)

    def summary(self) -> str:
        """The report as one line: episodes, frames, skipped, the output root (or nothing
        written) and the episodes read without a ``handroid`` record."""
        where = str(self.root) if self.written else f"{self.root} (nothing written)"
        line = (
            f"converted {self.episodes} episodes, {self.frames} frames, "
            f"skipped {len(self.skipped)} -> {where}"
        )
        for what, n in self.filled.items():
            line += f"; {n} without a 'handroid' record, read with {what}"
        return line


def find_recordings(inputs: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """MCAP files named in ``inputs`` and, for folders, every ``*.mcap`` below them (sorted) plus
    each ``*.mcap.part`` whose finished ``*.mcap`` does not exist (a crashed recording)."""
    out: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = sorted(p.rglob("*.mcap"))
            found += sorted(q for q in p.rglob("*.mcap.part") if not q.with_name(q.name[:-5]).exists())
            if not found:
                raise ConvertError(f"{p}: expected MCAP recordings (*.mcap) in this folder, found none")
            out += sorted(found)
        elif p.is_file():
            out.append(p)
        else:
            raise ConvertError(f"{p}: input not found; expected an MCAP file or a folder of them")
    return list(dict.fromkeys(out))


def episode_buffer(episode: EpisodeFrames, episode_index: int, fps: int) -> dict[str, Any]:
    """The episode dict ``LeRobotDataset.save_episode(episode_data=...)`` takes: the same content
    ``add_frame`` would have buffered (``timestamp = frame_index / fps``)."""
    n = episode.n_frames
    return {
        "size": n,
        "task": [episode.task] * n,
        "episode_index": episode_index,
        "frame_index": np.arange(n, dtype=np.int64),
        "timestamp": np.arange(n, dtype=np.int64) / fps,
        "index": None,  # filled in by lerobot
        "task_index": None,  # filled in by lerobot
        **episode.frames,
    }


def _normalised(features: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    from handroid_data.lerobot_compat import DEFAULT_FEATURES

    return {
        k: {"dtype": v["dtype"], "shape": list(v["shape"]), "names": v.get("names")}
        for k, v in features.items()
        if k not in DEFAULT_FEATURES
    }


def feature_mismatch(expected: dict[str, dict[str, Any]], found: dict[str, dict[str, Any]]) -> str | None:
    """Why ``found`` features differ from ``expected`` (keys, shapes, names), or ``None``."""
    a, b = _normalised(expected), _normalised(found)
    if a == b:
        return None
    missing, extra = sorted(a.keys() - b.keys()), sorted(b.keys() - a.keys())
    changed = sorted(k for k in a.keys() & b.keys() if a[k] != b[k])
    parts = [f"missing {missing}" if missing else "", f"extra {extra}" if extra else ""]
    parts += [f"{k}: expected {a[k]}, found {b[k]}" for k in changed]
    return "; ".join(p for p in parts if p)


def _stage_copy(src: Path, dst: Path) -> None:
    """Copy dataset ``src`` to ``dst``: episode files hard-linked (copied across file systems),
    metadata that lerobot rewrites on append (info, stats, tasks, sidecar) copied."""
    for path in sorted(src.rglob("*")):
        rel = path.relative_to(src)
        target = dst / rel
        if path.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        if any(rel.as_posix().startswith(d + "/") for d in _HARD_LINKED):
            try:
                os.link(path, target)
                continue
            except OSError:
                pass
        shutil.copy2(path, target)


def read_sidecar(root: Path) -> list[dict[str, Any]]:
    """The sidecar rows of the dataset at ``root`` (``[]`` if it has none)."""
    path = root / SIDECAR
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _write_sidecar(root: Path, rows: Sequence[dict[str, Any]]) -> None:
    path = root / SIDECAR
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))


def _print_stderr(message: str) -> None:
    print(message, file=sys.stderr)


def convert(
    inputs: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    fps: int = 30,
    repo_id: str | None = None,
    task: str | None = None,
    append: bool = False,
    max_gap_ms: float = 100.0,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    topic_map: TopicMap | None = None,
    defaults: MetadataDefaults | None = None,
) -> ConversionReport:
    """Convert the recordings ``inputs`` (files or folders) into the dataset at ``out``.

    ``fps``: the grid rate (Hz); ``repo_id`` defaults to ``local/<out name>``; ``task``
    overrides the recordings' task text; ``max_gap_ms``: longest allowed gap in a required
    stream (ms); ``topic_map`` and ``defaults``: how to read recordings of other programs
    (:class:`~handroid_data.episode_reader.EpisodeReader`). Skipped episodes and warnings go to
    ``log`` (default: stderr, above the progress bar) and into the report. Raises
    :class:`ConvertError` before writing anything if the paths or options are unusable, and
    :class:`~handroid_data.metadata_defaults.MissingMetadataError` (nothing written) for a
    recording without a ``handroid`` record when ``defaults`` gives no embodiment."""
    from tqdm import tqdm

    root = Path(out)
    if fps <= 0:
        raise ConvertError(f"fps: expected a positive integer, got {fps}")
    if max_gap_ms <= 0:
        raise ConvertError(f"max_gap_ms: expected a positive number, got {max_gap_ms}")
    recordings = find_recordings(inputs)
    if not recordings:
        raise ConvertError("inputs: expected at least one MCAP file or folder")
    if append and not (root / "meta" / "info.json").is_file():
        raise ConvertError(
            f"{root}: --append expects an existing LeRobot dataset (meta/info.json), found none"
        )
    if not append and root.exists():
        raise ConvertError(f"{root}: already exists; expected a new path (or pass --append to add to it)")
    repo_id = repo_id or f"local/{root.name}"
    report = ConversionReport(root)
    emit = log or _print_stderr
    bar = tqdm(recordings, unit="ep", desc="convert", disable=not progress, file=sys.stderr)

    def note(kind: list[str], message: str) -> None:
        kind.append(message)
        if log is None and progress:
            bar.write(message, file=sys.stderr)
        else:
            emit(message)

    staging = root.parent / f".{root.name}.partial-{os.getpid()}"
    if staging.exists():
        shutil.rmtree(staging)
    builder: _Builder | None = None
    try:
        builder = _Builder(staging, repo_id, fps, existing=root if append else None)
        for path in bar:
            try:
                episode = read_episode(path, fps, max_gap_ms, task, topic_map, defaults)
                builder.add(episode)
            except EpisodeSkipped as e:
                note(report.skipped, f"skipped: {e}")
                continue
            for w in episode.warnings:
                note(report.warnings, f"warning: {w}")
            report.episodes += 1
            report.frames += episode.n_frames
            if episode.filled is not None:
                what = episode.filled.describe()
                report.filled[what] = report.filled.get(what, 0) + 1
            bar.set_postfix(frames=report.frames, skipped=len(report.skipped))
        bar.close()
        if report.episodes:
            builder.finish(root)
            report.written = True
    finally:
        bar.close()
        if builder is not None:
            builder.discard()
        elif staging.exists():
            shutil.rmtree(staging)
    return report


class _Builder:
    """The dataset under construction at ``staging``: created (or copied from ``existing`` and
    resumed) at its first episode, so lerobot is imported only once there is one to write."""

    def __init__(self, staging: Path, repo_id: str, fps: int, existing: Path | None) -> None:
        self.staging, self.repo_id, self.fps, self.existing = staging, repo_id, fps, existing
        self.dataset: Any = None
        self.features: dict[str, dict[str, Any]] | None = None
        self.rows: list[dict[str, Any]] = []
        if existing is not None:
            info = json.loads((existing / "meta" / "info.json").read_text())
            if info.get("fps") != fps or info.get("robot_type") != ROBOT_TYPE:
                raise ConvertError(
                    f"{existing}: meta/info.json fps, robot_type: expected {fps}, {ROBOT_TYPE!r} "
                    f"(--fps and this converter), found {info.get('fps')}, {info.get('robot_type')!r}"
                )
            self.rows = read_sidecar(existing)
            if len(self.rows) != info.get("total_episodes"):
                raise ConvertError(
                    f"{existing / SIDECAR}: expected {info.get('total_episodes')} rows (one per "
                    f"episode), found {len(self.rows)}"
                )

    def _open(self, features: dict[str, dict[str, Any]]) -> None:
        from handroid_data import lerobot_compat as lc

        self._lc = lc
        if self.existing is None:
            self.dataset = lc.create_dataset(self.repo_id, self.staging, self.fps, features, ROBOT_TYPE)
        else:
            _stage_copy(self.existing, self.staging)
            self.dataset = lc.resume_dataset(self.repo_id, self.staging)
        self.features = dict(self.dataset.features)

    def add(self, episode: EpisodeFrames) -> None:
        features = episode.layout.features()
        if self.dataset is None:
            self._open(features)
        assert self.features is not None
        why = feature_mismatch(self.features, features)
        if why:
            raise EpisodeSkipped(f"{episode.path}: its streams do not match the dataset's features: {why}")
        index = self.dataset.meta.total_episodes
        with self._lc.quiet_datasets(), self._lc.tabular_writes(self.dataset):
            self.dataset.save_episode(episode_data=episode_buffer(episode, index, self.fps))
        self.rows.append({"episode_index": index, **episode.info, "frames": episode.n_frames})

    def finish(self, root: Path) -> None:
        """Finalize, write the sidecar and move the dataset to ``root`` (replacing the old one)."""
        self.dataset.finalize()
        _write_sidecar(self.staging, self.rows)
        if root.exists():
            old = root.parent / f".{root.name}.old-{os.getpid()}"
            os.replace(root, old)
            os.replace(self.staging, root)
            shutil.rmtree(old)
        else:
            os.replace(self.staging, root)

    def discard(self) -> None:
        """Drop whatever is left at ``staging`` (after a failure, or nothing to write)."""
        if self.dataset is not None:
            try:
                self.dataset.finalize()
            except Exception:  # noqa: BLE001 - the staging copy is thrown away anyway
                pass
        if self.staging.exists():
            shutil.rmtree(self.staging)
