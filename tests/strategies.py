"""Hypothesis strategies for random but physically sensible machines and speeds.

The bands cover light to very heavy off-road machines (2–40 t) with EPS-class haptic
motors; every field of :class:`rwsteer.models.Parameters` is drawn inside a plausible
band, so every drawn set passes validation by construction.
"""

from __future__ import annotations

from hypothesis import strategies as st

from rwsteer.models import Parameters

__all__ = [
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


@st.composite
def physical_parameters(draw: st.DrawFn) -> Parameters:
    """A random physically sensible parameter set (all fields drawn, SI units)."""
    m = draw(_band(2_000.0, 40_000.0))  # kg: small tractor .. loaded combine
    a = draw(_band(0.5, 3.0))  # m
    b = draw(_band(0.5, 3.0))  # m
    # Yaw inertia through the dynamic index I_z / (m a b), 0.5 .. 2 for machines with
    # overhanging headers or counterweights.
    dynamic_index = draw(_band(0.5, 2.0))
    return Parameters(
        m=m,
        I_z=dynamic_index * m * a * b,
        a=a,
        b=b,
        C_F=draw(_band(50e3, 800e3)),  # N/rad per axle
        C_R=draw(_band(50e3, 800e3)),
        t=draw(_band(0.01, 0.2)),  # m pneumatic trail
        mu=draw(_band(0.3, 1.2)),
        C_mf=draw(_band(1.1, 1.9)),
        E_mf=draw(_band(-2.0, 1.0)),
        i_S=draw(_band(10.0, 40.0)),
        i_ST=draw(_band(10.0, 2_000.0)),
        J_S=draw(_band(0.02, 0.2)),  # kg m^2
        d_S=draw(_band(0.0, 0.5)),  # N m s/rad
        R=draw(_band(0.01, 0.5)),  # ohm
        L=draw(_band(20e-6, 1e-3)),  # H
        K_M=draw(_band(0.01, 0.2)),  # N m/A
        K_B=draw(_band(0.01, 0.2)),  # V s/rad
        J_H=draw(_band(1e-4, 2e-3)),  # kg m^2
        K_F=draw(_band(0.0, 2e-3)),  # N m s/rad
        i_H=draw(_band(2.0, 20.0)),
        i_M=draw(_band(10.0, 2_000.0)),
        U_max=draw(_band(12.0, 48.0)),  # V
        omega_A=draw(_band(2.0, 60.0)),  # rad/s: slow hydraulic to fast electric servos
        zeta_A=draw(_band(0.3, 1.5)),
        rate_A=draw(_band(0.1, 2.0)),  # rad/s
        angle_A=draw(_band(0.2, 1.0)),  # rad
        I_max=draw(_band(20.0, 200.0)),  # A
    )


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
