"""A velocity policy on ``SimRobot`` under constant commands, measured, with a results folder.

Each episode: the humanoid stands at its home pose with physics drawn from the training's
:class:`envs.randomization.Randomization` (or nominal), optionally kicked as in training, and
the controller follows one command for ``seconds``. After ``SETTLE_S`` of settling, per command:

* ``velocity_error_m_s``: mean |v_xy - v_cmd_xy| of the CoM's planar velocity (heading frame)
  averaged over the last ``WINDOW_S`` (one or two strides: the gait's own sway is not an
  error), and ``instantaneous_velocity_error_m_s`` without the averaging;
* ``yaw_rate_error_rad_s``: the same for the torso's yaw rate;
* ``vx`` / ``vy`` / ``yaw_rate``: the realised means;
* ``falls``: episodes in which the torso tilted past 45 deg or the hip sank below 60 % of its
  start height (the tracking evaluation's rule); the figures cover the time before a fall;
* ``step_frequency_hz``: touchdowns of either foot per second; ``foot_slip_m_s``: the mean
  horizontal speed of a foot while it touches the floor.

Seeds: episode ``i`` of command ``c`` draws from ``SeedSequence([EVAL_STREAM, seed, c, i])``;
training draws from ``default_rng(seed)``, a different stream.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np

from envs.humanoid_batch import FEET, training_model
from envs.randomization import Randomization, randomize
from envs.robot import RobotState
from envs.sim_robot import SimRobot
from envs.velocity_task import DEFAULT_POSE, VelocityConfig, heading_velocity
from handroid_data.episode_sink import EpisodeSink
from handroid_data.errors import check_output
from handroid_data.reference_motion import robot_root_joint
from handroid_data.rotations import quat_apply
from policies.gait.playback import FALL_HEIGHT, FALL_TILT
from policies.rl_training import PolicyFolderError
from policies.velocity.policy import VelocityController, VelocityPolicy

EVAL_STREAM = 7_919_002
"""First word of every velocity-evaluation seed sequence."""
SETTLE_S = 2.0
WINDOW_S = 1.0


@dataclass(frozen=True)
class EpisodeTrace:
    """One episode, per control period: times (K,) s, realised CoM velocity (K, 3) in the
    heading frame, yaw rate (K,), foot contacts (K, 2) bool, foot horizontal speeds (K, 2);
    ``fell_at`` s or ``None``."""

    times: np.ndarray
    velocity: np.ndarray
    yaw_rate: np.ndarray
    contact: np.ndarray
    foot_speed: np.ndarray
    fell_at: float | None
    command: np.ndarray | None = None
    """(K, 3) the command in force per period."""


class Controller(Protocol):
    """What drives the humanoid here: a teacher (:class:`VelocityController`) or a student
    (:class:`policies.distill.student.StudentController`)."""

    command: np.ndarray

    def reset(self, state: RobotState | None = None) -> None:
        """Start an episode (the clock at 0, no previous action)."""

    def targets(self, state: RobotState) -> np.ndarray:
        """The 27 position targets (rad / m) for ``state`` under :attr:`command`."""


def load_controller(folder: Path) -> tuple[Controller, VelocityConfig]:
    """The controller of a velocity policy or of a student distilled from one, and the task."""
    from policies.distill.student import Student, StudentController, StudentError, is_student_folder

    if is_student_folder(folder):
        student = Student.load(folder)
        if student.cfg.skill != "velocity":
            raise StudentError(
                f"{folder}: a student of a {student.cfg.skill!r} teacher, not of a velocity teacher"
                + (" (`handroid eval reorient` evaluates it)" if student.cfg.skill == "reorient" else "")
            )
        return StudentController(student), student.task
    policy = VelocityPolicy.load(folder)
    return VelocityController(policy), policy.task


def run_episode(
    controller: Controller,
    commands: Sequence[tuple[float, np.ndarray]],
    seconds: float,
    rng: np.random.Generator,
    randomization: Randomization | None,
    pushes: bool = False,
    writer: EpisodeSink | None = None,
    control_hz: float = 50.0,
    teacher: VelocityController | None = None,
) -> EpisodeTrace:
    """Drive a fresh humanoid ``SimRobot`` with ``controller`` for ``seconds``.

    Args:
        controller: the driver.
        commands: ``(from_s, command)`` pairs in time order, the first from 0: vx, vy (m/s),
            yaw rate (rad/s) in force from ``from_s``.
        seconds: the episode's length (it ends earlier at a fall).
        rng: draws the physics and the pushes.
        randomization: the physics' ranges (``None``: nominal, no pushes).
        pushes: kick the torso as in training.
        writer: logs, per tick at the state's time, the joint states, the IMUs, the command in
            force, the targets sent for that state and (with ``teacher`` or when the driver is
            a teacher) the teacher's targets for it; then the end event.
        control_hz: the control rate, 1/s.
        teacher: labels the states the driver visits (DAgger): it sees what was sent before.
    """
    model = training_model()
    robot = SimRobot("humanoid", control_hz=control_hz, model=model)
    robot.reset()
    if randomization is not None:
        randomize(robot, rng, randomization)
    d = robot.data
    torso = int(model.jnt_bodyid[robot_root_joint(model)])
    feet = [model.body(f).id for f in FEET]
    contact_adr = [model.sensor(n).adr[0] for n in ("left_foot", "right_foot")]
    com_adr = model.sensor("com_vel").adr[0]
    push = pushes and randomization is not None and randomization.push_velocity > 0.0
    next_push = rng.uniform(*randomization.push_interval) if push else math.inf
    root_v = model.jnt_dofadr[robot_root_joint(model)]
    state = robot.read_state()
    controller.reset(state)
    labels = teacher is not None or isinstance(controller, VelocityController)
    if teacher is not None:
        teacher.reset(state)
    start_z = float(d.xpos[torso, 2])
    rows: list[tuple] = []
    fell_at = None
    vel6 = np.zeros(6)
    dt = 1.0 / control_hz
    schedule = list(commands)
    for k in range(int(round(seconds / dt))):
        t = (k + 1) * dt
        while len(schedule) > 1 and schedule[1][0] <= k * dt + 1e-9:
            schedule.pop(0)
        command = np.asarray(schedule[0][1], float)
        if t >= next_push:
            v = randomization.push_velocity
            d.qvel[root_v : root_v + 2] += rng.uniform(-v, v, size=2)
            next_push += rng.uniform(*randomization.push_interval)
        controller.command = command
        targets = controller.targets(state)
        if writer is not None:
            log_tick(writer, state, command, targets)
            if labels:
                label = targets if teacher is None else teacher_label(teacher, state, command)
                writer.log_teacher_joint_commands(state.time, label)
        if teacher is not None:
            teacher.action[:] = sent_action(teacher.policy.task, targets)
        robot.command(targets)
        state = robot.step()
        quat = d.xquat[torso][None]
        com = heading_velocity(quat, d.sensordata[com_adr : com_adr + 3][None])[0]
        imu = state.imu["torso"]
        yaw_rate = float(quat_apply(imu.quat[None], imu.angular_velocity[None])[0, 2])
        speeds = []
        for b in feet:
            mujoco.mj_objectVelocity(model, d, mujoco.mjtObj.mjOBJ_BODY, b, vel6, 0)
            speeds.append(math.hypot(vel6[3], vel6[4]))
        rows.append((t, com, yaw_rate, [d.sensordata[a] > 0 for a in contact_adr], speeds, command))
        tilt = math.acos(min(1.0, max(-1.0, float(d.xmat[torso].reshape(3, 3)[2, 2]))))
        if tilt > FALL_TILT or d.xpos[torso, 2] < FALL_HEIGHT * start_z:
            fell_at = t
            break
    if writer is not None:
        writer.log_event(state.time, "end", success=fell_at is None)
    return EpisodeTrace(
        times=np.array([r[0] for r in rows]),
        velocity=np.array([r[1] for r in rows]),
        yaw_rate=np.array([r[2] for r in rows]),
        contact=np.array([r[3] for r in rows], bool),
        foot_speed=np.array([r[4] for r in rows]),
        fell_at=fell_at,
        command=np.array([r[5] for r in rows]),
    )


def log_tick(writer: EpisodeSink, state: RobotState, command: np.ndarray, targets: np.ndarray) -> None:
    """One tick at the state's time: joint states, IMUs, the command in force, the targets sent."""
    writer.log_joint_states(state.time, state.position, state.velocity, state.effort)
    for name, imu in state.imu.items():
        writer.log_imu(name, state.time, imu.quat, imu.angular_velocity, imu.linear_acceleration)
    writer.log_velocity_command(state.time, command)
    writer.log_joint_commands(state.time, targets)


def sent_action(task: VelocityConfig, targets: np.ndarray) -> np.ndarray:
    """The action (A,) in the policy's units that the 27 ``targets`` sent amount to."""
    joints = task.controlled_joints
    return (np.asarray(targets)[joints] - DEFAULT_POSE[joints]) / task.action_scale


def teacher_label(teacher: VelocityController, state: RobotState, command: np.ndarray) -> np.ndarray:
    """The teacher's targets (27,) for ``state`` under ``command`` (its clock advances a tick)."""
    teacher.command = command
    return teacher.targets(state)


def _windowed(x: np.ndarray, n: int) -> np.ndarray:
    """Trailing means of ``x`` (K, ...) over ``n`` samples (fewer at the start)."""
    c = np.cumsum(np.concatenate([np.zeros((1, *x.shape[1:])), x]), axis=0)
    k = np.arange(1, len(x) + 1)
    lo = np.maximum(k - n, 0)
    return (c[k] - c[lo]) / (k - lo).reshape(-1, *([1] * (x.ndim - 1)))


def figures(trace: EpisodeTrace, command: np.ndarray, dt: float) -> dict[str, float]:
    """The module docstring's figures of one episode (NaN where nothing is left after settling)."""
    keep = trace.times > SETTLE_S
    if not keep.any():
        nan = float("nan")
        return dict.fromkeys(
            ("velocity_error_m_s", "instantaneous_velocity_error_m_s", "yaw_rate_error_rad_s", "vx", "vy",
             "yaw_rate", "step_frequency_hz", "foot_slip_m_s"),
            nan,
        )  # fmt: skip
    n = max(1, int(round(WINDOW_S / dt)))
    v_avg = _windowed(trace.velocity[:, :2], n)[keep]
    w_avg = _windowed(trace.yaw_rate, n)[keep]
    v = trace.velocity[keep, :2]
    contact = trace.contact[keep]
    touchdowns = int(np.sum((trace.contact[1:] & ~trace.contact[:-1])[keep[1:]]))
    in_contact = trace.foot_speed[keep][contact]
    return {
        "velocity_error_m_s": float(np.mean(np.linalg.norm(v_avg - command[:2], axis=-1))),
        "instantaneous_velocity_error_m_s": float(np.mean(np.linalg.norm(v - command[:2], axis=-1))),
        "yaw_rate_error_rad_s": float(np.mean(np.abs(w_avg - command[2]))),
        "vx": float(np.mean(v[:, 0])),
        "vy": float(np.mean(v[:, 1])),
        "yaw_rate": float(np.mean(trace.yaw_rate[keep])),
        "step_frequency_hz": float(touchdowns / max(keep.sum() * dt, dt)),
        "foot_slip_m_s": float(np.mean(in_contact)) if in_contact.size else 0.0,
    }


def parse_commands(text: str) -> list[np.ndarray]:
    """``"vx,vy,wz;vx,vy,wz"`` -> commands (3,) each (m/s, m/s, rad/s)."""
    out = []
    for part in text.split(";"):
        values = [v.strip() for v in part.split(",")]
        try:
            command = np.array([float(v) for v in values])
        except ValueError:
            command = np.zeros(0)
        if command.shape != (3,) or not np.isfinite(command).all():
            raise PolicyFolderError(
                f"commands: {part!r}: expected three numbers vx,vy,wz (m/s, m/s, rad/s) per command, "
                "commands separated by ';'"
            )
        out.append(command)
    return out


def evaluate_velocity(
    policy_dir: Path,
    commands: list[np.ndarray],
    episodes: int,
    seconds: float,
    seed: int,
    out: Path,
    randomization: Randomization | None = None,
    pushes: bool = False,
    record: bool = False,
) -> dict:
    """Run ``episodes`` per command, write ``out/results.json`` and ``out/velocity.png``;
    return the payload. ``randomization``: default the policy's training ranges."""
    from policies.tracking.evaluate import open_recording
    from policies.velocity.plot import plot_velocities

    check_output(out, "out", folder=True, error=PolicyFolderError)
    controller, task = load_controller(Path(policy_dir))
    r = randomization if randomization is not None else task.randomization
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    dt = 1.0 / task.control_hz
    rows, traces = [], []
    for c, command in enumerate(commands):
        per = []
        for i in range(episodes):
            rng = np.random.default_rng(np.random.SeedSequence([EVAL_STREAM, seed, c, i]))
            writer = None
            if record:
                name = f"velocity_c{c}_{i:03d}.mcap"
                writer = open_recording(out / name, f"walk at {command.tolist()}", seed=seed)
            try:
                trace = run_episode(
                    controller, [(0.0, command)], seconds, rng, r, pushes, writer, task.control_hz
                )
            finally:
                if writer is not None:
                    writer.close()
            per.append(trace)
        traces.append(per[0])
        figs = [figures(t, command, dt) for t in per]
        falls = sum(t.fell_at is not None for t in per)
        row = {"command": command.tolist(), "episodes": episodes, "falls": falls}
        for key in figs[0]:
            values = np.array([f[key] for f in figs])  # NaN: fell before settling
            row[key] = float(np.mean(values[~np.isnan(values)])) if (~np.isnan(values)).any() else None
        rows.append(row)
    payload = {
        "policy": str(policy_dir),
        "seconds": seconds,
        "settle_s": SETTLE_S,
        "window_s": WINDOW_S,
        "seed": seed,
        "eval_seeds": f"SeedSequence([{EVAL_STREAM}, {seed}, c, i]) for command c, episode i < {episodes}",
        "pushes": pushes,
        "randomization": asdict(r),
        "commands": rows,
    }
    (out / "results.json").write_text(json.dumps(payload, indent=1))
    title = f"velocity policy: {Path(policy_dir).name}"
    plot_velocities(traces, commands, out / "velocity.png", title=title)
    return payload


def results_table(payload: dict) -> str:
    """The per-command figures as a Markdown table."""
    head = (
        "| command (vx, vy, wz) | falls | velocity error m/s | yaw-rate error rad/s | vx m/s "
        "| step Hz | slip m/s |"
    )
    lines = [head, "| --- | --- | --- | --- | --- | --- | --- |"]

    def f(value: float | None, digits: int) -> str:
        return "–" if value is None else f"{value:.{digits}f}"

    for r in payload["commands"]:
        c = ", ".join(f"{v:g}" for v in r["command"])
        lines.append(
            f"| {c} | {r['falls']}/{r['episodes']} | {f(r['velocity_error_m_s'], 3)} | "
            f"{f(r['yaw_rate_error_rad_s'], 3)} | {f(r['vx'], 3)} | {f(r['step_frequency_hz'], 2)} | "
            f"{f(r['foot_slip_m_s'], 3)} |"
        )
    return "\n".join(lines)
