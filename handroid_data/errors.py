"""The project's error types.

Every error raised for bad user input derives from :class:`HandroidError`, so the CLI can
report it in one line (and exit with status 2) instead of a traceback. Messages name the
file, the topic or field, and what was expected versus what was found, so a user can fix
the input without reading the code.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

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


def check_output(
    path, what: str, new: bool = False, folder: bool = False, error: type[HandroidError] = HandroidError
) -> Path:
    """``path`` as a :class:`~pathlib.Path` an output can be written to, checked before any work
    is done (nothing is created), or ``error`` naming ``what`` (the parameter) and the path.

    Args:
        path: the output file or folder.
        what: the parameter that names it (``out``: the CLI shows ``--out``).
        new: the output must not exist yet (nothing recorded is replaced).
        folder: the output is a folder (an existing file there is refused), else a file (an
            existing folder there is refused).
        error: the error type raised.
    """
    path = Path(path)
    if path.exists():
        if new:
            raise error(f"{what}: {path}: already exists; expected a new path")
        if folder and not path.is_dir():
            raise error(f"{what}: {path}: is a file; expected a folder")
        if not folder and path.is_dir():
            raise error(f"{what}: {path}: is a folder; expected a file")
        return path
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise error(f"{what}: {path}: {parent} is a file; expected a folder there")
    return path


def read_json(path, missing: str, error: type[HandroidError] = HandroidError) -> Any:
    """The JSON value in the file ``path``, or ``error``: ``PATH: missing`` when there is no
    such file, ``PATH: not JSON (...)`` when it does not parse.

    Args:
        path: the file.
        missing: what to say when it does not exist (e.g. ``no such task configuration file``).
        error: the error type raised.
    """
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, NotADirectoryError):
        raise error(f"{path}: {missing}") from None
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not JSON ({exc})") from None
