"""Batch decoding of a topic's JointState messages equals the generic decoder, message by message,
and steps aside (``None``) for anything that does not share the first message's layout."""

from __future__ import annotations

import numpy as np

from handroid_data import topics as tp
from handroid_data.arm_spec import ARM_JOINT_NAMES
from handroid_data.joint_state_batch import joint_states
from handroid_data.ros2_codec import Ros2Codec
from handroid_data.spec import JOINT_NAMES

CODEC = Ros2Codec()
ENCODE = CODEC.encoder(tp.JOINT_STATE)
DECODE = CODEC.decoder(tp.JOINT_STATE.name, tp.JOINT_STATE.text)


def _messages(names, n: int, effort: bool = True, frame: str = "") -> list[bytes]:
    rng = np.random.default_rng(len(names) + n)
    out = []
    for k in range(n):
        p, v = rng.normal(size=len(names)), rng.normal(size=len(names))
        msg = tp.joint_state_msg(10**9 * k + 7 * k, names, p, v if effort else None, v if effort else None)
        msg["header"]["frame_id"] = frame
        out.append(ENCODE(msg))
    return out


def test_equals_the_generic_decoder_for_states_and_commands() -> None:
    for names, effort, frame in (
        (JOINT_NAMES, True, ""),
        (ARM_JOINT_NAMES, False, "base"),
        (("a",), True, "x"),
    ):
        datas = _messages(names, 40, effort, frame)
        got_names, p, v, e = joint_states(datas)
        assert got_names == list(names)
        for i, d in enumerate(datas):
            msg = DECODE(d)
            np.testing.assert_array_equal(p[i], msg.position)
            np.testing.assert_array_equal(v[i], msg.velocity)
            np.testing.assert_array_equal(e[i], msg.effort)
        assert p.dtype == np.float64 and p.shape == (40, len(names))
        assert v.shape == ((40, len(names)) if effort else (40, 0))


def test_a_message_with_another_layout_sends_the_topic_one_by_one() -> None:
    datas = _messages(JOINT_NAMES, 5)
    renamed = list(JOINT_NAMES)
    renamed[3] = renamed[3][::-1]  # same length, other bytes
    other = _messages(tuple(renamed), 1)[0]
    assert joint_states([*datas, other]) is None
    assert joint_states([*datas, _messages(JOINT_NAMES[:-1], 1)[0]]) is None  # another length
    assert joint_states([*datas, datas[0] + b"\0"]) is None  # trailing bytes
    big_endian = b"\x00\x00" + datas[0][2:]
    assert joint_states([big_endian]) is None
    assert joint_states([]) is None
    assert joint_states([datas[0][:30]]) is None  # cut inside the names
