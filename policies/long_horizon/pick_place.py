"""Phase ``pick_place``: the re-docked hand grasps the bottle from the side and places it upright
into the box. The grasp (steps 1-4) is either the diffusion grasp policy of
``PickPlaceConfig.grasp_policy`` (:mod:`policies.long_horizon.policy_grasp`, trained on
demonstrations of the scripted grasp below: :mod:`policies.long_horizon.grasp_demos`) or scripted;
the carry and place (steps 5-6) are scripted.

The scripted steps know the bottle's and the box's poses (read from the simulation; on hardware
a pose tracker would give them). The scripted grasp is the scripted grasp operator's
``side`` strategy (``recorders/grasp_operator.py``, ``GraspScript._plan_side``; re-derived
here because ``policies`` may not import ``recorders``): the palm faces the bottle radially
from the arm base, the fingers (stacked vertically) point across it and wrap round it as the
MCP and PIP joints close, pressing it against the palm (a power grasp). The FR3 moves the
flange under IK (:class:`envs.arm_ik.ArmIK`, solved every control period along straight lines
with the orientation slerped). Sequence (durations from :class:`PickPlaceConfig`):

1. **Clear** the floor: the flange rises ``clear_lift`` straight up from the dock.
2. **Pre-grasp**: joint-space move to the first reachable of the poses ``pre_grasp`` (back
   from the grasp along the palm normal and high above it); then straight down.
3. **Advance** along the palm normal to the grasp (palm ``clearance`` off the bottle, palm
   centre ``height`` above the floor, the bottle ``lateral`` along the fingers from it).
4. **Close** the hand (:func:`power_grasp_pose`), **lift** ``lift``.
5. **Carry**: where the bottle now sits in the hand is measured (torso frame), and the torso
   goes to the pose that puts the bottle's centre over the box's centre with its bottom
   ``carry_clearance`` above the walls, turned about the vertical by the bearing from the
   bottle to the box (the palm keeps facing away from the arm base).
6. **Lower** until the bottle's bottom is ``release_height`` above the box's floor, **open**
   the hand, **rise** ``rise`` straight up out of the box, then **withdraw** along the palm normal.

World frame = arm base, z up; m, rad, s. Torso axes in the grasp: x = palm normal (toward the
bottle), y down, z toward the thumb.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from envs.arm_ik import ArmIK
from envs.grasp_task import power_grasp
from envs.handroid_body import TORSO
from envs.long_horizon_scene import BOTTLE, BOTTLE_BODY, BOX, BOX_BODY
from envs.long_horizon_sim import LongHorizonSim
from envs.long_horizon_task import CheckOutcome, body_pose
from envs.scenes import MOUNT_MAT, MOUNT_POS, TORSO_HALF
from handroid_data.arm_spec import ARM_HOME
from policies.long_horizon.policy_grasp import policy_grasp
from policies.long_horizon.program import MAX_JOINT_STEP, PhaseContext, ProgramError, require_positive

SHIPPED_GRASP_POLICY = Path(__file__).resolve().parents[2] / "assets" / "policies" / "grasp_long_horizon"
"""The diffusion grasp policy trained in this scene (``docs/long_horizon.md``), the default grasp."""
SCRIPTED_GRASP_STEPS = ("clear_s", "pre_grasp_s", "descend_s", "advance_s", "close_s", "lift_s")
"""The durations of steps 1-4 (the grasp that ``grasp_policy`` replaces)."""
# Torso axes of the side grasp at bearing 0: x (palm normal) along +x, y down, z (thumb) to +y.
_SIDE_AXES = np.column_stack([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class PickPlaceConfig:
    """The scripted pick-and-place motion (m, rad, s).

    Args:
        height: palm centre above the floor at the grasp (the bottle's mid-height).
        lateral: bottle centre from the palm centre along the fingers (toward the thumb).
        clearance: palm face to bottle surface at the grasp.
        leg_flex: middle / ring fingers' MCP and PIP flexion when closed.
        arm_flex: index / little fingers' MCP and PIP flexion when closed.
        thumb_flex: the thumb's three flexions when closed.
        clear_lift: first rise of the flange from the dock, clear of the floor.
        pre_grasp: the pre-grasp poses tried in order, (standoff back from the grasp along the
            palm normal, height above it), the first the arm reaches: high, so the joint-space
            move there stays clear of the floor (a finger hit it at 10 cm); the hand then
            descends on a straight line and advances along the palm normal. A bottle near the
            arm base is reached only with a short standoff.
        lift: rise with the bottle held.
        carry_clearance: bottle bottom above the box walls' top while carried over them.
        release_height: bottle bottom above the box's floor when the hand opens.
        withdraw: how far the palm backs off along its normal after the rise.
        rise: how far the open hand rises off the released bottle.
        carry_turns: the torso turns about the vertical tried over the box, in order, as
            fractions of the bearing from the bottle to the box (the first the arm reaches).
        clear_s, pre_grasp_s, descend_s, advance_s, close_s, lift_s, carry_s, lower_s, open_s,
            withdraw_s, rise_s: the steps' durations.
        grasp_policy: a diffusion grasp policy folder (``handroid train grasp``) that grasps and
            lifts the bottle instead of the scripted steps 1-4
            (:func:`policies.long_horizon.policy_grasp.policy_grasp`; default: the shipped
            :data:`SHIPPED_GRASP_POLICY`); ``None``: the scripted steps.
        policy_grasp_s: how long (s) the policy drives before the carry (its demonstrations'
            steps 1-4 last 8.5 s).
    """

    height: float = 0.08
    lateral: float = 0.07
    clearance: float = 0.0
    leg_flex: tuple[float, float] = (1.4, 1.1)
    arm_flex: tuple[float, float] = (0.9, 1.0)
    thumb_flex: tuple[float, float, float] = (0.3, 0.3, 0.3)
    clear_lift: float = 0.10
    pre_grasp: tuple[tuple[float, float], ...] = (
        (0.10, 0.20), (0.06, 0.20), (0.03, 0.20), (0.10, 0.15), (0.06, 0.15), (0.10, 0.10)
    )  # fmt: skip
    lift: float = 0.25
    carry_clearance: float = 0.04
    release_height: float = 0.08
    withdraw: float = 0.06
    rise: float = 0.15
    carry_turns: tuple[float, ...] = (1.0, 0.75, 0.5, 0.25, 0.0, 1.25)
    clear_s: float = 1.0
    pre_grasp_s: float = 2.5
    descend_s: float = 1.5
    advance_s: float = 1.0
    close_s: float = 1.0
    lift_s: float = 1.5
    carry_s: float = 3.0
    lower_s: float = 1.5
    open_s: float = 0.8
    withdraw_s: float = 1.0
    rise_s: float = 1.0
    grasp_policy: Path | None = SHIPPED_GRASP_POLICY
    policy_grasp_s: float = 9.0

    def __post_init__(self) -> None:
        positive = (
            "height",
            "lateral",
            "clear_lift",
            "lift",
            "carry_clearance",
            "withdraw",
            "rise",
        )
        durations = tuple(n for n in self.__dataclass_fields__ if n.endswith("_s"))
        require_positive(self, (*positive, *durations))
        for name in ("clearance", "release_height"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ProgramError(f"PickPlaceConfig: {name}: expected a number >= 0, got {value!r}")
        pre = [v for pair in self.pre_grasp for v in pair]
        if not self.pre_grasp or len(pre) != 2 * len(self.pre_grasp) or min(pre) < 0:
            raise ProgramError(
                "PickPlaceConfig: pre_grasp: expected (standoff, height) pairs of numbers >= 0 m, "
                f"got {self.pre_grasp!r}"
            )
        for name in ("carry_turns",):
            values = getattr(self, name)
            if not values or not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
                raise ProgramError(
                    f"PickPlaceConfig: {name}: expected one or more finite numbers, got {values!r}"
                )

    @property
    def action_s(self) -> float:
        """Length (s) of the whole action: the grasp (the scripted steps, or ``policy_grasp_s``)
        and the place."""
        durations = [n for n in self.__dataclass_fields__ if n.endswith("_s") and n != "policy_grasp_s"]
        place = sum(getattr(self, n) for n in durations if n not in SCRIPTED_GRASP_STEPS)
        scripted = sum(getattr(self, n) for n in SCRIPTED_GRASP_STEPS)
        return place + (scripted if self.grasp_policy is None else self.policy_grasp_s)


def power_grasp_pose(config: PickPlaceConfig, closure: float) -> np.ndarray:
    """Handroid joint targets (27, spec order; rad, m for the slides) from the open hand
    (``closure`` 0) to the closed power grasp (1), as the grasp operator's
    (:func:`envs.grasp_task.power_grasp` with this phase's flexions)."""
    if not 0.0 <= closure <= 1.0:
        raise ProgramError(f"closure: expected a number in [0, 1], got {closure!r}")
    return power_grasp(config.leg_flex, config.arm_flex, config.thumb_flex, closure)


def rot_z(angle: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle`` (rad) about world z."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def side_grasp(bottle_xy: np.ndarray, config: PickPlaceConfig) -> tuple[np.ndarray, np.ndarray]:
    """The torso pose of the side grasp of a bottle standing at ``bottle_xy`` (m, world):
    position (3,) m and rotation (3, 3), palm facing the bottle radially from the arm base."""
    xy = np.asarray(bottle_xy, float)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise ProgramError(f"bottle_xy: expected 2 finite values (m), got {np.asarray(bottle_xy).tolist()}")
    rot = rot_z(math.atan2(xy[1], xy[0])) @ _SIDE_AXES
    normal, along = rot[:, 0], rot[:, 2]
    reach = TORSO_HALF[0] + BOTTLE.radius + config.clearance
    pos = np.array([*xy, config.height]) - reach * normal + config.lateral * along
    return pos, rot


def flange_for_torso(pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The flange pose (position m, wxyz quaternion; world) that holds the torso at ``pos``,
    ``rot`` (the inverse of the mount transform, :data:`envs.scenes.MOUNT_POS`, ``MOUNT_MAT``)."""
    flange_rot = rot @ MOUNT_MAT.T
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(flange_rot).ravel())
    return pos - flange_rot @ np.asarray(MOUNT_POS), quat


def _slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    q1 = -q1 if float(q0 @ q1) < 0 else q1
    omega = math.acos(min(1.0, float(q0 @ q1)))
    if omega < 1e-9:
        return q0
    return (math.sin((1 - s) * omega) * q0 + math.sin(s * omega) * q1) / math.sin(omega)


def move_flange(
    ctx: PhaseContext,
    ik: ArmIK,
    goal: tuple[np.ndarray, np.ndarray],
    seconds: float,
    hand: tuple[np.ndarray, np.ndarray] | None = None,
) -> float:
    """Move the flange from where its targets hold it to ``goal`` (position m, wxyz; world) on a
    straight line, orientation slerped, cosine profile, IK every control period; ``hand``: joint
    targets (27,) interpolated from the first to the second on the way. Returns the last
    solve's position error (m)."""
    q = ctx.sim.arm_targets
    start_pos, start_quat = ik.flange_pose(q)
    steps = max(1, int(round(seconds / ctx.sim.control_dt)))
    error = 0.0
    for k in range(1, steps + 1):
        s = 0.5 - 0.5 * math.cos(math.pi * k / steps)
        pos = start_pos + s * (goal[0] - start_pos)
        result = ik.solve(pos, _slerp(start_quat, goal[1], s), q_init=q, max_iters=30)
        # At most MAX_JOINT_STEP per period: near a singularity the posture-free solve flipped
        # between branches, the targets jumping 0.5 rad each period (the plate tore off).
        q = q + np.clip(result.q - q, -MAX_JOINT_STEP, MAX_JOINT_STEP)
        error = result.position_error
        joints = None if hand is None else hand[0] + s * (hand[1] - hand[0])
        ctx.tick(joint_targets=joints, arm_targets=q)
    return error


def _reach(
    ctx: PhaseContext, ik: ArmIK, poses: list[tuple[np.ndarray, np.ndarray]], what: str
) -> tuple[np.ndarray, int]:
    """Arm joints (7, rad) for the first flange pose of ``poses`` (position m, wxyz; world) the
    arm reaches (pulled toward home; solved from home, then from the targets now), and its
    index; fails the phase when it reaches none."""
    for k, (pos, quat) in enumerate(poses):
        for start in (np.array(ARM_HOME), ctx.sim.arm_targets):
            result = ik.solve(pos, quat, q_init=start, max_iters=500)
            if result.converged:
                return result.q, k
    ctx.fail(
        f"the {what} pose is out of the arm's reach: flange at {np.round(pos, 3).tolist()} m, "
        f"IK error {result.position_error * 1000:.1f} mm, {math.degrees(result.rotation_error):.1f} deg"
    )
    raise AssertionError("unreachable")  # ctx.fail raises


def _carry_pose(
    ctx: PhaseContext,
    ik: ArmIK,
    box: np.ndarray,
    in_hand: np.ndarray,
    torso_rot: np.ndarray,
    bearing: float,
    height: float,
    turns: tuple[float, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """The torso rotation (3, 3) and arm joints (7, rad) that hold the bottle's base (at
    ``in_hand``, torso frame) over the box's centre at ``height`` (m): the torso turned about
    world z by the first of ``turns`` (fractions of ``bearing``, rad: bottle to box as seen from
    the arm base) the arm reaches. Fails the phase when it reaches none."""
    for fraction in turns:
        rot = rot_z(fraction * bearing) @ torso_rot
        pose = flange_for_torso(np.array([box[0], box[1], height]) - rot @ in_hand, rot)
        for start in (np.array(ARM_HOME), ctx.sim.arm_targets):
            result = ik.solve(pose[0], pose[1], q_init=start, max_iters=500)
            if result.converged:
                return rot, result.q
    ctx.fail(
        f"no carry pose over the box at {np.round(box[:2], 3).tolist()} m is in the arm's reach "
        f"(torso turns {[round(f * bearing, 2) for f in turns]} rad tried)"
    )
    raise AssertionError("unreachable")  # ctx.fail raises


def scripted_grasp(ctx: PhaseContext, config: PickPlaceConfig) -> None:
    """Steps 1-4 (module docstring): clear the floor, pre-grasp, advance, close, lift. Fails
    the phase (``ctx.fail``) when the pre-grasp is out of the arm's reach."""
    # Lines are tracked without the pull toward ARM_HOME: from the dock's pose it slides the
    # redundant arm along its null space (0.7 rad in one period for a 0.5 mm step), which tears
    # the plate off the magnet. The far poses (pre-grasp, over the box) are solved with it, so
    # the arm reaches them in a configuration like home, not one wandered to.
    sim, ik, far = ctx.sim, ArmIK(posture_cost=0.0), ArmIK()
    opened, closed = power_grasp_pose(config, 0.0), power_grasp_pose(config, 1.0)
    bottle, _ = body_pose(sim, BOTTLE_BODY)
    grasp_pos, rot = side_grasp(bottle[:2], config)
    normal = rot[:, 0]
    ctx.event(
        "task",
        text="grasp the bottle (scripted side grasp)",
        action="grasp",
        bottle=np.round(bottle, 4).tolist(),
    )

    flange, quat = ik.flange_pose(sim.arm_targets)
    move_flange(
        ctx, ik, (flange + [0.0, 0.0, config.clear_lift], quat), config.clear_s, (sim.joint_targets, opened)
    )
    backs = [grasp_pos - standoff * normal for standoff, _ in config.pre_grasp]
    highs = [
        flange_for_torso(b + [0.0, 0.0, h], rot) for b, (_, h) in zip(backs, config.pre_grasp, strict=True)
    ]
    q_pre, k = _reach(ctx, far, highs, "pre-grasp")
    ctx.move_arm(q_pre, config.pre_grasp_s)
    move_flange(ctx, ik, flange_for_torso(backs[k], rot), config.descend_s)
    move_flange(ctx, ik, flange_for_torso(grasp_pos, rot), config.advance_s)
    move_flange(ctx, ik, flange_for_torso(grasp_pos, rot), config.close_s, (opened, closed))
    move_flange(ctx, ik, flange_for_torso(grasp_pos + [0.0, 0.0, config.lift], rot), config.lift_s)


def check_grasped(sim: LongHorizonSim, lift: float = PickPlaceConfig().lift) -> CheckOutcome:
    """The bottle's base at least half the grasp's ``lift`` (m) above the floor: in the hand."""
    z = float(body_pose(sim, BOTTLE_BODY)[0][2])
    return CheckOutcome(z >= lift / 2, f"bottle base at {z:.3f} m (>= {lift / 2:g})")


def run_pick_place(ctx: PhaseContext, config: PickPlaceConfig) -> None:
    """Phase 5's action (module docstring): grasp the bottle (:func:`scripted_grasp`, or the
    diffusion grasp policy of ``config.grasp_policy``), check it is in the hand, carry it over
    the box, lower it in, release, withdraw. Fails the phase (``ctx.fail``) when a pose is out of
    the arm's reach or the bottle is not in the hand after the lift."""
    if config.grasp_policy is None:
        scripted_grasp(ctx, config)
    else:
        policy_grasp(ctx, config.grasp_policy, config.policy_grasp_s)
    sim, ik, far = ctx.sim, ArmIK(posture_cost=0.0), ArmIK()
    opened = power_grasp_pose(config, 0.0)
    grasped = check_grasped(sim, config.lift)
    if not grasped.passed:
        ctx.fail(f"the bottle is not in the hand after the lift: {grasped.detail}")
    bottle, _ = body_pose(sim, BOTTLE_BODY)
    torso, torso_rot = body_pose(sim, TORSO)
    in_hand = torso_rot.T @ (bottle - torso)  # bottle base (body origin) in the torso frame
    box, box_rot = body_pose(sim, BOX_BODY)
    # Carried at the lifted height at least: high over the obstacle (0.20 m) on the way.
    over = max(box[2] + 2 * BOX.half[2] + config.carry_clearance, bottle[2])
    bearing = math.atan2(box[1], box[0]) - math.atan2(bottle[1], bottle[0])
    ctx.event("task", text="carry the bottle over the box", action="carry", box=np.round(box, 4).tolist())
    place_rot, q_over = _carry_pose(ctx, far, box, in_hand, torso_rot, bearing, over, config.carry_turns)
    # A straight line (not a joint-space move, whose path swept the hand into the obstacle).
    move_flange(ctx, ik, ik.flange_pose(q_over), config.carry_s)

    def torso_for_bottle(z: float) -> np.ndarray:
        return np.array([box[0], box[1], z]) - place_rot @ in_hand

    floor = box[2] + BOX.wall + config.release_height
    move_flange(ctx, ik, flange_for_torso(torso_for_bottle(floor), place_rot), config.lower_s)
    ctx.event("task", text="release the bottle into the box", action="release")
    here = flange_for_torso(torso_for_bottle(floor), place_rot)
    move_flange(ctx, ik, here, config.open_s, (sim.joint_targets, opened))
    # Straight up first: the open fingers slide up off the bottle. Backing off along the palm
    # normal first drew the fingertips (beyond the bottle) through it and dragged the box 12 cm.
    up = torso_for_bottle(floor) + [0.0, 0.0, config.rise]
    move_flange(ctx, ik, flange_for_torso(up, place_rot), config.rise_s)
    move_flange(
        ctx, ik, flange_for_torso(up - config.withdraw * place_rot[:, 0], place_rot), config.withdraw_s
    )
