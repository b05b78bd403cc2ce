"""``rwsteer.testing``: the assertion helpers pass on good designs and fail informatively.

The failure messages must name the offending pole, the speed and the distance to the
region; the distances are recomputed here from the geometry of each constraint
(half-plane, sector, disk) written out independently of :class:`PoleRegion`. The
example module and the failure message shown in ``docs/testing.md`` are executed, so
the page cannot drift from the code.
"""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

from rwsteer.design import (
    DEFAULT_REGION,
    PoleRegion,
    certify,
    certify_robust,
    damping_schedule,
    emulation_gains,
)
from rwsteer.models import Parameters, linearize_sweep
from rwsteer.testing import (
    assert_certified,
    assert_closed_loops_in_region,
    assert_poles_in_region,
    assert_schedule_in_region,
)

FloatArray = NDArray[np.float64]
REF = Parameters.reference()
ROOT = Path(__file__).resolve().parent.parent
POLE_LINE = re.compile(r"pole (\S+?)j is outside the region by (\S+) 1/s")


# ----------------------------------------------------------------- independent geometry
def violation(s: complex, decay: float, zeta: float, omega: float) -> float:
    """Largest distance from ``s`` to one of the violated constraint sets (0 if inside).

    Half-plane ``Re s <= −σ``: ``Re s + σ``. Sector of half-angle ``θ = arccos ζ`` about
    the negative real axis: with ``ψ`` the angle of ``s`` from that axis, the nearest
    point is on the boundary ray while ``ψ − θ < 90°`` (distance ``|s| sin(ψ − θ)``),
    otherwise the apex (distance ``|s|``). Disk ``|s| <= ω``: ``|s| − ω``.
    """
    out = [max(s.real + decay, 0.0)]
    if zeta > 0:
        theta = math.acos(zeta)
        psi = math.atan2(abs(s.imag), -s.real)
        if psi > theta:
            gap = psi - theta
            out.append(abs(s) * math.sin(gap) if gap < math.pi / 2 else abs(s))
    if math.isfinite(omega):
        out.append(max(abs(s) - omega, 0.0))
    return max(out)


def parse_poles(message: str) -> list[tuple[complex, float]]:
    """``(pole, distance)`` of every ``pole ... is outside the region by ... 1/s``."""
    return [(complex(z + "j"), float(d)) for z, d in POLE_LINE.findall(message)]


def emulation_loops(speeds: FloatArray, damping: FloatArray) -> FloatArray:
    """``A − B_u K_emul`` of the reference machine, ``(N, 4, 4)``."""
    sweep = linearize_sweep("sbw", speeds, REF)
    K = emulation_gains(REF, speeds, damping)
    out: FloatArray = sweep.A - sweep.B[:, :, 0][:, :, None] * K[:, None, :]
    return out


# ----------------------------------------------------------------- assert_poles_in_region
def test_poles_inside_pass() -> None:
    region = PoleRegion(decay=0.2, damping_ratio=0.2, frequency=50.0)
    assert_poles_in_region([-1.0 + 0.5j, -1.0 - 0.5j, -30.0], region, speed=10.0)
    # The region is closed for σ > 0: a pole on the decay line is accepted ...
    assert_poles_in_region([-0.2 + 0.0j], PoleRegion(decay=0.2))
    # ... but σ = 0 means strict stability.
    with pytest.raises(AssertionError, match=r"pole 0\+1j is outside"):
        assert_poles_in_region([1j, -1j], PoleRegion())


def test_decay_violation_names_pole_speed_and_distance() -> None:
    region = PoleRegion(decay=0.2, damping_ratio=0.2)
    message = (
        "emulation d=0.5: 1 pole(s) at speed 12.5 m/s outside Re s <= -0.2, zeta >= 0.2: "
        "pole 0.1+1j is outside the region by 0.3 1/s"
    )
    # Only the offending pole is listed (−1+0.5j is inside), distance Re s + σ = 0.3.
    with pytest.raises(AssertionError, match=f"^{re.escape(message)}$"):
        assert_poles_in_region(
            [-1.0 + 0.5j, 0.1 + 1.0j], region, speed=12.5, label="emulation d=0.5"
        )


def test_sector_violation_distance() -> None:
    region = PoleRegion(decay=0.05, damping_ratio=0.2)
    z = -0.1 + 2.0j  # inside the decay limit, outside the damping sector
    d = violation(z, 0.05, 0.2, math.inf)
    with pytest.raises(AssertionError) as info:
        assert_poles_in_region([z], region, speed=30.0)
    text = str(info.value)
    assert "at speed 30 m/s" in text and "zeta >= 0.2" in text
    [(pole, dist)] = parse_poles(text)
    assert pole == z
    assert dist == pytest.approx(d, rel=5e-3)  # printed to 3 significant digits
    assert d == pytest.approx(0.302, abs=5e-4)  # 2.0025 · sin(87.14° − 78.46°)


def test_frequency_violation_distance_and_no_speed() -> None:
    with pytest.raises(AssertionError) as info:
        assert_poles_in_region([-40.0 + 30.0j, -1.0], PoleRegion(frequency=45.0))
    text = str(info.value)
    assert "at speed" not in text  # no speed given
    assert text.startswith("1 pole(s) outside Re s < 0, |s| <= 45 rad/s: ")
    [(pole, dist)] = parse_poles(text)
    assert pole == -40.0 + 30.0j and dist == pytest.approx(5.0, rel=1e-12)  # |s| − ω


def test_tolerance() -> None:
    region = PoleRegion(decay=0.2)
    pole = [-0.2 + 1e-10 + 1.0j]  # 1e-10 1/s outside
    with pytest.raises(AssertionError, match="outside the region by 1e-10 1/s"):
        assert_poles_in_region(pole, region)
    assert_poles_in_region(pole, region, tol=1e-9)


@st.composite
def regions(draw: st.DrawFn) -> PoleRegion:
    decay = draw(st.sampled_from([0.0, 0.1, 1.0]))
    zeta = draw(st.sampled_from([0.0, 0.2, 0.7]))
    omega = draw(st.sampled_from([math.inf, 5.0, 40.0]))
    return PoleRegion(decay=decay, damping_ratio=zeta, frequency=omega)


@given(
    region=regions(),
    re_parts=st.lists(st.floats(-60.0, 5.0), min_size=1, max_size=6),
    im_parts=st.lists(st.floats(0.0, 60.0), min_size=6, max_size=6),
    speed=st.floats(0.5, 60.0),
)
def test_messages_list_exactly_the_outside_poles(
    region: PoleRegion, re_parts: list[float], im_parts: list[float], speed: float
) -> None:
    poles = [complex(a, b) for a, b in zip(re_parts, im_parts, strict=False)]
    viol = [violation(z, region.decay, region.damping_ratio, region.frequency) for z in poles]
    # σ = 0 is strict: a pole on the imaginary axis is outside with distance 0.
    outside = [
        (z, v)
        for z, v in zip(poles, viol, strict=True)
        if v > 0 or (region.decay == 0 and z.real >= 0)
    ]
    if not outside:
        assert_poles_in_region(poles, region, speed=speed)
        return
    with pytest.raises(AssertionError) as info:
        assert_poles_in_region(poles, region, speed=speed, label="design")
    text = str(info.value)
    assert text.startswith(f"design: {len(outside)} pole(s) at speed {speed:g} m/s outside ")
    listed = parse_poles(text)
    assert len(listed) == len(outside)
    for (z_msg, d_msg), (z, v) in zip(listed, outside, strict=True):
        # Six significant digits of each part of the pole, three of the distance.
        assert abs(z_msg - z) <= 1e-5 * max(abs(z), 1e-3)
        assert abs(d_msg) == pytest.approx(v, rel=5e-3, abs=1e-12)


# ----------------------------------------------------------------- assert_closed_loops_in_region
def test_closed_loops_pass_and_fail_listing_every_speed() -> None:
    good = damping_schedule(REF, [5.0, 10.0], DEFAULT_REGION)
    assert np.all(good.feasible)
    speeds = np.array([5.0, 10.0, 20.0, 30.0])
    # The optimal damping at 5 and 10 m/s, too little (0.2 N m s/rad) at 20 and 30 m/s.
    damping = np.array([good.damping[0], good.damping[1], 0.2, 0.2])
    A_cl = emulation_loops(speeds, damping)
    assert_closed_loops_in_region(speeds[:2], A_cl[:2], DEFAULT_REGION)
    with pytest.raises(AssertionError) as info:
        assert_closed_loops_in_region(speeds, A_cl, DEFAULT_REGION, label="d = 0.2")
    text = str(info.value)
    lines = text.splitlines()
    assert lines[0] == "d = 0.2: 2 of 4 speeds fail:"
    assert len(lines) == 3
    for line, v, A in zip(lines[1:], (20.0, 30.0), A_cl[2:], strict=True):
        assert f"at speed {v:g} m/s outside {DEFAULT_REGION.describe()}" in line
        eig = np.linalg.eigvals(A)
        listed = parse_poles(line)
        assert listed
        for z, d in listed:
            # Each named pole is an eigenvalue of that closed loop (6 printed digits) ...
            assert np.abs(eig - z).min() <= 1e-5 * abs(z)
            # ... with its distance to the region.
            assert d == pytest.approx(violation(z, 0.2, 0.2, math.inf), rel=5e-3)
        # Every eigenvalue outside the region is named.
        n_out = sum(violation(complex(e), 0.2, 0.2, math.inf) > 0 for e in eig)
        assert len(listed) == n_out
    assert "at speed 5 m/s" not in text and "at speed 10 m/s" not in text


def test_closed_loops_shape_is_checked() -> None:
    with pytest.raises(ValueError, match=r"A_cl has shape \(2, 4, 4\); expected \(3, n, n\)"):
        assert_closed_loops_in_region([1.0, 2.0, 3.0], np.zeros((2, 4, 4)), DEFAULT_REGION)


# ----------------------------------------------------------------- assert_schedule_in_region
def test_feasible_schedule_passes() -> None:
    schedule = damping_schedule(REF, np.arange(2.0, 31.0), DEFAULT_REGION)
    assert_schedule_in_region(schedule)


def test_infeasible_speed_is_named_with_its_best_margin() -> None:
    region = PoleRegion(decay=0.5)
    schedule = damping_schedule(REF, [10.0, 45.0], region)
    assert schedule.feasible.tolist() == [True, False]
    # Independently: the best damping at 45 m/s leaves the slowest pole right of −0.5.
    A = emulation_loops(np.array([45.0]), schedule.damping[1:])[0]
    margin = -float(np.linalg.eigvals(A).real.max()) - 0.5
    assert margin < 0.0
    with pytest.raises(AssertionError) as info:
        assert_schedule_in_region(schedule)
    text = str(info.value)
    found = re.fullmatch(
        r"no damping in \(0\.0, 20\.0\) N m s/rad reaches the region at speed 45 m/s "
        r"\(best margin (\S+) 1/s at d = (\S+)\)",
        text,
    )
    assert found is not None, text
    assert float(found.group(1)) == pytest.approx(margin, rel=5e-3)
    assert float(found.group(2)) == pytest.approx(schedule.damping[1], rel=1e-4)


def test_schedule_poles_are_checked_against_its_region() -> None:
    # A schedule whose region was tightened after design (as if the requirement changed):
    # feasible flags are set, the poles at 20 m/s (slowest Re s ≈ −0.44) miss decay 0.5.
    schedule = damping_schedule(REF, [10.0, 20.0], DEFAULT_REGION)
    tighter = dataclasses.replace(schedule, region=PoleRegion(decay=0.5))
    slow = schedule.poles[1][0]
    with pytest.raises(AssertionError) as info:
        assert_schedule_in_region(tighter)
    text = str(info.value)
    assert "at speed 20 m/s outside Re s <= -0.5" in text
    assert "at speed 10 m/s" not in text
    listed = parse_poles(text)
    assert len(listed) == 2  # the slow complex pair
    assert min(abs(z - slow) for z, _ in listed) <= 1e-5 * abs(slow)
    for z, d in listed:
        assert d == pytest.approx(z.real + 0.5, rel=5e-3)


# ----------------------------------------------------------------- assert_certified
def test_single_certificates() -> None:
    region = PoleRegion(decay=0.5)
    assert_certified(certify(np.array([[-1.0, 2.0], [0.0, -3.0]]), region))
    bad = certify(np.array([[0.2, 1.0], [-1.0, 0.2]]), region)
    assert bad.status == "infeasible"
    with pytest.raises(AssertionError) as info:
        assert_certified(bad, what="spiral")
    text = str(info.value)
    assert text.startswith("spiral is not certified: status 'infeasible' (")
    assert bad.message in text


def test_robust_certificate_passes_when_every_piece_is_certified() -> None:
    cert = certify_robust(REF, (5.0, 20.0), region=PoleRegion(decay=0.1), damping=2.0)
    assert cert.status == "certified"
    assert_certified(cert, what="d = 2")


def test_robust_certificate_names_every_failing_sub_interval() -> None:
    # d = 0.15 stabilises only the low speeds (about 7 LMI solves with min_width 3).
    cert = certify_robust(REF, (5.0, 20.0), region=PoleRegion(), damping=0.15, min_width=3.0)
    statuses = [p.status for p in cert.intervals]
    assert "certified" in statuses and cert.status != "certified"
    with pytest.raises(AssertionError) as info:
        assert_certified(cert, what="d = 0.15")
    text = str(info.value)
    assert text.startswith("d = 0.15 is not certified on [")
    for piece in cert.intervals:
        lo, hi = piece.speed_interval
        named = f"[{lo:g}, {hi:g}] m/s: {piece.status}"
        if piece.certified:
            assert f"[{lo:g}, {hi:g}] m/s" not in text
        else:
            assert named in text and piece.message in text


# ----------------------------------------------------------------- docs/testing.md
def docs_block(marker: str) -> str:
    """The fenced block that follows ``<!-- marker -->`` in ``docs/testing.md``."""
    text = (ROOT / "docs" / "testing.md").read_text(encoding="utf-8")
    found = re.search(rf"<!-- {re.escape(marker)} -->\s*```[a-z]*\n(.*?)^```", text, re.S | re.M)
    assert found is not None, f"docs/testing.md: no block after <!-- {marker} -->"
    return found.group(1)


def test_docs_example_module_passes(tmp_path: Path) -> None:
    module = tmp_path / "test_steering_design.py"
    module.write_text(docs_block("example-module"), encoding="utf-8")
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(module)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(r"\b\d+ passed\b", proc.stdout) and "failed" not in proc.stdout


def test_docs_failure_message_is_the_real_one() -> None:
    code = docs_block("failure-snippet")
    expected = docs_block("failure-message").strip()
    with pytest.raises(AssertionError) as info:
        exec(compile(code, "docs/testing.md", "exec"), {})
    assert f"AssertionError: {info.value}" == expected
