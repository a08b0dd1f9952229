"""Result tables as Markdown and CSV, from one list of rows, so both always agree."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from riemann.files import write_text


def markdown_row(cells: Sequence[Any]) -> str:
    """One row of a GitHub Markdown table; cells are written with ``str``."""
    return "| " + " | ".join(str(c) for c in cells) + " |"


def markdown_header(header: Sequence[str]) -> str:
    """The header row and the rule beneath it."""
    return markdown_row(header) + "\n|" + "---|" * len(header)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub Markdown table."""
    for i, row in enumerate(rows):
        if len(row) != len(header):
            raise ValueError(f"row {i} has {len(row)} cells, the header {len(header)}")
    return "\n".join([markdown_header(header), *(markdown_row(r) for r in rows)])


def write_csv(
    path: str | os.PathLike, header: Sequence[str], rows: Sequence[Sequence[Any]]
) -> Path:
    """Write the rows as CSV atomically."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return write_text(path, buf.getvalue())
