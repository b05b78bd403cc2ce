"""The shared balancing and characteristic-polynomial helpers of ``rwsteer.design._linalg``.

References: :func:`numpy.poly` (eigenvalues multiplied out), python-control's
frequency response of a state-space system (a linear solve), determinants
(:func:`numpy.linalg.det`) at sample points, closed forms (2 × 2 matrices,
triangular and companion matrices), and for the balancing LAPACK's own ``dgebal``
through :func:`scipy.linalg.matrix_balance` (bit for bit), never the code under test.

Tolerances. Coefficients are compared on the scale where the roots live: with
``γ = max(1, ‖A‖_F)`` (a bound on every eigenvalue modulus) the error measure is
``max_k |Δc_k| γ^k / max_k |c_k| γ^k``. Both the Hessenberg reduction and the
eigenvalue route are backward stable, so on that scale each is within a small multiple
of ``n ε`` of the exact coefficients for the well-scaled random matrices drawn here
(observed below ``1e-14``); ``COEF_RTOL = 1e-11`` leaves three decades of margin and
would still catch any wrong term (an error in one product of the recursion is of the
size of the coefficients). The old route to ``q``, a difference of two characteristic
polynomials, cancels; comparisons with it get ``CANCEL_RTOL = 1e-9``.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from rwsteer.design import emulation_closed_loop_family
from rwsteer.design._linalg import (
    adjugate_charpoly,
    affine_charpoly,
    balance,
    charpoly,
    common_balance,
    poly_from_roots,
)
from rwsteer.models import Parameters

FloatArray = NDArray[np.float64]

COEF_RTOL = 1e-11  # backward-stable coefficients on the pole disc (module docstring)
CANCEL_RTOL = 1e-9  # against references that subtract two charpolys (module docstring)

# Well-scaled entries: zero or 1e-2 <= |x| <= 10. (Tiny non-zero entries next to unit
# ones make the balancing scales extreme, up to 2^±192; the results are then accurate
# in the balanced coordinates but not entry by entry in the original ones, which is
# what the identities below check.)
entries = st.one_of(
    st.just(0.0),
    st.floats(1e-2, 10.0),
    st.floats(-10.0, -1e-2),
)


def matrices(max_n: int = 6) -> st.SearchStrategy[FloatArray]:
    """Stacks ``(N, n, n)`` of random real matrices, ``1 <= n <= max_n``, ``1 <= N <= 4``."""
    return st.tuples(st.integers(1, 4), st.integers(1, max_n)).flatmap(
        lambda s: arrays(np.float64, (s[0], s[1], s[1]), elements=entries)
    )


def scaled_error(got: FloatArray, ref: FloatArray, gamma: float) -> float:
    """``max_k |got_k − ref_k| γ^k / max_k |ref_k| γ^k`` (ascending coefficients)."""
    w = gamma ** np.arange(ref.size)
    return float(np.max(np.abs(got - ref) * w) / np.max(np.abs(ref) * w))


def gamma_of(A: FloatArray) -> float:
    return max(1.0, float(np.linalg.norm(A)))


# ------------------------------------------------------------------------ charpoly
@settings(max_examples=80)
@given(A=matrices())
def test_charpoly_matches_numpy_poly(A: FloatArray) -> None:
    p = charpoly(A)
    assert p.shape == (A.shape[0], A.shape[1] + 1)
    assert np.all(p[:, -1] == 1.0)  # monic
    for k in range(A.shape[0]):
        ref = np.real(np.poly(A[k]))[::-1]
        # COEF_RTOL: both backward stable, compared on the pole disc (module docstring)
        assert scaled_error(p[k], ref, gamma_of(A[k])) <= COEF_RTOL


@settings(max_examples=50)
@given(A=arrays(np.float64, (3, 2, 2), elements=entries))
def test_charpoly_of_2x2_is_s2_minus_trace_s_plus_det(A: FloatArray) -> None:
    p = charpoly(A)
    for k in range(3):
        a, b, c, d = A[k].ravel()
        ref = np.array([a * d - b * c, -(a + d), 1.0])
        assert scaled_error(p[k], ref, gamma_of(A[k])) <= COEF_RTOL


@settings(max_examples=50)
@given(coeffs=arrays(np.float64, st.integers(1, 6), elements=entries))
def test_charpoly_of_companion_matrix_is_its_polynomial(coeffs: FloatArray) -> None:
    """The companion matrix of ``sⁿ + c_{n−1} sⁿ⁻¹ + … + c₀`` has exactly that polynomial."""
    n = coeffs.size
    C = np.zeros((n, n))
    C[0, :] = -coeffs[::-1]  # first row: −c_{n−1} … −c₀
    C[np.arange(1, n), np.arange(n - 1)] = 1.0
    ref = np.concatenate([coeffs, [1.0]])
    assert scaled_error(charpoly(C[None])[0], ref, gamma_of(C)) <= COEF_RTOL


def test_charpoly_of_triangular_matrix_is_product_over_diagonal() -> None:
    rng = np.random.default_rng(1)
    A = np.triu(rng.standard_normal((5, 5, 5)))
    p = charpoly(A)
    ref = poly_from_roots(np.diagonal(A, axis1=1, axis2=2))
    for k in range(5):
        assert scaled_error(p[k], ref[k], gamma_of(A[k])) <= COEF_RTOL


def test_rows_are_independent_of_the_batch() -> None:
    rng = np.random.default_rng(2)
    A = rng.standard_normal((7, 5, 5))
    u = rng.standard_normal((7, 5))
    p, X = adjugate_charpoly(A, u)
    for k in range(7):
        pk, Xk = adjugate_charpoly(A[k : k + 1], u[k : k + 1])
        np.testing.assert_array_equal(pk[0], p[k])
        np.testing.assert_array_equal(Xk[0], X[k])


def test_bad_shapes_are_refused() -> None:
    with pytest.raises(ValueError, match="shape"):
        charpoly(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="u has shape"):
        adjugate_charpoly(np.zeros((1, 3, 3)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="M has shape"):
        affine_charpoly(np.zeros((1, 3, 3)), np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="roots"):
        poly_from_roots(np.zeros(3))


# ------------------------------------------------------------------------ adjugate
@settings(max_examples=60)
@given(data=st.data(), A=matrices())
def test_adjugate_satisfies_its_defining_identity(data: st.DataObject, A: FloatArray) -> None:
    """``(sI − A) adj(sI − A) u = det(sI − A) u`` at sample points ``s`` on the pole disc."""
    N, n, _ = A.shape
    u = data.draw(arrays(np.float64, (N, n), elements=entries))
    p, X = adjugate_charpoly(A, u)
    assert X.shape == (N, n, n)
    for k in range(N):
        g = gamma_of(A[k])
        for s in (0.3 * g, 1j * g, g * np.exp(2.1j)):
            nvec = np.array([np.polyval(X[k, i, ::-1], s) for i in range(n)])
            lhs = (s * np.eye(n) - A[k]) @ nvec
            rhs = np.polyval(p[k, ::-1], s) * u[k]
            # each side is a sum of terms bounded by (|s| + ‖A‖) ‖adj‖ ‖u‖ ≤ 2 γ^n ‖u‖,
            # and the coefficients are backward stable: COEF_RTOL on that scale
            scale = 2.0 * g**n * max(1.0, float(np.abs(u[k]).max())) * n
            assert np.abs(lhs - rhs).max() <= COEF_RTOL * scale


@settings(max_examples=40)
@given(data=st.data(), A=matrices(max_n=5))
def test_adjugate_over_charpoly_is_python_controls_transfer_function(
    data: st.DataObject, A: FloatArray
) -> None:
    """``adj(sI − A) b / det(sI − A) = (sI − A)⁻¹ b``, the frequency response of
    ``control.ss(A, b, I, 0)`` (a linear solve at ``s``, no polynomials), at points
    ``|s| = 2γ + 1`` outside the disc ``|λ| <= γ`` of the eigenvalues."""
    n = A.shape[1]
    b = data.draw(arrays(np.float64, (n,), elements=entries))
    p, X = adjugate_charpoly(A[:1], b[None])
    sys = control.ss(A[0], b[:, None], np.eye(n), np.zeros((n, 1)))
    g = gamma_of(A[0])
    for s in (2 * g + 1, (2 * g + 1) * 1j, (2 * g + 1) * np.exp(2.1j)):
        ref = np.asarray(sys(s)).reshape(n)
        got = np.array([np.polyval(X[0, i, ::-1], s) for i in range(n)])
        got /= np.polyval(p[0, ::-1], s)
        # coefficient errors (COEF_RTOL on the disc |s| <= 3γ + 1, terms of adj bounded
        # by (3γ + 1)^(n−1) ‖b‖ n) over |det(sI − A)| >= (γ + 1)^n: at most 3^n of it
        tol = COEF_RTOL * n * 3.0**n * max(1.0, float(np.abs(b).max()))
        assert np.abs(got - ref).max() <= tol


# ------------------------------------------------------------------ affine family
@settings(max_examples=60)
@given(data=st.data(), A=matrices(max_n=5))
def test_affine_charpoly_is_det_of_the_family(data: st.DataObject, A: FloatArray) -> None:
    """``p₀(s) + d q(s) = det(sI − A₀ − d u vᵀ)`` for a rank-one ``M = u vᵀ``."""
    N, n, _ = A.shape
    u = data.draw(arrays(np.float64, (N, n), elements=entries))
    v = data.draw(arrays(np.float64, (N, n), elements=entries))
    M = u[:, :, None] * v[:, None, :]
    p0, q = affine_charpoly(A, M)
    assert p0.shape == (N, n + 1) and q.shape == (N, n)
    assert np.all(q[:, -1] == -np.trace(M, axis1=1, axis2=2))  # exact by construction
    for k in range(N):
        g = max(gamma_of(A[k]), float(np.linalg.norm(M[k])))
        for d in (0.0, 0.7, -1.3):
            for s in (0.5 * g, 1j * g):
                ref = np.linalg.det(s * np.eye(n) - A[k] - d * M[k])
                got = np.polyval(p0[k, ::-1], s) + d * np.polyval(q[k, ::-1], s)
                # det and the coefficients are both backward stable; terms are
                # bounded by (|s| + ‖A₀‖ + |d| ‖M‖)^n ≤ (3.3 γ)^n
                assert abs(got - ref) <= COEF_RTOL * (3.3 * g) ** n


@pytest.mark.parametrize("full", [False, True], ids=["sbw", "sbw-full"])
def test_affine_charpoly_matches_numpy_difference_on_the_machine(full: bool) -> None:
    """On the emulation family the old route, ``poly(A₀ + M) − poly(A₀)``, agrees."""
    A0, M, *_ = emulation_closed_loop_family(
        Parameters.reference(), np.array([1.0, 10.0, 40.0]), full=full
    )
    p0, q = affine_charpoly(A0, M)
    for k in range(3):
        g = float(np.linalg.norm(A0[k]) + np.linalg.norm(M[k]))
        ref_p = np.real(np.poly(A0[k]))[::-1]
        ref_q = (np.real(np.poly(A0[k] + M[k])) - np.real(np.poly(A0[k])))[::-1][:-1]
        assert scaled_error(p0[k], ref_p, g) <= COEF_RTOL
        # the difference cancels: CANCEL_RTOL relative to p0's scale on the pole disc
        w = g ** np.arange(ref_q.size)
        assert np.max(np.abs(q[k] - ref_q) * w) <= CANCEL_RTOL * np.max(
            np.abs(ref_p) * g ** np.arange(ref_p.size)
        )


# --------------------------------------------------------------------- from roots
@settings(max_examples=60)
@given(
    real=arrays(np.float64, st.integers(0, 3), elements=entries),
    pairs=arrays(np.complex128, st.integers(0, 2), elements=st.complex_numbers(max_magnitude=10.0)),
)
def test_poly_from_roots_matches_numpy(real: FloatArray, pairs: NDArray[np.complex128]) -> None:
    roots = np.concatenate([real.astype(complex), pairs, np.conj(pairs)])
    if roots.size == 0:
        roots = np.array([0.5 + 0j])
    p = poly_from_roots(roots[None])[0]
    ref = np.real(np.poly(roots))[::-1]
    g = max(1.0, float(np.abs(roots).max()))
    # the same product formed in another order: rounding of order n ε on the root disc
    assert scaled_error(p, ref, g) <= COEF_RTOL
    assert p[-1] == 1.0


# ----------------------------------------------------------------------- balancing
def pole_distance(a: NDArray[np.complex128], b: NDArray[np.complex128]) -> float:
    cost = np.abs(a[:, None] - b[None, :])
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())


def scipy_balance(A: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The oracle: LAPACK's ``dgebal`` job ``'S'`` matrix by matrix, through scipy."""
    B = np.empty_like(A)
    t = np.empty(A.shape[:2])
    for k in range(A.shape[0]):
        with np.errstate(invalid="ignore"):  # scipy's int cast of the unused permutation
            B[k], (t[k], _) = sla.matrix_balance(A[k], permute=False, separate=True)
    return B, t


def assert_powers_of_two(t: FloatArray) -> None:
    mantissa, _ = np.frexp(t)
    assert np.all(mantissa == 0.5)  # powers of two: the similarity is exact


def assert_exact_similarity(A: FloatArray, B: FloatArray, t: FloatArray) -> None:
    """``B = diag(t)⁻¹ A diag(t)`` entry by entry (one ``ldexp`` each), and back.

    Exact when no entry under- or overflows at any step of the balancing, which holds
    for the matrices this is used on (entries far from both ends of the double range).
    """
    _, e = np.frexp(t)
    shift = e[:, None, :] - e[:, :, None]
    np.testing.assert_array_equal(B, np.ldexp(A, shift))
    np.testing.assert_array_equal(np.ldexp(B, -shift), A)


@settings(max_examples=60)
@given(data=st.data(), A=matrices())
def test_balancing_is_an_exact_similarity_that_keeps_the_eigenvalues(
    data: st.DataObject, A: FloatArray
) -> None:
    """Badly scaled states ``T A T⁻¹`` (``T`` powers of two up to 2³⁰): the scales are
    powers of two, undoing them is exact, and the eigenvalues are unchanged."""
    N, n, _ = A.shape
    e = data.draw(arrays(np.int64, (N, n), elements=st.integers(-30, 30)))
    t = np.exp2(e.astype(float))
    A_bad = A * t[:, :, None] / t[:, None, :]
    B, d = balance(A_bad)
    assert d.shape == (N, n) and B.shape == A.shape
    assert_powers_of_two(d)
    np.testing.assert_array_equal(B, A_bad * d[:, None, :] / d[:, :, None])
    np.testing.assert_array_equal(B * d[:, :, None] / d[:, None, :], A_bad)
    for k in range(N):
        # Eigenvalues of similar matrices, both from LAPACK (which balances again): the
        # differences are rounding, bounded by ε ‖A‖ times the eigenvalue condition
        # numbers; 1e-6 relative to max(1, ‖A‖) is far above that for these draws
        # (random matrices whose eigenvalues may be close) and far below any change of
        # the spectrum.
        ev_bad = np.linalg.eigvals(A_bad[k])
        ev_bal = np.linalg.eigvals(B[k])
        ev_ref = np.linalg.eigvals(A[k])
        tol = 1e-6 * max(1.0, float(np.linalg.norm(A[k])))
        assert pole_distance(ev_bal, ev_ref) <= tol
        assert pole_distance(ev_bad, ev_ref) <= tol


def test_balancing_undoes_a_bad_state_scaling() -> None:
    """A well-scaled matrix spoilt by state scales ``10⁻⁶ .. 10⁶``: balancing brings the
    norm back to within a small factor of the original's (powers of two cannot do better
    than a factor √2 per state) and far below the spoilt norm."""
    rng = np.random.default_rng(3)
    A = rng.standard_normal((20, 5, 5))
    t = 10.0 ** np.array([-6.0, -3.0, 0.0, 3.0, 6.0])
    A_bad = A * t[None, :, None] / t[None, None, :]
    B, d = balance(A_bad)
    np.testing.assert_array_equal(B, A_bad * d[:, None, :] / d[:, :, None])
    for k in range(20):
        assert np.linalg.norm(B[k]) <= 8.0 * np.linalg.norm(A[k])
        assert np.linalg.norm(B[k]) <= 1e-4 * np.linalg.norm(A_bad[k])
    # balancing keeps the characteristic polynomial (here with the Hessenberg charpoly)
    for k in range(3):
        ref = np.real(np.poly(A[k]))[::-1]
        assert scaled_error(charpoly(A_bad[k : k + 1])[0], ref, gamma_of(A[k])) <= COEF_RTOL


def test_balancing_leaves_decoupled_states_alone() -> None:
    A = np.diag([1.0, -2.0, 3.0])[None]
    for stack in (A, np.repeat(A, 20, axis=0)):  # LAPACK itself, and the vectorised loop
        B, t = balance(stack)
        np.testing.assert_array_equal(t, np.ones((stack.shape[0], 3)))
        np.testing.assert_array_equal(B, stack)
    with pytest.raises(ValueError, match="shape"):
        balance(np.zeros((3, 3)))
    bad = np.repeat(A, 20, axis=0)
    bad[5, 0, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        balance(bad)


@settings(max_examples=40)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 6),
    spread=st.floats(0.0, 12.0),
    extreme=st.booleans(),
)
def test_balancing_equals_scipy_matrix_balance(
    seed: int, n: int, spread: float, extreme: bool
) -> None:
    """The vectorised gebal scaling (>= 16 matrices) is scipy's, scaling and matrix."""
    rng = np.random.default_rng(seed)
    count = 20
    A = rng.normal(size=(count, n, n)) * 10.0 ** rng.uniform(-spread, spread, (count, n, n))
    A[rng.uniform(size=A.shape) < 0.2] = 0.0
    if extreme:  # entries beyond 2^±450: these matrices go to scipy itself
        A[0] *= 1e250
        A[1] *= 1e-250
    B, T = balance(A)
    for k in range(count):
        with np.errstate(invalid="ignore"):  # scipy's int cast of the unused permutation
            Bk, (Tk, _) = sla.matrix_balance(A[k], permute=False, separate=True)
        np.testing.assert_array_equal(T[k], Tk)
        np.testing.assert_array_equal(B[k], Bk)
        assert np.all(np.log2(T[k]) == np.round(np.log2(T[k])))  # powers of two


TINY = float(np.finfo(float).tiny)
extreme_entries = st.one_of(
    st.just(0.0),
    st.floats(1e-300, 1e300),
    st.floats(-1e300, -1e-300),
    st.floats(5e-324, TINY, exclude_max=True),  # subnormal
    st.floats(-TINY, -5e-324, exclude_min=True),
)
"""Entries from the whole double range: zeros, subnormals, 1e-300 .. 1e300 (both signs)."""


@settings(max_examples=60)
@given(
    A=st.integers(1, 6).flatmap(lambda n: arrays(np.float64, (16, n, n), elements=extreme_entries))
)
def test_balancing_of_extreme_entries_equals_scipy(A: FloatArray) -> None:
    """Zeros, subnormals and entries 1e-300 .. 1e300: LAPACK's scalings and matrices bit for
    bit (most such matrices go to scipy itself, the others through the vectorised loop),
    finite powers of two. (The similarity is not exact here, for LAPACK either: a tiny
    entry divided by a large factor underflows before it is multiplied back.)"""
    B, t = balance(A)
    B_ref, t_ref = scipy_balance(A)
    np.testing.assert_array_equal(t, t_ref)
    np.testing.assert_array_equal(B, B_ref)
    assert_powers_of_two(t)
    assert np.all(np.isfinite(B)) and np.all(t > 0.0) and np.all(np.isfinite(t))


mantissas = st.one_of(st.just(0.0), st.floats(1.0, 2.0), st.floats(-2.0, -1.0))


@settings(max_examples=60)
@given(data=st.data(), n=st.integers(1, 6), exponent=st.integers(0, 440))
def test_balancing_of_wide_exponents_equals_scipy(
    data: st.DataObject, n: int, exponent: int
) -> None:
    """Entries ``m 2^e``, ``1 <= |m| <= 2`` or 0, ``|e| <= 440`` (the vectorised loop's
    range, which the scalings may leave): LAPACK's scalings and matrices bit for bit,
    powers of two; for ``|e| <= 60`` (nothing near under- or overflow, the scalings
    far from 2^±900) an exact similarity."""
    shape = (16, n, n)
    m = data.draw(arrays(np.float64, shape, elements=mantissas))
    e = data.draw(arrays(np.int64, shape, elements=st.integers(-exponent, exponent)))
    A = np.ldexp(m, e)
    B, t = balance(A)
    B_ref, t_ref = scipy_balance(A)
    np.testing.assert_array_equal(t, t_ref)
    np.testing.assert_array_equal(B, B_ref)
    assert_powers_of_two(t)
    if exponent <= 60:
        assert_exact_similarity(A, B, t)


@pytest.mark.parametrize("n", [6, 8, 12])
@pytest.mark.parametrize("e", [150, 250, 299])
def test_balancing_stops_where_lapack_stops(n: int, e: int) -> None:
    """A chain ``2^e`` above, ``2^-e`` below the diagonal: every entry is moderate, but the
    ideal scalings ``2^(e k)`` run past the double range; LAPACK's guards stop them at
    ``2^±970`` and so must the vectorised loop (the earlier one overflowed here)."""
    A = np.diag(np.full(n - 1, 2.0**e), 1) + np.diag(np.full(n - 1, 2.0**-e), -1)
    stack = np.repeat(A[None], 16, axis=0)
    B, t = balance(stack)
    B_ref, t_ref = scipy_balance(stack)
    np.testing.assert_array_equal(t, t_ref)
    np.testing.assert_array_equal(B, B_ref)
    assert np.all(np.isfinite(B)) and np.all(np.isfinite(t)) and np.all(t > 0.0)


def test_balancing_of_a_stack_is_that_of_each_matrix() -> None:
    """Each matrix's scaling is independent of the batch (vectorised loop or LAPACK)."""
    rng = np.random.default_rng(4)
    A = rng.standard_normal((40, 5, 5)) * 10.0 ** rng.uniform(-8.0, 8.0, (40, 5, 5))
    B, t = balance(A)
    for k in range(0, 40, 7):
        Bk, tk = balance(A[k : k + 1])
        np.testing.assert_array_equal(tk[0], t[k])
        np.testing.assert_array_equal(Bk[0], B[k])


# ----------------------------------------------------------------- common balancing
def test_common_balance_of_one_matrix_is_its_balance() -> None:
    """The scaling depends on the magnitudes only: one matrix, copies of it with either
    sign, all give ``balance``'s scaling of the matrix."""
    rng = np.random.default_rng(5)
    A = rng.standard_normal((4, 4)) * 10.0 ** rng.uniform(-6.0, 6.0, (4, 4))
    _, t = balance(A[None])
    np.testing.assert_array_equal(common_balance(A[None]), t[0])
    np.testing.assert_array_equal(common_balance(np.stack([A, -A, A])), t[0])


@settings(max_examples=40)
@given(data=st.data(), A=matrices())
def test_common_balance_is_lapacks_for_the_envelope(data: st.DataObject, A: FloatArray) -> None:
    """A set spoilt by one state scaling (powers of two up to 2³⁰): the common scaling is
    LAPACK's for the entrywise envelope, powers of two, independent of the order of the
    set, and an exact similarity for every member."""
    N, n, _ = A.shape
    e = data.draw(arrays(np.int64, (n,), elements=st.integers(-30, 30)))
    T = np.exp2(e.astype(float))
    mats = A * T[None, :, None] / T[None, None, :]
    t = common_balance(mats)
    assert t.shape == (n,)
    _, t_ref = scipy_balance(np.max(np.abs(mats), axis=0)[None])
    np.testing.assert_array_equal(t, t_ref[0])
    np.testing.assert_array_equal(common_balance(mats[::-1]), t)
    assert_powers_of_two(t)
    assert_exact_similarity(mats, mats * t[None, None, :] / t[None, :, None], np.tile(t, (N, 1)))


def test_common_balance_undoes_a_common_bad_state_scaling() -> None:
    """Polytope-like sets (a nominal matrix plus small perturbations) spoilt by one state
    scaling ``10⁻⁶ .. 10⁶``: one scaling brings every member back to within a small
    factor of its unspoilt norm and far below the spoilt one."""
    rng = np.random.default_rng(6)
    T = 10.0 ** np.array([-6.0, -3.0, 0.0, 3.0, 6.0])
    for _ in range(10):
        A = rng.standard_normal((5, 5)) + 0.3 * rng.standard_normal((8, 5, 5))
        mats = A * T[None, :, None] / T[None, None, :]
        t = common_balance(mats)
        B = mats * t[None, None, :] / t[None, :, None]
        for k in range(8):
            assert np.linalg.norm(B[k]) <= 8.0 * np.linalg.norm(A[k])
            assert np.linalg.norm(B[k]) <= 1e-4 * np.linalg.norm(mats[k])


def test_common_balance_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="no matrix"):
        common_balance(np.zeros((0, 3, 3)))
    with pytest.raises(ValueError, match="shape"):
        common_balance(np.zeros((3, 2)))
