"""The velocity policy: training with resume, the policy folder and controller, the eval CLI on a
tiny budget writing the documented results, and the errors bad inputs get."""

from __future__ import annotations

import json

import numpy as np
import pytest

from envs.robot import ImuReading, RobotState
from envs.velocity_env import VelocityEnv
from handroid_data.cli import main
from policies.rl_training import PolicyFolderError, TrainSettings
from policies.velocity.evaluate import parse_commands
from policies.velocity.policy import VelocityController, VelocityPolicy
from policies.velocity.training import train


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "velocity"
    train(out, TrainSettings(num_envs=16, iterations=2, save_every=1), progress=False)
    return out


def test_training_writes_a_policy_folder_and_resumes(trained):
    for name in ("policy.pt", "config.json", "curve.json", "curve.png", "checkpoints/last.pt"):
        assert (trained / name).is_file(), name
    config = json.loads((trained / "config.json").read_text())
    assert config["task"]["rewards"]["lin_vel"] == [2.0, 0.16] and config["task"]["actor_imu"] is True
    train(trained, TrainSettings(num_envs=16, iterations=3, save_every=1), resume=True, progress=False)
    assert [r["iteration"] for r in json.loads((trained / "curve.json").read_text())] == [0, 1, 2]


def test_controller_observation_and_action_equal_the_envs(trained):
    policy = VelocityPolicy.load(trained)
    env = VelocityEnv(2, policy.task, seed=3, nthread=1)
    obs = env.get_observations()["policy"].numpy()
    expected = policy(obs)
    controller = VelocityController(policy)
    controller.command = env.command[0].copy()
    sim = env.sim
    state = RobotState(
        time=0.0,
        embodiment="humanoid",
        position=sim.joint_pos[0].copy(),
        velocity=sim.joint_vel[0].copy(),
        effort=np.zeros(27),
        imu={"torso": ImuReading(sim.imu_quat[0].copy(), sim.imu_gyro[0].copy(), np.zeros(3))},
    )
    targets = controller.targets(state)
    np.testing.assert_allclose(controller.action[0], expected[0], atol=1e-5)
    np.testing.assert_allclose(targets, env._joint_targets(expected)[0], atol=1e-6)


def test_eval_cli_writes_the_documented_results(trained, tmp_path, capsys):
    out = tmp_path / "eval"
    args = ["eval", "velocity", "--policy", str(trained), "--commands", "0.2,0,0;0,0,0.5"]
    assert main([*args, "--episodes", "1", "--seconds", "2.5", "--out", str(out), "--record"]) == 0
    payload = json.loads((out / "results.json").read_text())
    assert [r["command"] for r in payload["commands"]] == [[0.2, 0.0, 0.0], [0.0, 0.0, 0.5]]
    for row in payload["commands"]:
        for key in ("episodes", "falls", "velocity_error_m_s", "yaw_rate_error_rad_s", "step_frequency_hz"):
            assert key in row, key
        assert row["episodes"] == 1 and row["falls"] in (0, 1)
    assert "7919002" in payload["eval_seeds"]
    assert (out / "velocity.png").is_file() and (out / "velocity_c0_000.mcap").is_file()
    assert "velocity error m/s" in capsys.readouterr().out
    assert main(["mcap", "info", str(out / "velocity_c0_000.mcap")]) == 0


def test_bad_inputs_get_clear_errors(tmp_path, capsys):
    with pytest.raises(PolicyFolderError, match="expected three numbers vx,vy,wz"):
        parse_commands("0.2,0")
    with pytest.raises(PolicyFolderError, match="not a velocity policy folder: policy.pt is missing"):
        VelocityPolicy.load(tmp_path)
    code = main(["eval", "velocity", "--policy", str(tmp_path), "--out", str(tmp_path / "e")])
    assert code == 2 and "not a velocity policy folder" in capsys.readouterr().err
    assert main(["train", "velocity", "--out", str(tmp_path / "v"), "--envs", "0"]) == 2
    assert "--envs: expected an integer >= 1" in capsys.readouterr().err


def test_a_checkpoint_exports_as_a_policy_folder_naming_its_iteration(trained, tmp_path):
    from policies.rl_training import export_policy

    out = tmp_path / "exported"
    export_policy(trained / "checkpoints" / "last.pt", out)
    config = json.loads((out / "config.json").read_text())
    assert config["exported_from"]["checkpoint"] == "last.pt" and config["exported_from"]["iteration"] >= 2
    assert VelocityPolicy.load(out).task == VelocityPolicy.load(trained).task
