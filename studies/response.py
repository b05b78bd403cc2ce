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
from scipy.linalg import expm

from ..models.parameters import ParameterError

__all__ = ["StepResponse", "step_response"]

FloatArray = NDArray[np.float64]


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
    Phi = np.empty((S, n, n))
    Gam = np.empty((S, n))
    for k in range(S):
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = A_[k] * h
        aug[:n, n] = B_[k] * h
        E = expm(aug)
        Phi[k], Gam[k] = E[:n, :n], E[:n, n]
    x = np.zeros((S, n_steps + 1, n))
    for j in range(n_steps):
        x[:, j + 1] = np.einsum("sij,sj->si", Phi, x[:, j]) + amplitude * Gam
    y = np.einsum("spn,stn->stp", C_, x) + amplitude * D_[:, None, :]
    t = np.linspace(0.0, t_final, n_steps + 1)
    return StepResponse(t=t, x=x, y=y)
