"""MCAP files written the way ``ros2 bag record -s mcap`` writes them, with the plain ``mcap``
writer and no project code: profile ``ros2``, schemas ``ros2msg`` with the full message text
(comments included), channels with ``offered_qos_profiles`` metadata, ``sequence`` 0, log time =
publish time, one chunk of up to 768 KiB (rosbag2's default: stored uncompressed, without chunk
CRCs; ``zstd``/``lz4`` as its presets and storage configs allow), no ``handroid`` record, and the
``rosbag2`` metadata record written at close (after the last chunk).

The joint signal is analytic, so a test can compare what it reads with the truth at any time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer

from handroid_data.ros2_codec import Ros2Codec
from handroid_data.spec import JOINT_NAMES, SPEC
from handroid_data.topics import MessageSchema

CHUNK_SIZE = 768 * 1024  # mcap's C++ writer default, which rosbag2 keeps
T0_NS = 1_718_000_000_000_000_000  # rosbag2 stamps receive times in Unix time
SEP = "=" * 80 + "\n"
JOINT_STATE_TEXT = (
    "# The state of a set of joints, each named; all arrays hold one value per name or are empty.\n"
    "std_msgs/Header header\n\nstring[] name\nfloat64[] position  # rad or m\n"
    "float64[] velocity  # rad/s or m/s\nfloat64[] effort  # N m or N\n"
    + SEP
    + "MSG: std_msgs/Header\n# Stamp and frame of stamped data.\nbuiltin_interfaces/Time stamp\n"
    "string frame_id\n"
    + SEP
    + "MSG: builtin_interfaces/Time\n# Time since the epoch.\nint32 sec\nuint32 nanosec\n"
)
JOINT_STATE = MessageSchema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_TEXT, "cdr")
QOS = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n"
    "    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
    "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  avoid_ros_namespace_conventions: false\n"
)
COMPRESSION = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}

_PHASE = np.linspace(0.0, 2.0, 27)
_AMPLITUDE = np.array([0.02 if SPEC.joints[i].name.startswith("m6_slide") else 0.3 for i in range(27)])


def joint_signal(t: np.ndarray | float, embodiment: str = "hand") -> np.ndarray:
    """The recorded positions (T, 27) in spec order at times ``t`` (s since the bag's start):
    the embodiment's default pose plus slow sines (0.4 Hz; 0.3 rad, slides 0.02 m)."""
    t = np.atleast_1d(np.asarray(t, np.float64))
    base = np.array(SPEC.default_pose(embodiment))
    return base + _AMPLITUDE * np.sin(2 * np.pi * 0.4 * t[:, None] + _PHASE)


def command_signal(t: np.ndarray | float, embodiment: str = "hand") -> np.ndarray:
    """The commanded positions: the signal 50 ms ahead."""
    return joint_signal(np.asarray(t) + 0.05, embodiment)


@dataclass
class Bag:
    """What was written: per topic the log times (ns) in file order, and the records' count."""

    path: Path
    times: dict[str, list[int]] = field(default_factory=dict)

    @property
    def messages(self) -> int:
        return sum(len(t) for t in self.times.values())

    def seconds(self, topic: str) -> np.ndarray:
        return (np.array(self.times[topic]) - T0_NS) / 1e9


def _stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}


def write_bag(
    path: Path,
    seconds: float = 4.0,
    rate_hz: float = 100.0,
    compression: str = "none",
    state_topic: str = "/joint_states",
    command_topic: str = "/handroid/joint_commands",
    state_names: tuple[str, ...] = tuple(reversed(JOINT_NAMES)),
    command_names: tuple[str, ...] = JOINT_NAMES,
    extra_state_names: tuple[str, ...] = (),
    chunked: bool = True,
    chunk_crc: bool = False,
    embodiment: str = "hand",
    seed: int = 0,
) -> Bag:
    """Write a bag of joint states and commands at ``rate_hz`` (log times jittered by up to
    ±1 ms, as receive times are), with the joints in ``state_names`` order (a subset means a
    driver that publishes only those; ``extra_state_names`` are other robots' joints, at 0)."""
    rng = np.random.default_rng(seed)
    codec = Ros2Codec()
    encode = codec.encoder(JOINT_STATE)
    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    s_cols = [idx[n] for n in state_names]
    c_cols = [idx[n] for n in command_names]
    bag = Bag(path, {state_topic: [], command_topic: []})
    n_ticks = int(round(seconds * rate_hz))
    with open(path, "wb") as f:
        w = Writer(
            f,
            chunk_size=CHUNK_SIZE,
            compression=COMPRESSION[compression],
            use_chunking=chunked,
            enable_crcs=chunk_crc,
        )
        w.start(profile="ros2", library="libmcap 1.4.1")
        sid = w.register_schema(JOINT_STATE.name, JOINT_STATE.encoding, JOINT_STATE.data)
        meta = {"offered_qos_profiles": QOS, "topic_type_hash": "RIHS01_" + "0" * 64}
        channels = {t: w.register_channel(t, "cdr", sid, meta) for t in (state_topic, command_topic)}
        for k in range(n_ticks):
            t_ns = T0_NS + round(k * 1e9 / rate_hz) + int(rng.integers(-1_000_000, 1_000_000))
            t = (t_ns - T0_NS) / 1e9
            q = joint_signal(t, embodiment)[0]
            names = list(state_names) + list(extra_state_names)
            pos = np.concatenate([q[s_cols], np.zeros(len(extra_state_names))])
            msg = {
                "header": {"stamp": _stamp(t_ns), "frame_id": ""},
                "name": names,
                "position": pos.tolist(),
                "velocity": (pos * 0.1).tolist(),
                "effort": (pos * 0.01).tolist(),
            }
            w.add_message(channels[state_topic], t_ns, encode(msg), t_ns, 0)
            bag.times[state_topic].append(t_ns)
            tc = t_ns + 200_000  # the command goes out 0.2 ms after the state arrives
            c = command_signal((tc - T0_NS) / 1e9, embodiment)[0]
            cmd = {
                "header": {"stamp": _stamp(tc), "frame_id": ""},
                "name": list(command_names),
                "position": c[c_cols].tolist(),
                "velocity": [],
                "effort": [],
            }
            w.add_message(channels[command_topic], tc, encode(cmd), tc, 0)
            bag.times[command_topic].append(tc)
        w.flush()  # rosbag2 closes the last chunk, then writes its record
        w.add_metadata("rosbag2", rosbag2_record(bag))
        w.finish()
    return bag


def rosbag2_record(bag: Bag) -> dict[str, str]:
    """The ``rosbag2`` record: ``ROS_DISTRO`` and the bag metadata as YAML."""
    times = [t for ts in bag.times.values() for t in ts]
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": max(times) - min(times)},
        "starting_time": {"nanoseconds_since_epoch": min(times)},
        "message_count": len(times),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": topic,
                    "type": JOINT_STATE.name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": QOS,
                },
                "message_count": len(ts),
            }
            for topic, ts in bag.times.items()
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [bag.path.name],
        "ros_distro": "jazzy",
    }
    text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
    return {"ROS_DISTRO": "jazzy", "serialized_metadata": text}
