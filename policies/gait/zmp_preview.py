"""ZMP preview control of the fixed-height linear inverted pendulum (Kajita et al. 2003).

Per horizontal axis (x and y are independent and share the gains), the cart-table model at
CoM height ``h`` (m) above the ground, sampled every ``dt`` s with piecewise-constant jerk:

    state   x_k = [c, c_dot, c_ddot]           (m, m/s, m/s^2; world frame, one axis)
    input   u_k = jerk of the CoM               (m/s^3)
    output  p_k = c - (h / g) c_ddot            (the ZMP, m)

    x_{k+1} = A x_k + B u_k,  A = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]],
                              B = [dt^3/6, dt^2/2, dt],   p_k = C x_k,  C = [1, 0, -h/g].

The controller is the LQR of the augmented (Katayama) system with state [e_k, dx_k], where
``e_k = p_k - p_ref_k`` is the ZMP error and ``dx_k = x_k - x_{k-1}`` the state increment; the
cost is ``sum Q_y e_k^2 + R du_k^2``, i.e. ZMP tracking (``Q_y``, 1/m^2) against CoM jerk
effort (``R``, s^6/m^2 per step). ``P`` solves the discrete algebraic Riccati equation
(``scipy.linalg.solve_discrete_are``); the control law is

    u_k = -G_i sum_{i<=k} e_i - G_x x_k - sum_{j=1..N} G_p[j] p_ref_{k+j},

with ``N = round(horizon / dt)`` preview gains ``G_p``. Past the end of the plan, the ZMP
reference is padded with its last value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from policies.gait.footsteps import GaitError

GRAVITY = 9.81  # m/s^2


@dataclass(frozen=True)
class LipmTrajectory:
    """CoM motion of the preview controller at ``K`` samples, every ``dt`` s, per axis (x, y).

    ``com``, ``com_vel``, ``com_acc``: (K, 2) m, m/s, m/s^2; ``zmp``: (K, 2) the ZMP of that
    motion, ``c - (h/g) c_ddot`` (m); ``jerk``: (K, 2) the input applied after sample k.
    """

    com: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    zmp: np.ndarray
    jerk: np.ndarray


class ZmpPreviewController:
    """Preview-control gains for one sampling time and CoM height (see the module docstring).

    Args:
        dt: Sampling time, s.
        com_height: CoM height above the ground, m.
        q_y: Weight of the ZMP error, 1/m^2.
        r: Weight of the jerk increment, relative to ``q_y``.
        horizon: Preview time, s (``N = round(horizon / dt)`` future references).
        gravity: m/s^2.
    """

    def __init__(
        self,
        dt: float,
        com_height: float,
        q_y: float = 1.0,
        r: float = 1e-6,
        horizon: float = 1.0,
        gravity: float = GRAVITY,
    ) -> None:
        for name, value in (
            ("dt", dt),
            ("com_height", com_height),
            ("q_y", q_y),
            ("r", r),
            ("horizon", horizon),
        ):
            if not math.isfinite(value) or value <= 0:
                raise GaitError(f"ZMP preview: field {name!r}: expected a finite value > 0, found {value}")
        self.dt, self.com_height, self.q_y, self.r, self.horizon = dt, com_height, q_y, r, horizon
        self.A = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        self.B = np.array([[dt**3 / 6.0], [dt * dt / 2.0], [dt]])
        self.C = np.array([[1.0, 0.0, -com_height / gravity]])
        self.n_preview = max(1, int(round(horizon / dt)))

        # Augmented system: [e, dx] with e the ZMP error.
        a = np.zeros((4, 4))
        a[0, 0] = 1.0
        a[0, 1:] = (self.C @ self.A)[0]
        a[1:, 1:] = self.A
        b = np.vstack([self.C @ self.B, self.B])
        q = np.zeros((4, 4))
        q[0, 0] = q_y
        rr = np.array([[r]])
        p = solve_discrete_are(a, b, q, rr)
        gain_den = rr + b.T @ p @ b
        k = np.linalg.solve(gain_den, b.T @ p @ a)
        self.G_i = float(k[0, 0])
        self.G_x = k[0, 1:].copy()
        a_c = a - b @ k
        e1 = np.array([[1.0], [0.0], [0.0], [0.0]])
        x = -a_c.T @ p @ e1
        preview = np.empty(self.n_preview)
        preview[0] = -self.G_i
        for j in range(1, self.n_preview):
            preview[j] = float(np.linalg.solve(gain_den, b.T @ x)[0, 0])
            x = a_c.T @ x
        self.G_p = preview
        self.P = p

    def run(self, zmp_ref: np.ndarray, com0: np.ndarray) -> LipmTrajectory:
        """Track ``zmp_ref`` (K, 2) m, sampled every ``dt``, starting at rest with the CoM at
        ``com0`` (2,) m; sample k of the result is at time ``k dt``."""
        ref = np.asarray(zmp_ref, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != 2 or len(ref) < 1:
            raise GaitError(f"ZMP preview: field 'zmp_ref': expected shape (K, 2), found {ref.shape}")
        n = self.n_preview
        padded = np.vstack([ref, np.repeat(ref[-1:], n, axis=0)])
        x = np.zeros((3, 2))
        x[0] = np.asarray(com0, dtype=float)
        err_sum = np.zeros(2)
        out = np.empty((len(ref), 4, 2))
        c = self.C[0]
        for k in range(len(ref)):
            zmp = c @ x
            err_sum += zmp - ref[k]
            u = -self.G_i * err_sum - self.G_x @ x - self.G_p @ padded[k + 1 : k + 1 + n]
            out[k, :3] = x
            out[k, 3] = u
            x = self.A @ x + self.B @ u[None, :]
        return LipmTrajectory(
            com=out[:, 0].copy(),
            com_vel=out[:, 1].copy(),
            com_acc=out[:, 2].copy(),
            zmp=out[:, 0] + c[2] * out[:, 2],
            jerk=out[:, 3].copy(),
        )
