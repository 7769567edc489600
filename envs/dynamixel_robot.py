"""The hardware backend of the ``Robot`` interface: Handroid's 27 Dynamixel servos on one bus.

Each :meth:`DynamixelRobot.step` is one control period: one sync write of the 27 goal positions
(the command, after :class:`envs.robot_safety.CommandFilter`), a wait until the period ends,
and one (fast) sync read of every servo's current or load, velocity, position and temperature
(:mod:`envs.dxl_bus`), converted to the spec's joint frame through the calibration
(:mod:`envs.dxl_calibration`: zero, sign, and the slides' pinion) and judged by
:class:`envs.robot_safety.SafetyMonitor`.

At connect, every spec servo must answer with its model (else one error lists each missing or
wrong servo by ID and joint); then, with torque off: return delay 0, operating mode (position
control; extended position for the two slides, whose pinions turn 1.5 turns over the travel),
position limits from the joint limits, the model's position P/D gains, a profile velocity at
the spec's velocity limit, and the servos' own Bus Watchdog (a backstop if this process dies).
If the mainboard answers at ID 200, its torso IMU is read after the servos each period
(``RobotState.imu["torso"]``, what the RL policies observe).
Torque then goes on with every servo holding where it is. The embodiment is read from the two
slides (both retracted: humanoid; both extended: hand) unless given.

A thread of the backend turns torque off when no command arrives for ``watchdog_s`` and on
Ctrl-C, whatever the caller does; after any torque off the next :meth:`step` raises
:class:`~envs.robot_safety.SafetyStop`. Events go to the sink set by :meth:`set_event_sink`
(an episode writer's ``log_event``), at robot time (s since connect / reset).
"""

from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from envs import dxl_models as dm
from envs.dxl_bus import BusError, DynamixelBus, StateBlock, servo_label
from envs.dxl_calibration import Calibration
from envs.robot import ImuReading, Robot, RobotState, check_targets
from envs.robot_safety import CommandFilter, SafetyEvent, SafetyLimits, SafetyMonitor, SafetyStop
from handroid_data.spec import SLIDE_TRAVEL, SPEC, EmbodimentName, JointType

SLIDES = tuple(k for k, j in enumerate(SPEC.joints) if j.type is JointType.PRISMATIC)
LIMIT_MARGIN = 0.02  # rad beyond the joint limits for the servo's own position limits


class ConnectError(BusError):
    """Raised when the bus does not hold the spec's servos, or they cannot be configured."""


@dataclass(frozen=True)
class DynamixelConfig:
    """How to reach and drive the robot.

    Attributes:
        port: Serial device of the bus (a U2D2 at ``/dev/ttyUSB0``, or the emulator's pty).
        baud: Bus baud rate; the servos must be set to it.
        control_hz: Control rate, 1/s.
        calibration: Zero and sign per joint (default: the spec's nominal mounting).
        embodiment: ``"hand"`` / ``"humanoid"``; ``None``: read from the slides.
        fast_read: Fast Sync Read; ``None``: when every servo's firmware has it.
        servo_watchdog_s: The servos' Bus Watchdog, s (20 ms units; 0: off).
        mainboard: Read the torso IMU from the mainboard (ID 200) each period, when it answers
            at connect (:mod:`envs.dxl_models`).
        torque_off_on_close: Turn torque off at :meth:`DynamixelRobot.close`.
        realtime: ``step`` waits for the period to end (off where the caller's loop keeps the
            rate: the teleop loop, lerobot's loops, throughput measurements).
    """

    port: str
    baud: int = 1_000_000
    control_hz: float = 50.0
    calibration: Calibration = field(default_factory=Calibration.nominal)
    embodiment: str | None = None
    fast_read: bool | None = None
    servo_watchdog_s: float = 0.5
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    mainboard: bool = True
    torque_off_on_close: bool = True
    realtime: bool = True


@dataclass
class TickTiming:
    """Per-period timing (s): ``late`` is how long after its deadline each reading finished."""

    ticks: int = 0
    late_ticks: int = 0  # reads that started more than one period after their period's end
    late: list[float] = field(default_factory=list)  # s, read start minus the period's end
    bus: list[float] = field(default_factory=list)  # s, the write plus the read (wall time)


class DynamixelRobot(Robot):
    """Handroid on a Dynamixel bus (module docstring). Connects on construction."""

    has_arm = False

    def __init__(self, config: DynamixelConfig) -> None:
        self.config = config
        self.control_dt = 1.0 / config.control_hz
        self.paced = config.realtime
        self.calibration = config.calibration
        self.bus = DynamixelBus(config.port, config.baud, self.calibration.ids)
        self.filter = CommandFilter(self.control_dt, config.safety)
        self.monitor = SafetyMonitor(config.safety)
        self.timing = TickTiming()
        models = [dm.servo_model(j.actuator) for j in SPEC.joints]
        self._load_to_torque = np.array(
            [
                m.current_unit * m.stall_torque / m.stall_current if m.has_current else 1e-3 * m.stall_torque
                for m in models
            ]
        )
        self._pending: list[SafetyEvent] = []
        self._events_lock = threading.Lock()
        self._tripped: SafetyEvent | None = None
        self._torque_on = False
        self._last_command: float | None = None
        self._stop = threading.Event()
        self._interrupted = False
        self._previous_sigint = None
        self._thread: threading.Thread | None = None
        self.fast_read = False
        self.has_imu = False
        self._imu: ImuReading | None = None
        self._servo_watchdog_on = False
        self._last_step: float | None = None
        self.connect()

    # --- connect ----------------------------------------------------------------------

    def connect(self) -> None:
        """Open the bus, check every spec servo's model, configure the servos with torque off,
        read the first state (and the mainboard's IMU when it answers) and the embodiment, then
        turn torque on holding the present positions and start the watchdog thread; raises
        :class:`ConnectError` (the port closed again) if a servo or the mainboard does not answer."""
        cfg = self.config
        self.bus.open()
        try:
            firmware = check_servos(self.bus)
            board = self.bus.ping(dm.MAINBOARD_ID, tries=1) if cfg.mainboard else None
            self.has_imu = board is not None and board[0] == dm.MAINBOARD_MODEL_NUMBER
            self.fast_read = (
                cfg.fast_read if cfg.fast_read is not None else min(firmware) >= dm.FAST_SYNC_READ_FIRMWARE
            )
            self.bus.sync_write(dm.TORQUE_ENABLE, 1, np.zeros(len(SPEC.joints)))
            self._configure()
            block = self.bus.read_state(self.fast_read)
            if not block.ok.all():
                raise ConnectError(
                    f"{cfg.port}: {servo_label(block.first_missing)} does not answer the state read"
                )
            self._t0 = time.perf_counter()
            self._imu = self._read_imu()
            if self.has_imu and self._imu is None:
                raise ConnectError(
                    f"{cfg.port}: the mainboard (ID {dm.MAINBOARD_ID}) does not answer the IMU read"
                )
            self._state = self._decode(block, None, 0.0)
            self._embodiment = cfg.embodiment or self._embodiment_from_slides(self._state.position)
            SPEC.embodiment(self._embodiment)
            self._sent = self._state.position.copy()
            self._target = self._sent.copy()
            self.bus.sync_write(dm.TORQUE_ENABLE, 1, np.ones(len(SPEC.joints)))
            self._torque_on = True
        except BaseException:
            self.bus.close()
            raise
        self._next_tick = time.perf_counter() + self.control_dt
        self._thread = threading.Thread(target=self._watch, name="handroid-watchdog", daemon=True)
        self._thread.start()
        if threading.current_thread() is threading.main_thread():
            self._previous_sigint = signal.signal(signal.SIGINT, self._on_sigint)

    def _configure(self) -> None:
        cal, bus = self.calibration, self.bus
        lower = cal.pulses(np.array([j.lower for j in SPEC.joints]) - LIMIT_MARGIN)
        upper = cal.pulses(np.array([j.upper for j in SPEC.joints]) + LIMIT_MARGIN)
        for k, j in enumerate(SPEC.joints):
            i, model = j.servo_id, dm.servo_model(j.actuator)
            slide = j.type is JointType.PRISMATIC
            bus.write(i, dm.RETURN_DELAY_TIME, 1, 0, "Return Delay Time")
            bus.write(i, dm.OPERATING_MODE, 1, 4 if slide else dm.POSITION_MODE, "Operating Mode")
            if not slide:
                low, high = sorted((int(lower[k]), int(upper[k])))
                if low < 0 or high >= dm.PULSES_PER_REV:
                    raise ConnectError(
                        f"{self.config.port}: {servo_label(i)}: the joint's range "
                        f"{j.lower:g}..{j.upper:g} rad maps to pulses {low}..{high}, "
                        f"outside the servo's 0..{dm.PULSES_PER_REV - 1}; "
                        "check the calibration (handroid calibrate) or the horn's mounting"
                    )
                bus.write(i, dm.MIN_POSITION_LIMIT, 4, low, "Min Position Limit")
                bus.write(i, dm.MAX_POSITION_LIMIT, 4, high, "Max Position Limit")
            bus.write(i, dm.POSITION_P_GAIN, 2, model.position_p_gain, "Position P Gain")
            bus.write(i, dm.POSITION_D_GAIN, 2, model.position_d_gain, "Position D Gain")
            servo_speed = j.actuator_model.velocity_limit  # rad/s at the horn
            bus.write(
                i, dm.PROFILE_VELOCITY, 4, max(1, round(servo_speed / dm.VELOCITY_UNIT)), "Profile Velocity"
            )
            bus.write(i, dm.BUS_WATCHDOG, 1, 0, "Bus Watchdog")

    @staticmethod
    def _embodiment_from_slides(position: np.ndarray) -> str:
        slides = position[list(SLIDES)]
        if np.all(slides < 0.25 * SLIDE_TRAVEL):
            return EmbodimentName.HUMANOID.value
        if np.all(slides > 0.75 * SLIDE_TRAVEL):
            return EmbodimentName.HAND.value
        raise ConnectError(
            f"embodiment: the slides are at {np.round(slides, 4).tolist()} m, between the humanoid (0 m) and "
            f"the hand ({SLIDE_TRAVEL} m) positions; give the embodiment explicitly"
        )

    # --- the Robot interface ------------------------------------------------------------

    @property
    def embodiment(self) -> str:
        """The embodiment the robot is in now: given in the config or read from the slides at
        connect, then the one :meth:`switch_embodiment` moved it to."""
        return self._embodiment

    def _set_embodiment(self, embodiment: str) -> None:
        self._embodiment = embodiment
        self._state = _with_embodiment(self._state, embodiment)

    def reset(self, embodiment: str | None = None) -> RobotState:
        """Move (smoothly, 2 s) to the default pose of ``embodiment`` (default: the current one);
        robot time restarts at 0."""
        self.switch_embodiment(embodiment or self._embodiment, duration=2.0)
        self._t0 = time.perf_counter()
        return self.read_state()

    def command(self, joint_targets: np.ndarray, arm_targets: np.ndarray | None = None) -> None:
        """Set the 27 joint position targets (spec order, rad / m) for the next :meth:`step`; raises
        ``ValueError`` for ``arm_targets`` (no arm on this backend)."""
        if arm_targets is not None:
            raise ValueError(f"arm_targets: the Dynamixel backend on {self.config.port} drives no arm")
        self._target = check_targets(joint_targets, len(SPEC.joints), "joint_targets")
        self._last_command = time.perf_counter()

    def step(self) -> RobotState:
        """One control period: write the goals after the command filter (limits, largest step),
        wait for the period's end (when ``realtime``), read every servo (and the IMU) and judge
        the reading; returns the state. Raises :class:`SafetyStop` once torque has gone off."""
        self._deliver()
        self._raise_if_tripped()
        now = time.perf_counter()
        self._arm_servo_watchdog(now)
        sent, events = self.filter(self._target, self._sent, now - self._t0)
        self._emit(events)
        try:
            self.bus.sync_write(dm.GOAL_POSITION, 4, self.calibration.pulses(sent))
            self._sent = sent
        except BusError:
            pass  # the read below sees the same bus; the monitor counts the period
        written = time.perf_counter()
        if self.config.realtime:
            delay = self._next_tick - written
            if delay > 0:
                time.sleep(delay)
        read = time.perf_counter()
        block = self.bus.read_state(self.fast_read)
        imu = self._read_imu() if block.ok.all() else None  # a bad period already: no second timeout
        imu_ok = imu is not None or not self.has_imu or not block.ok.all()
        self._imu = imu if imu is not None else self._imu
        done = time.perf_counter()
        self._account(now, written, read, done)
        state = self._decode(block, self._state, done - self._t0)
        self._state = state
        temperature = block.temperature.astype(float)
        late = (done - now) - 2.0 * self.control_dt  # write to answer, longer than two periods
        checks = self.monitor.check(
            state.time, block.ok, block.alert, temperature, block.first_missing, late, imu_ok
        )
        self._emit(checks)
        self._deliver()
        self._raise_if_tripped()
        return state

    def _arm_servo_watchdog(self, now: float) -> None:
        """Set the servos' Bus Watchdog at the first step, and again after a pause long enough
        for it to have fired (a fired watchdog refuses goals until it is written 0)."""
        period = self.config.servo_watchdog_s
        if period <= 0:
            return
        paused = self._last_step is not None and now - self._last_step > 0.8 * period
        if not self._servo_watchdog_on or paused:
            units = max(1, min(127, round(period / dm.WATCHDOG_UNIT)))
            self.bus.sync_write(dm.BUS_WATCHDOG, 1, np.zeros(len(SPEC.joints)))
            self.bus.sync_write(dm.BUS_WATCHDOG, 1, np.full(len(SPEC.joints), units))
            self._servo_watchdog_on = True
        self._last_step = now

    def read_state(self) -> RobotState:
        """The state read by the latest :meth:`step` (or at connect), without touching the bus."""
        self._deliver()
        return self._state

    @property
    def last_sent(self) -> np.ndarray:
        """The joint targets (27, rad / m) last written to the bus, after the safety clamps."""
        return self._sent.copy()

    def set_event_sink(self, sink) -> None:
        """Set the event sink and hand it the safety events queued so far."""
        super().set_event_sink(sink)
        self._deliver()

    def close(self) -> None:
        """Stop the watchdog, turn torque off (unless configured not to) and close the port."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        if self._previous_sigint is not None:
            signal.signal(signal.SIGINT, self._previous_sigint)
            self._previous_sigint = None
        if self.bus.is_open and self._torque_on and self.config.torque_off_on_close:
            event = self._torque_off(SafetyEvent(time.perf_counter() - self._t0, "torque_off", "close"))
            with self._events_lock:
                self._pending.append(event)
        self._deliver()
        self.bus.close()

    # --- safety -------------------------------------------------------------------------

    def _watch(self) -> None:
        limit = self.config.safety.watchdog_s
        while not self._stop.wait(min(0.01, limit / 5)):
            if self._tripped is not None:
                continue
            now = time.perf_counter()
            if self._interrupted:
                self._trip(SafetyEvent(now - self._t0, "torque_off", "interrupt", {"detail": "Ctrl-C"}))
            elif self._last_command is not None and now - self._last_command > limit:
                detail = f"no command for {now - self._last_command:.3f} s (limit {limit:g} s)"
                self._trip(SafetyEvent(now - self._t0, "torque_off", "watchdog", {"detail": detail}))

    def _on_sigint(self, signum, frame) -> None:
        self._interrupted = True
        previous = self._previous_sigint
        if callable(previous):
            previous(signum, frame)
        else:
            raise KeyboardInterrupt

    def _trip(self, event: SafetyEvent) -> None:
        """Torque off for ``event`` (once: the first cause is the one reported)."""
        with self._events_lock:
            if self._tripped is not None:
                return
            self._tripped = event
        event = self._torque_off(event)
        with self._events_lock:
            self._pending.append(event)

    def _torque_off(self, event: SafetyEvent) -> SafetyEvent:
        """Sync-write Torque Enable 0 to every servo; ``event`` with the bus error if that failed."""
        try:
            with self.bus.lock:
                self.bus.sync_write(dm.TORQUE_ENABLE, 1, np.zeros(len(SPEC.joints)))
                self._torque_on = False
        except BusError as exc:
            return SafetyEvent(event.t, event.action, event.reason, {**event.fields, "bus_error": str(exc)})
        return event

    def _emit(self, events: list[SafetyEvent]) -> None:
        for e in events:
            if e.action == "torque_off":
                self._trip(e)
            else:
                with self._events_lock:
                    self._pending.append(e)

    def _deliver(self) -> None:
        """Hand queued events to the sink, from the caller's thread (the writer is not shared)."""
        if threading.current_thread() is self._thread:
            return
        with self._events_lock:
            events, self._pending = self._pending, []
        sink = self._event_sink
        if sink is not None:
            for e in events:
                sink(e.t, "safety", **e.payload())

    def _raise_if_tripped(self) -> None:
        if self._tripped is not None:
            raise SafetyStop(f"{self.config.port}: torque off: {self._tripped.message()}")

    # --- readings -----------------------------------------------------------------------

    def _account(self, start: float, written: float, read: float, done: float) -> None:
        t = self.timing
        late = read - self._next_tick  # the read started this long after the period's end
        t.ticks += 1
        t.late.append(late)
        t.bus.append((written - start) + (done - read))
        if late > self.control_dt:
            t.late_ticks += 1
        self._next_tick += self.control_dt
        if done > self._next_tick:  # behind by more than a period: start counting afresh
            self._next_tick = done + self.control_dt

    def _decode(self, block: StateBlock, previous: RobotState | None, t: float) -> RobotState:
        cal = self.calibration
        position = cal.position(block.position)
        velocity = cal.velocity(block.velocity)
        effort = cal.effort(block.load * self._load_to_torque)
        if previous is not None and not block.ok.all():
            keep = ~block.ok  # a servo that did not answer keeps its last reading
            position[keep], velocity[keep], effort[keep] = (
                previous.position[keep],
                previous.velocity[keep],
                previous.effort[keep],
            )
        return RobotState(
            time=t,
            embodiment=getattr(self, "_embodiment", self.config.embodiment or "humanoid"),
            position=position,
            velocity=velocity,
            effort=effort,
            imu={} if self._imu is None else {"torso": self._imu},
        )

    def _read_imu(self) -> ImuReading | None:
        """The torso IMU from the mainboard's block, or ``None`` (no mainboard, or no answer)."""
        if not self.has_imu:
            return None
        raw = self.bus.read_block(dm.MAINBOARD_ID, dm.IMU_BLOCKS["torso"], dm.IMU_BLOCK_SIZE)
        if raw is None:
            return None
        v = np.frombuffer(raw, dtype="<f4").astype(float)
        return ImuReading(quat=v[0:4], angular_velocity=v[4:7], linear_acceleration=v[7:10])

    def temperatures(self) -> np.ndarray:
        """Present temperature (degC, 27) of every servo (one read each)."""
        return np.array(
            [self.bus.read(i, dm.PRESENT_TEMPERATURE, 1, "Present Temperature") for i in self.bus.ids]
        )


def check_servos(bus: DynamixelBus) -> list[int]:
    """Ping every spec servo on ``bus``; one :class:`ConnectError` naming every servo that is
    missing, of the wrong model or in shutdown. Returns the firmware versions."""
    problems, firmware = [], []
    for j in SPEC.joints:
        found = bus.ping(j.servo_id)
        expected = dm.servo_model(j.actuator)
        if found is None:
            problems.append(f"{servo_label(j.servo_id)} does not answer")
        elif found[0] != expected.model_number:
            problems.append(
                f"{servo_label(j.servo_id)}: expected {expected.name} "
                f"(model number {expected.model_number}), found {dm.model_name(found[0])}"
                + ("" if found[0] not in dm.MODEL_BY_NUMBER else f" ({found[0]})")
            )
        else:
            firmware.append(found[1])
            status = bus.read(j.servo_id, dm.HARDWARE_ERROR_STATUS, 1, "Hardware Error Status")
            if status:
                problems.append(
                    f"{servo_label(j.servo_id)} is in shutdown (Hardware Error Status 0x{status:02x}); "
                    "let it cool, then reboot it or power the robot off and on"
                )
    if problems:
        raise ConnectError(
            f"{bus.port_name} at {bus.baud} baud: expected the spec's {len(SPEC.joints)} servos (IDs "
            f"{SPEC.joints[0].servo_id}..{SPEC.joints[-1].servo_id}); " + "; ".join(problems)
        )
    return firmware


def _with_embodiment(state: RobotState, embodiment: str) -> RobotState:
    from dataclasses import replace

    return replace(state, embodiment=embodiment)
