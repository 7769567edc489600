"""The LeRobot robot plugin: lerobot's own ``lerobot-record`` and ``lerobot-replay`` drive Handroid
through the bus emulator (the plugin found by lerobot's third-party discovery), and the robot's
interface in process."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from envs.fake_bus_process import FakeBusProcess
from handroid_data.spec import JOINT_NAMES

SCRIPTS = Path(sys.executable).parent
SQUAT = "assets/keyframes/squat.json"


def _lerobot(script: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [str(SCRIPTS / script), *args], capture_output=True, text=True, env=env, timeout=240
    )


@pytest.mark.slow
def test_lerobot_record_and_replay_drive_the_robot_through_the_emulator(tmp_path):
    from lerobot.datasets import LeRobotDataset

    root = tmp_path / "dataset"
    with FakeBusProcess("humanoid") as bus:
        robot = ["--robot.type=handroid", f"--robot.port={bus.port}", "--robot.fps=30"]
        done = _lerobot(
            "lerobot-record",
            *robot,
            "--teleop.type=handroid_keyframes",
            f"--teleop.file={SQUAT}",
            "--dataset.repo_id=local/handroid_squat",
            f"--dataset.root={root}",
            "--dataset.num_episodes=1",
            "--dataset.episode_time_s=2",
            "--dataset.reset_time_s=0",
            "--dataset.fps=30",
            "--dataset.push_to_hub=false",
            "--dataset.video=false",
            "--dataset.single_task=squat",
            "--display_data=false",
            "--play_sounds=false",
        )
        assert done.returncode == 0, done.stderr[-2000:]
        assert not any(bus.status()["torque"])  # disconnect turned torque off
        dataset = LeRobotDataset("local/handroid_squat", root=root)
        assert dataset.meta.robot_type == "handroid" and 50 <= dataset.num_frames <= 61  # 2 s at 30 fps
        assert dataset.meta.features["observation.state"]["names"] == [f"{n}.pos" for n in JOINT_NAMES]
        before = bus.status()["instructions"]
        done = _lerobot(
            "lerobot-replay",
            *robot,
            "--dataset.repo_id=local/handroid_squat",
            f"--dataset.root={root}",
            "--dataset.episode=0",
            "--play_sounds=false",
        )
        assert done.returncode == 0, done.stderr[-2000:]
        assert bus.status()["instructions"] - before >= 2 * dataset.num_frames  # a write and a read per frame


def test_the_robot_interface_in_process():
    from lerobot_robot_handroid import Handroid, HandroidConfig

    with FakeBusProcess("hand_fixed") as bus:
        robot = Handroid(HandroidConfig(port=bus.port, fps=50))
        assert set(robot.action_features) == {f"{n}.pos" for n in JOINT_NAMES} and robot.is_calibrated
        robot.connect()
        try:
            obs = robot.get_observation()
            assert obs["m6_slide_ii.pos"] == pytest.approx(0.075, abs=1e-3)  # the hand embodiment
            sent = robot.send_action({"m2_flex1.pos": 2.5})  # past the limit (2.2) and the step
            assert 0 < sent["m2_flex1.pos"] - obs["m2_flex1.pos"] <= 0.131
            with pytest.raises(ValueError, match=r"action keys \['elbow'\]: expected '<joint>.pos'"):
                robot.send_action({"elbow": 1.0})
        finally:
            robot.disconnect()
        assert not robot.is_connected and not any(bus.status()["torque"])
    assert np.isfinite(list(sent.values())).all()
