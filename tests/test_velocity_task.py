"""The velocity task: command sampling, reward terms against hand-computed values, the tilt
termination, the action mapping, and the batched env's contract."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest
import torch

from envs.randomization import Randomization
from envs.tracking_task import CONTROLLED
from envs.velocity_env import VelocityEnv
from envs.velocity_task import (
    DEFAULT_POSE,
    FeetState,
    VelocityCommands,
    VelocityConfig,
    VelocityConfigError,
    VelocityRewards,
    gait_phase,
    heading_velocity,
    joint_targets,
    reward_terms,
    sample_commands,
    stance_schedule,
    tilt,
)

N = 4
WEIGHT = 20.0

ROOT = Path(__file__).resolve().parents[1]


def quat_from_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * np.asarray(axis, float)])


def _feet(**changes) -> FeetState:
    base = dict(
        contact=np.ones((N, 2), bool),
        force=np.full((N, 2), WEIGHT / 2),
        height=np.zeros((N, 2)),
        speed=np.zeros((N, 2)),
        air_time=np.zeros((N, 2)),
    )
    return FeetState(**{**base, **changes})


def _terms(rewards: VelocityRewards | None = None, **changes) -> dict[str, np.ndarray]:
    args = dict(
        command=np.zeros((N, 3)),
        velocity=np.zeros((N, 3)),
        yaw_rate=np.zeros(N),
        gravity=np.tile([0.0, 0.0, -1.0], (N, 1)),
        ang_vel=np.zeros((N, 3)),
        joint_pos=np.tile(DEFAULT_POSE, (N, 1)),
        action=np.zeros((N, 9)),
        previous_action=np.zeros((N, 9)),
        feet=_feet(),
        touchdown=np.zeros((N, 2), bool),
        landed_air_time=np.zeros((N, 2)),
        weight=WEIGHT,
        self_contact=np.zeros(N),
    )
    args.update(changes)
    return reward_terms(rewards or VelocityRewards(), **args)


def test_commands_cover_the_ranges_and_stand_still_as_often_as_asked() -> None:
    cfg = VelocityCommands(vx=(0.0, 0.3), vy=(-0.1, 0.1), yaw_rate=(-0.5, 0.5), standing=0.25)
    cmd = sample_commands(np.random.default_rng(0), cfg, 20_000)
    still = np.all(cmd == 0.0, axis=1)
    assert abs(still.mean() - 0.25) < 0.01
    moving = cmd[~still]
    assert moving[:, 0].min() >= 0.0 and moving[:, 0].max() <= 0.3 and abs(moving[:, 0].mean() - 0.15) < 0.005
    assert np.abs(moving[:, 1]).max() <= 0.1 and np.abs(moving[:, 2]).max() <= 0.5


def test_tracking_kernels_and_penalties_against_hand_computed_values() -> None:
    command = np.tile([0.2, 0.0, 0.5], (N, 1))
    velocity = np.tile([0.1, 0.1, 0.05], (N, 1))  # 0.1 m/s off in x and y, 5 cm/s up
    t = _terms(command=command, velocity=velocity, yaw_rate=np.full(N, 0.0))
    np.testing.assert_allclose(t["lin_vel"], 2.0 * math.exp(-(0.01 + 0.01) / 0.16**2))
    np.testing.assert_allclose(t["yaw_rate"], 2.0 * math.exp(-(0.5**2) / 0.5**2))
    np.testing.assert_allclose(t["lin_vel_z"], -2.0 * 0.05**2)
    perfect = _terms(command=command, velocity=np.tile([0.2, 0.0, 0.0], (N, 1)), yaw_rate=np.full(N, 0.5))
    np.testing.assert_allclose(perfect["lin_vel"], 2.0)
    np.testing.assert_allclose(perfect["yaw_rate"], 2.0)
    for name in ("upright", "posture", "ang_vel_xy", "joint_limit", "action_rate", "foot_slip", "landing"):
        np.testing.assert_allclose(perfect[name], 0.0, err_msg=name)
    tilted = np.tile([math.sin(0.2), 0.0, -math.cos(0.2)], (N, 1))
    np.testing.assert_allclose(_terms(gravity=tilted)["upright"], -2.0 * math.sin(0.2) ** 2)
    q = np.tile(DEFAULT_POSE, (N, 1))
    q[:, CONTROLLED[2]] += 0.1
    np.testing.assert_allclose(_terms(joint_pos=q)["posture"], -0.5 * 0.01)
    a = np.zeros((N, 9))
    a[:, 0] = 0.5
    np.testing.assert_allclose(_terms(action=a)["action_rate"], -0.05 * 0.25)
    sliding = _feet(speed=np.tile([0.1, 0.0], (N, 1)))
    np.testing.assert_allclose(_terms(feet=sliding)["foot_slip"], -1.0 * 0.01)
    hard = _feet(force=np.tile([1.5 * WEIGHT, 0.0], (N, 1)))
    np.testing.assert_allclose(_terms(feet=hard)["landing"], -0.5 * 0.5**2)


def test_air_time_rewards_steps_longer_than_the_target_only_when_moving() -> None:
    touchdown = np.tile([True, False], (N, 1))
    landed = np.tile([0.25, 0.0], (N, 1))
    moving = np.tile([0.2, 0.0, 0.0], (N, 1))
    got = _terms(command=moving, touchdown=touchdown, landed_air_time=landed)["air_time"]
    np.testing.assert_allclose(got, 2.0 * (0.25 - 0.1))
    np.testing.assert_allclose(_terms(touchdown=touchdown, landed_air_time=landed)["air_time"], 0.0)
    # A swinging foot at 2.5 cm instead of 1.5 cm, moving at 0.2 m/s.
    swing = _feet(contact=np.tile([False, True], (N, 1)), height=np.tile([0.025, 0.0], (N, 1)))
    swing.speed[:, 0] = 0.2
    np.testing.assert_allclose(_terms(feet=swing)["clearance"], -50.0 * 0.01**2 * 0.2)


def test_gait_clock_schedules_alternating_swings_and_scores_contacts() -> None:
    cfg = VelocityConfig(gait_period=0.6, swing_fraction=0.35, control_hz=50.0)
    steps = np.arange(30)  # one 0.6 s cycle
    phase = gait_phase(cfg, steps)
    np.testing.assert_allclose(phase, steps / 30.0)
    assert gait_phase(cfg, np.array([30]))[0] == 0.0
    stance = stance_schedule(cfg, phase, np.ones(30, bool))
    # The left foot swings for 35 % of the cycle around phase 0.25, the right around 0.75.
    assert (~stance[:, 0]).sum() == 10 and (~stance[:, 1]).sum() == 10  # phases 0.1 .. 0.4
    assert not stance[7, 0] and stance[7, 1] and stance[22, 0] and not stance[22, 1]
    assert stance[0].all() and stance[15].all()  # double support between the swings
    assert stance_schedule(cfg, phase, np.zeros(30, bool)).all()  # standing: both feet down
    # The contact term: +1 per foot that agrees, -0.3 per foot that does not, averaged.
    want = np.tile([False, True], (N, 1))
    progress = np.tile([0.5, -1.0], (N, 1))  # the left foot half-way through its swing
    both_down = _terms(progress=progress)["gait_contact"]
    np.testing.assert_allclose(both_down, 0.5 * (1.0 - 0.3))
    following = _terms(progress=progress, feet=_feet(contact=want.copy()))["gait_contact"]
    np.testing.assert_allclose(following, 1.0)
    # Swing height: at mid-swing the target is the full 1.5 cm; a foot 1 cm up is 5 mm short.
    lifted = _feet(contact=want.copy(), height=np.tile([0.01, 0.0], (N, 1)))
    got = _terms(VelocityRewards(swing_height_track=(2.0, 0.01)), feet=lifted, progress=progress)[
        "swing_height_track"
    ]
    np.testing.assert_allclose(got, 2.0 * math.exp(-(0.005**2) / 0.01**2))
    assert "gait_contact" not in _terms()
    with pytest.raises(VelocityConfigError, match="swing_fraction: expected 0 < value < 0.5"):
        VelocityConfig(swing_fraction=0.6)


def test_tilt_and_heading_frame() -> None:
    for deg in (0.0, 30.0, 69.0, 71.0, 120.0):
        g = np.array([[0.0, math.sin(math.radians(deg)), -math.cos(math.radians(deg))]])
        assert tilt(g)[0] == pytest.approx(math.radians(deg))
    yawed = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), math.pi / 2)[None]
    np.testing.assert_allclose(
        heading_velocity(yawed, np.array([[0.0, 0.2, 0.0]])), [[0.2, 0.0, 0.0]], atol=1e-12
    )


def test_actions_offset_the_default_pose_and_config_round_trips() -> None:
    cfg = VelocityConfig()
    targets = joint_targets(cfg, np.full((2, 9), 0.4))
    np.testing.assert_allclose(targets[:, CONTROLLED], np.tile(DEFAULT_POSE[CONTROLLED] + 0.1, (2, 1)))
    others = np.setdiff1d(np.arange(27), CONTROLLED)
    np.testing.assert_allclose(targets[:, others], np.tile(DEFAULT_POSE[others], (2, 1)))
    assert VelocityConfig.from_dict(json.loads(json.dumps(asdict(cfg)))) == cfg
    with pytest.raises(VelocityConfigError, match="max_tilt_deg: expected 0 < value < 180"):
        VelocityConfig(max_tilt_deg=0.0)


def test_thirteen_controlled_joints_from_the_shipped_task_file() -> None:
    raw = json.loads((ROOT / "assets" / "tasks" / "velocity_13_joints.json").read_text())
    cfg = VelocityConfig.from_dict(raw)
    joints = cfg.controlled_joints
    assert len(joints) == 13 and set(CONTROLLED) < set(joints.tolist())
    action = np.linspace(-1.0, 1.0, 13)[None]
    targets = joint_targets(cfg, action)
    np.testing.assert_allclose(targets[0, joints], DEFAULT_POSE[joints] + 0.25 * action[0])
    env = VelocityEnv(2, replace(cfg, randomization=Randomization.none()), seed=0, nthread=1)
    assert env.num_actions == 13 and env.get_observations()["policy"].shape == (2, 3 + 25 + 25 + 13 + 6 + 2)
    _, reward, _, _ = env.step(torch.zeros(2, 13))
    assert torch.isfinite(reward).all()
    with pytest.raises(VelocityConfigError, match="VelocityConfig: controlled: expected distinct humanoid"):
        VelocityConfig(controlled=("hip_yaw", "hip_yaw"))


def test_env_contract_tilt_termination_and_time_out() -> None:
    cfg = VelocityConfig(randomization=Randomization.none(), episode_s=0.1)
    env = VelocityEnv(3, cfg, seed=1, nthread=1)
    obs = env.get_observations()
    assert obs["policy"].shape == (3, 3 + 25 + 25 + 9 + 6 + 2) and obs["critic"].shape == (3, 70 + 17)
    np.testing.assert_allclose(obs["policy"][:, -2:], [[0.0, 1.0]] * 3)  # the clock at phase 0
    paper = VelocityEnv(2, replace(cfg, actor_imu=False, gait_period=None), seed=1, nthread=1)
    assert paper.get_observations()["policy"].shape == (2, 62)
    # Standing still at the default pose: no failure until the 5-step episode times out.
    for k in range(5):
        _, reward, done, extras = env.step(torch.zeros(3, 9))
        assert done.tolist() == [k == 4] * 3
    assert extras["time_outs"].all() and torch.isfinite(reward).all()
    # Tip one robot over: the tilt ends its episode as a failure, not a time-out.
    env.sim.qpos[0, env.sim.root_qadr + 3 : env.sim.root_qadr + 7] = quat_from_axis_angle(
        np.array([1.0, 0.0, 0.0]), math.radians(80.0)
    )
    env.sim.batch.forward(None)
    _, _, done, extras = env.step(torch.zeros(3, 9))
    assert bool(done[0]) and not bool(extras["time_outs"][0])
    assert env.pop_statistics()["fall_rate"] > 0.0


def test_termination_penalty_is_paid_once_by_the_robot_that_falls() -> None:
    cfg = VelocityConfig(randomization=Randomization.none())
    penalised = replace(cfg, rewards=replace(cfg.rewards, termination=-10.0))
    rewards = []
    for task in (cfg, penalised):
        env = VelocityEnv(3, task, seed=1, nthread=1)
        env.step(torch.zeros(3, 9))
        env.sim.qpos[0, env.sim.root_qadr + 3 : env.sim.root_qadr + 7] = quat_from_axis_angle(
            np.array([1.0, 0.0, 0.0]), math.radians(80.0)
        )
        env.sim.batch.forward(None)
        _, reward, done, _ = env.step(torch.zeros(3, 9))
        assert done.tolist() == [True, False, False]
        rewards.append(reward.numpy().astype(float))
    np.testing.assert_allclose(rewards[1] - rewards[0], [-10.0, 0.0, 0.0], atol=1e-5)
