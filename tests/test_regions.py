"""Pole regions: validation, membership, exact distances, parsing and text forms.

Independent references: membership is rewritten here algebraically from the definitions
(``Re s ≤ −σ``, ``−Re s ≥ ζ |s|``, ``|s| ≤ ω``; strict ``Re s < 0`` when ``σ = 0``);
distances are measured to densely sampled boundary curves (the decay line, the two
damping rays, the frequency circle), never with the formulas of the code.

Sampling tolerance. Each boundary curve is sampled with arc-length spacing ``H``. The
distance to the sampled set is never smaller than the true distance (every sample lies
on the curve) and exceeds it by at most ``H`` (the true nearest point has a sample
within ``H`` along the curve, on the region's side at corners). Samples are computed in
floating point, so the lower bound holds up to ``SAMPLE_ROUND`` (a few ulps of the radii
used, ≤ 30).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rwsteer.design import DEFAULT_REGION, PoleRegion, parse_region
from rwsteer.models import ParameterError

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

H = 1e-3  # boundary sampling spacing (arc length) [1/s]
SAMPLE_ROUND = 1e-12  # rounding of the sample coordinates (|s| ≤ 30, cos/sin to 1 ulp)
RADIUS = 30.0  # every curve is sampled inside |s| ≤ RADIUS
POINT_RADIUS = 10.0  # test points have |s| ≤ POINT_RADIUS (nearest boundary within 2x)


# ------------------------------------------------------------------ independent helpers
def member(region: PoleRegion, s: complex) -> bool:
    """Membership written from the definitions."""
    ok = s.real < 0.0 if region.decay == 0.0 else -s.real >= region.decay
    ok = ok and -s.real >= region.damping_ratio * abs(s)
    return ok and abs(s) <= region.frequency


def constraint_slacks(region: PoleRegion, s: complex) -> dict[str, float]:
    """Algebraic slack of each active constraint (> 0 strictly inside, same sign as the
    Euclidean distance; not the distance itself for the sector)."""
    out = {"decay": -s.real - region.decay}
    if region.damping_ratio > 0:
        out["damping_ratio"] = -s.real - region.damping_ratio * abs(s)
    if math.isfinite(region.frequency):
        out["frequency"] = region.frequency - abs(s)
    return out


def boundary_curves(region: PoleRegion) -> dict[str, ComplexArray]:
    """Dense samples of each active constraint's full boundary curve, ``|s| ≤ RADIUS``."""
    curves: dict[str, ComplexArray] = {}
    y = np.arange(-RADIUS, RADIUS + H, H)
    curves["decay"] = np.asarray(-region.decay + 1j * y, dtype=complex)
    if region.damping_ratio > 0:
        th = math.acos(region.damping_ratio)
        rho = np.arange(0.0, RADIUS + H, H)
        upper = rho * complex(-math.cos(th), math.sin(th))
        curves["damping_ratio"] = np.concatenate([upper, np.conj(upper)])
    if math.isfinite(region.frequency):
        n = math.ceil(2 * math.pi * region.frequency / H)
        ang = np.linspace(-math.pi, math.pi, n + 1)  # includes the real point −ω
        curves["frequency"] = region.frequency * np.exp(1j * ang)
    return curves


def in_closed_region(region: PoleRegion, s: ComplexArray, *, skip: str = "") -> NDArray[np.bool_]:
    """Closed region (non-strict decay) of an array of points, algebraically; ``skip``
    leaves out one constraint (the one whose curve the points were sampled on: they
    satisfy it with equality, up to the rounding of the sample coordinates)."""
    ok = np.ones(s.shape, dtype=bool)
    if skip != "decay":
        ok &= -s.real >= region.decay
    if skip != "damping_ratio":
        ok &= -s.real >= region.damping_ratio * np.abs(s)
    if skip != "frequency":
        ok &= np.abs(s) <= region.frequency
    return ok


def sampled_distance_to_region_boundary(region: PoleRegion, s: complex) -> float:
    """Distance to the region's boundary: the samples of every curve that lie in the
    closed region (the boundary is exactly the in-region part of the curves)."""
    pts = np.concatenate(
        [c[in_closed_region(region, c, skip=k)] for k, c in boundary_curves(region).items()]
    )
    return float(np.abs(pts - s).min())


def sampled_distance_to_curve(region: PoleRegion, name: str, s: complex) -> float:
    """Distance to one constraint's whole boundary curve (= to its set, from outside)."""
    return float(np.abs(boundary_curves(region)[name] - s).min())


# ------------------------------------------------------------------ strategies
@st.composite
def regions(draw: st.DrawFn) -> PoleRegion:
    """Regions mixing the three parts; the frequency exceeds the decay by ≥ 0.5."""
    decay = draw(st.just(0.0) | st.floats(0.0, 4.0))
    damping_ratio = draw(st.just(0.0) | st.floats(0.05, 0.95))
    freq = draw(st.just(math.inf) | st.floats(decay + 0.5, 15.0))
    return PoleRegion(decay=decay, damping_ratio=damping_ratio, frequency=freq)


def points(radius: float = POINT_RADIUS) -> st.SearchStrategy[complex]:
    return st.builds(
        complex,
        st.floats(-radius, radius, allow_nan=False),
        st.floats(-radius, radius, allow_nan=False),
    )


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    ("field", "bad"),
    [
        ("decay", -1e-12),
        ("decay", -1.0),
        ("decay", math.nan),
        ("decay", math.inf),
        ("decay", True),
        ("decay", "0.5"),
        ("decay", None),
        ("damping_ratio", -0.01),
        ("damping_ratio", 1.0),
        ("damping_ratio", 1.5),
        ("damping_ratio", math.nan),
        ("damping_ratio", math.inf),
        ("damping_ratio", False),
        ("damping_ratio", "0.2"),
        ("frequency", -1.0),
        ("frequency", 0.0),
        ("frequency", -math.inf),
        ("frequency", math.nan),
        ("frequency", True),
        ("frequency", "10"),
    ],
)
def test_invalid_field_rejected_naming_it(field: str, bad: object) -> None:
    with pytest.raises(ParameterError, match=f"region {field}"):
        PoleRegion(**{field: bad})  # type: ignore[arg-type]


@pytest.mark.parametrize(("decay", "freq"), [(2.0, 2.0), (2.0, 1.5), (0.5, 0.25)])
def test_frequency_not_above_decay_rejected(decay: float, freq: float) -> None:
    """``|s| ≤ ω`` and ``Re s ≤ −σ`` with ``ω ≤ σ``: empty (or a single point) region."""
    with pytest.raises(ParameterError, match="frequency"):
        PoleRegion(decay=decay, frequency=freq)


def test_valid_fields_and_defaults() -> None:
    r = PoleRegion()
    assert (r.decay, r.damping_ratio, r.frequency) == (0.0, 0.0, math.inf)
    r = PoleRegion(decay=1, damping_ratio=0, frequency=3)  # ints accepted and stored as floats
    assert isinstance(r.decay, float)
    assert isinstance(r.frequency, float)
    assert PoleRegion(decay=2.0, frequency=2.0 + 1e-12).frequency > 2.0
    assert PoleRegion(damping_ratio=0.999).damping_ratio == 0.999
    assert PoleRegion(decay=np.float64(0.5)).decay == 0.5
    assert math.isclose(PoleRegion(damping_ratio=0.5).sector_angle, math.pi / 3, rel_tol=1e-15)
    assert PoleRegion(damping_ratio=0.0).sector_angle == math.pi / 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.decay = 2.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        PoleRegion(0.1)  # type: ignore[call-arg]  # keyword-only
    assert PoleRegion(decay=0.2, damping_ratio=0.2) == DEFAULT_REGION
    # the old name is gone (it read as N m s/rad, the toolkit's damping everywhere else)
    with pytest.raises(TypeError):
        PoleRegion(damping=0.2)  # type: ignore[call-arg]
    assert not hasattr(DEFAULT_REGION, "damping")


# ------------------------------------------------------------------ contains
def test_contains_each_constraint_inside_outside_and_on_boundary() -> None:
    # stability only: strict, the imaginary axis is never stable
    r = PoleRegion()
    assert r.contains([-1.0, -1e-300, -5e-324 + 3j, -2 - 7j])
    for s in (0.0, 0.0 + 2j, 1e-300, 1.0 - 1j):
        assert not r.contains([s])
        assert not r.contains([-1.0, s])
    assert not r.contains([1j], tol=1.0)  # tol never admits a marginal pole at σ = 0
    # decay: Re s ≤ −σ, closed
    r = PoleRegion(decay=0.5)
    assert r.contains([-0.5, -0.5 + 3j, -0.5 - 3j, -4.0])  # exactly on the line: inside
    assert not r.contains([np.nextafter(-0.5, 0.0)])
    assert not r.contains([-0.49 + 1j])
    assert r.contains([-0.49 + 1j], tol=0.02)
    assert not r.contains([-0.49 + 1j], tol=0.009)
    # frequency: |s| ≤ ω, closed; |−3 ± 4j| = 5 exactly in floating point
    r = PoleRegion(frequency=5.0)
    assert r.contains([-3 + 4j, -3 - 4j, -5.0, -4.99])
    assert not r.contains([-3 + 4.000001j])
    assert not r.contains([-5.000001])
    # damping: −Re s ≥ ζ |s|; ζ = 0.8 on −4 ± 3j exactly (0.8 · 5 == 4.0 in floats).
    # The code measures angles (acos, arctan2), which round by ~1 ulp of |s|: on the
    # boundary it accepts with tol of a few ulps of |s| (4 · eps · 5 ≈ 4.4e-15).
    r = PoleRegion(damping_ratio=0.8)
    tol = 4 * np.finfo(float).eps * 5.0
    assert r.contains([-4 + 3j, -4 - 3j], tol=tol)
    assert r.contains([-4 + 2.9j, -4.0, -1e-9])
    assert not r.contains([-4 + 3.0001j], tol=tol)
    assert not r.contains([-1 + 1j])  # ζ = 1/√2 < 0.8
    assert not r.contains([2.0])  # behind the apex
    # all three
    r = PoleRegion(decay=1.0, damping_ratio=0.6, frequency=5.0)
    assert r.contains([-3 + 4j], tol=tol)  # on the damping ray and on the circle
    assert r.contains([-1.0, -2 + 1j, -4.5])
    assert not r.contains([-0.9])  # decay
    assert not r.contains([-1 + 1.5j])  # damping: ζ = 0.55
    assert not r.contains([-5.5])  # frequency
    # empty set of poles, and bad tolerances
    assert r.contains(np.zeros(0, dtype=complex))
    for bad in (-1e-9, math.nan, math.inf):
        with pytest.raises(ParameterError, match="tol"):
            r.contains([-2.0], tol=bad)


@settings(max_examples=100)
@given(region=regions(), s=points())
def test_contains_matches_definition_away_from_boundaries(region: PoleRegion, s: complex) -> None:
    slacks = constraint_slacks(region, s)
    assume(min(abs(x) for x in slacks.values()) > 1e-9)  # not on a boundary
    assert region.contains([s]) == member(region, s)
    assert region.contains([s, np.conj(s)]) == member(region, s)
    assert region.contains(np.array([[s, -region.decay - 1.0]])) == (
        member(region, s) and member(region, complex(-region.decay - 1.0))
    )


# ------------------------------------------------------------------ distances
@settings(max_examples=60)
@given(
    region=regions(),
    angle_frac=st.floats(0.0, 0.999),
    radius_frac=st.floats(0.0, 1.0),
    sign=st.sampled_from([1.0, -1.0]),
)
def test_distance_inside_is_exact_euclidean_distance_to_boundary(
    region: PoleRegion, angle_frac: float, radius_frac: float, sign: float
) -> None:
    # Inside points in polar form about the negative real axis: angle φ inside the
    # sector, radius between the decay line (σ / cos φ) and min(ω, POINT_RADIUS).
    phi = angle_frac * region.sector_angle
    r_lo = region.decay / math.cos(phi)
    r_hi = min(region.frequency, POINT_RADIUS)
    assume(r_lo < r_hi)
    rho = r_lo + radius_frac * (r_hi - r_lo)
    s = complex(-rho * math.cos(phi), sign * rho * math.sin(phi))
    assume(all(x > 1e-9 for x in constraint_slacks(region, s).values()))  # strictly inside
    got = float(region.distances([s])[0])
    sampled = sampled_distance_to_region_boundary(region, s)
    # sampled ∈ [exact − SAMPLE_ROUND, exact + H] (module docstring)
    assert got > 0.0
    assert got <= sampled + SAMPLE_ROUND
    assert sampled <= got + H
    assert region.margin([s, -region.decay - 1e-3 + 0j]) <= got


@settings(max_examples=60)
@given(region=regions(), s=points(), data=st.data())
def test_distance_outside_single_violation_is_distance_to_violated_set(
    region: PoleRegion, s: complex, data: st.DataObject
) -> None:
    slacks = constraint_slacks(region, s)
    violated = [k for k, x in slacks.items() if x < -1e-9]
    assume(len(violated) == 1 and all(abs(x) > 1e-9 for x in slacks.values()))
    got = float(region.distances([s])[0])
    sampled = sampled_distance_to_curve(region, violated[0], s)
    # For a point outside a closed set, the distance to the set is the distance to its
    # boundary curve; same sampling bounds as inside.
    assert got < 0.0
    assert -got <= sampled + SAMPLE_ROUND
    assert sampled <= -got + H
    assert not region.contains([s])


@settings(max_examples=40)
@given(region=regions(), s=points())
def test_distance_outside_is_a_lower_bound_of_the_distance_to_the_region(
    region: PoleRegion, s: complex
) -> None:
    """Any number of violations: ``|d| ≤ dist(s, region)`` and ``|d|`` is the largest
    distance to a violated constraint set."""
    slacks = constraint_slacks(region, s)
    violated = [k for k, x in slacks.items() if x < -1e-9]
    assume(violated and all(abs(x) > 1e-9 for x in slacks.values()))
    got = float(region.distances([s])[0])
    to_region = sampled_distance_to_region_boundary(region, s)
    assert -got <= to_region + SAMPLE_ROUND
    largest = max(sampled_distance_to_curve(region, k, s) for k in violated)
    assert -got <= largest + SAMPLE_ROUND
    assert largest <= -got + H


def test_distances_closed_forms_and_shape() -> None:
    """A few hand values; output has the shape of the input; margin is the minimum."""
    r = PoleRegion(decay=1.0, damping_ratio=0.6, frequency=5.0)
    # −2: 1 to the decay line, 3 to the circle, 2·sin(acos 0.6) = 1.6 to the rays
    # −1 + 0.5j lies exactly on the decay line (inside the sector and the disk) → 0.
    s = np.array([[-2.0, -1.0 + 0.5j], [-4.0, 1.0]])
    d = r.distances(s)
    assert d.shape == (2, 2)
    np.testing.assert_allclose(d[0, 0], 1.0, rtol=1e-15)
    assert d[0, 1] == 0.0
    np.testing.assert_allclose(d[1, 0], 1.0, rtol=1e-15)  # circle at distance 1
    # 1.0: violates decay by 2, damping (behind the apex: distance |s| = 1), frequency ok
    np.testing.assert_allclose(d[1, 1], -2.0, rtol=1e-15)
    assert r.margin(s) == d.min()
    assert r.margin(np.zeros(0)) == math.inf
    np.testing.assert_allclose(PoleRegion(damping_ratio=0.6).distances([-2.0]), [1.6], rtol=1e-14)


# ------------------------------------------------------------------ parse / text
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            "decay=0.5,damping_ratio=0.3,frequency=50",
            PoleRegion(decay=0.5, damping_ratio=0.3, frequency=50),
        ),
        ("frequency=50,decay=0.5", PoleRegion(decay=0.5, frequency=50)),
        ("damping_ratio=0.2", PoleRegion(damping_ratio=0.2)),
        (" decay = 0.1 , damping_ratio=0.25 ,", PoleRegion(decay=0.1, damping_ratio=0.25)),
        ("decay=0.1,zeta=0.2", PoleRegion(decay=0.1, damping_ratio=0.2)),  # zeta: synonym
        ("zeta = 0.3,frequency=9", PoleRegion(damping_ratio=0.3, frequency=9)),
        ("decay=1e-1,frequency=inf", PoleRegion(decay=0.1)),
        ("frequency=Infinity", PoleRegion()),
        ("", PoleRegion()),
        ("decay=0", PoleRegion()),
    ],
)
def test_parse_region_accepts(text: str, expected: PoleRegion) -> None:
    assert parse_region(text) == expected


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("decay=0.1,Zeta=0.2", "Zeta"),
        ("Decay=0.1", "Decay"),
        ("decay=0.1,decay=0.2", "twice"),
        ("damping_ratio=0.1, damping_ratio=0.1", "twice"),
        ("zeta=0.1,zeta=0.2", "twice"),
        ("zeta=0.2,damping_ratio=0.2", r"'damping_ratio' is given twice \(as 'zeta' and"),
        ("damping_ratio=0.2,decay=0,zeta=0.3", "given twice"),
        ("decay=abc", "not a number"),
        ("damping_ratio=", "not a number"),
        ("zeta=0.2x", "zeta"),
        ("frequency=10rad/s", "not a number"),
        ("decay", "KEY=VALUE"),
        ("decay=0.1;damping_ratio=0.2", "not a number"),
        ("damping_ratio=1.2", "damping_ratio"),
        ("zeta=1.2", "damping_ratio"),
        ("decay=nan", "decay"),
        ("decay=-1", "decay"),
        ("decay=5,frequency=4", "frequency"),
    ],
)
def test_parse_region_rejects(text: str, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        parse_region(text)


@pytest.mark.parametrize(
    "text", ["damping=0.2", "decay=0.1,damping=0", "damping=", "damping_ratio=0.2,damping=0.2"]
)
def test_parse_region_refuses_the_old_damping_key_with_a_hint(text: str) -> None:
    """``damping`` is N m s/rad everywhere else: the key is refused, naming it and
    saying what to write instead, whatever its value."""
    with pytest.raises(ParameterError) as err:
        parse_region(text, base=DEFAULT_REGION)
    msg = str(err.value)
    assert "'damping'" in msg and "N m s/rad" in msg
    assert "damping_ratio=Z" in msg and "zeta=Z" in msg


def test_as_dict_and_describe() -> None:
    r = PoleRegion(decay=0.5, damping_ratio=0.3, frequency=50)
    assert r.as_dict() == {"decay": 0.5, "damping_ratio": 0.3, "frequency": 50.0}
    assert PoleRegion().as_dict() == {"decay": 0.0, "damping_ratio": 0.0, "frequency": None}
    assert list(DEFAULT_REGION.as_dict()) == ["decay", "damping_ratio", "frequency"]
    assert "damping" not in DEFAULT_REGION.as_dict()
    json.dumps(PoleRegion().as_dict(), allow_nan=False)  # JSON without Infinity
    # round trip through the CLI text form
    for reg in (r, PoleRegion(), PoleRegion(damping_ratio=0.2), PoleRegion(decay=0.1, frequency=8)):
        items = [f"{k}={'inf' if v is None else repr(v)}" for k, v in reg.as_dict().items()]
        assert parse_region(",".join(items)) == reg
    assert r.describe() == "Re s <= -0.5, zeta >= 0.3, |s| <= 50 rad/s"
    assert PoleRegion().describe() == "Re s < 0"
    assert PoleRegion(damping_ratio=0.25).describe() == "Re s < 0, zeta >= 0.25"
    assert PoleRegion(decay=0.2, frequency=8).describe() == "Re s <= -0.2, |s| <= 8 rad/s"
