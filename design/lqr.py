"""Linear-quadratic regulators on the steer-by-wire plant, one point or many at once.

Every gain follows python-control's convention **u = −K x** in the plant's state order
(``sbw``: ``[beta, r, phi_dot, phi]``; ``sbw-full``: ``+ [i]``). The control input is
the motor voltage ``u`` [V], the first input of the plant; the driver's torque
``tau_D`` is a disturbance and is never used for control.

Problem
-------
For ``ẋ = A x + B u`` minimise ``J = ∫ (xᵀ Q x + uᵀ R u + 2 xᵀ N u) dt`` with
``R ≻ 0`` and ``Q − N R⁻¹ Nᵀ ⪰ 0``. The optimal law is ``u = −K x`` with
``K = R⁻¹ (Bᵀ S + Nᵀ)``, where ``S = Sᵀ ⪰ 0`` is the stabilising solution of the
continuous algebraic Riccati equation (ARE)

    ``Aᵀ S + S A − (S B + N) R⁻¹ (Bᵀ S + Nᵀ) + Q = 0``

and the closed-loop poles are the eigenvalues ``E`` of ``A − B K`` (all in the open
left half-plane).

Solvers
-------
* :func:`lqr` solves one ARE with :func:`scipy.linalg.solve_continuous_are` (generalised
  Schur method on the extended pencil, with the cross term ``s = N``).
* :func:`lqr_batch` solves ``M`` AREs without a Python loop over the points, in up to
  three stages, each on the points the previous one rejected:

  1. single input (``m = 1``, the steer-by-wire case): spectral factorisation. The
     closed-loop poles are the stable roots of the symmetric root locus
     ``p(s) p(−s) + n(−s)ᵀ Q̃ n(s) / r`` (an even polynomial, so a degree-``n``
     polynomial in ``s²`` whose roots are batched ``n × n`` companion eigenvalues),
     the gain follows from the closed-loop polynomial by Ackermann's formula and
     ``S`` from one Lyapunov solve (the cost of that gain, which is a Newton–Kleinman
     step). A point is accepted only at rounding-level residual (after at most one
     extra Newton step); the derivation is in ``_single_input_solution``.
  2. the batched eigen-decomposition of the stacked Hamiltonian matrices
     ``H = [[Ã, −B R⁻¹ Bᵀ], [−Q̃, −Ãᵀ]]`` (``Ã = A − B R⁻¹ Nᵀ``, ``Q̃ = Q − N R⁻¹ Nᵀ``)
     gives the stable invariant subspace ``[U₁; U₂]`` and ``S = U₂ U₁⁻¹``;
     Newton–Kleinman steps then polish ``S`` to rounding level.
  3. :func:`lqr` point by point.

  Lyapunov equations are solved as batched linear systems in the ``n(n+1)/2`` entries
  of the symmetric unknown. Every point is checked (relative ARE residual, closed-loop
  stability), and :class:`LqrBatchInfo` reports which stage solved which point.

Residual measure
----------------
The relative residual of a candidate ``S`` is
``‖Res‖_F / (2 ‖Aᵀ S‖_F + ‖(S B + N) R⁻¹ (Bᵀ S + Nᵀ)‖_F + ‖Q‖_F)``, the ARE residual
divided by the sizes of the terms that make it up (so rounding in forming the
residual itself is of order the machine epsilon).

Designs
-------
:func:`lqr_design` is LQR over a speed sweep with Bryson-rule weights
(:func:`bryson_weights`, :class:`BrysonMaxima`); :func:`feel_lqr_design` is the
feel-weighted LQR that stays as close as stability allows to the explicit emulation
law of :mod:`rwsteer.design.emulation`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, Literal, overload

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ..errors import RiccatiError
from ..models.linear import linearize_sweep, sorted_poles
from ..models.parameters import ParameterError, Parameters
from ..models.symbolic import check_convention
from .emulation import emulation_gains

__all__ = [
    "FEEL_Q_SCALE",
    "BrysonMaxima",
    "LqrBatchInfo",
    "RiccatiError",
    "bryson_weights",
    "feel_lqr_design",
    "feel_lqr_weights",
    "lqr",
    "lqr_batch",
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

_SYMMETRY_RTOL: Final = 1e-10
"""Largest accepted ``max|Q − Qᵀ| / max|Q|`` (and for ``R``): rounding, not asymmetry."""

_PSD_RTOL: Final = 1e-10
"""Accepted negative eigenvalue of ``Q − N R⁻¹ Nᵀ`` relative to ``‖Q‖₂ + ‖N R⁻¹ Nᵀ‖₂``."""

_R_COND_MAX: Final = 1e12
"""Largest accepted condition number of ``R`` (beyond it ``R⁻¹`` is not meaningful)."""

_MAX_NEWTON_STEPS: Final = 5


# --------------------------------------------------------------------- validation
def _finite_array(name: str, value: object) -> FloatArray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not an array of real numbers") from None
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = f"[{', '.join(str(int(i)) for i in bad)}]" if arr.ndim else ""
        raise ParameterError(
            f"{name}{where} = {float(arr[tuple(bad)])!r} is not finite; "
            "allowed: finite real entries"
        )
    return arr


def _stack_shared(
    name: str, value: object, tail: tuple[int, int], M: int
) -> tuple[FloatArray, bool]:
    """``value`` as ``(1, *tail)`` (shared, flag ``True``) or ``(M, *tail)`` (stacked).

    A scalar is accepted for a ``(1, 1)`` tail (a single-input ``R``).
    """
    arr = _finite_array(name, value)
    if arr.ndim == 0 and tail == (1, 1):
        arr = arr.reshape(1, 1)
    if arr.shape == tail:
        return arr[None], True
    if arr.shape == (M, *tail):
        return arr, False
    raise ParameterError(
        f"{name} has shape {arr.shape}; allowed: {tail} (shared) or {(M, *tail)} (stacked)"
        + (" or a scalar" if tail == (1, 1) else "")
    )


def _stack(name: str, value: object, tail: tuple[int, int], M: int) -> FloatArray:
    """``value`` as a stack ``(M, *tail)``: shared ``tail`` or stacked ``(M, *tail)``.

    A scalar is accepted for a ``(1, 1)`` tail (a single-input ``R``).
    """
    arr, shared = _stack_shared(name, value, tail, M)
    return np.broadcast_to(arr, (M, *tail)).copy() if shared else arr


def _point(k: int, M: int) -> str:
    return f"[{k}]" if M > 1 else ""


def _check_symmetric(name: str, X: FloatArray, M: int | None = None) -> FloatArray:
    """Symmetrised ``X``; raises if it is not symmetric. ``M`` labels the points in the
    message (default: ``X.shape[0]``; a shared matrix checked once is labelled with the
    stack size it stands for)."""
    scale = np.abs(X).max(axis=(-2, -1))
    asym = np.abs(X - np.swapaxes(X, -1, -2)).max(axis=(-2, -1))
    bad = asym > _SYMMETRY_RTOL * np.maximum(scale, np.finfo(float).tiny)
    if bad.any():
        k = int(np.argmax(bad))
        raise ParameterError(
            f"{name}{_point(k, X.shape[0] if M is None else M)} is not symmetric: "
            f"max|{name} − {name}ᵀ| = {asym[k]:.3g} with max|{name}| = {scale[k]:.3g}; "
            f"allowed: symmetric (relative asymmetry <= {_SYMMETRY_RTOL:g})"
        )
    out: FloatArray = 0.5 * (X + np.swapaxes(X, -1, -2))
    return out


def _validate(
    A: object, B: object, Q: object, R: object, N: object | None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Check and stack one problem or many; returns ``A, B, Q, R, N`` as ``(M, ...)``.

    Shared weights are checked once; the checks run over the stack only where a weight
    is stacked.
    """
    a = _finite_array("A", A)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3 or a.shape[1] != a.shape[2] or a.shape[1] == 0 or a.shape[0] == 0:
        raise ParameterError(
            f"A has shape {a.shape}; allowed: (n, n) or stacked (M, n, n) with n, M >= 1"
        )
    M, n = a.shape[0], a.shape[1]
    b = _finite_array("B", B)
    if b.ndim == 2:
        b = b[None]
    if b.ndim == 1 and b.shape == (n,):  # a single input given as a vector
        b = b.reshape(1, n, 1)
    if b.ndim != 3 or b.shape[1] != n or b.shape[2] == 0:
        raise ParameterError(
            f"B has shape {b.shape}; allowed: (n, m) or stacked (M, n, m) with n = {n}, m >= 1"
        )
    if b.shape[0] == 1 and M > 1:
        b = np.broadcast_to(b, (M, n, b.shape[2])).copy()
    if b.shape[0] != M:
        raise ParameterError(f"B has {b.shape[0]} stacked matrices for {M} matrices A")
    m = b.shape[2]
    q, q_shared = _stack_shared("Q", Q, (n, n), M)
    q = _check_symmetric("Q", q, M)
    r, r_shared = _stack_shared("R", R, (m, m), M)
    r = _check_symmetric("R", r, M)
    if N is None:
        nn, n_shared = np.zeros((1, n, m)), True
    else:
        nn, n_shared = _stack_shared("N", N, (n, m), M)
    if not (q_shared and r_shared and n_shared):  # check every point
        q = np.broadcast_to(q, (M, n, n))
        r = np.broadcast_to(r, (M, m, m))
        nn = np.broadcast_to(nn, (M, n, m))

    lam_r = r[:, 0, :] if m == 1 else np.linalg.eigvalsh(r)
    bad_r = ~(lam_r[:, 0] > 0) | (lam_r[:, 0] * _R_COND_MAX < lam_r[:, -1])
    if bad_r.any():
        k = int(np.argmax(bad_r))
        raise ParameterError(
            f"R{_point(k, M)} has eigenvalues from {lam_r[k, 0]:.6g} to {lam_r[k, -1]:.6g}; "
            f"allowed: positive definite (R ≻ 0) with condition number <= {_R_COND_MAX:g}"
        )
    if m == 1:  # N R⁻¹ Nᵀ = N Nᵀ / r, rank one with the eigenvalue |N|² / r
        NRN = (nn @ np.swapaxes(nn, -1, -2)) / r
        norm_NRN = (nn[:, :, 0] ** 2).sum(axis=-1) / r[:, 0, 0]
    else:
        NRN = nn @ np.linalg.solve(r, np.swapaxes(nn, -1, -2))
        norm_NRN = np.abs(np.linalg.eigvalsh(0.5 * (NRN + np.swapaxes(NRN, -1, -2)))).max(-1)
    lam_q = np.linalg.eigvalsh(0.5 * ((q - NRN) + np.swapaxes(q - NRN, -1, -2)))
    # ‖Q‖₂; without a cross term Q − N R⁻¹ Nᵀ is Q (symmetric already), so reuse.
    norm_q = np.abs(lam_q if N is None else np.linalg.eigvalsh(q)).max(axis=-1)
    bad_q = lam_q[:, 0] < -_PSD_RTOL * (norm_q + norm_NRN)
    if bad_q.any():
        k = int(np.argmax(bad_q))
        what = "Q − N R⁻¹ Nᵀ" if N is not None else "Q"
        raise ParameterError(
            f"{what}{_point(k, M)} has a negative eigenvalue {lam_q[k, 0]:.6g}; "
            f"allowed: positive semidefinite ({what} ⪰ 0)"
        )
    q = np.broadcast_to(q, (M, n, n)).copy()
    r = np.broadcast_to(r, (M, m, m)).copy()
    nn = np.broadcast_to(nn, (M, n, m)).copy()
    return a, b, q, r, nn


# --------------------------------------------------------------------- batched kernels
def _gain(B: FloatArray, R: FloatArray, N: FloatArray, S: FloatArray) -> FloatArray:
    """``K = R⁻¹ (Bᵀ S + Nᵀ)``, shape ``(M, m, n)``."""
    BtS_Nt = np.swapaxes(S @ B + N, -1, -2)
    if R.shape[-1] == 1:  # a division is what the 1 × 1 LU solve computes, without its overhead
        K1: FloatArray = BtS_Nt / R
        return K1
    K = np.linalg.solve(R, BtS_Nt)
    return np.asarray(K, dtype=np.float64)


def _residual(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, N: FloatArray, S: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ARE residual matrices, their relative sizes ``(M,)`` and the gains ``(M, m, n)``."""
    K = _gain(B, R, N, S)
    G = (S @ B + N) @ K  # (S B + N) R⁻¹ (Bᵀ S + Nᵀ)
    AtS = np.swapaxes(A, -1, -2) @ S
    res = AtS + np.swapaxes(AtS, -1, -2) - G + Q
    res = 0.5 * (res + np.swapaxes(res, -1, -2))
    num = np.linalg.norm(res, axis=(-2, -1))
    scale = (
        2.0 * np.linalg.norm(AtS, axis=(-2, -1))
        + np.linalg.norm(G, axis=(-2, -1))
        + np.linalg.norm(Q, axis=(-2, -1))
    )
    rel = np.where(scale > 0, num / np.where(scale > 0, scale, 1.0), num)
    return res, rel, K


def _hamiltonian_solution(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, N: FloatArray
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Stabilising ``S`` from the stable invariant subspaces of the Hamiltonians.

    Returns ``S`` (``(M, n, n)``, symmetrised, zero where it failed) and a mask of the
    points where the eigenvalues did not split cleanly into ``n`` stable and ``n``
    anti-stable ones or ``U₁`` was singular.
    """
    M, n = A.shape[0], A.shape[1]
    RinvNt = np.linalg.solve(R, np.swapaxes(N, -1, -2))
    RinvBt = np.linalg.solve(R, np.swapaxes(B, -1, -2))
    At = A - B @ RinvNt
    G = B @ RinvBt
    G = 0.5 * (G + np.swapaxes(G, -1, -2))
    Qt = Q - N @ RinvNt
    Qt = 0.5 * (Qt + np.swapaxes(Qt, -1, -2))
    H = np.empty((M, 2 * n, 2 * n))
    H[:, :n, :n] = At
    H[:, :n, n:] = -G
    H[:, n:, :n] = -Qt
    H[:, n:, n:] = -np.swapaxes(At, -1, -2)
    failed = ~np.all(np.isfinite(H), axis=(-2, -1))  # overflow in B R⁻¹ Bᵀ etc.
    H[failed] = 0.0
    w, V = np.linalg.eig(H)
    order = np.argsort(w.real, axis=-1, kind="stable")
    w_sorted = np.take_along_axis(w, order, axis=-1)
    # A clean split: n eigenvalues strictly left, n strictly right of the imaginary axis.
    gap = 1e-10 * np.abs(w).max(axis=-1)
    failed |= ~((w_sorted[:, n - 1].real < -gap) & (w_sorted[:, n].real > gap))
    U = np.take_along_axis(V, order[:, None, :n], axis=-1)
    U1, U2 = U[:, :n, :], U[:, n:, :]
    # S = U₂ U₁⁻¹  ⇔  U₁ᵀ Sᵀ = U₂ᵀ (plain transposes; the columns may be complex). A
    # nearly singular U₁ shows up as a large residual below; an exactly singular one
    # stops the batched solve, and then the singular points are found and set aside.
    try:
        S_c = np.linalg.solve(np.swapaxes(U1, -1, -2), np.swapaxes(U2, -1, -2))
    except np.linalg.LinAlgError:
        sv = np.linalg.svd(U1, compute_uv=False)
        singular = ~(sv[:, -1] > 1e-12 * sv[:, 0])
        failed |= singular
        U1 = np.where(singular[:, None, None], np.eye(n), U1)
        S_c = np.linalg.solve(np.swapaxes(U1, -1, -2), np.swapaxes(U2, -1, -2))
    S_c = np.swapaxes(S_c, -1, -2)
    S = S_c.real
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    failed |= ~np.all(np.isfinite(S), axis=(-2, -1))
    S = np.where(failed[:, None, None], 0.0, S)
    return S, failed


def _poly_from_roots(roots: ComplexArray) -> FloatArray:
    """Real coefficients (highest power first, monic) of ``Π (s − roots)``, ``(M, n + 1)``.

    The roots come in conjugate pairs (or are real), so the imaginary parts of the
    product are rounding and are dropped.
    """
    M, n = roots.shape
    a = np.zeros((M, n + 1), dtype=complex)
    a[:, 0] = 1.0
    for j in range(n):
        a[:, 1 : j + 2] -= roots[:, j, None] * a[:, : j + 1]
    out: FloatArray = a.real.copy()
    return out


def _single_input_solution(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, N: FloatArray
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Stabilising ``S`` of single-input problems (``m = 1``) by spectral factorisation.

    With the cross term folded in (``Ã = A − b Nᵀ/r``, ``Q̃ = Q − N Nᵀ/r``, so that
    ``u = −(K̃ + Nᵀ/r) x``), write ``(sI − Ã)⁻¹ b = n(s) / p(s)`` with the open-loop
    characteristic polynomial ``p(s) = det(sI − Ã) = sⁿ + c₁ sⁿ⁻¹ + … + cₙ`` and the
    numerator ``n(s) = adj(sI − Ã) b = Σₖ vₖ sⁿ⁻¹⁻ᵏ``. The Faddeev–LeVerrier recursion
    ``B₀ = I``, ``cₖ = −tr(Ã Bₖ₋₁)/k``, ``Bₖ = Ã Bₖ₋₁ + cₖ I`` gives both, with
    ``vₖ = Bₖ b``. The return-difference identity of the optimal loop,
    ``1 + n(−s)ᵀ Q̃ n(s) / (r p(s) p(−s)) = p_c(s) p_c(−s) / (p(s) p(−s))``, makes the
    closed-loop polynomial ``p_c(s) = det(sI − Ã + b K̃)`` the stable spectral factor of
    the even polynomial

        ``D(s) = p(s) p(−s) + n(−s)ᵀ Q̃ n(s) / r``  (symmetric root locus),

    a polynomial of degree ``n`` in ``w = s²``. Its roots (batched companion-matrix
    eigenvalues) give the closed-loop poles ``E = −√w`` (principal root, so
    ``Re E <= 0``); ``p_c = Π (s − E)``. Since ``det(sI − Ã + b K̃) = p(s) + K̃ n(s)``,
    matching coefficients gives the gain from ``K̃ vₖ₋₁ = αₖ − cₖ`` (``k = 1 … n``, one
    ``n × n`` solve with ``[v₀ … vₙ₋₁]``, the controllability matrix times a unit
    triangular Toeplitz matrix: Ackermann's formula). Finally ``S`` is the cost matrix
    of that gain, the Lyapunov solution of
    ``(Ã − b K̃)ᵀ S + S (Ã − b K̃) = −(Q̃ + r K̃ᵀ K̃)``. That is one Newton–Kleinman
    step from the pole-placement gain: the cost is stationary at the optimum, so
    ``S − S_opt = O(‖K̃ − K̃_opt‖²)`` and the ARE residual of ``S`` is of the same
    second order.

    The coefficient representation is what limits the accuracy (roots of ``D`` far
    apart, as with an electrical pole three decades above the chassis poles, are
    found with a relative error up to about ``ε max|E|² / |E|²``, and the Ackermann
    solve is as ill conditioned as the controllability matrix). The caller therefore
    accepts a point only when the residual of ``S`` is at rounding level and solves
    the others on the Hamiltonian path.

    Returns ``S`` (``(M, n, n)``, symmetric, zero where it failed) and a mask of the
    points where a step broke down: non-finite numbers, a closed-loop pole with
    ``Re E >= −10⁻¹⁰ max|E|`` (practically on the imaginary axis), or a singular
    Ackermann or Lyapunov system.
    """
    M, n = A.shape[0], A.shape[1]
    r = R[:, 0, 0]
    b = B[:, :, 0]
    g = N[:, :, 0] / r[:, None]  # Nᵀ/r as rows, (M, n)
    if g.any():
        At = A - b[:, :, None] * g[:, None, :]
        Qt = Q - r[:, None, None] * (g[:, :, None] * g[:, None, :])
        Qt = 0.5 * (Qt + np.swapaxes(Qt, -1, -2))
    else:  # no cross term: Ã = A, Q̃ = Q (symmetric already)
        At, Qt = A, Q
    with np.errstate(all="ignore"):  # overflow or 0/0 shows up as non-finite numbers
        # Faddeev–LeVerrier: c (M, n + 1), V = [v₀ … vₙ₋₁] (M, n, n).
        c = np.empty((M, n + 1))
        c[:, 0] = 1.0
        V = np.empty((M, n, n))
        V[:, :, 0] = b
        Bk = np.broadcast_to(np.eye(n), (M, n, n))
        diag = np.arange(n)
        for k in range(1, n + 1):
            AB = At @ Bk
            c[:, k] = -np.trace(AB, axis1=1, axis2=2) / k
            if k < n:
                Bk = AB
                Bk[:, diag, diag] += c[:, k, None]
                V[:, :, k] = np.einsum("mij,mj->mi", Bk, b)
        # D(s) / (−1)ⁿ as a monic polynomial in w, coefficients d[:, t] of wⁿ⁻ᵗ:
        # p(s) p(−s) = Σ_{i,j} (−1)ⁿ⁻ʲ cᵢ cⱼ s²ⁿ⁻ⁱ⁻ʲ (even powers: i + j = 2t) and
        # n(−s)ᵀ Q̃ n(s) = Σ_{j,k} (−1)ⁿ⁻¹⁻ʲ Γⱼₖ s²ⁿ⁻²⁻ʲ⁻ᵏ with Γ = Vᵀ Q̃ V
        # (even powers: j + k = 2(t − 1)).
        sign = (-1.0) ** np.arange(n + 1)
        cs = c * sign
        d = np.zeros((M, n + 1))
        for i in range(n + 1):
            for j in range(i % 2, n + 1, 2):
                d[:, (i + j) // 2] += c[:, i] * cs[:, j]
        Gam = np.swapaxes(V, -1, -2) @ Qt @ V
        for j in range(n):
            for k in range(j % 2, n, 2):
                d[:, (j + k) // 2 + 1] -= sign[j] * Gam[:, j, k] / r
        failed = ~np.all(np.isfinite(d), axis=-1) | ~np.all(np.isfinite(V), axis=(-2, -1))
        d[failed] = 0.0
        C = np.zeros((M, n, n))
        C[:, 0, :] = -d[:, 1:]
        C[:, diag[1:], diag[:-1]] = 1.0
        try:
            w = np.linalg.eigvals(C).astype(complex)
        except np.linalg.LinAlgError:  # QR iteration did not converge: leave it all
            return np.zeros((M, n, n)), np.ones(M, dtype=bool)  # to the Hamiltonian path
        E = -np.sqrt(w)
        failed |= ~(E.real.max(axis=-1) < -1e-10 * np.abs(E).max(axis=-1))
        alpha = _poly_from_roots(E)
        Kt, singular = _solve_stack(np.swapaxes(V, -1, -2), alpha[:, 1:] - c[:, 1:])
        failed |= singular
        Kt[failed] = 0.0
        Ac = At - b[:, :, None] * Kt[:, None, :]
        W = Qt + r[:, None, None] * (Kt[:, :, None] * Kt[:, None, :])
        S, singular = _lyapunov(Ac, -W)
        failed |= singular | ~np.all(np.isfinite(S), axis=(-2, -1))
    S[failed] = 0.0
    return S, failed


def _solve_stack(Mat: FloatArray, rhs: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Batched ``Mat x = rhs`` (``(M, k, k)``, ``(M, k)``) that survives singular members.

    :func:`numpy.linalg.solve` stops the whole stack at the first exactly singular matrix;
    then the numerically singular members (smallest singular value below ``k ε`` times
    the largest, or not finite) are replaced by the identity and the rest solved again,
    and as a last resort every member is solved on its own. Returns ``x`` (NaN where the
    member is singular) and the mask of singular members.
    """
    M, k = rhs.shape
    singular = ~np.all(np.isfinite(Mat), axis=(-2, -1)) | ~np.all(np.isfinite(rhs), axis=-1)
    if singular.any():
        Mat = np.where(singular[:, None, None], np.eye(k), Mat)
        rhs = np.where(singular[:, None], 0.0, rhs)
    x: FloatArray
    try:
        x = np.asarray(np.linalg.solve(Mat, rhs[:, :, None])[:, :, 0], dtype=np.float64)
    except np.linalg.LinAlgError:
        sv = np.linalg.svd(Mat, compute_uv=False)
        singular |= ~(sv[:, -1] > k * np.finfo(float).eps * sv[:, 0])
        Mat = np.where(singular[:, None, None], np.eye(k), Mat)
        try:
            x = np.asarray(np.linalg.solve(Mat, rhs[:, :, None])[:, :, 0], dtype=np.float64)
        except np.linalg.LinAlgError:
            x = np.zeros((M, k))
            for j in range(M):
                try:
                    x[j] = np.linalg.solve(Mat[j], rhs[j])
                except np.linalg.LinAlgError:
                    singular[j] = True
    x[singular] = np.nan
    return x, singular


@functools.lru_cache(maxsize=16)
def _lyapunov_pattern(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
    """Index maps and coefficient pattern of the symmetric Lyapunov operator.

    A symmetric ``X`` has the ``n(n+1)/2`` unknowns ``x_p = X[i_p, j_p]`` (``i_p <= j_p``,
    :func:`numpy.triu_indices` order); ``pair[i, j]`` is the index ``p`` of ``X[i, j]``.
    Row ``p`` of the operator is the ``(i_p, j_p)`` entry of
    ``Acᵀ X + X Ac = Σ_a Ac[a, i] X[a, j] + Σ_a X[i, a] Ac[a, j]``, linear in the entries
    of ``Ac``: ``L = Ac.reshape(n²) @ pattern`` with ``pattern`` of shape
    ``(n², (n(n+1)/2)²)``. Returns ``pair`` ``(n, n)``, the row indices ``(i_p, j_p)``
    stacked as ``(2, n(n+1)/2)`` and ``pattern``.
    """
    iu, ju = np.triu_indices(n)
    ns = iu.size
    pair = np.empty((n, n), dtype=np.intp)
    pair[iu, ju] = np.arange(ns)
    pair[ju, iu] = np.arange(ns)
    pattern = np.zeros((n, n, ns, ns))
    for p, (i, j) in enumerate(zip(iu, ju, strict=True)):
        for a in range(n):
            pattern[a, i, p, pair[a, j]] += 1.0  # Ac[a, i] X[a, j]
            pattern[a, j, p, pair[i, a]] += 1.0  # X[i, a] Ac[a, j]
    pattern.setflags(write=False)
    return pair, np.stack([iu, ju]), pattern.reshape(n * n, ns * ns)


def _lyapunov(Ac: FloatArray, C: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Symmetric solutions ``X`` of ``Acᵀ X + X Ac = C`` for symmetric ``C``, ``(M, n, n)``.

    The operator maps symmetric matrices to symmetric ones and is invertible when no
    two eigenvalues of ``Ac`` add up to zero (in particular when ``Ac`` is stable), so
    it is solved on the ``n(n+1)/2`` independent entries (a ``10 × 10`` system for
    ``n = 4`` instead of the ``16 × 16`` Kronecker form). Returns ``X`` (NaN at singular
    points) and the mask of those points.
    """
    M, n = Ac.shape[0], Ac.shape[1]
    pair, rows, pattern = _lyapunov_pattern(n)
    ns = rows.shape[1]
    L = (Ac.reshape(M, n * n) @ pattern).reshape(M, ns, ns)
    x, singular = _solve_stack(L, C[:, rows[0], rows[1]])
    X: FloatArray = x[:, pair]
    return X, singular


def _newton_step(
    A: FloatArray,
    B: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    N: FloatArray,
    S: FloatArray,
    active: NDArray[np.bool_],
) -> FloatArray:
    """One Newton–Kleinman correction of ``S`` at the ``active`` points.

    Newton's method on the Riccati map ``Ric(S)``: its derivative at ``S`` is
    ``ΔS ↦ A_cᵀ ΔS + ΔS A_c`` with ``A_c = A − B K(S)``, so the step solves the
    Lyapunov equation ``A_cᵀ ΔS + ΔS A_c = −Ric(S)`` and sets ``S ← S + ΔS``. It needs
    ``A_c`` stable (then the Lyapunov operator is invertible): callers pass points whose
    ``S`` is already close to the stabilising solution. Where the operator is
    numerically singular anyway, ``S`` is left unchanged and the residual and
    stability checks of the caller decide.
    """
    if not active.any():
        return S
    idx = np.flatnonzero(active)
    a, b, q, r, nn, s = A[idx], B[idx], Q[idx], R[idx], N[idx], S[idx]
    res, _, K = _residual(a, b, q, r, nn, s)
    d, singular = _lyapunov(a - b @ K, -res)
    out = S.copy()
    out[idx] = np.where(singular[:, None, None], s, s + d)
    return out


def _stable(A: FloatArray, B: FloatArray, K: FloatArray) -> tuple[ComplexArray, NDArray[np.bool_]]:
    """Sorted closed-loop poles ``(M, n)`` and a mask of the strictly stable points.

    Points with a non-finite gain (or closed-loop matrix) get NaN poles and count as not
    stable.
    """
    finite = np.all(np.isfinite(K), axis=(-2, -1))
    with np.errstate(all="ignore"):
        K0 = K if finite.all() else np.where(finite[:, None, None], K, 0.0)
        # One input: B K is an outer product; broadcasting computes the same numbers.
        Ac = A - (B * K0 if B.shape[-1] == 1 else B @ K0)
    finite &= np.all(np.isfinite(Ac), axis=(-2, -1))
    if not finite.all():
        Ac = np.where(finite[:, None, None], Ac, 0.0)
    E = np.linalg.eigvals(Ac).astype(complex)
    E[~finite] = complex("nan")
    ok = finite & np.all(np.isfinite(E), axis=-1) & (E.real.max(axis=-1) < 0.0)
    return sorted_poles(E), ok


def _check_rtol(rtol: object) -> float:
    if isinstance(rtol, bool) or not isinstance(rtol, int | float):
        raise ParameterError(f"rtol = {rtol!r} is not a real number; allowed: in (0, 1)")
    x = float(rtol)
    if not (0.0 < x < 1.0):
        raise ParameterError(f"rtol = {x!r} is not allowed; allowed: in (0, 1)")
    return x


def _check_newton_steps(steps: object) -> int:
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer):
        raise ParameterError(f"newton_steps = {steps!r} is not an integer")
    if not 0 <= int(steps) <= _MAX_NEWTON_STEPS:
        raise ParameterError(
            f"newton_steps = {steps!r} is not allowed; allowed: 0 .. {_MAX_NEWTON_STEPS}"
        )
    return int(steps)


# --------------------------------------------------------------------- one system
def _lqr_one(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, N: FloatArray, rtol: float
) -> tuple[FloatArray, FloatArray, ComplexArray, float]:
    """Validated single problem (2-D arrays): scipy, then up to two Newton polishes."""
    try:
        S = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise RiccatiError(
            "no stabilising Riccati solution: (A, B) must be stabilisable and "
            "(Q − N R⁻¹ Nᵀ, A − B R⁻¹ Nᵀ) must have no unobservable mode on the "
            f"imaginary axis (scipy: {exc})"
        ) from None
    if not np.all(np.isfinite(S)):
        raise RiccatiError(
            "no finite Riccati solution (the problem is too badly scaled or close to "
            "not stabilisable; rescale the states or the weights)"
        )
    S3 = (0.5 * (S + S.T))[None]
    A3, B3, Q3, R3, N3 = A[None], B[None], Q[None], R[None], N[None]
    for _ in range(2):  # polish only a stabilising solution whose residual is too large
        _, rel, K = _residual(A3, B3, Q3, R3, N3, S3)
        _, ok = _stable(A3, B3, K)
        if not ok[0] or rel[0] <= rtol:
            break
        S3 = _newton_step(A3, B3, Q3, R3, N3, S3, ok)
    _, rel, K = _residual(A3, B3, Q3, R3, N3, S3)
    E, ok = _stable(A3, B3, K)
    if not ok[0]:
        raise RiccatiError(
            f"the Riccati solution does not stabilise the plant: closed-loop pole "
            f"{complex(E[0, 0]):.6g} is not in the open left half-plane"
        )
    if not rel[0] <= rtol:
        raise RiccatiError(
            f"the Riccati solution is poor: relative residual {rel[0]:.3g} > rtol = {rtol:g} "
            "(the problem is badly conditioned; rescale the states or the weights)"
        )
    return K[0], S3[0], E[0], float(rel[0])


def lqr(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    N: ArrayLike | None = None,
    *,
    rtol: float = 1e-9,
) -> tuple[FloatArray, FloatArray, ComplexArray]:
    """Continuous-time LQR for one system, ``u = −K x`` (python-control's convention).

    Minimises ``∫ (xᵀ Q x + uᵀ R u + 2 xᵀ N u) dt`` for ``ẋ = A x + B u``.

    Parameters
    ----------
    A
        State matrix, shape ``(n, n)``.
    B
        Input matrix, shape ``(n, m)`` (a vector ``(n,)`` is one input).
    Q
        State weight, shape ``(n, n)``, symmetric.
    R
        Input weight, shape ``(m, m)``, symmetric positive definite (a scalar for
        ``m = 1``).
    N
        Cross weight, shape ``(n, m)``; zero when omitted. ``Q − N R⁻¹ Nᵀ`` must be
        positive semidefinite.
    rtol
        Largest accepted relative ARE residual (see the module docstring).

    Returns
    -------
    K : numpy.ndarray
        Gain, shape ``(m, n)``, ``K = R⁻¹ (Bᵀ S + Nᵀ)``, ``u = −K x``.
    S : numpy.ndarray
        Stabilising ARE solution, shape ``(n, n)``, symmetric.
    E : numpy.ndarray
        Closed-loop poles (eigenvalues of ``A − B K``) [1/s], shape ``(n,)``, sorted
        like :func:`rwsteer.models.sorted_poles` (least stable first).

    Raises
    ------
    ParameterError
        Wrong shapes, non-finite entries, non-symmetric ``Q`` or ``R``, ``R`` not
        positive definite, ``Q − N R⁻¹ Nᵀ`` not positive semidefinite.
    RiccatiError
        No stabilising solution, a residual above ``rtol`` after two Newton polishing
        steps, or a closed loop that is not stable.

    Examples
    --------
    >>> import numpy as np
    >>> K, S, E = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), 1.0)
    >>> np.round(K, 6)  # double integrator: K = [√(q₁/r), √(q₂/r + 2√(q₁/r))]
    array([[1.      , 1.732051]])
    """
    tol = _check_rtol(rtol)
    a2 = _finite_array("A", A)
    if a2.ndim != 2:
        raise ParameterError(
            f"A has shape {a2.shape}; allowed: (n, n) (use lqr_batch for stacked systems)"
        )
    a, b, q, r, nn = _validate(a2, B, Q, R, N)
    K, S, E, _ = _lqr_one(a[0], b[0], q[0], r[0], nn[0], tol)
    return K, S, E


# --------------------------------------------------------------------- many systems
@dataclass(frozen=True, kw_only=True)
class LqrBatchInfo:
    """How :func:`lqr_batch` solved each point.

    Attributes
    ----------
    fallbacks : int
        Number of points solved individually by :func:`lqr` because the batched
        solutions failed a check.
    fallback_indices : tuple of int
        Their positions in the stack.
    residuals : numpy.ndarray
        Relative ARE residual of every returned solution, shape ``(M,)``.
    newton_steps : int
        Newton–Kleinman polishing steps applied to the batched solutions.
    rtol : float
        Residual tolerance every returned solution meets.
    spectral_points : int
        Number of points solved on the single-input spectral-factorisation path
        (``m = 1`` and ``newton_steps >= 1`` only; see :func:`lqr_batch`).
    hamiltonian_indices : tuple of int
        Positions of the points solved on the batched Hamiltonian path: every point
        when the fast path does not apply, otherwise the points it rejected. Those of
        them that fail again are the ``fallback_indices``.
    """

    fallbacks: int
    fallback_indices: tuple[int, ...]
    residuals: FloatArray
    newton_steps: int
    rtol: float
    spectral_points: int = 0
    hamiltonian_indices: tuple[int, ...] = ()


_SPECTRAL_RTOL: Final = 1e-14
"""Largest relative ARE residual accepted from the spectral-factorisation path.

Far below the default ``rtol`` on purpose: the batched Hamiltonian path with one Newton
step reaches rounding level (``~1e-16``), and a point the fast path solves less well is
handed to that path rather than returned less accurate than before. On the reference
machine (1–40 m/s, ``sbw`` and ``sbw-full``, Bryson and feel weights) the fast path
stays below ``1e-14``.
"""


def _hamiltonian_batch(
    a: FloatArray,
    b: FloatArray,
    q: FloatArray,
    r: FloatArray,
    nn: FloatArray,
    steps: int,
) -> tuple[FloatArray, FloatArray, ComplexArray, FloatArray, NDArray[np.bool_]]:
    """Hamiltonian solution and ``steps`` Newton steps: ``K, S, E``, residuals, failures.

    A failure is a point where the eigenvalues did not split, ``U₁`` was singular or the
    closed loop is not strictly stable; the caller adds the residual test.
    """
    S, failed = _hamiltonian_solution(a, b, q, r, nn)
    # Where the split succeeded, A − B K(S) has (to the accuracy of S) the n stable
    # Hamiltonian eigenvalues, so the Newton–Kleinman Lyapunov operator is invertible;
    # a poor S is caught by the residual and stability checks after the steps.
    for _ in range(steps):
        S = _newton_step(a, b, q, r, nn, S, ~failed)
    _, rel, K = _residual(a, b, q, r, nn, S)
    E, ok = _stable(a, b, K)
    return K, S, E, rel, failed | ~ok


def _lqr_batch_impl(
    A: object,
    B: object,
    Q: object,
    R: object,
    N: object | None,
    rtol: float,
    newton_steps: int,
    *,
    spectral: bool = True,
) -> tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]:
    """:func:`lqr_batch`; ``spectral=False`` skips the single-input path (for tests)."""
    tol = _check_rtol(rtol)
    steps = _check_newton_steps(newton_steps)
    a, b, q, r, nn = _validate(A, B, Q, R, N)
    return _solve_validated(a, b, q, r, nn, tol, steps, spectral)


def _solve_validated(
    a: FloatArray,
    b: FloatArray,
    q: FloatArray,
    r: FloatArray,
    nn: FloatArray,
    tol: float,
    steps: int,
    spectral: bool,
) -> tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]:
    """The solver stages on validated, stacked problems (see :func:`lqr_batch`)."""
    M = a.shape[0]
    n_spectral = 0
    if spectral and b.shape[2] == 1 and steps >= 1:
        # Spectral factorisation and one Lyapunov solve (a Newton–Kleinman step from the
        # pole-placement gain), then the remaining steps.
        S, failed = _single_input_solution(a, b, q, r, nn)
        for _ in range(steps - 1):
            S = _newton_step(a, b, q, r, nn, S, ~failed)
        _, rel, K = _residual(a, b, q, r, nn, S)
        E, ok = _stable(a, b, K)
        accept_tol = min(tol, _SPECTRAL_RTOL)
        # A stabilising S short of rounding level (poles decades apart) gets one more
        # Newton step, which is cheaper than the Hamiltonian path and, Newton being
        # quadratic, usually enough; what is still short goes to that path.
        polish = ~failed & ok & ~(rel <= accept_tol)
        if polish.any():
            idx = np.flatnonzero(polish)
            S[idx] = _newton_step(a, b, q, r, nn, S, polish)[idx]
            _, rel[idx], K[idx] = _residual(a[idx], b[idx], q[idx], r[idx], nn[idx], S[idx])
            E[idx], ok[idx] = _stable(a[idx], b[idx], K[idx])
        accepted = ~failed & ok & (rel <= accept_tol)
        n_spectral = int(np.count_nonzero(accepted))
        ham = np.flatnonzero(~accepted)
        bad = np.zeros(M, dtype=bool)
        if ham.size:
            K_h, S_h, E_h, rel_h, bad_h = _hamiltonian_batch(
                a[ham], b[ham], q[ham], r[ham], nn[ham], steps
            )
            K[ham], S[ham], E[ham], rel[ham] = K_h, S_h, E_h, rel_h
            bad[ham] = bad_h
    else:
        ham = np.arange(M)
        K, S, E, rel, bad = _hamiltonian_batch(a, b, q, r, nn, steps)
    bad |= ~(rel <= tol)
    fallback = np.flatnonzero(bad)
    for k in fallback:
        try:
            K_k, S_k, E_k, rel_k = _lqr_one(a[k], b[k], q[k], r[k], nn[k], tol)
        except RiccatiError as exc:
            raise RiccatiError(f"point [{int(k)}] of {M}: {exc}") from None
        K[k], S[k], E[k], rel[k] = K_k, S_k, E_k, rel_k
    info = LqrBatchInfo(
        fallbacks=len(fallback),
        fallback_indices=tuple(int(k) for k in fallback),
        residuals=rel,
        newton_steps=steps,
        rtol=tol,
        spectral_points=n_spectral,
        hamiltonian_indices=tuple(int(k) for k in ham),
    )
    return K, S, E, info


@overload
def lqr_batch(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    N: ArrayLike | None = ...,
    *,
    rtol: float = ...,
    newton_steps: int = ...,
    return_info: Literal[False] = ...,
) -> tuple[FloatArray, FloatArray, ComplexArray]: ...


@overload
def lqr_batch(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    N: ArrayLike | None = ...,
    *,
    rtol: float = ...,
    newton_steps: int = ...,
    return_info: Literal[True],
) -> tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]: ...


def lqr_batch(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    N: ArrayLike | None = None,
    *,
    rtol: float = 1e-9,
    newton_steps: int = 1,
    return_info: bool = False,
) -> (
    tuple[FloatArray, FloatArray, ComplexArray]
    | tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]
):
    """LQR for ``M`` stacked systems at once, ``u = −K x`` (python-control's convention).

    The Riccati equations are solved together. Single-input problems (``m = 1``) with
    ``newton_steps >= 1`` first take the spectral-factorisation path (symmetric root
    locus, Ackermann's formula, one Lyapunov solve for ``S``, then ``newton_steps − 1``
    Newton–Kleinman steps; see the module docstring); a point is accepted from it only
    with a strictly stable closed loop and a relative residual at rounding level
    (``<= min(rtol, 10⁻¹⁴)``, after one extra Newton step if needed), otherwise it goes
    on to the next stage. Multi-input problems, ``newton_steps = 0`` and the rejected
    points take the batched Hamiltonian path (eigen-decomposition, ``S = U₂ U₁⁻¹``, then
    ``newton_steps`` batched Newton–Kleinman corrections). A point is rejected from the
    Hamiltonian path when its eigenvalues do not split into
    ``n`` with real part below ``−10⁻¹⁰ max|λ|`` and ``n`` above ``+10⁻¹⁰ max|λ|`` (a
    closed-loop pole practically on the imaginary axis), when ``U₁`` is numerically
    singular, when its relative residual exceeds ``rtol`` or when its closed loop is not
    strictly stable; rejected points are solved again one by one with :func:`lqr`
    (scipy's generalised Schur method, which handles those cases more robustly). The
    returned solutions all satisfy ``residual <= rtol`` with a strictly stable closed
    loop, whichever path produced them.

    Parameters
    ----------
    A
        State matrices, shape ``(M, n, n)`` (``(n, n)`` is one system).
    B
        Input matrices, shape ``(M, n, m)`` or shared ``(n, m)``.
    Q
        State weights, shared ``(n, n)`` or stacked ``(M, n, n)``, symmetric.
    R
        Input weights, shared ``(m, m)`` (a scalar for ``m = 1``) or stacked
        ``(M, m, m)``, symmetric positive definite.
    N
        Cross weights, shared ``(n, m)`` or stacked ``(M, n, m)``; zero when omitted.
    rtol
        Largest accepted relative ARE residual.
    newton_steps
        Newton–Kleinman polishing steps on the batched solutions (0 .. 5; one is
        usually enough: Newton converges quadratically from the eigenvector solution).
        On the single-input path the Lyapunov solve that gives ``S`` from the
        pole-placement gain is the first of them; with ``0`` that path is skipped.
    return_info
        Also return an :class:`LqrBatchInfo` (which path solved which point, residuals).

    Returns
    -------
    K : numpy.ndarray
        Gains, shape ``(M, m, n)``.
    S : numpy.ndarray
        ARE solutions, shape ``(M, n, n)``.
    E : numpy.ndarray
        Closed-loop poles [1/s], shape ``(M, n)``, least stable first per row.
    info : LqrBatchInfo
        Only with ``return_info=True``.

    Raises
    ------
    ParameterError
        Invalid shapes or weights (as :func:`lqr`), naming the first bad point.
    RiccatiError
        A point that the per-point fallback cannot solve either (its index is named).
    """
    K, S, E, info = _lqr_batch_impl(A, B, Q, R, N, rtol, newton_steps)
    if return_info:
        return K, S, E, info
    return K, S, E


# --------------------------------------------------------------------- Bryson weights
def _positive(name: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise ParameterError(f"{name} = {value!r} is not a real number; allowed: > 0 {unit}")
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ParameterError(f"{name} = {x!r} {unit} is not allowed; allowed: finite, > 0")
    return x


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
                self, name, _positive(f"BrysonMaxima.{name}", getattr(self, name), unit)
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
    P = Parameters.reference() if params is None else params
    if not isinstance(P, Parameters):
        raise ParameterError(f"params must be a Parameters instance, got {type(P).__name__}")
    mx = BrysonMaxima() if maxima is None else maxima
    if not isinstance(mx, BrysonMaxima):
        raise ParameterError(f"maxima must be a BrysonMaxima, got {type(mx).__name__}")
    if isinstance(states, str) or len(states) == 0:
        raise ParameterError(f"states = {states!r}; allowed: a non-empty sequence of names")
    u = P.U_max if u_max is None else _positive("u_max", u_max, "V")
    x_max = np.array([mx.state_maximum(s, P.i_H) for s in states])
    return np.diag(1.0 / x_max**2), np.array([[1.0 / u**2]])


# --------------------------------------------------------------------- designs
def _plant(
    params: Parameters, speeds: ArrayLike, full: bool, convention: str
) -> tuple[FloatArray, FloatArray, tuple[str, ...]]:
    """Stacked ``A (M, n, n)`` and the voltage column ``B (M, n, 1)`` of the sbw plant."""
    if not isinstance(params, Parameters):
        raise ParameterError(
            f"params must be a rwsteer Parameters instance, got {type(params).__name__}"
        )
    check_convention(convention)
    if not isinstance(full, bool):
        raise ParameterError(f"full = {full!r}; allowed: True or False")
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
        Weights as in :func:`lqr_batch` (shared or stacked over the speeds); Bryson's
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
    K, S, E, info = _lqr_batch_impl(A, B, Q, R, N, 1e-9, 1)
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
    r = 1.0 / params.U_max**2 if rho is None else _positive("rho", rho, "1/V^2")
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
    q, _ = _stack_shared("Q", Q, (n, n), M)  # a shared Q is checked once
    q = _check_symmetric("Q", q, M)
    lam = np.linalg.eigvalsh(q)
    bad = lam[:, 0] < -_PSD_RTOL * np.abs(lam).max(axis=-1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ParameterError(
            f"Q{_point(k, M)} has a negative eigenvalue {lam[k, 0]:.6g}; "
            "allowed: positive semidefinite (Q ⪰ 0)"
        )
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
        K, S, E, info = _solve_validated(A, B, Qs, R3, Np, 1e-9, 1, True)
    else:  # let the validation name the non-finite entry
        K, S, E, info = _lqr_batch_impl(A, B, Qp, R3, Np, 1e-9, 1)
    return _finish(K, S, E, info, return_info)
