"""The grasp policy as a LeRobot policy: registration, processors, training loss,
save_pretrained / from_pretrained round trip, and a few ``lerobot-train`` steps on a local
dataset (when lerobot's training extras, accelerate and wandb, are importable)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from test_grasp_policy_common import make_dataset

pytestmark = pytest.mark.usefixtures("one_thread")


def _features(root: Path):
    from lerobot.utils.feature_utils import dataset_to_policy_features

    features = dataset_to_policy_features(json.loads((root / "meta" / "info.json").read_text())["features"])
    inputs = {k: features[k] for k in ("observation.state", "observation.point_cloud")}
    return inputs, {"action": features["action"]}


def _stats(root: Path) -> dict:
    stats = json.loads((root / "meta" / "stats.json").read_text())
    return {k: {s: torch.tensor(v) for s, v in d.items()} for k, d in stats.items()}


def test_registered_and_round_trip(tmp_path):
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from policies.grasp_policy.configuration_handroid_grasp import HandroidGraspDiffusionConfig
    from policies.grasp_policy.modeling_handroid_grasp import HandroidGraspDiffusionPolicy

    assert "handroid_grasp_diffusion" in PreTrainedConfig.get_known_choices()
    assert get_policy_class("handroid_grasp_diffusion") is HandroidGraspDiffusionPolicy
    root = make_dataset(tmp_path, n_episodes=1, seconds=1.0)
    inputs, outputs = _features(root)
    cfg = HandroidGraspDiffusionConfig(
        preset="tiny", device="cpu", input_features=inputs, output_features=outputs
    )
    pre, post = make_pre_post_processors(cfg, dataset_stats=_stats(root))
    policy = HandroidGraspDiffusionPolicy(cfg).eval()

    from handroid_data.window_loader import WindowDataset

    batch = WindowDataset(root, 2, 16, action_offset=-1).get_batch([0, 5, 10])
    normed = pre({k: v for k, v in batch.items() if k != "task"})
    assert normed["observation.state"].abs().max() <= 1.0 + 1e-5  # min-max normalised
    assert torch.equal(normed["observation.point_cloud"], batch["observation.point_cloud"])  # metres kept
    loss, info = policy.forward(normed)
    assert loss.ndim == 0 and info["loss"] > 0

    policy.save_pretrained(tmp_path / "ckpt")
    pre.save_pretrained(tmp_path / "ckpt")
    post.save_pretrained(tmp_path / "ckpt")
    loaded = HandroidGraspDiffusionPolicy.from_pretrained(tmp_path / "ckpt").eval()
    pre2, post2 = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path / "ckpt"))
    obs = {
        "observation.state": batch["observation.state"][0, -1],
        "observation.point_cloud": batch["observation.point_cloud"][0, -1],
    }
    actions = []
    for p, pr, po in ((policy, pre, post), (loaded, pre2, post2)):
        p.reset()
        torch.manual_seed(3)
        actions.append(po(p.select_action(pr(dict(obs)))))
    assert actions[0].shape == (1, 34)
    assert torch.equal(actions[0], actions[1])


def test_bad_features_named():
    from lerobot.configs.types import FeatureType, PolicyFeature

    from policies.grasp_policy.config import GraspConfigError
    from policies.grasp_policy.configuration_handroid_grasp import HandroidGraspDiffusionConfig

    cfg = HandroidGraspDiffusionConfig(
        preset="tiny",
        device="cpu",
        input_features={"observation.state": PolicyFeature(FeatureType.STATE, (34,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (34,))},
    )
    with pytest.raises(GraspConfigError, match=r"input_features: expected 'observation.point_cloud'"):
        cfg.validate_features()


def _has_training_extras() -> bool:
    return all(importlib.util.find_spec(m) is not None for m in ("accelerate", "wandb"))


def _has_plugin() -> bool:
    return importlib.util.find_spec("lerobot_policy_handroid") is not None


@pytest.mark.slow
@pytest.mark.skipif(not _has_training_extras(), reason="lerobot[training] extras (accelerate, wandb) missing")
@pytest.mark.skipif(not _has_plugin(), reason="plugins/lerobot_policy_handroid is not installed")
def test_lerobot_train_runs_a_few_steps(tmp_path):
    """The stock ``lerobot-train`` finds the policy type through the installed plugin
    distribution (no Handroid import in the command)."""
    root = make_dataset(tmp_path, n_episodes=2, seconds=1.0)
    lerobot_train = Path(sys.executable).with_name("lerobot-train")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    args = [
        "--policy.type=handroid_grasp_diffusion",
        "--policy.preset=tiny",
        "--policy.cloud_jitter=0.0015",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--dataset.repo_id=local/test_grasp",
        f"--dataset.root={root}",
        f"--output_dir={tmp_path / 'out'}",
        "--steps=4",
        "--batch_size=4",
        "--num_workers=0",
        "--save_freq=4",
        "--log_freq=1",
        "--wandb.enable=false",
    ]
    proc = subprocess.run(
        [str(lerobot_train), *args], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    saved = list((tmp_path / "out").rglob("model.safetensors"))
    assert saved, proc.stderr[-2000:]
    assert json.loads(saved[0].with_name("config.json").read_text())["cloud_jitter"] == 0.0015
