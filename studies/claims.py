"""Claims tables: a paper's statement, the number that checks it, and the verdict."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .._io import write_csv, write_text

__all__ = ["Claim", "format_claims", "write_claims"]


@dataclass(frozen=True)
class Claim:
    """One checked statement.

    Attributes
    ----------
    id : str
        Short identifier, e.g. ``"4a"``.
    statement : str
        The paper's claim in a sentence.
    evidence : str
        The number(s) computed to check it, with units.
    criterion : str
        What the numbers must satisfy.
    passed : bool
        Whether they do.
    """

    id: str
    statement: str
    evidence: str
    criterion: str
    passed: bool

    @property
    def verdict(self) -> str:
        """``"PASS"`` or ``"FAIL"``."""
        return "PASS" if self.passed else "FAIL"


def format_claims(claims: Sequence[Claim]) -> str:
    """Aligned plain-text table of claims (for stdout)."""
    header = ("id", "verdict", "statement", "evidence", "criterion")
    rows = [(c.id, c.verdict, c.statement, c.evidence, c.criterion) for c in claims]
    widths = [max(len(r[k]) for r in [header, *rows]) for k in range(len(header))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(x.ljust(w) for x, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(line.rstrip() for line in lines)


def write_claims(out_dir: Path, claims: Sequence[Claim]) -> list[Path]:
    """Write ``claims.csv`` and ``claims.md`` atomically into ``out_dir``."""
    rows = [(c.id, c.statement, c.evidence, c.criterion, c.verdict) for c in claims]
    csv_path = write_csv(
        out_dir / "claims.csv", ("id", "statement", "evidence", "criterion", "verdict"), rows
    )
    md = ["| id | statement | evidence | criterion | verdict |", "|---|---|---|---|---|"]
    md += ["| " + " | ".join(x.replace("|", "\\|") for x in r) + " |" for r in rows]
    md_path = write_text(out_dir / "claims.md", "\n".join(md) + "\n")
    return [csv_path, md_path]
