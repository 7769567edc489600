"""Keyframe editor state (no browser): every editing rule behind the Viser page."""

import numpy as np
import pytest

from handroid_data.spec import SPEC
from recorders.keyframe_editor_state import DEFAULT_INTERVAL, KeyframeEditorState
from recorders.keyframes import Cycle, KeyframeError, KeyframeMotion


def _state_with(n: int) -> KeyframeEditorState:
    st = KeyframeEditorState()
    for k in range(n):
        st.set_joint("m3_flex1", 0.1 * k)
        st.add_keyframe(f"k{k}")
    return st


def test_add_keyframe_appends_the_slider_pose():
    st = KeyframeEditorState()
    assert st.selected is None and not st.motion.sequence
    st.set_joint("m5_abd", -1.0)
    assert st.add_keyframe() == 0
    st.set_joint("m5_abd", -5.0)  # clipped to the limit
    assert st.pose[SPEC.index("m5_abd")] == SPEC.joint("m5_abd").lower
    assert st.add_keyframe() == 1
    assert [e.keyframe for e in st.motion.sequence] == ["kf1", "kf2"]
    np.testing.assert_allclose(st.motion.times, [0.0, DEFAULT_INTERVAL])
    assert st.motion.pose("kf1")[SPEC.index("m5_abd")] == -1.0


def test_add_after_the_selection_shifts_later_entries():
    st = _state_with(3)
    st.select(0)
    st.add_keyframe("mid", interval=0.2)
    assert [e.keyframe for e in st.motion.sequence] == ["k0", "mid", "k1", "k2"]
    np.testing.assert_allclose(st.motion.times, [0.0, 0.2, 0.7, 1.2])
    assert st.selected == 1
    with pytest.raises(KeyframeError, match="add keyframe: name"):
        st.add_keyframe("mid")


def test_insert_existing_reuses_a_pose():
    st = _state_with(2)
    st.insert_existing("k0")
    assert [e.keyframe for e in st.motion.sequence] == ["k0", "k1", "k0"]
    assert len(st.motion.keyframes) == 2


def test_update_changes_the_pose_not_the_timing():
    st = _state_with(3)
    st.select(1)
    st.set_joint("m1_flex3", 0.5)
    times = st.motion.times.copy()
    st.update_keyframe()
    assert st.motion.pose("k1")[SPEC.index("m1_flex3")] == 0.5
    np.testing.assert_array_equal(st.motion.times, times)


def test_delete_removes_the_entry_its_interval_and_an_unused_keyframe():
    st = _state_with(4)
    st.set_interval(1, 0.2)  # times 0, 0.5, 0.7, 1.2
    st.select(2)
    st.delete_entry()
    assert [e.keyframe for e in st.motion.sequence] == ["k0", "k1", "k3"]
    np.testing.assert_allclose(st.motion.times, [0.0, 0.5, 1.0])
    assert "k2" not in st.motion.names and st.selected == 2
    st.select(0)
    st.delete_entry()
    np.testing.assert_allclose(st.motion.times, [0.0, 0.5])


def test_cycles_follow_inserts_and_deletes():
    st = _state_with(5)
    st.add_cycle(1, 3, 2)
    st.select(0)
    st.add_keyframe("before")  # before the cycle: it shifts
    assert st.motion.cycles == (Cycle(2, 4, 2),)
    st.select(3)
    st.add_keyframe("inside")  # inside the cycle: it grows
    assert st.motion.cycles == (Cycle(2, 5, 2),)
    st.select(0)
    st.delete_entry()  # before the cycle: it shifts back
    assert st.motion.cycles == (Cycle(1, 4, 2),)
    for end in (3, 2):
        st.select(1)
        st.delete_entry()  # its first entry: it shrinks
        assert st.motion.cycles == (Cycle(1, end, 2),)
    st.select(2)
    st.delete_entry()
    assert st.motion.cycles == ()  # a cycle needs two entries


def test_rename_and_reorder():
    st = _state_with(3)
    st.select(1)
    st.rename_keyframe("crouch")
    assert [e.keyframe for e in st.motion.sequence] == ["k0", "crouch", "k2"]
    times = st.motion.times.copy()
    st.move_entry(+1)
    assert [e.keyframe for e in st.motion.sequence] == ["k0", "k2", "crouch"]
    np.testing.assert_array_equal(st.motion.times, times)  # the rhythm stays
    assert st.selected == 2
    with pytest.raises(KeyframeError, match="reorder"):
        st.move_entry(+1)
    with pytest.raises(KeyframeError, match="rename: name"):
        st.rename_keyframe("k0")


def test_a_failed_edit_leaves_the_state_unchanged():
    st = _state_with(3)
    before = st.motion
    with pytest.raises(KeyframeError):
        st.add_cycle(0, 5, 2)
    with pytest.raises(KeyframeError):
        st.set_interval(0, -1.0)
    assert st.motion is before


def test_mirror_embodiment_and_files(tmp_path):
    st = _state_with(2)
    st.set_joint("m2_abd", 1.0)
    st.mirror_pose()
    assert st.pose[SPEC.index("m5_abd")] == -1.0 and st.pose[SPEC.index("m2_abd")] == 0.0
    path = st.save(tmp_path / "m.json")
    other = KeyframeEditorState.open(path)
    assert other.motion == st.motion and other.selected == 0
    fresh = KeyframeEditorState.open(tmp_path / "new.json", embodiment="hand")
    np.testing.assert_array_equal(fresh.pose, SPEC.default_pose("hand"))
    st.set_embodiment("hand")
    assert st.motion.embodiment == "hand"
    assert KeyframeMotion.load(path).embodiment == "humanoid"


def test_scrub_pose_and_timeline_text():
    st = _state_with(2)
    q = st.pose_at(0.25)
    np.testing.assert_allclose(q[SPEC.index("m3_flex1")], 0.05)
    assert "2 entries" in st.timeline_text()
    assert st.entry_labels() == ["0: k0 @ 0.000 s", "1: k1 @ 0.500 s"]


def test_editor_page_widgets_drive_the_state(tmp_path):
    """The Viser page without a browser: widget changes reach the state, the page follows it."""
    pytest.importorskip("viser", reason="viser is not installed (pip install viser)")
    import socket
    import time

    from recorders.keyframe_editor import KeyframeEditor

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    editor = KeyframeEditor(_state_with(2), port=port, verbose=False)
    try:
        editor._sliders["m5_abd"].value = -0.7  # as if the user dragged the slider
        assert editor.state.pose[SPEC.index("m5_abd")] == -0.7
        editor._entry.value = "1: k1 @ 0.500 s"
        assert editor.state.selected == 1
        assert editor._sliders["m3_flex1"].value == pytest.approx(0.1)  # the sliders show k1
        assert editor._sliders["m3_flex1"].label == "m3_flex1 (left_hip_pitch)"
        editor._embodiment.value = "hand"
        assert editor.state.motion.embodiment == "hand"
        assert editor._sliders["m3_flex1"].label == "m3_flex1 (middle_mcp_flexion)"
        assert editor.view.model.nq == 27  # the rooted hand scene
        editor._embodiment.value = "humanoid"
        editor._start_player(editor._play_physics)
        deadline = time.monotonic() + 20.0
        while "physics:" not in editor._verdict.content and time.monotonic() < deadline:
            time.sleep(0.05)
        # Only the left hip pitch differs from the default pose (0 and 0.1 rad instead of 0.25):
        # the robot tips over, and the preview says so.
        assert "FALLS at" in editor._verdict.content
    finally:
        editor.stop()
