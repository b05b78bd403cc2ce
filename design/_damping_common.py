"""Pieces shared by the per-point and the batched optimal-damping solvers.

:mod:`rwsteer.design.damping` (per point, the reference) and
:mod:`rwsteer.design._damping_batch` (all speeds at once) use the same tolerances and,
for speeds where no damping is feasible, the same best-margin refinement. They live
here so that neither solver module imports the other (the batch module is imported by
the per-point one).

Polynomials in this module are coefficient arrays with the **highest** power first,
as :func:`numpy.roots` and :func:`numpy.polyval` take them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._linalg import affine_charpoly
from .regions import PoleRegion

__all__ = [
    "IMAG_TOL",
    "ROOT_TOL",
    "SAFETY",
    "breakaway_dampings",
    "candidates_on_curve",
    "charpoly_pair",
    "refine_best_margin",
    "trim_leading",
]

FloatArray = NDArray[np.float64]

# Candidates are deliberately generous: a spurious candidate only splits an interval
# (membership is decided by eigenvalues at the midpoints and equal neighbours merge),
# while a missed one would hide a boundary. Root finding on the composed polynomials
# can lose up to ~1e-4 relative accuracy at multiple roots, hence the loose limits.
IMAG_TOL = 1e-3
"""Relative imaginary part accepted for a real candidate ``d``."""
ROOT_TOL = 1e-3
"""``|Im t|`` (or ``||z| − 1|``) accepted for a real (unit-circle) root."""
SAFETY = 1e-9
"""Relative step into the feasible set from an exact boundary value."""


def charpoly_pair(A0: FloatArray, M: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``p₀, q`` with ``det(sI − A₀ − dM) = p₀(s) + d q(s)``, highest power first.

    One family: :func:`rwsteer.design._linalg.affine_charpoly` (Hessenberg-based, the
    batched solver's coefficients) on ``A₀``, ``M`` of shape ``(n, n)``, ``M`` of rank
    one. Returns ``p₀`` of shape ``(n + 1,)`` (monic) and ``q`` of shape ``(n,)``.
    """
    p0, q = affine_charpoly(np.asarray(A0, dtype=float)[None], np.asarray(M, dtype=float)[None])
    return p0[0, ::-1].copy(), q[0, ::-1].copy()


def trim_leading(c: ArrayLike, rmax: float) -> FloatArray:
    """Coefficients (highest first) deflated of roots beyond ``rmax`` caused by round-off.

    Exact zeros of the characteristic-polynomial difference ``q`` come out of floating
    point as tiny numbers; as leading coefficients they make ``np.roots`` return
    spurious huge roots and degrade the others (~1e-3). A leading coefficient is dropped
    while the root-magnitude bound ``max_k |c_k / c_0|^(1/k)`` exceeds ``rmax``: roots
    that large cannot be boundary points of interest (``rmax`` is far beyond every
    closed-loop pole of the search range), so deflating them loses nothing. The test
    is scale-free, unlike a threshold relative to the largest coefficient, which would
    drop genuine leading coefficients of polynomials with widely spread roots.
    """
    a = np.asarray(c, dtype=float)
    while a.size > 1:
        if a[0] == 0.0:
            a = a[1:]
            continue
        k = np.arange(1, a.size)
        with np.errstate(divide="ignore", over="ignore"):
            bound = float(np.max(np.abs(a[1:] / a[0]) ** (1.0 / k)))
        if bound > rmax:
            a = a[1:]
        else:
            break
    return a


def candidates_on_curve(p0: FloatArray, q: FloatArray, points: ArrayLike) -> list[float]:
    """Real ``d = −p₀(s)/q(s)`` at boundary points ``s`` (discarding complex ones)."""
    out = []
    for s in np.asarray(points, dtype=complex):
        qs = complex(np.polyval(q, s))
        if qs == 0.0:
            continue
        d = -complex(np.polyval(p0, s)) / qs
        if abs(d.imag) <= IMAG_TOL * max(1.0, abs(d.real)):
            out.append(float(d.real))
    return out


def breakaway_dampings(A0: FloatArray, M: FloatArray, lo: float, hi: float) -> list[float]:
    """Dampings in ``[lo, hi]`` where two closed-loop poles meet (root-locus breakaways).

    There ``p₀ + d q`` has a double root ``s``: ``p₀′ q − p₀ q′ = 0`` and
    ``d = −p₀(s)/q(s)`` real. The region margin has a cusp there (two poles meeting
    on the real axis is often the best-damped configuration), which a grid can step
    over, so the best-margin search evaluates these points too.

    Parameters
    ----------
    A0, M
        The family ``A₀ + d M``, shapes ``(n, n)``, ``M`` of rank one.
    lo, hi
        Search range [N m s/rad].

    Returns
    -------
    list of float
        The breakaway dampings in ``[lo, hi]`` [N m s/rad], unsorted.
    """
    p0, q = charpoly_pair(A0, M)
    W = np.asarray(
        np.polyadd(np.polymul(np.polyder(p0), q), -np.polymul(p0, np.polyder(q))), dtype=float
    )
    bound = float(np.linalg.norm(A0, 2) + hi * np.linalg.norm(M, 2))
    c = trim_leading(W, 1e4 * (1.0 + bound))
    if c.size <= 1:
        return []
    roots = np.roots(c / np.max(np.abs(c)))
    return [d for d in candidates_on_curve(p0, q, roots) if lo <= d <= hi]


def refine_best_margin(
    A0: FloatArray,
    M: FloatArray,
    region: PoleRegion,
    lo: float,
    hi: float,
    grid: FloatArray,
    margins: FloatArray,
) -> float:
    """Best region margin of ``A₀ + d M`` from a grid: local search, then breakaways.

    Around the best grid point a bounded scalar search (to ``1e-9 max(1, hi)``) between
    its grid neighbours; then the root-locus breakaway points
    (:func:`breakaway_dampings`), which a grid can step over. The best of these wins.

    Parameters
    ----------
    A0, M
        The family, shapes ``(n, n)``.
    region
        Pole region.
    lo, hi
        Search range [N m s/rad].
    grid, margins
        Grid of ``d`` over ``[lo, hi]`` and the region margins there [1/s], shape
        ``(G,)``.

    Returns
    -------
    float
        The ``d`` with the largest margin found [N m s/rad].
    """
    k = int(np.argmax(margins))
    best_d, best_m = float(grid[k]), float(margins[k])
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    if b > a:
        # imported here: scipy.optimize costs ~0.4 s to import and only this fallback needs it
        from scipy.optimize import minimize_scalar

        res = minimize_scalar(
            lambda d: -region.margin(np.linalg.eigvals(A0 + d * M)),
            bounds=(a, b),
            method="bounded",
            options={"xatol": 1e-9 * max(1.0, hi)},
        )
        if -res.fun >= best_m:
            best_d, best_m = float(res.x), float(-res.fun)
    for d in breakaway_dampings(A0, M, lo, hi):
        m = region.margin(np.linalg.eigvals(A0 + d * M))
        if m > best_m:
            best_d, best_m = d, m
    return best_d
