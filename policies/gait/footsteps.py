"""Footsteps and the contact schedule of a walk.

Frames: the world frame (z up). A :class:`Footstep` is the planar pose of a foot's sole
centre (the ``tip_m3`` / ``tip_m4`` site) on the ground: ``position`` (x, y) in m and ``yaw``
(rad, about world z; 0 = the foot's toe along world +x).

Timing (paper, appendix): with gait-cycle duration ``T_cyc`` and single-to-double-support
ratio ``rho``, ``T_ds = T_cyc / (2 (rho + 1))`` and ``T_ss = rho T_ds``; one step (one foot
swinging, then both feet down) takes ``T_ss + T_ds = T_cyc / 2``. A plan starts and ends
standing: an initial double support (the CoM shifts over the first stance foot), the steps,
a final double support (the CoM returns between the feet and comes to rest).

Plans from a walking command (:func:`plan_from_command`) move a body path at the commanded
forward velocity on every step; a lateral or turning component is taken only by steps of the
foot on that side (``2 x`` the amount), while the other foot closes to the side-by-side
stance, so the feet never cross or toe in. The last step is always a closing step.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np

from handroid_data.errors import HandroidError


class GaitError(HandroidError):
    """Raised for gait parameters, commands or footstep lists that cannot be planned."""


class Side(StrEnum):
    """A foot: left or right."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def sign(self) -> float:
        """+1 for the left foot (world +y at zero yaw), -1 for the right."""
        return 1.0 if self is Side.LEFT else -1.0

    @property
    def other(self) -> Side:
        """The other foot."""
        return Side.RIGHT if self is Side.LEFT else Side.LEFT


@dataclass(frozen=True)
class Footstep:
    """Where one foot's sole centre is placed: ``position`` (x, y) m and ``yaw`` rad, world frame."""

    side: Side
    position: tuple[float, float]
    yaw: float = 0.0

    @property
    def xy(self) -> np.ndarray:
        """``position`` as a float array (2,), m."""
        return np.asarray(self.position, dtype=float)


@dataclass(frozen=True)
class GaitTiming:
    """Durations (s) of the contact schedule; ``ratio`` is ``rho = T_ss / T_ds``."""

    cycle: float = 1.0
    ratio: float = 2.0
    initial_stance: float = 0.6
    final_stance: float = 0.8

    def __post_init__(self) -> None:
        for name in ("cycle", "ratio", "initial_stance", "final_stance"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise GaitError(f"gait timing: field {name!r}: expected a finite value > 0, found {value}")

    @property
    def double_support(self) -> float:
        """``T_ds = T_cyc / (2 (rho + 1))``, s."""
        return self.cycle / (2.0 * (self.ratio + 1.0))

    @property
    def single_support(self) -> float:
        """``T_ss = rho T_ds``, s."""
        return self.ratio * self.double_support

    @property
    def step(self) -> float:
        """One step, ``T_ss + T_ds = T_cyc / 2``, s."""
        return self.single_support + self.double_support


@dataclass(frozen=True)
class Phase:
    """One contact phase over ``[start, end)`` s.

    ``left`` / ``right`` are where the feet are at the end of the phase. In a single-support
    phase ``swing`` names the swinging foot and ``lift_off`` is where it left from; the other
    foot is the stance foot. In double support ``swing`` and ``lift_off`` are ``None``.
    """

    start: float
    end: float
    left: Footstep
    right: Footstep
    swing: Side | None = None
    lift_off: Footstep | None = None

    @property
    def duration(self) -> float:
        """``end - start``, s."""
        return self.end - self.start

    def foot(self, side: Side) -> Footstep:
        """Where foot ``side`` is at the end of the phase."""
        return self.left if side is Side.LEFT else self.right


@dataclass(frozen=True)
class ContactSchedule:
    """The phases of a walk, back to back from 0 s to ``duration``; ``steps`` in order."""

    phases: tuple[Phase, ...]
    steps: tuple[Footstep, ...]
    timing: GaitTiming

    @property
    def duration(self) -> float:
        """End of the last phase, s."""
        return self.phases[-1].end

    def phase_at(self, t: float) -> int:
        """Index of the phase that holds time ``t`` (s); the last phase holds ``t >= duration``."""
        ends = np.array([p.end for p in self.phases])
        return int(min(np.searchsorted(ends, t, side="right"), len(self.phases) - 1))


def schedule_from_footsteps(
    steps: Sequence[Footstep],
    start_left: Footstep,
    start_right: Footstep,
    timing: GaitTiming,
    duration: float | None = None,
) -> ContactSchedule:
    """Schedule an explicit footstep list: each step is one single-support phase of its foot,
    followed by double support; the walk starts and ends in double support.

    ``duration`` (s), when given, extends the final double support to end there; it must
    leave at least ``timing.final_stance``.
    """
    if not steps:
        raise GaitError("footsteps: expected at least one footstep, found none")
    for k, step in enumerate(steps):
        if not isinstance(step.side, Side):
            raise GaitError(f"footsteps[{k}]: field 'side': expected 'left' or 'right', found {step.side!r}")
        values = [*step.position, step.yaw]
        if len(step.position) != 2 or not all(math.isfinite(v) for v in values):
            raise GaitError(
                f"footsteps[{k}]: expected a finite position (x, y) and yaw, "
                f"found {step.position}, {step.yaw}"
            )
    feet = {Side.LEFT: start_left, Side.RIGHT: start_right}
    t = timing.initial_stance
    phases = [Phase(0.0, t, feet[Side.LEFT], feet[Side.RIGHT])]
    for step in steps:
        lift_off = feet[step.side]
        feet[step.side] = step
        phases.append(
            Phase(t, t + timing.single_support, feet[Side.LEFT], feet[Side.RIGHT], step.side, lift_off)
        )
        t += timing.single_support
        phases.append(Phase(t, t + timing.double_support, feet[Side.LEFT], feet[Side.RIGHT]))
        t += timing.double_support
    # The last double support merges into the final stance.
    last = phases.pop()
    end = last.start + timing.final_stance
    if duration is not None:
        if duration < end - 1e-9:
            raise GaitError(
                f"duration: expected >= {end:.3f} s for {len(steps)} step(s) with this timing, "
                f"found {duration} s"
            )
        end = duration
    phases.append(Phase(last.start, end, last.left, last.right))
    return ContactSchedule(tuple(phases), tuple(steps), timing)


def _rotate(yaw: float, vec: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * vec[0] - s * vec[1], s * vec[0] + c * vec[1]])


def plan_from_command(
    vx: float,
    vy: float,
    yaw_rate: float,
    duration: float,
    start_left: Footstep,
    start_right: Footstep,
    timing: GaitTiming,
) -> ContactSchedule:
    """Footsteps and schedule for walking at a body-frame command for ``duration`` s.

    Args:
        vx: Forward velocity, m/s (body frame, +x = the feet's toe direction).
        vy: Lateral velocity, m/s (+y = to the robot's left).
        yaw_rate: Turning rate, rad/s (+ = counter-clockwise seen from above).
        duration: Length of the whole plan, s, standing phases included; as many steps as fit.
        start_left: Where the left foot stands at the start (beside the right one).
        start_right: Where the right foot stands at the start.
        timing: The contact schedule's durations.
    """
    for name, value in (("vx", vx), ("vy", vy), ("yaw_rate", yaw_rate), ("duration", duration)):
        if not math.isfinite(value):
            raise GaitError(f"command: field {name!r}: expected a finite value, found {value}")
    walking = duration - timing.initial_stance - timing.final_stance + timing.double_support
    n_steps = int(math.floor(walking / timing.step + 1e-9))
    if n_steps < 1:
        need = timing.initial_stance + timing.final_stance + timing.single_support
        raise GaitError(
            f"duration: expected >= {need:.3f} s for one step with this timing, found {duration} s"
        )
    half_width = 0.5 * float(np.linalg.norm(start_left.xy - start_right.xy))
    yaw = 0.5 * (start_left.yaw + start_right.yaw)
    centre = 0.5 * (start_left.xy + start_right.xy)
    # The foot on the side of the lateral (else turning) motion leads, so the feet open first.
    lead = Side.LEFT
    if abs(vy) > 1e-12:
        lead = Side.LEFT if vy > 0 else Side.RIGHT
    elif abs(yaw_rate) > 1e-12:
        lead = Side.LEFT if yaw_rate > 0 else Side.RIGHT
    steps: list[Footstep] = []
    side = lead
    for k in range(n_steps):
        if k < n_steps - 1:  # the last step closes the stance without moving the path
            d_yaw = yaw_rate * timing.cycle if yaw_rate * side.sign > 0 else 0.0
            d_lat = vy * timing.cycle if vy * side.sign > 0 else 0.0
            centre = centre + _rotate(yaw + 0.5 * d_yaw, (vx * timing.step, d_lat))
            yaw += d_yaw
        xy = centre + _rotate(yaw, (0.0, side.sign * half_width))
        steps.append(Footstep(side, (float(xy[0]), float(xy[1])), float(yaw)))
        side = side.other
    return schedule_from_footsteps(steps, start_left, start_right, timing, duration=duration)


def footsteps_from_json(path: str | Path) -> list[Footstep]:
    """Read a footstep list: a JSON array of ``{"side": "left" | "right", "x": m, "y": m,
    "yaw": rad (optional, default 0)}``, world frame (the robot starts with its sole centres
    at the ``home`` pose, about (0.007, +-0.022) m)."""
    path = Path(path)
    try:
        items = json.loads(path.read_text())
    except FileNotFoundError:
        raise GaitError(f"{path}: no such footstep file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GaitError(f"{path}: not a JSON footstep list ({exc})") from None
    if not isinstance(items, list) or not items:
        raise GaitError(f"{path}: expected a non-empty JSON array of footsteps, found {type(items).__name__}")
    steps = []
    for k, item in enumerate(items):
        if not isinstance(item, dict):
            raise GaitError(f"{path}: footsteps[{k}]: expected an object, found {type(item).__name__}")
        if item.get("side") not in ("left", "right"):
            raise GaitError(
                f"{path}: footsteps[{k}]: field 'side': expected 'left' or 'right', "
                f"found {item.get('side')!r}"
            )
        values = {}
        for key in ("x", "y", "yaw"):
            value = item.get(key, 0.0 if key == "yaw" else None)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise GaitError(
                    f"{path}: footsteps[{k}]: field {key!r}: expected a finite number, found {value!r}"
                )
            values[key] = float(value)
        steps.append(Footstep(Side(item["side"]), (values["x"], values["y"]), values["yaw"]))
    return steps
