"""ZMP gait planner with mink IK: walking reference motions for the humanoid.

Pipeline (one module each): :mod:`~policies.gait.footsteps` (footsteps and the contact
schedule) -> :mod:`~policies.gait.support` (support polygons, desired ZMP) ->
:mod:`~policies.gait.zmp_preview` (LIPM preview control: the CoM) and
:mod:`~policies.gait.swing` (swing-foot trajectories) -> :mod:`~policies.gait.planner` (all of
it at the reference frame rate) -> :mod:`~policies.gait.gait_ik` (per-frame mink IK, the
reference motion) -> :mod:`~policies.gait.quality` (checks) and
:mod:`~policies.gait.playback` (open-loop playback, the tracking baseline);
:mod:`~policies.gait.plot` draws the classic ZMP plot.
"""

from policies.gait.footsteps import (
    ContactSchedule,
    Footstep,
    GaitError,
    GaitTiming,
    Phase,
    Side,
    footsteps_from_json,
    plan_from_command,
    schedule_from_footsteps,
)
from policies.gait.gait_ik import GaitIK, IKSettings, IKTrajectory, reference_from_plan
from policies.gait.planner import GaitParameters, GaitPlan, StandingPose, plan_gait, standing_pose
from policies.gait.playback import PlaybackResult, play_open_loop
from policies.gait.quality import PlanReport, plan_report
from policies.gait.support import SoleBox, desired_zmp, polygon_margin, support_polygon
from policies.gait.swing import FootTrajectory, foot_trajectory
from policies.gait.zmp_preview import LipmTrajectory, ZmpPreviewController

__all__ = [
    "ContactSchedule",
    "FootTrajectory",
    "Footstep",
    "GaitError",
    "GaitIK",
    "GaitParameters",
    "GaitPlan",
    "GaitTiming",
    "IKSettings",
    "IKTrajectory",
    "LipmTrajectory",
    "Phase",
    "PlanReport",
    "PlaybackResult",
    "Side",
    "SoleBox",
    "StandingPose",
    "ZmpPreviewController",
    "desired_zmp",
    "foot_trajectory",
    "footsteps_from_json",
    "plan_from_command",
    "plan_gait",
    "plan_report",
    "play_open_loop",
    "polygon_margin",
    "reference_from_plan",
    "schedule_from_footsteps",
    "standing_pose",
    "support_polygon",
]
