"""Pre/post-processors of the LeRobot grasp policy: lerobot's default pipeline with two changes.

The default pipeline: rename, batch dim, device, ``NormalizerProcessorStep``;
``UnnormalizerProcessorStep``, cpu. The changes:

* only ``observation.state`` and ``action`` are normalised (min-max to [-1, 1]); the point
  cloud stays in metres in the base frame (the model centres it itself; per-point min-max
  statistics would scramble the geometry);
* state and action ranges narrower than ``config.min_range`` are widened first
  (:func:`policies.grasp_policy.normalizer.widened_stats`), as the native trainer does.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    NormalizerProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    RenameObservationsProcessorStep,
    UnnormalizerProcessorStep,
)
from lerobot.processor.factory import make_policy_processor_pipelines

from handroid_data.feature_keys import ACTION, STATE
from handroid_data.lerobot_compat import LeRobotDataset  # noqa: F401  (lerobot, imported quietly)
from policies.grasp_policy.configuration_handroid_grasp import HandroidGraspDiffusionConfig
from policies.grasp_policy.normalizer import widened_stats


def _widen(stats: dict[str, dict[str, Any]] | None, min_range: float) -> dict[str, dict[str, Any]] | None:
    if stats is None:
        return None

    def as_array(v: Any) -> np.ndarray:
        return v.detach().cpu().numpy() if isinstance(v, torch.Tensor) else np.asarray(v)

    plain = {k: {s: as_array(v) for s, v in stats[k].items()} for k in (STATE, ACTION) if k in stats}
    wide = widened_stats(plain, min_range)
    return {k: {**stats[k], **{s: torch.as_tensor(v) for s, v in wide[k].items()}} for k in wide}


def make_handroid_grasp_diffusion_pre_post_processors(
    config: HandroidGraspDiffusionConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The processor pair for ``config`` with ``dataset_stats`` (lerobot's ``meta/stats.json``)."""
    stats = _widen(dataset_stats, config.min_range)
    normalized = {
        k: v for k, v in {**config.input_features, **config.output_features}.items() if k in (STATE, ACTION)
    }
    return make_policy_processor_pipelines(
        input_steps=[
            RenameObservationsProcessorStep(rename_map={}),
            AddBatchDimensionProcessorStep(),
            DeviceProcessorStep(device=config.device),
            NormalizerProcessorStep(features=normalized, norm_map=config.normalization_mapping, stats=stats),
        ],
        output_steps=[
            UnnormalizerProcessorStep(
                features=config.output_features, norm_map=config.normalization_mapping, stats=stats
            ),
            DeviceProcessorStep(device="cpu"),
        ],
    )
