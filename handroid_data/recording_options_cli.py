"""The flags with which ``handroid convert``, ``mcap info`` and ``viz`` read recordings of other
programs (a ROS 2 bag without a ``handroid`` metadata record), and the error that names them.

``--embodiment``, ``--task``, ``--object`` and ``--source`` say what the missing record would
(:class:`~handroid_data.metadata_defaults.MetadataDefaults`); ``--topic-map CANONICAL=RECORDED``
(repeatable, or a YAML file of such pairs) says which recorded topics are the canonical ones
(:class:`~handroid_data.topic_map.TopicMap`). See ``docs/recording_format.md`` §6.
"""

from __future__ import annotations

import argparse

from handroid_data.episode_metadata import SOURCES
from handroid_data.errors import HandroidError
from handroid_data.metadata_defaults import DEFAULT_TASK, MetadataDefaults, MissingMetadataError
from handroid_data.spec import SPEC
from handroid_data.topic_map import TopicMap

FLAGS = {"embodiment": "--embodiment", "task": "--task", "object": "--object", "source": "--source"}


def add_recording_options(parser: argparse.ArgumentParser, task: bool = True) -> None:
    """Add the flags; ``task=False`` where the command has its own ``--task``."""
    group = parser.add_argument_group(
        "recordings of other programs (no 'handroid' metadata record, e.g. ROS 2 bags)"
    )
    group.add_argument(
        "--embodiment",
        choices=sorted(SPEC.embodiments),
        default=None,
        help="the embodiment recorded (required for such recordings; never guessed)",
    )
    if task:
        group.add_argument("--task", default=None, help=f"task text (default {DEFAULT_TASK!r})")
    group.add_argument("--object", default=None, help="object name (default none)")
    group.add_argument(
        "--source", choices=SOURCES, default=None, help="how it was recorded (default unknown)"
    )
    group.add_argument(
        "--topic-map",
        action="append",
        default=[],
        metavar="CANONICAL=RECORDED|FILE.yaml",
        help="read a recorded topic as a canonical one, e.g. /handroid/joint_states=/joint_states "
        "(repeatable; or a YAML file of such pairs)",
    )


def recording_options(args: argparse.Namespace) -> tuple[TopicMap, MetadataDefaults]:
    """The topic map and metadata defaults the flags give."""
    defaults = MetadataDefaults(
        embodiment=args.embodiment, task=args.task or None, object=args.object, source=args.source
    )
    return TopicMap.parse(args.topic_map), defaults


def flag_error(error: MissingMetadataError) -> HandroidError:
    """The same error in the user's words: which flag to pass."""
    choices = "|".join(sorted(SPEC.embodiments))
    return HandroidError(
        f"{error.path}: no 'handroid' metadata record (a recording written by "
        f"{error.library or 'an unnamed library'!r}); pass {FLAGS[error.parameter]} {choices} to say "
        f"which embodiment it holds (and --task, --object, --source, --topic-map as needed; "
        f"docs/recording_format.md section 6)"
    )
