"""``export_c`` / ``rwsteer export-c``: the exported C compiled, loaded and compared.

Every method is exported in ``double`` and ``float``, compiled once per session with
``gcc -std=c99 -Wall -Wextra -pedantic -Werror -O2 -shared -fPIC`` and loaded with
:mod:`ctypes`. Expected values come from the Python design API (``lqr_design``,
``feel_lqr_design``, ``damping_schedule``) with ``v K(v)`` interpolated here by
:func:`numpy.interp`,
and for the emulation law from the closed form of ``docs/designs.md`` (written out
below by hand), never from the exporter.

Tolerance bookkeeping. The C code and the references compute the same quantities in a
different order. A table gain ``((1 − t) v_lo K_lo + t v_hi K_hi) / v`` rounds to a few
ulps of ``(v_lo |K_lo| + v_hi |K_hi|) / v``; the emulation entry on ``φ̇`` is a
difference of two terms, so each entry is compared relative to the sum of the magnitudes
of the terms it is made of (``mag``), and the voltage ``−K x`` relative to ``Σ mag_j
|x_j|``. The relative tolerance is ``1e-12`` for ``double`` (about 1000 ulps: far above
the accumulated rounding, far below any modelling difference) and ``1e-5`` for ``float``
(about 100 ulps of ``float``; the tables themselves are rounded to ``float``, 6e-8
relative). For ``float`` the inputs are rounded to ``float`` before the reference is
computed.
"""

from __future__ import annotations

import csv
import ctypes
import math
import os
import re
import shlex
import shutil
import subprocess
import warnings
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
    REGISTRY,
    back_emf_damping,
    check_method,
    damping_schedule,
    design,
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
from rwsteer.models import ParameterError, Parameters, Sensors

from .strategies import physical_parameters

FloatArray = NDArray[np.float64]

GCC = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(
    GCC is None, reason="gcc is not installed: the exported C cannot be compiled"
)

REF = Parameters.reference()
METHODS = tuple(REGISTRY)  # every registered design method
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
    """Every exported ``.c`` of the controller in a folder (each is its own translation
    unit): not the drivers of these tests nor the test-vector checker, a host program."""
    return sorted(
        p.name
        for p in folder.glob("*.c")
        if p.name != "driver.c" and not p.name.endswith("_check_vectors.c")
    )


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
    """``v K(v)`` interpolated linearly (numpy.interp) and divided by ``v``, clamped to the
    grid; and the magnitude ``(v_lo |K_lo| + v_hi |K_hi|) / v`` of the terms."""
    s = min(max(speed, float(grid[0])), float(grid[-1]))
    k = int(np.clip(np.searchsorted(grid, s, side="right") - 1, 0, grid.size - 2))
    vK = grid[:, None] * K
    value = np.array([np.interp(s, grid, vK[:, j]) for j in range(4)]) / s
    mag = (grid[k] * np.abs(K[k]) + grid[k + 1] * np.abs(K[k + 1])) / s
    return value, mag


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
    """Grid gains of the numeric designs from the Python design API (the design
    functions themselves where they exist, :func:`design` for the others)."""
    out = {
        "lqr": lqr_design(REF, SPEEDS)[0],
        "feel-lqr": feel_lqr_design(REF, SPEEDS, damping=FEEL_DAMPING)[0],
        "optimal-damping": damping_schedule(REF, SPEEDS, DEFAULT_REGION).K,
        "feel-emulation": damping_schedule(REF, SPEEDS, DEFAULT_REGION, law="front-axle").K,
        "feel-optimal": feel_optimal_design(REF, SPEEDS).K,
    }
    for m in METHODS:
        if m not in out and m != "emulation":
            out[m] = design(m, REF, SPEEDS).K
    return out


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


@needs_gcc
def test_table_reproduces_one_over_v_gains_between_grid_speeds(tmp_path: Path) -> None:
    """The feel-emulation gain is ``K_r = s_R g a / v`` with zero damping below 2.9 m/s on
    the reference machine: the table's ``v K`` interpolation is exact there, and the
    exported loop is stable between the grid speeds (interpolating ``K`` itself gave a
    real pole at +0.097 1/s at 1.25 m/s)."""
    grid = np.array([1.0, 1.5, 2.0, 2.5])
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnstableExportWarning)
        export_c("feel-emulation", REF, tmp_path, speeds=grid)
    gcc(*STRICT, "-O2", "-shared", "-fPIC", *sources(tmp_path), "-o", "lib.so", cwd=tmp_path)
    b = Built("feel-emulation", "double", tmp_path, ctypes.CDLL(str(tmp_path / "lib.so")))
    between = np.array([1.1, 1.25, 1.7, 2.3])
    exact = design("feel-emulation", REF, between).K
    assert np.all(np.asarray(design("feel-emulation", REF, between).damping) == 0.0)
    for s, K_exact in zip(between, exact, strict=True):
        _, K = b.gains(float(s))
        # the same closed form, evaluated in a different order: a few ulps of each entry
        np.testing.assert_allclose(K, K_exact, rtol=1e-13, atol=0)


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
    K10 = b.gains(10.0)[1]
    j = int(np.argmax(np.abs(K10)))  # not every design feeds back every state
    big = [0.0, 0.0, 0.0, 0.0]
    big[j] = 100.0
    for sign in (1.0, -1.0):
        x = [sign * z for z in big]
        raw = -float(K10 @ np.array(x))
        status, u = b.voltage(10.0, x, 1.5)
        assert status == SATURATED and u == math.copysign(1.5, raw)
    status, u = b.voltage(40.0, big, 1.5)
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
        "Hw_ctrl2_test_vectors.csv",
        "Hw_ctrl2_check_vectors.c",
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


# ----------------------------------------------------------------- output feedback (step)
# ``export_c(..., sample_time=T)`` adds NAME_meas / NAME_state / NAME_reset / NAME_step.
# The reference is the Python discrete implementation rwsteer.design.DiscreteController
# (the same tables, built here through the design API, not read from the export).
# Tolerances: double, 1e-12 relative to the largest magnitude each state component (and
# the voltage) takes over the run — the rounding of one step is ~1e-16 of that and the
# filter's contraction (|z| up to 0.9996) accumulates it ~1/(1 − |z|) times at most;
# float, 2e-3: the tables themselves are rounded to float (6e-8 relative) and every
# step adds rounding of 6e-8, accumulated the same way (~2500 × 6e-8 = 1.5e-4), with a
# margin for the dropped-sample predictions.
STEP_T = 1e-3
STEP_RTOL = {"double": 1e-12, "float": 2e-3}
STEP_VARIANTS = [(m, "double", 0) for m in METHODS] + [
    ("lqr", "double", 1),
    ("emulation", "double", 1),
    ("lqr", "float", 0),
    ("emulation", "float", 1),
]


def _structs(
    ct: type[ctypes.c_double] | type[ctypes.c_float],
) -> tuple[type[ctypes.Structure], type[ctypes.Structure]]:
    """``NAME_meas`` and ``NAME_state`` as the header declares them."""

    class Meas(ctypes.Structure):
        _fields_ = [(n, ct) for n in ("speed", "yaw_rate", "lat_acc", "hw_angle", "hw_rate")]

    class State(ctypes.Structure):
        _fields_ = [("x", ct * 5), ("u_held", ct), ("speed", ct)]

    return Meas, State


_STRUCTS = {"double": _structs(ctypes.c_double), "float": _structs(ctypes.c_float)}


@dataclass
class BuiltStep:
    """One exported and compiled output-feedback controller."""

    method: str
    real: str
    delay: int
    folder: Path
    lib: ctypes.CDLL

    @property
    def ct(self) -> type[ctypes.c_double] | type[ctypes.c_float]:
        return ctypes.c_double if self.real == "double" else ctypes.c_float

    def types(self) -> tuple[type[ctypes.Structure], type[ctypes.Structure]]:
        return _STRUCTS[self.real]

    def new_state(self) -> Any:
        _, State = self.types()
        s = State()
        fn = self.lib.rwsteer_reset
        fn.argtypes = [ctypes.POINTER(State)]
        fn.restype = None
        fn(ctypes.byref(s))
        return s

    def step(self, state: Any, meas: Sequence[float] | None, u_max: float) -> tuple[int, float]:
        Meas, State = self.types()
        fn = self.lib.rwsteer_step
        fn.argtypes = [
            ctypes.POINTER(State),
            ctypes.POINTER(Meas),
            self.ct,
            ctypes.POINTER(self.ct),
        ]
        fn.restype = ctypes.c_int
        u = self.ct(12345.0)  # sentinel: must be overwritten
        m = None if meas is None else ctypes.byref(Meas(*meas))
        status = fn(None if state is None else ctypes.byref(state), m, u_max, ctypes.byref(u))
        return int(status), float(u.value)


def _step_tables(method: str, delay: int) -> Any:
    from rwsteer.design import controller_tables, kalman_observer

    damping = FEEL_DAMPING if method == "feel-lqr" else None
    res = design(check_method(method), REF, SPEEDS, damping=damping)
    return controller_tables(res, kalman_observer(REF, SPEEDS, STEP_T), delay)


@pytest.fixture(scope="session")
def built_step(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[dict[tuple[str, str, int], BuiltStep]]:
    if GCC is None:
        pytest.skip("gcc is not installed: the exported C cannot be compiled")
    root = tmp_path_factory.mktemp("export-c-step")
    out: dict[tuple[str, str, int], BuiltStep] = {}
    for method, real, delay in STEP_VARIANTS:
        folder = root / f"{method}-{real}-{delay}"
        damping = FEEL_DAMPING if method == "feel-lqr" else None
        export_c(
            check_method(method),
            REF,
            folder,
            speeds=SPEEDS,
            damping=damping,
            real=_real(real),
            sample_time=STEP_T,
            delay=delay,
        )
        for c in sources(folder):  # each .c compiles on its own, strict and extra warnings
            gcc(*STRICT, *EXTRA_WARNINGS, "-O2", "-c", c, "-o", c.replace(".c", ".o"), cwd=folder)
        so = folder / "librwsteer.so"
        gcc(*STRICT, "-O2", "-shared", "-fPIC", *sources(folder), "-o", so.name, cwd=folder)
        out[(method, real, delay)] = BuiltStep(method, real, delay, folder, ctypes.CDLL(str(so)))
    yield out


def _measurements(rng: np.random.Generator, n: int, *, bad: bool) -> list[list[float]]:
    """A random measurement sequence: the speed a random walk held for 10 samples, from
    below 0 to above the grid (clamped both ways), the signals about their ranges on
    the machine; with ``bad``, 1 % of the samples carry a NaN or an infinity."""
    out = []
    speed = 10.0
    for k in range(n):
        if k % 10 == 0:
            speed = float(np.clip(speed + rng.normal(0.0, 4.0), -5.0, 40.0))
        m = [
            speed,
            rng.normal(0.0, 0.3),  # rad/s
            rng.normal(0.0, 2.0),  # m/s^2
            rng.normal(0.0, 1.0),  # rad
            rng.normal(0.0, 3.0),  # rad/s
        ]
        if bad and rng.uniform() < 0.01:
            m[int(rng.integers(0, 5))] = float(rng.choice([math.nan, math.inf, -math.inf]))
        out.append(m)
    return out


@needs_gcc
@pytest.mark.parametrize(("method", "real", "delay"), STEP_VARIANTS)
def test_step_equals_the_python_discrete_controller(
    built_step: dict[tuple[str, str, int], BuiltStep], method: str, real: str, delay: int
) -> None:
    from rwsteer.design import DiscreteController

    b = built_step[(method, real, delay)]
    py = DiscreteController(_step_tables(method, delay))
    s = b.new_state()
    rng = np.random.default_rng(4242 + METHODS.index(method) + 10 * delay)
    seq = _measurements(rng, 2000, bad=True)
    rnd = np.float32 if real == "float" else float
    xs, x_err, us, u_err, clamped = [], [], [], [], 0
    for k, raw in enumerate(seq):
        m = [float(rnd(x)) for x in raw]
        # float: saturation never (its decision could flip within the tolerance); double:
        # a tight limit every 7th sample exercises it
        u_max = 1e6 if real == "float" else (0.5 if k % 7 == 0 else 12.0)
        status, u = b.step(s, m, u_max)
        status_py, u_py = py.step(m, u_max)
        assert status == status_py, (k, m, status, status_py)
        clamped += bool(status & CLAMPED)
        xs.append(py.x.copy())
        x_err.append(np.array(list(s.x)) - py.x)
        us.append(u_py)
        u_err.append(u - u_py)
        u_err.append(float(s.u_held) - py.u_held)
        assert float(s.speed) == float(rnd(py.speed))
    scale = np.abs(np.array(xs)).max(axis=0)
    err = np.abs(np.array(x_err)).max(axis=0)
    assert np.all(err <= STEP_RTOL[real] * scale), err / scale
    assert np.abs(u_err).max() <= STEP_RTOL[real] * np.abs(us).max()
    assert clamped > 100  # the sequence did leave the grid (both ends)


@needs_gcc
def test_nan_sample_does_not_poison_the_c_state(
    built_step: dict[tuple[str, str, int], BuiltStep],
) -> None:
    b = built_step[("optimal-damping", "double", 0)]
    s = b.new_state()
    m = [11.0, 0.05, 0.8, 0.3, 0.1]
    for _ in range(50):
        b.step(s, m, 12.0)
    before = np.array(list(s.x))
    for field in range(5):
        bad = list(m)
        bad[field] = math.nan
        status, u = b.step(s, bad, 12.0)
        assert status == NONFINITE and u == 0.0
        assert np.all(np.isfinite(list(s.x))) and s.u_held == 0.0
    assert b.step(s, m, math.nan) == (NONFINITE, 0.0)
    assert not np.array_equal(before, np.array(list(s.x)))  # predicted, not frozen
    status, u = b.step(s, m, 12.0)
    assert status in (0, SATURATED) and math.isfinite(u) and u != 0.0
    # huge finite samples overflow inside the filter: NONFINITE, the state stays finite
    status, u = b.step(s, [11.0, 1e308, -1e308, 1e308, -1e308], 12.0)
    assert status == NONFINITE and u == 0.0 and np.all(np.isfinite(list(s.x)))


@needs_gcc
def test_step_bad_arguments(built_step: dict[tuple[str, str, int], BuiltStep]) -> None:
    b = built_step[("lqr", "double", 1)]
    s = b.new_state()
    m = [5.0, 0.0, 0.0, 0.1, 0.0]
    assert b.step(s, m, 0.0) == (BAD_ARG, 0.0)
    assert b.step(s, m, -1.0) == (BAD_ARG, 0.0)
    assert b.step(s, None, 12.0) == (BAD_ARG, 0.0)
    assert b.step(None, m, 12.0) == (BAD_ARG, 0.0)
    Meas, State = b.types()
    fn = b.lib.rwsteer_step
    fn.argtypes = [ctypes.POINTER(State), ctypes.POINTER(Meas), b.ct, ctypes.POINTER(b.ct)]
    snapshot = bytes(s)
    assert fn(ctypes.byref(s), ctypes.byref(Meas(*m)), 12.0, None) == BAD_ARG
    assert bytes(s) == snapshot  # u NULL: nothing is done
    reset = b.lib.rwsteer_reset
    reset.argtypes = [ctypes.POINTER(State)]
    reset(None)  # ignored, no crash


@needs_gcc
def test_two_controllers_step_independently(
    built_step: dict[tuple[str, str, int], BuiltStep],
) -> None:
    """Two states interleaved give bit for bit what each gives alone (no shared state)."""
    for key in (("lqr", "double", 0), ("emulation", "float", 1)):
        b = built_step[key]
        rng = np.random.default_rng(77)
        seq_a = _measurements(rng, 300, bad=True)
        seq_b = _measurements(rng, 300, bad=True)
        alone = []
        for seq in (seq_a, seq_b):
            s = b.new_state()
            alone.append([(b.step(s, m, 6.0), bytes(s)) for m in seq])
        s1, s2 = b.new_state(), b.new_state()
        together: list[list[Any]] = [[], []]
        for ma, mb in zip(seq_a, seq_b, strict=True):
            together[0].append((b.step(s1, ma, 6.0), bytes(s1)))
            together[1].append((b.step(s2, mb, 6.0), bytes(s2)))
        assert together == alone, key


@needs_gcc
@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not installed")
def test_step_object_has_no_mutable_data_and_no_library_calls(
    built_step: dict[tuple[str, str, int], BuiltStep],
) -> None:
    for b in built_step.values():
        symbols = [sym for c in sources(b.folder) for sym in _nm(b.folder / c.replace(".c", ".o"))]
        assert not [x for x in symbols if x[0] in "bBdDCgGsS"], (b.method, symbols)
        exported = [name for kind, name in symbols if kind == "T"]
        assert not [x for x in symbols if x[0] == "U" and x[1] not in exported], symbols
        assert {"rwsteer_step", "rwsteer_reset"} <= set(exported)


STEP_DRIVER = r"""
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
    if (r < 0.01) return (real)NAN;
    if (r < 0.02) return (real)INFINITY;
    if (r < 0.03) return (real)-INFINITY;
    if (r < 0.035) return (real)HUGE_X;
    if (r < 0.04) return (real)-HUGE_X;
    return (real)(lo + (hi - lo) * uniform());
}

static int fails = 0;

static void check(int ok, const char *what, long i)
{
    if (!ok) {
        if (fails < 20) printf("FAIL %s at %ld\n", what, i);
        ++fails;
    }
}

int main(void)
{
    rwsteer_state s[2];
    rwsteer_meas y;
    real u, u_max;
    long i;
    int st, j, c;
    rwsteer_reset(&s[0]);
    rwsteer_reset(&s[1]);
    for (i = 0; i < 200000; ++i) {
        c = (int)(i & 1);
        y.speed = pick(-10.0, 50.0);
        y.yaw_rate = pick(-1.0, 1.0);
        y.lat_acc = pick(-5.0, 5.0);
        y.hw_angle = pick(-3.0, 3.0);
        y.hw_rate = pick(-10.0, 10.0);
        u_max = pick(-1.0, 20.0);
        st = rwsteer_step(&s[c], &y, u_max, &u);
        check(isfinite(u), "u finite", i);
        for (j = 0; j < RWSTEER_N_OBSERVER; ++j) check(isfinite(s[c].x[j]), "state finite", i);
        check(isfinite(s[c].u_held), "held finite", i);
        if (st == RWSTEER_STATUS_NONFINITE || st == RWSTEER_STATUS_BAD_ARG) {
            check(u == 0, "u zero", i);
        } else {
            check((st & ~(RWSTEER_STATUS_SPEED_CLAMPED | RWSTEER_STATUS_SATURATED)) == 0,
                  "step flags", i);
            check(u <= u_max && -u <= u_max, "|u| <= u_max", i);
        }
        if (i % 5000 == 0) rwsteer_reset(&s[c]);
    }
    u = 1;
    check(rwsteer_step(NULL, &y, 12, &u) == RWSTEER_STATUS_BAD_ARG && u == 0, "s NULL", -1);
    check(rwsteer_step(&s[0], NULL, 12, &u) == RWSTEER_STATUS_BAD_ARG && u == 0, "y NULL", -1);
    check(rwsteer_step(&s[0], &y, 12, NULL) == RWSTEER_STATUS_BAD_ARG, "u NULL", -1);
    rwsteer_reset(NULL);
    printf("%s: %d failures\n", fails ? "FAILED" : "ok", fails);
    return fails ? 1 : 0;
}
"""


def _sanitizers_work(folder: Path) -> str | None:
    """None if gcc links and runs a program with ASan and UBSan, else the reason."""
    assert GCC is not None
    probe = folder / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    proc = subprocess.run(
        [GCC, "-fsanitize=address,undefined", str(probe), "-o", str(folder / "probe")],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    if proc.returncode != 0:
        return f"the sanitizer runtimes (libasan, libubsan) are missing: {proc.stderr.strip()}"
    run_ = subprocess.run([str(folder / "probe")], capture_output=True, check=False, timeout=60)
    if run_.returncode != 0:
        return "a program built with -fsanitize=address,undefined does not run here"
    return None


@needs_gcc
@pytest.mark.parametrize("key", [("lqr", "double", 0), ("emulation", "float", 1)])
def test_step_driver_under_address_and_undefined_behaviour_sanitizers(
    built_step: dict[tuple[str, str, int], BuiltStep], key: tuple[str, str, int], tmp_path: Path
) -> None:
    reason = _sanitizers_work(tmp_path)
    if reason:
        pytest.skip(reason)
    b = built_step[key]
    folder = tmp_path / "src"
    shutil.copytree(b.folder, folder)
    (folder / "driver.c").write_text(STEP_DRIVER)
    defines = [f"-DREAL={b.real}", f"-DHUGE_X={'3e38' if b.real == 'float' else '1e300'}"]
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
        [str(folder / "driver")], capture_output=True, text=True, env=env, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stderr == "", proc.stderr
    assert proc.stdout.strip() == "ok: 0 failures"


def test_export_without_sample_time_is_unchanged(tmp_path: Path) -> None:
    """The state-feedback export does not mention the step; the output-feedback export
    is the same files with the step added (the gain table and functions are identical)."""
    plain = export_c("lqr", REF, tmp_path / "plain", speeds=SPEEDS)
    fb = export_c("lqr", REF, tmp_path / "fb", speeds=SPEEDS, sample_time=STEP_T)
    names = [f.name for f in plain]
    assert [f.name for f in fb] == [*names[:3], "rwsteer_step_vectors.csv", *names[3:]]
    c_plain = (tmp_path / "plain" / "rwsteer.c").read_text()
    c_fb = (tmp_path / "fb" / "rwsteer.c").read_text()
    assert (
        "rwsteer_step" not in c_plain
        and "rwsteer_step" not in (tmp_path / "plain" / "rwsteer.h").read_text()
    )
    assert c_fb.startswith(c_plain)  # the step is appended to the unchanged controller
    readme = (tmp_path / "fb" / "README.md").read_text()
    assert "## Output feedback (the ECU step)" in readme and "--sample-time 0.001" in readme


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sample_time": 0.5}, r"sample_time = 0.5 s is not allowed"),
        ({"sample_time": 0.0}, r"sample_time = 0.0 s is not allowed"),
        ({"sample_time": math.nan}, r"sample_time = nan s is not allowed"),
        ({"sample_time": 1e-3, "delay": 2}, r"delay = 2 samples is not allowed"),
        ({"delay": 1}, r"delay = 1 needs a sample_time"),
        ({"sensors": "reference"}, r"sensors are used by the output feedback only"),
        ({"sample_time": 1e-3, "sensors": {"gyro_noise": 1}}, r"sensors must be a rwsteer Sensors"),
    ],
)
def test_bad_output_feedback_arguments_are_refused(
    kwargs: dict[str, Any], message: str, tmp_path: Path
) -> None:
    with pytest.raises(ParameterError, match=message):
        export_c("lqr", REF, tmp_path / "o", speeds=[5.0, 10.0], **kwargs)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--sample-time", "0"], "sample_time = 0.0 s is not allowed"),
        (["--sample-time", "1"], "sample_time = 1.0 s is not allowed"),
        (["--sample-time", "x"], "invalid float value"),
        (["--delay", "1"], "--delay needs --sample-time"),
        (["--sample-time", "1e-3", "--delay", "2"], "invalid choice"),
        (["--set", "gyro_noise=1e-3"], "sensor fields are used by the output feedback only"),
        (["--sample-time", "1e-3", "--set", "gyro_noise=-1"], "sensor gyro_noise = -1.0"),
    ],
)
def test_cli_bad_output_feedback_input_is_one_line_exit_2(
    argv: list[str],
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, err = run(
        monkeypatch, capsys, "export-c", "--method", "lqr", "--speeds", "5:10:5", *argv,
        "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "o").exists()


def test_regenerate_command_reproduces_an_output_feedback_export(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    first = tmp_path / "first"
    sensors = Sensors.reference().replace(encoder_counts=16384.0, torque_walk=8.0)
    files = export_c(
        "feel-lqr",
        REF.replace(C_R=2.3e5),
        first,
        speeds=SPEEDS,
        damping=FEEL_DAMPING,
        real="float",
        sample_time=2e-3,
        delay=1,
        sensors=sensors,
    )
    readme = (first / "README.md").read_text()
    block = readme.split("## Regenerate")[1].split("```sh\n")[1].split("\n```")[0]
    assert "--set encoder_counts=16384.0" in block and "--delay 1" in block
    argv = shlex.split(block.replace("\\\n", " "))
    argv = [str(tmp_path / "second") if a == "DIR" else a for a in argv[1:]]
    assert cli.main(argv) == 0
    for f in files:
        assert (tmp_path / "second" / f.name).read_bytes() == f.read_bytes(), f.name


def test_sensor_file_values_reach_the_export(tmp_path: Path) -> None:
    text = (
        (Path(__file__).parent.parent / "models" / "vehicles" / "forage-harvester.toml")
        .read_text()
        .replace("encoder_counts = 4096.0", "encoder_counts = 65536.0")
    )
    vehicle = tmp_path / "v.toml"
    vehicle.write_text(text)
    argv = ["export-c", "--method", "lqr", "--speeds", "5:10:5", "--sample-time", "1e-3"]
    assert cli.main([*argv, "--vehicle", str(vehicle), "--out", str(tmp_path / "a")]) == 0
    readme = (tmp_path / "a" / "README.md").read_text()
    assert "| `encoder_counts` | 65536.0 |" in readme
    assert "--set encoder_counts=65536.0" in readme


# ----------------------------------------------------------------- test vectors
# Every export writes NAME_test_vectors.csv (and with a sample time
# NAME_step_vectors.csv). Each row is replayed against the compiled C through ctypes,
# through the exported checker NAME_check_vectors.c and through CTest with the exported
# CMakeLists.txt; and each expected value is checked against the references of this file
# (the closed form and numpy.interp of the design API's gains; DiscreteController on
# tables built here), not against the exporter's own reference that wrote it.
X_COLUMNS = ("beta", "r", "phi_dot", "phi")
K_COLUMNS = tuple(f"K_{s}" for s in X_COLUMNS)
MEAS_COLUMNS = ("speed", "yaw_rate", "lat_acc", "hw_angle", "hw_rate")
INT_COLUMNS = frozenset({"gains_status", "voltage_status", "step", "reset", "status"})
VECTOR_STEP_RTOL = {"double": 1e-12, "float": 1e-4}  # the step tolerance the README states
VECTOR_CASES = {
    "knot",
    "interior",
    "below_range",
    "above_range",
    "saturated",
    "saturated_below_range",
    "saturated_above_range",
    "huge_state",
    "nonfinite_speed",
    "nonfinite_state",
    "nonfinite_u_max",
    "bad_u_max",
    "bad_u_max_nan_speed",
    "nonfinite_state_bad_u_max",
}


def read_vectors(path: Path) -> list[dict[str, Any]]:
    """The rows of a vector file, numbers parsed (``nan``/``inf`` as Python reads them)."""
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return [
        {k: v if k == "case" else int(v) if k in INT_COLUMNS else float(v) for k, v in r.items()}
        for r in rows
    ]


def vector_mismatches(b: Built, rows: Sequence[dict[str, Any]]) -> list[str]:
    """Rows of NAME_test_vectors.csv whose statuses or values the compiled C misses."""
    out = []
    for n, row in enumerate(rows, start=2):
        status, K = b.gains(row["speed"])
        if status != row["gains_status"]:
            out.append(f"line {n}: gains status {status}, expected {row['gains_status']}")
        for j, col in enumerate(K_COLUMNS):
            if not abs(K[j] - row[col]) <= row[f"tol_{col}"]:
                out.append(f"line {n}: {col} = {K[j]!r}, expected {row[col]!r}")
        status, u = b.voltage(row["speed"], [row[c] for c in X_COLUMNS], row["u_max"])
        if status != row["voltage_status"]:
            out.append(f"line {n}: voltage status {status}, expected {row['voltage_status']}")
        if not abs(u - row["u"]) <= row["tol_u"]:
            out.append(f"line {n}: u = {u!r}, expected {row['u']!r}")
    return out


@needs_gcc
@pytest.mark.parametrize(("method", "real"), VARIANTS)
def test_vectors_replay_on_the_compiled_c(
    built: dict[tuple[str, str], Built], method: str, real: str
) -> None:
    b = built[(method, real)]
    rows = read_vectors(b.folder / "rwsteer_test_vectors.csv")
    assert vector_mismatches(b, rows) == []
    # the cases the file promises: every grid speed, one speed inside every cell, ...
    assert {r["case"] for r in rows} == VECTOR_CASES
    assert [r["speed"] for r in rows if r["case"] == "knot"] == [b.rnd(v) for v in SPEEDS]
    inside = [r["speed"] for r in rows if r["case"] == "interior"]
    assert len(inside) == SPEEDS.size - 1
    assert all(lo < v < hi for v, lo, hi in zip(inside, SPEEDS[:-1], SPEEDS[1:], strict=True))
    statuses = {r["voltage_status"] for r in rows}
    assert statuses == {0, CLAMPED, SATURATED, CLAMPED | SATURATED, NONFINITE, BAD_ARG}
    assert {r["gains_status"] for r in rows} == {0, CLAMPED, NONFINITE}
    # a voltage tolerance is 0 where the output is exact (saturated or refused)
    for r in rows:
        if r["voltage_status"] & (SATURATED | NONFINITE | BAD_ARG):
            assert r["tol_u"] == 0.0, r
        elif r["case"] in ("knot", "interior"):
            assert r["tol_u"] > 0, r


def _expected_voltage(
    b: Built, references: dict[str, FloatArray], speed: float, x: FloatArray, u_max: float
) -> tuple[int, float, float, float]:
    """``(status, u, tolerance, raw)`` by the rules of the header (written out here)."""
    if not (np.all(np.isfinite(x)) and math.isfinite(u_max)):
        return NONFINITE, 0.0, 0.0, math.nan
    if not u_max > 0:
        return BAD_ARG, 0.0, 0.0, math.nan
    if not math.isfinite(speed):
        return NONFINITE, 0.0, 0.0, math.nan
    K_ref, mag = reference_gain(b, references, speed)
    status = CLAMPED if (speed < SPEEDS[0] or speed > SPEEDS[-1]) else 0
    raw = -float(K_ref @ x)
    tol = RTOL[b.real] * float(mag @ np.abs(x))
    if abs(raw) > u_max:
        return status | SATURATED, math.copysign(u_max, raw), tol, raw
    return status, raw, tol, raw


@needs_gcc
@pytest.mark.parametrize(("method", "real"), VARIANTS)
def test_vectors_agree_with_an_independent_reference(
    built: dict[tuple[str, str], Built],
    references: dict[str, FloatArray],
    method: str,
    real: str,
) -> None:
    """The CSV's expected values, statuses and tolerances against this file's references.

    Tolerances as in the module docstring (``RTOL`` relative to the magnitude of the
    terms): the CSV's values come from the constants rounded to the C type, this
    reference from the double design, so for ``float`` they differ by the rounding of
    the tables (6e-8 of ``mag``), well inside ``1e-5``."""
    b = built[(method, real)]
    rtol = RTOL[real]
    for row in read_vectors(b.folder / "rwsteer_test_vectors.csv"):
        s, u_max = row["speed"], row["u_max"]
        x = np.array([row[c] for c in X_COLUMNS])
        for value in (s, *x, u_max):  # the inputs are values of the C type: read exactly
            assert math.isnan(value) or b.rnd(value) == value, (row["case"], value)
        K_csv = np.array([row[c] for c in K_COLUMNS])
        tol_K = np.array([row[f"tol_{c}"] for c in K_COLUMNS])
        if math.isfinite(s):
            K_ref, mag = reference_gain(b, references, s)
            clamped = CLAMPED if (s < SPEEDS[0] or s > SPEEDS[-1]) else 0
            assert row["gains_status"] == clamped, row
            assert np.all(np.abs(K_csv - K_ref) <= rtol * mag), (row, K_ref)
            # the stated tolerance: rtol times the terms' magnitude, never looser (1e-6:
            # the CSV's magnitudes are those of the constants rounded to the C type)
            assert np.all(tol_K <= rtol * mag * (1 + 1e-6)), row
            assert np.all((tol_K > 0) | (mag == 0)), row  # 0 only for an entry that is 0
        else:
            assert row["gains_status"] == NONFINITE and np.all(K_csv == 0) and np.all(tol_K == 0)
        status, u, tol, raw = _expected_voltage(b, references, s, x, u_max)
        assert row["voltage_status"] == status, (row, raw)
        assert abs(row["u"] - u) <= tol, (row, u)
        if math.isfinite(raw):
            assert abs(abs(raw) - u_max) > 10 * tol, row  # the saturation flag is decidable
        if status & (SATURATED | NONFINITE | BAD_ARG):
            assert row["u"] == u and row["tol_u"] == 0.0, row  # exactly ±u_max or 0
        else:
            assert row["tol_u"] <= tol * (1 + 1e-6), row
            assert row["tol_u"] > 0 or tol == 0, row  # 0 only where every term is 0


def _checker(folder: Path, out: Path) -> Path:
    """The exported checker compiled with the strict and the extra warnings."""
    name = next(p.name for p in folder.glob("*_check_vectors.c"))
    gcc(*STRICT, *EXTRA_WARNINGS, "-O2", name, *sources(folder), "-o", str(out), cwd=folder)
    return out


def _run_checker(exe: Path, *files: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(exe), *map(str, files)], capture_output=True, text=True, timeout=60, check=False
    )


def _corrupt(src: Path, dst: Path, line: int, column: str, value: str) -> None:
    """A copy of a CSV file with one field of one line (1 = the header) replaced."""
    lines = src.read_text(encoding="utf-8").splitlines()
    col = lines[0].split(",").index(column)
    fields = lines[line - 1].split(",")
    fields[col] = value
    lines[line - 1] = ",".join(fields)
    dst.write_text("\n".join(lines) + "\n", encoding="utf-8")


@needs_gcc
@pytest.mark.parametrize(("method", "real"), VARIANTS)
def test_exported_checker_passes_and_fails_on_one_corrupt_value(
    built: dict[tuple[str, str], Built], method: str, real: str, tmp_path: Path
) -> None:
    b = built[(method, real)]
    csv_file = b.folder / "rwsteer_test_vectors.csv"
    rows = read_vectors(csv_file)
    exe = _checker(b.folder, tmp_path / "check")
    proc = _run_checker(exe, csv_file)
    assert (proc.returncode, proc.stderr) == (0, ""), proc.stdout + proc.stderr
    assert proc.stdout == f"{csv_file}: {len(rows)} rows, 0 failures\n"
    # one expected voltage moved by twice its tolerance: that row, and only it, fails
    k = next(i for i, r in enumerate(rows) if r["case"] == "interior" and r["tol_u"] > 0)
    bad = tmp_path / "bad.csv"
    moved = rows[k]["u"] + 2 * rows[k]["tol_u"]
    _corrupt(csv_file, bad, k + 2, "u", format(moved, ".17g"))
    proc = _run_checker(exe, bad)
    assert proc.returncode == 1, proc.stdout
    assert f"{bad}:{k + 2}: u = " in proc.stdout and proc.stdout.endswith(" 1 failures\n")
    found = vector_mismatches(b, read_vectors(bad))
    assert len(found) == 1 and found[0].startswith(f"line {k + 2}: u = "), found
    # one status bit dropped: the clamped flag of a row below the range
    k = next(i for i, r in enumerate(rows) if r["case"] == "below_range")
    _corrupt(csv_file, bad, k + 2, "voltage_status", "0")
    proc = _run_checker(exe, bad)
    assert proc.returncode == 1 and f"{bad}:{k + 2}: voltage status 1, expected 0" in proc.stdout
    assert len(vector_mismatches(b, read_vectors(bad))) == 1
    # a file that cannot be read, or a malformed row: exit status 2
    assert _run_checker(exe, tmp_path / "missing.csv").returncode == 2
    _corrupt(csv_file, bad, 3, "u", "x")
    proc = _run_checker(exe, bad)
    assert proc.returncode == 2 and "malformed row" in proc.stderr


@needs_gcc
@pytest.mark.parametrize(("method", "real", "delay"), STEP_VARIANTS)
def test_step_vectors_replay_and_agree_with_the_reference(
    built_step: dict[tuple[str, str, int], BuiltStep],
    method: str,
    real: str,
    delay: int,
    tmp_path: Path,
) -> None:
    """Tolerances: the compiled C within the file's ``tol_u``; the file against
    DiscreteController on tables built here to 1e-12 of the scale (the same algorithm
    on the same inputs: only the rounding of two runs differs)."""
    import copy

    from rwsteer.design import DiscreteController

    b = built_step[(method, real, delay)]
    csv_file = b.folder / "rwsteer_step_vectors.csv"
    rows = read_vectors(csv_file)
    assert rows[0]["reset"] == 1 and [r["step"] for r in rows] == list(range(len(rows)))
    s = b.new_state()
    for row in rows:
        if row["reset"]:
            s = b.new_state()
        status, u = b.step(s, [row[c] for c in MEAS_COLUMNS], row["u_max"])
        assert status == row["status"] and abs(u - row["u"]) <= row["tol_u"], (row, u)
    statuses = {r["status"] for r in rows}
    assert {CLAMPED, SATURATED, NONFINITE, BAD_ARG} <= statuses | {r & 3 for r in statuses}
    assert sum(r["reset"] for r in rows) == 2
    # the reference, from the design API here; scale = the largest unsaturated voltage
    py = DiscreteController(_step_tables(method, delay))
    raws, expected = [], []
    for row in rows:
        if row["reset"]:
            py.reset()
        m = [row[c] for c in MEAS_COLUMNS]
        dry = copy.copy(py)
        dry.x = py.x.copy()
        _, raw = dry.step(m, 1e300)
        expected.append(py.step(m, row["u_max"]))
        if not expected[-1][0] & (NONFINITE | BAD_ARG):
            raws.append(abs(raw))
    scale = max(raws)
    for row, (status, u) in zip(rows, expected, strict=True):
        assert row["status"] == status and abs(row["u"] - u) <= 1e-12 * scale, (row, u)
        exact = status & (SATURATED | NONFINITE | BAD_ARG)
        tol = 0.0 if exact else VECTOR_STEP_RTOL[real] * scale
        assert row["tol_u"] == pytest.approx(tol, rel=1e-12, abs=0.0), row
    readme = (b.folder / "README.md").read_text(encoding="utf-8")
    assert f"compared to {VECTOR_STEP_RTOL[real]:g} × the largest unsaturated" in readme
    # the exported checker replays both files; one corrupt step voltage fails it
    exe = _checker(b.folder, tmp_path / "check")
    vectors = b.folder / "rwsteer_test_vectors.csv"
    proc = _run_checker(exe, vectors, csv_file)
    assert (proc.returncode, proc.stderr) == (0, ""), proc.stdout + proc.stderr
    assert proc.stdout.endswith(f"{csv_file}: {len(rows)} steps, 0 failures\n")
    k = next(i for i, r in enumerate(rows) if r["tol_u"] > 0 and i > 50)
    bad = tmp_path / "bad.csv"
    _corrupt(csv_file, bad, k + 2, "u", format(rows[k]["u"] + 2 * rows[k]["tol_u"], ".17g"))
    proc = _run_checker(exe, vectors, bad)
    assert proc.returncode == 1 and f"{bad}:{k + 2}: u = " in proc.stdout, proc.stdout
    assert proc.stdout.endswith(" 1 failures\n")


@needs_gcc
@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
@pytest.mark.skipif(shutil.which("ctest") is None, reason="ctest is not installed")
def test_ctest_runs_the_vectors_of_every_method(tmp_path: Path) -> None:
    """One parent CMake project adds an export of every method in both types (with the
    step), builds it with the exported CMakeLists.txt files and runs CTest."""
    subdirs = []
    for i, method in enumerate(METHODS):
        for real in REALS:
            prefix = f"{method.replace('-', '_')}_{real}"
            export_c(
                check_method(method),
                REF,
                tmp_path / prefix,
                speeds=SPEEDS,
                damping=FEEL_DAMPING if method == "feel-lqr" else None,
                real=_real(real),
                prefix=prefix,
                sample_time=STEP_T,
                delay=i % 2,
            )
            subdirs.append(prefix)
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(vectors LANGUAGES C)\nenable_testing()\n"
        + "".join(f"add_subdirectory({d})\n" for d in subdirs)
    )
    build = tmp_path / "build"
    for cmd in (
        ["cmake", "-S", str(tmp_path), "-B", str(build), "-DCMAKE_C_COMPILER=" + str(GCC)],
        ["cmake", "--build", str(build), "--parallel", "2"],
        ["ctest", "--output-on-failure"],
    ):
        proc = subprocess.run(
            cmd, cwd=build if cmd[0] == "ctest" else None, capture_output=True, text=True,
            check=False, timeout=600,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "warning" not in proc.stdout.lower() + proc.stderr.lower()
    assert f"100% tests passed, 0 tests failed out of {len(subdirs)}" in proc.stdout
    for d in subdirs:
        assert f"{d}_test_vectors " in proc.stdout
