"""Fig. 2 study: panels, files, claims table and the ``rwsteer reproduce fig2`` command."""

from __future__ import annotations

import csv
import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from rwsteer._io import OutputExistsError
from rwsteer.cli import main, reproduce
from rwsteer.models import ParameterError, Parameters, linearize_sweep
from rwsteer.models.stability import onset_speed
from rwsteer.studies import fig2
from rwsteer.studies.fig2 import PANELS, Fig2Result, fig2_study

from .reference import reference_matrices

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
REF = Parameters.reference()


@pytest.fixture(scope="module")
def result() -> Fig2Result:
    return fig2_study()


@pytest.fixture(scope="module")
def written(result: Fig2Result, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fig2") / "out"
    result.write(out)
    return out


@pytest.fixture
def only_fig2(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Register only the fig2 target, so these tests do not depend on other studies."""
    monkeypatch.setattr(reproduce, "TARGETS", {"fig2": reproduce.TARGETS["fig2"]})
    yield


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


# ----------------------------------------------------------------- computed content
def test_panel_a_poles_match_hand_matrices(result: Fig2Result) -> None:
    panel = result.panels["fig2a"]
    assert panel.poles.shape == (panel.values.size, 4)
    for k in (0, panel.values.size // 2, panel.values.size - 1):
        A = reference_matrices("fws-column", float(panel.values[k]), REF)[0]
        expected = np.sort_complex(np.linalg.eigvals(A))
        # 1e-9 relative to the largest pole: CasADi and the hand matrices agree to ~1e-14.
        scale = np.abs(expected).max()
        np.testing.assert_allclose(np.sort_complex(panel.poles[k]), expected, atol=1e-9 * scale)


def test_loci_are_continuous(result: Fig2Result) -> None:
    # Tracking keeps each column on one branch: steps along a column are smaller than the
    # distance to any other pole at the next point (the assignment's defining property,
    # checked here on the fine C_R sweep where no poles meet).
    poles = result.panels["fig2b"].poles
    step = np.abs(np.diff(poles, axis=0))
    others = np.abs(poles[1:, :, None] - poles[:-1, None, :])
    for j in range(poles.shape[1]):
        assert np.all(step[:, j] <= np.delete(others[:, j, :], j, axis=1).min(axis=1) + 1e-12)


def test_panel_b_and_c_parameters(result: Fig2Result) -> None:
    b, c = result.panels["fig2b"], result.panels["fig2c"]
    assert b.values[0] == pytest.approx(REF.C_R) and b.values[-1] < b.values[0]
    assert c.values[0] == pytest.approx(REF.t) and c.values[-1] < c.values[0]
    A = linearize_sweep("fws-column", [result.panel_speed], REF.replace(C_R=float(b.values[7]))).A
    np.testing.assert_allclose(
        np.sort_complex(b.poles[7]), np.sort_complex(np.linalg.eigvals(A[0])), atol=1e-12
    )


def test_thresholds_are_consistent_with_hand_matrices(result: Fig2Result) -> None:
    v = result.panel_speed
    cr = result.cr_threshold_free
    assert cr is not None
    # The free-control system changes stability at the reported C_R (±1e-6 relative is
    # 1e4 times the refinement tolerance).
    for factor, sign in ((1 + 1e-6, -1.0), (1 - 1e-6, 1.0)):
        A = reference_matrices("fws-column", v, REF.replace(C_R=cr * factor))[0]
        assert sign * np.linalg.eigvals(A).real.max() > 0.0
    # The closed-form C_R gives v_crit = v exactly (recomputed from the formula).
    c = result.cr_closed_form
    assert c is not None
    l_wb = REF.a + REF.b
    v_crit = math.sqrt(REF.C_F * c * l_wb**2 / (REF.m * (REF.a * REF.C_F - REF.b * c)))
    assert v_crit == pytest.approx(v, rel=1e-12)
    # Trail threshold: the hand-wheel mode is real just below and complex just above.
    t = result.trail_threshold
    assert t is not None

    def n_real(x: float) -> int:
        w = np.linalg.eigvals(reference_matrices("fws-column", v, REF.replace(t=x))[0])
        return int(np.sum(w.imag == 0.0))

    assert n_real(t * (1 - 1e-4)) == 2
    assert n_real(t * (1 + 1e-4)) == 0


def test_damping_tables(result: Fig2Result) -> None:
    factors = [d.factor for d in result.damping_onsets]
    assert factors == list(fig2.ONSET_TABLE_FACTORS)
    for d in result.damping_onsets:
        assert d.d_S == pytest.approx(d.factor * REF.d_S)
    assert [s for s, _ in result.minimum_damping] == list(fig2.MIN_DAMPING_SPEEDS)


# ----------------------------------------------------------------- claims
def test_claims_table(result: Fig2Result) -> None:
    ids = [c.id for c in result.claims()]
    assert len(ids) == len(set(ids))
    for needed in ("2a.onset", "2a.kind", "2b.free", "2b.fixed", "2b.zeta", "2c.real"):
        assert needed in ids
    for needed in ("2d.onset", "2d.min", "2e.real", "2.2.fixed"):
        assert needed in ids
    assert all(c.verdict in ("PASS", "FAIL") for c in result.claims())
    table = result.claims_table().splitlines()
    assert len(table) == len(result.claims()) + 2
    # Aligned: the verdict column starts at the same offset on every row.
    offset = table[0].index("verdict")
    assert all(line[offset : offset + 4] in ("PASS", "FAIL") for line in table[2:])
    # The evidence names numbers: every claim's evidence holds at least one digit.
    assert all(any(ch.isdigit() for ch in c.evidence) for c in result.claims())


def test_claims_follow_the_parameters() -> None:
    # A much stiffer trail/column raises ω_s; the onset moves and the claim text follows.
    res = fig2_study(REF.replace(i_ST=200.0))
    onset = onset_speed("fws-column", REF.replace(i_ST=200.0), speeds=fig2.ONSET_SEARCH)
    claim = next(c for c in res.claims() if c.id == "2a.onset")
    expected = "stable on" if onset is None else f"{onset.speed:.4f} m/s"
    assert expected in claim.evidence


def test_summary_is_one_row_per_claim(result: Fig2Result) -> None:
    rows = result.summary()
    assert [r["id"] for r in rows] == [c.id for c in result.claims()]
    for row, c in zip(rows, result.claims(), strict=True):
        assert row == {
            "id": c.id,
            "statement": c.statement,
            "evidence": c.evidence,
            "criterion": c.criterion,
            "passed": c.passed,
            "verdict": c.verdict,
        }
    assert result.passed == all(c.passed for c in result.claims())
    # The numbers that summary() used to return are in to_json(), the fig2.json document.
    doc = result.to_json()
    assert doc["panel_speed"] == result.panel_speed
    assert doc["cr_threshold_free"] == result.cr_threshold_free
    assert [c["id"] for c in doc["claims"]] == [c.id for c in result.claims()]


# ----------------------------------------------------------------- files
def test_written_files(written: Path, result: Fig2Result) -> None:
    for name in PANELS:
        png = (written / f"{name}.png").read_bytes()
        assert png.startswith(PNG_SIGNATURE)
        root = ET.parse(written / f"{name}.svg").getroot()
        assert root.tag.endswith("svg")
        header, rows = read_csv(written / f"{name}.csv")
        panel = result.panels[name]
        expected = ["speed [m/s]"] if panel.swept == "speed" else [f"{panel.swept} [{panel.unit}]"]
        if name == "fig2d":
            expected = ["d_S [N m s/rad]", *expected]
        assert header == [*expected, "pole", "re [1/s]", "im [rad/s]"]
        assert len(rows) == panel.poles.size
        values = np.array([[float(x) for x in row] for row in rows])
        re = values[:, -2].reshape(panel.poles.shape)
        im = values[:, -1].reshape(panel.poles.shape)
        # 12 significant digits in the file.
        np.testing.assert_allclose(re + 1j * im, panel.poles, rtol=1e-11, atol=1e-11)
    for extra in ("fig2d_onset.csv", "fig2d_min_damping.csv"):
        header, rows = read_csv(written / extra)
        assert rows and all(len(r) == len(header) for r in rows)
    header, rows = read_csv(written / "claims.csv")
    assert header == ["id", "statement", "evidence", "criterion", "verdict"]
    assert [r[0] for r in rows] == [c.id for c in result.claims()]
    assert [r[4] for r in rows] == [c.verdict for c in result.claims()]
    for md_name in ("claims.md", "fig2.md"):
        md = (written / md_name).read_text(encoding="utf-8")
        assert all(f"| {c.id} |" in md for c in result.claims())
    summary = json.loads((written / "fig2.json").read_text(encoding="utf-8"))
    assert summary["parameters"] == REF.as_dict()
    assert summary == json.loads(json.dumps(result.to_json()))  # fig2.json is to_json()
    assert not list(written.glob(".*.partial"))


def test_write_refuses_non_empty_folder_without_force(written: Path, result: Fig2Result) -> None:
    before = (written / "claims.csv").stat().st_mtime_ns
    with pytest.raises(OutputExistsError, match="force"):
        result.write(written)
    assert (written / "claims.csv").stat().st_mtime_ns == before


def test_plot_panel(result: Fig2Result) -> None:
    fig = result.plot_panel("fig2e")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "Re s [1/s]" and ax.get_ylabel() == "Im s [rad/s]"
    assert "2e" in ax.get_title()
    assert [a.get_ylabel() for a in fig.axes[1:]] == ["speed v [m/s]"]  # the colour bar
    assert any(np.asarray(line.get_xdata())[0] == 0.0 for line in ax.get_lines())  # Re = 0
    with pytest.raises(ValueError, match="fig2z"):
        result.plot_panel("fig2z")


def test_study_input_errors() -> None:
    with pytest.raises(ParameterError, match="panel_speed"):
        fig2_study(panel_speed=-1.0)
    with pytest.raises(ParameterError, match="convention"):
        fig2_study(convention="sae")
    with pytest.raises(ParameterError, match="strictly increasing"):
        fig2_study(speeds=[3.0, 2.0, 4.0])
    with pytest.raises(ParameterError, match="d_S"):
        fig2_study(REF.replace(d_S=0.0))


# ----------------------------------------------------------------- CLI
def test_cli_writes_and_exits_zero_even_with_failed_claims(
    only_fig2: None,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(fig2, "ONSET_BAND", (1.0, 2.0))  # forces claim 2a.onset to FAIL
    out = tmp_path / "fig2"
    assert main(["reproduce", "fig2", "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    row = next(line for line in stdout.splitlines() if line.startswith("2a.onset"))
    assert "FAIL" in row
    assert (out / "fig2a.png").read_bytes().startswith(PNG_SIGNATURE)
    # Second run into the same (now non-empty) folder: refused, status 2, one line.
    assert main(["reproduce", "fig2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--force" in err
    # --force overwrites.
    stamp = (out / "claims.csv").stat().st_mtime_ns
    assert main(["reproduce", "fig2", "--out", str(out), "--force"]) == 0
    assert (out / "claims.csv").stat().st_mtime_ns >= stamp
    capsys.readouterr()
    # --check: the same run and files, but status 1 and one stderr line naming the
    # failed claims.
    assert main(["reproduce", "fig2", "--out", str(out), "--force", "--check"]) == 1
    captured = capsys.readouterr()
    _, rows = read_csv(out / "claims.csv")
    failed = [r[0] for r in rows if r[4] == "FAIL"]
    assert "2a.onset" in failed
    err_lines = captured.err.strip().splitlines()
    assert err_lines == [
        f"rwsteer: check failed: {len(failed)} of {len(rows)} claims FAIL: " + ", ".join(failed)
    ]
    assert f"{len(rows) - len(failed)} of {len(rows)} claims PASS; wrote" in captured.out


@pytest.mark.parametrize(
    "argv",
    [
        ["--set", "C_R=-1"],
        ["--set", "nosuch=1"],
        ["--set", "d_S=0"],
        ["--speed", "0"],
        ["--speed", "nan"],
        ["--speed", "fast"],
        ["--convention", "sae"],
        ["--vehicle", "no-such-machine"],
    ],
)
def test_cli_bad_input_exit_2_one_line(
    only_fig2: None, tmp_path: Path, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    assert main(["reproduce", "fig2", "--out", str(out), *argv]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rwsteer")
    assert "Traceback" not in captured.err
    assert not out.exists() or not any(out.iterdir())  # nothing written
