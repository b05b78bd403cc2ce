"""Shared argument checks that raise :class:`~rwsteer.errors.ParameterError`.

One implementation of the checks every layer needs (``models``, ``design``,
``studies``): a real scalar, a scalar in a range (positive, non-negative, an
interval), an integer, a boolean flag, a finite array (of a shape), the entries of
an array in a range, an instance of a class, and the size of a speed grid against the
limits of :data:`STUDY_GRID`, :data:`SPEED_GRID` and :data:`EXPORT_GRID` (the one place
where those limits and their memory models are defined). This module imports nothing of
rwsteer but :mod:`rwsteer.errors`, so any module can use it without an import cycle.

It also holds the admissible range of every numeric input that enters the numerics
besides the machine parameters (those are the fields of
:class:`rwsteer.models.Parameters`): :data:`INPUT_RANGES`, one :class:`Range` per
quantity (speed, synthetic damping, LQR weight, pole-region limits, step torque),
checked by :func:`in_range`. Every command and API function checks these quantities
through it, so an edge value is refused with the same one-line message everywhere,
and :func:`finite_result` is the last guard on the computed numbers.

Every message names the argument, shows the offending value and says what is
allowed, with the unit where the quantity has one, e.g.

* ``rho = 'a' has type str, not a real number; allowed: finite, > 0 [1/V^2]``
* ``rho = -1.0 1/V^2 is not allowed; allowed: finite, > 0``
* ``beta = nan is not finite; allowed: |angle| < pi/2 [rad]``
* ``params = {'m': 1.0} has type dict; expected a rwsteer Parameters instance``

Booleans are never accepted as numbers (``True`` is an ``int`` to Python, but a
flag passed where a stiffness belongs is a mistake); numpy scalars are accepted
wherever the Python type is.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final, TypeGuard, TypeVar

import numpy as np
from numpy.typing import NDArray

from .errors import NumericalError, ParameterError

__all__ = [
    "C_TABLE_BYTES_PER_POINT",
    "EXPORT_GRID",
    "INPUT_RANGES",
    "MEMORY_BUDGET",
    "SPEED_GRID",
    "STUDY_GRID",
    "GridLimit",
    "Range",
    "bounded",
    "coarser_step",
    "finite_array",
    "finite_result",
    "flag",
    "grid_points",
    "in_range",
    "in_range_entries",
    "instance",
    "integer",
    "nonnegative",
    "nonnegative_entries",
    "positive",
    "real",
]

T = TypeVar("T")
FloatArray = NDArray[np.float64]


def _is_real_number(value: object) -> TypeGuard[int | float | np.integer[Any] | np.floating[Any]]:
    if isinstance(value, bool | np.bool_):
        return False
    return isinstance(value, int | float | np.integer | np.floating)


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def real(
    name: str,
    value: object,
    *,
    unit: str = "",
    allowed: str | None = None,
    finite: bool = True,
) -> float:
    """``value`` as a float, or :class:`ParameterError` naming ``name``.

    Parameters
    ----------
    name
        Argument name for the message (e.g. ``"C_F_hat"``, ``"region decay"``).
    value
        Candidate: a Python or numpy integer or float (never a boolean, a string or a
        complex number).
    unit
        SI unit of the quantity for the message (``""`` for dimensionless).
    allowed
        What is allowed, for the message; ``"a finite real number"`` (or ``"a real
        number"`` with ``finite=False``) when omitted.
    finite
        Refuse NaN and ±inf (default). With ``False`` they pass, for callers that
        accept an infinite value or check the range themselves.

    Returns
    -------
    float
        The value [``unit``].

    Raises
    ------
    ParameterError
        Not a real number, or not finite when ``finite`` is set.
    """
    rule = (
        allowed if allowed is not None else ("a finite real number" if finite else "a real number")
    )
    if not _is_real_number(value):
        raise ParameterError(
            f"{name} = {value!r} has type {type(value).__name__}, not a real number; "
            f"allowed: {rule}{_unit(unit)}"
        )
    x = float(value)
    if finite and not math.isfinite(x):
        raise ParameterError(f"{name} = {x!r} is not finite; allowed: {rule}{_unit(unit)}")
    return x


def _interval_text(low: float, high: float, low_inclusive: bool, high_inclusive: bool) -> str:
    if math.isinf(high) and high > 0:
        return (">= " if low_inclusive else "> ") + f"{low:g}"
    if math.isinf(low) and low < 0:
        return ("<= " if high_inclusive else "< ") + f"{high:g}"
    left = "[" if low_inclusive else "("
    right = "]" if high_inclusive else ")"
    return f"in {left}{low:g}, {high:g}{right}"


@dataclass(frozen=True, slots=True)
class Range:
    """Admissible interval of one numeric quantity, its unit and why it ends there.

    Attributes
    ----------
    low, high : float
        Interval ends [``unit``]; an infinite end leaves that side open.
    unit : str
        SI unit (``""`` for dimensionless).
    meaning : str
        What the quantity is, for messages and the documentation.
    limits : str
        Why the range ends where it does: what lies beyond it physically and what the
        numerics would do there.
    low_inclusive, high_inclusive : bool
        Whether the ends themselves are admissible.
    """

    low: float
    high: float
    unit: str
    meaning: str
    limits: str
    low_inclusive: bool = True
    high_inclusive: bool = True

    def allowed(self) -> str:
        """The interval as text, e.g. ``'in [0.01, 100]'`` or ``'>= 0'``."""
        return _interval_text(self.low, self.high, self.low_inclusive, self.high_inclusive)

    def contains(self, x: float) -> bool:
        """True when ``x`` lies in the interval (False for NaN)."""
        low_ok = x >= self.low if self.low_inclusive else x > self.low
        high_ok = x <= self.high if self.high_inclusive else x < self.high
        return bool(low_ok and high_ok)

    def check(self, name: str, value: object) -> float:
        """``value`` as a float, or :class:`ParameterError` naming ``name``, the value,
        the interval and the meaning.

        Raises
        ------
        ParameterError
            Not a real number, not finite, or outside the interval.
        """
        return bounded(
            name,
            value,
            low=self.low,
            high=self.high,
            low_inclusive=self.low_inclusive,
            high_inclusive=self.high_inclusive,
            unit=self.unit,
            meaning=self.meaning,
        )


_SPEED_LIMITS = (
    "creeping (1 cm/s) to 360 km/h; machines of this class travel at up to about 15 m/s. "
    "The single-track model divides by v and v^2: at 0.01 m/s its chassis entries reach "
    "(C_F + C_R)/(m v) = 2e8 1/s on the lightest machine with the stiffest tyres, and at "
    "1e-200 m/s they overflow to inf; below walking pace the linear model is not valid "
    "anyway"
)

INPUT_RANGES: Final[Mapping[str, Range]] = MappingProxyType(
    {
        "speed": Range(
            low=0.01,
            high=100.0,
            unit="m/s",
            meaning="forward speed",
            limits=_SPEED_LIMITS,
        ),
        "damping": Range(
            low=0.0,
            high=1e4,
            unit="N m s/rad",
            meaning="synthetic viscous friction at the hand wheel",
            limits=(
                "1e4 N m s/rad asks for 10 kN m at the hand wheel at 1 rad/s, far beyond "
                "any haptic unit (the reference's back-EMF damping is 2.2); the closed "
                "loop then has a pole near -d / J of at most -1e7 1/s, while a damping of "
                "1e308 overflows the closed-loop matrix"
            ),
        ),
        "rho": Range(
            low=1e-9,
            high=1e9,
            unit="1/V^2",
            meaning="feel-lqr weight on the voltage deviation from the emulation law",
            limits=(
                "the default 1/U_max^2 lies in [1e-6, 1]; at 1e-9 the reference's gains "
                "reach 2e3 V per state unit (a cheap-control design that ignores the "
                "feel) and near 1e-30 the Riccati solution fails its residual check; "
                "above 1e9 the design is the emulation law to rounding"
            ),
        ),
        "region decay": Range(
            low=0.0,
            high=1e4,
            unit="1/s",
            meaning="minimum decay rate of the pole region",
            limits=(
                "a decay of 1e4 1/s (a time constant of 0.1 ms) is faster than any "
                "mechanical mode of the machine can be made; larger values only make "
                "every region test fail"
            ),
        ),
        "region damping_ratio": Range(
            low=0.0,
            high=1.0,
            unit="",
            meaning="minimum damping ratio of the pole region",
            limits="a damping ratio of 1 or more admits only the real axis: no region",
            high_inclusive=False,
        ),
        "region frequency": Range(
            low=1e-3,
            high=1e9,
            unit="rad/s",
            meaning="maximum natural frequency of the pole region",
            limits=(
                "1e9 rad/s is far above every pole of a plausible machine (the "
                "reference's fastest is 4e3 rad/s, at 0.01 m/s): beyond it, use inf; "
                "below 1e-3 rad/s no closed loop that moves the machine fits"
            ),
        ),
        "step_torque": Range(
            low=1e-3,
            high=1e3,
            unit="N m",
            meaning="hand-wheel torque step of the response metrics",
            limits=(
                "drivers apply 1-20 N m; the responses are linear in the step, so the "
                "range only keeps the effort numbers of the report finite"
            ),
        ),
    }
)
"""Admissible range of every numeric input besides the machine parameters (read-only).

The machine parameters have theirs in :class:`rwsteer.models.Parameters` (see
:func:`rwsteer.models.parameter_specs`); ``docs/reference-vehicle.md`` shows both in
one table generated by ``tools/vehicle_table.py``.
"""


def in_range(key: str, value: object, *, name: str | None = None) -> float:
    """Check ``value`` against :data:`INPUT_RANGES` ``[key]``.

    Parameters
    ----------
    key
        A key of :data:`INPUT_RANGES` (``"speed"``, ``"damping"``, ...).
    value
        Candidate.
    name
        Argument name for the message; ``key`` when omitted (e.g. ``"speed[3]"``).

    Returns
    -------
    float
        The value [unit of the range].

    Raises
    ------
    ParameterError
        Not a real number, not finite, or outside the range.
    """
    return INPUT_RANGES[key].check(key if name is None else name, value)


def in_range_entries(
    key: str, values: FloatArray, *, name: str | None = None, indexed: bool = True
) -> FloatArray:
    """Check every entry of a float array against :data:`INPUT_RANGES` ``[key]``.

    The message shows the first offending entry as :func:`in_range` would show a
    scalar, named ``name[k]`` (``name`` alone when ``indexed`` is false or the array
    has one entry).

    Returns
    -------
    numpy.ndarray
        ``values`` itself.

    Raises
    ------
    ParameterError
        Some entry is NaN, infinite or outside the range.
    """
    r = INPUT_RANGES[key]
    ok = np.isfinite(values)
    ok &= (values >= r.low) if r.low_inclusive else (values > r.low)
    ok &= (values <= r.high) if r.high_inclusive else (values < r.high)
    if not ok.all():
        k = int(np.argmin(ok.ravel()))
        label = key if name is None else name
        r.check(f"{label}[{k}]" if indexed and values.size > 1 else label, float(values.ravel()[k]))
    return values


def finite_result(what: str, value: object, *, where: str, cause: str = "") -> None:
    """The last guard on computed numbers: raise :class:`NumericalError` unless finite.

    Parameters
    ----------
    what
        What was computed, e.g. ``"closed-loop matrix A_cl"`` or ``"gain K"``.
    value
        The computed array (real or complex, any shape); the first axis is the operating
        point when ``where`` names several.
    where
        The operating point(s) and inputs, for the message (e.g. ``"speed 10 m/s, method
        emulation"``).
    cause
        Extra explanation appended to the message (e.g. the parameters involved).

    Raises
    ------
    NumericalError
        Some entry is NaN or infinite; the message names ``what``, the entry, ``where``
        and ``cause``.
    """
    arr = np.asarray(value)
    if arr.dtype.kind not in "fc" or bool(np.all(np.isfinite(arr))):
        return
    bad = np.argwhere(~np.isfinite(arr))[0]
    index = f"[{', '.join(str(int(i)) for i in bad)}]" if arr.ndim else ""
    entry = arr[tuple(bad)]
    shown = repr(complex(entry)) if arr.dtype.kind == "c" else repr(float(entry))
    extra = f"; {cause}" if cause else ""
    raise NumericalError(
        f"{what}{index} = {shown} is not finite at {where}: the inputs are admissible "
        f"one by one but their combination is beyond double precision{extra}"
    )


def bounded(
    name: str,
    value: object,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_inclusive: bool = False,
    high_inclusive: bool = False,
    unit: str = "",
    meaning: str | None = None,
) -> float:
    """A finite real number in an interval, or :class:`ParameterError` naming ``name``.

    Parameters
    ----------
    name, value, unit
        As for :func:`real`.
    low, high
        Interval ends [``unit``]; infinite ends leave that side open.
    low_inclusive, high_inclusive
        Whether the ends themselves are allowed.
    meaning
        What the quantity is, appended to the range message in parentheses (e.g.
        ``"synthetic viscous friction at the hand wheel"``).

    Returns
    -------
    float
        The value [``unit``].

    Raises
    ------
    ParameterError
        Not a real number, not finite, or outside the interval.
    """
    rule = "finite, " + _interval_text(low, high, low_inclusive, high_inclusive)
    x = real(name, value, unit=unit, allowed=rule)
    low_ok = x >= low if low_inclusive else x > low
    high_ok = x <= high if high_inclusive else x < high
    if not (low_ok and high_ok):
        shown = f"{x!r} {unit}" if unit else f"{x!r}"
        about = f" ({meaning})" if meaning else ""
        raise ParameterError(f"{name} = {shown} is not allowed; allowed: {rule}{about}")
    return x


def positive(name: str, value: object, unit: str = "", *, meaning: str | None = None) -> float:
    """A finite real number ``> 0`` [``unit``]; see :func:`bounded`."""
    return bounded(name, value, low=0.0, unit=unit, meaning=meaning)


def nonnegative(name: str, value: object, unit: str = "", *, meaning: str | None = None) -> float:
    """A finite real number ``>= 0`` [``unit``]; see :func:`bounded`."""
    return bounded(name, value, low=0.0, low_inclusive=True, unit=unit, meaning=meaning)


def integer(
    name: str,
    value: object,
    *,
    minimum: int | None = None,
    maximum: int | None = None,
) -> int:
    """A Python or numpy integer (not a boolean) in ``[minimum, maximum]``.

    Parameters
    ----------
    name
        Argument name for the message.
    value
        Candidate.
    minimum, maximum
        Inclusive bounds; ``None`` leaves that side open.

    Returns
    -------
    int

    Raises
    ------
    ParameterError
        Not an integer, or out of range.
    """
    if minimum is not None and maximum is not None:
        rule = f"{minimum} .. {maximum}"
    elif minimum is not None:
        rule = f"an integer >= {minimum}"
    elif maximum is not None:
        rule = f"an integer <= {maximum}"
    else:
        rule = "an integer"
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ParameterError(f"{name} = {value!r} is not an integer; allowed: {rule}")
    k = int(value)
    if (minimum is not None and k < minimum) or (maximum is not None and k > maximum):
        raise ParameterError(f"{name} = {k!r} is not allowed; allowed: {rule}")
    return k


def flag(name: str, value: object) -> bool:
    """A boolean (``True`` or ``False``, also numpy's), never a truthy stand-in.

    Raises
    ------
    ParameterError
        Anything that is not a boolean (``0``, ``"yes"``, ``None``, ...).
    """
    if not isinstance(value, bool | np.bool_):
        raise ParameterError(f"{name} = {value!r}; allowed: True or False")
    return bool(value)


def finite_array(
    name: str, value: object, *, shape: tuple[int | None, ...] | None = None
) -> FloatArray:
    """``value`` as a float array with finite entries (and a given shape).

    Parameters
    ----------
    name
        Argument name for the message.
    value
        Anything :func:`numpy.array` turns into real numbers (booleans count as 0/1,
        as numpy converts them).
    shape
        Required shape; ``None`` entries match any length (``(None, 4)``: any number
        of rows of four). Any shape when omitted.

    Returns
    -------
    numpy.ndarray
        A new float array.

    Raises
    ------
    ParameterError
        Not real numbers, the wrong shape, or a non-finite entry (the message names
        the index of the first one).
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not an array of real numbers") from None
    if shape is not None:
        fits = arr.ndim == len(shape) and all(
            want is None or got == want for got, want in zip(arr.shape, shape, strict=True)
        )
        if not fits:
            text = "(" + ", ".join("any" if s is None else str(s) for s in shape)
            text += ",)" if len(shape) == 1 else ")"
            raise ParameterError(f"{name} has shape {arr.shape}; allowed: {text}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        where = f"[{', '.join(str(int(i)) for i in bad)}]" if arr.ndim else ""
        raise ParameterError(
            f"{name}{where} = {float(arr[tuple(bad)])!r} is not finite; "
            "allowed: finite real entries"
        )
    return arr


def nonnegative_entries(
    name: str, values: FloatArray, unit: str = "", *, meaning: str | None = None
) -> FloatArray:
    """Check that every entry of a float array is finite and ``>= 0``.

    The message shows the first offending entry as :func:`nonnegative` would show a
    scalar.

    Parameters
    ----------
    name, unit, meaning
        As for :func:`bounded`.
    values
        Float array of any shape [``unit``].

    Returns
    -------
    numpy.ndarray
        ``values`` itself.

    Raises
    ------
    ParameterError
        Some entry is NaN, infinite or negative.
    """
    bad = ~np.isfinite(values) | (values < 0)
    if bad.any():
        k = int(np.argmax(bad))
        nonnegative(name, float(values.ravel()[k]), unit, meaning=meaning)
    return values


def _describe(cls: type) -> str:
    owner = "rwsteer " if cls.__module__.split(".")[0] == "rwsteer" else ""
    return f"a {owner}{cls.__name__} instance"


def instance(name: str, value: object, cls: type[T], *, what: str | None = None) -> T:
    """``value`` itself if it is an instance of ``cls``, else :class:`ParameterError`.

    Parameters
    ----------
    name
        Argument name for the message.
    value
        Candidate.
    cls
        Required class (e.g. :class:`rwsteer.models.Parameters`).
    what
        Description of what is expected; ``"a rwsteer <Class> instance"`` (or ``"a
        <Class> instance"`` for a class from outside rwsteer) when omitted.

    Returns
    -------
    object
        ``value``, typed as ``cls``.

    Raises
    ------
    ParameterError
        ``value`` is not an instance of ``cls``; the message shows its type.
    """
    if not isinstance(value, cls):
        raise ParameterError(
            f"{name} = {value!r} has type {type(value).__name__}; expected {what or _describe(cls)}"
        )
    return value


# ------------------------------------------------------------------ speed grids
MEMORY_BUDGET: Final = 800_000_000
"""Peak resident memory [bytes] (800 MB) that no accepted input of a command may reach.

Each grid limit below is chosen so that its memory model at the limit stays at or below
500 MB (5/8 of the budget), leaving room for machines whose allocator or BLAS keeps more
memory than the one measured."""


@dataclass(frozen=True)
class GridLimit:
    """The largest speed grid of one kind of computation and its peak-memory model.

    The peak resident memory of the computation on an ``N``-point grid is modelled as
    ``base_bytes + N * bytes_per_point``: a straight line laid above peaks measured
    with ``/usr/bin/time -v`` on Linux (CPython 3.11, numpy with OpenBLAS). Grids
    larger than ``max_points`` are refused before any work by :func:`grid_points`.

    Attributes
    ----------
    what : str
        The commands and functions the limit applies to, for the message.
    max_points : int
        Largest number of grid points accepted.
    base_bytes : float
        Peak memory on a grid of a few points (interpreter, libraries) [bytes].
    bytes_per_point : float
        Growth of the peak per grid point [bytes].
    """

    what: str
    max_points: int
    base_bytes: float
    bytes_per_point: float

    def estimate(self, n: int) -> float:
        """Estimated peak memory [bytes] of the computation on an ``n``-point grid."""
        return self.base_bytes + n * self.bytes_per_point


STUDY_GRID: Final = GridLimit(
    what="rwsteer study and speed_sweep()",
    max_points=10_000,
    base_bytes=320e6,
    bytes_per_point=17e3,
)
"""Speed grid of :func:`rwsteer.studies.speed_sweep` and ``rwsteer study``: at most
10 000 speeds (1 to 40 m/s in steps of 0.0039 m/s; the default grid has 391).

Measured peaks of ``rwsteer study`` with six designs and ``--formats png,svg,pdf`` (the
most demanding output): 219 MB at 391 speeds, 266 MB at 3 901, 311 MB at 7 801 and
479 MB at 20 000; with PNG only 129, 169, 216 and 392 MB, and 616 MB at 39 001. With
seven designs (``feel-emulation`` added) and the weave metrics: 261 MB at 1 201 and
280 MB at 2 401 speeds (302 MB at 1 201 by the test's VmHWM with the sampled-data
metrics, 303 MB with the manoeuvre servo-bandwidth metrics as well). Each design adds
about a sixth to the per-speed part. With eight designs (``feel-optimal`` added): 329 MB
at 1 201 and 352 MB at 2 401 by the test's VmHWM (282 and 292 MB without it). The model
(320 MB + 17 kB per speed) lies above each of them and gives 490 MB at the limit, within
5/8 of the budget. A study of 10 000 speeds takes a few minutes."""

SPEED_GRID: Final = GridLimit(
    what="rwsteer design, linearize, certify and design()",
    max_points=20_000,
    base_bytes=120e6,
    bytes_per_point=15e3,
)
"""Speed grid of :func:`rwsteer.design.design` and of ``rwsteer design``, ``rwsteer
linearize`` and ``rwsteer certify`` (each prints one row per speed): at most 20 000
speeds.

The most demanding of them, ``rwsteer design --method feel-lqr --full --json``, peaked at
108 MB on 3 901 speeds, 370 MB on 20 000 and 5.7 GB on 390 001 (14.6 kB per speed); the
table output of ``design`` needs 4.5 kB per speed and ``linearize --json`` 6.2 kB. The
model (120 MB + 15 kB per speed) gives 420 MB at the limit."""

EXPORT_GRID: Final = GridLimit(
    what="rwsteer export-c and export_c()",
    max_points=2_000,
    base_bytes=70e6,
    bytes_per_point=5e3,
)
"""Speed grid of :func:`rwsteer.design.export_c` and ``rwsteer export-c``: at most 2 000
points (1 to 40 m/s in steps of 0.02 m/s; the default grid has 59).

For the table designs the grid is the gain table stored in the ECU's flash (five
numbers per point, 80 kB in double at the limit): a table of more than a few thousand
points is a mistake, not a finer controller, and writes a ``.c`` file of
:data:`C_TABLE_BYTES_PER_POINT` bytes per point. For the emulation law the grid only
sets the valid speed range and the speeds of the closed-loop check in ``README.md``.
Memory is not the binding constraint: 77 MB were measured at 3 901 points."""

C_TABLE_BYTES_PER_POINT: Final = 190
"""Growth of the exported ``.c`` file per gain-table point [bytes], rounded up from the
largest measured: on 2 000 speeds of ``numpy.linspace(1, 30, 2000)`` (17 significant
digits each) 141 bytes for ``lqr`` and 182 for ``optimal-damping`` and ``feel-lqr``,
whose rows also carry the damping as a comment (102 to 144 with ``real="float"``)."""

_STEP_MANTISSAS: Final = (1.0, 2.0, 2.5, 5.0)


def _grid_count(start: float, stop: float, step: float) -> int:
    """Points of the inclusive grid ``start, start + step, ... <= stop`` (``STOP`` counts
    when it lies within 1e-9 of a step), as ``rwsteer --speeds START:STOP:STEP`` builds it."""
    return math.floor((stop - start) / step + 1e-9) + 1


def coarser_step(start: float, stop: float, max_points: int) -> float:
    """The smallest round step (1, 2, 2.5 or 5 times a power of ten) [m/s] whose grid
    from ``start`` to ``stop`` has at most ``max_points`` points."""
    raw = (stop - start) / max(max_points - 1, 1)
    exponent = math.floor(math.log10(raw))
    while True:
        for mantissa in _STEP_MANTISSAS:
            step = float(f"{mantissa}e{exponent}")
            if step >= raw and _grid_count(start, stop, step) <= max_points:
                return step
        exponent += 1


def _size_text(nbytes: float) -> str:
    """``nbytes`` in decimal units with two or three significant digits (``'490 MB'``)."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if nbytes >= scale:
            x = nbytes / scale
            return f"{x:.1f} {unit}" if x < 10 else f"{x:.0f} {unit}"
    return f"{nbytes:.0f} B"


def grid_points(
    name: str,
    n: int | float,
    limit: GridLimit,
    *,
    span: tuple[float, float] | None = None,
    table_file: str | None = None,
) -> int:
    """``n`` if a speed grid of ``n`` points is within ``limit``, else :class:`ParameterError`.

    Call it before building anything of the grid's size: the message names the
    parameter, the number of points, the limit and the estimated peak memory (and,
    for an exported gain table, the size of the ``.c`` file), and suggests a coarser
    grid, e.g.

    ``speeds: 390001 points; allowed: at most 20000 for rwsteer study and speed_sweep()
    (estimated peak memory 5.3 GB; 490 MB at the limit, budget 800 MB); use a coarser
    grid: from 1 to 40 m/s a step of at least 0.002 m/s (19501 points)``

    Parameters
    ----------
    name
        The parameter for the message (``"speeds"``, ``"--speeds '1:40:0.0001'"``).
    n
        Number of grid points; a float (an infinite count from a vanishing step) is
        accepted and refused when it exceeds the limit.
    limit
        :data:`STUDY_GRID`, :data:`SPEED_GRID` or :data:`EXPORT_GRID`.
    span
        First and last speed [m/s], for the suggested step.
    table_file
        Name of the ``.c`` file that would hold the gain table (its estimated size,
        :data:`C_TABLE_BYTES_PER_POINT` per point, is then part of the message).

    Returns
    -------
    int
        ``n``.

    Raises
    ------
    ParameterError
        More than ``limit.max_points`` points.
    """
    if n <= limit.max_points:
        return int(n)
    count = f"{int(n)}" if math.isfinite(n) else "infinitely many"
    memory = (
        f"estimated peak memory {_size_text(limit.estimate(int(n)))}"
        if math.isfinite(n)
        else "unbounded memory"
    )
    at_limit = _size_text(limit.estimate(limit.max_points))
    parts = [
        f"{name}: {count} points; allowed: at most {limit.max_points} for {limit.what} "
        f"({memory}; {at_limit} at the limit, budget {_size_text(MEMORY_BUDGET)})"
    ]
    if table_file is not None and math.isfinite(n):
        parts.append(
            f"the gain table would make {table_file} about "
            f"{_size_text(n * C_TABLE_BYTES_PER_POINT)} "
            f"(about {_size_text(limit.max_points * C_TABLE_BYTES_PER_POINT)} at the limit)"
        )
    advice = "use a coarser grid"
    if span is not None and span[1] > span[0]:
        start, stop = span
        step = coarser_step(start, stop, limit.max_points)
        advice += (
            f": from {start:g} to {stop:g} m/s a step of at least {step:g} m/s "
            f"({_grid_count(start, stop, step)} points)"
        )
    parts.append(advice)
    raise ParameterError("; ".join(parts))
