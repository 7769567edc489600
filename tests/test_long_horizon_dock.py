"""The long-horizon dock phase (arm-side docking under IK onto the crouched humanoid's plate) and
the phases' nominal start states (``--start-at``)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from envs.long_horizon_scene import BOX_GOAL_XY, LongHorizonLayout
from envs.long_horizon_sim import LongHorizonSim
from envs.long_horizon_task import check_dock, check_navigate, check_push, check_switch_detach
from handroid_data.cli import main
from policies.long_horizon.docking import DockConfig, posture_poses
from policies.long_horizon.phases import ProgramConfig, long_horizon_phases, run_episode
from policies.long_horizon.program import ProgramError, run_program
from policies.long_horizon.start_states import nominal_start


@pytest.fixture(scope="module")
def sim() -> LongHorizonSim:
    return LongHorizonSim(LongHorizonLayout.from_seed(4))


def test_each_start_state_passes_the_check_of_the_phase_before_it(sim: LongHorizonSim) -> None:
    nominal_start(sim, "switch_detach")
    assert check_dock(sim).passed, check_dock(sim).detail  # docked as a hand
    nominal_start(sim, "navigate")
    assert check_switch_detach(sim).passed, check_switch_detach(sim).detail
    nominal_start(sim, "push")
    assert check_navigate(sim).passed, check_navigate(sim).detail
    nominal_start(sim, "dock")
    assert check_push(sim).passed, check_push(sim).detail
    box = sim.data.xpos[sim.model.body("push_box").id]
    assert np.linalg.norm(box[:2] - BOX_GOAL_XY) < 0.005
    nominal_start(sim, "pick_place")
    assert check_dock(sim).passed, check_dock(sim).detail
    assert np.linalg.norm(sim.data.xpos[sim.model.body("push_box").id][:2] - BOX_GOAL_XY) < 1e-6
    with pytest.raises(ProgramError, match=r"start_at: expected one of \['switch_detach'.*got 'fly'"):
        nominal_start(sim, "fly")


@pytest.mark.slow
def test_the_cli_docks_from_the_dock_start_state_and_writes_its_results(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    argv = ["task", "long-horizon", "--seed", "2", "--out", str(out), "--start-at", "dock", "--until", "dock"]
    assert main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["start_at"] == "dock" and results["failed_phase"] is None
    (dock,) = results["phases"]
    assert dock["name"] == "dock" and dock["success"] and "magnet attached" in dock["detail"]
    assert "ok   dock" in capsys.readouterr().out


@pytest.mark.slow
def test_an_approach_that_stops_outside_the_capture_distance_is_not_caught() -> None:
    config = ProgramConfig(dock=DockConfig(approach_gap=0.008))
    result, _ = run_episode(0, config=config, start_at="dock", until="dock")
    assert not result.success and result.failed_phase == "dock"
    prefix = "phase dock failed: the magnet did not catch the plate: "
    assert result.reason.startswith(prefix)
    assert 5.0 < float(result.reason[len(prefix) :].split(" mm")[0]) < 10.0  # stopped 8 mm short
    assert "(capture within 5 mm, 5 deg)" in result.reason


def test_a_plate_out_of_reach_fails_the_dock_with_the_ik_error() -> None:
    # The dock phase alone, started where the push starts: behind the box, ~1.1 m from the arm.
    sim = LongHorizonSim(LongHorizonLayout.from_seed(0))
    nominal_start(sim, "push")
    result = run_program(sim, [p for p in long_horizon_phases() if p.name == "dock"])
    assert result.reason.startswith("phase dock failed: the plate is out of the arm's reach: pre-dock")


def test_dock_settings_and_start_options_are_checked(tmp_path) -> None:
    with pytest.raises(ProgramError, match=r"DockConfig: lift: expected a positive number, got 0"):
        DockConfig(lift=0)
    with pytest.raises(ProgramError, match=r"expected a keyframe 'lie_flat', got \['arms_forward'"):
        posture_poses(DockConfig().keyframes, ("stand", "lie_flat"))
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(ProgramError, match=r"field 'joint_names': expected the spec's 27 names"):
        posture_poses(bad, ("stand",))
    with pytest.raises(ProgramError, match=r"timeouts: dock: expected more than the action and settling"):
        long_horizon_phases(replace(ProgramConfig(), timeouts={**ProgramConfig().timeouts, "dock": 5.0}))
    with pytest.raises(ProgramError, match=r"until: expected 'dock' or a later phase, got 'push'"):
        run_episode(0, start_at="dock", until="push")
    with pytest.raises(ProgramError, match=r"start_at: expected one of .* got 'fly'"):
        run_episode(0, start_at="fly")


@pytest.mark.slow
def test_after_a_walk_the_dock_walks_to_its_spot_and_stands_before_the_crouch() -> None:
    """A humanoid under the walker (as a real push leaves it), 6 cm off the docking spot and
    turned 15 deg: the dock phase walks it onto the spot, stands it at the default pose and
    docks (the crouch straight from the walker's targets fell onto the robot's back)."""
    import math

    from envs.long_horizon_scene import yaw_quat
    from policies.long_horizon.program import Phase
    from policies.long_horizon.start_states import (
        ROOT_JOINT,
        dock_standing_pose,
        set_free_pose,
        standing_height,
    )
    from policies.long_horizon.walking import WalkConfig, walker_for

    sim = LongHorizonSim(LongHorizonLayout.from_seed(4))
    nominal_start(sim, "dock")
    spot, heading = dock_standing_pose(sim.layout.box_xy)
    back = -np.array([math.cos(heading), math.sin(heading)])
    set_free_pose(sim, ROOT_JOINT, np.array([*(spot + 0.06 * back), standing_height()]),
                  yaw_quat(heading + math.radians(15)))  # fmt: skip

    def take_over(ctx) -> None:
        walker_for(ctx, WalkConfig())  # the velocity policy in charge, as after the push
        ctx.hold(0.5)

    take = Phase("take_over", "the walker takes over", check_push, 5.0, run=take_over)
    result = run_program(sim, (take, long_horizon_phases()[3]))
    assert result.success, result.reason
    assert sim.magnet.attached


def test_the_docking_spot_stands_behind_the_box_where_the_push_left_it() -> None:
    """A push stops as the box enters the goal region, short of its centre: the spot moves with
    the box, DOCK_OFFSET behind its centre on the line from the goal through the layout's box
    start, facing the goal; with the box at the goal it is the nominal dock start's spot."""
    import math

    from policies.long_horizon.start_states import DOCK_OFFSET, dock_standing_pose

    goal = np.array(BOX_GOAL_XY)
    start = goal + np.array([0.3, 0.4])  # the layout's box start: 0.5 m from the goal
    away = np.array([0.6, 0.8])
    spot, heading = dock_standing_pose(tuple(start))
    np.testing.assert_allclose(spot, goal + DOCK_OFFSET * away)
    assert heading == pytest.approx(math.atan2(-0.8, -0.6))
    short = goal + 0.05 * away + np.array([0.02, -0.015])  # 5 cm short, 2.5 cm to the side
    moved, moved_heading = dock_standing_pose(tuple(start), np.array([*short, 0.045]))
    np.testing.assert_allclose(moved, short + DOCK_OFFSET * away)
    assert moved_heading == pytest.approx(heading)


def test_ankle_balance_pitches_the_body_back_over_its_soles(sim: LongHorizonSim) -> None:
    """The centre of mass behind the soles (robot tilted back) raises both ankle targets (the
    body pitches forward), ahead of them lowers them; the rest of the targets are untouched."""
    import math

    import mujoco

    from envs.velocity_task import DEFAULT_POSE
    from handroid_data.spec import SPEC
    from policies.long_horizon.docking import AnkleBalance
    from policies.long_horizon.start_states import (
        ROOT_JOINT,
        dock_standing_pose,
        set_free_pose,
        standing_height,
    )

    nominal_start(sim, "dock")
    spot, heading = dock_standing_pose(sim.layout.box_xy)
    ankles = [SPEC.joint_names.index(n) for n in ("m3_flex3", "m4_flex3")]
    balance = AnkleBalance(kp=10.0, kd=0.0, x_ref=0.0, limit=0.3)

    def tilted(pitch_deg: float) -> np.ndarray:
        yaw, pitch = np.zeros(4), np.zeros(4)
        mujoco.mju_axisAngle2Quat(yaw, [0.0, 0.0, 1.0], heading)
        mujoco.mju_axisAngle2Quat(pitch, [0.0, 1.0, 0.0], math.radians(pitch_deg))
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, yaw, pitch)
        set_free_pose(sim, ROOT_JOINT, np.array([*spot, standing_height()]), quat)
        return balance.correct(DEFAULT_POSE, sim) - DEFAULT_POSE

    back, forward = tilted(-8.0), tilted(8.0)
    assert np.all(back[ankles] > 0.05) and np.all(forward[ankles] < -0.05)
    others = np.setdiff1d(np.arange(len(DEFAULT_POSE)), ankles)
    assert not back[others].any() and not forward[others].any()
    assert np.allclose(balance.correct(DEFAULT_POSE, sim, weight=0.0), DEFAULT_POSE)
    assert np.allclose(AnkleBalance(kp=0.0, kd=0.0).correct(DEFAULT_POSE, sim), DEFAULT_POSE)  # open loop
    far = AnkleBalance(kp=1000.0, limit=0.2).correct(DEFAULT_POSE, sim) - DEFAULT_POSE
    np.testing.assert_allclose(np.abs(far[ankles]), 0.2)
