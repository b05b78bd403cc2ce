"""Closed-loop manoeuvres on the nonlinear machine: the machinery the tests share.

A manoeuvre puts one design of the study (:data:`rwsteer.studies.DESIGNS`: the two
mechanical columns or any method of :data:`rwsteer.design.METHODS`) on the nonlinear
machine of :mod:`rwsteer.models.closed_loop` at one constant speed, drives its hand wheel
(a steering robot imposing the angle, or a driver model applying a torque) and
integrates the whole loop with CVODES. :func:`machine_setup` resolves a design name to
the machine and its gain ``K(v)`` (``u = −K x`` on ``[beta, r, phi_dot, phi]``, the
gain of :func:`rwsteer.design.design` at that speed); :func:`simulate` integrates a
model with the manoeuvre's own input expressions and extra states and returns the named
signals on the output grid, with their exact time derivatives where asked for (from the
symbolic model, not from differences).

The weave test is :mod:`rwsteer.studies.weave`, the double lane change
:mod:`rwsteer.studies.double_lane_change`.

Tyre change and adaptive designs
--------------------------------
``tyre_scale`` multiplies the simulated machine's ``C_F`` and ``C_R`` after the design
(a tyre change the controller was not designed for). With ``identification`` (an
:class:`rwsteer.design.IdentificationSettings`) a steer-by-wire design becomes adaptive:
a :class:`rwsteer.design.CorneringStiffnessEstimator` runs on the simulated ``a_y``,
``r``, ``δ_R`` and ``v`` at every output sample (the sample time is the output grid's
step), and every ``gain_period`` the gain is recomputed with the estimates
(:func:`rwsteer.design.identified_gain`) if one of them has moved by more than
``gain_tolerance`` since the gain in use; the gain is held in between (the integration
restarts at each block of ``gain_period``, :class:`rwsteer.models.closed_loop.
BlockIntegrator`). The gain computed from the samples up to ``t`` acts from ``t`` on
(no computation delay); a sample at a block boundary is evaluated with the new gain.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from .._io import render_figure, staged_output_dir, write_bytes, write_csv, write_json
from ..design.identification import (
    CorneringStiffnessEstimator,
    IdentificationSettings,
    convergence_time,
    identified_gain,
)
from ..design.methods import check_method, design
from ..design.regions import DEFAULT_REGION, PoleRegion
from ..models._casadi_call import evaluate_dense
from ..models.closed_loop import (
    ACTUATOR_MODELS,
    BlockIntegrator,
    ClosedLoopModel,
    closed_loop_model,
    integrate,
)
from ..models.nonlinear import check_tyre
from ..models.parameters import ParameterError, Parameters, validate_speed
from ..models.symbolic import check_convention
from .catalog import COLUMNS, DESIGNS

__all__ = [
    "CONVERGENCE_BAND",
    "IDENTIFICATION_SIGNALS",
    "MANEUVER_DESIGNS",
    "MachineSetup",
    "Signals",
    "check_maneuver_design",
    "identification_summary",
    "machine_setup",
    "simulate",
    "write_maneuver",
]

FloatArray = NDArray[np.float64]

MANEUVER_DESIGNS: Final = DESIGNS
"""Designs a manoeuvre can run: those of the study, in its order."""

MAX_SIDESLIP: Final = 1.0
"""Largest sideslip angle [rad] a manoeuvre accepts (57°): beyond it the machine has
spun out and the model (tyres, constant speed) no longer describes it."""


DERIVATIVE_SUFFIXES: Final = ("_dot", "_ddot", "_dddot")
"""Name suffixes of the first, second and third time derivatives of a signal."""

IDENTIFICATION_SIGNALS: Final = ("C_F_hat", "C_R_hat", "identification_used")
"""Signals an adaptive simulation adds: the estimates after each sample [N/rad] and
whether the sample updated them (1.0) or was skipped by a guard (0.0)."""

CONVERGENCE_BAND: Final = 0.05
"""Relative band of the reported convergence time: both estimates within 5 % of the
simulated machine's (small-slip) stiffnesses from then on."""


def check_maneuver_design(name: object) -> str:
    """Return ``name`` if it is a design of the study (exact match), else raise."""
    for d in MANEUVER_DESIGNS:
        if isinstance(name, str) and name == d:
            return d
    raise ParameterError(f"design = {name!r} is unknown; allowed: {', '.join(MANEUVER_DESIGNS)}")


@dataclass(frozen=True, eq=False)
class MachineSetup:
    """One design on the nonlinear machine at one speed.

    Attributes
    ----------
    design : str
        The design's name (one of :data:`MANEUVER_DESIGNS`).
    params : Parameters
        The machine.
    speed : float
        Constant forward speed [m/s].
    steering : str
        ``"fws-column"``, ``"rws-column"`` or ``"sbw"``.
    K : numpy.ndarray or None
        ``(4,)`` gain on ``[beta, r, phi_dot, phi]`` (``u = −K x`` [V]); None for the
        columns.
    tyre, actuator, convention : str
        Model options (see :func:`rwsteer.models.closed_loop.closed_loop_model`).
    inductance : bool
        Winding current with its inductance (a state) or quasi-static.
    tyre_scale : float
        Factor on the simulated machine's ``C_F`` and ``C_R`` (:attr:`machine`); the
        design uses ``params``.
    identification : IdentificationSettings or None
        Adaptive design (steer-by-wire only): the gain recomputed with identified
        cornering stiffnesses (module docstring); None: the fixed gain ``K``.
    region : PoleRegion
        Pole region of the designs that design for one (for the adaptive recomputation).
    """

    design: str
    params: Parameters
    speed: float
    steering: str
    K: FloatArray | None
    tyre: str
    actuator: str
    inductance: bool
    convention: str
    tyre_scale: float = 1.0
    identification: IdentificationSettings | None = None
    region: PoleRegion = DEFAULT_REGION

    @property
    def machine(self) -> Parameters:
        """The simulated machine: ``params`` with ``C_F`` and ``C_R`` times ``tyre_scale``."""
        if self.tyre_scale == 1.0:
            return self.params
        return self.params.replace(
            C_F=self.params.C_F * self.tyre_scale, C_R=self.params.C_R * self.tyre_scale
        )

    def model(self, hand: str) -> ClosedLoopModel:
        """The closed-loop model of this machine with the hand wheel driven by ``hand``."""
        return closed_loop_model(
            self.steering,
            tyre=self.tyre,
            actuator=self.actuator,
            hand=hand,
            inductance=self.inductance,
            convention=self.convention,
        )

    def values(self) -> FloatArray:
        """Values of the model's ``[v, p, K]`` (zeros for the gain of a column)."""
        K = np.zeros(4) if self.K is None else self.K
        return np.concatenate([[self.speed], self.machine.as_vector(), K])

    def options(self) -> dict[str, Any]:
        """JSON-ready description of the setup (without the parameters)."""
        return {
            "design": self.design,
            "speed": self.speed,
            "steering": self.steering,
            "gain": None if self.K is None else [float(k) for k in self.K],
            "gain_states": ["beta", "r", "phi_dot", "phi"],
            "tyre": self.tyre,
            "actuator": self.actuator if self.steering == "sbw" else None,
            "inductance": self.inductance if self.steering == "sbw" else None,
            "convention": self.convention,
            "tyre_scale": self.tyre_scale,
            "identification": (
                None if self.identification is None else self.identification.as_dict()
            ),
        }


def machine_setup(
    design_name: str,
    params: Parameters | None,
    speed: float,
    *,
    tyre: str = "magic",
    actuator: str = "servo",
    inductance: bool = True,
    convention: str = "iso",
    region: PoleRegion = DEFAULT_REGION,
    tyre_scale: float = 1.0,
    identification: IdentificationSettings | None = None,
) -> MachineSetup:
    """Resolve a design name to the machine and its gain at one speed.

    Parameters
    ----------
    design_name
        One of :data:`MANEUVER_DESIGNS`: ``"fws-column"``, ``"rws-column"`` or a design
        method (computed with :func:`rwsteer.design.design` at ``speed`` with its
        defaults, as the study computes it).
    params
        The machine; the reference machine when None.
    speed
        Forward speed [m/s], finite and > 0.
    tyre
        ``"magic"`` or ``"linear"``.
    actuator
        ``"servo"`` or ``"ideal"`` (the steer-by-wire machine's rear actuator).
    inductance
        Winding current with its inductance (default) or quasi-static.
    convention
        Rear-steering sign convention of the machine and the design.
    region
        Pole region of the designs that design for one (``optimal-damping``, ...).
    tyre_scale
        Factor > 0 on the simulated machine's ``C_F`` and ``C_R`` (a tyre change the
        design does not know of; the scaled values must be admissible).
    identification
        Make a steer-by-wire design adaptive (module docstring); refused for a column.
    """
    name = check_maneuver_design(design_name)
    P = (
        Parameters.reference()
        if params is None
        else _validate.instance("params", params, Parameters)
    )
    v = validate_speed(speed)
    conv = check_convention(convention)
    law = check_tyre(tyre)
    if not isinstance(actuator, str) or actuator not in ACTUATOR_MODELS:
        raise ParameterError(
            f"actuator = {actuator!r} is unknown; allowed: {', '.join(ACTUATOR_MODELS)}"
        )
    if not isinstance(inductance, bool | np.bool_):
        raise ParameterError(f"inductance = {inductance!r} is not allowed; allowed: True or False")
    scale = _validate.positive("tyre_scale", tyre_scale, meaning="factor on C_F and C_R")
    if identification is not None:
        _validate.instance("identification", identification, IdentificationSettings)
        if name in COLUMNS:
            raise ParameterError(
                f"identification does not apply to design {name!r} (a mechanical column has "
                "no controller); it applies to the steer-by-wire designs"
            )
    extra: dict[str, Any] = {
        "tyre_scale": scale,
        "identification": identification,
        "region": _validate.instance("region", region, PoleRegion),
    }
    if name in COLUMNS:
        setup = MachineSetup(name, P, v, name, None, law, actuator, bool(inductance), conv, **extra)
    else:
        method = check_method(name)
        result = design(method, P, [v], region=region, convention=conv)
        K = np.array(result.K[0], dtype=float)
        setup = MachineSetup(name, P, v, "sbw", K, law, actuator, bool(inductance), conv, **extra)
    try:
        setup.machine  # noqa: B018 - the scaled stiffnesses must be admissible
    except ParameterError as exc:
        raise ParameterError(f"tyre_scale = {scale!r} is not allowed: {exc}") from None
    return setup


@dataclass(frozen=True)
class Signals:
    """Named signals of one simulation on its output grid.

    Attributes
    ----------
    t : numpy.ndarray
        ``(T,)`` [s].
    values : dict
        Signal name to ``(T,)`` array; ``<name>_dot``, ``<name>_ddot`` and
        ``<name>_dddot`` are the exact time derivatives where they were asked for.
    """

    t: FloatArray
    values: Mapping[str, FloatArray] = field(default_factory=dict)

    def __getitem__(self, name: str) -> FloatArray:
        return self.values[name]

    def __contains__(self, name: object) -> bool:
        return name in self.values


def simulate(
    setup: MachineSetup,
    model: ClosedLoopModel,
    *,
    time: ca.SX,
    inputs: ca.SX,
    grid: ArrayLike,
    extra_states: Sequence[tuple[str, ca.SX, ca.SX, float]] = (),
    extra_outputs: Mapping[str, ca.SX] | None = None,
    parameters: Sequence[tuple[ca.SX, float]] = (),
    outputs: Sequence[str] = (),
    derivatives: Mapping[str, int] | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> Signals:
    """Integrate a manoeuvre from rest and return its signals on the grid.

    Parameters
    ----------
    setup
        The machine and its gain.
    model
        Its closed-loop model (:meth:`MachineSetup.model`).
    time
        The time symbol the manoeuvre's expressions use.
    inputs
        Expressions of the model's hand-wheel inputs ``model.w`` (same shape), in
        ``time``, the states and the parameters.
    grid
        Output times [s], increasing, starting at 0.
    extra_states
        ``(name, symbol, derivative, initial value)`` of states the manoeuvre adds (a
        driver, the path kinematics), appended after the model's.
    extra_outputs
        Further named output expressions.
    parameters
        ``(symbol, value)`` of the manoeuvre's own constants.
    outputs
        Names to return (model outputs, extra outputs or states); all model outputs
        and extra outputs when empty.
    derivatives
        Name to the order of exact time derivatives wanted (1 to 3), returned as
        ``<name>_dot``, ``<name>_ddot``, ``<name>_dddot``.
    rtol, atol
        CVODES tolerances.

    Raises
    ------
    SimulationError
        The integration failed or the machine spun out (``|β|`` beyond
        :data:`MAX_SIDESLIP`).
    """
    from ..errors import SimulationError

    extra = dict(extra_outputs or {})
    w = ca.vertcat(inputs)
    if w.shape != model.w.shape:
        raise ParameterError(f"inputs have shape {w.shape}; the model takes {model.w.shape}")
    x = ca.vertcat(model.x, *[s for _, s, _, _ in extra_states])
    f_model = ca.substitute(model.f, model.w, w)
    f = ca.vertcat(f_model, *[d for _, _, d, _ in extra_states])
    psyms = [s for s, _ in parameters]
    par = ca.vertcat(model.v, model.p, model.K, *psyms)
    pval = np.concatenate([setup.values(), [float(v) for _, v in parameters]])
    x0 = np.concatenate([np.zeros(model.x.numel()), [float(v0) for *_, v0 in extra_states]])
    t = np.asarray(grid, dtype=float)
    adaptive: dict[str, FloatArray] = {}
    if setup.identification is None:
        X = integrate(x, f, par, time, x0, t, pval, rtol=rtol, atol=atol)
        PV = np.tile(pval[:, None], (1, t.size))
    else:
        measured = ca.vertcat(*[model.output(n) for n in ("a_y", "r", "delta_R", "delta_F")])
        meas = ca.Function(
            "measured", [x, time, par], [ca.densify(ca.substitute(measured, model.w, w))]
        )
        X, PV, adaptive = _integrate_adaptive(
            setup, x, f, par, time, meas, x0, t, pval, rtol=rtol, atol=atol
        )
    names: dict[str, ca.SX] = {n: model.h[k] for k, n in enumerate(model.outputs)}
    names.update({n: e for n, e in extra.items()})
    names.update({n: s for n, s, _, _ in extra_states})
    wanted = list(outputs) if outputs else [*model.outputs, *extra]
    exprs: list[ca.SX] = []
    labels: list[str] = []
    orders = dict(derivatives or {})
    for n, k in orders.items():
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 3:
            raise ParameterError(f"derivatives[{n!r}] = {k!r}; allowed: 1, 2 or 3")
    for n in wanted:
        if n not in names:
            raise ParameterError(f"signal {n!r} is unknown; known: {', '.join(names)}")
        e = ca.substitute(names[n], model.w, w)
        exprs.append(e)
        labels.append(n)
        for k in range(1, orders.get(n, 0) + 1):
            e = ca.jtimes(e, x, f) + ca.jacobian(e, time)
            exprs.append(e)
            labels.append(n + DERIVATIVE_SUFFIXES[k - 1])
    fn = ca.Function("signals", [x, time, par], [ca.densify(ca.vertcat(*exprs))])
    T = t.size
    many = fn.map(T, "serial")
    Y = evaluate_dense(many, [X.T, t[None, :], PV])[0]
    beta = X[:, 0]
    if np.max(np.abs(beta)) > MAX_SIDESLIP:
        k = int(np.argmax(np.abs(beta) > MAX_SIDESLIP))
        raise SimulationError(
            f"the machine ({setup.design} at {setup.speed:g} m/s) spun out: the sideslip "
            f"angle passed {math.degrees(MAX_SIDESLIP):.0f} deg at t = {t[k]:.3g} s"
        )
    values = {n: np.asarray(Y[k], dtype=float) for k, n in enumerate(labels)}
    values.update(adaptive)
    return Signals(t=t, values=values)


def _integrate_adaptive(
    setup: MachineSetup,
    x: ca.SX,
    f: ca.SX,
    par: ca.SX,
    time: ca.SX,
    meas: ca.Function,
    x0: FloatArray,
    t: FloatArray,
    pval: FloatArray,
    *,
    rtol: float,
    atol: float,
) -> tuple[FloatArray, FloatArray, dict[str, FloatArray]]:
    """The adaptive loop (module docstring): blocks of ``gain_period``, the estimator at
    every sample, the gain recomputed between blocks.

    Returns the states ``(T, n)``, the parameter values of every sample ``(q, T)`` (the
    gain in use there) and the :data:`IDENTIFICATION_SIGNALS`.
    """
    settings = setup.identification
    if settings is None or setup.K is None:  # pragma: no cover - the caller checks
        raise ParameterError("an adaptive simulation needs a steer-by-wire design")
    dt = np.diff(t)
    if t.size < 2 or not np.allclose(dt, dt[0], rtol=1e-9, atol=0.0):
        raise ParameterError("an adaptive simulation needs a uniform output grid")
    step = float(dt[0])
    per_block = max(1, round(settings.gain_period / step))
    n_p = len(setup.params.as_vector())
    k_slice = slice(1 + n_p, 5 + n_p)  # the gain in [v, p, K, ...]
    T, n = t.size, x0.size
    X = np.zeros((T, n))
    X[0] = x0
    PV = np.tile(pval[:, None], (1, T))
    est = CorneringStiffnessEstimator(setup.params, step, settings=settings)
    C = np.zeros((T, 2))
    C_gain = np.zeros((T, 2))
    used = np.zeros(T)
    blocks: dict[int, tuple[BlockIntegrator, ca.Function]] = {}

    def block(m: int) -> tuple[BlockIntegrator, ca.Function]:
        if m not in blocks:
            offsets = step * np.arange(1, m + 1)
            blocks[m] = (
                BlockIntegrator(x, f, par, time, offsets, rtol=rtol, atol=atol),
                meas.map(m, "serial"),
            )
        return blocks[m]

    def observe(k: int, y: FloatArray) -> None:
        used[k] = est.update(float(y[0]), float(y[1]), float(y[2]), setup.speed, float(y[3]))
        C[k] = est.estimate

    p_now = pval.copy()
    gain_at = np.array(est.estimate)
    observe(0, evaluate_dense(meas, [x0, np.array([t[0]]), p_now])[0][:, 0])
    C_gain[0] = gain_at
    k = 0
    while k < T - 1:
        m = min(per_block, T - 1 - k)
        integ, meas_map = block(m)
        Xb = integ(X[k], p_now, float(t[k]))
        X[k + 1 : k + m + 1] = Xb
        PV[:, k : k + m + 1] = p_now[:, None]
        Yb = evaluate_dense(
            meas_map, [Xb.T, t[None, k + 1 : k + m + 1], np.tile(p_now[:, None], (1, m))]
        )[0]
        for j in range(m):
            observe(k + 1 + j, Yb[:, j])
            C_gain[k + 1 + j] = gain_at
        k += m
        if k < T - 1:
            now = np.array(est.estimate)
            if np.max(np.abs(now / gain_at - 1.0)) > settings.gain_tolerance:
                p_now = p_now.copy()
                p_now[k_slice] = identified_gain(
                    check_method(setup.design),
                    setup.params,
                    setup.speed,
                    float(now[0]),
                    float(now[1]),
                    region=setup.region,
                    convention=setup.convention,
                )
                gain_at = now
                C_gain[k] = gain_at
    signals = {
        "C_F_hat": C[:, 0],
        "C_R_hat": C[:, 1],
        "identification_used": used,
        "gain_C_F_hat": C_gain[:, 0],
        "gain_C_R_hat": C_gain[:, 1],
    }
    return X, PV, signals


def identification_summary(
    setup: MachineSetup, signals: Signals, window: tuple[float, float] | None = None
) -> dict[str, Any] | None:
    """What the estimator of an adaptive simulation found (None without identification).

    Parameters
    ----------
    setup
        The machine (its :attr:`MachineSetup.machine` stiffnesses are the truth: the
        small-slip slopes of the simulated tyres).
    signals
        The simulation's signals (with :data:`IDENTIFICATION_SIGNALS`).
    window
        ``(start, end)`` [s] of a measured stretch: the estimates' largest relative
        change inside it is reported (how much the gain still moved while measuring).

    Returns
    -------
    dict or None
        ``C_F_hat``, ``C_R_hat`` (final) [N/rad], ``C_F``, ``C_R`` (the machine's)
        [N/rad], ``error_F``, ``error_R`` (final relative errors) [%],
        ``convergence_time`` [s] (both within :data:`CONVERGENCE_BAND` from then on;
        None when they are not at the end), ``used_fraction`` (samples that updated the
        estimate), ``gain_updates`` (recomputations of the gain) and
        ``window_change`` [%] (None without ``window``).
    """
    if setup.identification is None:
        return None
    truth = setup.machine
    t = signals.t
    CF, CR = signals["C_F_hat"], signals["C_R_hat"]
    gF = signals["gain_C_F_hat"]
    change = None
    if window is not None:
        inside = (t >= window[0]) & (t <= window[1])
        if inside.any():
            change = 100.0 * max(
                float(np.ptp(CF[inside]) / CF[inside][-1]),
                float(np.ptp(CR[inside]) / CR[inside][-1]),
            )
    return {
        "C_F_hat": float(CF[-1]),
        "C_R_hat": float(CR[-1]),
        "C_F": truth.C_F,
        "C_R": truth.C_R,
        "error_F": 100.0 * (float(CF[-1]) / truth.C_F - 1.0),
        "error_R": 100.0 * (float(CR[-1]) / truth.C_R - 1.0),
        "convergence_time": convergence_time(t, [CF, CR], [truth.C_F, truth.C_R], CONVERGENCE_BAND),
        "used_fraction": float(np.mean(signals["identification_used"])),
        "gain_updates": int(np.count_nonzero(np.diff(gF))),
        "window_change": change,
    }


def write_maneuver(
    out_dir: str | Path,
    *,
    name: str,
    figure: str,
    doc: Mapping[str, Any],
    plot: Callable[[], Any],
    formats: Sequence[str],
    force: bool,
) -> list[Path]:
    """Write one manoeuvre's ``<name>.json`` (``doc``), ``<name>.csv`` (its ``"series"``
    as columns) and the figure ``<figure>.<fmt>`` of ``plot`` for each format, staged and
    moved into place together; returns the written paths, sorted."""
    series = doc["series"]
    header = list(series)
    figs = render_figure(plot, formats) if formats else {}
    with staged_output_dir(out_dir, force=force) as stage:
        write_json(stage / f"{name}.json", doc)
        write_csv(stage / f"{name}.csv", header, zip(*(series[h] for h in header), strict=True))
        for fmt, data in figs.items():
            write_bytes(stage / f"{figure}.{fmt}", data)
        names = sorted(p.name for p in stage.iterdir())
    return [Path(out_dir) / n for n in names]
