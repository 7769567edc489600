"""The long-horizon task program: its phases as a small state machine over a ``LongHorizonSim``.

Phases run in order. Each has an action (``run``: it drives the robot, the arm and the magnet
tick by tick through a :class:`PhaseContext`), a success check on the simulation state
(:mod:`envs.long_horizon_task`) that must then hold for ``settle_s`` s, a timeout (s from the
phase's start, over action and settling together) and an optional abort condition checked every
tick (a fall). A phase without an action is not implemented yet: it fails the run at once with
the reason ``phase NAME not implemented yet``, never a silent success. The first failure ends the
run with its reason.

Events (``docs/recording_format.md`` §3; ``docs/long_horizon.md``), at simulation time (s):
``start`` (``layout``) and ``task`` (``text``: the whole task) at 0; per phase a ``task`` (``text``:
what the phase does, ``phase``, ``index``, ``timeout_s``) at its start and a ``success``
(``success``, ``phase``, ``reason``, ``detail``: the check's values) at its end, plus the
phases' own (``embodiment_switch``, the magnet's ``task`` events with an ``action``); finally
``end`` (``success``, ``reason``, ``phase``: the one that failed or ``null``, ``phases_done``).
Every control period records the joints, the arm, the IMUs, the flange pose (``/ee/pose``) and
the bottle's pose (``/object/pose``), base frame = world.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from envs.franka import FLANGE_SITE
from envs.long_horizon_scene import BOTTLE_BODY
from envs.long_horizon_sim import LongHorizonSim
from envs.long_horizon_task import CheckOutcome
from envs.robot import RobotState
from handroid_data import topics as tp
from handroid_data.episode_sink import EpisodeSink
from handroid_data.errors import HandroidError

if TYPE_CHECKING:
    from policies.velocity.evaluate import Controller

TASK_TEXT = (
    "switch to the humanoid and detach from the arm, walk round the obstacle, push the box into "
    "the arm's workspace, switch back to the hand and re-dock, put the bottle into the box"
)
"""The episode's task instruction (the first ``task`` event)."""


class ProgramError(HandroidError):
    """A bad phase or program parameter."""


def require_positive(config: object, names: Sequence[str]) -> None:
    """Raise a :class:`ProgramError` naming the first of ``config``'s fields ``names`` that is
    not a finite number > 0 (``"DockConfig: lift: expected a positive number, got 0"``)."""
    for name in names:
        value = getattr(config, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ProgramError(f"{type(config).__name__}: {name}: expected a positive number, got {value!r}")


MAX_JOINT_STEP = 0.04
"""Largest change (rad) of an arm joint target in one 20 ms control period (2 rad/s) where a
phase tracks a motion under IK every period: faster, a solve that jumps (a branch flip near a
singularity, the null-space slide of a posture pull) tears the plate off the magnet."""

Check = Callable[[LongHorizonSim], CheckOutcome]
Abort = Callable[[LongHorizonSim], str | None]


@dataclass(frozen=True)
class Phase:
    """One phase of the program.

    Args:
        name: short identifier (``switch_detach``), used in events and reasons.
        description: what the phase does (the text of its ``task`` event).
        check: its success check on the simulation state.
        timeout_s: time (s) from the phase's start within which the check must have held for
            ``settle_s``; past it the run fails.
        run: the phase's action, or ``None`` while the phase is not implemented.
        settle_s: how long (s) the check must hold without a break after the action.
        abort: called every tick; a returned text fails the phase at once with that reason.
        log_cloud: also record the bottle's 512-point cloud every tick (``/points``, base frame:
            what the diffusion grasp policy observes), for a phase whose recording is a grasp
            demonstration.
    """

    name: str
    description: str
    check: Check
    timeout_s: float
    run: Callable[[PhaseContext], None] | None = None
    settle_s: float = 0.5
    abort: Abort | None = None
    log_cloud: bool = False

    def __post_init__(self) -> None:
        if not self.name or not self.name.isidentifier():
            raise ProgramError(f"name: expected an identifier, got {self.name!r}")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise ProgramError(
                f"{self.name}: timeout_s: expected a positive number of seconds, got {self.timeout_s}"
            )
        if not (math.isfinite(self.settle_s) and 0 <= self.settle_s < self.timeout_s):
            raise ProgramError(
                f"{self.name}: settle_s: expected 0 <= settle_s < timeout_s ({self.timeout_s} s), "
                f"got {self.settle_s}"
            )


@dataclass(frozen=True)
class PhaseResult:
    """How one phase ended: times in s of simulation; ``detail`` is the check's last reading."""

    name: str
    success: bool
    reason: str
    start_s: float
    end_s: float
    detail: str


@dataclass(frozen=True)
class RunResult:
    """How the run ended; ``failed_phase`` is ``None`` on success."""

    success: bool
    reason: str
    failed_phase: str | None
    phases: tuple[PhaseResult, ...] = field(default_factory=tuple)
    end_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """As JSON-ready values."""
        return asdict(self)


class _PhaseStop(Exception):
    """Raised inside a tick to end the current phase with ``reason`` (timeout or abort)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class PhaseContext:
    """What a phase's action works with: the simulation, ticks that record and supervise, and
    events. Every tick past the phase's deadline, or on which its abort condition speaks, ends
    the phase (the action is interrupted).

    ``walker``: a humanoid controller (a velocity teacher's or a distilled student's,
    :class:`policies.velocity.evaluate.Controller`); while set, every tick that sends no joint
    targets asks it for them, so a
    walking humanoid keeps balancing through the settling time and into the next phase (the
    program hands it on); ``None``: the targets in force are kept.
    """

    def __init__(
        self, sim: LongHorizonSim, sink: EpisodeSink | None, phase: Phase, walker: Controller | None = None
    ) -> None:
        self.sim, self.sink, self.phase = sim, sink, phase
        self.start_s = sim.data.time
        self.deadline_s = self.start_s + phase.timeout_s
        self.walker = walker
        self.state = sim.read_state()

    @property
    def elapsed_s(self) -> float:
        """Time (s) since the phase started."""
        return self.sim.data.time - self.start_s

    def event(self, kind: str, **fields: Any) -> None:
        """Log an event of the phase (``phase`` added) at the simulation time."""
        if self.sink is not None:
            self.sink.log_event(self.sim.data.time, kind, phase=self.phase.name, **fields)

    def tick(
        self, joint_targets: np.ndarray | None = None, arm_targets: np.ndarray | None = None
    ) -> RobotState:
        """Send targets (``None``: the walker's, or keep those in force), advance one control
        period; returns the state after it."""
        if joint_targets is None and self.walker is not None:
            joint_targets = self.walker.targets(self.state)
        if joint_targets is not None or arm_targets is not None:
            self.sim.command(self.sim.joint_targets if joint_targets is None else joint_targets, arm_targets)
        self.state = self.sim.step()
        return self.state

    def fail(self, reason: str) -> None:
        """End the phase now as failed, with the reason ``phase NAME failed: reason``."""
        raise _PhaseStop(f"phase {self.phase.name} failed: {reason}")

    def hold(self, seconds: float) -> None:
        """Keep every target for ``seconds`` s."""
        for _ in range(int(round(seconds / self.sim.control_dt))):
            self.tick()

    def move_arm(self, goal: np.ndarray, seconds: float) -> None:
        """Move the arm's targets to ``goal`` (7, rad) along a cosine profile over ``seconds`` s."""
        start = self.sim.arm_targets
        steps = max(1, int(round(seconds / self.sim.control_dt)))
        for k in range(1, steps + 1):
            s = 0.5 - 0.5 * math.cos(math.pi * k / steps)
            self.tick(arm_targets=start + s * (np.asarray(goal) - start))

    def supervise(self, state: RobotState) -> None:
        """After every tick (``LongHorizonSim.on_tick``): record it, then stop the phase past
        its deadline or on its abort condition."""
        if self.sink is not None:
            log_tick(self.sink, self.sim, state)
            if self.phase.log_cloud:
                self.sink.log_points(state.time, self.sim.bottle_cloud.at(*self.sim.bottle_pose()))
        if self.phase.abort is not None:
            reason = self.phase.abort(self.sim)
            if reason is not None:
                raise _PhaseStop(f"phase {self.phase.name} failed: {reason}")
        if self.sim.data.time > self.deadline_s + 1e-9:
            detail = self.phase.check(self.sim).detail
            raise _PhaseStop(f"phase {self.phase.name} timed out after {self.phase.timeout_s:g} s: {detail}")


def log_tick(sink: EpisodeSink, sim: LongHorizonSim, state: RobotState, commands: bool = True) -> None:
    """One control period's streams, the state ``state`` at the period's end (``state.time``):
    the joints, the arm, the IMUs, the flange pose and the bottle's pose (base frame = world);
    with ``commands``, the joint and arm targets that drove the period, stamped at its start
    (``state.time - control_dt``: a command is logged when it is sent, as the teleop loop
    does, so a dataset pairs each state with the targets sent next)."""
    t = state.time
    sink.log_joint_states(t, state.position, state.velocity, state.effort)
    sink.log_arm_joint_states(t, state.arm_position, state.arm_velocity, state.arm_effort)
    if commands:
        sink.log_joint_commands(t - sim.control_dt, sim.joint_targets)
        sink.log_arm_joint_commands(t - sim.control_dt, sim.arm_targets)
    for name, imu in state.imu.items():
        sink.log_imu(name, t, imu.quat, imu.angular_velocity, imu.linear_acceleration)
    m, d = sim.model, sim.data
    site = m.site(FLANGE_SITE).id
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, d.site_xmat[site])
    sink.log_pose(tp.EE_POSE, t, d.site_xpos[site], quat)
    body = m.body(BOTTLE_BODY).id
    sink.log_pose(tp.OBJECT_POSE, t, d.xpos[body], d.xquat[body])


def _settle(ctx: PhaseContext) -> CheckOutcome:
    """Tick until the phase's check has held for ``settle_s`` without a break (a tick past the
    deadline raises); returns the passing outcome."""
    phase, sim = ctx.phase, ctx.sim
    held_since: float | None = None
    while True:
        outcome = phase.check(sim)
        if outcome.passed:
            held_since = sim.data.time if held_since is None else held_since
            if sim.data.time - held_since >= phase.settle_s - 1e-9:
                return outcome
        else:
            held_since = None
        ctx.tick()


def _run_phase(
    sim: LongHorizonSim, sink: EpisodeSink | None, phase: Phase, index: int, walker: Controller | None
) -> tuple[PhaseResult, Controller | None]:
    ctx = PhaseContext(sim, sink, phase, walker)
    ctx.event("task", text=phase.description, index=index, timeout_s=phase.timeout_s)
    if phase.run is None:
        reason, success, detail = f"phase {phase.name} not implemented yet", False, phase.check(sim).detail
    else:
        sim.on_tick = ctx.supervise
        try:
            phase.run(ctx)
            detail, reason, success = _settle(ctx).detail, "done", True
        except _PhaseStop as stop:
            detail, reason, success = phase.check(sim).detail, stop.reason, False
        finally:
            sim.on_tick = None
    ctx.event("success", success=success, reason=reason, detail=detail)
    return PhaseResult(phase.name, success, reason, ctx.start_s, sim.data.time, detail), ctx.walker


def run_program(sim: LongHorizonSim, phases: Sequence[Phase], sink: EpisodeSink | None = None) -> RunResult:
    """Run ``phases`` in order on ``sim`` (as it stands: reset it first) until one fails.

    Args:
        sim: the simulation, reset to its layout.
        phases: the program (``policies.long_horizon.phases.long_horizon_phases()``).
        sink: where the episode is recorded (an ``EpisodeWriter``), or ``None``.

    Returns:
        The :class:`RunResult`; the ``end`` event carries its ``success`` and ``reason``. An
        exception inside a phase (a bug, Ctrl-C) is logged as the ``end`` event's reason
        (``phase NAME raised TYPE: message``) and re-raised.
    """
    if not phases:
        raise ProgramError("phases: expected at least one phase, got none")
    names = [p.name for p in phases]
    if len(set(names)) != len(names):
        raise ProgramError(f"phases: expected distinct names, got {names}")
    if sink is not None:
        t0 = sim.data.time
        sink.log_event(t0, "start", layout=asdict(sim.layout))
        sink.log_event(t0, "task", text=TASK_TEXT, phases=names)
        log_tick(sink, sim, sim.read_state(), commands=False)  # the first period logs its targets
    results: list[PhaseResult] = []
    walker: Controller | None = None
    for index, phase in enumerate(phases):
        try:
            result, walker = _run_phase(sim, sink, phase, index, walker)
        except BaseException as exc:  # a bug or Ctrl-C: the recording still ends with the reason
            if sink is not None:
                reason = f"phase {phase.name} raised {type(exc).__name__}: {exc}"
                sink.log_event(sim.data.time, "end", success=False, reason=reason, phase=phase.name)
            raise
        results.append(result)
        if not result.success:
            break
    failed = next((r for r in results if not r.success), None)
    run = RunResult(
        success=failed is None,
        reason="every phase done" if failed is None else failed.reason,
        failed_phase=None if failed is None else failed.name,
        phases=tuple(results),
        end_s=sim.data.time,
    )
    if sink is not None:
        sink.log_event(
            run.end_s,
            "end",
            success=run.success,
            reason=run.reason,
            phase=run.failed_phase,
            phases_done=[r.name for r in results if r.success],
        )
    return run
