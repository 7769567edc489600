"""The long-horizon pick_place phase (scripted side grasp of the bottle, placed into the box)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.handroid_body import TORSO
from envs.long_horizon_scene import BOTTLE, LongHorizonLayout
from envs.long_horizon_sim import LongHorizonSim
from envs.long_horizon_task import body_pose, check_pick_place
from envs.scenes import TORSO_HALF
from handroid_data.spec import SPEC
from policies.long_horizon.docking import seat_pose
from policies.long_horizon.phases import ProgramConfig, run_episode
from policies.long_horizon.pick_place import PickPlaceConfig, flange_for_torso, power_grasp_pose, side_grasp
from policies.long_horizon.program import ProgramError


def test_bad_settings_are_named() -> None:
    with pytest.raises(ProgramError, match=r"PickPlaceConfig: lift: expected a positive number, got -0.1"):
        PickPlaceConfig(lift=-0.1)
    with pytest.raises(ProgramError, match=r"PickPlaceConfig: carry_s: expected a positive number, got 0"):
        PickPlaceConfig(carry_s=0)
    with pytest.raises(ProgramError, match=r"release_height: expected a number >= 0, got nan"):
        PickPlaceConfig(release_height=math.nan)
    with pytest.raises(ProgramError, match=r"pre_grasp: expected \(standoff, height\) pairs"):
        PickPlaceConfig(pre_grasp=((0.1,),))
    with pytest.raises(ProgramError, match=r"carry_turns: expected one or more finite numbers"):
        PickPlaceConfig(carry_turns=())
    with pytest.raises(ProgramError, match=r"closure: expected a number in \[0, 1\], got 1.5"):
        power_grasp_pose(PickPlaceConfig(), 1.5)
    with pytest.raises(ProgramError, match=r"bottle_xy: expected 2 finite values \(m\), got \[0.3, -0.2, 0."):
        side_grasp(np.array([0.3, -0.2, 0.0]), PickPlaceConfig())


def test_the_power_grasp_closes_the_fingers_from_the_open_hand() -> None:
    config = PickPlaceConfig()
    opened, closed = power_grasp_pose(config, 0.0), power_grasp_pose(config, 1.0)
    np.testing.assert_allclose(opened, SPEC.default_pose("hand"), atol=0.03)  # distal coupling only
    assert closed[SPEC.index("m3_flex1")] == pytest.approx(config.leg_flex[0])
    assert closed[SPEC.index("m2_flex2")] == pytest.approx(config.arm_flex[1])
    assert closed[SPEC.index("m3_flex3")] == pytest.approx(0.8 * config.leg_flex[1])
    assert closed[SPEC.index("m1_flex1")] == pytest.approx(config.thumb_flex[0])


def test_the_side_grasp_faces_the_bottle_radially_with_the_palm_beside_it() -> None:
    config = PickPlaceConfig()
    xy = np.array([0.36, -0.27])
    pos, rot = side_grasp(xy, config)
    radial = np.array([*xy, 0.0]) / np.linalg.norm(xy)
    np.testing.assert_allclose(rot[:, 0], radial, atol=1e-12)  # palm normal toward the bottle
    np.testing.assert_allclose(rot[:, 1], [0.0, 0.0, -1.0], atol=1e-12)  # fingers stacked downward
    local = rot.T @ (np.array([*xy, config.height]) - pos)
    reach = TORSO_HALF[0] + BOTTLE.radius + config.clearance
    np.testing.assert_allclose(local, [reach, 0.0, -config.lateral], atol=1e-12)


def test_the_flange_for_the_docked_torso_is_the_flange_it_hangs_on() -> None:
    sim = LongHorizonSim(LongHorizonLayout.from_seed(0))
    pos, rot = body_pose(sim, TORSO)
    flange, quat = flange_for_torso(pos, rot)
    seat, _ = seat_pose(sim)
    np.testing.assert_allclose(flange, seat, atol=1e-9)
    site = sim.model.site("fr3_flange").id
    assert np.linalg.norm(flange - sim.data.site_xpos[site]) < 0.001
    assert abs(float(np.linalg.norm(quat))) == pytest.approx(1.0)


def test_pick_place_puts_the_bottle_into_the_box_from_its_start_state() -> None:
    # Development seed 1 (about 3 s of CPU): the scripted grasp, carry and release.
    config = ProgramConfig(pick_place=PickPlaceConfig(grasp_policy=None))
    result, _ = run_episode(1, config=config, start_at="pick_place")
    phase = result.phases[-1]
    assert result.success, result.reason
    assert phase.name == "pick_place" and phase.end_s - phase.start_s < 20.0
    assert "bottle released" in phase.detail and "hand on the flange" in phase.detail


def test_the_bottle_untouched_fails_the_check() -> None:
    sim = LongHorizonSim(LongHorizonLayout.from_seed(1))
    assert not check_pick_place(sim).passed
