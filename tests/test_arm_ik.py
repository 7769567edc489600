"""The FR3 model (envs.franka) against its DH parameters, and flange IK (envs.arm_ik)."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pytest

from envs.arm_ik import ArmIK, ArmIKError, IKResult
from envs.franka import FLANGE_SITE, HOME_KEY, add_franka, add_franka_actuators, arm_model
from handroid_data.arm_spec import ARM_HOME, ARM_JOINT_NAMES, ARM_JOINTS, FLANGE_OFFSET

LOWER = np.array([j.lower for j in ARM_JOINTS])
UPPER = np.array([j.upper for j in ARM_JOINTS])


def dh_flange_transform(q: np.ndarray) -> np.ndarray:
    """Base-to-flange transform (4, 4) by chaining Craig's Rot_x(alpha) Trans_x(a) Rot_z(q) Trans_z(d)."""
    transform = np.eye(4)
    for joint, angle in zip(ARM_JOINTS, q, strict=True):
        ca, sa = math.cos(joint.alpha), math.sin(joint.alpha)
        cq, sq = math.cos(angle), math.sin(angle)
        rot_x = np.array([[1, 0, 0, 0], [0, ca, -sa, 0], [0, sa, ca, 0], [0, 0, 0, 1]])
        trans_x = np.eye(4)
        trans_x[0, 3] = joint.a
        rot_z = np.array([[cq, -sq, 0, 0], [sq, cq, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
        trans_z = np.eye(4)
        trans_z[2, 3] = joint.d
        transform = transform @ rot_x @ trans_x @ rot_z @ trans_z
    flange = np.eye(4)
    flange[2, 3] = FLANGE_OFFSET
    return transform @ flange


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.asarray(quat, dtype=float))
    return matrix.reshape(3, 3)


@pytest.fixture(scope="module")
def ik() -> ArmIK:
    return ArmIK()


def test_arm_model_compiles_with_spec_joints_and_limits() -> None:
    model = arm_model()
    assert model.njnt == 7 and model.nq == 7 and model.nu == 0
    for joint in ARM_JOINTS:
        compiled = model.joint(joint.name)
        assert compiled.type[0] == mujoco.mjtJoint.mjJNT_HINGE
        assert compiled.limited[0]
        np.testing.assert_allclose(compiled.range, [joint.lower, joint.upper], atol=1e-12)
    assert [model.joint(i).name for i in range(7)] == list(ARM_JOINT_NAMES)
    np.testing.assert_allclose(model.key(HOME_KEY).qpos, ARM_HOME)
    assert 17.0 <= float(model.body_mass.sum()) <= 18.5


def test_home_pose_has_no_self_collision() -> None:
    model = arm_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(HOME_KEY).id)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0


@pytest.mark.parametrize("q", [np.zeros(7), np.array(ARM_HOME)], ids=["zero", "home"])
def test_mujoco_fk_matches_dh_chain(q: np.ndarray, ik: ArmIK) -> None:
    expected = dh_flange_transform(q)
    pos, quat = ik.flange_pose(q)
    np.testing.assert_allclose(pos, expected[:3, 3], atol=1e-6)
    np.testing.assert_allclose(quat_to_matrix(quat), expected[:3, :3], atol=1e-6)


def test_fk_matches_known_flange_positions(ik: ArmIK) -> None:
    pos_zero, _ = ik.flange_pose(np.zeros(7))
    np.testing.assert_allclose(pos_zero, [0.088, 0.0, 0.926], atol=1e-6)
    pos_home, quat_home = ik.flange_pose(np.array(ARM_HOME))
    np.testing.assert_allclose(pos_home, [0.30689, 0.0, 0.59028], atol=1e-5)
    # At home the flange points down: its z axis is -z of the base.
    np.testing.assert_allclose(quat_to_matrix(quat_home)[:, 2], [0.0, 0.0, -1.0], atol=1e-5)


def _assert_reaches(result: IKResult, ik: ArmIK, pos: np.ndarray, quat: np.ndarray) -> None:
    assert result.position_error < 5e-3
    assert result.rotation_error < math.radians(1.0)
    assert np.all(result.q >= LOWER) and np.all(result.q <= UPPER)
    reached_pos, reached_quat = ik.flange_pose(result.q)
    assert np.linalg.norm(reached_pos - pos) < 5e-3
    relative = quat_to_matrix(quat).T @ quat_to_matrix(reached_quat)
    assert math.acos(np.clip(0.5 * (np.trace(relative) - 1.0), -1.0, 1.0)) < math.radians(1.0)


def test_ik_reaches_five_random_reachable_poses(ik: ArmIK) -> None:
    """Issue: mink IK brings the flange to 5 random reachable poses within 5 mm and 1 degree."""
    rng = np.random.default_rng(7)
    margin = 0.1 * (UPPER - LOWER)
    for _ in range(5):
        q_target = rng.uniform(LOWER + margin, UPPER - margin)
        pos, quat = ik.flange_pose(q_target)
        q_init = np.clip(q_target + rng.uniform(-0.3, 0.3, 7), LOWER, UPPER)
        result = ik.solve(pos, quat, q_init=q_init)
        _assert_reaches(result, ik, pos, quat)
        assert result.converged


def test_ik_from_home_reaches_poses_in_front_of_the_arm(ik: ArmIK) -> None:
    rng = np.random.default_rng(11)
    margin = 0.1 * (UPPER - LOWER)
    for _ in range(5):
        q_target = np.clip(np.array(ARM_HOME) + rng.uniform(-0.8, 0.8, 7), LOWER + margin, UPPER - margin)
        pos, quat = ik.flange_pose(q_target)
        result = ik.solve(pos, quat, q_init=np.array(ARM_HOME), max_iters=20)
        _assert_reaches(result, ik, pos, quat)
        assert result.converged and result.iterations <= 20


def test_ik_warm_starts_from_previous_solution(ik: ArmIK) -> None:
    pos, quat = ik.flange_pose(np.array(ARM_HOME))
    first = ik.solve(pos + np.array([0.05, 0.05, 0.0]), quat, q_init=np.array(ARM_HOME))
    assert first.converged
    again = ik.solve(pos + np.array([0.05, 0.05, 0.0]), quat)
    assert again.iterations == 0 and again.converged


def test_unreachable_target_is_reported_and_stays_within_limits(ik: ArmIK) -> None:
    result = ik.solve(np.array([2.0, 0.0, 0.5]), np.array([1.0, 0.0, 0.0, 0.0]), q_init=np.array(ARM_HOME))
    assert not result.converged
    assert result.position_error > 0.5
    assert np.all(result.q >= LOWER) and np.all(result.q <= UPPER)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"target_pos": np.zeros(4)}, "target_pos: expected shape (3,), got (4,)"),
        ({"target_pos": np.zeros((1, 3))}, "target_pos: expected shape (3,), got (1, 3)"),
        ({"target_quat": np.ones(3)}, "target_quat: expected shape (4,), got (3,)"),
        ({"q_init": np.zeros(6)}, "q_init: expected shape (7,), got (6,)"),
    ],
)
def test_bad_shapes_raise_with_expected_and_received(ik: ArmIK, kwargs: dict, message: str) -> None:
    args = {"target_pos": np.array([0.3, 0.0, 0.5]), "target_quat": np.array([0.0, 1.0, 0.0, 0.0])}
    args.update(kwargs)
    with pytest.raises(ArmIKError, match=f"^{re.escape(message)}$"):  # a HandroidError: no traceback
        ik.solve(**args)


def test_ik_in_scene_with_mounted_arm_and_extra_dofs() -> None:
    """Targets are in the arm base frame even when the base is moved; other DoFs stay frozen."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    table = spec.worldbody.add_body(name="table", pos=[0.4, -0.2, 0.75])
    add_franka(spec, table, pos=(0.0, 0.0, 0.05), quat=(math.cos(0.4), 0.0, 0.0, math.sin(0.4)))
    box = spec.worldbody.add_body(name="box", pos=[1.0, 1.0, 0.1])
    box.add_freejoint(name="box")
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.05], mass=0.2)
    add_franka_actuators(spec)
    scene_ik = ArmIK(spec.compile())
    reference = ArmIK()
    q_target = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.8, 0.5])
    pos, quat = reference.flange_pose(q_target)
    np.testing.assert_allclose(scene_ik.flange_pose(q_target)[0], pos, atol=1e-9)
    box_qpos = scene_ik.configuration.data.qpos[7:].copy()
    result = scene_ik.solve(pos, quat, q_init=np.array(ARM_HOME))
    assert result.converged
    np.testing.assert_allclose(scene_ik.configuration.data.qpos[7:], box_qpos)


def test_actuators_hold_two_kilogram_payload_without_oscillation() -> None:
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.option.timestep = 0.002
    flange = add_franka(spec, spec.worldbody)
    payload = flange.add_body(name="payload", pos=[0.0, 0.0, 0.05])
    payload.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0.0, 0.0], mass=2.0, contype=0, conaffinity=0
    )
    add_franka_actuators(spec)
    model = spec.compile()
    assert [model.actuator(i).name for i in range(model.nu)] == list(ARM_JOINT_NAMES)
    np.testing.assert_allclose(model.actuator_forcerange[:, 1], [j.torque_limit for j in ARM_JOINTS])
    np.testing.assert_allclose(model.actuator_ctrlrange, np.column_stack([LOWER, UPPER]))
    data = mujoco.MjData(model)
    data.qpos[:7] = data.ctrl[:] = ARM_HOME
    mujoco.mj_forward(model, data)
    site = model.site(FLANGE_SITE).id
    start = data.site_xpos[site].copy()
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert np.linalg.norm(data.site_xpos[site] - start) < 3e-3
    assert np.abs(data.qvel).max() < 1e-3


def test_velocity_limit_bounds_each_step() -> None:
    dt = 0.01
    limited = ArmIK(dt=dt, velocity_limit=True)
    pos, quat = limited.flange_pose(np.array(ARM_HOME))
    result = limited.solve(pos + np.array([0.2, 0.0, 0.0]), quat, q_init=np.array(ARM_HOME), max_iters=1)
    assert result.iterations == 1 and not result.converged
    max_step = np.array([j.velocity_limit for j in ARM_JOINTS]) * dt
    assert np.all(np.abs(result.q - np.array(ARM_HOME)) <= max_step + 1e-9)
