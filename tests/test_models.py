"""The MuJoCo scenes: built from the spec, loaded from the package, consistent with the spec."""

import os

import mujoco
import numpy as np
import pytest

import envs
from envs.checks import check_joints, check_mass_and_height
from envs.scenes import SCENES, SceneError, build_scene, scene_path
from handroid_data.spec import SPEC


@pytest.mark.parametrize("scene", SCENES)
def test_committed_mjcf_equals_the_model_built_from_the_spec(scene):
    assert scene_path(scene).read_text() == build_scene(scene).to_xml(), (
        f"assets/mjcf/{scene}.xml is stale: run `handroid model export`"
    )


@pytest.mark.parametrize("scene", SCENES)
def test_joint_names_order_and_types_in_every_scene(scene):
    m = envs.load_model(scene)
    assert isinstance(m, mujoco.MjModel)
    for k, joint in enumerate(SPEC.joints):
        assert m.actuator(k).name == joint.name
        jid = m.actuator_trnid[k, 0]
        assert m.joint(jid).name == joint.name
        expected = mujoco.mjtJoint.mjJNT_SLIDE if joint.number in (9, 26) else mujoco.mjtJoint.mjJNT_HINGE
        assert m.jnt_type[jid] == expected
        np.testing.assert_allclose(m.jnt_range[jid], [joint.lower, joint.upper])


def test_load_model_does_not_depend_on_the_working_directory(tmp_path):
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert envs.load_model("humanoid").nu == 27
    finally:
        os.chdir(cwd)


def test_unknown_scene():
    with pytest.raises(SceneError, match=r"unknown scene 'kitchen'; expected one of \['humanoid'"):
        envs.load_model("kitchen")


def test_check_joints_passes():
    assert all(r.passed for r in check_joints())


def test_mass_and_height_within_tolerance():
    mass, height = check_mass_and_height()
    assert mass.passed, mass.row()
    assert abs(mass.value - 2.05) <= 0.03 * 2.05
    assert height.passed, height.row()
    assert abs(height.value - 0.33) <= 0.05 * 0.33


def test_hand_on_arm_has_arm_and_switchable_weld():
    m = envs.load_model("hand_on_arm")
    assert m.nu == 34
    weld = m.equality("flange_weld")
    assert m.eq_type[weld.id] == mujoco.mjtEq.mjEQ_WELD


def test_imu_sites_exist_at_torso_and_both_feet():
    m = envs.load_model("humanoid")
    for site in ("imu_torso", "imu_m3_tip", "imu_m4_tip"):
        assert m.site(site).id >= 0
    assert m.body(m.site_bodyid[m.site("imu_m3_tip").id]).name == "m3_roll_link"
