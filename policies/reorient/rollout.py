"""Recorded reorientation rollouts for distillation (the ``reorient`` skill of
:mod:`policies.distill.skill`): the teacher turns the cube (collection), or a student does and
the teacher labels every state it visits (DAgger).

Each episode is :func:`policies.reorient.evaluate.run_episode` on a fresh one-hand env with the
physics and start state drawn from the teacher's training ranges, recorded as an MCAP episode
(embodiment ``hand``, source ``policy``): per control period the joint states, the targets sent,
the teacher's targets for the state on ``/teacher/joint_commands`` and the cube's pose (no
surface points: the student does not see the cube; ``docs/recording_format.md`` §3). An
episode ends at its length or when the cube falls; the states before a fall are kept.

Seeds: episode ``i`` draws from ``SeedSequence([DISTILL_STREAM, seed, i])``, disjoint from the
training's ``default_rng(seed)`` and the evaluation's ``SeedSequence([7919004, ...])``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from policies.distill.rollout import DISTILL_STREAM, RolloutSettings, RolloutSummary
from policies.reorient.driver import StudentDriver, TeacherDriver
from policies.reorient.evaluate import open_recording, run_episode
from policies.reorient.policy import ReorientPolicy


def record_reorient_rollouts(
    teacher_dir: Path, out: Path, settings: RolloutSettings, driver=None
) -> RolloutSummary:
    """Record ``settings.episodes`` rollouts into ``out`` (``episode_NNNNNN.mcap``).

    Args:
        teacher_dir: the teacher's policy folder (``handroid train reorient``).
        out: the folder the recordings go to (created; existing files are not overwritten).
        settings: how many, how long, which seeds (``pushes`` does not apply to a hand).
        driver: the student's :class:`~policies.distill.student.StudentController` that drives
            (DAgger); ``None``: the teacher, whose labels then equal the targets sent.
    """
    teacher = TeacherDriver(ReorientPolicy.load(Path(teacher_dir)))
    student = StudentDriver(driver) if driver is not None else None
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files, lengths, fell = [], [], []
    for i in range(settings.first_episode, settings.first_episode + settings.episodes):
        seed = np.random.SeedSequence([DISTILL_STREAM, settings.seed, i])
        path = out / f"episode_{i:06d}.mcap"
        writer = open_recording(path, settings.seed, overwrite=False)
        try:
            trace = run_episode(
                student or teacher,
                settings.seconds,
                seed,
                teacher.task.randomization,
                writer,
                teacher=teacher if student is not None else None,
                cloud=False,
            )
        finally:
            writer.close()
        files.append(path)
        lengths.append(float(trace.times[-1]) if trace.fell_at is None else trace.fell_at)
        fell.append(trace.fell_at is not None)
    return RolloutSummary(files, lengths, fell)
