"""LMI pole-region certificates: theory, soundness, the affine closed loop, robust pieces.

Independent references used here: the Chilali–Gahinet matrices are rebuilt with
``numpy.kron`` from the characteristic matrices ``(L, M)`` of each region part, whose
sign pattern is checked against the geometry of :class:`PoleRegion` point by point;
closed loops are rebuilt from the hand-derived plant of ``tests/reference.py`` and from
``linearize_sweep``; eigenvalues are recomputed with ``numpy.linalg.eigvals``.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable
from typing import Any

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.optimize import linprog

from rwsteer.design import PoleRegion, emulation_gain, emulation_gains, lmi
from rwsteer.design.lmi import (
    COMBINATIONS,
    LMI_TOLERANCE,
    certify,
    certify_robust,
    closed_loop_coefficient_function,
    combination_vertices,
    emulation_closed_loop_affine,
    region_lmi_matrices,
    region_lmi_residuals,
)
from rwsteer.models import CONVENTIONS, ParameterError, Parameters, linearize, linearize_sweep

from .reference import reference_matrices
from .strategies import physical_parameters

FloatArray = NDArray[np.float64]
REF = Parameters.reference()

# Exact-affinity check: the decomposition and the direct linearisation evaluate the same
# rational expressions in a different order, so they agree to a few ulps of the largest
# entry (entries reach ~1e4 here); 1e-12 relative leaves three orders of magnitude.
AFFINE_RTOL = 1e-12


# ----------------------------------------------------------------- independent references
def characteristic(region: PoleRegion) -> dict[str, tuple[FloatArray, FloatArray]]:
    """``(L, M)`` of each active part, ``f(s) = L + M s + Mᵀ s̄`` (written from the theory)."""
    parts = {"decay": (np.array([[2.0 * region.decay]]), np.array([[1.0]]))}
    if region.damping > 0:
        th = math.acos(region.damping)
        s, c = math.sin(th), math.cos(th)
        parts["sector"] = (np.zeros((2, 2)), np.array([[s, c], [-c, s]]))
    if math.isfinite(region.frequency):
        parts["disk"] = (-region.frequency * np.eye(2), np.array([[0.0, 1.0], [0.0, 0.0]]))
    return parts


def kron_lmi(A: FloatArray, P: FloatArray, L: FloatArray, M: FloatArray) -> FloatArray:
    """``L ⊗ P + M ⊗ (A P) + Mᵀ ⊗ (A P)ᵀ``."""
    AP = A @ P
    out: FloatArray = np.kron(L, P) + np.kron(M, AP) + np.kron(M.T, AP.T)
    return out


def real_block_matrix(poles: list[complex], rng: np.random.Generator) -> FloatArray:
    """``A = V D V⁻¹`` with the given poles (one entry per conjugate pair, Im > 0).

    ``V = Q diag(g)`` with ``Q`` orthogonal and gains in [0.5, 2]: eigenvector condition
    number at most 4, so a certificate ``P`` with modest condition number exists.
    """
    blocks = []
    for s in poles:
        if s.imag != 0.0:
            blocks.append(np.array([[s.real, s.imag], [-s.imag, s.real]]))
        else:
            blocks.append(np.array([[s.real]]))
    n = sum(b.shape[0] for b in blocks)
    D = np.zeros((n, n))
    k = 0
    for b in blocks:
        D[k : k + b.shape[0], k : k + b.shape[0]] = b
        k += b.shape[0]
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    V = Q @ np.diag(rng.uniform(0.5, 2.0, n))
    out: FloatArray = V @ D @ np.linalg.inv(V)
    return out


def direct_closed_loops(
    params: Parameters,
    speeds: FloatArray,
    C_F: float,
    C_R: float,
    damping: FloatArray,
) -> FloatArray:
    """``A_sbw(v, C_F, C_R) − B_u K_emul(v, Ĉ_F = params.C_F, d)`` through linearize_sweep."""
    true = params.replace(C_F=C_F, C_R=C_R)
    sweep = linearize_sweep("sbw", speeds, true)
    K = emulation_gains(params, speeds, damping)
    out: FloatArray = sweep.A - sweep.B[:, :, [0]] @ K[:, None, :]
    return out


def assert_certificate_sound(A: FloatArray, cert: lmi.Certificate, region: PoleRegion) -> None:
    """Recompute everything a certified result claims, without the module's checks."""
    poles = np.linalg.eigvals(A)
    assert region.contains(poles), f"certified but poles {poles} outside {region.describe()}"
    assert region.margin(poles) > 0.0  # the strict LMI puts them strictly inside
    P = cert.P
    assert P is not None
    # T P̃ T with a power-of-two diagonal T is exactly symmetric; allow one ulp.
    np.testing.assert_allclose(P, P.T, rtol=1e-15, atol=0.0)
    assert np.linalg.eigvalsh(P)[0] > 0.0
    for part, (L, M) in characteristic(region).items():
        top = float(np.linalg.eigvalsh(kron_lmi(A, P, L, M))[-1])
        assert top < 0.0, f"{part} LMI has eigenvalue {top} >= 0 with the returned P"


# ----------------------------------------------------------------- strategies
@st.composite
def regions(draw: st.DrawFn) -> PoleRegion:
    decay = draw(st.floats(0.0, 2.0))
    damping = draw(st.one_of(st.just(0.0), st.floats(0.05, 0.9)))
    frequency = draw(st.one_of(st.just(math.inf), st.floats(2.0 * decay + 2.0, 100.0)))
    return PoleRegion(decay=decay, damping=damping, frequency=frequency)


def _inside_pole(draw: st.DrawFn, region: PoleRegion) -> complex:
    """A pole strictly inside the region by 5 % of the local scale."""
    theta_max = region.sector_angle if region.damping > 0 else 0.5 * math.pi
    phi = draw(st.floats(0.0, 0.9)) * 0.9 * theta_max
    lower = region.decay + 0.05 * (1.0 + region.decay)
    upper = 0.9 * region.frequency * math.cos(phi) if math.isfinite(region.frequency) else 100.0
    if upper <= 1.05 * lower:
        phi, upper = 0.0, 0.9 * region.frequency
    x = draw(st.floats(lower, upper)) if upper > lower else lower
    return complex(-x, x * math.tan(phi))


@st.composite
def inside_cases(draw: st.DrawFn) -> tuple[PoleRegion, list[complex], int]:
    region = draw(regions())
    poles = [_inside_pole(draw, region) for _ in range(draw(st.integers(1, 3)))]
    return region, poles, draw(st.integers(0, 2**32 - 1))


@st.composite
def outside_cases(draw: st.DrawFn) -> tuple[str, PoleRegion, list[complex], int]:
    """A region with one part active and one pole (pair) violating exactly that part."""
    part = draw(st.sampled_from(["decay", "sector", "disk"]))
    if part == "decay":
        region = PoleRegion(decay=draw(st.floats(0.0, 2.0)))
        re = -region.decay + draw(st.floats(0.05, 5.0)) * (1.0 + region.decay)
        im = draw(st.one_of(st.just(0.0), st.floats(0.1, 5.0)))
        bad = complex(re, im)
    elif part == "sector":
        region = PoleRegion(damping=draw(st.floats(0.1, 0.9)))
        th = region.sector_angle
        phi = draw(st.floats(th + 0.05, 0.5 * math.pi - 0.02))
        r = draw(st.floats(0.5, 50.0))
        bad = complex(-r * math.cos(phi), r * math.sin(phi))
    else:
        region = PoleRegion(frequency=draw(st.floats(2.0, 50.0)))
        r = draw(st.floats(1.05, 3.0)) * region.frequency
        phi = draw(st.floats(0.0, 1.2))
        bad = complex(-r * math.cos(phi), r * math.sin(phi))
    good = [_inside_pole(draw, region) for _ in range(draw(st.integers(0, 2)))]
    return part, region, [bad, *good], draw(st.integers(0, 2**32 - 1))


# ----------------------------------------------------------------- theory
@given(region=regions(), re=st.floats(-120.0, 20.0), im=st.floats(0.0, 120.0))
def test_characteristic_functions_describe_the_region(
    region: PoleRegion, re: float, im: float
) -> None:
    """``f_D(s) ≺ 0`` exactly for the points strictly inside the region's geometry."""
    s = complex(re, im)
    distance = float(region.distances([s])[0])
    # Points within 1e-9 of the boundary are left out: rounding decides them either way.
    if abs(distance) <= 1e-9 * (1.0 + abs(s)):
        return
    negative = all(
        float(np.linalg.eigvalsh(L + M * s + M.T * s.conjugate())[-1]) < 0.0
        for L, M in characteristic(region).values()
    )
    assert negative == (distance > 0.0), (s, region.describe(), distance)


@given(region=regions(), seed=st.integers(0, 2**32 - 1), n=st.integers(1, 5))
def test_region_lmi_matrices_are_the_kronecker_forms(region: PoleRegion, seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 10.0
    X = rng.normal(size=(n, n))
    P = X @ X.T + np.eye(n)
    mats = region_lmi_matrices(A, P, region)
    ref = characteristic(region)
    assert set(mats) == set(ref)
    for part, (L, M) in ref.items():
        K = kron_lmi(A, P, L, M)
        # Same sums of products in another order: rounding of the size eps * ||terms||.
        omega = region.frequency if math.isfinite(region.frequency) else 0.0
        scale = (np.abs(A).max() * n + 2.0 * region.decay + omega) * np.abs(P).max()
        np.testing.assert_allclose(mats[part], K, rtol=0, atol=1e-12 * scale)
    absolute, relative = region_lmi_residuals(A, P, region)
    for part, M_ in mats.items():
        # The same symmetric eigenproblem solved twice: equal up to LAPACK's ordering
        # of operations, far below 1e-12 relative.
        assert absolute[part] == pytest.approx(np.linalg.eigvalsh(M_)[-1], rel=1e-12, abs=0)
        assert math.copysign(1.0, relative[part]) == math.copysign(1.0, absolute[part])


# ----------------------------------------------------------------- single certificates
@settings(max_examples=60)
@given(case=inside_cases())
def test_inside_matrices_are_certified_soundly(
    case: tuple[PoleRegion, list[complex], int],
) -> None:
    region, poles, seed = case
    A = real_block_matrix(poles, np.random.default_rng(seed))
    assert region.margin(np.linalg.eigvals(A)) > 0.0  # construction check
    cert = certify(A, region)
    # Eigenvector condition number <= 4 and a 5 % margin: a well-conditioned P exists,
    # so a failure to certify here is a regression, not bad luck.
    assert cert.status == "certified", cert.message
    assert_certificate_sound(A, cert, region)
    assert all(v <= -LMI_TOLERANCE for v in cert.lmi_relative.values())


@settings(max_examples=90)
@given(case=outside_cases())
def test_outside_matrices_are_never_certified(
    case: tuple[str, PoleRegion, list[complex], int],
) -> None:
    part, region, poles, seed = case
    A = real_block_matrix(poles, np.random.default_rng(seed))
    assert not region.contains(np.linalg.eigvals(A))  # construction check
    cert = certify(A, region)
    assert not cert.certified
    assert cert.pole_margin < 0.0
    # Poles outside the region prove that no P exists (the region LMIs are necessary),
    # so the verdict is "infeasible" whatever the solver reported.
    assert cert.status == "infeasible", (part, cert.message)


def test_unstable_scalar_is_infeasible() -> None:
    cert = certify([[1.0]], PoleRegion())
    assert cert.status == "infeasible", cert.message
    assert cert.solver_status == "infeasible"


def test_boundary_pole_is_not_certified() -> None:
    """Re s = −σ is in the closed region, but the strict LMI cannot hold there."""
    region = PoleRegion(decay=1.0)
    A = np.diag([-1.0, -2.0])
    assert region.contains(np.linalg.eigvals(A))
    assert certify(A, region).status == "not-certified"


def test_certificate_in_original_coordinates_for_a_badly_scaled_loop() -> None:
    """The reference emulation loop has entries from 1e-2 to 3e3: balancing is needed."""
    region = PoleRegion(decay=0.1, damping=0.2, frequency=40.0)
    m = linearize("sbw", 10.0, REF)
    A = m.A - m.B[:, [0]] @ emulation_gain(REF, 10.0, 2.0)[None, :]
    cert = certify(A, region)
    assert cert.status == "certified", cert.message
    assert_certificate_sound(A, cert, region)
    T = cert.scaling
    assert cert.P_scaled is not None and cert.P is not None
    np.testing.assert_array_equal(cert.P, (cert.P_scaled * T[:, None]) * T[None, :])
    json.dumps(cert.as_dict(), allow_nan=False)


def test_problem_is_dpp_built_once_and_reused() -> None:
    parts = ("decay", "sector")
    first = lmi._problem(3, 1, parts)
    assert first is lmi._problem(3, 1, parts)
    assert first.problem.is_dpp()
    region = PoleRegion(decay=0.5, damping=0.5)
    good = np.diag([-1.0, -2.0, -3.0])
    bad = np.diag([-1.0, -2.0, 0.2])
    # Alternating data on the same compiled problem: each result follows its own data.
    assert certify(good, region).certified
    assert not certify(bad, region).certified
    assert certify(good, region).certified


# ----------------------------------------------------------------- solver failure paths
class FakePanic(BaseException):
    """Stands in for pyo3_runtime.PanicException (a BaseException)."""


def test_clarabel_panic_gives_not_certified(monkeypatch: pytest.MonkeyPatch) -> None:
    def panic(self: cp.Problem, *args: object, **kwargs: object) -> None:
        raise FakePanic("thread panicked at 'index out of bounds'")

    monkeypatch.setattr(cp.Problem, "solve", panic)
    cert = certify(np.diag([-1.0, -2.0]), PoleRegion(decay=0.5))
    assert cert.status == "not-certified"
    assert cert.solver_status == "solver_panic"
    assert "FakePanic" in cert.message
    robust = certify_robust(
        REF, (5.0, 20.0), damping=2.0, region=PoleRegion(decay=0.1), min_width=7.5
    )
    assert robust.status == "not-certified"
    assert all(p.solver_status == "solver_panic" for p in robust.intervals)
    assert robust.n_solves == 3  # one split down to min_width, then the two halves


def test_solver_error_gives_not_certified(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(self: cp.Problem, *args: object, **kwargs: object) -> None:
        raise cp.SolverError("Solver 'CLARABEL' failed.")

    monkeypatch.setattr(cp.Problem, "solve", fail)
    cert = certify(np.diag([-1.0, -2.0]), PoleRegion(decay=0.5))
    assert (cert.status, cert.solver_status) == ("not-certified", "solver_error")


def test_keyboard_interrupt_propagates(monkeypatch: pytest.MonkeyPatch) -> None:
    def interrupt(self: cp.Problem, *args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cp.Problem, "solve", interrupt)
    with pytest.raises(KeyboardInterrupt):
        certify(np.diag([-1.0, -2.0]), PoleRegion(decay=0.5))


@pytest.mark.parametrize(
    ("A", "fake_P"),
    [
        (np.diag([-1.0, -2.0]), -np.eye(2)),  # not positive definite
        (np.diag([-1.0, -2.0]), np.array([[1.0, 2.0], [2.0, 1.0]])),  # indefinite
        (np.diag([-1.0, -2.0]), np.diag([1.0, 1e-13])),  # singular to the tolerance
        (np.diag([0.5, -2.0]), np.eye(2)),  # unstable: the decay LMI fails with any P
    ],
)
def test_false_optimal_is_caught_by_verification(
    monkeypatch: pytest.MonkeyPatch, A: FloatArray, fake_P: FloatArray
) -> None:
    """A solver that claims "optimal" with a useless P (as SCS did) must not certify."""

    def lie(self: cp.Problem, *args: object, **kwargs: object) -> None:
        for var in self.variables():
            var.value = fake_P
        self._status = "optimal"

    monkeypatch.setattr(cp.Problem, "solve", lie)
    region = PoleRegion(decay=0.5)
    cert = certify(A, region)
    assert cert.solver_status == "optimal"
    if region.contains(np.linalg.eigvals(A)):
        assert cert.status == "not-certified"
        assert "verification failed" in cert.message
    else:  # poles outside: infeasible by the eigenvalues, whatever the solver claims
        assert cert.status == "infeasible"
        assert "'optimal'" in cert.message


def test_inaccurate_optimum_is_not_a_proof(monkeypatch: pytest.MonkeyPatch) -> None:
    original: Any = cp.Problem.solve

    def inaccurate(self: cp.Problem, *args: object, **kwargs: object) -> object:
        out = original(self, *args, **kwargs)
        self._status = "optimal_inaccurate"
        return out

    monkeypatch.setattr(cp.Problem, "solve", inaccurate)
    cert = certify(np.diag([-1.0, -2.0]), PoleRegion(decay=0.5))
    assert cert.status == "not-certified"
    assert cert.solver_status == "optimal_inaccurate"


# ----------------------------------------------------------------- affine closed loop
@pytest.mark.parametrize("back_emf", [True, False])
@pytest.mark.parametrize("convention", CONVENTIONS)
@settings(max_examples=25)
@given(
    p=physical_parameters(),
    v=st.floats(0.5, 60.0),
    kf=st.floats(0.5, 1.5),
    kr=st.floats(0.5, 1.5),
    d=st.floats(0.0, 10.0),
)
def test_affine_decomposition_is_exact(
    convention: str, back_emf: bool, p: Parameters, v: float, kf: float, kr: float, d: float
) -> None:
    aff = emulation_closed_loop_affine(p, back_emf_compensation=back_emf, convention=convention)
    A = aff.evaluate(v, kf * p.C_F, kr * p.C_R, d)[0]
    true = p.replace(C_F=kf * p.C_F, C_R=kr * p.C_R)
    K = emulation_gain(p, v, d, back_emf_compensation=back_emf, convention=convention)
    A_hand, B_hand, _, _ = reference_matrices("sbw", v, true, convention)
    expected = A_hand - B_hand[:, [0]] @ K[None, :]
    m = linearize("sbw", v, true, convention=convention)
    via_casadi = m.A - m.B[:, [0]] @ K[None, :]
    for ref in (expected, via_casadi):
        err = float(np.abs(A - ref).max()) / float(np.abs(ref).max())
        assert err <= AFFINE_RTOL, err


def test_coefficient_function_is_named_and_shaped() -> None:
    fn = closed_loop_coefficient_function("iso", back_emf_compensation=True)
    assert fn.name() == "emulation_closed_loop_coefficients"
    assert fn.name_out() == ["A0", "M"]
    aff = emulation_closed_loop_affine(REF)
    assert aff.M.shape == (len(COMBINATIONS), 4, 4)
    assert aff.names == COMBINATIONS
    # The last state is the hand-wheel angle: φ' = φ̇ does not depend on anything.
    np.testing.assert_array_equal(aff.A0[3], [0.0, 0.0, 1.0, 0.0])
    assert np.all(aff.M[:, 3, :] == 0.0)


@settings(max_examples=40)
@given(
    v1=st.floats(1.0, 30.0),
    width=st.floats(0.01, 20.0),
    dcf=st.floats(0.0, 0.5),
    dcr=st.floats(0.0, 0.5),
    d1=st.floats(0.0, 5.0),
    dd=st.floats(0.0, 3.0),
    t=st.tuples(*(st.floats(0.0, 1.0) for _ in range(4))),
)
def test_vertices_contain_every_combination_of_the_box(
    v1: float,
    width: float,
    dcf: float,
    dcr: float,
    d1: float,
    dd: float,
    t: tuple[float, float, float, float],
) -> None:
    v2 = v1 + width
    cf = (REF.C_F * (1 - dcf), REF.C_F * (1 + dcf))
    cr = (REF.C_R * (1 - dcr), REF.C_R * (1 + dcr))
    db = (d1, d1 + dd)
    V = combination_vertices((v1, v2), cf, cr, db)
    # A point of the box (speed, C_F, C_R, d) and its combination vector.
    v = v1 + t[0] * width
    z = lmi.AffineClosedLoop.combinations(
        v, cf[0] + t[1] * (cf[1] - cf[0]), cr[0] + t[2] * (cr[1] - cr[0]), db[0] + t[3] * dd
    )[0]
    # Convex-hull membership by a feasibility LP in the weights λ ≥ 0, Σλ = 1, Vᵀλ = z,
    # with each coordinate scaled by its largest vertex magnitude.
    scale = np.maximum(np.abs(V).max(axis=0), 1e-300)
    A_eq = np.vstack([(V / scale).T, np.ones(V.shape[0])])
    b_eq = np.concatenate([z / scale, [1.0]])
    res = linprog(np.zeros(V.shape[0]), A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    assert res.status == 0, res.message


def test_vertex_counts() -> None:
    box = ((4e5 * 0.9, 4e5 * 1.1), (2.5e5 * 0.9, 2.5e5 * 1.1))
    assert combination_vertices((5.0, 20.0), *box, (2.0, 2.0)).shape == (12, 8)
    assert combination_vertices((5.0, 20.0), *box, (1.0, 2.0)).shape == (24, 8)
    point = ((4e5, 4e5), (2.5e5, 2.5e5))
    assert combination_vertices((5.0, 20.0), *point, (2.0, 2.0)).shape == (3, 8)


# ----------------------------------------------------------------- robust certificates
def verify_by_sampling(
    cert: lmi.RobustCertificate,
    params: Parameters,
    damping_at: Callable[[FloatArray], FloatArray],
    n_speeds: int = 40,
    n_stiff: int = 5,
) -> None:
    """Every sampled closed loop of every certified piece: poles in the region and the
    piece's P certifies it (the LMIs are affine in A, so the common P covers the box)."""
    region = cert.region
    ref = characteristic(region)
    for piece in cert.intervals:
        if not piece.certified:
            continue
        lo, hi = piece.speed_interval
        speeds = np.linspace(lo, hi, n_speeds)
        T, Pt = piece.scaling, piece.P_scaled
        assert Pt is not None and piece.P is not None
        np.testing.assert_array_equal(piece.P, (Pt * T[:, None]) * T[None, :])
        for C_F in np.linspace(*cert.cf_bounds, n_stiff):
            for C_R in np.linspace(*cert.cr_bounds, n_stiff):
                loops = direct_closed_loops(params, speeds, C_F, C_R, damping_at(speeds))
                poles = np.linalg.eigvals(loops)
                assert region.contains(poles), (lo, hi, C_F, C_R, region.margin(poles))
                for A in loops:
                    At = (A / T[:, None]) * T[None, :]
                    for part, (L, M) in ref.items():
                        top = float(np.linalg.eigvalsh(kron_lmi(At, Pt, L, M))[-1])
                        assert top < 0.0, (part, lo, hi, C_F, C_R, top)


def test_reference_machine_fixed_damping_is_certified() -> None:
    """d = 2 N m s/rad, 5–20 m/s, ±10 % stiffness, decay 0.1 1/s (the issue's example)."""
    region = PoleRegion(decay=0.1)
    cert = certify_robust(REF, (5.0, 20.0), damping=2.0, region=region)
    assert cert.status == "certified", [p.message for p in cert.failed()]
    assert cert.intervals[0].speed_interval[0] == 5.0
    assert cert.intervals[-1].speed_interval[1] == 20.0
    assert all(p.n_vertices == 12 for p in cert.intervals)
    verify_by_sampling(cert, REF, lambda v: np.full(v.shape, 2.0))
    json.dumps(cert.as_dict(), allow_nan=False)


def test_reference_machine_schedule_is_certified() -> None:
    knots, values = [4.0, 12.0, 22.0], [1.0, 2.0, 3.0]
    region = PoleRegion(decay=0.1, damping=0.1)
    cert = certify_robust(REF, (5.0, 20.0), schedule=(knots, values), region=region)
    assert cert.status == "certified", [p.message for p in cert.failed()]
    for piece in cert.intervals:
        lo, hi = piece.speed_interval
        d_lo, d_hi = piece.damping_bounds
        sampled = np.interp(np.linspace(lo, hi, 50), knots, values)
        assert d_lo <= sampled.min() and sampled.max() <= d_hi
    verify_by_sampling(cert, REF, lambda v: np.interp(v, knots, values), n_speeds=20, n_stiff=3)


def test_pieces_tile_the_interval_and_partial_results_are_sound() -> None:
    """Decay 0.4 fails near 20 m/s (the true abscissa is about −0.35 there)."""
    region = PoleRegion(decay=0.4)
    cert = certify_robust(REF, (10.0, 20.0), damping=2.0, region=region, min_width=1.25)
    assert cert.status != "certified"
    edges = [p.speed_interval for p in cert.intervals]
    assert edges[0][0] == 10.0 and edges[-1][1] == 20.0
    assert all(a[1] == b[0] for a, b in itertools.pairwise(edges))
    assert any(p.certified for p in cert.intervals)  # low speeds have decay up to ~1.4
    last = cert.intervals[-1]
    assert not last.certified and last.sample_margin < 0.0
    # Direct check that the design really violates the region at 20 m/s.
    loops = direct_closed_loops(
        REF, np.array([20.0]), REF.C_F * 0.9, REF.C_R * 0.9, np.array([2.0])
    )
    assert not region.contains(np.linalg.eigvals(loops))
    verify_by_sampling(cert, REF, lambda v: np.full(v.shape, 2.0), n_speeds=10, n_stiff=3)


@settings(max_examples=12)
@given(
    p=physical_parameters(),
    v1=st.floats(2.0, 20.0),
    width=st.floats(1.0, 10.0),
    d=st.floats(0.2, 5.0),
    fraction=st.floats(0.0, 0.9),
    zeta=st.one_of(st.just(0.0), st.floats(0.05, 0.3)),
)
def test_robust_certificates_of_random_machines_survive_dense_sampling(
    p: Parameters, v1: float, width: float, d: float, fraction: float, zeta: float
) -> None:
    """Whatever is certified for a random machine holds on a dense sample of its box."""
    v2 = v1 + width
    # A decay requirement below the sampled best, so that some pieces can certify.
    loops = emulation_closed_loop_affine(p).evaluate(np.linspace(v1, v2, 20), p.C_F, p.C_R, d)
    abscissa = float(np.linalg.eigvals(loops).real.max())
    region = PoleRegion(decay=max(0.0, -fraction * abscissa), damping=zeta)
    cert = certify_robust(
        p, (v1, v2), damping=d, region=region, cf_mismatch=0.05, cr_mismatch=0.05,
        min_width=width / 4.0,
    )  # fmt: skip
    assert cert.n_solves <= 7  # at most two levels of bisection below the whole interval
    verify_by_sampling(cert, p, lambda v: np.full(v.shape, d), n_speeds=12, n_stiff=3)


def test_infeasible_interval_is_reported_infeasible() -> None:
    """Decay 1 1/s over 15–20 m/s: every closed loop of the box violates it."""
    region = PoleRegion(decay=1.0)
    cert = certify_robust(REF, (15.0, 20.0), damping=2.0, region=region, min_width=2.5)
    assert not any(p.certified for p in cert.intervals)
    assert all(p.sample_margin < 0.0 for p in cert.intervals)
    assert all(p.status in ("infeasible", "not-certified") for p in cert.intervals)
    assert cert.status in ("infeasible", "not-certified")
    assert cert.failed() == cert.intervals
    assert cert.merged()[0][:2] == (15.0, 20.0)


# ----------------------------------------------------------------- error paths
@pytest.mark.parametrize(
    "A",
    [np.zeros((2, 3)), np.zeros((0, 0)), np.array([[np.nan]]), np.array([[1j]]), "x", [1.0]],
)
def test_certify_rejects_bad_matrices(A: object) -> None:
    with pytest.raises(ParameterError, match="A_cl"):
        certify(A, PoleRegion())  # type: ignore[arg-type]


def test_certify_rejects_bad_region() -> None:
    with pytest.raises(ParameterError, match="region"):
        certify(np.eye(2), "decay=1")  # type: ignore[arg-type]


def test_lmi_matrices_reject_mismatched_p() -> None:
    with pytest.raises(ParameterError, match="shape"):
        region_lmi_matrices(np.eye(2), np.eye(3), PoleRegion())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"speed_interval": (20.0, 5.0)}, "v1 < v2"),
        ({"speed_interval": (5.0, 5.0)}, "v1 < v2"),
        ({"speed_interval": (-1.0, 5.0)}, "speed_interval"),
        ({"speed_interval": (5.0,)}, "speed_interval"),
        ({"cf_mismatch": 1.0}, "cf_mismatch"),
        ({"cr_mismatch": -0.1}, "cr_mismatch"),
        ({"cf_mismatch": True}, "cf_mismatch"),
        ({"damping": -1.0}, "damping"),
        ({"damping": None}, "exactly one"),
        ({"schedule": ([5.0, 20.0], [1.0, 2.0])}, "exactly one"),
        ({"damping": None, "schedule": ([6.0, 20.0], [1.0, 2.0])}, "outside the schedule"),
        ({"damping": None, "schedule": ([5.0, 4.0, 20.0], [1.0, 1.0, 2.0])}, "increasing"),
        ({"damping": None, "schedule": ([5.0, 20.0], [1.0])}, "same number"),
        ({"damping": None, "schedule": ([5.0, 20.0], [1.0, -2.0])}, "damping\\[1\\]"),
        ({"min_width": 0.0}, "min_width"),
        ({"min_width": math.nan}, "min_width"),
        ({"min_width": 1e-3}, "min_width"),
        ({"region": "decay=0.1"}, "region"),
        ({"convention": "sae"}, "convention"),
    ],
)
def test_certify_robust_rejects_bad_input(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {
        "speed_interval": (5.0, 20.0),
        "damping": 2.0,
        "region": PoleRegion(decay=0.1),
    }
    args.update(kwargs)
    interval = args.pop("speed_interval")
    with pytest.raises(ParameterError, match=match):
        certify_robust(REF, interval, **args)  # type: ignore[arg-type]


def test_certify_robust_rejects_bad_params() -> None:
    with pytest.raises(ParameterError, match="Parameters"):
        certify_robust(None, (5.0, 20.0), damping=2.0, region=PoleRegion())  # type: ignore[arg-type]


def test_vertices_and_combinations_reject_bad_input() -> None:
    with pytest.raises(ParameterError, match="increasing"):
        combination_vertices((20.0, 5.0), (1.0, 2.0), (1.0, 2.0), (0.0, 1.0))
    with pytest.raises(ParameterError, match="cf_bounds"):
        combination_vertices((5.0, 20.0), (2.0, 1.0), (1.0, 2.0), (0.0, 1.0))
    with pytest.raises(ParameterError, match="damping_bounds"):
        combination_vertices((5.0, 20.0), (1.0, 2.0), (1.0, 2.0), (-1.0, 1.0))
    aff = emulation_closed_loop_affine(REF)
    with pytest.raises(ParameterError, match="combination"):
        aff.matrices(np.zeros((2, 7)))
    with pytest.raises(ParameterError, match="speed"):
        aff.evaluate(0.0, REF.C_F, REF.C_R, 1.0)
