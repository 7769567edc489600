"""Training the grasp diffusion policy on a Handroid LeRobot dataset.

Batches come from :class:`handroid_data.window_loader.WindowDataset` (``action_offset = 1 -
n_obs``, lerobot's diffusion convention); AdamW with linear warm-up then cosine decay; an EMA
copy of the weights is what gets saved. The output folder holds ``config.json`` +
``model.safetensors`` (EMA weights, loadable by :meth:`GraspPolicyModel.load`), ``loss.json``
(the denoising loss per step, and with ``task_loss_weight`` the auxiliary task cross-entropy),
``loss.png``, and ``checkpoints/last/training_state.pt`` (model, EMA, task head, optimiser,
schedule, step) for ``resume``.

:class:`GraspTrainer` holds one run and keeps its parts apart, as rsl_rl's runner does: building
it checks the dataset and sets up the model (:func:`open_training_dataset`), ``load`` continues a
saved run, ``save`` writes the run at any step, ``learn`` is the loop; :func:`train` is the three
in order (``handroid train grasp``).
"""

from __future__ import annotations

import copy
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, SubsetRandomSampler

from handroid_data.atomic_file import atomic_output
from handroid_data.errors import HandroidError, check_output
from handroid_data.feature_keys import ACTION, EE_POSE, POINT_CLOUD, STATE
from handroid_data.window_loader import WindowDataset, collate_windows
from policies.grasp_policy.augment import pose_estimate_error, random_turn, resample_cloud, turn_about_base
from policies.grasp_policy.batch_keys import ANCHOR, CLOCK, FLANGE_ACTION, FLANGE_STATE
from policies.grasp_policy.config import GraspPolicyConfig
from policies.grasp_policy.flange_space import ARM_DOF, flange_features, flange_targets
from policies.grasp_policy.model import CONFIG_FILE, CheckpointError, GraspPolicyModel, read_config
from policies.grasp_policy.normalizer import widened_stats

STATE_FILE = "training_state.pt"


class TrainingError(HandroidError):
    """Raised for training inputs that cannot work (no episodes, mismatched resume)."""


@dataclass(frozen=True)
class TrainSummary:
    """What a :meth:`GraspTrainer.learn` call did; :meth:`line` is the CLI's one-line summary."""

    steps: int
    seconds: float
    first_loss: float  # mean of the first 50 steps
    final_loss: float  # mean of the last 50 steps
    frames: int
    episodes: int
    out: Path

    def line(self) -> str:
        """The summary as the CLI's one line: steps, seconds, frames and episodes, first and final
        loss, and the output folder."""
        return (
            f"trained {self.steps} steps in {self.seconds:.0f} s on {self.frames} frames of {self.episodes} "
            f"episodes: loss {self.first_loss:.4f} -> {self.final_loss:.4f}; wrote {self.out}"
        )


def training_frames(ds: WindowDataset, successful_only: bool) -> tuple[np.ndarray, int]:
    """Frame indices to train on and the number of episodes they come from."""
    episodes = ds.arrays["episode_index"]
    keep = np.unique(episodes)
    if successful_only:
        from handroid_data.convert import read_sidecar

        rows = read_sidecar(ds.root)
        labelled = {int(r["episode_index"]) for r in rows if r.get("success")}
        keep = np.array(sorted(labelled & set(keep.tolist())), np.int64)
        if keep.size == 0:
            raise TrainingError(
                f"{ds.root / 'meta' / 'handroid_episodes.jsonl'}: field 'success': expected some episodes "
                "labelled true with successful_only, found none"
            )
    return np.flatnonzero(np.isin(episodes, keep)), int(keep.size)


def add_flange_arrays(ds: WindowDataset) -> None:
    """Serve the flange-space inputs the model needs (:mod:`policies.grasp_policy.flange_space`):
    the measured flange pose of every frame (from ``observation.ee_pose``) and the flange pose
    its arm joint targets command (forward kinematics of ``action``)."""
    if EE_POSE not in ds.arrays:
        raise TrainingError(
            f"{ds.root / 'meta' / 'info.json'}: feature {EE_POSE!r}: expected the flange pose (7,) "
            "for action_space 'flange', not found"
        )
    ds.add_array(FLANGE_STATE, flange_features(ds.arrays[EE_POSE]).astype(np.float32), STATE)
    arm = np.asarray(ds.arrays[ACTION])[:, :ARM_DOF]
    ds.add_array(FLANGE_ACTION, flange_targets(arm).astype(np.float32), ACTION)


def add_anchor_array(ds: WindowDataset) -> None:
    """Serve the anchor of ``flange_frame`` "start": for every frame the centre (m, base frame)
    of its episode's first point cloud."""
    starts = np.asarray(ds.episode_start)
    first = np.unique(starts)
    centres = np.stack([np.asarray(ds.arrays[POINT_CLOUD][i], np.float64).mean(axis=0) for i in first])
    ds.add_array(ANCHOR, centres[np.searchsorted(first, starts)].astype(np.float32), "frame_index")


def add_clock_array(ds: WindowDataset) -> None:
    """Serve the clock input (``clock_frames``): each frame's ``frame_index`` (control steps
    since its episode's start), windowed like the state."""
    ds.add_array(CLOCK, np.asarray(ds.arrays["frame_index"], np.float32)[:, None], STATE)


@torch.no_grad()
def window_stats(model: GraspPolicyModel, ds: WindowDataset, frames: np.ndarray) -> dict:
    """Min / max of the network's raw inputs and targets (:meth:`GraspPolicyModel.network_state`,
    :meth:`~GraspPolicyModel.network_action`) over the windows of the training ``frames``, every
    window offset included, also turned by the extreme and half augmentation angles
    (``turn_augment``), in the radial frame with ``radial_frame``, widened to ``min_range``."""
    lo: dict[str, torch.Tensor] = {}
    hi: dict[str, torch.Tensor] = {}
    a = model.cfg.turn_augment
    angles = (0.0, -a, -a / 2, a / 2, a) if a > 0.0 else (0.0,)
    for i in range(0, frames.size, 1024):
        batch = ds.get_batch(frames[i : i + 1024])
        for angle in angles:
            turned = turn_about_base(batch, torch.full((len(batch[STATE]),), angle)) if angle else batch
            turned = model.radial(turned)
            origin = model.origin(turned[POINT_CLOUD][:, -1].float().mean(dim=1), turned.get(ANCHOR))
            values = {
                STATE: model.network_state(
                    turned[STATE], origin, turned.get(FLANGE_STATE), turned.get(CLOCK)
                ),
                ACTION: model.network_action(turned[ACTION], origin, turned.get(FLANGE_ACTION)),
            }
            for key, v in values.items():
                v = v.reshape(-1, v.shape[-1])
                lo[key] = torch.minimum(lo[key], v.amin(0)) if key in lo else v.amin(0)
                hi[key] = torch.maximum(hi[key], v.amax(0)) if key in hi else v.amax(0)
    stats = {k: {"min": lo[k].numpy(), "max": hi[k].numpy()} for k in lo}
    return widened_stats(stats, model.cfg.min_range)


def lr_factor(step: int, warmup: int, total: int) -> float:
    """Linear warm-up over ``warmup`` steps, then cosine decay to zero at ``total``."""
    if step < warmup:
        return (step + 1) / warmup
    progress = (step - warmup) / max(1, total - warmup)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


@torch.no_grad()
def ema_update(ema: torch.nn.Module, model: torch.nn.Module, decay: float) -> None:
    """Move ``ema``'s weights toward ``model``'s: ``ema = decay * ema + (1 - decay) * model``.

    Args:
        ema: the exponential moving average of the model, updated in place.
        model: the model being trained (same architecture).
        decay: the EMA decay per step, in [0, 1].
    """
    for e, p in zip(ema.parameters(), model.parameters(), strict=True):
        e.lerp_(p.detach(), 1.0 - decay)


def plot_loss(losses: list[float], path: Path, title: str) -> None:
    """Per-step loss (light) and its 50-step running mean, log scale, as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    y = np.asarray(losses)
    fig, ax = plt.subplots(figsize=(6, 3.4))
    ax.plot(y, color="tab:blue", alpha=0.25, lw=0.8, label="step")
    if len(y) >= 50:
        ax.plot(
            np.arange(49, len(y)),
            np.convolve(y, np.ones(50) / 50, "valid"),
            color="tab:blue",
            label="mean 50",
        )
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("denoising MSE (normalised)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_output(path, "wb") as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def finetune_config(init: Path, **overrides: Any) -> GraspPolicyConfig:
    """The config of the checkpoint folder ``init`` with training ``overrides`` (steps, lr, ...)."""
    if not (Path(init) / CONFIG_FILE).is_file():
        raise TrainingError(f"init: {init}: expected a grasp-policy checkpoint with {CONFIG_FILE}, not found")
    try:
        saved = read_config(init)
    except CheckpointError as exc:
        raise TrainingError(f"init: {exc}") from None
    saved.pop("extra", None)
    return GraspPolicyConfig.from_dict({**saved, **overrides})


def check_features(ds: WindowDataset, cfg: GraspPolicyConfig, dataset: Path) -> None:
    """Raise :class:`TrainingError` unless the dataset's features have the shapes ``cfg`` models.

    Args:
        ds: the opened dataset.
        cfg: the configuration to train (``state_dim``, ``action_dim``, ``n_points``).
        dataset: the dataset folder, named in the message.
    """
    for key, dim in ((STATE, cfg.state_dim), (ACTION, cfg.action_dim)):
        shape = tuple(ds.features.get(key, {}).get("shape", ()))
        if shape != (dim,):
            raise TrainingError(
                f"{dataset}/meta/info.json: feature {key!r}: expected shape ({dim},), got {shape}"
            )
    if tuple(ds.features.get(POINT_CLOUD, {}).get("shape", ())) != (cfg.n_points, 3):
        raise TrainingError(
            f"{dataset}/meta/info.json: feature {POINT_CLOUD!r}: expected shape ({cfg.n_points}, 3)"
        )


def open_training_dataset(cfg: GraspPolicyConfig, dataset: Path) -> WindowDataset:
    """The dataset at ``dataset`` as ``cfg``'s training windows, its features checked
    (:func:`check_features`) and the derived inputs ``cfg`` asks for added (flange poses, the
    anchor, the clock)."""
    ds = WindowDataset(dataset, cfg.n_obs, cfg.horizon, action_offset=1 - cfg.n_obs)
    check_features(ds, cfg, dataset)
    if cfg.action_space == "flange":
        add_flange_arrays(ds)
    if cfg.uses_anchor:
        add_anchor_array(ds)
    if cfg.clock_frames:
        add_clock_array(ds)
    return ds


class GraspTrainer:
    """One training run of the grasp policy, with learning, saving and loading kept apart (as
    rsl_rl's ``OnPolicyRunner`` keeps ``learn`` / ``save`` / ``load``).

    Building it opens and checks the dataset, picks the training frames and builds the model
    (its normaliser statistics from the training windows, or weights and statistics from
    ``init``), its EMA copy, the auxiliary task head (``task_loss_weight``), the optimiser and
    the schedule, at step 0. :meth:`load` continues a saved run, :meth:`save` writes the run as
    it stands (at any step, the first included), :meth:`learn` trains up to ``cfg.steps``.

    Args:
        cfg: the configuration to train.
        dataset: a Handroid LeRobot dataset folder (``docs/dataset_format.md``).
        out: the output folder (:mod:`policies.grasp_policy.training`, top).
        init: a checkpoint folder to fine-tune; ``cfg`` must have its architecture
            (:func:`finetune_config`).

    Raises:
        TrainingError: the dataset's features do not fit ``cfg``, no episode is left to train
            on, or fewer frames than one batch.
    """

    def __init__(self, cfg: GraspPolicyConfig, dataset: Path, out: Path, init: Path | None = None) -> None:
        self.cfg, self.dataset, self.out = cfg, Path(dataset), Path(out)
        torch.manual_seed(cfg.seed)
        self.ds = open_training_dataset(cfg, self.dataset)
        self.frames, self.n_episodes = training_frames(self.ds, cfg.successful_only)
        if self.frames.size < cfg.batch_size:  # the loader drops the last, incomplete batch
            raise TrainingError(
                f"{self.dataset}: expected at least batch_size={cfg.batch_size} frames, "
                f"got {self.frames.size}"
            )
        self.model = GraspPolicyModel(cfg)
        if init is not None:
            self.model.load_state_dict(GraspPolicyModel.load(Path(init)).state_dict())
        else:
            self.model.normalizer.set_stats(window_stats(self.model, self.ds, self.frames))
        self.ema = copy.deepcopy(self.model).requires_grad_(False)
        # the auxiliary task head (task_loss_weight) trains the cloud encoder only; it is not saved
        # with the policy, which reads no task
        self.task_head = (
            torch.nn.Linear(self.model.diffusion.cloud_dim, len(self.ds.tasks))
            if cfg.task_loss_weight
            else None
        )
        self.params = [
            *self.model.parameters(),
            *(self.task_head.parameters() if self.task_head is not None else ()),
        ]
        self.optim = torch.optim.AdamW(self.params, lr=cfg.lr, weight_decay=cfg.weight_decay)
        self.sched = torch.optim.lr_scheduler.LambdaLR(
            self.optim, lambda s: lr_factor(s, cfg.warmup_steps, cfg.steps)
        )
        self.step = 0
        self.losses: list[float] = []
        self.task_losses: list[float] = []
        self._seconds_before = 0.0  # training time of the runs this one continues (s)
        self._learn_start: float | None = None  # perf_counter at the start of learn()

    @property
    def state_path(self) -> Path:
        """Where :meth:`save` writes the training state (``out/checkpoints/last``)."""
        return self.out / "checkpoints" / "last" / STATE_FILE

    def seconds(self) -> float:
        """Training time so far (s), the runs this one continues included."""
        running = 0.0 if self._learn_start is None else time.perf_counter() - self._learn_start
        return self._seconds_before + running

    def load(self, path: Path | None = None) -> None:
        """Continue the run saved at ``path`` (default :attr:`state_path`): weights, EMA, task
        head, optimiser, schedule, step, loss history and time.

        Raises:
            TrainingError: no training state there, or one saved with another configuration
                (any field but ``steps``).
        """
        path = self.state_path if path is None else Path(path)
        if not path.is_file():
            raise TrainingError(f"resume: expected {path}, not found")
        state = torch.load(path, weights_only=False)
        if state["config"] != {**self.cfg.to_dict(), "steps": state["config"]["steps"]}:
            raise TrainingError(f"resume: {path}: expected the same config as this run, found another")
        self.model.load_state_dict(state["model"])
        self.ema.load_state_dict(state["ema"])
        if self.task_head is not None:
            self.task_head.load_state_dict(state["task_head"])
        self.optim.load_state_dict(state["optim"])
        self.sched.load_state_dict(state["sched"])
        self.step, self.losses = int(state["step"]), list(state["losses"])
        self.task_losses = list(state.get("task_losses", []))
        self._seconds_before = float(state.get("seconds", 0.0))

    def save(self) -> None:
        """Write the run as it stands into ``out``: the training state (:attr:`state_path`), the
        EMA checkpoint (``config.json`` + ``model.safetensors``), ``loss.json`` and ``loss.png``,
        each file atomically. Before the first step the loss entries are empty (``final_loss``
        null)."""
        self.state_path.parent.mkdir(parents=True, exist_ok=True)
        seconds = self.seconds()
        payload = {
            "config": self.cfg.to_dict(),
            "model": self.model.state_dict(),
            "ema": self.ema.state_dict(),
            "task_head": None if self.task_head is None else self.task_head.state_dict(),
            "optim": self.optim.state_dict(),
            "sched": self.sched.state_dict(),
            "step": self.step,
            "losses": self.losses,
            "task_losses": self.task_losses,
            "seconds": seconds,
        }
        with atomic_output(self.state_path, "wb") as f:
            torch.save(payload, f)
        final_loss = round(float(np.mean(self.losses[-50:])), 5) if self.losses else None
        self.ema.save(
            self.out,
            {
                "dataset": str(self.dataset),
                "trained_steps": self.step,
                "train_seconds": round(seconds, 1),
                "episodes": self.n_episodes,
                "frames": int(self.frames.size),
                "final_loss": final_loss,
            },
        )
        with atomic_output(self.out / "loss.json", "w") as f:
            curves = {
                "loss": self.losses,
                **({"task_loss": self.task_losses} if self.task_head is not None else {}),
            }
            json.dump({k: [round(v, 6) for v in curve] for k, curve in curves.items()}, f)
        title = f"grasp diffusion policy: {self.step} steps, {self.n_episodes} episodes"
        plot_loss(self.losses, self.out / "loss.png", title)

    def _train_step(self, batch: dict[str, Any], generator: torch.Generator) -> None:
        """One optimiser step on ``batch`` (augmented first), the EMA update and the loss log."""
        cfg = self.cfg
        batch = random_turn(batch, cfg.turn_augment, generator)
        if cfg.cloud_jitter > 0.0:
            batch = resample_cloud(batch, cfg.cloud_jitter, generator)
        batch = pose_estimate_error(
            batch, 1e-3 * cfg.pose_error_mm, math.radians(cfg.pose_error_deg), generator
        )
        terms = self.model.batch_loss(batch, generator, self.task_head)
        loss = terms["denoise"]
        total = loss + cfg.task_loss_weight * terms["task"] if self.task_head is not None else loss
        self.optim.zero_grad(set_to_none=True)
        total.backward()
        torch.nn.utils.clip_grad_norm_(self.params, 1.0)
        self.optim.step()
        self.sched.step()
        self.step += 1
        ema_update(self.ema, self.model, min(cfg.ema_decay, (1 + self.step) / (10 + self.step)))
        self.losses.append(float(loss.detach()))
        if self.task_head is not None:
            self.task_losses.append(float(terms["task"].detach()))

    def learn(self, progress: bool = True, max_seconds: float | None = None) -> TrainSummary:
        """Train from the current step to ``cfg.steps``, saving every ``checkpoint_every`` steps
        and at the end.

        Args:
            progress: show a progress bar (tqdm).
            max_seconds: stop after this much training time of this call (s) and save what
                there is; the schedule still assumes ``cfg.steps``. ``None``: no limit.

        Returns:
            The run's summary (the time is this call's).
        """
        from tqdm import tqdm

        cfg = self.cfg
        generator = torch.Generator().manual_seed(cfg.seed + self.step)
        sampler = SubsetRandomSampler(self.frames.tolist(), generator=generator)
        loader = DataLoader(
            self.ds, batch_size=cfg.batch_size, sampler=sampler, collate_fn=collate_windows, drop_last=True
        )
        self._learn_start = start = time.perf_counter()
        bar = tqdm(total=cfg.steps, initial=self.step, disable=not progress, desc="train grasp", unit="step")
        self.model.train()

        def timed_out() -> bool:
            return max_seconds is not None and time.perf_counter() - start > max_seconds

        while self.step < cfg.steps:
            for batch in loader:
                self._train_step(batch, generator)
                bar.update(1)
                if self.step % 20 == 0:
                    shown = {
                        "loss": f"{np.mean(self.losses[-20:]):.4f}",
                        "lr": f"{self.sched.get_last_lr()[0]:.1e}",
                    }
                    if self.task_head is not None:
                        shown["task"] = f"{np.mean(self.task_losses[-20:]):.3f}"
                    bar.set_postfix(shown)
                if self.step % cfg.checkpoint_every == 0 and self.step < cfg.steps:
                    self.save()
                if self.step >= cfg.steps or timed_out():
                    break
            if timed_out():
                break
        bar.close()
        self.save()
        self._seconds_before, self._learn_start = self.seconds(), None  # the run's time, banked
        return TrainSummary(
            self.step,
            time.perf_counter() - start,
            float(np.mean(self.losses[:50])),
            float(np.mean(self.losses[-50:])),
            int(self.frames.size),
            self.n_episodes,
            self.out,
        )


def train(
    cfg: GraspPolicyConfig,
    dataset: Path,
    out: Path,
    resume: bool = False,
    progress: bool = True,
    max_seconds: float | None = None,
    init: Path | None = None,
) -> TrainSummary:
    """Train ``cfg.steps`` steps on the dataset at ``dataset``; write the results into ``out``.

    ``resume`` continues from ``out/checkpoints/last`` (same config required); ``max_seconds``
    stops early (the schedule still assumes ``cfg.steps``) and saves what there is. ``init`` is a
    checkpoint folder to fine-tune: its weights and normaliser statistics are the start (``cfg``
    must have its architecture, see :func:`finetune_config`). :class:`GraspTrainer` does the
    work: build, :meth:`~GraspTrainer.load` with ``resume``, :meth:`~GraspTrainer.learn`."""
    if max_seconds is not None and not max_seconds > 0:
        raise TrainingError(f"max_seconds: expected a positive duration (s), got {max_seconds}")
    check_output(out, "out", folder=True, error=TrainingError)
    trainer = GraspTrainer(cfg, dataset, out, init=init)
    if resume:
        trainer.load()
    return trainer.learn(progress=progress, max_seconds=max_seconds)
