"""The ``Robot`` interface shared by the simulated and the real (Dynamixel) Handroid.

Controllers, recorders and policies talk to a ``Robot`` only: they send joint position
targets (spec order, rad / m), advance one control period, and read the measured state.
The simulated backend (:class:`envs.sim_robot.SimRobot`) integrates MuJoCo for one period;
a hardware backend blocks until the next state arrives from the bus.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from handroid_data.errors import check_vector
from handroid_data.spec import JOINT_NAMES, SPEC, EmbodimentName, SpecError


@dataclass(frozen=True)
class ImuReading:
    """One IMU sample in its sensor frame: orientation (wxyz, sensor to world), angular
    velocity (rad/s) and specific force (m/s^2, gravity included as +9.81 up when at rest)."""

    quat: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray


@dataclass(frozen=True)
class RobotState:
    """Measured state at ``time`` (s since reset). Joint arrays are in spec order; the arm
    arrays are ``None`` when no arm is present."""

    time: float
    embodiment: str
    position: np.ndarray  # (27,) rad / m
    velocity: np.ndarray  # (27,) rad/s / m/s
    effort: np.ndarray  # (27,) N*m / N
    imu: dict[str, ImuReading] = field(default_factory=dict)
    arm_position: np.ndarray | None = None  # (7,) rad
    arm_velocity: np.ndarray | None = None  # (7,) rad/s
    arm_effort: np.ndarray | None = None  # (7,) N*m


def check_targets(targets: np.ndarray, size: int, what: str) -> np.ndarray:
    """Return ``targets`` as a float array of shape ``(size,)`` or raise a named error."""
    return check_vector(targets, size, what, SpecError)


EventSink = Callable[..., Any]
"""``sink(t, kind, **fields)``: where a robot reports its own events (``EpisodeWriter.log_event``)."""


class Robot(ABC):
    """One Handroid, simulated or real."""

    joint_names: tuple[str, ...] = JOINT_NAMES
    control_dt: float
    has_arm: bool
    paced: bool = False
    """Whether :meth:`step` itself waits for the wall clock (hardware); a loop then must not."""
    _event_sink: EventSink | None = None

    @property
    @abstractmethod
    def embodiment(self) -> str:
        """The embodiment the robot is in now ("hand" or "humanoid")."""

    @abstractmethod
    def reset(self, embodiment: str | None = None) -> RobotState:
        """Go to the default pose of ``embodiment`` (default: the current one)."""

    @abstractmethod
    def command(self, joint_targets: np.ndarray, arm_targets: np.ndarray | None = None) -> None:
        """Set the 27 joint position targets (and the 7 arm targets, when an arm is present)."""

    @abstractmethod
    def step(self) -> RobotState:
        """Advance one control period (``control_dt`` s) and return the state after it."""

    @abstractmethod
    def read_state(self) -> RobotState:
        """The latest measured state, without advancing."""

    @abstractmethod
    def _set_embodiment(self, embodiment: str) -> None:
        """Record that the robot is now in ``embodiment`` (after its joints got there)."""

    def switch_embodiment(self, target: str, duration: float = 2.0) -> RobotState:
        """Move every joint from the current targets to ``target``'s default pose.

        Joints move along a smooth (cosine) profile over ``duration`` s; the two slides carry
        modules II and V over their full travel. Returns the state at the end.
        """
        SPEC.embodiment(target)
        start = np.array(self.read_state().position)
        goal = np.array(SPEC.default_pose(target))
        steps = max(1, int(round(duration / self.control_dt)))
        for k in range(1, steps + 1):
            s = 0.5 - 0.5 * np.cos(np.pi * k / steps)
            self.command(start + s * (goal - start))
            self.step()
        self._set_embodiment(EmbodimentName(target).value)
        return self.read_state()

    def set_event_sink(self, sink: EventSink | None) -> None:
        """Report the robot's own events (the hardware backend's ``safety`` events: torque off,
        held commands, clamps) to ``sink`` at robot time; ``None`` stops reporting. The
        simulated backend has none."""
        self._event_sink = sink

    def close(self) -> None:  # noqa: B027 - optional hook, a no-op in simulation
        """Release the hardware (nothing to do in simulation)."""

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
