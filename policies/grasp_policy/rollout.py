"""Rolling a trained grasp policy out in ``Handroid/Grasp-v0``, one episode or many in parallel.

:func:`rollout_policy` runs one episode at the placement ``(stage, seed, trial)`` of
:func:`envs.grasp_task.placement` (the same placements the scripted harness uses), so its
numbers sit in the same table. :func:`evaluate_policy` runs ``trials`` per object in spawned
worker processes, each loading the checkpoint once and using one torch thread.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from policies.grasp_policy.controller import GraspController, load_controller


def rollout_policy(
    controller: GraspController, key: str, stage: str, seed: int, trial: int, max_seconds: float = 12.0
) -> tuple[bool, float]:
    """One episode of object ``key`` at trial ``trial`` of ``stage`` ("collect" / "eval") under
    ``seed``; returns (success, maximum lift above rest in m). The controller is reset first."""
    from envs.grasp_env import GraspEnv

    env = GraspEnv(objects=[key], max_seconds=max_seconds, stage=stage)
    obs, _ = env.reset(options={"object": key, "trial": trial, "seed": seed})
    controller.reset()
    success, lift = False, 0.0
    while True:
        obs, _, terminated, truncated, info = env.step(controller.act(obs))
        success, lift = bool(info["success"]), float(info["max_lift"])
        if terminated or truncated:
            return success, lift


_WORKER: dict[str, GraspController] = {}


def _init_worker(path: str, mode: str, seed: int) -> None:
    import torch

    torch.set_num_threads(1)
    _WORKER["controller"] = load_controller(path, mode, seed)


def _run(job: tuple[str, str, int, int, float]) -> tuple[str, int, bool, float]:
    key, stage, seed, trial, max_seconds = job
    success, lift = rollout_policy(_WORKER["controller"], key, stage, seed, trial, max_seconds)
    return key, trial, success, lift


def evaluate_policy(
    path: str | Path,
    mode: str,
    objects: list[str],
    trials: int,
    seed: int = 0,
    workers: int = 2,
    stage: str = "eval",
    max_seconds: float = 12.0,
) -> dict[str, list[tuple[bool, float]]]:
    """``{object: [(success, max_lift m), ...]}`` over ``trials`` trials per object."""
    jobs = [(k, stage, seed, t, max_seconds) for k in objects for t in range(trials)]
    out: dict[str, list[tuple[bool, float]]] = {k: [] for k in objects}
    if workers <= 1:
        _init_worker(str(path), mode, seed)
        results = map(_run, jobs)
        for key, _, success, lift in results:
            out[key].append((success, lift))
        return out
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, context, _init_worker, (str(path), mode, seed)) as pool:
        for key, _, success, lift in pool.map(_run, jobs):
            out[key].append((success, lift))
    return out


def success_counts(results: dict[str, list[tuple[bool, float]]]) -> dict[str, tuple[int, int]]:
    """``{object: (successes, trials)}``, the layout of ``policies.grasp_eval.EvalResult``."""
    return {k: (int(np.sum([s for s, _ in v])), len(v)) for k, v in results.items()}
