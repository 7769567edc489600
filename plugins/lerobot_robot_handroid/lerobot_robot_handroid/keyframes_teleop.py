"""A keyframe motion as a lerobot teleoperator: the dense trajectory of a keyframe file
(:func:`recorders.keyframes.dense_trajectory`) sampled at the time since the first action, so
that ``lerobot-record --teleop.type=handroid_keyframes`` records an authored motion played on
the robot (or its emulator) into a lerobot dataset."""

from __future__ import annotations

import time
from functools import cached_property

import numpy as np
from lerobot.teleoperators.teleoperator import Teleoperator

from lerobot_robot_handroid.config_handroid import HandroidKeyframesConfig
from lerobot_robot_handroid.handroid import KEYS


class HandroidKeyframes(Teleoperator):
    """A keyframe motion as a lerobot ``Teleoperator`` (``--teleop.type=handroid_keyframes``).

    Args:
        config: the keyframe file and whether to loop it (:class:`HandroidKeyframesConfig`).
    """

    config_class = HandroidKeyframesConfig
    name = "handroid_keyframes"

    def __init__(self, config: HandroidKeyframesConfig) -> None:
        super().__init__(config)
        self.config = config
        self._q: np.ndarray | None = None
        self._t0: float | None = None

    @cached_property
    def action_features(self) -> dict[str, type]:
        """``<joint>.pos`` for the 27 spec joints: position targets (rad, m for the slides)."""
        return dict.fromkeys(KEYS, float)

    @cached_property
    def feedback_features(self) -> dict[str, type]:
        """None: the teleoperator takes no feedback."""
        return {}

    @property
    def is_connected(self) -> bool:
        """Whether the keyframe file is loaded."""
        return self._q is not None

    @property
    def is_calibrated(self) -> bool:
        """Always True: a keyframe file needs no calibration."""
        return True

    def connect(self, calibrate: bool = True) -> None:
        """Load the keyframe file and its dense trajectory; the clock starts at the first action."""
        from recorders.keyframes import KeyframeMotion, dense_trajectory

        motion = KeyframeMotion.load(self.config.file)
        self._times, self._q = dense_trajectory(motion)
        self._t0 = None

    def calibrate(self) -> None:
        """Nothing to calibrate."""

    def configure(self) -> None:
        """Nothing to configure."""

    def get_action(self) -> dict[str, float]:
        """The trajectory's frame at the time since the first call (looped when configured), keyed
        ``<joint>.pos`` (rad / m); raises :class:`HandroidError` before :meth:`connect`."""
        if self._q is None:
            from handroid_data.errors import HandroidError

            raise HandroidError(f"{self}: not connected; call connect() first")
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now
        t = now - self._t0
        end = float(self._times[-1])
        if self.config.loop and end > 0:
            t %= end
        k = int(np.clip(np.searchsorted(self._times, t), 0, len(self._q) - 1))
        return dict(zip(KEYS, (float(v) for v in self._q[k]), strict=True))

    def send_feedback(self, feedback: dict) -> None:
        """No feedback channel."""

    def disconnect(self) -> None:
        """Drop the loaded trajectory."""
        self._q = None
