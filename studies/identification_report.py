"""The identification section of the study report (``rwsteer study --identification``).

After a tyre change the machine's cornering stiffnesses are ``C_F`` and ``C_R`` times a
factor (:data:`TYRE_SCALES`: −30 % and +30 %, and the unchanged machine), while a
design keeps the nominal values. :func:`identification_study` runs, for every emulation
design (:data:`IDENTIFICATION_DESIGNS`), speed (:data:`IDENTIFICATION_SPEEDS`) and tyre
factor, the weave test (0.2 Hz, 0.1 g, magic-formula tyres, the rear servo) with the
fixed nominal gain (identification off) and with the adaptive gain (on: the stiffnesses
identified by recursive least squares during the weave, the gain recomputed with them;
:mod:`rwsteer.studies.maneuvers`), and the front-steered column on the same machine as
the feel reference. Two feel errors against that reference, as the main study defines
them (:data:`rwsteer.studies.catalog.METRICS`):

* ``feel_error`` [%]: the steady-state torque gradient of the linear closed loop (the
  changed machine, the gain in use at the end of the weave) against the column's, the
  study's ``feel_error``;
* ``weave_feel_error`` [%]: the weave's ``torque_gradient_0g`` against the column's
  weave on the same machine.

It also drives the double lane change at 11 m/s with each adaptive design after each
tyre change: the estimator's final error and convergence time there and in the weaves
are the convergence table.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from .._io import render_figure, write_csv, write_json
from ..design.identification import IdentificationSettings, identified_gain
from ..design.methods import check_method
from ..design.regions import DEFAULT_REGION, PoleRegion
from ..errors import SimulationError
from ..models.linear import linearize_sweep
from ..models.parameters import GRAVITY, ParameterError, Parameters
from ..models.symbolic import check_convention
from ._html import fmt_cell, html_table
from .double_lane_change import LaneChangeResult, lane_change
from .maneuvers import CONVERGENCE_BAND, MachineSetup
from .response import closed_loop, signal_rows
from .weave import WeaveResult, weave_test

__all__ = [
    "IDENTIFICATION_DESIGNS",
    "IDENTIFICATION_FIGURES",
    "IDENTIFICATION_SPEEDS",
    "TYRE_SCALES",
    "IdentificationStudy",
    "identification_study",
]

IDENTIFICATION_DESIGNS: Final = ("emulation", "optimal-damping", "feel-emulation")
"""The designs built on the emulation law, whose rendered ``Ĉ_F`` the estimate replaces."""

IDENTIFICATION_SPEEDS: Final = (5.0, 11.0, 20.0)
"""Speeds of the section's weave tests [m/s]."""

TYRE_SCALES: Final = (0.7, 1.0, 1.3)
"""Factors on the machine's ``C_F`` and ``C_R``: a ±30 % tyre change and none."""

LANE_CHANGE_SPEED: Final = 11.0
"""Speed of the section's lane changes [m/s]."""

IDENTIFICATION_FIGURES: Final = (
    ("identification_feel", "Feel error after a tyre change, identification off and on",
     "plot_feel"),
    ("identification_convergence", "Identified stiffnesses along a weave and a lane change "
     "at 11 m/s", "plot_convergence"),
)  # fmt: skip
"""Figures of the section: file stem, title, :class:`IdentificationStudy` method."""

FEEL_COLUMNS: Final = (
    ("torque_gradient", "N m/g"),
    ("reference_torque_gradient", "N m/g"),
    ("feel_error", "%"),
    ("torque_gradient_0g", "N m/g"),
    ("reference_torque_gradient_0g", "N m/g"),
    ("weave_feel_error", "%"),
    ("C_F_hat", "N/rad"),
    ("C_R_hat", "N/rad"),
    ("convergence_time", "s"),
)
"""Value columns of :meth:`IdentificationStudy.feel_rows` and their units."""

CONVERGENCE_COLUMNS: Final = (
    ("C_F", "N/rad"),
    ("C_R", "N/rad"),
    ("C_F_hat", "N/rad"),
    ("C_R_hat", "N/rad"),
    ("error_F", "%"),
    ("error_R", "%"),
    ("convergence_time", "s"),
    ("used_fraction", "1"),
    ("gain_updates", "1"),
    ("window_change", "%"),
)
"""Value columns of :meth:`IdentificationStudy.convergence_rows` and their units."""

Progress = Callable[[str, float], None]
Key = tuple[str, float, float, bool]


def steady_torque_gradient(setup: MachineSetup, K: Any) -> float:
    """Steady-state torque gradient [N m/g] of the linear closed loop: the simulated
    (tyre-changed) machine of ``setup`` with the gain ``K`` (``(4,)``, None for a column)
    — the main study's ``torque_gradient``, ``g / a_y,ss`` per unit hand-wheel torque."""
    machine = setup.machine
    sweep = linearize_sweep(
        "sbw" if setup.steering == "sbw" else setup.steering,
        [setup.speed],
        machine,
        convention=check_convention(setup.convention),
    )
    gain = None if K is None else np.asarray(K, dtype=float).reshape(1, -1)
    A, B = closed_loop(sweep, gain)
    C = signal_rows(sweep, machine, gain)
    x_ss = -np.linalg.solve(A[0], B[0])
    a_y = float(C[0, 3] @ x_ss)
    return GRAVITY / a_y


@dataclass(frozen=True, eq=False)
class IdentificationStudy:
    """Weaves and lane changes with identification off and on after tyre changes.

    Attributes
    ----------
    params : Parameters
        The nominal machine (what the designs know).
    designs, speeds, scales : tuple
        Designs, weave speeds [m/s] and tyre factors.
    settings : IdentificationSettings
        The estimator's and the adaptive gain's settings.
    weaves : dict
        ``(design, speed, scale, identification)`` to its :class:`WeaveResult`, or the
        reason it failed; the design ``"fws-column"`` (with ``False``) is the reference.
    lane_changes : dict
        ``(design, scale)`` to the adaptive lane change at :data:`LANE_CHANGE_SPEED`, or
        the reason it failed.
    region : PoleRegion
        Pole region of the designs that design for one.
    """

    params: Parameters
    designs: tuple[str, ...]
    speeds: tuple[float, ...]
    scales: tuple[float, ...]
    settings: IdentificationSettings
    weaves: Mapping[Key, WeaveResult | str]
    lane_changes: Mapping[tuple[str, float], LaneChangeResult | str]
    region: PoleRegion = DEFAULT_REGION

    def _final_gain(self, res: WeaveResult) -> Any:
        """The gain in use at the end of a weave: the nominal or the last recomputed."""
        s = res.setup
        if s.identification is None:
            return s.K
        gF, gR = (float(res.signals[n][-1]) for n in ("gain_C_F_hat", "gain_C_R_hat"))
        if gF == s.params.C_F and gR == s.params.C_R:
            return s.K
        return identified_gain(
            check_method(s.design), s.params, s.speed, gF, gR, region=s.region,
            convention=s.convention,
        )  # fmt: skip

    def feel_rows(self) -> list[dict[str, Any]]:
        """One row per design, speed, tyre factor and identification off/on: the
        :data:`FEEL_COLUMNS` (None where undefined or failed) and ``failure``.

        ``C_F_hat`` and ``C_R_hat`` are the stiffnesses of the gain in use at the end
        (the nominal ones without identification; with it the estimates when the gain
        was last recomputed, within ``gain_tolerance`` of the final estimates of
        :meth:`convergence_rows`)."""
        rows = []
        for v in self.speeds:
            for scale in self.scales:
                ref = self.weaves.get(("fws-column", v, scale, False))
                ref_tg = ref_weave = None
                if isinstance(ref, WeaveResult):
                    ref_tg = steady_torque_gradient(ref.setup, None)
                    ref_weave = ref.metrics["torque_gradient_0g"]
                for name in self.designs:
                    for ident in (False, True):
                        row: dict[str, Any] = {
                            "design": name,
                            "speed": v,
                            "tyre_scale": scale,
                            "identification": ident,
                        }
                        row.update({c: None for c, _ in FEEL_COLUMNS})
                        res = self.weaves.get((name, v, scale, ident))
                        failure = res if isinstance(res, str) else None
                        if isinstance(ref, str):
                            failure = f"reference: {ref}"
                        row["reference_torque_gradient"] = ref_tg
                        row["reference_torque_gradient_0g"] = ref_weave
                        if isinstance(res, WeaveResult):
                            tg = steady_torque_gradient(res.setup, self._final_gain(res))
                            tg0 = res.metrics["torque_gradient_0g"]
                            row["torque_gradient"] = tg
                            row["torque_gradient_0g"] = tg0
                            row["feel_error"] = _error(tg, ref_tg)
                            row["weave_feel_error"] = _error(tg0, ref_weave)
                            info = res.identification
                            if info is None:
                                row["C_F_hat"], row["C_R_hat"] = self.params.C_F, self.params.C_R
                            else:  # the stiffnesses of the gain in use at the end
                                row["C_F_hat"] = float(res.signals["gain_C_F_hat"][-1])
                                row["C_R_hat"] = float(res.signals["gain_C_R_hat"][-1])
                                row["convergence_time"] = info["convergence_time"]
                        row["failure"] = failure
                        rows.append(row)
        return rows

    def convergence_rows(self) -> list[dict[str, Any]]:
        """One row per adaptive manoeuvre (the weaves with identification, then the lane
        changes): the estimator's :data:`CONVERGENCE_COLUMNS` and ``failure``."""
        rows = []
        items: list[tuple[str, str, float, float, Any]] = [
            ("weave", name, v, scale, res)
            for (name, v, scale, ident), res in self.weaves.items()
            if ident
        ]
        items += [
            ("lane-change", name, LANE_CHANGE_SPEED, scale, res)
            for (name, scale), res in self.lane_changes.items()
        ]
        for manoeuvre, name, v, scale, res in items:
            row: dict[str, Any] = {
                "maneuver": manoeuvre,
                "design": name,
                "speed": v,
                "tyre_scale": scale,
            }
            row.update({c: None for c, _ in CONVERGENCE_COLUMNS})
            if isinstance(res, str):
                row["failure"] = res
            else:
                info = res.identification
                row.update({c: info[c] for c, _ in CONVERGENCE_COLUMNS})
                row["failure"] = None
            rows.append(row)
        return rows

    def to_json(self) -> dict[str, Any]:
        """``identification.json``: both tables with their units and the settings."""
        return {
            "settings": self.settings.as_dict(),
            "convergence_band": CONVERGENCE_BAND,
            "feel": {"units": dict(FEEL_COLUMNS), "rows": self.feel_rows()},
            "convergence": {
                "units": dict(CONVERGENCE_COLUMNS),
                "rows": self.convergence_rows(),
            },
        }

    def write_tables(self, stage: Path) -> None:
        """``identification_feel.csv``, ``identification_convergence.csv`` and
        ``identification.json`` into the folder ``stage``."""
        for name, rows in (
            ("identification_feel.csv", self.feel_rows()),
            ("identification_convergence.csv", self.convergence_rows()),
        ):
            header = list(rows[0]) if rows else []
            write_csv(
                stage / name,
                header,
                ([("" if r[h] is None else r[h]) for h in header] for r in rows),
            )
        write_json(stage / "identification.json", self.to_json())

    # ------------------------------------------------------------------ figures
    def plot_feel(self) -> Any:
        """Steady-state (top) and weave (bottom) feel error against speed, one column per
        tyre factor; dashed: identification off, solid: on."""
        from .plotting import figure

        n = len(self.scales)
        fig, axes = figure(2, n, size=(4.6 * n, 7.5))
        rows = self.feel_rows()
        colours = {name: f"C{k}" for k, name in enumerate(self.designs)}
        # emulation and optimal-damping share the law, so their steady states coincide
        markers = {name: "os^vD"[k % 5] for k, name in enumerate(self.designs)}
        for j, scale in enumerate(self.scales):
            for name in self.designs:
                for ident in (False, True):
                    sel = [
                        r
                        for r in rows
                        if r["design"] == name
                        and r["tyre_scale"] == scale
                        and r["identification"] == ident
                    ]
                    v = [r["speed"] for r in sel]
                    style = "-" if ident else "--"
                    label = f"{name}, identification {'on' if ident else 'off'}"
                    for i, key in enumerate(("feel_error", "weave_feel_error")):
                        y = [math.nan if r[key] is None else r[key] for r in sel]
                        axes[i, j].plot(
                            v, y, style, marker=markers[name], markersize=4,
                            color=colours[name], label=label,
                        )  # fmt: skip
            axes[0, j].set_title(f"C_F, C_R x{scale:g}")
            axes[0, j].set_ylabel("steady-state feel error [%]")
            axes[1, j].set_ylabel("weave (0.2 Hz) feel error [%]")
            for ax in axes[:, j]:
                ax.set_xlabel("speed [m/s]")
                ax.axhline(0.0, color="0.6", linewidth=0.6)
                ax.grid(True, linewidth=0.3)
        axes[0, 0].legend(fontsize="x-small")
        return fig

    def plot_convergence(self) -> Any:
        """``Ĉ/C`` of both axles along the weave and the lane change at 11 m/s (the
        first adaptive design with both), one line per axle and tyre factor."""
        from .plotting import figure

        fig, axes = figure(1, 2, size=(11.0, 4.2))
        name = "feel-emulation" if "feel-emulation" in self.designs else self.designs[0]
        for scale in self.scales:
            for k, res in enumerate(
                (
                    self.weaves.get((name, LANE_CHANGE_SPEED, scale, True)),
                    self.lane_changes.get((name, scale)),
                )
            ):
                if not isinstance(res, WeaveResult | LaneChangeResult):
                    continue
                s, m = res.signals, res.setup.machine
                axes[0, k].plot(s.t, s["C_F_hat"] / m.C_F, label=f"front, x{scale:g}")
                axes[0, k].plot(s.t, s["C_R_hat"] / m.C_R, "--", label=f"rear, x{scale:g}")
        axes[0, 0].set_title(f"weave, {name} at {LANE_CHANGE_SPEED:g} m/s")
        axes[0, 1].set_title(f"double lane change, {name} at {LANE_CHANGE_SPEED:g} m/s")
        for ax in axes[0]:
            ax.set_xlabel("time [s]")
            ax.set_ylabel("identified / true stiffness")
            ax.axhspan(1.0 - CONVERGENCE_BAND, 1.0 + CONVERGENCE_BAND, color="0.9")
            ax.grid(True, linewidth=0.3)
            ax.legend(fontsize="x-small")
        return fig

    def render_figures(
        self, formats: Sequence[str], *, dpi: int = 150, png_dpi: int | None = None
    ) -> dict[str, dict[str, bytes]]:
        """Each figure of :data:`IDENTIFICATION_FIGURES` rendered once per format."""
        if not formats:
            return {}
        return {
            stem: render_figure(getattr(self, method), formats, dpi=dpi, png_dpi=png_dpi)
            for stem, _, method in IDENTIFICATION_FIGURES
        }

    # ------------------------------------------------------------------ report
    def html_section(self, figures: Mapping[str, Mapping[str, bytes]]) -> str:
        """The report's identification section (tables and the embedded PNG figures)."""
        import base64

        s = self.settings
        parts = [
            "<h2>Cornering-stiffness identification and adaptive emulation</h2>",
            "<p>The machine's C<sub>F</sub> and C<sub>R</sub> scaled by the tyre factor "
            "after the design. Identification off: the nominal gain; on: recursive least "
            f"squares (memory {s.memory:g} s, filter {s.bandwidth:g} Hz, guard "
            f"{s.min_slip:g} rad) during the manoeuvre and the gain recomputed with the "
            f"estimates every {s.gain_period:g} s. Weave 0.2 Hz, 0.1 g, magic-formula tyres, "
            "rear servo. Feel error against the front-steered column on the same machine: "
            "steady state (the study's feel_error, with the gain in use at the end) and "
            "the weave's torque_gradient_0g. See docs/maneuvers.md.</p>",
            "<h3>Feel error</h3>",
        ]
        header = ["design", "speed [m/s]", "tyre factor", "identification"] + [
            f"{c} [{u}]" for c, u in FEEL_COLUMNS
        ]
        rows = []
        for row in self.feel_rows():
            cells = [
                row["design"],
                f"{row['speed']:g}",
                f"{row['tyre_scale']:g}",
                "on" if row["identification"] else "off",
            ] + [fmt_cell(row[c]) for c, _ in FEEL_COLUMNS]
            if row["failure"]:
                cells[4] = "failed: " + row["failure"]
            rows.append(cells)
        parts.append(html_table(header, rows))
        parts.append(f"<h3>Convergence (both axles within {100 * CONVERGENCE_BAND:g} %)</h3>")
        header = ["manoeuvre", "design", "speed [m/s]", "tyre factor"] + [
            f"{c} [{u}]" for c, u in CONVERGENCE_COLUMNS
        ]
        rows = []
        for row in self.convergence_rows():
            cells = [
                row["maneuver"],
                row["design"],
                f"{row['speed']:g}",
                f"{row['tyre_scale']:g}",
            ] + [fmt_cell(row[c]) for c, _ in CONVERGENCE_COLUMNS]
            if row["failure"]:
                cells[4] = "failed: " + row["failure"]
            rows.append(cells)
        parts.append(html_table(header, rows))
        for stem, title, _ in IDENTIFICATION_FIGURES:
            if stem in figures and "png" in figures[stem]:
                b64 = base64.b64encode(figures[stem]["png"]).decode("ascii")
                parts.append(f"<h3>{html.escape(title)}</h3>")
                parts.append(f"<img alt='{html.escape(title)}' src='data:image/png;base64,{b64}'>")
        return "\n".join(parts)


def _error(value: float | None, reference: float | None) -> float | None:
    if value is None or reference is None or reference == 0.0:
        return None
    return 100.0 * (value - reference) / reference


def identification_study(
    params: Parameters | None = None,
    designs: Sequence[str] = IDENTIFICATION_DESIGNS,
    *,
    speeds: Sequence[float] = IDENTIFICATION_SPEEDS,
    scales: Sequence[float] = TYRE_SCALES,
    settings: IdentificationSettings | None = None,
    region: PoleRegion = DEFAULT_REGION,
    progress: Progress | None = None,
) -> IdentificationStudy:
    """Weaves with identification off and on after tyre changes, and adaptive lane changes.

    Parameters
    ----------
    params
        The nominal machine; the reference machine when None.
    designs
        Steer-by-wire designs (default the emulation designs).
    speeds
        Weave speeds [m/s].
    scales
        Tyre factors on ``C_F`` and ``C_R``, each > 0.
    settings
        Identification settings (defaults when None).
    region
        Pole region of the designs that design for one.
    progress
        Optional callback ``(stage, fraction)``.

    Returns
    -------
    IdentificationStudy
        Manoeuvres that fail (:class:`~rwsteer.errors.SimulationError`) are recorded
        with their message.
    """
    P = Parameters.reference() if params is None else params
    names = tuple(designs)
    if not names:
        raise ParameterError("designs is empty; allowed: steer-by-wire designs")
    for n in names:
        check_method(n)
    st = IdentificationSettings() if settings is None else settings
    report = progress or (lambda stage, fraction: None)
    vs = tuple(float(v) for v in speeds)
    sc = tuple(float(s) for s in scales)
    total = len(vs) * len(sc) * (1 + 2 * len(names)) + len(names) * len(sc)
    done = 0
    weaves: dict[Key, WeaveResult | str] = {}
    lanes: dict[tuple[str, float], LaneChangeResult | str] = {}

    for v in vs:
        for scale in sc:
            for name, ident in (
                ("fws-column", False),
                *[(n, i) for n in names for i in (False, True)],
            ):
                report(f"weave {name} {v:g} m/s x{scale:g}", done / total)
                weave: WeaveResult | str
                try:
                    weave = weave_test(
                        name, P, v, tyre_scale=scale, identification=st if ident else None,
                        region=region,
                    )  # fmt: skip
                except SimulationError as exc:
                    weave = str(exc)
                weaves[(name, v, scale, ident)] = weave
                done += 1
    for name in names:
        for scale in sc:
            report(f"lane change {name} x{scale:g}", done / total)
            lane: LaneChangeResult | str
            try:
                lane = lane_change(
                    name, P, LANE_CHANGE_SPEED, tyre_scale=scale, identification=st,
                    region=region,
                )  # fmt: skip
            except SimulationError as exc:
                lane = str(exc)
            lanes[(name, scale)] = lane
            done += 1
    report("identification", 1.0)
    return IdentificationStudy(
        params=P,
        designs=names,
        speeds=vs,
        scales=sc,
        settings=st,
        weaves=weaves,
        lane_changes=lanes,
        region=region,
    )
