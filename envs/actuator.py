"""The simulated Dynamixel servo: the paper's PD torque with a speed-dependent limit.

For each joint with drive parameters ``kp, kd`` (joint units), peak effort ``tau_p`` and
velocity limit ``w_max`` (from ``handroid_data.spec``), the applied effort is

    tau = clip(kp * (q_target - q) - kd * qd,  lower(qd), upper(qd))
    upper(qd) = min(tau_p,  tau_p * (1 - qd / w_max))
    lower(qd) = max(-tau_p, -tau_p * (1 + qd / w_max))

i.e. the DC-motor torque-speed line through the peak torque and the velocity limit, and
never more than the peak torque. The available torque in the direction of motion falls
linearly to zero at ``w_max``; driven faster than that (by an external load), the motor at
full voltage brakes, as a real one does. It is realised natively by MuJoCo's ``dcmotor`` actuator
with a position input: its on-board controller commands the PD torque, the drive voltage is
clamped at the nominal 12 V, and a torque saturation at ``tau_p``. That keeps the servo inside
``mj_step`` (no Python per physics step, and batched stepping works unchanged);
:func:`servo_effort` is the same law in numpy, used to check the model and by code that needs
the law without a simulator.

Gains (joint side, revolute; see ``handroid_data.spec.ACTUATORS``): XC330-T288-T kp 4 N*m/rad,
kd 0.10 N*m*s/rad; XM430-W210-T kp 12, kd 0.30; 2XC430-W250-T kp 8, kd 0.20. The slides use
the XC330 gains reflected through the pinion (kp / r^2 in N/m, kd / r^2 in N*s/m).
"""

from __future__ import annotations

import mujoco
import numpy as np

from handroid_data.spec import SPEC, Joint, RobotSpec

NOMINAL_VOLTAGE = 12.0  # V


def add_servo(model: mujoco.MjSpec, joint: Joint) -> mujoco.MjsActuator:
    """Add the servo of ``joint`` as a MuJoCo ``dcmotor`` actuator named like the joint.

    Its control input is the joint position target (rad, or m for a slide).
    """
    d = joint.drive
    act = model.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_dcmotor(
        motorconst=[0.0, 0.0],
        resistance=0.0,
        nominal=[NOMINAL_VOLTAGE, d.peak_effort, d.velocity_limit],
        saturation=[d.peak_effort, 0.0, 0.0],
        controller=[d.kp, 0.0, d.kd, 0.0, 0.0, NOMINAL_VOLTAGE],
        ctrlspec=int(mujoco.mjtCtrlInput.mjINPUT_POS),
    )
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = [joint.lower, joint.upper]
    return act


def servo_effort(q_target: np.ndarray, q: np.ndarray, qd: np.ndarray, spec: RobotSpec = SPEC) -> np.ndarray:
    """Effort (N*m or N) of every servo for targets, positions and velocities in spec order.

    Arrays may carry leading batch dimensions: shape (..., 27).
    """
    drives = [j.drive for j in spec.joints]
    kp = np.array([d.kp for d in drives])
    kd = np.array([d.kd for d in drives])
    peak = np.array([d.peak_effort for d in drives])
    w_max = np.array([d.velocity_limit for d in drives])
    q_target = np.clip(q_target, [j.lower for j in spec.joints], [j.upper for j in spec.joints])
    tau = kp * (q_target - q) - kd * qd
    upper = peak * np.minimum(1.0, 1.0 - qd / w_max)
    lower = -peak * np.minimum(1.0, 1.0 + qd / w_max)
    return np.clip(tau, lower, upper)
