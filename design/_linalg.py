"""Batched balancing and characteristic polynomials shared by the designs.

One implementation of each, used by the certificates of
:mod:`rwsteer.design.certificates` (and through them :mod:`rwsteer.design.robust`),
:mod:`rwsteer.design.damping`, its batched solver :mod:`rwsteer.design._damping_batch`
and the Riccati solvers of :mod:`rwsteer.design.riccati`:

* :func:`balance`: LAPACK's balancing (``dgebal`` scaling, as
  :func:`scipy.linalg.matrix_balance` with ``permute=False``), an exact (powers of two)
  diagonal similarity that evens out the row and column norms, for stacked matrices;
  :func:`common_balance`: one such scaling for a whole set of matrices;
* :func:`charpoly`, :func:`adjugate_charpoly`, :func:`affine_charpoly`: characteristic
  polynomials ``det(sI − A)``, the numerator ``adj(sI − A) u`` of ``(sI − A)⁻¹ u`` and
  the affine family ``det(sI − A₀ − d M)`` for a rank-one ``M``, all from one
  controller-Hessenberg reduction (no eigenvalues) after :func:`balance`;
* :func:`poly_from_roots`: the monic polynomial with given roots (for closed-loop
  polynomials from poles that are already known).
* :func:`expm_batched`: matrix exponentials of a stack (scaling and squaring, Taylor),
  for the zero-order-hold discretisations of many small systems at once.

Every function works on stacks: ``N`` problems along the first axis, computed with
elementwise products and sums over the small axes only (no ``matmul``, whose BLAS
path may depend on the batch), so each row's result is independent of the other rows
(the balancing gives LAPACK's result for each matrix, whichever path it takes; see
:func:`balance`). Polynomials are arrays of coefficients in **ascending** powers along
the last axis (``c[..., k]`` multiplies ``s**k``), as in :mod:`numpy.polynomial`.

Why Hessenberg. ``numpy.poly`` takes eigenvalues and multiplies out ``Π (s − λᵢ)``;
that is accurate for the coefficients of a well-conditioned spectrum, but a
polynomial that is a *difference* of two characteristic polynomials (``q`` below)
loses its small coefficients to cancellation, and coefficients that are exactly zero
come out as round-off. The reduction here is an orthogonal similarity (Householder)
after an exact balancing, so it is backward stable, and it gives ``q`` directly,
without a difference.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError

__all__ = [
    "adjugate_charpoly",
    "affine_charpoly",
    "balance",
    "charpoly",
    "common_balance",
    "expm_batched",
    "poly_from_roots",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]


def _as_stack(name: str, A: FloatArray) -> FloatArray:
    arr = np.asarray(A, dtype=float)
    if arr.ndim != 3 or arr.shape[1] != arr.shape[2] or arr.shape[1] == 0:
        raise ValueError(f"{name} has shape {arr.shape}; allowed: a stack (N, n, n), n >= 1")
    return arr


# ------------------------------------------------------------------------ balancing
_GEBAL_FACTOR: Final = 0.95
"""``dgebal``'s ``FACTOR``: a scaling is applied only if it cuts ``c + r`` below 95 %."""

_GEBAL_SCALE_EXP: Final = 970
"""``log₂`` of ``dgebal``'s ``SFMAX1 = 1 / SFMIN1``, ``SFMIN1 = DLAMCH('S') / DLAMCH('P')``.

A step that would take an accumulated scale to ``2^±970`` or beyond is skipped.
"""

_NORM_LOW: Final = 2.0**-440
_NORM_HIGH: Final = 2.0**440
"""Range of the row and column 2-norms handled by the vectorised loop.

A norm in it comes from a vector whose largest entry ``x`` is within ``2^±441`` (at
least the norm over ``√n``, at most the norm), so ``x²`` and the sum of squares are
normal numbers (squares that underflow are below half an ulp of the sum), and none of
``dgebal``'s guards (under- and overflow of ``c``, ``r``, their largest entries and
``f`` at ``2^±969``) can act while the doubling and halving loops go on: those keep
``c f``, ``r / f`` and their largest entries between ``min(c, r) / √n`` and
``max(c, r)``, and ``f`` within ``2^±440``.
"""

_K_MAX: Final = 440
"""Bound on ``|k|`` of one step, ``f = 2^k``, for norms in ``[_NORM_LOW, _NORM_HIGH]``."""

_BATCH_MIN: Final = 16
"""Smallest stack balanced by the vectorised loop (below it, one LAPACK call per matrix)."""


def _balance_lapack(A: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``dgebal`` job ``'S'`` on one matrix, through :func:`scipy.linalg.matrix_balance`."""
    import scipy.linalg as sla  # here: small stacks and extreme entries only (~0.3 s import)

    # scipy casts the (unused) permutation vector to int, which warns for scalings
    # beyond the int range; the scalings themselves are exact.
    with np.errstate(invalid="ignore"):
        B, (t, _) = sla.matrix_balance(A, permute=False, separate=True)
    return np.asarray(B, dtype=float), np.asarray(t, dtype=float)


def _pow2(k: NDArray[np.int64]) -> FloatArray:
    """``2.0 ** k`` exactly, for integers ``|k| <= 1022`` (built from the bits)."""
    out: FloatArray = ((k + 1023) << 52).view(np.float64)
    return out


def _balance_vectorised(A: FloatArray) -> tuple[FloatArray, NDArray[np.int64], BoolArray]:
    """The ``dgebal`` ``'S'`` loop on every matrix of a stack at once.

    Returns the balanced stack, the exponents ``e`` of the scalings (``t = 2^e``) and a
    flag per matrix that met a non-zero row or column norm outside
    ``[_NORM_LOW, _NORM_HIGH]``, where the loop might differ from ``dgebal``'s; flagged
    matrices are left part-way and must be balanced by LAPACK. Each sweep works on the
    matrices that the previous one changed.
    """
    B = np.array(A, dtype=float, copy=True)
    N, n, _ = B.shape
    exp = np.zeros((N, n), dtype=np.int64)
    flagged = np.zeros(N, dtype=bool)
    idx = np.arange(N)
    max_exp = 0  # largest |exp| so far: dgebal's guard on the scale is far while it is small
    mantissa = np.int64((1 << 52) - 1)
    while idx.size:
        whole = idx.size == N
        Bs = B if whole else B[idx]
        es = exp if whole else exp[idx]
        live = np.ones(idx.size, dtype=bool)
        changed = np.zeros(idx.size, dtype=bool)
        for i in range(n):
            row, col = Bs[:, i, :], Bs[:, :, i]
            with np.errstate(over="ignore"):  # out of range: flagged below
                r = np.sqrt(np.einsum("ij,ij->i", row, row))
                c = np.sqrt(np.einsum("ij,ij->i", col, col))
            ok = (np.minimum(r, c) >= _NORM_LOW) & (np.maximum(r, c) <= _NORM_HIGH)
            ok &= live
            if not ok.all():
                odd = np.flatnonzero(live & ~ok)
                # dgebal skips an index whose row or column is zero; any other norm out
                # of range (under- or overflowed squares included) goes to LAPACK.
                zero = ~np.any(row[odd] != 0.0, axis=1) | ~np.any(col[odd] != 0.0, axis=1)
                live[odd[~zero]] = False
                r, c = np.where(ok, r, 1.0), np.where(ok, c, 1.0)
            # dgebal doubles f while c f < r / (2 f) and halves it while c / (2 f) >= r f:
            # f = 2^k, k = floor(q / 2) with q = ceil(log₂(r / c)), which is exactly the
            # difference of the binary exponents of r and c, plus one if c's mantissa is
            # the smaller (r and c are positive normal numbers: read from the bits).
            rb, cb = r.view(np.int64), c.view(np.int64)
            q = (rb >> 52) - (cb >> 52) + ((cb & mantissa) < (rb & mantissa))
            k = q >> 1
            f, g = _pow2(k), _pow2(-k)
            apply = ok & (c * f + r * g < _GEBAL_FACTOR * (c + r))
            if max_exp + _K_MAX >= _GEBAL_SCALE_EXP:
                # dgebal's guard: no step takes a scale to 2^±970 (exact in exponents).
                s, e_i = es[:, i] + k, es[:, i]
                apply &= ~((k < 0) & (e_i < 0) & (s <= -_GEBAL_SCALE_EXP))
                apply &= ~((k > 0) & (e_i > 0) & (s >= _GEBAL_SCALE_EXP))
            a = np.flatnonzero(apply)
            if a.size == 0:
                continue
            # As dscal: row i times 1 / f first, then column i times f (so the diagonal
            # entry too, in that order).
            if 4 * a.size > idx.size:  # most matrices: all in place, the others times 1
                k = np.where(apply, k, 0)
                Bs[:, i, :] *= _pow2(-k)[:, None]
                Bs[:, :, i] *= _pow2(k)[:, None]
                es[:, i] += k
            else:
                Bs[a, i, :] *= g[a, None]
                Bs[a, :, i] *= f[a, None]
                es[a, i] += k[a]
            changed |= apply
            max_exp = max(max_exp, int(np.abs(es[a, i]).max()))
        if not whole:
            B[idx] = Bs
            exp[idx] = es
        flagged[idx[~live]] = True
        idx = idx[changed & live]
    return B, exp, flagged


def balance(A: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Power-of-two diagonal balancing of each matrix of a stack, as LAPACK's ``dgebal``.

    The algorithm is the scaling of ``dgebal`` with job ``'S'`` (no permutations), the
    one :func:`scipy.linalg.matrix_balance` with ``permute=False`` calls. It sweeps over
    the indices ``i = 0 … n−1`` in order; for each it takes the 2-norms ``c`` of column
    ``i`` and ``r`` of row ``i`` (diagonal included) of the current matrix and the power
    of two ``f = 2^k``, ``k = ⌊⌈log₂(r / c)⌉ / 2⌋`` (so ``r / 2 <= c f² < 2 r``: what
    ``dgebal``'s doubling and halving loops end at), and it divides row ``i`` by ``f``
    and multiplies column ``i`` by ``f`` if that cuts ``c + r`` below 95 %
    (``c f + r / f < 0.95 (c + r)``) and keeps the accumulated scale inside ``2^±970``.
    Indices with a zero row or column are skipped. The sweeps repeat until one changes
    nothing.

    Stacks of 16 matrices or more run that loop on all matrices at once in numpy
    (``k`` read exactly from the binary exponents of ``r`` and ``c``; each sweep only
    on the matrices the previous one changed), which is several times faster than a
    LAPACK call per matrix and gives the same scalings and matrices bit for bit, as
    long as every non-zero row and column norm met is in ``[2^-440, 2^440]``. There the
    squares and their sums are normal numbers and ``dgebal``'s under- and overflow
    guards on the norms cannot act. A matrix that meets a norm outside that range
    (entries near under- or overflow, subnormal ones, or scalings that grow towards the
    ends of the double range) is balanced by :func:`scipy.linalg.matrix_balance`
    instead, where LAPACK's own guards decide; so are smaller stacks, for which the
    per-call overhead of numpy is the larger cost. Either way each matrix gets LAPACK's
    result, whatever the rest of the batch. (The norms here are ``sqrt(Σ x²)`` in
    double precision, ``dgebal``'s come from the BLAS ``dnrm2``; the two can differ in
    the last bit, which changes a decision only if ``r / c`` or the 95 % test is within
    an ulp of its threshold. The tests compare with scipy bit for bit.)

    The scalings are powers of two, so the similarity is exact in floating point as
    long as no entry under- or overflows on the way: ``Ã`` has the eigenvalues and the
    characteristic polynomial of ``A`` bit for bit, while a later reduction or
    eigensolver works on a matrix whose norm is not dominated by a badly scaled state.

    Parameters
    ----------
    A
        Real matrices, shape ``(N, n, n)`` with ``n >= 1``, finite (any units; only the
        magnitudes of the entries matter).

    Returns
    -------
    A_bal : numpy.ndarray
        The balanced matrices ``Ã_k = diag(t_k)⁻¹ A_k diag(t_k)``, shape ``(N, n, n)``
        (a new array).
    t : numpy.ndarray
        The scalings, shape ``(N, n)``, exact powers of two:
        ``Ã[k, i, j] = A[k, i, j] t[k, j] / t[k, i]``.

    Raises
    ------
    ValueError
        ``A`` is not a stack of square matrices, or has a non-finite entry.

    See Also
    --------
    common_balance : one scaling for a whole set of matrices.

    Examples
    --------
    >>> A = np.array([[[-1.0, 4096.0], [1.0 / 64.0, -2.0]]])
    >>> A_bal, t = balance(A)
    >>> t
    array([[128.  ,   0.25]])
    >>> A_bal
    array([[[-1.,  8.],
            [ 8., -2.]]])
    """
    A = _as_stack("A", A)
    if not np.all(np.isfinite(A)):
        raise ValueError("A has a non-finite entry; allowed: finite matrices")
    N, n, _ = A.shape
    if N < _BATCH_MIN:
        B = np.empty_like(A)
        t = np.empty((N, n))
        lapack = list(range(N))
    else:
        B, exp, flagged = _balance_vectorised(A)
        t = np.ldexp(1.0, exp)
        lapack = np.flatnonzero(flagged).tolist()
    for k in lapack:
        B[k], t[k] = _balance_lapack(A[k])
    return B, t


def common_balance(mats: FloatArray) -> FloatArray:
    """One power-of-two diagonal scaling for a whole set of matrices.

    The entrywise envelope ``E = max_i |A_i|`` is balanced by :func:`balance` (so with
    ``dgebal``'s scaling), and its scaling ``t`` serves every matrix of the set:
    ``diag(t)⁻¹ A_i diag(t)`` has no row or column much larger than the others for any
    ``i``. A common quantity in balanced coordinates (e.g. one Lyapunov matrix ``P̃``
    for the vertices of a polytope) is then one in the original coordinates too
    (``P = diag(t) P̃ diag(t)``).

    Parameters
    ----------
    mats
        Real matrices, shape ``(k, n, n)`` with ``k, n >= 1``, finite.

    Returns
    -------
    numpy.ndarray
        The scaling ``t``, shape ``(n,)``, exact powers of two.

    Raises
    ------
    ValueError
        ``mats`` is not a non-empty stack of square matrices, or has a non-finite entry.

    Examples
    --------
    >>> mats = np.array([[[-1.0, 1024.0], [1.0, -2.0]], [[-3.0, 256.0], [4.0, 0.0]]])
    >>> common_balance(mats)
    array([16.,  1.])
    """
    mats = _as_stack("mats", mats)
    if mats.shape[0] == 0:
        raise ValueError("mats has no matrix; allowed: a stack (k, n, n), k >= 1")
    _, t = balance(np.max(np.abs(mats), axis=0)[None])
    out: FloatArray = t[0]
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

    With ``(D⁻¹ A D, d) = balance(A)``, an orthogonal ``Q = P₀ P₁ … P_{n−2}`` (Householder
    reflections ``P_k = I − 2 w_k w_kᵀ`` acting on the indices ``k:``) gives
    ``Qᵀ D⁻¹ u = α e₁`` and ``H = Qᵀ (D⁻¹ A D) Q`` upper Hessenberg. La Budde's recursion
    gives the characteristic polynomials ``χ_k`` of the trailing blocks ``H[k:, k:]``,
    and the first column of ``adj(sI − H)`` is ``x_k = (Π_{i<k} h_{i+1,i}) χ_{k+1}``.

    Returns ``chi`` ``(n + 1, N, n + 1)`` (``chi[k]`` ascending, ``chi[n] = 1``), the
    products ``β_k = Π_{i<k} h_{i+1,i}`` ``(N, n)``, ``α`` ``(N,)``, the reflectors
    ``W`` ``(N, max(n − 1, 1), n)`` (``W[:, k, k:] = w_k``) and ``d`` ``(N, n)``.
    """
    N, n, _ = A.shape
    H, d = balance(A)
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


# ------------------------------------------------------------------------ exponential
def expm_batched(M: ArrayLike) -> FloatArray:
    """Matrix exponentials of stacked square matrices ``(S, n, n)`` in one vectorised pass.

    (Shared by the sampled-data analysis of :mod:`rwsteer.design.sampled` and the step
    responses of :mod:`rwsteer.studies.response`, which re-exports it.)

    Scaling and squaring with a degree-18 Taylor polynomial: each matrix is scaled by
    ``2^-s`` so that its 1-norm is at most 1/2 (truncation error below
    ``0.5¹⁹/19! ≈ 2e-23`` relative), then squared back ``s`` times. Matches
    :func:`scipy.linalg.expm` to a few ulps times the condition of the exponential,
    at a fraction of its cost for many small matrices.
    """
    A = np.asarray(M, dtype=float)
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ParameterError(f"expected stacked square matrices (S, n, n), got shape {A.shape}")
    norm = np.abs(A).sum(axis=1).max(axis=1)
    s = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.5))).astype(int)
    X = A / (2.0**s)[:, None, None]
    n = A.shape[1]
    eye = np.broadcast_to(np.eye(n), A.shape)
    E = eye + X
    term = X
    for k in range(2, 19):
        term = term @ X / k
        E = E + term
    for j in range(int(s.max(initial=0))):
        sq = E @ E
        E = np.where((s > j)[:, None, None], sq, E)
    return np.asarray(E, dtype=float)
