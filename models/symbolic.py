"""Symbolic (CasADi SX) equations of motion and their exact linearisation.

Every system is written once as first-order equations ``ẋ = f(x, u; v, p)`` and
outputs ``y = h(x, u; v, p)`` built from physical building blocks (tyre forces,
rigid-body chassis, steering linkage, hand wheel on the motor shaft, motor
windings). The matrices ``A, B, C, D`` are the CasADi Jacobians of ``f`` and
``h`` at the origin, wrapped in named :class:`casadi.Function` objects
``<system>_linearization(v, p) -> (A, B, C, D)``. No finite differences anywhere.

Sign conventions (ISO 8855, stated once here and used throughout)
-----------------------------------------------------------------
* Axes x forward, y left, z up; sideslip ``β``, yaw rate ``r``, steering angles and the
  hand-wheel angle ``θ`` positive counter-clockwise (to the left) seen from above / from
  the driver.
* Slip angles ``α_F = δ_F − β − a r / v`` and ``α_R = δ_R − β + b r / v``; lateral axle
  forces ``F = C α`` with positive cornering stiffness.
* The aligning moment about a steer axis is ``−t F`` (it turns the wheel back).
* A driver turning the hand wheel left (``θ > 0``) wants the machine to turn left. Front
  steering: ``δ_F = +θ / i_S``. Rear steering, convention ``"iso"`` (the default):
  ``δ_R = −θ / i_S``. Convention ``"paper"`` reproduces the printed matrices of
  Kis & Jánosi (2011), ``δ_R = +θ / i_S``; both describe the same machine under
  ``θ → −θ`` (and the driver torque ``τ_D → −τ_D``), so the poles are identical.
* Torques felt at the hand wheel follow from the linkage by virtual work: a kingpin
  moment ``M`` gives ``M · sign(dδ/dθ) / i_ST`` at the hand wheel (torque ratio ``i_ST``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Final, Literal, get_args

import casadi as ca

from .parameters import ParameterError, Parameters

__all__ = [
    "CONVENTIONS",
    "SYSTEMS",
    "Convention",
    "SymbolicSystem",
    "SystemName",
    "check_convention",
    "check_system",
    "parameter_symbols",
    "symbolic_system",
]

SystemName = Literal[
    "bicycle",
    "fws-column",
    "rws-column",
    "motor",
    "motor-reduced",
    "sbw",
    "sbw-full",
    "sbw-actuator",
]
"""Names of the linear systems (the ``--system`` choices of ``rwsteer linearize``)."""

SYSTEMS: Final[tuple[SystemName, ...]] = get_args(SystemName)

Convention = Literal["iso", "paper"]
"""Rear-steering sign convention: ``"iso"`` is ``δ_R = −θ/i_S``, ``"paper"`` is ``δ_R = +θ/i_S``."""

CONVENTIONS: Final[tuple[str, ...]] = get_args(Convention)

STATE_UNITS: Final[dict[str, str]] = {
    "beta": "rad",
    "r": "rad/s",
    "theta_dot": "rad/s",
    "theta": "rad",
    "phi_dot": "rad/s",
    "phi": "rad",
    "i": "A",
    "delta_F": "rad",
    "delta_R": "rad",
    "delta_R_dot": "rad/s",
    "tau_D": "N m",
    "u": "V",
    "a_y": "m/s^2",
    "alpha_F": "rad",
    "alpha_R": "rad",
}
"""Units of every state, input and output name used by the systems."""


def check_system(name: object) -> str:
    """Return ``name`` if it is a known system, else raise :class:`ParameterError`."""
    if not isinstance(name, str) or name not in SYSTEMS:
        raise ParameterError(f"system {name!r} is unknown; allowed: {', '.join(SYSTEMS)}")
    return name


def check_convention(convention: object) -> Convention:
    """Return ``convention`` if it is ``"iso"`` or ``"paper"`` (exact match), else raise."""
    for c in get_args(Convention):
        if isinstance(convention, str) and convention == c:
            out: Convention = c
            return out
    raise ParameterError(f"convention {convention!r} is unknown; allowed: {', '.join(CONVENTIONS)}")


def rear_steer_sign(convention: str) -> float:
    """``dδ_R/dθ · i_S``: −1 for ``"iso"`` (rear wheels opposite), +1 for ``"paper"``."""
    return -1.0 if check_convention(convention) == "iso" else 1.0


@dataclass(frozen=True, eq=False)
class SymbolicSystem:
    """Symbolic first-order model ``ẋ = f(x, u; v, p)``, ``y = h(x, u; v, p)``.

    Attributes
    ----------
    name : str
        System name, one of :data:`SYSTEMS`.
    convention : str
        Rear-steering sign convention used to build it.
    states, inputs, outputs : tuple of str
        Names in vector order (units in :data:`STATE_UNITS`).
    x, u, v, p : casadi.SX
        Symbols: state (n,), input (m,), forward speed (scalar, m/s) and the parameter
        vector in :meth:`Parameters.symbols` order.
    f, h : casadi.SX
        State derivative and outputs.
    """

    name: str
    convention: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    x: ca.SX
    u: ca.SX
    v: ca.SX
    p: ca.SX
    f: ca.SX
    h: ca.SX

    @property
    def ident(self) -> str:
        """C identifier form of the name (``rws-column`` → ``rws_column``)."""
        return self.name.replace("-", "_")

    def dynamics(self) -> ca.Function:
        """Named function ``<system>_dynamics(x, u, v, p) -> (xdot, y)``."""
        return ca.Function(
            f"{self.ident}_dynamics",
            [self.x, self.u, self.v, self.p],
            [ca.densify(self.f), ca.densify(self.h)],
            ["x", "u", "v", "p"],
            ["xdot", "y"],
        )

    def linearization(self) -> ca.Function:
        """Named function ``<system>_linearization(v, p) -> (A, B, C, D)``.

        The Jacobians ``∂f/∂x, ∂f/∂u, ∂h/∂x, ∂h/∂u`` are taken symbolically with
        :func:`casadi.jacobian` and evaluated at ``x = 0, u = 0`` (straight running).
        """
        return _linearization_function(self.name, self.convention)

    def depends_on(self) -> tuple[str, ...]:
        """Parameter symbols that appear in ``f`` or ``h`` (the parameters it uses)."""
        expr = ca.vertcat(self.f, self.h)
        names = Parameters.symbols()
        return tuple(n for k, n in enumerate(names) if ca.depends_on(expr, self.p[k]))


def parameter_symbols() -> tuple[ca.SX, dict[str, ca.SX]]:
    """A fresh CasADi parameter vector and a ``{symbol: element}`` view of it."""
    names = Parameters.symbols()
    p = ca.SX.sym("p", len(names))
    return p, {n: p[k] for k, n in enumerate(names)}


# ---------------------------------------------------------------- building blocks
def _axle_forces(
    P: dict[str, ca.SX], beta: ca.SX, r: ca.SX, v: ca.SX, delta_F: ca.SX, delta_R: ca.SX
) -> tuple[ca.SX, ca.SX]:
    """Linear tyres: ``F_F = C_F α_F``, ``F_R = C_R α_R`` [N]."""
    alpha_F = delta_F - beta - P["a"] * r / v
    alpha_R = delta_R - beta + P["b"] * r / v
    return P["C_F"] * alpha_F, P["C_R"] * alpha_R


def _chassis(
    P: dict[str, ca.SX], r: ca.SX, v: ca.SX, F_F: ca.SX, F_R: ca.SX
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Rigid single-track body at constant speed: returns ``β̇, ṙ, a_y``.

    ``m v (β̇ + r) = F_F + F_R`` and ``I_z ṙ = a F_F − b F_R``; ``a_y = (F_F + F_R) / m``.
    """
    a_y = (F_F + F_R) / P["m"]
    beta_dot = a_y / v - r
    r_dot = (P["a"] * F_F - P["b"] * F_R) / P["I_z"]
    return beta_dot, r_dot, a_y


def _hand_wheel_torque_from_kingpin(
    P: dict[str, ca.SX], kingpin_moment: ca.SX, sign: float
) -> ca.SX:
    """Torque at the hand wheel from a kingpin moment through the linkage (virtual work)."""
    return sign * kingpin_moment / P["i_ST"]


def _motor_shaft(P: dict[str, ca.SX], phi_dot: ca.SX, current: ca.SX, tau_D: ca.SX) -> ca.SX:
    """Motor shaft with the hand wheel riding on it through the belt, ``φ = i_H θ``.

    Hand wheel ``J_S θ̈ = −d_S θ̇ + τ_D − τ_belt`` and rotor
    ``J_H φ̈ = K_M i − K_F φ̇ + τ_belt / i_H`` with the belt torque eliminated give
    ``(J_H + J_S/i_H²) φ̈ = K_M i − (K_F + d_S/i_H²) φ̇ + τ_D / i_H``. Returns ``φ̈``.
    """
    J = P["J_H"] + P["J_S"] / P["i_H"] ** 2
    K = P["K_F"] + P["d_S"] / P["i_H"] ** 2
    return (P["K_M"] * current - K * phi_dot + tau_D / P["i_H"]) / J


def _winding_current_derivative(
    P: dict[str, ca.SX], current: ca.SX, phi_dot: ca.SX, voltage: ca.SX
) -> ca.SX:
    """Armature ``L di/dt = u − R i − K_B φ̇``; returns ``di/dt``."""
    return (voltage - P["R"] * current - P["K_B"] * phi_dot) / P["L"]


def _quasi_static_current(P: dict[str, ca.SX], phi_dot: ca.SX, voltage: ca.SX) -> ca.SX:
    """Current with the inductance neglected (``L → 0``): ``i = (u − K_B φ̇) / R``."""
    return (voltage - P["K_B"] * phi_dot) / P["R"]


def _position_servo(P: dict[str, ca.SX], angle: ca.SX, rate: ca.SX, command: ca.SX) -> ca.SX:
    """Second-order position servo ``δ̈ = ω_A² (δ_c − δ) − 2 ζ_A ω_A δ̇``; returns ``δ̈``.

    Unit static gain, natural frequency ``omega_A`` [rad/s] and damping ratio
    ``zeta_A``: the linear part of the rear steering actuator (its rate and angle
    limits belong to the nonlinear simulation, :mod:`rwsteer.models.closed_loop`).
    """
    w = P["omega_A"]
    return w * w * (command - angle) - 2.0 * P["zeta_A"] * w * rate


# ---------------------------------------------------------------- systems
@cache
def symbolic_system(name: str, convention: str = "iso") -> SymbolicSystem:
    """Build the symbolic model of a system.

    Parameters
    ----------
    name
        One of :data:`SYSTEMS`:

        ``bicycle``
            single-track chassis, states ``[beta, r]``, inputs ``[delta_F, delta_R]``.
        ``fws-column`` / ``rws-column``
            chassis + mechanical column steering the front / rear axle, states
            ``[beta, r, theta_dot, theta]``, input ``[tau_D]`` (free control: the
            driver's torque is the input).
        ``motor`` / ``motor-reduced``
            haptic BLDC unit with the hand wheel on its shaft, states
            ``[i, phi_dot, phi]`` / ``[phi_dot, phi]``, inputs ``[u, tau_D]``.
        ``sbw`` / ``sbw-full``
            rear-steered steer-by-wire plant, ``δ_R = ∓φ/(i_H i_S)`` through an ideal
            actuator, states ``[beta, r, phi_dot, phi]`` (+ ``i`` for ``sbw-full``),
            inputs ``[u, tau_D]``.
        ``sbw-actuator``
            ``sbw`` with a second-order rear position servo between the command
            ``δ_c = ∓φ/(i_H i_S)`` and the road wheels,
            ``δ̈_R = ω_A² (δ_c − δ_R) − 2 ζ_A ω_A δ̇_R`` (bandwidth ``omega_A`` [rad/s],
            damping ratio ``zeta_A``; its rate and angle limits act only in the nonlinear
            simulation); states ``[beta, r, phi_dot, phi, delta_R, delta_R_dot]``
            (the servo's appended), inputs ``[u, tau_D]``.
    convention
        Rear-steering sign convention (see the module docstring).
    """
    check_system(name)
    check_convention(convention)
    p, P = parameter_symbols()
    v = ca.SX.sym("v")
    s_R = rear_steer_sign(convention)
    zero = ca.SX(0)
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    if name == "bicycle":
        beta, r = ca.SX.sym("beta"), ca.SX.sym("r")
        dF, dR = ca.SX.sym("delta_F"), ca.SX.sym("delta_R")
        F_F, F_R = _axle_forces(P, beta, r, v, dF, dR)
        beta_dot, r_dot, a_y = _chassis(P, r, v, F_F, F_R)
        x, u = ca.vertcat(beta, r), ca.vertcat(dF, dR)
        f, h = ca.vertcat(beta_dot, r_dot), ca.vertcat(beta, r, a_y)
        states, inputs, outputs = ("beta", "r"), ("delta_F", "delta_R"), ("beta", "r", "a_y")

    elif name in ("fws-column", "rws-column"):
        beta, r = ca.SX.sym("beta"), ca.SX.sym("r")
        theta_dot, theta = ca.SX.sym("theta_dot"), ca.SX.sym("theta")
        tau_D = ca.SX.sym("tau_D")
        if name == "fws-column":
            sign = 1.0
            F_F, F_R = _axle_forces(P, beta, r, v, sign * theta / P["i_S"], zero)
            steered_force = F_F
        else:
            sign = s_R
            F_F, F_R = _axle_forces(P, beta, r, v, zero, sign * theta / P["i_S"])
            steered_force = F_R
        beta_dot, r_dot, a_y = _chassis(P, r, v, F_F, F_R)
        tau_AL = -_hand_wheel_torque_from_kingpin(P, -P["t"] * steered_force, sign)
        theta_ddot = (-P["d_S"] * theta_dot + tau_D - tau_AL) / P["J_S"]
        x = ca.vertcat(beta, r, theta_dot, theta)
        u = tau_D
        f = ca.vertcat(beta_dot, r_dot, theta_ddot, theta_dot)
        h = ca.vertcat(beta, r, theta_dot, theta, a_y)
        states = ("beta", "r", "theta_dot", "theta")
        inputs = ("tau_D",)
        outputs = (*states, "a_y")

    elif name in ("motor", "motor-reduced"):
        phi_dot, phi = ca.SX.sym("phi_dot"), ca.SX.sym("phi")
        volt, tau_D = ca.SX.sym("u"), ca.SX.sym("tau_D")
        u = ca.vertcat(volt, tau_D)
        if name == "motor":
            cur = ca.SX.sym("i")
            x = ca.vertcat(cur, phi_dot, phi)
            f = ca.vertcat(
                _winding_current_derivative(P, cur, phi_dot, volt),
                _motor_shaft(P, phi_dot, cur, tau_D),
                phi_dot,
            )
            h = x
            states = ("i", "phi_dot", "phi")
            outputs = states
        else:
            cur = _quasi_static_current(P, phi_dot, volt)
            x = ca.vertcat(phi_dot, phi)
            f = ca.vertcat(_motor_shaft(P, phi_dot, cur, tau_D), phi_dot)
            h = ca.vertcat(phi_dot, phi, cur)
            states = ("phi_dot", "phi")
            outputs = (*states, "i")
        inputs = ("u", "tau_D")

    elif name == "sbw-actuator":
        beta, r = ca.SX.sym("beta"), ca.SX.sym("r")
        phi_dot, phi = ca.SX.sym("phi_dot"), ca.SX.sym("phi")
        dR, dR_dot = ca.SX.sym("delta_R"), ca.SX.sym("delta_R_dot")
        volt, tau_D = ca.SX.sym("u"), ca.SX.sym("tau_D")
        command = s_R * phi / (P["i_H"] * P["i_S"])
        F_F, F_R = _axle_forces(P, beta, r, v, zero, dR)
        beta_dot, r_dot, a_y = _chassis(P, r, v, F_F, F_R)
        cur = _quasi_static_current(P, phi_dot, volt)
        x = ca.vertcat(beta, r, phi_dot, phi, dR, dR_dot)
        f = ca.vertcat(
            beta_dot,
            r_dot,
            _motor_shaft(P, phi_dot, cur, tau_D),
            phi_dot,
            dR_dot,
            _position_servo(P, dR, dR_dot, command),
        )
        u = ca.vertcat(volt, tau_D)
        h = ca.vertcat(beta, r, phi_dot, phi, a_y, cur, dR)
        states = ("beta", "r", "phi_dot", "phi", "delta_R", "delta_R_dot")
        inputs = ("u", "tau_D")
        outputs = ("beta", "r", "phi_dot", "phi", "a_y", "i", "delta_R")

    else:  # sbw, sbw-full
        beta, r = ca.SX.sym("beta"), ca.SX.sym("r")
        phi_dot, phi = ca.SX.sym("phi_dot"), ca.SX.sym("phi")
        volt, tau_D = ca.SX.sym("u"), ca.SX.sym("tau_D")
        theta = phi / P["i_H"]
        F_F, F_R = _axle_forces(P, beta, r, v, zero, s_R * theta / P["i_S"])
        beta_dot, r_dot, a_y = _chassis(P, r, v, F_F, F_R)
        if name == "sbw":
            cur = _quasi_static_current(P, phi_dot, volt)
            x = ca.vertcat(beta, r, phi_dot, phi)
            f = ca.vertcat(beta_dot, r_dot, _motor_shaft(P, phi_dot, cur, tau_D), phi_dot)
            states = ("beta", "r", "phi_dot", "phi")
        else:
            cur = ca.SX.sym("i")
            x = ca.vertcat(beta, r, phi_dot, phi, cur)
            f = ca.vertcat(
                beta_dot,
                r_dot,
                _motor_shaft(P, phi_dot, cur, tau_D),
                phi_dot,
                _winding_current_derivative(P, cur, phi_dot, volt),
            )
            states = ("beta", "r", "phi_dot", "phi", "i")
        u = ca.vertcat(volt, tau_D)
        inputs = ("u", "tau_D")
        h = (
            ca.vertcat(beta, r, phi_dot, phi, a_y, cur)
            if name == "sbw"
            else ca.vertcat(beta, r, phi_dot, phi, cur, a_y)
        )
        outputs = (
            ("beta", "r", "phi_dot", "phi", "a_y", "i")
            if name == "sbw"
            else ("beta", "r", "phi_dot", "phi", "i", "a_y")
        )

    return SymbolicSystem(
        name=name,
        convention=convention,
        states=states,
        inputs=inputs,
        outputs=outputs,
        x=x,
        u=u,
        v=v,
        p=p,
        f=f,
        h=h,
    )


@cache
def _linearization_function(name: str, convention: str) -> ca.Function:
    sys = symbolic_system(name, convention)
    xu = ca.vertcat(sys.x, sys.u)
    jac = [
        ca.jacobian(sys.f, sys.x),
        ca.jacobian(sys.f, sys.u),
        ca.jacobian(sys.h, sys.x),
        ca.jacobian(sys.h, sys.u),
    ]
    # The systems are linear in x and u except through the parameters, but the
    # Jacobians are evaluated at the origin explicitly so that the same code path
    # stays exact for models that are not.
    subs = [ca.substitute(J, xu, ca.DM.zeros(xu.shape)) for J in jac]
    return ca.Function(
        f"{sys.ident}_linearization",
        [sys.v, sys.p],
        [ca.densify(J) for J in subs],
        ["v", "p"],
        ["A", "B", "C", "D"],
    )
