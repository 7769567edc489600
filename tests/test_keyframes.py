"""Keyframe model: file format, interpolation, the Temporal Interval Manager, cycles, mirroring."""

import json

import numpy as np
import pytest

import assets
from handroid_data.spec import SPEC
from recorders import keyframes as kf
from recorders.keyframes import Cycle, Keyframe, KeyframeError, KeyframeMotion, SequenceEntry

D = np.array(SPEC.default_pose("humanoid"))


def _pose(**joints: float) -> tuple[float, ...]:
    q = D.copy()
    for name, value in joints.items():
        q[SPEC.index(name)] = value
    return tuple(float(v) for v in q)


def _motion(times=(0.0, 1.0, 1.5, 3.0), cycles=(), rate=50.0) -> KeyframeMotion:
    names = ("stand", "a", "b", "stand")
    return KeyframeMotion(
        "humanoid",
        rate,
        (
            Keyframe("stand", _pose()),
            Keyframe("a", _pose(m5_abd=-1.0, m3_flex1=0.6)),
            Keyframe("b", _pose(m5_flex2=1.2, m7_yaw=0.4)),
        ),
        tuple(SequenceEntry(n, t) for n, t in zip(names, times, strict=True)),
        tuple(cycles),
    )


def test_interpolation_equals_keyframes_at_their_times_and_is_linear_between():
    m = _motion()
    times, poses = kf.expand(m)
    for t, q in zip(times, poses, strict=True):
        np.testing.assert_allclose(kf.pose_at(times, poses, t), q, atol=1e-12)
    for i in range(len(times) - 1):
        for s in (0.25, 0.5, 0.8):
            t = times[i] + s * (times[i + 1] - times[i])
            np.testing.assert_allclose(
                kf.pose_at(times, poses, t), (1 - s) * poses[i] + s * poses[i + 1], atol=1e-12
            )
    # The dense trajectory at 50 Hz lands on every arrival (all multiples of 0.02 s here).
    t_dense, q_dense = kf.dense_trajectory(m)
    assert t_dense[0] == 0.0 and len(t_dense) == 151 and t_dense[-1] == pytest.approx(3.0)
    for t, q in zip(times, poses, strict=True):
        np.testing.assert_allclose(q_dense[int(round(t * 50))], q, atol=1e-12)
    np.testing.assert_allclose(np.diff(q_dense[:51], 2, axis=0), 0.0, atol=1e-12)  # linear 0..1 s


def test_dense_trajectory_holds_before_the_first_arrival():
    m = _motion(times=(0.5, 1.0, 1.5, 3.0))
    t, q = kf.dense_trajectory(m)
    np.testing.assert_allclose(q[: int(0.5 * 50) + 1], np.tile(D, (26, 1)))


def test_interval_edit_shifts_every_later_entry_and_no_pose():
    m = _motion()
    edited = kf.set_interval(m, 1, 0.2)  # entry 2 now 0.2 s after entry 1 (was 0.5 s)
    np.testing.assert_allclose(edited.times, [0.0, 1.0, 1.2, 2.7])
    assert edited.keyframes == m.keyframes
    assert [e.keyframe for e in edited.sequence] == [e.keyframe for e in m.sequence]
    with pytest.raises(KeyframeError, match="field 'interval'"):
        kf.set_interval(m, 1, 0.0)
    with pytest.raises(KeyframeError, match="field 'index'"):
        kf.set_interval(m, 3, 0.5)


def test_scale_timing_scales_a_range_and_shifts_what_follows():
    m = _motion()
    scaled = kf.scale_timing(m, 1, 2, 2.0)  # interval 1->2 doubles: 0.5 -> 1.0
    np.testing.assert_allclose(scaled.times, [0.0, 1.0, 2.0, 3.5])
    assert scaled.keyframes == m.keyframes


def test_cycle_expansion_has_the_right_length_and_timing():
    # The paper's walking cycle: entries 1..6 are 0.045 s apart, repeated 4 times.
    stand = Keyframe("stand", _pose())
    steps = [Keyframe(f"w{k}", _pose(m3_flex1=0.25 + 0.05 * k)) for k in range(1, 7)]
    seq = [SequenceEntry("stand", 0.0)] + [SequenceEntry(f"w{k}", 0.5 + 0.045 * (k - 1)) for k in range(1, 7)]
    seq.append(SequenceEntry("stand", 1.0))
    m = KeyframeMotion("humanoid", 200, (stand, *steps), tuple(seq), (Cycle(1, 6, 4),))
    period = kf.cycle_period(m, m.cycles[0])
    assert period == pytest.approx(6 * 0.045)
    times, poses = kf.expand(m)
    assert len(times) == 8 + 3 * 6
    np.testing.assert_allclose(np.diff(times[1:25]), 0.045, atol=1e-12)  # the loop-back included
    assert times[-1] == pytest.approx(1.0 + 3 * period)
    np.testing.assert_allclose(poses[7], poses[1])  # repetition 2 starts at w1
    assert kf.duration(m) == pytest.approx(1.0 + 3 * period)
    # The action chunk is one repetition; streaming it repeats the dense motion exactly (up to
    # the last repetition's final entry, after which the motion leaves the cycle).
    chunk = kf.action_chunk(m, 0)
    assert chunk.shape == (int(round(period * 200)), 27)
    t_dense, q_dense = kf.dense_trajectory(m)
    start = int(round(0.5 * 200))
    n = 3 * len(chunk) + int(round(5 * 0.045 * 200)) + 1
    np.testing.assert_allclose(q_dense[start : start + n], np.tile(chunk, (4, 1))[:n], atol=1e-9)
    assert not np.allclose(q_dense[start + 4 * len(chunk) - 1], chunk[-1])


def test_save_load_round_trip_and_exact_format(tmp_path):
    m = _motion(cycles=(Cycle(1, 2, 3),))
    path = m.save(tmp_path / "m.json")
    data = json.loads(path.read_text())
    assert list(data) == ["format", "embodiment", "rate_hz", "joint_names", "keyframes", "sequence", "cycles"]
    assert data["format"] == "handroid.keyframes/1" and data["rate_hz"] == 50
    assert data["joint_names"] == list(SPEC.joint_names)
    assert data["cycles"] == [{"from": 1, "to": 2, "repeat": 3}]
    assert data["sequence"][1] == {"keyframe": "a", "t": 1.0}
    assert KeyframeMotion.load(path) == m


def _bad(tmp_path, edit) -> str:
    data = _motion(cycles=(Cycle(1, 2, 2),)).to_dict()
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(KeyframeError) as info:
        KeyframeMotion.load(path)
    assert str(info.value).startswith(f"{path}: ")
    return str(info.value)


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.update(format="handroid.keyframes/2"), "'format'"),
        (lambda d: d.update(embodiment="spider"), "'embodiment'"),
        (lambda d: d.update(rate_hz=0), "'rate_hz'"),
        (lambda d: d.update(rate_hz="fast"), "'rate_hz'"),
        (lambda d: d["joint_names"].reverse(), "'joint_names'"),
        (lambda d: d["keyframes"][1]["q"].pop(), "'keyframes[1].q'"),
        (lambda d: d["keyframes"][1]["q"].__setitem__(4, "x"), "'keyframes[1].q[4]'"),
        (lambda d: d["keyframes"][2]["q"].__setitem__(26, 3.0), "'keyframes[2].q[26]'"),
        (lambda d: d["keyframes"][2].update(name="a"), "'keyframes[2].name'"),
        (lambda d: d["sequence"][2].update(keyframe="jump"), "'sequence[2].keyframe'"),
        (lambda d: d["sequence"][2].update(t=0.5), "'sequence[2].t'"),
        (lambda d: d["sequence"][0].pop("t"), "'sequence[0]'"),
        (lambda d: d["cycles"][0].update(to=9), "'cycles[0].from/to'"),
        (lambda d: d["cycles"][0].update(repeat=0), "'cycles[0].repeat'"),
        (lambda d: d["cycles"][0].update(repeat=1.5), "'cycles[0].repeat'"),
    ],
)
def test_a_bad_file_is_rejected_with_the_field_named(tmp_path, edit, field):
    assert f"field {field}" in _bad(tmp_path, edit)


def test_bad_file_messages_say_what_was_expected(tmp_path):
    msg = _bad(tmp_path, lambda d: d["keyframes"][2]["q"].__setitem__(26, 3.0))
    assert msg.endswith("field 'keyframes[2].q[26]': expected m7_yaw within [-1.0, 1.0], got 3.0")
    msg = _bad(tmp_path, lambda d: d.pop("cycles") and d.update(loops=[]))
    assert "missing fields ['cycles'], unknown fields ['loops']" in msg
    with pytest.raises(KeyframeError, match="not a JSON keyframe file"):
        (tmp_path / "x.json").write_text("{")
        KeyframeMotion.load(tmp_path / "x.json")


def test_overlapping_cycles_are_rejected():
    with pytest.raises(KeyframeError, match=r"field 'cycles\[1\].from/to': expected a segment that does not"):
        _motion(cycles=(Cycle(0, 2, 2), Cycle(2, 3, 2)))


def test_mirror_swaps_sides_and_negates_roll_and_yaw():
    q = np.array(
        _pose(m2_abd=1.2, m2_flex2=0.9, m3_abd=0.3, m3_twist=0.2, m4_roll=-0.1, m7_yaw=0.5, m1_abd=0.4)
    )
    m = kf.mirror_pose(q)
    assert m[SPEC.index("m5_abd")] == -1.2 and m[SPEC.index("m5_flex2")] == 0.9
    assert m[SPEC.index("m4_abd")] == -0.3 and m[SPEC.index("m4_twist")] == -0.2
    assert (
        m[SPEC.index("m3_roll")] == 0.1
        and m[SPEC.index("m7_yaw")] == -0.5
        and m[SPEC.index("m1_abd")] == -0.4
    )
    assert m[SPEC.index("m2_abd")] == 0.0 and m[SPEC.index("m2_flex2")] == D[SPEC.index("m5_flex2")]
    np.testing.assert_array_equal(kf.mirror_pose(m), q)
    np.testing.assert_array_equal(kf.clip_to_limits(m), m)  # the spec's limits are mirror-symmetric


@pytest.mark.parametrize("name", ["walk", "squat", "pushup", "wave"])
def test_examples_load(name):
    m = KeyframeMotion.load(assets.path("keyframes", f"{name}.json"))
    assert m.embodiment == "humanoid" and m.sequence


def test_walk_example_is_six_keyframes_0045_s_apart_cycled():
    m = KeyframeMotion.load(assets.path("keyframes", "walk.json"))
    (c,) = m.cycles
    assert c.end - c.start + 1 == 6 and c.repeat > 1
    np.testing.assert_allclose(np.diff(m.times[c.start : c.end + 1]), 0.045, atol=1e-9)
    assert kf.cycle_period(m, c) == pytest.approx(6 * 0.045)
