"""Every design reference in the code resolves inside the repository, in ``docs/architecture.md``.

A reference is ``docs/architecture.md §N`` (or ``§N.M``), with or without the rST backquotes,
written in any ``.py`` file of the project or in its Markdown pages (``docs/``, the README;
``[architecture.md §5.3](...)`` there); it must name a numbered section of the page
(``## N. Title`` or ``### N.M Title``). References to the old design document outside the
repository (``DESIGN §N``, ``DESIGN section N``) fail: a clone does not have it.
"""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "docs" / "architecture.md"
SCANNED = ("handroid_data", "envs", "recorders", "policies", "tests", "benchmarks", "plugins")
REFERENCE = re.compile(r"architecture\.md`{0,2}\s*§\s*(\d+(?:\.\d+)?)")
"""A reference into the page; group 1 is the section number."""
OUTSIDE = re.compile(r"\bDESIGN\b\s*(?:§|section\b)")
HEADING = re.compile(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", flags=re.MULTILINE)


def sections() -> set[str]:
    """The numbers of the page's numbered sections (``"2"``, ``"5.3"``)."""
    return set(HEADING.findall(PAGE.read_text()))


def scanned_files() -> list[Path]:
    """Every ``.py`` file under :data:`SCANNED`, the Markdown pages in ``docs/`` and the README."""
    code = [p for top in SCANNED for p in sorted((REPO / top).rglob("*.py"))]
    return code + sorted((REPO / "docs").glob("*.md")) + [REPO / "README.md"]


def references() -> list[tuple[str, int, str]]:
    """(file, line, section) of every reference into the page in :func:`scanned_files`."""
    found = []
    for path in scanned_files():
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            found += [(path.relative_to(REPO).as_posix(), number, s) for s in REFERENCE.findall(line)]
    return found


def test_the_page_has_its_numbered_sections() -> None:
    assert {"1", "2", "3", "4", "5", "5.1", "5.2", "5.3", "6"} <= sections()


def test_every_reference_in_the_code_names_a_section_of_the_page() -> None:
    refs = references()
    assert len(refs) >= 8  # the references that used to point outside the repository
    have = sections()
    bad = [f"{path}:{line}: §{s}" for path, line, s in refs if s not in have]
    assert not bad, f"references to sections {PAGE.name} does not have:\n  " + "\n  ".join(bad)


def test_no_reference_points_outside_the_repository() -> None:
    bad = [
        f"{path.relative_to(REPO)}:{number}: {line.strip()}"
        for path in scanned_files()
        for number, line in enumerate(path.read_text().splitlines(), start=1)
        if OUTSIDE.search(line) and path != Path(__file__).resolve()
    ]
    assert not bad, "design references outside the repository (point them at docs/architecture.md):\n  " + (
        "\n  ".join(bad)
    )
