"""PPO training of a batched Handroid task with rsl-rl's ``OnPolicyRunner``.

Any :class:`envs.batch_vec_env.BatchVecEnv` (reference tracking, velocity control, reorientation)
trains here. The output folder holds, and keeps current while training runs:

* ``config.json``: the task configuration, the PPO configuration, the run's inputs and the
  command line that made the run (and, per resume, its command and any task change);
* ``policy.pt``: the actor alone (rsl-rl ``MLPModel`` weights with its observation normaliser,
  its settings and input size; ``torch.load(weights_only=True)`` reads it);
* ``checkpoints/last.pt`` (and ``model_<it>.pt`` every ten ``save_every`` iterations): the
  whole training state (actor, critic, optimiser, iteration, the env's random state) for
  ``resume``;
* ``curve.json`` / ``curve.png``: per iteration the env steps, wall-clock seconds, mean
  reward, episode return and length, fall rate and every reward term.
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from envs.batch_vec_env import BatchVecEnv
from handroid_data.atomic_file import atomic_output
from handroid_data.errors import HandroidError, check_output, read_json

CONFIG_FILE = "config.json"
POLICY_FILE = "policy.pt"
CURVE_FILE = "curve.json"
LAST = "last.pt"


class TrainingError(HandroidError):
    """Raised for training inputs that cannot work (bad sizes, a resume that does not match)."""


class PolicyFolderError(HandroidError):
    """Raised for a policy folder that is missing files or whose files do not fit together."""


@dataclass(frozen=True)
class PPOSettings:
    """rsl-rl PPO settings (sizes chosen for 2 CPU cores).

    ``actor_hidden`` / ``critic_hidden``: MLP widths (ELU); the actor's Gaussian starts at
    ``init_std`` action units (0.25 rad each with the paper's action scale). The rest are
    rsl-rl's PPO arguments.
    """

    num_steps_per_env: int = 24
    actor_hidden: tuple[int, ...] = (256, 128, 64)
    critic_hidden: tuple[int, ...] = (256, 128, 64)
    init_std: float = 0.5
    learning_rate: float = 1e-3
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    entropy_coef: float = 0.005
    desired_kl: float = 0.01
    max_grad_norm: float = 1.0

    def runner_config(self) -> dict:
        """The ``train_cfg`` dict of rsl-rl's ``OnPolicyRunner`` (asymmetric actor-critic:
        the actor reads the ``policy`` group, the critic the ``critic`` group)."""
        return {
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": 10**9,  # saving is ours (see train())
            "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
            "actor": {
                "class_name": "MLPModel",
                "hidden_dims": list(self.actor_hidden),
                "activation": "elu",
                "obs_normalization": True,
                "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.init_std},
            },
            "critic": {
                "class_name": "MLPModel",
                "hidden_dims": list(self.critic_hidden),
                "activation": "elu",
                "obs_normalization": True,
            },
            "algorithm": {
                "class_name": "PPO",
                "learning_rate": self.learning_rate,
                "num_learning_epochs": self.num_learning_epochs,
                "num_mini_batches": self.num_mini_batches,
                "clip_param": self.clip_param,
                "gamma": self.gamma,
                "lam": self.lam,
                "entropy_coef": self.entropy_coef,
                "desired_kl": self.desired_kl,
                "max_grad_norm": self.max_grad_norm,
                "schedule": "adaptive",
            },
        }


@dataclass(frozen=True)
class TrainSettings:
    """One training run: ``iterations`` PPO iterations of ``num_envs`` robots each, on the
    task ``task`` (the env's configuration dataclass, recorded in ``config.json``).
    ``nthread``: simulation threads; ``torch_threads``: threads of the PPO update (0 for
    both: every CPU; on a machine another job shares, 1 for torch avoids its threads spinning
    against the simulation's)."""

    num_envs: int = 256
    iterations: int = 3000
    seed: int = 0
    nthread: int = 0
    save_every: int = 100
    torch_threads: int = 0
    task: Any = None
    ppo: PPOSettings = field(default_factory=PPOSettings)

    def __post_init__(self) -> None:
        for name in ("num_envs", "iterations", "save_every"):
            if getattr(self, name) < 1:
                raise TrainingError(f"training: {name}: expected an integer >= 1, got {getattr(self, name)}")


@dataclass(frozen=True)
class TrainSummary:
    """What a PPO training run did (printed at its end).

    Args:
        iterations: PPO iterations run.
        env_steps: environment steps collected, all envs together.
        seconds: wall-clock duration, s.
        episode_return: mean episode return over the last 20 logged iterations.
        fall_rate: the fraction (0..1) of episodes that ended in a fall, same iterations.
        out: the output folder (the policy file is in it).
    """

    iterations: int
    env_steps: int
    seconds: float
    episode_return: float
    fall_rate: float
    out: Path

    def line(self) -> str:
        """The summary as the one line the training CLI prints at its end."""
        return (
            f"trained {self.iterations} iterations ({self.env_steps / 1e6:.1f} M env steps) in "
            f"{self.seconds / 60:.1f} min: episode return {self.episode_return:.3f}, "
            f"fall rate {self.fall_rate:.1%}; policy in {self.out / POLICY_FILE}"
        )


def saved_task_dict(out: Path) -> dict:
    """The task a run in ``out`` trains now (its ``asdict`` form): its ``config.json``'s, or
    the last resume's."""
    config = json.loads((Path(out) / CONFIG_FILE).read_text())
    tasks = [config["task"]] + [r["task"] for r in config.get("resumed", []) if "task" in r]
    return tasks[-1]


def check_run_folder(out: Path, resume: bool) -> None:
    """A new run needs a folder without one; ``resume`` needs its last checkpoint."""
    check_output(out, "out", folder=True, error=TrainingError)
    last = Path(out) / "checkpoints" / LAST
    if resume and not last.exists():
        raise TrainingError(f"{last}: no checkpoint to resume from (train without --resume first)")
    if not resume and last.exists():
        raise TrainingError(f"{out}: holds a training run already; pass --resume to continue it")


def trained_iterations(out: Path) -> int:
    """How many iterations the run in ``out`` has (its last checkpoint's); 0 without one."""
    last = Path(out) / "checkpoints" / LAST
    if not last.exists():
        return 0
    return int(torch.load(last, map_location="cpu", weights_only=False)["iter"]) + 1


def _write_json(path: Path, payload) -> None:
    with atomic_output(path, "w") as f:
        json.dump(payload, f, indent=None if isinstance(payload, list) else 1)


def _save_policy(runner, out: Path, ppo: PPOSettings) -> None:
    _write_policy(runner.alg.get_policy(), ppo, out)


def _write_policy(actor, ppo: PPOSettings, out: Path) -> None:
    payload = {
        "state_dict": {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()},
        "actor": ppo.runner_config()["actor"],
        "obs_dim": int(actor.obs_dim),
        "num_actions": int(actor.distribution.output_dim),
    }
    with atomic_output(out / POLICY_FILE, "wb") as f:
        torch.save(payload, f)


def build_actor(actor_cfg: dict, obs_dim: int, num_actions: int, state_dict: dict):
    """The rsl-rl actor of ``actor_cfg`` (the runner config's ``actor`` entry) for ``obs_dim``
    observations and ``num_actions`` actions, with ``state_dict`` loaded."""
    from rsl_rl.utils import resolve_class
    from tensordict import TensorDict

    actor_class, cfg = resolve_class(actor_cfg)
    dummy = TensorDict({"policy": torch.zeros(1, obs_dim)}, batch_size=[1])
    actor = actor_class(dummy, {"actor": ["policy"]}, "actor", num_actions, **cfg)
    actor.load_state_dict(state_dict)
    return actor


def load_actor(path: Path) -> torch.nn.Module:
    """The actor saved in ``path`` (a run's ``policy.pt``), in evaluation mode."""
    try:
        saved = torch.load(path, map_location="cpu", weights_only=True)
        actor = build_actor(saved["actor"], saved["obs_dim"], saved["num_actions"], saved["state_dict"])
    except (KeyError, RuntimeError, TypeError, ValueError, EOFError, pickle.UnpicklingError) as exc:
        raise PolicyFolderError(
            f"{path}: not a trained policy's weights ({type(exc).__name__}: {exc})"
        ) from None
    return actor.eval()


def load_policy_folder[T](
    folder: Path, what: str, command: str, read_task: Callable[[Path], T], files: tuple[str, ...] = ()
) -> tuple[torch.nn.Module, T]:
    """The actor and the task of a policy folder (``policy.pt``, ``config.json`` and ``files``);
    a :class:`PolicyFolderError` names a missing file (as ``command`` writes them) or a task
    that ``read_task`` cannot read, calling the folder a ``what`` policy folder."""
    needed = (POLICY_FILE, CONFIG_FILE, *files)
    for name in needed:
        if not (folder / name).is_file():
            listed = ", ".join(needed[:-1]) + f" and {needed[-1]}"
            raise PolicyFolderError(
                f"{folder}: not a {what} policy folder: {name} is missing "
                f"(expected {listed}, as `{command}` writes them)"
            )
    try:
        task = read_task(folder)
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise PolicyFolderError(
            f"{folder / CONFIG_FILE}: field 'task': not a {what} task ({type(exc).__name__}: {exc})"
        ) from None
    return load_actor(folder / POLICY_FILE), task


def run_actor(actor: torch.nn.Module, observation: np.ndarray) -> np.ndarray:
    """The actor's action (the Gaussian's mean) for ``observation`` (B, D) float32, as (B, A)."""
    from tensordict import TensorDict

    obs = TensorDict({"policy": torch.from_numpy(observation)}, batch_size=[len(observation)])
    with torch.inference_mode():
        return actor(obs).numpy().astype(np.float64)


def export_policy(checkpoint: Path, out: Path) -> Path:
    """Write ``out/policy.pt`` from a training checkpoint (``checkpoints/last.pt`` or a
    ``model_<it>.pt``) of the run whose ``config.json`` is in ``checkpoint``'s run folder; with
    ``out`` another folder, the run's config and its other inputs (``*.npz``, e.g. the
    reference) are copied there too, so ``out`` is a policy folder of that iteration, its config
    naming the checkpoint and iteration (``exported_from``)."""
    import shutil

    run = Path(checkpoint).resolve().parent.parent
    raw = json.loads((run / CONFIG_FILE).read_text())
    ppo = PPOSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw["ppo"].items()})
    state = torch.load(checkpoint, map_location="cpu", weights_only=False)
    weights = state["actor_state_dict"]
    obs_dim = int(weights["mlp.0.weight"].shape[1])
    num_actions = int(weights["distribution.std_param"].shape[0])
    actor = build_actor(ppo.runner_config()["actor"], obs_dim, num_actions, weights)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if out.resolve() != run:
        for path in [*run.glob("*.npz")]:
            shutil.copy2(path, out / path.name)
        raw["exported_from"] = {"checkpoint": Path(checkpoint).name, "iteration": int(state["iter"]) + 1}
        _write_json(out / CONFIG_FILE, raw)
    _write_policy(actor, ppo, out)
    return out / POLICY_FILE


def _save_checkpoint(runner, env: BatchVecEnv, path: Path, wall: float) -> None:
    state = runner.alg.save()
    state["iter"] = runner.current_learning_iteration
    state["wall_seconds"] = wall
    state["env_rng"] = env.rng.bit_generator.state
    with atomic_output(path, "wb") as f:
        torch.save(state, f)


def train(
    env: BatchVecEnv,
    out: Path,
    settings: TrainSettings,
    inputs: dict,
    title: str,
    resume: bool = False,
    progress: bool = True,
) -> TrainSummary:
    """Train (or, with ``resume``, continue from ``out/checkpoints/last.pt``) a policy on
    ``env``; see the module docstring for what ``out`` holds. ``inputs``: what else
    ``config.json`` records of a new run (e.g. the reference's path); ``title`` heads the curve.
    A resumed run records in ``config.json`` (``resumed``) its command and, when
    ``settings.task`` differs from the run's task, the task it continues with."""
    from rsl_rl.runners import OnPolicyRunner

    out = Path(out)
    check_run_folder(out, resume)
    torch.manual_seed(settings.seed)
    torch.set_num_threads(settings.torch_threads or max(1, os.cpu_count() or 1))
    runner = OnPolicyRunner(env, settings.ppo.runner_config(), log_dir=None, device="cpu")
    curve: list[dict] = []
    wall0 = 0.0
    task = asdict(settings.task)
    if resume:
        state = torch.load(out / "checkpoints" / LAST, weights_only=False)
        runner.alg.load(state, None, strict=True)
        runner.current_learning_iteration = state["iter"]
        env.rng.bit_generator.state = state["env_rng"]
        wall0 = float(state["wall_seconds"])
        if (out / CURVE_FILE).exists():
            curve = [r for r in json.loads((out / CURVE_FILE).read_text()) if r["iteration"] <= state["iter"]]
        config = json.loads((out / CONFIG_FILE).read_text())
        resumed = {"after_iteration": state["iter"], "command": " ".join(sys.argv)}
        if json.loads(json.dumps(task)) != saved_task_dict(out):
            resumed["task"] = task  # the task from here on
        config.setdefault("resumed", []).append(resumed)
        _write_json(out / CONFIG_FILE, config)
    else:
        out.mkdir(parents=True, exist_ok=True)
        _write_json(
            out / CONFIG_FILE,
            {
                "task": task,
                "ppo": asdict(settings.ppo),
                "num_envs": settings.num_envs,
                "iterations": settings.iterations,
                "seed": settings.seed,
                **inputs,
                "command": " ".join(sys.argv),
            },
        )
    steps_per_iteration = settings.num_envs * settings.ppo.num_steps_per_env
    start = time.perf_counter()
    done_before = 0 if runner.current_learning_iteration is None else runner.current_learning_iteration + 1
    remaining = settings.iterations - done_before
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=settings.iterations, initial=done_before, desc="PPO", unit="it")

    def after_iteration(runner, it: int, loss: dict, stats: dict) -> None:
        wall = wall0 + time.perf_counter() - start
        row = {"iteration": it, "env_steps": (it + 1) * steps_per_iteration, "wall_seconds": wall}
        row.update(env.pop_statistics())
        row.update({f"loss/{k}": float(v) for k, v in loss.items()})
        row["action_std"] = float(runner.alg.get_policy().output_std.detach().mean())
        curve.append({k: float(f"{v:.5g}") if isinstance(v, float) else v for k, v in row.items()})
        if bar is not None:
            bar.update(1)
            bar.set_postfix(
                ret=f"{row.get('episode_return', float('nan')):.2f}", fall=f"{row.get('fall_rate', 0):.2f}"
            )
        if (it + 1) % settings.save_every == 0 or it + 1 == settings.iterations:
            (out / "checkpoints").mkdir(exist_ok=True)
            _save_checkpoint(runner, env, out / "checkpoints" / LAST, wall)
            if (it + 1) % (settings.save_every * 10) == 0:
                _save_checkpoint(runner, env, out / "checkpoints" / f"model_{it + 1}.pt", wall)
            _save_policy(runner, out, settings.ppo)
            _write_json(out / CURVE_FILE, curve)
            from policies.tracking.plot import plot_curve

            plot_curve(curve, out / "curve.png", title=title)

    runner.iteration_callbacks.append(after_iteration)
    if remaining > 0:
        runner.learn(remaining)
    _save_policy(runner, out, settings.ppo)  # also re-exports a finished run resumed with no iterations left
    if bar is not None:
        bar.close()
    tail = [r for r in curve[-20:] if "episode_return" in r]
    return TrainSummary(
        iterations=settings.iterations,
        env_steps=settings.iterations * steps_per_iteration,
        seconds=curve[-1]["wall_seconds"] if curve else 0.0,
        episode_return=float(np.mean([r["episode_return"] for r in tail])) if tail else float("nan"),
        fall_rate=float(np.mean([r["fall_rate"] for r in tail])) if tail else float("nan"),
        out=out,
    )


def task_overrides[T](path: Path, base: T) -> T:
    """``base`` (a task configuration dataclass with ``from_dict``) with the fields a JSON file
    sets, e.g.
    ``{"rewards": {"body_pos": [1.0, 0.01]}, "randomization": {"push_velocity": 0.0}}``;
    unknown keys are named with the file."""
    path = Path(path)
    overrides = read_json(path, "no such task configuration file", PolicyFolderError)
    merged = asdict(base)

    def merge(into: dict, new: dict, where: str) -> None:
        if not isinstance(new, dict):
            raise PolicyFolderError(f"{path}: {where or 'top level'}: expected an object, found {new!r}")
        for key, value in new.items():
            if key not in into:
                raise PolicyFolderError(
                    f"{path}: field {where + key!r}: unknown; expected one of {sorted(into)}"
                )
            if isinstance(into[key], dict):
                merge(into[key], value, f"{where}{key}.")
            else:
                into[key] = value

    merge(merged, overrides, "")
    try:
        return type(base).from_dict(merged)
    except (TypeError, ValueError) as exc:
        raise PolicyFolderError(f"{path}: {exc}") from None
