"""Recordings of other programs: bags written the way rosbag2 writes them (no ``handroid`` record,
``/joint_states`` in another joint order, a ``rosbag2`` record) convert, inspect and replay with
``--topic-map`` and ``--embodiment``; without the flag the error names it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rosbag2_bag import T0_NS, command_signal, joint_signal, write_bag

from handroid_data.cli import main
from handroid_data.convert import read_sidecar
from handroid_data.spec import JOINT_NAMES, SPEC

GOAL_FLAGS = ["--topic-map", "/handroid/joint_states=/joint_states", "--embodiment", "hand"]


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bag(tmp_path_factory.mktemp("bag") / "lab_robot.mcap").path


def test_the_bag_is_what_rosbag2_readers_expect(bag: Path) -> None:
    """The fixture is realistic: rosbags (the pure-Python rosbag2 reader) opens it."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
        conn = next(c for c in reader.connections if c.topic == "/joint_states")
        _, _, raw = next(reader.messages(connections=[conn]))
        msg = reader.deserialize(raw, conn.msgtype)
    assert topics == {"/joint_states": 400, "/handroid/joint_commands": 400}
    assert list(msg.name) == list(reversed(JOINT_NAMES))


@pytest.mark.slow  # lerobot's writer: 7 s with its import
def test_converts_with_one_topic_map_and_the_embodiment(
    bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The issue's goal: resampled joints equal the recorded signal within 1 mrad."""
    root = tmp_path / "ds"
    assert main(["convert", str(bag), "--out", str(root), "--no-progress", *GOAL_FLAGS]) == 0
    out, err = capsys.readouterr()
    summary = out.strip().splitlines()[-1]
    assert summary.startswith("converted 1 episodes, 120 frames, skipped 0")
    assert (
        "1 without a 'handroid' record, read with embodiment 'hand' (given), task 'unspecified' "
        "(default), object none (default), source 'unknown' (default)"
    ) in summary
    assert "warning:" in err and "no 'handroid' metadata record (written by 'libmcap 1.4.1')" in err

    from handroid_data.window_loader import WindowDataset

    a = WindowDataset(root, n_obs=1, horizon=1).arrays
    start = read_sidecar(root)[0]["start_log_time_ns"]
    t = (start - T0_NS) / 1e9 + np.arange(120) / 30
    state_error = np.abs(a["observation.state"] - joint_signal(t)).max()
    action_error = np.abs(a["action"] - command_signal(t)).max()
    print(f"resampled joints vs the recorded signal: max error {state_error * 1e3:.4f} mrad")
    assert state_error < 1e-3 and action_error < 1e-3
    assert np.abs(a["observation.state"][:, 0] - joint_signal(t)[:, -1]).max() > 0.1  # order matters
    row = read_sidecar(root)[0]
    assert (row["embodiment"], row["source"], row["task"], row["object"], row["success"]) == (
        "hand",
        "unknown",
        "unspecified",
        None,
        None,
    )


def test_without_the_embodiment_the_error_names_the_flag(
    bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "ds"
    flags = GOAL_FLAGS[:2]
    assert main(["convert", str(bag), "--out", str(root), "--no-progress", *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"handroid convert: error: {bag}: no 'handroid' metadata record")
    assert "pass --embodiment hand|humanoid" in err
    assert not root.exists() and not list(tmp_path.glob(".ds.partial-*"))
    assert main(["viz", str(bag), "--save", str(tmp_path / "v.rrd"), *flags]) == 2
    assert "pass --embodiment hand|humanoid" in capsys.readouterr().err
    assert not (tmp_path / "v.rrd").exists()
    assert main(["mcap", "info", str(bag), *flags]) == 0
    assert "episode check: " + f"{bag}: no 'handroid' metadata record" in capsys.readouterr().out


def test_without_the_topic_map_the_reason_names_the_topic(
    bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "ds"
    assert main(["convert", str(bag), "--out", str(root), "--no-progress", "--embodiment", "hand"]) == 1
    err = capsys.readouterr().err
    assert "required topics ['/handroid/joint_states'] missing" in err
    assert "topic map entry '/handroid/joint_states=RECORDED'" in err
    assert not root.exists()


def test_mcap_info_reads_the_rosbag2_record(bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mcap", "info", str(bag), "--json", *GOAL_FLAGS]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["episode_check"] == "ok" and info["profile"] == "ros2"
    assert info["rosbag2"].startswith(f"ROS jazzy; start {(T0_NS + 0.0) / 1e9:.0f}")
    assert "duration 3.99" in info["rosbag2"] and "800 messages" in info["rosbag2"]
    assert "/joint_states (sensor_msgs/msg/JointState, 400)" in info["rosbag2"]
    assert any("no 'handroid' metadata record" in w for w in info["warnings"])


def test_viz_replays_the_bag(bag: Path, tmp_path: Path) -> None:
    from test_viz_common import Rrd

    out = tmp_path / "bag.rrd"
    assert main(["viz", str(bag), "--save", str(out), *GOAL_FLAGS]) == 0
    rrd = Rrd.read(out)
    t, measured = rrd.column("/joints/II/m2_flex1/measured", "Scalars:scalars")
    assert len(t) == 400
    k = SPEC.index("m2_flex1")
    np.testing.assert_allclose(np.ravel(measured)[:5], joint_signal(np.arange(5) * 0.01)[:, k], atol=0.01)


def test_a_hand_only_bag_with_a_yaml_topic_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A driver that publishes the hand's 20 active joints, shuffled, on a /joint_states shared
    with the arm's joints; commands on /joint_command; the map in a YAML file."""
    hand = SPEC.embodiment("hand").active
    shuffled = tuple(np.random.default_rng(1).permutation(hand))
    path = write_bag(
        tmp_path / "hand.mcap",
        seconds=1.0,
        command_topic="/joint_command",
        state_names=shuffled,
        command_names=hand,
        extra_state_names=tuple(f"fr3_joint{i}" for i in range(1, 8)),
        compression="zstd",
    ).path
    topic_map = tmp_path / "map.yaml"
    topic_map.write_text("/handroid/joint_states: /joint_states\n/handroid/joint_commands: /joint_command\n")
    from handroid_data.episode_reader import EpisodeReader
    from handroid_data.metadata_defaults import MetadataDefaults
    from handroid_data.topic_map import TopicMap

    r = EpisodeReader(path, topic_map=TopicMap.parse([str(topic_map)]), defaults=MetadataDefaults("hand"))
    t, q, v, _ = r.joint_states()
    held = [SPEC.index(n) for n in SPEC.embodiment("hand").held]
    active = [SPEC.index(n) for n in hand]
    np.testing.assert_allclose(q[:, active], joint_signal((t - T0_NS) / 1e9)[:, active], atol=1e-12)
    assert (q[:, held] == np.array(SPEC.default_pose("hand"))[held]).all()
    assert np.isnan(v[:, held]).all() and np.isfinite(v[:, active]).all()
    missing = [w for w in r.warnings if "missing" in w]
    assert len(missing) == 2 and all(f"7 missing {list(SPEC.embodiment('hand').held)}" in w for w in missing)
    assert any("ignored 7 joints not among the 27 expected: ['fr3_joint1'" in w for w in r.warnings)
    root = tmp_path / "ds"
    args = ["convert", str(path), "--out", str(root), "--no-progress", "--topic-map", str(topic_map)]
    assert main([*args, "--embodiment", "hand", "--task", "grasp the can", "--source", "avp"]) == 0
    assert "task 'grasp the can' (given)" in capsys.readouterr().out
    assert read_sidecar(root)[0]["source"] == "avp"
