"""Pre/post-processors of the LeRobot distillation student: lerobot's default pipeline with
identity normalisation.

The default pipeline: rename, batch dim, device, ``NormalizerProcessorStep``;
``UnnormalizerProcessorStep``, cpu. The student's network normalises its own input and output
(:mod:`policies.distill.modeling_handroid_student`), so the (un)normaliser steps are kept, for
lerobot's checkpoint overrides to find them, but with ``config.normalization_mapping``
identity for every feature type they pass the values through: the policy sees the dataset's
units (rad, m, s) and returns targets in rad / m. The batch's ``timestamp`` (the gait clock's
input) and ``*_is_pad`` flags pass through as complementary data.
"""

from __future__ import annotations

from typing import Any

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

from handroid_data.lerobot_compat import LeRobotDataset  # noqa: F401  (lerobot, imported quietly)
from policies.distill.configuration_handroid_student import HandroidStudentConfig


def make_handroid_student_pre_post_processors(
    config: HandroidStudentConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The processor pair for ``config`` (``dataset_stats``: lerobot's ``meta/stats.json``,
    kept by the identity (un)normaliser steps, not applied)."""
    features = {**config.input_features, **config.output_features}
    return make_policy_processor_pipelines(
        input_steps=[
            RenameObservationsProcessorStep(rename_map={}),
            AddBatchDimensionProcessorStep(),
            DeviceProcessorStep(device=config.device),
            NormalizerProcessorStep(
                features=features, norm_map=config.normalization_mapping, stats=dataset_stats
            ),
        ],
        output_steps=[
            UnnormalizerProcessorStep(
                features=config.output_features, norm_map=config.normalization_mapping, stats=dataset_stats
            ),
            DeviceProcessorStep(device="cpu"),
        ],
    )
