"""LeRobot plugin for Handroid: importing it registers ``--policy.type=handroid_grasp_diffusion``
(the grasp diffusion policy) and ``--policy.type=handroid_student`` (the distillation student's
behaviour cloning).

lerobot's scripts (``lerobot-train``, ``lerobot-eval``, ...) import every installed distribution
named ``lerobot_policy_*`` before they parse their arguments; each config class registers itself
with ``PreTrainedConfig.register_subclass`` and lerobot finds the policy class and processors in
the sibling ``modeling_`` / ``processor_`` modules.
"""

from policies.distill.configuration_handroid_student import HandroidStudentConfig
from policies.distill.modeling_handroid_student import HandroidStudentPolicy
from policies.grasp_policy.configuration_handroid_grasp import HandroidGraspDiffusionConfig
from policies.grasp_policy.modeling_handroid_grasp import HandroidGraspDiffusionPolicy

__all__ = [
    "HandroidGraspDiffusionConfig",
    "HandroidGraspDiffusionPolicy",
    "HandroidStudentConfig",
    "HandroidStudentPolicy",
]
