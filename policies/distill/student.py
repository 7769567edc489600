"""The student: what it sees, its network, its folder, and the controller that runs it.

The student sees only onboard signals, over a history window of ``history`` control periods:
the joint encoders (its skill's observed joints' positions, relative to the skill's reference
pose, rad / m: :mod:`policies.distill.skill`; the humanoid's 25 active joints and its default
pose, the hand's 20 joints and the grasp pose), the IMUs it lists (angular velocity, rad/s, and
projected gravity, both in the IMU's frame), the position targets it sent in the previous
``history`` periods (the teacher's driven joints', relative to the reference pose), the velocity
command (vx, vy m/s, yaw rate rad/s, heading frame) and the gait clock (sine and cosine of
``2 pi t / clock_period``, t = time since the episode began; a function of time, so onboard
too). It outputs the 27 position targets (the dataset's ``action``), normalised by the dataset's
mean and spread.

One function, :func:`student_input`, builds the network input from *windows* — per frame the
``history + 1`` most recent samples of each feature, as :class:`~handroid_data.window_loader.
WindowDataset` and ``LeRobotDataset(delta_timestamps=...)`` return them, with ``KEY_is_pad``
flags — so training on a dataset and running on a robot (:class:`StudentController`, which
keeps the same windows) cannot disagree. Before an episode's first frame the windows hold that
frame (the loaders clamp) and the previous targets are the default pose (the controller's reset).

The folder (``handroid train distill``): ``student.pt`` (weights and normalisation),
``config.json`` (``kind: "student"``, the :class:`StudentConfig`, the teacher's task, the
dataset, the training record).
"""

from __future__ import annotations

import json
from collections import deque
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from envs.robot import RobotState
from envs.tracking_task import projected_gravity
from handroid_data.atomic_file import atomic_output
from handroid_data.errors import HandroidError, read_json
from handroid_data.feature_keys import JOINT_COMMANDS, STATE, VELOCITY_COMMAND, imu_key
from policies.distill.skill import Skill, skill_named

STUDENT_FILE = "student.pt"
CONFIG_FILE = "config.json"
KIND = "student"
"""``config.json``'s ``kind`` of a student folder."""


class StudentError(HandroidError):
    """A student configuration, folder or dataset that does not fit (names the file and field)."""


@dataclass(frozen=True)
class StudentConfig:
    """What the student sees, its size and how it is trained (``--student CONFIG`` JSON).

    ``skill``: the teacher's skill (:data:`policies.distill.skill.SKILLS`; ``None``: filled in
    from the teacher by :func:`resolved`). Observations: ``history`` control periods (>= 1) of
    ``joint_positions``, of each IMU in ``imus`` and of ``previous_targets``; the ``command``
    and the ``clock`` now (``clock_period`` s; ``None``: the teacher's gait period).
    ``target_roles``: the roles (of the skill's embodiment) of the joints whose previous targets
    it sees (``None``: the teacher's driven joints, filled in by :func:`resolved`). The
    defaults are the velocity student's; :meth:`for_skill` gives another skill's. Network: an
    MLP of ``hidden`` widths (ELU). Training: ``epochs`` passes over the dataset in batches of ``batch_size``,
    Adam at ``learning_rate``; each DAgger round trains ``dagger_epochs`` more.
    """

    skill: str | None = None
    history: int = 5
    joint_positions: bool = True
    imus: tuple[str, ...] = ("torso",)
    previous_targets: bool = True
    command: bool = True
    clock: bool = True
    clock_period: float | None = None
    target_roles: tuple[str, ...] | None = None
    hidden: tuple[int, ...] = (256, 256)
    epochs: int = 20
    dagger_epochs: int = 10
    batch_size: int = 512
    learning_rate: float = 1e-3

    def __post_init__(self) -> None:
        checks = {
            "history": self.history >= 1,
            "hidden": len(self.hidden) >= 1 and all(int(h) >= 1 for h in self.hidden),
            "epochs": self.epochs >= 1,
            "dagger_epochs": self.dagger_epochs >= 1,
            "batch_size": self.batch_size >= 1,
            "learning_rate": self.learning_rate > 0,
            "clock_period": self.clock_period is None or self.clock_period > 0,
        }
        for name, ok in checks.items():
            if not ok:
                raise StudentError(f"StudentConfig: {name}: out of range, got {getattr(self, name)!r}")
        skill = skill_named(self.skill, "StudentConfig: skill", StudentError)
        if self.target_roles is not None:
            skill.check_roles(self.target_roles, "StudentConfig: target_roles", StudentError)
        for name, available in (
            ("imus", skill.imus or not self.imus),
            ("command", skill.command or not self.command),
        ):
            if not available:
                raise StudentError(
                    f"StudentConfig: {name}: the {skill.name} teacher's rollouts record none; got "
                    f"{getattr(self, name)!r}"
                )

    @classmethod
    def for_skill(cls, skill: Skill) -> StudentConfig:
        """The default student of ``skill`` (its :attr:`~Skill.student_defaults`)."""
        return cls(skill=skill.name, **skill.student_defaults)

    @property
    def student_skill(self) -> Skill:
        """The :class:`Skill` this student is of."""
        return skill_named(self.skill, "StudentConfig: skill", StudentError)

    @classmethod
    def from_file(cls, path: Path) -> StudentConfig:
        """The configuration in the JSON file ``path`` (fields not given keep their defaults)."""
        raw = read_json(path, "no such student configuration file", StudentError)
        return cls.from_dict(raw, str(path))

    @classmethod
    def from_dict(
        cls, raw: Any, where: str = "student config", base: StudentConfig | None = None
    ) -> StudentConfig:
        """The configuration from its ``asdict`` form over ``base``'s fields; unknown fields are
        named with ``where``."""
        if not isinstance(raw, dict):
            raise StudentError(f"{where}: expected a JSON object of StudentConfig fields, got {raw!r}")
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(raw) - known)
        if unknown:
            raise StudentError(f"{where}: field {unknown[0]!r}: unknown; expected one of {sorted(known)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
        try:
            return replace(base, **values) if base is not None else cls(**values)
        except TypeError as exc:
            raise StudentError(f"{where}: {exc}") from None

    def resolved(self, task: Any, skill: Skill | None = None) -> StudentConfig:
        """This configuration with ``skill`` and ``target_roles`` filled in from the teacher's
        ``task`` and ``skill`` (default: this configuration's, velocity where none is named);
        a student of another skill than the teacher's is an error."""
        skill = skill or self.student_skill
        if self.skill is not None and self.skill != skill.name:
            raise StudentError(
                f"StudentConfig: skill: {self.skill!r}, but the teacher is a {skill.name!r} teacher"
            )
        if self.clock and self.clock_period is None and skill.clock_period(task) is None:
            raise StudentError(
                f"StudentConfig: clock: the {skill.name} teacher has no gait clock; expected clock "
                "false or a clock_period (s)"
            )
        if self.skill is not None and self.target_roles is not None:
            return self
        roles = self.target_roles if self.target_roles is not None else skill.teacher_roles(task)
        return replace(self, skill=skill.name, target_roles=tuple(roles))

    def features(self) -> list[str]:
        """The dataset features the student reads (windows of ``history + 1`` frames)."""
        keys = [STATE] if self.joint_positions else []
        keys += [imu_key(name) for name in self.imus]
        keys += [JOINT_COMMANDS] if self.previous_targets else []
        keys += [VELOCITY_COMMAND] if self.command else []
        return keys


def student_input(cfg: StudentConfig, window: dict[str, Any], clock_period: float | None) -> torch.Tensor:
    """The network input (B, D) float32 from windows of ``history + 1`` frames.

    Args:
        cfg: what the student sees.
        window: per feature of :meth:`StudentConfig.features` a (B, history + 1, dim) array or
            tensor, oldest first; ``observation.joint_commands_is_pad`` (B, history + 1) bool;
            ``timestamp`` (B,) s since the episode began (for the clock).
        clock_period: the clock's period, s (``None`` with ``cfg.clock``: an error).
    """

    def get(key: str) -> torch.Tensor:
        if key not in window:
            raise StudentError(f"student input: feature {key!r} missing; the student reads {cfg.features()}")
        return torch.as_tensor(window[key], dtype=torch.float32)

    h, skill = cfg.history, cfg.student_skill
    reference = torch.as_tensor(skill.reference, dtype=torch.float32)
    parts: list[torch.Tensor] = []
    if cfg.joint_positions:
        q = get(STATE)[:, -h:]
        parts.append((q[..., skill.observed] - reference[skill.observed]).flatten(1))
    for name in cfg.imus:
        imu = get(imu_key(name))[:, -h:]
        gravity = projected_gravity(imu[..., :4].reshape(-1, 4).double().numpy()).reshape(*imu.shape[:2], 3)
        parts.append(torch.cat([imu[..., 4:7], torch.as_tensor(gravity, dtype=torch.float32)], -1).flatten(1))
    if cfg.previous_targets:
        if cfg.target_roles is None:
            raise StudentError(
                "student input: target_roles: unresolved; StudentConfig.resolved(task) names the joints"
            )
        joints = skill.role_indices(cfg.target_roles)
        sent = get(JOINT_COMMANDS)[:, :-1, joints] - reference[joints]
        pad = torch.as_tensor(window[f"{JOINT_COMMANDS}_is_pad"])[:, :-1, None]
        parts.append(torch.where(pad, torch.zeros_like(sent), sent).flatten(1))
    if cfg.command:
        parts.append(get(VELOCITY_COMMAND)[:, -1])
    if cfg.clock:
        if clock_period is None:
            raise StudentError("student input: clock_period: the student reads a clock but none is set")
        angle = 2.0 * np.pi * torch.as_tensor(window["timestamp"], dtype=torch.float64) / clock_period
        parts.append(torch.stack([torch.sin(angle), torch.cos(angle)], -1).float())
    return torch.cat(parts, -1)


class StudentNet(torch.nn.Module):
    """MLP from the normalised input to the normalised 27 targets; normalisation buffers inside.

    Args:
        input_dim: D of :func:`student_input`.
        output_dim: the action width (27).
        hidden: layer widths (ELU between).
    """

    def __init__(self, input_dim: int, output_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        layers: list[torch.nn.Module] = []
        width = input_dim
        for h in hidden:
            layers += [torch.nn.Linear(width, int(h)), torch.nn.ELU()]
            width = int(h)
        layers.append(torch.nn.Linear(width, output_dim))
        self.mlp = torch.nn.Sequential(*layers)
        for name, size in (
            ("in_mean", input_dim),
            ("in_std", input_dim),
            ("out_mean", output_dim),
            ("out_std", output_dim),
        ):
            self.register_buffer(name, torch.zeros(size) if "mean" in name else torch.ones(size))

    def set_normalization(self, inputs: torch.Tensor, actions: torch.Tensor) -> None:
        """Mean and spread (floored: constant inputs and targets stay finite) of samples."""
        self.in_mean.copy_(inputs.mean(0))
        self.in_std.copy_(inputs.std(0).clamp_min(1e-2))
        self.out_mean.copy_(actions.mean(0))
        self.out_std.copy_(actions.std(0).clamp_min(1e-3))

    def normalized(self, x: torch.Tensor) -> torch.Tensor:
        """The network's output in normalised target units."""
        return self.mlp((x - self.in_mean) / self.in_std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Targets (B, 27), rad / m."""
        return self.normalized(x) * self.out_std + self.out_mean


@dataclass
class Student:
    """A trained student: configuration, network, clock period (s) and the teacher's task (the
    task configuration of its skill)."""

    cfg: StudentConfig
    net: StudentNet
    clock_period: float | None
    task: Any
    folder: Path | None = None
    record: dict = field(default_factory=dict)

    def save(self, folder: Path, extra: dict | None = None) -> None:
        """Write ``student.pt`` and ``config.json`` into ``folder`` (each atomically)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        payload = {
            "state_dict": {k: v.detach().clone() for k, v in self.net.state_dict().items()},
            "input_dim": int(self.net.in_mean.numel()),
            "output_dim": int(self.net.out_mean.numel()),
        }
        with atomic_output(folder / STUDENT_FILE, "wb") as f:
            torch.save(payload, f)
        config = {
            "kind": KIND,
            "student": asdict(self.cfg),
            "clock_period": self.clock_period,
            "task": asdict(self.task),
            **self.record,
            **(extra or {}),
        }
        with atomic_output(folder / CONFIG_FILE, "w") as f:
            json.dump(config, f, indent=1)

    @classmethod
    def load(cls, folder: str | Path) -> Student:
        """The student in ``folder``; a :class:`StudentError` names what is missing."""
        folder = Path(folder)
        for name in (STUDENT_FILE, CONFIG_FILE):
            if not (folder / name).is_file():
                raise StudentError(
                    f"{folder}: not a student folder: {name} is missing (expected {STUDENT_FILE} and "
                    f"{CONFIG_FILE}, as `handroid train distill` writes them)"
                )
        config = read_json(folder / CONFIG_FILE, "missing", StudentError)
        if config.get("kind") != KIND:
            raise StudentError(
                f"{folder / CONFIG_FILE}: field 'kind': expected {KIND!r}, got {config.get('kind')!r}"
            )
        cfg = StudentConfig.from_dict(config.get("student"), f"{folder / CONFIG_FILE}: field 'student'")
        try:
            skill = cfg.student_skill
            task = skill.read_task(config["task"])
            cfg = cfg.resolved(task, skill)
            saved = torch.load(folder / STUDENT_FILE, map_location="cpu", weights_only=True)
            net = StudentNet(saved["input_dim"], saved["output_dim"], cfg.hidden)
            net.load_state_dict(saved["state_dict"])
        except (KeyError, RuntimeError, TypeError, ValueError) as exc:
            raise StudentError(
                f"{folder}: the student's files do not fit together ({type(exc).__name__}: {exc})"
            ) from None
        record = {k: v for k, v in config.items() if k not in ("kind", "student", "clock_period", "task")}
        return cls(cfg, net.eval(), config.get("clock_period"), task, folder, record)


def is_student_folder(folder: str | Path) -> bool:
    """Whether ``folder`` holds a student (its ``config.json`` says ``kind: student``)."""
    path = Path(folder) / CONFIG_FILE
    try:
        return json.loads(path.read_text()).get("kind") == KIND
    except (OSError, ValueError, AttributeError):
        return False


class StudentController:
    """Runs a :class:`Student` on one robot, keeping the windows the dataset gave it in training.

    Set :attr:`command` (vx, vy m/s, yaw rate rad/s) at any time; call :meth:`reset` at the
    episode's start, then :meth:`targets` once per control period with the state measured now.
    """

    def __init__(self, student: Student) -> None:
        self.student = student
        self.command = np.zeros(3)
        self.dt = 1.0 / student.task.control_hz
        n = student.cfg.history + 1
        self._windows: dict[str, deque] = {key: deque(maxlen=n) for key in student.cfg.features()}
        self._sent: deque = deque(maxlen=student.cfg.history)
        self.step = 0

    def reset(self, state: RobotState | None = None) -> None:
        """Forget the windows and restart the clock (an episode begins)."""
        for window in self._windows.values():
            window.clear()
        self._sent.clear()
        self.step = 0

    def _sample(self, state: RobotState) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for key in self._windows:
            if key == STATE:
                out[key] = np.asarray(state.position, float)
            elif key == VELOCITY_COMMAND:
                out[key] = np.asarray(self.command, float)
            elif key != JOINT_COMMANDS:
                imu = state.imu[key.rsplit(".", 1)[-1]]
                out[key] = np.concatenate([imu.quat, imu.angular_velocity, imu.linear_acceleration])
        return out

    def targets(self, state: RobotState) -> np.ndarray:
        """The 27 position targets (rad / m) for ``state``."""
        n = self.student.cfg.history + 1
        reference = self.student.cfg.student_skill.reference
        for key, value in self._sample(state).items():
            window = self._windows[key]
            while len(window) < n - 1:  # before the first frame: the first frame (the loaders clamp)
                window.append(value)
            window.append(value)
        batch: dict[str, Any] = {
            k: np.stack(list(w))[None] for k, w in self._windows.items() if k != JOINT_COMMANDS
        }
        if JOINT_COMMANDS in self._windows:
            sent = list(self._sent)
            missing = n - 1 - len(sent)  # periods before the episode's first: the reference pose
            pad = [True] * missing + [False] * len(sent) + [False]
            rows = [reference] * missing + sent + [reference]  # the last (now) is not read
            batch[JOINT_COMMANDS] = np.stack(rows)[None]
            batch[f"{JOINT_COMMANDS}_is_pad"] = np.array(pad)[None]
        batch["timestamp"] = np.array([self.step * self.dt])
        with torch.inference_mode():
            x = student_input(self.student.cfg, batch, self.student.clock_period)
            out = self.student.net(x)[0].numpy().astype(np.float64)
        self._sent.append(out)
        self.step += 1
        return out

    def record_sent(self, targets: np.ndarray) -> None:
        """Replace this period's targets with those actually sent (27,) rad / m, e.g. clipped
        to the joint limits: the next periods' input reads what was sent, as the dataset's
        ``observation.joint_commands`` holds it."""
        if self._sent:
            self._sent[-1] = np.asarray(targets, np.float64).copy()
