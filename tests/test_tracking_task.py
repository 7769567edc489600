"""The tracking task's terms: reward kernels against hand-computed values, every termination
condition triggered on purpose, re-anchoring, observation layout and action mapping."""

from __future__ import annotations

import json
import math
from dataclasses import asdict

import numpy as np
import pytest

from envs.scenes import load_model
from envs.tracking_task import (
    CONTROLLED,
    CONTROLLED_ROLES,
    HISTORY,
    OBSERVED,
    BodyState,
    TrackingConfig,
    TrackingReference,
    TrackingRewards,
    TrackingTerminations,
    actor_observation,
    joint_targets,
    reanchor,
    reward_terms,
    terminations,
    tracking_errors,
)
from handroid_data.errors import HandroidError
from handroid_data.reference_motion import ReferenceMotionError, reference_from_qpos
from handroid_data.spec import SPEC


@pytest.fixture(scope="module")
def reference() -> TrackingReference:
    """The standing robot for 10 frames, gliding 1 cm/frame along x (so velocities are known)."""
    model = load_model("humanoid")
    qpos = np.repeat(model.key("home").qpos[None], 10, axis=0)
    qpos[:, 0] += 0.01 * np.arange(10)
    return TrackingReference(reference_from_qpos(model, qpos, 50.0))


def _robot_at_reference(ref: TrackingReference, frame: np.ndarray) -> BodyState:
    return BodyState(
        ref.body_pos[frame].copy(),
        ref.body_quat[frame].copy(),
        ref.body_lin_vel[frame].copy(),
        ref.body_ang_vel[frame].copy(),
    )


def test_controlled_joints_are_the_papers() -> None:
    roles = [SPEC.joints[i].roles["humanoid"] for i in CONTROLLED]
    assert roles == list(CONTROLLED_ROLES)
    assert len(CONTROLLED) == 9 and len(OBSERVED) == 25


def test_perfect_tracking_gets_every_kernel_at_its_weight(reference: TrackingReference) -> None:
    frame = np.array([3, 5])
    errors = tracking_errors(reference, frame, _robot_at_reference(reference, frame))
    for value in errors.values():
        np.testing.assert_allclose(value, 0.0, atol=1e-12)
    cfg = TrackingRewards()
    zero = np.zeros((2, 9))
    terms = reward_terms(cfg, errors, zero, zero, np.tile(reference.joint_pos[3], (2, 1)), np.zeros(2))
    expected = {"root_pos": 0.5, "root_ori": 0.5, "body_pos": 1.0, "body_ori": 1.0}
    expected |= {"body_lin_vel": 1.0, "body_ang_vel": 1.0, "action_rate": 0.0, "joint_limit": 0.0}
    expected |= {"self_collision": 0.0}
    for name, value in expected.items():
        np.testing.assert_allclose(terms[name], value, atol=1e-12, err_msg=name)


def test_reward_terms_against_hand_computed_values(reference: TrackingReference) -> None:
    frame = np.array([4])
    body = _robot_at_reference(reference, frame)
    a = reference.anchor
    body.pos[:, :, 0] += 0.02  # every body 2 cm ahead: root error only (re-anchoring removes it)
    body.lin_vel[:, :, 1] += 0.1  # 0.1 m/s sideways on every body
    turn = 0.1  # rad about the anchor's z: body orientations off by 0.1 rad, root too
    q = np.array([math.cos(turn / 2), 0.0, 0.0, math.sin(turn / 2)])
    from handroid_data.rotations import quat_apply, quat_mul

    rel = body.pos[0] - body.pos[0, a]
    body.pos[0] = body.pos[0, a] + quat_apply(np.broadcast_to(q, rel[:, :3].shape[:-1] + (4,)), rel)
    body.quat[0] = quat_mul(np.broadcast_to(q, body.quat[0].shape), body.quat[0])
    errors = tracking_errors(reference, frame, body)
    np.testing.assert_allclose(errors["root_pos"], 0.02**2, rtol=1e-9)
    np.testing.assert_allclose(errors["root_ori"], turn**2, rtol=1e-9)
    # Re-anchored on the robot (turned with it, on its xy), the bodies line up again.
    np.testing.assert_allclose(errors["body_pos"], 0.0, atol=1e-12)
    np.testing.assert_allclose(errors["body_ori"], 0.0, atol=1e-12)
    cfg = TrackingRewards()
    prev = np.zeros((1, 9))
    act = np.full((1, 9), 0.5)
    terms = reward_terms(cfg, errors, act, prev, reference.joint_pos[frame], np.ones(1))
    np.testing.assert_allclose(terms["root_pos"], 0.5 * math.exp(-(0.02**2) / 0.03**2))
    np.testing.assert_allclose(terms["root_ori"], 0.5 * math.exp(-(0.1**2) / 0.15**2))
    # The reference's velocity is turned by the yaw too; the error is the rest.
    rlin = reanchor(reference, frame, body.pos[:, a], body.quat[:, a])[2]
    lin_err = np.mean(np.sum((body.lin_vel - rlin) ** 2, axis=-1))
    np.testing.assert_allclose(terms["body_lin_vel"], math.exp(-lin_err / 0.25**2))
    np.testing.assert_allclose(terms["action_rate"], -0.1 * 9 * 0.25)
    np.testing.assert_allclose(terms["self_collision"], -1.0)


def test_joint_limit_penalty_counts_the_excess_beyond_the_soft_limit(reference: TrackingReference) -> None:
    cfg = TrackingRewards()
    q = np.tile(reference.joint_pos[0], (1, 1))
    knee = SPEC.joint(SPEC.joint_names[CONTROLLED[2]])  # left knee pitch
    mid, half = 0.5 * (knee.lower + knee.upper), 0.5 * (knee.upper - knee.lower) * cfg.soft_limit
    q[0, CONTROLLED[2]] = mid + half + 0.03
    errors = {
        k: np.zeros(1)
        for k in ("root_pos", "root_ori", "body_pos", "body_ori", "body_lin_vel", "body_ang_vel")
    }
    terms = reward_terms(cfg, errors, np.zeros((1, 9)), np.zeros((1, 9)), q, np.zeros(1))
    np.testing.assert_allclose(terms["joint_limit"], -10.0 * 0.03, rtol=1e-9)


def test_each_termination_triggers_on_its_own(reference: TrackingReference) -> None:
    cfg = TrackingTerminations()
    frame = np.array([2, 2, 2, 2])
    body = _robot_at_reference(reference, frame)
    a = reference.anchor
    body.pos[1, :, 2] -= 0.05  # the whole robot 5 cm low: the anchor height only
    tilt = 1.2  # rad of pitch of the anchor: gravity's z component changes by 1 - cos(1.2) = 0.64
    body.quat[2, a] = [math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0]
    foot = reference.body_names.index("m3_roll_link")
    body.pos[3, foot, 2] += 0.09  # a foot 9 cm too high
    hit = terminations(cfg, reference, frame, body)
    assert hit["anchor_height"].tolist() == [False, True, False, False]
    assert hit["anchor_gravity"].tolist() == [False, False, True, False]
    assert hit["end_effector_height"].tolist() == [False, False, False, True]  # 5 cm < 8 cm


def test_actor_observation_layout(reference: TrackingReference) -> None:
    n = 3
    frame = np.array([0, 1, 2])
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    gyro = np.arange(9.0).reshape(n, 3)
    qh = np.random.default_rng(0).normal(size=(n, HISTORY, 25))
    obs = actor_observation(reference, frame, quat, gyro, qh, qh * 2, np.zeros((n, HISTORY, 9)))
    assert obs.shape == (n, 25 + 25 + 3 + 3 + HISTORY * (25 + 25 + 9))
    np.testing.assert_allclose(obs[:, :25], reference.joint_pos[frame][:, OBSERVED], rtol=1e-6)
    np.testing.assert_allclose(obs[:, 50:53], gyro)
    np.testing.assert_allclose(obs[:, 53:56], [[0.0, 0.0, -1.0]] * n)  # upright: gravity down
    np.testing.assert_allclose(obs[:, 56 : 56 + 25], qh[:, 0], rtol=1e-6)


def test_actions_offset_the_reference_or_the_default_pose(reference: TrackingReference) -> None:
    frame = np.array([5])
    action = np.full((1, 9), 0.4)
    residual = joint_targets(TrackingConfig(), reference, frame, action)
    np.testing.assert_allclose(residual[0, CONTROLLED], reference.joint_pos[5, CONTROLLED] + 0.1)
    others = np.setdiff1d(np.arange(27), CONTROLLED)
    np.testing.assert_allclose(residual[0, others], reference.joint_pos[5, others])
    paper = joint_targets(TrackingConfig(action_offset="default"), reference, frame, action)
    np.testing.assert_allclose(
        paper[0, CONTROLLED], np.array(SPEC.default_pose("humanoid"))[CONTROLLED] + 0.1
    )
    with pytest.raises(ValueError, match="action_offset: expected 'reference' or 'default', got 'zero'"):
        TrackingConfig(action_offset="zero")


def test_the_controlled_joints_are_configurable(reference: TrackingReference) -> None:
    cfg = TrackingConfig(controlled=("left_hip_roll", "left_knee_pitch"))
    assert cfg.controlled_joints.tolist() == [SPEC.index("m3_abd"), SPEC.index("m3_flex2")]
    targets = joint_targets(cfg, reference, np.array([5]), np.array([[0.4, -0.4]]))
    np.testing.assert_allclose(
        targets[0, cfg.controlled_joints], reference.joint_pos[5, cfg.controlled_joints] + [0.1, -0.1]
    )
    others = np.setdiff1d(np.arange(27), cfg.controlled_joints)
    np.testing.assert_allclose(targets[0, others], reference.joint_pos[5, others])
    assert TrackingConfig.from_dict(json.loads(json.dumps(asdict(cfg)))) == cfg
    for bad in (("left_hip_roll", "tail"), (), ("hip_yaw", "hip_yaw")):
        with pytest.raises(HandroidError, match="controlled: expected distinct humanoid joint roles"):
            TrackingConfig(controlled=bad)


def test_references_at_a_multiple_of_the_control_rate_are_decimated(reference: TrackingReference) -> None:
    model = load_model("humanoid")
    still = np.repeat(model.key("home").qpos[None], 9, 0)
    with pytest.raises(
        ReferenceMotionError, match="expected the control rate 50.0 frames/s or a whole multiple"
    ):
        TrackingReference(reference_from_qpos(model, still, 30.0))
    fast = TrackingReference(reference_from_qpos(model, still, 200.0))
    assert fast.num_frames == 3 and fast.motion.fps == 50.0
