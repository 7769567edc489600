"""Grasp perturbations (issue 29): parsing, the nominal trial unchanged, and each perturbation
reaching what it perturbs (the observed cloud, the model, the commands)."""

from __future__ import annotations

import numpy as np
import pytest

from envs.grasp_env import GraspEnv
from envs.grasp_perturbation import (
    KEYS,
    PRESETS,
    GraspPerturbation,
    PerturbationError,
    parse_perturbation,
    parse_scale_range,
)
from envs.grasp_task import ObjectCloud, object_pose, task_model
from envs.grasp_trial import DelayedCommands, PerturbedTrial, PoseTracker, object_contact_geoms
from envs.objects import get_object
from handroid_data.spec import SPEC
from recorders.grasp_demos import record_trial

KEY_LIST = str(list(KEYS))


def test_presets_and_key_values_parse():
    assert parse_perturbation("none") == GraspPerturbation() and GraspPerturbation().nominal
    assert parse_perturbation("realistic") == PRESETS["realistic"]
    assert parse_perturbation("realistic").label() == "realistic"
    p = parse_perturbation("pose_pos_mm=3, mass_scale=0.8:1.2,latency=0.03")
    assert p == GraspPerturbation(pose_pos_mm=3.0, mass_scale=(0.8, 1.2), latency=(0.03, 0.03))
    assert p.label() == "pose_pos_mm=3,mass_scale=0.8:1.2,latency=0.03"
    over = parse_perturbation("realistic,mass_scale=1")
    assert over.mass_scale == (1.0, 1.0) and over.pose_pos_mm == PRESETS["realistic"].pose_pos_mm
    assert parse_scale_range("0.8,1.2") == (0.8, 1.2)


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "nonsense",
            f"--perturb: unknown preset 'nonsense'; expected one of ['none', 'realistic'] or KEY=VALUE "
            f"with KEY one of {KEY_LIST}",
        ),
        (
            "mass=2",
            f"--perturb: unknown key 'mass' in 'mass=2'; expected KEY=VALUE with KEY one of {KEY_LIST}, "
            "or a preset first: one of ['none', 'realistic']",
        ),
        ("mass_scale=heavy", "--perturb mass_scale: expected a number or LOW:HIGH, got 'heavy'"),
        ("pose_hz=often", "--perturb pose_hz: expected a number, got 'often'"),
        ("mass_scale=1.2:0.8", "--perturb mass_scale: expected 0 < low <= high, got (1.2, 0.8)"),
        ("latency=-0.01", "--perturb latency: expected 0 <= low <= high, got (-0.01, -0.01)"),
        ("pose_pos_mm=-1", "--perturb pose_pos_mm: expected a number >= 0, got -1.0"),
    ],
)
def test_bad_perturbations_name_the_key_the_expected_and_the_given(text, message):
    with pytest.raises(PerturbationError) as e:
        parse_perturbation(text)
    assert str(e.value) == message


def test_bad_fields_and_scale_ranges_are_named():
    with pytest.raises(PerturbationError, match=r"^gain_scale: expected 0 < low <= high, got \(0.0, 1.0\)$"):
        GraspPerturbation(gain_scale=(0.0, 1.0))
    with pytest.raises(PerturbationError, match=r"^torque_scale: expected a \(low, high\) pair of numbers"):
        GraspPerturbation(torque_scale=1.0)
    with pytest.raises(PerturbationError) as e:
        parse_scale_range("0.8")
    assert str(e.value) == "--object-scale: expected LO,HI (two numbers, 0 < LO <= HI), got '0.8'"
    with pytest.raises(PerturbationError) as e:
        parse_scale_range("1.2,0.8")
    assert str(e.value) == "--object-scale: expected LO,HI with 0 < LO <= HI, got '1.2,0.8'"


def test_none_is_todays_trial():
    # The scripted trial's outcome without perturbations (same seeds -> same lift; the value moves
    # when the scripted operator or the retargeter does: session 14's solver). Within 1 um, not
    # bit for bit: across machines and installs the last digits move (0.18710070 with mujoco 4.2.0
    # on session 15's machine).
    result = record_trial("apple", "eval", 0, 0, None, GraspPerturbation())
    assert result.success and result.max_lift == pytest.approx(0.18710066921236077, abs=1e-6)
    # The env: the shared compiled model, a plain robot, the true pose and cloud observed.
    env = GraspEnv(objects=["cocoa_box"], perturbation=parse_perturbation("none"))
    obs, _ = env.reset(options={"object": "cocoa_box", "trial": 3, "seed": 0})
    assert env.robot.model is task_model("cocoa_box") and not isinstance(env.robot, DelayedCommands)
    action = obs["state"].copy()
    for _ in range(3):
        obs, *_ = env.step(action)
    pos, quat = object_pose(env.robot.model, env.robot.data)
    cloud = ObjectCloud(get_object("cocoa_box"), env.placement.cloud_seed)
    np.testing.assert_array_equal(obs["point_cloud"], cloud.at(pos, quat))
    np.testing.assert_array_equal(obs["object_pose"], np.concatenate([pos, quat]).astype(np.float32))


def test_position_error_moves_the_observed_cloud_by_the_drawn_offset():
    env = GraspEnv(objects=["wd40"], perturbation=GraspPerturbation(pose_pos_mm=5.0))
    obs, _ = env.reset(options={"object": "wd40", "trial": 0, "seed": 0})
    offset = env.tracker.errors[0][0]
    assert 0.001 < np.linalg.norm(offset) < 0.03  # m: a 5 mm-per-axis draw
    pos, quat = object_pose(env.robot.model, env.robot.data)
    true_cloud = ObjectCloud(get_object("wd40"), env.placement.cloud_seed).at(pos, quat)
    np.testing.assert_allclose(obs["point_cloud"] - true_cloud, np.broadcast_to(offset, (512, 3)), atol=1e-6)
    np.testing.assert_allclose(obs["object_pose"][:3], pos + offset, atol=1e-6)
    assert env.robot.model is task_model("wd40")  # the physics keeps the true object
    # Same trial, same draw; pose_hz 0 keeps it for the trial, 30 Hz re-draws it every step.
    again = GraspEnv(objects=["wd40"], perturbation=GraspPerturbation(pose_pos_mm=5.0))
    again.reset(options={"object": "wd40", "trial": 0, "seed": 0})
    np.testing.assert_array_equal(again.tracker.errors[0][0], offset)
    env.step(obs["state"])
    assert len(env.tracker.errors) == 1
    fast = GraspEnv(objects=["wd40"], perturbation=GraspPerturbation(pose_pos_mm=5.0, pose_hz=30.0))
    fast_obs, _ = fast.reset(options={"object": "wd40", "trial": 0, "seed": 0})
    fast.step(fast_obs["state"])
    assert len(fast.tracker.errors) == 2


def test_mass_friction_and_servo_scaling_reach_the_model():
    p = GraspPerturbation(
        mass_scale=(1.5, 1.5), friction_scale=(0.5, 0.5), gain_scale=(0.8, 0.8), torque_scale=(1.1, 1.1)
    )
    nominal = task_model("canister")
    model = PerturbedTrial(p, "canister", "eval", 0, 0).model()
    assert model is not nominal
    body = model.body("object").id
    assert model.body_mass[body] == pytest.approx(1.5 * nominal.body_mass[body])
    np.testing.assert_allclose(model.body_inertia[body], 1.5 * nominal.body_inertia[body])
    geoms = object_contact_geoms(model)
    assert any(model.geom(int(g)).name.startswith("object") for g in geoms) and len(geoms) > 10
    np.testing.assert_allclose(model.geom_friction[geoms, 0], 0.5 * nominal.geom_friction[geoms, 0])
    table = model.geom("table_top").id
    assert model.geom_friction[table, 0] == nominal.geom_friction[table, 0]
    act = [model.actuator(n).id for n in SPEC.joint_names]
    np.testing.assert_allclose(model.actuator_gainprm[act, 4], 0.8 * nominal.actuator_gainprm[act, 4])
    np.testing.assert_allclose(model.actuator_forcerange[act], 1.1 * nominal.actuator_forcerange[act])
    arm = model.actuator("fr3_joint1").id
    np.testing.assert_array_equal(model.actuator_gainprm[arm], nominal.actuator_gainprm[arm])
    assert nominal.body_mass[body] == pytest.approx(get_object("canister").mass)  # the shared model untouched


def test_object_scale_scales_the_geoms_the_mass_and_the_cloud():
    trial = PerturbedTrial(GraspPerturbation(object_scale=(1.2, 1.2)), "chip_tube", "eval", 0, 0)
    model, nominal = trial.model(), task_model("chip_tube")
    geom = model.geom("object_0").id
    np.testing.assert_allclose(model.geom_size[geom], 1.2 * nominal.geom_size[geom])
    np.testing.assert_allclose(model.geom_pos[geom], 1.2 * nominal.geom_pos[geom])
    body = model.body("object").id
    assert model.body_mass[body] == pytest.approx(1.2**3 * nominal.body_mass[body])
    np.testing.assert_allclose(model.body_inertia[body], 1.2**5 * nominal.body_inertia[body], rtol=1e-6)
    assert trial.object.height == pytest.approx(1.2 * get_object("chip_tube").height)
    drawn = PerturbedTrial(GraspPerturbation(object_scale=(0.8, 1.2)), "chip_tube", "eval", 0, 0).scale
    assert 0.8 <= drawn <= 1.2 and drawn != 1.0


def test_pose_latency_delays_the_estimate():
    tracker = PoseTracker(0.0, 0.0, 0.0, 3, np.zeros(3), 30.0, np.random.default_rng(0))
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    seen = [tracker.estimate(k, np.array([0.01 * k, 0.0, 0.0]), quat)[0][0] for k in range(6)]
    np.testing.assert_allclose(seen, [0.0, 0.0, 0.0, 0.0, 0.01, 0.02])
    trial = PerturbedTrial(GraspPerturbation(pose_latency=(0.1, 0.1)), "apple", "eval", 0, 0)
    assert trial.tracker(30.0).history.maxlen == 4  # 0.1 s = 3 control steps


def test_control_latency_delays_the_commands():
    trial = PerturbedTrial(GraspPerturbation(latency=(0.04, 0.04)), "apple", "eval", 0, 0)
    robot = trial.robot(30.0)
    assert isinstance(robot, DelayedCommands) and robot.steps == 20  # 40 ms of 2 ms steps
    act = [robot.model.actuator(n).id for n in SPEC.joint_names]
    before = robot.data.ctrl[act].copy()
    target = before + 0.1
    robot.command(target, None)
    robot.step()  # 33 ms: not yet due
    np.testing.assert_array_equal(robot.data.ctrl[act], before)
    robot.step()
    np.testing.assert_allclose(robot.data.ctrl[act], target)
    assert robot.read_state().time == pytest.approx(2 / 30.0, abs=0.001)  # on the 2 ms grid, as SimRobot


def test_robustness_benchmark_rows_costs_and_table():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "grasp_robustness.py"
    spec = importlib.util.spec_from_file_location("benchmark_grasp_robustness", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    rows = bench.rows()
    assert list(rows)[0] == "none" and list(rows)[-2:] == ["realistic", "object_scale"]
    assert rows["pose_pos_mm"] == GraspPerturbation(pose_pos_mm=5.0, pose_hz=2.0) and "pose_hz" not in rows
    assert rows["mass_scale"] == GraspPerturbation(mass_scale=PRESETS["realistic"].mass_scale)
    objects = list(bench.OBJECTS)
    realistic = {k: [9, 10] for k in objects[:-1]} | {objects[-1]: [6, 10]}
    table = {
        "none": {"objects": {k: [10, 10] for k in objects}, "average": 1.0},
        "realistic": {"objects": realistic, "average": 0.87},
    }
    bench.add_costs_and_goals(table)
    assert table["realistic"]["cost_points"] == 13.0 and not table["realistic"]["goal"]["met"]
    assert table["none"]["goal"]["met"]
    summary = {"trials_per_object": 10, "seed": 0, "paths": {"policy": "p"}, "controllers": {"policy": table}}
    text = bench.markdown(summary)
    assert "| realistic | 9/10 |" in text and "| 87 % (goal missed) | +13.0 |" in text
