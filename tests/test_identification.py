"""Cornering-stiffness identification (issue 13, item 5) and the adaptive designs.

References, none of them the code under test:

* the recursion against :func:`numpy.linalg.lstsq` on the same exponentially weighted
  rows (the textbook equivalence, Åström & Wittenmark §2.2);
* the state-variable filter against the closed form of the bilinear transform: in the
  periodic steady state of a sine its derivative output is ``tan(ωT/2)/(ωT/2)`` times the
  filtered derivative;
* the estimator on data of the linear single-track model integrated here with
  :func:`scipy.integrate.solve_ivp`, and on the nonlinear closed-loop machine (linear and
  magic-formula tyres);
* the feel-matched law's steady-state torque gradient in closed form:
  ``(Ĉ_F / C_F) t m g b / (l i_M)``, so its feel error after a tyre change is
  ``Ĉ_F / C_F − 1``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from rwsteer.cli import main
from rwsteer.design import (
    CorneringStiffnessEstimator,
    IdentificationSettings,
    RecursiveLeastSquares,
    back_emf_damping,
    convergence_time,
    emulation_gain,
    identified_gain,
    identify_stiffness,
)
from rwsteer.design.identification import _svf_matrices
from rwsteer.errors import ParameterError
from rwsteer.models import Parameters, front_torque_gradient, linearize
from rwsteer.models.closed_loop import BlockIntegrator, integrate
from rwsteer.studies import identification_study, speed_sweep, write_study
from rwsteer.studies.identification_report import IDENTIFICATION_FIGURES
from rwsteer.studies.maneuvers import IDENTIFICATION_SIGNALS, machine_setup
from rwsteer.studies.weave import weave_test

REF = Parameters.reference()
DEFAULT = IdentificationSettings()


# ----------------------------------------------------------------- the recursion
def _batch(
    theta0: np.ndarray, P0: np.ndarray, lam: float, phis: np.ndarray, ys: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least squares of the module docstring: rows √(λ^{N−k}) φ_k and the prior
    λ^{N/2} R (θ − θ₀) with RᵀR = P₀⁻¹; returns θ and the inverse normal matrix."""
    N = ys.size
    w = np.sqrt(lam ** (N - 1 - np.arange(N)))
    R = np.linalg.cholesky(np.linalg.inv(P0)).T
    rows = np.vstack([w[:, None] * phis, lam ** (N / 2) * R])
    rhs = np.concatenate([w * ys, lam ** (N / 2) * R @ theta0])
    theta, *_ = np.linalg.lstsq(rows, rhs, rcond=None)
    return theta, np.linalg.inv(rows.T @ rows)


@given(
    n=st.integers(1, 3),
    N=st.integers(1, 80),
    lam=st.floats(0.9, 1.0),
    p0=st.floats(0.1, 100.0),
    full=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_recursion_equals_weighted_batch_least_squares(
    n: int, N: int, lam: float, p0: float, full: bool, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    theta0 = rng.normal(size=n)
    if full:  # a full symmetric positive-definite P0 with eigenvalues in [p0/2, p0]
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        P0 = (Q * rng.uniform(0.5 * p0, p0, n)) @ Q.T
        P0 = 0.5 * (P0 + P0.T)
    else:
        P0 = p0 * np.eye(n)
    phis = rng.normal(size=(N, n))
    ys = phis @ rng.normal(size=n) + 0.1 * rng.normal(size=N)
    rls = RecursiveLeastSquares(theta0, P0 if full else p0, forgetting=lam)
    for phi, y in zip(phis, ys, strict=True):
        assert rls.update(phi, float(y))
    theta, P = _batch(theta0, P0, lam, phis, ys)
    # Gaussian regressors, the prior weight >= 0.9^80/100 and eigenvalues of P0 within a
    # factor 2: the normal matrix has a condition number below ~1e5, so both solutions
    # agree to ~1e5 eps; 1e-9 relative to the scale leaves a margin
    scale = 1.0 + float(np.max(np.abs(theta)))
    np.testing.assert_allclose(rls.theta, theta, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(rls.covariance, P, rtol=0, atol=1e-9 * float(np.max(np.abs(P))))
    assert rls.updates == N and rls.skipped == 0


def test_guard_skips_without_forgetting_and_the_batch_uses_the_rest() -> None:
    rng = np.random.default_rng(7)
    phis = rng.normal(size=(60, 2))
    phis[::3] *= 1e-3  # every third regressor is below the guard
    ys = phis @ np.array([1.5, -0.5]) + 0.05 * rng.normal(size=60)
    rls = RecursiveLeastSquares([0.0, 0.0], 10.0, forgetting=0.95, min_excitation=0.01)
    used = [rls.update(p, float(y)) for p, y in zip(phis, ys, strict=True)]
    keep = np.linalg.norm(phis, axis=1) >= 0.01
    assert used == keep.tolist() and rls.skipped == 20
    theta, P = _batch(np.zeros(2), 10.0 * np.eye(2), 0.95, phis[keep], ys[keep])
    # well-conditioned 2-parameter problem: agreement to rounding (1e-12 of O(1) values)
    np.testing.assert_allclose(rls.theta, theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rls.covariance, P, rtol=0, atol=1e-12)


def test_covariance_limit_clips_only_the_unexcited_direction() -> None:
    """φ = [x, 0] excites the first parameter only: P stays diagonal, P₂₂ grows like
    λ^{−k} and is clipped at the limit, the first direction is the unlimited run's."""
    rng = np.random.default_rng(3)
    free = RecursiveLeastSquares([0.0, 0.0], 1.0, forgetting=0.9)
    capped = RecursiveLeastSquares([0.0, 0.0], 1.0, forgetting=0.9, max_covariance=50.0)
    for x in rng.normal(size=100):
        for rls in (free, capped):
            rls.update([x, 0.0], 2.0 * x)
    assert free.covariance[1, 1] == pytest.approx(0.9**-100, rel=1e-12)  # 3.8e4: wound up
    # the clip is exact: an eigenvalue set to the limit (rounding of eigh, 1e-12)
    assert capped.covariance[1, 1] == pytest.approx(50.0, rel=1e-12)
    np.testing.assert_allclose(capped.theta, free.theta, rtol=1e-12, atol=0)
    assert capped.covariance[0, 0] == pytest.approx(free.covariance[0, 0], rel=1e-10)


def test_bounds_project_and_reset_restores_the_covariance() -> None:
    rls = RecursiveLeastSquares([1.0], 100.0, bounds=([0.5], [2.0]))
    rls.update([1.0], 10.0)  # the unbounded step would go to about 9.9
    assert rls.theta[0] == 2.0  # clipped to the bound exactly
    assert rls.covariance[0, 0] < 1.0
    rls.reset_covariance()
    assert rls.covariance[0, 0] == 100.0
    rls.reset_covariance([[4.0]])
    assert rls.covariance[0, 0] == 4.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"forgetting": 0.0}, "forgetting = 0.0 is not allowed"),
        ({"forgetting": 1.5}, "forgetting = 1.5 is not allowed"),
        ({"forgetting": True}, "forgetting = True has type bool"),
        ({"covariance": -1.0}, "covariance = -1.0 is not allowed"),
        ({"covariance": [[1.0, 2.0], [2.0, 1.0]]}, "covariance is not positive definite"),
        ({"covariance": [[1.0, 0.5], [0.0, 1.0]]}, "covariance is not symmetric"),
        ({"covariance": np.eye(3)}, "covariance has shape (3, 3)"),
        ({"max_covariance": 0.0}, "max_covariance = 0.0 is not allowed"),
        ({"min_excitation": -1.0}, "min_excitation = -1.0 is not allowed"),
        ({"bounds": ([2.0, 0.0], [3.0, 1.0])}, "outside bounds"),
        ({"bounds": ([1.0, 0.0], [0.0, 1.0])}, "every low must be below its high"),
    ],
)
def test_recursion_refuses_bad_input(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {"theta0": [1.0, 0.5], "covariance": 1.0, **kwargs}
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace(")", r"\)")):
        RecursiveLeastSquares(**args)  # type: ignore[arg-type]


def test_update_refuses_bad_samples() -> None:
    rls = RecursiveLeastSquares([1.0, 0.5], 1.0)
    with pytest.raises(ParameterError, match=r"phi has shape \(3,\)"):
        rls.update([1.0, 2.0, 3.0], 1.0)
    with pytest.raises(ParameterError, match="y = nan is not finite"):
        rls.update([1.0, 2.0], math.nan)
    est = CorneringStiffnessEstimator(REF, 0.01)
    with pytest.raises(ParameterError, match=r"a_y = inf is not finite; allowed: .*\[m/s\^2\]"):
        est.update(math.inf, 0.0, 0.0, 11.0)
    with pytest.raises(ParameterError, match="r = 'x' has type str"):
        est.update(0.0, "x", 0.0, 11.0)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"memory": 0.0}, "memory = 0.0 s is not allowed"),
        ({"bandwidth": -2.0}, "bandwidth = -2.0 Hz is not allowed"),
        ({"ratio_limits": (1.2, 2.0)}, r"ratio_limits = \(1.2, 2.0\); allowed: low < 1 < high"),
        ({"ratio_limits": (0.5,)}, "allowed: a pair"),
        ({"gain_period": 0.0}, "gain_period = 0.0 s is not allowed"),
    ],
)
def test_settings_refuse_bad_values(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        IdentificationSettings(**kwargs)  # type: ignore[arg-type]


# ----------------------------------------------------------------- the filter
@pytest.mark.parametrize(("bandwidth", "T", "omega"), [(2.0, 0.025, 1.2566), (2.0, 0.005, 4.0)])
def test_filter_derivative_is_the_bilinear_derivative_of_the_filtered_signal(
    bandwidth: float, T: float, omega: float
) -> None:
    """The derivative output applied to ``sin ωt`` against the value output applied to
    ``ω cos ωt``: in the periodic steady state their ratio is ``tan(x)/x``, ``x = ωT/2``
    (the bilinear transform's derivative ``(2/T)(z − 1)/(z + 1)`` at ``z = e^{jωT}``)."""
    AB, CD = _svf_matrices(bandwidth, T)
    t = np.arange(0.0, 40.0, T)
    out = []
    for u in (np.sin(omega * t), omega * np.cos(omega * t)):
        x = np.zeros(2)
        ys = np.empty((t.size, 2))
        for k, uk in enumerate(u):
            ys[k] = CD[:, :2] @ x + CD[:, 2] * uk
            x = AB[:, :2] @ x + AB[:, 2] * uk
        out.append(ys)
    late = t > 20.0  # the filter's transient (time constant 0.11 s) has decayed to e^-180
    derivative_of_r, filtered_r_dot = out[0][late, 1], out[1][late, 0]
    half = omega * T / 2
    # least-squares ratio of two sampled sines of equal phase; rounding only (1e-10)
    ratio = float(derivative_of_r @ filtered_r_dot / (filtered_r_dot @ filtered_r_dot))
    assert ratio == pytest.approx(math.tan(half) / half, rel=1e-10)
    np.testing.assert_allclose(derivative_of_r, ratio * filtered_r_dot, rtol=0, atol=1e-10)
    assert math.tan(half) / half - 1.0 > 1e-5  # the documented (ωT)²/12 is what separates them


# ----------------------------------------------------------------- the estimator
def _linear_bicycle(
    params: Parameters, v: float, T: float, duration: float
) -> dict[str, np.ndarray]:
    """Data of the linear single-track model (small angles, ISO signs) with a rear steer
    angle of two sines, integrated independently with scipy."""
    P = params

    def delta(t: float) -> float:
        return 1e-2 * (math.sin(1.3 * t) + 0.6 * math.sin(3.1 * t + 0.4))

    def forces(t: float, x: np.ndarray) -> tuple[float, float]:
        beta, r = x
        return P.C_F * (-beta - P.a * r / v), P.C_R * (delta(t) - beta + P.b * r / v)

    def rhs(t: float, x: np.ndarray) -> list[float]:
        F_F, F_R = forces(t, x)
        return [(F_F + F_R) / (P.m * v) - x[1], (P.a * F_F - P.b * F_R) / P.I_z]

    t = np.arange(0.0, duration, T)
    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-12, atol=1e-15)
    F = np.array([forces(tk, sol.y[:, k]) for k, tk in enumerate(t)])
    return {
        "t": t,
        "a_y": F.sum(axis=1) / P.m,
        "r": sol.y[1],
        "delta_R": np.array([delta(tk) for tk in t]),
    }


@pytest.mark.parametrize(("v", "scale"), [(5.0, 0.7), (11.0, 1.3), (20.0, 0.8)])
def test_estimator_recovers_the_linear_single_track_stiffnesses(v: float, scale: float) -> None:
    truth = REF.replace(C_F=REF.C_F * scale, C_R=REF.C_R * scale)
    d = _linear_bicycle(truth, v, 0.005, 40.0)
    h = identify_stiffness(REF, d["t"], d["a_y"], d["r"], d["delta_R"], v)
    # what separates the regression from this model: the bilinear derivative
    # (ωT/2)²/3 = 2e-5 at 3.1 rad/s and 5 ms, and tan δ, sec³ δ against the linear
    # model's δ (1.5 δ² ≤ 4e-4 at the peak of 0.016 rad); the prior (weight 1e-6 against
    # ~1e-2 of data) is negligible: 1e-3 relative bounds them
    assert h.C_F_hat[-1] == pytest.approx(truth.C_F, rel=1e-3)
    assert h.C_R_hat[-1] == pytest.approx(truth.C_R, rel=1e-3)
    assert h.used.mean() > 0.5


def test_non_exciting_input_leaves_the_estimate_and_the_covariance_unchanged() -> None:
    """Straight driving with sensor noise: every regressor is below the guard, so the
    estimate and the covariance stay exactly at their initial values; without the
    guard the same record moves the estimate and winds the covariance up."""
    rng = np.random.default_rng(11)
    n = 3000
    t = 0.01 * np.arange(n)
    a_y = 0.01 * rng.normal(size=n)  # 0.001 g: 2.5e-4 rad of nominal front slip
    r = 1e-4 * rng.normal(size=n)
    initial = (1.2 * REF.C_F, 0.9 * REF.C_R)
    guarded = CorneringStiffnessEstimator(REF, 0.01, initial=initial)
    for k in range(n):
        assert not guarded.update(float(a_y[k]), float(r[k]), 0.0, 11.0)
    assert guarded.estimate == pytest.approx(initial, rel=1e-15)  # unchanged: rounding only
    np.testing.assert_array_equal(guarded.rls.covariance, DEFAULT.initial_covariance * np.eye(2))
    assert guarded.rls.updates == 0
    h = identify_stiffness(
        REF, t, a_y, r, 0.0, 11.0, settings=IdentificationSettings(min_slip=0.0), initial=initial
    )
    drift = max(abs(h.C_F_hat[-1] / initial[0] - 1.0), abs(h.C_R_hat[-1] / initial[1] - 1.0))
    assert drift > 0.05  # noise alone moves the unguarded estimate by more than 5 %


def test_a_steady_turn_identifies_only_the_understeer_combination() -> None:
    """ṙ = 0: the estimate satisfies the steady regression equation with the measured
    signals (one combination of the two compliances) but keeps the wrong initial split."""
    P, v, a_y = REF, 11.0, 1.0
    r = a_y / v
    G_F, G_R = P.m * P.b * a_y / P.l, P.m * P.a * a_y / P.l
    # δ_R of the steady state of the regression's own model with the true stiffnesses
    from scipy.optimize import brentq

    def residual(d: float) -> float:
        return G_F / P.C_F - G_R / (P.C_R * math.cos(d) ** 3) + P.l * r / v + math.tan(d)

    dR = brentq(residual, -0.5, 0.5, xtol=1e-16)
    initial = (1.1 * P.C_F, 1.1 * P.C_R)
    est = CorneringStiffnessEstimator(P, 0.01, initial=initial)
    for _ in range(2000):
        est.update(a_y, r, dR, v)
    C_F, C_R = est.estimate
    y = -P.l * r / v - math.tan(dR)
    # the steady equation holds for the estimate up to the prior's pull: its weight
    # λ^N / p₀ = e^-2 · 1e-6 against ~0.9 of data, times the 10 % offset, is 1.5e-8
    assert G_F / C_F - G_R / (C_R * math.cos(dR) ** 3) == pytest.approx(y, rel=1e-7)
    assert abs(C_F / P.C_F - 1.0) > 0.02  # but the split between the axles is not learnt
    assert np.linalg.eigvalsh(est.rls.covariance).max() <= DEFAULT.max_covariance * (1 + 1e-12)


def test_convergence_time() -> None:
    t = np.arange(6.0)
    est = np.array([2.0, 1.5, 1.01, 1.2, 1.01, 1.0])
    assert convergence_time(t, [est], [1.0], 0.05) == 4.0
    assert convergence_time(t, [est, np.ones(6)], [1.0, 1.0], 0.25) == 2.0  # 1.2 is inside
    assert convergence_time(t, [np.ones(6)], [1.0], 0.01) == 0.0
    assert convergence_time(t, [est[::-1]], [1.0], 0.05) is None
    with pytest.raises(ParameterError, match=r"truth = 0\.0"):
        convergence_time(t, [est], [0.0], 0.05)


# ----------------------------------------------------------------- the adaptive gain
def test_identified_emulation_gain_is_the_closed_form_with_the_estimate() -> None:
    K = identified_gain("emulation", REF, 11.0, 3.1e5, 2.2e5)
    expected = emulation_gain(REF, 11.0, back_emf_damping(REF), C_F_hat=3.1e5)
    np.testing.assert_allclose(K, expected, rtol=1e-14, atol=0)  # the same closed form
    other = identified_gain("emulation", REF, 11.0, 3.1e5, 1.0e5)
    np.testing.assert_array_equal(K, other)  # the law does not use Ĉ_R


@pytest.mark.parametrize(("C_F", "C_R"), [(2.8e5, 1.75e5), (5.2e5, 3.25e5)])
def test_identified_feel_emulation_keeps_the_front_steered_gradient(C_F: float, C_R: float) -> None:
    """On the machine it identified, the feel-matched law's steady-state torque gradient
    is the column's ``t m g b / (l i_M)`` whatever the stiffnesses."""
    P = REF.replace(C_F=C_F, C_R=C_R)
    K = identified_gain("feel-emulation", REF, 11.0, C_F, C_R)
    lm = linearize("sbw", 11.0, P)
    A = lm.A - np.outer(lm.B[:, lm.inputs.index("u")], K)
    x = -np.linalg.solve(A, lm.B[:, lm.inputs.index("tau_D")])
    a_y = float(lm.C[lm.outputs.index("a_y")] @ x)
    # a 4x4 solve: rounding (1e-10 relative)
    assert 9.80665 / a_y == pytest.approx(front_torque_gradient(P), rel=1e-10)


# ----------------------------------------------------------------- the closed loop
def test_block_integrator_restarts_match_one_integration() -> None:
    import casadi as ca

    x, t, p = ca.SX.sym("x", 2), ca.SX.sym("t"), ca.SX.sym("p")
    ode = ca.vertcat(x[1], -p * x[0] + ca.cos(t))
    grid = np.linspace(0.0, 4.0, 41)
    whole = integrate(x, ode, p, t, [1.0, 0.0], grid, [2.0])
    step = BlockIntegrator(x, ode, p, t, [0.1, 0.2, 0.3, 0.4])
    blocks = [np.array([1.0, 0.0])]
    for k in range(10):
        blocks.extend(step(blocks[-1], [2.0], 0.4 * k))
    # two CVODES runs at rtol 1e-10: they agree to ~1e-9 of the unit amplitude
    np.testing.assert_allclose(np.array(blocks), whole, rtol=0, atol=1e-8)
    with pytest.raises(ParameterError, match="offsets must hold"):
        BlockIntegrator(x, ode, p, t, [0.0, 0.1])


def _adaptive_weave(tyre: str, amplitude: float, scale: float, **kw: object):  # type: ignore[no-untyped-def]
    return weave_test(
        "feel-emulation",
        REF,
        11.0,
        amplitude=amplitude,
        tyre=tyre,
        tyre_scale=scale,
        identification=IdentificationSettings(**kw),  # type: ignore[arg-type]
    )


def test_noise_free_linear_tyres_recover_the_stiffnesses_tightly() -> None:
    res = _adaptive_weave("linear", 0.03, 0.8)
    info = res.identification
    assert info is not None
    # 0.03 g: finite-angle geometry O(α²) ≈ 6e-5, the bilinear derivative 8e-5 at 40 Hz
    # and the prior's pull in the weakly excited direction ≈ 1e-4: 0.05 % (5e-4) bounds them
    assert abs(info["error_F"]) < 0.05 and abs(info["error_R"]) < 0.05
    assert info["convergence_time"] is not None and info["convergence_time"] < 2.0
    assert info["window_change"] < 0.05  # the gain no longer moves in the measured period
    assert set(IDENTIFICATION_SIGNALS) <= set(res.signals.values)


def test_magic_formula_tyres_give_the_small_slip_stiffness_at_small_amplitude() -> None:
    small = _adaptive_weave("magic", 0.01, 1.2).identification
    large = _adaptive_weave("magic", 0.1, 1.2).identification
    assert small is not None and large is not None
    # 0.01 g: the magic formula's cubic term (Bα)² ≈ 1e-4 and the prior (1e-3 at this
    # amplitude): within 0.2 % of the small-slip stiffness
    assert abs(small["error_F"]) < 0.2 and abs(small["error_R"]) < 0.2
    # 0.1 g: an effective stiffness of a saturating tyre, below the small-slip one, by less
    # than 1.5 % (the reported values are -0.37 % and -0.63 %)
    assert -1.5 < large["error_F"] < 0.0 and -1.5 < large["error_R"] < 0.0


def test_large_steer_angles_keep_the_exact_kinematics() -> None:
    """At 5 m/s and 0.1 g the machine's sideslip reaches 4.6° and the rear wheels 8.5°:
    the small-angle difference of the slip angles, ``δ_R + l r / v``, would bias Ĉ_F by
    about +5 %; the tan form leaves the finite-angle geometry's second order."""
    res = weave_test(
        "emulation", REF, 5.0, amplitude=0.1, tyre="linear", tyre_scale=0.8,
        identification=DEFAULT,
    )  # fmt: skip
    info = res.identification
    assert info is not None
    # what is left: α² tan δ_R (0.03² · 0.15 ≈ 1.4e-4 rad against α ≈ 0.03) and the
    # sec³ factor applied to filtered forces: measured 0.3 %, bounded by 1 %
    assert abs(info["error_F"]) < 1.0 and abs(info["error_R"]) < 1.0


def test_gain_tolerance_holds_the_nominal_gain() -> None:
    """With a tolerance no estimate exceeds the gain is never recomputed: the adaptive
    weave is the fixed-gain weave, while the estimator still converges."""
    held = _adaptive_weave("linear", 0.03, 0.8, gain_tolerance=10.0)
    fixed = weave_test("feel-emulation", REF, 11.0, amplitude=0.03, tyre="linear", tyre_scale=0.8)
    info = held.identification
    assert info is not None and info["gain_updates"] == 0
    assert abs(info["error_F"]) < 0.05
    for name in ("torque_gradient_0g", "torque_at_0g", "torque_deadband"):
        # the same gain, restarted CVODES every 0.1 s at rtol 1e-10: 1e-6 relative
        assert held.metrics[name] == pytest.approx(fixed.metrics[name], rel=1e-6)


def test_identification_is_refused_for_a_column_and_a_bad_tyre_scale() -> None:
    with pytest.raises(ParameterError, match="does not apply to design 'fws-column'"):
        machine_setup("fws-column", REF, 11.0, identification=DEFAULT)
    with pytest.raises(ParameterError, match=r"tyre_scale = 0\.0 is not allowed"):
        machine_setup("emulation", REF, 11.0, tyre_scale=0.0)
    with pytest.raises(
        ParameterError, match=r"tyre_scale = 1e\+20 is not allowed: parameter C_F = 4e\+25"
    ):
        machine_setup("emulation", REF, 11.0, tyre_scale=1e20)


# ----------------------------------------------------------------- the study
@pytest.fixture(scope="module")
def study():  # type: ignore[no-untyped-def]
    return identification_study(REF, ("feel-emulation",), speeds=(11.0,), scales=(0.7, 1.3))


def test_feel_error_without_identification_is_the_stiffness_ratio(study) -> None:  # type: ignore[no-untyped-def]
    rows = {(r["tyre_scale"], r["identification"]): r for r in study.feel_rows()}
    for scale in (0.7, 1.3):
        off, on = rows[(scale, False)], rows[(scale, True)]
        # the law renders Ĉ_F / C_F times the column's steady torque: a 4x4 solve (1e-9)
        assert off["feel_error"] == pytest.approx(100.0 * (1.0 / scale - 1.0), rel=1e-9)
        ratio = on["C_F_hat"] / (scale * REF.C_F)
        assert on["feel_error"] == pytest.approx(100.0 * (ratio - 1.0), rel=1e-6, abs=1e-9)
        assert abs(on["feel_error"]) < 1.0  # identification removes the 23-43 % error
        assert on["reference_torque_gradient"] == pytest.approx(
            front_torque_gradient(REF), rel=1e-9
        )
        assert on["failure"] is None and off["failure"] is None


def test_study_section_is_written(study, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    result = speed_sweep(REF, [5.0, 11.0], designs=["fws-column", "feel-emulation"])
    names = write_study(result, tmp_path / "out", identification=study, formats=("png",))
    extra = {"identification.json", "identification_feel.csv", "identification_convergence.csv"}
    extra |= {f"{stem}.png" for stem, _, _ in IDENTIFICATION_FIGURES}
    assert extra <= set(names)
    rows = study.convergence_rows()
    assert [r["maneuver"] for r in rows] == ["weave", "weave", "lane-change", "lane-change"]
    assert all(r["failure"] is None and r["convergence_time"] is not None for r in rows)
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert "Cornering-stiffness identification and adaptive emulation" in page


def test_study_cli_refuses_identification_without_an_emulation_design(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        ["study", "--designs", "fws-column,lqr", "--identification", "--out", str(tmp_path / "x")]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert err[0].startswith("rwsteer: error: --identification needs an emulation design")
    assert not (tmp_path / "x").exists()
