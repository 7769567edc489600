"""Reference motions: the time-indexed trajectories that the RL tracking policy follows.

One ``.npz`` file per motion (``docs/architecture.md`` §5.3), written by the ZMP gait planner
and by the keyframe exporter. All arrays are in the world frame (z up), SI units, quaternions
``wxyz``:

=============== ============ ==========================================================
key             shape        meaning
=============== ============ ==========================================================
``fps``         ()           frames per second (frame k is at time ``k / fps`` s)
``joint_names`` (27,)        the spec's joint names, in spec order
``joint_pos``   (T, 27)      joint positions, rad (m for the two slides)
``joint_vel``   (T, 27)      joint velocities, rad/s (m/s)
``body_names``  (B,)         tracked bodies; ``anchor_body`` is one of them
``body_pos``    (T, B, 3)    body frame origins in the world frame, m
``body_quat``   (T, B, 4)    body orientations, body to world, wxyz, unit norm
``body_lin_vel``(T, B, 3)    velocity of each body origin, world frame, m/s
``body_ang_vel``(T, B, 3)    angular velocity of each body, world frame, rad/s
``anchor_body`` ()           the hip link (``m7_yaw_link``): root terms of the reward
=============== ============ ==========================================================

Velocities come from finite differences of the trajectory (not MuJoCo's com-based ``cvel``):
central differences ``(x[k+1] - x[k-1]) / (2 dt)`` inside the motion, one-sided first
differences at its two ends. Angular velocity uses the relative rotation between
neighbouring frames, ``q[k+1] * conj(q[k-1])`` (a world-frame rotation), as a rotation
vector divided by the time between them: a world-frame angular velocity.
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from handroid_data.atomic_file import atomic_output
from handroid_data.errors import HandroidError
from handroid_data.joint_addresses import joint_addresses
from handroid_data.rotations import quat_conj, quat_mul, rotation_vector
from handroid_data.spec import SPEC

FIELDS: tuple[str, ...] = (
    "fps",
    "joint_names",
    "joint_pos",
    "joint_vel",
    "body_names",
    "body_pos",
    "body_quat",
    "body_lin_vel",
    "body_ang_vel",
    "anchor_body",
)

REFERENCE_BODY_ROLES: tuple[str, ...] = (
    "hip_yaw",
    "left_thigh_yaw",
    "left_knee_pitch",
    "left_ankle_roll",
    "right_thigh_yaw",
    "right_knee_pitch",
    "right_ankle_roll",
    "head_pitch",
    "left_wrist_pitch",
    "right_wrist_pitch",
)
"""Humanoid joint roles whose child bodies are tracked: hip link (the anchor), thighs,
shanks, feet, head, hands. The torso (the free-floating root body) is added after the hip."""


class ReferenceMotionError(HandroidError):
    """Raised for a reference motion whose fields are missing, mis-shaped or inconsistent."""


@dataclass(frozen=True)
class ReferenceMotion:
    """A reference motion (see the module docstring for the frames and units of each field)."""

    fps: float
    joint_names: tuple[str, ...]
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    body_names: tuple[str, ...]
    body_pos: np.ndarray
    body_quat: np.ndarray
    body_lin_vel: np.ndarray
    body_ang_vel: np.ndarray
    anchor_body: str

    def __post_init__(self) -> None:
        validate(self, "ReferenceMotion")

    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return int(self.joint_pos.shape[0])

    @property
    def duration(self) -> float:
        """Time of the last frame, s."""
        return (self.num_frames - 1) / self.fps

    @property
    def times(self) -> np.ndarray:
        """Time of every frame, s, shape (T,)."""
        return np.arange(self.num_frames) / self.fps

    def every(self, step: int) -> ReferenceMotion:
        """Every ``step``-th frame (frame rate ``fps / step``); velocities are instantaneous
        values and stay as they are."""
        import dataclasses

        k = slice(None, None, int(step))
        return dataclasses.replace(
            self,
            fps=self.fps / step,
            joint_pos=self.joint_pos[k],
            joint_vel=self.joint_vel[k],
            body_pos=self.body_pos[k],
            body_quat=self.body_quat[k],
            body_lin_vel=self.body_lin_vel[k],
            body_ang_vel=self.body_ang_vel[k],
        )

    def body_index(self, name: str) -> int:
        """Index of body ``name`` in ``body_names``; raises :class:`ReferenceMotionError` listing
        the bodies if it is not tracked."""
        try:
            return self.body_names.index(name)
        except ValueError:
            raise ReferenceMotionError(
                f"reference motion: unknown body {name!r}; expected one of {list(self.body_names)}"
            ) from None

    def save(self, path: str | Path) -> Path:
        """Write the motion to ``path`` (``.npz``) atomically: a temporary file, then a rename."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {
            "fps": np.asarray(self.fps, dtype=float),
            "joint_names": np.asarray(self.joint_names, dtype=str),
            "joint_pos": self.joint_pos,
            "joint_vel": self.joint_vel,
            "body_names": np.asarray(self.body_names, dtype=str),
            "body_pos": self.body_pos,
            "body_quat": self.body_quat,
            "body_lin_vel": self.body_lin_vel,
            "body_ang_vel": self.body_ang_vel,
            "anchor_body": np.asarray(self.anchor_body, dtype=str),
        }
        with atomic_output(path, "wb") as f:
            np.savez(f, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> ReferenceMotion:
        """Read and validate a motion; errors name the file, the field and expected vs found."""
        path = Path(path)
        # not an .npz, or one cut short
        unreadable = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error)
        try:
            npz = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise ReferenceMotionError(f"{path}: no such reference motion file") from None
        except unreadable as exc:
            raise ReferenceMotionError(f"{path}: not a reference motion .npz file ({exc})") from None
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise ReferenceMotionError(f"{path}: not a reference motion .npz file (a single .npy array)")
        with npz:
            missing = [k for k in FIELDS if k not in npz.files]
            if missing:
                raise ReferenceMotionError(
                    f"{path}: missing field(s) {missing}; expected fields {list(FIELDS)}, "
                    f"found {sorted(npz.files)}"
                )
            try:
                raw = {k: npz[k] for k in FIELDS}
            except unreadable as exc:
                raise ReferenceMotionError(f"{path}: a damaged reference motion .npz file ({exc})") from None
        for key in ("fps", "anchor_body"):
            if raw[key].shape != ():
                raise ReferenceMotionError(
                    f"{path}: field {key!r}: expected a scalar, found shape {raw[key].shape}"
                )
        for key in ("joint_names", "body_names"):
            if raw[key].ndim != 1 or raw[key].dtype.kind != "U":
                raise ReferenceMotionError(
                    f"{path}: field {key!r}: expected a 1-D array of strings, "
                    f"found shape {raw[key].shape} dtype {raw[key].dtype}"
                )
        fields = SimpleNamespace(
            fps=float(raw["fps"]),
            joint_names=tuple(str(n) for n in raw["joint_names"]),
            joint_pos=raw["joint_pos"],
            joint_vel=raw["joint_vel"],
            body_names=tuple(str(n) for n in raw["body_names"]),
            body_pos=raw["body_pos"],
            body_quat=raw["body_quat"],
            body_lin_vel=raw["body_lin_vel"],
            body_ang_vel=raw["body_ang_vel"],
            anchor_body=str(raw["anchor_body"]),
        )
        validate(fields, str(path))
        return cls(**vars(fields))


def validate(motion: ReferenceMotion | SimpleNamespace, where: str) -> None:
    """Raise :class:`ReferenceMotionError` (message prefixed by ``where``) unless ``motion`` is
    consistent: spec joint names, matching shapes, finite values, unit quaternions."""

    def fail(field: str, expected: str, found: object) -> None:
        raise ReferenceMotionError(f"{where}: field {field!r}: expected {expected}, found {found}")

    if not np.isfinite(motion.fps) or motion.fps <= 0:
        fail("fps", "a finite frame rate > 0 (1/s)", motion.fps)
    if tuple(motion.joint_names) != SPEC.joint_names:
        fail(
            "joint_names", f"the spec's {len(SPEC.joint_names)} names in spec order", list(motion.joint_names)
        )
    n_joints = len(SPEC.joint_names)
    n_bodies = len(motion.body_names)
    if n_bodies == 0 or len(set(motion.body_names)) != n_bodies:
        fail("body_names", "at least one body, no duplicates", list(motion.body_names))
    if motion.anchor_body not in motion.body_names:
        fail("anchor_body", f"one of body_names {list(motion.body_names)}", repr(motion.anchor_body))
    frames = np.shape(motion.joint_pos)[0] if np.ndim(motion.joint_pos) >= 1 else None
    shapes = {
        "joint_pos": (n_joints,),
        "joint_vel": (n_joints,),
        "body_pos": (n_bodies, 3),
        "body_quat": (n_bodies, 4),
        "body_lin_vel": (n_bodies, 3),
        "body_ang_vel": (n_bodies, 3),
    }
    for field, tail in shapes.items():
        value = getattr(motion, field)
        shape = np.shape(value)
        expected = (frames, *tail)
        if shape != expected or frames is None or frames < 2:
            dims = ", ".join(["T", *(str(d) for d in tail)])
            t = f"T={frames}" if frames is not None and frames >= 2 else "T >= 2 frames"
            fail(field, f"shape ({dims}) with {t}", shape)
        if not np.issubdtype(np.asarray(value).dtype, np.floating):
            fail(field, "floating-point values", np.asarray(value).dtype)
        if not np.all(np.isfinite(value)):
            fail(field, "finite values", f"{int(np.sum(~np.isfinite(value)))} non-finite entries")
    norms = np.linalg.norm(motion.body_quat, axis=-1)
    worst = float(np.max(np.abs(norms - 1.0)))
    if worst > 1e-6:
        fail("body_quat", "unit quaternions (|norm - 1| <= 1e-6)", f"|norm - 1| up to {worst:.3g}")


# --- building a motion from a configuration trajectory --------------------------------------


def robot_root_body(model) -> int:
    """Id of Handroid's root body in ``model`` (the torso: the ancestor of the hip link that
    hangs from the world), whatever other bodies the scene holds."""
    hip = next(j.name for j in SPEC.joints if j.roles["humanoid"] == "hip_yaw")
    body = int(model.jnt_bodyid[model.joint(hip).id])
    while model.body_parentid[body] != 0:
        body = int(model.body_parentid[body])
    return body


def robot_root_joint(model) -> int:
    """Id of the free joint of Handroid's root body in ``model`` (its floating base)."""
    import mujoco

    root = robot_root_body(model)
    for j in range(model.njnt):
        if model.jnt_bodyid[j] == root and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            return j
    raise ReferenceMotionError("the model has no floating base (a free joint on Handroid's root body)")


def default_body_names(model) -> tuple[str, ...]:
    """Tracked bodies of ``model`` (a humanoid scene): the body of each joint in
    :data:`REFERENCE_BODY_ROLES`, with Handroid's root body (the torso) after the hip."""
    by_role = {j.roles["humanoid"]: j.name for j in SPEC.joints}
    names = [model.body(model.jnt_bodyid[model.joint(by_role[r]).id]).name for r in REFERENCE_BODY_ROLES]
    names.insert(1, model.body(robot_root_body(model)).name)
    return tuple(names)


def finite_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """Time derivative of samples ``x`` (T, ...) taken every ``dt`` s: central differences
    inside, first-order one-sided differences at both ends."""
    x = np.asarray(x, dtype=float)
    return np.gradient(x, dt, axis=0, edge_order=1)


def angular_velocity(quat: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity (T, ..., 3), rad/s, of orientations ``quat`` (T, ..., 4)
    sampled every ``dt`` s, with the same central / one-sided scheme as
    :func:`finite_difference`."""
    quat = np.asarray(quat, dtype=float)
    if quat.shape[0] < 2:
        raise ReferenceMotionError(f"angular_velocity: expected T >= 2 frames, found {quat.shape[0]}")
    omega = np.empty((*quat.shape[:-1], 3))
    # Between neighbours: the world-frame rotation taking q[k] to q[k+1].
    step = rotation_vector(quat_mul(quat[1:], quat_conj(quat[:-1])))
    omega[0] = step[0] / dt
    omega[-1] = step[-1] / dt
    if quat.shape[0] > 2:
        omega[1:-1] = rotation_vector(quat_mul(quat[2:], quat_conj(quat[:-2]))) / (2.0 * dt)
    return omega


def reference_from_qpos(
    model,
    qpos: np.ndarray,
    fps: float,
    body_names: Sequence[str] | None = None,
    anchor_body: str | None = None,
) -> ReferenceMotion:
    """Build a :class:`ReferenceMotion` from a configuration trajectory.

    Args:
        model: A MuJoCo ``MjModel`` containing Handroid's 27 joints (e.g. the humanoid scene).
        qpos: Configurations (T, model.nq), one per frame, frame k at ``k / fps`` s.
        fps: Frame rate, 1/s.
        body_names: Bodies to track; default :func:`default_body_names`.
        anchor_body: The anchor; default the hip link (the body of the ``hip_yaw`` joint).

    Forward kinematics gives body poses; every velocity is a finite difference (module
    docstring), joint velocities included.
    """
    import mujoco

    qpos = np.asarray(qpos, dtype=float)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq or qpos.shape[0] < 2:
        raise ReferenceMotionError(
            f"reference_from_qpos: field 'qpos': expected shape (T, {model.nq}) with T >= 2, "
            f"found {qpos.shape}"
        )
    if not np.isfinite(fps) or fps <= 0:
        raise ReferenceMotionError(f"reference_from_qpos: field 'fps': expected > 0, found {fps}")
    names = tuple(body_names) if body_names is not None else default_body_names(model)
    if anchor_body is None:
        hip = next(j.name for j in SPEC.joints if j.roles["humanoid"] == "hip_yaw")
        anchor_body = model.body(model.jnt_bodyid[model.joint(hip).id]).name
    body_ids = []
    for name in names:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid < 0:
            raise ReferenceMotionError(f"reference_from_qpos: field 'body_names': model has no body {name!r}")
        body_ids.append(bid)
    qadr = joint_addresses(model, SPEC.joint_names).qpos
    data = mujoco.MjData(model)
    frames = qpos.shape[0]
    pos = np.empty((frames, len(names), 3))
    quat = np.empty((frames, len(names), 4))
    for k in range(frames):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        pos[k] = data.xpos[body_ids]
        quat[k] = data.xquat[body_ids]
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    # Keep each body's quaternion on one hemisphere over time (q and -q are the same rotation).
    for k in range(1, frames):
        flip = np.sum(quat[k] * quat[k - 1], axis=-1) < 0.0
        quat[k, flip] *= -1.0
    dt = 1.0 / fps
    joint_pos = qpos[:, qadr]
    return ReferenceMotion(
        fps=float(fps),
        joint_names=SPEC.joint_names,
        joint_pos=joint_pos,
        joint_vel=finite_difference(joint_pos, dt),
        body_names=names,
        body_pos=pos,
        body_quat=quat,
        body_lin_vel=finite_difference(pos, dt),
        body_ang_vel=angular_velocity(quat, dt),
        anchor_body=anchor_body,
    )


def start_qpos(model, reference: ReferenceMotion, frame: int = 0) -> np.ndarray:
    """A configuration (nq,) with the reference's joints at ``frame`` and the floating base
    placed so that the anchor body has the reference's pose."""
    import mujoco

    data = mujoco.MjData(model)
    qpos = model.qpos0.copy()
    qadr = joint_addresses(model, SPEC.joint_names).qpos
    qpos[qadr] = reference.joint_pos[frame]
    adr = model.jnt_qposadr[robot_root_joint(model)]
    qpos[adr : adr + 7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    anchor = model.body(reference.anchor_body).id
    rot_a0 = data.xmat[anchor].reshape(3, 3)
    pos_a0 = data.xpos[anchor].copy()
    i = reference.body_index(reference.anchor_body)
    rot_a = np.zeros(9)
    mujoco.mju_quat2Mat(rot_a, reference.body_quat[frame, i])
    rot_root = rot_a.reshape(3, 3) @ rot_a0.T
    quat_root = np.zeros(4)
    mujoco.mju_mat2Quat(quat_root, rot_root.reshape(9))
    qpos[adr : adr + 3] = reference.body_pos[frame, i] - rot_root @ pos_a0
    qpos[adr + 3 : adr + 7] = quat_root
    return qpos
