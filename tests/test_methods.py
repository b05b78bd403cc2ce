"""The one design entry point: ``rwsteer.design.design`` and its registry.

Every method's gains are compared with the design function it wraps (the same numbers
must come out: 1e-12 relative, i.e. rounding of the identical computation), the closed
loops with an independent ``A − B_u K`` and python-control, and the option rules with
the messages a user sees.
"""

from __future__ import annotations

import argparse
import math
from typing import get_args

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from rwsteer.design import (
    DEFAULT_REGION,
    METHODS,
    REGISTRY,
    DesignResult,
    Method,
    PoleRegion,
    back_emf_damping,
    check_method,
    clean_gains,
    damping_schedule,
    design,
    emulation_gains,
    feel_lqr_design,
    feel_optimal_design,
    lqr_design,
)
from rwsteer.models import ParameterError, Parameters, linearize_sweep

from .strategies import physical_parameters

REF = Parameters.reference()
SPEEDS = np.array([1.0, 3.0, 10.0, 20.0, 35.0])


def _reference_gains(method: str, p: Parameters, v: np.ndarray, **kw: object) -> np.ndarray:
    """The gains of ``method`` computed by the design function itself (the oracle)."""
    d = back_emf_damping(p) if kw.get("damping") is None else float(kw["damping"])  # type: ignore[arg-type]
    if method == "emulation":
        return emulation_gains(p, v, d)
    if method == "optimal-damping":
        return damping_schedule(p, v, kw.get("region", DEFAULT_REGION)).K  # type: ignore[arg-type]
    if method == "feel-emulation":
        region = kw.get("region", DEFAULT_REGION)
        return damping_schedule(p, v, region, law="front-axle").K  # type: ignore[arg-type]
    if method == "feel-optimal":
        return feel_optimal_design(p, v, region=kw.get("region", DEFAULT_REGION)).K  # type: ignore[arg-type]
    if method == "lqr":
        return lqr_design(p, v)[0]
    return feel_lqr_design(p, v, damping=d)[0]


def test_methods_are_the_literal_and_the_registry() -> None:
    assert get_args(Method) == METHODS
    assert tuple(REGISTRY) == METHODS
    for name, spec in REGISTRY.items():
        assert spec.name == name and spec.description


@pytest.mark.parametrize("method", METHODS)
def test_gains_are_those_of_the_design_function(method: Method) -> None:
    res = design(method, REF, SPEEDS)
    assert res.K.shape == (SPEEDS.size, 4)
    # identical computation: only rounding differs
    assert_allclose(res.K, _reference_gains(method, REF, SPEEDS), rtol=1e-12, atol=0)


@pytest.mark.parametrize("method", METHODS)
def test_closed_loop_and_poles(method: Method) -> None:
    res = design(method, REF, SPEEDS)
    plant = linearize_sweep("sbw", SPEEDS, REF)
    Bu = plant.B[:, :, plant.inputs.index("u")]
    A_cl = plant.A - np.einsum("ni,nj->nij", Bu, res.K)
    assert_allclose(res.A_cl, A_cl, rtol=0, atol=1e-12 * np.abs(A_cl).max())
    for k, v in enumerate(SPEEDS):
        ev = np.sort_complex(np.linalg.eigvals(A_cl[k]))
        # eigenvalues of the same 4x4 matrix: rounding relative to the largest pole
        assert_allclose(np.sort_complex(res.poles[k]), ev, atol=1e-9 * np.abs(ev).max())
        assert bool(res.in_region[k]) == DEFAULT_REGION.contains(res.poles[k])
        sys = res.to_control(float(v))
        ev_c = np.sort_complex(np.asarray(sys.poles()))
        assert_allclose(ev_c, ev, atol=1e-9 * np.abs(ev).max())
    assert res.region == DEFAULT_REGION


def test_to_control_has_named_signals_and_the_voltage_output() -> None:
    res = design("lqr", REF, SPEEDS)
    sys = res.to_control(10.0)
    assert sys.input_labels == ["tau_D"]
    assert sys.output_labels == ["beta", "r", "phi_dot", "phi", "u"]
    assert_allclose(np.asarray(sys.C)[-1], -res.K[2], rtol=0, atol=0)
    with pytest.raises(ParameterError, match=r"speed = 11\.0 m/s is not on the design grid"):
        res.to_control(11.0)


def test_result_is_immutable() -> None:
    res = design("emulation", REF, SPEEDS)
    for name in ("speeds", "K", "damping", "A", "B", "A_cl", "poles", "in_region"):
        arr = getattr(res, name)
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0
    with pytest.raises(AttributeError):
        res.K = np.zeros((5, 4))  # type: ignore[misc]


def test_options_are_resolved_and_recorded() -> None:
    res = design("feel-lqr", REF, SPEEDS, damping=0.7, rho=2.0)
    assert res.options.damping == 0.7 and res.options.rho == 2.0
    assert res.options.back_emf_compensation is True
    assert res.damping is not None
    assert_allclose(res.damping, np.full(SPEEDS.size, 0.7), rtol=0, atol=0)
    assert_allclose(res.K, feel_lqr_design(REF, SPEEDS, damping=0.7, rho=2.0)[0], rtol=1e-12)
    lqr = design("lqr", REF, SPEEDS)
    assert lqr.options.damping is None and lqr.damping is None
    assert lqr.Q is not None and lqr.Q.shape == (SPEEDS.size, 4, 4)
    emu = design("emulation", REF, SPEEDS, back_emf_compensation=False)
    assert_allclose(
        emu.K, emulation_gains(REF, SPEEDS, back_emf_damping(REF), back_emf_compensation=False)
    )


@pytest.mark.parametrize(
    ("method", "kw", "users"),
    [
        ("lqr", {"damping": 3.0}, "emulation, feel-lqr"),
        ("optimal-damping", {"damping": 1.0}, "emulation, feel-lqr"),
        ("emulation", {"rho": 5.0}, "feel-lqr"),
        (
            "lqr",
            {"back_emf_compensation": False},
            "emulation, optimal-damping, feel-emulation, feel-lqr",
        ),
    ],
)
def test_an_option_the_method_does_not_use_is_refused(
    method: Method, kw: dict[str, object], users: str
) -> None:
    ((name, value),) = kw.items()
    with pytest.raises(ParameterError) as info:
        design(method, REF, SPEEDS, **kw)  # type: ignore[arg-type]
    msg = str(info.value)
    assert f"{name} = {value!r} does not apply to method {method!r}" in msg
    assert f"used by: {users}" in msg


_D = r"allowed: finite, in \[0, 10000\]"
_RHO = r"allowed: finite, in \[1e-09, 1e\+09\]"


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        # ranges by hand: damping 0..1e4 N m s/rad, rho 1e-9..1e9 1/V^2 (both ends in)
        ({"damping": -1.0}, r"damping = -1\.0 N m s/rad is not allowed; " + _D),
        ({"damping": 1e308}, r"damping = 1e\+308 N m s/rad is not allowed; " + _D),
        ({"damping": math.nan}, r"damping = nan is not finite; " + _D),
        ({"damping": True}, r"damping = True has type bool, not a real number"),
        ({"rho": 0.0}, r"rho = 0\.0 1/V\^2 is not allowed; " + _RHO),
        ({"rho": 1e-300}, r"rho = 1e-300 1/V\^2 is not allowed; " + _RHO),
        ({"back_emf_compensation": 1}, r"back_emf_compensation = 1 is not allowed"),
    ],
)
def test_bad_option_values_are_named(kw: dict[str, object], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        design("feel-lqr", REF, SPEEDS, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: design("LQR", REF, SPEEDS), r"method = 'LQR' is unknown; allowed: emulation"),  # type: ignore[arg-type]
        (lambda: design("lqr", REF, [0.0]), r"speed"),
        (lambda: design("lqr", {"m": 1}, SPEEDS), r"params must be a Parameters"),  # type: ignore[arg-type]
        (lambda: design("lqr", REF, SPEEDS, region="decay=1"), r"region = 'decay=1'"),  # type: ignore[arg-type]
        (lambda: design("lqr", REF, SPEEDS, convention="ISO"), r"convention 'ISO' is unknown"),  # type: ignore[arg-type]
    ],
)
def test_bad_arguments_are_named(call: object, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        call()  # type: ignore[operator]


def test_check_method_is_exact() -> None:
    assert check_method("lqr") == "lqr"
    for bad in ("lqr ", "Lqr", b"lqr", None, 1):
        with pytest.raises(ParameterError, match="is unknown"):
            check_method(bad)


def test_optimal_damping_carries_its_schedule() -> None:
    region = PoleRegion(decay=0.3, damping_ratio=0.25)
    res = design("optimal-damping", REF, SPEEDS, region=region)
    sched = damping_schedule(REF, SPEEDS, region)
    assert res.schedule is not None and res.region_feasible is not None
    assert res.damping is not None
    assert_allclose(res.damping, np.asarray(sched.damping), rtol=1e-12, atol=0)
    assert np.array_equal(res.region_feasible, sched.feasible)
    assert res.in_region[res.region_feasible].all()


def test_summary_rows() -> None:
    res = design("emulation", REF, SPEEDS)
    rows = res.summary()
    assert [r["speed"] for r in rows] == SPEEDS.tolist()
    for r, p in zip(rows, res.poles, strict=True):
        assert r["spectral_abscissa"] == pytest.approx(p.real.max(), rel=1e-15)
        assert 0 < r["min_damping_ratio"] <= 1 or r["spectral_abscissa"] >= 0


def test_clean_gains_zeroes_rounding_only() -> None:
    K = np.array([-33.9, 50.2, 0.72, -6.9e-18])
    assert clean_gains(K).tolist() == [-33.9, 50.2, 0.72, 0.0]
    small = np.array([1e-3, 1e-9])  # 1e-6 relative: a real gain, kept
    assert clean_gains(small).tolist() == small.tolist()


@settings(max_examples=15)
@given(p=physical_parameters(), v=st.floats(2.0, 40.0), method=st.sampled_from(METHODS))
def test_random_machines_match_the_design_functions(
    p: Parameters, v: float, method: Method
) -> None:
    speeds = np.array([v, v + 1.0])
    res = design(method, p, speeds)
    ref = _reference_gains(method, p, speeds)
    assert_allclose(res.K, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    assert isinstance(res, DesignResult) and len(res) == 2


@settings(max_examples=60)
@given(
    re=st.lists(st.floats(-20, 2), min_size=4, max_size=4),
    im=st.lists(st.floats(0, 20), min_size=4, max_size=4),
    decay=st.floats(0, 1),
    zeta=st.floats(0, 0.9),
)
def test_contains_each_is_contains_per_row(
    re: list[float], im: list[float], decay: float, zeta: float
) -> None:
    region = PoleRegion(decay=decay, damping_ratio=zeta)
    poles = np.array(re) + 1j * np.array(im)
    rows = np.stack([poles, poles[::-1], poles.real + 0j])
    expected = [region.contains(r) for r in rows]
    assert region.contains_each(rows).tolist() == expected


def test_cli_choices_come_from_the_registry() -> None:
    from rwsteer.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command in ("design", "export-c"):
        method = next(a for a in sub.choices[command]._actions if a.dest == "method")
        assert tuple(method.choices or ()) == METHODS
