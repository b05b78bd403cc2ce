"""Fig. 4 and Fig. 5 studies: computed numbers, files, claims and ``rwsteer reproduce``.

Independent references: the hand-derived steer-by-wire matrices of
``tests/reference.py``, the closed-form emulation gain written out below from the
voltage law (``docs/models.md``), a pole-region test written directly from the
definitions ``Re s <= −σ`` and ``−Re s >= ζ |s|``, python-control's
``forced_response`` and the steady state ``−C A_cl⁻¹ B_τ``.
"""

from __future__ import annotations

import csv
import xml.etree.ElementTree as ET
from pathlib import Path

import control
import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray

from rwsteer._io import OutputExistsError
from rwsteer.cli import main
from rwsteer.design import DEFAULT_REGION, PoleRegion, damping_schedule
from rwsteer.models import ParameterError, Parameters
from rwsteer.studies.fig4 import DEFAULT_FIG4_REGION, Fig4Result, fig4_study
from rwsteer.studies.fig5 import AGREEMENT_TOL, MOTION_SIGNALS, SIGNALS, Fig5Result, fig5_study

from .reference import reference_matrices

FloatArray = NDArray[np.float64]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
REF = Parameters.reference()
CLAIMS_HEADER = ["id", "statement", "evidence", "criterion", "verdict"]


# ----------------------------------------------------------------- independent references
def closed_form_gain(p: Parameters, v: float, d: float) -> FloatArray:
    """Emulation gain ``u = −K x``, ``x = [β, r, φ̇, φ]``, convention ``iso`` (s_R = −1).

    From ``u = −g φ/(i_H i_S) − s_R g β − s_R g a r/v + (K_B − R d/(K_M i_H²)) φ̇`` with
    ``g = R t C_F / (K_M i_H i_M)`` (back-EMF compensation on).
    """
    g = p.R * p.t * p.C_F / (p.K_M * p.i_H * p.i_M)
    s_R = -1.0
    return np.array(
        [s_R * g, s_R * g * p.a / v, p.R * d / (p.K_M * p.i_H**2) - p.K_B, g / (p.i_H * p.i_S)]
    )


def closed_loop(v: float, d: float, *, full: bool = False) -> tuple[FloatArray, FloatArray]:
    """Hand-derived ``A − B_u K`` and the driver-torque column ``B_τ``."""
    A, B, _, _ = reference_matrices("sbw-full" if full else "sbw", v, REF)
    K = closed_form_gain(REF, v, d)
    if full:
        K = np.append(K, 0.0)  # the current is not fed back
    return A - np.outer(B[:, 0], K), B[:, 1].copy()


def region_margin(poles: ArrayLike, decay: float, zeta: float) -> float:
    """``min(−Re s − σ, −Re s − ζ|s|)`` over the poles: ``>= 0`` iff all are in the region."""
    s = np.asarray(poles, dtype=complex)
    return float(min((-s.real - decay).min(), (-s.real - zeta * np.abs(s)).min()))


def output_matrix(K: FloatArray, full: bool) -> FloatArray:
    """Rows ``[β, r, θ, u, i]`` of the closed loop ``u = −K x``."""
    n = K.size
    C = np.zeros((5, n))
    C[0, 0] = C[1, 1] = 1.0
    C[2, 3] = 1.0 / REF.i_H  # θ = φ / i_H
    C[3] = -K
    if full:
        C[4, 4] = 1.0
    else:  # i = (u − K_B φ̇)/R
        C[4] = -K / REF.R
        C[4, 2] -= REF.K_B / REF.R
    return C


def assert_within(actual: FloatArray, desired: FloatArray, tol: FloatArray) -> None:
    """``|actual − desired| <= tol`` element-wise, ``tol`` per signal (last axis)."""
    err = np.abs(np.asarray(actual) - np.asarray(desired))
    assert np.all(err <= tol), f"largest error {err.max(axis=tuple(range(err.ndim - 1)))} > {tol}"


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def check_figure_files(stem: Path) -> None:
    assert Path(f"{stem}.png").read_bytes().startswith(PNG_SIGNATURE)
    root = ET.parse(f"{stem}.svg").getroot()
    assert root.tag.endswith("svg")


# ----------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def fig4() -> Fig4Result:
    return fig4_study()


@pytest.fixture(scope="module")
def fig5() -> Fig5Result:
    return fig5_study()


@pytest.fixture(scope="module")
def fig4_dir(fig4: Fig4Result, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fig4") / "out"
    fig4.write(out)
    return out


@pytest.fixture(scope="module")
def fig5_dir(fig5: Fig5Result, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fig5") / "out"
    fig5.write(out)
    return out


# ----------------------------------------------------------------- Fig. 4 numbers
def test_closed_form_gain_is_the_library_gain() -> None:
    # Guard of the reference itself: the closed form and the CasADi Jacobian agree to
    # rounding (entries up to ~6 V/rad; 1e-12 absolute is a few hundred ulps).
    from rwsteer.design import emulation_gain

    for v, d in ((10.0, 0.0), (20.0, 1.3), (35.0, 7.0)):
        np.testing.assert_allclose(
            emulation_gain(REF, v, d), closed_form_gain(REF, v, d), rtol=0, atol=1e-12
        )


def test_fig4_defaults(fig4: Fig4Result) -> None:
    np.testing.assert_array_equal(fig4.speeds, [10.0, 20.0])
    assert fig4.region == DEFAULT_FIG4_REGION == DEFAULT_REGION
    assert fig4.dampings.shape == (251,)
    assert fig4.dampings[0] == 0.0 and fig4.dampings[-1] == 5.0
    assert fig4.poles.shape == (2, 251, 4)


def test_fig4_poles_are_the_independent_closed_loop_poles(fig4: Fig4Result) -> None:
    for k, v in enumerate(fig4.speeds):
        for i in (0, 17, 125, 250):
            Acl, _ = closed_loop(float(v), float(fig4.dampings[i]))
            want = np.sort_complex(np.linalg.eigvals(Acl))
            # Hand matrices vs CasADi: entries agree to ~1e-15 relative; eigenvalues of
            # this 4×4 (norm ~3e3) then agree to ~1e-12 absolute; 1e-9 of the largest pole.
            scale = float(np.abs(want).max())
            np.testing.assert_allclose(
                np.sort_complex(fig4.poles[k, i]), want, rtol=0, atol=1e-9 * scale
            )


def test_fig4_undamped_loop_is_unstable(fig4: Fig4Result) -> None:
    for k, v in enumerate(fig4.speeds):
        Acl, _ = closed_loop(float(v), 0.0)
        abscissa = float(np.linalg.eigvals(Acl).real.max())
        assert abscissa > 0.0
        # Same eigenvalue problem from two derivations: rounding only (abscissa ~0.5 1/s).
        assert fig4.abscissa_undamped[k] == pytest.approx(abscissa, abs=1e-10)


@pytest.mark.parametrize("which", ["optimal", "stability"])
def test_fig4_damping_is_minimal_and_inside(fig4: Fig4Result, which: str) -> None:
    schedule = fig4.optimal if which == "optimal" else fig4.stability
    decay, zeta = (0.2, 0.2) if which == "optimal" else (0.0, 0.0)
    assert schedule.region == (DEFAULT_REGION if which == "optimal" else PoleRegion())
    assert np.all(schedule.feasible)
    for k, v in enumerate(fig4.speeds):
        d = float(schedule.damping[k])
        at = region_margin(np.linalg.eigvals(closed_loop(float(v), d)[0]), decay, zeta)
        below = region_margin(np.linalg.eigvals(closed_loop(float(v), d - 1e-3)[0]), decay, zeta)
        # d* sits a relative 1e-9 inside the boundary: the independently computed poles are
        # inside (their rounding, ~1e-12, is far below the ~1e-10 margin) ...
        assert at > 0.0, (v, d, at)
        # ... and 1e-3 N m s/rad less leaves the region clearly (the slowest crossing on the
        # reference machine moves the margin by > 0.1 1/s per N m s/rad).
        assert below < -1e-5, (v, d, below)
        # Strictly inside the first feasible interval, which starts at the boundary value.
        lo, hi = schedule.intervals[k][0]
        assert lo < d < hi
        assert d - lo <= 1e-8 * max(1.0, lo)  # the documented 1e-9 relative step inside


def test_fig4_more_speed_needs_more_damping(fig4: Fig4Result) -> None:
    # The paper's §3 statement (Fig. 4a vs 4b), on independent numbers: the stabilising
    # damping of 10 m/s no longer stabilises at 20 m/s.
    d10 = float(fig4.stability.damping[0])
    Acl20, _ = closed_loop(20.0, d10)
    assert np.linalg.eigvals(Acl20).real.max() > 0.0
    assert fig4.stability.damping[1] > d10
    assert fig4.optimal.damping[1] > fig4.optimal.damping[0]


def test_fig4_claims(fig4: Fig4Result) -> None:
    claims = fig4.claims()
    assert [c.id for c in claims] == ["4a", "4b", "4c", "4d"]
    # The reference machine reproduces every §3 statement.
    assert all(c.passed and c.verdict == "PASS" for c in claims), claims
    by_id = {c.id: c for c in claims}
    for k, v in enumerate(fig4.speeds):
        assert f"{v:g} m/s: {fig4.abscissa_undamped[k]:+.3g}" in by_id["4a"].evidence
        assert f"{v:g} m/s: {fig4.stability.damping[k]:.4g}" in by_id["4b"].evidence
        assert f"{v:g} m/s: {fig4.optimal.damping[k]:.4g}" in by_id["4c"].evidence
    assert DEFAULT_REGION.describe() in by_id["4c"].statement


def test_fig4_summary_rows(fig4: Fig4Result, fig4_dir: Path) -> None:
    rows = fig4.summary()
    assert [r["speed"] for r in rows] == fig4.speeds.tolist()
    _, csv_rows = read_csv(fig4_dir / "fig4_optimal.csv")
    for k, (row, line) in enumerate(zip(rows, csv_rows, strict=True)):
        assert row["abscissa_undamped"] == fig4.abscissa_undamped[k]
        assert row["d_stable"] == pytest.approx(float(line[1]), rel=1e-11)  # 12 digits
        assert row["stable_feasible"] is (line[2] == "True")
        assert row["d_optimal"] == pytest.approx(float(line[3]), rel=1e-11)
        assert row["region_feasible"] is (line[4] == "True")
        assert row["region_margin"] == pytest.approx(float(line[5]), rel=1e-5)  # 6 digits
    assert fig4.passed


def test_fig4_single_speed_has_no_speed_claim() -> None:
    res = fig4_study(REF, [15.0], PoleRegion(decay=0.1), n_damping=11)
    assert [c.id for c in res.claims()] == ["4a", "4b", "4c"]
    assert res.poles.shape == (1, 11, 4)


def test_fig4_infeasible_region_is_reported_with_the_best_margin() -> None:
    region = PoleRegion(decay=3.0)
    res = fig4_study(REF, [10.0], region, n_damping=5)
    assert not res.optimal.feasible[0]
    assert res.optimal.intervals[0] == ()
    claim = next(c for c in res.claims() if c.id == "4c")
    assert not claim.passed and "10 m/s: none" in claim.evidence
    # The returned d maximises the margin: no damping on a fine independent grid of the
    # search range does better (the grid resolves the margin to ~1e-3 1/s; 1e-6 allows the
    # optimiser's tolerance).
    d_best = float(res.optimal.damping[0])
    grid = np.linspace(*res.optimal.d_range, 2001)
    margins = [region_margin(np.linalg.eigvals(closed_loop(10.0, d)[0]), 3.0, 0.0) for d in grid]
    at_best = region_margin(np.linalg.eigvals(closed_loop(10.0, d_best)[0]), 3.0, 0.0)
    assert at_best < 0.0
    assert max(margins) <= at_best + 1e-6
    assert res.optimal.margin[0] == pytest.approx(at_best, abs=1e-9)


def test_fig4_full_plant() -> None:
    res = fig4_study(REF, [10.0], n_damping=3, full=True)
    assert res.poles.shape == (1, 3, 5)
    for i, d in enumerate(res.dampings):
        want = np.sort_complex(np.linalg.eigvals(closed_loop(10.0, float(d), full=True)[0]))
        scale = float(np.abs(want).max())  # the electrical pole, ~ −400 1/s
        np.testing.assert_allclose(np.sort_complex(res.poles[0, i]), want, atol=1e-9 * scale)


# ----------------------------------------------------------------- Fig. 4 files
def test_fig4_files(fig4: Fig4Result, fig4_dir: Path) -> None:
    names = {p.name for p in fig4_dir.iterdir()}
    expected = {f"fig4_v{v:g}.{ext}" for v in (10, 20) for ext in ("png", "svg", "csv")}
    assert names == expected | {"fig4_optimal.csv", "claims.csv", "claims.md"}
    for k, v in enumerate(fig4.speeds):
        stem = fig4_dir / f"fig4_v{v:g}"
        check_figure_files(stem)
        header, rows = read_csv(Path(f"{stem}.csv"))
        assert header == ["damping_Nms_per_rad", "pole", "re", "im"]
        assert len(rows) == 251 * 4
        values = np.array([[float(x) for x in r] for r in rows])
        np.testing.assert_allclose(values[:, 0].reshape(251, 4)[:, 0], fig4.dampings, rtol=1e-11)
        assert values[:4, 1].tolist() == [0.0, 1.0, 2.0, 3.0]
        poles = (values[:, 2] + 1j * values[:, 3]).reshape(251, 4)
        # 12 significant digits in the file.
        np.testing.assert_allclose(poles, fig4.poles[k], rtol=1e-11, atol=1e-11)
    header, rows = read_csv(fig4_dir / "fig4_optimal.csv")
    assert header == [
        "speed_m_per_s",
        "d_stable_Nms_per_rad",
        "stable_feasible",
        "d_opt_Nms_per_rad",
        "region_feasible",
        "region_margin_per_s",
    ]
    assert len(rows) == 2
    for k, row in enumerate(rows):
        assert float(row[0]) == fig4.speeds[k]
        assert float(row[1]) == pytest.approx(fig4.stability.damping[k], rel=1e-11)
        assert row[2] == "True" and row[4] == "True"
        assert float(row[3]) == pytest.approx(fig4.optimal.damping[k], rel=1e-11)
        assert float(row[5]) == pytest.approx(fig4.optimal.margin[k], rel=1e-5)  # 6 digits
    header, rows = read_csv(fig4_dir / "claims.csv")
    assert header == CLAIMS_HEADER
    claims = fig4.claims()
    assert rows == [[c.id, c.statement, c.evidence, c.criterion, c.verdict] for c in claims]
    md = (fig4_dir / "claims.md").read_text(encoding="utf-8").splitlines()
    assert md[0] == "| id | statement | evidence | criterion | verdict |"
    assert len(md) == 2 + len(claims)
    assert all(line.startswith(f"| {c.id} |") for line, c in zip(md[2:], claims, strict=True))
    assert not list(fig4_dir.glob(".*.partial"))


def test_fig4_write_refuses_a_non_empty_folder(tmp_path: Path) -> None:
    small = fig4_study(REF, [10.0], n_damping=3)  # one figure per write keeps this quick
    out = tmp_path / "f4"
    small.write(out)
    stamp = (out / "claims.csv").stat().st_mtime_ns
    with pytest.raises(OutputExistsError, match="force"):
        small.write(out)
    assert (out / "claims.csv").stat().st_mtime_ns == stamp
    assert len(small.write(out, force=True)) == 6


def test_fig4_plot_labels(fig4: Fig4Result) -> None:
    fig = fig4.plot(1)
    titles = [ax.get_title() for ax in fig.axes]
    assert any("v = 20 m/s" in t for t in titles)
    labels = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts]
    assert any(f"optimal d* = {fig4.optimal.damping[1]:.3g}" in lab for lab in labels)
    assert any("decay limit" in lab for lab in labels)
    assert any("damping limit" in lab for lab in labels)


# ----------------------------------------------------------------- Fig. 5 numbers
def test_fig5_default_damping_is_the_fig4_optimum(fig4: Fig4Result, fig5: Fig5Result) -> None:
    np.testing.assert_array_equal(fig5.speeds, fig4.speeds)
    np.testing.assert_array_equal(fig5.damping, fig4.optimal.damping)
    assert fig5.t.shape == (4001,) and fig5.t[-1] == 10.0
    assert fig5.reduced.shape == fig5.full.shape == (2, 4001, 5)


@pytest.fixture(scope="module")
def fig5_long() -> Fig5Result:
    # 60 s: the slowest mode (Re s ≈ −0.44 1/s at 20 m/s) has decayed by e^{-26}; the step
    # 2.5 ms resolves L/R = 2.6 ms.
    return fig5_study(t_final=60.0, n_steps=24_000)


def test_fig5_steady_state_is_the_dc_gain(fig5_long: Fig5Result) -> None:
    for k, v in enumerate(fig5_long.speeds):
        d = float(fig5_long.damping[k])
        for full, resp in ((False, fig5_long.reduced), (True, fig5_long.full)):
            Acl, Btau = closed_loop(float(v), d, full=full)
            K = closed_form_gain(REF, float(v), d)
            C = output_matrix(np.append(K, 0.0) if full else K, full)
            dc = -C @ np.linalg.solve(Acl, Btau)
            peak = np.abs(resp[k]).max(axis=0)
            # Transient left after 60 s: e^{-0.44·60} ≈ 3e-12 relative; 1e-9 of the peak.
            assert_within(resp[k, -1], dc, 1e-9 * peak)
        # Hand-wheel equilibrium K_M i + τ_D / i_H = 0 with φ̇ = 0 and i = u / R: the
        # current and voltage that hold a unit driver torque do not depend on the design.
        i_ss = -1.0 / (REF.i_H * REF.K_M)
        for resp in (fig5_long.reduced, fig5_long.full):
            assert resp[k, -1, 4] == pytest.approx(i_ss, rel=1e-9)
            assert resp[k, -1, 3] == pytest.approx(REF.R * i_ss, rel=1e-9)


def test_fig5_responses_match_python_control(fig5: Fig5Result) -> None:
    for k, v in enumerate(fig5.speeds):
        d = float(fig5.damping[k])
        for full, resp in ((False, fig5.reduced), (True, fig5.full)):
            Acl, Btau = closed_loop(float(v), d, full=full)
            K = closed_form_gain(REF, float(v), d)
            C = output_matrix(np.append(K, 0.0) if full else K, full)
            sys = control.ss(Acl, Btau.reshape(-1, 1), C, np.zeros((5, 1)))
            y = np.asarray(
                control.forced_response(sys, fig5.t, np.ones_like(fig5.t)).outputs
            ).reshape(5, -1)
            peak = np.abs(y).max(axis=1)
            # Two exact discretisations of the same step (4000 steps): rounding only,
            # measured ~3e-14 of each signal's peak.
            assert_within(resp[k], y.T, 1e-10 * peak)


def test_fig5_reduced_and_full_agree_as_claimed(fig5: Fig5Result) -> None:
    peak = np.abs(fig5.reduced).max(axis=1)
    rel = np.abs(fig5.full - fig5.reduced).max(axis=1) / peak
    np.testing.assert_allclose(fig5.relative_difference(), rel, rtol=1e-12)
    # The claim of the study: the motion signals agree to 1 % of their peak.
    assert AGREEMENT_TOL == 0.01 and MOTION_SIGNALS == 3
    assert np.all(rel[:, :MOTION_SIGNALS] < AGREEMENT_TOL)
    claims = fig5.claims()
    assert [c.id for c in claims] == ["5a", "5b"]
    assert all(c.passed for c in claims)
    for k, c in enumerate(claims):
        assert f"v = {fig5.speeds[k]:g} m/s" in c.statement
        for j, (name, _) in enumerate(SIGNALS):
            assert f"{name} {rel[k, j]:.2e}" in c.evidence


def test_fig5_summary_rows(fig5: Fig5Result) -> None:
    rel = fig5.relative_difference()
    rows = fig5.summary()
    assert len(rows) == fig5.speeds.size
    for k, row in enumerate(rows):
        assert row["speed"] == fig5.speeds[k] and row["damping"] == fig5.damping[k]
        assert [row[f"rel_diff_{name}"] for name, _ in SIGNALS] == rel[k].tolist()
        assert row["motion_agrees"] is fig5.claims()[k].passed
    assert fig5.passed


def test_fig5_given_damping_and_failed_agreement() -> None:
    # A scalar damping is used at every speed. With a hand-wheel torque step of the
    # *unstable* undamped loop the two models drift apart: the claim must fail then.
    res = fig5_study(REF, [20.0], damping=0.0, t_final=20.0, n_steps=8000)
    assert res.damping.tolist() == [0.0]
    Acl, _ = closed_loop(20.0, 0.0)
    assert np.linalg.eigvals(Acl).real.max() > 0.0
    rel = np.abs(res.full - res.reduced).max(axis=1) / np.abs(res.reduced).max(axis=1)
    # The unstable modes grow at slightly different rates in the two models: after 20 s
    # they differ by tens of per cent of the peak, far beyond the 1 % criterion.
    assert np.all(rel[0, :MOTION_SIGNALS] > 10 * AGREEMENT_TOL)
    claim = res.claims()[0]
    assert not claim.passed and claim.verdict == "FAIL"
    assert not res.passed and res.summary()[0]["motion_agrees"] is False
    res2 = fig5_study(REF, [10.0, 20.0], damping=2.0, n_steps=4000)
    assert res2.damping.tolist() == [2.0, 2.0]


def test_fig5_rejects_a_step_longer_than_the_electrical_time_constant() -> None:
    with pytest.raises(ParameterError, match="electrical time constant"):
        fig5_study(t_final=10.0, n_steps=1000)  # 10 ms > L/R = 2.6 ms
    with pytest.raises(ParameterError, match="damping"):
        fig5_study(damping=-1.0)


def test_fig5_region_sets_the_damping() -> None:
    region = PoleRegion(decay=0.3, damping_ratio=0.3)
    res = fig5_study(REF, [12.0], region=region)
    sched = damping_schedule(REF, [12.0], region)
    assert res.damping[0] == sched.damping[0]


# ----------------------------------------------------------------- Fig. 5 files
def test_fig5_files(fig5: Fig5Result, fig5_dir: Path) -> None:
    names = {p.name for p in fig5_dir.iterdir()}
    expected = {f"fig5_v{v:g}.{ext}" for v in (10, 20) for ext in ("png", "svg", "csv")}
    assert names == expected | {"claims.csv", "claims.md"}
    signal_names = [n for n, _ in SIGNALS]
    for k, v in enumerate(fig5.speeds):
        stem = fig5_dir / f"fig5_v{v:g}"
        check_figure_files(stem)
        header, rows = read_csv(Path(f"{stem}.csv"))
        assert header == [
            "t_s",
            *(f"{n}_reduced" for n in signal_names),
            *(f"{n}_full" for n in signal_names),
        ]
        assert len(rows) == fig5.t.size
        values = np.array([[float(x) for x in r] for r in rows])
        np.testing.assert_allclose(values[:, 0], fig5.t, rtol=1e-6)  # 6 digits for t
        # 10 significant digits for the signals.
        np.testing.assert_allclose(values[:, 1:6], fig5.reduced[k], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(values[:, 6:], fig5.full[k], rtol=1e-9, atol=1e-15)
    header, rows = read_csv(fig5_dir / "claims.csv")
    assert header == CLAIMS_HEADER
    assert [r[0] for r in rows] == ["5a", "5b"]
    assert [r[4] for r in rows] == ["PASS", "PASS"]
    md = (fig5_dir / "claims.md").read_text(encoding="utf-8").splitlines()
    assert len(md) == 4 and md[2].startswith("| 5a |") and md[3].startswith("| 5b |")


def test_fig5_write_refuses_a_non_empty_folder(tmp_path: Path) -> None:
    small = fig5_study(REF, [10.0], damping=1.0)
    out = tmp_path / "f5"
    out.mkdir()
    (out / "keep.txt").write_text("user data", encoding="utf-8")
    with pytest.raises(OutputExistsError, match="force"):
        small.write(out)
    assert {p.name for p in out.iterdir()} == {"keep.txt"}
    assert len(small.write(out, force=True)) == 5
    assert (out / "keep.txt").read_text(encoding="utf-8") == "user data"


def test_fig5_plot_panels(fig5: Fig5Result) -> None:
    fig = fig5.plot(0)
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert ylabels == [label for _, label in SIGNALS]
    assert fig.axes[-1].get_xlabel() == "time t [s]"
    assert "v = 10 m/s" in fig.axes[0].get_title()


# ----------------------------------------------------------------- CLI
def _claim_rows(stdout: str, ids: list[str]) -> dict[str, str]:
    rows = {}
    for line in stdout.splitlines():
        key = line.split(" ", 1)[0]
        if key in ids:
            rows[key] = line
    return rows


def test_cli_fig4(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fig4"
    assert main(["reproduce", "fig4", "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    rows = _claim_rows(stdout, ["4a", "4b", "4c", "4d"])
    assert set(rows) == {"4a", "4b", "4c", "4d"}
    assert all("PASS" in r for r in rows.values())
    assert f"wrote 9 files to {out}" in stdout
    assert (out / "fig4_v10.png").read_bytes().startswith(PNG_SIGNATURE)
    # Again into the now non-empty folder: refused with one line; --force overwrites.
    assert main(["reproduce", "fig4", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--force" in err
    assert main(["reproduce", "fig4", "--out", str(out), "--force", "--speed", "12"]) == 0
    assert "wrote 6 files" in capsys.readouterr().out
    assert (out / "fig4_v12.svg").is_file()
    # Every claim passes on the reference machine, so --check keeps status 0.
    assert (
        main(["reproduce", "fig4", "--out", str(out), "--force", "--speed", "12", "--check"]) == 0
    )
    captured = capsys.readouterr()
    assert "3 of 3 claims PASS; wrote 6 files" in captured.out and captured.err == ""


def test_cli_fig4_speed_and_region(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fig4"
    argv = [
        "reproduce",
        "fig4",
        "--out",
        str(out),
        "--speed",
        "15",
        "--region",
        "decay=0.1,damping_ratio=0",
    ]
    assert main(argv) == 0
    stdout = capsys.readouterr().out
    assert "Re s <= -0.1" in stdout
    assert set(_claim_rows(stdout, ["4a", "4b", "4c", "4d"])) == {"4a", "4b", "4c"}
    assert (out / "fig4_v15.csv").is_file()
    _, rows = read_csv(out / "fig4_optimal.csv")
    d_opt = float(rows[0][3])
    margin = region_margin(np.linalg.eigvals(closed_loop(15.0, d_opt)[0]), 0.1, 0.0)
    below = region_margin(np.linalg.eigvals(closed_loop(15.0, d_opt - 1e-3)[0]), 0.1, 0.0)
    # The CSV keeps 12 digits of d*, which sits 1e-9 relative inside: still inside.
    assert margin >= 0.0 and below < 0.0


def test_cli_fig5(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fig5"
    assert main(["reproduce", "fig5", "--out", str(out), "--damping", "2"]) == 0
    stdout = capsys.readouterr().out
    rows = _claim_rows(stdout, ["5a", "5b"])
    assert set(rows) == {"5a", "5b"} and all("PASS" in r for r in rows.values())
    assert f"wrote 8 files to {out}" in stdout
    header, data = read_csv(out / "fig5_v10.csv")
    assert len(data) == 4001 and len(header) == 11


@pytest.mark.parametrize("target", ["fig4", "fig5"])
@pytest.mark.parametrize(
    "argv",
    [
        ["--speed", "0"],
        ["--speed", "-5"],
        ["--speed", "fast"],
        ["--region", "decay=-1"],
        ["--region", "decay=0.2,speed=3"],
        ["--region", "damping_ratio=abc"],
        ["--set", "m=-1"],
        ["--vehicle", "no-such-machine"],
    ],
)
def test_cli_bad_input_exit_2_one_line(
    target: str, argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    assert main(["reproduce", target, "--out", str(out), *argv]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rwsteer"), captured.err
    assert "Traceback" not in captured.err
    assert captured.out == ""
    assert not out.exists() or not any(out.iterdir())  # nothing written


def test_cli_fig5_negative_damping(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    assert main(["reproduce", "fig5", "--out", str(out), "--damping", "-1"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "damping" in err
    assert not out.exists() or not any(out.iterdir())
