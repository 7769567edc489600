"""Helpers for the viz tests: synthetic episodes, an independent forward kinematics, and an
``.rrd`` read back with rerun's own reader (``rerun.chunk.RrdReader``); plus unit tests of the
pieces (quaternion order, meshes, scene choice)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pytest

from handroid_data.arm_spec import ARM_HOME, ARM_JOINT_NAMES
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from handroid_data.spec import JOINT_NAMES, SPEC

RATE, CLOUD_RATE, HAND_RATE = 50, 10, 25  # Hz
INVALID_HAND_SAMPLE = 3
"""Operator sample marked tracking-invalid: no keypoints are drawn for it."""


def hand_joints(t: np.ndarray, embodiment: str = "hand") -> np.ndarray:
    """``(T, 27)`` joints: the embodiment's default pose plus a slow swing (rad, m)."""
    t = np.asarray(t, np.float64)[:, None]
    swing = 0.3 * np.sin(2.0 * t + 0.1 * np.arange(27))
    swing[:, [SPEC.index("m6_slide_ii"), SPEC.index("m6_slide_v")]] = 0.0
    return np.asarray(SPEC.default_pose(embodiment)) + swing


def arm_joints(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, np.float64)[:, None]
    return np.asarray(ARM_HOME) + 0.2 * np.sin(1.5 * t + np.arange(7))


def write_episode(path: Path, seconds: float = 1.0, arm: bool = True, embodiment: str = "hand") -> Path:
    """An MCAP episode: joints (and the arm) at 50 Hz, ee pose + target, object pose, the
    cloud at 10 Hz, the operator hand at 25 Hz (sample 3 invalid), events with a success label."""
    meta = EpisodeMetadata(embodiment=embodiment, task="grasp", object="mug", source="synthetic", seed=1)
    t = np.arange(int(round(seconds * RATE)) + 1) / RATE
    q = hand_joints(t, embodiment)
    with EpisodeWriter(path, meta) as w:
        w.log_event(0.0, "start")
        w.log_event(0.0, "task", text="grasp the mug")
        for k, tk in enumerate(t):
            w.log_joint_states(tk, q[k], np.zeros(27), np.zeros(27))
            w.log_joint_commands(tk, q[k] + 0.01)
            if arm:
                a = arm_joints(t[k : k + 1])[0]
                w.log_arm_joint_states(tk, a, np.zeros(7), np.zeros(7))
                w.log_arm_joint_commands(tk, a - 0.02)
                w.log_pose("/ee/pose", tk, [0.3 + 0.1 * tk, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0])
                w.log_pose("/ee/target", tk, [0.31 + 0.1 * tk, 0.0, 0.5], [0.0, 1.0, 0.0, 0.0])
            w.log_pose("/object/pose", tk, [0.5, 0.1 * tk, 0.02], [np.cos(tk / 2), 0.0, 0.0, np.sin(tk / 2)])
        for k in range(int(round(seconds * CLOUD_RATE)) + 1):
            w.log_points(k / CLOUD_RATE + 1e-3, np.full((512, 3), k, np.float32))
        for k in range(int(round(seconds * HAND_RATE)) + 1):
            wrist = np.eye(4)
            wrist[:3, 3] = [0.2, 0.1 * k, 1.0]
            w.log_operator_hand(
                k / HAND_RATE + 2e-3, np.full((21, 3), k / 100), wrist, k != INVALID_HAND_SAMPLE
            )
        w.log_event(seconds, "success", success=False)  # overruled by the end event
        w.log_event(seconds, "end", success=True)
    return path


def fk_body(
    scene: str, body: str, joints: np.ndarray, arm: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """World position (m) and rotation matrix of ``body`` for one frame, computed here from
    scratch: joints by name into the home keyframe; on the arm, the torso's free joint at
    flange * mount (``MOUNT_POS``, ``MOUNT_MAT``)."""
    from envs.scenes import MOUNT_MAT, MOUNT_POS, load_model

    m = load_model(scene)
    d = mujoco.MjData(m)
    d.qpos[:] = m.key("home").qpos
    for name, value in zip(JOINT_NAMES, joints, strict=True):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    if arm is not None:
        for name, value in zip(ARM_JOINT_NAMES, arm, strict=True):
            d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
        mujoco.mj_kinematics(m, d)
        flange = m.body("fr3_flange")
        rot = d.xmat[flange.id].reshape(3, 3)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (rot @ MOUNT_MAT).reshape(9))
        adr = m.jnt_qposadr[m.joint("handroid_root").id]
        d.qpos[adr : adr + 3] = d.xpos[flange.id] + rot @ np.asarray(MOUNT_POS)
        d.qpos[adr + 3 : adr + 7] = quat
    mujoco.mj_kinematics(m, d)
    b = m.body(body).id
    return d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy()


def rotation_xyzw(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a Rerun (``xyzw``) quaternion."""
    x, y, z, w = np.asarray(q, np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass
class Rrd:
    """An ``.rrd`` read back with ``rerun.chunk.RrdReader``: per entity, its static and temporal
    record batches."""

    static: dict[str, list]
    temporal: dict[str, list]
    n_recordings: int
    n_blueprints: int

    @classmethod
    def read(cls, path: Path) -> Rrd:
        import rerun as rr

        reader = rr.chunk.RrdReader(path)
        static: dict[str, list] = {}
        temporal: dict[str, list] = {}
        for chunk in reader.stream().to_chunks():
            (static if chunk.is_static else temporal).setdefault(chunk.entity_path, []).append(
                chunk.to_record_batch()
            )
        return cls(static, temporal, len(reader.recordings()), len(reader.blueprints()))

    @property
    def entities(self) -> set[str]:
        return set(self.static) | set(self.temporal)

    def column(self, entity: str, component: str, index: str = "frame") -> tuple[np.ndarray, list]:
        """``(index values, component values)`` of an entity's temporal rows, sorted by index."""
        keys: list = []
        values: list = []
        for batch in self.temporal[entity]:
            if component in batch.schema.names:
                col = batch.column(index)
                ints = col.cast("int64").to_pylist()
                keys += [v / 1e9 for v in ints] if index == "time" else ints
                values += batch.column(component).to_pylist()
        order = np.argsort(np.asarray(keys), kind="stable")
        return np.asarray(keys)[order], [values[i] for i in order]

    def static_value(self, entity: str, component: str) -> list:
        for batch in self.static[entity]:
            if component in batch.schema.names:
                return batch.column(component).to_pylist()[-1]
        raise KeyError(f"{entity}: no static {component}")


# --- unit tests of the pieces --------------------------------------------------------------


def test_quaternion_order_at_the_boundary() -> None:
    from handroid_data.rotations import quat_mul
    from handroid_data.viz.episode_log import xyzw

    wxyz = np.array([[0.9, 0.1, -0.2, 0.3]])
    assert xyzw(wxyz).tolist() == [[0.1, -0.2, 0.3, 0.9]]
    a, b = np.array([np.cos(0.3), 0, 0, np.sin(0.3)]), np.array([np.cos(0.2), np.sin(0.2), 0, 0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, a, b)
    np.testing.assert_allclose(quat_mul(a, b), out, atol=1e-12)


def test_scene_choice_and_body_meshes() -> None:
    from handroid_data.viz.episode import VizError
    from handroid_data.viz.geometry import body_meshes
    from handroid_data.viz.kinematics import load_scene_model, scene_for

    assert scene_for("humanoid", False) == "humanoid"
    assert scene_for("hand", True) == "hand_on_arm"
    assert scene_for("hand", False) == "hand_fixed"
    with pytest.raises(VizError, match=r"embodiment: expected 'hand' or 'humanoid', got 'quadruped'"):
        scene_for("quadruped", False)
    model = load_scene_model("hand_fixed")
    meshes = {m.body_name: m for m in body_meshes(model)}
    torso = meshes["handroid_torso"]
    # The torso is one box: its mesh spans exactly the box's extents around the geom's position.
    g = model.geom("torso_geom")
    np.testing.assert_allclose(torso.vertices.max(0) - torso.vertices.min(0), 2 * g.size, atol=1e-6)
    assert torso.triangles.max() < len(torso.vertices) and torso.colors.shape == (len(torso.vertices), 4)
    np.testing.assert_allclose(np.linalg.norm(torso.normals, axis=1), 1.0, atol=1e-5)
    assert "world" in meshes  # the floor


def test_viewer_reads_the_models_envs_loads() -> None:
    """The viewer reads the shipped MJCF itself (no ``envs``): the same model ``envs`` loads,
    whose flange weld holds the mount transform ``envs`` builds it with."""
    from envs.scenes import MOUNT_POS, MOUNT_QUAT, SCENES, load_model
    from handroid_data.viz.episode import VizError
    from handroid_data.viz.kinematics import MOUNT_WELD, load_scene_model

    for scene in SCENES:
        mine, theirs = load_scene_model(scene), load_model(scene)
        assert [mine.body(b).name for b in range(mine.nbody)] == [
            theirs.body(b).name for b in range(theirs.nbody)
        ]
        np.testing.assert_array_equal(mine.body_pos, theirs.body_pos)
        np.testing.assert_array_equal(mine.key("home").qpos, theirs.key("home").qpos)
    arm = load_scene_model("hand_on_arm")
    mount = arm.eq_data[arm.equality(MOUNT_WELD).id]
    np.testing.assert_allclose(mount[3:6], MOUNT_POS, atol=1e-12)
    np.testing.assert_allclose(mount[6:10], MOUNT_QUAT, atol=1e-12)
    assert load_scene_model("hand_fixed") is not load_scene_model("hand_fixed")  # fresh copies
    with pytest.raises(VizError, match=r"scene 'kitchen': expected its MJCF at .*kitchen\.xml, not found"):
        load_scene_model("kitchen")


def test_importing_viz_pulls_in_no_other_package() -> None:
    """``handroid_data`` never imports ``envs`` / ``recorders`` / ``policies``
    (``docs/architecture.md`` §2; ``tests/test_import_layers.py`` checks every import, this
    checks what importing does)."""
    import subprocess
    import sys

    code = (
        "import sys, handroid_data.viz, handroid_data.viz_cli, handroid_data.viz.recording;"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'envs', 'recorders', 'policies'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
