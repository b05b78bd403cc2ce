"""Validity study: files, claims table, CLI semantics and independent numbers."""

from __future__ import annotations

import csv
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from rwsteer.cli import main
from rwsteer.models import GRAVITY, ParameterError, Parameters
from rwsteer.models.nonlinear import linear_steady_state, steady_state
from rwsteer.studies.validity import ValidityResult, validity_study

SPEEDS = (5.0, 20.0)
STEPS = 81

STEADY_COLUMNS = [
    "steered_axle",
    "speed_mps",
    "delta_deg",
    "a_y_g",
    "a_y_lin_g",
    "alpha_F_deg",
    "alpha_R_deg",
    "alpha_F_lin_deg",
    "alpha_R_lin_deg",
    "beta_deg",
    "r_radps",
    "F_F_N",
    "F_R_N",
    "a_y_error_pct",
    "force_error_F_pct",
    "force_error_R_pct",
]
THRESHOLD_COLUMNS = [
    "steered_axle",
    "speed_mps",
    "metric",
    "tolerance_pct",
    "reached",
    "delta_deg",
    "a_y_g",
    "alpha_F_deg",
    "alpha_R_deg",
    "slip_deg",
]
CLAIM_IDS = [
    f"V{n}.{metric}.{what}"
    for n in (1, 2)
    for metric in ("ay", "force")
    for what in ("region", "ay", "slip")
]

# CSV numbers carry 12 significant digits: 1e-10 relative covers the rounding of a
# product of a few of them.
RTOL_CSV = 1e-10


@pytest.fixture(scope="module")
def study() -> ValidityResult:
    return validity_study(Parameters.reference(), SPEEDS, steps=STEPS)


@pytest.fixture(scope="module")
def written(study: ValidityResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("validity")
    study.write(out)
    return out


def _rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        return list(reader.fieldnames or []), rows


def _mf(P: Parameters, axle: str, alpha: float) -> float:
    """Magic formula, written out independently of the package."""
    Fz = P.m * GRAVITY * (P.b if axle == "front" else P.a) / P.l
    D = P.mu * Fz
    B = (P.C_F if axle == "front" else P.C_R) / (P.C_mf * D)
    x = B * alpha
    return D * math.sin(P.C_mf * math.atan(x - P.E_mf * (x - math.atan(x))))


# ------------------------------------------------------------------ files
def test_files_exist_and_parse(written: Path) -> None:
    names = {p.name for p in written.iterdir()}
    expected = {
        "steady_states.csv",
        "thresholds.csv",
        "claims.csv",
        "claims.md",
        "parameters.json",
        "summary.txt",
        "validity.png",
        "validity.svg",
        "tyre.png",
        "tyre.svg",
    }
    assert expected <= names
    assert not [n for n in names if n.endswith(".partial")]
    for stem in ("validity", "tyre"):
        assert (written / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        root = ET.parse(written / f"{stem}.svg").getroot()
        assert root.tag.endswith("svg")
    header, rows = _rows(written / "steady_states.csv")
    assert header == STEADY_COLUMNS
    assert rows
    for row in rows:
        assert row["steered_axle"] in ("front", "rear")
        assert all(math.isfinite(float(row[c])) for c in STEADY_COLUMNS[1:])
    header, rows = _rows(written / "thresholds.csv")
    assert header == THRESHOLD_COLUMNS
    # 2 axles x 2 speeds x 2 metrics x 2 tolerances.
    assert len(rows) == 16
    doc = json.loads((written / "parameters.json").read_text(encoding="utf-8"))
    assert doc["parameters"] == Parameters.reference().as_dict()
    assert doc["claim"] == {"a_y_g": 0.4, "slip_deg": 5.0}
    md = (written / "claims.md").read_text(encoding="utf-8")
    assert md.startswith("| id | statement |")


def test_summary_rows_are_the_thresholds(written: Path, study: ValidityResult) -> None:
    _, th = _rows(written / "thresholds.csv")
    rows = study.summary()
    assert len(rows) == len(th) == len(study.thresholds)
    json.dumps(rows, allow_nan=False)  # not reached: None, never NaN
    for row, line, t in zip(rows, th, study.thresholds, strict=True):
        assert (row["axle"], row["metric"], row["reached"]) == (t.axle, t.metric, t.reached)
        assert row["speed"] == float(line["speed_mps"])
        assert 100 * row["tolerance"] == pytest.approx(float(line["tolerance_pct"]), rel=1e-12)
        for key in ("delta_deg", "a_y_g", "alpha_F_deg", "alpha_R_deg", "slip_deg"):
            if t.reached:
                assert row[key] == pytest.approx(float(line[key]), rel=RTOL_CSV)
            else:
                assert row[key] is None and line[key] == "nan"
    # The plain-text report that summary() used to return is summary_text().
    text = (written / "summary.txt").read_text(encoding="utf-8")
    assert text == study.summary_text() + "\n"
    assert text.startswith("First crossing of the linear model's error")


def test_figures_mark_the_claim_lines(written: Path) -> None:
    svg = (written / "validity.svg").read_text(encoding="utf-8")
    for text in ("paper: 0.4 g", "paper: 5°", "[g]", "[deg]", "[%]"):
        assert text in svg
    tyre = (written / "tyre.svg").read_text(encoding="utf-8")
    assert "paper: 5°" in tyre
    assert "slip angle α [deg]" in tyre


# ------------------------------------------------------------------ claims
def test_claims_table_has_the_expected_statements(written: Path, study: ValidityResult) -> None:
    header, rows = _rows(written / "claims.csv")
    assert header == ["id", "statement", "evidence", "criterion", "verdict"]
    assert [r["id"] for r in rows] == CLAIM_IDS
    for r in rows:
        assert r["verdict"] in ("PASS", "FAIL")
        assert ("0.4 g" in r["statement"]) or ("5 deg" in r["statement"])
    # The verdicts follow from the thresholds file (recomputed here).
    _, th = _rows(written / "thresholds.csv")
    verdict = {r["id"]: r["verdict"] == "PASS" for r in rows}
    for n, tol in ((1, "5"), (2, "10")):
        for metric, tag in (("a_y", "ay"), ("axle_force", "force")):
            hits = [
                t
                for t in th
                if t["metric"] == metric and t["tolerance_pct"] == tol and t["reached"] == "yes"
            ]
            if not hits:
                continue
            assert verdict[f"V{n}.{tag}.ay"] == (min(float(t["a_y_g"]) for t in hits) >= 0.4)
            assert verdict[f"V{n}.{tag}.slip"] == (min(float(t["slip_deg"]) for t in hits) >= 5.0)
    assert [c.id for c in study.claims()] == CLAIM_IDS


def test_region_maximum_brackets_the_grid(study: ValidityResult) -> None:
    for metric in ("a_y", "axle_force"):
        worst, _, _ = study.region_max_error(metric)
        err = study.error(metric)
        inside = (study.a_y / GRAVITY < 0.4) & (study.slip_deg < 5.0) & np.isfinite(err)
        # At least the largest grid point inside the region, at most the first outside.
        assert worst >= float(np.max(err[inside])) - 1e-15
        first_out = []
        for i in range(len(study.axles)):
            for j in range(study.speeds.size):
                k = int(np.argmin(inside[i, j]))  # first False along the sweep
                if not inside[i, j, k]:
                    first_out.append(float(err[i, j, k]))
        assert worst <= max(first_out) + 1e-15


# ------------------------------------------------------------------ numbers
def test_linear_lateral_acceleration_matches_closed_form(written: Path) -> None:
    P = Parameters.reference()
    _, rows = _rows(written / "steady_states.csv")
    for row in rows:
        v = float(row["speed_mps"])
        delta = math.radians(float(row["delta_deg"]))
        # a_y / δ_F = v² / (l + K v²) with K = m (b C_R − a C_F)/(l C_F C_R) [s²/m];
        # steering the rear axle flips the sign (the sweep steers δ_R < 0 to turn left).
        K = P.m * (P.b * P.C_R - P.a * P.C_F) / (P.l * P.C_F * P.C_R)
        gain = v * v / (P.l + K * v * v)
        sign = 1.0 if row["steered_axle"] == "front" else -1.0
        expected_g = sign * gain * delta / GRAVITY
        assert float(row["a_y_lin_g"]) == pytest.approx(expected_g, rel=RTOL_CSV)
        assert float(row["a_y_lin_g"]) > 0.0


def test_nonlinear_rows_satisfy_the_steady_state_balances(written: Path) -> None:
    P = Parameters.reference()
    _, rows = _rows(written / "steady_states.csv")
    for row in rows:
        a_y = float(row["a_y_g"]) * GRAVITY
        v = float(row["speed_mps"])
        # The unsteered axle carries F = m a_y (b or a)/l and sits on its magic formula.
        if row["steered_axle"] == "front":
            alpha, axle, lever = math.radians(float(row["alpha_R_deg"])), "rear", P.a
        else:
            alpha, axle, lever = math.radians(float(row["alpha_F_deg"])), "front", P.b
        balance = P.m * a_y * lever / P.l
        assert _mf(P, axle, alpha) == pytest.approx(balance, rel=1e-8)
        # a_y = v r in a steady state.
        assert a_y == pytest.approx(v * float(row["r_radps"]), rel=1e-9)


def test_small_steering_agrees_with_the_linear_model(study: ValidityResult) -> None:
    # First sweep point: δ ≤ 45°/81 ≈ 0.56°, deviations are O(δ²) ~ 1e-4 relative.
    assert float(np.max(study.ay_error[:, :, 0])) < 1e-3


def test_thresholds_agree_with_independent_solves(study: ValidityResult) -> None:
    P = study.params
    for t in study.thresholds:
        if not t.reached or t.metric != "a_y":
            continue
        key = "delta_F" if t.axle == "front" else "delta_R"
        delta = math.radians(t.delta_deg)
        nl = steady_state(P, t.speed, **{key: delta})
        lin = linear_steady_state(P, t.speed, **{key: delta})
        err = abs(lin.a_y - nl.a_y) / abs(nl.a_y)
        # Linear interpolation on the 81-point grid: the error curve's curvature over
        # one step moves the crossing by well under 10 % of the tolerance.
        assert err == pytest.approx(t.tolerance, rel=0.1)
        assert nl.a_y_g == pytest.approx(t.a_y_g, rel=0.02)


def test_tyre_thresholds_match_the_magic_formula(study: ValidityResult) -> None:
    # The linear tyre's error |C α − F| / F reaches a tolerance at a slip that depends on
    # the tyre only; solve it here with brentq and compare with the axle that binds.
    P = study.params

    def slip_at(axle: str, tol: float) -> float:
        Ca = P.C_F if axle == "front" else P.C_R

        def g(a: float) -> float:
            return (Ca * a - _mf(P, axle, a)) / _mf(P, axle, a) - tol

        return math.degrees(brentq(g, 1e-6, 0.5, xtol=1e-14))

    for t in study.thresholds:
        if t.metric != "axle_force":
            continue
        assert t.reached
        sF, sR = slip_at("front", t.tolerance), slip_at("rear", t.tolerance)
        # The binding axle is at its own threshold slip; the other is below its own.
        # Linear interpolation in δ on the grid: 2 % of the slip.
        dF, dR = abs(abs(t.alpha_F_deg) - sF) / sF, abs(abs(t.alpha_R_deg) - sR) / sR
        assert min(dF, dR) < 0.02
        assert abs(t.alpha_F_deg) <= sF * 1.02
        assert abs(t.alpha_R_deg) <= sR * 1.02


# ------------------------------------------------------------------ CLI
def _one_line_error(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("rwsteer: error:")
    return lines[0]


def test_cli_writes_and_refuses_non_empty_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "validity"
    argv = ["reproduce", "validity", "--out", str(out), "--speed", "11", "--steps", "21"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "V1.ay.ay" in printed
    assert "claims PASS" in printed
    assert (out / "claims.csv").is_file()
    # Status 0 although claims FAIL on the reference machine: a FAIL is a finding.
    _, claims = _rows(out / "claims.csv")
    assert any(r["verdict"] == "FAIL" for r in claims)
    # A second run into the now non-empty folder is refused with status 2, one line.
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert main(argv) == 2
    line = _one_line_error(capsys.readouterr().err)
    assert "not empty" in line
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    # --force overwrites.
    assert main([*argv, "--force"]) == 0
    capsys.readouterr()


def test_cli_check_exits_1_when_a_claim_fails(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "validity"
    argv = ["reproduce", "validity", "--out", str(out), "--speed", "11", "--steps", "21"]
    assert main([*argv, "--check"]) == 1
    captured = capsys.readouterr()
    # The files are written and the table printed as without --check ...
    _, rows = _rows(out / "claims.csv")
    failed = [r["id"] for r in rows if r["verdict"] == "FAIL"]
    assert failed and [r["id"] for r in rows] == CLAIM_IDS
    assert f"{len(rows) - len(failed)} of {len(rows)} claims PASS; wrote" in captured.out
    assert "First crossing of the linear model's error" in captured.out  # summary_text()
    # ... and one line on stderr names the failed claims.
    err = captured.err.strip().splitlines()
    assert err == [f"rwsteer: check failed: {len(failed)} of 12 claims FAIL: " + ", ".join(failed)]


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--speed", "-1"], "speed"),
        (["--steps", "2"], "steps"),
        (["--max-steer", "100"], "max_steer"),
        (["--set", "mu=-1"], "mu"),
    ],
)
def test_cli_bad_input_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], match: str
) -> None:
    argv = ["reproduce", "validity", "--out", str(tmp_path / "x"), *extra]
    assert main(argv) == 2
    assert match in _one_line_error(capsys.readouterr().err)


def test_study_validation() -> None:
    P = Parameters.reference()
    with pytest.raises(ParameterError, match="axles"):
        validity_study(P, (11.0,), axles=("middle",))
    with pytest.raises(ParameterError, match="tolerances"):
        validity_study(P, (11.0,), tolerances=(1.5,))
    with pytest.raises(ParameterError, match="steps"):
        validity_study(P, (11.0,), steps=3)
    with pytest.raises(ParameterError, match="speed"):
        validity_study(P, (0.0,))
    with pytest.raises(ParameterError, match="metric"):
        validity_study(P, (11.0,), steps=5).error("slip")


def test_the_docs_page_quotes_the_default_study() -> None:
    """docs/validity.md quotes the default run (5, 11, 20 m/s; 241 steps): every number
    it prints is recomputed here, formatted as on the page, and looked up in it."""
    page = (Path(__file__).resolve().parent.parent / "docs" / "validity.md").read_text()
    res = validity_study(Parameters.reference())
    n_pass = sum(c.passed for c in res.claims())
    assert f"**{n_pass} of {len(res.claims())} claims pass**" in page
    ay5 = res.threshold("rear", 5.0, "a_y", 0.05)
    ay10 = res.threshold("rear", 5.0, "a_y", 0.10)
    assert (
        f"| lateral acceleration 5 % | {ay5.a_y_g:.3f} g, {ay5.alpha_F_deg:.2f}° front slip" in page
    )
    assert (
        f"| lateral acceleration 10 % | {ay10.a_y_g:.3f} g, {ay10.alpha_F_deg:.2f}° front slip"
        in page
    )
    f5 = res.threshold("front", 5.0, "axle_force", 0.05)
    r5 = res.threshold("rear", 5.0, "axle_force", 0.05)
    assert f"| axle force 5 % | {f5.a_y_g:.3f} g, {r5.slip_deg:.2f}° slip" in page
    f10 = res.threshold("front", 5.0, "axle_force", 0.10)
    r10 = res.threshold("rear", 5.0, "axle_force", 0.10)
    assert f"| axle force 10 % | {f10.a_y_g:.3f} g, {r10.slip_deg:.2f}° slip" in page
    eF, eR = res.tyre_error_at(5.0)
    assert f"{100 * eF:.1f} % (front) and {100 * eR:.1f} % (rear)" in page
    assert f"about **{ay5.a_y_g:.2f} g** and **{ay5.alpha_F_deg:.1f}°**" in page
