"""Running a trained policy on a :class:`envs.robot.Robot` at its control rate (``handroid run``).

:func:`load_policy` recognises the folder: a tracking policy (``policy.pt``, ``config.json``,
``reference.npz``, from ``handroid train track``), a velocity policy (``policy.pt`` and a
``config.json`` whose task has ``commands``, from ``handroid train velocity``), a student
distilled from one (``student.pt``, ``config.json`` with ``kind: student``, from ``handroid
train distill``; it takes velocity commands too), or a grasp
policy (``model.safetensors``; simulation only: it needs the object's point cloud and the arm).

:func:`run_policy` first moves the robot from where it stands to the policy's start pose (the
reference's first frame, or the humanoid default pose) along a cosine ramp of
:data:`LEAD_IN_S`, then, every period: the policy's targets from the state measured now, one
command, one step; it waits for the tick times on the wall clock (the hardware backend's own
step waits too), counts ticks that start more than two periods late, and with a writer logs
joint states, commands, the torso IMU and the start / end events (a robot whose step paces
itself, the hardware, is not paced twice). It ends when a tracking
reference or a command file runs out, after ``seconds``, on Ctrl-C (a clean end), or when the
hardware's safety layer stops the robot (:class:`~envs.robot_safety.SafetyStop`, logged as the
end's ``safety_stop`` and raised again).
"""

from __future__ import annotations

import json
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from envs.robot import Robot, RobotState
from handroid_data.errors import HandroidError
from handroid_data.spec import SPEC

LEAD_IN_S = 2.0
KINDS = ("tracking", "velocity", "student", "grasp")


class DeployError(HandroidError):
    """Raised for a policy that cannot run on the chosen robot (names what is missing)."""


@dataclass
class LoadedPolicy:
    """A policy folder, ready to run: its kind, control rate (1/s) and embodiment."""

    kind: str
    folder: Path
    control_hz: float
    embodiment: str
    policy: object

    @property
    def takes_commands(self) -> bool:
        """Whether it follows velocity commands (a velocity policy or a student that reads them)."""
        return self.kind == "velocity" or (self.kind == "student" and self.policy.cfg.command)

    def start_pose(self) -> np.ndarray:
        """The pose (27, rad / m) the run ramps to first: the reference's first frame for a
        tracking policy, a student's skill's reference pose (the reorientation's grasp), else
        the embodiment's default pose."""
        if self.kind == "tracking":
            return np.array(self.policy.motion.joint_pos[0])
        if self.kind == "student":
            return np.array(self.policy.cfg.student_skill.reference)
        return np.array(SPEC.default_pose(self.embodiment))


def load_policy(folder: str | Path) -> LoadedPolicy:
    """The policy in ``folder`` (see the module docstring); a :class:`DeployError` says what the
    folder lacks."""
    folder = Path(folder)
    if (folder / "model.safetensors").is_file():
        from policies.grasp_policy.controller import load_controller

        return LoadedPolicy("grasp", folder, 0.0, "hand", load_controller(folder))
    from policies.distill.student import Student, is_student_folder

    if is_student_folder(folder):
        student = Student.load(folder)
        embodiment = student.cfg.student_skill.embodiment
        return LoadedPolicy("student", folder, float(student.task.control_hz), embodiment, student)
    config = folder / "config.json"
    if not ((folder / "policy.pt").is_file() and config.is_file()):
        raise DeployError(
            f"{folder}: not a policy folder: expected policy.pt and config.json (tracking or velocity, "
            "from `handroid train`) or model.safetensors (grasp)"
        )
    try:
        task = json.loads(config.read_text()).get("task", {})
    except json.JSONDecodeError as exc:
        raise DeployError(f"{config}: not JSON ({exc})") from None
    if (folder / "reference.npz").is_file():
        from policies.tracking.policy import TrackingPolicy

        policy = TrackingPolicy.load(folder)
        return LoadedPolicy("tracking", folder, float(policy.task.control_hz), "humanoid", policy)
    if "commands" in task:
        from policies.velocity.policy import VelocityPolicy

        policy = VelocityPolicy.load(folder)
        return LoadedPolicy("velocity", folder, float(policy.task.control_hz), "humanoid", policy)
    raise DeployError(
        f"{config}: field 'task': neither a tracking task (no reference.npz) nor a velocity task"
    )


@dataclass
class RunStats:
    """What a run did. Times in s."""

    ticks: int = 0
    late_ticks: int = 0  # ticks that started more than two periods after their time
    max_late_s: float = 0.0
    intervals: list[float] = field(default_factory=list)  # between tick starts
    ended_by: str = "end"  # "end" | "seconds" | "interrupt" | "safety"
    wall_s: float = 0.0
    max_tilt_deg: float = 0.0  # torso z axis from world up (torso IMU)

    def summary(self) -> dict:
        """The run as a JSON-ready dict: ticks, late ticks and the worst lateness (s), the rate
        (Hz), tick intervals (median, p99, max; ms), what ended it, wall time (s) and the largest
        torso tilt (deg)."""
        iv = np.array(self.intervals) if self.intervals else np.zeros(1)
        return {
            "ticks": self.ticks,
            "late_ticks": self.late_ticks,
            "max_late_s": round(self.max_late_s, 5),
            "rate_hz": round(self.ticks / self.wall_s, 3) if self.wall_s else 0.0,
            "interval_ms_median": round(1e3 * float(np.median(iv)), 3),
            "interval_ms_p99": round(1e3 * float(np.percentile(iv, 99)), 3),
            "interval_ms_max": round(1e3 * float(iv.max()), 3),
            "ended_by": self.ended_by,
            "wall_s": round(self.wall_s, 3),
            "max_tilt_deg": round(self.max_tilt_deg, 2),
        }

    def line(self) -> str:
        """:meth:`summary` as the one line ``handroid run`` prints."""
        s = self.summary()
        return (
            f"{s['ticks']} ticks at {s['rate_hz']:.1f} Hz over {s['wall_s']:.1f} s, "
            f"{s['late_ticks']} late by more than two periods (worst {1e3 * s['max_late_s']:.1f} ms); "
            f"tick interval {s['interval_ms_median']:.1f} ms median, {s['interval_ms_p99']:.1f} ms p99; "
            f"torso tilt at most {s['max_tilt_deg']:.1f} deg; ended by {s['ended_by']}"
        )


class _Controller:
    """One interface over the tracking and velocity controllers."""

    def __init__(self, loaded: LoadedPolicy, commands=None) -> None:
        self.kind, self.commands = loaded.kind, commands
        if loaded.kind == "tracking":
            from policies.tracking.policy import TrackingController

            self.inner = TrackingController(loaded.policy)
        elif loaded.kind == "student":
            from policies.distill.student import StudentController

            self.inner = StudentController(loaded.policy)
        else:
            from policies.velocity.policy import VelocityController

            self.inner = VelocityController(loaded.policy)

    def reset(self, state: RobotState) -> None:
        if self.kind == "tracking":
            self.inner.reset(state, 0)
        else:
            self.inner.reset(state)

    def targets(self, state: RobotState, t: float) -> np.ndarray:
        if self.commands is not None:
            self.inner.command = self.commands.poll(t)
        return self.inner.targets(state)

    def observe(self, state: RobotState) -> None:
        if self.kind == "tracking":
            self.inner.observe(state)

    @property
    def done(self) -> bool:
        if self.kind == "tracking":
            return self.inner.done
        return self.commands is not None and self.commands.finished


def lead_in(
    robot: Robot, goal: np.ndarray, seconds: float = LEAD_IN_S, writer=None, t0: float = 0.0
) -> RobotState:
    """Move from the measured pose to ``goal`` along a cosine ramp over ``seconds``."""
    start = np.array(robot.read_state().position)
    steps = max(1, int(round(seconds / robot.control_dt)))
    state = robot.read_state()
    for k in range(1, steps + 1):
        s = 0.5 - 0.5 * np.cos(np.pi * k / steps)
        target = start + s * (goal - start)
        robot.command(target)
        state = robot.step()
        if writer is not None:
            _log(writer, state.time - t0, target, state)
    return state


def run_policy(
    robot: Robot,
    loaded: LoadedPolicy,
    commands=None,
    seconds: float | None = None,
    writer=None,
    realtime: bool = True,
) -> RunStats:
    """Run ``loaded`` on ``robot`` (module docstring); ``commands`` feeds a velocity policy."""
    from envs.backends import record_events
    from envs.robot_safety import SafetyStop

    if loaded.kind == "grasp":
        raise DeployError(f"{loaded.folder}: a grasp policy runs in its simulated task; use --backend sim")
    if loaded.takes_commands and commands is None:
        raise DeployError("commands: a velocity policy needs commands (FILE, keyboard or gamepad)")
    if abs(robot.control_dt * loaded.control_hz - 1.0) > 1e-6:
        raise DeployError(
            f"robot control period {robot.control_dt} s does not match the policy's {loaded.control_hz} Hz"
        )
    state = robot.read_state()
    if "torso" not in state.imu:
        raise DeployError(
            f"{loaded.folder}: a {loaded.kind} policy observes the torso IMU, which this robot does not "
            "report (the Dynamixel backend reads it from the mainboard at ID 200)"
        )
    controller = _Controller(loaded, commands)
    stats = RunStats()
    stop = threading.Event()
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    t_log0 = state.time
    if writer is not None:
        writer.log_event(0.0, "start", task=f"policy {loaded.folder.name} ({loaded.kind})")
        events = record_events(robot, writer, offset=t_log0)
    try:
        state = lead_in(robot, loaded.start_pose(), writer=writer, t0=t_log0)
        controller.reset(state)
        target = controller.targets(state, 0.0)  # the first inference (torch warms up) before the clock
        wall0 = time.perf_counter()
        anchor, last = 0.0, None  # tick k is due at anchor + k * period
        while True:
            due = anchor + stats.ticks * robot.control_dt
            now = time.perf_counter() - wall0
            if realtime and not robot.paced and now < due:
                time.sleep(due - now)
                now = time.perf_counter() - wall0
            late = now - due
            stats.max_late_s = max(stats.max_late_s, late)
            if late > 2.0 * robot.control_dt:
                stats.late_ticks += 1
                anchor += late  # count it once, then keep the rate from here
            if last is not None:
                stats.intervals.append(now - last)
            last = now
            robot.command(target)
            state = robot.step()
            controller.observe(state)
            stats.max_tilt_deg = max(stats.max_tilt_deg, _tilt_deg(state.imu["torso"].quat))
            if writer is not None:
                _log(writer, state.time - t_log0, target, state)
            stats.ticks += 1
            if stop.is_set():
                stats.ended_by = "interrupt"
                break
            if seconds is not None and stats.ticks >= round(seconds * loaded.control_hz):
                stats.ended_by = "seconds"
                break
            if controller.done:
                break
            target = controller.targets(state, stats.ticks * robot.control_dt)  # the schedule's clock: ticks
        stats.wall_s = time.perf_counter() - wall0
    except SafetyStop as exc:
        stats.ended_by = "safety"
        if writer is not None:
            robot.close()  # delivers the safety events before the end
            writer.log_event(events.end_time(state.time - t_log0), "end", safety_stop=str(exc), **_end(stats))
        raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        if writer is not None:
            robot.close()  # the hardware's torque off at the end is part of the episode
            robot.set_event_sink(None)
    if writer is not None:
        t_end = events.end_time(state.time - t_log0)
        writer.log_event(t_end, "end", interrupted=stats.ended_by == "interrupt", **_end(stats))
    return stats


def _tilt_deg(quat_wxyz: np.ndarray) -> float:
    _, x, y, _ = quat_wxyz
    return float(np.degrees(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))))


def _end(stats: RunStats) -> dict:
    s = stats.summary()
    return {k: s[k] for k in ("ticks", "late_ticks", "ended_by")}


def _log(writer, t: float, target: np.ndarray, state: RobotState) -> None:
    writer.log_joint_commands(t, target)
    writer.log_joint_states(t, state.position, state.velocity, state.effort)
    for name, imu in state.imu.items():
        writer.log_imu(name, t, imu.quat, imu.angular_velocity, imu.linear_acceleration)
