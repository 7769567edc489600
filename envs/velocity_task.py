"""The paper's reference-free velocity task as configuration and pure array functions.

A command (planar CoM velocity ``vx``, ``vy`` in the torso's heading frame, m/s, and yaw rate
``wz``, rad/s) is drawn per robot and redrawn every few seconds, zero (standing still) with a
given probability. The policy drives the same nine lower-body joints as the tracking policy
with the paper's Eq. (2): ``q_cmd = q_default + s a`` (``s`` = 0.25 rad); every other joint
holds the spec's humanoid default pose.

Reward (each term times the control period; Isaac Lab's convention): the paper's tracking
kernels ``w exp(-|v_xy - v_cmd|^2 / sigma_v^2)`` and ``w exp(-(wz - wz_cmd)^2 / sigma_w^2)``
(w = 2, sigma_v = 0.16 m/s, sigma_w = 0.50 rad/s) plus the regularisers it lists: upright
torso, nominal posture, torso angular velocity about x and y and vertical velocity, joint
limits, action rate, foot air time, swing-foot clearance, foot slip, soft landing, and
self-collision; with the gait clock (``VelocityConfig.gait_period``, an addition to the paper),
a term for feet whose contact follows the clock. A rollout ends at the time limit or when the
torso tilts beyond 70 deg.

Frames: world z up. The *heading frame* is the torso's yaw: velocities are turned into it.
All functions take (N, ...) numpy arrays for N robots.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from envs.humanoid_batch import OBSERVED
from envs.randomization import Randomization
from envs.task_config import from_json_dict
from envs.tracking_task import (
    CONTROLLED,
    CONTROLLED_ROLES,
    check_controlled,
    controlled_indices,
    projected_gravity,
)
from handroid_data.errors import HandroidError
from handroid_data.rotations import quat_apply_inverse, yaw_quat
from handroid_data.spec import SPEC

DEFAULT_POSE = np.asarray(SPEC.default_pose("humanoid"), dtype=float)
"""The spec's humanoid default pose (27,), rad / m: the posture reference and the action offset."""
_LOWER = np.array([j.lower for j in SPEC.joints])
_UPPER = np.array([j.upper for j in SPEC.joints])


class VelocityConfigError(HandroidError):
    """A velocity task configuration with a field out of its domain."""


@dataclass(frozen=True)
class VelocityCommands:
    """How commands are drawn: uniform in each range (m/s, m/s, rad/s), zero with probability
    ``standing``, redrawn after a uniform ``interval`` (s)."""

    vx: tuple[float, float] = (-0.1, 0.3)
    vy: tuple[float, float] = (-0.1, 0.1)
    yaw_rate: tuple[float, float] = (-0.5, 0.5)
    standing: float = 0.1
    interval: tuple[float, float] = (4.0, 8.0)


@dataclass(frozen=True)
class VelocityRewards:
    """Weights (and, for the two tracking kernels, widths) of the reward terms.

    ``lin_vel`` / ``yaw_rate``: (weight, sigma) of the paper's kernels (m/s, rad/s). Penalties
    (per unit of): ``upright`` |projected gravity xy|^2; ``posture`` sum of squared deviations
    of the controlled joints from the default pose (rad^2); ``ang_vel_xy`` (rad/s)^2;
    ``lin_vel_z`` (m/s)^2; ``joint_limit`` rad beyond ``soft_limit`` of each controlled joint's
    range; ``action_rate`` squared action change. ``air_time``: per foot at touchdown, the
    flight time minus ``air_time_target`` s (only while a motion is commanded). ``clearance``:
    squared error to ``swing_height`` m of a foot moving faster than 5 cm/s horizontally, times
    that speed. ``foot_slip``: squared horizontal speed of a foot in contact. ``landing``: the
    part of a foot's contact force above the robot's weight, squared, in weights.
    ``gait_contact`` (with a gait clock): per foot, +1 where its contact agrees with the
    clock's schedule (:func:`stance_schedule`) and -0.3 where not, averaged over the feet.
    ``swing_height_track`` (weight, sigma m; with a gait clock): per foot the clock swings,
    ``exp(-(h - swing_height sin(pi p))^2 / sigma^2)`` of its height ``h`` above standing at
    swing progress ``p``, summed over the feet.
    ``termination``: added once to the reward of the step in which an episode ends in a fall
    (the tilt termination), not scaled by the control period; 0: none (the paper lists none).
    """

    lin_vel: tuple[float, float] = (2.0, 0.16)
    yaw_rate: tuple[float, float] = (2.0, 0.50)
    upright: float = -2.0
    posture: float = -0.5
    ang_vel_xy: float = -0.05
    lin_vel_z: float = -2.0
    joint_limit: float = -10.0
    action_rate: float = -0.05
    air_time: float = 2.0
    air_time_target: float = 0.1
    clearance: float = -50.0
    swing_height: float = 0.015
    foot_slip: float = -1.0
    landing: float = -0.5
    self_collision: float = -1.0
    soft_limit: float = 0.95
    gait_contact: float = 1.0
    swing_height_track: tuple[float, float] = (2.0, 0.01)
    termination: float = 0.0


@dataclass(frozen=True)
class VelocityConfig:
    """The velocity task: control rate, physics step (s; ``None``: the scene's 2 ms; 4 ms, as
    ToddlerBot trains, steps 1.9x as many robots per second here, and the policy is evaluated
    on ``SimRobot``'s 2 ms), action scale
    (the paper's 0.25 rad), episode length (s), tilt termination (deg), whether the actor sees
    the torso IMU (gyro, projected gravity), commands, reward and randomisation.

    ``gait_period`` (s) and ``swing_fraction``: the gait clock. The actor also sees
    ``sin, cos(2 pi t / gait_period)`` (t: time since the episode began) and the reward's
    ``gait_contact`` term asks each foot to swing for ``swing_fraction`` of every cycle, the
    left in the first half and the right in the second, while a motion is commanded (both
    feet down while standing). ``None``: no clock, the paper's actor exactly. The clock is
    an addition to the paper's formulation: without it, 700 iterations (4.3 M steps) learnt
    to stand and turn but never to step (docs/rl_velocity.md).

    ``controlled``: the humanoid roles of the joints the policy drives (default the paper's
    nine, :data:`envs.tracking_task.CONTROLLED_ROLES`; the actions follow this order); the
    others hold the default pose. The nine have no hip roll or thigh yaw, so sideways steps
    and turning on the spot have only the ankles and the single hip yaw to work with.
    """

    control_hz: float = 50.0
    physics_dt: float | None = 0.004
    action_scale: float = 0.25
    episode_s: float = 20.0
    max_tilt_deg: float = 70.0
    actor_imu: bool = True
    gait_period: float | None = 0.6
    swing_fraction: float = 0.35
    controlled: tuple[str, ...] = CONTROLLED_ROLES
    commands: VelocityCommands = field(default_factory=VelocityCommands)
    rewards: VelocityRewards = field(default_factory=VelocityRewards)
    randomization: Randomization = field(default_factory=Randomization)

    def __post_init__(self) -> None:
        if not 0.0 < self.max_tilt_deg < 180.0:
            raise VelocityConfigError(
                f"VelocityConfig: max_tilt_deg: expected 0 < value < 180, got {self.max_tilt_deg}"
            )
        if self.gait_period is not None and not self.gait_period > 2.0 / self.control_hz:
            raise VelocityConfigError(
                f"VelocityConfig: gait_period: expected more than two control periods (s) or None, "
                f"got {self.gait_period}"
            )
        if not 0.0 < self.swing_fraction < 0.5:
            raise VelocityConfigError(
                f"VelocityConfig: swing_fraction: expected 0 < value < 0.5, got {self.swing_fraction}"
            )
        check_controlled(self.controlled, "VelocityConfig: controlled", VelocityConfigError)
        if self.episode_s * self.control_hz < 2:
            raise VelocityConfigError(
                f"VelocityConfig: episode_s: expected at least two control periods, got {self.episode_s}"
            )

    @classmethod
    def from_dict(cls, raw: dict) -> VelocityConfig:
        """The configuration from its ``dataclasses.asdict`` form (``config.json``'s ``task``)."""
        nested = {"commands": VelocityCommands, "rewards": VelocityRewards, "randomization": Randomization}
        return from_json_dict(cls, raw, nested)

    @property
    def controlled_joints(self) -> np.ndarray:
        """Spec indices of the controlled joints (A,), in ``controlled`` order."""
        return controlled_indices(self.controlled)


def gait_phase(cfg: VelocityConfig, step: np.ndarray) -> np.ndarray:
    """The gait clock's phase in [0, 1) (N,) at control step ``step`` (N,) of the episode."""
    return np.mod(np.asarray(step, dtype=float) / (cfg.control_hz * cfg.gait_period), 1.0)


def swing_progress(cfg: VelocityConfig, phase: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """How far each foot (N, 2: left, right) is through the swing the clock gives it, in
    [0, 1), and -1 where the clock wants it on the floor: the left swings for
    ``swing_fraction`` of the cycle centred on phase 0.25, the right centred on 0.75; both
    stand where ``moving`` (N,) is false."""
    start = np.array([0.25, 0.75]) - 0.5 * cfg.swing_fraction
    progress = (phase[:, None] - start) / cfg.swing_fraction
    swing = (progress > 0.0) & (progress < 1.0) & np.asarray(moving, bool)[:, None]
    return np.where(swing, progress, -1.0)


def stance_schedule(cfg: VelocityConfig, phase: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """Which feet (N, 2) the clock wants on the floor (:func:`swing_progress` below 0)."""
    return swing_progress(cfg, phase, moving) < 0.0


def actor_observation(
    cfg: VelocityConfig,
    command: np.ndarray,
    joint_pos: np.ndarray,
    joint_vel: np.ndarray,
    previous_action: np.ndarray,
    imu_gyro: np.ndarray,
    imu_quat: np.ndarray,
    step: np.ndarray | None = None,
) -> np.ndarray:
    """The actor's observation (N, D) float32: the command (3), the 25 active joints' positions
    relative to the default pose (rad / m) and velocities, the previous action (A), with
    ``cfg.actor_imu`` the torso IMU's angular velocity (rad/s, sensor frame) and projected
    gravity, and with a gait clock its sine and cosine at control step ``step`` (N,) of the
    episode. ``joint_pos`` / ``joint_vel`` (N, 27) in spec order."""
    parts = [
        command,
        joint_pos[:, OBSERVED] - DEFAULT_POSE[OBSERVED],
        joint_vel[:, OBSERVED],
        previous_action,
    ]
    if cfg.actor_imu:
        parts += [imu_gyro, projected_gravity(imu_quat)]
    if cfg.gait_period is not None:
        if step is None:
            raise VelocityConfigError(
                "actor_observation: step: a task with a gait clock needs the control step"
            )
        angle = 2.0 * np.pi * gait_phase(cfg, step)
        parts += [np.sin(angle)[:, None], np.cos(angle)[:, None]]
    return np.concatenate(parts, axis=-1).astype(np.float32)


def sample_commands(rng: np.random.Generator, cfg: VelocityCommands, n: int) -> np.ndarray:
    """``n`` commands (n, 3): vx, vy (m/s), yaw rate (rad/s); a fraction ``standing`` zero."""
    cmd = np.stack(
        [rng.uniform(*cfg.vx, size=n), rng.uniform(*cfg.vy, size=n), rng.uniform(*cfg.yaw_rate, size=n)],
        axis=-1,
    )
    cmd[rng.random(n) < cfg.standing] = 0.0
    return cmd


def heading_velocity(torso_quat: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """World velocities (N, 3) turned into each torso's heading (yaw) frame."""
    return quat_apply_inverse(yaw_quat(torso_quat), velocity)


def tilt(gravity: np.ndarray) -> np.ndarray:
    """The torso's tilt from upright (N,), rad, from its projected gravity (N, 3)."""
    return np.arccos(np.clip(-gravity[:, 2], -1.0, 1.0))


def joint_targets(cfg: VelocityConfig, action: np.ndarray) -> np.ndarray:
    """The 27 servo targets (N, 27): the default pose, the controlled joints offset by
    ``action_scale * action``, clipped to the joint limits."""
    targets = np.broadcast_to(DEFAULT_POSE, (len(action), 27)).copy()
    targets[:, cfg.controlled_joints] += cfg.action_scale * action
    return np.clip(targets, _LOWER, _UPPER)


@dataclass
class FeetState:
    """Per foot (N, 2): in contact, normal contact force (N), height above its standing
    height (m), horizontal speed (m/s), and the flight time so far (s)."""

    contact: np.ndarray
    force: np.ndarray
    height: np.ndarray
    speed: np.ndarray
    air_time: np.ndarray


def reward_terms(
    cfg: VelocityRewards,
    command: np.ndarray,
    velocity: np.ndarray,
    yaw_rate: np.ndarray,
    gravity: np.ndarray,
    ang_vel: np.ndarray,
    joint_pos: np.ndarray,
    action: np.ndarray,
    previous_action: np.ndarray,
    feet: FeetState,
    touchdown: np.ndarray,
    landed_air_time: np.ndarray,
    weight: float,
    self_contact: np.ndarray,
    progress: np.ndarray | None = None,
    controlled: np.ndarray = CONTROLLED,
) -> dict[str, np.ndarray]:
    """Each weighted reward term (N,) before the control-period scaling (module docstring).

    Args:
        cfg: the reward weights and scales.
        command: (N, 3) vx, vy (m/s, heading frame), yaw rate (rad/s).
        velocity: (N, 3) CoM velocity in the heading frame, m/s.
        yaw_rate: (N,) torso yaw rate, rad/s.
        gravity: (N, 3) projected gravity in the torso frame.
        ang_vel: (N, 3) torso angular velocity in the torso frame, rad/s.
        joint_pos: (N, 27) joint positions.
        action: (N, A) this step's action, in action units.
        previous_action: (N, A) the previous step's action, in action units.
        feet: the feet after the step.
        touchdown: (N, 2) bool, where a foot landed in this step.
        landed_air_time: (N, 2) s that each foot that landed had spent in the air.
        weight: the robot's weight, N.
        self_contact: (N,) 1 where robot geoms touch.
        progress: (N, 2) each foot's progress through the swing the gait clock gives it, -1
            where the clock wants it down (:func:`swing_progress`); ``None``: no clock, no
            ``gait_contact`` and ``swing_height_track`` terms.
        controlled: (A,) spec indices of the joints the actions drive
            (:attr:`VelocityConfig.controlled_joints`).
    """
    w_v, s_v = cfg.lin_vel
    w_w, s_w = cfg.yaw_rate
    moving = np.linalg.norm(command, axis=-1) > 1e-6
    q = joint_pos[:, controlled]
    lower, upper = _LOWER[controlled], _UPPER[controlled]
    mid, half = 0.5 * (lower + upper), 0.5 * (upper - lower) * cfg.soft_limit
    excess = np.maximum(q - (mid + half), 0.0) + np.maximum((mid - half) - q, 0.0)
    swinging = feet.speed > 0.05
    clearance = np.where(swinging, (feet.height - cfg.swing_height) ** 2 * feet.speed, 0.0)
    overload = np.maximum(feet.force - weight, 0.0) / weight
    terms = {
        "lin_vel": w_v * np.exp(-np.sum((velocity[:, :2] - command[:, :2]) ** 2, axis=-1) / s_v**2),
        "yaw_rate": w_w * np.exp(-((yaw_rate - command[:, 2]) ** 2) / s_w**2),
        "upright": cfg.upright * np.sum(gravity[:, :2] ** 2, axis=-1),
        "posture": cfg.posture * np.sum((q - DEFAULT_POSE[controlled]) ** 2, axis=-1),
        "ang_vel_xy": cfg.ang_vel_xy * np.sum(ang_vel[:, :2] ** 2, axis=-1),
        "lin_vel_z": cfg.lin_vel_z * velocity[:, 2] ** 2,
        "joint_limit": cfg.joint_limit * np.sum(excess, axis=-1),
        "action_rate": cfg.action_rate * np.sum((action - previous_action) ** 2, axis=-1),
        "air_time": cfg.air_time
        * moving
        * np.sum(np.where(touchdown, landed_air_time - cfg.air_time_target, 0.0), axis=-1),
        "clearance": cfg.clearance * np.sum(clearance, axis=-1),
        "foot_slip": cfg.foot_slip * np.sum(feet.contact * feet.speed**2, axis=-1),
        "landing": cfg.landing * np.sum(overload**2, axis=-1),
        "self_collision": cfg.self_collision * self_contact,
    }
    if progress is not None:
        stance = progress < 0.0
        agree = np.where(feet.contact == stance, 1.0, -0.3)
        terms["gait_contact"] = cfg.gait_contact * np.mean(agree, axis=-1)
        w_h, s_h = cfg.swing_height_track
        target = cfg.swing_height * np.sin(np.pi * np.clip(progress, 0.0, 1.0))
        track = np.exp(-((feet.height - target) ** 2) / s_h**2)
        terms["swing_height_track"] = w_h * np.sum(np.where(stance, 0.0, track), axis=-1)
    return terms
