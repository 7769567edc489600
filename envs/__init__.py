"""MuJoCo models, the servo model, the ``Robot`` interface and task environments."""

import gymnasium as _gym

from envs.scenes import SCENES, build_scene, load_model

# Registered here so that `import envs; gymnasium.make("Handroid/Grasp-v0")` works; the module
# is imported by gymnasium only when the env is made.
if "Handroid/Grasp-v0" not in _gym.registry:
    _gym.register(id="Handroid/Grasp-v0", entry_point="envs.grasp_env:GraspEnv")

__all__ = ["SCENES", "build_scene", "load_model"]
