"""Optimal synthetic damping of the emulation loop for a pole region.

The emulation voltage law is linear in the synthetic viscous friction ``d``, and
``d`` only enters the gain on ``φ̇``. The closed loop is therefore a rank-one affine
family ``A_cl(d) = A₀ + d M`` and its characteristic polynomial is affine in ``d``:

    p(s, d) = det(s I − A₀ − d M) = p₀(s) + d q(s).

A pole lies on the boundary of a :class:`~rwsteer.design.PoleRegion` only where
``d = −p₀(s) / q(s)`` is real for some ``s`` on that boundary (the decay line
``s = −σ + jω``, the damping ray ``s = ρ e^{j(π − arccos ζ)}``, the frequency circle
``|s| = ω_max``). Each condition is a real polynomial equation in one variable, so
every value of ``d`` at which region membership can change is found exactly by
polynomial root finding — no bisection. Between consecutive candidates membership
is constant and is decided by one eigenvalue evaluation at the midpoint. This gives
every feasible interval of ``d`` in the search range (the feasible set need not be
an interval: extra damping can destabilise at high speed).

``p₀`` and ``q`` come from the controller-Hessenberg reduction of
:func:`rwsteer.design._linalg.affine_charpoly` (no eigenvalues, no difference of two
characteristic polynomials), the same coefficients as the batched solver of
:mod:`rwsteer.design._damping_batch` uses.

Best margin
-----------
When no ``d`` in ``[d_lo, d_hi]`` puts every pole in the region, the result is the
damping of the best *margin*

    m(d) = min_i δ(s_i(d)),   δ(s) = min(−Re s − σ, g_ζ(s), ω − |s|)   [1/s],

the signed distance of the worst pole to the region
(:meth:`~rwsteer.design.PoleRegion.distances`: ``g_ζ`` is the signed Euclidean
distance to the damping sector; inside the region ``δ`` is the exact distance to its
boundary, so ``m > 0`` exactly when every pole is inside, as for
:meth:`~rwsteer.design.PoleRegion.margin`). Stable beats unstable: where some ``d`` in
the range makes every pole strictly stable, ``m`` is maximised over the stable set
``S`` only (found exactly, as the feasible intervals of the stability region), each end
of ``S`` inside the range moved ``1e-9`` relative inward as ``d*`` is moved into a
feasible interval; otherwise over the whole range.

``m`` is continuous and piecewise smooth; its maximum lies at an end of the range or of
``S``, at a root-locus breakaway (a double pole, where ``m`` has a square-root cusp), where
two poles (or two constraints of one pole) are equally worst, or where a pole's locus
touches a level curve ``δ(s) = μ*`` tangentially — a smooth interior maximum, e.g. a
complex pair whose decay is stationary in ``d``. That last kind is no crossing of the
region boundary ``δ = 0``, so the search works on level sets instead:
``{d : m(d) ≥ μ}`` is found *exactly* like the feasible intervals, with the region
replaced by ``K(μ) = {s : δ(s) ≥ μ}`` — the half-plane ``Re s ≤ −(σ + μ)``, the sector
moved by ``μ`` (for ``μ < 0`` its ``|μ|``-neighbourhood, with the arc ``|s| = |μ|``) and
the disc ``|s| ≤ ω − μ``; see :mod:`rwsteer.design._damping_common`. Starting from the
best of the ends, the midpoints of ``S`` and the breakaways (roots of
``p₀′ q − p₀ q′``), each level ``μ = best + τ``, ``τ = 1e-9 max(1, |best|)`` [1/s], is
solved; the margin is evaluated at the midpoint of every segment, at both ends of every
interval of the level set and a thousandth of its width inside them, and where the two
end slopes' lines meet (exact at a V-shaped maximum; the midpoint is exact at a
parabolic one), and the best of these becomes the next ``best``. An empty level set
proves that no ``d`` has a margin ``≥ best + τ``: the returned ``d`` is within ``τ`` of
the global maximum (up to the polynomial root finding that decides every level, and to
the eigenvalue round-off of the margins, ``~sqrt(eps) ‖A_cl‖`` at a double pole). A
handful of levels suffice (at most 7 observed on random machines; the bound is 200).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..models.linear import linearize_sweep, sorted_poles
from ..models.parameters import ParameterError, Parameters, validate_speeds
from ._damping_batch import solve_damping_batch
from ._damping_common import (
    MAX_LEVELS,
    ROOT_TOL,
    SAFETY,
    candidates_on_curve,
    in_domain,
    level_curves,
    level_keep,
    margin_step,
    stable_domain,
    tangent_points,
    trim_leading,
)
from ._damping_common import charpoly_pair as _affine_charpoly
from .emulation import EmulationLaw, emulation_gains
from .regions import PoleRegion

__all__ = [
    "DEFAULT_DAMPING_RANGE",
    "DampingResult",
    "DampingSchedule",
    "damping_schedule",
    "emulation_closed_loop_family",
    "feasible_damping_intervals",
    "optimal_damping",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

DEFAULT_DAMPING_RANGE: tuple[float, float] = (0.0, 20.0)
"""Default search range of the synthetic viscous friction at the hand wheel [N m s/rad].

Twenty N m s/rad is about nine times the back-EMF damping of the reference motor
felt at the hand wheel; beyond it the hand wheel feels locked.
"""


def _compose(coeffs: ArrayLike, a: complex, b: complex) -> NDArray[np.complex128]:
    """Coefficients (highest first) of ``p(a + b t)`` for ``p`` given by ``coeffs``."""
    out = np.zeros(1, dtype=complex)
    lin = np.array([b, a], dtype=complex)
    for c in np.asarray(coeffs, dtype=complex):
        out = np.polyadd(np.polymul(out, lin), [c])
    return out


def _real_roots(coeffs: ArrayLike, *, nonnegative: bool, rmax: float) -> FloatArray:
    c = trim_leading(np.real_if_close(np.asarray(coeffs)), rmax)
    if c.size <= 1:
        return np.zeros(0)
    scale = np.max(np.abs(c))
    roots = np.roots(c / scale)
    keep = np.abs(roots.imag) <= ROOT_TOL * np.maximum(1.0, np.abs(roots))
    r: FloatArray = roots.real[keep]
    return r[r >= 0] if nonnegative else r


def _circle_points(p0: FloatArray, q: FloatArray, om: float) -> ComplexArray:
    """Non-real points ``|s| = ω`` where ``d = −p₀(s)/q(s)`` may be real.

    With ``s = ω z``, ``|z| = 1``: ``P(ωz) Q(ω/z) − P(ω/z) Q(ωz) = 0``, times ``zⁿ``.
    """
    n = max(len(p0), len(q)) - 1
    Pz = np.array([c * om ** (len(p0) - 1 - k) for k, c in enumerate(p0)])  # P(ω z)
    Qz = np.array([c * om ** (len(q) - 1 - k) for k, c in enumerate(q)])
    # z^n P(ω/z) has the reversed coefficient list (padded to degree n)
    Pr = np.concatenate([np.zeros(n + 1 - len(Pz)), Pz])[::-1]
    Qr = np.concatenate([np.zeros(n + 1 - len(Qz)), Qz])[::-1]
    G = np.asarray(np.polyadd(np.polymul(Pz, Qr), -np.polymul(Pr, Qz)), dtype=float)
    G = trim_leading(G, 1e6)  # z = s / ω: only |z| close to 1 matters
    gmax = float(np.max(np.abs(G))) if G.size > 1 else 0.0
    if gmax == 0.0:
        return np.zeros(0, dtype=complex)
    z = np.roots(G / gmax)
    on_circle = z[np.abs(np.abs(z) - 1.0) <= ROOT_TOL]
    out: ComplexArray = om * on_circle / np.abs(on_circle)
    return out


def _boundary_candidates(
    p0: FloatArray, q: FloatArray, region: PoleRegion, pole_bound: float = math.inf
) -> list[float]:
    """Every ``d`` at which a root of ``p₀ + d q`` lies on the region boundary.

    ``pole_bound`` bounds every closed-loop pole magnitude over the search range [1/s];
    polynomial roots beyond ``1e4`` times it are treated as round-off (see
    :func:`~rwsteer.design._damping_common.trim_leading`).
    """
    cands: list[float] = []
    rmax = 1e4 * (1.0 + region.decay + pole_bound)
    # decay line s = -σ + jω, ω >= 0 (the polynomial has real coefficients: symmetric)
    P = _compose(p0, -region.decay, 1j)
    Q = _compose(q, -region.decay, 1j)
    F = np.polymul(P, np.conj(Q)).imag
    w = _real_roots(F, nonnegative=True, rmax=rmax)
    cands += candidates_on_curve(p0, q, -region.decay + 1j * w)
    # damping ray s = ρ e^{jψ}, ψ = π − arccos ζ
    if region.damping_ratio > 0:
        e = complex(
            math.cos(math.pi - region.sector_angle), math.sin(math.pi - region.sector_angle)
        )
        P = _compose(p0, 0.0, e)
        Q = _compose(q, 0.0, e)
        F = np.polymul(P, np.conj(Q)).imag
        rho = _real_roots(F, nonnegative=True, rmax=rmax)
        cands += candidates_on_curve(p0, q, rho * e)
    # frequency circle s = ω z, |z| = 1
    if math.isfinite(region.frequency):
        om = region.frequency
        cands += candidates_on_curve(p0, q, _circle_points(p0, q, om))
        # real crossings of the circle, computed directly (exact, no root finding)
        cands += candidates_on_curve(p0, q, np.array([-om, om], dtype=complex))
    # real crossings of the decay line and of the origin, computed directly
    cands += candidates_on_curve(p0, q, np.array([-region.decay, 0.0], dtype=complex))
    return cands


def feasible_damping_intervals(
    A0: ArrayLike,
    M: ArrayLike,
    region: PoleRegion,
    d_range: tuple[float, float] = DEFAULT_DAMPING_RANGE,
) -> list[tuple[float, float]]:
    """Every interval of ``d`` in ``d_range`` where ``A₀ + d M`` has its poles in ``region``.

    Parameters
    ----------
    A0, M
        ``(n, n)`` matrices, ``M`` of rank one (as for the synthetic damping).
    region
        Pole region.
    d_range
        Closed search range ``(d_lo, d_hi)``.

    Returns
    -------
    list of (float, float)
        Disjoint closed intervals in increasing order (possibly empty). Endpoints
        inside the search range are exact boundary values (a pole on the region
        boundary), up to polynomial root-finding round-off.
    """
    A0 = np.asarray(A0, dtype=float)
    M = np.asarray(M, dtype=float)
    lo, hi = _check_range(d_range)
    if np.linalg.matrix_rank(M) > 1:
        raise ParameterError("M must have rank one for the exact boundary method")
    p0, q = _affine_charpoly(A0, M)
    bound = float(np.linalg.norm(A0, 2) + hi * np.linalg.norm(M, 2))
    cands = [c for c in _boundary_candidates(p0, q, region, bound) if lo < c < hi]
    grid = np.unique(np.array([lo, *cands, hi]))
    intervals: list[tuple[float, float]] = []
    for a, b in itertools.pairwise(grid):
        mid = 0.5 * (a + b)
        if region.contains(np.linalg.eigvals(A0 + mid * M)):
            if intervals and intervals[-1][1] == a:
                intervals[-1] = (intervals[-1][0], float(b))
            else:
                intervals.append((float(a), float(b)))
    return intervals


def _check_range(d_range: tuple[float, float]) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in d_range)
    except (TypeError, ValueError):
        raise ParameterError(
            f"d_range = {d_range!r} is not allowed; allowed: (d_lo, d_hi) with 0 <= d_lo < d_hi"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ParameterError(
            f"d_range = ({lo!r}, {hi!r}) N m s/rad is not allowed; "
            "allowed: finite, 0 <= d_lo < d_hi"
        )
    _validate.in_range("damping", hi, name="d_range[1]")  # the same bounds as a fixed damping
    return lo, hi


@dataclass(frozen=True)
class DampingResult:
    """Optimal synthetic damping at one speed.

    Attributes
    ----------
    speed : float
        Forward speed [m/s].
    damping : float
        Smallest feasible synthetic viscous friction at the hand wheel [N m s/rad]
        (just inside the region); when no ``d`` is feasible, the ``d`` that maximises
        the region margin among the stabilising dampings (among all of the search
        range if none stabilises), to within ``1e-9 max(1, |margin|)`` 1/s (see
        :mod:`rwsteer.design.damping`, "Best margin").
    feasible : bool
        Whether any ``d`` in the search range puts every pole in the region.
    intervals : tuple of (float, float)
        Every feasible interval in the search range.
    margin : float
        Region margin of the poles at ``damping`` [1/s] (> 0 inside).
    poles : numpy.ndarray
        Closed-loop poles at ``damping``, least stable first.
    K : numpy.ndarray
        Emulation gain at ``damping``, ``u = −K x``.
    """

    speed: float
    damping: float
    feasible: bool
    intervals: tuple[tuple[float, float], ...]
    margin: float
    poles: ComplexArray
    K: FloatArray


@dataclass(frozen=True)
class DampingSchedule:
    """Optimal damping ``d*(v)`` over a speed grid (see :func:`damping_schedule`).

    Attributes
    ----------
    speeds : numpy.ndarray
        Speed grid [m/s], shape ``(N,)``.
    damping : numpy.ndarray
        ``d*`` at each speed [N m s/rad], shape ``(N,)``.
    feasible : numpy.ndarray
        Boolean, shape ``(N,)``.
    margin : numpy.ndarray
        Region margin at ``d*`` [1/s], shape ``(N,)``.
    K : numpy.ndarray
        Gains, shape ``(N, n)``.
    poles : numpy.ndarray
        Closed-loop poles, shape ``(N, n)``.
    intervals : tuple
        Feasible intervals at each speed.
    region : PoleRegion
        The region the schedule was designed for.
    d_range : tuple of float
        Search range [N m s/rad].
    """

    speeds: FloatArray
    damping: FloatArray
    feasible: NDArray[np.bool_]
    margin: FloatArray
    K: FloatArray
    poles: ComplexArray
    intervals: tuple[tuple[tuple[float, float], ...], ...]
    region: PoleRegion
    d_range: tuple[float, float]

    def __len__(self) -> int:
        return int(self.speeds.shape[0])

    def __getitem__(self, k: int) -> DampingResult:
        return DampingResult(
            speed=float(self.speeds[k]),
            damping=float(self.damping[k]),
            feasible=bool(self.feasible[k]),
            intervals=self.intervals[k],
            margin=float(self.margin[k]),
            poles=self.poles[k],
            K=self.K[k],
        )

    def at(self, speed: float | ArrayLike) -> FloatArray:
        """Damping linearly interpolated in speed, clamped to the grid's range [N m s/rad]."""
        v = np.asarray(speed, dtype=float)
        return np.asarray(np.interp(v, self.speeds, self.damping), dtype=float)


def emulation_closed_loop_family(
    params: Parameters,
    speeds: ArrayLike,
    *,
    full: bool = False,
    C_F_hat: float | None = None,
    back_emf_compensation: bool = True,
    convention: str = "iso",
    plant_params: Parameters | Sequence[Parameters] | None = None,
    law: EmulationLaw = "virtual-axle",
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Affine closed-loop family of the emulation loop at many speeds.

    Returns
    -------
    tuple of numpy.ndarray
        ``(A0, M, B_u, K0, K1)``: ``A_cl(d) = A0 + d M`` with ``A0 = A − B_u K0``,
        ``M = −B_u K1`` (shapes ``(N, n, n)``), the plant's voltage input column
        ``B_u`` ``(N, n)``, the gain at ``d = 0`` and its derivative in ``d``
        ``(N, n)``. ``plant_params`` lets the plant differ from the controller's
        parameters (robustness studies); by default they are the same. ``law`` is the
        :data:`~rwsteer.design.EmulationLaw` (the paper's by default).
    """
    v = validate_speeds(speeds)
    plant = linearize_sweep(
        "sbw-full" if full else "sbw",
        v,
        params if plant_params is None else plant_params,
        convention=convention,
    )
    kw = dict(
        C_F_hat=C_F_hat,
        back_emf_compensation=back_emf_compensation,
        convention=convention,
        full=full,
        law=law,
    )
    K0 = emulation_gains(params, v, 0.0, **kw)  # type: ignore[arg-type]
    K1 = emulation_gains(params, v, 1.0, **kw) - K0  # type: ignore[arg-type]
    Bu = plant.B[:, :, plant.inputs.index("u")]
    A0 = plant.A - Bu[:, :, None] * K0[:, None, :]
    M = -Bu[:, :, None] * K1[:, None, :]
    return A0, M, Bu, K0, K1


def _line_points(p0: FloatArray, q: FloatArray, a: float, e: complex, rmax: float) -> ComplexArray:
    """Points ``s = a + t e`` (``t ≥ 0``) where ``Im(p₀(s) conj q(s)) = 0`` (``d`` real)."""
    P = _compose(p0, a, e)
    Q = _compose(q, a, e)
    F = np.polymul(P, np.conj(Q)).imag
    t = _real_roots(F, nonnegative=True, rmax=rmax)
    out: ComplexArray = np.asarray(a + t * e, dtype=complex)
    return out


def _level_candidates(
    p0: FloatArray, q: FloatArray, region: PoleRegion, mu: float, pole_bound: float
) -> list[float]:
    """Every ``d`` at which a root of ``p₀ + d q`` lies on a curve bounding ``K(μ)``.

    The curves are those of :func:`~rwsteer.design._damping_common.level_curves`; their
    real points are evaluated directly, and points clearly outside ``K(μ)`` are dropped
    (:func:`~rwsteer.design._damping_common.level_keep`).
    """
    curves = level_curves(region, [mu])
    pts: list[ComplexArray] = []
    c = float(curves.abscissa[0])  # s = c + jω, ω ≥ 0
    rmax = 1e4 * (1.0 + abs(c) + pole_bound)
    pts += [_line_points(p0, q, c, 1j, rmax), np.array([c], dtype=complex)]
    x0 = float(curves.apex[0])
    if math.isfinite(x0):  # s = x₀ + t e^{jψ}, t ≥ 0 (the lower edge: the mirror image)
        e = complex(math.cos(curves.psi), math.sin(curves.psi))
        rmax = 1e4 * (1.0 + abs(x0) + pole_bound)
        pts += [_line_points(p0, q, x0, e, rmax), np.array([x0], dtype=complex)]
    for r in curves.radii[0].tolist():  # |s| = r
        if math.isfinite(r):
            pts += [_circle_points(p0, q, r), np.array([-r, r], dtype=complex)]
    s = np.concatenate(pts)
    return candidates_on_curve(p0, q, s[level_keep(region, s, np.full(s.shape, mu))])


def _margins(
    A0: FloatArray, M: FloatArray, region: PoleRegion, ds: FloatArray
) -> tuple[FloatArray, ComplexArray]:
    """Region margins [1/s] and poles of ``A₀ + d M`` at each ``d`` of ``ds``."""
    ds = np.asarray(ds, dtype=float)
    eig = np.asarray(np.linalg.eigvals(A0[None] + ds[:, None, None] * M[None]), dtype=complex)
    margins: FloatArray = region.distances(eig).min(axis=-1)
    return margins, eig


def _breakaways(
    p0: FloatArray, q: FloatArray, lo: float, hi: float, pole_bound: float
) -> FloatArray:
    """Dampings in ``[lo, hi]`` where two poles meet (root-locus breakaways), increasing.

    There ``p₀ + d q`` has a double root ``s``: ``p₀′ q − p₀ q′ = 0`` and
    ``d = −p₀(s)/q(s)`` real. The margin has a square-root cusp there, often its maximum.
    """
    W = np.asarray(
        np.polyadd(np.polymul(np.polyder(p0), q), -np.polymul(p0, np.polyder(q))), dtype=float
    )
    c = trim_leading(W, 1e4 * (1.0 + pole_bound))
    if c.size <= 1:
        return np.zeros(0)
    roots = np.roots(c / np.max(np.abs(c)))
    return np.sort([d for d in candidates_on_curve(p0, q, roots) if lo <= d <= hi])


def _best_margin(A0: FloatArray, M: FloatArray, region: PoleRegion, lo: float, hi: float) -> float:
    """The damping of the best region margin when no damping reaches the region.

    The per-point reference of the search described in the module docstring ("Best
    margin"); :func:`~rwsteer.design._damping_batch.solve_damping_batch` runs the same
    steps on all infeasible speeds at once.
    """
    p0, q = _affine_charpoly(A0, M)
    bound = float(np.linalg.norm(A0, 2) + hi * np.linalg.norm(M, 2))
    stable_iv = feasible_damping_intervals(A0, M, PoleRegion(), (lo, hi))
    stable = bool(stable_iv)
    if stable:
        ends = np.array(stable_iv)
        dom_a, dom_b = stable_domain(ends[:, 0], ends[:, 1], lo, hi)
    else:
        dom_a, dom_b = np.array([lo]), np.array([hi])
    best_d, best_m = math.nan, -math.inf

    def consider(ds: FloatArray) -> FloatArray:
        """Margins at ``ds``; the first strictly better allowed point becomes the best."""
        nonlocal best_d, best_m
        ms, eig = _margins(A0, M, region, ds)
        allowed = in_domain(ds, dom_a[None], dom_b[None])
        if stable:
            allowed &= np.all(eig.real < 0.0, axis=-1)
        for d, m in zip(ds[allowed].tolist(), ms[allowed].tolist(), strict=True):
            if m > best_m:
                best_d, best_m = d, m
        return ms

    bk = _breakaways(p0, q, lo, hi, bound)
    consider(np.concatenate([dom_a, dom_b, 0.5 * (dom_a + dom_b), bk]))
    dom_ends = [x for x in (*dom_a.tolist(), *dom_b.tolist()) if lo < x < hi]
    for _ in range(MAX_LEVELS):
        if not math.isfinite(best_m):  # no allowed point evaluated (not met in practice)
            break
        level = best_m + float(margin_step(best_m))
        cands = [c for c in _level_candidates(p0, q, region, level, bound) if lo < c < hi]
        grid = np.unique(np.array([lo, *cands, *dom_ends, hi]))
        a, b = grid[:-1], grid[1:]
        mids = 0.5 * (a + b)
        ms = consider(mids)
        inside = in_domain(mids, dom_a[None], dom_b[None]) & (ms >= level)
        intervals: list[list[float]] = []
        for k in np.flatnonzero(inside).tolist():
            if intervals and intervals[-1][1] == a[k]:
                intervals[-1][1] = float(b[k])
            else:
                intervals.append([float(a[k]), float(b[k])])
        if not intervals:
            break
        ia, ib = np.array(intervals).T
        h = 1e-3 * (ib - ia)
        ends = np.stack([ia, ia + h, ib - h, ib], axis=1)
        m_ends = consider(ends.ravel()).reshape(ends.shape)
        apex = tangent_points(ia, h, m_ends, ib)
        consider(apex[np.isfinite(apex)])
    return best_d


def _solve_one(
    A0: FloatArray, M: FloatArray, region: PoleRegion, lo: float, hi: float
) -> tuple[float, bool, tuple[tuple[float, float], ...]]:
    intervals = tuple(feasible_damping_intervals(A0, M, region, (lo, hi)))
    if not intervals:
        return _best_margin(A0, M, region, lo, hi), False, intervals
    a, b = intervals[0]
    if a == lo and region.contains(np.linalg.eigvals(A0 + lo * M)):
        return lo, True, intervals
    return _polish_lower_end(A0, M, region, a, b), True, intervals


def _polish_lower_end(
    A0: FloatArray, M: FloatArray, region: PoleRegion, a: float, b: float
) -> float:
    """Smallest ``d`` just inside the region at the lower end ``a`` of ``[a, b]``.

    ``a`` is an exact boundary value up to root-finding round-off, so a step of
    ``1e-9 a`` normally lands inside; if round-off put ``a`` slightly too high or too
    low, the flip point is located to ``1e-12`` relative between a point known to be
    outside and the interval's midpoint (known inside).
    """

    def inside(d: float) -> bool:
        return region.contains(np.linalg.eigvals(A0 + d * M))

    scale = max(1.0, abs(a))
    d = a + SAFETY * scale
    if inside(d) and not inside(a - 1e3 * SAFETY * scale):
        return d
    outside_pt = a - 1e-3 * scale
    inside_pt = 0.5 * (a + b)
    if inside(outside_pt) or not inside(inside_pt):
        return inside_pt if inside(inside_pt) else d
    while inside_pt - outside_pt > 1e-12 * scale:
        mid = 0.5 * (outside_pt + inside_pt)
        if inside(mid):
            inside_pt = mid
        else:
            outside_pt = mid
    return inside_pt


def damping_schedule(
    params: Parameters,
    speeds: ArrayLike,
    region: PoleRegion | None = None,
    *,
    d_range: tuple[float, float] = DEFAULT_DAMPING_RANGE,
    full: bool = False,
    C_F_hat: float | None = None,
    back_emf_compensation: bool = True,
    convention: str = "iso",
    law: EmulationLaw = "virtual-axle",
) -> DampingSchedule:
    """Smallest synthetic damping putting the emulation loop's poles in a region, per speed.

    Parameters
    ----------
    params
        Machine parameters (plant and controller).
    speeds
        Speed grid [m/s], shape ``(N,)``.
    region
        Pole region; plain stability (``Re s < 0``) when omitted.
    d_range
        Search range of the damping at the hand wheel [N m s/rad].
    full
        Design on the ``sbw-full`` plant (with the winding inductance).
    C_F_hat, back_emf_compensation, convention, law
        As for :func:`~rwsteer.design.emulation_gains` (``law="front-axle"`` is the
        feel-matched law of the ``feel-emulation`` design).

    Returns
    -------
    DampingSchedule
        ``d*(v)``, feasibility, every feasible interval, gains and poles. At a speed
        where no damping reaches the region, ``d*`` is the stabilising damping of the
        best region margin (any damping of the range if none stabilises), found by an
        exact level-set search (module docstring, "Best margin").
    """
    region = PoleRegion() if region is None else _validate.instance("region", region, PoleRegion)
    lo, hi = _check_range(d_range)
    v = validate_speeds(speeds)
    A0, M, _, K0, K1 = emulation_closed_loop_family(
        params,
        v,
        full=full,
        C_F_hat=C_F_hat,
        back_emf_compensation=back_emf_compensation,
        convention=convention,
        law=law,
    )
    # All speeds at once (see rwsteer.design._damping_batch); row k equals
    # _solve_one(A0[k], M[k], region, lo, hi), the per-point reference.
    sol = solve_damping_batch(A0, M, region, lo, hi, polish=_polish_lower_end)
    d = sol.damping
    poles = sorted_poles(sol.eigenvalues)
    margin = region.distances(poles).min(axis=-1)
    return DampingSchedule(
        speeds=v,
        damping=d,
        feasible=sol.feasible,
        margin=margin,
        K=K0 + d[:, None] * K1,
        poles=poles,
        intervals=sol.intervals,
        region=region,
        d_range=(lo, hi),
    )


def optimal_damping(
    params: Parameters,
    speed: float,
    region: PoleRegion | None = None,
    *,
    d_range: tuple[float, float] = DEFAULT_DAMPING_RANGE,
    full: bool = False,
    C_F_hat: float | None = None,
    back_emf_compensation: bool = True,
    convention: str = "iso",
    law: EmulationLaw = "virtual-axle",
) -> DampingResult:
    """Optimal synthetic damping at one speed (see :func:`damping_schedule`).

    Examples
    --------
    >>> from rwsteer.models import Parameters
    >>> from rwsteer.design import PoleRegion, optimal_damping
    >>> res = optimal_damping(Parameters.reference(), 20.0, PoleRegion(decay=0.1))
    >>> res.feasible, res.margin >= 0
    (True, True)
    """
    return damping_schedule(
        params,
        [speed],
        region,
        d_range=d_range,
        full=full,
        C_F_hat=C_F_hat,
        back_emf_compensation=back_emf_compensation,
        convention=convention,
        law=law,
    )[0]
