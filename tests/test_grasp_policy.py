"""Grasp diffusion policy: encoder geometry, shapes and masks, ensembling arithmetic, training
(overfit, resume) and the checkpoint round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_grasp_policy_common import make_dataset

from policies.grasp_policy.config import GraspConfigError, make_config
from policies.grasp_policy.deployment import Deployment
from policies.grasp_policy.diffusion import GraspDiffusion
from policies.grasp_policy.encoders import ball_query, farthest_point_sample, gather_points
from policies.grasp_policy.ensembling import EnsembleError, TemporalEnsembler
from policies.grasp_policy.model import CheckpointError, GraspPolicyModel
from policies.grasp_policy.normalizer import widened_stats

pytestmark = pytest.mark.usefixtures("one_thread")


def test_farthest_point_sample_spreads_points():
    # two tight clusters and a far outlier: the outlier and one point of each cluster come first
    pts = torch.tensor([[0, 0, 0], [0.01, 0, 0], [1, 0, 0], [1.01, 0, 0], [5, 5, 5]], dtype=torch.float32)
    idx = farthest_point_sample(pts[None], 3)[0].tolist()
    assert idx[0] == 4  # farthest from the mean
    assert {idx[1] // 2, idx[2] // 2} == {0, 1}
    with pytest.raises(GraspConfigError, match=r"expected 1 <= m <= 5, got 6"):
        farthest_point_sample(pts[None], 6)


def test_ball_query_first_in_radius_then_repeats():
    pts = torch.tensor([[0, 0, 0], [0.5, 0, 0], [3, 0, 0], [0.2, 0, 0]], dtype=torch.float32)[None]
    centres = pts[:, [0, 2]]
    idx = ball_query(pts, centres, radius=0.6, k=4)[0].tolist()
    assert idx[0] == [0, 1, 3, 0]  # in index order, padded with the first found
    assert idx[1] == [2, 2, 2, 2]
    grouped = gather_points(pts, torch.tensor([idx]))
    assert grouped.shape == (1, 2, 4, 3)


def test_encoders_and_noise_model_shapes():
    for name in ("tiny", "light"):
        cfg = make_config(name)
        model = GraspDiffusion(cfg)
        assert (cfg.net_state_dim, cfg.net_action_dim) == (43, 36)  # flange space: + flange pose
        states, cloud = torch.zeros(3, cfg.n_obs, cfg.net_state_dim), torch.rand(3, cfg.n_points, 3)
        anchor = torch.rand(3, 3)
        cond = model.condition(states, cloud, anchor)
        # cloud feature, centre, displacement from the anchor, proprioception
        assert cond.shape == (3, cfg.cloud_feature_dim + 6 + cfg.proprio_feature_dim)
        out = model.unet(torch.zeros(3, cfg.horizon, 36), torch.tensor([0, 5, 99]), cond)
        assert out.shape == (3, cfg.horizon, 36)
        assert model.sample(states, cloud, num_steps=2, anchor=anchor).shape == (3, cfg.horizon, 36)
    with pytest.raises(GraspConfigError, match=r"cloud: expected shape \(B, 512, 3\), got \(3, 100, 3\)"):
        model.condition(states, torch.zeros(3, 100, 3), anchor)


def test_loss_averages_over_unpadded_steps_only():
    cfg = make_config("tiny", prediction_type="epsilon", action_space="joint")
    model = GraspDiffusion(cfg)
    states, cloud = torch.zeros(2, cfg.n_obs, cfg.net_state_dim), torch.rand(2, cfg.n_points, 3)
    actions = torch.rand(2, cfg.horizon, cfg.net_action_dim) * 2 - 1
    pad = torch.zeros(2, cfg.horizon, dtype=torch.bool)
    pad[0, 10:] = True
    loss = model.loss(states, cloud, actions, pad, torch.Generator().manual_seed(1))
    # the same draws by hand: noise, then steps, from the generator
    g = torch.Generator().manual_seed(1)
    noise = torch.randn(actions.shape, generator=g)
    steps = torch.randint(0, cfg.num_train_timesteps, (2,), generator=g)
    pred = model.unet(
        model.train_scheduler.add_noise(actions, noise, steps), steps, model.condition(states, cloud)
    )
    err = ((pred - noise) ** 2).mean(-1)
    assert loss.item() == pytest.approx(err[~pad].mean().item(), rel=1e-5)
    assert loss.item() != pytest.approx(err.mean().item(), rel=1e-5)
    unmasked = model.loss(states, cloud, actions, None, torch.Generator().manual_seed(1))
    assert unmasked.item() == pytest.approx(err.mean().item(), rel=1e-5)


def test_config_rejects_bad_fields():
    with pytest.raises(
        GraspConfigError, match=r"GraspPolicyConfig.encoder: expected 'pointnet2' or 'pointnet'"
    ):
        make_config(encoder="dgcnn")
    with pytest.raises(GraspConfigError, match=r"n_action: expected <= horizon - n_obs \+ 1 = 15, got 16"):
        make_config(n_action=16)
    with pytest.raises(GraspConfigError, match=r"horizon: expected a multiple of 2"):
        make_config(horizon=15)
    with pytest.raises(GraspConfigError, match=r"config: expected one of"):
        make_config("huge")


def test_widened_stats_keep_ranges_and_widen_constant_joints():
    stats = {k: {"min": [0.0, 1.0], "max": [2.0, 1.0]} for k in ("observation.state", "action")}
    w = widened_stats(stats, 0.01)
    np.testing.assert_allclose(w["action"]["min"], [0.0, 0.995], atol=1e-7)
    np.testing.assert_allclose(w["action"]["max"], [2.0, 1.005], atol=1e-7)


def test_temporal_ensembling_by_hand():
    ens = TemporalEnsembler(n_action=3, action_dim=1, decay=0.5)
    ens.add(0, np.array([[0.0], [1.0], [2.0]]))
    assert ens.action(0)[0] == pytest.approx(0.0)
    ens.add(1, np.array([[10.0], [11.0], [12.0]]))
    # step 1: chunk 0 proposes 1, chunk 1 proposes 10; weights 1 (oldest) and e^-0.5
    w = np.exp(-0.5)
    assert ens.action(1)[0] == pytest.approx((1.0 + w * 10.0) / (1.0 + w))
    ens.add(2, np.array([[20.0], [21.0], [22.0]]))
    # step 2: proposals 2, 11, 20 with weights 1, e^-0.5, e^-1
    expected = (2.0 + w * 11.0 + w * w * 20.0) / (1.0 + w + w * w)
    assert ens.action(2)[0] == pytest.approx(expected)
    ens.add(3, np.array([[30.0], [31.0], [32.0]]))
    # step 3: chunk 0 has ended
    assert ens.action(3)[0] == pytest.approx((12.0 + w * 21.0 + w * w * 30.0) / (1.0 + w + w * w))
    assert len(ens.chunks) == 3
    with pytest.raises(EnsembleError, match=r"chunk: expected shape \(3, 1\), got \(2, 1\)"):
        ens.add(4, np.zeros((2, 1)))
    with pytest.raises(EnsembleError, match=r"chunk step: expected > 3, got 3"):
        ens.add(3, np.zeros((3, 1)))


def test_save_load_round_trip_gives_identical_actions(tmp_path):
    cfg = make_config("tiny")
    model = GraspPolicyModel(cfg).eval()
    stats = {
        k: {"min": -np.ones(n), "max": np.linspace(0.5, 2.0, n)}
        for k, n in (("observation.state", cfg.net_state_dim), ("action", cfg.net_action_dim))
    }
    model.normalizer.set_stats(widened_stats(stats, 1e-3))
    model.save(tmp_path / "ckpt")
    loaded = GraspPolicyModel.load(tmp_path / "ckpt")
    states = torch.rand(1, cfg.n_obs, cfg.state_dim)
    cloud = torch.rand(1, cfg.n_points, 3) * 0.1 + torch.tensor([0.5, 0.0, 0.05])
    flange, anchor = torch.rand(1, cfg.n_obs, 9), torch.tensor([[0.5, 0.0, 0.04]])
    a = model.predict_chunk(states, cloud, torch.Generator().manual_seed(7), flange, anchor=anchor)
    b = loaded.predict_chunk(states, cloud, torch.Generator().manual_seed(7), flange, anchor=anchor)
    assert a.shape == (1, cfg.n_action, cfg.net_action_dim)
    assert torch.equal(a, b)
    with pytest.raises(CheckpointError, match=r"expected a grasp-policy checkpoint with config.json"):
        GraspPolicyModel.load(tmp_path)


def test_window_batches_have_masks_and_successful_only(tmp_path):
    from handroid_data.window_loader import WindowDataset
    from policies.grasp_policy.training import (
        TrainingError,
        add_anchor_array,
        add_flange_arrays,
        training_frames,
    )

    root = make_dataset(tmp_path, n_episodes=2, seconds=1.0, failed=(1,))
    ds = WindowDataset(root, 2, 16, action_offset=-1)
    add_flange_arrays(ds)
    add_anchor_array(ds)
    batch = ds.get_batch([0, len(ds) - 1])
    assert batch["action.flange"].shape == (2, 16, 9) and batch["observation.flange"].shape == (2, 2, 9)
    assert batch["observation.state"].shape == (2, 2, 34)
    assert batch["observation.point_cloud"].shape == (2, 2, 512, 3)
    assert batch["action"].shape == (2, 16, 34)
    assert batch["observation.state_is_pad"][0].tolist() == [True, False]  # first frame: history padded
    assert batch["action_is_pad"][1].sum() == 14  # last frame: only 2 actions left (offset -1)
    frames, episodes = training_frames(ds, successful_only=True)
    assert episodes == 1 and set(ds.arrays["episode_index"][frames].tolist()) == {0}
    assert GraspPolicyModel(make_config("tiny")).batch_loss(batch)["denoise"].ndim == 0
    all_failed = make_dataset(tmp_path / "b", n_episodes=1, seconds=1.0, failed=(0,))
    with pytest.raises(TrainingError, match=r"field 'success': expected some episodes labelled true"):
        training_frames(WindowDataset(all_failed, 2, 16), successful_only=True)


@pytest.mark.slow
def test_two_episode_overfit_loss_falls_tenfold_and_resume(tmp_path):
    """Two episodes, the tiny model predicting the clean chunk (``prediction_type="sample"``: its
    MSE goes to zero when the chunks are memorised; an epsilon MSE falls much more slowly)."""
    from policies.grasp_policy.training import TrainingError, train

    root = make_dataset(tmp_path, n_episodes=2, seconds=2.0)
    kw = {"lr": 3e-3, "prediction_type": "sample", "checkpoint_every": 60, "ema_decay": 0.9}
    summary = train(make_config("tiny", steps=120, **kw), root, tmp_path / "run", progress=False)
    assert summary.steps == 120 and summary.episodes == 2
    assert summary.final_loss * 10 <= summary.first_loss, summary.line()
    for name in (
        "config.json",
        "model.safetensors",
        "loss.png",
        "loss.json",
        "checkpoints/last/training_state.pt",
    ):
        assert (tmp_path / "run" / name).is_file(), name
    resumed = train(make_config("tiny", steps=130, **kw), root, tmp_path / "run", resume=True, progress=False)
    assert resumed.steps == 130
    assert json.loads((tmp_path / "run" / "config.json").read_text())["extra"]["trained_steps"] == 130
    with pytest.raises(TrainingError, match=r"resume: .* expected the same config"):
        train(make_config("tiny", steps=140, lr=1e-3), root, tmp_path / "run", resume=True, progress=False)

    # fine-tuning starts from the checkpoint: its first losses are those of a trained model
    from policies.grasp_policy.training import finetune_config

    cfg = finetune_config(tmp_path / "run", steps=20, warmup_steps=1)
    assert cfg.cloud_feature_dim == make_config("tiny").cloud_feature_dim and cfg.steps == 20
    tuned = train(cfg, root, tmp_path / "tuned", progress=False, init=tmp_path / "run")
    assert tuned.first_loss < summary.first_loss / 5, (tuned.line(), summary.line())
    with pytest.raises(TrainingError, match=r"init: .*expected a grasp-policy checkpoint"):
        finetune_config(tmp_path / "missing")


def _tiny_checkpoint(tmp_path):
    model = GraspPolicyModel(make_config("tiny", action_space="joint"))
    stats = {k: {"min": -np.ones(34), "max": np.ones(34)} for k in ("observation.state", "action")}
    model.normalizer.set_stats(widened_stats(stats, 1e-3))
    model.save(tmp_path / "ckpt")
    return tmp_path / "ckpt"


def test_controller_modes_replan_as_documented(tmp_path):
    from handroid_data.errors import HandroidError
    from policies.grasp_policy.controller import ObservationError, load_controller

    ckpt = _tiny_checkpoint(tmp_path)
    obs = {"state": np.zeros(34, np.float32), "point_cloud": np.random.default_rng(0).random((512, 3))}
    calls = {}
    deployments = {
        "ensemble": Deployment(),
        "receding": Deployment("receding"),
        "every 4": Deployment(replan_every=4),
    }
    for mode, deployment in deployments.items():
        controller = load_controller(ckpt, deployment)
        calls[mode] = 0
        original = controller.predict_chunk

        def counted(cloud, original=original, mode=mode):
            calls[mode] += 1
            return original(cloud)

        controller.predict_chunk = counted
        actions = [controller.act(obs) for _ in range(10)]
        assert all(a.shape == (34,) for a in actions)
        chunk_steps = [s for s, _ in controller.ensembler.chunks]
        controller.reset()
        assert controller.step == 0 and not controller.history
    # n_action = 8: receding replans at steps 0 and 8, every 4 at 0, 4 and 8 (each step then
    # combines the two chunks that cover it)
    assert calls == {"ensemble": 10, "receding": 2, "every 4": 3}
    assert chunk_steps == [4, 8]
    assert Deployment(replan_every=4, ddim_steps=5).label() == "ensemble, replan every 4, 5 DDIM steps"
    with pytest.raises(
        HandroidError, match=r"replan_every: expected at most the policy's n_action = 8, got 9"
    ):
        load_controller(ckpt, Deployment(replan_every=9))
    with pytest.raises(HandroidError, match=r"mode: expected one of \['ensemble', 'receding'\]"):
        Deployment("average")
    assert load_controller(ckpt, Deployment(ddim_steps=3)).model.cfg.num_inference_steps == 3
    with pytest.raises(HandroidError, match=r"ddim_steps: expected an integer >= 1, got 0"):
        Deployment(ddim_steps=0)
    with pytest.raises(
        ObservationError, match=r"observation 'point_cloud': expected shape \(512, 3\), got \(10, 3\)"
    ):
        controller.act({"state": np.zeros(34), "point_cloud": np.zeros((10, 3))})
    with pytest.raises(ObservationError, match=r"key 'state': expected an array of shape \(34,\), missing"):
        controller.act({"point_cloud": np.zeros((512, 3))})


def test_controller_same_actions_after_reset_and_traced_equals_eager(tmp_path):
    from policies.grasp_policy.controller import load_controller

    ckpt = _tiny_checkpoint(tmp_path)
    obs = {"state": np.full(34, 0.1, np.float32), "point_cloud": np.random.default_rng(1).random((512, 3))}
    fast, eager = (
        load_controller(ckpt, seed=3),
        load_controller(ckpt, seed=3, fast=False),
    )
    first = [fast.act(obs) for _ in range(3)]
    fast.reset()
    np.testing.assert_array_equal(first, [fast.act(obs) for _ in range(3)])
    np.testing.assert_allclose(first, [eager.act(obs) for _ in range(3)], atol=1e-5)


@pytest.mark.slow
def test_rollout_policy_runs_an_episode(tmp_path):
    from policies.grasp_policy.controller import load_controller
    from policies.grasp_policy.rollout import rollout_policy

    controller = load_controller(_tiny_checkpoint(tmp_path), Deployment("receding"))
    success, lift = rollout_policy(controller, "apple", "eval", 0, 0, max_seconds=0.5)
    assert success is False and isinstance(lift, float)
    assert controller.step == 15  # 0.5 s at 30 Hz


def test_flange_space_fk_ik_round_trip():
    """Flange targets of arm joint targets, turned back by the controller's IK (warm-started
    nearby, as at control rate), command the same flange pose; 6-D rotations decode exactly."""
    from envs.arm_ik import ArmIK
    from handroid_data.arm_spec import ARM_HOME
    from policies.grasp_policy.flange_space import (
        FlangeIK,
        flange_features,
        flange_targets,
        matrix_from_rot6d,
    )

    q = np.array(ARM_HOME) + np.array([0.3, 0.2, -0.1, 0.25, 0.1, -0.2, 0.4])
    target = flange_targets(q[None])[0]
    ik = FlangeIK()
    ik.reset(q + 0.05)
    hand = np.linspace(0.0, 1.0, 27)
    joint = ik.joint_action(np.concatenate([target, hand]))
    assert joint.shape == (34,)
    np.testing.assert_array_equal(joint[7:], hand)
    np.testing.assert_allclose(flange_targets(joint[None, :7])[0], target, atol=2e-4)
    pos, quat = ArmIK().flange_pose(q)
    r6 = flange_features(np.concatenate([pos, quat]))[3:]
    np.testing.assert_allclose(matrix_from_rot6d(r6)[:, :2], r6.reshape(2, 3).T, atol=1e-12)
    noisy = matrix_from_rot6d(r6 + 0.01 * np.arange(6))
    np.testing.assert_allclose(noisy.T @ noisy, np.eye(3), atol=1e-12)


def test_flange_space_targets_are_relative_to_the_first_cloud_and_stats_cover_every_window(tmp_path):
    """In flange space the modelled positions are the commanded flange positions minus the
    anchor, the cloud centre at the episode's first frame (``flange_frame="start"``; the current
    frame's with "current"), the proprio input gains the measured flange pose, the object's
    displacement from the anchor conditions the network, and the normaliser's statistics equal
    a brute-force pass over every window (padded ones included)."""
    from handroid_data.window_loader import DatasetFormatError, WindowDataset, collate_windows
    from policies.grasp_policy.flange_space import flange_targets
    from policies.grasp_policy.training import (
        add_anchor_array,
        add_flange_arrays,
        training_frames,
        window_stats,
    )

    cfg = make_config("tiny", action_space="flange")
    assert (cfg.net_state_dim, cfg.net_action_dim) == (43, 36) and cfg.flange_frame == "start"
    root = make_dataset(tmp_path, n_episodes=2, seconds=1.0)
    ds = WindowDataset(root, cfg.n_obs, cfg.horizon, action_offset=1 - cfg.n_obs)
    add_flange_arrays(ds)
    add_anchor_array(ds)
    with pytest.raises(DatasetFormatError, match=r"key 'action.flange' exists already"):
        ds.add_array("action.flange", np.zeros((len(ds), 9)), "action")
    with pytest.raises(DatasetFormatError, match=r"expected \d+ frames windowed like an existing key, got 3"):
        ds.add_array("action.other", np.zeros((3, 9)), "action")
    model = GraspPolicyModel(cfg)
    second = int(np.flatnonzero(ds.arrays["episode_index"] == 1)[0])  # episode 1's first frame
    batch = collate_windows([ds[0], ds[20], ds[second + 9]])
    first = [ds[0]["observation.point_cloud"][-1].mean(0), ds[second]["observation.point_cloud"][-1].mean(0)]
    anchor = batch["observation.anchor"]
    torch.testing.assert_close(anchor, torch.stack([first[0], first[0], first[1]]).float())
    centre = batch["observation.point_cloud"][:, -1].mean(dim=1)
    assert float((centre[1] - anchor[1]).norm()) > 0.01  # the synthetic object rises 2 cm/s
    assert model.origin(centre, anchor) is not centre
    net = model.network_action(batch["action"], model.origin(centre, anchor), batch["action.flange"])
    flange = flange_targets(batch["action"][1, :, :7].numpy())
    np.testing.assert_allclose(net[1, :, :3].numpy() + anchor[1].numpy(), flange[:, :3], atol=1e-5)
    np.testing.assert_allclose(net[1, :, 3:9].numpy(), flange[:, 3:], atol=1e-5)
    torch.testing.assert_close(net[..., 9:], batch["action"][..., 7:])
    states = model.network_state(batch["observation.state"], anchor, batch["observation.flange"])
    assert states.shape == (3, cfg.n_obs, 43)
    torch.testing.assert_close(states[..., 34:37], batch["observation.ee_pose"][..., :3] - anchor[:, None])
    feature = model.diffusion.cloud_feature(batch["observation.point_cloud"][:, -1], anchor)
    assert model.diffusion.cloud_dim == cfg.cloud_feature_dim + 6
    torch.testing.assert_close(feature[:, -3:], (centre - anchor) / cfg.cloud_center_scale)
    current = GraspPolicyModel(make_config("tiny", flange_frame="current"))
    assert (
        current.origin(centre, anchor) is centre and current.diffusion.cloud_dim == cfg.cloud_feature_dim + 3
    )

    frames, _ = training_frames(ds, successful_only=False)
    stats = window_stats(model, ds, frames)
    each = [
        model.network_action(b["action"], b["observation.anchor"], b["action.flange"])
        for b in (collate_windows([ds[int(i)]]) for i in frames)
    ]
    each = torch.cat([e.reshape(-1, 36) for e in each]).numpy()
    wide = widened_stats(
        {"observation.state": stats["observation.state"], "action": {"min": each.min(0), "max": each.max(0)}},
        cfg.min_range,
    )
    np.testing.assert_allclose(stats["action"]["min"], wide["action"]["min"], atol=1e-5)
    np.testing.assert_allclose(stats["action"]["max"], wide["action"]["max"], atol=1e-5)
    with pytest.raises(GraspConfigError, match=r"action_space 'flange': expected flange targets"):
        model.network_action(batch["action"], centre, None)
    with pytest.raises(GraspConfigError, match=r"flange_frame 'start': expected the anchor"):
        model.origin(centre, None)
    with pytest.raises(GraspConfigError, match=r"action_space: expected one of \['joint', 'flange'\]"):
        make_config("tiny", action_space="cartesian")
    with pytest.raises(GraspConfigError, match=r"flange_frame: expected one of \['start', 'current'\]"):
        make_config("tiny", flange_frame="object")


@pytest.mark.slow
def test_flange_space_policy_trains_and_drives_the_arm_through_ik(tmp_path):
    """A tiny flange-space policy trains a few steps and, deployed, commands arm joint targets
    whose flange pose is the ensembled flange target (the IK closes the loop)."""
    from policies.grasp_policy.controller import ObservationError, load_controller
    from policies.grasp_policy.rollout import rollout_policy
    from policies.grasp_policy.training import train

    root = make_dataset(tmp_path, n_episodes=2, seconds=1.0)
    train(
        make_config("tiny", action_space="flange", steps=5, successful_only=False),
        root,
        tmp_path / "run",
        progress=False,
    )
    controller = load_controller(tmp_path / "run")
    assert controller.ik is not None
    success, _ = rollout_policy(controller, "apple", "eval", 0, 0, max_seconds=0.3)
    assert success is False and controller.step == 9
    with pytest.raises(ObservationError, match=r"key 'ee_pose': expected an array of shape \(7,\), missing"):
        controller.act({"state": np.zeros(34), "point_cloud": np.zeros((512, 3))})


def test_turn_about_base_is_the_arm_turned_by_joint_one(tmp_path):
    """Turning a window about the base z axis equals turning fr3_joint1: the flange poses of the
    turned arm targets are the turned flange targets, the cloud turns rigidly about the base
    axis, the Handroid joints stay; the normaliser's statistics cover the turned windows."""
    from handroid_data.window_loader import WindowDataset, collate_windows
    from policies.grasp_policy.augment import random_turn, turn_about_base
    from policies.grasp_policy.flange_space import flange_targets
    from policies.grasp_policy.training import (
        add_anchor_array,
        add_flange_arrays,
        training_frames,
        window_stats,
    )

    cfg = make_config("tiny", action_space="flange", turn_augment=0.3)
    root = make_dataset(tmp_path, n_episodes=2, seconds=1.0)
    ds = WindowDataset(root, cfg.n_obs, cfg.horizon, action_offset=1 - cfg.n_obs)
    add_flange_arrays(ds)
    add_anchor_array(ds)
    batch = collate_windows([ds[3], ds[25]])
    angle = torch.tensor([0.3, -0.15])  # angles window_stats samples
    turned = turn_about_base(batch, angle)
    for b in range(2):
        arm = turned["action"][b, :, :7].numpy().astype(np.float64)
        np.testing.assert_allclose(flange_targets(arm), turned["action.flange"][b].numpy(), atol=2e-5)
        c, s = np.cos(float(angle[b])), np.sin(float(angle[b]))
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        cloud = batch["observation.point_cloud"][b].numpy()
        np.testing.assert_allclose(turned["observation.point_cloud"][b].numpy(), cloud @ rz.T, atol=1e-6)
        anchor = batch["observation.anchor"][b].numpy()
        np.testing.assert_allclose(turned["observation.anchor"][b].numpy(), rz @ anchor, atol=1e-6)
    torch.testing.assert_close(
        turned["observation.state"][..., 1:], batch["observation.state"][..., 1:].float()
    )
    torch.testing.assert_close(turned["action"][..., 7:], batch["action"][..., 7:].float())
    assert random_turn(batch, 0.0, None) is batch
    drawn = random_turn(batch, 0.3, torch.Generator().manual_seed(0))
    shift = (drawn["observation.state"][:, 0, 0] - batch["observation.state"][:, 0, 0]).abs()
    assert bool((shift > 0).all()) and bool((shift <= 0.3 + 1e-6).all())

    model = GraspPolicyModel(cfg)
    frames, _ = training_frames(ds, successful_only=False)
    stats = window_stats(model, ds, frames)
    net = model.network_action(turned["action"], turned["observation.anchor"], turned["action.flange"])
    net = net.reshape(-1, 36).numpy()
    assert (net >= stats["action"]["min"] - 1e-5).all() and (net <= stats["action"]["max"] + 1e-5).all()
    with pytest.raises(GraspConfigError, match=r"turn_augment: expected an angle in \[0, pi\] rad"):
        make_config("tiny", turn_augment=-0.1)


def test_resampled_cloud_is_a_jittered_bootstrap_shared_by_the_window_frames():
    """Each output point is an input point (the same index in every frame of the window) moved
    by at most three times the jitter per coordinate; windows draw their own indices; other keys
    are kept."""
    from policies.grasp_policy.augment import resample_cloud

    def nearest(points: torch.Tensor, cloud: torch.Tensor) -> torch.Tensor:
        """Distance (m) from each of ``points`` to the nearest point of ``cloud``, exactly."""
        return torch.cdist(points, cloud, compute_mode="donot_use_mm_for_euclid_dist").min(dim=1).values

    gen = torch.Generator().manual_seed(0)
    first = torch.rand(1, 1, 512, 3, generator=gen).expand(3, -1, -1, -1)  # three equal windows
    cloud = torch.cat([first, first + torch.tensor([0.01, -0.02, 0.03])], dim=1)  # frame 1: frame 0 moved
    batch = {"observation.point_cloud": cloud, "observation.state": torch.zeros(3, 2, 34)}
    out = resample_cloud(batch, 0.0, gen)["observation.point_cloud"]
    torch.testing.assert_close(out[:, 1] - out[:, 0], torch.tensor([0.01, -0.02, 0.03]).expand(3, 512, 3))
    for b in range(3):
        assert float(nearest(out[b, 0], cloud[b, 0]).max()) == 0.0
        assert 0.5 < len(torch.unique(out[b, 0], dim=0)) / 512 < 0.75  # a bootstrap: about 63 % distinct
    assert not torch.equal(out[0], out[1])
    jittered = resample_cloud(batch, 0.002, gen)
    assert jittered["observation.state"] is batch["observation.state"]
    moved = nearest(jittered["observation.point_cloud"][0, 0], cloud[0, 0])
    assert 0.0 < float(moved.max()) <= 0.002 * 3 * 3**0.5 + 1e-6
    with pytest.raises(GraspConfigError, match=r"cloud_jitter: expected a distance in \[0, 0.01\] m"):
        make_config("tiny", cloud_jitter=0.05)


def test_clock_input_is_the_frame_index_in_training_and_the_step_count_at_deployment(tmp_path):
    from handroid_data.window_loader import WindowDataset
    from policies.grasp_policy.controller import GraspController
    from policies.grasp_policy.training import add_clock_array

    ds = WindowDataset(make_dataset(tmp_path, n_episodes=1, seconds=1.0), 2, 16, action_offset=-1)
    add_clock_array(ds)
    clock = ds.get_batch([0, 5])["observation.clock"]
    assert clock.shape == (2, 2, 1) and clock[..., 0].tolist() == [
        [0.0, 0.0],
        [4.0, 5.0],
    ]  # padded as the state

    cfg = make_config("tiny", action_space="joint", clock_frames=3)
    assert cfg.net_state_dim == 35
    model = GraspPolicyModel(cfg)
    stats = {"observation.state": {"min": -np.ones(35), "max": np.ones(35)}}
    stats["action"] = {"min": -np.ones(34), "max": np.ones(34)}
    model.normalizer.set_stats(widened_stats(stats, 1e-3))
    seen = []
    original = model.predict_chunk

    def spy(states, cloud, generator=None, flange=None, clock=None, anchor=None):
        seen.append(clock[0, :, 0].tolist())
        assert model.network_state(states, cloud.mean(1), flange, clock)[0, :, -1].max() <= 3.0  # capped
        return original(states, cloud, generator, flange, clock, anchor)

    model.predict_chunk = spy
    controller = GraspController(model)
    obs = {"state": np.zeros(34, np.float32), "point_cloud": np.random.default_rng(0).random((512, 3))}
    for _ in range(5):
        controller.act(obs)
    assert seen == [[0, 0], [0, 1], [1, 2], [2, 3], [3, 4]]
    controller.reset()
    controller.act(obs)
    assert seen[-1] == [0, 0]
    with pytest.raises(GraspConfigError, match=r"clock_frames > 0: expected the clock"):
        model.network_state(torch.zeros(1, 2, 34), torch.zeros(1, 3), None)


@pytest.mark.slow
def test_task_head_learns_to_name_the_object_from_the_cloud(tmp_path):
    """Two episodes of two objects (different clouds): the auxiliary cross-entropy falls from
    about ln 2 toward zero, is logged beside the denoising loss, and the head is not saved."""
    from policies.grasp_policy.training import train

    root = make_dataset(tmp_path, n_episodes=2, seconds=1.0, objects=("apple", "sheep"))
    cfg = make_config("tiny", steps=60, lr=3e-3, task_loss_weight=1.0)
    train(cfg, root, tmp_path / "run", progress=False)
    curves = json.loads((tmp_path / "run" / "loss.json").read_text())
    assert len(curves["task_loss"]) == len(curves["loss"]) == 60
    assert np.mean(curves["task_loss"][:5]) > 0.4 and np.mean(curves["task_loss"][-10:]) < 0.05
    loaded = GraspPolicyModel.load(tmp_path / "run")
    assert not [k for k in loaded.state_dict() if "task" in k]


def test_radial_frame_makes_the_policy_turn_with_the_scene(tmp_path):
    """With ``radial_frame`` a window and the same window turned about the base z axis reach the
    network as the same numbers, so the predicted flange chunk turns with the scene exactly."""
    from handroid_data.window_loader import WindowDataset, collate_windows
    from policies.grasp_policy.augment import turn_about_base, turn_flange
    from policies.grasp_policy.training import add_anchor_array, add_flange_arrays, window_stats

    cfg = make_config("tiny", radial_frame=True)
    ds = WindowDataset(
        make_dataset(tmp_path, n_episodes=2, seconds=1.0), cfg.n_obs, cfg.horizon, 1 - cfg.n_obs
    )
    add_flange_arrays(ds)
    add_anchor_array(ds)
    model = GraspPolicyModel(cfg).eval()
    model.normalizer.set_stats(window_stats(model, ds, np.arange(len(ds))))
    batch = collate_windows([ds[4], ds[len(ds) - 3]])
    turned = turn_about_base(batch, torch.tensor([0.4, -0.25]))
    a, b = model.radial(batch), model.radial(turned)
    for key in ("observation.point_cloud", "observation.flange", "action.flange", "observation.anchor"):
        torch.testing.assert_close(a[key], b[key], atol=2e-5, rtol=0)
    assert float(a["observation.anchor"][:, 1].abs().max()) < 1e-6  # the object on the frame's x axis

    obs = [batch["observation.state"], batch["observation.point_cloud"][:, -1]]
    obs_turned = [turned["observation.state"], turned["observation.point_cloud"][:, -1]]
    chunks = [
        model.predict_chunk(
            s, c, torch.Generator().manual_seed(5), w["observation.flange"], anchor=w["observation.anchor"]
        )
        for (s, c), w in ((obs, batch), (obs_turned, turned))
    ]
    expected = turn_flange(chunks[0][..., :9], torch.tensor([0.4, -0.25]))
    torch.testing.assert_close(chunks[1][..., :9], expected, atol=2e-4, rtol=0)
    torch.testing.assert_close(chunks[1][..., 9:], chunks[0][..., 9:], atol=2e-4, rtol=0)
    with pytest.raises(
        GraspConfigError, match=r"radial_frame: expected action_space 'flange' with flange_frame"
    ):
        make_config("tiny", radial_frame=True, flange_frame="current")
