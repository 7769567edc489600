"""Velocity commands for a running policy: from a file, the keyboard, or a gamepad.

A command is ``(vx, vy, yaw_rate)``: m/s forward and left in the robot's heading frame, rad/s
counter-clockwise. Every source answers :meth:`CommandSource.poll` with the command in force at
``t`` s since the start, clipped to the ranges the policy was trained on.

* ``FILE``: JSON ``{"commands": [[t, vx, vy, yaw_rate], ...]}`` or CSV lines
  ``t,vx,vy,yaw_rate`` (``#`` comments), times increasing from 0: each row holds until the next;
  the source is finished at the last row's time (that row is a stop, typically zeros).
* ``keyboard``: keys on the terminal (w/s: vx +-0.02 m/s, a/d: vy +-0.02 m/s, q/e: yaw rate
  +-0.1 rad/s, space: stop); the terminal is put in cbreak mode while running.
* ``gamepad``: the Linux joystick device ``/dev/input/js0`` (left stick: vx / vy, right stick
  horizontal: yaw rate, full deflection = the trained range's end).
"""

from __future__ import annotations

import json
import os
import struct
import sys
from pathlib import Path

import numpy as np

from handroid_data.errors import HandroidError

GAMEPAD_DEVICE = Path("/dev/input/js0")


class CommandError(HandroidError):
    """Raised for a command source that cannot be read (names the file or device and the field)."""


class CommandSource:
    """``poll(t)`` -> (3,) command; ``finished`` once a scripted source has run out."""

    finished: bool = False

    def __init__(self, low: np.ndarray, high: np.ndarray) -> None:
        self.low, self.high = np.asarray(low, float), np.asarray(high, float)

    def poll(self, t: float) -> np.ndarray:
        """The command (3,: vx, vy in m/s, yaw rate in rad/s, heading frame) in force at ``t`` s
        since the start; each source implements it."""
        raise NotImplementedError

    def clip(self, command: np.ndarray) -> np.ndarray:
        """``command`` (3,) clipped to the trained ranges ``low`` .. ``high``."""
        return np.clip(command, self.low, self.high)

    def close(self) -> None:  # noqa: B027 - optional hook
        """Give back the terminal or device."""


class FileCommands(CommandSource):
    """Commands from a JSON or CSV file of ``t, vx, vy, yaw_rate`` rows (the module docstring).

    Args:
        path: the command file.
        low: (3,) lowest vx (m/s), vy (m/s), yaw rate (rad/s) the policy was trained on.
        high: (3,) highest vx, vy, yaw rate, same units.

    Raises:
        CommandError: the file is missing or cannot be parsed (the message names the file).
    """

    def __init__(self, path: Path, low: np.ndarray, high: np.ndarray) -> None:
        super().__init__(low, high)
        self.path = Path(path)
        self.rows = _read_rows(self.path)

    def poll(self, t: float) -> np.ndarray:
        """The row in force at ``t`` s (the last row starting at or before it; the first before
        that), clipped; sets :attr:`finished` from the last row's time on."""
        times = self.rows[:, 0]
        k = int(np.searchsorted(times, t, side="right")) - 1
        self.finished = t >= times[-1]
        return self.clip(self.rows[max(k, 0), 1:])


def _read_rows(path: Path) -> np.ndarray:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise CommandError(f"{path}: no such command file") from None
    if path.suffix == ".json":
        try:
            rows = json.loads(text)["commands"]
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise CommandError(
                f"{path}: field 'commands': expected [[t, vx, vy, yaw_rate], ...] ({exc})"
            ) from None
    else:
        rows = [
            line.split(",")
            for line in text.splitlines()
            if line.strip() and not line.lstrip().startswith("#")
        ]
    try:
        arr = np.array(rows, dtype=float)
    except ValueError as exc:
        raise CommandError(f"{path}: expected rows of four numbers t, vx, vy, yaw_rate ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 4 or len(arr) == 0:
        raise CommandError(
            f"{path}: expected rows of four numbers t, vx, vy, yaw_rate, got shape {arr.shape}"
        )
    bad = np.flatnonzero(np.diff(arr[:, 0]) <= 0)
    if arr[0, 0] != 0.0 or bad.size:
        where = "row 1: t must be 0" if arr[0, 0] != 0.0 else f"row {int(bad[0]) + 2}: t must increase"
        raise CommandError(f"{path}: {where}")
    return arr


class KeyboardCommands(CommandSource):
    """Commands stepped by keys on the terminal (w/s, a/d, q/e; space: stop).

    Args:
        low: (3,) lowest vx (m/s), vy (m/s), yaw rate (rad/s) the policy was trained on.
        high: (3,) highest vx, vy, yaw rate, same units.
        stream: the terminal to read keys from (default: ``sys.stdin``).
    """

    STEP = np.array([0.02, 0.02, 0.1])
    KEYS = {"w": (0, 1), "s": (0, -1), "a": (1, 1), "d": (1, -1), "q": (2, 1), "e": (2, -1)}

    def __init__(self, low: np.ndarray, high: np.ndarray, stream=None) -> None:
        super().__init__(low, high)
        self.stream = stream or sys.stdin
        self.command = np.zeros(3)
        self._saved = None
        if self.stream.isatty():
            import termios
            import tty

            self._saved = termios.tcgetattr(self.stream.fileno())
            tty.setcbreak(self.stream.fileno())

    def poll(self, t: float) -> np.ndarray:
        """Apply the keys pressed since the last call (each steps one axis; space stops) and
        return the command (3,) clipped to the trained ranges: m/s, m/s, rad/s."""
        import select

        while select.select([self.stream], [], [], 0)[0]:
            key = os.read(self.stream.fileno(), 1).decode(errors="ignore").lower()
            if not key:
                break
            if key == " ":
                self.command[:] = 0.0
            elif key in self.KEYS:
                axis, sign = self.KEYS[key]
                self.command[axis] += sign * self.STEP[axis]
            self.command = self.clip(self.command)
        return self.command.copy()

    def close(self) -> None:
        """Restore the terminal's saved mode (nothing if already restored)."""
        if self._saved is not None:
            import termios

            termios.tcsetattr(self.stream.fileno(), termios.TCSADRAIN, self._saved)
            self._saved = None


class GamepadCommands(CommandSource):
    """Reads ``js_event`` records (u32 time, s16 value, u8 type, u8 number) without blocking."""

    AXES = {1: (0, -1.0), 0: (1, -1.0), 3: (2, -1.0)}  # stick axis -> (command index, sign)

    def __init__(self, low: np.ndarray, high: np.ndarray, device: Path = GAMEPAD_DEVICE) -> None:
        super().__init__(low, high)
        try:
            self.fd = os.open(device, os.O_RDONLY | os.O_NONBLOCK)
        except OSError as exc:
            raise CommandError(
                f"{device}: cannot open the gamepad ({exc.strerror}); is one plugged in?"
            ) from None
        self.unit = np.zeros(3)  # -1 .. 1 per command

    def poll(self, t: float) -> np.ndarray:
        """Read the pending stick events and return the command (3,): each axis's deflection
        scaled to the end of its trained range on that side (m/s, m/s, rad/s)."""
        while True:
            try:
                data = os.read(self.fd, 8)
            except BlockingIOError:
                break
            if len(data) < 8:
                break
            _, value, kind, number = struct.unpack("IhBB", data)
            if kind & 0x02 and number in self.AXES:  # an axis event (0x80: initial state)
                index, sign = self.AXES[number]
                self.unit[index] = sign * value / 32767.0
        scale = np.where(self.unit >= 0, self.high, -self.low)
        return self.clip(self.unit * scale)

    def close(self) -> None:
        """Close the joystick device."""
        os.close(self.fd)


def open_commands(spec: str, low: np.ndarray, high: np.ndarray) -> CommandSource:
    """``keyboard``, ``gamepad[:DEVICE]`` or a command file path."""
    if spec == "keyboard":
        return KeyboardCommands(low, high)
    if spec == "gamepad" or spec.startswith("gamepad:"):
        device = Path(spec.partition(":")[2]) if ":" in spec else GAMEPAD_DEVICE
        return GamepadCommands(low, high, device)
    return FileCommands(Path(spec), low, high)
