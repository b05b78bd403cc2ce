"""Pieces shared by the per-point and the batched optimal-damping solvers.

:mod:`rwsteer.design.damping` (per point, the reference) and
:mod:`rwsteer.design._damping_batch` (all speeds at once) use the same tolerances and,
for speeds where no damping is feasible, the same level sets of the region margin
(:func:`level_curves`, :func:`level_keep`) within the stable set
(:func:`stable_domain`). They live here so
that neither solver module imports the other (the batch module is imported by the
per-point one).

Polynomials in this module are coefficient arrays with the **highest** power first,
as :func:`numpy.roots` and :func:`numpy.polyval` take them.

Level sets of the margin
------------------------
The region margin of one pole is ``δ(s) = min_k g_k(s)`` [1/s] with the slacks of
:meth:`~rwsteer.design.PoleRegion.distances`: ``g_σ = −Re s − σ`` (decay),
``g_ζ`` the signed Euclidean distance to the damping sector ``Re s ≤ −ζ |s|``
(positive inside) and ``g_ω = ω − |s|`` (frequency). So the poles with margin at least
``μ`` form the closed set

    K(μ) = {s : δ(s) ≥ μ} = {Re s ≤ −(σ + μ)} ∩ {g_ζ(s) ≥ μ} ∩ {|s| ≤ ω − μ},

bounded by the vertical line ``Re s = −(σ + μ)``, the two lines parallel to the sector's
edges at signed distance ``μ`` (they meet the real axis at ``x₀ = −μ / sin θ``,
``θ = arccos ζ``: for ``μ ≥ 0`` the sector itself moved left, for ``μ < 0`` its
``|μ|``-neighbourhood, whose boundary also has the arc ``|s| = |μ|`` about the origin),
and the circle ``|s| = ω − μ``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._linalg import affine_charpoly
from .regions import PoleRegion

__all__ = [
    "IMAG_TOL",
    "MARGIN_RTOL",
    "MAX_LEVELS",
    "ROOT_TOL",
    "SAFETY",
    "LevelCurves",
    "candidates_on_curve",
    "charpoly_pair",
    "in_domain",
    "level_curves",
    "level_keep",
    "margin_step",
    "stable_domain",
    "tangent_points",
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
MARGIN_RTOL = 1e-9
"""Margin resolution of the best-margin search, relative to ``max(1, |margin|)``.

The search stops when no ``d`` has a margin of ``best + MARGIN_RTOL max(1, |best|)``
[1/s] or more; three orders of magnitude above the round-off of the margin of simple
poles (``~eps ‖A_cl‖``, ``‖A_cl‖ ≲ 1e4``).
"""
MAX_LEVELS = 200
"""Bound on the levels of one best-margin search (each raises the best margin found by
at least the resolution; a handful are typical)."""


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


class LevelCurves(NamedTuple):
    """Boundary curves of the level sets ``K(μ)`` (module docstring), one row per level.

    NaN marks a curve that is absent on that row (``μ = −∞``: every curve).

    Attributes
    ----------
    abscissa : numpy.ndarray
        Shape ``(K,)``: the vertical line ``Re s = −(σ + μ)`` [1/s].
    apex : numpy.ndarray
        Shape ``(K,)``: ``x₀ = −μ / sin θ`` [1/s], where the sector-edge lines
        ``s = x₀ + t e^{jψ}`` (``t ≥ 0``, ``ψ = π − θ``; the lower one is the mirror
        image) meet the real axis.
    psi : float
        ``ψ = π − arccos ζ`` [rad] (NaN without a damping limit).
    radii : numpy.ndarray
        Shape ``(K, 2)``: circles ``|s| = r`` about the origin [1/s] (``ω − μ`` and, for
        ``μ < 0`` with a damping limit, the arc ``|μ|``).
    """

    abscissa: NDArray[np.float64]
    apex: NDArray[np.float64]
    psi: float
    radii: NDArray[np.float64]


def level_curves(region: PoleRegion, mu: ArrayLike) -> LevelCurves:
    """The curves bounding ``K(μ)``, per level.

    Parameters
    ----------
    region
        Pole region.
    mu
        Levels ``μ`` [1/s], shape ``(K,)``, finite.

    Returns
    -------
    LevelCurves
    """
    mu = np.asarray(mu, dtype=float)
    nan = np.full(mu.shape, np.nan)
    abscissa = -(region.decay + mu)
    if region.damping_ratio > 0.0:
        theta = region.sector_angle
        apex = -mu / math.sin(theta)
        psi = math.pi - theta
        arc = np.where(mu < 0.0, -mu, np.nan)
    else:
        apex, psi, arc = nan, math.nan, nan
    freq = region.frequency - mu if math.isfinite(region.frequency) else nan
    freq = np.where(freq > 0.0, freq, np.nan)  # ω − μ ≤ 0: K(μ) holds no pole
    return LevelCurves(abscissa, apex, psi, np.stack([freq, arc], axis=-1))


def level_keep(region: PoleRegion, points: ArrayLike, mu: ArrayLike) -> NDArray[np.bool_]:
    """Boundary points that can change membership in ``K(μ)`` (not clearly outside it).

    A pole crossing a curve of :func:`level_curves` at a point clearly outside
    ``K(μ)`` (margin below ``μ − ROOT_TOL max(1, |s|)``) stays outside on both sides, so
    that crossing cannot change membership and is dropped.

    Parameters
    ----------
    region
        Pole region.
    points
        Boundary points ``s``, shape ``(K,)``.
    mu
        Level of each point's row [1/s], shape ``(K,)``.

    Returns
    -------
    numpy.ndarray
        Boolean, shape ``(K,)``.
    """
    s = np.asarray(points, dtype=complex)
    slack = ROOT_TOL * np.maximum(1.0, np.abs(s))
    keep: NDArray[np.bool_] = region.distances(s) >= np.asarray(mu, dtype=float) - slack
    return keep


def stable_domain(
    a: ArrayLike, b: ArrayLike, lo: float, hi: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The stable intervals ``[a, b]`` of ``d``, shrunk away from the stability boundary.

    An end inside ``(lo, hi)`` has a pole on the imaginary axis; it moves ``SAFETY``
    relative inward, as the optimal damping steps into a feasible interval, so that a
    damping of the search is stable by more than round-off. An interval shorter than
    the two steps shrinks to its midpoint.

    Parameters
    ----------
    a, b
        Interval ends [N m s/rad], shape ``(K,)``.
    lo, hi
        Search range [N m s/rad].

    Returns
    -------
    tuple of numpy.ndarray
        The shrunk ends, shapes ``(K,)``.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a2 = np.where(a > lo, a + SAFETY * np.maximum(1.0, np.abs(a)), a)
    b2 = np.where(b < hi, b - SAFETY * np.maximum(1.0, np.abs(b)), b)
    short = a2 > b2
    mid = 0.5 * (a + b)
    return np.where(short, mid, a2), np.where(short, mid, b2)


def in_domain(d: ArrayLike, dom_a: ArrayLike, dom_b: ArrayLike) -> NDArray[np.bool_]:
    """Whether each ``d[k]`` lies in one of the intervals ``[dom_a[k, i], dom_b[k, i]]``.

    ``d`` has shape ``(K,)``, the intervals ``(K, D)`` (NaN-padded).
    """
    x = np.asarray(d, dtype=float)[:, None]
    with np.errstate(invalid="ignore"):
        inside = (np.asarray(dom_a) <= x) & (x <= np.asarray(dom_b))
    out: NDArray[np.bool_] = np.any(inside, axis=1)
    return out


def margin_step(margin: ArrayLike) -> NDArray[np.float64]:
    """The search's resolution above a margin: ``MARGIN_RTOL max(1, |margin|)`` [1/s]."""
    out: NDArray[np.float64] = MARGIN_RTOL * np.maximum(1.0, np.abs(np.asarray(margin, float)))
    return out


def tangent_points(
    a: NDArray[np.float64], h: NDArray[np.float64], m: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Where the end tangents of each level interval ``[a, b]`` meet (NaN if they do not).

    ``m`` holds the margins at ``a, a + h, b − h, b`` (shape ``(K, 4)``). Between the two
    ends the margin rises from ``a`` and falls towards ``b``; the chords over ``h``
    approximate its slopes there, and their lines meet at the apex of a V-shaped
    maximum (two poles exchanging the worst role) exactly.
    """
    s_a = (m[:, 1] - m[:, 0]) / h
    s_b = (m[:, 3] - m[:, 2]) / h
    with np.errstate(divide="ignore", invalid="ignore"):
        d = (m[:, 3] - m[:, 0] + s_a * a - s_b * b) / (s_a - s_b)
    ok = (s_a > 0.0) & (s_b < 0.0) & (d > a) & (d < b)
    out: NDArray[np.float64] = np.where(ok, d, np.nan)
    return out
