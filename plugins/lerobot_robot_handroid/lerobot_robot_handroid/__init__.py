"""LeRobot plugin for Handroid: importing it registers ``--robot.type=handroid`` (the robot on
its Dynamixel bus, :class:`Handroid`) and ``--teleop.type=handroid_keyframes`` (a keyframe motion
played as teleoperator actions, :class:`HandroidKeyframes`).

lerobot finds a third-party device class from its config class: ``HandroidConfig`` ->
``Handroid`` in this package (``lerobot.utils.import_utils.make_device_from_device_class``).
"""

from lerobot_robot_handroid.config_handroid import HandroidConfig, HandroidKeyframesConfig
from lerobot_robot_handroid.handroid import Handroid
from lerobot_robot_handroid.keyframes_teleop import HandroidKeyframes

__all__ = ["Handroid", "HandroidConfig", "HandroidKeyframes", "HandroidKeyframesConfig"]
