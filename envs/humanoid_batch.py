"""N humanoid simulations stepped together on MuJoCo's thread pool (``mujoco.batch.Batch``).

The model is the ``humanoid`` scene of :func:`envs.scenes.load_model` (same bodies, geoms,
servos, time step and solver) plus sensors that change no physics: robot-robot contacts
(self-collision), each foot's contact with the floor (count and net force) and the robot's
centre-of-mass velocity. One control period runs
``mj_step`` ``substeps`` times inside C threads (no Python per physics step, no Python loop
over simulations) and then computes the position and velocity stages, so every bound array
(body poses, velocities, sensors) describes the state at the end of the period, as
:class:`envs.sim_robot.SimRobot` reports it.

Arrays are (N, ...) numpy views; joints in spec order; world frame (z up); quaternions wxyz.

Servo randomisation (per simulation, through ``Batch.expand``): the PD gains ``kp`` and ``kd``
scale together (``actuator_gainprm`` columns 4 and 6 of MuJoCo's ``dcmotor``), and the torque
limit scales both the saturation (``actuator_forcerange``) and the stall torque of the
torque-speed line (the winding resistance, column 0, scales inversely), so the whole line
through the peak torque and the velocity limit scales.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco.batch import Batch

from envs.handroid_body import TORSO
from envs.scenes import scene_path
from handroid_data.joint_addresses import joint_addresses
from handroid_data.reference_motion import robot_root_joint
from handroid_data.spec import SPEC, SpecError

OBSERVED = np.array([SPEC.index(n) for n in SPEC.embodiment("humanoid").active])
"""Spec indices of the humanoid's 25 active joints (what an actor sees of the joints)."""

# Column indices of MuJoCo's dcmotor actuator_gainprm: resistance (ohm), kp, kd.
_GAIN_R, _GAIN_KP, _GAIN_KD = 0, 4, 6


FEET: tuple[str, str] = ("m3_roll_link", "m4_roll_link")
"""Left and right foot bodies (the distal links of modules III and IV)."""


def training_model() -> mujoco.MjModel:
    """The humanoid scene with sensors added, physics unchanged: ``self_contact`` (1 when two
    robot geoms touch, else 0), ``left_foot`` / ``right_foot`` (the number of the foot's
    contacts with the floor and their net force on the foot, world frame, N) and ``com_vel``
    (the robot's centre-of-mass velocity, world frame, m/s)."""
    spec = mujoco.MjSpec.from_file(str(scene_path("humanoid")))
    # intprm: data = found (1), reduce = none-but-count (1), num = 1 contact reported
    spec.add_sensor(
        name="self_contact",
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_XBODY,
        objname=TORSO,
        reftype=mujoco.mjtObj.mjOBJ_XBODY,
        refname=TORSO,
        intprm=[1, 1, 1],
    )
    for side, body in zip(("left_foot", "right_foot"), FEET, strict=True):
        # intprm: data = found + force (1 | 2), reduce = net force (3), one result
        spec.add_sensor(
            name=side,
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_XBODY,
            objname=body,
            reftype=mujoco.mjtObj.mjOBJ_GEOM,
            refname="floor",
            intprm=[3, 3, 1],
        )
    spec.add_sensor(
        name="com_vel",
        type=mujoco.mjtSensor.mjSENS_SUBTREELINVEL,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        objname=TORSO,
    )
    return spec.compile()


class HumanoidBatch:
    """``num_envs`` humanoids under the servo model, advanced one control period at a time.

    Args:
        num_envs: Number of simulations N.
        control_dt: Control period, s (a multiple of the model's 2 ms physics step).
        nthread: Threads of the batch (0: every CPU).
        body_names: Bodies whose poses and velocities are read (default: none).
        timestep: Physics step, s (default: the scene's 2 ms, as on ``SimRobot``).
    """

    def __init__(
        self,
        num_envs: int,
        control_dt: float = 0.02,
        nthread: int = 0,
        body_names: tuple[str, ...] = (),
        timestep: float | None = None,
    ) -> None:
        self.model = m = training_model()
        if timestep is not None:
            m.opt.timestep = timestep
        self.num_envs = num_envs
        self.substeps = int(round(control_dt / m.opt.timestep))
        if self.substeps < 1 or abs(self.substeps * m.opt.timestep - control_dt) > 1e-9:
            raise SpecError(
                f"HumanoidBatch: control_dt: expected a multiple of the {m.opt.timestep} s physics step, "
                f"got {control_dt}"
            )
        self.control_dt = control_dt
        self.batch = Batch(m, nsim=num_envs, nthread=nthread)
        joints = joint_addresses(m, SPEC.joint_names)
        self.qadr, self.vadr = joints.qpos, joints.dof
        if [m.actuator(n).id for n in SPEC.joint_names] != list(range(m.nu)):
            raise SpecError("HumanoidBatch: expected the scene's actuators to be the 27 servos in spec order")
        free = robot_root_joint(m)
        self.root_qadr = int(m.jnt_qposadr[free])
        self.root_vadr = int(m.jnt_dofadr[free])
        self.root_body = int(m.jnt_bodyid[free])
        self.body_ids = np.array([m.body(n).id for n in body_names], dtype=int)
        adr = {m.sensor(i).name: int(m.sensor_adr[i]) for i in range(m.nsensor)}
        self._imu_quat = adr["imu_torso_quat"]
        self._imu_gyro = adr["imu_torso_gyro"]
        self._self_contact = adr["self_contact"]
        self._feet = np.array([adr["left_foot"], adr["right_foot"]])
        self._com_vel = adr["com_vel"]
        b = self.batch
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.xpos, self.xquat = b.bind("xpos"), b.bind("xquat")
        self.cvel, self.subtree_com = b.bind("cvel"), b.bind("subtree_com")
        self.sensordata = b.bind("sensordata")
        self._nominal = nominal_physics(m)
        self._floor = m.geom("floor").id
        self.reset_to_keyframe()

    # --- state -------------------------------------------------------------------------

    def reset_to_keyframe(self, ids: np.ndarray | None = None) -> None:
        """Put simulations ``ids`` (default all) at the scene's ``home`` keyframe."""
        self.batch.reset(ids, keyframe=self.model.key("home").id)

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, targets: np.ndarray) -> None:
        """Set positions (n, nq), velocities (n, nv) and servo targets (n, 27) of ``ids``."""
        ids = np.asarray(ids)
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.ctrl[ids] = targets
        self.batch.forward(ids, stage=mujoco.mjtStage.mjSTAGE_VEL.value)

    def step(self, previous: np.ndarray, targets: np.ndarray, latency: np.ndarray | None = None) -> None:
        """Advance every simulation by one control period.

        Args:
            previous: (N, 27) the targets of the last period, held during the latency.
            targets: (N, 27) the new joint position targets (rad / m).
            latency: (N,) int, physics steps (2 ms) before each simulation's new targets
                reach its servos; ``None`` = no latency.
        """
        vel = mujoco.mjtStage.mjSTAGE_VEL.value
        if latency is None or not np.any(latency):
            self.ctrl[:] = targets
            self.batch.step(nstep=self.substeps, stage=vel)
            return
        # One batched call per distinct latency: the new targets reach each robot's servos at
        # its edge; only the last call computes the stages the observations read.
        latency = np.minimum(latency, self.substeps)
        self.ctrl[:] = np.where((latency == 0)[:, None], targets, previous)
        edges = [int(e) for e in np.unique(latency[latency > 0])]
        if edges[-1] < self.substeps:
            edges.append(self.substeps)
        done = 0
        for edge in edges:
            last = edge == self.substeps
            self.batch.step(nstep=edge - done, stage=vel if last else mujoco.mjtStage.mjSTAGE_NONE.value)
            done = edge
            arrived = latency == edge
            self.ctrl[arrived] = targets[arrived]

    @property
    def joint_pos(self) -> np.ndarray:
        """(N, 27) joint positions, rad / m."""
        return self.qpos[:, self.qadr]

    @property
    def joint_vel(self) -> np.ndarray:
        """(N, 27) joint velocities, rad/s / m/s."""
        return self.qvel[:, self.vadr]

    @property
    def imu_quat(self) -> np.ndarray:
        """(N, 4) torso IMU orientation, sensor to world, wxyz."""
        return self.sensordata[:, self._imu_quat : self._imu_quat + 4]

    @property
    def imu_gyro(self) -> np.ndarray:
        """(N, 3) torso IMU angular velocity in the sensor frame, rad/s."""
        return self.sensordata[:, self._imu_gyro : self._imu_gyro + 3]

    @property
    def self_contact(self) -> np.ndarray:
        """(N,) 1.0 where two robot geoms touch."""
        return self.sensordata[:, self._self_contact]

    @property
    def foot_contacts(self) -> np.ndarray:
        """(N, 2) number of floor contacts of the left / right foot."""
        return self.sensordata[:, self._feet]

    @property
    def foot_forces(self) -> np.ndarray:
        """(N, 2, 3) net contact force of the floor on the left / right foot, world frame, N
        (MuJoCo's contact sensor: the force on the reference object, hence the sign flip)."""
        return -self.sensordata[:, self._feet[:, None] + np.arange(1, 4)]

    @property
    def com_velocity(self) -> np.ndarray:
        """(N, 3) the robot's centre-of-mass velocity, world frame, m/s."""
        return self.sensordata[:, self._com_vel : self._com_vel + 3]

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, B, 3) m and orientations (N, B, 4) of the bodies named at construction."""
        return self.xpos[:, self.body_ids], self.xquat[:, self.body_ids]

    def body_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """World-frame linear velocity of each body's origin (N, B, 3) m/s and its angular
        velocity (N, B, 3) rad/s, from MuJoCo's ``cvel`` (spatial velocity about the subtree
        centre of mass of the robot's root body)."""
        cvel = self.cvel[:, self.body_ids]
        ang, lin = cvel[..., :3], cvel[..., 3:]
        arm = self.xpos[:, self.body_ids] - self.subtree_com[:, self.root_body][:, None, :]
        return lin + np.cross(ang, arm), ang

    # --- randomisation -----------------------------------------------------------------

    def set_physics(
        self,
        ids: np.ndarray,
        friction: np.ndarray,
        mass_scale: np.ndarray,
        gain_scale: np.ndarray,
        torque_scale: np.ndarray,
    ) -> None:
        """Per-simulation physics of ``ids`` (n,), see :func:`scaled_physics`: floor sliding
        friction (n,), link mass scales (n, nbody), servo gain and torque-limit scales (n, 27)."""
        ids = np.asarray(ids)
        fields = scaled_physics(self._nominal, self._floor, friction, mass_scale, gain_scale, torque_scale)
        for name, value in fields.items():
            self.batch.expand(name)[ids] = value
        self.batch.set_const(ids)


def nominal_physics(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """The model fields :func:`scaled_physics` scales, copied from ``model``."""
    names = ("actuator_gainprm", "actuator_forcerange", "body_mass", "body_inertia", "geom_friction")
    return {n: getattr(model, n).copy() for n in names}


def scaled_physics(
    nominal: dict[str, np.ndarray],
    floor: int,
    friction: np.ndarray,
    mass_scale: np.ndarray,
    gain_scale: np.ndarray,
    torque_scale: np.ndarray,
) -> dict[str, np.ndarray]:
    """Model fields (leading axis n) for n draws of randomised physics (module docstring).

    Args:
        nominal: :func:`nominal_physics` of the model.
        floor: Geom id of the floor, whose sliding friction becomes ``friction``.
        friction: (n,) sliding friction coefficient of the floor in each draw (unitless).
        mass_scale: (n, nbody) factors on every body's mass and inertia.
        gain_scale: (n, 27) factors on each servo's kp and kd.
        torque_scale: (n, 27) factors on each servo's peak torque and stall torque.
    """
    n = len(friction)
    stack = {k: np.broadcast_to(v, (n, *v.shape)).copy() for k, v in nominal.items()}
    stack["geom_friction"][:, floor, 0] = friction
    stack["body_mass"] *= mass_scale
    stack["body_inertia"] *= mass_scale[..., None]
    g = stack["actuator_gainprm"]
    g[..., _GAIN_KP] *= gain_scale
    g[..., _GAIN_KD] *= gain_scale
    g[..., _GAIN_R] /= torque_scale
    stack["actuator_forcerange"] *= torque_scale[..., None]
    return stack
