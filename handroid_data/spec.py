"""The Handroid robot specification: the single source of truth for joints, modules,
actuators and embodiments.

Every other module takes joint names, joint order, limits and default poses from here.

Frames and sign conventions (torso frame, humanoid orientation): x points out of the front
of the torso (the palm normal in the hand embodiment), y to the robot's left, z up.

* Limbs that hang down the torso (modules II-V) flex about -y, so a positive flexion moves
  the distal link toward +x (forward for a leg or arm, toward the palm for a finger).
* The head / thumb (module I) points up and flexes about +y: positive also curls forward.
* Abduction / roll joints turn about +x (a positive angle moves a downward-pointing
  limb toward +y); yaw and twist joints turn about the limb's long axis (+z).
* The two prismatic slides (joints 9 and 26) translate modules II and V along -z: position
  0 m is the humanoid (shoulder) position, ``SLIDE_TRAVEL`` the hand (finger) position.

Angles are in radians, prismatic positions in metres, torques in N*m, forces in N.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from enum import StrEnum
from functools import cached_property
from typing import Any

from handroid_data.errors import HandroidError

SPEC_VERSION = "1.0"
SLIDE_TRAVEL = 0.075
"""Travel of the two rack-and-pinion slides between humanoid and hand positions (m)."""


class SpecError(HandroidError):
    """Raised when a name or value does not agree with the robot spec."""


class JointType(StrEnum):
    """How a joint moves: revolute (position in rad) or prismatic (position in m)."""

    REVOLUTE = "revolute"
    PRISMATIC = "prismatic"


class EmbodimentName(StrEnum):
    """The robot's two embodiments: the hand and the humanoid."""

    HAND = "hand"
    HUMANOID = "humanoid"


@dataclass(frozen=True)
class ActuatorModel:
    """A Dynamixel servo as simulated: PD position control with a torque limit that falls
    linearly with speed (the DC-motor torque-speed line).

    ``peak_torque`` and ``velocity_limit`` are the effective values found by a public system
    identification of these servos; ``stall_torque`` and ``no_load_speed`` are the datasheet
    figures at 12 V, kept for reference. Gains are joint-side, for a revolute joint.
    Gearbox dry friction is not modelled: its ~0.005-0.01 N*m is below the other modelling
    errors and would add one solver constraint per joint (about 25 % of the step time).
    """

    name: str
    stall_torque: float  # N*m, datasheet at 12 V
    no_load_speed: float  # rad/s, datasheet at 12 V
    peak_torque: float  # N*m, effective (system identification)
    velocity_limit: float  # rad/s, effective: the torque limit reaches zero here
    kp: float  # N*m/rad, position gain of the simulated servo
    kd: float  # N*m*s/rad, velocity (damping) gain
    armature: float  # kg*m^2, rotor inertia reflected through the gearbox
    mass: float  # kg, one servo


def _rpm(value: float) -> float:
    return value * 2.0 * 3.141592653589793 / 60.0


ACTUATORS: dict[str, ActuatorModel] = {
    a.name: a
    for a in (
        ActuatorModel(
            name="XC330-T288-T",
            stall_torque=0.92,
            no_load_speed=_rpm(106.0),
            peak_torque=0.68,
            velocity_limit=6.5,
            kp=4.0,
            kd=0.10,
            armature=0.003,
            mass=0.0233,
        ),
        ActuatorModel(
            name="XM430-W210-T",
            stall_torque=3.0,
            no_load_speed=_rpm(77.0),
            peak_torque=1.94,
            velocity_limit=7.6,
            kp=12.0,
            kd=0.30,
            armature=0.008,
            mass=0.082,
        ),
        ActuatorModel(
            name="2XC430-W250-T",
            stall_torque=1.4,
            no_load_speed=_rpm(70.0),
            peak_torque=1.09,
            velocity_limit=6.8,
            kp=8.0,
            kd=0.20,
            armature=0.005,
            mass=0.0982 / 2.0,  # one of the two axes of the dual servo
        ),
    )
}

PINION_RADIUS = 0.008
"""Pitch radius of the slides' pinions (m): force = torque / r, speed = omega * r."""


@dataclass(frozen=True)
class Module:
    """One of the seven modules, with what it is in each embodiment."""

    numeral: str  # "I" .. "VII"
    hand_role: str
    humanoid_role: str

    @property
    def number(self) -> int:
        """The module's number, 1 for ``"I"`` to 7 for ``"VII"``."""
        return ("I", "II", "III", "IV", "V", "VI", "VII").index(self.numeral) + 1


MODULES: tuple[Module, ...] = (
    Module("I", "thumb", "head"),
    Module("II", "index finger", "left arm"),
    Module("III", "middle finger", "left leg"),
    Module("IV", "ring finger", "right leg"),
    Module("V", "little finger", "right arm"),
    Module("VI", "palm", "torso"),
    Module("VII", "palm base", "central hip"),
)


@dataclass(frozen=True)
class Drive:
    """The servo drive of one joint in joint units (N*m or N; rad or m)."""

    kp: float
    kd: float
    peak_effort: float
    velocity_limit: float
    armature: float


@dataclass(frozen=True)
class Joint:
    """One actuated joint. ``roles`` and ``default`` are keyed by embodiment name."""

    number: int
    name: str
    module: str  # Roman numeral of the module that holds the joint's servo
    type: JointType
    actuator: str
    lower: float
    upper: float
    roles: dict[str, str]
    default: dict[str, float]
    servo_id: int = 0  # Dynamixel ID on the bus (the joint number)
    servo_direction: int = 1  # +1: the servo's positive turn is the joint's positive direction

    @property
    def actuator_model(self) -> ActuatorModel:
        """The simulated servo model of the joint's actuator (:data:`ACTUATORS`)."""
        return ACTUATORS[self.actuator]

    @property
    def drive(self) -> Drive:
        """The drive in joint units; a slide's servo acts through its pinion."""
        a = self.actuator_model
        r = PINION_RADIUS if self.type is JointType.PRISMATIC else 1.0
        return Drive(
            kp=a.kp / r**2,
            kd=a.kd / r**2,
            peak_effort=a.peak_torque / r,
            velocity_limit=a.velocity_limit * r,
            armature=a.armature / r**2,
        )

    def to_dict(self) -> dict[str, Any]:
        """The joint as it appears in the spec JSON: limits (rad / m), defaults and roles per
        embodiment, servo ID and direction, and the drive in joint units."""
        d = self.drive
        return {
            "number": self.number,
            "name": self.name,
            "module": self.module,
            "type": str(self.type),
            "actuator": self.actuator,
            "lower": self.lower,
            "upper": self.upper,
            "default": dict(self.default),
            "role": dict(self.roles),
            "servo": {"id": self.servo_id, "direction": self.servo_direction},
            "drive": {
                "kp": d.kp,
                "kd": d.kd,
                "peak_effort": d.peak_effort,
                "velocity_limit": d.velocity_limit,
            },
        }


@dataclass(frozen=True)
class Embodiment:
    """Which joints a controller drives (``active``) and which it holds at their defaults."""

    name: str
    active: tuple[str, ...]
    held: tuple[str, ...]


@dataclass(frozen=True)
class RobotSpec:
    """The whole robot: joints in spec order, embodiments, modules and actuators.

    The one source the scenes, the backends, the recordings and the datasets are built from
    (:data:`SPEC`).

    Args:
        version: the spec version (``SPEC_VERSION``).
        joints: the 27 joints, in spec order (the order of every joint vector).
        embodiments: embodiment name -> which joints it drives and holds.
        modules: the robot's modules (digits / limbs).
        actuators: actuator model name -> its simulated servo model.
        total_mass: the robot's mass, kg.
        humanoid_height: the standing height at the humanoid default pose, m.
    """

    version: str
    joints: tuple[Joint, ...]
    embodiments: dict[str, Embodiment]
    modules: tuple[Module, ...] = MODULES
    actuators: dict[str, ActuatorModel] = field(default_factory=lambda: dict(ACTUATORS))
    total_mass: float = 2.05  # kg
    humanoid_height: float = 0.33  # m, standing at the humanoid default pose

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        """The 27 joint names in spec order."""
        return tuple(j.name for j in self.joints)

    @cached_property
    def _index(self) -> dict[str, int]:
        return {j.name: i for i, j in enumerate(self.joints)}

    def index(self, name: str) -> int:
        """Position of joint ``name`` in spec order (0-based)."""
        try:
            return self._index[name]
        except KeyError:
            raise SpecError(f"unknown joint {name!r}; expected one of {list(self.joint_names)}") from None

    def joint(self, name: str) -> Joint:
        """Joint ``name``; raises :class:`SpecError` for an unknown name."""
        return self.joints[self.index(name)]

    def embodiment(self, name: str) -> Embodiment:
        """Embodiment ``name`` ("hand" or "humanoid"); raises :class:`SpecError` for another name."""
        try:
            return self.embodiments[str(name)]
        except KeyError:
            raise SpecError(
                f"unknown embodiment {name!r}; expected one of {sorted(self.embodiments)}"
            ) from None

    def default_pose(self, embodiment: str) -> tuple[float, ...]:
        """Default joint positions of an embodiment, in spec order."""
        self.embodiment(embodiment)
        return tuple(j.default[str(embodiment)] for j in self.joints)

    def joints_of_module(self, numeral: str) -> tuple[Joint, ...]:
        """The joints whose servo sits in module ``numeral`` ("I" .. "VII"), spec order."""
        return tuple(j for j in self.joints if j.module == numeral)

    def check_joint_names(self, names: list[str] | tuple[str, ...], where: str) -> None:
        """Raise :class:`SpecError` naming ``where`` unless ``names`` equals the spec order."""
        if tuple(names) != self.joint_names:
            raise SpecError(
                f"{where}: joint names disagree with the spec; expected {len(self.joint_names)} names "
                f"{list(self.joint_names)}, got {len(names)} names {list(names)}"
            )

    def to_dict(self) -> dict[str, Any]:
        """The whole spec as a JSON-ready dict: version, mass (kg), height, slide travel and pinion
        radius (m), modules, actuators, embodiments and joints."""
        return {
            "version": self.version,
            "total_mass": self.total_mass,
            "humanoid_height": self.humanoid_height,
            "slide_travel": SLIDE_TRAVEL,
            "pinion_radius": PINION_RADIUS,
            "modules": [
                {"numeral": m.numeral, "hand": m.hand_role, "humanoid": m.humanoid_role} for m in self.modules
            ],
            "actuators": {k: vars(v).copy() for k, v in self.actuators.items()},
            "embodiments": {
                k: {"active": list(e.active), "held": list(e.held)} for k, e in self.embodiments.items()
            },
            "joints": [j.to_dict() for j in self.joints],
        }

    def to_json(self) -> str:
        """:meth:`to_dict` as indented JSON text."""
        return json.dumps(self.to_dict(), indent=2)


# --- the joint table -------------------------------------------------------------------

_XC, _XM, _2XC = "XC330-T288-T", "XM430-W210-T", "2XC430-W250-T"
_HAND, _HUM = EmbodimentName.HAND.value, EmbodimentName.HUMANOID.value


def _digit(
    first: int, module: str, finger: str, part: str, side: str, abd: tuple[float, float]
) -> list[Joint]:
    """Modules I, II and V: one abduction and three flexion joints (thumb/head, fingers/arms)."""
    head = module == "I"
    hand_roles = (
        ("thumb_abduction", "thumb_cmc_flexion", "thumb_mcp_flexion", "thumb_ip_flexion")
        if head
        else tuple(f"{finger}_{p}" for p in ("abduction", "mcp_flexion", "pip_flexion", "dip_flexion"))
    )
    hum_roles = (
        ("neck_roll", "neck_pitch_lower", "neck_pitch_upper", "head_pitch")
        if head
        else tuple(f"{side}_{p}" for p in ("shoulder_roll", "shoulder_pitch", "elbow_pitch", "wrist_pitch"))
    )
    flex = ((-0.8, 1.6),) * 3 if head else ((-2.6, 2.6), (-0.3, 2.2), (-1.6, 1.6))
    hand_default = (0.0, 0.15, 0.15, 0.1) if head else (0.0, 0.1, 0.1, 0.1)
    hum_default = (0.0, 0.0, 0.0, 0.0) if head else (0.0, 0.0, 0.3, 0.0)
    names = ("abd", "flex1", "flex2", "flex3")
    limits = (abd, *flex)
    prefix = f"m{('I', 'II', 'III', 'IV', 'V').index(module) + 1}"
    return [
        Joint(
            number=first + k,
            name=f"{prefix}_{names[k]}",
            module=module,
            type=JointType.REVOLUTE,
            actuator=_XC,
            lower=limits[k][0],
            upper=limits[k][1],
            roles={_HAND: hand_roles[k], _HUM: hum_roles[k]},
            default={_HAND: hand_default[k], _HUM: hum_default[k]},
        )
        for k in range(4)
    ]


def _leg(first: int, module: str, finger: str, side: str, abd: tuple[float, float]) -> list[Joint]:
    """Modules III and IV: six joints; as fingers, twist and roll are held."""
    prefix = f"m{('I', 'II', 'III', 'IV', 'V').index(module) + 1}"
    rows = (
        # name, actuator, limits, hand role, humanoid role, hand default, humanoid default
        ("abd", _2XC, abd, f"{finger}_abduction", f"{side}_hip_roll", 0.0, 0.0),
        ("flex1", _XM, (-1.5, 2.0), f"{finger}_mcp_flexion", f"{side}_hip_pitch", 0.1, 0.25),
        ("twist", _XC, (-0.8, 0.8), f"{finger}_twist", f"{side}_thigh_yaw", 0.0, 0.0),
        ("flex2", _2XC, (-2.3, 1.8), f"{finger}_pip_flexion", f"{side}_knee_pitch", 0.1, -0.5),
        ("flex3", _XM, (-1.4, 1.6), f"{finger}_dip_flexion", f"{side}_ankle_pitch", 0.1, 0.25),
        ("roll", _XC, (-0.6, 0.6), f"{finger}_tip_roll", f"{side}_ankle_roll", 0.0, 0.0),
    )
    return [
        Joint(
            number=first + k,
            name=f"{prefix}_{r[0]}",
            module=module,
            type=JointType.REVOLUTE,
            actuator=r[1],
            lower=r[2][0],
            upper=r[2][1],
            roles={_HAND: r[3], _HUM: r[4]},
            default={_HAND: r[5], _HUM: r[6]},
        )
        for k, r in enumerate(rows)
    ]


def _slide(number: int, of_module: str, hand_role: str, hum_role: str) -> Joint:
    return Joint(
        number=number,
        name=f"m6_slide_{of_module.lower()}",
        module="VI",
        type=JointType.PRISMATIC,
        actuator=_XC,
        lower=0.0,
        upper=SLIDE_TRAVEL,
        roles={_HAND: hand_role, _HUM: hum_role},
        default={_HAND: SLIDE_TRAVEL, _HUM: 0.0},
    )


def _servo_direction(joint: Joint) -> int:
    """Nominal mounting sign of a joint's servo (a calibration file may flip it).

    The right-side modules (IV, V) are the left ones (III, II) mirrored through the sagittal
    plane; a mirror keeps the sense of turns about y (the flexions) and reverses turns about x
    and z (abduction / roll, twist / yaw), so those servos turn against the joint.
    """
    about_x_or_z = joint.name.endswith(("_abd", "_twist", "_roll"))
    return -1 if joint.module in ("IV", "V") and about_x_or_z else 1


def _build() -> RobotSpec:
    joints = [
        *_digit(1, "I", "thumb", "head", "", (-0.9, 0.9)),
        *_digit(5, "II", "index", "arm", "left", (-0.5, 1.7)),
        _slide(9, "II", "index_slide", "left_arm_slide"),
        *_leg(10, "III", "middle", "left", (-0.5, 0.8)),
        *_leg(16, "IV", "ring", "right", (-0.8, 0.5)),
        *_digit(22, "V", "little", "arm", "right", (-1.7, 0.5)),
        _slide(26, "V", "little_slide", "right_arm_slide"),
        Joint(
            number=27,
            name="m7_yaw",
            module="VII",
            type=JointType.REVOLUTE,
            actuator=_XC,
            lower=-1.0,
            upper=1.0,
            roles={_HAND: "palm_yaw", _HUM: "hip_yaw"},
            default={_HAND: 0.0, _HUM: 0.0},
        ),
    ]
    assert [j.number for j in joints] == list(range(1, 28))
    joints = [replace(j, servo_id=j.number, servo_direction=_servo_direction(j)) for j in joints]
    names = [j.name for j in joints]
    hand_held = {"m6_slide_ii", "m6_slide_v", "m7_yaw", "m3_twist", "m3_roll", "m4_twist", "m4_roll"}
    hum_held = {"m6_slide_ii", "m6_slide_v"}
    embodiments = {
        _HAND: Embodiment(
            _HAND, tuple(n for n in names if n not in hand_held), tuple(n for n in names if n in hand_held)
        ),
        _HUM: Embodiment(
            _HUM, tuple(n for n in names if n not in hum_held), tuple(n for n in names if n in hum_held)
        ),
    }
    return RobotSpec(version=SPEC_VERSION, joints=tuple(joints), embodiments=embodiments)


SPEC: RobotSpec = _build()
"""The Handroid spec. Import this; do not build another."""

JOINT_NAMES: tuple[str, ...] = SPEC.joint_names
