"""The safety layer of the hardware backend: what it clamps, what stops the robot, and the
events it reports.

:class:`SafetyLimits` is the configuration; :class:`CommandFilter` clamps every command before
it reaches the bus: first to the spec's joint limits, then to at most ``max_step`` per control
period from the previous command (``step_scale`` x the servo's velocity limit x the period), so
a jump in a retargeted or learned target becomes a ramp. :class:`SafetyMonitor` judges each
period's reading and says when to turn torque off:

* a servo hotter than ``max_temperature_c`` (below the servos' own 70 / 80 degC shutdown);
* a servo whose status carries the Alert bit (a hardware error: overheating, overload,
  electrical shock, encoder, input voltage);
* bus errors that persist: ``bus_error_periods`` consecutive periods in which some servo did not
  answer, or the answers came more than two periods after the period's start (a single bad
  period holds the last command and the last reading);
* no command for ``watchdog_s`` (checked by the backend's own thread, so it never depends on
  the caller), and Ctrl-C.

Every decision is a :class:`SafetyEvent`, logged in the recording as an ``/episode/events``
``safety`` event (``action``: ``torque_off`` | ``hold`` | ``clamp``; ``reason``; servo ID and
joint where one servo is the cause).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from handroid_data.errors import HandroidError
from handroid_data.spec import SPEC


class SafetyStop(HandroidError):
    """Raised by the backend after the safety layer turned torque off (names the cause)."""


@dataclass(frozen=True)
class SafetyLimits:
    """Thresholds of the safety layer (see the module docstring).

    Attributes:
        watchdog_s: Longest time without a command before torque goes off, s.
        max_temperature_c: Temperature that turns torque off, degC.
        bus_error_periods: Consecutive periods with a missing servo that turn torque off.
        step_scale: Largest command change per period, as a fraction of the servo's velocity
            limit times the period (1: what the servo can follow).
    """

    watchdog_s: float = 0.25
    max_temperature_c: float = 65.0
    bus_error_periods: int = 3
    step_scale: float = 1.0

    def __post_init__(self) -> None:
        if not self.watchdog_s > 0:
            raise HandroidError(f"safety watchdog_s: expected seconds > 0, got {self.watchdog_s}")
        if self.bus_error_periods < 1:
            raise HandroidError(f"safety bus_error_periods: expected >= 1, got {self.bus_error_periods}")
        if not self.step_scale > 0:
            raise HandroidError(f"safety step_scale: expected > 0, got {self.step_scale}")


@dataclass(frozen=True)
class SafetyEvent:
    """One decision of the safety layer at robot time ``t`` (s)."""

    t: float
    action: str  # "torque_off" | "hold" | "clamp"
    reason: str
    fields: dict[str, Any] = field(default_factory=dict)

    def message(self) -> str:
        """The event as one line: action, reason, the servo and joint, and the detail."""
        where = ""
        if "servo_id" in self.fields:
            where = f" at servo ID {self.fields['servo_id']} (joint {self.fields.get('joint')})"
        detail = self.fields.get("detail")
        return f"{self.action}: {self.reason}{where}" + (f": {detail}" if detail else "")

    def payload(self) -> dict[str, Any]:
        """The event's fields for ``log_event(t, "safety", **payload)``: action, reason and the
        extra fields."""
        return {"action": self.action, "reason": self.reason, **self.fields}


def servo_fields(index: int) -> dict[str, Any]:
    """The servo ID and joint name of joint ``index``, the fields a safety event logs.

    Args:
        index: the joint's index in spec order (0..26).
    """
    joint = SPEC.joints[index]
    return {"servo_id": joint.servo_id, "joint": joint.name}


class CommandFilter:
    """Clamps commands to the joint limits and to a largest step per period."""

    def __init__(self, control_dt: float, limits: SafetyLimits) -> None:
        self.lower = np.array([j.lower for j in SPEC.joints])
        self.upper = np.array([j.upper for j in SPEC.joints])
        self.max_step = (
            np.array([j.drive.velocity_limit for j in SPEC.joints]) * control_dt * limits.step_scale
        )
        self._clamped = np.zeros(len(SPEC.joints), dtype=bool)

    def __call__(
        self, targets: np.ndarray, previous: np.ndarray, t: float
    ) -> tuple[np.ndarray, list[SafetyEvent]]:
        """``targets`` within the limits and within ``max_step`` of ``previous``; an event for
        each joint that starts being clamped (not one per period)."""
        inside = np.clip(targets, self.lower, self.upper)
        out = np.clip(inside, previous - self.max_step, previous + self.max_step)
        clamped = np.abs(out - targets) > 1e-9
        events = []
        for k in np.flatnonzero(clamped & ~self._clamped):
            reason = "joint limit" if inside[k] != targets[k] else "max step"
            events.append(
                SafetyEvent(
                    t,
                    "clamp",
                    reason,
                    {**servo_fields(int(k)), "requested": float(targets[k]), "sent": float(out[k])},
                )
            )
        self._clamped = clamped
        return out, events


class SafetyMonitor:
    """Judges each period's reading; :meth:`check` returns the events of this period, the last
    of which is a ``torque_off`` when the robot must stop."""

    def __init__(self, limits: SafetyLimits) -> None:
        self.limits = limits
        self.bad_periods = 0
        self.bus_errors = 0

    def check(
        self,
        t: float,
        ok: np.ndarray,
        alert: np.ndarray,
        temperature: np.ndarray,
        first_missing: int | None,
        late_s: float = 0.0,
        imu_ok: bool = True,
    ) -> list[SafetyEvent]:
        """``ok``/``alert`` (27,) bool, ``temperature`` (27,) degC for the servos that answered;
        ``late_s``: how much later than one period the reading came (> 0: a late answer,
        which counts as a bad period: a state that old does not control the robot);
        ``imu_ok``: the mainboard's IMU answered (or is not used)."""
        if not ok.all() or late_s > 0.0 or not imu_ok:
            self.bad_periods += 1
            self.bus_errors += 1
            index = _index_of(first_missing)
            fields = {**(servo_fields(index) if index is not None else {}), "periods": self.bad_periods}
            what = "without an answer" if not (ok.all() and imu_ok) else "with late answers"
            if ok.all() and not imu_ok:
                fields["device"] = "mainboard IMU (ID 200)"
            elif ok.all():
                fields["late_s"] = round(late_s, 4)
            if self.bad_periods >= self.limits.bus_error_periods:
                fields["detail"] = f"{self.bad_periods} periods in a row {what}"
                return [SafetyEvent(t, "torque_off", "bus error", fields)]
            return [SafetyEvent(t, "hold", "bus error", fields)]
        self.bad_periods = 0
        hot = np.flatnonzero(ok & (temperature > self.limits.max_temperature_c))
        if hot.size:
            k = int(hot[np.argmax(temperature[hot])])
            detail = f"{int(temperature[k])} degC > {self.limits.max_temperature_c:g} degC"
            return [SafetyEvent(t, "torque_off", "temperature", {**servo_fields(k), "detail": detail})]
        bad = np.flatnonzero(alert)
        if bad.size:
            k = int(bad[0])
            return [SafetyEvent(t, "torque_off", "hardware error", servo_fields(k))]
        return []


def _index_of(servo_id: int | None) -> int | None:
    if servo_id is None:
        return None
    return next((k for k, j in enumerate(SPEC.joints) if j.servo_id == servo_id), None)
