"""Shared argument checks that raise :class:`~rwsteer.errors.ParameterError`.

One implementation of the checks every layer needs (``models``, ``design``,
``studies``): a real scalar, a scalar in a range (positive, non-negative, an
interval), an integer, a boolean flag, a finite array (of a shape), the entries of
an array in a range, and an instance of a class. This module imports nothing of
rwsteer but :mod:`rwsteer.errors`, so any module can use it without an import cycle.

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
from typing import Any, TypeGuard, TypeVar

import numpy as np
from numpy.typing import NDArray

from .errors import ParameterError

__all__ = [
    "bounded",
    "finite_array",
    "flag",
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
