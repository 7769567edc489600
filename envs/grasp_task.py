"""The grasp task of the paper's learning experiment, shared by the gym env, the scripted
demonstrations and the evaluation harness.

Frames: the arm base frame is the world frame (origin at the arm base on the table top, z up).
An object rests at ``(x, y)`` with yaw ``yaw`` drawn from :data:`WORKSPACE`; success is the
object lifted at least ``LIFT_HEIGHT`` above its resting height and held there ``HOLD_SECONDS``.
Object poses come from seeds split by stage (collection, evaluation), so evaluation poses are
never the poses demonstrated.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import mujoco
import numpy as np

from envs.objects import OBJECTS, GraspObject, get_object
from envs.scenes import build_scene
from handroid_data.joint_addresses import joint_addresses
from handroid_data.spec import SPEC

LIFT_HEIGHT = 0.10  # m above the resting height
HOLD_SECONDS = 2.0  # s held at that height
N_POINTS = 512
WORKSPACE = {"x": (0.46, 0.54), "y": (-0.06, 0.06), "yaw": (-np.pi / 6, np.pi / 6)}
"""Object placement ranges: x, y (m, arm base frame) and yaw (rad)."""
STAGES = {"collect": 0, "eval": 1}


@dataclass(frozen=True)
class ObjectPlacement:
    """Where an object rests on the table at the start of a trial (arm base frame).

    Args:
        key: the object's key (:data:`envs.objects.OBJECTS`).
        x: position along the base x axis, m.
        y: position along the base y axis, m.
        yaw: rotation about the vertical axis, rad.
        cloud_seed: seed of the object's point-cloud sampling.
    """

    key: str
    x: float  # m
    y: float  # m
    yaw: float  # rad
    cloud_seed: int

    @property
    def quat(self) -> np.ndarray:
        """The resting orientation: yaw about the base z axis as a quaternion (wxyz)."""
        return np.array([np.cos(self.yaw / 2), 0.0, 0.0, np.sin(self.yaw / 2)])


def task_text(key: str) -> str:
    """The task instruction of a grasp episode with object ``key`` (recorded in its metadata)."""
    return f"grasp the {get_object(key).name.lower()} and lift it"


def placement(key: str, stage: str, seed: int, trial: int) -> ObjectPlacement:
    """The object pose of trial ``trial`` of ``stage`` ("collect" or "eval") under ``seed``.

    Seeds are ``SeedSequence([stage, seed, object index, trial])``: the stage term keeps the
    evaluation poses apart from every collection pose.
    """
    index = list(OBJECTS).index(get_object(key).key)
    rng = np.random.default_rng(np.random.SeedSequence([STAGES[stage], seed, index, trial]))
    x, y, yaw = (float(rng.uniform(*WORKSPACE[k])) for k in ("x", "y", "yaw"))
    return ObjectPlacement(key, x, y, yaw, int(rng.integers(2**31)))


@cache
def task_model(key: str) -> mujoco.MjModel:
    """The ``hand_on_arm`` scene with the object (compiled once per object)."""
    obj = get_object(key)
    return build_scene("hand_on_arm", lambda spec: obj.add_to(spec, pos=(0.5, 0.0, 0.0))).compile()


def place_object(model: mujoco.MjModel, data: mujoco.MjData, where: ObjectPlacement) -> None:
    """Put the object at rest at ``where`` (on the table, zero velocity)."""
    root = joint_addresses(model, ["object_root"])
    adr = int(root.qpos[0])
    data.qpos[adr : adr + 7] = [where.x, where.y, 0.0005, *where.quat]
    data.qvel[int(root.dof[0]) :][:6] = 0.0
    mujoco.mj_forward(model, data)


def object_pose(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Object position (m) and orientation (wxyz) in the base frame."""
    body = model.body("object").id
    return data.xpos[body].copy(), data.xquat[body].copy()


def flange_pose(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Flange position (m) and orientation (wxyz) in the base frame."""
    body = model.body("fr3_flange").id
    return data.xpos[body].copy(), data.xquat[body].copy()


class ObjectCloud:
    """The object's 512 surface points (object frame), moved by its pose into the base frame."""

    def __init__(self, obj: GraspObject, seed: int):
        self.points = obj.sample_points(N_POINTS, seed=seed).astype(np.float64)

    def at(self, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        """The 512 points (float32, (512, 3), m) in the base frame for the object at ``pos`` (m)
        with orientation ``quat`` (wxyz)."""
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        return (self.points @ rot.reshape(3, 3).T + pos).astype(np.float32)


class SuccessMonitor:
    """Success = the object's height above rest >= LIFT_HEIGHT continuously for HOLD_SECONDS."""

    def __init__(self, rest_z: float):
        self.rest_z = rest_z
        self._since: float | None = None
        self.success = False
        self.max_lift = 0.0

    def update(self, t: float, z: float) -> bool:
        """Record the object height ``z`` (m, base frame) at time ``t`` (s); returns whether the
        task has succeeded (it stays True once reached)."""
        lift = z - self.rest_z
        self.max_lift = max(self.max_lift, lift)
        if lift >= LIFT_HEIGHT:
            self._since = t if self._since is None else self._since
            self.success = self.success or t - self._since >= HOLD_SECONDS - 1e-9
        else:
            self._since = None
        return self.success


def power_grasp(
    leg_flex: tuple[float, float],
    arm_flex: tuple[float, float],
    thumb_flex: tuple[float, float, float],
    closure: float = 1.0,
) -> np.ndarray:
    """Handroid joint targets (27, spec order; rad, m for the slides) from the open hand
    (``closure`` 0: the hand default pose) to a power grasp (1): the two middle digits (the legs,
    modules III and IV) flexed by ``leg_flex`` at their first two joints, the outer two (the
    arms, II and V) by ``arm_flex``, the thumb (I) by ``thumb_flex`` (rad); every distal flexion
    follows its middle joint (x 0.8), as the retargeter couples them."""
    q = np.array(SPEC.default_pose("hand"))
    closed = {
        "m3_flex1": leg_flex[0], "m4_flex1": leg_flex[0], "m3_flex2": leg_flex[1], "m4_flex2": leg_flex[1],
        "m2_flex1": arm_flex[0], "m5_flex1": arm_flex[0], "m2_flex2": arm_flex[1], "m5_flex2": arm_flex[1],
        "m1_flex1": thumb_flex[0], "m1_flex2": thumb_flex[1], "m1_flex3": thumb_flex[2],
    }  # fmt: skip
    for name, value in closed.items():
        k = SPEC.index(name)
        q[k] += closure * (value - q[k])
    for digit in ("m2", "m3", "m4", "m5"):
        q[SPEC.index(f"{digit}_flex3")] = 0.8 * q[SPEC.index(f"{digit}_flex2")]
    return q
