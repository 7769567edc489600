"""The simulated servo equals the paper's law: PD clipped to a speed-dependent torque limit."""

import mujoco
import numpy as np

import envs
from envs.actuator import servo_effort
from handroid_data.spec import SPEC


def _mujoco_effort(model, data, q_target, q, qd):
    qadr = [model.jnt_qposadr[model.joint(n).id] for n in SPEC.joint_names]
    vadr = [model.jnt_dofadr[model.joint(n).id] for n in SPEC.joint_names]
    data.qpos[qadr], data.qvel[vadr], data.ctrl[:27] = q, qd, q_target
    mujoco.mj_forward(model, data)
    return data.actuator_force[:27].copy()


def test_mujoco_servo_matches_the_reference_law_on_random_states():
    model = envs.load_model("hand_fixed")
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lower = np.array([j.lower for j in SPEC.joints])
    upper = np.array([j.upper for j in SPEC.joints])
    vmax = np.array([j.drive.velocity_limit for j in SPEC.joints])
    for _ in range(200):
        q = rng.uniform(lower, upper)
        q_target = rng.uniform(lower - 0.2, upper + 0.2)  # also beyond the limits: both clamp
        qd = rng.uniform(-1.5, 1.5, size=27) * vmax
        expected = servo_effort(q_target, q, qd)
        # The MJCF stores the derived motor constants with 6 significant digits: ~1e-4 agreement.
        np.testing.assert_allclose(
            _mujoco_effort(model, data, q_target, q, qd), expected, rtol=1e-3, atol=2e-4
        )


def test_limit_falls_linearly_with_speed_and_never_exceeds_peak():
    k = SPEC.index("m3_flex1")  # an XM430-W210-T: 1.94 N*m, 7.6 rad/s
    big = np.array(SPEC.default_pose("humanoid"))
    big[k] += 1.0  # a large error: the PD torque saturates
    q = np.array(SPEC.default_pose("humanoid"))
    # (speed rad/s, effort N*m): full peak at rest and when moving against the torque, half at
    # half the velocity limit, none at the limit, braking beyond it.
    for speed, limit in ((0.0, 1.94), (3.8, 0.97), (7.6, 0.0), (9.5, -0.485), (-3.8, 1.94)):
        qd = np.zeros(27)
        qd[k] = speed
        assert abs(servo_effort(big, q, qd)[k] - limit) < 1e-9, (speed, servo_effort(big, q, qd)[k])


def test_batched_shapes():
    q = np.zeros((4, 3, 27))
    assert servo_effort(q + 0.1, q, q).shape == (4, 3, 27)
