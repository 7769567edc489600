"""Speed of the batched tracking env against raw physics of the same robots, and of PPO.

In one process, interleaved over ``--repeats``, for N robots tracking the default walk:

* ``env``: ``TrackingEnv.step`` with the policy in the loop (a freshly initialised rsl-rl
  actor's forward pass every step): physics in C threads + observations, rewards,
  terminations and resets as arrays, and the network;
* ``batch_raw``: ``mujoco.batch.Batch.step`` of the same N robots on the same threads, from the
  same states, with the targets the env sent (recorded), and nothing else: the physics alone;
* ``mj_step_raw``: a Python loop of ``mj_step`` over N ``MjData`` (one thread), same states and
  targets: what a per-environment loop costs;
* ``ppo``: whole PPO iterations (rollout of 24 steps per robot + update) per second.

Rates are env steps (control periods of one robot) per second, medians; ``env_cost`` =
batch_raw / env (the issue's goal: <= 1.5).

    .venv/bin/python benchmarks/rl_env.py [--envs 256] [--steps 40] [--repeats 5] [--ppo-iterations 3]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import torch

from envs.scenes import load_model
from envs.tracking_env import TrackingEnv
from policies.gait.gait_ik import reference_from_plan
from policies.gait.planner import plan_gait
from policies.rl_training import PPOSettings, TrainSettings
from policies.tracking.training import train

RESULTS = Path(__file__).resolve().parent / "results"


def _actor(env: TrackingEnv):
    from rsl_rl.runners import OnPolicyRunner

    runner = OnPolicyRunner(env, PPOSettings().runner_config(), log_dir=None, device="cpu")
    return runner.alg.get_policy()


def measure(env: TrackingEnv, actor, steps: int) -> dict[str, float]:
    """One repeat of the three step rates from the env's current state."""
    sim = env.sim
    start_qpos, start_qvel = sim.qpos.copy(), sim.qvel.copy()
    start_ctrl = sim.ctrl.copy()
    sent = []
    obs = env.get_observations()
    t = time.perf_counter()
    for _ in range(steps):
        with torch.inference_mode():
            action = actor(obs)
        obs, _, _, _ = env.step(action)
        sent.append(env.targets.copy())
    env_rate = env.num_envs * steps / (time.perf_counter() - t)

    ids = np.arange(env.num_envs)
    sim.set_state(ids, start_qpos, start_qvel, start_ctrl)
    t = time.perf_counter()
    for targets in sent:
        sim.ctrl[:] = targets
        sim.batch.step(nstep=sim.substeps)
    batch_rate = env.num_envs * steps / (time.perf_counter() - t)

    model = sim.model
    datas = []
    for i in range(env.num_envs):
        d = mujoco.MjData(model)
        d.qpos[:], d.qvel[:] = start_qpos[i], start_qvel[i]
        datas.append(d)
    t = time.perf_counter()
    for targets in sent:
        for i, d in enumerate(datas):
            d.ctrl[:] = targets[i]
            mujoco.mj_step(model, d, nstep=sim.substeps)
    loop_rate = env.num_envs * steps / (time.perf_counter() - t)
    return {"env": env_rate, "batch_raw": batch_rate, "mj_step_raw": loop_rate}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=256)
    parser.add_argument("--steps", type=int, default=40, help="control steps per measurement")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--ppo-iterations", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(2)
    model = load_model("humanoid")
    reference = reference_from_plan(model, plan_gait(model))[0]
    env = TrackingEnv(reference, args.envs, seed=0)
    actor = _actor(env)
    runs: dict[str, list[float]] = {"env": [], "batch_raw": [], "mj_step_raw": []}
    for _ in range(args.repeats):
        for key, value in measure(env, actor, args.steps).items():
            runs[key].append(value)
    medians = {k: statistics.median(v) for k, v in runs.items()}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ref.npz"
        reference.save(path)
        t = time.perf_counter()
        train(
            path,
            Path(tmp) / "run",
            TrainSettings(num_envs=args.envs, iterations=args.ppo_iterations),
            progress=False,
        )
        ppo_seconds = (time.perf_counter() - t) / args.ppo_iterations
    result = {
        "benchmark": "rl_env",
        "machine": platform.machine(),
        "mujoco": mujoco.__version__,
        "envs": args.envs,
        "threads": env.sim.batch.nthread,
        "steps": args.steps,
        "repeats": args.repeats,
        "env_steps_per_s": medians,
        "env_cost": medians["batch_raw"] / medians["env"],
        "batch_speedup_over_loop": medians["batch_raw"] / medians["mj_step_raw"],
        "ppo_iteration_s": ppo_seconds,
        "ppo_env_steps_per_s": args.envs * PPOSettings().num_steps_per_env / ppo_seconds,
        "runs": runs,
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "rl_env.json").write_text(json.dumps(result, indent=2))
    print(
        f"{args.envs} robots: env {medians['env']:.0f} env-steps/s with the policy, raw batch "
        f"{medians['batch_raw']:.0f}, mj_step loop {medians['mj_step_raw']:.0f} -> env cost "
        f"{result['env_cost']:.2f}x raw physics; PPO {1 / ppo_seconds:.2f} it/s "
        f"({result['ppo_env_steps_per_s']:.0f} env-steps/s incl. updates)"
    )


if __name__ == "__main__":
    main()
