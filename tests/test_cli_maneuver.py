"""``rwsteer maneuver weave|lane-change`` and ``rwsteer study --maneuvers``.

Exit codes, one-line errors for bad input, the ``--json`` schema (the parameters are
exactly those of ``rwsteer linearize --json``, the metrics exactly the documented names,
the series one array per signal of equal length), and the files written with ``--out``:
all of them or none, refused in a non-empty folder without ``--force``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from rwsteer.studies import DESIGNS
from rwsteer.studies.double_lane_change import LANE_CHANGE_METRICS
from rwsteer.studies.identification_report import IDENTIFICATION_FIGURES
from rwsteer.studies.maneuver_report import MANEUVER_FIGURES
from rwsteer.studies.weave import WEAVE_METRICS

from .cli import one_error_line, run


def _linearize_parameter_keys(capsys: pytest.CaptureFixture[str]) -> list[str]:
    code, out, _ = run(capsys, "linearize", "--system", "sbw", "--speed", "10", "--json")
    assert code == 0
    return list(json.loads(out)["parameters"])


def test_weave_prints_every_metric(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "maneuver", "weave", "--design", "emulation", "--speed", "11")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0].startswith("weave 0.2 Hz, 0.1 g: emulation at 11 m/s, magic tyres")
    assert [ln.split()[0] for ln in lines[1:]] == [m.name for m in WEAVE_METRICS]


def test_weave_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(
        capsys, "maneuver", "weave", "--design", "fws-column", "--speed", "20",
        "--amplitude", "0.2", "--frequency", "0.3", "--tyre", "linear", "--json",
    )  # fmt: skip
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert list(doc["parameters"]) == _linearize_parameter_keys(capsys)
    assert list(doc["metrics"]) == [m.name for m in WEAVE_METRICS]
    assert all(isinstance(v, float) for v in doc["metrics"].values())  # 0.2 g > 0.1 g
    assert doc["frequency"] == 0.3 and doc["amplitude"] == 0.2
    assert doc["setup"]["design"] == "fws-column" and doc["setup"]["tyre"] == "linear"
    series = doc["series"]
    assert {"t", "theta", "a_y", "tau_D"} <= set(series)
    assert len({len(v) for v in series.values()}) == 1
    assert doc["window"]["end"] - doc["window"]["start"] == pytest.approx(1 / 0.3, rel=1e-12)


def test_lane_change_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(
        capsys, "maneuver", "lane-change", "--design", "feel-emulation", "--speed", "11", "--json"
    )
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert list(doc["parameters"]) == _linearize_parameter_keys(capsys)
    assert list(doc["metrics"]) == [m.name for m in LANE_CHANGE_METRICS]
    assert set(doc["saturation"]) == {"voltage", "current", "angle", "rate"}
    assert doc["driver"]["preview_time"] == 2.0
    assert {"t", "X", "Y", "y_ref", "tau_D", "u", "i"} <= set(doc["series"])
    assert len({len(v) for v in doc["series"].values()}) == 1


def test_identify_prints_and_reports_the_estimates(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["maneuver", "weave", "--design", "emulation", "--speed", "11", "--tyre-scale", "0.7"]
    code, out, err = run(capsys, *argv, "--identify")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert "(C_F, C_R x0.7)" in lines[0] and "identification on" in lines[0]
    assert lines[-1].startswith("  identified C_F ") and "gain recomputed" in lines[-1]
    code, out, _ = run(capsys, *argv, "--identify", "--json")
    doc = json.loads(out)
    assert doc["setup"]["tyre_scale"] == 0.7
    assert doc["setup"]["identification"]["memory"] == 10.0
    ident = doc["identification"]
    assert ident["C_F"] == pytest.approx(0.7 * 400000.0, rel=1e-15)  # the scaled machine's
    assert abs(ident["error_F"]) < 1.0 and abs(ident["error_R"]) < 1.0  # % (magic, 0.1 g)
    assert {"C_F_hat", "C_R_hat", "identification_used"} <= set(doc["series"])
    assert len({len(v) for v in doc["series"].values()}) == 1
    code, out, _ = run(capsys, *argv, "--json")
    doc = json.loads(out)
    assert doc["identification"] is None and "C_F_hat" not in doc["series"]
    assert doc["setup"]["identification"] is None


def test_out_writes_every_file_and_refuses_a_busy_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "weave"
    argv = ["maneuver", "weave", "--design", "lqr", "--speed", "11", "--out", str(out)]
    code, stdout, _ = run(capsys, *argv)
    assert code == 0
    names = {"weave.json", "weave.csv", "weave_loops.png", "weave_loops.svg"}
    assert {p.name for p in out.iterdir()} == names
    assert f"wrote 4 files to {out}" in stdout
    with (out / "weave.csv").open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(json.loads((out / "weave.json").read_text())["series"]["t"])
    # a second run without --force is refused before any work, one line, nothing changed
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert "is not empty; add --force" in one_error_line(err)
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    code, _, _ = run(capsys, *argv, "--force", "--formats", "png")
    assert code == 0
    assert {p.name for p in out.iterdir()} == names  # force replaces, never deletes
    assert [p.name for p in tmp_path.iterdir()] == ["weave"]  # no staging folder left


def test_a_failed_simulation_leaves_no_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "w"
    code, _, err = run(
        capsys, "maneuver", "weave", "--design", "emulation", "--speed", "20",
        "--amplitude", "0.85", "--out", str(out),
    )  # fmt: skip
    assert code == 2
    assert "cannot be reached" in one_error_line(err)
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["weave", "--design", "sbw", "--speed", "11"], "invalid choice: 'sbw'"),
        (["weave", "--design", "lqr"], "--speed"),
        (["weave", "--design", "lqr", "--speed", "0"], "'0' must be a finite number > 0"),
        (["weave", "--design", "lqr", "--speed", "11", "--amplitude", "1.5"], "amplitude = 1.5 g"),
        (["weave", "--design", "lqr", "--speed", "11", "--frequency", "9"], "frequency = 9.0 Hz"),
        (
            ["weave", "--design", "lqr", "--speed", "11", "--tyre", "brush"],
            "invalid choice: 'brush'",
        ),
        (
            ["weave", "--design", "lqr", "--speed", "11", "--formats", "pdf"],
            "format 'pdf' is unknown",
        ),
        (["weave", "--design", "lqr", "--speed", "11", "--set", "omega_A=-1"], "omega_A = -1.0"),
        (["lane-change", "--design", "lqr", "--speed", "11", "--preview", "-2"], "'-2' must be"),
        (["lane-change", "--design", "lqr", "--speed", "11", "--preview", "1e-4"], "too short"),
        (["spin", "--design", "lqr"], "invalid choice: 'spin'"),
        (
            ["weave", "--design", "fws-column", "--speed", "11", "--identify"],
            "identification does not apply to design 'fws-column'",
        ),
        (
            ["lane-change", "--design", "rws-column", "--speed", "11", "--identify"],
            "identification does not apply to design 'rws-column'",
        ),
        (["weave", "--design", "lqr", "--speed", "11", "--tyre-scale", "0"], "'0' must be"),
        (
            ["weave", "--design", "lqr", "--speed", "11", "--tyre-scale", "1e9"],
            "tyre_scale = 1000000000.0 is not allowed: parameter C_F",
        ),
    ],
)
def test_bad_input_is_one_line_and_status_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], words: str
) -> None:
    code, out, err = run(capsys, "maneuver", *argv)
    assert code == 2 and out == ""
    assert words in one_error_line(err)


@pytest.mark.slow
def test_study_with_identification_writes_the_section(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "study"
    code, _, _ = run(
        capsys, "study", "--speeds", "5:20:5", "--designs", "fws-column,feel-emulation",
        "--identification", "--out", str(out),
    )  # fmt: skip
    assert code == 0
    files = {p.name for p in out.iterdir()}
    extra = {"identification.json", "identification_feel.csv", "identification_convergence.csv"}
    extra |= {f"{stem}.png" for stem, _, _ in IDENTIFICATION_FIGURES}
    assert extra <= files
    doc = json.loads((out / "identification.json").read_text(encoding="utf-8"))
    rows = doc["feel"]["rows"]
    # the emulation designs among --designs, 3 speeds, 3 tyre factors, off and on
    assert {r["design"] for r in rows} == {"feel-emulation"} and len(rows) == 3 * 3 * 2
    assert all(r["failure"] is None for r in rows)
    assert "Cornering-stiffness identification" in (out / "report.html").read_text("utf-8")


def test_study_with_maneuvers_writes_the_section(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "study"
    designs = "fws-column,emulation"
    code, _, _ = run(
        capsys, "study", "--speeds", "5:20:5", "--designs", designs, "--maneuvers",
        "--out", str(out),
    )  # fmt: skip
    assert code == 0
    files = {p.name for p in out.iterdir()}
    extra = {"maneuvers.json", "maneuvers_weave.csv", "maneuvers_lane_change.csv"}
    extra |= {f"{stem}.png" for stem, _, _ in MANEUVER_FIGURES}
    assert extra <= files
    doc = json.loads((out / "maneuvers.json").read_text(encoding="utf-8"))
    weave_rows = doc["weave"]["rows"]
    assert {(r["design"], r["speed"]) for r in weave_rows} == {
        (d, v) for d in designs.split(",") for v in (5.0, 11.0, 20.0)
    }
    assert [r["design"] for r in doc["lane_change"]["rows"]] == designs.split(",")
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "Manoeuvres on the nonlinear machine" in page
    assert page.count("data:image/png;base64,") >= len(MANEUVER_FIGURES) + 1
    assert set(DESIGNS) >= {r["design"] for r in weave_rows}
