"""The scripted grasp operator: per-object grasp strategies, played as operator hand frames.

A strategy is planned in the robot's terms (flange poses and hand joint poses over time:
approach, pre-shape, close, lift, hold) and then expressed the way a person at a headset would
produce it: hand keypoints that the retargeter maps back onto that hand pose
(:meth:`Retargeter.keypoints_from_robot`) and wrist poses whose motion relative to the engage
pose is the flange motion (the inverse of :class:`~recorders.wrist_mapping.WristMapper`). The
frames then go through the same teleop loop, retargeting, IK and recorder as a live operator,
with small seeded human-like variation in timing, placement and closure.

Grasps:
* ``side``: the palm faces the object horizontally from the robot's side, the fingers (stacked
  vertically) point across the object and wrap around it as the MCP and PIP joints close; the
  object is pressed against the palm and lifted (bottles, cans, tubes, round fruit).
* ``top``: the palm comes down onto the object; the fingers close down over the far side and
  the thumb (Handroid's head module, at the other end of the palm) down over the near side,
  squeezing the object between them along ``squeeze`` (boxes and flat items).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from envs.grasp_task import ObjectPlacement, power_grasp
from envs.objects import GraspObject, get_object
from envs.scenes import MOUNT_MAT, MOUNT_POS, TORSO_HALF
from handroid_data.arm_spec import ARM_HOME
from handroid_data.rotations import matrix_to_quat, quat_to_matrix
from handroid_data.spec import SPEC
from recorders.retargeting import Retargeter
from recorders.synthetic_source import OperatorCommand, SyntheticOperator


@dataclass(frozen=True)
class GraspStrategy:
    """How the scripted operator grasps one object (positions in m, angles in rad).

    Args:
        height: palm centre above the table at the grasp, m.
        lateral: object centre from the palm centre along the fingers, m.
        clearance: palm face to object surface at the grasp, m.
        leg_flex: middle / ring: MCP and PIP flexion when closed, rad.
        arm_flex: index / little: MCP and PIP flexion when closed, rad.
        thumb_flex: the thumb's three flexions when closed, rad.
        lift: how high the object is lifted, m.
        face_aligned: approach along the object's yaw (boxes) rather than radially (round objects).
        flip_yaw: side, face-aligned: beyond this yaw of the object from its bearing (rad), the hand
            turns half a turn about the palm normal (see the comment on the field).
        approach: ``"side"`` or ``"top"`` (the module docstring).
        squeeze: top: the squeeze axis, rad from the object's x axis.
    """

    height: float = 0.06  # m, palm centre above the table at the grasp
    lateral: float = 0.07  # m, object centre from the palm centre along the fingers
    clearance: float = 0.0  # m, palm face to object surface at the grasp
    leg_flex: tuple[float, float] = (1.3, 1.0)  # middle/ring: MCP, PIP flexion when closed (rad)
    arm_flex: tuple[float, float] = (0.9, 1.0)  # index/little: MCP, PIP flexion when closed (rad)
    thumb_flex: tuple[float, float, float] = (0.3, 0.3, 0.3)  # rad, the thumb's three flexions
    lift: float = 0.20  # m
    face_aligned: bool = False  # approach along the object's yaw (boxes) or radially (round)
    # side, face-aligned: where the object's yaw exceeds its bearing from the arm base by more
    # than this (rad), the hand turns half a turn about the palm normal (the thumb to the right):
    # the FR3 reaches the end face of a box turned that way with the thumb on the left only
    # through joint 6's limit (4.5 rad) and IK errors of 5-16 cm on the way
    flip_yaw: float = np.inf
    approach: str = "side"  # "side" or "top" (module docstring)
    squeeze: float = 0.0  # top: squeeze axis, rad from the object's x axis
    standoff: float = 0.12  # side: m back from the grasp along the palm normal while descending
    tilt: float = 0.0  # top: rad the palm is pitched about its width, thumb end down
    preshape: float = 0.0  # rad: descend pre-shaped, each flex1 this far open of closed (0: open hand)


FLAT_BOX = GraspStrategy(
    approach="top",
    tilt=0.442,
    clearance=0.023,
    thumb_flex=(0.8, 0.4, 0.32),
    leg_flex=(1.75, 1.3),
    arm_flex=(0.0, 0.0),
    preshape=0.4,
)
"""Flat boxes from the top: the palm pitched thumb-end down so the short thumb reaches the near
face low; the long middle / ring fingers come down pre-shaped (hooked) beyond the far face and
close on it (found by a kinematic search over palm pose and finger angles, checked in simulation)."""

STRATEGIES: dict[str, GraspStrategy] = {
    "apple": GraspStrategy(height=0.045, lateral=0.05, leg_flex=(1.4, 1.1), standoff=0.08),
    # Flat items: the flat-box grasp (FLAT_BOX) across the band aid's width, along the earphone case.
    "band_aid": replace(FLAT_BOX, squeeze=np.pi / 2, lateral=-0.005),
    "canister": GraspStrategy(leg_flex=(1.4, 1.1), standoff=0.08),
    "chip_tube": GraspStrategy(),
    "cocoa_box": GraspStrategy(
        approach="top", lateral=0.0175, leg_flex=(1.8, 0.9), arm_flex=(1.2, 0.3), thumb_flex=(1.5, 0.6, 0.3)
    ),
    "earphone": replace(FLAT_BOX, lateral=-0.001),
    # Glove box: held by one end, the palm on the end face, the thumb and the middle / ring fingers
    # wrapped round the two long side faces (the box is wider than the thumb-finger span across).
    "glove_box": GraspStrategy(
        face_aligned=True,
        flip_yaw=0.0,
        height=0.09,
        lateral=0.03,
        standoff=0.04,
        leg_flex=(1.6, 0.8),
        arm_flex=(0.0, 0.0),
        thumb_flex=(1.6, 1.0, 0.3),
    ),
    # Sheep: the palm 12 mm below the head's top (clearance < 0, it sits over the lower body),
    # in the middle of the heights that hold it: held 6 of 6 from 26 mm below to 4 mm below,
    # 1 of 6 at 3 mm above, none at 6 mm above (eval poses, scripted); at 0 the policy's few
    # millimetres of error lifted it 6-9 cm and let it slip
    "sheep": GraspStrategy(
        approach="top",
        squeeze=np.pi / 2,
        clearance=-0.012,
        lateral=0.025,
        lift=0.25,
        leg_flex=(2.0, 1.2),
        arm_flex=(1.8, 0.8),
        thumb_flex=(1.6, 0.8, 0.4),
    ),
    "sprayer": GraspStrategy(),
    "wd40": GraspStrategy(),
}

# Phase durations (s): turn the wrist to face the object from behind and above it, descend,
# move in, close, lift, hold.
PHASES = (("approach", 2.0), ("descend", 0.8), ("advance", 1.0), ("close", 1.0), ("lift", 1.5), ("hold", 3.0))
DURATION = sum(d for _, d in PHASES)


def closed_pose(s: GraspStrategy, closure: float = 1.0) -> np.ndarray:
    """Handroid joint targets (27,) for ``closure`` in [0, 1] from the open to the closed hand
    (:func:`envs.grasp_task.power_grasp` with the strategy's flexions)."""
    return power_grasp(s.leg_flex, s.arm_flex, s.thumb_flex, closure)


def hand_pose(s: GraspStrategy, progress: float) -> np.ndarray:
    """Handroid joint targets (27,) along the grasp: ``progress`` 0 open, 1 pre-shaped (the closed
    hand with every flex1 ``s.preshape`` rad open; the open hand when that is 0), 2 closed."""
    opened, closed = closed_pose(s, 0.0), closed_pose(s)
    pre = opened.copy()
    if s.preshape > 0.0:
        pre = closed.copy()
        for d in ("m1", "m2", "m3", "m4", "m5"):
            k = SPEC.index(f"{d}_flex1")
            pre[k] = closed[k] - min(s.preshape, max(0.0, closed[k] - opened[k]))
    if progress <= 1.0:
        return opened + max(progress, 0.0) * (pre - opened)
    return pre + min(progress - 1.0, 1.0) * (closed - pre)


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class GraspScript:
    """Robot-space plan of one grasp, and its operator frames (a ``SyntheticOperator`` script).

    ``where`` is the object's pose as the operator sees it (the true placement, or an estimate of
    it) and ``obj`` the object (default: the object table's ``where.key``; a scaled one plans with
    its own extents and height).
    """

    def __init__(
        self,
        where: ObjectPlacement,
        strategy: GraspStrategy | None = None,
        seed: int = 0,
        retargeter: Retargeter | None = None,
        obj: GraspObject | None = None,
    ):
        rng = np.random.default_rng(seed)
        s = strategy or STRATEGIES[where.key]
        # Human-like variation: a few millimetres of placement, a little closure, +-8 % timing.
        s = replace(
            s,
            height=s.height + rng.normal(0, 0.003),
            lateral=s.lateral + rng.normal(0, 0.004),
            leg_flex=tuple(v + rng.normal(0, 0.03) for v in s.leg_flex),
            arm_flex=tuple(v + rng.normal(0, 0.03) for v in s.arm_flex),
        )
        self.strategy = s
        self.tempo = float(np.clip(rng.normal(1.0, 0.04), 0.92, 1.08))
        self.retargeter = retargeter or Retargeter()
        obj = obj or get_object(where.key)  # the object as it is (its size), else the table's
        if s.approach == "top":
            self._plan_top(where, obj, s)
        else:
            self._plan_side(where, obj, s)
        self.flange_rot = self.torso_rot @ MOUNT_MAT.T
        self._home_flange = _home_flange()
        self._wrist0 = np.eye(4)
        offset = self.flange_rot @ np.array(MOUNT_POS)
        self._points = [self.waypoints[name] - offset for name, _ in PHASES]
        self._reach_velocity = _reach_velocities(self._home_flange[0], self._points[:3])

    def _plan_side(self, where: ObjectPlacement, obj, s: GraspStrategy) -> None:
        psi = where.yaw if s.face_aligned else float(np.arctan2(where.y, where.x))
        # Torso axes: x (palm normal) toward the object, z (toward the thumb) to the left, y down.
        self.torso_rot = _rot_z(psi) @ np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
        if where.yaw - np.arctan2(where.y, where.x) > s.flip_yaw:  # half a turn about torso x
            self.torso_rot = self.torso_rot @ np.diag([1.0, -1.0, -1.0])
        normal, along = self.torso_rot[:, 0], self.torso_rot[:, 2]
        depth = _extent(obj.surface().vertices, where, normal)
        grasp = np.array([where.x, where.y, s.height]) - normal * (TORSO_HALF[0] + depth + s.clearance)
        grasp = grasp + along * s.lateral
        self.waypoints = {
            "approach": grasp - s.standoff * normal + [0, 0, 0.05],
            "descend": grasp - s.standoff * normal,
            "advance": grasp,
            "close": grasp,
            "lift": grasp + [0, 0, s.lift],
            "hold": grasp + [0, 0, s.lift],
        }

    def _plan_top(self, where: ObjectPlacement, obj, s: GraspStrategy) -> None:
        # The squeeze axis is pi-periodic: take the hand yaw within pi/2 of the nominal one (the
        # squeeze axis wrapped into (-pi/2, pi/2]) so that it varies continuously with the object's
        # yaw over the workspace (one arm configuration family per object, not two).
        nominal = float(np.arctan2(np.sin(2 * s.squeeze), np.cos(2 * s.squeeze))) / 2
        nominal = nominal + np.pi if nominal <= -np.pi / 2 + 1e-9 else nominal
        psi = nominal + float(np.arctan2(np.sin(2 * where.yaw), np.cos(2 * where.yaw))) / 2
        # Torso axes: x (palm normal) down, z (toward the thumb) toward the base along the squeeze axis.
        level = _rot_z(psi) @ np.column_stack([[0.0, 0, -1.0], [0, -1.0, 0], [-1.0, 0, 0]])
        c, t = np.cos(s.tilt), np.sin(s.tilt)
        self.torso_rot = level @ np.array([[c, 0.0, t], [0.0, 1.0, 0.0], [-t, 0.0, c]])
        along = level[:, 2]  # horizontal, toward the thumb
        top = obj.height
        grasp = np.array([where.x, where.y, top + TORSO_HALF[0] + s.clearance]) + along * s.lateral
        self.waypoints = {
            "approach": grasp + [0, 0, 0.12],
            "descend": grasp + [0, 0, 0.04],
            "advance": grasp,
            "close": grasp,
            "lift": grasp + [0, 0, s.lift],
            "hold": grasp + [0, 0, s.lift],
        }

    def flange_target(self, t: float) -> tuple[np.ndarray, np.ndarray, float]:
        """Flange position (m), rotation (3, 3) and hand progress (:func:`hand_pose`) at ``t`` (s).

        The reach (approach, descend, advance) is one smooth path through the waypoints that
        only comes to rest at the grasp, as a person's reach does: a cubic Hermite curve per
        phase whose velocity at the two intermediate waypoints is the Catmull-Rom tangent
        projected onto the next segment (so the last segment is a straight line into the grasp
        and nothing overshoots it). The wrist turns and the hand pre-shapes during the
        approach; close, lift and hold start and end at rest."""
        t = t / self.tempo
        elapsed, start = 0.0, self._home_flange[0]
        for i, (name, dur) in enumerate(PHASES):
            end = self._points[i]
            if t <= elapsed + dur:
                a = (t - elapsed) / dur
                if i < REACH_PHASES:
                    v0, v1 = self._reach_velocity[i], self._reach_velocity[i + 1]
                    pos = _hermite(start, end, v0 * dur, v1 * dur, a)
                else:
                    pos = start + (0.5 - 0.5 * np.cos(np.pi * a)) * (end - start)
                smooth = 0.5 - 0.5 * np.cos(np.pi * a)
                rot = (
                    _slerp(self._home_flange[1], self.flange_rot, smooth)
                    if name == "approach"
                    else self.flange_rot
                )
                return pos, rot, _progress(name, smooth)
            start, elapsed = end, elapsed + dur
        return start, self.flange_rot, 2.0

    def __call__(self, t: float) -> OperatorCommand:
        """The operator at ``t`` (s): the wrist pose (4, 4; m, operator world), moved and turned
        from its start as the planned flange is from home, and the keypoints (21, 3; m, wrist
        frame) that retarget to the planned hand pose."""
        pos, rot, progress = self.flange_target(t)
        home_pos, home_rot = self._home_flange
        wrist = np.eye(4)  # the operator's wrist moves as the flange should (R_bo = identity)
        wrist[:3, :3] = rot @ home_rot.T @ self._wrist0[:3, :3]
        wrist[:3, 3] = self._wrist0[:3, 3] + pos - home_pos
        keypoints = self.retargeter.keypoints_from_robot(hand_pose(self.strategy, progress))
        return OperatorCommand(hand=keypoints, wrist=wrist)


def grasp_operator(
    where: ObjectPlacement,
    seed: int = 0,
    strategy: GraspStrategy | None = None,
    obj: GraspObject | None = None,
) -> SyntheticOperator:
    """A hand source that performs the grasp of ``where`` (ends after the hold); ``obj``: the
    object as the operator sees it (default: the object table's, by ``where.key``)."""
    script = GraspScript(where, strategy, seed, obj=obj)
    return SyntheticOperator(script, rate=60.0, duration=DURATION * script.tempo, noise=0.0005, seed=seed)


REACH_PHASES = 3  # approach, descend, advance: one path, at rest only at its ends


def _reach_velocities(home: np.ndarray, points: list[np.ndarray]) -> list[np.ndarray]:
    """Flange velocities (m per s of script time) at home and at the reach's waypoints: zero at
    both ends; at an intermediate waypoint the Catmull-Rom tangent projected onto the next
    segment (never backwards)."""
    knots = [home, *points]
    times = np.cumsum([0.0] + [d for _, d in PHASES[:REACH_PHASES]])
    out = [np.zeros(3)]
    for i in range(1, len(knots) - 1):
        tangent = (knots[i + 1] - knots[i - 1]) / (times[i + 1] - times[i - 1])
        seg = knots[i + 1] - knots[i]
        u = seg / max(float(np.linalg.norm(seg)), 1e-9)
        out.append(max(0.0, float(tangent @ u)) * u)
    return [*out, np.zeros(3)]


def _hermite(p0: np.ndarray, p1: np.ndarray, m0: np.ndarray, m1: np.ndarray, s: float) -> np.ndarray:
    """Cubic Hermite point at ``s`` in [0, 1] between ``p0`` and ``p1`` with end tangents
    ``m0``, ``m1`` (already scaled by the segment's duration)."""
    s2, s3 = s * s, s * s * s
    return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1


def _progress(phase: str, a: float) -> float:
    """The hand's progress: pre-shaped during the approach, closed during "close"."""
    return {"approach": a, "close": 1.0 + a, "lift": 2.0, "hold": 2.0}.get(phase, 1.0)


def _extent(vertices: np.ndarray, where: ObjectPlacement, direction: np.ndarray) -> float:
    """How far (m) the object reaches from its centre toward -direction (the palm side)."""
    rot = _rot_z(where.yaw)
    return float(np.max(-(vertices @ rot.T) @ direction))


def _home_flange() -> tuple[np.ndarray, np.ndarray]:
    from envs.arm_ik import ArmIK

    pos, quat = ArmIK().flange_pose(np.array(ARM_HOME))
    return pos, quat_to_matrix(quat)


def _slerp(r0: np.ndarray, r1: np.ndarray, a: float) -> np.ndarray:
    q0, q1 = matrix_to_quat(r0), matrix_to_quat(r1)
    if q0 @ q1 < 0:
        q1 = -q1
    omega = np.arccos(np.clip(q0 @ q1, -1.0, 1.0))
    q = q0 if omega < 1e-9 else (np.sin((1 - a) * omega) * q0 + np.sin(a * omega) * q1) / np.sin(omega)
    return quat_to_matrix(q)
