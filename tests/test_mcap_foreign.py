"""The pieces that read recordings of other programs, each with its errors: the topic map, joints
taken by name, the metadata defaults, and what a file with a ``handroid`` record keeps."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from rosbag2_bag import write_bag
from test_mcap_common import METADATA

from handroid_data import topics as tp
from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.episode_reader import EpisodeReader
from handroid_data.episode_writer import EpisodeWriter
from handroid_data.errors import HandroidError, RecordingError
from handroid_data.joint_order import joints_by_name
from handroid_data.metadata_defaults import MetadataDefaults, MissingMetadataError
from handroid_data.rosbag2_metadata import parse_rosbag2_record
from handroid_data.spec import JOINT_NAMES, SPEC
from handroid_data.topic_map import TopicMap, TopicMapError

HAND = MetadataDefaults(embodiment="hand")


def _row(names: list[str], values: list[float] | None = None, velocity: bool = True) -> dict:
    p = np.asarray(values if values is not None else np.arange(len(names)), float)
    return {"name": names, "position": p, "velocity": p if velocity else np.zeros(0), "effort": p}


def test_joints_are_taken_by_name() -> None:
    target = ("a", "b", "c")
    rows = [
        _row(["c", "a", "x"], [3.0, 1.0, 9.0]),
        _row(["y"], [5.0]),
        _row(["a", "c", "x"], [1.5, 3.5, 9.0]),
    ]
    fields, keep, notes = joints_by_name(rows, target, np.array([0.0, -1.0, 0.0]), "f: /js")
    assert keep.tolist() == [True, False, True]
    assert fields["position"].tolist() == [[1.0, -1.0, 3.0], [1.5, -1.0, 3.5]]
    assert np.isnan(fields["velocity"][:, 1]).all()
    assert notes == [
        "f: /js: 2 of the 3 joints recorded; 1 missing ['b'], set to the default pose "
        "(velocity and effort NaN)",
        "f: /js: ignored 1 joints not among the 3 expected: ['x']",
        "f: /js: 1 of 3 messages carry none of these joints; skipped",
    ]


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        ([_row(["a", "a"])], "f: /js: message 0: joint names repeat ['a']; expected each once"),
        (
            [_row(["a", "b"]), _row(["a"])],
            "f: /js: message 1 carries joints ['a']; expected the same joints in every message, "
            "as message 0 (['a', 'b'])",
        ),
        (
            [_row(["x"])],
            "f: /js: no message carries any of the expected joints ['a', 'b']...; found names ['x']",
        ),
        (
            [{**_row(["a", "b"]), "velocity": np.zeros(1)}],
            "f: /js: message 0 velocity: expected 2 or 0 values (one per name), found 1",
        ),
    ],
)
def test_joints_by_name_errors(rows: list[dict], message: str) -> None:
    with pytest.raises(RecordingError) as e:
        joints_by_name(rows, ("a", "b"), np.zeros(2), "f: /js")
    assert str(e.value) == message


def test_arm_joints_have_no_default() -> None:
    with pytest.raises(RecordingError, match=r"f: /arm: joints \['fr3_joint7'\] missing; expected all of"):
        joints_by_name([_row(list(ARM_JOINT_NAMES[:6]))], ARM_JOINT_NAMES, None, "f: /arm")


def test_topic_map_parsing_and_errors(tmp_path: Path) -> None:
    good = tmp_path / "map.yaml"
    good.write_text("/handroid/joint_states: /joint_states\n")
    m = TopicMap.parse([str(good), "/handroid/joint_commands = /cmd"])
    assert dict(m.entries) == {"/handroid/joint_states": "/joint_states", "/handroid/joint_commands": "/cmd"}
    with pytest.raises(
        TopicMapError, match=r"topic map /joint_states=/x: expected a canonical topic on the left"
    ):
        TopicMap.parse(["/joint_states=/x"])
    with pytest.raises(TopicMapError, match=r"expected a recorded topic name on the right, got ''"):
        TopicMap.parse(["/handroid/joint_states="])
    with pytest.raises(
        TopicMapError, match=r"nope.yaml: topic map: expected CANONICAL=RECORDED or a YAML file"
    ):
        TopicMap.parse([str(tmp_path / "nope.yaml")])
    (tmp_path / "list.yaml").write_text("- /a\n")
    with pytest.raises(TopicMapError, match=r"list.yaml: topic map: expected a mapping of canonical"):
        TopicMap.parse([str(tmp_path / "list.yaml")])
    assert m.sources(["/joint_states", "/handroid/joint_commands"], "f") == {
        "/handroid/joint_states": "/joint_states"
    }
    with pytest.raises(TopicMapError) as e:
        m.sources(["/joint_states", "/handroid/joint_states", "/cmd"], "f")
    assert str(e.value) == (
        "f: topic map /handroid/joint_states=/joint_states: the recording has both topics; "
        "expected only one stream for /handroid/joint_states"
    )
    with pytest.raises(TopicMapError) as e:
        m.sources(["/joint_states"], "f")
    assert str(e.value) == (
        "f: topic map /handroid/joint_commands=/cmd: expected topic '/cmd' in the recording, "
        "found topics ['/joint_states']"
    )


def test_metadata_defaults_are_validated() -> None:
    with pytest.raises(HandroidError, match=r"embodiment: expected one of \['hand', 'humanoid'\], got 'arm'"):
        MetadataDefaults(embodiment="arm")
    with pytest.raises(HandroidError, match=r"source: expected one of \['synthetic'.*'unknown'\], got 'ros'"):
        MetadataDefaults(source="ros")


def test_a_bag_without_an_embodiment_names_the_parameter(tmp_path: Path) -> None:
    path = write_bag(tmp_path / "b.mcap", seconds=0.1).path
    with pytest.raises(MissingMetadataError) as e:
        EpisodeReader(path, topic_map=TopicMap({tp.JOINT_STATES: "/joint_states"}))
    assert e.value.parameter == "embodiment"
    assert str(e.value) == (
        f"{path}: metadata record 'handroid' missing; found records ['rosbag2'] (a recording written by "
        "'libmcap 1.4.1'); expected the embodiment ('hand' or 'humanoid') from the caller: "
        "defaults=MetadataDefaults(embodiment=...)"
    )


def test_one_shared_joint_states_topic_feeds_the_arm_and_the_hand(tmp_path: Path) -> None:
    """joint_state_publisher merges every joint into one /joint_states: map it twice."""
    arm = tuple(ARM_JOINT_NAMES)
    path = write_bag(tmp_path / "b.mcap", seconds=0.2, extra_state_names=arm).path
    both = TopicMap({tp.JOINT_STATES: "/joint_states", tp.ARM_JOINT_STATES: "/joint_states"})
    r = EpisodeReader(path, topic_map=both, defaults=HAND)
    assert r.topics == {tp.ARM_JOINT_STATES: 20, tp.JOINT_COMMANDS: 20, tp.JOINT_STATES: 20}
    assert (r.arm_joint_states()[1] == 0).all()
    assert np.isfinite(r.joint_states()[1]).all()
    ignored = sorted(w.split(": ignored ")[0] for w in r.warnings if ": ignored " in w)
    assert ignored == [f"{path}: /joint_states (as {t})" for t in (tp.ARM_JOINT_STATES, tp.JOINT_STATES)]


def test_rosbag2_record_parsing() -> None:
    info = parse_rosbag2_record({"ROS_DISTRO": "humble"})
    assert (info.ros_distro, info.start_ns, info.topics) == ("humble", None, {})
    bad = parse_rosbag2_record({"serialized_metadata": "a: [unclosed"})
    assert bad.problem is not None and bad.problem.startswith("serialized_metadata is not YAML")
    inner = parse_rosbag2_record(
        {"serialized_metadata": "duration: {nanoseconds: 5}\nstarting_time: {nanoseconds_since_epoch: 7}\n"}
    )
    assert (inner.start_ns, inner.duration_ns) == (7, 5)


def test_a_file_with_a_handroid_record_keeps_it_and_its_strict_names(tmp_path: Path) -> None:
    path = tmp_path / "ours.mcap"
    with EpisodeWriter(path, METADATA) as w:
        w.log_joint_states(0.0, np.zeros(27), np.zeros(27), np.zeros(27))
        w.log_joint_commands(0.0, np.zeros(27))
    r = EpisodeReader(path, defaults=MetadataDefaults(embodiment="humanoid", task="other"))
    assert r.metadata["embodiment"] == "hand" and r.metadata["task"] == "grasp the mug" and r.filled is None
    assert r.warnings == [
        f"{path}: embodiment 'humanoid' given, but the 'handroid' record says 'hand'; the record's is used"
    ]
    assert JOINT_NAMES == SPEC.joint_names
    assert re.search("joint names disagree", _read_reversed(tmp_path))


def _read_reversed(tmp_path: Path) -> str:
    """A handroid-record file with the joints reversed: still an error (its writer broke the contract)."""
    from mcap.writer import Writer

    from handroid_data.ros2_codec import Ros2Codec

    path = tmp_path / "reversed.mcap"
    enc = Ros2Codec().encoder(tp.JOINT_STATE)
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        w.add_metadata(tp.METADATA_NAME, METADATA.to_record())
        sid = w.register_schema(tp.JOINT_STATE.name, "ros2msg", tp.JOINT_STATE.data)
        for topic in (tp.JOINT_STATES, tp.JOINT_COMMANDS):
            cid = w.register_channel(topic, "cdr", sid)
            z = np.zeros(27)
            w.add_message(cid, 0, enc(tp.joint_state_msg(0, JOINT_NAMES[::-1], z, z, z)), 0)
        w.finish()
    with pytest.raises(RecordingError) as e:
        EpisodeReader(path, topic_map=TopicMap({tp.JOINT_STATES: tp.JOINT_STATES}))
    return str(e.value)
