"""The diffusion grasp policy (paper appendix, "Dexterous grasping policy").

Object point cloud (PointNet++ or PointNet) + proprioceptive history (MLP) condition a FiLM 1-D
U-Net noise model (DDPM training, DDIM sampling) that predicts joint-target chunks. Modules:
``config`` (hyper-parameters), ``encoders``, ``unet``, ``diffusion`` (the core), ``normalizer``,
``model`` (native checkpoint), ``training`` (``handroid train grasp``), ``ensembling`` and
``controller`` (deployment), ``rollout`` (episodes in ``Handroid/Grasp-v0``), and the LeRobot
policy type ``handroid_grasp_diffusion`` (``configuration_/modeling_/processor_handroid_grasp``).

Two pairs of names look alike; the second of each is the LeRobot-facing adapter:

- ``config`` holds :class:`~policies.grasp_policy.config.GraspPolicyConfig`, the project's own
  settings (the CLI, the native trainer and checkpoints use it).
  ``configuration_handroid_grasp`` is lerobot's ``PreTrainedConfig`` subclass
  (``--policy.type=handroid_grasp_diffusion``): its fields pick a ``GraspPolicyConfig`` preset
  and override a few of its fields (``core_config``), plus lerobot's optimiser and scheduler
  presets; the network itself is always described by a ``GraspPolicyConfig``.
- ``model`` holds :class:`~policies.grasp_policy.model.GraspPolicyModel`, the native policy:
  normaliser + diffusion core, raw observations in and raw joint targets out, saved as
  ``config.json`` + ``model.safetensors`` (what ``handroid train grasp`` writes and ``handroid
  eval grasp`` loads). ``modeling_handroid_grasp`` is lerobot's ``PreTrainedPolicy`` around the
  same diffusion core, for ``lerobot-train``: normalisation by lerobot's processors
  (``processor_handroid_grasp``), joint action space only.

The ``configuration_`` / ``modeling_`` / ``processor_`` prefixes are lerobot's naming convention,
by which its factory finds the three modules of a policy type, so those names stay as they are.
"""
