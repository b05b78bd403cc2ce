"""What the study compares and reports: the design names and the table's metrics.

Kept apart from :mod:`rwsteer.studies.sweep` (the computation) so that the report and
the figures, which only read them, do not import the computation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal, get_args

from ..design.methods import METHODS, REGISTRY

__all__ = [
    "COLUMNS",
    "DEFAULT_FORMATS",
    "DEFAULT_SAMPLE_TIME",
    "DESIGNS",
    "DESIGN_LABELS",
    "FIGURE_FORMATS",
    "METRICS",
    "SAMPLED_SPEEDS",
    "STEER_BY_WIRE",
    "WEAVE_AMPLITUDE",
    "WEAVE_FREQUENCY",
    "FigureFormat",
    "Metric",
]

COLUMNS: Final = ("fws-column", "rws-column")
"""The mechanical-column machines compared with the steer-by-wire designs (free control)."""

DESIGNS: Final = (*COLUMNS, *METHODS)
"""Systems compared by the study, in report order: the columns, then every design method
of :data:`rwsteer.design.METHODS`."""

DESIGN_LABELS: Final[dict[str, str]] = {
    "fws-column": "front-steered, mechanical column (feel reference)",
    "rws-column": "rear-steered, mechanical column",
    **{m: f"steer-by-wire, {REGISTRY[m].description}" for m in METHODS},
}
"""One-line description of each design."""

STEER_BY_WIRE: Final = frozenset(METHODS)


@dataclass(frozen=True)
class Metric:
    """Name, unit and meaning of a table column."""

    name: str
    unit: str
    description: str


METRICS: Final = (
    Metric("spectral_abscissa", "1/s", "largest real part of the closed-loop poles"),
    Metric("min_damping_ratio", "1", "smallest damping ratio of the closed-loop poles"),
    Metric("least_damped_frequency", "rad/s", "natural frequency of the least-damped mode"),
    Metric("in_region", "bool", "all poles in the pole region"),
    Metric(
        "settling_time", "s", "2 % settling time of the yaw rate after a hand-wheel torque step"
    ),
    Metric("overshoot", "%", "yaw-rate overshoot of the step response"),
    Metric("yaw_rate_per_torque", "rad/s per N m", "steady-state yaw rate per hand-wheel torque"),
    Metric("angle_per_torque", "rad per N m", "steady-state hand-wheel angle per torque"),
    Metric(
        "torque_gradient", "N m/g", "steady-state hand-wheel torque per g of lateral acceleration"
    ),
    Metric("on_centre_stiffness", "N m/rad", "steady-state hand-wheel torque per hand-wheel angle"),
    Metric(
        "steering_sensitivity", "g/100deg", "lateral acceleration per 100 degrees of hand wheel"
    ),
    Metric("feel_error", "%", "torque-gradient error against the front-steered reference"),
    Metric(
        "weave_torque_gradient",
        "N m/g",
        "torque gradient at 0 g of a 0.2 Hz, 0.1 g weave (linear, angle imposed)",
    ),
    Metric("weave_torque_at_0g", "N m", "hand-wheel torque at 0 g of that weave (hysteresis)"),
    Metric("weave_sensitivity", "g/100deg", "steering sensitivity at 0 g of that weave"),
    Metric("peak_voltage", "V", "peak motor voltage in the step response"),
    Metric("peak_current", "A", "peak motor current in the step response"),
    Metric("within_supply", "bool", "peak voltage within the supply voltage U_max"),
    Metric(
        "robustness", "%", "largest ± cornering-stiffness mismatch keeping the poles in the region"
    ),
    Metric(
        "sampled_radius",
        "1",
        "largest |z| of the loop sampled at the study's sample time (exact ZOH plant, "
        "Kalman filter, computation delay); < 1 is stable; computed at 1, 2, 5, 8, 11, "
        "15, 20, ... 40 m/s only (the nearest grid speeds; one Riccati solve each)",
    ),
    Metric(
        "sampled_in_region",
        "bool",
        "every pole of that sampled loop in the z-image e^(sT) of the pole region (same speeds)",
    ),
    Metric(
        "max_sample_time",
        "s",
        "largest sample time (searched up to 0.1 s, by halving then bisection) keeping "
        "the ZOH state feedback with the study's delay stable; the Kalman filter "
        "redesigned at T adds only its own stable poles (separation); empty where it is "
        "not stable even at 0.1 ms; same speeds",
    ),
    Metric(
        "max_sample_time_region",
        "s",
        "largest sample time keeping that state feedback in the z-image of the region "
        "(empty where it fails even at 0.1 ms, e.g. poles on the region boundary); "
        "same speeds",
    ),
    Metric(
        "rendered_stiffness",
        "N m/rad",
        "on-centre stiffness the phi gain renders at the hand wheel, i_H² K_M K_phi / R",
    ),
    Metric(
        "rendered_damping",
        "N m s/rad",
        "sampled damping the phi_dot gain renders at the hand wheel, i_H² K_M K_phi_dot / R",
    ),
    Metric(
        "passivity_margin",
        "N m s/rad",
        "Colgate–Schenkel margin b − (K T/2 + |B|) of that stiffness K and damping B at "
        "the study's sample time (with one sample of delay the bound of "
        "rwsteer.design.passivity); b the physical damping, back-EMF included",
    ),
)
"""Columns of the study table, in order."""

DEFAULT_SAMPLE_TIME: Final = 1e-3
"""ECU sample time of the study's sampled-data metrics [s] (1 kHz, usual for haptic
hand wheels)."""

SAMPLED_SPEEDS: Final = (1.0, 2.0, 5.0, 8.0, 11.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
"""Speeds [m/s] of the sampled-loop metrics (the grid speed nearest to each of those in
the grid's range): every 5 m/s, the report table's 11 m/s and the low speeds where the
gains change fastest. Each needs a Riccati solve of the observer and a bisection over
the sample time; over all 391 default grid speeds that would cost about as much as the
rest of the computation."""

WEAVE_FREQUENCY: Final = 0.2
"""Frequency of the study's linear weave test [Hz] (Norman's 0.2 Hz sine)."""

WEAVE_AMPLITUDE: Final = 0.1
"""Peak lateral acceleration of the study's linear weave test [g]."""

FigureFormat = Literal["png", "svg", "pdf"]
"""A figure file format of the study folder."""

FIGURE_FORMATS: Final[tuple[FigureFormat, ...]] = get_args(FigureFormat)
"""Every allowed figure format, in the order the files are rendered."""

DEFAULT_FORMATS: Final[tuple[FigureFormat, ...]] = ("png",)
"""Figure files written by default: the PNGs, which ``report.html`` embeds anyway."""
