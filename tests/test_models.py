"""Linear models: CasADi Jacobians against hand derivations, sweeps, conventions, limits."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from rwsteer.models import (
    CONVENTIONS,
    SYSTEMS,
    LinearModel,
    ParameterError,
    Parameters,
    linearize,
    linearize_sweep,
    symbolic_system,
)

from .reference import NAMES, reference_matrices
from .strategies import physical_parameters, speeds

# A relative agreement of 1e-12 leaves three to four orders of magnitude over double
# rounding (~1e-16 per operation): CasADi and the hand derivation evaluate the same
# algebra in a different order, nothing more.
RTOL = 1e-12

# Systems whose matrices depend on the rear-steer sign convention, with the state sign
# flips T and input sign flips S that map the "paper" model onto the "iso" one
# (θ → −θ, i.e. φ → −φ; the motor current and voltage flip with φ, and so does τ_D).
FLIPS: dict[str, tuple[list[float], list[float]]] = {
    "rws-column": ([1, 1, -1, -1], [-1]),
    "sbw": ([1, 1, -1, -1], [-1, -1]),
    "sbw-full": ([1, 1, -1, -1, -1], [-1, -1]),
}
# Output sign flips that go with the state flips (outputs are states, a_y, i).
OUTPUT_SIGN = {"beta": 1.0, "r": 1.0, "theta_dot": -1.0, "theta": -1.0, "phi_dot": -1.0,
               "phi": -1.0, "i": -1.0, "a_y": 1.0}  # fmt: skip


def _assert_close(actual: NDArray[np.float64], desired: NDArray[np.float64], label: str) -> None:
    """Entry-wise agreement to RTOL, with an absolute floor RTOL * ||desired||.

    The floor is needed because entries that are exact zeros or results of cancellation
    (e.g. ``(b C_R − a C_F)/(m v²) − 1``) carry rounding of the size of their *terms*,
    which is bounded by eps times the matrix norm, not by eps times the entry.
    """
    scale = float(np.linalg.norm(desired))
    np.testing.assert_allclose(actual, desired, rtol=RTOL, atol=RTOL * scale, err_msg=label)


def _match_poles(
    reduced: NDArray[np.complex128], full: NDArray[np.complex128]
) -> tuple[NDArray[np.complex128], NDArray[np.complex128], NDArray[np.complex128]]:
    """Pair every pole of ``reduced`` with a distinct pole of ``full`` (min total distance).

    Returns the reduced poles, their partners and the unpaired full poles.
    """
    cost = np.abs(reduced[:, None] - full[None, :])
    rows, cols = linear_sum_assignment(cost)
    rest = np.setdiff1d(np.arange(full.size), cols)
    return reduced[rows], full[cols], full[rest]


# ----------------------------------------------------------------- (a) Jacobians
@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("system", SYSTEMS)
def test_names_match_reference(system: str, convention: str) -> None:
    sym = symbolic_system(system, convention)
    assert (sym.states, sym.inputs, sym.outputs) == NAMES[system]
    lm = linearize(system, 10.0, convention=convention)
    assert (lm.states, lm.inputs, lm.outputs) == NAMES[system]


@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("system", SYSTEMS)
@given(p=physical_parameters(), v=speeds())
def test_linearize_matches_hand_derivation(
    system: str, convention: str, p: Parameters, v: float
) -> None:
    lm = linearize(system, v, p, convention=convention)
    A, B, C, D = reference_matrices(system, v, p, convention)
    for label, got, want in (("A", lm.A, A), ("B", lm.B, B), ("C", lm.C, C), ("D", lm.D, D)):
        assert got.shape == want.shape, label
        _assert_close(got, want, f"{system}/{convention} {label} at v = {v}")


def test_reference_machine_free_rear_column_unstable() -> None:
    # The paper's Fig. 2e: the free rear-steered column has a real right-half-plane pole.
    # Checked on the hand-derived matrix so that it does not rest on the code under test.
    A, _, _, _ = reference_matrices("rws-column", 10.0, Parameters.reference())
    ev = np.linalg.eigvals(A)
    unstable = ev[ev.real > 0]
    assert unstable.size >= 1
    # A real pole: its imaginary part is rounding only (eigvals of a real matrix).
    assert np.min(np.abs(unstable.imag)) <= 1e-9 * np.max(np.abs(ev))
    np.testing.assert_allclose(
        np.sort_complex(linearize("rws-column", 10.0).poles()),
        np.sort_complex(ev),
        rtol=1e-9,  # eigenvalues of matrices that agree to 1e-12, well conditioned here
    )


# ----------------------------------------------------------------- (b) sweeps
@given(
    system=st.sampled_from(SYSTEMS),
    convention=st.sampled_from(CONVENTIONS),
    vs=st.lists(speeds(), min_size=1, max_size=5),
    p=physical_parameters(),
)
def test_sweep_equals_pointwise(
    system: str, convention: str, vs: list[float], p: Parameters
) -> None:
    sweep = linearize_sweep(system, vs, p, convention=convention)
    assert len(sweep) == len(vs)
    np.testing.assert_array_equal(sweep.speeds, np.asarray(vs))
    for k, v in enumerate(vs):
        lm = linearize(system, v, p, convention=convention)
        # The mapped CasADi function runs the same instructions per point: bitwise equal.
        for label in ("A", "B", "C", "D"):
            np.testing.assert_array_equal(getattr(sweep, label)[k], getattr(lm, label))
        assert sweep[k].parameters is p
        assert sweep[k].speed == v
    assert [m.states for m in sweep] == [sweep.states] * len(vs)


@given(
    system=st.sampled_from(SYSTEMS),
    data=st.data(),
)
def test_sweep_with_parameter_list(system: str, data: st.DataObject) -> None:
    n = data.draw(st.integers(min_value=1, max_value=4), label="n")
    vs = data.draw(st.lists(speeds(), min_size=n, max_size=n), label="speeds")
    plist = data.draw(st.lists(physical_parameters(), min_size=n, max_size=n), label="params")
    sweep = linearize_sweep(system, vs, plist)
    assert sweep.parameters == tuple(plist)
    for k in range(n):
        lm = linearize(system, vs[k], plist[k])
        for label in ("A", "B", "C", "D"):
            np.testing.assert_array_equal(getattr(sweep, label)[k], getattr(lm, label))
    # Spectral abscissa of the stack against numpy on each matrix (same LAPACK routine).
    want = np.array([np.linalg.eigvals(sweep.A[k]).real.max() for k in range(n)])
    np.testing.assert_array_equal(sweep.spectral_abscissa(), want)


def test_sweep_parameter_list_length_mismatch() -> None:
    p = Parameters.reference()
    with pytest.raises(ParameterError, match="2 parameter sets for 3 speeds"):
        linearize_sweep("bicycle", [1.0, 2.0, 3.0], [p, p])


def test_sweep_rejects_wrong_parameter_type_in_list() -> None:
    with pytest.raises(ParameterError, match="Parameters instance"):
        linearize_sweep("bicycle", [1.0, 2.0], [Parameters.reference(), {"m": 1.0}])  # type: ignore[list-item]


# ----------------------------------------------------------------- (c) python-control
@pytest.mark.parametrize("system", SYSTEMS)
@given(p=physical_parameters(), v=speeds())
def test_to_control_round_trip(system: str, p: Parameters, v: float) -> None:
    lm = linearize(system, v, p)
    sys = lm.to_control()
    assert isinstance(sys, control.StateSpace)
    for label in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(np.asarray(getattr(sys, label)), getattr(lm, label))
    assert list(sys.state_labels) == list(lm.states)
    assert list(sys.input_labels) == list(lm.inputs)
    assert list(sys.output_labels) == list(lm.outputs)
    ours = lm.poles()
    theirs = np.asarray(control.poles(sys), dtype=complex)
    # Both come from LAPACK's eigenvalue routine on the same matrix; pair them up and
    # allow for a different ordering and eps-level differences, relative to ||A||.
    r, t, rest = _match_poles(ours, theirs)
    assert rest.size == 0
    np.testing.assert_allclose(r, t, rtol=0, atol=1e-12 * max(float(np.linalg.norm(lm.A)), 1.0))
    # Least stable first, as documented.
    assert np.all(np.diff(ours.real) <= 0)


# ----------------------------------------------------------------- (d) front vs rear
@given(p=physical_parameters(), v=speeds())
def test_fixed_control_poles_do_not_depend_on_steered_axle(p: Parameters, v: float) -> None:
    bic = linearize("bicycle", v, p)
    fws = linearize("fws-column", v, p)
    for convention in CONVENTIONS:
        rws = linearize("rws-column", v, p, convention=convention)
        sbw = linearize("sbw", v, p, convention=convention)
        # With the steering held (θ fixed) the chassis block is the bicycle A whichever
        # axle steers; the same expressions are evaluated, so equality is exact.
        np.testing.assert_array_equal(fws.A[:2, :2], bic.A)
        np.testing.assert_array_equal(rws.A[:2, :2], bic.A)
        np.testing.assert_array_equal(sbw.A[:2, :2], bic.A)
    front = control.ss(bic.A, bic.B[:, [0]], bic.C, bic.D[:, [0]])
    rear = control.ss(bic.A, bic.B[:, [1]], bic.C, bic.D[:, [1]])
    np.testing.assert_array_equal(
        np.sort_complex(control.poles(front)), np.sort_complex(control.poles(rear))
    )


def _lateral_acceleration_zeros(lm: LinearModel, k: int) -> NDArray[np.complex128]:
    j = lm.outputs.index("a_y")
    sys = control.ss(lm.A, lm.B[:, [k]], lm.C[[j], :], lm.D[[j]][:, [k]])
    return np.asarray(control.zeros(sys), dtype=complex)


@given(p=physical_parameters(), v=speeds())
def test_rear_steering_has_rhp_zero_in_lateral_acceleration(p: Parameters, v: float) -> None:
    bic = linearize("bicycle", v, p)
    z_front = _lateral_acceleration_zeros(bic, bic.input_index("delta_F"))
    z_rear = _lateral_acceleration_zeros(bic, bic.input_index("delta_R"))
    # a_y/δ has direct feedthrough C/m, so two zeros. Hand derivation of the numerators
    # D det(sI − A) + C adj(sI − A) B:
    #   a_y/δ_F: (C_F/m) (s² + C_R b l/(I_z v) s + C_R l/I_z)  -> both zeros in the LHP,
    #   a_y/δ_R: (C_R/m) (s² + C_F a l/(I_z v) s − C_F l/I_z)  -> one real zero in the RHP,
    # at every speed and for under- and oversteer alike.
    assert z_front.size == 2
    assert z_rear.size == 2
    # Zeros come from a generalised eigenvalue problem; with widely spread zeros the
    # small one carries a relative error up to ~eps (big/small)², hence rtol 1e-7.
    wheelbase = p.a + p.b
    np.testing.assert_allclose(
        np.sum(z_front).real, -p.C_R * p.b * wheelbase / (p.I_z * v), rtol=1e-7
    )
    np.testing.assert_allclose(np.prod(z_front).real, p.C_R * wheelbase / p.I_z, rtol=1e-7)
    np.testing.assert_allclose(
        np.sum(z_rear).real, -p.C_F * p.a * wheelbase / (p.I_z * v), rtol=1e-7
    )
    np.testing.assert_allclose(np.prod(z_rear).real, -p.C_F * wheelbase / p.I_z, rtol=1e-7)
    scale = float(np.max(np.abs(z_rear)))
    assert np.all(z_front.real < 0)
    rhp = z_rear[z_rear.real > 0]
    assert rhp.size == 1
    assert abs(rhp[0].imag) <= 1e-9 * scale  # real zero (rounding only)


# ----------------------------------------------------------------- (f) conventions
@pytest.mark.parametrize("system", ["bicycle", "fws-column", "motor", "motor-reduced"])
@given(p=physical_parameters(), v=speeds())
def test_convention_irrelevant_without_rear_steered_wheel(
    system: str, p: Parameters, v: float
) -> None:
    iso = linearize(system, v, p, convention="iso")
    paper = linearize(system, v, p, convention="paper")
    for label in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(iso, label), getattr(paper, label))


@pytest.mark.parametrize("system", sorted(FLIPS))
@given(p=physical_parameters(), v=speeds())
def test_conventions_are_similar(system: str, p: Parameters, v: float) -> None:
    iso = linearize(system, v, p, convention="iso")
    paper = linearize(system, v, p, convention="paper")
    t, s = FLIPS[system]
    T, S = np.diag(np.asarray(t, float)), np.diag(np.asarray(s, float))
    Rout = np.diag([OUTPUT_SIGN[name] for name in iso.outputs])
    # T, S, R are ±1 diagonal (their own inverses): products only flip signs, so the
    # relation holds bit for bit.
    np.testing.assert_array_equal(iso.A, T @ paper.A @ np.linalg.inv(T))
    np.testing.assert_array_equal(iso.B, T @ paper.B @ np.linalg.inv(S))
    np.testing.assert_array_equal(iso.C, Rout @ paper.C @ np.linalg.inv(T))
    np.testing.assert_array_equal(iso.D, Rout @ paper.D @ np.linalg.inv(S))
    # The convention is not a no-op: the θ (φ) column of A changes sign.
    assert not np.array_equal(iso.A, paper.A)
    # Same poles. Eigenvalues of a nearly defective pair are sensitive like √eps, so the
    # tolerance is 1e-6 ||A|| (far below any physical pole difference).
    r, q, rest = _match_poles(iso.poles(), paper.poles())
    assert rest.size == 0
    np.testing.assert_allclose(r, q, rtol=0, atol=1e-6 * float(np.linalg.norm(iso.A)))


def test_iso_convention_turns_left_for_left_hand_wheel() -> None:
    # θ > 0 (left) held fixed: the rear-steered machine must start yawing left (ṙ > 0)
    # under "iso" and right under "paper". Sign from the hand derivation: ṙ = −s b C_R θ/(i_S I_z).
    for convention, sign in (("iso", 1.0), ("paper", -1.0)):
        lm = linearize("rws-column", 10.0, convention=convention)
        r_dot = lm.A[lm.index("r"), lm.index("theta")]
        assert math.copysign(1.0, r_dot) == sign


# ----------------------------------------------------------------- (g) L → 0
def _slow_separated(p: Parameters, reduced: str, v: float, ratio: float) -> Parameters:
    """``p`` with the inductance set so that (L/R) * max|slow pole| = ``ratio``."""
    slow = np.abs(linearize(reduced, v, p).poles()).max()
    L = ratio * p.R / float(slow)
    # fast slow poles and small ratios can ask for less than the admissible 1 uH
    assume(L >= 1e-6)
    return p.replace(L=L)


@pytest.mark.parametrize(("full", "reduced"), [("motor", "motor-reduced"), ("sbw-full", "sbw")])
@given(p=physical_parameters(), v=speeds(), ratio=st.floats(min_value=1e-4, max_value=0.1))
def test_reduced_model_keeps_slow_poles(
    full: str, reduced: str, p: Parameters, v: float, ratio: float
) -> None:
    p = _slow_separated(p, reduced, v, ratio)
    eps = p.L / p.R  # electrical time constant [s]
    red = linearize(reduced, v, p)
    ful = linearize(full, v, p)
    assert len(ful.states) == len(red.states) + 1
    r, f, fast = _match_poles(red.poles(), ful.poles())
    # Singular perturbation: with ε = L/R the winding equation ε di/dt = (u − K_B φ̇)/R − i
    # moves the slow mechanical pole s0 by ε s0 K_M K_B/(R J) / (1 + O(ε s0)), which is at
    # most ε |s0|² / (1 − 2 ε|s0|) <= 1.25 ε |s0|² for ε|s0| <= 0.1; 2 ε|s|² covers
    # it and the second-order term. Chassis poles are shared exactly (block-triangular
    # A); the 1e-6 ||A|| floor covers LAPACK's √eps sensitivity at near-double poles.
    floor = 1e-6 * float(np.linalg.norm(red.A))
    bound = 2.0 * eps * np.abs(r) ** 2 + floor
    assert np.all(np.abs(f - r) <= bound), (r, f, bound)
    # The leftover pole is the electrical one, near −R/L: (s + R/L)(s + K/J) + K_M K_B/(LJ)
    # = 0 puts it within |s0| + K/J <= 2 |s_slow| of −R/L, and |s_slow| <= 0.1 R/L.
    assert fast.size == 1
    assert abs(fast[0].imag) <= floor
    assert abs(fast[0].real + 1.0 / eps) <= 0.25 / eps


def test_reduced_motor_first_order_correction() -> None:
    # Reference motor: the first-order singular-perturbation correction of the slow pole
    # s ≈ s0 (1 + ε K_M K_B/(R J)) with s0 = −(K_M K_B/R + K)/J predicts the full
    # model's slow pole to O((ε s0)²) relative.
    p = Parameters.reference()
    J = p.J_H + p.J_S / p.i_H**2
    K = p.K_F + p.d_S / p.i_H**2
    mu = p.K_M * p.K_B / (p.R * J)
    s0 = -(mu + K / J)
    eps = p.L / p.R
    s1 = s0 + eps * s0 * mu
    slow = [z for z in linearize("motor", 10.0, p).poles() if 0 < abs(z) < 0.5 / eps]
    assert len(slow) == 1
    assert abs(slow[0] - s1) <= 3.0 * (eps * abs(s0)) ** 2 * abs(s0)
    assert abs(slow[0] - s0) > 3.0 * (eps * abs(s0)) ** 2 * abs(s0)  # the correction matters


# ----------------------------------------------------------------- (h) validation
@pytest.mark.parametrize("speed", [0.0, -1.0, -0.0, math.nan, math.inf, -math.inf])
def test_linearize_rejects_bad_speed(speed: float) -> None:
    with pytest.raises(ParameterError, match=r"speed .*allowed: finite, in \[0\.01, 100\]"):
        linearize("bicycle", speed)


@pytest.mark.parametrize("speed", ["10", None, True, [10.0]])
def test_linearize_rejects_non_numeric_speed(speed: object) -> None:
    with pytest.raises(ParameterError, match="speed"):
        linearize("bicycle", speed)  # type: ignore[arg-type]


@pytest.mark.parametrize("speeds_", [[], [1.0, 0.0], [1.0, math.nan], [math.inf], ["a"]])
def test_linearize_sweep_rejects_bad_speeds(speeds_: list[object]) -> None:
    with pytest.raises(ParameterError, match="speed"):
        linearize_sweep("bicycle", speeds_)  # type: ignore[arg-type]


@pytest.mark.parametrize("system", ["car", "", "Bicycle", None, 3])
def test_linearize_rejects_unknown_system(system: object) -> None:
    with pytest.raises(ParameterError, match=r"unknown; allowed: bicycle"):
        linearize(system, 10.0)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"unknown; allowed: bicycle"):
        linearize_sweep(system, [10.0])  # type: ignore[arg-type]


@pytest.mark.parametrize("convention", ["ISO", "sae", "", None])
def test_linearize_rejects_unknown_convention(convention: object) -> None:
    with pytest.raises(ParameterError, match=r"convention .* unknown; allowed: iso, paper"):
        linearize("rws-column", 10.0, convention=convention)  # type: ignore[arg-type]


@pytest.mark.parametrize("params", [{"m": 16000.0}, [1.0, 2.0], "forage-harvester", 3.0])
def test_linearize_rejects_wrong_params_type(params: object) -> None:
    with pytest.raises(ParameterError, match="Parameters instance"):
        linearize("bicycle", 10.0, params)  # type: ignore[arg-type]


def test_linear_model_is_read_only() -> None:
    lm = linearize("bicycle", 10.0)
    with pytest.raises(ValueError, match="read-only"):
        lm.A[0, 0] = 1.0
    with pytest.raises(ValueError, match="state 'x' is not in bicycle"):
        lm.index("x")
    with pytest.raises(ValueError, match="input 'u' is not in bicycle"):
        lm.input_index("u")
