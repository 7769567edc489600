"""The Franka Research 3 arm as MuJoCo model pieces, built with ``mujoco.MjSpec``.

Body frames follow Franka's modified Denavit-Hartenberg (Craig) parameters in
:mod:`handroid_data.arm_spec`: frame ``i`` is ``Rot_x(alpha) Trans_x(a) Rot_z(q_i) Trans_z(d)``
from frame ``i-1``. Because ``Rot_x`` commutes with ``Trans_x`` and ``Rot_z`` with ``Trans_z``,
the fixed part of each step is the body pose ``pos = (a, -d sin(alpha), d cos(alpha))``,
``quat = Rot_x(alpha)`` in the parent body, followed by a hinge about the body's z axis
through its origin. ``fr3_link0`` is the base frame (frame 0); ``fr3_flange`` sits
``FLANGE_OFFSET`` along frame 7's z axis with z pointing out of the flange face.

Gravity: the real FR3 compensates the gravity of its own links in firmware, and only the payload
(here, the hand) loads the joint controller. The model reproduces that with MuJoCo's
``gravcomp`` on the seven moving links, routed through the actuators (``actgravcomp``) so that
the joint torque limits (``actfrcrange``) bound gravity compensation plus PD torque together,
as on the real arm. Bodies welded to the flange are *not* compensated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from handroid_data.arm_spec import ARM_HOME, ARM_JOINT_NAMES, ARM_JOINTS, FLANGE_OFFSET
from handroid_data.errors import HandroidError, check_vector

BASE_BODY = "fr3_link0"
LINK_BODIES: tuple[str, ...] = tuple(f"fr3_link{i}" for i in range(1, 8))
FLANGE_BODY = "fr3_flange"
FLANGE_SITE = "fr3_flange"
HOME_KEY = "home"

ARMATURE = 0.1
"""Reflected rotor inertia per joint (kg m^2); it also bounds the smallest joint inertia that the
PD gains see, which keeps them stable at a 2 ms timestep."""
JOINT_DAMPING = 5.0
"""Viscous joint damping (N m s/rad): the gearbox and the real arm's low-level damping."""
KP: tuple[float, ...] = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
"""Position gains (N m/rad), joints 1..7."""
KV: tuple[float, ...] = (80.0, 80.0, 60.0, 60.0, 25.0, 25.0, 20.0)
"""Velocity gains (N m s/rad), joints 1..7; added to ``JOINT_DAMPING``."""


@dataclass(frozen=True)
class _Capsule:
    """A collision primitive in a link frame: a capsule or cylinder from ``p0`` to ``p1`` (m)."""

    p0: tuple[float, float, float]
    p1: tuple[float, float, float]
    radius: float  # m
    mass: float  # kg, this geom's share of the link mass
    cylinder: bool = False


# Approximations of the FR3 link shells, in each link's DH frame. Link masses are close to Franka's
# published FR3 inertial data (about 17.9 kg with the base, 15.5 kg moving), heavier near the base.
_LINK_GEOMS: tuple[tuple[_Capsule, ...], ...] = (
    # link0: the base with its cable box behind it.
    (
        _Capsule((0.0, 0.0, 0.0), (0.0, 0.0, 0.14), 0.06, 1.8, cylinder=True),
        _Capsule((-0.11, 0.0, 0.03), (-0.03, 0.0, 0.03), 0.05, 0.6),
    ),
    # link1: the vertical column up to the joint-2 housing.
    (
        _Capsule((0.0, 0.0, -0.19), (0.0, 0.0, -0.03), 0.06, 2.2),
        _Capsule((0.0, -0.06, 0.0), (0.0, 0.06, 0.0), 0.06, 0.73, cylinder=True),
    ),
    # link2: the joint-2 housing and the upper arm's lower half (along -y2).
    (
        _Capsule((0.0, 0.0, -0.06), (0.0, 0.0, 0.06), 0.06, 1.2, cylinder=True),
        _Capsule((0.0, -0.03, 0.0), (0.0, -0.2, 0.0), 0.06, 1.74),
    ),
    # link3: the upper arm's top half and the elbow housing around joint 4.
    (
        _Capsule((0.0, 0.0, -0.11), (0.0, 0.0, -0.01), 0.055, 1.5),
        _Capsule((0.0825, 0.05, 0.0), (0.0825, -0.05, 0.0), 0.055, 0.74, cylinder=True),
    ),
    # link4: the elbow and the rise toward the forearm axis (along +y4).
    (
        _Capsule((0.0, 0.0, -0.055), (0.0, 0.0, 0.055), 0.055, 1.2, cylinder=True),
        _Capsule((0.0, 0.03, 0.0), (-0.06, 0.13, 0.0), 0.055, 1.42),
    ),
    # link5: the forearm, from the elbow offset up to the wrist (along +z5).
    (_Capsule((0.03, 0.0, -0.27), (0.0, 0.0, -0.11), 0.05, 2.33),),
    # link6: the wrist housing and the offset toward joint 7 (along +x6).
    (
        _Capsule((0.0, 0.0, -0.05), (0.0, 0.0, 0.05), 0.05, 1.1, cylinder=True),
        _Capsule((0.03, 0.0, 0.0), (0.088, 0.0, 0.0), 0.05, 0.72),
    ),
    # link7: joint-7 housing down to the flange face (along +z7).
    (_Capsule((0.0, 0.0, 0.0), (0.0, 0.0, FLANGE_OFFSET), 0.045, 0.63, cylinder=True),),
)
LINK_MASSES: tuple[float, ...] = tuple(sum(g.mass for g in geoms) for geoms in _LINK_GEOMS)
"""Masses of fr3_link0 .. fr3_link7 (kg)."""


def dh_body_pose(a: float, d: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Pose of DH frame ``i`` in frame ``i-1`` at ``q_i = 0``: ``(pos (3,) m, quat (4,) wxyz)``."""
    pos = np.array([a, -d * math.sin(alpha), d * math.cos(alpha)])
    quat = np.array([math.cos(alpha / 2.0), math.sin(alpha / 2.0), 0.0, 0.0])
    return pos, quat


def _add_link_geoms(body: mujoco.MjsBody, link: int) -> None:
    for k, prim in enumerate(_LINK_GEOMS[link]):
        body.add_geom(
            name=f"fr3_link{link}_collision{k}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER if prim.cylinder else mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*prim.p0, *prim.p1],
            size=[prim.radius, 0.0, 0.0],
            mass=prim.mass,
            rgba=[0.92, 0.92, 0.92, 1.0] if link % 2 == 0 else [0.25, 0.25, 0.27, 1.0],
        )


class FrankaModelError(HandroidError):
    """A bad input to the FR3 model builders (a mount pose's shape, a spec without the arm)."""


def _check_vector(name: str, value: Sequence[float], size: int) -> np.ndarray:
    return check_vector(value, size, name, FrankaModelError)


def add_franka(
    spec: mujoco.MjSpec,
    parent: mujoco.MjsBody,
    pos: Sequence[float] = (0.0, 0.0, 0.0),
    quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    gravcomp: bool = True,
) -> mujoco.MjsBody:
    """Add the FR3 arm (base, 7 links, flange) under ``parent``; no actuators.

    Args:
        spec: The model being built. Its ``compiler.degree`` setting is honoured for the
            joint ranges.
        parent: Body the arm base (``fr3_link0``) is fixed to.
        pos: Base position in the parent frame (m).
        quat: Base orientation in the parent frame (wxyz).
        gravcomp: Compensate the gravity of the seven moving links, as the FR3 firmware does.

    Returns:
        The ``fr3_flange`` body (z out of the flange face), which carries the ``fr3_flange``
        site at its origin; weld or attach the end effector to it.
    """
    pos_array = _check_vector("pos", pos, 3)
    quat_array = _check_vector("quat", quat, 4)
    to_unit = math.degrees if spec.compiler.degree else float
    body = parent.add_body(name=BASE_BODY, pos=pos_array, quat=quat_array)
    _add_link_geoms(body, 0)
    for i, joint in enumerate(ARM_JOINTS, start=1):
        link_pos, link_quat = dh_body_pose(joint.a, joint.d, joint.alpha)
        body = body.add_body(name=LINK_BODIES[i - 1], pos=link_pos, quat=link_quat)
        body.gravcomp = 1.0 if gravcomp else 0.0
        body.add_joint(
            name=joint.name,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0.0, 0.0, 1.0],
            range=[to_unit(joint.lower), to_unit(joint.upper)],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            armature=ARMATURE,
            damping=JOINT_DAMPING,
            actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            actfrcrange=[-joint.torque_limit, joint.torque_limit],
            actgravcomp=True,
        )
        _add_link_geoms(body, i)
    # The base is welded to its parent, and MuJoCo does not filter contacts between a body welded
    # to the world and its children, so the overlapping shells at joint 1 are excluded here.
    spec.add_exclude(bodyname1=BASE_BODY, bodyname2=LINK_BODIES[0])
    flange = body.add_body(name=FLANGE_BODY, pos=[0.0, 0.0, FLANGE_OFFSET])
    flange.add_site(name=FLANGE_SITE, size=[0.01, 0.0, 0.0], rgba=[1.0, 0.3, 0.1, 1.0])
    return flange


def add_franka_actuators(spec: mujoco.MjSpec) -> None:
    """Add 7 joint-space PD position actuators, named like the joints, in joint order.

    Torque on joint ``i`` is ``KP[i] (ctrl - q) - KV[i] qdot`` (N m), clipped to the FR3 torque
    limit; ``ctrl`` (rad) is limited to the joint range. ``add_franka`` must have been called on
    ``spec`` first.
    """
    names = {j.name for j in spec.joints}
    missing = [name for name in ARM_JOINT_NAMES if name not in names]
    if missing:
        raise FrankaModelError(
            f"spec: no joints {missing}; expected add_franka(spec, ...) called before add_franka_actuators"
        )
    for joint, kp, kv in zip(ARM_JOINTS, KP, KV, strict=True):
        actuator = spec.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=kp, kv=kv)
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrlrange = [joint.lower, joint.upper]
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-joint.torque_limit, joint.torque_limit]


def arm_spec() -> mujoco.MjSpec:
    """The FR3 alone, base at the world origin, with the keyframe ``home`` = ``ARM_HOME``."""
    spec = mujoco.MjSpec()
    spec.modelname = "fr3"
    spec.compiler.degree = False
    add_franka(spec, spec.worldbody)
    spec.add_key(name=HOME_KEY, qpos=list(ARM_HOME))
    return spec


def arm_model() -> mujoco.MjModel:
    """Compiled FR3 without actuators (for kinematics and IK); see :func:`arm_spec`."""
    return arm_spec().compile()
