"""The distillation student as a LeRobot policy type: ``--policy.type=handroid_student``.

``lerobot-train --policy.type=handroid_student --policy.clock_period=0.6 --dataset.root=DATASET``
trains the student's behaviour-cloning stage from a dataset of ``handroid distill collect`` (the
DAgger rounds need the simulator and the teacher: they stay with ``handroid train distill``).

Registered with ``PreTrainedConfig.register_subclass``; lerobot finds the policy class
(``HandroidStudentPolicy``) in the sibling ``modeling_handroid_student`` module and the
processors (``make_handroid_student_pre_post_processors``) in ``processor_handroid_student`` by
its naming convention. The fields mirror :class:`~policies.distill.student.StudentConfig`'s
observation and network fields (:meth:`HandroidStudentConfig.student_config` gives the
equivalent one); the number of passes and the batch are lerobot-train's ``--steps`` and
``--batch_size``. The clock's period is not looked up from the teacher here: with ``clock`` it
must be given (the teacher's ``gait_period``, in the dataset's ``meta/handroid_distill.json``).

The dataset windows: every ``observation.*`` feature ``history`` frames back to now
(``observation_delta_indices``), the ``action`` (the teacher's targets) at the current frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig

from handroid_data.feature_keys import ACTION
from handroid_data.lerobot_compat import LeRobotDataset  # noqa: F401  (lerobot, imported quietly)
from policies.distill.skill import skill_named
from policies.distill.student import StudentConfig, StudentError

POLICY_TYPE = "handroid_student"


@PreTrainedConfig.register_subclass(POLICY_TYPE)
@dataclass
class HandroidStudentConfig(PreTrainedConfig):
    """LeRobot config of the distillation student (an MLP on onboard signals, normalised inside).

    ``skill``: the teacher's (``velocity`` or ``reorient``, the dataset's
    meta/handroid_distill.json ``skill``; :mod:`policies.distill.skill`). ``history`` control
    periods (>= 1) of ``joint_positions``, of each IMU in ``imus`` and of ``previous_targets``;
    the ``command`` and the ``clock`` now (``clock_period`` s, required with ``clock``);
    ``target_roles``: the roles of the joints whose previous targets it sees (empty: the
    skill's default, the paper's nine humanoid joints or the 20 hand joints; a thirteen-joint
    velocity teacher's ``controlled`` must be given). A reorientation student reads no IMU, no
    command and no clock: ``--policy.skill=reorient --policy.imus=[] --policy.command=false
    --policy.clock=false``. Network: an MLP of ``hidden`` widths (ELU). Adam at ``learning_rate``, no
    gradient clipping, no scheduler (as ``handroid train distill``). ``fps``: the control rate
    (Hz) of ``select_action``'s clock on a live robot; set from the dataset when the policy is
    made from one. The processors' normalisation stays identity: the network normalises itself.
    """

    skill: str = "velocity"
    history: int = 5
    joint_positions: bool = True
    imus: tuple[str, ...] = ("torso",)
    previous_targets: bool = True
    command: bool = True
    clock: bool = True
    clock_period: float | None = None  # s; the teacher's gait period (required with clock)
    target_roles: tuple[str, ...] = ()  # the teacher's driven joints; (): the skill's default
    hidden: tuple[int, ...] = (256, 256)
    learning_rate: float = 1e-3
    fps: float | None = None  # Hz; None: the dataset's, when the policy is made from one
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.IDENTITY,
            "ENV": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        self.imus = tuple(self.imus)
        self.target_roles = tuple(self.target_roles)
        self.hidden = tuple(int(h) for h in self.hidden)
        if self.clock and self.clock_period is None:
            raise StudentError(
                f"{POLICY_TYPE}: clock_period: the student reads a gait clock, so its period (s) must "
                "be given, e.g. --policy.clock_period=0.6 (the teacher's task gait_period, in the "
                "dataset's meta/handroid_distill.json)"
            )
        if self.fps is not None and self.fps <= 0:
            raise StudentError(f"{POLICY_TYPE}: fps: out of range, got {self.fps!r}")
        self.student_config()  # validates the ranges early

    def student_config(self) -> StudentConfig:
        """The equivalent :class:`StudentConfig` (its training-loop fields at their defaults)."""
        skill = skill_named(self.skill, f"{POLICY_TYPE}: skill", StudentError)
        return StudentConfig(
            skill=self.skill,
            history=self.history,
            joint_positions=self.joint_positions,
            imus=tuple(self.imus),
            previous_targets=self.previous_targets,
            command=self.command,
            clock=self.clock,
            clock_period=self.clock_period,
            target_roles=tuple(self.target_roles) or skill.default_roles,
            hidden=tuple(int(h) for h in self.hidden),
            learning_rate=self.learning_rate,
        )

    def get_optimizer_preset(self) -> AdamConfig:
        """Adam at ``learning_rate``, no gradient clipping (as ``handroid train distill``)."""
        return AdamConfig(lr=self.learning_rate, grad_clip_norm=0.0)

    def get_scheduler_preset(self) -> None:
        """No learning-rate schedule."""
        return None

    def validate_features(self) -> None:
        """Every feature the student reads is an input, and ``action`` the output."""
        inputs = self.input_features or {}
        missing = [key for key in self.student_config().features() if key not in inputs]
        if missing:
            raise StudentError(
                f"{POLICY_TYPE} input_features: {missing} missing; the student reads "
                f"{self.student_config().features()}, got {sorted(inputs)} (a dataset from "
                "`handroid distill collect` has them)"
            )
        outputs = self.output_features or {}
        if ACTION not in outputs:
            raise StudentError(f"{POLICY_TYPE} output_features: expected {ACTION!r}, got {sorted(outputs)}")

    @property
    def observation_delta_indices(self) -> list[int]:
        """Frames ``-history .. 0`` of every observation feature."""
        return list(range(-self.history, 1))

    @property
    def action_delta_indices(self) -> list[int]:
        """The current frame's action only."""
        return [0]

    @property
    def reward_delta_indices(self) -> None:
        """No reward is read."""
        return None
