"""Distillation through data: the recorded teacher labels are the teacher's outputs on the
recorded observations, the dataset holds them, the student's live windows equal the dataset's,
behaviour cloning lowers the held-out loss, a DAgger round appends episodes without touching the
earlier ones, the student evaluates like a teacher, and bad inputs get named errors."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from envs.robot import ImuReading, RobotState
from envs.velocity_task import DEFAULT_POSE, VelocityConfig
from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from handroid_data.feature_keys import ACTION, JOINT_COMMANDS, STATE, VELOCITY_COMMAND, imu_key
from handroid_data.window_loader import WindowDataset
from policies.distill.dataset import DISTILL_META, collect, read_distill_meta
from policies.distill.rollout import RolloutSettings, record_rollouts
from policies.distill.student import (
    Student,
    StudentConfig,
    StudentController,
    StudentError,
    StudentNet,
    student_input,
)
from policies.distill.training import DaggerSettings, dataset_tensors, train_distill
from policies.rl_training import TrainSettings
from policies.velocity.evaluate import sent_action
from policies.velocity.policy import VelocityPolicy
from policies.velocity.training import train

FAST = StudentConfig(history=3, hidden=(32,), epochs=8, dagger_epochs=2, batch_size=64)


@pytest.fixture(scope="module")
def teacher(tmp_path_factory) -> Path:
    """A velocity policy folder as `handroid train velocity` writes it (two PPO iterations)."""
    out = tmp_path_factory.mktemp("teacher") / "velocity"
    train(out, TrainSettings(num_envs=8, iterations=2, save_every=1), progress=False)
    return out


@pytest.fixture(scope="module")
def collected(teacher, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("distill") / "collect"
    code = main(["distill", "collect", "--teacher", str(teacher), "--episodes", "3", "--seconds", "1.0",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    return out


def _state(t: float, q, qd, quat, gyro) -> RobotState:
    imu = {"torso": ImuReading(quat=quat, angular_velocity=gyro, linear_acceleration=np.zeros(3))}
    return RobotState(time=t, embodiment="humanoid", position=q, velocity=qd, effort=np.zeros(27), imu=imu)


def test_recorded_labels_are_the_teachers_outputs_on_the_recorded_observations(teacher, collected):
    from envs.velocity_task import actor_observation, joint_targets

    policy = VelocityPolicy.load(teacher)
    first = sorted((collected / "recordings" / "round_0").glob("*.mcap"))[0]
    reader = EpisodeReader(first)
    t, q, qd, _ = reader.joint_states()
    _, sent = reader.joint_commands()
    _, label = reader.teacher_joint_commands()
    _, command = reader.velocity_commands()
    _, quat, gyro, _ = reader.imu("torso")
    assert len(t) == 50 and np.array_equal(label, sent)  # the teacher drove: its labels were sent
    previous = np.zeros((len(t), 9))
    previous[1:] = [sent_action(policy.task, s) for s in sent[:-1]]
    obs = actor_observation(policy.task, command, q, qd, previous, gyro, quat, np.arange(len(t)))
    np.testing.assert_allclose(joint_targets(policy.task, policy(obs)), label, atol=1e-6)
    # The dataset: one frame per control period, the labels as the action, the sent targets beside.
    windows = WindowDataset(collected / "dataset", n_obs=1, horizon=1)
    ep = windows.arrays["episode_index"] == 0
    np.testing.assert_allclose(windows.arrays[ACTION][ep], label, atol=1e-6)
    np.testing.assert_allclose(windows.arrays[JOINT_COMMANDS][ep], sent, atol=1e-6)
    np.testing.assert_allclose(windows.arrays[STATE][ep], q, atol=1e-6)
    np.testing.assert_allclose(windows.arrays[VELOCITY_COMMAND][ep], command, atol=1e-6)
    np.testing.assert_allclose(windows.arrays["timestamp"][ep], np.arange(50) / 50.0, atol=1e-6)
    meta = read_distill_meta(collected / "dataset")
    assert meta["teacher"] == str(teacher.resolve()) and meta["rounds"][0]["episodes"] == 3


def test_the_students_live_windows_equal_the_datasets(teacher, collected, tmp_path):
    """A student drives and is recorded; run on the dataset's windows of that recording, it gives
    back what it sent live (so training and deployment see the same inputs)."""
    policy = VelocityPolicy.load(teacher)
    cfg = FAST.resolved(policy.task)
    x, y, _ = dataset_tensors(collected / "dataset", cfg, policy.task.gait_period, 50.0)
    net = StudentNet(x.shape[1], y.shape[1], cfg.hidden)
    net.set_normalization(x, y)
    student = Student(cfg, net.eval(), policy.task.gait_period, policy.task)
    rollouts = record_rollouts(teacher, tmp_path / "rec", RolloutSettings(1, 0.6), StudentController(student))
    from handroid_data.convert import convert

    assert convert(rollouts.files, tmp_path / "ds", fps=50, progress=False).written
    x_live, _, _ = dataset_tensors(tmp_path / "ds", cfg, policy.task.gait_period, 50.0)
    _, sent = EpisodeReader(rollouts.files[0]).joint_commands()
    with_dataset_windows = net(x_live).detach().numpy()
    np.testing.assert_allclose(with_dataset_windows, sent, atol=1e-5)


def test_behaviour_cloning_then_a_dagger_round(collected, tmp_path):
    import shutil

    dataset = tmp_path / "dataset"
    shutil.copytree(collected / "dataset", dataset)
    before = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in (dataset / "data").rglob("*.parquet")}
    out = tmp_path / "student"
    student = train_distill(
        dataset, FAST, out, DaggerSettings(rounds=1, episodes=2, seconds=0.6), log=lambda s: None
    )
    stages = student.record["stages"]
    assert [s["stage"] for s in stages] == ["bc", "dagger_1"]
    assert stages[1]["episodes"] == stages[0]["episodes"] + 2 and stages[1]["rollouts"]["episodes"] == 2
    curve = json.loads((out / "curve.json").read_text())
    bc = [r for r in curve if r["stage"] == "bc"]
    assert bc[0]["before"] and len(bc) == FAST.epochs + 1
    # The fit learnt something real: the held-out episode's loss fell by a quarter or more (8
    # epochs on 3 one-second episodes of a 2-iteration teacher: 0.38 -> 0.25 here).
    assert bc[-1]["validation_loss"] < 0.75 * bc[0]["validation_loss"]
    # The earlier episodes' files are untouched; the new ones are in new files.
    after = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in (dataset / "data").rglob("*.parquet")}
    assert all(after[p] == h for p, h in before.items()) and len(after) > len(before)
    meta = json.loads((dataset / DISTILL_META).read_text())
    assert [r["kind"] for r in meta["rounds"]] == ["collect", "dagger"] and meta["next_episode"] == 5
    for folder in (out, out / "bc"):
        loaded = Student.load(folder)
        assert loaded.cfg == FAST.resolved(loaded.task) and (folder / "student.pt").is_file()
    assert (out / "curve.png").is_file() and len(list((out / "dagger" / "round_1").glob("*.mcap"))) == 2


def test_the_student_is_evaluated_like_a_teacher(collected, tmp_path, capsys):
    out = tmp_path / "student"
    cfg = tmp_path / "student.json"
    cfg.write_text(json.dumps({"history": 2, "hidden": [16], "epochs": 1}))
    assert main(["train", "distill", "--dataset", str(collected / "dataset"), "--student", str(cfg),
                 "--out", str(out)]) == 0  # fmt: skip
    code = main(["eval", "velocity", "--policy", str(out), "--commands", "0.1,0,0", "--episodes", "1",
                 "--seconds", "2.5", "--out", str(tmp_path / "eval")])  # fmt: skip
    assert code == 0
    row = json.loads((tmp_path / "eval" / "results.json").read_text())["commands"][0]
    assert row["episodes"] == 1 and {"velocity_error_m_s", "falls", "step_frequency_hz"} <= set(row)
    # `handroid sim` plays a command schedule with it (the file's clock: simulated ticks).
    schedule = tmp_path / "commands.csv"
    schedule.write_text("0,0.1,0,0\n1,0,0,0.3\n2,0,0,0\n")
    capsys.readouterr()
    assert main(["sim", "--scene", "humanoid", "--policy", str(out), "--commands", str(schedule)]) == 0
    assert "(student) on sim: 101 ticks" in capsys.readouterr().out


def test_bad_inputs_get_named_errors(collected, teacher, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"histroy": 3}))
    with pytest.raises(StudentError, match=r"bad.json: field 'histroy': unknown; expected one of"):
        StudentConfig.from_file(bad)
    with pytest.raises(StudentError, match="history: out of range"):
        StudentConfig(history=0)
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "meta").mkdir()
    with pytest.raises(StudentError, match=r"handroid_distill.json: missing; expected a dataset from"):
        read_distill_meta(plain)
    assert main(["train", "distill", "--dataset", str(plain), "--out", str(tmp_path / "s")]) == 2
    assert "handroid_distill.json: missing" in capsys.readouterr().err
    assert (
        main(["distill", "collect", "--teacher", str(teacher), "--episodes", "0", "--out", str(tmp_path)])
        == 2
    )
    assert "--episodes: expected an integer >= 1" in capsys.readouterr().err
    assert (
        main(
            [
                "distill",
                "collect",
                "--teacher",
                str(tmp_path),
                "--episodes",
                "1",
                "--out",
                str(tmp_path / "c"),
            ]
        )
        == 2
    )
    assert "not a teacher policy folder: config.json is missing" in capsys.readouterr().err
    with pytest.raises(StudentError, match="not a student folder"):
        Student.load(tmp_path)
    with pytest.raises(StudentError, match="already exists"):
        collect(teacher, collected, RolloutSettings(1, 0.5))


def test_the_students_previous_targets_are_the_teachers_controlled_joints():
    thirteen = VelocityConfig.from_dict(
        json.loads((Path(__file__).resolve().parents[1] / "assets/tasks/velocity_13_joints.json").read_text())
    )
    cfg = FAST.resolved(thirteen)
    assert cfg.target_roles == thirteen.controlled and FAST.resolved(VelocityConfig()).target_roles[1] == (
        "left_hip_pitch"
    )
    assert cfg.resolved(VelocityConfig()) is cfg  # an explicit choice is kept
    h = cfg.history
    windows = {
        STATE: np.zeros((1, h + 1, 27)),
        imu_key("torso"): np.tile([1.0, 0, 0, 0, 0, 0, 0, 0, 0, 9.81], (1, h + 1, 1)),
        JOINT_COMMANDS: np.tile(DEFAULT_POSE, (1, h + 1, 1)),
        f"{JOINT_COMMANDS}_is_pad": np.zeros((1, h + 1), bool),
        VELOCITY_COMMAND: np.zeros((1, h + 1, 3)),
        "timestamp": np.zeros(1),
    }
    x13, x9 = student_input(cfg, windows, 0.6), student_input(FAST.resolved(VelocityConfig()), windows, 0.6)
    assert x13.shape[1] - x9.shape[1] == 4 * h
    windows[JOINT_COMMANDS][0, 0, thirteen.controlled_joints[2]] += 0.1  # the left thigh yaw
    changed = student_input(cfg, windows, 0.6) - x13
    assert torch.count_nonzero(changed) == 1 and torch.isclose(changed.sum(), torch.tensor(0.1))
    nine = FAST.resolved(VelocityConfig())
    assert torch.equal(student_input(nine, windows, 0.6), x9)  # the thigh yaw is not one of the nine
    with pytest.raises(StudentError, match="target_roles: unresolved"):
        student_input(FAST, windows, 0.6)


def test_the_shipped_teacher_and_student_load_and_run_a_period():
    from envs.sim_robot import SimRobot
    from policies.deploy import load_policy
    from policies.velocity.evaluate import load_controller

    root = Path(__file__).resolve().parents[1] / "assets" / "policies"
    assert load_policy(root / "velocity").kind == "velocity"
    assert load_policy(root / "velocity_student").kind == "student"
    folders = (root / "velocity", root / "velocity_student", root / "velocity_student" / "bc")
    for folder in (*folders, root / "velocity_9joints"):
        controller, task = load_controller(folder)
        robot = SimRobot("humanoid", control_hz=task.control_hz)
        state = robot.reset()
        controller.reset(state)
        controller.command = np.array([0.2, 0.0, 0.0])
        targets = controller.targets(state)
        assert targets.shape == (27,) and np.all(np.isfinite(targets)), folder
        if "student" not in folder.parts[-1] and folder.name != "bc":  # a teacher: the others hold
            moved = np.flatnonzero(np.abs(targets - DEFAULT_POSE) > 1e-9)
            assert set(moved.tolist()) <= set(task.controlled_joints.tolist()), folder
