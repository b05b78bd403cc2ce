"""Pole-region certificates: theory, the solver-free certificate, batches and the SDP.

Independent references used here: the Chilali–Gahinet matrices are rebuilt with
``numpy.kron`` from the characteristic matrices ``(L, M)`` of each region part, whose
sign pattern is checked against the geometry of :class:`PoleRegion` point by point
(``tests/lmi_reference.py``); closed loops of the reference machine come from
``linearize_sweep`` with the LQR and optimal-damping designs; eigenvalues are
recomputed with ``numpy.linalg.eigvals``; the SDP (cvxpy + Clarabel) is the second
opinion for the solver-free certificate. (The balancing, shared with the damping design,
is compared with ``scipy.linalg.matrix_balance`` in ``tests/test_linalg.py``.)
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from typing import Any

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rwsteer.design import (
    DEFAULT_REGION,
    PoleRegion,
    _sdp,
    certificates,
    damping_schedule,
    emulation_gain,
    emulation_gains,
    lqr_design,
)
from rwsteer.design.certificates import (
    LMI_TOLERANCE,
    P_TOLERANCE,
    Certificate,
    CertificateBatch,
    certify,
    certify_batch,
    certify_common,
    region_lmi_matrices,
    region_lmi_residuals,
)
from rwsteer.design.robust import certify_robust
from rwsteer.models import ParameterError, Parameters, linearize, linearize_sweep

from .lmi_reference import characteristic, kron_lmi, real_block_matrix

FloatArray = NDArray[np.float64]
REF = Parameters.reference()
SPEEDS = np.arange(1.0, 40.0001, 0.5)
"""Reference speeds 1–40 m/s for the closed loops of the reference machine."""


# ----------------------------------------------------------------- independent checks
def assert_certificate_sound(A: FloatArray, cert: Certificate, region: PoleRegion) -> None:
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


MESSAGE_POLE = re.compile(
    r"pole (?P<re>\S+?)(?:(?P<im>[+-]\S+)j \(and its conjugate\))? is outside the region: "
    r"(?P<d>\S+) 1/s beyond the (?P<part>decay limit|stability limit|damping sector|frequency disk)"
)
PART_OF_LABEL = {
    "decay limit": "decay",
    "stability limit": "decay",
    "damping sector": "sector",
    "frequency disk": "disk",
}


def outside_distance(s: complex, part: str, region: PoleRegion) -> float:
    """Distance of ``s`` beyond one constraint set (> 0 outside), from the geometry."""
    if part == "decay":
        return s.real + region.decay
    if part == "disk":
        return abs(s) - region.frequency
    theta = math.acos(region.damping_ratio)
    gap = math.atan2(abs(s.imag), -s.real) - theta  # angle beyond the boundary ray
    return abs(s) * math.sin(gap) if gap < 0.5 * math.pi else abs(s)


def assert_infeasible_message_names_the_worst_pole(
    A: FloatArray, cert: Certificate, region: PoleRegion
) -> None:
    """The message names a pole of ``A``, a violated part and its distance beyond it."""
    found = MESSAGE_POLE.search(cert.message)
    assert found is not None, cert.message
    named = complex(float(found["re"]), abs(float(found["im"] or 0.0)))
    poles = np.linalg.eigvals(A)
    pole = complex(poles[int(np.argmin(np.abs(poles - named)))])
    # Six significant digits printed; LAPACK eigenvalues of a matrix with eigenvector
    # condition number <= 4 agree to ~1e-14 relative.
    assert abs(pole - named) <= 1e-5 * max(abs(pole), 1.0), (pole, cert.message)
    dist = outside_distance(
        complex(pole.real, abs(pole.imag)), PART_OF_LABEL[found["part"]], region
    )
    assert dist > 0.0
    # Three significant digits printed.
    assert float(found["d"]) == pytest.approx(dist, rel=5e-3), cert.message


# ----------------------------------------------------------------- strategies
@st.composite
def regions(draw: st.DrawFn) -> PoleRegion:
    decay = draw(st.floats(0.0, 2.0))
    damping_ratio = draw(st.one_of(st.just(0.0), st.floats(0.05, 0.9)))
    frequency = draw(st.one_of(st.just(math.inf), st.floats(2.0 * decay + 2.0, 100.0)))
    return PoleRegion(decay=decay, damping_ratio=damping_ratio, frequency=frequency)


def _inside_pole(draw: st.DrawFn, region: PoleRegion) -> complex:
    """A pole strictly inside the region by 5 % of the local scale."""
    theta_max = region.sector_angle if region.damping_ratio > 0 else 0.5 * math.pi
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
        region = PoleRegion(damping_ratio=draw(st.floats(0.1, 0.9)))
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
    assert cert.method in ("eigenvector", "lyapunov") and cert.solver_status == "none"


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
    assert_infeasible_message_names_the_worst_pole(A, cert, region)


def test_unstable_scalar_is_infeasible() -> None:
    cert = certify([[1.0]], PoleRegion())
    assert cert.status == "infeasible", cert.message
    # The SDP of the same matrix: Clarabel proves the Lyapunov LMI infeasible.
    sdp = certify_common([[[1.0]]], PoleRegion())
    assert sdp.status == "infeasible", sdp.message
    assert sdp.solver_status == "infeasible"


def test_boundary_pole_is_not_certified() -> None:
    """Re s = −σ is in the closed region, but the strict LMI cannot hold there."""
    region = PoleRegion(decay=1.0)
    A = np.diag([-1.0, -2.0])
    assert region.contains(np.linalg.eigvals(A))
    cert = certify(A, region)
    assert cert.status == "not-certified"
    assert cert.message.startswith("a pole lies on the region boundary (distance 0 1/s")
    assert certify_common(A[None], region).status == "not-certified"


def test_certificate_in_original_coordinates_for_a_badly_scaled_loop() -> None:
    """The reference emulation loop has entries from 1e-2 to 3e3: balancing is needed."""
    region = PoleRegion(decay=0.1, damping_ratio=0.2, frequency=40.0)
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
    first = _sdp.problem(3, 1, parts)
    assert first is _sdp.problem(3, 1, parts)
    assert first.problem.is_dpp()
    region = PoleRegion(decay=0.5, damping_ratio=0.5)
    good = np.diag([-1.0, -2.0, -3.0])[None]
    bad = np.diag([-1.0, -2.0, 0.2])[None]
    # Alternating data on the same compiled problem: each result follows its own data.
    assert certify_common(good, region).certified
    assert not certify_common(bad, region).certified
    assert certify_common(good, region).certified


# ----------------------------------------------------------------- solver failure paths
class FakePanic(BaseException):
    """Stands in for pyo3_runtime.PanicException (a BaseException)."""


def test_clarabel_panic_gives_not_certified(monkeypatch: pytest.MonkeyPatch) -> None:
    def panic(self: cp.Problem, *args: object, **kwargs: object) -> None:
        raise FakePanic("thread panicked at 'index out of bounds'")

    monkeypatch.setattr(cp.Problem, "solve", panic)
    cert = certify_common(np.diag([-1.0, -2.0])[None], PoleRegion(decay=0.5))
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
        raise cp.SolverError(
            "Solver 'CLARABEL' failed. Try another solver, or solve with verbose=True for "
            "more information."
        )

    monkeypatch.setattr(cp.Problem, "solve", fail)
    cert = certify_common(np.diag([-1.0, -2.0])[None], PoleRegion(decay=0.5))
    assert (cert.status, cert.solver_status) == ("not-certified", "solver_error")
    # what happened, without cvxpy's advice to its own callers
    assert "Solver 'CLARABEL' failed." in cert.message
    assert "verbose" not in cert.message
    # The solver-free certificate does not touch cvxpy.
    assert certify(np.diag([-1.0, -2.0]), PoleRegion(decay=0.5)).certified


def test_keyboard_interrupt_propagates(monkeypatch: pytest.MonkeyPatch) -> None:
    def interrupt(self: cp.Problem, *args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cp.Problem, "solve", interrupt)
    with pytest.raises(KeyboardInterrupt):
        certify_common(np.diag([-1.0, -2.0])[None], PoleRegion(decay=0.5))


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
    cert = certify_common(A[None], region)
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
    cert = certify_common(np.diag([-1.0, -2.0])[None], PoleRegion(decay=0.5))
    assert cert.status == "not-certified"
    assert cert.solver_status == "optimal_inaccurate"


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


# ----------------------------------------------------------------- solver-free certificates
@st.composite
def sized_inside_cases(draw: st.DrawFn) -> tuple[PoleRegion, list[complex], int]:
    """A region and ``n = 2..6`` poles strictly inside it (real poles and pairs)."""
    region = draw(regions())
    n = draw(st.integers(2, 6))
    pairs = draw(st.integers(0, n // 2))
    poles = [_inside_pole(draw, region) for _ in range(pairs)]
    poles = [z if z.imag > 0 else complex(z.real, 0.5 * abs(z.real)) for z in poles]
    poles = [
        z if region.margin([z]) > 0 else complex(z.real, 0.0) for z in poles
    ]  # a pair pushed out of a narrow sector falls back to a real pole
    reals = [complex(_inside_pole(draw, region).real, 0.0) for _ in range(n - 2 * pairs)]
    return region, poles + reals, draw(st.integers(0, 2**32 - 1))


def balanced_residuals(cert: Certificate, A: FloatArray) -> dict[str, float]:
    """``λ_max / scale`` of each part recomputed with numpy.kron in balanced coordinates."""
    T = cert.scaling
    At = (A / T[:, None]) * T[None, :]
    Pt = cert.P_scaled
    assert Pt is not None
    nA, nP = float(np.linalg.norm(At, 2)), float(np.linalg.norm(Pt, 2))
    region = cert.region
    scales = {
        "decay": 2.0 * (nA + region.decay) * nP,
        "sector": 2.0 * nA * nP,
        "disk": (region.frequency + nA) * nP,
    }
    return {
        part: float(np.linalg.eigvalsh(kron_lmi(At, Pt, L, M))[-1]) / scales[part]
        for part, (L, M) in characteristic(region).items()
    }


@settings(max_examples=80)
@given(case=sized_inside_cases())
def test_random_matrices_2_to_6_with_poles_inside_are_certified(
    case: tuple[PoleRegion, list[complex], int],
) -> None:
    region, poles, seed = case
    A = real_block_matrix(poles, np.random.default_rng(seed))
    assert 2 <= A.shape[0] <= 6
    assert region.margin(np.linalg.eigvals(A)) > 0.0  # construction check
    cert = certify(A, region)
    # Eigenvector condition number <= 4 and poles 5 % inside: the eigenvector P alone has a
    # margin of about 0.05 / 16 relative, far above LMI_TOLERANCE.
    assert cert.status == "certified", cert.message
    assert_certificate_sound(A, cert, region)
    assert cert.P_min_eig is not None and cert.P_scaled is not None
    ev = np.linalg.eigvalsh(cert.P_scaled)
    assert ev[0] > P_TOLERANCE * ev[-1]
    for part, rel in balanced_residuals(cert, A).items():
        # The module claims <= -1e-9; an independent evaluation differs by rounding of
        # order 1e-15 relative, so half the claim is a safe bound.
        assert rel <= -0.5 * LMI_TOLERANCE, (part, rel)
        # The same quantity, evaluated with numpy.kron instead of the module's blocks
        # (and ‖Ã‖₂ by SVD): equal up to rounding, ~1e-15 of the scale.
        assert rel == pytest.approx(cert.lmi_relative[part], rel=1e-6, abs=1e-13)


def part_slacks(poles: NDArray[np.complex128], region: PoleRegion) -> dict[str, float]:
    """Smallest slack of the poles to each active part [1/s], from the region's geometry."""
    x, y = poles.real, np.abs(poles.imag)
    out = {"decay": float((-x - region.decay).min())}
    if region.damping_ratio > 0:
        th = math.acos(region.damping_ratio)
        out["sector"] = float((-(x * math.sin(th) + y * math.cos(th))).min())
    if math.isfinite(region.frequency):
        out["disk"] = float((region.frequency - np.abs(poles)).min())
    return out


@settings(max_examples=60)
@given(case=inside_cases())
def test_eigenvector_p_has_the_margin_of_the_derivation(
    case: tuple[PoleRegion, list[complex], int],
) -> None:
    """``P = Re(V Vᴴ)`` from numpy's own eigenvectors: ``λ_max(M_D) ≤ −c s σ_min(V)²``.

    The congruence of the module docstring with ``c = 2, 2, 1`` (decay, sector, disk)
    and ``s`` the smallest slack; checked without any rwsteer code but the region.
    """
    region, poles, seed = case
    A = real_block_matrix(poles, np.random.default_rng(seed))
    lam, V = np.linalg.eig(A)
    P = (V @ V.conj().T).real
    # V Vᴴ is real up to rounding (conjugate eigenvectors of conjugate poles).
    assert np.abs((V @ V.conj().T).imag).max() <= 1e-13 * np.abs(P).max()
    P = 0.5 * (P + P.T)
    sigma_min2 = float(np.linalg.svd(V, compute_uv=False)[-1]) ** 2
    factor = {"decay": 2.0, "sector": 2.0, "disk": 1.0}
    slack = part_slacks(lam, region)
    omega = region.frequency if math.isfinite(region.frequency) else 0.0
    # Rounding of the products A P and of eigvalsh: a few eps of the terms' size.
    rounding = (
        1e-12 * (float(np.linalg.norm(A, 2)) + region.decay + omega) * float(np.linalg.norm(P, 2))
    )
    for part, (L, M) in characteristic(region).items():
        top = float(np.linalg.eigvalsh(kron_lmi(A, P, L, M))[-1])
        bound = -factor[part] * slack[part] * sigma_min2
        assert bound < 0.0
        assert top <= bound + rounding, (part, top, bound)


def test_eigenvector_candidate_when_the_lyapunov_p_misses_the_sector() -> None:
    """Two pairs deep in a narrow sector, ill-conditioned eigenvectors: the Lyapunov P
    (recomputed here with scipy in the certificate's balanced coordinates) violates the
    sector LMI, so the certificate falls back to ``Re(V Vᴴ)``."""
    region = PoleRegion(decay=1.0, damping_ratio=0.9)
    poles = [complex(-13.0, 4.0), complex(-14.0, 2.5)]
    A = real_block_matrix(poles, np.random.default_rng(5), gains=(0.2, 5.0))
    cert = certify(A, region)
    assert (cert.status, cert.method) == ("certified", "eigenvector"), cert.message
    assert_certificate_sound(A, cert, region)
    T = cert.scaling
    At = (A / T[:, None]) * T[None, :]
    P_lyap = sla.solve_continuous_lyapunov(At + region.decay * np.eye(4), -np.eye(4))
    L, M = characteristic(region)["sector"]
    assert float(np.linalg.eigvalsh(kron_lmi(At, P_lyap, L, M))[-1]) > 0.0


def sector_pair(r: float, zeta: float, offset: float = 0.0) -> complex:
    """The pole ``r e^{i(π − θ + δ)}`` with ``r sin δ = offset`` inside the sector edge."""
    theta = math.acos(zeta) - math.asin(offset / r)
    return complex(-r * math.cos(theta), r * math.sin(theta))


def rotated(D: FloatArray, seed: int) -> FloatArray:
    """``Q D Qᵀ`` with a random orthogonal ``Q`` (poles and normality kept)."""
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=D.shape))
    out: FloatArray = Q @ D @ Q.T
    return out


def block(s: complex) -> FloatArray:
    return np.array([[s.real, s.imag], [-s.imag, s.real]])


BOUNDARY_CASES = [
    # (region, poles, part label): one pole (pair) exactly on a boundary, others inside.
    (PoleRegion(damping_ratio=0.3), [sector_pair(2.0, 0.3)], "damping sector"),
    (PoleRegion(damping_ratio=0.7), [sector_pair(5.0, 0.7), complex(-3.0, 1.0)], "damping sector"),
    (
        PoleRegion(decay=0.5, damping_ratio=0.2),
        [sector_pair(9.0, 0.2), -1.0 + 0j],
        "damping sector",
    ),
    (PoleRegion(decay=1.0), [complex(-1.0, 3.0), -2.0 + 0j], "decay limit"),
    (PoleRegion(frequency=4.0), [complex(-4.0 * 0.6, 4.0 * 0.8)], "frequency disk"),
]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("region", "poles", "label"), BOUNDARY_CASES)
def test_pole_on_the_boundary_is_not_certified_and_says_so(
    region: PoleRegion, poles: list[complex], label: str, seed: int
) -> None:
    blocks = [block(z) if z.imag else np.array([[z.real]]) for z in poles]
    A = rotated(sla.block_diag(*blocks), seed)
    cert = certify(A, region)
    assert cert.status == "not-certified", cert.message
    assert cert.message.startswith("a pole lies on the region boundary (distance ")
    assert f"to the {label}" in cert.message
    assert cert.message.endswith("design for a slightly tighter region")
    assert "Solver" not in cert.message and "solver" not in cert.message
    found = re.search(r"\(distance (\S+) 1/s", cert.message)
    assert found is not None
    # On the boundary up to the rounding of cos/sin and of the rotation: ~1e-15 of |s|.
    assert abs(float(found[1])) <= 1e-12 * max(abs(z) for z in poles)
    # Never infeasible: the pole is not outside.
    assert not certify_common(A[None], region).certified


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.8])
def test_boundary_band_is_the_verification_tolerance(zeta: float) -> None:
    """A normal 2×2 pair at distance ``d`` inside the sector edge: certified iff d > tol.

    For ``[[x, y], [−y, x]]`` balancing changes nothing and ``‖A‖₂ = |s| = r``, so the
    band of the status rule is ``LMI_TOLERANCE · r``; the eigenvector P is ``I`` with
    relative margin exactly ``d / r``.
    """
    r = 3.0
    region = PoleRegion(damping_ratio=zeta)
    tol = LMI_TOLERANCE * r
    outside_band = certify(block(sector_pair(r, zeta, 10.0 * tol)), region)
    assert outside_band.status == "certified", outside_band.message
    in_band = certify(block(sector_pair(r, zeta, 0.5 * tol)), region)
    assert in_band.status == "not-certified"
    assert in_band.message.startswith("a pole lies on the region boundary")


def test_defective_matrix_certified_by_the_lyapunov_candidate() -> None:
    """A Jordan block has no eigenvector basis; the Lyapunov P still certifies the decay."""
    A = np.array([[-1.0, 1.0], [0.0, -1.0]])
    cert = certify(A, PoleRegion(decay=0.5))
    assert cert.status == "certified", cert.message
    assert cert.method == "lyapunov"
    assert_certificate_sound(A, cert, PoleRegion(decay=0.5))


def test_defective_matrix_without_a_direct_certificate_points_to_the_sdp() -> None:
    """A complex Jordan pair in a sector: neither candidate verifies, the SDP does."""
    lam = complex(-1.0, 2.0)
    J = sla.block_diag(block(lam), block(lam))
    J[:2, 2:] = 4.0 * np.eye(2)
    A = rotated(J, 3)
    region = PoleRegion(damping_ratio=0.3)
    assert region.margin(np.linalg.eigvals(A)) > 0.1  # well inside (construction check)
    cert = certify(A, region)
    assert cert.status == "not-certified"
    assert "neither candidate P verifies" in cert.message
    assert "certify_common" in cert.message
    sdp = certify_common(A[None], region)
    assert sdp.status == "certified", sdp.message
    assert_certificate_sound(A, sdp, region)


def test_large_matrices_use_the_scipy_lyapunov_solver() -> None:
    """n = 10 > 8: the Lyapunov equation is solved by scipy, not the batched system."""
    rng = np.random.default_rng(7)
    poles = [complex(-rng.uniform(1, 3), rng.uniform(0.1, 2.0)) for _ in range(5)]
    A = real_block_matrix(poles, rng)
    region = PoleRegion(decay=0.5)
    cert = certify(A, region)
    assert cert.status == "certified", cert.message
    assert cert.method == "lyapunov"
    assert_certificate_sound(A, cert, region)


@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 8), sigma=st.floats(0.0, 1.0))
def test_batched_lyapunov_equals_scipy(seed: int, n: int, sigma: float) -> None:
    rng = np.random.default_rng(seed)
    poles = [complex(-sigma - rng.uniform(0.2, 5.0), 0.0) for _ in range(n)]
    A = real_block_matrix(poles, rng)
    ours = certificates._lyapunov_batch(A[None], sigma)[0]
    ref = sla.solve_continuous_lyapunov(A + sigma * np.eye(n), -np.eye(n))
    # Both backward-stable solvers of a well-conditioned equation (poles 0.2 inside,
    # eigenvector condition number <= 4): agreement to ~1e-13 of ‖P‖; 1e-9 is safe.
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-9 * float(np.abs(ref).max()))


# ----------------------------------------------------------------- the reference machine
def lqr_loops(speeds: FloatArray) -> FloatArray:
    K, _, _ = lqr_design(REF, speeds)
    sweep = linearize_sweep("sbw", speeds, REF)
    out: FloatArray = sweep.A - sweep.B[:, :, [0]] @ K[:, None, :]
    return out


def emulation_loops(speeds: FloatArray, damping: FloatArray) -> FloatArray:
    sweep = linearize_sweep("sbw", speeds, REF)
    K = emulation_gains(REF, speeds, damping)
    out: FloatArray = sweep.A - sweep.B[:, :, [0]] @ K[:, None, :]
    return out


def jacobi_max_eig(M: FloatArray) -> float:
    """Largest eigenvalue of ``D^-1/2 M D^-1/2`` with ``D = |diag M|`` (a congruence)."""
    d = np.sqrt(np.abs(np.diag(M)))
    return float(np.linalg.eigvalsh(M / np.outer(d, d)).max())


@pytest.mark.parametrize("region", [DEFAULT_REGION, PoleRegion(decay=0.5, frequency=600.0)])
def test_reference_lqr_loops_are_certified(region: PoleRegion) -> None:
    A = lqr_loops(SPEEDS)
    batch = certify_batch(A, region)
    assert len(batch) == SPEEDS.size
    assert all(batch.certified), [
        m for m, c in zip(batch.message, batch.certified, strict=True) if not c
    ]
    for k, cert in enumerate(batch):
        P = cert.P
        assert P is not None
        np.testing.assert_array_equal(P, P.T)  # T P̃ T with power-of-two T, P̃ symmetric
        # Original coordinates, Jacobi-scaled (the states span 1e-2 .. 1e4): definite
        # and negative definite far above rounding (1e-9, the module's tolerances).
        dP = np.sqrt(np.diag(P))
        assert np.linalg.eigvalsh(P / np.outer(dP, dP)).min() > 1e-9
        for part, (L, M) in characteristic(region).items():
            assert jacobi_max_eig(kron_lmi(A[k], P, L, M)) < -1e-9, (SPEEDS[k], part)
        for part, rel in balanced_residuals(cert, A[k]).items():
            assert rel <= -0.5 * LMI_TOLERANCE, (SPEEDS[k], part, rel)


def test_reference_optimal_damping_loops_are_on_the_boundary() -> None:
    """``optimal-damping`` puts a pole within ~1e-9 of the region: never certified,
    never infeasible, and the message says it is the boundary (not a solver error)."""
    schedule = damping_schedule(REF, SPEEDS, DEFAULT_REGION)
    assert schedule.feasible.all()
    batch = certify_batch(emulation_loops(SPEEDS, schedule.damping), DEFAULT_REGION)
    for speed, status, message in zip(SPEEDS, batch.status, batch.message, strict=True):
        assert status == "not-certified", (speed, message)
        assert message.startswith("a pole lies on the region boundary"), (speed, message)
        assert "design for a slightly tighter region" in message
    # Designed for a tighter region, the same law certifies for the default one.
    tighter = damping_schedule(REF, SPEEDS, PoleRegion(decay=0.25, damping_ratio=0.25))
    batch = certify_batch(emulation_loops(SPEEDS, tighter.damping), DEFAULT_REGION)
    assert all(batch.certified), batch.message


def test_reference_emulation_without_damping_is_infeasible() -> None:
    speeds = np.array([10.0, 20.0, 30.0, 40.0])
    A = emulation_loops(speeds, np.zeros(speeds.size))
    assert (np.linalg.eigvals(A).real.max(axis=1) > 0).all()  # independently unstable
    batch = certify_batch(A, PoleRegion())
    assert batch.status == ("infeasible",) * 4
    for k, cert in enumerate(batch):
        assert "beyond the stability limit Re s = 0" in cert.message
        assert_infeasible_message_names_the_worst_pole(A[k], cert, PoleRegion())


# ----------------------------------------------------------------- agreement with the SDP
@settings(max_examples=20)
@given(case=inside_cases())
def test_sdp_and_direct_certificates_agree_inside(
    case: tuple[PoleRegion, list[complex], int],
) -> None:
    region, poles, seed = case
    A = real_block_matrix(poles, np.random.default_rng(seed))
    direct, sdp = certify(A, region), certify_common(A[None], region)
    assert sdp.method == "sdp"
    # Strictly inside by 5 % with cond(V) <= 4: both must certify (and each P is sound).
    assert (direct.status, sdp.status) == ("certified", "certified"), (
        direct.message,
        sdp.message,
    )
    assert_certificate_sound(A, sdp, region)


@settings(max_examples=10)
@given(case=outside_cases())
def test_sdp_and_direct_certificates_agree_outside(
    case: tuple[str, PoleRegion, list[complex], int],
) -> None:
    _, region, poles, seed = case
    A = real_block_matrix(poles, np.random.default_rng(seed))
    assert certify(A, region).status == "infeasible"
    assert certify_common(A[None], region).status == "infeasible"


@pytest.mark.parametrize("speed", [1.0, 10.0, 25.0, 40.0])
def test_sdp_and_direct_certificates_agree_on_the_reference_lqr(speed: float) -> None:
    A = lqr_loops(np.array([speed]))[0]
    assert certify(A, DEFAULT_REGION).certified
    assert certify_common(A[None], DEFAULT_REGION).certified


# ----------------------------------------------------------------- batches
def assert_same_certificate(a: Certificate, b: Certificate) -> None:
    """Every field but the wall time; arrays bit for bit (same LAPACK calls per matrix)."""
    assert (a.status, a.method, a.message, a.solver_status) == (
        b.status,
        b.method,
        b.message,
        b.solver_status,
    )
    for name in ("P", "P_scaled", "scaling", "poles"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert dict(a.lmi_max_eig) == dict(b.lmi_max_eig)
    assert dict(a.lmi_relative) == dict(b.lmi_relative)
    assert a.P_min_eig == b.P_min_eig
    assert a.pole_margin == b.pole_margin or (
        math.isnan(a.pole_margin) and math.isnan(b.pole_margin)
    )


def test_batch_equals_single_on_reference_loops() -> None:
    """LQR (certified), optimal damping (boundary) and d = 0 (infeasible) in one stack."""
    speeds = np.arange(2.0, 40.0, 3.0)
    schedule = damping_schedule(REF, speeds, DEFAULT_REGION)
    A = np.concatenate(
        [
            lqr_loops(speeds),
            emulation_loops(speeds, schedule.damping),
            emulation_loops(speeds, np.zeros(speeds.size)),
        ]
    )
    batch = certify_batch(A, DEFAULT_REGION)
    assert set(batch.status) == {"certified", "not-certified", "infeasible"}
    for k in range(A.shape[0]):
        assert_same_certificate(batch[k], certify(A[k], DEFAULT_REGION))


@settings(max_examples=25)
@given(
    region=regions(),
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 5),
    count=st.integers(16, 24),
)
def test_batch_equals_single_on_random_stacks(
    region: PoleRegion, seed: int, n: int, count: int
) -> None:
    """Random matrices (mixed statuses), with >= 16 of them the vectorised balancing runs."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(count, n, n)) * 10.0 ** rng.uniform(-2, 2, size=(count, n, n))
    A -= np.eye(n) * rng.uniform(0.0, 30.0, size=(count, 1, 1))  # many stable, some not
    batch = certify_batch(A, region)
    assert len(batch) == count
    for k in range(count):
        assert_same_certificate(batch[k], certify(A[k], region))
        if batch.status[k] == "certified":
            assert_certificate_sound(A[k], batch[k], region)
        if batch.status[k] == "infeasible":
            assert not region.contains(np.linalg.eigvals(A[k]))


def test_batch_result_is_an_immutable_sequence() -> None:
    A = np.stack([np.diag([-1.0, -2.0]), np.diag([-1.0, 0.5]), np.diag([-0.5, -2.0])])
    region = PoleRegion(decay=0.5)
    batch = certify_batch(A, region)
    assert isinstance(batch, CertificateBatch)
    assert batch.status == ("certified", "infeasible", "not-certified")
    np.testing.assert_array_equal(batch.certified, [True, False, False])
    assert [c.status for c in batch] == list(batch.status)
    assert batch[-1].status == "not-certified"
    assert [c.status for c in batch[1:]] == ["infeasible", "not-certified"]
    with pytest.raises(IndexError):
        batch[3]
    for arr in (batch.P, batch.P_scaled, batch.scaling, batch.poles, batch.pole_margin):
        assert not arr.flags.writeable
    assert batch[0].P is not None and not batch[0].P.flags.writeable
    for cert in batch:
        doc = cert.as_dict()
        json.dumps(doc, allow_nan=False)
        assert {"status", "solver_status", "message", "P", "method", "pole_margin"} <= set(doc)
    assert batch[0].solve_time == pytest.approx(batch.solve_time / 3)
    empty = certify_batch(np.zeros((0, 3, 3)), region)
    assert len(empty) == 0 and list(empty) == [] and empty.certified.shape == (0,)


# ----------------------------------------------------------------- import cost
def test_importing_the_package_and_certifying_does_not_import_cvxpy() -> None:
    code = (
        "import sys, numpy as np, rwsteer.design as d; "
        "c = d.certify(np.diag([-1.0, -2.0]), d.PoleRegion(decay=0.5)); "
        "d.certify_batch(np.stack([np.eye(2) * -1.0] * 20), d.PoleRegion()); "
        "print(c.status, 'cvxpy' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", code],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.split() == ["certified", "False"]
    assert "cvxpy" not in out.stderr  # the -X importtime listing of every import


@pytest.mark.parametrize(
    "A",
    [
        np.zeros((2, 3)),
        np.zeros((2, 2, 3)),
        np.zeros((2, 0, 0)),
        np.full((2, 2, 2), np.nan),
        np.ones((1, 1, 1)) * 1j,
        "x",
    ],
)
def test_certify_batch_rejects_bad_stacks(A: object) -> None:
    with pytest.raises(ParameterError, match="A_cl"):
        certify_batch(A, PoleRegion())  # type: ignore[arg-type]


def test_certify_common_rejects_bad_input() -> None:
    with pytest.raises(ParameterError, match="mats"):
        certify_common(np.zeros((0, 2, 2)), PoleRegion())
    with pytest.raises(ParameterError, match="mats"):
        certify_common(np.eye(2), PoleRegion())
    with pytest.raises(ParameterError, match="region"):
        certify_common(np.eye(2)[None], None)  # type: ignore[arg-type]


def test_batch_as_dicts_equals_the_items_as_dicts() -> None:
    """The batched JSON rows are exactly the per-item ``as_dict()`` (same floats)."""
    from rwsteer.design import certify_batch, lqr_design
    from rwsteer.models import Parameters, linearize_sweep

    p = Parameters.reference()
    v = np.array([1.0, 7.5, 20.0, 40.0])
    K = lqr_design(p, v)[0]
    sw = linearize_sweep("sbw", v, p)
    A = sw.A - sw.B[:, :, [0]] @ K[:, None, :]
    batch = certify_batch(np.concatenate([A, A[:1] + 5.0 * np.eye(4)]), DEFAULT_REGION)
    rows = batch.as_dicts()
    assert len(rows) == len(batch) == 5
    for k, row in enumerate(rows):
        expected = batch[k].as_dict()
        assert row == expected
        json.dumps(row, allow_nan=False)
