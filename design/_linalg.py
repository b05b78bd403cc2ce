"""Batched balancing and characteristic polynomials shared by the designs.

One implementation of each, used by :mod:`rwsteer.design.damping`, its batched solver
:mod:`rwsteer.design._damping_batch` and the Riccati solvers of
:mod:`rwsteer.design.riccati`:

* :func:`balancing_scales`: an exact (powers of two) diagonal similarity that evens out
  the row and column norms of stacked matrices;
* :func:`charpoly`, :func:`adjugate_charpoly`, :func:`affine_charpoly`: characteristic
  polynomials ``det(sI − A)``, the numerator ``adj(sI − A) u`` of ``(sI − A)⁻¹ u`` and
  the affine family ``det(sI − A₀ − d M)`` for a rank-one ``M``, all from one
  controller-Hessenberg reduction (no eigenvalues);
* :func:`poly_from_roots`: the monic polynomial with given roots (for closed-loop
  polynomials from poles that are already known).

Every function works on stacks: ``N`` problems along the first axis, computed with
elementwise products and sums over the small axes only (no ``matmul``, whose BLAS
path may depend on the batch), so each row's result is independent of the other rows.
Polynomials are arrays of coefficients in **ascending** powers along the last axis
(``c[..., k]`` multiplies ``s**k``), as in :mod:`numpy.polynomial`.

Why Hessenberg. ``numpy.poly`` takes eigenvalues and multiplies out ``Π (s − λᵢ)``;
that is accurate for the coefficients of a well-conditioned spectrum, but a
polynomial that is a *difference* of two characteristic polynomials (``q`` below)
loses its small coefficients to cancellation, and coefficients that are exactly zero
come out as round-off. The reduction here is an orthogonal similarity (Householder)
after an exact balancing, so it is backward stable, and it gives ``q`` directly,
without a difference.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "adjugate_charpoly",
    "affine_charpoly",
    "balancing_scales",
    "charpoly",
    "poly_from_roots",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

_MAX_STEP = 64.0
"""Largest ``|log₂|`` change of one balancing scale per sweep.

Far beyond any physical imbalance (it only binds where a row-to-column ratio overflows,
e.g. subnormal against unit entries), and it keeps the scales of a few sweeps far from
overflow.
"""


def _as_stack(name: str, A: FloatArray) -> FloatArray:
    arr = np.asarray(A, dtype=float)
    if arr.ndim != 3 or arr.shape[1] != arr.shape[2] or arr.shape[1] == 0:
        raise ValueError(f"{name} has shape {arr.shape}; allowed: a stack (N, n, n), n >= 1")
    return arr


# ------------------------------------------------------------------------ balancing
def balancing_scales(A: FloatArray, *, sweeps: int = 3) -> FloatArray:
    """Diagonal similarity ``D`` (powers of two) balancing each matrix of a stack.

    ``D⁻¹ A D`` has comparable off-diagonal row and column 1-norms, as LAPACK's
    balancing (``gebal`` without permutations), but with all indices updated together
    in a few vectorised sweeps. The scales are powers of two, so the similarity is
    exact in floating point: eigenvalues and characteristic polynomials are those of
    ``A`` bit for bit, while a later reduction works on a matrix whose norm is not
    dominated by a badly scaled state. For one scaling common to several matrices
    (e.g. the vertices of a polytope), pass the envelope
    ``np.max(np.abs(mats), axis=0)[None]``.

    Parameters
    ----------
    A
        Real matrices, shape ``(N, n, n)``, finite (any units; only the magnitudes
        of the off-diagonal entries matter).
    sweeps
        Number of balancing sweeps, >= 0 (three suffice for the plants here: each
        sweep roughly halves the remaining ``log₂`` imbalance).

    Returns
    -------
    numpy.ndarray
        Diagonals ``d`` of ``D``, shape ``(N, n)``, exact powers of two;
        ``(D⁻¹ A D)[k, i, j] = A[k, i, j] d[k, j] / d[k, i]``. Rows and columns whose
        off-diagonal part is zero keep the scale 1.

    Raises
    ------
    ValueError
        ``A`` is not a stack of square matrices or ``sweeps`` is negative.
    """
    A = _as_stack("A", A)
    if isinstance(sweeps, bool) or not isinstance(sweeps, int) or sweeps < 0:
        raise ValueError(f"sweeps = {sweeps!r}; allowed: an integer >= 0")
    N, n, _ = A.shape
    off = ~np.eye(n, dtype=bool)
    log_d = np.zeros((N, n))
    B = np.abs(A) * off
    for _ in range(sweeps):
        col = B.sum(axis=1)
        row = B.sum(axis=2)
        ok = (col > 0.0) & (row > 0.0)
        with np.errstate(divide="ignore", over="ignore"):
            ratio = np.where(ok, row, 1.0) / np.where(ok, col, 1.0)  # may overflow to inf
            step = np.clip(np.round(0.5 * np.log2(ratio)), -_MAX_STEP, _MAX_STEP)
        e = np.where(ok, step, 0.0)
        f = np.exp2(e)
        B = B * f[:, None, :] / f[:, :, None]
        log_d += e
    out: FloatArray = np.exp2(log_d)
    return out


# ------------------------------------------------------- controller-Hessenberg form
def _householder(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit ``w`` and ``α`` with ``(I − 2wwᵀ) x = α e₁`` per row of ``x`` ``(N, m)``."""
    nx = np.sqrt(np.sum(x * x, axis=1))
    alpha = np.where(x[:, 0] >= 0.0, -nx, nx)
    w = x.copy()
    w[:, 0] -= alpha
    nw = np.sqrt(np.sum(w * w, axis=1))
    w /= np.where(nw > 0.0, nw, 1.0)[:, None]  # x = 0: w = 0, the identity
    return w, alpha


def _hessenberg_polys(
    A: FloatArray, u: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The controller-Hessenberg reduction of ``(A, u)`` and its polynomials.

    With ``d = balancing_scales(A)``, an orthogonal ``Q = P₀ P₁ … P_{n−2}`` (Householder
    reflections ``P_k = I − 2 w_k w_kᵀ`` acting on the indices ``k:``) gives
    ``Qᵀ D⁻¹ u = α e₁`` and ``H = Qᵀ (D⁻¹ A D) Q`` upper Hessenberg. La Budde's recursion
    gives the characteristic polynomials ``χ_k`` of the trailing blocks ``H[k:, k:]``,
    and the first column of ``adj(sI − H)`` is ``x_k = (Π_{i<k} h_{i+1,i}) χ_{k+1}``.

    Returns ``chi`` ``(n + 1, N, n + 1)`` (``chi[k]`` ascending, ``chi[n] = 1``), the
    products ``β_k = Π_{i<k} h_{i+1,i}`` ``(N, n)``, ``α`` ``(N,)``, the reflectors
    ``W`` ``(N, max(n − 1, 1), n)`` (``W[:, k, k:] = w_k``) and ``d`` ``(N, n)``.
    """
    N, n, _ = A.shape
    d = balancing_scales(A)
    H = A * d[:, None, :] / d[:, :, None]
    n_refl = max(n - 1, 1)
    W = np.zeros((N, n_refl, n))
    w, alpha = _householder(u / d)
    for k in range(n_refl):
        if k > 0:
            w, _ = _householder(H[:, k:, k - 1])
        wc = w[:, :, None]
        H[:, k:, :] -= 2.0 * wc * np.sum(wc * H[:, k:, :], axis=1, keepdims=True)
        wr = w[:, None, :]
        H[:, :, k:] -= 2.0 * np.sum(H[:, :, k:] * wr, axis=2, keepdims=True) * wr
        W[:, k, k:] = w
    sub = np.diagonal(H, offset=-1, axis1=1, axis2=2)  # h_{k+1,k}, (N, n-1)
    chi = np.zeros((n + 1, N, n + 1))
    chi[n, :, 0] = 1.0
    for k in range(n - 1, -1, -1):
        c = np.zeros((N, n + 1))
        c[:, 1:] = chi[k + 1, :, :-1]
        c -= H[:, k, k, None] * chi[k + 1]
        prod = np.ones(N)
        for m in range(k + 1, n):
            prod = prod * sub[:, m - 1]
            c -= (H[:, k, m] * prod)[:, None] * chi[m + 1]
        chi[k] = c
    beta = np.concatenate([np.ones((N, 1)), np.cumprod(sub, axis=1)], axis=1)  # (N, n)
    return chi, beta, alpha, W, d


def charpoly(A: FloatArray) -> FloatArray:
    """Characteristic polynomials ``det(sI − A)`` of stacked real matrices.

    From a Hessenberg reduction after exact balancing (see the module docstring); the
    coefficients are those of a nearby matrix (backward stable), with no eigenvalues.

    Parameters
    ----------
    A
        Real matrices, shape ``(N, n, n)``, finite [1/s for state matrices].

    Returns
    -------
    numpy.ndarray
        Monic coefficients in ascending powers, shape ``(N, n + 1)`` (``p[:, n] = 1``;
        ``p[:, k]`` in [1/s^(n − k)]).
    """
    A = _as_stack("A", A)
    e1 = np.zeros(A.shape[:2])
    e1[:, 0] = 1.0  # the first reflection is then diag(−1, 1, …): exact
    chi, *_ = _hessenberg_polys(A, e1)
    return np.ascontiguousarray(chi[0])


def adjugate_charpoly(A: FloatArray, u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``det(sI − A)`` and ``adj(sI − A) u``, the numerator of ``(sI − A)⁻¹ u``.

    For the transfer function from a single input, ``(sI − A)⁻¹ u = n(s) / p(s)`` with
    ``p = det(sI − A)`` and the vector polynomial ``n(s) = adj(sI − A) u`` (degree at
    most ``n − 1``). Both come from the controller-Hessenberg form of ``(A, u)``:
    ``n(s) = α D Q x(s)`` with ``x`` the first column of ``adj(sI − H)`` (see
    ``_hessenberg_polys``), so no matrix powers (unlike the Faddeev–LeVerrier or Krylov
    forms) and no eigenvalues.

    Parameters
    ----------
    A
        Real matrices, shape ``(N, n, n)``, finite.
    u
        Input vectors, shape ``(N, n)``, finite.

    Returns
    -------
    p : numpy.ndarray
        Monic ``det(sI − A)``, ascending, shape ``(N, n + 1)``.
    X : numpy.ndarray
        Shape ``(N, n, n)``: ``X[k, i, j]`` is the coefficient of ``s**j`` in the
        ``i``-th entry of ``adj(sI − A[k]) u[k]``.
    """
    A = _as_stack("A", A)
    u = np.asarray(u, dtype=float)
    if u.shape != A.shape[:2]:
        raise ValueError(f"u has shape {u.shape}; allowed: {A.shape[:2]} for A {A.shape}")
    chi, beta, alpha, W, d = _hessenberg_polys(A, u)
    n = A.shape[1]
    X = beta[:, :, None] * np.swapaxes(chi[1:, :, :n], 0, 1)  # x_k = β_k χ_{k+1}
    for k in range(W.shape[1] - 1, -1, -1):  # X ← P₀ P₁ … X, the last reflection first
        wc = W[:, k, k:, None]
        X[:, k:, :] -= 2.0 * wc * np.sum(wc * X[:, k:, :], axis=1, keepdims=True)
    X *= alpha[:, None, None] * d[:, :, None]
    return np.ascontiguousarray(chi[0]), X


def affine_charpoly(A0: FloatArray, M: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``p₀, q`` with ``det(sI − A₀ − dM) = p₀(s) + d q(s)``, for stacked matrices.

    With ``M = u vᵀ`` of rank one, the matrix determinant lemma gives
    ``q(s) = −vᵀ adj(sI − A₀) u`` (the numerator of :func:`adjugate_charpoly`, here
    contracted with ``v`` in Hessenberg coordinates), exactly affine in ``d`` and
    without the cancelling difference of two characteristic polynomials. The
    ``s^{n−1}`` coefficient of ``q`` is set to the exact ``−tr M``, so that a degree
    drop (``tr M = 0``) is exact rather than round-off.

    Parameters
    ----------
    A0, M
        Shapes ``(N, n, n)``; every ``M[k]`` of rank at most one (it is factored from
        its largest column, which is exact for a matrix with a single non-zero column).

    Returns
    -------
    p0 : numpy.ndarray
        Monic, ascending, shape ``(N, n + 1)``.
    q : numpy.ndarray
        Ascending, shape ``(N, n)`` (degree at most ``n − 1``).
    """
    A0 = _as_stack("A0", A0)
    M = _as_stack("M", M)
    if M.shape != A0.shape:
        raise ValueError(f"M has shape {M.shape}; allowed: {A0.shape} (as A0)")
    N = A0.shape[0]
    rows = np.arange(N)
    # rank-one factors M = u vᵀ from the largest column (exact for a single column)
    j = np.argmax(np.sum(M * M, axis=1), axis=1)
    u = M[rows, :, j]
    i = np.argmax(np.abs(u), axis=1)
    piv = u[rows, i]
    v = M[rows, i, :] / np.where(piv != 0.0, piv, 1.0)[:, None]
    chi, beta, alpha, W, d = _hessenberg_polys(A0, u)
    # q = −vᵀ (α D Q x) = −α Σ_k (Qᵀ D v)_k β_k χ_{k+1}: transform v forward (n
    # numbers per row) rather than the polynomial vector x back.
    n = A0.shape[1]
    vh = v * d
    for k in range(W.shape[1]):
        w = W[:, k, k:]
        vh[:, k:] -= 2.0 * w * np.sum(w * vh[:, k:], axis=1, keepdims=True)
    q = -alpha[:, None] * np.sum((vh * beta).T[:, :, None] * chi[1:, :, :n], axis=0)
    q[:, -1] = -np.trace(M, axis1=1, axis2=2)
    return np.ascontiguousarray(chi[0]), q


# ------------------------------------------------------------------ from the roots
def poly_from_roots(roots: ArrayLike) -> FloatArray:
    """Real monic polynomials ``Π (s − rᵢ)`` with the given roots, row by row.

    The roots of each row must come in complex-conjugate pairs (or be real), so that
    the product is real; the imaginary parts left by rounding are dropped. Use it when
    the roots are what is known (e.g. closed-loop poles); for a matrix use
    :func:`charpoly`, which does not go through eigenvalues.

    Parameters
    ----------
    roots
        Shape ``(N, n)``, complex (or real).

    Returns
    -------
    numpy.ndarray
        Monic coefficients in ascending powers, shape ``(N, n + 1)``.
    """
    r = np.asarray(roots, dtype=complex)
    if r.ndim != 2:
        raise ValueError(f"roots has shape {r.shape}; allowed: (N, n)")
    N, n = r.shape
    a = np.zeros((N, n + 1), dtype=complex)  # highest power first while building
    a[:, 0] = 1.0
    for j in range(n):
        a[:, 1 : j + 2] -= r[:, j, None] * a[:, : j + 1]
    out: FloatArray = np.ascontiguousarray(a.real[:, ::-1])
    return out
