"""The ``rosbag2`` metadata record that ``ros2 bag record -s mcap`` writes when it closes a bag.

rosbag2's MCAP storage plugin writes one metadata record named ``rosbag2``: the key
``ROS_DISTRO`` (the ROS 2 distribution that recorded it) and, in the releases that store the bag
metadata in the file, ``serialized_metadata``: the YAML of ``metadata.yaml``
(``rosbag2_bagfile_information``: ``starting_time.nanoseconds_since_epoch``,
``duration.nanoseconds``, ``message_count``, ``topics_with_message_count`` with each topic's
``name``, ``type``, ``serialization_format`` and ``message_count``, ...). The record is written at
close, so a bag cut short by a crash has none. What it holds is what the bag says about
itself: the reader compares it with what it found and never trusts it over the messages.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import yaml

ROSBAG2_METADATA_NAME = "rosbag2"


@dataclass(frozen=True)
class Rosbag2Topic:
    """One topic as the bag's metadata lists it."""

    name: str
    type: str  # ROS 2 type name, e.g. sensor_msgs/msg/JointState
    serialization_format: str  # cdr
    message_count: int


@dataclass(frozen=True)
class Rosbag2Info:
    """What the ``rosbag2`` record says. Times in ns (``start_ns`` since the Unix epoch, as
    rosbag2 stamps receive times); ``None`` where the record does not say."""

    ros_distro: str | None = None
    start_ns: int | None = None
    duration_ns: int | None = None
    message_count: int | None = None
    topics: dict[str, Rosbag2Topic] = field(default_factory=dict)
    problem: str | None = None  # why ``serialized_metadata`` could not be read, if it could not

    def describe(self) -> str:
        """The record as one line: ROS distro, start and duration (s), message count, each topic
        (type, count) and any problem found reading it."""
        parts = [f"ROS {self.ros_distro}" if self.ros_distro else "ROS distro not stated"]
        if self.start_ns is not None:
            parts.append(f"start {self.start_ns / 1e9:.3f} s since the epoch")
        if self.duration_ns is not None:
            parts.append(f"duration {self.duration_ns / 1e9:.3f} s")
        if self.message_count is not None:
            parts.append(f"{self.message_count} messages")
        if self.topics:
            parts.append(
                "topics " + ", ".join(f"{t.name} ({t.type}, {t.message_count})" for t in self.topics.values())
            )
        if self.problem:
            parts.append(self.problem)
        return "; ".join(parts)


def _int(node: Any, *keys: str) -> int | None:
    for key in keys:
        if not isinstance(node, dict):
            return None
        node = node.get(key)
    return int(node) if isinstance(node, int) and not isinstance(node, bool) else None


def parse_rosbag2_record(record: dict[str, str]) -> Rosbag2Info:
    """Read the ``rosbag2`` record; a ``serialized_metadata`` that is not the expected YAML is
    reported in :attr:`Rosbag2Info.problem`, never raised (the record is informational)."""
    distro = record.get("ROS_DISTRO") or None
    text = record.get("serialized_metadata")
    if text is None:
        return Rosbag2Info(ros_distro=distro)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        return Rosbag2Info(ros_distro=distro, problem=f"serialized_metadata is not YAML ({e})")
    if isinstance(doc, dict) and "rosbag2_bagfile_information" in doc:
        doc = doc["rosbag2_bagfile_information"]
    if not isinstance(doc, dict):
        return Rosbag2Info(ros_distro=distro, problem="serialized_metadata: expected a YAML mapping")
    topics: dict[str, Rosbag2Topic] = {}
    for entry in doc.get("topics_with_message_count") or []:
        meta = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if isinstance(meta, dict) and isinstance(meta.get("name"), str):
            topics[meta["name"]] = Rosbag2Topic(
                name=meta["name"],
                type=str(meta.get("type", "")),
                serialization_format=str(meta.get("serialization_format", "")),
                message_count=_int(entry, "message_count") or 0,
            )
    return Rosbag2Info(
        ros_distro=distro or (str(doc["ros_distro"]) if doc.get("ros_distro") else None),
        start_ns=_int(doc, "starting_time", "nanoseconds_since_epoch"),
        duration_ns=_int(doc, "duration", "nanoseconds"),
        message_count=_int(doc, "message_count"),
        topics=topics,
    )
