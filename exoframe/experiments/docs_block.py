"""A generated block of a docs page: the text between two marker lines, read and replaced in place
(:mod:`exoframe.experiments.table3`, :mod:`exoframe.experiments.stability_docs`)."""

from __future__ import annotations

from pathlib import Path


def read_block(path: Path, begin: str, end: str) -> str:
    """The text between the markers ``begin`` and ``end`` in ``path``, without its surrounding newlines."""
    text = Path(path).read_text()
    i, j = text.index(begin) + len(begin), text.index(end)
    return text[i:j].strip("\n")


def replace_block(path: Path, begin: str, end: str, body: str) -> None:
    """Replace the text between the markers in ``path`` with ``body`` (on lines of its own)."""
    p = Path(path)
    text = p.read_text()
    i, j = text.index(begin) + len(begin), text.index(end)
    p.write_text(text[:i] + "\n" + body + "\n" + text[j:])
