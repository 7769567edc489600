"""The project's error types.

Every error raised for bad user input derives from :class:`HandroidError`, so the CLI can
report it in one line (and exit with status 2) instead of a traceback. Messages name the
file, the topic or field, and what was expected versus what was found, so a user can fix
the input without reading the code.
"""

from __future__ import annotations


class HandroidError(ValueError):
    """Base of the project's input errors."""


class RecordingError(HandroidError):
    """Raised for a bad MCAP episode recording or a bad value handed to the recorder."""
