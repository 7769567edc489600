"""Streaming a keyframe motion through the ``Robot`` interface, recording it, and exporting it.

* :func:`play` streams the dense targets at the motion's ``rate_hz`` (a smooth lead-in from the
  measured pose to the first target first, a hold of the last target after) and watches whether
  the humanoid stays upright. With a writer it records an MCAP episode: at every tick the
  measured state and the command sent at that time, plus IMUs and start/end events.
* :func:`physics_preview` is :func:`play` on the simulated backend, keeping every tick's MuJoCo
  ``qpos`` so that a viewer can replay what physics did.
* :func:`export_reference`, :func:`export_mcap` and :func:`export_lerobot` hand a motion to
  training: a reference ``.npz`` (``docs/architecture.md`` §5.3), an MCAP episode, or a
  LeRobot v3 dataset.

Upright means: torso tilt (its z axis against world up, from the torso IMU) at most
:data:`MAX_TILT_DEG`, and hip-link height at least :data:`MIN_HEIGHT_RATIO` of its height at the
start (the height needs the simulator; on hardware only the tilt is checked).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envs.backends import BACKENDS as ENV_BACKENDS
from envs.robot import Robot, RobotState
from handroid_data.errors import HandroidError
from handroid_data.joint_addresses import joint_addresses, qpos_address
from recorders.keyframes import KeyframeMotion, dense_trajectory

MAX_TILT_DEG = 45.0
MIN_HEIGHT_RATIO = 0.6
SCENE_OF_EMBODIMENT = {"humanoid": "humanoid", "hand": "hand_fixed"}
"""The simulated scene a motion of each embodiment plays in."""
ROOT_MODES = ("floor", "physics")


class PlaybackError(HandroidError):
    """Raised for a playback or export that cannot run (bad backend, output in the way)."""


@dataclass(frozen=True)
class PlaybackSummary:
    """What a playback did. Times in s, angles in degrees, heights in m (world z)."""

    ticks: int
    rate_hz: float
    duration_s: float  # streamed time, lead-in and hold included
    tracking_rms: float  # rad (m for the slides): measured minus commanded, all joints and ticks
    max_tilt_deg: float
    hip_height: tuple[float, float] | None  # start, minimum (simulation only)
    hip_travel: float | None  # horizontal distance of the hip link from start to end (simulation only)
    fell_at_s: float | None  # first tick that broke the upright criterion, or None
    checks_upright: bool  # False for embodiments where falling does not apply (hand)

    @property
    def upright(self) -> bool:
        """Whether no tick broke the upright criterion."""
        return self.fell_at_s is None

    def line(self) -> str:
        """The summary as one line: ticks, rate and duration, tracking RMS and, for the humanoid,
        the largest tilt, the hip's lowest height and travel, and the verdict."""
        text = (
            f"{self.ticks} ticks at {self.rate_hz:g} Hz ({self.duration_s:.2f} s); "
            f"joint tracking RMS {self.tracking_rms:.3f}"
        )
        if not self.checks_upright:
            return text
        text += f"; max tilt {self.max_tilt_deg:.1f} deg"
        if self.hip_height is not None:
            start, low = self.hip_height
            text += f"; hip height min {low:.3f} m ({100 * low / start:.0f} % of {start:.3f} m)"
        if self.hip_travel is not None:
            text += f"; hip travelled {self.hip_travel:.3f} m"
        verdict = "stays upright" if self.upright else f"FALLS at {self.fell_at_s:.2f} s"
        return f"{text}; {verdict}"


def tilt_deg(quat_wxyz: np.ndarray) -> float:
    """Angle (deg) between the z axis of a body with orientation ``quat_wxyz`` and world up."""
    w, x, y, _ = (float(v) for v in quat_wxyz)
    zz = 1.0 - 2.0 * (x * x + y * y)  # world z component of the body z axis
    return float(np.degrees(np.arccos(np.clip(zz, -1.0, 1.0))))


class UprightMonitor:
    """Tracks tilt and hip height tick by tick (see the module docstring for the criterion)."""

    def __init__(self, robot: Robot, embodiment: str) -> None:
        self.robot = robot
        self.applies = embodiment == "humanoid"
        self._hip = None
        if self.applies and hasattr(robot, "data") and hasattr(robot, "model"):
            from envs.handroid_body import HIP_BODY

            self._hip = robot.model.body(HIP_BODY).id
        self.start_height = self._height()
        self.min_height = self.start_height
        self.max_tilt = 0.0
        self.fell_at: float | None = None
        self.start_xy = self._xy()

    def _height(self) -> float | None:
        return None if self._hip is None else float(self.robot.data.xpos[self._hip, 2])

    def _xy(self) -> np.ndarray | None:
        return None if self._hip is None else self.robot.data.xpos[self._hip, :2].copy()

    def travel(self) -> float | None:
        """Horizontal distance (m) of the hip link from where it started."""
        xy = self._xy()
        return None if xy is None else float(np.linalg.norm(xy - self.start_xy))

    def update(self, state: RobotState) -> None:
        """Take one tick's state: the torso tilt (deg, torso IMU), the hip height where the
        simulator gives it, and the time of the first tick that breaks the criterion (humanoid
        only)."""
        if not self.applies:
            return
        tilt = tilt_deg(state.imu["torso"].quat) if "torso" in state.imu else 0.0
        self.max_tilt = max(self.max_tilt, tilt)
        height = self._height()
        low = False
        if height is not None and self.start_height is not None:
            self.min_height = min(self.min_height, height)
            low = height < MIN_HEIGHT_RATIO * self.start_height
        if self.fell_at is None and (tilt > MAX_TILT_DEG or low):
            self.fell_at = state.time


def lead_in(start: np.ndarray, goal: np.ndarray, seconds: float, rate_hz: float) -> np.ndarray:
    """Targets (n, 27) moving linearly from ``start`` to ``goal`` over ``seconds`` (excluding
    ``start``, ending at ``goal``); empty when ``seconds`` is 0."""
    n = int(round(seconds * rate_hz))
    s = (np.arange(1, n + 1) / n)[:, None] if n else np.zeros((0, 1))
    return start + s * (goal - start)


def targets_for_playback(
    motion: KeyframeMotion, start: np.ndarray, lead_in_s: float, hold_s: float
) -> np.ndarray:
    """Every target streamed by :func:`play`: lead-in, the dense motion, then the hold."""
    _, q = dense_trajectory(motion)
    rate = motion.rate_hz
    hold = np.repeat(q[-1:], int(round(hold_s * rate)), axis=0)
    return np.vstack([lead_in(np.asarray(start, dtype=float), q[0], lead_in_s, rate), q, hold])


def play(
    motion: KeyframeMotion,
    robot: Robot,
    writer=None,
    lead_in_s: float = 1.0,
    hold_s: float = 1.0,
    on_tick: Callable[[RobotState], None] | None = None,
) -> PlaybackSummary:
    """Stream ``motion`` through ``robot`` (whose ``control_dt`` must be ``1 / rate_hz``).

    ``writer`` (an :class:`~handroid_data.episode_writer.EpisodeWriter`) records the episode;
    ``on_tick`` sees the state measured before each command and the final state."""
    if abs(robot.control_dt * motion.rate_hz - 1.0) > 1e-9:
        raise PlaybackError(
            f"play: robot control period {robot.control_dt} s does not match rate_hz {motion.rate_hz}"
        )
    state = robot.read_state()
    targets = targets_for_playback(motion, state.position, lead_in_s, hold_s)
    monitor = UprightMonitor(robot, motion.embodiment)
    if writer is not None:
        writer.log_event(state.time, "start", task=f"keyframe motion ({len(motion.sequence)} entries)")
    errors = []
    for target in targets:
        _observe(state, writer, on_tick, monitor)
        robot.command(target)
        if writer is not None:
            writer.log_joint_commands(state.time, target)
        state = robot.step()
        errors.append(state.position - target)
    _observe(state, writer, on_tick, monitor)
    if writer is not None:
        writer.log_event(state.time, "end")
    return PlaybackSummary(
        ticks=len(targets),
        rate_hz=motion.rate_hz,
        duration_s=len(targets) / motion.rate_hz,
        tracking_rms=float(np.sqrt(np.mean(np.square(errors)))) if errors else 0.0,
        max_tilt_deg=monitor.max_tilt,
        hip_height=None if monitor.start_height is None else (monitor.start_height, monitor.min_height),
        hip_travel=monitor.travel(),
        fell_at_s=monitor.fell_at,
        checks_upright=monitor.applies,
    )


def _observe(state: RobotState, writer, on_tick, monitor: UprightMonitor) -> None:
    monitor.update(state)
    if on_tick is not None:
        on_tick(state)
    if writer is not None:
        writer.log_joint_states(state.time, state.position, state.velocity, state.effort)
        for name, imu in state.imu.items():
            writer.log_imu(name, state.time, imu.quat, imu.angular_velocity, imu.linear_acceleration)


# --- backends -------------------------------------------------------------------------------


def _sim_robot(embodiment: str, rate_hz: float) -> Robot:
    from envs.sim_robot import SimRobot

    return SimRobot(SCENE_OF_EMBODIMENT[embodiment], control_hz=rate_hz)


BACKENDS: tuple[str, ...] = ENV_BACKENDS
"""The backends a motion plays on (:mod:`envs.backends`)."""


def make_robot(
    backend: str,
    embodiment: str,
    rate_hz: float,
    port: str | None = None,
    baud: int = 1_000_000,
    calibration: str | os.PathLike[str] | None = None,
) -> Robot:
    """A robot of ``backend`` in ``embodiment``, controlled at ``rate_hz``: the simulated scene of
    the embodiment at its default pose, or the Dynamixel bus at ``port`` (which must be in it)."""
    if backend not in BACKENDS:
        raise PlaybackError(f"backend: expected one of {sorted(BACKENDS)}, got {backend!r}")
    if backend == "sim":
        if port is not None:
            raise PlaybackError(f"--port {port}: only for --backend dynamixel")
        return _sim_robot(embodiment, rate_hz)
    from envs.backends import make_robot as backend_robot

    cal = Path(calibration) if calibration is not None else None
    return backend_robot(backend, SCENE_OF_EMBODIMENT[embodiment], rate_hz, port, baud, cal, embodiment)


@dataclass(frozen=True)
class PhysicsPreview:
    """A simulated playback: the summary, tick times (T,) in s and MuJoCo configurations (T, nq)."""

    summary: PlaybackSummary
    times: np.ndarray
    qpos: np.ndarray


def physics_preview(motion: KeyframeMotion, lead_in_s: float = 1.0, hold_s: float = 1.0) -> PhysicsPreview:
    """Play ``motion`` in simulation under the actuator model, keeping every tick's ``qpos``."""
    robot = _sim_robot(motion.embodiment, motion.rate_hz)
    times, qpos = [], []

    def keep(state: RobotState) -> None:
        times.append(state.time)
        qpos.append(robot.data.qpos.copy())

    summary = play(motion, robot, lead_in_s=lead_in_s, hold_s=hold_s, on_tick=keep)
    return PhysicsPreview(summary, np.array(times), np.array(qpos))


# --- recording and exports --------------------------------------------------------------------


def record(
    motion: KeyframeMotion,
    path: str | os.PathLike[str],
    task: str,
    backend: str = "sim",
    lead_in_s: float = 1.0,
    hold_s: float = 1.0,
    **hardware,
) -> PlaybackSummary:
    """Play ``motion`` on ``backend`` and record the episode to the MCAP file ``path``
    (``hardware``: ``port``, ``baud``, ``calibration`` of the Dynamixel backend). The robot's
    own events (the safety layer's) go into the episode; after a safety stop the episode ends
    with an ``end`` event that says why, and the stop is raised."""
    from envs.backends import record_events
    from envs.robot_safety import SafetyStop
    from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter

    meta = EpisodeMetadata(embodiment=motion.embodiment, task=task, object=None, source="keyframe", seed=None)
    robot = make_robot(backend, motion.embodiment, motion.rate_hz, **hardware)
    try:
        with EpisodeWriter(path, meta) as writer:
            events = record_events(robot, writer)
            try:
                return play(motion, robot, writer, lead_in_s=lead_in_s, hold_s=hold_s)
            except SafetyStop as stop:
                robot.close()
                writer.log_event(events.end_time(robot.read_state().time), "end", safety_stop=str(stop))
                raise
            finally:
                robot.close()  # inside the recording: its torque-off event is logged
                robot.set_event_sink(None)
    finally:
        robot.close()


def export_mcap(motion: KeyframeMotion, path: str | os.PathLike[str], task: str) -> PlaybackSummary:
    """The motion played in simulation (no lead-in, a 0.5 s hold), as an MCAP episode."""
    return record(motion, path, task, "sim", lead_in_s=0.0, hold_s=0.5)


def export_lerobot(motion: KeyframeMotion, out: str | os.PathLike[str], task: str, fps: int | None = None):
    """The motion's simulated episode converted into a new LeRobot v3 dataset at ``out``
    (``fps`` default: the motion's rate, rounded). Returns the converter's report."""
    from handroid_data.convert import convert

    out = Path(out)
    if out.exists():
        raise PlaybackError(f"{out}: already exists; expected a new dataset folder")
    if fps is not None and (isinstance(fps, bool) or not isinstance(fps, int) or fps < 1):
        raise PlaybackError(f"fps: expected a positive integer, got {fps!r}")
    tmp = Path(tempfile.mkdtemp(prefix=".keyframe-export-", dir=out.parent if out.parent.exists() else None))
    try:
        episode = tmp / "episode.mcap"
        export_mcap(motion, episode, task)
        return convert(
            [episode], out, fps=fps if fps is not None else max(1, round(motion.rate_hz)), progress=False
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def floor_qpos(model, joint_q: np.ndarray, clearance: float = 0.0005) -> np.ndarray:
    """Configurations (T, nq) of the humanoid scene with joints ``joint_q`` (T, 27): the root keeps
    the home keyframe's x, y and orientation, and its height puts the robot's lowest point
    ``clearance`` m above the floor (z = 0) in every frame."""
    import mujoco

    from handroid_data.spec import SPEC

    data = mujoco.MjData(model)
    home = model.key("home").qpos.copy()
    qadr = joint_addresses(model, SPEC.joint_names).qpos
    root = qpos_address(model, "handroid_root")
    robot_geoms = np.flatnonzero(model.geom_bodyid != 0)
    centre, half = model.geom_aabb[robot_geoms, :3], model.geom_aabb[robot_geoms, 3:]
    out = np.repeat(home[None], len(joint_q), axis=0)
    out[:, qadr] = joint_q
    for k in range(len(out)):
        data.qpos[:] = out[k]
        mujoco.mj_kinematics(model, data)
        rot = data.geom_xmat[robot_geoms].reshape(-1, 3, 3)
        z = data.geom_xpos[robot_geoms, 2] + np.einsum("gj,gj->g", rot[:, 2], centre)
        lowest = float(np.min(z - np.einsum("gj,gj->g", np.abs(rot[:, 2]), half)))
        out[k, root + 2] += clearance - lowest
    return out


def export_reference(motion: KeyframeMotion, path: str | os.PathLike[str], root: str = "floor"):
    """Write the motion as a reference ``.npz`` (``docs/architecture.md`` §5.3) and return it.

    The dense trajectory (at ``rate_hz``) is replayed in the humanoid model: with
    ``root="floor"`` kinematically (joints exactly as authored, root placed by
    :func:`floor_qpos`); with ``root="physics"`` under simulated physics (no lead-in, no hold:
    the measured configurations, root included). Body poses come from forward kinematics and
    every velocity from finite differences (:func:`handroid_data.reference_motion.reference_from_qpos`)."""
    from envs.scenes import load_model
    from handroid_data.reference_motion import reference_from_qpos

    if motion.embodiment != "humanoid":
        raise PlaybackError(f"export reference: embodiment: expected 'humanoid', got {motion.embodiment!r}")
    if root not in ROOT_MODES:
        raise PlaybackError(f"export reference: root: expected one of {list(ROOT_MODES)}, got {root!r}")
    model = load_model("humanoid")
    if root == "floor":
        qpos = floor_qpos(model, dense_trajectory(motion)[1])
    else:
        # Frame k: the state when target k is sent (the final state after the last tick is dropped).
        qpos = physics_preview(motion, lead_in_s=0.0, hold_s=0.0).qpos[:-1]
    if len(qpos) < 2:
        raise PlaybackError("export reference: expected a motion of at least two ticks, got one")
    reference = reference_from_qpos(model, qpos, motion.rate_hz)
    reference.save(path)
    return reference
