"""Inspect Handroid episodes in Rerun (``handroid viz``, ``docs/viz.md``).

MCAP recordings, LeRobot dataset episodes and evaluation folders of rollouts become one Rerun
recording: the robot's MuJoCo geoms moved by forward kinematics of the recorded joints, the
object cloud and poses, the operator's hand, every joint's state against its command, and the
episode's events, with a default blueprint.
"""

from handroid_data.viz.episode import VizEpisode, VizError, load_mcap_episode
from handroid_data.viz.episode_log import LoggedEpisode, log_episode
from handroid_data.viz.recording import VizReport, find_episodes, visualize

__all__ = [
    "LoggedEpisode",
    "VizEpisode",
    "VizError",
    "VizReport",
    "find_episodes",
    "load_mcap_episode",
    "log_episode",
    "visualize",
]
