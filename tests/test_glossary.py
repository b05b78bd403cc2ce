"""``docs/glossary.md`` lists every symbol once, and the pages use one meaning per symbol.

* The parameter rows are the :class:`rwsteer.models.Parameters` field metadata (symbol,
  unit, meaning, in field order), and the state rows the units of
  :data:`rwsteer.models.STATE_UNITS`.
* No symbol has two rows (one meaning per symbol).
* Every symbol in the mathematics of the checked pages has a row (the symbols are read
  from the ``$...$`` and ``$$...$$`` spans by a small TeX tokenizer); Errata may also
  use the printed paper's symbols of the glossary's last table.
* A table of forbidden usages catches the double meanings that were on the pages (the
  understeer gradient as a bare ``K``, a linkage sign ``σ``, ``C`` for a generic
  stiffness next to the output matrix ``C``, the vehicle axes as ``x``, ``y``, ``z``
  next to the state vector ``x`` ...).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rwsteer.models import STATE_UNITS, Parameters

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
GLOSSARY = "glossary.md"

CHECKED_PAGES = (
    "architecture.md",
    "bibliography.md",
    "conventions.md",
    "designs.md",
    "errata.md",
    "export-c.md",
    "getting-started.md",
    "glossary.md",
    "howto-own-machine.md",
    "index.md",
    "limitations.md",
    "models.md",
    "reference-vehicle.md",
    "study.md",
    "testing.md",
    "validity.md",
)
"""Pages whose symbols are checked (add a page here once its symbols are in the glossary)."""

PAPER_PAGES = ("errata.md", "glossary.md")
"""Pages that quote the printed paper and may use its symbols."""


# ----------------------------------------------------------------- a small TeX tokenizer
_SKIP = frozenset(
    [
        r"\frac",
        r"\dfrac",
        r"\tfrac",
        r"\sqrt",
        r"\left",
        r"\right",
        r"\cdot",
        r"\cdots",
        r"\ldots",
        r"\dots",
        r"\quad",
        r"\qquad",
        r"\times",
        r"\Big",
        r"\big",
        r"\Bigl",
        r"\Bigr",
        r"\bigl",
        r"\bigr",
        r"\underbrace",
        r"\overbrace",
        r"\le",
        r"\ge",
        r"\leq",
        r"\geq",
        r"\ll",
        r"\gg",
        r"\pm",
        r"\mp",
        r"\to",
        r"\infty",
        r"\in",
        r"\approx",
        r"\sim",
        r"\ne",
        r"\neq",
        r"\succ",
        r"\succeq",
        r"\prec",
        r"\preceq",
        r"\otimes",
        r"\sum",
        r"\int",
        r"\prod",
        r"\sin",
        r"\cos",
        r"\tan",
        r"\arctan",
        r"\arccos",
        r"\arcsin",
        r"\det",
        r"\max",
        r"\min",
        r"\exp",
        r"\log",
        r"\log_2",
        r"\arg",
        r"\lvert",
        r"\rvert",
        r"\lVert",
        r"\rVert",
        r"\lceil",
        r"\rceil",
        r"\lfloor",
        r"\rfloor",
        r"\partial",
        r"\ast",
        r"\overline",
        r"\dagger",
        r"\cup",
        r"\cap",
        r"\forall",
        r"\mid",
        r"\colon",
        r"\lim",
        r"\dim",
        r"\Re",
        r"\Im",
        r"\circ",
        r"\prime",
    ]
)
_ACCENTS = ("\\dot", "\\ddot", "\\bar", "\\hat", "\\tilde")
_DERIVATIVE = ("\\dot", "\\ddot", "\\bar")  # \bar: the paper's lost double dots
_CONVENTION_LABELS = ("iso", "paper")
"""Subscripts naming the convention of a quantity (``A_\\text{iso}``): the same symbol."""
_TOKEN = re.compile(
    r"(?P<accent>(?:\\(?:dot|ddot|bar|hat|tilde)(?![a-zA-Z])\s*)?)"
    r"(?P<base>\\mathcal\s*\{?[A-Z]\}?|\\[A-Za-z]+|[A-Za-z])"
    r"(?P<sub>_\s*(?:\{(?:[^{}]|\{[^{}]*\})*\}|\\(?:text|mathrm|mathcal)\s*\{[^{}]*\}"
    r"|\\[A-Za-z]+|[A-Za-z0-9]))?"
    r"(?P<star>\^\s*(?:\*|\\ast|\{\s*(?:\*|\\ast)\s*\}))?"
)


def _canonical_sub(sub: str) -> str:
    sub = sub.lstrip("_").strip()
    sub = re.sub(r"\\(?:text|mathrm|mathcal)\s*\{([^{}]*)\}", r"\1", sub)
    sub = re.sub(r"\\(max|min)\b", r"\1", sub)
    return sub.replace("{", "").replace("}", "").replace(" ", "")


def _math_spans(text: str) -> list[tuple[int, str]]:
    """``(line, tex)`` of every math span outside code blocks and code spans."""
    spans: list[tuple[int, str]] = []
    text = re.sub(
        r"^(```|~~~).*?^\1", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.M | re.S
    )
    text = re.sub(r"`[^`\n]*`", lambda m: " " * len(m.group(0)), text)
    inline = r"\$((?:[^$\n]|\n(?![ \t]*\n))+?)\$"  # may span lines, not paragraphs
    for m in re.finditer(r"\$\$(.+?)\$\$|" + inline, text, flags=re.S):
        spans.append((text.count("\n", 0, m.start()) + 1, m.group(1) or m.group(2)))
    return spans


def symbols(tex: str) -> list[str]:
    """The symbols of one math span, canonical: ``K_\\text{us}`` -> ``K_us``."""
    tex = re.sub(r"\\\\(\[[^\]]*\])?", " ", tex)  # line breaks with their spacing
    tex = re.sub(r"\\mathrm\s*d(?![a-zA-Z{])", " ", tex)  # the differential d
    tex = re.sub(r"\^\s*(\\mathsf\s*\{[A-Z]\}|\\mathsf\s*[A-Z])", " ", tex)  # transposes
    tex = re.sub(r"(?<!_)\s*\\(?:text|mathrm|operatorname|texttt)\s*\{[^{}]*\}", " ", tex)
    tex = re.sub(r"\\(?:begin|end)\s*\{[^{}]*\}", " ", tex)
    out: list[str] = []
    for m in _TOKEN.finditer(tex):
        base = re.sub(r"\\mathcal\s*\{?([A-Z])\}?", r"\\mathcal{\1}", m.group("base"))
        base = {"\\imath": "i", "\\jmath": "j"}.get(base, base)  # dotless i under a dot
        if base in _SKIP or base in _ACCENTS or base in ("\\,", "\\;", "\\!"):
            continue
        if base.startswith("\\") and base[1:] in ("mathsf", "mathrm", "text", "operatorname"):
            continue
        accent = m.group("accent").strip()
        sub = _canonical_sub(m.group("sub") or "")
        if sub in _CONVENTION_LABELS:
            sub = ""
        if base.startswith("\\log"):
            continue
        sep = " " if accent and not base.startswith("\\") else ""
        star = "^*" if m.group("star") else ""  # d^* is a symbol of its own
        out.append(f"{accent}{sep}{base}" + (f"_{sub}" if sub else "") + star)
    return out


def _without_accent(symbol: str, accents: tuple[str, ...]) -> str:
    for a in accents:
        if symbol.startswith(a):
            return symbol[len(a) :].lstrip()
    return symbol


# ----------------------------------------------------------------- the glossary's tables
def _read(page: str) -> str:
    return (DOCS / page).read_text(encoding="utf-8")


def _cells(line: str) -> list[str]:
    parts = re.split(r"(?<!\\)\|", line.strip()[1:-1])
    return [p.strip() for p in parts]


def _tables(page: str) -> list[tuple[list[str], list[list[str]]]]:
    """``(header, rows)`` of every table of a page."""
    out: list[tuple[list[str], list[list[str]]]] = []
    block: list[str] = []
    for line in [*_read(page).splitlines(), ""]:
        if line.startswith("|"):
            block.append(line)
        elif block:
            out.append((_cells(block[0]), [_cells(ln) for ln in block[2:]]))
            block = []
    return out


def _symbol_rows(paper: bool) -> list[tuple[list[str], list[str]]]:
    """``(symbols, row)`` of the glossary's symbol tables (or of its paper table)."""
    key = "printed symbol" if paper else "symbol"
    rows = []
    for header, body in _tables(GLOSSARY):
        if header[0] != key:
            continue
        for row in body:
            syms = [s for tex in re.findall(r"\$([^$]+)\$", row[0]) for s in symbols(tex)]
            rows.append((syms, row))
    return rows


def _table_with(column: str) -> list[dict[str, str]]:
    for header, body in _tables(GLOSSARY):
        if column in header:
            return [dict(zip(header, row, strict=True)) for row in body]
    raise AssertionError(f"glossary.md has no table with a {column!r} column")


# ----------------------------------------------------------------- metadata
def _tex_to_code(tex: str) -> str:
    """``$i_{ST}$`` -> ``i_ST``, ``$\\mu$`` -> ``mu``, ``$U_\\text{max}$`` -> ``U_max``."""
    (sym,) = symbols(tex.strip("$"))
    return sym.lstrip("\\")


def test_parameter_rows_are_the_parameter_metadata() -> None:
    rows = _table_with("parameter")
    fields = Parameters.__dataclass_fields__
    assert [r["parameter"].strip("`") for r in rows] == list(Parameters.symbols())
    for r in rows:
        name = r["parameter"].strip("`")
        meta = fields[name].metadata
        assert r["unit"] == meta["unit"].replace("^2", "²"), name
        assert r["meaning"] == meta["description"], name
        assert _tex_to_code(r["symbol"]) == name, f"{r['symbol']} is not the symbol of {name}"


def test_state_rows_are_the_state_units() -> None:
    rows = _table_with("name")
    assert {r["name"].strip("`"): r["unit"] for r in rows} == STATE_UNITS
    for r in rows:
        name = r["name"].strip("`")
        (sym,) = symbols(r["symbol"].strip("$"))
        code = sym.replace("\\dot", "").replace("\\", "").replace("varphi", "phi")
        assert code == name.removesuffix("_dot"), f"{r['symbol']} is not the symbol of {name}"
        assert ("\\dot" in r["symbol"]) == name.endswith("_dot"), name


# ----------------------------------------------------------------- one meaning per symbol
@pytest.mark.parametrize("paper", [False, True], ids=["rwsteer", "paper"])
def test_every_symbol_has_one_row(paper: bool) -> None:
    seen: dict[str, str] = {}
    for syms, row in _symbol_rows(paper):
        assert syms, f"glossary row without a symbol: {row}"
        for s in syms:
            assert s not in seen, f"{s} has two rows: {seen[s]!r} and {row[0]!r}"
            seen[s] = row[0]


def _glossary_symbols(paper: bool) -> set[str]:
    return {s for syms, _ in _symbol_rows(paper) for s in syms}


@pytest.mark.parametrize("page", CHECKED_PAGES)
def test_every_symbol_on_the_page_is_in_the_glossary(page: str) -> None:
    known = _glossary_symbols(False)
    if page in PAPER_PAGES:
        known |= _glossary_symbols(True)
    missing: dict[str, int] = {}
    for line, tex in _math_spans(_read(page)):
        for s in symbols(tex):
            if s in known or _without_accent(s, _DERIVATIVE) in known:
                continue
            missing.setdefault(s, line)
    assert not missing, f"{page}: symbols not in glossary.md: " + ", ".join(
        f"{s} (line {n})" for s, n in sorted(missing.items(), key=lambda kv: kv[1])
    )


def test_tokenizer() -> None:
    """The tokenizer reads subscripts, accents and commands the way the pages write them."""
    assert symbols(r"K_\text{us} = \frac{m\,(b C_R - a C_F)}{l\,C_F C_R}") == [
        "K_us", "m", "b", "C_R", "a", "C_F", "l", "C_F", "C_R"
    ]  # fmt: skip
    assert symbols(r"\dot\theta + \hat C_F\,\alpha_v - i_{ST}") == [
        "\\dot\\theta", "\\hat C_F", "\\alpha_v", "i_ST"
    ]  # fmt: skip
    assert symbols(r"A_\text{paper} = T\,A_\text{iso}\,T, \ x^\mathsf{T}") == [
        "A",
        "T",
        "A",
        "T",
        "x",
    ]
    assert symbols(r"\mathrm d\delta/\mathrm d\theta \quad 9.8\ \mathrm{m/s^2}") == [
        "\\delta", "\\theta"
    ]  # fmt: skip
    assert symbols(r"\begin{bmatrix} a \\[2ex] U_\max & U_{max} \end{bmatrix}") == [
        "a", "U_max", "U_max"
    ]  # fmt: skip
    assert symbols(r"M_\mathcal{D}(A, P) \prec 0") == ["M_D", "A", "P"]
    assert symbols(r"\dot\imath + \dot i") == ["\\dot i", "\\dot i"]
    assert symbols(r"d^* + d^\ast + d^2 + \mathcal{M}_\mathcal{D}") == [
        "d^*",
        "d^*",
        "d",
        "\\mathcal{M}_D",
    ]


# ----------------------------------------------------------------- forbidden usages
_NOT_SUB = r"(?![_\w{])"  # not followed by a subscript or more letters
_BARE = r"(?<![\\\w{])"  # not part of a command or a longer name
FORBIDDEN: tuple[tuple[str, str, str], ...] = (
    # (pages, regex on the math, what to write instead); "*" = every checked page
    ("*", rf"{_BARE}K{_NOT_SUB}\s*v\^2", "understeer gradient K_us, not K (the gain)"),
    ("*", rf"l\s*/\s*K{_NOT_SUB}", "understeer gradient K_us, not K (the gain)"),
    ("*", rf"{_BARE}K{_NOT_SUB}\s*=\s*\\d?frac\{{m", "understeer gradient K_us, not K"),
    ("*", rf"{_BARE}K{_NOT_SUB}\s*[<>]\s*0", "understeer gradient K_us, not K"),
    ("*", rf"{_BARE}g{_NOT_SUB}\s*=\s*R", "emulation gain constant kappa, not g (gravity)"),
    ("*", rf"s_R\s*(\\,)?\s*g{_NOT_SUB}", "emulation gain constant kappa, not g (gravity)"),
    ("*", r"\\sigma\s*(\\,)?\s*\\frac\{\\theta", "linkage sign s_delta, not sigma (decay)"),
    ("*", r"\\sigma\^2|\\sigma\s*(\\,)?\s*M|\\sigma\s*=\s*\\begin", "linkage sign s_delta"),
    ("*", r"\\theta\s*=\s*\\arccos|\\(sin|cos)\s*\\theta", "sector half-angle gamma, not theta"),
    ("*", rf"{_BARE}M{_NOT_SUB}", "a moment is M_K, M_v or M_z; bare M has no meaning"),
    ("*", rf"{_BARE}T{_NOT_SUB}\s*/\s*G|{_BARE}T{_NOT_SUB}\s*=\s*\\tau", "weave G_tau, not T"),
    ("*", rf"{_BARE}G{_NOT_SUB}", "weave responses are G_tau and G_a"),
    ("*", rf"{_BARE}C{_NOT_SUB}\s*(\\,)?\s*\\alpha", "generic stiffness C_alpha, not C"),
    ("*", rf"t\s*(\\,)?\s*C{_NOT_SUB}\s*/|C\s*,\s*\\alpha\s*=", "generic stiffness C_alpha"),
    ("*", r"B\s*C\s*D|D\s*\\sin|B\s*\\alpha", "magic formula B_mf, C_mf, D_mf, E_mf"),
    ("*", r"u\s*=\s*\[\\delta_F", "u is the motor voltage; the input vector is w"),
    ("*", r"f\(x,\s*u|h\(x,\s*u|\\partial [fh]\s*/\s*\\partial u", "input vector w, not u"),
    ("*", r"\\alpha_\{?\\?(text\{)?virt", "the virtual slip angle is alpha_v"),
    ("*", r"e\^\{-\\sigma\s*t\}", "t is the pneumatic trail: say 'time constant 1/sigma'"),
    ("*", r"1\s*(±|\\pm)\s*(δ|\\delta)\)", "the stiffness mismatch is Delta_C, not delta"),
    ("*", r"\(N,\s*n,\s*m\)|\(N,\s*p,", "dimensions n, n_u, n_y (m is the mass, p the parameters)"),
    ("*", r"\\mathrm\s*d\s*i\s*/\s*\\mathrm\s*d\s*t|\\frac\{\\mathrm\s*di\}", "write \\dot\\imath"),
    ("*", r"(?<![\w\\])w_\\text\{(iso|paper)\}", "eigenvectors are the columns of V"),
)
FORBIDDEN_TEXT: tuple[tuple[str, str, str], ...] = (
    # (pages, regex on the text outside code, what to write instead)
    ("*", r"\$[xyz]\$[ -]axis|along \$[xyz]\$|about \$z\$|normal to \$z\$", "axes X_V, Y_V, Z_V"),
    ("*", r"\(\$\+y\$\)|\(\$x\$[–-]\$y\$\)", "axes X_V, Y_V, Z_V"),
)


def _prose(text: str) -> str:
    text = re.sub(
        r"^(```|~~~).*?^\1", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.M | re.S
    )
    return re.sub(r"`[^`\n]*`", lambda m: " " * len(m.group(0)), text)


def _cases() -> list[tuple[str, str, str, bool]]:
    out = []
    for rules, math in ((FORBIDDEN, True), (FORBIDDEN_TEXT, False)):
        for pages, pattern, why in rules:
            for page in CHECKED_PAGES if pages == "*" else pages.split(","):
                out.append((page, pattern, why, math))
    return out


@pytest.mark.parametrize(("page", "pattern", "why", "math"), _cases())
def test_no_forbidden_usage(page: str, pattern: str, why: str, math: bool) -> None:
    text = _read(page)
    if math:
        hits = [(n, m.group(0)) for n, tex in _math_spans(text) for m in re.finditer(pattern, tex)]
    else:
        prose = _prose(text)
        hits = [
            (prose.count("\n", 0, m.start()) + 1, m.group(0)) for m in re.finditer(pattern, prose)
        ]
    assert not hits, f"{page}: {why}: " + "; ".join(f"line {n}: {h!r}" for n, h in hits)
