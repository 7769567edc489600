"""Training the grasp policy under a perturbation (issue 29, ``train grasp --randomize``): the
pose-estimate error moves each window's cloud and anchor rigidly by errors of the stated spread
and leaves the truth (states, actions) alone; the config keeps it; the CLI sets it from a
preset and names what a dataset must bring instead; ``collect grasp --perturb`` parses."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from test_grasp_policy_common import make_dataset

from handroid_data.cli import main
from handroid_data.feature_keys import ACTION, POINT_CLOUD, STATE
from policies.grasp_policy.augment import pose_estimate_error
from policies.grasp_policy.batch_keys import ANCHOR
from policies.grasp_policy.config import GraspConfigError, GraspPolicyConfig, make_config


def _batch(b: int = 400) -> dict:
    gen = torch.Generator().manual_seed(0)
    cloud = 0.03 * torch.randn(b, 2, 64, 3, generator=gen) + torch.tensor([0.5, 0.1, 0.05])
    return {
        POINT_CLOUD: cloud,
        ANCHOR: cloud[:, 0].mean(dim=1),
        STATE: torch.randn(b, 2, 34, generator=gen),
        ACTION: torch.randn(b, 16, 34, generator=gen),
    }


def test_the_pose_error_is_rigid_of_the_stated_spread_and_leaves_the_truth_alone():
    batch = _batch()
    assert pose_estimate_error(batch, 0.0, 0.0, None) is batch
    gen = torch.Generator().manual_seed(1)
    out = pose_estimate_error(batch, 0.003, math.radians(2.0), gen)
    for key in (STATE, ACTION):
        assert out[key] is batch[key]
    # rigid: every window's pairwise distances, over both frames, are kept
    before, after = batch[POINT_CLOUD].flatten(1, 2).double(), out[POINT_CLOUD].flatten(1, 2).double()
    torch.testing.assert_close(torch.cdist(after, after), torch.cdist(before, before), atol=1e-5, rtol=0)
    # the anchor moves with its window's cloud (it is the first frame's centre at deployment)
    torch.testing.assert_close(out[ANCHOR], out[POINT_CLOUD][:, 0].mean(dim=1), atol=1e-5, rtol=0)
    # translation alone: the centre's displacement has the stated spread per axis
    moved = pose_estimate_error(batch, 0.003, 0.0, torch.Generator().manual_seed(2))
    shift = (moved[POINT_CLOUD] - batch[POINT_CLOUD]).mean(dim=(1, 2))
    assert shift.std(dim=0).numpy() == pytest.approx([0.003] * 3, rel=0.15)
    # rotation alone: about the bounding-box centre by angles of the stated spread
    turned = pose_estimate_error(batch, 0.0, math.radians(2.0), torch.Generator().manual_seed(3))
    first = batch[POINT_CLOUD][:, 0]
    centre = 0.5 * (first.amin(dim=1) + first.amax(dim=1))
    a = (first - centre[:, None]).double().numpy()
    c = (turned[POINT_CLOUD][:, 0] - centre[:, None]).double().numpy()
    angles = []
    for x, y in zip(a, c, strict=True):  # the best rotation x -> y (Kabsch), its angle
        u, _, vt = np.linalg.svd(x.T @ y)
        r = (u @ vt).T
        angles.append(math.acos(min(1.0, (np.trace(r) - 1.0) / 2.0)))
    # a rotation vector with sigma per axis: its angle's RMS is sqrt(3) sigma
    rms = math.sqrt(np.mean(np.square(angles)))
    assert rms == pytest.approx(math.sqrt(3.0) * math.radians(2.0), rel=0.15)


def test_the_config_keeps_the_pose_error_and_old_checkpoints_have_none():
    cfg = make_config("tiny", pose_error_mm=3.0, pose_error_deg=2.0)
    again = GraspPolicyConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert (again.pose_error_mm, again.pose_error_deg) == (3.0, 2.0)
    old = {k: v for k, v in cfg.to_dict().items() if not k.startswith("pose_error")}
    assert GraspPolicyConfig.from_dict(old).pose_error_mm == 0.0
    with pytest.raises(GraspConfigError, match=r"pose_error_deg: expected a value in \[0, 45\], got 90"):
        make_config("tiny", pose_error_deg=90.0)


def test_train_grasp_randomize_sets_the_pose_error_and_names_what_it_cannot(tmp_path, capsys):
    root = make_dataset(tmp_path, n_episodes=2, seconds=1.0)
    out = tmp_path / "run"
    args = ["--config", "tiny", "--action-space", "joint", "--steps", "2", "--no-progress"]
    code = main(
        ["train", "grasp", "--dataset", str(root), "--out", str(out), "--randomize", "realistic", *args]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "mass_scale" in text and "handroid collect grasp --perturb realistic" in text
    from envs.grasp_perturbation import PRESETS

    saved = json.loads((out / "config.json").read_text())
    saved = saved.get("policy", saved)
    assert saved["pose_error_mm"] == PRESETS["realistic"].pose_pos_mm > 0
    assert saved["pose_error_deg"] == PRESETS["realistic"].pose_rot_deg > 0
    code = main(["train", "grasp", "--dataset", str(root), "--out", str(tmp_path / "r2"),
                 "--randomize", "mass_scale=0.8:1.2"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "expected a pose-estimate error" in err and "collect grasp --perturb" in err
    code = main(["collect", "grasp", "--out", str(tmp_path / "c"), "--perturb", "nonsense"])
    assert code == 2 and "--perturb: unknown preset 'nonsense'" in capsys.readouterr().err
