"""The documentation in ``docs/`` cannot drift from the code and the vehicle file.

* ``docs/reference-vehicle.md`` embeds exactly the table printed by
  ``tools/vehicle_table.py``, with one row per parameter symbol, and its values and
  sources are those of the TOML file (read here independently with :mod:`tomllib`).
* It also embeds exactly the range table of ``tools/vehicle_table.py --ranges``: one
  row per parameter and per other numeric input, with the range the code checks.
* ``docs/conventions.md`` lists the state, input and output orders and the units that
  :func:`rwsteer.models.symbolic_system` and :data:`rwsteer.models.STATE_UNITS` use.
* Every relative link between the pages (and its ``#anchor``) resolves.
"""

from __future__ import annotations

import importlib.util
import math
import re
import tomllib
import unicodedata
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path
from types import ModuleType
from typing import Any, cast

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rwsteer.models import (
    DEFAULT_VEHICLE,
    STATE_UNITS,
    SYSTEMS,
    Parameters,
    symbolic_system,
)

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = tuple(sorted(p.name for p in (ROOT / "docs").glob("*.md")))
"""Every page of the documentation (each must be linked from index.md)."""


def _load_tool() -> ModuleType:
    """Import ``tools/vehicle_table.py`` (``tools/`` is not a package)."""
    path = ROOT / "tools" / "vehicle_table.py"
    spec = importlib.util.spec_from_file_location("rwsteer_tools_vehicle_table", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


TOOL = _load_tool()
vehicle_table = cast(Callable[..., str], TOOL.vehicle_table)
format_value = cast(Callable[[float], str], TOOL.format_value)
tool_main = cast(Callable[[Sequence[str]], int], TOOL.main)
BEGIN = cast(str, TOOL.BEGIN_MARKER)
END = cast(str, TOOL.END_MARKER)
range_table = cast(Callable[[], str], TOOL.range_table)
RANGES_BEGIN = cast(str, TOOL.RANGES_BEGIN_MARKER)
RANGES_END = cast(str, TOOL.RANGES_END_MARKER)
NO_SOURCE = "(no source given)"


# ----------------------------------------------------------------- helpers
def _read(page: str) -> str:
    return (DOCS / page).read_text(encoding="utf-8")


def _embedded_table(begin: str = BEGIN, end: str = END) -> str:
    """The text between two markers of ``docs/reference-vehicle.md``."""
    text = _read("reference-vehicle.md")
    assert text.count(begin) == 1, "exactly one BEGIN marker expected"
    assert text.count(end) == 1, "exactly one END marker expected"
    start = text.index(begin) + len(begin)
    stop = text.index(end)
    assert start < stop, "BEGIN marker must precede END marker"
    block = text[start:stop]
    assert block.startswith("\n"), "the table must start on the line after BEGIN"
    return block[1:]


def _cells(line: str) -> list[str]:
    """Cells of one Markdown table row, honouring ``\\|`` escapes."""
    assert line.startswith("|") and line.endswith("|"), line
    parts = re.split(r"(?<!\\)\|", line[1:-1])
    return [p.strip().replace("\\|", "|") for p in parts]


def _table_rows(table: str) -> list[list[str]]:
    """Body rows (without header and separator) of a Markdown table."""
    lines = [ln for ln in table.splitlines() if ln.strip()]
    assert len(lines) >= 2 and set(lines[1]) <= set("|-: "), "header and separator expected"
    return [_cells(ln) for ln in lines[2:]]


def _code_symbol(cell: str) -> str:
    match = re.fullmatch(r"`([^`]+)`", cell)
    assert match is not None, f"symbol cell {cell!r} is not one code span"
    return match.group(1)


def _tables_after(page: str, heading: str) -> list[list[list[str]]]:
    """All tables in the section of ``page`` that starts at ``heading``."""
    text = _read(page)
    assert heading in text, f"{page}: heading {heading!r} missing"
    section = text[text.index(heading) + len(heading) :]
    nxt = re.search(r"^#{1,2} ", section, flags=re.MULTILINE)
    if nxt is not None:
        section = section[: nxt.start()]
    tables: list[list[list[str]]] = []
    block: list[str] = []
    for line in [*section.splitlines(), ""]:
        if line.startswith("|"):
            block.append(line)
        elif block:
            tables.append(_table_rows("\n".join(block)))
            block = []
    return tables


def _names(cell: str) -> tuple[str, ...]:
    return tuple(re.findall(r"`([^`]+)`", cell))


def _slug(heading: str) -> str:
    """Anchor of a heading as MkDocs' default (Python-Markdown ``toc``) makes it."""
    text = unicodedata.normalize("NFKD", heading).encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def _strip_code_and_math(text: str) -> str:
    text = re.sub(r"^```.*?^```", "", text, flags=re.MULTILINE | re.DOTALL)
    text = re.sub(r"\$\$.*?\$\$", "", text, flags=re.DOTALL)
    text = re.sub(r"\$[^$\n]*\$", "", text)
    return re.sub(r"`[^`\n]*`", "", text)


def _anchors(page: str) -> set[str]:
    text = re.sub(r"^```.*?^```", "", _read(page), flags=re.MULTILINE | re.DOTALL)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6} +(.+?) *$", text, re.MULTILINE)}


def _write_vehicle(path: Path, values: dict[str, float], sources: dict[str, str] | None) -> Path:
    lines = ['name = "test-vehicle"', "", "[parameters]"]
    lines += [f"{k} = {v!r}" for k, v in values.items()]
    if sources is not None:
        lines += ["", "[sources]"]
        lines += [f"{k} = {v!r}".replace("'", '"') for k, v in sources.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _builtin_toml() -> dict[str, Any]:
    res = resources.files("rwsteer.models").joinpath("vehicles", f"{DEFAULT_VEHICLE}.toml")
    return tomllib.loads(res.read_text(encoding="utf-8"))


# ----------------------------------------------------------------- the vehicle table
def test_reference_table_is_exactly_the_generated_one() -> None:
    assert _embedded_table() == vehicle_table(DEFAULT_VEHICLE), (
        "docs/reference-vehicle.md is out of date; paste the output of "
        "`.venv/bin/python tools/vehicle_table.py` between the markers"
    )


def test_range_table_is_exactly_the_generated_one() -> None:
    assert _embedded_table(RANGES_BEGIN, RANGES_END) == range_table(), (
        "docs/reference-vehicle.md is out of date; paste the output of "
        "`.venv/bin/python tools/vehicle_table.py --ranges` between the range markers"
    )


def _interval(text: str) -> tuple[float, float, bool, bool]:
    match = re.fullmatch(r"in ([\[(])(\S+), (\S+)([\])])", text)
    assert match is not None, text
    return float(match[2]), float(match[3]), match[1] == "[", match[4] == "]"


def test_range_table_ranges_are_the_ones_the_code_checks() -> None:
    # Read the documented ranges back from the page and probe the code with them: each
    # documented end is accepted exactly when the page says it is included, and the
    # next float beyond it is refused (by Parameters, or by the input's own check).
    from rwsteer import _validate
    from rwsteer.errors import ParameterError
    from rwsteer.models import INPUT_RANGES

    rows = _table_rows(_embedded_table(RANGES_BEGIN, RANGES_END))
    names = [_code_symbol(r[0]) for r in rows]
    assert names == [*Parameters.symbols(), *INPUT_RANGES]
    ref = Parameters.reference()
    for name, row in zip(names, rows, strict=True):
        lo, hi, lo_in, hi_in = _interval(row[2])
        assert row[4], f"{name}: no reason given for the range"

        def accepts(x: float, name: str = name) -> bool:
            try:
                if name in INPUT_RANGES:
                    _validate.in_range(name, x)
                else:
                    ref.replace(**{name: x})
            except ParameterError:
                return False
            return True

        assert accepts(lo) == lo_in and accepts(hi) == hi_in, name
        assert not accepts(math.nextafter(lo, -math.inf)), name
        assert not accepts(math.nextafter(hi, math.inf)), name
        assert accepts(math.sqrt(lo * hi) if lo > 0 else 0.5 * (lo + hi)), name


def test_every_parameter_symbol_has_exactly_one_row_in_order() -> None:
    symbols = [_code_symbol(row[0]) for row in _table_rows(_embedded_table())]
    assert symbols == list(Parameters.symbols())


def test_table_values_and_sources_are_those_of_the_toml_file() -> None:
    data = _builtin_toml()
    rows = _table_rows(_embedded_table())
    for row in rows:
        assert len(row) == 6, row
        symbol = _code_symbol(row[0])
        # The script prints the shortest text that round-trips, so the comparison is exact
        # (tolerance 0): any rounding in the docs would be a drift.
        assert float(row[1]) == float(data["parameters"][symbol]), symbol
        assert row[5] == " ".join(str(data["sources"][symbol]).split()), symbol


def test_table_units_and_meanings_come_from_the_parameter_definitions() -> None:
    fields = {n: Parameters.__dataclass_fields__[n].metadata for n in Parameters.symbols()}
    for row in _table_rows(_embedded_table()):
        meta = fields[_code_symbol(row[0])]
        assert row[2] == meta["unit"].replace("^2", "²")
        assert row[4] == meta["description"]


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_format_value_round_trips_exactly(x: float) -> None:
    text = format_value(x)
    assert float(text) == x
    assert not text.endswith(".0")


def test_table_follows_the_vehicle_file(tmp_path: Path) -> None:
    values = Parameters.reference().as_dict()
    values["m"] = 12345.5
    values["L"] = 1.25e-4
    sources = {"m": "scale | weighbridge", "C_R": "tyre test"}
    path = _write_vehicle(tmp_path / "custom.toml", values, sources)
    table = vehicle_table(path)
    assert table != vehicle_table(DEFAULT_VEHICLE)
    rows = {_code_symbol(r[0]): r for r in _table_rows(table)}
    assert list(rows) == list(Parameters.symbols())
    assert float(rows["m"][1]) == 12345.5
    assert float(rows["L"][1]) == 1.25e-4
    # The pipe in the source is escaped, so the row still has six cells.
    assert rows["m"][5] == "scale | weighbridge"
    assert all(len(r) == 6 for r in rows.values())
    assert rows["C_R"][5] == "tyre test"
    assert rows["a"][5] == NO_SOURCE


def test_vehicle_without_sources_marks_every_basis(tmp_path: Path) -> None:
    path = _write_vehicle(tmp_path / "bare.toml", Parameters.reference().as_dict(), None)
    assert {r[5] for r in _table_rows(vehicle_table(path))} == {NO_SOURCE}


def test_main_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert tool_main([]) == 0
    assert capsys.readouterr().out == vehicle_table(DEFAULT_VEHICLE)


def test_main_rejects_a_bad_vehicle(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    values = Parameters.reference().as_dict()
    del values["C_R"]
    path = _write_vehicle(tmp_path / "broken.toml", values, None)
    assert tool_main(["--vehicle", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "C_R" in captured.err and "missing" in captured.err


# ----------------------------------------------------------------- conventions page
def test_orderings_table_matches_the_symbolic_systems() -> None:
    tables = _tables_after("conventions.md", "## Names, units and orderings")
    orderings = next(t for t in tables if t and _names(t[0][0])[0] in SYSTEMS)
    documented = {_names(r[0])[0]: (_names(r[1]), _names(r[2]), _names(r[3])) for r in orderings}
    assert set(documented) == set(SYSTEMS)
    for name in SYSTEMS:
        sym = symbolic_system(name)
        assert documented[name] == (sym.states, sym.inputs, sym.outputs), name


def test_names_table_matches_the_units() -> None:
    tables = _tables_after("conventions.md", "## Names, units and orderings")
    names = next(t for t in tables if t and _names(t[0][0])[0] in STATE_UNITS)
    documented = {_names(r[0])[0]: r[2] for r in names}
    assert documented == STATE_UNITS


# ----------------------------------------------------------------- links
@pytest.mark.parametrize("page", PAGES)
def test_relative_links_resolve(page: str) -> None:
    text = _strip_code_and_math(_read(page))
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    for target in links:
        if re.match(r"[a-z]+:", target):
            continue  # absolute URL
        file_part, _, anchor = target.partition("#")
        linked = page if file_part == "" else file_part
        assert (DOCS / linked).is_file(), f"{page}: broken link {target!r}"
        if anchor:
            assert anchor in _anchors(linked), f"{page}: no heading for anchor {target!r}"


def test_index_links_every_page() -> None:
    links = set(re.findall(r"\]\(([^)#\s]+)", _read("index.md")))
    assert set(PAGES) - {"index.md"} <= links


def test_citation_file_matches_the_package() -> None:
    """CITATION.cff names the package's version and licence and the seed paper."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    cff = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert re.search(r"^cff-version: 1\.2\.0$", cff, flags=re.MULTILINE)
    assert re.search(rf'^version: "{re.escape(meta["version"])}"$', cff, flags=re.MULTILINE)
    assert re.search(rf"^license: {re.escape(meta['license'])}$", cff, flags=re.MULTILINE)
    assert "Improved handling characteristics of off-road vehicles" in cff
    assert "Kis, J. and Jánosi, L. (2011)" in _read("bibliography.md")
