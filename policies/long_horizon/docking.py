"""Arm-side docking (phase ``dock``): the humanoid crouches onto its hands, the FR3 brings the
energised flange onto its back plate under IK, lifts it and the robot switches to the hand.

The FR3 moves to the robot, not the robot to the arm. Sequence (times from :class:`DockConfig`):

1. **Docking posture.** The humanoid plays the first keyframes of ``assets/keyframes/pushup.json``
   (``stand``, ``arms_forward``, ``crouch``, ``lean``; 1 s each, piecewise cosine between them):
   it crouches and puts its hands on the floor ahead of it, torso about 71 deg from upright,
   back plate facing up. It stops at ``lean`` and does not lie flat: after a push the box stands
   0.09 m ahead of the robot, and the pushup motion's ``plank`` lays the torso onto it (measured
   on seed 0: the box pushed 11.5 cm, the torso resting on its wall at 55 deg). In ``lean`` the
   plate is about 0.73 m from the arm base at 0.18 m height, inside the FR3's reach.
2. **Pre-dock.** The flange pose that would seat the plate is computed from the torso pose now
   (the plate pose a camera would give on hardware; here read from the simulation): the inverse
   of the mount transform (:data:`envs.scenes.MOUNT_POS`, :data:`~envs.scenes.MOUNT_MAT`). The
   arm moves in joint space (cosine profile) to the IK solution ``pre_dock_offset`` back from it
   along the plate normal.
3. **Approach.** The magnet is energised; the flange moves along the plate normal, IK solved
   every control period, to ``approach_gap`` short of the seat: inside the magnet's capture
   distance (5 mm, 5 deg; :mod:`envs.flange_magnet`), so the magnet catches the plate and draws
   it onto its seat. The arm never presses on the robot. Not caught after ``catch_wait_s``: the
   phase fails with the plate's distance and angle.
4. **Lift and switch.** The arm lifts the flange ``lift`` straight up (the robot hangs on the
   magnet, clear of the floor and the box), then ``switch_embodiment("hand")`` moves every
   joint to the hand pose on the magnet, as ``switch_detach`` does in reverse.

World frame = arm base, z up; m, rad, s.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from envs.arm_ik import ArmIK
from envs.handroid_body import TORSO
from envs.long_horizon_sim import LongHorizonSim
from envs.long_horizon_task import FEET, body_pose
from envs.scenes import MOUNT_MAT, MOUNT_POS
from handroid_data.spec import SPEC
from policies.long_horizon.program import PhaseContext, ProgramError, require_positive

RETREAT_OFFSET: tuple[float, float, float] = (0.0, -0.08, 0.05)
"""Where ``switch_detach`` draws the flange (m, world) from the dock: 8 cm back from the robot's
back (-y) and 5 cm up, clear of the standing humanoid."""
PUSHUP_KEYFRAMES = Path(__file__).resolve().parents[2] / "assets" / "keyframes" / "pushup.json"
"""The keyframe motion whose first poses bring the humanoid into the docking posture."""


@dataclass(frozen=True)
class AnkleBalance:
    """Centre-of-mass feedback on the ankles while the humanoid moves through poses on its feet
    (the ankle strategy; its soles are 4.8 cm long, so an open-loop pose change that leaves the
    robot moving tips it over a heel): both ankle pitch targets get
    ``kp (x_ref − x) − kd ω_y``, clipped to ``±limit``, where x is the whole robot's centre of
    mass ahead of the soles' midpoint along the torso's heading (m; from the joint encoders and
    the IMU on hardware, read from the simulation here), ω_y the torso IMU's pitch rate (rad/s,
    + pitching forward) and ``x_ref`` the offset held. ``kp = kd = 0``: open loop (the gains'
    measurements: ``docs/long_horizon.md``, *Docking*).

    Args:
        kp: ankle target (rad) per m of centre-of-mass error (+ pitches the body forward).
        kd: ankle target (rad) per rad/s of pitch rate.
        x_ref: the centre of mass's offset ahead of the soles' midpoint to hold (m).
        limit: largest correction (rad).
    """

    kp: float = 25.0
    kd: float = 0.15
    x_ref: float = 0.003
    limit: float = 0.3

    def correct(self, targets: np.ndarray, sim: LongHorizonSim, weight: float = 1.0) -> np.ndarray:
        """``targets`` (27,) with the ankle correction for ``sim``'s state now, scaled by
        ``weight`` in [0, 1]."""
        if weight <= 0.0 or (self.kp == 0.0 and self.kd == 0.0):
            return targets
        m, d = sim.model, sim.data
        _, rot = body_pose(sim, TORSO)
        forward = rot[:2, 0] / max(float(np.linalg.norm(rot[:2, 0])), 1e-9)
        soles = np.mean([d.geom_xpos[m.geom(name).id][:2] for name in FEET], axis=0)
        x = float((d.subtree_com[m.body(TORSO).id][:2] - soles) @ forward)
        pitch_rate = float((rot.T @ d.cvel[m.body(TORSO).id][:3])[1])
        delta = weight * float(
            np.clip(self.kp * (self.x_ref - x) - self.kd * pitch_rate, -self.limit, self.limit)
        )
        out = targets.copy()
        out[_ANKLES] += delta
        return out


_ANKLES = [SPEC.joint_names.index(f"{leg}_flex3") for leg in ("m3", "m4")]
"""The two ankle pitch joints (modules III and IV's distal flexion in the humanoid)."""


@dataclass(frozen=True)
class DockConfig:
    """The docking motion's poses and timing.

    Args:
        keyframes: the keyframe file (``handroid.keyframes/1``) the posture is taken from.
        posture: the keyframe names played in order (the last is the docking posture).
        keyframe_s: time (s) from one posture keyframe to the next.
        balance: the ankle feedback while the posture is played (faded out over its last
            keyframe, where the hands reach the floor).
        posture_hold_s: time (s) held in the docking posture before the arm moves.
        pre_dock_s: duration (s) of the arm's joint-space move to the pre-dock pose.
        pre_dock_offset: distance (m) of the pre-dock flange pose from the seat, along the plate normal.
        approach_s: duration (s) of the approach along the plate normal.
        approach_gap: where the approach stops (m short of the seat, < the capture distance).
        catch_wait_s: time (s) after the approach within which the magnet must have caught the plate.
        lift: how far (m, world +z) the arm lifts the caught robot.
        lift_s: duration (s) of the lift.
        switch_s: duration (s) of the humanoid -> hand joint motion on the magnet.
    """

    keyframes: Path = PUSHUP_KEYFRAMES
    posture: tuple[str, ...] = ("stand", "arms_forward", "crouch", "lean")
    keyframe_s: float = 1.0
    balance: AnkleBalance = AnkleBalance()
    posture_hold_s: float = 0.5
    pre_dock_s: float = 3.0
    pre_dock_offset: float = 0.06
    approach_s: float = 1.5
    approach_gap: float = 0.002
    catch_wait_s: float = 0.3
    lift: float = 0.15
    lift_s: float = 1.5
    switch_s: float = 2.0

    def __post_init__(self) -> None:
        names = ("keyframe_s", "posture_hold_s", "pre_dock_s", "pre_dock_offset", "approach_s")
        require_positive(self, (*names, "approach_gap", "catch_wait_s", "lift", "lift_s", "switch_s"))
        if not self.posture:
            raise ProgramError("DockConfig: posture: expected at least one keyframe name, got none")

    @property
    def action_s(self) -> float:
        """Length (s) of the whole action."""
        return (
            len(self.posture) * self.keyframe_s
            + self.posture_hold_s
            + self.pre_dock_s
            + self.approach_s
            + self.catch_wait_s
            + self.lift_s
            + self.switch_s
        )


def offset_flange_target(sim: LongHorizonSim, offset: tuple[float, float, float]) -> np.ndarray:
    """Arm joints (7, rad) that move the flange by ``offset`` (m, world = arm base) from where
    its targets hold it now, keeping its orientation."""
    ik = ArmIK()
    q_now = sim.arm_targets
    pos, quat = ik.flange_pose(q_now)
    result = ik.solve(pos + np.asarray(offset), quat, q_init=q_now, max_iters=200)
    if not result.converged:
        raise ProgramError(
            f"retract_offset: the flange cannot reach {np.round(pos + offset, 3).tolist()} m "
            f"(IK error {result.position_error * 1000:.1f} mm)"
        )
    return result.q


def posture_poses(path: Path, names: tuple[str, ...]) -> np.ndarray:
    """The joint poses (len(names), 27) (spec order; rad, m for the slides) of the keyframes
    ``names`` in the keyframe file ``path``."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise ProgramError(f"keyframes: {path}: expected a readable keyframe JSON file ({exc})") from exc
    if not isinstance(data, dict) or tuple(data.get("joint_names", ())) != SPEC.joint_names:
        raise ProgramError(f"keyframes: {path}: field 'joint_names': expected the spec's 27 names in order")
    frames = {k.get("name"): k.get("q") for k in data.get("keyframes", []) if isinstance(k, dict)}
    poses = []
    for name in names:
        q = frames.get(name)
        if q is None:
            known = sorted(map(str, frames))
            raise ProgramError(f"keyframes: {path}: expected a keyframe {name!r}, got {known}")
        if len(q) != len(SPEC.joints):
            raise ProgramError(f"keyframes: {path}: keyframe {name!r}: expected 27 values, got {len(q)}")
        poses.append(q)
    return np.asarray(poses, float)


def seat_pose(sim: LongHorizonSim) -> tuple[np.ndarray, np.ndarray]:
    """The flange pose (position (3,) m, rotation (3, 3), world) at which the plate on the torso's
    back, where it is now, would sit seated on the magnet's face."""
    torso_pos, torso_rot = body_pose(sim, TORSO)
    rot = torso_rot @ MOUNT_MAT.T
    return torso_pos - rot @ np.asarray(MOUNT_POS), rot


def _quat(rot: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot).ravel())
    return quat


def move_flange_line(
    ctx: PhaseContext, ik: ArmIK, start: np.ndarray, goal: np.ndarray, quat: np.ndarray, seconds: float
) -> float:
    """Move the flange from ``start`` to ``goal`` (m, world) along a straight line (cosine
    profile) at orientation ``quat`` (wxyz), IK solved every control period from the last
    targets; returns the last solve's position error (m)."""
    steps = max(1, int(round(seconds / ctx.sim.control_dt)))
    q, error = ctx.sim.arm_targets, 0.0
    for k in range(1, steps + 1):
        s = 0.5 - 0.5 * math.cos(math.pi * k / steps)
        result = ik.solve(start + s * (goal - start), quat, q_init=q, max_iters=30)
        q, error = result.q, result.position_error
        ctx.tick(arm_targets=q)
    return error


def play_poses(
    ctx: PhaseContext,
    poses: np.ndarray,
    seconds: float,
    balance: AnkleBalance,
    start: np.ndarray | None = None,
    fade_last: bool = False,
) -> np.ndarray:
    """Move the joint targets from ``start`` (27,; ``None``: the targets in force) through
    ``poses`` (K, 27), ``seconds`` s each, cosine profile, the ankles corrected by ``balance``
    (its weight falling from 1 to 0 over the last pose with ``fade_last``: the hands reach the
    floor there); returns the last nominal targets (without the correction)."""
    steps = max(1, int(round(seconds / ctx.sim.control_dt)))
    nominal = ctx.sim.joint_targets if start is None else np.asarray(start, float)
    for i, pose in enumerate(poses):
        start = nominal
        for k in range(1, steps + 1):
            s = 0.5 - 0.5 * math.cos(math.pi * k / steps)
            nominal = start + s * (pose - start)
            weight = 1.0 - k / steps if fade_last and i == len(poses) - 1 else 1.0
            ctx.tick(joint_targets=balance.correct(nominal, ctx.sim, weight))
    return nominal


def run_dock(ctx: PhaseContext, config: DockConfig, nominal: np.ndarray | None = None) -> None:
    """Phase 4's action (module docstring): posture, pre-dock, approach with the magnet on, lift,
    switch to the hand. ``nominal``: the joint targets the posture starts from, without a balance
    correction in force (``None``: the targets in force). Fails the phase (``ctx.fail``) when the
    plate is out of the arm's reach or the magnet does not catch it."""
    sim = ctx.sim
    poses = posture_poses(config.keyframes, config.posture)
    ctx.walker = None  # the velocity policy lets go: the posture's targets drive the robot now
    text = "crouch onto the hands, back plate up"
    ctx.event("task", text=text, action="posture", keyframes=list(config.posture))
    play_poses(ctx, poses, config.keyframe_s, config.balance, start=nominal, fade_last=True)
    ctx.hold(config.posture_hold_s)

    ik = ArmIK()
    seat, rot = seat_pose(sim)
    normal = -rot[:, 2]  # from the plate out of the robot's back (the flange z axis points in)
    quat = _quat(rot)
    pre = seat + config.pre_dock_offset * normal
    result = ik.solve(pre, quat, q_init=sim.arm_targets, max_iters=500)
    if not result.converged:
        ctx.fail(
            f"the plate is out of the arm's reach: pre-dock flange at {np.round(pre, 3).tolist()} m, "
            f"IK error {result.position_error * 1000:.1f} mm, {math.degrees(result.rotation_error):.1f} deg"
        )
    text = "bring the flange over the back plate"
    ctx.event("task", text=text, action="pre_dock", flange=np.round(pre, 4).tolist())
    ctx.move_arm(result.q, config.pre_dock_s)

    sim.magnet.engage()
    ctx.event("task", text="energise the magnet and approach the plate", action="magnet_engage")
    seat, rot = seat_pose(sim)  # the robot may have settled while the arm moved
    goal = seat - config.approach_gap * rot[:, 2]
    move_flange_line(ctx, ik, pre, goal, _quat(rot), config.approach_s)
    for _ in range(int(round(config.catch_wait_s / sim.control_dt))):
        if sim.magnet.attached:
            break
        ctx.tick()
    if not sim.magnet.attached:
        magnet, cfg = sim.magnet, sim.magnet.config
        ctx.fail(
            f"the magnet did not catch the plate: {magnet.distance * 1000:.1f} mm, "
            f"{math.degrees(magnet.angle):.1f} deg off (capture within "
            f"{cfg.capture_distance * 1000:g} mm, {math.degrees(cfg.capture_angle):g} deg)"
        )
    ctx.event("task", text="the magnet caught the plate", action="magnet_catch")
    flange, flange_quat = ik.flange_pose(sim.arm_targets)
    move_flange_line(ctx, ik, flange, flange + np.array([0.0, 0.0, config.lift]), flange_quat, config.lift_s)
    sim.switch_embodiment("hand", duration=config.switch_s)
    ctx.event("embodiment_switch", embodiment="hand")
