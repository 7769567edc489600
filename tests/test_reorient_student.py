"""The reorientation student distilled through data: it sees no object state, the recorded labels
are the teacher's, its live windows equal the dataset's, behaviour cloning and a DAgger round
learn something real, the eval CLI compares it with its teacher, it is a LeRobot policy type, and
bad inputs get named errors."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from envs.reorient_scene import GRASP_POSE, HAND
from envs.reorient_task import ReorientConfig
from handroid_data.cli import main
from handroid_data.convert import convert
from handroid_data.episode_reader import EpisodeReader
from handroid_data.feature_keys import ACTION, JOINT_COMMANDS, STATE
from handroid_data.window_loader import WindowDataset
from policies.distill.dataset import read_distill_meta
from policies.distill.rollout import RolloutSettings, record_rollouts
from policies.distill.skill import SKILLS
from policies.distill.student import (
    Student,
    StudentConfig,
    StudentController,
    StudentError,
    StudentNet,
    student_input,
)
from policies.distill.training import DaggerSettings, dataset_tensors, train_distill

ASSETS = Path(__file__).resolve().parents[1] / "assets" / "policies"
TEACHER = ASSETS / "reorient"
REORIENT = SKILLS["reorient"]
FAST = StudentConfig(
    skill="reorient", imus=(), command=False, clock=False, history=3, hidden=(32,), epochs=8,
    dagger_epochs=2, batch_size=64,
)  # fmt: skip


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def collected(tmp_path_factory) -> Path:
    """`handroid distill collect` of the shipped teacher: 3 episodes of 1 s."""
    out = tmp_path_factory.mktemp("distill") / "collect"
    code = main(["distill", "collect", "--teacher", str(TEACHER), "--episodes", "3", "--seconds", "1.0",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    return out


def test_the_student_sees_no_object_state(collected):
    """Its default observation set is the paper's: hand joint positions and its own previous
    targets; the dataset has the cube's pose, the student's input does not change with it."""
    task = ReorientConfig()
    cfg = StudentConfig.for_skill(REORIENT).resolved(task)
    assert cfg.features() == [STATE, JOINT_COMMANDS]
    assert cfg.target_roles == tuple(REORIENT.default_roles) and len(cfg.target_roles) == 20
    windows = WindowDataset(collected / "dataset", n_obs=cfg.history + 1, horizon=1)
    assert "observation.object_pose" in windows.features  # recorded, for viewing, not read
    batch = windows.get_batch(np.arange(4))
    x = student_input(cfg, batch, None)
    assert x.shape == (4, 2 * 20 * cfg.history)
    moved = {**batch, "observation.object_pose": batch["observation.object_pose"] + 1.0}
    assert torch.equal(student_input(cfg, moved, None), x)
    # the joint positions it reads are the hand's, relative to the grasp pose
    q = torch.as_tensor(batch[STATE][:, -cfg.history :])
    expected = (q[..., HAND] - torch.as_tensor(GRASP_POSE[HAND])).flatten(1).float()
    torch.testing.assert_close(x[:, : 20 * cfg.history], expected)


def test_recorded_labels_are_the_teachers_and_the_dataset_holds_them(collected):
    first = sorted((collected / "recordings" / "round_0").glob("*.mcap"))[0]
    reader = EpisodeReader(first)
    t, q, _, _ = reader.joint_states()
    _, sent = reader.joint_commands()
    _, label = reader.teacher_joint_commands()
    assert reader.metadata["embodiment"] == "hand" and len(t) == 30
    assert np.array_equal(label, sent)  # the teacher drove: its labels were sent
    np.testing.assert_allclose(
        sent[:, [i for i in range(27) if i not in HAND]],
        np.broadcast_to(np.delete(GRASP_POSE, HAND), (30, 7)),
    )  # fmt: skip  (the paper's fixed joints held)
    windows = WindowDataset(collected / "dataset", n_obs=1, horizon=1)
    ep = windows.arrays["episode_index"] == 0
    np.testing.assert_allclose(windows.arrays[ACTION][ep], label, atol=1e-6)
    np.testing.assert_allclose(windows.arrays[STATE][ep], q, atol=1e-6)
    meta = read_distill_meta(collected / "dataset")
    assert meta["skill"] == "reorient" and meta["teacher"] == str(TEACHER.resolve())
    assert meta["task"]["control_hz"] == 30.0 and windows.fps == 30


def test_the_students_live_windows_equal_the_datasets(collected, tmp_path):
    """A student drives (the teacher labels); run on the dataset's windows of that recording, it
    gives back what it sent live, on the hand joints (the held joints are sent as the grasp)."""
    task = ReorientConfig.from_dict(read_distill_meta(collected / "dataset")["task"])
    cfg = FAST.resolved(task)
    x, y, _ = dataset_tensors(collected / "dataset", cfg, None, 30.0)
    net = StudentNet(x.shape[1], y.shape[1], cfg.hidden)
    net.set_normalization(x, y)
    student = Student(cfg, net.eval(), None, task)
    rollouts = record_rollouts(TEACHER, tmp_path / "rec", RolloutSettings(1, 0.5), StudentController(student))
    assert convert(rollouts.files, tmp_path / "ds", fps=30, progress=False).written
    x_live, _, _ = dataset_tensors(tmp_path / "ds", cfg, None, 30.0)
    reader = EpisodeReader(rollouts.files[0])
    _, sent = reader.joint_commands()
    _, label = reader.teacher_joint_commands()
    out = net(x_live).detach().numpy()
    np.testing.assert_allclose(out[:, HAND], sent[:, HAND], atol=1e-5)
    assert not np.allclose(label, sent, atol=1e-3)  # the teacher labelled; the student drove


def test_behaviour_cloning_then_a_dagger_round_and_the_eval_cli(collected, tmp_path, capsys):
    import shutil

    dataset = tmp_path / "dataset"
    shutil.copytree(collected / "dataset", dataset)
    out = tmp_path / "student"
    cfg = dataclasses.replace(FAST, epochs=40)
    student = train_distill(
        dataset, cfg, out, DaggerSettings(rounds=1, episodes=1, seconds=0.5), log=lambda s: None
    )
    assert [s["stage"] for s in student.record["stages"]] == ["bc", "dagger_1"]
    assert student.record["skill"] == "reorient"
    bc = [r for r in json.loads((out / "curve.json").read_text()) if r["stage"] == "bc"]
    assert bc[-1]["validation_loss"] < 0.6 * bc[0]["validation_loss"]  # it learnt the teacher's targets
    loaded = Student.load(out)
    assert loaded.cfg == cfg.resolved(loaded.task) and loaded.cfg.skill == "reorient"

    code = main(["eval", "reorient", "--policy", str(out), "--episodes", "1", "--seconds", "0.5",
                 "--out", str(tmp_path / "eval")])  # fmt: skip
    assert code == 0 and "of the teacher's rate" in capsys.readouterr().out
    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert results["kind"] == "student" and results["teacher"]["policy"] == str(TEACHER.resolve())
    assert results["median_time_to_fall_s"] <= 0.5 and len(results["goals"]) == 1
    assert results["student_to_teacher_rate"] == pytest.approx(
        results["mean_rotation_rate_rad_s"] / results["teacher"]["mean_rotation_rate_rad_s"]
    )
    assert (tmp_path / "eval" / "cube_yaw.png").is_file()


def test_the_student_is_a_lerobot_policy_type(collected):
    """``--policy.type=handroid_student --policy.skill=reorient``: made from the dataset, its
    normalisation and loss are the native path's."""
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.policies.factory import make_policy

    from policies.distill.configuration_handroid_student import HandroidStudentConfig

    root = collected / "dataset"
    cfg = HandroidStudentConfig(
        skill="reorient", imus=(), command=False, clock=False, history=3, device="cpu", push_to_hub=False
    )
    policy = make_policy(cfg, ds_meta=LeRobotDatasetMetadata("local/reorient", root=root)).eval()
    student = policy.config.student_config()
    assert student.skill == "reorient" and student.target_roles == REORIENT.default_roles
    x, y, _ = dataset_tensors(root, student, None, 30.0)
    torch.testing.assert_close(policy.net.in_mean, x.mean(0))
    windows = WindowDataset(root, n_obs=4, horizon=1).get_batch(np.arange(8))
    batch = {k: torch.as_tensor(v) for k, v in windows.items() if k.startswith(("observation.", ACTION))}
    loss, _ = policy.forward(batch)
    native = torch.nn.functional.mse_loss(
        policy.net.normalized(student_input(student, windows, None)),
        (torch.as_tensor(windows[ACTION][:, 0]).float() - policy.net.out_mean) / policy.net.out_std,
    )
    torch.testing.assert_close(loss, native)


def test_bad_inputs_get_named_errors(collected, tmp_path, capsys):
    with pytest.raises(StudentError, match="imus: the reorient teacher's rollouts record none"):
        StudentConfig(skill="reorient")
    with pytest.raises(StudentError, match="clock: the reorient teacher has no gait clock"):
        StudentConfig(skill="reorient", imus=(), command=False).resolved(ReorientConfig())
    with pytest.raises(StudentError, match="unknown skill 'walk'"):
        StudentConfig(skill="walk")
    with pytest.raises(StudentError, match="target_roles: expected distinct hand joint roles"):
        StudentConfig(skill="reorient", imus=(), command=False, clock=False, target_roles=("hip_yaw",))
    # the velocity defaults on a reorientation dataset: the student file's fields are named
    bad = tmp_path / "student.json"
    bad.write_text(json.dumps({"imus": ["torso"]}))
    code = main(["train", "distill", "--dataset", str(collected / "dataset"), "--student", str(bad),
                 "--out", str(tmp_path / "s")])  # fmt: skip
    assert code == 2 and "imus: the reorient teacher's rollouts record none" in capsys.readouterr().err
    # each skill's evaluation refuses the other's student
    velocity_student = ASSETS / "velocity_student"
    code = main(["eval", "reorient", "--policy", str(velocity_student), "--episodes", "1", "--seconds",
                 "0.1", "--out", str(tmp_path / "e")])  # fmt: skip
    assert code == 2 and "not of a reorientation teacher" in capsys.readouterr().err


def test_the_shipped_student_turns_the_cube_on_joint_encoders_alone():
    """The shipped student loads, names its shipped teacher, reads no object state, and one
    second of a nominal episode turns the cube in the goals' sense without dropping it."""
    from envs.reorient_task import ReorientRandomization
    from policies.reorient.driver import StudentDriver, load_driver
    from policies.reorient.evaluate import named_teacher, run_episode

    driver = load_driver(ASSETS / "reorient_student")
    assert isinstance(driver, StudentDriver)
    student = driver.controller.student
    assert student.cfg.features() == [STATE, JOINT_COMMANDS]
    assert named_teacher(student) == TEACHER.resolve()
    trace = run_episode(driver, 1.0, np.random.SeedSequence([5, 0]), ReorientRandomization.none())
    assert trace.fell_at is None
    assert np.mean(trace.normal_rate) > 0.5  # rad/s (the 50-episode evaluation: 3.1)
