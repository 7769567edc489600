"""``handroid convert``: MCAP episodes -> a LeRobot v3.0 dataset (``docs/dataset_format.md``).

Recordings of other programs (ROS 2 bags) convert with ``--embodiment`` and ``--topic-map``
(:mod:`handroid_data.recording_options_cli`). Exit status: 0 if every recording was converted,
3 if some were skipped (the dataset holds the rest), 1 if none could be converted (nothing is
written), 2 for bad arguments or inputs (a recording without a ``handroid`` record and no
``--embodiment`` among them: nothing is written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from handroid_data.recording_options_cli import add_recording_options, flag_error, recording_options

EXIT_ALL_CONVERTED = 0
EXIT_NONE_CONVERTED = 1
EXIT_SOME_SKIPPED = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid convert`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    parser.epilog = (
        "Exit status: 0 all converted, 3 some skipped, 1 none converted (nothing written), "
        "2 bad arguments or inputs. Format: docs/dataset_format.md."
    )
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="MCAP files or folders of them")
    parser.add_argument("--out", required=True, metavar="ROOT", help="dataset folder (must not exist)")
    parser.add_argument("--fps", type=int, default=30, help="frame rate of the dataset grid, Hz (30)")
    parser.add_argument("--repo-id", default=None, help="dataset id USER/NAME (default local/<ROOT name>)")
    parser.add_argument(
        "--task",
        default=None,
        help="task text for every episode (default: recorded; 'unspecified' where nothing is)",
    )
    parser.add_argument("--append", action="store_true", help="add the episodes to the existing dataset ROOT")
    parser.add_argument(
        "--max-gap-ms",
        type=float,
        default=100.0,
        help="skip an episode whose required stream has a longer gap, ms (100)",
    )
    parser.add_argument("--push", action="store_true", help="upload the dataset to the Hugging Face Hub")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_recording_options(parser, task=False)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``handroid convert``; the exit status of the parser's epilog (0, 1, 2 or 3).

    Args:
        args: the parsed options of :func:`add_arguments`.
    """
    from handroid_data.convert import ConvertError, convert
    from handroid_data.metadata_defaults import MissingMetadataError

    if args.push and not args.repo_id:
        raise ConvertError("--push: expected --repo-id USER/NAME (the Hub dataset to create or update)")
    topic_map, defaults = recording_options(args)
    try:
        report = convert(
            args.inputs,
            args.out,
            fps=args.fps,
            repo_id=args.repo_id,
            task=args.task,
            append=args.append,
            max_gap_ms=args.max_gap_ms,
            progress=not args.no_progress,
            topic_map=topic_map,
            defaults=defaults,
        )
    except MissingMetadataError as e:
        raise flag_error(e) from None
    print(report.summary())
    if args.push and report.written:
        push(args.repo_id, report.root)
    if report.episodes == 0:
        return EXIT_NONE_CONVERTED
    return EXIT_SOME_SKIPPED if report.skipped else EXIT_ALL_CONVERTED


def push(repo_id: str, root: Path) -> None:
    """Upload the dataset at ``root`` to the Hub as ``repo_id`` with lerobot's ``push_to_hub``
    (huggingface-hub; needs network and a token: ``hf auth login``)."""
    from handroid_data.lerobot_compat import open_dataset

    open_dataset(repo_id, root).push_to_hub()
    print(f"pushed {root} to https://huggingface.co/datasets/{repo_id}", file=sys.stderr)
