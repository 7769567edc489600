"""The project's error types.

Every error raised for bad user input derives from :class:`HandroidError`, so the CLI can
report it in one line (and exit with status 2) instead of a traceback. Messages name the
file, the topic or field, and what was expected versus what was found, so a user can fix
the input without reading the code.
"""

from __future__ import annotations

import numpy as np


class HandroidError(ValueError):
    """Base of the project's input errors."""


def check_vector(
    value, size: int, what: str, error: type[HandroidError] = HandroidError, finite: bool = True
) -> np.ndarray:
    """``value`` as a float array of shape ``(size,)``, or ``error`` naming ``what`` (the
    parameter) with the expected and the found shape, or the non-finite values."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{what}: expected {size} numbers, got {value!r}") from None
    if array.shape != (size,):
        raise error(f"{what}: expected shape ({size},), got {array.shape}")
    if finite and not np.all(np.isfinite(array)):
        raise error(f"{what}: expected finite values, got {array.tolist()}")
    return array


class RecordingError(HandroidError):
    """Raised for a bad MCAP episode recording or a bad value handed to the recorder."""
