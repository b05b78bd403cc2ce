"""The study's linear weave metrics (0.2 Hz, 0.1 g, hand-wheel angle imposed).

References: python-control's frequency response of the free-control loop (``evalfr``)
for ``H_θ = θ/τ_D`` and ``H_a = a_y/τ_D``, from which the angle-imposed responses are
``T = 1/H_θ`` and ``G = H_a/H_θ``; the zero-frequency limit, which must be the static
torque gradient and steering sensitivity; and the numbers the issue measured on the
reference machine at 10 m/s. Tolerances: a 4×4 complex solve against python-control's
own evaluation, rtol 1e-9 (condition numbers below 1e5 here); the low-frequency limit
differs from the static value by O(ω) with ω = 2π·1e-6 rad/s, hence rtol 1e-4.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import given, settings
from numpy.testing import assert_allclose
from numpy.typing import NDArray

from rwsteer.design import design
from rwsteer.models import GRAVITY, Parameters, linearize_sweep
from rwsteer.studies.response import closed_loop, signal_rows, weave_metrics

from .strategies import physical_parameters, speeds

REF = Parameters.reference()
TO_G100 = np.radians(100.0) / GRAVITY  # (m/s^2 per rad) -> g per 100 deg


Loop = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


def loop(p: Parameters, v: float, name: str) -> Loop:
    if name in ("fws-column", "rws-column"):
        sw = linearize_sweep(name, [v], p)
        K = None
    else:
        sw = linearize_sweep("sbw", [v], p)
        K = design(name, p, [v]).K  # type: ignore[arg-type]
    A, b = closed_loop(sw, K)
    return A, b, signal_rows(sw, p, K)


def by_python_control(
    A: NDArray[np.float64],
    b: NDArray[np.float64],
    C: NDArray[np.float64],
    f: float,
    amplitude: float,
) -> tuple[float, float, float]:
    sys = control.ss(A[0], b[0][:, None], C[0][[2, 3]], np.zeros((2, 1)))
    H = np.asarray(sys(2j * np.pi * f)).reshape(2)
    T, G = 1.0 / H[0], H[1] / H[0]
    tg = T / G
    return (
        float(GRAVITY * tg.real),
        float(amplitude * GRAVITY * abs(tg.imag)),
        float(abs(G) / np.cos(np.angle(G)) * TO_G100),
    )


NAMES = ["fws-column", "rws-column", "emulation", "feel-emulation", "lqr"]


@settings(max_examples=25, deadline=None)
@given(p=physical_parameters(), v=speeds(1.0, 40.0))
def test_weave_metrics_match_python_control(p: Parameters, v: float) -> None:
    for name in NAMES:
        A, b, C = loop(p, v, name)
        got = weave_metrics(A, b, C, frequency=0.2, amplitude=0.1)
        ref = by_python_control(A, b, C, 0.2, 0.1)
        for key, expected in zip(
            ("weave_torque_gradient", "weave_torque_at_0g", "weave_sensitivity"), ref, strict=True
        ):
            assert_allclose(got[key][0], expected, rtol=1e-9, atol=1e-12, err_msg=f"{name} {key}")


@pytest.mark.parametrize("name", NAMES)
def test_zero_frequency_limit_is_the_static_feel(name: str) -> None:
    A, b, C = loop(REF, 10.0, name)
    got = weave_metrics(A, b, C, frequency=1e-6, amplitude=0.1)
    x = -np.linalg.solve(A[0], b[0])
    theta, a_y = C[0][2] @ x, C[0][3] @ x
    assert_allclose(got["weave_torque_gradient"][0], GRAVITY / a_y, rtol=1e-4)
    assert_allclose(got["weave_sensitivity"][0], a_y / theta * TO_G100, rtol=1e-4)
    assert got["weave_torque_at_0g"][0] < 1e-3  # no hysteresis at rest


def test_issue_numbers_at_10_m_s() -> None:
    """Issue 11: fws-column 10.3 N m/g and 0.28 N m at 0 g, emulation 5.85 and 2.70."""
    fws = weave_metrics(*loop(REF, 10.0, "fws-column"), frequency=0.2, amplitude=0.1)
    emu = weave_metrics(*loop(REF, 10.0, "emulation"), frequency=0.2, amplitude=0.1)
    assert fws["weave_torque_gradient"][0] == pytest.approx(10.3, abs=0.05)
    assert fws["weave_torque_at_0g"][0] == pytest.approx(0.28, abs=0.005)
    assert emu["weave_torque_gradient"][0] == pytest.approx(5.85, abs=0.005)
    assert emu["weave_torque_at_0g"][0] == pytest.approx(2.70, abs=0.005)


def test_the_steer_by_wire_designs_share_the_angle_response() -> None:
    """G = a_y/θ is the machine's own: no hand-wheel state feedback changes it."""
    sens = [
        weave_metrics(*loop(REF, 10.0, n), frequency=0.2, amplitude=0.1)["weave_sensitivity"][0]
        for n in ("emulation", "feel-emulation", "lqr", "optimal-damping")
    ]
    assert_allclose(sens, sens[0], rtol=1e-10)
