"""The manoeuvre section of the study report (``rwsteer study --maneuvers``).

:func:`maneuver_study` runs, for every design of a study, the weave test
(:func:`rwsteer.studies.weave.weave_test`, 0.2 Hz, 0.1 g) at 5, 11 and 20 m/s and the
double lane change (:func:`rwsteer.studies.double_lane_change.lane_change`) at the machine's
road speed of 11 m/s, on the nonlinear machine with magic-formula tyres and the rear
servo. A manoeuvre that cannot be completed (the machine spins out, the amplitude cannot
be reached) is recorded with its reason instead of stopping the study. The result gives
the report its tables, two figures (the weave loops, the lane-change traces) and the
CSV/JSON files beside them.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from .._io import render_figure
from ..design.regions import DEFAULT_REGION, PoleRegion
from ..errors import SimulationError
from ..models.parameters import GRAVITY, Parameters
from ._html import fmt_cell, html_table
from .catalog import DESIGN_LABELS, WEAVE_AMPLITUDE, WEAVE_FREQUENCY
from .double_lane_change import LANE_CHANGE_METRICS, LaneChangeResult, lane_change
from .maneuvers import check_maneuver_design
from .weave import WEAVE_METRICS, WeaveResult, weave_test

__all__ = [
    "LANE_CHANGE_SPEED",
    "MANEUVER_FIGURES",
    "MANEUVER_SPEEDS",
    "ManeuverStudy",
    "maneuver_study",
]

MANEUVER_SPEEDS: Final = (5.0, 11.0, 20.0)
"""Speeds of the report's weave tests [m/s]."""

LANE_CHANGE_SPEED: Final = 11.0
"""Speed of the report's lane changes [m/s]: about 40 km/h, the machine's road speed."""

MANEUVER_FIGURES: Final = (
    ("weave_loops", "Weave loops (0.2 Hz, 0.1 g) at 5, 11 and 20 m/s", "plot_weave_loops"),
    ("lane_changes", "Double lane change at 11 m/s", "plot_lane_changes"),
)
"""Figures of the manoeuvre section: file stem, title, :class:`ManeuverStudy` method."""

Progress = Callable[[str, float], None]


@dataclass(frozen=True, eq=False)
class ManeuverStudy:
    """The manoeuvres of every design.

    Attributes
    ----------
    params : Parameters
        The machine.
    designs : tuple of str
        The designs, in report order.
    speeds : tuple of float
        Weave speeds [m/s].
    lane_change_speed : float
        Lane-change speed [m/s].
    weaves : dict
        ``(design, speed)`` to its :class:`WeaveResult`, or the reason it failed.
    lane_changes : dict
        Design to its :class:`LaneChangeResult`, or the reason it failed.
    """

    params: Parameters
    designs: tuple[str, ...]
    speeds: tuple[float, ...]
    lane_change_speed: float
    weaves: Mapping[tuple[str, float], WeaveResult | str]
    lane_changes: Mapping[str, LaneChangeResult | str]

    def weave_rows(self) -> list[dict[str, Any]]:
        """One row per (design, speed): the weave metrics (None where undefined or
        failed) and ``failure`` (the reason, or None)."""
        rows = []
        for (name, v), res in self.weaves.items():
            row: dict[str, Any] = {"design": name, "speed": v}
            if isinstance(res, str):
                row.update({m.name: None for m in WEAVE_METRICS})
                row["theta_amplitude_deg"] = None
                row["failure"] = res
            else:
                row.update(res.metrics)
                row["theta_amplitude_deg"] = math.degrees(res.theta_amplitude)
                row["failure"] = None
            rows.append(row)
        return rows

    def lane_change_rows(self) -> list[dict[str, Any]]:
        """One row per design: the lane-change metrics and ``failure``."""
        rows = []
        for name, res in self.lane_changes.items():
            row: dict[str, Any] = {"design": name, "speed": self.lane_change_speed}
            if isinstance(res, str):
                row.update({m.name: None for m in LANE_CHANGE_METRICS})
                row["failure"] = res
            else:
                row.update(res.metrics)
                row["failure"] = None
            rows.append(row)
        return rows

    def to_json(self) -> dict[str, Any]:
        """``maneuvers.json``: both tables with their units (no time series)."""
        return {
            "weave": {
                "frequency": WEAVE_FREQUENCY,
                "amplitude": WEAVE_AMPLITUDE,
                "units": {m.name: m.unit for m in WEAVE_METRICS},
                "rows": self.weave_rows(),
            },
            "lane_change": {
                "speed": self.lane_change_speed,
                "units": {m.name: m.unit for m in LANE_CHANGE_METRICS},
                "rows": self.lane_change_rows(),
            },
        }

    # ------------------------------------------------------------------ figures
    def plot_weave_loops(self) -> Any:
        """Torque–a_y (top) and angle–a_y (bottom) loops, one column per speed."""
        from .plotting import figure

        fig, axes = figure(2, len(self.speeds), size=(5.0 * len(self.speeds), 8.0))
        for j, v in enumerate(self.speeds):
            for name in self.designs:
                res = self.weaves.get((name, v))
                if not isinstance(res, WeaveResult):
                    continue
                lp = res.loop()
                ay = lp["a_y"] / GRAVITY
                axes[0, j].plot(ay, lp["tau_D"], label=name)
                axes[1, j].plot(ay, np.degrees(lp["theta"]), label=name)
            axes[0, j].set_title(f"{v:g} m/s")
            axes[0, j].set_ylabel("hand-wheel torque [N m]")
            axes[1, j].set_ylabel("hand-wheel angle [deg]")
            for ax in axes[:, j]:
                ax.set_xlabel("lateral acceleration a_y [g]")
                ax.grid(True, linewidth=0.3)
        axes[0, 0].legend(fontsize="small")
        return fig

    def plot_lane_changes(self) -> Any:
        """Path error and driver torque against distance for every design."""
        from .plotting import figure

        fig, axes = figure(2, 1, size=(11.0, 7.0))
        for name in self.designs:
            res = self.lane_changes.get(name)
            if not isinstance(res, LaneChangeResult):
                continue
            s = res.signals
            axes[0, 0].plot(s["X"], s["error"], label=name)
            axes[1, 0].plot(s["X"], s["tau_D"], label=name)
        axes[0, 0].set_ylabel("path error Y - y_ref [m]")
        axes[1, 0].set_ylabel("driver torque [N m]")
        for ax in axes[:, 0]:
            ax.set_xlabel("X [m]")
            ax.grid(True, linewidth=0.3)
        axes[0, 0].legend(fontsize="small")
        axes[0, 0].set_title(f"double lane change at {self.lane_change_speed:g} m/s")
        return fig

    def render_figures(
        self, formats: Sequence[str], *, dpi: int = 150, png_dpi: int | None = None
    ) -> dict[str, dict[str, bytes]]:
        """Each figure of :data:`MANEUVER_FIGURES` rendered once per format."""
        if not formats:
            return {}
        return {
            stem: render_figure(getattr(self, method), formats, dpi=dpi, png_dpi=png_dpi)
            for stem, _, method in MANEUVER_FIGURES
        }

    # ------------------------------------------------------------------ report
    def html_section(self, figures: Mapping[str, Mapping[str, bytes]]) -> str:
        """The report's manoeuvre section (tables and the embedded PNG figures)."""
        import base64

        parts = [
            "<h2>Manoeuvres on the nonlinear machine</h2>",
            "<p>Magic-formula tyres, the rear steering servo of the vehicle file, the motor "
            "with its inductance and the drive's voltage and current limits. Weave: the "
            f"hand-wheel angle imposed as a {WEAVE_FREQUENCY:g} Hz sine, its amplitude set "
            f"so that a<sub>y</sub> peaks at {WEAVE_AMPLITUDE:g} g; metrics at the instant "
            "a<sub>y</sub> crosses zero rising (0.1 g metrics on the loop's mean curve). "
            "Lane change: ISO 3888-1 sections sized for the machine, MacAdam's preview "
            "driver. See docs/maneuvers.md.</p>",
            "<h3>Weave</h3>",
        ]
        header = ["design", "speed [m/s]"] + [f"{m.name} [{m.unit}]" for m in WEAVE_METRICS]
        rows = []
        for row in self.weave_rows():
            cells = [row["design"], f"{row['speed']:g}"] + [
                fmt_cell(row[m.name]) for m in WEAVE_METRICS
            ]
            if row["failure"]:
                cells[2] = "failed: " + row["failure"]
            rows.append(cells)
        parts.append(html_table(header, rows))
        parts.append(f"<h3>Double lane change at {self.lane_change_speed:g} m/s</h3>")
        header = ["design", "description"] + [f"{m.name} [{m.unit}]" for m in LANE_CHANGE_METRICS]
        rows = []
        for row in self.lane_change_rows():
            cells = [row["design"], DESIGN_LABELS[row["design"]]] + [
                fmt_cell(row[m.name]) for m in LANE_CHANGE_METRICS
            ]
            if row["failure"]:
                cells[2] = "failed: " + row["failure"]
            rows.append(cells)
        parts.append(html_table(header, rows))
        for stem, title, _ in MANEUVER_FIGURES:
            if stem in figures and "png" in figures[stem]:
                b64 = base64.b64encode(figures[stem]["png"]).decode("ascii")
                parts.append(f"<h3>{html.escape(title)}</h3>")
                parts.append(f"<img alt='{html.escape(title)}' src='data:image/png;base64,{b64}'>")
        return "\n".join(parts)


def maneuver_study(
    params: Parameters | None = None,
    designs: Sequence[str] | None = None,
    *,
    speeds: Sequence[float] = MANEUVER_SPEEDS,
    lane_change_speed: float = LANE_CHANGE_SPEED,
    region: PoleRegion = DEFAULT_REGION,
    progress: Progress | None = None,
) -> ManeuverStudy:
    """Weave tests and lane changes of every design (the report's manoeuvre section).

    Parameters
    ----------
    params
        The machine; the reference machine when None.
    designs
        Design names (:data:`rwsteer.studies.maneuvers.MANEUVER_DESIGNS`); all when None.
    speeds
        Weave speeds [m/s].
    lane_change_speed
        Lane-change speed [m/s].
    region
        Pole region of the designs that design for one.
    progress
        Optional callback ``(stage, fraction)``.

    Returns
    -------
    ManeuverStudy
        Failed manoeuvres (:class:`~rwsteer.errors.SimulationError`) are recorded with
        their message.
    """
    from .maneuvers import MANEUVER_DESIGNS

    P = Parameters.reference() if params is None else params
    names = tuple(MANEUVER_DESIGNS) if designs is None else tuple(designs)
    for n in names:
        check_maneuver_design(n)
    report = progress or (lambda stage, fraction: None)
    total = len(names) * (len(speeds) + 1)
    done = 0
    weaves: dict[tuple[str, float], WeaveResult | str] = {}
    lanes: dict[str, LaneChangeResult | str] = {}
    for name in names:
        for v in speeds:
            report(f"weave {name} {v:g} m/s", done / total)
            try:
                weaves[(name, float(v))] = weave_test(name, P, v, region=region)
            except SimulationError as exc:
                weaves[(name, float(v))] = str(exc)
            done += 1
        report(f"lane change {name}", done / total)
        try:
            lanes[name] = lane_change(name, P, lane_change_speed, region=region)
        except SimulationError as exc:
            lanes[name] = str(exc)
        done += 1
    report("manoeuvres", 1.0)
    return ManeuverStudy(
        params=P,
        designs=names,
        speeds=tuple(float(v) for v in speeds),
        lane_change_speed=float(lane_change_speed),
        weaves=weaves,
        lane_changes=lanes,
    )
