"""The ``handroid`` metadata record of an MCAP episode: what was recorded, by what, how.

MCAP metadata is a map of strings to strings; ``None`` is stored as the empty string and the
seed as a decimal integer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import handroid_data
from handroid_data.errors import RecordingError
from handroid_data.spec import SPEC
from handroid_data.topics import FORMAT_VERSION

SOURCES: tuple[str, ...] = ("synthetic", "replay", "avp", "keyframe", "policy", "unknown")
"""Where the episode's commands came from (avp: Apple Vision Pro teleoperation; unknown: a
recording from another program that does not say, see :mod:`handroid_data.metadata_defaults`)."""
_KEYS = (
    "format_version",
    "spec_version",
    "software_version",
    "embodiment",
    "task",
    "object",
    "source",
    "seed",
)


@dataclass(frozen=True)
class EpisodeMetadata:
    """Description of one episode; ``spec_version`` and ``software_version`` fill themselves."""

    embodiment: str
    task: str
    object: str | None
    source: str
    seed: int | None
    spec_version: str = field(default=SPEC.version)
    software_version: str = field(default=handroid_data.__version__)

    def __post_init__(self) -> None:
        if self.embodiment not in SPEC.embodiments:
            raise RecordingError(
                f"episode metadata: embodiment: expected one of {sorted(SPEC.embodiments)}, "
                f"got {self.embodiment!r}"
            )
        if self.source not in SOURCES:
            raise RecordingError(
                f"episode metadata: source: expected one of {list(SOURCES)}, got {self.source!r}"
            )
        if not isinstance(self.task, str):
            raise RecordingError(f"episode metadata: task: expected a string, got {type(self.task).__name__}")
        if self.object is not None and (not isinstance(self.object, str) or not self.object):
            raise RecordingError(
                f"episode metadata: object: expected a non-empty string or None, got {self.object!r}"
            )
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int)):
            raise RecordingError(f"episode metadata: seed: expected an int or None, got {self.seed!r}")

    def to_record(self) -> dict[str, str]:
        """The MCAP metadata map (all values strings)."""
        return {
            "format_version": FORMAT_VERSION,
            "spec_version": self.spec_version,
            "software_version": self.software_version,
            "embodiment": self.embodiment,
            "task": self.task,
            "object": self.object or "",
            "source": self.source,
            "seed": "" if self.seed is None else str(self.seed),
        }

    def to_dict(self) -> dict[str, Any]:
        """The metadata as the ``handroid`` record's JSON object (every field, ``None`` kept)."""
        return {
            "spec_version": self.spec_version,
            "software_version": self.software_version,
            "embodiment": self.embodiment,
            "task": self.task,
            "object": self.object,
            "source": self.source,
            "seed": self.seed,
        }

    @classmethod
    def from_record(cls, record: dict[str, str], where: str) -> EpisodeMetadata:
        """Parse the map written by :meth:`to_record`; ``where`` names the file in errors."""
        missing = [k for k in _KEYS if k not in record]
        if missing:
            raise RecordingError(
                f"{where}: metadata 'handroid': missing keys {missing}; expected keys {list(_KEYS)}, "
                f"found {sorted(record)}"
            )
        seed_text = record["seed"]
        try:
            seed = None if seed_text == "" else int(seed_text)
        except ValueError:
            raise RecordingError(
                f"{where}: metadata 'handroid' seed: expected an integer, found {seed_text!r}"
            ) from None
        try:
            return cls(
                embodiment=record["embodiment"],
                task=record["task"],
                object=record["object"] or None,
                source=record["source"],
                seed=seed,
                spec_version=record["spec_version"],
                software_version=record["software_version"],
            )
        except RecordingError as e:
            raise RecordingError(f"{where}: metadata 'handroid': {e}") from None
