"""LQR, batched LQR, Bryson weights and the feel-weighted LQR on the steer-by-wire plant.

Expected values come from closed forms (scalar ARE, double integrator, the minimum-energy
mirror property of LQR with ``Q = 0``), from independent computations (python-control's
``lqr``, scipy Lyapunov solves, the hand-derived plant matrices of :mod:`tests.reference`
and a hand-written emulation gain) or from identities of the derivation, never from the
code under test.

Tolerance bookkeeping. The solutions under test meet a relative ARE residual of about
``1e-16``; python-control (scipy's Schur method) meets about ``1e-14``. The difference
between two solutions is bounded by the condition number of the ARE times the sum of
their residuals. On the steer-by-wire plants the closed-loop time constants span up to
four decades (``sbw-full``: an electrical pole near −2700 1/s and chassis poles near
−2 1/s), which gives gain differences up to about ``3e-10`` (relative to the largest
gain entry, observed over several hundred random machines); random test systems stay
below ``1e-10``. Hence ``GAIN_RTOL = 1e-8`` for comparisons with python-control: an
order of magnitude and more of margin, far below any physically meaningful difference.
"""

from __future__ import annotations

import math
import tracemalloc

import control
import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from rwsteer.design import PoleRegion, emulation_gains
from rwsteer.design.lqr import (
    FEEL_Q_SCALE,
    BrysonMaxima,
    bryson_weights,
    feel_lqr_design,
    feel_lqr_weights,
    lqr_design,
)
from rwsteer.design.riccati import LqrBatchInfo, RiccatiError, lqr, lqr_batch, lyapunov_batch
from rwsteer.models import ParameterError, Parameters, linearize_sweep

from .reference import reference_matrices
from .strategies import physical_parameters, speeds

FloatArray = NDArray[np.float64]

REF = Parameters.reference()
SBW_STATES = ("beta", "r", "phi_dot", "phi")
SBW_FULL_STATES = ("beta", "r", "phi_dot", "phi", "i")
GRID = np.array([1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0])

# See the module docstring: gains/solutions against python-control, relative to the
# largest entry.
GAIN_RTOL = 1e-8


# ------------------------------------------------------------------ independent helpers
ArrayLikeF = FloatArray | NDArray[np.complex128] | list[float]


def rel_err(x: ArrayLikeF, y: ArrayLikeF) -> float:
    """max |x − y| / max |y| (absolute when y vanishes)."""
    xa, ya = np.asarray(x), np.asarray(y)
    scale = float(np.abs(ya).max())
    return float(np.abs(xa - ya).max() / (scale if scale > 0 else 1.0))


def pole_distance(a: NDArray[np.complex128], b: NDArray[np.complex128]) -> float:
    """Largest distance between two pole sets after optimal one-to-one matching.

    Sorting is not reliable for conjugate pairs whose real parts differ by rounding.
    """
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


def sbw_plant(v: float, p: Parameters, *, full: bool = False) -> tuple[FloatArray, FloatArray]:
    """Hand-derived ``A`` and the voltage column of ``B`` (first input) of the plant."""
    A, B, _, _ = reference_matrices("sbw-full" if full else "sbw", v, p)
    return np.asarray(A, dtype=float), np.asarray(B, dtype=float)[:, :1]


def emulation_gain_by_hand(p: Parameters, v: float, d: float) -> FloatArray:
    """Emulation gain (iso convention, back-EMF compensated), differentiated by hand.

    ``u = R/(K_M i_H) · [−(t C_F/i_M)(φ/(i_H i_S) − β − a r/v) − d φ̇/i_H] + K_B φ̇`` and
    ``K = −∂u/∂x`` for ``x = [β, r, φ̇, φ]``.
    """
    c = p.R / (p.K_M * p.i_H)
    g = p.t * p.C_F / p.i_M
    du = np.array([c * g, c * g * p.a / v, -c * d / p.i_H + p.K_B, -c * g / (p.i_H * p.i_S)])
    return -du


def bryson_by_hand(p: Parameters, full: bool) -> tuple[FloatArray, FloatArray]:
    """Bryson weights of the documented default maxima, converted to the motor shaft."""
    x_max = [
        math.radians(2.0),
        math.radians(5.0),
        p.i_H * 2.0,
        p.i_H * math.radians(90.0),
    ]
    if full:
        x_max.append(50.0)
    return np.diag([1.0 / x**2 for x in x_max]), np.array([[1.0 / p.U_max**2]])


# ------------------------------------------------------------------ closed forms
@given(
    a=st.floats(-5.0, 5.0),
    b=st.floats(0.1, 5.0),
    q=st.floats(0.01, 10.0),
    r=st.floats(0.01, 10.0),
    c=st.floats(-0.9, 0.9),
    flip=st.booleans(),
)
def test_scalar_closed_form(a: float, b: float, q: float, r: float, c: float, flip: bool) -> None:
    """Scalar ARE with a cross term: ``ã = a − b n/r``, ``q̃ = q − n²/r``,
    ``S = q̃ / (√(ã² + b² q̃/r) − ã)``, ``K = (b S + n)/r``, ``E = −√(ã² + b² q̃/r)``."""
    b = -b if flip else b
    n = c * math.sqrt(q * r)
    at, qt = a - b * n / r, q - n * n / r
    root = math.sqrt(at * at + b * b * qt / r)
    S = qt / (root - at)  # rationalised form, no cancellation for ã < 0
    K = (b * S + n) / r
    for K_, S_, E_ in (
        lqr([[a]], [[b]], [[q]], r, [[n]]),
        tuple(x[0] for x in lqr_batch([[[a]]], [[[b]]], [[q]], r, [[n]])),
    ):
        # 1e-9: the scalar problem has |E| >= 1.4e-3 here, so its relative
        # conditioning is at most ~1e3 and the residual ~1e-16.
        assert abs(K_[0, 0] - K) <= 1e-9 * abs(K) + 1e-12
        assert abs(S_[0, 0] - S) <= 1e-9 * abs(S) + 1e-12
        assert abs(E_[0] - (-root)) <= 1e-9 * root


@given(q1=st.floats(0.01, 100.0), q2=st.floats(0.0, 100.0), r=st.floats(0.01, 100.0))
def test_double_integrator_closed_form(q1: float, q2: float, r: float) -> None:
    """``ẍ = u``, ``Q = diag(q₁, q₂)``: ``K = [√(q₁/r), √(q₂/r + 2√(q₁/r))]``; the poles
    are the roots of ``s² + k₂ s + k₁``."""
    k1 = math.sqrt(q1 / r)
    k2 = math.sqrt(q2 / r + 2.0 * k1)
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    K, _, E = lqr(A, B, np.diag([q1, q2]), r)
    # 1e-9 relative: well-conditioned 2x2 problem, residual at rounding level.
    assert rel_err(K[0], [k1, k2]) <= 1e-9
    assert pole_distance(E, np.asarray(np.roots([1.0, k2, k1]), dtype=complex)) <= 1e-7 * max(
        1.0, k2
    )


def test_lqr_docstring_example() -> None:
    """The example in :func:`lqr`'s docstring (double integrator, ``Q = I``, ``R = 1``)."""
    K, _, _ = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), 1.0)
    # 1e-12: closed form K = [1, √3], a well-conditioned problem.
    assert rel_err(K[0], [1.0, math.sqrt(3.0)]) <= 1e-12


# ------------------------------------------------------------------ python-control
@pytest.mark.parametrize("full", [False, True])
def test_lqr_matches_control_on_sbw_grid(full: bool) -> None:
    """K, S, E of :func:`lqr` and :func:`lqr_design` against ``control.lqr`` with Bryson
    weights on the hand-derived plant at a grid of speeds."""
    Q, R = bryson_by_hand(REF, full)
    Kd, Sd, Ed = lqr_design(REF, GRID, full=full)
    for k, v in enumerate(GRID):
        A, B = sbw_plant(float(v), REF, full=full)
        Kc, Sc, Ec = control.lqr(A, B, Q, R)
        K1, S1, E1 = lqr(A, B, Q, R)
        for K, S, E in ((K1[0], S1, E1), (Kd[k], Sd[k], Ed[k])):
            assert rel_err(K, Kc[0]) <= GAIN_RTOL
            assert rel_err(S, Sc) <= GAIN_RTOL
            # Poles: same relative bound, measured against the largest pole.
            assert pole_distance(E, Ec) <= GAIN_RTOL * np.abs(Ec).max()


@pytest.mark.parametrize("full", [False, True])
def test_lqr_with_cross_term_matches_control(full: bool) -> None:
    """With a cross term: the expanded feel-LQR weights (``N = ρ K_emulᵀ``) and a generic
    admissible ``N``, against ``control.lqr(A, B, Q, R, N)``."""
    d = 2.0
    Qf, Rf, Nf = feel_lqr_weights(REF, GRID, damping=d, full=full)
    Kf, Sf, Ef = feel_lqr_design(REF, GRID, damping=d, full=full)
    Qb, Rb = bryson_by_hand(REF, full)
    n = Qb.shape[0]
    # Generic N with Q − N R⁻¹ Nᵀ = Q/2 ⪰ 0: N = √(R/2) · Q^{1/2} w with |w| = 1.
    w = np.linspace(1.0, -1.0, n) / np.linalg.norm(np.linspace(1.0, -1.0, n))
    N_gen = math.sqrt(Rb[0, 0] / 2) * (np.sqrt(np.diag(Qb)) * w)[:, None]
    for k, v in enumerate(GRID):
        A, B = sbw_plant(float(v), REF, full=full)
        Kc, Sc, Ec = control.lqr(A, B, Qf[k], Rf[k], Nf[k])
        assert rel_err(Kf[k], Kc[0]) <= GAIN_RTOL
        assert rel_err(Sf[k], Sc) <= GAIN_RTOL
        assert pole_distance(Ef[k], Ec) <= GAIN_RTOL * np.abs(Ec).max()
        Kc2, Sc2, Ec2 = control.lqr(A, B, Qb, Rb, N_gen)
        K2, S2, E2 = lqr(A, B, Qb, Rb, N_gen)
        assert rel_err(K2[0], Kc2[0]) <= GAIN_RTOL
        assert rel_err(S2, Sc2) <= GAIN_RTOL
        assert pole_distance(E2, Ec2) <= GAIN_RTOL * np.abs(Ec2).max()


_ELEMENT = st.integers(-300, 300).map(lambda k: k / 100)  # no subnormal or tiny entries


@st.composite
def lq_problems(
    draw: st.DrawFn,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Random stacked systems with shared weights; ``[[Q, N], [Nᵀ, R]] ⪰ 0.1 I`` so
    ``R ≻ 0`` and ``Q − N R⁻¹ Nᵀ ⪰ 0.1 I``."""
    n, m, M = draw(st.integers(1, 5)), draw(st.integers(1, 2)), draw(st.integers(1, 4))
    A = draw(arrays(np.float64, (M, n, n), elements=_ELEMENT))
    B = draw(arrays(np.float64, (M, n, m), elements=_ELEMENT))
    W = draw(arrays(np.float64, (n + m, n + m), elements=_ELEMENT))
    J = W @ W.T + 0.1 * np.eye(n + m)
    return A, B, J[:n, :n], J[n:, n:], J[:n, n:]


def _well_controllable(A: FloatArray, B: FloatArray) -> bool:
    n = A.shape[0]
    C = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    s = np.linalg.svd(C, compute_uv=False)
    return bool(s[-1] > 1e-2 and s[-1] > 1e-4 * s[0])


@settings(max_examples=80)
@given(lq_problems())
def test_random_systems_match_control(
    problem: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
) -> None:
    """Batched LQR with a cross term on random (well-controllable) systems vs python-control."""
    A, B, Q, R, N = problem
    assume(all(_well_controllable(A[k], B[k]) for k in range(A.shape[0])))
    K, S, E, info = lqr_batch(A, B, Q, R, N, return_info=True)
    assert K.shape == (A.shape[0], B.shape[2], A.shape[1])
    for k in range(A.shape[0]):
        Kc, Sc, Ec = control.lqr(A[k], B[k], Q, R, N)
        assert rel_err(K[k], Kc) <= GAIN_RTOL
        assert rel_err(S[k], Sc) <= GAIN_RTOL
        assert pole_distance(E[k], Ec) <= GAIN_RTOL * max(1.0, np.abs(Ec).max())
        # Residual recomputed here; 1e-12 is far above rounding (~1e-16) and far below
        # the documented default rtol of the solver (1e-9).
        assert care_residual(A[k], B[k], Q, R, N, S[k]) <= 1e-12
    assert np.all(info.residuals <= info.rtol)


@settings(max_examples=40)
@given(physical_parameters(), speeds(0.5, 60.0), st.booleans())
def test_random_machines_match_control(p: Parameters, v: float, full: bool) -> None:
    """Bryson LQR on random physical machines (hand-derived plant) vs python-control."""
    vs = np.array([v, 1.0, 10.0, 40.0])
    K, S, E = lqr_design(p, vs, full=full)
    Q, R = bryson_by_hand(p, full)
    for k, vk in enumerate(vs):
        A, B = sbw_plant(float(vk), p, full=full)
        Kc, Sc, Ec = control.lqr(A, B, Q, R)
        assert rel_err(K[k], Kc[0]) <= GAIN_RTOL
        assert rel_err(S[k], Sc) <= GAIN_RTOL
        assert pole_distance(E[k], Ec) <= GAIN_RTOL * np.abs(Ec).max()
    assert np.all(E.real < 0)


# ------------------------------------------------------------------ batched vs per point
@pytest.mark.parametrize("newton_steps", [0, 1, 2])
def test_batched_equals_per_point(newton_steps: int) -> None:
    """:func:`lqr_batch` (speed-dependent Q, shared R) equals a loop of :func:`lqr`."""
    vs = np.linspace(1.0, 40.0, 40)
    sweep = linearize_sweep("sbw", vs, REF)
    A, B = np.array(sweep.A), np.array(sweep.B[:, :, :1])
    Qb, Rb = bryson_by_hand(REF, False)
    Qs = Qb[None] * (1.0 + vs / 10.0)[:, None, None]  # a speed-scheduled weight
    K, S, E, info = lqr_batch(A, B, Qs, Rb, newton_steps=newton_steps, return_info=True)
    assert isinstance(info, LqrBatchInfo)
    assert info.newton_steps == newton_steps
    assert info.residuals.shape == (vs.size,)
    for k in range(vs.size):
        Kk, Sk, Ek = lqr(A[k], B[k], Qs[k], Rb)
        # Both satisfy the ARE to <= 1e-9 relative (per-point: scipy + polish); the
        # reduced plant is well conditioned, so 1e-8 covers the difference.
        assert rel_err(K[k], Kk) <= GAIN_RTOL
        assert rel_err(S[k], Sk) <= GAIN_RTOL
        assert pole_distance(E[k], Ek) <= GAIN_RTOL * np.abs(Ek).max()
        assert care_residual(A[k], B[k], Qs[k], Rb, np.zeros((4, 1)), S[k]) <= info.rtol


def test_shared_and_stacked_inputs_agree() -> None:
    """Shared ``B``/``Q``/``R``/``N`` give the same result as the same values stacked."""
    vs = np.array([3.0, 12.0, 33.0])
    sweep = linearize_sweep("sbw", vs, REF)
    A = np.array(sweep.A)
    B = np.array(sweep.B[0, :, :1])  # B of sbw does not depend on speed
    Qb, Rb = bryson_by_hand(REF, False)
    N = 0.1 * np.sqrt(Rb[0, 0] * np.diag(Qb))[:, None] / 2.0
    shared = lqr_batch(A, B, Qb, float(Rb[0, 0]), N)
    stacked = lqr_batch(
        A, np.stack([B] * 3), np.stack([Qb] * 3), np.stack([Rb] * 3), np.stack([N] * 3)
    )
    for x, y in zip(shared, stacked, strict=True):
        # Identical arithmetic on identical numbers.
        assert np.array_equal(x, y)


def test_fallback_path_is_taken_and_correct() -> None:
    """A point whose closed-loop poles lie within 1e-10·|λ| of the imaginary axis is
    rejected from the batched path and solved per point; a regular point is not.

    Point 0: double integrator, ``Q = I``: ``K = [1, √3]``. Point 1: a stable oscillator
    ``Re λ = −1e-11`` with ``Q = 0``: the minimum-energy regulator of a stable plant is
    ``K = 0`` (``S = 0``), and the poles stay at ``−1e-11 ± j``.
    """
    eps = 1e-11
    A = np.stack([[[0.0, 1.0], [0.0, 0.0]], [[-eps, 1.0], [-1.0, -eps]]])
    B = np.array([[0.0], [1.0]])
    Q = np.stack([np.eye(2), np.zeros((2, 2))])
    K, S, E, info = lqr_batch(A, B, Q, 1.0, return_info=True)
    assert info.fallbacks == 1
    assert info.fallback_indices == (1,)
    # 1e-12: both are exact closed forms of well-conditioned points.
    assert rel_err(K[0, 0], [1.0, math.sqrt(3.0)]) <= 1e-12
    assert np.abs(K[1]).max() <= 1e-12
    assert np.abs(S[1]).max() <= 1e-12
    assert pole_distance(E[1], np.array([-eps + 1j, -eps - 1j])) <= 1e-12
    assert np.all(E.real < 0)


def test_reference_sweep_needs_no_fallback() -> None:
    """On the reference machine over 1–40 m/s the batched path solves every point."""
    vs = np.linspace(1.0, 40.0, 400)
    for full in (False, True):
        *_, info = lqr_design(REF, vs, full=full, return_info=True)
        assert info.fallbacks == 0
        *_, info = feel_lqr_design(REF, vs, damping=0.5, full=full, return_info=True)
        assert info.fallbacks == 0


def test_cost_of_gain_is_riccati_solution_and_optimal() -> None:
    """Independent optimality check: the cost matrix ``P`` of the returned ``K`` (a
    Lyapunov solve with scipy) equals ``S``, and perturbed stabilising gains cost more."""
    rng = np.random.default_rng(7)
    Qb, Rb = bryson_by_hand(REF, False)
    Nn = np.zeros((4, 1))
    for v in (2.0, 10.0, 35.0):
        A, B = sbw_plant(v, REF)
        K, S, _ = lqr(A, B, Qb, Rb)

        def cost(Kx: FloatArray, A: FloatArray = A, B: FloatArray = B) -> FloatArray:
            Ac = A - B @ Kx
            W = Qb - Nn @ Kx - Kx.T @ Nn.T + Kx.T @ Rb @ Kx
            P: FloatArray = scipy.linalg.solve_continuous_lyapunov(Ac.T, -W)
            return P

        # 1e-8: the Lyapunov solve has its own rounding (condition ~ pole spread).
        assert rel_err(cost(K), S) <= 1e-8
        for _ in range(5):
            dK = 0.05 * np.abs(K) * rng.standard_normal(K.shape)
            assert np.all(np.linalg.eigvals(A - B @ (K + dK)).real < 0)
            # A 5 % perturbation raises the cost by O(|dK|²) — well above rounding.
            assert np.trace(cost(K + dK)) > np.trace(S) * (1.0 + 1e-9)


# ------------------------------------------------------------------ pole placement
LQR_REGION = PoleRegion(decay=1.0, damping_ratio=0.5)
"""Bryson LQR on the reference machine: every closed-loop pole decays at least at
1 1/s with a damping ratio of at least 0.5 over 1–40 m/s (the design keeps the slowest
real pole near −1.7 1/s at walking pace and the yaw-sideslip pair near ζ ≈ 0.64)."""


@pytest.mark.parametrize("full", [False, True])
@pytest.mark.parametrize("convention", ["iso", "paper"])
def test_lqr_poles_stable_and_in_region(full: bool, convention: str) -> None:
    vs = np.linspace(1.0, 40.0, 79)
    K, _, E = lqr_design(REF, vs, full=full, convention=convention)
    sweep = linearize_sweep("sbw-full" if full else "sbw", vs, REF, convention=convention)
    Acl = sweep.A - sweep.B[:, :, :1] @ K[:, None, :]
    E_ind = np.linalg.eigvals(Acl)
    for k in range(vs.size):
        # The reported poles are the eigenvalues of A − B K (1e-9 of the largest pole).
        assert pole_distance(E[k], E_ind[k]) <= 1e-9 * np.abs(E_ind[k]).max()
        assert np.all(E_ind[k].real < 0), f"unstable LQR loop at {vs[k]} m/s"
        assert LQR_REGION.contains(E_ind[k]), (
            f"{vs[k]} m/s: margin {LQR_REGION.margin(E_ind[k]):.3g} to {LQR_REGION.describe()}"
        )


@pytest.mark.parametrize("full", [False, True])
@pytest.mark.parametrize("feel", [False, True])
def test_conventions_are_mirror_images(full: bool, feel: bool) -> None:
    """``paper`` is ``iso`` with the machine mirrored (``β, r → −β, −r``; hand wheel and
    voltage unchanged), ``x_p = T x``: ``K_paper = K_iso T`` and the poles coincide. The
    Bryson weights are diagonal, hence invariant under ``T``; the emulation law of the
    ``paper`` convention is the mirrored law, so the feel design transforms alike."""
    vs = np.array([2.0, 15.0, 38.0])
    T = np.diag([-1.0, -1.0, 1.0, 1.0, 1.0][: 5 if full else 4])

    def design(convention: str) -> tuple[FloatArray, FloatArray, NDArray[np.complex128]]:
        if feel:
            return feel_lqr_design(REF, vs, damping=1.0, full=full, convention=convention)
        return lqr_design(REF, vs, full=full, convention=convention)

    Ki, _, Ei = design("iso")
    Kp, _, Ep = design("paper")
    # 1e-10: an exact similarity; only rounding differs.
    assert rel_err(Kp, Ki @ T) <= 1e-10
    for k in range(vs.size):
        assert pole_distance(Ep[k], Ei[k]) <= 1e-10 * np.abs(Ei[k]).max()


# ------------------------------------------------------------------ feel-weighted LQR
def _emulation_loop(
    vs: FloatArray, d: float, p: Parameters = REF
) -> tuple[FloatArray, NDArray[np.complex128]]:
    """Hand-written emulation gains and the eigenvalues of the emulation loop."""
    Ke = np.array([emulation_gain_by_hand(p, float(v), d) for v in vs])
    ev = []
    for v, K in zip(vs, Ke, strict=True):
        A, B = sbw_plant(float(v), p)
        ev.append(np.linalg.eigvals(A - B @ K[None, :]))
    return Ke, np.array(ev)


def test_emulation_gain_by_hand_matches_design_module() -> None:
    """Guard for the helpers below: the hand-written gain equals ``emulation_gains``."""
    vs = np.array([1.0, 10.0, 40.0])
    for d in (0.0, 2.0):
        Ke, _ = _emulation_loop(vs, d)
        # 1e-12: the same closed-form expression, evaluated two ways.
        assert rel_err(emulation_gains(REF, vs, d), Ke) <= 1e-12


def test_feel_lqr_with_zero_q_keeps_or_mirrors_the_emulation_loop() -> None:
    """``Q = 0`` exactly (the limit ``Q → 0`` itself; well posed as long as no emulation
    pole lies on the imaginary axis): where the emulation loop is stable the design
    returns ``K_emul`` (``S = 0``); where not, its poles are the emulation poles with
    the unstable ones mirrored, ``λ → −λ̄`` (the minimum-energy stabilising LQR)."""
    vs = np.linspace(1.0, 40.0, 40)
    n_stable = n_unstable = 0
    for d in (0.0, 0.5, 2.0, 5.0):
        Ke, ev = _emulation_loop(vs, d)
        K, _, E = feel_lqr_design(REF, vs, damping=d, Q=np.zeros((4, 4)))
        for k in range(vs.size):
            lam = ev[k]
            if np.abs(lam.real).min() < 1e-3 * np.abs(lam).max():
                continue  # practically on the axis: the Q = 0 problem is ill conditioned
            if np.all(lam.real < 0):
                n_stable += 1
                # 1e-10: S = 0 up to rounding, so K = K_emul + BᵀS/ρ equals K_emul.
                assert rel_err(K[k], Ke[k]) <= 1e-10, f"{vs[k]} m/s, d = {d}"
            else:
                n_unstable += 1
                mirrored = np.where(lam.real > 0, -lam.conj(), lam)
                # 1e-8 of the largest pole: eigenvalues of a non-defective closed loop
                # whose poles are at least 1e-3·|λ|max from the axis.
                assert pole_distance(E[k], mirrored) <= 1e-8 * np.abs(lam).max(), (
                    f"{vs[k]} m/s, d = {d}"
                )
    # Both branches must actually be exercised for this test to mean anything.
    assert n_stable >= 10
    assert n_unstable >= 10
    # The brief's example point: 10 m/s with 2 N m s/rad is a stable emulation loop.
    _, ev10 = _emulation_loop(np.array([10.0]), 2.0)
    assert np.all(ev10.real < 0)


@settings(max_examples=40)
@given(physical_parameters(), speeds(0.5, 60.0), st.floats(0.0, 5.0))
def test_feel_lqr_zero_q_on_random_machines(p: Parameters, v: float, d: float) -> None:
    """The ``Q = 0`` keep-or-mirror property on random machines."""
    Ke, ev = _emulation_loop(np.array([v]), d, p)
    lam = ev[0]
    assume(np.abs(lam.real).min() > 1e-3 * np.abs(lam).max())
    K, _, E = feel_lqr_design(p, [v], damping=d, Q=np.zeros((4, 4)))
    if np.all(lam.real < 0):
        assert rel_err(K[0], Ke[0]) <= 1e-10  # as above: S = 0 up to rounding
    else:
        mirrored = np.where(lam.real > 0, -lam.conj(), lam)
        assert pole_distance(E[0], mirrored) <= 1e-8 * np.abs(lam).max()


@pytest.mark.parametrize("full", [False, True])
def test_feel_lqr_is_lqr_of_the_emulation_loop(full: bool) -> None:
    """With ``w = u − u_emul`` the feel LQR is the plain LQR of ``(A − B K_emul, B, Q, ρ)``:
    ``K = K_emul + K_w`` (python-control on the emulation loop, no cross term)."""
    vs = np.array([1.0, 8.0, 20.0, 40.0])
    d = 0.5
    states = SBW_FULL_STATES if full else SBW_STATES
    Qb, _ = bryson_weights(states, params=REF)
    Q = FEEL_Q_SCALE * Qb
    rho = 1.0 / REF.U_max**2
    K, _, E = feel_lqr_design(REF, vs, damping=d, full=full)  # default Q and ρ
    for k, v in enumerate(vs):
        A, B = sbw_plant(float(v), REF, full=full)
        Ke = emulation_gain_by_hand(REF, float(v), d)
        if full:
            Ke = np.append(Ke, 0.0)  # the current is not fed back
        Kw, _, Ew = control.lqr(A - B @ Ke[None, :], B, Q, rho)
        assert rel_err(K[k], Ke + Kw[0]) <= GAIN_RTOL
        assert pole_distance(E[k], Ew) <= GAIN_RTOL * np.abs(Ew).max()


def test_feel_lqr_weights_expand_the_feel_cost() -> None:
    """``Q' − N' R'⁻¹ N'ᵀ = Q`` and ``xᵀQ'x + ρu² + 2xᵀN'u = xᵀQx + ρ(u + K_emul x)²``."""
    vs = np.array([5.0, 25.0])
    d, rho = 1.5, 0.02
    Q = np.diag([3.0, 2.0, 1e-3, 4e-3])
    Qp, Rp, Np = feel_lqr_weights(REF, vs, damping=d, rho=rho, Q=Q)
    assert Qp.shape == (2, 4, 4) and Rp.shape == (2, 1, 1) and Np.shape == (2, 4, 1)
    rng = np.random.default_rng(3)
    for k, v in enumerate(vs):
        Ke = emulation_gain_by_hand(REF, float(v), d)
        # 1e-12 relative: a rank-one update and its removal, rounding only.
        assert rel_err(Qp[k] - Np[k] @ Np[k].T / Rp[k, 0, 0], Q) <= 1e-12
        assert Rp[k, 0, 0] == rho
        for _ in range(3):
            x, u = rng.standard_normal(4), float(rng.standard_normal())
            lhs = x @ Qp[k] @ x + rho * u * u + 2 * x @ Np[k][:, 0] * u
            rhs = x @ Q @ x + rho * (u + Ke @ x) ** 2
            assert abs(lhs - rhs) <= 1e-12 * (abs(rhs) + 1.0)


def test_feel_lqr_default_is_stable_and_scale_invariant() -> None:
    """The default feel design is stable on 1–40 m/s for several dampings, and only the
    ratio ``Q/ρ`` matters: scaling both by 10 leaves ``K`` and the poles unchanged."""
    vs = np.linspace(1.0, 40.0, 79)
    Qb, _ = bryson_weights(SBW_STATES, params=REF)
    for d in (0.0, 0.5, 2.0, 5.0):
        K, _, E = feel_lqr_design(REF, vs, damping=d)
        assert np.all(E.real < 0)
        rho = 10.0 / REF.U_max**2
        K10, _, E10 = feel_lqr_design(REF, vs, damping=d, rho=rho, Q=10.0 * FEEL_Q_SCALE * Qb)
        # 1e-9: both ARE solutions are accurate to ~1e-16 and the problem is the same.
        assert rel_err(K10, K) <= 1e-9
        assert rel_err(E10, E) <= 1e-9
    # Speed-dependent damping as an array.
    K_arr, _, _ = feel_lqr_design(REF, vs, damping=np.linspace(0.0, 5.0, vs.size))
    assert K_arr.shape == (vs.size, 4)


def test_feel_lqr_default_weight_documented_trade_off() -> None:
    """The documented effect of :data:`FEEL_Q_SCALE` on the reference machine (1–40 m/s,
    dampings 0, 0.5, 2, 5 N m s/rad): where the emulation loop is already well damped
    (``ζ ≥ 0.3``, computed here from the hand-derived loop) the gains move by at most
    3.5 % of the largest emulation gain; every closed loop has ``ζ ≥ 0.08`` and decay
    ``≥ 0.12`` 1/s. The bounds are the documented figures rounded outwards."""
    vs = np.linspace(1.0, 40.0, 79)
    n_well_damped = 0
    for d in (0.0, 0.5, 2.0, 5.0):
        Ke, ev = _emulation_loop(vs, d)
        K, _, E = feel_lqr_design(REF, vs, damping=d)
        assert (-E.real / np.abs(E)).min() >= 0.08
        assert (-E.real).min() >= 0.12
        zeta_emul = (-ev.real / np.abs(ev)).min(axis=1)
        for k in np.flatnonzero(zeta_emul >= 0.3):
            n_well_damped += 1
            assert np.abs(K[k] - Ke[k]).max() <= 0.035 * np.abs(Ke[k]).max()
    assert n_well_damped >= 50  # the branch is exercised


# ------------------------------------------------------------------ Bryson weights
@pytest.mark.parametrize("full", [False, True])
def test_bryson_default_weights(full: bool) -> None:
    states = SBW_FULL_STATES if full else SBW_STATES
    Q, R = bryson_weights(states, params=REF)
    Qh, Rh = bryson_by_hand(REF, full)
    # 1e-14: the same arithmetic (1/x²) up to the order of operations.
    assert rel_err(Q, Qh) <= 1e-14
    assert rel_err(R, Rh) <= 1e-14
    # Reference machine: i_H = 8, U_max = 12 V.
    assert Q[3, 3] == pytest.approx(1.0 / (8.0 * math.pi / 2.0) ** 2, rel=1e-14)
    assert R[0, 0] == pytest.approx(1.0 / 144.0, rel=1e-14)


def test_bryson_custom_maxima_and_hand_wheel_states() -> None:
    mx = BrysonMaxima(beta=0.1, yaw_rate=0.2, hand_wheel_rate=3.0, hand_wheel_angle=1.0)
    Q, R = bryson_weights(("theta_dot", "theta", "phi", "beta", "r"), maxima=mx, u_max=24.0)
    expected = [1 / 3.0**2, 1.0, 1 / REF.i_H**2, 1 / 0.1**2, 1 / 0.2**2]
    assert rel_err(np.diag(Q), expected) <= 1e-14  # 1/x², exact up to rounding
    assert np.count_nonzero(Q - np.diag(np.diag(Q))) == 0
    assert R[0, 0] == pytest.approx(1 / 24.0**2, rel=1e-14)
    assert mx.current == 50.0  # the documented default is kept
    with pytest.raises(ParameterError, match="state 'delta_R'"):
        bryson_weights(("beta", "delta_R"))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("beta", 0.0),
        ("yaw_rate", -1.0),
        ("hand_wheel_rate", math.nan),
        ("hand_wheel_angle", math.inf),
        ("current", True),
        ("beta", "2"),
    ],
)
def test_bryson_maxima_validation(field: str, value: object) -> None:
    with pytest.raises(ParameterError, match=f"BrysonMaxima.{field}"):
        BrysonMaxima(**{field: value})  # type: ignore[arg-type]


def test_bryson_weights_validation() -> None:
    with pytest.raises(ParameterError, match="u_max"):
        bryson_weights(SBW_STATES, u_max=-12.0)
    with pytest.raises(ParameterError, match="states"):
        bryson_weights("beta")
    with pytest.raises(ParameterError, match="states"):
        bryson_weights(())
    with pytest.raises(ParameterError, match="maxima"):
        bryson_weights(SBW_STATES, maxima={"beta": 1.0})  # type: ignore[arg-type]


# ------------------------------------------------------------------ validation errors
_A = np.array([[0.0, 1.0], [-1.0, -0.5]])
_B = np.array([[0.0], [1.0]])
_Q = np.eye(2)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"Q": np.array([[1.0, 0.5], [0.0, 1.0]])}, "Q is not symmetric"),
        ({"R": -1.0}, "R has eigenvalues.*positive definite"),
        ({"R": 0.0}, "R has eigenvalues"),
        ({"A": np.ones((2, 3))}, "A has shape"),
        ({"A": np.ones(2)}, "A has shape"),
        ({"B": np.ones((3, 1))}, "B has shape"),
        ({"Q": np.eye(3)}, "Q has shape"),
        ({"R": np.eye(2)}, "R has shape"),
        ({"N": np.ones((2, 2))}, "N has shape"),
        ({"A": np.array([[np.nan, 1.0], [0.0, 1.0]])}, r"A\[0, 0\] = nan is not finite"),
        ({"B": np.array([[0.0], [np.inf]])}, "B.* is not finite"),
        ({"Q": np.array([[1.0, 0.0], [0.0, np.nan]])}, "Q.* is not finite"),
        ({"R": math.nan}, "R = nan is not finite"),
        ({"N": np.array([[np.nan], [0.0]])}, "N.* is not finite"),
        ({"Q": np.diag([1.0, -1.0])}, "Q has a negative eigenvalue"),
        ({"N": np.array([[2.0], [0.0]])}, "Q − N R⁻¹ Nᵀ has a negative eigenvalue"),
        ({"A": "x"}, "A = 'x' is not an array"),
        ({"rtol": 0.0}, "rtol"),
        ({"rtol": 2.0}, "rtol"),
    ],
)
def test_lqr_validation(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"A": _A, "B": _B, "Q": _Q, "R": 1.0, "N": None}
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        lqr(**args)  # type: ignore[arg-type]


def test_lqr_batch_validation() -> None:
    A2 = np.stack([_A, _A])
    with pytest.raises(ParameterError, match="B has 3 stacked matrices for 2"):
        lqr_batch(A2, np.stack([_B] * 3), _Q, 1.0)
    with pytest.raises(ParameterError, match=r"Q has shape \(3, 2, 2\)"):
        lqr_batch(A2, _B, np.stack([_Q] * 3), 1.0)
    with pytest.raises(ParameterError, match=r"R\[1\] has eigenvalues"):
        lqr_batch(A2, _B, _Q, np.array([[[1.0]], [[-1.0]]]))
    with pytest.raises(ParameterError, match=r"Q\[0\] is not symmetric"):
        lqr_batch(A2, _B, np.array([[[1.0, 1.0], [0.0, 1.0]], _Q]), 1.0)
    with pytest.raises(ParameterError, match="newton_steps"):
        lqr_batch(A2, _B, _Q, 1.0, newton_steps=9)
    with pytest.raises(ParameterError, match="newton_steps"):
        lqr_batch(A2, _B, _Q, 1.0, newton_steps=1.5)  # type: ignore[call-overload]
    with pytest.raises(ParameterError, match="use lqr_batch"):
        lqr(A2, _B, _Q, 1.0)
    # R badly conditioned (m = 2).
    with pytest.raises(ParameterError, match="condition number"):
        lqr(_A, np.eye(2), _Q, np.diag([1.0, 1e-14]))


def test_unstabilisable_plant_raises_riccati_error() -> None:
    """An unstable mode that the input cannot reach: no stabilising solution exists, and
    the message names the mode, the state it lives in and the point of the stack."""
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(RiccatiError, match=r"no stabilising Riccati solution: \(A, B\) is not "):
        lqr(A, B, _Q, 1.0)
    with pytest.raises(RiccatiError, match=r"point \[1\] of 2: .*mode λ = 1 \(mostly x\[0\]\)"):
        lqr_batch(np.stack([_A, A]), B, _Q, 1.0)
    # Two inputs, a stack of two: the uncontrolled third state carries the mode λ = 2.
    A2 = np.diag([0.5, -1.0, 2.0])
    B2 = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    with pytest.raises(
        RiccatiError, match=r"point \[1\] of 2: .*λ = 2 \(mostly x\[2\]\).*actuate x\[2\]"
    ):
        lqr_batch(np.stack([np.diag([-1.0, -2.0, -3.0]), A2]), B2, np.eye(3), np.eye(2))
    # A RiccatiError is a ParameterError (one-line CLI report) and a ValueError.
    assert issubclass(RiccatiError, ParameterError)
    assert issubclass(RiccatiError, ValueError)


def test_undetectable_axis_mode_raises_riccati_error() -> None:
    """``Q = 0`` on a double integrator: the modes at 0 are unobservable in the cost, so
    the optimal control leaves them on the imaginary axis; this is reported."""
    with pytest.raises(RiccatiError, match=r"the mode λ = 0 .* lies on the imaginary axis"):
        lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.zeros((2, 2)), 1.0)


# ------------------------------------------------------------------ issue 10, item 12
# The hand-wheel angle φ of the sbw plant is an integrator (A has the eigenvalue 0 with
# the eigenvector mostly along φ, the 4th state): a weight that leaves φ out cannot see
# it, so no gain with a stability margin is optimal.
_PHI_DOT_ONLY = np.diag([0.0, 0.0, 1e-6, 0.0])


@pytest.mark.parametrize("v", [3.5254237288135593, 10.0])
def test_unweighted_hand_wheel_integrator_is_named(v: float) -> None:
    """The issue's call: before, 3.53 m/s returned a gain with a closed-loop pole at
    −9.9e-16 through the scipy fallback and 10 m/s raised a message that did not name
    the cause; now both raise one error naming the point, the mode (λ = 0), the state
    it lives in and the weight that would make the problem regular."""
    sw = linearize_sweep("sbw", [v], REF)
    assert np.abs(np.linalg.eigvals(sw.A[0])).min() <= 1e-12  # the integrator
    expected = (
        r"point \[0\] of 1: no stabilising Riccati solution: the mode λ = 0 \(mostly "
        r"x\[3\].*imaginary axis.*weight the states it moves, e\.g\. Q\[3, 3\] > 0"
    )
    with pytest.raises(RiccatiError, match=expected):
        lqr_batch(sw.A, sw.B[:, :, :1], _PHI_DOT_ONLY, 1 / 144)
    with pytest.raises(RiccatiError, match=r"^no stabilising Riccati solution: the mode λ = 0"):
        lqr(sw.A[0], sw.B[0, :, :1], _PHI_DOT_ONLY, 1 / 144)


def test_unweighted_integrator_names_the_first_bad_point_of_a_stack() -> None:
    """A stack whose first point has the integrator weighted through a stacked ``Q``
    and whose second does not: the second point is named."""
    sw = linearize_sweep("sbw", [5.0, 10.0], REF)
    Q = np.stack([np.diag([0.0, 0.0, 1e-6, 1e-6]), _PHI_DOT_ONLY])
    with pytest.raises(RiccatiError, match=r"point \[1\] of 2: .*λ = 0 \(mostly x\[3\]"):
        lqr_batch(sw.A, sw.B[:, :, :1], Q, 1 / 144)


def test_weighting_the_integrator_makes_the_problem_regular() -> None:
    """The advice of the message works: with ``Q[3, 3] > 0`` the same points solve on
    the fast path, every pole has a margin and the gains are python-control's."""
    vs = [3.5254237288135593, 10.0]
    sw = linearize_sweep("sbw", vs, REF)
    Q = np.diag([0.0, 0.0, 1e-6, 1e-6])
    K, _, E, info = lqr_batch(sw.A, sw.B[:, :, :1], Q, 1 / 144, return_info=True)
    assert info.fallbacks == 0
    # The integrator is moved to about −0.32 1/s: far from the margin (~1e-9 1/s).
    assert np.all(E.real < -0.1)
    for k in range(len(vs)):
        Kc, _, _ = control.lqr(sw.A[k], sw.B[k, :, :1], Q, 1 / 144)
        assert rel_err(K[k], Kc) <= GAIN_RTOL


def test_cross_term_enters_the_detectability_test() -> None:
    """Detectability is that of ``(Q − N R⁻¹ Nᵀ, A − B R⁻¹ Nᵀ)``, not of ``(Q, A)``.

    ``A = [[−1, 0], [1, 1]]``, ``b = e₂``, ``Q = I``, ``N = e₂``, ``R = 1``: the cost is
    ``x₁² + (x₂ + u)²``, so ``Q̃ = diag(1, 0)`` and ``Ã = [[−1, 0], [1, 0]]`` has the
    mode ``λ = 0`` along ``x₂`` that the cost does not see (``Q ≻ 0`` alone would pass
    it). python-control returns a closed-loop pole at about −7e-16 here; this is now an
    error that names the mode.
    """
    A = np.array([[-1.0, 0.0], [1.0, 1.0]])
    B = np.array([[0.0], [1.0]])
    N = np.array([[0.0], [1.0]])
    with pytest.raises(RiccatiError, match=r"the mode λ = 0 \(mostly x\[1\]\)"):
        lqr(A, B, np.eye(2), 1.0, N)
    Ns = np.stack([np.zeros((2, 1)), N])
    with pytest.raises(RiccatiError, match=r"point \[1\] of 2: .*λ = 0 \(mostly x\[1\]\)"):
        lqr_batch(np.stack([A, A]), B, np.eye(2), 1.0, Ns)
    # Without the cross term the same plant is regular (point 0 above), by closed form:
    # the unstable x₂ mode is controllable and weighted.
    _, _, E = lqr(A, B, np.eye(2), 1.0)
    assert np.all(E.real < -0.1)


def test_axis_mode_within_the_margin_is_an_error() -> None:
    """A stable oscillator with ``Re λ = −1e-14`` and ``Q = 0``: mathematically stable,
    but within the margin ``2.2e-13 ‖H‖`` (``‖H‖ ≈ 2.2``), where rounding cannot tell it
    from an axis mode. Before, ``K = 0`` was returned with those poles; now the point is
    refused and the message names the pair. (At ``Re λ = −1e-11``, 20 times the margin,
    it is a solution: :func:`test_fallback_path_is_taken_and_correct`.)"""
    eps = 1e-14
    A = np.stack([[[0.0, 1.0], [0.0, 0.0]], [[-eps, 1.0], [-1.0, -eps]]])
    Q = np.stack([np.eye(2), np.zeros((2, 2))])
    with pytest.raises(RiccatiError, match=r"point \[1\] of 2: .*λ = -1e-14\+1j"):
        lqr_batch(A, np.array([[0.0], [1.0]]), Q, 1.0)


def test_scipy_stage_applies_the_margin() -> None:
    """The per-point stage on its own (the PBH test bypassed): scipy's solution of the
    issue's problem has a pole at about −1e-15. With the margin it is refused; with the
    old rule ``Re E < 0`` (floor 0) the same call accepts it, which is what happened
    before."""
    from rwsteer.design.riccati import _lqr_one, _scaled_problem, _validate

    sw = linearize_sweep("sbw", [3.5254237288135593], REF)
    a, b, q, r, nn = _validate(sw.A, sw.B[:, :, :1], _PHI_DOT_ONLY, 1 / 144, None)
    sp = _scaled_problem(a, b, q, r, nn)
    args = (sp.a[0], sp.b[0], sp.q[0], r[0], sp.nn[0], 1e-9)
    with pytest.raises(RiccatiError, match="with the required margin"):
        _lqr_one(*args, float(sp.floor[0]))
    _, _, E, _ = _lqr_one(*args, 0.0)
    assert -1e-12 < E.real.max() < 0.0


# The hand-wheel rate and angle of the reference sbw plant at 10 m/s measured in units
# 2^-e rad/s and rad (z = D x): an exact change of units, so the gains and S of the
# badly scaled problem follow from the well-scaled one, K_z = K D⁻¹, S_z = D⁻¹ S D⁻¹.
@pytest.mark.parametrize("exponent", [40, 50])
@pytest.mark.parametrize("j", [2, 3])
def test_scaled_residual_sees_a_gain_error_the_normwise_one_misses(exponent: int, j: int) -> None:
    """A 10.7 % error in the hand-wheel rate (``j = 2``) or angle (``j = 3``) gain of the
    badly scaled problem leaves the normwise relative residual at rounding level
    (``<= 1e-15``, as the issue reports), while the acceptance residual, measured in
    balanced coordinates, is above ``1e-3``, six decades over the default ``rtol``;
    the correct solution passes both. The oracle is scipy's solution of the well-scaled
    problem; :func:`lqr_batch` on the badly scaled one matches it entry by entry."""
    from rwsteer.design.riccati import _validate, acceptance_residual

    sw = linearize_sweep("sbw", [10.0], REF)
    A0, B0 = np.array(sw.A[0]), np.array(sw.B[0, :, :1])
    Q0, R = bryson_by_hand(REF, False)
    S0 = scipy.linalg.solve_continuous_are(A0, B0, Q0, R)
    K0 = np.linalg.solve(R, B0.T @ S0)
    d = np.array([1.0, 1.0, 2.0**exponent, 2.0**exponent])
    A, B, Q = d[:, None] * A0 / d[None, :], d[:, None] * B0, Q0 / np.outer(d, d)
    S, K = S0 / np.outer(d, d), K0 / d[None, :]
    # Wrong S: the entry (2, j) (and (j, 2)) moved so that B_zᵀ S / r changes gain j by
    # 10.7 % and no other (B_z has its only entry in row 2).
    c = 0.107 * K[0, j] * R[0, 0] / B[2, 0]
    S_wrong = S.copy()
    S_wrong[2, j] += c
    if j != 2:
        S_wrong[j, 2] += c
    K_wrong = np.linalg.solve(R, B.T @ S_wrong)
    gain_change = np.abs(K_wrong - K) / np.abs(K)
    # 1e-12: the other gains are untouched up to rounding.
    assert abs(gain_change[0, j] - 0.107) <= 1e-12
    assert np.delete(gain_change[0], j).max() <= 1e-12
    N0 = np.zeros((4, 1))
    # The premise: the normwise residual cannot tell the two apart.
    assert care_residual(A, B, Q, R, N0, S) <= 1e-15
    assert care_residual(A, B, Q, R, N0, S_wrong) <= 1e-15
    problem = _validate(A, B, Q, R, None)
    right = acceptance_residual(*problem, S[None])[0]
    wrong = acceptance_residual(*problem, S_wrong[None])[0]
    # 1e-12: scipy's solution of the well-scaled problem is at ~1e-14 in balanced
    # coordinates. 1e-3: observed 4e-3 .. 0.1 (the error is 10 % of entries that carry
    # a share of the balanced terms).
    assert right <= 1e-12
    assert wrong >= 1e-3
    K_b, _, _, info = lqr_batch(A, B, Q, R, return_info=True)
    # Entry by entry (each relative to itself): what the normwise view cannot check.
    assert np.all(np.abs(K_b[0] - K) <= GAIN_RTOL * np.abs(K))
    assert np.all(info.residuals <= 1e-14)


def test_design_validation() -> None:
    with pytest.raises(ParameterError, match="Parameters instance"):
        lqr_design({"m": 1.0}, [10.0])  # type: ignore[call-overload]
    with pytest.raises(ParameterError, match="speed"):
        lqr_design(REF, [10.0, -1.0])
    with pytest.raises(ParameterError, match="convention"):
        lqr_design(REF, [10.0], convention="sae")
    with pytest.raises(ParameterError, match="Q has shape"):
        lqr_design(REF, [10.0], Q=np.eye(5))
    with pytest.raises(ParameterError, match="rho"):
        feel_lqr_design(REF, [10.0], damping=1.0, rho=0.0)
    with pytest.raises(ParameterError, match="rho"):
        feel_lqr_design(REF, [10.0], damping=1.0, rho=math.nan)
    with pytest.raises(ParameterError, match="damping"):
        feel_lqr_design(REF, [10.0], damping=-1.0)
    with pytest.raises(ParameterError, match="Q has a negative eigenvalue"):
        feel_lqr_design(REF, [10.0], damping=1.0, Q=np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(ParameterError, match="Q is not symmetric"):
        feel_lqr_weights(REF, [10.0], damping=1.0, Q=np.triu(np.ones((4, 4))))
    with pytest.raises(ParameterError, match="full"):
        lqr_design(REF, [10.0], full=1)  # type: ignore[call-overload]


def test_design_shapes() -> None:
    vs = np.array([5.0, 10.0, 20.0])
    for full, n in ((False, 4), (True, 5)):
        K, S, E = lqr_design(REF, vs, full=full)
        assert K.shape == (3, n) and S.shape == (3, n, n) and E.shape == (3, n)
        # S symmetric positive definite (Bryson Q ≻ 0): the Riccati solution of a
        # detectable problem with Q ≻ 0 is ≻ 0.
        assert np.all(np.linalg.eigvalsh(S) > 0)
        assert np.array_equal(S, np.swapaxes(S, -1, -2))
        # Least stable pole first, as rwsteer.models.sorted_poles orders them.
        assert np.all(E.real[:, 0] >= E.real.max(axis=1))


# ------------------------------------------------------------------ issue 10, item 14
# Riccati benchmark problems of several sizes, built from their definitions (the
# scalable examples of the CAREX collection, Abels & Benner 1999, are of these kinds):
# heat conduction in a rod (finite differences, Dirichlet ends), a chain of masses and
# springs, and a string of vehicles. Above the batched size (12 states) every point is
# solved by scipy and polished by Newton steps; the references are a closed form and
# scipy's own solution.


def _laplacian(N: int, kappa: float) -> FloatArray:
    """``κ ∂²/∂x²`` on ``N`` interior nodes of ``[0, 1]`` (Dirichlet), second differences."""
    h2 = (1.0 / (N + 1)) ** 2
    main, off = -2.0 * np.ones(N), np.ones(N - 1)
    out: FloatArray = kappa / h2 * (np.diag(main) + np.diag(off, 1) + np.diag(off, -1))
    return out


def heat_full_actuation(N: int, kappa: float, q: float) -> tuple[FloatArray, ...]:
    """Heat equation with control at every node, ``B = I``, ``Q = q I``, ``R = I``.

    ``A`` is symmetric, so everything commutes: ``S = A + (A² + q I)^{1/2}``, computed
    from the eigenvalues ``λ < 0`` of ``A`` as ``q / (√(λ² + q) − λ)`` (no
    cancellation), and the closed-loop poles are ``−√(λ² + q)``. Returns
    ``A, B, Q, R, S, E``.
    """
    A = _laplacian(N, kappa)
    lam, V = np.linalg.eigh(A)
    S = (V * (q / (np.sqrt(lam**2 + q) - lam))) @ V.T
    return A, np.eye(N), q * np.eye(N), np.eye(N), S, -np.sqrt(lam**2 + q)


def heat_rod(N: int, kappa: float) -> tuple[FloatArray, ...]:
    """Heat equation, heated over ``[0.1, 0.5]``, mean temperature over ``[0.5, 0.9]``
    weighted (``Q = cᵀ c``, rank one), ``R = 1``: one input, one output."""
    x = np.arange(1, N + 1) / (N + 1)
    b = ((x >= 0.1) & (x <= 0.5)).astype(float)[:, None]
    sensed = (x >= 0.5) & (x <= 0.9)
    c = sensed.astype(float)[None, :] / np.count_nonzero(sensed)
    return _laplacian(N, kappa), b, c.T @ c, np.eye(1)


def mass_chain(masses: int, k: float, damping: float = 0.1) -> tuple[FloatArray, ...]:
    """Unit masses in a row, springs ``k`` between neighbours and to both walls, viscous
    damping on each; a force on the first mass; ``Q = I``, ``R = 1``. States
    ``[positions, velocities]``, ``n = 2 · masses``."""
    off = np.ones(masses - 1)
    stiffness = k * (2.0 * np.eye(masses) - np.diag(off, 1) - np.diag(off, -1))
    A = np.block(
        [[np.zeros((masses, masses)), np.eye(masses)], [-stiffness, -damping * np.eye(masses)]]
    )
    b = np.zeros((2 * masses, 1))
    b[masses, 0] = 1.0
    return A, b, np.eye(2 * masses), np.eye(1)


def vehicle_string(vehicles: int, q_distance: float) -> tuple[FloatArray, ...]:
    """A string of vehicles with first-order speed dynamics ``v̇ᵢ = −vᵢ + uᵢ`` and the
    distances ``ḋᵢ = vᵢ − vᵢ₊₁`` (states ``v₁, d₁, v₂, …, v_l``, ``n = 2l − 1``, one
    input per vehicle); only the distances are weighted. The distances are
    integrators (``l − 1`` eigenvalues 0), seen through ``Q`` and moved by ``u``."""
    n = 2 * vehicles - 1
    A, B, Q = np.zeros((n, n)), np.zeros((n, vehicles)), np.zeros((n, n))
    for i in range(vehicles):
        A[2 * i, 2 * i] = -1.0
        B[2 * i, i] = 1.0
        if i < vehicles - 1:
            A[2 * i + 1, 2 * i] = 1.0
            A[2 * i + 1, 2 * i + 2] = -1.0
            Q[2 * i + 1, 2 * i + 1] = q_distance
    return A, B, Q, np.eye(vehicles)


def _stack(problems: list[tuple[FloatArray, ...]]) -> tuple[FloatArray, ...]:
    return tuple(np.stack([p[i] for p in problems]) for i in range(len(problems[0])))


def _solve_traced(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.complex128], LqrBatchInfo, float]:
    """:func:`lqr_batch` with its peak traced memory [MB] (numpy's buffers included)."""
    tracemalloc.start()
    try:
        K, S, E, info = lqr_batch(A, B, Q, R, return_info=True)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
    return K, S, E, info, peak


# Peak memory of one stack of three points at n = 200 (the largest problems here):
# scipy's pencil (2n + m)² and its Schur vectors, ~32 MB with m = n = 200 inputs. The
# dense operator the batched path would build is (n(n+1)/2)² doubles per point, 3.2 GB
# at n = 200 (and the earlier Kronecker pattern n² times that again).
PEAK_MB = 64.0
# Relative ARE residual (the solver's measure, recomputed independently here in the
# original coordinates, which are well scaled for these problems): observed at most
# 3.5e-14 after the Newton polish; scipy alone reaches only 1e-10 .. 6e-9 on the stiff
# heat problems.
BENCH_RESIDUAL = 1e-12


@pytest.mark.parametrize("N", [10, 64, pytest.param(200, marks=pytest.mark.slow)])
def test_heat_equation_with_full_actuation_matches_closed_form(N: int) -> None:
    """Stacks of three (diffusivity and weight varied) at n = 10 (batched path), 64 and
    200 (per point): S, K = S and the poles against the closed form."""
    A, B, Q, R, S_ref, E_ref = _stack(
        [heat_full_actuation(N, kappa, q) for kappa, q in ((1.0, 1.0), (0.1, 10.0), (0.01, 100.0))]
    )
    K, S, E, info, peak = _solve_traced(A, B, Q, R)
    assert info.fallbacks == (0 if N <= 12 else 3)
    assert peak <= PEAK_MB
    for k in range(3):
        # 1e-10: observed <= 1e-12; the closed-loop spectrum spans up to 4.4e4 : 1
        # (n = 200, κ = 1), which bounds the relative condition number of S.
        assert rel_err(S[k], S_ref[k]) <= 1e-10
        assert rel_err(K[k], S_ref[k]) <= 1e-10  # K = R⁻¹ Bᵀ S = S
        assert pole_distance(E[k], E_ref[k]) <= 1e-10 * np.abs(E_ref[k]).max()
        assert care_residual(A[k], B[k], Q[k], R[k], np.zeros((N, N)), S[k]) <= BENCH_RESIDUAL


_BENCHMARKS = {
    "heat rod n=10": lambda: [heat_rod(10, kappa) for kappa in (1.0, 0.1, 0.01)],
    "heat rod n=64": lambda: [heat_rod(64, kappa) for kappa in (1.0, 0.1, 0.01)],
    "heat rod n=100": lambda: [heat_rod(100, kappa) for kappa in (1.0, 0.1, 0.01)],
    "mass chain n=8": lambda: [mass_chain(4, k) for k in (1.0, 4.0, 16.0)],
    "mass chain n=64": lambda: [mass_chain(32, k) for k in (1.0, 4.0, 16.0)],
    "vehicles n=9": lambda: [vehicle_string(5, q) for q in (10.0, 1.0, 100.0)],
    "vehicles n=63": lambda: [vehicle_string(32, q) for q in (10.0, 1.0, 100.0)],
    "vehicles n=199": lambda: [vehicle_string(100, q) for q in (10.0, 1.0, 100.0)],
}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(name, marks=pytest.mark.slow) if name.endswith("199") else name
        for name in _BENCHMARKS
    ],
)
def test_benchmark_problems_match_scipy(name: str) -> None:
    """Stacks of three of each benchmark: the residual at most ``BENCH_RESIDUAL`` and no
    larger than scipy's own (plus rounding), ``S`` as scipy's, a stable closed loop whose
    poles are those of the returned gain, and modest peak memory."""
    A, B, Q, R = _stack(_BENCHMARKS[name]())
    n, m = A.shape[1], B.shape[2]
    K, S, E, info, peak = _solve_traced(A, B, Q, R)
    assert peak <= PEAK_MB
    assert info.fallbacks == (0 if n <= 12 else 3)
    N0 = np.zeros((n, m))
    for k in range(3):
        S_sp = scipy.linalg.solve_continuous_are(A[k], B[k], Q[k], R[k])
        ours = care_residual(A[k], B[k], Q[k], R[k], N0, S[k])
        theirs = care_residual(A[k], B[k], Q[k], R[k], N0, S_sp)
        assert ours <= BENCH_RESIDUAL
        assert ours <= theirs + 1e-14
        # 1e-8 (GAIN_RTOL): observed <= 8e-11; scipy's S is itself only as good as its
        # residual (up to 6e-9 on the heat rod at n = 100).
        assert rel_err(S[k], S_sp) <= GAIN_RTOL
        assert np.all(E[k].real < 0)
        E_own = np.linalg.eigvals(A[k] - B[k] @ K[k])
        # 1e-9 of the largest pole: eigenvalue rounding of the (non-normal) closed loop.
        assert pole_distance(E[k], E_own) <= 1e-9 * np.abs(E_own).max()


@pytest.mark.parametrize("n", [13, 64, 150])
def test_lyapunov_above_batch_size_matches_eigen_formula(n: int) -> None:
    """Above 12 states :func:`lyapunov_batch` solves per matrix (scipy); the reference is
    the eigen-decomposition formula for symmetric ``Ac = V Λ Vᵀ``:
    ``X = V [(Vᵀ C V)ᵢⱼ / (λᵢ + λⱼ)] Vᵀ``."""
    rng = np.random.default_rng(n)
    M = 3
    Ac, C, X_ref = np.empty((M, n, n)), np.empty((M, n, n)), np.empty((M, n, n))
    for k in range(M):
        V, _ = np.linalg.qr(rng.standard_normal((n, n)))
        lam = -rng.uniform(0.1, 10.0, n)
        Ac[k] = (V * lam) @ V.T
        W = rng.standard_normal((n, n))
        C[k] = W + W.T
        X_ref[k] = V @ ((V.T @ C[k] @ V) / (lam[:, None] + lam[None, :])) @ V.T
    X, singular = lyapunov_batch(Ac, C)
    assert not singular.any()
    for k in range(M):
        # 1e-10: the operator's smallest separation is 0.2 and its norm <= 20, so the
        # relative condition number is ~1e2; rounding of the formula is ~1e-14.
        assert rel_err(X[k], X_ref[k]) <= 1e-10
        assert np.array_equal(X[k], X[k].T)


def test_lyapunov_above_batch_size_flags_singular_operator() -> None:
    """Eigenvalues ``±1`` of a 13-state ``Ac`` make the operator singular: that point is
    flagged (NaN), the others of the stack are solved."""
    n = 13
    good = -np.eye(n) + np.diag(np.ones(n - 1), 1)
    bad = np.diag(np.r_[1.0, -1.0, -np.ones(n - 2)])
    X, singular = lyapunov_batch(np.stack([good, bad, good]), np.stack([np.eye(n)] * 3))
    assert singular.tolist() == [False, True, False]
    assert np.isnan(X[1]).all()
    ref = scipy.linalg.solve_continuous_lyapunov(good.T, np.eye(n))
    assert rel_err(X[0], ref) <= 1e-12  # the same solver on the same matrix, symmetrised


@pytest.mark.parametrize("n", [12, 24])
def test_lyapunov_and_lqr_memory_stay_bounded(n: int) -> None:
    """Peak memory for many points (batched kernel at n = 12, in chunks) and at n = 24
    (per point). Before, the dense pattern alone was n² (n(n+1)/2)² doubles: 48 MB at
    n = 12, 415 MB at n = 24, and the operators of all points were built at once
    (M (n(n+1)/2)² doubles, 97 MB for the 2000 points below at n = 12)."""
    rng = np.random.default_rng(3)
    M = 2000 if n <= 12 else 20
    X0 = rng.standard_normal((M, n, n)) / math.sqrt(n)
    Ac = X0 - (np.linalg.eigvals(X0).real.max(axis=-1) + 1.0)[:, None, None] * np.eye(n)
    C = -np.broadcast_to(np.eye(n), (M, n, n)).copy()
    tracemalloc.start()
    try:
        X, singular = lyapunov_batch(Ac, C)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
    assert not singular.any()
    # 80 MB: one chunk of operators (<= 64 MB by construction) plus the solutions.
    assert peak <= 80.0
    k = M // 2
    ref = scipy.linalg.solve_continuous_lyapunov(Ac[k].T, C[k])
    assert rel_err(X[k], ref) <= 1e-10  # stable by a margin of 1, well conditioned
    A, B, Q, R = _stack([mass_chain(n // 2, k) for k in (1.0, 2.0, 3.0)])
    *_, info, peak = _solve_traced(A, B, Q, R)
    assert peak <= 16.0  # observed ~1 MB at n = 24
    assert np.all(info.residuals <= 1e-12)
