"""JointState messages of another program, taken by joint name into the spec's order.

ROS 2 publishers list joints in their own order and often not all of them: a hand-only driver
publishes the hand's joints, ``joint_state_publisher`` merges an arm's and a hand's joints into
one ``/joint_states``. For recordings without a ``handroid`` record, and for topics that a topic
map brought in, each message's ``name`` list is matched against the target names (the spec's
27, or the arm's 7): values are reordered by name, names the target does not know are ignored,
messages that carry none of the target's joints are skipped (they belong to another stream of a
shared topic), and target joints that the messages lack take ``fill`` positions (the
embodiment's default pose: a hand-only bag holds the slides and the humanoid-only joints where
the hand holds them) with NaN velocity and effort (not recorded). Every such step is reported.
All messages kept must carry the same set of joints, in whatever order: a set that changes would
make the filled joints jump between recorded and default values.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from handroid_data.errors import RecordingError

_KEYS = ("position", "velocity", "effort")


def joints_by_name(
    rows: list[dict[str, Any]],
    target: tuple[str, ...],
    fill: np.ndarray | None,
    where: str,
    keys: tuple[str, ...] = _KEYS,
) -> tuple[dict[str, np.ndarray], np.ndarray, list[str]]:
    """``rows`` (``name`` and the arrays per message) as ``(N_kept, len(target))`` arrays of
    ``keys`` in ``target`` order (a command topic: ``("position",)``), the boolean mask of the
    messages kept, and notes for the user. ``fill``: positions (len(target),) for joints the
    messages lack; ``None``: a lacking joint is an error. Raises :class:`RecordingError` naming
    ``where``, the message and what was expected."""
    index_of = {name: i for i, name in enumerate(target)}
    keep = np.zeros(len(rows), bool)
    columns: list[np.ndarray] = []  # per kept row: the message index of each target joint, -1 absent
    first_set: frozenset[str] | None = None
    first_kept = -1
    ignored: set[str] = set()
    cache: dict[tuple[str, ...], np.ndarray] = {}
    for i, r in enumerate(rows):
        names = tuple(r["name"])
        col = cache.get(names)
        if col is None:
            if len(set(names)) != len(names):
                dup = sorted({n for n in names if names.count(n) > 1})
                raise RecordingError(f"{where}: message {i}: joint names repeat {dup}; expected each once")
            col = np.full(len(target), -1, np.int64)
            for k, name in enumerate(names):
                if name in index_of:
                    col[index_of[name]] = k
            cache[names] = col
        if (col < 0).all():
            continue
        carried = frozenset(n for n in names if n in index_of)
        if first_set is None:
            first_set, first_kept = carried, i
        elif carried != first_set:
            raise RecordingError(
                f"{where}: message {i} carries joints {sorted(carried)}; expected the same joints in "
                f"every message, as message {first_kept} ({sorted(first_set)})"
            )
        for key in keys:
            n = len(r[key])
            if n not in (len(names), 0) or (key == "position" and n != len(names)):
                allowed = f"{len(names)}" if key == "position" else f"{len(names)} or 0"
                raise RecordingError(
                    f"{where}: message {i} {key}: expected {allowed} values (one per name), found {n}"
                )
        ignored.update(n for n in names if n not in index_of)
        keep[i] = True
        columns.append(col)
    if first_set is None:
        found = sorted({n for r in rows for n in r["name"]})[:12]
        raise RecordingError(
            f"{where}: no message carries any of the expected joints {list(target)[:4]}...; found "
            f"names {found}"
        )
    col = columns[0]
    present = col >= 0
    missing = [name for name, p in zip(target, present, strict=True) if not p]
    if missing and fill is None:
        raise RecordingError(f"{where}: joints {missing} missing; expected all of {list(target)}")
    kept_rows = [r for r, k in zip(rows, keep, strict=True) if k]
    out: dict[str, np.ndarray] = {}
    notes = []
    for key in keys:
        arr = np.full((len(kept_rows), len(target)), np.nan)
        if key == "position" and fill is not None:
            arr[:] = fill
        recorded = [k for k, r in enumerate(kept_rows) if len(r[key])]
        if len(recorded) < len(kept_rows):
            lacking = len(kept_rows) - len(recorded)
            some = f" in {lacking} of {len(kept_rows)} messages" if recorded else ""
            notes.append(f"{where}: {key} not recorded{some} (NaN)")
        for k in recorded:
            values = np.asarray(kept_rows[k][key], np.float64)
            c = columns[k]
            arr[k, present] = values[c[present]]
        out[key] = arr
    if missing:
        nan = " (velocity and effort NaN)" if len(keys) > 1 else ""
        notes.append(
            f"{where}: {int(present.sum())} of the {len(target)} joints recorded; {len(missing)} "
            f"missing {missing}, set to the default pose{nan}"
        )
    if ignored:
        notes.append(
            f"{where}: ignored {len(ignored)} joints not among the {len(target)} expected: {sorted(ignored)}"
        )
    skipped = len(rows) - int(keep.sum())
    if skipped:
        notes.append(f"{where}: {skipped} of {len(rows)} messages carry none of these joints; skipped")
    return out, keep, notes
