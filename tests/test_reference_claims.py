"""The reference machine reproduces the qualitative claims of §2 of Kis & Jánosi (2011).

Checks use the package (CasADi Jacobians) and, where a claim is a sign or a count, the
hand-derived matrices of :mod:`tests.reference` as an independent second computation.

The rear-steered claim holds for *every* physical parameter set, not only the reference:
eliminating the aligning-torque row of the free rear-steered column gives

    det A = − a t C_F C_R / (i_S i_ST J_S I_z) < 0,

independent of speed, mass, ``b`` and ``d_S``. The product of the four poles is then
negative, so an odd number (1 or 3) of them are real and positive. The same elimination
for the front-steered column gives ``det A = + b t C_F C_R / (i_S i_ST J_S I_z) > 0``: a
real pole can never cross the origin there, so its free-control instability is always
oscillatory.

The last section checks that the four reproduction studies report their claims through
one API, :class:`rwsteer.studies.claims.StudyResult`.
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings

from rwsteer.models import Parameters, linearize_sweep
from rwsteer.models.stability import is_real_pole, onset_speed
from rwsteer.studies import (
    Fig2Result,
    Fig4Result,
    Fig5Result,
    ValidityResult,
    fig2_study,
    fig4_study,
    fig5_study,
    validity_study,
)
from rwsteer.studies.claims import Claim, StudyResult, format_claims

from .reference import reference_matrices
from .strategies import physical_parameters, speeds

REF = Parameters.reference()
FINE = np.round(np.arange(2.0, 30.0 + 1e-9, 0.01), 10)  # 2801 speeds, 2–30 m/s


def rws_det(p: Parameters) -> float:
    """Closed-form determinant of the free rear-steered column [1/s⁴]."""
    return -p.a * p.t * p.C_F * p.C_R / (p.i_S * p.i_ST * p.J_S * p.I_z)


def fws_det(p: Parameters) -> float:
    """Closed-form determinant of the free front-steered column [1/s⁴]."""
    return p.b * p.t * p.C_F * p.C_R / (p.i_S * p.i_ST * p.J_S * p.I_z)


# ----------------------------------------------------------------- Fig. 2a
def test_reference_fws_onset_about_25_mps_and_oscillatory() -> None:
    res = onset_speed("fws-column", REF)
    assert res is not None
    assert 22.0 <= res.speed <= 28.0  # the paper's "at 25 m/s", as a ±3 m/s band
    assert res.kind == "oscillatory" and res.frequency > 0.1
    # Second computation: hand matrices change sign across the onset (±1e-4 m/s is 100×
    # the onset tolerance).
    below = np.linalg.eigvals(reference_matrices("fws-column", res.speed - 1e-4, REF)[0])
    above = np.linalg.eigvals(reference_matrices("fws-column", res.speed + 1e-4, REF)[0])
    assert below.real.max() < 0.0 < above.real.max()
    assert abs(above[np.argmax(above.real)].imag) > 0.1  # the crossing pole is complex


# ----------------------------------------------------------------- Fig. 2d
def test_onset_increases_with_column_damping() -> None:
    onsets = []
    for factor in (0.5, 1.0, 2.0):
        res = onset_speed("fws-column", REF.replace(d_S=factor * REF.d_S))
        assert res is not None and not res.at_range_start
        onsets.append(res.speed)
    # Strict increase by more than 100× the 1e-6 m/s onset tolerance.
    assert onsets[1] - onsets[0] > 1e-4
    assert onsets[2] - onsets[1] > 1e-4


# ----------------------------------------------------------------- Fig. 2e
@pytest.mark.parametrize("convention", ["iso", "paper"])
def test_reference_rws_has_real_rhp_pole_at_every_speed(convention: str) -> None:
    sweep = linearize_sweep("rws-column", FINE, REF, convention=convention)
    ev = np.linalg.eigvals(sweep.A)
    real_rhp = is_real_pole(ev) & (ev.real > 0.0)
    assert np.all(real_rhp.sum(axis=1) >= 1)
    # Independent: the hand-derived matrices at every 10th speed give the same count.
    for k in range(0, FINE.size, 10):
        A = reference_matrices("rws-column", float(FINE[k]), REF, convention)[0]
        w = np.linalg.eigvals(A)
        assert np.sum((np.abs(w.imag) == 0.0) & (w.real > 0.0)) == real_rhp[k].sum()


@pytest.mark.parametrize("convention", ["iso", "paper"])
def test_reference_rws_determinant_closed_form(convention: str) -> None:
    dets = np.linalg.det(linearize_sweep("rws-column", FINE, REF, convention=convention).A)
    # 1e-9 relative: LU determinants of these 4×4 matrices are good to ~1e-13.
    np.testing.assert_allclose(dets, rws_det(REF), rtol=1e-9)


@settings(max_examples=60)
@given(physical_parameters(), speeds(0.5, 60.0))
def test_free_rear_steered_column_always_has_real_rhp_pole(p: Parameters, v: float) -> None:
    for convention in ("iso", "paper"):
        A = linearize_sweep("rws-column", [v], p, convention=convention).A[0]
        # The determinant identity that forces the real RHP pole (1e-9 relative, as above;
        # the drawn sets keep the matrix entries within ~12 decades, so LU stays accurate).
        assert np.linalg.det(A) == pytest.approx(rws_det(p), rel=1e-9)
        w = np.linalg.eigvals(A)
        # det < 0 ⇒ an odd number of real positive poles; LAPACK returns real eigenvalues
        # of a real matrix with an imaginary part of exactly zero.
        n_real_rhp = int(np.sum((w.imag == 0.0) & (w.real > 0.0)))
        assert n_real_rhp % 2 == 1


@settings(max_examples=40)
@given(physical_parameters(), speeds(0.5, 60.0))
def test_free_front_steered_column_determinant_is_positive(p: Parameters, v: float) -> None:
    A = linearize_sweep("fws-column", [v], p).A[0]
    assert np.linalg.det(A) == pytest.approx(fws_det(p), rel=1e-9)  # tolerance as above


@settings(max_examples=25)
@given(physical_parameters())
def test_free_front_steered_instability_is_never_a_real_pole(p: Parameters) -> None:
    # det A > 0 at every speed: no real pole crosses the origin, so any onset is a pair.
    res = onset_speed("fws-column", p, speeds=np.linspace(0.5, 60.0, 240))
    if res is not None and not res.at_range_start:
        assert res.kind == "oscillatory"


# ----------------------------------------------------------------- one result API
# Small runs of each study: the API, not the numbers, is under test here.
STUDIES: dict[str, tuple[type, Callable[[], object]]] = {
    "fig2": (Fig2Result, lambda: fig2_study(REF, speeds=np.linspace(5.0, 30.0, 6))),
    "fig4": (Fig4Result, lambda: fig4_study(REF, [10.0, 20.0], n_damping=5)),
    "fig5": (Fig5Result, lambda: fig5_study(REF, [10.0], damping=1.0, t_final=1.0)),
    "validity": (ValidityResult, lambda: validity_study(REF, [11.0], steps=5)),
}
PROTOCOL_METHODS = ("claims", "summary", "claims_table", "write")


@pytest.fixture(scope="module", params=sorted(STUDIES))
def study_result(request: pytest.FixtureRequest) -> object:
    cls, run = STUDIES[request.param]
    result = run()
    assert type(result) is cls
    return result


def test_results_satisfy_the_protocol(study_result: object) -> None:
    assert isinstance(study_result, StudyResult)
    cls = type(study_result)
    # Same signatures as the protocol (names, kinds, defaults, annotations), so
    # ``force`` is keyword-only everywhere.
    for name in PROTOCOL_METHODS:
        assert inspect.signature(getattr(cls, name)) == inspect.signature(
            getattr(StudyResult, name)
        ), name
    write = inspect.signature(cls.write).parameters["force"]
    assert write.kind is inspect.Parameter.KEYWORD_ONLY and write.default is False
    assert isinstance(inspect.getattr_static(cls, "passed"), property)


def test_result_members_agree(study_result: object) -> None:
    assert isinstance(study_result, StudyResult)
    claims = study_result.claims()
    assert isinstance(claims, tuple) and claims
    assert all(isinstance(c, Claim) for c in claims)
    assert study_result.claims() == claims  # a method with a stable answer
    assert study_result.claims_table() == format_claims(claims)
    assert study_result.passed is all(c.passed for c in claims)
    rows = study_result.summary()
    assert isinstance(rows, list) and rows
    for row in rows:
        assert all(isinstance(k, str) for k in row)
        assert all(v is None or type(v) in (str, int, float, bool) for v in row.values()), row
    assert json.loads(json.dumps(rows, allow_nan=False)) == rows


def test_write_takes_force_by_keyword_only(study_result: object, tmp_path: Path) -> None:
    assert isinstance(study_result, StudyResult)
    out = tmp_path / "out"
    with pytest.raises(TypeError):
        study_result.write(out, True)  # type: ignore[call-arg]
    assert not out.exists()  # refused before anything was created
