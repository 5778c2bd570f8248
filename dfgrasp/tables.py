"""A plain table of strings, rendered as Markdown, aligned console text or CSV.

Reports, run comparisons and regression checks all print tables; cells are formatted once
(numbers through ``num``/``pct``/``rate``) so the three renderings agree.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

MISSING = "—"  # a value that does not exist (no episodes, no paper row)


def _absent(value: float | None) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def num(value: float | None, digits: int = 2) -> str:
    return MISSING if _absent(value) else f"{value:.{digits}f}"


def pct(value: float | None) -> str:
    """A percentage already in percent (the paper's MAPE)."""
    return MISSING if _absent(value) else f"{value:.1f}"


def rate(value: float | None) -> str:
    """A share in [0, 1], shown as the paper does (0.667)."""
    return MISSING if _absent(value) else f"{value:.3f}"


def delta(value: float | None, digits: int = 3) -> str:
    return MISSING if _absent(value) else f"{value:+.{digits}f}"


@dataclass(frozen=True)
class Table:
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]

    def __post_init__(self) -> None:
        for row in self.rows:
            if len(row) != len(self.columns):
                raise ValueError(f"row {row} has {len(row)} cells for {len(self.columns)} columns")

    def markdown(self) -> str:
        def line(cells: tuple[str, ...]) -> str:
            return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

        rule = "|" + "|".join("---" for _ in self.columns) + "|"
        return "\n".join([line(self.columns), rule, *(line(r) for r in self.rows)])

    def text(self) -> str:
        widths = [max(len(c), *(len(r[i]) for r in self.rows)) if self.rows else len(c)
                  for i, c in enumerate(self.columns)]

        def line(cells: tuple[str, ...]) -> str:
            return "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()

        return "\n".join([line(self.columns), line(tuple("-" * w for w in widths)),
                          *(line(r) for r in self.rows)])

    def csv(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.columns)
        writer.writerows([("" if c == MISSING else c) for c in r] for r in self.rows)
        return buf.getvalue()
