"""Data files of the toolkit (MJCF models, objects, keyframes), resolved from the package."""

from pathlib import Path

ROOT: Path = Path(__file__).resolve().parent


def path(*parts: str) -> Path:
    """Absolute path of an asset, e.g. ``path("mjcf", "humanoid.xml")``."""
    return ROOT.joinpath(*parts)
