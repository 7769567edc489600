"""``handroid sim``: a short scripted rollout of one scene through the ``Robot`` interface.

The motions are simple and open-loop: the humanoid stands and waves its right arm while
nodding; the hand closes to a fist and opens again; on the arm, the flange also traces a
6 cm circle solved with mink IK. ``--out`` records the rollout as an MCAP episode.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envs.scenes import SCENE_EMBODIMENT, SCENES
from handroid_data.errors import HandroidError, check_output
from handroid_data.spec import SPEC


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``handroid sim`` options to ``parser`` and set its ``run``.

    Args:
        parser: the subcommand's parser (from :func:`handroid_data.cli.build_parser`).
    """
    parser.add_argument("--scene", choices=SCENES, default="humanoid")
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated duration (s)")
    parser.add_argument("--rate", type=float, default=50.0, help="control rate (Hz)")
    parser.add_argument("--out", type=Path, help="record the rollout to this MCAP file")
    parser.set_defaults(run=run)


def scripted_targets(scene: str, t: float) -> np.ndarray:
    """Joint targets (spec order) of the demo motion of ``scene`` at time ``t`` (s)."""
    from envs.checks import fist_pose

    embodiment = SCENE_EMBODIMENT[scene]
    pose = np.array(SPEC.default_pose(embodiment))
    ramp = min(1.0, t)  # ease in over the first second
    if embodiment == "humanoid":
        pose[SPEC.index("m5_abd")] = -1.2 * ramp  # right shoulder roll: raise the arm sideways
        pose[SPEC.index("m5_flex2")] = ramp * (0.8 + 0.5 * np.sin(2 * np.pi * t))  # elbow waves at 1 Hz
        pose[SPEC.index("m1_flex3")] = ramp * 0.3 * np.sin(np.pi * t)  # head nods at 0.5 Hz
        return pose
    closure = 0.5 - 0.5 * np.cos(2 * np.pi * t / 3.0)  # fist every 3 s
    return pose + closure * (fist_pose(0.8) - pose)


@dataclass(frozen=True)
class RolloutSummary:
    """What a ``handroid sim`` rollout did, printed at its end.

    Args:
        scene: the scene simulated.
        simulated_s: simulated duration, s.
        wall_s: wall-clock duration, s.
        rate_hz: the control rate, Hz.
        tracking_rms: RMS of target minus joint position, rad (m for the slides), all joints and ticks.
        torso_height: the torso's height above the floor at the first and the last tick, m.
        max_tilt_deg: the largest angle of the torso z axis from world up, deg.
        arm_ik_median_ms: median arm IK time per tick, ms (``None`` without an arm).
    """

    scene: str
    simulated_s: float
    wall_s: float
    rate_hz: float
    tracking_rms: float  # rad (m for the slides), all joints and ticks
    torso_height: tuple[float, float]  # m, first and last tick
    max_tilt_deg: float  # torso z axis from world up
    arm_ik_median_ms: float | None

    def line(self) -> str:
        """The summary as the one line ``handroid sim`` prints (torso figures for the humanoid,
        the arm IK time with an arm)."""
        text = (
            f"{self.scene}: {self.simulated_s:.1f} s simulated in {self.wall_s:.2f} s "
            f"({self.simulated_s / self.wall_s:.0f}x real time) at {self.rate_hz:g} Hz; "
            f"joint tracking RMS {self.tracking_rms:.3f}"
        )
        if self.scene == "humanoid":
            text += (
                f"; torso height {self.torso_height[0]:.3f} -> {self.torso_height[1]:.3f} m, "
                f"max tilt {self.max_tilt_deg:.1f} deg"
            )
        if self.arm_ik_median_ms is not None:
            text += f"; arm IK median {self.arm_ik_median_ms:.2f} ms"
        return text


def rollout(scene: str, seconds: float, rate_hz: float = 50.0, writer=None) -> RolloutSummary:
    """Run the scripted motion of ``scene`` for ``seconds`` (s) at ``rate_hz`` (Hz); log every
    tick to ``writer`` (an EpisodeWriter) if given."""
    from envs.sim_robot import SimRobot

    _check_duration(seconds, rate_hz)
    robot = SimRobot(scene, control_hz=rate_hz)
    arm = _ArmCircle(robot) if robot.has_arm else None
    torso = robot.model.body("handroid_torso").id
    errors, heights, tilts = [], [], []
    state = robot.read_state()
    if writer is not None:
        writer.log_event(state.time, "start", task=f"scripted {scene} demo motion")
    start = time.perf_counter()
    for _ in range(int(round(seconds / robot.control_dt))):
        targets = scripted_targets(scene, state.time)
        arm_targets = arm.targets(state.time) if arm else None
        robot.command(targets, arm_targets)
        state = robot.step()
        errors.append(state.position - targets)
        heights.append(float(robot.data.xpos[torso, 2]))
        tilts.append(float(np.degrees(np.arccos(np.clip(robot.data.xmat[torso, 8], -1.0, 1.0)))))
        if writer is not None:
            _log(writer, state, targets, arm_targets)
    if writer is not None:
        writer.log_event(state.time, "end")
    return RolloutSummary(
        scene=scene,
        simulated_s=len(errors) * robot.control_dt,
        wall_s=time.perf_counter() - start,
        rate_hz=rate_hz,
        tracking_rms=float(np.sqrt(np.mean(np.square(errors)))),
        torso_height=(heights[0], heights[-1]),
        max_tilt_deg=max(tilts),
        arm_ik_median_ms=float(np.median(arm.solve_ms)) if arm else None,
    )


def _check_duration(seconds: float, rate_hz: float, flags: tuple[str, str] = ("seconds", "rate_hz")) -> None:
    """A rollout needs a positive rate and at least one control period."""
    if not np.isfinite(rate_hz) or rate_hz <= 0:
        raise HandroidError(f"{flags[1]}: expected a positive control rate (Hz), got {rate_hz}")
    if not np.isfinite(seconds) or seconds * rate_hz < 1:
        period = 1 / rate_hz
        raise HandroidError(f"{flags[0]}: expected at least one control period ({period:g} s), got {seconds}")


def run(args: argparse.Namespace) -> int:
    """Run the subcommand on its parsed ``args``; the exit status."""
    _check_duration(args.seconds, args.rate, ("--seconds", "--rate"))
    if args.out is None:
        print(rollout(args.scene, args.seconds, args.rate).line())
        return 0
    from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter

    check_output(args.out, "--out", new=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = EpisodeMetadata(
        embodiment=SCENE_EMBODIMENT[args.scene],
        task=f"scripted {args.scene} demo motion",
        object=None,
        source="synthetic",
        seed=0,
    )
    with EpisodeWriter(args.out, meta) as writer:
        summary = rollout(args.scene, args.seconds, args.rate, writer)
    print(f"{summary.line()}; recorded {args.out}")
    return 0


class _ArmCircle:
    """Flange targets on a horizontal 3 cm-radius circle around the home pose (one turn per 4 s)."""

    def __init__(self, robot) -> None:
        from envs.arm_ik import ArmIK

        self.ik = ArmIK()
        self.q = np.array(robot.read_state().arm_position)
        self.centre, self.quat = self.ik.flange_pose(self.q)
        self.solve_ms: list[float] = []

    def targets(self, t: float) -> np.ndarray:
        phase = 2 * np.pi * t / 4.0
        offset = 0.03 * np.array([np.cos(phase) - 1.0, np.sin(phase), 0.0])
        start = time.perf_counter()
        self.q = self.ik.solve(self.centre + offset, self.quat, q_init=self.q).q
        self.solve_ms.append((time.perf_counter() - start) * 1000.0)
        return self.q


def _log(writer, state, targets: np.ndarray, arm_targets: np.ndarray | None) -> None:
    writer.log_joint_states(state.time, state.position, state.velocity, state.effort)
    writer.log_joint_commands(state.time, targets)
    if state.arm_position is not None:
        writer.log_arm_joint_states(state.time, state.arm_position, state.arm_velocity, state.arm_effort)
        writer.log_arm_joint_commands(state.time, arm_targets)
    for name, imu in state.imu.items():
        writer.log_imu(name, state.time, imu.quat, imu.angular_velocity, imu.linear_acceleration)
