"""Optimal synthetic damping: exact feasible intervals, minimality, infeasibility, schedules.

Independent references used here:

* region membership rewritten from the definitions (:func:`member`), vectorised;
* closed loops rebuilt from ``linearize`` and ``emulation_gain(s)`` (never from
  :mod:`rwsteer.design.damping`), eigenvalues with ``numpy.linalg.eigvals``;
* dense brute-force scans of ``d`` and bisection of the independent membership to
  locate interval ends;
* a third-order companion family whose stable set is two intervals, derived by hand
  from the Routh–Hurwitz conditions.

Tolerances (each also stated where used):

* brute-force scans with ``N_SCAN = 20 001`` points: an interval end is located to the
  grid spacing ``h``, so points within ``h`` of a returned end are not judged;
* interval ends located by bisection of the independent membership to ``1e-12``
  relative; the code's ends are exact boundary values up to polynomial root finding,
  accepted to ``END_RTOL = 1e-6`` relative (observed ~1e-9 on ``sbw``);
* the optimum ``d*`` is placed ``1e-9`` relative inside the region (or found by
  bisection to ``1e-12``), so its poles are inside by ~1e-12..1e-9 [1/s]; recomputing
  them from another, equal-in-exact-arithmetic closed-loop matrix moves them by about
  ``eps · ‖A_cl‖ ≈ 1e-12`` (entries up to ~5e3): ``INSIDE_TOL = 1e-9`` [1/s].
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray

from rwsteer.design import (
    DEFAULT_DAMPING_RANGE,
    DampingSchedule,
    PoleRegion,
    damping_schedule,
    emulation_closed_loop_family,
    emulation_gain,
    emulation_gains,
    feasible_damping_intervals,
    optimal_damping,
)
from rwsteer.design import damping as damping_module
from rwsteer.design._damping_batch import solve_damping_batch
from rwsteer.design.damping import _polish_lower_end
from rwsteer.models import ParameterError, Parameters, linearize

from .reference import reference_matrices
from .strategies import near_reference_parameters, physical_parameters

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

REF = Parameters.reference()
SPEED_GRID = (2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
STABILITY = PoleRegion()
TIGHT = PoleRegion(decay=0.1, damping_ratio=0.2, frequency=15.0)

N_SCAN = 20_001  # brute-force points over the search range
END_RTOL = 1e-6  # interval ends vs bisection of the independent membership (docstring)
INSIDE_TOL = 1e-9  # [1/s] recomputed poles of d* (docstring)
STEP = 1e-3  # minimality: d* − STEP must fail (the acceptance test)
GRID_BEST = 2001  # grid points the best-margin result is compared with (check_best_margin)


# ------------------------------------------------------------------ independent helpers
def member(region: PoleRegion, poles: ArrayLike) -> NDArray[np.bool_]:
    """Every pole in the region (last axis), from the definitions; strict at σ = 0."""
    s = np.asarray(poles, dtype=complex)
    ok = s.real < 0.0 if region.decay == 0.0 else -s.real >= region.decay
    ok = ok & (-s.real >= region.damping_ratio * np.abs(s)) & (np.abs(s) <= region.frequency)
    return np.asarray(np.all(ok, axis=-1))


def loop_poles(p: Parameters, v: float, ds: FloatArray, *, full: bool) -> ComplexArray:
    """Closed-loop poles of the emulation loop at dampings ``ds``, shape ``(len(ds), n)``.

    Built from ``linearize`` and ``emulation_gains`` only: ``A − b_u K(d)``.
    """
    ds = np.atleast_1d(np.asarray(ds, dtype=float))
    lm = linearize("sbw-full" if full else "sbw", v, p)
    bu = lm.B[:, lm.input_index("u")]
    K = emulation_gains(p, np.full(ds.shape, v), ds, full=full)
    A = lm.A[None, :, :] - bu[None, :, None] * K[:, None, :]
    out: ComplexArray = np.asarray(np.linalg.eigvals(A), dtype=complex)
    return out


def loop_poles_at(p: Parameters, v: float, d: float, *, full: bool) -> ComplexArray:
    """Poles at one damping via the single-point API (``emulation_gain``)."""
    lm = linearize("sbw-full" if full else "sbw", v, p)
    bu = lm.B[:, lm.input_index("u")]
    A = lm.A - np.outer(bu, emulation_gain(p, v, d, full=full))
    out: ComplexArray = np.asarray(np.linalg.eigvals(A), dtype=complex)
    return out


def bisect_flip(
    inside: Callable[[float], bool], a: float, b: float, *, rtol: float = 1e-12
) -> float:
    """Membership flip point between ``a`` and ``b`` (membership differs at the two)."""
    fa = inside(a)
    assert fa != inside(b)
    scale = max(1.0, abs(a), abs(b))
    while b - a > rtol * scale:
        m = 0.5 * (a + b)
        if inside(m) == fa:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def scan_runs(mask: NDArray[np.bool_], grid: FloatArray) -> list[tuple[float, float]]:
    """Maximal runs of consecutive feasible grid points, as (first, last) values."""
    runs: list[tuple[float, float]] = []
    k = 0
    while k < mask.size:
        if mask[k]:
            j = k
            while j + 1 < mask.size and mask[j + 1]:
                j += 1
            runs.append((float(grid[k]), float(grid[j])))
            k = j + 1
        else:
            k += 1
    return runs


def refined_intervals(
    inside: Callable[[float], bool], grid: FloatArray, mask: NDArray[np.bool_]
) -> list[tuple[float, float]]:
    """Brute-force runs with their interior ends refined by bisection."""
    out = []
    for a, b in scan_runs(mask, grid):
        ka = int(np.searchsorted(grid, a))
        kb = int(np.searchsorted(grid, b))
        lo = a if ka == 0 else bisect_flip(inside, float(grid[ka - 1]), a)
        hi = b if kb == grid.size - 1 else bisect_flip(inside, b, float(grid[kb + 1]))
        out.append((lo, hi))
    return out


def assert_intervals_close(
    got: list[tuple[float, float]], expected: list[tuple[float, float]]
) -> None:
    """Same number of intervals, ends within ``END_RTOL`` (relative, at least absolute)."""
    assert len(got) == len(expected), (got, expected)
    for (a, b), (ea, eb) in zip(got, expected, strict=True):
        assert abs(a - ea) <= END_RTOL * max(1.0, abs(ea)), (got, expected)
        assert abs(b - eb) <= END_RTOL * max(1.0, abs(eb)), (got, expected)


# ------------------------------------------------------------------ random families
@st.composite
def rank_one_families(
    draw: st.DrawFn,
) -> tuple[FloatArray, FloatArray, PoleRegion, tuple[float, float]]:
    """Random ``A₀`` (stable or not), ``M = b cᵀ``, region and search range.

    The matrices come from a seeded generator (generic: no exact ties that would put a
    pole exactly on a boundary); hypothesis draws the seed and the structure. Half of
    the families copy the structure of the emulation loop: the last state integrates
    the one before it (``ẋₙ = xₙ₋₁``, like ``φ̇ → φ``) and ``M = b e_{n−1}ᵀ`` acts on that
    column only, either on the diagonal (like ``sbw``: ``M = m e e ᵀ``) or through another
    state (like ``sbw-full``: voltage → current → rate). Then ``q(0) = 0`` exactly (the
    integrator row expands the determinant into a minor without that column), and in the
    second case ``cᵀ b = 0``, so ``deg q ≤ n − 2``: structural zeros that rounding turns
    into tiny coefficients.
    """
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(2, 5))
    shift = draw(st.floats(-1.0, 3.0))  # > 0 tends to stabilise A₀
    A0 = rng.normal(size=(n, n)) - shift * np.eye(n)
    structure = draw(st.sampled_from(["generic", "diagonal", "chain"]))
    if structure == "generic" or n < 3:
        M = np.outer(rng.normal(size=n), rng.normal(size=n))
    else:
        A0[-1] = 0.0
        A0[-1, -2] = 1.0  # integrator row
        b = np.zeros(n)
        if structure == "diagonal":
            b[-2] = rng.normal()
        else:
            b[0] = rng.normal()  # enters through x₀, which drives x_{n−2} via A₀
        M = np.outer(b, np.eye(n)[-2]) * draw(st.floats(0.5, 5.0))
    decay = draw(st.just(0.0) | st.floats(0.0, 1.5))
    damping_ratio = draw(st.just(0.0) | st.floats(0.05, 0.9))
    freq = draw(st.just(math.inf) | st.floats(decay + 0.5, 8.0))
    region = PoleRegion(decay=decay, damping_ratio=damping_ratio, frequency=freq)
    lo = draw(st.just(0.0) | st.floats(0.0, 1.0))
    hi = lo + draw(st.floats(1.0, 10.0))
    return A0, M, region, (lo, hi)


@settings(max_examples=60)
@given(family=rank_one_families())
def test_intervals_equal_dense_brute_force_on_random_rank_one_families(
    family: tuple[FloatArray, FloatArray, PoleRegion, tuple[float, float]],
) -> None:
    """Every brute-force feasible point lies in a returned interval and every returned
    interval's interior is feasible; ends to the grid spacing ``h``."""
    A0, M, region, (lo, hi) = family
    intervals = feasible_damping_intervals(A0, M, region, (lo, hi))
    grid = np.linspace(lo, hi, N_SCAN)
    h = float(grid[1] - grid[0])
    mask = member(region, np.linalg.eigvals(A0[None] + grid[:, None, None] * M[None]))
    # well formed: sorted, disjoint, inside the search range
    for a, b in intervals:
        assert lo <= a <= b <= hi
    for (_, b), (a, _) in itertools.pairwise(intervals):
        assert b < a
    # (1) no feasible grid point outside the returned intervals (ends ± h)
    covered = np.zeros(grid.size, dtype=bool)
    for a, b in intervals:
        covered |= (grid >= a - h) & (grid <= b + h)
    missed = grid[mask & ~covered]
    assert missed.size == 0, f"feasible d not reported: {missed[:5]}, intervals {intervals}"
    # (2) interior of every interval feasible: grid points and random samples
    rng = np.random.default_rng(0)
    for a, b in intervals:
        inner = (grid > a + h) & (grid < b - h)
        assert np.all(mask[inner]), f"infeasible d inside {a, b}: {grid[inner & ~mask][:5]}"
        if b - a > 2 * h:
            ds = rng.uniform(a + h, b - h, 50)
            assert np.all(member(region, np.linalg.eigvals(A0[None] + ds[:, None, None] * M)))


def test_two_interval_family_by_hand() -> None:
    """Companion form of ``p(s, d) = s³ + (1 + d) s² + (1 + d) s + (0.5 + 4 d)``.

    Routh–Hurwitz for a cubic: ``a₂ > 0``, ``a₀ > 0`` (true for d ≥ 0) and
    ``a₂ a₁ − a₀ = (1 + d)² − 0.5 − 4 d = d² − 2 d + 0.5 > 0``, i.e.
    ``d < 1 − 1/√2`` or ``d > 1 + 1/√2``: the stable set is two intervals. Shifting
    ``A → A − σ I`` moves every pole by ``−σ``: the same set for the decay region ``σ``.
    """
    A0 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-0.5, -1.0, -1.0]])
    M = -np.outer([0.0, 0.0, 1.0], [4.0, 1.0, 1.0])  # last row gains −[4, 1, 1] d
    r = 1.0 / math.sqrt(2.0)
    expected = [(0.0, 1.0 - r), (1.0 + r, 5.0)]
    assert_intervals_close(feasible_damping_intervals(A0, M, STABILITY, (0.0, 5.0)), expected)
    sigma = 0.3
    shifted = feasible_damping_intervals(A0 - sigma * np.eye(3), M, PoleRegion(decay=sigma), (0, 5))
    assert_intervals_close(shifted, expected)
    # a search range starting inside the gap
    assert_intervals_close(
        feasible_damping_intervals(A0, M, STABILITY, (0.5, 3.0)), [(1.0 + r, 3.0)]
    )
    assert feasible_damping_intervals(A0, M, STABILITY, (0.4, 1.6)) == []


def test_rank_two_family_rejected() -> None:
    with pytest.raises(ParameterError, match="rank one"):
        feasible_damping_intervals(-np.eye(2), np.eye(2), STABILITY)


# ------------------------------------------------------------------ the closed-loop family
@pytest.mark.parametrize("full", [False, True])
@pytest.mark.parametrize("convention", ["iso", "paper"])
def test_closed_loop_family_is_the_emulation_loop(full: bool, convention: str) -> None:
    """``A₀ + d M == A − b_u K(d)`` with the hand-derived plant; ``M`` of rank one."""
    vs = [3.0, 17.0, 38.0]
    A0, M, Bu, _, _ = emulation_closed_loop_family(REF, vs, full=full, convention=convention)
    for k, v in enumerate(vs):
        A, B, _, _ = reference_matrices("sbw-full" if full else "sbw", v, REF, convention)
        np.testing.assert_allclose(Bu[k], B[:, 0], rtol=1e-12, atol=0.0)
        assert np.linalg.matrix_rank(M[k]) == 1
        for d in (0.0, 0.7, 13.0):
            K = emulation_gain(REF, v, d, full=full, convention=convention)
            expected = A - np.outer(B[:, 0], K)
            # the same rational expressions in a different order: 1e-12 of the largest
            # entry (entries up to ~5e3)
            tol = 1e-12 * float(np.abs(expected).max())
            assert float(np.abs(A0[k] + d * M[k] - expected).max()) <= tol


# ------------------------------------------------------------------ optimal damping
def check_optimal(
    p: Parameters, v: float, region: PoleRegion, *, full: bool, d_range: tuple[float, float]
) -> None:
    """Minimal and inside when feasible; best margin on a dense grid when not."""
    lo, hi = d_range
    res = optimal_damping(p, v, region, full=full, d_range=d_range)
    assert lo <= res.damping <= hi
    poles = loop_poles_at(p, v, res.damping, full=full)
    # The reported margin is of the same poles computed from an equal-in-exact-arithmetic
    # matrix. Where the best margin sits at a root-locus breakaway point (a double pole),
    # eigenvalues move by ~sqrt(eps)·‖A_cl‖ under rounding of order eps·‖A_cl‖ (square
    # root sensitivity of a defective eigenvalue), not by eps·‖A_cl‖.
    lm = linearize("sbw-full" if full else "sbw", v, p)
    A_cl = lm.A - np.outer(
        lm.B[:, lm.input_index("u")], emulation_gain(p, v, res.damping, full=full)
    )
    margin_tol = max(INSIDE_TOL, math.sqrt(np.finfo(float).eps) * float(np.linalg.norm(A_cl, 2)))
    assert abs(res.margin - region.margin(poles)) <= margin_tol
    K = emulation_gain(p, v, res.damping, full=full)
    np.testing.assert_allclose(res.K, K, rtol=1e-12, atol=1e-12 * float(np.abs(K).max()))
    if res.feasible:
        assert res.intervals
        assert region.contains(poles, tol=INSIDE_TOL), (v, res.damping, poles)
        a, b = res.intervals[0]
        # the first interval starts at d* (exact ends: see the END test below) and d*
        # lies in it
        assert a - END_RTOL * max(1.0, a) <= res.damping <= b
        if res.damping > lo + STEP:
            below = loop_poles_at(p, v, res.damping - STEP, full=full)
            assert not region.contains(below), (v, res.damping)
            assert not bool(member(region, below))
            # nothing feasible anywhere below d* − STEP (dense scan)
            ds = np.linspace(lo, res.damping - STEP, 401)
            assert not np.any(member(region, loop_poles(p, v, ds, full=full)))
        else:
            # d* at (or within STEP of) the lower end: the lower end itself is feasible
            # or d* is the first feasible point just above it
            assert res.damping == lo or not bool(member(region, loop_poles_at(p, v, lo, full=full)))
    else:
        assert res.intervals == ()
        check_best_margin(p, v, region, res.damping, res.margin, full=full, d_range=d_range)


def check_best_margin(
    p: Parameters,
    v: float,
    region: PoleRegion,
    d: float,
    margin: float,
    *,
    full: bool,
    d_range: tuple[float, float],
) -> None:
    """``d`` (no damping feasible) against a dense grid, stable before unstable.

    The margin at ``d`` is recomputed from independent poles. When some grid damping is
    stable, ``d`` must be stable and beat every *stable* grid point; otherwise it must
    beat every grid point. The search is global, so the only allowance is
    ``MARGIN_SLACK``: its resolution (``1e-9 max(1, |m|)``), the step of ``1e-9
    max(1, hi)`` it keeps from the stability boundary times the margin's largest slope on
    the grid, and round-off of the recomputed margins (``margin_tol`` of the caller's
    kind, ``sqrt(eps) ‖A_cl‖`` at a double pole). There is no bound the other way: the
    margin at ``d`` is recomputed from independent poles, so it is attained, and a sharp
    maximum between two grid points (a V of slope ~2e3 (1/s)/(N m s/rad) on a random
    light machine) beats the grid by more than any change between grid neighbours.
    """
    lo, hi = d_range
    assert lo <= d <= hi
    grid = np.linspace(lo, hi, GRID_BEST)
    h = float(grid[1] - grid[0])
    all_poles = loop_poles(p, v, grid, full=full)
    assert not np.any(member(region, all_poles))
    margins = region.distances(all_poles).min(axis=1)
    step_change = float(np.abs(np.diff(margins)).max())
    poles = loop_poles_at(p, v, d, full=full)
    got = region.margin(poles)
    stable = np.all(all_poles.real < 0.0, axis=1)
    if stable.any():
        assert np.all(poles.real < 0.0), (v, d, poles)  # stable beats unstable
        margins = margins[stable]
    lm = linearize("sbw-full" if full else "sbw", v, p)
    A_cl = lm.A - np.outer(lm.B[:, lm.input_index("u")], emulation_gain(p, v, d, full=full))
    roundoff = math.sqrt(np.finfo(float).eps) * float(np.linalg.norm(A_cl, 2))
    slack = 1e-9 * max(1.0, abs(got)) + step_change / h * 1e-9 * max(1.0, hi) + 2 * roundoff
    assert got >= margins.max() - slack, (v, d, got, margins.max(), slack)
    assert abs(margin - got) <= max(INSIDE_TOL, roundoff)


@pytest.mark.parametrize("full", [False, True], ids=["sbw", "sbw-full"])
@pytest.mark.parametrize("region", [STABILITY, TIGHT], ids=["stability", "tight"])
def test_reference_machine_optimal_damping_over_speeds(full: bool, region: PoleRegion) -> None:
    for v in SPEED_GRID:
        check_optimal(REF, v, region, full=full, d_range=DEFAULT_DAMPING_RANGE)


@settings(max_examples=12)
@given(p=physical_parameters())
def test_random_machines_optimal_damping_over_speeds(p: Parameters) -> None:
    for full in (False, True):
        for region in (STABILITY, TIGHT):
            for v in SPEED_GRID[::2]:
                check_optimal(p, v, region, full=full, d_range=DEFAULT_DAMPING_RANGE)


@pytest.mark.parametrize("v", SPEED_GRID)
def test_reference_sbw_intervals_match_independent_scan(v: float) -> None:
    """Every feasible interval (``sbw``, two regions) against an independent scan whose
    interior ends are refined by bisection of the independent membership."""
    lo, hi = DEFAULT_DAMPING_RANGE
    grid = np.linspace(lo, hi, N_SCAN)
    for region in (STABILITY, TIGHT, PoleRegion(decay=0.2, damping_ratio=0.2)):
        mask = member(region, loop_poles(REF, v, grid, full=False))

        def inside(d: float, region: PoleRegion = region) -> bool:
            return bool(member(region, loop_poles_at(REF, v, d, full=False)))

        expected = refined_intervals(inside, grid, mask)
        got = list(optimal_damping(REF, v, region).intervals)
        assert_intervals_close(got, expected)


def test_bounded_feasible_set_at_5_mps_reported_with_both_ends() -> None:
    """Reference machine, decay 0.1, damping 0.2, frequency 15 at 5 m/s: one bounded
    interval, roughly [0.215, 1.721] (from the brief); ends located independently.

    Below the lower end the yaw/sideslip pair is not damped enough; above the upper end
    the extra damping pushes the hand-wheel (motor) real pole beyond |s| = 15.
    """
    v, region = 5.0, TIGHT
    grid = np.linspace(0.0, 20.0, N_SCAN)
    mask = member(region, loop_poles(REF, v, grid, full=False))

    def inside(d: float) -> bool:
        return bool(member(region, loop_poles_at(REF, v, d, full=False)))

    expected = refined_intervals(inside, grid, mask)
    assert len(expected) == 1
    (a, b) = expected[0]
    assert 0.2 < a < 0.23  # the brief's rough values, ±0.02
    assert 1.70 < b < 1.74
    res = optimal_damping(REF, v, region)
    assert res.feasible
    assert_intervals_close(list(res.intervals), expected)
    assert abs(res.damping - a) <= END_RTOL * max(1.0, a)
    # the upper end is the frequency limit: just above it the largest |pole| exceeds 15,
    # just below it every other constraint holds with room
    above = loop_poles_at(REF, v, b + 1e-6, full=False)
    below = loop_poles_at(REF, v, b - 1e-6, full=False)
    assert np.abs(above).max() > 15.0
    assert np.abs(below).max() <= 15.0
    assert np.all(-below.real >= 0.1 + 1e-3)
    assert np.all(-below.real >= 0.2 * np.abs(below) + 1e-3)


def test_two_interval_stable_set_of_a_physical_machine() -> None:
    """A stiffer feel (``i_M = 200``) at 40 m/s: stable at ``d = 0``, destabilised by
    moderate damping and stabilised again by large damping — two intervals (the issue:
    extra damping can destabilise at high speed). Ends located independently."""
    p, v = REF.replace(i_M=200.0), 40.0
    grid = np.linspace(0.0, 20.0, N_SCAN)
    mask = member(STABILITY, loop_poles(p, v, grid, full=False))

    def inside(d: float) -> bool:
        return bool(member(STABILITY, loop_poles_at(p, v, d, full=False)))

    expected = refined_intervals(inside, grid, mask)
    assert len(expected) == 2
    assert expected[0][0] == 0.0
    assert expected[1][1] == 20.0
    res = optimal_damping(p, v, STABILITY)
    assert res.feasible
    assert res.damping == 0.0
    assert_intervals_close(list(res.intervals), expected)


# Light machines (all values inside the bands of tests/strategies.py) found by the
# random-machine test above; the expected feasible sets are from the independent scan.
_LIGHT = {
    "m": 2000.0, "mu": 1.0, "C_mf": 1.5, "E_mf": 0.0, "i_S": 10.0, "i_ST": 10.0,
    "J_S": 0.125, "d_S": 0.0, "L": 6.103515625e-05, "K_M": 0.125, "K_B": 0.125,
    "K_F": 0.0, "U_max": 12.0, "t": 0.125,
}  # fmt: skip
LIGHT_MACHINES = {
    "best-margin": Parameters(
        **_LIGHT, I_z=5000.0, a=2.5, b=1.0, C_F=136427.0, C_R=734488.0, R=0.5,
        J_H=0.001953125, i_H=11.0, i_M=123.0,
    ),
    "end-off": Parameters(
        **_LIGHT, I_z=3000.0, a=1.5, b=1.0, C_F=136421.0, C_R=734488.0, R=0.5,
        J_H=0.001953125, i_H=8.0, i_M=188.0,
    ),
    "two-missed": Parameters(
        **_LIGHT, I_z=6000.0, a=3.0, b=1.0, C_F=136427.0, C_R=734488.0, R=0.5,
        J_H=0.001953125, i_H=11.0, i_M=379.0,
    ),
    "all-missed": Parameters(
        **_LIGHT, I_z=6000.0, a=3.0, b=1.0, C_F=68199.0, C_R=105088.0, R=0.5,
        J_H=0.001953125, i_H=2.0, i_M=177.0,
    ),
    "first-missed": Parameters(
        **_LIGHT, I_z=4000.0, a=2.0, b=1.0, C_F=272873.0, C_R=734489.0, R=0.25,
        J_H=0.0018350510030492899, i_H=17.0, i_M=385.0,
    ),
}  # fmt: skip

# (machine, speed, system, region, number of feasible intervals): emulation loops whose
# characteristic polynomial has structurally vanishing coefficients (q(0) = 0 from the
# φ̇ → φ integrator; deg q = n − 2 on sbw-full, where the voltage reaches φ̇ only
# through the current) and widely spread coefficients — where root finding on the
# composed boundary polynomials is delicate.
DELICATE_CASES = [
    pytest.param(REF, 25.0, True, PoleRegion(decay=0.2, damping_ratio=0.2), 1, id="ref-full-25"),
    pytest.param(REF, 35.0, True, PoleRegion(decay=0.2, damping_ratio=0.2), 1, id="ref-full-35"),
    pytest.param(REF, 40.0, True, PoleRegion(decay=0.2, damping_ratio=0.2), 1, id="ref-full-40"),
    pytest.param(LIGHT_MACHINES["end-off"], 40.0, False, TIGHT, 1, id="end-off"),
    pytest.param(LIGHT_MACHINES["two-missed"], 30.0, False, TIGHT, 2, id="two-missed"),
    pytest.param(LIGHT_MACHINES["all-missed"], 10.0, False, TIGHT, 1, id="all-missed"),
    pytest.param(LIGHT_MACHINES["first-missed"], 40.0, False, TIGHT, 2, id="first-missed"),
]


def independent_intervals(
    p: Parameters, v: float, full: bool, region: PoleRegion, n_intervals: int
) -> list[tuple[float, float]]:
    """Feasible set on [0, 20] from the dense independent scan refined by bisection."""
    grid = np.linspace(0.0, 20.0, N_SCAN)
    mask = member(region, loop_poles(p, v, grid, full=full))

    def inside(d: float) -> bool:
        return bool(member(region, loop_poles_at(p, v, d, full=full)))

    expected = refined_intervals(inside, grid, mask)
    assert len(expected) == n_intervals  # guards the independent scan itself
    return expected


@pytest.mark.parametrize(("p", "v", "full", "region", "n_intervals"), DELICATE_CASES)
def test_delicate_cases_optimal_damping_matches_independent_scan(
    p: Parameters, v: float, full: bool, region: PoleRegion, n_intervals: int
) -> None:
    """Every feasible interval and the minimal d* on the delicate cases."""
    expected = independent_intervals(p, v, full, region, n_intervals)
    res = optimal_damping(p, v, region, full=full)
    assert res.feasible
    assert_intervals_close(list(res.intervals), expected)
    assert abs(res.damping - expected[0][0]) <= END_RTOL * max(1.0, expected[0][0])


@pytest.mark.parametrize(("p", "v", "full", "region", "n_intervals"), DELICATE_CASES)
def test_delicate_cases_feasible_damping_intervals_matches_independent_scan(
    p: Parameters, v: float, full: bool, region: PoleRegion, n_intervals: int
) -> None:
    expected = independent_intervals(p, v, full, region, n_intervals)
    A0, M, _, _, _ = emulation_closed_loop_family(p, [v], full=full)
    got = feasible_damping_intervals(A0[0], M[0], region, (0.0, 20.0))
    assert_intervals_close(got, expected)


def test_light_machine_best_margin_is_global() -> None:
    check_optimal(LIGHT_MACHINES["best-margin"], 30.0, TIGHT, full=False, d_range=(0.0, 20.0))


def test_infeasible_region_reports_best_margin() -> None:
    """Decay 0.5, damping 0.5, frequency 8 at 30 m/s: no d in the range reaches it."""
    region = PoleRegion(decay=0.5, damping_ratio=0.5, frequency=8.0)
    res = optimal_damping(REF, 30.0, region)
    assert res.feasible is False
    assert res.intervals == ()
    assert res.margin < 0
    check_optimal(REF, 30.0, region, full=False, d_range=DEFAULT_DAMPING_RANGE)
    schedule = damping_schedule(REF, [30.0], region)
    assert not bool(schedule.feasible[0])
    assert schedule.intervals == ((),)


# ------------------------------------------------------------------ best margin (no feasible d)
def test_best_margin_stable_damping_between_grid_points() -> None:
    """Issue 10, item 13: the reference machine with ``C_F`` 1.5 times larger at 37.6 m/s,
    ``ζ ≥ 0.368``. No damping reaches the region; a band of stable dampings (about
    0.07..1.08 N m s/rad) exists, with a narrow margin peak between 0.2 and 0.3. The
    201-point grid search returned the unstable ``d = 20`` (a pair at +0.32 ± 0.51j)."""
    p, v, region = REF.replace(C_F=1.5 * REF.C_F), 37.6, PoleRegion(damping_ratio=0.368)
    grid = np.linspace(*DEFAULT_DAMPING_RANGE, N_SCAN)
    stable = member(STABILITY, loop_poles(p, v, grid, full=False))
    assert stable.any() and not stable.all()  # guards the case: stable and unstable d exist
    res = optimal_damping(p, v, region)
    assert not res.feasible
    poles = loop_poles_at(p, v, res.damping, full=False)
    assert float(poles.real.max()) < 0.0
    check_best_margin(
        p, v, region, res.damping, res.margin, full=False, d_range=DEFAULT_DAMPING_RANGE
    )


def test_best_margin_stable_beats_a_better_unstable_margin() -> None:
    """Reference machine, ``TIGHT`` region at 35 m/s: the largest margin on the search
    range (about −0.45 1/s, a slightly unstable pair) is at an unstable damping; every
    stable damping leaves the motor pole far outside the frequency circle (about −9.2).
    Stable beats unstable: the result is stable, at the stable set's best."""
    p, v = REF, 35.0
    grid = np.linspace(*DEFAULT_DAMPING_RANGE, GRID_BEST)
    all_poles = loop_poles(p, v, grid, full=False)
    margins = TIGHT.distances(all_poles).min(axis=1)
    stable = member(STABILITY, all_poles)
    assert stable.any()
    assert not stable[np.argmax(margins)]  # guards the case: the margin prefers instability
    assert margins.max() > margins[stable].max() + 1.0
    res = optimal_damping(p, v, TIGHT)
    assert not res.feasible
    assert float(loop_poles_at(p, v, res.damping, full=False).real.max()) < 0.0
    check_best_margin(p, v, TIGHT, res.damping, res.margin, full=False, d_range=(0.0, 20.0))


def test_best_margin_stable_beats_unstable_by_hand() -> None:
    """``p(s; d) = s² + b s + c``, ``b = −0.2 + 0.3 d``, ``c = −0.01 + 1.01 d``, ``d ∈ [0, 1]``,
    region ``ζ ≥ 0.9``, in companion form.

    Stable (Routh: ``b, c > 0``) exactly for ``d > 2/3``, where ``b ≤ 0.1`` and
    ``c ≥ 0.66``: damping ratio ``b / (2 √c) ≤ 0.062``, so no ``d`` is feasible. On the
    stable set the pair's distance to the sector grows towards ``d = 2/3``, where the
    pair reaches ``±j √c₀``, ``c₀ = 1.01 · 2/3 − 0.01``: an imaginary-axis pole lies at
    ``|s| sin(π/2 − arccos ζ) = ζ |s|`` from the sector edge, so the supremum of the
    margin over the stable set is ``−0.9 √c₀``, approached at the stability boundary;
    the result steps ``1e-9 max(1, d)`` inside it. Unstable dampings near ``d = 0.02``
    (a small real pole in the right half-plane) have a margin of about −0.1.
    """
    A0 = np.array([[0.0, 1.0], [0.01, 0.2]])
    M = np.array([[0.0, 0.0], [-1.01, -0.3]])  # last row gains −(c(d) − c(0), b(d) − b(0))
    region = PoleRegion(damping_ratio=0.9)
    ds = np.linspace(0.0, 1.0, 1001)
    all_poles = np.linalg.eigvals(A0[None] + ds[:, None, None] * M[None])
    assert region.distances(all_poles).min(axis=1).max() > -0.2  # the unstable side's best
    d, feasible, intervals = damping_module._solve_one(A0, M, region, 0.0, 1.0)
    assert not feasible and intervals == ()
    d_boundary = 2.0 / 3.0
    # the documented step into the stable set; 1e-15 for the root of the boundary crossing
    assert abs(d - (d_boundary + 1e-9)) <= 1e-15
    poles = np.linalg.eigvals(A0 + d * M)
    assert float(poles.real.max()) < 0.0
    sup = -0.9 * math.sqrt(1.01 * d_boundary - 0.01)
    # the margin's slope is O(1) (1/s)/(N m s/rad) here, so 1e-9 in d moves it ~1e-9
    assert abs(region.margin(poles) - sup) <= 1e-8
    # the batched solver, on the same family
    sol = solve_damping_batch(A0[None], M[None], region, 0.0, 1.0, polish=_polish_lower_end)
    assert not bool(sol.feasible[0])
    assert abs(float(sol.damping[0]) - d) <= 1e-15


def test_best_margin_at_a_breakaway_by_hand() -> None:
    """``p(s; d) = s² + d s + 1`` (companion form), region ``Re s ≤ −2``, ``d ∈ [0, 5]``.

    For ``d < 2`` the poles are ``−d/2 ± j √(1 − d²/4)`` (margin ``d/2 − 2``), for
    ``d > 2`` real, the slower ``−d/2 + √(d²/4 − 1)`` moving back towards 0: the margin
    peaks at the double pole ``−1`` at ``d = 2`` (a square-root cusp), at ``−1`` 1/s.
    """
    A0 = np.array([[0.0, 1.0], [-1.0, 0.0]])
    M = np.array([[0.0, 0.0], [0.0, -1.0]])
    region = PoleRegion(decay=2.0)
    for d in (
        damping_module._solve_one(A0, M, region, 0.0, 5.0)[0],
        float(
            solve_damping_batch(
                A0[None], M[None], region, 0.0, 5.0, polish=_polish_lower_end
            ).damping[0]
        ),
    ):
        # a defective double pole: eigenvalues (and the breakaway root) carry round-off
        # of ~sqrt(eps) ≈ 1.5e-8 relative, and the margin moves like sqrt(|d − 2|)
        assert abs(d - 2.0) <= 1e-7
        assert abs(region.margin(np.linalg.eigvals(A0 + d * M)) + 1.0) <= 1e-6


@st.composite
def margin_regions(draw: st.DrawFn) -> PoleRegion:
    """Regions from plain stability to tight decay, damping and frequency limits."""
    decay = draw(st.just(0.0) | st.floats(0.0, 1.5))
    damping_ratio = draw(st.just(0.0) | st.floats(0.05, 0.8))
    frequency = draw(st.just(math.inf) | st.floats(max(3.0, decay + 0.5), 300.0))
    return PoleRegion(decay=decay, damping_ratio=damping_ratio, frequency=frequency)


@settings(max_examples=40)
@given(
    p=near_reference_parameters(),
    region=margin_regions(),
    speeds=st.lists(st.floats(1.0, 45.0), min_size=1, max_size=3, unique=True),
    full=st.booleans(),
)
def test_best_margin_is_global_and_stable_first_on_random_machines(
    p: Parameters, region: PoleRegion, speeds: list[float], full: bool
) -> None:
    """Machines within ±50 % of the reference, random speeds and regions: at every speed
    where no damping reaches the region, the result is stable whenever some damping of a
    2001-point grid is, and no (stable) grid damping has a better margin
    (:func:`check_best_margin`)."""
    v = np.sort(np.array(speeds))
    s = damping_schedule(p, v, region, full=full)
    rows = np.flatnonzero(~s.feasible)
    assume(rows.size > 0)
    for k in rows.tolist():
        check_best_margin(
            p,
            float(v[k]),
            region,
            float(s.damping[k]),
            float(s.margin[k]),
            full=full,
            d_range=DEFAULT_DAMPING_RANGE,
        )


# ------------------------------------------------------------------ schedules
def test_schedule_at_interpolates_and_clamps() -> None:
    speeds = np.array([5.0, 10.0, 20.0, 30.0])
    s = damping_schedule(REF, speeds, PoleRegion(decay=0.2, damping_ratio=0.2))
    assert isinstance(s, DampingSchedule)
    assert len(s) == 4
    d = s.damping
    # linear interpolation, by hand; clamping outside the grid
    assert math.isclose(float(s.at(7.5)), 0.5 * (d[0] + d[1]), rel_tol=1e-14)
    assert math.isclose(float(s.at(12.5)), 0.75 * d[1] + 0.25 * d[2], rel_tol=1e-14)
    assert float(s.at(20.0)) == d[2]
    assert float(s.at(2.0)) == d[0]
    assert float(s.at(50.0)) == d[3]
    np.testing.assert_array_equal(
        s.at(np.array([[1.0, 5.0], [30.0, 99.0]])), [[d[0], d[0]], [d[3], d[3]]]
    )
    # items equal single-speed results
    for k, v in enumerate(speeds):
        one = optimal_damping(REF, float(v), PoleRegion(decay=0.2, damping_ratio=0.2))
        item = s[k]
        assert item.speed == v
        assert math.isclose(item.damping, one.damping, rel_tol=1e-12, abs_tol=1e-15)
        assert item.feasible == one.feasible
        assert item.intervals == one.intervals
    assert s.region == PoleRegion(decay=0.2, damping_ratio=0.2)
    assert s.d_range == DEFAULT_DAMPING_RANGE
    assert s.K.shape == (4, 4)
    assert s.poles.shape == (4, 4)
    assert damping_schedule(REF, speeds, full=True).K.shape == (4, 5)


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    "bad",
    [(1.0, 0.0), (2.0, 2.0), (-1.0, 5.0), (0.0, math.inf), (math.nan, 1.0), (1.0,), "ab", None],
)
def test_bad_d_range_rejected(bad: object) -> None:
    with pytest.raises(ParameterError, match="d_range"):
        optimal_damping(REF, 10.0, STABILITY, d_range=bad)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="d_range"):
        feasible_damping_intervals(-np.eye(2), np.zeros((2, 2)), STABILITY, bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", ["decay=0.1", {"decay": 0.1}, 0.1])
def test_bad_region_type_rejected(bad: object) -> None:
    with pytest.raises(ParameterError, match="PoleRegion"):
        optimal_damping(REF, 10.0, bad)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="PoleRegion"):
        damping_schedule(REF, [5.0, 10.0], bad)  # type: ignore[arg-type]


def test_bad_speed_rejected() -> None:
    with pytest.raises(ParameterError, match="speed"):
        optimal_damping(REF, 0.0)
    with pytest.raises(ParameterError, match="speed"):
        damping_schedule(REF, [5.0, -1.0])
