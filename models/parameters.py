"""Physical parameters of a rear-wheel-steered machine with a haptic hand wheel.

One flat, frozen, keyword-only dataclass holds every parameter, keyed by the
symbols of Kis & Jánosi (2011) so that command-line overrides (``--set C_R=2e5``),
vehicle files and JSON output all use the same names. Every value is in SI units
and is validated on construction.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from .. import _validate
from ..errors import ParameterError

__all__ = [
    "ACTUATOR_DEFAULTS",
    "ACTUATOR_SYMBOLS",
    "BUILTIN_VEHICLES",
    "DEFAULT_VEHICLE",
    "GRAVITY",
    "ParameterError",
    "ParameterSpec",
    "Parameters",
    "load_vehicle",
    "parameter_specs",
    "validate_speed",
    "validate_speeds",
    "vehicle_sources",
]

GRAVITY: Final = 9.80665
"""Standard gravity [m/s²], used for axle loads and for expressing accelerations in g."""

DEFAULT_VEHICLE: Final = "forage-harvester"
"""Name of the built-in reference machine used wherever no vehicle is given."""


@dataclass(frozen=True, slots=True)
class ParameterSpec:
    """Description of one parameter: symbol, unit, meaning and admissible range."""

    symbol: str
    unit: str
    description: str
    lower: float
    lower_inclusive: bool
    upper: float = math.inf
    upper_inclusive: bool = False

    def allowed(self) -> str:
        """Human-readable admissible range, e.g. ``'> 0'`` or ``'in (0, 2)'``."""
        if math.isinf(self.upper):
            return (">= " if self.lower_inclusive else "> ") + f"{self.lower:g}"
        left = "[" if self.lower_inclusive else "("
        right = "]" if self.upper_inclusive else ")"
        return f"in {left}{self.lower:g}, {self.upper:g}{right}"

    def check(self, value: object) -> float:
        """Return ``value`` as a float or raise :class:`ParameterError` naming the parameter."""
        x = _validate.real(
            f"parameter {self.symbol}",
            value,
            unit=self.unit,
            allowed=f"a finite number {self.allowed()}",
        )
        low_ok = x >= self.lower if self.lower_inclusive else x > self.lower
        high_ok = x <= self.upper if self.upper_inclusive else x < self.upper
        if not (low_ok and high_ok):
            raise ParameterError(
                f"parameter {self.symbol} = {x!r} [{self.unit}] is out of range; "
                f"allowed: {self.allowed()} ({self.description})"
            )
        return x


def _p(
    unit: str,
    description: str,
    *,
    lower: float = 0.0,
    lower_inclusive: bool = False,
    upper: float = math.inf,
    upper_inclusive: bool = False,
) -> dict[str, Any]:
    """Field metadata: unit, meaning and admissible range (used for validation and docs).

    Fields are declared as ``field(metadata=_p(...))`` so that type checkers see them
    as required (no default).
    """
    return {
        "unit": unit,
        "description": description,
        "lower": lower,
        "lower_inclusive": lower_inclusive,
        "upper": upper,
        "upper_inclusive": upper_inclusive,
    }


@dataclass(frozen=True, kw_only=True, slots=True)
class Parameters:
    """Parameters of the machine, the mechanical column and the haptic unit (SI units).

    All fields are keyword-only. The machine's fields are required; the actuator fields
    (:data:`ACTUATOR_SYMBOLS`: the rear steering servo and the haptic drive's current
    limit) have documented defaults (:data:`ACTUATOR_DEFAULTS`) and are used only by the
    linear system ``sbw-actuator`` and the nonlinear closed-loop simulation. Use
    :meth:`reference` for the built-in forage harvester and :meth:`replace` to change a
    few values. Construction raises :class:`ParameterError` (a :class:`ValueError`)
    naming the offending parameter, its value and the admissible range.
    """

    # --- chassis (single-track model) ---
    m: float = field(metadata=_p("kg", "vehicle mass"))
    I_z: float = field(metadata=_p("kg m^2", "yaw moment of inertia about the centre of gravity"))
    a: float = field(metadata=_p("m", "distance from the centre of gravity to the front axle"))
    b: float = field(metadata=_p("m", "distance from the centre of gravity to the rear axle"))
    C_F: float = field(metadata=_p("N/rad", "front axle cornering stiffness (both tyres)"))
    C_R: float = field(metadata=_p("N/rad", "rear axle cornering stiffness (both tyres)"))
    t: float = field(metadata=_p("m", "pneumatic trail of the steered axle"))
    # --- saturating tyre for the nonlinear single-track model (magic formula) ---
    mu: float = field(
        metadata=_p("1", "peak tyre-road friction coefficient of the magic-formula tyre")
    )
    C_mf: float = field(
        metadata=_p("1", "magic-formula shape factor C (1 < C < 2 gives a force peak)", upper=2.0)
    )
    E_mf: float = field(
        metadata=_p(
            "1",
            "magic-formula curvature factor E",
            lower=-math.inf,
            upper=1.0,
            upper_inclusive=True,
        )
    )
    # --- steering column ---
    i_S: float = field(
        metadata=_p("1", "steering angle ratio: hand-wheel angle / road-wheel angle")
    )
    i_ST: float = field(
        metadata=_p(
            "1", "steering torque ratio: kingpin aligning moment / torque felt at the hand wheel"
        )
    )
    J_S: float = field(
        metadata=_p("kg m^2", "hand wheel and column inertia about the hand-wheel axis")
    )
    d_S: float = field(
        metadata=_p("N m s/rad", "hand wheel and column viscous friction", lower_inclusive=True)
    )
    # --- haptic BLDC unit ---
    R: float = field(metadata=_p("ohm", "motor winding resistance"))
    L: float = field(metadata=_p("H", "motor winding inductance"))
    K_M: float = field(metadata=_p("N m/A", "motor torque constant"))
    K_B: float = field(metadata=_p("V s/rad", "motor back-EMF constant"))
    J_H: float = field(metadata=_p("kg m^2", "rotor inertia of the haptic motor (motor shaft)"))
    K_F: float = field(
        metadata=_p(
            "N m s/rad",
            "viscous friction of the haptic unit at the motor shaft",
            lower_inclusive=True,
        )
    )
    i_H: float = field(
        metadata=_p("1", "belt ratio of the haptic unit: motor angle / hand-wheel angle")
    )
    i_M: float = field(
        metadata=_p(
            "1", "force-feedback ratio: virtual kingpin moment / torque felt at the hand wheel"
        )
    )
    U_max: float = field(metadata=_p("V", "supply voltage, the admissible motor voltage magnitude"))
    # --- actuators: rear-axle steering servo and the haptic drive's current limit ---
    # Optional (documented defaults, the [actuator] table of a vehicle file); used by
    # the linear system sbw-actuator and the nonlinear closed-loop simulation only.
    omega_A: float = field(
        default=10.0,
        metadata=_p(
            "rad/s",
            "rear steering servo bandwidth: natural frequency of the second-order position loop",
        ),
    )
    zeta_A: float = field(default=0.7, metadata=_p("1", "rear steering servo damping ratio"))
    rate_A: float = field(
        default=0.5, metadata=_p("rad/s", "rear steering servo rate limit (road-wheel angle)")
    )
    angle_A: float = field(
        default=0.6,
        metadata=_p(
            "rad", "rear steering servo angle limit (road-wheel lock angle)", upper=0.5 * math.pi
        ),
    )
    I_max: float = field(default=80.0, metadata=_p("A", "current limit of the haptic motor drive"))

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _spec_of(f).check(getattr(self, f.name)))

    # ------------------------------------------------------------------ helpers
    @property
    def l(self) -> float:  # noqa: E743 - the wheelbase is called l in every textbook
        """Wheelbase ``a + b`` [m]."""
        return self.a + self.b

    @property
    def understeer_gradient(self) -> float:
        """Understeer gradient ``K = m (b C_R − a C_F) / (l C_F C_R)`` [s²/m] (> 0 understeer)."""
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
            ``{symbol: value}`` with every required symbol of :meth:`symbols`; the
            actuator symbols (:data:`ACTUATOR_SYMBOLS`) may be left out (defaults).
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
        missing = [n for n in cls.symbols() if n not in values and n not in ACTUATOR_SYMBOLS]
        if missing:
            raise ParameterError(f"{source}: missing parameter(s) {', '.join(missing)}")
        try:
            return cls(**{k: values[k] for k in cls.symbols() if k in values})  # type: ignore[arg-type]
        except ParameterError as exc:
            raise ParameterError(f"{source}: {exc}") from None

    @classmethod
    def reference(cls) -> Parameters:
        """The built-in reference forage harvester (see ``docs/reference-vehicle.md``)."""
        return load_vehicle(DEFAULT_VEHICLE)


def _spec_of(f: dataclasses.Field[Any]) -> ParameterSpec:
    md = f.metadata
    return ParameterSpec(
        symbol=f.name,
        unit=md["unit"],
        description=md["description"],
        lower=md["lower"],
        lower_inclusive=md["lower_inclusive"],
        upper=md["upper"],
        upper_inclusive=md["upper_inclusive"],
    )


def parameter_specs() -> tuple[ParameterSpec, ...]:
    """Unit, meaning and admissible range of every parameter, in canonical order."""
    return tuple(_spec_of(f) for f in dataclasses.fields(Parameters))


def _build_doc() -> str:
    lines = [Parameters.__doc__ or "", "", "    Attributes", "    ----------"]
    for f, s in zip(dataclasses.fields(Parameters), parameter_specs(), strict=True):
        default = "" if f.default is dataclasses.MISSING else f", default {f.default:g}"
        lines.append(f"    {s.symbol} : float")
        lines.append(f"        {s.description} [{s.unit}], {s.allowed()}{default}.")
    return "\n".join(lines) + "\n"


Parameters.__doc__ = _build_doc()

ACTUATOR_SYMBOLS: Final = ("omega_A", "zeta_A", "rate_A", "angle_A", "I_max")
"""The optional parameters (the ``[actuator]`` table of a vehicle file), in field order:
rear steering servo bandwidth ``omega_A`` [rad/s] (the natural frequency of its
second-order position loop, not Hz), damping ratio ``zeta_A`` [1], rate limit ``rate_A``
[rad/s] and angle limit ``angle_A`` [rad] of the road wheels, and the haptic drive's
current limit ``I_max`` [A]."""

ACTUATOR_DEFAULTS: Final[Mapping[str, float]] = MappingProxyType(
    {
        f.name: float(f.default)
        for f in dataclasses.fields(Parameters)
        if f.name in ACTUATOR_SYMBOLS and isinstance(f.default, float)
    }
)
"""Default of each :data:`ACTUATOR_SYMBOLS` entry (engineering estimates for the
built-in machine class; the basis of each is in ``docs/reference-vehicle.md``)."""

BUILTIN_VEHICLES: Final = ("forage-harvester",)
"""Names of the vehicle files shipped with the package."""

_TOP_LEVEL_KEYS: Final = frozenset({"name", "description", "parameters", "actuator", "sources"})


def load_vehicle(vehicle: str | Path) -> Parameters:
    """Load a vehicle by built-in name or from a TOML file.

    The file has optional ``name`` and ``description`` strings, an optional
    ``[sources]`` table (``symbol = "basis of the value"``), a ``[parameters]`` table
    with every required symbol of :meth:`Parameters.symbols` in SI units and an optional
    ``[actuator]`` table with any of :data:`ACTUATOR_SYMBOLS` (the others keep
    :data:`ACTUATOR_DEFAULTS`). An actuator symbol may also stand in ``[parameters]``
    (as ``rwsteer linearize --json`` lists it), but not in both tables.

    Parameters
    ----------
    vehicle
        A built-in name (see :data:`BUILTIN_VEHICLES`) or a path to a ``.toml`` file.

    Raises
    ------
    ParameterError
        Unknown built-in name, unreadable or malformed file, unknown, missing,
        non-numeric or non-finite keys, an ``[actuator]`` key that is not an actuator
        symbol or one given in both tables, a ``[sources]`` key that is not a parameter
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
    stray = sorted(set(data.get("sources", {})) - set(symbols))
    if stray:
        raise ParameterError(
            f"{source}: [sources] has unknown key(s) {', '.join(stray)}; allowed: the "
            f"parameter symbols {', '.join(symbols)}"
        )
    for key, text in data.get("sources", {}).items():
        if not isinstance(text, str):
            raise ParameterError(f"{source}: [sources] {key} must be a string, got {text!r}")
    table = data.get("parameters")
    if not isinstance(table, dict):
        raise ParameterError(f"{source}: missing [parameters] table")
    actuator = data.get("actuator", {})
    if not isinstance(actuator, dict):
        raise ParameterError(f"{source}: [actuator] must be a table")
    stray = sorted(set(actuator) - set(ACTUATOR_SYMBOLS))
    if stray:
        raise ParameterError(
            f"{source}: [actuator] has unknown key(s) {', '.join(stray)}; allowed: "
            f"{', '.join(ACTUATOR_SYMBOLS)}"
        )
    twice = [k for k in ACTUATOR_SYMBOLS if k in actuator and k in table]
    if twice:
        raise ParameterError(
            f"{source}: {', '.join(twice)} given in both [parameters] and [actuator]; "
            "allowed: one of the two"
        )
    return Parameters.from_mapping({**table, **actuator}, source=source)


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
    """Return a forward speed [m/s] as float, or raise naming it (must be finite and > 0).

    The single-track model divides by the speed, so standstill is excluded.
    """
    x = _validate.real(name, speed, allowed="finite speed > 0 m/s", finite=False)
    if not math.isfinite(x) or x <= 0.0:
        raise ParameterError(
            f"{name} = {x!r} m/s is not allowed; allowed: finite speed > 0 m/s "
            "(the single-track model is singular at standstill)"
        )
    return x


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
        Empty input, non-numeric entries, or any speed that is not finite and > 0.
    """
    try:
        arr = np.atleast_1d(np.asarray(speeds, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise ParameterError(
            f"speeds = {speeds!r} are not real numbers; allowed: finite speeds > 0 m/s"
        ) from None
    if arr.size == 0:
        raise ParameterError("speeds: empty; allowed: at least one finite speed > 0 m/s")
    bad = ~np.isfinite(arr) | (arr <= 0.0)
    if bad.any():
        k = int(np.argmax(bad))
        validate_speed(float(arr[k]), name=f"speed[{k}]" if arr.size > 1 else "speed")
    return arr
