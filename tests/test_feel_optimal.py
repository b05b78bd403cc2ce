"""The feel-optimal design (``rwsteer.design.feel_optimal``, method ``feel-optimal``).

References, all computed here independently of the code under test:

* python-control for the closed loops: with the hand-wheel angle imposed, the driver
  torque is the inverse of the free-control transfer ``θ / τ_D`` of the closed loop
  ``A − bK`` (``control.evalfr``), the lateral acceleration per angle is
  ``(a_y / τ_D) / (θ / τ_D)``, the characteristic polynomial vanishes at
  ``control.poles`` and the zeros of ``θ / τ_D`` come from ``control.zeros``;
* the study's steady-state torque gradient ``g / a_y,ss`` of the free loop under a
  unit driver torque (written out below, as in ``studies/sweep.py``), and the closed
  form ``t m g b / (l i_ST)`` of the front-steered column
  (:func:`rwsteer.models.front_torque_gradient`);
* :func:`numpy.roots` and :meth:`PoleRegion.contains` for the region conditions of
  quadratics, :func:`numpy.polymul` for the factorisation;
* eigenvalues of the closed loops on a fine grid of true stiffnesses for the targets.

Tolerances. The angle-imposed responses are solutions of 5 × 5 complex systems and
python-control's of 4 × 4 ones; over the drawn machines and gains their condition
numbers stay below about 1e7, so ``1e-7`` relative to the sum of the magnitudes of the
terms leaves a margin over ``cond · eps ≈ 2e-9``. The steady states are 4 × 4 real
solves: ``1e-8`` relative, as in ``test_feel_emulation``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

import casadi as ca
import control
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from numpy.typing import NDArray

from rwsteer.cli import main
from rwsteer.design import (
    DEFAULT_REGION,
    FeelOptimalOptions,
    FeelOptimalWeights,
    PoleRegion,
    bryson_weights,
    design,
    feel_optimal_design,
)
from rwsteer.design import feel_optimal as fo
from rwsteer.design._linalg import adjugate_charpoly
from rwsteer.models import (
    GRAVITY,
    ParameterError,
    Parameters,
    front_torque_gradient,
    linearize_sweep,
)
from rwsteer.studies import DEFAULT_SPEEDS, SweepResult, speed_sweep

from .strategies import physical_parameters, speeds

FloatArray = NDArray[np.float64]
REF = Parameters.reference()
RESPONSE_RTOL = 1e-7  # see the module docstring
STEADY_RTOL = 1e-8  # see the module docstring
HALF = PoleRegion(decay=0.1, damping_ratio=0.1)  # the robust target of the issue

unit = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, allow_infinity=False)
gain_draws = st.lists(unit, min_size=4, max_size=4)
omegas = st.lists(
    st.floats(min_value=0.05, max_value=30.0, allow_nan=False), min_size=1, max_size=4
)


def plant(p: Parameters, v: float, convention: str = "iso") -> dict[str, FloatArray]:
    """The sbw matrices at one speed: A, the voltage and torque columns, θ and a_y rows."""
    lm = linearize_sweep("sbw", [v], p, convention=convention)
    c_theta = np.zeros(4)
    c_theta[lm.states.index("phi")] = 1.0 / p.i_H
    return {
        "A": np.array(lm.A[0]),
        "b": np.array(lm.B[0][:, lm.inputs.index("u")]),
        "e": np.array(lm.B[0][:, lm.inputs.index("tau_D")]),
        "c_theta": c_theta,
        "c_a": np.array(lm.C[0][lm.outputs.index("a_y")]),
    }


def random_gain(p: Parameters, draw: list[float]) -> FloatArray:
    """A gain of the size of the designs: up to a tenth of U_max per Bryson maximum."""
    Q, _ = bryson_weights(("beta", "r", "phi_dot", "phi"), params=p)
    return 0.1 * np.array(draw) * p.U_max * np.sqrt(np.diag(Q))


def study_torque_gradient(pl: dict[str, FloatArray], K: FloatArray) -> float:
    """``g / a_y,ss`` of the free loop ``A − bK`` under a unit driver torque (the study)."""
    A_cl = pl["A"] - np.outer(pl["b"], K)
    x = -np.linalg.solve(A_cl, pl["e"])
    return GRAVITY / float(pl["c_a"] @ x)


# ----------------------------------------------------------------- the claims
@settings(max_examples=40, deadline=None)
@given(p=physical_parameters(), v=speeds(1.0, 40.0), k1=gain_draws, k2=gain_draws, w=omegas)
def test_angle_imposed_torque_is_affine_and_acceleration_independent_of_the_gain(
    p: Parameters, v: float, k1: list[float], k2: list[float], w: list[float]
) -> None:
    pl = plant(p, v)
    kappa = pl["b"][2] / pl["e"][2]
    assert_allclose(pl["b"], kappa * pl["e"], rtol=1e-14, atol=0)  # both act on one row
    omega = np.array(w)
    X, T0, G = fo._angle_imposed(
        pl["A"][None], pl["e"][None], pl["c_theta"][None], pl["c_a"][None], omega
    )
    for draw in (k1, k2):
        K = random_gain(p, draw)
        A_cl = pl["A"] - np.outer(pl["b"], K)
        sys = control.ss(A_cl, pl["e"][:, None], np.vstack([pl["c_theta"], pl["c_a"]]), 0)
        for j, wj in enumerate(omega):
            H = np.asarray(control.evalfr(sys, 1j * wj)).ravel()  # [θ, a_y] per τ_D
            assume(abs(H[0]) > 1e-12 and np.all(np.isfinite(H)))
            T_ctl, G_ctl = 1.0 / H[0], H[1] / H[0]
            T = T0[0, j] + kappa * (K @ X[0, j])
            scale = abs(T0[0, j]) + abs(kappa) * float(np.abs(K) @ np.abs(X[0, j]))
            assert abs(T - T_ctl) <= RESPONSE_RTOL * max(scale, abs(T_ctl))
            # the lateral acceleration per imposed angle does not depend on K at all
            assert abs(G[0, j] - G_ctl) <= RESPONSE_RTOL * max(abs(G_ctl), abs(G[0, j]))


@settings(max_examples=40, deadline=None)
@given(p=physical_parameters(), v=speeds(1.0, 40.0), k1=gain_draws, k2=gain_draws)
def test_theta_numerator_does_not_depend_on_the_gain(
    p: Parameters, v: float, k1: list[float], k2: list[float]
) -> None:
    pl = plant(p, v)
    zeros = []
    for draw in (k1, k2):
        K = random_gain(p, draw)
        sys = control.ss(pl["A"] - np.outer(pl["b"], K), pl["e"][:, None], pl["c_theta"], 0)
        zeros.append(np.sort_complex(np.asarray(control.zeros(sys))))
    # the zeros are those of the machine with the steering held (2 of them)
    held = np.sort_complex(np.linalg.eigvals(pl["A"][:2, :2]))
    for z in zeros:
        assert z.size == 2
        assert_allclose(z, held, rtol=1e-8, atol=1e-8 * np.abs(held).max())


@settings(max_examples=40, deadline=None)
@given(p=physical_parameters(), v=speeds(1.0, 40.0), k=gain_draws)
def test_characteristic_polynomial_is_affine_in_the_gain(
    p: Parameters, v: float, k: list[float]
) -> None:
    pl = plant(p, v)
    K = random_gain(p, k)
    p0, X = adjugate_charpoly(pl["A"][None], pl["b"][None])
    coef = p0[0].copy()
    coef[:4] += K @ X[0]  # det(sI − A + bK) = det(sI − A) + K adj(sI − A) b
    sys = control.ss(pl["A"] - np.outer(pl["b"], K), pl["e"][:, None], pl["c_theta"][None], 0)
    poles = np.asarray(control.poles(sys))
    # the size of the polynomial's terms at the spectral radius: eigenvalues carry an
    # error of about eps times it, so p(λ) is zero to about eps times this
    terms = np.polyval(np.abs(coef[::-1]), np.abs(poles).max())
    for lam in poles:
        assert abs(np.polyval(coef[::-1], lam)) <= 1e-9 * terms  # vanishes at every pole


@settings(max_examples=40, deadline=None)
@given(
    p=physical_parameters(),
    v=speeds(1.0, 40.0),
    k1=gain_draws,
    k2=gain_draws,
    a=st.floats(-2.0, 3.0),
    conv=st.sampled_from(["iso", "paper"]),
)
def test_torque_gradient_is_affine_in_the_gain(
    p: Parameters, v: float, k1: list[float], k2: list[float], a: float, conv: str
) -> None:
    pl = plant(p, v, conv)
    K1, K2 = random_gain(p, k1), random_gain(p, k2)
    K3 = a * K1 + (1 - a) * K2
    for K in (K1, K2, K3):
        assume(np.linalg.cond(pl["A"] - np.outer(pl["b"], K)) < 1e8)
    g1, g2, g3 = (study_torque_gradient(pl, K) for K in (K1, K2, K3))
    # τ/a_y is affine in K: so is the gradient g τ / a_y
    assert g3 == pytest.approx(
        a * g1 + (1 - a) * g2, rel=STEADY_RTOL, abs=STEADY_RTOL * (abs(g1) + abs(g2))
    )
    # and the NLP's linear row predicts it: 1 + tg0 + tgK · Kt = ±g / g_ref
    lin = fo._plants(p, np.array([v]), conv)
    feel = fo._feel_terms(p, lin, FeelOptimalOptions())
    for K, g in ((K1, g1), (K2, g2)):
        row = 1.0 + feel.tg0[0] + feel.tgK[0] @ (K / feel.gain_scale)
        ref = lin.sign * feel.ref_gradient[0]
        scale = 1.0 + abs(feel.tg0[0]) + float(np.abs(feel.tgK[0]) @ np.abs(K / feel.gain_scale))
        assert abs(row * ref - g) <= STEADY_RTOL * scale * abs(ref)


@settings(max_examples=40, deadline=None)
@given(p=physical_parameters(), v=speeds(1.0, 40.0))
def test_reference_gradient_is_the_closed_form(p: Parameters, v: float) -> None:
    pl = fo._plants(p, np.array([v]), "iso")
    feel = fo._feel_terms(p, pl, FeelOptimalOptions())
    # angle-imposed fws-column at ω = 0, against t m g b / (l i_ST)
    assert_allclose(feel.ref_gradient[0], front_torque_gradient(p), rtol=STEADY_RTOL)


# ----------------------------------------------------------------- factor conditions
def conditions(b: float, c: float, alpha: float, zeta: float, omega: float) -> list[float]:
    """The NLP's region conditions of ``s² + b s + c`` (all must be ``>= 0``)."""
    out = [b - 2 * alpha, c - alpha * b + alpha**2, b * b - 4 * zeta**2 * c]
    if math.isfinite(omega):
        out += [omega**2 - c, 2 * omega - b, omega**2 - b * omega + c]
    return out


coefficient = st.floats(min_value=-30.0, max_value=30.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    b=coefficient,
    c=coefficient,
    alpha=st.floats(0.0, 3.0),
    zeta=st.floats(0.0, 0.95),
    omega=st.sampled_from([math.inf, 2.0, 6.0, 15.0]),
)
def test_quadratic_conditions_are_the_region(
    b: float, c: float, alpha: float, zeta: float, omega: float
) -> None:
    assume(omega > alpha)
    region = PoleRegion(decay=alpha, damping_ratio=zeta, frequency=omega)
    roots = np.roots([1.0, b, c])
    dist = region.distances(roots)
    g = conditions(b, c, alpha, zeta, omega)
    scale = 1.0 + abs(b) + abs(c) + omega**2 if math.isfinite(omega) else 1.0 + b * b + abs(c)
    # away from the boundary (rounding of the roots decides exactly on it)
    assume(np.all(np.abs(dist) > 1e-6) and all(abs(x) > 1e-9 * scale for x in g))
    assert region.contains(roots) == all(x > 0 for x in g), (roots, g)


roots_re = st.floats(min_value=-40.0, max_value=5.0, allow_nan=False)
roots_im = st.floats(min_value=0.0, max_value=20.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    re=st.lists(roots_re, min_size=4, max_size=4),
    im=st.lists(roots_im, min_size=2, max_size=2),
    kind=st.integers(0, 2),
)
def test_quartic_factors_reproduce_the_polynomial(
    re: list[float], im: list[float], kind: int
) -> None:
    # kind complex pairs, the other roots real
    lam = [complex(re[i], im[i]) for i in range(kind)]
    lam += [z.conjugate() for z in lam]
    lam += [complex(x, 0.0) for x in re[kind : kind + 4 - 2 * kind]]
    assume(all(abs(z.imag) > 1e-3 for z in lam[: 2 * kind]))
    F = fo._quadratic_factors(np.array([lam]))[0]
    quartic = np.poly(lam).real
    prod = np.polymul([1.0, F[0], F[1]], [1.0, F[2], F[3]])
    scale = np.poly(np.abs(lam)).real  # sizes of the coefficients' terms
    assert np.all(np.abs(prod - quartic) <= 1e-12 * np.abs(scale) + 1e-300)
    # each factor holds two of the roots: the quartic is in a region iff both are
    for region in (DEFAULT_REGION, HALF, PoleRegion(decay=1.0, damping_ratio=0.5)):
        a, z = region.decay, region.damping_ratio
        both = all(x >= 0 for x in conditions(F[0], F[1], a, z, math.inf)) and all(
            x >= 0 for x in conditions(F[2], F[3], a, z, math.inf)
        )
        d = region.distances(np.array(lam))
        assume(np.all(np.abs(d) > 1e-6))
        assert both == region.contains(np.array(lam))


@settings(max_examples=200, deadline=None)
@given(
    re=st.lists(roots_re, min_size=4, max_size=4),
    im=st.lists(roots_im, min_size=4, max_size=4),
    alpha=st.floats(0.0, 3.0),
    zeta=st.floats(0.0, 0.95),
)
def test_shift_needed_is_the_smallest_shift(
    re: list[float], im: list[float], alpha: float, zeta: float
) -> None:
    ev = np.array([[[complex(a, b) for a, b in zip(re, im, strict=True)]]])
    t = float(fo._shift_needed(ev, np.array([[alpha]]), np.array([[zeta]]))[0])
    region = PoleRegion(decay=alpha, damping_ratio=zeta)
    scale = 1.0 + float(np.abs(ev).max())
    # shifted by t the poles are in the region (to rounding, relative to their size) ...
    assert region.distances(ev[0, 0] - t).min() >= -1e-12 * scale
    if t == 0.0:  # no shift: the poles are in the region as they are
        assert region.distances(ev[0, 0]).min() >= -1e-12 * scale
    elif t > 1e-9 * scale:  # ... and a slightly smaller shift leaves one out
        assert region.distances(ev[0, 0] - (t - 1e-6 * scale)).min() < 0


# ----------------------------------------------------------------- the reference machine
@pytest.fixture(scope="module")
def study() -> SweepResult:
    """The default study's grid, the feel reference and feel-optimal (one design run)."""
    return speed_sweep(REF, DEFAULT_SPEEDS, designs=["fws-column", "feel-optimal"])


def test_targets_on_the_reference_machine(study: SweepResult) -> None:
    m = study.designs["feel-optimal"].metrics
    # the targets, 1-40 m/s
    assert np.nanmax(np.abs(m["feel_error"])) <= 2.0  # % torque-gradient error
    assert bool(np.all(m["in_region"]))
    assert np.nanmax(m["peak_voltage"]) <= REF.U_max  # 1 N m step within the supply
    K = study.designs["feel-optimal"].K
    assert K is not None
    v = study.speeds
    b = linearize_sweep("sbw", v, REF).B[:, :, 0]
    # the nominal loop in the default region, independently of the study's flag
    ev = np.linalg.eigvals(linearize_sweep("sbw", v, REF).A - b[:, :, None] * K[:, None, :])
    assert DEFAULT_REGION.contains_each(ev).all()
    # K fixed, every true stiffness of a fine grid over +-20 %: the half region
    for cf in np.linspace(0.8, 1.2, 9):
        for cr in np.linspace(0.8, 1.2, 9):
            A = linearize_sweep("sbw", v, REF.replace(C_F=REF.C_F * cf, C_R=REF.C_R * cr)).A
            poles = np.linalg.eigvals(A - b[:, :, None] * K[:, None, :])
            assert HALF.contains_each(poles).all(), (cf, cr)


def test_schedule_is_smooth(study: SweepResult) -> None:
    K = study.designs["feel-optimal"].K
    assert K is not None
    Q, _ = bryson_weights(("beta", "r", "phi_dot", "phi"), params=REF)
    Kt = K / (REF.U_max * np.sqrt(np.diag(Q)))  # Bryson-scaled, dimensionless
    span = Kt.max(axis=0) - Kt.min(axis=0)
    # no jump and no kink bigger than 10 % of a gain's range between neighbouring
    # 0.1 m/s points (a table the export can interpolate; the largest kink, 4 % at
    # 2 m/s where the knots change from every grid speed to 10 % apart, is well inside;
    # one set of per-speed gains jumping to another local optimum would not be)
    assert np.all(np.abs(np.diff(Kt, 2, axis=0)) <= 0.10 * span)
    assert np.all(np.abs(np.diff(Kt, axis=0)) <= 0.10 * span)


def test_result_reports_the_verification(study: SweepResult) -> None:
    res = feel_optimal_design(REF, [5.0, 5.5, 6.0, 11.0])
    assert res.feasible and res.region_feasible.all()
    assert np.all(res.nominal_margin >= 0) and np.all(res.robust_margin >= 0)
    assert np.all(res.dense_margin >= 0) and np.all(res.shift == 0)
    assert np.all(np.abs(res.gradient_error) <= 0.01 + 1e-6)
    assert_allclose(res.reference_torque_gradient, front_torque_gradient(REF), rtol=STEADY_RTOL)
    for k, v in enumerate(res.speeds):
        g = study_torque_gradient(plant(REF, float(v)), res.K[k])
        assert res.torque_gradient[k] == pytest.approx(g, rel=STEADY_RTOL)
    assert res.stats.success and res.stats.iterations > 0 and res.stats.rounds >= 1
    assert res.stats.sweep_iterations > 0 and res.stats.sweep_failures == 0
    # the knots are grid speeds, and every knot is a constrained speed
    assert set(res.knots.tolist()) <= set(res.speeds.tolist())
    assert all(res.constrained[res.speeds.tolist().index(k)] for k in res.knots.tolist())
    assert set(res.objective) == {"torque", "acceleration", "effort", "smoothness", "total"}
    assert res.objective["total"] == pytest.approx(
        sum(v for k, v in res.objective.items() if k != "total"), rel=1e-14
    )
    with pytest.raises(ValueError):
        res.K[0, 0] = 1.0  # read-only


# ----------------------------------------------------------------- honesty
def independent_check(
    p: Parameters, v: FloatArray, K: FloatArray, region: PoleRegion, robust: PoleRegion
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per speed: the nominal loop's margin to ``region``, the box loops' (corners and
    edge midpoints of C_F, C_R +-20 %) to ``robust`` [1/s], both by eigenvalues of
    freshly linearised plants, and the study's torque gradient against the closed form
    of the front-steered column (relative error)."""
    lin = linearize_sweep("sbw", v, p)
    b = lin.B[:, :, lin.inputs.index("u")]
    nominal = region.distances(np.linalg.eigvals(lin.A - b[:, :, None] * K[:, None, :])).min(1)
    robust_margin = np.full(v.size, np.inf)
    for sF, sR in [(1, -1), (-1, -1), (-1, 1), (1, 1), (0, -1), (-1, 0), (1, 0), (0, 1)]:
        q = p.replace(C_F=p.C_F * (1 + 0.2 * sF), C_R=p.C_R * (1 + 0.2 * sR))
        A = linearize_sweep("sbw", v, q).A
        d = robust.distances(np.linalg.eigvals(A - b[:, :, None] * K[:, None, :])).min(1)
        robust_margin = np.minimum(robust_margin, d)
    error = (
        np.array([study_torque_gradient(plant(p, float(x)), K[k]) for k, x in enumerate(v)])
        / front_torque_gradient(p)
        - 1.0
    )
    return nominal, robust_margin, error


HARD = PoleRegion(decay=3.0, damping_ratio=0.5)  # out of reach over the box for many machines


@settings(max_examples=12, deadline=None)
@given(
    p=physical_parameters(), v0=st.floats(1.0, 6.0), region=st.sampled_from([DEFAULT_REGION, HARD])
)
def test_random_machines_are_verified_or_reported(
    p: Parameters, v0: float, region: PoleRegion
) -> None:
    v = np.array([v0, v0 + 0.5, v0 + 1.0])
    try:
        res = feel_optimal_design(p, v, region=region)
    except ParameterError as exc:  # a machine whose angle-imposed response is singular
        assume("singular" not in str(exc))
        raise
    nominal, robust, error = independent_check(p, v, res.K, region, res.robust_region)
    tol = res.options.gradient_tolerance
    # Two eigenvalue computations of the same matrix agree to about eps cond(V) |A|; the
    # optimum puts poles together (near-double poles: cond(V) up to 1e9 in the draws),
    # so they can differ by 1e-7 of the poles' size: 1e-6 of the largest pole is the
    # rounding band of a margin.
    lin = linearize_sweep("sbw", v, p)
    b = lin.B[:, :, lin.inputs.index("u")]
    ev = np.linalg.eigvals(lin.A - b[:, :, None] * res.K[:, None, :])
    band = 1e-6 * np.abs(ev).max(axis=1)
    # the flags are the independent check's (outside that band around the boundary):
    # never a false success
    clear_in = (nominal > band) & (robust > band) & (np.abs(error) < tol * (1 - 1e-5))
    clear_out = (nominal < -band) | (robust < -band) | (np.abs(error) > tol * (1 + 1e-4))
    assert not np.any(res.region_feasible & clear_out), (
        res.region_feasible,
        nominal,
        robust,
        error,
    )
    assert np.all(res.region_feasible[clear_in])
    # the reported margins are the independent ones, to that band
    assert np.all(np.abs(res.nominal_margin - nominal) <= band)
    # where the solver needed a shift (the constraints out of reach), the returned gains
    # are its best-margin point: every nominal pole of the constrained speeds is in the
    # design region shifted right by the reported shift. The shift minimisation drives a
    # cluster of poles onto the shifted boundary, and a cluster of m roots moves by about
    # the m-th root of the residual IPOPT leaves in the polynomial's coefficients (1e-8
    # scaled): 1e-2 of the poles' size covers a quadruple root (observed: 1.5e-5 for
    # two close pairs), well below the shifts reported here (> 0.1 1/s)
    for k in np.flatnonzero(res.constrained & (res.shift > 1e-6)):
        mu = ev[k] - res.shift[k]
        d = res.design_region.distances(mu)
        assert d.min() >= -1e-2 * max(1.0, float(np.abs(ev[k]).max())), (k, d, res.shift[k])
        assert not res.region_feasible[k] or nominal[k] >= 0


def test_verification_catches_a_corrupted_solution(monkeypatch: pytest.MonkeyPatch) -> None:
    real = fo._joint

    def corrupted(*args: Any, **kwargs: Any) -> fo._JointResult:
        res = real(*args, **kwargs)
        Kt = res.Kt_knots.copy()
        Kt[1, 3] = -Kt[1, 3] - 1.0  # the hand-wheel angle gain of the second knot
        return dataclasses.replace(res, Kt_knots=Kt)

    monkeypatch.setattr(fo, "_joint", corrupted)
    res = feel_optimal_design(
        REF, [10.0, 10.5, 11.0], options=FeelOptimalOptions(knot_spacing=0.0)
    )  # every speed a knot
    assert res.stats.success  # the solver's word ...
    assert res.region_feasible.tolist() == [True, False, True]  # ... is not taken
    assert not res.feasible


def test_impossible_region_is_reported_not_met() -> None:
    region = PoleRegion(decay=5.0, damping_ratio=0.2)  # no gain reaches it robustly here
    res = feel_optimal_design(REF, [10.0, 20.0], region=region)
    assert not res.region_feasible.any() and not res.feasible
    assert np.all(res.shift > 0)  # the smallest shift of the region the gains reach
    # the returned point is the best-margin one: its margin is about minus the shift
    # (1 % inside the shifted region when started, IPOPT's tolerance at the end)
    assert np.all(res.nominal_margin < 0) and np.all(res.robust_margin < 0)
    via = design("feel-optimal", REF, [10.0, 20.0], region=region)
    assert via.region_feasible is not None and not via.region_feasible.any()
    assert not via.in_region.any()


def test_frequency_limit_is_designed_for() -> None:
    region = PoleRegion(decay=0.2, damping_ratio=0.2, frequency=60.0)
    res = feel_optimal_design(REF, [10.0, 12.0], region=region)
    assert res.feasible
    via = design("feel-optimal", REF, [10.0, 12.0], region=region)
    assert np.all(np.abs(via.poles) <= 60.0 / 1.1 * (1 + 1e-9))  # with its margin
    assert via.in_region.all()


# ----------------------------------------------------------------- options and API
def test_warm_start_restarts_at_a_given_schedule() -> None:
    v = [10.0, 10.5, 11.0]
    first = feel_optimal_design(REF, v)
    again = feel_optimal_design(REF, v, warm_start=first.K)
    assert again.warm_start == "given" and first.warm_start == "feel-emulation"
    assert again.stats.sweep_iterations == 0 and again.stats.iterations > 0
    assert again.feasible
    # the same local optimum: the objective to 1e-5 (IPOPT stops at 1e-8 on the scaled
    # optimality conditions, and the objective is flat along the combination of K_beta
    # and K_r that the kinematics tie together at low speed), the gains to 1e-3
    assert again.objective["total"] == pytest.approx(first.objective["total"], rel=1e-5)
    assert_allclose(again.K, first.K, rtol=1e-3, atol=1e-3 * np.abs(first.K).max())
    with pytest.raises(ParameterError, match=r"warm_start has shape \(2, 4\); allowed: \(3, 4\)"):
        feel_optimal_design(REF, v, warm_start=first.K[:2])


def test_speeds_in_any_order() -> None:
    sorted_ = feel_optimal_design(REF, [10.0, 11.0])
    mixed = feel_optimal_design(REF, [11.0, 10.0, 11.0])
    assert mixed.speeds.tolist() == [11.0, 10.0, 11.0]
    # the same sorted problem underneath: identical numbers
    assert np.array_equal(mixed.K, sorted_.K[[1, 0, 1]])


def test_continuation_path() -> None:
    # geometric from 1 m/s (the same branch for every grid) to the highest speed
    for v in (np.array([10.0, 25.0]), DEFAULT_SPEEDS, np.array([3.0])):
        path = fo._continuation_path(v)
        assert path[0] == fo.CONTINUATION_START and path[-1] == pytest.approx(v[-1], rel=1e-15)
        ratio = path[1:] / path[:-1]
        assert np.all(ratio <= fo.CONTINUATION_RATIO * (1 + 1e-12))
        assert_allclose(ratio, ratio[0], rtol=1e-12)  # evenly spaced in log
    assert fo._continuation_path(np.array([0.5, 3.0]))[0] == 0.5  # a lower grid start
    assert fo._continuation_path(np.array([1.0])).tolist() == [1.0]


@settings(max_examples=12, deadline=None)
@given(
    start=st.floats(0.5, 5.0),
    steps=st.lists(st.floats(0.01, 3.0), min_size=0, max_size=40),
    spacing=st.floats(0.0, 1.0),
    draws=st.lists(gain_draws, min_size=1, max_size=41),
)
def test_knots_make_v_times_gain_linear_between_them(
    start: float, steps: list[float], spacing: float, draws: list[list[float]]
) -> None:
    v = np.unique(start + np.cumsum([0.0, *steps]))
    kn = fo._knots(v, spacing)
    # the ends are knots; consecutive knots at most 1 + spacing apart in ratio unless
    # they are neighbouring grid speeds, and no grid speed could be skipped further
    assert kn[0] == 0 and kn[-1] == v.size - 1 and np.all(np.diff(kn) >= 1)
    for i, j in itertools.pairwise(kn):
        assert j == i + 1 or v[j] <= v[i] * (1 + spacing) * (1 + 1e-9)
        if j < v.size - 1:  # the next grid speed was too far
            assert v[j + 1] > v[i] * (1 + spacing) * (1 - 1e-9) or j + 1 in kn
    it = fo._interpolation(v, kn)
    K_knots = np.array([draws[i % len(draws)] for i in range(kn.size)]) + 2.0
    K = it.gains(K_knots)
    assert_allclose(K[kn], K_knots, rtol=0, atol=0)  # a knot's gains are its own
    # v K on the segment between knots i and i + 1 is the straight line through theirs
    vk = v[kn]
    for i in range(kn.size - 1):
        inside = np.arange(kn[i], kn[i + 1] + 1)
        lam = (v[inside] - vk[i]) / (vk[i + 1] - vk[i])
        line = (1 - lam)[:, None] * vk[i] * K_knots[i] + lam[:, None] * vk[i + 1] * K_knots[i + 1]
        # relative to the size of the terms (two products of O(40) numbers)
        assert_allclose(v[inside, None] * K[inside], line, rtol=1e-12, atol=1e-12 * 100)


def test_knot_objective_is_the_objective_over_the_grid() -> None:
    v = np.arange(2.0, 9.0 + 1e-9, 0.25)
    opts = FeelOptimalOptions(knot_spacing=0.15)
    pl = fo._plants(REF, v, "iso")
    feel = fo._feel_terms(REF, pl, opts)
    it = fo._interpolation(v, fo._knots(v, opts.knot_spacing))
    obj = fo._knot_objective(feel, v, it, opts.weights)
    rng = np.random.default_rng(7)
    values = []
    for _ in range(3):
        x = rng.normal(size=(it.n_knots, 4))
        K = it.gains(x) * feel.gain_scale
        grid = fo._objective_terms(K, feel, v, opts.weights)["total"]  # over every speed
        quad = float(x.ravel() @ obj.H @ x.ravel() + 2 * obj.g @ x.ravel())
        values.append((grid, quad))
        # the torque-gradient rows: the relative error of every grid speed, linear
        rows = obj.g0 + obj.G @ x.ravel()
        direct = feel.tg0 + np.einsum("ki,ki->k", feel.tgK, it.gains(x))
        assert_allclose(rows, direct, rtol=1e-12, atol=1e-12 * np.abs(direct).max())
    # the quadratic leaves out the constant: differences agree (sums of ~100 terms)
    (g0, q0), *rest = values
    for g, q in rest:
        assert (g - g0) == pytest.approx(q - q0, rel=1e-10, abs=1e-10 * abs(g0))


@pytest.mark.parametrize("disk", [False, True])
def test_assembled_derivatives_are_casadi_s_own(disk: bool) -> None:
    """The hand-assembled gradient, Jacobian and Hessian of the NLP against CasADi's
    automatic differentiation of its objective and rows, on a structure with knots,
    an interpolated constrained speed and several polynomials per speed."""
    st_ = fo._Structure(
        n_knots=3,
        left=(0, 0, 1, 2),
        right=(0, 1, 1, 2),
        a=(1.0, 0.6, 1.0, 1.0),
        b=(0.0, 0.3, 0.0, 0.0),
        poly_speed=(0, 0, 1, 2, 2, 2, 3),
        grid_left=(0, 0, 0, 1, 1, 2),
        grid_right=(0, 1, 1, 1, 2, 2),
        disk=disk,
    )
    e = fo._nlp_functions(st_)
    x, p, lf, lg = e["x"], e["p"], e["lam_f"], e["lam_g"]
    F = ca.Function(
        "check",
        [x, p, lf, lg],
        [
            e["grad_f"],
            e["jac_g"],
            e["hess"],
            ca.gradient(e["f"], x),
            ca.jacobian(e["g"], x),
            ca.triu(ca.hessian(lf * e["f"] + ca.dot(lg, e["g"]), x)[0]),
        ],
    )
    rng = np.random.default_rng(3)
    args = [
        rng.normal(size=x.numel()),
        rng.normal(size=p.numel()),
        0.7,
        rng.normal(size=lg.numel()),
    ]
    res: Any = F(*args)  # the casadi stubs type a Function call as a dict
    out = [np.array(ca.densify(o)) for o in res]
    for ours, theirs in zip(out[:3], out[3:], strict=True):
        # the same expressions up to the order of the operations
        assert_allclose(ours, theirs, rtol=0, atol=1e-12 * np.abs(theirs).max())


def test_solvers_are_built_once_per_structure() -> None:
    v = [10.0, 10.5, 11.0]
    feel_optimal_design(REF, v)
    before = fo._solver.cache_info()
    again = feel_optimal_design(REF, v)
    after = fo._solver.cache_info()
    # solved again (IPOPT iterated) without building a solver
    assert after.misses == before.misses and again.stats.iterations > 0


def test_wide_knots_add_the_failing_speeds_between_them() -> None:
    # seven knots on 1-40 m/s: between them the interpolated gains leave the regions
    # somewhere, and the active set makes those speeds constrained
    v = DEFAULT_SPEEDS
    res = feel_optimal_design(REF, v, options=FeelOptimalOptions(knot_spacing=1.0))
    assert res.stats.knots == res.knots.size < 10
    assert res.stats.rounds > 1 and res.constrained.sum() > res.knots.size
    assert res.feasible
    # every speed verified independently: the nominal loop in the region
    b = linearize_sweep("sbw", v, REF).B[:, :, 0]
    ev = np.linalg.eigvals(linearize_sweep("sbw", v, REF).A - b[:, :, None] * res.K[:, None, :])
    assert DEFAULT_REGION.contains_each(ev).all()


def test_every_speed_a_knot() -> None:
    v = np.arange(5.0, 6.0 + 1e-9, 0.25)
    res = feel_optimal_design(REF, v, options=FeelOptimalOptions(knot_spacing=0.0))
    assert res.knots.tolist() == v.tolist() and res.constrained.all() and res.feasible


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gradient_tolerance": 0.0}, r"gradient_tolerance = 0\.0 is not allowed"),
        ({"gradient_tolerance": 1.5}, r"gradient_tolerance = 1\.5 is not allowed"),
        ({"region_margin": -0.1}, r"region_margin = -0\.1 is not allowed"),
        ({"robust_fraction": 0.0}, r"robust_fraction = 0\.0 is not allowed"),
        ({"stiffness_box": 1.0}, r"stiffness_box = 1\.0 is not allowed"),
        ({"box_samples": [(0.0, 2.0)]}, r"box_samples = .* allowed: up to 16 pairs"),
        ({"frequencies": [1.0, 0.5]}, r"frequencies = .* strictly increasing"),
        ({"frequencies": []}, r"frequencies = .* at least one frequency"),
        ({"knot_spacing": -0.1}, r"knot_spacing = -0\.1 is not allowed"),
        ({"knot_spacing": 1.5}, r"knot_spacing = 1\.5 is not allowed"),
        ({"penalty": 0.0}, r"penalty = 0\.0 is not allowed"),
        ({"max_iterations": 0}, r"max_iterations = 0 is not allowed"),
        ({"weights": {"torque": 1.0}}, r"weights = .* expected a rwsteer FeelOptimalWeights"),
    ],
)
def test_options_are_validated(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        FeelOptimalOptions(**kwargs)  # type: ignore[arg-type]


def test_weights_are_validated() -> None:
    with pytest.raises(ParameterError, match=r"FeelOptimalWeights\.effort = -1\.0"):
        FeelOptimalWeights(effort=-1.0)
    with pytest.raises(ParameterError, match=r"all 0; allowed: at least one of them > 0"):
        FeelOptimalWeights(torque=0.0, acceleration=0.0, effort=0.0)
    w = FeelOptimalWeights()
    assert w.as_dict() == {"torque": 1.0, "acceleration": 1.0, "effort": 1.0, "smoothness": 1.0}


def test_region_margin_must_leave_a_region() -> None:
    with pytest.raises(ParameterError, match=r"damping_ratio \* \(1 \+ region_margin\) < 1"):
        feel_optimal_design(REF, [10.0], region=PoleRegion(damping_ratio=0.95))


def test_design_registry_entry() -> None:
    v = [10.0, 10.5]
    res = design("feel-optimal", REF, v)
    direct = feel_optimal_design(REF, v)
    assert np.array_equal(res.K, direct.K)
    assert res.region_feasible is not None and res.region_feasible.tolist() == [True, True]
    assert res.damping is None and res.schedule is None
    doc = res.to_json(certify=False)
    assert all(row["region_feasible"] is True for row in doc["results"])
    with pytest.raises(
        ParameterError, match=r"full = True is not allowed for method 'feel-optimal': .*sbw-full"
    ):
        design("feel-optimal", REF, v, full=True)


def test_cli_refuses_the_full_plant(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["design", "--method", "feel-optimal", "--speed", "10", "--full"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "full = True is not allowed for method 'feel-optimal'" in err[0]
