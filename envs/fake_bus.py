"""A Protocol 2.0 servo bus on a pseudo-terminal: Handroid's 27 servos over simulated physics.

``handroid fake-bus --scene humanoid`` opens a pty (``os.openpty``) and prints its device path;
any Dynamixel host (the Dynamixel SDK, so this project's backend, lerobot, the Dynamixel
Wizard) opens that path as it would a U2D2 and finds the spec's servo IDs and models with
the X-series control table (:mod:`envs.fake_servo`), moving the MuJoCo scene
(:mod:`envs.fake_bus_physics`), and the mainboard's IMUs at ID 200 (:mod:`envs.fake_mainboard`).

Instructions answered: ping (and broadcast ping), read, write, reboot, sync read, fast sync
read, sync write; an unknown instruction gets an Instruction Error status. Status packets
follow the servo's Status Return Level and Return Delay Time and carry the Alert bit while it
has a hardware error.

Timing: the pty moves bytes at memory speed, so the emulator keeps the bus's own clock: an
instruction ends ``10 bits x bytes / baud`` after it could start (after the previous traffic),
each status packet is released when its last byte would have arrived (servos answer one after
the other in request order), answers not yet through when the host sends again are lost (a
half-duplex bus: they collide), and a host opened at another baud rate than the servos' hears
nothing, as on a real bus.

Faults (console commands on stdin, or ``--fault T:COMMAND`` to run one T s after start):

* ``silent ID[,ID..]`` / ``answer ID[,ID..]``: servos drop off the bus / come back (they neither
  answer nor hear instructions, as with a broken cable: they hold their last goal);
* ``crc RATE``: that fraction of status packets (0..1) leave with a corrupted CRC;
* ``heat ID RATE``: the servo's temperature rises by RATE degC/s on top of its own heating;
  ``temperature ID DEGC`` sets it;
* ``latency SECONDS``: every status packet is that much later;
* ``model ID NUMBER``: the servo reports another Model Number (a wrong servo fitted);
* ``clear``: no faults. Also ``nudge ID AMOUNT`` (turn the servo's joint by hand, rad or m),
  ``status`` (one JSON line: time, torque, temperatures, errors, goals, counters), ``quit``.
"""

from __future__ import annotations

import json
import os
import select
import sys
import termios
import time
import tty
from collections import deque
from dataclasses import dataclass, field
from typing import TextIO

import numpy as np

from envs import dxl_models as dm
from envs import dxl_protocol as p
from envs.fake_bus_physics import Mounting, ServoPhysics
from envs.fake_mainboard import EmulatedMainboard
from envs.fake_servo import EmulatedServo
from handroid_data.errors import HandroidError
from handroid_data.spec import SPEC

BAUD_FLAGS = {b: getattr(termios, f"B{b}") for b in dm.BAUD_CODES if hasattr(termios, f"B{b}")}


COMMAND_ARGS = {
    "silent": 1,
    "answer": 1,
    "crc": 1,
    "heat": 2,
    "temperature": 2,
    "latency": 1,
    "clear": 0,
    "model": 2,
    "nudge": 2,
    "status": 0,
}
"""The console commands and how many arguments each takes (module docstring; and ``quit``)."""
COMMAND_USAGE = (
    "silent IDS, answer IDS, crc RATE (0..1), heat ID DEGC_PER_S, temperature ID DEGC, latency SECONDS, "
    "clear, model ID NUMBER, nudge ID AMOUNT, status, quit"
)


class FakeBusError(HandroidError):
    """Raised for a bad console command or fault specification (names what was expected)."""


@dataclass
class Faults:
    """Faults the emulated bus injects (the emulator's ``silent``, ``crc``, ``latency`` commands).

    Args:
        silent: bus IDs of the servos that have dropped off the bus (they neither answer nor hear
            instructions, as with a broken cable: they hold their last goal).
        crc_rate: the fraction (0..1) of status packets sent with a corrupted CRC.
        latency_s: extra delay of every status packet, s.
    """

    silent: set[int] = field(default_factory=set)
    crc_rate: float = 0.0
    latency_s: float = 0.0


@dataclass
class BusCounters:
    """What the emulated bus has seen since it started (packet counts).

    Args:
        instructions: instruction packets received.
        statuses: status packets sent.
        corrupted: status packets sent with a corrupted CRC (:attr:`Faults.crc_rate`).
        dropped_for_baud: packets lost because the host's baud rate did not match the servos'.
        collisions: answers lost because the host sent before they were through.
    """

    instructions: int = 0
    statuses: int = 0
    corrupted: int = 0
    dropped_for_baud: int = 0
    collisions: int = 0  # answers lost because the host sent before they were through


class FakeBus:
    """The emulated bus (module docstring). ``handle`` is the whole protocol; ``serve`` the pty."""

    def __init__(
        self, scene: str = "humanoid", baud: int = 1_000_000, mounting: Mounting | None = None, seed: int = 0
    ) -> None:
        if baud not in dm.BAUD_CODES:
            raise FakeBusError(f"baud: expected one of {sorted(dm.BAUD_CODES)}, got {baud}")
        self.servos = [EmulatedServo(j.servo_id, dm.servo_model(j.actuator), baud) for j in SPEC.joints]
        self.index = {s.servo_id: i for i, s in enumerate(self.servos)}
        self.physics = ServoPhysics(scene, self.servos, mounting)
        self.mainboard = EmulatedMainboard(baud)
        self.by_id = {s.servo_id: s for s in [*self.servos, self.mainboard]}
        self.scene = scene
        self.faults = Faults()
        self.counters = BusCounters()
        self.rng = np.random.default_rng(seed)
        self.reader = p.PacketReader()
        self.bus_free_at = 0.0
        self.last_heard = {s.servo_id: time.perf_counter() for s in self.servos}
        self.t0 = time.perf_counter()

    # --- the protocol ---------------------------------------------------------------------

    def receive(self, data: bytes, now: float) -> list[tuple[float, bytes]]:
        """Bytes from the host at ``now``; returns ``(due_time, bytes)`` to send back."""
        out: list[tuple[float, bytes]] = []
        for packet in self.reader.feed(data):
            out += self.handle(packet, now)
        return out

    def handle(self, packet: p.Packet, now: float) -> list[tuple[float, bytes]]:
        """Answer one packet from the host at ``now`` (perf-counter s): advance physics, run the
        instruction; returns ``(due_time, bytes)`` for each status packet, due when its last byte
        would arrive on the bus (plus the injected latency)."""
        if packet.is_status:
            return []
        self.counters.instructions += 1
        start = max(now, self.bus_free_at)
        end = start + p.wire_seconds(packet.size, self.servos[0].baud)
        self.bus_free_at = end
        self.physics.advance(now)
        if packet.servo_id == dm.MAINBOARD_ID:
            self.mainboard.publish(self.physics.robot.read_state().imu)
        replies = self._replies(packet, end)
        out = []
        t = end
        for servo, raw in replies:
            t += servo.return_delay_s + p.wire_seconds(len(raw), servo.baud)
            out.append((t + self.faults.latency_s, self._maybe_corrupt(raw)))
        self.bus_free_at = t  # the injected latency is the host's (USB) delay: it holds no bus time
        self.counters.statuses += len(out)
        return out

    def _addressed(self, ids: list[int], now: float) -> list[EmulatedServo]:
        servos = []
        for i in ids:
            if i in self.by_id:
                self.last_heard[i] = now
                if i not in self.faults.silent:
                    servos.append(self.by_id[i])
        return servos

    def _replies(self, pk: p.Packet, now: float) -> list[tuple[EmulatedServo, bytes]]:
        ins, sid, prm = pk.instruction, pk.servo_id, pk.params
        everyone = sorted(self.by_id)
        if ins in (p.Instruction.SYNC_READ, p.Instruction.FAST_SYNC_READ, p.Instruction.SYNC_WRITE):
            if sid != p.BROADCAST_ID or len(prm) < 4:
                return []
            address, length = int.from_bytes(prm[0:2], "little"), int.from_bytes(prm[2:4], "little")
            if ins == p.Instruction.SYNC_WRITE:
                step = length + 1
                for k in range(4, len(prm) - step + 1, step):
                    for s in self._addressed([prm[k]], now):
                        s.write(address, prm[k + 1 : k + step])
                return []
            ids = list(prm[4:])
            answering = self._addressed(ids, now)
            if ins == p.Instruction.SYNC_READ:
                return [(s, self._status(s, *s.read(address, length))) for s in answering]
            return self._fast_sync_read(ids, answering, address, length)
        targets = everyone if sid == p.BROADCAST_ID else [sid]
        servos = self._addressed(targets, now)
        if ins == p.Instruction.PING:
            return [
                (s, self._status(s, p.StatusError.NONE, s.table[0:2] + s.table[6:7], True)) for s in servos
            ]
        out = []
        for s in servos:
            if ins == p.Instruction.READ and len(prm) == 4:
                result, data = s.read(int.from_bytes(prm[0:2], "little"), int.from_bytes(prm[2:4], "little"))
                out.append((s, self._status(s, result, data, True)))
            elif ins == p.Instruction.WRITE and len(prm) >= 3:
                result = s.write(int.from_bytes(prm[0:2], "little"), prm[2:])
                out.append((s, self._status(s, result)))
            elif ins == p.Instruction.REBOOT:
                s.reboot()
                out.append((s, self._status(s, p.StatusError.NONE)))
            else:
                out.append((s, self._status(s, p.StatusError.INSTRUCTION)))
        if sid == p.BROADCAST_ID and ins != p.Instruction.PING:
            return []  # only a ping is answered when broadcast
        return [(s, raw) for s, raw in out if raw]

    def _status(
        self, s: EmulatedServo, result: p.StatusError, data: bytes = b"", is_read: bool = False
    ) -> bytes:
        level = s.table[dm.STATUS_RETURN_LEVEL]
        if level == 0 or (level == 1 and not is_read):
            return b""
        return p.encode_status(s.servo_id, s.error_byte(result), data)

    def _fast_sync_read(self, ids, answering, address: int, length: int) -> list[tuple[EmulatedServo, bytes]]:
        if not answering:
            return []
        replies = []
        for i in ids:
            s = self.by_id.get(i)
            if s is None or s not in answering:
                break  # the chain of answers stops at the first servo that does not answer
            result, data = s.read(address, length)
            replies.append((i, s.error_byte(result), data if result == p.StatusError.NONE else bytes(length)))
        if not replies:
            return []
        packet = p.fast_sync_read_status(replies)
        if len(replies) < len(ids):
            packet = packet[: 8 + sum(len(d) + 4 for _, _, d in replies)]  # truncated: no final CRC
        return [(answering[0], packet)]

    def _maybe_corrupt(self, raw: bytes) -> bytes:
        if self.faults.crc_rate > 0 and self.rng.random() < self.faults.crc_rate:
            self.counters.corrupted += 1
            return raw[:-1] + bytes((raw[-1] ^ 0x5A,))
        return raw

    def tick(self, now: float) -> None:
        """Between packets: physics, and each servo's Bus Watchdog."""
        self.physics.advance(now)
        for s in self.servos:
            s.check_watchdog(now - self.last_heard[s.servo_id])

    # --- faults and the console -------------------------------------------------------------

    def _ids(self, text: str, servos_only: bool = False) -> list[int]:
        try:
            ids = [int(x) for x in text.split(",")]
        except ValueError:
            raise FakeBusError(f"servo IDs: expected integers like 3 or 3,12, got {text!r}") from None
        known = self.index if servos_only else self.by_id
        unknown = [i for i in ids if i not in known]
        if unknown:
            where = f"IDs {min(self.index)}..{max(self.index)}" + (
                "" if servos_only else f", {dm.MAINBOARD_ID}"
            )
            raise FakeBusError(f"servo IDs: {unknown} not on this bus ({where})")
        return ids

    def check_command(self, line: str) -> None:
        """Raise :class:`FakeBusError` unless ``line`` is a console command :meth:`command` runs
        (its name, arguments, numbers and IDs); changes nothing."""
        words = line.split()
        if not words or words[0] == "quit":
            return
        cmd, args = words[0], words[1:]
        if cmd not in COMMAND_ARGS or len(args) != COMMAND_ARGS[cmd]:
            raise FakeBusError(f"console: {line.strip()!r}: expected one of {COMMAND_USAGE}")
        try:
            if cmd in ("silent", "answer"):
                self._ids(args[0])
            elif len(args) == 2:  # heat, temperature, model, nudge: ID and a number
                self._ids(args[0], True)
                int(args[1]) if cmd == "model" else float(args[1])
            elif args:  # crc, latency
                number = float(args[0])
                if (cmd == "crc" and not 0.0 <= number <= 1.0) or (cmd == "latency" and number < 0.0):
                    raise FakeBusError(f"console: {line.strip()!r}: expected one of {COMMAND_USAGE}")
        except ValueError as exc:
            if isinstance(exc, FakeBusError):
                raise
            raise FakeBusError(f"console: {line.strip()!r}: bad number ({exc})") from None

    def command(self, line: str) -> str:
        """Run one console command (module docstring); returns the reply line."""
        words = line.split()
        if not words:
            return ""
        cmd, args = words[0], words[1:]
        try:
            if cmd == "silent" and len(args) == 1:
                self.faults.silent |= set(self._ids(args[0]))
            elif cmd == "answer" and len(args) == 1:
                self.faults.silent -= set(self._ids(args[0]))
            elif cmd == "crc" and len(args) == 1 and 0.0 <= float(args[0]) <= 1.0:
                self.faults.crc_rate = float(args[0])
            elif cmd == "heat" and len(args) == 2:
                self.physics.heat_fault[self.index[self._ids(args[0], True)[0]]] = float(args[1])
            elif cmd == "temperature" and len(args) == 2:
                servo = self.by_id[self._ids(args[0], True)[0]]
                servo.temperature = float(args[1])
                self.physics.set_temperature(self.index[servo.servo_id], float(args[1]))
            elif cmd == "latency" and len(args) == 1 and float(args[0]) >= 0.0:
                self.faults.latency_s = float(args[0])
            elif cmd == "clear" and not args:
                self.faults = Faults()
                self.physics.heat_fault[:] = 0.0
            elif cmd == "model" and len(args) == 2:
                self.by_id[self._ids(args[0], True)[0]]._set(dm.MODEL_NUMBER, 2, int(args[1]))
            elif cmd == "nudge" and len(args) == 2:
                self.physics.nudge(self.index[self._ids(args[0], True)[0]], float(args[1]))
            elif cmd == "status" and not args:
                return json.dumps(self.status())
            else:
                raise FakeBusError(f"console: {line.strip()!r}: expected one of {COMMAND_USAGE}")
        except ValueError as exc:
            if isinstance(exc, FakeBusError):
                raise
            raise FakeBusError(f"console: {line.strip()!r}: bad number ({exc})") from None
        return f"ok {line.strip()}"

    def status(self) -> dict:
        """The emulator's state as the console's ``status`` line gives it: wall and simulated time
        (s), per-servo torque, temperature (degC), hardware error, watchdog, goal and present
        position (pulses), the active faults and the packet counters."""
        return {
            "time": time.perf_counter() - self.t0,
            "sim_time": self.physics.sim_time,
            "dropped_s": self.physics.dropped_s,
            "torque": [s.torque_on for s in self.servos],
            "temperature": [round(s.temperature, 2) for s in self.servos],
            "hardware_error": [s.hardware_error for s in self.servos],
            "watchdog_fired": [s.watchdog_fired for s in self.servos],
            "goal": [s.goal() for s in self.servos],
            "present": [s.get(dm.PRESENT_POSITION, 4, signed=True) for s in self.servos],
            "silent": sorted(self.faults.silent),
            "crc_rate": self.faults.crc_rate,
            "latency_s": self.faults.latency_s,
            **vars(self.counters),
            "host_crc_errors": self.reader.crc_errors,
        }

    # --- the pty --------------------------------------------------------------------------

    def serve(
        self,
        out: TextIO = sys.stdout,
        console: TextIO | None = sys.stdin,
        link: str | None = None,
        schedule: list[tuple[float, str]] = (),
        seconds: float | None = None,
    ) -> None:
        """Open the pty, print ``fake-bus: ... on PATH``, serve until ``quit``, EOF or ``seconds``."""
        for at, line in schedule:
            try:
                self.check_command(line)
            except FakeBusError as exc:
                raise FakeBusError(f"schedule: {at:g}:{line}: {exc}") from None
        if link:
            folder = os.path.dirname(os.path.abspath(link))
            if os.path.lexists(link) and not os.path.islink(link):
                raise FakeBusError(f"link: {link}: exists and is not a symlink; expected a new path")
            if not os.path.isdir(folder):
                raise FakeBusError(f"link: {link}: {folder} is not a folder; expected the link's folder")
        master, slave = os.openpty()
        tty.setraw(slave)
        path = os.ttyname(slave)
        if link:
            if os.path.islink(link):
                os.unlink(link)
            os.symlink(path, link)
        print(
            f"fake-bus: {len(self.servos)} servos (scene {self.scene}, {self.servos[0].baud} baud) on {path}",
            file=out,
            flush=True,
        )
        pending: deque[tuple[float, bytes]] = deque()
        todo = sorted(schedule)
        fds = [master] + ([console.fileno()] if console is not None else [])
        self.t0 = time.perf_counter()
        try:
            while True:
                now = time.perf_counter()
                if seconds is not None and now - self.t0 > seconds:
                    break
                while todo and now - self.t0 >= todo[0][0]:
                    print(self.command(todo.pop(0)[1]), file=out, flush=True)
                while pending and pending[0][0] <= now:
                    os.write(master, pending.popleft()[1])
                wait = 0.002 if not pending else max(0.0, min(0.002, pending[0][0] - now))
                ready, _, _ = select.select(fds, [], [], wait)
                now = time.perf_counter()
                if master in ready:
                    data = os.read(master, 65536)
                    if self._host_baud(slave) != self.servos[0].baud:
                        self.counters.dropped_for_baud += 1
                    else:
                        if pending:  # the host talks over answers still on the wire: they collide
                            self.counters.collisions += len(pending)
                            pending.clear()
                        pending.extend(self.receive(data, now))
                if console is not None and console.fileno() in ready:
                    line = console.readline()
                    if not line or line.strip() == "quit":
                        break
                    try:
                        print(self.command(line), file=out, flush=True)
                    except FakeBusError as exc:
                        print(f"error: {exc}", file=out, flush=True)
                self.tick(now)
        finally:
            os.close(master)
            os.close(slave)
            if link and os.path.islink(link):
                os.unlink(link)

    @staticmethod
    def _host_baud(slave: int) -> int | None:
        speed = termios.tcgetattr(slave)[4]
        return next((b for b, flag in BAUD_FLAGS.items() if flag == speed), None)
