"""Self-contained HTML report and the output folder of ``rwsteer study``."""

from __future__ import annotations

import base64
import functools
import html
import platform
import sys
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from importlib import metadata as importlib_metadata
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from .._io import render_figure, staged_output_dir, write_bytes, write_csv, write_json, write_text
from ..models.parameters import ParameterError, parameter_specs
from ._html import fmt_cell, html_table
from .catalog import DEFAULT_FORMATS, FIGURE_FORMATS, FigureFormat

if TYPE_CHECKING:
    from .identification_report import IdentificationStudy
    from .maneuver_report import ManeuverStudy
    from .sweep import SweepResult
    from .tradeoff import Tradeoff

__all__ = [
    "DEFAULT_FORMATS",
    "FIGURES",
    "FIGURE_FORMATS",
    "PNG_DPI",
    "FigureFormat",
    "check_formats",
    "render_figures",
    "render_html",
    "study_metadata",
    "write_study",
]

FIGURES: Final = (
    ("poles", "Closed-loop poles against speed", "plot_poles"),
    ("metrics", "Metrics against speed", "plot_metrics"),
    ("steps", "Step responses at a few speeds", "plot_steps"),
    ("schedule", "Damping schedule", "plot_schedule"),
)
"""Figures of the report: file stem, title, :class:`SweepResult` method."""

PNG_DPI: Final = 80
"""Resolution of the PNG figures [dots per inch]: 1200 px across the widest pole map
(15 in), the width of the report's page; text stays sharp at this size."""

VECTOR_DPI: Final = 150
"""Resolution of the rasterised point layers (the pole clouds) in SVG and PDF."""

FIGURE_COST: Final = MappingProxyType(
    {
        "poles": 0.85,
        "metrics": 0.95,
        "steps": 0.85,
        "schedule": 0.2,
        "weave_loops": 1.05,
        "lane_changes": 0.35,
        "tradeoff": 0.4,
    }
)
"""Relative time of drawing and rendering each figure to one format (seconds on the
default study, measured after the drawing modules and fonts are loaded), for the
progress fractions and for sharing the figures between processes."""

WRITE_COST: Final = 0.3
"""Relative time of assembling the report and writing every file (same units as
:data:`FIGURE_COST`), for the progress fractions only."""

Progress = Callable[[str, float], None]
"""Progress callback ``(stage, fraction done in [0, 1])``."""

DEPENDENCIES: Final = ("casadi", "control", "numpy", "scipy", "cvxpy", "clarabel", "matplotlib")

TABLE_SPEEDS: Final = (5.0, 11.0, 20.0, 30.0)


def _version(dist: str) -> str:
    try:
        return importlib_metadata.version(dist)
    except importlib_metadata.PackageNotFoundError:
        return "not installed"


def study_metadata(
    result: SweepResult,
    *,
    argv: list[str] | None = None,
    started: datetime | None = None,
    vehicle: str | None = None,
) -> dict[str, Any]:
    """Everything needed to reproduce a run: versions, parameters, command line, times."""
    from rwsteer import __version__

    now = datetime.now(UTC)
    return {
        "rwsteer": __version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "dependencies": {d: _version(d) for d in DEPENDENCIES},
        "command_line": list(sys.argv if argv is None else argv),
        "started": (started or now).isoformat(),
        "finished": now.isoformat(),
        "vehicle": vehicle,
        "parameters": result.params.as_dict(),
        "speeds": {
            "start": float(result.speeds[0]),
            "stop": float(result.speeds[-1]),
            "count": int(result.speeds.size),
        },
        "region": result.region.as_dict(),
        "designs": list(result.designs),
        "fixed_damping": result.fixed_damping,
        "step_torque": result.step_torque,
        "robustness_max": result.robustness_max,
        "sample_time": result.sample_time,
        "delay": result.delay,
        "sensors": result.sensors.as_dict(),
    }


def check_formats(formats: Sequence[str] | str) -> tuple[FigureFormat, ...]:
    """Validate figure formats: each one of :data:`FIGURE_FORMATS`, none twice.

    Parameters
    ----------
    formats
        Format names (exact, lower case), or one comma-separated string such as
        ``"png,svg"`` (blanks around the commas are ignored). An empty sequence is
        allowed (no figure files).

    Returns
    -------
    tuple of str
        The formats in the order of :data:`FIGURE_FORMATS`.

    Raises
    ------
    ParameterError
        A name that is not an allowed format (the message names it and the allowed
        ones), a name given twice, or a value that is not a string or sequence of them.
    """
    allowed = ", ".join(FIGURE_FORMATS)
    if isinstance(formats, str):
        items: list[object] = [f.strip() for f in formats.split(",") if f.strip()]
    else:
        try:
            items = list(formats)
        except TypeError:
            raise ParameterError(
                f"figure formats {formats!r}: expected format names; allowed: {allowed}"
            ) from None
    seen: list[str] = []
    for f in items:
        if not isinstance(f, str) or f not in FIGURE_FORMATS:
            raise ParameterError(f"figure format {f!r} is unknown; allowed: {allowed}")
        if f in seen:
            raise ParameterError(f"figure format {f!r} is given twice")
        seen.append(f)
    return tuple(f for f in FIGURE_FORMATS if f in seen)


def _figure_stems(result: SweepResult) -> list[tuple[str, str]]:
    """``(stem, SweepResult method)`` of the figures this result has."""
    return [
        (stem, method)
        for stem, _, method in FIGURES
        if stem != "schedule" or result.schedules or "emulation" in result.designs
    ]


def _load_drawing() -> None:
    """Import the drawing modules, load the fonts and build the mathtext parser (log
    tick labels) by rendering a small labelled figure, so that processes forked
    afterwards find them ready."""
    from .._io import figure_bytes
    from .plotting import figure

    fig, axes = figure(size=(2.0, 1.5))
    axes[0, 0].plot([1.0, 2.0], [1.0, 100.0], label="line")
    axes[0, 0].set_yscale("log")  # builds the mathtext parser of the log tick labels
    axes[0, 0].set_xlabel("x [m]")
    axes[0, 0].set_title("title")
    axes[0, 0].legend(fontsize="small")
    figure_bytes(fig, "png", dpi=PNG_DPI)


def render_figures(
    result: SweepResult,
    formats: Sequence[str] | str = DEFAULT_FORMATS,
    *,
    progress: Progress | None = None,
    jobs: int | None = None,
    maneuvers: ManeuverStudy | None = None,
    identification: IdentificationStudy | None = None,
    tradeoff: Tradeoff | None = None,
) -> dict[str, dict[str, bytes]]:
    """Draw every figure of the report once and render it to each requested format.

    Parameters
    ----------
    result
        The study.
    formats
        Formats to render (see :func:`check_formats`); PNGs at :data:`PNG_DPI`, the
        rasterised layers of SVG and PDF at :data:`VECTOR_DPI`.
    progress
        Called as ``progress(stage, fraction)``; the fractions grow from 0 and the last
        call is ``("figures", 1.0)``. In one process it is called before each figure is
        drawn and after each of its formats is rendered; with several, once before the
        drawing starts and once as each figure's formats are in.
    jobs
        Processes that draw (this one included, the others forked; see
        :mod:`rwsteer._parallel`): an integer in [1, 64], or None for the CPUs this
        process may use. The figures are the same bytes for any value.
    maneuvers
        A manoeuvre section (:func:`~rwsteer.studies.maneuver_study`) whose figures
        (:data:`~rwsteer.studies.maneuver_report.MANEUVER_FIGURES`) are drawn too.
    identification
        An identification section (:func:`~rwsteer.studies.identification_study`) whose
        figures (:data:`~rwsteer.studies.identification_report.IDENTIFICATION_FIGURES`)
        are drawn too.
    tradeoff
        A trade-off section (:func:`~rwsteer.studies.tradeoff_study`) whose figure
        ``tradeoff`` is drawn too (last).

    Returns
    -------
    dict
        Figure stem (``"poles"``, ``"metrics"``, ...) to a dict of format to bytes, in
        the order of :data:`FIGURES` (then the manoeuvre and the identification
        figures). The schedule figure
        is left out when the result has no emulation design.
    """
    from .._parallel import check_jobs, run_tasks
    from .identification_report import IDENTIFICATION_FIGURES
    from .maneuver_report import MANEUVER_FIGURES

    fmts = check_formats(formats)
    workers = check_jobs(jobs)
    report = progress or (lambda stage, fraction: None)
    if not fmts:
        report("figures", 1.0)
        return {}
    specs: list[tuple[str, Callable[[], Any]]] = [
        (stem, getattr(result, method)) for stem, method in _figure_stems(result)
    ]
    if maneuvers is not None:
        specs += [(stem, getattr(maneuvers, method)) for stem, _, method in MANEUVER_FIGURES]
    if identification is not None:
        specs += [
            (stem, getattr(identification, method)) for stem, _, method in IDENTIFICATION_FIGURES
        ]
    if tradeoff is not None:
        specs.append(("tradeoff", tradeoff.plot))
    costs = [FIGURE_COST.get(stem, 1.0) * len(fmts) for stem, _ in specs]
    total = sum(costs)
    done = 0.0

    def finished(i: int) -> None:
        nonlocal done
        done += costs[i]
        report(f"rendered {specs[i][0]}", min(done / total, 1.0))

    if workers > 1 and len(specs) > 1:
        report("drawing figures", 0.0)
        _load_drawing()  # once here rather than once in every forked process
        tasks = [
            functools.partial(render_figure, build, fmts, dpi=VECTOR_DPI, png_dpi=PNG_DPI)
            for _, build in specs
        ]
        rendered = run_tasks(tasks, costs=costs, jobs=workers, done=finished)
        report("figures", 1.0)
        return {stem: by_format for (stem, _), by_format in zip(specs, rendered, strict=True)}
    out: dict[str, dict[str, bytes]] = {}
    for stem, build in specs:
        report(f"drawing {stem}", done / total)
        unit = costs[len(out)] / len(fmts)

        def rendered_one(fmt: str, stem: str = stem, unit: float = unit) -> None:
            nonlocal done
            done += unit
            report(f"rendered {stem}.{fmt}", min(done / total, 1.0))

        out[stem] = render_figure(build, fmts, dpi=VECTOR_DPI, png_dpi=PNG_DPI, done=rendered_one)
    report("figures", 1.0)
    return out


def _sampled_section(result: SweepResult) -> list[str]:
    """The report's sampled-data section: the ECU at the study's sample time."""
    from .catalog import STEER_BY_WIRE

    T, d = result.sample_time, result.delay
    names = [n for n in result.designs if n in STEER_BY_WIRE]
    if not names:
        return []
    at = ", ".join(f"{x:g}" for x in result.speeds[result.sampled_speeds])
    parts = [
        f"<h2>Sampled-data check: the ECU at T = {T * 1e3:g} ms, delay {d}</h2>",
        "<p>Each steer-by-wire design closed through the speed-scheduled Kalman filter of "
        "the sideslip and the driver torque (measured: yaw rate, lateral acceleration, "
        "hand-wheel angle and rate), the plant discretised exactly for a voltage held over "
        f"each sample. Stable: every pole inside the unit circle; in region: in the "
        f"z-image of {html.escape(result.region.describe())}; computed at {at} m/s. The "
        "largest sample time is that of the sampled state feedback (up to 0.1 s). "
        "Passive: the Colgate–Schenkel condition b &gt; K T/2 + |B| on the stiffness K "
        "and damping B the phi and phi_dot gains render at the hand wheel "
        f"(b = {_physical_b(result):.4g} N m s/rad, the back-EMF included).</p>",
    ]
    rows = []
    by = {s["design"]: s for s in result.summary()}
    for n in names:
        s = by[n]
        m = result.designs[n].metrics
        rows.append(
            [
                n,
                str(s["sampled_stable_speeds"]),
                str(s["sampled_in_region_speeds"]),
                fmt_cell(s["min_max_sample_time"]),
                fmt_cell(_finite_extreme(np.nanmin, m["rendered_damping"])),
                fmt_cell(_finite_extreme(np.nanmax, m["rendered_damping"])),
                fmt_cell(_finite_extreme(np.nanmin, m["passivity_margin"])),
                str(s["passive_speeds"]),
            ]
        )
    parts.append(
        html_table(
            [
                "design",
                "stable [m/s]",
                "in region [m/s]",
                "min largest T [s]",
                "min B [N m s/rad]",
                "max B [N m s/rad]",
                "min passivity margin [N m s/rad]",
                "passive [m/s]",
            ],
            rows,
        )
    )
    return parts


def _physical_b(result: SweepResult) -> float:
    from ..design.sampled import physical_damping

    return physical_damping(result.params)


def _finite_extreme(fn: Callable[[Any], Any], x: Any) -> float | None:
    arr = np.asarray(x, dtype=float)
    return float(fn(arr[np.isfinite(arr)])) if np.any(np.isfinite(arr)) else None


def render_html(
    result: SweepResult,
    *,
    metadata: dict[str, Any] | None = None,
    figures: Mapping[str, Mapping[str, bytes]] | None = None,
    maneuvers: ManeuverStudy | None = None,
    maneuver_figures: Mapping[str, Mapping[str, bytes]] | None = None,
    identification: IdentificationStudy | None = None,
    identification_figures: Mapping[str, Mapping[str, bytes]] | None = None,
    tradeoff: Tradeoff | None = None,
) -> str:
    """The report as one HTML string with the figures embedded (no external files).

    Parameters
    ----------
    result
        The study.
    metadata
        Run metadata (:func:`study_metadata`) quoted at the top of the report.
    figures
        Output of :func:`render_figures` with PNGs (other formats are ignored); the
        PNGs are rendered here when omitted.
    maneuvers
        The manoeuvre section (:func:`rwsteer.studies.maneuver_study`), if any.
    maneuver_figures
        Its figures with PNGs (:meth:`ManeuverStudy.render_figures`); rendered here when
        omitted.
    """
    from .catalog import DESIGN_LABELS, METRICS

    figs = render_figures(result, ("png",)) if figures is None else figures
    P = result.params
    md = metadata or {}
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>rwsteer study report</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0;font-size:0.85em}"
        "td,th{border:1px solid #bbb;padding:3px 6px;text-align:right}"
        "th{background:#eee}td:first-child,th:first-child{text-align:left}"
        "img{max-width:100%;border:1px solid #ddd}</style></head><body>",
        "<h1>rwsteer study: haptic steer-by-wire designs across speed</h1>",
        f"<p>Machine: <b>{html.escape(str(md.get('vehicle') or 'custom'))}</b>; "
        f"speeds {result.speeds[0]:g}–{result.speeds[-1]:g} m/s ({result.speeds.size} points); "
        f"pole region: <b>{html.escape(result.region.describe())}</b>; fixed damping of the "
        f"emulation and feel-LQR designs {result.fixed_damping:.4g} N m s/rad; "
        f"effort evaluated for a {result.step_torque:g} N m hand-wheel torque step.</p>",
    ]
    if md:
        parts.append(
            f"<p>rwsteer {html.escape(str(md.get('rwsteer')))}, "
            f"run {html.escape(str(md.get('started')))}; command: "
            f"<code>{html.escape(' '.join(md.get('command_line', [])))}</code></p>"
        )
    parts.append("<h2>Designs</h2>")
    rows = []
    for s in result.summary():
        rows.append(
            [
                s["design"],
                DESIGN_LABELS[s["design"]],
                f"{100 * s['in_region_fraction']:.0f} %",
                s["in_region_speeds"],
                s["stable_speeds"],
                fmt_cell(s["max_spectral_abscissa"]),
                fmt_cell(s["median_feel_error"]),
                fmt_cell(s["max_peak_voltage"]),
                fmt_cell(s["min_robustness"]),
            ]
        )
    parts.append(
        html_table(
            [
                "design",
                "description",
                "speeds in region",
                "in region [m/s]",
                "stable [m/s]",
                "max abscissa [1/s]",
                "median |feel error| [%]",
                "max peak voltage [V]",
                "min robustness [± %]",
            ],
            rows,
        )
    )
    parts.append(
        "<p>The optimal-damping and feel-emulation designs use the smallest damping that "
        "reaches the region, so their poles sit on the region boundary and their "
        "robustness margin is zero by construction; design against a slightly tighter "
        "region to buy margin. Feel "
        "error compares the steady-state torque gradient with the front-steered "
        "mechanical column at the same speed.</p>"
    )
    parts.extend(_sampled_section(result))
    parts.append("<h2>Table at selected speeds</h2>")
    metric_names = [m.name for m in METRICS]
    header = ["design", "speed [m/s]"] + [f"{m.name} [{m.unit}]" for m in METRICS]
    rows = []
    for name, d in result.designs.items():
        for sp in TABLE_SPEEDS:
            if sp < result.speeds[0] - 1e-9 or sp > result.speeds[-1] + 1e-9:
                continue
            k = int(np.argmin(np.abs(result.speeds - sp)))
            rows.append(
                [name, fmt_cell(result.speeds[k])]
                + [fmt_cell(d.metrics[m][k]) for m in metric_names]
            )
    parts.append(html_table(header, rows))
    for stem, title, _ in FIGURES:
        if stem not in figs:
            continue
        b64 = base64.b64encode(figs[stem]["png"]).decode("ascii")
        parts.append(f"<h2>{html.escape(title)}</h2>")
        parts.append(f"<img alt='{html.escape(title)}' src='data:image/png;base64,{b64}'>")
    if maneuvers is not None:
        mfigs = (
            maneuvers.render_figures(("png",), dpi=VECTOR_DPI, png_dpi=PNG_DPI)
            if maneuver_figures is None
            else maneuver_figures
        )
        parts.append(maneuvers.html_section(mfigs))
    if identification is not None:
        ifigs = (
            identification.render_figures(("png",), dpi=VECTOR_DPI, png_dpi=PNG_DPI)
            if identification_figures is None
            else identification_figures
        )
        parts.append(identification.html_section(ifigs))
    if tradeoff is not None:
        drawn = (figures or {}).get("tradeoff")
        png = drawn["png"] if drawn is not None else render_figure(tradeoff.plot, ("png",))["png"]
        parts.append(tradeoff.html_section(png))
    parts.append("<h2>Machine parameters</h2>")
    values = P.as_dict()
    parts.append(
        html_table(
            ["symbol", "value", "unit", "meaning"],
            [
                [s.symbol, f"{values[s.symbol]:.6g}", s.unit, s.description]
                for s in parameter_specs()
            ],
        )
    )
    parts.append("<h2>Metrics</h2>")
    parts.append(
        html_table(
            ["metric", "unit", "meaning"], [[m.name, m.unit, m.description] for m in METRICS]
        )
    )
    parts.append("</body></html>\n")
    return "\n".join(parts)


def write_study(
    result: SweepResult,
    out_dir: str | Path,
    *,
    force: bool = False,
    metadata: dict[str, Any] | None = None,
    formats: Sequence[str] | str = DEFAULT_FORMATS,
    progress: Progress | None = None,
    before_write: Callable[[], None] | None = None,
    maneuvers: ManeuverStudy | None = None,
    jobs: int | None = None,
    identification: IdentificationStudy | None = None,
    tradeoff: Tradeoff | None = None,
) -> list[str]:
    """Write the study folder: ``report.html``, the figure files, ``table.csv``,
    ``table.json``, ``summary.csv``, ``metadata.json`` (and, with ``maneuvers``, the
    manoeuvre section's ``weave_loops`` and ``lane_changes`` figures,
    ``maneuvers_weave.csv``, ``maneuvers_lane_change.csv`` and ``maneuvers.json``; with
    ``identification``, the figures ``identification_feel`` and
    ``identification_convergence``, ``identification_feel.csv``,
    ``identification_convergence.csv`` and ``identification.json``).

    Everything is rendered in memory first, then written into a hidden staging folder
    which is renamed into place at the end (see :func:`rwsteer._io.staged_output_dir`):
    an interrupted run leaves no output folder and no partial files.

    Parameters
    ----------
    result
        The study (:func:`~rwsteer.studies.speed_sweep`).
    out_dir
        Output folder; an existing non-empty one is replaced only with ``force``.
    force
        Replace an existing output folder.
    metadata
        Run metadata (:func:`study_metadata`); that of this process when omitted.
    formats
        Figure files to write, a subset of :data:`FIGURE_FORMATS` (or a comma-separated
        string such as ``"png,svg"``); each figure is drawn once and rendered once per
        format. ``report.html`` always embeds the PNGs, which are therefore rendered
        even when ``"png"`` is not asked for (then no ``.png`` file is written); ``()``
        writes no figure files. Default :data:`DEFAULT_FORMATS` (PNG only).
    progress
        Optional callback ``progress(stage, fraction)``: ``stage`` is a short label
        (``"drawing poles"``, ``"rendered poles.png"``, ``"writing tables"``, ...),
        ``fraction`` the share of this function's work done, in ``[0, 1]``. It is called
        before each figure is drawn, after each format of it is rendered, and before
        each group of files is written (figures, tables, report); the fractions never
        decrease and the last call is ``("done", 1.0)``, after the folder is in place.
        Drawing takes most of the time: the fractions follow a rough per-figure cost.
        A caller that shows one bar for the whole study maps them into its own range,
        e.g. ``0.6 + 0.4 * fraction`` after the computation took 0 to 0.6.
    before_write
        Called once inside the staging folder before the first file is written.
    maneuvers
        The manoeuvre section (:func:`rwsteer.studies.maneuver_study`), or None.
    jobs
        Processes that draw the figures (see :func:`render_figures`); None uses the
        CPUs this process may run on. The files are identical for any value.
    identification
        The identification section (:func:`rwsteer.studies.identification_study`), or
        None.

    tradeoff
        The trade-off section (:func:`rwsteer.studies.tradeoff_study`), or None: adds the
        figure ``tradeoff``, ``tradeoff.csv`` and ``tradeoff.json``.

    Returns
    -------
    list of str
        Names of the written files, sorted.

    Raises
    ------
    ParameterError
        ``formats`` names an unknown format or one twice (checked before any work).
    OutputExistsError
        ``out_dir`` is not empty and ``force`` is false.
    """
    from .catalog import METRICS

    fmts = check_formats(formats)
    report = progress or (lambda stage, fraction: None)
    # figures: [0, share); the files: [share, 1]
    from .identification_report import IDENTIFICATION_FIGURES
    from .maneuver_report import MANEUVER_FIGURES

    mstems = {stem for stem, _, _ in MANEUVER_FIGURES} if maneuvers is not None else set()
    istems = (
        {stem for stem, _, _ in IDENTIFICATION_FIGURES} if identification is not None else set()
    )
    tstems = {"tradeoff"} if tradeoff is not None else set()
    stems = [stem for stem, _ in _figure_stems(result)] + sorted(mstems) + sorted(istems)
    stems += sorted(tstems)
    md = metadata if metadata is not None else study_metadata(result)
    rendered = tuple(f for f in FIGURE_FORMATS if f in fmts or f == "png")
    drawing = sum(FIGURE_COST.get(stem, 1.0) for stem in stems) * len(rendered)
    share = drawing / (drawing + WRITE_COST)

    def figure_progress(stage: str, fraction: float) -> None:
        report(stage, share * fraction)

    everything = render_figures(
        result,
        rendered,
        progress=figure_progress,
        jobs=jobs,
        maneuvers=maneuvers,
        identification=identification,
        tradeoff=tradeoff,
    )
    # the main figures and the trade-off figure (render_html embeds it in its section)
    figs = {s: f for s, f in everything.items() if s not in mstems | istems}
    mfigs = {stem: by_format for stem, by_format in everything.items() if stem in mstems}
    ifigs = {stem: by_format for stem, by_format in everything.items() if stem in istems}
    report("assembling the report", share)
    page = render_html(
        result,
        metadata=md,
        figures=figs,
        maneuvers=maneuvers,
        maneuver_figures=mfigs,
        identification=identification,
        identification_figures=ifigs,
        tradeoff=tradeoff,
    )
    rows = result.rows()
    header = ["design", "speed", "damping"] + [m.name for m in METRICS]
    summary = result.summary()
    step = (1.0 - share) / 4
    with staged_output_dir(out_dir, force=force) as stage:
        if before_write is not None:
            before_write()
        report("writing figures", share + step)
        for stem, by_format in {**figs, **mfigs, **ifigs}.items():
            for fmt in fmts:
                write_bytes(stage / f"{stem}.{fmt}", by_format[fmt])
        report("writing tables", share + 2 * step)
        write_csv(
            stage / "table.csv",
            header,
            ([("" if r[h] is None else r[h]) for h in header] for r in rows),
        )
        write_json(
            stage / "table.json",
            {
                "metrics": [
                    {"name": m.name, "unit": m.unit, "description": m.description} for m in METRICS
                ],
                "rows": rows,
            },
        )
        s_header = list(summary[0]) if summary else []
        write_csv(stage / "summary.csv", s_header, ([s[h] for h in s_header] for s in summary))
        write_json(stage / "metadata.json", md)
        if maneuvers is not None:
            _write_maneuver_tables(stage, maneuvers)
        if identification is not None:
            identification.write_tables(stage)
        if tradeoff is not None:
            t_rows = tradeoff.rows()
            t_header = list(t_rows[0])
            write_csv(
                stage / "tradeoff.csv",
                t_header,
                ([("" if r[h] is None else r[h]) for h in t_header] for r in t_rows),
            )
            write_json(
                stage / "tradeoff.json",
                {"boxes": [p.stiffness_box for p in tradeoff.sweep], "rows": t_rows},
            )
        report("writing report.html", share + 3 * step)
        write_text(stage / "report.html", page)
        names = sorted(p.name for p in stage.iterdir())
    report("done", 1.0)
    return names


def _write_maneuver_tables(stage: Path, maneuvers: ManeuverStudy) -> None:
    """``maneuvers_weave.csv``, ``maneuvers_lane_change.csv`` and ``maneuvers.json``."""
    for name, rows in (
        ("maneuvers_weave.csv", maneuvers.weave_rows()),
        ("maneuvers_lane_change.csv", maneuvers.lane_change_rows()),
    ):
        header = list(rows[0]) if rows else []
        write_csv(
            stage / name, header, ([("" if r[h] is None else r[h]) for h in header] for r in rows)
        )
    write_json(stage / "maneuvers.json", maneuvers.to_json())
