"""Models: parameters, symbolic CasADi equations and their exact linearisations.

The public API is flat: ``from rwsteer.models import Parameters, linearize``.
"""

from .handling import (
    Axle,
    characteristic_speed,
    critical_speed,
    front_torque_gradient,
    lateral_acceleration_gain,
    understeer_gradient,
    yaw_rate_gain,
)
from .linear import LinearModel, LinearSweep, linearize, linearize_sweep, sorted_poles
from .parameters import (
    BUILTIN_VEHICLES,
    DEFAULT_VEHICLE,
    GRAVITY,
    ParameterError,
    Parameters,
    ParameterSpec,
    load_vehicle,
    parameter_specs,
    validate_speed,
    validate_speeds,
    vehicle_sources,
)
from .symbolic import (
    CONVENTIONS,
    STATE_UNITS,
    SYSTEMS,
    Convention,
    SymbolicSystem,
    SystemName,
    check_convention,
    check_system,
    rear_steer_sign,
    symbolic_system,
)

__all__ = [
    "BUILTIN_VEHICLES",
    "CONVENTIONS",
    "DEFAULT_VEHICLE",
    "GRAVITY",
    "STATE_UNITS",
    "SYSTEMS",
    "Axle",
    "Convention",
    "LinearModel",
    "LinearSweep",
    "ParameterError",
    "ParameterSpec",
    "Parameters",
    "SymbolicSystem",
    "SystemName",
    "characteristic_speed",
    "check_convention",
    "check_system",
    "critical_speed",
    "front_torque_gradient",
    "lateral_acceleration_gain",
    "linearize",
    "linearize_sweep",
    "load_vehicle",
    "parameter_specs",
    "rear_steer_sign",
    "sorted_poles",
    "symbolic_system",
    "understeer_gradient",
    "validate_speed",
    "validate_speeds",
    "vehicle_sources",
    "yaw_rate_gain",
]
