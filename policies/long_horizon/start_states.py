"""Each phase's nominal start state, built from the layout (``--start-at PHASE``).

A run that starts at a phase measures that phase alone, from the state the phases before it are
meant to leave, not the whole sequence. :func:`nominal_start` builds it on a reset
:class:`~envs.long_horizon_sim.LongHorizonSim` (props at the layout) as follows, world frame =
arm base, m, rad:

=============  ===================================================================================
phase          start state
=============  ===================================================================================
switch_detach  the reset itself: docked as a hand on the energised magnet (``DOCK_ARM_Q``)
navigate       humanoid default pose standing at the dock (``DOCK_TORSO_POS`` xy) facing
               ``DOCK_HEADING``; magnet off; the arm at ``switch_detach``'s retreat pose
push           as ``navigate``, but standing at the push start behind the layout's box
               (:func:`envs.long_horizon_task.push_start`), facing the goal
dock           the box at the goal centre ``BOX_GOAL_XY`` with the layout's yaw; the humanoid
               standing on the docking spot (:func:`dock_standing_pose`, ``DOCK_OFFSET``
               behind the goal centre on the line from the goal through the layout's box start),
               facing the goal; magnet off; arm at the retreat pose
pick_place     the reset's docked hand (``DOCK_ARM_Q``), the box at the goal with the layout's yaw
=============  ===================================================================================

A standing humanoid is placed at the humanoid scene's standing height (soles 0.5 mm above the
floor) with zero velocities and settled for ``SETTLE_S`` under its default-pose targets; the
phase then starts at that simulated time.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from envs.long_horizon_scene import (
    BOX_GOAL_XY,
    BOX_JOINT,
    DOCK_HEADING,
    DOCK_TORSO_POS,
    yaw_quat,
)
from envs.long_horizon_sim import LongHorizonSim
from envs.long_horizon_task import push_start
from envs.scenes import load_model
from policies.long_horizon.docking import RETREAT_OFFSET, offset_flange_target
from policies.long_horizon.program import ProgramError

SETTLE_S = 0.5
"""Time (s) a placed humanoid stands under its servos before the phase starts."""
ROOT_JOINT = "handroid_root"
START_PHASES: tuple[str, ...] = ("switch_detach", "navigate", "push", "dock", "pick_place")
"""The phases a run can start at (every phase)."""

DOCK_OFFSET = 0.15
"""Distance (m) from the box's centre back to where the humanoid crouches for docking. The
crouch's hands land ahead of the torso, short of the box's near face (0.09 m from its centre);
the arm reaches the back plate only while the robot is close enough to it, and a push stops with
the box a few centimetres short of the goal's centre, so farther back runs out of reach (of the
29 development layouts' post-push states, 2 at 0.18 m and 11 at 0.24 m)."""

_STAND_Z: float | None = None


def standing_height() -> float:
    """Torso-centre height (m) of the humanoid standing in its default pose (the humanoid
    scene's ``home`` keyframe: soles 0.5 mm above the floor)."""
    global _STAND_Z
    if _STAND_Z is None:
        _STAND_Z = float(load_model("humanoid").key("home").qpos[2])
    return _STAND_Z


def set_free_pose(sim: LongHorizonSim, joint: str, pos: np.ndarray, quat: np.ndarray) -> None:
    """Put the free joint ``joint`` at ``pos`` (m, world) and ``quat`` (wxyz), at rest."""
    m, d = sim.model, sim.data
    adr, dof = int(m.joint(joint).qposadr[0]), int(m.joint(joint).dofadr[0])
    d.qpos[adr : adr + 3], d.qpos[adr + 3 : adr + 7] = pos, quat
    d.qvel[dof : dof + 6] = 0.0
    mujoco.mj_forward(m, d)


def _retreat_arm(sim: LongHorizonSim) -> None:
    q = offset_flange_target(sim, RETREAT_OFFSET)
    sim.data.qpos[sim._arm_qadr] = q
    sim.data.qvel[sim._arm_vadr] = 0.0
    sim.command(sim.joint_targets, q)


def _stand(sim: LongHorizonSim, xy: np.ndarray, heading: float, box_at_goal: bool = False) -> None:
    sim.reset(embodiment="humanoid")
    _retreat_arm(sim)
    sim.magnet.release()
    if box_at_goal:
        set_free_pose(sim, BOX_JOINT, np.array([*BOX_GOAL_XY, 0.0]), yaw_quat(sim.layout.box_yaw))
    set_free_pose(sim, ROOT_JOINT, np.array([*xy, standing_height()]), yaw_quat(heading))
    for _ in range(int(round(SETTLE_S / sim.control_dt))):
        sim.step()


def dock_standing_pose(
    layout_box_xy: tuple[float, float], box_xy: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """Where the ``dock`` phase's humanoid stands (xy, m) and its heading (rad):
    ``DOCK_OFFSET`` behind the box's centre ``box_xy`` (default: the goal centre), along the line
    from the goal through the layout's box start, facing the goal. A push stops as the box
    enters the goal region, a few centimetres short of its centre: standing behind the box
    where it is keeps the crouching robot's hands clear of it."""
    goal = np.asarray(BOX_GOAL_XY, float)
    away = np.asarray(layout_box_xy, float) - goal
    away /= np.linalg.norm(away)
    centre = goal if box_xy is None else np.asarray(box_xy, float)[:2]
    return centre + DOCK_OFFSET * away, float(math.atan2(-away[1], -away[0]))


def nominal_start(sim: LongHorizonSim, phase: str) -> None:
    """Reset ``sim`` (its layout kept) and build ``phase``'s start state (module docstring)."""
    if phase not in START_PHASES:
        raise ProgramError(f"start_at: expected one of {list(START_PHASES)}, got {phase!r}")
    layout = sim.layout
    if phase == "switch_detach":
        sim.reset()
    elif phase == "navigate":
        _stand(sim, np.array(DOCK_TORSO_POS[:2]), DOCK_HEADING)
    elif phase == "push":
        start, heading = push_start(np.array(layout.box_xy))
        _stand(sim, start, heading)
    elif phase == "dock":
        xy, heading = dock_standing_pose(layout.box_xy)
        _stand(sim, xy, heading, box_at_goal=True)
    else:
        sim.reset()
        set_free_pose(sim, BOX_JOINT, np.array([*BOX_GOAL_XY, 0.0]), yaw_quat(layout.box_yaw))
