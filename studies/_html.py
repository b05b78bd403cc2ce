"""The report's HTML cells and tables, shared by every section of it."""

from __future__ import annotations

import html
import math
from typing import Any

import numpy as np

__all__ = ["fmt_cell", "html_table"]


def fmt_cell(x: Any, digits: int = 4) -> str:
    """A table cell: ``digits`` significant digits, yes/no for a flag, "–" for None/NaN."""
    if x is None:
        return "–"
    if isinstance(x, bool | np.bool_):
        return "yes" if x else "no"
    f = float(x)
    if not math.isfinite(f):
        return "–"
    return f"{f:.{digits}g}"


def html_table(header: list[str], rows: list[list[str]]) -> str:
    """An HTML table of text cells (escaped here)."""
    h = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows
    )
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"
