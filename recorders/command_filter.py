"""What the retargeted joint commands pass before the servos: a One-Euro filter and the servos'
speed limit.

The retargeting solution follows the operator's keypoints, and a hand tracker's keypoints
shake by about 1.5 mm: on a 9 cm finger that is 0.02-0.03 rad of joint angle per frame, which a
per-frame solver reproduces faithfully. :class:`CommandFilter` is the One-Euro filter of Casiez
et al. (CHI 2012), per joint: an exponential smoother whose cutoff rises with the joint's
speed, ``f_c = min_cutoff + beta * |filtered velocity|`` (Hz, rad/s), so a still hand is held
steady and a moving one is followed with little lag. Latency: for a joint at rest the time
constant is ``1 / (2 pi min_cutoff)`` (0.16 s at the default 1 Hz); a moving joint's cutoff
rises with its speed, so the lag shrinks (for a closing step of the hand the command reaches
half of the step within 3 ticks at 30 Hz, ``tests/test_retargeting.py``).

:func:`speed_limited` caps each tick's change at what the joint's servo can move in one period
(``velocity_limit`` of :mod:`handroid_data.spec`), so no command asks for more than the servo
can follow; the teleop loop applies it to every hand command it sends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handroid_data.errors import HandroidError
from handroid_data.spec import SPEC


class FilterConfigError(HandroidError):
    """A :class:`FilterConfig` field is out of its range."""


@dataclass(frozen=True)
class FilterConfig:
    """One-Euro filter settings.

    Args:
        min_cutoff: cutoff frequency for a joint at rest (Hz); its time constant is
            ``1 / (2 pi min_cutoff)`` s.
        beta: cutoff increase per unit of joint speed (Hz per rad/s).
        derivative_cutoff: cutoff of the speed estimate that drives the cutoff (Hz).
    """

    min_cutoff: float = 1.0
    beta: float = 0.5
    derivative_cutoff: float = 2.0

    def __post_init__(self) -> None:
        for name in ("min_cutoff", "beta", "derivative_cutoff"):
            value = getattr(self, name)
            positive = value > 0.0 if name != "beta" else value >= 0.0
            if not (np.isfinite(value) and positive):
                bound = "> 0" if name != "beta" else ">= 0"
                raise FilterConfigError(
                    f"FilterConfig.{name}: expected a finite value {bound}, got {value!r}"
                )


def _alpha(cutoff: np.ndarray | float, dt: float) -> np.ndarray | float:
    """Smoothing factor of an exponential filter with ``cutoff`` (Hz) sampled every ``dt`` s."""
    tau = 1.0 / (2.0 * np.pi * cutoff)
    return 1.0 / (1.0 + tau / dt)


class CommandFilter:
    """One-Euro filter over joint commands sampled at the frames' times (see the module docstring).

    Args:
        config: the filter's settings.
        joints: names of the filtered joints (spec names), in the order of the commands.
    """

    def __init__(self, config: FilterConfig, joints: tuple[str, ...]):
        self.config = config
        self.joints = joints
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next command passes unfiltered."""
        self._t: float | None = None
        self._x: np.ndarray | None = None
        self._dx = np.zeros(len(self.joints))

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """Filtered commands (n,) for raw commands ``x`` (n,) at time ``t`` (s)."""
        if self._x is None or self._t is None:
            self._t, self._x = t, np.array(x, dtype=float)
            return self._x.copy()
        dt = t - self._t
        if dt <= 0.0:  # the same frame again (a loop faster than its source): no new information
            return self._x.copy()
        c = self.config
        a_d = _alpha(c.derivative_cutoff, dt)
        self._dx = self._dx + a_d * ((x - self._x) / dt - self._dx)
        a = _alpha(c.min_cutoff + c.beta * np.abs(self._dx), dt)
        self._x = self._x + a * (x - self._x)
        self._t = t
        return self._x.copy()


def servo_speed_limits(joints: tuple[str, ...] | None = None) -> np.ndarray:
    """Velocity limits (n,) of the servos of ``joints`` (default: all 27, spec order), rad/s or m/s."""
    names = SPEC.joint_names if joints is None else joints
    return np.array([SPEC.joint(n).drive.velocity_limit for n in names])


def speed_limited(previous: np.ndarray, command: np.ndarray, limits: np.ndarray, period: float) -> np.ndarray:
    """``command`` moved toward from ``previous`` by at most ``limits * period`` per joint.

    Args:
        previous: the command sent last tick (n,).
        command: the command wanted now (n,).
        limits: per-joint velocity limits (n,), rad/s or m/s (:func:`servo_speed_limits`).
        period: the tick period (s).
    """
    step = limits * period
    return previous + np.clip(command - previous, -step, step)
