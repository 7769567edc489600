"""Walking and pushing with the velocity policy: a route from the known layout, and the commands.

The humanoid walks under :class:`policies.velocity.policy.VelocityController`; this module only
chooses its command (vx, vy m/s in the heading frame, yaw rate rad/s) every control period from
where the torso is (world frame = arm base, z up) and where it should go:

* :func:`navigation_route`: waypoints (m, world xy) from the layout: level with the start to
  beyond the obstacle's far side (+x), past the obstacle there, then beside the box, level with
  the push start (so the box is never crossed), then the push start itself, reached facing the
  goal (:func:`envs.long_horizon_task.push_start`);
* :func:`velocity_command`: a proportional walk toward the current waypoint turned into the
  heading frame, capped to the commands the policy was trained on, and a yaw rate that turns
  the robot toward its direction of travel (or, near the last waypoint, the final heading);
  the walk slows with the heading error and stops beyond ``turn_in_place`` (turn first);
* :func:`push_command`: walking slowly into the box along the line from the goal through the
  box's centre (re-drawn every period from where the box is), facing the goal;
  :func:`push_box` walks the robot back onto that line behind the box once it is
  ``realign`` off it (the walker barely steps sideways) and stops inside the goal.

The policy is trained on the humanoid scene's floor; here it walks the long-horizon scene's
(the same floor friction; elliptic cones, which the manipulation props need).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from envs.handroid_body import TORSO
from envs.long_horizon_scene import BOX, BOX_BODY, BOX_GOAL_XY, DOCK_TORSO_POS, OBSTACLE, LongHorizonLayout
from envs.long_horizon_task import body_pose, heading, push_start
from policies.long_horizon.program import PhaseContext, ProgramError, require_positive

if TYPE_CHECKING:
    from policies.velocity.evaluate import Controller

WALKER_POLICY = Path(__file__).resolve().parents[2] / "assets" / "policies" / "velocity_walker"
"""The default walker: the velocity teacher at iteration 2,999 (``handroid train velocity``; the
shipped teacher until session 14), with which the walk, the push and the dock were tuned and
measured. The later teacher in ``assets/policies/velocity`` (iteration 6,999: sideways steps,
push robustness) has not been validated in this scene; ``--walker`` takes it."""


@dataclass(frozen=True)
class WalkConfig:
    """How the velocity policy is commanded toward a waypoint.

    Args:
        policy: a velocity policy folder (``handroid train velocity``) or a student folder.
        speed: cruise speed (m/s) toward a waypoint.
        gain: proportional gain (1/s) from distance to commanded speed, below ``speed``.
        vx: the forward command's range (m/s); ``vy``: the sideways command's bound (m/s);
            ``yaw_rate``: the yaw-rate command's bound (rad/s) — within the policy's training
            ranges.
        yaw_gain: proportional gain (1/s) from heading error to yaw-rate command.
        pass_radius: distance (m) at which an intermediate waypoint counts as passed.
        arrive_radius: distance (m) to the last waypoint at which the robot stops walking.
        face_radius: within this distance (m) of the last waypoint the robot turns to the
            final heading rather than toward its direction of travel.
        heading_tol: heading error (rad) at the last waypoint below which it stops turning.
        back_off: how far (m) the robot walks backward from where it stands, keeping its
            heading, before it turns toward the route (the dock faces the obstacle: a robot that
            turns on the spot there sweeps its arms into it).
        turn_in_place: heading error (rad) to the direction of travel at and beyond which the
            robot turns on the spot; below it the walking speed falls linearly with the error
            (a robot that walks on while turning drifts along its old heading, into what lies
            ahead of it).
    """

    policy: Path = WALKER_POLICY
    speed: float = 0.2
    gain: float = 2.0
    vx: tuple[float, float] = (-0.1, 0.25)
    vy: float = 0.1
    yaw_rate: float = 0.5
    yaw_gain: float = 2.0
    pass_radius: float = 0.06
    arrive_radius: float = 0.03
    face_radius: float = 0.2
    heading_tol: float = math.radians(8.0)
    turn_in_place: float = math.radians(60.0)
    back_off: float = 0.08

    def __post_init__(self) -> None:
        positive = ("speed", "gain", "vy", "yaw_rate", "yaw_gain")
        require_positive(self, (*positive, "pass_radius", "arrive_radius", "face_radius", "turn_in_place"))
        if not (math.isfinite(self.back_off) and self.back_off >= 0):
            raise ProgramError(f"WalkConfig: back_off: expected a distance >= 0 m, got {self.back_off!r}")
        if not self.vx[0] < 0 < self.vx[1]:
            raise ProgramError(f"WalkConfig: vx: expected (backward < 0 < forward) m/s, got {self.vx!r}")


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped to [-pi, pi)."""
    return float((angle + math.pi) % (2.0 * math.pi) - math.pi)


def navigation_route(
    layout: LongHorizonLayout, box_xy: np.ndarray | None = None, start_xy: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """The waypoints (K, 2) m, world, from the dock to the push start, and the final heading (rad).

    Level with the start (along +x, clear of the obstacle's near face) to 0.14 m beyond the
    obstacle's far (+x) corner radius, then past the obstacle there, then beside the push start,
    the box's corner radius plus 9 cm off the push line toward the dock's side (-y for the
    layouts' ranges), then the push start. ``box_xy``: where the box is now (default: the
    layout's); ``start_xy``: where the robot starts (default: the dock,
    :data:`~envs.long_horizon_scene.DOCK_TORSO_POS`).
    """
    ox, oy = layout.obstacle_xy
    obstacle_radius = math.hypot(OBSTACLE.half[0], OBSTACLE.half[1])
    box = np.asarray(layout.box_xy if box_xy is None else box_xy, float)[:2]
    start, yaw = push_start(box)
    behind = np.array([-math.cos(yaw), -math.sin(yaw)])  # from the box toward the push start
    side = np.array([behind[1], -behind[0]])  # behind turned -90 deg: -y when behind is +x
    beside = start + (math.hypot(BOX.half[0], BOX.half[1]) + 0.09) * side
    past_obstacle = np.array([ox + obstacle_radius + 0.14, oy])
    start_y = DOCK_TORSO_POS[1] if start_xy is None else float(start_xy[1])
    level = np.array([past_obstacle[0], start_y])
    return np.stack([level, past_obstacle, beside, start]), yaw


def velocity_command(
    position: np.ndarray,
    yaw: float,
    waypoint: np.ndarray,
    final_heading: float | None,
    cfg: WalkConfig,
    turn_first: bool = True,
) -> np.ndarray:
    """The command (3,): vx, vy (m/s, heading frame), yaw rate (rad/s) toward ``waypoint``.

    Args:
        position: the torso's xy (m, world).
        yaw: the torso's heading (rad, world).
        waypoint: where to go (xy, m, world).
        final_heading: the heading (rad) to arrive with, for the last waypoint; ``None``: face
            the direction of travel.
        cfg: gains and bounds.
        turn_first: slow the walk with the heading error to the direction of travel (and
            turn on the spot beyond ``cfg.turn_in_place``); off where the caller sets the yaw
            rate itself (:func:`push_command`).
    """
    error = np.asarray(waypoint, float) - np.asarray(position, float)[:2]
    distance = float(np.linalg.norm(error))
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([c * error[0] + s * error[1], -s * error[0] + c * error[1]])
    v = local * min(cfg.gain, cfg.speed / max(distance, 1e-9))
    lo, hi = cfg.vx
    scale = min(
        1.0,
        (hi if v[0] > 0 else -lo) / max(abs(v[0]), 1e-9),
        cfg.vy / max(abs(v[1]), 1e-9),
    )
    v = v * scale
    facing_travel = not (final_heading is not None and distance < cfg.face_radius)
    if not facing_travel:
        target = final_heading
    elif distance > 1e-6:
        target = math.atan2(error[1], error[0])
    else:
        target = yaw
    turn = wrap_angle(target - yaw)
    if facing_travel and turn_first:  # turn toward the direction of travel before walking on
        v = v * max(0.0, 1.0 - abs(turn) / cfg.turn_in_place)
    if final_heading is not None and distance <= cfg.arrive_radius:
        v[:] = 0.0
        turn = 0.0 if abs(turn) < cfg.heading_tol else turn
    wz = float(np.clip(cfg.yaw_gain * turn, -cfg.yaw_rate, cfg.yaw_rate))
    return np.array([v[0], v[1], wz])


@dataclass(frozen=True)
class PushConfig:
    """How the box is pushed (all in m, m/s).

    Args:
        speed: walking speed while pushing.
        lookahead: how far past the push start (0.18 m behind the box's centre) the walk is
            aimed: 0.12 m puts the aim 6 cm behind the centre, inside the box (its near face
            0.09 m, the torso's front 2 cm ahead of the torso's centre), so the robot still walks
            at the push speed when its body meets the box and keeps walking while it holds it
            (aimed short of the face, a robot that tracks its command stops before touching).
        done_radius: box centre to the goal's centre at which the robot stops pushing (inside
            the goal region's 0.10 m, so the box may drift a little after the stop).
        stop_inside, overshoot: the robot also stops once the box, within ``stop_inside`` of
            the goal's centre, has moved ``overshoot`` farther from it than its closest so far
            (it is passing the goal beside its centre: pushing on takes it out again).
        realign: distance (m) off the line from the goal through the box beyond which the
            robot stops pushing and walks back onto it behind the box (:func:`push_box`).
    """

    speed: float = 0.1
    lookahead: float = 0.12
    done_radius: float = 0.08
    stop_inside: float = 0.09
    overshoot: float = 0.005
    realign: float = 0.04

    def __post_init__(self) -> None:
        require_positive(self, ("speed", "lookahead", "done_radius", "stop_inside", "overshoot", "realign"))


def push_command(
    position: np.ndarray,
    yaw: float,
    box_xy: np.ndarray,
    goal_xy: np.ndarray,
    walk: WalkConfig,
    push: PushConfig,
) -> np.ndarray:
    """The command (3,) that pushes the box (centre ``box_xy``) toward ``goal_xy`` (m, world):
    toward ``lookahead`` past the push start, at ``push.speed``, facing the goal; zero once the
    box is within ``done_radius`` of the goal. ``position`` / ``yaw``: the torso's xy and heading."""
    if np.linalg.norm(np.asarray(box_xy, float)[:2] - goal_xy) <= push.done_radius:
        return np.zeros(3)
    start, facing = push_start(box_xy, tuple(goal_xy))
    aim = start + push.lookahead * np.array([math.cos(facing), math.sin(facing)])
    command = velocity_command(position, yaw, aim, None, replace(walk, speed=push.speed), turn_first=False)
    command[2] = float(np.clip(walk.yaw_gain * wrap_angle(facing - yaw), -walk.yaw_rate, walk.yaw_rate))
    return command


def torso_pose_2d(ctx: PhaseContext) -> tuple[np.ndarray, float]:
    """The torso's xy (m, world) and heading (rad) now."""
    pos, rot = body_pose(ctx.sim, TORSO)
    return pos[:2], heading(rot)


def walker_for(ctx: PhaseContext, cfg: WalkConfig) -> Controller:
    """The controller walking the humanoid: the one a previous phase handed on, or a fresh one
    of ``cfg.policy`` (its clock started now) that takes charge (``ctx.walker``)."""
    if ctx.walker is None:
        from policies.velocity.evaluate import load_controller

        ctx.walker, _ = load_controller(cfg.policy)
        ctx.walker.reset(ctx.state)
    return ctx.walker


def walk_route(ctx: PhaseContext, route: np.ndarray, final_heading: float, cfg: WalkConfig) -> None:
    """Walk ``route`` (K, 2) under :func:`walker_for`'s controller, arriving facing
    ``final_heading``; returns standing at the last waypoint (command zero), the controller
    left in charge of the robot."""
    if len(route) == 0:
        raise ProgramError("route: expected at least one waypoint, got none")
    walker = walker_for(ctx, cfg)
    k = 0
    while True:
        position, yaw = torso_pose_2d(ctx)
        last = k == len(route) - 1
        if not last and np.linalg.norm(route[k] - position) <= cfg.pass_radius:
            k += 1
            continue
        command = velocity_command(position, yaw, route[k], final_heading if last else None, cfg)
        walker.command = command
        if last and not command.any():
            return
        ctx.tick()


def back_off(ctx: PhaseContext, cfg: WalkConfig) -> None:
    """Walk ``cfg.back_off`` straight backward, keeping the heading (no-op for 0); returns
    standing, the controller left in charge."""
    if cfg.back_off <= 0.0:
        return
    position, yaw = torso_pose_2d(ctx)
    behind = position - cfg.back_off * np.array([math.cos(yaw), math.sin(yaw)])
    walk_route(ctx, behind[None], yaw, replace(cfg, face_radius=cfg.back_off + 1.0))


def push_step(
    position: np.ndarray, box_xy: np.ndarray, goal_xy: np.ndarray, closest: float, push: PushConfig
) -> str:
    """What :func:`push_box` does next, with the torso at ``position`` and the box's centre at
    ``box_xy`` (m, world), ``closest`` the box's least distance to ``goal_xy`` so far (m):
    ``"stop"`` (within ``done_radius``, or within ``stop_inside`` and ``overshoot`` past its
    closest: passing the goal), ``"realign"`` (more than ``realign`` off the line from the goal
    through the box) or ``"push"``."""
    distance = float(np.linalg.norm(np.asarray(box_xy, float)[:2] - goal_xy))
    if distance <= push.done_radius or (distance < push.stop_inside and distance > closest + push.overshoot):
        return "stop"
    start, facing = push_start(np.asarray(box_xy, float)[:2], tuple(goal_xy))
    left = np.array([-math.sin(facing), math.cos(facing)])
    if abs(float(np.dot(np.asarray(position, float)[:2] - start, left))) > push.realign:
        return "realign"
    return "push"


def push_box(ctx: PhaseContext, walk: WalkConfig, push: PushConfig) -> None:
    """Push the box toward its goal (:func:`push_command` every period) until
    :func:`push_step` says stop; off the push line, walk back onto it behind the box first (the
    walker cannot step sideways to correct it). Returns standing (command zero), the controller
    left in charge."""
    walker = walker_for(ctx, walk)
    goal = np.asarray(BOX_GOAL_XY, float)
    closest = math.inf
    while True:
        box, _ = body_pose(ctx.sim, BOX_BODY)
        position, yaw = torso_pose_2d(ctx)
        step = push_step(position, box[:2], goal, closest, push)
        closest = min(closest, float(np.linalg.norm(box[:2] - goal)))
        if step == "stop":
            walker.command = np.zeros(3)
            return
        if step == "realign":
            start, facing = push_start(box[:2], tuple(goal))
            ctx.event("task", text="off the push line: walk behind the box again", action="realign")
            walk_route(ctx, start[None], facing, replace(walk, face_radius=0.06))
            continue
        walker.command = push_command(position, yaw, box[:2], goal, walk, push)
        ctx.tick()
