"""``rwsteer design`` and ``rwsteer certify``: the JSON documents, tables and bad input.

Every number printed is checked against a second computation: gains against the Python
API (``emulation_gain``, ``damping_schedule``, ``lqr_design``, ``feel_lqr_design``) and
python-control's ``lqr`` with weights rebuilt by hand from the documented Bryson maxima;
closed loops against ``linearize``; poles against ``numpy.linalg.eigvals``; LMI
certificates by re-checking ``P ≻ 0`` and the region LMIs in numpy, for the robust
certificate on densely sampled true closed loops of the stiffness box.
"""

from __future__ import annotations

import itertools
import json
import math
from typing import Any

import control
import numpy as np
import pytest
from numpy.typing import NDArray

from rwsteer.cli import main
from rwsteer.design import (
    DEFAULT_REGION,
    PoleRegion,
    damping_schedule,
    emulation_gain,
    emulation_gains,
    feel_lqr_design,
    lqr_design,
    optimal_damping,
)
from rwsteer.models import Parameters, linearize, linearize_sweep

from .cli import run

FloatArray = NDArray[np.float64]
REF = Parameters.reference()
METHODS = ("emulation", "optimal-damping", "feel-optimal", "lqr", "feel-lqr")
FULL_METHODS = ("emulation", "optimal-damping", "lqr", "feel-lqr")  # feel-optimal refuses --full
# The schema of the issue, plus "options" (the design options used, defaults resolved),
# which the one design entry point added.
TOP_KEYS = {"method", "states", "input", "parameters", "region", "results", "options"}
ROW_KEYS = {
    "speed",
    "K",
    "damping",
    "poles",
    "A_cl",
    "Q",
    "R",
    "N",
    "in_region",
    "certificate",
}
STATUSES = {"certified", "not-certified", "infeasible"}
MIRROR = np.diag([1.0, 1.0, -1.0, -1.0])  # θ → −θ between the conventions (sbw states)


# ----------------------------------------------------------------- helpers
def design_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, Any]:
    code, out, err = run(capsys, "design", "--json", *argv)
    assert code == 0, err
    assert err == ""
    doc: dict[str, Any] = json.loads(out)
    return doc


def region_of(doc: dict[str, Any]) -> PoleRegion:
    r = doc["region"]
    freq = math.inf if r["frequency"] is None else r["frequency"]
    return PoleRegion(decay=r["decay"], damping_ratio=r["damping_ratio"], frequency=freq)


def jacobi_max_eig(M: FloatArray) -> float:
    """Largest eigenvalue of ``D^{-1/2} M D^{-1/2}``, ``D = |diag M|``.

    A congruence, so it has the sign pattern of ``M``'s eigenvalues, but is independent
    of the (large) scaling differences between the states.
    """
    M = 0.5 * (M + M.T)
    d = np.sqrt(np.abs(np.diag(M)))
    return float(np.linalg.eigvalsh(M / np.outer(d, d)).max())


def region_lmis(A: FloatArray, P: FloatArray, region: PoleRegion) -> list[FloatArray]:
    """Chilali–Gahinet matrices written out from the region's definition."""
    AP = A @ P
    mats = [AP + AP.T + 2.0 * region.decay * P]
    if region.damping_ratio > 0:
        th = math.acos(region.damping_ratio)
        X, Y = AP + AP.T, AP - AP.T
        mats.append(
            np.block([[math.sin(th) * X, math.cos(th) * Y], [-math.cos(th) * Y, X * math.sin(th)]])
        )
    if math.isfinite(region.frequency):
        w = region.frequency
        mats.append(np.block([[-w * P, AP], [AP.T, -w * P]]))
    return mats


def assert_certificate_sound(row: dict[str, Any], region: PoleRegion) -> None:
    cert = row["certificate"]
    assert cert["status"] in STATUSES
    A = np.array(row["A_cl"])
    poles = np.linalg.eigvals(A)
    if cert["status"] == "certified":
        assert row["in_region"] is True
        assert region.contains(poles) and region.margin(poles) > 0.0
        P = np.array(cert["P"])
        # JSON keeps every digit; P = T P̃ T with a power-of-two T is exactly symmetric.
        np.testing.assert_array_equal(P, P.T)
        dP = np.sqrt(np.diag(P))
        # Solver margin ~1e-6 of the scale; the Jacobi-scaled matrices are O(1), so a
        # certified P must be clearly definite there (-1e-9 is far above rounding).
        assert np.linalg.eigvalsh(P / np.outer(dP, dP)).min() > 1e-9
        for M in region_lmis(A, P, region):
            assert jacobi_max_eig(M) < -1e-9
    if cert["status"] == "infeasible":
        assert row["in_region"] is False
        assert not region.contains(poles)


def bryson_by_hand(p: Parameters, full: bool = False) -> tuple[FloatArray, FloatArray]:
    """Bryson weights from the maxima documented in ``rwsteer.design.lqr``.

    β 2°, r 5°/s, hand-wheel rate 2 rad/s and angle 90° (times ``i_H`` at the motor
    shaft), current 50 A, voltage ``U_max``.
    """
    x_max = [math.radians(2.0), math.radians(5.0), 2.0 * p.i_H, math.radians(90.0) * p.i_H]
    if full:
        x_max.append(50.0)
    return np.diag(1.0 / np.array(x_max) ** 2), np.array([[1.0 / p.U_max**2]])


# ----------------------------------------------------------------- JSON for every method
@pytest.fixture(scope="module")
def documents() -> dict[str, dict[str, Any]]:
    """``design --json`` of every method at 10 and 20 m/s (certificates included)."""
    import contextlib
    import io

    docs = {}
    for method in METHODS:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = main(["design", "--method", method, "--speed", "10", "--speed", "20", "--json"])
        assert code == 0
        docs[method] = json.loads(buf.getvalue())
    return docs


@pytest.mark.parametrize("method", METHODS)
def test_json_keys_are_those_of_the_issue(
    documents: dict[str, dict[str, Any]], method: str
) -> None:
    doc = documents[method]
    assert set(doc) == TOP_KEYS
    assert doc["method"] == method
    assert doc["states"] == ["beta", "r", "phi_dot", "phi"]
    assert doc["input"] == "u"
    assert Parameters.from_mapping(doc["parameters"]) == REF
    assert doc["region"] == {"decay": 0.2, "damping_ratio": 0.2, "frequency": None}
    assert [r["speed"] for r in doc["results"]] == [10.0, 20.0]
    # optimal-damping adds whether the region is reachable at all (issue: "say so"),
    # feel-optimal whether every constraint was verified at that speed.
    extra = {"region_feasible"} if method in ("optimal-damping", "feel-optimal") else set()
    for row in doc["results"]:
        assert set(row) == ROW_KEYS | extra
        assert len(row["K"]) == 4
        assert np.array(row["A_cl"]).shape == (4, 4)
        assert all(len(z) == 2 for z in row["poles"]) and len(row["poles"]) == 4
        assert isinstance(row["in_region"], bool)
        assert row["certificate"]["status"] in STATUSES


@pytest.mark.parametrize("method", METHODS)
def test_closed_loop_poles_region_and_certificate(
    documents: dict[str, dict[str, Any]], method: str
) -> None:
    doc = documents[method]
    region = region_of(doc)
    assert region == DEFAULT_REGION
    for row in doc["results"]:
        v = row["speed"]
        lm = linearize("sbw", v, REF)
        K = np.array(row["K"])
        A_cl = np.array(row["A_cl"])
        want = lm.A - np.outer(lm.B[:, 0], K)
        # Single-point and batched linearisation of the same CasADi function: rounding of
        # entries up to ~3e3, 1e-12 of the norm.
        np.testing.assert_allclose(A_cl, want, rtol=0, atol=1e-12 * float(np.linalg.norm(want)))
        poles = np.array([complex(re, im) for re, im in row["poles"]])
        eig = np.linalg.eigvals(A_cl)
        # Same LAPACK eigenvalues of the same printed matrix; only the order differs.
        np.testing.assert_allclose(
            np.sort_complex(poles), np.sort_complex(eig), rtol=0, atol=1e-12 * np.abs(eig).max()
        )
        assert poles[0].real == pytest.approx(eig.real.max(), abs=1e-12 * np.abs(eig).max())
        assert row["in_region"] == region.contains(poles)
        assert_certificate_sound(row, region)


def test_every_design_is_in_the_default_region_and_certified(
    documents: dict[str, dict[str, Any]],
) -> None:
    # Pole placement of every design at 10 and 20 m/s on the reference machine. The
    # emulation law with the default damping (the motor's own back-EMF damping) and
    # both LQR designs happen to reach the default region at these speeds.
    for method in METHODS:
        for row in documents[method]["results"]:
            assert row["in_region"], (method, row["speed"], row["poles"])
            status = row["certificate"]["status"]
            if method == "optimal-damping":
                # d* puts a pole 1e-9 inside the boundary: the strict LMI cannot hold
                # with a solver margin, so no certificate, but never "infeasible".
                assert status == "not-certified", row["certificate"]
            else:
                assert status == "certified", (method, row["certificate"])


def test_emulation_gain_damping_and_weights(documents: dict[str, dict[str, Any]]) -> None:
    d_default = REF.K_M * REF.K_B * REF.i_H**2 / REF.R  # back-EMF damping at the hand wheel
    for row in documents["emulation"]["results"]:
        assert row["damping"] == pytest.approx(d_default, rel=1e-15)
        assert row["Q"] is None and row["R"] is None and row["N"] is None
        want = emulation_gain(REF, row["speed"], row["damping"])
        # Batched vs single evaluation of the same CasADi function.
        np.testing.assert_allclose(row["K"], want, rtol=0, atol=1e-14 * np.abs(want).max())
        # This damping exactly cancels the back-EMF compensation: no φ̇ feedback
        # (K_φ̇ = R d/(K_M i_H²) − K_B = 0 up to rounding of K_B ~ 0.03).
        assert abs(row["K"][2]) < 1e-15


def test_optimal_damping_gain_and_damping(documents: dict[str, dict[str, Any]]) -> None:
    speeds = np.array([10.0, 20.0])
    sched = damping_schedule(REF, speeds, DEFAULT_REGION)
    for k, row in enumerate(documents["optimal-damping"]["results"]):
        assert row["Q"] is None and row["R"] is None and row["N"] is None
        assert row["region_feasible"] is True
        # The same computation as the command: identical numbers.
        assert row["damping"] == float(sched.damping[k])
        np.testing.assert_array_equal(row["K"], sched.K[k])
        single = optimal_damping(REF, row["speed"], DEFAULT_REGION)
        # A one-speed schedule solves the same polynomial problem: same d to rounding.
        assert single.damping == pytest.approx(row["damping"], rel=1e-12)
        # The gain is the emulation gain at that damping.
        want = emulation_gain(REF, row["speed"], row["damping"])
        np.testing.assert_allclose(row["K"], want, rtol=0, atol=1e-14 * np.abs(want).max())
        # Minimal: 1e-3 N m s/rad less leaves the region (recomputed with linearize).
        lm = linearize("sbw", row["speed"], REF)
        K_less = emulation_gain(REF, row["speed"], row["damping"] - 1e-3)
        assert not DEFAULT_REGION.contains(np.linalg.eigvals(lm.A - np.outer(lm.B[:, 0], K_less)))


def test_lqr_gain_and_weights(documents: dict[str, dict[str, Any]]) -> None:
    speeds = np.array([10.0, 20.0])
    K_api, _, _ = lqr_design(REF, speeds)
    Q_hand, R_hand = bryson_by_hand(REF)
    for k, row in enumerate(documents["lqr"]["results"]):
        assert row["damping"] is None and row["N"] is None
        Q, R = np.array(row["Q"]), np.array(row["R"])
        assert Q.shape == (4, 4) and R.shape == (1, 1)
        # Bryson's rule by hand: a few ulps from the degree conversion.
        np.testing.assert_allclose(Q, Q_hand, rtol=1e-14, atol=0)
        np.testing.assert_allclose(R, R_hand, rtol=1e-14, atol=0)
        np.testing.assert_array_equal(row["K"], K_api[k])
        lm = linearize("sbw", row["speed"], REF)
        K_ctl, _, _ = control.lqr(lm.A, lm.B[:, [0]], Q_hand, R_hand)
        # Two Riccati solvers (batched Hamiltonian + Newton vs SLICOT/scipy): the
        # documented agreement is rounding of the ARE, ~1e-10 relative to the gain.
        np.testing.assert_allclose(row["K"], K_ctl[0], rtol=1e-8, atol=1e-10 * np.abs(K_ctl).max())


def test_feel_lqr_gain_and_weights(documents: dict[str, dict[str, Any]]) -> None:
    speeds = np.array([10.0, 20.0])
    rows = documents["feel-lqr"]["results"]
    d = rows[0]["damping"]
    assert all(r["damping"] == d for r in rows)
    K_api, _, _ = feel_lqr_design(REF, speeds, damping=d)
    Q_bryson, _ = bryson_by_hand(REF)
    rho = 1.0 / REF.U_max**2
    for k, row in enumerate(rows):
        Q, R, N = np.array(row["Q"]), np.array(row["R"]), np.array(row["N"])
        assert Q.shape == (4, 4) and R.shape == (1, 1) and N.shape == (4, 1)
        Ke = emulation_gain(REF, row["speed"], d)
        # ρ (u + K_e x)² expanded, Q = 1e-5 Q_Bryson (FEEL_Q_SCALE): rounding only.
        Q_hand = 1e-5 * Q_bryson + rho * np.outer(Ke, Ke)
        np.testing.assert_allclose(Q, Q_hand, rtol=1e-12, atol=1e-15 * np.abs(Q_hand).max())
        np.testing.assert_allclose(R, [[rho]], rtol=1e-15)
        np.testing.assert_allclose(N[:, 0], rho * Ke, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(row["K"], K_api[k])
        lm = linearize("sbw", row["speed"], REF)
        K_ctl, _, _ = control.lqr(lm.A, lm.B[:, [0]], Q_hand, R, N)
        # As for the LQR: two Riccati solvers agree to rounding of the ARE.
        np.testing.assert_allclose(row["K"], K_ctl[0], rtol=1e-7, atol=1e-9 * np.abs(K_ctl).max())


# ----------------------------------------------------------------- options
def test_region_option(capsys: pytest.CaptureFixture[str]) -> None:
    doc = design_json(
        capsys,
        "--method",
        "optimal-damping",
        "--speed",
        "12",
        "--region",
        "decay=0.3,damping_ratio=0.35,frequency=30",
    )
    assert doc["region"] == {"decay": 0.3, "damping_ratio": 0.35, "frequency": 30.0}
    region = region_of(doc)
    row = doc["results"][0]
    sched = damping_schedule(REF, [12.0], region)
    assert row["damping"] == float(sched.damping[0])
    assert row["region_feasible"] == bool(sched.feasible[0])
    poles = [complex(a, b) for a, b in row["poles"]]
    assert row["in_region"] == region.contains(poles)
    assert_certificate_sound(row, region)


def test_frequency_limit_is_checked(capsys: pytest.CaptureFixture[str]) -> None:
    # The emulation loop at 10 m/s with the default damping has a real pole near −19 1/s:
    # inside decay=0.2,damping=0.2 but outside the disk |s| <= 10.
    base = ("--method", "emulation", "--speed", "10")
    inside = design_json(capsys, *base, "--region", "decay=0.2,damping_ratio=0.2")["results"][0]
    doc = design_json(capsys, *base, "--region", "decay=0.2,damping_ratio=0.2,frequency=10")
    row = doc["results"][0]
    poles = np.array([complex(a, b) for a, b in row["poles"]])
    assert np.abs(poles).max() > 10.0  # independently outside the disk
    assert inside["in_region"] is True and inside["certificate"]["status"] == "certified"
    assert row["in_region"] is False
    assert row["certificate"]["status"] != "certified"
    assert_certificate_sound(row, region_of(doc))


def test_full_plant_option(capsys: pytest.CaptureFixture[str]) -> None:
    for method in FULL_METHODS:
        doc = design_json(capsys, "--method", method, "--speed", "15", "--full", "--no-certify")
        assert doc["states"] == ["beta", "r", "phi_dot", "phi", "i"]
        row = doc["results"][0]
        K, A_cl = np.array(row["K"]), np.array(row["A_cl"])
        assert K.shape == (5,) and A_cl.shape == (5, 5)
        lm = linearize("sbw-full", 15.0, REF)
        want = lm.A - np.outer(lm.B[:, 0], K)
        # See test_closed_loop_poles_region_and_certificate (entries up to 1/L ~ 1e4).
        np.testing.assert_allclose(A_cl, want, rtol=0, atol=1e-12 * float(np.linalg.norm(want)))
        if method in ("emulation", "optimal-damping"):
            assert K[4] == 0.0  # the emulation law does not feed the current back
        if method == "lqr":
            Q_hand, R_hand = bryson_by_hand(REF, full=True)
            np.testing.assert_allclose(row["Q"], Q_hand, rtol=1e-14)
            K_ctl, _, _ = control.lqr(lm.A, lm.B[:, [0]], Q_hand, R_hand)
            # Two Riccati solvers; the 5-state problem is stiffer (electrical pole).
            np.testing.assert_allclose(K, K_ctl[0], rtol=1e-7, atol=1e-9 * np.abs(K_ctl).max())
        if method == "feel-lqr":
            assert np.array(row["N"]).shape == (5, 1)


def test_no_back_emf_compensation(capsys: pytest.CaptureFixture[str]) -> None:
    with_c = design_json(capsys, "--method", "emulation", "--speed", "10", "--damping", "1")
    without = design_json(
        capsys,
        "--method",
        "emulation",
        "--speed",
        "10",
        "--damping",
        "1",
        "--no-back-emf-compensation",
    )
    K_c, K_n = np.array(with_c["results"][0]["K"]), np.array(without["results"][0]["K"])
    np.testing.assert_array_equal(K_n, emulation_gain(REF, 10.0, 1.0, back_emf_compensation=False))
    # Compensation adds +K_B φ̇ to the voltage, i.e. −K_B to the φ̇ gain, nothing else.
    np.testing.assert_allclose(K_c - K_n, [0.0, 0.0, -REF.K_B, 0.0], rtol=0, atol=1e-15)


def test_paper_convention_mirrors_every_design(capsys: pytest.CaptureFixture[str]) -> None:
    for method in METHODS:
        args = ("--method", method, "--speed", "10", "--speed", "25", "--no-certify")
        iso = design_json(capsys, *args)
        paper = design_json(capsys, *args, "--convention", "paper")
        for r_iso, r_pap in zip(iso["results"], paper["results"], strict=True):
            # θ → −θ, u → −u maps one convention onto the other: K_paper = −K_iso T, the
            # closed loops are similar (T A T) and have the same poles.
            K_iso, K_pap = np.array(r_iso["K"]), np.array(r_pap["K"])
            scale = np.abs(K_iso).max()
            # Riccati solutions of mirrored problems agree to rounding (~1e-12 relative).
            np.testing.assert_allclose(K_pap, -K_iso @ MIRROR, rtol=0, atol=1e-9 * scale)
            A_iso, A_pap = np.array(r_iso["A_cl"]), np.array(r_pap["A_cl"])
            np.testing.assert_allclose(
                A_pap, MIRROR @ A_iso @ MIRROR, rtol=0, atol=1e-9 * float(np.linalg.norm(A_iso))
            )
            if method in ("lqr", "feel-optimal"):
                assert r_iso["damping"] is None and r_pap["damping"] is None
            else:  # the same poles, so the same optimal damping (root-finding rounding)
                assert r_pap["damping"] == pytest.approx(r_iso["damping"], rel=1e-9)
            lm = linearize("sbw", r_pap["speed"], REF, convention="paper")
            want = lm.A - np.outer(lm.B[:, 0], K_pap)
            np.testing.assert_allclose(
                A_pap, want, rtol=0, atol=1e-12 * float(np.linalg.norm(want))
            )


def test_no_certify(capsys: pytest.CaptureFixture[str]) -> None:
    doc = design_json(capsys, "--method", "lqr", "--speeds", "5:15:5", "--no-certify")
    assert [r["speed"] for r in doc["results"]] == [5.0, 10.0, 15.0]
    for row in doc["results"]:
        cert = row["certificate"]
        assert cert["status"] == "not-certified"
        assert "--no-certify" in cert["message"]
        assert row["in_region"]  # the check against the region is still made


def test_unstable_emulation_loop_is_never_certified(capsys: pytest.CaptureFixture[str]) -> None:
    lm = linearize("sbw", 20.0, REF)
    A_cl = lm.A - np.outer(lm.B[:, 0], emulation_gain(REF, 20.0, 0.0))
    assert np.linalg.eigvals(A_cl).real.max() > 0.0  # independently unstable
    base = ("--method", "emulation", "--speed", "20", "--damping", "0")
    # Plain stability: the solver proves the Lyapunov LMI infeasible.
    doc = design_json(capsys, *base, "--region", "decay=0,damping_ratio=0")
    row = doc["results"][0]
    assert row["damping"] == 0.0 and row["in_region"] is False
    assert row["certificate"]["status"] == "infeasible"
    assert_certificate_sound(row, PoleRegion())
    # Default region: never certified (Clarabel returns "infeasible_inaccurate" here,
    # which the module does not take as a proof).
    row = design_json(capsys, *base)["results"][0]
    assert row["in_region"] is False
    assert row["certificate"]["status"] in ("infeasible", "not-certified")
    assert_certificate_sound(row, DEFAULT_REGION)


def test_set_overrides_reach_the_design(capsys: pytest.CaptureFixture[str]) -> None:
    doc = design_json(capsys, "--method", "emulation", "--speed", "10", "--set", "C_F=3e5")
    params = Parameters.from_mapping(doc["parameters"])
    assert params == REF.replace(C_F=3e5)
    row = doc["results"][0]
    np.testing.assert_allclose(
        row["K"], emulation_gain(params, 10.0, row["damping"]), rtol=0, atol=1e-14
    )
    # A softer front axle weakens the emulated aligning torque: |K_β| scales with C_F.
    assert row["K"][0] == pytest.approx(emulation_gains(REF, [10.0], 0.0)[0, 0] * 0.75, rel=1e-12)


# ----------------------------------------------------------------- table output
@pytest.mark.parametrize("method", METHODS)
def test_readable_table(capsys: pytest.CaptureFixture[str], method: str) -> None:
    code, out, err = run(capsys, "design", "--method", method, "--speed", "10", "--speed", "20")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0].startswith(f"method {method}; region {DEFAULT_REGION.describe()}")
    assert "u = -K x" in lines[0] and "[beta, r, phi_dot, phi]" in lines[0]
    assert lines[1].split() == [
        "speed",
        "damping",
        "in_region",
        "abscissa",
        "certificate",
        "K_beta",
        "K_r",
        "K_phi_dot",
        "K_phi",
    ]
    assert lines[2].split() == [
        "[m/s]",
        "[N",
        "m",
        "s/rad]",
        "[1/s]",
        "[V/rad]",
        "[V/(rad/s)]",
        "[V/(rad/s)]",
        "[V/rad]",
    ]
    doc = design_json(capsys, "--method", method, "--speed", "10", "--speed", "20")
    data = lines[3:5]
    notes = lines[5:]
    for line, row in zip(data, doc["results"], strict=True):
        cells = line.split()
        assert float(cells[0]) == row["speed"]
        if row["damping"] is None:
            assert cells[1] == "-"
        else:
            assert float(cells[1]) == pytest.approx(row["damping"], rel=1e-3)  # 4 digits
        assert cells[2] == ("yes" if row["in_region"] else "NO")
        assert float(cells[3]) == pytest.approx(row["poles"][0][0], rel=1e-3)  # abscissa
        assert cells[4] == row["certificate"]["status"]
        # Five significant digits of each gain.
        np.testing.assert_allclose([float(x) for x in cells[5:]], row["K"], rtol=1e-4, atol=0)
    # every loop that is not certified is explained on a note line
    explained = [r for r in doc["results"] if r["certificate"]["status"] != "certified"]
    assert len(notes) == len(explained)
    for note, row in zip(notes, explained, strict=True):
        assert note.startswith(f"note: {row['speed']:g} m/s: {row['certificate']['status']}")


def test_table_marks_a_design_outside_the_region(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "design", "--method", "emulation", "--speed", "20", "--damping", "0")
    assert code == 0
    assert out.splitlines()[3].split()[2] == "NO"


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "argv",
    [
        ["--method", "pid", "--speed", "10"],
        ["--speed", "10"],
        ["--method", "emulation"],
        ["--method", "emulation", "--speed", "10", "--region", "decay=abc"],
        ["--method", "emulation", "--speed", "10", "--region", "speed=3"],
        ["--method", "emulation", "--speed", "10", "--region", "decay"],
        ["--method", "emulation", "--speed", "10", "--region", "damping_ratio=1.5"],
        ["--method", "emulation", "--speed", "10", "--region", "decay=0.2,damping=0.2"],
        ["--method", "emulation", "--speed", "10", "--region", "zeta=0.2,damping_ratio=0.2"],
        ["--method", "emulation", "--speed", "10", "--region", "decay=0.2,decay=0.3"],
        ["--method", "emulation", "--speed", "10", "--damping", "-1"],
        ["--method", "feel-lqr", "--speed", "10", "--damping", "nan"],
        ["--method", "emulation", "--speed", "0"],
        ["--method", "lqr", "--speed", "-3"],
        ["--method", "lqr", "--speeds", "5:1:1"],
        ["--method", "emulation", "--speed", "10", "--set", "m=-1"],
        ["--method", "emulation", "--speed", "10", "--set", "nosuch=1"],
        ["--method", "feel-lqr", "--speed", "10", "--rho", "0"],
        ["--method", "lqr", "--speed", "10", "--convention", "sae"],
        ["--method", "lqr", "--speed", "10", "--vehicle", "no-such-machine"],
    ],
)
def test_design_bad_input(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    code, out, err = run(capsys, "design", "--json", *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rwsteer"), err
    assert "Traceback" not in err


# ----------------------------------------------------------------- certify
def sampled_true_closed_loops(
    speeds: FloatArray, damping: FloatArray, mismatch: float
) -> list[FloatArray]:
    """True plants on a grid of the stiffness box, controller with the nominal C_F."""
    K = emulation_gains(REF, speeds, damping)
    loops = []
    for f in (1.0 - mismatch, 1.0, 1.0 + mismatch):
        for r in (1.0 - mismatch, 1.0, 1.0 + mismatch):
            true = REF.replace(C_F=REF.C_F * f, C_R=REF.C_R * r)
            sweep = linearize_sweep("sbw", speeds, true)
            loops.append(sweep.A - sweep.B[:, :, 0][:, :, None] * K[:, None, :])
    return loops


def test_certify_fixed_damping(capsys: pytest.CaptureFixture[str]) -> None:
    argv = [
        "certify",
        "--speeds",
        "5:20:1",
        "--damping",
        "2",
        "--region",
        "decay=0.1,damping_ratio=0",
    ]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    lines = out.splitlines()
    assert "damping 2 N m s/rad" in lines[0] and "Re s <= -0.1" in lines[0]
    pieces = [ln.split() for ln in lines[2:]]
    assert pieces and all(p[2] == "certified" for p in pieces)
    assert float(pieces[0][0]) == 5.0 and float(pieces[-1][1]) == 20.0

    code, out, _ = run(capsys, *argv, "--json")
    assert code == 0
    doc = json.loads(out)
    assert set(doc) == {
        "design",
        "damping",
        "schedule",
        "region",
        "cf_mismatch",
        "cr_mismatch",
        "parameters",
        "certificate",
    }
    assert doc["damping"] == 2.0 and doc["schedule"] is None
    assert doc["cf_mismatch"] == doc["cr_mismatch"] == 0.1
    cert = doc["certificate"]
    assert cert["status"] == "certified"
    assert cert["cf_bounds"] == pytest.approx([0.9 * REF.C_F, 1.1 * REF.C_F], rel=1e-15)
    region = PoleRegion(decay=0.1)
    # The pieces tile [5, 20].
    ivs = [p["speed_interval"] for p in cert["intervals"]]
    assert ivs[0][0] == 5.0 and ivs[-1][1] == 20.0
    assert all(a[1] == b[0] for a, b in itertools.pairwise(ivs))
    # Re-verify each piece's common P on densely sampled true closed loops of its box:
    # 31 speeds × 3 C_F × 3 C_R, the decay LMI and the poles.
    for piece in cert["intervals"]:
        assert piece["status"] == "certified"
        P = np.array(piece["P"])
        dP = np.sqrt(np.diag(P))
        assert np.linalg.eigvalsh(P / np.outer(dP, dP)).min() > 1e-9
        lo, hi = piece["speed_interval"]
        v = np.linspace(lo, hi, 31)
        for loops in sampled_true_closed_loops(v, np.full(v.shape, 2.0), 0.1):
            for A in loops:
                assert region.contains(np.linalg.eigvals(A))
                assert jacobi_max_eig(region_lmis(A, P, region)[0]) < 0.0


def test_certify_infeasible_design_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    # d = 0 misses the decay limit at every speed: one piece (min width 8 > 15/2 m/s),
    # so one solve.
    argv = ["certify", "--speeds", "5:20:1", "--damping", "0", "--min-width", "8"]
    code, out, err = run(capsys, *argv, "--region", "decay=0.1,damping_ratio=0")
    assert code == 1 and err == ""
    rows = [ln.split() for ln in out.splitlines()[2:]]
    assert len(rows) == 1 and rows[0][2] in ("infeasible", "not-certified")
    assert rows[0][2] == "infeasible"
    code, out, _ = run(capsys, *argv, "--region", "decay=0.1,damping_ratio=0", "--json")
    assert code == 1
    cert = json.loads(out)["certificate"]
    assert cert["status"] == "infeasible" and cert["n_solves"] == 1
    piece = cert["intervals"][0]
    assert piece["status"] == "infeasible" and piece["sample_margin"] < 0.0
    # Independently: the nominal loop with d = 0 violates the decay limit at 5 and 20 m/s.
    for v in (5.0, 20.0):
        lm = linearize("sbw", v, REF)
        A = lm.A - np.outer(lm.B[:, 0], emulation_gain(REF, v, 0.0))
        assert np.linalg.eigvals(A).real.max() > -0.1


def test_certify_reports_the_failing_sub_intervals(capsys: pytest.CaptureFixture[str]) -> None:
    # Damping 0.15 stabilises the nominal loop at low speed only (d_stable(10) ≈ 0.089,
    # d_stable(20) ≈ 0.19): the high-speed end is not certified, exit status 1.
    argv = [
        "certify",
        "--speeds",
        "5:20:1",
        "--damping",
        "0.15",
        "--region",
        "decay=0,damping_ratio=0",
    ]
    code, out, _ = run(capsys, *argv, "--min-width", "3", "--json")
    assert code == 1
    cert = json.loads(out)["certificate"]
    assert cert["status"] in ("infeasible", "not-certified")
    statuses = [p["status"] for p in cert["intervals"]]
    assert "certified" in statuses and statuses[-1] != "certified"
    assert cert["n_solves"] <= 7
    for p in cert["intervals"]:
        lo, hi = p["speed_interval"]
        v = np.linspace(lo, hi, 9)
        nominal = sampled_true_closed_loops(v, np.full(v.shape, 0.15), 0.0)[0]
        stable = [bool(np.linalg.eigvals(A).real.max() < 0) for A in nominal]
        if p["status"] == "certified":
            assert all(stable)
        if p["status"] == "infeasible":
            assert p["sample_margin"] < 0.0
    code, out, _ = run(capsys, *argv, "--min-width", "3")
    assert code == 1
    table = [ln.split()[2] for ln in out.splitlines()[2:]]
    assert table == statuses


def test_certify_schedule(capsys: pytest.CaptureFixture[str]) -> None:
    argv = [
        "certify",
        "--speeds",
        "5:7:1",
        "--schedule",
        "decay=0.25,damping_ratio=0.25",
        "--region",
        "decay=0.2,damping_ratio=0.2",
        "--min-width",
        "1",
        "--json",
    ]
    code, out, err = run(capsys, *argv)
    doc = json.loads(out)
    sched = damping_schedule(REF, [5.0, 6.0, 7.0], PoleRegion(decay=0.25, damping_ratio=0.25))
    assert doc["damping"] is None
    assert doc["schedule"]["speeds"] == [5.0, 6.0, 7.0]
    np.testing.assert_array_equal(doc["schedule"]["damping"], sched.damping)
    cert = doc["certificate"]
    # A schedule designed for a tighter region certifies on pieces of 1 m/s (3 solves).
    assert code == 0, err
    assert cert["status"] == "certified" and cert["n_solves"] <= 3
    region = PoleRegion(decay=0.2, damping_ratio=0.2)
    for piece in cert["intervals"]:
        assert piece["status"] == "certified"
        P = np.array(piece["P"])
        lo, hi = piece["speed_interval"]
        v = np.linspace(lo, hi, 21)
        d = np.interp(v, sched.speeds, sched.damping)
        for loops in sampled_true_closed_loops(v, d, 0.1):
            for A in loops:
                assert region.contains(np.linalg.eigvals(A))
                for M in region_lmis(A, P, region):
                    assert jacobi_max_eig(M) < 0.0


@pytest.mark.parametrize(
    "argv",
    [
        ["--speeds", "5:20:1"],
        ["--speeds", "5:20:1", "--damping", "1", "--schedule", "decay=0.2"],
        ["--speeds", "5:5:1", "--damping", "1"],
        ["--speeds", "5:20", "--damping", "1"],
        ["--speeds", "5:20:1", "--damping", "-1"],
        ["--speeds", "5:20:1", "--damping", "1", "--region", "Zeta=0.2"],
        ["--speeds", "5:20:1", "--damping", "1", "--region", "damping=0.2"],
        ["--speeds", "5:20:1", "--schedule", "decay=0.25,damping=0.25"],
        ["--speeds", "5:20:1", "--schedule", "decay=5"],
        ["--speeds", "5:20:1", "--damping", "1", "--cf-mismatch", "1.5"],
        ["--speeds", "5:20:1", "--damping", "1", "--min-width", "0"],
        ["--speeds", "5:20:1", "--damping", "1", "--set", "m=-1"],
    ],
)
def test_certify_bad_input(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    code, out, err = run(capsys, "certify", *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rwsteer"), err
    assert "Traceback" not in err
