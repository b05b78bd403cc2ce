"""Closed-form steady-state handling of the linear single-track model.

These are the textbook results of the linear bicycle model (constant forward speed,
linear tyres, small angles) in the sign conventions of :mod:`rwsteer.models.symbolic`:
ISO axes, slip angles ``α_F = δ_F − β − a r / v`` and ``α_R = δ_R − β + b r / v``,
axle forces ``F = C α``. They are written out independently of the CasADi models so
that the two can be checked against each other.

Derivation (steady state, ``β̇ = ṙ = 0``)
------------------------------------------
The yaw balance ``a F_F = b F_R`` and the lateral balance ``m v r = F_F + F_R`` give the
axle forces ``F_F = m a_y b / l`` and ``F_R = m a_y a / l`` with ``a_y = v r``. The
difference of the slip angles, ``α_F − α_R = δ_F − δ_R − l r / v``, then reads

``δ_F − δ_R = l r / v + K_us a_y``  with  ``K_us = m (b C_R − a C_F) / (l C_F C_R)``,

so the steady-state yaw-rate gains are

``r / δ_F = v / (l + K_us v²)`` and ``r / δ_R = −v / (l + K_us v²)``.

Note that ``v / (l + K_us v²) = (v / l) / (1 + K_us v² / l)``: with ``K_us`` in s²/m (rad
implied, the unit of this module) the speed term is ``K_us v² / l``. The form
``(v / l) / (1 + K_us v²)`` found in some texts uses the *stability factor* ``K_us / l``
[s²/m²] in place of ``K_us``; only with ``K_us v² / l`` do the characteristic speed
``√(l / K_us)`` and the critical speed ``√(−l / K_us)`` follow.

Steering the rear axle only flips the sign: a left turn needs the rear wheels to the
right. The bicycle's ``det A`` is ``C_F C_R l (l + K_us v²) / (m I_z v²)``, so an
oversteering machine (``K_us < 0``) has a real pole crossing into the right half-plane at
the critical speed whatever axle steers.
"""

from __future__ import annotations

import math
from typing import Literal

from .. import _validate
from .parameters import GRAVITY, ParameterError, Parameters, validate_speed

__all__ = [
    "Axle",
    "characteristic_speed",
    "critical_speed",
    "front_torque_gradient",
    "lateral_acceleration_gain",
    "understeer_gradient",
    "yaw_rate_gain",
]

Axle = Literal["front", "rear"]
"""The steered axle: ``"front"`` (``δ_F``) or ``"rear"`` (``δ_R``)."""

_AXLES: tuple[str, ...] = ("front", "rear")


def _axle_sign(axle: object) -> float:
    """``+1`` for the front axle, ``−1`` for the rear axle; raise on anything else."""
    if not isinstance(axle, str) or axle not in _AXLES:
        raise ParameterError(f"axle = {axle!r} is unknown; allowed: {', '.join(_AXLES)}")
    return 1.0 if axle == "front" else -1.0


def understeer_gradient(p: Parameters) -> float:
    """Understeer gradient ``K_us = m (b C_R − a C_F) / (l C_F C_R)`` [s²/m, rad implied].

    The steady-state steer angle grows as ``δ_F = l / R_path + K_us a_y``: ``K_us > 0`` is
    understeer, ``K_us < 0`` oversteer, ``K_us = 0`` neutral steer.

    Parameters
    ----------
    p
        Parameter set (uses ``m, a, b, C_F, C_R``).

    Returns
    -------
    float
        ``K_us`` [rad s²/m].
    """
    P = _validate.instance("p", p, Parameters)
    wheelbase = P.a + P.b
    return P.m * (P.b * P.C_R - P.a * P.C_F) / (wheelbase * P.C_F * P.C_R)


def characteristic_speed(p: Parameters) -> float:
    """Characteristic speed ``√(l / K_us)`` [m/s] of an understeering machine (``K_us > 0``).

    At this speed the steady-state yaw-rate gain ``|r / δ|`` is largest (for front and
    for rear steering alike) and equals ``1 / (2 √(l K_us))``; it is half the kinematic
    value ``v / l`` there.

    Parameters
    ----------
    p
        Parameter set (uses ``m, a, b, C_F, C_R``).

    Returns
    -------
    float
        ``v_char`` [m/s].

    Raises
    ------
    ParameterError
        If the machine is not understeering (``K_us <= 0``).
    """
    K = understeer_gradient(p)
    if not K > 0.0:
        raise ParameterError(
            f"understeer gradient K = {K!r} s^2/m; the characteristic speed needs an "
            "understeering machine, allowed: K > 0 (b C_R > a C_F)"
        )
    return math.sqrt((p.a + p.b) / K)


def critical_speed(p: Parameters) -> float:
    """Critical speed ``√(−l / K_us) = √(C_F C_R l² / (m (a C_F − b C_R)))`` [m/s] (``K_us < 0``).

    Above it the fixed-control single-track model of an oversteering machine has a real
    pole in the right half-plane (``det A`` changes sign there).

    Parameters
    ----------
    p
        Parameter set (uses ``m, a, b, C_F, C_R``).

    Returns
    -------
    float
        ``v_crit`` [m/s].

    Raises
    ------
    ParameterError
        If the machine is not oversteering (``K_us >= 0``).
    """
    K = understeer_gradient(p)
    if not K < 0.0:
        raise ParameterError(
            f"understeer gradient K = {K!r} s^2/m; the critical speed needs an "
            "oversteering machine, allowed: K < 0 (a C_F > b C_R)"
        )
    return math.sqrt(-(p.a + p.b) / K)


def _steady_denominator(p: Parameters, v: float) -> float:
    """``l + K_us v²`` [m]; raise at the critical speed where the gain is unbounded."""
    wheelbase = p.a + p.b
    den = wheelbase + understeer_gradient(p) * v * v
    if den == 0.0:
        raise ParameterError(
            f"speed = {v!r} m/s is the critical speed of this oversteering machine; "
            "the steady-state gain is unbounded there; allowed: any other speed > 0"
        )
    return den


def yaw_rate_gain(p: Parameters, v: float, axle: Axle) -> float:
    """Steady-state yaw-rate gain ``r / δ`` [1/s] at forward speed ``v``.

    ``r / δ_F = v / (l + K_us v²) = (v / l) / (1 + K_us v² / l)`` for front steering and
    ``r / δ_R = −v / (l + K_us v²)`` for rear steering (a left turn needs the rear wheels
    steered to the right). Above the critical speed of an oversteering machine the
    value is the (unstable) equilibrium gain ``−C A⁻¹ B`` and has the opposite sign.

    Parameters
    ----------
    p
        Parameter set.
    v
        Forward speed [m/s], finite and > 0.
    axle
        ``"front"`` (``δ = δ_F``) or ``"rear"`` (``δ = δ_R``).

    Returns
    -------
    float
        ``r / δ`` [1/s] (rad/s of yaw rate per rad of road-wheel angle).

    Raises
    ------
    ParameterError
        Unknown axle, inadmissible speed, wrong parameter type, or ``v`` exactly at the
        critical speed.
    """
    P = _validate.instance("p", p, Parameters)
    sign = _axle_sign(axle)
    speed = validate_speed(v)
    return sign * speed / _steady_denominator(P, speed)


def lateral_acceleration_gain(p: Parameters, v: float, axle: Axle) -> float:
    """Steady-state lateral-acceleration gain ``a_y / δ = v · r / δ`` [m/s² per rad].

    ``a_y / δ_F = v² / (l + K_us v²)``, ``a_y / δ_R = −v² / (l + K_us v²)``; in steady state
    ``β̇ = 0``, so ``a_y = v (β̇ + r) = v r``.

    Parameters
    ----------
    p
        Parameter set.
    v
        Forward speed [m/s], finite and > 0.
    axle
        ``"front"`` or ``"rear"``.

    Returns
    -------
    float
        ``a_y / δ`` [m/s²/rad].

    Raises
    ------
    ParameterError
        As :func:`yaw_rate_gain`.
    """
    P = _validate.instance("p", p, Parameters)
    sign = _axle_sign(axle)
    speed = validate_speed(v)
    return sign * speed * speed / _steady_denominator(P, speed)


def front_torque_gradient(p: Parameters) -> float:
    """Steady-state hand-wheel torque per g of lateral acceleration, front steering [N m/g].

    For the mechanical column steering the front axle (``fws-column``) the driver holds
    the aligning moment ``t F_F`` through the torque ratio ``i_ST``. In steady state the
    front axle carries ``F_F = m a_y b / l`` whatever the speed and the understeer, so

    ``τ_D / a_y = t m b / (l i_ST)`` [N m per m/s²], times ``g`` for N m/g.

    Parameters
    ----------
    p
        Parameter set (uses ``m, a, b, t, i_ST``).

    Returns
    -------
    float
        Torque gradient at the hand wheel [N m/g] with ``g =`` :data:`GRAVITY`.
    """
    P = _validate.instance("p", p, Parameters)
    wheelbase = P.a + P.b
    return P.t * P.m * GRAVITY * P.b / (wheelbase * P.i_ST)
