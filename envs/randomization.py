"""Domain randomisation of the batched humanoid envs: what is drawn per episode, and how.

Every humanoid RL task (reference tracking, velocity control) draws the same physics per
episode (floor friction, link masses, servo gains and torque limits), the same action latency
and the same pushes; the task configurations hold a :class:`Randomization`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from envs.humanoid_batch import nominal_physics, scaled_physics
from envs.scenes import load_model

if TYPE_CHECKING:
    from envs.sim_robot import SimRobot


@dataclass(frozen=True)
class Randomization:
    """Domain randomisation, drawn per episode (pushes during it).

    Ranges are (low, high) of uniform draws: floor sliding friction; per-link mass scale;
    per-servo gain and torque-limit scales; action latency, s (quantised to the 2 ms
    physics step); a push every ``push_interval`` s that adds up to ``push_velocity`` m/s to
    the torso's horizontal velocity.
    """

    friction: tuple[float, float] = (0.5, 1.25)
    mass_scale: tuple[float, float] = (0.9, 1.1)
    gain_scale: tuple[float, float] = (0.85, 1.15)
    torque_scale: tuple[float, float] = (0.85, 1.1)
    latency: tuple[float, float] = (0.0, 0.02)
    push_interval: tuple[float, float] = (1.0, 3.0)
    push_velocity: float = 0.15

    @staticmethod
    def none() -> Randomization:
        """Nominal physics, no latency, no pushes."""
        return Randomization(
            friction=(1.0, 1.0),
            mass_scale=(1.0, 1.0),
            gain_scale=(1.0, 1.0),
            torque_scale=(1.0, 1.0),
            latency=(0.0, 0.0),
            push_velocity=0.0,
        )


def randomize(robot: SimRobot, rng: np.random.Generator, r: Randomization) -> None:
    """Draw ``robot``'s physics from ``r`` as the batched env draws each episode's (floor
    friction, link masses, servo gains and torque limits, scaled from the scene's values); a
    ``SimRobot`` has no action latency, and pushes are the caller's. The robot's state (pose,
    velocities, targets, time) is kept."""
    m = robot.model
    fields = scaled_physics(
        nominal_physics(load_model(robot.scene)),  # scaled from the scene's values, not the robot's
        m.geom("floor").id,
        rng.uniform(*r.friction, size=1),
        rng.uniform(*r.mass_scale, size=(1, m.nbody)),
        rng.uniform(*r.gain_scale, size=(1, 27)),
        rng.uniform(*r.torque_scale, size=(1, 27)),
    )
    for name, value in fields.items():
        getattr(m, name)[:] = value[0]
    # mj_setConst evaluates the model at qpos0 and leaves the data there: keep the robot's state
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, robot.data, state, spec)
    mujoco.mj_setConst(m, robot.data)
    mujoco.mj_setState(m, robot.data, state, spec)
    mujoco.mj_forward(m, robot.data)


def latency_steps(latency: np.ndarray, timestep: float) -> np.ndarray:
    """Latencies (s) as whole physics steps."""
    return np.rint(np.asarray(latency) / timestep).astype(int)
