"""Self-contained HTML report and the output folder of ``rwsteer study``."""

from __future__ import annotations

import base64
import html
import math
import platform
import sys
from collections.abc import Callable
from datetime import UTC, datetime
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from .._io import figure_bytes, staged_output_dir, write_bytes, write_csv, write_json, write_text
from ..models.parameters import parameter_specs

if TYPE_CHECKING:
    from .sweep import SweepResult

__all__ = ["FIGURES", "render_figures", "render_html", "study_metadata", "write_study"]

FIGURES: Final = (
    ("poles", "Closed-loop poles against speed", "plot_poles"),
    ("metrics", "Metrics against speed", "plot_metrics"),
    ("steps", "Step responses at a few speeds", "plot_steps"),
    ("schedule", "Damping schedule", "plot_schedule"),
)
"""Figures of the report: file stem, title, :class:`SweepResult` method."""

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
    }


def render_figures(result: SweepResult) -> dict[str, tuple[bytes, bytes]]:
    """Render every figure once to PNG and SVG bytes."""
    out: dict[str, tuple[bytes, bytes]] = {}
    for stem, _, method in FIGURES:
        if stem == "schedule" and result.schedule is None and "emulation" not in result.designs:
            continue
        fig = getattr(result, method)()
        out[stem] = (figure_bytes(fig, "png", dpi=100), figure_bytes(fig, "svg"))
    return out


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "–"
    if isinstance(x, bool | np.bool_):
        return "yes" if x else "no"
    f = float(x)
    if not math.isfinite(f):
        return "–"
    return f"{f:.{digits}g}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows
    )
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def render_html(
    result: SweepResult,
    *,
    metadata: dict[str, Any] | None = None,
    figures: dict[str, tuple[bytes, bytes]] | None = None,
) -> str:
    """The report as one HTML string with the figures embedded (no external files)."""
    from .sweep import DESIGN_LABELS, METRICS

    figs = render_figures(result) if figures is None else figures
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
                _fmt(s["max_spectral_abscissa"]),
                _fmt(s["median_feel_error"]),
                _fmt(s["max_peak_voltage"]),
                _fmt(s["min_robustness"]),
            ]
        )
    parts.append(
        _table(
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
        "<p>The optimal-damping design uses the smallest damping that reaches the region, "
        "so its poles sit on the region boundary and its robustness margin is zero by "
        "construction; design against a slightly tighter region to buy margin. Feel "
        "error compares the steady-state torque gradient with the front-steered "
        "mechanical column at the same speed.</p>"
    )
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
                [name, _fmt(result.speeds[k])] + [_fmt(d.metrics[m][k]) for m in metric_names]
            )
    parts.append(_table(header, rows))
    for stem, title, _ in FIGURES:
        if stem not in figs:
            continue
        b64 = base64.b64encode(figs[stem][0]).decode("ascii")
        parts.append(f"<h2>{html.escape(title)}</h2>")
        parts.append(f"<img alt='{html.escape(title)}' src='data:image/png;base64,{b64}'>")
    parts.append("<h2>Machine parameters</h2>")
    values = P.as_dict()
    parts.append(
        _table(
            ["symbol", "value", "unit", "meaning"],
            [
                [s.symbol, f"{values[s.symbol]:.6g}", s.unit, s.description]
                for s in parameter_specs()
            ],
        )
    )
    parts.append("<h2>Metrics</h2>")
    parts.append(
        _table(["metric", "unit", "meaning"], [[m.name, m.unit, m.description] for m in METRICS])
    )
    parts.append("</body></html>\n")
    return "\n".join(parts)


def write_study(
    result: SweepResult,
    out_dir: str | Path,
    *,
    force: bool = False,
    metadata: dict[str, Any] | None = None,
    before_write: Callable[[], None] | None = None,
) -> list[str]:
    """Write the study folder: ``report.html``, figures (PNG, SVG), ``table.csv``,
    ``table.json``, ``summary.csv``, ``metadata.json``.

    Everything is rendered in memory first, then written into a hidden staging folder
    which is renamed into place at the end (see :func:`rwsteer._io.staged_output_dir`):
    an interrupted run leaves no output folder and no partial files.

    Returns
    -------
    list of str
        Names of the written files.
    """
    from .sweep import METRICS

    md = metadata if metadata is not None else study_metadata(result)
    figs = render_figures(result)
    page = render_html(result, metadata=md, figures=figs)
    rows = result.rows()
    header = ["design", "speed", "damping"] + [m.name for m in METRICS]
    summary = result.summary()
    with staged_output_dir(out_dir, force=force) as stage:
        if before_write is not None:
            before_write()
        for stem, (png, svg) in figs.items():
            write_bytes(stage / f"{stem}.png", png)
            write_bytes(stage / f"{stem}.svg", svg)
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
        write_text(stage / "report.html", page)
        names = sorted(p.name for p in stage.iterdir())
    return names
