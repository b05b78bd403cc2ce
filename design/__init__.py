"""Designs: state-feedback gains ``u = −K x`` for the steer-by-wire plant.

The public API is flat: ``from rwsteer.design import emulation_gain, PoleRegion``.
"""

from .emulation import (
    emulation_gain,
    emulation_gain_function,
    emulation_gains,
    emulation_voltage_expression,
)
from .regions import PoleRegion, parse_region

__all__ = [
    "PoleRegion",
    "emulation_gain",
    "emulation_gain_function",
    "emulation_gains",
    "emulation_voltage_expression",
    "parse_region",
]
