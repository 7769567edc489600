"""The batched humanoid env: it equals single ``SimRobot`` runs, resets to reference states,
randomises physics per robot, and implements rsl-rl's ``VecEnv`` contract."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from envs.humanoid_batch import HumanoidBatch
from envs.scenes import load_model
from envs.sim_robot import SimRobot
from envs.tracking_env import TrackingEnv
from envs.tracking_task import (
    CONTROLLED,
    CONTROLLED_ROLES,
    HISTORY,
    OBSERVED,
    Randomization,
    TrackingConfig,
    TrackingReference,
)
from handroid_data.reference_motion import ReferenceMotion
from handroid_data.spec import SPEC
from policies.gait.gait_ik import reference_from_plan
from policies.gait.planner import GaitParameters, plan_gait
from policies.tracking.policy import TrackingController


@pytest.fixture(scope="module")
def walk() -> ReferenceMotion:
    model = load_model("humanoid")
    plan = plan_gait(model, GaitParameters(), (0.05, 0.0, 0.0), 2.5)
    return reference_from_plan(model, plan)[0]


def test_batched_steps_equal_single_sim_robots(walk: ReferenceMotion) -> None:
    n, ticks = 3, 15
    ref = TrackingReference(walk)
    batch = HumanoidBatch(n, nthread=2, body_names=ref.body_names)
    qpos, qvel = ref.start_states(batch.model)
    frames = np.array([0, 30, 60])
    batch.set_state(np.arange(n), qpos[frames], qvel[frames], walk.joint_pos[frames])
    robots = []
    for k in frames:
        robot = SimRobot("humanoid")
        robot.data.qpos[:] = qpos[k]
        robot.data.qvel[:] = qvel[k]
        robot.command(walk.joint_pos[k])
        robots.append(robot)
    rng = np.random.default_rng(1)
    previous = walk.joint_pos[frames]
    for t in range(ticks):
        targets = walk.joint_pos[frames + t + 1] + rng.normal(0.0, 0.05, size=(n, 27))
        targets = np.clip(targets, [j.lower for j in SPEC.joints], [j.upper for j in SPEC.joints])
        batch.step(previous, targets)
        previous = targets
        for i, robot in enumerate(robots):
            robot.command(targets[i])
            state = robot.step()
            np.testing.assert_array_equal(batch.joint_pos[i], state.position)
            np.testing.assert_array_equal(batch.joint_vel[i], state.velocity)
            np.testing.assert_allclose(batch.imu_gyro[i], state.imu["torso"].angular_velocity, atol=1e-12)
            np.testing.assert_allclose(batch.imu_quat[i], state.imu["torso"].quat, atol=1e-12)


def test_latency_holds_the_previous_targets_for_that_long(walk: ReferenceMotion) -> None:
    ref = TrackingReference(walk)
    batch = HumanoidBatch(3, nthread=1, body_names=ref.body_names)
    qpos, qvel = ref.start_states(batch.model)
    batch.set_state(np.arange(3), qpos[[40] * 3], qvel[[40] * 3], walk.joint_pos[[40] * 3])
    previous = walk.joint_pos[[40] * 3]
    targets = previous.copy()
    targets[:, CONTROLLED[2]] -= 0.3  # the left knee: a clear step of its target
    batch.step(previous, targets, latency=np.array([0, 5, 10]))
    knee = batch.joint_pos[:, CONTROLLED[2]] - previous[:, CONTROLLED[2]]
    # The later the new target arrives, the less the knee has moved toward it.
    assert knee[0] < knee[1] < knee[2]
    # A latency of the whole period (10 physics steps) is one period of the old target: the
    # same as stepping with the old target.
    other = HumanoidBatch(1, nthread=1, body_names=ref.body_names)
    other.set_state(np.arange(1), qpos[[40]], qvel[[40]], walk.joint_pos[[40]])
    other.step(previous[:1], previous[:1])
    np.testing.assert_array_equal(other.joint_pos[0], batch.joint_pos[2])


def test_reset_starts_at_reference_states(walk: ReferenceMotion) -> None:
    env = TrackingEnv(walk, 6, TrackingConfig(randomization=Randomization.none()), seed=3, nthread=1)
    ref = env.ref
    assert len(set(env.frame.tolist())) > 1  # random phases
    np.testing.assert_allclose(env.sim.joint_pos, walk.joint_pos[env.frame], atol=1e-9)
    a = ref.anchor
    pos, quat = env.sim.body_pose()
    np.testing.assert_allclose(pos[:, a], walk.body_pos[env.frame, a], atol=1e-9)
    lin, _ = env.sim.body_velocity()
    np.testing.assert_allclose(lin[:, a], walk.body_lin_vel[env.frame, a], atol=0.02)
    # The histories start filled with the starting state, the action history with zeros.
    np.testing.assert_allclose(env.q_hist, np.repeat(env.sim.joint_pos[:, None, OBSERVED], 5, axis=1))
    assert not env.a_hist.any()


def test_vec_env_contract_and_time_outs(walk: ReferenceMotion) -> None:
    env = TrackingEnv(walk, 4, TrackingConfig(randomization=Randomization.none()), seed=0, nthread=1)
    obs = env.get_observations()
    assert set(obs.keys()) == {"policy", "critic"}
    assert obs["policy"].shape == (4, 351) and obs["critic"].shape[1] > 351
    env.frame[:] = walk.num_frames - 2  # one step before the reference ends
    obs, rew, done, extras = env.step(torch.zeros(4, 9))
    assert rew.shape == (4,) and done.dtype == torch.bool and done.all()
    assert torch.equal(extras["time_outs"], ~torch.from_numpy(np.zeros(4, bool)) & done)
    assert {"/reward/body_pos", "/termination/anchor_height", "/termination/time_out"} <= set(extras["log"])
    stats = env.pop_statistics()
    assert stats["episodes"] == 4 and stats["fall_rate"] == 0.0


def test_more_controlled_joints_widen_the_action_and_its_history(walk: ReferenceMotion) -> None:
    roles = (*CONTROLLED_ROLES, "left_hip_roll", "right_hip_roll")
    env = TrackingEnv(
        walk, 2, TrackingConfig(controlled=roles, randomization=Randomization.none()), nthread=1
    )
    assert env.num_actions == 11 and env.get_observations()["policy"].shape == (2, 56 + HISTORY * (50 + 11))
    env.step(torch.full((2, 11), 0.4))
    hip_roll = SPEC.index("m3_abd")
    np.testing.assert_allclose(env.targets[:, hip_roll], env.ref.joint_pos[env.frame, hip_roll] + 0.1)


def test_randomised_physics_differ_per_robot(walk: ReferenceMotion) -> None:
    env = TrackingEnv(walk, 4, TrackingConfig(), seed=0, nthread=1)
    friction = env.sim.batch.expanded("geom_friction")[:, env.sim.model.geom("floor").id, 0]
    assert len(set(np.round(friction, 6))) == 4
    assert np.all((friction >= 0.5) & (friction <= 1.25))
    kp = env.sim.batch.expanded("actuator_gainprm")[:, :, 4] / env.sim.model.actuator_gainprm[:, 4]
    assert np.all((kp >= 0.85 - 1e-9) & (kp <= 1.15 + 1e-9)) and kp.std() > 0.01
    assert (env.latency >= 0).all() and (env.latency <= 10).all()
    nominal = dataclasses.replace(TrackingConfig(), randomization=Randomization.none())
    env0 = TrackingEnv(walk, 2, nominal, seed=0, nthread=1)
    np.testing.assert_allclose(env0.sim.batch.expanded("geom_friction")[:, 0, 0], 1.0)


def test_controller_observation_equals_the_envs(walk: ReferenceMotion) -> None:
    """The controller on a SimRobot builds the same observation as the env for the same state."""
    env = TrackingEnv(walk, 1, TrackingConfig(randomization=Randomization.none()), seed=5, nthread=1)
    seen = []

    class Recorder:
        task = env.task
        motion = walk

        def __call__(self, obs):
            seen.append(obs.copy())
            return np.zeros((1, 9))

    controller = TrackingController(Recorder(), walk)
    robot = SimRobot("humanoid")
    k = int(env.frame[0])
    robot.data.qpos[:] = env.sim.qpos[0]
    robot.data.qvel[:] = env.sim.qvel[0]
    robot.command(walk.joint_pos[k])
    import mujoco

    mujoco.mj_forward(robot.model, robot.data)
    controller.reset(robot.read_state(), k)
    for _ in range(3):
        expected = env.get_observations()["policy"].numpy()
        targets = controller.targets(robot.read_state())
        np.testing.assert_allclose(seen[-1], expected, atol=1e-5)
        robot.command(targets)
        controller.observe(robot.step())
        env.step(torch.zeros(1, 9))
        np.testing.assert_array_equal(env.targets[0], targets)


def test_randomizing_a_sim_robot_keeps_its_state() -> None:
    """``mj_setConst`` leaves MuJoCo's data at ``qpos0``; drawing a SimRobot's physics must
    not move the robot off the pose it was reset to (evaluations start from it)."""
    from envs.randomization import Randomization, randomize

    robot = SimRobot("humanoid")
    robot.reset()
    robot.command(robot.read_state().position)
    robot.step()
    before = robot.read_state()
    qpos = robot.data.qpos.copy()
    randomize(robot, np.random.default_rng(0), Randomization())
    after = robot.read_state()
    np.testing.assert_array_equal(robot.data.qpos, qpos)
    np.testing.assert_array_equal(after.position, before.position)
    np.testing.assert_array_equal(after.velocity, before.velocity)
    assert after.time == before.time
