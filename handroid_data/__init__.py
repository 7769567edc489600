"""Handroid data: the robot spec, recording formats, datasets, visualisation and the CLI."""

from handroid_data.spec import JOINT_NAMES, SPEC, RobotSpec, SpecError

__all__ = ["JOINT_NAMES", "SPEC", "RobotSpec", "SpecError"]
__version__ = "0.1.0"
