"""Hypothesis strategies for random but physically sensible machines and speeds.

The bands cover light to very heavy off-road machines (2–40 t) with EPS-class haptic
motors; every field of :class:`rwsteer.models.Parameters` is drawn inside a plausible
band (:data:`BANDS`, and ``I_z`` through :data:`DYNAMIC_INDEX`), well inside the
admissible ranges, so every drawn set passes validation by construction
(``tests/test_edges.py`` checks the bands against the ranges).
"""

from __future__ import annotations

import dataclasses

from hypothesis import reject
from hypothesis import strategies as st

from rwsteer.models import ParameterError, Parameters

__all__ = [
    "BANDS",
    "DYNAMIC_INDEX",
    "near_reference_parameters",
    "oversteering_parameters",
    "physical_parameters",
    "speeds",
    "understeering_parameters",
]

# Relative margin from neutral steer, |b C_R / (a C_F) - 1| >= this, so that the
# characteristic and critical speeds stay finite and well conditioned.
NEUTRAL_MARGIN = 0.05


def _band(low: float, high: float) -> st.SearchStrategy[float]:
    """Finite floats in the closed band ``[low, high]``."""
    return st.floats(min_value=low, max_value=high, allow_nan=False, allow_infinity=False)


BANDS: dict[str, tuple[float, float]] = {
    "m": (2_000.0, 40_000.0),  # kg: small tractor .. loaded combine
    "a": (0.5, 3.0),  # m
    "b": (0.5, 3.0),  # m
    "C_F": (50e3, 800e3),  # N/rad per axle
    "C_R": (50e3, 800e3),
    "t": (0.01, 0.2),  # m pneumatic trail
    "mu": (0.3, 1.2),
    "C_mf": (1.1, 1.9),
    "E_mf": (-2.0, 1.0),
    "i_S": (10.0, 40.0),
    "i_ST": (10.0, 2_000.0),
    "J_S": (0.02, 0.2),  # kg m^2
    "d_S": (0.0, 0.5),  # N m s/rad
    "R": (0.01, 0.5),  # ohm
    "L": (20e-6, 1e-3),  # H
    "K_M": (0.01, 0.2),  # N m/A
    "K_B": (0.01, 0.2),  # V s/rad
    "J_H": (1e-4, 2e-3),  # kg m^2
    "K_F": (0.0, 2e-3),  # N m s/rad
    "i_H": (2.0, 20.0),
    "i_M": (10.0, 2_000.0),
    "U_max": (12.0, 48.0),  # V
}
"""Closed band ``[low, high]`` of every directly drawn field (all but ``I_z``)."""

DYNAMIC_INDEX: tuple[float, float] = (0.5, 2.0)
"""Band of the dynamic index ``I_z / (m a b)``: machines with overhanging headers or
counterweights."""


@st.composite
def physical_parameters(draw: st.DrawFn) -> Parameters:
    """A random physically sensible parameter set (all fields drawn, SI units)."""
    values = {name: draw(_band(*band)) for name, band in BANDS.items()}
    dynamic_index = draw(_band(*DYNAMIC_INDEX))
    values["I_z"] = dynamic_index * values["m"] * values["a"] * values["b"]
    return Parameters(**values)


@st.composite
def near_reference_parameters(draw: st.DrawFn, spread: float = 0.5) -> Parameters:
    """The reference machine with every parameter scaled by its own factor in
    ``[1 − spread, 1 + spread]`` (sets that fail validation are rejected)."""
    ref = Parameters.reference()
    changes = {
        f.name: getattr(ref, f.name) * draw(_band(1.0 - spread, 1.0 + spread))
        for f in dataclasses.fields(ref)
    }
    try:
        return ref.replace(**changes)
    except ParameterError:
        reject()


def _balance(p: Parameters) -> float:
    """``b C_R / (a C_F)``: > 1 understeer, < 1 oversteer."""
    return p.b * p.C_R / (p.a * p.C_F)


def understeering_parameters() -> st.SearchStrategy[Parameters]:
    """Physical parameter sets with ``K > 0`` and a margin from neutral steer."""
    return physical_parameters().filter(lambda p: _balance(p) >= 1.0 + NEUTRAL_MARGIN)


def oversteering_parameters() -> st.SearchStrategy[Parameters]:
    """Physical parameter sets with ``K < 0`` and a margin from neutral steer."""
    return physical_parameters().filter(lambda p: _balance(p) <= 1.0 - NEUTRAL_MARGIN)


def speeds(low: float = 0.5, high: float = 60.0) -> st.SearchStrategy[float]:
    """Forward speeds [m/s] in ``[low, high]`` (walking pace to beyond road speed)."""
    return _band(low, high)
