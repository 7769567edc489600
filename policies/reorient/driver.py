"""Who turns the cube: the privileged teacher or a proprioceptive student distilled from it.

Both drive a one-hand :class:`envs.reorient_env.ReorientEnv` through its actions (20 hand
joints, ``q_cmd = q_grasp + action_scale * a``), one control period at a time:

* :class:`TeacherDriver` reads the env's privileged ``"policy"`` observation (the cube's state,
  the goal, the physics);
* :class:`StudentDriver` reads only what the real hand measures (the joint encoders) through a
  :class:`~policies.distill.student.StudentController`, which keeps its own history of joint
  positions and of the targets it sent; its 27 targets become the env's action.

:func:`load_driver` tells the two folders apart.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from envs.reorient_env import ReorientEnv
from envs.reorient_scene import GRASP_POSE, HAND
from envs.reorient_task import ReorientConfig, joint_targets
from envs.robot import RobotState
from policies.reorient.policy import ReorientPolicy


class ReorientDriver(Protocol):
    """Drives one hand: :meth:`reset` at an episode's start, :meth:`act` once per period."""

    task: ReorientConfig
    """The task it was trained for (the env is built from it)."""

    def reset(self) -> None:
        """Forget the previous episode."""

    def act(self, env: ReorientEnv, observation: np.ndarray) -> np.ndarray:
        """The action (1, 20) for the env's state now (``observation``: its ``"policy"``
        group, (1, D) float32)."""


class TeacherDriver:
    """The privileged teacher: its actor on the env's ``"policy"`` observation."""

    def __init__(self, policy: ReorientPolicy) -> None:
        self.policy = policy
        self.task = policy.task

    def reset(self) -> None:
        """Nothing to forget: the observation carries the previous action."""

    def act(self, env: ReorientEnv, observation: np.ndarray) -> np.ndarray:
        """The teacher's action (1, 20)."""
        return self.policy(observation)


class StudentDriver:
    """A student on the joint encoders alone (its controller keeps the history windows)."""

    def __init__(self, controller) -> None:
        self.controller = controller
        self.task: ReorientConfig = controller.student.task

    def reset(self) -> None:
        """Clear the controller's windows."""
        self.controller.reset()

    def act(self, env: ReorientEnv, observation: np.ndarray) -> np.ndarray:
        """The action (1, 20) of the student's targets for the measured joint state."""
        sim = env.sim
        state = RobotState(
            time=self.controller.step * env.dt,
            embodiment="hand",
            position=sim.joint_pos[0].copy(),
            velocity=sim.joint_vel[0].copy(),
            effort=np.zeros(27),
        )
        targets = self.controller.targets(state)
        action = ((targets[HAND] - GRASP_POSE[HAND]) / self.task.action_scale)[None]
        self.controller.record_sent(joint_targets(self.task, action)[0])  # held joints, limits
        return action


def load_driver(folder: Path) -> ReorientDriver:
    """The driver of a reorientation teacher folder or of a student distilled from one."""
    from policies.distill.student import Student, StudentController, StudentError, is_student_folder

    if is_student_folder(folder):
        student = Student.load(folder)
        if student.cfg.skill != "reorient":
            raise StudentError(
                f"{folder}: a student of a {student.cfg.skill!r} teacher, not of a reorientation "
                "teacher (`handroid eval velocity` evaluates it)"
            )
        return StudentDriver(StudentController(student))
    return TeacherDriver(ReorientPolicy.load(folder))
