"""LeRobot plugin for Handroid: importing it registers ``--policy.type=handroid_grasp_diffusion``.

lerobot's scripts (``lerobot-train``, ``lerobot-eval``, ...) import every installed distribution
named ``lerobot_policy_*`` before they parse their arguments; the config class registers itself
with ``PreTrainedConfig.register_subclass`` and lerobot finds the policy class and processors in
the sibling ``modeling_`` / ``processor_`` modules.
"""

from policies.grasp_policy.configuration_handroid_grasp import HandroidGraspDiffusionConfig
from policies.grasp_policy.modeling_handroid_grasp import HandroidGraspDiffusionPolicy

__all__ = ["HandroidGraspDiffusionConfig", "HandroidGraspDiffusionPolicy"]
