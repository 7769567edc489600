"""The teleop recorder end to end: replay of a real hand motion, a fake Vision Pro, bad input."""

import time
from pathlib import Path

import numpy as np
import pytest

from envs.sim_robot import SimRobot
from handroid_data.episode_reader import EpisodeReader
from handroid_data.episode_writer import EpisodeMetadata, EpisodeWriter
from handroid_data.spec import SPEC
from recorders.avp_protocol import FakeVisionPro, hand_from_message, make_update
from recorders.avp_source import AvpSource
from recorders.human_hand import HandPose, hand_keypoints
from recorders.operator_frame import SourceError
from recorders.operator_sources import open_source
from recorders.replay_source import ReplaySource
from recorders.retargeting import Retargeter
from recorders.synthetic_source import PALM_DOWN
from recorders.teleop import TeleopLoop
from recorders.wrist_mapping import WristMapper

HUMAN_HAND = Path(__file__).resolve().parents[2] / "shared" / "data" / "human_hand" / "human_joint_right.npy"
TICK_TOPICS = [
    "/handroid/joint_states",
    "/handroid/joint_commands",
    "/arm/joint_states",
    "/arm/joint_commands",
    "/ee/pose",
    "/ee/target",
    "/imu/torso",
]


def _record(tmp_path, source, seconds=None, realtime=False, scene="hand_on_arm", rate=30.0):
    robot = SimRobot(scene, control_hz=rate)
    path = tmp_path / "episode.mcap"
    meta = EpisodeMetadata(embodiment="hand", task="test", object=None, source="replay", seed=0)
    with EpisodeWriter(path, meta) as writer:
        loop = TeleopLoop(source, robot, Retargeter(), WristMapper(), writer, rate_hz=rate, realtime=realtime)
        stats = loop.run(seconds, task="test")
    return EpisodeReader(path), stats


@pytest.mark.skipif(not HUMAN_HAND.exists(), reason=f"shared recorded hand motion not found at {HUMAN_HAND}")
def test_replay_of_the_recorded_hand_motion_end_to_end(tmp_path):
    source = ReplaySource(HUMAN_HAND)
    reader, stats = _record(tmp_path, source)
    assert stats.ticks >= len(source) and stats.held_ticks == 0
    t_ns, position, velocity, _ = reader.joint_states()
    rate = (len(t_ns) - 1) * 1e9 / (t_ns[-1] - t_ns[0])
    assert abs(rate - 30.0) < 0.01
    assert np.max(np.abs(np.diff(t_ns) - 1e9 / 30.0)) <= 2e6  # jitter within one physics step
    assert np.all(np.isfinite(position)) and np.all(np.isfinite(velocity))
    lower = np.array([j.lower for j in SPEC.joints])
    upper = np.array([j.upper for j in SPEC.joints])
    assert np.all(position >= lower - 0.05) and np.all(position <= upper + 0.05)
    c_ns, commands = reader.joint_commands()[:2]
    assert len(c_ns) == len(t_ns) and np.all(np.isfinite(commands))
    for topic in TICK_TOPICS:
        assert topic in reader.topics, topic
    op_ns, keypoints, wrist, valid = reader.operator_hand()
    assert len(op_ns) == len(source) and valid.all()
    np.testing.assert_allclose(keypoints[10], np.load(HUMAN_HAND)[10], atol=1e-6)
    kinds = [e["kind"] for e in reader.events()]
    assert kinds[0] == "start" and kinds[-1] == "end" and "engage" in kinds
    limits = np.array([j.drive.velocity_limit for j in SPEC.joints])
    assert np.all(np.abs(np.diff(commands, axis=0)) <= limits / 30.0 + 1e-9)  # the servos can follow
    end = reader.events()[-1]
    for group in ("fingers", "finger_pairs", "thumb", "pinch"):
        assert 0.0 <= end[f"residual_mm_{group}"] < 60.0, end  # robot-scale mm, per group
    assert end["pinch_ticks"] > 20 and end["speed_limited_ticks"] == stats.speed_limited_ticks
    assert "residual (robot scale, mean) fingers" in stats.line() and "pinches" in stats.line()


def test_still_noisy_open_hand_replayed_through_the_teleop_loop(tmp_path):
    """Issue 20's first report: an open hand held still with 1.5 mm keypoint noise, replayed to
    the simulated hand on the arm, moved the index flexion by 0.3-1.4 rad per tick (p95)."""
    rng = np.random.default_rng(0)
    open_hand = hand_keypoints(HandPose(closure=(0.0,) * 5, spread=0.3))
    path = tmp_path / "still.npz"
    np.savez(path, keypoints=open_hand + rng.normal(0.0, 0.0015, (60, 21, 3)))
    reader, stats = _record(tmp_path, ReplaySource(path))
    _, commands = reader.joint_commands()[:2]
    active = [SPEC.index(n) for n in SPEC.embodiment("hand").active]
    change = np.abs(np.diff(commands[30:, active], axis=0))  # the second second
    assert np.percentile(change, 95, axis=0).max() <= 0.02, np.percentile(change, 95, axis=0)


def _avp_frame(t: float):
    closure = 0.5 - 0.5 * np.cos(2 * np.pi * t / 2.0)
    wrist = np.eye(4)
    wrist[:3, :3] = PALM_DOWN
    wrist[:3, 3] = [0.02 * np.sin(t), 0.0, 0.0]
    return make_update(hand_keypoints(HandPose(closure=(closure,) * 5)), wrist)


def test_avp_message_round_trip():
    keypoints = hand_keypoints(HandPose(closure=(0.3,) * 5))
    wrist = np.eye(4)
    wrist[:3, 3] = [0.1, -0.2, 0.3]
    kp, w, valid = hand_from_message(make_update(keypoints, wrist).right_hand)
    np.testing.assert_allclose(kp, keypoints, atol=1e-6)
    np.testing.assert_allclose(w, wrist, atol=1e-6)
    assert valid
    assert not hand_from_message(make_update(keypoints, wrist).left_hand)[2]  # untracked hand


def test_fake_vision_pro_with_a_dropped_connection(tmp_path):
    with FakeVisionPro(_avp_frame, rate=60.0, drop_after=1.0) as server:
        source = AvpSource("127.0.0.1", server.port, retry_s=0.5)
        with source:
            reader, stats = _record(tmp_path, source, seconds=2.5, realtime=True)
        assert server.streams_started >= 2  # the client reconnected after the drop
    assert source.disconnects >= 1
    assert stats.tracking_losses >= 1 and stats.held_ticks >= 5  # held the command while away
    kinds = [e["kind"] for e in reader.events()]
    assert "tracking_lost" in kinds and "tracking_resumed" in kinds
    lost = next(e for e in reader.events() if e["kind"] == "tracking_lost")
    assert lost["reason"] in ("source disconnected",) or lost["reason"].startswith("stale frame")
    t_ns, commands = reader.joint_commands()[:2]
    lost_t = lost["t_ns"]
    resumed_t = next(e["t_ns"] for e in reader.events() if e["kind"] == "tracking_resumed")
    held = commands[(t_ns >= lost_t) & (t_ns < resumed_t)]
    assert len(held) >= 2 and np.allclose(held, held[0])  # the last command was held
    assert len(reader.operator_hand()[0]) > 30  # frames kept arriving before and after the drop


def test_unreachable_host_is_a_clear_error():
    source = AvpSource("127.0.0.1", 9, connect_timeout=0.5)  # port 9 (discard): nothing speaks gRPC
    start = time.monotonic()
    with pytest.raises(SourceError, match=r"^avp:127.0.0.1:9: no hand-tracking stream within 0.5 s"):
        source.start()
    assert time.monotonic() - start < 3.0


def test_bad_keypoint_files(tmp_path):
    wrong = tmp_path / "wrong.npy"
    np.save(wrong, np.zeros((10, 20, 3)))
    with pytest.raises(
        SourceError, match=r"wrong.npy: keypoints: expected shape \(T, 21, 3\) with T > 0, got \(10, 20, 3\)"
    ):
        ReplaySource(wrong)
    no_field = tmp_path / "nofield.npz"
    np.savez(no_field, points=np.zeros((3, 21, 3)))
    with pytest.raises(SourceError, match="nofield.npz: missing field 'keypoints'"):
        ReplaySource(no_field)
    bad_t = tmp_path / "bad_t.npz"
    np.savez(bad_t, keypoints=np.zeros((3, 21, 3)), t=np.array([0.0, 0.2, 0.1]))
    with pytest.raises(SourceError, match="bad_t.npz: t: expected finite, strictly increasing seconds"):
        ReplaySource(bad_t)
    with pytest.raises(SourceError, match="missing.npy: no such file"):
        open_source(f"replay:{tmp_path / 'missing.npy'}")
    with pytest.raises(SourceError, match="expected avp:HOST"):
        open_source("kinect:foo")


def test_nan_keypoints_are_held_not_crashed(tmp_path):
    keypoints = np.stack([hand_keypoints(HandPose(closure=(c,) * 5)) for c in np.linspace(0, 1, 60)])
    keypoints[20:30] = np.nan  # a tracking dropout
    path = tmp_path / "dropout.npz"
    np.savez(path, keypoints=keypoints)
    reader, stats = _record(tmp_path, ReplaySource(path))
    assert stats.held_ticks == 10 and stats.tracking_losses == 1
    _, commands = reader.joint_commands()[:2]
    assert np.all(np.isfinite(commands))
    assert np.allclose(commands[20:30], commands[19])
    assert not reader.operator_hand()[3][20]  # logged as received: invalid


def test_wrist_mapping_applies_relative_motion_in_the_base_frame():
    mapper = WristMapper()
    arm_q = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
    w0 = np.eye(4)
    w0[:3, 3] = [1.0, 2.0, 3.0]  # the operator's world origin is arbitrary
    mapper.engage(w0, arm_q)
    e_pos, e_quat = mapper.ik.flange_pose(arm_q)
    moved = w0.copy()
    moved[:3, 3] += [0.05, -0.02, 0.03]
    pos, quat = mapper.target(moved)
    np.testing.assert_allclose(pos, e_pos + [0.05, -0.02, 0.03], atol=1e-9)
    np.testing.assert_allclose(np.abs(quat @ e_quat), 1.0, atol=1e-9)
    far = w0.copy()
    far[:3, 3] += [5.0, 0.0, -5.0]
    assert np.allclose(mapper.target(far)[0][[0, 2]], [0.75, 0.08])  # clipped to the workspace
    result, _, _ = mapper.solve(moved)
    assert result.position_error < 0.005


def test_record_teleop_cli_synthetic_fast(tmp_path, capsys):
    from handroid_data.cli import main

    assert (
        main(
            ["record", "teleop", "--source", "synthetic", "--fast", "--seconds", "2", "--out", str(tmp_path)]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "60 ticks" in out and "late" in out and "retargeting" in out and "residual" in out
    (path,) = tmp_path.glob("*.mcap")
    reader = EpisodeReader(path)
    assert reader.complete and reader.metadata["source"] == "synthetic"


def test_ctrl_c_ends_the_episode_with_a_complete_file(tmp_path):
    import signal
    import subprocess
    import sys

    cmd = [
        sys.executable,
        "-m",
        "handroid_data.cli",
        "record",
        "teleop",
        "--source",
        "synthetic:still",
        "--seconds",
        "60",
        "--out",
        str(tmp_path),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not list(tmp_path.glob("*.part")) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "interrupted" in out
    (path,) = tmp_path.glob("*.mcap")
    assert not list(tmp_path.glob("*.part"))
    reader = EpisodeReader(path)
    assert reader.complete
    end = reader.events()[-1]
    assert end["kind"] == "end" and end["interrupted"] is True and end["ticks"] > 10
