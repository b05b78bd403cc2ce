"""Where does the linear single-track model stop being valid?

Kis & Jánosi (2011, §2.1) state that their linear single-track model "is valid below
0.4 g lateral acceleration, and below 5 degree lateral tire slip". This study checks
that statement on a machine by comparing steady states of the linear model
(:func:`rwsteer.models.nonlinear.linear_steady_state`) with those of the nonlinear
single-track model with magic-formula tyres and finite angles
(:mod:`rwsteer.models.nonlinear`) along steering sweeps of the front axle and of the rear
axle at a few speeds.

Two error measures are reported at each nonlinear steady state:

* **lateral-acceleration error** ``|a_y,lin − a_y| / |a_y|`` at the same steering angle:
  what the linear model gets wrong about the machine as a whole (tyre saturation, and
  the ``cos δ`` and ``atan`` geometry, which matters at low speed where tight turns need
  large steering angles). In a steady state the body-lateral axle forces are
  ``m a_y b / l`` and ``m a_y a / l`` in both models, so this is also the error of the
  axle forces at a given steering angle.
* **axle-force error** ``|C α − F(α)| / |F(α)|`` of the linear tyre at the slip angle of
  the nonlinear steady state (larger of the two axles): the tyre law alone, the same at
  every speed.

For each measure, speed and steered axle the study finds (by linear interpolation in the
steering angle) the steady state where the error first reaches 5 % and 10 % and reports
its lateral acceleration [g] and axle slip angles [deg]. The claims table compares these
with the paper's 0.4 g and 5°; a FAIL is a finding about the paper's statement on this
machine, not an error of the code.

:class:`ValidityResult` has the API shared by the reproduction studies
(:class:`~rwsteer.studies.claims.StudyResult`); :meth:`ValidityResult.summary_text` is
the plain-text report of ``summary.txt``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._io import save_figure, staged_output_dir, write_csv, write_json, write_text
from ..models import GRAVITY, ParameterError, Parameters, validate_speeds
from ..models.nonlinear import (
    SteadyStateError,
    friction_limit,
    linear_steady_state,
    steady_state_sweep,
    tyre_force,
)
from .claims import Claim, format_claims, write_claims

__all__ = [
    "CLAIM_AY_G",
    "CLAIM_SLIP_DEG",
    "DEFAULT_SPEEDS",
    "METRICS",
    "Threshold",
    "ValidityResult",
    "check_sweep_options",
    "validity_study",
]

FloatArray = NDArray[np.float64]

DEFAULT_SPEEDS: Final = (5.0, 11.0, 20.0)
"""Speeds [m/s]: manoeuvring, road transport (40 km/h), beyond road speed."""

DEFAULT_TOLERANCES: Final = (0.05, 0.10)
"""Relative errors whose first crossing is reported."""

CLAIM_AY_G: Final = 0.4
"""The paper's lateral-acceleration bound of validity [g]."""

CLAIM_SLIP_DEG: Final = 5.0
"""The paper's tyre-slip bound of validity [deg]."""

DEFAULT_MAX_STEER_DEG: Final = 45.0
"""Largest road-wheel steering angle swept [deg] (the machine's steering lock)."""

DEFAULT_STEPS: Final = 241
"""Steering angles per sweep."""

SWEEP_OVERSHOOT: Final = 1.5
"""Each sweep ends at this multiple of the linear steering angle for ``a_y = μ g``
(or at the steering lock), well into tyre saturation."""

METRICS: Final = ("a_y", "axle_force")
"""Error measures: lateral acceleration at equal steering; linear tyre at equal slip."""

AXLES: Final = ("front", "rear")


@dataclass(frozen=True)
class Threshold:
    """Steady state where an error measure first reaches a tolerance.

    Attributes
    ----------
    axle : str
        Steered axle, ``"front"`` or ``"rear"``.
    speed : float
        Forward speed [m/s].
    metric : str
        ``"a_y"`` or ``"axle_force"`` (see the module docstring).
    tolerance : float
        Relative error (0.05 for 5 %).
    reached : bool
        Whether the error reached the tolerance within the sweep; the other fields are
        NaN if not.
    delta_deg, a_y_g, alpha_F_deg, alpha_R_deg : float
        Steering angle [deg], nonlinear lateral acceleration [g] and axle slip angles
        [deg] there.
    """

    axle: str
    speed: float
    metric: str
    tolerance: float
    reached: bool
    delta_deg: float
    a_y_g: float
    alpha_F_deg: float
    alpha_R_deg: float

    @property
    def slip_deg(self) -> float:
        """Larger axle slip angle magnitude [deg]."""
        return max(abs(self.alpha_F_deg), abs(self.alpha_R_deg))


@dataclass(frozen=True, eq=False)
class ValidityResult:
    """Steady states of the linear and nonlinear single-track models along steer sweeps.

    Arrays have shape ``(A, S, N)``: steered axle (:attr:`axles`), speed
    (:attr:`speeds`), steering angle. Entries beyond the end of the nonlinear
    steady-state branch (tyre saturation) are NaN.

    Attributes
    ----------
    params : Parameters
        The machine.
    speeds : numpy.ndarray
        Speeds [m/s], shape ``(S,)``.
    axles : tuple of str
        Steered axles.
    tolerances : tuple of float
        Relative errors whose first crossing is reported.
    delta : numpy.ndarray
        Steering angle of the steered axle [rad] (signed: a left turn, ``a_y > 0``).
    a_y, a_y_lin : numpy.ndarray
        Lateral acceleration of the nonlinear and the linear model [m/s²].
    alpha_F, alpha_R, alpha_F_lin, alpha_R_lin : numpy.ndarray
        Axle slip angles [rad], nonlinear and linear.
    beta, r : numpy.ndarray
        Nonlinear sideslip angle [rad] and yaw rate [rad/s].
    F_F, F_R : numpy.ndarray
        Nonlinear axle forces [N] (magic formula).
    ay_error : numpy.ndarray
        ``|a_y,lin − a_y| / |a_y|``.
    force_error_F, force_error_R : numpy.ndarray
        ``|C α − F(α)| / |F(α)|`` of each axle at the nonlinear slip.
    branch_end : dict
        ``(axle, speed) -> message`` where the nonlinear branch ended inside the sweep.
    thresholds : tuple of Threshold
        First crossings for every axle, speed, metric and tolerance.
    """

    params: Parameters
    speeds: FloatArray
    axles: tuple[str, ...]
    tolerances: tuple[float, ...]
    delta: FloatArray
    a_y: FloatArray
    a_y_lin: FloatArray
    alpha_F: FloatArray
    alpha_R: FloatArray
    alpha_F_lin: FloatArray
    alpha_R_lin: FloatArray
    beta: FloatArray
    r: FloatArray
    F_F: FloatArray
    F_R: FloatArray
    branch_end: dict[tuple[str, float], str] = field(default_factory=dict)
    claim_ay_g: float = CLAIM_AY_G
    claim_slip_deg: float = CLAIM_SLIP_DEG
    thresholds: tuple[Threshold, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "thresholds", tuple(self._thresholds()))

    # ------------------------------------------------------------ derived arrays
    @property
    def ay_error(self) -> FloatArray:
        """Relative lateral-acceleration error of the linear model, shape ``(A, S, N)``."""
        with np.errstate(invalid="ignore", divide="ignore"):
            out: FloatArray = np.abs(self.a_y_lin - self.a_y) / np.abs(self.a_y)
        return out

    @property
    def force_error_F(self) -> FloatArray:
        """Relative error of the linear front tyre at the nonlinear front slip."""
        with np.errstate(invalid="ignore", divide="ignore"):
            out: FloatArray = np.abs(self.params.C_F * self.alpha_F - self.F_F) / np.abs(self.F_F)
        return out

    @property
    def force_error_R(self) -> FloatArray:
        """Relative error of the linear rear tyre at the nonlinear rear slip."""
        with np.errstate(invalid="ignore", divide="ignore"):
            out: FloatArray = np.abs(self.params.C_R * self.alpha_R - self.F_R) / np.abs(self.F_R)
        return out

    @property
    def force_error(self) -> FloatArray:
        """Larger of the two axles' linear-tyre errors, shape ``(A, S, N)``."""
        out: FloatArray = np.fmax(self.force_error_F, self.force_error_R)
        return out

    @property
    def slip_deg(self) -> FloatArray:
        """Larger axle slip magnitude of the nonlinear steady state [deg]."""
        out: FloatArray = np.degrees(np.fmax(np.abs(self.alpha_F), np.abs(self.alpha_R)))
        return out

    def error(self, metric: str) -> FloatArray:
        """Error array of ``metric`` (one of :data:`METRICS`)."""
        if metric == "a_y":
            return self.ay_error
        if metric == "axle_force":
            return self.force_error
        raise ParameterError(f"metric = {metric!r} is unknown; allowed: {', '.join(METRICS)}")

    # ------------------------------------------------------------ thresholds
    def _point(self, i: int, j: int, k0: int, k1: int, s: float) -> dict[str, float]:
        """Quantities interpolated between sweep points ``k0`` and ``k1`` at fraction s."""

        def lerp(arr: FloatArray) -> float:
            return float((1.0 - s) * arr[i, j, k0] + s * arr[i, j, k1])

        return {
            "delta_deg": math.degrees(lerp(self.delta)),
            "a_y_g": lerp(self.a_y) / GRAVITY,
            "alpha_F_deg": math.degrees(lerp(self.alpha_F)),
            "alpha_R_deg": math.degrees(lerp(self.alpha_R)),
        }

    def _crossing(self, values: FloatArray, level: float) -> tuple[int, int, float] | None:
        """First grid interval where ``values`` (finite prefix) reaches ``level``."""
        n = int(np.argmax(~np.isfinite(values))) if not np.all(np.isfinite(values)) else None
        v = values[:n]
        above = np.nonzero(v >= level)[0]
        if above.size == 0:
            return None
        k = int(above[0])
        if k == 0:
            return 0, 0, 0.0
        lo, hi = float(v[k - 1]), float(v[k])
        return k - 1, k, (level - lo) / (hi - lo)

    def _thresholds(self) -> list[Threshold]:
        out: list[Threshold] = []
        for i, axle in enumerate(self.axles):
            for j, v in enumerate(self.speeds):
                for metric in METRICS:
                    err = self.error(metric)[i, j]
                    for tol in self.tolerances:
                        hit = self._crossing(err, tol)
                        if hit is None:
                            out.append(
                                Threshold(axle, float(v), metric, tol, False, *([math.nan] * 4))
                            )
                            continue
                        pt = self._point(i, j, *hit)
                        out.append(Threshold(axle, float(v), metric, tol, True, **pt))
        return out

    def threshold(self, axle: str, speed: float, metric: str, tolerance: float) -> Threshold:
        """The :class:`Threshold` of one case."""
        for t in self.thresholds:
            if (
                (t.axle, t.metric) == (axle, metric)
                and math.isclose(t.speed, speed)
                and (math.isclose(t.tolerance, tolerance))
            ):
                return t
        raise ParameterError(
            f"no threshold for axle={axle!r}, speed={speed!r}, metric={metric!r}, "
            f"tolerance={tolerance!r}"
        )

    def region_max_error(self, metric: str) -> tuple[float, str, float]:
        """Largest error inside the claimed region ``a_y < 0.4 g`` and slip ``< 5°``.

        The region along each sweep runs from straight running to the first point where
        either bound is reached (interpolated); the error there is included.

        Returns
        -------
        tuple
            ``(error, axle, speed)`` of the worst case.
        """
        err = self.error(metric)
        best = (-math.inf, "", math.nan)
        ay_g = self.a_y / GRAVITY
        slip = self.slip_deg
        for i, axle in enumerate(self.axles):
            for j, v in enumerate(self.speeds):
                ends = [
                    c
                    for c in (
                        self._crossing(ay_g[i, j], self.claim_ay_g),
                        self._crossing(slip[i, j], self.claim_slip_deg),
                    )
                    if c is not None
                ]
                finite = np.isfinite(err[i, j])
                if ends:
                    k0, k1, s = min(ends, key=lambda c: c[0] + c[2])
                    inside = err[i, j, : k0 + 1][finite[: k0 + 1]]
                    edge = (1.0 - s) * err[i, j, k0] + s * err[i, j, k1]
                    worst = float(max(np.max(inside, initial=0.0), edge))
                else:
                    worst = float(np.max(err[i, j][finite], initial=0.0))
                if worst > best[0]:
                    best = (worst, axle, float(v))
        return best

    # ------------------------------------------------------------ claims
    def claims(self) -> tuple[Claim, ...]:
        """The paper's validity statement checked on this machine (see module docstring).

        Three claims per tolerance and error measure: the largest error inside the
        claimed region (``.region``), and the lateral acceleration (``.ay``) and the slip
        (``.slip``) where the error first reaches the tolerance.
        """
        out: list[Claim] = []
        g_lim, s_lim = self.claim_ay_g, self.claim_slip_deg
        region = f"a_y < {g_lim:g} g and slip < {s_lim:g} deg"
        names = {"a_y": "lateral-acceleration", "axle_force": "axle-force (tyre law)"}
        for n, tol in enumerate(self.tolerances, start=1):
            pct = f"{100 * tol:g} %"
            for metric in METRICS:
                tag = "ay" if metric == "a_y" else "force"
                worst, axle, v = self.region_max_error(metric)
                out.append(
                    Claim(
                        f"V{n}.{tag}.region",
                        f"linear model's {names[metric]} error < {pct} wherever {region}",
                        f"max error in that region {100 * worst:.3g} % ({axle} steered, {v:g} m/s)",
                        f"max error < {pct}",
                        worst < tol,
                    )
                )
                cases = [
                    t
                    for t in self.thresholds
                    if t.metric == metric and math.isclose(t.tolerance, tol)
                ]
                reached = [t for t in cases if t.reached]
                if reached:
                    lo_ay = min(reached, key=lambda t: t.a_y_g)
                    lo_slip = min(reached, key=lambda t: t.slip_deg)
                    ay_txt = (
                        f"reached first at {lo_ay.a_y_g:.3g} g ({lo_ay.axle} steered, "
                        f"{lo_ay.speed:g} m/s); "
                        + ", ".join(
                            f"{t.axle} {t.speed:g} m/s {t.a_y_g:.3g} g"
                            if t.reached
                            else f"{t.axle} {t.speed:g} m/s not reached"
                            for t in cases
                        )
                    )
                    slip_txt = (
                        f"reached first at {lo_slip.slip_deg:.3g} deg ({lo_slip.axle} "
                        f"steered, {lo_slip.speed:g} m/s); "
                        + ", ".join(
                            f"{t.axle} {t.speed:g} m/s {t.slip_deg:.3g} deg"
                            if t.reached
                            else f"{t.axle} {t.speed:g} m/s not reached"
                            for t in cases
                        )
                    )
                    ay_ok = lo_ay.a_y_g >= g_lim
                    slip_ok = lo_slip.slip_deg >= s_lim
                else:
                    ay_txt = slip_txt = "not reached within the sweeps"
                    ay_ok = slip_ok = True
                out.append(
                    Claim(
                        f"V{n}.{tag}.ay",
                        f"{names[metric]} error reaches {pct} only above {g_lim:g} g",
                        ay_txt,
                        f"a_y at {pct} error >= {g_lim:g} g",
                        ay_ok,
                    )
                )
                out.append(
                    Claim(
                        f"V{n}.{tag}.slip",
                        f"{names[metric]} error reaches {pct} only above {s_lim:g} deg slip",
                        slip_txt,
                        f"slip at {pct} error >= {s_lim:g} deg",
                        slip_ok,
                    )
                )
        return tuple(out)

    @property
    def passed(self) -> bool:
        """Whether every claim passes."""
        return all(c.passed for c in self.claims())

    def claims_table(self) -> str:
        """The claims as an aligned plain-text table (:func:`format_claims`)."""
        return format_claims(self.claims())

    def tyre_error_at(self, slip_deg: float) -> tuple[float, float]:
        """Linear-tyre force error ``|C α − F| / |F|`` of (front, rear) at a slip [deg]."""
        a = math.radians(slip_deg)
        fF = float(tyre_force(self.params, a, "front"))
        fR = float(tyre_force(self.params, a, "rear"))
        return abs(self.params.C_F * a - fF) / abs(fF), abs(self.params.C_R * a - fR) / abs(fR)

    def summary(self) -> list[dict[str, Any]]:
        """One row per threshold case (the numbers of ``thresholds.csv``), JSON-ready.

        Returns
        -------
        list of dict
            One row per :class:`Threshold` in :attr:`thresholds` order: ``axle``,
            ``speed`` [m/s], ``metric``, ``tolerance`` (relative, 0.05 for 5 %),
            ``reached`` (bool), and where the error first reaches the tolerance
            ``delta_deg``, ``a_y_g`` [g], ``alpha_F_deg``, ``alpha_R_deg`` and
            ``slip_deg`` [deg] (``None`` when it is not reached within the sweep).
        """

        def num(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return [
            {
                "axle": t.axle,
                "speed": t.speed,
                "metric": t.metric,
                "tolerance": t.tolerance,
                "reached": t.reached,
                "delta_deg": num(t.delta_deg),
                "a_y_g": num(t.a_y_g),
                "alpha_F_deg": num(t.alpha_F_deg),
                "alpha_R_deg": num(t.alpha_R_deg),
                "slip_deg": num(t.slip_deg),
            }
            for t in self.thresholds
        ]

    def summary_text(self) -> str:
        """Plain-text summary (``summary.txt``): thresholds per case and the tyre-only errors."""
        lines = [
            "First crossing of the linear model's error (nonlinear steady state there):",
            f"{'axle':6} {'v [m/s]':>7} {'metric':>10} {'tol':>5} {'delta [deg]':>11} "
            f"{'a_y [g]':>8} {'alpha_F [deg]':>13} {'alpha_R [deg]':>13}",
        ]
        for t in self.thresholds:
            if t.reached:
                nums = (
                    f"{t.delta_deg:11.3f} {t.a_y_g:8.3f} {t.alpha_F_deg:13.3f} "
                    f"{t.alpha_R_deg:13.3f}"
                )
            else:
                nums = f"{'not reached':>11}"
            lines.append(f"{t.axle:6} {t.speed:7g} {t.metric:>10} {100 * t.tolerance:4g}% {nums}")
        eF, eR = self.tyre_error_at(self.claim_slip_deg)
        lines.append(
            f"Linear tyre error at {self.claim_slip_deg:g} deg slip: front {100 * eF:.3g} %, "
            f"rear {100 * eR:.3g} % (mu = {self.params.mu:g}, C_mf = {self.params.C_mf:g}, "
            f"E_mf = {self.params.E_mf:g})"
        )
        for (axle, v), msg in self.branch_end.items():
            lines.append(f"note: {axle} steered at {v:g} m/s: {msg}")
        return "\n".join(lines)

    # ------------------------------------------------------------ output
    def csv_rows(self) -> list[list[str]]:
        """Rows of ``steady_states.csv`` (finite points only)."""
        rows: list[list[str]] = []
        eF, eR, eay = self.force_error_F, self.force_error_R, self.ay_error
        for i, axle in enumerate(self.axles):
            for j, v in enumerate(self.speeds):
                for k in range(self.delta.shape[2]):
                    if not np.isfinite(self.a_y[i, j, k]):
                        continue
                    rows.append(
                        [
                            axle,
                            _num(v),
                            _num(math.degrees(self.delta[i, j, k])),
                            _num(self.a_y[i, j, k] / GRAVITY),
                            _num(self.a_y_lin[i, j, k] / GRAVITY),
                            _num(math.degrees(self.alpha_F[i, j, k])),
                            _num(math.degrees(self.alpha_R[i, j, k])),
                            _num(math.degrees(self.alpha_F_lin[i, j, k])),
                            _num(math.degrees(self.alpha_R_lin[i, j, k])),
                            _num(math.degrees(self.beta[i, j, k])),
                            _num(self.r[i, j, k]),
                            _num(self.F_F[i, j, k]),
                            _num(self.F_R[i, j, k]),
                            _num(100 * eay[i, j, k]),
                            _num(100 * eF[i, j, k]),
                            _num(100 * eR[i, j, k]),
                        ]
                    )
        return rows

    def write(self, out_dir: str | Path, *, force: bool = False) -> list[Path]:
        """Write the figures (PNG, SVG), CSV tables, parameters and the claims.

        Files: ``validity.png/.svg`` (steady states and errors), ``tyre.png/.svg`` (tyre
        curves), ``steady_states.csv``, ``thresholds.csv``, ``parameters.json``,
        ``summary.txt``, ``claims.csv``, ``claims.md``.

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
            written = [
                write_csv(out / "steady_states.csv", STEADY_STATE_COLUMNS, self.csv_rows()),
                write_csv(
                    out / "thresholds.csv",
                    THRESHOLD_COLUMNS,
                    [
                        [
                            t.axle,
                            _num(t.speed),
                            t.metric,
                            _num(100 * t.tolerance),
                            "yes" if t.reached else "no",
                            _num(t.delta_deg),
                            _num(t.a_y_g),
                            _num(t.alpha_F_deg),
                            _num(t.alpha_R_deg),
                            _num(t.slip_deg),
                        ]
                        for t in self.thresholds
                    ],
                ),
                write_json(
                    out / "parameters.json",
                    {
                        "parameters": self.params.as_dict(),
                        "speeds": [float(v) for v in self.speeds],
                        "axles": list(self.axles),
                        "tolerances": list(self.tolerances),
                        "claim": {"a_y_g": self.claim_ay_g, "slip_deg": self.claim_slip_deg},
                    },
                ),
                write_text(out / "summary.txt", self.summary_text() + "\n"),
            ]
            written += save_figure(self.plot(), out / "validity")
            written += save_figure(self.plot_tyres(), out / "tyre")
            written += write_claims(out, self.claims())
        # the files were written into the staging folder, now moved into place
        return [Path(out_dir) / p.name for p in written]

    # ------------------------------------------------------------ figures
    def plot(self) -> Any:
        """Figure: a_y against steering, and both errors against a_y and against slip."""
        from .plotting import figure

        fig, axes = figure(len(self.axles), 3, size=(15.0, 4.6 * len(self.axles)))
        colours = [f"C{j}" for j in range(len(self.speeds))]
        ay_g = self.a_y / GRAVITY
        ay_lin_g = self.a_y_lin / GRAVITY
        slip = self.slip_deg
        e_ay, e_f = 100 * self.ay_error, 100 * self.force_error
        tol_pct = [100 * t for t in self.tolerances]
        ymax = 3.0 * max(tol_pct)
        for i, axle in enumerate(self.axles):
            ax_d, ax_a, ax_s = axes[i]
            sym = "δ_F" if axle == "front" else "δ_R"
            for j, v in enumerate(self.speeds):
                c = colours[j]
                d = np.degrees(np.abs(self.delta[i, j]))
                ax_d.plot(d, ay_g[i, j], color=c, label=f"{v:g} m/s nonlinear")
                ax_d.plot(d, ay_lin_g[i, j], color=c, linestyle="--", label=f"{v:g} m/s linear")
                ax_a.plot(ay_g[i, j], e_ay[i, j], color=c, label=f"{v:g} m/s: a_y error")
                ax_a.plot(ay_g[i, j], e_f[i, j], color=c, linestyle=":", label=f"{v:g} m/s: tyre")
                ax_s.plot(slip[i, j], e_ay[i, j], color=c, label=f"{v:g} m/s: a_y error")
                ax_s.plot(slip[i, j], e_f[i, j], color=c, linestyle=":", label=f"{v:g} m/s: tyre")
            ax_d.axhline(
                self.claim_ay_g, color="k", linewidth=1.0, linestyle="-.", label="paper: 0.4 g"
            )
            ax_d.axhline(
                self.params.mu, color="0.5", linewidth=0.8, linestyle=":", label="μ (friction)"
            )
            ax_d.set_xlabel(f"steering angle |{sym}| [deg]")
            ax_d.set_ylabel("steady-state lateral acceleration a_y [g]")
            ax_d.set_ylim(0.0, 1.1 * max(self.params.mu, self.claim_ay_g))
            ax_d.set_title(f"{axle}-steered: a_y against steering angle")
            for ax, x_claim, xlab, lab in (
                (ax_a, self.claim_ay_g, "nonlinear lateral acceleration a_y [g]", "0.4 g"),
                (ax_s, self.claim_slip_deg, "larger axle slip angle |α| [deg]", "5°"),
            ):
                for t in tol_pct:
                    ax.axhline(t, color="0.4", linewidth=0.8, linestyle="--")
                    ax.annotate(
                        f"{t:g} %",
                        (1.0, t),
                        xycoords=("axes fraction", "data"),
                        ha="right",
                        va="bottom",
                        fontsize=8,
                        color="0.3",
                    )
                ax.axvline(x_claim, color="k", linewidth=1.0, linestyle="-.", label=f"paper: {lab}")
                ax.set_ylim(0.0, ymax)
                ax.set_xlabel(xlab)
                ax.set_ylabel("relative error of the linear model [%]")
            ax_a.set_xlim(0.0, 1.05 * self.params.mu)
            ax_s.set_xlim(0.0, 4.0 * self.claim_slip_deg)
            ax_a.set_title(f"{axle}-steered: error against a_y")
            ax_s.set_title(f"{axle}-steered: error against slip")
            for ax in (ax_d, ax_a, ax_s):
                ax.grid(True, linewidth=0.3)
                ax.legend(fontsize=7, loc="upper left")
        fig.suptitle(
            "Linear vs nonlinear single-track model (solid: a_y error at equal steering; "
            "dotted: linear tyre at equal slip)",
            fontsize=10,
        )
        return fig

    def plot_tyres(self) -> Any:
        """Figure: magic-formula and linear axle forces, and the linear tyre's error."""
        from .plotting import figure

        fig, axes = figure(1, 2, size=(11.0, 4.4))
        ax_f, ax_e = axes[0]
        alpha_deg = np.linspace(0.0, 30.0, 601)
        alpha = np.radians(alpha_deg)
        loads = (
            self.params.m * GRAVITY * self.params.b / self.params.l,
            self.params.m * GRAVITY * self.params.a / self.params.l,
        )
        for axle, Ca, Fz, c in (
            ("front", self.params.C_F, loads[0], "C0"),
            ("rear", self.params.C_R, loads[1], "C1"),
        ):
            F = tyre_force(self.params, alpha, axle)
            ax_f.plot(alpha_deg, F / Fz, color=c, label=f"{axle}: magic formula")
            ax_f.plot(alpha_deg, Ca * alpha / Fz, color=c, linestyle="--", label=f"{axle}: C α")
            with np.errstate(invalid="ignore", divide="ignore"):
                err = 100 * np.abs(Ca * alpha - F) / np.abs(F)
            ax_e.plot(alpha_deg, err, color=c, label=axle)
        ax_f.axhline(self.params.mu, color="0.5", linestyle=":", linewidth=0.8, label="μ")
        ax_f.set_ylim(0.0, 1.3 * self.params.mu)
        ax_f.set_ylabel("axle force / axle load F / F_z [1]")
        ax_f.set_title("axle lateral force")
        for t in self.tolerances:
            ax_e.axhline(100 * t, color="0.4", linewidth=0.8, linestyle="--")
        ax_e.set_ylim(0.0, 300 * max(self.tolerances))
        ax_e.set_ylabel("linear tyre error |C α − F| / |F| [%]")
        ax_e.set_title("error of the linear tyre")
        for ax in (ax_f, ax_e):
            ax.axvline(
                self.claim_slip_deg, color="k", linestyle="-.", linewidth=1.0, label="paper: 5°"
            )
            ax.set_xlabel("slip angle α [deg]")
            ax.grid(True, linewidth=0.3)
            ax.legend(fontsize=8, loc="upper left")
        return fig


STEADY_STATE_COLUMNS: Final = (
    "steered_axle",
    "speed_mps",
    "delta_deg",
    "a_y_g",
    "a_y_lin_g",
    "alpha_F_deg",
    "alpha_R_deg",
    "alpha_F_lin_deg",
    "alpha_R_lin_deg",
    "beta_deg",
    "r_radps",
    "F_F_N",
    "F_R_N",
    "a_y_error_pct",
    "force_error_F_pct",
    "force_error_R_pct",
)
"""Columns of ``steady_states.csv`` (nonlinear model unless marked ``lin``)."""

THRESHOLD_COLUMNS: Final = (
    "steered_axle",
    "speed_mps",
    "metric",
    "tolerance_pct",
    "reached",
    "delta_deg",
    "a_y_g",
    "alpha_F_deg",
    "alpha_R_deg",
    "slip_deg",
)
"""Columns of ``thresholds.csv``."""


def _num(x: float | np.floating[Any]) -> str:
    """Number as text with 12 significant digits (``nan`` for missing)."""
    return f"{float(x):.12g}"


def check_sweep_options(max_steer_deg: object, steps: object) -> int:
    """Validate the steering lock [deg] and the sweep length; returns ``steps``.

    Raises
    ------
    ParameterError
        ``max_steer_deg`` not in (0, 85] deg, or ``steps`` not an integer >= 5.
    """
    ok = isinstance(max_steer_deg, int | float) and not isinstance(max_steer_deg, bool)
    if not (ok and 0.0 < float(max_steer_deg) <= 85.0):  # type: ignore[arg-type]
        raise ParameterError(f"max_steer_deg = {max_steer_deg!r}; allowed: in (0, 85] deg")
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 5:
        raise ParameterError(f"steps = {steps!r}; allowed: an integer >= 5")
    return int(steps)


def validity_study(
    params: Parameters | None = None,
    speeds: ArrayLike = DEFAULT_SPEEDS,
    *,
    axles: Sequence[str] = AXLES,
    tolerances: Sequence[float] = DEFAULT_TOLERANCES,
    max_steer_deg: float = DEFAULT_MAX_STEER_DEG,
    steps: int = DEFAULT_STEPS,
) -> ValidityResult:
    """Compare linear and nonlinear steady states along steering sweeps.

    Parameters
    ----------
    params
        The machine; the built-in reference when omitted.
    speeds
        Forward speeds [m/s], shape ``(S,)``, each finite and > 0.
    axles
        Steered axles to sweep, from ``("front", "rear")``.
    tolerances
        Relative errors in (0, 1) whose first crossing is reported.
    max_steer_deg
        Steering lock [deg] in (0, 85]: no sweep goes beyond it.
    steps
        Steering angles per sweep (>= 5), uniformly from ``δ_max/steps`` to ``δ_max``,
        where ``δ_max`` is the lock or 1.5 times the linear model's steering angle for
        ``a_y = μ g``, whichever is smaller.

    Returns
    -------
    ValidityResult

    Raises
    ------
    ParameterError
        Invalid input, or a speed at which the linear model has no steady state (the
        critical speed of an oversteering machine).
    """
    P = Parameters.reference() if params is None else params
    if not isinstance(P, Parameters):
        raise ParameterError(
            f"params has type {type(P).__name__}; expected a rwsteer Parameters instance"
        )
    v = validate_speeds(speeds)
    ax = tuple(axles)
    if not ax or any(a not in AXLES for a in ax) or len(set(ax)) != len(ax):
        raise ParameterError(f"axles = {axles!r}; allowed: distinct entries of front, rear")
    tols = tuple(float(t) for t in tolerances)
    if not tols or any(not (0.0 < t < 1.0) for t in tols):
        raise ParameterError(f"tolerances = {tolerances!r}; allowed: values in (0, 1)")
    n = check_sweep_options(max_steer_deg, steps)
    shape = (len(ax), v.size, n)
    arrays = {
        k: np.full(shape, np.nan)
        for k in (
            "delta",
            "a_y",
            "a_y_lin",
            "alpha_F",
            "alpha_R",
            "alpha_F_lin",
            "alpha_R_lin",
            "beta",
            "r",
            "F_F",
            "F_R",
        )
    }
    ends: dict[tuple[str, float], str] = {}
    limit = friction_limit(P)
    for i, axle in enumerate(ax):
        key = "delta_F" if axle == "front" else "delta_R"
        for j, speed in enumerate(v):
            try:
                unit = linear_steady_state(P, float(speed), **{key: 1.0})  # per rad
            except SteadyStateError as exc:
                raise ParameterError(f"speed {speed:g} m/s: {exc}") from None
            sign = 1.0 if unit.a_y > 0 else -1.0  # steer towards a left turn, a_y > 0
            d_max = min(math.radians(max_steer_deg), SWEEP_OVERSHOOT * limit / abs(unit.a_y))
            deltas = sign * d_max * np.arange(1, n + 1) / n
            states, end = steady_state_sweep(P, float(speed), deltas, axle)
            if end is not None:
                ends[(axle, float(speed))] = str(end)
            arrays["delta"][i, j] = deltas
            arrays["a_y_lin"][i, j] = unit.a_y * deltas
            arrays["alpha_F_lin"][i, j] = unit.alpha_F * deltas
            arrays["alpha_R_lin"][i, j] = unit.alpha_R * deltas
            for k, ss in enumerate(states):
                arrays["a_y"][i, j, k] = ss.a_y
                arrays["alpha_F"][i, j, k] = ss.alpha_F
                arrays["alpha_R"][i, j, k] = ss.alpha_R
                arrays["beta"][i, j, k] = ss.beta
                arrays["r"][i, j, k] = ss.r
                arrays["F_F"][i, j, k] = ss.F_F
                arrays["F_R"][i, j, k] = ss.F_R
    return ValidityResult(
        params=P,
        speeds=v,
        axles=ax,
        tolerances=tols,
        delta=arrays["delta"],
        a_y=arrays["a_y"],
        a_y_lin=arrays["a_y_lin"],
        alpha_F=arrays["alpha_F"],
        alpha_R=arrays["alpha_R"],
        alpha_F_lin=arrays["alpha_F_lin"],
        alpha_R_lin=arrays["alpha_R_lin"],
        beta=arrays["beta"],
        r=arrays["r"],
        F_F=arrays["F_F"],
        F_R=arrays["F_R"],
        branch_end=ends,
    )
