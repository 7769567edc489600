"""The grasp trainer's learn / save / load kept apart: a run saved at any step, the first
included, loads and trains on as if it had never stopped."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_grasp_policy_common import make_dataset

from policies.grasp_policy.config import make_config
from policies.grasp_policy.model import GraspPolicyModel


def test_a_run_saved_before_its_first_step_loads_and_trains_on_as_a_fresh_one(tmp_path):
    from policies.grasp_policy.training import GraspTrainer

    root = make_dataset(tmp_path, n_episodes=1, seconds=2.0)
    cfg = make_config("tiny", action_space="joint", steps=3, checkpoint_every=100)
    run = tmp_path / "run"
    trainer = GraspTrainer(cfg, root, run)
    trainer.save()  # the old train() closure read its start time before assigning it: NameError
    state = torch.load(trainer.state_path, weights_only=False)
    assert state["step"] == 0 and state["losses"] == [] and state["seconds"] == 0.0
    extra = json.loads((run / "config.json").read_text())["extra"]
    assert extra["trained_steps"] == 0 and extra["final_loss"] is None and extra["frames"] == 61
    assert json.loads((run / "loss.json").read_text()) == {"loss": []}
    assert (run / "loss.png").is_file()
    saved = GraspPolicyModel.load(run).state_dict()
    for key, value in trainer.ema.state_dict().items():
        torch.testing.assert_close(saved[key], value, rtol=0, atol=0)

    resumed = GraspTrainer(cfg, root, run)
    resumed.load()
    assert resumed.step == 0
    summary = resumed.learn(progress=False)
    fresh = GraspTrainer(cfg, root, tmp_path / "fresh")
    fresh.learn(progress=False)
    assert summary.steps == 3 and len(resumed.losses) == 3
    np.testing.assert_allclose(resumed.losses, fresh.losses, rtol=1e-6)
    assert json.loads((run / "config.json").read_text())["extra"]["trained_steps"] == 3


def test_a_dataset_smaller_than_one_batch_is_refused_before_the_model_is_built(tmp_path):
    from policies.grasp_policy.training import GraspTrainer, TrainingError

    root = make_dataset(tmp_path, n_episodes=1, seconds=1.0)
    with pytest.raises(TrainingError, match=r"dataset: expected at least batch_size=1000 frames, got 31"):
        GraspTrainer(make_config("tiny", batch_size=1000), root, tmp_path / "run")


def test_feature_shapes_are_checked_with_the_file_and_the_feature(tmp_path):
    from policies.grasp_policy.training import TrainingError, open_training_dataset

    root = make_dataset(tmp_path, n_episodes=1, seconds=1.0)
    with pytest.raises(
        TrainingError, match=r"meta/info.json: feature 'observation.state': expected shape \(30,\)"
    ):
        open_training_dataset(make_config("tiny", state_dim=30), root)
    with pytest.raises(TrainingError, match=r"feature 'observation.point_cloud': expected shape \(256, 3\)"):
        open_training_dataset(make_config("tiny", n_points=256), root)
