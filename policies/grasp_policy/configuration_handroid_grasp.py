"""The grasp diffusion policy as a LeRobot policy type: ``--policy.type=handroid_grasp_diffusion``.

Registered with ``PreTrainedConfig.register_subclass``; lerobot finds the policy class in the
sibling ``modeling_handroid_grasp`` module and the processors in ``processor_handroid_grasp``
by its naming convention. Inputs: ``observation.state`` (arm + Handroid joints, rad / m) and
``observation.point_cloud`` (512, 3) in the arm base frame (m); output ``action`` (joint
targets). The network hyper-parameters are those of :class:`GraspPolicyConfig` (preset
``preset``, then the fields below).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamWConfig, DiffuserSchedulerConfig

from handroid_data.feature_keys import POINT_CLOUD, STATE
from handroid_data.lerobot_compat import LeRobotDataset  # noqa: F401  (lerobot, imported quietly)
from policies.grasp_policy.config import GraspConfigError, GraspPolicyConfig, make_config

POLICY_TYPE = "handroid_grasp_diffusion"


@PreTrainedConfig.register_subclass(POLICY_TYPE)
@dataclass
class HandroidGraspDiffusionConfig(PreTrainedConfig):
    """LeRobot config of the Handroid grasp diffusion policy (n_obs 2, horizon 16, n_action 8)."""

    n_obs_steps: int = 2
    horizon: int = 16
    n_action_steps: int = 8
    preset: str = "default"  # GraspPolicyConfig preset: default (PointNet++), light (PointNet), tiny
    encoder: str | None = None  # overrides the preset's cloud encoder when set
    down_dims: tuple[int, ...] | None = None  # overrides the preset's U-Net widths when set
    num_inference_steps: int = 10  # DDIM steps
    # m: training clouds resampled (a bootstrap of their points) and jittered by this; 0: as recorded
    cloud_jitter: float = 0.0
    min_range: float = 1e-3  # rad / m: narrower min-max ranges are widened before normalising
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.MIN_MAX,
        }
    )
    optimizer_lr: float = 1e-3
    optimizer_weight_decay: float = 1e-6
    scheduler_warmup_steps: int = 200

    def __post_init__(self) -> None:
        super().__post_init__()
        self.core_config(34, 34)  # validates the combination early

    def core_config(self, state_dim: int, action_dim: int) -> GraspPolicyConfig:
        """The :class:`GraspPolicyConfig` these settings describe."""
        overrides = {
            "n_obs": self.n_obs_steps,
            "horizon": self.horizon,
            "n_action": self.n_action_steps,
            "num_inference_steps": self.num_inference_steps,
            "min_range": self.min_range,
            "cloud_jitter": self.cloud_jitter,
            "state_dim": state_dim,
            "action_dim": action_dim,
            "action_space": "joint",  # lerobot's processors normalise the dataset's joint-space action
        }
        if self.encoder is not None:
            overrides["encoder"] = self.encoder
        if self.down_dims is not None:
            overrides["down_dims"] = tuple(self.down_dims)
        return make_config(self.preset, **overrides)

    def get_optimizer_preset(self) -> AdamWConfig:
        """AdamW at ``optimizer_lr`` with ``optimizer_weight_decay``."""
        return AdamWConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> DiffuserSchedulerConfig:
        """Cosine learning-rate schedule after ``scheduler_warmup_steps`` of warm-up."""
        return DiffuserSchedulerConfig(name="cosine", num_warmup_steps=self.scheduler_warmup_steps)

    def validate_features(self) -> None:
        """Raise :class:`GraspConfigError` unless the inputs hold ``observation.state`` and an
        ``observation.point_cloud`` of shape (N, 3)."""
        for key in (STATE, POINT_CLOUD):
            if key not in self.input_features:
                raise GraspConfigError(
                    f"{POLICY_TYPE} input_features: expected {key!r}, got {sorted(self.input_features)}"
                )
        shape = tuple(self.input_features[POINT_CLOUD].shape)
        if len(shape) != 2 or shape[1] != 3:
            raise GraspConfigError(f"{POLICY_TYPE} {POINT_CLOUD}: expected shape (N, 3), got {shape}")

    @property
    def observation_delta_indices(self) -> list[int]:
        """Observation frames relative to the current one: the ``n_obs_steps`` latest,
        ``1 - n_obs_steps`` .. 0."""
        return list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int]:
        """Action frames relative to the current one: ``horizon`` frames from the oldest
        observation's on."""
        return list(range(1 - self.n_obs_steps, 1 - self.n_obs_steps + self.horizon))

    @property
    def reward_delta_indices(self) -> None:
        """None: the policy uses no reward."""
        return None
