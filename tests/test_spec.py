"""The robot spec: numbering, types, embodiments and the JSON view."""

import json

import pytest

from handroid_data.spec import ACTUATORS, JOINT_NAMES, SLIDE_TRAVEL, SPEC, JointType, SpecError


def test_27_joints_numbered_in_order():
    assert len(SPEC.joints) == 27
    assert [j.number for j in SPEC.joints] == list(range(1, 28))
    assert len(set(JOINT_NAMES)) == 27


def test_prismatic_joints_are_9_and_26():
    prismatic = [j.number for j in SPEC.joints if j.type is JointType.PRISMATIC]
    assert prismatic == [9, 26]
    for n in (9, 26):
        j = SPEC.joints[n - 1]
        assert (j.lower, j.upper) == (0.0, SLIDE_TRAVEL)
        assert j.default == {"humanoid": 0.0, "hand": SLIDE_TRAVEL}


def test_modules_follow_design_numbering():
    expected = {
        "I": range(1, 5),
        "II": range(5, 9),
        "III": range(10, 16),
        "IV": range(16, 22),
        "V": range(22, 26),
    }
    for module, numbers in expected.items():
        assert [j.number for j in SPEC.joints_of_module(module)] == list(numbers)
    assert [j.number for j in SPEC.joints_of_module("VI")] == [9, 26]
    assert [j.number for j in SPEC.joints_of_module("VII")] == [27]


def test_embodiments():
    hand, humanoid = SPEC.embodiment("hand"), SPEC.embodiment("humanoid")
    assert len(hand.active) == 20 and len(hand.held) == 7
    assert len(humanoid.active) == 25
    assert all(SPEC.joint(n).type is JointType.REVOLUTE for n in humanoid.active)
    # the hand's 20 are 5 digits x (1 abduction + 3 flexion)
    for module in ("I", "II", "III", "IV", "V"):
        active = [j.name for j in SPEC.joints_of_module(module) if j.name in hand.active]
        assert [n.split("_", 1)[1] for n in active] == ["abd", "flex1", "flex2", "flex3"]


def test_defaults_inside_limits_and_actuators_known():
    for emb in SPEC.embodiments:
        for j, q in zip(SPEC.joints, SPEC.default_pose(emb), strict=True):
            assert j.lower <= q <= j.upper, (j.name, emb)
    for j in SPEC.joints:
        assert j.actuator in ACTUATORS
    assert {SPEC.joint(n).actuator for n in ("m3_flex1", "m3_flex3", "m4_flex1", "m4_flex3")} == {
        "XM430-W210-T"
    }
    assert {SPEC.joint(n).actuator for n in ("m3_abd", "m3_flex2", "m4_abd", "m4_flex2")} == {"2XC430-W250-T"}


def test_slide_drive_is_reflected_through_the_pinion():
    slide, revolute = SPEC.joint("m6_slide_ii").drive, SPEC.joint("m1_abd").drive
    assert slide.peak_effort == pytest.approx(revolute.peak_effort / 0.008)
    assert slide.velocity_limit == pytest.approx(revolute.velocity_limit * 0.008)


def test_unknown_names_raise_named_errors():
    with pytest.raises(SpecError, match="unknown joint 'elbow'"):
        SPEC.index("elbow")
    with pytest.raises(SpecError, match="unknown embodiment 'quadruped'; expected one of"):
        SPEC.embodiment("quadruped")
    names = list(JOINT_NAMES)
    names[0], names[1] = names[1], names[0]
    with pytest.raises(SpecError, match=r"^file.mcap: joint names disagree with the spec; expected 27 names"):
        SPEC.check_joint_names(names, "file.mcap")


def test_json_has_every_field_for_every_joint():
    data = json.loads(SPEC.to_json())
    assert data["version"] == SPEC.version
    assert len(data["joints"]) == 27
    for j in data["joints"]:
        assert set(j) >= {"number", "name", "module", "type", "actuator", "lower", "upper", "default", "role"}
        assert set(j["default"]) == set(j["role"]) == {"hand", "humanoid"}
