"""Support polygons and the desired ZMP of a contact schedule.

All points are (x, y) in the world frame, m. A foot's support polygon is its sole box (the
foot geom ``m3_roll_geom`` / ``m4_roll_geom``) at the foot's planned pose; in double support
the polygon is the convex hull of both soles. Polygons are counter-clockwise vertex arrays.

Desired ZMP (classic piecewise-linear pattern): in single support, the stance sole's centre;
in double support between steps, a straight line from the previous stance sole's centre to
the next one's (inside the hull of the two soles); in the initial stance it holds the
starting CoM projection for the first half, then moves to the first stance foot; in the
final stance it moves to the midpoint of the two soles over ``T_ds`` and stays there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from policies.gait.footsteps import ContactSchedule, Footstep, GaitError, Side


@dataclass(frozen=True)
class SoleBox:
    """A sole in its foot frame (the sole site): half length along the toe (x), half width (y)
    and the box centre's (x, y) offset from the site, m."""

    half_length: float
    half_width: float
    offset: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def from_model(cls, model: mujoco.MjModel, geom: str = "m3_roll_geom", site: str = "tip_m3") -> SoleBox:
        """The box of ``geom`` seen from ``site`` (both on the same foot body)."""
        g, s = model.geom(geom), model.site(site)
        if model.geom_bodyid[g.id] != model.site_bodyid[s.id]:
            raise GaitError(f"geom, site: expected one body, got {geom!r} and {site!r} on different ones")
        site_rot = np.zeros(9)
        mujoco.mju_quat2Mat(site_rot, s.quat)
        offset = site_rot.reshape(3, 3).T @ (g.pos - s.pos)
        return cls(float(g.size[0]), float(g.size[1]), (float(offset[0]), float(offset[1])))

    def corners(self, step: Footstep) -> np.ndarray:
        """The four sole corners (4, 2), counter-clockwise, with the foot at ``step``."""
        c, s = math.cos(step.yaw), math.sin(step.yaw)
        rot = np.array([[c, -s], [s, c]])
        local = np.array(self.offset) + np.array(
            [
                [-self.half_length, -self.half_width],
                [self.half_length, -self.half_width],
                [self.half_length, self.half_width],
                [-self.half_length, self.half_width],
            ]
        )
        return step.xy + local @ rot.T

    def centre(self, step: Footstep) -> np.ndarray:
        """World (x, y) of the sole box centre with the foot at ``step``."""
        c, s = math.cos(step.yaw), math.sin(step.yaw)
        return step.xy + np.array(
            [c * self.offset[0] - s * self.offset[1], s * self.offset[0] + c * self.offset[1]]
        )


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of points (N, 2)."""
    pts = sorted(map(tuple, np.asarray(points, dtype=float)))

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_margin(point: np.ndarray, polygon: np.ndarray) -> float:
    """Signed distance (m) from ``point`` (2,) to the edges of a convex counter-clockwise
    ``polygon`` (N, 2): positive inside (the distance to the nearest edge), negative outside."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    edge = b - a
    normal = np.stack([-edge[:, 1], edge[:, 0]], axis=1) / np.linalg.norm(edge, axis=1, keepdims=True)
    return float(np.min(np.sum((np.asarray(point) - a) * normal, axis=1)))


def support_polygon(schedule: ContactSchedule, sole: SoleBox, t: float) -> np.ndarray:
    """The support polygon (N, 2) at time ``t`` (s): the stance sole, or the hull of both."""
    phase = schedule.phases[schedule.phase_at(t)]
    if phase.swing is not None:
        return sole.corners(phase.foot(phase.swing.other))
    return convex_hull(np.vstack([sole.corners(phase.left), sole.corners(phase.right)]))


def desired_zmp(schedule: ContactSchedule, sole: SoleBox, times: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Desired ZMP (T, 2), m, at ``times`` (s); ``start`` (2,) is the initial CoM projection."""
    phases = schedule.phases
    out = np.empty((len(times), 2))
    for k, t in enumerate(times):
        i = schedule.phase_at(float(t))
        phase = phases[i]
        if phase.swing is not None:
            out[k] = sole.centre(phase.foot(phase.swing.other))
            continue
        if i == 0:
            # Initial stance: hold the start, then move to the first stance foot.
            nxt = phases[1] if len(phases) > 1 else phase
            goal = sole.centre(nxt.foot(nxt.swing.other)) if nxt.swing is not None else start
            hold = 0.5 * phase.duration
            s = np.clip((t - hold) / max(phase.duration - hold, 1e-9), 0.0, 1.0)
            out[k] = start + s * (goal - start)
            continue
        prev = phases[i - 1]
        origin = sole.centre(prev.foot(prev.swing.other)) if prev.swing is not None else start
        if i == len(phases) - 1:
            goal = 0.5 * (sole.centre(phase.left) + sole.centre(phase.right))
            ramp = schedule.timing.double_support
        else:
            nxt = phases[i + 1]
            goal = sole.centre(nxt.foot(nxt.swing.other))
            ramp = phase.duration
        s = np.clip((t - phase.start) / ramp, 0.0, 1.0)
        out[k] = origin + s * (goal - origin)
    return out


def stance_mask(schedule: ContactSchedule, times: np.ndarray) -> np.ndarray:
    """Whether each foot is on the ground (T, 2) bool, columns (left, right)."""
    mask = np.ones((len(times), 2), dtype=bool)
    for k, t in enumerate(times):
        phase = schedule.phases[schedule.phase_at(float(t))]
        if phase.swing is not None:
            mask[k, 0 if phase.swing is Side.LEFT else 1] = False
    return mask
