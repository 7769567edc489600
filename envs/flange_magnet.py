"""The electromagnetic flange of the paper's appendix as a capture-region magnet (scene ``long_horizon``).

The real flange is an electromagnet on the FR3 flange that, energised, pulls Handroid's magnetic
plate flat onto its face and holds it with about 180 N; de-energised, it lets go. It is modelled
with a weld equality (``magnet_weld``, flange body -> torso) that is switched on only when the
plate is already inside the magnet's capture region, so the robot is never teleported:

* **Capture** (:meth:`ElectromagneticFlange.update`, once per control period while energised):
  when the plate is within ``capture_distance`` (m, plate origin to the centre of the magnet's
  face) and ``capture_angle`` (rad, the rotation between the plate frame and the face frame:
  tilt and roll together) the weld switches on *at the pose the plate has then* (no jump), and
  over ``seat_time`` s its target moves to the seated pose (plate flush and centred on the
  face), as the magnet draws the plate in. Outside the region an energised magnet holds nothing
  and keeps trying every period, so a plate brought into the region later is caught.
* **Holding force**: the weld's translational force is measured every period while attached;
  above ``holding_force`` (N) the plate breaks away (the weld switches off; it is caught again
  if it is still in the region). Handroid's weight is 2.05 kg * 9.81 = 20 N, a ninth of it.
* **Release** (:meth:`ElectromagneticFlange.release`): the weld switches off at once.

Frames: the plate site ``flange_plate`` sits on the torso's back (z into the torso); the face site
``magnet_face`` sits on the electromagnet's face with the seated plate's orientation, so
distance and angle are both zero when seated. Units: m, rad, N, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from envs.handroid_body import PLATE_SITE, TORSO
from envs.long_horizon_scene import MAGNET_FACE_SITE, MAGNET_WELD
from envs.scenes import MOUNT_POS, MOUNT_QUAT
from handroid_data.errors import HandroidError


class MagnetError(HandroidError):
    """A bad magnet parameter, or a model without the magnet's weld and sites."""


@dataclass(frozen=True)
class MagnetConfig:
    """The electromagnet's numbers.

    Args:
        holding_force: pull (N) above which the plate breaks away; the paper's ~180 N.
        capture_distance: largest plate-to-face distance (m) at which an energised magnet
            catches the plate (5 mm: the face is 60 mm across, the magnet's pull falls off
            within a few millimetres of air gap).
        capture_angle: largest rotation (rad) between the plate and the face at which it
            catches (0.087 rad = 5 deg).
        seat_time: time (s) over which a caught plate is drawn onto its seated pose.
    """

    holding_force: float = 180.0
    capture_distance: float = 0.005
    capture_angle: float = math.radians(5.0)
    seat_time: float = 0.1

    def __post_init__(self) -> None:
        for name in ("holding_force", "capture_distance", "capture_angle", "seat_time"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise MagnetError(f"{name}: expected a positive finite number, got {value!r}")
        if self.capture_angle >= math.pi:
            raise MagnetError(f"capture_angle: expected < pi rad, got {self.capture_angle}")


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two rotation matrices (3, 3)."""
    cos = 0.5 * (float(np.trace(a.T @ b)) - 1.0)
    return math.acos(min(1.0, max(-1.0, cos)))


def _interpolate(pos0: np.ndarray, quat0: np.ndarray, pos1: np.ndarray, quat1: np.ndarray, s: float):
    """Pose ``s`` of the way (0..1) from (pos0, quat0) to (pos1, quat1): linear in position,
    along the shortest rotation in orientation (wxyz)."""
    rotvec = np.zeros(3)
    mujoco.mju_subQuat(rotvec, quat1, quat0)  # quat0 * exp(rotvec) = quat1
    quat = quat0.copy()
    mujoco.mju_quatIntegrate(quat, rotvec, s)
    return pos0 + s * (pos1 - pos0), quat


class ElectromagneticFlange:
    """The flange magnet of one ``long_horizon`` simulation (its ``model`` and ``data``).

    Call :meth:`update` once per control period after the physics (``LongHorizonSim`` does).
    The scene starts with the weld on and the plate seated: :meth:`sync` (called here and after
    every reset) reads that as energised and attached.

    Args:
        model: a model with the weld ``magnet_weld`` and the sites ``flange_plate`` and
            ``magnet_face`` (scene ``long_horizon``).
        data: its data.
        config: the magnet's numbers.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, config: MagnetConfig | None = None):
        self.model, self.data = model, data
        self.config = config or MagnetConfig()
        self._weld = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, MAGNET_WELD)
        self._plate = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, PLATE_SITE)
        self._face = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, MAGNET_FACE_SITE)
        if min(self._weld, self._plate, self._face) < 0:
            raise MagnetError(
                f"model: expected the equality {MAGNET_WELD!r} and the sites {PLATE_SITE!r}, "
                f"{MAGNET_FACE_SITE!r} (scene 'long_horizon')"
            )
        self._flange_body = int(model.eq_obj1id[self._weld])
        self._torso = model.body(TORSO).id
        self._seat_pos, self._seat_quat = np.array(MOUNT_POS), np.array(MOUNT_QUAT)
        self._scratch = mujoco.MjData(model)
        self.load = 0.0
        """Translational force (N) the weld carried at the last :meth:`update` (0 when detached)."""
        self.breakaways = 0
        """How many times the load exceeded the holding force and the plate came off."""
        self.sync()

    # --- state --------------------------------------------------------------------------

    def sync(self) -> None:
        """Read the magnet's state from ``data`` (after a reset): weld on = energised and
        attached with the plate seated; off = de-energised."""
        self.energised = self.attached
        self._caught_pos, self._caught_quat = self._seat_pos.copy(), self._seat_quat.copy()
        self._seat_progress = 1.0
        self._set_relpose(self._seat_pos, self._seat_quat)
        self.load = 0.0

    @property
    def attached(self) -> bool:
        """Whether the magnet holds the plate now (the weld is on)."""
        return bool(self.data.eq_active[self._weld])

    @property
    def distance(self) -> float:
        """Distance (m) from the plate's origin to the centre of the magnet's face."""
        d = self.data
        return float(np.linalg.norm(d.site_xpos[self._plate] - d.site_xpos[self._face]))

    @property
    def angle(self) -> float:
        """Rotation angle (rad) between the plate frame and the magnet face frame."""
        d = self.data
        return _rotation_angle(d.site_xmat[self._plate].reshape(3, 3), d.site_xmat[self._face].reshape(3, 3))

    def in_capture_region(self) -> bool:
        """Whether the plate is within the capture distance and angle now."""
        return self.distance <= self.config.capture_distance and self.angle <= self.config.capture_angle

    # --- commands -----------------------------------------------------------------------

    def engage(self) -> bool:
        """Energise the magnet; it catches the plate now if it is within the capture region
        (else at a later :meth:`update`). Returns :attr:`attached`."""
        self.energised = True
        if not self.attached and self.in_capture_region():
            self._catch()
        return self.attached

    def release(self) -> None:
        """De-energise: the weld switches off at once and the plate is free."""
        self.energised = False
        self.data.eq_active[self._weld] = 0
        self.load = 0.0

    def update(self, dt: float) -> None:
        """One control period (``dt`` s) of the magnet, after the physics of that period:
        catch a plate that came into the region, draw a caught plate onto its seat, measure the
        load and let go above the holding force."""
        if not self.energised:
            return
        if not self.attached:
            if self.in_capture_region():
                self._catch()
            return
        if self._seat_progress < 1.0:
            self._seat_progress = min(1.0, self._seat_progress + dt / self.config.seat_time)
            pos, quat = _interpolate(
                self._caught_pos, self._caught_quat, self._seat_pos, self._seat_quat, self._seat_progress
            )
            self._set_relpose(pos, quat)
        self.load = self._weld_force()
        if self.load > self.config.holding_force:
            self.data.eq_active[self._weld] = 0
            self.breakaways += 1

    # --- internals ----------------------------------------------------------------------

    def _catch(self) -> None:
        """Switch the weld on holding the torso where it is relative to the flange."""
        d = self.data
        rot_f = d.xmat[self._flange_body].reshape(3, 3)
        pos = rot_f.T @ (d.xpos[self._torso] - d.xpos[self._flange_body])
        quat_f_inv, quat = np.zeros(4), np.zeros(4)
        mujoco.mju_negQuat(quat_f_inv, d.xquat[self._flange_body])
        mujoco.mju_mulQuat(quat, quat_f_inv, d.xquat[self._torso])
        self._caught_pos, self._caught_quat = pos, quat
        self._seat_progress = 0.0
        self._set_relpose(pos, quat)
        d.eq_active[self._weld] = 1

    def _set_relpose(self, pos: np.ndarray, quat: np.ndarray) -> None:
        # Weld data: anchor (3), torso pose in the flange frame: position (3, m), quaternion (4).
        self.model.eq_data[self._weld, 3:6] = pos
        self.model.eq_data[self._weld, 6:10] = quat / np.linalg.norm(quat)

    def _weld_force(self) -> float:
        """Translational force (N) of the weld, from a forward pass on a copy of the state (the
        simulation's own data is left as the step left it)."""
        m, s = self.model, self._scratch
        mujoco.mj_copyData(s, m, self.data)
        mujoco.mj_forward(m, s)
        rows = np.flatnonzero(
            (s.efc_type[: s.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
            & (s.efc_id[: s.nefc] == self._weld)
        )
        return float(np.linalg.norm(s.efc_force[rows[:3]])) if rows.size else 0.0
