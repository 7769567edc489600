"""The bus emulator in its own process, for tests, benchmarks and demos.

:class:`FakeBusProcess` starts ``handroid fake-bus`` (a separate interpreter, as a real bus is a
separate device: the emulator's physics never competes with the host for one GIL), reads the
pty path it prints, and talks to its console (:mod:`envs.fake_bus`) through stdin/stdout.
"""

from __future__ import annotations

import json
import subprocess
import sys

from handroid_data.errors import HandroidError


class FakeBusProcess:
    """``with FakeBusProcess("humanoid") as bus: DynamixelRobot(DynamixelConfig(bus.port))``."""

    def __init__(self, scene: str = "humanoid", baud: int = 1_000_000, *extra: str) -> None:
        argv = [sys.executable, "-m", "handroid_data.cli", "fake-bus", "--scene", scene, "--baud", str(baud)]
        self.proc = subprocess.Popen(
            [*argv, *extra], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1
        )
        line = self.proc.stdout.readline()
        if " on " not in line:
            self.proc.kill()
            raise HandroidError(f"fake-bus: expected 'fake-bus: ... on PATH' on start, got {line!r}")
        self.port = line.rsplit(" on ", 1)[1].strip()
        self.banner = line.strip()

    def command(self, line: str) -> str:
        """Send one console command; returns its reply line (``ok ...`` or ``error: ...``)."""
        self.proc.stdin.write(line.strip() + "\n")
        self.proc.stdin.flush()
        return self.proc.stdout.readline().strip()

    def status(self) -> dict:
        """The emulator's ``status`` (see :meth:`envs.fake_bus.FakeBus.status`), parsed."""
        return json.loads(self.command("status"))

    def close(self) -> None:
        """Ask the emulator to quit and wait for it (5 s), else kill it."""
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.flush()
                self.proc.wait(timeout=5)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> FakeBusProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
