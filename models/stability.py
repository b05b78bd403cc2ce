"""Stability of the linear models: spectral abscissa, onset speeds and stability bounds.

Batched helpers on stacked state matrices (``spectral_abscissa``, ``damping_ratio``,
``participation_factors``, ``track_poles``) and searches that locate where a system
changes stability, first on a grid evaluated in one batched :func:`linearize_sweep`
call and then refined with :func:`scipy.optimize.brentq` on the spectral abscissa:

* :func:`onset_speed` -- the lowest speed of a search range at which the spectral
  abscissa becomes positive, and whether the crossing pole is real (divergence) or a
  complex pair (flutter);
* :func:`parameter_stability_intervals` -- the sub-intervals of a parameter range in
  which the system is asymptotically stable at a fixed speed;
* :func:`minimum_column_damping` -- the smallest column damping ``d_S`` of a range that
  makes the system stable.

The spectral abscissa is continuous in the speed and in the parameters (eigenvalues are
continuous functions of the matrix entries), so a sign change between two grid points
brackets a root and Brent's method converges to it. A grid can miss a stable/unstable
excursion narrower than its spacing; the searches state their grids for that reason.

Stability means *asymptotic* stability: every pole has a negative real part. Systems
with a structural pole at the origin (``motor``, ``motor-reduced`` and the open-loop
``sbw`` plants, whose hand-wheel angle is a pure integrator) are marginal at every
speed; their spectral abscissa is zero up to rounding, and the searches below are not
meaningful for them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from .linear import linearize_sweep
from .parameters import (
    ParameterError,
    Parameters,
    parameters_or_reference,
    validate_speed,
    validate_speeds,
)
from .symbolic import check_convention, check_system, symbolic_system

__all__ = [
    "DEFAULT_ONSET_SPEEDS",
    "REAL_POLE_RTOL",
    "OnsetResult",
    "damping_ratio",
    "is_real_pole",
    "minimum_column_damping",
    "onset_speed",
    "parameter_stability_intervals",
    "participation_factors",
    "spectral_abscissa",
    "track_poles",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

DEFAULT_ONSET_SPEEDS: Final[FloatArray] = np.round(np.arange(0.5, 60.0 + 1e-9, 0.05), 10)
"""Default search grid of :func:`onset_speed`: 0.5 to 60 m/s in steps of 0.05 m/s."""

REAL_POLE_RTOL: Final = 1e-7
"""A pole counts as real when ``|Im λ| <= REAL_POLE_RTOL · max(1, max |λ|)``.

LAPACK returns the real eigenvalues of a real matrix with an imaginary part of exactly
zero; the tolerance only matters next to a double real eigenvalue, where the computed
pair splits by about ``sqrt(eps) · |A| ≈ 1.5e-8 |A|``.
"""

SPEED_XTOL: Final = 1e-6
"""Default absolute tolerance [m/s] of the refined onset speed."""

Spacing = Literal["linear", "log"]


# --------------------------------------------------------------------- batched helpers
def _as_square_stack(A: ArrayLike, name: str = "A") -> NDArray[Any]:
    try:
        arr = np.asarray(A)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is not an array of numbers") from None
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.bool_)
    ):
        raise ValueError(f"{name} has dtype {arr.dtype}; allowed: real or complex numbers")
    if arr.ndim < 2 or arr.shape[-1] != arr.shape[-2] or arr.shape[-1] == 0:
        raise ValueError(
            f"{name} has shape {arr.shape}; allowed: square matrices (..., n, n) with n >= 1"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has non-finite entries; allowed: finite numbers only")
    out: NDArray[Any] = arr.astype(complex if np.iscomplexobj(arr) else float, copy=False)
    return out


def spectral_abscissa(A: ArrayLike) -> FloatArray:
    """Largest real part of the eigenvalues of (stacked) square matrices [1/s].

    Parameters
    ----------
    A
        State matrices, shape ``(..., n, n)``, real or complex, finite.

    Returns
    -------
    numpy.ndarray
        ``max Re λ(A)``, shape ``A.shape[:-2]`` (a 0-d array for a single matrix).
        Negative means asymptotically stable.

    Raises
    ------
    ValueError
        ``A`` is not a finite numeric array of square matrices.

    Examples
    --------
    >>> float(spectral_abscissa([[-1.0, 5.0], [0.0, -2.0]]))
    -1.0
    """
    arr = _as_square_stack(A)
    out: FloatArray = np.linalg.eigvals(arr).real.max(axis=-1).astype(float)
    return out


def _validate_poles(poles: ArrayLike) -> ComplexArray:
    try:
        z = np.asarray(poles, dtype=complex)
    except (TypeError, ValueError):
        raise ValueError("poles are not (complex) numbers") from None
    if not np.all(np.isfinite(z)):
        raise ValueError("poles have non-finite entries; allowed: finite numbers only")
    return z


def is_real_pole(poles: ArrayLike, *, rtol: float = REAL_POLE_RTOL) -> NDArray[np.bool_]:
    """Which poles are real, row by row.

    Parameters
    ----------
    poles
        Poles [1/s], shape ``(..., n)`` (the last axis holds the poles of one matrix).
    rtol
        Relative tolerance: real when ``|Im λ| <= rtol · max(1, max_row |λ|)``.

    Returns
    -------
    numpy.ndarray of bool
        Same shape as ``poles``.
    """
    z = _validate_poles(poles)
    if not (math.isfinite(rtol) and rtol >= 0.0):
        raise ValueError(f"rtol = {rtol!r}; allowed: finite and >= 0")
    row = z.reshape(1) if z.ndim == 0 else z
    scale = np.maximum(1.0, np.abs(row).max(axis=-1, keepdims=True))
    real: NDArray[np.bool_] = (np.abs(row.imag) <= rtol * scale).reshape(z.shape)
    return real


def damping_ratio(poles: ArrayLike) -> FloatArray:
    """Damping ratio ``ζ = −Re λ / |λ|`` of each pole (dimensionless).

    ``ζ = 1`` for a stable real pole, ``−1`` for an unstable real pole, ``0`` on the
    imaginary axis; undefined (NaN) for a pole at the origin.

    Parameters
    ----------
    poles
        Poles [1/s], any shape.

    Returns
    -------
    numpy.ndarray
        Same shape as ``poles``.
    """
    z = _validate_poles(poles)
    mag = np.abs(z)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta: FloatArray = np.where(mag > 0.0, -z.real / np.where(mag > 0.0, mag, 1.0), np.nan)
    return zeta


def participation_factors(A: ArrayLike) -> tuple[ComplexArray, FloatArray]:
    """Eigenvalues and normalised modal participation factors of (stacked) matrices.

    The participation of state ``k`` in mode ``i`` is ``|v_ki w_ik|`` with ``V`` the right
    eigenvectors and ``W = V⁻¹`` the left ones, normalised so that each mode's
    participations sum to one.

    Parameters
    ----------
    A
        State matrices, shape ``(..., n, n)``. Next to a double pole (the collision of
        two real poles) the eigenvector basis is ill-conditioned and only the combined
        participation of the two merging poles is meaningful.

    Returns
    -------
    poles : numpy.ndarray
        Eigenvalues, shape ``(..., n)``, in LAPACK order.
    factors : numpy.ndarray
        ``factors[..., k, i]`` is the share of state ``k`` in mode ``i``, shape
        ``(..., n, n)``; columns sum to one.

    Raises
    ------
    ValueError
        ``A`` is not a stack of finite square matrices, or the computed eigenvector
        basis is exactly singular.
    """
    arr = _as_square_stack(A)
    w, V = np.linalg.eig(arr)
    try:
        W = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        raise ValueError(
            "A is defective (its eigenvectors do not form a basis); participation "
            "factors are undefined there"
        ) from None
    P = np.abs(V * np.swapaxes(W, -1, -2))
    total = P.sum(axis=-2, keepdims=True)
    if not np.all(np.isfinite(P)) or np.any(total <= 0.0):
        raise ValueError("A is numerically defective; participation factors are undefined")
    factors: FloatArray = (P / total).astype(float)
    poles: ComplexArray = w.astype(complex)
    return poles, factors


def track_poles(poles: ArrayLike) -> ComplexArray:
    """Reorder the poles of consecutive sweep points so that each column is one locus.

    Point ``k + 1`` is matched to point ``k`` by the assignment of least total distance
    (Hungarian method, :func:`scipy.optimize.linear_sum_assignment`), which follows
    every branch continuously when the sweep is fine compared with the pole spacing.

    Parameters
    ----------
    poles
        Poles of ``N`` consecutive sweep points, shape ``(N, n)``.

    Returns
    -------
    numpy.ndarray
        Shape ``(N, n)``; row 0 keeps its order.
    """
    from scipy.optimize import linear_sum_assignment

    z = _validate_poles(poles)
    if z.ndim != 2:
        raise ValueError(f"poles have shape {z.shape}; allowed: (N, n) for N sweep points")
    out = z.copy()
    for k in range(1, z.shape[0]):
        cost = np.abs(out[k - 1][:, None] - z[k][None, :])
        _, cols = linear_sum_assignment(cost)
        out[k] = z[k][cols]
    return out


# --------------------------------------------------------------------- searches
@dataclass(frozen=True, slots=True)
class OnsetResult:
    """Where a system becomes unstable as the speed rises.

    Attributes
    ----------
    speed : float
        Onset speed [m/s]: the refined root of the spectral abscissa (to ``xtol``), or the
        first speed of the search range when the system is already unstable there.
    frequency : float
        ``|Im λ|`` of the crossing pole at ``speed`` [rad/s]; 0 for a real pole.
    kind : {"real", "oscillatory"}
        ``"real"``: a real pole crosses through the origin (divergence);
        ``"oscillatory"``: a complex pair crosses the imaginary axis (flutter).
    pole : complex
        The crossing pole at ``speed`` [1/s] (upper half-plane member of a pair).
    at_range_start : bool
        True when the system is already unstable at the first speed of the range, so
        ``speed`` is that bound and not a crossing.
    """

    speed: float
    frequency: float
    kind: Literal["real", "oscillatory"]
    pole: complex
    at_range_start: bool = False


def _check_grid(values: ArrayLike, label: str) -> FloatArray:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{label} are not real numbers") from None
    if arr.ndim != 1 or arr.size < 2:
        raise ParameterError(
            f"{label} have shape {arr.shape}; allowed: a 1-D grid of at least 2 values"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{label} have non-finite entries; allowed: finite values")
    if np.any(np.diff(arr) <= 0.0):
        k = int(np.argmax(np.diff(arr) <= 0.0))
        raise ParameterError(
            f"{label} are not strictly increasing at index {k + 1} "
            f"({arr[k]!r} then {arr[k + 1]!r}); allowed: a strictly increasing grid"
        )
    return arr


def _crossing_pole(A: FloatArray) -> tuple[complex, bool]:
    """The least stable pole of one matrix (upper member of a pair) and whether it is real."""
    ev = np.linalg.eigvals(A)
    top = ev.real.max()
    scale = max(1.0, float(np.abs(ev).max()))
    # All poles within rounding of the abscissa; prefer the upper half-plane member.
    near = ev[ev.real >= top - 1e-12 * scale]
    pole = complex(near[np.argmax(near.imag)])
    real = abs(pole.imag) <= REAL_POLE_RTOL * scale
    return (complex(pole.real, 0.0) if real else pole), real


def onset_speed(
    system: str,
    params: Parameters | None = None,
    *,
    speeds: ArrayLike = DEFAULT_ONSET_SPEEDS,
    convention: str = "iso",
    xtol: float = SPEED_XTOL,
) -> OnsetResult | None:
    """Lowest speed of a search range at which the system becomes unstable.

    The spectral abscissa is evaluated on the grid ``speeds`` in one batched
    :func:`linearize_sweep` call; the first interval where it turns positive is refined
    with :func:`scipy.optimize.brentq` to ``xtol``.

    Parameters
    ----------
    system
        One of :data:`rwsteer.models.SYSTEMS` (see the module note on marginal systems).
    params
        Parameter set; the reference machine when omitted.
    speeds
        Search grid [m/s], 1-D, strictly increasing, at least 2 points, each > 0.
        Default :data:`DEFAULT_ONSET_SPEEDS` (0.5 to 60 m/s, step 0.05 m/s).
    convention
        Rear-steering sign convention, ``"iso"`` or ``"paper"`` (same poles).
    xtol
        Absolute tolerance of the refined speed [m/s], > 0.

    Returns
    -------
    OnsetResult or None
        ``None`` when the spectral abscissa is ``<= 0`` at every grid speed.

    Raises
    ------
    ParameterError
        Unknown system or convention, a bad grid or tolerance, or bad parameters.
    """
    check_system(system)
    check_convention(convention)
    P = parameters_or_reference(params)
    v = _check_grid(validate_speeds(speeds), "speeds")
    tol = _validate.positive("xtol", xtol, "m/s")
    sweep = linearize_sweep(system, v, P, convention=convention)
    absc = spectral_abscissa(sweep.A)
    unstable = absc > 0.0
    if not unstable.any():
        return None
    k = int(np.argmax(unstable))
    if k == 0:
        pole, real = _crossing_pole(sweep.A[0])
        return OnsetResult(
            speed=float(v[0]),
            frequency=abs(pole.imag),
            kind="real" if real else "oscillatory",
            pole=pole,
            at_range_start=True,
        )

    def f(speed: float) -> float:
        return float(
            spectral_abscissa(linearize_sweep(system, [speed], P, convention=convention).A)[0]
        )

    root = _brent(f, float(v[k - 1]), float(v[k]), xtol=tol, rtol=4 * np.finfo(float).eps)
    A_root = linearize_sweep(system, [root], P, convention=convention).A[0]
    pole, real = _crossing_pole(A_root)
    return OnsetResult(
        speed=root,
        frequency=abs(pole.imag),
        kind="real" if real else "oscillatory",
        pole=pole,
    )


def _brent(f: Callable[[float], float], lo: float, hi: float, *, xtol: float, rtol: float) -> float:
    from scipy.optimize import brentq

    flo, fhi = f(lo), f(hi)
    if flo == 0.0:
        return lo
    if fhi == 0.0:
        return hi
    if (flo < 0.0) == (fhi < 0.0):  # pragma: no cover - guarded by the grid logic
        raise RuntimeError(f"no sign change of the spectral abscissa on [{lo!r}, {hi!r}]")
    root: float = brentq(f, lo, hi, xtol=xtol, rtol=rtol, maxiter=200)
    return float(root)


def _parameter_grid(lo: float, hi: float, n: int, spacing: str) -> FloatArray:
    if spacing == "linear":
        return np.linspace(lo, hi, n)
    if lo > 0.0:
        return np.geomspace(lo, hi, n)
    # Log spacing from zero: the origin, then decades down to 1e-6 of the upper bound.
    return np.concatenate(([lo], np.geomspace(hi * 1e-6, hi, n - 1)))


def _check_bounds(bounds: tuple[float, float], label: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in bounds)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{label} = {bounds!r}; allowed: a pair (low, high) of finite numbers"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"{label} = {bounds!r}; allowed: finite low < high")
    return lo, hi


def parameter_stability_intervals(
    system: str,
    params: Parameters | None,
    speed: float,
    name: str,
    bounds: tuple[float, float],
    *,
    n_grid: int = 201,
    spacing: Spacing = "linear",
    convention: str = "iso",
    rtol: float = 1e-10,
) -> tuple[tuple[float, float], ...]:
    """Sub-intervals of a parameter range in which the system is asymptotically stable.

    The parameter ``name`` is swept over a grid of ``bounds`` at the fixed ``speed`` (one
    batched evaluation); every change of stability between two grid points is refined
    with Brent's method on the spectral abscissa.

    Parameters
    ----------
    system
        One of :data:`rwsteer.models.SYSTEMS`; it must depend on ``name``.
    params
        Parameter set (the other parameters); the reference machine when ``None``.
    speed
        Forward speed [m/s], > 0.
    name
        Parameter symbol to sweep (see :meth:`Parameters.symbols`).
    bounds
        ``(low, high)`` in the parameter's SI unit; both must be admissible values.
    n_grid
        Number of grid points, >= 2.
    spacing
        ``"linear"`` or ``"log"`` (geometric; from ``0`` it starts at ``high · 1e-6``).
    convention
        Rear-steering sign convention.
    rtol
        Relative tolerance of the refined boundaries.

    Returns
    -------
    tuple of (float, float)
        Disjoint stable intervals in increasing order; an end equal to a bound means
        the system is stable at that bound (not a crossing). Empty when the system is
        unstable (or marginal) at every grid point.

    Raises
    ------
    ParameterError
        Unknown system, convention, parameter or spacing, a parameter the system does
        not use, inadmissible bounds (named by :class:`Parameters`), or a bad grid size.
    """
    check_system(system)
    check_convention(convention)
    P = parameters_or_reference(params)
    v = validate_speed(speed)
    if name not in Parameters.symbols():
        raise ParameterError(
            f"parameter {name!r} is unknown; allowed: {', '.join(Parameters.symbols())}"
        )
    if name not in symbolic_system(system, convention).depends_on():
        raise ParameterError(
            f"system {system} does not depend on parameter {name}; sweeping it cannot "
            "change its stability"
        )
    lo, hi = _check_bounds(bounds, f"bounds of {name}")
    _validate.integer("n_grid", n_grid, minimum=2)
    if spacing not in ("linear", "log"):
        raise ParameterError(f"spacing = {spacing!r}; allowed: linear, log")
    if spacing == "log" and lo < 0.0:
        raise ParameterError(
            f"bounds of {name} = {bounds!r}: log spacing needs low >= 0; use spacing='linear'"
        )
    tol = _validate.positive("rtol", rtol)
    # Validate both ends through Parameters (names the parameter and its range).
    P.replace(**{name: lo})
    P.replace(**{name: hi})

    grid = _parameter_grid(lo, hi, n_grid, spacing)
    plist = [P.replace(**{name: float(x)}) for x in grid]
    sweep = linearize_sweep(system, np.full(grid.size, v), plist, convention=convention)
    stable = spectral_abscissa(sweep.A) < 0.0

    def f(x: float) -> float:
        A = linearize_sweep(system, [v], P.replace(**{name: x}), convention=convention).A
        return float(spectral_abscissa(A)[0])

    xtol = tol * max(abs(lo), abs(hi)) * 1e-2
    intervals: list[tuple[float, float]] = []
    start: float | None = lo if stable[0] else None
    for k in range(grid.size - 1):
        if stable[k] == stable[k + 1]:
            continue
        x = _brent(f, float(grid[k]), float(grid[k + 1]), xtol=xtol, rtol=tol)
        if stable[k + 1]:
            start = x
        else:
            assert start is not None
            intervals.append((start, x))
            start = None
    if start is not None:
        intervals.append((start, hi))
    return tuple(intervals)


def minimum_column_damping(
    system: str,
    params: Parameters | None,
    speed: float,
    d_range: tuple[float, float] = (0.0, 10.0),
    *,
    n_grid: int = 241,
    convention: str = "iso",
    rtol: float = 1e-10,
) -> float | None:
    """Smallest column damping ``d_S`` of a range that makes the system stable.

    Grid over ``d_range`` (geometric, see :func:`parameter_stability_intervals`) and a
    Brent refinement of the first unstable-to-stable change.

    Parameters
    ----------
    system
        A system that depends on ``d_S`` (``fws-column``, ``rws-column``, ``motor``...).
    params
        Parameter set; the reference machine when ``None``.
    speed
        Forward speed [m/s], > 0.
    d_range
        ``(low, high)`` [N m s/rad], ``0 <= low < high``.
    n_grid
        Number of grid points, >= 2.
    convention
        Rear-steering sign convention.
    rtol
        Relative tolerance of the result.

    Returns
    -------
    float or None
        ``d_S`` [N m s/rad]; ``d_range[0]`` when the system is already stable there;
        ``None`` when no grid value in the range is stable. The stable set need not be
        an interval: a larger ``d_S`` than the result can be unstable again (use
        :func:`parameter_stability_intervals` to see all of it).

    Raises
    ------
    ParameterError
        As :func:`parameter_stability_intervals`, or ``d_range`` with ``low < 0``.
    """
    lo, hi = _check_bounds(d_range, "d_range")
    if lo < 0.0:
        raise ParameterError(f"d_range = {d_range!r} N m s/rad; allowed: 0 <= low < high")
    intervals = parameter_stability_intervals(
        system,
        params,
        speed,
        "d_S",
        (lo, hi),
        n_grid=n_grid,
        spacing="log",
        convention=convention,
        rtol=rtol,
    )
    return intervals[0][0] if intervals else None
