"""A reorientation teacher on randomised held-out episodes, measured, with a results folder.

Each episode runs the policy in a one-hand :class:`envs.reorient_env.ReorientEnv` (the
training's physics ranges and start-state perturbations, or nominal ones) for ``seconds``, or
until the cube falls. Figures (``results.json``):

* ``goals``: goals reached per episode (the cube within the task's success tolerance, 0.4 rad
  by default, of a goal that then turns by the goal step about the palm normal), and their mean;
* ``rotation_rate_rad_s``: the cube's mean angular velocity about the palm normal (rad/s, palm
  frame; positive: the goals' sense), per episode and over all;
* ``time_to_fall_s``: when the cube fell (its centre below the palm, or too far from its start),
  ``null`` for an episode it never fell in; ``falls`` counts them.

``cube_yaw.png`` plots the cube's yaw about the palm normal (unwrapped) and the goal's against
time for every episode. With ``record``, every episode is an MCAP episode (embodiment
``hand``): joint states and commands, the cube's pose on ``/object/pose`` and points on its
surface on ``/object/points`` (world frame), which ``handroid viz`` shows on the
``hand_fixed`` scene.

Seeds: episode ``i`` draws from ``SeedSequence([EVAL_STREAM, seed, i])``; training draws from
``default_rng(seed)``, a different stream.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from envs.reorient_env import ReorientEnv
from envs.reorient_scene import CUBE_EDGE
from envs.reorient_task import ReorientRandomization, joint_targets
from handroid_data.errors import check_output
from handroid_data.rotations import quat_apply
from handroid_data.topics import POINT_COUNT
from policies.reorient.driver import ReorientDriver, TeacherDriver, load_driver
from policies.rl_training import PolicyFolderError

EVAL_STREAM = 7_919_004
"""First word of every reorientation-evaluation seed sequence."""


@dataclass(frozen=True)
class EpisodeTrace:
    """One episode, per control period: times (K,) s, the cube's yaw about the palm normal and
    the goal's (K,) rad (unwrapped), the cube's angular velocity about the normal (K,) rad/s;
    goals reached; ``fell_at`` s or ``None``."""

    times: np.ndarray
    yaw: np.ndarray
    goal_yaw: np.ndarray
    normal_rate: np.ndarray
    goals: int
    fell_at: float | None


def _yaw(quat: np.ndarray) -> np.ndarray:
    """Yaw (N,) rad about palm z of the cube's x axis (palm-frame quaternions (N, 4))."""
    x = quat_apply(quat, np.broadcast_to([1.0, 0.0, 0.0], (len(quat), 3)))
    return np.arctan2(x[:, 1], x[:, 0])


def cube_points(edge: float) -> np.ndarray:
    """Points (:data:`~handroid_data.topics.POINT_COUNT`, 3) on the surface of a cube of ``edge``
    m, cube frame: uniform on its six faces, the same points every call (a fixed draw), as the
    real pipeline samples the scanned mesh's surface."""
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.5, 0.5, (POINT_COUNT, 3))
    points[np.arange(POINT_COUNT), rng.integers(0, 3, POINT_COUNT)] = rng.choice([-0.5, 0.5], POINT_COUNT)
    return edge * points  # each point on the face of a drawn axis and side


def run_episode(
    driver: ReorientDriver,
    seconds: float,
    seed: np.random.SeedSequence,
    randomization: ReorientRandomization,
    writer=None,
    teacher: TeacherDriver | None = None,
    cloud: bool = True,
) -> EpisodeTrace:
    """Drive a fresh one-hand env with ``driver`` for ``seconds`` (less if the cube falls).

    Args:
        driver: the teacher or a student (:mod:`policies.reorient.driver`).
        seconds: the episode's length, s.
        seed: draws the physics and the start state.
        randomization: the ranges they are drawn from.
        writer: an ``EpisodeWriter``: per tick, at the state's time, the joint states, the
            targets sent for that state, the cube's pose and surface points and (with
            ``teacher`` or when the driver is the teacher) the teacher's targets for the state
            on ``/teacher/joint_commands``; then the end event.
        teacher: labels the states the driver visits (DAgger); it sees the action sent before.
        cloud: record the cube's surface points (``handroid viz`` draws the cube from them; a
            distillation dataset needs only its pose).
    """
    task = dataclasses.replace(driver.task, episode_s=seconds + 1.0, randomization=randomization)
    env = ReorientEnv(1, task, seed, nthread=1)
    sim, dt = env.sim, env.dt
    points = cube_points(CUBE_EDGE * env.size_scale[0]) if cloud else None
    effort = sim.batch.bind("actuator_force")
    obs = env.get_observations()["policy"].numpy()
    driver.reset()
    labels = teacher is not None or isinstance(driver, TeacherDriver)
    rows, goals, fell_at = [], 0, None
    for k in range(int(round(seconds / dt))):
        action = driver.act(env, obs)
        targets = joint_targets(env.task, action)[0]
        if writer is not None:
            _log_tick(writer, k * dt, env, targets, effort[0, :27], points)
            if labels:
                label = targets if teacher is None else joint_targets(env.task, teacher.act(env, obs))[0]
                writer.log_teacher_joint_commands(k * dt, label)
        obs_td, _, done, extras = env.step(torch.from_numpy(action.astype(np.float32)))
        log = extras["log"]
        goals += int(round(log["/error/goals"]))
        if bool(done[0]):
            if not bool(extras["time_outs"][0]):
                fell_at = (k + 1) * dt
            break
        cube = env.cube_state()
        rows.append(((k + 1) * dt, _yaw(cube.quat)[0], _yaw(env.goal)[0], log["/error/normal_rate"]))
        obs = obs_td["policy"].numpy()
    if writer is not None:
        writer.log_event(len(rows) * dt, "end", success=fell_at is None, goals=goals)
    rows = rows or [(0.0, 0.0, 0.0, 0.0)]
    return EpisodeTrace(
        times=np.array([r[0] for r in rows]),
        yaw=np.unwrap(np.array([r[1] for r in rows])),
        goal_yaw=np.unwrap(np.array([r[2] for r in rows])),
        normal_rate=np.array([r[3] for r in rows]),
        goals=goals,
        fell_at=fell_at,
    )


def _log_tick(
    writer, t: float, env: ReorientEnv, targets: np.ndarray, effort, points: np.ndarray | None
) -> None:
    """Joint states, the targets sent, the cube's world pose and its surface points (world;
    none with ``points`` ``None``)."""
    sim = env.sim
    writer.log_joint_states(t, sim.joint_pos[0], sim.joint_vel[0], effort)
    writer.log_joint_commands(t, targets)
    pose = sim.cube_qpos[0]
    writer.log_pose("/object/pose", t, pose[:3], pose[3:])
    if points is not None:
        writer.log_points(t, pose[:3] + quat_apply(np.broadcast_to(pose[3:], (len(points), 4)), points))


def open_recording(path: Path, seed: int, overwrite: bool = True):
    """An ``EpisodeWriter`` for a hand rollout (``run_episode(..., writer=...)``); an existing
    file at ``path`` is replaced only with ``overwrite``."""
    from handroid_data.episode_metadata import EpisodeMetadata
    from handroid_data.episode_writer import EpisodeWriter

    meta = EpisodeMetadata(
        embodiment="hand", task="reorient the cube", object="cube", source="policy", seed=seed
    )
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return EpisodeWriter(path, meta, overwrite=overwrite)


def _run_episodes(
    driver: ReorientDriver,
    episodes: int,
    seconds: float,
    seed: int,
    r: ReorientRandomization,
    record_to: Path | None,
) -> list[EpisodeTrace]:
    """``episodes`` episodes on the evaluation seeds (recorded into ``record_to``, if given)."""
    traces = []
    for i in range(episodes):
        writer = open_recording(record_to / f"reorient_{i:03d}.mcap", seed) if record_to else None
        try:
            traces.append(
                run_episode(driver, seconds, np.random.SeedSequence([EVAL_STREAM, seed, i]), r, writer)
            )
        finally:
            if writer is not None:
                writer.close()
    return traces


def episode_figures(traces: list[EpisodeTrace], seconds: float) -> dict:
    """Goals, rotation rates and falls of ``traces`` (module docstring); the median time to
    fall counts an episode the cube stayed in for its whole ``seconds``."""
    rates = [float(np.mean(t.normal_rate)) for t in traces]
    fall_times = [t.fell_at if t.fell_at is not None else seconds for t in traces]
    return {
        "goals": [t.goals for t in traces],
        "mean_goals": float(np.mean([t.goals for t in traces])),
        "median_goals": float(np.median([t.goals for t in traces])),
        "rotation_rate_rad_s": rates,
        "mean_rotation_rate_rad_s": float(np.mean(rates)),
        "time_to_fall_s": [t.fell_at for t in traces],
        "median_time_to_fall_s": float(np.median(fall_times)),
        "falls": sum(t.fell_at is not None for t in traces),
    }


def named_teacher(student) -> Path | None:
    """The teacher folder a student names (its ``config.json`` ``teacher``; a relative path is
    relative to the student's folder, as a shipped student names its shipped teacher), or
    ``None`` where that folder does not exist here."""
    named = student.record.get("teacher")
    if not named:
        return None
    path = Path(named)
    if not path.is_absolute() and student.folder is not None:
        path = Path(student.folder) / path
    return path.resolve() if path.is_dir() else None


def evaluate_reorient(
    policy_dir: Path,
    episodes: int,
    seconds: float,
    seed: int,
    out: Path,
    randomization: ReorientRandomization | None = None,
    record: bool = False,
    teacher_dir: Path | None = None,
) -> dict:
    """Run ``episodes`` episodes, write ``out/results.json`` and ``out/cube_yaw.png`` (and with
    ``record`` ``out/reorient_<i>.mcap``); return the payload. ``randomization``: default the
    policy's training ranges. ``policy_dir`` holds a teacher or a student; a student is
    compared with ``teacher_dir`` (default: the teacher it was distilled from, where that
    folder exists, :func:`named_teacher`) on the same episodes: ``teacher`` holds its figures and
    ``student_to_teacher_rate`` the ratio of the mean rotation rates."""
    from policies.reorient.plot import plot_yaw

    if episodes < 1 or not seconds > 0:
        raise PolicyFolderError(f"episodes, seconds: expected >= 1 and > 0, got {episodes}, {seconds}")
    check_output(out, "out", folder=True, error=PolicyFolderError)
    driver = load_driver(Path(policy_dir))
    task = driver.task
    r = randomization if randomization is not None else task.randomization
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    traces = _run_episodes(driver, episodes, seconds, seed, r, out if record else None)
    kind = "teacher" if isinstance(driver, TeacherDriver) else "student"
    payload = {
        "policy": str(policy_dir),
        "kind": kind,
        "episodes": episodes,
        "seconds": seconds,
        "seed": seed,
        "eval_seeds": f"SeedSequence([{EVAL_STREAM}, {seed}, i]) for episode i < {episodes}",
        "success_tolerance_rad": task.success_tolerance,
        "goal_step_deg": task.goal_step_deg,
        **episode_figures(traces, seconds),
        "randomization": asdict(r),
    }
    if kind == "student":
        teacher_dir = teacher_dir or named_teacher(driver.controller.student)
        if teacher_dir is not None:
            teacher = _run_episodes(load_driver(Path(teacher_dir)), episodes, seconds, seed, r, None)
            payload["teacher"] = {"policy": str(teacher_dir), **episode_figures(teacher, seconds)}
            rate = payload["teacher"]["mean_rotation_rate_rad_s"]
            payload["student_to_teacher_rate"] = payload["mean_rotation_rate_rad_s"] / rate if rate else None
    (out / "results.json").write_text(json.dumps(payload, indent=1))
    plot_yaw(traces, out / "cube_yaw.png", title=f"reorientation {kind}: {Path(policy_dir).name}")
    return payload


def results_line(payload: dict) -> str:
    """The headline figures as one line."""
    return (
        f"{payload['episodes']} episodes of {payload['seconds']:g} s: {payload['mean_goals']:.2f} goals "
        f"per episode, {payload['mean_rotation_rate_rad_s']:.3f} rad/s about the palm normal, "
        f"{payload['falls']}/{payload['episodes']} dropped (median time to fall "
        f"{payload['median_time_to_fall_s']:.1f} s)"
        + (
            f"; {payload['student_to_teacher_rate']:.0%} of the teacher's rate"
            if payload.get("student_to_teacher_rate") is not None
            else ""
        )
    )
