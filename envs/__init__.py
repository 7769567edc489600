"""MuJoCo models, the servo model, the ``Robot`` interface and task environments."""

from envs.scenes import SCENES, build_scene, load_model

__all__ = ["SCENES", "build_scene", "load_model"]
