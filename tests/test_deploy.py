"""``handroid run``: a shipped tracking policy on the Dynamixel backend against the bus emulator
(recorded, converted), the command sources, and the errors."""

from __future__ import annotations

import json
import os
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from envs.fake_bus_process import FakeBusProcess
from handroid_data.cli import main
from handroid_data.episode_reader import EpisodeReader
from policies.commands import CommandError, FileCommands, GamepadCommands, KeyboardCommands
from policies.deploy import DeployError, load_policy

SQUAT = "assets/policies/track_squat"
LOW, HIGH = np.array([-0.1, -0.1, -0.5]), np.array([0.3, 0.1, 0.5])


@pytest.mark.slow
def test_run_on_the_emulated_bus_is_recorded_and_converts(tmp_path, capsys):
    from handroid_data.convert import convert

    episode = tmp_path / "run.mcap"
    with FakeBusProcess("humanoid") as bus:
        code = main(
            ["run", "--policy", SQUAT, "--backend", "dynamixel", "--port", bus.port, "--seconds", "3"]
            + ["--record", str(episode)]
        )
        assert code == 0
        assert not any(bus.status()["torque"])  # the end of the run turned torque off
    out = capsys.readouterr().out
    rate = re.search(r"\(tracking\) on dynamixel: 150 ticks at ([\d.]+) Hz", out)
    assert rate and float(rate.group(1)) > 49.0 and ", 0 late by more than two periods" in out
    events = EpisodeReader(episode).events()
    kinds = [(e["kind"], e.get("reason")) for e in events]
    assert kinds[0] == ("start", None) and ("safety", "close") in kinds and kinds[-1][0] == "end"
    report = convert([episode], tmp_path / "dataset", fps=50, progress=False)
    assert report.written and report.episodes == 1


def _untrained_velocity_policy(out: Path) -> Path:
    """A velocity policy folder as `handroid train velocity` writes it, with untrained weights
    (the run's timing does not depend on them)."""
    import dataclasses

    import torch
    from rsl_rl.utils import resolve_class
    from tensordict import TensorDict

    from envs.velocity_task import VelocityConfig, actor_observation
    from policies.rl_training import PPOSettings, _write_policy

    task = VelocityConfig()
    obs = actor_observation(task, np.zeros((1, 3)), np.zeros((1, 27)), np.zeros((1, 27)), np.zeros((1, 9)),
                            np.zeros((1, 3)), np.array([[1.0, 0, 0, 0]]), np.zeros(1))  # fmt: skip
    ppo = PPOSettings()
    actor_class, cfg = resolve_class(ppo.runner_config()["actor"])
    dummy = TensorDict({"policy": torch.zeros(1, obs.shape[1])}, batch_size=[1])
    out.mkdir(parents=True)
    _write_policy(actor_class(dummy, {"actor": ["policy"]}, "actor", 9, **cfg), ppo, out)
    (out / "config.json").write_text(json.dumps({"task": dataclasses.asdict(task)}))
    return out


@pytest.mark.slow
def test_a_velocity_policy_runs_on_the_emulated_bus_from_a_command_file(tmp_path, capsys):
    folder = _untrained_velocity_policy(tmp_path / "velocity")
    commands = tmp_path / "commands.csv"
    commands.write_text("# t, vx, vy, yaw rate\n0,0.1,0,0\n1.0,0.2,0,0.3\n2.0,0,0,0\n")
    with FakeBusProcess("humanoid") as bus:
        code = main(["run", "--policy", str(folder), "--backend", "dynamixel", "--port", bus.port])
        assert code == 2
        assert "--commands: a velocity policy needs commands" in capsys.readouterr().err
        code = main(["run", "--policy", str(folder), "--backend", "dynamixel", "--port", bus.port]
                    + ["--commands", str(commands)])  # fmt: skip
        assert code == 0
    out = capsys.readouterr().out
    assert "(velocity) on dynamixel:" in out and "ended by end" in out and " 0 late" in out


def test_policy_errors_name_what_is_missing(tmp_path, capsys):
    assert main(["run", "--policy", str(tmp_path)]) == 2
    assert "not a policy folder: expected policy.pt and config.json" in capsys.readouterr().err
    assert main(["run", "--policy", SQUAT, "--commands", "keyboard"]) == 2
    assert "--commands: only for a velocity policy" in capsys.readouterr().err
    assert main(["run", "--policy", SQUAT, "--backend", "dynamixel"]) == 2
    assert "--port: expected the servo bus's serial device" in capsys.readouterr().err
    assert main(["run", "--policy", SQUAT, "--backend", "dynamixel", "--port", str(tmp_path / "tty")]) == 2
    assert "cannot open the serial port" in capsys.readouterr().err
    assert load_policy(SQUAT).kind == "tracking"
    with pytest.raises(DeployError, match="grasp policy runs in its simulated task"):
        from policies.deploy import run_policy

        loaded = load_policy("assets/policies/grasp_diffusion")
        run_policy(None, loaded)


def test_file_commands_hold_each_row_and_finish(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"commands": [[0, 0.1, 0, 0], [2.0, 0.5, 0, -1.0], [4.0, 0, 0, 0]]}))
    c = FileCommands(path, LOW, HIGH)
    assert c.poll(1.0).tolist() == [0.1, 0, 0] and not c.finished
    assert c.poll(3.0).tolist() == [0.3, 0, -0.5]  # clipped to the trained ranges
    assert c.poll(4.0).tolist() == [0, 0, 0] and c.finished
    bad = tmp_path / "c.csv"
    bad.write_text("0,0,0,0\n1,0.1,0,0\n0.5,0,0,0\n")
    with pytest.raises(CommandError, match=r"c\.csv: row 3: t must increase"):
        FileCommands(bad, LOW, HIGH)


def test_keyboard_and_gamepad_commands(tmp_path):
    r, w = os.pipe()
    with os.fdopen(r) as stream:
        keys = KeyboardCommands(LOW, HIGH, stream)
        os.write(w, b"wwwqa")
        assert np.allclose(keys.poll(0.0), [0.06, 0.02, 0.1])
        os.write(w, b" ")
        assert np.allclose(keys.poll(0.1), 0.0)
    os.close(w)
    fifo = tmp_path / "js0"
    os.mkfifo(fifo)
    pad = GamepadCommands(LOW, HIGH, fifo)
    writer = os.open(fifo, os.O_WRONLY)
    os.write(writer, struct.pack("IhBB", 0, -32767, 0x02, 1) + struct.pack("IhBB", 0, 32767, 0x02, 3))
    assert np.allclose(pad.poll(0.0), [0.3, 0.0, -0.5])  # stick forward: full vx; right: turn right
    os.close(writer)
    pad.close()
