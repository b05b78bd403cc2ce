"""The study's report folder (``rwsteer.studies.write_study``): content and atomicity.

The figures are rendered once per module (matplotlib is the slow part); the tests of the
output folder itself reuse them by replacing ``render_figures`` in the report module,
which leaves every write path of ``write_study`` unchanged.
"""

from __future__ import annotations

import base64
import csv
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from datetime import UTC, datetime
from html.parser import HTMLParser
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rwsteer
from rwsteer._io import STAGING_PREFIX, OutputExistsError
from rwsteer.models import Parameters
from rwsteer.studies import DESIGNS, METRICS, SweepResult, speed_sweep, study_metadata
from rwsteer.studies import report as report_mod
from rwsteer.studies.report import DEPENDENCIES, FIGURES, render_figures, write_study

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SPEEDS = np.array([5.0, 10.0, 15.0, 20.0, 25.0])
ARGV = ["rwsteer", "study", "--speeds", "5:25:5", "--out", "x"]
STARTED = datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC)


@pytest.fixture(scope="module")
def result() -> SweepResult:
    return speed_sweep(Parameters.reference(), SPEEDS)


@pytest.fixture(scope="module")
def figures(result: SweepResult) -> dict[str, tuple[bytes, bytes]]:
    return render_figures(result)


@pytest.fixture
def cached_figures(
    monkeypatch: pytest.MonkeyPatch, figures: dict[str, tuple[bytes, bytes]]
) -> None:
    """Make ``write_study`` reuse the module's figures instead of rendering them again."""
    monkeypatch.setattr(report_mod, "render_figures", lambda result: figures)


@pytest.fixture(scope="module")
def folder(
    tmp_path_factory: pytest.TempPathFactory,
    result: SweepResult,
    figures: dict[str, tuple[bytes, bytes]],
) -> tuple[Path, list[str]]:
    out = tmp_path_factory.mktemp("report") / "study"
    md = study_metadata(result, argv=ARGV, started=STARTED, vehicle="forage-harvester")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report_mod, "render_figures", lambda result: figures)
        names = write_study(result, out, metadata=md)
    return out, names


def leftovers(root: Path) -> list[Path]:
    """Staging folders and temporary files anywhere below ``root``."""
    return [
        p
        for p in root.rglob("*")
        if p.name.startswith(STAGING_PREFIX) or p.name.endswith(".partial")
    ]


# ---------------------------------------------------------------------- content
def test_every_file_is_written(folder: tuple[Path, list[str]]) -> None:
    out, names = folder
    expected = {"report.html", "table.csv", "table.json", "summary.csv", "metadata.json"}
    for stem, _, _ in FIGURES:
        expected |= {f"{stem}.png", f"{stem}.svg"}
    assert set(names) == expected
    assert sorted(p.name for p in out.iterdir()) == sorted(expected)
    for name in expected:
        assert (out / name).stat().st_size > 0, name
    assert leftovers(out.parent) == []


class TagCollector(HTMLParser):
    """Collects start tags with attributes, end tags and text."""

    VOID = frozenset({"meta", "img", "br", "hr", "link", "input", "col", "area", "base", "wbr"})

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.starts: list[tuple[str, dict[str, str | None]]] = []
        self.stack: list[str] = []
        self.mismatched: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.starts.append((tag, dict(attrs)))
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag: str) -> None:
        if self.stack and self.stack[-1] == tag:
            self.stack.pop()
        else:
            self.mismatched.append(tag)

    def handle_data(self, data: str) -> None:
        self.text.append(data)


def test_report_html_is_self_contained(folder: tuple[Path, list[str]]) -> None:
    out, _ = folder
    page = (out / "report.html").read_text(encoding="utf-8")
    parser = TagCollector()
    parser.feed(page)
    parser.close()
    assert page.lstrip().lower().startswith("<!doctype html>")
    assert parser.mismatched == [] and parser.stack == []  # every element closed in order
    tags = [t for t, _ in parser.starts]
    for tag in ("html", "head", "title", "body", "h1", "table", "img"):
        assert tag in tags, tag
    text = " ".join(parser.text)
    for name in DESIGNS:
        assert name in text, name
    # figures embedded as PNG data URIs, one per figure of the folder
    images = [a for t, a in parser.starts if t == "img"]
    assert len(images) == len(FIGURES)
    for attrs in images:
        src = attrs.get("src") or ""
        prefix = "data:image/png;base64,"
        assert src.startswith(prefix)
        assert base64.b64decode(src[len(prefix) :], validate=True).startswith(PNG_SIGNATURE)
    # no external resource of any kind
    low = page.lower()
    assert not re.search(r"""src\s*=\s*["']?\s*(https?:|//)""", low)
    assert "<link" not in low and "<script" not in low and "<iframe" not in low
    assert "url(" not in low and "@import" not in low
    for tag, attrs in parser.starts:
        for key in ("src", "href"):
            value = attrs.get(key)
            assert value is None or value.startswith("data:"), (tag, key, value)


def test_report_html_quotes_the_run(folder: tuple[Path, list[str]]) -> None:
    out, _ = folder
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "forage-harvester" in page
    assert " ".join(ARGV) in page
    assert STARTED.isoformat() in page
    for m in METRICS:
        assert m.name in page


def test_table_csv_has_every_design_and_speed(
    folder: tuple[Path, list[str]], result: SweepResult
) -> None:
    out, _ = folder
    with (out / "table.csv").open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    assert header == ["design", "speed", "damping"] + [m.name for m in METRICS]
    assert len(body) == len(DESIGNS) * SPEEDS.size
    assert [(r[0], float(r[1])) for r in body] == [(d, float(v)) for d in DESIGNS for v in SPEEDS]
    col = {h: i for i, h in enumerate(header)}
    for r in body:
        assert len(r) == len(header)
        for m in METRICS:
            cell = r[col[m.name]]
            if m.unit == "bool":
                assert cell in ("True", "False", ""), (m.name, cell)
            elif cell:
                float(cell)  # a number (empty = undefined)
    # values round-trip (csv writes repr-exact floats)
    k = 2
    tg = result.metric("lqr", "torque_gradient")[k]
    row = body[DESIGNS.index("lqr") * SPEEDS.size + k]
    assert float(row[col["torque_gradient"]]) == tg


def test_table_json_matches_rows(folder: tuple[Path, list[str]], result: SweepResult) -> None:
    out, _ = folder
    doc = json.loads((out / "table.json").read_text(encoding="utf-8"))
    assert [m["name"] for m in doc["metrics"]] == [m.name for m in METRICS]
    assert all(m["unit"] and m["description"] for m in doc["metrics"])
    assert doc["rows"] == result.rows()
    assert {r["design"] for r in doc["rows"]} == set(DESIGNS)


def test_summary_csv_one_row_per_design(folder: tuple[Path, list[str]]) -> None:
    out, _ = folder
    with (out / "summary.csv").open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["design"] for r in rows] == list(DESIGNS)
    for r in rows:
        assert 0.0 <= float(r["in_region_fraction"]) <= 1.0


def test_metadata_is_enough_to_reproduce(folder: tuple[Path, list[str]]) -> None:
    out, _ = folder
    md = json.loads((out / "metadata.json").read_text(encoding="utf-8"))
    assert md["rwsteer"] == rwsteer.__version__
    assert set(DEPENDENCIES) >= {"casadi", "control", "numpy", "scipy", "matplotlib"}
    for dist in DEPENDENCIES:
        assert md["dependencies"][dist] == importlib_metadata.version(dist), dist
    assert md["parameters"] == Parameters.reference().as_dict()
    assert list(md["parameters"]) == list(Parameters.symbols())  # the full set, in order
    assert md["command_line"] == ARGV
    assert datetime.fromisoformat(md["started"]) == STARTED
    assert datetime.fromisoformat(md["finished"]) >= STARTED
    assert md["vehicle"] == "forage-harvester"
    assert md["speeds"] == {"start": 5.0, "stop": 25.0, "count": 5}
    assert md["designs"] == list(DESIGNS)
    assert md["region"] == {"decay": 0.2, "damping": 0.2, "frequency": None}


def test_default_metadata_records_this_process(result: SweepResult) -> None:
    before = datetime.now(UTC)
    md = study_metadata(result)
    assert md["command_line"] == sys.argv
    assert before <= datetime.fromisoformat(md["started"]) <= datetime.now(UTC)
    json.dumps(md, allow_nan=False)  # JSON-ready as it is


def test_figures_parse(folder: tuple[Path, list[str]]) -> None:
    out, _ = folder
    for stem, _, _ in FIGURES:
        assert (out / f"{stem}.png").read_bytes().startswith(PNG_SIGNATURE)
        root = ET.parse(out / f"{stem}.svg").getroot()
        assert root.tag.endswith("svg"), stem


def test_schedule_figure_only_with_a_damping_design(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without emulation designs there is no damping to plot: no schedule files."""
    res = speed_sweep(Parameters.reference(), SPEEDS[:2], designs=["fws-column", "lqr"])
    # the decision is taken by render_figures itself: call it with cheap stand-in plots
    for method in ("plot_poles", "plot_metrics", "plot_steps", "plot_schedule"):
        monkeypatch.setattr(type(res), method, lambda self: _TinyFigure())
    assert set(render_figures(res)) == {"poles", "metrics", "steps"}


class _TinyFigure:
    """Stand-in with the one method render_figures needs."""

    def savefig(self, fh: Any, format: str, **kwargs: Any) -> None:
        fh.write(PNG_SIGNATURE if format == "png" else b"<svg xmlns='http://www.w3.org/2000/svg'/>")


# ---------------------------------------------------------------------- the folder
@pytest.mark.usefixtures("cached_figures")
def test_existing_folder_refused_without_force_replaced_with_force(
    tmp_path: Path, result: SweepResult
) -> None:
    out = tmp_path / "study"
    out.mkdir()
    (out / "old.txt").write_text("keep me", encoding="utf-8")
    with pytest.raises(OutputExistsError, match="not empty"):
        write_study(result, out)
    assert sorted(p.name for p in out.iterdir()) == ["old.txt"]  # untouched
    names = write_study(result, out, force=True)
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    assert "old.txt" not in names
    assert leftovers(tmp_path) == []
    # an existing empty folder is fine without force
    empty = tmp_path / "empty"
    empty.mkdir()
    assert write_study(result, empty) == sorted(p.name for p in empty.iterdir())


@pytest.mark.usefixtures("cached_figures")
def test_output_folder_mode_follows_umask(tmp_path: Path, result: SweepResult) -> None:
    old = os.umask(0o022)
    try:
        write_study(result, tmp_path / "study")
    finally:
        os.umask(old)
    assert (tmp_path / "study").stat().st_mode & 0o777 == 0o755
    assert (tmp_path / "study" / "report.html").stat().st_mode & 0o777 == 0o644


@pytest.fixture
def failing_report_html(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """``report.html`` (the last file) fails after half of it reached the disk."""
    from rwsteer._io import atomic_open

    def half_then_fail(path: str | Path, text: str) -> Path:
        with atomic_open(path, "w") as fh:
            fh.write(text[: len(text) // 2])
            fh.flush()
            raise OSError("disk full (simulated)")

    monkeypatch.setattr(report_mod, "write_text", half_then_fail)
    yield


@pytest.mark.usefixtures("cached_figures", "failing_report_html")
def test_failure_midway_leaves_nothing(tmp_path: Path, result: SweepResult) -> None:
    out = tmp_path / "study"
    with pytest.raises(OSError, match="disk full"):
        write_study(result, out)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no staging folder, no partial file


@pytest.mark.usefixtures("cached_figures", "failing_report_html")
def test_failed_forced_replace_keeps_the_old_folder(tmp_path: Path, result: SweepResult) -> None:
    out = tmp_path / "study"
    out.mkdir()
    (out / "old.txt").write_text("previous run", encoding="utf-8")
    with pytest.raises(OSError, match="disk full"):
        write_study(result, out, force=True)
    assert sorted(p.name for p in out.iterdir()) == ["old.txt"]
    assert (out / "old.txt").read_text(encoding="utf-8") == "previous run"
    assert leftovers(tmp_path) == []


@pytest.mark.usefixtures("cached_figures")
@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_interrupt_before_first_file_leaves_nothing(
    tmp_path: Path, result: SweepResult, exc: type[BaseException]
) -> None:
    out = tmp_path / "study"

    def hook() -> None:
        raise exc("stop")

    with pytest.raises(exc):
        write_study(result, out, before_write=hook)
    assert list(tmp_path.iterdir()) == []


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


@pytest.mark.usefixtures("cached_figures")
def test_stale_staging_of_dead_run_is_removed_live_one_kept(
    tmp_path: Path, result: SweepResult
) -> None:
    dead = tmp_path / f"{STAGING_PREFIX}{_dead_pid()}-abc123"
    dead.mkdir()
    (dead / "metrics.png").write_bytes(PNG_SIGNATURE)
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / f"{STAGING_PREFIX}{sleeper.pid}-def456"
        live.mkdir()
        (live / "table.csv").write_text("x\n", encoding="utf-8")
        unrelated = tmp_path / f"{STAGING_PREFIX}notapid"
        unrelated.mkdir()
        write_study(result, tmp_path / "study")
        assert not dead.exists()  # its process is gone: removed by the next run
        assert (live / "table.csv").exists()  # a run still working there: kept
        assert unrelated.exists()  # not a staging name of ours: kept
        assert (tmp_path / "study" / "report.html").exists()
    finally:
        sleeper.kill()
        sleeper.wait()
