"""Which recorded topic stands for which canonical Handroid topic, for recordings made by other
programs (``/joint_states`` for ``/handroid/joint_states``, ``/joint_command`` for
``/handroid/joint_commands``, a depth sensor's ``/points`` for ``/object/points``, ...).

A map is a set of ``CANONICAL = RECORDED`` entries. Several canonical topics may name the same
recorded topic: a ``/joint_states`` that carries the arm's and the hand's joints feeds both
``/arm/joint_states`` and ``/handroid/joint_states``, each taking its own joints by name. An entry
applies to a recording that has the recorded topic; a recording that lacks it but has the
canonical topic itself needs no mapping; one that has neither is an error (a typo in a map
should not silently drop a stream).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from handroid_data import topics as tp
from handroid_data.errors import HandroidError


class TopicMapError(HandroidError):
    """A topic map entry that cannot be used; the message names the entry and what was expected."""


def _is_canonical(topic: str) -> bool:
    return tp.schema_for_topic(topic) is not None and topic != tp.EVENTS


@dataclass(frozen=True)
class TopicMap:
    """``entries`` maps canonical topic -> recorded topic (ROS names, with the leading ``/``)."""

    entries: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for canonical, recorded in self.entries.items():
            if not isinstance(canonical, str) or not _is_canonical(canonical):
                raise TopicMapError(
                    f"topic map {canonical}={recorded}: expected a canonical topic on the left "
                    f"({', '.join(canonical_topics())} or /imu/<name>), got {canonical!r}"
                )
            if not isinstance(recorded, str) or not recorded.strip():
                raise TopicMapError(
                    f"topic map {canonical}=...: expected a recorded topic name on the right, "
                    f"got {recorded!r}"
                )

    @classmethod
    def parse(cls, items: Iterable[str]) -> TopicMap:
        """From ``CANONICAL=RECORDED`` strings and paths of YAML files that map canonical to
        recorded topics (``/handroid/joint_states: /joint_states``); later entries win."""
        entries: dict[str, str] = {}
        for item in items:
            if "=" in item:
                canonical, _, recorded = item.partition("=")
                entries[canonical.strip()] = recorded.strip()
            else:
                entries.update(_load_yaml(Path(item)))
        return cls(entries)

    def __bool__(self) -> bool:
        return bool(self.entries)

    def sources(self, recorded_topics: Iterable[str], where: str) -> dict[str, str]:
        """canonical -> recorded topic for the recording at ``where`` that has ``recorded_topics``;
        raises :class:`TopicMapError` for an entry it can use neither way, or one whose canonical
        topic the recording also has under its own name (two streams for one topic)."""
        present = set(recorded_topics)
        out: dict[str, str] = {}
        for canonical, recorded in self.entries.items():
            if recorded == canonical:
                continue
            if recorded in present:
                if canonical in present:
                    raise TopicMapError(
                        f"{where}: topic map {canonical}={recorded}: the recording has both topics; "
                        f"expected only one stream for {canonical}"
                    )
                out[canonical] = recorded
            elif canonical not in present:
                raise TopicMapError(
                    f"{where}: topic map {canonical}={recorded}: expected topic {recorded!r} in the "
                    f"recording, found topics {sorted(present)}"
                )
        return out


def canonical_topics() -> list[str]:
    """The canonical topics a map may name (plus ``/imu/<name>``)."""
    return [
        tp.JOINT_STATES,
        tp.JOINT_COMMANDS,
        tp.ARM_JOINT_STATES,
        tp.ARM_JOINT_COMMANDS,
        *tp.POSE_TOPICS,
        tp.OBJECT_POINTS,
        tp.OPERATOR_HAND,
    ]


def _load_yaml(path: Path) -> dict[str, str]:
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as e:
        raise TopicMapError(
            f"{path}: topic map: expected CANONICAL=RECORDED or a YAML file, cannot read it "
            f"({e.strerror or e})"
        ) from None
    except yaml.YAMLError as e:
        raise TopicMapError(f"{path}: topic map: expected YAML, found a parse error ({e})") from None
    if not isinstance(doc, dict) or not all(isinstance(v, str) for v in doc.values()):
        raise TopicMapError(
            f"{path}: topic map: expected a mapping of canonical to recorded topic names "
            f"('/handroid/joint_states: /joint_states'), found {str(doc)[:80]!r}"
        )
    return {str(k): v for k, v in doc.items()}
