"""Speed-grid limits (issue 10 item 5): a grid too large for the memory budget is refused
up front, by the command line and the Python API alike, and a grid at the documented
limit stays below the budget.

Before these limits, ``rwsteer study --speeds 1:40:0.0001`` (390 001 speeds) passed 1 GB
of memory without a word, ``rwsteer design`` and ``linearize`` on that grid passed 1.3 and
0.6 GB, ``export-c`` wrote a 49 MB ``.c`` file and ``--speeds 1:40:1e-320`` ended in an
``OverflowError`` traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import rwsteer.design
import rwsteer.models
import rwsteer.studies
from rwsteer import _validate
from rwsteer._validate import (
    C_TABLE_BYTES_PER_POINT,
    EXPORT_GRID,
    MEMORY_BUDGET,
    SPEED_GRID,
    STUDY_GRID,
    GridLimit,
    coarser_step,
    grid_points,
)
from rwsteer.cli import main, parse_speeds, speeds_from_args
from rwsteer.design import Method, design, export_c
from rwsteer.errors import ParameterError
from rwsteer.models import Parameters
from rwsteer.studies import speed_sweep

ROOT = Path(__file__).resolve().parent.parent
HUGE = "1:40:0.0001"  # the grid of the issue: 390 001 speeds
HUGE_POINTS = 390_001
LIMITS = {"study": STUDY_GRID, "speed": SPEED_GRID, "export": EXPORT_GRID}

# Runs a command in a fresh interpreter and reports that interpreter's own peak
# resident memory on stderr's last line; the command's standard output goes to
# /dev/null so that a long table does not reach the test. The peak is VmHWM of
# /proc/self/status (kB), the high-water mark of this program's address space alone:
# ru_maxrss would also count the test process, whose memory a child started with vfork
# (as subprocess does) carries into its maximum at exec.
MEASURE = """
import os, re, sys
from rwsteer.cli import main
sys.stdout = open(os.devnull, "w")
status = main(sys.argv[1:])
with open("/proc/self/status") as fh:
    peak = re.search(r"VmHWM:\\s*(\\d+) kB", fh.read()).group(1)
sys.stderr.write("\\nPEAK_KIB " + peak + "\\n")
sys.exit(status)
"""


def run_measured(*argv: str) -> tuple[int, float, str]:
    """Exit status, peak resident memory [bytes] and stderr of ``rwsteer ARGV``."""
    proc = subprocess.run(
        [sys.executable, "-c", MEASURE, *argv],
        check=False,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
    )
    match = re.search(r"PEAK_KIB (\d+)\s*$", proc.stderr)
    assert match, proc.stderr
    return proc.returncode, 1024.0 * int(match.group(1)), proc.stderr[: match.start()]


linux_only = pytest.mark.skipif(
    sys.platform != "linux", reason="the peak is read from Linux's /proc/self/status"
)


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rwsteer: error: "), err
    return lines[0]


def refusal_words(limit: GridLimit, n: int) -> list[str]:
    """What every refusal must say: the count, the limit and the estimated memory."""
    return [
        f"{n} points",
        f"at most {limit.max_points}",
        f"estimated peak memory {_validate._size_text(limit.estimate(n))}",
        f"budget {_validate._size_text(MEMORY_BUDGET)}",
    ]


# ------------------------------------------------------------------ the limits
@pytest.mark.parametrize("name", sorted(LIMITS))
def test_every_limit_keeps_its_model_well_below_the_budget(name: str) -> None:
    limit = LIMITS[name]
    # the documented 5/8 leaves room for an allocator or BLAS that keeps more memory
    assert limit.estimate(limit.max_points) <= 0.625 * MEMORY_BUDGET
    assert limit.bytes_per_point > 0 and limit.base_bytes > 0


@pytest.mark.parametrize("name", sorted(LIMITS))
def test_grid_points_accepts_up_to_the_limit(name: str) -> None:
    limit = LIMITS[name]
    for n in (1, 2, limit.max_points - 1, limit.max_points):
        assert grid_points("speeds", n, limit) == n


@pytest.mark.parametrize("name", sorted(LIMITS))
@pytest.mark.parametrize("n", [1, 10, HUGE_POINTS])
def test_grid_points_refuses_above_the_limit_naming_count_limit_memory(name: str, n: int) -> None:
    limit = LIMITS[name]
    count = limit.max_points + n
    with pytest.raises(ParameterError) as info:
        grid_points("speeds", count, limit, span=(1.0, 40.0))
    msg = str(info.value)
    assert msg.startswith("speeds: ")
    for words in refusal_words(limit, count):
        assert words in msg, msg
    assert "coarser grid" in msg and "\n" not in msg


def test_grid_points_states_the_size_of_the_c_file() -> None:
    with pytest.raises(ParameterError) as info:
        grid_points("speeds", HUGE_POINTS, EXPORT_GRID, table_file="hw.c")
    # 390 001 points at 190 bytes: 74.1 MB, shown to two digits
    assert "would make hw.c about 74 MB" in str(info.value)


def test_an_infinite_count_is_refused_without_an_estimate() -> None:
    with pytest.raises(ParameterError, match=r"infinitely many points.*unbounded memory"):
        grid_points("speeds", math.inf, SPEED_GRID)


@given(
    # speeds stay in their admissible range [0.01, 100] m/s (INPUT_RANGES["speed"])
    start=st.floats(0.01, 50.0),
    span=st.floats(1e-3, 50.0),
    max_points=st.integers(2, 100_000),
)
def test_the_suggested_step_is_the_smallest_round_one_that_fits(
    start: float, span: float, max_points: int
) -> None:
    stop = start + span
    step = coarser_step(start, stop, max_points)
    mantissa, exponent = f"{step:e}".split("e")
    assert float(mantissa) in (1.0, 2.0, 2.5, 5.0)
    grid = parse_speeds(f"{start!r}:{stop!r}:{step!r}", limit=GridLimit("x", max_points, 1, 1))
    assert grid.size <= max_points
    # the next smaller round step (if not below the even spacing) gives too many points
    smaller = [float(f"{m}e{int(exponent) + d}") for d in (0, -1) for m in (1, 2, 2.5, 5)]
    for s in (s for s in smaller if s < step):
        too_many = math.floor((stop - start) / s + 1e-9) + 1 > max_points
        assert s < (stop - start) / (max_points - 1) or too_many


# ------------------------------------------------------------------ command line
CLI_CASES = [
    (["study", "--speeds", HUGE], STUDY_GRID, "rwsteer.studies.speed_sweep"),
    (["design", "--method", "lqr", "--speeds", HUGE], SPEED_GRID, "rwsteer.design.design"),
    (
        ["linearize", "--system", "sbw", "--speeds", HUGE],
        SPEED_GRID,
        "rwsteer.models.linearize_sweep",
    ),
    (["certify", "--speeds", HUGE, "--damping", "2"], SPEED_GRID, "rwsteer.design.certify_robust"),
    (
        ["export-c", "--method", "lqr", "--speeds", HUGE],
        EXPORT_GRID,
        "rwsteer.design.export_c",
    ),
]


@pytest.mark.parametrize(("argv", "limit", "worker"), CLI_CASES, ids=lambda x: str(x)[:20])
def test_cli_refuses_a_huge_grid_before_any_work(
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    argv: list[str],
    limit: GridLimit,
    worker: str,
) -> None:
    module, name = worker.rsplit(".", 1)

    def must_not_run(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"{worker} was called for a refused grid")

    monkeypatch.setattr(sys.modules[module], name, must_not_run)
    out = tmp_path / "out"
    extra = ["--out", str(out)] if argv[0] in ("study", "export-c") else []
    code = main([*argv, *extra])
    _, err = capsys.readouterr()
    assert code == 2
    line = one_error_line(err)
    assert f"--speeds '{HUGE}': " in line
    for words in refusal_words(limit, HUGE_POINTS):
        assert words in line, line
    step = coarser_step(1.0, 40.0, limit.max_points)
    assert f"a step of at least {step:g} m/s" in line
    assert not out.exists()


def test_export_cli_refusal_states_the_c_file_of_the_prefix(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    argv = ["export-c", "--method", "optimal-damping", "--speeds", HUGE, "--prefix", "hw"]
    code = main([*argv, "--out", str(tmp_path / "ecu")])
    line = one_error_line(capsys.readouterr()[1])
    assert code == 2
    assert "the gain table would make hw.c about 74 MB" in line
    assert "a step of at least 0.02 m/s (1951 points)" in line
    assert not (tmp_path / "ecu").exists()


@linux_only
def test_study_refusal_is_immediate_and_small(tmp_path: Path) -> None:
    """The installed command refuses the issue's grid without allocating it: the old
    code passed 1 GB on this command within 20 s."""
    out = tmp_path / "x"
    code, peak, err = run_measured("study", "--speeds", HUGE, "--out", str(out), "--force")
    assert code == 2
    assert "390001 points" in one_error_line(err)
    # an interpreter with numpy, CasADi and rwsteer imported needs about 60 MB
    assert peak < 150e6
    assert not out.exists()


@pytest.mark.parametrize("step", ["1e-320", "5e-324"])
def test_a_vanishing_step_is_refused_not_a_traceback(
    capsys: pytest.CaptureFixture[str], step: str
) -> None:
    # (40 - 1) / 1e-320 overflows to inf: math.floor(inf) raised OverflowError before
    code = main(["design", "--method", "lqr", "--speeds", f"1:40:{step}"])
    assert code == 2
    assert "infinitely many points" in one_error_line(capsys.readouterr()[1])


def test_speed_and_speeds_together_count_against_the_limit() -> None:
    at_limit = f"1:{1 + 0.002 * (SPEED_GRID.max_points - 1)!r}:0.002"
    args = argparse.Namespace(speed=[], speeds=at_limit)
    assert speeds_from_args(args).size == SPEED_GRID.max_points
    args = argparse.Namespace(speed=[3.0], speeds=at_limit)
    with pytest.raises(ParameterError, match=f"{SPEED_GRID.max_points + 1} points"):
        speeds_from_args(args)


def test_each_command_uses_its_own_limit() -> None:
    # 2 001 points: a study or design grid, but too many for an exported table
    spec = "1:41:0.02"
    assert parse_speeds(spec, limit=STUDY_GRID).size == 2001
    assert parse_speeds(spec).size == 2001
    with pytest.raises(ParameterError, match="2001 points; allowed: at most 2000"):
        parse_speeds(spec, limit=EXPORT_GRID)


# ------------------------------------------------------------------ Python API
def test_speed_sweep_refuses_above_the_study_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    n = STUDY_GRID.max_points + 1
    monkeypatch.setattr(rwsteer.studies.sweep, "linearize_sweep", None)  # no work at all
    with pytest.raises(ParameterError) as info:
        speed_sweep(speeds=np.linspace(1.0, 40.0, n))
    assert str(info.value).startswith("speeds: ")
    for words in refusal_words(STUDY_GRID, n):
        assert words in str(info.value)


def test_design_refuses_above_the_limit_and_accepts_it() -> None:
    P = Parameters.reference()
    n = SPEED_GRID.max_points
    with pytest.raises(ParameterError) as info:
        design("emulation", P, np.linspace(1.0, 40.0, n + 1))
    for words in refusal_words(SPEED_GRID, n + 1):
        assert words in str(info.value)
    res = design("emulation", P, np.linspace(1.0, 40.0, n))  # closed form: fast
    assert res.K.shape == (n, 4)


@pytest.mark.parametrize("method", ["lqr", "emulation"])
def test_export_c_refuses_above_the_limit_writing_nothing(method: Method, tmp_path: Path) -> None:
    out = tmp_path / "ecu"
    n = EXPORT_GRID.max_points + 1
    with pytest.raises(ParameterError) as info:
        export_c(method, Parameters.reference(), out, speeds=np.linspace(1.0, 40.0, n))
    msg = str(info.value)
    for words in refusal_words(EXPORT_GRID, n):
        assert words in msg
    # the emulation law writes no table: its refusal does not speak of a .c size
    assert ("would make rwsteer.c" in msg) == (method != "emulation")
    assert not out.exists()


@pytest.mark.parametrize("method", ["lqr", "feel-lqr"])
def test_c_file_grows_by_at_most_the_documented_bytes_per_point(
    method: Method, tmp_path: Path
) -> None:
    """The ``.c`` size in the refusal is an upper bound: at the limit the table grows the
    file by no more than :data:`C_TABLE_BYTES_PER_POINT` per point."""
    P = Parameters.reference()
    sizes = []
    for n in (2, EXPORT_GRID.max_points):
        out = tmp_path / f"{method}-{n}"
        export_c(method, P, out, speeds=np.linspace(1.0, 30.0, n))
        sizes.append((out / "rwsteer.c").stat().st_size)
    per_point = (sizes[1] - sizes[0]) / (EXPORT_GRID.max_points - 2)
    # at most the documented figure, and not so far below it that the message misleads
    assert 0.6 * C_TABLE_BYTES_PER_POINT <= per_point <= C_TABLE_BYTES_PER_POINT


# ------------------------------------------------------------------ memory
def _extrapolate(points: list[tuple[int, float]], n: int) -> float:
    (n1, p1), (n2, p2) = points
    return p1 + (p2 - p1) / (n2 - n1) * (n - n1)


@linux_only
@pytest.mark.slow
def test_study_memory_model_holds_and_stays_under_the_budget_at_the_limit(
    tmp_path: Path,
) -> None:
    """Peak memory of ``rwsteer study`` (all designs, every figure format: the most
    demanding output) on two grids, in fresh interpreters; a run at the limit takes
    several minutes.

    Each peak must lie below the documented model, and the straight line through the
    two must reach the limit below the budget. Measured with six designs: 221 MB at
    1 201 speeds and 246 MB at 2 401, a slope of 20.5 kB per speed because a fixed
    allocation of the figures steps up between them; between larger grids the peak
    grows by 13 kB per speed (269 MB at 4 001, 311 MB at 7 801, 479 MB at 20 000). With
    seven designs: 261 and 280 MB. The line therefore overestimates the peak at the
    limit: that overestimate is the margin, and requiring the line below 800 MB leaves
    the real peak well below the budget. (A line through smaller grids, 201 and 1 201
    speeds, would underestimate: 8.6 kB per speed.)
    """
    points = []
    for n in (1201, 2401):
        spec = f"1:{1 + 0.01 * (n - 1)!r}:0.01"
        out = tmp_path / f"study-{n}"
        code, peak, err = run_measured(
            "study", "--speeds", spec, "--formats", "png,svg,pdf", "--out", str(out)
        )
        assert code == 0, err
        assert peak <= STUDY_GRID.estimate(n), (n, peak)
        points.append((n, peak))
    assert _extrapolate(points, STUDY_GRID.max_points) <= MEMORY_BUDGET, points


@linux_only
@pytest.mark.slow
def test_design_memory_model_holds_and_stays_under_the_budget_at_the_limit() -> None:
    """As above for the most demanding per-speed command, ``rwsteer design --method
    feel-lqr --full --json``: 76 MB at 1 001 speeds and 126 MB at 4 001 put the line at
    392 MB at the limit, 6 % above the 370 MB measured there. That line overestimates
    little, so it must stay below 75 % of the budget (600 MB): the margin of 200 MB is
    for a machine whose allocator or BLAS keeps more per speed."""
    points = []
    for n in (1001, 4001):
        spec = f"1:{1 + 0.005 * (n - 1)!r}:0.005"
        code, peak, err = run_measured(
            "design", "--method", "feel-lqr", "--full", "--json", "--speeds", spec
        )
        assert code == 0, err
        assert peak <= SPEED_GRID.estimate(n), (n, peak)
        points.append((n, peak))
    assert _extrapolate(points, SPEED_GRID.max_points) <= 0.75 * MEMORY_BUDGET, points


@linux_only
def test_export_at_the_limit_stays_under_its_estimate(tmp_path: Path) -> None:
    spec = f"1:{1 + 0.02 * (EXPORT_GRID.max_points - 1)!r}:0.02"
    out = tmp_path / "ecu"
    code, peak, err = run_measured(
        "export-c", "--method", "optimal-damping", "--speeds", spec, "--out", str(out)
    )
    assert code == 0, err
    assert peak <= EXPORT_GRID.estimate(EXPORT_GRID.max_points)


# ------------------------------------------------------------------ docs
@pytest.mark.parametrize(
    ("page", "limit"),
    [("study.md", STUDY_GRID), ("designs.md", SPEED_GRID), ("export-c.md", EXPORT_GRID)],
)
def test_the_docs_state_each_limit(page: str, limit: GridLimit) -> None:
    text = (ROOT / "docs" / page).read_text(encoding="utf-8")
    assert f"{limit.max_points:,}".replace(",", " ") in text
