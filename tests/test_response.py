"""Exact step responses (``rwsteer.studies.response``) against independent references.

References: python-control's ``step_response`` / ``forced_response`` (its own exact
discretisation of a piecewise-linear input, which for a constant input is exact as
well), the analytic step responses of first- and second-order systems, and the
steady state ``(−C A⁻¹ B + D) u`` of a stable system.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rwsteer.models import ParameterError
from rwsteer.studies.response import StepResponse, step_response

FloatArray = NDArray[np.float64]


def random_stable_system(
    seed: int, n: int, p: int, decay: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """A random ``(A, B, C, D)`` with every eigenvalue of ``A`` at ``Re s <= −decay``.

    ``A = X − (α(X) + decay) I`` for a Gaussian ``X`` with spectral abscissa ``α(X)``;
    ``B`` is one column ``(n,)``, ``C`` is ``(p, n)``, ``D`` is ``(p,)``.
    """
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, n))
    A = X - (float(np.linalg.eigvals(X).real.max()) + decay) * np.eye(n)
    return A, rng.normal(size=n), rng.normal(size=(p, n)), rng.normal(size=p)


def control_step(
    A: FloatArray, B: FloatArray, C: FloatArray, D: FloatArray, t: FloatArray, amplitude: float
) -> tuple[FloatArray, FloatArray]:
    """States ``(T, n)`` and outputs ``(T, p)`` of python-control's forced response."""
    sys = control.ss(A, B.reshape(-1, 1), C, D.reshape(-1, 1))
    res = control.forced_response(sys, t, amplitude * np.ones_like(t))
    x = np.asarray(res.states, dtype=float).reshape(A.shape[0], t.size).T
    y = np.asarray(res.outputs, dtype=float).reshape(C.shape[0], t.size).T
    return x, y


# ----------------------------------------------------------------- python-control
@settings(max_examples=60)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 5),
    p=st.integers(1, 3),
    decay=st.floats(0.05, 5.0),
    t_final=st.floats(0.1, 20.0),
    n_steps=st.integers(1, 400),
    amplitude=st.floats(-3.0, 3.0),
)
def test_matches_python_control_on_random_stable_systems(
    seed: int, n: int, p: int, decay: float, t_final: float, n_steps: int, amplitude: float
) -> None:
    A, B, C, D = random_stable_system(seed, n, p, decay)
    res = step_response(A, B, C, D, t_final, n_steps=n_steps, amplitude=amplitude)
    np.testing.assert_allclose(res.t, np.linspace(0.0, t_final, n_steps + 1), rtol=1e-15)
    x_ref, y_ref = control_step(A, B, C, D, res.t, amplitude)
    # Both are exact discretisations evaluated in floating point; they differ by the
    # rounding of the matrix exponentials accumulated over at most 400 steps, far
    # below 1e-9 of the response's size (transient growth of a non-normal A included
    # in the scale through the largest reference value).
    scale_x = max(float(np.abs(x_ref).max()), abs(amplitude), 1e-300)
    scale_y = max(float(np.abs(y_ref).max()), abs(amplitude), 1e-300)
    np.testing.assert_allclose(res.x[0], x_ref, rtol=0, atol=1e-9 * scale_x)
    np.testing.assert_allclose(res.y[0], y_ref, rtol=0, atol=1e-9 * scale_y)


def test_matches_python_control_step_response() -> None:
    # control.step_response (unit step, zero initial state) on a 3-state, 2-output system.
    A, B, C, D = random_stable_system(7, 3, 2, 0.5)
    res = step_response(A, B.reshape(3, 1), C, D.reshape(2, 1), 8.0, n_steps=800)
    ref = control.step_response(control.ss(A, B.reshape(3, 1), C, D.reshape(2, 1)), T=res.t)
    y_ref = np.asarray(ref.outputs, dtype=float).reshape(2, res.t.size).T
    # As above: two exact discretisations, rounding only.
    np.testing.assert_allclose(res.y[0], y_ref, rtol=0, atol=1e-10 * np.abs(y_ref).max())


# ----------------------------------------------------------------- analytic responses
@given(
    tau=st.floats(0.01, 10.0),
    gain=st.floats(-5.0, 5.0),
    feedthrough=st.floats(-2.0, 2.0),
    amplitude=st.floats(0.1, 4.0),
)
def test_first_order_analytic(
    tau: float, gain: float, feedthrough: float, amplitude: float
) -> None:
    # ẋ = (−x + k u)/τ, y = x + D u  ⇒  y(t) = u (k (1 − e^{−t/τ}) + D).
    t_final = 5.0 * tau
    res = step_response(
        [[-1.0 / tau]],
        [gain / tau],
        [[1.0]],
        [feedthrough],
        t_final,
        n_steps=250,
        amplitude=amplitude,
    )
    t = res.t
    x_exact = amplitude * gain * (1.0 - np.exp(-t / tau))
    y_exact = x_exact + amplitude * feedthrough
    # Exact discretisation: rounding of expm and 250 recursive steps, ~1e-14 relative.
    scale = amplitude * (abs(gain) + abs(feedthrough)) + 1e-300
    np.testing.assert_allclose(res.x[0, :, 0], x_exact, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(res.y[0, :, 0], y_exact, rtol=0, atol=1e-12 * scale)


@given(omega=st.floats(0.2, 50.0), zeta=st.floats(0.0, 0.95))
def test_second_order_underdamped_analytic(omega: float, zeta: float) -> None:
    # ẍ + 2ζω ẋ + ω² x = ω² u: y = 1 − e^{−ζωt} (cos ω_d t + ζ/√(1−ζ²) sin ω_d t).
    A = [[0.0, 1.0], [-(omega**2), -2.0 * zeta * omega]]
    t_final = 12.0 / omega
    res = step_response(A, [0.0, omega**2], [[1.0, 0.0], [0.0, 1.0]], [0.0, 0.0], t_final)
    t = res.t
    wd = omega * math.sqrt(1.0 - zeta**2)
    env = np.exp(-zeta * omega * t)
    y = 1.0 - env * (np.cos(wd * t) + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * t))
    ydot = env * omega / math.sqrt(1.0 - zeta**2) * np.sin(wd * t)
    # 2000 exact steps of an oscillator (ζ = 0 included, no decay of round-off):
    # accumulated rounding stays below 1e-10 of the unit amplitude (rate scaled by ω).
    np.testing.assert_allclose(res.y[0, :, 0], y, rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.y[0, :, 1], ydot, rtol=0, atol=1e-10 * omega)


@given(omega=st.floats(0.2, 50.0))
def test_second_order_critically_damped_analytic(omega: float) -> None:
    # ζ = 1: y = 1 − e^{−ωt} (1 + ωt).
    A = [[0.0, 1.0], [-(omega**2), -2.0 * omega]]
    res = step_response(A, [0.0, omega**2], [[1.0, 0.0]], [0.0], 10.0 / omega, n_steps=500)
    t = res.t
    y = 1.0 - np.exp(-omega * t) * (1.0 + omega * t)
    # Unit amplitude, 500 exact steps: rounding only.
    np.testing.assert_allclose(res.y[0, :, 0], y, rtol=0, atol=1e-11)


# ----------------------------------------------------------------- stacks and steady state
@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), S=st.integers(2, 6), n=st.integers(1, 5))
def test_stacked_systems_equal_individual_ones(seed: int, S: int, n: int) -> None:
    systems = [random_stable_system(seed + k, n, 2, 0.3) for k in range(S)]
    A = np.stack([s[0] for s in systems])
    B = np.stack([s[1] for s in systems])
    C = np.stack([s[2] for s in systems])
    D = np.stack([s[3] for s in systems])
    stacked = step_response(A, B, C, D, 6.0, n_steps=300, amplitude=1.5)
    assert stacked.x.shape == (S, 301, n)
    assert stacked.y.shape == (S, 301, 2)
    for k, (Ak, Bk, Ck, Dk) in enumerate(systems):
        one = step_response(Ak, Bk, Ck, Dk, 6.0, n_steps=300, amplitude=1.5)
        np.testing.assert_array_equal(one.t, stacked.t)
        # Same matrix exponential per system; only the batched products' summation order
        # may differ, a few ulps of the response scale.
        sx = float(np.abs(one.x).max()) + 1e-300
        sy = float(np.abs(one.y).max()) + 1e-300
        np.testing.assert_allclose(stacked.x[k], one.x[0], rtol=0, atol=1e-13 * sx)
        np.testing.assert_allclose(stacked.y[k], one.y[0], rtol=0, atol=1e-13 * sy)


def test_shared_output_matrices_broadcast_over_a_stack() -> None:
    systems = [random_stable_system(k, 3, 2, 0.5) for k in range(3)]
    A = np.stack([s[0] for s in systems])
    B = np.stack([s[1] for s in systems])
    C, D = systems[0][2], systems[0][3]
    shared = step_response(A, B, C, D, 4.0, n_steps=100)
    explicit = step_response(A, B, np.stack([C] * 3), np.stack([D] * 3), 4.0, n_steps=100)
    # Broadcasting a shared C and D is the same arithmetic as stacking copies.
    np.testing.assert_array_equal(shared.y, explicit.y)
    # Per-system feedthrough given as S·p entries.
    D_each = np.arange(6.0).reshape(3, 2)
    per = step_response(A, B, C, D_each, 4.0, n_steps=100)
    expected = np.broadcast_to((D_each - D)[:, None, :], per.y.shape)
    # Same states, feedthrough terms of size <= 5: the difference is rounding only.
    np.testing.assert_allclose(per.y - shared.y, expected, rtol=0, atol=1e-12)


@settings(max_examples=40)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 5),
    p=st.integers(1, 3),
    decay=st.floats(0.2, 5.0),
    amplitude=st.floats(-3.0, 3.0),
)
def test_final_value_is_the_dc_gain(
    seed: int, n: int, p: int, decay: float, amplitude: float
) -> None:
    A, B, C, D = random_stable_system(seed, n, p, decay)
    # 60 time constants of the slowest mode: the transient has decayed by e^{-60} ≈ 1e-26,
    # times the eigenvector conditioning of a random 5×5 matrix (well below 1e10).
    res = step_response(A, B, C, D, 60.0 / decay, n_steps=3000, amplitude=amplitude)
    x_inf = -np.linalg.solve(A, B) * amplitude
    y_inf = (C @ x_inf) + D * amplitude
    scale = float(np.abs(res.x).max()) + abs(amplitude) + 1e-300
    # Rounding of 3000 exact steps of size up to 1e-14 relative each.
    np.testing.assert_allclose(res.x[0, -1], x_inf, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(
        res.y[0, -1], y_inf, rtol=0, atol=1e-9 * scale * (1 + np.abs(C).sum())
    )


def test_starts_from_rest_and_returns_a_step_response() -> None:
    A, B, C, D = random_stable_system(3, 4, 2, 1.0)
    res = step_response(A, B, C, D, 2.0, n_steps=10, amplitude=2.0)
    assert isinstance(res, StepResponse)
    assert res.t.shape == (11,) and res.t[0] == 0.0 and res.t[-1] == 2.0
    np.testing.assert_array_equal(res.x[:, 0], 0.0)
    # At t = 0 only the feedthrough acts: y(0) = D u exactly.
    np.testing.assert_array_equal(res.y[0, 0], 2.0 * D)


# ----------------------------------------------------------------- validation
A1, B1, C1, D1 = [[-1.0]], [1.0], [[1.0]], [0.0]


@pytest.mark.parametrize("t_final", [0.0, -1.0, math.nan, math.inf])
def test_rejects_bad_final_time(t_final: float) -> None:
    with pytest.raises(
        ParameterError, match=r"t_final = .* s is not allowed; allowed: finite, > 0"
    ):
        step_response(A1, B1, C1, D1, t_final)


@pytest.mark.parametrize("n_steps", [0, -3, 2.5, True])
def test_rejects_bad_step_count(n_steps: object) -> None:
    with pytest.raises(ParameterError, match=r"n_steps = .* is not allowed; allowed: integer >= 1"):
        step_response(A1, B1, C1, D1, 1.0, n_steps=n_steps)  # type: ignore[arg-type]


def test_rejects_wrong_feedthrough_size() -> None:
    # Two outputs, one system: D must have 2 entries (or S·p = 2); 3 is neither.
    with pytest.raises(ParameterError, match=r"D has 3 entries; expected 2 or 2"):
        step_response(A1, B1, [[1.0], [2.0]], [0.0, 0.0, 0.0], 1.0)
    A = np.stack([np.array(A1)] * 3)
    with pytest.raises(ParameterError, match=r"D has 4 entries; expected 1 or 3"):
        step_response(A, [1.0, 1.0, 1.0], C1, [0.0] * 4, 1.0)


def test_rejects_non_finite_system() -> None:
    with pytest.raises(ParameterError, match="A and B must be finite"):
        step_response([[math.nan]], B1, C1, D1, 1.0)
    with pytest.raises(ParameterError, match="A and B must be finite"):
        step_response(A1, [math.inf], C1, D1, 1.0)


def test_parameter_error_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        step_response(A1, B1, C1, D1, -1.0)
