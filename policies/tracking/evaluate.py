"""Tracking a reference on ``SimRobot``, closed-loop with a policy or open-loop, and measured.

An episode starts at the reference's first frame (joints, and the floating base placed so the
anchor has the reference's pose) with the physics drawn from a :class:`Randomization` (floor
friction, link masses, servo gains and torque limits; ``SimRobot`` has no action latency;
optionally the training's pushes), and plays every frame. Figures, over the frames until the end
or a fall:

* ``joint_error_rad``: mean |q - q_ref| over the controlled joints (rad);
* ``body_pos_error_m``: mean distance between each reference body's position in the anchor
  frame and the robot's (m), the anchor excluded;
* ``distance_ratio``: the anchor's travel along the reference's direction over the
  reference's whole travel (a fall ends the travel); ``None`` for a reference that stays in
  place (its anchor travels less than 1 cm, e.g. a squat);
* ``fell``: the anchor tilted past 45 deg or sank below 60 % of its start height (the
  open-loop playback's rule, :mod:`policies.gait.playback`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np

from envs.randomization import Randomization, randomize
from envs.sim_robot import SimRobot
from envs.tracking_task import CONTROLLED
from handroid_data.reference_motion import ReferenceMotion, robot_root_joint, start_qpos
from handroid_data.rotations import quat_apply_inverse
from policies.gait.playback import FALL_HEIGHT, FALL_TILT, TRAVEL_MIN
from policies.tracking.policy import TrackingController


@dataclass(frozen=True)
class EpisodeResult:
    """One episode's figures (module docstring) and its traces: ``times`` (K,) s, joint
    positions ``joint_pos`` (K, 27) and the anchor's world path ``anchor_path`` (K, 3)."""

    fell: bool
    time_to_fall: float | None
    joint_error_rad: float
    body_pos_error_m: float
    distance_ratio: float | None
    times: np.ndarray
    joint_pos: np.ndarray
    anchor_path: np.ndarray

    @property
    def tracked_s(self) -> float:
        """Simulated time the figures cover (until the end or the fall), s."""
        return float(self.times[-1])

    def figures(self) -> dict:
        """The episode's figures as a JSON-ready dict, with ``tracked_s`` and without the traces."""
        d = asdict(self)
        d["tracked_s"] = self.tracked_s
        for k in ("times", "joint_pos", "anchor_path"):
            d.pop(k)
        return d


def open_recording(
    path: Path, task: str, source: str = "policy", seed: int | None = None, overwrite: bool = True
):
    """An ``EpisodeWriter`` for a humanoid rollout (``run_episode(..., writer=...)``)."""
    from handroid_data.episode_metadata import EpisodeMetadata
    from handroid_data.episode_writer import EpisodeWriter

    meta = EpisodeMetadata(embodiment="humanoid", task=task, object=None, source=source, seed=seed)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return EpisodeWriter(path, meta, overwrite=overwrite)


def _anchor_frame(pos: np.ndarray, quat: np.ndarray, anchor: int) -> np.ndarray:
    """Body positions (B, 3) relative to the anchor, in the anchor frame."""
    return quat_apply_inverse(quat[anchor][None], pos - pos[anchor][None])


def run_episode(
    reference: ReferenceMotion,
    controller: TrackingController | None,
    robot: SimRobot | None = None,
    rng: np.random.Generator | None = None,
    randomization: Randomization | None = None,
    writer=None,
    pushes: bool = False,
) -> EpisodeResult:
    """Play ``reference`` once on ``robot`` (default: a fresh humanoid ``SimRobot``), with
    ``controller`` or open-loop (``None``: the servos get the reference's joints), physics drawn
    from ``randomization`` with ``rng`` (``None``: nominal). With ``pushes``, the torso is kicked
    as in training (every ``push_interval`` s, up to ``push_velocity`` m/s horizontally). With
    ``writer`` (an ``EpisodeWriter``), every tick's joint states, commands and IMUs are logged."""
    robot = robot or SimRobot("humanoid", control_hz=reference.fps)
    robot.reset()
    rng = rng or np.random.default_rng()
    if randomization is not None:
        randomize(robot, rng, randomization)
    push = pushes and randomization is not None and randomization.push_velocity > 0.0
    next_push = rng.uniform(*randomization.push_interval) if push else np.inf
    model, data = robot.model, robot.data
    data.qpos[:] = start_qpos(model, reference, 0)
    data.qvel[:] = 0.0
    robot.command(reference.joint_pos[0])
    mujoco.mj_forward(model, data)
    state = robot.read_state()
    if controller is not None:
        controller.reset(state, 0)
    body_ids = np.array([model.body(n).id for n in reference.body_names])
    a = reference.body_index(reference.anchor_body)
    others = np.array([i for i in range(len(body_ids)) if i != a])
    start_z = float(data.xpos[body_ids[a], 2])
    times, q, path, joint_err, body_err = [0.0], [state.position], [data.xpos[body_ids[a]].copy()], [], []
    fell_at = None
    root_v = model.jnt_dofadr[robot_root_joint(model)]
    for k in range(1, reference.num_frames):
        if k / reference.fps >= next_push:
            v = randomization.push_velocity
            data.qvel[root_v : root_v + 2] += rng.uniform(-v, v, size=2)
            next_push += rng.uniform(*randomization.push_interval)
        targets = controller.targets(state) if controller is not None else reference.joint_pos[k]
        robot.command(targets)
        state = robot.step()
        if controller is not None:
            controller.observe(state)
        if writer is not None:
            writer.log_joint_commands(state.time, targets)
            writer.log_joint_states(state.time, state.position, state.velocity, state.effort)
            for name, imu in state.imu.items():
                writer.log_imu(name, state.time, imu.quat, imu.angular_velocity, imu.linear_acceleration)
        pos, quat = data.xpos[body_ids], data.xquat[body_ids]
        ref_rel = _anchor_frame(reference.body_pos[k], reference.body_quat[k], a)
        rel = _anchor_frame(pos, quat, a)
        body_err.append(float(np.mean(np.linalg.norm(rel[others] - ref_rel[others], axis=-1))))
        joint_err.append(
            float(np.mean(np.abs(state.position[CONTROLLED] - reference.joint_pos[k, CONTROLLED])))
        )
        times.append(k / reference.fps)
        q.append(state.position)
        path.append(pos[a].copy())
        tilt = math.acos(min(1.0, max(-1.0, float(data.xmat[body_ids[a]].reshape(3, 3)[2, 2]))))
        if tilt > FALL_TILT or pos[a, 2] < FALL_HEIGHT * start_z:
            fell_at = k / reference.fps
            break
    path_arr = np.array(path)
    whole = reference.body_pos[-1, a, :2] - reference.body_pos[0, a, :2]
    moved = path_arr[-1, :2] - path_arr[0, :2]
    ratio = float(moved @ whole / np.linalg.norm(whole) ** 2) if np.linalg.norm(whole) > TRAVEL_MIN else None
    if writer is not None:
        writer.log_event(state.time, "success", success=fell_at is None)
    return EpisodeResult(
        fell=fell_at is not None,
        time_to_fall=fell_at,
        joint_error_rad=float(np.mean(joint_err)),
        body_pos_error_m=float(np.mean(body_err)),
        distance_ratio=ratio,
        times=np.array(times),
        joint_pos=np.array(q),
        anchor_path=path_arr,
    )
