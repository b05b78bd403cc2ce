"""The single-input fast path of :func:`rwsteer.design.lqr_batch`.

For ``m = 1`` the batched solver takes the closed-loop poles from the symmetric root
locus (roots of an even polynomial), the gain from the closed-loop polynomial
(Ackermann) and ``S`` from one Lyapunov solve, polishes points short of rounding level
with a Newton step and hands the rest to the batched Hamiltonian path (then to
:func:`rwsteer.design.lqr` point by point). These tests check that the fast path is
really taken where it should be, that it returns what the Hamiltonian path and
python-control return, and that the hand-over works.

Expected values come from python-control's ``lqr`` (scipy's Schur method), scipy's
Lyapunov solver, the return-difference identity of optimal single-input loops and the
batched Hamiltonian path of the same module (forced with the private switch
``spectral=False`` of ``_lqr_batch_impl``; it is the pre-existing, independently tested
algorithm), never from the fast path's own output.

Tolerances: ``GAIN_RTOL = 1e-8`` against python-control, as in :mod:`tests.test_lqr`
(see its module docstring). Between the two batched paths ``PATH_RTOL = 1e-10``: both
meet relative ARE residuals of ``1e-14`` or below, and on the reference machine the two
solutions differ by at most ``4e-13`` (gains), ``4e-14`` (``S``) and ``7e-15`` (poles),
relative to the largest entry, so ``1e-10`` leaves two decades and more of margin. The
residual check and the Newton polish would mask a small slip in the algebra of the fast
path (it would only make it slower), so the reference-sweep test also requires the
spectral factorisation alone to reach rounding level (a relative error of ``1e-5`` in
one coefficient of the root-locus polynomial already fails it). Looser bounds where a
test says why (the feel problem's ``S``, python-control on the feel weights, poles of
non-normal loops).
"""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from rwsteer.design.lqr import (
    bryson_weights,
    feel_lqr_design,
    feel_lqr_weights,
    lqr_design,
)
from rwsteer.design.riccati import (
    _SPECTRAL_RTOL,
    LqrBatchInfo,
    _lqr_batch_impl,
    _residual,
    _single_input_solution,
    _validate,
    lqr_batch,
    lyapunov_batch,
)
from rwsteer.models import ParameterError, Parameters, linearize_sweep

from .strategies import physical_parameters, speeds

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

REF = Parameters.reference()
GAIN_RTOL = 1e-8  # against python-control, see tests.test_lqr
PATH_RTOL = 1e-10  # between the fast and the Hamiltonian path, see the module docstring


def rel_err(x: FloatArray | ComplexArray, y: FloatArray | ComplexArray) -> float:
    """max |x − y| / max |y| (absolute when y vanishes)."""
    scale = float(np.abs(y).max())
    return float(np.abs(x - y).max() / (scale if scale > 0 else 1.0))


def pole_distance(a: ComplexArray, b: ComplexArray) -> float:
    """Largest distance between two pole sets after optimal one-to-one matching."""
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())


def care_residual(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, N: FloatArray, S: FloatArray
) -> float:
    """Relative residual of ``Aᵀ S + S A − (S B + N) R⁻¹ (Bᵀ S + Nᵀ) + Q``, written out."""
    SBN = S @ B + N
    G = SBN @ np.linalg.inv(R) @ SBN.T
    res = A.T @ S + S @ A - G + Q
    scale = 2 * np.linalg.norm(A.T @ S) + np.linalg.norm(G) + np.linalg.norm(Q)
    return float(np.linalg.norm(res) / scale)


def polished_control_lqr(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, N: FloatArray
) -> tuple[FloatArray, FloatArray, ComplexArray]:
    """python-control's ``lqr``, refined by two Newton–Kleinman steps done here.

    On rare random draws scipy's Schur solution has a relative ARE residual of only
    ``~1e-8`` (observed twice in 13 000 well-controllable systems). Each step solves
    ``(A − B K)ᵀ S + S (A − B K) = −(Q − N K − Kᵀ Nᵀ + Kᵀ R K)`` with scipy's
    Bartels–Stewart solver and sets ``K = R⁻¹ (Bᵀ S + Nᵀ)``: Newton's method on the ARE,
    quadratically convergent from a stabilising gain, so the reference is at rounding
    level without using any code under test.
    """
    K, S, _ = control.lqr(A, B, Q, R, N)
    for _ in range(2):
        W = Q - N @ K - K.T @ N.T + K.T @ R @ K
        S = scipy.linalg.solve_continuous_lyapunov((A - B @ K).T, -0.5 * (W + W.T))
        S = 0.5 * (S + S.T)
        K = np.linalg.solve(R, B.T @ S + N.T)
    return K, S, np.linalg.eigvals(A - B @ K)


def pole_tolerance(A: FloatArray, B: FloatArray, K: FloatArray, K_ref: FloatArray) -> float:
    """First-order bound on the pole shift between the loops of ``K`` and ``K_ref``.

    ``|δλᵢ| <= κᵢ ‖B (K − K_ref)‖₂`` with the eigenvalue condition numbers
    ``κᵢ = ‖yᵢ‖ ‖xᵢ‖ / |yᵢᴴ xᵢ|`` of ``A − B K_ref`` (left and right eigenvectors);
    ten times that, plus rounding of the eigenvalue solver (``1e-10`` of the largest
    pole), bounds what two gains agreeing to ``GAIN_RTOL`` may give. Close, non-normal
    poles (``κ ~ 1e2``) make the plain ``GAIN_RTOL · max|E|`` too strict.
    """
    w, vl, vr = scipy.linalg.eig(A - B @ K_ref, left=True, right=True)
    kappa = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    kappa = kappa / np.abs(np.sum(vl.conj() * vr, axis=0))
    shift = float(np.linalg.norm(B @ (K - K_ref), 2))
    return float(10.0 * kappa.max() * shift + 1e-10 * np.abs(w).max())


def plant(params: Parameters, vs: FloatArray, full: bool) -> tuple[FloatArray, FloatArray]:
    """Stacked ``A`` and the voltage column of ``B`` of the steer-by-wire plant."""
    sweep = linearize_sweep("sbw-full" if full else "sbw", vs, params)
    j = sweep.inputs.index("u")
    return np.array(sweep.A), np.array(sweep.B[:, :, j : j + 1])


def weights(
    params: Parameters, vs: FloatArray, full: bool, feel: bool
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """Bryson weights (no cross term) or the expanded feel weights at damping 0.5."""
    if feel:
        Q, R, N = feel_lqr_weights(params, vs, damping=0.5, full=full)
        return Q, R, N
    states = ("beta", "r", "phi_dot", "phi", "i")[: 5 if full else 4]
    Q, R = bryson_weights(states, params=params)
    return Q, R, None


def compare_paths(
    fast: tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo],
    ham: tuple[FloatArray, FloatArray, ComplexArray, LqrBatchInfo],
    rtol: float,
    s_rtol: float | None = None,
) -> None:
    """Per point: gains, ``S`` (to ``s_rtol``, default ``rtol``) and poles of two results
    agree to ``rtol`` (relative to the largest entry of the point). Poles: every pole of
    each set lies within ``rtol · max|E|`` of one of the other (vectorised; the sets
    have no multiple poles here, so this is the one-to-one matching distance)."""
    K1, S1, E1, _ = fast
    K2, S2, E2, _ = ham

    def rel(x: FloatArray, y: FloatArray) -> FloatArray:
        axes = tuple(range(1, x.ndim))
        scale = np.abs(y).max(axis=axes)
        out: FloatArray = np.abs(x - y).max(axis=axes) / np.where(scale > 0, scale, 1.0)
        return out

    assert rel(K1, K2).max() <= rtol
    assert rel(S1, S2).max() <= (rtol if s_rtol is None else s_rtol)
    d = np.abs(E1[:, :, None] - E2[:, None, :])
    hausdorff = np.maximum(d.min(axis=2).max(axis=1), d.min(axis=1).max(axis=1))
    assert np.all(hausdorff <= rtol * np.abs(E2).max(axis=1))


# ------------------------------------------------------------------ the reference sweep
@pytest.mark.parametrize("full", [False, True])
@pytest.mark.parametrize("feel", [False, True])
def test_reference_sweep_takes_fast_path(full: bool, feel: bool) -> None:
    """``lqr_design``/``feel_lqr_design`` over 1–40 m/s (4000 speeds): every point on the
    fast path at rounding-level residual; the same as the Hamiltonian path everywhere
    and as python-control on every 200th speed."""
    vs = np.linspace(1.0, 40.0, 4000)
    if feel:
        K, S, E, info = feel_lqr_design(REF, vs, damping=0.5, full=full, return_info=True)
    else:
        K, S, E, info = lqr_design(REF, vs, full=full, return_info=True)
    assert info.spectral_points == vs.size
    assert info.hamiltonian_indices == ()
    assert info.fallbacks == 0
    assert np.all(info.residuals <= _SPECTRAL_RTOL)

    A, B = plant(REF, vs, full)
    Q, R, N = weights(REF, vs, full, feel)
    # The spectral factorisation alone (before any polishing Newton step) is at
    # rounding level: a slip in the algebra of the root locus or Ackermann's formula
    # would leave a residual of order (gain error)², far above this.
    a, b, q, r, nn = _validate(A, B, Q, R, N)
    S0, failed = _single_input_solution(a, b, q, r, nn)
    assert not failed.any()
    assert np.all(_residual(a, b, q, r, nn, S0)[1] <= _SPECTRAL_RTOL)
    fast = _lqr_batch_impl(A, B, Q, R, N, 1e-9, 1)
    ham = _lqr_batch_impl(A, B, Q, R, N, 1e-9, 1, spectral=False)
    assert ham[3].spectral_points == 0 and len(ham[3].hamiltonian_indices) == vs.size
    # The designs are thin wrappers: identical arithmetic on identical matrices.
    assert np.array_equal(fast[0][:, 0, :], K) and np.array_equal(fast[1], S)
    compare_paths(fast, ham, PATH_RTOL)

    Qs = np.broadcast_to(Q, (vs.size, *Q.shape[-2:]))
    Rs = np.broadcast_to(R, (vs.size, 1, 1))
    for k in range(0, vs.size, 200):
        if N is None:
            Kc, Sc, Ec = control.lqr(A[k], B[k], Qs[k], Rs[k])
        else:
            Kc, Sc, Ec = control.lqr(A[k], B[k], Qs[k], Rs[k], N[k])
        assert rel_err(K[k], Kc[0]) <= GAIN_RTOL
        assert rel_err(S[k], Sc) <= GAIN_RTOL
        assert pole_distance(E[k], Ec) <= GAIN_RTOL * np.abs(Ec).max()


# ------------------------------------------------------------------ independent identities
def return_difference_gap(
    A: FloatArray, b: FloatArray, Q: FloatArray, r: float, N: FloatArray, K: FloatArray
) -> float:
    """Relative violation of the return-difference identity of an optimal loop.

    With ``Ã = A − b Nᵀ/r``, ``Q̃ = Q − N Nᵀ/r``: ``p_c(s) p_c(−s) = p(s) p(−s) +
    n(−s)ᵀ Q̃ n(s) / r`` for ``p_c(s) = det(sI − A + b K)``, ``p(s) = det(sI − Ã)`` and
    ``n(s) = p(s) (sI − Ã)⁻¹ b``, evaluated with determinants and solves (no
    polynomial coefficients) at points on the scale of the closed-loop poles. A gain
    error ``δK`` changes the left side at first order, by about ``|δK n(s)| / |p_c(s)|``
    relative.
    """
    n = A.shape[0]
    At = A - b @ N.T / r
    Qt = Q - N @ N.T / r
    E = np.linalg.eigvals(A - b @ K)
    gap = 0.0
    eye = np.eye(n)
    for mag in np.abs(E):
        for s in (1j * mag, mag * np.exp(1j * math.pi / 3), mag * np.exp(2j * math.pi / 5)):
            pc = np.linalg.det(s * eye - A + b @ K) * np.linalg.det(-s * eye - A + b @ K)
            p_s, p_m = np.linalg.det(s * eye - At), np.linalg.det(-s * eye - At)
            n_s = p_s * np.linalg.solve(s * eye - At, b)[:, 0]
            n_m = p_m * np.linalg.solve(-s * eye - At, b)[:, 0]
            term = n_m @ Qt @ n_s / r
            scale = abs(p_s * p_m) + abs(term)
            gap = max(gap, abs(pc - (p_s * p_m + term)) / scale)
    return gap


@settings(max_examples=30)
@given(physical_parameters(), speeds(0.5, 60.0), st.booleans(), st.booleans())
def test_return_difference_identity_on_random_machines(
    p: Parameters, v: float, full: bool, feel: bool
) -> None:
    """The gains satisfy the return-difference identity (optimality of a single-input
    loop, checked without the Riccati equation) and match python-control."""
    vs = np.array([v])
    A, B = plant(p, vs, full)
    Q, R, N = weights(p, vs, full, feel)
    K, _, E, info = lqr_batch(A, B, Q, R, N, return_info=True)
    Nk = np.zeros((A.shape[1], 1)) if N is None else N[0]
    Qk = Q if Q.ndim == 2 else Q[0]
    r = float(np.asarray(R).ravel()[0])
    # 1e-7: the identity is evaluated in floating point through determinants whose
    # terms span up to 8 decades (poles from ~1 to ~1e4 1/s); a gain error of 1e-5
    # relative shows as ~1e-5 here.
    assert return_difference_gap(A[0], B[0], Qk, r, Nk, K[0]) <= 1e-7
    Kc, _, _ = control.lqr(A[0], B[0], 0.5 * (Qk + Qk.T), r, Nk)
    # Feel weights: python-control (scipy's extended pencil with the large Q', N') is
    # off by up to ~3e-9 on random machines while both batched paths here agree to
    # ~1e-12, so 1e-7 for those; GAIN_RTOL otherwise.
    assert rel_err(K[0], Kc) <= (1e-7 if feel else GAIN_RTOL)
    assert np.all(E.real < 0)
    if info.spectral_points:
        assert info.residuals[0] <= _SPECTRAL_RTOL


def test_lyapunov_solver_matches_scipy() -> None:
    """The symmetric-unknowns Lyapunov solver against scipy's Bartels–Stewart solver."""
    rng = np.random.default_rng(11)
    for n in range(1, 7):
        M = 20
        X = rng.standard_normal((M, n, n))
        # Stable: shift by the spectral abscissa plus a margin of 0.5.
        shift = np.linalg.eigvals(X).real.max(axis=-1) + 0.5
        Ac = X - shift[:, None, None] * np.eye(n)
        W = rng.standard_normal((M, n, n))
        C = W @ np.swapaxes(W, -1, -2)
        sol, singular = lyapunov_batch(Ac, C)
        assert not singular.any()
        for k in range(M):
            ref = scipy.linalg.solve_continuous_lyapunov(Ac[k].T, C[k])
            # 1e-9: separation of the operator >= 1 (eigenvalues <= -0.5), entries O(1).
            assert rel_err(sol[k], ref) <= 1e-9
            assert np.array_equal(sol[k], sol[k].T)  # symmetric by construction


def test_lyapunov_solver_flags_singular_operator() -> None:
    """Eigenvalues ``±1`` of ``Ac`` make the operator singular; that point is flagged
    (NaN) and the others of the stack are still solved."""
    good = np.array([[-1.0, 2.0], [0.0, -3.0]])
    bad = np.diag([1.0, -1.0])
    sol, singular = lyapunov_batch(np.stack([good, bad, good]), np.stack([np.eye(2)] * 3))
    assert singular.tolist() == [False, True, False]
    assert np.isnan(sol[1]).all()
    ref = scipy.linalg.solve_continuous_lyapunov(good.T, np.eye(2))
    assert rel_err(sol[0], ref) <= 1e-12  # well conditioned 2 × 2, rounding only
    assert np.array_equal(sol[0], sol[2])


# ------------------------------------------------------------------ random problems
_ELEMENT = st.integers(-300, 300).map(lambda k: k / 100)


@st.composite
def single_input_problems(
    draw: st.DrawFn,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Random stacked single-input systems with ``[[Q, N], [Nᵀ, R]] ⪰ 0.1 I``."""
    n, M = draw(st.integers(1, 6)), draw(st.integers(1, 4))
    A = draw(arrays(np.float64, (M, n, n), elements=_ELEMENT))
    B = draw(arrays(np.float64, (M, n, 1), elements=_ELEMENT))
    W = draw(arrays(np.float64, (n + 1, n + 1), elements=_ELEMENT))
    J = W @ W.T + 0.1 * np.eye(n + 1)
    return A, B, J[:n, :n], J[n:, n:], J[:n, n:]


def _well_controllable(A: FloatArray, B: FloatArray) -> bool:
    n = A.shape[0]
    C = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    s = np.linalg.svd(C, compute_uv=False)
    return bool(s[-1] > 1e-2 and s[-1] > 1e-4 * s[0])


@settings(max_examples=60)
@given(single_input_problems())
def test_random_single_input_systems_match_control(
    problem: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
) -> None:
    """Whatever path each point takes, the results match python-control (polished, see
    :func:`polished_control_lqr`); points on the fast path have a residual at rounding
    level (recomputed here)."""
    A, B, Q, R, N = problem
    assume(all(_well_controllable(A[k], B[k]) for k in range(A.shape[0])))
    K, S, E, info = lqr_batch(A, B, Q, R, N, return_info=True)
    M = A.shape[0]
    assert info.spectral_points + len(info.hamiltonian_indices) == M
    fast = set(range(M)) - set(info.hamiltonian_indices)
    for k in range(M):
        Kc, Sc, Ec = polished_control_lqr(A[k], B[k], Q, R, N)
        assert rel_err(K[k], Kc) <= GAIN_RTOL
        assert rel_err(S[k], Sc) <= GAIN_RTOL
        # The poles are those of the returned gain (1e-9: eigenvalue rounding, with
        # room for condition numbers up to ~1e5) and as close to the reference poles
        # as the gains' difference allows.
        E_own = np.linalg.eigvals(A[k] - B[k] @ K[k])
        assert pole_distance(E[k], E_own) <= 1e-9 * max(1.0, np.abs(E_own).max())
        assert pole_distance(E[k], Ec) <= pole_tolerance(A[k], B[k], K[k], Kc)
        res = care_residual(A[k], B[k], Q, R, N, S[k])
        # Fast path: accepted at <= 1e-14 by the solver's own measure; the written-out
        # residual here rounds differently, 1e-13 covers that. Otherwise as in test_lqr.
        assert res <= (1e-13 if k in fast else 1e-12)


@settings(max_examples=30)
@given(physical_parameters(), st.booleans())
def test_random_machine_sweeps_agree_with_hamiltonian_path(p: Parameters, full: bool) -> None:
    """Bryson and feel weights on random machines over 0.5–60 m/s: fast and Hamiltonian
    paths agree point by point (the wide pole spread of some ``sbw-full`` machines sends
    a few points to the Hamiltonian path, which is then the same computation)."""
    vs = np.geomspace(0.5, 60.0, 12)
    A, B = plant(p, vs, full)
    for feel in (False, True):
        Q, R, N = weights(p, vs, full, feel)
        fast = _lqr_batch_impl(A, B, Q, R, N, 1e-9, 1)
        ham = _lqr_batch_impl(A, B, Q, R, N, 1e-9, 1, spectral=False)
        # 1e-9: random machines have poles up to ~5e4 1/s, about ten times the spread
        # of the reference machine; gains and poles still agree to ~5e-11 (observed
        # over 200 machines), so one decade less margin than PATH_RTOL. S of the feel
        # problem: 1e-7. Its expanded weight Q' = Q + ρ K_emulᵀ K_emul is up to ~5e7
        # times S, and Q̃ = Q' − N' N'ᵀ/ρ cancels all but S-sized parts, so rounding of
        # Q' alone moves S by ~5e-9 relative (scipy's S differs as much from both).
        compare_paths(fast, ham, 1e-9, 1e-7 if feel else 1e-9)
        assert np.all(fast[3].residuals <= 1e-9)


# ------------------------------------------------------------------ hand-over paths
def test_uncontrollable_stable_mode_goes_to_hamiltonian_path() -> None:
    """A stable mode the input cannot reach makes the Ackermann system singular: that
    point (and only that one) is solved on the Hamiltonian path. The uncontrollable
    pole −1 cannot be moved by any feedback, so it stays a closed-loop pole."""
    regular = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, -2.0, 0.5]])
    uncontrollable = np.array([[-1.0, 0.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, 0.5]])
    A = np.stack([regular, uncontrollable, regular])
    b_regular = np.array([[0.0], [0.0], [1.0]])
    B = np.stack([b_regular, np.array([[0.0], [1.0], [1.0]]), b_regular])
    Q = np.eye(3)
    _, failed = _single_input_solution(*_validate(A, B, Q, 1.0, None))
    assert failed.tolist() == [False, True, False]
    K, S, E, info = lqr_batch(A, B, Q, 1.0, return_info=True)
    assert info.spectral_points == 2
    assert info.hamiltonian_indices == (1,)
    assert info.fallbacks == 0
    for k in range(3):
        Kc, Sc, Ec = control.lqr(A[k], B[k], Q, 1.0)
        assert rel_err(K[k], Kc) <= GAIN_RTOL
        assert rel_err(S[k], Sc) <= GAIN_RTOL
        assert pole_distance(E[k], Ec) <= GAIN_RTOL * np.abs(Ec).max()
    assert np.abs(E[1] + 1.0).min() <= 1e-12  # −1 exactly up to rounding


def test_pole_on_axis_goes_through_both_paths_to_scipy() -> None:
    """A lightly damped oscillator with ``Q = 0`` (closed-loop poles 1e-11 from the axis)
    fails the fast path and the Hamiltonian split; it is solved by :func:`lqr` and the
    poles stay where they are (minimum-energy LQR of a stable plant: ``K = 0``)."""
    eps = 1e-11
    A = np.stack([[[0.0, 1.0], [0.0, 0.0]], [[-eps, 1.0], [-1.0, -eps]]])
    Q = np.stack([np.eye(2), np.zeros((2, 2))])
    K, _, E, info = lqr_batch(A, np.array([[0.0], [1.0]]), Q, 1.0, return_info=True)
    assert info.spectral_points == 1
    assert info.hamiltonian_indices == (1,)
    assert info.fallback_indices == (1,)
    # Closed forms: double integrator K = [1, √3]; K = 0 for the stable oscillator.
    assert rel_err(K[0, 0], np.array([1.0, math.sqrt(3.0)])) <= 1e-12
    assert np.abs(K[1]).max() <= 1e-12
    assert pole_distance(E[1], np.array([-eps + 1j, -eps - 1j])) <= 1e-12


def test_wide_pole_spread_is_polished_or_handed_over() -> None:
    """A fast motor (``L = 10 µH``, ``R = 0.5 Ω``: an electrical pole near −5.5e4 1/s,
    four to five decades above the chassis poles) strains the coefficient
    representation: points come out of the spectral factorisation short of rounding
    level. Those get a Newton step, and what is still short goes to the Hamiltonian
    path; every point matches python-control. (The solver works in balanced
    coordinates, so the spectral factorisation is computed there too.)"""
    from rwsteer.design.riccati import _scaled_problem

    p = dataclasses.replace(REF, L=10e-6, R=0.5)
    vs = np.linspace(1.0, 40.0, 60)
    A, B = plant(p, vs, True)
    Q, R, _ = weights(p, vs, True, False)
    problem = _validate(A, B, Q, R, None)
    r = problem[3]
    sp = _scaled_problem(*problem)
    a, b, q, nn = sp.a, sp.b, sp.q, sp.nn
    S0, failed = _single_input_solution(a, b, q, r, nn)
    _, rel0, _ = _residual(a, b, q, r, nn, S0)
    first_pass = int(np.count_nonzero(~failed & (rel0 <= _SPECTRAL_RTOL)))
    K, S, E, info = lqr_batch(A, B, Q, R, return_info=True)
    # Both branches are exercised: the Newton step rescues some points, others are
    # handed over.
    assert info.spectral_points > first_pass
    assert len(info.hamiltonian_indices) >= 1
    assert info.spectral_points + len(info.hamiltonian_indices) == vs.size
    assert np.all(info.residuals <= info.rtol)
    for k in range(vs.size):
        Kc, Sc, Ec = control.lqr(A[k], B[k], Q, R)
        assert rel_err(K[k, 0], Kc[0]) <= GAIN_RTOL
        assert rel_err(S[k], Sc) <= GAIN_RTOL
        assert pole_distance(E[k], Ec) <= GAIN_RTOL * np.abs(Ec).max()


def test_multi_input_uses_general_path() -> None:
    """Two inputs: no point on the fast path; results as python-control."""
    rng = np.random.default_rng(5)
    A = rng.standard_normal((5, 3, 3))
    B = rng.standard_normal((5, 3, 2))
    Q, R = np.diag([1.0, 2.0, 3.0]), np.array([[2.0, 0.3], [0.3, 1.0]])
    K, S, E, info = lqr_batch(A, B, Q, R, return_info=True)
    assert info.spectral_points == 0
    assert info.hamiltonian_indices == tuple(range(5))
    for k in range(5):
        Kc, Sc, Ec = control.lqr(A[k], B[k], Q, R)
        assert rel_err(K[k], Kc) <= GAIN_RTOL
        assert rel_err(S[k], Sc) <= GAIN_RTOL
        assert pole_distance(E[k], Ec) <= GAIN_RTOL * np.abs(Ec).max()


@pytest.mark.parametrize("steps", [0, 1, 2, 3])
def test_newton_steps_and_path(steps: int) -> None:
    """``newton_steps = 0`` leaves nothing to build ``S`` from a gain with, so the
    Hamiltonian path is used; with one or more steps the fast path is, and the
    results agree with the Hamiltonian path at the same step count."""
    vs = np.linspace(1.0, 40.0, 30)
    A, B = plant(REF, vs, False)
    Q, R, _ = weights(REF, vs, False, False)
    fast = _lqr_batch_impl(A, B, Q, R, None, 1e-9, steps)
    ham = _lqr_batch_impl(A, B, Q, R, None, 1e-9, steps, spectral=False)
    assert fast[3].newton_steps == steps
    assert fast[3].spectral_points == (0 if steps == 0 else vs.size)
    compare_paths(fast, ham, PATH_RTOL)


# ------------------------------------------------------------------ validation unchanged
def test_validation_of_shared_weights_names_the_point() -> None:
    """Shared weights are checked once; messages are those of the per-point check
    (point ``[0]`` for a shared weight of a stack), stacked ones name the bad point."""
    A = np.stack([np.array([[0.0, 1.0], [-1.0, -0.5]])] * 3)
    B = np.array([[0.0], [1.0]])
    with pytest.raises(ParameterError, match=r"Q\[0\] is not symmetric"):
        lqr_batch(A, B, np.array([[1.0, 0.5], [0.0, 1.0]]), 1.0)
    with pytest.raises(ParameterError, match=r"Q\[0\] has a negative eigenvalue -1"):
        lqr_batch(A, B, np.diag([1.0, -1.0]), 1.0)
    N = np.zeros((3, 2, 1))
    N[2, 0, 0] = 2.0  # Q − N Nᵀ / r = diag(1 − 4, 1) at point 2
    with pytest.raises(ParameterError, match=r"Q − N R⁻¹ Nᵀ\[2\] has a negative eigenvalue -3"):
        lqr_batch(A, B, np.eye(2), 1.0, N)
    with pytest.raises(ParameterError, match=r"R\[1\] has eigenvalues from -2 to -2"):
        lqr_batch(A, B, np.eye(2), np.array([[[1.0]], [[-2.0]], [[1.0]]]))
    with pytest.raises(ParameterError, match=r"R\[2\] has eigenvalues.*condition number"):
        R2 = np.stack([np.eye(2), np.eye(2), np.diag([1.0, 1e-13])])
        lqr_batch(A, np.eye(2), np.eye(2), R2)
