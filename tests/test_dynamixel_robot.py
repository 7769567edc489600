"""The Dynamixel backend end to end against the bus emulator on a pty: connect, configure,
command and read back, calibration, and every injected fault ending in torque off (or a held
command) with a ``safety`` event naming the servo and joint."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from envs import dxl_models as dm
from envs.dxl_calibration import Calibration, CalibrationError
from envs.dynamixel_robot import ConnectError, DynamixelConfig, DynamixelRobot
from envs.fake_bus_physics import Mounting
from envs.fake_bus_process import FakeBusProcess
from envs.robot_safety import SafetyLimits, SafetyStop
from handroid_data.spec import SPEC

HUMANOID = np.array(SPEC.default_pose("humanoid"))


@pytest.fixture(scope="module")
def bus():
    with FakeBusProcess("humanoid") as b:
        yield b


def connect(bus, **kw) -> tuple[DynamixelRobot, list]:
    robot = DynamixelRobot(DynamixelConfig(port=bus.port, **kw))
    events: list = []
    robot.set_event_sink(lambda t, kind, **f: events.append({"t": t, "kind": kind, **f}))
    return robot, events


def run_until_stop(robot: DynamixelRobot, seconds: float = 3.0) -> tuple[float, SafetyStop]:
    """Command the current targets each period until the safety layer stops the robot."""
    start = time.perf_counter()
    target = robot.read_state().position
    while time.perf_counter() - start < seconds:
        try:
            robot.command(target)
            robot.step()
        except SafetyStop as stop:
            return time.perf_counter(), stop
    raise AssertionError(f"no safety stop within {seconds} s")


def test_connect_configure_command_and_read_back(bus):
    robot, events = connect(bus)
    try:
        state = robot.read_state()
        assert robot.embodiment == "humanoid" and robot.fast_read
        assert np.abs(state.position - HUMANOID).max() < 2e-3
        status = bus.status()
        assert all(status["torque"])
        goal = HUMANOID.copy()
        goal[SPEC.index("m2_abd")] = 0.4  # left shoulder roll, a step larger than one period's limit
        for _ in range(40):
            robot.command(goal)
            state = robot.step()
        assert state.position[SPEC.index("m2_abd")] == pytest.approx(0.4, abs=0.03)
        assert events[0]["action"] == "clamp" and events[0]["reason"] == "max step"
        assert events[0]["joint"] == "m2_abd" and events[0]["servo_id"] == 5
        assert robot.timing.ticks == 40
    finally:
        robot.close()
    assert not any(bus.status()["torque"])
    assert events[-1]["action"] == "torque_off" and events[-1]["reason"] == "close"


def test_embodiment_switch_drives_the_slides_through_their_pinions(bus):
    robot, _ = connect(bus)
    try:
        assert robot.embodiment == "humanoid"
        state = robot.switch_embodiment("hand", duration=1.5)
        for _ in range(25):  # the slides' servos follow at their speed limit (52 mm/s)
            robot.command(np.array(SPEC.default_pose("hand")))
            state = robot.step()
        assert robot.embodiment == "hand" and state.embodiment == "hand"
        slides = state.position[[SPEC.index("m6_slide_ii"), SPEC.index("m6_slide_v")]]
        assert np.allclose(slides, 0.075, atol=3e-3)
    finally:
        robot.close()


def test_missing_and_wrong_servos_are_named_at_connect(bus):
    assert bus.command("silent 12").startswith("ok")
    assert bus.command("model 11 1220").startswith("ok")
    try:
        with pytest.raises(ConnectError) as err:
            DynamixelRobot(DynamixelConfig(port=bus.port))
    finally:
        bus.command("answer 12")
        bus.command("model 11 1030")
    assert str(err.value) == (
        f"{bus.port} at 1000000 baud: expected the spec's 27 servos (IDs 1..27); "
        "servo ID 11 (joint m3_flex1, XM430-W210-T): expected XM430-W210-T (model number 1030), "
        "found XC330-T288-T (1220); servo ID 12 (joint m3_twist, XC330-T288-T) does not answer"
    )


@pytest.mark.parametrize(
    ("fault", "reason", "servo_id"),
    [
        ("silent 14", "bus error", 14),  # a servo stops answering: the fast read loses everyone
        ("crc 1", "bus error", 1),
        ("latency 0.08", "bus error", 1),
        ("heat 13 60", "temperature", 13),  # 1.2 degC a period: caught before the 70 degC shutdown
    ],
)
def test_faults_end_in_torque_off_with_an_event(bus, fault, reason, servo_id):
    robot, events = connect(bus)
    try:
        for _ in range(3):
            robot.command(robot.read_state().position)
            robot.step()
        injected = time.perf_counter()
        bus.command(fault)
        stopped, stop = run_until_stop(robot, seconds=6.0)
    finally:
        bus.command("clear")
        bus.command(f"temperature {servo_id} 30")
        robot.close()
    off = [e for e in events if e["action"] == "torque_off" and e["reason"] != "close"]
    assert len(off) == 1 and off[0]["reason"] == reason
    if reason == "temperature":
        assert off[0]["servo_id"] == servo_id and off[0]["joint"] == SPEC.joints[servo_id - 1].name
        assert f"servo ID {servo_id} (joint {SPEC.joints[servo_id - 1].name})" in str(stop)
    else:
        held = [e for e in events if e["action"] == "hold"]
        assert held and held[0]["reason"] == "bus error"  # first the last command is held,
        assert held[0]["t"] - (injected - robot._t0) < SafetyLimits().watchdog_s  # within a watchdog period
        assert stopped - injected < 0.5  # then torque goes off
    torque = bus.status()["torque"]
    if fault.startswith("silent"):  # a servo that hears nothing holds its last command
        assert [i + 1 for i, on in enumerate(torque) if on] == [servo_id]
        bus.command(f"answer {servo_id}")
        DynamixelRobot(DynamixelConfig(port=bus.port)).close()
    assert not any(bus.status()["torque"])


def test_a_silent_servo_is_named_by_a_plain_sync_read(bus):
    robot, events = connect(bus, fast_read=False)
    try:
        bus.command("silent 14")
        _, stop = run_until_stop(robot)
    finally:
        bus.command("clear")
        robot.close()
    assert "servo ID 14 (joint m3_flex3)" in str(stop)
    assert [e["servo_id"] for e in events if e["action"] == "hold"][0] == 14


def test_watchdog_turns_torque_off_when_commands_stop(bus):
    robot, events = connect(bus)
    try:
        robot.command(HUMANOID)
        robot.step()
        last = time.perf_counter()
        time.sleep(SafetyLimits().watchdog_s + 0.1)
        assert not any(bus.status()["torque"])
        with pytest.raises(SafetyStop, match="torque off: torque_off: watchdog: no command for 0.2"):
            robot.step()
    finally:
        robot.close()
    (off,) = [e for e in events if e["action"] == "torque_off" and e["reason"] == "watchdog"]
    assert off["t"] - (last - robot._t0) < SafetyLimits().watchdog_s + 0.03


def test_ctrl_c_turns_torque_off(bus):
    robot, events = connect(bus)
    try:
        robot.command(HUMANOID)
        robot.step()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        time.sleep(0.05)
        assert not any(bus.status()["torque"])
    finally:
        robot.close()
    assert [e["reason"] for e in events if e["action"] == "torque_off"][0] == "interrupt"


@pytest.mark.slow
def test_hardware_error_shutdown_and_the_connect_error_after_it():
    with FakeBusProcess("hand_fixed") as bus:
        robot, events = connect(bus, safety=SafetyLimits(max_temperature_c=200.0))
        bus.command("heat 22 300")  # the servo's own 70 degC limit: it shuts down, Alert bit set
        try:
            _, stop = run_until_stop(robot)
        finally:
            robot.close()
        assert "hardware error at servo ID 22 (joint m5_abd)" in str(stop)
        assert bus.status()["hardware_error"][21] == 0x04
        with pytest.raises(ConnectError, match=r"servo ID 22 \(joint m5_abd, XC330-T288-T\) is in shutdown"):
            DynamixelRobot(DynamixelConfig(port=bus.port))


@pytest.mark.slow
def test_calibration_finds_the_mounting_and_the_robot_reads_the_pose_through_it(tmp_path):
    from envs.calibrate_cli import calibrate

    seed = 7
    truth = Mounting.assembled(seed)
    with FakeBusProcess("humanoid", 1_000_000, "--assembled", str(seed)) as bus:
        turned: list[int] = []

        def hand(prompt: str) -> str:  # the person at the robot
            if "positive direction" in prompt:
                servo_id = int(prompt.split("joint ")[1].split()[0])
                bus.command(f"nudge {servo_id} {0.005 if servo_id in (9, 26) else 0.1}")
                turned.append(servo_id)
            else:  # back to the pose
                for i in turned:
                    bus.command(f"nudge {i} {-0.005 if i in (9, 26) else -0.1}")
            return ""

        cal = calibrate(bus.port, signs=True, ask=hand, say=lambda _: None)
        assert [c.sign for c in cal.joints] == truth.sign.astype(int).tolist()
        assert np.abs(np.array([c.zero for c in cal.joints]) - truth.zero).max() <= 2
        path = cal.save(tmp_path / "calibration.json")
        assert Calibration.load(path) == cal
        # The nominal mounting misreads this robot; its calibration reads the pose it stands in.
        robot = DynamixelRobot(DynamixelConfig(port=bus.port, calibration=Calibration.load(path)))
        try:
            assert np.abs(robot.read_state().position - HUMANOID).max() < 2e-3
        finally:
            robot.close()


def test_calibration_file_errors_name_the_joint_and_field(tmp_path):
    path = Calibration.nominal().save(tmp_path / "c.json")
    text = path.read_text().replace('"sign": -1', '"sign": 0', 1)
    path.write_text(text)
    expected = r"joint 'm4_abd' \(servo ID 16\): field 'sign': expected 1 or -1, got 0"
    with pytest.raises(CalibrationError, match=expected):
        Calibration.load(path)
    with pytest.raises(CalibrationError, match=r"no such calibration file; write one with `handroid"):
        Calibration.load(tmp_path / "missing.json")


def test_units_round_trip_through_the_models():
    for model in dm.SERVO_MODELS.values():
        assert model.effort_from_raw(model.raw_from_effort(0.5)) == pytest.approx(0.5, rel=0.01)
    cal = Calibration.nominal()
    q = HUMANOID + 0.1
    assert np.abs(cal.position(cal.pulses(q)) - q).max() < 2 * np.pi / 4096
