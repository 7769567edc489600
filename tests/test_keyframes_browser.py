"""The keyframe editor in a real browser: headless Chromium (Debian's ``chromium``) driven by
Playwright opens the page, clicks "Add keyframe", and the server-side sequence grows by one.

Skips, saying why, when viser, Playwright or Chromium is missing.
"""

import shutil
import socket
import time

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_clicking_add_keyframe_grows_the_server_side_sequence(tmp_path):
    pytest.importorskip("viser", reason="viser is not installed (pip install viser)")
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="Playwright for Python is not installed (pip install playwright)"
    )
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (apt-get install chromium)")
    from recorders.keyframe_editor import KeyframeEditor
    from recorders.keyframe_editor_state import KeyframeEditorState

    editor = KeyframeEditor(KeyframeEditorState(), port=_free_port(), verbose=False)
    try:
        with sync_api.sync_playwright() as p:
            # Chromium takes its profile from the --user-data-dir argument of a persistent context.
            context = p.chromium.launch_persistent_context(
                str(tmp_path / "profile"),
                executable_path=CHROMIUM,
                headless=True,
                args=CHROMIUM_ARGS,
                viewport={"width": 900, "height": 700},
            )
            try:
                page = context.new_page()
                page.goto(editor.url)
                button = page.get_by_role("button", name="Add keyframe")
                button.wait_for(timeout=30_000)
                before = len(editor.state.motion.sequence)
                # A real mouse click at the button; force skips Playwright's wait for two identical
                # animation frames, which takes seconds under software WebGL.
                button.click(timeout=30_000, force=True)
                deadline = time.monotonic() + 10.0
                while len(editor.state.motion.sequence) == before and time.monotonic() < deadline:
                    time.sleep(0.05)
                assert len(editor.state.motion.sequence) == before + 1
                assert editor.state.motion.sequence[-1].keyframe == "kf1"
            finally:
                context.close()
    finally:
        editor.stop()
