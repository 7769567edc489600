"""The distillation student as a LeRobot policy (``--policy.type=handroid_student``): registration,
normalisation fitted as ``handroid train distill`` fits it, the training loss on a LeRobotDataset
batch equal to the native path's, save_pretrained / from_pretrained, the live ``select_action``
equal to :class:`StudentController`, and the stock ``lerobot-train`` lowering the loss (when
lerobot's training extras, accelerate and wandb, are importable)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from test_deploy import _untrained_velocity_policy

CLOCK_PERIOD = 0.6  # VelocityConfig().gait_period, the untrained teacher's


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """A distillation dataset of 2 teacher episodes of 1 s (an untrained teacher: 100 frames)."""
    from policies.distill.dataset import collect
    from policies.distill.rollout import RolloutSettings

    out = tmp_path_factory.mktemp("distill")
    teacher = _untrained_velocity_policy(out / "teacher")
    root, _ = collect(teacher, out / "collect", RolloutSettings(episodes=2, seconds=1.0))
    return root


def _meta(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    return LeRobotDatasetMetadata("local/test_distill", root=root)


def _policy(root: Path, **fields):
    from lerobot.policies.factory import make_policy

    from policies.distill.configuration_handroid_student import HandroidStudentConfig

    cfg = HandroidStudentConfig(clock_period=CLOCK_PERIOD, device="cpu", push_to_hub=False, **fields)
    return make_policy(cfg, ds_meta=_meta(root))


def _native_loss(net, cfg, windows: dict) -> torch.Tensor:
    """The loss as ``policies.distill.training.fit`` computes it, on WindowDataset windows."""
    from policies.distill.student import student_input

    x = student_input(cfg, windows, CLOCK_PERIOD)
    target = (windows["action"][:, 0].float() - net.out_mean) / net.out_std
    return torch.nn.functional.mse_loss(net.normalized(x), target)


def test_registered_fitted_like_native_training_and_same_loss(dataset, tmp_path):
    from lerobot.configs import PreTrainedConfig
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from handroid_data.lerobot_compat import LeRobotDataset
    from handroid_data.window_loader import WindowDataset
    from policies.distill.modeling_handroid_student import HandroidStudentPolicy
    from policies.distill.student import StudentNet
    from policies.distill.training import dataset_tensors

    assert "handroid_student" in PreTrainedConfig.get_known_choices()
    assert get_policy_class("handroid_student") is HandroidStudentPolicy
    policy = _policy(dataset).eval()
    cfg = policy.config
    assert cfg.observation_delta_indices == [-5, -4, -3, -2, -1, 0] and cfg.action_delta_indices == [0]
    assert cfg.fps == 50.0 and bool(policy.fitted)

    # the normalisation `handroid train distill` sets, from every frame
    student = cfg.student_config()
    assert student.clock_period == CLOCK_PERIOD and student.imus == ("torso",)
    x, y, _ = dataset_tensors(dataset, student, CLOCK_PERIOD, 50.0)
    native = StudentNet(x.shape[1], y.shape[1], student.hidden)
    native.set_normalization(x, y)
    for name in ("in_mean", "in_std", "out_mean", "out_std"):
        assert torch.equal(getattr(policy.net, name), getattr(native, name)), name

    # forward on a LeRobotDataset batch (through the processors) == the native loss on WindowDataset
    meta = _meta(dataset)
    lerobot_ds = LeRobotDataset(
        "local/test_distill", root=dataset, delta_timestamps=resolve_delta_timestamps(cfg, meta),
        video_backend="pyav",
    )  # fmt: skip
    frames = [0, 3, 17, 49, 50, 52, 99]  # episode starts (padded windows), middles and ends
    batch = torch.utils.data.default_collate([lerobot_ds[i] for i in frames])
    assert batch["action"].shape == (len(frames), 1, 27)
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    normed = pre(batch)
    assert torch.equal(normed["observation.state"], batch["observation.state"])  # identity
    assert torch.equal(normed["timestamp"], batch["timestamp"])  # the clock's input kept
    loss, info = policy.forward(normed)
    windows = WindowDataset(dataset, n_obs=student.history + 1, horizon=1).get_batch(frames)
    expected = _native_loss(policy.net, student, windows)
    assert loss.ndim == 0 and info["loss"] > 0
    torch.testing.assert_close(loss, expected, rtol=1e-6, atol=1e-7)
    flat = {**normed, "action": normed["action"][:, 0]}  # (B, 27) actions too
    torch.testing.assert_close(policy.forward(flat)[0], expected, rtol=1e-6, atol=1e-7)
    assert policy.forward(normed, reduction="none")[0].shape == (len(frames),)

    # save_pretrained / from_pretrained
    policy.save_pretrained(tmp_path / "ckpt")
    pre.save_pretrained(tmp_path / "ckpt")
    post.save_pretrained(tmp_path / "ckpt")
    saved = json.loads((tmp_path / "ckpt" / "config.json").read_text())
    assert saved["type"] == "handroid_student" and saved["clock_period"] == CLOCK_PERIOD
    loaded = HandroidStudentPolicy.from_pretrained(tmp_path / "ckpt")
    assert loaded.config.student_config() == student and loaded.config.fps == 50.0
    assert bool(loaded.fitted)
    for k, v in policy.state_dict().items():
        assert torch.equal(v, loaded.state_dict()[k]), k
    pre2, post2 = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path / "ckpt"))
    torch.testing.assert_close(loaded.forward(pre2(batch))[0], loss)
    out = post2(loaded.select_action(pre2(batch)))  # a windowed batch is read as it is
    assert out.shape == (len(frames), 27)
    torch.testing.assert_close(out, policy.net(policy._input(normed)))


def test_live_select_action_is_the_student_controller(dataset):
    """Step by step on one episode's observations, the policy's own windows (through lerobot's
    processors) give the targets :class:`StudentController` gives."""
    from lerobot.policies.factory import make_pre_post_processors

    from envs.robot import ImuReading, RobotState
    from envs.velocity_task import VelocityConfig
    from handroid_data.window_loader import WindowDataset
    from policies.distill.dataset import read_distill_meta
    from policies.distill.student import Student, StudentController

    policy = _policy(dataset, imus=("torso", "m3_tip")).eval()
    pre, post = make_pre_post_processors(policy.config, dataset_stats=_meta(dataset).stats)
    task = VelocityConfig.from_dict(read_distill_meta(dataset)["task"])
    controller = StudentController(Student(policy.config.student_config(), policy.net, CLOCK_PERIOD, task))
    frames = WindowDataset(dataset, n_obs=1, horizon=1).get_batch(np.arange(50, 62))  # episode 1
    imus = [k for k in frames if k.startswith("observation.imu.") and not k.endswith("_is_pad")]
    policy.reset()
    controller.reset()
    for t in range(12):
        obs = {k: frames[k][t, 0] for k in ["observation.state", "observation.velocity_command", *imus]}
        reading = {k.rsplit(".", 1)[-1]: obs[k].double().numpy() for k in imus}
        state = RobotState(
            time=t / 50.0, embodiment="humanoid", position=obs["observation.state"].double().numpy(),
            velocity=np.zeros(27), effort=np.zeros(27),
            imu={n: ImuReading(r[:4], r[4:7], r[7:10]) for n, r in reading.items()},
        )  # fmt: skip
        controller.command = obs["observation.velocity_command"].double().numpy()
        expected = controller.targets(state)
        got = post(policy.select_action(pre(obs)))
        assert got.shape == (1, 27)
        np.testing.assert_allclose(got[0].double().numpy(), expected, rtol=1e-5, atol=1e-5)


def test_without_a_dataset_the_first_training_batch_fits_the_normalisation(dataset):
    from handroid_data.window_loader import WindowDataset
    from policies.distill.modeling_handroid_student import HandroidStudentPolicy
    from policies.distill.student import StudentNet, student_input

    made = _policy(dataset)
    policy = HandroidStudentPolicy(made.config)  # no dataset_meta: nothing fitted yet
    assert not bool(policy.fitted) and torch.equal(policy.net.in_std, torch.ones_like(policy.net.in_std))
    windows = WindowDataset(dataset, n_obs=made.config.history + 1, horizon=1).get_batch(np.arange(0, 100, 3))
    policy.eval()
    policy.forward(windows)  # evaluation does not fit
    assert not bool(policy.fitted)
    policy.train()
    loss, _ = policy.forward(windows)
    x = student_input(made.config.student_config(), windows, CLOCK_PERIOD)
    reference = StudentNet(x.shape[1], 27, made.config.hidden)
    reference.set_normalization(x, windows["action"][:, 0])
    assert bool(policy.fitted)
    for name in ("in_mean", "in_std", "out_mean", "out_std"):
        assert torch.equal(getattr(policy.net, name), getattr(reference, name)), name
    torch.testing.assert_close(loss, _native_loss(policy.net, made.config.student_config(), windows))


def test_bad_configs_are_named():
    from lerobot.configs.types import FeatureType, PolicyFeature

    from policies.distill.configuration_handroid_student import HandroidStudentConfig
    from policies.distill.student import StudentError

    with pytest.raises(StudentError, match=r"clock_period: .*--policy.clock_period=0.6"):
        HandroidStudentConfig(device="cpu")
    HandroidStudentConfig(device="cpu", clock=False)  # no clock, no period needed
    with pytest.raises(StudentError, match="history: out of range"):
        HandroidStudentConfig(device="cpu", clock_period=0.6, history=0)
    cfg = HandroidStudentConfig(
        device="cpu",
        clock_period=0.6,
        input_features={"observation.state": PolicyFeature(FeatureType.STATE, (27,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (27,))},
    )
    with pytest.raises(StudentError, match=r"input_features: \['observation.imu.torso', 'observation.joint"):
        cfg.validate_features()


def _has_training_extras() -> bool:
    return all(importlib.util.find_spec(m) is not None for m in ("accelerate", "wandb"))


def _has_plugin() -> bool:
    return importlib.util.find_spec("lerobot_policy_handroid") is not None


@pytest.mark.slow
@pytest.mark.skipif(not _has_training_extras(), reason="lerobot[training] extras (accelerate, wandb) missing")
@pytest.mark.skipif(not _has_plugin(), reason="plugins/lerobot_policy_handroid is not installed")
def test_lerobot_train_lowers_the_loss(dataset, tmp_path):
    """The stock ``lerobot-train`` finds the student through the installed plugin distribution
    (no Handroid import in the command), trains it and saves it; the saved student's loss on the
    whole dataset is below a fresh one's (same normalisation, initial weights)."""
    from handroid_data.window_loader import WindowDataset
    from policies.distill.modeling_handroid_student import HandroidStudentPolicy

    lerobot_train = Path(sys.executable).with_name("lerobot-train")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "OMP_NUM_THREADS": "1"}
    args = [
        "--policy.type=handroid_student",
        f"--policy.clock_period={CLOCK_PERIOD}",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--dataset.repo_id=local/test_distill",
        f"--dataset.root={dataset}",
        f"--output_dir={tmp_path / 'out'}",
        "--steps=60",
        "--batch_size=8",
        "--num_workers=0",
        "--save_freq=60",
        "--log_freq=20",
        "--wandb.enable=false",
    ]
    started = time.perf_counter()
    proc = subprocess.run(
        [str(lerobot_train), *args], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    saved = list((tmp_path / "out").rglob("model.safetensors"))
    assert saved, proc.stderr[-2000:]
    assert json.loads(saved[0].with_name("config.json").read_text())["clock_period"] == CLOCK_PERIOD
    trained = HandroidStudentPolicy.from_pretrained(saved[0].parent)
    torch.manual_seed(1000)  # lerobot-train's default seed
    fresh = _policy(dataset).eval()
    for name in ("in_mean", "in_std", "out_mean", "out_std"):
        assert torch.equal(getattr(trained.net, name), getattr(fresh.net, name)), name
    windows = WindowDataset(dataset, n_obs=trained.config.history + 1, horizon=1)
    batch = windows.get_batch(np.arange(len(windows)))
    with torch.no_grad():
        before, after = float(fresh.forward(batch)[0]), float(trained.forward(batch)[0])
    print(f"lerobot-train 60 steps: {time.perf_counter() - started:.1f} s, loss {before:.4f} -> {after:.4f}")
    assert after < 0.7 * before, (before, after)
