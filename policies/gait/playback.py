"""Open-loop playback of a reference motion through the servo model: the tracking baseline.

The simulator starts at the reference's first frame (joint positions, and a floating-base
pose that puts the anchor body where the reference has it), then at every frame the servos
get the reference's joint positions as PD targets (no policy, no feedback beyond the servos'
own). Measured in the world frame: the anchor's travel, whether and when the robot falls,
and the joint and body-position tracking errors.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from handroid_data.errors import HandroidError
from handroid_data.reference_motion import ReferenceMotion, start_qpos
from handroid_data.spec import SPEC

BACKENDS: tuple[str, ...] = ("sim", "dynamixel")
"""``sim``: :func:`play_open_loop` in the humanoid scene; any other backend: :func:`play_on_robot`."""
FALL_TILT = math.radians(45.0)  # rad, anchor z axis from world up
FALL_HEIGHT = 0.6  # fraction of the anchor's starting height
TRAVEL_MIN = 0.01  # m: a reference travelling less turns in place; distance is then undirected


@dataclass(frozen=True)
class PlaybackResult:
    """Open-loop playback figures.

    Attributes:
        distance: Anchor travel (m) along the reference's own travel direction (plain
            horizontal distance when the reference does not travel, e.g. turning in place),
            up to the fall if it falls.
        planned_distance: The reference anchor's travel over the same frames, m.
        heading_change / planned_heading_change: Anchor yaw change, rad, realised / reference.
        fell: Whether the anchor tilted past 45 deg or sank below 60 % of its start height.
        time_to_fall: Time of the fall, s (``None`` when it did not fall).
        simulated: Simulated time, s (up to the fall, or the whole reference).
        joint_rms: RMS joint error over the humanoid's active joints and the frames, rad.
        leg_joint_rms: The same over the leg joints (modules III and IV) and the hip yaw, rad.
        body_pos_rms: RMS body-position error over the reference bodies and frames, m.
        anchor_pos_rms: RMS anchor-position error, m.
        max_tilt: Largest anchor tilt from upright, rad.
    """

    distance: float
    planned_distance: float
    heading_change: float
    planned_heading_change: float
    fell: bool
    time_to_fall: float | None
    simulated: float
    joint_rms: float
    leg_joint_rms: float
    body_pos_rms: float
    anchor_pos_rms: float
    max_tilt: float

    def to_dict(self) -> dict[str, float | bool | None]:
        """The figures as a JSON-ready dict, keyed by field name."""
        return asdict(self)

    def line(self) -> str:
        """The figures as one line: distance, fall, turn (deg), RMS errors (rad, mm) and the
        largest tilt (deg)."""
        fall = (
            f"fell after {self.time_to_fall:.2f} s" if self.fell else f"did not fall ({self.simulated:.2f} s)"
        )
        return (
            f"walked {self.distance:.3f} m of {self.planned_distance:.3f} m planned, {fall}; "
            f"turned {math.degrees(self.heading_change):.1f} of "
            f"{math.degrees(self.planned_heading_change):.1f} deg; "
            f"RMS joint error {self.joint_rms:.3f} rad (legs {self.leg_joint_rms:.3f}), "
            f"RMS body-position error {self.body_pos_rms * 1e3:.1f} mm "
            f"(anchor {self.anchor_pos_rms * 1e3:.1f} mm), "
            f"max tilt {math.degrees(self.max_tilt):.1f} deg"
        )


def _yaw(mat: np.ndarray) -> float:
    return math.atan2(mat[1, 0], mat[0, 0])


def play_open_loop(reference: ReferenceMotion, backend: str = "sim") -> PlaybackResult:
    """Play ``reference`` open-loop on the humanoid scene and measure it (module docstring)."""
    if backend != "sim":
        raise HandroidError(
            f"gait play: field 'backend': expected 'sim' (other backends: play_on_robot), found {backend!r}"
        )
    from envs.sim_robot import SimRobot

    robot = SimRobot("humanoid", control_hz=reference.fps)
    if abs(robot.control_dt * reference.fps - 1.0) > 1e-6:
        raise HandroidError(
            f"gait play: field 'fps': expected a rate whose period is a multiple of the "
            f"{robot.model.opt.timestep} s physics step, found {reference.fps} frames/s"
        )
    model, data = robot.model, robot.data
    data.qpos[:] = start_qpos(model, reference)
    data.qvel[:] = 0.0
    robot.command(reference.joint_pos[0])
    mujoco.mj_forward(model, data)

    body_ids = np.array([model.body(n).id for n in reference.body_names])
    anchor_col = reference.body_index(reference.anchor_body)
    anchor = body_ids[anchor_col]
    active = [SPEC.index(n) for n in SPEC.embodiment("humanoid").active]
    legs = [
        SPEC.index(j.name)
        for j in SPEC.joints
        if j.module in ("III", "IV") or j.roles["humanoid"] == "hip_yaw"
    ]
    start_pos = data.xpos[anchor].copy()
    start_yaw = _yaw(data.xmat[anchor].reshape(3, 3))
    joint_sq, leg_sq, body_sq, anchor_sq = [], [], [], []
    fell_at: float | None = None
    max_tilt = 0.0
    last = 0
    heading = 0.0
    prev_yaw = start_yaw
    for k in range(1, reference.num_frames):
        robot.command(reference.joint_pos[k])
        state = robot.step()
        last = k
        err = state.position - reference.joint_pos[k]
        joint_sq.append(np.mean(err[active] ** 2))
        leg_sq.append(np.mean(err[legs] ** 2))
        body_err = np.linalg.norm(data.xpos[body_ids] - reference.body_pos[k], axis=1)
        body_sq.append(np.mean(body_err**2))
        anchor_sq.append(body_err[anchor_col] ** 2)
        rot = data.xmat[anchor].reshape(3, 3)
        yaw = _yaw(rot)
        heading += (yaw - prev_yaw + math.pi) % (2 * math.pi) - math.pi
        prev_yaw = yaw
        tilt = math.acos(min(1.0, max(-1.0, float(rot[2, 2]))))
        max_tilt = max(max_tilt, tilt)
        if tilt > FALL_TILT or data.xpos[anchor][2] < FALL_HEIGHT * start_pos[2]:
            fell_at = k / reference.fps
            break

    ref_anchor = reference.body_pos[:, anchor_col]
    planned = ref_anchor[last, :2] - ref_anchor[0, :2]
    whole = ref_anchor[-1, :2] - ref_anchor[0, :2]
    moved = data.xpos[anchor][:2] - start_pos[:2]
    if np.linalg.norm(whole) > TRAVEL_MIN:
        direction = whole / np.linalg.norm(whole)
        distance, planned_distance = float(moved @ direction), float(planned @ direction)
    else:
        distance, planned_distance = float(np.linalg.norm(moved)), float(np.linalg.norm(planned))
    ref_quat = reference.body_quat[:, anchor_col]
    ref_yaw = np.unwrap([_yaw(_quat_mat(q)) for q in ref_quat[: last + 1]])
    return PlaybackResult(
        distance=distance,
        planned_distance=planned_distance,
        heading_change=heading,
        planned_heading_change=float(ref_yaw[-1] - ref_yaw[0]),
        fell=fell_at is not None,
        time_to_fall=fell_at,
        simulated=last / reference.fps,
        joint_rms=float(np.sqrt(np.mean(joint_sq))),
        leg_joint_rms=float(np.sqrt(np.mean(leg_sq))),
        body_pos_rms=float(np.sqrt(np.mean(body_sq))),
        anchor_pos_rms=float(np.sqrt(np.mean(anchor_sq))),
        max_tilt=max_tilt,
    )


def _quat_mat(quat: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


@dataclass(frozen=True)
class RobotPlaybackResult:
    """Open-loop playback on a robot that measures only itself (the hardware backend): joints
    and, when it reports one, the torso IMU. Angles in rad."""

    frames: int
    simulated: float  # s of reference played
    joint_rms: float  # over the humanoid's active joints and the frames
    leg_joint_rms: float  # over the legs (modules III and IV) and the hip yaw
    max_tilt: float | None  # torso tilt from upright (None without an IMU)
    fell: bool | None  # tilt past 45 deg (None without an IMU)

    def to_dict(self) -> dict:
        """The figures as a JSON-ready dict, keyed by field name."""
        return asdict(self)

    def line(self) -> str:
        """The figures as one line: frames, simulated time (s), RMS joint errors (rad) and, with an
        IMU, the largest tilt (deg) and whether it fell."""
        tilt = "no IMU" if self.max_tilt is None else f"max tilt {math.degrees(self.max_tilt):.1f} deg"
        fall = "" if self.fell is None else ("; FELL" if self.fell else "; stayed upright")
        return (
            f"{self.frames} frames ({self.simulated:.2f} s); RMS joint error {self.joint_rms:.3f} rad "
            f"(legs {self.leg_joint_rms:.3f} rad); {tilt}{fall}"
        )


def play_on_robot(
    reference: ReferenceMotion, robot, writer=None, lead_in_s: float = 2.0
) -> RobotPlaybackResult:
    """Move ``robot`` to the reference's first frame (cosine ramp over ``lead_in_s``), then command
    every frame at the reference's rate and measure the joints (and the torso IMU's tilt)."""
    if abs(robot.control_dt * reference.fps - 1.0) > 1e-6:
        raise HandroidError(
            f"gait play: field 'fps': the robot runs at {1.0 / robot.control_dt:g} Hz, "
            f"the reference at {reference.fps:g}"
        )
    from policies.deploy import lead_in

    state = lead_in(robot, np.array(reference.joint_pos[0]), lead_in_s)
    active = [SPEC.index(n) for n in SPEC.embodiment("humanoid").active]
    legs = [
        SPEC.index(j.name)
        for j in SPEC.joints
        if j.module in ("III", "IV") or j.roles["humanoid"] == "hip_yaw"
    ]
    joint_sq, leg_sq, tilts = [], [], []
    t0 = state.time
    if writer is not None:
        writer.log_event(0.0, "start", task=f"open-loop reference ({reference.num_frames} frames)")
    for k in range(1, reference.num_frames):
        robot.command(reference.joint_pos[k])
        state = robot.step()
        err = state.position - reference.joint_pos[k]
        joint_sq.append(np.mean(err[active] ** 2))
        leg_sq.append(np.mean(err[legs] ** 2))
        if "torso" in state.imu:
            w, x, y, _ = state.imu["torso"].quat
            tilts.append(math.acos(min(1.0, max(-1.0, 1.0 - 2.0 * (x * x + y * y)))))
        if writer is not None:
            writer.log_joint_commands(state.time - t0, reference.joint_pos[k])
            writer.log_joint_states(state.time - t0, state.position, state.velocity, state.effort)
            for name, imu in state.imu.items():
                writer.log_imu(name, state.time - t0, imu.quat, imu.angular_velocity, imu.linear_acceleration)
    max_tilt = max(tilts) if tilts else None
    if writer is not None:
        writer.log_event(state.time - t0, "end")
    return RobotPlaybackResult(
        frames=reference.num_frames,
        simulated=(reference.num_frames - 1) / reference.fps,
        joint_rms=float(np.sqrt(np.mean(joint_sq))),
        leg_joint_rms=float(np.sqrt(np.mean(leg_sq))),
        max_tilt=max_tilt,
        fell=None if max_tilt is None else max_tilt > FALL_TILT,
    )
