"""Claims tables: a paper's statement, the number that checks it, and the verdict.

Every reproduction study (:func:`~rwsteer.studies.fig2_study`,
:func:`~rwsteer.studies.fig4_study`, :func:`~rwsteer.studies.fig5_study`,
:func:`~rwsteer.studies.validity_study`) returns a result that satisfies
:class:`StudyResult`: the same five members on each, so a caller can print, check and
write any of them without knowing which study ran::

    result = fig4_study()
    print(result.claims_table())      # aligned text table of the claims
    result.passed                     # True when every claim passes
    rows = result.summary()           # JSON-ready rows of the study's main table
    files = result.write("out", force=True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from .._io import write_csv, write_text

__all__ = ["Claim", "StudyResult", "claim_rows", "format_claims", "write_claims"]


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


@runtime_checkable
class StudyResult(Protocol):
    """What every reproduction study returns.

    Satisfied by :class:`~rwsteer.studies.Fig2Result`,
    :class:`~rwsteer.studies.Fig4Result`, :class:`~rwsteer.studies.Fig5Result` and
    :class:`~rwsteer.studies.ValidityResult`; ``isinstance(result, StudyResult)``
    works at run time (it checks that the members exist, not their signatures).
    """

    def claims(self) -> tuple[Claim, ...]:
        """The paper's statements checked on the machine, in table order."""
        ...

    def summary(self) -> list[dict[str, Any]]:
        """Rows of the study's main table (one per claim, speed or case; see each result).

        Every value is a JSON-ready scalar (``str``, ``int``, ``float``, ``bool`` or
        ``None``), so ``json.dumps(result.summary())`` always works.
        """
        ...

    def claims_table(self) -> str:
        """The claims as an aligned plain-text table (:func:`format_claims`)."""
        ...

    def write(self, out_dir: str | Path, *, force: bool = False) -> list[Path]:
        """Write the study's files, the claims among them, into ``out_dir``.

        Parameters
        ----------
        out_dir
            Output folder; created if missing.
        force
            Write into a non-empty folder (files of the same name are replaced).

        Returns
        -------
        list of Path
            The written files.
        """
        ...

    @property
    def passed(self) -> bool:
        """Whether every claim passes (a FAIL is a finding about the paper, not an error)."""
        ...


def format_claims(claims: Sequence[Claim]) -> str:
    """Aligned plain-text table of claims (for stdout)."""
    header = ("id", "verdict", "statement", "evidence", "criterion")
    rows = [(c.id, c.verdict, c.statement, c.evidence, c.criterion) for c in claims]
    widths = [max(len(r[k]) for r in [header, *rows]) for k in range(len(header))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(x.ljust(w) for x, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(line.rstrip() for line in lines)


def claim_rows(claims: Sequence[Claim]) -> list[dict[str, Any]]:
    """One JSON-ready row per claim.

    Returns
    -------
    list of dict
        Keys ``id``, ``statement``, ``evidence``, ``criterion`` (str), ``passed``
        (bool) and ``verdict`` (``"PASS"`` or ``"FAIL"``).

    Examples
    --------
    >>> claim_rows([Claim("1", "s", "e = 2", "e > 1", True)])  # doctest: +NORMALIZE_WHITESPACE
    [{'id': '1', 'statement': 's', 'evidence': 'e = 2', 'criterion': 'e > 1',
      'passed': True, 'verdict': 'PASS'}]
    """
    return [
        {
            "id": c.id,
            "statement": c.statement,
            "evidence": c.evidence,
            "criterion": c.criterion,
            "passed": c.passed,
            "verdict": c.verdict,
        }
        for c in claims
    ]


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
