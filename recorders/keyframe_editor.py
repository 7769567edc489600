"""The keyframe editor: a Viser page over :class:`~recorders.keyframe_editor_state.KeyframeEditorState`.

The page shows Handroid in 3-D (the MuJoCo geoms posed by forward kinematics), one slider per
joint grouped by module and named from the spec, and panels to add / update / delete / rename /
reorder keyframes, edit intervals and cycles, play and scrub the interpolated motion, run a
physics preview under the actuator model (does the robot fall?), mirror the pose left/right,
choose the embodiment, and save / load the file. Every button calls one state method; the page
then redraws from the state, so the state is the single source of truth.

Callbacks run on Viser's worker threads; one lock serialises them with the playback thread.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from handroid_data.errors import HandroidError
from handroid_data.spec import SPEC
from recorders.keyframe_editor_state import KeyframeEditorState

_VIEW_FPS = 30.0  # Hz, redraw rate while playing


def _scene_model(embodiment: str):
    from envs.scenes import load_model
    from recorders.keyframe_playback import SCENE_OF_EMBODIMENT

    return load_model(SCENE_OF_EMBODIMENT[embodiment])


class KeyframeEditor:
    """The editor page for ``state``, served at ``http://host:port``. Call :meth:`stop` to end it."""

    def __init__(
        self, state: KeyframeEditorState, port: int = 8080, host: str = "127.0.0.1", verbose: bool = True
    ):
        import viser

        self.state = state
        self.server = viser.ViserServer(host=host, port=port, verbose=verbose)
        self.server.scene.set_up_direction("+z")
        self.server.initial_camera.position = (0.55, -0.55, 0.35)  # m, world frame
        self.server.initial_camera.look_at = (0.0, 0.0, 0.15)
        self._lock = threading.RLock()
        self._syncing = False
        self._stop_playing = threading.Event()
        self._player: threading.Thread | None = None
        self.view = None
        self._build_gui()
        self._rebuild_view()
        self.refresh()

    @property
    def url(self) -> str:
        """The page's address, ``http://host:port``."""
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def stop(self) -> None:
        """Stop playback (waiting up to 2 s for its thread) and the Viser server."""
        self._stop_playing.set()
        if self._player is not None:
            self._player.join(timeout=2.0)
        self.server.stop()

    # --- building the page ---------------------------------------------------------------------

    def _button(self, label: str, action: Callable[[], None], hint: str | None = None):
        button = self.server.gui.add_button(label, hint=hint)
        button.on_click(lambda _event: self._run(action))
        return button

    def _run(self, action: Callable[[], None]) -> None:
        """Run one edit under the lock; a bad edit is shown on the page, the state is unchanged."""
        with self._lock:
            try:
                action()
                self._status.content = ""
            except HandroidError as e:
                self._status.content = f"**Error:** {e}"
            self.refresh()

    def _build_gui(self) -> None:
        gui = self.server.gui
        st = self.state
        self._status = gui.add_markdown("")
        with gui.add_folder("Motion"):
            self._file = gui.add_text("file", str(st.path or "motion.json"))
            self._button("Save", lambda: st.save(self._file.value))
            self._button("Load", self._load)
            self._embodiment = gui.add_dropdown(
                "embodiment", tuple(SPEC.embodiments), initial_value=st.motion.embodiment
            )
            self._embodiment.on_update(lambda _e: self._user(self._set_embodiment))
            self._rate = gui.add_number("rate (Hz)", float(st.motion.rate_hz), min=1.0, max=2000.0, step=1.0)
            self._rate.on_update(lambda _e: self._user(lambda: st.set_rate(self._rate.value)))
        with gui.add_folder("Keyframes"):
            self._entry = gui.add_dropdown("entry", ("(none)",))
            self._entry.on_update(lambda _e: self._user(self._select_from_dropdown))
            self._name = gui.add_text("name", "")
            self._button(
                "Add keyframe",
                lambda: st.add_keyframe(self._name.value or None),
                "new keyframe from the sliders, after the selected entry",
            )
            self._button("Update from sliders", st.update_keyframe)
            self._button("Delete", st.delete_entry)
            self._button("Rename", lambda: st.rename_keyframe(self._name.value))
            self._button("Move up", lambda: st.move_entry(-1))
            self._button("Move down", lambda: st.move_entry(+1))
            self._existing = gui.add_dropdown("existing keyframe", ("(none)",))
            self._button("Insert existing", lambda: st.insert_existing(self._existing.value))
            self._button("Mirror left/right", st.mirror_pose)
            self._button("Default pose", st.reset_pose)
        with gui.add_folder("Timing"):
            self._interval = gui.add_number("interval to next (s)", 0.5, min=0.001, step=0.001)
            self._button(
                "Set interval",
                self._set_interval,
                "time from the selected entry to the next; later entries shift",
            )
            self._scale_from = gui.add_number("range from", 0, min=0, step=1)
            self._scale_to = gui.add_number("range to", 1, min=0, step=1)
            self._factor = gui.add_number("time factor", 1.0, min=0.01, step=0.05)
            self._button(
                "Scale range",
                lambda: st.scale_timing(
                    int(self._scale_from.value), int(self._scale_to.value), self._factor.value
                ),
            )
            self._repeat = gui.add_number("cycle repeat", 2, min=1, step=1)
            self._button(
                "Add cycle on range",
                lambda: st.add_cycle(
                    int(self._scale_from.value), int(self._scale_to.value), int(self._repeat.value)
                ),
            )
            self._button("Clear cycles", st.remove_cycles)
            self._timeline = gui.add_markdown("")
        with gui.add_folder("Playback"):
            self._time = gui.add_slider("time (s)", min=0.0, max=1.0, step=0.005, initial_value=0.0)
            self._time.on_update(lambda _e: self._user(self._scrub))
            self._button("Play", lambda: self._start_player(self._play_interpolated))
            self._button("Stop", self._stop_player)
            self._button(
                "Physics preview",
                lambda: self._start_player(self._play_physics),
                "simulate under the servo model",
            )
            self._verdict = gui.add_markdown("")
        self._sliders = {}
        self._folders = {}
        for module in SPEC.modules:
            folder = gui.add_folder(module.numeral, expand_by_default=False)
            self._folders[module.numeral] = folder
            with folder:
                for j in SPEC.joints_of_module(module.numeral):
                    step = 0.0005 if j.type.value == "prismatic" else 0.005
                    s = gui.add_slider(
                        j.name,
                        min=j.lower,
                        max=j.upper,
                        step=step,
                        initial_value=float(st.pose[SPEC.index(j.name)]),
                        hint=f"joint {j.number}, {'m' if j.type.value == 'prismatic' else 'rad'}",
                    )
                    s.on_update(
                        lambda _e, name=j.name, handle=s: self._user(lambda: self._slide(name, handle.value))
                    )
                    self._sliders[j.name] = s

    def _label_joints(self) -> None:
        """Module folders and sliders named from the spec for the current embodiment."""
        embodiment = self.state.motion.embodiment
        role = "humanoid_role" if embodiment == "humanoid" else "hand_role"
        for module in SPEC.modules:
            self._folders[module.numeral].label = f"{module.numeral}: {getattr(module, role)}"
        for j in SPEC.joints:
            self._sliders[j.name].label = f"{j.name} ({j.roles[embodiment]})"

    def _rebuild_view(self) -> None:
        from recorders.keyframe_view import RobotView

        if self.view is not None:
            self.view.remove()
        self.view = RobotView(self.server, _scene_model(self.state.motion.embodiment))

    # --- callbacks ------------------------------------------------------------------------------

    def _user(self, action: Callable[[], None]) -> None:
        """A widget changed: act only when the user changed it, not while :meth:`refresh` runs."""
        if not self._syncing:
            self._run(action)

    def _slide(self, name: str, value: float) -> None:
        self._stop_player()
        self.state.set_joint(name, value)

    def _select_from_dropdown(self) -> None:
        labels = self.state.entry_labels()
        if self._entry.value in labels:
            self.state.select(labels.index(self._entry.value))

    def _set_interval(self) -> None:
        i = self.state.selected
        self.state.set_interval(-1 if i is None else i, float(self._interval.value))

    def _set_embodiment(self) -> None:
        self._stop_player()
        self.state.set_embodiment(self._embodiment.value)
        self._rebuild_view()

    def _load(self) -> None:
        self._stop_player()
        self.state.load(self._file.value)
        self._rebuild_view()

    def _scrub(self) -> None:
        self._stop_player()
        self.view.show_joints(self.state.pose_at(self._time.value))

    # --- playback ---------------------------------------------------------------------------------

    def _start_player(self, body: Callable[[], None]) -> None:
        self._stop_player()
        self._stop_playing.clear()
        self._player = threading.Thread(target=body, daemon=True)
        self._player.start()

    def _stop_player(self) -> None:
        self._stop_playing.set()
        if self._player is not None and self._player is not threading.current_thread():
            self._player.join(timeout=2.0)
        self._player = None

    def _frames(self, times: np.ndarray, draw: Callable[[int], None]) -> None:
        """Draw frame k at wall-clock time ``times[k] - times[0]`` (real time), at most 30 Hz.
        Runs without the lock so that an edit can stop it at once; it only reads the state."""
        start = time.perf_counter()
        k = 0
        while k < len(times) and not self._stop_playing.is_set():
            elapsed = time.perf_counter() - start
            k = int(np.searchsorted(times - times[0], elapsed, side="right")) - 1
            draw(max(0, min(k, len(times) - 1)))
            k += 1
            time.sleep(1.0 / _VIEW_FPS)

    def _play_interpolated(self) -> None:
        duration = self.state.duration()
        times = np.arange(0.0, duration + 1e-9, 1.0 / _VIEW_FPS)
        self._frames(times, lambda k: self.view.show_joints(self.state.pose_at(times[k])))

    def _play_physics(self) -> None:
        self._verdict.content = "simulating..."
        try:
            preview = self.state.physics_preview()
        except HandroidError as e:
            self._verdict.content = f"**Error:** {e}"
            return
        self._verdict.content = f"physics: {preview.summary.line()}"
        self._frames(preview.times, lambda k: self.view.show(preview.qpos[k]))

    # --- drawing the state ------------------------------------------------------------------------

    def refresh(self) -> None:
        """Redraw every widget and the robot from the state."""
        with self._lock:
            st = self.state
            self._syncing = True
            try:
                labels = st.entry_labels()
                self._entry.options = labels or ["(none)"]
                self._entry.value = labels[st.selected] if st.selected is not None else "(none)"
                self._existing.options = st.motion.names or ["(none)"]
                if st.selected is not None:
                    self._name.value = st.motion.sequence[st.selected].keyframe
                    t = st.motion.times
                    if st.selected + 1 < len(t):
                        self._interval.value = round(float(t[st.selected + 1] - t[st.selected]), 6)
                self._embodiment.value = st.motion.embodiment
                self._label_joints()
                self._rate.value = float(st.motion.rate_hz)
                self._timeline.content = st.timeline_text()
                self._time.max = max(st.duration(), 0.01)
                for name, slider in self._sliders.items():
                    slider.value = float(st.pose[SPEC.index(name)])
            finally:
                self._syncing = False
            if self._player is None:
                self.view.show_joints(st.pose)


def serve(
    path: str | os.PathLike[str] | None,
    port: int = 8080,
    host: str = "127.0.0.1",
    embodiment: str = "humanoid",
) -> None:
    """Open ``path`` (or a new motion) in the editor and serve it until Ctrl-C."""
    state = KeyframeEditorState.open(path, embodiment) if path is not None else KeyframeEditorState()
    if path is None and embodiment != state.motion.embodiment:
        state.set_embodiment(embodiment)
    editor = KeyframeEditor(state, port=port, host=host)
    print(f"keyframe editor on {editor.url} (file: {Path(path) if path else 'unsaved'}); Ctrl-C to stop")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        editor.stop()
