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
from envs.handroid_body import PLATE_SITE, TORSO
from envs.long_horizon_scene import (
    BOTTLE_BODY,
    BOX,
    BOX_BODY,
    DOCK_ARM_Q,
    DOCK_TORSO_POS,
    EVAL_SEEDS,
    MAGNET_FACE_SITE,
    MAGNET_WELD,
    OBSTACLE_BODY,
    RANGES,
    LayoutError,
    LongHorizonLayout,
    apply_layout,
)
from envs.sim_robot import SimRobot


class LongHorizonSim(SimRobot):
    """The scene with its layout applied at every reset."""

    def __init__(self) -> None:
        self.layout = LongHorizonLayout.nominal()
        super().__init__("long_horizon")

    def reset(self, embodiment=None, layout=None):
        self.layout = layout or self.layout
        super().reset(embodiment)
        apply_layout(self.model, self.data, self.layout)
        return self.read_state()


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
    assert sim.embodiment == "hand" and sim.data.eq_active[sim.model.equality(MAGNET_WELD).id]
    m, d = sim.model, sim.data
    assert (
        np.linalg.norm(d.site_xpos[m.site(PLATE_SITE).id] - d.site_xpos[m.site(MAGNET_FACE_SITE).id]) < 1e-5
    )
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
