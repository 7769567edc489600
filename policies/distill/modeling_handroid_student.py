"""The distillation student on lerobot's ``PreTrainedPolicy`` (``lerobot-train``,
``save_pretrained`` / ``from_pretrained``): a :class:`~policies.distill.student.StudentNet` on
the input :func:`~policies.distill.student.student_input` builds from the dataset's windows.

Normalisation is inside the network (its ``in_*`` / ``out_*`` buffers, saved with the weights);
the processors (:mod:`policies.distill.processor_handroid_student`) leave the values as they are.
lerobot's ``meta/stats.json`` describes the raw features, not the student's derived input
(joint positions relative to the default pose, projected gravity from the IMU quaternions, the
padded previous targets, the clock's sine and cosine), so the buffers are fitted from the
dataset's frames themselves: when lerobot makes the policy from a dataset (``make_policy`` passes
its metadata as ``dataset_meta``; not when it loads a checkpoint, ``pretrained_path``), every
frame is read through :class:`~handroid_data.window_loader.WindowDataset` and the buffers are set
exactly as ``handroid train distill`` sets them (:func:`policies.distill.training.dataset_tensors`,
:meth:`StudentNet.set_normalization`). A policy made without a dataset fits them from its first
training batch instead (``fitted`` records which has happened). ``dataset_stats`` is not used.

Batches: the windows of ``history + 1`` frames (``observation.*`` ``(B, history + 1, dim)``,
``observation.joint_commands_is_pad``), ``action`` ``(B, 1, 27)`` or ``(B, 27)``, and
``timestamp`` ``(B,)``, the current frame's time since its episode began, which the gait clock
reads: lerobot's processors keep it (``timestamp`` is one of the complementary-data keys that
``batch_to_transition`` carries through). :func:`student_input` is computed on the CPU (it uses
numpy for the projected gravity); the network runs on the policy's device.
"""

from __future__ import annotations

import logging
from collections import deque
from pathlib import Path
from typing import Any

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor

from handroid_data.feature_keys import ACTION, JOINT_COMMANDS, imu_key
from handroid_data.lerobot_compat import LeRobotDataset  # noqa: F401  (lerobot, imported quietly)
from policies.distill.configuration_handroid_student import POLICY_TYPE, HandroidStudentConfig
from policies.distill.student import StudentError, StudentNet, student_input

TIMESTAMP = "timestamp"
"""lerobot's per-frame time column (s since the episode began): the gait clock's input."""
PAD_SUFFIX = "_is_pad"
"""lerobot's suffix of a window's padding flags."""

log = logging.getLogger(__name__)


class HandroidStudentPolicy(PreTrainedPolicy):
    """The distillation student: history windows of onboard signals -> the 27 position targets.

    Args:
        config: the student's LeRobot config (its ``input_features`` / ``output_features`` set,
            as ``make_policy`` sets them from the dataset).
        dataset_meta: lerobot's ``LeRobotDatasetMetadata``; when given (and the config has no
            ``pretrained_path``) the normalisation is fitted from every frame of its dataset.
        dataset_stats: lerobot's feature statistics; not used (module docstring).
    """

    config_class = HandroidStudentConfig
    name = POLICY_TYPE

    def __init__(
        self,
        config: HandroidStudentConfig,
        dataset_stats: dict | None = None,
        dataset_meta: Any | None = None,
        **kwargs: object,
    ):
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.student = config.student_config()
        if config.fps is None and dataset_meta is not None:
            config.fps = float(dataset_meta.fps)
        output_dim = int(config.output_features[ACTION].shape[0])
        self.net = StudentNet(self._input_dim(), output_dim, self.student.hidden)
        self.register_buffer("fitted", torch.zeros((), dtype=torch.bool))
        if dataset_meta is not None and not config.pretrained_path:
            self.fit_normalization(Path(dataset_meta.root), float(dataset_meta.fps))
        self.reset()

    def _input_dim(self) -> int:
        """D of :func:`student_input` for the config's features (from an all-zero window)."""
        n, features = self.config.history + 1, self.config.input_features
        window: dict[str, Any] = {}
        for key in self.student.features():
            window[key] = torch.zeros(1, n, *features[key].shape)
        for name in self.student.imus:
            window[imu_key(name)][..., 0] = 1.0  # a unit quaternion
        window[JOINT_COMMANDS + PAD_SUFFIX] = torch.zeros(1, n, dtype=torch.bool)
        window[TIMESTAMP] = torch.zeros(1)
        return int(student_input(self.student, window, self.config.clock_period).shape[1])

    def fit_normalization(self, dataset: Path, fps: float) -> None:
        """Set the network's normalisation from every frame of ``dataset``, as ``handroid train
        distill`` does."""
        from policies.distill.training import dataset_tensors

        x, y, _ = dataset_tensors(dataset, self.student, self.config.clock_period, fps)
        if x.shape[1] != self.net.in_mean.numel() or y.shape[1] != self.net.out_mean.numel():
            raise StudentError(
                f"{dataset}: the student's input / output widths {x.shape[1]} / {y.shape[1]} do not fit "
                f"the network's {self.net.in_mean.numel()} / {self.net.out_mean.numel()}"
            )
        self.net.set_normalization(x.to(self.net.in_mean.device), y.to(self.net.out_mean.device))
        self.fitted.fill_(True)

    def get_optim_params(self) -> dict:
        """The MLP's parameters (the normalisation buffers are not trained)."""
        return self.net.parameters()

    def reset(self) -> None:
        """Clear the live windows (call at an episode's start)."""
        n = self.config.history + 1
        self._windows: dict[str, deque] = {
            key: deque(maxlen=n) for key in self.student.features() if key != JOINT_COMMANDS
        }
        self._sent: deque = deque(maxlen=self.config.history)
        self._step = 0

    def _input(self, window: dict[str, Any]) -> Tensor:
        """:func:`student_input` of a windowed batch (on the CPU), on the network's device."""
        keys = [*self.student.features(), JOINT_COMMANDS + PAD_SUFFIX, TIMESTAMP]
        plain = {k: window[k].detach().cpu() if isinstance(window[k], Tensor) else window[k]
                 for k in keys if k in window}  # fmt: skip
        if self.student.clock:
            if TIMESTAMP not in plain:
                raise StudentError(
                    f"{POLICY_TYPE}: the batch has no {TIMESTAMP!r}; the student's gait clock reads "
                    "each frame's time since its episode began"
                )
            plain[TIMESTAMP] = torch.as_tensor(plain[TIMESTAMP]).reshape(-1)
        return student_input(self.student, plain, self.config.clock_period).to(self.net.in_mean.device)

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict | None]:
        """Training loss: the mean squared error of the normalised targets at the current frame
        (``reduction="none"``: per sample, ``(B,)``)."""
        x = self._input(batch)
        y = batch[ACTION]
        y = (y[:, -1] if y.ndim == 3 else y).to(x.device, torch.float32)
        if self.training and not bool(self.fitted):
            log.warning("%s: no dataset given, normalisation fitted from the first batch", POLICY_TYPE)
            self.net.set_normalization(x, y)
            self.fitted.fill_(True)
        target = (y - self.net.out_mean) / self.net.out_std
        per_sample = ((self.net.normalized(x) - target) ** 2).mean(-1)
        loss = per_sample if reduction == "none" else per_sample.mean()
        return loss, {"loss": float(per_sample.mean().detach())}

    def _is_window(self, batch: dict[str, Any]) -> bool:
        key = self.student.features()[0] if self.student.features() else None
        return key is not None and torch.as_tensor(batch[key]).ndim == 3

    def _live_window(self, batch: dict[str, Any]) -> dict[str, Any]:
        """Append this step's observation to the live windows; the windowed batch they make
        (as :class:`~policies.distill.student.StudentController` keeps them)."""
        n = self.config.history + 1
        window: dict[str, Any] = {}
        for key, frames in self._windows.items():
            value = torch.as_tensor(batch[key], dtype=torch.float32).detach().cpu()
            value = value[None] if value.ndim == 1 else value
            while len(frames) < n - 1:  # before the first frame: the first frame (the loaders clamp)
                frames.append(value)
            frames.append(value)
            window[key] = torch.stack(list(frames), 1)
        rows = next(iter(window.values())).shape[0] if window else 1
        if self.student.previous_targets:
            default = torch.as_tensor(self.student.student_skill.reference, dtype=torch.float32)
            default = default.expand(rows, -1)
            sent = list(self._sent)
            missing = n - 1 - len(sent)  # periods before the episode's first: the default pose
            window[JOINT_COMMANDS] = torch.stack([default] * missing + sent + [default], 1)
            pad = torch.tensor([True] * missing + [False] * (len(sent) + 1))
            window[JOINT_COMMANDS + PAD_SUFFIX] = pad.expand(rows, -1)
        if TIMESTAMP in batch:
            window[TIMESTAMP] = batch[TIMESTAMP]
        elif self.student.clock:
            if self.config.fps is None:
                raise StudentError(
                    f"{POLICY_TYPE}: fps: unknown, so the live clock cannot advance; set --policy.fps "
                    f"or pass {TIMESTAMP!r} (s since the episode began) with each observation"
                )
            window[TIMESTAMP] = torch.full((rows,), self._step / self.config.fps)
        return window

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: object) -> Tensor:
        """The targets ``(B, 1, 27)`` for this step (rad / m; a chunk of one), as
        :meth:`select_action`."""
        return self.select_action(batch)[:, None]

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: object) -> Tensor:
        """The 27 position targets ``(B, 27)`` (rad / m) for this step.

        A windowed batch (``(B, history + 1, dim)`` features, as the dataset gives them) is read
        as it is. A live one (``(B, dim)`` or ``(dim,)``: one step's observation) is appended to
        the policy's own windows, whose previous targets are the targets it returned (the
        default pose before the episode's first step) and whose clock counts steps at ``fps``
        unless the batch carries ``timestamp``; call :meth:`reset` at an episode's start.
        """
        live = not self._is_window(batch)
        window = self._live_window(batch) if live else batch
        out = self.net(self._input(window))
        if live:
            self._sent.append(out.detach().cpu().float())
            self._step += 1
        return out
