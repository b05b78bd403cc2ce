"""Robust certificates of the emulation loop: the affine closed loop, polytopes, pieces.

Independent references: closed loops are rebuilt from the hand-derived plant of
``tests/reference.py`` and from ``linearize_sweep``; the region LMIs are rebuilt with
``numpy.kron`` (``tests/lmi_reference.py``); eigenvalues are recomputed with
``numpy.linalg.eigvals``; convex-hull membership is decided by a linear program.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.optimize import linprog

from rwsteer.design import PoleRegion, emulation_gain, emulation_gains, robust
from rwsteer.design.robust import (
    COMBINATIONS,
    certify_robust,
    closed_loop_coefficient_function,
    combination_vertices,
    emulation_closed_loop_affine,
)
from rwsteer.models import CONVENTIONS, ParameterError, Parameters, linearize, linearize_sweep

from .lmi_reference import characteristic, kron_lmi
from .reference import reference_matrices
from .strategies import physical_parameters

FloatArray = NDArray[np.float64]
REF = Parameters.reference()

# Exact-affinity check: the decomposition and the direct linearisation evaluate the same
# rational expressions in a different order, so they agree to a few ulps of the largest
# entry (entries reach ~1e4 here); 1e-12 relative leaves three orders of magnitude.
AFFINE_RTOL = 1e-12


def direct_closed_loops(
    params: Parameters,
    speeds: FloatArray,
    C_F: float,
    C_R: float,
    damping: FloatArray,
) -> FloatArray:
    """``A_sbw(v, C_F, C_R) − B_u K_emul(v, Ĉ_F = params.C_F, d)`` through linearize_sweep."""
    true = params.replace(C_F=C_F, C_R=C_R)
    sweep = linearize_sweep("sbw", speeds, true)
    K = emulation_gains(params, speeds, damping)
    out: FloatArray = sweep.A - sweep.B[:, :, [0]] @ K[:, None, :]
    return out


# ----------------------------------------------------------------- affine closed loop
@pytest.mark.parametrize("back_emf", [True, False])
@pytest.mark.parametrize("convention", CONVENTIONS)
@settings(max_examples=25)
@given(
    p=physical_parameters(),
    v=st.floats(0.5, 60.0),
    kf=st.floats(0.5, 1.5),
    kr=st.floats(0.5, 1.5),
    d=st.floats(0.0, 10.0),
)
def test_affine_decomposition_is_exact(
    convention: str, back_emf: bool, p: Parameters, v: float, kf: float, kr: float, d: float
) -> None:
    aff = emulation_closed_loop_affine(p, back_emf_compensation=back_emf, convention=convention)
    A = aff.evaluate(v, kf * p.C_F, kr * p.C_R, d)[0]
    true = p.replace(C_F=kf * p.C_F, C_R=kr * p.C_R)
    K = emulation_gain(p, v, d, back_emf_compensation=back_emf, convention=convention)
    A_hand, B_hand, _, _ = reference_matrices("sbw", v, true, convention)
    expected = A_hand - B_hand[:, [0]] @ K[None, :]
    m = linearize("sbw", v, true, convention=convention)
    via_casadi = m.A - m.B[:, [0]] @ K[None, :]
    for ref in (expected, via_casadi):
        err = float(np.abs(A - ref).max()) / float(np.abs(ref).max())
        assert err <= AFFINE_RTOL, err


def test_coefficient_function_is_named_and_shaped() -> None:
    fn = closed_loop_coefficient_function("iso", back_emf_compensation=True)
    assert fn.name() == "emulation_closed_loop_coefficients"
    assert fn.name_out() == ["A0", "M"]
    aff = emulation_closed_loop_affine(REF)
    assert aff.M.shape == (len(COMBINATIONS), 4, 4)
    assert aff.names == COMBINATIONS
    # The last state is the hand-wheel angle: φ' = φ̇ does not depend on anything.
    np.testing.assert_array_equal(aff.A0[3], [0.0, 0.0, 1.0, 0.0])
    assert np.all(aff.M[:, 3, :] == 0.0)


@settings(max_examples=40)
@given(
    v1=st.floats(1.0, 30.0),
    width=st.floats(0.01, 20.0),
    dcf=st.floats(0.0, 0.5),
    dcr=st.floats(0.0, 0.5),
    d1=st.floats(0.0, 5.0),
    dd=st.floats(0.0, 3.0),
    t=st.tuples(*(st.floats(0.0, 1.0) for _ in range(4))),
)
def test_vertices_contain_every_combination_of_the_box(
    v1: float,
    width: float,
    dcf: float,
    dcr: float,
    d1: float,
    dd: float,
    t: tuple[float, float, float, float],
) -> None:
    v2 = v1 + width
    cf = (REF.C_F * (1 - dcf), REF.C_F * (1 + dcf))
    cr = (REF.C_R * (1 - dcr), REF.C_R * (1 + dcr))
    db = (d1, d1 + dd)
    V = combination_vertices((v1, v2), cf, cr, db)
    # A point of the box (speed, C_F, C_R, d) and its combination vector.
    v = v1 + t[0] * width
    z = robust.AffineClosedLoop.combinations(
        v, cf[0] + t[1] * (cf[1] - cf[0]), cr[0] + t[2] * (cr[1] - cr[0]), db[0] + t[3] * dd
    )[0]
    # Convex-hull membership by a feasibility LP in the weights λ ≥ 0, Σλ = 1, Vᵀλ = z,
    # with each coordinate scaled by its largest vertex magnitude.
    scale = np.maximum(np.abs(V).max(axis=0), 1e-300)
    A_eq = np.vstack([(V / scale).T, np.ones(V.shape[0])])
    b_eq = np.concatenate([z / scale, [1.0]])
    res = linprog(np.zeros(V.shape[0]), A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    assert res.status == 0, res.message


def test_vertex_counts() -> None:
    box = ((4e5 * 0.9, 4e5 * 1.1), (2.5e5 * 0.9, 2.5e5 * 1.1))
    assert combination_vertices((5.0, 20.0), *box, (2.0, 2.0)).shape == (12, 8)
    assert combination_vertices((5.0, 20.0), *box, (1.0, 2.0)).shape == (24, 8)
    point = ((4e5, 4e5), (2.5e5, 2.5e5))
    assert combination_vertices((5.0, 20.0), *point, (2.0, 2.0)).shape == (3, 8)


# ----------------------------------------------------------------- robust certificates
def verify_by_sampling(
    cert: robust.RobustCertificate,
    params: Parameters,
    damping_at: Callable[[FloatArray], FloatArray],
    n_speeds: int = 40,
    n_stiff: int = 5,
) -> None:
    """Every sampled closed loop of every certified piece: poles in the region and the
    piece's P certifies it (the LMIs are affine in A, so the common P covers the box)."""
    region = cert.region
    ref = characteristic(region)
    for piece in cert.intervals:
        if not piece.certified:
            continue
        lo, hi = piece.speed_interval
        speeds = np.linspace(lo, hi, n_speeds)
        T, Pt = piece.scaling, piece.P_scaled
        assert Pt is not None and piece.P is not None
        np.testing.assert_array_equal(piece.P, (Pt * T[:, None]) * T[None, :])
        for C_F in np.linspace(*cert.cf_bounds, n_stiff):
            for C_R in np.linspace(*cert.cr_bounds, n_stiff):
                loops = direct_closed_loops(params, speeds, C_F, C_R, damping_at(speeds))
                poles = np.linalg.eigvals(loops)
                assert region.contains(poles), (lo, hi, C_F, C_R, region.margin(poles))
                for A in loops:
                    At = (A / T[:, None]) * T[None, :]
                    for part, (L, M) in ref.items():
                        top = float(np.linalg.eigvalsh(kron_lmi(At, Pt, L, M))[-1])
                        assert top < 0.0, (part, lo, hi, C_F, C_R, top)


def test_reference_machine_fixed_damping_is_certified() -> None:
    """d = 2 N m s/rad, 5–20 m/s, ±10 % stiffness, decay 0.1 1/s (the issue's example)."""
    region = PoleRegion(decay=0.1)
    cert = certify_robust(REF, (5.0, 20.0), damping=2.0, region=region)
    assert cert.status == "certified", [p.message for p in cert.failed()]
    assert cert.intervals[0].speed_interval[0] == 5.0
    assert cert.intervals[-1].speed_interval[1] == 20.0
    assert all(p.n_vertices == 12 for p in cert.intervals)
    verify_by_sampling(cert, REF, lambda v: np.full(v.shape, 2.0))
    json.dumps(cert.as_dict(), allow_nan=False)


def test_reference_machine_schedule_is_certified() -> None:
    knots, values = [4.0, 12.0, 22.0], [1.0, 2.0, 3.0]
    region = PoleRegion(decay=0.1, damping_ratio=0.1)
    cert = certify_robust(REF, (5.0, 20.0), schedule=(knots, values), region=region)
    assert cert.status == "certified", [p.message for p in cert.failed()]
    for piece in cert.intervals:
        lo, hi = piece.speed_interval
        d_lo, d_hi = piece.damping_bounds
        sampled = np.interp(np.linspace(lo, hi, 50), knots, values)
        assert d_lo <= sampled.min() and sampled.max() <= d_hi
    verify_by_sampling(cert, REF, lambda v: np.interp(v, knots, values), n_speeds=20, n_stiff=3)


def test_pieces_tile_the_interval_and_partial_results_are_sound() -> None:
    """Decay 0.4 fails near 20 m/s (the true abscissa is about −0.35 there)."""
    region = PoleRegion(decay=0.4)
    cert = certify_robust(REF, (10.0, 20.0), damping=2.0, region=region, min_width=1.25)
    assert cert.status != "certified"
    edges = [p.speed_interval for p in cert.intervals]
    assert edges[0][0] == 10.0 and edges[-1][1] == 20.0
    assert all(a[1] == b[0] for a, b in itertools.pairwise(edges))
    assert any(p.certified for p in cert.intervals)  # low speeds have decay up to ~1.4
    last = cert.intervals[-1]
    assert not last.certified and last.sample_margin < 0.0
    # Direct check that the design really violates the region at 20 m/s.
    loops = direct_closed_loops(
        REF, np.array([20.0]), REF.C_F * 0.9, REF.C_R * 0.9, np.array([2.0])
    )
    assert not region.contains(np.linalg.eigvals(loops))
    verify_by_sampling(cert, REF, lambda v: np.full(v.shape, 2.0), n_speeds=10, n_stiff=3)


@settings(max_examples=12)
@given(
    p=physical_parameters(),
    v1=st.floats(2.0, 20.0),
    width=st.floats(1.0, 10.0),
    d=st.floats(0.2, 5.0),
    fraction=st.floats(0.0, 0.9),
    zeta=st.one_of(st.just(0.0), st.floats(0.05, 0.3)),
)
def test_robust_certificates_of_random_machines_survive_dense_sampling(
    p: Parameters, v1: float, width: float, d: float, fraction: float, zeta: float
) -> None:
    """Whatever is certified for a random machine holds on a dense sample of its box."""
    v2 = v1 + width
    # A decay requirement below the sampled best, so that some pieces can certify.
    loops = emulation_closed_loop_affine(p).evaluate(np.linspace(v1, v2, 20), p.C_F, p.C_R, d)
    abscissa = float(np.linalg.eigvals(loops).real.max())
    region = PoleRegion(decay=max(0.0, -fraction * abscissa), damping_ratio=zeta)
    cert = certify_robust(
        p, (v1, v2), damping=d, region=region, cf_mismatch=0.05, cr_mismatch=0.05,
        min_width=width / 4.0,
    )  # fmt: skip
    assert cert.n_solves <= 7  # at most two levels of bisection below the whole interval
    verify_by_sampling(cert, p, lambda v: np.full(v.shape, d), n_speeds=12, n_stiff=3)


def test_infeasible_interval_is_reported_infeasible() -> None:
    """Decay 1 1/s over 15–20 m/s: every closed loop of the box violates it."""
    region = PoleRegion(decay=1.0)
    cert = certify_robust(REF, (15.0, 20.0), damping=2.0, region=region, min_width=2.5)
    assert not any(p.certified for p in cert.intervals)
    assert all(p.sample_margin < 0.0 for p in cert.intervals)
    assert all(p.status in ("infeasible", "not-certified") for p in cert.intervals)
    assert cert.status in ("infeasible", "not-certified")
    assert cert.failed() == cert.intervals
    assert cert.merged()[0][:2] == (15.0, 20.0)


# ----------------------------------------------------------------- error paths
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"speed_interval": (20.0, 5.0)}, "v1 < v2"),
        ({"speed_interval": (5.0, 5.0)}, "v1 < v2"),
        ({"speed_interval": (-1.0, 5.0)}, "speed_interval"),
        ({"speed_interval": (5.0,)}, "speed_interval"),
        ({"cf_mismatch": 1.0}, "cf_mismatch"),
        ({"cr_mismatch": -0.1}, "cr_mismatch"),
        ({"cf_mismatch": True}, "cf_mismatch"),
        ({"damping": -1.0}, "damping"),
        ({"damping": None}, "exactly one"),
        ({"schedule": ([5.0, 20.0], [1.0, 2.0])}, "exactly one"),
        ({"damping": None, "schedule": ([6.0, 20.0], [1.0, 2.0])}, "outside the schedule"),
        ({"damping": None, "schedule": ([5.0, 4.0, 20.0], [1.0, 1.0, 2.0])}, "increasing"),
        ({"damping": None, "schedule": ([5.0, 20.0], [1.0])}, "same number"),
        ({"damping": None, "schedule": ([5.0, 20.0], [1.0, -2.0])}, "damping\\[1\\]"),
        ({"min_width": 0.0}, "min_width"),
        ({"min_width": math.nan}, "min_width"),
        ({"min_width": 1e-3}, "min_width"),
        ({"region": "decay=0.1"}, "region"),
        ({"convention": "sae"}, "convention"),
    ],
)
def test_certify_robust_rejects_bad_input(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {
        "speed_interval": (5.0, 20.0),
        "damping": 2.0,
        "region": PoleRegion(decay=0.1),
    }
    args.update(kwargs)
    interval = args.pop("speed_interval")
    with pytest.raises(ParameterError, match=match):
        certify_robust(REF, interval, **args)  # type: ignore[arg-type]


def test_certify_robust_rejects_bad_params() -> None:
    with pytest.raises(ParameterError, match="Parameters"):
        certify_robust(None, (5.0, 20.0), damping=2.0, region=PoleRegion())  # type: ignore[arg-type]


def test_vertices_and_combinations_reject_bad_input() -> None:
    with pytest.raises(ParameterError, match="increasing"):
        combination_vertices((20.0, 5.0), (1.0, 2.0), (1.0, 2.0), (0.0, 1.0))
    with pytest.raises(ParameterError, match="cf_bounds"):
        combination_vertices((5.0, 20.0), (2.0, 1.0), (1.0, 2.0), (0.0, 1.0))
    with pytest.raises(ParameterError, match="damping_bounds"):
        combination_vertices((5.0, 20.0), (1.0, 2.0), (1.0, 2.0), (-1.0, 1.0))
    aff = emulation_closed_loop_affine(REF)
    with pytest.raises(ParameterError, match="combination"):
        aff.matrices(np.zeros((2, 7)))
    with pytest.raises(ParameterError, match="speed"):
        aff.evaluate(0.0, REF.C_F, REF.C_R, 1.0)
