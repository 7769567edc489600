"""Recordings made through the Dynamixel backend against the bus emulator: a teleop episode,
episodes cut short by injected faults (overheating, a servo off the bus, corrupted answers:
torque off, the safety events and the end that names the stop), and a keyframe playback; each
converts to a LeRobot dataset."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from envs.fake_bus_process import FakeBusProcess
from handroid_data.cli import main
from handroid_data.convert import convert
from handroid_data.episode_reader import EpisodeReader

pytestmark = pytest.mark.slow


def _teleop(bus: FakeBusProcess, out, seconds: float = 2.0) -> int:
    return main(
        ["record", "teleop", "--source", "synthetic", "--backend", "dynamixel", "--port", bus.port]
        + ["--scene", "hand_fixed", "--seconds", str(seconds), "--rate", "30", "--out", str(out)]
    )


def _inject_once_recording(bus: FakeBusProcess, out: Path, fault: str) -> threading.Thread:
    """Send ``fault`` to the emulator half a second after the episode's ``.mcap.part`` appears in
    ``out``: the recorder connects to the bus before it opens the file, so the fault lands in the
    recording however long the start takes on a loaded machine (a fixed delay did not, in CI)."""

    def inject() -> None:
        deadline = time.monotonic() + 30.0
        while not any(out.glob("*.mcap.part")) and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.5)
        bus.command(fault)

    thread = threading.Thread(target=inject, daemon=True)
    thread.start()
    return thread


def test_teleop_through_the_emulator_records_converts_and_survives_a_fault(tmp_path, capsys):
    with FakeBusProcess("hand_fixed") as bus:
        assert _teleop(bus, tmp_path / "ok") == 0
        assert "60 ticks" in capsys.readouterr().out
        assert not any(bus.status()["torque"])
        # 67 degC: past the recorder's 65 degC limit, short of the firmware's own 70 degC shutdown
        # (heating at a rate overshot it on a loaded machine before the test could clear it)
        heat = _inject_once_recording(bus, tmp_path / "fault", "temperature 7 67")
        assert _teleop(bus, tmp_path / "fault", seconds=6.0) == 2
        heat.join()
        bus.command("temperature 7 30")
        for fault in ("silent 20", "crc 1"):  # the bus errors: held, then torque off
            out = tmp_path / fault.replace(" ", "_")
            timer = _inject_once_recording(bus, out, fault)
            assert _teleop(bus, out, seconds=6.0) == 2
            timer.join()
            bus.command("clear")
            bus.command("answer 20")
    err = capsys.readouterr().err
    assert "torque off: torque_off: temperature at servo ID 7 (joint m2_flex2)" in err
    (cut,) = sorted((tmp_path / "fault").glob("*.mcap"))
    events = EpisodeReader(cut).events()
    safety = [e for e in events if e["kind"] == "safety" and e["action"] == "torque_off"]
    assert safety[0]["reason"] == "temperature" and safety[0]["servo_id"] == 7
    assert events[-1]["kind"] == "end" and "temperature" in events[-1]["safety_stop"]
    for fault in ("silent_20", "crc_1"):
        (episode,) = sorted((tmp_path / fault).glob("*.mcap"))
        events = EpisodeReader(episode).events()
        actions = [e["action"] for e in events if e["kind"] == "safety"]
        assert actions.index("hold") < actions.index("torque_off")
        assert events[-1]["kind"] == "end" and "bus error" in events[-1]["safety_stop"]
    episodes = sorted(tmp_path.glob("*/*.mcap"))
    report = convert(episodes, tmp_path / "dataset", fps=30, progress=False)
    assert report.written and report.episodes == 4 and not report.skipped


def test_keyframe_playback_through_the_emulator_converts(tmp_path, capsys):
    with FakeBusProcess("humanoid") as bus:
        code = main(
            ["keyframe", "play", "assets/keyframes/squat.json", "--backend", "dynamixel", "--port", bus.port]
            + ["--lead-in", "0.5", "--hold", "0.5", "--out", str(tmp_path / "eps")]
        )
        assert code == 0
    assert "recorded" in capsys.readouterr().out
    (episode,) = sorted((tmp_path / "eps").glob("*.mcap"))
    kinds = [e["kind"] for e in EpisodeReader(episode).events()]
    assert kinds[0] == "start" and "end" in kinds and kinds[-1] == "safety"  # torque off at close
    report = convert([episode], tmp_path / "dataset", progress=False)
    assert report.written and report.episodes == 1
