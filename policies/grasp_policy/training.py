"""Training the grasp diffusion policy on a Handroid LeRobot dataset.

Batches come from :class:`handroid_data.window_loader.WindowDataset` (``action_offset = 1 -
n_obs``, lerobot's diffusion convention); AdamW with linear warm-up then cosine decay; an EMA
copy of the weights is what gets saved. The output folder holds ``config.json`` +
``model.safetensors`` (EMA weights, loadable by :meth:`GraspPolicyModel.load`), ``loss.json``
(the denoising loss per step, and with ``task_loss_weight`` the auxiliary task cross-entropy),
``loss.png``, and ``checkpoints/last/training_state.pt`` (model, EMA, task head, optimiser,
schedule, step) for ``resume``.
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
from handroid_data.errors import HandroidError
from handroid_data.feature_keys import ACTION, EE_POSE, POINT_CLOUD, STATE
from handroid_data.window_loader import WindowDataset, collate_windows
from policies.grasp_policy.augment import random_turn, resample_cloud, turn_about_base
from policies.grasp_policy.batch_keys import ANCHOR, CLOCK, FLANGE_ACTION, FLANGE_STATE
from policies.grasp_policy.config import GraspPolicyConfig
from policies.grasp_policy.flange_space import ARM_DOF, flange_features, flange_targets
from policies.grasp_policy.model import CONFIG_FILE, GraspPolicyModel
from policies.grasp_policy.normalizer import widened_stats

STATE_FILE = "training_state.pt"


class TrainingError(HandroidError):
    """Raised for training inputs that cannot work (no episodes, mismatched resume)."""


@dataclass(frozen=True)
class TrainSummary:
    steps: int
    seconds: float
    first_loss: float  # mean of the first 50 steps
    final_loss: float  # mean of the last 50 steps
    frames: int
    episodes: int
    out: Path

    def line(self) -> str:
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
    saved = (
        json.loads((Path(init) / CONFIG_FILE).read_text()) if (Path(init) / CONFIG_FILE).is_file() else None
    )
    if saved is None:
        raise TrainingError(
            f"--init: {init}: expected a grasp-policy checkpoint with {CONFIG_FILE}, not found"
        )
    saved.pop("extra", None)
    return GraspPolicyConfig.from_dict({**saved, **overrides})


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
    must have its architecture, see :func:`finetune_config`)."""
    out = Path(out)
    state_path = out / "checkpoints" / "last" / STATE_FILE
    torch.manual_seed(cfg.seed)
    ds = WindowDataset(dataset, cfg.n_obs, cfg.horizon, action_offset=1 - cfg.n_obs)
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
    if cfg.action_space == "flange":
        add_flange_arrays(ds)
    if cfg.uses_anchor:
        add_anchor_array(ds)
    if cfg.clock_frames:
        add_clock_array(ds)
    frames, n_episodes = training_frames(ds, cfg.successful_only)
    model = GraspPolicyModel(cfg)
    if init is not None:
        model.load_state_dict(GraspPolicyModel.load(Path(init)).state_dict())
    else:
        model.normalizer.set_stats(window_stats(model, ds, frames))
    ema = copy.deepcopy(model).requires_grad_(False)
    # the auxiliary task head (task_loss_weight) trains the cloud encoder only; it is not saved
    # with the policy, which reads no task
    task_head = torch.nn.Linear(model.diffusion.cloud_dim, len(ds.tasks)) if cfg.task_loss_weight else None
    params = [*model.parameters(), *(task_head.parameters() if task_head is not None else ())]
    optim = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(optim, lambda s: lr_factor(s, cfg.warmup_steps, cfg.steps))
    step, losses, task_losses, seconds_before = 0, [], [], 0.0
    if resume:
        if not state_path.is_file():
            raise TrainingError(f"--resume: expected {state_path}, not found")
        state = torch.load(state_path, weights_only=False)
        if state["config"] != {**cfg.to_dict(), "steps": state["config"]["steps"]}:
            raise TrainingError(
                f"--resume: {state_path}: expected the same config as this run, found another"
            )
        model.load_state_dict(state["model"])
        ema.load_state_dict(state["ema"])
        if task_head is not None:
            task_head.load_state_dict(state["task_head"])
        optim.load_state_dict(state["optim"])
        sched.load_state_dict(state["sched"])
        step, losses = int(state["step"]), list(state["losses"])
        task_losses = list(state.get("task_losses", []))
        seconds_before = float(state.get("seconds", 0.0))
    generator = torch.Generator().manual_seed(cfg.seed + step)
    sampler = SubsetRandomSampler(frames.tolist(), generator=generator)
    loader = DataLoader(
        ds, batch_size=cfg.batch_size, sampler=sampler, collate_fn=collate_windows, drop_last=True
    )
    if len(loader) == 0:
        raise TrainingError(
            f"{dataset}: expected at least batch_size={cfg.batch_size} frames, got {frames.size}"
        )

    def save_state() -> None:
        state_path.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "config": cfg.to_dict(),
            "model": model.state_dict(),
            "ema": ema.state_dict(),
            "task_head": None if task_head is None else task_head.state_dict(),
            "optim": optim.state_dict(),
            "sched": sched.state_dict(),
            "step": step,
            "losses": losses,
            "task_losses": task_losses,
            "seconds": seconds_before + time.perf_counter() - start,
        }
        with atomic_output(state_path, "wb") as f:
            torch.save(payload, f)
        ema.save(
            out,
            {
                "dataset": str(dataset),
                "trained_steps": step,
                "train_seconds": round(payload["seconds"], 1),
                "episodes": n_episodes,
                "frames": int(frames.size),
                "final_loss": round(float(np.mean(losses[-50:])), 5),
            },
        )
        with atomic_output(out / "loss.json", "w") as f:
            curves = {"loss": losses, **({"task_loss": task_losses} if task_head is not None else {})}
            json.dump({k: [round(v, 6) for v in curve] for k, curve in curves.items()}, f)
        plot_loss(losses, out / "loss.png", f"grasp diffusion policy: {step} steps, {n_episodes} episodes")

    from tqdm import tqdm

    start = time.perf_counter()
    bar = tqdm(total=cfg.steps, initial=step, disable=not progress, desc="train grasp", unit="step")
    model.train()
    while step < cfg.steps:
        for batch in loader:
            batch = random_turn(batch, cfg.turn_augment, generator)
            if cfg.cloud_jitter > 0.0:
                batch = resample_cloud(batch, cfg.cloud_jitter, generator)
            terms = model.batch_loss(batch, generator, task_head)
            loss = terms["denoise"]
            total = loss + cfg.task_loss_weight * terms["task"] if task_head is not None else loss
            optim.zero_grad(set_to_none=True)
            total.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            optim.step()
            sched.step()
            step += 1
            ema_update(ema, model, min(cfg.ema_decay, (1 + step) / (10 + step)))
            losses.append(float(loss.detach()))
            if task_head is not None:
                task_losses.append(float(terms["task"].detach()))
            bar.update(1)
            if step % 20 == 0:
                shown = {"loss": f"{np.mean(losses[-20:]):.4f}", "lr": f"{sched.get_last_lr()[0]:.1e}"}
                if task_head is not None:
                    shown["task"] = f"{np.mean(task_losses[-20:]):.3f}"
                bar.set_postfix(shown)
            if step % cfg.checkpoint_every == 0 and step < cfg.steps:
                save_state()
            timed_out = max_seconds is not None and time.perf_counter() - start > max_seconds
            if step >= cfg.steps or timed_out:
                break
        if max_seconds is not None and time.perf_counter() - start > max_seconds:
            break
    bar.close()
    save_state()
    seconds = time.perf_counter() - start
    assert (out / CONFIG_FILE).is_file()
    return TrainSummary(
        step,
        seconds,
        float(np.mean(losses[:50])),
        float(np.mean(losses[-50:])),
        int(frames.size),
        n_episodes,
        out,
    )
