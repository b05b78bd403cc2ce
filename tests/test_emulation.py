"""Explicit emulation gain (paper §3.2): closed form, convention map, felt torque, options.

Expected values come from the paper's printed four-gain voltage law (written out below
by hand), from the hand-derived plant and column matrices of :mod:`tests.reference`
and from identities of the motor equations, never from the code under test.

The paper's law, in its own convention ``δ_R = +θ/i_S`` and with its synthetic viscous
friction ``K_F`` at the motor shaft (``K_F = d / i_H²`` for ``d`` at the hand wheel)::

    v = {K_B − K_F R/K_M} φ̇ − {t C_F R/(i_H² i_M i_S K_M)} φ
        − {t C_F R/(i_H i_M K_M)} β − {a t C_F R/(v i_H i_M K_M)} r

so, with ``u = −K x`` and ``x = [β, r, φ̇, φ]``, ``K_paper`` is minus those braces.

Tolerance bookkeeping. Each gain entry is a product/quotient of at most eight
parameters (a few ulps each) and, for ``φ̇``, the difference of two such terms; the
code evaluates the same expressions in a different order. Every entry is compared
relative to the sum of the magnitudes of its terms with ``RTOL = 1e-12``: about a
hundred times the worst accumulated rounding (~2e-15), and far below any physical
difference.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rwsteer.design import (
    emulation_gain,
    emulation_gain_function,
    emulation_gains,
    emulation_voltage_expression,
)
from rwsteer.models import ParameterError, Parameters, linearize

from .reference import reference_matrices
from .strategies import physical_parameters, speeds

FloatArray = NDArray[np.float64]

REF = Parameters.reference()

# See the module docstring: relative to the sum of the magnitudes of each entry's terms.
RTOL = 1e-12

# Synthetic damping at the hand wheel [N m s/rad]: zero to far beyond any design value.
dampings = st.floats(min_value=0.0, max_value=50.0, allow_nan=False, allow_infinity=False)
# Relative error of the controller's cornering-stiffness estimate.
stiffness_factors = st.floats(min_value=0.3, max_value=3.0)


# ------------------------------------------------------------------ independent helpers
def paper_gain_terms(
    p: Parameters, v: float, d: float, C_F_hat: float, *, back_emf: bool = True
) -> tuple[FloatArray, FloatArray]:
    """``K_paper`` written from the paper's braces, and the magnitude scale of each entry.

    Returns ``(K, scale)``, both shape ``(4,)`` in the order ``[β, r, φ̇, φ]``.
    """
    K_F_syn = d / p.i_H**2  # the paper's synthetic friction, at the motor shaft
    c = p.t * C_F_hat * p.R / (p.i_H * p.i_M * p.K_M)
    kb = p.K_B if back_emf else 0.0
    k_beta = c
    k_r = p.a * c / v
    k_phidot = -(kb - K_F_syn * p.R / p.K_M)
    k_phi = c / (p.i_H * p.i_S)
    K = np.array([k_beta, k_r, k_phidot, k_phi])
    scale = np.array([abs(k_beta), abs(k_r), kb + K_F_syn * p.R / p.K_M, abs(k_phi)])
    return K, scale


def assert_gain_close(got: FloatArray, expected: FloatArray, scale: FloatArray) -> None:
    """Entry-wise ``|got − expected| ≤ RTOL · scale`` (scale: sum of term magnitudes)."""
    err = np.abs(np.asarray(got) - expected)
    bound = RTOL * np.maximum(scale, np.finfo(float).tiny)
    assert np.all(err <= bound), f"gain {got} vs expected {expected}: errors {err}, bounds {bound}"


# Convention map. The "iso" machine (δ_R = −θ/i_S) is the "paper" machine (δ_R = +θ/i_S)
# seen with the hand-wheel angle reversed: θ → −θ, hence φ → −φ and φ̇ → −φ̇, while β and
# r are unchanged, i.e. x_iso = T x_paper with T = diag(1, 1, −1, −1). The motor equation
# is odd in (u, i, φ̇), so the voltage that produces the mirrored torque is u → −u. From
# u_paper = −K_paper x_paper: u_iso = −u_paper = K_paper x_paper = K_paper T x_iso, so
# K_iso = −K_paper T = −K_paper · diag(1, 1, −1, −1).
T_MAP = np.diag([1.0, 1.0, -1.0, -1.0])


# ------------------------------------------------------------------ closed form
@settings(max_examples=80)
@given(p=physical_parameters(), v=speeds(), d=dampings, f=stiffness_factors)
def test_paper_convention_equals_printed_four_gains(
    p: Parameters, v: float, d: float, f: float
) -> None:
    """CasADi gain == the paper's closed-form four gains, with and without compensation."""
    c_hat = f * p.C_F
    for back_emf in (True, False):
        K = emulation_gain(
            p, v, d, C_F_hat=c_hat, convention="paper", back_emf_compensation=back_emf
        )
        expected, scale = paper_gain_terms(p, v, d, c_hat, back_emf=back_emf)
        assert K.shape == (4,)
        assert_gain_close(K, expected, scale)


@settings(max_examples=80)
@given(p=physical_parameters(), v=speeds(), d=dampings, f=stiffness_factors)
def test_iso_convention_is_the_mapped_closed_form(
    p: Parameters, v: float, d: float, f: float
) -> None:
    """``K_iso = −K_paper · diag(1, 1, −1, −1)`` (derivation at ``T_MAP``)."""
    c_hat = f * p.C_F
    K = emulation_gain(p, v, d, C_F_hat=c_hat, convention="iso")
    K_paper, scale = paper_gain_terms(p, v, d, c_hat)
    assert_gain_close(K, -K_paper @ T_MAP, scale)


def test_reference_machine_gain_by_hand() -> None:
    """One point on the reference machine written out in full (10 m/s, d = 0.5 N m s/rad)."""
    p, v, d = REF, 10.0, 0.5
    # t C_F R / (i_H i_M K_M) with t = 0.08, C_F = 4e5, R = 0.035, i_H = 8, i_M = 700,
    # K_M = 0.0345 [V per rad of sideslip]
    c = 0.08 * 4e5 * 0.035 / (8.0 * 700.0 * 0.0345)
    k_phidot = -(0.0345 - (0.5 / 64.0) * 0.035 / 0.0345)
    expected_paper = np.array([c, 1.2 * c / v, k_phidot, c / (8.0 * 20.0)])
    scale = np.abs(expected_paper)
    scale[2] = 0.0345 + (0.5 / 64.0) * 0.035 / 0.0345
    # the hand values above assume the reference set
    hand = {"t": 0.08, "C_F": 4e5, "R": 0.035, "i_H": 8.0, "i_M": 700.0, "K_M": 0.0345}
    hand |= {"K_B": 0.0345, "a": 1.2, "i_S": 20.0}
    assert {k: p.as_dict()[k] for k in hand} == hand
    assert_gain_close(emulation_gain(p, v, d, convention="paper"), expected_paper, scale)
    assert_gain_close(emulation_gain(p, v, d), -expected_paper @ T_MAP, scale)


# ------------------------------------------------------------------ options
@settings(max_examples=50)
@given(p=physical_parameters(), v=speeds(), d=dampings, conv=st.sampled_from(["iso", "paper"]))
def test_back_emf_compensation_off_removes_exactly_K_B(
    p: Parameters, v: float, d: float, conv: str
) -> None:
    """Only the φ̇ voltage coefficient changes, by ``K_B`` (``K = −∂u/∂x``: +K_B in K)."""
    on = emulation_gain(p, v, d, convention=conv, back_emf_compensation=True)
    off = emulation_gain(p, v, d, convention=conv, back_emf_compensation=False)
    # β, r, φ: the same CasADi expressions, only the φ̇ term differs: equal to rounding.
    np.testing.assert_allclose(off[[0, 1, 3]], on[[0, 1, 3]], rtol=RTOL, atol=0.0)
    _, scale = paper_gain_terms(p, v, d, p.C_F)
    assert abs((off[2] - on[2]) - p.K_B) <= RTOL * scale[2]


@settings(max_examples=50)
@given(
    p=physical_parameters(),
    v=speeds(),
    d=dampings,
    f=stiffness_factors,
    conv=st.sampled_from(["iso", "paper"]),
)
def test_C_F_hat_scales_beta_r_phi_linearly(
    p: Parameters, v: float, d: float, f: float, conv: str
) -> None:
    """β, r, φ gains are proportional to ``Ĉ_F``; the φ̇ gain does not depend on it."""
    base = emulation_gain(p, v, d, convention=conv)
    named = emulation_gain(p, v, d, C_F_hat=p.C_F, convention=conv)
    scaled = emulation_gain(p, v, d, C_F_hat=f * p.C_F, convention=conv)
    # Omitting C_F_hat means the plant's C_F: the same evaluation, equal to rounding.
    np.testing.assert_allclose(named, base, rtol=RTOL, atol=0.0)
    # A product with one more factor: a few ulps.
    np.testing.assert_allclose(scaled[[0, 1, 3]], f * base[[0, 1, 3]], rtol=RTOL, atol=0.0)
    _, scale = paper_gain_terms(p, v, d, p.C_F)
    assert abs(scaled[2] - base[2]) <= RTOL * scale[2]


@settings(max_examples=30)
@given(p=physical_parameters(), v=speeds(), d=dampings, conv=st.sampled_from(["iso", "paper"]))
def test_full_appends_a_zero_current_gain(p: Parameters, v: float, d: float, conv: str) -> None:
    """``full=True``: the current is not fed back (the voltage law has no ``i`` term)."""
    K4 = emulation_gain(p, v, d, convention=conv)
    K5 = emulation_gain(p, v, d, convention=conv, full=True)
    assert K5.shape == (5,)
    assert K5[4] == 0.0  # exact: a structural zero, not a computed one
    np.testing.assert_array_equal(K5[:4], K4)  # same evaluation: bit-identical


@settings(max_examples=25)
@given(
    p=physical_parameters(),
    vs=st.lists(speeds(), min_size=1, max_size=7),
    data=st.data(),
    conv=st.sampled_from(["iso", "paper"]),
    back_emf=st.booleans(),
    full=st.booleans(),
)
def test_batched_gains_equal_per_point(
    p: Parameters, vs: list[float], data: st.DataObject, conv: str, back_emf: bool, full: bool
) -> None:
    """``emulation_gains`` over N speeds (scalar or per-speed damping) == N single calls."""
    ds = data.draw(st.lists(dampings, min_size=len(vs), max_size=len(vs)))
    kw = {"convention": conv, "back_emf_compensation": back_emf, "full": full}
    batch = emulation_gains(p, vs, ds, **kw)  # type: ignore[arg-type]
    n = 5 if full else 4
    assert batch.shape == (len(vs), n)
    single = np.array([emulation_gain(p, v, d, **kw) for v, d in zip(vs, ds, strict=True)])  # type: ignore[arg-type]
    # The mapped CasADi function evaluates the same expression graph per column.
    np.testing.assert_allclose(batch, single, rtol=RTOL, atol=0.0)
    scalar_d = emulation_gains(p, vs, ds[0], **kw)  # type: ignore[arg-type]
    single0 = np.array([emulation_gain(p, v, ds[0], **kw) for v in vs])  # type: ignore[arg-type]
    np.testing.assert_allclose(scalar_d, single0, rtol=RTOL, atol=0.0)


def test_casadi_function_interface() -> None:
    """Named function ``emulation_gain(v, C_F_hat, d, p) -> K`` (1×4), the symbolic law."""
    fn = emulation_gain_function("iso")
    assert fn.name() == "emulation_gain"
    assert [fn.name_in(k) for k in range(fn.n_in())] == ["v", "C_F_hat", "d", "p"]
    assert fn.name_out(0) == "K"
    out = np.asarray(fn(12.0, REF.C_F, 0.7, REF.as_vector()).full()).ravel()
    expected, scale = paper_gain_terms(REF, 12.0, 0.7, REF.C_F)
    assert_gain_close(out, -expected @ T_MAP, scale)
    # The voltage expression is linear in the state: its value at x equals −K x.
    u, x, v, c_hat, d, p = emulation_voltage_expression("paper")
    f = ca.Function("u", [x, v, c_hat, d, p], [u])
    xs = np.array([0.01, -0.02, 0.3, -0.4])
    u_val = float(f(xs, 12.0, REF.C_F, 0.7, REF.as_vector()))
    expected_u = float(-expected @ xs)
    assert abs(u_val - expected_u) <= RTOL * float(scale @ np.abs(xs))


# ------------------------------------------------------------------ physics identities
def felt_torque_row_of_fws_column(p: Parameters, v: float) -> FloatArray:
    """Aligning torque felt at the hand wheel of the front-steered column, per sbw state.

    From the hand-derived ``fws-column`` matrix (ISO, ``δ_F = θ/i_S``): the θ̈ row times
    ``J_S`` minus the column's own friction ``−d_S θ̇`` is the felt torque
    ``−t C_F α_F / i_ST`` as a row over ``[β, r, θ̇, θ]``. In the steer-by-wire states
    ``[β, r, φ̇, φ]`` with ``φ = i_H θ`` the θ̇ and θ columns are divided by ``i_H``.
    """
    A, _, _, _ = reference_matrices("fws-column", v, p)
    row = p.J_S * A[2].copy()
    row[2] += p.d_S
    assert abs(row[2]) <= 1e-15 * p.d_S + 1e-300  # no θ̇ term left in the aligning torque
    row[2:] /= p.i_H
    out: FloatArray = np.asarray(row, dtype=float)
    return out


@settings(max_examples=60)
@given(p=physical_parameters(), v=speeds(), d=dampings)
def test_motor_torque_reproduces_front_steered_feel(p: Parameters, v: float, d: float) -> None:
    """With ``i_M = i_ST``: motor torque at the hand wheel == ``−t C_F α_virt/i_M − d θ̇``.

    Independent of the CasADi derivation: the motor torque at the hand wheel is
    ``i_H K_M i`` with ``i = (u − K_B φ̇)/R`` (reduced model); ``i_H K_M / R`` is read
    from the plant's B matrix as the ratio of the voltage and driver-torque columns of
    the φ̈ row (``[K_M/(R J), 1/(i_H J)]``). Checked against two independent targets:
    the hand-derived front-steered column and the law written directly.
    """
    p = p.replace(i_M=p.i_ST)
    lm = linearize("sbw", v, p)
    k = lm.index("phi_dot")
    hw_torque_per_volt = lm.B[k, lm.input_index("u")] / lm.B[k, lm.input_index("tau_D")]
    K = emulation_gain(p, v, d)
    e_phidot = np.zeros(4)
    e_phidot[k] = 1.0
    # torque row over x: (i_H K_M / R) (u − K_B φ̇) with u = −K x
    torque_row = hw_torque_per_volt * (-K - p.K_B * e_phidot)

    fws_row = felt_torque_row_of_fws_column(p, v) - (d / p.i_H) * e_phidot  # −d θ̇, θ̇ = φ̇/i_H
    # Direct law, ISO: α_virt = θ/i_S − β − a r/v, θ = φ/i_H.
    tc = p.t * p.C_F / p.i_M
    law_row = np.array([tc, tc * p.a / v, -d / p.i_H, -tc / (p.i_S * p.i_H)])

    # Scale of each entry: the larger of its two physical contributions (for φ̇ the
    # cancelled back-EMF torque i_H K_M K_B / R and the synthetic friction d/i_H).
    scale = np.abs(law_row)
    scale[2] = hw_torque_per_volt * p.K_B + d / p.i_H
    for expected in (fws_row, law_row):
        err = np.abs(torque_row - expected)
        assert np.all(err <= RTOL * 10 * scale), (torque_row, expected)
        # 10·RTOL: the B-ratio and the fws row add a few more roundings than the gain.


@settings(max_examples=50)
@given(p=physical_parameters(), v=speeds(), conv=st.sampled_from(["iso", "paper"]))
def test_back_emf_damping_equivalence(p: Parameters, v: float, conv: str) -> None:
    """``d = K_M K_B i_H² / R`` with compensation == ``d = 0`` without (closed loops).

    The uncompensated motor damps the shaft by ``K_M K_B / R`` (current ``−K_B φ̇/R``),
    i.e. ``K_M K_B i_H² / R`` at the hand wheel; asking for exactly that synthetic
    friction with compensation on gives the same voltage law, hence the same loop.
    Closed loops from the hand-derived plant of ``tests/reference.py``.
    """
    d_emf = p.K_M * p.K_B * p.i_H**2 / p.R
    K_on = emulation_gain(p, v, d_emf, convention=conv, back_emf_compensation=True)
    K_off = emulation_gain(p, v, 0.0, convention=conv, back_emf_compensation=False)
    _, scale = paper_gain_terms(p, v, d_emf, p.C_F)
    # Entry φ̇ is K_B − K_B in both: zero up to the rounding of K_B (RTOL · 2 K_B).
    assert np.all(np.abs(K_on - K_off) <= RTOL * scale)
    assert abs(K_on[2]) <= RTOL * scale[2]
    A, B, _, _ = reference_matrices("sbw", v, p, conv)
    bu = B[:, 0]
    A_on = A - np.outer(bu, K_on)
    A_off = A - np.outer(bu, K_off)
    # The gains agree to RTOL of their scale, the loops to RTOL of the largest product.
    tol = RTOL * float(np.abs(bu).max() * scale.max()) + 1e-15 * float(np.abs(A).max())
    assert float(np.abs(A_on - A_off).max()) <= tol


def test_reference_back_emf_damping_value() -> None:
    """The notes: the motor's own back-EMF damping is about 2.2 N m s/rad at the hand wheel."""
    d_emf = REF.K_M * REF.K_B * REF.i_H**2 / REF.R  # 0.0345² · 64 / 0.035 = 2.1765
    assert math.isclose(d_emf, 0.0345**2 * 64 / 0.035, rel_tol=1e-15)
    assert 2.1 < d_emf < 2.3  # "about 2.2" in docs/notes (two significant digits)


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize("bad", [-1e-9, -1.0, math.nan, math.inf, -math.inf])
def test_bad_damping_rejected(bad: float) -> None:
    with pytest.raises(ParameterError, match="damping"):
        emulation_gain(REF, 10.0, bad)


def test_bad_damping_in_batch_names_the_value() -> None:
    with pytest.raises(ParameterError, match=r"damping\[1\] = -2\.0 N m s/rad is not allowed"):
        emulation_gains(REF, [5.0, 10.0, 20.0], [0.0, -2.0, 1.0])


@pytest.mark.parametrize("bad", [0.0, -1e5, math.nan, math.inf, True, "4e5"])
def test_bad_C_F_hat_rejected(bad: object) -> None:
    with pytest.raises(ParameterError, match="C_F_hat"):
        emulation_gain(REF, 10.0, 0.5, C_F_hat=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", ["ISO", "front", "", None])
def test_bad_convention_rejected(bad: object) -> None:
    with pytest.raises(ParameterError, match="convention"):
        emulation_gain(REF, 10.0, 0.5, convention=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [0.0, -5.0, math.nan, math.inf])
def test_bad_speed_rejected(bad: float) -> None:
    with pytest.raises(ParameterError, match="speed"):
        emulation_gain(REF, bad, 0.5)
    with pytest.raises(ParameterError, match="speed"):
        emulation_gains(REF, [5.0, bad], 0.5)


@pytest.mark.parametrize(
    ("speeds_", "bad"),
    [([5.0, 10.0], [0.1, 0.2, 0.3]), ([10.0], "0.5"), ([10.0], True)],
    ids=["length-mismatch", "string", "bool"],
)
def test_malformed_damping_rejected_naming_it(speeds_: list[float], bad: object) -> None:
    try:
        emulation_gains(REF, speeds_, bad)  # type: ignore[arg-type]
    except ParameterError as exc:
        assert "damping" in str(exc)
    except ValueError as exc:
        raise AssertionError(f"ValueError without the parameter name: {exc}") from None
    else:
        raise AssertionError(f"damping = {bad!r} accepted")
