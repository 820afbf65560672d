"""Generated blocks of the write-ups: the text between ``<!-- generated:NAME -->`` and
``<!-- /generated:NAME -->`` that a ``make_*.py`` script rewrites from the committed results,
keeping the prose around it."""

from __future__ import annotations

import re
from pathlib import Path


def _pattern(name: str) -> re.Pattern:
    """Groups: the start marker with its newline, the body, the end marker."""
    return re.compile(rf"(<!-- generated:{name} -->\n)(.*?)(<!-- /generated:{name} -->)", re.S)


def replace_block(text: str, name: str, body: str) -> str:
    """``text`` with the body of its block ``name`` replaced (unchanged if it has none)."""
    return _pattern(name).sub(lambda m: m.group(1) + body + m.group(3), text)


def block_body(text: str, name: str) -> str:
    """The body of block ``name`` of ``text`` ("" if absent)."""
    found = _pattern(name).search(text)
    return found.group(2) if found else ""


def write_block(doc: Path, name: str, body: str, header: str = "") -> None:
    """Replace block ``name`` of ``doc``; a file without it (or none) gets ``header`` and the
    block."""
    old = doc.read_text() if doc.exists() else ""
    if _pattern(name).search(old):
        doc.write_text(replace_block(old, name, body))
    else:
        doc.write_text(f"{header}<!-- generated:{name} -->\n{body}<!-- /generated:{name} -->\n")
