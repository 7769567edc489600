"""From a path on disk to one Rerun recording: find the episodes, log them, lay them out.

``PATH`` is one of:

* an MCAP episode (``*.mcap``, or a crashed ``*.mcap.part``): logged at the root;
* a LeRobot dataset root (it has ``meta/info.json``): episode ``episode`` (default 0), at the root;
* any other folder (an evaluation output): every ``*.mcap`` below it (sorted, plus each
  ``*.mcap.part`` without a finished twin), each under ``episodes/<relative name>`` of one
  recording with one blueprint tab per episode; ``episode`` picks the N-th alone.

Output goes to any of: an ``.rrd`` file (written to ``NAME.rrd.part`` and renamed when complete),
a spawned native viewer, or a gRPC server for the web viewer.
"""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr

from handroid_data.errors import check_output
from handroid_data.metadata_defaults import MetadataDefaults
from handroid_data.topic_map import TopicMap
from handroid_data.viz import layout as lay
from handroid_data.viz.blueprint import default_blueprint
from handroid_data.viz.dataset_episode import is_dataset, load_dataset_episode
from handroid_data.viz.episode import VizEpisode, VizError, load_mcap_episode
from handroid_data.viz.episode_log import LoggedEpisode, log_episode

APPLICATION_ID = "handroid_viz"
SPAWN_TIMEOUT_S = 30.0
"""How long a spawned viewer may take to receive the recording (s)."""


@dataclass(frozen=True)
class EpisodeSource:
    """An episode to log: its entity prefix and how to load it."""

    name: str
    prefix: str
    load: Callable[[], VizEpisode]


def _recordings_below(folder: Path) -> list[Path]:
    found = sorted(folder.rglob("*.mcap"))
    found += sorted(
        p for p in folder.rglob("*.mcap.part") if not p.with_name(p.name[: -len(".part")]).exists()
    )
    return sorted(found)


def find_episodes(
    path: str | os.PathLike[str],
    episode: int | None = None,
    topic_map: TopicMap | None = None,
    defaults: MetadataDefaults | None = None,
) -> list[EpisodeSource]:
    """The episodes ``path`` holds (see the module docstring); raises :class:`VizError`.
    ``topic_map`` and ``defaults`` read MCAP recordings of other programs (``EpisodeReader``)."""
    p = Path(path)
    reading = {"topic_map": topic_map, "defaults": defaults}
    if p.is_file():
        if episode is not None:
            raise VizError(
                f"{p}: --episode applies to a dataset or a folder of episodes, not to one MCAP file"
            )
        return [EpisodeSource(p.name.split(".mcap")[0], "", lambda: load_mcap_episode(p, **reading))]
    if not p.is_dir():
        raise VizError(
            f"{p}: not found; expected an MCAP episode, a LeRobot dataset root or a folder of episodes"
        )
    if is_dataset(p):
        index = 0 if episode is None else episode
        return [EpisodeSource(f"episode_{index:06d}", "", lambda: load_dataset_episode(p, index))]
    files = _recordings_below(p)
    if not files:
        raise VizError(
            f"{p}: expected MCAP episodes (*.mcap) below this folder or meta/info.json, found neither"
        )
    if episode is not None:
        if not 0 <= episode < len(files):
            raise VizError(
                f"{p}: --episode: expected 0 .. {len(files) - 1} ({len(files)} recordings), got {episode}"
            )
        files = [files[episode]]
    sources = []
    for f in files:
        name = lay.safe_name(str(f.relative_to(p)).split(".mcap")[0])
        sources.append(
            EpisodeSource(
                name, f"episodes/{name}", lambda f=f, name=name: load_mcap_episode(f, name, **reading)
            )
        )
    return sources


@dataclass
class VizReport:
    """What :func:`visualize` did. ``recording`` is the stream a gRPC server serves: keep it
    (and the process) alive while viewers use the server."""

    episodes: list[LoggedEpisode] = field(default_factory=list)
    saved: Path | None = None
    server_uri: str | None = None
    recording: rr.RecordingStream | None = None

    def summary(self) -> str:
        """The report as one line: episodes and robot frames logged, and where they went (file,
        server or viewer)."""
        frames = sum(e.n_frames for e in self.episodes)
        where = [str(self.saved)] if self.saved else []
        where += [self.server_uri] if self.server_uri else []
        return (
            f"logged {len(self.episodes)} episodes, {frames} robot frames -> {', '.join(where) or 'viewer'}"
        )


def log_episodes(
    episodes: list[tuple[EpisodeSource, VizEpisode]], rec: rr.RecordingStream
) -> list[LoggedEpisode]:
    """Log each episode under its source's prefix to ``rec``; then send the default blueprint."""
    logged = [log_episode(ep, rec, src.prefix) for src, ep in episodes]
    rec.send_blueprint(default_blueprint(logged), make_active=True, make_default=True)
    return logged


def _stream(recording_id: str) -> rr.RecordingStream:
    return rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)


def viewer_executable() -> str | None:
    """The Rerun viewer: ``rerun`` on PATH, else the one ``rerun-sdk`` installed next to this
    Python (an unactivated virtual environment), else ``None``."""
    local = Path(sys.executable).parent / "rerun"
    return shutil.which("rerun") or (str(local) if local.is_file() else None)


def check_viewer() -> str:
    """The viewer executable ``--spawn`` will start; raises :class:`VizError` when it cannot."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise VizError("spawn: no display (DISPLAY / WAYLAND_DISPLAY unset); use --save OUT.rrd or --serve")
    exe = viewer_executable()
    if exe is None:
        raise VizError(
            "spawn: expected the Rerun viewer `rerun` on PATH or next to this Python, found neither"
        )
    return exe


def _spawn_viewer(rec: rr.RecordingStream, exe: str) -> None:
    """Start the native viewer (it listens on the default gRPC port) and stream ``rec`` to it."""
    try:
        rr.spawn(connect=False, executable_path=exe, recording=rec)
    except RuntimeError as e:
        raise VizError(f"spawn: the Rerun viewer {exe} did not start ({e})") from None
    rec.set_sinks(rr.GrpcSink())


def save_rrd(
    episodes: list[tuple[EpisodeSource, VizEpisode]], out: Path, recording_id: str
) -> list[LoggedEpisode]:
    """Write the recording to ``out`` (via ``out.part``, renamed once complete)."""
    part = out.with_name(out.name + ".part")
    out.parent.mkdir(parents=True, exist_ok=True)
    rec = _stream(recording_id)
    rec.set_sinks(rr.FileSink(str(part)))
    try:
        logged = log_episodes(episodes, rec)
        rec.flush()
    except BaseException:
        rec.disconnect()
        part.unlink(missing_ok=True)
        raise
    rec.disconnect()  # closes the file: footer and manifest written
    os.replace(part, out)
    return logged


def _check_save(save: Path) -> None:
    """``save`` may replace an ``.rrd`` (a view, made again from the recording), nothing else."""
    if save.exists() and (save.is_dir() or save.suffix != ".rrd"):
        raise VizError(
            f"save: {save}: already exists and is not a Rerun recording (.rrd); expected a new path "
            "or an .rrd to replace"
        )
    check_output(save, "save", error=VizError)


def visualize(
    path: str | os.PathLike[str],
    episode: int | None = None,
    save: str | os.PathLike[str] | None = None,
    spawn: bool = False,
    serve_port: int | None = None,
    topic_map: TopicMap | None = None,
    defaults: MetadataDefaults | None = None,
) -> VizReport:
    """Log ``path`` to ``save`` (an ``.rrd``), a spawned viewer (``spawn``) and/or a gRPC
    server on ``serve_port``. Nothing appears at ``save`` unless the whole recording was logged.
    ``topic_map`` and ``defaults`` read MCAP recordings of other programs (``EpisodeReader``)."""
    if save is None and not spawn and serve_port is None:
        raise VizError("visualize: expected at least one output (save, spawn or serve_port)")
    if save is not None:
        _check_save(Path(save))
    viewer = check_viewer() if spawn else None
    sources = find_episodes(path, episode, topic_map, defaults)
    episodes = [(src, src.load()) for src in sources]
    recording_id = sources[0].name if len(sources) == 1 else lay.safe_name(Path(path).resolve().name)
    report = VizReport()
    if save is not None:
        report.episodes = save_rrd(episodes, Path(save), recording_id)
        report.saved = Path(save)
    if viewer is not None:
        rec = _stream(recording_id)
        _spawn_viewer(rec, viewer)
        report.episodes = log_episodes(episodes, rec)
        try:
            rec.flush(timeout_sec=SPAWN_TIMEOUT_S)
        except Exception as e:  # the bindings raise a plain error on timeout
            raise VizError(
                f"spawn: the viewer did not take the data within {SPAWN_TIMEOUT_S:g} s ({e})"
            ) from None
        rec.disconnect()
    if serve_port is not None:
        rec = _stream(recording_id)
        server = rr.GrpcServerSink(port=serve_port)
        rec.set_sinks(server)
        report.episodes = log_episodes(episodes, rec)
        rec.flush()
        report.server_uri, report.recording = server.uri, rec
    return report
