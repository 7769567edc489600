"""The diffusion grasp policy (paper appendix, "Dexterous grasping policy").

Object point cloud (PointNet++ or PointNet) + proprioceptive history (MLP) condition a FiLM 1-D
U-Net noise model (DDPM training, DDIM sampling) that predicts joint-target chunks. Modules:
``config`` (hyper-parameters), ``encoders``, ``unet``, ``diffusion`` (the core), ``normalizer``,
``model`` (native checkpoint), ``training`` (``handroid train grasp``), ``ensembling`` and
``controller`` (deployment), ``rollout`` (episodes in ``Handroid/Grasp-v0``), and the LeRobot
policy type ``handroid_grasp_diffusion`` (``configuration_/modeling_/processor_handroid_grasp``).
"""
