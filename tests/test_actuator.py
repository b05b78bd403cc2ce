"""The rear steering servo: ``sbw-actuator`` and the study's slowest tolerated bandwidth.

The hand-derived matrices of ``sbw-actuator`` are checked with every other system in
``tests/test_models.py`` (``tests/reference.py``). Here:

* as ``ω_A → ∞`` the servo follows its command and the closed loop's four slow poles
  tend to those of ``sbw`` with the same gain, with an error that falls like ``1/ω_A``;
* ``A(ω)`` is exactly ``A₀ + ω A₁ + ω² A₂`` (the study's decomposition);
* the study's ``actuator_bandwidth_*`` metrics against a bisection to 1e-9 on the
  linearised ``sbw-actuator`` itself (no decomposition): the reported bandwidth is
  tolerated and at most 1.8 % above the boundary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from rwsteer.design import DEFAULT_REGION, METHODS, Method, design
from rwsteer.models import Parameters, linearize, linearize_sweep
from rwsteer.studies import speed_sweep
from rwsteer.studies.sweep import _actuator_directions

from .strategies import physical_parameters

REF = Parameters.reference()


def _closed_loop(system: str, v: float, p: Parameters, K: np.ndarray) -> np.ndarray:
    lm = linearize(system, v, p)
    Kp = np.zeros(lm.A.shape[0])
    Kp[:4] = K
    return lm.A - np.outer(lm.B[:, lm.inputs.index("u")], Kp)


def _slow_pole_error(v: float, K: np.ndarray, omega: float) -> float:
    ideal = np.linalg.eigvals(_closed_loop("sbw", v, REF, K))
    servo = np.linalg.eigvals(_closed_loop("sbw-actuator", v, REF.replace(omega_A=omega), K))
    cost = np.abs(ideal[:, None] - servo[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(np.max(cost[rows, cols]) / np.max(np.abs(ideal)))


@pytest.mark.parametrize("method", ["emulation", "optimal-damping", "lqr", "feel-lqr"])
@pytest.mark.parametrize("v", [5.0, 11.0, 25.0])
def test_infinitely_fast_servo_recovers_the_sbw_poles(method: Method, v: float) -> None:
    K = design(method, REF, [v]).K[0]
    e3, e4, e5 = (_slow_pole_error(v, K, w) for w in (1e3, 1e4, 1e5))
    # The servo's lag is ~2ζ/ω: the slow poles move by O(1/ω). At 1e5 rad/s they agree
    # to 1e-4 of the largest, and ten times faster means about ten times closer.
    assert e5 < 1e-4
    assert 5.0 < e3 / e4 < 20.0 and 5.0 < e4 / e5 < 20.0


@settings(max_examples=20, deadline=None)
@given(p=physical_parameters(), v=st.floats(1.0, 40.0), w=st.floats(0.05, 500.0))
def test_servo_matrix_is_quadratic_in_the_bandwidth(p: Parameters, v: float, w: float) -> None:
    A0, A1, A2, Bu = _actuator_directions(p, np.array([v]))
    want = linearize("sbw-actuator", v, p.replace(omega_A=w))
    # Three exact evaluations of a quadratic: rounding only, relative to the entries'
    # size (the ω² term dominates at 500 rad/s).
    scale = np.max(np.abs(want.A)) + 1.0
    np.testing.assert_allclose(
        A0[0] + w * A1[0] + w * w * A2[0], want.A, rtol=0, atol=1e-11 * scale
    )
    np.testing.assert_array_equal(Bu[0], want.B[:, want.inputs.index("u")])


def _tolerated(v: float, K: np.ndarray, w: float, criterion: str) -> bool:
    ev = np.linalg.eigvals(_closed_loop("sbw-actuator", v, REF.replace(omega_A=w), K))
    stable = bool(np.all(ev.real < 0))
    return stable if criterion == "stable" else stable and DEFAULT_REGION.contains(ev)


@pytest.fixture(scope="module")
def study():  # type: ignore[no-untyped-def]
    return speed_sweep(speeds=[3.0, 8.0, 14.0, 21.0, 33.0])


@pytest.mark.parametrize("criterion", ["stable", "region"])
@pytest.mark.parametrize("method", ["emulation", "feel-emulation", "lqr", "feel-lqr"])
def test_bandwidth_metric_against_a_direct_bisection(study, method: str, criterion: str) -> None:  # type: ignore[no-untyped-def]
    values = study.metric(method, f"actuator_bandwidth_{criterion}")
    K = study.designs[method].K
    for k, v in enumerate(study.speeds):
        w = float(values[k])
        if np.isnan(w):  # not even 1000 rad/s is tolerated
            assert not _tolerated(v, K[k], 1000.0, criterion)
            continue
        assert _tolerated(v, K[k], w, criterion)
        if w == pytest.approx(0.1, rel=1e-12):  # the grid's lower end: all tolerated
            assert _tolerated(v, K[k], 0.1, criterion)
            continue
        lo, hi = w / 1.1, w  # the boundary is within 1.8 % below the reported value
        assert not _tolerated(v, K[k], lo, criterion)
        for _ in range(60):
            mid = float(np.sqrt(lo * hi))
            if _tolerated(v, K[k], mid, criterion):
                hi = mid
            else:
                lo = mid
        # reported = the tolerated end of a log bisection over a decade, 7 steps
        assert hi <= w <= hi * 10 ** (1 / 2**7) * (1 + 1e-12)


def test_columns_have_no_bandwidth_and_the_servo_metric_is_per_speed(study) -> None:  # type: ignore[no-untyped-def]
    for name in ("fws-column", "rws-column"):
        assert np.all(np.isnan(study.metric(name, "actuator_bandwidth_stable")))
    # The optimal-damping designs sit on the region boundary: any servo lag pushes a pole
    # out, so no bandwidth up to 1000 rad/s keeps them in the region.
    assert np.all(np.isnan(study.metric("optimal-damping", "actuator_bandwidth_region")))
    sweep = linearize_sweep("sbw-actuator", study.speeds, REF)
    assert sweep.states[-2:] == ("delta_R", "delta_R_dot")


def test_the_documented_bandwidth_table_is_recomputed() -> None:
    page = (Path(__file__).resolve().parent.parent / "docs" / "maneuvers.md").read_text("utf-8")
    begin, end = "<!-- BEGIN bandwidth-table -->\n", "<!-- END bandwidth-table -->"
    table = page[page.index(begin) + len(begin) : page.index(end)]
    speeds = [5.0, 11.0, 20.0, 30.0]
    res = speed_sweep(speeds=speeds, designs=list(METHODS))

    def cell(x: float) -> str:  # the page's format: 3 significant digits
        if np.isnan(x):
            return "–"
        return "≤ 0.1" if x <= 0.1 * (1 + 1e-12) else f"{x:.3g}"

    rows = ["| design | 5 m/s | 11 m/s | 20 m/s | 30 m/s |", "|---|---|---|---|---|"]
    for m in METHODS:
        s_, r_ = (res.metric(m, f"actuator_bandwidth_{c}") for c in ("stable", "region"))
        cells = [f"{cell(a)} / {cell(b)}" for a, b in zip(s_, r_, strict=True)]
        rows.append(f"| `{m}` | " + " | ".join(cells) + " |")
    assert table == "\n".join(rows) + "\n"
