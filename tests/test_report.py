"""The study's report folder (``rwsteer.studies.write_study``): content and atomicity.

The figures are rendered once per module (matplotlib is the slow part); the tests of the
output folder itself reuse them by replacing ``render_figures`` in the report module
with a stand-in that returns them for the requested formats, which leaves every write
path of ``write_study`` unchanged.
"""

from __future__ import annotations

import base64
import csv
import json
import math
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Sequence
from datetime import UTC, datetime
from html.parser import HTMLParser
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rwsteer
from rwsteer._io import STAGING_PREFIX, OutputExistsError
from rwsteer.models import Parameters, Sensors
from rwsteer.models.parameters import ParameterError
from rwsteer.studies import DESIGNS, METRICS, SweepResult, speed_sweep, study_metadata
from rwsteer.studies import report as report_mod
from rwsteer.studies.report import (
    DEFAULT_FORMATS,
    DEPENDENCIES,
    FIGURE_FORMATS,
    FIGURES,
    check_formats,
    render_figures,
    write_study,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
Figures = dict[str, dict[str, bytes]]
SPEEDS = np.array([5.0, 10.0, 15.0, 20.0, 25.0])
ARGV = ["rwsteer", "study", "--speeds", "5:25:5", "--out", "x"]
STARTED = datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC)


@pytest.fixture(scope="module")
def result() -> SweepResult:
    return speed_sweep(Parameters.reference(), SPEEDS)


@pytest.fixture(scope="module")
def figures(result: SweepResult) -> Figures:
    return render_figures(result, FIGURE_FORMATS)


def stand_in(
    figures: Figures, calls: list[tuple[str, ...]] | None = None
) -> Callable[..., Figures]:
    """A ``render_figures`` that returns ``figures`` for the requested formats (and records
    the requests in ``calls``)."""

    def render(
        result: SweepResult, formats: Sequence[str] | str = DEFAULT_FORMATS, **kwargs: Any
    ) -> Figures:
        fmts = check_formats(formats)
        if calls is not None:
            calls.append(fmts)
        return {stem: {f: by_format[f] for f in fmts} for stem, by_format in figures.items()}

    return render


@pytest.fixture
def cached_figures(monkeypatch: pytest.MonkeyPatch, figures: Figures) -> None:
    """Make ``write_study`` reuse the module's figures instead of rendering them again."""
    monkeypatch.setattr(report_mod, "render_figures", stand_in(figures))


@pytest.fixture(scope="module")
def folder(
    tmp_path_factory: pytest.TempPathFactory, result: SweepResult, figures: Figures
) -> tuple[Path, list[str]]:
    """A study folder with every figure format."""
    out = tmp_path_factory.mktemp("report") / "study"
    md = study_metadata(result, argv=ARGV, started=STARTED, vehicle="forage-harvester")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report_mod, "render_figures", stand_in(figures))
        names = write_study(result, out, metadata=md, formats=FIGURE_FORMATS)
    return out, names


def leftovers(root: Path) -> list[Path]:
    """Staging folders and temporary files anywhere below ``root``."""
    return [
        p
        for p in root.rglob("*")
        if p.name.startswith(STAGING_PREFIX) or p.name.endswith(".partial")
    ]


# ---------------------------------------------------------------------- content
TABLES = {"report.html", "table.csv", "table.json", "summary.csv", "metadata.json"}


def test_every_file_is_written(folder: tuple[Path, list[str]]) -> None:
    out, names = folder
    expected = set(TABLES)
    for stem, _, _ in FIGURES:
        expected |= {f"{stem}.{fmt}" for fmt in FIGURE_FORMATS}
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
    assert md["region"] == {"decay": 0.2, "damping_ratio": 0.2, "frequency": None}
    assert md["sample_time"] == 1e-3 and md["delay"] == 0
    assert md["sensors"] == Sensors.reference().as_dict()


def test_report_has_the_sampled_data_section(
    folder: tuple[Path, list[str]], result: SweepResult
) -> None:
    out, _ = folder
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "Sampled-data check: the ECU at T = 1 ms, delay 0" in page
    section = page.split("Sampled-data check")[1].split("<h2>")[0]
    for name in result.designs:
        # one row per steer-by-wire design, none for the mechanical columns
        assert (f"<td>{name}</td>" in section) == (name not in ("fws-column", "rws-column"))
    summary = {s["design"]: s for s in result.summary()}
    assert summary["lqr"]["passive_speeds"] == "none"  # |B| = 45 N m s/rad > b
    assert summary["fws-column"]["sampled_stable_speeds"] is None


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
        pdf = (out / f"{stem}.pdf").read_bytes()
        assert pdf.startswith(b"%PDF-") and b"/CreationDate" not in pdf, stem


def test_schedule_figure_only_with_a_damping_design(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without emulation designs there is no damping to plot: no schedule files."""
    res = speed_sweep(Parameters.reference(), SPEEDS[:2], designs=["fws-column", "lqr"])
    # the decision is taken by render_figures itself: call it with cheap stand-in plots
    for method in ("plot_poles", "plot_metrics", "plot_steps", "plot_schedule"):
        monkeypatch.setattr(type(res), method, lambda self: _TinyFigure())
    assert set(render_figures(res)) == {"poles", "metrics", "steps"}


class _TinyFigure:
    """Stand-in with the one method render_figures needs; records the formats."""

    def __init__(self) -> None:
        self.saved: list[str] = []

    def savefig(self, fh: Any, format: str, **kwargs: Any) -> None:
        self.saved.append(format)
        fh.write(PNG_SIGNATURE if format == "png" else b"<svg xmlns='http://www.w3.org/2000/svg'/>")


# ---------------------------------------------------------------------- figure formats
def test_default_formats_are_what_the_report_needs() -> None:
    assert DEFAULT_FORMATS == ("png",)
    assert FIGURE_FORMATS == ("png", "svg", "pdf")


def test_check_formats_accepts_exact_names_in_a_fixed_order() -> None:
    assert check_formats(("svg", "png")) == ("png", "svg")
    assert check_formats("pdf, png") == ("png", "pdf")
    assert check_formats(FIGURE_FORMATS) == FIGURE_FORMATS
    assert check_formats(()) == () == check_formats("")


@pytest.mark.parametrize(
    ("formats", "match"),
    [
        (("jpg",), r"figure format 'jpg' is unknown; allowed: png, svg, pdf"),
        (("PNG",), "'PNG' is unknown"),  # exact names: no case folding
        (("png ",), "'png ' is unknown"),  # ... and no stripping inside a sequence
        (("svgz",), "'svgz' is unknown"),
        ("png,.svg", "'.svg' is unknown"),
        ((1,), "figure format 1 is unknown"),
        (None, "expected format names; allowed: png, svg, pdf"),
        (("png", "svg", "png"), "'png' is given twice"),
    ],
)
def test_check_formats_refuses_anything_else(formats: Any, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        check_formats(formats)


def test_unknown_format_is_refused_before_any_work(
    tmp_path: Path, result: SweepResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[tuple[str, ...]] = []
    monkeypatch.setattr(report_mod, "render_figures", stand_in({}, calls))
    with pytest.raises(ParameterError, match="'gif' is unknown; allowed: png, svg, pdf"):
        write_study(result, tmp_path / "study", formats=("png", "gif"))
    assert calls == []  # nothing drawn
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("formats", [None, ("svg",), (), ("pdf", "png"), "png,svg"])
def test_only_the_requested_figure_files_are_written(
    tmp_path: Path,
    result: SweepResult,
    figures: Figures,
    monkeypatch: pytest.MonkeyPatch,
    formats: Sequence[str] | str | None,
) -> None:
    calls: list[tuple[str, ...]] = []
    monkeypatch.setattr(report_mod, "render_figures", stand_in(figures, calls))
    out = tmp_path / "study"
    if formats is None:
        names, fmts = write_study(result, out), DEFAULT_FORMATS
    else:
        names, fmts = write_study(result, out, formats=formats), check_formats(formats)
    expected = TABLES | {f"{stem}.{fmt}" for stem, _, _ in FIGURES for fmt in fmts}
    assert set(names) == expected == {p.name for p in out.iterdir()}
    # one rendering pass: the requested formats plus the PNG that report.html embeds
    assert calls == [tuple(f for f in FIGURE_FORMATS if f in fmts or f == "png")]
    page = (out / "report.html").read_text(encoding="utf-8")
    assert page.count("data:image/png;base64,") == len(FIGURES)
    for stem, _, _ in FIGURES:
        for fmt in fmts:
            assert (out / f"{stem}.{fmt}").read_bytes() == figures[stem][fmt]


def test_render_figures_renders_each_requested_format_once(
    monkeypatch: pytest.MonkeyPatch, result: SweepResult
) -> None:
    built: list[_TinyFigure] = []

    def build(self: SweepResult) -> _TinyFigure:
        built.append(_TinyFigure())
        return built[-1]

    for _, _, method in FIGURES:
        monkeypatch.setattr(SweepResult, method, build)
    calls: list[tuple[str, float]] = []
    out = render_figures(result, "svg,png", progress=lambda s, f: calls.append((s, f)))
    assert list(out) == [stem for stem, _, _ in FIGURES]
    assert all(list(by_format) == ["png", "svg"] for by_format in out.values())
    assert len(built) == len(FIGURES)  # each figure drawn once ...
    assert all(f.saved == ["png", "svg"] for f in built)  # ... rendered once per format
    assert [s for s, _ in calls if s.startswith("rendered")] == [
        f"rendered {stem}.{fmt}" for stem, _, _ in FIGURES for fmt in ("png", "svg")
    ]
    fractions = [f for _, f in calls]
    assert fractions == sorted(fractions) and calls[-1] == ("figures", 1.0)
    assert render_figures(result, ()) == {}


def test_progress_moves_while_drawing_and_writing(
    tmp_path: Path, result: SweepResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The real rendering, with the figure builders logging into the progress record."""
    events: list[tuple[str, float]] = []
    for _, _, method in FIGURES:
        real = getattr(SweepResult, method)

        def drawn(self: SweepResult, real: Callable[[SweepResult], Any] = real) -> Any:
            events.append(("<draw>", math.nan))
            return real(self)

        monkeypatch.setattr(SweepResult, method, drawn)
    write_study(
        result,
        tmp_path / "study",
        formats=("png", "svg"),
        progress=lambda stage, fraction: events.append((stage, fraction)),
    )
    calls = [e for e in events if e[0] != "<draw>"]
    fractions = [f for _, f in calls]
    assert fractions == sorted(fractions)  # never backwards
    assert fractions[0] >= 0.0 and calls[-1] == ("done", 1.0)
    assert fractions.count(1.0) == 1  # complete only at the very end
    draws = [k for k, e in enumerate(events) if e[0] == "<draw>"]
    assert len(draws) == len(FIGURES)
    # after each figure is drawn, its renderings move the bar before the next figure
    for (stem, _, _), k, nxt in zip(FIGURES, draws, [*draws[1:], len(events)], strict=True):
        before = events[k - 1][1]
        after = dict(events[k + 1 : nxt])
        for fmt in ("png", "svg"):
            assert after[f"rendered {stem}.{fmt}"] > before
    stages = [s for s, _ in calls]
    groups = ["writing figures", "writing tables", "writing report.html", "done"]
    assert [s for s in stages if s in groups] == groups
    last_drawing = max(f for s, f in calls if s.startswith("rendered"))
    assert all(last_drawing <= f < 1.0 for s, f in calls if s in groups[:-1])


# ---------------------------------------------------------------------- figure content
def test_pole_maps_show_every_slow_pole_on_one_colour_scale(result: SweepResult) -> None:
    from rwsteer.studies.figures import SLOW_POLE_LIMIT

    fig = result.plot_poles()
    panels = [ax for ax in fig.axes if ax.get_title() in result.designs]
    assert [ax.get_title() for ax in panels] == list(result.designs)
    speeds = (float(result.speeds.min()), float(result.speeds.max()))
    for ax in panels:
        poles = result.designs[ax.get_title()].poles
        slow = np.abs(poles) < SLOW_POLE_LIMIT
        (points,) = ax.collections
        xy = np.asarray(points.get_offsets())
        assert xy.shape == (int(slow.sum()), 2)
        np.testing.assert_array_equal(xy[:, 0], poles.real[slow])
        np.testing.assert_array_equal(xy[:, 1], poles.imag[slow])
        V = np.broadcast_to(result.speeds[:, None], poles.shape)
        np.testing.assert_array_equal(np.asarray(points.get_array()), V[slow])
        assert (points.norm.vmin, points.norm.vmax) == speeds
        assert points.get_rasterized()  # dense layer: a raster inside SVG/PDF
    (bar,) = [ax for ax in fig.axes if ax not in panels]  # one colour bar for all panels
    assert bar.get_ylabel() == "speed v [m/s]"
    assert fig.get_layout_engine() is None  # fixed layout


def test_metric_panels_have_one_line_per_design_with_data(result: SweepResult) -> None:
    from rwsteer.studies.figures import _PANELS

    fig = result.plot_metrics()
    assert len(fig.axes) == len(_PANELS)
    for ax, (metric, label, logy) in zip(fig.axes, _PANELS, strict=True):
        assert ax.get_ylabel() == label
        assert ax.get_yscale() == ("log" if logy else "linear")
        lines = {ln.get_label(): ln for ln in ax.get_lines() if ln.get_label() in result.designs}
        expected = {}
        for name, d in result.designs.items():
            y = np.asarray(d.metrics[metric], dtype=float)
            if metric == "feel_error":
                if name == "fws-column":
                    continue
                y = np.abs(y)
            if np.any(np.isfinite(y)):
                expected[name] = np.where(y > 0, y, np.nan) if logy else y
        assert list(lines) == list(expected), metric
        for name, line in lines.items():
            x, y = line.get_data()
            np.testing.assert_array_equal(x, result.speeds)
            np.testing.assert_array_equal(y, expected[name])


def test_step_panels_show_every_stable_design(result: SweepResult) -> None:
    st = result.steps
    fig = result.plot_steps()
    axes = np.array(fig.axes).reshape(3, st.speeds.size)
    for j, v in enumerate(st.speeds):
        k = int(np.argmin(np.abs(result.speeds - v)))
        stable = [n for n, d in result.designs.items() if d.poles[k].real.max() < 0]
        for i, row in enumerate((1, 2, 4)):  # yaw rate, hand-wheel angle, voltage
            lines = axes[i, j].get_lines()
            shown = [n for n in stable if row != 4 or result.designs[n].K is not None]
            assert [ln.get_label() for ln in lines] == shown, (v, row)
            for ln in lines:
                x, y = ln.get_data()
                np.testing.assert_array_equal(x, st.t[j])
                np.testing.assert_array_equal(y, st.y[ln.get_label()][j, :, row])
        unstable = [n for n in result.designs if n not in stable]
        assert all(n in axes[0, j].get_title() for n in unstable)


def test_schedule_panel_shows_the_schedules_and_the_fixed_damping(result: SweepResult) -> None:
    assert result.schedule is not None
    assert result.schedule is result.schedules["optimal-damping"]
    assert "feel-emulation" in result.schedules
    fig = result.plot_schedule()
    (ax,) = fig.axes
    lines = ax.get_lines()
    j = 0
    for name, s in result.schedules.items():
        x, y = lines[j].get_data()
        assert lines[j].get_label().startswith(name + ":")
        np.testing.assert_array_equal(x, result.speeds)
        np.testing.assert_array_equal(y, np.where(s.feasible, s.damping, np.nan))
        j += 1 if s.feasible.all() else 2
    assert lines[-1].get_ydata()[0] == result.fixed_damping
    assert len(lines) == j + 1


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
    # force replaces what the study writes and deletes nothing else (issue 10 item 1)
    assert sorted(p.name for p in out.iterdir()) == sorted([*names, "old.txt"])
    assert "old.txt" not in names
    assert (out / "old.txt").read_text(encoding="utf-8") == "keep me"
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
