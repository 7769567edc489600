"""Curricula: one PPO run trained in stages, each changing the task where it begins.

A curriculum file (JSON) lists the stages in order::

    {"stages": [{"until": 900, "task_config": "velocity_13_joints.json"},
                {"until": 1900, "task_config": "velocity_yaw_weight4.json"}]}

``until``: the run's iteration count when the stage ends (increasing from stage to stage);
``task_config``: a task-override file, as ``--task-config`` takes (a path relative to the
curriculum file's folder), applied where the stage begins on top of the run's task so far;
``null`` for no change. :func:`run_curriculum` skips the stages the run's last checkpoint has
passed, so after a stop the same command with ``--resume`` goes on in the stage it stopped in
(its overrides applied again change nothing). Each stage is an ordinary resume of the run
(:mod:`policies.rl_training`), so ``config.json`` records every stage's command and task.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from handroid_data.errors import read_json
from policies.rl_training import (
    TrainingError,
    TrainSettings,
    TrainSummary,
    check_run_folder,
    task_overrides,
    trained_iterations,
)


@dataclass(frozen=True)
class CurriculumStage:
    """Train until the run has ``until`` iterations, with ``task_config``'s changes (or none)."""

    until: int
    task_config: Path | None


def read_curriculum(path: Path) -> list[CurriculumStage]:
    """The stages of the curriculum file ``path``; a :class:`TrainingError` names the file, the
    field and what was expected."""
    path = Path(path)
    raw = read_json(path, "no such curriculum file", TrainingError)
    stages = raw.get("stages") if isinstance(raw, dict) else None
    if not isinstance(stages, list) or not stages:
        raise TrainingError(f"{path}: field 'stages': expected a non-empty list of stages")
    out: list[CurriculumStage] = []
    previous = 0
    for k, stage in enumerate(stages):
        where = f"{path}: field 'stages[{k}]'"
        if not isinstance(stage, dict) or set(stage) - {"until", "task_config"}:
            raise TrainingError(f"{where}: expected an object with 'until' and 'task_config', got {stage!r}")
        until = stage.get("until")
        if not isinstance(until, int) or isinstance(until, bool) or until <= previous:
            raise TrainingError(
                f"{where}.until: expected an integer above the previous stage's ({previous}), got {until!r}"
            )
        config = stage.get("task_config")
        if config is not None and not isinstance(config, str):
            raise TrainingError(f"{where}.task_config: expected a file name or null, got {config!r}")
        task_config = None if config is None else path.parent / config
        if task_config is not None and not task_config.is_file():
            raise TrainingError(f"{where}.task_config: no such task configuration file {task_config}")
        out.append(CurriculumStage(until, task_config))
        previous = until
    return out


def run_curriculum[T](
    out: Path,
    stages: list[CurriculumStage],
    settings: TrainSettings,
    new_task: Callable[[], T],
    saved_task: Callable[[Path], T],
    train: Callable[[Path, TrainSettings, bool], TrainSummary],
    resume: bool,
) -> TrainSummary | None:
    """Train the run in ``out`` through ``stages`` (the module docstring).

    Args:
        out: the run folder.
        stages: from :func:`read_curriculum`.
        settings: the run's settings; each stage replaces ``iterations`` and ``task``.
        new_task: the task a new run starts from (before the first stage's changes).
        saved_task: the task a run in a folder trains now.
        train: trains ``(out, settings, resume)`` and returns its summary.
        resume: continue the run in ``out`` (as ``--resume``); without it ``out`` must hold no run.

    Returns:
        The last stage's summary (its wall clock counts the whole run), or ``None`` when every
        stage was done already.
    """
    check_run_folder(out, resume)
    done = trained_iterations(out) if resume else 0
    summary = None
    for stage in stages:
        if done >= stage.until:
            continue
        task = saved_task(out) if resume else new_task()
        if stage.task_config is not None:
            task = task_overrides(stage.task_config, task)
        summary = train(out, dataclasses.replace(settings, iterations=stage.until, task=task), resume)
        done, resume = stage.until, True
    return summary
