"""What a recording without a ``handroid`` metadata record is taken to hold.

A file written by another program (``ros2 bag record -s mcap`` on a lab's robot, a custom
logger) has no ``handroid`` record (``docs/recording_format.md`` §4). What that record would
say comes from the caller (:class:`MetadataDefaults`: the CLI's ``--embodiment``, ``--task``,
``--object``, ``--source``) or from defaults that every report states: task
:data:`DEFAULT_TASK`, no object, source ``unknown``. The embodiment has no default: the hand and
the humanoid drive the same 27 joints to different ends, and a guess would label a dataset
wrongly without anyone noticing, so a missing embodiment is an error
(:class:`MissingMetadataError`) that names it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from handroid_data.episode_metadata import SOURCES, EpisodeMetadata
from handroid_data.errors import HandroidError, RecordingError
from handroid_data.spec import SPEC
from handroid_data.topics import METADATA_NAME

DEFAULT_TASK = "unspecified"
"""Task text of a recording without a ``handroid`` record when the caller gives none."""
DEFAULT_SOURCE = "unknown"


class MissingMetadataError(RecordingError):
    """A recording has no ``handroid`` record and the caller did not give ``parameter``."""

    def __init__(self, path: Path, parameter: str, library: str, records: list[str]) -> None:
        self.path, self.parameter, self.library, self.records = path, parameter, library, records
        super().__init__(
            f"{path}: metadata record {METADATA_NAME!r} missing; found records {records} (a recording "
            f"written by {library or 'an unnamed library'!r}); expected the {parameter} "
            f"({' or '.join(repr(e) for e in sorted(SPEC.embodiments))}) from the caller: "
            f"defaults=MetadataDefaults({parameter}=...)"
        )


@dataclass(frozen=True)
class MetadataDefaults:
    """What fills a missing ``handroid`` record; ``None``: the default (no default for the
    embodiment). A recording that has the record keeps what it says."""

    embodiment: str | None = None
    task: str | None = None
    object: str | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        if self.embodiment is not None and self.embodiment not in SPEC.embodiments:
            raise HandroidError(
                f"embodiment: expected one of {sorted(SPEC.embodiments)}, got {self.embodiment!r}"
            )
        if self.source is not None and self.source not in SOURCES:
            raise HandroidError(f"source: expected one of {list(SOURCES)}, got {self.source!r}")
        if self.object is not None and (not isinstance(self.object, str) or not self.object):
            raise HandroidError(f"object: expected a non-empty string or None, got {self.object!r}")
        if self.task is not None and not isinstance(self.task, str):
            raise HandroidError(f"task: expected a string or None, got {type(self.task).__name__}")


@dataclass(frozen=True)
class FilledMetadata:
    """The metadata a recording without a record is read with, and where each field came from
    (``origins[key]``: ``"given"`` by the caller or ``"default"``)."""

    metadata: EpisodeMetadata
    origins: dict[str, str]

    def describe(self) -> str:
        """``embodiment 'hand' (given), task 'unspecified' (default), ...``."""
        md = self.metadata
        values = {"embodiment": md.embodiment, "task": md.task, "object": md.object, "source": md.source}
        return ", ".join(
            f"{k} {'none' if v is None else repr(v)} ({self.origins[k]})" for k, v in values.items()
        )


def fill_metadata(
    defaults: MetadataDefaults | None, path: Path, library: str, records: list[str]
) -> FilledMetadata:
    """The metadata of the recording at ``path`` (written by ``library``; it holds the metadata
    records ``records``, none of them ``handroid``). Raises :class:`MissingMetadataError` when
    ``defaults`` gives no embodiment."""
    d = defaults or MetadataDefaults()
    if d.embodiment is None:
        raise MissingMetadataError(path, "embodiment", library, records)
    origins = {
        "embodiment": "given",
        "task": "given" if d.task else "default",
        "object": "given" if d.object else "default",
        "source": "given" if d.source else "default",
    }
    metadata = EpisodeMetadata(
        embodiment=d.embodiment,
        task=d.task or DEFAULT_TASK,
        object=d.object,
        source=d.source or DEFAULT_SOURCE,
        seed=None,
        software_version=library,
    )
    return FilledMetadata(metadata, origins)
