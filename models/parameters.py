"""Physical parameters of a rear-wheel-steered machine with a haptic hand wheel.

One flat, frozen, keyword-only dataclass holds every parameter, keyed by the
symbols of Kis & Jánosi (2011) so that command-line overrides (``--set C_R=2e5``),
vehicle files and JSON output all use the same names. Every value is in SI units
and is validated on construction.
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from .. import _validate
from .._validate import INPUT_RANGES, Range
from ..errors import ParameterError

__all__ = [
    "BUILTIN_VEHICLES",
    "DEFAULT_VEHICLE",
    "GRAVITY",
    "INPUT_RANGES",
    "ParameterError",
    "ParameterSpec",
    "Parameters",
    "Range",
    "Sensors",
    "load_sensors",
    "load_vehicle",
    "parameter_specs",
    "sensor_specs",
    "validate_speed",
    "validate_speeds",
    "vehicle_sources",
]

GRAVITY: Final = 9.80665
"""Standard gravity [m/s²], used for axle loads and for expressing accelerations in g."""

_SPEED: Final = _validate.INPUT_RANGES["speed"]

DEFAULT_VEHICLE: Final = "forage-harvester"
"""Name of the built-in reference machine used wherever no vehicle is given."""


@dataclass(frozen=True, slots=True)
class ParameterSpec:
    """Description of one parameter: symbol, unit, meaning and admissible range.

    ``limits`` says why the range ends where it does (physically and numerically).
    """

    symbol: str
    unit: str
    description: str
    lower: float
    lower_inclusive: bool
    upper: float = math.inf
    upper_inclusive: bool = False
    limits: str = ""
    kind: str = "parameter"

    def allowed(self) -> str:
        """Human-readable admissible range, e.g. ``'> 0'`` or ``'in (0, 2)'``."""
        if math.isinf(self.upper):
            return (">= " if self.lower_inclusive else "> ") + f"{self.lower:g}"
        left = "[" if self.lower_inclusive else "("
        right = "]" if self.upper_inclusive else ")"
        return f"in {left}{self.lower:g}, {self.upper:g}{right}"

    def check(self, value: object, *, name: str | None = None) -> float:
        """Return ``value`` as a float or raise :class:`ParameterError` naming the parameter.

        ``name`` replaces ``"<kind> <symbol>"`` (``"parameter C_F"``) in the message, for an
        argument that takes the same range (e.g. ``C_F_hat``, the estimate of ``C_F``).
        """
        label = f"{self.kind} {self.symbol}" if name is None else name
        x = _validate.real(
            label,
            value,
            unit=self.unit,
            allowed=f"a finite number {self.allowed()}",
        )
        low_ok = x >= self.lower if self.lower_inclusive else x > self.lower
        high_ok = x <= self.upper if self.upper_inclusive else x < self.upper
        if not (low_ok and high_ok):
            raise ParameterError(
                f"{label} = {x!r} [{self.unit}] is out of range; "
                f"allowed: {self.allowed()} ({self.description})"
            )
        return x


def _p(
    unit: str,
    description: str,
    *,
    lower: float,
    upper: float,
    limits: str,
    lower_inclusive: bool = True,
    upper_inclusive: bool = True,
) -> dict[str, Any]:
    """Field metadata: unit, meaning, admissible range and why it ends there.

    Fields are declared as ``field(metadata=_p(...))`` so that type checkers see them
    as required (no default). Every range is closed and finite unless stated: the
    numerics need the ends as much as the physics does.
    """
    return {
        "unit": unit,
        "description": description,
        "lower": lower,
        "lower_inclusive": lower_inclusive,
        "upper": upper,
        "upper_inclusive": upper_inclusive,
        "limits": limits,
    }


@dataclass(frozen=True, kw_only=True, slots=True)
class Parameters:
    """Parameters of the machine, the mechanical column and the haptic unit (SI units).

    All fields are keyword-only and required; use :meth:`reference` for the built-in
    forage harvester and :meth:`replace` to change a few values. Construction raises
    :class:`ParameterError` (a :class:`ValueError`) naming the offending parameter, its
    value and the admissible range.

    The admissible ranges are generous physical envelopes, from ride-on tractors of
    100 kg to the largest self-propelled harvesters and mining machines, with
    electric-power-steering to industrial servo motors. They are also where the
    numerics end: at every corner of the ranges the linear models, the gains and the
    poles are finite (``tests/test_edges.py`` checks random corners); beyond them the
    numbers overflow (``C_F = 1e308``), come from subnormals (``J_S = 1e-320``) or
    swamp the slow dynamics (``L = 1e-300`` puts the electrical pole at ``-1e298`` 1/s
    and the motor's mechanical pole vanishes in its rounding). The reason for each
    range is given with the attribute. One combination is checked as well: the motor's
    back-EMF damping at the hand wheel, ``K_M K_B i_H² / R``, may not exceed the
    admissible synthetic damping (1e4 N m s/rad, see
    :data:`rwsteer.models.INPUT_RANGES`), since it is the emulation designs' default.
    """

    # --- chassis (single-track model) ---
    m: float = field(
        metadata=_p(
            "kg",
            "vehicle mass",
            lower=100.0,
            upper=2e5,
            limits="a 100 kg ride-on tractor to a 200 t mining machine (the largest "
            "harvesters weigh about 40 t)",
        )
    )
    I_z: float = field(
        metadata=_p(
            "kg m^2",
            "yaw moment of inertia about the centre of gravity",
            lower=1.0,
            upper=1e7,
            limits="about 10 kg m^2 for a ride-on tractor to 5e6 kg m^2 for a 200 t "
            "machine of 10 m wheelbase, with margin both ways",
        )
    )
    a: float = field(
        metadata=_p(
            "m",
            "distance from the centre of gravity to the front axle",
            lower=0.05,
            upper=10.0,
            limits="wheelbases from 0.5 m to the longest harvesters (about 5 m), with the "
            "centre of gravity anywhere between the axles",
        )
    )
    b: float = field(
        metadata=_p(
            "m",
            "distance from the centre of gravity to the rear axle",
            lower=0.05,
            upper=10.0,
            limits="as for a",
        )
    )
    C_F: float = field(
        metadata=_p(
            "N/rad",
            "front axle cornering stiffness (both tyres)",
            lower=1e3,
            upper=1e8,
            limits="2 to 30 per rad of axle loads from 0.5 kN to 1 MN, and stiffer, for "
            "limit studies of a tyre that barely slips",
        )
    )
    C_R: float = field(
        metadata=_p(
            "N/rad",
            "rear axle cornering stiffness (both tyres)",
            lower=1e3,
            upper=1e8,
            limits="as for C_F",
        )
    )
    t: float = field(
        metadata=_p(
            "m",
            "pneumatic trail of the steered axle",
            lower=1e-6,
            upper=1.0,
            limits="contact length / 6 is 1-10 cm; down to 1e-6 m for the vanishing-trail "
            "study of fig. 2/c (the aligning torque then vanishes: harmless)",
        )
    )
    # --- saturating tyre for the nonlinear single-track model (magic formula) ---
    mu: float = field(
        metadata=_p(
            "1",
            "peak tyre-road friction coefficient of the magic-formula tyre",
            lower=0.01,
            upper=5.0,
            limits="ice (0.05) to dry rock (1.5), and up to 5 for a tyre that does not "
            "saturate; the nonlinear tyre only",
        )
    )
    C_mf: float = field(
        metadata=_p(
            "1",
            "magic-formula shape factor C (1 < C < 2 gives a force peak)",
            lower=0.1,
            upper=2.0,
            upper_inclusive=False,
            limits="below 0.1 the force limit D sin(C pi/2) vanishes; C = 2 has no force peak",
        )
    )
    E_mf: float = field(
        metadata=_p(
            "1",
            "magic-formula curvature factor E",
            lower=-10.0,
            upper=1.0,
            limits="fitted tyres have -2 < E < 1; E > 1 folds the force curve back",
        )
    )
    # --- steering column ---
    i_S: float = field(
        metadata=_p(
            "1",
            "steering angle ratio: hand-wheel angle / road-wheel angle",
            lower=1.0,
            upper=200.0,
            limits="direct steering to hydrostatic units of many turns lock to lock "
            "(cars 12-20, machines 15-50)",
        )
    )
    i_ST: float = field(
        metadata=_p(
            "1",
            "steering torque ratio: kingpin aligning moment / torque felt at the hand wheel",
            lower=1.0,
            upper=1e4,
            limits="the reference needs 700; 1e4 leaves a felt torque of 0.01 % of the "
            "kingpin moment",
        )
    )
    J_S: float = field(
        metadata=_p(
            "kg m^2",
            "hand wheel and column inertia about the hand-wheel axis",
            lower=1e-3,
            upper=2.0,
            limits="a small wheel to a heavy wheel with column (EPS models 0.04); a "
            "subnormal inertia such as 1e-320 is a typo, not a hand wheel",
        )
    )
    d_S: float = field(
        metadata=_p(
            "N m s/rad",
            "hand wheel and column viscous friction",
            lower=0.0,
            upper=1e6,
            limits="EPS columns have 0.02-0.1; up to 1e6, the clamped hand wheel of the "
            "fig. 2 study (column pole -d_S / J_S at most -1e9 1/s)",
        )
    )
    # --- haptic BLDC unit ---
    R: float = field(
        metadata=_p(
            "ohm",
            "motor winding resistance",
            lower=1e-3,
            upper=100.0,
            limits="large low-voltage BLDC motors (a few mohm) to small servo motors",
        )
    )
    L: float = field(
        metadata=_p(
            "H",
            "motor winding inductance",
            lower=1e-6,
            upper=1.0,
            limits="large low-voltage motors (a few uH) to small servo motors (mH); at "
            "L = 1e-6 H and R = 100 ohm (pole -R/L = -1e8 1/s) sbw-full still keeps the "
            "slow poles of sbw to 1e-10 relative, while L = 1e-300 H loses the motor pole",
        )
    )
    K_M: float = field(
        metadata=_p(
            "N m/A",
            "motor torque constant",
            lower=1e-3,
            upper=10.0,
            limits="small servo motors to large torque motors; with K_B, i_H and R the "
            "back-EMF damping K_M K_B i_H^2 / R at the hand wheel may not exceed 1e4 N m s/rad",
        )
    )
    K_B: float = field(
        metadata=_p(
            "V s/rad",
            "motor back-EMF constant",
            lower=1e-3,
            upper=10.0,
            limits="as for K_M (equal to it in SI units for an ideal motor)",
        )
    )
    J_H: float = field(
        metadata=_p(
            "kg m^2",
            "rotor inertia of the haptic motor (motor shaft)",
            lower=1e-6,
            upper=0.1,
            limits="small servo rotors to large torque motors (EPS 4.5e-4)",
        )
    )
    K_F: float = field(
        metadata=_p(
            "N m s/rad",
            "viscous friction of the haptic unit at the motor shaft",
            lower=0.0,
            upper=1.0,
            limits="bearing and belt losses are 1e-4 to 1e-2",
        )
    )
    i_H: float = field(
        metadata=_p(
            "1",
            "belt ratio of the haptic unit: motor angle / hand-wheel angle",
            lower=1.0,
            upper=100.0,
            limits="direct drive to a 100:1 gearbox",
        )
    )
    i_M: float = field(
        metadata=_p(
            "1",
            "force-feedback ratio: virtual kingpin moment / torque felt at the hand wheel",
            lower=1.0,
            upper=1e4,
            limits="as for i_ST",
        )
    )
    U_max: float = field(
        metadata=_p(
            "V",
            "supply voltage, the admissible motor voltage magnitude",
            lower=1.0,
            upper=1e3,
            limits="12-48 V vehicle supplies to 800 V traction systems",
        )
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _spec_of(f).check(getattr(self, f.name)))
        # The one combination that leaves the numerics' range although every factor is
        # in its own: the motor's back-EMF damping at the hand wheel, the default
        # synthetic damping of the emulation designs.
        d = self.K_M * self.K_B * self.i_H**2 / self.R
        limit = INPUT_RANGES["damping"].high
        if d > limit:
            raise ParameterError(
                f"parameters K_M = {self.K_M!r} N m/A, K_B = {self.K_B!r} V s/rad, "
                f"i_H = {self.i_H!r}, R = {self.R!r} ohm give a back-EMF damping "
                f"K_M K_B i_H^2 / R = {d:.6g} N m s/rad at the hand wheel; allowed: <= "
                f"{limit:g} N m s/rad, the admissible synthetic damping (no haptic unit "
                "brakes the hand wheel that hard)"
            )

    # ------------------------------------------------------------------ helpers
    @property
    def l(self) -> float:  # noqa: E743 - the wheelbase is called l in every textbook
        """Wheelbase ``a + b`` [m]."""
        return self.a + self.b

    @property
    def understeer_gradient(self) -> float:
        """Understeer gradient ``K_us = m (b C_R − a C_F) / (l C_F C_R)`` [s²/m].

        Positive for an understeering machine.
        """
        return self.m * (self.b * self.C_R - self.a * self.C_F) / (self.l * self.C_F * self.C_R)

    @property
    def J_motor(self) -> float:
        """Inertia at the motor shaft with the hand wheel riding on it [kg m²]."""
        return self.J_H + self.J_S / self.i_H**2

    @property
    def K_motor(self) -> float:
        """Viscous friction at the motor shaft with the hand wheel riding on it [N m s/rad]."""
        return self.K_F + self.d_S / self.i_H**2

    @classmethod
    def symbols(cls) -> tuple[str, ...]:
        """All parameter symbols in the canonical order (the order of the fields)."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def as_dict(self) -> dict[str, float]:
        """Parameters as an ordered ``{symbol: value}`` dictionary in SI units."""
        return {name: float(getattr(self, name)) for name in self.symbols()}

    def as_vector(self) -> list[float]:
        """Parameter values in :meth:`symbols` order (the CasADi parameter vector)."""
        return [float(getattr(self, name)) for name in self.symbols()]

    def replace(self, **changes: float) -> Parameters:
        """Return a copy with some parameters changed (validated like the constructor).

        Raises
        ------
        ParameterError
            If a key is not a parameter symbol or a value is not admissible.
        """
        unknown = sorted(set(changes) - set(self.symbols()))
        if unknown:
            raise ParameterError(
                f"unknown parameter(s) {', '.join(unknown)}; allowed: {', '.join(self.symbols())}"
            )
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, values: Mapping[str, object], *, source: str = "mapping") -> Parameters:
        """Build parameters from a mapping, rejecting unknown and missing keys.

        Parameters
        ----------
        values
            ``{symbol: value}`` with every symbol of :meth:`symbols`.
        source
            Where the mapping came from, quoted in error messages.
        """
        names = set(cls.symbols())
        unknown = sorted(set(values) - names)
        if unknown:
            raise ParameterError(
                f"{source}: unknown parameter(s) {', '.join(unknown)}; "
                f"allowed: {', '.join(cls.symbols())}"
            )
        missing = [n for n in cls.symbols() if n not in values]
        if missing:
            raise ParameterError(f"{source}: missing parameter(s) {', '.join(missing)}")
        try:
            return cls(**{k: values[k] for k in cls.symbols()})  # type: ignore[arg-type]
        except ParameterError as exc:
            raise ParameterError(f"{source}: {exc}") from None

    @classmethod
    def reference(cls) -> Parameters:
        """The built-in reference forage harvester (see ``docs/reference-vehicle.md``)."""
        return load_vehicle(DEFAULT_VEHICLE)


def _spec_of(f: dataclasses.Field[Any], *, prefix: str = "parameter") -> ParameterSpec:
    md = f.metadata
    return ParameterSpec(
        symbol=f.name,
        kind=prefix,
        unit=md["unit"],
        description=md["description"],
        lower=md["lower"],
        lower_inclusive=md["lower_inclusive"],
        upper=md["upper"],
        upper_inclusive=md["upper_inclusive"],
        limits=md["limits"],
    )


def parameter_specs() -> tuple[ParameterSpec, ...]:
    """Unit, meaning and admissible range of every parameter, in canonical order."""
    return tuple(_spec_of(f) for f in dataclasses.fields(Parameters))


def _build_doc() -> str:
    lines = [Parameters.__doc__ or "", "", "    Attributes", "    ----------"]
    for s in parameter_specs():
        lines.append(f"    {s.symbol} : float")
        text = f"{s.description} [{s.unit}], {s.allowed()}: {s.limits}."
        lines += textwrap.wrap(text, width=88, initial_indent=" " * 8, subsequent_indent=" " * 8)
    return "\n".join(lines) + "\n"


Parameters.__doc__ = _build_doc()


@dataclass(frozen=True, kw_only=True, slots=True)
class Sensors:
    """Sensors of the hand-wheel ECU and the noise model of its observer (SI units).

    The ECU measures the yaw rate (gyro), the lateral acceleration at the centre of
    gravity, and the hand-wheel angle and rate from the haptic motor's position sensor
    (through the belt ratio ``i_H``); the forward speed is the scheduling variable. The
    driver's hand-wheel torque and the tyre-force disturbances are not measured: their
    intensities set how fast the observer follows them. Every field has a default (the
    built-in machine's value); a vehicle file may override any of them in its
    ``[sensors]`` table (:func:`load_sensors`). Construction raises
    :class:`ParameterError` naming the field, its value and the admissible range.
    """

    gyro_noise: float = field(
        default=1.75e-4,
        metadata=_p(
            "rad/s/sqrt(Hz)",
            "yaw-rate gyro white-noise density",
            lower=1e-7,
            upper=1e-1,
            limits="from navigation-grade gyros (about 1e-6) to the noisiest MEMS parts; "
            "a zero density would make the Kalman filter's noise covariance singular",
        ),
    )
    accel_noise: float = field(
        default=9.8e-3,
        metadata=_p(
            "m/s^2/sqrt(Hz)",
            "lateral accelerometer white-noise density, chassis vibration included",
            lower=1e-6,
            upper=10.0,
            limits="from a bare MEMS accelerometer to heavy chassis vibration; "
            "zero would make the measurement covariance singular",
        ),
    )
    encoder_counts: float = field(
        default=4096.0,
        metadata=_p(
            "1",
            "haptic motor position sensor: counts per motor revolution",
            lower=1.0,
            upper=1e9,
            limits="from a single count to 30-bit absolute encoders",
        ),
    )
    torque_walk: float = field(
        default=20.0,
        metadata=_p(
            "N m/sqrt(s)",
            "random-walk intensity of the unmeasured driver torque at the hand wheel",
            lower=1e-3,
            upper=1e4,
            limits="a filter that never follows the driver to one that follows any "
            "torque within microseconds; zero leaves the torque state undetectable",
        ),
    )
    axle_force_noise: float = field(
        default=5000.0,
        metadata=_p(
            "N/sqrt(Hz)",
            "white lateral-force disturbance density at each axle (road, wind, tyre errors)",
            lower=1.0,
            upper=1e7,
            limits="from a smooth test track to forces of the order of the axle loads "
            "of the heaviest machines",
        ),
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(
                self, f.name, _spec_of(f, prefix="sensor").check(getattr(self, f.name))
            )

    @classmethod
    def symbols(cls) -> tuple[str, ...]:
        """All sensor field names in canonical order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def as_dict(self) -> dict[str, float]:
        """Fields as an ordered ``{name: value}`` dictionary in SI units."""
        return {name: float(getattr(self, name)) for name in self.symbols()}

    def replace(self, **changes: float) -> Sensors:
        """Return a copy with some fields changed (validated like the constructor).

        Raises
        ------
        ParameterError
            If a key is not a sensor field or a value is not admissible.
        """
        unknown = sorted(set(changes) - set(self.symbols()))
        if unknown:
            raise ParameterError(
                f"unknown sensor field(s) {', '.join(unknown)}; "
                f"allowed: {', '.join(self.symbols())}"
            )
        return dataclasses.replace(self, **changes)

    def angle_resolution(self, params: Parameters) -> float:
        """Hand-wheel angle per count of the motor position sensor, ``2π / (counts i_H)`` [rad]."""
        return 2.0 * math.pi / (self.encoder_counts * params.i_H)

    @classmethod
    def reference(cls) -> Sensors:
        """The sensors of the built-in reference machine (its ``[sensors]`` table)."""
        return load_sensors(DEFAULT_VEHICLE)


def sensor_specs() -> tuple[ParameterSpec, ...]:
    """Unit, meaning and admissible range of every :class:`Sensors` field, in order."""
    return tuple(_spec_of(f, prefix="sensor") for f in dataclasses.fields(Sensors))


def _build_sensor_doc() -> str:
    lines = [Sensors.__doc__ or "", "", "    Attributes", "    ----------"]
    for f, s in zip(dataclasses.fields(Sensors), sensor_specs(), strict=True):
        lines.append(f"    {s.symbol} : float")
        lines.append(f"        {s.description} [{s.unit}], {s.allowed()}; default {f.default!r}.")
    return "\n".join(lines) + "\n"


Sensors.__doc__ = _build_sensor_doc()

BUILTIN_VEHICLES: Final = ("forage-harvester",)
"""Names of the vehicle files shipped with the package."""

_TOP_LEVEL_KEYS: Final = frozenset({"name", "description", "parameters", "sensors", "sources"})


def load_vehicle(vehicle: str | Path) -> Parameters:
    """Load a vehicle by built-in name or from a TOML file.

    The file has optional ``name`` and ``description`` strings, an optional
    ``[sources]`` table (``symbol = "basis of the value"``, for parameters and sensor
    fields), a ``[parameters]`` table with every symbol of :meth:`Parameters.symbols`
    in SI units, and an optional ``[sensors]`` table (see :func:`load_sensors`, which
    reads it; it is validated here too).

    Parameters
    ----------
    vehicle
        A built-in name (see :data:`BUILTIN_VEHICLES`) or a path to a ``.toml`` file.

    Raises
    ------
    ParameterError
        Unknown built-in name, unreadable or malformed file, unknown, missing,
        non-numeric or non-finite keys, a ``[sources]`` key that is not a parameter
        symbol, or values outside their admissible range.
    """
    text, source = _read_vehicle_text(vehicle)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source}: invalid TOML: {exc}") from None
    unknown = sorted(set(data) - _TOP_LEVEL_KEYS)
    if unknown:
        raise ParameterError(
            f"{source}: unknown top-level key(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(sorted(_TOP_LEVEL_KEYS))}"
        )
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise ParameterError(f"{source}: '{key}' must be a string, got {data[key]!r}")
    if "sources" in data and not isinstance(data["sources"], dict):
        raise ParameterError(f"{source}: [sources] must be a table")
    symbols = Parameters.symbols()
    stray = sorted(set(data.get("sources", {})) - set(symbols) - set(Sensors.symbols()))
    if stray:
        raise ParameterError(
            f"{source}: [sources] has unknown key(s) {', '.join(stray)}; allowed: the "
            f"parameter symbols {', '.join(symbols)} and the sensor fields "
            f"{', '.join(Sensors.symbols())}"
        )
    for key, text in data.get("sources", {}).items():
        if not isinstance(text, str):
            raise ParameterError(f"{source}: [sources] {key} must be a string, got {text!r}")
    table = data.get("parameters")
    if not isinstance(table, dict):
        raise ParameterError(f"{source}: missing [parameters] table")
    params = Parameters.from_mapping(table, source=source)
    _sensors_from_data(data, source)  # a bad [sensors] table is refused by every command
    return params


def _sensors_from_data(data: Mapping[str, Any], source: str) -> Sensors:
    """The ``[sensors]`` table of a parsed vehicle file, defaults for absent keys."""
    table = data.get("sensors", {})
    if not isinstance(table, dict):
        raise ParameterError(f"{source}: [sensors] must be a table")
    names = Sensors.symbols()
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ParameterError(
            f"{source}: [sensors] has unknown key(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(names)}"
        )
    try:
        return Sensors(**table)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None


def load_sensors(vehicle: str | Path) -> Sensors:
    """The sensors of a vehicle: its ``[sensors]`` table, with defaults for absent keys.

    The table is optional; a key it does not set keeps the default of :class:`Sensors`
    (the built-in machine's value). Unknown keys are refused, like everywhere in the
    vehicle file.

    Parameters
    ----------
    vehicle
        A built-in name (see :data:`BUILTIN_VEHICLES`) or a path to a ``.toml`` file.

    Raises
    ------
    ParameterError
        Everything :func:`load_vehicle` refuses, a ``[sensors]`` value that is not a
        table, unknown keys in it, or values outside their admissible range.

    Examples
    --------
    >>> from rwsteer.models import load_sensors
    >>> load_sensors("forage-harvester").encoder_counts
    4096.0
    """
    load_vehicle(vehicle)  # the whole file is valid
    text, source = _read_vehicle_text(vehicle)
    return _sensors_from_data(tomllib.loads(text), source)


def vehicle_sources(vehicle: str | Path) -> dict[str, str]:
    """The ``[sources]`` table of a vehicle file: the basis of each value."""
    text, _ = _read_vehicle_text(vehicle)
    data = tomllib.loads(text)
    return {str(k): str(v) for k, v in data.get("sources", {}).items()}


def _read_vehicle_text(vehicle: str | Path) -> tuple[str, str]:
    if isinstance(vehicle, str) and vehicle in BUILTIN_VEHICLES:
        res = resources.files("rwsteer.models").joinpath("vehicles", f"{vehicle}.toml")
        return res.read_text(encoding="utf-8"), f"built-in vehicle '{vehicle}'"
    path = Path(vehicle)
    if not path.suffix and isinstance(vehicle, str):
        raise ParameterError(
            f"vehicle {vehicle!r} is neither a built-in name "
            f"({', '.join(BUILTIN_VEHICLES)}) nor a .toml file"
        )
    try:
        return path.read_text(encoding="utf-8"), str(path)
    except OSError as exc:
        raise ParameterError(f"vehicle file {str(path)!r}: {exc.strerror or exc}") from None


def validate_speed(speed: object, *, name: str = "speed") -> float:
    """Return a forward speed [m/s] as float, or raise naming it.

    The admissible range is :data:`rwsteer.models.INPUT_RANGES` ``["speed"]``
    (0.01 to 100 m/s): the single-track model divides by the speed, so standstill is
    excluded, and below 0.01 m/s its chassis entries outgrow the hand-wheel dynamics.
    """
    return _validate.in_range("speed", speed, name=name)


def parameters_or_reference(params: object, *, name: str = "params") -> Parameters:
    """``params`` if it is a :class:`Parameters`; the reference machine for ``None``.

    Package-internal (not in ``__all__``): the default of every function that takes an
    optional parameter set.

    Raises
    ------
    ParameterError
        ``params`` is neither ``None`` nor a :class:`Parameters` instance.
    """
    if params is None:
        return Parameters.reference()
    return _validate.instance(name, params, Parameters)


def validate_speeds(speeds: object) -> NDArray[np.float64]:
    """Validate one speed or a sequence of speeds [m/s].

    Returns
    -------
    numpy.ndarray
        1-D float array, shape ``(n,)`` with ``n >= 1``.

    Raises
    ------
    ParameterError
        Empty input, non-numeric entries, or any speed outside the admissible range
        (see :func:`validate_speed`).
    """
    rule = f"finite speeds {_SPEED.allowed()} m/s"
    try:
        arr = np.atleast_1d(np.asarray(speeds, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise ParameterError(f"speeds = {speeds!r} are not real numbers; allowed: {rule}") from None
    if arr.size == 0:
        raise ParameterError(f"speeds: empty; allowed: at least one speed, {rule}")
    bad = ~np.isfinite(arr) | (arr < _SPEED.low) | (arr > _SPEED.high)
    if bad.any():
        k = int(np.argmax(bad))
        validate_speed(float(arr[k]), name=f"speed[{k}]" if arr.size > 1 else "speed")
    return arr
