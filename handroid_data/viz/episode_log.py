"""Log one :class:`~handroid_data.viz.episode.VizEpisode` to a Rerun recording, in batches.

Geometry goes in once as static data; everything that changes is sent as whole columns with
``send_columns`` (one call per entity), on two timelines: ``time`` (duration, s since the
episode start) and ``frame`` (the robot frame; a slower stream gets the frame at or before
its sample). Entity paths are in :mod:`handroid_data.viz.layout`. Rerun wants quaternions
``xyzw``: the project's ``wxyz`` are converted here, at the boundary
(``docs/architecture.md`` §3).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import rerun as rr

from handroid_data.hand_keypoints import FINGER_CHAINS, WRIST
from handroid_data.viz import layout as lay
from handroid_data.viz.episode import EventNote, OperatorSeries, PoseSeries, VizEpisode
from handroid_data.viz.geometry import BodyMesh, body_meshes
from handroid_data.viz.kinematics import BodyPoses, RobotKinematics, load_scene_model, scene_for

OPERATOR_OFFSET = np.array([0.0, -0.4, 0.0])
"""Where the operator's hand is drawn (m, world): its first valid wrist sample sits this far
from the robot torso's first position (to the robot's right), axes unrotated."""
AXIS_LENGTH = 0.06  # m, drawn frame axes of the poses
POINT_RADIUS = 0.002  # m
KEYPOINT_RADIUS = 0.004  # m
_FINGER_COLORS = np.array(
    [[230, 80, 60, 255], [240, 170, 40, 255], [90, 190, 90, 255], [60, 140, 230, 255], [170, 90, 220, 255]],
    np.uint8,
)
MEASURED_COLOR, COMMAND_COLOR = (31, 119, 180, 255), (255, 127, 14, 255)


def skeleton_strips() -> np.ndarray:
    """``(5, 5)`` keypoint indices of the hand skeleton: per finger, the wrist then its four
    MANO keypoints, base to tip (:mod:`handroid_data.hand_keypoints`)."""
    return np.array([[WRIST, *chain] for chain in FINGER_CHAINS])


@dataclass(frozen=True)
class LoggedEpisode:
    """What :func:`log_episode` logged: enough to lay out its blueprint."""

    name: str
    prefix: str
    scene: str
    n_frames: int
    groups: tuple[lay.JointGroup, ...]
    body_entities: tuple[str, ...]


def xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rerun's quaternion order from the project's (``w`` last), any leading shape."""
    return np.asarray(quat_wxyz)[..., [1, 2, 3, 0]]


def resample(t_from: np.ndarray, values: np.ndarray, t_to: np.ndarray) -> np.ndarray:
    """``values (T, D)`` sampled at ``t_from`` linearly interpolated at ``t_to`` (held at the
    ends). Identity when the times already agree (the usual case: one control loop)."""
    if len(t_from) == len(t_to) and np.allclose(t_from, t_to, atol=1e-9):
        return values
    return np.stack([np.interp(t_to, t_from, values[:, j]) for j in range(values.shape[1])], axis=1)


@cache
def _scene_meshes(scene: str) -> tuple[BodyMesh, ...]:
    """Meshes of a scene's own model, made once per process (an evaluation folder has many
    episodes of the same scene)."""
    return tuple(body_meshes(load_scene_model(scene)))


class _Sender:
    """``send_columns`` on ``rec`` with the ``time`` and ``frame`` indexes of each stream."""

    def __init__(self, rec: rr.RecordingStream, prefix: str, robot_t: np.ndarray) -> None:
        self.rec, self.prefix, self.robot_t = rec, prefix, robot_t
        self._indexes: dict[int, tuple[np.ndarray, list[rr.TimeColumn]]] = {}

    def path(self, path: str) -> str:
        return lay.entity(self.prefix, path)

    def indexes(self, t: np.ndarray) -> list[rr.TimeColumn]:
        """The two time columns of a stream sampled at ``t`` (s); built once per time array."""
        hit = self._indexes.get(id(t))
        if hit is not None and hit[0] is t:
            return hit[1]
        frame = np.clip(np.searchsorted(self.robot_t, t + 1e-9, side="right") - 1, 0, None)
        columns = [rr.TimeColumn(lay.TIME, duration=t), rr.TimeColumn(lay.FRAME, sequence=frame)]
        self._indexes[id(t)] = (t, columns)
        return columns

    def send(self, path: str, t: np.ndarray, columns: object) -> None:
        self.rec.send_columns(self.path(path), indexes=self.indexes(t), columns=columns)

    def static(self, path: str, *archetypes: object) -> None:
        self.rec.log(self.path(path), *archetypes, static=True)


def _log_robot(s: _Sender, kin: RobotKinematics, poses: BodyPoses, t: np.ndarray) -> list[str]:
    entities = []
    for mesh in _scene_meshes(kin.scene):
        b = mesh.body_id
        path = lay.GROUND if b == 0 else f"{lay.ROBOT}/{lay.safe_name(mesh.body_name)}"
        s.static(
            path,
            rr.Mesh3D(
                vertex_positions=mesh.vertices,
                triangle_indices=mesh.triangles,
                vertex_normals=mesh.normals,
                vertex_colors=mesh.colors,
            ),
        )
        if b == 0:
            continue
        entities.append(path)
        if poses.moving[b]:
            columns = rr.Transform3D.columns(
                translation=poses.position[:, b], quaternion=xyzw(poses.quat_wxyz[:, b])
            )
            s.send(path, t, columns)
        else:
            s.static(
                path, rr.Transform3D(translation=poses.position[0, b], quaternion=xyzw(poses.quat_wxyz[0, b]))
            )
    return entities


def _log_pose(s: _Sender, path: str, pose: PoseSeries | None) -> None:
    if pose is None or len(pose.t) == 0:
        return
    s.static(path, rr.TransformAxes3D(axis_length=AXIS_LENGTH))
    s.send(path, pose.t, rr.Transform3D.columns(translation=pose.position, quaternion=xyzw(pose.quat_wxyz)))


def _log_points(s: _Sender, ep: VizEpisode) -> None:
    if ep.points is None or len(ep.points.t) == 0:
        return
    pts = np.asarray(ep.points.values, np.float32)
    s.static(lay.OBJECT_POINTS, rr.Points3D.from_fields(radii=POINT_RADIUS, colors=[120, 200, 120, 255]))
    columns = rr.Points3D.columns(positions=pts.reshape(-1, 3)).partition(np.full(len(pts), pts.shape[1]))
    s.send(lay.OBJECT_POINTS, ep.points.t, columns)


def _log_operator(s: _Sender, op: OperatorSeries | None, anchor: np.ndarray) -> None:
    """Keypoints and skeleton in the wrist frame, the wrist pose in the operator world, which
    is shifted so the first valid wrist sample lands at ``anchor`` (m, world)."""
    if op is None or len(op.t) == 0:
        return
    valid = np.asarray(op.valid, bool)
    first = int(np.argmax(valid)) if valid.any() else 0
    wrist_origin = op.wrist[first, :3, 3] if op.wrist is not None else np.zeros(3)
    s.static(lay.OPERATOR, rr.Transform3D(translation=anchor - wrist_origin))
    s.static(lay.OPERATOR_WRIST, rr.TransformAxes3D(axis_length=AXIS_LENGTH))
    if op.wrist is not None:
        rot = op.wrist[:, :3, :3]
        s.send(lay.OPERATOR_WRIST, op.t, rr.Transform3D.columns(translation=op.wrist[:, :3, 3], mat3x3=rot))
    kp = np.asarray(op.keypoints, np.float32)[valid]
    t = op.t[valid]
    if len(t) == 0:
        return
    colors = np.vstack([[200, 200, 200, 255], np.repeat(_FINGER_COLORS, 4, axis=0)])
    s.static(lay.OPERATOR_KEYPOINTS, rr.Points3D.from_fields(radii=KEYPOINT_RADIUS, colors=colors))
    s.send(
        lay.OPERATOR_KEYPOINTS,
        t,
        rr.Points3D.columns(positions=kp.reshape(-1, 3)).partition(np.full(len(t), 21)),
    )
    skeleton = skeleton_strips()
    strips = kp[:, skeleton].reshape(-1, skeleton.shape[1], 3)  # (T * 5 strips, 5 points, 3)
    s.static(
        lay.OPERATOR_SKELETON, rr.LineStrips3D.from_fields(colors=_FINGER_COLORS, radii=KEYPOINT_RADIUS / 2)
    )
    s.send(
        lay.OPERATOR_SKELETON,
        t,
        rr.LineStrips3D.columns(strips=strips).partition(np.full(len(t), len(skeleton))),
    )


def _log_joints(s: _Sender, ep: VizEpisode, groups: list[lay.JointGroup]) -> None:
    for group in groups:
        measured = ep.arm if group.arm else ep.joints
        command = ep.arm_commands if group.arm else ep.commands
        for j in group.joints:
            base = f"{lay.JOINTS}/{group.key}/{j.name}"
            for kind, series, color in (
                ("measured", measured, MEASURED_COLOR),
                ("command", command, COMMAND_COLOR),
            ):
                if series is None or len(series.t) == 0:
                    continue
                path = f"{base}/{kind}"
                s.static(
                    path,
                    rr.SeriesLines(
                        names=f"{j.role} ({kind})", colors=color, widths=1.5 if kind == "measured" else 1.0
                    ),
                )
                s.send(path, series.t, rr.Scalars.columns(scalars=series.values[:, j.index]))


def _log_notes(s: _Sender, ep: VizEpisode) -> None:
    notes = sorted(ep.notes, key=lambda n: n.t)
    if ep.success is not None:
        notes.append(EventNote(ep.duration, f"success label: {ep.success}", "INFO" if ep.success else "WARN"))
    if not notes:
        return
    t = np.array([n.t for n in notes])
    s.send(lay.EVENTS, t, rr.TextLog.columns(text=[n.text for n in notes], level=[n.level for n in notes]))


def log_episode(ep: VizEpisode, rec: rr.RecordingStream, prefix: str = "") -> LoggedEpisode:
    """Log ``ep`` to ``rec`` under ``prefix`` (``""`` or ``episodes/<name>``) and return what
    was logged. Forward kinematics runs on the scene matching the episode."""
    scene = scene_for(ep.embodiment, ep.arm is not None)
    kin = RobotKinematics(scene)
    t = ep.joints.t
    arm = resample(ep.arm.t, ep.arm.values, t) if ep.arm is not None else None
    poses = kin.body_poses(ep.joints.values, arm)
    s = _Sender(rec, prefix, t)
    s.static(lay.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP)
    bodies = _log_robot(s, kin, poses, t)
    _log_pose(s, lay.OBJECT_POSE, ep.object_pose)
    _log_pose(s, lay.EE_POSE, ep.ee_pose)
    _log_pose(s, lay.EE_TARGET, ep.ee_target)
    _log_points(s, ep)
    torso = kin.model.body("handroid_torso").id
    _log_operator(s, ep.operator, poses.position[0, torso] + OPERATOR_OFFSET)
    groups = lay.joint_groups(ep.embodiment, ep.arm is not None)
    _log_joints(s, ep, groups)
    _log_notes(s, ep)
    return LoggedEpisode(ep.name, prefix, scene, ep.n_frames, tuple(groups), tuple(bodies))
