"""Handroid's body tree as MuJoCo model elements, built from the robot spec.

Geometry is approximate (boxes and capsules sized like the real modules), masses add up to
the spec's 2.05 kg, and every joint's name, axis, range, armature and friction come from
``handroid_data.spec``. Frames follow the spec's torso frame: x out of the front (palm
normal), y to the left, z up (towards the head), origin at the torso centre.

Collision classes keep contacts cheap: every robot geom touches the environment; among
themselves only the distal links (finger tips / feet, hands, head) and the torso collide.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from envs.actuator import add_servo
from handroid_data.spec import SPEC, JointType, RobotSpec

TORSO = "handroid_torso"
"""Name of Handroid's root body (module VI)."""

# contype / conaffinity bits
ENV_BIT = 1  # floor, table, objects
ROBOT_BIT = 2  # every robot geom
DISTAL_BIT = 4  # robot geoms that may touch other robot geoms

# Torso (module VI) half sizes, m.
TORSO_HALF = (0.022, 0.040, 0.045)
SHOULDER_Z = TORSO_HALF[2] - 0.012  # arm module base height in humanoid position
HIP_Y = 0.022  # lateral offset of each leg from the centre line

IMU_SITES = {"torso": "imu_torso", "m3_tip": "imu_m3_tip", "m4_tip": "imu_m4_tip"}
"""IMU name -> site name: the mainboard IMU and the two fingertip IMUs that act as feet."""

TIP_SITES = {"I": "tip_m1", "II": "tip_m2", "III": "tip_m3", "IV": "tip_m4", "V": "tip_m5"}
"""Module -> site at the distal end of its digit: finger tip, head top, or (modules III and IV)
the centre of the foot sole, with the foot's frame (z along the leg, up when standing)."""
PLATE_SITE = "flange_plate"
"""Site of the magnetic plate on the torso's back: origin on the back face, z into the torso
(the palm normal), x toward the torso's right (-y)."""
PLATE_QUAT = (0.5, -0.5, 0.5, -0.5)
"""Orientation (wxyz) of :data:`PLATE_SITE` in the torso frame."""
HIP_BODY = "m7_yaw_link"
"""The hip link (module VII): the anchor body of reference motions."""

_RGBA = {
    "I": (0.90, 0.55, 0.20, 1.0),
    "II": (0.25, 0.55, 0.90, 1.0),
    "III": (0.30, 0.75, 0.40, 1.0),
    "IV": (0.80, 0.35, 0.60, 1.0),
    "V": (0.55, 0.45, 0.90, 1.0),
    "VI": (0.35, 0.35, 0.38, 1.0),
    "VII": (0.60, 0.60, 0.62, 1.0),
}


@dataclass(frozen=True)
class _Link:
    """One body of a chain: the joint at its origin and a capsule or box hanging from it."""

    joint: str
    offset: tuple[float, float, float]  # from the parent body's origin, m
    axis: tuple[float, float, float]
    mass: float  # kg
    length: float  # m, along the chain direction (the geom spans 0 .. length)
    radius: float  # m, capsule radius, or box half width
    box: tuple[float, float, float] | None = None  # box half sizes instead of a capsule
    box_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distal: bool = False


def _add_geom(body: mujoco.MjsBody, link: _Link, direction: float, rgba, name: str) -> None:
    bits_type = ROBOT_BIT | (DISTAL_BIT if link.distal else 0)
    bits_aff = ENV_BIT | (DISTAL_BIT if link.distal else 0)
    common = dict(name=name, mass=link.mass, rgba=rgba, contype=bits_type, conaffinity=bits_aff)
    if link.box is not None:
        centre = np.array(link.box_offset) + np.array([0.0, 0.0, direction * link.box[2]])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(link.box), pos=centre.tolist(), **common)
    else:
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0.0, 0.0, 0.0, 0.0, 0.0, direction * link.length],
            size=[link.radius, 0.0, 0.0],
            **common,
        )


def _add_joint(body: mujoco.MjsBody, spec: RobotSpec, name: str, axis) -> None:
    j = spec.joint(name)
    d = j.drive
    body.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_SLIDE if j.type is JointType.PRISMATIC else mujoco.mjtJoint.mjJNT_HINGE,
        axis=list(axis),
        range=[j.lower, j.upper],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        armature=d.armature,
        damping=0.0,
    )


def _add_chain(
    parent: mujoco.MjsBody, spec: RobotSpec, module: str, links: list[_Link], direction: float, tip_site: str
) -> mujoco.MjsBody:
    body = parent
    for k, link in enumerate(links):
        body = body.add_body(name=f"{link.joint}_link", pos=list(link.offset))
        _add_joint(body, spec, link.joint, link.axis)
        _add_geom(body, link, direction, _RGBA[module], f"{link.joint}_geom")
        if k == len(links) - 1:
            # The tip site sits at the centre of the distal face (the sole, for a foot).
            if link.box is not None:
                tip = np.array(link.box_offset) + np.array([0.0, 0.0, direction * 2 * link.box[2]])
            else:
                tip = np.array([0.0, 0.0, direction * link.length])
            body.add_site(name=tip_site, pos=tip.tolist(), size=[0.004, 0, 0])
    return body


_FLEX_DOWN = (0.0, -1.0, 0.0)  # limbs pointing -z flex about -y: positive = toward +x
_FLEX_UP = (0.0, 1.0, 0.0)  # the head points +z and flexes about +y
_ROLL = (1.0, 0.0, 0.0)
_YAW = (0.0, 0.0, 1.0)


def _head_links() -> list[_Link]:
    return [
        _Link("m1_abd", (0, 0, TORSO_HALF[2]), _ROLL, 0.025, 0.010, 0.010),
        _Link("m1_flex1", (0, 0, 0.010), _FLEX_UP, 0.025, 0.010, 0.010),
        _Link("m1_flex2", (0, 0, 0.010), _FLEX_UP, 0.025, 0.010, 0.010),
        _Link("m1_flex3", (0, 0, 0.010), _FLEX_UP, 0.045, 0.026, 0.0, box=(0.016, 0.017, 0.013), distal=True),
    ]


def _arm_links(m: str, side: float) -> list[_Link]:
    return [
        _Link(f"{m}_abd", (0, side * 0.012, 0), _ROLL, 0.030, 0.012, 0.011),
        _Link(f"{m}_flex1", (0, 0, -0.012), _FLEX_DOWN, 0.040, 0.045, 0.010),
        _Link(f"{m}_flex2", (0, 0, -0.045), _FLEX_DOWN, 0.035, 0.040, 0.009),
        _Link(f"{m}_flex3", (0, 0, -0.040), _FLEX_DOWN, 0.025, 0.028, 0.009, distal=True),
    ]


def _leg_links(m: str) -> list[_Link]:
    foot = (0.024, 0.014, 0.0045)
    return [
        _Link(f"{m}_abd", (0, 0, 0), _ROLL, 0.070, 0.020, 0.012),
        _Link(f"{m}_flex1", (0, 0, -0.020), _FLEX_DOWN, 0.100, 0.020, 0.013),
        _Link(f"{m}_twist", (0, 0, -0.020), _YAW, 0.090, 0.040, 0.012),
        _Link(f"{m}_flex2", (0, 0, -0.040), _FLEX_DOWN, 0.080, 0.055, 0.011),
        _Link(f"{m}_flex3", (0, 0, -0.055), _FLEX_DOWN, 0.090, 0.012, 0.012),
        _Link(
            f"{m}_roll",
            (0, 0, -0.012),
            _ROLL,
            0.055,
            0.019,
            0.0,
            box=foot,
            box_offset=(0.006, 0, -0.010),
            distal=True,
        ),
    ]


def add_handroid(
    model: mujoco.MjSpec,
    parent: mujoco.MjsBody,
    pos=(0.0, 0.0, 0.0),
    quat=(1.0, 0.0, 0.0, 0.0),
    free: bool = True,
    spec: RobotSpec = SPEC,
) -> mujoco.MjsBody:
    """Add Handroid under ``parent`` and return its torso body.

    ``pos``/``quat`` (wxyz) place the torso frame in the parent frame. With ``free`` the
    torso gets a free joint named ``handroid_root`` (humanoid on the floor, or a hand held
    by the arm through a weld); without it the torso is rigidly fixed (a rooted hand).
    """
    torso = parent.add_body(name=TORSO, pos=list(pos), quat=list(quat))
    if free:
        torso.add_freejoint(name="handroid_root")
    torso.add_geom(
        name="torso_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(TORSO_HALF),
        mass=0.60,
        rgba=_RGBA["VI"],
        contype=ROBOT_BIT,
        conaffinity=ENV_BIT | DISTAL_BIT,
    )
    torso.add_site(name=IMU_SITES["torso"], pos=[0, 0, 0], size=[0.005, 0, 0])
    torso.add_site(name=PLATE_SITE, pos=[-TORSO_HALF[0], 0, 0], quat=list(PLATE_QUAT), size=[0.004, 0, 0])

    _add_chain(torso, spec, "I", _head_links(), +1.0, TIP_SITES["I"])

    for m, module, side in (("m2", "II", 1.0), ("m5", "V", -1.0)):
        slide = f"m6_slide_{module.lower()}"
        carriage = torso.add_body(
            name=f"{slide}_carriage", pos=[0, side * (TORSO_HALF[1] + 0.006), SHOULDER_Z]
        )
        _add_joint(carriage, spec, slide, (0.0, 0.0, -1.0))
        carriage.add_geom(
            name=f"{slide}_geom",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.012, 0.006, 0.010],
            mass=0.020,
            rgba=_RGBA["VI"],
            contype=ROBOT_BIT,
            conaffinity=ENV_BIT,
        )
        _add_chain(carriage, spec, module, _arm_links(m, side), -1.0, TIP_SITES[module])

    pelvis = torso.add_body(name="m7_yaw_link", pos=[0, 0, -TORSO_HALF[2]])
    _add_joint(pelvis, spec, "m7_yaw", _YAW)
    pelvis.add_geom(
        name="m7_yaw_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.018, 0.035, 0.008],
        pos=[0, 0, -0.010],
        mass=0.060,
        rgba=_RGBA["VII"],
        contype=ROBOT_BIT,
        conaffinity=ENV_BIT,
    )
    for m, module, side in (("m3", "III", 1.0), ("m4", "IV", -1.0)):
        links = _leg_links(m)
        links[0] = _Link(**{**vars(links[0]), "offset": (0.0, side * HIP_Y, -0.020)})
        foot = _add_chain(pelvis, spec, module, links, -1.0, TIP_SITES[module])
        foot.add_site(name=IMU_SITES[f"{m}_tip"], pos=[0.0, 0.0, -0.010], size=[0.004, 0, 0])
    return torso


def add_handroid_sensors(model: mujoco.MjSpec) -> None:
    """IMU sensors (orientation, gyro, accelerometer) at each IMU site, named ``imu_<name>_<kind>``."""
    for name, site in IMU_SITES.items():
        model.add_sensor(
            name=f"imu_{name}_quat",
            type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=site,
        )
        model.add_sensor(
            name=f"imu_{name}_gyro",
            type=mujoco.mjtSensor.mjSENS_GYRO,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=site,
        )
        model.add_sensor(
            name=f"imu_{name}_acc",
            type=mujoco.mjtSensor.mjSENS_ACCELEROMETER,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=site,
        )


def add_handroid_actuators(model: mujoco.MjSpec, spec: RobotSpec = SPEC) -> None:
    """One servo per joint, in spec order; each takes the joint's position target as control."""
    for j in spec.joints:
        add_servo(model, j)
