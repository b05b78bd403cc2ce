"""``export_c`` / ``rwsteer export-c``: the exported C compiled, loaded and compared.

Every method is exported in ``double`` and ``float``, compiled once per session with
``gcc -std=c99 -Wall -Wextra -pedantic -Werror -O2 -shared -fPIC`` and loaded with
:mod:`ctypes`. Expected values come from the Python design API (``lqr_design``,
``feel_lqr_design``, ``damping_schedule``) interpolated here with :func:`numpy.interp`,
and for the emulation law from the closed form of ``docs/designs.md`` (written out
below by hand), never from the exporter.

Tolerance bookkeeping. The C code and the references compute the same quantities in a
different order. A table gain ``K_lo + t (K_hi − K_lo)`` rounds to a few ulps of
``|K_lo| + |K_hi|``; the emulation entry on ``φ̇`` is a difference of two terms, so
each entry is compared relative to the sum of the magnitudes of the terms it is made
of (``mag``), and the voltage ``−K x`` relative to ``Σ mag_j |x_j|``. The relative
tolerance is ``1e-12`` for ``double`` (about 1000 ulps: far above the accumulated
rounding, far below any modelling difference) and ``1e-5`` for ``float`` (about 100
ulps of ``float``; the tables themselves are rounded to ``float``, 6e-8 relative).
For ``float`` the inputs are rounded to ``float`` before the reference is computed.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import shlex
import shutil
import subprocess
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rwsteer import cli
from rwsteer._io import OutputExistsError
from rwsteer.cli import export as cli_export
from rwsteer.design import (
    DEFAULT_REGION,
    back_emf_damping,
    check_method,
    damping_schedule,
    emulation_gain_function,
    feel_lqr_design,
    feel_optimal_design,
    lqr_design,
)
from rwsteer.design._c_templates import c_literal
from rwsteer.design.export_c import (
    C99_KEYWORDS,
    DEFAULT_EXPORT_SPEEDS,
    EXPORT_REALS,
    STATUS_FLAGS,
    CReal,
    UnstableExportWarning,
    check_prefix,
    export_c,
)
from rwsteer.models import ParameterError, Parameters

from .strategies import physical_parameters

FloatArray = NDArray[np.float64]

GCC = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(
    GCC is None, reason="gcc is not installed: the exported C cannot be compiled"
)

REF = Parameters.reference()
METHODS = ("emulation", "optimal-damping", "feel-optimal", "lqr", "feel-lqr")
REALS = ("double", "float")
SPEEDS: FloatArray = 2.0 + 1.5 * np.arange(17, dtype=float)  # 2 .. 26 m/s, exact in float
FEEL_DAMPING = 0.8  # N m s/rad; emulation uses the default (back-EMF) damping
RTOL = {"double": 1e-12, "float": 1e-5}  # see the module docstring
STRICT = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror"]
EXTRA_WARNINGS = [
    "-Wconversion",
    "-Wdouble-promotion",
    "-Wshadow",
    "-Wstrict-prototypes",
    "-Wmissing-prototypes",
    "-Wcast-qual",
    "-Wfloat-equal",
    "-Wundef",
    "-Wredundant-decls",
]
CLAMPED = STATUS_FLAGS["SPEED_CLAMPED"]
SATURATED = STATUS_FLAGS["SATURATED"]
NONFINITE = STATUS_FLAGS["NONFINITE"]
BAD_ARG = STATUS_FLAGS["BAD_ARG"]
MIRROR = {"iso": -1.0, "paper": 1.0}  # s_R, the rear-steering sign


# ----------------------------------------------------------------- helpers
def gcc(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """Run gcc; fail the test with its output on any diagnostic or non-zero exit."""
    assert GCC is not None
    proc = subprocess.run(
        [GCC, *args], cwd=cwd, capture_output=True, text=True, check=False, timeout=120
    )
    assert proc.returncode == 0 and proc.stderr == "", (
        f"gcc {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}"
    )
    return proc


def sources(folder: Path) -> list[str]:
    """Every exported ``.c`` of a folder (each is its own translation unit)."""
    return sorted(p.name for p in folder.glob("*.c") if p.name != "driver.c")


def closed_form_gain(
    p: Parameters,
    v: float,
    d: float,
    c_hat: float,
    convention: str = "iso",
    back_emf_compensation: bool = True,
) -> tuple[FloatArray, FloatArray]:
    """Emulation gain and the magnitudes of its terms (docs/designs.md, by hand).

    ``K = [s_R g, s_R g a/v, R d/(K_M i_H²) − K_B, g/(i_H i_S)]`` with
    ``g = R t Ĉ_F / (K_M i_H i_M)``; the ``−K_B`` only with back-EMF compensation.
    """
    s_R = MIRROR[convention]
    g = p.R * p.t * c_hat / (p.K_M * p.i_H * p.i_M)
    damp = p.R * d / (p.K_M * p.i_H**2)
    kb = p.K_B if back_emf_compensation else 0.0
    K = np.array([s_R * g, s_R * g * p.a / v, damp - kb, g / (p.i_H * p.i_S)])
    mag = np.array([g, g * p.a / v, damp + kb, g / (p.i_H * p.i_S)])
    return K, mag


def interpolated(speed: float, grid: FloatArray, K: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Linear interpolation clamped to the grid, and ``|K_lo| + |K_hi|``."""
    s = min(max(speed, float(grid[0])), float(grid[-1]))
    k = int(np.clip(np.searchsorted(grid, s, side="right") - 1, 0, grid.size - 2))
    value = np.array([np.interp(s, grid, K[:, j]) for j in range(4)])
    return value, np.abs(K[k]) + np.abs(K[k + 1])


@dataclass
class Built:
    """One exported and compiled variant."""

    method: str
    real: str
    folder: Path
    lib: ctypes.CDLL
    prefix: str = "rwsteer"

    @property
    def ct(self) -> type[ctypes.c_double] | type[ctypes.c_float]:
        return ctypes.c_double if self.real == "double" else ctypes.c_float

    def rnd(self, x: float) -> float:
        """``x`` as the C type holds it."""
        return float(np.float32(x)) if self.real == "float" else float(x)

    def _fn(self, name: str, n_scalars: int, vector_in: bool) -> Any:
        fn = getattr(self.lib, f"{self.prefix}_{name}")
        ptr = ctypes.POINTER(self.ct)
        fn.argtypes = (
            [self.ct] * n_scalars
            + ([ptr] if vector_in else [])
            + ([self.ct, ptr] if name.endswith("voltage") else [ptr])
        )
        fn.restype = ctypes.c_int
        return fn

    def gains(self, speed: float, *, null: bool = False) -> tuple[int, FloatArray]:
        K = (self.ct * 4)()
        status = self._fn("gains", 1, False)(speed, None if null else K)
        return int(status), np.array(list(K), dtype=float)

    def emulation_gains(self, speed: float, c_hat: float, d: float) -> tuple[int, FloatArray]:
        K = (self.ct * 4)()
        status = self._fn("emulation_gains", 3, False)(speed, c_hat, d, K)
        return int(status), np.array(list(K), dtype=float)

    def voltage(
        self,
        speed: float,
        x: Sequence[float] | None,
        u_max: float,
        *,
        null_u: bool = False,
    ) -> tuple[int, float]:
        u = self.ct(12345.0)  # sentinel: the function must overwrite it
        xs = None if x is None else (self.ct * 4)(*x)
        fn = self._fn("voltage", 1, True)
        status = fn(speed, xs, u_max, None if null_u else ctypes.byref(u))
        return int(status), float(u.value)

    def emulation_voltage(
        self, speed: float, c_hat: float, d: float, x: Sequence[float], u_max: float
    ) -> tuple[int, float]:
        u = self.ct(12345.0)
        fn = self._fn("emulation_voltage", 3, True)
        status = fn(speed, c_hat, d, (self.ct * 4)(*x), u_max, ctypes.byref(u))
        return int(status), float(u.value)


@pytest.fixture(scope="session")
def references() -> dict[str, FloatArray]:
    """Grid gains of the numeric designs from the Python design API."""
    return {
        "lqr": lqr_design(REF, SPEEDS)[0],
        "feel-lqr": feel_lqr_design(REF, SPEEDS, damping=FEEL_DAMPING)[0],
        "optimal-damping": damping_schedule(REF, SPEEDS, DEFAULT_REGION).K,
        "feel-optimal": feel_optimal_design(REF, SPEEDS).K,
    }


def _export(method: str, real: str, folder: Path) -> list[Path]:
    damping = FEEL_DAMPING if method == "feel-lqr" else None
    return export_c(
        check_method(method), REF, folder, speeds=SPEEDS, damping=damping, real=_real(real)
    )


def _real(real: str) -> CReal:
    for r in EXPORT_REALS:
        if r == real:
            return r
    raise ValueError(real)


@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[tuple[str, str], Built]]:
    """Every method in both types, exported and compiled once per session."""
    if GCC is None:
        pytest.skip("gcc is not installed: the exported C cannot be compiled")
    root = tmp_path_factory.mktemp("export-c")
    out: dict[tuple[str, str], Built] = {}
    for method in METHODS:
        for real in REALS:
            folder = root / f"{method}-{real}"
            _export(method, real, folder)
            so = folder / "librwsteer.so"
            gcc(*STRICT, "-O2", "-shared", "-fPIC", *sources(folder), "-o", so.name, cwd=folder)
            for c in sources(folder):  # each .c compiles on its own (issue 10 item 7)
                gcc(*STRICT, "-O2", "-c", c, "-o", c.replace(".c", ".o"), cwd=folder)
            out[(method, real)] = Built(method, real, folder, ctypes.CDLL(str(so)))
    yield out


VARIANTS = [(m, r) for m in METHODS for r in REALS]


def reference_gain(
    b: Built, references: dict[str, FloatArray], speed: float
) -> tuple[FloatArray, FloatArray]:
    if b.method == "emulation":
        v = min(max(speed, float(SPEEDS[0])), float(SPEEDS[-1]))
        return closed_form_gain(REF, v, back_emf_damping(REF), REF.C_F)
    return interpolated(speed, SPEEDS, references[b.method])


# ----------------------------------------------------------------- values
@needs_gcc
@pytest.mark.parametrize(("method", "real"), VARIANTS)
def test_gains_and_voltage_match_python(
    built: dict[tuple[str, str], Built],
    references: dict[str, FloatArray],
    method: str,
    real: str,
) -> None:
    b = built[(method, real)]
    rtol = RTOL[real]
    rng = np.random.default_rng(20110 + METHODS.index(method))
    mids = 0.5 * (SPEEDS[:-1] + SPEEDS[1:])
    speeds = np.concatenate([SPEEDS, mids, rng.uniform(-5.0, 35.0, 300), [0.0, -1.0, 1e-3, 1e3]])
    scale = np.array([0.1, 0.5, 20.0, 10.0])  # rad, rad/s, rad/s, rad: about the maxima
    for speed in speeds:
        s = b.rnd(float(speed))
        status, K = b.gains(s)
        K_ref, mag = reference_gain(b, references, s)
        assert np.all(np.abs(K - K_ref) <= rtol * mag), (s, K, K_ref)
        outside = s < SPEEDS[0] or s > SPEEDS[-1]
        assert status == (CLAMPED if outside else 0), (s, status)
        x = [b.rnd(z) for z in rng.uniform(-1.0, 1.0, 4) * scale]
        for u_max in (1e6, 2.0):
            ustatus, u = b.voltage(s, x, b.rnd(u_max))
            raw = -float(K_ref @ np.array(x))
            tol = rtol * float(mag @ np.abs(x))
            assert abs(u - float(np.clip(raw, -u_max, u_max))) <= tol, (s, x, u, raw)
            if abs(abs(raw) - u_max) > tol:  # the saturation flag is decidable
                sat = SATURATED if abs(raw) > u_max else 0
                assert ustatus == (CLAMPED if outside else 0) | sat, (s, x, ustatus)


@needs_gcc
@pytest.mark.parametrize("real", REALS)
def test_emulation_with_estimated_stiffness_and_damping(
    built: dict[tuple[str, str], Built], real: str
) -> None:
    b = built[("emulation", real)]
    rtol = RTOL[real]
    rng = np.random.default_rng(7)
    for _ in range(300):
        s = b.rnd(rng.uniform(-5.0, 35.0))
        c = b.rnd(rng.uniform(0.3, 2.0) * REF.C_F)
        d = b.rnd(rng.uniform(0.0, 15.0))
        status, K = b.emulation_gains(s, c, d)
        v = min(max(s, float(SPEEDS[0])), float(SPEEDS[-1]))
        K_ref, mag = closed_form_gain(REF, v, d, c)
        assert np.all(np.abs(K - K_ref) <= rtol * mag), (s, c, d, K, K_ref)
        assert status == (CLAMPED if s != v else 0)
        x = [b.rnd(z) for z in rng.uniform(-1.0, 1.0, 4) * [0.1, 0.5, 20.0, 10.0]]
        ustatus, u = b.emulation_voltage(s, c, d, x, 1e6)
        raw = -float(K_ref @ np.array(x))
        assert abs(u - raw) <= rtol * float(mag @ np.abs(x))
        assert ustatus == status
    # invalid stiffness or damping: zeros and BAD_ARG; non-finite: NONFINITE
    for c, d, expected in [
        (0.0, 1.0, BAD_ARG),
        (-1e5, 1.0, BAD_ARG),
        (REF.C_F, -0.1, BAD_ARG),
        (math.nan, 1.0, NONFINITE),
        (REF.C_F, math.inf, NONFINITE),
    ]:
        status, K = b.emulation_gains(10.0, c, d)
        assert status == expected and np.all(K == 0.0)
        ustatus, u = b.emulation_voltage(10.0, c, d, [0.01, 0.1, 1.0, 1.0], 12.0)
        assert ustatus == expected and u == 0.0


@needs_gcc
def test_generated_casadi_code_equals_the_python_gain_function(
    built: dict[tuple[str, str], Built],
) -> None:
    """The CasADi-generated file, compiled alone and loaded with ``ca.external``."""
    folder = built[("emulation", "double")].folder
    so = folder / "libcasadi_gain.so"
    proc = subprocess.run(
        [str(GCC), "-std=c99", "-O2", "-shared", "-fPIC", "rwsteer_casadi.c", "-o", so.name],
        cwd=folder,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    ext = ca.external("rwsteer_casadi_gain", str(so))
    py = emulation_gain_function("iso", back_emf_compensation=True)
    rng = np.random.default_rng(3)
    p0 = np.asarray(REF.as_vector())
    for _ in range(50):
        args = (
            rng.uniform(0.5, 60.0),
            rng.uniform(5e4, 8e5),
            rng.uniform(0.0, 20.0),
            p0 * rng.uniform(0.5, 2.0, p0.size),
        )
        K_c = np.asarray(ext(*args)).ravel()
        K_py = np.asarray(py(*args)).ravel()
        # same expression graph evaluated by CasADi's VM and by the compiled code
        assert np.allclose(K_c, K_py, rtol=1e-12, atol=0.0)


@pytest.fixture(scope="session")
def casadi_external(tmp_path_factory: pytest.TempPathFactory) -> dict[str, ca.Function]:
    """The generated gain for both conventions and compensations, as ``ca.external``."""
    if GCC is None:
        pytest.skip("gcc is not installed: the exported C cannot be compiled")
    root = tmp_path_factory.mktemp("casadi-external")
    out: dict[str, ca.Function] = {}
    for convention in ("iso", "paper"):
        for bec in (True, False):
            key = f"{convention}-{bec}"
            folder = root / key
            export_c(
                "emulation",
                REF,
                folder,
                speeds=[1.0, 2.0],
                convention=convention,
                back_emf_compensation=bec,
            )
            gcc("-O2", "-shared", "-fPIC", "rwsteer_casadi.c", "-o", "lib.so", cwd=folder)
            out[key] = ca.external("rwsteer_casadi_gain", str(folder / "lib.so"))
    return out


@needs_gcc
@settings(max_examples=50, deadline=None)
@given(
    p=physical_parameters(),
    v=st.floats(0.5, 60.0),
    c_ratio=st.floats(0.3, 2.0),
    # no subnormal dampings: they carry no relative precision, so a relative
    # tolerance on the phi_dot gain would be meaningless there
    d=st.one_of(st.just(0.0), st.floats(1e-9, 20.0)),
    convention=st.sampled_from(["iso", "paper"]),
    bec=st.booleans(),
)
def test_generated_gain_matches_the_closed_form_for_random_machines(
    casadi_external: dict[str, ca.Function],
    p: Parameters,
    v: float,
    c_ratio: float,
    d: float,
    convention: str,
    bec: bool,
) -> None:
    c = c_ratio * p.C_F
    K = np.asarray(casadi_external[f"{convention}-{bec}"](v, c, d, p.as_vector())).ravel()
    K_ref, mag = closed_form_gain(p, v, d, c, convention, bec)
    assert np.all(np.abs(K - K_ref) <= 1e-12 * mag)


@needs_gcc
@settings(max_examples=6, deadline=None)
@given(p=physical_parameters())
def test_lqr_table_for_random_machines(
    tmp_path_factory: pytest.TempPathFactory, p: Parameters
) -> None:
    """Export, compile and evaluate an LQR table for a random machine (a few examples:
    each one compiles)."""
    folder = tmp_path_factory.mktemp("lqr-random")
    grid = np.array([3.0, 7.0, 12.0, 20.0])
    export_c("lqr", p, folder, speeds=grid)
    gcc(*STRICT, "-O2", "-shared", "-fPIC", *sources(folder), "-o", "lib.so", cwd=folder)
    b = Built("lqr", "double", folder, ctypes.CDLL(str(folder / "lib.so")))
    K_grid = lqr_design(p, grid)[0]
    for s in (1.0, 3.0, 5.5, 12.0, 19.0, 30.0):
        _, K = b.gains(s)
        K_ref, mag = interpolated(s, grid, K_grid)
        assert np.all(np.abs(K - K_ref) <= 1e-12 * mag)


# ----------------------------------------------------------------- status bits
@needs_gcc
@pytest.mark.parametrize(("method", "real"), VARIANTS)
def test_status_bits_and_non_finite_inputs(
    built: dict[tuple[str, str], Built], method: str, real: str
) -> None:
    b = built[(method, real)]
    x_ok = [0.01, 0.05, 1.0, 0.5]
    _, K_lo = b.gains(float(SPEEDS[0]))
    _, K_hi = b.gains(float(SPEEDS[-1]))
    # clamping: below the range (speed <= 0 included) and above it
    for s, K_end in [(0.0, K_lo), (-3.0, K_lo), (1.0, K_lo), (26.5, K_hi), (1e9, K_hi)]:
        status, K = b.gains(s)
        assert status == CLAMPED and np.array_equal(K, K_end), s
    # the ends themselves are in range
    assert b.gains(float(SPEEDS[0]))[0] == 0 and b.gains(float(SPEEDS[-1]))[0] == 0
    # saturation at +-u_max with the sign of -K x
    for sign in (1.0, -1.0):
        x = [sign * z for z in (0.0, 0.0, 0.0, 100.0)]
        raw = -float(b.gains(10.0)[1] @ np.array(x))
        status, u = b.voltage(10.0, x, 1.5)
        assert status == SATURATED and u == math.copysign(1.5, raw)
    status, u = b.voltage(40.0, [0.0, 0.0, 0.0, 100.0], 1.5)
    assert status == CLAMPED | SATURATED and abs(u) == 1.5
    # non-finite speed: K = 0, u = 0
    for s in (math.nan, math.inf, -math.inf):
        status, K = b.gains(s)
        assert status == NONFINITE and np.all(K == 0.0)
        status, u = b.voltage(s, x_ok, 12.0)
        assert status == NONFINITE and u == 0.0
    # non-finite state component or u_max
    for j in range(4):
        for bad in (math.nan, math.inf, -math.inf):
            x = list(x_ok)
            x[j] = bad
            status, u = b.voltage(10.0, x, 12.0)
            assert status == NONFINITE and u == 0.0, (j, bad)
    for u_max in (math.nan, math.inf):
        assert b.voltage(10.0, x_ok, u_max) == (NONFINITE, 0.0)
    # invalid arguments
    for u_max in (0.0, -1.0):
        assert b.voltage(10.0, x_ok, u_max) == (BAD_ARG, 0.0)
    assert b.voltage(10.0, None, 12.0) == (BAD_ARG, 0.0)
    assert b.voltage(10.0, x_ok, 12.0, null_u=True)[0] == BAD_ARG
    assert b.gains(10.0, null=True)[0] == BAD_ARG
    # huge finite states: a term of -K x overflows. Terms of one sign saturate, +inf and
    # -inf terms together are undefined (NONFINITE). That needs two entries |K_j| > 1
    # (each term must overflow on its own): at 2 m/s every design has them.
    huge = float(np.finfo(np.float32 if real == "float" else np.float64).max)

    def volt(x: list[float]) -> tuple[int, float]:
        return b.voltage(2.0, x, 12.0)

    K10 = b.gains(2.0)[1]
    j_a, j_b = (int(j) for j in np.argsort(-np.abs(K10))[:2])
    assert abs(K10[j_b]) > 1.0, K10
    x = [0.0] * 4
    x[j_a] = math.copysign(huge, K10[j_a])  # K_a x_a = +inf
    assert volt(x) == (SATURATED, -12.0)
    x[j_b] = math.copysign(huge, K10[j_b])  # and K_b x_b = +inf
    assert volt(x) == (SATURATED, -12.0)
    x[j_b] = -x[j_b]  # K_b x_b = -inf: undefined
    assert volt(x) == (NONFINITE, 0.0)


@needs_gcc
@pytest.mark.parametrize(("method", "real"), VARIANTS)
@settings(max_examples=60, deadline=None)
@given(
    speed=st.floats(allow_nan=True, allow_infinity=True, width=32),
    x=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=4, max_size=4),
    u_max=st.floats(allow_nan=True, allow_infinity=True, width=32),
)
def test_never_nan_out(
    built: dict[tuple[str, str], Built],
    method: str,
    real: str,
    speed: float,
    x: list[float],
    u_max: float,
) -> None:
    """Any inputs at all: finite outputs, |u| <= u_max, and the flags tell what happened."""
    b = built[(method, real)]
    status, K = b.gains(speed)
    assert np.all(np.isfinite(K))
    assert status in (0, CLAMPED, NONFINITE)
    if status == NONFINITE:
        assert not math.isfinite(speed) and np.all(K == 0.0)
    ustatus, u = b.voltage(speed, x, u_max)
    assert math.isfinite(u)
    if ustatus in (NONFINITE, BAD_ARG):
        assert u == 0.0
    else:
        assert ustatus & ~(CLAMPED | SATURATED) == 0
        assert abs(u) <= u_max
        if ustatus & SATURATED:
            assert abs(u) == u_max
        assert ustatus & CLAMPED == status & CLAMPED


# ----------------------------------------------------------------- the C code itself
@needs_gcc
@pytest.mark.parametrize(("method", "real"), VARIANTS)
def test_compiles_cleanly_with_extra_warnings(
    built: dict[tuple[str, str], Built], method: str, real: str
) -> None:
    """Clean under the required flags (the session build) and many more."""
    folder = built[(method, real)].folder
    for c in sources(folder):
        gcc(*STRICT, *EXTRA_WARNINGS, "-O2", "-fsyntax-only", c, cwd=folder)
        gcc(
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-Werror",
            "-O0",
            "-c",
            c,
            "-o",
            "o0.o",
            cwd=folder,
        )


def _nm(path: Path) -> list[tuple[str, str]]:
    proc = subprocess.run(["nm", str(path)], capture_output=True, text=True, check=True, timeout=60)
    out = []
    for line in proc.stdout.splitlines():
        parts = line.split()
        out.append((parts[-2], parts[-1]))
    return out


@needs_gcc
@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not installed")
@pytest.mark.parametrize(("method", "real"), VARIANTS)
def test_object_has_no_mutable_data_no_heap_and_no_library_calls(
    built: dict[tuple[str, str], Built], method: str, real: str
) -> None:
    b = built[(method, real)]
    objects = [b.folder / c.replace(".c", ".o") for c in sources(b.folder)]
    symbols = [sym for o in objects for sym in _nm(o)]
    # b/B bss, d/D data, C common, g/G/s/S small data: any of them is mutable storage
    assert not [s for s in symbols if s[0] in "bBdDCgGsS"], symbols
    # no undefined symbol but the export's own (NAME.c calls NAME_casadi.c): no
    # malloc/free, no libm, no libc
    exported = [name for kind, name in symbols if kind == "T"]
    assert not [s for s in symbols if s[0] == "U" and s[1] not in exported], symbols
    assert exported and all(name.startswith("rwsteer_") for name in exported)
    text = (b.folder / "rwsteer.c").read_text()
    if method == "emulation":
        text += (b.folder / "rwsteer_casadi.c").read_text()
    assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", text)


DRIVER = r"""
#include <math.h>
#include <stdio.h>
#include "rwsteer.h"

typedef REAL real;

static unsigned long long rng_state = 88172645463325252ULL;

static double uniform(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (double)(rng_state >> 11) * (1.0 / 9007199254740992.0);
}

static real pick(double lo, double hi)
{
    double r = uniform();
    if (r < 0.02) return (real)NAN;
    if (r < 0.04) return (real)INFINITY;
    if (r < 0.06) return (real)-INFINITY;
    if (r < 0.07) return (real)HUGE_X;
    if (r < 0.08) return (real)-HUGE_X;
    if (r < 0.09) return (real)0.0;
    return (real)(lo + (hi - lo) * uniform());
}

static real absr(real v) { return v < 0 ? -v : v; }

static int fails = 0;

static void check(int ok, const char *what, long i)
{
    if (!ok) {
        if (fails < 20) printf("FAIL %s at %ld\n", what, i);
        ++fails;
    }
}

static void check_voltage(int st, real u, real u_max, long i)
{
    check(isfinite(u), "u finite", i);
    if (st == RWSTEER_STATUS_NONFINITE || st == RWSTEER_STATUS_BAD_ARG) {
        check(u == 0, "u zero", i);
    } else {
        check((st & ~(RWSTEER_STATUS_SPEED_CLAMPED | RWSTEER_STATUS_SATURATED)) == 0,
              "voltage flags", i);
        check(absr(u) <= u_max, "|u| <= u_max", i);
        if (st & RWSTEER_STATUS_SATURATED) check(absr(u) == u_max, "sat flag", i);
    }
}

int main(void)
{
    long i;
    real K[4], x[4], u;
    int st, st2, j;
    for (i = 0; i < 200000; ++i) {
        real speed = pick(-10.0, 50.0);
        real u_max = pick(-1.0, 20.0);
        for (j = 0; j < 4; ++j) x[j] = pick(-20.0, 20.0);
        st = rwsteer_gains(speed, K);
        for (j = 0; j < 4; ++j) check(isfinite(K[j]), "K finite", i);
        check(st == 0 || st == RWSTEER_STATUS_SPEED_CLAMPED || st == RWSTEER_STATUS_NONFINITE,
              "gain flags", i);
        if (st == RWSTEER_STATUS_NONFINITE) {
            for (j = 0; j < 4; ++j) check(K[j] == 0, "K zero", i);
        }
        st2 = rwsteer_voltage(speed, x, u_max, &u);
        check_voltage(st2, u, u_max, i);
        if (st2 == 0) {
            real value = -(K[0] * x[0] + K[1] * x[1] + K[2] * x[2] + K[3] * x[3]);
            check(u == value, "u == -K x", i);
        }
#ifdef DRIVER_EMULATION
        {
            real c_hat = pick(-1e5, 1e6);
            real d = pick(-1.0, 20.0);
            st = rwsteer_emulation_gains(speed, c_hat, d, K);
            for (j = 0; j < 4; ++j) check(isfinite(K[j]), "emulation K finite", i);
            st2 = rwsteer_emulation_voltage(speed, c_hat, d, x, u_max, &u);
            check_voltage(st2, u, u_max, i);
        }
#endif
    }
    check(rwsteer_gains(1, NULL) == RWSTEER_STATUS_BAD_ARG, "gains NULL", -1);
    u = 1;
    check(rwsteer_voltage(1, NULL, 12, &u) == RWSTEER_STATUS_BAD_ARG && u == 0, "x NULL", -1);
    check(rwsteer_voltage(1, x, 12, NULL) == RWSTEER_STATUS_BAD_ARG, "u NULL", -1);
#ifdef DRIVER_EMULATION
    check(rwsteer_emulation_gains(1, 1, 1, NULL) == RWSTEER_STATUS_BAD_ARG, "emul NULL", -1);
    check(rwsteer_emulation_voltage(1, 1, 1, x, 12, NULL) == RWSTEER_STATUS_BAD_ARG,
          "emul u NULL", -1);
#endif
    printf("%s: %d failures\n", fails ? "FAILED" : "ok", fails);
    return fails ? 1 : 0;
}
"""


@needs_gcc
@pytest.mark.parametrize(("method", "real"), VARIANTS)
def test_driver_under_address_and_undefined_behaviour_sanitizers(
    built: dict[tuple[str, str], Built], method: str, real: str
) -> None:
    folder = built[(method, real)].folder
    (folder / "driver.c").write_text(DRIVER)
    defines = [f"-DREAL={real}", f"-DHUGE_X={'3e38' if real == 'float' else '1e300'}"]
    if method == "emulation":
        defines.append("-DDRIVER_EMULATION")
    gcc(
        *STRICT,
        *defines,
        "-g",
        "-O1",
        "-fno-omit-frame-pointer",
        "-fsanitize=address,undefined",
        "-fno-sanitize-recover=all",
        "driver.c",
        *sources(folder),
        "-o",
        "driver",
        cwd=folder,
    )
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=0", UBSAN_OPTIONS="print_stacktrace=1")
    proc = subprocess.run(
        [str(folder / "driver")], capture_output=True, text=True, env=env, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stderr == "", proc.stderr
    assert proc.stdout.strip() == "ok: 0 failures"


@needs_gcc
@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
def test_cmake_lists_builds_the_library(tmp_path: Path) -> None:
    src = tmp_path / "src"
    export_c("emulation", REF, src, speeds=SPEEDS, real="float", prefix="hw_ctrl")
    build = tmp_path / "build"
    for cmd in (
        ["cmake", "-S", str(src), "-B", str(build), "-DCMAKE_C_COMPILER=" + str(GCC)],
        ["cmake", "--build", str(build)],
    ):
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "warning" not in proc.stdout.lower() + proc.stderr.lower()
    assert (build / "libhw_ctrl.a").is_file()


# ----------------------------------------------------------------- prefixes
@pytest.mark.parametrize(
    "prefix",
    [
        "",
        "1abc",
        "a-b",
        "a b",
        "a.b",
        "ctrl\u00e4",
        "_x",
        "__x",
        "_Bool",
        "int",
        "while",
        "restrict",
        "inline",
        "x" * 65,
    ],
)
def test_bad_prefixes_are_refused(prefix: str, tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="prefix"):
        check_prefix(prefix)
    with pytest.raises(ParameterError, match="prefix"):
        export_c("lqr", REF, tmp_path / "out", speeds=[5.0, 10.0], prefix=prefix)
    assert not (tmp_path / "out").exists()


def test_prefix_must_be_a_string() -> None:
    with pytest.raises(ParameterError, match="prefix"):
        check_prefix(123)


def test_keyword_list_is_the_c99_list() -> None:
    # C99 6.4.1 lists 37 keywords; 5 of them begin with an underscore or are C99 additions
    assert len(C99_KEYWORDS) == 37
    assert {"inline", "restrict", "_Bool", "_Complex", "_Imaginary"} <= C99_KEYWORDS
    assert "bool" not in C99_KEYWORDS  # a macro of <stdbool.h>, not a keyword


@needs_gcc
def test_custom_prefix_names_every_symbol_and_file(tmp_path: Path) -> None:
    files = export_c("emulation", REF, tmp_path, speeds=[2.0, 20.0], prefix="Hw_ctrl2")
    assert [f.name for f in files] == [
        "Hw_ctrl2.h",
        "Hw_ctrl2.c",
        "Hw_ctrl2_casadi.c",
        "Hw_ctrl2_casadi.h",
        "README.md",
        "CMakeLists.txt",
    ]
    gcc(*STRICT, "-O2", "-shared", "-fPIC", *sources(tmp_path), "-o", "lib.so", cwd=tmp_path)
    b = Built("emulation", "double", tmp_path, ctypes.CDLL(str(tmp_path / "lib.so")), "Hw_ctrl2")
    status, K = b.gains(10.0)
    K_ref, mag = closed_form_gain(REF, 10.0, back_emf_damping(REF), REF.C_F)
    assert status == 0 and np.all(np.abs(K - K_ref) <= 1e-12 * mag)
    header = (tmp_path / "Hw_ctrl2.h").read_text()
    assert "#define HW_CTRL2_STATUS_SATURATED 2" in header
    assert (
        "int Hw_ctrl2_voltage(double speed, const double x[4], double u_max, double *u);" in header
    )


# ----------------------------------------------------------------- API checks
def test_bad_arguments_are_refused(tmp_path: Path) -> None:
    out = tmp_path / "out"
    cases: list[tuple[Callable[[], object], str]] = [
        (lambda: export_c("pid", REF, out), "method"),  # type: ignore[arg-type]
        (lambda: export_c("lqr", REF, out, real="half"), "real"),  # type: ignore[arg-type]
        (lambda: export_c("lqr", REF, out, damping=1.0), "damping is not used"),
        (lambda: export_c("emulation", REF, out, region="decay=1"), "region is not used"),
        (lambda: export_c("emulation", REF, out, damping=-1.0), "damping"),
        (lambda: export_c("emulation", REF, out, damping=math.nan), "damping"),
        (lambda: export_c("lqr", REF, out, speeds=[10.0]), "at least 2"),
        (lambda: export_c("lqr", REF, out, speeds=[10.0, 5.0]), "strictly increasing"),
        (lambda: export_c("lqr", REF, out, speeds=[0.0, 5.0]), "speed"),
        (lambda: export_c("lqr", REF, out, convention="left"), "convention"),  # type: ignore[arg-type]
        (
            lambda: export_c("lqr", REF, out, speeds=[10.0, 10.0 + 1e-9], real="float"),
            "float",
        ),
        (
            lambda: export_c("optimal-damping", REF, out, speeds=[5.0, 10.0], region="decay=50"),
            "export refused",
        ),
    ]
    for call, match in cases:
        with pytest.raises(ParameterError, match=match):
            call()
    assert not out.exists()


def test_non_empty_folder_needs_force(tmp_path: Path) -> None:
    (tmp_path / "keep.txt").write_text("user data")
    with pytest.raises(OutputExistsError):
        export_c("lqr", REF, tmp_path, speeds=[5.0, 10.0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]
    files = export_c("lqr", REF, tmp_path, speeds=[5.0, 10.0], force=True)
    assert (tmp_path / "keep.txt").read_text() == "user data"
    assert all(f.is_file() for f in files)
    assert not list(tmp_path.glob(".*partial"))


def test_unstable_design_warns(tmp_path: Path) -> None:
    # the emulation law with the back-EMF damping loses stability near 34 m/s
    with pytest.warns(UnstableExportWarning, match="not stable"):
        export_c("emulation", REF, tmp_path, speeds=[10.0, 40.0])
    assert "**NOT stable**" in (tmp_path / "README.md").read_text()


def test_readme_records_the_design(tmp_path: Path) -> None:
    p = REF.replace(C_R=2.1e5, m=17000.0)
    export_c("feel-lqr", p, tmp_path, speeds=SPEEDS, damping=FEEL_DAMPING, real="float")
    readme = (tmp_path / "README.md").read_text()
    for symbol, value in p.as_dict().items():
        assert f"| `{symbol}` | {value!r} |" in readme, symbol
    for j, state in enumerate(("beta", "r", "phi_dot", "phi")):
        assert f"| `x[{j}]` | `{state}` |" in readme
    for name, value in STATUS_FLAGS.items():
        assert f"| `RWSTEER_STATUS_{name}` | {value} |" in readme
    assert "u = −K x" in readme and "volts" in readme
    assert f"{FEEL_DAMPING!r} N m s/rad (given)" in readme
    assert "--set m=17000.0" in readme and "--set C_R=210000.0" in readme
    assert "gcc -std=c99 -Wall -Wextra -pedantic -Werror" in readme
    # the gain table lists the design's gains at every grid speed
    K = feel_lqr_design(p, SPEEDS, damping=FEEL_DAMPING)[0]
    for k in (0, 8, 16):
        assert "".join(f" {x:.6g} |" for x in K[k]) in readme


def test_regenerate_command_reproduces_the_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The README's command, run through the CLI, writes byte-identical files."""
    first = tmp_path / "first"
    p = REF.replace(C_F=3.5e5)
    files = export_c(
        "optimal-damping",
        p,
        first,
        speeds=SPEEDS,
        region="decay=0.25,damping_ratio=0.25",
        real="float",
        prefix="ecu_gain",
        convention="paper",
    )
    readme = (first / "README.md").read_text()
    block = readme.split("## Regenerate")[1].split("```sh\n")[1].split("\n```")[0]
    argv = shlex.split(block.replace("\\\n", " "))
    assert argv[:2] == ["rwsteer", "export-c"]
    argv = [str(tmp_path / "second") if a == "DIR" else a for a in argv[1:]]
    assert cli.main(argv) == 0
    for f in files:
        assert (tmp_path / "second" / f.name).read_bytes() == f.read_bytes(), f.name


def test_export_is_deterministic(tmp_path: Path) -> None:
    a = export_c("emulation", REF, tmp_path / "a", speeds=SPEEDS)
    b = export_c("emulation", REF, tmp_path / "b", speeds=SPEEDS)
    assert [f.read_bytes() for f in a] == [f.read_bytes() for f in b]


@settings(max_examples=100, deadline=None)
@given(x=st.floats(allow_nan=False, allow_infinity=False))
def test_c_literals_round_trip(x: float) -> None:
    lit = c_literal(x, "double")
    assert float(lit) == x and re.search(r"[.eE]", lit)
    if abs(x) < 3.4e38:
        lit32 = c_literal(x, "float")
        assert lit32.endswith("f") and re.search(r"[.eE]", lit32)
        assert np.float32(float(lit32[:-1])) == np.float32(x)


def test_c_literal_refuses_non_finite_and_overflow() -> None:
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError, match="non-finite"):
            c_literal(bad, "double")
    with pytest.raises(ValueError, match="overflows"):
        c_literal(1e39, "float")


# ----------------------------------------------------------------- CLI
def run(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *argv: str
) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_writes_the_same_files_as_the_api(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(
        monkeypatch,
        capsys,
        "export-c",
        "--method",
        "feel-lqr",
        "--speeds",
        "2:26:1.5",
        "--damping",
        "0.8",
        "--set",
        "C_R=2e5",
        "--real",
        "float",
        "--prefix",
        "ecu",
        "--out",
        str(tmp_path / "cli"),
    )
    assert code == 0 and err == ""
    api = export_c(
        "feel-lqr",
        REF.replace(C_R=2e5),
        tmp_path / "api",
        speeds=SPEEDS,
        damping=0.8,
        real="float",
        prefix="ecu",
    )
    for f in api:
        assert (tmp_path / "cli" / f.name).read_bytes() == f.read_bytes(), f.name
        assert str(tmp_path / "cli" / f.name) in out


def test_cli_default_speeds_are_the_api_default() -> None:
    grid = cli.parse_speeds(cli_export.DEFAULT_SPEEDS_SPEC)
    assert np.array_equal(grid, np.asarray(DEFAULT_EXPORT_SPEEDS))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--method", "lqr", "--prefix", "int"], "C99 keyword"),
        (["--method", "lqr", "--prefix", "9lives"], "not a valid C identifier"),
        (["--method", "emulation", "--damping", "1", "--region", "decay=1"], "not allowed with"),
        (["--method", "lqr", "--damping", "1"], "damping is not used"),
        (["--method", "lqr", "--speeds", "5:5:1"], "at least 2"),
        (["--method", "lqr", "--real", "half"], "invalid choice"),
        (
            ["--method", "optimal-damping", "--region", "decay=50", "--speeds", "5:10:5"],
            "export refused",
        ),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(
    argv: list[str],
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, err = run(monkeypatch, capsys, "export-c", *argv, "--out", str(tmp_path / "o"))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "o").exists()


def test_cli_refuses_a_non_empty_folder_without_force(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "old.txt").write_text("x")
    argv = ("export-c", "--method", "lqr", "--speeds", "5:10:5", "--out", str(tmp_path))
    code, _, err = run(monkeypatch, capsys, *argv)
    assert code == 2 and "not empty" in err
    code, _, err = run(monkeypatch, capsys, *argv, "--force")
    assert code == 0 and err == "" and (tmp_path / "rwsteer.c").is_file()


def test_cli_warns_about_an_unstable_design(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(
        monkeypatch,
        capsys,
        "export-c",
        "--method",
        "emulation",
        "--speeds",
        "30:40:5",
        "--out",
        str(tmp_path),
    )
    assert code == 0
    assert err.startswith("rwsteer: warning:") and "not stable" in err


@pytest.mark.parametrize("prefix", ["math", "stddef", "Math", "STDIO", "unistd", "string"])
def test_prefix_of_a_standard_header_is_refused(prefix: str) -> None:
    with pytest.raises(ParameterError, match=r"shadows the standard header <\w+\.h>"):
        check_prefix(prefix)


def test_standard_header_list_has_the_c99_headers() -> None:
    from rwsteer.design.export_c import STANDARD_HEADERS

    c99 = "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp"
    c99 += " signal stdarg stdbool stddef stdint stdio stdlib string tgmath time wchar wctype"
    assert set(c99.split()) <= STANDARD_HEADERS
    assert check_prefix("mathlib") == "mathlib"  # a name that only starts like one is fine


def test_cli_refuses_a_header_prefix(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(monkeypatch, capsys, "export-c", "--method", "lqr", "--prefix", "math",
                       "--out", str(tmp_path / "o"))  # fmt: skip
    assert code == 2 and "shadows the standard header <math.h>" in err
    assert not (tmp_path / "o").exists()
