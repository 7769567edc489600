"""The Robot interface on the simulated backend."""

import numpy as np
import pytest

from envs.robot import Robot
from envs.sim_robot import SimRobot
from handroid_data.spec import SPEC, SpecError


def test_sim_robot_is_a_robot_and_steps_one_control_period():
    robot = SimRobot("humanoid", control_hz=50.0)
    assert isinstance(robot, Robot)
    assert robot.control_dt == pytest.approx(0.02)
    t0 = robot.read_state().time
    state = robot.step()
    assert state.time == pytest.approx(t0 + 0.02)
    assert state.position.shape == state.velocity.shape == state.effort.shape == (27,)
    assert state.arm_position is None and not robot.has_arm


def test_reset_puts_the_default_pose_of_the_embodiment():
    robot = SimRobot("hand_fixed")
    state = robot.reset("humanoid")
    np.testing.assert_allclose(state.position, SPEC.default_pose("humanoid"))
    assert robot.embodiment == "humanoid"
    assert robot.reset().embodiment == "hand"


def test_command_is_validated():
    robot = SimRobot("humanoid")
    with pytest.raises(SpecError, match=r"^joint_targets: expected shape \(27,\), got \(26,\)$"):
        robot.command(np.zeros(26))
    bad = np.zeros(27)
    bad[3] = np.nan
    with pytest.raises(SpecError, match=r"^joint_targets: expected finite values"):
        robot.command(bad)
    with pytest.raises(SpecError, match="arm_targets: expected none for scene 'humanoid', which has no arm"):
        robot.command(np.zeros(27), np.zeros(7))


def test_arm_state_and_targets_on_hand_on_arm():
    robot = SimRobot("hand_on_arm")
    state = robot.read_state()
    assert robot.has_arm and state.arm_position.shape == (7,)
    target = state.arm_position.copy()
    target[0] += 0.2
    robot.command(np.array(SPEC.default_pose("hand")), target)
    for _ in range(50):
        state = robot.step()
    assert abs(state.arm_position[0] - target[0]) < 0.01


def test_switch_embodiment_updates_the_embodiment():
    robot = SimRobot("hand_fixed")
    state = robot.switch_embodiment("humanoid", duration=2.0)
    assert robot.embodiment == state.embodiment == "humanoid"
    assert state.position[SPEC.index("m6_slide_ii")] < 0.005  # shoulder position: 0 m


def test_slides_are_speed_limited_like_the_servo():
    # 0.075 m of travel at <= 0.052 m/s (6.5 rad/s on an 8 mm pinion) needs more than 1.4 s.
    robot = SimRobot("hand_fixed")
    state = robot.switch_embodiment("humanoid", duration=0.5)
    assert state.position[SPEC.index("m6_slide_ii")] > 0.03
    slides = [SPEC.index("m6_slide_ii"), SPEC.index("m6_slide_v")]
    assert np.max(np.abs(robot.read_state().velocity[slides])) <= 0.0525
