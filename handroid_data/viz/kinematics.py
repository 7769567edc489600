"""Body poses of the robot over an episode, by MuJoCo forward kinematics of the recorded joints.

The scene follows the episode: embodiment ``humanoid`` -> ``humanoid``; ``hand`` with arm
joints -> ``hand_on_arm``; ``hand`` without -> ``hand_fixed``. Recorded joints are written to
the model's ``qpos`` by joint name (spec order -> ``jnt_qposadr``), everything else stays at the
scene's ``home`` keyframe. Handroid's torso hangs on a free joint (``handroid_root``) in two
scenes: on the arm it is placed at the flange pose times the fixed mount transform (the
relative pose of the model's ``flange_weld`` equality, what the weld holds it to); in the
humanoid, whose recordings carry no base pose, it stays at its home pose. Poses are in the
world frame (z up; on the arm, world = arm base = the recordings' ``base`` frame): positions m,
quaternions wxyz.

The models are the scene MJCF files that ``envs`` builds from the spec and ships in
``assets/mjcf`` (``envs.scenes.export_scenes``); they are read here with mujoco alone, so the
viewer needs nothing from ``envs`` (``docs/architecture.md`` §2).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import cache

import mujoco
import numpy as np

import assets
from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.joint_addresses import has_joints, joint_addresses, qpos_address
from handroid_data.rotations import quat_mul
from handroid_data.spec import JOINT_NAMES
from handroid_data.viz.episode import VizError

ROOT_JOINT = "handroid_root"
FLANGE_BODY = "fr3_flange"
MOUNT_WELD = "flange_weld"
"""The weld equality that holds the torso on the flange; its relative pose is the mount."""


def scene_for(embodiment: str, has_arm: bool) -> str:
    """The scene whose model matches an episode's embodiment and streams."""
    if embodiment == "humanoid":
        return "humanoid"
    if embodiment == "hand":
        return "hand_on_arm" if has_arm else "hand_fixed"
    raise VizError(f"embodiment: expected 'hand' or 'humanoid', got {embodiment!r}")


@cache
def _load_scene_file(scene: str) -> mujoco.MjModel:
    path = assets.path("mjcf", f"{scene}.xml")
    if not path.is_file():
        raise VizError(f"scene {scene!r}: expected its MJCF at {path}, not found")
    return mujoco.MjModel.from_xml_path(str(path))


def load_scene_model(scene: str) -> mujoco.MjModel:
    """A fresh model of ``scene`` ("humanoid", "hand_on_arm" or "hand_fixed"), read from the
    shipped MJCF once per process.

    Raises:
        VizError: no MJCF of that name in ``assets/mjcf``.
    """
    return copy.copy(_load_scene_file(scene))


@dataclass(frozen=True)
class BodyPoses:
    """World poses of every body at every frame: ``position (T, B, 3)`` m, ``quat_wxyz
    (T, B, 4)``; ``moving[b]`` is false for bodies welded to the world (never move)."""

    body_names: tuple[str, ...]
    position: np.ndarray
    quat_wxyz: np.ndarray
    moving: np.ndarray


class RobotKinematics:
    """Forward kinematics of one scene's model for recorded joint trajectories."""

    def __init__(self, scene: str, model: mujoco.MjModel | None = None) -> None:
        self.scene = scene
        self.model = model if model is not None else load_scene_model(scene)
        m = self.model
        self._home = m.key("home").qpos.copy() if m.nkey else m.qpos0.copy()
        self._hand_adr = joint_addresses(m, JOINT_NAMES).qpos
        self.has_arm = has_joints(m, ARM_JOINT_NAMES)
        self._arm_adr = joint_addresses(m, ARM_JOINT_NAMES).qpos if self.has_arm else None
        self._root_adr = qpos_address(m, ROOT_JOINT) if has_joints(m, [ROOT_JOINT]) else None
        self.body_names = tuple(m.body(b).name for b in range(m.nbody))

    def qpos(self, joints: np.ndarray, arm: np.ndarray | None = None) -> np.ndarray:
        """``(T, nq)`` from Handroid joints ``(T, 27)`` and arm joints ``(T, 7)`` (same frames),
        with the torso mounted on the flange when the scene has an arm."""
        joints = np.asarray(joints, np.float64)
        if joints.ndim != 2 or joints.shape[1] != len(JOINT_NAMES):
            raise VizError(f"joints: expected shape (T, {len(JOINT_NAMES)}), got {joints.shape}")
        q = np.tile(self._home, (len(joints), 1))
        q[:, self._hand_adr] = joints
        if self._arm_adr is not None:
            if arm is None or np.shape(arm) != (len(joints), len(ARM_JOINT_NAMES)):
                raise VizError(
                    f"{self.scene}: arm joints: expected shape ({len(joints)}, {len(ARM_JOINT_NAMES)}), "
                    f"got {None if arm is None else np.shape(arm)}"
                )
            q[:, self._arm_adr] = arm
            self._mount_torso(q)
        return q

    def _mount_torso(self, q: np.ndarray) -> None:
        """Set the free joint so the torso sits at flange pose * mount transform."""
        m, d = self.model, mujoco.MjData(self.model)
        # Weld data: anchor (3), relative position (3, m), relative quaternion (4, wxyz), torque scale.
        mount = m.eq_data[m.equality(MOUNT_WELD).id]
        mount_pos, mount_quat = mount[3:6].copy(), mount[6:10].copy()
        flange = m.body(FLANGE_BODY).id
        pos, rot = np.empty((len(q), 3)), np.empty((len(q), 3, 3))
        quat = np.empty((len(q), 4))
        for k in range(len(q)):
            d.qpos[:] = q[k]
            mujoco.mj_kinematics(m, d)
            pos[k], rot[k], quat[k] = d.xpos[flange], d.xmat[flange].reshape(3, 3), d.xquat[flange]
        assert self._root_adr is not None
        a = self._root_adr
        q[:, a : a + 3] = pos + rot @ mount_pos
        q[:, a + 3 : a + 7] = quat_mul(quat, mount_quat)

    def body_poses(self, joints: np.ndarray, arm: np.ndarray | None = None) -> BodyPoses:
        """World poses of all bodies for each frame of ``joints`` (and ``arm``)."""
        q = self.qpos(joints, arm)
        m, d = self.model, mujoco.MjData(self.model)
        pos = np.empty((len(q), m.nbody, 3))
        quat = np.empty((len(q), m.nbody, 4))
        for k in range(len(q)):
            d.qpos[:] = q[k]
            mujoco.mj_kinematics(m, d)
            pos[k], quat[k] = d.xpos, d.xquat
        moving = np.asarray(m.body_weldid) != 0
        return BodyPoses(self.body_names, pos, quat, moving)
