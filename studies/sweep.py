"""The main study: a speed-sweep comparison of the designs on one machine.

:func:`speed_sweep` evaluates, on one speed grid and one machine,

* ``fws-column`` — the front-steered machine with a mechanical column (the feel reference),
* ``rws-column`` — the rear-steered machine with a mechanical column,
* ``emulation`` — steer-by-wire with the emulation law at a fixed synthetic damping,
* ``optimal-damping`` — the emulation law with the optimal damping schedule ``d*(v)``,
* ``feel-emulation`` — the feel-matched emulation law (the machine's own front-axle
  aligning torque) with its optimal damping schedule,
* ``lqr`` — LQR with Bryson weights,
* ``feel-lqr`` — the feel-weighted LQR around the emulation law,

and returns a :class:`SweepResult` with every metric as arrays over speed. Everything
is batched over speeds: one CasADi ``Function.map`` evaluation per system, batched
Riccati solves, batched eigenvalues, exact zero-order-hold step responses propagated
for all systems at once, and the exact boundary-crossing method for the damping.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..design.damping import DampingSchedule
from ..design.emulation import back_emf_damping
from ..design.methods import REGISTRY, DesignResult, check_method, design
from ..design.observer import KalmanObserver, kalman_observer, sampled_loop_poles
from ..design.regions import DEFAULT_REGION, PoleRegion
from ..design.sampled import (
    _z_inside,
    check_delay,
    check_sample_time,
    max_sample_time,
    passivity,
)
from ..models.linear import linearize_sweep, sorted_poles
from ..models.parameters import GRAVITY, ParameterError, Parameters, Sensors, validate_speeds
from .catalog import (
    COLUMNS,
    DEFAULT_FORMATS,
    DEFAULT_SAMPLE_TIME,
    DESIGN_LABELS,
    DESIGNS,
    METRICS,
    SAMPLED_SPEEDS,
    STEER_BY_WIRE,
    WEAVE_AMPLITUDE,
    WEAVE_FREQUENCY,
    FigureFormat,
    Metric,
)
from .response import (
    SIGNAL_ROWS,
    closed_loop,
    expm_batched,
    propagate_steps,
    signal_rows,
    weave_metrics,
)

__all__ = [
    "COLUMNS",
    "DEFAULT_SPEEDS",
    "DESIGNS",
    "DESIGN_LABELS",
    "METRICS",
    "DesignSweep",
    "Metric",
    "SweepResult",
    "speed_sweep",
]

FloatArray = NDArray[np.float64]

DEFAULT_SPEEDS: Final = np.round(np.arange(1.0, 40.0 + 1e-9, 0.1), 10)
"""Default speed grid: 1 to 40 m/s in steps of 0.1 m/s (391 points)."""

SETTLING_BAND: Final = 0.02
"""Settling band of the yaw-rate step response, relative to its final value."""

STEP_SAMPLES: Final = 1500
"""Time steps of each step response (its horizon adapts to the slowest mode)."""

STEP_CHUNK: Final = 256
"""Systems propagated together (bounds the memory of the step responses to ~20 MB)."""

ROBUSTNESS_ITERATIONS: Final = 12
"""Bisection steps of the robustness search (resolution ``max / 2¹²``)."""

BANDWIDTH_GRID: Final = np.logspace(-1.0, 3.0, 5)
"""Rear-servo bandwidths [rad/s] checked first: 0.1 to 1000 rad/s, one per decade."""

BANDWIDTH_ITERATIONS: Final = 7
"""Bisection steps (in log ω) between the last failing and the next grid bandwidth: the
reported bandwidth is tolerated and at most ``10^(1/2⁷)`` (1.8 %) above the boundary."""

HUNDRED_DEG: Final = math.radians(100.0)


Progress = Callable[[str, float], None]
"""Progress callback ``(stage, fraction done in [0, 1])``."""


@dataclass(frozen=True)
class DesignSweep:
    """One design across the speed grid.

    Attributes
    ----------
    name : str
        One of :data:`DESIGNS`.
    states : tuple of str
        State order of ``A_cl`` (and of ``K`` for steer-by-wire designs).
    A_cl : numpy.ndarray
        Closed-loop (or free-control) matrices, ``(N, n, n)``.
    B_torque : numpy.ndarray
        Column of the driver's hand-wheel torque, ``(N, n)``.
    C_out : numpy.ndarray
        Rows ``[beta, r, theta, a_y, u, i]`` of the signals, ``(N, 6, n)``; the ``u``
        and ``i`` rows are zero for the mechanical columns.
    poles : numpy.ndarray
        ``(N, n)``, least stable first.
    K : numpy.ndarray or None
        Gains ``(N, n)``, ``u = −K x`` (None for mechanical columns).
    damping : numpy.ndarray or None
        Synthetic damping at the hand wheel ``(N,)`` [N m s/rad] (emulation designs).
    metrics : dict
        Every :data:`METRICS` name to an ``(N,)`` array (NaN where undefined).
    """

    name: str
    states: tuple[str, ...]
    A_cl: FloatArray
    B_torque: FloatArray
    C_out: FloatArray
    poles: NDArray[np.complex128]
    K: FloatArray | None
    damping: FloatArray | None
    metrics: dict[str, NDArray[Any]] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """One-line description."""
        return DESIGN_LABELS[self.name]


SIGNALS: Final = SIGNAL_ROWS


@dataclass(frozen=True)
class StepData:
    """Step responses of every design at a few speeds (for the report's figures).

    ``t`` has shape ``(S, T)`` (one horizon per speed) and ``y[name]`` shape
    ``(S, T, 6)`` with :data:`SIGNALS`, per N m of hand-wheel torque.
    """

    speeds: FloatArray
    t: FloatArray
    y: dict[str, FloatArray]


@dataclass(frozen=True)
class SweepResult:
    """Result of :func:`speed_sweep`: the table as arrays plus plotting and export.

    Attributes
    ----------
    params : Parameters
        The machine.
    speeds : numpy.ndarray
        ``(N,)`` [m/s].
    region : PoleRegion
        Pole region of the in-region and robustness metrics (and of ``d*``).
    designs : dict
        Design name to :class:`DesignSweep`, in :data:`DESIGNS` order.
    schedules : dict
        Design name to its optimal damping schedule :class:`DampingSchedule`, for the
        designs that have one (``optimal-damping``, ``feel-emulation``) and were run.
    fixed_damping : float
        Damping of the ``emulation`` design [N m s/rad].
    step_torque : float
        Amplitude of the hand-wheel torque step for the effort metrics [N m].
    steps : StepData
        Step responses at a few speeds for the figures.
    sample_time : float
        ECU sample time of the sampled-data metrics [s].
    delay : int
        Computation delay of the sampled-data metrics [samples].
    sensors : Sensors
        Noise model of the observer.
    sampled_speeds : numpy.ndarray
        Indices into ``speeds`` of the sampled-loop metrics (the grid speeds nearest to
        :data:`~rwsteer.studies.catalog.SAMPLED_SPEEDS`); the other rows of those
        metrics are NaN.
    """

    params: Parameters
    speeds: FloatArray
    region: PoleRegion
    designs: dict[str, DesignSweep]
    schedules: dict[str, DampingSchedule]
    fixed_damping: float
    step_torque: float
    robustness_max: float
    steps: StepData
    sample_time: float = DEFAULT_SAMPLE_TIME
    delay: int = 0
    sensors: Sensors = field(default_factory=Sensors)
    sampled_speeds: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))

    @property
    def schedule(self) -> DampingSchedule | None:
        """The ``optimal-damping`` schedule (None when that design was not run)."""
        return self.schedules.get("optimal-damping")

    def metric(self, design: str, name: str) -> NDArray[Any]:
        """One metric of one design over speed, ``(N,)``."""
        if design not in self.designs:
            raise KeyError(f"design {design!r} was not run; run: {', '.join(self.designs)}")
        if name not in self.designs[design].metrics:
            raise KeyError(
                f"metric {name!r} is unknown; known: {', '.join(m.name for m in METRICS)}"
            )
        return self.designs[design].metrics[name]

    def rows(self) -> list[dict[str, Any]]:
        """The table as one dict per (design, speed), values as Python scalars (None = NaN)."""
        out = []
        for name, d in self.designs.items():
            for k, v in enumerate(self.speeds):
                row: dict[str, Any] = {"design": name, "speed": float(v)}
                row["damping"] = None if d.damping is None else float(d.damping[k])
                for m in METRICS:
                    val = d.metrics[m.name][k]
                    if m.unit == "bool":
                        undefined = val is None or (
                            isinstance(val, float | np.floating) and math.isnan(val)
                        )
                        row[m.name] = None if undefined else bool(val)
                    else:
                        f = float(val)
                        row[m.name] = f if math.isfinite(f) else None
                out.append(row)
        return out

    def summary(self) -> list[dict[str, Any]]:
        """One row per design: speed coverage of the region and extreme metrics."""
        out = []
        for name, d in self.designs.items():
            m = d.metrics
            inside = m["in_region"].astype(bool)
            stable = m["spectral_abscissa"] < 0
            out.append(
                {
                    "design": name,
                    "label": d.label,
                    "in_region_fraction": float(inside.mean()),
                    "in_region_speeds": _ranges(self.speeds, inside),
                    "stable_speeds": _ranges(self.speeds, stable),
                    "max_spectral_abscissa": float(np.max(m["spectral_abscissa"])),
                    "median_feel_error": _nanstat(np.nanmedian, np.abs(m["feel_error"])),
                    "max_peak_voltage": _nanstat(np.nanmax, m["peak_voltage"]),
                    "min_robustness": _nanstat(np.nanmin, m["robustness"]),
                    **self._sampled_summary(name),
                }
            )
        return out

    def _sampled_summary(self, name: str) -> dict[str, Any]:
        """The sampled-data columns of :meth:`summary` (None for the mechanical columns)."""
        m = self.designs[name].metrics
        idx = self.sampled_speeds
        if name not in STEER_BY_WIRE or idx.size == 0:
            return {
                "sampled_stable_speeds": None,
                "sampled_in_region_speeds": None,
                "min_max_sample_time": None,
                "passive_speeds": None,
            }
        sub = self.speeds[idx]
        passive = (m["passivity_margin"] > 0) & (m["rendered_stiffness"] >= 0)
        return {
            "sampled_stable_speeds": _ranges(sub, m["sampled_radius"][idx] < 1.0),
            "sampled_in_region_speeds": _ranges(sub, m["sampled_in_region"][idx] == 1.0),
            "min_max_sample_time": _nanstat(np.nanmin, m["max_sample_time"]),
            "passive_speeds": _ranges(self.speeds, passive),
        }

    # ------------------------------------------------------------------ plotting
    def plot_poles(self) -> Any:
        """Closed-loop poles of every design, coloured by speed (one panel per design)."""
        from .figures import plot_poles

        return plot_poles(self)

    def plot_metrics(self) -> Any:
        """The main metrics against speed, one curve per design."""
        from .figures import plot_metrics

        return plot_metrics(self)

    def plot_steps(self) -> Any:
        """Step responses (yaw rate, hand-wheel angle, voltage) at a few speeds."""
        from .figures import plot_steps

        return plot_steps(self)

    def plot_schedule(self) -> Any:
        """The optimal damping schedule ``d*(v)`` against the fixed damping."""
        from .figures import plot_schedule

        return plot_schedule(self)

    def to_html(self, *, metadata: dict[str, Any] | None = None) -> str:
        """Self-contained HTML report (figures embedded as PNG data URIs)."""
        from .report import render_html

        return render_html(self, metadata=metadata)

    def write(
        self,
        out_dir: str | Path,
        *,
        force: bool = False,
        metadata: dict[str, Any] | None = None,
        formats: Sequence[FigureFormat] | str = DEFAULT_FORMATS,
        progress: Progress | None = None,
    ) -> list[Path]:
        """Write the report folder (see :func:`rwsteer.studies.write_study`); returns the
        paths written."""
        from .report import write_study

        names = write_study(
            self, out_dir, force=force, metadata=metadata, formats=formats, progress=progress
        )
        return [Path(out_dir) / name for name in names]


def _ranges(speeds: FloatArray, mask: NDArray[np.bool_]) -> str:
    """Contiguous speed ranges where ``mask`` holds, e.g. ``'1-23.4, 30-40'``."""
    parts = []
    k = 0
    n = speeds.size
    while k < n:
        if mask[k]:
            j = k
            while j + 1 < n and mask[j + 1]:
                j += 1
            parts.append(f"{speeds[k]:g}" if j == k else f"{speeds[k]:g}-{speeds[j]:g}")
            k = j + 1
        else:
            k += 1
    return ", ".join(parts) if parts else "none"


def _nanstat(fn: Callable[[Any], Any], x: NDArray[Any]) -> float | None:
    x = np.asarray(x, dtype=float)
    if not np.any(np.isfinite(x)):
        return None
    return float(fn(x[np.isfinite(x)]))


# ---------------------------------------------------------------------- systems
def _stiffness_directions(
    system: str, params: Parameters, speeds: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``∂A_cl/∂C_F · C_F`` and ``∂A_cl/∂C_R · C_R`` (exact: A is affine in C_F, C_R).

    The controller keeps its nominal gain, so only the plant's ``A`` changes.
    """
    base = linearize_sweep(system, speeds, params)
    half_F = linearize_sweep(system, speeds, params.replace(C_F=params.C_F / 2))
    half_R = linearize_sweep(system, speeds, params.replace(C_R=params.C_R / 2))
    dF = 2.0 * (base.A - half_F.A)  # A(C) − A(C/2) = (C/2) ∂A/∂C
    dR = 2.0 * (base.A - half_R.A)
    return dF, dR


# ---------------------------------------------------------------------- metrics
def _modal_metrics(poles: NDArray[np.complex128], region: PoleRegion) -> dict[str, NDArray[Any]]:
    mag = np.abs(poles)
    zeta = np.where(mag > 0, -poles.real / np.where(mag > 0, mag, 1.0), 1.0)
    k = np.argmin(zeta, axis=1)
    rows = np.arange(poles.shape[0])
    return {
        "spectral_abscissa": poles.real.max(axis=1),
        "min_damping_ratio": zeta[rows, k],
        "least_damped_frequency": mag[rows, k],
        "in_region": _in_region(poles, region),
    }


def _in_region(poles: NDArray[np.complex128], region: PoleRegion) -> NDArray[np.bool_]:
    """:meth:`PoleRegion.contains` for each row of ``poles`` ``(N, n)``, in one pass.

    The distances are elementwise, so this is exactly ``[region.contains(p) for p in
    poles]`` (NaN poles are outside), without a Python call per speed.
    """
    inside: NDArray[np.bool_] = region.distances(poles).min(axis=1) >= 0.0
    if region.decay == 0.0:
        inside &= ~np.any(poles.real >= 0.0, axis=1)
    return inside


def _loop_metrics(
    A_cl: FloatArray,
    B_tau: FloatArray,
    C: FloatArray,
    poles: NDArray[np.complex128],
    region: PoleRegion,
) -> tuple[dict[str, NDArray[Any]], FloatArray]:
    """The modal, static (feel) and linear weave metrics of closed loops ``(N, n, n)``
    with their sorted ``poles``, and the steady outputs per unit torque ``(N, 6)``."""
    metrics: dict[str, NDArray[Any]] = dict(_modal_metrics(poles, region))
    static, y_ss = _static_metrics(A_cl, B_tau, C)
    metrics.update(static)
    metrics.update(
        weave_metrics(A_cl, B_tau, C, frequency=WEAVE_FREQUENCY, amplitude=WEAVE_AMPLITUDE)
    )
    return metrics, y_ss


def _feel_error(torque_gradient: FloatArray, reference: FloatArray) -> FloatArray:
    """Torque-gradient error against the reference's [%] (NaN/inf where it is 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out: FloatArray = (torque_gradient - reference) / reference * 100.0
    return out


def _static_metrics(
    A: FloatArray, B: FloatArray, C: FloatArray
) -> tuple[dict[str, FloatArray], FloatArray]:
    """Steady-state (DC) responses to a unit torque and the feel metrics derived from them.

    Static feel is an equilibrium property: it is reported even where the equilibrium is
    unstable (the driver could not hold it), and flagged by the spectral abscissa.
    """
    N = A.shape[0]
    ok = np.abs(np.linalg.det(A)) > 1e-300
    x_ss = np.full((N, A.shape[1]), np.nan)
    if ok.any():
        x_ss[ok] = -np.linalg.solve(A[ok], B[ok][:, :, None])[:, :, 0]
    y_ss = np.einsum("nkj,nj->nk", C, x_ss)
    r_ss, theta_ss, ay_ss = y_ss[:, 1], y_ss[:, 2], y_ss[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = {
            "yaw_rate_per_torque": r_ss,
            "angle_per_torque": theta_ss,
            "torque_gradient": GRAVITY / ay_ss,
            "on_centre_stiffness": 1.0 / theta_ss,
            "steering_sensitivity": ay_ss / theta_ss / GRAVITY * HUNDRED_DEG,
        }
    return out, y_ss


def _step_metrics(
    A: FloatArray,
    B: FloatArray,
    C: FloatArray,
    y_ss: FloatArray,
    amplitude: float,
    params: Parameters,
    steer_by_wire: bool,
) -> dict[str, FloatArray]:
    """Settling time, overshoot and effort from exact ZOH step responses of stable loops."""
    N = A.shape[0]
    out = {
        k: np.full(N, np.nan)
        for k in ("settling_time", "overshoot", "peak_voltage", "peak_current")
    }
    out["within_supply"] = np.full(N, np.nan)
    abscissa = np.linalg.eigvals(A).real.max(axis=1)
    stable = abscissa < 0
    if not stable.any():
        return out
    # chunks bound the memory: each system's response holds (STEP_SAMPLES + 1) x 6 values
    for idx in np.array_split(np.flatnonzero(stable), max(1, int(stable.sum()) // STEP_CHUNK + 1)):
        if idx.size:
            _step_chunk(out, idx, A, B, C, y_ss, abscissa, amplitude, params, steer_by_wire)
    return out


def _step_chunk(
    out: dict[str, FloatArray],
    idx: NDArray[np.intp],
    A: FloatArray,
    B: FloatArray,
    C: FloatArray,
    y_ss: FloatArray,
    abscissa: FloatArray,
    amplitude: float,
    params: Parameters,
    steer_by_wire: bool,
) -> None:
    """Step metrics of the stable systems ``idx``, written into ``out``."""
    # only the signals the metrics use: r, and u and i of the steer-by-wire loops
    rows = [1, 4, 5] if steer_by_wire else [1]
    t, y = _propagate(A[idx], B[idx], C[idx][:, rows], _horizons(-abscissa[idx]))
    r = y[:, :, 0]
    r_final = y_ss[idx, 1]
    sign = np.where(r_final >= 0, 1.0, -1.0)
    band = SETTLING_BAND * np.abs(r_final)
    outside = np.abs(r - r_final[:, None]) > band[:, None]
    last = outside.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)
    settled = ~outside[:, -1]
    ts = np.where(
        outside.any(axis=1), t[np.arange(idx.size), np.minimum(last + 1, t.shape[1] - 1)], 0.0
    )
    out["settling_time"][idx] = np.where(settled, ts, np.nan)
    peak = np.max(sign[:, None] * r, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        os_ = np.maximum(0.0, (peak - np.abs(r_final)) / np.abs(r_final)) * 100.0
    out["overshoot"][idx] = np.where(np.abs(r_final) > 0, os_, np.nan)
    if steer_by_wire:
        vmax = np.max(np.abs(y[:, :, 1]), axis=1) * amplitude
        imax = np.max(np.abs(y[:, :, 2]), axis=1) * amplitude
        out["peak_voltage"][idx] = vmax
        out["peak_current"][idx] = imax
        out["within_supply"][idx] = (vmax <= params.U_max).astype(float)


def _horizons(decay: FloatArray) -> FloatArray:
    """Step-response horizon per system [s]: 8 time constants of the slowest mode, 2–120 s."""
    return np.clip(8.0 / np.maximum(decay, 1e-9), 2.0, 120.0)


def _propagate(
    A: FloatArray, B: FloatArray, C: FloatArray, horizon: FloatArray, n_steps: int = STEP_SAMPLES
) -> tuple[FloatArray, FloatArray]:
    """Unit-step responses of stacked systems, each on its own uniform grid (exact ZOH).

    ``horizon`` [s] is per system; ``C`` ``(S, k, n)`` holds the wanted output rows.
    Returns ``t (S, T)`` and ``y (S, T, k)``. Each output row is contracted on its own,
    which for these short state vectors costs a fraction of one contraction over all
    rows and gives the same sums (bit for bit on the default study).
    """
    S, n = A.shape[0], A.shape[1]
    h = horizon / n_steps
    aug = np.zeros((S, n + 1, n + 1))
    aug[:, :n, :n] = A * h[:, None, None]
    aug[:, :n, n] = B * h[:, None]
    E = expm_batched(aug)
    x = propagate_steps(E[:, :n, :n], E[:, :n, n], n_steps)
    y = np.empty((S, n_steps + 1, C.shape[1]))
    for k in range(C.shape[1]):
        y[:, :, k] = np.einsum("sn,stn->st", C[:, k], x)
    t = h[:, None] * np.arange(n_steps + 1)[None, :]
    return t, y


def _robustness(
    A_cl: FloatArray,
    dF: FloatArray,
    dR: FloatArray,
    region: PoleRegion,
    limit: float,
    nominal_in: NDArray[np.bool_],
) -> FloatArray:
    """Largest δ in [0, limit] with the poles in the region for every true stiffness on
    the perimeter of the box ``C_F (1 ± δ), C_R (1 ± δ)`` (corners and edge midpoints).

    Bisection on δ, vectorised over speeds; NaN where the nominal loop is outside.
    Only the speeds that need it are evaluated: none where the nominal loop is outside
    (NaN), and no bisection where the whole box up to ``limit`` is tolerated. Each
    speed's sequence of trial values is that of a bisection over every speed, so the
    result does not depend on which other speeds are evaluated with it.
    """
    result = np.full(A_cl.shape[0], np.nan)
    rows = np.flatnonzero(nominal_in)
    if rows.size == 0:
        return result
    A, F, R = A_cl[rows], dF[rows], dR[rows]
    full = _box_inside(A, F, R, np.full(rows.size, limit), region)
    margin = np.full(rows.size, limit)
    sub = np.flatnonzero(~full)
    if sub.size:
        A, F, R = A[sub], F[sub], R[sub]
        lo = np.zeros(sub.size)
        hi = np.full(sub.size, limit)
        for _ in range(ROBUSTNESS_ITERATIONS):
            mid = 0.5 * (lo + hi)
            good = _box_inside(A, F, R, mid, region)
            lo = np.where(good, mid, lo)
            hi = np.where(good, hi, mid)
        margin[sub] = lo
    result[rows] = margin * 100.0
    return result


_BOX_SIGNS: Final = (
    (1.0, -1.0),
    (-1.0, -1.0),
    (-1.0, 1.0),
    (1.0, 1.0),
    (0.0, -1.0),
    (-1.0, 0.0),
    (1.0, 0.0),
    (0.0, 1.0),
)
"""Perturbation directions ``(C_F, C_R)`` of the robustness box: the corners, then the
edge midpoints. The order is only that of the checks in :func:`_box_inside`: the corners
are the extremes of the box, and the oversteering one (more front, less rear grip) fails
most often, so it comes first."""


def _box_inside(
    A: FloatArray, dF: FloatArray, dR: FloatArray, delta: FloatArray, region: PoleRegion
) -> NDArray[np.bool_]:
    """Whether the poles stay in the region at every point of :data:`_BOX_SIGNS` scaled by
    ``delta`` (one per system).

    The directions are checked one after the other, each only for the systems that
    passed all before it (the answer is their conjunction, so the order cannot change
    it).
    """
    inside = np.ones(A.shape[0], dtype=bool)
    todo = np.arange(A.shape[0])
    for sf, sr in _BOX_SIGNS:
        if todo.size == 0:
            break
        mats = A[todo] + (sf * dF[todo] + sr * dR[todo]) * delta[todo, None, None]
        ev = np.linalg.eigvals(mats)  # (S, n)
        ok = np.all(region.distances(ev) >= 0.0, axis=1)
        if region.decay == 0.0:
            ok &= np.all(ev.real < 0.0, axis=1)
        inside[todo[~ok]] = False
        todo = todo[ok]
    return inside


# ---------------------------------------------------------------------- sampled data
def _sampled_indices(speeds: FloatArray) -> NDArray[np.intp]:
    """Indices of the grid speeds nearest to each :data:`SAMPLED_SPEEDS` in the grid's
    range (the middle one when none is)."""
    targets = np.array(
        [x for x in SAMPLED_SPEEDS if speeds[0] - 1e-9 <= x <= speeds[-1] + 1e-9], dtype=float
    )
    if targets.size == 0:
        return np.array([speeds.size // 2], dtype=np.intp)
    idx = np.abs(speeds[None, :] - targets[:, None]).argmin(axis=1)
    out: NDArray[np.intp] = np.unique(idx).astype(np.intp)
    return out


def _sampled_metrics(
    res: DesignResult,
    observer: KalmanObserver,
    idx: NDArray[np.intp],
    sample_time: float,
    delay: int,
    region: PoleRegion,
) -> dict[str, NDArray[Any]]:
    """The sampled-data metrics of one steer-by-wire design at the speeds ``idx`` (NaN
    elsewhere) but the largest sample times (:func:`_max_sample_times`, all designs at
    once)."""
    N = res.speeds.size
    out: dict[str, NDArray[Any]] = {
        k: np.full(N, np.nan) for k in ("sampled_radius", "sampled_in_region", "max_sample_time")
    }
    out["max_sample_time_region"] = np.full(N, np.nan)
    A, Bu, K = res.A[idx], res.B[idx][:, :, 0], res.K[idx]
    z = sampled_loop_poles(A, Bu, K, observer, delay)
    out["sampled_radius"][idx] = np.abs(z[:, 0])
    out["sampled_in_region"][idx] = np.all(_z_inside(region, z, sample_time), axis=1)
    ps = passivity(res.params, res.K, sample_time, delay)
    out["rendered_stiffness"] = ps.stiffness
    out["rendered_damping"] = ps.damping
    out["passivity_margin"] = ps.margin
    return out


def _max_sample_times(
    designs: Sequence[DesignSweep],
    sbw: Any,
    idx: NDArray[np.intp],
    delay: int,
    region: PoleRegion,
) -> None:
    """``max_sample_time`` and ``max_sample_time_region`` of every steer-by-wire design at
    the speeds ``idx``, one bisection for all of them (written into their metrics)."""
    if not designs:
        return
    A = np.concatenate([sbw.A[idx]] * len(designs))
    Bu = np.concatenate([sbw.B[idx][:, :, 0]] * len(designs))
    K = np.concatenate([np.asarray(d.K)[idx] for d in designs])
    stable = max_sample_time(A, Bu, K, delay=delay)
    inside = max_sample_time(A, Bu, K, delay=delay, region=region)
    for j, d in enumerate(designs):
        rows = slice(j * idx.size, (j + 1) * idx.size)
        d.metrics["max_sample_time"][idx] = stable[rows]
        d.metrics["max_sample_time_region"][idx] = inside[rows]


_SAMPLED_METRICS: Final = (
    "sampled_radius",
    "sampled_in_region",
    "max_sample_time",
    "max_sample_time_region",
    "rendered_stiffness",
    "rendered_damping",
    "passivity_margin",
)


def _actuator_directions(
    params: Parameters, speeds: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``sbw-actuator`` as ``A(ω) = A₀ + ω A₁ + ω² A₂`` and its voltage column.

    The servo row is ``ω² (δ_c − δ_R) − 2 ζ ω δ̇_R``: ``A`` is a polynomial of degree 2 in
    ``ω_A``, so three evaluations (ω = 1, 2, 3 rad/s) give its coefficients exactly
    (up to rounding).
    """
    A1, A2, A3 = (
        linearize_sweep("sbw-actuator", speeds, params.replace(omega_A=w)).A
        for w in (1.0, 2.0, 3.0)
    )
    quad = 0.5 * (A3 - 2.0 * A2 + A1)
    lin = A2 - A1 - 3.0 * quad
    const = A1 - lin - quad
    sweep = linearize_sweep("sbw-actuator", speeds[:1], params)
    Bu = np.broadcast_to(sweep.B[0, :, sweep.inputs.index("u")], (speeds.size, const.shape[1]))
    return const, lin, quad, np.array(Bu)


def _bandwidth_margins(
    mats: tuple[FloatArray, FloatArray, FloatArray],
    omega: FloatArray,
    region: PoleRegion,
) -> tuple[FloatArray, FloatArray]:
    """Stability and region margins [1/s] of ``A₀ + ω A₁ + ω² A₂``, one ω per row.

    The stability margin is ``−max Re s`` and the region margin the smallest signed
    distance of a pole to the region's boundary (:meth:`PoleRegion.distances`, also
    bounded by the stability margin): each is positive exactly when the loop is stable /
    in the region, and continuous in ``ω``.
    """
    A0, A1, A2 = mats
    w = omega[:, None, None]
    ev = np.linalg.eigvals(A0 + w * A1 + w * w * A2)
    stable = -ev.real.max(axis=1)
    inside = np.minimum(region.distances(ev).min(axis=1), stable)
    return stable, inside


def _actuator_bandwidths(
    params: Parameters,
    speeds: FloatArray,
    K: FloatArray,
    region: PoleRegion,
    directions: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> tuple[FloatArray, FloatArray]:
    """Slowest rear-servo bandwidth [rad/s] each closed loop tolerates: stable, in region.

    Per speed, the margins (:func:`_bandwidth_margins`) are evaluated at the bandwidths
    of :data:`BANDWIDTH_GRID`; between the last failing and the next (tolerated) grid
    bandwidth the boundary is found by bisection in ``log ω``
    (:data:`BANDWIDTH_ITERATIONS` steps, the tolerated end reported). The answer is the
    grid's lower end when every grid bandwidth is tolerated and NaN when its upper end
    (1000 rad/s) is not. The gain does not see the servo: ``u = −[K, 0, 0] x``.
    """
    const, lin, quad, Bu = directions
    Kp = np.concatenate([K, np.zeros((K.shape[0], 2))], axis=1)
    A0 = const - Bu[:, :, None] * Kp[:, None, :]
    N, G = speeds.size, BANDWIDTH_GRID.size
    rep = (np.repeat(A0, G, axis=0), np.repeat(lin, G, axis=0), np.repeat(quad, G, axis=0))
    margins = _bandwidth_margins(rep, np.tile(BANDWIDTH_GRID, N), region)
    out: list[FloatArray] = []
    for criterion in (0, 1):
        m = margins[criterion].reshape(N, G)
        ok = m > 0.0
        result = np.full(N, np.nan)
        none_fail = ok.all(axis=1)
        result[none_fail] = BANDWIDTH_GRID[0]
        todo = np.flatnonzero(ok[:, -1] & ~none_fail)
        if todo.size:
            last = G - 1 - np.argmax(~ok[todo][:, ::-1], axis=1)  # last failing grid point
            lo, hi = np.log(BANDWIDTH_GRID[last]), np.log(BANDWIDTH_GRID[last + 1])
            mats = (A0[todo], lin[todo], quad[todo])
            for _ in range(BANDWIDTH_ITERATIONS):
                mid = 0.5 * (lo + hi)
                good = _bandwidth_margins(mats, np.exp(mid), region)[criterion] > 0.0
                hi = np.where(good, mid, hi)
                lo = np.where(good, lo, mid)
            result[todo] = np.exp(hi)
        out.append(result)
    return out[0], out[1]


# ---------------------------------------------------------------------- the study
def _real(name: str, value: object, unit: str) -> float:
    """``value`` as float; booleans, strings and other types are refused by name."""
    return _validate.real(name, value, unit=unit, finite=False)  # range checked by the caller


def _check_designs(designs: Sequence[str]) -> tuple[str, ...]:
    if isinstance(designs, str):
        designs = [d.strip() for d in designs.split(",") if d.strip()]
    out = []
    for d in designs:
        if d not in DESIGNS:
            raise ParameterError(f"design {d!r} is unknown; allowed: {', '.join(DESIGNS)}")
        if d in out:
            raise ParameterError(f"design {d!r} is given twice")
        out.append(d)
    if not out:
        raise ParameterError(f"designs: none given; allowed: {', '.join(DESIGNS)}")
    # the feel reference is always computed: every design's feel error refers to it
    return tuple(d for d in DESIGNS if d in out)


def speed_sweep(
    params: Parameters | None = None,
    speeds: ArrayLike | None = None,
    *,
    region: PoleRegion = DEFAULT_REGION,
    designs: Sequence[str] = DESIGNS,
    damping: float | None = None,
    step_torque: float = 1.0,
    robustness_max: float = 0.5,
    step_speeds: ArrayLike = (5.0, 11.0, 20.0, 30.0),
    progress: Progress | None = None,
    sample_time: float = DEFAULT_SAMPLE_TIME,
    delay: int = 0,
    sensors: Sensors | None = None,
) -> SweepResult:
    """Compare the designs across speed on one machine.

    Parameters
    ----------
    params
        The machine; the built-in reference forage harvester when omitted.
    speeds
        Speed grid [m/s], ``(N,)``; :data:`DEFAULT_SPEEDS` (1–40 m/s, 0.1 m/s) when omitted.
        At most 10 000 speeds (:data:`rwsteer._validate.STUDY_GRID`: the study and its
        report then stay well below 800 MB of memory); a larger grid is refused before
        any work with a :class:`~rwsteer.errors.ParameterError` that gives the count,
        the estimated memory and a coarser step.
    region
        Pole region for the in-region check, the optimal damping and the robustness.
    designs
        Subset of :data:`DESIGNS` (names or a comma-separated string).
    damping
        Synthetic damping of the ``emulation`` and ``feel-lqr`` designs [N m s/rad];
        :func:`rwsteer.design.back_emf_damping` when omitted.
    step_torque
        Hand-wheel torque step for the effort metrics [N m] (the other step metrics
        are per N m).
    robustness_max
        Upper end of the stiffness-mismatch search (0.5 = ± 50 %).
    step_speeds
        Speeds [m/s] of the step responses kept for the figures (nearest grid points).
    progress
        Optional callback ``(stage, fraction)``.
    sample_time
        ECU sample time of the sampled-data metrics [s] (see
        :func:`rwsteer.design.check_sample_time`), default 1 ms.
    delay
        Computation delay of the sampled-data metrics, 0 or 1 samples.
    sensors
        Noise model of the observer; :meth:`Sensors.reference` when omitted.

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> from rwsteer.studies import speed_sweep
    >>> res = speed_sweep(speeds=[5.0, 10.0, 20.0], designs=["fws-column", "emulation"])
    >>> sorted(res.designs)
    ['emulation', 'fws-column']
    """
    P = Parameters.reference() if params is None else params
    if not isinstance(P, Parameters):
        raise ParameterError(f"params must be a Parameters instance, got {type(P).__name__}")
    v = DEFAULT_SPEEDS.copy() if speeds is None else validate_speeds(speeds)
    _validate.grid_points("speeds", v.size, _validate.STUDY_GRID, span=(v.min(), v.max()))
    if not isinstance(region, PoleRegion):
        raise ParameterError(f"region must be a PoleRegion, got {type(region).__name__}")
    chosen = _check_designs(designs)
    d_fixed = back_emf_damping(P) if damping is None else _validate.in_range("damping", damping)
    torque = _validate.in_range("step_torque", step_torque)
    rmax = _real("robustness_max", robustness_max, "1")
    if not 0 < rmax < 1:
        raise ParameterError(f"robustness_max = {robustness_max!r}; allowed: in (0, 1)")
    T = check_sample_time(sample_time)
    lag = check_delay(delay)
    if sensors is not None and not isinstance(sensors, Sensors):
        raise ParameterError(f"sensors must be a Sensors instance, got {type(sensors).__name__}")
    sens = Sensors.reference() if sensors is None else sensors
    report = progress or (lambda stage, frac: None)

    run = ("fws-column", *[d for d in chosen if d != "fws-column"])
    sbw = linearize_sweep("sbw", v, P) if any(d in STEER_BY_WIRE for d in run) else None
    sampled_idx = _sampled_indices(v)
    observer = (
        kalman_observer(P, v[sampled_idx], T, sensors=sens)
        if any(d in STEER_BY_WIRE for d in run)
        else None
    )
    # the servo bandwidths are bisections: computed at the sampled-data speeds only
    servo = _actuator_directions(P, v[sampled_idx]) if sbw is not None else None
    schedules: dict[str, DampingSchedule] = {}
    results: dict[str, DesignSweep] = {}
    for k, name in enumerate(run):
        report(f"design {name}", k / len(run))
        K: FloatArray | None = None
        dvec: FloatArray | None = None
        sampled: dict[str, NDArray[Any]] = {}
        if name in COLUMNS:
            sweep = linearize_sweep(name, v, P)
        else:
            if sbw is None:  # built above whenever a steer-by-wire design is run
                raise RuntimeError("internal error: steer-by-wire plant missing")
            sweep = sbw
            method = check_method(name)
            uses_damping = "damping" in REGISTRY[method].options
            res = design(method, P, v, region=region, damping=d_fixed if uses_damping else None)
            K, dvec = res.K, res.damping
            if res.schedule is not None:
                schedules[name] = res.schedule
            if observer is None:  # built above whenever a steer-by-wire design is run
                raise RuntimeError("internal error: observer missing")
            sampled = _sampled_metrics(res, observer, sampled_idx, T, lag, region)
        A_cl, B_tau = closed_loop(sweep, K)
        C = signal_rows(sweep, P, K)
        poles = sorted_poles(np.linalg.eigvals(A_cl))
        metrics, y_ss = _loop_metrics(A_cl, B_tau, C, poles, region)
        metrics.update(_step_metrics(A_cl, B_tau, C, y_ss, torque, P, name in STEER_BY_WIRE))
        sys_name = name if name in COLUMNS else "sbw"
        dF, dR = _stiffness_directions(sys_name, P, v)
        metrics["robustness"] = _robustness(
            A_cl, dF, dR, region, rmax, metrics["in_region"].astype(bool)
        )
        if name in COLUMNS:  # no ECU: the sampled-data metrics are undefined
            metrics.update({k: np.full(v.size, np.nan) for k in _SAMPLED_METRICS})
        else:
            metrics.update(sampled)
        if K is not None and servo is not None:
            bw_stable, bw_region = np.full(v.size, np.nan), np.full(v.size, np.nan)
            bw_stable[sampled_idx], bw_region[sampled_idx] = _actuator_bandwidths(
                P, v[sampled_idx], K[sampled_idx], region, servo
            )
        else:
            bw_stable = bw_region = np.full(v.size, np.nan)
        metrics["actuator_bandwidth_stable"] = bw_stable
        metrics["actuator_bandwidth_region"] = bw_region
        results[name] = DesignSweep(
            name=name,
            states=sweep.states,
            A_cl=A_cl,
            B_torque=B_tau,
            C_out=C,
            poles=poles,
            K=K,
            damping=dvec,
            metrics=metrics,
        )
    if sbw is not None:
        _max_sample_times(
            [d for n, d in results.items() if n in STEER_BY_WIRE], sbw, sampled_idx, lag, region
        )
    ref = results["fws-column"].metrics["torque_gradient"]
    for d in results.values():
        d.metrics["feel_error"] = _feel_error(d.metrics["torque_gradient"], ref)
    ordered = {n: results[n] for n in chosen}
    report("step responses", 0.95)
    steps = _step_data(ordered, v, np.asarray(step_speeds, dtype=float))
    report("done", 1.0)
    return SweepResult(
        params=P,
        speeds=v,
        region=region,
        designs=ordered,
        schedules={n: schedules[n] for n in chosen if n in schedules},
        fixed_damping=d_fixed,
        step_torque=torque,
        robustness_max=rmax,
        steps=steps,
        sample_time=T,
        delay=lag,
        sensors=sens,
        sampled_speeds=sampled_idx,
    )


def _step_data(designs: dict[str, DesignSweep], v: FloatArray, at: FloatArray) -> StepData:
    """Step responses at the grid speeds nearest to ``at``, on a common horizon per speed."""
    at = at[(at >= v.min() - 1e-9) & (at <= v.max() + 1e-9)]
    idx = np.unique(np.array([int(np.argmin(np.abs(v - s))) for s in at], dtype=int))
    if idx.size == 0:
        idx = np.array([v.size // 2])
    horizon = np.full(idx.size, 10.0)
    y: dict[str, FloatArray] = {}
    t = np.zeros((idx.size, 1201))
    for d in designs.values():
        ab = d.poles[idx].real.max(axis=1)
        decay = np.where(ab < 0, -ab, np.inf)
        horizon = np.maximum(
            horizon, np.where(np.isfinite(decay), np.minimum(5.0 / decay, 30.0), 0)
        )
    for name, d in designs.items():
        A, B, C = d.A_cl[idx], d.B_torque[idx], d.C_out[idx]
        t, yy = _propagate(A, B, C, horizon, n_steps=1200)
        y[name] = yy
    return StepData(speeds=v[idx], t=t, y=y)
