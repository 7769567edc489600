"""Entity paths and joint groups of an episode in Rerun (shared by the logger and the blueprint).

Under an optional ``prefix`` (``episodes/<name>/`` when several episodes share a recording):

* ``world``: 3-D scene, z up (base frame). ``world/robot/<body>``: each MuJoCo body's mesh
  (static) and pose (per frame); ``world/ground``: the world body's geoms (floor).
* ``world/object/points``, ``world/object/pose``, ``world/ee/pose``, ``world/ee/target``.
* ``world/operator``: operator's world frame (placed beside the robot); ``.../wrist``: wrist
  pose, with ``.../wrist/keypoints`` and ``.../wrist/skeleton``.
* ``joints/<group>/<joint>/measured`` and ``/command``: ``<group>`` is the module numeral
  (``I`` .. ``VII``) or ``arm``; series names carry the joint's role in the embodiment.
* ``events``: text log of episode events and the success label.
"""

from __future__ import annotations

from dataclasses import dataclass

from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.spec import SPEC

WORLD = "world"
ROBOT = "world/robot"
GROUND = "world/ground"
OBJECT_POINTS = "world/object/points"
OBJECT_POSE = "world/object/pose"
EE_POSE = "world/ee/pose"
EE_TARGET = "world/ee/target"
OPERATOR = "world/operator"
OPERATOR_WRIST = "world/operator/wrist"
OPERATOR_KEYPOINTS = "world/operator/wrist/keypoints"
OPERATOR_SKELETON = "world/operator/wrist/skeleton"
JOINTS = "joints"
EVENTS = "events"
ARM_GROUP = "arm"
TIME = "time"
"""Duration timeline: seconds since the episode start."""
FRAME = "frame"
"""Sequence timeline: index of the robot frame (Handroid joint-state sample)."""


@dataclass(frozen=True)
class JointEntry:
    """One plotted joint: its index in its stream, name, and role in the embodiment."""

    index: int
    name: str
    role: str


@dataclass(frozen=True)
class JointGroup:
    """A module (or the arm): ``key`` is the path segment, ``title`` the plot title."""

    key: str
    title: str
    joints: tuple[JointEntry, ...]
    arm: bool = False


def joint_groups(embodiment: str, has_arm: bool) -> list[JointGroup]:
    """The joint plots of an episode: the arm first (when present), then modules I .. VII."""
    groups = []
    if has_arm:
        groups.append(
            JointGroup(
                ARM_GROUP,
                "arm (FR3)",
                tuple(JointEntry(i, n, n.replace("fr3_", "")) for i, n in enumerate(ARM_JOINT_NAMES)),
                arm=True,
            )
        )
    for module in SPEC.modules:
        role = module.hand_role if embodiment == "hand" else module.humanoid_role
        joints = tuple(
            JointEntry(SPEC.index(j.name), j.name, j.roles[embodiment])
            for j in SPEC.joints_of_module(module.numeral)
        )
        groups.append(JointGroup(module.numeral, f"{module.numeral} · {role}", joints))
    return groups


def entity(prefix: str, path: str) -> str:
    """``path`` under ``prefix`` (``""`` or ``"episodes/<name>"``)."""
    return f"{prefix}/{path}" if prefix else path


def safe_name(name: str) -> str:
    """An entity-path segment from a file or episode name (letters, digits, ``_``, ``-``)."""
    out = "".join(c if c.isalnum() or c in "_-" else "_" for c in name)
    return out or "episode"
