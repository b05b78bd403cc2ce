"""Stability utilities: spectral abscissa, onset speeds, stability bounds, pole helpers.

Expected values come from closed forms (triangular and rotation matrices, the
fixed-control critical speed of the single-track model, the determinant of the free
rear-steered column) or from the hand-derived matrices of :mod:`tests.reference`, never
from the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rwsteer.models import ParameterError, Parameters
from rwsteer.models.stability import (
    DEFAULT_ONSET_SPEEDS,
    OnsetResult,
    damping_ratio,
    is_real_pole,
    minimum_column_damping,
    onset_speed,
    parameter_stability_intervals,
    participation_factors,
    spectral_abscissa,
    track_poles,
)

from .reference import reference_matrices
from .strategies import oversteering_parameters, physical_parameters, understeering_parameters

REF = Parameters.reference()


def critical_speed(p: Parameters) -> float:
    """Closed form ``√(C_F C_R l² / (m (a C_F − b C_R)))`` [m/s] (oversteer only)."""
    l_wb = p.a + p.b
    return math.sqrt(p.C_F * p.C_R * l_wb**2 / (p.m * (p.a * p.C_F - p.b * p.C_R)))


def hand_abscissa(system: str, v: float, p: Parameters, convention: str = "iso") -> float:
    """Spectral abscissa from the hand-derived matrices (independent of CasADi)."""
    A = reference_matrices(system, v, p, convention)[0]
    return float(np.linalg.eigvals(A).real.max())


# ----------------------------------------------------------------- spectral abscissa
def test_spectral_abscissa_of_triangular_matrix_is_largest_diagonal() -> None:
    # The eigenvalues of a triangular matrix are its diagonal: exact up to rounding.
    A = np.array([[-3.0, 7.0, 1.0], [0.0, 0.5, -2.0], [0.0, 0.0, -1.0]])
    assert float(spectral_abscissa(A)) == pytest.approx(0.5, abs=1e-14)


def test_spectral_abscissa_stacked_rotation_matrices() -> None:
    # [[σ, ω], [−ω, σ]] has eigenvalues σ ± iω: the abscissa is σ, shape follows the stack.
    sigma = np.array([[-2.0, 0.3], [1e-3, -1e-6]])
    omega = np.array([[5.0, 1.0], [0.1, 40.0]])
    A = np.empty((2, 2, 2, 2))
    A[..., 0, 0] = A[..., 1, 1] = sigma
    A[..., 0, 1] = omega
    A[..., 1, 0] = -omega
    out = spectral_abscissa(A)
    assert out.shape == (2, 2)
    # 1e-12 absolute: eigenvalues of 2×2 matrices with entries <= 40 carry ~1e-14 error.
    np.testing.assert_allclose(out, sigma, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "bad",
    [
        np.ones(3),
        np.ones((2, 3)),
        np.ones((0, 0)),
        np.array([[1.0, np.nan], [0.0, 1.0]]),
        np.array([[1.0, np.inf], [0.0, 1.0]]),
        [["a", "b"], ["c", "d"]],
    ],
)
def test_spectral_abscissa_rejects_bad_matrices(bad: object) -> None:
    with pytest.raises(ValueError, match="A "):
        spectral_abscissa(bad)  # type: ignore[arg-type]


# ----------------------------------------------------------------- pole helpers
def test_damping_ratio_closed_forms() -> None:
    z = np.array([-1 + 1j, -2.0, 2.0, 3j, 0.0])
    zeta = damping_ratio(z)
    # 1e-15: a single division and a hypot.
    np.testing.assert_allclose(zeta[:4], [1 / math.sqrt(2), 1.0, -1.0, 0.0], atol=1e-15)
    assert math.isnan(zeta[4])


def test_is_real_pole_uses_relative_tolerance() -> None:
    z = np.array([[-1.0 + 0j, -2 + 1e-3j, -1e3 + 1e-6j]])
    # Row scale max |λ| = 1e3: the threshold is 1e-7 · 1e3 = 1e-4, so |Im| = 1e-6 counts as
    # real and |Im| = 1e-3 does not; with rtol = 1e-12 (threshold 1e-9) only the exact one.
    assert is_real_pole(z).tolist() == [[True, False, True]]
    assert is_real_pole(z, rtol=1e-12).tolist() == [[True, False, False]]
    with pytest.raises(ValueError, match="rtol"):
        is_real_pole(z, rtol=-1.0)


def test_participation_of_triangular_and_symmetric_matrices() -> None:
    # Triangular: right eigenvectors e1 and (c/(b−a), 1), left ones (1, −c/(b−a)) and e2,
    # so every mode belongs to one state only: identity participation.
    _, P = participation_factors([[-1.0, 5.0], [0.0, -2.0]])
    np.testing.assert_allclose(P, np.eye(2), atol=1e-12)  # 1e-12: rounding of a 2×2 inverse
    # Symmetric swap matrix: eigenvectors (1, ±1)/√2, each state takes half of each mode.
    _, P = participation_factors([[0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_allclose(P, np.full((2, 2), 0.5), atol=1e-12)


@given(st.integers(min_value=0, max_value=2**32 - 1))
def test_participation_columns_sum_to_one(seed: int) -> None:
    A = np.random.default_rng(seed).normal(size=(3, 4, 4))
    _, P = participation_factors(A)
    assert P.shape == (3, 4, 4)
    np.testing.assert_allclose(P.sum(axis=-2), 1.0, atol=1e-12)  # normalised by construction


def test_track_poles_recovers_scrambled_loci() -> None:
    # Two loci that approach each other but never meet, sampled finely, then shuffled.
    s = np.linspace(0.0, 1.0, 60)
    loci = np.stack([-1.0 + s + 1j * (1.0 + s), -1.0 + 2j - s * (1.0 + 0.5j), -3.0 - s], axis=1)
    rng = np.random.default_rng(1)
    scrambled = np.array([row[rng.permutation(3)] for row in loci])
    scrambled[0] = loci[0]
    np.testing.assert_array_equal(track_poles(scrambled), loci)
    with pytest.raises(ValueError, match="shape"):
        track_poles(np.zeros(4))


# ----------------------------------------------------------------- onset speed
def test_bicycle_onset_equals_closed_form_critical_speed() -> None:
    p = REF.replace(C_R=150e3)  # a C_F = 480e3 > b C_R = 315e3: oversteer
    v_crit = critical_speed(p)
    res = onset_speed("bicycle", p)
    assert res is not None
    # 1e-6 relative: Brent stops at 1e-6 m/s absolute, ≤ 1e-7 relative at ~16 m/s.
    assert res.speed == pytest.approx(v_crit, rel=1e-6)
    assert res.kind == "real"
    assert res.frequency == 0.0
    assert not res.at_range_start
    # The crossing pole sits at the origin: |λ| ≤ slope · xtol ≈ 0.03 · 1e-6.
    assert abs(res.pole) < 1e-6


@settings(max_examples=40)
@given(oversteering_parameters())
def test_bicycle_onset_is_critical_speed_for_random_oversteering_machines(p: Parameters) -> None:
    v_crit = critical_speed(p)
    if not 1.0 <= v_crit <= 55.0:  # inside the default search range with margin
        return
    res = onset_speed("bicycle", p)
    assert res is not None and res.kind == "real"
    # Absolute Brent tolerance 1e-6 m/s over v_crit >= 1 m/s: relative <= 1e-6.
    assert res.speed == pytest.approx(v_crit, rel=1e-6)


@settings(max_examples=30)
@given(understeering_parameters())
def test_understeering_bicycle_is_stable_on_the_whole_range(p: Parameters) -> None:
    # trace A < 0 and det A = C_F C_R l (l + K v²) / (m I_z v²) > 0 for K > 0.
    assert onset_speed("bicycle", p) is None


def test_fws_column_onset_against_hand_matrices() -> None:
    res = onset_speed("fws-column", REF)
    assert res is not None and not res.at_range_start
    v = res.speed
    # Independent matrices: stable on a grid below the onset, unstable just above it.
    below = np.arange(0.5, v - 1e-3, 0.05)
    assert all(hand_abscissa("fws-column", float(s), REF) < 0.0 for s in below)
    assert hand_abscissa("fws-column", v - 1e-5, REF) < 0.0
    assert hand_abscissa("fws-column", v + 1e-5, REF) > 0.0
    ev = np.linalg.eigvals(reference_matrices("fws-column", v, REF)[0])
    top = ev[np.argmax(ev.real)]
    assert res.kind == "oscillatory"
    # 1e-6 relative: the frequency changes by ~0.01 rad/s per m/s and v is good to 1e-6.
    assert res.frequency == pytest.approx(abs(top.imag), rel=1e-6)


def test_onset_at_range_start_for_rws_column() -> None:
    res = onset_speed("rws-column", REF, speeds=[2.0, 3.0, 4.0])
    assert res is not None
    assert res == OnsetResult(
        speed=2.0, frequency=0.0, kind="real", pole=res.pole, at_range_start=True
    )
    assert res.pole.real > 0.0


def test_onset_none_when_stable_on_range() -> None:
    # The reference fws-column is stable well below 20 m/s (hand-matrix check first).
    assert all(hand_abscissa("fws-column", s, REF) < 0 for s in (1.0, 10.0, 20.0))
    assert onset_speed("fws-column", REF, speeds=np.linspace(1.0, 20.0, 50)) is None


def test_default_grid() -> None:
    assert DEFAULT_ONSET_SPEEDS[0] == 0.5 and DEFAULT_ONSET_SPEEDS[-1] == 60.0
    assert np.all(np.diff(DEFAULT_ONSET_SPEEDS) > 0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"system": "tricycle"}, "system"),
        ({"convention": "sae"}, "convention"),
        ({"speeds": [5.0]}, "at least 2"),
        ({"speeds": [5.0, 4.0, 6.0]}, "strictly increasing"),
        ({"speeds": [-1.0, 2.0]}, "speed"),
        ({"speeds": [1.0, float("nan")]}, "speed"),
        ({"xtol": 0.0}, "xtol"),
        ({"xtol": float("inf")}, "xtol"),
        ({"params": {"m": 1.0}}, "Parameters"),
    ],
)
def test_onset_speed_errors(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"system": "fws-column", "params": REF}
    args.update(kwargs)
    system = args.pop("system")
    params = args.pop("params")
    with pytest.raises(ParameterError, match=match):
        onset_speed(system, params, **args)  # type: ignore[arg-type]


# ----------------------------------------------------------------- parameter intervals
def test_bicycle_stable_cr_interval_starts_at_closed_form() -> None:
    v = 15.0
    l_wb = REF.a + REF.b
    # v_crit(C_R) = v solved for C_R: C_R* = v² m a C_F / (C_F l² + v² m b).
    cr_star = v * v * REF.m * REF.a * REF.C_F / (REF.C_F * l_wb**2 + v * v * REF.m * REF.b)
    iv = parameter_stability_intervals("bicycle", REF, v, "C_R", (50e3, 400e3))
    assert len(iv) == 1
    # 1e-9 relative: Brent's rtol is 1e-10; eigenvalue rounding adds ~1e-14.
    assert iv[0][0] == pytest.approx(cr_star, rel=1e-9)
    assert iv[0][1] == 400e3


@pytest.mark.parametrize(
    ("name", "bounds", "kw", "match"),
    [
        ("C_X", (1.0, 2.0), {}, "unknown"),
        ("K_M", (0.01, 0.1), {}, "does not depend"),
        ("C_R", (2.0, 1.0), {}, "low < high"),
        ("C_R", (-1.0, 2e5), {}, "C_R"),
        ("C_R", (1e3, 2e5), {"n_grid": 1}, "n_grid"),
        ("C_R", (1e3, 2e5), {"spacing": "cubic"}, "spacing"),
        ("C_R", (1e3, 2e5), {"rtol": 0.0}, "rtol"),
    ],
)
def test_parameter_interval_errors(
    name: str, bounds: tuple[float, float], kw: dict[str, object], match: str
) -> None:
    with pytest.raises(ParameterError, match=match):
        parameter_stability_intervals("bicycle", REF, 15.0, name, bounds, **kw)  # type: ignore[arg-type]


# ----------------------------------------------------------------- minimum damping
@pytest.mark.parametrize("speed", [26.0, 30.0, 40.0])
def test_minimum_damping_just_below_fails_just_above_passes(speed: float) -> None:
    d = minimum_column_damping("fws-column", REF, speed, (0.0, 50.0))
    assert d is not None and d > 0.0
    # Relative step 1e-6 is 1e4 times the 1e-10 refinement tolerance, so the sides are
    # unambiguous; judged with the hand-derived matrices.
    assert hand_abscissa("fws-column", speed, REF.replace(d_S=d * (1 - 1e-6))) > 0.0
    assert hand_abscissa("fws-column", speed, REF.replace(d_S=d * (1 + 1e-6))) < 0.0


def test_minimum_damping_grows_with_speed() -> None:
    values = [minimum_column_damping("fws-column", REF, s, (0.0, 50.0)) for s in (26, 30, 35)]
    assert all(d is not None for d in values)
    assert values[0] < values[1] < values[2]  # type: ignore[operator]


def test_minimum_damping_is_lower_bound_when_already_stable() -> None:
    assert hand_abscissa("fws-column", 10.0, REF.replace(d_S=0.0)) < 0.0
    assert minimum_column_damping("fws-column", REF, 10.0, (0.0, 1.0)) == 0.0


@settings(max_examples=15)
@given(physical_parameters(), st.floats(min_value=1.0, max_value=40.0))
def test_no_damping_stabilises_the_free_rear_steered_column(p: Parameters, v: float) -> None:
    # det A = −a t C_F C_R / (i_S i_ST J_S I_z) < 0 does not depend on d_S: a real
    # right-half-plane pole remains for every damping.
    assert minimum_column_damping("rws-column", p, v, (0.0, 100.0), n_grid=41) is None


@pytest.mark.parametrize(
    ("system", "d_range", "match"),
    [
        ("bicycle", (0.0, 1.0), "does not depend on parameter d_S"),
        ("fws-column", (-1.0, 1.0), "d_range"),
        ("fws-column", (1.0, 1.0), "d_range"),
        ("fws-column", (0.0, float("nan")), "d_range"),
        ("fws-column", ("a", 1.0), "d_range"),
    ],
)
def test_minimum_damping_errors(system: str, d_range: tuple[float, float], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        minimum_column_damping(system, REF, 20.0, d_range)


def test_minimum_damping_rejects_bad_speed() -> None:
    with pytest.raises(ParameterError, match="speed"):
        minimum_column_damping("fws-column", REF, 0.0, (0.0, 1.0))
