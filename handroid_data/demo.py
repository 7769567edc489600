"""``handroid demo``: what the toolkit does, end to end, on embedded defaults.

For now: the model checks, a scripted rollout of each scene through the ``Robot`` interface,
and a recorded MCAP episode of the humanoid rollout. Imports of the other packages happen
inside :func:`_run`, so ``handroid --help`` stays light.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, help="output folder (default: a new temporary folder)")
    parser.add_argument("--quick", action="store_true", help="shorter rollouts")
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    from envs.checks import run_checks
    from envs.sim_cli import rollout

    out = args.out or Path(tempfile.mkdtemp(prefix="handroid_demo_"))
    out.mkdir(parents=True, exist_ok=True)
    print("== 1. model checks (spec vs MuJoCo models)")
    results = run_checks()
    for r in results:
        print("  " + r.row())
    failed = [r for r in results if not r.passed]
    print(f"  {len(results) - len(failed)} passed, {len(failed)} failed")
    print("== 2. scripted rollouts through the Robot interface")
    seconds = 2.0 if args.quick else 5.0
    for scene in ("hand_fixed", "hand_on_arm"):
        print("  " + rollout(scene, seconds).line())
    episode = out / "humanoid_rollout.mcap"
    print(f"  {_recorded_rollout(episode, seconds)}")
    print(f"== done. Outputs in {out}\n  inspect the recording:  handroid mcap info {episode}")
    return 0 if not failed else 1


def _recorded_rollout(path: Path, seconds: float) -> str:
    from envs.sim_cli import rollout
    from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter

    meta = EpisodeMetadata(
        embodiment="humanoid", task="scripted humanoid demo motion", object=None, source="synthetic", seed=0
    )
    with EpisodeWriter(path, meta) as writer:
        summary = rollout("humanoid", seconds, writer=writer)
    return f"{summary.line()}; recorded {path}"
