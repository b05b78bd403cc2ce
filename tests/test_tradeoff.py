"""The report's trade-off section: feel against robustness, and the feel-optimal sweep."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rwsteer.cli import main
from rwsteer.design import FeelOptimalOptions, feel_optimal_design
from rwsteer.errors import ParameterError
from rwsteer.models import Parameters
from rwsteer.studies import SweepResult, Tradeoff, speed_sweep, tradeoff_study
from rwsteer.studies.catalog import STEER_BY_WIRE

SPEEDS = np.array([3.0, 8.0, 13.0, 20.0, 28.0])
BOXES = (0.0, 0.2)


@pytest.fixture(scope="module")
def result() -> SweepResult:
    return speed_sweep(Parameters.reference(), SPEEDS)


@pytest.fixture(scope="module")
def tradeoff(result: SweepResult) -> Tradeoff:
    return tradeoff_study(result, boxes=BOXES)


def test_each_design_point_summarises_its_own_study_metrics(
    result: SweepResult, tradeoff: Tradeoff
) -> None:
    """Recomputed here from the study's columns (the summaries are plain statistics)."""
    ref = result.metric("fws-column", "weave_torque_gradient")
    names = [p.design for p in tradeoff.designs]
    assert names == [n for n in result.designs if n in STEER_BY_WIRE]
    for p in tradeoff.designs:
        feel = np.abs(result.metric(p.design, "feel_error"))
        weave = np.abs(result.metric(p.design, "weave_torque_gradient") / ref - 1.0) * 100.0
        rob = result.metric(p.design, "robustness")
        # same arithmetic on the same arrays: equal to rounding
        assert p.feel_error == pytest.approx(np.nanmax(feel), rel=1e-12)
        assert p.weave_error == pytest.approx(np.nanmedian(weave), rel=1e-12)
        assert p.robustness == pytest.approx(np.min(np.nan_to_num(rob, nan=0.0)), abs=1e-12)
        assert p.stiffness_box is None and p.feasible


def test_the_sweep_at_the_default_box_is_the_study_s_feel_optimal(
    result: SweepResult, tradeoff: Tradeoff
) -> None:
    """δ = 0.2 is feel-optimal's default: the same design, evaluated independently by the
    trade-off's own metric path, must give the study's numbers."""
    at = {p.stiffness_box: p for p in tradeoff.sweep if p.stiffness_box is not None}
    assert sorted(at) == list(BOXES)
    study = next(p for p in tradeoff.designs if p.design == "feel-optimal")
    mine = at[0.2]
    # one design, two evaluations (the study's loop and the trade-off's): 1e-9 covers
    # the eigenvalue and bisection arithmetic, which run on the same matrices
    assert mine.feel_error == pytest.approx(study.feel_error, rel=1e-9)
    assert mine.weave_error == pytest.approx(study.weave_error, rel=1e-9)
    assert mine.robustness == pytest.approx(study.robustness, abs=1e-9)


def test_sweep_points_meet_their_own_design_constraints(
    result: SweepResult, tradeoff: Tradeoff
) -> None:
    for p in tradeoff.sweep:
        res = feel_optimal_design(
            result.params,
            result.speeds,
            region=result.region,
            options=FeelOptimalOptions(stiffness_box=float(p.stiffness_box or 0.0)),
        )
        assert p.feasible == bool(np.all(res.region_feasible))
        # the steady gradient band of the design (1 %), as a percentage; 1e-6 % of slack
        # for the closed-loop solve of the study's static metric
        assert p.feel_error <= 100 * res.options.gradient_tolerance + 1e-6


def test_rows_and_figure(tradeoff: Tradeoff) -> None:
    rows = tradeoff.rows()
    assert len(rows) == len(tradeoff.designs) + len(BOXES)
    assert {r["label"] for r in rows[-len(BOXES) :]} == {f"feel-optimal δ={b:g}" for b in BOXES}
    fig = tradeoff.plot()
    assert len(fig.axes) == 2
    assert fig.axes[0].get_yscale() == "symlog"


@pytest.mark.parametrize("boxes", [(0.2,), (0.1, 1.0), (-0.1, 0.2), (0.2, 0.2)])
def test_bad_boxes_are_refused(result: SweepResult, boxes: tuple[float, ...]) -> None:
    with pytest.raises(ParameterError, match=r"^boxes = .* is not allowed; allowed: at least"):
        tradeoff_study(result, boxes=boxes)


def test_a_study_without_the_reference_is_refused() -> None:
    res = speed_sweep(Parameters.reference(), SPEEDS[:2], designs="emulation,lqr")
    with pytest.raises(ParameterError, match="fws-column"):
        tradeoff_study(res, boxes=BOXES)


def test_study_tradeoff_writes_the_section(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "study"
    argv = ["study", "--speeds", "5:25:10", "--tradeoff", "--jobs", "1", "--out", str(out)]
    assert main(argv) == 0
    capsys.readouterr()
    names = {p.name for p in out.iterdir()}
    assert {"tradeoff.png", "tradeoff.csv", "tradeoff.json"} <= names
    rows = list(csv.DictReader((out / "tradeoff.csv").open()))
    doc = json.loads((out / "tradeoff.json").read_text())
    assert doc["boxes"] == [0.0, 0.1, 0.2, 0.3]
    assert [r["label"] for r in rows] == [r["label"] for r in doc["rows"]]
    for r in doc["rows"]:
        assert r["robustness"] is None or math.isfinite(r["robustness"])
    page = (out / "report.html").read_text()
    assert "Trade-off: feel against robustness" in page


def test_study_tradeoff_needs_the_reference(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["study", "--designs", "emulation,lqr", "--tradeoff", "--out", "x"])
    err = capsys.readouterr().err
    assert code == 2
    assert "--tradeoff needs fws-column" in err
