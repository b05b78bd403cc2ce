"""The weave test and the double lane change on the nonlinear machine.

The weave's linear check (issue 13): with linear tyres and a small amplitude the
nonlinear weave's metrics equal the linear frequency-response values. Two independent
references:

* :func:`rwsteer.studies.response.weave_metrics`, the study's linear weave (ratios of the
  free-control responses ``H = C (jωI − A)⁻¹ B_τ``), for the three 0 g metrics;
* the angle-imposed response computed here from the linear matrices by partitioning the
  state (the hand-wheel angle and rate are inputs, the driver's torque is solved from the
  hand-wheel row), with the closed forms of the module docstring of
  :mod:`rwsteer.studies.weave` for all six metrics.

Both to 1 % (the issue's tolerance); they agree much closer, since what is left is the
finite-angle geometry of the chassis (relative ``O(δ²)``) and the integrator.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rwsteer.errors import SimulationError
from rwsteer.models import GRAVITY, Parameters, linearize
from rwsteer.models.closed_loop import SATURATION_KNEE
from rwsteer.models.parameters import ParameterError
from rwsteer.studies import DESIGNS, speed_sweep
from rwsteer.studies.double_lane_change import (
    LANE_CHANGE_METRICS,
    LaneChangePath,
    PreviewDriver,
    _internal_model,
    lane_change,
)
from rwsteer.studies.maneuvers import machine_setup
from rwsteer.studies.sweep import SweepResult
from rwsteer.studies.weave import WEAVE_METRICS, WeaveResult, weave_test

REF = Parameters.reference()
# The linear checks need every limit inside its linear range: the LQR design renders up to
# 1600 N m/g at 5 m/s, beyond the drive's 80 A. The current limit changes no gain.
WIDE = REF.replace(I_max=1e4)
HUNDRED_DEG = math.radians(100.0)


def _linear_weave(design: str, params: Parameters, v: float, amplitude: float) -> WeaveResult:
    """The weave on the machine with linear tyres, the ideal actuator, no inductance."""
    return weave_test(
        design, params, v, amplitude=amplitude, tyre="linear", actuator="ideal", inductance=False
    )


def _angle_imposed(
    design: str, v: float, omega: float, system: str, params: Parameters = REF
) -> tuple[complex, complex]:
    """``(T, G)`` = ``(τ_D/θ, a_y/θ)`` at ``jω`` of the linear closed loop, the hand-wheel
    angle imposed, by partitioning the state."""
    setup = machine_setup(design, params, v)
    lm = linearize(system, v, params)
    n = lm.A.shape[0]
    A = np.array(lm.A)
    if setup.K is not None:
        Kp = np.zeros(n)
        Kp[:4] = setup.K
        A = A - np.outer(lm.B[:, lm.inputs.index("u")], Kp)
    b_tau = lm.B[:, lm.inputs.index("tau_D")]
    rate, angle = ("phi_dot", "phi") if "phi" in lm.states else ("theta_dot", "theta")
    ratio = params.i_H if angle == "phi" else 1.0  # q = ratio * θ
    iq, iqd = lm.states.index(angle), lm.states.index(rate)
    other = [k for k in range(n) if k not in (iq, iqd)]
    s = 1j * omega
    q, qd, qdd = ratio, ratio * s, ratio * s * s  # per unit θ
    # the other states: (sI − A_oo) x_o = A_o,q q + A_o,q̇ q̇   (τ_D enters only the q̇ row)
    Aoo = A[np.ix_(other, other)]
    rhs = A[other, iq] * q + A[other, iqd] * qd
    xo = np.linalg.solve(s * np.eye(len(other)) - Aoo, rhs)
    x = np.zeros(n, dtype=complex)
    x[other], x[iq], x[iqd] = xo, q, qd
    tau = (qdd - A[iqd] @ x) / b_tau[iqd]
    c = lm.C[lm.outputs.index("a_y")]
    d = lm.D[lm.outputs.index("a_y")]
    a_y = c @ x + d[lm.inputs.index("tau_D")] * tau
    return complex(tau), complex(a_y)


def _scales(T: complex, G: complex, amplitude: float) -> dict[str, float]:
    """Natural size of each metric: a near-zero gradient (the feel-emulation's at 20 m/s)
    is judged against the loop's size, as a component of a vector is against its norm."""
    r = abs(T / G)
    theta0 = amplitude * GRAVITY / abs(G)
    return {
        "torque_gradient_0g": GRAVITY * r,
        "torque_at_0g": amplitude * GRAVITY * r,
        "steering_sensitivity_0g": abs(G) / GRAVITY * HUNDRED_DEG,
        "torque_at_01g": 0.1 * GRAVITY * r,
        "torque_gradient_01g": GRAVITY * r,
        "torque_deadband": math.degrees(2.0 * theta0),
    }


def _closed_forms(T: complex, G: complex, amplitude: float) -> dict[str, float]:
    r = T / G
    theta0 = amplitude * GRAVITY / abs(G)
    return {
        "torque_gradient_0g": GRAVITY * r.real,
        "torque_at_0g": amplitude * GRAVITY * abs(r.imag),
        "steering_sensitivity_0g": abs(G) / math.cos(np.angle(G)) / GRAVITY * HUNDRED_DEG,
        "torque_at_01g": 0.1 * GRAVITY * r.real,
        "torque_gradient_01g": GRAVITY * r.real,
        "torque_deadband": math.degrees(2.0 * theta0 * abs(math.sin(np.angle(T)))),
    }


@pytest.fixture(scope="module")
def linear_studies() -> dict[float, SweepResult]:
    # one study per speed: a manoeuvre designs at its own speed alone, and the
    # feel-optimal schedule at a speed depends on the grid it is designed on (the
    # smoothness term couples the speeds); the pointwise designs do not care
    return {v: speed_sweep(speeds=[v]) for v in (5.0, 11.0, 20.0)}


@pytest.mark.parametrize("v", [5.0, 11.0, 20.0])
@pytest.mark.parametrize("design", DESIGNS)
def test_small_weave_equals_the_linear_frequency_response(
    linear_studies: dict[float, SweepResult], design: str, v: float
) -> None:
    amplitude = 0.01  # g: steering angles below 1°, the chassis geometry is linear to 1e-4
    res = _linear_weave(design, WIDE, v, amplitude)
    linear_study = linear_studies[v]
    k = 0
    ref = {
        "torque_gradient_0g": linear_study.metric(design, "weave_torque_gradient")[k],
        # the study's weave is 0.1 g; the torque at 0 g scales with the amplitude
        "torque_at_0g": linear_study.metric(design, "weave_torque_at_0g")[k] * amplitude / 0.1,
        "steering_sensitivity_0g": linear_study.metric(design, "weave_sensitivity")[k],
    }
    for name, want in ref.items():
        assert res.metrics[name] == pytest.approx(want, rel=1e-2), name  # the 1 %
    system = "sbw" if machine_setup(design, REF, v).steering == "sbw" else design
    T, G = _angle_imposed(design, v, 2 * math.pi * 0.2, system)
    want = _closed_forms(T, G, amplitude)
    for name in (
        "torque_gradient_0g",
        "torque_at_0g",
        "steering_sensitivity_0g",
        "torque_deadband",
    ):
        assert res.metrics[name] == pytest.approx(want[name], rel=1e-2), name
    # the loop does not reach 0.1 g: those two are undefined
    assert res.metrics["torque_at_01g"] is None and res.metrics["torque_gradient_01g"] is None
    assert res.peak == pytest.approx(amplitude, rel=2e-5)  # the amplitude search's 1e-5


@pytest.mark.parametrize("amplitude", [0.1, 0.15])
# Not lqr: it renders 500 N m/g at 20 m/s, so a 0.1 g loop needs 50 N m, beyond its
# supply voltage (which also sets its gains); its small-amplitude weave is checked above.
@pytest.mark.parametrize("design", ["fws-column", "emulation", "feel-emulation", "feel-lqr"])
@pytest.mark.parametrize("v", [20.0, 30.0])
def test_weave_at_and_beyond_01g_equals_the_closed_forms(
    design: str, v: float, amplitude: float
) -> None:
    # At 0.1 g the 0.1 g metrics sit at the loop's tip (the tip formulas), at 0.15 g on
    # its branches: both are the mean-curve values of the closed forms. The 0.1 g slope
    # is where the finite-angle geometry shows first (a cubic term of the mean curve
    # enters its slope three times over): at 11 m/s (1.75° of rear steer at 0.1 g) the
    # emulation's 0.1 g slope is 1.2 % below its 0 g slope; at 20 and 30 m/s (below
    # 0.8°) the geometry is linear to 0.3 % and the closed forms hold to 1 %.
    res = _linear_weave(design, WIDE, v, amplitude)
    system = "sbw" if machine_setup(design, WIDE, v).steering == "sbw" else design
    T, G = _angle_imposed(design, v, 2 * math.pi * 0.2, system, WIDE)
    want, scale = _closed_forms(T, G, amplitude), _scales(T, G, amplitude)
    for m in WEAVE_METRICS:
        got = res.metrics[m.name]
        size = max(abs(want[m.name]), scale[m.name])
        assert got == pytest.approx(want[m.name], abs=1e-2 * size), m.name


@pytest.mark.parametrize("design", ["emulation", "feel-emulation"])
def test_tip_formulas_continue_the_branch_average(design: str) -> None:
    # At 0.1 g the 0.1 g metrics come from the expansion about the loop's tip, at 0.1005 g
    # from the two branches: a 0.5 % larger loop changes them by O(0.5 % x the loop's
    # nonlinearity), so both must agree to 1e-3 (a dropped a⃛ term costs 8 % here).
    tip = weave_test(design, REF, 11.0, amplitude=0.1)
    branch = weave_test(design, REF, 11.0, amplitude=0.1005)
    for name in ("torque_at_01g", "torque_gradient_01g"):
        assert tip.metrics[name] == pytest.approx(branch.metrics[name], rel=1e-3), name


@pytest.mark.parametrize(
    ("options", "system"),
    [
        ({"tyre": "linear", "actuator": "servo", "inductance": False}, "sbw-actuator"),
        ({"tyre": "linear", "actuator": "ideal", "inductance": True}, "sbw-full"),
    ],
)
@pytest.mark.parametrize("design", ["emulation", "feel-lqr"])
def test_weave_with_servo_or_inductance_equals_its_linear_model(
    options: dict[str, object], system: str, design: str
) -> None:
    res = weave_test(design, WIDE, 11.0, amplitude=0.01, **options)  # type: ignore[arg-type]
    want = _closed_forms(*_angle_imposed(design, 11.0, 2 * math.pi * 0.2, system), 0.01)
    for name in (
        "torque_gradient_0g",
        "torque_at_0g",
        "steering_sensitivity_0g",
        "torque_deadband",
    ):
        assert res.metrics[name] == pytest.approx(want[name], rel=1e-2), name


def test_magic_tyre_weave_reaches_its_amplitude_and_flattens_the_loop() -> None:
    lin = weave_test("fws-column", REF, 11.0, amplitude=0.4, tyre="linear")
    mag = weave_test("fws-column", REF, 11.0, amplitude=0.4, tyre="magic")
    assert mag.peak == pytest.approx(0.4, rel=2e-5)
    # the saturating tyre needs more hand-wheel angle for the same peak a_y
    assert mag.theta_amplitude > 1.02 * lin.theta_amplitude
    assert mag.metrics["steering_sensitivity_0g"] == pytest.approx(
        lin.metrics["steering_sensitivity_0g"], rel=0.1
    )


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"frequency": 0.0}, ParameterError, "frequency = 0.0 Hz"),
        ({"frequency": 6.0}, ParameterError, "frequency = 6.0 Hz is not allowed"),
        ({"amplitude": -0.1}, ParameterError, "amplitude = -0.1 g"),
        ({"amplitude": 0.95}, ParameterError, "allowed: in (0, 0.9] g"),
        ({"samples_per_period": 10}, ParameterError, "samples_per_period = 10"),
        ({"tyre": "brush"}, ParameterError, "tyre = 'brush' is unknown"),
        ({"actuator": "hydraulic"}, ParameterError, "actuator = 'hydraulic' is unknown"),
        ({"amplitude": 0.85, "speed": 20.0}, SimulationError, "cannot be reached"),
    ],
)
def test_weave_bad_input(kwargs: dict[str, object], error: type[Exception], message: str) -> None:
    speed = kwargs.pop("speed", 11.0)
    with pytest.raises(error) as exc:
        weave_test("emulation", REF, speed, **kwargs)  # type: ignore[arg-type]
    assert message in str(exc.value)


def test_unknown_design_is_refused() -> None:
    with pytest.raises(ParameterError, match="design = 'sbw' is unknown; allowed: fws-column"):
        weave_test("sbw", REF, 11.0)


# ----------------------------------------------------------------- the lane change
def test_path_geometry() -> None:
    path = LaneChangePath()
    # at low speed the standard's sections: ends at 15, 45, 70, 95, 110 m
    np.testing.assert_allclose(path.sections(5.0), [15.0, 45.0, 70.0, 95.0, 110.0], rtol=1e-15)
    X = np.array([0.0, 15.0, 30.0, 45.0, 57.5, 70.0, 82.5, 95.0, 110.0])
    want = [0.0, 0.0, 1.75, 3.5, 3.5, 3.5, 1.75, 0.0, 0.0]  # raised cosines: half way = Y/2
    np.testing.assert_allclose(path.reference(X, 5.0), want, rtol=0, atol=1e-12)
    # above the sizing speed the nominal peak (π² Y v² / (2 L²) of the 25 m change) stays
    v_s = 25.0 * math.sqrt(2 * 0.2 * GRAVITY / (math.pi**2 * 3.5))
    assert path.scale(0.99 * v_s) == 1.0
    assert path.scale(2 * v_s) == pytest.approx(2.0, rel=1e-12)
    for v in (11.0, 20.0, 30.0):
        assert path.nominal_lateral_acceleration(v) == pytest.approx(0.2, rel=1e-12)
        # the centre line's curvature driven at v, by finite differences of the path
        x = np.linspace(0.0, path.sections(v)[-1], 200001)
        y = path.reference(x, v)
        curv = np.gradient(np.gradient(y, x), x)
        assert np.max(np.abs(curv)) * v**2 / GRAVITY == pytest.approx(0.2, rel=1e-3)


def test_preview_law_is_the_least_squares_preview() -> None:
    # MacAdam's optimal preview with uniform weighting: θ* minimises the summed squared
    # previewed error Σ_j (f_j − y_j(z) − Γ_j θ)². Γ_j and the free responses y_j(z) are
    # integrated here with solve_ivp from the linear chassis, independently of expm.
    setup = machine_setup("emulation", REF, 11.0, actuator="ideal")
    eta, weights, k = _internal_model(setup, 2.0)
    bic = linearize("bicycle", 11.0, REF)
    v = 11.0
    F = np.zeros((4, 4))
    F[:2, :2] = bic.A
    F[2] = [v, 0, 0, v]
    F[3, 1] = 1.0
    g = np.concatenate([-bic.B[:, 1] / REF.i_S, [0, 0]])  # δ_R = −θ/i_S (iso)
    rng = np.random.default_rng(7)
    z0 = rng.normal(size=4) * [0.01, 0.05, 0.5, 0.02]
    f = rng.normal(size=eta.size)

    def run(x0: np.ndarray, theta: float) -> np.ndarray:
        sol = solve_ivp(
            lambda t, x: F @ x + g * theta, (0, eta[-1]), x0, t_eval=eta, rtol=1e-12, atol=1e-14
        )
        return np.asarray(sol.y[2], dtype=float)

    gamma = run(np.zeros(4), 1.0)
    free = run(z0, 0.0)
    best = np.linalg.lstsq(gamma[:, None], f - free, rcond=None)[0][0]
    assert weights @ f - k @ z0 == pytest.approx(best, rel=1e-8)  # integration tolerance


@pytest.fixture(scope="module")
def lanes():  # type: ignore[no-untyped-def]
    return {d: lane_change(d, REF, 11.0) for d in ("fws-column", "feel-emulation", "lqr")}


def test_lane_change_metrics_follow_from_the_series(lanes) -> None:  # type: ignore[no-untyped-def]
    for name, res in lanes.items():
        s = res.signals
        on = s["X"] <= res.path.sections(11.0)[-1]
        err = s["Y"][on] - res.path.reference(s["X"][on], 11.0)
        np.testing.assert_allclose(s["error"][on], err, rtol=0, atol=1e-12)
        assert res.metrics["path_error_max"] == pytest.approx(np.max(np.abs(err)), rel=1e-12)
        # the RMS over time: uniform grid, so the sample RMS agrees to O(1/N)
        assert res.metrics["path_error_rms"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=2e-3)
        assert res.metrics["peak_hand_wheel_torque"] == pytest.approx(
            np.max(np.abs(s["tau_D"][on])), rel=1e-12
        )
        assert set(res.metrics) == {m.name for m in LANE_CHANGE_METRICS}, name
        if res.metrics["time_in_saturation"] == 0.0:
            # without a limit acting, the driver brings the machine back onto the centre
            # line within the run-out, heading straight (the LQR design, in its current
            # limit for 6 s, is still 0.5 m off: a finding, not checked here)
            assert abs(s["Y"][-1]) < 0.2 and abs(s["psi"][-1]) < 0.02, name
    assert lanes["fws-column"].metrics["peak_voltage"] is None


def test_lane_change_saturation_times(lanes) -> None:  # type: ignore[no-untyped-def]
    quiet, busy = lanes["feel-emulation"], lanes["lqr"]
    assert quiet.metrics["time_in_saturation"] == 0.0
    # the LQR design's stiff rendered torque runs the drive into its current limit
    assert busy.saturation["current"] > 1.0
    assert busy.metrics["time_in_saturation"] >= busy.saturation["current"]
    assert busy.metrics["peak_current"] <= REF.I_max * (1 + 1e-6)
    s = busy.signals
    dt = s.t[1] - s.t[0]
    on = (s["sat_current"] > SATURATION_KNEE) & (s["X"] <= busy.path.sections(11.0)[-1])
    assert busy.saturation["current"] == pytest.approx(on.sum() * dt, abs=2 * dt)


def test_lane_change_bad_input() -> None:
    with pytest.raises(ParameterError, match=r"preview_time = 0\.0 s"):
        PreviewDriver(preview_time=0.0)
    with pytest.raises(ParameterError, match="too short"):
        lane_change("emulation", REF, 11.0, driver=PreviewDriver(preview_time=1e-4))
    with pytest.raises(ParameterError, match="lengths has 3 entries"):
        LaneChangePath(lengths=(1.0, 2.0, 3.0))
    with pytest.raises(ParameterError, match="offset"):
        LaneChangePath(offset=-1.0)
