"""The ECU's output feedback: a speed-scheduled Kalman filter for the sideslip and the
driver's torque, the discrete controller step, and its sampled-data analysis.

Every design feeds back the full state ``x = [β, r, φ̇, φ]``; a machine measures
``y = [yaw_rate, lat_acc, hw_angle, hw_rate]`` (gyro, accelerometer at the centre of
gravity, and the motor's position sensor through the belt, ``θ = φ / i_H``), plus the
forward speed, which schedules the matrices. The sideslip ``β`` is not measured, nor is
the driver's hand-wheel torque ``τ_D``, which drives the hand wheel.

The driver's torque. The observer models it as a random walk, a fifth state
(``torque_model="random-walk"``, exported): ``τ̇_D = w``, ``w`` white with intensity
:attr:`~rwsteer.models.Sensors.torque_walk`. The motor-shaft equation then explains a
held torque by ``τ̂_D`` instead of by errors in ``φ̇`` and ``φ``, so under a constant
torque the estimate of the whole state converges to the truth, and the state
feedback acts on the true state (``tests/test_observer.py`` shows the bias of the
alternative ``"white"``, the same per-sample torque uncertainty without the integrator).
The other option, estimating ``β, r`` from a vehicle model driven by the measured angle
``δ_R = ∓θ / i_S`` (no torque enters it), was not taken: it feeds the raw encoder
difference into the ``φ̇`` gain, while the Kalman filter smooths ``φ̇`` with the
motor model and the known voltage; it holds ``θ`` constant over a sample, which is not
the exact discretisation the filter uses; and it gives no torque estimate.

Discretisation. The plant (``sbw``) with the torque state is discretised exactly for a
voltage held over each sample (ZOH, :func:`~rwsteer.design.sampled.zoh`); the process
noise (axle-force disturbances and the torque walk) exactly by Van Loan's exponential.
The measurement noise of a sensor with white-noise density ``N`` sampled at ``T``
behind an anti-alias filter at the Nyquist frequency has the variance ``N² / (2T)``;
the encoder's quantisation ``Δ = 2π / (counts i_H)`` gives ``Δ²/12`` on the angle and,
for a rate by backward difference, ``Δ² / (6 T²)``. The steady-state gain per speed is
that of :func:`scipy.linalg.solve_discrete_are` (the a priori covariance ``P``),
``M = P Cᵀ (C P Cᵀ + R)⁻¹``.

The step (:class:`DiscreteController`, the Python reference of the exported C
``NAME_step``): with the a priori estimate ``x̂⁻`` and the samples ``y_k``,

* correct ``x̂ = x̂⁻ + M (y_k − C x̂⁻)``;
* ``delay=0``: ``u_k = sat(−K x̂)`` is applied now and ``x̂⁻ ← Φ x̂ + Γ u_k``;
* ``delay=1``: ``x̂⁻ ← Φ x̂ + Γ u_held`` (the voltage applied during this sample),
  ``u = sat(−K x̂⁻)`` is the voltage for the next sample and becomes ``u_held``.

Between the grid speeds every matrix (``Φ, Γ, M, C`` and the table gains ``K``) is
interpolated like the exported gains: ``v X(v)`` linearly in ``v``, i.e. ``X`` linearly
in ``1/v``, exact for the parts of the model that are constant or ``∝ 1/v`` (the
``1/v`` and ``1/v²`` terms of ``A`` are the only speed dependence). The export checks the
resulting loop at every midpoint.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate
from ..models.linear import LinearSweep, linearize_sweep
from ..models.parameters import ParameterError, Parameters, Sensors, validate_speeds
from ..models.symbolic import Convention, check_convention
from .methods import REGISTRY, DesignResult, design
from .regions import PoleRegion
from .sampled import (
    Passivity,
    _z_inside,
    check_delay,
    check_sample_time,
    passivity,
    process_noise,
    zoh,
)

__all__ = [
    "MEASUREMENTS",
    "OBSERVER_STATES",
    "TORQUE_MODELS",
    "ControllerTables",
    "DiscreteController",
    "KalmanObserver",
    "SampledAnalysis",
    "TorqueModel",
    "controller_loop_poles",
    "controller_tables",
    "kalman_observer",
    "measurement_covariance",
    "measurement_matrix",
    "output_feedback_loop",
    "sampled_analysis",
    "sampled_loop_poles",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]

MEASUREMENTS: Final = ("yaw_rate", "lat_acc", "hw_angle", "hw_rate")
"""The measured signals, in the order of ``y`` (units rad/s, m/s², rad, rad/s)."""

OBSERVER_STATES: Final = ("beta", "r", "phi_dot", "phi", "tau_D")
"""States of the exported observer: the plant's and the driver torque [N m]."""

TorqueModel = Literal["random-walk", "white"]
"""How the observer models the unmeasured driver torque: a random-walk state
(``"random-walk"``, exported), or white noise with the same per-sample variance and
no state (``"white"``, for comparison)."""

TORQUE_MODELS: Final[tuple[TorqueModel, ...]] = get_args(TorqueModel)

STATUS_OK: Final = 0
STATUS_SPEED_CLAMPED: Final = 1
STATUS_SATURATED: Final = 2
STATUS_NONFINITE: Final = 4
STATUS_BAD_ARG: Final = 8


# ---------------------------------------------------------------- measurements
def measurement_matrix(plant: LinearSweep) -> FloatArray:
    """``C_y`` of ``y = [yaw_rate, lat_acc, hw_angle, hw_rate] = C_y x``, ``(N, 4, 4)``.

    ``x = [β, r, φ̇, φ]`` of the ``sbw`` plant; the lateral acceleration row is the
    plant's own ``a_y`` output (it has no feedthrough from ``u`` or ``τ_D``), the
    hand-wheel angle and rate are ``φ / i_H`` and ``φ̇ / i_H``.
    """
    if plant.name != "sbw":
        raise ParameterError(f"plant {plant.name!r}; allowed: the 'sbw' plant")
    k = plant.outputs.index("a_y")
    if np.any(plant.D[:, k] != 0.0):
        raise RuntimeError("the a_y output of the sbw plant has a feedthrough")
    N = len(plant)
    C = np.zeros((N, 4, 4))
    C[:, 0, 1] = 1.0
    C[:, 1, :] = plant.C[:, k, :]
    i_H = np.array([p.i_H for p in plant.parameters])
    C[:, 2, 3] = 1.0 / i_H
    C[:, 3, 2] = 1.0 / i_H
    return C


def measurement_covariance(params: Parameters, sensors: Sensors, sample_time: float) -> FloatArray:
    """Covariance ``R`` (4×4, diagonal) of the sampled measurement noise.

    ``gyro_noise² / (2T)`` and ``accel_noise² / (2T)`` (white noise behind an anti-alias
    filter at the Nyquist frequency ``1/(2T)``), ``Δ²/12`` for the angle quantised to
    ``Δ = 2π / (encoder_counts i_H)`` and ``Δ² / (6 T²)`` for the rate as the backward
    difference of two quantised angles. Units (rad/s)², (m/s²)², rad², (rad/s)².
    """
    T = check_sample_time(sample_time)
    delta = sensors.angle_resolution(params)
    return np.diag(
        [
            sensors.gyro_noise**2 / (2.0 * T),
            sensors.accel_noise**2 / (2.0 * T),
            delta**2 / 12.0,
            delta**2 / (6.0 * T * T),
        ]
    )


# ---------------------------------------------------------------- the Kalman filter
@dataclass(frozen=True)
class KalmanObserver:
    """Steady-state Kalman filters of the sampled plant, one per speed.

    Attributes
    ----------
    speeds : numpy.ndarray
        ``(N,)`` [m/s].
    sample_time : float
        ``T`` [s].
    torque_model : TorqueModel
        How the driver torque is modelled.
    states : tuple of str
        Observer state order: :data:`OBSERVER_STATES` (``"random-walk"``) or its first
        four (``"white"``).
    Phi, Gamma : numpy.ndarray
        ``(N, n, n)``, ``(N, n)``: the model ``x⁺ = Φ x + Γ u`` (ZOH, voltage ``u``).
    Gamma_torque : numpy.ndarray
        ``(N, 4)``: the ZOH input column of a driver torque held over a sample (of the
        plant states).
    C : numpy.ndarray
        ``(N, 4, n)``: ``y = C x`` (:func:`measurement_matrix`, zero torque column).
    M : numpy.ndarray
        ``(N, n, 4)``: the measurement-update gain, ``x̂ = x̂⁻ + M (y − C x̂⁻)``.
    L : numpy.ndarray
        ``(N, n, 4)``: the predictor gain ``Φ M``.
    P : numpy.ndarray
        ``(N, n, n)``: the steady a priori error covariance.
    Q : numpy.ndarray
        ``(N, n, n)``: the process-noise covariance per sample.
    R : numpy.ndarray
        ``(4, 4)``: the measurement-noise covariance.
    poles : numpy.ndarray
        ``(N, n)`` complex: the error dynamics ``Φ − L C``, largest ``|z|`` first.
    """

    speeds: FloatArray
    sample_time: float
    torque_model: TorqueModel
    states: tuple[str, ...]
    Phi: FloatArray
    Gamma: FloatArray
    Gamma_torque: FloatArray
    C: FloatArray
    M: FloatArray
    L: FloatArray
    P: FloatArray
    Q: FloatArray
    R: FloatArray
    poles: ComplexArray

    def __len__(self) -> int:
        return int(self.speeds.shape[0])


def _by_modulus(poles: ArrayLike) -> ComplexArray:
    """Discrete poles sorted along the last axis by decreasing ``|z|``, then angle."""
    z = np.asarray(poles, dtype=complex)
    order = np.lexsort((-np.abs(np.angle(z)), -np.abs(z)), axis=-1)
    out: ComplexArray = np.take_along_axis(z, order, axis=-1)
    return out


def _check_torque_model(model: object) -> TorqueModel:
    for m in TORQUE_MODELS:
        if isinstance(model, str) and model == m:
            return m
    raise ParameterError(
        f"torque_model = {model!r} is unknown; allowed: {', '.join(TORQUE_MODELS)}"
    )


def kalman_observer(
    params: Parameters,
    speeds: ArrayLike,
    sample_time: float,
    *,
    sensors: Sensors | None = None,
    torque_model: TorqueModel = "random-walk",
    convention: Convention = "iso",
) -> KalmanObserver:
    """Design the steady-state Kalman filter of the sampled plant at each speed.

    Parameters
    ----------
    params
        The machine.
    speeds
        ``(N,)`` [m/s], each finite and > 0.
    sample_time
        ``T`` [s] (see :func:`~rwsteer.design.sampled.check_sample_time`).
    sensors
        Noise model; :meth:`Sensors.reference` when omitted.
    torque_model
        ``"random-walk"`` (a torque state, default) or ``"white"`` (see
        :data:`TorqueModel`).
    convention
        Rear-steering sign convention of the plant.

    Returns
    -------
    KalmanObserver

    Raises
    ------
    ParameterError
        Bad speeds, sample time, sensors or torque model.

    Examples
    --------
    >>> from rwsteer.design.observer import kalman_observer
    >>> from rwsteer.models import Parameters
    >>> obs = kalman_observer(Parameters.reference(), [5.0, 20.0], 1e-3)
    >>> obs.states, obs.M.shape
    (('beta', 'r', 'phi_dot', 'phi', 'tau_D'), (2, 5, 4))
    >>> bool((abs(obs.poles) < 1).all())
    True
    """
    import scipy.linalg as sla

    P_ = _validate.instance("params", params, Parameters)
    S_ = Sensors.reference() if sensors is None else _validate.instance("sensors", sensors, Sensors)
    v = validate_speeds(speeds)
    T = check_sample_time(sample_time)
    model = _check_torque_model(torque_model)
    conv = check_convention(convention)
    plant = linearize_sweep("sbw", v, P_, convention=conv)
    N = v.size
    A = plant.A
    Bu = plant.B[:, :, plant.inputs.index("u")]
    Bt = plant.B[:, :, plant.inputs.index("tau_D")]
    # axle-force disturbance directions: the bicycle's steer inputs per unit force
    bike = linearize_sweep("bicycle", v, P_)
    G_axle = np.zeros((N, 4, 2))
    G_axle[:, :2, 0] = bike.B[:, :, 0] / P_.C_F
    G_axle[:, :2, 1] = bike.B[:, :, 1] / P_.C_R
    W_axle = S_.axle_force_noise**2 * np.einsum("nik,njk->nij", G_axle, G_axle)
    Cy = measurement_matrix(plant)
    Phi4, Gam4 = zoh(A, np.stack([Bu, Bt], axis=2), T)
    Gt = Gam4[:, :, 1]
    if model == "random-walk":
        n = 5
        Aa = np.zeros((N, n, n))
        Aa[:, :4, :4] = A
        Aa[:, :4, 4] = Bt
        Ba = np.zeros((N, n, 1))
        Ba[:, :4, 0] = Bu
        Wa = np.zeros((N, n, n))
        Wa[:, :4, :4] = W_axle
        Wa[:, 4, 4] = S_.torque_walk**2
        Phi, Gam = zoh(Aa, Ba, T)
        Gamma = Gam[:, :, 0]
        Q = process_noise(Aa, Wa, T)
        C = np.zeros((N, 4, n))
        C[:, :, :4] = Cy
        states: tuple[str, ...] = OBSERVER_STATES
    else:
        n = 4
        Phi, Gamma = Phi4, Gam4[:, :, 0]
        # the random walk's increment over one sample, T q², as independent per-sample torque
        Q = process_noise(A, W_axle, T) + (S_.torque_walk**2 * T) * np.einsum("ni,nj->nij", Gt, Gt)
        C = Cy
        states = OBSERVER_STATES[:4]
    R = measurement_covariance(P_, S_, T)
    Pk = np.empty((N, n, n))
    for k in range(N):
        Pk[k] = sla.solve_discrete_are(Phi[k].T, C[k].T, Q[k], R)
    Pk = 0.5 * (Pk + np.swapaxes(Pk, 1, 2))
    CT = np.swapaxes(C, 1, 2)
    Sinn = C @ Pk @ CT + R  # innovation covariance
    M = np.swapaxes(np.linalg.solve(Sinn, C @ Pk), 1, 2)  # P Cᵀ S⁻¹ (S symmetric)
    L = Phi @ M
    poles = _by_modulus(np.linalg.eigvals(Phi - L @ C))
    if not np.all(np.abs(poles) < 1.0):
        bad = v[np.any(np.abs(poles) >= 1.0, axis=1)]
        raise RuntimeError(f"the Kalman filter is not stable at {bad.tolist()} m/s")
    return KalmanObserver(
        speeds=v,
        sample_time=T,
        torque_model=model,
        states=states,
        Phi=Phi,
        Gamma=Gamma,
        Gamma_torque=Gt,
        C=C,
        M=M,
        L=L,
        P=Pk,
        Q=Q,
        R=R,
        poles=poles,
    )


# ---------------------------------------------------------------- the closed loop
def output_feedback_loop(
    Phi_p: ArrayLike,
    Gamma_p: ArrayLike,
    C_p: ArrayLike,
    Phi_o: ArrayLike,
    Gamma_o: ArrayLike,
    M: ArrayLike,
    C_o: ArrayLike,
    K: ArrayLike,
    delay: int,
) -> FloatArray:
    """The sampled loop of a plant and the observer-based controller, stacked.

    Parameters
    ----------
    Phi_p, Gamma_p, C_p
        ``(S, 4, 4)``, ``(S, 4)``, ``(S, 4, 4)``: the true ZOH plant and its
        measurements ``y = C_p x``.
    Phi_o, Gamma_o, M, C_o
        ``(S, n, n)``, ``(S, n)``, ``(S, n, 4)``, ``(S, 4, n)``: the controller's model
        and gain (e.g. interpolated between grid speeds).
    K
        ``(S, 4)``: the state-feedback gain on the first four observer states.
    delay
        0 or 1 (see the module docstring).

    Returns
    -------
    numpy.ndarray
        ``(S, 4 + n, 4 + n)`` for the state ``[x, x̂⁻]``, or ``(S, 5 + n, 5 + n)`` for
        ``[x, x̂⁻, u_held]``.
    """
    Pp, Gp, Cp = (np.asarray(a, dtype=float) for a in (Phi_p, Gamma_p, C_p))
    Po, Go, Mo, Co = (np.asarray(a, dtype=float) for a in (Phi_o, Gamma_o, M, C_o))
    S, n, _ = Po.shape
    Ke = np.zeros((S, n))
    Ke[:, :4] = np.asarray(K, dtype=float)
    F = np.broadcast_to(np.eye(n), (S, n, n)) - Mo @ Co  # x̂ = F x̂⁻ + M C_p x
    MC = Mo @ Cp  # (S, n, 4)
    d = check_delay(delay)
    if d == 0:
        out = np.zeros((S, 4 + n, 4 + n))
        GK = Gp[:, :, None] * Ke[:, None, :]  # (S, 4, n)
        obs = Po - Go[:, :, None] * Ke[:, None, :]  # (S, n, n)
        out[:, :4, :4] = Pp - GK @ MC
        out[:, :4, 4:] = -GK @ F
        out[:, 4:, :4] = obs @ MC
        out[:, 4:, 4:] = obs @ F
        return out
    out = np.zeros((S, 5 + n, 5 + n))
    out[:, :4, :4] = Pp
    out[:, :4, -1] = Gp
    out[:, 4 : 4 + n, :4] = Po @ MC
    out[:, 4 : 4 + n, 4 : 4 + n] = Po @ F
    out[:, 4 : 4 + n, -1] = Go
    out[:, -1, :] = -np.einsum("sj,sjk->sk", Ke, out[:, 4 : 4 + n, :])
    return out


@dataclass(frozen=True)
class SampledAnalysis:
    """A design closed at the ECU's sample time through the observer (one per speed).

    Attributes
    ----------
    method : str
        The design method.
    speeds : numpy.ndarray
        ``(N,)`` [m/s].
    sample_time : float
        ``T`` [s].
    delay : int
        Computation delay [samples].
    region : PoleRegion
        The design's continuous-time region; :attr:`in_region` uses its z-image.
    observer : KalmanObserver
        The observer at the same speeds.
    poles : numpy.ndarray
        ``(N, n_cl)`` complex: every pole of the sampled loop (plant ZOH, observer,
        delay), largest ``|z|`` first.
    spectral_radius : numpy.ndarray
        ``(N,)``: the largest ``|z|`` (< 1: stable).
    in_region : numpy.ndarray
        ``(N,)`` bool: every pole in the z-image of :attr:`region`.
    passivity : Passivity
        Rendered stiffness and damping and the Colgate–Schenkel margin.
    """

    method: str
    speeds: FloatArray
    sample_time: float
    delay: int
    region: PoleRegion
    observer: KalmanObserver
    poles: ComplexArray
    spectral_radius: FloatArray
    in_region: BoolArray
    passivity: Passivity = field(repr=False)


def _check_sbw(result: DesignResult) -> None:
    if result.options.full or len(result.states) != 4:
        raise ParameterError(
            f"the {result.method} design is on the sbw-full plant (states "
            f"{', '.join(result.states)}); the ECU analysis is for the sbw plant (full=False)"
        )


def sampled_loop_poles(
    A: ArrayLike, B: ArrayLike, K: ArrayLike, observer: KalmanObserver, delay: int
) -> ComplexArray:
    """Poles of the plants ``ẋ = A x + B u`` closed at the observer's sample time through
    the observer and ``u = −K x̂`` (:func:`output_feedback_loop`), largest ``|z|`` first.

    Parameters
    ----------
    A, B, K
        ``(S, 4, 4)``, ``(S, 4)``, ``(S, 4)`` at the observer's speeds.
    observer
        :func:`kalman_observer` (its ``C`` also gives the plants' measurements).
    delay
        0 or 1.
    """
    T = observer.sample_time
    Phi_p, Gam_p = zoh(A, np.asarray(B, dtype=float)[:, :, None], T)
    obs = observer
    loop = output_feedback_loop(
        Phi_p, Gam_p[:, :, 0], obs.C[:, :, :4], obs.Phi, obs.Gamma, obs.M, obs.C, K, delay
    )
    return _by_modulus(np.linalg.eigvals(loop))


def sampled_analysis(
    result: DesignResult,
    sample_time: float,
    *,
    delay: int = 0,
    sensors: Sensors | None = None,
    observer: KalmanObserver | None = None,
) -> SampledAnalysis:
    """Close a design at the sample time through the Kalman filter and analyse the loop.

    Parameters
    ----------
    result
        A design on the ``sbw`` plant (:func:`~rwsteer.design.design`).
    sample_time
        ``T`` [s].
    delay
        Computation delay, 0 or 1.
    sensors
        Noise model of the observer (:meth:`Sensors.reference` when omitted).
    observer
        A :func:`kalman_observer` at the design's speeds, sample time and convention
        (to share one between designs); designed here when omitted.

    Returns
    -------
    SampledAnalysis

    Examples
    --------
    >>> from rwsteer.design import design
    >>> from rwsteer.design.observer import sampled_analysis
    >>> from rwsteer.models import Parameters
    >>> res = design("lqr", Parameters.reference(), [5.0, 20.0])
    >>> an = sampled_analysis(res, 1e-3)
    >>> bool((an.spectral_radius < 1).all()), an.poles.shape
    (True, (2, 9))
    """
    _check_sbw(result)
    T = check_sample_time(sample_time)
    d = check_delay(delay)
    if observer is None:
        obs = kalman_observer(
            result.params, result.speeds, T, sensors=sensors, convention=result.options.convention
        )
    else:
        obs = _validate.instance("observer", observer, KalmanObserver)
        if not (
            obs.sample_time == T
            and obs.speeds.shape == result.speeds.shape
            and np.array_equal(obs.speeds, result.speeds)
        ):
            raise ParameterError(
                "observer: designed for other speeds or another sample time than the analysis"
            )
    z = sampled_loop_poles(result.A, result.B[:, :, 0], result.K, obs, d)
    inside = np.all(_z_inside(result.region, z, T), axis=1)
    return SampledAnalysis(
        method=result.method,
        speeds=np.asarray(result.speeds, dtype=float),
        sample_time=T,
        delay=d,
        region=result.region,
        observer=obs,
        poles=z,
        spectral_radius=np.abs(z[:, 0]),
        in_region=inside,
        passivity=passivity(result.params, result.K, T, d),
    )


# ---------------------------------------------------------------- the controller step
@dataclass(frozen=True)
class ControllerTables:
    """What the exported C controller holds: the grid, the gains and the observer.

    Attributes
    ----------
    speeds : numpy.ndarray
        ``(N,)`` strictly increasing grid [m/s].
    K : numpy.ndarray or None
        ``(N, 4)`` gain table, or None when the gain is a closed form (see ``gain``).
    Phi, Gamma, M, C : numpy.ndarray
        ``(N, n, n)``, ``(N, n)``, ``(N, n, 4)``, ``(N, 4, n)``: the observer.
    sample_time : float
        ``T`` [s].
    delay : int
        Computation delay [samples].
    gain : callable or None
        ``gain(speeds) -> K (S, 4)`` at speeds inside the grid, for closed-form designs.
    """

    speeds: FloatArray
    K: FloatArray | None
    Phi: FloatArray
    Gamma: FloatArray
    M: FloatArray
    C: FloatArray
    sample_time: float
    delay: int
    gain: Callable[[FloatArray], FloatArray] | None = field(default=None, repr=False, compare=False)

    @property
    def n(self) -> int:
        """Observer states."""
        return int(self.Phi.shape[1])

    def weights(self, speed: float) -> tuple[float, int, int, float, float]:
        """``(v, lo, hi, w_lo, w_hi)``: the clamped speed, its grid cell and the weights
        ``w_lo = (1 − t) v_lo / v``, ``w_hi = t v_hi / v`` of ``X = w_lo X_lo + w_hi X_hi``
        (``v X(v)`` linear in ``v``) as the C code computes them; at an end ``lo == hi``
        and the weights are ``(1, 0)``."""
        g = self.speeds
        if not speed > g[0]:
            return float(g[0]), 0, 0, 1.0, 0.0
        if not speed < g[-1]:
            return float(g[-1]), g.size - 1, g.size - 1, 1.0, 0.0
        lo = int(np.searchsorted(g, speed, side="right")) - 1
        hi = lo + 1
        t = (speed - g[lo]) / (g[hi] - g[lo])
        inv = 1 / speed
        return float(speed), lo, hi, (1 - t) * g[lo] * inv, t * g[hi] * inv

    def interpolate(self, table: FloatArray, speed: float) -> FloatArray:
        """An observer table (first axis the grid) at ``speed``, ends clamped:
        ``w_lo X_lo + w_hi X_hi`` (:meth:`weights`) for the entries that change over the
        grid; the entries equal at every grid speed are taken as they are (the C code
        writes them as constants)."""
        _, lo, hi, w_lo, w_hi = self.weights(speed)
        res: FloatArray = w_lo * table[lo] + w_hi * table[hi]
        const = np.all(table == table[0], axis=0)
        res[const] = table[0][const]
        return res

    def gain_at(self, speed: float) -> FloatArray:
        """The state-feedback gain of the step at ``speed`` (clamped to the grid): the
        table with the weights of :meth:`weights` (the interpolation of ``NAME_gains``,
        computed in another order), or the closed form at the clamped speed."""
        v, lo, hi, w_lo, w_hi = self.weights(speed)
        if self.K is not None:
            res: FloatArray = w_lo * self.K[lo] + w_hi * self.K[hi]
            return res
        if self.gain is None:
            raise RuntimeError("ControllerTables without a gain table or a gain function")
        return np.asarray(self.gain(np.array([v]))[0], dtype=float)

    def gains_at(self, speeds: ArrayLike) -> FloatArray:
        """:meth:`gain_at` at each of ``speeds`` ``(S,)``, ``(S, 4)`` (closed forms batched)."""
        sp = np.atleast_1d(np.asarray(speeds, dtype=float))
        if self.K is None and self.gain is not None:
            clamped = np.array([self.weights(float(x))[0] for x in sp])
            return np.asarray(self.gain(clamped), dtype=float)
        return np.stack([self.gain_at(float(x)) for x in sp])


CONSTANT_RTOL: Final = 1e-12
"""Entries of an observer matrix that agree over the grid to this relative tolerance are
made exactly equal by :func:`controller_tables` (they are constant in theory — the motor
shaft does not depend on the speed — and differ by rounding only)."""


def _snap_constant(table: FloatArray) -> FloatArray:
    out = np.array(table, dtype=float, copy=True)
    spread = np.abs(out - out[0]).max(axis=0)
    scale = np.abs(out).max(axis=0)
    const = spread <= CONSTANT_RTOL * scale
    out[:, const] = out[0][const]
    return out


def controller_tables(
    result: DesignResult,
    observer: KalmanObserver,
    delay: int = 0,
) -> ControllerTables:
    """The tables of the exported controller for a design and an observer on its grid.

    For a closed-form design (:attr:`MethodSpec.closed_form`) the gain is not a table
    but :func:`~rwsteer.design.design` at the (clamped) speed, as in the C code. Entries
    of the observer matrices that agree over the grid to :data:`CONSTANT_RTOL` are made
    exactly equal (the C code writes them as constants).
    """
    _check_sbw(result)
    d = check_delay(delay)
    if not np.array_equal(observer.speeds, result.speeds):
        raise ParameterError("observer: designed for other speeds than the design")
    spec = REGISTRY[result.method]
    gain: Callable[[FloatArray], FloatArray] | None = None
    K: FloatArray | None = np.asarray(result.K, dtype=float)
    if spec.closed_form:
        opts = result.options
        kw: dict[str, object] = {"region": opts.region, "convention": opts.convention}
        if "damping" in spec.options:
            kw["damping"] = opts.damping
        if "back_emf_compensation" in spec.options:
            kw["back_emf_compensation"] = opts.back_emf_compensation
        params = result.params
        method = result.method

        def gain(speeds: FloatArray) -> FloatArray:
            return np.asarray(design(method, params, speeds, **kw).K, dtype=float)  # type: ignore[arg-type]

        K = None
    return ControllerTables(
        speeds=np.asarray(result.speeds, dtype=float),
        K=K,
        Phi=_snap_constant(observer.Phi),
        Gamma=_snap_constant(observer.Gamma),
        M=_snap_constant(observer.M),
        C=_snap_constant(observer.C),
        sample_time=observer.sample_time,
        delay=d,
        gain=gain,
    )


def controller_loop_poles(
    tables: ControllerTables,
    params: Parameters,
    speeds: ArrayLike,
    *,
    convention: Convention = "iso",
) -> ComplexArray:
    """Poles of the true sampled plant closed by the tabulated controller at any speeds.

    The plant (``sbw`` at each speed, exact ZOH at the tables' sample time) is the
    machine's; the controller uses what the C code computes there: the observer
    matrices interpolated (:meth:`ControllerTables.interpolate`) and the gain of
    :meth:`ControllerTables.gain_at`. Between grid speeds this is the check that the
    interpolation keeps the loop stable.

    Returns
    -------
    numpy.ndarray
        ``(S, n_cl)`` complex, largest ``|z|`` first.
    """
    v = validate_speeds(speeds)
    plant = linearize_sweep("sbw", v, params, convention=check_convention(convention))
    Phi_p, Gam_p = zoh(plant.A, plant.B[:, :, :1], tables.sample_time)
    C_p = measurement_matrix(plant)
    Phi_o = np.stack([tables.interpolate(tables.Phi, float(x)) for x in v])
    Gam_o = np.stack([tables.interpolate(tables.Gamma, float(x)) for x in v])
    M_o = np.stack([tables.interpolate(tables.M, float(x)) for x in v])
    C_o = np.stack([tables.interpolate(tables.C, float(x)) for x in v])
    K = tables.gains_at(v)
    loop = output_feedback_loop(Phi_p, Gam_p[:, :, 0], C_p, Phi_o, Gam_o, M_o, C_o, K, tables.delay)
    return _by_modulus(np.linalg.eigvals(loop))


class DiscreteController:
    """The exported ``NAME_step`` in Python: the reference of the C code.

    The state is the a priori estimate :attr:`x` (``n`` observer states), the held
    voltage :attr:`u_held` (``delay=1``) and the last valid clamped speed
    :attr:`speed`; :meth:`reset` is ``NAME_reset``.

    Parameters
    ----------
    tables
        :func:`controller_tables`.
    """

    def __init__(self, tables: ControllerTables) -> None:
        self.tables = tables
        self.x = np.zeros(tables.n)
        self.u_held = 0.0
        self.speed = float(tables.speeds[0])
        self._cache: tuple[float, tuple[FloatArray, ...]] | None = None

    def _matrices(self, speed: float) -> tuple[FloatArray, ...]:
        """``(K, Φ, Γ, M, C)`` at ``speed`` (the last speed's are kept: at a constant
        speed every step uses the same)."""
        if self._cache is not None and self._cache[0] == speed:
            return self._cache[1]
        tb = self.tables
        mats = (
            tb.gain_at(speed),
            tb.interpolate(tb.Phi, speed),
            tb.interpolate(tb.Gamma, speed),
            tb.interpolate(tb.M, speed),
            tb.interpolate(tb.C, speed),
        )
        self._cache = (speed, mats)
        return mats

    def reset(self) -> None:
        """Zero estimate, zero held voltage, speed the grid's lowest."""
        self.x = np.zeros(self.tables.n)
        self.u_held = 0.0
        self.speed = float(self.tables.speeds[0])

    def _dropout(self) -> None:
        """Time update without a measurement, at the last valid speed; 0 V is applied."""
        tb = self.tables
        _, Phi, Gam, _, _ = self._matrices(self.speed)
        x_new = Phi @ self.x + Gam * (self.u_held if tb.delay == 1 else 0.0)
        if np.all(np.isfinite(x_new)):
            self.x = x_new
        self.u_held = 0.0

    def step(self, meas: ArrayLike, u_max: float) -> tuple[int, float]:
        """One sample: ``meas = [speed, yaw_rate, lat_acc, hw_angle, hw_rate]`` (SI)
        and the voltage limit; returns ``(status, u)`` as ``NAME_step``."""
        y = np.asarray(meas, dtype=float)
        um = float(u_max)
        if not (np.all(np.isfinite(y)) and math.isfinite(um)):
            self._dropout()
            return STATUS_NONFINITE, 0.0
        if not um > 0.0:
            self._dropout()
            return STATUS_BAD_ARG, 0.0
        tb = self.tables
        speed = float(y[0])
        v = tb.weights(speed)[0]
        status = STATUS_SPEED_CLAMPED if (speed < tb.speeds[0] or speed > tb.speeds[-1]) else 0
        K, Phi, Gam, M, C = self._matrices(speed)
        innovation = y[1:] - C @ self.x
        xc = self.x + M @ innovation
        if tb.delay == 0:
            raw = -float(K @ xc[:4])
            u, sat = _saturate(raw, um)
            x_new = Phi @ xc + Gam * u
        else:
            x_new = Phi @ xc + Gam * self.u_held
            raw = -float(K @ x_new[:4])
            u, sat = _saturate(raw, um)
        if not (math.isfinite(raw) or math.isinf(raw)) or not np.all(np.isfinite(x_new)):
            self._dropout()
            return STATUS_NONFINITE, 0.0
        self.x = x_new
        self.u_held = u
        self.speed = v
        return status | (STATUS_SATURATED if sat else 0), u


def _saturate(raw: float, u_max: float) -> tuple[float, bool]:
    if raw > u_max:
        return u_max, True
    if raw < -u_max:
        return -u_max, True
    return raw, False
