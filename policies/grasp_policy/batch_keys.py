"""Keys of a grasp-policy batch beyond the dataset's features (those are
:mod:`handroid_data.feature_keys`: the state, the action and the point cloud).

A training batch is a :class:`~handroid_data.window_loader.WindowDataset` window dict; the
model's observation dict uses the same keys. The flange, clock and anchor entries are derived
from recorded features by :mod:`policies.grasp_policy.training` when the configuration asks for
them. Both the model
(:mod:`policies.grasp_policy.model`) and the augmentation (:mod:`policies.grasp_policy.augment`)
read them, so they live here, below both.
"""

from __future__ import annotations

FLANGE_STATE, FLANGE_ACTION = "observation.flange", "action.flange"
"""Derived (:mod:`policies.grasp_policy.flange_space`): measured and commanded flange poses
``(..., 9)`` (position m, two rotation columns), base frame."""
CLOCK = "observation.clock"
"""Derived: ``frame_index`` (control steps since the episode start), capped at ``clock_frames``
(:class:`~policies.grasp_policy.config.GraspPolicyConfig`)."""
ANCHOR = "observation.anchor"
"""Derived: the cloud centre ``(..., 3)`` (m, base frame) at the episode's first frame
(``flange_frame`` "start")."""
TASK = "task_index"
"""The LeRobot task index of the window's episode (the auxiliary task head's label)."""
