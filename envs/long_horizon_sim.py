"""``SimRobot`` in the ``long_horizon`` scene with its electromagnetic flange and seeded layout.

:class:`LongHorizonSim` is a :class:`~envs.sim_robot.SimRobot` (same servo model, control period
and ``Robot`` interface: ``switch_embodiment`` works unchanged) whose every :meth:`step` also runs
one control period of the magnet (:class:`envs.flange_magnet.ElectromagneticFlange`) and then
calls :attr:`on_tick` (a task program records and supervises there). A reset puts the props at
the layout. World frame = arm base, z up; m, rad, s.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from envs.flange_magnet import ElectromagneticFlange, MagnetConfig
from envs.grasp_env import GraspObservation, grasp_observation
from envs.grasp_task import ObjectCloud
from envs.long_horizon_scene import BOTTLE, BOTTLE_BODY, LongHorizonLayout, apply_layout
from envs.robot import RobotState
from envs.sim_robot import SimRobot

TickHook = Callable[[RobotState], None]
"""``hook(state)``: called after each control period with the state it returned."""


class LongHorizonSim(SimRobot):
    """The long-horizon scene: FR3, Handroid (starting docked as a hand), obstacle, box, bottle.

    Args:
        layout: where the props stand (default: the nominal layout); see
            :meth:`envs.long_horizon_scene.LongHorizonLayout.sample`.
        control_hz: control rate (Hz).
        magnet: the magnet's numbers (default :class:`MagnetConfig`).
        cloud_seed: the seed of the bottle's 512 surface points (:meth:`grasp_observation`).
    """

    def __init__(
        self,
        layout: LongHorizonLayout | None = None,
        control_hz: float = 50.0,
        magnet: MagnetConfig | None = None,
        cloud_seed: int = 0,
    ) -> None:
        self.layout = layout or LongHorizonLayout.nominal()
        self.bottle_cloud = ObjectCloud(BOTTLE, cloud_seed)
        self._magnet_config = magnet or MagnetConfig()
        self.flange: ElectromagneticFlange | None = None
        self.on_tick: TickHook | None = None
        super().__init__("long_horizon", control_hz)

    @property
    def magnet(self) -> ElectromagneticFlange:
        """The electromagnetic flange (engage / release / attached / distance / angle)."""
        assert self.flange is not None  # made by the first reset, in __init__
        return self.flange

    def reset(self, embodiment: str | None = None, layout: LongHorizonLayout | None = None) -> RobotState:
        """The ``home`` keyframe (docked, magnet on), Handroid at ``embodiment``'s default pose
        (default: the hand), the props at ``layout`` (default: the current one)."""
        if layout is not None:
            self.layout = layout
        super().reset(embodiment)
        apply_layout(self.model, self.data, self.layout)
        if self.flange is None:
            self.flange = ElectromagneticFlange(self.model, self.data, self._magnet_config)
        else:
            self.flange.sync()
        return self.read_state()

    def step(self) -> RobotState:
        """One control period of physics, then one of the magnet, then :attr:`on_tick`."""
        state = super().step()
        self.magnet.update(self.control_dt)
        if self.on_tick is not None:
            self.on_tick(state)
        return state

    def bottle_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The bottle's position (m) and orientation (wxyz), base frame = world."""
        body = self.model.body(BOTTLE_BODY).id
        return self.data.xpos[body].copy(), self.data.xquat[body].copy()

    def grasp_observation(self) -> GraspObservation:
        """What the diffusion grasp policy observes now (``Handroid/Grasp-v0``'s observation,
        base frame = world): the arm's and Handroid's joints, the bottle's cloud at its pose
        (the truth here; a pose tracker's estimate on hardware), its pose and the flange's."""
        return grasp_observation(self, self.bottle_cloud, *self.bottle_pose())

    @property
    def joint_targets(self) -> np.ndarray:
        """The 27 position targets in force (spec order; rad / m)."""
        return self.data.ctrl[self._act].copy()

    @property
    def arm_targets(self) -> np.ndarray:
        """The 7 arm position targets in force (rad)."""
        return self.data.ctrl[self._arm_act].copy()
