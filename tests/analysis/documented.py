"""The column tables of docs/command_line.md, read as a user reads them."""

from __future__ import annotations

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs" / "command_line.md"


def documented_columns(section: str, legs: int = 3) -> list:
    """The names in the first column of the ``| column | unit | what |`` table
    under the heading starting ``## section``, ``{i}`` expanded to the legs
    1..legs in place; a row naming no column literally (``one column per
    ...``) gives ``"*"``."""
    text = DOCS.read_text()
    body = text.split(f"\n## {section}", 1)[1].split("\n## ", 1)[0]
    table = body.split("| column | unit | what |", 1)[1].split("\n\n", 1)[0]
    names = []
    for line in table.strip().splitlines()[1:]:
        first = line.split("|")[1].strip()
        if not first.startswith("`"):
            names.append("*")
            continue
        for name in re.findall(r"`([^`]+)`", first):
            names += [name.format(i=i) for i in range(1, legs + 1)] if "{i}" in name else [name]
    return names
