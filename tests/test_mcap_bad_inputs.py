"""Each bad recording gets one RecordingError whose message says what and where."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import Writer
from test_mcap_common import METADATA

from handroid_data import topics as tp
from handroid_data.episode_reader import EpisodeReader
from handroid_data.errors import RecordingError
from handroid_data.ros2_codec import Ros2Codec
from handroid_data.spec import JOINT_NAMES

STRING_SCHEMA = tp.MessageSchema("std_msgs/msg/String", "ros2msg", "string data\n", "cdr")


def _write(
    path: Path,
    messages: list[tuple[str, int, Any]],
    metadata: bool = True,
    schemas: dict[str, tp.MessageSchema] | None = None,
) -> Path:
    """Write ``(topic, t_ns, message dict)`` with the raw mcap writer, bypassing all checks."""
    codec = Ros2Codec()
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        if metadata:
            w.add_metadata(tp.METADATA_NAME, METADATA.to_record())
        channels: dict[str, tuple[int, tp.MessageSchema]] = {}
        for topic, t_ns, msg in messages:
            if topic not in channels:
                schema = (schemas or {}).get(topic) or tp.schema_for_topic(topic)
                assert schema is not None
                sid = w.register_schema(schema.name, schema.encoding, schema.data)
                channels[topic] = (w.register_channel(topic, schema.message_encoding, sid), schema)
            cid, schema = channels[topic]
            data = msg if isinstance(msg, bytes) else codec.encoder(schema)(msg)
            w.add_message(cid, t_ns, data, t_ns)
        w.finish()
    return path


def _js(t_ns: int, names: tuple[str, ...] = JOINT_NAMES, value: float = 0.0) -> dict[str, Any]:
    z = np.full(len(names), value)
    return tp.joint_state_msg(t_ns, names, z, z, z)


def _cmd(t_ns: int) -> dict[str, Any]:
    return tp.joint_state_msg(t_ns, JOINT_NAMES, np.zeros(27), None, None)


def _event_with_payload(payload: str) -> dict[str, Any]:
    return {**tp.event_msg(0, "start", {}), "payload": payload}


def _good(t: int) -> list[tuple[str, int, Any]]:
    return [(tp.JOINT_STATES, t, _js(t)), (tp.JOINT_COMMANDS, t, _cmd(t))]


CASES: dict[str, tuple[Callable[[Path], Path], str]] = {
    "not mcap": (
        lambda p: (p.write_bytes(b"PK\x03\x04 a zip file, not a recording"), p)[1],
        r"not an MCAP file; expected the 8-byte magic b'\\x89MCAP0\\r\\n', found b'PK\\x03\\x04 a z'",
    ),
    "empty file": (lambda p: (p.write_bytes(b""), p)[1], r"not an MCAP file"),
    "no metadata": (
        lambda p: _write(p, _good(0), metadata=False),
        r"metadata record 'handroid' missing; found records \[\]",
    ),
    "foreign schema": (
        lambda p: _write(
            p,
            [(tp.JOINT_STATES, 0, {"data": "hi"}), (tp.JOINT_COMMANDS, 0, _cmd(0))],
            schemas={tp.JOINT_STATES: STRING_SCHEMA},
        ),
        r"/handroid/joint_states: foreign schema; expected sensor_msgs/msg/JointState \(ros2msg, cdr\), "
        r"found std_msgs/msg/String \(ros2msg, cdr\)",
    ),
    "missing required topic": (
        lambda p: _write(p, [(tp.JOINT_STATES, 0, _js(0))]),
        r"required topics \['/handroid/joint_commands'\] missing; found topics \['/handroid/joint_states'\]",
    ),
    "joint names": (
        lambda p: _write(
            p,
            [*_good(0), (tp.JOINT_STATES, 10, _js(10, JOINT_NAMES[::-1])), (tp.JOINT_COMMANDS, 10, _cmd(10))],
        ),
        r"/handroid/joint_states: message 1: joint names disagree with the spec; "
        r"expected 27 names \['m1_abd'",
    ),
    "too few joints": (
        lambda p: _write(
            p,
            [*_good(0), (tp.JOINT_STATES, 10, _js(10, JOINT_NAMES[:26])), (tp.JOINT_COMMANDS, 10, _cmd(10))],
        ),
        r"joint names disagree with the spec; expected 27 names .*, found 26 names",
    ),
    "nan": (
        lambda p: _write(
            p, [*_good(0), (tp.JOINT_STATES, 10, _js(10, value=np.nan)), (tp.JOINT_COMMANDS, 10, _cmd(10))]
        ),
        r"/handroid/joint_states: message 1 \(t = 10 ns\) position: expected finite values, found NaN/inf",
    ),
    "inf in a pose": (
        lambda p: _write(
            p,
            [
                *_good(0),
                (tp.EE_POSE, 5, tp.pose_msg(5, np.array([0, np.inf, 0]), np.array([1.0, 0, 0, 0]), "base")),
            ],
        ),
        r"/ee/pose: message 0 \(t = 5 ns\) position: expected finite values, found NaN/inf",
    ),
    "time goes back": (
        lambda p: _write(p, [*_good(20), (tp.JOINT_STATES, 10, _js(10)), (tp.JOINT_COMMANDS, 30, _cmd(30))]),
        r"/handroid/joint_states: non-monotonic time; expected log times increasing, "
        r"found 10 ns after 20 ns at message 1",
    ),
    "undecodable event": (
        lambda p: _write(p, [*_good(0), (tp.EVENTS, 0, _event_with_payload("{not json"))]),
        r"/episode/events: message 0 cannot be decoded \(JSONDecodeError",
    ),
    "event payload not an object": (
        lambda p: _write(p, [*_good(0), (tp.EVENTS, 0, _event_with_payload("[1]"))]),
        r"/episode/events: message 0 cannot be decoded \(ValueError: payload: expected a JSON object",
    ),
    "undecodable format-1 event": (
        lambda p: _write(p, [*_good(0), (tp.EVENTS, 0, b"{not json")], True, {tp.EVENTS: tp.EVENT_SCHEMA_V1}),
        r"/episode/events: message 0 cannot be decoded \(JSONDecodeError",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_recording_raises_a_clear_recording_error(tmp_path: Path, case: str) -> None:
    make, message = CASES[case]
    path = make(tmp_path / "bad.mcap")
    with pytest.raises(RecordingError) as e:
        EpisodeReader(path)
    assert str(e.value).startswith(f"{path}: ")
    assert re.search(message, str(e.value)), str(e.value)


def test_the_same_writer_without_defects_reads_fine(tmp_path: Path) -> None:
    r = EpisodeReader(_write(tmp_path / "good.mcap", [*_good(0), *_good(10)]))
    assert r.topics == {tp.JOINT_COMMANDS: 2, tp.JOINT_STATES: 2}
    assert r.metadata["source"] == "synthetic" and r.complete and r.loss.nothing_lost


def test_missing_file_and_unknown_topic_accessor(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="cannot read the file"):
        EpisodeReader(tmp_path / "nope.mcap")
    r = EpisodeReader(_write(tmp_path / "good.mcap", _good(0)))
    with pytest.raises(
        RecordingError,
        match=r"topic '/object/points' not in the recording; found \['/handroid/joint_commands'",
    ):
        r.points()
