"""PPO training of the velocity policy on :class:`envs.velocity_env.VelocityEnv`.

The run folder is :mod:`policies.rl_training`'s (``config.json`` with the task, ``policy.pt``,
``checkpoints/``, ``curve.json`` / ``curve.png``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from envs.velocity_env import VelocityEnv
from envs.velocity_task import VelocityConfig
from policies.rl_training import TrainSettings, TrainSummary, check_run_folder, saved_task_dict
from policies.rl_training import train as train_ppo


def saved_task(out: Path) -> VelocityConfig:
    """The task a run in ``out`` trains now: its ``config.json``'s, or the last resume's."""
    return VelocityConfig.from_dict(saved_task_dict(out))


def train(out: Path, settings: TrainSettings, resume: bool = False, progress: bool = True) -> TrainSummary:
    """Train (or, with ``resume``, continue) a velocity policy (``settings.task``: a
    :class:`VelocityConfig`; ``None``: the paper's)."""
    out = Path(out)
    check_run_folder(out, resume)
    if settings.task is None:
        settings = dataclasses.replace(settings, task=VelocityConfig())
    env = VelocityEnv(settings.num_envs, settings.task, settings.seed, settings.nthread)
    return train_ppo(env, out, settings, {}, "velocity PPO", resume, progress)
