"""Nonlinear single-track model: Jacobians, steady states, failure paths, validation.

Expected values come from the linear model (straight running), from a hand derivation of
the Jacobian with the analytic derivative of the magic formula (cornering), and from an
independent inversion of the steady-state equations with scipy's ``brentq``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.optimize import brentq

from rwsteer.models import GRAVITY, STATE_UNITS, LinearModel, ParameterError, Parameters, linearize
from rwsteer.models.nonlinear import (
    INPUTS,
    NAME,
    OUTPUTS,
    STATES,
    SteadyState,
    SteadyStateError,
    axle_loads,
    dynamics_function,
    friction_limit,
    linear_steady_state,
    linearization_function,
    linearize_nonlinear,
    magic_formula,
    nonlinear_bicycle_linearization,
    nonlinear_system,
    steady_state,
    steady_state_for_lateral_acceleration,
    steady_state_sweep,
    tyre_force,
)

from .strategies import physical_parameters, speeds

Vector = NDArray[np.float64]

# Jacobians at straight running reduce to exactly the linear model's algebra; CasADi
# evaluates it in a different order (and B = C_α/(C D) then B C D = C_α carries two
# roundings), so 1e-12 relative leaves three orders of magnitude over double rounding.
RTOL_EXACT = 1e-12

# Two evaluations of the same smooth expression in a different order (CasADi's
# Jacobian vs the hand-derived chain rule) at a cornering point: the terms are O(1)
# multiples of each other with up to ~1e4 between their magnitudes (cornering
# stiffness vs mass), so rounding stays far below 1e-9 relative to the largest entry.
RTOL_HAND = 1e-9


def _close(actual: Vector, expected: Vector, rtol: float) -> None:
    """Elementwise agreement to ``rtol`` of the largest entry (zeros must stay zero)."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


def _mf_parts(P: Parameters, axle: str) -> tuple[float, float]:
    """``(B, D)`` of the magic formula of an axle, from the definition ``B C D = C_α``."""
    FzF, FzR = P.m * GRAVITY * P.b / P.l, P.m * GRAVITY * P.a / P.l
    D = P.mu * (FzF if axle == "front" else FzR)
    Ca = P.C_F if axle == "front" else P.C_R
    return Ca / (P.C_mf * D), D


def _mf(P: Parameters, axle: str, alpha: float) -> float:
    """Magic formula written out here (independent of the module's implementation)."""
    B, D = _mf_parts(P, axle)
    x = B * alpha
    phi = x - P.E_mf * (x - math.atan(x))
    return D * math.sin(P.C_mf * math.atan(phi))


def _mf_slope(P: Parameters, axle: str, alpha: float) -> float:
    """Analytic ``dF/dα`` of the magic formula (chain rule by hand)."""
    B, D = _mf_parts(P, axle)
    C, E = P.C_mf, P.E_mf
    x = B * alpha
    phi = x - E * (x - math.atan(x))
    dphi = B * (1.0 - E + E / (1.0 + x * x))
    return D * math.cos(C * math.atan(phi)) * C / (1.0 + phi * phi) * dphi


def _mf_peak_slip(P: Parameters, axle: str) -> float | None:
    """Slip angle of the force peak, where ``C atan(φ) = π/2``, if below 90°."""
    B, _ = _mf_parts(P, axle)
    target = math.tan(0.5 * math.pi / P.C_mf)  # C > 1 in the strategy

    def g(a: float) -> float:
        x = B * a
        return x - P.E_mf * (x - math.atan(x)) - target

    if g(0.5 * math.pi) <= 0.0:
        return None
    return float(brentq(g, 0.0, 0.5 * math.pi, xtol=1e-15, rtol=1e-15))


def _hand_jacobian(
    P: Parameters, v: float, x: Vector, u: Vector
) -> tuple[Vector, Vector, Vector, Vector]:
    """Hand-derived ``A, B, C, D`` of the nonlinear model at any point ``(x, u)``.

    ``w_F = tan β + a r/v``, ``w_R = tan β − b r/v``, ``α_i = δ_i − atan(w_i)``,
    ``Y_i = F_i(α_i) cos δ_i``, ``a_y = (Y_F + Y_R)/m``, ``β̇ = cos²β (a_y/v − r)``,
    ``ṙ = (a Y_F − b Y_R)/I_z``.
    """
    beta, r = float(x[0]), float(x[1])
    dF, dR = float(u[0]), float(u[1])
    tb, sec2 = math.tan(beta), 1.0 / math.cos(beta) ** 2
    wF, wR = tb + P.a * r / v, tb - P.b * r / v
    aF, aR = dF - math.atan(wF), dR - math.atan(wR)
    # d alpha / d [beta, r, delta_F, delta_R]
    gF = np.array([-sec2 / (1 + wF**2), -(P.a / v) / (1 + wF**2), 1.0, 0.0])
    gR = np.array([-sec2 / (1 + wR**2), (P.b / v) / (1 + wR**2), 0.0, 1.0])
    FF, FR = _mf(P, "front", aF), _mf(P, "rear", aR)
    sF, sR = _mf_slope(P, "front", aF), _mf_slope(P, "rear", aR)
    YF = sF * math.cos(dF) * gF + np.array([0, 0, -FF * math.sin(dF), 0])
    YR = sR * math.cos(dR) * gR + np.array([0, 0, 0, -FR * math.sin(dR)])
    ay = (FF * math.cos(dF) + FR * math.cos(dR)) / P.m
    g_ay = (YF + YR) / P.m
    c2 = math.cos(beta) ** 2
    g_beta_dot = c2 * g_ay / v + np.array(
        [-2 * math.sin(beta) * math.cos(beta) * (ay / v - r), -c2, 0, 0]
    )
    g_r_dot = (P.a * YF - P.b * YR) / P.I_z
    J_f = np.vstack([g_beta_dot, g_r_dot])
    J_h = np.vstack([[1.0, 0, 0, 0], [0, 1.0, 0, 0], g_ay, gF, gR])
    return J_f[:, :2], J_f[:, 2:], J_h[:, :2], J_h[:, 2:]


# ------------------------------------------------------------------ straight running
@given(physical_parameters(), speeds(0.5, 60.0))
def test_jacobian_at_straight_running_equals_linear_model(P: Parameters, v: float) -> None:
    A, B, C, D = nonlinear_bicycle_linearization([0.0, 0.0], [0.0, 0.0], v, P)
    lin = linearize("bicycle", v, P)
    assert lin.outputs == OUTPUTS[:3]
    _close(A, lin.A, RTOL_EXACT)
    _close(B, lin.B, RTOL_EXACT)
    _close(C[:3], lin.C, RTOL_EXACT)
    _close(D[:3], lin.D, RTOL_EXACT)
    # Slip-angle outputs: α_F = δ_F − β − a r/v, α_R = δ_R − β + b r/v (linear model).
    _close(C[3:], np.array([[-1.0, -P.a / v], [-1.0, P.b / v]]), RTOL_EXACT)
    _close(D[3:], np.eye(2), RTOL_EXACT)


def test_dynamics_vanish_at_straight_running() -> None:
    P = Parameters.reference()
    xdot, y = dynamics_function()([0.0, 0.0], [0.0, 0.0], 11.0, P.as_vector())
    # Every term is an odd function of (x, u): exactly zero, no tolerance needed.
    assert np.all(np.asarray(xdot.full()) == 0.0)
    assert np.all(np.asarray(y.full()) == 0.0)


def test_named_functions_and_system() -> None:
    sys = nonlinear_system()
    assert (sys.name, sys.states, sys.inputs, sys.outputs) == (NAME, STATES, INPUTS, OUTPUTS)
    dyn, jac = dynamics_function(), linearization_function()
    assert dyn.name() == "nonlinear_bicycle_dynamics"
    assert [dyn.name_in(k) for k in range(4)] == ["x", "u", "v", "p"]
    assert [dyn.name_out(k) for k in range(2)] == ["xdot", "y"]
    assert jac.name() == "nonlinear_bicycle_linearization"
    assert [jac.name_in(k) for k in range(4)] == ["x0", "u0", "v", "p"]
    assert [jac.name_out(k) for k in range(4)] == ["A", "B", "C", "D"]
    # The model uses the chassis and tyre parameters only.
    assert set(sys.depends_on()) == {"m", "I_z", "a", "b", "C_F", "C_R", "mu", "C_mf", "E_mf"}


def test_output_units_are_known() -> None:
    # LinearModel looks every name up in STATE_UNITS; the slip angles must be there.
    assert STATE_UNITS["alpha_F"] == "rad"
    assert STATE_UNITS["alpha_R"] == "rad"
    lm = linearize_nonlinear(Parameters.reference(), 11.0, ([0.0, 0.0], [0.0, 0.0]))
    assert isinstance(lm, LinearModel)
    assert lm.name == "bicycle-nonlinear"
    assert lm.units["a_y"] == "m/s^2"
    assert lm.units["alpha_R"] == "rad"


# ------------------------------------------------------------------ tyre
@given(physical_parameters(), st.sampled_from(["front", "rear"]))
def test_magic_formula_slope_and_peak(P: Parameters, axle: str) -> None:
    B, D = _mf_parts(P, axle)
    Ca = P.C_F if axle == "front" else P.C_R
    # Slope at zero: a central difference with h = 1e-6/B has truncation error
    # ~ (B h)² ~ 1e-12 relative and rounding ~ 1e-16/1e-6 = 1e-10: allow 1e-8.
    h = 1e-6 / B
    slope0 = float((tyre_force(P, h, axle) - tyre_force(P, -h, axle)) / (2 * h))
    assert slope0 == pytest.approx(Ca, rel=1e-8)
    # The module agrees with the formula written out here (same algebra: 1e-13 relative).
    alphas = np.linspace(-0.6, 0.6, 13)
    expected = np.array([_mf(P, axle, a) for a in alphas])
    _close(tyre_force(P, alphas, axle), expected, 1e-13)
    # Peak D = μ F_z at C atan(φ) = π/2 (C > 1 here), odd symmetry; the peak is flat,
    # so the brentq slip error (~1e-15) leaves the force exact to rounding.
    peak = _mf_peak_slip(P, axle)
    if peak is not None:
        assert float(tyre_force(P, peak, axle)) == pytest.approx(D, rel=1e-12)
        assert float(tyre_force(P, -peak, axle)) == pytest.approx(-D, rel=1e-12)
    # Friction limit: μ g unless E = 1 caps the inner argument below tan(π/(2C)).
    if P.E_mf < 1.0 or P.C_mf * math.atan(0.5 * math.pi) >= 0.5 * math.pi:
        assert friction_limit(P) == pytest.approx(P.mu * GRAVITY, rel=1e-15)
    else:
        expected_limit = P.mu * GRAVITY * math.sin(P.C_mf * math.atan(0.5 * math.pi))
        assert friction_limit(P) == pytest.approx(expected_limit, rel=1e-15)
    assert axle_loads(P) == pytest.approx(
        (P.m * GRAVITY * P.b / P.l, P.m * GRAVITY * P.a / P.l), rel=1e-15
    )


def test_magic_formula_without_peak() -> None:
    # C < 1, E < 1: monotonic force approaching D sin(C π/2) as α → ∞.
    F = magic_formula(np.array([1e3, 1e6]), 1e5, 1e4, 1.0, 0.8, 0.0)
    assert F[1] == pytest.approx(1e4 * math.sin(0.8 * math.pi / 2), rel=1e-5)
    assert F[0] < F[1]
    P = Parameters.reference().replace(C_mf=0.8)
    assert friction_limit(P) == pytest.approx(GRAVITY * P.mu * math.sin(0.4 * math.pi))


# ------------------------------------------------------------------ small steering
@given(physical_parameters(), speeds(2.0, 40.0), st.sampled_from(["front", "rear"]))
def test_small_steering_steady_state_equals_linear_to_first_order(
    P: Parameters, v: float, axle: str
) -> None:
    # Keep away from the critical speed (det A ∝ l + K v² = 0), where the steady-state
    # gain, and every error constant, is unbounded.
    assume(abs(1.0 + P.understeer_gradient * v * v / P.l) > 0.2)
    key = "delta_F" if axle == "front" else "delta_R"
    unit = linear_steady_state(P, v, **{key: 1.0})
    BF, _ = _mf_parts(P, "front")
    BR, _ = _mf_parts(P, "rear")
    # Choose δ so that the largest normalised angle η (B α of each tyre, β, l r/v, δ)
    # is 1e-2 in the linear steady state.
    eta = 1e-2
    amp = max(
        BF * abs(unit.alpha_F), BR * abs(unit.alpha_R), abs(unit.beta), P.l * abs(unit.r) / v, 1.0
    )
    scale = np.array([1.0, P.l / v])  # β [rad] and l r / v [rad]
    errors = []
    for delta in (eta / amp, 0.5 * eta / amp):
        nl = steady_state(P, v, **{key: delta})
        lin = linear_steady_state(P, v, **{key: delta})
        dev = np.max(np.abs((nl.x - lin.x) * scale)) / np.max(np.abs(lin.x * scale))
        errors.append(float(dev))
        # Same sign and direction of the turn.
        assert np.sign(nl.r) == np.sign(lin.r)
    # Every nonlinearity is odd in (x, u), so the states agree to first order and the
    # relative deviation is O(η²): the magic formula's cubic term contributes
    # ((1 + E) + C²/2) η² ≤ 3.8 η² for the strategy's bands, the tan/atan/cos terms
    # below η² each; 10 η² bounds the sum with margin.
    assert errors[0] <= 10 * eta**2
    # Halving δ divides an O(η²) deviation by 4 (5 % allowance for the O(η⁴) rest,
    # plus the rootfinder's residual floor ~1e-13).
    assert errors[1] <= 0.25 * 1.05 * errors[0] + 1e-12


@given(physical_parameters(), speeds(2.0, 40.0))
def test_linear_steady_state_closed_form(P: Parameters, v: float) -> None:
    den = P.l + P.understeer_gradient * v * v
    assume(abs(den) > 0.05 * P.l)
    delta = 0.01
    # a_y / δ_F = v² / (l + K v²), and the opposite sign for δ_R (K in s²/m).
    front = linear_steady_state(P, v, delta_F=delta)
    rear = linear_steady_state(P, v, delta_R=delta)
    assert front.a_y == pytest.approx(v * v / den * delta, rel=1e-11)
    assert rear.a_y == pytest.approx(-v * v / den * delta, rel=1e-11)
    # Axle forces from the two balances: F_F = m a_y b / l, F_R = m a_y a / l.
    forces = (front.F_F, front.F_R)
    expected = (P.m * front.a_y * P.b / P.l, P.m * front.a_y * P.a / P.l)
    assert forces == pytest.approx(expected, rel=1e-9)  # same algebra, rounding only


# ------------------------------------------------------------------ cornering
@st.composite
def _cornering(draw: st.DrawFn) -> tuple[Parameters, float, str, float]:
    P = draw(physical_parameters())
    v = draw(speeds(3.0, 30.0))
    axle = draw(st.sampled_from(["front", "rear"]))
    share = draw(st.floats(0.05, 0.6))  # a_y as a share of the friction limit
    return P, v, axle, share


def _independent_steady_state(
    P: Parameters, v: float, axle: str, a_y: float
) -> tuple[float, float, float] | None:
    """``(β, r, δ)`` for a target ``a_y`` by hand: the steady-state balances give each
    axle's force, the unsteered axle's slip follows from inverting its tyre, then β,
    and the steered angle is the smallest root of its own force balance."""
    r = a_y / v
    F_F, F_R = P.m * a_y * P.b / P.l, P.m * a_y * P.a / P.l  # body-lateral components
    free, steered = ("rear", "front") if axle == "front" else ("front", "rear")
    F_free = F_R if free == "rear" else F_F
    peak = _mf_peak_slip(P, free) or 0.5 * math.pi
    if abs(F_free) >= abs(_mf(P, free, peak)):
        return None
    alpha_free = brentq(lambda a: _mf(P, free, a) - F_free, -peak, peak, xtol=1e-16, rtol=1e-15)
    # Unsteered axle: atan(w) = −α (δ = 0), with w = tan β ± lever r / v.
    lever = P.b if free == "rear" else -P.a
    tan_beta = math.tan(-alpha_free) + lever * r / v
    beta = math.atan(tan_beta)
    lever_s = -P.a if steered == "front" else P.b
    theta = math.atan(tan_beta - lever_s * r / v)  # δ − α of the steered axle
    F_s = F_F if steered == "front" else F_R
    peak_s = _mf_peak_slip(P, steered) or 0.5 * math.pi

    def g(delta: float) -> float:
        return _mf(P, steered, delta - theta) * math.cos(delta) - F_s

    # Scan from the kinematic angle towards the turn for the first sign change.
    sign = 1.0 if F_s > 0 else -1.0
    grid = theta + sign * np.linspace(0.0, peak_s, 2001)
    grid = grid[np.abs(grid) < 0.5 * math.pi - 1e-6]
    vals = np.array([g(d) for d in grid])
    change = np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
    if change.size == 0:
        return None
    k = int(change[0])
    delta = brentq(g, float(grid[k]), float(grid[k + 1]), xtol=1e-16, rtol=1e-15)
    return beta, r, float(delta)


@given(_cornering())
def test_steady_state_for_lateral_acceleration_matches_independent_inversion(
    case: tuple[Parameters, float, str, float],
) -> None:
    P, v, axle, share = case
    a_y = share * friction_limit(P)
    expected = _independent_steady_state(P, v, axle, a_y)
    assume(expected is not None)
    assert expected is not None
    # Sideslip within ±30°: beyond, the single-track model is not a vehicle model and
    # the inversion's smallest root need not be the one connected to straight running.
    assume(abs(expected[0]) < math.radians(30.0))
    try:
        ss = steady_state_for_lateral_acceleration(P, v, a_y, axle)
    except SteadyStateError:
        # The branch from straight running may fold before a_y (the a_y of steering
        # one axle peaks below μ g); then no root on the rising branch may exist either.
        assume(False)
        raise
    delta = ss.delta_F if axle == "front" else ss.delta_R
    other = ss.delta_R if axle == "front" else ss.delta_F
    assert other == 0.0
    # Both solve the same equations to ~1e-15: 1e-8 relative (1e-12 absolute for
    # near-zero β) leaves room for the conditioning of the inversions.
    assert ss.a_y == pytest.approx(a_y, rel=1e-10)
    assert ss.r == pytest.approx(expected[1], rel=1e-10)
    assert ss.beta == pytest.approx(expected[0], rel=1e-8, abs=1e-12)
    assert delta == pytest.approx(expected[2], rel=1e-8, abs=1e-12)
    assert ss.residual <= 1e-10
    # Round trip: steering that angle gives back the same steady state, if it lies on
    # the steering branch from straight running. Past a fold of that branch (an
    # oversteering machine needs less, then opposite, steering as a_y grows) the same
    # angle also has a second steady state; there det ∂f/∂x has changed sign.
    det_here = np.linalg.det(linearize_nonlinear(P, v, ss).A)
    det_straight = np.linalg.det(linearize("bicycle", v, P).A)
    if np.sign(det_here) == np.sign(det_straight):
        back = steady_state(P, v, **{("delta_F" if axle == "front" else "delta_R"): delta})
        assert back.a_y == pytest.approx(a_y, rel=1e-8)


@given(_cornering())
def test_cornering_jacobian_matches_magic_formula_slope(
    case: tuple[Parameters, float, str, float],
) -> None:
    P, v, axle, share = case
    try:
        ss = steady_state_for_lateral_acceleration(P, v, share * friction_limit(P), axle)
    except SteadyStateError:
        assume(False)
        raise
    lm = linearize_nonlinear(P, v, ss)
    A, B, C, D = _hand_jacobian(P, v, ss.x, ss.u)
    _close(lm.A, A, RTOL_HAND)
    _close(lm.B, B, RTOL_HAND)
    _close(lm.C, C, RTOL_HAND)
    _close(lm.D, D, RTOL_HAND)
    # The unsteered axle's column of ∂a_y/∂u is its local tyre slope over m (cos 0 = 1):
    # the effective cornering stiffness. It differs from the linear model's C/m in the
    # direction of the analytic slope of the magic formula.
    free, k = ("rear", 1) if axle == "front" else ("front", 0)
    alpha = ss.alpha_R if free == "rear" else ss.alpha_F
    slope = _mf_slope(P, free, alpha)
    Ca = P.C_R if free == "rear" else P.C_F
    lin = linearize("bicycle", v, P)
    assert lm.D[2, k] == pytest.approx(slope / P.m, rel=RTOL_HAND)
    if abs(slope - Ca) > 1e-6 * Ca:
        assert np.sign(lm.D[2, k] - lin.D[2, k]) == np.sign(slope - Ca)


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_reference_tyres_soften_when_cornering(axle: str) -> None:
    # E = 0, C = 1.3: the slope ratio is 1 − (1 + C²/2) (B α)² + ... < 1 for α ≠ 0.
    P = Parameters.reference()
    ss = steady_state_for_lateral_acceleration(P, 11.0, 0.4 * GRAVITY, axle)
    lm = linearize_nonlinear(P, 11.0, ss)
    lin = linearize("bicycle", 11.0, P)
    for ax, alpha, Ca in (("front", ss.alpha_F, P.C_F), ("rear", ss.alpha_R, P.C_R)):
        slope = _mf_slope(P, ax, alpha)
        assert 0.0 < slope < 0.95 * Ca  # at 0.4 g the slope has dropped by > 5 %
    # The unsteered axle's effective stiffness in ∂a_y/∂u is below the linear one.
    k = 1 if axle == "front" else 0
    assert 0.0 < lm.D[2, k] < lin.D[2, k]
    # Slower sideslip decay: |∂β̇/∂β| = (C_F' + C_R') / (m v) cos²β·(...) is smaller.
    assert abs(lm.A[0, 0]) < abs(lin.A[0, 0])


@given(physical_parameters(), speeds(3.0, 30.0), st.floats(0.001, 0.05))
def test_steady_state_is_odd_and_balanced(P: Parameters, v: float, delta: float) -> None:
    assume(abs(1.0 + P.understeer_gradient * v * v / P.l) > 0.2)
    try:
        left = steady_state(P, v, delta_F=delta)
    except SteadyStateError:
        assume(False)
        raise
    right = steady_state(P, v, delta_F=-delta)
    # Odd symmetry of the equations: mirror solutions to the rootfinder's precision.
    np.testing.assert_allclose(right.x, -left.x, rtol=1e-9, atol=1e-13)
    # Steady-state balances: a_y = v r, a F_F cos δ_F = b F_R (δ_R = 0).
    assert left.a_y == pytest.approx(v * left.r, rel=1e-9, abs=1e-12)
    lhs = P.a * left.F_F * math.cos(delta)
    assert lhs == pytest.approx(P.b * left.F_R, rel=1e-8, abs=1e-9 * P.m * GRAVITY * P.l)


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_stiff_tyres_give_the_exact_kinematic_turn(axle: str) -> None:
    # Tyres so stiff that they barely slip: the steady turn is the rolling (Ackermann)
    # turn about the pole on the unsteered axle's line, radius R = l / tan|δ| from that
    # axle, so a_y = v r = v² tan|δ| / l, and the body sideslip at the CG is
    # β = atan(b tan δ / l) (front steered) or −atan(a tan|δ| / l) (rear steered).
    # The stiffest admissible tyres on the lightest admissible machine: slip is
    # F/C ~ m a_y / C = 100 kg · 1.6 m/s² / 1e8 N/rad ~ 2e-6 rad, so 1e-4 relative is ample.
    P = Parameters.reference().replace(C_F=1e8, C_R=1e8, m=100.0, mu=5.0)
    v, delta = 3.0, math.radians(30.0)
    if axle == "front":
        ss = steady_state(P, v, delta_F=delta)
        beta = math.atan(P.b * math.tan(delta) / P.l)
    else:
        ss = steady_state(P, v, delta_R=-delta)
        beta = -math.atan(P.a * math.tan(delta) / P.l)
    assert ss.a_y == pytest.approx(v * v * math.tan(delta) / P.l, rel=1e-4)
    assert ss.beta == pytest.approx(beta, rel=1e-4)
    # The linear model's small-angle turn is 100 (tan δ / δ − 1) = 10 % short at 30°.
    lin = linear_steady_state(
        P,
        v,
        **{("delta_F" if axle == "front" else "delta_R"): (delta if axle == "front" else -delta)},
    )
    assert lin.a_y == pytest.approx(v * v * delta / P.l, rel=1e-4)


# ------------------------------------------------------------------ failure paths
def test_no_steady_state_beyond_saturation_raises() -> None:
    # Oversteering (K < 0): the rear axle saturates first and the branch folds back.
    P = Parameters.reference().replace(C_R=150e3)
    with pytest.raises(SteadyStateError, match="saturate") as info:
        steady_state(P, 11.0, delta_F=0.1)
    assert "delta_F = 0.1 rad" in str(info.value)
    assert isinstance(info.value, ParameterError)
    assert isinstance(info.value, ValueError)
    # Below the fold the steady state exists.
    assert steady_state(P, 11.0, delta_F=0.03).a_y > 0.0


def test_sweep_reports_the_end_of_the_branch() -> None:
    P = Parameters.reference().replace(C_R=150e3)
    deltas = np.linspace(0.005, 0.2, 40)
    states, end = steady_state_sweep(P, 11.0, deltas, "front")
    assert isinstance(end, SteadyStateError)
    assert 0 < len(states) < deltas.size
    # The sweep points agree with individual solves.
    one = steady_state(P, 11.0, delta_F=float(deltas[len(states) - 1]))
    assert states[-1].a_y == pytest.approx(one.a_y, rel=1e-9)
    full, none = steady_state_sweep(Parameters.reference(), 11.0, deltas, "front")
    assert none is None
    assert len(full) == deltas.size


@given(physical_parameters(), speeds(1.0, 40.0), st.floats(1.0, 3.0))
def test_lateral_acceleration_beyond_friction_limit_raises(
    P: Parameters, v: float, factor: float
) -> None:
    with pytest.raises(ParameterError, match="friction limit"):
        steady_state_for_lateral_acceleration(P, v, factor * friction_limit(P), "front")


def test_lateral_acceleration_fold_raises() -> None:
    # At 5 m/s the front-steered a_y peaks near 0.51 g (the wheel turns so far that
    # cos δ_F eats the force): no steady state reaches 0.7 g although μ g = 0.8 g.
    P = Parameters.reference()
    with pytest.raises(SteadyStateError, match="branch ends"):
        steady_state_for_lateral_acceleration(P, 5.0, 0.7 * GRAVITY, "front")


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"delta_F": math.pi / 2}, "delta_F"),
        ({"delta_R": -2.0}, "delta_R"),
        ({"delta_F": math.nan}, "delta_F"),
        ({"delta_R": "0.1"}, "delta_R"),
    ],
)
def test_steady_state_rejects_bad_angles(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        steady_state(Parameters.reference(), 11.0, **kwargs)  # type: ignore[arg-type]


def test_validation_errors() -> None:
    P = Parameters.reference()
    with pytest.raises(ParameterError, match="speed"):
        steady_state(P, 0.0, delta_F=0.01)
    with pytest.raises(ParameterError, match="Parameters"):
        steady_state({"m": 1.0}, 11.0)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="axle"):
        steady_state_for_lateral_acceleration(P, 11.0, 1.0, "middle")
    with pytest.raises(ParameterError, match="a_y"):
        steady_state_for_lateral_acceleration(P, 11.0, math.inf)
    with pytest.raises(ParameterError, match="x0"):
        nonlinear_bicycle_linearization([0.0], [0.0, 0.0], 11.0, P)
    with pytest.raises(ParameterError, match="u0"):
        nonlinear_bicycle_linearization([0.0, 0.0], [0.0, math.nan], 11.0, P)
    with pytest.raises(ParameterError, match="beta"):
        nonlinear_bicycle_linearization([2.0, 0.0], [0.0, 0.0], 11.0, P)
    with pytest.raises(ParameterError, match="monotonic"):
        steady_state_sweep(P, 11.0, [0.01, 0.0, 0.02])
    ss = steady_state(P, 11.0, delta_F=0.01)
    assert isinstance(ss, SteadyState)
    with pytest.raises(ParameterError, match="same speed"):
        linearize_nonlinear(P, 12.0, ss)
    with pytest.raises(ParameterError, match="operating_point"):
        linearize_nonlinear(P, 11.0, 3.0)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="axle"):
        tyre_force(P, 0.1, "centre")
