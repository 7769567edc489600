"""DexPilot retargeting: known answers from the robot's own kinematics, pinches, speed of one frame."""

import numpy as np
import pytest

from handroid_data.spec import SPEC
from recorders.human_hand import HandPose, hand_keypoints
from recorders.operator_frame import OperatorFrame, canonical_hand_frame
from recorders.retargeting import Retargeter

ACTIVE = [SPEC.index(n) for n in SPEC.embodiment("hand").active]


def _random_hand_pose(rng, coupling=0.8):
    q = np.array(SPEC.default_pose("hand"))
    for k in ACTIVE:
        name = SPEC.joints[k].name
        if name.endswith("_abd"):
            q[k] = rng.uniform(-0.3, 0.3)
        elif not name.endswith("_flex3"):
            q[k] = rng.uniform(0.0, 1.0)
    for k in ACTIVE:
        name = SPEC.joints[k].name
        if name.endswith("_flex3"):
            q[k] = coupling * q[SPEC.index(name.replace("_flex3", "_flex2"))]
    return q


@pytest.mark.parametrize("side", ["right", "left"])
def test_keypoints_from_robot_kinematics_retarget_back(side):
    rt = Retargeter(side=side)
    rng = np.random.default_rng(1)
    errors = []
    for _ in range(10):
        q = _random_hand_pose(rng)
        frame = OperatorFrame(0.0, rt.keypoints_from_robot(q), np.eye(4), True)
        rt.reset()
        for _ in range(8):  # a held pose streamed for a few frames
            result = rt(frame)
        errors.append(np.mean(np.abs(result.targets - q)[ACTIVE]))
        held = [SPEC.index(n) for n in SPEC.embodiment("hand").held]
        np.testing.assert_allclose(result.targets[held], np.array(SPEC.default_pose("hand"))[held])
    assert np.mean(errors) < 0.05, errors


def test_canonical_frame_of_the_model_hand_is_the_identity():
    for side in ("right", "left"):
        kp = hand_keypoints(HandPose(), side)
        np.testing.assert_allclose(canonical_hand_frame(kp, side), np.eye(3), atol=0.2)


def test_pinch_detection_has_hysteresis():
    rt = Retargeter()
    kp = hand_keypoints(HandPose())
    thumb_tip, index_tip = 4, 8

    def with_gap(gap):
        k = kp.copy()
        k[thumb_tip] = k[index_tip] + np.array([0.0, gap, 0.0])
        return rt(OperatorFrame(0.0, k, np.eye(4), True)).pinching[0]

    assert not with_gap(0.05)
    assert with_gap(0.015)  # closes below 2 cm
    assert with_gap(0.03)  # stays closed until 4 cm
    assert not with_gap(0.045)


def test_targets_respect_limits_and_lowpass_smooths():
    from recorders.retargeting import RetargeterConfig

    rt = Retargeter(RetargeterConfig(lowpass=0.5))
    lower = np.array([j.lower for j in SPEC.joints])
    upper = np.array([j.upper for j in SPEC.joints])
    first = rt(OperatorFrame(0.0, hand_keypoints(HandPose(closure=(0,) * 5)), np.eye(4), True)).targets
    second = rt(OperatorFrame(0.1, hand_keypoints(HandPose(closure=(1,) * 5)), np.eye(4), True)).targets
    raw = Retargeter()(
        OperatorFrame(0.1, hand_keypoints(HandPose(closure=(1,) * 5)), np.eye(4), True)
    ).targets
    assert np.all(second >= lower - 1e-9) and np.all(second <= upper + 1e-9)
    assert np.linalg.norm(second - first) < np.linalg.norm(raw - first)
