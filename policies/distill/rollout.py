"""Recorded rollouts for distillation: the teacher drives (collection) or the student drives and
the teacher labels the states it visits (DAgger).

:func:`record_rollouts` hands them to the teacher's skill (:mod:`policies.distill.skill`); the
reorientation's are :func:`policies.reorient.rollout.record_reorient_rollouts`. The velocity
skill's (:func:`record_velocity_rollouts`): each episode runs on a fresh humanoid ``SimRobot``
(the 2 ms physics of every tool) with physics drawn from the teacher's training ranges, the
training's pushes, and a command schedule drawn as in training (the teacher's
:class:`~envs.velocity_task.VelocityCommands`: uniform in the ranges, zero with the standing
probability, redrawn every ``interval`` s). It is recorded through the ordinary
:class:`~handroid_data.episode_writer.EpisodeWriter` (source ``policy``), per control period at
the measured state's time: joint states, IMUs, ``/command/velocity``, the targets sent, and the
teacher's targets for that state on ``/teacher/joint_commands`` (``docs/recording_format.md``
§3). An episode ends at its length or at a fall; the states before a fall are kept (they are the
ones a student most needs labelled).

Seeds: episode ``i`` draws from ``SeedSequence([DISTILL_STREAM, seed, i])``, disjoint from the
training's ``default_rng(seed)`` and the evaluation's ``SeedSequence([7919002, ...])``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envs.velocity_task import VelocityCommands, sample_commands
from policies.tracking.evaluate import open_recording
from policies.velocity.evaluate import Controller, run_episode
from policies.velocity.policy import VelocityController, VelocityPolicy

DISTILL_STREAM = 7_919_003
"""First word of every distillation-rollout seed sequence."""
TASK_TEXT = "follow the commanded planar velocity and yaw rate"


@dataclass(frozen=True)
class RolloutSettings:
    """``episodes`` rollouts of ``seconds`` (s) each, seeds from ``seed`` and the episode index
    (numbered from ``first_episode``, so DAgger rounds draw new episodes), with pushes (where
    the skill has them: the humanoid's)."""

    episodes: int
    seconds: float = 20.0
    seed: int = 0
    first_episode: int = 0
    pushes: bool = True


@dataclass(frozen=True)
class RolloutSummary:
    """What the rollouts did: per episode its file, length (s) and whether it fell."""

    files: list[Path]
    seconds: list[float]
    fell: list[bool]

    def line(self) -> str:
        """One line for the terminal."""
        return f"{len(self.files)} episodes, {sum(self.seconds):.0f} s, {sum(self.fell)} ended in a fall"


def command_schedule(
    rng: np.random.Generator, commands: VelocityCommands, seconds: float
) -> list[tuple[float, np.ndarray]]:
    """``(from_s, command)`` pairs covering ``seconds``, drawn as the training draws them."""
    out, t = [], 0.0
    while t < seconds:
        out.append((t, sample_commands(rng, commands, 1)[0]))
        t += float(rng.uniform(*commands.interval))
    return out


def record_rollouts(teacher_dir: Path, out: Path, settings: RolloutSettings, driver=None) -> RolloutSummary:
    """Record ``settings.episodes`` rollouts of the teacher in ``teacher_dir`` (any skill's)
    into ``out`` (``episode_NNNNNN.mcap``); ``driver``: the student's controller that drives
    (DAgger), ``None``: the teacher."""
    from policies.distill.skill import teacher_skill

    return teacher_skill(teacher_dir).record_rollouts(teacher_dir, out, settings, driver)


def record_velocity_rollouts(
    teacher_dir: Path, out: Path, settings: RolloutSettings, driver: Controller | None = None
) -> RolloutSummary:
    """Record ``settings.episodes`` velocity rollouts into ``out`` (``episode_NNNNNN.mcap``).

    Args:
        teacher_dir: the teacher's policy folder (``handroid train velocity``).
        out: the folder the recordings go to (created; existing files are not overwritten).
        settings: how many, how long, which seeds.
        driver: who drives (DAgger: a student's controller); ``None``: the teacher, whose
            labels then equal the targets sent.
    """
    policy = VelocityPolicy.load(teacher_dir)
    task = policy.task
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    teacher = VelocityController(policy)
    files, lengths, fell = [], [], []
    for i in range(settings.first_episode, settings.first_episode + settings.episodes):
        rng = np.random.default_rng(np.random.SeedSequence([DISTILL_STREAM, settings.seed, i]))
        schedule = command_schedule(rng, task.commands, settings.seconds)
        path = out / f"episode_{i:06d}.mcap"
        writer = open_recording(path, TASK_TEXT, seed=settings.seed, overwrite=False)
        try:
            trace = run_episode(
                driver or teacher,
                schedule,
                settings.seconds,
                rng,
                task.randomization,
                settings.pushes,
                writer,
                task.control_hz,
                teacher=teacher if driver is not None else None,
            )
        finally:
            writer.close()
        files.append(path)
        lengths.append(float(trace.times[-1]) if len(trace.times) else 0.0)
        fell.append(trace.fell_at is not None)
    return RolloutSummary(files, lengths, fell)
