"""The simulated backend of the ``Robot`` interface: a MuJoCo scene under the servo model."""

from __future__ import annotations

import mujoco
import numpy as np

from envs.handroid_body import IMU_SITES
from envs.robot import ImuReading, Robot, RobotState, check_targets
from envs.scenes import FLANGE_WELD, SCENE_EMBODIMENT, load_model
from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.joint_addresses import has_joints, joint_addresses
from handroid_data.spec import SPEC, SpecError


class SimRobot(Robot):
    """Handroid in one of the scenes of :mod:`envs.scenes`.

    ``control_hz`` sets the control period ``control_dt = 1 / control_hz``; each :meth:`step`
    runs the physics steps (one ``mj_step`` call) that bring simulated time to the next tick, so
    over many ticks simulated time follows the rate exactly even when the period is not a
    multiple of the physics step. The servos (MuJoCo ``dcmotor`` actuators) apply the PD law
    with its speed-dependent limit at every physics step. After the period, the position and
    velocity stages are recomputed (``mj_step1``: no state changes), so poses and the IMUs'
    orientation and angular velocity describe the state at the tick, as in the batched env
    (:mod:`envs.humanoid_batch`); accelerometers and efforts are those of the last physics step.
    """

    def __init__(
        self, scene: str = "humanoid", control_hz: float = 50.0, model: mujoco.MjModel | None = None
    ):
        if not np.isfinite(control_hz) or control_hz <= 0:
            raise SpecError(f"control_hz: expected a positive control rate (Hz), got {control_hz}")
        self.scene = scene
        self.model = model if model is not None else load_model(scene)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.control_dt = 1.0 / control_hz
        self.n_substeps = max(1, int(round(self.control_dt / m.opt.timestep)))  # typical, per tick
        hand = joint_addresses(m, SPEC.joint_names)
        self._qadr, self._vadr = hand.qpos, hand.dof
        self._act = np.array([m.actuator(n).id for n in SPEC.joint_names])
        self.has_arm = has_joints(m, ARM_JOINT_NAMES)
        if self.has_arm:
            arm = joint_addresses(m, ARM_JOINT_NAMES)
            self._arm_qadr, self._arm_vadr = arm.qpos, arm.dof
            self._arm_act = np.array([m.actuator(n).id for n in ARM_JOINT_NAMES])
        self._imu = {
            name: (
                m.sensor(f"imu_{name}_quat").adr[0],
                m.sensor(f"imu_{name}_gyro").adr[0],
                m.sensor(f"imu_{name}_acc").adr[0],
            )
            for name in IMU_SITES
        }
        self._weld = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, FLANGE_WELD)
        self._embodiment = SCENE_EMBODIMENT[scene]
        self.reset()

    @property
    def embodiment(self) -> str:
        """The embodiment the robot is in now ("hand" or "humanoid")."""
        return self._embodiment

    def _set_embodiment(self, embodiment: str) -> None:
        self._embodiment = embodiment

    def reset(self, embodiment: str | None = None) -> RobotState:
        """Reset the scene to its ``home`` keyframe, then put Handroid at ``embodiment``'s
        default pose (instantly: this is a simulator reset, not a motion)."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        self._ticks = 0
        if embodiment is not None:
            pose = np.array(SPEC.default_pose(embodiment))
            self.data.qpos[self._qadr] = pose
            self.data.ctrl[self._act] = pose
            self._embodiment = embodiment
        else:
            self._embodiment = SCENE_EMBODIMENT[self.scene]
        mujoco.mj_forward(self.model, self.data)
        return self.read_state()

    def command(self, joint_targets: np.ndarray, arm_targets: np.ndarray | None = None) -> None:
        """Set the actuators' position targets: 27 joints (spec order, rad / m) and, with an arm,
        its 7 joints (rad); raises :class:`SpecError` for arm targets in a scene without one."""
        self.data.ctrl[self._act] = check_targets(joint_targets, len(SPEC.joints), "joint_targets")
        if arm_targets is not None:
            if not self.has_arm:
                raise SpecError(f"arm_targets: expected none for scene {self.scene!r}, which has no arm")
            self.data.ctrl[self._arm_act] = check_targets(arm_targets, len(ARM_JOINT_NAMES), "arm_targets")

    def step(self) -> RobotState:
        """Advance the physics to the next control tick (tick k at ``k * control_dt`` s) and
        return the state there."""
        self._ticks += 1
        steps = int(round((self._ticks * self.control_dt - self.data.time) / self.model.opt.timestep))
        mujoco.mj_step(self.model, self.data, nstep=max(1, steps))
        mujoco.mj_step1(self.model, self.data)
        return self.read_state()

    def read_state(self) -> RobotState:
        """The state at the current simulated time: joints (rad / m, rad/s / m/s, actuator forces
        N*m / N), the IMUs and, with an arm, its joints; copies, not views."""
        d = self.data
        imu = {
            name: ImuReading(
                quat=d.sensordata[q : q + 4].copy(),
                angular_velocity=d.sensordata[g : g + 3].copy(),
                linear_acceleration=d.sensordata[a : a + 3].copy(),
            )
            for name, (q, g, a) in self._imu.items()
        }
        arm = (None, None, None)
        if self.has_arm:
            arm = (
                d.qpos[self._arm_qadr].copy(),
                d.qvel[self._arm_vadr].copy(),
                d.actuator_force[self._arm_act].copy(),
            )
        return RobotState(
            time=float(d.time),
            embodiment=self._embodiment,
            position=d.qpos[self._qadr].copy(),
            velocity=d.qvel[self._vadr].copy(),
            effort=d.actuator_force[self._act].copy(),
            imu=imu,
            arm_position=arm[0],
            arm_velocity=arm[1],
            arm_effort=arm[2],
        )

    # --- simulation-only ---------------------------------------------------------------

    @property
    def flange_attached(self) -> bool:
        """Whether the electromagnetic flange holds Handroid (``hand_on_arm`` only: in
        ``long_horizon`` the magnet is :attr:`envs.long_horizon_sim.LongHorizonSim.magnet`)."""
        return self._weld >= 0 and bool(self.data.eq_active[self._weld])

    def set_flange(self, attached: bool) -> None:
        """Energise (``True``) or release (``False``) the electromagnetic flange."""
        if self._weld < 0:
            raise SpecError(
                f"set_flange: expected a scene with the flange weld (hand_on_arm; long_horizon's magnet is "
                f"LongHorizonSim.magnet), got {self.scene!r}"
            )
        self.data.eq_active[self._weld] = int(attached)
