"""Edge values end in a one-line error or a valid result, never a traceback or NaN.

Issue 10, item 8: ``design --damping 1e308``, ``--set C_F=1e308``, ``--speed 1e-200``
ended in ``LinAlgError`` tracebacks; ``--set J_S=1e-320`` printed a certified design of
a subnormal hand wheel and ``--set L=1e-300`` lost the motor pole of ``sbw-full``. Each
case below failed before the admissible ranges (``Parameters`` fields and
``rwsteer.models.INPUT_RANGES``) and the last guard (``NumericalError``) existed.

The ranges are written out by hand in ``tests/test_parameters.py`` (``RANGES``) and
the speed range here; ``tests/test_docs.py`` checks the documented table against the
code.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rwsteer.design import PoleRegion, design
from rwsteer.errors import NumericalError, ParameterError
from rwsteer.models import (
    SYSTEMS,
    Parameters,
    linearize,
    linearize_sweep,
    load_vehicle,
    parameter_specs,
)

from .strategies import BANDS, DYNAMIC_INDEX
from .test_cli_rules import one_error_line, run
from .test_parameters import ALLOWED_TEXT, RANGES

REF = Parameters.reference()
SPEED_TEXT = "in [0.01, 100]"  # by hand: 1 cm/s .. 360 km/h, both ends admissible
# Edge values tried for every parameter and numeric option: zero, negative, NaN, ±inf,
# the smallest subnormal, a subnormal and the largest magnitudes.
EDGES = (0.0, -1.0, math.nan, math.inf, -math.inf, 5e-324, 1e-320, 1e-300, 1e308, -1e308)


def _inside(symbol: str, x: float) -> bool:
    lo, hi = RANGES[symbol]
    return lo <= x <= hi and not (symbol == "C_mf" and x == hi)


def _assert_no_nan_or_inf(text: str) -> None:
    # every number the commands print or put in JSON; json.dumps(allow_nan=False)
    # would refuse them in JSON, so this is about the tables
    assert not re.search(r"\b(nan|inf)\b", text, re.IGNORECASE), text


# ------------------------------------------------------------ the five commands of the issue
ISSUE_CASES = [
    (
        ["design", "--method", "emulation", "--damping", "1e308", "--speed", "10"],
        "damping = 1e+308 N m s/rad is not allowed; allowed: finite, in [0, 10000]",
    ),
    (
        ["design", "--method", "optimal-damping", "--set", "C_F=1e308", "--speed", "10"],
        f"parameter C_F = 1e+308 [N/rad] is out of range; allowed: {ALLOWED_TEXT['C_F']}",
    ),
    (
        ["design", "--method", "emulation", "--speed", "1e-200"],
        f"speed = 1e-200 m/s is not allowed; allowed: finite, {SPEED_TEXT}",
    ),
    (
        ["design", "--method", "emulation", "--set", "J_S=1e-320", "--speed", "10"],
        f"parameter J_S = 1e-320 [kg m^2] is out of range; allowed: {ALLOWED_TEXT['J_S']}",
    ),
    (
        ["linearize", "--system", "sbw", "--set", "L=1e-300", "--speed", "10"],
        f"parameter L = 1e-300 [H] is out of range; allowed: {ALLOWED_TEXT['L']}",
    ),
    (
        ["linearize", "--system", "sbw-full", "--set", "L=1e-300", "--speed", "10"],
        f"parameter L = 1e-300 [H] is out of range; allowed: {ALLOWED_TEXT['L']}",
    ),
]


@pytest.mark.parametrize(("argv", "words"), ISSUE_CASES)
def test_issue_commands_give_one_line_naming_value_and_range(
    capsys: pytest.CaptureFixture[str], argv: list[str], words: str
) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert words in one_error_line(err)


def _console() -> list[str]:
    script = Path(sys.executable).with_name("rwsteer")
    return [str(script)] if script.exists() else [sys.executable, "-m", "rwsteer.cli"]


@pytest.mark.parametrize(("argv", "words"), ISSUE_CASES[:5])
def test_issue_commands_as_console_script_print_no_traceback(argv: list[str], words: str) -> None:
    proc = subprocess.run(
        [*_console(), *argv], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    assert "Traceback" not in proc.stderr
    assert words in one_error_line(proc.stderr)


# ------------------------------------------------------------ every parameter via --set
SET_CASES = [(s, x) for s in RANGES for x in EDGES]


@pytest.mark.parametrize(("symbol", "value"), SET_CASES)
def test_set_edge_values(capsys: pytest.CaptureFixture[str], symbol: str, value: float) -> None:
    code, out, err = run(
        capsys, "linearize", "--system", "sbw-full", "--speed", "10", "--set", f"{symbol}={value!r}"
    )
    if _inside(symbol, value):  # d_S = 0, K_F = 0, E_mf = 0 or -1: a valid result
        assert code == 0, err
        _assert_no_nan_or_inf(out)
        return
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert f"parameter {symbol} = " in line and ALLOWED_TEXT[symbol] in line


def test_combination_outside_the_numerics_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    # every factor in range, the product not: K_M K_B i_H^2 / R = 10 * 10 * 64 / 0.001
    # = 6.4e6 N m s/rad at the hand wheel, the default damping of the emulation designs
    code, _, err = run(
        capsys, "design", "--method", "emulation", "--speed", "10",
        "--set", "K_M=10", "--set", "K_B=10", "--set", "R=0.001",
    )  # fmt: skip
    assert code == 2
    line = one_error_line(err)
    assert "K_M K_B i_H^2 / R = 6.4e+06 N m s/rad" in line and "allowed: <= 10000" in line
    with pytest.raises(ParameterError, match="back-EMF damping"):
        REF.replace(K_M=10.0, K_B=10.0, R=0.001)
    # the limit itself is admissible: 10 * 10 * 10^2 / 1 = 1e4 N m s/rad exactly
    edge = REF.replace(K_M=10.0, K_B=10.0, i_H=10.0, R=1.0)
    assert edge.K_M * edge.K_B * edge.i_H**2 / edge.R == 1e4
    with pytest.raises(ParameterError, match="back-EMF damping"):
        edge.replace(R=math.nextafter(1.0, 0.0))


# ------------------------------------------------------------ speeds
@pytest.mark.parametrize(
    "value", [*EDGES, math.nextafter(0.01, 0.0), math.nextafter(100.0, math.inf)]
)
def test_speed_edge_values(capsys: pytest.CaptureFixture[str], value: float) -> None:
    code, out, err = run(capsys, "design", "--method", "lqr", "--speed", repr(value))
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert "speed = " in line and SPEED_TEXT in line


@pytest.mark.parametrize("value", [0.01, 100.0])
def test_speed_range_ends_give_finite_designs(
    capsys: pytest.CaptureFixture[str], value: float
) -> None:
    for method in ("emulation", "optimal-damping", "lqr", "feel-lqr"):
        code, out, err = run(
            capsys, "design", "--method", method, "--speed", repr(value), "--json", "--no-certify"
        )
        assert code == 0, err
        doc = json.loads(out)  # the CLI refuses NaN in JSON (allow_nan=False)
        assert np.isfinite(doc["results"][0]["K"]).all()


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("1e-200:1:0.5", "START = 1e-200 m/s"),
        ("0:10:1", "START = 0 m/s"),
        ("-5:10:1", "START = -5 m/s"),
        ("1:1e308:1", "STOP = 1e+308 m/s"),
        ("1:100.5:0.5", "STOP = 100.5 m/s"),
        ("nan:10:1", "must be finite"),
        ("1:inf:1", "must be finite"),
        ("1:10:nan", "must be finite"),
        ("1:10:0", "STEP = 0"),
        ("1:10:-1", "STEP = -1"),
        ("1:10:5e-324", "points"),
    ],
)
def test_speeds_edge_values(capsys: pytest.CaptureFixture[str], spec: str, words: str) -> None:
    code, out, err = run(capsys, "design", "--method", "lqr", "--speeds", spec)
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert "--speeds" in line and words in line
    if "START =" in words or "STOP =" in words:
        assert SPEED_TEXT in line


# ------------------------------------------------------------ options
DAMPING_TEXT = "in [0, 10000]"  # by hand: no haptic unit brakes harder than 1e4 N m s/rad
RHO_TEXT = "in [1e-09, 1e+09]"  # by hand: six decades either side of 1/U_max^2


@pytest.mark.parametrize("command", ["design", "export-c", "certify", "study"])
@pytest.mark.parametrize("value", [*EDGES, 1e4 + 1.0])
def test_damping_edge_values(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, command: str, value: float
) -> None:
    if 0.0 <= value <= 1e4:
        # zero and the subnormals are admissible (no friction); checked in the API test
        return
    argv = {
        "design": ["design", "--method", "emulation", "--speed", "10"],
        "export-c": ["export-c", "--method", "emulation", "--out", str(tmp_path / "c")],
        "certify": ["certify", "--speeds", "5:10:1"],
        "study": ["study", "--out", str(tmp_path / "s")],
    }[command]
    code, out, err = run(capsys, *argv, "--damping", repr(value))
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert "damping = " in line and DAMPING_TEXT in line
    assert not (tmp_path / "c").exists() and not (tmp_path / "s").exists()


@pytest.mark.parametrize("value", [0.0, 5e-324, 1e-300])
def test_admissible_tiny_damping_gives_a_finite_design(value: float) -> None:
    res = design("emulation", REF, [0.01, 10.0, 100.0], damping=value)
    ref = design("emulation", REF, [0.01, 10.0, 100.0], damping=0.0)
    # d enters K linearly (K_phi_dot = R d / (K_M i_H^2) - K_B): a subnormal d is d = 0
    # to rounding of the other terms
    np.testing.assert_allclose(res.K, ref.K, rtol=1e-15, atol=0.0)
    assert np.isfinite(res.poles).all()


@pytest.mark.parametrize("value", [*EDGES, 1e10])
def test_rho_edge_values(capsys: pytest.CaptureFixture[str], value: float) -> None:
    argv = ["design", "--method", "feel-lqr", "--speed", "10", "--rho", repr(value)]
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert "rho = " in line and RHO_TEXT in line


@pytest.mark.parametrize("value", [*EDGES, 1001.0])
def test_step_torque_edge_values(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, value: float
) -> None:
    argv = ["study", "--out", str(tmp_path / "s"), "--step-torque", repr(value)]
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert "step_torque = " in line and "in [0.001, 1000]" in line


REGION_CASES = [
    # (text, accepted, words): by hand, decay in [0, 1e4] 1/s, damping ratio in [0, 1),
    # frequency in [1e-3, 1e9] rad/s or inf (off)
    *[(f"decay={x!r}", 0.0 <= x <= 1e4, "region decay = ") for x in EDGES],
    *[(f"damping_ratio={x!r}", 0.0 <= x < 1.0, "region damping_ratio = ") for x in EDGES],
    ("damping_ratio=1", False, "region damping_ratio = 1.0"),
    *[
        (f"frequency={x!r}", x == math.inf or 1e-3 <= x <= 1e9, "region frequency = ")
        for x in EDGES
    ],
    ("frequency=1e10", False, "region frequency = 10000000000.0"),
]


@pytest.mark.parametrize(("text", "accepted", "words"), REGION_CASES)
def test_region_edge_values(
    capsys: pytest.CaptureFixture[str], text: str, accepted: bool, words: str
) -> None:
    code, out, err = run(
        capsys, "design", "--method", "optimal-damping", "--speed", "10", "--region", text,
        "--json", "--no-certify",
    )  # fmt: skip
    if accepted:
        assert code == 0, err
        doc = json.loads(out)  # allow_nan=False in the CLI: a NaN would have raised
        assert np.isfinite(doc["results"][0]["K"]).all()
        return
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert f"--region {text!r}" in line and words in line


# ------------------------------------------------------------ the TOML loader
def _vehicle(tmp_path: Path, **changes: str) -> Path:
    values = {k: repr(v) for k, v in REF.as_dict().items()} | changes
    path = tmp_path / "edge.toml"
    body = "\n".join(f"{k} = {v}" for k, v in values.items())
    path.write_text(f'name = "edge"\n[parameters]\n{body}\n', encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("key", "literal"), [("J_S", "1e-320"), ("C_F", "1e308"), ("L", "1e-300"), ("m", "nan")]
)
def test_vehicle_file_reports_the_same_range_error_with_file_and_key(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, key: str, literal: str
) -> None:
    path = _vehicle(tmp_path, **{key: literal})
    with pytest.raises(ParameterError) as direct:
        REF.replace(**{key: float(literal)})
    with pytest.raises(ParameterError) as loaded:
        load_vehicle(path)
    assert str(loaded.value) == f"{path}: {direct.value}"
    code, _, err = run(
        capsys, "linearize", "--system", "sbw", "--speed", "10", "--vehicle", str(path)
    )
    assert code == 2
    assert one_error_line(err) == f"rwsteer: error: {path}: {direct.value}"


# ------------------------------------------------------------ the last guard
def test_linearize_guard_names_speed_and_parameters(monkeypatch: pytest.MonkeyPatch) -> None:
    # Fault injection: no admissible input makes a matrix non-finite (the hypothesis test
    # below), so the guard is exercised by corrupting the evaluated Jacobians.
    from rwsteer.models import linear

    real = linear._evaluate

    def corrupted(*args: Any) -> Any:
        A, B, C, D = (np.array(M) for M in real(*args))
        A[-1, 2, 3] = math.inf  # the last speed of the sweep
        return A, B, C, D

    monkeypatch.setattr(linear, "_evaluate", corrupted)
    with pytest.raises(NumericalError) as exc:
        linearize_sweep("sbw", [5.0, 12.5, 20.0], REF)
    msg = str(exc.value)
    assert msg.startswith("sbw linear model A[2, 3] = inf is not finite at speed 20 m/s")
    assert "m=16000" in msg and "L=" not in msg  # the parameters sbw depends on
    assert isinstance(exc.value, ParameterError)  # the CLI's one-line path
    with pytest.raises(NumericalError, match="at speed 10 m/s"):
        linearize("sbw", 10.0, REF)


def test_design_guard_names_speed_method_and_options(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from rwsteer.design import emulation_gains, methods

    real = emulation_gains

    def corrupted(*args: Any, **kwargs: Any) -> Any:
        K = np.array(real(*args, **kwargs))
        K[-1, 0] = math.nan
        return K

    monkeypatch.setattr(methods, "emulation_gains", corrupted)
    with pytest.raises(NumericalError) as exc:
        design("emulation", REF, [5.0, 20.0], damping=3.0)
    msg = str(exc.value)
    assert msg.startswith("gain K[0] = nan is not finite at speed 20 m/s (method emulation)")
    assert "damping=3.0" in msg and "C_F=400000" in msg
    code, _, err = run(capsys, "design", "--method", "emulation", "--speeds", "5:20:15")
    assert code == 2
    assert "gain K[0] = nan is not finite at speed 20 m/s" in one_error_line(err)


def test_design_turns_numpy_linalg_errors_into_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    from rwsteer.design import methods

    def failing(*args: Any, **kwargs: Any) -> Any:
        raise np.linalg.LinAlgError("Array must not contain infs or NaNs")

    monkeypatch.setattr(methods, "damping_schedule", failing)
    with pytest.raises(NumericalError) as exc:
        design("optimal-damping", REF, [5.0, 20.0])
    msg = str(exc.value)
    assert msg.startswith("design 'optimal-damping' at speeds 5..20 m/s: Array must not")
    assert "\n" not in msg


# ------------------------------------------------------------ corners of the ranges
def _corner(lower: float, upper: float, upper_inclusive: bool) -> st.SearchStrategy[float]:
    top = upper if upper_inclusive else math.nextafter(upper, -math.inf)
    return st.sampled_from([lower, top])


@st.composite
def corner_parameters(draw: st.DrawFn) -> Parameters:
    """A parameter set with every field at one end of its admissible range (or, with
    probability 1/4 per field, at the reference value)."""
    values = {}
    for s in parameter_specs():
        if draw(st.integers(0, 3)) == 0:
            values[s.symbol] = getattr(REF, s.symbol)
        else:
            values[s.symbol] = draw(_corner(s.lower, s.upper, s.upper_inclusive))
    try:
        return Parameters(**values)
    except ParameterError as exc:
        # the one combination check (back-EMF damping); about a third of the corners
        assert "back-EMF damping" in str(exc)
        assume(False)
        raise  # unreachable: assume(False) stops the example


CORNER_SPEEDS = st.lists(st.sampled_from([0.01, 0.1, 1.0, 10.0, 100.0]), min_size=1, max_size=3)


def _finite(*arrays: Any) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(a)))) for a in arrays)


@settings(max_examples=40)
@given(p=corner_parameters(), v=CORNER_SPEEDS)
def test_linearize_is_finite_at_the_corners_of_the_ranges(p: Parameters, v: list[float]) -> None:
    # numpy set to raise on overflow, invalid operations and division by zero: a
    # FloatingPointError would fail the test, as would a LinAlgError or any non-finite
    # matrix or pole
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        for system in SYSTEMS:
            sweep = linearize_sweep(system, v, p)
            assert _finite(sweep.A, sweep.B, sweep.C, sweep.D, sweep.poles()), system


@settings(max_examples=30)
@given(
    p=corner_parameters(),
    v=CORNER_SPEEDS,
    method=st.sampled_from(["emulation", "optimal-damping", "lqr"]),
    full=st.booleans(),
    damping=st.sampled_from([None, 0.0, 1e4]),
)
def test_design_is_finite_or_a_rwsteer_error_at_the_corners(
    p: Parameters, v: list[float], method: str, full: bool, damping: float | None
) -> None:
    kw: dict[str, Any] = {"damping": damping} if method == "emulation" else {}
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        try:
            res = design(method, p, v, full=full, region=PoleRegion(decay=0.2), **kw)  # type: ignore[arg-type]
        except ParameterError as exc:  # RiccatiError, NumericalError, ...: one line
            assert "\n" not in str(exc)
            return
    assert _finite(res.K, res.A_cl, res.poles, res.spectral_abscissa)
    json.dumps(res.to_json(certify=False), allow_nan=False)  # no NaN in the JSON document


# ------------------------------------------------------------ the reference and the strategies
def test_strategy_bands_lie_inside_the_admissible_ranges() -> None:
    for symbol, (lo, hi) in BANDS.items():
        assert _inside(symbol, lo) and _inside(symbol, hi), symbol
    # I_z = k m a b over the bands of k, m, a and b
    low = DYNAMIC_INDEX[0] * BANDS["m"][0] * BANDS["a"][0] * BANDS["b"][0]
    high = DYNAMIC_INDEX[1] * BANDS["m"][1] * BANDS["a"][1] * BANDS["b"][1]
    assert _inside("I_z", low) and _inside("I_z", high)
    # and the largest back-EMF damping the bands allow stays under the 1e4 limit
    d = BANDS["K_M"][1] * BANDS["K_B"][1] * BANDS["i_H"][1] ** 2 / BANDS["R"][0]
    assert d <= 1e4
    assert set(BANDS) | {"I_z"} == set(Parameters.symbols())


SCALES = ("m", "I_z", "a", "b", "C_F", "C_R", "t", "mu", "i_S", "i_ST", "J_S", "R", "L",
          "K_M", "K_B", "J_H", "i_H", "i_M", "U_max")  # fmt: skip


@pytest.mark.parametrize("symbol", SCALES)
def test_reference_is_well_inside_every_range(symbol: str) -> None:
    # generous ranges: the reference machine sits at least a factor 4 from both ends of
    # every scale parameter (the shape factors C_mf, E_mf and the frictions excepted)
    lo, hi = RANGES[symbol]
    x = getattr(REF, symbol)
    assert 4.0 * lo <= x <= hi / 4.0, (symbol, lo, x, hi)


# Real machines at the ends of what is built, values by hand from public data sheets'
# orders of magnitude: each must load without an error.
SMALL_TRACTOR = {
    "m": 250.0, "I_z": 40.0, "a": 0.4, "b": 0.6, "C_F": 6e3, "C_R": 8e3, "t": 0.015,
    "i_S": 12.0, "i_ST": 12.0, "J_S": 0.02, "d_S": 0.01, "R": 0.5, "L": 5e-4,
    "K_M": 0.05, "K_B": 0.05, "J_H": 2e-5, "K_F": 1e-4, "i_H": 5.0, "i_M": 12.0,
    "U_max": 12.0,
}  # fmt: skip
LARGEST_HARVESTER = {
    "m": 40_000.0, "I_z": 250_000.0, "a": 1.6, "b": 2.8, "C_F": 1.6e6, "C_R": 6e5,
    "t": 0.12, "i_S": 25.0, "i_ST": 1500.0, "J_S": 0.15, "d_S": 0.1, "R": 0.02,
    "L": 60e-6, "K_M": 0.08, "K_B": 0.08, "J_H": 1e-3, "K_F": 5e-4, "i_H": 12.0,
    "i_M": 1500.0, "U_max": 48.0,
}  # fmt: skip
SERVO_UNIT = {"R": 2.0, "L": 8e-3, "K_M": 0.9, "K_B": 0.9, "J_H": 2e-3, "i_H": 3.0,
              "U_max": 400.0}  # fmt: skip


@pytest.mark.parametrize("machine", [SMALL_TRACTOR, LARGEST_HARVESTER, SERVO_UNIT])
def test_real_machines_are_admissible_and_give_finite_designs(machine: dict[str, float]) -> None:
    p = REF.replace(**machine)
    for method in ("emulation", "optimal-damping", "lqr"):
        res = design(method, p, [1.0, 10.0, 30.0])
        assert _finite(res.K, res.poles)


def test_smallest_inductance_keeps_the_motor_pole() -> None:
    # L = 1e-6 H, R = 100 ohm: the electrical pole at -R/L = -1e8 1/s, eight decades
    # above the mechanical ones. Singular perturbation moves the slow poles by a relative
    # O(|s| L/R) <= 4e3 * 1e-8 = 4e-5 (fastest slow pole 4e3 1/s at 0.01 m/s); 1e-4
    # leaves room. L = 1e-300 H (refused now) put sbw-full's mechanical pole at -0.457
    # 1/s instead of -20.4.
    p = REF.replace(L=1e-6, R=100.0)
    for v in (0.01, 10.0, 100.0):
        slow = linearize("sbw", v, p).poles()
        full = linearize("sbw-full", v, p).poles()
        fast = full[np.argmin(full.real)]
        assert fast.real == pytest.approx(-1e8, rel=1e-3)  # -R/L up to the O(L/R) coupling
        rest = np.delete(full, np.argmin(full.real))
        scale = max(float(np.abs(slow).max()), 1.0)
        for s in slow:
            assert np.min(np.abs(rest - s)) <= 1e-4 * max(abs(s), 1e-3 * scale), (v, s, rest)
