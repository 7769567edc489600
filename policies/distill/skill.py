"""The skills a teacher can be distilled from, and what the distillation path needs of each.

The distillation path (collect, behaviour cloning, DAgger, the student) is the same for every
teacher; what differs is named here, once per skill (:data:`SKILLS`):

* ``velocity`` (:mod:`policies.velocity`): the humanoid following velocity commands; the
  student reads the 25 active joints' encoders relative to the humanoid default pose, the IMUs,
  the command and a gait clock;
* ``reorient`` (:mod:`policies.reorient`): the rooted hand turning a cube; the student reads the
  20 hand joints' encoders relative to the grasp pose and its own previous targets, and nothing
  of the cube (the paper's deployed observation set), no IMU, no command, no clock.

A distillation dataset (``meta/handroid_distill.json``) and a student folder (``config.json``)
name their skill in ``skill``; ``velocity`` where the field is absent (folders written before
there were two). A teacher folder's skill is read from its task (:func:`teacher_skill`).
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from handroid_data.errors import HandroidError
from handroid_data.spec import SPEC

LEGACY_SKILL = "velocity"
"""The skill of a dataset or student folder that names none."""


@cache
def _by_role(embodiment: str) -> dict[str, int]:
    """Spec index of each joint by its role in ``embodiment`` (read once: the student's input
    looks its joints up every control period)."""
    return {j.roles[embodiment]: SPEC.index(j.name) for j in SPEC.joints}


@dataclass(frozen=True)
class Skill:
    """What the distillation path needs of one skill (module docstring).

    ``embodiment``: the body's embodiment (``"humanoid"`` / ``"hand"``), whose role names
    ``target_roles`` use. ``observed``: spec indices of the encoders the student reads;
    ``reference``: the pose (27,) rad / m its positions and targets are read relative to.
    ``imus`` / ``command``: whether its rollouts record IMUs and a velocity command.
    ``student_defaults``: :class:`~policies.distill.student.StudentConfig` fields that differ
    from the dataclass's defaults for this skill. ``task_marker``: a field only this skill's
    task has. The functions import their skill's policy modules (teacher, rollouts) when called,
    so that reading a student loads neither skill's teacher code.
    """

    name: str
    embodiment: str
    observed: np.ndarray
    reference: np.ndarray
    imus: bool
    command: bool
    task_marker: str
    read_task: Callable[[dict], Any]
    """The task configuration from its ``asdict`` form (a teacher's ``config.json`` ``task``)."""
    load_teacher_task: Callable[[Path], Any]
    """The task of the teacher folder (raises a named error if it is not one)."""
    teacher_roles: Callable[[Any], tuple[str, ...]]
    """The roles (of ``embodiment``) of the joints the teacher of a task drives."""
    default_roles: tuple[str, ...]
    """Those of the skill's default task (where no task is at hand: the LeRobot plugin)."""
    clock_period: Callable[[Any], float | None]
    """The gait clock's period (s) of a task, ``None`` where the skill has no gait."""
    record_rollouts: Callable[..., Any]
    """``(teacher_dir, out, settings, driver) -> RolloutSummary``: recorded rollouts (teacher
    driven with ``driver=None``, otherwise labelled by the teacher)."""
    student_defaults: dict = field(default_factory=dict)

    def role_indices(self, roles: tuple[str, ...]) -> np.ndarray:
        """Spec indices of the joints with these ``roles`` (of :attr:`embodiment`), in order."""
        by_role = _by_role(self.embodiment)
        return np.array([by_role[r] for r in roles], dtype=int)

    def check_roles(self, roles: tuple[str, ...], where: str, error: type[Exception]) -> None:
        """Raise ``error`` naming ``where`` unless ``roles`` are distinct joint roles of
        :attr:`embodiment`."""
        unknown = [r for r in roles if r not in _by_role(self.embodiment)]
        if unknown or not roles or len(set(roles)) != len(roles):
            raise error(
                f"{where}: expected distinct {self.embodiment} joint roles (e.g. "
                f"{', '.join(self.default_roles[:3])}), got "
                f"{list(roles)}" + (f"; unknown: {unknown}" if unknown else "")
            )


def _lazy(module: str, name: str) -> Callable[..., Any]:
    """A function that imports ``module`` when called and calls its ``name`` (dotted: an
    attribute of a class, e.g. ``VelocityConfig.from_dict``)."""

    def call(*args: Any, **kwargs: Any) -> Any:
        target: Any = importlib.import_module(module)
        for part in name.split("."):
            target = getattr(target, part)
        return target(*args, **kwargs)

    return call


def _skills() -> dict[str, Skill]:
    from envs.humanoid_batch import OBSERVED
    from envs.reorient_scene import GRASP_POSE, HAND
    from envs.tracking_task import CONTROLLED_ROLES
    from envs.velocity_task import DEFAULT_POSE

    hand_roles = tuple(SPEC.joints[i].roles["hand"] for i in HAND)

    velocity = Skill(
        name="velocity",
        embodiment="humanoid",
        observed=OBSERVED,
        reference=DEFAULT_POSE,
        imus=True,
        command=True,
        task_marker="commands",
        read_task=_lazy("envs.velocity_task", "VelocityConfig.from_dict"),
        load_teacher_task=lambda folder: (
            _lazy("policies.velocity.policy", "VelocityPolicy.load")(folder).task
        ),
        teacher_roles=lambda task: tuple(task.controlled),
        default_roles=CONTROLLED_ROLES,
        clock_period=lambda task: float(task.gait_period),
        record_rollouts=_lazy("policies.distill.rollout", "record_velocity_rollouts"),
    )
    reorient = Skill(
        name="reorient",
        embodiment="hand",
        observed=HAND,
        reference=GRASP_POSE,
        imus=False,
        command=False,
        task_marker="goal_step_deg",
        read_task=_lazy("envs.reorient_task", "ReorientConfig.from_dict"),
        load_teacher_task=lambda folder: (
            _lazy("policies.reorient.policy", "ReorientPolicy.load")(folder).task
        ),
        teacher_roles=lambda task: hand_roles,
        default_roles=hand_roles,
        clock_period=lambda task: None,
        record_rollouts=_lazy("policies.reorient.rollout", "record_reorient_rollouts"),
        student_defaults={"imus": (), "command": False, "clock": False},
    )
    return {s.name: s for s in (velocity, reorient)}


SKILLS: dict[str, Skill] = _skills()
"""Every skill a teacher can be distilled from, by name."""


class SkillError(HandroidError):
    """A skill name, or a teacher folder whose skill cannot be told."""


def skill_named(name: str | None, where: str, error: type[Exception] = SkillError) -> Skill:
    """The skill called ``name`` (``None``: :data:`LEGACY_SKILL`); else ``error`` naming
    ``where`` (the file or class and its field)."""
    name = LEGACY_SKILL if name is None else name
    if name not in SKILLS:
        raise error(f"{where}: unknown skill {name!r}; expected one of {sorted(SKILLS)}")
    return SKILLS[name]


def teacher_skill(folder: Path) -> Skill:
    """The skill of the teacher policy folder ``folder``, told by its ``config.json`` task."""
    path = Path(folder) / "config.json"
    if not path.is_file():
        raise SkillError(
            f"{folder}: not a teacher policy folder: config.json is missing (expected policy.pt and "
            "config.json, as `handroid train velocity` or `handroid train reorient` write them)"
        )
    try:
        task = json.loads(path.read_text()).get("task")
    except (OSError, ValueError, AttributeError):
        task = None
    if isinstance(task, dict):
        for skill in SKILLS.values():
            if skill.task_marker in task:
                return skill
    raise SkillError(
        f"{path}: field 'task': not a teacher a student can be distilled from; expected the folder "
        f"of `handroid train velocity` or `handroid train reorient` (skills {sorted(SKILLS)})"
    )
