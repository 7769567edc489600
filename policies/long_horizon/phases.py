"""The long-horizon task's phases (``docs/long_horizon.md``): the first implemented, the rest named.

1. ``switch_detach`` (implemented): hanging on the energised flange, Handroid moves from the hand
   to the humanoid pose (``Robot.switch_embodiment``: the slides carry modules II and V up by
   their 75 mm travel, the digits become head, arms and legs), settles, the magnet is released,
   the humanoid drops its ~15 mm onto its feet and stands under its servos, and the arm draws
   the flange back and up out of its way.
2. ``navigate`` (implemented): walk round the obstacle to the push start behind the box, facing
   the goal, under the velocity policy (:mod:`policies.long_horizon.walking`).
3. ``push`` (implemented): walk the box into its goal region in the arm's workspace, keeping it
   on the line from the goal through its centre.
4. ``dock`` (implemented): the humanoid crouches onto its hands (keyframes of the pushup motion),
   the FR3 brings the energised flange onto its back plate under IK, lifts it, and the robot
   switches to the hand on the magnet (:mod:`policies.long_horizon.docking`).
5. ``pick_place`` (implemented, **scripted**, not the diffusion grasp policy): the re-docked hand
   grasps the bottle from the side with a power grasp, the FR3 carries it over the box under IK
   and lowers it in, the hand opens and withdraws (:mod:`policies.long_horizon.pick_place`).

Every phase has its action. A run can start at any phase from that
phase's nominal start state (:mod:`policies.long_horizon.start_states`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np

from envs.handroid_body import TORSO
from envs.long_horizon_scene import BOX_BODY, BOX_GOAL_XY, LongHorizonLayout
from envs.long_horizon_sim import LongHorizonSim
from envs.long_horizon_task import (
    body_pose,
    check_dock,
    check_navigate,
    check_pick_place,
    check_push,
    check_switch_detach,
    fallen,
)
from envs.velocity_task import DEFAULT_POSE
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from policies.long_horizon.docking import (
    RETREAT_OFFSET,
    DockConfig,
    offset_flange_target,
    play_poses,
    run_dock,
)
from policies.long_horizon.pick_place import PickPlaceConfig, run_pick_place
from policies.long_horizon.program import TASK_TEXT, Phase, PhaseContext, ProgramError, RunResult, run_program
from policies.long_horizon.start_states import dock_standing_pose, nominal_start
from policies.long_horizon.walking import (
    PushConfig,
    WalkConfig,
    back_off,
    navigation_route,
    push_box,
    walk_route,
)

PHASE_NAMES: tuple[str, ...] = ("switch_detach", "navigate", "push", "dock", "pick_place")


@dataclass(frozen=True)
class SwitchDetachConfig:
    """The first phase's timing and the arm's retreat.

    Args:
        switch_s: duration (s) of the hand -> humanoid joint motion while hanging.
        hang_s: time (s) hanging in the humanoid pose before the release.
        land_s: time (s) between the release and the arm's retreat (the drop and landing).
        retract_s: duration (s) of the arm's retreat.
        retract_offset: where the flange goes (m, world) relative to the dock: 8 cm back from
            the robot's back (-y) and 5 cm up, clear of the standing humanoid.
    """

    switch_s: float = 2.0
    hang_s: float = 0.3
    land_s: float = 1.0
    retract_s: float = 1.0
    retract_offset: tuple[float, float, float] = RETREAT_OFFSET

    def __post_init__(self) -> None:
        for name in ("switch_s", "hang_s", "land_s", "retract_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ProgramError(f"{name}: expected a positive number of seconds, got {value!r}")

    @property
    def action_s(self) -> float:
        """Length (s) of the whole action."""
        return self.switch_s + self.hang_s + self.land_s + self.retract_s


@dataclass(frozen=True)
class ProgramConfig:
    """The program's per-phase timeouts (s) and the first phase's settings.

    Args:
        timeouts: phase name -> timeout (s); every name of :data:`PHASE_NAMES`.
        settle_s: how long (s) each phase's check must hold.
        switch_detach: the first phase's timing.
        walk: how the velocity policy is commanded (``navigate``, ``push``, the walk to the
            docking spot).
        push: how the box is pushed.
        dock: the docking posture and the arm's approach.
        pick_place: the grasp (by the diffusion grasp policy or scripted) and the placing of the bottle.
    """

    timeouts: dict[str, float] = field(
        default_factory=lambda: {
            "switch_detach": 8.0,
            "navigate": 60.0,
            "push": 60.0,
            "dock": 45.0,
            "pick_place": 30.0,
        }
    )
    settle_s: float = 0.5
    switch_detach: SwitchDetachConfig = field(default_factory=SwitchDetachConfig)
    walk: WalkConfig = field(default_factory=WalkConfig)
    push: PushConfig = field(default_factory=PushConfig)
    dock: DockConfig = field(default_factory=DockConfig)
    pick_place: PickPlaceConfig = field(default_factory=PickPlaceConfig)

    def __post_init__(self) -> None:
        if sorted(self.timeouts) != sorted(PHASE_NAMES):
            raise ProgramError(
                f"timeouts: expected one per phase {list(PHASE_NAMES)}, got {sorted(self.timeouts)}"
            )


def run_switch_detach(ctx: PhaseContext, config: SwitchDetachConfig) -> None:
    """Phase 1's action: switch to the humanoid on the magnet, release, land, retract the arm."""
    sim = ctx.sim
    retract = offset_flange_target(sim, config.retract_offset)
    sim.switch_embodiment("humanoid", duration=config.switch_s)
    ctx.event("embodiment_switch", embodiment="humanoid")
    ctx.hold(config.hang_s)
    sim.magnet.release()
    ctx.event("task", text="release the electromagnetic flange", action="magnet_release")
    ctx.hold(config.land_s)
    ctx.move_arm(retract, config.retract_s)


def run_navigate(ctx: PhaseContext, config: WalkConfig) -> None:
    """Phase 2's action: the velocity policy takes over the standing humanoid, backs off from
    the dock (:func:`~policies.long_horizon.walking.back_off`) and walks the route of
    :func:`~policies.long_horizon.walking.navigation_route` (from where the robot and the box
    stand now) to the push start, arriving facing the goal."""
    back_off(ctx, config)
    box, _ = body_pose(ctx.sim, BOX_BODY)
    torso, _ = body_pose(ctx.sim, TORSO)
    route, final_heading = navigation_route(ctx.sim.layout, box[:2], torso[:2])
    ctx.event(
        "task",
        text="walk round the obstacle to the push start",
        action="walk",
        policy=str(config.policy),
        route=np.round(route, 4).tolist(),
        heading=round(final_heading, 4),
    )
    walk_route(ctx, route, final_heading, config)


def run_push(ctx: PhaseContext, walk: WalkConfig, push: PushConfig) -> None:
    """Phase 3's action: walk the box into its goal region (:func:`~policies.long_horizon.
    walking.push_box`), then stand."""
    ctx.event("task", text="push the box toward its goal", action="push", goal=list(BOX_GOAL_XY))
    push_box(ctx, walk, push)


STAND_S = 0.5
"""Seconds of each step between the walk to the docking spot and the crouch."""


def run_walk_and_dock(ctx: PhaseContext, walk: WalkConfig, dock: DockConfig) -> None:
    """Phase 4's action: a humanoid still under the walker (after a real push) first walks to
    the docking spot behind the box where the push left it
    (:func:`~policies.long_horizon.start_states.dock_standing_pose`, where the arm reaches its
    back plate), facing the way it walks until close and then turning on the spot (it barely
    steps sideways), stands for ``STAND_S``, moves its joint targets to the default pose over
    ``STAND_S`` and holds them as long, both under the dock's ankle balance (the pose the
    crouch starts from at the nominal start); then :func:`~policies.long_horizon.docking.run_dock`."""
    if ctx.walker is not None:
        spot, heading = dock_standing_pose(ctx.sim.layout.box_xy, body_pose(ctx.sim, BOX_BODY)[0])
        ctx.event("task", text="walk to the docking spot", action="walk", route=np.round(spot, 4).tolist())
        walk_route(ctx, spot[None], heading, replace(walk, face_radius=0.08, arrive_radius=0.05))
        ctx.hold(STAND_S)  # the walker stands (command zero) ...
        ctx.walker = None  # ... then the default pose, where the crouch's keyframes begin
        nominal = play_poses(ctx, np.stack([DEFAULT_POSE, DEFAULT_POSE]), STAND_S, dock.balance)
        run_dock(ctx, dock, nominal)
    else:
        run_dock(ctx, dock)


def _fallen_once_free(sim: LongHorizonSim) -> str | None:
    """A fall counts only once the magnet has let go."""
    return None if sim.magnet.attached else fallen(sim)


def long_horizon_phases(config: ProgramConfig | None = None) -> tuple[Phase, ...]:
    """The task's five phases in order (:data:`PHASE_NAMES`), each with its action."""
    config = config or ProgramConfig()
    t, s = config.timeouts, config.settle_s
    actions = {"switch_detach": config.switch_detach, "dock": config.dock, "pick_place": config.pick_place}
    for name, action_s in ((n, a.action_s) for n, a in actions.items()):
        if action_s + s >= t[name]:
            raise ProgramError(
                f"timeouts: {name}: expected more than the action and settling "
                f"({action_s + s:g} s), got {t[name]:g} s"
            )
    return (
        Phase(
            "switch_detach",
            "switch to the humanoid and detach from the flange",
            check_switch_detach,
            t["switch_detach"],
            run=partial(run_switch_detach, config=config.switch_detach),
            settle_s=s,
            abort=_fallen_once_free,
        ),
        Phase(
            "navigate",
            "walk round the obstacle to the back of the box",
            check_navigate,
            t["navigate"],
            run=partial(run_navigate, config=config.walk),
            settle_s=s,
            abort=fallen,
        ),
        Phase(
            "push",
            "push the box into the arm's workspace",
            check_push,
            t["push"],
            run=partial(run_push, walk=config.walk, push=config.push),
            settle_s=s,
            abort=fallen,
        ),
        Phase(
            "dock",
            "re-dock on the flange and switch back to the hand",
            check_dock,
            t["dock"],
            run=partial(run_walk_and_dock, walk=config.walk, dock=config.dock),
            settle_s=s,
        ),
        Phase(
            "pick_place",
            "grasp the bottle and place it into the box",
            check_pick_place,
            t["pick_place"],
            run=partial(run_pick_place, config=config.pick_place),
            settle_s=s,
            log_cloud=True,
        ),
    )


def run_episode(
    seed: int,
    record: Path | None = None,
    config: ProgramConfig | None = None,
    until: str | None = None,
    start_at: str | None = None,
) -> tuple[RunResult, LongHorizonLayout]:
    """Run the program once on the layout of ``seed`` (:meth:`LongHorizonLayout.from_seed`).

    Args:
        seed: the layout's seed (``EVAL_SEEDS`` are held out for evaluation).
        record: an MCAP file to record the episode to (source ``synthetic``, embodiment at the
            start, object ``bottle``), or ``None``.
        config: the program's timeouts and phase settings.
        until: run the phases up to and including this one (one of :data:`PHASE_NAMES`);
            ``None``: to the last.
        start_at: start at this phase, from its nominal start state
            (:func:`~policies.long_horizon.start_states.nominal_start`): a measurement of the
            phases from there, not of the whole sequence; ``None``: the first phase.

    Returns:
        The run's result and the layout it ran on.
    """
    for name, value in (("until", until), ("start_at", start_at)):
        if value is not None and value not in PHASE_NAMES:
            raise ProgramError(f"{name}: expected one of {list(PHASE_NAMES)}, got {value!r}")
    first = PHASE_NAMES.index(start_at) if start_at is not None else 0
    last = PHASE_NAMES.index(until) if until is not None else len(PHASE_NAMES) - 1
    if last < first:
        raise ProgramError(f"until: expected {start_at!r} or a later phase, got {until!r}")
    layout = LongHorizonLayout.from_seed(seed)
    sim = LongHorizonSim(layout, cloud_seed=seed)
    if start_at is not None:
        nominal_start(sim, start_at)
    phases = long_horizon_phases(config)[first : last + 1]
    if record is None:
        return run_program(sim, phases), layout
    meta = EpisodeMetadata(
        embodiment=sim.embodiment, task=TASK_TEXT, object="bottle", source="synthetic", seed=seed
    )
    with EpisodeWriter(record, meta) as writer:
        return run_program(sim, phases, writer), layout
