"""Writing results into markdown files: the blocks between markers that ``compare --readme`` owns,
written atomically."""

from __future__ import annotations

from pathlib import Path

from hero_sumo.analysis.tables import table
from hero_sumo.rundir import atomic_text

README_BEGIN = "<!-- results table: written by python -m hero_sumo.compare --readme; do not edit by hand -->"
README_END = "<!-- end of results table -->"


def across_markers(block: str = "scenarios") -> tuple[str, str]:
    """The lines around the table ``compare --across --readme --block BLOCK`` owns."""
    return (f"<!-- {block} table: written by python -m hero_sumo.compare --across --readme; do not edit by hand -->",
            f"<!-- end of {block} table -->")


def replace_block(path: Path, begin: str, end: str, body: str, what: str) -> None:
    text = path.read_text()
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"{path}: needs one line {begin!r} and, after it, one line {end!r} "
                         f"around {what}; add them where the table goes")
    head, rest = text.split(begin)
    _, tail = rest.split(end)
    atomic_text(path, f"{head}{begin}\n{body}\n{end}{tail}")


def update_readme(path: Path, summary: dict) -> None:
    """Replace the block between README_BEGIN and README_END with the table of ``summary``."""
    replace_block(path, README_BEGIN, README_END, table(summary), "the results table")
