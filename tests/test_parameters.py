"""Parameter validation, vehicle files and the built-in reference machine."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given

from rwsteer.models import (
    BUILTIN_VEHICLES,
    DEFAULT_VEHICLE,
    ParameterError,
    Parameters,
    Sensors,
    load_sensors,
    load_vehicle,
    parameter_specs,
    sensor_specs,
    validate_speed,
    validate_speeds,
    vehicle_sources,
)

from .strategies import physical_parameters

# Admissible ranges written out by hand from the physics (not read from the code): a
# ride-on tractor of 100 kg to a 200 t mining machine, EPS to industrial servo motors,
# each end a decade or more beyond what is built (docs/reference-vehicle.md gives the
# reasons). Every end is admissible except the magic-formula shape factor's upper one
# (C = 2 has no force peak); the viscous frictions may vanish and the curvature factor
# may be negative, every other parameter is strictly positive.
RANGES = {
    "m": (100.0, 2e5), "I_z": (1.0, 1e7), "a": (0.05, 10.0), "b": (0.05, 10.0),
    "C_F": (1e3, 1e8), "C_R": (1e3, 1e8), "t": (1e-6, 1.0), "mu": (0.01, 5.0),
    "C_mf": (0.1, 2.0), "E_mf": (-10.0, 1.0), "i_S": (1.0, 200.0), "i_ST": (1.0, 1e4),
    "J_S": (1e-3, 2.0), "d_S": (0.0, 1e6), "R": (1e-3, 100.0), "L": (1e-6, 1.0),
    "K_M": (1e-3, 10.0), "K_B": (1e-3, 10.0), "J_H": (1e-6, 0.1), "K_F": (0.0, 1.0),
    "i_H": (1.0, 100.0), "i_M": (1.0, 1e4), "U_max": (1.0, 1e3),
}  # fmt: skip
NON_NEGATIVE = ("d_S", "K_F")
POSITIVE = tuple(k for k in RANGES if k not in (*NON_NEGATIVE, "E_mf"))
ALLOWED_TEXT = {k: f"in [{lo:g}, {hi:g}]" for k, (lo, hi) in RANGES.items()}
ALLOWED_TEXT["C_mf"] = "in [0.1, 2)"
ALL_SYMBOLS = tuple(RANGES)


def _ref() -> Parameters:
    return Parameters.reference()


def message_of(exc: pytest.ExceptionInfo[ParameterError]) -> str:
    return str(exc.value)


def _assert_names(exc: pytest.ExceptionInfo[ParameterError], *parts: str) -> None:
    msg = str(exc.value)
    for part in parts:
        assert part in msg, (part, msg)


# ----------------------------------------------------------------- field validation
def test_symbols_cover_every_field() -> None:
    assert set(Parameters.symbols()) == set(ALL_SYMBOLS)
    assert len(Parameters.symbols()) == len(ALL_SYMBOLS)
    assert [s.symbol for s in parameter_specs()] == list(Parameters.symbols())
    for spec in parameter_specs():
        assert spec.allowed() == ALLOWED_TEXT[spec.symbol]
        assert spec.unit and spec.description


@pytest.mark.parametrize("symbol", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0, -1e-300, 5e-324, 1e-320])
def test_positive_fields_reject_zero_negative_and_subnormal(symbol: str, value: float) -> None:
    with pytest.raises(ParameterError) as exc:
        _ref().replace(**{symbol: value})
    _assert_names(exc, f"parameter {symbol} = {value!r}", "out of range", ALLOWED_TEXT[symbol])


@pytest.mark.parametrize("symbol", NON_NEGATIVE)
def test_frictions_may_vanish_but_not_be_negative(symbol: str) -> None:
    assert getattr(_ref().replace(**{symbol: 0.0}), symbol) == 0.0
    with pytest.raises(ParameterError) as exc:
        _ref().replace(**{symbol: -1e-6})
    _assert_names(exc, f"parameter {symbol} = -1e-06", f"allowed: {ALLOWED_TEXT[symbol]}")


@pytest.mark.parametrize("symbol", ALL_SYMBOLS)
def test_range_ends_are_admissible_and_the_next_float_beyond_is_not(symbol: str) -> None:
    lo, hi = RANGES[symbol]
    assert getattr(_ref().replace(**{symbol: lo}), symbol) == lo
    if symbol != "C_mf":  # C_mf = 2 is excluded (below)
        assert getattr(_ref().replace(**{symbol: hi}), symbol) == hi
    for beyond in (math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf), 1e308, -1e308):
        with pytest.raises(ParameterError) as exc:
            _ref().replace(**{symbol: beyond})
        _assert_names(exc, f"parameter {symbol} = {beyond!r}", "out of range", ALLOWED_TEXT[symbol])


def test_docstring_says_where_each_range_ends_and_why() -> None:
    doc = Parameters.__doc__ or ""
    for spec in parameter_specs():
        assert spec.limits, spec.symbol
        assert f"{spec.allowed()}: {spec.limits.split()[0]}" in " ".join(doc.split()), spec.symbol


def test_magic_formula_factor_bounds() -> None:
    p = _ref()
    assert p.replace(E_mf=1.0).E_mf == 1.0  # upper bound inclusive
    assert p.replace(E_mf=-5.0).E_mf == -5.0  # negative curvature is allowed
    with pytest.raises(ParameterError) as exc:
        p.replace(E_mf=1.0 + 1e-12)
    _assert_names(exc, "parameter E_mf = 1.000000000001", "in [-10, 1]")
    assert p.replace(C_mf=1.999).C_mf == 1.999
    with pytest.raises(ParameterError) as exc:
        p.replace(C_mf=2.0)  # upper bound exclusive: C = 2 has no force peak
    _assert_names(exc, "parameter C_mf = 2.0", "in [0.1, 2)")


@pytest.mark.parametrize("symbol", ALL_SYMBOLS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_every_field_rejects_non_finite(symbol: str, value: float) -> None:
    with pytest.raises(ParameterError) as exc:
        _ref().replace(**{symbol: value})
    _assert_names(exc, f"parameter {symbol} = {value!r}", "not finite", ALLOWED_TEXT[symbol])


@pytest.mark.parametrize("symbol", ALL_SYMBOLS)
@pytest.mark.parametrize("value", [True, False, "1.0", None, [1.0], 1j])
def test_every_field_rejects_non_numbers(symbol: str, value: object) -> None:
    with pytest.raises(ParameterError) as exc:
        _ref().replace(**{symbol: value})  # type: ignore[arg-type]
    _assert_names(
        exc, f"parameter {symbol} = {value!r}", f"has type {type(value).__name__}", "real number"
    )


def test_integers_are_accepted_as_floats() -> None:
    p = _ref().replace(m=20000)
    assert p.m == 20000.0
    assert type(p.m) is float


def test_numpy_floats_are_accepted() -> None:
    p = _ref().replace(C_R=np.float64(2e5))
    assert p.C_R == 2e5
    assert type(p.C_R) is float


def test_replace_rejects_unknown_keys() -> None:
    with pytest.raises(ParameterError) as exc:
        _ref().replace(nope=1.0, C_r=2.0)
    _assert_names(exc, "unknown parameter(s) C_r, nope", "allowed: m, I_z")


def test_replace_returns_new_validated_copy() -> None:
    p = _ref()
    q = p.replace(C_R=2e5)
    assert q.C_R == 2e5
    assert p.C_R == 250e3  # the original is unchanged
    assert dataclasses.replace(q, C_R=250e3) == p


# ----------------------------------------------------------------- mapping
def test_from_mapping_round_trip() -> None:
    p = _ref()
    assert Parameters.from_mapping(p.as_dict()) == p
    assert list(p.as_dict()) == list(Parameters.symbols())
    assert p.as_vector() == [p.as_dict()[k] for k in Parameters.symbols()]


@given(p=physical_parameters())
def test_from_mapping_round_trip_random(p: Parameters) -> None:
    assert Parameters.from_mapping(p.as_dict(), source="random") == p


def test_from_mapping_missing_keys() -> None:
    d: dict[str, object] = dict(_ref().as_dict())
    del d["C_R"], d["t"]
    with pytest.raises(ParameterError) as exc:
        Parameters.from_mapping(d, source="here")
    _assert_names(exc, "here: missing parameter(s) C_R, t")


def test_from_mapping_unknown_keys() -> None:
    d: dict[str, object] = {**_ref().as_dict(), "zeta": 1.0}
    with pytest.raises(ParameterError) as exc:
        Parameters.from_mapping(d, source="here")
    _assert_names(exc, "here: unknown parameter(s) zeta", "allowed:")


def test_from_mapping_bad_value_names_source() -> None:
    d: dict[str, object] = {**_ref().as_dict(), "m": -5.0}
    with pytest.raises(ParameterError) as exc:
        Parameters.from_mapping(d, source="file.toml")
    _assert_names(exc, "file.toml: parameter m = -5.0", f"allowed: {ALLOWED_TEXT['m']}")


# ----------------------------------------------------------------- dataclass contract
def test_reference_is_frozen_and_keyword_only() -> None:
    p = _ref()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.m = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        Parameters(*p.as_vector())  # type: ignore[call-arg]
    with pytest.raises(TypeError):
        Parameters(m=16000.0)  # type: ignore[call-arg]  # every field is required


def test_reference_values_and_derived_quantities() -> None:
    # The reference machine of the modelling notes (mass, geometry, tyres, column, motor).
    p = _ref()
    expected = {
        "m": 16000.0, "I_z": 60000.0, "a": 1.20, "b": 2.10, "C_F": 400e3, "C_R": 250e3,
        "t": 0.08, "i_S": 20.0, "J_S": 0.08, "d_S": 0.037, "J_H": 4.52e-4, "K_F": 2e-4,
        "K_M": 0.0345, "K_B": 0.0345, "R": 0.035, "L": 90.6e-6, "i_H": 8.0, "U_max": 12.0,
    }  # fmt: skip
    for key, value in expected.items():
        assert getattr(p, key) == value, key
    # Derived quantities by hand: l = 3.3 m; J = 4.52e-4 + 0.08/64 = 1.7020e-3 kg m²;
    # K = 2e-4 + 0.037/64 = 7.78125e-4 N m s/rad (exact decimal inputs, ~1 ulp rounding).
    assert p.l == pytest.approx(3.3, rel=1e-15)
    assert p.J_motor == pytest.approx(4.52e-4 + 1.25e-3, rel=1e-15)
    assert p.K_motor == pytest.approx(2e-4 + 5.78125e-4, rel=1e-15)
    assert p == load_vehicle(DEFAULT_VEHICLE) == load_vehicle("forage-harvester")
    assert DEFAULT_VEHICLE in BUILTIN_VEHICLES


def test_docstring_lists_every_parameter() -> None:
    doc = Parameters.__doc__ or ""
    for symbol in Parameters.symbols():
        assert re.search(rf"^\s+{re.escape(symbol)} : float$", doc, re.M), symbol


def test_vehicle_sources_are_known_symbols() -> None:
    src = vehicle_sources(DEFAULT_VEHICLE)
    assert src
    # the built-in file gives the basis of every parameter and every sensor field
    assert set(src) == set(Parameters.symbols()) | set(Sensors.symbols())
    assert all(isinstance(v, str) and v for v in src.values())


# ----------------------------------------------------------------- sensors
def test_reference_sensors_are_the_documented_defaults() -> None:
    """The built-in file's [sensors] table and the dataclass defaults are one set."""
    assert Sensors.reference() == Sensors()
    assert load_sensors(DEFAULT_VEHICLE) == Sensors()
    doc = Sensors.__doc__ or ""
    for spec in sensor_specs():
        assert re.search(rf"^\s+{re.escape(spec.symbol)} : float$", doc, re.M), spec.symbol


def test_sensor_table_is_optional_and_partial(tmp_path: Path) -> None:
    bare = _write(tmp_path, _toml(_good_table()), name="bare.toml")
    assert load_sensors(bare) == Sensors()  # no [sensors]: every default
    part = _write(
        tmp_path,
        _toml(_good_table()) + "\n[sensors]\nencoder_counts = 16384\n",
        name="part.toml",
    )
    got = load_sensors(part)
    assert got.encoder_counts == 16384.0
    assert got.replace(encoder_counts=Sensors().encoder_counts) == Sensors()
    assert load_vehicle(part) == load_vehicle(bare)  # the parameters are not touched


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("[sensors]\ngyro_nois = 1e-4\n", "[sensors] has unknown key(s) gyro_nois"),
        ("[sensors]\naccel_noise = -1.0\n", "sensor accel_noise = -1.0"),
        ("[sensors]\nencoder_counts = 0.5\n", "sensor encoder_counts = 0.5"),
        ('[sensors]\ntorque_walk = "x"\n', "sensor torque_walk = 'x' has type str"),
        ("[sensors]\naxle_force_noise = nan\n", "sensor axle_force_noise = nan"),
        ("sensors = 3\n", "[sensors] must be a table"),
    ],
)
def test_bad_sensor_tables_are_refused_by_every_loader(
    tmp_path: Path, table: str, message: str
) -> None:
    text = _toml(_good_table())
    text = table + text if table.startswith("sensors =") else text + "\n" + table
    path = _write(tmp_path, text)
    for loader in (load_vehicle, load_sensors):
        with pytest.raises(ParameterError) as exc:
            loader(path)
        _assert_names(exc, str(path), message)


def test_sensor_sources_may_name_sensor_fields(tmp_path: Path) -> None:
    header = '[sources]\nencoder_counts = "data sheet"\n'
    path = _write(tmp_path, _toml(_good_table(), header=header))
    assert vehicle_sources(path) == {"encoder_counts": "data sheet"}


def test_sensor_replace_and_resolution() -> None:
    s = Sensors().replace(encoder_counts=1000.0)
    p = Parameters.reference().replace(i_H=4.0)
    assert s.angle_resolution(p) == pytest.approx(2 * math.pi / 4000.0, rel=1e-15)
    with pytest.raises(ParameterError, match="unknown sensor field"):
        Sensors().replace(gyro=1.0)


# ----------------------------------------------------------------- TOML files
def _toml(parameters: dict[str, str], header: str = 'name = "test"\n') -> str:
    body = "\n".join(f"{k} = {v}" for k, v in parameters.items())
    return f"{header}\n[parameters]\n{body}\n"


def _good_table() -> dict[str, str]:
    return {k: repr(v) for k, v in _ref().as_dict().items()}


def _write(tmp_path: Path, text: str, name: str = "vehicle.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_toml_file_loads(tmp_path: Path) -> None:
    table = _good_table()
    table["m"] = "20000"  # TOML integer is accepted
    table["C_R"] = "2.0e5"
    path = _write(
        tmp_path, _toml(table, header='name = "x"\ndescription = "y"\n[sources]\nm = "z"\n')
    )
    p = load_vehicle(path)
    assert p.m == 20000.0
    assert p.C_R == 2e5
    assert load_vehicle(str(path)) == p
    assert vehicle_sources(path) == {"m": "z"}


def test_toml_invalid_syntax(tmp_path: Path) -> None:
    path = _write(tmp_path, "[parameters]\nm = = 3\n")
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    _assert_names(exc, str(path), "invalid TOML")


def test_toml_unknown_top_level_key(tmp_path: Path) -> None:
    path = _write(tmp_path, _toml(_good_table(), header='colour = "green"\n'))
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    _assert_names(exc, str(path), "unknown top-level key(s) colour", "allowed: description")


def test_toml_unknown_parameter_key(tmp_path: Path) -> None:
    path = _write(tmp_path, _toml({**_good_table(), "C_Z": "1.0"}))
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    _assert_names(exc, str(path), "unknown parameter(s) C_Z")


def test_toml_missing_parameter_key(tmp_path: Path) -> None:
    table = _good_table()
    del table["I_z"]
    path = _write(tmp_path, _toml(table))
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    _assert_names(exc, str(path), "missing parameter(s) I_z")


@pytest.mark.parametrize(
    ("literal", "type_name"),
    [('"250000.0"', "str"), ("true", "bool"), ("[250000.0]", "list"), ("{ x = 1 }", "dict")],
)
def test_toml_wrong_type(tmp_path: Path, literal: str, type_name: str) -> None:
    path = _write(tmp_path, _toml({**_good_table(), "C_R": literal}))
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    _assert_names(exc, str(path), "parameter C_R", f"has type {type_name}", ALLOWED_TEXT["C_R"])


@pytest.mark.parametrize(("literal", "shown"), [("nan", "nan"), ("inf", "inf"), ("-inf", "-inf")])
def test_toml_non_finite(tmp_path: Path, literal: str, shown: str) -> None:
    path = _write(tmp_path, _toml({**_good_table(), "t": literal}))
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    _assert_names(exc, str(path), f"parameter t = {shown}", "not finite")


@pytest.mark.parametrize(
    ("key", "literal", "shown"),
    [("L", "0.0", "0.0"), ("L", "1e-300", "1e-300"), ("J_S", "1e-320", "1e-320"),
     ("C_F", "1e308", "1e+308"), ("m", "-16000", "-16000.0"), ("i_H", "0", "0.0")],
)  # fmt: skip
def test_toml_out_of_range(tmp_path: Path, key: str, literal: str, shown: str) -> None:
    # the same range error as the constructor's, prefixed with the file (one line)
    path = _write(tmp_path, _toml({**_good_table(), key: literal}))
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    msg = message_of(exc)
    assert msg.startswith(f"{path}: parameter {key} = {shown} ")
    assert f"out of range; allowed: {ALLOWED_TEXT[key]}" in msg
    assert "\n" not in msg
    with pytest.raises(ParameterError) as direct:
        _ref().replace(**{key: float(literal)})
    assert msg == f"{path}: {direct.value}"


def test_toml_missing_parameters_table(tmp_path: Path) -> None:
    path = _write(tmp_path, 'name = "no parameters"\n')
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    _assert_names(exc, str(path), "missing [parameters] table")
    path = _write(tmp_path, "parameters = 3\n", name="scalar.toml")
    with pytest.raises(ParameterError, match=r"missing \[parameters\] table"):
        load_vehicle(path)


@pytest.mark.parametrize(
    ("header", "message"),
    [
        ("name = 3\n", "'name' must be a string"),
        ("description = [1]\n", "'description' must be a string"),
        ('sources = "x"\n', "[sources] must be a table"),
        # a misspelt symbol in [sources] is an error, not silently ignored (issue 10)
        ('[sources]\nC_f = "tyre data"\n', "[sources] has unknown key(s) C_f"),
        ("[sources]\nm = 3\n", "[sources] m must be a string"),
    ],
)
def test_toml_bad_metadata(tmp_path: Path, header: str, message: str) -> None:
    path = _write(tmp_path, _toml(_good_table(), header=header))
    with pytest.raises(ParameterError) as exc:
        load_vehicle(path)
    _assert_names(exc, message)


def test_nonexistent_file(tmp_path: Path) -> None:
    path = tmp_path / "missing.toml"
    for arg in (path, str(path)):
        with pytest.raises(ParameterError) as exc:
            load_vehicle(arg)
        _assert_names(exc, "vehicle file", str(path), "No such file")


def test_directory_is_not_a_vehicle_file(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="vehicle file"):
        load_vehicle(tmp_path)


@pytest.mark.parametrize("name", ["tractor", "Forage-Harvester", ""])
def test_unknown_builtin_name(name: str) -> None:
    with pytest.raises(ParameterError) as exc:
        load_vehicle(name)
    _assert_names(exc, f"vehicle {name!r}", "neither a built-in name", "forage-harvester")


# ----------------------------------------------------------------- speeds
# The speed range by hand: 1 cm/s (creeping) to 100 m/s (360 km/h), both ends admissible.
SPEED_TEXT = "in [0.01, 100]"


@pytest.mark.parametrize("v", [1, 0.1, np.float64(3.5), np.int64(7), 0.01, 100.0])
def test_validate_speed_accepts(v: object) -> None:
    x = validate_speed(v)
    assert type(x) is float
    assert x == float(v)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "v",
    [0, 0.0, -1.0, 1e-200, 5e-324, math.nextafter(0.01, 0.0), math.nextafter(100.0, 200.0),
     1e308, math.nan, math.inf, True, "3", None],
)  # fmt: skip
def test_validate_speed_rejects(v: object) -> None:
    with pytest.raises(ParameterError) as exc:
        validate_speed(v, name="v_test")
    _assert_names(exc, "v_test = ", SPEED_TEXT, "m/s")


def test_validate_speeds() -> None:
    np.testing.assert_array_equal(validate_speeds(5.0), [5.0])
    np.testing.assert_array_equal(validate_speeds([[1.0, 2.0]]), [1.0, 2.0])
    with pytest.raises(ParameterError, match=r"speed\[2\] = -1.0"):
        validate_speeds([1.0, 2.0, -1.0])
    with pytest.raises(ParameterError, match="empty"):
        validate_speeds([])
    with pytest.raises(ParameterError, match="not real numbers"):
        validate_speeds(["fast"])
