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
from ..design.methods import check_method, design
from ..design.regions import DEFAULT_REGION, PoleRegion
from ..models._casadi_call import evaluate_dense
from ..models.closed_loop import (
    ACTUATOR_MODELS,
    ClosedLoopModel,
    closed_loop_model,
    integrate,
)
from ..models.nonlinear import check_tyre
from ..models.parameters import ParameterError, Parameters, validate_speed
from ..models.symbolic import check_convention
from .catalog import COLUMNS, DESIGNS

__all__ = [
    "MANEUVER_DESIGNS",
    "MachineSetup",
    "Signals",
    "check_maneuver_design",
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
        return np.concatenate([[self.speed], self.params.as_vector(), K])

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
    if name in COLUMNS:
        return MachineSetup(name, P, v, name, None, law, actuator, bool(inductance), conv)
    method = check_method(name)
    result = design(method, P, [v], region=region, convention=conv)
    K = np.array(result.K[0], dtype=float)
    return MachineSetup(name, P, v, "sbw", K, law, actuator, bool(inductance), conv)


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
    X = integrate(x, f, par, time, x0, t, pval, rtol=rtol, atol=atol)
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
    Y = evaluate_dense(many, [X.T, t[None, :], np.tile(pval[:, None], (1, T))])[0]
    beta = X[:, 0]
    if np.max(np.abs(beta)) > MAX_SIDESLIP:
        k = int(np.argmax(np.abs(beta) > MAX_SIDESLIP))
        raise SimulationError(
            f"the machine ({setup.design} at {setup.speed:g} m/s) spun out: the sideslip "
            f"angle passed {math.degrees(MAX_SIDESLIP):.0f} deg at t = {t[k]:.3g} s"
        )
    return Signals(t=t, values={n: np.asarray(Y[k], dtype=float) for k, n in enumerate(labels)})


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
