"""Test vectors of an exported controller (used by :mod:`rwsteer.design.export_c`).

``NAME_test_vectors.csv`` replays ``NAME_gains`` and ``NAME_voltage``: one row per case
(speeds inside the grid, at its knots, below and above it, saturated voltages, huge,
non-finite and invalid inputs) with the inputs, the outputs the Python reference gives
and a tolerance per output. ``NAME_step_vectors.csv`` (with a sample time) replays
``NAME_step`` over a fixed sequence of samples that starts from ``NAME_reset``.

The expected values are never obtained by running the C code. The reference of
``NAME_gains`` / ``NAME_voltage`` is :class:`GainReference` below: the C algorithm
(clamping, the ``v K(v)`` interpolation of the table, or the emulation law's gain
function :func:`~rwsteer.design.emulation_gains` at the clamped speed, saturation and
the status rules) evaluated in double precision on the constants as the C file holds
them (rounded to ``float`` for a ``float`` export). The reference of ``NAME_step`` is
:class:`~rwsteer.design.DiscreteController` on the export's controller tables.

Tolerances. The inputs are written exactly (``%.17g``, rounded to the export's C type
first), so a port computes with the same inputs. A gain entry is compared to
``rtol × mag``, ``mag`` the sum of the magnitudes of the terms it is made of (for a
table ``(v_lo |K_lo| + v_hi |K_hi|) / v``; for the emulation law ``|K(d=0)| + d |∂K/∂d|``,
the law being affine in ``d``), and the voltage ``−K x`` to ``rtol Σ_j mag_j |x_j|``:
rounding in any evaluation order stays within a few ``ε mag``. A saturated voltage is
exactly ``±u_max`` and a voltage of a refused call exactly 0 (tolerance 0). The step
voltage is compared to ``rtol × max |−K x̂|`` over the sequence, since the filter carries
rounding from step to step. Inputs are chosen so that no saturation decision lies within
a tolerance of ``u_max``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from ..models.parameters import Parameters
from ._c_templates import STATUS_BITS
from .emulation import emulation_gains
from .methods import DesignResult
from .observer import ControllerTables, DiscreteController

__all__ = [
    "GAIN_RTOL",
    "STEP_COLUMNS",
    "STEP_RTOL",
    "VECTOR_COLUMNS",
    "GainReference",
    "gain_reference",
    "step_rows",
    "to_csv",
    "vector_rows",
]

FloatArray = NDArray[np.float64]

_FLAG = {name: value for name, value, _ in STATUS_BITS}
CLAMPED: Final = _FLAG["SPEED_CLAMPED"]
SATURATED: Final = _FLAG["SATURATED"]
NONFINITE: Final = _FLAG["NONFINITE"]
BAD_ARG: Final = _FLAG["BAD_ARG"]

STATES: Final = ("beta", "r", "phi_dot", "phi")

VECTOR_COLUMNS: Final = (
    "case",
    "speed",
    *STATES,
    "u_max",
    "gains_status",
    *(f"K_{s}" for s in STATES),
    *(f"tol_K_{s}" for s in STATES),
    "voltage_status",
    "u",
    "tol_u",
)
"""Columns of ``NAME_test_vectors.csv``."""

STEP_COLUMNS: Final = (
    "step",
    "reset",
    "speed",
    "yaw_rate",
    "lat_acc",
    "hw_angle",
    "hw_rate",
    "u_max",
    "status",
    "u",
    "tol_u",
)
"""Columns of ``NAME_step_vectors.csv``."""

GAIN_RTOL: Final = {"double": 1e-12, "float": 1e-5}
"""Relative tolerance of a gain entry and of the voltage, against the magnitude of
their terms. ``double``: the C code rounds each of its few operations (a table entry:
two products, a sum and a division; the voltage: four products and three sums) to
``ε = 1.1e-16`` of the terms, so any evaluation order, with or without fused
multiply-adds, stays below about ``1e-15 mag``; ``1e-12`` leaves three orders of
magnitude for that and still catches a table entry wrong in its twelfth digit.
``float``: the constants are rounded to ``float`` (``6e-8``) and the arithmetic is done
in ``float``; ``1e-5`` is about 170 ``float`` roundings."""

STEP_RTOL: Final = {"double": 1e-12, "float": 1e-4}
"""Relative tolerance of the step voltage against the largest unsaturated voltage of the
sequence. The filter carries each step's rounding into the next ones (contracted by the
observer's error dynamics), so the error of a sample is not that of one evaluation:
measured over the sequence for every method on the reference machine, it stays below
``5e-16`` of that scale in ``double`` and below ``1.5e-7`` in ``float`` (whose tables
are rounded to ``float`` as well). ``1e-12`` and ``1e-4`` leave a factor of about a
thousand for a port's evaluation order and still catch a voltage wrong in its twelfth
or fourth digit."""

_KNOTS_MAX: Final = 64
"""At most this many grid speeds (and as many cells) get rows of their own."""

_DIRECTIONS: Final = (
    (0.02, 0.1, 4.0, 1.5),
    (-0.03, 0.05, -6.0, 0.8),
    (0.01, -0.2, 2.5, -2.0),
    (-0.015, -0.08, -3.0, -1.0),
    (0.04, 0.15, 0.5, 0.5),
    (0.005, -0.12, 8.0, -0.3),
)
"""Directions of the state [rad, rad/s, rad/s, rad] the rows scale to a voltage."""

_FRACTIONS: Final = (0.5, 0.25, 0.75, 0.1, 0.9)
"""Positions of the interior speeds inside their grid cells."""


def _rounder(real: str) -> Callable[[float], float]:
    if real == "float":
        return lambda x: float(np.float32(x))
    return float


# ---------------------------------------------------------------- state feedback
@dataclass(frozen=True)
class GainReference:
    """``NAME_gains`` and ``NAME_voltage`` of an export, in Python.

    Attributes
    ----------
    real : str
        The export's C type; inputs are rounded to it by :meth:`rnd`.
    speeds : numpy.ndarray
        ``(N,)`` grid [m/s] as the C file holds it.
    table : numpy.ndarray or None
        ``(N, 4)`` gain table as the C file holds it, None for the emulation law.
    law : callable or None
        ``law(v) -> (K, mag)`` at a speed inside ``[speeds[0], speeds[-1]]`` for the
        emulation law: the gain and the magnitudes of its terms.
    """

    real: str
    speeds: FloatArray
    table: FloatArray | None
    law: Callable[[float], tuple[FloatArray, FloatArray]] | None

    def rnd(self, x: float) -> float:
        """``x`` as the C type holds it."""
        return _rounder(self.real)(x)

    def gains(self, speed: float) -> tuple[int, FloatArray, FloatArray]:
        """``(status, K, mag)`` of ``NAME_gains(speed)``; ``K`` and ``mag`` zero on
        ``NONFINITE``."""
        zero = np.zeros(4)
        if not math.isfinite(speed):
            return NONFINITE, zero, zero
        g = self.speeds
        if self.table is None:
            if self.law is None:
                raise RuntimeError("GainReference without a table or a gain law")
            status, v = 0, speed
            if v < g[0]:
                status, v = CLAMPED, float(g[0])
            elif v > g[-1]:
                status, v = CLAMPED, float(g[-1])
            K, mag = self.law(v)
            return status, K, mag
        T = self.table
        if not speed > g[0]:
            return (CLAMPED if speed < g[0] else 0), T[0].copy(), np.abs(T[0])
        if not speed < g[-1]:
            return (CLAMPED if speed > g[-1] else 0), T[-1].copy(), np.abs(T[-1])
        lo = int(np.searchsorted(g, speed, side="right")) - 1
        hi = lo + 1
        t = (speed - g[lo]) / (g[hi] - g[lo])
        K = ((1 - t) * g[lo] * T[lo] + t * g[hi] * T[hi]) / speed
        mag = (g[lo] * np.abs(T[lo]) + g[hi] * np.abs(T[hi])) / speed
        return 0, K, mag

    def voltage(
        self, speed: float, x: Sequence[float], u_max: float
    ) -> tuple[int, float, float, float]:
        """``(status, u, tol, raw)`` of ``NAME_voltage(speed, x, u_max)``: ``tol`` is the
        tolerance of ``u`` (0 where ``u`` is exact), ``raw`` the unsaturated ``−K x``
        (NaN on a refused call)."""
        xs = [float(z) for z in x]
        if not all(math.isfinite(z) for z in xs) or not math.isfinite(u_max):
            return NONFINITE, 0.0, 0.0, math.nan
        if not u_max > 0:
            return BAD_ARG, 0.0, 0.0, math.nan
        status, K, mag = self.gains(speed)
        if status & (NONFINITE | BAD_ARG):
            return status, 0.0, 0.0, math.nan
        k = [float(c) for c in K]
        with np.errstate(over="ignore", invalid="ignore"):
            raw = -(k[0] * xs[0] + k[1] * xs[1] + k[2] * xs[2] + k[3] * xs[3])
        if math.isnan(raw):
            return NONFINITE, 0.0, 0.0, raw
        if raw > u_max:
            return status | SATURATED, u_max, 0.0, raw
        if raw < -u_max:
            return status | SATURATED, -u_max, 0.0, raw
        tol = GAIN_RTOL[self.real] * float(np.dot(mag, np.abs(xs)))
        return status, raw, tol, raw


def gain_reference(result: DesignResult, real: str) -> GainReference:
    """The :class:`GainReference` of a design exported as ``real`` on its grid."""
    rnd = np.vectorize(_rounder(real), otypes=[float])
    speeds = rnd(np.asarray(result.speeds, dtype=float))
    if result.method != "emulation":
        return GainReference(real, speeds, rnd(np.asarray(result.K, dtype=float)), None)
    opts = result.options
    if result.damping is None:
        raise RuntimeError("an emulation design without its damping")
    # the constants of the C file: parameters, C_F_hat and damping in the C type
    params = result.params
    if real == "float":
        params = Parameters(**{k: float(np.float32(v)) for k, v in params.as_dict().items()})
    c_hat = float(rnd(params.C_F))
    d = float(rnd(float(result.damping[0])))
    bec = bool(opts.back_emf_compensation)
    conv = opts.convention

    def gain(v: float, damping: float) -> FloatArray:
        K: FloatArray = emulation_gains(
            params, [v], damping, C_F_hat=c_hat, back_emf_compensation=bec, convention=conv
        )[0]
        return K

    def law(v: float) -> tuple[FloatArray, FloatArray]:
        K0 = gain(v, 0.0)
        K1 = gain(v, 1.0) - K0  # the law is affine in d
        return gain(v, d), np.abs(K0) + d * np.abs(K1)

    return GainReference(real, speeds, None, law)


def _knots(n: int) -> list[int]:
    if n <= _KNOTS_MAX:
        return list(range(n))
    return sorted({round(k * (n - 1) / (_KNOTS_MAX - 1)) for k in range(_KNOTS_MAX)})


def _scaled_state(
    ref: GainReference, speed: float, direction: Sequence[float], u_max: float, target: float
) -> list[float]:
    """The direction scaled so that ``|−K x| = target × u_max`` (unscaled where the gain
    gives 0 V), rounded to the C type."""
    _, K, _ = ref.gains(speed if math.isfinite(speed) else float(ref.speeds[0]))
    raw = -float(np.dot(K, direction))
    scale = 1.0 if raw == 0.0 else target * u_max / abs(raw)
    if target < 1.0:
        scale = min(scale, 1.0)
    return [ref.rnd(c * scale) for c in direction]


def vector_rows(ref: GainReference, u_max: float) -> list[tuple[object, ...]]:
    """The rows of ``NAME_test_vectors.csv`` (:data:`VECTOR_COLUMNS`) for a supply
    ``u_max`` [V]."""
    g = ref.speeds
    rnd = ref.rnd
    um = rnd(u_max)
    cases: list[tuple[str, float, list[float], float]] = []
    n_dir = len(_DIRECTIONS)

    def state(speed: float, k: int, target: float, u: float = um) -> list[float]:
        return _scaled_state(ref, speed, _DIRECTIONS[k % n_dir], u, target)

    for k in _knots(g.size):
        cases.append(("knot", float(g[k]), state(float(g[k]), k, 0.4), um))
    for j, k in enumerate(_knots(g.size - 1)):
        f = _FRACTIONS[j % len(_FRACTIONS)]
        s = rnd(float(g[k] + f * (g[k + 1] - g[k])))
        if g[k] < s < g[k + 1]:
            cases.append(("interior", s, state(s, k + 1, 0.4), um))
    step = float(g[-1] - g[-2])
    below = [rnd(0.5 * float(g[0])), 0.0, rnd(-float(g[0]) - 1.0)]
    above = [rnd(float(g[-1]) + 0.5 * step), rnd(2.0 * float(g[-1])), rnd(1e4)]
    for k, s in enumerate(below):
        cases.append(("below_range", s, state(s, k, 0.4), um))
    for k, s in enumerate(above):
        cases.append(("above_range", s, state(s, k + 3, 0.4), um))
    half = rnd(0.5 * u_max)
    mid = rnd(float(0.5 * (g[0] + g[-1])))
    for k, s in enumerate([float(g[0]), mid, float(g[-1])]):
        for sign in (1.0, -1.0):
            x = [sign * c for c in state(s, k, 3.0, half)]
            cases.append(("saturated", s, x, half))
    cases.append(("saturated_below_range", below[0], state(below[0], 1, 3.0), um))
    cases.append(("saturated_above_range", above[1], state(above[1], 2, 3.0), um))
    huge = rnd(1e38 if ref.real == "float" else 1e300)
    _, K_mid, _ = ref.gains(mid)
    for rank, sign in ((-1, 1.0), (-2, -1.0)):  # on the largest and the second gain entry
        x_huge = [0.0] * 4
        x_huge[int(np.argsort(np.abs(K_mid))[rank])] = sign * huge
        cases.append(("huge_state", mid, x_huge, um))
    x_mid = state(mid, 0, 0.4)
    for s in (math.nan, math.inf, -math.inf):
        cases.append(("nonfinite_speed", s, x_mid, um))
    for j in range(4):
        x = list(x_mid)
        x[j] = math.nan
        cases.append(("nonfinite_state", mid, x, um))
    for j, bad in ((2, math.inf), (3, -math.inf)):
        x = list(x_mid)
        x[j] = bad
        cases.append(("nonfinite_state", mid, x, um))
    for bad in (math.nan, math.inf):
        cases.append(("nonfinite_u_max", mid, x_mid, bad))
    for bad in (0.0, -1.0):
        cases.append(("bad_u_max", mid, x_mid, bad))
    cases.append(("bad_u_max_nan_speed", math.nan, x_mid, 0.0))
    cases.append(("nonfinite_state_bad_u_max", mid, [math.nan, *x_mid[1:]], -1.0))

    rows: list[tuple[object, ...]] = []
    for name, speed, x, u_lim in cases:
        g_status, K, mag = ref.gains(speed)
        v_status, u, tol, raw = ref.voltage(speed, x, u_lim)
        if math.isfinite(raw):
            # the rows are built with |-K x| at 0.4 or 3 times u_max: far from it
            spread = GAIN_RTOL[ref.real] * float(np.dot(mag, np.abs(x)))
            if abs(abs(raw) - u_lim) <= 10.0 * spread:
                raise RuntimeError(f"test vector {name!r}: -K x = {raw!r} V is at u_max")
        tol_K = GAIN_RTOL[ref.real] * mag
        rows.append((name, speed, *x, u_lim, g_status, *K, *tol_K, v_status, u, tol))
    return rows


# ---------------------------------------------------------------- the step
_STEPS: Final = 100
"""Length of the step sequence."""


def _measurement(k: int) -> list[float]:
    """A smooth sample of a gentle left turn [rad/s, m/s², rad, rad/s] at step ``k``."""
    return [
        0.05 + 0.03 * math.sin(0.21 * k),
        0.6 + 0.4 * math.sin(0.21 * k + 0.5),
        0.15 + 0.05 * math.sin(0.13 * k),
        0.1 * math.cos(0.13 * k),
    ]


def _sequence(grid: FloatArray) -> list[tuple[int, list[float], str]]:
    """``(reset, [speed, y...], kind)`` of each step; ``kind`` sets ``u_max``:
    ``"normal"``, ``"saturate"`` or a fixed bad value ``"nan"``, ``"inf"``, ``"zero"``,
    ``"negative"``."""
    cell = (grid.size - 2) // 2
    v_mid = float(0.5 * (grid[cell] + grid[cell + 1]))  # inside a grid cell
    below = 0.5 * float(grid[0])
    above = float(grid[-1]) + 1.0
    out: list[tuple[int, list[float], str]] = []
    for k in range(_STEPS):
        reset = 1 if k in (0, 86) else 0
        y = _measurement(k)
        kind = "normal"
        if k < 30 or k >= 86:
            speed = v_mid
        elif k < 40:
            speed = below
        elif k < 50:
            speed = above
        elif k < 70:
            speed = float(grid[0] + (grid[-1] - grid[0]) * (k - 50) / 19)
            if k == 69:
                speed = float(grid[-1])
        else:
            speed = v_mid
            if k == 70:
                y[0] = math.nan
            elif k == 71:
                y[1] = math.inf
            elif k == 72:
                y[2] = -math.inf
            elif k == 73:
                kind = "nan"
            elif k == 74:
                kind = "zero"
            elif k == 75:
                kind = "negative"
            elif k == 76:
                kind = "inf"
            else:  # 77..85: a hand-wheel angle of one radian, saturated voltages
                y = [0.3, 3.0, 1.0, 0.0]
                kind = "saturate"
        out.append((reset, [speed, *y], kind))
    return out


def step_rows(tables: ControllerTables, real: str, u_max: float) -> list[tuple[object, ...]]:
    """The rows of ``NAME_step_vectors.csv`` (:data:`STEP_COLUMNS`): the fixed sequence
    through :class:`~rwsteer.design.DiscreteController` for a supply ``u_max`` [V].

    Steps 0–29 at a speed inside the grid, 30–39 below it, 40–49 above it (clamped),
    50–69 from the lowest to the highest grid speed, 70–72 a NaN or infinite
    measurement, 73–76 a NaN, zero, negative and infinite ``u_max``, 77–85 a large
    hand-wheel angle with ``u_max`` a third of the unsaturated voltage, and from step 86
    a reset and the first speed again. A normal step's ``u_max`` is the supply, or 4
    times the voltage where the voltage is within 25 % of the supply; if a saturation
    decision is still not clear of the tolerance, the sequence is rebuilt without that
    saturation (``u_max`` 1e9).
    """
    rnd = _rounder(real)
    seq = [(reset, [rnd(z) for z in m], kind) for reset, m, kind in _sequence(tables.speeds)]
    unsaturated: set[int] = set()
    for _ in range(len(seq) + 1):
        rows, bad = _run(tables, seq, real, rnd(u_max), unsaturated)
        if not bad:
            return rows
        unsaturated |= bad
    raise RuntimeError("step vectors: no sequence with clear saturation decisions")


def _run(
    tables: ControllerTables,
    seq: Sequence[tuple[int, list[float], str]],
    real: str,
    supply: float,
    unsaturated: set[int],
) -> tuple[list[tuple[object, ...]], set[int]]:
    """The sequence through the reference: the rows and the steps whose saturation
    decision is not clear of the tolerance."""
    rnd = _rounder(real)
    ctrl = DiscreteController(tables)
    fixed = {"nan": math.nan, "inf": math.inf, "zero": 0.0, "negative": -1.0}
    records = []
    for k, (reset, m, kind) in enumerate(seq):
        if reset:
            ctrl.reset()
        raw = math.nan
        if kind in fixed:
            u_lim = fixed[kind]
        else:
            dry = copy.copy(ctrl)  # step() rebinds its arrays: the copy leaves ctrl alone
            st, raw = dry.step(m, 1e300)
            if st & (NONFINITE | BAD_ARG):
                raw = math.nan
            if not math.isfinite(raw):  # a refused sample: u_max does not matter
                u_lim = supply
            elif k in unsaturated:
                u_lim = 1e9
            elif kind == "saturate":
                u_lim = rnd(abs(raw) / 3.0) if abs(raw) > 0 else 1e9
            elif abs(abs(raw) - supply) < 0.25 * max(abs(raw), supply):
                u_lim = rnd(4.0 * max(abs(raw), supply))
            else:
                u_lim = supply
        status, u = ctrl.step(m, u_lim)
        records.append((k, reset, m, u_lim, status, u, raw))
    finite = [abs(r[6]) for r in records if math.isfinite(r[6])]
    scale = max(finite) if finite else 0.0
    tol = STEP_RTOL[real] * scale
    rows: list[tuple[object, ...]] = []
    bad: set[int] = set()
    for k, reset, m, u_lim, status, u, raw in records:
        exact = status & (SATURATED | NONFINITE | BAD_ARG)
        if math.isfinite(raw) and abs(abs(raw) - u_lim) <= 10.0 * tol:
            bad.add(k)
        rows.append((k, reset, *m, u_lim, status, u, 0.0 if exact else tol))
    return rows, bad


# ---------------------------------------------------------------- CSV
def _cell(value: object) -> str:
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return format(float(value), ".17g")
    return str(value)


def to_csv(columns: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """CSV text: a header line, then one line per row; floats as ``%.17g`` (they read
    back exactly, ``nan``, ``inf`` and ``-inf`` as ``strtod`` reads them), LF line ends."""
    lines = [",".join(columns)]
    lines += [",".join(_cell(v) for v in row) for row in rows]
    return "\n".join(lines) + "\n"
