"""``rwsteer linearize``: JSON and table output, speed grids, overrides, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from rwsteer.cli import main
from rwsteer.models import SYSTEMS, Parameters, linearize, symbolic_system


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, Any]:
    code, out, err = _run(capsys, "linearize", "--json", *argv)
    assert code == 0, err
    assert err == ""
    doc: dict[str, Any] = json.loads(out)
    return doc


def _poles_match(listed: list[list[float]], A: NDArray[np.float64]) -> None:
    """Poles printed as [[re, im], ...] against numpy's eigenvalues of the printed A."""
    got = np.array([complex(re, im) for re, im in listed])
    want = np.linalg.eigvals(A)
    assert got.shape == want.shape
    # Same LAPACK routine on the same matrix; only the order may differ.
    np.testing.assert_allclose(
        np.sort_complex(got), np.sort_complex(want), rtol=0, atol=1e-12 * float(np.linalg.norm(A))
    )


@pytest.mark.parametrize("system", SYSTEMS)
def test_json_shape_for_every_system(capsys: pytest.CaptureFixture[str], system: str) -> None:
    doc = _json(capsys, "--system", system, "--speed", "7.5", "--speed", "20")
    sym = symbolic_system(system)
    assert doc["system"] == system
    assert doc["states"] == list(sym.states)
    assert doc["inputs"] == list(sym.inputs)
    params = doc["parameters"]
    assert list(params) == list(Parameters.symbols())
    assert Parameters.from_mapping(params) == Parameters.reference()
    n, m = len(sym.states), len(sym.inputs)
    assert [r["speed"] for r in doc["results"]] == [7.5, 20.0]
    for res in doc["results"]:
        assert set(res) >= {"speed", "A", "B", "poles"}
        A, B = np.array(res["A"]), np.array(res["B"])
        assert A.shape == (n, n)
        assert B.shape == (n, m)
        assert all(len(z) == 2 for z in res["poles"])
        # JSON floats round-trip exactly (shortest repr), so the printed matrices are the
        # library's matrices bit for bit.
        lm = linearize(system, res["speed"])
        np.testing.assert_array_equal(A, lm.A)
        np.testing.assert_array_equal(B, lm.B)
        _poles_match(res["poles"], A)


def test_speed_grid_is_inclusive(capsys: pytest.CaptureFixture[str]) -> None:
    doc = _json(capsys, "--system", "bicycle", "--speeds", "5:20:2.5")
    speeds = [r["speed"] for r in doc["results"]]
    np.testing.assert_allclose(speeds, [5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0], rtol=0, atol=0)
    # A grid whose STOP is not on a step stops below it.
    doc = _json(capsys, "--system", "bicycle", "--speeds", "1:2:0.4")
    np.testing.assert_allclose([r["speed"] for r in doc["results"]], [1.0, 1.4, 1.8], rtol=1e-15)
    # 0.1 steps accumulate rounding: STOP still included (the 1e-9 grid tolerance).
    doc = _json(capsys, "--system", "bicycle", "--speeds", "0.1:0.7:0.1")
    assert len(doc["results"]) == 7
    assert doc["results"][-1]["speed"] == pytest.approx(0.7, rel=1e-12)


def test_single_point_grid_and_mixed_speeds(capsys: pytest.CaptureFixture[str]) -> None:
    doc = _json(capsys, "--system", "bicycle", "--speeds", "3:3:1", "--speed", "9")
    assert sorted(r["speed"] for r in doc["results"]) == [3.0, 9.0]


def test_set_override_changes_parameters_and_A(capsys: pytest.CaptureFixture[str]) -> None:
    base = _json(capsys, "--system", "rws-column", "--speed", "10")
    over = _json(capsys, "--system", "rws-column", "--speed", "10", "--set", "C_R=2e5")
    assert over["parameters"]["C_R"] == 2e5
    assert base["parameters"]["C_R"] == Parameters.reference().C_R
    assert {k: v for k, v in over["parameters"].items() if k != "C_R"} == {
        k: v for k, v in base["parameters"].items() if k != "C_R"
    }
    A_over, A_base = np.array(over["results"][0]["A"]), np.array(base["results"][0]["A"])
    assert not np.array_equal(A_over, A_base)
    lm = linearize("rws-column", 10.0, Parameters.reference().replace(C_R=2e5))
    np.testing.assert_array_equal(A_over, lm.A)


def test_repeated_set_and_vehicle_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    p = Parameters.reference().replace(m=20000.0)
    body = "\n".join(f"{k} = {v!r}" for k, v in p.as_dict().items())
    path = tmp_path / "heavy.toml"
    path.write_text(f"[parameters]\n{body}\n", encoding="utf-8")
    doc = _json(
        capsys, "--system", "sbw", "--speed", "5", "--vehicle", str(path),
        "--set", "t=0.05", "--set", "i_H=10",
    )  # fmt: skip
    want = p.replace(t=0.05, i_H=10.0)
    assert Parameters.from_mapping(doc["parameters"]) == want
    np.testing.assert_array_equal(doc["results"][0]["A"], linearize("sbw", 5.0, want).A)


def test_paper_convention_flag(capsys: pytest.CaptureFixture[str]) -> None:
    iso = _json(capsys, "--system", "rws-column", "--speed", "10")
    paper = _json(capsys, "--system", "rws-column", "--speed", "10", "--convention", "paper")
    np.testing.assert_array_equal(
        paper["results"][0]["A"], linearize("rws-column", 10.0, convention="paper").A
    )
    assert iso["results"][0]["A"] != paper["results"][0]["A"]


def test_table_output(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, "linearize", "--system", "rws-column", "--speeds", "5:15:5")
    assert code == 0, err
    assert err == ""
    lines = out.strip().splitlines()
    assert "rws-column" in lines[0]
    assert "beta, r, theta_dot, theta" in lines[0]
    assert "speed" in lines[1]
    rows = lines[2:]
    assert len(rows) == 3
    for row, v in zip(rows, (5.0, 10.0, 15.0), strict=True):
        fields = row.split()
        assert float(fields[0]) == v
        # Second column: the spectral abscissa, printed to 5 significant digits.
        abscissa = linearize("rws-column", v).poles()[0].real
        assert float(fields[1]) == pytest.approx(abscissa, rel=1e-4)
        assert len(fields) >= 2 + 4  # four poles follow (complex ones as a+bj)
    assert not out.lstrip().startswith("{")


@pytest.mark.parametrize(
    "argv",
    [
        ["--system", "car", "--speed", "10"],
        ["--system", "bicycle", "--speed", "0"],
        ["--system", "bicycle", "--speed", "-3"],
        ["--system", "bicycle", "--speed", "nan"],
        ["--system", "bicycle", "--speed", "fast"],
        ["--system", "bicycle"],
        ["--system", "bicycle", "--speeds", "5:1:1"],
        ["--system", "bicycle", "--speeds", "0:5:1"],
        ["--system", "bicycle", "--speeds", "1:5:0"],
        ["--system", "bicycle", "--speeds", "1:5"],
        ["--system", "bicycle", "--speed", "10", "--set", "nope=1"],
        ["--system", "bicycle", "--speed", "10", "--set", "m=-1"],
        ["--system", "bicycle", "--speed", "10", "--set", "m=abc"],
        ["--system", "bicycle", "--speed", "10", "--set", "m"],
        ["--system", "bicycle", "--speed", "10", "--set", "m=nan"],
        ["--system", "bicycle", "--speed", "10", "--vehicle", "/nonexistent/v.toml"],
        ["--system", "bicycle", "--speed", "10", "--vehicle", "tractor"],
        ["--system", "bicycle", "--speed", "10", "--convention", "sae"],
    ],
)
def test_bad_input_exits_2_with_one_line(
    capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    code, out, err = _run(capsys, "linearize", "--json", *argv)
    assert code == 2
    assert out == ""
    assert err.endswith("\n")
    assert err.count("\n") == 1, err
    assert err.startswith("rwsteer")
    assert "Traceback" not in err


def test_bad_input_messages_name_the_problem(capsys: pytest.CaptureFixture[str]) -> None:
    cases = {
        ("--set", "m=-1"): ("m = -1.0", "allowed: in [100, 200000]"),
        ("--set", "nope=1"): ("nope", "unknown parameter"),
        ("--set", "m=abc"): ("abc", "not a number"),
        ("--speeds", "5:1:1"): ("STOP", "START"),
    }
    for extra, parts in cases.items():
        argv = ["linearize", "--system", "bicycle", *extra]
        if extra[0] == "--set":
            argv += ["--speed", "10"]
        code, _, err = _run(capsys, *argv)
        assert code == 2
        for part in parts:
            assert part in err, (part, err)


def test_toml_with_unknown_key_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    body = "\n".join(f"{k} = {v!r}" for k, v in Parameters.reference().as_dict().items())
    path = tmp_path / "typo.toml"
    path.write_text(f"[parameters]\n{body}\nC_RR = 1.0\n", encoding="utf-8")
    code, out, err = _run(
        capsys, "linearize", "--system", "bicycle", "--speed", "10", "--vehicle", str(path)
    )
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert "C_RR" in err
    assert str(path) in err
    assert "Traceback" not in err


def _console_command() -> list[str]:
    script = Path(sys.executable).with_name("rwsteer")
    return [str(script)] if script.exists() else [sys.executable, "-m", "rwsteer.cli"]


def test_console_script_subprocess() -> None:
    cmd = [*_console_command(), "linearize", "--system", "bicycle", "--speed", "10", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    np.testing.assert_array_equal(doc["results"][0]["A"], linearize("bicycle", 10.0).A)
    bad = subprocess.run(
        [*_console_command(), "linearize", "--system", "bicycle", "--speed", "0"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert bad.returncode == 2
    assert bad.stdout == ""
    assert bad.stderr.count("\n") == 1
    assert "Traceback" not in bad.stderr


def test_module_entry_point_subprocess() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "rwsteer.cli", "linearize", "--system", "motor", "--speed", "1"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "motor" in proc.stdout.splitlines()[0]
