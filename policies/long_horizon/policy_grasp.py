"""The ``pick_place`` phase's grasp by the diffusion grasp policy (``PickPlaceConfig.grasp_policy``).

The policy (``handroid train grasp`` on demonstrations recorded in this scene:
:mod:`policies.long_horizon.grasp_demos`) drives the arm and the hand from the re-docked pose:
every 20 ms control period it observes what ``Handroid/Grasp-v0`` gives it
(:meth:`envs.long_horizon_sim.LongHorizonSim.grasp_observation`: the 7 arm and 27 Handroid
joints, the bottle's 512-point cloud, the flange pose; base frame = world) and returns the 34
joint targets, deployed as the paper's (temporal ensembling at every step), clipped to the
joint limits, each arm joint moved at most ``MAX_JOINT_STEP`` a period (the controller's IK, with
its pull toward ``ARM_HOME``, first slides the redundant arm along its null space from the dock's
pose fast enough to tear the plate off the magnet). After ``seconds`` the scripted carry and
place take over from wherever the bottle sits in the hand.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from envs.grasp_env import ACTION_LOWER, ACTION_UPPER
from policies.grasp_policy.controller import GraspController, load_controller
from policies.grasp_policy.flange_space import ARM_DOF
from policies.long_horizon.program import MAX_JOINT_STEP, PhaseContext


@lru_cache(maxsize=2)
def _controller(policy: Path) -> GraspController:
    return load_controller(policy)


def policy_grasp(ctx: PhaseContext, policy: Path, seconds: float) -> None:
    """Let the grasp policy in the folder ``policy`` drive the arm and the hand for ``seconds``
    (s) of control periods (module docstring); the episode's controller state starts afresh."""
    controller = _controller(Path(policy).resolve())
    controller.reset()
    ctx.event("task", text="grasp the bottle (diffusion grasp policy)", action="grasp", policy=str(policy))
    for _ in range(int(round(seconds / ctx.sim.control_dt))):
        action = np.clip(controller.act(ctx.sim.grasp_observation()), ACTION_LOWER, ACTION_UPPER)
        arm = ctx.sim.arm_targets
        arm = arm + np.clip(action[:ARM_DOF] - arm, -MAX_JOINT_STEP, MAX_JOINT_STEP)
        ctx.tick(joint_targets=action[ARM_DOF:], arm_targets=arm)
