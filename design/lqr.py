"""Linear-quadratic regulators for the steer-by-wire plant: the steering designs.

Every gain follows python-control's convention **u = −K x** in the plant's state order
(``sbw``: ``[beta, r, phi_dot, phi]``; ``sbw-full``: ``+ [i]``). The control input is
the motor voltage ``u`` [V], the first input of the plant; the driver's torque
``tau_D`` is a disturbance and is never used for control.

:func:`lqr_design` is LQR over a speed sweep with Bryson-rule weights
(:func:`bryson_weights`, :class:`BrysonMaxima`); :func:`feel_lqr_design` is the
feel-weighted LQR that stays as close as stability allows to the explicit emulation
law of :mod:`rwsteer.design.emulation` (its expanded weights are
:func:`feel_lqr_weights`). The Riccati equations of all speeds are solved together by
:func:`rwsteer.design.lqr_batch`; that solver, the single-system
:func:`rwsteer.design.lqr` and their residual and acceptance checks are generic and
live in :mod:`rwsteer.design.riccati`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..errors import ParameterError
from ..models.linear import linearize_sweep
from ..models.parameters import Parameters, parameters_or_reference
from ..models.symbolic import check_convention
from .emulation import emulation_gains
from .riccati import LqrBatchInfo, lqr_batch, psd_weight, solve_stacked

__all__ = [
    "FEEL_Q_SCALE",
    "BrysonMaxima",
    "bryson_weights",
    "feel_lqr_design",
    "feel_lqr_weights",
    "lqr_design",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

FEEL_Q_SCALE: Final = 1e-5
"""Default state weight of :func:`feel_lqr_design` relative to the Bryson ``Q``.

Only the ratio of ``Q`` to ``ρ`` matters; with ``ρ = 1/U_max²`` (the Bryson voltage
weight) and ``Q = 10⁻⁵ Q_Bryson`` regulating the states is five orders of magnitude
cheaper than in the plain LQR, so the design follows the emulation law wherever that
law already behaves and moves the poles only as much as stability asks. ``Q = 0``
would mirror the unstable emulation poles exactly (``λ → −λ̄``) and leave them just as
close to the imaginary axis; the small ``Q`` adds a little margin. On the reference
machine over 1–40 m/s and synthetic dampings of 0, 0.5, 2 and 5 N m s/rad: where the
emulation loop is already well damped (``ζ ≥ 0.3``) the gains change by at most 3.1 %
(largest entry change over the largest emulation gain), and every closed loop has
``ζ ≥ 0.083`` and decay ``≥ 0.12`` 1/s (``10⁻⁶`` gives 0.3 % and ``ζ ≥ 0.03``;
``10⁻⁴`` gives 19 % and ``ζ ≥ 0.24``).
"""


# --------------------------------------------------------------------- Bryson weights
@dataclass(frozen=True, kw_only=True, slots=True)
class BrysonMaxima:
    """Acceptable excursions for Bryson's rule, in SI units at the hand wheel.

    Bryson's rule weights each state by the inverse square of its acceptable maximum,
    ``Q = diag(1/x_max²)``, and the input likewise, ``R = 1/u_max²``. The defaults
    suit the reference forage harvester in road transport (see the attributes below).
    The motor-shaft states of the plant are ``φ̇ = i_H θ̇`` and ``φ = i_H θ``, so
    :func:`bryson_weights` converts the hand-wheel maxima with the belt ratio ``i_H``.

    Attributes
    ----------
    beta : float
        Sideslip [rad]; default 2° (a heavy machine at moderate lateral acceleration).
    yaw_rate : float
        Yaw rate [rad/s]; default 5 °/s (a lane change at road speed).
    hand_wheel_rate : float
        Hand-wheel rate [rad/s]; default 2 rad/s (brisk steering, about 115 °/s).
    hand_wheel_angle : float
        Hand-wheel angle [rad]; default 90° (a quarter turn; with ``i_S = 20`` that is
        4.5° of rear-wheel angle).
    current : float
        Motor current [A] (``sbw-full`` only); default 50 A (about the current for
        15 N m at the hand wheel on the reference unit).
    """

    beta: float = math.radians(2.0)
    yaw_rate: float = math.radians(5.0)
    hand_wheel_rate: float = 2.0
    hand_wheel_angle: float = math.radians(90.0)
    current: float = 50.0

    def __post_init__(self) -> None:
        units = {
            "beta": "rad",
            "yaw_rate": "rad/s",
            "hand_wheel_rate": "rad/s",
            "hand_wheel_angle": "rad",
            "current": "A",
        }
        for name, unit in units.items():
            object.__setattr__(
                self, name, _validate.positive(f"BrysonMaxima.{name}", getattr(self, name), unit)
            )

    def state_maximum(self, state: str, i_H: float) -> float:
        """Acceptable maximum of a named plant state in its own unit.

        Parameters
        ----------
        state
            ``beta``, ``r``, ``theta_dot``, ``theta`` (hand wheel), ``phi_dot``, ``phi``
            (motor shaft, ``i_H`` times the hand-wheel values) or ``i``.
        i_H
            Belt ratio (motor angle / hand-wheel angle).
        """
        table = {
            "beta": self.beta,
            "r": self.yaw_rate,
            "theta_dot": self.hand_wheel_rate,
            "theta": self.hand_wheel_angle,
            "phi_dot": i_H * self.hand_wheel_rate,
            "phi": i_H * self.hand_wheel_angle,
            "i": self.current,
        }
        if state not in table:
            raise ParameterError(
                f"state {state!r} has no Bryson maximum; allowed: {', '.join(table)}"
            )
        return table[state]


def bryson_weights(
    states: Sequence[str],
    *,
    params: Parameters | None = None,
    maxima: BrysonMaxima | None = None,
    u_max: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Bryson's-rule weights ``Q = diag(1/x_max²)``, ``R = [[1/u_max²]]``.

    Parameters
    ----------
    states
        State names in the plant's order, e.g. ``("beta", "r", "phi_dot", "phi")``.
    params
        Machine parameters (for ``i_H`` and the default ``U_max``); the reference
        machine when omitted.
    maxima
        Acceptable excursions; :class:`BrysonMaxima` defaults when omitted.
    u_max
        Acceptable motor voltage [V]; ``params.U_max`` (the supply) when omitted.

    Returns
    -------
    Q : numpy.ndarray
        Shape ``(n, n)``, diagonal, in 1/(state unit)².
    R : numpy.ndarray
        Shape ``(1, 1)``, in 1/V².
    """
    P = parameters_or_reference(params)
    mx = BrysonMaxima() if maxima is None else _validate.instance("maxima", maxima, BrysonMaxima)
    if isinstance(states, str) or len(states) == 0:
        raise ParameterError(f"states = {states!r}; allowed: a non-empty sequence of names")
    u = P.U_max if u_max is None else _validate.positive("u_max", u_max, "V")
    x_max = np.array([mx.state_maximum(s, P.i_H) for s in states])
    return np.diag(1.0 / x_max**2), np.array([[1.0 / u**2]])


# --------------------------------------------------------------------- designs
def _plant(
    params: Parameters, speeds: ArrayLike, full: bool, convention: str
) -> tuple[FloatArray, FloatArray, tuple[str, ...]]:
    """Stacked ``A (M, n, n)`` and the voltage column ``B (M, n, 1)`` of the sbw plant."""
    _validate.instance("params", params, Parameters)
    check_convention(convention)
    _validate.flag("full", full)
    name = "sbw-full" if full else "sbw"
    sweep = linearize_sweep(name, speeds, params, convention=convention)
    j = sweep.inputs.index("u")
    return np.array(sweep.A), np.array(sweep.B[:, :, j : j + 1]), sweep.states


def _finish(
    K: FloatArray,
    S: FloatArray,
    E: ComplexArray,
    info: LqrBatchInfo,
    return_info: bool,
) -> (
    tuple[FloatArray, FloatArray, ComplexArray]
    | tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]
):
    K2: FloatArray = K[:, 0, :]
    if return_info:
        return K2, S, E, info
    return K2, S, E


@overload
def lqr_design(
    params: Parameters,
    speeds: ArrayLike,
    *,
    Q: ArrayLike | None = ...,
    R: ArrayLike | None = ...,
    N: ArrayLike | None = ...,
    full: bool = ...,
    convention: str = ...,
    maxima: BrysonMaxima | None = ...,
    return_info: Literal[False] = ...,
) -> tuple[FloatArray, FloatArray, ComplexArray]: ...


@overload
def lqr_design(
    params: Parameters,
    speeds: ArrayLike,
    *,
    Q: ArrayLike | None = ...,
    R: ArrayLike | None = ...,
    N: ArrayLike | None = ...,
    full: bool = ...,
    convention: str = ...,
    maxima: BrysonMaxima | None = ...,
    return_info: Literal[True],
) -> tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]: ...


def lqr_design(
    params: Parameters,
    speeds: ArrayLike,
    *,
    Q: ArrayLike | None = None,
    R: ArrayLike | None = None,
    N: ArrayLike | None = None,
    full: bool = False,
    convention: str = "iso",
    maxima: BrysonMaxima | None = None,
    return_info: bool = False,
) -> (
    tuple[FloatArray, FloatArray, ComplexArray]
    | tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]
):
    """LQR on the steer-by-wire plant at many speeds, ``u = −K x`` with ``u`` the voltage.

    Parameters
    ----------
    params
        Machine parameters.
    speeds
        Forward speeds [m/s], shape ``(M,)``.
    Q, R, N
        Weights as in :func:`rwsteer.design.lqr_batch` (shared or stacked over the speeds); Bryson's
        rule (:func:`bryson_weights` with ``maxima`` and ``U_max``) for ``Q`` and ``R``
        when omitted, no cross term when ``N`` is omitted.
    full
        Use ``sbw-full`` (states ``[beta, r, phi_dot, phi, i]``, with the inductance)
        instead of ``sbw`` (``[beta, r, phi_dot, phi]``).
    convention
        Rear-steering sign convention of the plant, ``"iso"`` or ``"paper"``.
    maxima
        Bryson maxima for the default weights.
    return_info
        Also return the :class:`LqrBatchInfo`.

    Returns
    -------
    K : numpy.ndarray
        Gains, shape ``(M, n)`` [V per state unit], ``u = −K x``.
    S : numpy.ndarray
        Riccati solutions, shape ``(M, n, n)``.
    E : numpy.ndarray
        Closed-loop poles [1/s], shape ``(M, n)``, least stable first.
    info : LqrBatchInfo
        Only with ``return_info=True``.
    """
    A, B, states = _plant(params, speeds, full, convention)
    if Q is None or R is None:
        Qb, Rb = bryson_weights(states, params=params, maxima=maxima)
        Q = Qb if Q is None else Q
        R = Rb if R is None else R
    K, S, E, info = lqr_batch(A, B, Q, R, N, return_info=True)
    return _finish(K, S, E, info, return_info)


def feel_lqr_weights(
    params: Parameters,
    speeds: ArrayLike,
    *,
    damping: ArrayLike,
    rho: float | None = None,
    Q: ArrayLike | None = None,
    C_F_hat: float | None = None,
    back_emf_compensation: bool = True,
    full: bool = False,
    convention: str = "iso",
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Expanded LQR weights of the feel-weighted design (see :func:`feel_lqr_design`).

    ``Q' = Q + ρ K_emulᵀ K_emul``, ``R' = ρ``, ``N' = ρ K_emulᵀ`` at every speed, for the
    cost ``∫ (xᵀ Q' x + u R' u + 2 xᵀ N' u) dt = ∫ (xᵀ Q x + ρ (u − u_emul)²) dt``.
    The parameters are those of :func:`feel_lqr_design`.

    Returns
    -------
    Q : numpy.ndarray
        Shape ``(M, n, n)``.
    R : numpy.ndarray
        Shape ``(M, 1, 1)`` [1/V²].
    N : numpy.ndarray
        Shape ``(M, n, 1)``.
    """
    Qp, r, Np, _, _ = _feel_problem(
        params, speeds, damping, rho, Q, C_F_hat, back_emf_compensation, full, convention
    )
    return Qp, np.full((Qp.shape[0], 1, 1), r), Np


def _feel_problem(
    params: Parameters,
    speeds: ArrayLike,
    damping: ArrayLike,
    rho: float | None,
    Q: ArrayLike | None,
    C_F_hat: float | None,
    back_emf_compensation: bool,
    full: bool,
    convention: str,
) -> tuple[FloatArray, float, FloatArray, FloatArray, FloatArray]:
    """``Q' (M, n, n)``, ``ρ``, ``N' (M, n, 1)`` and the plant ``A``, ``B`` (voltage column)."""
    A, B, states = _plant(params, speeds, full, convention)
    M, n = A.shape[0], A.shape[1]
    r = 1.0 / params.U_max**2 if rho is None else _validate.in_range("rho", rho)
    Ke = emulation_gains(
        params,
        np.asarray(speeds, dtype=float).ravel(),
        damping,
        C_F_hat=C_F_hat,
        back_emf_compensation=back_emf_compensation,
        convention=convention,
        full=full,
    )  # (M, n)
    if Q is None:
        Q = FEEL_Q_SCALE * bryson_weights(states, params=params)[0]
    q = psd_weight("Q", Q, n, M)  # a shared Q is checked once
    Qp = q + r * Ke[:, :, None] * Ke[:, None, :]
    Np = r * Ke[:, :, None]
    return Qp, r, Np, A, B


@overload
def feel_lqr_design(
    params: Parameters,
    speeds: ArrayLike,
    *,
    damping: ArrayLike,
    rho: float | None = ...,
    Q: ArrayLike | None = ...,
    C_F_hat: float | None = ...,
    back_emf_compensation: bool = ...,
    full: bool = ...,
    convention: str = ...,
    return_info: Literal[False] = ...,
) -> tuple[FloatArray, FloatArray, ComplexArray]: ...


@overload
def feel_lqr_design(
    params: Parameters,
    speeds: ArrayLike,
    *,
    damping: ArrayLike,
    rho: float | None = ...,
    Q: ArrayLike | None = ...,
    C_F_hat: float | None = ...,
    back_emf_compensation: bool = ...,
    full: bool = ...,
    convention: str = ...,
    return_info: Literal[True],
) -> tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]: ...


def feel_lqr_design(
    params: Parameters,
    speeds: ArrayLike,
    *,
    damping: ArrayLike,
    rho: float | None = None,
    Q: ArrayLike | None = None,
    C_F_hat: float | None = None,
    back_emf_compensation: bool = True,
    full: bool = False,
    convention: str = "iso",
    return_info: bool = False,
) -> (
    tuple[FloatArray, FloatArray, ComplexArray]
    | tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]
):
    """Feel-weighted LQR: stay close to the emulation law, ``u = −K x`` (voltage ``u``).

    Minimises ``J = ∫ (xᵀ Q x + ρ (u − u_emul)²) dt`` with the explicit emulation law
    ``u_emul = −K_emul x`` (:func:`rwsteer.design.emulation_gains` with ``damping``,
    ``C_F_hat`` and ``back_emf_compensation``). Expanding the square,

        ``ρ (u + K_emul x)² = xᵀ (ρ K_emulᵀ K_emul) x + 2 xᵀ (ρ K_emulᵀ) u + ρ u²``,

    so this is an LQR with ``Q' = Q + ρ K_emulᵀ K_emul``, ``R' = ρ`` and
    ``N' = ρ K_emulᵀ``; then ``Q' − N' R'⁻¹ N'ᵀ = Q`` (admissible for every ``Q ⪰ 0``)
    and ``K = K_emul + Bᵀ S / ρ``. Equivalently, with ``w = u − u_emul`` it is the plain
    LQR of the emulation loop ``(A − B K_emul, B, Q, ρ)``. As ``Q → 0`` it returns
    ``K_emul`` where the emulation loop is stable (``S = 0``) and otherwise the
    minimum-energy correction, which mirrors the unstable emulation poles into the left
    half-plane (``λ → −λ̄``) and keeps the stable ones.

    Parameters
    ----------
    params
        Machine parameters (the plant, and the controller's geometry and motor data).
    speeds
        Forward speeds [m/s], shape ``(M,)``.
    damping
        Synthetic viscous friction of the emulation law at the hand wheel
        [N m s/rad], scalar or ``(M,)``.
    rho
        Weight on the voltage deviation from the emulation law [1/V²], > 0;
        ``1 / U_max²`` (Bryson's voltage weight) when omitted.
    Q
        State weight, ``(n, n)`` or ``(M, n, n)``, positive semidefinite;
        :data:`FEEL_Q_SCALE` times the Bryson ``Q`` when omitted.
    C_F_hat
        Controller's front cornering stiffness [N/rad] (``params.C_F`` when omitted).
    back_emf_compensation
        Emulation law with ``K_B φ̇`` compensation (default on).
    full
        Use the ``sbw-full`` plant (gain 0 on the current in ``K_emul``).
    convention
        Rear-steering sign convention, ``"iso"`` or ``"paper"`` (plant and emulation).
    return_info
        Also return the :class:`LqrBatchInfo`.

    Returns
    -------
    K : numpy.ndarray
        Gains, shape ``(M, n)`` [V per state unit], ``u = −K x``.
    S : numpy.ndarray
        Riccati solutions of the expanded problem, shape ``(M, n, n)``.
    E : numpy.ndarray
        Closed-loop poles [1/s], shape ``(M, n)``, least stable first.
    info : LqrBatchInfo
        Only with ``return_info=True``.
    """
    Qp, r, Np, A, B = _feel_problem(
        params, speeds, damping, rho, Q, C_F_hat, back_emf_compensation, full, convention
    )
    M = A.shape[0]
    R3 = np.full((M, 1, 1), r)
    if all(np.all(np.isfinite(x)) for x in (A, B, Qp, Np)):
        # Weights built here: Qp is symmetric up to rounding (symmetrised as the
        # validation would), ρ > 0 and Qp − Np Npᵀ/ρ = Q was checked ⪰ 0 above, so
        # they need no second validation.
        Qs = 0.5 * (Qp + np.swapaxes(Qp, -1, -2))
        K, S, E, info = solve_stacked(A, B, Qs, R3, Np)
    else:  # let the validation name the non-finite entry
        K, S, E, info = lqr_batch(A, B, Qp, R3, Np, return_info=True)
    return _finish(K, S, E, info, return_info)
