"""The ECU's output feedback and its sampled-data analysis (:mod:`rwsteer.design.sampled`,
:mod:`rwsteer.design.observer`).

References are independent of the code under test: :func:`scipy.signal.cont2discrete`
for the ZOH plant, :func:`scipy.integrate.quad_vec` for the sampled noise,
:func:`control.dlqe` for the Kalman gain, the s-plane region for its z-plane image,
closed forms for the sample-time limit of a scalar loop and for the on-centre stiffness
of the emulation law, :func:`scipy.linalg.expm` for the exact plant and the ideal
continuous loop of the closed-loop tests.

Every design method of :data:`rwsteer.design.METHODS` is tested (the list is read at run
time, so a new method is picked up without edits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg as sla
import scipy.optimize
import scipy.signal
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

from rwsteer.design import (
    METHODS,
    PoleRegion,
    check_delay,
    check_sample_time,
    controller_loop_poles,
    controller_tables,
    design,
    kalman_observer,
    max_sample_time,
    measurement_covariance,
    measurement_matrix,
    output_feedback_loop,
    passivity,
    physical_damping,
    process_noise,
    sampled_analysis,
    state_feedback_loop,
    z_region_contains,
    zoh,
)
from rwsteer.design.export_c import DEFAULT_EXPORT_SPEEDS
from rwsteer.design.observer import ControllerTables, DiscreteController
from rwsteer.models import ParameterError, Parameters, Sensors, linearize_sweep

FloatArray = NDArray[np.float64]

REF = Parameters.reference()
SENSORS = Sensors.reference()
T = 1e-3  # s: the usual 1 kHz of haptic hand wheels
GRID: FloatArray = np.asarray(DEFAULT_EXPORT_SPEEDS)  # the export's default grid
TEST_SPEEDS = (5.0, 15.0, 25.0)  # m/s, grid speeds


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


# ----------------------------------------------------------------- argument checks
@pytest.mark.parametrize("value", [0.0, -1e-3, 0.2, 1.0, math.nan, math.inf, 1e-7])
def test_bad_sample_times_are_refused_naming_the_value(value: float) -> None:
    with pytest.raises(ParameterError, match=r"sample_time = .* s is not allowed") as exc:
        check_sample_time(value)
    assert repr(value) in str(exc.value) or "nan" in str(exc.value)


@pytest.mark.parametrize("value", ["1e-3", True, None, [1e-3]])
def test_sample_time_must_be_a_number(value: object) -> None:
    with pytest.raises(ParameterError, match="sample_time"):
        check_sample_time(value)


@pytest.mark.parametrize("value", [2, -1, True, 0.5, "1", None])
def test_bad_delays_are_refused(value: object) -> None:
    with pytest.raises(ParameterError, match=r"delay = .* allowed: 0 or 1"):
        check_delay(value)


def test_good_arguments_pass_through() -> None:
    assert check_sample_time(1e-3) == 1e-3
    assert check_sample_time(0.1) == 0.1  # the limit itself is allowed
    assert check_delay(np.int64(1)) == 1


# ----------------------------------------------------------------- discretisation
@pytest.mark.parametrize("seed", range(4))
def test_zoh_equals_scipy_cont2discrete(seed: int) -> None:
    rng = _rng(seed)
    A = rng.standard_normal((3, 4, 4)) * 20.0
    B = rng.standard_normal((3, 4, 2))
    Ts = np.array([1e-3, 5e-3, 2e-2])
    Phi, Gam = zoh(A, B, Ts)
    for k in range(3):
        ref = scipy.signal.cont2discrete((A[k], B[k], np.eye(4), np.zeros((4, 2))), Ts[k], "zoh")
        # both are matrix exponentials of the same augmented matrix: agreement to a few
        # ulps times its condition (norms up to ~50 T here)
        np.testing.assert_allclose(Phi[k], ref[0], rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(Gam[k], ref[1], rtol=1e-12, atol=1e-15)


def test_process_noise_is_the_integral_of_the_propagated_intensity() -> None:
    rng = _rng(5)
    A = rng.standard_normal((1, 4, 4)) * 30.0
    G = rng.standard_normal((4, 2))
    W = G @ G.T
    Tq = 4e-3

    def integrand(tau: float) -> FloatArray:
        E = sla.expm(A[0] * tau)
        out: FloatArray = E @ W @ E.T
        return out

    ref, _ = scipy.integrate.quad_vec(integrand, 0.0, Tq, epsabs=0.0, epsrel=1e-12)
    Q = process_noise(A, W[None], Tq)[0]
    # quadrature to 1e-12 relative; Van Loan's exponential is exact up to rounding
    np.testing.assert_allclose(Q, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_array_equal(Q, Q.T)


# ----------------------------------------------------------------- z-plane region
REGIONS = [
    PoleRegion(),
    PoleRegion(decay=0.2, damping_ratio=0.2),
    PoleRegion(decay=3.0, damping_ratio=0.6, frequency=400.0),
    PoleRegion(damping_ratio=0.9),
    PoleRegion(decay=50.0, frequency=2000.0),
]


@pytest.mark.parametrize("region", REGIONS, ids=lambda r: r.describe())
@given(
    re=st.floats(-3000.0, 500.0),
    im=st.floats(-3141.0, 3141.0),  # |Im s| T < pi: the principal strip at T = 1 ms
)
def test_z_region_is_the_image_of_the_s_region(region: PoleRegion, re: float, im: float) -> None:
    s = complex(re, im)
    # decided only away from the boundary (the two tests round differently on it)
    if abs(region.distances(np.array([s]))[0]) < 1e-6 * max(1.0, abs(s)):
        return
    z = np.exp(s * T)
    assert bool(z_region_contains(region, z, T)) == region.contains(np.array([s]))


@pytest.mark.parametrize("region", REGIONS, ids=lambda r: r.describe())
@given(re=st.floats(-3000.0, 500.0), im=st.floats(3300.0, 30000.0), sign=st.sampled_from([-1, 1]))
def test_z_region_outside_the_strip_maps_to_its_principal_branch(
    region: PoleRegion, re: float, im: float, sign: int
) -> None:
    """An s beyond the Nyquist frequency aliases to ``z``; ``z`` is in the image iff one of
    its logarithms is in the region, and the principal one is the best candidate."""
    s = complex(re, sign * im)
    z = np.exp(s * T)
    branches = np.log(z) / T + 2j * math.pi / T * np.arange(-15, 16)
    dist = region.distances(branches)
    if np.min(np.abs(dist)) < 1e-6 * np.abs(branches).max():
        return
    assert bool(z_region_contains(region, z, T)) == bool(np.any(dist >= 0))


def test_z_region_boundaries_are_the_disc_and_the_spiral() -> None:
    region = PoleRegion(decay=2.0, damping_ratio=0.5)
    eps = 1e-9
    radius = math.exp(-2.0 * T)
    # on the positive real axis only the decay disc bounds the region
    assert z_region_contains(region, radius * (1 - eps), T)
    assert not z_region_contains(region, radius * (1 + eps), T)
    # at an angle φ the spiral bounds it: |z| = exp(-ζ φ / √(1 − ζ²))
    phi = 1.0
    spiral = math.exp(-0.5 * phi / math.sqrt(0.75))
    assert z_region_contains(region, spiral * (1 - eps) * np.exp(1j * phi), T)
    assert not z_region_contains(region, spiral * (1 + eps) * np.exp(1j * phi), T)
    # z = 0 (s → −∞) is in a region without a frequency limit, outside one with it
    assert z_region_contains(region, 0.0, T)
    assert not z_region_contains(PoleRegion(frequency=100.0), 0.0, T)
    assert not z_region_contains(region, complex(math.nan, 0.0), T)
    # stability only: strictly inside the unit circle
    assert not z_region_contains(PoleRegion(), 1.0, T)
    assert z_region_contains(PoleRegion(), -0.999999, T)


# ----------------------------------------------------------------- measurements, filter
def test_lateral_acceleration_row_is_the_single_track_formula() -> None:
    v = np.array([3.0, 11.0, 27.0])
    C = measurement_matrix(linearize_sweep("sbw", v, REF))
    p = REF
    # a_y = (F_F + F_R)/m, α_F = −β − a r/v, α_R = δ_R − β + b r/v, δ_R = −φ/(i_H i_S)
    expected = np.stack(
        [
            np.full(3, -(p.C_F + p.C_R) / p.m),
            (p.b * p.C_R - p.a * p.C_F) / (p.m * v),
            np.zeros(3),
            np.full(3, -p.C_R / (p.m * p.i_H * p.i_S)),
        ],
        axis=1,
    )
    np.testing.assert_allclose(C[:, 1], expected, rtol=1e-13, atol=0)  # a few ulps
    np.testing.assert_array_equal(C[:, 0], [[0, 1, 0, 0]] * 3)
    np.testing.assert_array_equal(C[:, 2], [[0, 0, 0, 1 / p.i_H]] * 3)
    np.testing.assert_array_equal(C[:, 3], [[0, 0, 1 / p.i_H, 0]] * 3)


def test_measurement_covariance_from_densities_and_quantisation() -> None:
    sensors = Sensors(gyro_noise=2e-4, accel_noise=1e-2, encoder_counts=1000.0)
    p = REF.replace(i_H=2.0 * math.pi)  # one count is then 1/1000 rad at the hand wheel
    R = measurement_covariance(p, sensors, 2e-3)
    # σ² = N²/(2T) for the densities; Δ²/12 and Δ²/(6T²) with Δ = 1e-3 rad
    expected = np.diag([4e-8 / 4e-3, 1e-4 / 4e-3, 1e-6 / 12, 1e-6 / (6 * 4e-6)])
    np.testing.assert_allclose(R, expected, rtol=1e-14, atol=0)


@pytest.fixture(scope="module")
def observer() -> Any:
    return kalman_observer(REF, GRID, T)


def test_kalman_gain_equals_python_control_dlqe(observer: Any) -> None:
    for k in (0, 8, 28, 48, 58):
        n = observer.Phi.shape[1]
        L, _, E = control.dlqe(observer.Phi[k], np.eye(n), observer.C[k], observer.Q[k], observer.R)
        # two DARE solvers on the same data; the gain is well conditioned here (the filter
        # poles are well inside the unit circle)
        np.testing.assert_allclose(observer.L[k], L, rtol=1e-6, atol=1e-9 * np.abs(L).max())
        np.testing.assert_allclose(
            np.sort_complex(observer.poles[k]), np.sort_complex(E), rtol=1e-8, atol=1e-10
        )


def test_filter_is_stable_and_estimates_the_torque(observer: Any) -> None:
    assert np.all(np.abs(observer.poles) < 1.0)
    assert observer.states == ("beta", "r", "phi_dot", "phi", "tau_D")
    # the torque state is observable through the motor shaft: its steady variance is
    # finite and far below the random walk's growth over a second (q² · 1 s = 400 N² m²)
    var_tau = observer.P[:, 4, 4]
    assert np.all(var_tau > 0) and np.all(var_tau < 0.1 * SENSORS.torque_walk**2)


def test_observer_is_refused_bad_input() -> None:
    with pytest.raises(ParameterError, match="torque_model"):
        kalman_observer(REF, [5.0], T, torque_model="pink")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="sample_time"):
        kalman_observer(REF, [5.0], 0.0)
    with pytest.raises(ParameterError, match="sensors"):
        kalman_observer(REF, [5.0], T, sensors={"gyro_noise": 1.0})  # type: ignore[arg-type]


# ----------------------------------------------------------------- interpolation
def test_measurement_table_is_exact_between_grid_speeds(observer: Any) -> None:
    """C is affine in 1/v (the a_y row), which the v X(v) interpolation reproduces."""
    res = design("lqr", REF, GRID)
    tables = controller_tables(res, observer)
    mids = 0.5 * (GRID[:-1] + GRID[1:])
    exact = measurement_matrix(linearize_sweep("sbw", mids, REF))
    for k, v in enumerate(mids):
        C = tables.interpolate(tables.C, float(v))[:, :4]
        np.testing.assert_allclose(C, exact[k], rtol=1e-12, atol=1e-14)  # rounding only


def test_interpolated_observer_is_stable_between_grid_speeds(observer: Any) -> None:
    res = design("lqr", REF, GRID)
    tables = controller_tables(res, observer)
    rng = _rng(3)
    speeds = np.concatenate([0.5 * (GRID[:-1] + GRID[1:]), rng.uniform(GRID[0], GRID[-1], 40)])
    for v in speeds:
        Phi = tables.interpolate(tables.Phi, float(v))
        M = tables.interpolate(tables.M, float(v))
        C = tables.interpolate(tables.C, float(v))
        z = np.linalg.eigvals(Phi - Phi @ M @ C)
        assert np.abs(z).max() < 1.0, v


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("delay", [0, 1])
def test_loop_with_the_interpolated_tables_is_stable_at_midpoints(
    observer: Any, method: str, delay: int
) -> None:
    res = design(method, REF, GRID)  # type: ignore[arg-type]
    stable_grid = res.poles[:, 0].real < 0
    tables = controller_tables(res, observer, delay)
    mids = 0.5 * (GRID[:-1] + GRID[1:])
    z = controller_loop_poles(tables, REF, mids)
    both = stable_grid[:-1] & stable_grid[1:]  # continuous loop stable at both ends
    assert np.all(np.abs(z[both, 0]) < 1.0), mids[both][np.abs(z[both, 0]) >= 1.0]


# ----------------------------------------------------------------- the sampled loop
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("delay", [0, 1])
def test_separation_principle_holds_for_the_full_loop(method: str, delay: int) -> None:
    v = np.array(TEST_SPEEDS)
    res = design(method, REF, v)  # type: ignore[arg-type]
    an = sampled_analysis(res, T, delay=delay)
    Phi, Gam = zoh(res.A, res.B[:, :, :1], T)
    ctrl = np.linalg.eigvals(state_feedback_loop(Phi, Gam[:, :, 0], res.K, 0))
    parts = [ctrl, an.observer.poles] + ([np.zeros((3, 1))] if delay else [])
    union = np.concatenate(parts, axis=1)
    for k in range(3):
        # every pole of the full loop matches one of the union (the loop's eigenvalues are
        # computed from a 9x9 or 10x10 matrix: accuracy ~ 1e-12 near the unit circle;
        # double poles of the filter lose half the digits, hence 1e-6)
        gap = np.min(np.abs(an.poles[k][:, None] - union[k][None, :]), axis=1)
        assert gap.max() < 1e-6, (v[k], gap)
        assert an.poles[k].size == union[k].size


def test_delay_loop_has_the_delay_free_poles_and_one_at_zero() -> None:
    rng = _rng(11)
    A = rng.standard_normal((5, 3, 3))
    B = rng.standard_normal((5, 3))
    K = rng.standard_normal((5, 3))
    Phi, Gam = zoh(A, B[:, :, None], 0.05)
    z0 = np.sort_complex(np.linalg.eigvals(state_feedback_loop(Phi, Gam[:, :, 0], K, 0)))
    z1 = np.linalg.eigvals(state_feedback_loop(Phi, Gam[:, :, 0], K, 1))
    for k in range(5):
        small = np.argmin(np.abs(z1[k]))
        assert abs(z1[k][small]) < 1e-12  # the delay pole, exactly 0 up to rounding
        rest = np.sort_complex(np.delete(z1[k], small))
        np.testing.assert_allclose(rest, z0[k], rtol=1e-9, atol=1e-11)


def test_max_sample_time_of_an_integrator_is_two_over_the_loop_gain() -> None:
    """ẋ = b u, u = −k x: z = 1 − k b T, stable for T < 2/(k b)."""
    kb = np.array([30.0, 100.0, 1000.0, 5.0])  # the last one passes at 0.1 s
    A = np.zeros((4, 1, 1))
    B = np.ones((4, 1))
    K = kb[:, None]
    for delay in (0, 1):  # the predictor keeps the poles: the same limit
        t = max_sample_time(A, B, K, delay=delay)
        # resolution of the bisection 2^(1/1024) - 1 = 7e-4, the passing end returned
        np.testing.assert_allclose(t[:3], 2.0 / kb[:3], rtol=1e-3)
        assert np.all(t[:3] <= 2.0 / kb[:3])
        assert t[3] == 0.1  # passes at the upper limit: the limit is returned


def test_max_sample_time_for_a_decay_region() -> None:
    """With a decay σ the real pole 1 − k b T must stay in [−e^{−σT}, e^{−σT}]."""
    sigma, kb = 50.0, 100.0
    region = PoleRegion(decay=sigma)
    root = scipy.optimize.brentq(lambda t: 1 - kb * t + math.exp(-sigma * t), 1e-4, 0.1)
    t = max_sample_time(np.zeros((1, 1, 1)), np.ones((1, 1)), np.array([[kb]]), region=region)
    np.testing.assert_allclose(t[0], root, rtol=1e-3)  # bisection resolution
    # a region no sampled loop of this gain reaches (the pole 1 − k b T is never in a
    # disc of radius e^{−10⁴ T}): NaN
    far = PoleRegion(decay=1e4)
    K = np.array([[kb]])
    assert np.isnan(max_sample_time(np.zeros((1, 1, 1)), np.ones((1, 1)), K, region=far)[0])


# ----------------------------------------------------------------- passivity
def test_emulation_renders_the_virtual_front_axle_stiffness_and_its_damping() -> None:
    d = 1.7  # N m s/rad, synthetic damping of the emulation law
    res = design("emulation", REF, [5.0, 20.0], damping=d)
    ps = passivity(REF, res.K, T)
    p = REF
    # on centre: t C_F α_F / i_M with α_F = θ / i_S (paper's virtual front axle)
    np.testing.assert_allclose(ps.stiffness, p.t * p.C_F / (p.i_M * p.i_S), rtol=1e-12)
    # with back-EMF compensation the sampled damping is d minus the motor's own
    b_emf = p.i_H**2 * p.K_M * p.K_B / p.R
    np.testing.assert_allclose(ps.damping, d - b_emf, rtol=1e-12)
    assert ps.physical == pytest.approx(p.d_S + p.i_H**2 * p.K_F + b_emf, rel=1e-14)
    assert physical_damping(p) == ps.physical
    np.testing.assert_allclose(
        ps.margin, ps.physical - ps.stiffness * T / 2 - abs(d - b_emf), rtol=1e-12
    )
    assert np.all(ps.passive)


def _colgate_bound(K: float, B: float, Ts: float, delay: int) -> float:
    """max over ω of T/(2(1 − cos ωT)) Re[(1 − e^{−jωT}) H(e^{jωT})] for the sampled
    wall H(z) = z^{−delay}(K + B(1 − z^{−1})/T) — Colgate & Schenkel's general condition,
    evaluated numerically on a fine frequency grid."""
    w = np.linspace(1e-4, math.pi, 200001) / Ts
    zinv = np.exp(-1j * w * Ts)
    H = zinv**delay * (K + B * (1 - zinv) / Ts)
    val = Ts / (2 * (1 - np.cos(w * Ts))) * np.real((1 - zinv) * H)
    return float(val.max())


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize(("K", "B"), [(100.0, 0.3), (2.0, -1.5), (400.0, 0.0), (0.0, 2.0)])
def test_passivity_margin_is_colgate_schenkel_general_condition(
    delay: int, K: float, B: float
) -> None:
    Ts = 2e-3
    scale = REF.i_H**2 * REF.K_M / REF.R  # gains from the rendered K and B
    gains = np.array([[0.0, 0.0, B / scale, K / scale]])
    ps = passivity(REF, gains, Ts, delay)
    bound = _colgate_bound(K, B, Ts, delay)
    # the grid misses the supremum (reached at ω → 0 or π) by at most ~K T ω²T²
    assert ps.margin[0] == pytest.approx(ps.physical - bound, abs=1e-6 * (K * Ts + abs(B)) + 1e-9)


# ----------------------------------------------------------------- the closed loop
@dataclass
class Run:
    r: FloatArray  # yaw rate of the sampled loop at the sample instants [rad/s]
    r_ideal: FloatArray  # the continuous state-feedback loop [rad/s]
    x: FloatArray  # plant states (n_steps, 4)
    xhat: FloatArray  # the controller's a priori estimates (n_steps, n)
    u: FloatArray  # voltages [V]
    status: NDArray[np.int64]


def _plant(v: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Exact ZOH plant at T and its measurement matrix: Φ, Γ_u, Γ_τ, C_y."""
    pl = linearize_sweep("sbw", [v], REF)
    A, B = pl.A[0], pl.B[0]
    aug = np.zeros((6, 6))
    aug[:4, :4] = A * T
    aug[:4, 4:] = B * T
    E = sla.expm(aug)
    return E[:4, :4], E[:4, 4], E[:4, 5], measurement_matrix(pl)[0]


def _simulate(
    tables: ControllerTables,
    v: float,
    seconds: float,
    *,
    x0: FloatArray,
    torque: float = 1.0,
    nan_at: int | None = None,
) -> Run:
    """The controller on the exact ZOH plant; the torque step starts at t = 0."""
    Phi, Gu, Gt, Cy = _plant(v)
    pl = linearize_sweep("sbw", [v], REF)
    K = tables.gain_at(v)
    A_cl = pl.A[0] - np.outer(pl.B[0][:, 0], K)
    aug = np.zeros((5, 5))
    aug[:4, :4] = A_cl * T
    aug[:4, 4] = pl.B[0][:, 1] * T
    E = sla.expm(aug)
    ctrl = DiscreteController(tables)
    n = round(seconds / T)
    x = x0.copy()
    xi = x0.copy()
    held = 0.0
    out_r, out_ri, out_x, out_xh, out_u, out_s = [], [], [], [], [], []
    for k in range(n):
        out_r.append(x[1])
        out_ri.append(xi[1])
        out_x.append(x.copy())
        y = Cy @ x
        meas = [v, *y]
        if nan_at is not None and k == nan_at:
            meas[2] = math.nan
        status, u = ctrl.step(meas, 1e6)
        out_xh.append(ctrl.x.copy())
        out_u.append(u)
        out_s.append(status)
        applied = u if tables.delay == 0 else held
        held = u
        x = Phi @ x + Gu * applied + Gt * torque
        xi = E[:4, :4] @ xi + E[:4, 4] * torque
    return Run(
        np.array(out_r),
        np.array(out_ri),
        np.array(out_x),
        np.array(out_xh),
        np.array(out_u),
        np.array(out_s),
    )


def _settled(observer: Any, v: float) -> float:
    """Time [s] for the slowest observer error mode to fall to 1 % of its start."""
    k = int(np.argmin(np.abs(GRID - v)))
    decay = -math.log(float(np.abs(observer.poles[k, 0]))) / T
    return math.log(100.0) / decay


@pytest.fixture(scope="module")
def designs() -> dict[str, Any]:
    return {m: design(m, REF, GRID) for m in METHODS}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("speed", TEST_SPEEDS)
@pytest.mark.parametrize("delay", [0, 1])
def test_yaw_rate_follows_the_ideal_state_feedback(
    designs: dict[str, Any], observer: Any, method: str, speed: float, delay: int
) -> None:
    """1 N m hand-wheel torque step, an initial sideslip of 0.01 rad the observer does not
    know (it starts at zero): once the observer has settled the sampled output feedback
    gives the yaw rate of the continuous state feedback with the same K(v) within 5 % of
    its peak."""
    res = designs[method]
    k = int(np.argmin(np.abs(GRID - speed)))
    if res.poles[k, 0].real >= 0:
        pytest.skip(f"{method} is not stable at {speed} m/s in continuous time")
    tables = controller_tables(res, observer, delay)
    run = _simulate(tables, speed, 8.0, x0=np.array([0.01, 0.0, 0.0, 0.0]))
    start = math.ceil(_settled(observer, speed) / T)
    peak = np.abs(run.r_ideal).max()
    assert start < run.r.size // 4  # the observer settles well inside the horizon
    err = np.abs(run.r[start:] - run.r_ideal[start:]).max()
    assert err <= 0.05 * peak, (method, speed, err / peak)
    # and both loops end at the same steady state (the torque model has no bias)
    assert abs(run.r[-1] - run.r_ideal[-1]) <= 0.01 * peak


def test_random_walk_torque_state_removes_the_bias_the_white_model_leaves(
    designs: dict[str, Any],
) -> None:
    """Under a held torque the random-walk model's estimate converges to the truth; the
    ``"white"`` model's error settles at the fixed point of its error dynamics
    ``e = (Φ − L C) e + Γ_τ τ``, which is not zero."""
    v = 15.0
    res = designs["lqr"]
    white = kalman_observer(REF, GRID, T, torque_model="white")
    walk = kalman_observer(REF, GRID, T)
    k = int(np.argmin(np.abs(GRID - v)))
    for obs, biased in ((walk, False), (white, True)):
        tables = controller_tables(res, obs)
        run = _simulate(tables, v, 6.0, x0=np.zeros(4))
        # a priori error at the end: prediction x̂⁻_{n} against the plant's next state
        Phi, Gu, Gt, _ = _plant(v)
        x_next = Phi @ run.x[-1] + Gu * run.u[-1] + Gt * 1.0
        err = x_next - run.xhat[-1][:4]
        if biased:
            A_err = obs.Phi[k] - obs.L[k] @ obs.C[k]
            e_ss = np.linalg.solve(np.eye(4) - A_err, obs.Gamma_torque[k] * 1.0)
            # the loop has settled (6 s against time constants below 2 s): to 1e-3
            np.testing.assert_allclose(err, e_ss, rtol=1e-3, atol=1e-3 * np.abs(e_ss).max())
            assert np.abs(e_ss).max() > 1e-3  # a real bias (rad/s on φ̇)
        else:
            scale = np.abs(run.x[-1]).max()
            assert np.abs(err).max() <= 1e-6 * scale  # converged to the truth
            assert run.xhat[-1][4] == pytest.approx(1.0, rel=1e-6)  # the torque estimate


def test_one_nan_sample_does_not_poison_the_state(designs: dict[str, Any], observer: Any) -> None:
    v = 11.0
    tables = controller_tables(designs["optimal-damping"], observer)
    clean = _simulate(tables, v, 4.0, x0=np.array([0.01, 0, 0, 0]))
    nan = _simulate(tables, v, 4.0, x0=np.array([0.01, 0, 0, 0]), nan_at=500)
    assert nan.status[500] == 4 and nan.u[500] == 0.0
    assert np.all(np.isfinite(nan.xhat)) and np.all(np.isfinite(nan.u))
    assert np.all(nan.status[np.arange(nan.status.size) != 500] == 0)
    # the sample was dropped (0 V for one sample, the estimate only predicted): the loop
    # returns to the clean trajectory; 3.5 s later the difference is below 1 % of the peak
    peak = np.abs(clean.r).max()
    assert np.abs(nan.r[-1] - clean.r[-1]) <= 0.01 * peak
    # the dropped step is the time update without the measurement, at the last speed
    Phi = tables.interpolate(tables.Phi, v)
    np.testing.assert_allclose(nan.xhat[500], Phi @ nan.xhat[499], rtol=1e-13, atol=1e-16)


def test_controller_reports_clamping_saturation_and_bad_arguments(
    designs: dict[str, Any], observer: Any
) -> None:
    ctrl = DiscreteController(controller_tables(designs["lqr"], observer))
    assert ctrl.step([50.0, 0.0, 0.0, 0.0, 0.0], 12.0) == (1, 0.0)  # clamped, zero input
    status, u = ctrl.step([10.0, 0.0, 0.0, 0.5, 0.0], 0.01)
    assert status == 2 and abs(u) == 0.01
    x = ctrl.x.copy()
    assert ctrl.step([10.0, 0.0, 0.0, 0.0, 0.0], 0.0) == (8, 0.0)
    assert ctrl.step([10.0, 0.0, 0.0, 0.0, 0.0], math.inf) == (4, 0.0)
    assert not np.array_equal(ctrl.x, x)  # predicted, not frozen
    ctrl.reset()
    assert np.all(ctrl.x == 0) and ctrl.u_held == 0.0 and ctrl.speed == GRID[0]


def test_output_feedback_loop_shapes() -> None:
    S, n = 2, 5
    z = np.zeros
    loop0 = output_feedback_loop(
        z((S, 4, 4)), z((S, 4)), z((S, 4, 4)), z((S, n, n)), z((S, n)), z((S, n, 4)),
        z((S, 4, n)), z((S, 4)), 0,
    )  # fmt: skip
    loop1 = output_feedback_loop(
        z((S, 4, 4)), z((S, 4)), z((S, 4, 4)), z((S, n, n)), z((S, n)), z((S, n, 4)),
        z((S, 4, n)), z((S, 4)), 1,
    )  # fmt: skip
    assert loop0.shape == (S, 9, 9) and loop1.shape == (S, 10, 10)


def test_sampled_analysis_refuses_the_full_plant_and_a_foreign_observer() -> None:
    with pytest.raises(ParameterError, match="sbw-full"):
        sampled_analysis(design("lqr", REF, [5.0], full=True), T)
    res = design("lqr", REF, [5.0, 6.0])
    with pytest.raises(ParameterError, match="observer"):
        sampled_analysis(res, T, observer=kalman_observer(REF, [5.0, 7.0], T))
