"""The feel-matched emulation law (``law="front-axle"``, method ``feel-emulation``).

References, all written here independently of the code under test:

* the gain by hand: the motor renders ``τ_hw = −s t Ĉ_F α_F / i_M − d θ̇`` with the
  machine's own front slip ``α_F = −β − a r / v`` (``s = −s_R = dδ_F,virt/dθ · i_S``),
  and the voltage ``u = R τ_hw / (K_M i_H) + K_B φ̇``, so with ``u = −K x``::

      K = [s_R c, s_R c a / v, −K_B + R d / (K_M i_H²), 0],  c = t Ĉ_F R / (K_M i_H i_M)

* the steady state of any single-track vehicle: ``F_F = m b a_y / l`` whichever axle
  steers, so the driver holds ``τ_D = t C_F α_F / i_M = t m b a_y / (l i_M)`` —
  the front-steered column's gradient ``t m g b / (l i_ST)`` when ``i_M = i_ST``;
* the paper's law renders in addition ``t Ĉ_F (θ / i_S) / i_M`` with, in a steady turn
  of the rear-steered machine, ``θ / i_S = (l + K v²) a_y / v²`` (``δ_F − δ_R = l r/v
  + K a_y`` with ``δ_R = −θ/i_S``, ``K`` the understeer gradient), the feel error the
  issue measured (+116 % at 11 m/s);
* python-control for the closed-loop poles.

Tolerances: gain entries are products of at most eight parameters, compared at
``1e-12`` relative to the sum of their terms' magnitudes (as in test_emulation). Steady
states come from a 4×4 solve whose condition number over the drawn machines stays below
about 1e6, so a relative ``1e-8`` on the torque gradient leaves a wide margin over
``cond · eps ≈ 2e-10`` and is still far below any physical difference (the paper's law
is off by 1 % or more on every drawn machine below 60 m/s).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from numpy.typing import NDArray

from rwsteer.design import (
    DEFAULT_REGION,
    EMULATION_LAWS,
    PoleRegion,
    damping_schedule,
    design,
    emulation_gains,
)
from rwsteer.models import (
    GRAVITY,
    ParameterError,
    Parameters,
    front_torque_gradient,
    linearize_sweep,
    understeer_gradient,
)

from .strategies import physical_parameters, speeds

FloatArray = NDArray[np.float64]
REF = Parameters.reference()
GAIN_RTOL = 1e-12  # see the module docstring
STEADY_RTOL = 1e-8  # see the module docstring

conventions = st.sampled_from(["iso", "paper"])
dampings = st.floats(min_value=0.0, max_value=50.0, allow_nan=False, allow_infinity=False)


def hand_gain(
    p: Parameters, v: float, d: float, convention: str, back_emf: bool = True
) -> tuple[FloatArray, FloatArray]:
    """The front-axle law's gain and the magnitude scale of each entry (module docstring)."""
    s_R = -1.0 if convention == "iso" else 1.0
    c = p.t * p.C_F * p.R / (p.K_M * p.i_H * p.i_M)
    kb = p.K_B if back_emf else 0.0
    syn = p.R * d / (p.K_M * p.i_H**2)
    K = np.array([s_R * c, s_R * c * p.a / v, -kb + syn, 0.0])
    scale = np.array([c, c * p.a / v, kb + syn, 0.0])
    return K, scale


def steady_torque_gradient(p: Parameters, v: float, K: FloatArray, convention: str) -> float:
    """``g τ_D / a_y`` of the free-control loop at equilibrium under a driver torque."""
    pl = linearize_sweep("sbw", [v], p, convention=convention)
    A, B, C = pl.A[0], pl.B[0], pl.C[0]
    A_cl = A - np.outer(B[:, 0], K)
    x = -np.linalg.solve(A_cl, B[:, 1])
    a_y = float(C[pl.outputs.index("a_y")] @ x)
    return GRAVITY / a_y


@settings(max_examples=60, deadline=None)
@given(p=physical_parameters(), v=speeds(), d=dampings, conv=conventions, emf=st.booleans())
def test_front_axle_gain_is_the_hand_formula(
    p: Parameters, v: float, d: float, conv: str, emf: bool
) -> None:
    got = emulation_gains(p, [v], d, law="front-axle", convention=conv, back_emf_compensation=emf)[
        0
    ]
    K, scale = hand_gain(p, v, d, conv, emf)
    assert np.all(np.abs(got - K) <= GAIN_RTOL * scale), (got, K)
    assert got[3] == 0.0  # no direct hand-wheel angle term at all


@settings(max_examples=60, deadline=None)
@given(p=physical_parameters(), v=speeds(), d=dampings, conv=conventions)
def test_laws_differ_only_by_the_virtual_steer_angle_term(
    p: Parameters, v: float, d: float, conv: str
) -> None:
    paper = emulation_gains(p, [v], d, convention=conv)[0]
    feel = emulation_gains(p, [v], d, convention=conv, law="front-axle")[0]
    c = p.t * p.C_F * p.R / (p.K_M * p.i_H * p.i_M)
    k_theta = c / (p.i_H * p.i_S)  # the paper's braces on φ, the same in both conventions
    assert_allclose(paper[:3], feel[:3], rtol=GAIN_RTOL, atol=0.0)
    assert_allclose(paper[3] - feel[3], k_theta, rtol=GAIN_RTOL)


@settings(max_examples=60, deadline=None)
@given(p=physical_parameters(), v=speeds(1.0, 60.0), d=dampings, conv=conventions)
def test_front_axle_law_has_the_front_steered_torque_gradient(
    p: Parameters, v: float, d: float, conv: str
) -> None:
    K = emulation_gains(p, [v], d, law="front-axle", convention=conv)[0]
    expected = p.t * p.m * GRAVITY * p.b / (p.l * p.i_M)
    # the paper's convention is the same machine under θ → −θ, τ_D → −τ_D: a left turn
    # (a_y > 0) then needs a negative driver torque
    sign = 1.0 if conv == "iso" else -1.0
    assert_allclose(steady_torque_gradient(p, v, K, conv), sign * expected, rtol=STEADY_RTOL)
    if p.i_M == p.i_ST:
        assert_allclose(expected, front_torque_gradient(p), rtol=1e-14)


@settings(max_examples=60, deadline=None)
@given(p=physical_parameters(), v=speeds(1.0, 60.0), d=dampings)
def test_paper_law_feel_error_is_the_rear_steer_angle_term(
    p: Parameters, v: float, d: float
) -> None:
    K = emulation_gains(p, [v], d)[0]
    front = p.t * p.m * p.b / (p.l * p.i_M)
    extra = p.t * p.C_F * (p.l + understeer_gradient(p) * v**2) / (v**2 * p.i_M)
    assert_allclose(
        steady_torque_gradient(p, v, K, "iso"), GRAVITY * (front + extra), rtol=STEADY_RTOL
    )


def test_paper_law_feel_error_on_the_reference_machine() -> None:
    """The issue's numbers: 24.6 N m/g at 11 m/s against 11.41 (+116 %)."""
    K = emulation_gains(REF, [11.0], 2.0)[0]
    tg = steady_torque_gradient(REF, 11.0, K, "iso")
    ref = front_torque_gradient(REF)
    assert tg == pytest.approx(24.6, abs=0.05)  # printed digits
    assert (tg / ref - 1.0) * 100 == pytest.approx(116, abs=0.5)


SPEEDS = np.arange(1.0, 40.0 + 1e-9, 0.1)


def test_feel_emulation_design_on_the_default_grid() -> None:
    """Reference machine, default region, 1–40 m/s: feel exact, every pole in the region,
    the damping the smallest that gets there."""
    res = design("feel-emulation", REF, SPEEDS)
    assert res.region_feasible is not None and res.region_feasible.all()
    assert res.in_region.all()
    eig = np.linalg.eigvals(res.A_cl)  # independent of the stored poles
    assert DEFAULT_REGION.contains_each(eig).all()
    for k in (0, 100, 390):
        tg = steady_torque_gradient(REF, float(SPEEDS[k]), res.K[k], "iso")
        assert_allclose(tg, front_torque_gradient(REF), rtol=STEADY_RTOL)
    # minimality: 1 % less damping leaves the region wherever the damping is > 0
    d = np.asarray(res.damping)
    pos = d > 1e-6
    assert pos.sum() > 300
    sched = res.schedule
    assert sched is not None
    K_less = emulation_gains(REF, SPEEDS[pos], 0.99 * d[pos], law="front-axle")
    pl = linearize_sweep("sbw", SPEEDS[pos], REF)
    A_less = pl.A - pl.B[:, :, :1] * K_less[:, None, :]
    assert not DEFAULT_REGION.contains_each(np.linalg.eigvals(A_less)).any()


@pytest.mark.parametrize("speed", [3.0, 11.0, 25.0, 40.0])
def test_feel_emulation_poles_match_python_control(speed: float) -> None:
    res = design("feel-emulation", REF, [speed])
    sys = res.to_control(speed)
    got = np.sort_complex(np.asarray(control.poles(sys)))
    assert_allclose(got, np.sort_complex(res.poles[0]), rtol=1e-9, atol=1e-9)


def test_schedule_law_option_and_unknown_law() -> None:
    s = damping_schedule(REF, [10.0], PoleRegion(decay=0.2), law="front-axle")
    assert s.feasible[0]
    assert EMULATION_LAWS == ("virtual-axle", "front-axle")
    with pytest.raises(ParameterError, match=r"law = 'front' is unknown; allowed: virtual-axle"):
        emulation_gains(REF, [10.0], 1.0, law="front")  # type: ignore[arg-type]


def test_feel_emulation_refuses_a_fixed_damping() -> None:
    with pytest.raises(ParameterError, match="damping"):
        design("feel-emulation", REF, [10.0], damping=1.0)


def test_the_numbers_docs_designs_states() -> None:
    """docs/designs.md, "The feel-matched emulation law": the damping range, the
    paper's extra torque at 11 m/s and the instability over the ±20 % stiffness box."""
    v = SPEEDS
    feel = design("feel-emulation", REF, v)
    paper = design("optimal-damping", REF, v)
    d = np.asarray(feel.damping)
    assert float(v[d <= 1e-12].max()) == pytest.approx(2.9, abs=1e-9)  # "d* = 0 up to 2.9"
    assert d[-1] == pytest.approx(16.1, abs=0.05)  # "16.1 N m s/rad at 40 m/s"
    extra = REF.t * REF.C_F * (REF.l + understeer_gradient(REF) * 11.0**2) / (121.0 * REF.i_M)
    assert GRAVITY * extra == pytest.approx(13.2, abs=0.05)  # "13.2 N m/g at 11 m/s"

    def worst(K: FloatArray) -> float:
        out = -np.inf
        for fF in (0.8, 1.0, 1.2):
            for fR in (0.8, 1.0, 1.2):
                q = REF.replace(C_F=REF.C_F * fF, C_R=REF.C_R * fR)
                pl = linearize_sweep("sbw", v, q)
                A = pl.A - pl.B[:, :, :1] * K[:, None, :]
                out = max(out, float(np.linalg.eigvals(A).real.max()))
        return out

    assert worst(feel.K) == pytest.approx(0.44, abs=0.005)
    assert worst(paper.K) == pytest.approx(0.37, abs=0.005)


def test_hand_wheel_row_of_the_paper_law_and_what_it_emulates() -> None:
    """docs/models.md, "The emulation law on this plant": the closed-loop hand-wheel row
    written at the hand wheel, and the felt inertia and hand-wheel mode it quotes."""
    p, v, d = REF, 10.0, 1.3
    K = emulation_gains(p, [v], d)[0]
    pl = linearize_sweep("sbw", [v], p)
    row = (pl.A[0] - np.outer(pl.B[0][:, 0], K))[2]  # φ̈ row, states [β, r, φ̇, φ]
    J_felt = p.J_S + p.i_H**2 * p.J_H
    c = p.t * p.C_F / p.i_M
    # (J_S + i_H² J_H) θ̈ = c (β + a r / v) − c θ / i_S − (d_S + i_H² K_F + d) θ̇ + τ_D (iso)
    hw = row * J_felt / p.i_H  # θ̈ = φ̈ / i_H, times the felt inertia
    expected = np.array(
        [c, c * p.a / v, -(p.d_S + p.i_H**2 * p.K_F + d) / p.i_H, -c / (p.i_S * p.i_H)]
    )
    # entries are sums of at most three rounded products: 1e-12 relative is ample
    assert_allclose(hw, expected, rtol=1e-12)
    assert J_felt == pytest.approx(0.109, abs=5e-4)
    w_emul = np.sqrt(c / (p.i_S * J_felt))
    w_col = np.sqrt(p.t * p.C_F / (p.i_S * p.i_ST * p.J_S))
    assert (w_emul, w_col) == (pytest.approx(4.58, abs=0.005), pytest.approx(5.35, abs=0.005))
