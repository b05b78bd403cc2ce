"""The nonlinear machine in closed loop: chassis, steering, haptic drive, rear servo, limits.

:func:`closed_loop_model` builds, as CasADi SX expressions, the machine that the linear
systems of :mod:`rwsteer.models.symbolic` linearise, without their small-signal
assumptions:

* **chassis** — the nonlinear single-track model of :mod:`rwsteer.models.nonlinear`
  (finite angles; magic-formula tyres, or linear tyres ``F = C α`` on the same finite
  slip angles);
* **steering** — ``"fws-column"`` / ``"rws-column"``: the mechanical column steering the
  front / rear axle, the aligning moment ``−t F`` of the (nonlinear) tyre force felt
  through ``i_ST``; ``"sbw"``: the steer-by-wire machine, the hand wheel on the haptic
  motor's shaft and the rear wheels driven by a position servo;
* **haptic drive** (``"sbw"``) — the controller ``u_c = −K x_d`` on the design states
  ``x_d = [β, r, φ̇, φ]`` (any design of :func:`rwsteer.design.design`, ``K`` given), the
  drive's current limiter, the supply voltage limit, the winding with its inductance
  ``L di/dt = u − R i − K_B φ̇`` (or, ``inductance=False``, the quasi-static current of
  ``sbw``);
* **rear servo** (``"sbw"``) — ``actuator="servo"``: the second-order position loop of
  ``sbw-actuator`` written as a position loop around a velocity loop,
  ``δ̈_R = 2 ζ_A ω_A (sat(ω_A/(2 ζ_A) · (sat(δ_c) − δ_R), rate_A) − δ̇_R)``, which is
  ``ω_A² (δ_c − δ_R) − 2 ζ_A ω_A δ̇_R`` while no limit acts; the angle limit acts on
  the command, the rate limit on the velocity demand (a valve-flow limit: the wheels
  approach the limited rate with the velocity loop's time constant ``1/(2 ζ_A ω_A)``).
  ``actuator="ideal"``: ``δ_R = sat(δ_c, angle_A)`` (no dynamics, no rate limit).

The hand wheel is driven either by the driver's torque ``τ_D`` (``hand="torque"``: the
hand wheel's angle and rate are states) or by an imposed angle (``hand="angle"``, a
steering robot: ``θ, θ̇, θ̈`` are inputs and ``τ_D`` is the torque the robot needs, an
output).

Saturations
-----------
Every limit is the C² saturation :func:`soft_saturation`: exactly the identity while
``|x| ≤ 0.95 L`` (:data:`SATURATION_KNEE`), then a ``tanh`` blend that approaches
``± L``. So with every signal inside 95 % of its limit the model *is* the unsaturated
one (no approximation at small amplitude), and the right-hand side stays twice
continuously differentiable, which CVODES's error control needs (no events, no
restarts). A limit is counted as active while its argument exceeds the knee. The four
limits, with their arguments (outputs ``sat_*`` are ``|argument| / limit``):

* ``current``: the drive's current limiter keeps the winding's steady current within
  ``± I_max``: ``u₁ = K_B φ̇ + sat(u_c − K_B φ̇, R I_max)``. With the inductance,
  ``L di/dt = R (i* − i)`` with ``|i*| ≤ I_max``, so ``|i| ≤ I_max`` holds at all times
  (once it holds at the start) while the supply limit below does not act;
* ``voltage``: ``u = sat(u₁, U_max)``;
* ``angle``: the rear servo's command ``sat(δ_c, angle_A)``;
* ``rate``: its velocity demand ``sat(·, rate_A)``.

The columns have no limits (their steering is mechanical).

:func:`integrate` integrates any such model (with the caller's extra states, e.g. a
driver) with CVODES (:func:`casadi.integrator`) on an output grid; :class:`BlockIntegrator`
builds the integrator once for a short block of output times and restarts it from any
state and start time (a sampled controller changing its gain between blocks).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any, Final, Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import SimulationError
from ._casadi_call import evaluate_dense
from .nonlinear import check_tyre, nonlinear_chassis
from .parameters import ParameterError
from .symbolic import check_convention, parameter_symbols, rear_steer_sign

__all__ = [
    "ACTUATOR_MODELS",
    "HAND_INPUTS",
    "SATURATIONS",
    "SATURATION_KNEE",
    "STEERINGS",
    "ActuatorModel",
    "BlockIntegrator",
    "ClosedLoopModel",
    "HandInput",
    "SimulationError",
    "Steering",
    "closed_loop_model",
    "integrate",
    "soft_saturation",
]

FloatArray = NDArray[np.float64]

Steering = Literal["fws-column", "rws-column", "sbw"]
"""Steering of the simulated machine: a mechanical column (front or rear) or steer-by-wire."""

STEERINGS: Final[tuple[Steering, ...]] = ("fws-column", "rws-column", "sbw")

ActuatorModel = Literal["servo", "ideal"]
"""Rear actuator of the steer-by-wire machine: the second-order servo or an ideal one."""

ACTUATOR_MODELS: Final[tuple[ActuatorModel, ...]] = ("servo", "ideal")

HandInput = Literal["torque", "angle"]
"""What drives the hand wheel: the driver's torque, or an imposed angle (steering robot)."""

HAND_INPUTS: Final[tuple[HandInput, ...]] = ("torque", "angle")

SATURATION_KNEE: Final = 0.95
"""Fraction of a limit up to which :func:`soft_saturation` is exactly the identity."""

SATURATIONS: Final = ("voltage", "current", "angle", "rate")
"""Names of the limits (outputs ``sat_<name>``), steer-by-wire only; ``angle`` and
``rate`` are the rear servo's (``rate`` only with ``actuator="servo"``)."""

GAIN_STATES: Final = ("beta", "r", "phi_dot", "phi")
"""State order of the gain ``K`` the steer-by-wire model takes (the ``sbw`` design states)."""


def soft_saturation(x: Any, limit: Any, knee: float = SATURATION_KNEE) -> Any:
    """C² saturation: ``x`` while ``|x| ≤ knee·L``, then ``± (knee·L + w tanh((|x| − knee·L)/w))``.

    ``w = (1 − knee) L``, so the output approaches ``± L`` and never reaches it; value,
    slope (1) and curvature (0) are continuous at the knee. Works on CasADi SX/MX
    expressions and on numpy arrays (elementwise).

    Parameters
    ----------
    x
        Signal (any unit).
    limit
        Limit ``L`` > 0, same unit.
    knee
        Linear fraction of the limit, in (0, 1).
    """
    width = (1.0 - knee) * limit
    edge = knee * limit
    if isinstance(x, ca.SX | ca.MX | ca.DM):
        mag = ca.fabs(x)
        soft = ca.sign(x) * (edge + width * ca.tanh((mag - edge) / width))
        return ca.if_else(mag <= edge, x, soft)
    arr = np.asarray(x, dtype=float)
    mag = np.abs(arr)
    with np.errstate(over="ignore"):
        soft = np.sign(arr) * (edge + width * np.tanh((mag - edge) / width))
    return np.where(mag <= edge, arr, soft)


@dataclass(frozen=True, eq=False)
class ClosedLoopModel:
    """Symbolic nonlinear closed-loop machine ``ẋ = f(x, w; v, p, K)``, ``y = h(x, w; v, p, K)``.

    Attributes
    ----------
    steering, tyre, actuator, hand, convention : str
        How it was built (see :func:`closed_loop_model`).
    inductance : bool
        Winding current as a state (``L di/dt``) rather than quasi-static.
    states : tuple of str
        Names of ``x`` in order.
    inputs : tuple of str
        Names of ``w``: ``("tau_D",)`` or ``("theta", "theta_dot", "theta_ddot")``.
    outputs : tuple of str
        Names of ``y`` in order (units as the states; ``sat_*`` are ratios to the limit).
    x, w, v, p, K : casadi.SX
        States, hand-wheel inputs, speed [m/s], parameters (``Parameters.symbols()``
        order), gain ``(4,)`` on :data:`GAIN_STATES` (``u_c = −K x_d`` [V]; unused by
        the columns).
    f, h : casadi.SX
        State derivative and outputs.
    """

    steering: str
    tyre: str
    actuator: str
    hand: str
    convention: str
    inductance: bool
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    x: ca.SX
    w: ca.SX
    v: ca.SX
    p: ca.SX
    K: ca.SX
    f: ca.SX
    h: ca.SX

    def output(self, name: str) -> ca.SX:
        """The output expression called ``name``."""
        try:
            return self.h[self.outputs.index(name)]
        except ValueError:
            raise ParameterError(
                f"output {name!r} is not in this model; outputs: {', '.join(self.outputs)}"
            ) from None

    @property
    def limits(self) -> tuple[str, ...]:
        """The limits this model has (names of :data:`SATURATIONS`)."""
        return tuple(n for n in SATURATIONS if f"sat_{n}" in self.outputs)


def _choice(name: str, value: object, allowed: tuple[str, ...]) -> str:
    for a in allowed:
        if isinstance(value, str) and value == a:
            return a
    raise ParameterError(f"{name} = {value!r} is unknown; allowed: {', '.join(allowed)}")


def closed_loop_model(
    steering: str,
    *,
    tyre: str = "magic",
    actuator: str = "servo",
    hand: str = "torque",
    inductance: bool = True,
    convention: str = "iso",
) -> ClosedLoopModel:
    """Build the nonlinear closed-loop machine (cached per combination of options).

    Parameters
    ----------
    steering
        ``"fws-column"``, ``"rws-column"`` or ``"sbw"`` (:data:`STEERINGS`).
    tyre
        ``"magic"`` (default) or ``"linear"``.
    actuator
        ``"servo"`` (default) or ``"ideal"``: the rear actuator of ``"sbw"`` (ignored
        by the columns).
    hand
        ``"torque"`` (default: the driver's torque ``tau_D`` is the input) or
        ``"angle"`` (the hand-wheel angle and its two derivatives are inputs, the
        torque an output).
    inductance
        Winding current as a state (default) or quasi-static (``"sbw"`` only).
    convention
        Rear-steering sign convention, ``"iso"`` or ``"paper"``.

    Returns
    -------
    ClosedLoopModel
        States in the order ``[beta, r]``, then ``[theta_dot, theta]`` (columns) or
        ``[phi_dot, phi]`` (``"sbw"``) with ``hand="torque"``, then ``i`` (``"sbw"``
        with inductance), then ``[delta_R, delta_R_dot]`` (the servo). Outputs
        ``beta, r, a_y, alpha_F, alpha_R, delta_F, delta_R, theta, theta_dot, tau_D``
        and for ``"sbw"`` also ``u_c, u, i, delta_c, delta_R_dot`` and the ``sat_*``
        ratios.
    """
    if not isinstance(inductance, bool | np.bool_):
        raise ParameterError(f"inductance = {inductance!r} is not allowed; allowed: True or False")
    return _build(
        _choice("steering", steering, STEERINGS),
        check_tyre(tyre),
        _choice("actuator", actuator, ACTUATOR_MODELS),
        _choice("hand", hand, HAND_INPUTS),
        bool(inductance),
        check_convention(convention),
    )


@cache
def _build(
    steering: str, tyre: str, actuator: str, hand: str, inductance: bool, convention: str
) -> ClosedLoopModel:
    p, P = parameter_symbols()
    v = ca.SX.sym("v")
    K = ca.SX.sym("K", len(GAIN_STATES))
    beta, r = ca.SX.sym("beta"), ca.SX.sym("r")
    states: list[str] = ["beta", "r"]
    xs: list[ca.SX] = [beta, r]
    s_R = rear_steer_sign(convention)
    sbw = steering == "sbw"
    # hand wheel: angle theta and rate at the hand wheel
    if hand == "torque":
        tau_D = ca.SX.sym("tau_D")
        w = tau_D
        inputs: tuple[str, ...] = ("tau_D",)
        if sbw:
            phi_dot, phi = ca.SX.sym("phi_dot"), ca.SX.sym("phi")
            states += ["phi_dot", "phi"]
            xs += [phi_dot, phi]
            theta, theta_dot = phi / P["i_H"], phi_dot / P["i_H"]
        else:
            theta_dot, theta = ca.SX.sym("theta_dot"), ca.SX.sym("theta")
            states += ["theta_dot", "theta"]
            xs += [theta_dot, theta]
        theta_ddot = ca.SX(0)  # not used: the hand wheel's acceleration follows from f
    else:
        theta, theta_dot, theta_ddot = (
            ca.SX.sym("theta"),
            ca.SX.sym("theta_dot"),
            ca.SX.sym("theta_ddot"),
        )
        w = ca.vertcat(theta, theta_dot, theta_ddot)
        inputs = ("theta", "theta_dot", "theta_ddot")
        phi, phi_dot = P["i_H"] * theta, P["i_H"] * theta_dot
    extra: dict[str, ca.SX] = {}
    rhs: dict[str, ca.SX] = {}
    zero = ca.SX(0)

    if sbw:
        # controller and drive
        u_c = -(K[0] * beta + K[1] * r + K[2] * phi_dot + K[3] * phi)
        e_B = P["K_B"] * phi_dot
        current_arg = u_c - e_B
        u_1 = e_B + soft_saturation(current_arg, P["R"] * P["I_max"])
        u = soft_saturation(u_1, P["U_max"])
        if inductance:
            cur = ca.SX.sym("i")
            states.append("i")
            xs.append(cur)
            rhs["i"] = (u - P["R"] * cur - e_B) / P["L"]
        else:
            cur = (u - e_B) / P["R"]
        # rear servo
        delta_c = s_R * theta / P["i_S"]
        command = soft_saturation(delta_c, P["angle_A"])
        if actuator == "servo":
            dR, dR_dot = ca.SX.sym("delta_R"), ca.SX.sym("delta_R_dot")
            states += ["delta_R", "delta_R_dot"]
            xs += [dR, dR_dot]
            wA, zA = P["omega_A"], P["zeta_A"]
            demand = wA / (2.0 * zA) * (command - dR)
            rhs["delta_R"] = dR_dot
            rhs["delta_R_dot"] = 2.0 * zA * wA * (soft_saturation(demand, P["rate_A"]) - dR_dot)
            extra["sat_rate"] = ca.fabs(demand) / P["rate_A"]
        else:
            dR, dR_dot = command, zero
        dF = zero
        extra.update(
            u_c=u_c,
            u=u,
            i=cur,
            delta_c=delta_c,
            delta_R_dot=dR_dot,
            sat_voltage=ca.fabs(u_1) / P["U_max"],
            sat_current=ca.fabs(current_arg) / (P["R"] * P["I_max"]),
            sat_angle=ca.fabs(delta_c) / P["angle_A"],
        )
        ch = nonlinear_chassis(P, beta, r, v, dF, dR, tyre=tyre)
        # motor shaft, the hand wheel riding on it through the belt
        J = P["J_H"] + P["J_S"] / P["i_H"] ** 2
        Kv = P["K_F"] + P["d_S"] / P["i_H"] ** 2
        if hand == "torque":
            rhs["phi_dot"] = (P["K_M"] * cur - Kv * phi_dot + tau_D / P["i_H"]) / J
            rhs["phi"] = phi_dot
        else:
            phi_ddot = P["i_H"] * theta_ddot
            tau_D = P["i_H"] * (J * phi_ddot + Kv * phi_dot - P["K_M"] * cur)
    else:
        sign = 1.0 if steering == "fws-column" else s_R
        delta = sign * theta / P["i_S"]
        dF, dR = (delta, zero) if steering == "fws-column" else (zero, delta)
        ch = nonlinear_chassis(P, beta, r, v, dF, dR, tyre=tyre)
        steered_force = ch.F_F if steering == "fws-column" else ch.F_R
        # aligning moment -t F about the steer axis, felt as sign * M / i_ST
        tau_AL = sign * P["t"] * steered_force / P["i_ST"]
        if hand == "torque":
            rhs["theta_dot"] = (-P["d_S"] * theta_dot + tau_D - tau_AL) / P["J_S"]
            rhs["theta"] = theta_dot
        else:
            tau_D = P["J_S"] * theta_ddot + P["d_S"] * theta_dot + tau_AL
    rhs["beta"] = ch.beta_dot
    rhs["r"] = ch.r_dot
    x = ca.vertcat(*xs)
    f = ca.vertcat(*[rhs[n] for n in states])
    outs: dict[str, ca.SX] = {
        "beta": beta,
        "r": r,
        "a_y": ch.a_y,
        "alpha_F": ch.alpha_F,
        "alpha_R": ch.alpha_R,
        "delta_F": dF,
        "delta_R": dR,
        "theta": theta,
        "theta_dot": theta_dot,
        "tau_D": tau_D,
        **extra,
    }
    return ClosedLoopModel(
        steering=steering,
        tyre=tyre,
        actuator=actuator if sbw else "ideal",
        hand=hand,
        convention=convention,
        inductance=inductance and sbw,
        states=tuple(states),
        inputs=inputs,
        outputs=tuple(outs),
        x=x,
        w=w,
        v=v,
        p=p,
        K=K,
        f=f,
        h=ca.vertcat(*outs.values()),
    )


def integrate(
    x: ca.SX,
    ode: ca.SX,
    parameters: ca.SX,
    time: ca.SX,
    x0: ArrayLike,
    grid: ArrayLike,
    values: ArrayLike,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 500_000,
) -> FloatArray:
    """Integrate ``ẋ = ode(x, t; parameters)`` with CVODES and return the states on a grid.

    Parameters
    ----------
    x, ode
        State symbols ``(n,)`` and their derivatives (SX expressions in ``x``, ``time``
        and ``parameters``).
    parameters
        Symbols of the constants, ``(q,)``.
    time
        The time symbol (it need not appear in ``ode``).
    x0
        Initial state ``(n,)`` at ``grid[0]``.
    grid
        Increasing output times [s], ``(T,)`` with ``T >= 2``.
    values
        Values of ``parameters``, ``(q,)``.
    rtol, atol
        CVODES relative and absolute tolerances (states in SI units).
    max_steps
        CVODES step limit per output interval.

    Returns
    -------
    numpy.ndarray
        ``(T, n)``: the states at every grid time (``x0`` first).

    Raises
    ------
    SimulationError
        CVODES failed (too much work, a non-finite right-hand side) or the states are not
        finite.
    """
    t = np.asarray(grid, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0) or not np.all(np.isfinite(t)):
        raise ParameterError("grid must hold at least two increasing finite times [s]")
    dae = {"x": x, "p": parameters, "t": time, "ode": ode}
    opts = {
        "abstol": atol,
        "reltol": rtol,
        "max_num_steps": max_steps,
        "show_eval_warnings": False,
        "error_on_fail": True,
    }
    try:
        F = ca.integrator("closed_loop", "cvodes", dae, float(t[0]), t[1:].tolist(), opts)
    except RuntimeError as exc:  # pragma: no cover - a malformed model is a bug
        raise SimulationError(f"could not build the integrator: {_first_line(exc)}") from None
    start = np.asarray(x0, dtype=float).reshape(-1)
    args: list[Any] = []
    for k in range(F.n_in()):
        name = F.name_in(k)
        if name == "x0":
            args.append(start)
        elif name == "p":
            args.append(np.asarray(values, dtype=float).reshape(-1))
        else:
            args.append(np.zeros(F.size_in(k)))
    try:
        xf = evaluate_dense(F, args)[F.index_out("xf")]
    except RuntimeError as exc:
        raise SimulationError(
            f"the integrator (CVODES) failed: {_first_line(exc)}; the closed loop may "
            "diverge (an unstable design, actuator or speed)"
        ) from None
    out = np.vstack([start[None, :], np.asarray(xf, dtype=float).T])
    if not np.all(np.isfinite(out)):
        raise SimulationError("the simulation produced non-finite states: the closed loop diverged")
    return out


class BlockIntegrator:
    """CVODES over one block of output times, built once and restarted from any state.

    ``ẋ = ode(x, t; parameters)`` integrated from ``(t₀, x₀)`` to ``t₀ + offsets``: the
    integrator is built for the block ``[0, offsets[-1]]`` with the start time ``t₀`` as
    an extra parameter (``ode`` is evaluated at ``t₀ + s``), so a loop over blocks pays
    the construction once. Use it where the parameters change between blocks (a gain
    recomputed by an adaptive controller); :func:`integrate` for one run.

    Parameters
    ----------
    x, ode, parameters, time
        As for :func:`integrate`.
    offsets
        Increasing output offsets ``> 0`` [s] from the block's start, ``(m,)``.
    rtol, atol, max_steps
        As for :func:`integrate` (the step limit per output interval).
    """

    def __init__(
        self,
        x: ca.SX,
        ode: ca.SX,
        parameters: ca.SX,
        time: ca.SX,
        offsets: ArrayLike,
        *,
        rtol: float = 1e-10,
        atol: float = 1e-12,
        max_steps: int = 500_000,
    ) -> None:
        s = np.asarray(offsets, dtype=float).reshape(-1)
        if s.size < 1 or not s[0] > 0.0 or not np.all(np.diff(s) > 0) or not np.all(np.isfinite(s)):
            raise ParameterError("offsets must hold at least one increasing finite time > 0 [s]")
        start = ca.SX.sym("block_start")
        dae = {
            "x": x,
            "p": ca.vertcat(parameters, start),
            "t": time,
            "ode": ca.substitute(ode, time, time + start),
        }
        opts = {
            "abstol": atol,
            "reltol": rtol,
            "max_num_steps": max_steps,
            "show_eval_warnings": False,
            "error_on_fail": True,
        }
        try:
            self._F = ca.integrator("closed_loop_block", "cvodes", dae, 0.0, s.tolist(), opts)
        except RuntimeError as exc:  # pragma: no cover - a malformed model is a bug
            raise SimulationError(f"could not build the integrator: {_first_line(exc)}") from None
        self._n = int(x.numel())
        self._q = int(parameters.numel())
        self.offsets = s

    def __call__(self, x0: ArrayLike, values: ArrayLike, start: float) -> FloatArray:
        """The states at ``start + offsets``, ``(m, n)``, from ``x0`` at ``start``.

        Raises
        ------
        SimulationError
            CVODES failed or the states are not finite.
        """
        F = self._F
        x = np.asarray(x0, dtype=float).reshape(-1)
        p = np.concatenate([np.asarray(values, dtype=float).reshape(-1), [float(start)]])
        if x.size != self._n or p.size != self._q + 1:
            raise ParameterError(
                f"x0 has {x.size} entries and values {p.size - 1}; allowed: {self._n} and {self._q}"
            )
        args: list[Any] = []
        for k in range(F.n_in()):
            name = F.name_in(k)
            args.append(x if name == "x0" else p if name == "p" else np.zeros(F.size_in(k)))
        try:
            xf = evaluate_dense(F, args)[F.index_out("xf")]
        except RuntimeError as exc:
            raise SimulationError(
                f"the integrator (CVODES) failed after t = {start:.6g} s: {_first_line(exc)}; "
                "the closed loop may diverge (an unstable design, actuator or speed)"
            ) from None
        out = np.asarray(xf, dtype=float).T
        if not np.all(np.isfinite(out)):
            raise SimulationError(
                f"the simulation produced non-finite states after t = {start:.6g} s: the "
                "closed loop diverged"
            )
        return out


def _first_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:300]
