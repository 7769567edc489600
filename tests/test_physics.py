"""Physical behaviour of the scenes under the servo model (``docs/architecture.md`` §4,
foundation issue)."""

import numpy as np

from envs.checks import check_arm_ik, check_embodiment_switch, check_fist, check_standing
from envs.sim_robot import SimRobot
from handroid_data.spec import SLIDE_TRAVEL, SPEC


def _by_name(results):
    return {r.name: r for r in results}


def test_humanoid_stands_10_seconds():
    results = check_standing(10.0)
    for r in results:
        assert r.passed, r.row()
    height, tilt = results
    assert height.value > 0.8 and tilt.value < 20.0


def test_hand_closes_to_a_fist_and_opens():
    results = _by_name(check_fist())
    for r in results.values():
        assert r.passed, r.row()


def test_switching_embodiment_moves_modules_ii_and_v_by_full_travel():
    results = check_embodiment_switch()
    assert len(results) == 4
    for r in results:
        assert r.passed, r.row()
        assert abs(r.value - SLIDE_TRAVEL) < 0.002


def test_arm_ik_reaches_5_random_poses():
    pos, rot = check_arm_ik(5, seed=0)
    assert pos.passed and pos.value < 5.0, pos.row()  # mm
    assert rot.passed and rot.value < 1.0, rot.row()  # deg


def test_flange_release_drops_the_hand_onto_the_table():
    robot = SimRobot("hand_on_arm")
    torso = robot.model.body("handroid_torso").id
    for _ in range(10):
        robot.step()
    held_z = robot.data.xpos[torso, 2]
    assert robot.flange_attached
    robot.set_flange(False)
    for _ in range(50):  # 1 s
        robot.step()
    assert not robot.flange_attached
    assert robot.data.xpos[torso, 2] < held_z - 0.3  # fell from ~0.55 m to the table top (z = 0)
    assert robot.data.xpos[torso, 2] > -0.05


def test_imu_reads_gravity_and_upright_orientation_at_rest():
    robot = SimRobot("humanoid")
    for _ in range(25):
        robot.command(np.array(SPEC.default_pose("humanoid")))
        state = robot.step()
    torso = state.imu["torso"]
    np.testing.assert_allclose(torso.linear_acceleration, [0, 0, 9.81], atol=0.3)
    np.testing.assert_allclose(np.abs(torso.quat), [1, 0, 0, 0], atol=0.03)
    assert set(state.imu) == {"torso", "m3_tip", "m4_tip"}
