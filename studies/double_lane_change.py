"""The double lane change on the nonlinear machine, closed by a preview driver model.

The path
--------
The centre line follows the section structure of the passenger-car double lane change
of ISO 3888-1 — entry lane, lane change, side lane, lane change back, exit lane, with
section lengths 15, 30, 25, 25 and 15 m and a lateral offset of 3.5 m (one road lane) —
joined by raised-cosine transitions ``y = (Y/2)(1 − cos(π s/L))``. ISO 3888-1 is a car
test at 80 km/h; a 16 t harvester at its road speed cannot follow those transitions, so
the path is **sized for the machine**: up to the speed at which the steeper transition
(25 m) asks a nominal ``π² Y v² / (2 L²)`` = :data:`NOMINAL_PEAK` (0.2 g) of the centre
line the lengths are the standard's, and above it every length grows in proportion to
the speed, keeping that nominal peak (the heavy-vehicle lane changes, ISO 14791, are
likewise driven at lateral accelerations of about 0.15–0.25 g). The lane widths of the
standard (``1.1 W + 0.25``, ``1.2 W + 0.25``, ``1.3 W + 0.25`` m for a machine of width
``W``) are not used: the metric is the error to the centre line.

The driver
----------
MacAdam's optimal preview control (C. C. MacAdam, "Application of an optimal preview
control for simulation of closed-loop automobile driving", IEEE Trans. SMC-11(6),
1981, pp. 393–399) with uniform weighting over the preview window: the driver holds an
internal linear model of the machine — the linear single-track chassis of
:mod:`rwsteer.models` steered by the hand-wheel angle (``δ = θ/i_S`` front,
``δ_R = ∓θ/i_S`` rear; through the rear servo when the machine has one), with the
lateral kinematics ``Ẏ = v (ψ + β)``, ``ψ̇ = r`` — and chooses the angle that, held over
the window ``(0, T_p]``, minimises the summed squared previewed error at
:data:`PREVIEW_POINTS` equally spaced instants ``η_j``: with the model state ``z``,
``Φ_j = e^{F η_j}`` and ``Γ_j = ∫₀^{η_j} e^{F s} ds g``,

``θ* = Σ_j mᵀΓ_j (y_ref(X + v η_j) − mᵀ Φ_j z) / Σ_j (mᵀΓ_j)²``,   ``mᵀ = [0, 0, 1, 0, …]``.

MacAdam's transport delay ``τ`` is a first-order Padé approximant ``(1 − sτ/2)/(1 + sτ/2)``
and the driver's neuromuscular lag a first-order filter ``1/(1 + s T_N)``; the
resulting angle command ``θ_c`` reaches the hand wheel through the driver's arm, an
impedance ``τ_D = K_arm (θ_c − θ) − B_arm θ̇`` (the arm's stiffness and damping, as in
the neuromuscular steering models of Pick and Cole): the driver applies a torque and
feels the design's torque back, so the designs differ in path, torque and effort.

Metrics
-------
Over the path (entry to the end of the exit lane): ``path_error_rms`` and
``path_error_max`` [m] (lateral distance ``Y − y_ref(X)`` of the centre of gravity),
``peak_lateral_acceleration`` [g], ``peak_hand_wheel_torque`` [N m], ``peak_voltage``
[V] and ``peak_current`` [A] of the haptic motor (steer-by-wire only) and
``time_in_saturation`` [s]: how long any limit (voltage, current, servo angle or rate)
is beyond the linear range of its saturation (:data:`rwsteer.models.closed_loop.
SATURATION_KNEE`); the time per limit is in :attr:`LaneChangeResult.saturation`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..design.identification import IdentificationSettings
from ..design.regions import DEFAULT_REGION, PoleRegion
from ..models.closed_loop import SATURATION_KNEE
from ..models.linear import linearize
from ..models.parameters import GRAVITY, ParameterError, Parameters
from ..models.symbolic import rear_steer_sign
from .catalog import FigureFormat, Metric
from .maneuvers import (
    IDENTIFICATION_SIGNALS,
    MachineSetup,
    Signals,
    identification_summary,
    machine_setup,
    simulate,
    write_maneuver,
)

__all__ = [
    "ISO_3888_1_LENGTHS",
    "ISO_3888_1_OFFSET",
    "LANE_CHANGE_METRICS",
    "NOMINAL_PEAK",
    "LaneChangePath",
    "LaneChangeResult",
    "PreviewDriver",
    "lane_change",
]

FloatArray = NDArray[np.float64]

ISO_3888_1_LENGTHS: Final = (15.0, 30.0, 25.0, 25.0, 15.0)
"""Section lengths of the ISO 3888-1 double lane change [m]: entry, lane change, side
lane, lane change back, exit."""

ISO_3888_1_OFFSET: Final = 3.5
"""Lateral offset of the side lane of ISO 3888-1 [m]."""

NOMINAL_PEAK: Final = 0.2
"""Nominal peak lateral acceleration of the path's centre line [g] above which the path
is stretched with the speed (see the module docstring)."""

LANE_CHANGE_METRICS: Final = (
    Metric("path_error_rms", "m", "RMS lateral distance of the CG from the centre line"),
    Metric("path_error_max", "m", "largest lateral distance of the CG from the centre line"),
    Metric("peak_lateral_acceleration", "g", "largest |a_y|"),
    Metric("peak_hand_wheel_torque", "N m", "largest |tau_D| the driver applies"),
    Metric("peak_voltage", "V", "largest |u| of the haptic motor (steer-by-wire)"),
    Metric("peak_current", "A", "largest |i| of the haptic motor (steer-by-wire)"),
    Metric("time_in_saturation", "s", "time with any limit beyond its linear range"),
)
"""The lane-change metrics, in order (names, units, meanings)."""

LANE_CHANGE_SIGNALS: Final = (
    "X", "Y", "psi", "y_ref", "error", "theta", "theta_c", "tau_D", "a_y", "beta", "r",
    "delta_F", "delta_R",
)  # fmt: skip
"""Signals of every lane change's time series (steer-by-wire adds ``u``, ``i``, ``sat_*``)."""

SAMPLE_TIME: Final = 0.005
"""Output sample interval of the lane change [s]."""

RUN_OUT: Final = 3.0
"""Time driven after the end of the exit lane [s] (not in the metrics)."""


@dataclass(frozen=True)
class LaneChangePath:
    """The double lane-change centre line (see the module docstring).

    Attributes
    ----------
    lengths : tuple of float
        Section lengths [m] at or below the sizing speed, five entries.
    offset : float
        Lateral offset of the side lane [m] (> 0: to the left).
    nominal_peak : float
        Nominal peak lateral acceleration of the centre line [g] that sizes the path.
    """

    lengths: tuple[float, ...] = ISO_3888_1_LENGTHS
    offset: float = ISO_3888_1_OFFSET
    nominal_peak: float = NOMINAL_PEAK

    def __post_init__(self) -> None:
        if len(self.lengths) != 5:
            raise ParameterError(
                f"lengths has {len(self.lengths)} entries; allowed: 5 (entry, change, side "
                "lane, change back, exit)"
            )
        for k, length in enumerate(self.lengths):
            _validate.positive(f"lengths[{k}]", length, "m")
        _validate.positive("offset", self.offset, "m")
        _validate.positive("nominal_peak", self.nominal_peak, "g")

    def scale(self, speed: float) -> float:
        """Length factor at ``speed`` [m/s]: 1 up to the sizing speed, then ``v / v_s``."""
        shortest = min(self.lengths[1], self.lengths[3])
        v_s = shortest * math.sqrt(2.0 * self.nominal_peak * GRAVITY / (math.pi**2 * self.offset))
        return max(1.0, speed / v_s)

    def sections(self, speed: float) -> FloatArray:
        """Section ends ``X_1 .. X_5`` [m] at ``speed``."""
        return np.cumsum(np.asarray(self.lengths) * self.scale(speed))

    def reference(self, X: ArrayLike, speed: float) -> FloatArray:
        """Centre line ``y_ref(X)`` [m] at the longitudinal positions ``X`` [m]."""
        x1, x2, x3, x4, _ = (float(e) for e in self.sections(speed))
        Y = self.offset
        Xa = np.asarray(X, dtype=float)
        up = 0.5 * Y * (1.0 - np.cos(math.pi * (Xa - x1) / (x2 - x1)))
        down = Y - 0.5 * Y * (1.0 - np.cos(math.pi * (Xa - x3) / (x4 - x3)))
        out: FloatArray = np.select(
            [Xa <= x1, Xa <= x2, Xa <= x3, Xa <= x4], [0.0 * Xa, up, Y + 0.0 * Xa, down], 0.0
        )
        return out

    def reference_sx(self, X: ca.SX, speed: float) -> ca.SX:
        """:meth:`reference` as a CasADi expression of the symbol or expression ``X``."""
        x1, x2, x3, x4, _ = (float(e) for e in self.sections(speed))
        Y = self.offset
        up = 0.5 * Y * (1.0 - ca.cos(math.pi * (X - x1) / (x2 - x1)))
        down = Y - 0.5 * Y * (1.0 - ca.cos(math.pi * (X - x3) / (x4 - x3)))
        zero = ca.SX(0.0)
        tail = ca.if_else(x4 >= X, down, zero)
        side = ca.if_else(x3 >= X, ca.SX(Y), tail)
        return ca.if_else(x1 >= X, zero, ca.if_else(x2 >= X, up, side))

    def nominal_lateral_acceleration(self, speed: float) -> float:
        """Peak lateral acceleration of driving the centre line exactly [g]."""
        x = self.sections(speed)
        shortest = float(min(x[1] - x[0], x[3] - x[2]))
        return math.pi**2 * self.offset * speed**2 / (2.0 * shortest**2) / GRAVITY

    def as_dict(self, speed: float) -> dict[str, Any]:
        """JSON-ready description at ``speed``."""
        return {
            "standard_lengths": list(self.lengths),
            "offset": self.offset,
            "nominal_peak": self.nominal_peak,
            "scale": self.scale(speed),
            "section_ends": self.sections(speed).tolist(),
            "nominal_lateral_acceleration": self.nominal_lateral_acceleration(speed),
        }


@dataclass(frozen=True)
class PreviewDriver:
    """MacAdam's single-point optimal preview driver with a delay, lag and arm impedance.

    Attributes
    ----------
    preview_time : float
        Preview time ``T_p`` [s].
    delay : float
        Transport delay ``τ`` [s] (first-order Padé approximant), >= 0.
    lag : float
        Neuromuscular time constant ``T_N`` [s], > 0.
    arm_stiffness : float
        ``K_arm`` [N m/rad] between the commanded and the actual hand-wheel angle.
    arm_damping : float
        ``B_arm`` [N m s/rad] on the hand-wheel rate, >= 0.

    Notes
    -----
    Engineering estimates. The delay of 0.2 s is of the order MacAdam's simulations
    used; the preview of 2 s is longer than a car driver's because a rear-steered
    machine first moves the wrong way (with 1 to 1.5 s the steer-by-wire designs on the
    reference machine spin out at 11 m/s). The arm's 30 N m/rad and 2 N m s/rad hold the
    hand wheel firmly (a driver in an evasive manoeuvre); a rendered stiffness of a few
    N m/rad then changes the angle by a few percent.
    """

    preview_time: float = 2.0
    delay: float = 0.2
    lag: float = 0.1
    arm_stiffness: float = 30.0
    arm_damping: float = 2.0

    def __post_init__(self) -> None:
        _validate.positive("preview_time", self.preview_time, "s")
        _validate.nonnegative("delay", self.delay, "s")
        _validate.positive("lag", self.lag, "s")
        _validate.positive("arm_stiffness", self.arm_stiffness, "N m/rad")
        _validate.nonnegative("arm_damping", self.arm_damping, "N m s/rad")

    def as_dict(self) -> dict[str, float]:
        """JSON-ready values (SI units)."""
        return {
            "preview_time": self.preview_time,
            "delay": self.delay,
            "lag": self.lag,
            "arm_stiffness": self.arm_stiffness,
            "arm_damping": self.arm_damping,
        }


@dataclass(frozen=True, eq=False)
class LaneChangeResult:
    """One double lane change: the metrics and the time series.

    Attributes
    ----------
    setup : MachineSetup
        The machine, design and model options.
    path : LaneChangePath
        The path.
    driver : PreviewDriver
        The driver model.
    metrics : dict
        The :data:`LANE_CHANGE_METRICS` (``None`` where undefined: the motor's for a
        column).
    saturation : dict
        Time [s] each limit of the machine spent beyond its linear range.
    signals : Signals
        The time series.
    end : float
        Time [s] at which the machine leaves the exit lane (the metrics end there).
    """

    setup: MachineSetup
    path: LaneChangePath
    driver: PreviewDriver
    metrics: dict[str, float | None]
    saturation: dict[str, float]
    signals: Signals = field(repr=False)
    end: float

    def summary(self) -> dict[str, Any]:
        """One JSON-ready row: design, speed and the metrics."""
        return {"design": self.setup.design, "speed": self.setup.speed, **self.metrics}

    @property
    def identification(self) -> dict[str, Any] | None:
        """The estimator's result of an adaptive design
        (:func:`rwsteer.studies.maneuvers.identification_summary`); None for a fixed gain."""
        return identification_summary(self.setup, self.signals)

    def to_json(self) -> dict[str, Any]:
        """The document of ``rwsteer maneuver lane-change --json`` and ``lane_change.json``."""
        names = [n for n in self._series_names() if n in self.signals]
        return {
            "maneuver": "lane-change",
            "parameters": self.setup.params.as_dict(),
            "setup": self.setup.options(),
            "path": self.path.as_dict(self.setup.speed),
            "driver": self.driver.as_dict(),
            "metrics": dict(self.metrics),
            "units": {m.name: m.unit for m in LANE_CHANGE_METRICS},
            "saturation": dict(self.saturation),
            "end": self.end,
            "identification": self.identification,
            "series": {
                "t": self.signals.t.tolist(),
                **{n: self.signals[n].tolist() for n in names},
            },
        }

    def _series_names(self) -> tuple[str, ...]:
        return (
            *LANE_CHANGE_SIGNALS,
            "u",
            "i",
            "sat_voltage",
            "sat_current",
            "sat_angle",
            "sat_rate",
            *IDENTIFICATION_SIGNALS,
        )

    def plot(self) -> Any:
        """Path, hand-wheel angle and torque, and the motor voltage against time."""
        from .plotting import figure

        fig, axes = figure(2, 2, size=(11.0, 7.0))
        s, t = self.signals, self.signals.t
        label = f"{self.setup.design}, {self.setup.speed:g} m/s"
        ax = axes[0, 0]
        ax.plot(s["X"], s["y_ref"], color="0.5", linestyle="--", label="centre line")
        ax.plot(s["X"], s["Y"], label=label)
        ax.set_xlabel("X [m]")
        ax.set_ylabel("Y [m]")
        ax.set_title("path of the centre of gravity")
        axes[0, 1].plot(t, np.degrees(s["theta"]), label="hand wheel")
        axes[0, 1].plot(t, np.degrees(s["theta_c"]), linestyle="--", label="driver's command")
        axes[0, 1].set_ylabel("hand-wheel angle [deg]")
        axes[1, 0].plot(t, s["tau_D"], label=label)
        axes[1, 0].set_ylabel("driver torque [N m]")
        if "u" in s:
            axes[1, 1].plot(t, s["u"], label="u")
            axes[1, 1].axhline(self.setup.params.U_max, color="tab:red", linestyle=":")
            axes[1, 1].axhline(-self.setup.params.U_max, color="tab:red", linestyle=":")
            axes[1, 1].set_ylabel("motor voltage [V]")
        else:
            axes[1, 1].plot(t, s["a_y"] / GRAVITY, label=label)
            axes[1, 1].set_ylabel("lateral acceleration [g]")
        for a in (axes[0, 1], axes[1, 0], axes[1, 1]):
            a.set_xlabel("time [s]")
        for a in axes.ravel():
            a.grid(True, linewidth=0.3)
            a.legend(fontsize="small")
        fig.suptitle(f"double lane change: {label}, {self.setup.tyre} tyres")
        return fig

    def write(
        self,
        out_dir: str | Path,
        *,
        force: bool = False,
        formats: tuple[FigureFormat, ...] = ("png", "svg"),
    ) -> list[Path]:
        """Write ``lane_change.json``, ``lane_change.csv`` (the time series) and the
        figure ``lane_change.<fmt>``, staged and moved into place together."""
        return write_maneuver(
            out_dir,
            name="lane_change",
            figure="lane_change",
            doc=self.to_json(),
            plot=self.plot,
            formats=formats,
            force=force,
        )


PREVIEW_POINTS: Final = 20
"""Points of the preview window (the midpoints of equal sub-intervals of ``(0, T_p]``)."""


def _internal_model(
    setup: MachineSetup, preview: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The driver's preview law on its internal model (see the module docstring).

    Returns the preview instants ``η_j`` [s], the weights ``w_j`` [rad/m] of the previewed
    path points and the state gain ``k`` [rad per state unit] of
    ``θ* = Σ_j w_j y_ref(X + v η_j) − k z``.
    """
    from scipy.linalg import expm

    P, v = setup.params, setup.speed
    bic = linearize("bicycle", v, P)
    if setup.steering == "fws-column":
        g2 = bic.B[:, 0] / P.i_S
    else:
        g2 = bic.B[:, 1] * rear_steer_sign(setup.convention) / P.i_S
    servo = setup.steering == "sbw" and setup.actuator == "servo"
    n = 6 if servo else 4
    F = np.zeros((n, n))
    F[:2, :2] = bic.A
    F[2, :4] = [v, 0.0, 0.0, v]  # Ẏ = v (β + ψ)
    F[3, 1] = 1.0  # ψ̇ = r
    g = np.zeros(n)
    if servo:
        # the driver knows the rear servo: δ̈_R = ω² (s θ/i_S − δ_R) − 2 ζ ω δ̇_R
        w, z = P.omega_A, P.zeta_A
        F[:2, 4] = bic.B[:, 1]
        F[4, 5] = 1.0
        F[5, 4:] = [-w * w, -2.0 * z * w]
        g[5] = w * w * rear_steer_sign(setup.convention) / P.i_S
    else:
        g[:2] = g2
    eta = (np.arange(PREVIEW_POINTS) + 0.5) * preview / PREVIEW_POINTS
    M = np.zeros((PREVIEW_POINTS, n + 1, n + 1))
    M[:, :n, :n] = F[None] * eta[:, None, None]
    M[:, :n, n] = g[None] * eta[:, None]
    E = np.array([expm(m) for m in M])
    m_phi = E[:, 2, :n]  # mᵀ Φ(η_j), (J, n)
    m_gamma = E[:, 2, n]  # mᵀ Γ(η_j), (J,)
    norm = float(np.sum(m_gamma**2))
    reach = math.sqrt(norm / PREVIEW_POINTS)  # RMS sideways motion per rad of hand wheel
    if not reach > 1e-6:
        raise ParameterError(
            f"preview_time = {preview!r} s is too short for this machine at {v:g} m/s: a "
            f"hand-wheel step moves it only {reach:.3g} m/rad sideways within it; allowed: "
            "a longer preview"
        )
    weights = m_gamma / norm
    return eta, weights, weights @ m_phi


def lane_change(
    design: str,
    params: Parameters | None = None,
    speed: float = 11.0,
    *,
    path: LaneChangePath | None = None,
    driver: PreviewDriver | None = None,
    tyre: str = "magic",
    actuator: str = "servo",
    inductance: bool = True,
    convention: str = "iso",
    region: PoleRegion = DEFAULT_REGION,
    tyre_scale: float = 1.0,
    identification: IdentificationSettings | None = None,
) -> LaneChangeResult:
    """Drive the double lane change with one design on the nonlinear machine.

    Parameters
    ----------
    design
        A design of the study (:data:`rwsteer.studies.maneuvers.MANEUVER_DESIGNS`).
    params
        The machine; the reference machine when None.
    speed
        Constant forward speed [m/s].
    path
        The path (:class:`LaneChangePath`, ISO 3888-1 sized for the machine by default).
    driver
        The driver model (:class:`PreviewDriver` defaults when None).
    tyre, actuator, inductance, convention, region, tyre_scale
        As for :func:`rwsteer.studies.weave.weave_test`; the driver's internal model
        keeps the nominal stiffnesses (the driver has not learnt the new tyres).
    identification
        Make the steer-by-wire design adaptive (:mod:`rwsteer.studies.maneuvers`); the
        estimator samples every :data:`SAMPLE_TIME`.

    Returns
    -------
    LaneChangeResult

    Raises
    ------
    ParameterError
        Bad arguments, or a preview time too short for the machine (the predicted
        lateral displacement of a steering step is not positive: the rear-steered
        machine first moves the wrong way).
    SimulationError
        The integration failed or the machine spun out.
    """
    pth = LaneChangePath() if path is None else _validate.instance("path", path, LaneChangePath)
    drv = PreviewDriver() if driver is None else _validate.instance("driver", driver, PreviewDriver)
    setup = machine_setup(
        design,
        params,
        speed,
        tyre=tyre,
        actuator=actuator,
        inductance=inductance,
        convention=convention,
        region=region,
        tyre_scale=tyre_scale,
        identification=identification,
    )
    v = setup.speed
    eta, weights, k_state = _internal_model(setup, drv.preview_time)
    model = setup.model("torque")
    t = ca.SX.sym("t")
    X, Y, psi = ca.SX.sym("X"), ca.SX.sym("Y"), ca.SX.sym("psi")
    z_delay, theta_c = ca.SX.sym("z_delay"), ca.SX.sym("theta_c")
    beta, r = model.x[0], model.x[1]
    theta = model.output("theta")
    theta_dot = model.output("theta_dot")
    v_y = v * ca.tan(beta)
    # the driver: preview, delay (Padé), neuromuscular lag, arm
    zs = ca.vertcat(beta, r, Y, psi)
    if k_state.size == 6:
        zs = ca.vertcat(zs, model.output("delta_R"), model.output("delta_R_dot"))
    look = ca.SX(0.0)
    for wj, ej in zip(weights, eta, strict=True):
        look = look + float(wj) * pth.reference_sx(X + v * float(ej), v)
    theta_star = look - ca.dot(ca.DM(k_state), zs)
    if drv.delay > 0.0:
        delayed = 2.0 * z_delay - theta_star
        z_dot = 2.0 / drv.delay * (theta_star - z_delay)
    else:
        delayed, z_dot = theta_star, ca.SX(0)
    tau_D = drv.arm_stiffness * (theta_c - theta) - drv.arm_damping * theta_dot
    extra_states = [
        ("X", X, v * ca.cos(psi) - v_y * ca.sin(psi), 0.0),
        ("Y", Y, v * ca.sin(psi) + v_y * ca.cos(psi), 0.0),
        ("psi", psi, r, 0.0),
        ("z_delay", z_delay, z_dot, 0.0),
        ("theta_c", theta_c, (delayed - theta_c) / drv.lag, 0.0),
    ]
    y_ref = pth.reference_sx(X, v)
    extra = {"y_ref": y_ref, "error": Y - y_ref, "theta_star": theta_star}
    ends = pth.sections(v)
    end_time = float(ends[-1]) / v
    n = math.ceil((end_time + RUN_OUT) / SAMPLE_TIME)
    grid = np.linspace(0.0, n * SAMPLE_TIME, n + 1)
    names = [
        nm
        for nm in (
            *LANE_CHANGE_SIGNALS,
            "u",
            "i",
            "sat_voltage",
            "sat_current",
            "sat_angle",
            "sat_rate",
        )
        if nm in model.outputs or nm in extra or nm in ("X", "Y", "psi", "theta_c")
    ]
    sig = simulate(
        setup,
        model,
        time=t,
        inputs=ca.vertcat(tau_D),
        grid=grid,
        extra_states=extra_states,
        extra_outputs=extra,
        outputs=names,
        rtol=1e-8,
        atol=1e-10,
    )
    metrics, saturation = _metrics(sig, setup, model.limits, ends[-1])
    return LaneChangeResult(
        setup=setup,
        path=pth,
        driver=drv,
        metrics=metrics,
        saturation=saturation,
        signals=sig,
        end=_exit_time(sig, float(ends[-1])),
    )


def _metrics(
    sig: Signals, setup: MachineSetup, limits: Sequence[str], x_end: float
) -> tuple[dict[str, float | None], dict[str, float]]:
    """The lane-change metrics over the path (until the CG leaves the exit lane)."""
    on_path = sig["X"] <= x_end
    t = sig.t
    dt = np.diff(t)
    err = sig["error"][on_path]
    tt = t[on_path]
    # RMS over time by the trapezoidal rule (uniform grid)
    rms = math.sqrt(float(np.trapezoid(err**2, tt)) / float(tt[-1] - tt[0]))
    out: dict[str, float | None] = {
        "path_error_rms": rms,
        "path_error_max": float(np.max(np.abs(err))),
        "peak_lateral_acceleration": float(np.max(np.abs(sig["a_y"][on_path]))) / GRAVITY,
        "peak_hand_wheel_torque": float(np.max(np.abs(sig["tau_D"][on_path]))),
        "peak_voltage": None,
        "peak_current": None,
    }
    if "u" in sig:
        out["peak_voltage"] = float(np.max(np.abs(sig["u"][on_path])))
        out["peak_current"] = float(np.max(np.abs(sig["i"][on_path])))
    active = np.zeros(t.size, dtype=bool)
    saturation: dict[str, float] = {}
    for name in limits:
        on = (sig[f"sat_{name}"] > SATURATION_KNEE) & on_path
        saturation[name] = _duration(on, dt)
        active |= on
    out["time_in_saturation"] = _duration(active, dt)
    return out, saturation


def _exit_time(sig: Signals, x_end: float) -> float:
    """First sample time [s] at which the CG is beyond the end of the exit lane."""
    beyond = np.flatnonzero(sig["X"] > x_end)
    return float(sig.t[beyond[0]] if beyond.size else sig.t[-1])


def _duration(mask: NDArray[np.bool_], dt: FloatArray) -> float:
    """Time [s] a sampled condition holds: each interval counts half per end that holds."""
    m = mask.astype(float)
    return float(np.sum(0.5 * (m[:-1] + m[1:]) * dt))
