"""ZMP gait planner: timing, footsteps, support polygons, preview control, swing feet."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from envs.scenes import load_model
from handroid_data.spec import SPEC
from policies.gait.footsteps import (
    Footstep,
    GaitError,
    GaitTiming,
    Side,
    footsteps_from_json,
    plan_from_command,
    schedule_from_footsteps,
)
from policies.gait.planner import GaitParameters, plan_gait, standing_pose
from policies.gait.support import SoleBox, convex_hull, polygon_margin
from policies.gait.swing import lift, min_jerk
from policies.gait.zmp_preview import ZmpPreviewController

COMMANDS = {
    "forward": (0.1, 0.0, 0.0),
    "backward": (-0.08, 0.0, 0.0),
    "turn": (0.0, 0.0, 0.5),
    "sidestep": (0.0, -0.04, 0.0),
    "arc": (0.08, 0.0, 0.3),
}


@pytest.fixture(scope="module")
def model():
    return load_model("humanoid")


# The planner's mechanics are checked on a brisk gait (0.36 s steps, 2 cm lift, no crouch);
# the defaults are slower (see test_default_gait_is_inside_the_servo_envelope).
BRISK = GaitParameters(timing=GaitTiming(cycle=0.72), step_height=0.02, crouch=0.0)


@pytest.fixture(scope="module")
def plans(model):
    return {name: plan_gait(model, BRISK, command=cmd, duration=4.0) for name, cmd in COMMANDS.items()}


def test_timing_follows_the_paper():
    timing = GaitTiming(cycle=0.72, ratio=2.0)
    assert timing.double_support == pytest.approx(0.72 / 6)
    assert timing.single_support == pytest.approx(2 * 0.72 / 6)
    assert timing.step == pytest.approx(0.36)
    with pytest.raises(GaitError, match=r"gait timing: field 'ratio': expected a finite value > 0, found -1"):
        GaitTiming(ratio=-1)


def test_standing_pose_and_com_height(model):
    start = standing_pose(model)
    assert start.left.xy[1] == pytest.approx(0.022) and start.right.xy[1] == pytest.approx(-0.022)
    assert 0.15 < start.com_height < 0.17
    sole = SoleBox.from_model(model)
    assert (sole.half_length, sole.half_width) == pytest.approx((0.024, 0.014))
    assert sole.offset == pytest.approx((0.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("name", list(COMMANDS))
def test_footsteps_alternate_and_never_cross(plans, name):
    schedule = plans[name].schedule
    steps = schedule.steps
    assert len(steps) == 7  # (4.0 - 0.6 - 0.8 + 0.12) / 0.36 -> 6 moving steps + 1 closing step
    assert all(a.side is not b.side for a, b in zip(steps, steps[1:], strict=False))
    vy, yaw_rate = COMMANDS[name][1], COMMANDS[name][2]
    lead = Side.RIGHT if vy < 0 else Side.LEFT
    assert steps[0].side is lead
    sole = plans[name].sole
    for phase in schedule.phases:
        # The soles keep apart: each corner of one lies >= 3 mm beyond an edge of the other.
        left, right = sole.corners(phase.left), sole.corners(phase.right)
        gap = min(-max(polygon_margin(c, right) for c in left), -max(polygon_margin(c, left) for c in right))
        assert gap >= 0.003, (name, phase, gap)
        # ... and the left one stays on the left of the right one, in the right sole's frame.
        rel = phase.left.xy - phase.right.xy
        assert -math.sin(phase.right.yaw) * rel[0] + math.cos(phase.right.yaw) * rel[1] > 0.03
        assert abs(phase.left.yaw - phase.right.yaw) <= abs(yaw_rate) * 0.72 + 1e-9
    # The walk ends with the feet side by side.
    last = schedule.phases[-1]
    assert last.swing is None and last.left.yaw == pytest.approx(last.right.yaw)
    assert schedule.duration == pytest.approx(4.0)


def test_commands_move_the_right_way(plans):
    def mid(plan):
        last = plan.schedule.phases[-1]
        return 0.5 * (last.left.xy + last.right.xy) - 0.5 * (plan.start.left.xy + plan.start.right.xy)

    assert mid(plans["forward"])[0] == pytest.approx(6 * 0.1 * 0.36)
    assert mid(plans["backward"])[0] == pytest.approx(-6 * 0.08 * 0.36)
    assert mid(plans["sidestep"])[1] == pytest.approx(-3 * 0.04 * 0.72)  # the lead foot's 3 steps
    assert np.linalg.norm(mid(plans["turn"])) < 1e-9
    assert plans["turn"].schedule.phases[-1].left.yaw == pytest.approx(3 * 0.5 * 0.72)


@pytest.mark.parametrize("name", list(COMMANDS))
def test_zmp_stays_inside_the_support_polygon(plans, name):
    plan = plans[name]
    desired = plan.zmp_margins(plan.zmp_ref)
    realised = plan.zmp_margins()
    assert desired.min() > 0.010  # the desired ZMP keeps >= 1 cm from every edge
    assert realised.min() > 0.004, f"{name}: realised ZMP margin {realised.min() * 1e3:.1f} mm"
    # The CoM ends at rest between the feet.
    last = plan.schedule.phases[-1]
    np.testing.assert_allclose(plan.lipm.com[-1], 0.5 * (last.left.xy + last.right.xy), atol=2e-3)
    assert np.abs(plan.lipm.com_vel[-1]).max() < 5e-3


def test_preview_controller_tracks_a_step():
    dt = 0.02
    ctrl = ZmpPreviewController(dt, 0.16, q_y=1.0, r=1e-6, horizon=1.0)
    assert ctrl.n_preview == 50 and ctrl.G_p.shape == (50,)
    assert abs(ctrl.G_p[-1]) < 0.01 * abs(ctrl.G_p[0])  # the preview gains die out within the horizon
    ref = np.zeros((200, 2))
    ref[50:, 0] = 0.03
    traj = ctrl.run(ref, np.zeros(2))
    np.testing.assert_allclose(traj.zmp, traj.com - 0.16 / 9.81 * traj.com_acc, atol=1e-12)
    assert traj.com[-1, 0] == pytest.approx(0.03, abs=1e-5) and traj.com[-1, 1] == 0.0
    assert traj.com[40, 0] > 0.0  # the preview starts moving before the step
    # The pendulum integrates the jerk exactly.
    np.testing.assert_allclose(np.diff(traj.com_acc[:, 0]), traj.jerk[:-1, 0] * dt, atol=1e-12)
    with pytest.raises(
        GaitError, match=r"ZMP preview: field 'com_height': expected a finite value > 0, found 0"
    ):
        ZmpPreviewController(dt, 0)


def test_swing_profiles_are_smooth_and_reach_the_step_height(plans):
    for tau, (s, ds), (h, dh) in ((0.0, min_jerk(0.0), lift(0.0)), (1.0, min_jerk(1.0), lift(1.0))):
        assert (s, ds, h, dh) == pytest.approx((tau, 0.0, 0.0, 0.0))
    assert lift(0.5) == pytest.approx((1.0, 0.0))
    plan = plans["forward"]
    feet = plan.feet
    assert feet.pos[:, :, 2].max() == pytest.approx(plan.start.ground_z + 0.02, abs=2e-4)
    # Stance feet do not move; the velocity vanishes at lift-off and touch-down.
    assert np.abs(feet.vel[plan.stance]).max() == 0.0
    np.testing.assert_array_equal(
        feet.pos[1:][plan.stance[1:] & plan.stance[:-1]], feet.pos[:-1][plan.stance[1:] & plan.stance[:-1]]
    )
    # Finite differences of the positions agree with the analytic velocity (smooth, no jumps).
    fd = np.gradient(feet.pos, 1.0 / plan.fps, axis=0)
    assert np.abs(fd - feet.vel).max() < 0.05 * np.abs(feet.vel).max()


def test_explicit_footsteps(model, tmp_path):
    start = standing_pose(model)
    steps = [
        Footstep(Side.RIGHT, (0.03, -0.022)),
        Footstep(Side.LEFT, (0.05, 0.022), 0.1),
        Footstep(Side.RIGHT, (0.05, -0.022), 0.1),
    ]
    timing = GaitTiming()
    schedule = schedule_from_footsteps(steps, start.left, start.right, timing)
    assert [p.swing for p in schedule.phases] == [None, Side.RIGHT, None, Side.LEFT, None, Side.RIGHT, None]
    assert schedule.duration == pytest.approx(0.6 + 3 * timing.step - timing.double_support + 0.8)
    plan = plan_gait(model, footsteps=steps, duration=3.0)
    assert plan.times[-1] == pytest.approx(3.0) and plan.command is None
    assert plan.zmp_margins().min() > 0.004
    path = tmp_path / "steps.json"
    path.write_text(
        json.dumps(
            [{"side": "right", "x": 0.03, "y": -0.022}, {"side": "left", "x": 0.05, "y": 0.022, "yaw": 0.1}]
        )
    )
    assert footsteps_from_json(path) == steps[:2]
    path.write_text(json.dumps([{"side": "middle", "x": 0.0, "y": 0.0}]))
    with pytest.raises(GaitError) as err:
        footsteps_from_json(path)
    assert str(err.value) == f"{path}: footsteps[0]: field 'side': expected 'left' or 'right', found 'middle'"
    path.write_text(json.dumps([{"side": "left", "x": "far", "y": 0.0}]))
    with pytest.raises(GaitError, match=r"footsteps\[0\]: field 'x': expected a finite number, found 'far'"):
        footsteps_from_json(path)


def test_too_short_or_bad_commands_are_named(model):
    start = standing_pose(model)
    with pytest.raises(GaitError) as err:
        plan_from_command(0.1, 0.0, 0.0, 1.0, start.left, start.right, GaitTiming())
    # 0.6 s standing + one 0.5 s step - its 0.167 s double support + 0.8 s standing
    assert str(err.value) == "duration: expected >= 1.733 s for one step with this timing, found 1.0 s"
    with pytest.raises(GaitError, match=r"command: field 'vx': expected a finite value, found nan"):
        plan_from_command(float("nan"), 0.0, 0.0, 3.0, start.left, start.right, GaitTiming())
    with pytest.raises(GaitError, match=r"gait parameters: field 'step_height': expected a finite value > 0"):
        GaitParameters(step_height=0.0)


def test_polygon_helpers():
    square = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float))
    assert len(square) == 4
    assert polygon_margin(np.array([0.5, 0.5]), square) == pytest.approx(0.5)
    assert polygon_margin(np.array([0.5, 0.1]), square) == pytest.approx(0.1)
    assert polygon_margin(np.array([1.5, 0.5]), square) == pytest.approx(-0.5)


def test_default_gait_is_inside_the_servo_envelope(model):
    """The default walk asks at most ~70 % of any servo's speed and torque; the earlier brisk
    gait (0.36 s steps, 2 cm lift, straight legs) asked about twice the knee's velocity limit."""
    from policies.gait.demands import servo_demands
    from policies.gait.gait_ik import reference_from_plan

    default = servo_demands(model, reference_from_plan(model, plan_gait(model, duration=3.0))[0])
    assert default.speed_ratio.max() < 0.7 and default.torque_ratio.max() < 0.8
    assert default.over(1.0) == []
    brisk = servo_demands(model, reference_from_plan(model, plan_gait(model, BRISK, duration=3.0))[0])
    assert brisk.speed_ratio[[SPEC.index("m3_flex2"), SPEC.index("m4_flex2")]].min() > 1.5
    assert {"m3_flex2", "m4_flex2"} <= set(brisk.over(1.0))


def test_servo_torque_of_a_standing_reference_is_the_weight_on_the_legs(model):
    """Standing still, the demand is static: the knees carry the body's weight, the arms and the
    head their own, and nothing moves (zero speed)."""
    from handroid_data.reference_motion import reference_from_qpos
    from policies.gait.demands import servo_demands

    still = reference_from_qpos(model, np.repeat(model.key("home").qpos[None], 5, axis=0), 50.0)
    demands = servo_demands(model, still)
    assert demands.peak_speed.max() < 1e-9
    knees = [SPEC.index("m3_flex2"), SPEC.index("m4_flex2")]
    assert 0.05 < demands.peak_torque[knees].min() < demands.peak_torque[knees].max() < 0.6
    np.testing.assert_allclose(demands.peak_torque[knees[0]], demands.peak_torque[knees[1]], rtol=0.05)
