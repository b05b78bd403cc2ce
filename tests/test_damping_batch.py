"""The batched optimal-damping solver against the per-point method and independent checks.

:func:`rwsteer.design.damping_schedule` runs :mod:`rwsteer.design._damping_batch`, which
vectorises over speeds the exact boundary-crossing method of the per-point
``_solve_one`` in :mod:`rwsteer.design.damping`. References used here:

* the per-point ``_solve_one`` itself ("literal reference"), on ``sbw`` without a
  frequency limit, where its coefficients are reliable;
* the same ``_solve_one`` fed with *exactly rounded* characteristic-polynomial
  coefficients ("exact reference"), computed in rational arithmetic
  (:class:`fractions.Fraction`, Faddeev–LeVerrier on the binary floating-point entries)
  in place of its ``_affine_charpoly``. The per-point ``_affine_charpoly`` leaves
  round-off (~1e-16 relative) in coefficients that are exactly zero for this family —
  the ``s^{n−1}`` coefficient of ``q`` on ``sbw-full`` (``tr M = 0``) and ``q(0)``
  (the hand-wheel angle row) — and ``numpy.roots`` then misplaces or loses crossings
  (a reported bug of the per-point code); with exact coefficients that defect is gone
  and the per-point algorithm is the reference for every region and plant;
* eigenvalues (``numpy.linalg.eigvals``) of ``A0 + d M`` from
  :func:`~rwsteer.design.emulation_closed_loop_family`: ``d*`` inside, ``d* − 1e-3``
  outside, interval ends on the boundary with the membership flipping across them, and
  a dense scan of ``d`` agreeing with the intervals;
* exact rational characteristic polynomials for :func:`affine_charpoly_batch`, and
  ``numpy.roots`` for the batched polynomial roots.

Tolerances (each also stated where used):

* ``END_RTOL = 1e-10``: interval ends and ``d*`` against the per-point reference,
  relative to ``max(1, |d|)``. Both are the same simple root of the crossing equation
  from different root finders (``numpy.roots`` of the degree-``2n − 1`` polynomial
  there, reduced-degree companion matrices here); such roots are accurate to about
  ``1e-13 .. 1e-11`` (observed at most ``5e-12`` over several thousand comparisons on
  the reference and random machines). ``d* = a + 1e-9 max(1, |a|)`` on both sides (so
  a wrong step into the region is caught), or a bisection to ``1e-12``.
* ``MARGIN_ATOL = 1e-6`` [1/s]: margins at ``d*`` differ by the pole sensitivity
  (at most ~1e2 (1/s)/(N m s/rad) here) times the ``d*`` difference (``< 1e-8``).
* ``D_BEST_ATOL = 2e-5`` [N m s/rad]: where no ``d`` is feasible, the best-margin ``d``
  of both; at a smooth maximum the margin fixes ``d`` only to the square root of its
  resolution (see :func:`assert_matches_reference`).
* ``FLIP_RTOL = 1e-6``: the membership flips across an interval end within
  ``1e-6 max(1, |a|)`` — a thousand times the step ``d*`` takes into the region, and
  far above the root accuracy.
* ``BOUNDARY_RTOL = 1e-6``: at an interior interval end some pole is on the region
  boundary, ``|margin| ≤ 1e-6 max(1, max|s|)`` [1/s]; the end is accurate to ~1e-11
  relative and the poles move by ``|ds/dd| Δd``, many orders below this.
* ``COEF_RTOL = 1e-12``: coefficient errors of :func:`affine_charpoly_batch` relative to
  the size of the ``γ``-scaled coefficients (``γ`` bounds the pole moduli), i.e. to
  the polynomial's scale on the disc where its roots lie: a backward-stable reduction
  gives ``n · eps`` times the balancing-limited condition, observed below ``1e-14``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from fractions import Fraction
from unittest import mock

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.typing import NDArray

from rwsteer.design import (
    DEFAULT_DAMPING_RANGE,
    DEFAULT_REGION,
    PoleRegion,
    damping_schedule,
    emulation_closed_loop_family,
    optimal_damping,
)
from rwsteer.design import damping as damping_module
from rwsteer.design._damping_batch import _batched_roots, solve_damping_batch
from rwsteer.design._linalg import affine_charpoly as affine_charpoly_batch
from rwsteer.models import Parameters

from .strategies import near_reference_parameters, physical_parameters

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
Intervals = tuple[tuple[float, float], ...]

REF = Parameters.reference()
LO, HI = DEFAULT_DAMPING_RANGE
SPEEDS = np.arange(1.0, 46.0)  # 1 .. 45 m/s

END_RTOL = 1e-10  # ends and d* vs the per-point reference (docstring)
MARGIN_ATOL = 1e-6  # [1/s] margins at d* vs the reference (docstring)
FLIP_RTOL = 1e-6  # membership flips across an end within this (docstring)
BOUNDARY_RTOL = 1e-6  # |margin| at an interior end, relative to max(1, max|s|)
COEF_RTOL = 1e-12  # charpoly coefficients vs exact rational ones (docstring)
STEP = 1e-3  # d* − STEP must be outside the region (the acceptance test)
D_BEST_ATOL = 1e-6 * max(1.0, HI)  # best-margin d vs the reference (assert_matches_reference)
N_SCAN = 401  # dense scan points over the search range

REGIONS = {
    "stability": PoleRegion(),
    "decay": PoleRegion(decay=0.5),  # infeasible above 30 m/s on the reference machine
    "decay-damping": DEFAULT_REGION,
    "frequency-30": PoleRegion(decay=0.2, damping_ratio=0.2, frequency=30.0),  # sbw: to 23 m/s
    # sbw-full: the electrical pole needs d >= 7.3 to get inside the circle
    "frequency-300": PoleRegion(decay=0.2, damping_ratio=0.2, frequency=300.0),
    "tight": PoleRegion(decay=0.3, damping_ratio=0.5, frequency=8.0),  # circle crossings
}
# Regions where the literal per-point code is reliable on sbw (no frequency circle).
LITERAL_REGIONS = ("stability", "decay", "decay-damping")


# ------------------------------------------------------------------- exact reference
def exact_charpoly(A: Sequence[Sequence[Fraction]]) -> list[Fraction]:
    """``det(sI − A)`` in exact arithmetic, coefficients highest power first.

    Faddeev–LeVerrier: ``N₀ = I``, ``c_k = −tr(A N_{k−1}) / k``, ``N_k = A N_{k−1} + c_k I``.
    """
    n = len(A)

    def matmul(X: list[list[Fraction]], Y: list[list[Fraction]]) -> list[list[Fraction]]:
        return [
            [sum((X[i][m] * Y[m][j] for m in range(n)), Fraction(0)) for j in range(n)]
            for i in range(n)
        ]

    Af = [list(row) for row in A]
    Nk = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    coeffs = [Fraction(1)]
    for k in range(1, n + 1):
        AN = matmul(Af, Nk)
        c = -sum((AN[i][i] for i in range(n)), Fraction(0)) / k
        coeffs.append(c)
        Nk = [[AN[i][j] + (c if i == j else 0) for j in range(n)] for i in range(n)]
    return coeffs


_EXACT_CACHE: dict[tuple[bytes, bytes], tuple[FloatArray, FloatArray]] = {}


def exact_affine_charpoly(A0: FloatArray, M: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Exactly rounded ``p₀, q`` (highest first, as ``_affine_charpoly`` returns them).

    ``q = charpoly(A₀ + M) − charpoly(A₀)`` with the sum ``A₀ + M`` formed exactly; exact
    for the emulation family, whose ``M`` has one non-zero column and is exactly of
    rank one, so that ``det(sI − A₀ − dM)`` is exactly affine in ``d``.
    """
    key = (np.asarray(A0).tobytes(), np.asarray(M).tobytes())
    if key not in _EXACT_CACHE:
        A = [[Fraction(float(x)) for x in row] for row in A0]
        AM = [
            [Fraction(float(x)) + Fraction(float(y)) for x, y in zip(r, s, strict=True)]
            for r, s in zip(A0, M, strict=True)
        ]
        p = exact_charpoly(A)
        p1 = exact_charpoly(AM)
        _EXACT_CACHE[key] = (
            np.array([float(c) for c in p]),
            np.array([float(b - a) for a, b in zip(p, p1, strict=True)]),
        )
    p0, q = _EXACT_CACHE[key]
    return p0.copy(), q.copy()


@contextmanager
def exact_reference() -> Iterator[None]:
    """Run the per-point reference with exactly rounded polynomial coefficients."""
    with mock.patch.object(damping_module, "_affine_charpoly", exact_affine_charpoly):
        yield


def solve_one(A0: FloatArray, M: FloatArray, region: PoleRegion) -> tuple[float, bool, Intervals]:
    """The per-point reference ``_solve_one`` over the default search range."""
    return damping_module._solve_one(A0, M, region, LO, HI)


# ----------------------------------------------------------------------- comparisons
def assert_matches_reference(
    schedule_row: tuple[float, bool, Intervals, float],
    reference: tuple[float, bool, Intervals],
    A0: FloatArray,
    M: FloatArray,
    region: PoleRegion,
    label: str,
) -> None:
    """Same feasibility, same intervals and ``d*`` (END_RTOL), same margin (MARGIN_ATOL)."""
    d, feasible, intervals, margin = schedule_row
    d_ref, feasible_ref, intervals_ref = reference
    assert feasible == feasible_ref, label
    assert len(intervals) == len(intervals_ref), (label, intervals, intervals_ref)
    for (a, b), (a_ref, b_ref) in zip(intervals, intervals_ref, strict=True):
        # END_RTOL: same crossing from two root finders (module docstring)
        assert abs(a - a_ref) <= END_RTOL * max(1.0, abs(a_ref)), (label, a, a_ref)
        assert abs(b - b_ref) <= END_RTOL * max(1.0, abs(b_ref)), (label, b, b_ref)
    if feasible:
        assert abs(d - d_ref) <= END_RTOL * max(1.0, abs(d_ref)), (label, d, d_ref)
    # the same level-set search (same points, same order) from two root finders:
    # the same d up to round-off where the maximum is a cusp (breakaway, exchange of
    # the worst pole) or at an end; at a smooth maximum m* − c (d − d*)², margins
    # equal to the search's resolution (1e-9 relative) leave d open by
    # sqrt(1e-9 / c): D_BEST_ATOL admits c down to ~2.5e-6 (1/s)/(N m s/rad)²
    # (observed differences below 4e-7 on ~400 random infeasible rows); on a flatter
    # maximum d is not pinned, and then both must reach the same best margin to the
    # search's resolution (10 x 1e-9 relative)
    elif abs(d - d_ref) > D_BEST_ATOL:
        m_at_d = region.margin(np.linalg.eigvals(A0 + d * M))
        m_at_ref = region.margin(np.linalg.eigvals(A0 + d_ref * M))
        flat = abs(m_at_d - m_at_ref) <= 1e-8 * max(1.0, abs(m_at_ref))
        assert flat, (label, d, d_ref, m_at_d, m_at_ref)
    margin_ref = region.margin(np.linalg.eigvals(A0 + d_ref * M))
    # relative for large margins: at an infeasible speed d may sit on a breakaway cusp,
    # where the poles move like sqrt(d - d_break), so |margin| ~ 1e2 amplifies the
    # ~1e-8 difference of the two breakaway estimates
    tol = MARGIN_ATOL * max(1.0, abs(margin_ref))
    assert abs(margin - margin_ref) <= tol, (label, margin, margin_ref)


def inside(A0: FloatArray, M: FloatArray, region: PoleRegion, d: float) -> bool:
    return region.contains(np.linalg.eigvals(A0 + d * M))


def assert_independently_correct(
    A0: FloatArray,
    M: FloatArray,
    region: PoleRegion,
    d: float,
    feasible: bool,
    intervals: Intervals,
    label: str,
) -> None:
    """``d*`` and the intervals checked with eigenvalues of ``A0 + d M`` only."""
    if feasible:
        a0 = intervals[0][0]
        assert inside(A0, M, region, d), label
        assert a0 <= d <= intervals[0][1], label
        if d - STEP >= LO:
            assert not inside(A0, M, region, d - STEP), label
    ends = sorted({x for iv in intervals for x in iv if LO < x < HI})
    for x in ends:
        # FLIP_RTOL, shrunk so that a flip point never steps over a neighbouring end
        gaps = [abs(x - y) for y in ends if y != x]
        h = min([FLIP_RTOL * max(1.0, abs(x)), *(g / 4.0 for g in gaps)])
        in_below = any(a <= x - h <= b for a, b in intervals)
        in_above = any(a <= x + h <= b for a, b in intervals)
        assert in_below != in_above, (label, x)
        assert inside(A0, M, region, x - h) == in_below, (label, x, "below")
        assert inside(A0, M, region, x + h) == in_above, (label, x, "above")
        poles = np.linalg.eigvals(A0 + x * M)
        # BOUNDARY_RTOL: a pole on the boundary at an exact crossing (docstring)
        tol = BOUNDARY_RTOL * max(1.0, float(np.max(np.abs(poles))))
        assert abs(region.margin(poles)) <= tol, (label, x, region.margin(poles))
    # dense scan: membership equals "in some interval" away from the ends
    grid = np.linspace(LO, HI, N_SCAN)
    poles = np.linalg.eigvals(A0[None] + grid[:, None, None] * M[None])
    scanned = np.array([region.contains(p) for p in poles])
    claimed = np.array([any(a <= g <= b for a, b in intervals) for g in grid])
    near = np.array([any(abs(g - x) <= 1e-6 * max(1.0, abs(x)) for x in ends) for g in grid])
    np.testing.assert_array_equal(scanned[~near], claimed[~near], err_msg=label)


def schedule_rows(
    p: Parameters, speeds: FloatArray, region: PoleRegion, *, full: bool
) -> list[tuple[float, bool, Intervals, float]]:
    s = damping_schedule(p, speeds, region, full=full)
    return [
        (float(s.damping[k]), bool(s.feasible[k]), s.intervals[k], float(s.margin[k]))
        for k in range(len(s))
    ]


# ------------------------------------------------------- reference machine, all speeds
@pytest.mark.parametrize("name", list(REGIONS))
@pytest.mark.parametrize("full", [False, True], ids=["sbw", "sbw-full"])
def test_reference_machine_equals_per_point_reference(full: bool, name: str) -> None:
    region = REGIONS[name]
    A0, M, *_ = emulation_closed_loop_family(REF, SPEEDS, full=full)
    rows = schedule_rows(REF, SPEEDS, region, full=full)
    for k, v in enumerate(SPEEDS):
        label = f"{'sbw-full' if full else 'sbw'} {name} v={v}"
        with exact_reference():
            ref = solve_one(A0[k], M[k], region)
        assert_matches_reference(rows[k], ref, A0[k], M[k], region, label + " exact")
        if not full and name in LITERAL_REGIONS:
            ref = solve_one(A0[k], M[k], region)
            assert_matches_reference(rows[k], ref, A0[k], M[k], region, label + " literal")
        d, feasible, intervals, _ = rows[k]
        assert_independently_correct(A0[k], M[k], region, d, feasible, intervals, label)


def test_reference_machine_cases_cover_every_branch() -> None:
    """The grid above exercises d* = lo, stepped lower ends, several intervals and
    infeasible speeds (best-margin fallback), so none of the comparisons is vacuous."""
    kinds = {"lo": 0, "step": 0, "infeasible": 0, "upper-end-cut": 0}
    for full in (False, True):
        for region in REGIONS.values():
            for d, feasible, intervals, _ in schedule_rows(REF, SPEEDS, region, full=full):
                if not feasible:
                    kinds["infeasible"] += 1
                elif d == LO:
                    kinds["lo"] += 1
                else:
                    kinds["step"] += 1
                if feasible and intervals[-1][1] < HI:
                    kinds["upper-end-cut"] += 1
    assert all(count > 0 for count in kinds.values()), kinds


# ----------------------------------------------------------- random physical machines
@st.composite
def regions(draw: st.DrawFn) -> PoleRegion:
    decay = draw(st.one_of(st.just(0.0), st.floats(0.05, 1.0)))
    damping_ratio = draw(st.one_of(st.just(0.0), st.floats(0.05, 0.7)))
    frequency = draw(st.one_of(st.just(math.inf), st.floats(max(5.0, decay + 1.0), 500.0)))
    return PoleRegion(decay=decay, damping_ratio=damping_ratio, frequency=frequency)


@settings(max_examples=40)
@given(
    p=physical_parameters(),
    full=st.booleans(),
    region=regions(),
    speeds=st.lists(st.floats(1.0, 45.0), min_size=1, max_size=3, unique=True),
)
def test_random_machines_equal_exact_reference(
    p: Parameters, full: bool, region: PoleRegion, speeds: list[float]
) -> None:
    v = np.sort(np.array(speeds))
    A0, M, *_ = emulation_closed_loop_family(p, v, full=full)
    rows = schedule_rows(p, v, region, full=full)
    for k in range(v.size):
        label = f"{region.describe()} v={v[k]} full={full}"
        with exact_reference():
            ref = solve_one(A0[k], M[k], region)
        assert_matches_reference(rows[k], ref, A0[k], M[k], region, label)
        d, feasible, intervals, _ = rows[k]
        assert_independently_correct(A0[k], M[k], region, d, feasible, intervals, label)


@settings(max_examples=30)
@given(
    p=near_reference_parameters(),
    full=st.booleans(),
    region=regions(),
    speeds=st.lists(st.floats(1.0, 45.0), min_size=1, max_size=3, unique=True),
)
def test_best_margin_rows_equal_per_point_reference(
    p: Parameters, full: bool, region: PoleRegion, speeds: list[float]
) -> None:
    """Machines within ±50 % of the reference, at speeds where no damping reaches the
    region: the batched best-margin search gives the per-point result (fed with exactly
    rounded and with its own coefficients), in a handful of levels."""
    v = np.sort(np.array(speeds))
    A0, M, *_ = emulation_closed_loop_family(p, v, full=full)
    sol = solve_damping_batch(A0, M, region, LO, HI, polish=damping_module._polish_lower_end)
    rows = np.flatnonzero(~sol.feasible)
    assume(rows.size > 0)
    assert sol.n_fallback == rows.size
    # the search stops after a handful of levels (at most 7 observed; MAX_LEVELS = 200)
    assert sol.n_levels <= 20
    for k in rows.tolist():
        label = f"{region.describe()} v={v[k]} full={full}"
        row = (float(sol.damping[k]), False, (), region.margin(sol.eigenvalues[k]))
        with exact_reference():
            ref = solve_one(A0[k], M[k], region)
        assert_matches_reference(row, ref, A0[k], M[k], region, label + " exact")
        ref = solve_one(A0[k], M[k], region)
        assert_matches_reference(row, ref, A0[k], M[k], region, label + " literal")


@settings(max_examples=30)
@given(
    p=physical_parameters(),
    decay=st.floats(0.0, 1.0),
    damping_ratio=st.one_of(st.just(0.0), st.floats(0.05, 0.7)),
    speeds=st.lists(st.floats(1.0, 45.0), min_size=1, max_size=3, unique=True),
)
def test_random_machines_equal_literal_reference_on_sbw(
    p: Parameters, decay: float, damping_ratio: float, speeds: list[float]
) -> None:
    region = PoleRegion(decay=decay, damping_ratio=damping_ratio)
    v = np.sort(np.array(speeds))
    A0, M, *_ = emulation_closed_loop_family(p, v)
    rows = schedule_rows(p, v, region, full=False)
    for k in range(v.size):
        ref = solve_one(A0[k], M[k], region)
        assert_matches_reference(rows[k], ref, A0[k], M[k], region, f"{region} v={v[k]}")


# ------------------------------------------------------------------- structure, paths
@pytest.mark.parametrize("full", [False, True], ids=["sbw", "sbw-full"])
def test_rows_do_not_depend_on_the_batch(full: bool) -> None:
    """A speed's result is bit-for-bit the same alone or within a sweep."""
    speeds = np.array([1.0, 4.5, 10.0, 22.0, 37.5, 45.0])
    for region in REGIONS.values():
        s = damping_schedule(REF, speeds, region, full=full)
        for k, v in enumerate(speeds):
            one = optimal_damping(REF, float(v), region, full=full)
            assert one.damping == s.damping[k]
            assert one.feasible == s.feasible[k]
            assert one.intervals == s.intervals[k]
            np.testing.assert_array_equal(one.poles, s.poles[k])


@pytest.mark.parametrize("full", [False, True], ids=["sbw", "sbw-full"])
def test_schedule_poles_gains_and_margins_are_those_of_d_star(full: bool) -> None:
    speeds = np.linspace(1.0, 45.0, 23)
    A0, M, _, K0, K1 = emulation_closed_loop_family(REF, speeds, full=full)
    for region in (DEFAULT_REGION, REGIONS["frequency-30"]):
        s = damping_schedule(REF, speeds, region, full=full)
        for k in range(speeds.size):
            poles = np.linalg.eigvals(A0[k] + s.damping[k] * M[k])
            # same matrix, same LAPACK routine: equal up to its round-off (1e-12 relative)
            got = np.sort_complex(s.poles[k])
            np.testing.assert_allclose(got, np.sort_complex(poles), rtol=1e-12, atol=1e-12)
            assert s.poles[k][0].real == np.max(s.poles[k].real)  # least stable first
            assert math.isclose(s.margin[k], region.margin(poles), rel_tol=1e-9, abs_tol=1e-12)
            np.testing.assert_allclose(s.K[k], K0[k] + s.damping[k] * K1[k], rtol=1e-15)


def companion_family(
    alpha: float, beta: float, gamma: float, delta: float
) -> tuple[FloatArray, FloatArray]:
    """``det(sI − A₀ − dM) = s² + (α + βd) s + (γ + δd)``: stable iff both are positive."""
    A0 = np.array([[0.0, 1.0], [-gamma, -alpha]])
    M = np.array([[0.0, 0.0], [-delta, -beta]])
    return A0, M


def test_polish_path_for_a_feasible_interval_narrower_than_the_first_step() -> None:
    """Stable exactly for ``1 < d < 1 + 1e-10`` (Routh–Hurwitz by hand): the first step
    ``a + 1e-9`` overshoots the interval, so the per-point polish must take over."""
    A0, M = companion_family(-1.0, 1.0, 1.0 + 1e-10, -1.0)
    calls: list[tuple[float, float]] = []

    def spy(A0_: FloatArray, M_: FloatArray, region: PoleRegion, a: float, b: float) -> float:
        calls.append((a, b))
        return damping_module._polish_lower_end(A0_, M_, region, a, b)

    sol = solve_damping_batch(A0[None], M[None], PoleRegion(), LO, HI, polish=spy)
    assert sol.n_polished == 1 and len(calls) == 1
    assert sol.feasible[0]
    ((a, b),) = sol.intervals[0]
    # ends of the hand-derived interval, to the accuracy of the roots (~1e-15 absolute)
    assert abs(a - 1.0) <= 1e-12 and abs(b - (1.0 + 1e-10)) <= 1e-12
    assert 1.0 < sol.damping[0] < 1.0 + 1e-10  # strictly stable, by Routh–Hurwitz
    ref = solve_one(A0, M, PoleRegion())
    # the polish bisects to 1e-12 relative from slightly different ends on both sides
    assert abs(sol.damping[0] - ref[0]) <= 2e-12


def test_lower_end_at_lo_outside_takes_the_first_step() -> None:
    """A pole exactly at 0 for ``d = lo = 0``: lo is not stable, ``1e-9`` is."""
    A0 = np.array([[0.0, 0.0], [0.0, -1.0]])
    M = np.array([[-1.0, 0.0], [0.0, 0.0]])  # poles −d and −1
    sol = solve_damping_batch(A0[None], M[None], PoleRegion(), LO, HI, polish=_no_polish)
    assert sol.intervals[0] == ((0.0, 20.0),)
    assert sol.damping[0] == 1e-9  # lo + 1e-9 max(1, |lo|), exactly as per point
    assert sol.damping[0] == solve_one(A0, M, PoleRegion())[0]
    np.testing.assert_allclose(np.sort(sol.eigenvalues[0].real), [-1.0, -1e-9], rtol=1e-15)


def _no_polish(A0: FloatArray, M: FloatArray, region: PoleRegion, a: float, b: float) -> float:
    raise AssertionError("the per-point polish must not be needed here")


def test_lower_end_at_lo_inside_is_lo() -> None:
    A0, M = companion_family(1.0, 1.0, 1.0, 1.0)  # stable for every d >= 0
    sol = solve_damping_batch(A0[None], M[None], PoleRegion(), LO, HI, polish=_no_polish)
    assert sol.intervals[0] == ((LO, HI),) and sol.damping[0] == LO


def cubic_family(
    last_row_0: Sequence[float], last_row_d: Sequence[float]
) -> tuple[FloatArray, FloatArray]:
    """Companion family of ``s³ + a₂ s² + a₁ s + a₀`` with the last row affine in ``d``."""
    A0 = np.zeros((3, 3))
    A0[0, 1] = A0[1, 2] = 1.0
    A0[2] = last_row_0
    M = np.zeros((3, 3))
    M[2] = last_row_d
    return A0, M


def test_cubic_family_single_interval_by_hand() -> None:
    """``a₂ = 1, a₁ = d, a₀ = 6 − 5d``. Routh–Hurwitz for a cubic: ``a₂ > 0``, ``a₀ > 0``
    (``d < 1.2``) and ``a₂ a₁ > a₀`` (``d > 1``): stable exactly on ``(1, 1.2)``."""
    A0, M = cubic_family([-6.0, 0.0, -1.0], [5.0, -1.0, 0.0])
    sol = solve_damping_batch(A0[None], M[None], PoleRegion(), LO, HI, polish=_no_polish)
    ((a, b),) = sol.intervals[0]
    # exact ends 1 and 1.2, to the accuracy of simple polynomial roots
    assert abs(a - 1.0) <= 1e-12 and abs(b - 1.2) <= 1e-12
    assert sol.damping[0] == a + 1e-9


def test_cubic_family_two_intervals_by_hand() -> None:
    """``a₂ = d + 1, a₁ = d − 1, a₀ = 7d − 11``: ``a₀ > 0`` for ``d > 11/7`` and
    ``a₂ a₁ − a₀ = (d − 2)(d − 5) > 0``, so the stable set is ``(11/7, 2) ∪ (5, 20]``:
    a real pole crosses 0 at ``11/7``, a complex pair crosses ``±j`` at 2 and ``±2j``
    at 5. The feasible set is not an interval, and both are reported."""
    A0, M = cubic_family([11.0, 1.0, -1.0], [-7.0, -1.0, -1.0])
    sol = solve_damping_batch(A0[None], M[None], PoleRegion(), LO, HI, polish=_no_polish)
    (a1, b1), (a2, b2) = sol.intervals[0]
    # exact ends, to the accuracy of simple polynomial roots
    for got, exact in ((a1, 11.0 / 7.0), (b1, 2.0), (a2, 5.0), (b2, HI)):
        assert abs(got - exact) <= 1e-12, (got, exact)
    assert sol.damping[0] == a1 + 1e-9 * a1
    ref = solve_one(A0, M, PoleRegion())
    assert_matches_reference(
        (float(sol.damping[0]), True, sol.intervals[0], PoleRegion().margin(sol.eigenvalues[0])),
        ref,
        A0,
        M,
        PoleRegion(),
        "cubic",
    )


def test_empty_batch_and_bad_input() -> None:
    empty = np.zeros((0, 4, 4))
    sol = solve_damping_batch(empty, empty, PoleRegion(), LO, HI, polish=_no_polish)
    assert sol.damping.shape == (0,) and sol.intervals == () and sol.eigenvalues.shape == (0, 4)
    A0, M = companion_family(1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="equal shape"):
        solve_damping_batch(A0[None], M[None, :1], PoleRegion(), LO, HI, polish=_no_polish)
    bad = A0.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        solve_damping_batch(bad[None], M[None], PoleRegion(), LO, HI, polish=_no_polish)


# --------------------------------------------------------------- polynomial building blocks
def scaled_error(got: FloatArray, exact: FloatArray, gamma: float) -> float:
    """``max_k |got_k − exact_k| γ^k / max_k |exact_k| γ^k`` (ascending coefficients)."""
    w = gamma ** np.arange(exact.size)
    return float(np.max(np.abs(got - exact) * w) / np.max(np.abs(exact) * w))


def check_charpoly(A0: FloatArray, M: FloatArray) -> None:
    p0, q = affine_charpoly_batch(A0, M)
    for k in range(A0.shape[0]):
        p_ex, q_ex = exact_affine_charpoly(A0[k], M[k])
        p_ex, q_ex = p_ex[::-1], q_ex[::-1][:-1]  # ascending; q has degree n − 1
        gamma = float(np.linalg.norm(A0[k]) + HI * np.linalg.norm(M[k]))
        assert p0[k, -1] == 1.0
        # COEF_RTOL: relative to the polynomial's scale on the pole disc (docstring)
        assert scaled_error(p0[k], p_ex, gamma) <= COEF_RTOL
        assert scaled_error(q[k], q_ex, gamma) <= COEF_RTOL
        assert q[k, -1] == -np.trace(M[k])  # exact s^{n-1} coefficient, by construction


@pytest.mark.parametrize("full", [False, True], ids=["sbw", "sbw-full"])
def test_affine_charpoly_equals_exact_rational_charpoly(full: bool) -> None:
    A0, M, *_ = emulation_closed_loop_family(REF, np.array([1.0, 7.0, 20.0, 45.0]), full=full)
    check_charpoly(A0, M)
    if full:
        # the voltage drives the current only: tr M = 0 and the degree of q drops exactly
        _, q = affine_charpoly_batch(A0, M)
        assert np.all(q[:, -1] == 0.0)


@settings(max_examples=30)
@given(p=physical_parameters(), full=st.booleans(), v=st.floats(1.0, 45.0))
def test_affine_charpoly_on_random_machines(p: Parameters, full: bool, v: float) -> None:
    A0, M, *_ = emulation_closed_loop_family(p, np.array([v]), full=full)
    check_charpoly(A0, M)


@settings(max_examples=60)
@given(
    roots=arrays(np.float64, st.integers(1, 6), elements=st.floats(-0.9, 0.9)),
    lead=st.sampled_from([1.0, 1e-3, 0.0, 1e-20]),
    scale=st.floats(1e-3, 1e3),
)
def test_batched_roots_with_degree_drops(roots: FloatArray, lead: float, scale: float) -> None:
    """Rows ``scale · (ε t^{m+1} + Π (t − r_i))`` with ``r_i`` in the unit disc. For
    ``ε = 0`` and ``1e-20`` (below the drop threshold ``1e-13``, a change of the
    polynomial by ≤ 1e-20 on the unit disc) the ``m`` roots of the product; for
    ``ε ≥ 1e-3`` all ``m + 1`` roots of the full polynomial. Each found root must have
    a small normwise backward error (the residual relative to
    ``Σ |c_k| max(1, |z|)^k``, ~eps for balanced companion eigenvalues; 1e-10 leaves a
    wide margin), and well separated
    drawn roots must be found to 1e-10 (simple roots: error ~ eps · condition)."""
    base = np.poly(roots)[::-1]  # ascending, monic, degree m
    c = scale * np.concatenate([base, [lead]])
    out = _batched_roots(np.stack([c, c]))
    assert out.shape == (2, roots.size + 1)
    np.testing.assert_array_equal(out[0], out[1])  # rows are independent
    found = out[0][np.isfinite(out[0])]
    dropped = lead in (0.0, 1e-20)
    assert found.size == (roots.size if dropped else roots.size + 1)
    poly = scale * base if dropped else c
    powers = np.maximum(1.0, np.abs(found[:, None])) ** np.arange(poly.size)
    residual = np.abs(np.polyval(poly[::-1], found))
    assert np.all(residual <= 1e-10 * (powers @ np.abs(poly))), (found, residual)
    gaps = np.abs(roots[:, None] - roots[None, :]) + np.eye(roots.size)
    if dropped and np.min(gaps) > 0.05:
        for r in roots:
            assert np.min(np.abs(found - r)) <= 1e-10, (r, found)
