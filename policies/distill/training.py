"""Behaviour cloning of a student from a distillation dataset, then DAgger rounds.

The dataset (``handroid distill collect``) is a LeRobot dataset whose ``action`` is the
teacher's targets and whose ``meta/handroid_distill.json`` names the teacher. Behaviour
cloning reads it through :class:`~handroid_data.window_loader.WindowDataset` (windows of
``history + 1`` frames, the student's :func:`~policies.distill.student.student_input`) and fits
the student's MLP to the normalised targets (mean squared error, Adam). The last episodes
(``VALIDATION_FRACTION`` of them, at least one) are held out and their loss is reported.

A DAgger round: the student drives ``dagger_episodes`` new randomised episodes, the teacher
labels every state it visits (:func:`policies.distill.rollout.record_rollouts`), the new
recordings are appended to the dataset (``convert(append=True)``: earlier episodes untouched)
and the student trains ``dagger_epochs`` more on the whole dataset.

The output folder: the final student (``student.pt``, ``config.json`` with the training record:
per stage the dataset's episodes and frames, the losses, the rollouts' falls and wall-clock
time), ``bc/`` (the student after behaviour cloning alone, for comparison), ``dagger/round_K/``
(each round's recordings) and ``curve.json`` / ``curve.png`` (loss per epoch).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from handroid_data.atomic_file import atomic_output
from handroid_data.errors import check_output
from handroid_data.feature_keys import ACTION, JOINT_COMMANDS
from handroid_data.window_loader import WindowDataset
from policies.distill.dataset import append_rollouts, dataset_skill, read_distill_meta
from policies.distill.rollout import RolloutSettings, record_rollouts
from policies.distill.student import (
    Student,
    StudentConfig,
    StudentController,
    StudentError,
    StudentNet,
    student_input,
)

VALIDATION_FRACTION = 0.1


@dataclass(frozen=True)
class DaggerSettings:
    """``rounds`` DAgger rounds of ``episodes`` student-driven episodes of ``seconds`` (s), seeds
    from ``seed`` (episodes numbered after the dataset's)."""

    rounds: int = 0
    episodes: int = 20
    seconds: float = 20.0
    seed: int = 0


def dataset_tensors(dataset: Path, cfg: StudentConfig, clock_period: float | None, fps: float):
    """``(inputs (F, D), targets (F, 27), episode index (F,))`` of every frame of ``dataset``."""
    windows = WindowDataset(dataset, n_obs=cfg.history + 1, horizon=1)
    missing = [k for k in (*cfg.features(), ACTION) if k not in windows.features]
    if cfg.previous_targets and JOINT_COMMANDS not in windows.features:
        missing.append(JOINT_COMMANDS)
    if missing:
        raise StudentError(
            f"{dataset}: features {sorted(set(missing))} missing; the student reads {cfg.features()} "
            "and learns the 'action' (a dataset from `handroid distill collect` has them)"
        )
    if abs(windows.fps - fps) > 1e-9:
        raise StudentError(
            f"{dataset}: fps: expected the teacher's control rate {fps:g} Hz, found {windows.fps}"
        )
    xs, ys = [], []
    for start in range(0, len(windows), 8192):
        batch = windows.get_batch(np.arange(start, min(start + 8192, len(windows))))
        xs.append(student_input(cfg, batch, clock_period))
        ys.append(batch[ACTION][:, 0].float())
    return torch.cat(xs), torch.cat(ys), torch.as_tensor(windows.arrays["episode_index"])


def fit(
    net: StudentNet,
    x: torch.Tensor,
    y: torch.Tensor,
    episode: torch.Tensor,
    cfg: StudentConfig,
    epochs: int,
    seed: int,
) -> list[dict]:
    """Train ``net`` ``epochs`` passes on the frames of all but the held-out last episodes;
    return the training and validation loss (normalised MSE) before (``before: True``) and
    after each epoch (the training loss there: the mean over the epoch's batches)."""
    episodes = torch.unique(episode)
    held = (
        episodes[-max(1, int(round(VALIDATION_FRACTION * len(episodes)))) :]
        if len(episodes) > 1
        else episodes[:0]
    )
    val = torch.isin(episode, held)
    xt, yt, xv, yv = x[~val], y[~val], x[val], y[val]
    target = (yt - net.out_mean) / net.out_std
    opt = torch.optim.Adam(net.parameters(), lr=cfg.learning_rate)
    gen = torch.Generator().manual_seed(seed)

    def losses(train_loss: float | None = None) -> dict:
        with torch.no_grad():
            if train_loss is None:
                train_loss = float(torch.nn.functional.mse_loss(net.normalized(xt), target))
            row = {"train_loss": train_loss}
            if len(xv):
                row["validation_loss"] = float(
                    torch.nn.functional.mse_loss(net.normalized(xv), (yv - net.out_mean) / net.out_std)
                )
        return row

    net.eval()
    rows = [{"before": True, **losses()}]
    for _ in range(epochs):
        net.train()
        order = torch.randperm(len(xt), generator=gen)
        total = 0.0
        for i in range(0, len(order), cfg.batch_size):
            idx = order[i : i + cfg.batch_size]
            loss = torch.nn.functional.mse_loss(net.normalized(xt[idx]), target[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        net.eval()
        rows.append(losses(total / max(len(xt), 1)))
    return rows


def check_student_out(out: Path) -> Path:
    """``out`` as a folder a new student can be written to (a named error otherwise)."""
    out = check_output(out, "out", folder=True, error=StudentError)
    if (out / "student.pt").exists():
        raise StudentError(f"out: {out}: holds a student already; expected a new folder")
    return out


def train_distill(
    dataset: Path,
    cfg: StudentConfig,
    out: Path,
    dagger: DaggerSettings = DaggerSettings(),
    teacher_dir: Path | None = None,
    seed: int = 0,
    log=print,
) -> Student:
    """Behaviour cloning on ``dataset``, then ``dagger.rounds`` DAgger rounds; the student is
    written to ``out`` (and after behaviour cloning to ``out/bc``). ``teacher_dir`` overrides
    the teacher the dataset names."""
    dataset, out = Path(dataset), check_student_out(out)
    meta = read_distill_meta(dataset)
    teacher = Path(teacher_dir or meta["teacher"])
    skill, task = dataset_skill(dataset, meta)
    cfg = cfg.resolved(task, skill)
    clock_period = cfg.clock_period or skill.clock_period(task)
    torch.manual_seed(seed)
    record: dict = {"skill": skill.name, "dataset": str(dataset), "teacher": str(teacher), "stages": []}
    curve: list[dict] = []
    started = time.perf_counter()

    def stage(name: str, epochs: int, net: StudentNet | None, rollouts=None) -> StudentNet:
        x, y, episode = dataset_tensors(dataset, cfg, clock_period, task.control_hz)
        if net is None:
            net = StudentNet(x.shape[1], y.shape[1], cfg.hidden)
            net.set_normalization(x, y)
        rows = fit(net, x, y, episode, cfg, epochs, seed + len(record["stages"]))
        curve.extend({"stage": name, "epoch": len(curve), **r} for r in rows)
        entry = {
            "stage": name,
            "episodes": int(len(torch.unique(episode))),
            "frames": len(x),
            "epochs": epochs,
            **rows[-1],
            "wall_seconds": round(time.perf_counter() - started, 1),
        }
        if rollouts is not None:
            entry["rollouts"] = {
                "episodes": len(rollouts.files),
                "falls": int(sum(rollouts.fell)),
                "seconds": round(sum(rollouts.seconds), 1),
            }
        record["stages"].append(entry)
        line = (
            f"{name}: {entry['episodes']} episodes, {entry['frames']} frames, loss {entry['train_loss']:.4f}"
        )
        if "validation_loss" in entry:
            line += f", held-out {entry['validation_loss']:.4f}"
        log(line + (f"; the student's rollouts: {rollouts.line()}" if rollouts is not None else ""))
        return net

    net = stage("bc", cfg.epochs, None)
    student = Student(cfg, net, clock_period, task, record=record)
    student.save(out / "bc", {"stage": "bc"})
    for r in range(dagger.rounds):
        first = int(meta.get("next_episode", 0))
        settings = RolloutSettings(dagger.episodes, dagger.seconds, dagger.seed, first_episode=first)
        rollouts = record_rollouts(
            teacher, out / "dagger" / f"round_{r + 1}", settings, StudentController(student)
        )
        meta = append_rollouts(
            dataset, rollouts, {"kind": "dagger", "driver": "student", "seed": dagger.seed}
        )
        net = stage(f"dagger_{r + 1}", cfg.dagger_epochs, net, rollouts)
        student = Student(cfg, net, clock_period, task, record=record)
    record["wall_seconds"] = round(time.perf_counter() - started, 1)
    student.record = record
    student.save(out, {"stage": "final", "dagger": asdict(dagger)})
    with atomic_output(out / "curve.json", "w") as f:
        json.dump(curve, f)
    from policies.distill.plot import plot_losses

    plot_losses(curve, out / "curve.png")
    return student
