"""The grasp diffusion policy's figures: inference per chunk, training time and loss, success.

* Inference: milliseconds per action chunk on one CPU thread, DDIM with 10 steps, batch 1,
  for this policy (PointNet++ and PointNet encoders, flange action space; eager and as the
  deployment controller runs it, U-Net traced; the joint action space for comparison; and the
  flange space's IK, once per control step, not per chunk) and, in the same run and
  interleaved, lerobot's ``DiffusionPolicy`` with its default config (512-1024-2048 U-Net,
  horizon 64) and with 128-256-512, fed the same input sizes: the 34-D state and the 512 x 3
  cloud flattened into ``observation.environment_state`` (1,536-D). Medians over ``--repeats`` calls.
* Training: steps, seconds, first / final loss of the checkpoint in ``--checkpoint`` (its
  ``config.json`` and ``loss.json``, as written by ``handroid train grasp``); the loss curve is
  copied to ``results/grasp_policy_loss.png``. A folder without the training logs (the shipped
  ``assets/policies/grasp_diffusion`` keeps only ``config.json``, the weights and ``loss.png``)
  gives what its ``config.json`` records, and ``skipped`` names what could not be measured.
* Success: with ``--evaluate-trials N``, both deployment modes of ``--checkpoint`` are run on N
  held-out poses per object (:func:`policies.grasp_policy.rollout.evaluate_policy`, 2 workers)
  and written as ``results/grasp_policy_{ensemble,receding}/results.{json,md,png}``; folders
  given with ``--eval`` (their ``results.json``) are read instead.

    .venv/bin/python benchmarks/grasp_policy.py --checkpoint runs/grasp_dp [--evaluate-trials 10]
        [--eval DIR ...] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from handroid_data.feature_keys import ACTION, STATE  # noqa: E402
from handroid_data.lerobot_compat import LeRobotDataset  # noqa: E402, F401  (lerobot, imported quietly)
from policies.grasp_policy.config import make_config  # noqa: E402
from policies.grasp_policy.controller import trace_for_deployment  # noqa: E402
from policies.grasp_policy.deployment import MODES, Deployment  # noqa: E402
from policies.grasp_policy.model import GraspPolicyModel  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
STATE_DIM, N_POINTS, DDIM_STEPS = 34, 512, 10


def ours(name: str, traced: bool, action_space: str = "flange", ddim_steps: int = DDIM_STEPS):
    """One chunk of the preset ``name``; in flange space with the shipped checkpoint's inputs
    (radial frame, clock)."""
    flange_options = {"radial_frame": True, "clock_frames": 300} if action_space == "flange" else {}
    cfg = make_config(name, num_inference_steps=ddim_steps, action_space=action_space, **flange_options)
    model = GraspPolicyModel(cfg).eval()
    model = trace_for_deployment(model) if traced else model
    states = torch.zeros(1, model.cfg.n_obs, STATE_DIM)
    cloud = torch.rand(1, N_POINTS, 3) * 0.1 + torch.tensor([0.45, -0.05, 0.0])
    flange = torch.tensor([[0.45, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]]).expand(1, cfg.n_obs, 9)
    clock = torch.tensor([[[40.0], [41.0]]])
    anchor = cloud.mean(dim=1)
    return lambda: model.predict_chunk(states, cloud, None, flange, clock, anchor)


def flange_ik():
    """One control step's IK of the flange action space (the deployed controller's extra cost)."""
    from handroid_data.arm_spec import ARM_HOME
    from policies.grasp_policy.flange_space import FlangeIK, flange_targets

    ik = FlangeIK()
    target = np.concatenate([flange_targets(np.array(ARM_HOME)[None] + 0.05)[0], np.zeros(27)])

    def step():
        ik.reset()
        ik.joint_action(target)

    return step


def lerobot_diffusion(down_dims: tuple[int, ...] | None):
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
    from lerobot.utils.constants import OBS_ENV_STATE

    extra = {} if down_dims is None else {"down_dims": down_dims}
    cfg = DiffusionConfig(
        device="cpu",
        noise_scheduler_type="DDIM",
        num_inference_steps=DDIM_STEPS,
        input_features={
            STATE: PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
            OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (N_POINTS * 3,)),
        },
        output_features={ACTION: PolicyFeature(FeatureType.ACTION, (STATE_DIM,))},
        **extra,
    )
    policy = DiffusionPolicy(cfg).eval()
    batch = {
        STATE: torch.zeros(1, cfg.n_obs_steps, STATE_DIM),
        OBS_ENV_STATE: torch.rand(1, cfg.n_obs_steps, N_POINTS * 3),
    }
    return lambda: policy.diffusion.generate_actions(batch)


def time_chunks(fns: dict, repeats: int) -> dict[str, float]:
    """Median ms per call of each function, interleaved over ``repeats`` rounds."""
    samples: dict[str, list[float]] = {k: [] for k in fns}
    with torch.inference_mode():
        for fn in fns.values():
            fn()  # warm-up
        for _ in range(repeats):
            for key, fn in fns.items():
                start = time.perf_counter()
                fn()
                samples[key].append(1000 * (time.perf_counter() - start))
    return {k: round(statistics.median(v), 2) for k, v in samples.items()}


def training_figures(folder: Path, results: Path = RESULTS) -> dict:
    """The checkpoint's training figures from its ``config.json`` and, where present, its
    ``loss.json`` (per-step losses) and ``loss.png`` (copied into ``results``)."""
    config = folder / "config.json"
    if not config.is_file():
        raise SystemExit(f"{folder}: not a grasp checkpoint folder: config.json is missing")
    cfg = json.loads(config.read_text())
    extra = cfg.get("extra", {})
    figures = {
        "checkpoint": str(folder),
        "encoder": cfg["encoder"],
        "down_dims": cfg["down_dims"],
        "steps": extra.get("trained_steps", cfg.get("steps")),
        "batch_size": cfg["batch_size"],
        "train_seconds": extra.get("train_seconds"),
        "episodes": extra.get("episodes"),
        "final_loss": extra.get("final_loss"),
    }
    skipped = []
    if (folder / "loss.json").is_file():
        losses = json.loads((folder / "loss.json").read_text())["loss"]
        figures["steps"] = len(losses)
        figures["first_loss_mean50"] = round(statistics.fmean(losses[:50]), 4)
        figures["final_loss_mean50"] = round(statistics.fmean(losses[-50:]), 4)
    else:
        skipped.append("first/final loss means (no loss.json: the folder keeps no training log)")
    if (folder / "loss.png").is_file():
        results.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(folder / "loss.png", results / "grasp_policy_loss.png")
        figures["loss_png"] = "benchmarks/results/grasp_policy_loss.png"
    else:
        skipped.append("loss curve (no loss.png)")
    if skipped:
        figures["skipped"] = skipped
        for what in skipped:
            print(f"{folder}: skipped {what}")
    return figures


def evaluate(checkpoint: Path, mode: str, trials: int, workers: int) -> Path:
    """Table-1 files of one deployment mode in ``results/grasp_policy_MODE``; returns the folder."""
    from envs.objects import OBJECTS
    from policies.grasp_eval import EvalResult, write_results
    from policies.grasp_policy.rollout import evaluate_policy, success_counts

    start = time.perf_counter()
    runs = evaluate_policy(checkpoint, Deployment(mode), list(OBJECTS), trials, seed=0, workers=workers)
    result = EvalResult(f"diffusion-{mode}", 0, success_counts(runs))
    out = RESULTS / f"grasp_policy_{mode}"
    write_results(result, out)
    lifts = {k: [round(lift, 3) for _, lift in v] for k, v in runs.items()}
    (out / "lifts.json").write_text(json.dumps(lifts))
    print(f"{mode}: {100 * result.average:.0f} % in {time.perf_counter() - start:.0f} s")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=None, help="handroid train grasp --out folder")
    parser.add_argument(
        "--eval", type=Path, nargs="*", default=[], help="evaluation folders with results.json"
    )
    parser.add_argument("--evaluate-trials", type=int, default=0, help="run both modes, N trials per object")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--skip-lerobot-default", action="store_true", help="skip the 512-1024-2048 baseline")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    fns = {
        "ours_pointnet2_eager": ours("default", False),
        "ours_pointnet2_deployed": ours("default", True),
        "ours_pointnet2_deployed_5_ddim_steps": ours("default", True, ddim_steps=5),
        "ours_pointnet2_joint_space_deployed": ours("default", True, "joint"),
        "ours_pointnet_deployed": ours("light", True),
        "flange_ik_per_control_step": flange_ik(),
        "lerobot_diffusion_128_256_512": lerobot_diffusion((128, 256, 512)),
    }
    if not args.skip_lerobot_default:
        fns["lerobot_diffusion_default_512_1024_2048"] = lerobot_diffusion(None)
    result: dict = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}",
        "inference_ms_per_chunk_1_thread_ddim10": time_chunks(fns, args.repeats),
        "goal_inference_ms": 20,
    }
    if args.checkpoint is not None:
        result["training"] = training_figures(args.checkpoint)
    folders = list(args.eval)
    if args.evaluate_trials and args.checkpoint is not None:
        folders = [evaluate(args.checkpoint, mode, args.evaluate_trials, args.workers) for mode in MODES]
    for folder in folders:
        data = json.loads((folder / "results.json").read_text())
        result.setdefault("success", {})[data["policy"]] = data
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "grasp_policy.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
