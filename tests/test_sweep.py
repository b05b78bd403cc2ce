"""The speed-sweep study (``rwsteer.studies.speed_sweep``) against independent computations.

Every metric of the table is recomputed here from scratch, never from the study's own
intermediate arrays: the plants come from :func:`rwsteer.models.linearize` one speed at
a time (the study uses the batched :func:`linearize_sweep`), the closed loops are built
as ``A − B_u K`` with the design's gain, and the references are

* closed forms of the steady state (the textbook front-steered torque gradient
  :func:`front_torque_gradient`, its rear-steered counterpart derived below, and the
  steering sensitivity from :func:`lateral_acceleration_gain`);
* the DC gain ``−C A⁻¹ B`` of the closed loop;
* python-control: ``step_info`` (settling time, overshoot), ``step_response`` (peak
  voltage and current), ``damp`` (damping ratios, natural frequencies);
* :meth:`PoleRegion.contains` on perturbed plants rebuilt with changed cornering
  stiffnesses (robustness);
* ``scipy.linalg.expm`` and a plain loop for the batched response kernels.

Derivations used below (steady state, ``a_y = v r``, linear tyres)
-------------------------------------------------------------------
Yaw and lateral balance give the axle forces ``F_F = m a_y b / l``, ``F_R = m a_y a / l``.

* Front-steered mechanical column: ``0 = τ_D − t F_F / i_ST`` (aligning moment through the
  torque ratio), so ``τ_D / a_y = t m b / (l i_ST)`` — :func:`front_torque_gradient`.
  With ``δ_F = θ / i_S`` and ``a_y = G_F δ_F`` (``G_F`` = ``lateral_acceleration_gain``
  for the front axle), ``a_y / θ = G_F / i_S``.
* Rear-steered mechanical column (ISO convention ``δ_R = −θ / i_S``): the kingpin moment
  ``−t F_R`` reaches the hand wheel as ``(−t F_R)(−1) / i_ST``, so
  ``0 = τ_D + t F_R / i_ST`` and ``τ_D / a_y = −t m a / (l i_ST)`` (the column pulls into
  the turn: a negative gradient). ``a_y / θ = −G_R / i_S`` with ``G_R = −G_F``.
* Steer-by-wire: the rear actuator is ideal, ``δ_R = −φ / (i_H i_S) = −θ / i_S``, so the
  map from hand-wheel angle to lateral acceleration is the rear-steered one whatever the
  controller: ``a_y / θ = −G_R / i_S``.

Steering sensitivity in g per 100° is ``(a_y / θ) / g · (100 π / 180)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rwsteer.design import DEFAULT_REGION, PoleRegion
from rwsteer.models import ParameterError, Parameters, linearize
from rwsteer.models.handling import (
    front_torque_gradient,
    lateral_acceleration_gain,
    understeer_gradient,
)
from rwsteer.models.parameters import GRAVITY
from rwsteer.studies import DESIGNS, METRICS, SweepResult, speed_sweep
from rwsteer.studies.response import expm_batched, propagate_steps

from .strategies import physical_parameters

FloatArray = NDArray[np.float64]

REF = Parameters.reference()
# Coarse grid over the default range: crosses the front-steered flutter onset (~25 m/s),
# the loss of stability of the fixed-damping emulation law, and both ends of 1-40 m/s.
SPEEDS = np.array([1.0, 3.0, 5.5, 8.0, 11.0, 14.0, 18.0, 22.0, 26.0, 30.0, 35.0, 40.0])
COLUMNS = ("fws-column", "rws-column")
HUNDRED_DEG = math.radians(100.0)
EPS = float(np.finfo(float).eps)

# The study's step responses: 1500 exact ZOH steps over a horizon of 8 time constants
# of the slowest mode, clipped to 2-120 s (documented in rwsteer.studies.sweep).
STEP_SAMPLES = 1500
FINE = 10  # the independent check uses a 10x finer grid on the same horizon


@pytest.fixture(scope="module")
def result() -> SweepResult:
    return speed_sweep(REF, SPEEDS)


# ---------------------------------------------------------------------- helpers
def plant(name: str, v: float, p: Parameters = REF) -> Any:
    """Linear plant of a design at one speed, from the single-point linearisation."""
    return linearize(name if name in COLUMNS else "sbw", v, p)


def closed_loop(model: Any, K: FloatArray | None) -> tuple[FloatArray, FloatArray]:
    """``A − B_u K`` (mechanical columns: ``A``) and the hand-wheel torque column."""
    B_tau = np.array(model.B[:, model.inputs.index("tau_D")])
    if K is None:
        return np.array(model.A), B_tau
    B_u = model.B[:, model.inputs.index("u")]
    return np.array(model.A - np.outer(B_u, K)), B_tau


def output_row(model: Any, name: str, K: FloatArray | None) -> tuple[FloatArray, float]:
    """Row ``c`` and torque feed-through ``d`` of an output under ``u = −K x``.

    ``y = C x + D_u u + D_τ τ = (C − D_u K) x + D_τ τ``.
    """
    j = model.outputs.index(name)
    c = np.array(model.C[j], dtype=float)
    if K is not None:
        c = c - model.D[j, model.inputs.index("u")] * K
    return c, float(model.D[j, model.inputs.index("tau_D")])


def angle_row(model: Any, p: Parameters) -> FloatArray:
    """Hand-wheel angle ``θ`` as a row on the state (``θ = φ / i_H`` for steer-by-wire)."""
    c = np.zeros(len(model.states))
    if "theta" in model.states:
        c[model.states.index("theta")] = 1.0
    else:
        c[model.states.index("phi")] = 1.0 / p.i_H
    return c


def effort_rows(model: Any, K: FloatArray, p: Parameters) -> FloatArray:
    """Rows of ``u = −K x`` and ``i = (u − K_B φ̇) / R`` (reduced motor model)."""
    c_i = -K / p.R
    c_i = c_i.copy()
    c_i[model.states.index("phi_dot")] -= p.K_B / p.R
    return np.vstack([-K, c_i])


def horizon(A: FloatArray) -> float:
    """The study's documented step-response horizon: 8 slowest time constants, 2-120 s."""
    decay = -float(np.linalg.eigvals(A).real.max())
    return float(np.clip(8.0 / decay, 2.0, 120.0))


def gain(result: SweepResult, name: str, k: int) -> FloatArray | None:
    K = result.designs[name].K
    return None if K is None else np.asarray(K[k], dtype=float)


def sampled_peak_bound(t: FloatArray, y: FloatArray, h_coarse: float) -> float:
    """Bound on the difference between the sampled maxima of ``|y|`` on two grids.

    The maximum of a smooth signal lies within half a step of a sample, where it differs
    from the true maximum by at most ``max|ÿ| (h/2)² / 2``; both grids share their end
    points. ``max|ÿ|`` is estimated by second differences on the fine grid, with a 50 %
    margin for the estimate, plus 1e-12 relative for rounding.
    """
    h_fine = float(t[1] - t[0])
    ydd = np.abs(np.diff(y, 2)) / h_fine**2
    return 1.5 * float(ydd.max()) * (h_coarse**2 + h_fine**2) / 8.0 + 1e-12 * float(np.abs(y).max())


def step_outputs(sys: Any, T: FloatArray) -> FloatArray:
    """Step response of a single-input ``control.StateSpace`` as ``(p, len(T))``."""
    resp = control.step_response(sys, T)
    y = np.asarray(resp.outputs, dtype=float)
    return y.reshape(sys.noutputs, len(T))


# ---------------------------------------------------------------------- steady state
def test_dc_gains_match_closed_loop_dc_gain(result: SweepResult) -> None:
    """Steady-state metrics equal ``−C A⁻¹ B`` of the independently built closed loop."""
    for name in DESIGNS:
        m = result.designs[name].metrics
        for k, v in enumerate(SPEEDS):
            model = plant(name, float(v))
            K = gain(result, name, k)
            A, B = closed_loop(model, K)
            x_ss = -np.linalg.solve(A, B)
            c_r, d_r = output_row(model, "r", K)
            c_ay, d_ay = output_row(model, "a_y", K)
            r_ss = c_r @ x_ss + d_r
            ay_ss = c_ay @ x_ss + d_ay
            th_ss = angle_row(model, REF) @ x_ss
            # Both sides solve the same 4x4 system (LU) from the same CasADi expressions;
            # the difference is bounded by a few eps times cond(A) (up to ~2e6 here, LQR).
            tol = max(1e-10, 1e3 * EPS * float(np.linalg.cond(A)))
            ctx = f"{name} at {v} m/s"
            assert m["yaw_rate_per_torque"][k] == pytest.approx(r_ss, rel=tol), ctx
            assert m["angle_per_torque"][k] == pytest.approx(th_ss, rel=tol), ctx
            assert m["torque_gradient"][k] == pytest.approx(GRAVITY / ay_ss, rel=tol), ctx
            assert m["on_centre_stiffness"][k] == pytest.approx(1.0 / th_ss, rel=tol), ctx
            sens = ay_ss / th_ss / GRAVITY * HUNDRED_DEG
            assert m["steering_sensitivity"][k] == pytest.approx(sens, rel=tol), ctx


def rear_torque_gradient(p: Parameters) -> float:
    """``−t m a g / (l i_ST)`` [N m/g]: rear-steered mechanical column (module docstring)."""
    return -p.t * p.m * p.a * GRAVITY / ((p.a + p.b) * p.i_ST)


def sensitivity_closed_form(p: Parameters, v: float, name: str) -> float:
    """Steering sensitivity [g/100°] from the steady-state lateral-acceleration gain."""
    if name == "fws-column":
        ay_per_theta = lateral_acceleration_gain(p, v, "front") / p.i_S
    else:  # rear steering, ISO: δ_R = −θ / i_S (column and ideal steer-by-wire actuator)
        ay_per_theta = -lateral_acceleration_gain(p, v, "rear") / p.i_S
    return ay_per_theta / GRAVITY * HUNDRED_DEG


def test_column_feel_matches_textbook_closed_forms(result: SweepResult) -> None:
    """Torque gradient, on-centre stiffness and yaw gain of both columns in closed form."""
    fws = result.designs["fws-column"].metrics
    rws = result.designs["rws-column"].metrics
    wheelbase = REF.a + REF.b
    for k, v in enumerate(SPEEDS):
        # Closed forms vs a 4x4 solve: rounding only (cond(A) <= ~2e5 for the columns).
        tol = 1e-9
        tg_f = front_torque_gradient(REF)
        assert fws["torque_gradient"][k] == pytest.approx(tg_f, rel=tol)
        tg_r = rear_torque_gradient(REF)
        assert rws["torque_gradient"][k] == pytest.approx(tg_r, rel=tol)
        # τ/θ = (τ/a_y)(a_y/θ); r/τ = (a_y/τ)/v.
        g_f = lateral_acceleration_gain(REF, float(v), "front")
        assert fws["on_centre_stiffness"][k] == pytest.approx(
            tg_f / GRAVITY * g_f / REF.i_S, rel=tol
        )
        r_per_tau = wheelbase * REF.i_ST / (REF.t * REF.m * REF.b * v)
        assert fws["yaw_rate_per_torque"][k] == pytest.approx(r_per_tau, rel=tol)
        r_per_tau_rear = -wheelbase * REF.i_ST / (REF.t * REF.m * REF.a * v)
        assert rws["yaw_rate_per_torque"][k] == pytest.approx(r_per_tau_rear, rel=tol)


def test_steering_sensitivity_closed_form_for_every_design(result: SweepResult) -> None:
    """``a_y/θ`` is the chassis' steady-state gain over ``i_S`` for columns and SBW alike."""
    for name in DESIGNS:
        sens = result.designs[name].metrics["steering_sensitivity"]
        expected = [sensitivity_closed_form(REF, float(v), name) for v in SPEEDS]
        # Rounding only: the closed form is exact, the study solves a 4x4 system.
        np.testing.assert_allclose(sens, expected, rtol=1e-9, err_msg=name)


@settings(max_examples=25, deadline=None)
@given(p=physical_parameters())
def test_column_feel_closed_forms_on_random_machines(p: Parameters) -> None:
    """The closed forms hold for any physical machine and speed (off the critical speed)."""
    speeds = np.array([2.0, 7.0, 15.0, 30.0])
    wheelbase = p.a + p.b
    # Near the critical speed of an oversteering machine the steady state is singular.
    assume(all(abs(wheelbase + understeer_gradient(p) * v * v) > 0.05 * wheelbase for v in speeds))
    res = speed_sweep(p, speeds, designs=["fws-column", "rws-column", "emulation"])
    for name in ("fws-column", "rws-column", "emulation"):
        d = res.designs[name]
        cond = np.linalg.cond(d.A_cl)
        # Rounding of the 4x4 steady-state solve: a few eps times cond(A) per point.
        tol = np.maximum(1e-9, 1e3 * EPS * cond)
        sens = [sensitivity_closed_form(p, float(v), name) for v in speeds]
        assert np.all(np.abs(d.metrics["steering_sensitivity"] / sens - 1.0) <= tol), name
    fws = res.designs["fws-column"].metrics["torque_gradient"]
    rws = res.designs["rws-column"].metrics["torque_gradient"]
    tol_f = np.maximum(1e-9, 1e3 * EPS * np.linalg.cond(res.designs["fws-column"].A_cl))
    tol_r = np.maximum(1e-9, 1e3 * EPS * np.linalg.cond(res.designs["rws-column"].A_cl))
    assert np.all(np.abs(fws / front_torque_gradient(p) - 1.0) <= tol_f)
    assert np.all(np.abs(rws / rear_torque_gradient(p) - 1.0) <= tol_r)
    # feel error of the rear-steered column in closed form: (−a/b − 1)·100 %. The ratio
    # of two gradients within tol each is within ~2 tol; the ratio is negative, so
    # |ratio − 1| > |ratio| and the relative error of the difference is smaller still.
    np.testing.assert_allclose(
        res.designs["rws-column"].metrics["feel_error"],
        (-p.a / p.b - 1.0) * 100.0,
        rtol=float(np.max(np.maximum(tol_f, tol_r))) * 4,
    )


# ---------------------------------------------------------------------- modal metrics
def test_modal_metrics_match_control_damp(result: SweepResult) -> None:
    """Spectral abscissa, minimum damping ratio and its frequency against ``control.damp``."""
    for name in DESIGNS:
        m = result.designs[name].metrics
        for k, v in enumerate(SPEEDS):
            model = plant(name, float(v))
            A, B = closed_loop(model, gain(result, name, k))
            wn, zeta, poles = control.damp(
                control.ss(A, B[:, None], np.eye(len(B)), 0), doprint=False
            )
            # Eigenvalues of 4x4 matrices from two evaluations of the same expressions:
            # agreement to ~1e-12 relative to the largest pole (up to ~450 1/s).
            atol = 1e-11 * float(np.abs(poles).max())
            ctx = f"{name} at {v} m/s"
            assert m["spectral_abscissa"][k] == pytest.approx(poles.real.max(), abs=atol), ctx
            assert m["min_damping_ratio"][k] == pytest.approx(zeta.min(), abs=1e-9), ctx
            # ties (e.g. several real poles, all ζ = 1) allow any least-damped mode
            tied = np.abs(zeta - zeta.min()) <= 1e-9
            assert np.min(np.abs(wn[tied] - m["least_damped_frequency"][k])) <= atol + 1e-9, ctx
            # the stored poles are the same set (sorted least stable first)
            stored = result.designs[name].poles[k]
            assert stored[0].real == pytest.approx(poles.real.max(), abs=atol)
            for z in poles:
                assert np.min(np.abs(stored - z)) <= atol, ctx


def test_in_region_matches_pole_region_contains(result: SweepResult) -> None:
    """``in_region`` is :meth:`PoleRegion.contains` of the independently computed poles."""
    region = result.region
    checked = 0
    for name in DESIGNS:
        flags = result.designs[name].metrics["in_region"]
        assert flags.dtype == np.bool_
        for k, v in enumerate(SPEEDS):
            A, _ = closed_loop(plant(name, float(v)), gain(result, name, k))
            ev = np.linalg.eigvals(A)
            # Poles on the boundary (the optimal damping puts them there by design) are
            # decided by rounding; only decide points clear of it by 1e-7 1/s.
            if abs(region.margin(ev)) < 1e-7:
                continue
            assert bool(flags[k]) == region.contains(ev), f"{name} at {v} m/s"
            checked += 1
    # only the designs whose damping is the smallest reaching the region may be skipped
    on_boundary = ("optimal-damping", "feel-emulation")
    assert checked >= len(SPEEDS) * (len(DESIGNS) - len(on_boundary))


def test_optimal_damping_is_in_region_everywhere_on_this_machine(result: SweepResult) -> None:
    """On the reference machine d*(v) reaches the default region at every grid speed."""
    d = result.designs["optimal-damping"]
    assert result.schedule is not None
    assert np.all(result.schedule.feasible)
    assert np.all(d.metrics["in_region"])
    # its least-damped mode sits on the damping boundary (within the root-finder's 1e-6)
    np.testing.assert_allclose(
        d.metrics["min_damping_ratio"], result.region.damping_ratio, atol=1e-6
    )


# ---------------------------------------------------------------------- step responses
@dataclass(frozen=True)
class Responses:
    """Independent step responses of one stable closed loop (outputs ``r, u, i``).

    ``coarse``: python-control's ``step_response`` on the study's grid (1500 steps over
    the documented horizon). ``fine``: the modal solution on a 10x finer grid.
    Mechanical columns have only the ``r`` output.
    """

    sys: Any
    horizon: float
    T: FloatArray
    Y: FloatArray
    T_fine: FloatArray
    Y_fine: FloatArray
    dc: FloatArray
    tail: FloatArray


def modal_step(A: FloatArray, B: FloatArray, C: FloatArray, T: FloatArray) -> FloatArray:
    """``y(t) = C V diag((e^{λt} − 1)/λ) V⁻¹ B`` for a diagonalisable, nonsingular ``A``.

    An independent exact solution (no discretisation), vectorised over ``t``.
    """
    lam, V = np.linalg.eig(A)
    w = np.linalg.solve(V, B.astype(complex))
    modes = np.expm1(np.outer(T, lam)) / lam * w  # (T, n)
    return np.asarray(np.real((C @ V) @ modes.T), dtype=float)


def modal_tail(A: FloatArray, B: FloatArray, C: FloatArray, t: float) -> FloatArray:
    """Bound on ``|y(t) − y(∞)|`` per output: ``Σ_i |(C V)_i w_i / λ_i| e^{Re λ_i t}``."""
    lam, V = np.linalg.eig(A)
    w = np.linalg.solve(V, B.astype(complex))
    amp = np.abs((C @ V) * (w / lam)[None, :])  # (outputs, modes)
    return np.asarray(amp @ np.exp(lam.real * t), dtype=float)


@pytest.fixture(scope="module")
def responses(result: SweepResult) -> dict[tuple[str, int], Responses]:
    out = {}
    for name in DESIGNS:
        for k, v in enumerate(SPEEDS):
            model = plant(name, float(v))
            K = gain(result, name, k)
            A, B = closed_loop(model, K)
            if np.linalg.eigvals(A).real.max() >= 0:
                continue
            c_r, _ = output_row(model, "r", K)
            C = c_r[None, :] if K is None else np.vstack([c_r, effort_rows(model, K, REF)])
            sys = control.ss(A, B[:, None], C, np.zeros((C.shape[0], 1)))
            H = horizon(A)
            T = np.linspace(0.0, H, STEP_SAMPLES + 1)
            T_fine = np.linspace(0.0, H, FINE * STEP_SAMPLES + 1)
            out[name, k] = Responses(
                sys=sys,
                horizon=H,
                T=T,
                Y=step_outputs(sys, T),
                T_fine=T_fine,
                Y_fine=modal_step(A, B, C, T_fine),
                dc=np.asarray(sys.dcgain(), dtype=float).reshape(-1),
                tail=modal_tail(A, B, C, H),
            )
    return out


def test_modal_reference_agrees_with_python_control(
    responses: dict[tuple[str, int], Responses],
) -> None:
    """The fine-grid reference equals python-control's response at the common samples."""
    assert len(responses) >= 40  # most of the 72 (design, speed) points are stable
    for key, rsp in responses.items():
        for row in range(rsp.Y.shape[0]):
            scale = float(np.abs(rsp.Y[row]).max())
            # two exact solutions; rounding amplified by cond(V) of the modal basis
            np.testing.assert_allclose(
                rsp.Y_fine[row, ::FINE], rsp.Y[row], atol=1e-8 * scale, err_msg=str(key)
            )
            # after 8 time constants the slowest mode is down to e^-8 ≈ 3e-4 of its
            # amplitude, which may be many times the final value: what is left is
            # bounded by the modal tail (5 % slack for the rounding of the modal basis)
            err = abs(rsp.Y[row, -1] - rsp.dc[row])
            assert err <= 1.05 * rsp.tail[row] + 1e-9 * scale, (key, row, err, rsp.tail[row])


def test_unstable_loops_have_no_step_metrics(
    result: SweepResult, responses: dict[tuple[str, int], Responses]
) -> None:
    unstable = 0
    for name in DESIGNS:
        m = result.designs[name].metrics
        for k in range(SPEEDS.size):
            if (name, k) in responses:
                assert math.isfinite(m["settling_time"][k]), (name, k)
                continue
            unstable += 1
            assert m["spectral_abscissa"][k] >= 0
            for key in ("settling_time", "overshoot", "peak_voltage", "peak_current"):
                assert math.isnan(m[key][k]), f"{key} of unstable {name} at {SPEEDS[k]} m/s"
            assert math.isnan(m["within_supply"][k])
    assert unstable >= 12  # rws-column everywhere at least


def test_settling_time_and_overshoot_match_step_info(
    result: SweepResult, responses: dict[tuple[str, int], Responses]
) -> None:
    """Yaw-rate settling time (2 %) and overshoot against ``control.step_info``.

    Two references: python-control's response on the study's own time grid (the same
    samples, so the same numbers up to one grid step for the settling time, whose last
    sample outside the band may flip with rounding; overshoot to 1e-6 %-points), and the
    modal solution on a 10x finer grid (settling time within one coarse plus one fine
    step, the resolution of the study; overshoot within :func:`sampled_peak_bound`).
    """
    for (name, k), rsp in responses.items():
        m = result.designs[name].metrics
        ctx = f"{name} at {SPEEDS[k]} m/s"
        h = rsp.horizon / STEP_SAMPLES
        r_final = float(rsp.dc[0])
        same = control.step_info(rsp.Y[0], rsp.T, yfinal=r_final, SettlingTimeThreshold=0.02)
        assert m["settling_time"][k] == pytest.approx(same["SettlingTime"], abs=h * 1.0001), ctx
        assert m["overshoot"][k] == pytest.approx(same["Overshoot"], abs=1e-6), ctx
        fine = control.step_info(
            rsp.Y_fine[0], rsp.T_fine, yfinal=r_final, SettlingTimeThreshold=0.02
        )
        assert m["settling_time"][k] == pytest.approx(
            fine["SettlingTime"], abs=(h + h / FINE) * 1.0001
        ), ctx
        bound = 100.0 * sampled_peak_bound(rsp.T_fine, rsp.Y_fine[0], h) / abs(r_final)
        assert m["overshoot"][k] == pytest.approx(fine["Overshoot"], abs=bound + 1e-9), ctx


def test_peak_voltage_and_current_match_step_response(
    result: SweepResult, responses: dict[tuple[str, int], Responses]
) -> None:
    """Peak ``|u|`` and ``|i|`` of the torque step against python-control's step response."""
    amp = result.step_torque
    for name in COLUMNS:  # no motor: effort undefined
        m = result.designs[name].metrics
        assert np.all(np.isnan(m["peak_voltage"])) and np.all(np.isnan(m["peak_current"]))
        assert np.all(np.isnan(m["within_supply"]))
    for k, v in enumerate(SPEEDS):  # the current row is the plant's own current output
        model = plant("lqr", float(v))
        K = gain(result, "lqr", k)
        assert K is not None
        c_i, d_i = output_row(model, "i", K)
        row = effort_rows(model, K, REF)[1]
        np.testing.assert_allclose(row, c_i, rtol=0, atol=1e-12 * np.abs(row).max())
        assert d_i == 0.0
    for (name, k), rsp in responses.items():
        if name in COLUMNS:
            continue
        m = result.designs[name].metrics
        ctx = f"{name} at {SPEEDS[k]} m/s"
        h = rsp.horizon / STEP_SAMPLES
        for row, key in ((1, "peak_voltage"), (2, "peak_current")):
            # same samples, both exact for a step: rounding only
            coarse = amp * float(np.abs(rsp.Y[row]).max())
            assert m[key][k] == pytest.approx(coarse, rel=1e-8), ctx
            y = amp * np.abs(rsp.Y_fine[row])
            bound = sampled_peak_bound(rsp.T_fine, y, h)
            assert m[key][k] == pytest.approx(float(y.max()), abs=bound), ctx
        assert bool(m["within_supply"][k]) == (m["peak_voltage"][k] <= REF.U_max), ctx


def test_effort_scales_with_step_torque_and_checks_the_supply() -> None:
    """Effort is linear in the torque step; ``within_supply`` compares with ``U_max``."""
    designs = ["emulation", "optimal-damping"]
    speeds = SPEEDS[:8]
    unit = speed_sweep(REF, speeds, designs=designs)
    # optimal-damping needs 0.14-0.36 V per N m here: 40 N m straddles the 12 V supply
    big = speed_sweep(REF, speeds, designs=designs, step_torque=40.0)
    supply: list[bool] = []
    for name in designs:
        for key in ("peak_voltage", "peak_current"):
            # the responses are linear in the step: rounding only
            np.testing.assert_allclose(
                big.metric(name, key), 40.0 * unit.metric(name, key), rtol=1e-12
            )
        for key in ("settling_time", "overshoot", "yaw_rate_per_torque"):
            np.testing.assert_allclose(big.metric(name, key), unit.metric(name, key), rtol=1e-12)
        pv = big.metric(name, "peak_voltage")
        ok = np.isfinite(pv)
        np.testing.assert_array_equal(big.metric(name, "within_supply")[ok], pv[ok] <= REF.U_max)
        supply.extend(bool(x) for x in big.metric(name, "within_supply")[ok])
    assert True in supply and False in supply  # both outcomes exercised


def test_step_data_for_figures(result: SweepResult) -> None:
    """Kept step responses: nearest grid speeds, starting at rest, matching python-control."""
    st_ = result.steps
    expected = sorted({float(SPEEDS[np.argmin(np.abs(SPEEDS - s))]) for s in (5, 11, 20, 30)})
    np.testing.assert_array_equal(st_.speeds, expected)
    assert set(st_.y) == set(DESIGNS)
    for j, v in enumerate(st_.speeds):
        k = int(np.argmin(np.abs(SPEEDS - v)))
        assert SPEEDS[k] == v
        t = st_.t[j]
        for name in DESIGNS:
            y = st_.y[name][j]
            assert y.shape == (t.size, 6)
            np.testing.assert_array_equal(y[0], 0.0)  # from rest
            model = plant(name, float(v))
            K = gain(result, name, k)
            A, B = closed_loop(model, K)
            c_r, _ = output_row(model, "r", K)
            C = np.vstack([c_r, angle_row(model, REF)])
            ref = step_outputs(control.ss(A, B[:, None], C, np.zeros((2, 1))), t)
            # exact discretisations of the same step; unstable loops grow, hence relative
            # to the largest value of the signal
            for col, row in ((1, 0), (2, 1)):
                scale = float(np.abs(ref[row]).max())
                np.testing.assert_allclose(y[:, col], ref[row], atol=1e-8 * scale, err_msg=name)


# ---------------------------------------------------------------------- robustness
def perimeter_in_region(
    name: str, v: float, K: FloatArray | None, delta: float, region: PoleRegion, tol: float
) -> list[bool]:
    """Region membership of the plant with ``C_F (1 ± δ), C_R (1 ± δ)`` on the box perimeter
    (corners and edge midpoints), the controller unchanged."""
    out = []
    for sf in (-1, 0, 1):
        for sr in (-1, 0, 1):
            if sf == sr == 0:
                continue
            p = REF.replace(C_F=REF.C_F * (1 + sf * delta), C_R=REF.C_R * (1 + sr * delta))
            A, _ = closed_loop(plant(name, v, p), K)
            out.append(region.contains(np.linalg.eigvals(A), tol=tol))
    return out


def test_robustness_margin_against_rebuilt_plants(result: SweepResult) -> None:
    """At the reported δ every perimeter plant is in the region; at δ + 2 %-points one is not."""
    region = result.region
    limit = 100.0 * result.robustness_max
    for name in DESIGNS:
        m = result.designs[name].metrics
        for k, v in enumerate(SPEEDS):
            rob = float(m["robustness"][k])
            ctx = f"{name} at {v} m/s: robustness {rob}"
            if not m["in_region"][k]:
                assert math.isnan(rob), ctx
                continue
            assert 0.0 <= rob <= limit, ctx
            K = gain(result, name, k)
            # δ is reported in %; the round trip moves it by an ulp, which moves the poles
            # by ~1e-15 relative: allow 1e-9 1/s of violation at the reported δ.
            inside = perimeter_in_region(name, float(v), K, rob / 100.0, region, tol=1e-9)
            assert all(inside), ctx
            if rob < limit:
                outside = perimeter_in_region(
                    name, float(v), K, rob / 100.0 + 0.02, region, tol=0.0
                )
                assert not all(outside), ctx


def plain_bisection(
    A: FloatArray,
    dF: FloatArray,
    dR: FloatArray,
    region: PoleRegion,
    limit: float,
    nominal_in: NDArray[np.bool_],
) -> FloatArray:
    """The robustness search done the plain way: every speed, all eight perimeter points
    at every step (what the study's pruned search must reproduce exactly)."""
    from rwsteer.studies.sweep import ROBUSTNESS_ITERATIONS

    signs = np.array(
        [(f, r) for f in (-1, 0, 1) for r in (-1, 0, 1) if (f, r) != (0, 0)], dtype=float
    )

    def ok(delta: FloatArray) -> NDArray[np.bool_]:
        # all speeds and perimeter points in one stack (N, 8, n, n)
        shift = (
            signs[None, :, 0, None, None] * dF[:, None]
            + signs[None, :, 1, None, None] * dR[:, None]
        )
        ev = np.linalg.eigvals(A[:, None] + shift * delta[:, None, None, None])
        inside: NDArray[np.bool_] = np.all(region.distances(ev) >= 0.0, axis=(1, 2))
        if region.decay == 0.0:
            inside &= np.all(ev.real < 0.0, axis=(1, 2))
        return inside

    lo, hi = np.zeros(A.shape[0]), np.full(A.shape[0], limit)
    full = ok(hi)
    for _ in range(ROBUSTNESS_ITERATIONS):
        mid = 0.5 * (lo + hi)
        good = ok(mid)
        lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
    return np.where(nominal_in, np.where(full, limit, lo) * 100.0, np.nan)


@pytest.mark.parametrize(
    "region",
    [DEFAULT_REGION, PoleRegion(), PoleRegion(decay=0.5, damping_ratio=0.3, frequency=9.0)],
)
def test_pruned_robustness_search_equals_the_plain_one(
    result: SweepResult, region: PoleRegion
) -> None:
    """Skipping speeds outside the region or robust over the whole box, and stopping at
    the first failing perimeter point, changes no number."""
    from rwsteer.studies.sweep import _in_region, _robustness, _stiffness_directions

    for name, d in result.designs.items():
        dF, dR = _stiffness_directions(name if name in COLUMNS else "sbw", REF, SPEEDS)
        nominal = _in_region(d.poles, region)
        np.testing.assert_array_equal(nominal, [region.contains(p) for p in d.poles])
        got = _robustness(d.A_cl, dF, dR, region, result.robustness_max, nominal)
        want = plain_bisection(d.A_cl, dF, dR, region, result.robustness_max, nominal)
        np.testing.assert_array_equal(got, want, err_msg=name)


def test_optimal_damping_has_no_margin_by_construction(result: SweepResult) -> None:
    """The smallest damping reaching the region leaves poles on its boundary: δ = 0."""
    rob = result.designs["optimal-damping"].metrics["robustness"]
    np.testing.assert_array_equal(rob, 0.0)


# ---------------------------------------------------------------------- feel error
def test_feel_error_against_the_front_steered_reference(result: SweepResult) -> None:
    ref = result.designs["fws-column"].metrics["torque_gradient"]
    np.testing.assert_array_equal(result.designs["fws-column"].metrics["feel_error"], 0.0)
    for name in DESIGNS[1:]:
        tg = result.designs[name].metrics["torque_gradient"]
        # the same arithmetic on the same numbers: rounding only
        np.testing.assert_allclose(
            result.designs[name].metrics["feel_error"], (tg - ref) / ref * 100.0, rtol=1e-12
        )
    # and against the closed forms for the rear-steered column: (−a/b − 1) · 100 %
    np.testing.assert_allclose(
        result.designs["rws-column"].metrics["feel_error"],
        (rear_torque_gradient(REF) / front_torque_gradient(REF) - 1.0) * 100.0,
        rtol=1e-9,
    )


# ---------------------------------------------------------------------- API
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"designs": ["fws-column", "magic"]}, "design 'magic' is unknown"),
        ({"designs": ["lqr", "lqr"]}, "design 'lqr' is given twice"),
        ({"designs": []}, "designs: none given"),
        ({"designs": " , "}, "designs: none given"),
        ({"damping": -1.0}, "damping"),
        ({"damping": math.nan}, "damping"),
        ({"damping": math.inf}, "damping"),
        ({"step_torque": 0.0}, "step_torque"),
        ({"step_torque": -2.0}, "step_torque"),
        ({"step_torque": math.nan}, "step_torque"),
        ({"step_torque": "1"}, "step_torque"),
        ({"robustness_max": 0.0}, "robustness_max"),
        ({"robustness_max": 1.0}, "robustness_max"),
        ({"robustness_max": -0.1}, "robustness_max"),
        ({"robustness_max": math.nan}, "robustness_max"),
        ({"region": "decay=0.2"}, "region must be a PoleRegion"),
        ({"params": {"m": 1.0}}, "params must be a Parameters"),
        ({"speeds": [5.0, -1.0]}, "speed"),
        ({"speeds": [5.0, math.nan]}, "speed"),
        ({"sample_time": 0.5}, "sample_time = 0.5 s is not allowed"),
        ({"sample_time": 0.0}, "sample_time"),
        ({"delay": 2}, "delay = 2 samples is not allowed"),
        ({"sensors": {"gyro_noise": 1.0}}, "sensors must be a Sensors"),
    ],
)
def test_bad_input_raises_parameter_error(kwargs: dict[str, Any], match: str) -> None:
    call: dict[str, Any] = {"speeds": [5.0, 10.0], **kwargs}
    with pytest.raises(ParameterError, match=match):
        speed_sweep(**call)


def test_design_subsets_keep_report_order_and_numbers(result: SweepResult) -> None:
    sub = speed_sweep(REF, SPEEDS, designs=["lqr", "emulation"])
    assert list(sub.designs) == ["emulation", "lqr"]  # DESIGNS order, not call order
    assert sub.schedule is None  # optimal-damping not run
    # comma-separated string form
    assert list(speed_sweep(REF, SPEEDS[:3], designs="feel-lqr, rws-column").designs) == [
        "rws-column",
        "feel-lqr",
    ]
    for name in sub.designs:
        for metric in METRICS:
            # identical computation per design (batched over the same speeds)
            np.testing.assert_allclose(
                sub.metric(name, metric.name),
                result.metric(name, metric.name),
                rtol=1e-10,
                equal_nan=True,
                err_msg=f"{name} {metric.name}",
            )
    with pytest.raises(KeyError, match="was not run"):
        sub.metric("fws-column", "torque_gradient")
    with pytest.raises(KeyError, match="unknown"):
        sub.metric("lqr", "speediness")


def test_explicit_damping_is_used_by_emulation_and_feel_lqr() -> None:
    res = speed_sweep(REF, SPEEDS[:4], designs=["emulation", "feel-lqr", "lqr"], damping=3.5)
    assert res.fixed_damping == 3.5
    for name in ("emulation", "feel-lqr"):
        d = res.designs[name].damping
        assert d is not None
        np.testing.assert_array_equal(d, 3.5)
    assert res.designs["lqr"].damping is None


def test_progress_callback_reports_stages_up_to_done() -> None:
    calls: list[tuple[str, float]] = []
    speed_sweep(REF, SPEEDS[:3], designs=["emulation"], progress=lambda s, f: calls.append((s, f)))
    fractions = [f for _, f in calls]
    assert all(0.0 <= f <= 1.0 for f in fractions)
    assert fractions == sorted(fractions)
    assert calls[-1] == ("done", 1.0)
    assert any("fws-column" in s for s, _ in calls)  # the reference is always computed


def test_rows_are_the_table_as_python_scalars(result: SweepResult) -> None:
    rows = result.rows()
    assert len(rows) == len(DESIGNS) * SPEEDS.size
    expected_keys = ["design", "speed", "damping"] + [m.name for m in METRICS]
    for i, row in enumerate(rows):
        assert list(row) == expected_keys
        name, k = DESIGNS[i // SPEEDS.size], i % SPEEDS.size
        assert row["design"] == name and row["speed"] == SPEEDS[k]
        d = result.designs[name]
        assert row["damping"] == (None if d.damping is None else d.damping[k])
        for m in METRICS:
            val = row[m.name]
            if m.unit == "bool":
                assert val is None or type(val) is bool, m.name
                continue
            assert val is None or type(val) is float, m.name
            raw = float(d.metrics[m.name][k])
            assert (val is None) == (not math.isfinite(raw)), m.name
            if val is not None:
                assert val == raw
        assert row["in_region"] == bool(d.metrics["in_region"][k])


def test_rows_report_undefined_supply_check_as_none(result: SweepResult) -> None:
    for row in result.rows():
        if row["peak_voltage"] is None:
            assert row["within_supply"] is None, row["design"]


def test_summary_one_row_per_design(result: SweepResult) -> None:
    summary = result.summary()
    assert [s["design"] for s in summary] == list(DESIGNS)
    for s in summary:
        m = result.designs[s["design"]].metrics
        inside = m["in_region"].astype(bool)
        assert s["in_region_fraction"] == pytest.approx(inside.mean(), abs=1e-15)
        assert s["max_spectral_abscissa"] == pytest.approx(np.max(m["spectral_abscissa"]))
        fe = np.abs(m["feel_error"])
        assert s["median_feel_error"] == pytest.approx(np.median(fe[np.isfinite(fe)]))
        pv = m["peak_voltage"]
        if np.any(np.isfinite(pv)):
            assert s["max_peak_voltage"] == pytest.approx(np.nanmax(pv))
        else:
            assert s["max_peak_voltage"] is None
        rob = m["robustness"]
        if np.any(np.isfinite(rob)):
            assert s["min_robustness"] == pytest.approx(np.nanmin(rob))
        else:
            assert s["min_robustness"] is None
    by = {s["design"]: s for s in summary}
    # the whole grid, written as one range, where the design is in the region everywhere
    assert by["optimal-damping"]["in_region_speeds"] == "1-40"
    assert by["optimal-damping"]["in_region_fraction"] == 1.0
    # the rear-steered mechanical column is unstable at every speed (column pulls in)
    assert by["rws-column"]["stable_speeds"] == "none"
    # the front-steered column: stable from the lowest speed up to its flutter onset
    stable = SPEEDS[result.designs["fws-column"].metrics["spectral_abscissa"] < 0]
    assert by["fws-column"]["stable_speeds"] == f"{stable[0]:g}-{stable[-1]:g}"
    assert stable[-1] < 26.0 < SPEEDS[-1]


# ---------------------------------------------------------------------- response kernels
@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    S=st.integers(1, 5),
    n=st.integers(1, 6),
    scale=st.floats(1e-3, 5.0),
)
def test_expm_batched_matches_scipy(seed: int, S: int, n: int, scale: float) -> None:
    """Random stacks (the study's ``A h`` blocks have 1-norms up to a few units)."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(S, n, n)) * scale / math.sqrt(n)
    E = expm_batched(M)
    assert E.shape == M.shape
    for s in range(S):
        ref = scipy.linalg.expm(M[s])
        # A priori bound of scaling and squaring (Moler & Van Loan): rounding of order
        # n·eps·‖M‖·e^‖M‖ from the squaring phase (‖e^M‖ <= e^‖M‖, 1-norm). Observed
        # worst over 3000 random draws: 23·eps·‖M‖²·e^‖M‖; allowed: 100·n·eps·‖M‖²·e^‖M‖.
        norm_m = float(np.abs(M[s]).sum(axis=0).max())
        tol = 100.0 * n * EPS * max(1.0, norm_m) ** 2 * math.exp(norm_m)
        assert np.abs(E[s] - ref).max() <= tol, (s, norm_m)


def test_expm_batched_exact_cases_and_shape_errors() -> None:
    np.testing.assert_array_equal(
        expm_batched(np.zeros((2, 3, 3))), np.broadcast_to(np.eye(3), (2, 3, 3))
    )
    d = np.array([[-2.0, 0.5], [0.0, 1.0]])
    # e^{diag} exactly, and the nilpotent [[0, 1], [0, 0]] gives [[1, 1], [0, 1]]
    np.testing.assert_allclose(
        expm_batched(np.diag(d[0])[None])[0], np.diag(np.exp(d[0])), rtol=4 * EPS
    )
    np.testing.assert_allclose(
        expm_batched(np.array([[[0.0, 1.0], [0.0, 0.0]]]))[0], [[1.0, 1.0], [0.0, 1.0]], atol=0
    )
    with pytest.raises(ParameterError, match="square"):
        expm_batched(np.zeros((2, 3)))
    with pytest.raises(ParameterError, match="square"):
        expm_batched(np.zeros((2, 3, 4)))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    S=st.integers(1, 4),
    n=st.integers(1, 5),
    n_steps=st.integers(1, 400),
    block=st.integers(1, 64),
    radius=st.floats(0.1, 1.0),
)
def test_propagate_steps_matches_a_plain_loop(
    seed: int, S: int, n: int, n_steps: int, block: int, radius: float
) -> None:
    rng = np.random.default_rng(seed)
    Phi = rng.normal(size=(S, n, n))
    # scale to spectral norm `radius` <= 1 so that the powers stay bounded
    Phi *= radius / np.linalg.norm(Phi, ord=2, axis=(1, 2))[:, None, None]
    Gam = rng.normal(size=(S, n))
    x = propagate_steps(Phi, Gam, n_steps, block=block)
    ref = np.zeros((S, n_steps + 1, n))
    for k in range(n_steps):
        ref[:, k + 1] = np.einsum("sij,sj->si", Phi, ref[:, k]) + Gam
    assert x.shape == ref.shape
    np.testing.assert_array_equal(x[:, 0], 0.0)
    # With ‖Φ‖ <= 1 every state is a sum of at most n_steps bounded terms; the blocked
    # recursion regroups the sums: rounding of about n_steps·eps relative to ‖Γ‖.
    scale = float(np.abs(Gam).max()) * n_steps
    np.testing.assert_allclose(x, ref, rtol=0, atol=50 * EPS * n * scale + 1e-300)


# ---------------------------------------------------------------------- sampled data
SBW = tuple(d for d in DESIGNS if d not in COLUMNS)


def test_sampled_metrics_exist_where_an_ecu_does(result: SweepResult) -> None:
    idx = result.sampled_speeds
    # the grid speed nearest to each of 1, 2, 5, 8, 11, 15, 20, 25, 30, 35, 40 m/s (ties
    # to the lower one: 2 -> 1, 20 -> 18), each once
    assert list(result.speeds[idx]) == [1.0, 5.5, 8.0, 11.0, 14.0, 18.0, 26.0, 30.0, 35.0, 40.0]
    others = np.setdiff1d(np.arange(SPEEDS.size), idx)
    for name, d in result.designs.items():
        m = d.metrics
        for key in ("sampled_radius", "sampled_in_region", "max_sample_time"):
            if name in COLUMNS:
                assert np.all(np.isnan(m[key])), (name, key)
            else:
                assert np.all(np.isnan(m[key][others])), (name, key)
        if name in COLUMNS:
            assert np.all(np.isnan(m["passivity_margin"]))
        else:  # closed form: every speed
            assert np.all(np.isfinite(m["passivity_margin"]))


def test_sampled_loop_follows_the_continuous_one(result: SweepResult) -> None:
    """At 1 kHz the sampled loop is stable wherever the continuous one is clearly stable
    (abscissa below −0.01 1/s: the sampling moves poles by O(T) only)."""
    idx = result.sampled_speeds
    for name in SBW:
        m = result.designs[name].metrics
        clear = m["spectral_abscissa"][idx] < -0.01
        assert np.all(m["sampled_radius"][idx][clear] < 1.0), name
        unstable = m["spectral_abscissa"][idx] > 0.01
        assert np.all(m["sampled_radius"][idx][unstable] > 1.0), name


def test_largest_sample_time_is_the_full_loop_boundary(result: SweepResult) -> None:
    """The metric (state feedback, separation) is where the full loop — plant, Kalman
    filter redesigned at that T — loses stability: stable just below, not just above."""
    from rwsteer.design import design, sampled_analysis

    k = int(np.argmin(np.abs(SPEEDS - 11.0)))
    t_max = float(result.designs["lqr"].metrics["max_sample_time"][k])
    assert 1e-3 < t_max < 0.1  # the LQR's fast motor mode limits it
    res = design("lqr", REF, [SPEEDS[k]])
    below = sampled_analysis(res, t_max * (1 - 2e-3)).spectral_radius[0]
    above = sampled_analysis(res, t_max * (1 + 2e-3)).spectral_radius[0]
    assert below < 1.0 < above


def test_rendered_stiffness_of_the_emulation_law(result: SweepResult) -> None:
    m = result.designs["emulation"].metrics
    p = REF
    # the virtual front axle: t C_F (θ / i_S) / i_M per hand-wheel radian
    np.testing.assert_allclose(m["rendered_stiffness"], p.t * p.C_F / (p.i_M * p.i_S), rtol=1e-12)
    b = p.d_S + p.i_H**2 * (p.K_F + p.K_M * p.K_B / p.R)
    np.testing.assert_allclose(
        m["passivity_margin"],
        b - m["rendered_stiffness"] * 1e-3 / 2 - np.abs(m["rendered_damping"]),
        rtol=1e-12,
    )


def test_sample_time_and_delay_reach_the_metrics() -> None:
    v = [5.0, 11.0]
    fast = speed_sweep(REF, v, designs=["lqr"])
    slow = speed_sweep(REF, v, designs=["lqr"], sample_time=4e-3, delay=1)
    assert slow.sample_time == 4e-3 and slow.delay == 1
    m_fast, m_slow = fast.designs["lqr"].metrics, slow.designs["lqr"].metrics
    from rwsteer.design import design, sampled_analysis

    an = sampled_analysis(design("lqr", REF, v), 4e-3, delay=1)
    # the same loop (plant ZOH at 4 ms, filter at 4 ms, delay state): the same poles,
    # up to the eigenvalue solver's rounding
    np.testing.assert_allclose(m_slow["sampled_radius"], an.spectral_radius, rtol=1e-12)
    assert an.poles.shape[1] == 10  # with the delay state
    # the predictor keeps the poles of the delay-free state feedback: the same limit
    np.testing.assert_array_equal(m_slow["max_sample_time"], m_fast["max_sample_time"])
    # the delay-1 bound is larger than K T/2 + |B| and T is 4 times larger: less margin
    assert np.all(m_slow["passivity_margin"] < m_fast["passivity_margin"])
