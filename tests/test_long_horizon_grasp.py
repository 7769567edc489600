"""The long-horizon scene's bottle grasp as data: the bottle's cloud, the grasp policy's
observation, recorded scripted demonstrations and their dataset, the policy-driven grasp."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from envs.long_horizon_scene import BOTTLE, LongHorizonLayout
from envs.long_horizon_sim import LongHorizonSim
from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from policies.long_horizon.phases import ProgramConfig, run_episode
from policies.long_horizon.start_states import nominal_start

pytestmark = pytest.mark.usefixtures("one_thread")


def test_the_bottle_cloud_lies_on_its_surface_and_moves_with_it() -> None:
    points = BOTTLE.sample_points(512, seed=3)
    assert points.shape == (512, 3) and points.dtype == np.float32
    radial = np.hypot(points[:, 0], points[:, 1])
    on_side = np.isclose(radial, BOTTLE.radius, atol=2e-4)  # a 48-gon inside the circle
    on_caps = np.isclose(points[:, 2], 0.0, atol=1e-6) | np.isclose(points[:, 2], BOTTLE.height, atol=1e-6)
    assert np.all(on_side | (on_caps & (radial <= BOTTLE.radius + 1e-6)))
    assert on_side.mean() > 0.6  # the side is 4.8 times the caps' area
    assert np.array_equal(points, BOTTLE.sample_points(512, seed=3))

    sim = LongHorizonSim(LongHorizonLayout.from_seed(5), cloud_seed=3)
    nominal_start(sim, "pick_place")
    obs = sim.grasp_observation()
    assert {k: v.shape for k, v in obs.items()} == {
        "state": (34,), "point_cloud": (512, 3), "object_pose": (7,), "ee_pose": (7,)
    }  # fmt: skip
    state = sim.read_state()
    np.testing.assert_allclose(obs["state"], np.concatenate([state.arm_position, state.position]), atol=1e-6)
    np.testing.assert_allclose(obs["point_cloud"] - obs["object_pose"][:3], points, atol=1e-6)  # upright
    np.testing.assert_allclose(obs["object_pose"][:2], sim.layout.bottle_xy, atol=1e-3)


def test_a_recorded_grasp_demonstration_converts_to_the_grasp_policy_dataset(tmp_path, capsys) -> None:
    """``handroid task long-horizon-grasps``: the scripted grasp lifts the bottle; the episode
    holds its cloud every period and converts into the features ``handroid train grasp`` reads,
    the actions being the arm's and the hand's recorded targets."""
    code = main(
        ["task", "long-horizon-grasps", "--episodes", "1", "--seed", "1000", "--out", str(tmp_path / "d")]
    )
    assert code == 0, capsys.readouterr().out
    assert "recorded 1 grasps (1 lifted)" in capsys.readouterr().out
    info = json.loads((tmp_path / "d" / "dataset" / "meta" / "info.json").read_text())
    shapes = {k: v["shape"] for k, v in info["features"].items()}
    assert shapes["observation.state"] == [34] and shapes["action"] == [34]
    assert shapes["observation.point_cloud"] == [512, 3] and info["fps"] == 50
    assert info["total_episodes"] == 1 and 8.5 * 50 <= info["total_frames"] <= 11 * 50
    times, clouds = EpisodeReader(tmp_path / "d" / "episodes" / "seed_1000.mcap").points()
    assert len(times) >= 8.5 * 50 and clouds.shape[1:] == (512, 3)
    sidecar = (tmp_path / "d" / "dataset" / "meta" / "handroid_episodes.jsonl").read_text().splitlines()
    assert json.loads(sidecar[0])["success"] is True
    assert main(["task", "long-horizon-grasps", "--episodes", "0", "--out", str(tmp_path / "e")]) == 2


def _untrained_policy(folder):
    from policies.grasp_policy.config import make_config
    from policies.grasp_policy.model import GraspPolicyModel
    from policies.grasp_policy.normalizer import widened_stats

    model = GraspPolicyModel(make_config("tiny", action_space="joint"))
    stats = {k: {"min": -np.ones(34), "max": np.ones(34)} for k in ("observation.state", "action")}
    model.normalizer.set_stats(widened_stats(stats, 1e-3))
    model.save(folder)
    return folder


def test_a_policy_grasp_that_does_not_lift_the_bottle_fails_the_phase(tmp_path) -> None:
    """The policy drives for policy_grasp_s, then the phase checks the bottle is in the hand:
    an untrained policy (0.3 s of driving) leaves it on the floor and the phase says so; the
    recording holds the policy's task event and the cloud."""
    policy = _untrained_policy(tmp_path / "policy")
    pick = replace(ProgramConfig().pick_place, grasp_policy=policy, policy_grasp_s=0.3)
    result, _ = run_episode(2, tmp_path / "e.mcap", ProgramConfig(pick_place=pick), start_at="pick_place")
    assert not result.success
    assert result.reason.startswith("phase pick_place failed: the bottle is not in the hand after the lift")
    reader = EpisodeReader(tmp_path / "e.mcap")
    assert len(reader.points()[0]) >= 0.3 * 50
    _, arm = reader.arm_joint_commands()  # the policy's arm targets move at most 0.04 rad a period
    assert np.abs(np.diff(arm[:15], axis=0)).max() <= 0.04 + 1e-9
    assert any(e.get("text") == "grasp the bottle (diffusion grasp policy)" for e in reader.events())
    scripted = replace(pick, grasp_policy=None)
    assert math.isclose(scripted.action_s - pick.action_s, 8.5 - 0.3)  # the policy replaces steps 1-4


def test_the_grasp_policy_option_names_a_bad_folder(tmp_path, capsys) -> None:
    code = main(["task", "long-horizon", "--out", str(tmp_path / "o"), "--grasp-policy", str(tmp_path)])
    assert code == 2
    assert "--grasp-policy" in capsys.readouterr().err


@pytest.mark.slow
def test_the_shipped_grasp_policy_picks_the_bottle_and_the_place_follows() -> None:
    """``assets/policies/grasp_long_horizon`` (the default) on development layout 5, from
    ``pick_place``'s start: it lifts the bottle, the scripted carry puts it into the box
    (about 25 s of CPU)."""
    from policies.long_horizon.pick_place import SHIPPED_GRASP_POLICY

    assert ProgramConfig().pick_place.grasp_policy == SHIPPED_GRASP_POLICY
    result, _ = run_episode(5, start_at="pick_place")
    assert result.success, result.reason
