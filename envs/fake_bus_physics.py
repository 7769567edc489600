"""The emulator's physics: the 27 emulated servos drive a MuJoCo scene in real time.

Each servo's Goal Position (pulses) becomes its joint's position target through the robot's
*true* mounting (:class:`Mounting`: the zero and sign that ``handroid calibrate`` has to find),
rate-limited by the servo's Profile Velocity as the firmware's profile does (acceleration
ignored); torque off disconnects the servo from its joint (actuator gear 0: no torque, the
joint swings free). After stepping, the joints' positions, velocities and efforts are written
back as Present Position / Velocity / Current-or-Load through the same mounting and the model's
units (:mod:`envs.dxl_models`), so the backend's conversions are tested against physics.

Time: simulated time follows the wall clock from the first Torque Enable on (before it the
scene rests as placed, like a robot on its stand, so a calibration reads the pose the scene
starts in); a call that finds physics more than :data:`MAX_LAG_S` behind drops the excess
and counts it in :attr:`ServoPhysics.dropped_s` instead of freezing the bus.

Temperature: each servo heats with the square of its load, ``dT/dt = HEATING * (tau /
tau_stall)^2 - (T - ambient) / COOLING_TAU + injected``, where ``injected`` is a fault's
rate (degC/s).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from envs import dxl_models as dm
from envs.dxl_calibration import RAD_TO_PULSES, RATIO
from envs.fake_servo import AMBIENT_C, EmulatedServo
from envs.sim_robot import SimRobot
from handroid_data.spec import SPEC, JointType

MAX_LAG_S = 0.05
HEATING = 0.6  # degC/s at stall load
COOLING_TAU = 300.0  # s


@dataclass(frozen=True)
class Mounting:
    """How the emulated robot's servos are really mounted: pulses at joint zero and sign."""

    zero: np.ndarray  # (27,) pulses
    sign: np.ndarray  # (27,) +1 / -1

    @classmethod
    def nominal(cls) -> Mounting:
        """As the spec says: centre at joint zero, the spec's directions."""
        return cls(
            np.full(len(SPEC.joints), float(dm.CENTRE)),
            np.array([j.servo_direction for j in SPEC.joints], float),
        )

    @classmethod
    def assembled(cls, seed: int, spread: int = 150, flipped: int = 3) -> Mounting:
        """A robot as assembled by hand: zeros off by up to ``spread`` pulses, and ``flipped``
        servos mounted the other way round from the spec (revolute joints only)."""
        rng = np.random.default_rng(seed)
        base = cls.nominal()
        zero = base.zero + rng.integers(-spread, spread + 1, size=len(SPEC.joints))
        sign = base.sign.copy()
        revolute = [i for i, j in enumerate(SPEC.joints) if j.type is JointType.REVOLUTE]
        sign[rng.choice(revolute, size=flipped, replace=False)] *= -1
        return cls(zero, sign)


class ServoPhysics:
    """Steps ``scene`` under the servos' goals (see the module docstring)."""

    def __init__(self, scene: str, servos: list[EmulatedServo], mounting: Mounting | None = None) -> None:
        self.robot = SimRobot(scene, control_hz=100.0)
        self.model, self.data = self.robot.model, self.robot.data
        self.servos = servos
        self.mounting = mounting or Mounting.nominal()
        self.dt = float(self.model.opt.timestep)
        self._qadr, self._vadr, self._act = self.robot._qadr, self.robot._vadr, self.robot._act
        self._gear = self.model.actuator_gear[self._act, 0].copy()
        self._stall = np.array([dm.servo_model(j.actuator).stall_torque for j in SPEC.joints])
        self._models = [s.model for s in servos]
        self.heat_fault = np.zeros(len(servos))  # degC/s, injected
        self.started = False
        self._offset = 0.0  # wall time at simulated time 0
        self.dropped_s = 0.0
        self.steps = 0
        self._ctrl = self.data.qpos[self._qadr].copy()  # profile-limited targets (joint units)
        self.publish()

    # --- conversions (spec order) -----------------------------------------------------

    def joint_from_pulses(self, pulses: np.ndarray) -> np.ndarray:
        """Joint positions (27, rad / m) from servo pulses, through the true mounting."""
        m = self.mounting
        return (pulses - m.zero) * m.sign / (RATIO * RAD_TO_PULSES)

    def pulses_from_joint(self, q: np.ndarray) -> np.ndarray:
        """Servo pulses (27, float) for joint positions ``q`` (rad / m), through the true mounting."""
        m = self.mounting
        return m.zero + m.sign * RATIO * q * RAD_TO_PULSES

    # --- stepping ---------------------------------------------------------------------

    def advance(self, now: float | None = None) -> None:
        """Bring simulated time to wall time ``now`` (``time.perf_counter()``) and publish."""
        now = time.perf_counter() if now is None else now
        torque = np.array([s.torque_on for s in self.servos])
        if not self.started:
            if not torque.any():
                return
            self.started = True
            self._offset = now - self.data.time
        due = now - self._offset
        if due - self.data.time > MAX_LAG_S:
            skip = due - self.data.time - MAX_LAG_S
            self._offset += skip
            self.dropped_s += skip
            due -= skip
        n = int((due - self.data.time) / self.dt)
        if n <= 0:
            return
        self.model.actuator_gear[self._act, 0] = np.where(torque, self._gear, 0.0)
        q = self.data.qpos[self._qadr]
        goal = self.joint_from_pulses(np.array([s.goal() for s in self.servos], dtype=float))
        self._ctrl = np.where(torque, self._ctrl, q)  # a servo off follows its joint
        vmax = self._profile_velocity()
        for _ in range(n):
            self._ctrl = self._ctrl + np.clip(goal - self._ctrl, -vmax * self.dt, vmax * self.dt)
            self.data.ctrl[self._act] = self._ctrl
            mujoco.mj_step(self.model, self.data)
        self.steps += n
        self._heat(n * self.dt)
        self.publish()

    def _profile_velocity(self) -> np.ndarray:
        """Joint-unit speed limit from each servo's Profile Velocity (0: unlimited)."""
        raw = np.array([s.get(dm.PROFILE_VELOCITY, 4) for s in self.servos], dtype=float)
        return np.where(raw > 0, raw * dm.VELOCITY_UNIT / RATIO, np.inf)

    def _heat(self, seconds: float) -> None:
        horn = self.data.actuator_force[self._act] / RATIO
        temp = np.array([s.temperature for s in self.servos])
        rate = HEATING * (horn / self._stall) ** 2 - (temp - AMBIENT_C) / COOLING_TAU + self.heat_fault
        self._temps = temp + rate * seconds

    def publish(self) -> None:
        """Write present position, velocity, current/load and temperature into the tables."""
        d, m = self.data, self.mounting
        pos = np.rint(self.pulses_from_joint(d.qpos[self._qadr])).astype(int)
        vel = np.rint(m.sign * RATIO * d.qvel[self._vadr] / dm.VELOCITY_UNIT).astype(int)
        torque = np.array([s.torque_on for s in self.servos])
        horn = np.where(torque, m.sign * d.actuator_force[self._act] / RATIO, 0.0)
        temps = getattr(self, "_temps", None)
        for i, s in enumerate(self.servos):
            t = s.temperature if temps is None else float(temps[i])
            s.set_present(int(pos[i]), int(vel[i]), self._models[i].raw_from_effort(float(horn[i])), t)

    def nudge(self, index: int, amount: float) -> None:
        """Move joint ``index`` (spec order) by ``amount`` (rad, or m for a slide), as a hand would."""
        self.data.qpos[self._qadr[index]] += amount
        self._ctrl[index] += amount
        mujoco.mj_forward(self.model, self.data)
        self.publish()

    def set_temperature(self, index: int, degc: float) -> None:
        """Set servo ``index``'s (spec order) temperature in the heating model to ``degc`` (degC)
        and publish the present values."""
        temps = getattr(self, "_temps", None)
        if temps is not None:
            temps[index] = degc
        self.publish()

    @property
    def sim_time(self) -> float:
        """The scene's simulated time, s."""
        return float(self.data.time)
