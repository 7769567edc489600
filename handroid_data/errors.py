"""The one error type for episode recordings (writing, reading, recovering).

Messages name the file, the topic or field, and what was expected versus what was found, so a
user can fix the input without reading the code.
"""

from __future__ import annotations


class RecordingError(ValueError):
    """Raised for a bad MCAP episode recording or a bad value handed to the recorder."""
