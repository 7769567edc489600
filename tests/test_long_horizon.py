"""The long-horizon task (issue 25): its scene and layout, the electromagnetic flange, the phase
checks on hand-built states, and the task program (timeouts, failures, the recording, a short run
of the first phase)."""

from __future__ import annotations

import json
import math
from functools import partial

import mujoco
import numpy as np
import pytest

from envs.arm_ik import ArmIK
from envs.checks import geometry_extent
from envs.handroid_body import PLATE_QUAT, TORSO, TORSO_HALF
from envs.long_horizon_scene import (
    BOTTLE_BODY,
    BOX,
    BOX_BODY,
    BOX_GOAL_XY,
    DOCK_ARM_Q,
    DOCK_CLEARANCE,
    DOCK_HEADING,
    DOCK_TORSO_POS,
    EVAL_SEEDS,
    MAGNET_FACE_SITE,
    OBSTACLE_BODY,
    RANGES,
    LayoutError,
    LongHorizonLayout,
    yaw_quat,
)
from envs.long_horizon_sim import LongHorizonSim
from envs.long_horizon_task import (
    CheckOutcome,
    check_dock,
    check_navigate,
    check_pick_place,
    check_push,
    check_switch_detach,
    fallen,
    feet_on_floor,
    push_start,
)
from envs.scenes import load_model
from handroid_data.episode_reader import EpisodeReader
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from handroid_data.spec import SPEC
from handroid_data.topics import OBJECT_POSE
from policies.long_horizon import (
    PHASE_NAMES,
    TASK_TEXT,
    Phase,
    ProgramConfig,
    SwitchDetachConfig,
    long_horizon_phases,
    run_program,
)
from policies.long_horizon.phases import run_switch_detach
from policies.long_horizon.program import ProgramError


@pytest.fixture(scope="module")
def sim() -> LongHorizonSim:
    """One simulation for the module; every test resets it first."""
    return LongHorizonSim()


def _steps(sim: LongHorizonSim, seconds: float) -> None:
    for _ in range(int(round(seconds / sim.control_dt))):
        sim.step()


def _torso(sim: LongHorizonSim) -> np.ndarray:
    return sim.data.xpos[sim.model.body(TORSO).id].copy()


# --- scene and layout ----------------------------------------------------------------------


def test_layout_is_drawn_from_the_documented_ranges_by_the_seed() -> None:
    assert LongHorizonLayout.from_seed(3) == LongHorizonLayout.from_seed(3)
    assert LongHorizonLayout.from_seed(3) != LongHorizonLayout.from_seed(4)
    assert LongHorizonLayout.sample(np.random.default_rng(7)) == LongHorizonLayout.from_seed(7)
    rng = np.random.default_rng(0)
    for layout in [LongHorizonLayout.sample(rng) for _ in range(200)] + [LongHorizonLayout.nominal()]:
        assert RANGES.obstacle_x.contains(layout.obstacle_xy[0]) and RANGES.box_y.contains(layout.box_xy[1])
        assert RANGES.bottle_y.contains(layout.bottle_xy[1])
        # Disjoint: the obstacle's far corner stays short of the box's nearest one.
        assert layout.box_xy[0] - math.hypot(*BOX.half[:2]) > layout.obstacle_xy[0] + math.hypot(0.05, 0.05)
    assert len(EVAL_SEEDS) == 20 and min(EVAL_SEEDS) >= 10_000
    with pytest.raises(LayoutError, match=r"box_xy\[0\]: expected a value in \[0.9, 1.0\], got 0.5"):
        LongHorizonLayout((0.55, 0.22), 0.0, (0.5, 0.55), 0.0, (0.36, -0.27))
    with pytest.raises(LayoutError, match=r"bottle_xy: expected \(x, y\) in m, got \(0.36,\)"):
        LongHorizonLayout((0.55, 0.22), 0.0, (0.95, 0.55), 0.0, (0.36,))
    with pytest.raises(LayoutError, match="seed: expected an integer >= 0, got -1"):
        LongHorizonLayout.from_seed(-1)


def test_scene_starts_docked_as_a_hand_above_the_floor(sim: LongHorizonSim) -> None:
    sim.reset()
    pos, quat = ArmIK().flange_pose(np.array(DOCK_ARM_Q))
    np.testing.assert_allclose(pos, [DOCK_TORSO_POS[0], -0.034, DOCK_TORSO_POS[2]], atol=1e-3)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    np.testing.assert_allclose(rot.reshape(3, 3)[:, 2], [0.0, 1.0, 0.0], atol=1e-3)  # flange axis +y
    np.testing.assert_allclose(_torso(sim), DOCK_TORSO_POS, atol=1e-3)
    assert sim.embodiment == "hand" and sim.magnet.attached and sim.magnet.distance < 1e-5
    lowest, _ = geometry_extent(sim.model, sim.data)
    assert 0.005 < lowest < 0.012  # hand pose: soles 8.5 mm above the floor
    sim.reset(embodiment="humanoid")
    assert geometry_extent(sim.model, sim.data)[0] == pytest.approx(DOCK_CLEARANCE, abs=1e-3)
    sim.reset()
    robot_root = sim.model.body(TORSO).id
    for c in sim.data.contact[: sim.data.ncon]:  # nothing touches the robot, the arm nothing but...
        bodies = {sim.model.body_rootid[sim.model.geom_bodyid[g]] for g in (c.geom1, c.geom2)}
        assert robot_root not in bodies
        names = {sim.model.geom(g).name for g in (c.geom1, c.geom2)}
        assert "floor" in names  # ...the props resting on the floor


def test_layout_places_the_props_at_rest(sim: LongHorizonSim) -> None:
    layout = LongHorizonLayout.from_seed(11)
    sim.reset(layout=layout)
    m, d = sim.model, sim.data
    np.testing.assert_allclose(d.xpos[m.body(OBSTACLE_BODY).id][:2], layout.obstacle_xy)
    np.testing.assert_allclose(d.xpos[m.body(BOX_BODY).id][:2], layout.box_xy)
    np.testing.assert_allclose(d.xpos[m.body(BOTTLE_BODY).id][:2], layout.bottle_xy)
    start = {b: d.xpos[m.body(b).id].copy() for b in (BOX_BODY, BOTTLE_BODY)}
    _steps(sim, 0.5)
    for b, p in start.items():
        assert np.linalg.norm(d.xpos[m.body(b).id] - p) < 2e-3, b
    sim.reset(layout=LongHorizonLayout.nominal())


@pytest.mark.parametrize(("force", "slides"), [(0.45, False), (0.8, True)])
def test_box_slides_under_a_push_a_small_humanoid_can_give(sim: LongHorizonSim, force, slides) -> None:
    """0.20 kg at friction 0.3: it slides above 0.59 N and stays below."""
    sim.reset()
    box = sim.model.body(BOX_BODY).id
    start = sim.data.xpos[box].copy()
    for _ in range(25):
        sim.data.xfrc_applied[box, 0] = -force
        sim.step()
    sim.data.xfrc_applied[box] = 0.0
    moved = float(np.linalg.norm(sim.data.xpos[box] - start))
    assert (moved > 0.05) if slides else (moved < 1e-3), moved


# --- the electromagnetic flange ------------------------------------------------------------


def _place_plate(sim: LongHorizonSim, gap: float, angle: float = 0.0) -> None:
    """Put the (released) robot so that its plate is ``gap`` m off the magnet's face along the
    face's axis and turned by ``angle`` rad about the face's x axis; at rest."""
    m, d = sim.model, sim.data
    sim.magnet.release()
    face = m.site(MAGNET_FACE_SITE).id
    r_face = d.site_xmat[face].reshape(3, 3)
    c, s = math.cos(angle), math.sin(angle)
    r_plate = r_face @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    p_plate = d.site_xpos[face] + gap * r_face[:, 2]
    plate_in_torso = np.zeros(9)
    mujoco.mju_quat2Mat(plate_in_torso, np.array(PLATE_QUAT))
    r_torso = r_plate @ plate_in_torso.reshape(3, 3).T
    p_torso = p_plate - r_torso @ np.array([-TORSO_HALF[0], 0.0, 0.0])
    adr = m.joint("handroid_root").qposadr[0]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, r_torso.reshape(9))
    d.qpos[adr : adr + 3], d.qpos[adr + 3 : adr + 7] = p_torso, quat
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    assert sim.magnet.distance == pytest.approx(gap, abs=1e-6)
    assert sim.magnet.angle == pytest.approx(abs(angle), abs=1e-6)


@pytest.mark.parametrize(
    ("gap", "angle"), [(0.003, 0.0), (0.0045, math.radians(4.0)), (0.0, math.radians(3.0))]
)
def test_magnet_catches_a_plate_inside_the_capture_region_and_holds_the_robot(sim, gap, angle) -> None:
    sim.reset()
    _place_plate(sim, gap, angle)
    start = _torso(sim)
    assert sim.magnet.engage() and sim.magnet.attached
    assert np.linalg.norm(_torso(sim) - start) < 1e-9  # caught where it was: no jump
    _steps(sim, 1.0)
    assert sim.magnet.attached and sim.magnet.breakaways == 0
    assert sim.magnet.distance < 5e-4 and sim.magnet.angle < math.radians(0.5)  # drawn onto its seat
    assert np.linalg.norm(_torso(sim) - start) < gap + 0.004  # the seat plus the arm's sag
    weight = sum(
        sim.model.body_mass[b]
        for b in range(sim.model.nbody)
        if sim.model.body_rootid[b] == sim.model.body(TORSO).id
    )
    assert sim.magnet.load == pytest.approx(weight * 9.81, rel=0.1)  # it carries the robot's weight


@pytest.mark.parametrize(("gap", "angle"), [(0.007, 0.0), (0.002, math.radians(8.0))])
def test_magnet_outside_the_capture_region_holds_nothing(sim, gap, angle) -> None:
    sim.reset()
    _place_plate(sim, gap, angle)
    z0 = _torso(sim)[2]
    assert not sim.magnet.engage() and sim.magnet.energised
    _steps(sim, 0.5)
    assert not sim.magnet.attached
    assert _torso(sim)[2] < z0 - 0.008  # it fell to the floor
    assert sim.magnet.distance > 0.01


def test_an_energised_magnet_catches_a_plate_brought_into_the_region(sim) -> None:
    sim.reset()
    _place_plate(sim, 0.008)
    assert not sim.magnet.engage()
    _place_plate(sim, 0.002)  # (releases it again, as a placement does)
    sim.magnet.energised = True
    sim.magnet.update(sim.control_dt)
    assert sim.magnet.attached


def test_release_lets_the_robot_fall_away(sim) -> None:
    sim.reset()
    z0 = _torso(sim)[2]
    _steps(sim, 0.2)
    assert sim.magnet.attached
    sim.magnet.release()
    assert not sim.magnet.attached and not sim.magnet.energised
    _steps(sim, 0.3)
    assert not sim.magnet.attached and sim.magnet.distance > 0.01
    assert _torso(sim)[2] < z0 - 0.008


@pytest.mark.parametrize(("pull", "holds"), [(120.0, True), (260.0, False)])
def test_the_plate_breaks_away_above_the_holding_force(sim, pull, holds) -> None:
    """180 N: a 120 N pull off the face is held, 260 N tears the plate off."""
    sim.reset()
    torso = sim.model.body(TORSO).id
    axis = sim.data.site_xmat[sim.model.site(MAGNET_FACE_SITE).id].reshape(3, 3)[:, 2]
    for _ in range(5):
        sim.data.xfrc_applied[torso, :3] = pull * axis
        sim.step()
    sim.data.xfrc_applied[torso] = 0.0
    assert sim.magnet.attached == holds
    assert sim.magnet.breakaways == (0 if holds else 1)


# --- the phases' checks on hand-built states -----------------------------------------------

STAND_Z = float(load_model("humanoid").key("home").qpos[2])  # torso height standing, soles 0.5 mm up


def _set_free(sim: LongHorizonSim, joint: str, pos, quat) -> None:
    m, d = sim.model, sim.data
    adr, dof = m.joint(joint).qposadr[0], m.joint(joint).dofadr[0]
    d.qpos[adr : adr + 3], d.qpos[adr + 3 : adr + 7] = pos, quat
    d.qvel[dof : dof + 6] = 0.0
    mujoco.mj_forward(m, d)


def _stand(sim: LongHorizonSim, xy, yaw: float) -> None:
    """The detached humanoid standing at ``xy`` facing ``yaw``, settled 0.3 s under its servos."""
    sim.reset(embodiment="humanoid")
    sim.magnet.release()
    _set_free(sim, "handroid_root", [*xy, STAND_Z], yaw_quat(yaw))
    _steps(sim, 0.3)


def _tilted(angle: float, yaw: float = 0.0) -> np.ndarray:
    """wxyz of a yaw followed by a tilt of ``angle`` rad about the body's x axis."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, yaw_quat(yaw), np.array([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0]))
    return out


def test_switch_detach_check(sim: LongHorizonSim) -> None:
    sim.reset()
    outcome = check_switch_detach(sim)
    assert not outcome.passed
    assert "embodiment hand (want humanoid)" in outcome.detail and "magnet attached" in outcome.detail
    _stand(sim, DOCK_TORSO_POS[:2], DOCK_HEADING)
    outcome = check_switch_detach(sim)
    assert outcome.passed, outcome.detail
    torso = _torso(sim)
    _set_free(sim, "handroid_root", torso + [0.0, 0.0, 0.005], _tilted(0.0, DOCK_HEADING))
    assert "soles on the floor: left False, right False" in check_switch_detach(sim).detail
    _set_free(sim, "handroid_root", torso, _tilted(math.radians(30.0), DOCK_HEADING))
    assert "tilt 30.0 deg (<= 15)" in check_switch_detach(sim).detail


def test_navigate_check(sim: LongHorizonSim) -> None:
    start, yaw = push_start(np.array(sim.layout.box_xy))
    assert np.linalg.norm(start - np.array(BOX_GOAL_XY)) > np.linalg.norm(
        np.array(sim.layout.box_xy) - BOX_GOAL_XY
    )
    _stand(sim, start, yaw)
    assert check_navigate(sim).passed, check_navigate(sim).detail
    _stand(sim, start, yaw + math.pi / 2)
    assert "heading error 90.0 deg (<= 20)" in check_navigate(sim).detail
    _stand(sim, DOCK_TORSO_POS[:2], DOCK_HEADING)
    assert "m from the push start (<= 0.08)" in check_navigate(sim).detail


def test_push_check(sim: LongHorizonSim) -> None:
    _stand(sim, DOCK_TORSO_POS[:2], DOCK_HEADING)
    outcome = check_push(sim)
    assert not outcome.passed and "m from its goal (<= 0.1)" in outcome.detail
    _set_free(sim, "push_box_root", [*BOX_GOAL_XY, 0.0], yaw_quat(0.3))
    assert check_push(sim).passed, check_push(sim).detail
    _set_free(sim, "push_box_root", [*BOX_GOAL_XY, BOX.half[1]], _tilted(math.pi / 2))
    assert "box tilt 90.0 deg (<= 10)" in check_push(sim).detail


def test_dock_check(sim: LongHorizonSim) -> None:
    sim.reset()
    assert check_dock(sim).passed, check_dock(sim).detail  # the start is docked as a hand
    sim.reset(embodiment="humanoid")
    detail = check_dock(sim).detail
    assert "embodiment humanoid (want hand)" in detail and "slides 75.0 mm from the hand position" in detail
    sim.reset()
    sim.magnet.release()
    assert "magnet not attached" in check_dock(sim).detail


def test_pick_place_check(sim: LongHorizonSim) -> None:
    sim.reset()
    assert "bottle centre at" in check_pick_place(sim).detail  # still at its start
    _set_free(sim, "push_box_root", [*BOX_GOAL_XY, 0.0], yaw_quat(0.2))
    _set_free(sim, "bottle_root", [BOX_GOAL_XY[0] + 0.02, BOX_GOAL_XY[1], BOX.wall], yaw_quat(0.0))
    assert check_pick_place(sim).passed, check_pick_place(sim).detail
    tip = sim.data.site_xpos[sim.model.site("tip_m3").id].copy()
    _set_free(sim, "bottle_root", tip - [0.0, 0.0, 0.06], yaw_quat(0.0))
    assert "the hand touches the bottle" in check_pick_place(sim).detail
    sim.magnet.release()
    assert "hand not on the flange" in check_pick_place(sim).detail


# --- the program ---------------------------------------------------------------------------


def _record(tmp_path, phases, name: str = "episode.mcap", seed: int = 0):
    sim = LongHorizonSim(LongHorizonLayout.from_seed(seed))
    meta = EpisodeMetadata(embodiment="hand", task=TASK_TEXT, object="bottle", source="synthetic", seed=seed)
    path = tmp_path / name
    with EpisodeWriter(path, meta) as writer:
        result = run_program(sim, phases, writer)
    assert path.is_file() and not (tmp_path / f"{name}.part").exists()
    reader = EpisodeReader(path)
    assert reader.complete
    return sim, result, reader


def _passes(_sim) -> CheckOutcome:
    return CheckOutcome(True, "fine")


def test_an_unimplemented_phase_fails_the_run_with_its_reason(tmp_path) -> None:
    phases = [
        Phase("wait", "wait a little", _passes, 1.0, run=lambda ctx: ctx.hold(0.1), settle_s=0.1),
        Phase("navigate", "walk", check_navigate, 10.0),
        Phase("push", "push", check_push, 10.0),
    ]
    sim, result, reader = _record(tmp_path, phases)
    assert not result.success and result.failed_phase == "navigate"
    assert result.reason == "phase navigate not implemented yet"
    assert [p.name for p in result.phases] == ["wait", "navigate"] and result.phases[0].success
    events = reader.events()
    assert [e["kind"] for e in events] == ["start", "task", "task", "success", "task", "success", "end"]
    assert events[1]["text"] == TASK_TEXT and events[2]["phase"] == "wait"
    assert events[5] == {**events[5], "success": False, "phase": "navigate", "reason": result.reason}
    assert events[-1] == {**events[-1], "success": False, "phase": "navigate", "reason": result.reason}
    assert events[-1]["phases_done"] == ["wait"]
    t, *_ = reader.joint_states()
    assert len(t) == 1 + 10  # the start and 0.1 s of 20 ms ticks
    assert abs(t[-1] * 1e-9 - result.end_s) < 1e-6
    assert len(reader.poses(OBJECT_POSE)[0]) == len(t) == len(reader.arm_joint_states()[0])


def test_a_phase_past_its_timeout_ends_the_run_and_the_recording_names_why(tmp_path) -> None:
    switch = partial(run_switch_detach, config=SwitchDetachConfig())
    phases = [Phase("switch_detach", "switch and detach", check_switch_detach, 1.0, run=switch)]
    sim, result, reader = _record(tmp_path, phases)
    assert result.reason.startswith(
        "phase switch_detach timed out after 1 s: embodiment hand (want humanoid)"
    )
    assert result.end_s == pytest.approx(1.02, abs=1e-6)  # interrupted mid-switch, still hanging
    assert sim.magnet.attached and sim.embodiment == "hand"
    end = reader.events()[-1]
    assert end["kind"] == "end" and end["reason"] == result.reason and end["success"] is False
    assert reader.joint_states()[0][-1] * 1e-9 == pytest.approx(1.02)


def test_a_check_that_never_passes_times_out_and_an_abort_fails_at_once() -> None:
    never = Phase(
        "hold", "hold", lambda s: CheckOutcome(False, "never"), 0.3, run=lambda ctx: None, settle_s=0.0
    )
    result = run_program(LongHorizonSim(), [never])
    assert result.reason == "phase hold timed out after 0.3 s: never" and result.end_s == pytest.approx(0.32)
    ticks = []

    def abort(sim) -> str | None:
        ticks.append(sim.data.time)
        return "the sky fell" if len(ticks) == 3 else None

    boom = Phase("boom", "boom", _passes, 5.0, run=lambda ctx: ctx.hold(1.0), abort=abort)
    result = run_program(LongHorizonSim(), [boom])
    assert result.reason == "phase boom failed: the sky fell" and result.end_s == pytest.approx(0.06)


def test_an_exception_in_a_phase_still_ends_the_recording_with_its_reason(tmp_path) -> None:
    def broken(ctx) -> None:
        ctx.hold(0.04)
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        _record(tmp_path, [Phase("broken", "break", _passes, 1.0, run=broken)])
    end = EpisodeReader(tmp_path / "episode.mcap").events()[-1]
    assert end["kind"] == "end" and end["reason"] == "phase broken raised RuntimeError: boom"


def test_program_settings_are_checked() -> None:
    with pytest.raises(ProgramError, match="timeout_s: expected a positive number of seconds, got 0"):
        Phase("x", "x", _passes, 0.0)
    with pytest.raises(ProgramError, match=r"settle_s: expected 0 <= settle_s < timeout_s \(1.0 s\), got 2"):
        Phase("x", "x", _passes, 1.0, settle_s=2)
    with pytest.raises(ProgramError, match="phases: expected distinct names"):
        run_program(LongHorizonSim(), [Phase("x", "x", _passes, 1.0), Phase("x", "y", _passes, 1.0)])
    with pytest.raises(
        ProgramError, match=r"timeouts: switch_detach: expected more than .* \(4.8 s\), got 3 s"
    ):
        long_horizon_phases(ProgramConfig(timeouts={**ProgramConfig().timeouts, "switch_detach": 3.0}))
    with pytest.raises(ProgramError, match="timeouts: expected one per phase"):
        ProgramConfig(timeouts={"switch_detach": 8.0})
    with pytest.raises(ProgramError, match="land_s: expected a positive number of seconds, got -1"):
        SwitchDetachConfig(land_s=-1)


def test_the_first_phase_switches_detaches_and_stands(tmp_path) -> None:
    from policies import task_cli

    phases = long_horizon_phases()
    assert [p.name for p in phases] == list(PHASE_NAMES) == list(task_cli.PHASE_NAMES)
    assert all(p.run is not None for p in phases)
    sim, result, reader = _record(tmp_path, phases[:1], seed=5)
    first = result.phases[0]
    assert first.success and first.reason == "done", first.detail
    assert result.success and result.failed_phase is None and result.reason == "every phase done"
    # The humanoid stands on the floor at the dock, detached, the arm drawn back.
    assert check_switch_detach(sim).passed, check_switch_detach(sim).detail
    assert all(feet_on_floor(sim)) and sim.embodiment == "humanoid" and not sim.magnet.attached
    torso = _torso(sim)
    assert abs(torso[2] - STAND_Z) < 0.01
    assert np.linalg.norm(torso[:2] - DOCK_TORSO_POS[:2]) < 0.03
    assert sim.magnet.distance > 0.05
    kinds = [(e["kind"], e.get("phase"), e.get("action")) for e in reader.events()]
    assert ("embodiment_switch", "switch_detach", None) in kinds
    assert ("task", "switch_detach", "magnet_release") in kinds
    assert kinds[-1] == ("end", None, None)
    switch = next(e for e in reader.events() if e["kind"] == "embodiment_switch")
    assert switch["embodiment"] == "humanoid" and switch["t_ns"] == pytest.approx(2.0e9, abs=2.1e7)
    t, position, *_ = reader.joint_states()
    assert t[-1] * 1e-9 == pytest.approx(first.end_s)
    slide = SPEC.index("m6_slide_ii")
    assert position[0, slide] == pytest.approx(0.075, abs=1e-3) and abs(position[-1, slide]) < 2e-3


def test_cli_runs_the_program_on_a_seed_and_writes_its_results(tmp_path, capsys) -> None:
    from handroid_data.cli import main

    out = tmp_path / "run"
    argv = ["task", "long-horizon", "--seed", "3", "--out", str(out), "--record", "--until", "switch_detach"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "ok   switch_detach" in printed and "navigate" not in printed
    assert "long-horizon seed 3: 1 phase(s) done, succeeded" in printed
    results = json.loads((out / "results.json").read_text())
    assert results["seed"] == 3 and results["failed_phase"] is None and results["until"] == "switch_detach"
    assert results["layout"]["box_xy"] == list(LongHorizonLayout.from_seed(3).box_xy)
    assert results["walker"].endswith("assets/policies/velocity_walker")
    reader = EpisodeReader(out / "episode.mcap")
    assert reader.metadata["seed"] == 3 and reader.events()[-1]["reason"] == results["reason"]
    assert main(argv) == 2  # no overwrite
    err = capsys.readouterr().err
    assert "--out:" in err and "episode.mcap: already exists" in err


def test_navigate_hands_the_walker_on_and_the_humanoid_backs_off_the_dock_first(tmp_path) -> None:
    """A short navigate (5 s) after the detach: the shipped velocity policy takes over, walks
    back ``back_off`` from the dock (away from the obstacle it faces) without falling, then
    starts the route, which begins level with where it backed off to, and walks toward it; the
    route is in the recording's events and the robot is still balancing when the phase times
    out."""
    from policies.long_horizon.walking import WalkConfig

    phases = long_horizon_phases(ProgramConfig(timeouts={**ProgramConfig().timeouts, "navigate": 5.0}))[:2]
    sim, result, reader = _record(tmp_path, phases, seed=5)
    assert result.phases[0].success and result.failed_phase == "navigate"
    assert result.reason.startswith("phase navigate timed out after 5 s: ")
    walk = next(e for e in reader.events() if e.get("action") == "walk")
    assert walk["phase"] == "navigate"
    route = np.array(walk["route"])
    backed_to = DOCK_TORSO_POS[1] - WalkConfig().back_off  # the dock faces +y
    assert abs(route[0][1] - backed_to) < 0.035  # level with the torso after backing off (3 cm arrival)
    assert route[0][0] > sim.layout.obstacle_xy[0] + 0.071 + 0.1  # beyond the obstacle's far side
    torso = _torso(sim)
    before = np.linalg.norm(np.array(DOCK_TORSO_POS[:2]) - route[0])
    assert np.linalg.norm(torso[:2] - route[0]) < before - 0.05  # then walked toward the route
    assert fallen(sim) is None and torso[2] > 0.19
