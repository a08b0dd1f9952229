"""The benchmark report: Markdown printed as it is written, and the machine's name."""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass, field

from riemann.tables import markdown_header, markdown_row, markdown_table


@dataclass
class Report:
    """Markdown sections, printed as they are completed."""

    lines: list[str] = field(default_factory=list)

    def add(self, *lines: str) -> None:
        for line in lines:
            print(line, flush=True)
        self.lines.extend(lines)

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        self.add(markdown_table(header, rows), "")

    def header(self, header: list[str]) -> None:
        """Start a table whose rows come as they are measured (:meth:`row`)."""
        self.add(markdown_header(header))

    def row(self, row: list[str]) -> None:
        self.add(markdown_row(row))


def machine_name() -> str:
    """A file-name slug for the hardware: CPU model and core count."""
    name = platform.processor() or "cpu"
    try:
        with open("/proc/cpuinfo") as f:
            name = next(x.split(":", 1)[1] for x in f if x.startswith("model name"))
    except (OSError, StopIteration):
        pass
    name = f"{name}-{os.cpu_count()}cpu"
    slug = "".join(c if c.isalnum() else "-" for c in name.strip().lower())
    return "-".join(p for p in slug.split("-") if p and p not in ("r", "tm", "processor"))
