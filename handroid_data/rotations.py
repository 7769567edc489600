"""Quaternion arithmetic on numpy arrays (wxyz, the project's order; shapes (..., 4))."""

from __future__ import annotations

import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of wxyz quaternions, shapes (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    """The conjugate of wxyz quaternions (..., 4): the inverse rotation of unit ones.

    Args:
        q: quaternions, scalar first, last axis of size 4.
    """
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def rotation_vector(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, rad) of unit wxyz quaternions (..., 4); angle in [0, pi]."""
    q = np.where(q[..., :1] < 0.0, -q, q)
    vec = q[..., 1:]
    sin_half = np.linalg.norm(vec, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sin_half, q[..., :1])
    scale = np.where(sin_half > 1e-12, angle / np.maximum(sin_half, 1e-12), 2.0)
    return vec * scale


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of wxyz quaternions ``(..., 4)`` (normalised here)."""
    q = np.asarray(q, np.float64)
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_to_quat(rot: np.ndarray) -> np.ndarray:
    """The unit wxyz quaternion (4,) of a rotation matrix (3, 3) (mujoco's ``mju_mat2Quat``)."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, np.float64).reshape(9))
    return q


def quat_apply(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit wxyz quaternions ``q`` (..., 4)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_apply_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by the inverse of unit wxyz quaternions ``q`` (..., 4):
    world-frame vectors into the frame that ``q`` rotates to the world."""
    return quat_apply(quat_conj(q), v)


def yaw_quat(q: np.ndarray) -> np.ndarray:
    """The rotation about world z (wxyz, (..., 4)) of the heading of unit quaternions ``q``:
    the yaw of each frame's x axis projected on the ground plane."""
    x = quat_apply(q, np.broadcast_to(np.array([1.0, 0.0, 0.0]), q[..., 1:].shape))
    half = 0.5 * np.arctan2(x[..., 1], x[..., 0])
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], axis=-1)


def quat_angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of unit wxyz quaternions (..., 4)."""
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


def matrix_6d(q: np.ndarray) -> np.ndarray:
    """The first two columns of the rotation matrix of ``q`` (..., 4), flattened (..., 6): a
    continuous orientation feature for networks."""
    mat = quat_to_matrix(q)
    return mat[..., :, :2].reshape(*q.shape[:-1], 6)
