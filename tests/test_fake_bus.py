"""The bus emulator's protocol, in process: packets in, status packets out, the firmware rules
and the faults (no pty, no timing)."""

from __future__ import annotations

import pytest

from envs import dxl_models as dm
from envs import dxl_protocol as p
from envs.fake_bus import FakeBus, FakeBusError
from handroid_data.spec import SPEC

IDS = [j.servo_id for j in SPEC.joints]
BC, INST = p.BROADCAST_ID, p.Instruction


@pytest.fixture(scope="module")
def bus() -> FakeBus:
    return FakeBus("hand_fixed")


def ask(bus: FakeBus, servo_id: int, instruction: int, params: bytes = b"") -> list[p.Packet]:
    out = bus.receive(p.encode(servo_id, instruction, params), now=0.0)
    return [p.decode(raw) for _, raw in out]


def test_ping_finds_every_spec_servo_with_its_model(bus):
    replies = ask(bus, p.BROADCAST_ID, p.Instruction.PING)
    assert [r.servo_id for r in replies] == [*IDS, dm.MAINBOARD_ID]
    assert int.from_bytes(replies[-1].params[:2], "little") == dm.MAINBOARD_MODEL_NUMBER
    for r, j in zip(replies[:-1], SPEC.joints, strict=True):
        assert int.from_bytes(r.params[:2], "little") == dm.servo_model(j.actuator).model_number
    assert ask(bus, 99, p.Instruction.PING) == []  # nobody there


def test_read_write_and_the_firmware_rules(bus):
    (r,) = ask(bus, 11, p.Instruction.READ, p.read_params(dm.MODEL_NUMBER, 2))
    assert int.from_bytes(r.params, "little") == 1030 and r.error == 0
    (r,) = ask(bus, 11, p.Instruction.WRITE, p.write_params(dm.TORQUE_ENABLE, b"\x01"))
    assert r.error == 0 and bus.by_id[11].torque_on
    (r,) = ask(bus, 11, p.Instruction.WRITE, p.write_params(dm.OPERATING_MODE, b"\x04"))
    assert r.error == p.StatusError.ACCESS  # EEPROM is locked while torque is on
    (r,) = ask(bus, 11, p.Instruction.WRITE, p.write_params(dm.GOAL_POSITION, (5000).to_bytes(4, "little")))
    assert r.error == p.StatusError.DATA_LIMIT  # outside 0..4095 in position mode
    (r,) = ask(bus, 11, p.Instruction.WRITE, p.write_params(dm.PRESENT_POSITION, bytes(4)))
    assert r.error == p.StatusError.ACCESS
    (r,) = ask(bus, 11, 0x55 - 1)  # no such instruction
    assert r.error == p.StatusError.INSTRUCTION
    ask(bus, 11, p.Instruction.WRITE, p.write_params(dm.TORQUE_ENABLE, b"\x00"))


def test_sync_read_and_sync_write(bus):
    data = {i: (2000 + i).to_bytes(4, "little") for i in (1, 2, 3)}
    assert ask(bus, BC, INST.SYNC_WRITE, p.sync_write_params(dm.PROFILE_VELOCITY, 4, data)) == []
    replies = ask(
        bus, p.BROADCAST_ID, p.Instruction.SYNC_READ, p.sync_read_params(dm.PROFILE_VELOCITY, 4, [3, 1])
    )
    assert [(r.servo_id, int.from_bytes(r.params, "little")) for r in replies] == [(3, 2003), (1, 2001)]


def test_fast_sync_read_is_one_packet_and_a_silent_servo_cuts_it(bus):
    params = p.sync_read_params(dm.PRESENT_TEMPERATURE, 1, IDS)
    (raw,) = [r for _, r in bus.receive(p.encode(BC, INST.FAST_SYNC_READ, params), 0.0)]
    assert len(raw) == 10 + 27 * 5 and p.crc16(raw[:-2]) == raw[-2] | raw[-1] << 8
    bus.command("silent 5")
    try:
        (raw,) = [r for _, r in bus.receive(p.encode(BC, INST.FAST_SYNC_READ, params), 0.0)]
        assert len(raw) == 8 + 4 * 5  # the four servos before ID 5, no final CRC
        replies = ask(bus, BC, INST.SYNC_READ, params)
        assert 5 not in [r.servo_id for r in replies] and len(replies) == 26
    finally:
        bus.command("answer 5")


def test_crc_fault_corrupts_status_packets(bus):
    bus.command("crc 1")
    try:
        ((_, raw),) = bus.receive(p.encode(1, p.Instruction.PING), 0.0)
        with pytest.raises(p.PacketError, match="packet CRC"):
            p.decode(raw)
    finally:
        bus.command("crc 0")


def test_timing_follows_the_baud_rate():
    bus = FakeBus("hand_fixed", baud=1_000_000)
    for s in bus.servos:
        s.table[dm.RETURN_DELAY_TIME] = 0
    params = p.sync_read_params(dm.PRESENT_CURRENT, 21, IDS)
    out = bus.receive(p.encode(p.BROADCAST_ID, p.Instruction.SYNC_READ, params), now=10.0)
    wire = (14 + 27 + 27 * 32) * 10 / 1e6
    assert out[-1][0] - 10.0 == pytest.approx(wire)


def test_overheating_shuts_the_servo_down_with_the_alert_bit():
    bus = FakeBus("hand_fixed")
    servo = bus.by_id[7]
    servo.set_present(2048, 0, 0, 90.0)
    assert servo.hardware_error & p.HardwareError.OVERHEATING and not servo.torque_on
    (r,) = ask(bus, 7, p.Instruction.PING)
    assert r.error & p.ALERT
    (r,) = ask(bus, 7, p.Instruction.WRITE, p.write_params(dm.TORQUE_ENABLE, b"\x01"))
    assert r.error == p.ALERT | p.StatusError.RESULT_FAIL
    ask(bus, 7, p.Instruction.REBOOT)
    assert servo.hardware_error == 0


def test_bus_watchdog_stops_the_servo_and_refuses_goals_until_cleared():
    bus = FakeBus("hand_fixed")
    s = bus.by_id[3]
    ask(bus, 3, p.Instruction.WRITE, p.write_params(dm.BUS_WATCHDOG, b"\x05"))  # 100 ms
    s.check_watchdog(0.05)
    assert not s.watchdog_fired
    s.check_watchdog(0.15)
    assert s.watchdog_fired and s.get(dm.BUS_WATCHDOG, 1) == 0xFF
    (r,) = ask(bus, 3, p.Instruction.WRITE, p.write_params(dm.GOAL_POSITION, (2048).to_bytes(4, "little")))
    assert r.error == p.StatusError.DATA_RANGE
    ask(bus, 3, p.Instruction.WRITE, p.write_params(dm.BUS_WATCHDOG, b"\x00"))
    assert not s.watchdog_fired


def test_console_errors_name_what_was_expected(bus):
    with pytest.raises(FakeBusError, match=r"servo IDs: \[99\] not on this bus \(IDs 1\.\.27, 200\)"):
        bus.command("silent 99")
    with pytest.raises(FakeBusError, match=r"^console: 'explode': expected one of silent IDS"):
        bus.command("explode")


def test_the_mainboard_reports_the_scene_imus(bus):
    import numpy as np

    (r,) = ask(bus, dm.MAINBOARD_ID, p.Instruction.READ, p.read_params(dm.IMU_BLOCKS["torso"], 40))
    values = np.frombuffer(r.params, dtype="<f4")
    imu = bus.physics.robot.read_state().imu["torso"]
    assert np.allclose(values[:4], imu.quat, atol=1e-6) and np.allclose(
        values[7:], imu.linear_acceleration, atol=1e-4
    )
    (r,) = ask(bus, dm.MAINBOARD_ID, p.Instruction.WRITE, p.write_params(128, b"\0"))
    assert r.error == p.StatusError.ACCESS
