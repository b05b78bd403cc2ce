"""Hand-derived state-space matrices of every system, written directly in numpy.

Independent of CasADi and of ``rwsteer.models.symbolic``: every entry below was derived
on paper from the physics (ISO axes, ``α_F = δ_F − β − a r/v``, ``α_R = δ_R − β + b r/v``,
``F = C α``, aligning moment ``−t F`` about the steer axis, hand-wheel torque through the
torque ratio ``i_ST`` by virtual work) and is only *read* against the code in the tests.

Building blocks (``l = a + b``, ``s`` the rear-steer sign: ``−1`` for ``"iso"``,
``δ_R = −θ/i_S``; ``+1`` for ``"paper"``, ``δ_R = +θ/i_S``):

* chassis ``m v (β̇ + r) = F_F + F_R``, ``I_z ṙ = a F_F − b F_R``, ``a_y = (F_F + F_R)/m``;
* mechanical column ``J_S θ̈ = −d_S θ̇ + τ_D + (dδ/dθ · i_S) (−t F_steered) / i_ST``;
* haptic unit, hand wheel on the motor shaft through the belt (``φ = i_H θ``):
  ``J φ̈ = K_M i − K φ̇ + τ_D / i_H`` with ``J = J_H + J_S/i_H²``, ``K = K_F + d_S/i_H²``;
* windings ``L di/dt = u − R i − K_B φ̇`` (``L → 0``: ``i = (u − K_B φ̇)/R``);
* steer-by-wire: ideal rear actuator ``δ_R = s φ / (i_H i_S)``, no road feedback; with
  the servo (``sbw-actuator``) ``δ̈_R = ω_A² (s φ/(i_H i_S) − δ_R) − 2 ζ_A ω_A δ̇_R``.

Differences from the matrices printed by Kis & Jánosi (2011), all expected (errata):
the bicycle's second row is divided by ``I_z`` (printed ``l``); the input vector is
``[δ_F, δ_R]`` (printed ``[δ_F, δ_F]``); the column rows use ``θ/i_S`` and the torque
ratio ``i_ST`` (printed ``i_S`` for both); the rear-steered column's θ̈ row carries
``t C_R`` and ``b`` (printed ``t C_F`` and ``a``); the full motor model has ``K_M/J``
(printed ``K_M/(J_H R)``) and the reduced model's B is ``[K_M/(R J), 1/(i_H J)]`` in one
row (printed with mixed entries).
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import NDArray

from rwsteer.models import Parameters

__all__ = ["NAMES", "reference_matrices"]

Matrix = NDArray[np.float64]

NAMES: Final[dict[str, tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]]] = {
    "bicycle": (("beta", "r"), ("delta_F", "delta_R"), ("beta", "r", "a_y")),
    "fws-column": (
        ("beta", "r", "theta_dot", "theta"),
        ("tau_D",),
        ("beta", "r", "theta_dot", "theta", "a_y"),
    ),
    "rws-column": (
        ("beta", "r", "theta_dot", "theta"),
        ("tau_D",),
        ("beta", "r", "theta_dot", "theta", "a_y"),
    ),
    "motor": (("i", "phi_dot", "phi"), ("u", "tau_D"), ("i", "phi_dot", "phi")),
    "motor-reduced": (("phi_dot", "phi"), ("u", "tau_D"), ("phi_dot", "phi", "i")),
    "sbw": (
        ("beta", "r", "phi_dot", "phi"),
        ("u", "tau_D"),
        ("beta", "r", "phi_dot", "phi", "a_y", "i"),
    ),
    "sbw-full": (
        ("beta", "r", "phi_dot", "phi", "i"),
        ("u", "tau_D"),
        ("beta", "r", "phi_dot", "phi", "i", "a_y"),
    ),
    "sbw-actuator": (
        ("beta", "r", "phi_dot", "phi", "delta_R", "delta_R_dot"),
        ("u", "tau_D"),
        ("beta", "r", "phi_dot", "phi", "a_y", "i", "delta_R"),
    ),
}
"""(states, inputs, outputs) of every system, in vector order."""


def _rear_sign(convention: str) -> float:
    if convention == "iso":
        return -1.0
    if convention == "paper":
        return 1.0
    raise ValueError(f"convention {convention!r}; allowed: iso, paper")


def _chassis_rows(p: Parameters, v: float) -> tuple[list[float], list[float], list[float]]:
    """β̇, ṙ and a_y coefficients of ``[β, r]`` with the steering held at zero."""
    m, Iz, a, b, CF, CR = p.m, p.I_z, p.a, p.b, p.C_F, p.C_R
    beta_row = [-(CF + CR) / (m * v), (b * CR - a * CF) / (m * v * v) - 1.0]
    r_row = [(b * CR - a * CF) / Iz, -(a * a * CF + b * b * CR) / (Iz * v)]
    ay_row = [-(CF + CR) / m, (b * CR - a * CF) / (m * v)]
    return beta_row, r_row, ay_row


def _bicycle(p: Parameters, v: float) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    m, Iz, a, b, CF, CR = p.m, p.I_z, p.a, p.b, p.C_F, p.C_R
    beta_row, r_row, ay_row = _chassis_rows(p, v)
    A = np.array([beta_row, r_row])
    B = np.array([[CF / (m * v), CR / (m * v)], [a * CF / Iz, -b * CR / Iz]])
    C = np.array([[1.0, 0.0], [0.0, 1.0], ay_row])
    D = np.array([[0.0, 0.0], [0.0, 0.0], [CF / m, CR / m]])
    return A, B, C, D


def _fws_column(p: Parameters, v: float) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    # δ_F = θ/i_S; J_S θ̈ = −d_S θ̇ + τ_D − t F_F / i_ST.
    m, Iz, a, CF = p.m, p.I_z, p.a, p.C_F
    iS, iST, t, JS, dS = p.i_S, p.i_ST, p.t, p.J_S, p.d_S
    beta_row, r_row, ay_row = _chassis_rows(p, v)
    A = np.array(
        [
            [*beta_row, 0.0, CF / (iS * m * v)],
            [*r_row, 0.0, a * CF / (iS * Iz)],
            [
                t * CF / (iST * JS),
                a * t * CF / (v * iST * JS),
                -dS / JS,
                -t * CF / (iS * iST * JS),
            ],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )
    B = np.array([[0.0], [0.0], [1.0 / JS], [0.0]])
    C = np.vstack([np.eye(4), [[*ay_row, 0.0, CF / (iS * m)]]])
    D = np.zeros((5, 1))
    return A, B, C, D


def _rws_column(p: Parameters, v: float, s: float) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    # δ_R = s θ/i_S; J_S θ̈ = −d_S θ̇ + τ_D − s t F_R / i_ST.
    m, Iz, b, CR = p.m, p.I_z, p.b, p.C_R
    iS, iST, t, JS, dS = p.i_S, p.i_ST, p.t, p.J_S, p.d_S
    beta_row, r_row, ay_row = _chassis_rows(p, v)
    A = np.array(
        [
            [*beta_row, 0.0, s * CR / (iS * m * v)],
            [*r_row, 0.0, -s * b * CR / (iS * Iz)],
            [
                s * t * CR / (iST * JS),
                -s * b * t * CR / (v * iST * JS),
                -dS / JS,
                -t * CR / (iS * iST * JS),
            ],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )
    B = np.array([[0.0], [0.0], [1.0 / JS], [0.0]])
    C = np.vstack([np.eye(4), [[*ay_row, 0.0, s * CR / (iS * m)]]])
    D = np.zeros((5, 1))
    return A, B, C, D


def _shaft(p: Parameters) -> tuple[float, float]:
    """Inertia ``J`` and viscous friction ``K`` at the motor shaft with the hand wheel."""
    return p.J_H + p.J_S / p.i_H**2, p.K_F + p.d_S / p.i_H**2


def _motor(p: Parameters) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    J, K = _shaft(p)
    R, L, KM, KB, iH = p.R, p.L, p.K_M, p.K_B, p.i_H
    A = np.array([[-R / L, -KB / L, 0.0], [KM / J, -K / J, 0.0], [0.0, 1.0, 0.0]])
    B = np.array([[1.0 / L, 0.0], [0.0, 1.0 / (iH * J)], [0.0, 0.0]])
    return A, B, np.eye(3), np.zeros((3, 2))


def _motor_reduced(p: Parameters) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    J, K = _shaft(p)
    R, KM, KB, iH = p.R, p.K_M, p.K_B, p.i_H
    A = np.array([[-(KM * KB / R + K) / J, 0.0], [1.0, 0.0]])
    B = np.array([[KM / (R * J), 1.0 / (iH * J)], [0.0, 0.0]])
    C = np.array([[1.0, 0.0], [0.0, 1.0], [-KB / R, 0.0]])
    D = np.array([[0.0, 0.0], [0.0, 0.0], [1.0 / R, 0.0]])
    return A, B, C, D


def _sbw(p: Parameters, v: float, s: float) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    # δ_R = s φ/(i_H i_S); the motor shaft feels no road torque (steer-by-wire).
    m, Iz, b, CR = p.m, p.I_z, p.b, p.C_R
    J, K = _shaft(p)
    R, KM, KB, iH, iS = p.R, p.K_M, p.K_B, p.i_H, p.i_S
    beta_row, r_row, ay_row = _chassis_rows(p, v)
    A = np.array(
        [
            [*beta_row, 0.0, s * CR / (iH * iS * m * v)],
            [*r_row, 0.0, -s * b * CR / (iH * iS * Iz)],
            [0.0, 0.0, -(KM * KB / R + K) / J, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )
    B = np.array([[0.0, 0.0], [0.0, 0.0], [KM / (R * J), 1.0 / (iH * J)], [0.0, 0.0]])
    C = np.vstack(
        [
            np.eye(4),
            [[*ay_row, 0.0, s * CR / (iH * iS * m)]],
            [[0.0, 0.0, -KB / R, 0.0]],
        ]
    )
    D = np.zeros((6, 2))
    D[5, 0] = 1.0 / R
    return A, B, C, D


def _sbw_full(p: Parameters, v: float, s: float) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    m, Iz, b, CR = p.m, p.I_z, p.b, p.C_R
    J, K = _shaft(p)
    R, L, KM, KB, iH, iS = p.R, p.L, p.K_M, p.K_B, p.i_H, p.i_S
    beta_row, r_row, ay_row = _chassis_rows(p, v)
    A = np.array(
        [
            [*beta_row, 0.0, s * CR / (iH * iS * m * v), 0.0],
            [*r_row, 0.0, -s * b * CR / (iH * iS * Iz), 0.0],
            [0.0, 0.0, -K / J, 0.0, KM / J],
            [0.0, 0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, -KB / L, 0.0, -R / L],
        ]
    )
    B = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1.0 / (iH * J)], [0.0, 0.0], [1.0 / L, 0.0]])
    C = np.vstack([np.eye(5), [[*ay_row, 0.0, s * CR / (iH * iS * m), 0.0]]])
    D = np.zeros((6, 2))
    return A, B, C, D


def _sbw_actuator(p: Parameters, v: float, s: float) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    # The road wheels follow δ_c = s φ/(i_H i_S) through δ̈_R = ω² (δ_c − δ_R) − 2 ζ ω δ̇_R;
    # the chassis sees δ_R (a state), the motor shaft is that of sbw.
    m, Iz, b, CR = p.m, p.I_z, p.b, p.C_R
    J, K = _shaft(p)
    R, KM, KB, iH, iS = p.R, p.K_M, p.K_B, p.i_H, p.i_S
    w, z = p.omega_A, p.zeta_A
    beta_row, r_row, ay_row = _chassis_rows(p, v)
    A = np.array(
        [
            [*beta_row, 0.0, 0.0, CR / (m * v), 0.0],
            [*r_row, 0.0, 0.0, -b * CR / Iz, 0.0],
            [0.0, 0.0, -(KM * KB / R + K) / J, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0, s * w * w / (iH * iS), -w * w, -2.0 * z * w],
        ]
    )
    B = np.zeros((6, 2))
    B[2] = [KM / (R * J), 1.0 / (iH * J)]
    C = np.zeros((7, 6))
    C[:4, :4] = np.eye(4)
    C[4] = [*ay_row, 0.0, 0.0, CR / m, 0.0]
    C[5, 2] = -KB / R
    C[6, 4] = 1.0
    D = np.zeros((7, 2))
    D[5, 0] = 1.0 / R
    return A, B, C, D


def reference_matrices(
    system: str, v: float, p: Parameters, convention: str = "iso"
) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    """Hand-derived ``A, B, C, D`` of ``system`` at speed ``v`` [m/s].

    Shapes ``(n, n), (n, m), (q, n), (q, m)`` in the orders of :data:`NAMES`.
    """
    s = _rear_sign(convention)
    if system == "bicycle":
        return _bicycle(p, v)
    if system == "fws-column":
        return _fws_column(p, v)
    if system == "rws-column":
        return _rws_column(p, v, s)
    if system == "motor":
        return _motor(p)
    if system == "motor-reduced":
        return _motor_reduced(p)
    if system == "sbw":
        return _sbw(p, v, s)
    if system == "sbw-full":
        return _sbw_full(p, v, s)
    if system == "sbw-actuator":
        return _sbw_actuator(p, v, s)
    raise ValueError(f"no reference for system {system!r}")
