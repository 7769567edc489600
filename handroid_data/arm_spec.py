"""The Franka Research 3 arm that carries Handroid in the hand embodiment.

Kinematics are Franka's published modified Denavit-Hartenberg parameters (Craig convention:
each frame i is ``Rot_x(alpha) Trans_x(a) Rot_z(q_i) Trans_z(d)`` from frame i-1), joint limits
are the FR3 position limits, in radians. The flange frame sits ``FLANGE_OFFSET`` along the z axis
of frame 7.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import pi


@dataclass(frozen=True)
class ArmJoint:
    """One FR3 joint: its DH parameters (Craig's modified convention) and limits.

    Args:
        name: the joint's name in the MuJoCo model.
        a: DH link length along the previous frame's x, m.
        d: DH link offset along this joint's z, m.
        alpha: DH twist about the previous frame's x, rad.
        lower: lower position limit, rad.
        upper: upper position limit, rad.
        velocity_limit: largest speed, rad/s.
        torque_limit: largest torque, N*m.
    """

    name: str
    a: float  # m, DH link length (along the previous frame's x)
    d: float  # m, DH link offset (along this joint's z)
    alpha: float  # rad, DH twist (about the previous frame's x)
    lower: float  # rad
    upper: float  # rad
    velocity_limit: float  # rad/s
    torque_limit: float  # N*m


ARM_JOINTS: tuple[ArmJoint, ...] = (
    ArmJoint("fr3_joint1", 0.0, 0.333, 0.0, -2.7437, 2.7437, 2.62, 87.0),
    ArmJoint("fr3_joint2", 0.0, 0.0, -pi / 2, -1.7837, 1.7837, 2.62, 87.0),
    ArmJoint("fr3_joint3", 0.0, 0.316, pi / 2, -2.9007, 2.9007, 2.62, 87.0),
    ArmJoint("fr3_joint4", 0.0825, 0.0, pi / 2, -3.0421, -0.1518, 2.62, 87.0),
    ArmJoint("fr3_joint5", -0.0825, 0.384, -pi / 2, -2.8065, 2.8065, 5.26, 12.0),
    ArmJoint("fr3_joint6", 0.0, 0.0, pi / 2, 0.5445, 4.5169, 4.18, 12.0),
    ArmJoint("fr3_joint7", 0.088, 0.0, pi / 2, -3.0159, 3.0159, 5.26, 12.0),
)
ARM_JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in ARM_JOINTS)
FLANGE_OFFSET = 0.107
"""Distance from frame 7 to the flange face along z (m)."""
ARM_HOME: tuple[float, ...] = (0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398)
"""The 'ready' pose: flange pointing down in front of the base (rad)."""
