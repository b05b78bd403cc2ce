"""The weave test on the nonlinear machine: torque–a_y and angle–a_y loops and their metrics.

A steering robot imposes the hand-wheel angle ``θ = θ₀ sin ωt`` (Norman, SAE 840069: a
0.2 Hz sine; the open-loop weave of ISO 13674-1 for cars, ISO 11012 for heavy
vehicles); ``θ₀`` is set by iteration so that the lateral acceleration peaks at the
requested amplitude. After the transient (the slowest mode of the machine with its hand
wheel held has decayed to 1e-5), one period starting at the instant ``a_y`` crosses zero
rising is measured:

* ``torque_gradient_0g`` [N m/g] = ``g dτ/da_y`` at that instant, the slope of the
  torque–a_y loop;
* ``torque_at_0g`` [N m] = ``|τ|`` at that instant, the loop's half-width (hysteresis);
* ``steering_sensitivity_0g`` [g/100°] = ``da_y/dθ`` at that instant;
* ``torque_at_01g`` [N m] and ``torque_gradient_01g`` [N m/g]: torque and slope at
  ``a_y = 0.1 g`` of the loop's mean curve (the average of its rising and falling
  branches at equal ``a_y``); undefined when the loop does not reach 0.1 g. At an
  amplitude of 0.1 g (within 0.1 % of it) the branches meet at the tip, where the mean
  curve's value is ``τ`` at the peak and its slope ``τ̈/ä − τ̇ a⃛/(3 ä²)`` (the limit of
  the branch average, from the expansion about the peak);
* ``torque_deadband`` [°]: the hand-wheel angle width of the torque–angle loop at zero
  torque (between the two instants the torque crosses zero).

The derivatives are exact (the symbolic model's, not differences); instants between
output samples are found on cubic Hermite interpolants of the samples and their exact
derivatives. For a linear machine the loops are ellipses and, with ``T = τ/θ`` and
``G = a_y/θ`` at ``jω``: ``torque_gradient_0g = g Re(T/G)``, ``torque_at_0g = A g
|Im(T/G)|``, ``steering_sensitivity_0g = |G| / cos(arg G)``, ``torque_at_01g = 0.1 g
Re(T/G)``, ``torque_gradient_01g = torque_gradient_0g`` and ``torque_deadband = 2 θ₀
|sin(arg T)|`` with ``θ₀ = A g / |G|`` (tested against
:func:`rwsteer.studies.response.weave_metrics` with linear tyres at a small amplitude).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .. import _validate
from ..design.identification import IdentificationSettings
from ..design.regions import DEFAULT_REGION, PoleRegion
from ..errors import SimulationError
from ..models._casadi_call import evaluate_dense
from ..models.parameters import GRAVITY, ParameterError, Parameters
from .catalog import WEAVE_AMPLITUDE, WEAVE_FREQUENCY, FigureFormat, Metric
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
    "WEAVE_METRICS",
    "WEAVE_SIGNALS",
    "WeaveResult",
    "weave_test",
]

FloatArray = NDArray[np.float64]

WEAVE_METRICS: Final = (
    Metric("torque_gradient_0g", "N m/g", "slope of the torque–a_y loop at a_y = 0 rising"),
    Metric("torque_at_0g", "N m", "hand-wheel torque at a_y = 0 rising (hysteresis)"),
    Metric("steering_sensitivity_0g", "g/100deg", "slope of the angle–a_y loop at a_y = 0"),
    Metric("torque_at_01g", "N m", "torque of the loop's mean curve at a_y = 0.1 g"),
    Metric("torque_gradient_01g", "N m/g", "slope of the loop's mean curve at a_y = 0.1 g"),
    Metric("torque_deadband", "deg", "hand-wheel angle width of the torque–angle loop at 0 N m"),
)
"""The weave metrics, in order (names, units, meanings)."""

WEAVE_SIGNALS: Final = ("theta", "a_y", "tau_D", "beta", "r", "delta_R", "delta_F")
"""Signals of every weave's time series (steer-by-wire machines add ``u``, ``i``)."""

SETTLED: Final = 1e-5
"""The transient is over when the slowest mode (hand wheel held) has decayed to this."""

MAX_PERIODS: Final = 60
"""Most weave periods simulated; a slower machine is refused (:class:`SimulationError`)."""

TIP_BAND: Final = 1e-3
"""Relative distance of the peak from 0.1 g below which the tip formulas are used."""

HUNDRED_DEG: Final = math.radians(100.0)


@dataclass(frozen=True, eq=False)
class WeaveResult:
    """One weave test: the metrics, the loops and the time series.

    Attributes
    ----------
    setup : MachineSetup
        The machine, design and model options.
    frequency : float
        Weave frequency [Hz].
    amplitude : float
        Target peak lateral acceleration [g].
    theta_amplitude : float
        Imposed hand-wheel angle amplitude ``θ₀`` [rad] that meets it.
    peak : float
        Peak lateral acceleration reached in the measured period [g].
    iterations : int
        Simulations the amplitude search took.
    metrics : dict
        The :data:`WEAVE_METRICS` (``None`` where undefined).
    signals : Signals
        Every simulated sample (the transient included).
    window : tuple of float
        ``(start, end)`` of the measured period [s] (start: ``a_y`` crosses zero rising).
    """

    setup: MachineSetup
    frequency: float
    amplitude: float
    theta_amplitude: float
    peak: float
    iterations: int
    metrics: dict[str, float | None]
    signals: Signals = field(repr=False)
    window: tuple[float, float]

    def loop(self) -> dict[str, FloatArray]:
        """The samples of the measured period (and one beyond each end): ``t`` [s],
        ``theta`` [rad], ``a_y`` [m/s²], ``tau_D`` [N m]."""
        t = self.signals.t
        start, end = self.window
        # one sample either side, so that the drawn loop closes
        first = max(int(np.searchsorted(t, start)) - 1, 0)
        last = min(int(np.searchsorted(t, end, side="right")) + 1, t.size)
        k = slice(first, last)
        return {n: self.signals[n][k] for n in ("theta", "a_y", "tau_D")} | {"t": t[k]}

    @property
    def identification(self) -> dict[str, Any] | None:
        """The estimator's result of an adaptive design
        (:func:`rwsteer.studies.maneuvers.identification_summary`, its ``window_change``
        over the measured period); None for a fixed gain."""
        return identification_summary(self.setup, self.signals, self.window)

    def summary(self) -> dict[str, Any]:
        """One JSON-ready row: design, speed, amplitudes and the metrics."""
        return {
            "design": self.setup.design,
            "speed": self.setup.speed,
            "frequency": self.frequency,
            "amplitude": self.amplitude,
            "theta_amplitude_deg": math.degrees(self.theta_amplitude),
            **self.metrics,
        }

    def to_json(self) -> dict[str, Any]:
        """The document of ``rwsteer maneuver weave --json`` and ``weave.json``."""
        names = [
            n for n in (*WEAVE_SIGNALS, "u", "i", *IDENTIFICATION_SIGNALS) if n in self.signals
        ]
        return {
            "maneuver": "weave",
            "parameters": self.setup.params.as_dict(),
            "setup": self.setup.options(),
            "frequency": self.frequency,
            "amplitude": self.amplitude,
            "theta_amplitude": self.theta_amplitude,
            "peak_lateral_acceleration": self.peak,
            "iterations": self.iterations,
            "metrics": dict(self.metrics),
            "units": {m.name: m.unit for m in WEAVE_METRICS},
            "window": {"start": self.window[0], "end": self.window[1]},
            "identification": self.identification,
            "series": {
                "t": self.signals.t.tolist(),
                **{n: self.signals[n].tolist() for n in names},
            },
        }

    def plot_loops(self) -> Any:
        """Torque–a_y and angle–a_y loops of the measured period (one figure, two panels)."""
        from .plotting import figure

        fig, axes = figure(1, 2, size=(10.0, 4.2))
        lp = self.loop()
        ay = lp["a_y"] / GRAVITY
        label = f"{self.setup.design}, {self.setup.speed:g} m/s"
        axes[0, 0].plot(ay, lp["tau_D"], label=label)
        axes[0, 0].set_xlabel("lateral acceleration a_y [g]")
        axes[0, 0].set_ylabel("hand-wheel torque [N m]")
        axes[0, 0].set_title("torque – a_y")
        axes[0, 1].plot(ay, np.degrees(lp["theta"]), label=label)
        axes[0, 1].set_xlabel("lateral acceleration a_y [g]")
        axes[0, 1].set_ylabel("hand-wheel angle [deg]")
        axes[0, 1].set_title("angle – a_y")
        for ax in axes[0]:
            ax.grid(True, linewidth=0.3)
            ax.axhline(0.0, color="0.6", linewidth=0.6)
            ax.axvline(0.0, color="0.6", linewidth=0.6)
            ax.legend(fontsize="small")
        fig.suptitle(f"weave {self.frequency:g} Hz, {self.amplitude:g} g, {self.setup.tyre} tyres")
        return fig

    def write(
        self,
        out_dir: str | Path,
        *,
        force: bool = False,
        formats: tuple[FigureFormat, ...] = ("png", "svg"),
    ) -> list[Path]:
        """Write ``weave.json``, ``weave.csv`` (the time series) and the loop figures
        ``weave_loops.<fmt>``, staged and moved into place together."""
        return write_maneuver(
            out_dir,
            name="weave",
            figure="weave_loops",
            doc=self.to_json(),
            plot=self.plot_loops,
            formats=formats,
            force=force,
        )


# ---------------------------------------------------------------- the test
def _hermite(t: FloatArray, y: FloatArray, dy: FloatArray) -> Any:
    from scipy.interpolate import CubicHermiteSpline

    return CubicHermiteSpline(t, y, dy)


def _crossings(
    t: FloatArray, y: FloatArray, dy: FloatArray, level: float, rising: bool
) -> list[float]:
    """Instants where ``y`` crosses ``level`` (upwards or downwards), on the Hermite
    interpolant of the samples (ordered)."""
    from scipy.optimize import brentq

    s = _hermite(t, y - level, dy)
    d = y - level
    out = []
    for k in range(t.size - 1):
        up = d[k] < 0.0 <= d[k + 1]
        down = d[k] > 0.0 >= d[k + 1]
        if (rising and up) or (not rising and down):
            if d[k + 1] == 0.0:
                out.append(float(t[k + 1]))
            else:
                out.append(float(brentq(s, t[k], t[k + 1], xtol=1e-14, rtol=1e-15)))
    return out


def _peak(t: FloatArray, y: FloatArray, dy: FloatArray, ddy: FloatArray) -> float:
    """Instant of the largest sample's maximum, refined on the interpolant of ``dy``."""
    from scipy.optimize import brentq

    k = int(np.argmax(y))
    lo, hi = max(k - 1, 0), min(k + 1, t.size - 1)
    s = _hermite(t[lo : hi + 1], dy[lo : hi + 1], ddy[lo : hi + 1])
    a, b = float(t[lo]), float(t[hi])
    if s(a) > 0.0 > s(b):
        return float(brentq(s, a, b, xtol=1e-14, rtol=1e-15))
    return float(t[k])


def _linear_response(setup: MachineSetup, omega: float) -> tuple[complex, float]:
    """``G = a_y/θ`` at ``jω`` of the model linearised at rest and the slowest decay
    rate [1/s] of the machine with its hand wheel held."""
    model = setup.model("angle")
    x, w = model.x, model.w
    a_y = model.output("a_y")
    par = ca.vertcat(model.v, model.p, model.K)
    jac = ca.Function(
        "weave_linear",
        [x, w, par],
        [
            ca.densify(M)
            for M in (
                ca.jacobian(model.f, x),
                ca.jacobian(model.f, w),
                ca.jacobian(a_y, x),
                ca.jacobian(a_y, w),
            )
        ],
    )
    A, E, C, D = evaluate_dense(jac, [np.zeros(x.numel()), np.zeros(w.numel()), setup.values()])
    decay = -float(np.max(np.linalg.eigvals(A).real))
    wv = np.array([1.0, 1j * omega, -(omega**2)])
    xs = np.linalg.solve(1j * omega * np.eye(A.shape[0]) - A, E @ wv)
    G = complex((C @ xs + D @ wv)[0])
    return G, decay


def weave_test(
    design: str,
    params: Parameters | None = None,
    speed: float = 11.0,
    *,
    frequency: float = WEAVE_FREQUENCY,
    amplitude: float = WEAVE_AMPLITUDE,
    tyre: str = "magic",
    actuator: str = "servo",
    inductance: bool = True,
    convention: str = "iso",
    region: PoleRegion = DEFAULT_REGION,
    samples_per_period: int = 200,
    tolerance: float = 1e-5,
    tyre_scale: float = 1.0,
    identification: IdentificationSettings | None = None,
) -> WeaveResult:
    """Run the weave test of one design on the nonlinear machine.

    Parameters
    ----------
    design
        A design of the study (:data:`rwsteer.studies.maneuvers.MANEUVER_DESIGNS`).
    params
        The machine; the reference machine when None.
    speed
        Forward speed [m/s].
    frequency
        Weave frequency [Hz], in (0, 5].
    amplitude
        Target peak lateral acceleration [g], > 0 (at most 0.9 g).
    tyre
        ``"magic"`` (default) or ``"linear"``.
    actuator
        Rear actuator of the steer-by-wire machine, ``"servo"`` (default) or ``"ideal"``.
    inductance
        Winding current with its inductance (default) or quasi-static.
    convention
        Rear-steering sign convention.
    region
        Pole region of the designs that design for one.
    samples_per_period
        Output samples per weave period (>= 50); the metrics use exact derivatives
        and Hermite interpolation between samples.
    tolerance
        Relative tolerance of the reached peak ``a_y`` on ``amplitude``.
    tyre_scale
        Factor on the simulated machine's ``C_F`` and ``C_R`` (a tyre change the
        design does not know of).
    identification
        Make the steer-by-wire design adaptive (:mod:`rwsteer.studies.maneuvers`): the
        estimator samples at the output rate (``samples_per_period`` per period). The
        amplitude search runs with the fixed gain — with the angle imposed, the chassis
        and so ``a_y`` do not depend on the motor — and the adaptive simulation once at
        the amplitude found (its peak is checked again).

    Returns
    -------
    WeaveResult

    Raises
    ------
    ParameterError
        Bad arguments.
    SimulationError
        The machine with its hand wheel held is not stable at this speed, the
        amplitude cannot be reached (the tyres saturate) or the integration failed.
    """
    f_hz = _validate.positive("frequency", frequency, "Hz")
    if f_hz > 5.0:
        raise ParameterError(f"frequency = {f_hz!r} Hz is not allowed; allowed: in (0, 5] Hz")
    target = _validate.positive("amplitude", amplitude, "g")
    if target > 0.9:
        raise ParameterError(f"amplitude = {target!r} g is not allowed; allowed: in (0, 0.9] g")
    if (
        isinstance(samples_per_period, bool)
        or not isinstance(samples_per_period, int)
        or samples_per_period < 50
    ):
        raise ParameterError(
            f"samples_per_period = {samples_per_period!r}; allowed: an integer >= 50"
        )
    tol = _validate.positive("tolerance", tolerance, "1")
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
    adaptive = setup
    if identification is not None:
        setup = dataclasses.replace(setup, identification=None)
    omega = 2.0 * math.pi * f_hz
    period = 1.0 / f_hz
    G, decay = _linear_response(setup, omega)
    if not decay > 0.0:
        raise SimulationError(
            f"with the hand-wheel angle imposed the machine is not stable at {setup.speed:g} "
            f"m/s (slowest mode {-decay:.4g} 1/s): no periodic weave exists"
        )
    transient = math.ceil(math.log(1.0 / SETTLED) / decay / period)
    n_periods = max(transient, 1) + 2
    if n_periods > MAX_PERIODS:
        raise SimulationError(
            f"the machine's slowest mode decays too slowly ({decay:.3g} 1/s) for a weave at "
            f"{f_hz:g} Hz: it would need {n_periods} periods; allowed: at most {MAX_PERIODS}"
        )
    grid = np.linspace(0.0, n_periods * period, n_periods * samples_per_period + 1)
    goal = target * GRAVITY
    theta0 = goal / abs(G)
    history: list[tuple[float, float]] = []
    sig: Signals | None = None
    peak = 0.0
    for _ in range(15):
        try:
            sig = _simulate_weave(setup, theta0, omega, grid)
        except SimulationError as exc:
            raise SimulationError(
                f"a weave peaking at {target:g} g cannot be reached at {setup.speed:g} m/s: "
                f"with a hand-wheel amplitude of {math.degrees(theta0):.4g} deg {exc}"
            ) from None
        peak = _last_peak(sig, period)
        history.append((theta0, peak))
        if abs(peak / goal - 1.0) <= tol:
            break
        theta0 = _next_amplitude(history, goal)
        if not (math.isfinite(theta0) and 0.0 < theta0 < 0.5 * math.pi * setup.params.i_S):
            raise SimulationError(
                f"a weave peaking at {target:g} g cannot be reached at {setup.speed:g} m/s "
                f"(reached {peak / GRAVITY:.4g} g): the tyres saturate"
            )
    else:
        raise SimulationError(
            f"the weave amplitude search did not converge: peak {peak / GRAVITY:.6g} g for "
            f"{target:g} g after {len(history)} simulations (the tyres saturate?)"
        )
    if sig is None:  # pragma: no cover - the loop runs at least once
        raise RuntimeError("internal error: no simulation")
    if adaptive is not setup:
        sig = _simulate_weave(adaptive, theta0, omega, grid)
        again = _last_peak(sig, period)
        if not abs(again / goal - 1.0) <= tol:  # the chassis does not see the motor
            raise SimulationError(
                f"the adaptive weave peaks at {again / GRAVITY:.6g} g, not {target:g} g: the "
                "lateral acceleration depends on the gain (an internal inconsistency)"
            )
        setup = adaptive
    metrics, window = _metrics(sig, theta0, omega, period, grid[-1])
    return WeaveResult(
        setup=setup,
        frequency=f_hz,
        amplitude=target,
        theta_amplitude=theta0,
        peak=peak / GRAVITY,
        iterations=len(history),
        metrics=metrics,
        signals=sig,
        window=window,
    )


def _next_amplitude(history: list[tuple[float, float]], goal: float) -> float:
    """Next ``θ₀``: proportional for the first step, then the secant through the last two."""
    th1, p1 = history[-1]
    if len(history) == 1 or p1 <= 0.0:
        return th1 * goal / p1 if p1 > 0.0 else 2.0 * th1
    th0, p0 = history[-2]
    if p1 == p0:
        return th1 * goal / p1
    step = (goal - p1) * (th1 - th0) / (p1 - p0)
    # never more than doubling: the secant can overshoot where the tyres flatten out
    return th1 + max(min(step, th1), -0.5 * th1)


def _simulate_weave(setup: MachineSetup, theta0: float, omega: float, grid: FloatArray) -> Signals:
    model = setup.model("angle")
    t = ca.SX.sym("t")
    a, w = ca.SX.sym("theta_0"), ca.SX.sym("omega")
    inputs = ca.vertcat(a * ca.sin(w * t), a * w * ca.cos(w * t), -a * w * w * ca.sin(w * t))
    names = [n for n in (*WEAVE_SIGNALS, "u", "i") if n in model.outputs]  # + estimates
    return simulate(
        setup,
        model,
        time=t,
        inputs=inputs,
        grid=grid,
        parameters=[(a, theta0), (w, omega)],
        outputs=names,
        derivatives={"a_y": 3, "tau_D": 2, "theta": 1},
    )


def _last_peak(sig: Signals, period: float) -> float:
    """Largest ``a_y`` [m/s²] of the last period (refined between samples)."""
    t = sig.t
    k = t >= t[-1] - period - 1e-12
    tp = _peak(t[k], sig["a_y"][k], sig["a_y_dot"][k], sig["a_y_ddot"][k])
    spline = _hermite(t[k], sig["a_y"][k], sig["a_y_dot"][k])
    return float(spline(tp))


def _tip_slope(tau_dot: float, tau_ddot: float, ay_ddot: float, ay_dddot: float) -> float:
    """Slope of the loop's mean curve at its tip, from the derivatives at the peak.

    Near the peak ``a = a_p − ½α s² + ⅙ a₃ s³`` (``α = −ä > 0``, ``a₃ = a⃛``), the level
    ``a_p − ε`` is crossed at ``s = ±σ + κσ²`` with ``σ = √(2ε/α)``, ``κ = a₃/(6α)``, and
    the two branches' torques average to ``τ_p + (τ̇ κ + ½ τ̈) σ²``: linear in ``ε``, with
    slope ``dτ̄/da = τ̈/ä − τ̇ a⃛ / (3 ä²)`` (the second term vanishes for a sine).
    """
    return tau_ddot / ay_ddot - tau_dot * ay_dddot / (3.0 * ay_ddot**2)


def _metrics(
    sig: Signals, theta0: float, omega: float, period: float, t_end: float
) -> tuple[dict[str, float | None], tuple[float, float]]:
    """The weave metrics of the period starting at the first rising ``a_y`` zero crossing
    in the second-last period."""
    t = sig.t
    region = t >= t_end - 2.0 * period - 1e-12
    tt = t[region]
    ay, ay_d, ay_dd = (sig[n][region] for n in ("a_y", "a_y_dot", "a_y_ddot"))
    tau, tau_d, tau_dd = (sig[n][region] for n in ("tau_D", "tau_D_dot", "tau_D_ddot"))
    th, th_d = sig["theta"][region], sig["theta_dot"][region]
    ups = [c for c in _crossings(tt, ay, ay_d, 0.0, rising=True) if c <= t_end - period]
    if not ups:
        raise SimulationError("no rising zero crossing of a_y in the measured period")
    t0 = ups[0]
    t1 = t0 + period
    A = _hermite(tt, ay, ay_d)
    Ad = _hermite(tt, ay_d, ay_dd)
    Tq = _hermite(tt, tau, tau_d)
    Tqd = _hermite(tt, tau_d, tau_dd)
    Th = _hermite(tt, th, th_d)
    theta_dot0 = theta0 * omega * math.cos(omega * t0)
    ay_dot0 = float(Ad(t0))
    out: dict[str, float | None] = {
        "torque_gradient_0g": GRAVITY * float(Tqd(t0)) / ay_dot0,
        "torque_at_0g": abs(float(Tq(t0))),
        "steering_sensitivity_0g": ay_dot0 / theta_dot0 / GRAVITY * HUNDRED_DEG,
    }
    # the 0.1 g metrics on the mean curve of the loop
    inside = (tt >= t0) & (tt <= t1)
    tp = _peak(tt[inside], ay[inside], ay_d[inside], ay_dd[inside])
    a_p = float(A(tp))
    level = 0.1 * GRAVITY
    if a_p < level * (1.0 - TIP_BAND):
        out["torque_at_01g"] = out["torque_gradient_01g"] = None
    elif a_p - level <= TIP_BAND * a_p:
        # the mean curve's expansion about the tip (see _tip_slope)
        Add = _hermite(tt, ay_dd, sig["a_y_dddot"][region])  # ä, and a⃛ as its slope
        slope = _tip_slope(
            float(Tqd(tp)), float(Tqd.derivative()(tp)), float(Add(tp)), float(Add.derivative()(tp))
        )
        out["torque_at_01g"] = float(Tq(tp)) + slope * (level - a_p)
        out["torque_gradient_01g"] = GRAVITY * slope
    else:
        rise = [c for c in _crossings(tt, ay, ay_d, level, rising=True) if t0 <= c <= tp]
        fall = [c for c in _crossings(tt, ay, ay_d, level, rising=False) if tp <= c <= t1]
        if not rise or not fall:
            raise SimulationError("the weave loop has no branch crossing 0.1 g")
        tr, tf = rise[0], fall[0]
        out["torque_at_01g"] = 0.5 * (float(Tq(tr)) + float(Tq(tf)))
        out["torque_gradient_01g"] = (
            0.5 * GRAVITY * (float(Tqd(tr)) / float(Ad(tr)) + float(Tqd(tf)) / float(Ad(tf)))
        )
    # the deadband: the angle width of the torque-angle loop at zero torque
    zu = [c for c in _crossings(tt, tau, tau_d, 0.0, rising=True) if t0 <= c < t1]
    zd = [c for c in _crossings(tt, tau, tau_d, 0.0, rising=False) if t0 <= c < t1]
    if not zu or not zd:
        raise SimulationError("the hand-wheel torque does not change sign in the measured period")
    out["torque_deadband"] = math.degrees(abs(float(Th(zu[0])) - float(Th(zd[0]))))
    return out, (t0, t1)
