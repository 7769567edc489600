"""Foot trajectories on the contact schedule, swing phases included.

Frames and units: world frame, m, rad. Each foot's pose is its sole site: position (x, y, z)
with z the sole height above the ground plane of the plan, and yaw about world z (the sole
stays parallel to the ground). A stance foot stays exactly where it was placed.

A swing over phase time ``tau = (t - t_start) / T_ss`` in [0, 1] moves the foot from its
lift-off to its touch-down footstep with

    horizontal and yaw:  s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5     (minimum jerk)
    height:              z(tau) = z_max 64 tau^3 (1 - tau)^3          (peak z_max at tau = 1/2)

Both have zero velocity and zero acceleration at lift-off and touch-down, so the foot
trajectory is smooth in position, velocity and acceleration across the phase boundaries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from policies.gait.footsteps import ContactSchedule, Side


def min_jerk(tau: float) -> tuple[float, float]:
    """``s(tau)`` and ``ds/dtau`` of the minimum-jerk blend, ``tau`` clipped to [0, 1]."""
    t = min(1.0, max(0.0, tau))
    return 10 * t**3 - 15 * t**4 + 6 * t**5, 30 * t**2 - 60 * t**3 + 30 * t**4


def lift(tau: float) -> tuple[float, float]:
    """Normalised swing height ``64 tau^3 (1 - tau)^3`` (peak 1) and its ``tau`` derivative."""
    t = min(1.0, max(0.0, tau))
    return 64 * t**3 * (1 - t) ** 3, 192 * t**2 * (1 - t) ** 2 * (1 - 2 * t)


def _unwrap_to(yaw: float, reference: float) -> float:
    """``yaw`` shifted by a multiple of 2 pi to lie within pi of ``reference``."""
    return reference + (yaw - reference + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class FootTrajectory:
    """Both feet at ``K`` samples: columns (left, right).

    ``pos``: (K, 2, 3) sole-site positions, m; ``vel``: (K, 2, 3) m/s; ``yaw``: (K, 2) rad,
    continuous over time (not wrapped); ``yaw_rate``: (K, 2) rad/s.
    """

    pos: np.ndarray
    vel: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray


def foot_trajectory(
    schedule: ContactSchedule, times: np.ndarray, step_height: float, ground_z: float = 0.0
) -> FootTrajectory:
    """Sole poses of both feet at ``times`` (s); ``step_height`` is the swing's peak (m)
    above ``ground_z`` (the sole height when standing, m)."""
    k_n = len(times)
    pos = np.zeros((k_n, 2, 3))
    vel = np.zeros((k_n, 2, 3))
    yaw = np.zeros((k_n, 2))
    yaw_rate = np.zeros((k_n, 2))
    pos[:, :, 2] = ground_z
    for k, t in enumerate(times):
        phase = schedule.phases[schedule.phase_at(float(t))]
        for col, side in enumerate((Side.LEFT, Side.RIGHT)):
            end = phase.foot(side)
            if phase.swing is not side:
                pos[k, col, :2] = end.xy
                yaw[k, col] = end.yaw
                continue
            start = phase.lift_off
            assert start is not None
            tau = (float(t) - phase.start) / phase.duration
            s, ds = min_jerk(tau)
            h, dh = lift(tau)
            yaw_end = _unwrap_to(end.yaw, start.yaw)
            pos[k, col, :2] = start.xy + s * (end.xy - start.xy)
            pos[k, col, 2] = ground_z + step_height * h
            vel[k, col, :2] = ds / phase.duration * (end.xy - start.xy)
            vel[k, col, 2] = step_height * dh / phase.duration
            yaw[k, col] = start.yaw + s * (yaw_end - start.yaw)
            yaw_rate[k, col] = ds / phase.duration * (yaw_end - start.yaw)
    yaw = np.unwrap(yaw, axis=0)
    return FootTrajectory(pos, vel, yaw, yaw_rate)
