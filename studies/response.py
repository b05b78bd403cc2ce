"""Exact step responses of linear models on a time grid (zero-order hold is exact for a step).

For a constant input the solution of ``ẋ = A x + B u`` over one step ``h`` is
``x⁺ = Φ x + Γ u`` with ``[[Φ, Γ], [0, I]] = expm([[A, B], [0, 0]] h)``; on a uniform
grid one matrix exponential gives the whole response without integration error.
Stacks of systems (many speeds or designs) are propagated together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..design._linalg import expm_batched
from ..models.linear import LinearSweep
from ..models.parameters import GRAVITY, ParameterError, Parameters

__all__ = [
    "SIGNAL_ROWS",
    "StepResponse",
    "closed_loop",
    "expm_batched",
    "propagate_steps",
    "signal_rows",
    "step_response",
    "weave_metrics",
]

FloatArray = NDArray[np.float64]


def propagate_steps(Phi: ArrayLike, Gam: ArrayLike, n_steps: int, block: int = 32) -> FloatArray:
    """States of ``x⁺ = Φ x + Γ`` from ``x₀ = 0`` for ``n_steps`` steps, stacked systems.

    From rest under a constant input ``x_k = Σ_{i<k} Φ^i Γ``, hence the exact identity
    ``x_{k+j} = x_k + Φ^k x_j``: the first ``block`` states are stepped one by one and
    every further block of ``block`` states costs one batched matrix product (done as
    one contraction per state component: cheaper for small systems than one over all
    of them, with the same sums).

    Returns
    -------
    numpy.ndarray
        ``(S, n_steps + 1, n)``.
    """
    Phi = np.asarray(Phi, dtype=float)
    Gam = np.asarray(Gam, dtype=float)
    S, n = Gam.shape
    x = np.zeros((S, n_steps + 1, n))
    m = max(1, min(block, n_steps))
    for j in range(m):
        x[:, j + 1] = np.einsum("sij,sj->si", Phi, x[:, j]) + Gam
    first = x[:, 1 : m + 1]  # x_1 .. x_m
    Phi_m = np.linalg.matrix_power(Phi, m)
    Phi_k = Phi_m  # Φ^k for k = m, 2m, ...
    k = m
    while k < n_steps:
        count = min(m, n_steps - k)
        head = first[:, :count]
        for i in range(n):
            x[:, k + 1 : k + count + 1, i] = x[:, k, i][:, None] + np.einsum(
                "sj,stj->st", Phi_k[:, i], head
            )
        k += count
        Phi_k = Phi_k @ Phi_m
    return x


SIGNAL_ROWS = ("beta", "r", "theta", "a_y", "u", "i")
"""Rows of :func:`signal_rows`: the signals the studies plot and measure."""


def signal_rows(sweep: LinearSweep, params: Parameters, K: FloatArray | None) -> FloatArray:
    """Output rows ``(N, 6, n)`` for :data:`SIGNAL_ROWS` of a (closed-loop) sweep.

    ``θ`` is the state of a mechanical column or ``φ / i_H`` on the motor shaft;
    ``u = −K x``; the current is the state ``i`` of the full plant or
    ``(u − K_B φ̇) / R`` with the inductance neglected. The ``u`` and ``i`` rows are
    zero without a gain (mechanical columns).
    """
    N, n = sweep.A.shape[0], sweep.A.shape[1]
    C = np.zeros((N, 6, n))
    st = sweep.states
    C[:, 0, st.index("beta")] = 1.0
    C[:, 1, st.index("r")] = 1.0
    if "theta" in st:
        C[:, 2, st.index("theta")] = 1.0
    else:
        C[:, 2, st.index("phi")] = 1.0 / params.i_H
    C[:, 3, :] = sweep.C[:, sweep.outputs.index("a_y"), :]
    if K is not None:
        C[:, 4, :] = -K
        if "i" in st:
            C[:, 5, st.index("i")] = 1.0
        else:
            C[:, 5, :] = -K / params.R
            C[:, 5, st.index("phi_dot")] -= params.K_B / params.R
    return C


def closed_loop(sweep: LinearSweep, K: FloatArray | None) -> tuple[FloatArray, FloatArray]:
    """``A − B_u K`` (or the free-control ``A`` without a gain) and the ``τ_D`` column."""
    B_tau = sweep.B[:, :, sweep.inputs.index("tau_D")]
    if K is None:
        return np.array(sweep.A), np.array(B_tau)
    Bu = sweep.B[:, :, sweep.inputs.index("u")]
    return sweep.A - Bu[:, :, None] * K[:, None, :], np.array(B_tau)


@dataclass(frozen=True)
class StepResponse:
    """Response to a unit step of one input from rest.

    Attributes
    ----------
    t : numpy.ndarray
        Time grid [s], shape ``(T,)``.
    x : numpy.ndarray
        States, shape ``(S, T, n)`` for ``S`` stacked systems.
    y : numpy.ndarray
        Outputs ``C x + D u``, shape ``(S, T, p)``.
    """

    t: FloatArray
    x: FloatArray
    y: FloatArray


def step_response(
    A: ArrayLike,
    B: ArrayLike,
    C: ArrayLike,
    D: ArrayLike,
    t_final: float,
    *,
    n_steps: int = 2000,
    amplitude: float = 1.0,
) -> StepResponse:
    """Step response of one or many continuous-time systems on a uniform time grid.

    Parameters
    ----------
    A, B, C, D
        Matrices ``(n, n)``, ``(n,)`` or ``(n, 1)``, ``(p, n)``, ``(p,)`` or ``(p, 1)``,
        or stacks with a leading axis ``S``. ``B`` and ``D`` are the columns of the
        stepped input.
    t_final
        End time [s], finite and > 0.
    n_steps
        Number of time steps (the grid has ``n_steps + 1`` points).
    amplitude
        Step height in the input's unit.

    Returns
    -------
    StepResponse
    """
    if not (np.isfinite(t_final) and t_final > 0):
        raise ParameterError(f"t_final = {t_final!r} s is not allowed; allowed: finite, > 0")
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
        raise ParameterError(f"n_steps = {n_steps!r} is not allowed; allowed: integer >= 1")
    A_ = np.asarray(A, dtype=float)
    single = A_.ndim == 2
    A_ = A_[None] if single else A_
    S, n = A_.shape[0], A_.shape[1]
    B_ = np.asarray(B, dtype=float).reshape(S, n)
    C_ = np.asarray(C, dtype=float)
    C_ = np.broadcast_to(C_[None] if C_.ndim == 2 else C_, (S, C_.shape[-2], n))
    p = C_.shape[1]
    D_flat = np.asarray(D, dtype=float).reshape(-1)
    if D_flat.size == p:
        D_ = np.broadcast_to(D_flat, (S, p))
    elif D_flat.size == S * p:
        D_ = D_flat.reshape(S, p)
    else:
        raise ParameterError(f"D has {D_flat.size} entries; expected {p} or {S * p}")
    if not (np.all(np.isfinite(A_)) and np.all(np.isfinite(B_))):
        raise ParameterError("A and B must be finite")
    h = t_final / n_steps
    aug = np.zeros((S, n + 1, n + 1))
    aug[:, :n, :n] = A_ * h
    aug[:, :n, n] = B_ * h
    E = expm_batched(aug)
    Phi, Gam = E[:, :n, :n], E[:, :n, n]
    x = amplitude * propagate_steps(Phi, Gam, n_steps)
    y = np.einsum("spn,stn->stp", C_, x) + amplitude * D_[:, None, :]
    t = np.linspace(0.0, t_final, n_steps + 1)
    return StepResponse(t=t, x=x, y=y)


def weave_metrics(
    A: FloatArray,
    B_tau: FloatArray,
    C: FloatArray,
    *,
    frequency: float,
    amplitude: float,
) -> dict[str, FloatArray]:
    """Small-amplitude weave-test metrics of linear loops, from the frequency response.

    A steering robot imposes the hand-wheel angle ``θ = θ₀ sin ωt`` with ``θ₀`` chosen so
    that the lateral acceleration peaks at ``amplitude`` g. With the angle imposed, the
    responses are ``G = a_y/θ`` and ``T = τ_D/θ`` at ``jω``; from the free-control loop
    ``x' = A x + B_τ τ_D`` they are ``G = H_a / H_θ`` and ``T = 1 / H_θ`` with
    ``H = C (jωI − A)⁻¹ B_τ``, which exist whether the free-control loop is stable or not
    (the angle is imposed). At the instant ``a_y`` crosses zero rising:

    * ``weave_torque_gradient`` = ``g Re(T/G)`` [N m/g], the slope of the torque–a_y loop;
    * ``weave_torque_at_0g`` = ``amplitude · g · |Im(T/G)|`` [N m], its half-width;
    * ``weave_sensitivity`` = ``|G| / cos(arg G)`` in g per 100° of hand wheel, the slope
      of the angle–a_y loop.

    Parameters
    ----------
    A, B_tau, C
        Closed loops ``(N, n, n)``, their driver-torque columns ``(N, n)`` and the output
        rows ``(N, 6, n)`` of :func:`signal_rows` (``θ`` is row 2, ``a_y`` row 3).
    frequency
        Weave frequency [Hz].
    amplitude
        Peak lateral acceleration [g].

    Returns
    -------
    dict
        The three metrics, each ``(N,)``.
    """
    w = 2.0 * np.pi * frequency
    n = A.shape[1]
    lhs = 1j * w * np.eye(n)[None] - A
    x = np.linalg.solve(lhs, B_tau[:, :, None].astype(complex))[:, :, 0]
    y = np.einsum("nkj,nj->nk", C, x)
    H_theta, H_a = y[:, 2], y[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        torque_per_ay = 1.0 / H_a  # T / G [N m per m/s^2]
        G = H_a / H_theta  # [m/s^2 per rad]
        g100 = GRAVITY / np.radians(100.0)  # m/s^2 per rad in g per 100 deg
        return {
            "weave_torque_gradient": np.asarray(GRAVITY * torque_per_ay.real, dtype=float),
            "weave_torque_at_0g": np.asarray(
                amplitude * GRAVITY * np.abs(torque_per_ay.imag), dtype=float
            ),
            "weave_sensitivity": np.asarray(np.abs(G) / np.cos(np.angle(G)) / g100, dtype=float),
        }
