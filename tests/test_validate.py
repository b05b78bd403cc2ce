"""The shared argument checks of ``rwsteer._validate``.

Every refusal is a :class:`rwsteer.errors.ParameterError` whose message names the
argument, shows the offending value, says what is allowed and gives the unit where
there is one; accepted values come back unchanged (as ``float`` or ``int``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rwsteer import _validate
from rwsteer.errors import ParameterError
from rwsteer.models import Parameters


def message(exc: pytest.ExceptionInfo[ParameterError]) -> str:
    return str(exc.value)


# ---------------------------------------------------------------------- real
@pytest.mark.parametrize("bad", [True, False, np.bool_(True), "1.0", None, [1.0], 1j])
def test_real_refuses_non_numbers_naming_name_value_type_unit(bad: object) -> None:
    with pytest.raises(ParameterError) as exc:
        _validate.real("C_F_hat", bad, unit="N/rad", allowed="finite, > 0")
    msg = message(exc)
    assert msg.startswith(f"C_F_hat = {bad!r} has type {type(bad).__name__}")
    assert "not a real number" in msg
    assert msg.endswith("allowed: finite, > 0 [N/rad]")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float64("nan")])
def test_real_refuses_non_finite_unless_told(bad: float) -> None:
    with pytest.raises(ParameterError) as exc:
        _validate.real("beta", bad, unit="rad", allowed="|angle| < pi/2")
    assert message(exc) == f"beta = {float(bad)!r} is not finite; allowed: |angle| < pi/2 [rad]"
    x = _validate.real("beta", bad, finite=False)
    assert math.isnan(x) if math.isnan(bad) else x == bad


@pytest.mark.parametrize("good", [3, -2.5, np.float32(0.5), np.int64(7), np.float64(1e300)])
def test_real_accepts_python_and_numpy_numbers(good: object) -> None:
    x = _validate.real("x", good)
    assert type(x) is float
    assert x == float(good)  # type: ignore[arg-type]


def test_real_default_allowed_text() -> None:
    with pytest.raises(ParameterError, match=r"allowed: a finite real number$"):
        _validate.real("x", "a")
    with pytest.raises(ParameterError, match=r"allowed: a real number \[m\]$"):
        _validate.real("x", "a", unit="m", finite=False)


# ------------------------------------------------------------------- ranges
@given(x=st.floats(min_value=5e-324, allow_infinity=False))
def test_positive_accepts_every_positive_finite_float(x: float) -> None:
    assert _validate.positive("rho", x, "1/V^2") == x


@pytest.mark.parametrize("bad", [0.0, -1.0, -1e-300])
def test_positive_names_value_unit_and_rule(bad: float) -> None:
    with pytest.raises(ParameterError) as exc:
        _validate.positive("rho", bad, "1/V^2")
    assert message(exc) == f"rho = {bad!r} 1/V^2 is not allowed; allowed: finite, > 0"


def test_nonnegative_accepts_zero_and_appends_the_meaning() -> None:
    assert _validate.nonnegative("damping", 0.0, "N m s/rad") == 0.0
    with pytest.raises(ParameterError) as exc:
        _validate.nonnegative("damping", -2.0, "N m s/rad", meaning="synthetic friction")
    assert message(exc) == (
        "damping = -2.0 N m s/rad is not allowed; allowed: finite, >= 0 (synthetic friction)"
    )


@pytest.mark.parametrize(
    ("kwargs", "rule"),
    [
        ({"low": 0.0, "high": 1.0}, "in (0, 1)"),
        ({"low": 0.0, "high": 1.0, "low_inclusive": True}, "in [0, 1)"),
        ({"low": -1.0, "high": 1.0, "high_inclusive": True}, "in (-1, 1]"),
        ({"high": 2.0}, "< 2"),
        ({"high": 2.0, "high_inclusive": True}, "<= 2"),
    ],
)
def test_bounded_states_the_interval(kwargs: dict[str, float], rule: str) -> None:
    with pytest.raises(ParameterError) as exc:
        _validate.bounded("rtol", 5.0, **kwargs)  # type: ignore[arg-type]
    assert message(exc) == f"rtol = 5.0 is not allowed; allowed: finite, {rule}"
    with pytest.raises(ParameterError, match=re.escape(f"allowed: finite, {rule}")):
        _validate.bounded("rtol", "5", **kwargs)  # type: ignore[arg-type]


def test_bounded_ends() -> None:
    assert _validate.bounded("z", 0.0, low=0.0, high=1.0, low_inclusive=True) == 0.0
    assert _validate.bounded("z", 1.0, low=0.0, high=1.0, high_inclusive=True) == 1.0
    for x in (0.0, 1.0):
        with pytest.raises(ParameterError, match="z = "):
            _validate.bounded("z", x, low=0.0, high=1.0)


def test_nonnegative_entries_shows_the_first_bad_entry() -> None:
    ok = np.array([0.0, 1.0, 2.5])
    assert _validate.nonnegative_entries("damping", ok, "N m s/rad") is ok
    for bad, shown in ((-2.0, "-2.0"), (math.nan, "nan"), (math.inf, "inf")):
        arr = np.array([0.0, bad, -7.0])
        with pytest.raises(ParameterError) as exc:
            _validate.nonnegative_entries("damping", arr, "N m s/rad")
        assert message(exc).startswith(f"damping = {shown}")
        assert "allowed: finite, >= 0" in message(exc)


# ------------------------------------------------------------ integers, flags
def test_integer() -> None:
    assert _validate.integer("newton_steps", np.int32(3), minimum=0, maximum=5) == 3
    with pytest.raises(ParameterError) as exc:
        _validate.integer("newton_steps", 7, minimum=0, maximum=5)
    assert message(exc) == "newton_steps = 7 is not allowed; allowed: 0 .. 5"
    for bad in (True, 1.0, "1", None):
        with pytest.raises(ParameterError) as exc:
            _validate.integer("n_grid", bad, minimum=2)
        assert message(exc) == f"n_grid = {bad!r} is not an integer; allowed: an integer >= 2"
    with pytest.raises(ParameterError, match=r"allowed: an integer <= 3$"):
        _validate.integer("k", 4, maximum=3)


def test_flag() -> None:
    assert _validate.flag("full", True) is True
    assert _validate.flag("full", np.bool_(False)) is False
    for bad in (0, 1, "yes", None):
        with pytest.raises(ParameterError) as exc:
            _validate.flag("full", bad)
        assert message(exc) == f"full = {bad!r}; allowed: True or False"


# --------------------------------------------------------------------- arrays
def test_finite_array_names_the_first_non_finite_index() -> None:
    A = [[1.0, 2.0], [math.inf, math.nan]]
    with pytest.raises(ParameterError) as exc:
        _validate.finite_array("A", A)
    assert message(exc) == "A[1, 0] = inf is not finite; allowed: finite real entries"
    with pytest.raises(ParameterError, match=r"^R = nan is not finite"):
        _validate.finite_array("R", math.nan)


def test_finite_array_refuses_non_numbers_and_checks_shape() -> None:
    with pytest.raises(ParameterError, match="B = 'x' is not an array of real numbers"):
        _validate.finite_array("B", "x")
    out = _validate.finite_array("x0", [1, 2, 3, 4], shape=(4,))
    assert out.dtype == np.float64 and out.shape == (4,)
    assert _validate.finite_array("K", np.zeros((3, 4)), shape=(None, 4)).shape == (3, 4)
    with pytest.raises(ParameterError) as exc:
        _validate.finite_array("K", np.zeros((3, 5)), shape=(None, 4))
    assert message(exc) == "K has shape (3, 5); allowed: (any, 4)"
    with pytest.raises(ParameterError, match=r"x0 has shape \(3,\); allowed: \(4,\)"):
        _validate.finite_array("x0", [1.0, 2.0, 3.0], shape=(4,))


def test_finite_array_copies() -> None:
    src = np.ones(3)
    out = _validate.finite_array("v", src)
    out[0] = 5.0
    assert src[0] == 1.0


# ------------------------------------------------------------------ instances
@dataclass(frozen=True, kw_only=True)
class _Outside:
    x: float = 0.0


def test_instance_names_the_type_and_what_is_expected() -> None:
    P = Parameters.reference()
    assert _validate.instance("params", P, Parameters) is P
    with pytest.raises(ParameterError) as exc:
        _validate.instance("params", {"m": 1.0}, Parameters)
    assert message(exc) == (
        "params = {'m': 1.0} has type dict; expected a rwsteer Parameters instance"
    )
    with pytest.raises(ParameterError, match=r"expected a _Outside instance$"):
        _validate.instance("o", 3, _Outside)
    with pytest.raises(ParameterError, match=r"expected a vehicle$"):
        _validate.instance("o", 3, _Outside, what="a vehicle")


# ------------------------------------------------------------- in the modules
def test_module_checks_use_the_shared_messages() -> None:
    """A few call sites: the shared wording reaches the public functions."""
    from rwsteer.design import PoleRegion, bryson_weights, emulation_gains, lqr_batch
    from rwsteer.models import understeer_gradient

    with pytest.raises(ParameterError, match=r"^u_max = -1.0 V is not allowed"):
        bryson_weights(("beta",), u_max=-1.0)
    with pytest.raises(ParameterError, match=r"^C_F_hat = '1' has type str"):
        emulation_gains(Parameters.reference(), [5.0], 0.0, C_F_hat="1")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"^region damping_ratio = 1.0 is not allowed"):
        PoleRegion(damping_ratio=1.0)
    with pytest.raises(ParameterError, match=r"^rtol = 0.0 is not allowed; allowed: finite"):
        lqr_batch(np.eye(2), np.ones((2, 1)), np.eye(2), 1.0, rtol=0.0)
    with pytest.raises(ParameterError, match=r"^p = None has type NoneType; expected a rwsteer"):
        understeer_gradient(None)  # type: ignore[arg-type]
