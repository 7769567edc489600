"""What a loop that records an episode calls: the :class:`EpisodeSink` protocol.

:class:`handroid_data.episode_writer.EpisodeWriter` implements it (MCAP); anything with these
methods can stand in (a test double, a live viewer). Times are seconds since the episode's start;
joint arrays are in spec order (27) or the arm's (7); poses in the robot base frame, positions m,
quaternions wxyz; IMU readings in the sensor frame.
"""

from __future__ import annotations

from typing import Any, Protocol


class EpisodeSink(Protocol):
    """Where the teleop loop, keyframe playback and policy rollouts send what they log."""

    def log_joint_states(self, t: float, position: Any, velocity: Any, effort: Any) -> None:
        """Measured Handroid joints (27): rad / m, rad/s / m/s, N*m / N."""

    def log_joint_commands(self, t: float, position: Any) -> None:
        """Handroid position targets (27), rad / m."""

    def log_arm_joint_states(self, t: float, position: Any, velocity: Any, effort: Any) -> None:
        """Measured arm joints (7)."""

    def log_arm_joint_commands(self, t: float, position: Any) -> None:
        """Arm position targets (7), rad."""

    def log_pose(self, topic: str, t: float, position_xyz: Any, quat_wxyz: Any, frame_id: str = ...) -> None:
        """A pose on ``topic`` (``/ee/pose``, ``/ee/target``, ``/object/pose``)."""

    def log_points(self, t: float, points: Any, frame_id: str = ...) -> None:
        """The object's surface cloud (N, 3), m."""

    def log_operator_hand(self, t: float, keypoints: Any, wrist: Any, valid: bool) -> None:
        """The operator hand as tracked: 21 keypoints in the wrist frame, the wrist pose (4, 4)."""

    def log_imu(
        self, name: str, t: float, quat_wxyz: Any, angular_velocity: Any, linear_acceleration: Any
    ) -> None:
        """IMU ``name``: orientation, rad/s, m/s^2."""

    def log_velocity_command(self, t: float, command: Any) -> None:
        """A humanoid velocity command: vx, vy (m/s), yaw rate (rad/s), heading frame."""

    def log_teacher_joint_commands(self, t: float, position: Any) -> None:
        """A teacher policy's position targets (27) for the state logged at ``t``, rad / m."""

    def log_event(self, t: float, kind: str, **fields: Any) -> None:
        """An episode event (``docs/recording_format.md`` §3)."""
