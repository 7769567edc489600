"""Physical checks of the models against the spec, shared by ``handroid model check`` and the tests.

Each check returns :class:`CheckResult` records with the measured value, the bound it must
meet and whether it does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from envs.handroid_body import TORSO
from envs.scenes import SCENES, load_model
from envs.sim_robot import SimRobot
from handroid_data.spec import SLIDE_TRAVEL, SPEC, JointType

MASS_TOL = 0.03
HEIGHT_TOL = 0.05


@dataclass(frozen=True)
class CheckResult:
    """One physical check of the model: a measured value against its bound.

    Args:
        name: what is checked, e.g. ``"humanoid: total mass"``.
        value: the measured value, in ``unit``.
        bound: the bound as text, e.g. ``"in [1.99, 2.11]"``.
        unit: the unit of ``value`` (kg, m, N*m, rad, ...).
        passed: whether ``value`` is within the bound.
    """

    name: str
    value: float
    bound: str  # human-readable bound, e.g. "in [1.99, 2.11]"
    unit: str
    passed: bool

    def row(self) -> str:
        """The check as one table row: ``ok``/``FAIL``, name, value, unit and bound."""
        mark = "ok  " if self.passed else "FAIL"
        return f"{mark} {self.name:<46} {self.value:>10.4g} {self.unit:<6} {self.bound}"


def _within(name: str, value: float, lo: float, hi: float, unit: str) -> CheckResult:
    return CheckResult(name, value, f"in [{lo:.4g}, {hi:.4g}]", unit, bool(lo <= value <= hi))


def _below(name: str, value: float, hi: float, unit: str) -> CheckResult:
    return CheckResult(name, value, f"< {hi:.4g}", unit, bool(value < hi))


def _above(name: str, value: float, lo: float, unit: str) -> CheckResult:
    return CheckResult(name, value, f"> {lo:.4g}", unit, bool(value > lo))


def check_joints() -> list[CheckResult]:
    """Every scene: 27 actuated joints named and ordered as the spec, joints 9 and 26 prismatic."""
    out = []
    prismatic = [j.name for j in SPEC.joints if j.type is JointType.PRISMATIC]
    for scene in SCENES:
        m = load_model(scene)
        names = [m.actuator(k).name for k in range(len(SPEC.joints))]
        joints = [m.joint(m.actuator_trnid[k, 0]).name for k in range(len(SPEC.joints))]
        ok = names == list(SPEC.joint_names) and joints == list(SPEC.joint_names)
        slides = [
            m.joint(n).name for n in prismatic if m.jnt_type[m.joint(n).id] == mujoco.mjtJoint.mjJNT_SLIDE
        ]
        handroid_dofs = sum(1 for n in SPEC.joint_names if m.joint(n).id >= 0)
        out.append(CheckResult(f"{scene}: joints in spec order", handroid_dofs, "== 27, spec order", "", ok))
        out.append(
            CheckResult(
                f"{scene}: prismatic joints {[SPEC.joint(n).number for n in prismatic]}",
                len(slides),
                "== 2",
                "",
                slides == prismatic,
            )
        )
    return out


def geometry_extent(model: mujoco.MjModel, data: mujoco.MjData, root: str = TORSO) -> tuple[float, float]:
    """Lowest and highest world z (m) of the geoms in ``root``'s subtree."""
    root_id = model.body(root).id
    lo, hi = np.inf, -np.inf
    for g in range(model.ngeom):
        body = model.geom_bodyid[g]
        while body not in (0, root_id):
            body = model.body_parentid[body]
        if body != root_id:
            continue
        rot = data.geom_xmat[g].reshape(3, 3)
        centre = data.geom_xpos[g] + rot @ model.geom_aabb[g, :3]
        extent = np.abs(rot[2]) @ model.geom_aabb[g, 3:]
        lo, hi = min(lo, centre[2] - extent), max(hi, centre[2] + extent)
    return float(lo), float(hi)


def check_mass_and_height() -> list[CheckResult]:
    """The humanoid's total mass (kg) and standing height (m) against the spec's."""
    robot = SimRobot("humanoid")
    m, d = robot.model, robot.data
    mass = float(m.body_subtreemass[m.body(TORSO).id])
    lo, hi = geometry_extent(m, d)
    return [
        _within(
            "humanoid: total mass",
            mass,
            SPEC.total_mass * (1 - MASS_TOL),
            SPEC.total_mass * (1 + MASS_TOL),
            "kg",
        ),
        _within(
            "humanoid: standing height",
            hi - lo,
            SPEC.humanoid_height * (1 - HEIGHT_TOL),
            SPEC.humanoid_height * (1 + HEIGHT_TOL),
            "m",
        ),
    ]


def torso_tilt(data: mujoco.MjData, torso_id: int) -> float:
    """Angle (rad) between the torso's z axis and world up."""
    return float(np.arccos(np.clip(data.xmat[torso_id].reshape(3, 3)[2, 2], -1.0, 1.0)))


def check_standing(seconds: float = 10.0) -> list[CheckResult]:
    """Released at the default pose, the humanoid holds it under the servos for ``seconds``."""
    robot = SimRobot("humanoid", control_hz=50.0)
    torso = robot.model.body(TORSO).id
    z0 = float(robot.data.xpos[torso, 2])
    target = np.array(SPEC.default_pose("humanoid"))
    min_ratio, max_tilt = 1.0, 0.0
    for _ in range(int(round(seconds / robot.control_dt))):
        robot.command(target)
        robot.step()
        min_ratio = min(min_ratio, float(robot.data.xpos[torso, 2]) / z0)
        max_tilt = max(max_tilt, torso_tilt(robot.data, torso))
    return [
        _above(f"humanoid: min torso height over {seconds:g} s / start", min_ratio, 0.8, ""),
        _below(f"humanoid: max tilt over {seconds:g} s", float(np.degrees(max_tilt)), 20.0, "deg"),
    ]


def fist_pose(closure: float = 0.85) -> np.ndarray:
    """Hand default pose with every active flexion joint at ``closure`` of its upper limit."""
    pose = np.array(SPEC.default_pose("hand"))
    active = set(SPEC.embodiment("hand").active)
    for k, j in enumerate(SPEC.joints):
        if j.name in active and "flex" in j.name:
            pose[k] = closure * j.upper
    return pose


def _ramp(robot: SimRobot, start: np.ndarray, goal: np.ndarray, seconds: float, on_step: Callable[[], None]):
    steps = int(round(seconds / robot.control_dt))
    for k in range(1, steps + 1):
        robot.command(start + (goal - start) * min(1.0, k / max(1, steps)))
        robot.step()
        on_step()


def check_fist() -> list[CheckResult]:
    """The rooted hand closes to a fist and opens again under position control."""
    robot = SimRobot("hand_fixed", control_hz=50.0)
    open_pose = np.array(SPEC.default_pose("hand"))
    fist = fist_pose()
    lower = np.array([j.lower for j in SPEC.joints])
    upper = np.array([j.upper for j in SPEC.joints])
    worst = {"limit": 0.0, "penetration": 0.0, "speed": 0.0, "nan": 0.0}
    flex = [
        k for k, j in enumerate(SPEC.joints) if "flex" in j.name and j.name in SPEC.embodiment("hand").active
    ]

    def observe() -> None:
        d = robot.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            worst["nan"] = 1.0
            return
        q = d.qpos[robot._qadr]
        worst["limit"] = max(worst["limit"], float(np.max(np.maximum(lower - q, q - upper))))
        worst["speed"] = max(worst["speed"], float(np.max(np.abs(d.qvel))))
        if d.ncon:
            worst["penetration"] = max(worst["penetration"], float(-np.min(d.contact.dist[: d.ncon])))

    _ramp(robot, open_pose, fist, 1.0, observe)
    _ramp(robot, fist, fist, 0.5, observe)
    closed = robot.read_state().position
    closure = float(np.mean(closed[flex] / fist[flex]))
    _ramp(robot, fist, open_pose, 1.0, observe)
    _ramp(robot, open_pose, open_pose, 0.5, observe)
    reopened = float(np.max(np.abs(robot.read_state().position[flex] - open_pose[flex])))
    return [
        _below("hand: NaN in state (0 = none)", worst["nan"], 0.5, ""),
        _above("hand: fist reached (mean flexion / target)", closure, 0.8, ""),
        _below("hand: reopened, max joint error", reopened, 0.05, "rad"),
        _below("hand: max joint-limit violation", worst["limit"], 0.05, "rad"),
        _below("hand: max contact penetration", worst["penetration"], 0.005, "m"),
        _below("hand: max joint speed", worst["speed"], 50.0, "rad/s"),
    ]


def _module_offsets(robot: SimRobot) -> np.ndarray:
    """Positions (m) of modules II and V bases in the torso frame, shape (2, 3)."""
    d, m = robot.data, robot.model
    torso = m.body(TORSO).id
    rot, origin = d.xmat[torso].reshape(3, 3), d.xpos[torso]
    return np.stack([rot.T @ (d.xpos[m.body(b).id] - origin) for b in ("m2_abd_link", "m5_abd_link")])


def check_embodiment_switch() -> list[CheckResult]:
    """Switching hand -> humanoid -> hand moves modules II and V by the full slide travel."""
    robot = SimRobot("hand_fixed", control_hz=50.0)
    at_hand = _module_offsets(robot)
    robot.switch_embodiment("humanoid", duration=2.0)
    robot.command(np.array(SPEC.default_pose("humanoid")))
    for _ in range(25):
        robot.step()
    at_humanoid = _module_offsets(robot)
    robot.switch_embodiment("hand", duration=2.0)
    for _ in range(25):
        robot.step()
    back = _module_offsets(robot)
    up = at_humanoid[:, 2] - at_hand[:, 2]
    down = at_humanoid[:, 2] - back[:, 2]
    tol = 0.002
    return [
        _within(
            "switch to humanoid: module II rise", float(up[0]), SLIDE_TRAVEL - tol, SLIDE_TRAVEL + tol, "m"
        ),
        _within(
            "switch to humanoid: module V rise", float(up[1]), SLIDE_TRAVEL - tol, SLIDE_TRAVEL + tol, "m"
        ),
        _within(
            "switch back to hand: module II drop", float(down[0]), SLIDE_TRAVEL - tol, SLIDE_TRAVEL + tol, "m"
        ),
        _within(
            "switch back to hand: module V drop", float(down[1]), SLIDE_TRAVEL - tol, SLIDE_TRAVEL + tol, "m"
        ),
    ]


def check_arm_ik(n_poses: int = 5, seed: int = 0) -> list[CheckResult]:
    """mink IK brings the flange to ``n_poses`` random reachable poses."""
    from envs.arm_ik import ArmIK
    from handroid_data.arm_spec import ARM_HOME, ARM_JOINTS

    ik = ArmIK()
    rng = np.random.default_rng(seed)
    lower = np.array([j.lower for j in ARM_JOINTS])
    upper = np.array([j.upper for j in ARM_JOINTS])
    home = np.array(ARM_HOME)
    pos_err, rot_err = [], []
    for _ in range(n_poses):
        # A configuration near the working pose, inside the limits: its flange pose is reachable.
        q = np.clip(home + rng.uniform(-0.5, 0.5, size=7), lower + 0.1, upper - 0.1)
        pos, quat = ik.flange_pose(q)
        result = ik.solve(pos, quat, q_init=home)
        pos_err.append(result.position_error)
        rot_err.append(result.rotation_error)
    return [
        _below(f"arm IK: worst position error over {n_poses} poses", max(pos_err) * 1000.0, 5.0, "mm"),
        _below(
            f"arm IK: worst rotation error over {n_poses} poses", float(np.degrees(max(rot_err))), 1.0, "deg"
        ),
    ]


CHECKS: dict[str, Callable[[], list[CheckResult]]] = {
    "joints": check_joints,
    "mass_height": check_mass_and_height,
    "standing": check_standing,
    "fist": check_fist,
    "switch": check_embodiment_switch,
    "arm_ik": check_arm_ik,
}


def run_checks() -> list[CheckResult]:
    """Every check of :data:`CHECKS`, in order (the rows of ``handroid model check``)."""
    return [r for check in CHECKS.values() for r in check()]
