"""Reference motion format: save/load round trip, validation messages, FK + finite differences."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from envs.handroid_body import HIP_BODY, TORSO
from envs.scenes import load_model
from handroid_data.errors import HandroidError
from handroid_data.reference_motion import (
    FIELDS,
    ReferenceMotion,
    ReferenceMotionError,
    angular_velocity,
    default_body_names,
    reference_from_qpos,
)
from handroid_data.spec import SPEC

FPS = 50.0


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model("humanoid")


def _home(model: mujoco.MjModel) -> np.ndarray:
    return model.key("home").qpos.copy()


def _trajectory(model: mujoco.MjModel, frames: int = 20) -> tuple[np.ndarray, float, float, np.ndarray]:
    """The standing robot gliding at constant velocity while turning about z at a constant
    rate, with the left knee flexing at a constant rate."""
    qpos = np.repeat(_home(model)[None], frames, axis=0)
    velocity = np.array([0.05, -0.02, 0.01])  # m/s
    yaw_rate = 0.8  # rad/s
    knee_rate = -0.5  # rad/s
    knee = model.jnt_qposadr[model.joint("m3_flex2").id]
    t = np.arange(frames) / FPS
    for k in range(frames):
        # Rotate the torso about its own origin: the torso origin moves only with `velocity`.
        qpos[k, :3] += velocity * t[k]
        qpos[k, 3:7] = [math.cos(0.5 * yaw_rate * t[k]), 0.0, 0.0, math.sin(0.5 * yaw_rate * t[k])]
        qpos[k, knee] += knee_rate * t[k]
    return qpos, yaw_rate, knee_rate, velocity


def test_default_bodies_start_with_the_hip_link_and_the_torso(model):
    names = default_body_names(model)
    assert names[:2] == (HIP_BODY, TORSO)
    assert len(names) == 11 and len(set(names)) == 11
    assert {"m3_roll_link", "m4_roll_link", "m1_flex3_link", "m2_flex3_link", "m5_flex3_link"} <= set(names)


def test_builder_velocities_are_finite_differences(model):
    qpos, yaw_rate, knee_rate, velocity = _trajectory(model)
    ref = reference_from_qpos(model, qpos, FPS)
    assert ref.anchor_body == HIP_BODY
    assert ref.joint_pos.shape == (20, 27) and ref.body_pos.shape == (20, 11, 3)
    knee = SPEC.index("m3_flex2")
    np.testing.assert_allclose(ref.joint_vel[:, knee], knee_rate, atol=1e-9)
    others = np.delete(ref.joint_vel, knee, axis=1)
    np.testing.assert_allclose(others, 0.0, atol=1e-9)
    torso = ref.body_index(TORSO)
    np.testing.assert_allclose(ref.body_lin_vel[:, torso], np.repeat(velocity[None], 20, axis=0), atol=1e-9)
    # Every body of the torso's subtree turns at the yaw rate about world z (the knee adds
    # its flexion rate to the left shank and foot).
    head = ref.body_index("m1_flex3_link")
    np.testing.assert_allclose(ref.body_ang_vel[:, head], [[0.0, 0.0, yaw_rate]] * 20, atol=1e-9)
    # Central differences of FK positions: a body away from the axis moves on a circle.
    expected = np.gradient(ref.body_pos[:, head], 1.0 / FPS, axis=0)
    np.testing.assert_allclose(ref.body_lin_vel[:, head], expected, atol=1e-12)


def test_angular_velocity_is_world_frame():
    # Pitched by 90 deg about y, then spinning about world z: a body-frame rate would be about x.
    dt = 0.01
    pitch = np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0])
    quats = []
    for k in range(5):
        half = 0.5 * 1.5 * k * dt
        yaw = np.array([math.cos(half), 0.0, 0.0, math.sin(half)])
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, yaw, pitch)
        quats.append(out)
    np.testing.assert_allclose(angular_velocity(np.array(quats), dt), [[0.0, 0.0, 1.5]] * 5, atol=1e-9)


def test_save_load_round_trip_is_atomic(model, tmp_path):
    qpos, *_ = _trajectory(model, frames=6)
    ref = reference_from_qpos(model, qpos, FPS)
    path = ref.save(tmp_path / "sub" / "ref.npz")
    assert sorted(p.name for p in path.parent.iterdir()) == ["ref.npz"]
    back = ReferenceMotion.load(path)
    assert back.fps == FPS and back.joint_names == SPEC.joint_names and back.body_names == ref.body_names
    assert back.anchor_body == HIP_BODY and back.num_frames == 6
    for field in ("joint_pos", "joint_vel", "body_pos", "body_quat", "body_lin_vel", "body_ang_vel"):
        np.testing.assert_array_equal(getattr(back, field), getattr(ref, field))
    with np.load(path) as npz:
        assert sorted(npz.files) == sorted(FIELDS)


def _write(path, ref: ReferenceMotion, **changes) -> None:
    arrays = {f: getattr(ref, f) for f in FIELDS}
    arrays["joint_names"] = np.asarray(ref.joint_names)
    arrays["body_names"] = np.asarray(ref.body_names)
    arrays.update(changes)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})


def test_load_names_file_field_expected_and_found(model, tmp_path):
    qpos, *_ = _trajectory(model, frames=4)
    ref = reference_from_qpos(model, qpos, FPS)
    path = tmp_path / "bad.npz"

    _write(path, ref, joint_pos=ref.joint_pos[:, :26])
    with pytest.raises(ReferenceMotionError) as err:
        ReferenceMotion.load(path)
    assert str(err.value) == f"{path}: field 'joint_pos': expected shape (T, 27) with T=4, found (4, 26)"

    _write(path, ref, body_quat=ref.body_quat[:3])
    with pytest.raises(
        ReferenceMotionError,
        match=r"field 'body_quat': expected shape \(T, 11, 4\) with T=4, found \(3, 11, 4\)",
    ):
        ReferenceMotion.load(path)

    _write(path, ref, anchor_body=np.asarray("nowhere"))
    with pytest.raises(
        ReferenceMotionError, match=r"bad.npz: field 'anchor_body': expected one of body_names"
    ):
        ReferenceMotion.load(path)

    _write(path, ref, body_quat=ref.body_quat * 2.0)
    with pytest.raises(ReferenceMotionError, match=r"field 'body_quat': expected unit quaternions"):
        ReferenceMotion.load(path)

    _write(path, ref, joint_names=np.asarray(list(reversed(SPEC.joint_names))))
    with pytest.raises(
        ReferenceMotionError, match=r"field 'joint_names': expected the spec's 27 names in spec order"
    ):
        ReferenceMotion.load(path)

    _write(path, ref, fps=np.asarray(-1.0))
    with pytest.raises(
        ReferenceMotionError, match=r"field 'fps': expected a finite frame rate > 0 \(1/s\), found -1.0"
    ):
        ReferenceMotion.load(path)

    _write(path, ref, body_ang_vel=None)
    with pytest.raises(ReferenceMotionError, match=r"missing field\(s\) \['body_ang_vel'\]"):
        ReferenceMotion.load(path)

    with pytest.raises(ReferenceMotionError, match="no such reference motion file"):
        ReferenceMotion.load(tmp_path / "absent.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(HandroidError, match="junk.npz: not a reference motion .npz file"):
        ReferenceMotion.load(tmp_path / "junk.npz")


def test_constructor_validates(model):
    qpos, *_ = _trajectory(model, frames=4)
    ref = reference_from_qpos(model, qpos, FPS)
    bad = ref.body_lin_vel.copy()
    bad[2, 1, 0] = np.nan
    with pytest.raises(ReferenceMotionError) as err:
        dataclasses.replace(ref, body_lin_vel=bad)
    assert (
        str(err.value)
        == "ReferenceMotion: field 'body_lin_vel': expected finite values, found 1 non-finite entries"
    )


def test_builder_rejects_bad_qpos(model):
    with pytest.raises(ReferenceMotionError) as err:
        reference_from_qpos(model, np.zeros((5, 7)), FPS)
    assert str(err.value) == (
        f"reference_from_qpos: field 'qpos': expected shape (T, {model.nq}) with T >= 2, found (5, 7)"
    )
    with pytest.raises(ReferenceMotionError, match="model has no body 'no_such_body'"):
        reference_from_qpos(model, np.repeat(_home(model)[None], 3, axis=0), FPS, body_names=["no_such_body"])
