"""``Handroid/Grasp-v0``: grasp one of the ten objects with the hand on the Franka arm.

Observation (dict): ``state`` (34,) = the arm's 7 joints then Handroid's 27 (rad / m, spec
order); ``point_cloud`` (512, 3) float32, surface points of the object in the arm base frame;
``object_pose`` (7,) and ``ee_pose`` (7,) = position (m) + quaternion (wxyz) in the base frame.
Action (34,): joint position targets in the same layout as ``state``. Control at ``control_hz``
(30 Hz). Reward 1 on success (the object held >= 10 cm above its rest for 2 s), which
terminates the episode; ``max_seconds`` truncates it.

With a ``perturbation`` (:class:`envs.grasp_perturbation.GraspPerturbation`) each episode draws
its object size, physics, servos and latencies from the trial's seed
(:class:`envs.grasp_trial.PerturbedTrial`), and ``point_cloud`` and ``object_pose`` describe the
tracker's estimate of the object's pose, not the true one (which the physics and the success
test keep).
"""

from __future__ import annotations

from typing import Any, TypedDict

import gymnasium as gym
import numpy as np

from envs.grasp_perturbation import GraspPerturbation
from envs.grasp_task import (
    N_POINTS,
    ObjectCloud,
    SuccessMonitor,
    flange_pose,
    object_pose,
    place_object,
    placement,
)
from envs.grasp_trial import DelayedCommands, PerturbedTrial, PoseTracker
from envs.objects import OBJECTS, get_object
from envs.sim_robot import SimRobot
from handroid_data.arm_spec import ARM_JOINTS
from handroid_data.spec import SPEC

ACTION_LOWER = np.array([j.lower for j in ARM_JOINTS] + [j.lower for j in SPEC.joints])
ACTION_UPPER = np.array([j.upper for j in ARM_JOINTS] + [j.upper for j in SPEC.joints])


class GraspObservation(TypedDict):
    """One ``Handroid/Grasp-v0`` observation (robot base frame; float32 arrays).

    ``state`` (34,): the 7 arm joints (rad) then the 27 Handroid joints (rad / m);
    ``point_cloud`` (512, 3): the object's surface points, m; ``object_pose`` and ``ee_pose``
    (7,): position (m) and quaternion (wxyz) of the object and the arm's flange.
    """

    state: np.ndarray
    point_cloud: np.ndarray
    object_pose: np.ndarray
    ee_pose: np.ndarray


def grasp_observation(
    robot: SimRobot, cloud: ObjectCloud, pos: np.ndarray, quat: np.ndarray
) -> GraspObservation:
    """The observation of ``robot`` (with its arm) now, the object seen at ``pos`` (m) with
    orientation ``quat`` (wxyz), base frame: its ``cloud`` there, that pose, the joints and the
    flange pose."""
    state = robot.read_state()
    assert state.arm_position is not None  # a grasp scene has the arm
    ee_pos, ee_quat = flange_pose(robot.model, robot.data)
    return {
        "state": np.concatenate([state.arm_position, state.position]).astype(np.float32),
        "point_cloud": cloud.at(pos, quat),
        "object_pose": np.concatenate([pos, quat]).astype(np.float32),
        "ee_pose": np.concatenate([ee_pos, ee_quat]).astype(np.float32),
    }


class GraspEnv(gym.Env):
    """``Handroid/Grasp-v0``: the gymnasium env of the module docstring.

    Args:
        objects: keys of the objects to draw from at each reset (default: all ten).
        control_hz: the control rate, Hz.
        max_seconds: episodes are truncated after this long, s.
        stage: ``"eval"`` (the held-out object poses) or ``"collect"`` (the demonstration poses).
        perturbation: what differs from the nominal trial (default: nothing).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        objects: list[str] | None = None,
        control_hz: float = 30.0,
        max_seconds: float = 12.0,
        stage: str = "eval",
        perturbation: GraspPerturbation | None = None,
    ):
        self.perturbation = perturbation or GraspPerturbation()
        self.objects = [get_object(k).key for k in (objects or list(OBJECTS))]
        self.control_hz, self.max_steps, self.stage = control_hz, int(round(max_seconds * control_hz)), stage
        box = gym.spaces.Box
        self.observation_space = gym.spaces.Dict(
            {
                "state": box(
                    ACTION_LOWER.astype(np.float32), ACTION_UPPER.astype(np.float32), dtype=np.float32
                ),
                "point_cloud": box(-2.0, 2.0, shape=(N_POINTS, 3), dtype=np.float32),
                "object_pose": box(-2.0, 2.0, shape=(7,), dtype=np.float32),
                "ee_pose": box(-2.0, 2.0, shape=(7,), dtype=np.float32),
            }
        )
        self.action_space = box(
            ACTION_LOWER.astype(np.float32), ACTION_UPPER.astype(np.float32), dtype=np.float32
        )
        self.robot: SimRobot | DelayedCommands | None = None
        self.tracker: PoseTracker | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode: object ``options["object"]`` (else one drawn) at trial
        ``options["trial"]`` of the stage's placements (else a drawn trial); returns the first
        observation and ``{"object", "placement"}``."""
        super().reset(seed=seed)
        options = options or {}
        key = options.get("object") or self.objects[int(self.np_random.integers(len(self.objects)))]
        # The placement: trial ``options["trial"]`` of the stage, else one drawn from the env's RNG.
        trial = int(options["trial"]) if "trial" in options else int(self.np_random.integers(2**31))
        self.placement = placement(key, self.stage, int(options.get("seed", 0)), trial)
        self.trial = PerturbedTrial(self.perturbation, key, self.stage, int(options.get("seed", 0)), trial)
        self.robot = self.trial.robot(self.control_hz)
        place_object(self.robot.model, self.robot.data, self.placement)
        self.cloud = ObjectCloud(self.trial.object, self.placement.cloud_seed)
        self.tracker = self.trial.tracker(self.control_hz)
        self.monitor = SuccessMonitor(object_pose(self.robot.model, self.robot.data)[0][2])
        self._steps = 0
        return self._observation(), {"object": key, "placement": self.placement}

    def step(self, action: np.ndarray):
        """Clip ``action`` (34,: arm rad, then Handroid rad / m) to the joint limits and run one
        control period; returns ``(observation, reward, terminated, truncated, info)``, reward 1.0
        and terminated on success, truncated at ``max_seconds``."""
        action = np.clip(np.asarray(action, dtype=np.float64), ACTION_LOWER, ACTION_UPPER)
        self.robot.command(action[7:], action[:7])
        state = self.robot.step()
        self._steps += 1
        success = self.monitor.update(state.time, object_pose(self.robot.model, self.robot.data)[0][2])
        info = {"success": success, "max_lift": self.monitor.max_lift, "object": self.placement.key}
        return (
            self._observation(),
            float(success),
            success,
            self._steps >= self.max_steps and not success,
            info,
        )

    def _observation(self) -> GraspObservation:
        pos, quat = self.tracker.estimate(self._steps, *object_pose(self.robot.model, self.robot.data))
        return grasp_observation(self.robot, self.cloud, pos, quat)
