"""The nonlinear closed-loop simulator against the linear models, its limits and energy.

* With linear tyres, every limit inside its linear range and a small input, the
  simulated machine (CVODES) equals the exact zero-order-hold response
  (``expm``) of the matching linear system: ``sbw`` (ideal actuator, quasi-static
  current), ``sbw-full`` (with the inductance), ``sbw-actuator`` (the rear servo) and the
  two columns. What is left is the finite-angle geometry of the nonlinear chassis
  (``atan``, ``cos δ``, ``cos² β``), relative ``O(angle²)``, below 1e-8 at the inputs
  used, and the integrator's tolerance.
* The C² saturation is the identity below its knee and its value, slope and curvature
  are continuous there (exact derivatives from CasADi, no differences).
* Limits: the drive's current limiter keeps ``|i| ≤ I_max`` under any voltage demand, the
  supply limit keeps ``|u| < U_max``, the servo's velocity loop keeps
  ``|δ̇_R| < rate_A``.
* Energy: the work of the motor, the driver and the frictions on the motor shaft equals
  the change of its kinetic energy.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from rwsteer.design import Method, design
from rwsteer.errors import SimulationError
from rwsteer.models import Parameters, linearize
from rwsteer.models.closed_loop import (
    SATURATION_KNEE,
    ClosedLoopModel,
    closed_loop_model,
    integrate,
    soft_saturation,
)
from rwsteer.models.parameters import ParameterError

from .strategies import physical_parameters

REF = Parameters.reference()


def _zoh(A: np.ndarray, b: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """States of ``x' = A x + b`` from rest on a uniform grid (exact for a constant input)."""
    n = A.shape[0]
    h = grid[1] - grid[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A * h
    M[:n, n] = b * h
    E = expm(M)
    x = np.zeros((grid.size, n))
    for k in range(grid.size - 1):
        x[k + 1] = E[:n, :n] @ x[k] + E[:n, n]
    return x


def _simulate_step(
    steering: str,
    params: Parameters,
    speed: float,
    K: np.ndarray,
    torque: float,
    grid: np.ndarray,
    **options: object,
) -> np.ndarray:
    model = closed_loop_model(steering, **options)  # type: ignore[arg-type]
    t = ca.SX.sym("t")
    ode = ca.substitute(model.f, model.w, ca.DM([torque]))
    par = ca.vertcat(model.v, model.p, model.K)
    values = np.concatenate([[speed], params.as_vector(), K])
    # absolute tolerance far below the signals (1e-4 N m gives states of ~1e-6)
    return integrate(model.x, ode, par, t, np.zeros(model.x.numel()), grid, values, atol=1e-16)


def _linear_closed_loop(
    system: str, params: Parameters, speed: float, K: np.ndarray
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    lm = linearize(system, speed, params)
    if "u" not in lm.inputs:
        return lm.A, lm.B[:, 0], lm.states
    Kp = np.zeros(lm.A.shape[0])
    Kp[:4] = K  # the gain acts on [beta, r, phi_dot, phi], the first four states
    A = lm.A - np.outer(lm.B[:, lm.inputs.index("u")], Kp)
    return A, lm.B[:, lm.inputs.index("tau_D")], lm.states


SBW: list[tuple[str, dict[str, object]]] = [
    # (linear system, model options)
    ("sbw", {"tyre": "linear", "actuator": "ideal", "inductance": False}),
    ("sbw-full", {"tyre": "linear", "actuator": "ideal", "inductance": True}),
    ("sbw-actuator", {"tyre": "linear", "actuator": "servo", "inductance": False}),
]
METHODS: tuple[Method, ...] = ("emulation", "lqr", "feel-emulation")
CASES: list[tuple[str, str, dict[str, object], Method | None]] = [
    *[
        (system, "sbw", opts, method)
        for system, opts in SBW
        for method in ("emulation", "lqr", "feel-emulation")
    ],
    ("fws-column", "fws-column", {"tyre": "linear"}, None),
    ("rws-column", "rws-column", {"tyre": "linear"}, None),
]


@pytest.mark.parametrize(("system", "steering", "options", "method"), CASES)
def test_small_signal_simulation_equals_the_linear_zoh_response(
    system: str, steering: str, options: dict[str, object], method: Method | None
) -> None:
    speed = 11.0
    K = np.zeros(4) if method is None else design(method, REF, [speed]).K[0]
    torque = 1e-4  # N m: every signal far inside its limit, angles below 1e-4 rad
    grid = np.linspace(0.0, 3.0, 301)
    sim = _simulate_step(steering, REF, speed, K, torque, grid, **options)
    model = closed_loop_model(steering, **options)  # type: ignore[arg-type]
    A, b, states = _linear_closed_loop(system, REF, speed, K)
    lin = _zoh(A, b * torque, grid)
    assert model.states == tuple(states)
    scale = np.max(np.abs(lin), axis=0)
    # 1e-6 of each state's range: the geometric nonlinearity is O(angle²) < 1e-8 here
    # and CVODES runs at rtol 1e-10, so this bound has a margin and still catches any
    # wrong coefficient (a wrong entry changes the response at the 1e-3 level).
    np.testing.assert_allclose(sim / scale, lin / scale, rtol=0, atol=1e-6)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p=physical_parameters(), v=st.floats(2.0, 30.0), d=st.floats(0.0, 5.0))
def test_random_machines_match_the_linear_servo_model(p: Parameters, v: float, d: float) -> None:
    # Random machine, emulation gain with a random damping, the rear servo in the loop:
    # the nonlinear model with linear tyres against sbw-actuator over 1.5 s (whether the
    # loop is stable or not; a short horizon keeps the signals small).
    K = design("emulation", p, [v], damping=d).K[0]
    grid = np.linspace(0.0, 1.5, 151)
    options = {"tyre": "linear", "actuator": "servo", "inductance": False}
    torque = 1e-4
    sim = _simulate_step("sbw", p, v, K, torque, grid, **options)
    A, b, _ = _linear_closed_loop("sbw-actuator", p, v, K)
    lin = _zoh(A, b * torque, grid)
    scale = np.maximum(np.max(np.abs(lin), axis=0), 1e-300)
    # As above; the random machines include fast motors (|eig| up to ~1e4 1/s), for
    # which CVODES's local errors accumulate to ~1e-8 of the range.
    np.testing.assert_allclose(sim / scale, lin / scale, rtol=0, atol=1e-5)


# ----------------------------------------------------------------- the saturation
@pytest.mark.parametrize("limit", [0.3, 12.0, 2.8])
def test_soft_saturation_is_the_identity_below_the_knee(limit: float) -> None:
    x = np.linspace(-SATURATION_KNEE * limit, SATURATION_KNEE * limit, 1001)
    np.testing.assert_array_equal(soft_saturation(x, limit), x)  # exactly, not approximately
    big = np.array([1.0, 10.0, 1e6]) * limit
    out = soft_saturation(np.concatenate([big, -big]), limit)
    assert np.all(np.abs(out) <= limit)  # tanh rounds to 1 far out: the limit, never beyond
    # strictly increasing where tanh has not yet rounded to 1
    assert np.all(np.diff(soft_saturation(np.linspace(-1.5 * limit, 1.5 * limit, 2001), limit)) > 0)


def test_soft_saturation_is_twice_continuously_differentiable_at_the_knee() -> None:
    x = ca.SX.sym("x")
    L = 2.0
    y = soft_saturation(x, L)
    dy = ca.jacobian(y, x)
    ddy = ca.jacobian(dy, x)
    f = ca.Function("sat", [x], [y, dy, ddy])
    edge = SATURATION_KNEE * L
    below = [float(v) for v in f(edge * (1 - 1e-12))]
    above = [float(v) for v in f(edge * (1 + 1e-12))]
    # At 1e-12 relative from the knee: value and slope agree to that order; the
    # curvature just above is -2 (x - edge)/w² ~ 1e-11, so all within 1e-9 absolute.
    np.testing.assert_allclose(below, above, rtol=0, atol=1e-9)
    assert below[1] == 1.0 and below[2] == 0.0
    # numpy and CasADi give the same numbers (the same formula)
    xs = np.array([-5.0, -1.95, 0.3, 1.9, 1.96, 7.0])
    np.testing.assert_allclose(
        [float(f(v)[0]) for v in xs], soft_saturation(xs, L), rtol=1e-15, atol=0
    )


# ----------------------------------------------------------------- limits and energy
def _torque_signals(
    K: np.ndarray, torque: float, grid: np.ndarray, params: Parameters
) -> tuple[ClosedLoopModel, np.ndarray, dict[str, np.ndarray]]:
    model = closed_loop_model("sbw", tyre="magic", actuator="servo", inductance=True)
    t = ca.SX.sym("t")
    ode = ca.substitute(model.f, model.w, ca.DM([torque]))
    par = ca.vertcat(model.v, model.p, model.K)
    values = np.concatenate([[11.0], params.as_vector(), K])
    X = integrate(model.x, ode, par, t, np.zeros(model.x.numel()), grid, values)
    h = ca.Function("h", [model.x, par], [ca.substitute(model.h, model.w, ca.DM([torque]))])
    Y = np.array([np.asarray(h(x, values)).ravel() for x in X])
    return model, X, {n: Y[:, k] for k, n in enumerate(model.outputs)}


def test_current_voltage_and_rate_limits_hold() -> None:
    # A stiff virtual spring (400 V per rad of motor angle) against a driver torque the
    # current limit cannot hold (15 N m > K_M i_H I_max = 11 N m): the hand wheel turns
    # away, the current demand saturates, the servo's rate demand too; over 0.4 s the
    # back-EMF stays below the supply (K_B phi_dot < U_max - R I_max).
    K = np.array([0.0, 0.0, 0.0, 400.0])
    grid = np.linspace(0.0, 0.4, 4001)
    p = REF.replace(I_max=40.0)
    _, _, y = _torque_signals(K, 15.0, grid, p)
    assert np.max(y["sat_current"]) > 1.0 and np.max(y["sat_voltage"]) < SATURATION_KNEE
    # L di/dt = R (i* - i) with |i*| <= I_max and i(0) = 0: |i| stays below I_max
    assert np.max(np.abs(y["i"])) <= p.I_max * (1 + 1e-9)
    assert np.max(np.abs(y["u"])) < p.U_max
    # the velocity loop approaches the limited demand: |rate| stays below rate_A
    assert np.max(np.abs(y["delta_R_dot"])) < p.rate_A
    assert np.max(y["sat_rate"]) > 1.0  # the rate limit did act


def test_motor_shaft_energy_balance() -> None:
    # J φ̈ = K_M i − K φ̇ + τ_D / i_H, multiplied by φ̇ and integrated: the work of the
    # motor, the driver and the friction equals ½ J φ̇² at the end (from rest).
    K = design("emulation", REF, [11.0]).K[0]
    grid = np.linspace(0.0, 4.0, 40001)
    torque = 3.0
    model, X, y = _torque_signals(K, torque, grid, REF)
    phi_dot = X[:, model.states.index("phi_dot")]
    J = REF.J_H + REF.J_S / REF.i_H**2
    Kv = REF.K_F + REF.d_S / REF.i_H**2
    power = (REF.K_M * y["i"] + torque / REF.i_H - Kv * phi_dot) * phi_dot
    from scipy.integrate import cumulative_trapezoid

    work = cumulative_trapezoid(power, grid, initial=0.0)
    kinetic = 0.5 * J * phi_dot**2
    gross = cumulative_trapezoid(np.abs(power), grid, initial=0.0)[-1]
    # The trapezoidal rule on 1e-4 s steps resolves the fastest mode (the winding,
    # 2.6 ms) to (h/τ)²/12 ~ 1e-4 of its share of the power: allow 1e-5 of the gross
    # work; a wrong inertia or friction in the model breaks the balance by percents.
    np.testing.assert_allclose(work, kinetic, rtol=0, atol=1e-5 * gross)
    assert np.max(kinetic) > 1e-3 * gross  # the balance is not trivially small


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"steering": "sbw-full"}, "steering = 'sbw-full' is unknown; allowed: fws-column"),
        ({"steering": "sbw", "tyre": "brush"}, "tyre = 'brush' is unknown; allowed: magic"),
        ({"steering": "sbw", "actuator": "fast"}, "actuator = 'fast' is unknown"),
        ({"steering": "sbw", "hand": "knee"}, "hand = 'knee' is unknown; allowed: torque"),
        ({"steering": "sbw", "inductance": 1}, "inductance = 1 is not allowed"),
        ({"steering": "sbw", "convention": "ISO"}, "convention 'ISO' is unknown"),
    ],
)
def test_bad_model_options_are_refused(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ParameterError) as exc:
        closed_loop_model(**kwargs)  # type: ignore[arg-type]
    assert message in str(exc.value)


def test_a_diverging_loop_is_a_simulation_error() -> None:
    x = ca.SX.sym("x")
    t = ca.SX.sym("t")
    p = ca.SX.sym("p")
    # x' = x², x(0) = 1 blows up at t = 1: CVODES cannot pass it
    with pytest.raises(SimulationError, match="CVODES"):
        integrate(x, x * x * p, p, t, [1.0], [0.0, 0.5, 2.0], [1.0])
    with pytest.raises(ParameterError, match="increasing"):
        integrate(x, -x, p, t, [1.0], [0.0, 0.0], [1.0])
    assert math.isfinite(float(integrate(x, -x, p, t, [1.0], [0.0, 1.0], [1.0])[-1, 0]))
