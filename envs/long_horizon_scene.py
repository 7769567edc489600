"""The long-horizon task's props and their seeded layout (scene ``long_horizon``, issue 25).

World frame = the FR3's base frame (as in ``hand_on_arm``): origin at the arm base, which stands
on the floor the humanoid walks on (in the lab: the arm's table top), z up. Layout, in metres:

* **Dock** (:data:`DOCK_TORSO_POS`): the arm holds Handroid by the electromagnetic flange with
  its torso upright at (0.55, 0.0), facing +y (the flange axis points +y, world), the soles
  ``DOCK_CLEARANCE`` above the floor once in the humanoid pose; released there, the humanoid
  lands on its feet. The arm pose that does it is :data:`DOCK_ARM_Q` (an IK solution kept as
  numbers; a test checks its flange pose).
* **Obstacle** (:data:`OBSTACLE`): a fixed block on the humanoid's way ahead of the dock.
* **Box** (:data:`BOX`): an open-top cardboard box out of the arm's reach (about 1.1 m from the
  base) that the humanoid pushes into the workspace goal :data:`BOX_GOAL_XY`; light and slippery
  enough for a 2 kg humanoid: 0.20 kg, friction 0.3 against the floor, so it slides at
  0.3 * 0.20 * 9.81 = 0.59 N, 3 % of the humanoid's weight (a foot's traction on the
  friction-1.0 floor is up to ~20 N). Its geoms have MuJoCo ``priority`` 1, so *its*
  coefficient is the one used (not the maximum with the floor's 1.0).
* **Bottle** (:data:`BOTTLE`): the object the re-docked hand picks and places into the box,
  within reach behind the dock (-y), off the humanoid's route.

Placements are drawn from the ranges of :data:`RANGES` by :meth:`LongHorizonLayout.sample`;
:data:`EVAL_SEEDS` are held out for evaluation (develop and tune on other seeds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from envs.handroid_body import DISTAL_BIT, ENV_BIT, ROBOT_BIT
from handroid_data.errors import HandroidError

MAGNET_WELD = "magnet_weld"
"""The weld equality that :class:`envs.flange_magnet.ElectromagneticFlange` switches."""
MAGNET_FACE_SITE = "magnet_face"
"""Site on the flange at the electromagnet's face, oriented as the seated plate (``flange_plate``)."""

DOCK_TORSO_POS = (0.55, 0.0, 0.242)
"""Torso centre (m, world) when docked for detaching: standing height 0.2279 m + 14.6 mm."""
DOCK_HEADING = math.pi / 2
"""Yaw (rad) of the docked humanoid's torso x axis: it faces +y, its back to the flange."""
DOCK_CLEARANCE = 0.0146
"""Sole height (m) above the floor at the dock in the humanoid pose (8.5 mm in the hand pose)."""
DOCK_ARM_Q: tuple[float, ...] = (-1.2145, 0.8684, 1.0745, -2.0586, 0.8421, 1.9301, -2.3000)
"""FR3 joints (rad) that put the flange at the dock: flange axis +y, flange x up, the flange
face centre 34 mm behind the torso centre (electromagnet 12 mm + half the torso's depth)."""


class LayoutError(HandroidError):
    """A bad long-horizon layout value (a placement outside its range, a bad seed)."""


@dataclass(frozen=True)
class Range:
    """A uniform range ``[lo, hi]`` (m or rad)."""

    lo: float
    hi: float

    def sample(self, rng: np.random.Generator) -> float:
        """One uniform draw from ``rng``."""
        return float(rng.uniform(self.lo, self.hi))

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in the range (ends included)."""
        return self.lo - 1e-12 <= value <= self.hi + 1e-12


@dataclass(frozen=True)
class LayoutRanges:
    """Where each prop may be placed (world frame; m, yaw in rad about +z)."""

    obstacle_x: Range = Range(0.50, 0.60)
    obstacle_y: Range = Range(0.20, 0.24)
    obstacle_yaw: Range = Range(-0.4, 0.4)
    box_x: Range = Range(0.90, 1.00)
    box_y: Range = Range(0.50, 0.60)
    box_yaw: Range = Range(-0.3, 0.3)
    bottle_x: Range = Range(0.30, 0.42)
    bottle_y: Range = Range(-0.32, -0.22)


RANGES = LayoutRanges()
"""The documented placement ranges. Disjoint by construction: the obstacle (half diagonal
0.071 m) ends at y <= 0.31, the box (half diagonal 0.127 m) starts at x >= 0.77; the bottle
stays 0.17 m or more behind the docked humanoid."""
EVAL_SEEDS: tuple[int, ...] = tuple(range(10_000, 10_020))
"""Seeds held out for evaluation; tune and develop on seeds below 10 000."""


@dataclass(frozen=True)
class Block:
    """The fixed obstacle: a box of half sizes ``half`` (m); ``friction`` against the robot."""

    half: tuple[float, float, float] = (0.05, 0.05, 0.10)
    friction: float = 0.8


@dataclass(frozen=True)
class PushBox:
    """The open-top box the humanoid pushes.

    Args:
        half: outer half sizes (m): 0.18 x 0.18 x 0.13 m outside.
        wall: wall and bottom thickness (m).
        mass: total mass (kg), spread over the five walls by volume.
        friction: sliding friction (used against every geom: ``priority`` 1).
    """

    half: tuple[float, float, float] = (0.09, 0.09, 0.065)
    wall: float = 0.006
    mass: float = 0.20
    friction: float = 0.3

    @property
    def inner_half(self) -> tuple[float, float]:
        """Half sizes (m) of the opening in the box frame (x, y)."""
        return (self.half[0] - self.wall, self.half[1] - self.wall)


@dataclass(frozen=True)
class Bottle:
    """The bottle to pick and place: an upright cylinder (m, kg)."""

    radius: float = 0.025
    height: float = 0.12
    mass: float = 0.10
    friction: float = 0.6

    def sample_points(self, n: int = 512, seed: int = 0) -> np.ndarray:
        """``n`` points (n, 3) float32 drawn uniformly on the surface (caps included), in the
        bottle's body frame (origin at the centre of its base, z up): the grasp policy's cloud
        (:class:`envs.grasp_task.ObjectCloud`)."""
        import trimesh

        mesh = trimesh.creation.cylinder(radius=self.radius, height=self.height, sections=48)
        mesh.apply_translation([0.0, 0.0, self.height / 2])
        points, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
        return np.asarray(points, dtype=np.float32)


OBSTACLE = Block()
BOX = PushBox()
BOTTLE = Bottle()
BOX_GOAL_XY = (0.40, 0.55)
"""Centre (m, world) of the box's goal region in the arm's workspace (0.68 m from the base)."""
BOX_GOAL_RADIUS = 0.10
"""The box has arrived when its centre is within this distance (m) of :data:`BOX_GOAL_XY`."""

OBSTACLE_BODY, BOX_BODY, BOTTLE_BODY = "obstacle", "push_box", "bottle"
BOX_JOINT, BOTTLE_JOINT = "push_box_root", "bottle_root"
BOTTLE_GEOM = "bottle_geom"


@dataclass(frozen=True)
class LongHorizonLayout:
    """One placement of the props (world frame: m; yaw rad about +z)."""

    obstacle_xy: tuple[float, float]
    obstacle_yaw: float
    box_xy: tuple[float, float]
    box_yaw: float
    bottle_xy: tuple[float, float]

    def __post_init__(self) -> None:
        for name in ("obstacle_xy", "box_xy", "bottle_xy"):
            value = getattr(self, name)
            if not (isinstance(value, tuple | list) and len(value) == 2):
                raise LayoutError(f"{name}: expected (x, y) in m, got {value!r}")
        r = RANGES
        checks = (
            ("obstacle_xy[0]", self.obstacle_xy[0], r.obstacle_x),
            ("obstacle_xy[1]", self.obstacle_xy[1], r.obstacle_y),
            ("obstacle_yaw", self.obstacle_yaw, r.obstacle_yaw),
            ("box_xy[0]", self.box_xy[0], r.box_x),
            ("box_xy[1]", self.box_xy[1], r.box_y),
            ("box_yaw", self.box_yaw, r.box_yaw),
            ("bottle_xy[0]", self.bottle_xy[0], r.bottle_x),
            ("bottle_xy[1]", self.bottle_xy[1], r.bottle_y),
        )
        for name, value, allowed in checks:
            if not (math.isfinite(value) and allowed.contains(value)):
                raise LayoutError(f"{name}: expected a value in [{allowed.lo}, {allowed.hi}], got {value!r}")

    @classmethod
    def nominal(cls) -> LongHorizonLayout:
        """Every placement at the middle of its range (the layout the MJCF is built with)."""
        r = RANGES

        def mid(x: Range) -> float:
            return 0.5 * (x.lo + x.hi)

        return cls(
            (mid(r.obstacle_x), mid(r.obstacle_y)),
            mid(r.obstacle_yaw),
            (mid(r.box_x), mid(r.box_y)),
            mid(r.box_yaw),
            (mid(r.bottle_x), mid(r.bottle_y)),
        )

    @classmethod
    def sample(cls, rng: np.random.Generator) -> LongHorizonLayout:
        """Draw every placement uniformly from :data:`RANGES` (8 draws, in field order)."""
        r = RANGES
        return cls(
            (r.obstacle_x.sample(rng), r.obstacle_y.sample(rng)),
            r.obstacle_yaw.sample(rng),
            (r.box_x.sample(rng), r.box_y.sample(rng)),
            r.box_yaw.sample(rng),
            (r.bottle_x.sample(rng), r.bottle_y.sample(rng)),
        )

    @classmethod
    def from_seed(cls, seed: int) -> LongHorizonLayout:
        """:meth:`sample` with ``numpy.random.default_rng(seed)`` (``seed`` >= 0)."""
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise LayoutError(f"seed: expected an integer >= 0, got {seed!r}")
        return cls.sample(np.random.default_rng(int(seed)))


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (wxyz) of a rotation by ``yaw`` rad about world +z."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _box_parts(box: PushBox) -> list[tuple[list[float], list[float]]]:
    """(half sizes, centre) of the bottom and the four walls in the box frame (origin at the
    centre of the footprint on the floor)."""
    hx, hy, hz = box.half
    w = box.wall / 2
    return [
        ([hx, hy, w], [0.0, 0.0, w]),
        ([w, hy, hz], [hx - w, 0.0, hz]),
        ([w, hy, hz], [-hx + w, 0.0, hz]),
        ([hx - 2 * w, w, hz], [0.0, hy - w, hz]),
        ([hx - 2 * w, w, hz], [0.0, -hy + w, hz]),
    ]


def add_props(model: mujoco.MjSpec, layout: LongHorizonLayout | None = None) -> None:
    """Add the obstacle (fixed), the box and the bottle (free), and two visual markers (the
    box goal, the dock spot) to a scene, placed at ``layout`` (default: the nominal one)."""
    layout = layout or LongHorizonLayout.nominal()
    obstacle = model.worldbody.add_body(
        name=OBSTACLE_BODY,
        pos=[*layout.obstacle_xy, 0.0],
        quat=yaw_quat(layout.obstacle_yaw).tolist(),
    )
    obstacle.add_geom(
        name="obstacle_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(OBSTACLE.half),
        pos=[0.0, 0.0, OBSTACLE.half[2]],
        friction=[OBSTACLE.friction, 0.005, 0.0001],
        rgba=[0.55, 0.25, 0.22, 1.0],
        contype=ENV_BIT,
        conaffinity=ROBOT_BIT,
    )
    box = model.worldbody.add_body(
        name=BOX_BODY, pos=[*layout.box_xy, 0.0], quat=yaw_quat(layout.box_yaw).tolist()
    )
    box.add_freejoint(name=BOX_JOINT)
    parts = _box_parts(BOX)
    volume = sum(8 * h[0] * h[1] * h[2] for h, _ in parts)
    for k, (half, centre) in enumerate(parts):
        box.add_geom(
            name=f"push_box_{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=half,
            pos=centre,
            mass=BOX.mass * 8 * half[0] * half[1] * half[2] / volume,
            friction=[BOX.friction, 0.005, 0.0001],
            priority=1,
            rgba=[0.78, 0.62, 0.40, 1.0],
            contype=ENV_BIT,
            conaffinity=ENV_BIT | ROBOT_BIT | DISTAL_BIT,
        )
    bottle = model.worldbody.add_body(name=BOTTLE_BODY, pos=[*layout.bottle_xy, 0.0])
    bottle.add_freejoint(name=BOTTLE_JOINT)
    bottle.add_geom(
        name=BOTTLE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[BOTTLE.radius, BOTTLE.height / 2, 0.0],
        pos=[0.0, 0.0, BOTTLE.height / 2],
        mass=BOTTLE.mass,
        friction=[BOTTLE.friction, 0.005, 0.0001],
        condim=4,
        rgba=[0.25, 0.60, 0.85, 1.0],
        contype=ENV_BIT,
        conaffinity=ENV_BIT | ROBOT_BIT | DISTAL_BIT,
    )
    for name, xy, radius, rgba in (
        ("box_goal_marker", BOX_GOAL_XY, BOX_GOAL_RADIUS, [0.2, 0.8, 0.3, 0.35]),
        ("dock_marker", DOCK_TORSO_POS[:2], 0.04, [0.9, 0.6, 0.1, 0.35]),
    ):
        model.worldbody.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[radius, 0.0005, 0.0],
            pos=[*xy, 0.0005],
            rgba=rgba,
            contype=0,
            conaffinity=0,
        )


def apply_layout(model: mujoco.MjModel, data: mujoco.MjData, layout: LongHorizonLayout) -> None:
    """Put the props of a ``long_horizon`` model at ``layout``: the obstacle's body pose in
    ``model`` (it is fixed), the box's and the bottle's free joints in ``data`` (at rest on the
    floor); then ``mj_forward``. Call it after a reset (a reset puts the free props back)."""
    body = model.body(OBSTACLE_BODY).id
    model.body_pos[body] = [*layout.obstacle_xy, 0.0]
    model.body_quat[body] = yaw_quat(layout.obstacle_yaw)
    for joint, xy, yaw in ((BOX_JOINT, layout.box_xy, layout.box_yaw), (BOTTLE_JOINT, layout.bottle_xy, 0.0)):
        j = model.joint(joint)
        adr, dof = int(j.qposadr[0]), int(j.dofadr[0])
        data.qpos[adr : adr + 3] = [*xy, 0.0]
        data.qpos[adr + 3 : adr + 7] = yaw_quat(yaw)
        data.qvel[dof : dof + 6] = 0.0
    mujoco.mj_forward(model, data)
