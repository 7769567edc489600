"""The ZMP gait planner: footsteps -> contact schedule -> desired ZMP -> CoM (preview control)
and swing-foot trajectories, all sampled at the reference frame rate.

Frames and units: world frame (z up), m, s, rad. The plan starts from the humanoid scene's
``home`` keyframe (the default pose, standing on the floor): its sole sites give the starting
footsteps and the ground height, its CoM the start of the CoM trajectory, and, by default,
the constant CoM height ``h`` of the linear inverted pendulum: the CoM's height above the
soles at the default pose (about 0.16 m) less a crouch (2 cm), so the knees stay bent.

The defaults (cycle 1.0 s, rho 2, step height 1 cm, crouch 2 cm; the CLI's 0.05 m/s) keep every
joint of the walk within about 60 % of its servo's velocity limit: with the legs nearly
straight (no crouch) a swing needs large knee angles for a small lift, and at the earlier
0.72 s cycle and 2 cm steps the knees had to turn at 15 rad/s (2.3 times the 2XC430's
6.8 rad/s), so open-loop playback fell and no policy could follow it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from envs.handroid_body import TIP_SITES
from handroid_data.reference_motion import robot_root_body
from policies.gait.footsteps import (
    ContactSchedule,
    Footstep,
    GaitError,
    GaitTiming,
    Side,
    plan_from_command,
    schedule_from_footsteps,
)
from policies.gait.support import SoleBox, desired_zmp, polygon_margin, stance_mask, support_polygon
from policies.gait.swing import FootTrajectory, foot_trajectory
from policies.gait.zmp_preview import LipmTrajectory, ZmpPreviewController

SOLE_SITES = {Side.LEFT: TIP_SITES["III"], Side.RIGHT: TIP_SITES["IV"]}
"""Sole-centre sites of the two feet (modules III and IV)."""
FOOT_GEOMS = {Side.LEFT: "m3_roll_geom", Side.RIGHT: "m4_roll_geom"}


@dataclass(frozen=True)
class GaitParameters:
    """User gait parameters.

    Attributes:
        timing: Cycle duration, single/double-support ratio and the standing phases (s).
        step_height: Peak swing-foot height above the ground, m.
        com_height: Constant CoM height of the pendulum above the ground, m; ``None`` = the
            model's at the default pose less ``crouch``.
        crouch: How much lower than at the default pose the CoM walks when ``com_height``
            is ``None``, m.
        fps: Reference frame rate, 1/s; the planner and the IK run at ``dt = 1 / fps``.
        q_y: Preview-control weight of the ZMP error, 1/m^2.
        r: Preview-control weight of the jerk increment.
        horizon: Preview horizon, s.
    """

    timing: GaitTiming = field(default_factory=GaitTiming)
    step_height: float = 0.01
    com_height: float | None = None
    crouch: float = 0.02
    fps: float = 50.0
    q_y: float = 1.0
    r: float = 1e-6
    horizon: float = 1.0

    def __post_init__(self) -> None:
        checks = {"step_height": self.step_height, "fps": self.fps}
        if self.com_height is not None:
            checks["com_height"] = self.com_height
        for name, value in checks.items():
            if not math.isfinite(value) or value <= 0.0:
                raise GaitError(
                    f"gait parameters: field {name!r}: expected a finite value > 0, found {value}"
                )
        if not math.isfinite(self.crouch) or self.crouch < 0.0:
            raise GaitError(
                f"gait parameters: field 'crouch': expected a finite value >= 0, found {self.crouch}"
            )


@dataclass(frozen=True)
class StandingPose:
    """The robot standing at its default pose: ``qpos`` (nq,), the two sole footsteps, the
    CoM (3,) m, the ground height (sole-site z, m) and the CoM height above it (m)."""

    qpos: np.ndarray
    left: Footstep
    right: Footstep
    com: np.ndarray
    ground_z: float

    @property
    def com_height(self) -> float:
        """Height of the CoM above the ground (the soles), m."""
        return float(self.com[2] - self.ground_z)


def standing_pose(model: mujoco.MjModel, key: str = "home") -> StandingPose:
    """The standing pose of keyframe ``key`` of the humanoid scene ``model``."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    feet = {}
    for side, site in SOLE_SITES.items():
        s = data.site(site)
        mat = s.xmat.reshape(3, 3)
        feet[side] = Footstep(
            side, (float(s.xpos[0]), float(s.xpos[1])), float(math.atan2(mat[1, 0], mat[0, 0]))
        )
    ground = 0.5 * (data.site(SOLE_SITES[Side.LEFT]).xpos[2] + data.site(SOLE_SITES[Side.RIGHT]).xpos[2])
    return StandingPose(
        data.qpos.copy(),
        feet[Side.LEFT],
        feet[Side.RIGHT],
        data.subtree_com[robot_root_body(model)].copy(),
        float(ground),
    )


@dataclass(frozen=True)
class GaitPlan:
    """A planned walk at ``K`` frames ``times`` (s, every ``1 / fps``).

    ``zmp_ref`` (K, 2) desired ZMP; ``lipm`` the CoM motion and its realised ZMP; ``feet`` the
    sole trajectories; ``stance`` (K, 2) bool, columns (left, right); ``com_height`` the
    pendulum height above ``ground_z`` (m). ``command`` is (vx m/s, vy m/s, yaw rate rad/s)
    for a commanded walk, ``None`` for an explicit footstep list.
    """

    times: np.ndarray
    schedule: ContactSchedule
    sole: SoleBox
    params: GaitParameters
    start: StandingPose
    com_height: float
    zmp_ref: np.ndarray
    lipm: LipmTrajectory
    feet: FootTrajectory
    stance: np.ndarray
    command: tuple[float, float, float] | None = None

    @property
    def fps(self) -> float:
        """The frame rate of the plan, 1/s (``params.fps``)."""
        return self.params.fps

    @property
    def com(self) -> np.ndarray:
        """Planned CoM (K, 3), m: the pendulum's (x, y) at the constant height."""
        z = np.full((len(self.times), 1), self.start.ground_z + self.com_height)
        return np.hstack([self.lipm.com, z])

    def support_polygons(self) -> list[np.ndarray]:
        """The support polygon (N, 2) of every frame."""
        return [support_polygon(self.schedule, self.sole, float(t)) for t in self.times]

    def zmp_margins(self, zmp: np.ndarray | None = None) -> np.ndarray:
        """Signed distance (K,) m of a ZMP trajectory (default: the pendulum's realised ZMP)
        inside each frame's support polygon; negative = outside."""
        zmp = self.lipm.zmp if zmp is None else zmp
        return np.array(
            [polygon_margin(p, poly) for p, poly in zip(zmp, self.support_polygons(), strict=True)]
        )


def plan_gait(
    model: mujoco.MjModel,
    params: GaitParameters | None = None,
    command: tuple[float, float, float] = (0.05, 0.0, 0.0),
    duration: float = 12.0,
    footsteps: Sequence[Footstep] | None = None,
) -> GaitPlan:
    """Plan a walk from the ``home`` pose of ``model``.

    Args:
        model: The humanoid scene (``envs.scenes.load_model("humanoid")``).
        params: Gait parameters (default :class:`GaitParameters`).
        command: (vx m/s, vy m/s, yaw rate rad/s) in the body frame; ignored with ``footsteps``.
        duration: Length of the plan, s (standing phases included).
        footsteps: An explicit footstep list instead of a command; the plan then lasts as
            long as the steps need, or ``duration`` if that is longer.
    """
    params = params or GaitParameters()
    start = standing_pose(model)
    timing = params.timing
    if footsteps is None:
        schedule = plan_from_command(*command, duration, start.left, start.right, timing)
    else:
        schedule = schedule_from_footsteps(footsteps, start.left, start.right, timing)
        if duration > schedule.duration:
            schedule = schedule_from_footsteps(footsteps, start.left, start.right, timing, duration=duration)
    dt = 1.0 / params.fps
    n_frames = int(math.floor(schedule.duration * params.fps + 1e-9)) + 1
    times = np.arange(n_frames) * dt
    # The two soles are mirror images: one box serves both feet.
    sole = SoleBox.from_model(model, FOOT_GEOMS[Side.LEFT], SOLE_SITES[Side.LEFT])
    com_height = params.com_height if params.com_height is not None else start.com_height - params.crouch
    zmp_ref = desired_zmp(schedule, sole, times, start.com[:2])
    controller = ZmpPreviewController(dt, com_height, q_y=params.q_y, r=params.r, horizon=params.horizon)
    lipm = controller.run(zmp_ref, start.com[:2])
    feet = foot_trajectory(schedule, times, params.step_height, start.ground_z)
    return GaitPlan(
        times=times,
        schedule=schedule,
        sole=sole,
        params=params,
        start=start,
        com_height=com_height,
        zmp_ref=zmp_ref,
        lipm=lipm,
        feet=feet,
        stance=stance_mask(schedule, times),
        command=tuple(command) if footsteps is None else None,
    )
