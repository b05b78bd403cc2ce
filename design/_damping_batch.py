"""Batched exact boundary-crossing solver for the optimal synthetic damping.

This is the all-speeds-at-once form of the per-point method of
:mod:`rwsteer.design.damping`: for ``N`` affine closed-loop families
``A_cl(d) = A₀ + d M`` (``M`` of rank one) it finds every value of ``d`` at which a
pole crosses the boundary of a :class:`~rwsteer.design.PoleRegion`, decides region
membership between consecutive crossings by eigenvalues at the midpoints, and returns
every feasible interval and the smallest feasible ``d`` — with stacked numpy arrays
and a fixed number of batched LAPACK calls instead of a Python loop over speeds.

Internally every polynomial is an array of coefficients in *ascending* powers along
the last axis (``c[..., k]`` multiplies ``t**k``), one row per speed.

The characteristic polynomial ``det(sI − A₀ − dM) = p₀(s) + d q(s)`` comes from a
Hessenberg form of ``(A₀, u)`` (``M = u vᵀ``) and La Budde's recursion, without
eigenvalues and without the cancelling difference of two characteristic polynomials;
the ``s^{n−1}`` coefficient of ``q`` is the exact ``−tr M`` (zero when the voltage
does not act on the hand-wheel velocity directly, as in ``sbw-full``), so that a
degree drop is exact rather than round-off (see
:func:`rwsteer.design._linalg.affine_charpoly`, which the per-point solver uses too).

A pole ``s`` of the family lies on a boundary curve only where ``d = −p₀(s)/q(s)`` is
real, i.e. where ``F = Im(p₀(s) conj q(s))`` vanishes. On each curve this is a real
polynomial whose structure halves (or nearly halves) the degree the per-point code
solves:

* decay line ``s = −σ + jω``: ``F`` is odd in ``ω`` (real-coefficient polynomials),
  ``F(ω) = ω G(ω²)`` with ``deg G ≤ n − 1``; the root ``ω = 0`` is the real-axis
  point ``s = −σ``, evaluated directly;
* damping ray ``s = ρ e^{jψ}``, ``ψ = π − arccos ζ``:
  ``F(ρ) = Σ p_k q_l sin((k − l)ψ) ρ^{k+l}`` has ``F(0) = 0``, so ``F = ρ H(ρ)`` with
  ``deg H ≤ 2n − 2``;
* frequency circle ``s = ω_max e^{jθ}``: ``F(θ) = Σ_m c_m sin(mθ) =
  sin θ · Σ_m c_m U_{m−1}(cos θ)`` (Chebyshev polynomials of the second kind, the
  ``z + 1/z`` substitution of the self-reciprocal circle polynomial), a polynomial of
  degree ``≤ n − 1`` in ``x = cos θ ∈ [−1, 1]``; ``sin θ = 0`` are the real points
  ``s = ±ω_max``, evaluated directly.

The variable of the line and ray polynomials is scaled by ``γ``, the power of two at or
above ``‖A₀‖_F + d_hi ‖M‖_F`` — a bound on the modulus of every pole for ``d`` in the
search range — so that the relevant roots lie in the unit disc; leading coefficients
below ``1e-13`` of the row's largest then perturb those roots no more than round-off
does and are dropped (no spurious huge roots, no lost real ones). Roots of all rows
come from batched companion-matrix eigenvalues, grouped by the rows' effective
degree. The acceptance tolerances for "real root" and "real ``d``" are the per-point
code's, applied to the same quantities (``ω``, ``ρ``, ``z = x ± √(x² − 1)`` on the unit
circle). Boundary points clearly outside the region's closure cannot change
membership and are dropped before the midpoint evaluation.

Membership on every segment between consecutive candidates is decided, as per point,
by eigenvalues at the segment's midpoint — for all rows and segments in one batched
call; the lower end of the first feasible interval is stepped into exactly as by the
per-point ``_polish_lower_end``, batched for its first try. The rare rows where that
first try fails go to the per-point polish.

Rows where no ``d`` is feasible get the best-margin search of the per-point module
("Best margin" in :mod:`rwsteer.design.damping`), batched the same way: the stable set
of every row at once (the method above with the stability region), then one level per
iteration for all rows still improving — the level-set candidates on the curves of
:func:`~rwsteer.design._damping_common.level_curves` with per-row levels (per-row
shifts of the decay line and of the sector's apex, per-row radii), membership at the
segment midpoints, and the evaluation points of every level interval, in three
eigenvalue calls per level. The points are considered in the per-point order, so that
both give the same ``d`` up to root-finding round-off.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._damping_common import (
    IMAG_TOL,
    MAX_LEVELS,
    ROOT_TOL,
    SAFETY,
    in_domain,
    level_curves,
    level_keep,
    margin_step,
    stable_domain,
    tangent_points,
)
from ._linalg import affine_charpoly
from .regions import PoleRegion

__all__ = ["BatchSolution", "solve_damping_batch"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

# Leading coefficients (of a polynomial whose relevant roots lie in the unit disc)
# below this fraction of the row's largest coefficient are treated as zero: dropping
# them changes the polynomial on the unit disc by less than ~500 ulp of its scale.
_LEAD_TOL = 1e-13

_LEVEL_CHUNK = 4096  # infeasible rows per batched best-margin search (bounds the memory)

PolishFn = Callable[[FloatArray, FloatArray, PoleRegion, float, float], float]
"""``polish(A0, M, region, a, b) -> d``: the per-point lower-end polish (fallback)."""


@dataclass(frozen=True)
class BatchSolution:
    """Result of :func:`solve_damping_batch` for ``N`` families of order ``n``.

    Attributes
    ----------
    damping : numpy.ndarray
        Chosen ``d`` per row [N m s/rad], shape ``(N,)``: just inside the lower end of
        the first feasible interval, or the best-margin ``d`` where none is feasible.
    feasible : numpy.ndarray
        Boolean, shape ``(N,)``: any feasible ``d`` in the search range.
    intervals : tuple
        Per row, the feasible intervals ``((a, b), ...)`` in increasing order.
    eigenvalues : numpy.ndarray
        Unsorted eigenvalues of ``A₀ + d M`` at ``damping``, shape ``(N, n)``.
    n_polished : int
        Rows that needed the per-point lower-end polish (first step inside failed).
    n_fallback : int
        Infeasible rows (solved by the best-margin search).
    n_levels : int
        Most non-empty levels of any infeasible row in the best-margin search (0 when the
        first candidates already hold the maximum).
    """

    damping: FloatArray
    feasible: BoolArray
    intervals: tuple[tuple[tuple[float, float], ...], ...]
    eigenvalues: ComplexArray
    n_polished: int
    n_fallback: int
    n_levels: int


# --------------------------------------------------------------------- polynomials
def _horner(c: FloatArray, s: ComplexArray) -> ComplexArray:
    """Evaluate row ``k`` of ``c`` (ascending, ``(N, m + 1)``) at every ``s[k, :]``."""
    y = np.broadcast_to(c[:, -1:], s.shape).astype(complex)
    for j in range(c.shape[1] - 2, -1, -1):
        y = y * s + c[:, j : j + 1]
    return y


def _taylor_shift(c: FloatArray, a: float | FloatArray) -> FloatArray:
    """Ascending coefficients of ``p(u + a)`` for the rows ``p`` of ``c``.

    ``a`` is one shift for every row or one per row (shape ``(N,)``).
    """
    out = np.array(c, dtype=float, copy=True)
    if np.ndim(a) == 0 and a == 0.0:
        return out
    m = out.shape[1] - 1
    for i in range(m):
        for j in range(m - 1, i - 1, -1):
            out[:, j] += a * out[:, j + 1]
    return out


def _polymul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise product of ascending coefficient arrays ``(N, i)`` and ``(N, j)``."""
    out = np.zeros((a.shape[0], a.shape[1] + b.shape[1] - 1))
    for i in range(a.shape[1]):
        out[:, i : i + b.shape[1]] += a[:, i : i + 1] * b
    return out


def _polysub(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise ``a − b`` of ascending coefficient arrays of any lengths."""
    m = max(a.shape[1], b.shape[1])
    out = np.zeros((a.shape[0], m))
    out[:, : a.shape[1]] += a
    out[:, : b.shape[1]] -= b
    return out


def _batched_roots(c: FloatArray) -> ComplexArray:
    """Roots of each row's polynomial (ascending ``(N, m + 1)``), NaN-padded ``(N, m)``.

    Rows are normalised by their largest coefficient; leading coefficients below
    ``_LEAD_TOL`` of it are dropped (the callers scale the variable so that relevant
    roots lie in the unit disc). Rows of equal effective degree share one batched
    companion-matrix eigenvalue call.
    """
    N, m1 = c.shape
    m = m1 - 1
    out = np.full((N, max(m, 0)), complex(np.nan, np.nan))
    if m < 1 or N == 0:
        return out
    scale = np.max(np.abs(c), axis=1)
    usable = np.isfinite(scale) & (scale > 0.0)
    cn = c / np.where(usable, scale, 1.0)[:, None]
    big = np.abs(cn) > _LEAD_TOL
    deg = np.where(big.any(axis=1) & usable, m - np.argmax(big[:, ::-1], axis=1), 0)
    for k in (int(x) for x in np.unique(deg)):
        if k < 1:
            continue
        rows = np.flatnonzero(deg == k)
        comp = np.zeros((rows.size, k, k))
        comp[:, 0, :] = -cn[rows, k - 1 :: -1] / cn[rows, k : k + 1]
        idx = np.arange(k - 1)
        comp[:, idx + 1, idx] = 1.0
        out[rows, :k] = np.linalg.eigvals(comp)
    return out


# ----------------------------------------------------------------- boundary points
def _pole_bound(A0: FloatArray, M: FloatArray, hi: float) -> FloatArray:
    """Power of two ``γ ≥ ‖A₀‖_F + hi ‖M‖_F ≥ |s|`` for every pole at ``d ∈ [0, hi]``.

    A power of two makes the variable scaling by ``γ^k`` exact, and the row-wise sums
    (rather than a multi-axis norm, whose summation order depends on the batch) keep
    every row's result independent of the other rows in the batch.
    """
    N = A0.shape[0]
    nA = np.sqrt(np.sum((A0 * A0).reshape(N, -1), axis=1))
    nM = np.sqrt(np.sum((M * M).reshape(N, -1), axis=1))
    bound = nA + hi * nM
    return np.where(bound > 0.0, np.exp2(np.ceil(np.log2(np.where(bound > 0.0, bound, 1.0)))), 1.0)


def _decay_line_points(
    p0: FloatArray, q: FloatArray, sigma: float | FloatArray, gamma: FloatArray
) -> ComplexArray:
    """Points ``s = −σ + jω`` (``ω > 0``) where ``Im(p₀(s) conj q(s)) = 0``, ``(N, n − 1)``.

    ``σ`` is one value for every row or one per row (shape ``(N,)``, any sign).
    """
    r = _taylor_shift(p0, -sigma)  # p0(u - σ), u = jω
    t = _taylor_shift(q, -sigma)

    def even_odd(c: FloatArray) -> tuple[FloatArray, FloatArray]:
        # c(jω) = E(ω²) + j ω O(ω²) with E_m = c_{2m} (−1)^m, O_m = c_{2m+1} (−1)^m
        even = c[:, 0::2].copy()
        odd = c[:, 1::2].copy()
        even[:, 1::2] *= -1.0
        odd[:, 1::2] *= -1.0
        return even, odd

    Pr, Pi = even_odd(r)
    Qr, Qi = even_odd(t)
    # Im(P conj Q) = Pi Qr − Pr Qi = ω (O_p E_q − E_p O_q)(ω²)
    G = _polysub(_polymul(Pi, Qr), _polymul(Pr, Qi))
    g2 = gamma**2
    W = _batched_roots(G * g2[:, None] ** np.arange(G.shape[1]))
    with np.errstate(invalid="ignore"):
        om = np.sqrt(W * g2[:, None])  # principal root: Re ≥ 0, the ω ≥ 0 branch
        real = np.abs(om.imag) <= ROOT_TOL * np.maximum(1.0, np.abs(om))
    shift = -sigma if np.ndim(sigma) == 0 else -np.asarray(sigma)[:, None]
    return np.where(real, shift + 1j * om.real, np.nan)


def _damping_ray_points(
    p0: FloatArray,
    q: FloatArray,
    psi: float,
    gamma: FloatArray,
    apex: FloatArray | None = None,
) -> ComplexArray:
    """Points ``s = ρ e^{jψ}`` (``ρ > 0``) where ``Im(p₀(s) conj q(s)) = 0``, ``(N, 2n − 2)``.

    With ``apex`` (shape ``(N,)``, real) the ray starts there instead:
    ``s = x₀ + ρ e^{jψ}``, from the shifted polynomials ``p(u + x₀)``, whose roots of
    interest satisfy ``|u| ≤ γ + |x₀|``.
    """
    if apex is not None:
        p0 = _taylor_shift(p0, apex)
        q = _taylor_shift(q, apex)
        gamma = np.exp2(np.ceil(np.log2(gamma + np.abs(apex))))
    N, n1 = p0.shape
    F = np.zeros((N, n1 + q.shape[1] - 1))
    for k in range(n1):
        for j in range(q.shape[1]):
            if k != j:
                F[:, k + j] += math.sin((k - j) * psi) * p0[:, k] * q[:, j]
    H = F[:, 1:]  # F[:, 0] = p_0 q_0 sin 0 = 0: divide out the root ρ = 0 (s = 0)
    R = _batched_roots(H * gamma[:, None] ** np.arange(H.shape[1])) * gamma[:, None]
    with np.errstate(invalid="ignore"):
        real = (np.abs(R.imag) <= ROOT_TOL * np.maximum(1.0, np.abs(R))) & (R.real >= 0.0)
    e = complex(math.cos(psi), math.sin(psi))
    x0 = 0.0 if apex is None else apex[:, None]
    return np.where(real, x0 + R.real * e, np.nan)


def _chebyshev_u_matrix(n: int) -> FloatArray:
    """``U[m − 1, :]``: ascending monomial coefficients of ``U_{m−1}(x)``, m = 1..n."""
    U = np.zeros((n, n))
    U[0, 0] = 1.0
    if n > 1:
        U[1, 1] = 2.0
    for m in range(2, n):
        U[m, 1:] = 2.0 * U[m - 1, :-1]
        U[m] -= U[m - 2]
    return U


def _frequency_circle_points(
    p0: FloatArray, q: FloatArray, omega: float | FloatArray
) -> ComplexArray:
    """Non-real points ``|s| = ω_max`` where ``Im(p₀(s) conj q(s)) = 0``, ``(N, n − 1)``.

    ``ω_max`` is one radius for every row or one per row (shape ``(N,)``).
    """
    N, n1 = p0.shape
    n = n1 - 1
    if np.ndim(omega) != 0:
        omega = np.asarray(omega, dtype=float)[:, None]
    pw = p0 * omega ** np.arange(n1)
    qw = q * omega ** np.arange(q.shape[1])
    c = np.zeros((N, n))  # c[:, m - 1] multiplies sin(mθ), m = 1..n
    for k in range(n1):
        for j in range(q.shape[1]):
            m = k - j
            if m > 0:
                c[:, m - 1] += pw[:, k] * qw[:, j]
            elif m < 0:
                c[:, -m - 1] -= pw[:, k] * qw[:, j]
    X = c @ _chebyshev_u_matrix(n)  # Σ c_m U_{m-1}(x), x = cos θ (|x| ≤ 1 relevant)
    x = _batched_roots(X)
    # far from [−1, 1] the sum cancels to 0 (then 1/|z| = inf and s = NaN: not on the circle)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = x + np.sqrt(x * x - 1.0)  # z + 1/z = 2x; the other root is 1/z
        rad = np.abs(z)
        on = (np.abs(rad - 1.0) <= ROOT_TOL) | (np.abs(1.0 / rad - 1.0) <= ROOT_TOL)
        s = omega * z / rad
    return np.where(on, s, np.nan)


def _candidates(
    p0: FloatArray, q: FloatArray, region: PoleRegion, gamma: FloatArray, lo: float, hi: float
) -> FloatArray:
    """Every real ``d = −p₀(s)/q(s)`` in ``(lo, hi)`` at a region-boundary point, NaN-padded.

    Points of the boundary curves that lie clearly outside the region's closure (by
    more than ``ROOT_TOL max(1, |s|)``: e.g. the part of the decay line outside the
    damping sector, or ``s = 0`` with a decay limit) are dropped: a pole crossing a
    curve there is outside the region on both sides, so membership cannot change and
    the per-point method would only merge the two neighbouring segments again.
    """
    N = p0.shape[0]
    pts = [_decay_line_points(p0, q, region.decay, gamma)]
    direct = [-region.decay, 0.0]
    if region.damping_ratio > 0.0:
        pts.append(_damping_ray_points(p0, q, math.pi - region.sector_angle, gamma))
    if math.isfinite(region.frequency):
        pts.append(_frequency_circle_points(p0, q, region.frequency))
        direct += [-region.frequency, region.frequency]
    pts.append(np.broadcast_to(np.array(direct, dtype=complex), (N, len(direct))))
    s_all = np.concatenate(pts, axis=1)
    out = np.full(s_all.shape, np.nan)
    row, col = np.nonzero(np.isfinite(s_all))
    s = s_all[row, col]
    Ps = _horner(p0[row], s[:, None])[:, 0]
    Qs = _horner(q[row], s[:, None])[:, 0]
    ok = Qs != 0.0
    d = -Ps / np.where(ok, Qs, 1.0)
    ok &= np.abs(d.imag) <= IMAG_TOL * np.maximum(1.0, np.abs(d.real))
    ok &= (d.real > lo) & (d.real < hi)
    ok[ok] = region.distances(s[ok]) >= -ROOT_TOL * np.maximum(1.0, np.abs(s[ok]))
    out[row[ok], col[ok]] = d.real[ok]
    return out


def _level_candidates(
    p0: FloatArray,
    q: FloatArray,
    region: PoleRegion,
    gamma: FloatArray,
    lo: float,
    hi: float,
    mu: FloatArray,
) -> FloatArray:
    """Every real ``d`` in ``(lo, hi)`` with a root of ``p₀ + d q`` on a curve of ``K(μ)``.

    The batched :func:`rwsteer.design.damping._level_candidates`: the curves of
    :func:`~rwsteer.design._damping_common.level_curves` at the level ``mu[k]`` of each
    row, their real points evaluated directly, points clearly outside ``K(μ)`` dropped.
    NaN-padded ``(N, K)``.
    """
    N = p0.shape[0]
    curves = level_curves(region, mu)
    # s = c + jω: the decay line of σ = −c
    cols = [_decay_line_points(p0, q, -curves.abscissa, gamma)]
    direct = [curves.abscissa, curves.apex]

    def scatter(rows: IntArray, pts: ComplexArray) -> None:
        out = np.full((N, pts.shape[1]), complex(np.nan, np.nan))
        out[rows] = pts
        cols.append(out)

    rows = np.flatnonzero(np.isfinite(curves.apex))
    if rows.size:
        x0 = curves.apex[rows]
        scatter(rows, _damping_ray_points(p0[rows], q[rows], curves.psi, gamma[rows], x0))
    for j in range(curves.radii.shape[1]):
        r = curves.radii[:, j]
        rows = np.flatnonzero(np.isfinite(r))
        if rows.size:
            scatter(rows, _frequency_circle_points(p0[rows], q[rows], r[rows]))
        direct += [-r, r]
    cols.append(np.stack(direct, axis=1).astype(complex))
    s_all = np.concatenate(cols, axis=1)
    out = np.full(s_all.shape, np.nan)
    row, col = np.nonzero(np.isfinite(s_all))
    s = s_all[row, col]
    Ps = _horner(p0[row], s[:, None])[:, 0]
    Qs = _horner(q[row], s[:, None])[:, 0]
    ok = Qs != 0.0
    d = -Ps / np.where(ok, Qs, 1.0)
    ok &= np.abs(d.imag) <= IMAG_TOL * np.maximum(1.0, np.abs(d.real))
    ok &= (d.real > lo) & (d.real < hi)
    ok[ok] = level_keep(region, s[ok], mu[row[ok]])
    out[row[ok], col[ok]] = d.real[ok]
    return out


# ---------------------------------------------------------------------- membership
def _contains(region: PoleRegion, eig: ComplexArray) -> BoolArray:
    """Row-wise :meth:`PoleRegion.contains` (``tol = 0``) for eigenvalues ``(K, n)``."""
    inside: BoolArray = region.distances(eig).min(axis=-1) >= 0.0
    if region.decay == 0.0:
        inside &= ~np.any(eig.real >= 0.0, axis=-1)
    return inside


def _eig_at(A0: FloatArray, M: FloatArray, rows: IntArray, d: FloatArray) -> ComplexArray:
    """Eigenvalues of ``A0[rows] + d M[rows]``, shape ``(rows.size, n)``."""
    if rows.size == 0:
        return np.zeros((0, A0.shape[1]), dtype=complex)
    ev: ComplexArray = np.linalg.eigvals(A0[rows] + d[:, None, None] * M[rows]).astype(complex)
    return ev


def _check_lower_ends(
    A0: FloatArray,
    M: FloatArray,
    region: PoleRegion,
    a: FloatArray,
    at_lo: IntArray,
    step: IntArray,
    lo: float,
) -> tuple[BoolArray, BoolArray, ComplexArray, ComplexArray, FloatArray]:
    """Membership at ``lo`` (rows ``at_lo``) and the first step into ``[a, b]`` (``step``).

    Returns ``lo_ok``, ``step_ok``, the eigenvalues at ``lo`` and at the step
    ``a + 1e-9 max(1, |a|)``, and the step values, in one eigenvalue call. The step is
    accepted when it is inside and ``a − 1e-6 max(1, |a|)`` is not, exactly as the first
    try of the per-point ``_polish_lower_end`` (same arithmetic, same order).
    """
    scale = np.maximum(1.0, np.abs(a[step]))
    d_in = a[step] + SAFETY * scale
    d_out = a[step] - 1e3 * SAFETY * scale
    ev = _eig_at(
        A0,
        M,
        np.concatenate([at_lo, step, step]),
        np.concatenate([np.full(at_lo.size, lo), d_in, d_out]),
    )
    inside = _contains(region, ev)
    n_lo, n_st = at_lo.size, step.size
    step_ok = inside[n_lo : n_lo + n_st] & ~inside[n_lo + n_st :]
    return inside[:n_lo], step_ok, ev[:n_lo], ev[n_lo : n_lo + n_st], d_in


def _segments(cands: FloatArray, lo: float, hi: float) -> tuple[IntArray, FloatArray, FloatArray]:
    """Segments between consecutive candidates of each row (NaN-padded ``(N, K)``).

    Returns ``(row, a, b)`` in row-major order (increasing ``d`` per row); exact
    duplicates are skipped, as by :func:`numpy.unique` in the per-point code.
    """
    N = cands.shape[0]
    grid = np.sort(
        np.concatenate([np.full((N, 1), lo), cands, np.full((N, 1), hi)], axis=1), axis=1
    )  # NaN sort last
    a_all, b_all = grid[:, :-1], grid[:, 1:]
    with np.errstate(invalid="ignore"):
        seg = np.isfinite(b_all) & (b_all > a_all)
    seg_row, seg_col = np.nonzero(seg)
    return seg_row, a_all[seg_row, seg_col], b_all[seg_row, seg_col]


def _merge(
    seg_row: IntArray, seg_a: FloatArray, seg_b: FloatArray, seg_in: BoolArray, N: int
) -> tuple[IntArray, FloatArray, FloatArray, IntArray]:
    """Consecutive inside segments merged into intervals ``(row, a, b)``, and per-row bounds.

    ``bounds[k] : bounds[k + 1]`` indexes the intervals of row ``k``.
    """
    same_row_prev = np.zeros(seg_row.size, dtype=bool)
    same_row_prev[1:] = seg_row[1:] == seg_row[:-1]
    same_row_next = np.zeros(seg_row.size, dtype=bool)
    same_row_next[:-1] = same_row_prev[1:]
    prev_in = np.zeros(seg_row.size, dtype=bool)
    prev_in[1:] = seg_in[:-1]
    next_in = np.zeros(seg_row.size, dtype=bool)
    next_in[:-1] = seg_in[1:]
    starts = np.flatnonzero(seg_in & ~(same_row_prev & prev_in))
    ends = np.flatnonzero(seg_in & ~(same_row_next & next_in))
    iv_row = seg_row[starts]
    bounds = np.searchsorted(iv_row, np.arange(N + 1))
    return iv_row, seg_a[starts], seg_b[ends], bounds


# ---------------------------------------------------------------- best margin
def _breakaway_points(
    p0: FloatArray, q: FloatArray, gamma: FloatArray, lo: float, hi: float
) -> tuple[IntArray, FloatArray]:
    """Root-locus breakaways ``d ∈ [lo, hi]`` of each row, as ``(row, d)``, increasing.

    The batched :func:`rwsteer.design.damping._breakaways`: double roots of ``p₀ + d q``,
    ``W = p₀′ q − p₀ q′ = 0`` with ``d = −p₀(s)/q(s)`` real, the variable scaled by ``γ``.
    """
    n1 = p0.shape[1]
    dp = p0[:, 1:] * np.arange(1, n1)
    dq = q[:, 1:] * np.arange(1, q.shape[1])
    W = _polysub(_polymul(dp, q), _polymul(p0, dq))
    S = _batched_roots(W * gamma[:, None] ** np.arange(W.shape[1])) * gamma[:, None]
    row, col = np.nonzero(np.isfinite(S))
    s = S[row, col]
    Ps = _horner(p0[row], s[:, None])[:, 0]
    Qs = _horner(q[row], s[:, None])[:, 0]
    ok = Qs != 0.0
    d = -Ps / np.where(ok, Qs, 1.0)
    ok &= np.abs(d.imag) <= IMAG_TOL * np.maximum(1.0, np.abs(d.real))
    ok &= (d.real >= lo) & (d.real <= hi)
    row, d_ok = row[ok], d.real[ok]
    order = np.lexsort((d_ok, row))
    return row[order], d_ok[order]


class _Best:
    """Best ``(d, margin)`` per row so far, over the allowed dampings of each row.

    A damping is allowed in the row's domain (``dom_a``, ``dom_b``, ``(R, D)``
    NaN-padded: the shrunk stable set, or ``[lo, hi]``) and, where the row has a
    stable set, with every pole stable. A point replaces the best only if strictly
    better, and among the points of one call the first best one of each row counts:
    the result equals the per-point scan of the same points in the same order.
    """

    def __init__(
        self,
        A0: FloatArray,
        M: FloatArray,
        region: PoleRegion,
        dom_a: FloatArray,
        dom_b: FloatArray,
        stable: BoolArray,
    ) -> None:
        self.A0, self.M, self.region = A0, M, region
        self.dom_a, self.dom_b, self.stable = dom_a, dom_b, stable
        self.d = np.full(A0.shape[0], np.nan)
        self.m = np.full(A0.shape[0], -np.inf)

    def consider(self, rows: IntArray, d: FloatArray) -> FloatArray:
        """Margins at ``d`` [1/s] (rows ``rows``); updates the best of each row."""
        eig = _eig_at(self.A0, self.M, rows, d)
        m: FloatArray = self.region.distances(eig).min(axis=-1)
        allowed = in_domain(d, self.dom_a[rows], self.dom_b[rows])
        allowed &= ~self.stable[rows] | np.all(eig.real < 0.0, axis=-1)
        r, dd, mm = rows[allowed], d[allowed], m[allowed]
        if r.size:
            order = np.lexsort((-mm, r))  # by row, best first, ties in the given order
            first = np.ones(r.size, dtype=bool)
            first[1:] = r[order][1:] != r[order][:-1]
            idx = order[first]
            idx = idx[mm[idx] > self.m[r[idx]]]
            self.d[r[idx]] = dd[idx]
            self.m[r[idx]] = mm[idx]
        return m


def _stable_sets(
    A0: FloatArray,
    M: FloatArray,
    p0: FloatArray,
    q: FloatArray,
    gamma: FloatArray,
    lo: float,
    hi: float,
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Every stable interval of each row, ``(row, a, b)``.

    The feasible intervals of the stability region ``PoleRegion()`` by the batched
    method: the per-point code calls ``feasible_damping_intervals`` with it.
    """
    stability = PoleRegion()
    seg_row, seg_a, seg_b = _segments(_candidates(p0, q, stability, gamma, lo, hi), lo, hi)
    seg_in = _contains(stability, _eig_at(A0, M, seg_row, 0.5 * (seg_a + seg_b)))
    iv_row, iv_a, iv_b, _ = _merge(seg_row, seg_a, seg_b, seg_in, A0.shape[0])
    return iv_row, iv_a, iv_b


def _padded(row: IntArray, x: FloatArray, R: int) -> FloatArray:
    """Values ``x`` grouped by ``row`` (sorted) into an ``(R, D)`` NaN-padded array."""
    counts = np.bincount(row, minlength=R)
    out = np.full((R, max(int(counts.max(initial=0)), 1)), np.nan)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out[row, np.arange(row.size) - start[row]] = x
    return out


def _best_margin_rows(
    A0: FloatArray,
    M: FloatArray,
    p0: FloatArray,
    q: FloatArray,
    gamma: FloatArray,
    region: PoleRegion,
    lo: float,
    hi: float,
) -> tuple[FloatArray, int]:
    """The per-point ``_best_margin`` for every row (rows with no feasible ``d``), batched.

    The same steps, points and order as the per-point search of
    :mod:`rwsteer.design.damping` ("Best margin"), with each level of all rows in one
    candidate computation and three eigenvalue calls; a row leaves the iteration when
    its level set is empty. Returns the dampings and the number of levels used.
    """
    R = A0.shape[0]
    st_row, st_a, st_b = _stable_sets(A0, M, p0, q, gamma, lo, hi)
    stable = np.bincount(st_row, minlength=R) > 0
    sa, sb = stable_domain(st_a, st_b, lo, hi)
    unst = np.flatnonzero(~stable)
    dom_row = np.concatenate([st_row, unst])
    dom_a = np.concatenate([sa, np.full(unst.size, lo)])
    dom_b = np.concatenate([sb, np.full(unst.size, hi)])
    order = np.lexsort((dom_a, dom_row))
    dom_row, dom_a, dom_b = dom_row[order], dom_a[order], dom_b[order]
    best = _Best(A0, M, region, _padded(dom_row, dom_a, R), _padded(dom_row, dom_b, R), stable)
    bk_row, bk_d = _breakaway_points(p0, q, gamma, lo, hi)
    best.consider(
        np.concatenate([dom_row, dom_row, dom_row, bk_row]),
        np.concatenate([dom_a, dom_b, 0.5 * (dom_a + dom_b), bk_d]),
    )
    # domain ends inside (lo, hi) are candidates of every level (NaN elsewhere)
    with np.errstate(invalid="ignore"):
        ends = np.concatenate([best.dom_a, best.dom_b], axis=1)
        ends = np.where((ends > lo) & (ends < hi), ends, np.nan)
    active = np.flatnonzero(np.isfinite(best.m))  # as per point: none left out in practice
    n_levels = 0
    for _ in range(MAX_LEVELS):
        if active.size == 0:
            break
        level = best.m[active] + margin_step(best.m[active])
        cands = _level_candidates(p0[active], q[active], region, gamma[active], lo, hi, level)
        seg_row, seg_a, seg_b = _segments(np.concatenate([cands, ends[active]], axis=1), lo, hi)
        mids = 0.5 * (seg_a + seg_b)
        rows = active[seg_row]
        ms = best.consider(rows, mids)
        inside = in_domain(mids, best.dom_a[rows], best.dom_b[rows]) & (ms >= level[seg_row])
        iv_row, ia, ib, bounds = _merge(seg_row, seg_a, seg_b, inside, active.size)
        has = bounds[1:] > bounds[:-1]
        if not has.any():
            break
        n_levels += 1
        rows = active[iv_row]
        h = 1e-3 * (ib - ia)
        pts = np.stack([ia, ia + h, ib - h, ib], axis=1)
        m_ends = best.consider(np.repeat(rows, 4), pts.ravel()).reshape(pts.shape)
        apex = tangent_points(ia, h, m_ends, ib)
        fin = np.isfinite(apex)
        best.consider(rows[fin], apex[fin])
        active = active[has]
    return best.d, n_levels


# --------------------------------------------------------------------------- solver
def solve_damping_batch(
    A0: FloatArray,
    M: FloatArray,
    region: PoleRegion,
    lo: float,
    hi: float,
    *,
    polish: PolishFn,
) -> BatchSolution:
    """Feasible intervals and smallest feasible ``d`` of ``N`` affine families at once.

    Row ``k`` gives the same result as the per-point ``_solve_one(A0[k], M[k], region,
    lo, hi)`` of :mod:`rwsteer.design.damping` (up to polynomial root-finding
    round-off in the interval ends), with every step batched over the rows: the
    candidates (exact boundary crossings), the membership at every midpoint between
    consecutive candidates (one eigenvalue call over all rows' midpoints), the lower
    end of the first feasible interval and the first step ``a + 1e-9 max(1, |a|)``
    into it. Only rows where that step fails are handed to the per-point ``polish``
    (rare); infeasible rows get the best-margin search of the per-point
    ``_best_margin``, batched (module docstring), in chunks of 4096 rows.

    Parameters
    ----------
    A0, M
        Shapes ``(N, n, n)``; every ``M[k]`` of rank at most one (as the synthetic
        damping family of the emulation loop is by construction).
    region
        Pole region.
    lo, hi
        Closed search range ``0 ≤ lo < hi`` [N m s/rad] (validated by the caller).
    polish
        The per-point lower-end polish (``_polish_lower_end``).

    Returns
    -------
    BatchSolution

    Raises
    ------
    ValueError
        Mismatched shapes or non-finite matrix entries.
    """
    A0 = np.asarray(A0, dtype=float)
    M = np.asarray(M, dtype=float)
    if A0.ndim != 3 or A0.shape[1] != A0.shape[2] or M.shape != A0.shape:
        raise ValueError(
            f"A0 and M must be stacks of square matrices of equal shape (N, n, n), "
            f"got {A0.shape} and {M.shape}"
        )
    if not (np.all(np.isfinite(A0)) and np.all(np.isfinite(M))):
        raise ValueError("A0 and M must have finite entries")
    N, n, _ = A0.shape
    if N == 0:
        return BatchSolution(
            damping=np.zeros(0),
            feasible=np.zeros(0, dtype=bool),
            intervals=(),
            eigenvalues=np.zeros((0, n), dtype=complex),
            n_polished=0,
            n_fallback=0,
            n_levels=0,
        )

    # ---- candidates and the midpoint grid
    p0, q = affine_charpoly(A0, M)
    gamma = _pole_bound(A0, M, hi)
    cands = _candidates(p0, q, region, gamma, lo, hi)
    seg_row, seg_a, seg_b = _segments(cands, lo, hi)
    seg_in = _contains(region, _eig_at(A0, M, seg_row, 0.5 * (seg_a + seg_b)))

    # ---- merge consecutive inside segments into intervals
    _, iv_a, iv_b, bounds = _merge(seg_row, seg_a, seg_b, seg_in, N)
    pairs = list(zip(iv_a.tolist(), iv_b.tolist(), strict=True))
    intervals = tuple(tuple(pairs[bounds[k] : bounds[k + 1]]) for k in range(N))
    feasible = bounds[1:] > bounds[:-1]

    # ---- d*: the lower end of the first interval, stepped just inside
    damping = np.full(N, np.nan)
    eig = np.zeros((N, n), dtype=complex)
    done = np.zeros(N, dtype=bool)
    f_rows = np.flatnonzero(feasible)
    first = bounds[:-1][f_rows]
    a = np.full(N, np.nan)
    b = np.full(N, np.nan)
    a[f_rows] = iv_a[first]
    b[f_rows] = iv_b[first]
    # Lower end at lo: d* = lo when lo itself is inside. Elsewhere the first step of
    # _polish_lower_end: d = a + 1e-9 max(1, |a|) inside and a − 1e-6 max(1, |a|) not.
    # One eigenvalue call for both kinds of rows; rows at lo with lo outside take the
    # step in a second (normally empty) call; rows where the step fails are polished
    # per point.
    at_lo = f_rows[a[f_rows] == lo]
    step = f_rows[a[f_rows] != lo]
    lo_ok, st_ok, ev_lo, ev_st, d_st = _check_lower_ends(A0, M, region, a, at_lo, step, lo)
    step2 = at_lo[~lo_ok]
    _, st2_ok, _, ev_st2, d_st2 = _check_lower_ends(A0, M, region, a, step2[:0], step2, lo)
    for rows, ok, d_ok, ev_ok in (
        (at_lo, lo_ok, np.full(at_lo.size, lo), ev_lo),
        (step, st_ok, d_st, ev_st),
        (step2, st2_ok, d_st2, ev_st2),
    ):
        damping[rows[ok]] = d_ok[ok]
        eig[rows[ok]] = ev_ok[ok]
        done[rows[ok]] = True
    to_polish = np.concatenate([step[~st_ok], step2[~st2_ok]])

    # ---- per-point fallbacks (rare)
    for k in to_polish.tolist():
        damping[k] = polish(A0[k], M[k], region, float(a[k]), float(b[k]))
    infeasible = np.flatnonzero(~feasible)
    n_levels = 0
    for start in range(0, infeasible.size, _LEVEL_CHUNK):
        rows = infeasible[start : start + _LEVEL_CHUNK]
        damping[rows], used = _best_margin_rows(
            A0[rows], M[rows], p0[rows], q[rows], gamma[rows], region, lo, hi
        )
        n_levels = max(n_levels, used)
    rest = np.flatnonzero(~done)
    eig[rest] = _eig_at(A0, M, rest, damping[rest])
    return BatchSolution(
        damping=damping,
        feasible=feasible,
        intervals=intervals,
        eigenvalues=eig,
        n_polished=int(to_polish.size),
        n_fallback=int(infeasible.size),
        n_levels=n_levels,
    )
