"""``handroid viz PATH``: inspect an episode in Rerun (``docs/viz.md``).

PATH is an MCAP episode, a LeRobot dataset root (``--episode N``, default 0) or an evaluation
output folder (every ``*.mcap`` below it; ``--episode N`` picks the N-th). ``--save OUT.rrd``
writes a recording; ``--spawn`` opens the native viewer; ``--serve`` serves it to the web viewer
until Ctrl-C. With none of them the recording is saved to a temporary ``.rrd`` whose path is
printed with the command that opens it. Recordings of other programs (ROS 2 bags) open with
``--embodiment`` and ``--topic-map`` (:mod:`handroid_data.recording_options_cli`).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from handroid_data.recording_options_cli import add_recording_options, flag_error, recording_options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid viz`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    parser.add_argument("path", type=Path, help="MCAP episode, LeRobot dataset root or evaluation folder")
    parser.add_argument("--episode", type=int, default=None, help="dataset episode index (or N-th recording)")
    parser.add_argument("--save", type=Path, default=None, metavar="OUT.rrd", help="write the recording here")
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    out.add_argument("--serve", action="store_true", help="serve the web viewer until Ctrl-C")
    parser.add_argument("--grpc-port", type=int, default=9876, help="gRPC port of --serve (default 9876)")
    parser.add_argument("--web-port", type=int, default=9090, help="HTTP port of --serve (default 9090)")
    add_recording_options(parser)
    parser.set_defaults(run=run)


def _temporary_rrd(path: Path) -> Path:
    from handroid_data.viz.layout import safe_name

    name = safe_name(path.resolve().name.split(".mcap")[0])
    return Path(tempfile.mkdtemp(prefix="handroid_viz_")) / f"{name}.rrd"


def viewer_command() -> str:
    """How to start the Rerun viewer: ``rerun`` if it is on PATH, else the one installed next to
    this Python (``rerun-sdk`` puts it in the environment's ``bin``)."""
    from handroid_data.viz.recording import viewer_executable

    exe = viewer_executable()
    return "rerun" if exe is None or shutil.which("rerun") == exe else exe


def run(args: argparse.Namespace) -> int:
    """Run ``handroid viz``: log the recording to Rerun (saved, spawned or served); the exit status.

    Args:
        args: the parsed options of :func:`add_arguments`.
    """
    import rerun as rr

    from handroid_data.metadata_defaults import MissingMetadataError
    from handroid_data.viz.recording import visualize

    save = args.save
    if save is None and not args.spawn and not args.serve:
        save = _temporary_rrd(args.path)
    topic_map, defaults = recording_options(args)
    started = time.perf_counter()
    try:
        report = visualize(
            args.path,
            episode=args.episode,
            save=save,
            spawn=args.spawn,
            serve_port=args.grpc_port if args.serve else None,
            topic_map=topic_map,
            defaults=defaults,
        )
    except MissingMetadataError as e:
        raise flag_error(e) from None
    seconds = time.perf_counter() - started
    if report.saved is not None:
        print(f"saved {report.saved}; open it with: {viewer_command()} {report.saved}")
    if args.serve:
        uri = (report.server_uri or "").replace("0.0.0.0", "localhost")  # the server binds all interfaces
        rr.serve_web_viewer(web_port=args.web_port, open_browser=False, connect_to=uri)
        print(f"serving {uri}; web viewer at http://localhost:{args.web_port}/?url={uri}")
        print("press Ctrl-C to stop")
    print(f"{report.summary()} in {seconds:.2f} s")
    if args.serve:
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0
