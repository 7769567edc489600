"""Task configuration dataclasses from their JSON form (``config.json``'s ``task``).

``dataclasses.asdict`` and JSON turn tuples into lists and nested dataclasses into dicts; this
turns them back, one level of nesting deep (every RL task config is that shape).
"""

from __future__ import annotations

from typing import Any


def _tuples(d: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


def from_json_dict[T](cls: type[T], raw: dict[str, Any], nested: dict[str, type]) -> T:
    """``cls`` built from ``raw``: the fields named in ``nested`` from their dataclass types,
    lists as tuples at both levels; a nested field missing from ``raw`` keeps its default."""
    top = {k: v for k, v in raw.items() if k not in nested}
    inner = {k: kind(**_tuples(raw[k])) for k, kind in nested.items() if k in raw}
    return cls(**_tuples(top), **inner)
