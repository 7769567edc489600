"""The long-horizon task's success checks on the simulation state (issue 25).

One pure check per phase of the task program (``policies/long_horizon``), each reading only the
MuJoCo state of a :class:`~envs.long_horizon_sim.LongHorizonSim` (so a test can build the state
by hand), returning a :class:`CheckOutcome` whose ``detail`` names the measured values against
their bounds. World frame = arm base, z up; m, rad, m/s.

=================  ==============================================================================
phase              passes when
=================  ==============================================================================
switch_detach      humanoid embodiment (both slides within ``SLIDE_TOL`` of 0), magnet off and the
                   plate ``DETACHED_DISTANCE`` or more from the face, standing: torso height in
                   ``STAND_HEIGHT``, tilt <= ``STAND_TILT``, both soles on the floor, torso
                   speed <= ``STILL_SPEED``
navigate           upright (``UPRIGHT_*``), torso within ``PUSH_START_RADIUS`` of the push start
                   (``PUSH_START_OFFSET`` behind the box's centre, on the line from the goal
                   through the box) and heading within ``PUSH_HEADING_TOL`` of the push direction
push               box centre within ``BOX_GOAL_RADIUS`` of ``BOX_GOAL_XY``, box tilt <=
                   ``BOX_TILT``, humanoid upright
dock               hand embodiment (slides within ``SLIDE_TOL`` of ``SLIDE_TRAVEL``), magnet
                   attached with the plate within ``SEATED_DISTANCE`` and ``SEATED_ANGLE``
pick_place         bottle centre over the box's opening (inside its inner footprint, below the
                   walls' top), no robot geom touching it, bottle speed <= ``STILL_SPEED``, the
                   hand still on the flange
=================  ==============================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from envs.handroid_body import TORSO
from envs.long_horizon_scene import (
    BOTTLE_BODY,
    BOTTLE_GEOM,
    BOX,
    BOX_BODY,
    BOX_GOAL_RADIUS,
    BOX_GOAL_XY,
)
from envs.long_horizon_sim import LongHorizonSim
from handroid_data.spec import SLIDE_TRAVEL, SPEC

STAND_HEIGHT = (0.19, 0.26)
"""Torso-centre height range (m) of a standing humanoid (nominal 0.228 at the default pose)."""
STAND_TILT = math.radians(15.0)
"""Largest torso tilt (rad, its z axis from world up) that counts as standing."""
UPRIGHT_HEIGHT = 0.17
"""Lowest torso height (m) of an upright (walking, pushing) humanoid."""
UPRIGHT_TILT = math.radians(25.0)
"""Largest torso tilt (rad) of an upright humanoid; beyond ``FALL_TILT`` or below ``FALL_HEIGHT``
it has fallen."""
FALL_HEIGHT, FALL_TILT = 0.12, math.radians(45.0)
STILL_SPEED = 0.05
"""Largest speed (m/s) of something that has come to rest."""
SLIDE_TOL = 0.003
"""Slide position tolerance (m) of an embodiment's pose."""
DETACHED_DISTANCE = 0.010
"""Smallest plate-to-face distance (m) of a detached robot (twice the capture distance)."""
SEATED_DISTANCE, SEATED_ANGLE = 0.001, math.radians(1.0)
"""Largest plate-to-face distance (m) and angle (rad) of a docked robot."""
PUSH_START_OFFSET = 0.18
"""Distance (m) from the box's centre to the push start behind it (box half size + ~9 cm)."""
PUSH_START_RADIUS = 0.08
"""The humanoid is at the push start within this distance (m)."""
PUSH_HEADING_TOL = math.radians(20.0)
"""Largest heading error (rad) at the push start."""
BOX_TILT = math.radians(10.0)
"""Largest tilt (rad) of a box that is still standing on its bottom."""
FEET = ("m3_roll_geom", "m4_roll_geom")
"""The sole geoms (modules III and IV)."""


@dataclass(frozen=True)
class CheckOutcome:
    """Whether a phase's goal holds now, and the values that decided it (for the log)."""

    passed: bool
    detail: str


def _outcome(conditions: list[tuple[bool, str]]) -> CheckOutcome:
    failed = [text for ok, text in conditions if not ok]
    return CheckOutcome(not failed, "; ".join(failed) if failed else "; ".join(t for _, t in conditions))


def body_pose(sim: LongHorizonSim, body: str) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) m and rotation matrix (3, 3) of ``body``."""
    b = sim.model.body(body).id
    return sim.data.xpos[b].copy(), sim.data.xmat[b].reshape(3, 3).copy()


def tilt(rot: np.ndarray) -> float:
    """Angle (rad) between a frame's z axis and world up."""
    return float(math.acos(min(1.0, max(-1.0, rot[2, 2]))))


def heading(rot: np.ndarray) -> float:
    """Yaw (rad) of a frame's x axis projected on the floor."""
    return float(math.atan2(rot[1, 0], rot[0, 0]))


def _angle_diff(a: float, b: float) -> float:
    return float(abs((a - b + math.pi) % (2 * math.pi) - math.pi))


def body_speed(sim: LongHorizonSim, body: str) -> float:
    """Linear speed (m/s) of ``body``'s origin, world frame."""
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_BODY, sim.model.body(body).id, vel, 0)
    return float(np.linalg.norm(vel[3:]))


def feet_on_floor(sim: LongHorizonSim) -> tuple[bool, bool]:
    """Whether each sole (left, right) touches the floor now."""
    m, d = sim.model, sim.data
    floor = m.geom("floor").id
    feet = [m.geom(name).id for name in FEET]
    touching = [False, False]
    for c in d.contact[: d.ncon]:
        pair = {int(c.geom1), int(c.geom2)}
        for k, foot in enumerate(feet):
            if pair == {floor, foot}:
                touching[k] = True
    return touching[0], touching[1]


def _robot_geoms(sim: LongHorizonSim) -> set[int]:
    m = sim.model
    root = m.body(TORSO).id
    return {g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] == root}


def touches(sim: LongHorizonSim, body: str) -> bool:
    """Whether any of Handroid's geoms touches ``body`` now."""
    m, d = sim.model, sim.data
    robot, b = _robot_geoms(sim), m.body(body).id
    for c in d.contact[: d.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        if (g1 in robot and m.geom_bodyid[g2] == b) or (g2 in robot and m.geom_bodyid[g1] == b):
            return True
    return False


def _slides(sim: LongHorizonSim) -> np.ndarray:
    idx = [SPEC.index(j.name) for j in SPEC.joints if j.name.startswith("m6_slide")]
    return sim.read_state().position[idx]


def _angle_condition(what: str, angle: float, bound: float) -> tuple[bool, str]:
    return angle <= bound, f"{what} {math.degrees(angle):.1f} deg (<= {math.degrees(bound):g})"


def _embodiment_conditions(sim: LongHorizonSim, embodiment: str) -> list[tuple[bool, str]]:
    goal = 0.0 if embodiment == "humanoid" else SLIDE_TRAVEL
    err = float(np.max(np.abs(_slides(sim) - goal)))
    return [
        (sim.embodiment == embodiment, f"embodiment {sim.embodiment} (want {embodiment})"),
        (
            err <= SLIDE_TOL,
            f"slides {err * 1000:.1f} mm from the {embodiment} position (<= {SLIDE_TOL * 1000:g})",
        ),
    ]


def _upright_conditions(sim: LongHorizonSim) -> list[tuple[bool, str]]:
    pos, rot = body_pose(sim, TORSO)
    return [
        (pos[2] >= UPRIGHT_HEIGHT, f"torso at {pos[2]:.3f} m (>= {UPRIGHT_HEIGHT})"),
        _angle_condition("tilt", tilt(rot), UPRIGHT_TILT),
    ]


def fallen(sim: LongHorizonSim) -> str | None:
    """Why the (detached) humanoid counts as fallen, or ``None``."""
    pos, rot = body_pose(sim, TORSO)
    if pos[2] < FALL_HEIGHT:
        return f"the humanoid fell: torso at {pos[2]:.3f} m (< {FALL_HEIGHT})"
    if tilt(rot) > FALL_TILT:
        return f"the humanoid fell: tilt {math.degrees(tilt(rot)):.0f} deg (> {math.degrees(FALL_TILT):g})"
    return None


def check_switch_detach(sim: LongHorizonSim) -> CheckOutcome:
    """Phase 1: switched to the humanoid, detached, standing still on both feet."""
    pos, rot = body_pose(sim, TORSO)
    left, right = feet_on_floor(sim)
    speed = body_speed(sim, TORSO)
    lo, hi = STAND_HEIGHT
    return _outcome(
        [
            *_embodiment_conditions(sim, "humanoid"),
            (not sim.magnet.attached, "magnet attached" if sim.magnet.attached else "magnet off"),
            (
                sim.magnet.distance >= DETACHED_DISTANCE,
                f"plate {sim.magnet.distance * 1000:.1f} mm from the face (>= {DETACHED_DISTANCE * 1000:g})",
            ),
            (lo <= pos[2] <= hi, f"torso at {pos[2]:.3f} m (in [{lo}, {hi}])"),
            _angle_condition("tilt", tilt(rot), STAND_TILT),
            (left and right, f"soles on the floor: left {left}, right {right}"),
            (speed <= STILL_SPEED, f"torso speed {speed:.3f} m/s (<= {STILL_SPEED})"),
        ]
    )


def push_start(box_xy: np.ndarray, goal_xy: tuple[float, float] = BOX_GOAL_XY) -> tuple[np.ndarray, float]:
    """Where the humanoid starts pushing (xy, m) and the heading (rad) it pushes along: behind
    the box (centre ``box_xy``) on the line from the goal through it, facing the goal."""
    box_xy = np.asarray(box_xy, float)[:2]
    away = box_xy - np.asarray(goal_xy, float)
    norm = float(np.linalg.norm(away))
    direction = away / norm if norm > 1e-9 else np.array([1.0, 0.0])
    return box_xy + PUSH_START_OFFSET * direction, float(math.atan2(-direction[1], -direction[0]))


def check_navigate(sim: LongHorizonSim) -> CheckOutcome:
    """Phase 2: upright at the push start behind the box, facing the goal."""
    pos, rot = body_pose(sim, TORSO)
    box, _ = body_pose(sim, BOX_BODY)
    start, yaw = push_start(box[:2])
    dist = float(np.linalg.norm(pos[:2] - start))
    err = _angle_diff(heading(rot), yaw)
    return _outcome(
        [
            *_upright_conditions(sim),
            (dist <= PUSH_START_RADIUS, f"{dist:.3f} m from the push start (<= {PUSH_START_RADIUS})"),
            _angle_condition("heading error", err, PUSH_HEADING_TOL),
        ]
    )


def check_push(sim: LongHorizonSim) -> CheckOutcome:
    """Phase 3: the box stands in its goal region in the arm's workspace; the humanoid is up."""
    box, rot = body_pose(sim, BOX_BODY)
    dist = float(np.linalg.norm(box[:2] - np.array(BOX_GOAL_XY)))
    return _outcome(
        [
            (dist <= BOX_GOAL_RADIUS, f"box {dist:.3f} m from its goal (<= {BOX_GOAL_RADIUS})"),
            _angle_condition("box tilt", tilt(rot), BOX_TILT),
            *_upright_conditions(sim),
        ]
    )


def check_dock(sim: LongHorizonSim) -> CheckOutcome:
    """Phase 4: back in the hand embodiment and seated on the energised magnet."""
    magnet = sim.magnet
    return _outcome(
        [
            *_embodiment_conditions(sim, "hand"),
            (magnet.attached, "magnet attached" if magnet.attached else "magnet not attached"),
            (
                magnet.distance <= SEATED_DISTANCE,
                f"plate {magnet.distance * 1000:.2f} mm from the face (<= {SEATED_DISTANCE * 1000:g})",
            ),
            (
                magnet.angle <= SEATED_ANGLE,
                f"plate at {math.degrees(magnet.angle):.2f} deg (<= {math.degrees(SEATED_ANGLE):g})",
            ),
        ]
    )


def check_pick_place(sim: LongHorizonSim) -> CheckOutcome:
    """Phase 5: the bottle rests inside the box, released, the hand still on the arm."""
    centre = sim.data.geom_xpos[sim.model.geom(BOTTLE_GEOM).id]
    box, box_rot = body_pose(sim, BOX_BODY)
    local = box_rot.T @ (centre - box)
    ix, iy = BOX.inner_half
    top = 2 * BOX.half[2]
    inside = abs(local[0]) <= ix and abs(local[1]) <= iy and BOX.wall <= local[2] <= top
    held = touches(sim, BOTTLE_BODY)
    speed = body_speed(sim, BOTTLE_BODY)
    return _outcome(
        [
            (
                bool(inside),
                f"bottle centre at ({local[0]:+.3f}, {local[1]:+.3f}, {local[2]:+.3f}) m in the box frame "
                f"(inside: |x| <= {ix:.3f}, |y| <= {iy:.3f}, z in [{BOX.wall:.3f}, {top:.3f}])",
            ),
            (not held, "the hand touches the bottle" if held else "bottle released"),
            (speed <= STILL_SPEED, f"bottle speed {speed:.3f} m/s (<= {STILL_SPEED})"),
            (sim.magnet.attached, "hand on the flange" if sim.magnet.attached else "hand not on the flange"),
        ]
    )
