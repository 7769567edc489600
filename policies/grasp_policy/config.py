"""The grasp diffusion policy's hyper-parameters, as one dataclass with named presets.

Frames and units: states and actions are joint positions (rad / m, the dataset's
``observation.state`` / ``action`` layout: arm 7 then Handroid 27); point clouds are in the arm
base frame (m). The cloud is centred on its mean; the centre, ``(c - cloud_center_ref) /
cloud_center_scale``, is an extra conditioning feature, and the centred points are divided by
``cloud_scale`` before the encoder.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from handroid_data.errors import HandroidError
from policies.grasp_policy.flange_space import ARM_DOF, FLANGE_DIM

ACTION_SPACES = ("joint", "flange")
FLANGE_FRAMES = ("start", "current")
PREDICTION_TYPES = ("sample", "epsilon")


class GraspConfigError(HandroidError):
    """Raised for a bad grasp-policy configuration (field, expected, got)."""


@dataclass
class GraspPolicyConfig:
    """Model, diffusion and training settings. Defaults follow the paper (n_obs 2, n_action 8).

    The comments say what each option does; what each scored goes stale with the next retrain,
    so it is kept with the runs: the README's "Training the diffusion grasp policy" (what moved
    the success rate, option by option) and ``benchmarks/results/``.
    """

    # windows (frames at the dataset's fps)
    n_obs: int = 2
    horizon: int = 16
    n_action: int = 8
    state_dim: int = 34
    action_dim: int = 34
    n_points: int = 512
    # observation encoders
    encoder: str = "pointnet2"  # "pointnet2" (PointNet++) or "pointnet" (single stage)
    cloud_feature_dim: int = 128
    proprio_feature_dim: int = 64
    proprio_hidden: int = 128
    sa_centres: tuple[int, ...] = (64, 16)  # PointNet++ set-abstraction centres per stage
    sa_radii: tuple[float, ...] = (0.03, 0.07)  # m, ball-query radii (before cloud_scale)
    sa_neighbours: tuple[int, ...] = (16, 16)
    sa_mlps: tuple[tuple[int, ...], ...] = ((32, 64), (64, 128))
    pointnet_mlp: tuple[int, ...] = (64, 128, 256)
    cloud_scale: float = 0.1  # m: centred points are divided by this
    cloud_center_ref: tuple[float, float, float] = (0.5, 0.0, 0.05)  # m, base frame
    cloud_center_scale: float = 0.05  # m
    # noise model
    down_dims: tuple[int, ...] = (64, 128)
    kernel_size: int = 5
    n_groups: int = 8
    step_embed_dim: int = 64
    # diffusion
    num_train_timesteps: int = 100
    num_inference_steps: int = 10  # DDIM steps at deployment
    beta_schedule: str = "squaredcos_cap_v2"
    # "sample": predict the clean chunk (as DP3 does); "epsilon": the noise
    prediction_type: str = "sample"
    clip_sample: bool = True
    # "flange": the network models the flange pose the arm's joint targets command, relative to
    # the object cloud's centre (:mod:`policies.grasp_policy.flange_space`), turned back into
    # joint targets by IK at deployment; "joint": the seven arm joint targets themselves
    action_space: str = "flange"
    # flange space: the point the flange positions are relative to. "start": the cloud centre at
    # the episode's first frame (where the object stood), and the object's displacement from
    # there is one more conditioning feature; "current": the current frame's centre, which moves
    # with a held object, so that an error in the relative target drags the object and the target
    # with it
    flange_frame: str = "start"
    # flange space, flange_frame "start": express each window in the frame turned about the base
    # z axis (fr3_joint1's) by the anchor's bearing atan2(y, x), so that the object lies on that
    # frame's x axis (:func:`policies.grasp_policy.augment.turn_about_base`: cloud, joint 1,
    # flange poses); the task's symmetry about joint 1 is then built in, and the object's yaw
    # relative to its bearing (which decides the glove box's thumb side) is the yaw the encoder sees
    radial_frame: bool = False
    # training
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-6
    warmup_steps: int = 200
    steps: int = 6000
    ema_decay: float = 0.995
    checkpoint_every: int = 1000
    min_range: float = 1e-3  # state/action min-max ranges narrower than this are widened (rad / m)
    successful_only: bool = True  # train on the episodes labelled successful in the sidecar
    # rad: each training window is turned about the arm base's vertical axis by an angle drawn
    # from [-turn_augment, turn_augment] (:mod:`policies.grasp_policy.augment`); 0 turns nothing
    turn_augment: float = 0.0
    # m: with > 0 each training window's cloud is a bootstrap of its points jittered by this
    # (:func:`policies.grasp_policy.augment.resample_cloud`); 0: the recorded cloud as it is
    cloud_jitter: float = 0.0
    # mm / deg: with > 0 each training window's cloud and anchor are moved rigidly by a drawn
    # pose-estimate error of this standard deviation per base axis (translation / rotation
    # vector; :func:`policies.grasp_policy.augment.pose_estimate_error`), as a FoundationPose
    # estimate misplaces the mesh at deployment (``handroid train grasp --randomize``); 0: none
    pose_error_mm: float = 0.0
    pose_error_deg: float = 0.0
    # frames: with N > 0 the episode's clock (control steps since the start, the dataset's
    # frame_index, capped at N) is one more proprioceptive input per frame, so that the policy
    # knows how far along the grasp it is where the state alone does not say (the arm at rest
    # while the hand closes, the hand pre-shaped on the way down); 0: no clock (the paper's inputs)
    clock_frames: int = 0
    # weight of an auxiliary loss in training: a linear head on the cloud feature (and centre)
    # names the episode's task (which object), cross-entropy; deployment reads no task. 0: none
    task_loss_weight: float = 0.0
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in (
            "n_obs",
            "horizon",
            "n_action",
            "state_dim",
            "action_dim",
            "n_points",
            "batch_size",
            "steps",
            "checkpoint_every",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise GraspConfigError(f"GraspPolicyConfig.{name}: expected an integer >= 1, got {value!r}")
        if not (math.isfinite(self.lr) and self.lr > 0.0):
            raise GraspConfigError(
                f"GraspPolicyConfig.lr: expected a finite learning rate > 0, got {self.lr!r}"
            )
        if self.encoder not in ("pointnet2", "pointnet"):
            raise GraspConfigError(
                f"GraspPolicyConfig.encoder: expected 'pointnet2' or 'pointnet', got {self.encoder!r}"
            )
        if self.prediction_type not in PREDICTION_TYPES:
            raise GraspConfigError(
                f"GraspPolicyConfig.prediction_type: expected one of {list(PREDICTION_TYPES)}, "
                f"got {self.prediction_type!r}"
            )
        if self.action_space not in ACTION_SPACES:
            raise GraspConfigError(
                f"GraspPolicyConfig.action_space: expected one of {list(ACTION_SPACES)}, "
                f"got {self.action_space!r}"
            )
        if (
            isinstance(self.clock_frames, bool)
            or not isinstance(self.clock_frames, int)
            or self.clock_frames < 0
        ):
            raise GraspConfigError(
                f"GraspPolicyConfig.clock_frames: expected an integer >= 0, got {self.clock_frames!r}"
            )
        if not self.task_loss_weight >= 0.0:
            raise GraspConfigError(
                f"GraspPolicyConfig.task_loss_weight: expected a weight >= 0, got {self.task_loss_weight!r}"
            )
        if self.flange_frame not in FLANGE_FRAMES:
            raise GraspConfigError(
                f"GraspPolicyConfig.flange_frame: expected one of {list(FLANGE_FRAMES)}, "
                f"got {self.flange_frame!r}"
            )
        if self.radial_frame and not self.uses_anchor:
            raise GraspConfigError(
                "GraspPolicyConfig.radial_frame: expected action_space 'flange' with flange_frame 'start', "
                f"got {self.action_space!r} with {self.flange_frame!r}"
            )
        if not 0.0 <= self.turn_augment <= math.pi:
            raise GraspConfigError(
                f"GraspPolicyConfig.turn_augment: expected an angle in [0, pi] rad, got {self.turn_augment!r}"
            )
        if not 0.0 <= self.cloud_jitter <= 0.01:
            raise GraspConfigError(
                "GraspPolicyConfig.cloud_jitter: expected a distance in [0, 0.01] m, "
                f"got {self.cloud_jitter!r}"
            )
        for name, top in (("pose_error_mm", 50.0), ("pose_error_deg", 45.0)):
            value = getattr(self, name)
            if not 0.0 <= value <= top:
                raise GraspConfigError(
                    f"GraspPolicyConfig.{name}: expected a value in [0, {top:g}], got {value!r}"
                )
        if self.n_action > self.horizon - self.n_obs + 1:
            raise GraspConfigError(
                f"GraspPolicyConfig.n_action: expected <= horizon - n_obs + 1 = "
                f"{self.horizon - self.n_obs + 1}, got {self.n_action}"
            )
        stride = 2 ** (len(self.down_dims) - 1)
        if self.horizon % stride:
            raise GraspConfigError(
                f"GraspPolicyConfig.horizon: expected a multiple of {stride} for {len(self.down_dims)} "
                f"U-Net levels, got {self.horizon}"
            )
        if not len(self.sa_centres) == len(self.sa_radii) == len(self.sa_neighbours) == len(self.sa_mlps):
            raise GraspConfigError(
                "GraspPolicyConfig.sa_*: expected sa_centres, sa_radii, sa_neighbours, sa_mlps of one length"
            )

    @property
    def net_state_dim(self) -> int:
        """Per-frame proprioceptive input of the network: the state, plus the flange pose (9) in
        flange space, plus the clock (1) with ``clock_frames``."""
        return (
            self.state_dim + (FLANGE_DIM if self.action_space == "flange" else 0) + int(self.clock_frames > 0)
        )

    @property
    def uses_anchor(self) -> bool:
        """Whether flange positions are relative to the episode's first cloud centre."""
        return self.action_space == "flange" and self.flange_frame == "start"

    @property
    def net_action_dim(self) -> int:
        """What the network models per step: the action, or in flange space the flange pose (9)
        in place of the seven arm joints."""
        return self.action_dim + (FLANGE_DIM - ARM_DOF if self.action_space == "flange" else 0)

    def to_dict(self) -> dict[str, Any]:
        """The config as a JSON-ready dict (tuples become lists in JSON)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GraspPolicyConfig:
        """The config saved by :meth:`to_dict`; fields a checkpoint predates take their old
        behaviour; raises :class:`GraspConfigError` for an unknown field."""
        # checkpoints saved before a field existed: its old behaviour ("relative_actions" was removed)
        saved = {k: v for k, v in data.items() if k != "relative_actions"}
        old = {
            "action_space": "joint",
            "turn_augment": 0.0,
            "clock_frames": 0,
            "task_loss_weight": 0.0,
            "flange_frame": "current",
            "radial_frame": False,
            "cloud_jitter": 0.0,
            "pose_error_mm": 0.0,
            "pose_error_deg": 0.0,
        }
        data = {**old, **saved}
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise GraspConfigError(f"grasp policy config: unknown fields {unknown}")
        kwargs = {}
        for key, value in data.items():
            if isinstance(value, list):  # JSON gives lists where the dataclass has tuples
                value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
            kwargs[key] = value
        return cls(**kwargs)


PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "light": {"encoder": "pointnet", "pointnet_mlp": (64, 128, 128)},
    "tiny": {  # tests: a few thousand parameters, a fraction of a millisecond per forward
        "encoder": "pointnet2",
        "cloud_feature_dim": 16,
        "proprio_feature_dim": 16,
        "proprio_hidden": 32,
        "sa_centres": (16, 4),
        "sa_neighbours": (8, 4),
        "sa_mlps": ((16,), (16,)),
        "down_dims": (16, 32),
        "n_groups": 4,
        "step_embed_dim": 16,
        "batch_size": 32,
        "warmup_steps": 10,
        "checkpoint_every": 100,
        "successful_only": False,
    },
}


def make_config(name: str = "default", **overrides: Any) -> GraspPolicyConfig:
    """The preset ``name`` (``default``, ``light``, ``tiny``) with ``overrides`` applied."""
    if name not in PRESETS:
        raise GraspConfigError(f"config: expected one of {sorted(PRESETS)}, got {name!r}")
    return GraspPolicyConfig(**{**PRESETS[name], **overrides})
