"""DexPilot retargeting: known answers from the robot's own kinematics, pinches, the solver, the
command filter, and the goals of issue 20 (a still hand held still, a closing step followed, the
recorded human hand within the servos' speed with its pinches kept)."""

from pathlib import Path

import numpy as np
import pytest

from handroid_data.spec import SPEC
from recorders.command_filter import FilterConfig, FilterConfigError, servo_speed_limits, speed_limited
from recorders.human_hand import HandPose, hand_keypoints
from recorders.operator_frame import OperatorFrame, canonical_hand_frame
from recorders.retargeting import RESIDUAL_GROUPS, Retargeter, RetargeterConfig, RetargetingConfigError

ACTIVE = [SPEC.index(n) for n in SPEC.embodiment("hand").active]
FLEXION = [k for k in ACTIVE if "_flex" in SPEC.joints[k].name and not SPEC.joints[k].name.startswith("m1")]
HUMAN_HAND = Path(__file__).resolve().parents[2] / "shared" / "data" / "human_hand" / "human_joint_right.npy"
RATE = 30.0
LIMITS = servo_speed_limits()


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


def _sent(rt: Retargeter, frames: list[OperatorFrame]) -> np.ndarray:
    """Commands (T, 27) as the teleop loop sends them: retargeted, then cut to the servos' speed."""
    out, previous = [], None
    for frame in frames:
        q = rt(frame).targets
        if previous is not None:
            q = speed_limited(previous, q, LIMITS, 1.0 / RATE)
        out.append(q)
        previous = q
    return np.array(out)


def _noisy(keypoints: list[np.ndarray], noise: float, seed: int) -> list[OperatorFrame]:
    rng = np.random.default_rng(seed)
    return [
        OperatorFrame(k / RATE, kp + rng.normal(0.0, noise, kp.shape), np.eye(4), True)
        for k, kp in enumerate(keypoints)
    ]


@pytest.mark.parametrize("side", ["right", "left"])
def test_keypoints_from_robot_kinematics_retarget_back(side):
    rt = Retargeter(side=side)
    rng = np.random.default_rng(1)
    errors, residuals = [], []
    for _ in range(10):
        q = _random_hand_pose(rng)
        keypoints = rt.keypoints_from_robot(q)
        rt.reset()
        for k in range(30):  # a held pose streamed for a second
            result = rt(OperatorFrame(k / RATE, keypoints, np.eye(4), True))
        errors.append(np.mean(np.abs(result.targets - q)[ACTIVE]))
        residuals.append(result.residual_mm["fingers"])
        held = [SPEC.index(n) for n in SPEC.embodiment("hand").held]
        np.testing.assert_allclose(result.targets[held], np.array(SPEC.default_pose("hand"))[held])
    assert np.mean(errors) < 0.02, errors
    assert max(residuals) < 1.0, residuals  # mm: the robot's own poses are matched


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


def test_targets_respect_limits_and_residuals_are_per_group():
    rt = Retargeter()
    lower = np.array([j.lower for j in SPEC.joints])
    upper = np.array([j.upper for j in SPEC.joints])
    for k, closure in enumerate((0.0, 1.0, 0.0, 1.0, 0.0)):
        result = rt(
            OperatorFrame(k / RATE, hand_keypoints(HandPose(closure=(closure,) * 5)), np.eye(4), True)
        )
        assert np.all(result.targets >= lower - 1e-9) and np.all(result.targets <= upper + 1e-9)
        assert set(result.residual_mm) == set(RESIDUAL_GROUPS)
        assert np.isnan(result.residual_mm["pinch"]) == (not any(result.pinching))  # the model's fist pinches


def test_still_noisy_open_hand_holds_still():
    """Issue 20: an open hand with 1.5 mm keypoint noise moved the index by 0.3-1.4 rad per tick.
    Now each joint's p95 change per tick is at most 0.02 rad (over the second after the first)."""
    open_hand = hand_keypoints(HandPose(closure=(0.0,) * 5, spread=0.3))
    for seed in (0, 1):
        commands = _sent(Retargeter(), _noisy([open_hand] * 60, 0.0015, seed))
        change = np.abs(np.diff(commands[30:, ACTIVE], axis=0))
        assert np.percentile(change, 95, axis=0).max() <= 0.02, np.percentile(change, 95, axis=0)


def test_the_solver_itself_no_longer_jumps():
    """The jumps were the solver's (no frame converged, steps of 0.8-1.7 rad), not the input's:
    without the filter a still noisy hand now moves by what its noise implies (1.5 mm on a 9 cm
    finger: about 0.02-0.03 rad per frame, p95 of a tick's change under 0.15 rad) and the solver
    converges (given room: the default stops at 8 steps and goes on from there the next frame),
    in a few steps."""
    rt = Retargeter(RetargeterConfig(filter=None, iterations=50))
    open_hand = hand_keypoints(HandPose(closure=(0.0,) * 5, spread=0.3))
    frames = _noisy([open_hand] * 60, 0.0015, 0)
    results = [rt(f) for f in frames]
    commands = np.array([r.targets for r in results])
    change = np.abs(np.diff(commands[30:, ACTIVE], axis=0))
    assert np.percentile(change, 95, axis=0).max() < 0.15
    assert max(r.iterations for r in results) < 50 and np.median([r.iterations for r in results]) <= 4
    assert np.mean([r.residual_mm["fingers"] for r in results[30:]]) < 10.0  # mm, robot scale: the noise


def test_a_closing_step_is_followed_to_half_within_100_ms():
    """Open hand for 1 s, then a fist: the hand's total finger flexion is past half of its final
    change within 3 ticks (100 ms at 30 Hz) of the step, through the filter and the servos'
    speed limit; for a half-closing step, so is every finger joint (a full fist moves some
    joints 2 rad, which the servos need 5 ticks for at 6.5 rad/s)."""
    open_hand = hand_keypoints(HandPose(closure=(0.0,) * 5, spread=0.3))
    for closure, every_joint in ((1.0, False), (0.5, True)):
        closed = hand_keypoints(HandPose(closure=(closure,) * 5, spread=0.3))
        commands = _sent(Retargeter(), _noisy([open_hand] * 30 + [closed] * 30, 0.0015, 1))
        start, final = commands[29], commands[-1]
        progress = (commands[30:] - start) / np.where(np.abs(final - start) > 1e-9, final - start, 1.0)
        total = (commands[30:, FLEXION] - start[FLEXION]).sum(axis=1) / (
            final[FLEXION] - start[FLEXION]
        ).sum()
        assert np.argmax(total >= 0.5) <= 3, total[:6]
        if every_joint:
            moving = [j for j in FLEXION if abs(final[j] - start[j]) > 0.1]
            assert max(int(np.argmax(progress[:, j] >= 0.5)) for j in moving) <= 3


@pytest.mark.skipif(not HUMAN_HAND.exists(), reason=f"shared recorded hand motion not found at {HUMAN_HAND}")
def test_recorded_human_hand_within_the_servos_speed_with_its_pinches():
    """The recorded human hand (621 frames, 30 Hz): no tick moves a joint faster than its servo's
    velocity limit; every pinch held for 10 frames (the servos need about 7 to bring a finger
    across to the thumb) is a pinch on the robot, thumb tip within 2 cm of the finger.

    The issue's per-joint p99 <= 0.1 rad per tick is not reached: a finger's flexion (MCP + PIP)
    changes by more than 1 rad within 3 frames 21 times in this recording (the person's own finger
    joint angles change by 0.25-0.43 rad per tick at p99), and following such a step to half
    within 100 ms needs about 0.2 rad per tick; the commands are asserted to stay at the servos'
    speed, which bounds their p99 at 0.22-0.25 rad.
    """
    keypoints = np.load(HUMAN_HAND).astype(np.float64)
    rt = Retargeter()
    results, commands, previous = [], [], None
    for k, kp in enumerate(keypoints):
        result = rt(OperatorFrame(k / RATE, kp, np.eye(4), True))
        q = (
            result.targets
            if previous is None
            else speed_limited(previous, result.targets, LIMITS, 1.0 / RATE)
        )
        results.append(result)
        commands.append(q)
        previous = q
    commands = np.array(commands)
    change = np.abs(np.diff(commands, axis=0))
    assert np.all(change <= LIMITS / RATE + 1e-9)
    assert np.percentile(change[:, ACTIVE], 99, axis=0).max() <= 0.26
    flags = np.array([r.pinching for r in results])
    held_frames = 0
    for f in range(4):
        run = 0
        for k in range(len(commands)):
            run = run + 1 if flags[k, f] else 0
            if run >= 10:
                points = rt.robot_points(commands[k])
                assert np.linalg.norm(points[f + 2] - points[1]) < 0.02, (f, k)
                held_frames += 1
    assert held_frames >= 20  # the recording pinches thumb-ring and thumb-little for a while
    residual = np.mean([r.residual_mm["fingers"] for r in results if not any(r.pinching)])
    assert residual < 20.0  # mm, robot scale: matched where the robot can (it was 108-123 mm)


def test_speed_limited_caps_each_joint_at_its_servo():
    previous = np.zeros(27)
    command = np.full(27, 1.0)
    out = speed_limited(previous, command, LIMITS, 1.0 / RATE)
    np.testing.assert_allclose(out, LIMITS / RATE)
    np.testing.assert_allclose(speed_limited(previous, command * 1e-3, LIMITS, 1.0 / RATE), command * 1e-3)


def test_bad_configs_are_named():
    with pytest.raises(
        RetargetingConfigError,
        match=r"^RetargeterConfig.huber_delta: expected a finite number >= 0, got -1.0$",
    ):
        RetargeterConfig(huber_delta=-1.0)
    with pytest.raises(
        RetargetingConfigError, match=r"^RetargeterConfig.pinch_off: expected >= pinch_on \(0.02\), got 0.01$"
    ):
        RetargeterConfig(pinch_off=0.01)
    with pytest.raises(
        RetargetingConfigError, match=r"^RetargeterConfig.iterations: expected an integer >= 1, got 0$"
    ):
        RetargeterConfig(iterations=0)
    with pytest.raises(
        FilterConfigError, match=r"^FilterConfig.min_cutoff: expected a finite value > 0, got 0.0$"
    ):
        FilterConfig(min_cutoff=0.0)
