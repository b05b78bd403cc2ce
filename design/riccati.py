"""Continuous-time algebraic Riccati and Lyapunov equations, one system or many at once.

The generic numerics behind the LQR designs of :mod:`rwsteer.design.lqr` (kept apart
from them as python-control keeps its matrix equations apart from its state-feedback
designs). Nothing here knows about the steer-by-wire plant: the functions take any
``A``, ``B``, ``Q``, ``R``, ``N`` and follow python-control's convention **u = −K x**.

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

  1. single input (``m = 1``): spectral factorisation. The closed-loop poles are the
     stable roots of the symmetric root locus ``p(s) p(−s) + n(−s)ᵀ Q̃ n(s) / r`` (an
     even polynomial, so a degree-``n`` polynomial in ``s²`` whose roots are batched
     ``n × n`` companion eigenvalues), the gain follows from the closed-loop
     polynomial by Ackermann's formula and ``S`` from one Lyapunov solve (the cost of
     that gain, which is a Newton–Kleinman step). A point is accepted only at
     rounding-level residual (after at most one extra Newton step); the derivation is
     in ``_single_input_solution``.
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

Package-internal entry points
-----------------------------
:func:`psd_weight` and :func:`solve_stacked` are not in ``__all__``: they let a design
that builds admissible weights itself (:func:`rwsteer.design.feel_lqr_design`) check a
state weight the same way and skip the second validation of the stacked problem.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Final, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import bounded, finite_array, integer
from ..errors import ParameterError, RiccatiError
from ..models.linear import sorted_poles
from ._linalg import poly_from_roots

__all__ = [
    "LqrBatchInfo",
    "RiccatiError",
    "lqr",
    "lqr_batch",
    "lyapunov_batch",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

_SYMMETRY_RTOL: Final = 1e-10
"""Largest accepted ``max|Q − Qᵀ| / max|Q|`` (and for ``R``): rounding, not asymmetry."""

_PSD_RTOL: Final = 1e-10
"""Accepted negative eigenvalue of ``Q − N R⁻¹ Nᵀ`` relative to ``‖Q‖₂ + ‖N R⁻¹ Nᵀ‖₂``."""

_R_COND_MAX: Final = 1e12
"""Largest accepted condition number of ``R`` (beyond it ``R⁻¹`` is not meaningful)."""

_MAX_NEWTON_STEPS: Final = 5


# --------------------------------------------------------------------- validation
def _stack_shared(
    name: str, value: object, tail: tuple[int, int], M: int
) -> tuple[FloatArray, bool]:
    """``value`` as ``(1, *tail)`` (shared, flag ``True``) or ``(M, *tail)`` (stacked).

    A scalar is accepted for a ``(1, 1)`` tail (a single-input ``R``).
    """
    arr = finite_array(name, value)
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


def psd_weight(name: str, value: object, n: int, M: int) -> FloatArray:
    """A state weight checked like ``Q`` in :func:`lqr_batch`: symmetric and ``⪰ 0``.

    Package-internal (not in ``__all__``).

    Parameters
    ----------
    name
        Name of the weight in messages, e.g. ``"Q"``.
    value
        Shared ``(n, n)`` or stacked ``(M, n, n)`` finite real matrices.
    n, M
        State dimension and number of points.

    Returns
    -------
    numpy.ndarray
        Symmetrised weight, shape ``(1, n, n)`` when shared (checked once) or
        ``(M, n, n)``.

    Raises
    ------
    ParameterError
        Wrong shape, non-finite entries, not symmetric or not positive semidefinite
        (the message names the first bad point of a stack).
    """
    q, _ = _stack_shared(name, value, (n, n), M)
    q = _check_symmetric(name, q, M)
    lam = np.linalg.eigvalsh(q)
    bad = lam[:, 0] < -_PSD_RTOL * np.abs(lam).max(axis=-1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ParameterError(
            f"{name}{_point(k, M)} has a negative eigenvalue {lam[k, 0]:.6g}; "
            f"allowed: positive semidefinite ({name} ⪰ 0)"
        )
    return q


def _validate(
    A: object, B: object, Q: object, R: object, N: object | None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Check and stack one problem or many; returns ``A, B, Q, R, N`` as ``(M, ...)``.

    Shared weights are checked once; the checks run over the stack only where a weight
    is stacked.
    """
    a = finite_array("A", A)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3 or a.shape[1] != a.shape[2] or a.shape[1] == 0 or a.shape[0] == 0:
        raise ParameterError(
            f"A has shape {a.shape}; allowed: (n, n) or stacked (M, n, n) with n, M >= 1"
        )
    M, n = a.shape[0], a.shape[1]
    b = finite_array("B", B)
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


def _single_input_solution(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, N: FloatArray
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Stabilising ``S`` of single-input problems (``m = 1``) by spectral factorisation.

    With the cross term folded in (``Ã = A − b Nᵀ/r``, ``Q̃ = Q − N Nᵀ/r``, so that
    ``u = −(K̃ + Nᵀ/r) x``), write ``(sI − Ã)⁻¹ b = n(s) / p(s)`` with the open-loop
    characteristic polynomial ``p(s) = det(sI − Ã) = sⁿ + c₁ sⁿ⁻¹ + … + cₙ`` and the
    numerator ``n(s) = adj(sI − Ã) b = Σₖ vₖ sⁿ⁻¹⁻ᵏ``. The Faddeev–LeVerrier recursion
    ``B₀ = I``, ``cₖ = −tr(Ã Bₖ₋₁)/k``, ``Bₖ = Ã Bₖ₋₁ + cₖ I`` gives both, with
    ``vₖ = Bₖ b``. (The Hessenberg form of :func:`rwsteer.design._linalg.adjugate_charpoly`
    gives ``c`` and ``vₖ`` with smaller rounding errors, but it would need its own
    controllability test: for an input that misses a mode along a coordinate axis the
    recursion here leaves the Ackermann system (below) exactly singular, which is what
    hands such points to the Hamiltonian path, whereas after the orthogonal reduction
    the singularity is only at rounding level.) The return-difference identity of the
    optimal loop,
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
        alpha = poly_from_roots(E)[:, ::-1]  # highest power first, as c
        Kt, singular = _solve_stack(np.swapaxes(V, -1, -2), alpha[:, 1:] - c[:, 1:])
        failed |= singular
        Kt[failed] = 0.0
        Ac = At - b[:, :, None] * Kt[:, None, :]
        W = Qt + r[:, None, None] * (Kt[:, :, None] * Kt[:, None, :])
        S, singular = lyapunov_batch(Ac, -W)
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


def lyapunov_batch(Ac: FloatArray, C: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Symmetric solutions ``X`` of ``Acᵀ X + X Ac = C`` for symmetric ``C``, ``(M, n, n)``.

    The batched Lyapunov kernel of the Newton–Kleinman steps and of the pole-region
    certificates (:func:`rwsteer.design.certify_batch`); the per-matrix oracle is
    :func:`scipy.linalg.solve_continuous_lyapunov`.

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
    d, singular = lyapunov_batch(a - b @ K, -res)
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


# --------------------------------------------------------------------- one system
def _lqr_one(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, N: FloatArray, rtol: float
) -> tuple[FloatArray, FloatArray, ComplexArray, float]:
    """Validated single problem (2-D arrays): scipy, then up to two Newton polishes."""
    import scipy.linalg  # here: only the per-point path needs it (~0.3 s to import)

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
    tol = bounded("rtol", rtol, low=0.0, high=1.0)
    a2 = finite_array("A", A)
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
    tol = bounded("rtol", rtol, low=0.0, high=1.0)
    steps = integer("newton_steps", newton_steps, minimum=0, maximum=_MAX_NEWTON_STEPS)
    a, b, q, r, nn = _validate(A, B, Q, R, N)
    return solve_stacked(a, b, q, r, nn, rtol=tol, newton_steps=steps, spectral=spectral)


def solve_stacked(
    a: FloatArray,
    b: FloatArray,
    q: FloatArray,
    r: FloatArray,
    nn: FloatArray,
    *,
    rtol: float = 1e-9,
    newton_steps: int = 1,
    spectral: bool = True,
) -> tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo]:
    """The solver stages of :func:`lqr_batch` on admissible, stacked problems.

    Package-internal (not in ``__all__``): for callers that built the weights
    themselves and know them to be admissible, so that the validation of
    :func:`lqr_batch` is not repeated.

    Parameters
    ----------
    a, b, q, r, nn
        ``A (M, n, n)``, ``B (M, n, m)``, ``Q (M, n, n)`` symmetric, ``R (M, m, m)``
        symmetric positive definite, ``N (M, n, m)`` with ``Q − N R⁻¹ Nᵀ ⪰ 0``, all
        finite (as :func:`lqr_batch` validates them).
    rtol
        Largest accepted relative ARE residual, in ``(0, 1)``.
    newton_steps
        Newton–Kleinman steps, ``0 .. 5`` (see :func:`lqr_batch`).
    spectral
        Try the single-input spectral-factorisation path first (``False`` only in
        tests that force the Hamiltonian path).

    Returns
    -------
    K : numpy.ndarray
        Gains, shape ``(M, m, n)``, ``u = −K x``.
    S : numpy.ndarray
        ARE solutions, shape ``(M, n, n)``.
    E : numpy.ndarray
        Closed-loop poles [1/s], shape ``(M, n)``, least stable first.
    info : LqrBatchInfo
        Which path solved which point.

    Raises
    ------
    RiccatiError
        A point that the per-point fallback cannot solve either.
    """
    tol, steps = rtol, newton_steps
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
