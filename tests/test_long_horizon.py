"""The long-horizon task (issue 25): its scene and layout, the electromagnetic flange, the phase
checks on hand-built states, and the task program (timeouts, failures, the recording, a short run
of the first phase)."""

from __future__ import annotations

import math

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
    DOCK_ARM_Q,
    DOCK_TORSO_POS,
    EVAL_SEEDS,
    MAGNET_FACE_SITE,
    OBSTACLE_BODY,
    RANGES,
    LayoutError,
    LongHorizonLayout,
)
from envs.long_horizon_sim import LongHorizonSim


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
