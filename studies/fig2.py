"""Reproduction of Fig. 2a–e of Kis & Jánosi (2011): free-control pole maps.

Section 2.3 of the paper plots the poles of the single-track machine with a mechanical
steering column and a *free* hand wheel (the driver's torque is the input, so the
column's own dynamics are part of the system) while one parameter changes:

* 2a ``fws-column`` (front-steered) against speed: both pole pairs slow down and the
  machine becomes unstable at about 25 m/s;
* 2b decreasing rear cornering stiffness ``C_R`` at a fixed speed: the faster pair loses
  damping and the slower pair becomes unstable "because of the over steering";
* 2c decreasing pneumatic trail ``t``: the hand-wheel poles become overdamped (real);
* 2d column damping ``d_S``: a higher speed needs more viscous friction;
* 2e ``rws-column`` (rear-steered) against speed: a real pole in the right half-plane.

:func:`fig2_study` computes every panel with batched :func:`linearize_sweep` calls and
checks each statement numerically (:class:`Claim`); nothing in the claims table is
hard-coded. The result has the API shared by the reproduction studies
(:class:`~rwsteer.studies.claims.StudyResult`: ``claims()``, ``summary()``,
``claims_table()``, ``passed``, ``write(out_dir, *, force=False)``) and
:meth:`Fig2Result.to_json`, the document of ``fig2.json``.
:meth:`Fig2Result.write` saves ``fig2a.png/.svg/.csv`` ... ``fig2e.*``,
``fig2d_onset.csv``, ``fig2d_min_damping.csv``, ``fig2.json``, ``fig2.md`` (claims,
notes and parameters), ``claims.csv`` and ``claims.md`` atomically. The command
``rwsteer reproduce fig2`` runs it.

Two closed forms explain what the sweeps show (derived by eliminating the aligning
torque row of the 4×4 state matrix; both are independent of speed, mass and ``d_S``):

* front-steered free control: ``det A = + b t C_F C_R / (i_S i_ST J_S I_z) > 0``, so no
  real pole can cross the origin: the fixed-control oversteer divergence at
  ``v_crit = √(C_F C_R l² / (m (a C_F − b C_R)))`` does not exist with a free hand
  wheel, and every free-control instability of ``fws-column`` is oscillatory;
* rear-steered free control: ``det A = − a t C_F C_R / (i_S i_ST J_S I_z) < 0``: the four
  poles have a negative product, so an odd number of them are real and positive, for
  every physical parameter set and speed.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._io import save_figure, staged_output_dir, write_csv, write_json, write_text
from ..models import (
    ParameterError,
    Parameters,
    linearize_sweep,
    validate_speed,
    validate_speeds,
)
from ..models.stability import (
    OnsetResult,
    damping_ratio,
    is_real_pole,
    onset_speed,
    parameter_stability_intervals,
    participation_factors,
    track_poles,
)
from ..models.symbolic import check_convention
from .claims import Claim, claim_rows, format_claims, write_claims
from .plotting import mark_imaginary_axis

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "PANELS",
    "DampingOnset",
    "Fig2Result",
    "PoleMap",
    "fig2_study",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

PANELS: Final = ("fig2a", "fig2b", "fig2c", "fig2d", "fig2e")
"""Panel names, also the stems of the written files."""

DEFAULT_SPEEDS: Final[FloatArray] = np.round(np.arange(1.0, 40.0 + 1e-9, 0.25), 10)
"""Speed sweep of panels a, d and e: 1 to 40 m/s in steps of 0.25 m/s."""

DEFAULT_PANEL_SPEED: Final = 15.0
"""Fixed speed of panels b and c [m/s] (below the 25 m/s onset of the reference)."""

CR_FRACTIONS: Final = (0.04, 1.0)
"""Panel b sweeps ``C_R`` from the nominal value down to 4 % of it."""

TRAIL_FRACTIONS: Final = (1e-4, 1.0)
"""Panel c sweeps ``t`` from the nominal value down to 1e-4 of it (geometric)."""

N_PARAMETER_GRID: Final = 241
"""Grid points of the parameter sweeps of panels b and c."""

LOCI_DAMPING_FACTORS: Final = (0.5, 1.0, 2.0, 8.0)
"""Multiples of the nominal ``d_S`` whose pole loci panel d draws."""

CLAIM_DAMPING_FACTORS: Final = (0.5, 1.0, 2.0)
"""Multiples of the nominal ``d_S`` over which claim 2d.onset is checked."""

ONSET_TABLE_FACTORS: Final = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0)
"""Multiples of the nominal ``d_S`` of the onset table (``fig2d_onset.csv``)."""

MIN_DAMPING_SPEEDS: Final = (20.0, 22.5, 25.0, 27.5, 30.0, 35.0, 40.0)
"""Speeds [m/s] at which the smallest stabilising ``d_S`` is computed (claim 2d.min)."""

DAMPING_RANGE: Final = (0.0, 50.0)
"""Search range of the smallest stabilising ``d_S`` [N m s/rad]."""

ONSET_SEARCH: Final[FloatArray] = np.round(np.arange(0.5, 80.0 + 1e-9, 0.05), 10)
"""Speed grid of every onset search [m/s]."""

RWS_CHECK_SPEEDS: Final[FloatArray] = np.round(np.arange(2.0, 30.0 + 1e-9, 0.01), 10)
"""Fine grid of claim 2e [m/s]."""

CLAMP_DAMPING: Final = 1e6
"""Column damping [N m s/rad] that clamps the hand wheel for claim 2.2."""

CLAMP_SPEEDS: Final = (5.0, 15.0, 25.0)
"""Speeds [m/s] of claim 2.2."""

ONSET_BAND: Final = (22.0, 28.0)
"""Claim 2a: the paper's "about 25 m/s", as a band [m/s]."""

CR_AGREEMENT: Final = 0.10
"""Claim 2b.free: relative agreement asked of the free-control C_R threshold."""

VIEW_MIN_SPEED: Final = 4.0
"""Speed panels show the real axis down to the poles of this speed [m/s] (CSV: all)."""


# --------------------------------------------------------------------- result types
@dataclass(frozen=True, eq=False)
class PoleMap:
    """Poles of one panel along its sweep.

    Attributes
    ----------
    name : str
        Panel name, e.g. ``"fig2a"`` (the file stem).
    title : str
        Plot title.
    system : str
        Linear system (``fws-column`` or ``rws-column``).
    swept : str
        Swept quantity: ``"speed"`` or a parameter symbol.
    unit : str
        SI unit of :attr:`values`.
    label : str
        Colour-bar label in display units.
    values : numpy.ndarray
        Swept values in SI units, shape ``(N,)``.
    poles : numpy.ndarray
        Poles [1/s], shape ``(N, n)``; each column is one continuous locus.
    display_scale : float
        Factor from SI to the display unit of :attr:`label`.
    log_colour : bool
        Colour by the logarithm of the swept value.
    series : str or None
        Second parameter that groups the rows (panel d: ``"d_S"``).
    series_unit : str
        SI unit of the series parameter.
    series_values : numpy.ndarray or None
        Series value of every row, shape ``(N,)``.
    view_re_min : float or None
        Left edge of the plotted real axis [1/s]; poles further left (fast real poles
        at walking speeds) are counted in a note on the plot and kept in the CSV.
    highlights : tuple of (complex, str)
        Poles to mark with a star (and their conjugates), with a legend label.
    """

    name: str
    title: str
    system: str
    swept: str
    unit: str
    label: str
    values: FloatArray
    poles: ComplexArray
    display_scale: float = 1.0
    log_colour: bool = False
    series: str | None = None
    series_unit: str = ""
    series_values: FloatArray | None = None
    view_re_min: float | None = None
    highlights: tuple[tuple[complex, str], ...] = ()

    def csv_header(self) -> list[str]:
        """Columns of the long-format CSV."""
        head = [f"{self.swept} [{self.unit}]", "pole", "re [1/s]", "im [rad/s]"]
        if self.series is not None:
            head.insert(0, f"{self.series} [{self.series_unit}]")
        return head

    def csv_rows(self) -> list[list[object]]:
        """Long format: one row per (sweep point, pole)."""
        rows: list[list[object]] = []
        for k in range(self.values.shape[0]):
            for j in range(self.poles.shape[1]):
                z = self.poles[k, j]
                row: list[object] = [_num(self.values[k]), j, _num(z.real), _num(z.imag)]
                if self.series_values is not None:
                    row.insert(0, _num(self.series_values[k]))
                rows.append(row)
        return rows


@dataclass(frozen=True)
class DampingOnset:
    """Onset speed of ``fws-column`` at one column damping (row of the 2d table)."""

    factor: float
    """Multiple of the nominal ``d_S``."""
    d_S: float
    """Column damping [N m s/rad]."""
    onset: OnsetResult | None
    """Onset (None: stable on the whole search range)."""


@dataclass(frozen=True, eq=False)
class Fig2Result:
    """Everything :func:`fig2_study` computed.

    The claims table is :meth:`claims` (kept in the private field ``_claims``); the
    shared result API is :class:`~rwsteer.studies.claims.StudyResult`.

    Attributes
    ----------
    params : Parameters
        The machine.
    convention : str
        Rear-steering sign convention of panel e.
    panel_speed : float
        Fixed speed of panels b and c [m/s].
    panels : Mapping[str, PoleMap]
        ``fig2a`` ... ``fig2e``.
    onset : OnsetResult or None
        Free-control onset of ``fws-column`` (panel a).
    damping_onsets : tuple of DampingOnset
        Onset speed against ``d_S`` (panel d).
    minimum_damping : tuple of (float, float or None)
        ``(speed [m/s], smallest stabilising d_S [N m s/rad] or None)`` (panel d).
    cr_threshold_free, cr_threshold_fixed, cr_closed_form : float or None
        ``C_R`` [N/rad] below which the machine is unstable at ``panel_speed``: free
        control (``fws-column``), fixed control (``bicycle``), and the closed form
        ``v² m a C_F / (C_F l² + v² m b)`` (the ``C_R`` with ``v_crit = panel_speed``).
    trail_threshold : float or None
        Trail [m] below which the hand-wheel mode of ``fws-column`` is real at
        ``panel_speed``.
    notes : tuple of str
        Computed findings beyond the claims.
    """

    params: Parameters
    convention: str
    panel_speed: float
    panels: Mapping[str, PoleMap]
    onset: OnsetResult | None
    damping_onsets: tuple[DampingOnset, ...]
    minimum_damping: tuple[tuple[float, float | None], ...]
    cr_threshold_free: float | None
    cr_threshold_fixed: float | None
    cr_closed_form: float | None
    trail_threshold: float | None
    _claims: tuple[Claim, ...]
    notes: tuple[str, ...] = field(default=())

    # ------------------------------------------------------------ claims
    def claims(self) -> tuple[Claim, ...]:
        """The paper's §2 statements checked on this machine, in table order."""
        return self._claims

    @property
    def passed(self) -> bool:
        """Whether every claim passes."""
        return all(c.passed for c in self._claims)

    # ------------------------------------------------------------ presentation
    def claims_table(self) -> str:
        """The claims as an aligned plain-text table (:func:`format_claims`)."""
        return format_claims(self._claims)

    def summary(self) -> list[dict[str, Any]]:
        """One row per claim (the study's main table), JSON-ready.

        Returns
        -------
        list of dict
            Keys ``id``, ``statement``, ``evidence``, ``criterion``, ``passed`` and
            ``verdict`` (:func:`~rwsteer.studies.claims.claim_rows`). The computed
            numbers (onsets, thresholds, damping tables) are in :meth:`to_json`.
        """
        return claim_rows(self._claims)

    def summary_markdown(self) -> str:
        """The claims table, the notes and the parameters as Markdown (``fig2.md``)."""

        def esc(s: str) -> str:
            return s.replace("|", "\\|")

        out = [
            "# Fig. 2 of Kis & Jánosi (2011): free-control pole maps",
            "",
            f"Fixed speed of panels b and c: {self.panel_speed:g} m/s; "
            f"rear-steering convention: {self.convention}.",
            "",
            "| id | statement | evidence | criterion | verdict |",
            "|---|---|---|---|---|",
        ]
        out += [
            f"| {esc(c.id)} | {esc(c.statement)} | {esc(c.evidence)} | {esc(c.criterion)} "
            f"| {c.verdict} |"
            for c in self._claims
        ]
        if self.notes:
            out += ["", "## Notes", ""] + [f"- {n}" for n in self.notes]
        out += ["", "## Parameters (SI units)", "", "| symbol | value |", "|---|---|"]
        out += [f"| {k} | {v:.6g} |" for k, v in self.params.as_dict().items()]
        return "\n".join(out) + "\n"

    def to_json(self) -> dict[str, Any]:
        """Every number of the study as one JSON-ready document (``fig2.json``).

        Returns
        -------
        dict
            ``panel_speed``, ``convention``, ``onset``, ``damping_onsets``,
            ``minimum_damping``, the ``C_R`` and trail thresholds, ``claims``, ``notes``
            and ``parameters``; ``None`` where a number is undefined.
        """
        return {
            "panel_speed": self.panel_speed,
            "convention": self.convention,
            "onset": _onset_json(self.onset),
            "damping_onsets": [
                {"factor": d.factor, "d_S": d.d_S, "onset": _onset_json(d.onset)}
                for d in self.damping_onsets
            ],
            "minimum_damping": [{"speed": v, "d_S": d} for v, d in self.minimum_damping],
            "cr_threshold_free": self.cr_threshold_free,
            "cr_threshold_fixed": self.cr_threshold_fixed,
            "cr_closed_form": self.cr_closed_form,
            "trail_threshold": self.trail_threshold,
            "claims": [
                {
                    "id": c.id,
                    "statement": c.statement,
                    "evidence": c.evidence,
                    "criterion": c.criterion,
                    "verdict": c.verdict,
                }
                for c in self._claims
            ],
            "notes": list(self.notes),
            "parameters": self.params.as_dict(),
        }

    def plot_panel(self, name: str) -> Figure:
        """Matplotlib figure of one panel (``"fig2a"`` ... ``"fig2e"``)."""
        if name not in self.panels:
            raise ValueError(f"panel {name!r} is unknown; allowed: {', '.join(PANELS)}")
        from matplotlib.figure import Figure

        panel = self.panels[name]
        if name == "fig2d":
            fig = Figure(figsize=(15.0, 4.8), layout="constrained")
            ax_map, ax_onset, ax_min = fig.subplots(1, 3, width_ratios=(1.5, 1.0, 1.0))
            _draw_pole_map(fig, ax_map, panel)
            self._draw_damping_curves(ax_onset, ax_min)
        else:
            fig = Figure(figsize=(7.5, 5.2), layout="constrained")
            ax = fig.add_subplot()
            _draw_pole_map(fig, ax, panel)
        return fig

    def _draw_damping_curves(self, ax_onset: Any, ax_min: Any) -> None:
        rows = [d for d in self.damping_onsets if d.d_S > 0.0 and d.onset is not None]
        if rows:
            ax_onset.plot(
                [d.d_S for d in rows], [d.onset.speed for d in rows if d.onset], "o-", color="C0"
            )
        nominal = self.params.d_S
        if nominal > 0.0:
            ax_onset.axvline(nominal, color="0.5", ls=":", label=f"nominal d_S = {nominal:g}")
            ax_onset.legend(loc="best", fontsize="small")
        ax_onset.set_xscale("log")
        ax_onset.set_xlabel("column damping d_S [N m s/rad]")
        ax_onset.set_ylabel("onset speed [m/s]")
        ax_onset.set_title("free-control onset speed against d_S")
        ax_onset.grid(True, alpha=0.3)
        pts = [(v, d) for v, d in self.minimum_damping if d is not None]
        if pts:
            ax_min.plot([v for v, _ in pts], [d for _, d in pts], "s-", color="C3")
        ax_min.set_xlabel("speed v [m/s]")
        ax_min.set_ylabel("smallest stabilising d_S [N m s/rad]")
        ax_min.set_title("viscous friction needed for stability")
        ax_min.grid(True, alpha=0.3)

    # ------------------------------------------------------------ files
    def write(self, out_dir: str | Path, *, force: bool = False) -> list[Path]:
        """Write every panel (PNG, SVG, CSV), the tables and the claims.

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

        Raises
        ------
        OutputExistsError
            ``out_dir`` is not empty and ``force`` is false.
        """
        with staged_output_dir(out_dir, force=force) as out:
            written: list[Path] = []
            for name in PANELS:
                panel = self.panels[name]
                written.append(write_csv(out / f"{name}.csv", panel.csv_header(), panel.csv_rows()))
                written += save_figure(self.plot_panel(name), out / name)
            written.append(
                write_csv(
                    out / "fig2d_onset.csv",
                    [
                        "d_S factor",
                        "d_S [N m s/rad]",
                        "onset speed [m/s]",
                        "kind",
                        "frequency [rad/s]",
                    ],
                    [
                        [
                            _num(d.factor),
                            _num(d.d_S),
                            "" if d.onset is None else _num(d.onset.speed),
                            "stable" if d.onset is None else d.onset.kind,
                            "" if d.onset is None else _num(d.onset.frequency),
                        ]
                        for d in self.damping_onsets
                    ],
                )
            )
            written.append(
                write_csv(
                    out / "fig2d_min_damping.csv",
                    ["speed [m/s]", "minimum d_S [N m s/rad]"],
                    [[_num(v), "" if d is None else _num(d)] for v, d in self.minimum_damping],
                )
            )
            written += write_claims(out, self._claims)
            written.append(write_text(out / "fig2.md", self.summary_markdown()))
            written.append(write_json(out / "fig2.json", self.to_json()))
        # the files were written into the staging folder, now moved into place
        return [Path(out_dir) / p.name for p in written]


# --------------------------------------------------------------------- helpers
def _num(x: float | np.floating[Any]) -> str:
    """Number as text with 12 significant digits (round-trips the CSVs well enough)."""
    return f"{float(x):.12g}"


def _onset_json(o: OnsetResult | None) -> dict[str, Any] | None:
    if o is None:
        return None
    return {
        "speed": o.speed,
        "frequency": o.frequency,
        "kind": o.kind,
        "at_range_start": o.at_range_start,
    }


def _fmt_onset(o: OnsetResult | None) -> str:
    if o is None:
        return f"stable on {ONSET_SEARCH[0]:g}–{ONSET_SEARCH[-1]:g} m/s"
    where = "<= " if o.at_range_start else ""
    return f"{where}{o.speed:.4f} m/s ({o.kind}, {o.frequency:.3f} rad/s)"


def _fmt_speed(o: OnsetResult | None) -> str:
    if o is None:
        return "stable"
    return f"<= {o.speed:g} m/s" if o.at_range_start else f"{o.speed:.3f} m/s"


def _draw_pole_map(fig: Any, ax: Any, panel: PoleMap) -> None:
    from matplotlib.colors import LogNorm, Normalize

    vals = panel.values * panel.display_scale
    n = panel.poles.shape[1]
    colour = np.repeat(vals, n)
    norm = (
        LogNorm(vmin=float(vals.min()), vmax=float(vals.max()))
        if panel.log_colour
        else Normalize(vmin=float(vals.min()), vmax=float(vals.max()))
    )
    z = panel.poles.ravel()
    if panel.series_values is None:
        sc = ax.scatter(z.real, z.imag, c=colour, cmap="viridis", norm=norm, s=9, lw=0)
    else:
        markers = ("o", "s", "^", "D", "v", "P", "X")
        series = panel.series_values
        sc = None
        for k, value in enumerate(dict.fromkeys(series.tolist())):
            rows = series == value
            zz = panel.poles[rows].ravel()
            sc = ax.scatter(
                zz.real,
                zz.imag,
                c=np.repeat(vals[rows], n),
                cmap="viridis",
                norm=norm,
                s=10,
                lw=0,
                marker=markers[k % len(markers)],
                label=f"{panel.series} = {value:.4g} {panel.series_unit}",
            )
    for pole, text in panel.highlights:
        ax.scatter(
            [pole.real, pole.real],
            [pole.imag, -pole.imag],
            marker="*",
            s=140,
            facecolor="none",
            edgecolor="red",
            lw=1.2,
            label=text,
            zorder=5,
        )
    mark_imaginary_axis(ax)
    if panel.view_re_min is not None:
        hidden = int(np.sum(z.real < panel.view_re_min))
        right = max(0.0, float(z.real.max()))
        ax.set_xlim(panel.view_re_min, right + 0.05 * (right - panel.view_re_min))
        if hidden:
            ax.text(
                0.01,
                0.01,
                f"{hidden} fast real poles with Re s < {panel.view_re_min:.3g} 1/s off-scale "
                f"(v < {VIEW_MIN_SPEED:g} m/s); all in {panel.name}.csv",
                transform=ax.transAxes,
                fontsize="x-small",
                va="bottom",
            )
    cb = fig.colorbar(sc, ax=ax)
    cb.set_label(panel.label)
    ax.set_xlabel("Re s [1/s]")
    ax.set_ylabel("Im s [rad/s]")
    ax.set_title(panel.title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize="small")


def _column_share(A: FloatArray, poles: ComplexArray) -> FloatArray:
    """Participation of the column states (θ̇, θ) in each of ``poles`` of matrix ``A``.

    States 2 and 3 of the column systems are ``theta_dot`` and ``theta``.
    """
    w, f = participation_factors(A)
    share = f[2:, :].sum(axis=0)
    idx = [int(np.argmin(np.abs(w - z))) for z in poles]
    out: FloatArray = share[idx]
    return out


def _column_mode_real(A: FloatArray) -> bool:
    """Whether the two poles with the largest column participation are both real."""
    w, f = participation_factors(A)
    share = f[2:, :].sum(axis=0)
    top = np.argsort(-share, kind="stable")[:2]
    return bool(np.all(is_real_pole(w)[top]))


def _bisect(pred_low: Any, lo: float, hi: float, *, rtol: float = 1e-10) -> float:
    """Boundary between ``lo`` (``pred_low`` true) and ``hi`` (false), geometric bisection."""
    while hi - lo > rtol * hi:
        mid = math.sqrt(lo * hi) if lo > 0.0 else 0.5 * (lo + hi)
        if pred_low(mid):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _closed_form_cr(p: Parameters, v: float) -> float:
    """``C_R`` at which the fixed-control critical speed equals ``v`` [N/rad].

    ``v_crit² = C_F C_R l² / (m (a C_F − b C_R))`` solved for ``C_R``.
    """
    wheelbase = p.a + p.b
    return v * v * p.m * p.a * p.C_F / (p.C_F * wheelbase**2 + v * v * p.m * p.b)


def _critical_speed(p: Parameters) -> float | None:
    den = p.m * (p.a * p.C_F - p.b * p.C_R)
    if den <= 0.0:
        return None
    return math.sqrt(p.C_F * p.C_R * (p.a + p.b) ** 2 / den)


def _view_re_min(speeds: FloatArray, poles: ComplexArray) -> float | None:
    """Left plot edge that shows every pole of the speeds >= VIEW_MIN_SPEED."""
    rows = speeds >= VIEW_MIN_SPEED
    if not rows.any() or rows.all():
        return None
    left = float(poles[rows].real.min())
    return 1.1 * left if left < 0.0 else None


def _onset_highlight(o: OnsetResult | None, what: str) -> tuple[tuple[complex, str], ...]:
    if o is None or o.at_range_start:
        return ()
    return ((o.pole, f"{what} {o.speed:.2f} m/s"),)


# --------------------------------------------------------------------- the study
@dataclass
class _Collector:
    """Mutable accumulator of the panels, claims and notes while the study runs."""

    panels: dict[str, PoleMap] = field(default_factory=dict)
    claims: list[Claim] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def claim(self, id: str, statement: str, evidence: str, criterion: str, passed: bool) -> None:
        self.claims.append(Claim(id, statement, evidence, criterion, bool(passed)))


def _speed_panel(name: str, title: str, system: str, v: FloatArray, poles: ComplexArray) -> PoleMap:
    return PoleMap(
        name=name,
        title=title,
        system=system,
        swept="speed",
        unit="m/s",
        label="speed v [m/s]",
        values=v,
        poles=poles,
        view_re_min=_view_re_min(v, poles),
    )


def _study_a(P: Parameters, v: FloatArray, out: _Collector) -> OnsetResult | None:
    """Panel a: ``fws-column`` against speed; onset and the slowing-down of both pairs."""
    poles = track_poles(linearize_sweep("fws-column", v, P).poles())
    onset = onset_speed("fws-column", P, speeds=ONSET_SEARCH)
    out.panels["fig2a"] = replace(
        _speed_panel(
            "fig2a",
            f"Fig. 2a: front-steered, free hand wheel, v = {v[0]:g}–{v[-1]:g} m/s",
            "fws-column",
            v,
            poles,
        ),
        highlights=_onset_highlight(onset, "onset"),
    )
    out.claim(
        "2a.onset",
        "front-steered free control becomes unstable at about 25 m/s",
        f"onset: {_fmt_onset(onset)}",
        f"onset speed in [{ONSET_BAND[0]:g}, {ONSET_BAND[1]:g}] m/s",
        onset is not None
        and not onset.at_range_start
        and ONSET_BAND[0] <= onset.speed <= ONSET_BAND[1],
    )
    out.claim(
        "2a.kind",
        "the instability comes from a pole pair moving right (oscillatory)",
        "no onset" if onset is None else f"{onset.kind}, {onset.frequency:.3f} rad/s",
        "crossing pole is a complex pair",
        onset is not None and onset.kind == "oscillatory",
    )
    # "Both pole pairs are slowing down": the decay rate −Re of each upper-half-plane
    # locus falls with speed, over the speeds at which all four poles are complex.
    all_complex = ~is_real_pole(poles).any(axis=1)
    upper = [j for j in range(poles.shape[1]) if np.all(poles[all_complex, j].imag > 0.0)]
    ok = bool(all_complex.sum() >= 2 and len(upper) == 2)
    text = "fewer than two complex pairs on the sweep"
    if ok:
        parts = []
        for j in upper:
            re = poles[all_complex, j].real
            # 1e-12 1/s: rounding of the eigenvalues; a genuine rise is far larger.
            ok = ok and bool(np.all(np.diff(-re) <= 1e-12))
            parts.append(f"{-re[0]:.3f} → {-re[-1]:.3f}")
        vv = v[all_complex]
        text = f"decay rates −Re [1/s] over {vv[0]:g}–{vv[-1]:g} m/s: " + ", ".join(parts)
    out.claim(
        "2a.decay",
        "both pole pairs slow down as the speed increases",
        text,
        "−Re of each pair decreases monotonically while both pairs are complex",
        ok,
    )
    return onset


def _study_b(
    P: Parameters, v_panel: float, out: _Collector
) -> tuple[float | None, float | None, float]:
    """Panel b: decreasing ``C_R`` at ``v_panel``; free- and fixed-control thresholds."""
    cr0 = P.C_R
    grid = cr0 * np.linspace(CR_FRACTIONS[1], CR_FRACTIONS[0], N_PARAMETER_GRID)
    sweep = linearize_sweep(
        "fws-column", np.full(grid.size, v_panel), [P.replace(C_R=float(c)) for c in grid]
    )
    poles = track_poles(sweep.poles())
    panel = PoleMap(
        name="fig2b",
        title=f"Fig. 2b: decreasing rear cornering stiffness, fws-column at {v_panel:g} m/s",
        system="fws-column",
        swept="C_R",
        unit="N/rad",
        label="rear cornering stiffness C_R [kN/rad]",
        values=grid,
        poles=poles,
        display_scale=1e-3,
    )
    bounds = (cr0 * CR_FRACTIONS[0], cr0 * CR_FRACTIONS[1])

    def threshold(system: str) -> tuple[float | None, str]:
        # Lower end of the stable interval holding the nominal C_R, if it is a crossing.
        iv = parameter_stability_intervals(system, P, v_panel, "C_R", bounds, n_grid=201)
        if not iv or iv[-1][1] != bounds[1]:
            return None, "unstable at the nominal C_R"
        if iv[-1][0] == bounds[0]:
            return None, f"stable down to {bounds[0] / 1e3:.4g} kN/rad"
        return iv[-1][0], f"{iv[-1][0] / 1e3:.4f} kN/rad"

    cr_fixed, fixed_txt = threshold("bicycle")
    cr_free, free_txt = threshold("fws-column")
    cr_closed = _closed_form_cr(P, v_panel)
    out.claim(
        "2b.fixed",
        f"fixed control at {v_panel:g} m/s: a low C_R (oversteer) destabilises at the "
        "closed-form critical speed",
        f"bicycle C_R threshold {fixed_txt}; closed form {cr_closed / 1e3:.4f} kN/rad",
        # 1e-6: Brent's method stops at 1e-10 relative; eigenvalue rounding is ~1e-14.
        "relative difference <= 1e-6",
        cr_fixed is not None and abs(cr_fixed / cr_closed - 1.0) <= 1e-6,
    )
    out.claim(
        "2b.free",
        "free control: decreasing C_R makes the slow pair unstable because the vehicle "
        "becomes oversteering",
        f"free-control C_R threshold {free_txt}; closed form (v_crit = {v_panel:g} m/s) "
        f"{cr_closed / 1e3:.4f} kN/rad",
        f"|C_R,free / C_R,closed − 1| <= {CR_AGREEMENT:.0%}",
        cr_free is not None and abs(cr_free / cr_closed - 1.0) <= CR_AGREEMENT,
    )
    # The hand-wheel pair is the complex locus with the larger mean participation of the
    # column states; its damping ratio along the sweep, down to the free threshold.
    upper = [j for j in range(poles.shape[1]) if np.all(poles[:, j].imag > 0.0)]
    stop = grid.size if cr_free is None else int(np.searchsorted(-grid, -cr_free))
    if len(upper) != 2 or stop < 2:
        reason = "the sweep does not have two complex pairs throughout"
        out.claim("2b.zeta", "hand-wheel pair loses damping", reason, "—", False)
        out.claim("2b.slow", "the slower pair becomes unstable", reason, "—", False)
    else:
        shares = np.array([_column_share(sweep.A[k], poles[k, upper]) for k in range(stop)])
        hw = upper[int(np.argmax(shares.mean(axis=0)))]
        other = upper[1] if hw == upper[0] else upper[0]
        zeta = damping_ratio(poles[:stop, hw])
        out.claim(
            "2b.zeta",
            "the damping of the faster (hand-wheel) pole pair decreases as C_R decreases",
            f"hand-wheel pair ζ {zeta[0]:.3f} → {zeta[-1]:.3f} "
            f"(C_R {grid[0] / 1e3:.1f} → {grid[stop - 1] / 1e3:.1f} kN/rad)",
            "ζ of the pair with the larger column participation decreases monotonically",
            # 1e-12: rounding of the damping ratio; a genuine increase is far larger.
            bool(np.all(np.diff(zeta) <= 1e-12)),
        )
        if cr_free is None:
            out.claim(
                "2b.slow",
                "it is the slower pole pair that becomes unstable",
                free_txt,
                "an instability inside the swept range",
                False,
            )
        else:
            ev = np.linalg.eigvals(
                linearize_sweep("fws-column", [v_panel], P.replace(C_R=cr_free)).A[0]
            )
            up = ev[ev.imag >= 0.0]
            crossing = complex(up[np.argmax(up.real)])
            k = min(stop, grid.size - 1)
            is_other = abs(crossing - poles[k, other]) < abs(crossing - poles[k, hw])
            slower = abs(poles[k, other]) < abs(poles[k, hw])
            out.claim(
                "2b.slow",
                "it is the slower pole pair that becomes unstable",
                f"crossing pole {crossing.real:.1e}{crossing.imag:+.3f}j at C_R = "
                f"{cr_free / 1e3:.3f} kN/rad; hand-wheel pair "
                f"{poles[k, hw].real:.3f}{poles[k, hw].imag:+.3f}j",
                "the crossing pair is not the hand-wheel pair and has the smaller |s|",
                bool(is_other and slower),
            )
            panel = replace(
                panel,
                highlights=((crossing, f"unstable below C_R = {cr_free / 1e3:.2f} kN/rad"),),
            )
    out.panels["fig2b"] = panel
    out.notes.append(
        "Free-control front steering has det A = b t C_F C_R / (i_S i_ST J_S I_z) > 0 at "
        "every speed, so no real pole can cross the origin: the fixed-control oversteer "
        f"divergence (C_R < {cr_closed / 1e3:.1f} kN/rad at {v_panel:g} m/s) does not exist "
        "with a free hand wheel, whose front wheels trail like a caster"
        + ("" if cr_free is None else f"; the free-control threshold is C_R = {free_txt}")
        + "."
    )
    return cr_free, cr_fixed, cr_closed


def _study_c(P: Parameters, v_panel: float, out: _Collector) -> float | None:
    """Panel c: decreasing trail; the trail below which the hand-wheel mode is real."""
    t0 = P.t
    grid = t0 * np.geomspace(TRAIL_FRACTIONS[1], TRAIL_FRACTIONS[0], N_PARAMETER_GRID)
    sweep = linearize_sweep(
        "fws-column", np.full(grid.size, v_panel), [P.replace(t=float(x)) for x in grid]
    )
    panel = PoleMap(
        name="fig2c",
        title=f"Fig. 2c: decreasing pneumatic trail, fws-column at {v_panel:g} m/s",
        system="fws-column",
        swept="t",
        unit="m",
        label="pneumatic trail t [mm] (log scale)",
        values=grid,
        poles=track_poles(sweep.poles()),
        display_scale=1e3,
        log_colour=True,
    )

    def column_real(x: float) -> bool:
        return _column_mode_real(linearize_sweep("fws-column", [v_panel], P.replace(t=x)).A[0])

    # From the smallest trail upwards: the threshold is the first loss of the real mode.
    real_asc = np.array([_column_mode_real(A) for A in sweep.A])[::-1]
    t_asc = grid[::-1]
    thr: float | None = None
    if real_asc[0] and not real_asc.all():
        k = int(np.argmin(real_asc))
        thr = _bisect(column_real, float(t_asc[k - 1]), float(t_asc[k]))
        A = linearize_sweep("fws-column", [v_panel], P.replace(t=thr)).A[0]
        w, share = participation_factors(A)
        pole = complex(w[int(np.argmax(share[2:, :].sum(axis=0)))].real, 0.0)
        panel = replace(
            panel, highlights=((pole, f"hand-wheel mode real below t = {thr * 1e3:.3g} mm"),)
        )
    out.panels["fig2c"] = panel
    t_est = P.d_S**2 * P.i_S * P.i_ST / (4.0 * P.J_S * P.C_F)
    if thr is not None:
        value = (
            f"real below t = {thr * 1e3:.4f} mm ({thr / t0:.2e} × nominal); uncoupled "
            f"column estimate d_S² i_S i_ST / (4 J_S C_F) = {t_est * 1e3:.4f} mm"
        )
    elif real_asc.all():
        value = "hand-wheel mode already real at the nominal trail"
    else:
        value = f"hand-wheel mode complex down to t = {t_asc[0] * 1e3:.3g} mm"
    out.claim(
        "2c.real",
        "with reduced pneumatic trail the hand-wheel poles become overdamped (real) at "
        "unchanged viscous friction",
        value,
        "a trail threshold exists below the nominal trail",
        thr is not None and thr < t0,
    )
    stable_t = parameter_stability_intervals(
        "fws-column", P, v_panel, "t", (float(t_asc[0]), t0), n_grid=241, spacing="log"
    )
    for (_, lo), (hi, _) in itertools.pairwise(stable_t):
        out.notes.append(
            f"Panel c: at {v_panel:g} m/s the free-control front-steered machine is unstable "
            f"for trails between {lo * 1e3:.3f} mm and {hi * 1e3:.3f} mm: reducing the trail "
            "first destabilises the hand-wheel/yaw pair before it overdamps the column."
        )
    return thr


def _study_d(
    P: Parameters, v: FloatArray, out: _Collector
) -> tuple[tuple[DampingOnset, ...], tuple[tuple[float, float | None], ...]]:
    """Panel d: loci for several ``d_S``, onset against ``d_S``, smallest ``d_S`` per speed."""
    d0 = P.d_S
    qs = [P.replace(d_S=d0 * f) for f in LOCI_DAMPING_FACTORS]
    loci = np.concatenate([track_poles(linearize_sweep("fws-column", v, q).poles()) for q in qs])
    values = np.tile(v, len(qs))
    out.panels["fig2d"] = PoleMap(
        name="fig2d",
        title="Fig. 2d: column damping d_S and speed, fws-column",
        system="fws-column",
        swept="speed",
        unit="m/s",
        label="speed v [m/s]",
        values=values,
        poles=loci,
        view_re_min=_view_re_min(values, loci),
        series="d_S",
        series_unit="N m s/rad",
        series_values=np.repeat([q.d_S for q in qs], v.size).astype(float),
    )
    onsets = tuple(
        DampingOnset(
            f, d0 * f, onset_speed("fws-column", P.replace(d_S=d0 * f), speeds=ONSET_SEARCH)
        )
        for f in ONSET_TABLE_FACTORS
    )

    def onset_value(d: DampingOnset) -> float:
        if d.onset is None:
            return math.inf
        return -math.inf if d.onset.at_range_start else d.onset.speed

    rows = [next(d for d in onsets if d.factor == f) for f in CLAIM_DAMPING_FACTORS]
    out.claim(
        "2d.onset",
        "more viscous friction keeps the machine stable to a higher speed",
        "onset at d_S × " + ", ".join(f"{d.factor:g}: {_fmt_speed(d.onset)}" for d in rows),
        "onset speed strictly increases over d_S × "
        + ", ".join(f"{f:g}" for f in CLAIM_DAMPING_FACTORS),
        all(onset_value(b) > onset_value(a) for a, b in itertools.pairwise(rows)),
    )
    for d1, d2 in itertools.pairwise(onsets):
        if onset_value(d2) < onset_value(d1):
            out.notes.append(
                f"Panel d: the onset speed is not monotone in d_S: it falls from "
                f"{_fmt_speed(d1.onset)} at d_S × {d1.factor:g} to {_fmt_speed(d2.onset)} "
                f"at d_S × {d2.factor:g}."
            )
    minimum: list[tuple[float, float | None]] = []
    for s in MIN_DAMPING_SPEEDS:
        stable_d = parameter_stability_intervals(
            "fws-column", P, s, "d_S", DAMPING_RANGE, n_grid=241, spacing="log"
        )
        # The same search as minimum_column_damping, keeping every stable interval.
        d_min = stable_d[0][0] if stable_d else None
        if len(stable_d) > 1:
            out.notes.append(
                f"Panel d: at {s:g} m/s the stabilising column dampings are not one interval: "
                + ", ".join(f"[{lo:.4g}, {hi:.4g}]" for lo, hi in stable_d)
                + " N m s/rad."
            )
        minimum.append((s, d_min))
    dmin = [math.inf if d is None else d for _, d in minimum]
    out.claim(
        "2d.min",
        "a higher speed needs more viscous friction to keep the vehicle stable",
        "smallest stabilising d_S [N m s/rad] at "
        + ", ".join(f"{s:g}: {'none' if d is None else f'{d:.4g}'}" for s, d in minimum)
        + " m/s",
        "non-decreasing with speed, and larger at the top speed than at the lowest",
        all(b >= a for a, b in itertools.pairwise(dmin)) and dmin[-1] > dmin[0],
    )
    return onsets, tuple(minimum)


def _study_e(P: Parameters, v: FloatArray, convention: str, out: _Collector) -> None:
    """Panel e: ``rws-column`` against speed; the real right-half-plane pole."""
    poles = track_poles(linearize_sweep("rws-column", v, P, convention=convention).poles())
    out.panels["fig2e"] = _speed_panel(
        "fig2e",
        f"Fig. 2e: rear-steered, free hand wheel, v = {v[0]:g}–{v[-1]:g} m/s",
        "rws-column",
        v,
        poles,
    )
    parts = []
    ok = True
    det_dev = 0.0
    det_closed = -P.a * P.t * P.C_F * P.C_R / (P.i_S * P.i_ST * P.J_S * P.I_z)
    for conv in ("iso", "paper"):
        sw = linearize_sweep("rws-column", RWS_CHECK_SPEEDS, P, convention=conv)
        ev = np.linalg.eigvals(sw.A)
        real_rhp = is_real_pole(ev) & (ev.real > 0.0)
        count = real_rhp.sum(axis=1)
        smallest = np.where(real_rhp, ev.real, np.inf).min(axis=1)
        ok = ok and bool(np.all(count >= 1))
        parts.append(
            f"{conv}: {count.min()}–{count.max()} real RHP pole(s), smallest "
            f"{float(smallest.min()):.4f} 1/s"
        )
        det_dev = max(det_dev, float(np.max(np.abs(np.linalg.det(sw.A) / det_closed - 1.0))))
    out.claim(
        "2e.real",
        "the rear-steered machine is unstable: a real pole in the right half-plane",
        f"{RWS_CHECK_SPEEDS.size} speeds {RWS_CHECK_SPEEDS[0]:g}–{RWS_CHECK_SPEEDS[-1]:g} m/s; "
        + "; ".join(parts),
        "a real pole > 0 at every speed, both conventions",
        ok,
    )
    out.claim(
        "2e.det",
        "(derived here) det A = −a t C_F C_R / (i_S i_ST J_S I_z) < 0 at every speed, so an "
        "odd number of poles are real and positive",
        f"closed form {det_closed:.6g} 1/s^4; largest relative deviation {det_dev:.1e}",
        # 1e-9: LU determinants of these 4×4 matrices are accurate to ~1e-13 relative; 1e-9
        # leaves room for rounding without hiding a wrong term.
        "relative deviation <= 1e-9 at every speed, both conventions",
        det_dev <= 1e-9,
    )


def _study_clamped(P: Parameters, convention: str, out: _Collector) -> None:
    """§2.2: with the hand wheel clamped, fws and rws chassis poles equal the bicycle's."""
    dev = 0.0
    clamped = P.replace(d_S=CLAMP_DAMPING)
    for s in CLAMP_SPEEDS:
        bic = np.sort_complex(np.linalg.eigvals(linearize_sweep("bicycle", [s], P).A[0]))
        for system in ("fws-column", "rws-column"):
            A = linearize_sweep(system, [s], clamped, convention=convention).A[0]
            ev = np.linalg.eigvals(A)
            # Drop the two column poles: the fastest (−d_S/J_S) and the slowest (θ creep).
            chassis = np.sort_complex(ev[np.argsort(np.abs(ev))[1:3]])
            dev = max(dev, float(np.max(np.abs(chassis - bic)) / np.max(np.abs(bic))))
    out.claim(
        "2.2.fixed",
        "with the steering held, front and rear steering give the same poles",
        f"hand wheel clamped by d_S = {CLAMP_DAMPING:g} N m s/rad at "
        + ", ".join(f"{s:g}" for s in CLAMP_SPEEDS)
        + f" m/s: largest relative deviation of the chassis poles from the bicycle's {dev:.1e}",
        # The column perturbs the chassis poles by a relative amount of order
        # t C / (i_S i_ST d_S |s|) ≈ 1e-6 for the reference; 1e-4 allows 100 times that.
        "fws-column and rws-column chassis poles within 1e-4 (relative) of the bicycle's",
        dev <= 1e-4,
    )


def fig2_study(
    params: Parameters | None = None,
    *,
    speeds: ArrayLike | None = None,
    panel_speed: float = DEFAULT_PANEL_SPEED,
    convention: str = "iso",
) -> Fig2Result:
    """Compute Fig. 2a–e and check the paper's statements.

    Parameters
    ----------
    params
        Machine; the reference forage harvester when omitted. Its ``d_S`` must be > 0
        (panel d scales it).
    speeds
        Speed sweep of panels a, d and e [m/s], strictly increasing, at least 2 points;
        default 1–40 m/s in 0.25 m/s steps. The claims use their own fixed grids.
    panel_speed
        Fixed speed of panels b and c [m/s] (default 15 m/s).
    convention
        Rear-steering sign convention of panel e (``"iso"`` or ``"paper"``; claim 2e
        checks both).

    Returns
    -------
    Fig2Result
        Panels, thresholds and the claims table.

    Raises
    ------
    ParameterError
        Bad parameters, speeds or convention, or ``d_S = 0``.
    """
    if params is None:
        params = Parameters.reference()
    if not isinstance(params, Parameters):
        raise ParameterError(
            f"params has type {type(params).__name__}; expected a rwsteer Parameters instance"
        )
    P = params
    if P.d_S <= 0.0:
        raise ParameterError(
            f"parameter d_S = {P.d_S!r} N m s/rad: Fig. 2d scales the nominal column "
            "damping; allowed: d_S > 0"
        )
    check_convention(convention)
    v_panel = validate_speed(panel_speed, name="panel_speed")
    v = DEFAULT_SPEEDS if speeds is None else validate_speeds(speeds)
    if v.size < 2 or np.any(np.diff(v) <= 0.0):
        raise ParameterError(
            f"speeds: {v.size} value(s), not strictly increasing or too few; "
            "allowed: a strictly increasing grid of at least 2 speeds > 0 m/s"
        )
    out = _Collector()
    onset = _study_a(P, v, out)
    cr_free, cr_fixed, cr_closed = _study_b(P, v_panel, out)
    trail = _study_c(P, v_panel, out)
    damping_onsets, minimum_damping = _study_d(P, v, out)
    _study_e(P, v, convention, out)
    _study_clamped(P, convention, out)
    crit = _critical_speed(P)
    out.notes.append(
        "Handling of this machine: "
        + (
            "understeering (no fixed-control critical speed)."
            if crit is None
            else f"oversteering, fixed-control critical speed {crit:.3f} m/s."
        )
    )
    return Fig2Result(
        params=P,
        convention=convention,
        panel_speed=v_panel,
        panels={name: out.panels[name] for name in PANELS},
        onset=onset,
        damping_onsets=damping_onsets,
        minimum_damping=minimum_damping,
        cr_threshold_free=cr_free,
        cr_threshold_fixed=cr_fixed,
        cr_closed_form=cr_closed,
        trail_threshold=trail,
        _claims=tuple(out.claims),
        notes=tuple(out.notes),
    )
