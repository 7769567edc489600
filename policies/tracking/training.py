"""PPO training of the tracking policy on :class:`envs.tracking_env.TrackingEnv`.

The run folder is :mod:`policies.rl_training`'s (``config.json``, ``policy.pt``,
``checkpoints/``, ``curve.json`` / ``curve.png``) plus ``reference.npz``, a copy of the
reference, so the policy folder is self-contained; ``config.json`` records the reference's path.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from envs.tracking_env import TrackingEnv
from envs.tracking_task import TrackingConfig
from handroid_data.errors import check_output
from handroid_data.reference_motion import ReferenceMotion
from policies.rl_training import TrainSettings, TrainSummary, check_run_folder, saved_task_dict
from policies.rl_training import train as train_ppo

REFERENCE_FILE = "reference.npz"


def saved_task(out: Path) -> TrackingConfig:
    """The task a run in ``out`` trains now: its ``config.json``'s, or the last resume's."""
    return TrackingConfig.from_dict(saved_task_dict(out))


def train(
    reference_path: Path, out: Path, settings: TrainSettings, resume: bool = False, progress: bool = True
) -> TrainSummary:
    """Train (or, with ``resume``, continue) a tracking policy for the reference at
    ``reference_path`` (``settings.task``: a :class:`TrackingConfig`; ``None``: the paper's)."""
    out = check_output(out, "out", folder=True)
    check_run_folder(out, resume)
    if settings.task is None:
        settings = dataclasses.replace(settings, task=TrackingConfig())
    reference = ReferenceMotion.load(reference_path)
    env = TrackingEnv(reference, settings.num_envs, settings.task, settings.seed, settings.nthread)
    if not resume:
        out.mkdir(parents=True, exist_ok=True)
        reference.save(out / REFERENCE_FILE)
    inputs = {"reference": str(Path(reference_path).resolve())}
    title = f"tracking PPO: {Path(reference_path).name}"
    return train_ppo(env, out, settings, inputs, title, resume, progress)
