"""What makes a velocity teacher fall: falls in the batched training env with parts of the
randomisation switched off.

For each ``NAME=DIR`` teacher folder, its actor (the Gaussian's mean, no action noise) drives
``--envs`` robots of :class:`envs.velocity_env.VelocityEnv` for ``--steps`` control periods
(0.02 s; commands drawn and redrawn from the paper's ranges, ``VelocityCommands()``, whatever
the policy was trained with; episodes of 20 s reset as they end) under four randomisations,
each from the issue's ``Randomization()`` (the same for every policy):

* ``full``: physics, latency and pushes;
* ``no_pushes``: physics and latency, no pushes;
* ``pushes_only``: nominal physics, no latency, pushes;
* ``none``: nominal physics, no latency, no pushes.

A fall is an episode ended by the 70° tilt termination (not a time-out). The env seed
``--seed`` (default 12345) is disjoint from training's (0). Writes
``benchmarks/results/velocity_falls.json`` (stem ``--summary``): per policy and randomisation
the falls, the episodes that ended, and the mean |command| (vx, vy m/s, yaw rate rad/s) at
the falls.

    .venv/bin/python benchmarks/velocity_falls.py teacher=assets/policies/velocity
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from envs.randomization import Randomization
from envs.velocity_env import VelocityEnv
from envs.velocity_task import VelocityCommands
from policies.velocity.policy import VelocityPolicy

RESULTS = Path(__file__).resolve().parent / "results"


def variants() -> dict[str, Randomization]:
    """The four randomisations (module docstring)."""
    full, none = Randomization(), Randomization.none()
    return {
        "full": full,
        "no_pushes": dataclasses.replace(full, push_velocity=0.0),
        "pushes_only": dataclasses.replace(none, push_velocity=full.push_velocity),
        "none": none,
    }


def count_falls(
    policy: VelocityPolicy, randomization: Randomization, envs: int, steps: int, seed: int
) -> dict:
    """Falls of ``policy`` over ``steps`` control periods of ``envs`` robots."""
    task = dataclasses.replace(policy.task, commands=VelocityCommands(), randomization=randomization)
    env = VelocityEnv(envs, task, seed=seed)
    obs = env.get_observations()
    falls, ended, at_falls = 0, 0, []
    for _ in range(steps):
        command = env.command.copy()
        action = torch.from_numpy(policy(obs["policy"].numpy()))
        obs, _, done, extras = env.step(action)
        done = done.numpy().astype(bool)
        fell = done & ~extras["time_outs"].numpy().astype(bool)
        falls += int(fell.sum())
        ended += int(done.sum())
        at_falls.extend(np.abs(command[fell]).tolist())
    return {
        "falls": falls,
        "episodes_ended": ended,
        "mean_abs_command_at_falls": np.mean(at_falls, axis=0).tolist() if at_falls else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("policies", nargs="+", help="NAME=DIR of velocity teachers")
    parser.add_argument("--envs", type=int, default=256)
    parser.add_argument("--steps", type=int, default=1000, help="control periods (0.02 s)")
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--summary", default="velocity_falls", help="summary file stem in benchmarks/results")
    args = parser.parse_args()
    torch.set_num_threads(1)
    summary: dict = {"settings": {k: v for k, v in vars(args).items() if k != "policies"}, "policies": {}}
    for spec in args.policies:
        name, _, folder = spec.partition("=")
        policy = VelocityPolicy.load(folder)
        summary["policies"][name] = {"folder": folder}
        for label, randomization in variants().items():
            started = time.perf_counter()
            entry = count_falls(policy, randomization, args.envs, args.steps, args.seed)
            entry["wall_seconds"] = round(time.perf_counter() - started, 1)
            summary["policies"][name][label] = entry
            print(f"{name} {label}: {entry['falls']} falls in {entry['episodes_ended']} episodes", flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.summary}.json").write_text(json.dumps(summary, indent=1))
    print(f"wrote {RESULTS / args.summary}.json")


if __name__ == "__main__":
    main()
