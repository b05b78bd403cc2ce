"""Closed-form handling quantities against the linear models and against each other."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from rwsteer.models import GRAVITY, LinearModel, ParameterError, Parameters, linearize
from rwsteer.models.handling import (
    characteristic_speed,
    critical_speed,
    front_torque_gradient,
    lateral_acceleration_gain,
    understeer_gradient,
    yaw_rate_gain,
)

from .strategies import (
    oversteering_parameters,
    physical_parameters,
    speeds,
    understeering_parameters,
)


def _dc_gain(lm: LinearModel) -> NDArray[np.float64]:
    """Steady-state gain ``D − C A⁻¹ B`` (outputs × inputs) of a linear model."""
    gain: NDArray[np.float64] = lm.D - lm.C @ np.linalg.solve(lm.A, lm.B)
    return gain


def _cond_ok(lm: LinearModel) -> bool:
    # Keep the steady-state comparisons away from a (nearly) singular A, where the
    # gain is unbounded and its rounding error is cond(A) eps.
    return bool(np.linalg.cond(lm.A) < 1e8)


# ----------------------------------------------------------------- understeer gradient
def test_reference_machine_numbers() -> None:
    # Hand evaluation with the reference set m = 16 t, a = 1.2, b = 2.1, C_F = 400 kN/rad,
    # C_R = 250 kN/rad, t = 0.08 m, i_ST = 700:
    # K = 16e3 (2.1·250e3 − 1.2·400e3)/(3.3·400e3·250e3) = 16e3·45e3/3.3e11 = 2.1818e-3,
    # v_char = √(3.3/K) = 38.891 m/s, torque gradient 0.08·16e3·g·2.1/(3.3·700).
    p = Parameters.reference()
    K = 16e3 * (2.1 * 250e3 - 1.2 * 400e3) / (3.3 * 400e3 * 250e3)
    assert understeer_gradient(p) == pytest.approx(K, rel=1e-14)  # same few roundings
    assert characteristic_speed(p) == pytest.approx(math.sqrt(3.3 / K), rel=1e-14)
    assert characteristic_speed(p) == pytest.approx(38.891, abs=5e-4)  # printed digits
    tg = 0.08 * 16e3 * GRAVITY * 2.1 / (3.3 * 700.0)
    assert front_torque_gradient(p) == pytest.approx(tg, rel=1e-14)
    assert front_torque_gradient(p) == pytest.approx(11.411, abs=5e-4)  # printed digits
    with pytest.raises(ParameterError, match="oversteering machine"):
        critical_speed(p)


@given(p=physical_parameters(), v=speeds())
def test_understeer_gradient_from_steady_state_steer(p: Parameters, v: float) -> None:
    # Definition: in steady state δ_F − δ_R = l r/v + K a_y. Take r and a_y per unit
    # δ_F from the bicycle model's −C A⁻¹ B and solve for K.
    lm = linearize("bicycle", v, p)
    assume(_cond_ok(lm))
    G = _dc_gain(lm)
    r, a_y = G[lm.outputs.index("r"), 0], G[lm.outputs.index("a_y"), 0]
    wheelbase = p.a + p.b
    K = understeer_gradient(p)
    # Compare the balance itself: its two terms l/(l + K v²) and K v²/(l + K v²) may be
    # large and cancel (near v_crit), so the tolerance is cond(A) eps <= 1e-8 (with a
    # safety factor) times the larger term.
    terms = (wheelbase * r / v, K * a_y)
    np.testing.assert_allclose(
        sum(terms), 1.0, rtol=0, atol=1e-7 * max(1.0, *(abs(x) for x in terms))
    )
    # Steady state: β̇ = 0, so a_y = v r.
    np.testing.assert_allclose(a_y, v * r, rtol=1e-8)  # cond(A) <= 1e8 rounding


def test_understeer_gradient_sign() -> None:
    p = Parameters.reference()
    assert understeer_gradient(p) > 0  # b C_R = 525e3 > a C_F = 480e3
    q = p.replace(C_R=200e3)  # b C_R = 420e3 < 480e3
    assert understeer_gradient(q) < 0
    n = p.replace(C_R=1.2 * 400e3 / 2.1)  # neutral within rounding
    assert abs(understeer_gradient(n)) <= 1e-15 * p.m / p.C_R


# ----------------------------------------------------------------- gains vs models
@given(p=physical_parameters(), v=speeds())
def test_yaw_and_lateral_gains_match_models(p: Parameters, v: float) -> None:
    lm = linearize("bicycle", v, p)
    assume(_cond_ok(lm))
    G = _dc_gain(lm)
    ir, iay = lm.outputs.index("r"), lm.outputs.index("a_y")
    jF, jR = lm.input_index("delta_F"), lm.input_index("delta_R")
    # Rounding of −C A⁻¹ B is at most cond(A) eps ~ 1e-8 relative under _cond_ok.
    tol = 1e-7
    np.testing.assert_allclose(G[ir, jF], yaw_rate_gain(p, v, "front"), rtol=tol)
    np.testing.assert_allclose(G[ir, jR], yaw_rate_gain(p, v, "rear"), rtol=tol)
    np.testing.assert_allclose(G[iay, jF], lateral_acceleration_gain(p, v, "front"), rtol=tol)
    np.testing.assert_allclose(G[iay, jR], lateral_acceleration_gain(p, v, "rear"), rtol=tol)
    # Rear steering flips the sign, exactly (same formula, negated).
    assert yaw_rate_gain(p, v, "rear") == -yaw_rate_gain(p, v, "front")
    assert lateral_acceleration_gain(p, v, "front") == pytest.approx(
        v * yaw_rate_gain(p, v, "front"), rel=1e-15
    )


@given(p=physical_parameters(), v=speeds())
def test_rear_column_steady_yaw_gain(p: Parameters, v: float) -> None:
    # Mechanical rear column with the hand wheel held at θ: the chassis settles at
    # x = −A_cc⁻¹ A_cθ θ, and with δ_R = −θ/i_S ("iso") r/θ = −(r/δ_R)/i_S, positive
    # (a left hand wheel turns the machine left) below any critical speed.
    lm = linearize("rws-column", v, p)
    sub = lm.A[:2, :2]
    theta_col = lm.A[:2, lm.index("theta")]
    assume(np.linalg.cond(sub) < 1e8)
    r_per_theta = -np.linalg.solve(sub, theta_col)[1]
    expected = yaw_rate_gain(p, v, "rear") * (-1.0 / p.i_S)
    np.testing.assert_allclose(r_per_theta, expected, rtol=1e-7)  # cond <= 1e8 rounding


@given(p=physical_parameters(), v=speeds())
def test_front_torque_gradient_matches_column_model(p: Parameters, v: float) -> None:
    # fws-column, driver torque τ_D as input: the steady state has a_y/τ_D = g / gradient
    # whatever the speed (F_F = m a_y b/l is fixed by the yaw balance).
    lm = linearize("fws-column", v, p)
    assume(_cond_ok(lm))
    a_y_per_torque = _dc_gain(lm)[lm.outputs.index("a_y"), 0]
    np.testing.assert_allclose(
        GRAVITY / a_y_per_torque, front_torque_gradient(p), rtol=1e-7
    )  # cond(A) <= 1e8 rounding


# ----------------------------------------------------------------- characteristic speed
def _neg_model_yaw_gain(p: Parameters, v: float) -> float:
    lm = linearize("bicycle", v, p)
    return -float(_dc_gain(lm)[lm.outputs.index("r"), lm.input_index("delta_F")])


@given(p=understeering_parameters())
def test_yaw_gain_peaks_at_characteristic_speed(p: Parameters) -> None:
    v_char = characteristic_speed(p)
    # the search below needs the peak well inside the admissible speeds (0.01..100 m/s);
    # about 1 % of the drawn machines are nearly neutral with v_char beyond 67 m/s
    assume(v_char <= 100.0 / 1.5)
    wheelbase = p.a + p.b
    # Closed form: maximum r/δ_F = 1/(2 √(l K)) at v_char, half the kinematic v/l.
    assert yaw_rate_gain(p, v_char, "front") == pytest.approx(
        1.0 / (2.0 * math.sqrt(wheelbase * understeer_gradient(p))), rel=1e-12
    )
    assert yaw_rate_gain(p, v_char, "front") == pytest.approx(0.5 * v_char / wheelbase, rel=1e-12)
    # Numerical maximisation over v. The gain is flat at its peak (relative deficit
    # x²/2 at v = v_char (1 + x)), so a double-precision maximiser finds v only to about
    # √eps relative; bounded Brent with xatol 1e-9 v_char gives better than 1e-5.
    for fun in (
        lambda v: -yaw_rate_gain(p, v, "front"),
        lambda v: yaw_rate_gain(p, v, "rear"),  # |r/δ_R| peaks at the same speed
        lambda v: _neg_model_yaw_gain(p, v),  # the CasADi model's −C A⁻¹ B
    ):
        res = minimize_scalar(
            fun,
            bounds=(0.05 * v_char, min(20.0 * v_char, 100.0)),
            method="bounded",
            options={"xatol": 1e-9 * v_char, "maxiter": 500},
        )
        assert res.success
        assert res.x == pytest.approx(v_char, rel=1e-5)


# ----------------------------------------------------------------- critical speed
@given(p=oversteering_parameters())
def test_critical_speed_is_stability_boundary(p: Parameters) -> None:
    v_crit = critical_speed(p)
    assume(v_crit <= 99.0)  # the model is evaluated at admissible speeds (<= 100 m/s) only
    wheelbase = p.a + p.b
    closed = math.sqrt(p.C_F * p.C_R * wheelbase**2 / (p.m * (p.a * p.C_F - p.b * p.C_R)))
    assert v_crit == pytest.approx(closed, rel=1e-13)  # two forms of the same expression
    # det A = 0 at v_crit: compare with the size of the two products that cancel.
    A = linearize("bicycle", v_crit, p).A
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    scale = abs(A[0, 0] * A[1, 1]) + abs(A[0, 1] * A[1, 0])
    assert abs(det) <= 1e-12 * scale  # a few eps of the products and of v_crit
    # Spectral abscissa changes sign across v_crit. At v_crit (1 ± δ) the real pole
    # is about ∓2δ |det-scale / trace|, far above eigenvalue rounding for δ = 1e-6.
    delta = 1e-6
    below = np.linalg.eigvals(linearize("bicycle", v_crit * (1 - delta), p).A).real.max()
    above = np.linalg.eigvals(linearize("bicycle", v_crit * (1 + delta), p).A).real.max()
    assert below < 0.0 < above
    # The gain changes sign through the pole at v_crit.
    assert yaw_rate_gain(p, v_crit * (1 - delta), "front") > 0
    assert yaw_rate_gain(p, v_crit * (1 + delta), "front") < 0


@given(p=understeering_parameters(), v=speeds())
def test_understeering_bicycle_always_stable(p: Parameters, v: float) -> None:
    # tr A < 0 and det A = C_F C_R l (l + K v²)/(m I_z v²) > 0 for K > 0: stable at any v.
    ev = np.linalg.eigvals(linearize("bicycle", v, p).A)
    assert np.all(ev.real < 0)


def test_critical_speed_exactly_hit_raises() -> None:
    # a = 2, b = 1, C_F = C_R = 1e5, m = 9000: K = −9000/3e5 = −0.03 s²/m and
    # l + K v² = 3 − 0.03·100 = 0 at v = 10 m/s (exact in double precision here).
    p = Parameters.reference().replace(a=2.0, b=1.0, C_F=1e5, C_R=1e5, m=9000.0)
    assert critical_speed(p) == pytest.approx(10.0, rel=1e-15)
    with pytest.raises(ParameterError, match="critical speed"):
        yaw_rate_gain(p, 10.0, "front")
    with pytest.raises(ParameterError, match="critical speed"):
        lateral_acceleration_gain(p, 10.0, "rear")


# ----------------------------------------------------------------- validation
def test_characteristic_and_critical_speed_need_the_right_sign() -> None:
    p = Parameters.reference()
    over = p.replace(C_R=200e3)
    neutral = p.replace(a=1.5, b=1.5, C_F=300e3, C_R=300e3)
    assert understeer_gradient(neutral) == 0.0
    with pytest.raises(ParameterError, match=r"K = .* allowed: K > 0"):
        characteristic_speed(over)
    with pytest.raises(ParameterError, match=r"K = .* allowed: K > 0"):
        characteristic_speed(neutral)
    with pytest.raises(ParameterError, match=r"K = .* allowed: K < 0"):
        critical_speed(p)
    with pytest.raises(ParameterError, match=r"K = .* allowed: K < 0"):
        critical_speed(neutral)


@pytest.mark.parametrize("axle", ["Front", "both", "", None, 1])
def test_gains_reject_unknown_axle(axle: object) -> None:
    p = Parameters.reference()
    with pytest.raises(ParameterError, match=r"axle = .* allowed: front, rear"):
        yaw_rate_gain(p, 10.0, axle)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"axle = .* allowed: front, rear"):
        lateral_acceleration_gain(p, 10.0, axle)  # type: ignore[arg-type]


@pytest.mark.parametrize("v", [0.0, -5.0, math.nan, math.inf, "10", True])
def test_gains_reject_bad_speed(v: object) -> None:
    p = Parameters.reference()
    with pytest.raises(ParameterError, match="speed"):
        yaw_rate_gain(p, v, "front")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="speed"):
        lateral_acceleration_gain(p, v, "rear")  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [None, {"m": 1.0}, "forage-harvester"])
def test_functions_reject_wrong_parameter_type(bad: object) -> None:
    for fn in (understeer_gradient, characteristic_speed, critical_speed, front_torque_gradient):
        with pytest.raises(ParameterError, match="Parameters instance"):
            fn(bad)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="Parameters instance"):
        yaw_rate_gain(bad, 10.0, "front")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="Parameters instance"):
        lateral_acceleration_gain(bad, 10.0, "front")  # type: ignore[arg-type]
