"""The distillation dataset: teacher rollouts recorded, converted into a LeRobot dataset, and
the record of who labelled it (``meta/handroid_distill.json``).

:func:`collect` (``handroid distill collect``) writes into its folder ``recordings/round_0/``
(the MCAP episodes, as any recorder writes them) and ``dataset/`` (the LeRobot dataset, built by
:func:`handroid_data.convert.convert`, what ``handroid convert`` runs, at the teacher's control
rate). Its ``action`` is the teacher's targets, ``observation.joint_commands`` the targets sent,
plus the joint positions, the IMUs and the velocity command (``docs/dataset_format.md`` §2).
:func:`append_rollouts` adds a DAgger round's episodes with ``append=True`` (the earlier
episodes' files are not touched).

``meta/handroid_distill.json``: ``skill`` (the teacher's, :mod:`policies.distill.skill`;
absent: velocity), ``teacher`` (the policy folder, absolute), ``task`` (its task
configuration), ``rounds`` (per collection: kind, driver, episodes, first episode index,
seed, falls) and ``next_episode`` (the index the next round's seeds start from).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from handroid_data.atomic_file import atomic_output
from handroid_data.convert import ConvertError, convert
from handroid_data.errors import check_output, read_json
from policies.distill.rollout import RolloutSettings, RolloutSummary, record_rollouts
from policies.distill.skill import Skill, skill_named, teacher_skill
from policies.distill.student import StudentError

DISTILL_META = Path("meta/handroid_distill.json")
"""The dataset's distillation record (module docstring)."""


def read_distill_meta(dataset: Path) -> dict:
    """The dataset's distillation record (:data:`DISTILL_META`)."""
    missing = "missing; expected a dataset from `handroid distill collect` (it names the teacher)"
    return read_json(Path(dataset) / DISTILL_META, missing, StudentError)


def dataset_skill(dataset: Path, meta: dict | None = None) -> tuple[Skill, object]:
    """The teacher's skill and task configuration the dataset's record names."""
    meta = read_distill_meta(dataset) if meta is None else meta
    where = f"{Path(dataset) / DISTILL_META}: field"
    skill = skill_named(meta.get("skill"), f"{where} 'skill'", StudentError)
    if not isinstance(meta.get("task"), dict):
        raise StudentError(
            f"{where} 'task': expected the teacher's task configuration, got {meta.get('task')!r}"
        )
    return skill, skill.read_task(meta["task"])


def _write_distill_meta(dataset: Path, meta: dict) -> None:
    with atomic_output(Path(dataset) / DISTILL_META, "w") as f:
        json.dump(meta, f, indent=1)


def _round(rollouts: RolloutSummary, first: int, info: dict) -> dict:
    return {**info, "episodes": len(rollouts.files), "first_episode": first, "falls": int(sum(rollouts.fell))}


def collect(teacher_dir: Path, out: Path, settings: RolloutSettings) -> tuple[Path, RolloutSummary]:
    """Teacher rollouts into ``out/recordings/round_0``, converted into ``out/dataset``;
    returns the dataset's path and what the rollouts did."""
    out = check_output(out, "out", folder=True, error=StudentError)
    dataset = out / "dataset"
    if dataset.exists():
        raise StudentError(f"out: {dataset}: already exists; expected a new folder")
    teacher_dir = Path(teacher_dir).resolve()
    skill = teacher_skill(teacher_dir)
    task = skill.load_teacher_task(teacher_dir)
    rollouts = record_rollouts(teacher_dir, out / "recordings" / "round_0", settings)
    report = convert(rollouts.files, dataset, fps=int(round(task.control_hz)), progress=False)
    if not report.written:
        raise ConvertError(f"{dataset}: no episode converted: {report.skipped}")
    meta = {
        "skill": skill.name,
        "teacher": str(teacher_dir),
        "task": dataclasses.asdict(task),
        "rounds": [
            _round(
                rollouts,
                settings.first_episode,
                {"kind": "collect", "driver": "teacher", "seed": settings.seed},
            )
        ],
        "next_episode": settings.first_episode + settings.episodes,
    }
    _write_distill_meta(dataset, meta)
    return dataset, rollouts


def append_rollouts(dataset: Path, rollouts: RolloutSummary, info: dict) -> dict:
    """Append ``rollouts``' episodes to ``dataset`` and record the round (``info`` plus counts);
    return the updated record. Raises if an episode cannot be appended (the dataset is then
    as it was)."""
    meta = read_distill_meta(dataset)
    first = int(meta.get("next_episode", 0))
    report = convert(
        rollouts.files, dataset, fps=int(round(meta["task"]["control_hz"])), append=True, progress=False
    )
    if report.skipped or not report.written:
        raise StudentError(f"{dataset}: round not appended: {report.skipped or 'nothing converted'}")
    meta.setdefault("rounds", []).append(_round(rollouts, first, info))
    meta["next_episode"] = first + len(rollouts.files)
    _write_distill_meta(dataset, meta)
    return meta
